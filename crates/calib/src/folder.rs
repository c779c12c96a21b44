//! A calibration folder, end to end: board, poses, detection, decoding, the joint fit, and
//! the checks of the result on the board's own fringes.

use std::path::{Path, PathBuf};

use fringe_recon::rig::{Addressing, Rig, RigFile};
use fringe_recon::triangulate::intersect;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use crate::CalibError;
use crate::board::{Board, BoardKind};
use crate::detect::{self, Image};
use crate::model::{self, DistortionModel};
use crate::projector::{self, DecodeOptions, ProjectorMaps};
use crate::solve::{self, Solution, ViewCorners};

/// One pose folder.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseInput {
    /// Folder name (the pose's name in messages and the report).
    pub name: String,
    /// `board.png`.
    pub board: PathBuf,
    /// `vertical/` and `horizontal/` capture folders, when both exist.
    pub fringes: Option<(PathBuf, PathBuf)>,
}

/// An opened calibration folder.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The board.
    pub board: Board,
    /// The poses, sorted by name.
    pub poses: Vec<PoseInput>,
    /// Sub-folders that are not poses (no `board.png`), for the report.
    pub ignored: Vec<String>,
}

/// How to calibrate.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibOptions {
    /// Camera distortion terms estimated.
    pub camera_model: DistortionModel,
    /// Projector distortion terms estimated.
    pub projector_model: DistortionModel,
    /// Decoding of the fringe folders (threshold, addressing).
    pub decode: DecodeOptions,
    /// Drop poses whose board is not found instead of refusing the folder.
    pub skip_failed: bool,
}

impl Default for CalibOptions {
    fn default() -> Self {
        Self {
            camera_model: DistortionModel::RadialTangential,
            projector_model: DistortionModel::RadialTangential,
            decode: DecodeOptions::default(),
            skip_failed: false,
        }
    }
}

/// Per-pose results.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseResult {
    /// The pose folder's name.
    pub name: String,
    /// Detected camera corners (board order).
    pub camera: Vec<[f64; 2]>,
    /// Decoded projector corners (NaN where not decoded), if the pose has fringes.
    pub projector: Option<Vec<[f64; 2]>>,
    /// Board-to-camera pose `[rx, ry, rz, tx, ty, tz]`.
    pub board_pose: [f64; 6],
    /// Camera residuals per corner (projected − detected), pixels.
    pub camera_residuals: Vec<[f64; 2]>,
    /// Projector residuals per corner, pixels.
    pub projector_residuals: Option<Vec<[f64; 2]>>,
    /// RMS distance of the board's points triangulated from its fringes to their best plane, mm.
    pub flatness_rms_mm: Option<f64>,
    /// Distance between the first and last board corner triangulated from the fringes, minus
    /// the board's, relative.
    pub scale_error: Option<f64>,
}

/// A finished calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The rig file to write.
    pub rig: RigFile,
    /// Standard deviations of `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`, camera.
    pub camera_std: [f64; 9],
    /// The same for the projector.
    pub projector_std: [f64; 9],
    /// Standard deviations of the stereo pose `[rx, ry, rz (rad), tx, ty, tz (mm)]`.
    pub stereo_std: [f64; 6],
    /// Per-pose results, in folder order.
    pub poses: Vec<PoseResult>,
    /// The board.
    pub board: Board,
    /// Warnings (poses dropped, weak coverage, ...).
    pub warnings: Vec<String>,
    /// Whether the optimiser converged.
    pub converged: bool,
    /// Camera image size.
    pub camera_size: (usize, usize),
}

/// Fewest usable poses.
pub const MIN_POSES: usize = 3;

impl CalibFolder {
    /// Opens `dir`: its board (`calib.toml`, or `board` when given) and its pose folders (any
    /// sub-folder, or symlink to one, holding `board.png`; sorted by name).
    pub fn open(dir: &Path, board: Option<Board>) -> Result<Self, CalibError> {
        if !dir.is_dir() {
            return Err(CalibError::Input {
                path: dir.to_owned(),
                message: "is not a folder".into(),
            });
        }
        let board = match board {
            Some(b) => b,
            None => Board::load(dir)?,
        };
        let entries = std::fs::read_dir(dir)
            .map_err(|source| CalibError::Io { path: dir.to_owned(), source })?;
        let mut names: Vec<String> = entries
            .filter_map(Result::ok)
            .filter(|e| e.path().is_dir())
            .filter_map(|e| e.file_name().into_string().ok())
            .collect();
        names.sort();
        let mut poses = Vec::new();
        let mut ignored = Vec::new();
        for name in names {
            let p = dir.join(&name);
            let png = p.join("board.png");
            if !png.is_file() {
                if name != "truth" {
                    ignored.push(name);
                }
                continue;
            }
            let (v, h) = (p.join("vertical"), p.join("horizontal"));
            let fringes = (v.join("capture.toml").is_file() && h.join("capture.toml").is_file())
                .then_some((v, h));
            poses.push(PoseInput { name, board: png, fringes });
        }
        if poses.len() < MIN_POSES {
            return Err(CalibError::TooFewPoses {
                dir: dir.to_owned(),
                usable: poses.len(),
                detail: "pose folders with a board.png".into(),
            });
        }
        Ok(Self { dir: dir.to_owned(), board, poses, ignored })
    }
}

/// Reads an 8- or 16-bit grey (or colour, converted) image as grey levels of 0–255.
pub fn read_image(path: &Path) -> Result<Image, CalibError> {
    let img = image::open(path)
        .map_err(|e| CalibError::Input { path: path.to_owned(), message: e.to_string() })?;
    let g = img.to_luma32f();
    let (w, h) = g.dimensions();
    Ok(Image {
        width: w as usize,
        height: h as usize,
        data: g.into_raw().into_iter().map(|v| v * 255.0).collect(),
    })
}

/// What one pose gave before the fit.
struct Observed {
    camera: Vec<[f64; 2]>,
    maps: Option<ProjectorMaps>,
    projector: Option<Vec<[f64; 2]>>,
}

/// A pose's observations and its image size, or why it cannot be used.
type Observation = Result<(Observed, (usize, usize)), CalibError>;

/// Detects the board and decodes the fringes of `pose`.
fn observe(pose: &PoseInput, board: &Board, decode: &DecodeOptions) -> Observation {
    let img = read_image(&pose.board)?;
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let camera = match board.kind {
        BoardKind::Checkerboard => detect::detect_checkerboard(&img, cols, rows),
        BoardKind::Circles => crate::circles::detect_circles(&img, cols, rows),
    }
    .map_err(|e| CalibError::Pose { pose: pose.name.clone(), message: e.to_string() })?;
    let maps = match &pose.fringes {
        Some((v, h)) => {
            let maps = projector::decode_pose(v, h, decode)?;
            if (maps.width, maps.height) != (img.width, img.height) {
                return Err(CalibError::Pose {
                    pose: pose.name.clone(),
                    message: format!(
                        "fringe images are {}x{} but board.png is {}x{}",
                        maps.width, maps.height, img.width, img.height
                    ),
                });
            }
            Some(maps)
        }
        None => None,
    };
    Ok((Observed { camera, maps, projector: None }, (img.width, img.height)))
}

/// The projector corners of every observed pose with fringes, the local homographies fitted
/// in camera pixels undistorted by `camera` (an intrinsics vector).
fn projector_corners(used: &mut [(&PoseInput, Observed)], board: &Board, camera: &[f64]) {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let undistort = |p: [f64; 2]| model::undistort_pixel(camera, p);
    used.par_iter_mut().for_each(|(_, o)| {
        if let Some(maps) = &o.maps {
            let spacing = spacing(&o.camera, cols, rows);
            o.projector =
                Some(projector::projector_corners(maps, &o.camera, spacing, Some(&undistort)));
        }
    });
}

/// Median neighbour spacing of a corner grid, pixels.
fn spacing(c: &[[f64; 2]], cols: usize, rows: usize) -> f64 {
    let mut d = Vec::new();
    for j in 0..rows {
        for i in 0..cols - 1 {
            let (a, b) = (c[j * cols + i], c[j * cols + i + 1]);
            d.push((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// Calibrates an opened folder.
pub fn calibrate(folder: &CalibFolder, opts: &CalibOptions) -> Result<Calibration, CalibError> {
    let board = &folder.board;
    let results: Vec<Observation> =
        folder.poses.iter().map(|p| observe(p, board, &opts.decode)).collect();
    let mut warnings = Vec::new();
    let mut used = Vec::new();
    let mut size: Option<(usize, usize)> = None;
    for (pose, r) in folder.poses.iter().zip(results) {
        match r {
            Ok((o, s)) => {
                if let Some(z) = size.filter(|&z| z != s) {
                    return Err(CalibError::Pose {
                        pose: pose.name.clone(),
                        message: format!(
                            "board.png is {}x{}, other poses {}x{}",
                            s.0, s.1, z.0, z.1
                        ),
                    });
                }
                size = Some(s);
                used.push((pose, o));
            }
            Err(CalibError::Pose { pose: name, message }) if opts.skip_failed => {
                warnings.push(format!("{name}: dropped: {message}"));
            }
            Err(CalibError::Pose { pose: name, message }) => {
                return Err(CalibError::Pose {
                    pose: name,
                    message: format!(
                        "{message}; retake the pose or remove its folder (or pass --skip-failed)"
                    ),
                });
            }
            Err(e) => return Err(e),
        }
    }
    if used.len() < MIN_POSES {
        return Err(CalibError::TooFewPoses {
            dir: folder.dir.clone(),
            usable: used.len(),
            detail: "poses whose board was found".into(),
        });
    }
    let size = size.expect("at least one pose");
    for name in &folder.ignored {
        warnings.push(format!("{name}: not a pose (no board.png), ignored"));
    }
    let points = board.points();
    // The camera alone first: its distortion straightens the local homographies of the
    // projector corners.
    let cam_views: Vec<Vec<[f64; 2]>> = used.iter().map(|(_, o)| o.camera.clone()).collect();
    let (cam_fit, _) = solve::calibrate_camera(&points, &cam_views, opts.camera_model)?;
    projector_corners(&mut used, board, &cam_fit.params[..model::INTRINSICS]);
    let views: Vec<ViewCorners> = used
        .iter()
        .map(|(_, o)| ViewCorners { camera: o.camera.clone(), projector: o.projector.clone() })
        .collect();
    let sol = solve::calibrate_stereo(&points, &views, opts.camera_model, opts.projector_model)?;
    let pattern = used.iter().find_map(|(_, o)| o.maps.as_ref().map(|m| m.pattern));
    let rig = build_rig(&sol, size, pattern, opts.decode.addressing)?;
    let poses: Vec<PoseResult> = used
        .par_iter()
        .enumerate()
        .map(|(v, (pose, o))| pose_result(pose, o, v, &sol, rig.as_ref().map(|r| &r.rig), board))
        .collect();
    let Some(rig) = rig else {
        return Err(CalibError::NoProjector { dir: folder.dir.clone() });
    };
    warnings.extend(rig.warnings.iter().cloned());
    Ok(Calibration {
        rig,
        camera_std: sol.camera_std,
        projector_std: sol.projector_std,
        stereo_std: sol.stereo_std,
        poses,
        board: board.clone(),
        warnings,
        converged: sol.converged,
        camera_size: size,
    })
}

/// The rig file of a solution (`None` without a projector).
fn build_rig(
    sol: &Solution,
    size: (usize, usize),
    pattern: Option<(u32, u32)>,
    addressing: Addressing,
) -> Result<Option<RigFile>, CalibError> {
    let (Some(p), Some(s), Some(pattern)) = (sol.projector, sol.stereo, pattern) else {
        return Ok(None);
    };
    let columns = (f64::from(pattern.0) * addressing.column_scale()) as u32;
    let rig = Rig {
        camera: model::intrinsics(&sol.camera, size.0 as u32, size.1 as u32),
        projector: model::intrinsics(&p, columns, pattern.1),
        pose: model::rig_pose(&s),
        reference_plane: None,
    };
    let file = RigFile { rig, addressing: Some(addressing), response: None, warnings: vec![] };
    // Through the reader, so the checks a user's reconstruction will apply run now.
    let checked =
        RigFile::parse(&file.to_toml(), Path::new("rig.toml")).map_err(CalibError::Implausible)?;
    Ok(Some(checked))
}

fn pose_result(
    pose: &PoseInput,
    o: &Observed,
    v: usize,
    sol: &Solution,
    rig: Option<&Rig>,
    board: &Board,
) -> PoseResult {
    let (flatness, scale) = match (rig, &o.maps, &o.projector) {
        (Some(rig), Some(maps), Some(pc)) => {
            (flatness(rig, maps, &o.camera, board), scale_error(rig, &o.camera, pc, board))
        }
        _ => (None, None),
    };
    PoseResult {
        name: pose.name.clone(),
        camera: o.camera.clone(),
        projector: o.projector.clone(),
        board_pose: sol.views[v],
        camera_residuals: sol.camera_residuals[v].clone(),
        projector_residuals: sol.projector_residuals[v].clone(),
        flatness_rms_mm: flatness,
        scale_error: scale,
    }
}

/// RMS distance to their best plane of the board points triangulated (camera ray against the
/// plane of the decoded projector column) inside the corner grid, mm.
///
/// Pixels on black squares have a few times less modulation than white ones and are noisier;
/// pixels whose fringe order was decoded wrongly lie a whole fringe pitch (millimetres) off the
/// board. Both would make the figure about the decoder, not the calibration, so the plane is fitted
/// robustly ([`robust_plane_rms`]) to the pixels whose modulation is at least half the window's
/// brightest.
fn flatness(rig: &Rig, maps: &ProjectorMaps, corners: &[[f64; 2]], board: &Board) -> Option<f64> {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let quad =
        [corners[0], corners[cols - 1], corners[cols * rows - 1], corners[cols * (rows - 1)]];
    let (x0, x1) = quad.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[0]), a.1.max(p[0])));
    let (y0, y1) = quad.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[1]), a.1.max(p[1])));
    let xs = x0.ceil().max(0.0) as usize..=(x1.floor().max(0.0) as usize).min(maps.width - 1);
    let ys = y0.ceil().max(0.0) as usize..=(y1.floor().max(0.0) as usize).min(maps.height - 1);
    let pixels: Vec<usize> = ys
        .flat_map(|y| xs.clone().map(move |x| y * maps.width + x))
        .filter(|&i| inside(&quad, [(i % maps.width) as f64, (i / maps.width) as f64]))
        .filter(|&i| maps.column[i].is_finite())
        .collect();
    let mut b: Vec<f32> = pixels.iter().map(|&i| maps.modulation[i]).collect();
    b.sort_by(f32::total_cmp);
    let bright = *b.get(b.len() * 95 / 100)?;
    let pts: Vec<Vector3<f64>> = pixels
        .par_iter()
        .filter(|&&i| maps.modulation[i] >= 0.5 * bright)
        .filter_map(|&i| {
            let (x, y) = ((i % maps.width) as f64, (i / maps.width) as f64);
            intersect(rig, true, x, y, f64::from(maps.column[i])).map(Vector3::from)
        })
        .collect();
    robust_plane_rms(&pts)
}

/// RMS distance of `pts` to their least-squares plane.
pub fn plane_rms(pts: &[Vector3<f64>]) -> Option<f64> {
    fit_plane(pts).map(|(_, _, rms)| rms)
}

/// The least-squares plane of `pts` (centroid, unit normal) and the RMS distance to it.
fn fit_plane(pts: &[Vector3<f64>]) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    if pts.len() < 10 {
        return None;
    }
    let n = pts.len() as f64;
    let c = pts.iter().sum::<Vector3<f64>>() / n;
    let cov: Matrix3<f64> = pts.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let eig = cov.symmetric_eigen();
    let (k, min) =
        eig.eigenvalues.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1))?;
    let normal = eig.eigenvectors.column(k).into_owned();
    Some((c, normal, (min.max(0.0) / n).sqrt()))
}

/// RMS distance of `pts` to their plane after dropping gross outliers: points farther than 5
/// robust standard deviations (1.4826 × the median absolute distance) from the plane, refitted
/// until none is dropped.
pub fn robust_plane_rms(pts: &[Vector3<f64>]) -> Option<f64> {
    let mut kept: Vec<Vector3<f64>> = pts.to_vec();
    for _ in 0..10 {
        let (c, normal, rms) = fit_plane(&kept)?;
        let d: Vec<f64> = kept.iter().map(|p| (p - c).dot(&normal).abs()).collect();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let limit = 5.0 * 1.4826 * sorted[sorted.len() / 2];
        let inliers: Vec<Vector3<f64>> =
            kept.iter().zip(&d).filter(|(_, d)| **d <= limit).map(|(p, _)| *p).collect();
        if inliers.len() == kept.len() {
            return Some(rms);
        }
        kept = inliers;
    }
    fit_plane(&kept).map(|(_, _, rms)| rms)
}

fn inside(quad: &[[f64; 2]; 4], p: [f64; 2]) -> bool {
    let mut sign = 0.0;
    for k in 0..4 {
        let (a, b) = (quad[k], quad[(k + 1) % 4]);
        let c = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        if sign == 0.0 {
            sign = c.signum();
        } else if c.signum() != sign && c != 0.0 {
            return false;
        }
    }
    true
}

/// Relative error of the triangulated distance between the board's first and last corner.
fn scale_error(rig: &Rig, cam: &[[f64; 2]], proj: &[[f64; 2]], board: &Board) -> Option<f64> {
    let last = cam.len() - 1;
    let at = |k: usize| {
        let q = proj[k];
        q[0].is_finite().then(|| intersect(rig, true, cam[k][0], cam[k][1], q[0])).flatten()
    };
    let (a, b) = (at(0)?, at(last)?);
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let s = board.pitch();
    let want = (f64::from(board.cols - 1) * s).hypot(f64::from(board.rows - 1) * s);
    Some(d / want - 1.0)
}
