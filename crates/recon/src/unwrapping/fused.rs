//! Fused maximum-likelihood unwrapping over every frequency ([`crate::fused`]), with a
//! per-pixel probability of a wrong fringe order (from the log-likelihood ratio against the
//! runner-up and the estimated noise), thresholded by a wrong-order rate
//! ([`SuiteOptions::max_wrong_rate`](crate::plan::SuiteOptions::max_wrong_rate)).
//!
//! Without gamma correction the wrapped stage, the fused kernel and its confidence test run in
//! one streaming pass ([`DecodePlan::decode_fused`]) with no full-size wrapped maps; a set the
//! fused decoder rejects takes the general path, which reports why.

use rayon::prelude::*;

use super::{Context, Orders, Stage, Temporal};
use crate::decode::{DecodePlan, Decoded, Thresholds};
use crate::error::ReconError;
use crate::frames::FrameData;
use crate::fused::{
    ConfidenceSummary, ConfidenceTest, DEFAULT_MAX_WRONG_RATE, FusedOut, FusedPlan,
    finish_confidence,
};
use crate::methods::stage::Wrapped;
use crate::pipeline::share;
use crate::unwrap::UnwrapMethod;

/// Fused maximum likelihood.
pub(crate) struct Fused;

fn test(ctx: &Context<'_>) -> ConfidenceTest {
    ConfidenceTest {
        sigma: ctx.suite.noise_sigma,
        max_wrong_rate: ctx.suite.max_wrong_rate.unwrap_or(DEFAULT_MAX_WRONG_RATE),
        min_llr: ctx.suite.min_confidence.unwrap_or(f32::NEG_INFINITY),
    }
}

impl Temporal for Fused {
    fn name(&self) -> &'static str {
        "fused"
    }

    fn stage(&self, ctx: &Context<'_>) -> Result<Stage, ReconError> {
        let freqs = &ctx.capture.spec.pattern.frequencies;
        let streamed = match FusedPlan::new(freqs) {
            Ok(plan) if !ctx.suite.gamma_correct => streaming_pass(ctx, &plan, test(ctx)),
            _ => None,
        };
        match streamed {
            Some((wrapped, orders, summary)) => {
                Ok(Stage { wrapped, nvalid: summary.valid, streamed: Some((orders, summary)) })
            }
            None => {
                let wrapped = crate::methods::stage::wrapped_stage(ctx.capture, ctx.opts)?;
                let nvalid = wrapped.valid.iter().filter(|&&v| v).count();
                Ok(Stage { wrapped, nvalid, streamed: None })
            }
        }
    }

    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        warnings: &mut Vec<String>,
        entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError> {
        let plan = FusedPlan::new(&ctx.capture.spec.pattern.frequencies)?;
        let rate = test(ctx).max_wrong_rate;
        let (orders, s) = match st.streamed.take() {
            Some(done) => done,
            None => general(ctx, &plan, &st.wrapped),
        };
        if s.flagged > 0 {
            warnings.push(format!(
                "{} of valid pixels masked: probability of a wrong fringe order above {:.2e} \
                 (log-likelihood ratio below {:.2} nats), for an expected wrong-order share of \
                 at most {rate:.1e} (option max_wrong_rate)",
                share(s.flagged, s.valid),
                s.max_kept_probability(),
                s.min_llr,
            ));
        }
        let finite = |x: f32| x.is_finite().then_some(x);
        entries.fused = Some(crate::manifest::FusedInfo {
            noise_sigma: Some(s.sigma),
            kappa: Some(s.kappa),
            flagged: Some(s.flagged),
            min_confidence: finite(s.min_llr),
            max_wrong_rate: Some(rate),
            flagged_share: Some(s.flagged_share()),
            expected_wrong_share: Some(s.expected_wrong),
            expected_wrong_share_kept: Some(s.expected_wrong_kept),
            min_lattice_distance_cycles: Some(plan.min_distance()),
            ..Default::default()
        });
        Ok(orders)
    }

    fn confidence_title(&self) -> String {
        "Probability of a wrong fringe order (from the log-likelihood ratio vs the runner-up and \
         the estimated noise)"
            .into()
    }
}

/// The fused kernel on full-size wrapped maps (after gamma correction).
fn general(ctx: &Context<'_>, plan: &FusedPlan, st: &Wrapped) -> (Orders, ConfidenceSummary) {
    let pattern = &ctx.capture.spec.pattern;
    let n = ctx.capture.frames.width * ctx.capture.frames.height;
    let t = test(ctx);
    let (mut phase, mut order, mut confidence) = (vec![f32::NAN; n], vec![0f32; n], vec![0f32; n]);
    let wr: Vec<&[f32]> = st.wrapped.iter().map(Vec::as_slice).collect();
    let wt: Vec<&[f32]> = st.weight.iter().map(Vec::as_slice).collect();
    let mut resid = vec![0f32; n];
    let out = FusedOut {
        phase: &mut phase,
        order: &mut order,
        margin: &mut confidence,
        resid: &mut resid,
    };
    plan.decode(&wr, &wt, out);
    let mut valid = st.valid.clone();
    let steps = pattern.steps as usize;
    let (w, nf) = (ctx.capture.frames.width, pattern.frequencies.len());
    let s = finish_confidence(&mut confidence, &resid, &phase, w, &mut valid, nf, steps, t);
    let frequency = pattern.frequencies[crate::methods::highest(&pattern.frequencies)];
    (Orders { phase, order, confidence, valid, frequency, unwrap: "fused" }, s)
}

/// The wrapped stage, the fused kernel and its confidence test in one streaming pass, when the
/// streaming decoder plans the set. `None` otherwise. The wrapped maps are only kept with
/// intermediates. The returned validity already excludes the pixels the test masked.
fn streaming_pass(
    ctx: &Context<'_>,
    plan: &FusedPlan,
    test: ConfidenceTest,
) -> Option<(Wrapped, Orders, ConfidenceSummary)> {
    let (capture, opts) = (ctx.capture, ctx.opts);
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let th = Thresholds {
        min_modulation: opts.min_modulation,
        saturation: opts.saturation.unwrap_or(capture.frames.full_scale()),
        min_background: opts.min_background,
    };
    let dp = DecodePlan::new(pattern, w, h, UnwrapMethod::Auto, th).ok()?;
    let mut decoded = Decoded::new(w, h);
    let mut inter = opts.intermediates.then(|| dp.new_intermediates());
    let mut confidence = vec![0f32; w * h];
    let summary = match &capture.frames.data {
        FrameData::U8(f) => {
            let r: Vec<&[u8]> = f.iter().map(Vec::as_slice).collect();
            dp.decode_fused(plan, &r, &mut decoded, &mut confidence, test, inter.as_mut())
        }
        FrameData::U16(f) => {
            let r: Vec<&[u16]> = f.iter().map(Vec::as_slice).collect();
            dp.decode_fused(plan, &r, &mut decoded, &mut confidence, test, inter.as_mut())
        }
    };
    let (wrapped, background, order) =
        inter.map(|i| (i.wrapped, i.background, i.order)).unwrap_or_default();
    let valid: Vec<bool> = decoded.mask.par_iter().map(|&m| m != 0).collect();
    let frequency = pattern.frequencies[crate::methods::highest(&pattern.frequencies)];
    let orders = Orders {
        phase: decoded.phase,
        order,
        confidence,
        valid: valid.clone(),
        frequency,
        unwrap: "fused",
    };
    let st =
        Wrapped { wrapped, weight: Vec::new(), valid, modulation: decoded.modulation, background };
    Some((st, orders, summary))
}
