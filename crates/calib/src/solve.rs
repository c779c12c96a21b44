//! Camera calibration (Zhang, then Levenberg–Marquardt) and the joint camera–projector bundle
//! adjustment.
//!
//! Parameter layout of the joint problem: `[camera 9][projector 9][stereo 6][view 6 × n]`,
//! where a view's pose maps the board into the camera (`X_c = R_v X_b + t_v`) and the stereo
//! pose maps the camera into the projector (`X_p = R_s X_c + t_s`, the `rig.toml` pose). The
//! residuals are the reprojection errors of every corner in the camera and, where the fringes
//! gave it, in the projector: both devices' corners pull on the shared board poses.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::lm::{self, Fit};
use crate::model::{self, DistortionModel, INTRINSICS, POSE};
use crate::zhang::{self, Degeneracy, ZhangError};

/// The corners of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCorners {
    /// Camera pixel coordinates of every board corner (board order).
    pub camera: Vec<[f64; 2]>,
    /// Projector coordinates of every corner (NaN where not decoded); `None` for a
    /// camera-only view.
    pub projector: Option<Vec<[f64; 2]>>,
}

/// Result of a calibration.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Camera intrinsics vector.
    pub camera: [f64; INTRINSICS],
    /// Their standard deviations.
    pub camera_std: [f64; INTRINSICS],
    /// Projector intrinsics vector (when views had projector corners).
    pub projector: Option<[f64; INTRINSICS]>,
    /// Their standard deviations.
    pub projector_std: [f64; INTRINSICS],
    /// Camera-to-projector pose vector.
    pub stereo: Option<[f64; POSE]>,
    /// Its standard deviations (rotation vector rad, translation mm).
    pub stereo_std: [f64; POSE],
    /// Board-to-camera pose vector of every view.
    pub views: Vec<[f64; POSE]>,
    /// Camera residuals (projected − detected) per view and corner, pixels.
    pub camera_residuals: Vec<Vec<[f64; 2]>>,
    /// Projector residuals per view and corner (NaN where the corner was not decoded).
    pub projector_residuals: Vec<Option<Vec<[f64; 2]>>>,
    /// Whether the optimiser converged.
    pub converged: bool,
}

fn board_point(board: &[[f64; 2]], k: usize) -> Vector3<f64> {
    Vector3::new(board[k][0], board[k][1], 0.0)
}

/// Intrinsics and per-view poses from Zhang's closed form on `image` corners (per view).
fn closed_form(
    device: &'static str,
    board: &[[f64; 2]],
    image: &[&[[f64; 2]]],
) -> Result<([f64; INTRINSICS], Vec<[f64; POSE]>), ZhangError> {
    closed_form_inner(board, image).map_err(|e| ZhangError { device, ..e })
}

fn closed_form_inner(
    board: &[[f64; 2]],
    image: &[&[[f64; 2]]],
) -> Result<([f64; INTRINSICS], Vec<[f64; POSE]>), ZhangError> {
    let hs: Vec<Matrix3<f64>> = image
        .iter()
        .map(|pts| {
            let (b, i): (Vec<[f64; 2]>, Vec<[f64; 2]>) = board
                .iter()
                .zip(pts.iter())
                .filter(|(_, p)| p[0].is_finite() && p[1].is_finite())
                .map(|(b, p)| (*b, *p))
                .unzip();
            zhang::homography(&b, &i).ok_or(ZhangError::from(Degeneracy::TooFewCorners))
        })
        .collect::<Result<_, _>>()?;
    let all: Vec<[f64; 2]> =
        image.iter().flat_map(|v| v.iter().copied()).filter(|p| p[0].is_finite()).collect();
    let k = zhang::intrinsics_normalised(&hs, &all)?;
    let poses: Vec<[f64; POSE]> = hs
        .iter()
        .map(|h| {
            let (r, t) = zhang::extrinsics(k, h);
            model::pose_vector(&r, &t)
        })
        .collect();
    check_orientations(&poses)?;
    let mut v = [0.0; INTRINSICS];
    v[..4].copy_from_slice(&k);
    Ok((v, poses))
}

/// Refuses a set of views whose boards are all (nearly) parallel.
fn check_orientations(poses: &[[f64; POSE]]) -> Result<(), ZhangError> {
    let normals: Vec<Vector3<f64>> =
        poses.iter().map(|p| model::rotation(p) * Vector3::z()).collect();
    let spread =
        normals.iter().flat_map(|a| normals.iter().map(move |b| a.angle(b))).fold(0.0f64, f64::max);
    if spread.to_degrees() < 5.0 {
        return Err(Degeneracy::Parallel { spread_deg: spread.to_degrees() }.into());
    }
    Ok(())
}

/// Calibrates the camera alone; returns the intrinsics, their standard deviations and the
/// poses. `model` picks the free distortion terms.
pub fn calibrate_camera(
    board: &[[f64; 2]],
    views: &[Vec<[f64; 2]>],
    model: DistortionModel,
) -> Result<(Fit, usize), ZhangError> {
    let refs: Vec<&[[f64; 2]]> = views.iter().map(Vec::as_slice).collect();
    let (k, poses) = closed_form("camera", board, &refs)?;
    let mut start = k.to_vec();
    for p in &poses {
        start.extend_from_slice(p);
    }
    let mut fixed = vec![false; start.len()];
    for (i, free) in model.free().iter().enumerate() {
        fixed[4 + i] = !free;
    }
    let m = 2 * views.iter().map(Vec::len).sum::<usize>();
    let f = |p: &[f64], out: &mut [f64]| {
        let mut o = 0;
        for (v, pts) in views.iter().enumerate() {
            let pose = &p[INTRINSICS + POSE * v..INTRINSICS + POSE * (v + 1)];
            for (k, obs) in pts.iter().enumerate() {
                let x = model::transform(pose, &board_point(board, k));
                let q = model::project(&p[..INTRINSICS], &x).unwrap_or([f64::NAN; 2]);
                out[o] = q[0] - obs[0];
                out[o + 1] = q[1] - obs[1];
                o += 2;
            }
        }
    };
    Ok((lm::fit(start, &fixed, m, &f), views.len()))
}

/// The mean of rotations (chordal L2: the sum's nearest rotation).
fn mean_rotation(rs: &[Rotation3<f64>]) -> Rotation3<f64> {
    let sum: Matrix3<f64> = rs.iter().map(|r| r.into_inner()).sum();
    Rotation3::from_matrix(&sum)
}

/// Calibrates camera and projector jointly. Views with `projector: None` constrain the camera
/// only; at least three views with projector corners are needed for the projector.
pub fn calibrate_stereo(
    board: &[[f64; 2]],
    views: &[ViewCorners],
    camera_model: DistortionModel,
    projector_model: DistortionModel,
) -> Result<Solution, ZhangError> {
    let cam_views: Vec<Vec<[f64; 2]>> = views.iter().map(|v| v.camera.clone()).collect();
    let (cam_fit, n) = calibrate_camera(board, &cam_views, camera_model)?;
    let with_proj: Vec<usize> = (0..n).filter(|&v| views[v].projector.is_some()).collect();
    if with_proj.len() < 3 {
        return Ok(camera_only(cam_fit, n));
    }
    let proj_refs: Vec<&[[f64; 2]]> =
        with_proj.iter().map(|&v| views[v].projector.as_deref().expect("checked")).collect();
    let (pk, ppose) = closed_form("projector", board, &proj_refs)?;
    // Stereo pose: R_s = R_p R_cᵀ, t_s = t_p − R_s t_c, averaged over the views.
    let cam_pose = |v: usize| &cam_fit.params[INTRINSICS + POSE * v..INTRINSICS + POSE * (v + 1)];
    let rs: Vec<Rotation3<f64>> = with_proj
        .iter()
        .zip(&ppose)
        .map(|(&v, pp)| model::rotation(pp) * model::rotation(cam_pose(v)).inverse())
        .collect();
    let r_s = mean_rotation(&rs);
    let t_s = with_proj.iter().zip(&ppose).fold(Vector3::zeros(), |acc, (&v, pp)| {
        let c = cam_pose(v);
        acc + (Vector3::new(pp[3], pp[4], pp[5]) - r_s * Vector3::new(c[3], c[4], c[5]))
    }) / with_proj.len() as f64;
    let mut start = cam_fit.params[..INTRINSICS].to_vec();
    start.extend_from_slice(&pk);
    start.extend_from_slice(&model::pose_vector(&r_s, &t_s));
    for v in 0..n {
        start.extend_from_slice(cam_pose(v));
    }
    let mut fixed = vec![false; start.len()];
    for (i, free) in camera_model.free().iter().enumerate() {
        fixed[4 + i] = !free;
    }
    for (i, free) in projector_model.free().iter().enumerate() {
        fixed[INTRINSICS + 4 + i] = !free;
    }
    let m = residual_count(views);
    let f = |p: &[f64], out: &mut [f64]| joint_residuals(board, views, p, [1.0, 1.0], out);
    // First the projector and the stereo pose alone (camera and boards held), then all.
    let mut held = vec![true; start.len()];
    held[INTRINSICS..VIEWS].copy_from_slice(&fixed[INTRINSICS..VIEWS]);
    let first = lm::fit(start, &held, m, &f);
    let fit = lm::fit(first.params, &fixed, m, &f);
    // Maximum likelihood weighs each device's residuals by the inverse of its noise: the
    // corners of the camera and those decoded from the fringes are not equally precise.
    // Their RMS at the first optimum estimates both; the fit is repeated with those weights.
    let weights = device_weights(views, &fit.residuals);
    let g = |p: &[f64], out: &mut [f64]| joint_residuals(board, views, p, weights, out);
    let mut fit = lm::fit(fit.params, &fixed, m, &g);
    f(&fit.params, &mut fit.residuals);
    Ok(unpack(&fit, board, views))
}

/// Weights `[camera, projector]` of the residuals: the inverse of each device's RMS, scaled
/// so the camera's is 1.
fn device_weights(views: &[ViewCorners], residuals: &[f64]) -> [f64; 2] {
    let (mut sums, mut counts) = ([0.0; 2], [0usize; 2]);
    let mut o = 0;
    for view in views {
        let nc = 2 * view.camera.len();
        let np = 2 * view
            .projector
            .as_ref()
            .map_or(0, |p| p.iter().filter(|q| q[0].is_finite()).count());
        for (d, n) in [(0, nc), (1, np)] {
            sums[d] += residuals[o..o + n].iter().map(|r| r * r).sum::<f64>();
            counts[d] += n;
            o += n;
        }
    }
    let rms = |d: usize| (sums[d] / counts[d].max(1) as f64).sqrt();
    let (c, p) = (rms(0), rms(1));
    if !(c > 0.0 && p > 0.0 && c.is_finite() && p.is_finite()) {
        return [1.0, 1.0];
    }
    [1.0, c / p]
}

/// Number of residuals of the joint problem.
fn residual_count(views: &[ViewCorners]) -> usize {
    views
        .iter()
        .map(|v| {
            let proj =
                v.projector.as_ref().map_or(0, |p| p.iter().filter(|q| q[0].is_finite()).count());
            2 * (v.camera.len() + proj)
        })
        .sum()
}

const STEREO: usize = 2 * INTRINSICS;
const VIEWS: usize = STEREO + POSE;

/// Residuals of the joint problem, camera corners first per view, then its projector corners,
/// each device's scaled by its weight.
fn joint_residuals(
    board: &[[f64; 2]],
    views: &[ViewCorners],
    p: &[f64],
    weights: [f64; 2],
    out: &mut [f64],
) {
    let cam = &p[..INTRINSICS];
    let proj = &p[INTRINSICS..STEREO];
    let stereo = &p[STEREO..VIEWS];
    let mut o = 0;
    for (v, view) in views.iter().enumerate() {
        let pose = &p[VIEWS + POSE * v..VIEWS + POSE * (v + 1)];
        let r = model::rotation(pose);
        let t = Vector3::new(pose[3], pose[4], pose[5]);
        for (k, obs) in view.camera.iter().enumerate() {
            let x = r * board_point(board, k) + t;
            let q = model::project(cam, &x).unwrap_or([f64::NAN; 2]);
            out[o] = weights[0] * (q[0] - obs[0]);
            out[o + 1] = weights[0] * (q[1] - obs[1]);
            o += 2;
        }
        if let Some(pp) = &view.projector {
            for (k, obs) in pp.iter().enumerate() {
                if !obs[0].is_finite() {
                    continue;
                }
                let x = model::transform(stereo, &(r * board_point(board, k) + t));
                let q = model::project(proj, &x).unwrap_or([f64::NAN; 2]);
                out[o] = weights[1] * (q[0] - obs[0]);
                out[o + 1] = weights[1] * (q[1] - obs[1]);
                o += 2;
            }
        }
    }
}

fn camera_only(fit: Fit, n: usize) -> Solution {
    let residuals = fit.residuals.chunks(2).map(|r| [r[0], r[1]]).collect::<Vec<_>>();
    let per_view = residuals.len() / n.max(1);
    Solution {
        camera: std::array::from_fn(|i| fit.params[i]),
        camera_std: std::array::from_fn(|i| fit.std_dev[i]),
        projector: None,
        projector_std: [0.0; INTRINSICS],
        stereo: None,
        stereo_std: [0.0; POSE],
        views: (0..n)
            .map(|v| std::array::from_fn(|i| fit.params[INTRINSICS + POSE * v + i]))
            .collect(),
        camera_residuals: residuals.chunks(per_view.max(1)).map(<[_]>::to_vec).collect(),
        projector_residuals: vec![None; n],
        converged: fit.converged,
    }
}

fn unpack(fit: &Fit, board: &[[f64; 2]], views: &[ViewCorners]) -> Solution {
    let p = &fit.params;
    let mut cam_res = Vec::new();
    let mut proj_res = Vec::new();
    let mut o = 0;
    let r = &fit.residuals;
    for view in views {
        let c: Vec<[f64; 2]> =
            (0..view.camera.len()).map(|k| [r[o + 2 * k], r[o + 2 * k + 1]]).collect();
        o += 2 * view.camera.len();
        cam_res.push(c);
        proj_res.push(view.projector.as_ref().map(|pp| {
            pp.iter()
                .map(|obs| {
                    if obs[0].is_finite() {
                        o += 2;
                        [r[o - 2], r[o - 1]]
                    } else {
                        [f64::NAN; 2]
                    }
                })
                .collect()
        }));
    }
    debug_assert_eq!(board.len(), views.first().map_or(0, |v| v.camera.len()));
    Solution {
        camera: std::array::from_fn(|i| p[i]),
        camera_std: std::array::from_fn(|i| fit.std_dev[i]),
        projector: Some(std::array::from_fn(|i| p[INTRINSICS + i])),
        projector_std: std::array::from_fn(|i| fit.std_dev[INTRINSICS + i]),
        stereo: Some(std::array::from_fn(|i| p[STEREO + i])),
        stereo_std: std::array::from_fn(|i| fit.std_dev[STEREO + i]),
        views: (0..views.len()).map(|v| std::array::from_fn(|i| p[VIEWS + POSE * v + i])).collect(),
        camera_residuals: cam_res,
        projector_residuals: proj_res,
        converged: fit.converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact projections of a board in five poses through a known camera give it back.
    #[test]
    fn camera_from_exact_corners() {
        let truth = [2700.0, 2690.0, 643.0, 509.0, -0.06, 0.03, 0.0, 0.0, 0.0];
        let board: Vec<[f64; 2]> =
            (0..7).flat_map(|j| (0..9).map(move |i| [i as f64 * 20.0, j as f64 * 20.0])).collect();
        let views: Vec<Vec<[f64; 2]>> = (0..5)
            .map(|v| {
                let a = v as f64;
                let r = Rotation3::from_euler_angles(
                    0.3 * (a - 2.0) / 2.0,
                    0.4 * ((a * 1.3).sin()),
                    0.05 * a,
                );
                let t = Vector3::new(-80.0 + 5.0 * a, -60.0, 500.0 + 20.0 * a);
                board
                    .iter()
                    .map(|b| {
                        model::project(&truth, &(r * Vector3::new(b[0], b[1], 0.0) + t)).unwrap()
                    })
                    .collect()
            })
            .collect();
        let (fit, _) = calibrate_camera(&board, &views, DistortionModel::Radial2).unwrap();
        for i in 0..6 {
            assert!(
                (fit.params[i] - truth[i]).abs() < 1e-3 * truth[i].abs().max(1.0),
                "{i}: {:?}",
                &fit.params[..9]
            );
        }
    }
}
