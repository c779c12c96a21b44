//! The wrapped-phase stage shared by the phase-shift decoders, and gamma ripple removal.

use rayon::prelude::*;

use super::frame_f32;
use crate::decode::{DecodePlan, Decoded, Thresholds};
use crate::error::ReconError;
use crate::fastmath::TAU;
use crate::frames::FrameData;
use crate::gamma::RippleCorrection;
use crate::pipeline::{Capture, ReconstructOptions};
use crate::plan::PlanError;
use crate::unwrap::UnwrapMethod;

/// Wrapped phases (`[0, 2π)`), modulations `B` per frequency, validity, highest modulation and background.
pub(crate) struct Wrapped {
    pub(crate) wrapped: Vec<Vec<f32>>,
    pub(crate) weight: Vec<Vec<f32>>,
    pub(crate) valid: Vec<bool>,
    pub(crate) modulation: Vec<f32>,
    pub(crate) background: Vec<f32>,
}

/// The wrapped phases of every frequency: the streaming decoder's wrapped-phase stage when its
/// scheme plans the set, else a plain N-step pass.
pub(crate) fn wrapped_stage(
    capture: &Capture,
    opts: &ReconstructOptions,
) -> Result<Wrapped, ReconError> {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
    let th = Thresholds {
        min_modulation: opts.min_modulation,
        saturation,
        min_background: opts.min_background,
    };
    let nf = pattern.frequencies.len();
    let hi = super::highest(&pattern.frequencies);
    // The streaming decoder's wrapped-phase stage when its scheme accepts the set.
    if let Ok(plan) = DecodePlan::new(pattern, w, h, UnwrapMethod::Auto, th) {
        let mut decoded = Decoded::new(w, h);
        let mut inter = plan.new_intermediates();
        match &capture.frames.data {
            FrameData::U8(f) => {
                let r: Vec<&[u8]> = f.iter().map(Vec::as_slice).collect();
                plan.decode(&r, &mut decoded, Some(&mut inter));
            }
            FrameData::U16(f) => {
                let r: Vec<&[u16]> = f.iter().map(Vec::as_slice).collect();
                plan.decode(&r, &mut decoded, Some(&mut inter));
            }
        }
        // One modulation map (the highest frequency's): equal weights per pixel.
        return Ok(Wrapped {
            wrapped: inter.wrapped,
            weight: vec![decoded.modulation.clone(); nf],
            valid: decoded.mask.iter().map(|&m| m != 0).collect(),
            modulation: decoded.modulation,
            background: inter.background,
        });
    }
    if pattern.steps < 3 {
        return Err(PlanError::TooFewSteps { steps: pattern.steps }.into());
    }
    let n = pattern.steps as usize;
    let shift = f32::from(pattern.shift);
    let off = pattern.offset as f32;
    let mut wrapped = vec![vec![0f32; w * h]; nf];
    let mut weight = vec![vec![0f32; w * h]; nf];
    let mut valid = vec![true; w * h];
    let mut background = vec![0f32; w * h];
    let min_c2s2 = (opts.min_modulation * n as f32 / 2.0).powi(2);
    for fi in 0..nf {
        let frames: Vec<Vec<f32>> =
            (0..n).map(|k| frame_f32(&capture.frames, capture.spec.frame_index(fi, k))).collect();
        let (cw, sw): (Vec<f32>, Vec<f32>) = (0..n)
            .map(|k| {
                let d = TAU * k as f32 / n as f32;
                (d.cos(), -shift * d.sin())
            })
            .unzip();
        let is_hi = fi == hi;
        wrapped[fi]
            .par_iter_mut()
            .zip(weight[fi].par_iter_mut())
            .zip(valid.par_iter_mut())
            .zip(background.par_iter_mut())
            .enumerate()
            .for_each(|(p, (((wr, wt), ok), bg))| {
                let (mut c, mut s, mut sum, mut mx) = (0f32, 0f32, 0f32, 0f32);
                for k in 0..n {
                    let v = frames[k][p];
                    c += v * cw[k];
                    s += v * sw[k];
                    sum += v;
                    mx = mx.max(v);
                }
                let c2s2 = c * c + s * s;
                let ph = crate::fastmath::atan2(s, c) - off;
                let ph = ph.rem_euclid(TAU);
                *wr = if ph >= TAU { 0.0 } else { ph };
                *wt = c2s2.sqrt() * (2.0 / n as f32);
                *ok &= c2s2 >= min_c2s2 && mx < saturation && sum >= opts.min_background * n as f32;
                if is_hi {
                    *bg = sum / n as f32;
                }
            });
    }
    let modulation = weight[hi].clone();
    Ok(Wrapped { wrapped, weight, valid, modulation, background })
}

/// Gamma: estimates it from the frames of frequency `hi` ([`crate::gamma::estimate`]) and
/// removes its ripple from every wrapped phase of `st`; records it in `extra`.
pub(crate) fn correct_gamma(
    capture: &Capture,
    st: &mut Wrapped,
    hi: usize,
    entries: &mut crate::manifest::Entries,
) -> Result<f64, ReconError> {
    let pattern = &capture.spec.pattern;
    let steps = pattern.steps as usize;
    let frames: Vec<Vec<f32>> =
        (0..steps).map(|k| frame_f32(&capture.frames, capture.spec.frame_index(hi, k))).collect();
    let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
    let (g, r) = crate::gamma::estimate(&refs, pattern.shift, &st.valid)?;
    let corr = RippleCorrection::new(g, steps);
    for wr in st.wrapped.iter_mut() {
        wr.par_iter_mut().for_each(|p| {
            let c = corr.correct(*p).rem_euclid(TAU);
            *p = if c >= TAU { 0.0 } else { c };
        });
    }
    entries.gamma = Some(crate::manifest::GammaInfo {
        estimated: Some(g),
        harmonic_ratio_c2_c1: Some(r),
        ..Default::default()
    });
    Ok(g)
}
