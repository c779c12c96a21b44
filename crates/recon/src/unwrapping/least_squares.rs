//! Spatial least-squares unwrapping: the DCT Poisson solver when nothing is masked, else
//! modulation-weighted preconditioned conjugate gradients ([`crate::spatial`]).

use super::Spatial;
use crate::error::ReconError;
use crate::spatial::{PoissonDct, UnwrapError, weighted_least_squares};

/// Least squares with weights = modulation over its 95th percentile, capped at 1.
pub(crate) struct LeastSquares;

impl Spatial for LeastSquares {
    fn name(&self) -> &'static str {
        "least-squares"
    }

    fn unwrap(
        &self,
        wrapped: &[f32],
        modulation: &[f32],
        valid: &[bool],
        w: usize,
        h: usize,
    ) -> Result<Vec<f32>, ReconError> {
        let solver = PoissonDct::new(w, h);
        let mut sorted: Vec<f32> =
            modulation.iter().zip(valid).filter(|(_, v)| **v).map(|(m, _)| *m).collect();
        if sorted.is_empty() {
            return Err(UnwrapError::EmptyMask { width: w, height: h }.into());
        }
        let p95 = {
            let i = (sorted.len() * 95 / 100).min(sorted.len() - 1);
            *sorted.select_nth_unstable_by(i, |a, b| a.total_cmp(b)).1
        };
        let weights: Vec<f32> = modulation.iter().map(|m| (m / p95.max(1e-6)).min(1.0)).collect();
        let res =
            weighted_least_squares(wrapped, w, h, Some(valid), Some(&weights), &solver, 1e-4, 60)?;
        Ok(res.phase)
    }
}
