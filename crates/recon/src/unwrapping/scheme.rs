//! Heterodyne (paper eqs. 16–25) and hierarchical unwrapping ([`crate::unwrap::Scheme`]).
//!
//! When the streaming decoder plans the set and no option of the general decoder is asked for
//! (gamma correction, a phase filter, reference-plane heights, an FTP frame) and the capture
//! has no Gray code, the streaming decoder ([`crate::pipeline::decode_phase_shift`]) runs,
//! with its beat-phase panels; otherwise the general temporal decoder.

use rayon::prelude::*;

use super::{Context, Orders, Stage, Temporal};
use crate::error::ReconError;
use crate::pipeline::{DecodeResult, NoProgress};
use crate::unwrap::{Scheme, UnwrapMethod};

/// A scheme of [`crate::unwrap`]: heterodyne or hierarchical.
pub(crate) struct SchemeUnwrap(UnwrapMethod);

/// Multi-frequency heterodyne.
pub(crate) const HETERODYNE: SchemeUnwrap = SchemeUnwrap(UnwrapMethod::Heterodyne);
/// Hierarchical from the unit frequency.
pub(crate) const HIERARCHICAL: SchemeUnwrap = SchemeUnwrap(UnwrapMethod::Hierarchical);

impl SchemeUnwrap {
    /// True when the streaming decoder runs this request.
    pub(crate) fn streams(ctx: &Context<'_>) -> bool {
        let s = ctx.suite;
        let general =
            s.gamma_correct || s.phase_filter.is_some() || s.reference_plane || s.frame.is_some();
        ctx.capture.spec.gray.is_none()
            && !general
            && Scheme::plan(&ctx.capture.spec.pattern.frequencies, UnwrapMethod::Auto).is_ok()
    }
}

impl Temporal for SchemeUnwrap {
    fn name(&self) -> &'static str {
        self.0.name()
    }

    fn direct(&self, ctx: &Context<'_>) -> Option<Result<DecodeResult, ReconError>> {
        if !Self::streams(ctx) {
            return None;
        }
        let mut opts = ctx.opts.clone();
        opts.unwrap = self.0;
        Some(crate::pipeline::decode_phase_shift(ctx.capture, &opts, &mut NoProgress))
    }

    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        _warnings: &mut Vec<String>,
        _entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError> {
        let freqs = &ctx.capture.spec.pattern.frequencies;
        let n = ctx.capture.frames.width * ctx.capture.frames.height;
        let scheme = Scheme::plan(freqs, self.0)?;
        let (mut phase, mut order) = (vec![f32::NAN; n], vec![0f32; n]);
        let wr = &st.wrapped.wrapped;
        phase.par_iter_mut().zip(order.par_iter_mut()).enumerate().for_each(|(p, (ph, or))| {
            let v: Vec<f64> = wr.iter().map(|w| f64::from(w[p])).collect();
            let (u, k) = scheme.unwrap_pixel(&v);
            *ph = u as f32;
            *or = k as f32;
        });
        Ok(Orders {
            phase,
            order,
            confidence: vec![1f32; n],
            valid: st.wrapped.valid.clone(),
            frequency: scheme.highest_frequency(),
            unwrap: scheme.method_name(),
        })
    }
}
