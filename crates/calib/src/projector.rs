//! The projector as an inverse camera: where each board corner sits in the pattern.
//!
//! A pose's `vertical/` and `horizontal/` capture folders are decoded to absolute phase by the
//! reconstruction library's plan, giving every lit camera pixel its projector column
//! `x = Φ / (2π f) · W` and row `y = Φ / (2π f) · H`. A corner sits at a sub-pixel camera
//! position between pixels and on the edge of a dark square, so its projector coordinates are
//! not read off one pixel: as Moreno & Taubin ("Simple, accurate, and robust projector-camera
//! calibration", 2012) do, a homography camera → projector is fitted to the decoded pixels
//! around the corner (a plane seen by two pinholes is exactly a homography; lens distortion
//! is negligible over the window) and evaluated at the corner.
//!
//! **Diamond DMD addressing.** The DLP4500 shows 912 columns of diamond pixels, each twice as
//! wide as a row is tall. In native addressing the projector's columns are those 912 (so
//! `fx ≈ fy / 2`); in doubled addressing every diamond column counts twice (1824 columns,
//! `fx ≈ fy`, as SLStudio calibrates). The decoded column is scaled accordingly.

use std::path::Path;

use fringe_recon::Orientation;
use fringe_recon::pipeline::{self, NoProgress, ReconstructOptions};
use nalgebra::{Matrix3, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::CalibError;
use crate::zhang;

pub use fringe_recon::rig::Addressing;

/// Decoded projector coordinates per camera pixel (NaN where not decoded).
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectorMaps {
    /// Camera width.
    pub width: usize,
    /// Camera height.
    pub height: usize,
    /// Projector column (in the chosen addressing).
    pub column: Vec<f32>,
    /// Projector row.
    pub row: Vec<f32>,
    /// Pattern size in native pixels `(columns, rows)`.
    pub pattern: (u32, u32),
    /// Modulation of the vertical fringes (the flatness check weighs by it).
    pub modulation: Vec<f32>,
}

/// What a pose's fringe folders need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecodeOptions {
    /// Minimum modulation `B` (grey levels) for a decoded pixel.
    pub min_modulation: f32,
    /// Projector column addressing.
    pub addressing: Addressing,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        Self { min_modulation: 4.0, addressing: Addressing::Native }
    }
}

/// One decoded fringe folder: coordinate map, pattern size, orientation, modulation, image
/// width and height.
type OneFolder = (Vec<f32>, (u32, u32), Orientation, Vec<f32>, usize, usize);

/// Decodes one fringe folder into `(coordinate map, pattern extent, orientation, modulation)`.
fn decode_one(dir: &Path, opts: &DecodeOptions) -> Result<OneFolder, CalibError> {
    let bad = |e: fringe_recon::ReconError| CalibError::Decode {
        path: dir.to_owned(),
        message: e.to_string(),
    };
    let capture = pipeline::load_capture(dir, None, &mut NoProgress).map_err(bad)?;
    let mut ro = ReconstructOptions::default();
    ro.min_modulation = opts.min_modulation;
    ro.intermediates = false;
    ro.triangulate = false;
    let result = pipeline::decode_phase_shift(&capture, &ro, &mut NoProgress).map_err(bad)?;
    let p = &capture.spec.pattern;
    let extent = f64::from(p.extent());
    let scale = extent / (std::f64::consts::TAU * f64::from(result.frequency));
    let coord: Vec<f32> =
        result.decoded.phase.iter().map(|&ph| (f64::from(ph) * scale) as f32).collect();
    let d = &result.decoded;
    Ok((coord, (p.width, p.height), p.orientation, d.modulation.clone(), d.width, d.height))
}

/// Decodes a pose's vertical and horizontal fringe folders.
pub fn decode_pose(
    vertical: &Path,
    horizontal: &Path,
    opts: &DecodeOptions,
) -> Result<ProjectorMaps, CalibError> {
    let (col, pat_v, ov, modulation, w, h) = decode_one(vertical, opts)?;
    let (row, pat_h, oh, _, w2, h2) = decode_one(horizontal, opts)?;
    let wrong = |dir: &Path, want: &str| CalibError::Decode {
        path: dir.to_owned(),
        message: format!("its capture.toml says the fringes are not {want}"),
    };
    if ov != Orientation::Vertical {
        return Err(wrong(vertical, "vertical"));
    }
    if oh != Orientation::Horizontal {
        return Err(wrong(horizontal, "horizontal"));
    }
    if pat_v != pat_h || (w, h) != (w2, h2) {
        return Err(CalibError::Decode {
            path: horizontal.to_owned(),
            message: format!(
                "pattern {}x{} / images {w2}x{h2} differ from the vertical folder's {}x{} / {w}x{h}",
                pat_h.0, pat_h.1, pat_v.0, pat_v.1
            ),
        });
    }
    let k = opts.addressing.column_scale() as f32;
    let column = col.into_iter().map(|c| c * k).collect();
    Ok(ProjectorMaps { width: w, height: h, column, row, pattern: pat_v, modulation })
}

/// Smallest share of decoded pixels in a corner's window for its projector coordinates.
const MIN_COVERAGE: f64 = 0.3;

/// The projector coordinates of every camera corner (NaN where too few pixels around it were
/// decoded): local homographies over a window of radius `0.45 · spacing` camera pixels.
pub fn projector_corners(
    maps: &ProjectorMaps,
    corners: &[[f64; 2]],
    spacing: f64,
) -> Vec<[f64; 2]> {
    let radius = (0.45 * spacing).clamp(5.0, 60.0);
    corners.iter().map(|&c| local_homography(maps, c, radius).unwrap_or([f64::NAN; 2])).collect()
}

/// Fits the camera → projector homography to the decoded pixels within `radius` of `c` and
/// maps `c` through it.
fn local_homography(maps: &ProjectorMaps, c: [f64; 2], radius: f64) -> Option<[f64; 2]> {
    let r = radius.ceil() as isize;
    let (cx, cy) = (c[0].round() as isize, c[1].round() as isize);
    let mut cam = Vec::new();
    let mut proj = Vec::new();
    let mut total = 0usize;
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (cx + dx, cy + dy);
            if (dx * dx + dy * dy) as f64 > radius * radius {
                continue;
            }
            total += 1;
            if x < 0 || y < 0 || x as usize >= maps.width || y as usize >= maps.height {
                continue;
            }
            let i = y as usize * maps.width + x as usize;
            let (u, v) = (maps.column[i], maps.row[i]);
            if u.is_finite() && v.is_finite() {
                cam.push([x as f64 - c[0], y as f64 - c[1]]);
                proj.push([f64::from(u), f64::from(v)]);
            }
        }
    }
    if (cam.len() as f64) < MIN_COVERAGE * total as f64 || cam.len() < 20 {
        return None;
    }
    let h = zhang::homography(&cam, &proj)?;
    let h = refine(h, &cam, &proj);
    // Drop pixels with a wrong fringe order or a gross phase error (more than 1 projector
    // pixel and 4 median deviations off the fit), then fit again.
    let err: Vec<f64> = cam
        .iter()
        .zip(&proj)
        .map(|(a, b)| {
            let q = zhang::apply(&h, *a);
            (q[0] - b[0]).hypot(q[1] - b[1])
        })
        .collect();
    let mut sorted = err.clone();
    sorted.sort_by(f64::total_cmp);
    let limit = (4.0 * sorted[sorted.len() / 2]).max(1.0);
    let (cam, proj): (Vec<[f64; 2]>, Vec<[f64; 2]>) = cam
        .iter()
        .zip(&proj)
        .zip(&err)
        .filter(|(_, e)| **e <= limit)
        .map(|((a, b), _)| (*a, *b))
        .unzip();
    if cam.len() < 20 {
        return None;
    }
    let h = refine(zhang::homography(&cam, &proj)?, &cam, &proj);
    let q = zhang::apply(&h, [0.0, 0.0]);
    (q[0].is_finite() && q[1].is_finite()).then_some(q)
}

/// Gauss–Newton on the projector-space error of homography `h` (its 8 free entries): the
/// decoded coordinates carry the noise, the camera pixel positions are exact.
fn refine(mut h: Matrix3<f64>, cam: &[[f64; 2]], proj: &[[f64; 2]]) -> Matrix3<f64> {
    for _ in 0..3 {
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (a, b) in cam.iter().zip(proj) {
            let (x, y) = (a[0], a[1]);
            let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
            let u = (h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w;
            let v = (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w;
            let ju = SVector::<f64, 8>::from([
                x / w,
                y / w,
                1.0 / w,
                0.0,
                0.0,
                0.0,
                -u * x / w,
                -u * y / w,
            ]);
            let jv = SVector::<f64, 8>::from([
                0.0,
                0.0,
                0.0,
                x / w,
                y / w,
                1.0 / w,
                -v * x / w,
                -v * y / w,
            ]);
            let (ru, rv) = (u - b[0], v - b[1]);
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * ru + jv * rv;
        }
        let Some(step) = jtj.lu().solve(&jtr) else { break };
        let idx = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1)];
        for (k, &(i, j)) in idx.iter().enumerate() {
            h[(i, j)] -= step[k];
        }
    }
    h
}
