//! Temporal decoding: N-step phase shifting of every frequency, then a temporal unwrapping
//! method ([`crate::unwrapping::Temporal`]) orders the fringes. Gamma ripple removal (before
//! the orders), the phase filter and reference-plane heights (after) are the same for every
//! method.

use super::heights::reference_heights;
use super::stage::correct_gamma;
use super::{highest, masked_share, panel, ripple_entry, wrapped_panel};
use crate::error::ReconError;
use crate::manifest::Entries;
use crate::pipeline::{DecodeResult, INTERMEDIATE_DIR, Panel};
use crate::unwrapping::{Context, Orders, Stage, Temporal, decoded};

/// Decodes `ctx` with the temporal method `method`.
pub(crate) fn decode(ctx: &Context<'_>, method: &dyn Temporal) -> Result<DecodeResult, ReconError> {
    if let Some(r) = method.direct(ctx) {
        return r;
    }
    let capture = ctx.capture;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let freqs = &capture.spec.pattern.frequencies;
    let mut st = method.stage(ctx)?;
    let mut warnings = Vec::new();
    let mut entries = Entries::default();
    masked_share(st.nvalid, w * h, ctx.opts, &mut warnings)?;
    let hi = highest(freqs);
    let corrected = ctx.suite.gamma_correct;
    if corrected {
        correct_gamma(capture, &mut st.wrapped, hi, &mut entries)?;
    }
    let mut o = method.orders(ctx, &mut st, &mut warnings, &mut entries)?;
    if let Some(filt) = ctx.suite.phase_filter {
        o.phase = crate::filters::filter_phase(&o.phase, w, h, Some(&o.valid), filt, true);
    }
    for (p, v) in o.phase.iter_mut().zip(o.valid.iter_mut()) {
        if !*v || !p.is_finite() {
            *p = f32::NAN;
            *v = false;
        }
    }
    if !o.valid.iter().any(|&v| v) {
        return Err(ReconError::AllOrdersMasked {
            method: method.name(),
            pixels: st.nvalid,
            min_confidence: ctx.suite.min_confidence,
        });
    }
    ripple_entry(&o.phase, w, capture.spec.pattern.steps as usize, corrected, &mut entries);
    let mut panels = Vec::new();
    if ctx.opts.intermediates {
        panels = intermediates(ctx, method, &mut st, &mut o, corrected);
    }
    reference_heights(
        capture,
        ctx.suite,
        o.frequency,
        false,
        &o.phase,
        &o.valid,
        &mut panels,
        &mut entries,
        &mut warnings,
    )?;
    let modulation = std::mem::take(&mut st.wrapped.modulation);
    Ok(DecodeResult {
        decoded: decoded(w, h, o.phase, modulation, &o.valid),
        frequency: o.frequency,
        method: "phase-shift".into(),
        unwrap: o.unwrap.into(),
        panels,
        entries,
        warnings,
    })
}

/// The intermediate maps: wrapped phases, fringe order, confidence and background.
fn intermediates(
    ctx: &Context<'_>,
    method: &dyn Temporal,
    st: &mut Stage,
    o: &mut Orders,
    corrected: bool,
) -> Vec<Panel> {
    let freqs = &ctx.capture.spec.pattern.frequencies;
    let mut panels = Vec::new();
    for (fi, wr) in st.wrapped.wrapped.iter().enumerate() {
        let f = freqs[fi];
        panels.push(wrapped_panel(f, corrected, wr.clone()));
    }
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/order.npy"),
        "fringe_order",
        format!("Fringe order k ({}), f = {}", method.name(), o.frequency),
        "eq. 15",
        std::mem::take(&mut o.order),
    ));
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/confidence.npy"),
        "confidence",
        method.confidence_title(),
        "",
        std::mem::take(&mut o.confidence),
    ));
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/background.npy"),
        "background",
        format!("Background A, f = {}", freqs[highest(freqs)]),
        "",
        std::mem::take(&mut st.wrapped.background),
    ));
    panels
}
