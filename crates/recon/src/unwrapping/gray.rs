//! Gray code + phase shift ([`crate::graycode`]): the fringe order of the `[gray]` table's
//! frequency from the code frames, checked against the wrapped phase.

use super::{Context, Orders, Stage, Temporal};
use crate::capture::CaptureSpec;
use crate::error::ReconError;
use crate::graycode::GraySpec;
use crate::pipeline::{Capture, share};
use crate::plan::PlanError;

/// Default minimum confidence (bit contrast and code/phase agreement).
const MIN_CONFIDENCE: f32 = 0.3;

/// Gray code + phase shift.
pub(crate) struct Gray;

impl Temporal for Gray {
    fn name(&self) -> &'static str {
        "gray"
    }

    fn check(&self, spec: &CaptureSpec) -> Result<(), PlanError> {
        spec.gray.as_ref().map(|_| ()).ok_or(PlanError::NoGrayTable)
    }

    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        warnings: &mut Vec<String>,
        _entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError> {
        let (spec, frames) = load_gray(ctx.capture, ctx.opts.allow_outside_files)?;
        let freqs = &ctx.capture.spec.pattern.frequencies;
        let Some(gi) = freqs.iter().position(|&f| f == spec.frequency) else {
            return Err(ReconError::GrayFrequency {
                frequency: spec.frequency,
                frequencies: freqs.clone(),
            });
        };
        let w = &st.wrapped;
        let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
        let min = ctx.suite.min_confidence.unwrap_or(MIN_CONFIDENCE);
        let d = crate::graycode::decode(&spec, &refs, &w.wrapped[gi], &w.weight[gi], &w.valid, min);
        let flagged = w.valid.iter().zip(&d.valid).filter(|(a, b)| **a && !**b).count();
        if flagged > 0 {
            warnings.push(format!(
                "{} of valid pixels masked: Gray-code bit contrast or code/phase consistency below {min}",
                share(flagged, st.nvalid)
            ));
        }
        Ok(Orders {
            phase: d.phase,
            order: d.order,
            confidence: d.confidence,
            valid: d.valid,
            frequency: spec.frequency,
            unwrap: self.name(),
        })
    }
}

/// The `[gray]` table and its code frames (read as the frames are), scaled to the frames'
/// grey levels.
fn load_gray(
    capture: &Capture,
    allow_outside: bool,
) -> Result<(GraySpec, Vec<Vec<f32>>), ReconError> {
    let spec = capture.spec.gray.clone().ok_or(PlanError::NoGrayTable)?;
    let size = (capture.frames.width, capture.frames.height);
    let scale = capture.frames.full_scale();
    let frames = spec
        .files
        .iter()
        .map(|name| {
            let unit = crate::frames::read_unit(&capture.dir, name, allow_outside, size)?;
            Ok(unit.into_iter().map(|v| v * scale).collect())
        })
        .collect::<Result<_, ReconError>>()?;
    Ok((spec, frames))
}
