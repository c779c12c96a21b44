//! Phase shifting of one frequency, then spatial unwrapping.

use super::heights::reference_heights;
use super::stage::{correct_gamma, wrapped_stage};
use super::{highest, masked_share, panel, relative_phase, ripple_entry, wrapped_panel};
use crate::error::ReconError;
use crate::manifest::{Entries, SpatialInfo};
use crate::pipeline::{DecodeResult, INTERMEDIATE_DIR};
use crate::plan::PlanError;
use crate::unwrapping::{Context, Spatial, decoded};

/// N-step phase shifting of one frequency (the highest of the capture), then spatial
/// unwrapping (`method`): for single-frequency captures such as the classic three-step
/// scans, where no temporal unwrapping is possible. Gamma correction and the phase filter
/// apply as for the temporal methods. Like FTP, the result is fixed only up to a constant
/// `2πk`; it is written as decoded (`phase_reference = "relative"` in the manifest).
pub(crate) fn decode(ctx: &Context<'_>, method: &dyn Spatial) -> Result<DecodeResult, ReconError> {
    let (capture, opts, suite) = (ctx.capture, ctx.opts, ctx.suite);
    let (w, h) = (capture.frames.width, capture.frames.height);
    let n = w * h;
    let pattern = &capture.spec.pattern;
    if pattern.steps < 3 {
        return Err(PlanError::TooFewSteps { steps: pattern.steps }.into());
    }
    let freqs = &pattern.frequencies;
    let hi = highest(freqs);
    let f = freqs[hi];
    let mut st = wrapped_stage(capture, opts)?;
    let mut warnings = Vec::new();
    let mut entries = Entries::default();
    let nvalid = st.valid.iter().filter(|&&v| v).count();
    masked_share(nvalid, n, opts, &mut warnings)?;
    if freqs.len() > 1 {
        warnings.push(format!(
            "spatial unwrapping uses only the highest frequency ({f}); the capture's other \
             frequencies {:?} are not used (a temporal unwrapping method uses them all)",
            freqs.iter().filter(|&&g| g != f).collect::<Vec<_>>()
        ));
    }
    let corrected = suite.gamma_correct;
    if corrected {
        correct_gamma(capture, &mut st, hi, &mut entries)?;
    }
    let modulation = std::mem::take(&mut st.weight[hi]);
    let mut phase = method.unwrap(&st.wrapped[hi], &modulation, &st.valid, w, h)?;
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&st.valid), filt, true);
    }
    warnings.push(relative_phase());
    ripple_entry(&phase, w, pattern.steps as usize, corrected, &mut entries);
    entries.spatial = Some(SpatialInfo {
        frequency: Some(f),
        spatial_unwrap: Some(method.name().into()),
        steps: Some(pattern.steps),
        ..Default::default()
    });
    let mut panels = Vec::new();
    if opts.intermediates {
        panels.push(wrapped_panel(f, corrected, std::mem::take(&mut st.wrapped[hi])));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/unwrapped.npy"),
            "unwrapped_phase",
            format!("Spatially unwrapped phase ({})", method.name()),
            "eq. 15",
            phase.clone(),
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/background.npy"),
            "background",
            format!("Background A, f = {f}"),
            "",
            std::mem::take(&mut st.background),
        ));
    }
    let valid: Vec<bool> = phase.iter().zip(&st.valid).map(|(p, &v)| v && p.is_finite()).collect();
    for (p, &v) in phase.iter_mut().zip(&valid) {
        if !v {
            *p = f32::NAN;
        }
    }
    reference_heights(
        capture,
        suite,
        f,
        true,
        &phase,
        &valid,
        &mut panels,
        &mut entries,
        &mut warnings,
    )?;
    Ok(DecodeResult {
        decoded: decoded(w, h, phase, modulation, &valid),
        frequency: f,
        method: "phase-shift".into(),
        unwrap: method.name().into(),
        panels,
        entries,
        warnings,
    })
}
