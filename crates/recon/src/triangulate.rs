//! Triangulation: camera ray ∩ plane of constant projector coordinate.
//!
//! A decoded absolute phase `Φ` of frequency `f` gives the projector coordinate
//! `x_p = Φ / (2π f) · W` (pattern pixels, `W` = pattern width for vertical fringes, height for
//! horizontal ones). When the rig's projector intrinsics address a different number of pixels
//! along that axis than the pattern (e.g. SLStudio's 1824 columns for the 912 diamond columns of
//! the DLP4500), `x_p` is scaled by `projector.width / pattern.width` (or heights).
//!
//! Each camera pixel's ray (distortion removed, [`crate::rig::Intrinsics::ray`]) is intersected
//! with the plane through the projector centre whose points project to that column (vertical
//! fringes: `x/z = x_n` in the projector frame) or row (horizontal fringes).
//!
//! **Projector distortion** is handled by fixed-point iteration: the first intersection uses the
//! distorted normalised coordinate as if undistorted; then the current point is projected into
//! the projector to estimate the *other* (unmeasured) coordinate, the measured/estimated pair is
//! undistorted with the projector model, and the ray is intersected again with the plane of the
//! undistorted coordinate. Three iterations reach well below 1e-3 pattern pixels for lens-like
//! distortion; this is exact in the limit where the distorted iso-column curve is locally the
//! plane through the centre and the undistorted point (i.e. it ignores the curvature of the
//! iso-column surface between neighbouring rows, negligible for real projectors).

use rayon::prelude::*;

use crate::capture::{Orientation, PatternSpec};
use crate::io::ply::PlyPoint;
use crate::rig::Rig;

/// Result of triangulating a phase map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cloud {
    /// Camera-frame `z` per pixel, mm; NaN where invalid.
    pub depth: Vec<f32>,
    /// The valid points, row-major order, with `quality` = modulation.
    pub points: Vec<PlyPoint>,
}

/// Iterations of the projector-distortion fixed point.
const DISTORTION_ITERATIONS: usize = 3;

/// Triangulates the absolute phase `phase` (of frequency `frequency`, NaN invalid) of a
/// `width × height` image against `rig`; `modulation` becomes each point's quality.
///
/// # Panics
/// If `phase` or `modulation` is not `width × height` long.
pub fn triangulate(
    rig: &Rig,
    pattern: &PatternSpec,
    frequency: u32,
    width: usize,
    height: usize,
    phase: &[f32],
    modulation: &[f32],
) -> Cloud {
    assert_eq!(phase.len(), width * height, "phase size");
    assert_eq!(modulation.len(), width * height, "modulation size");
    let vertical = pattern.orientation == Orientation::Vertical;
    let extent = f64::from(pattern.extent());
    let proj_extent = f64::from(if vertical { rig.projector.width } else { rig.projector.height });
    let scale = proj_extent / extent;
    let to_coord = extent * scale / (std::f64::consts::TAU * f64::from(frequency));
    let mut depth = vec![f32::NAN; width * height];
    let rows: Vec<Vec<PlyPoint>> = depth
        .par_chunks_mut(width.max(1))
        .enumerate()
        .map_init(
            || (vec![0f64; width], vec![0f64; width]),
            |(xs, ys), (v, drow)| {
                // The camera rays of the row at once (the same values as `ray` per pixel).
                rig.camera.rays_row(v as f64, xs, ys);
                let mut pts = Vec::new();
                for (u, d) in drow.iter_mut().enumerate() {
                    let i = v * width + u;
                    let ph = phase[i];
                    if !ph.is_finite() {
                        continue;
                    }
                    let coord = f64::from(ph) * to_coord;
                    if let Some(x) = intersect_ray(rig, vertical, [xs[u], ys[u], 1.0], coord) {
                        *d = x[2] as f32;
                        pts.push(PlyPoint {
                            xyz: [x[0] as f32, x[1] as f32, x[2] as f32],
                            quality: modulation[i],
                        });
                    }
                }
                pts
            },
        )
        .collect();
    Cloud { depth, points: rows.concat() }
}

/// The camera-frame point seen by camera pixel `(u, v)` and lit by projector coordinate `coord`
/// (column for vertical fringes, row for horizontal ones), or `None` if the ray is parallel to
/// the plane or the point lies behind the camera.
pub fn intersect(rig: &Rig, vertical: bool, u: f64, v: f64, coord: f64) -> Option<[f64; 3]> {
    intersect_ray(rig, vertical, rig.camera.ray(u, v), coord)
}

/// [`intersect`] for the camera ray `d` (z = 1) of the pixel.
fn intersect_ray(rig: &Rig, vertical: bool, d: [f64; 3], coord: f64) -> Option<[f64; 3]> {
    let p = &rig.projector;
    let r = &rig.pose.rotation;
    let t = &rig.pose.translation;
    let measured = if vertical { (coord - p.cx) / p.fx } else { (coord - p.cy) / p.fy };
    let distorted = p.distortion.iter().any(|&k| k != 0.0);
    let mut n_coord = measured;
    let mut x = None;
    let iterations = if distorted { 1 + DISTORTION_ITERATIONS } else { 1 };
    for it in 0..iterations {
        if it > 0 {
            // Estimate the unmeasured coordinate from the current point, then undistort.
            let q = rig.pose.apply(x?);
            if q[2] <= 0.0 {
                return None;
            }
            let (xd, yd) = p.distort(q[0] / q[2], q[1] / q[2]);
            let (xu, yu) =
                if vertical { p.undistort(measured, yd) } else { p.undistort(xd, measured) };
            n_coord = if vertical { xu } else { yu };
        }
        // Plane n·q = 0 in the projector frame, n = (1, 0, −x_n) or (0, 1, −y_n).
        let n = if vertical { [1.0, 0.0, -n_coord] } else { [0.0, 1.0, -n_coord] };
        // In camera coordinates: (Rᵀ n)·X + n·T = 0, X = s·d.
        let nc = [
            r[0][0] * n[0] + r[1][0] * n[1] + r[2][0] * n[2],
            r[0][1] * n[0] + r[1][1] * n[1] + r[2][1] * n[2],
            r[0][2] * n[0] + r[1][2] * n[1] + r[2][2] * n[2],
        ];
        let denom = nc[0] * d[0] + nc[1] * d[1] + nc[2] * d[2];
        let num = -(n[0] * t[0] + n[1] * t[1] + n[2] * t[2]);
        if denom.abs() < 1e-12 {
            return None;
        }
        let s = num / denom;
        if !(s > 0.0 && s.is_finite()) {
            return None;
        }
        x = Some([s * d[0], s * d[1], s * d[2]]);
    }
    x
}

/// How strongly depth depends on the decoded projector coordinate, for the fringes used and for
/// fringes of the other orientation, at the same points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensitivity {
    /// Median depth change per milliradian of projector angle across the fringes used, mm.
    pub depth_mm_per_mrad: f64,
    /// The same for fringes of the other orientation (vertical ↔ horizontal), mm.
    pub other_orientation_depth_mm_per_mrad: f64,
    /// Points it was measured at.
    pub points: usize,
}

impl Sensitivity {
    /// How many times more depth error the fringes used give than the other orientation would
    /// for the same phase error (above 1: the other orientation measures better).
    pub fn ratio(&self) -> f64 {
        self.depth_mm_per_mrad / self.other_orientation_depth_mm_per_mrad
    }
}

/// The depth sensitivity of `rig` to the projector coordinate at (up to 1000, evenly spread)
/// `points` of a cloud: each point is seen again by its camera pixel and re-intersected with
/// the planes 0.5 mrad either side of its projector column (vertical) or row (horizontal), and
/// of its row (column) for the other orientation. Fringes parallel to the camera–projector
/// baseline give planes that nearly contain the camera rays: depth then barely moves the
/// phase, so every phase error becomes a large depth error. `None` without usable points.
pub fn sensitivity(rig: &Rig, vertical: bool, points: &[PlyPoint]) -> Option<Sensitivity> {
    const DELTA: f64 = 5e-4; // normalised projector coordinate: 0.5 mrad
    let step = (points.len() / 1000).max(1);
    // Depth change per mrad, across columns (`true`) or rows, at camera-frame point `x`.
    let per_mrad = |x: [f64; 3], (u, v): (f64, f64), cols: bool| -> Option<f64> {
        let q = rig.pose.apply(x);
        let (col, row) = rig.projector.project(q)?;
        let (c, f) = if cols { (col, rig.projector.fx) } else { (row, rig.projector.fy) };
        let a = intersect(rig, cols, u, v, c - DELTA * f)?;
        let b = intersect(rig, cols, u, v, c + DELTA * f)?;
        let dz = (b[2] - a[2]).abs() / (2.0 * DELTA * 1e3);
        dz.is_finite().then_some(dz)
    };
    let (mut this, mut other): (Vec<f64>, Vec<f64>) = points
        .iter()
        .step_by(step)
        .filter_map(|p| {
            let x = p.xyz.map(f64::from);
            let uv = rig.camera.project(x)?;
            // A plane parallel to the ray counts as infinitely insensitive.
            let t = per_mrad(x, uv, vertical).unwrap_or(f64::INFINITY);
            let o = per_mrad(x, uv, !vertical).unwrap_or(f64::INFINITY);
            Some((t, o))
        })
        .unzip();
    if this.is_empty() {
        return None;
    }
    let median = |v: &mut Vec<f64>| {
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    Some(Sensitivity {
        depth_mm_per_mrad: median(&mut this),
        other_orientation_depth_mm_per_mrad: median(&mut other),
        points: this.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{Intrinsics, Pose};

    fn rig(distortion: [f64; 5]) -> Rig {
        Rig {
            camera: Intrinsics {
                width: 64,
                height: 48,
                fx: 80.0,
                fy: 80.0,
                cx: 31.5,
                cy: 23.5,
                distortion: [-0.05, 0.0, 0.0, 0.0, 0.0],
            },
            projector: Intrinsics {
                width: 912,
                height: 1140,
                fx: 700.0,
                fy: 1400.0,
                cx: 456.0,
                cy: 1109.0,
                distortion,
            },
            pose: Pose { rotation: Pose::rotation_y(-0.25), translation: [150.0, 60.0, 20.0] },
            reference_plane: None,
        }
    }

    /// On a rig whose baseline is along x, fringes across x (vertical) are sensitive and
    /// fringes along it are not; a rig offset along y reverses that.
    #[test]
    fn sensitivity_follows_the_baseline() {
        let mut r = rig([0.0; 5]);
        r.pose = Pose { rotation: Pose::rotation_y(-0.3), translation: [170.0, 0.0, 0.0] };
        let pts: Vec<PlyPoint> = (0..50)
            .map(|i| PlyPoint { xyz: [(i as f32 - 25.0) * 2.0, 5.0, 500.0], quality: 1.0 })
            .collect();
        let v = sensitivity(&r, true, &pts).unwrap();
        let h = sensitivity(&r, false, &pts).unwrap();
        assert_eq!(v.points, 50);
        // z²/b per radian: 500²/170 mm/rad ≈ 1.5 mm/mrad, within the rotation's effect.
        assert!(v.depth_mm_per_mrad > 1.0 && v.depth_mm_per_mrad < 2.5, "{v:?}");
        assert!(v.ratio() < 0.01 && h.ratio() > 100.0, "{v:?} {h:?}");
        assert_eq!(v.depth_mm_per_mrad, h.other_orientation_depth_mm_per_mrad);
        r.pose = Pose { rotation: Pose::rotation_y(0.0), translation: [0.0, 150.0, 0.0] };
        let v = sensitivity(&r, true, &pts).unwrap();
        assert!(v.ratio() > 100.0, "{v:?}");
        assert!(sensitivity(&r, true, &[]).is_none());
    }

    /// Projecting a point into both devices and triangulating it back recovers it.
    #[test]
    fn round_trip_through_both_devices() {
        for dist in [[0.0; 5], [0.08, -0.02, 0.001, 0.0005, 0.0]] {
            let rig = rig(dist);
            for &(x, y, z) in &[(0.0, 0.0, 500.0), (-60.0, 30.0, 450.0), (40.0, -35.0, 560.0)] {
                let (u, v) = rig.camera.project([x, y, z]).unwrap();
                let q = rig.pose.apply([x, y, z]);
                let (col, row) = rig.projector.project(q).unwrap();
                for (vertical, coord) in [(true, col), (false, row)] {
                    let got = intersect(&rig, vertical, u, v, coord).unwrap();
                    let err =
                        ((got[0] - x).powi(2) + (got[1] - y).powi(2) + (got[2] - z).powi(2)).sqrt();
                    assert!(err < 1e-3, "dist {dist:?} vertical {vertical}: {got:?} err {err}");
                }
            }
        }
    }
}
