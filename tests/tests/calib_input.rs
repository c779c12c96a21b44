//! Bad calibration folders: each refused with a message naming the pose or file and what to
//! do.

use fringe_calib::{Board, CalibError, CalibFolder, CalibOptions, calibrate};
use fringe_recon::io::atomic_write;
use fringe_recon::patterns::encode_png;
use fringe_sim::calib::CalibSim;

/// A camera-only folder of `poses` poses at 320×256 (no fringes: fast).
fn folder(poses: usize) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("calib");
    let sim = CalibSim { poses, steps: 0, ..CalibSim::default() };
    sim.write(&fringe_sim::setup::default_rig(640, 512), &calib).unwrap();
    (dir, calib)
}

#[test]
fn a_pose_without_a_board_is_named() {
    let (_d, calib) = folder(4);
    let blank = fringe_recon::grid::Grid { width: 640, height: 512, data: vec![128u8; 640 * 512] };
    atomic_write(&calib.join("pose_02/board.png"), &encode_png(&blank).unwrap()).unwrap();
    let f = CalibFolder::open(&calib, None).unwrap();
    let e = calibrate(&f, &CalibOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, CalibError::Pose { ref pose, .. } if pose == "pose_02"), "{msg}");
    assert!(msg.contains("no checkerboard found") && msg.contains("retake"), "{msg}");
}

#[test]
fn a_folder_without_calib_toml_needs_board() {
    let (_d, calib) = folder(3);
    std::fs::remove_file(calib.join("calib.toml")).unwrap();
    let e = CalibFolder::open(&calib, None).unwrap_err().to_string();
    assert!(e.contains("no calib.toml") && e.contains("--board"), "{e}");
    let board = Board::from_args("9x7", 20.0).unwrap();
    assert!(CalibFolder::open(&calib, Some(board)).is_ok());
    assert!(Board::from_args("9by7", 20.0).unwrap_err().to_string().contains("COLSxROWS"));
}

#[test]
fn fewer_than_three_poses_are_refused() {
    let (_d, calib) = folder(2);
    let e = CalibFolder::open(&calib, None).unwrap_err().to_string();
    assert!(e.contains("2 usable") && e.contains("at least 3"), "{e}");
}

#[test]
fn parallel_poses_are_degenerate() {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("calib");
    let sim = CalibSim { poses: 4, steps: 0, ..CalibSim::default() };
    let rig = fringe_sim::setup::default_rig(640, 512);
    sim.write(&rig, &calib).unwrap();
    // Re-render every pose with the first pose's orientation, only shifted.
    let first = sim.board_poses()[0].clone();
    for k in 0..4 {
        let mut p = first.clone();
        p.translation[0] += 6.0 * k as f64;
        p.translation[2] += 15.0 * k as f64;
        let img = sim.render_board(&rig, &p, 7 + k as u64);
        atomic_write(&calib.join(format!("pose_{k:02}/board.png")), &encode_png(&img).unwrap())
            .unwrap();
    }
    let f = CalibFolder::open(&calib, None).unwrap();
    let e = calibrate(&f, &CalibOptions::default()).unwrap_err().to_string();
    assert!(e.contains("degenerate") && e.contains("tilt the board"), "{e}");
}
