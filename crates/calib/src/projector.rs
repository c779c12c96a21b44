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
use fringe_recon::pipeline::{self, NoProgress};
use fringe_recon::plan::{Method, Plan, Request};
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
    /// Modulation `B` of the vertical fringes, grey levels (the column's noise is ∝ 1/B).
    pub modulation: Vec<f32>,
    /// Modulation `B` of the horizontal fringes (the row's noise is ∝ 1/B).
    pub row_modulation: Vec<f32>,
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
    // Through the library plan, as `fringe reconstruct` decodes (phase shifting, `auto`
    // unwrapping of the folder's frequencies).
    let mut request = Request::default();
    request.method = Method::PhaseShift;
    request.options.min_modulation = opts.min_modulation;
    request.options.intermediates = false;
    request.options.triangulate = false;
    let plan = Plan::resolve(&capture.spec, request).map_err(bad)?;
    let result = plan.decode(&capture, &mut NoProgress).map_err(bad)?;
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
    let (row, pat_h, oh, row_modulation, w2, h2) = decode_one(horizontal, opts)?;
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
    Ok(ProjectorMaps {
        width: w,
        height: h,
        column,
        row,
        pattern: pat_v,
        modulation,
        row_modulation,
    })
}

/// Smallest share of decoded pixels in a corner's window for its projector coordinates.
const MIN_COVERAGE: f64 = 0.3;

/// Maps a distorted camera pixel to the pixel an ideal pinhole with the same `fx, fy, cx, cy`
/// would see (lens distortion removed), or leaves it as it is.
pub type Undistort<'a> = &'a (dyn Fn([f64; 2]) -> [f64; 2] + Sync);

/// The projector coordinates of every camera corner (NaN where too few pixels around it were
/// decoded): local homographies over a window of radius `0.45 · spacing` camera pixels.
///
/// With `undistort` (the camera's current model), the fit runs in undistorted camera pixels,
/// where the board plane maps to the projector by an exact homography; without it, in raw
/// pixels, where the homography is a local approximation.
pub fn projector_corners(
    maps: &ProjectorMaps,
    corners: &[[f64; 2]],
    spacing: f64,
    undistort: Option<Undistort<'_>>,
) -> Vec<[f64; 2]> {
    let radius = (0.45 * spacing).clamp(5.0, 60.0);
    corners
        .iter()
        .map(|&c| local_homography(maps, c, radius, undistort).unwrap_or([f64::NAN; 2]))
        .collect()
}

/// The decoded pixels of one corner's window: camera positions relative to the corner and
/// projector coordinates. (All pixels weigh alike: weighting each coordinate by `B²`, the
/// inverse of its phase variance, made the fits of steep poses diverge on the simulated
/// folders, pulled by a few strongly modulated pixels.)
struct Window {
    cam: Vec<[f64; 2]>,
    proj: Vec<[f64; 2]>,
}

impl Window {
    fn gather(
        maps: &ProjectorMaps,
        c: [f64; 2],
        radius: f64,
        undistort: Option<Undistort<'_>>,
    ) -> Option<Self> {
        let r = radius.ceil() as isize;
        let (cx, cy) = (c[0].round() as isize, c[1].round() as isize);
        let centre = undistort.map_or(c, |u| u(c));
        let mut w = Window { cam: Vec::new(), proj: Vec::new() };
        let mut total = 0usize;
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (cx + dx, cy + dy);
                let (ox, oy) = (x as f64 - c[0], y as f64 - c[1]);
                if ox * ox + oy * oy > radius * radius {
                    continue;
                }
                total += 1;
                if x < 0 || y < 0 || x as usize >= maps.width || y as usize >= maps.height {
                    continue;
                }
                let i = y as usize * maps.width + x as usize;
                let (u, v) = (maps.column[i], maps.row[i]);
                if !(u.is_finite() && v.is_finite()) {
                    continue;
                }
                let p = [x as f64, y as f64];
                let p = undistort.map_or(p, |f| f(p));
                w.cam.push([p[0] - centre[0], p[1] - centre[1]]);
                w.proj.push([f64::from(u), f64::from(v)]);
            }
        }
        ((w.cam.len() as f64) >= MIN_COVERAGE * total as f64 && w.cam.len() >= 20).then_some(w)
    }

    /// Keeps the pixels whose error under `h` is within `limit` robust standard deviations.
    fn trim(&mut self, h: &Matrix3<f64>, limit: f64) {
        let err: Vec<f64> = (0..self.cam.len())
            .map(|k| {
                let q = zhang::apply(h, self.cam[k]);
                (q[0] - self.proj[k][0]).powi(2) + (q[1] - self.proj[k][1]).powi(2)
            })
            .collect();
        let mut sorted = err.clone();
        sorted.sort_by(f64::total_cmp);
        // The median of a χ² with 2 degrees of freedom is 1.386 σ².
        // Floor: an error of 0.001 projector pixels (exact synthetic data).
        let sigma2 = (sorted[sorted.len() / 2] / 1.386).max(1e-6);
        let keep = |k: &usize| err[*k] <= limit * limit * sigma2;
        let kept: Vec<usize> = (0..err.len()).filter(keep).collect();
        self.cam = kept.iter().map(|&k| self.cam[k]).collect();
        self.proj = kept.iter().map(|&k| self.proj[k]).collect();
    }
}

/// Fits the camera → projector homography to the decoded pixels within `radius` of `c`
/// (fringe-order errors and gross phase errors dropped) and maps `c` through it.
fn local_homography(
    maps: &ProjectorMaps,
    c: [f64; 2],
    radius: f64,
    undistort: Option<Undistort<'_>>,
) -> Option<[f64; 2]> {
    let mut w = Window::gather(maps, c, radius, undistort)?;
    // The linear (DLT) start is pulled far off by a few pixels with a wrong fringe order, so
    // each round re-seeds it on the pixels the previous round kept.
    for limit in [6.0, 4.0, 3.5] {
        let h = refine(zhang::homography(&w.cam, &w.proj)?, &w);
        w.trim(&h, limit);
        if w.cam.len() < 20 {
            return None;
        }
    }
    let h = refine(zhang::homography(&w.cam, &w.proj)?, &w);
    let q = zhang::apply(&h, [0.0, 0.0]);
    (q[0].is_finite() && q[1].is_finite()).then_some(q)
}

/// Gauss–Newton on the projector-space error of homography `h` (its 8 free entries):
/// the decoded coordinates carry the noise, the camera pixel positions are exact.
fn refine(mut h: Matrix3<f64>, win: &Window) -> Matrix3<f64> {
    for _ in 0..4 {
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (a, b) in win.cam.iter().zip(&win.proj) {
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
