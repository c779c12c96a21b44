//! Calibration of simulated folders, graded against the simulator's truth.

use fringe_calib::{CalibFolder, CalibOptions, calibrate};
use fringe_recon::rig::Rig;
use fringe_sim::calib::{CalibSim, CalibTruth};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Renders a folder of `poses` poses with a `width × height` camera.
fn simulate(poses: usize, width: u32, height: u32, noise: f64) -> (tempfile::TempDir, CalibTruth) {
    let dir = tempfile::tempdir().unwrap();
    let sim = CalibSim { poses, noise_sigma: noise, ..CalibSim::default() };
    let rig = fringe_sim::setup::default_rig(width, height);
    let truth = sim.write(&rig, &dir.path().join("calib")).unwrap();
    (dir, truth)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Angle (degrees) of R_a R_bᵀ and distance (mm) between the translations of two poses.
fn pose_error(a: &fringe_recon::rig::Pose, b: &fringe_recon::rig::Pose) -> (f64, f64) {
    let m = |p: &fringe_recon::rig::Pose| Matrix3::from_fn(|i, j| p.rotation[i][j]);
    let r = Rotation3::from_matrix(&(m(a) * m(b).transpose()));
    let t = Vector3::from(a.translation) - Vector3::from(b.translation);
    (r.angle().to_degrees(), t.norm())
}

/// Camera corners (against the true projection), both devices' focal lengths and the
/// camera–projector pose against the truth; 8 poses at 640×512, σ = 1 grey level.
#[test]
fn simulated_folder_recovers_the_rig() {
    let (dir, truth) = simulate(8, 640, 512, 1.0);
    let folder = CalibFolder::open(&dir.path().join("calib"), None).unwrap();
    let cal = calibrate(&folder, &CalibOptions::default()).unwrap();
    let t: &Rig = &truth.rig;
    let board = folder.board.points();
    let mut corner_err = Vec::new();
    for (pose, res) in truth.boards.iter().zip(&cal.poses) {
        for (k, b) in board.iter().enumerate() {
            let x = pose.apply([b[0], b[1], 0.0]);
            let (u, v) = t.camera.project(x).unwrap();
            corner_err.push((res.camera[k][0] - u).hypot(res.camera[k][1] - v));
        }
    }
    let corner_median = median(corner_err);
    let r = &cal.rig.rig;
    let cam_rms = {
        let all: Vec<f64> = cal
            .poses
            .iter()
            .flat_map(|p| p.camera_residuals.iter().map(|r| r[0] * r[0] + r[1] * r[1]))
            .collect();
        (all.iter().sum::<f64>() / all.len() as f64).sqrt()
    };
    let (rot, trans) = pose_error(&r.pose, &t.pose);
    eprintln!(
        "corner median {corner_median:.4} px, camera RMS {cam_rms:.4} px, |fx| err {:.3} px, projector |fx| err {:.3} px, |fy| err {:.3}, pose {rot:.4}° / {trans:.4} mm",
        (r.camera.fx - t.camera.fx).abs(),
        (r.projector.fx - t.projector.fx).abs(),
        (r.projector.fy - t.projector.fy).abs(),
    );
    for p in &cal.poses {
        eprintln!("{}: flat {:?} scale {:?}", p.name, p.flatness_rms_mm, p.scale_error);
    }
    // Measured (seed 1): corner median 0.030 px, camera RMS 0.035 px, camera |fx| 0.15 px,
    // projector |fx| 0.37 px, pose 0.022° / 0.17 mm. Each bound is about twice that.
    assert!(corner_median < 0.06, "corner median {corner_median}");
    assert!(cam_rms < 0.07, "camera RMS {cam_rms}");
    assert!((r.camera.fx - t.camera.fx).abs() < 0.35, "camera fx {}", r.camera.fx);
    assert!((r.projector.fx - t.projector.fx).abs() < 0.75, "projector fx {}", r.projector.fx);
    assert!(rot < 0.045 && trans < 0.35, "pose {rot}° {trans} mm");
    let mut scale: Vec<f64> =
        cal.poses.iter().filter_map(|p| p.scale_error).map(f64::abs).collect();
    assert_eq!(scale.len(), cal.poses.len());
    scale.sort_by(f64::total_cmp);
    assert!(scale[scale.len() / 2] < 1e-4, "median scale error {scale:?}");
    // The truth's own evaluator agrees with the figures above.
    let corners: Vec<Vec<[f64; 2]>> = cal.poses.iter().map(|p| p.camera.clone()).collect();
    let e = truth.compare(r, 1.0, &corners, &board);
    assert!(
        (e.corner_median_px - corner_median).abs() < 1e-12
            && (e.pose_rotation_deg - rot).abs() < 1e-9
    );
}
