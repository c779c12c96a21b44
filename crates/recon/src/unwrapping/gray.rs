//! Gray code + phase shift ([`crate::graycode`]): the fringe order of the `[gray]` table's
//! frequency from the code frames, checked against the wrapped phase.

use std::path::Path;

use super::{Context, Orders, Stage, Temporal};
use crate::capture::{CAPTURE_FILE, CaptureSpec};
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

    fn check(&self, _spec: &CaptureSpec, gray: bool) -> Result<(), PlanError> {
        if gray { Ok(()) } else { Err(PlanError::NoGrayTable) }
    }

    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        warnings: &mut Vec<String>,
        _entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError> {
        let (spec, frames) = load_gray(ctx.capture)?;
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

/// True when the capture folder `dir` has a `[gray]` table in its `capture.toml`.
///
/// A present but malformed table counts too, so that `auto` picks Gray decoding and its
/// loader reports what is wrong with the table instead of silently decoding without it.
pub fn has_gray_table(dir: &Path) -> bool {
    let path = dir.join(CAPTURE_FILE);
    std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("gray"))
}

/// The `[gray]` table and its code frames, scaled to the frames' grey levels.
fn load_gray(capture: &Capture) -> Result<(GraySpec, Vec<Vec<f32>>), ReconError> {
    let path = capture.dir.join(CAPTURE_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ReconError::Mismatch { path: path.clone(), message: e.to_string() })?;
    let spec = GraySpec::from_capture_toml(&text)
        .map_err(|source| ReconError::GrayTable { path: path.clone(), source })?
        .ok_or(PlanError::NoGrayTable)?;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let mut frames = Vec::new();
    for name in &spec.files {
        let p = capture.dir.join(name);
        let img = image::open(&p)
            .map_err(|e| ReconError::Image { path: p.clone(), message: e.to_string() })?;
        let g = img.to_luma32f();
        if (g.width() as usize, g.height() as usize) != (w, h) {
            return Err(ReconError::Mismatch {
                path: p,
                message: format!(
                    "Gray-code image is {}x{} but the frames are {w}x{h}",
                    g.width(),
                    g.height()
                ),
            });
        }
        let scale = capture.frames.full_scale();
        frames.push(g.into_raw().into_iter().map(|v| v * scale).collect());
    }
    Ok((spec, frames))
}
