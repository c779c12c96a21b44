//! Measured error of a reconstruction against the simulator's ground truth.
//!
//! * Phase: the true absolute phase of frequency `f` is `2π f x / W` with `x` from
//!   `truth/projector_x.npy`. A pixel has a **wrong fringe order** when the decoded phase differs
//!   from it by more than π; the RMS phase error is taken over the other pixels, of the error
//!   wrapped to (−π, π].
//! * Theory: for N-step phase shifting with Gaussian noise σ the phase error of a pixel has
//!   standard deviation `sqrt(2/N)·σ/B`; the reported bound is the RMS of that over the same
//!   pixels, from the true `B` (`truth/modulation.npy`). It leaves out the 8-bit rounding of the
//!   camera (σ_q = 1/√12 grey, about +1% at σ = 2).
//! * Depth: RMS of decoded minus true z over compared pixels with correct orders and a finite
//!   decoded depth.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use fringe_recon::io::npy;

use crate::SimError;
use crate::capture::TRUTH_DIR;

/// Ground-truth maps needed for comparisons.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthMaps {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// True depth, mm (NaN: no surface).
    pub depth: Vec<f32>,
    /// True projector coordinate (NaN: unlit).
    pub projector_x: Vec<f64>,
    /// True modulation B (NaN: unlit).
    pub modulation: Vec<f32>,
}

impl TruthMaps {
    /// Reads `DIR/truth/{depth,projector_x,modulation}.npy`.
    pub fn load(capture_dir: &Path) -> Result<Self, SimError> {
        let dir = capture_dir.join(TRUTH_DIR);
        let read_err =
            |p: &Path, e: npy::NpyError| SimError::Invalid(format!("{}: {e}", p.display()));
        let p = dir.join("depth.npy");
        let (shape, depth) = npy::read::<f32>(&p).map_err(|e| read_err(&p, e))?;
        let p = dir.join("projector_x.npy");
        let (shape_x, projector_x) = npy::read::<f64>(&p).map_err(|e| read_err(&p, e))?;
        let p = dir.join("modulation.npy");
        let (shape_b, modulation) = npy::read::<f32>(&p).map_err(|e| read_err(&p, e))?;
        if shape.len() != 2 || shape != shape_x || shape != shape_b {
            return Err(SimError::Invalid(format!(
                "{}: truth maps have different shapes {shape:?}, {shape_x:?}, {shape_b:?}",
                dir.display()
            )));
        }
        Ok(Self { width: shape[1], height: shape[0], depth, projector_x, modulation })
    }
}

/// Errors of a decoded phase (and depth) map.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    /// Pixels compared: decoded valid, truly lit, true B ≥ the threshold.
    pub compared: usize,
    /// Pixels the decoder called valid where the truth is unlit or has no surface.
    pub valid_but_unlit: usize,
    /// Pixels with a fringe-order error (|error| > π).
    pub wrong_orders: usize,
    /// `wrong_orders / compared`.
    pub wrong_order_fraction: f64,
    /// RMS phase error over compared pixels with correct orders, rad.
    pub rms_phase_error_rad: f64,
    /// RMS of `sqrt(2/N)·σ/B` over the same pixels, rad.
    pub theory_rms_phase_rad: f64,
    /// RMS depth error over compared pixels with correct orders and decoded depth, mm.
    pub rms_depth_error_mm: Option<f64>,
    /// Pixels in the depth statistic.
    pub depth_compared: usize,
}

impl ErrorStats {
    /// Measured over theoretical RMS phase error.
    pub fn theory_ratio(&self) -> f64 {
        self.rms_phase_error_rad / self.theory_rms_phase_rad
    }
}

/// What to compare.
#[derive(Debug, Clone, Copy)]
pub struct Comparison<'a> {
    /// Decoded absolute phase of frequency `frequency` (NaN invalid).
    pub phase: &'a [f32],
    /// Decoded depth (NaN invalid), if any.
    pub depth: Option<&'a [f32]>,
    /// Frequency of `phase` (periods across the extent).
    pub frequency: u32,
    /// Pattern extent along the phase axis, pixels.
    pub extent: u32,
    /// Phase steps N.
    pub steps: u32,
    /// Gaussian noise σ of the simulation, grey levels.
    pub noise_sigma: f64,
    /// Only pixels with true B at least this are compared (0: all lit pixels).
    pub min_modulation: f64,
}

/// Compares decoded maps with the truth.
///
/// # Panics
/// If the map sizes differ.
pub fn compare(truth: &TruthMaps, c: &Comparison<'_>) -> ErrorStats {
    let n = truth.projector_x.len();
    assert_eq!(c.phase.len(), n, "phase map size differs from the truth");
    if let Some(d) = c.depth {
        assert_eq!(d.len(), n, "depth map size differs from the truth");
    }
    let scale = TAU * f64::from(c.frequency) / f64::from(c.extent);
    let var_k = 2.0 / f64::from(c.steps) * c.noise_sigma * c.noise_sigma;
    let (mut compared, mut unlit, mut wrong, mut good) = (0usize, 0usize, 0usize, 0usize);
    let (mut se, mut st, mut sd, mut nd) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..n {
        let phi = f64::from(c.phase[i]);
        if !phi.is_finite() {
            continue;
        }
        let x = truth.projector_x[i];
        let b = f64::from(truth.modulation[i]);
        if !(x.is_finite() && b.is_finite()) {
            unlit += 1;
            continue;
        }
        if b < c.min_modulation {
            continue;
        }
        compared += 1;
        let e = phi - scale * x;
        if e.abs() > PI {
            wrong += 1;
            continue;
        }
        good += 1;
        se += e * e;
        st += var_k / (b * b);
        if let Some(d) = c.depth {
            let dz = f64::from(d[i]) - f64::from(truth.depth[i]);
            if dz.is_finite() {
                sd += dz * dz;
                nd += 1;
            }
        }
    }
    let rms = |s: f64, k: usize| if k == 0 { f64::NAN } else { (s / k as f64).sqrt() };
    ErrorStats {
        compared,
        valid_but_unlit: unlit,
        wrong_orders: wrong,
        wrong_order_fraction: if compared == 0 { 0.0 } else { wrong as f64 / compared as f64 },
        rms_phase_error_rad: rms(se, good),
        theory_rms_phase_rad: rms(st, good),
        rms_depth_error_mm: c.depth.map(|_| rms(sd, nd)),
        depth_compared: nd,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_orders_and_rms() {
        let truth = TruthMaps {
            width: 4,
            height: 1,
            depth: vec![500.0; 4],
            projector_x: vec![100.0, 200.0, f64::NAN, 300.0],
            modulation: vec![80.0, 80.0, f32::NAN, 40.0],
        };
        let s = TAU * 73.0 / 912.0;
        let phase =
            [(s * 100.0 + 0.01) as f32, (s * 200.0 - TAU) as f32, 1.0, (s * 300.0 - 0.02) as f32];
        let depth = [500.1f32, 400.0, 1.0, 499.8];
        let c = Comparison {
            phase: &phase,
            depth: Some(&depth),
            frequency: 73,
            extent: 912,
            steps: 4,
            noise_sigma: 2.0,
            min_modulation: 0.0,
        };
        let st = compare(&truth, &c);
        assert_eq!((st.compared, st.wrong_orders, st.valid_but_unlit), (3, 1, 1));
        assert!((st.rms_phase_error_rad - (0.0005f64 / 2.0).sqrt()).abs() < 1e-4);
        let want = ((0.5 * 4.0 / 6400.0 + 0.5 * 4.0 / 1600.0) / 2.0f64).sqrt();
        assert!((st.theory_rms_phase_rad - want).abs() < 1e-12);
        assert!((st.rms_depth_error_mm.unwrap() - (0.025f64).sqrt()).abs() < 1e-4);
        let st = compare(&truth, &Comparison { min_modulation: 60.0, ..c });
        assert_eq!(st.compared, 2);
    }
}
