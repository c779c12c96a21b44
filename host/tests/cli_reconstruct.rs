//! `fringe reconstruct` end to end on small synthetic captures, and its error messages.

use std::path::Path;
use std::process::Command;

const W: u32 = 40;
const H: u32 = 6;
const FREQS: [u32; 3] = [73, 64, 56];
const STEPS: u32 = 4;

/// Writes a valid 3-frequency 4-step capture of `W × H` 8-bit frames into `dir`.
fn write_capture(dir: &Path) {
    let mut files = Vec::new();
    for &f in &FREQS {
        for k in 0..STEPS {
            let img = image::GrayImage::from_fn(W, H, |x, _| {
                let phi =
                    std::f64::consts::TAU * f64::from(f) * (10.0 + 20.0 * f64::from(x)) / 912.0;
                let d = std::f64::consts::TAU * f64::from(k) / f64::from(STEPS);
                image::Luma([(120.0 + 90.0 * (phi + d).cos()).round() as u8])
            });
            let name = format!("f{f}_s{k}.png");
            img.save(dir.join(&name)).unwrap();
            files.push(format!("\"{name}\""));
        }
    }
    let toml = format!(
        "[pattern]\nwidth = 912\nheight = 1140\norientation = \"vertical\"\nsteps = {STEPS}\n\
         frequencies = [73, 64, 56]\nshift = 1\noffset = 0.0\n[images]\nfiles = [{}]\n",
        files.join(", ")
    );
    std::fs::write(dir.join("capture.toml"), toml).unwrap();
}

fn reconstruct(dir: &Path, out: &Path) -> (bool, String, String) {
    reconstruct_with(dir, out, &[])
}

fn reconstruct_with(dir: &Path, out: &Path, extra: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_fringe"))
        .arg("reconstruct")
        .arg(dir)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Runs a failing case: non-zero exit, one line on stderr containing every `needles`, no OUT.
fn expect_error(dir: &Path, needles: &[&str]) {
    expect_error_with(dir, &[], needles);
}

fn expect_error_with(dir: &Path, extra: &[&str], needles: &[&str]) {
    // A sibling of the capture (an output inside the capture is refused).
    let out = dir.with_extension("out");
    let (ok, _, err) = reconstruct_with(dir, &out, extra);
    assert!(!ok, "should fail");
    assert_eq!(err.trim_end().lines().count(), 1, "one-line error, got: {err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "error {err:?} should contain {n:?}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "nothing may be written on error");
}

#[test]
fn reconstructs_a_capture_and_writes_every_output_file() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    let elsewhere = tempfile::tempdir().unwrap();
    let out = elsewhere.path().join("out");
    let (ok, stdout, err) = reconstruct(tmp.path(), &out);
    assert!(ok, "{err}");
    assert!(stdout.contains("heterodyne"), "{stdout}");
    for f in ["phase.npy", "modulation.npy", "mask.png", "phase.png", "modulation.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // Intermediate maps only when asked for (`--intermediates`).
    assert!(!out.join("intermediate").exists());
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("reconstruction.json")).unwrap()).unwrap();
    assert_eq!(m["tool"], "fringe");
    assert_eq!(m["method"], "phase-shift");
    assert_eq!(m["unwrap"], "heterodyne");
    assert_eq!(m["width"], W);
    assert_eq!(m["height"], H);
    assert_eq!(m["steps"], STEPS);
    assert_eq!(m["frequencies"], serde_json::json!([73, 64, 56]));
    assert_eq!(m["valid_fraction"], 1.0);
    let files: Vec<&str> =
        m["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    assert_eq!(files.last(), Some(&"reconstruction.json"));
    for p in m["panels"].as_array().unwrap() {
        let f = p["file"].as_str().unwrap();
        assert!(files.contains(&f) && out.join(f).is_file(), "{f}");
    }
    // The phase is the true absolute phase of f = 73 at projector column 10 + 20 x.
    let (shape, phase) = fringe_recon::io::npy::read::<f32>(&out.join("phase.npy")).unwrap();
    assert_eq!(shape, vec![H as usize, W as usize]);
    for x in 0..W as usize {
        let want = std::f64::consts::TAU * 73.0 * (10.0 + 20.0 * x as f64) / 912.0;
        assert!((f64::from(phase[x]) - want).abs() < 0.02, "x {x}: {} vs {want}", phase[x]);
    }
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn missing_image_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    std::fs::remove_file(tmp.path().join("f64_s2.png")).unwrap();
    expect_error(tmp.path(), &["f64_s2.png", "cannot read image"]);
}

#[test]
fn unreadable_image_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    std::fs::write(tmp.path().join("f56_s1.png"), b"not a png at all").unwrap();
    expect_error(tmp.path(), &["f56_s1.png", "cannot read image"]);
}

#[test]
fn differing_sizes_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    image::GrayImage::new(W + 1, H).save(tmp.path().join("f64_s0.png")).unwrap();
    expect_error(tmp.path(), &["f64_s0.png", "41x6", "40x6", "same size"]);
}

#[test]
fn wrong_frame_count_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    let p = tmp.path().join("capture.toml");
    let t = std::fs::read_to_string(&p).unwrap().replace(", \"f56_s3.png\"", "");
    std::fs::write(&p, t).unwrap();
    expect_error(tmp.path(), &["capture.toml", "11 files", "3 × 4 = 12"]);
}

#[test]
fn malformed_capture_toml_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    std::fs::write(tmp.path().join("capture.toml"), "[pattern]\nwidth = \"wide\"\n").unwrap();
    expect_error(tmp.path(), &["capture.toml", "malformed"]);
}

#[test]
fn missing_capture_toml_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    expect_error(tmp.path(), &["capture.toml", "cannot read"]);
}

#[test]
fn unsolvable_frequency_set_is_explained() {
    let tmp = tempfile::tempdir().unwrap();
    write_capture(tmp.path());
    let p = tmp.path().join("capture.toml");
    let t = std::fs::read_to_string(&p).unwrap().replace("[73, 64, 56]", "[73, 64, 50]");
    std::fs::write(&p, t).unwrap();
    // `auto` may fall back to other unwrappers; the heterodyne chain itself must refuse.
    expect_error_with(tmp.path(), &["--unwrap", "heterodyne"], &["f123 = 5", "final beat"]);
}
