//! Spatial quality-guided unwrapping: reliability sorting with the modulation as quality
//! ([`crate::spatial::quality_guided`]).

use super::Spatial;
use crate::error::ReconError;
use crate::spatial::quality_guided;

/// Quality-guided unwrapping.
pub(crate) struct Quality;

impl Spatial for Quality {
    fn name(&self) -> &'static str {
        "quality"
    }

    fn unwrap(
        &self,
        wrapped: &[f32],
        modulation: &[f32],
        valid: &[bool],
        w: usize,
        h: usize,
    ) -> Result<Vec<f32>, ReconError> {
        Ok(quality_guided(wrapped, w, h, Some(valid), Some(modulation))?)
    }
}
