//! Number-theoretic unwrapping for coprime sets ([`crate::number_theory`]): a lookup of the
//! fringe orders from the wrapped phases, with a vote-agreement confidence in `0..1`.

use super::{Context, Orders, Stage, Temporal};
use crate::error::ReconError;
use crate::number_theory::NumberTheoreticPlan;
use crate::pipeline::share;

/// Default minimum confidence.
const MIN_CONFIDENCE: f32 = 0.3;

/// Number-theoretic lookup.
pub(crate) struct NumberTheoretic;

impl Temporal for NumberTheoretic {
    fn name(&self) -> &'static str {
        "number-theoretic"
    }

    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        warnings: &mut Vec<String>,
        _entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError> {
        let freqs = &ctx.capture.spec.pattern.frequencies;
        let plan = NumberTheoreticPlan::new(freqs)?;
        let n = ctx.capture.frames.width * ctx.capture.frames.height;
        let (mut phase, mut order, mut confidence) =
            (vec![f32::NAN; n], vec![0f32; n], vec![0f32; n]);
        let w = &st.wrapped;
        let wr: Vec<&[f32]> = w.wrapped.iter().map(Vec::as_slice).collect();
        plan.decode(&wr, &w.valid, &mut phase, &mut order, &mut confidence);
        let min = ctx.suite.min_confidence.unwrap_or(MIN_CONFIDENCE);
        let mut valid = w.valid.clone();
        let mut flagged = 0;
        for p in 0..n {
            if valid[p] && confidence[p] < min {
                valid[p] = false;
                flagged += 1;
            }
        }
        if flagged > 0 {
            warnings.push(format!(
                "{} of valid pixels masked: number-theoretic votes disagree or confidence below {min}",
                share(flagged, st.nvalid)
            ));
        }
        let frequency = freqs[crate::methods::highest(freqs)];
        Ok(Orders { phase, order, confidence, valid, frequency, unwrap: self.name() })
    }
}
