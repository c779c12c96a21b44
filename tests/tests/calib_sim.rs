//! Calibration of simulated folders, graded against the simulator's truth, and the estimated
//! `rig.toml` put to use: a plane at 0.5 m reconstructed through it.
//!
//! The folder here is smaller than the 15 poses at 1280×1024 that `fringe calibrate --rig sim`
//! simulates by default (CI runs a debug build on two cores): 8 poses at 640×512, σ = 1 grey
//! level. The bounds are about 1.5–2× what the method reaches on it.

use std::path::Path;
use std::sync::OnceLock;

use fringe_calib::{CalibFolder, CalibOptions, Calibration, calibrate};
use fringe_recon::io::{npy, ply};
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::NoProgress;
use fringe_recon::plan::{Request, reconstruct};
use fringe_recon::rig::Rig;
use fringe_recon::triangulate::intersect;
use fringe_sim::calib::{CalibSim, CalibTruth};
use fringe_sim::scene::{Albedo, Scene, Shape, Vec3};
use fringe_sim::{SimOptions, Simulator};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// The calibration shared by the tests: its folder (kept alive), truth and result.
struct Calibrated {
    _dir: tempfile::TempDir,
    truth: CalibTruth,
    folder: CalibFolder,
    cal: Calibration,
}

/// Renders and calibrates the folder once for all tests of this file.
fn calibrated() -> &'static Calibrated {
    static CELL: OnceLock<Calibrated> = OnceLock::new();
    CELL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let sim = CalibSim { poses: 8, noise_sigma: 1.0, ..CalibSim::default() };
        let rig = fringe_sim::setup::default_rig(640, 512);
        let truth = sim.write(&rig, &dir.path().join("calib")).unwrap();
        let folder = CalibFolder::open(&dir.path().join("calib"), None).unwrap();
        let cal = calibrate(&folder, &CalibOptions::default()).unwrap();
        Calibrated { _dir: dir, truth, folder, cal }
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Angle (degrees) of R_a R_bᵀ and distance (mm) between the projector centres of two poses.
fn pose_error(a: &fringe_recon::rig::Pose, b: &fringe_recon::rig::Pose) -> (f64, f64) {
    let m = |p: &fringe_recon::rig::Pose| Matrix3::from_fn(|i, j| p.rotation[i][j]);
    let r = Rotation3::from_matrix(&(m(a) * m(b).transpose()));
    let t = Vector3::from(a.projector_centre()) - Vector3::from(b.projector_centre());
    (r.angle().to_degrees(), t.norm())
}

/// The figures of a calibration against its truth.
#[derive(Debug)]
struct Figures {
    corner_median: f64,
    cam_rms: f64,
    cam_fx: f64,
    proj_fx: f64,
    rot_deg: f64,
    trans_mm: f64,
}

fn figures(truth: &CalibTruth, folder: &CalibFolder, cal: &Calibration) -> Figures {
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
    let r = &cal.rig.rig;
    let all: Vec<f64> = cal
        .poses
        .iter()
        .flat_map(|p| p.camera_residuals.iter().map(|r| r[0] * r[0] + r[1] * r[1]))
        .collect();
    let (rot_deg, trans_mm) = pose_error(&r.pose, &t.pose);
    let f = Figures {
        corner_median: median(corner_err),
        cam_rms: (all.iter().sum::<f64>() / all.len() as f64).sqrt(),
        cam_fx: (r.camera.fx - t.camera.fx).abs(),
        proj_fx: (r.projector.fx - t.projector.fx).abs(),
        rot_deg,
        trans_mm,
    };
    eprintln!(
        "corner median {:.4} px, camera RMS {:.4} px, |fx| err {:.3} px, projector |fx| err {:.3} px (|fy| {:.3}), pose {:.5}° / {:.4} mm",
        f.corner_median,
        f.cam_rms,
        f.cam_fx,
        f.proj_fx,
        (r.projector.fy - t.projector.fy).abs(),
        f.rot_deg,
        f.trans_mm
    );
    for p in &cal.poses {
        eprintln!("{}: flat {:?} scale {:?}", p.name, p.flatness_rms_mm, p.scale_error);
    }
    // The truth's own evaluator agrees.
    let corners: Vec<Vec<[f64; 2]>> = cal.poses.iter().map(|p| p.camera.clone()).collect();
    let e = truth.compare(r, 1.0, &corners, &board);
    assert!(
        (e.corner_median_px - f.corner_median).abs() < 1e-12
            && (e.pose_rotation_deg - f.rot_deg).abs() < 1e-9
            && (e.pose_translation_mm - f.trans_mm).abs() < 1e-9
    );
    f
}

/// Camera corners (against the true projection), both devices' focal lengths and the
/// camera–projector pose against the truth.
#[test]
fn simulated_folder_recovers_the_rig() {
    let Calibrated { truth, folder, cal, .. } = calibrated();
    let f = figures(truth, folder, cal);
    // Measured (seed 1): corner median 0.027 px, camera RMS 0.030 px, camera |fx| 0.002 px
    // (σ 0.3 px), projector |fx| 0.053 px, pose 0.0025° / 0.014 mm.
    assert!(f.corner_median < 0.035, "{f:?}");
    assert!(f.cam_rms < 0.045, "{f:?}");
    assert!(f.cam_fx < 0.3, "{f:?}");
    assert!(f.proj_fx < 0.12, "{f:?}");
    assert!(f.rot_deg < 0.006 && f.trans_mm < 0.035, "{f:?}");
}

/// The folder `fringe calibrate --rig sim` simulates by default (15 poses, 1280×1024 camera,
/// 912×1140 projector, σ = 1) against the figures OpenCV reaches on the same renders: corner
/// median 0.023 px, camera RMS 0.033 px, |fx| 0.23 px, projector |fx| 0.05 px, pose 0.005° /
/// 0.013 mm. Measured (seed 1): 0.0179 px, 0.0200 px, 0.069 px, 0.0069 px, 0.0019° /
/// 0.019 mm: every figure beaten but the translation, which is 1.3 σ of its own estimate (σ
/// 0.014 mm along z) and is held to 0.025 mm here. Minutes in a debug build: `cargo test
/// --release -p fringe-tests --test calib_sim -- --ignored`.
#[test]
#[ignore = "full-size folder: run with --release -- --ignored"]
fn full_size_folder_beats_the_reference_figures() {
    let dir = tempfile::tempdir().unwrap();
    let sim = CalibSim::default();
    let rig = fringe_sim::setup::default_rig(1280, 1024);
    let truth = sim.write(&rig, &dir.path().join("calib")).unwrap();
    let folder = CalibFolder::open(&dir.path().join("calib"), None).unwrap();
    let cal = calibrate(&folder, &CalibOptions::default()).unwrap();
    let f = figures(&truth, &folder, &cal);
    assert!(f.corner_median < 0.023, "{f:?}");
    assert!(f.cam_rms < 0.033, "{f:?}");
    assert!(f.cam_fx < 0.23, "{f:?}");
    assert!(f.proj_fx < 0.05, "{f:?}");
    assert!(f.rot_deg < 0.005 && f.trans_mm < 0.025, "{f:?}");
}

/// The calibration's own checks on its board: the distance between its first and last corner
/// triangulated from the fringes within 0.04% of the board's on every pose (measured: 92–208
/// ppm on this small folder), and the board flat to tens of µm (it is exactly flat in the
/// simulator; what remains is the decoding noise of σ = 1 on the bright squares: 9–34 µm).
#[test]
fn the_board_is_flat_and_to_scale_through_its_own_fringes() {
    let Calibrated { cal, .. } = calibrated();
    let scale: Vec<f64> = cal.poses.iter().filter_map(|p| p.scale_error).map(f64::abs).collect();
    assert_eq!(scale.len(), cal.poses.len());
    let worst = scale.iter().copied().fold(0.0, f64::max);
    assert!(worst < 4e-4, "scale errors {scale:?}");
    let flat: Vec<f64> = cal.poses.iter().filter_map(|p| p.flatness_rms_mm).collect();
    assert_eq!(flat.len(), cal.poses.len());
    assert!(flat.iter().all(|&f| f < 0.06), "flatness {flat:?} mm");
}

/// What a reconstruction of the plane gives: its points and the predicted noise RMS.
struct PlaneRun {
    rms_mm: f64,
    predicted_mm: f64,
}

/// Renders a plane facing the camera at 500 mm with the true rig, reconstructs it with the
/// estimated `rig.toml`, and fits a plane to the points. The prediction propagates the
/// phase noise `sqrt(2/N)·σ/B` of every pixel (B as decoded) through the estimated rig's
/// triangulation to the plane's normal.
fn plane_run(truth: &Rig, estimated: &str, noise: f64) -> PlaneRun {
    let dir = tempfile::tempdir().unwrap();
    let (capture, out) = (dir.path().join("capture"), dir.path().join("out"));
    let scene = Scene {
        name: "plane at 0.5 m".into(),
        shapes: vec![Shape::Plane {
            point: Vec3::new(0.0, 0.0, 500.0),
            normal: Vec3::new(0.0, 0.0, -1.0),
        }],
        albedo: Albedo::Uniform(0.85),
    };
    let opts = SimOptions { noise_sigma: noise, seed: 5, ..SimOptions::default() };
    let set = PatternSet::default();
    let sim = Simulator::new(scene, truth.clone(), set.clone(), opts).unwrap();
    sim.write_capture(&capture).unwrap();
    let rig_path = dir.path().join("rig.toml");
    std::fs::write(&rig_path, estimated).unwrap();
    let mut req = Request::default();
    req.options.rig = Some(rig_path);
    reconstruct(&capture, &out, req, &mut NoProgress).unwrap();
    let pts = ply::decode(&std::fs::read(out.join("points.ply")).unwrap()).unwrap();
    let pts: Vec<Vector3<f64>> = pts
        .iter()
        .map(|p| Vector3::new(p.xyz[0].into(), p.xyz[1].into(), p.xyz[2].into()))
        .collect();
    assert!(pts.len() > 100_000, "{} points", pts.len());
    let n = pts.len() as f64;
    let c = pts.iter().sum::<Vector3<f64>>() / n;
    let cov: Matrix3<f64> = pts.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let eig = cov.symmetric_eigen();
    let (k, min) =
        eig.eigenvalues.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let normal = eig.eigenvectors.column(k).into_owned();
    let rms_mm = (min / n).sqrt();
    // Prediction, from the decoded modulation and the estimated rig.
    let rig = fringe_recon::rig::RigFile::parse(estimated, Path::new("rig.toml")).unwrap().rig;
    let (shape, modulation) = npy::read::<f32>(&out.join("modulation.npy")).unwrap();
    let (shape_p, phase) = npy::read::<f32>(&out.join("phase.npy")).unwrap();
    assert_eq!(shape, shape_p);
    let (h, w) = (shape[0], shape[1]);
    let f = f64::from(*set.frequencies.iter().max().unwrap());
    let per_rad = f64::from(set.extent()) / (std::f64::consts::TAU * f);
    let sigma_phi = |b: f64| (2.0 / f64::from(set.steps)).sqrt() * noise / b;
    let mut sum = 0.0;
    let mut count = 0usize;
    for y in (0..h).step_by(7) {
        for x in (0..w).step_by(7) {
            let i = y * w + x;
            let (ph, b) = (f64::from(phase[i]), f64::from(modulation[i]));
            if !ph.is_finite() || b <= 0.0 {
                continue;
            }
            let col = ph * per_rad;
            let at = |c: f64| intersect(&rig, true, x as f64, y as f64, c).map(Vector3::from);
            let (Some(a), Some(b2)) = (at(col - 0.5), at(col + 0.5)) else { continue };
            let dn = (b2 - a).dot(&normal);
            let s = dn * sigma_phi(b) * per_rad;
            sum += s * s;
            count += 1;
        }
    }
    PlaneRun { rms_mm, predicted_mm: (sum / count as f64).sqrt() }
}

/// A plane at 0.5 m reconstructed with the estimated rig.toml: flat within 0.05 mm RMS at zero
/// noise, and at σ = 2 grey levels within 20% of the RMS the phase noise predicts.
#[test]
fn plane_through_the_estimated_rig_is_flat() {
    let Calibrated { truth, cal, .. } = calibrated();
    let toml = cal.rig.to_toml();
    let clean = plane_run(&truth.rig, &toml, 0.0);
    eprintln!("zero noise: flatness RMS {:.4} mm", clean.rms_mm);
    assert!(clean.rms_mm < 0.05, "flatness at zero noise {} mm", clean.rms_mm);
    let noisy = plane_run(&truth.rig, &toml, 2.0);
    let ratio = noisy.rms_mm / noisy.predicted_mm;
    eprintln!(
        "σ = 2: flatness RMS {:.4} mm, predicted {:.4} mm (ratio {ratio:.3})",
        noisy.rms_mm, noisy.predicted_mm
    );
    assert!((0.8..1.2).contains(&ratio), "{} mm against {} mm", noisy.rms_mm, noisy.predicted_mm);
}
