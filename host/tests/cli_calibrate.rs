//! `fringe calibrate --rig RIG.toml`: the guided capture on a rig whose camera is the
//! simulator's (`[devices.camera] backend = "sim"`), the board moved by a simulated user, and
//! the written `rig.toml` judged against the rig the frames were rendered with.

use std::path::Path;
use std::process::{Command, Output};

use fringe_recon::rig::RigFile;

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("runs fringe")
}

/// `fringe simulate` of a plane on a 640×512 camera into `dir/sim`; returns the path of its
/// `rig.toml` with the simulated camera's `[devices]` table appended.
fn simulated_rig(dir: &Path) -> std::path::PathBuf {
    let sim = dir.join("sim");
    let out = fringe(&[
        "simulate",
        "--scene",
        "plane",
        "--camera",
        "640x512",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rig = sim.join("rig.toml");
    let mut text = std::fs::read_to_string(&rig).unwrap();
    text.push_str("\n[devices]\nprojector = \"emulator\"\n\n[devices.camera]\nbackend = \"sim\"\n");
    std::fs::write(&rig, text).unwrap();
    rig
}

/// Six poses guided on the simulated camera: the out-of-view frame is named with what to do,
/// every pose is captured, and the written rig.toml has the true focal lengths and pose.
#[test]
fn guided_capture_on_a_simulated_rig_writes_the_true_rig() {
    let dir = tempfile::tempdir().unwrap();
    let rig_path = simulated_rig(dir.path());
    let (out, calib) = (dir.path().join("est/rig.toml"), dir.path().join("calib"));
    let args = [
        "calibrate",
        calib.to_str().unwrap(),
        "--rig",
        rig_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--poses",
        "6",
    ];
    let run = fringe(&args);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("move the board fully into view"), "{err}");
    assert_eq!(err.matches("board found, kept as pose_").count(), 6, "{err}");
    for k in 0..6 {
        let pose = calib.join(format!("pose_{k:02}"));
        assert!(pose.join("board.png").is_file() && pose.join("vertical/capture.toml").is_file());
        assert!(pose.join("horizontal/capture.toml").is_file(), "{}", pose.display());
    }
    assert!(calib.join("calib.toml").is_file());
    let truth = RigFile::load(&rig_path).unwrap().rig;
    let est = RigFile::load(&out).unwrap().rig;
    let cam_fx = (est.camera.fx - truth.camera.fx).abs();
    let proj_fx = (est.projector.fx - truth.projector.fx).abs();
    let trans = dist(est.pose.projector_centre(), truth.pose.projector_centre());
    eprintln!(
        "guided, 6 poses at 640x512: camera |fx| err {cam_fx:.3} px, projector |fx| err {proj_fx:.4} px, projector centre {trans:.4} mm"
    );
    // Measured: 0.050 px, under 0.001 px and 0.022 mm.
    assert!(cam_fx < 0.2 && proj_fx < 0.1, "camera {cam_fx} px, projector {proj_fx} px");
    assert!(trans < 0.06, "projector centre {trans} mm off");
    assert!(out.with_file_name("rig.calibration.txt").is_file());
}

/// Euclidean distance, mm.
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// Two poses are too few: the run fails naming the count and writes no rig.toml.
#[test]
fn guided_capture_with_too_few_poses_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let rig_path = simulated_rig(dir.path());
    let out = dir.path().join("est/rig.toml");
    let args = [
        "calibrate",
        "--rig",
        rig_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--poses",
        "2",
    ];
    let run = fringe(&args);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "succeeded: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains('2') && err.contains("poses"), "{err}");
    assert!(!out.exists(), "{} written", out.display());
    assert!(!out.with_file_name("rig.calibration.txt").exists());
}

/// A rig whose camera is not the simulator's is refused before anything is captured.
#[test]
fn guided_capture_names_the_camera_it_cannot_drive() {
    let dir = tempfile::tempdir().unwrap();
    let rig_path = simulated_rig(dir.path());
    let text = std::fs::read_to_string(&rig_path).unwrap().replace("\"sim\"", "\"v4l\"");
    std::fs::write(&rig_path, text).unwrap();
    let out = dir.path().join("est/rig.toml");
    let run =
        fringe(&["calibrate", "--rig", rig_path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "succeeded: {err}");
    assert!(err.contains("v4l") && err.contains("fringe capture"), "{err}");
    assert!(!out.exists() && !dir.path().join("est/rig_calib").exists());
}
