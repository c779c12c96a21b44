//! Phase to height without full calibration: the reference-plane model (paper Fig. 4).
//!
//! # Geometry and derivation
//! Parallel-axis set-up: the camera and projector pupils lie at distance `L` above the
//! reference plane, separated by the baseline `d` along the direction in which the fringe
//! phase increases; on the plane the fringes have pitch `p` (mm per period), so the reference
//! phase there is `φ_ref(X) = 2π X / p`. Put the projector at `X = 0` and the camera at
//! `X = d`. A surface point `D` at height `h` seen by a camera pixel is lit by the projector ray
//! that, without the object, would have hit the plane at `A`; the same camera pixel sees the
//! plane at `C`. Similar triangles (ray from the camera through `D` to `C`, from the projector
//! through `D` to `A`) give `AC = d·h / (L − h)`, and the pixel's phase changes by
//! `Δφ = φ_obj − φ_ref = 2π·AC / p`. Solving for `h`:
//!
//! ```text
//! h = L·Δφ / (Δφ + 2π d / p)
//! ```
//!
//! `baseline_mm` is therefore **signed**: positive when the camera is displaced from the
//! projector towards increasing phase (then objects raise `Δφ`), negative otherwise. For small
//! heights `h ≈ L p Δφ / (2π d)`.
//!
//! The reference phase comes from a capture of the bare plane, or from the calibrated rig (the
//! phase the plane `z = L` shows, as the reconstruction computes it). A least-squares plane
//! fitted to the phase ([`fit_plane`]) approximates it only where perspective and the
//! projector's toe-in are negligible and the object covers little of the view.

use crate::rig::ReferencePlane;

/// Errors of the reference-plane model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RefPlaneError {
    /// A `[reference_plane]` parameter is out of range.
    #[error("[reference_plane] {field} must be {limit} (got {value})")]
    Parameter {
        /// The parameter (`distance_mm`, `pitch_mm`, `baseline_mm`).
        field: &'static str,
        /// The value given.
        value: f64,
        /// The limit, as a phrase.
        limit: &'static str,
    },
    /// The phase and reference maps differ in size.
    #[error("reference plane: phase has {phase} pixels, reference {reference}")]
    Shape {
        /// Pixels of the phase map.
        phase: usize,
        /// Pixels of the reference map.
        reference: usize,
    },
    /// Too few valid pixels to fit the reference plane.
    #[error("reference plane: {valid} valid pixels, a plane fit needs at least 3")]
    TooFewPixels {
        /// Valid pixels available.
        valid: usize,
    },
}

/// Checks the `[reference_plane]` parameters of `rig.toml`.
pub fn check(p: &ReferencePlane) -> Result<(), RefPlaneError> {
    if !(p.distance_mm.is_finite() && p.distance_mm > 0.0) {
        return Err(RefPlaneError::Parameter {
            field: "distance_mm",
            value: p.distance_mm,
            limit: "a positive distance",
        });
    }
    if !(p.pitch_mm.is_finite() && p.pitch_mm > 0.0) {
        return Err(RefPlaneError::Parameter {
            field: "pitch_mm",
            value: p.pitch_mm,
            limit: "a positive fringe pitch",
        });
    }
    if !(p.baseline_mm.is_finite() && p.baseline_mm != 0.0) {
        return Err(RefPlaneError::Parameter {
            field: "baseline_mm",
            value: p.baseline_mm,
            limit: "a non-zero signed distance",
        });
    }
    Ok(())
}

/// Height above the reference plane (mm) for a phase difference `dphi` (rad).
#[inline]
pub fn height(p: &ReferencePlane, dphi: f64) -> f64 {
    let k = std::f64::consts::TAU * p.baseline_mm / p.pitch_mm;
    p.distance_mm * dphi / (dphi + k)
}

/// Phase difference that a height `h` (mm) produces (the inverse of [`height`]).
#[inline]
pub fn phase_difference(p: &ReferencePlane, h: f64) -> f64 {
    std::f64::consts::TAU * p.baseline_mm * h / (p.pitch_mm * (p.distance_mm - h))
}

/// Height map from object and reference phase maps (NaN where either is NaN, or where the
/// model has no solution, i.e. `Δφ = −2πd/p`).
pub fn height_map(
    p: &ReferencePlane,
    phase: &[f32],
    reference: &[f32],
) -> Result<Vec<f32>, RefPlaneError> {
    check(p)?;
    if phase.len() != reference.len() {
        return Err(RefPlaneError::Shape { phase: phase.len(), reference: reference.len() });
    }
    Ok(phase
        .iter()
        .zip(reference)
        .map(|(&a, &b)| {
            let h = height(p, f64::from(a) - f64::from(b));
            if h.is_finite() { h as f32 } else { f32::NAN }
        })
        .collect())
}

/// Least-squares plane `a + b x + c y` through the valid (finite) pixels of `phase`.
pub fn fit_plane(phase: &[f32], width: usize, mask: Option<&[bool]>) -> Option<[f64; 3]> {
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut v = nalgebra::Vector3::<f64>::zeros();
    let mut n = 0usize;
    for (i, &p) in phase.iter().enumerate() {
        if !p.is_finite() || mask.is_some_and(|mk| !mk[i]) {
            continue;
        }
        let r = nalgebra::Vector3::new(1.0, (i % width) as f64, (i / width) as f64);
        m += r * r.transpose();
        v += r * f64::from(p);
        n += 1;
    }
    if n < 3 {
        return None;
    }
    let s = m.lu().solve(&v)?;
    Some([s[0], s[1], s[2]])
}

/// The plane of [`fit_plane`] evaluated on the grid.
pub fn plane_map(coef: [f64; 3], width: usize, height: usize) -> Vec<f32> {
    (0..width * height)
        .map(|i| (coef[0] + coef[1] * (i % width) as f64 + coef[2] * (i / width) as f64) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ReferencePlane {
        ReferencePlane { distance_mm: 600.0, baseline_mm: 150.0, pitch_mm: 8.0 }
    }

    #[test]
    fn model_matches_the_ray_geometry() {
        // Trace the rays of the derivation: projector at X=0, camera at X=d, height L.
        let p = params();
        let (l, d) = (p.distance_mm, p.baseline_mm);
        for &(xd, h) in &[(30.0, 5.0), (-80.0, 20.0), (120.0, 55.0)] {
            // Camera ray through D=(xd, h) hits the plane at C; projector ray at A.
            let c = d + (xd - d) * l / (l - h);
            let a = xd * l / (l - h);
            let dphi = std::f64::consts::TAU * (a - c) / p.pitch_mm;
            // AC = A − C = d·h/(L − h) > 0 with this sign convention.
            assert!((a - c - d * h / (l - h)).abs() < 1e-9);
            assert!((height(&p, dphi) - h).abs() < 1e-9, "h {h}");
            assert!((phase_difference(&p, h) - dphi).abs() < 1e-9);
        }
    }

    #[test]
    fn height_map_and_plane_fit() {
        let p = params();
        let (w, hgt) = (30, 20);
        let reference: Vec<f32> =
            (0..w * hgt).map(|i| 0.7 * (i % w) as f32 + 0.1 * (i / w) as f32 + 2.0).collect();
        let coef = fit_plane(&reference, w, None).unwrap();
        assert!((coef[1] - 0.7).abs() < 1e-4 && (coef[2] - 0.1).abs() < 1e-4);
        let phase: Vec<f32> = reference
            .iter()
            .enumerate()
            .map(|(i, &r)| r + phase_difference(&p, if i % 3 == 0 { 10.0 } else { 0.0 }) as f32)
            .collect();
        let h = height_map(&p, &phase, &reference).unwrap();
        assert!((h[0] - 10.0).abs() < 1e-2 && h[1].abs() < 1e-3, "{} {}", h[0], h[1]);
        let bad = ReferencePlane { pitch_mm: 0.0, ..p };
        assert!(height_map(&bad, &phase, &reference).unwrap_err().to_string().contains("pitch_mm"));
    }
}
