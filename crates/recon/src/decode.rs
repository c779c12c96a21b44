//! The fast N-step phase-shift decoder with temporal unwrapping.
//!
//! Plan, then execute: [`DecodePlan::new`] fixes the steps, per-step `cos`/`sin` weights, the
//! unwrapping [`Scheme`] and the validity thresholds; [`DecodePlan::decode`] turns the raw
//! frames (`u8` or `u16`, read directly) into absolute phase, modulation and mask.
//!
//! How it is fast:
//! * rows are streamed: rayon splits the image into bands of rows, each band walks its rows in
//!   blocks of one SIMD vector ([`BLOCK`] pixels, [`BLOCK_AVX512`] on AVX-512), so every
//!   intermediate of a block is a register; no float copy of a frame is ever made, so peak
//!   memory is the input plus the outputs;
//! * steps are accumulated four frames per pass, so the `cos`/`sin` sums stay in registers;
//! * `atan2` and rounding are branch-free polynomials ([`crate::fastmath`]) that auto-vectorise;
//! * the same generic code is compiled once per instruction set by [`crate::simd::run`]
//!   (AVX-512, AVX2 + FMA, the baseline target; picked at run time). All are plain IEEE
//!   arithmetic in the same order, so they agree bit for bit (tested);
//! * the common capture (three frequencies, four steps, heterodyne, no intermediates) has a
//!   kernel of its own, `block_het3`, with the frames handed over in the scheme's order, so no
//!   array of a block is indexed at run time (see below).
//!
//! Intermediates (wrapped phases, beats, orders, background) are only written when the caller
//! passes an [`Intermediates`] to fill.
//!
//! # What a profile of the AVX2 build showed
//! On a 2-core AMD EPYC (AVX2 + FMA, no AVX-512) `perf record` of `fringe bench --filter
//! phase-shift-heterodyne` (`perf annotate -s fringe_recon::decode::band_avx2`) found the
//! arithmetic itself (four-step sums, `atan2`, unwrapping) vectorised, but two things around it:
//! * the per-pixel output loop (validity, phase select, `sqrt` of the modulation, mask) compiled
//!   to scalar code with branches (`vucomiss`/`setae`/`vsqrtss`, one pixel at a time): the
//!   short-circuit `&&` and the `bool` array `&=`-ed once per frequency kept LLVM from
//!   vectorising it. It is now branch-free: the smallest `C² + S²` over the frequencies is kept
//!   as a float and compared once, the tests are combined with `&`, the outputs are selects;
//! * with 64-pixel blocks every stage's arrays (sums, wrapped phases, beats, orders) lived on
//!   the stack, and much of the remaining time was stores and reloads between the stages
//!   (`vmovups %ymm, 0x…(%rsp)` among the hottest instructions). A block is now one vector, so
//!   those arrays are registers.
//!
//! Together these took the AVX2 kernel from about 74 to about 44 CPU-ms per 12-frame
//! 2448×2048 decode (task-clock of the decode alone, same machine, same load), with outputs
//! bit-identical to before: the block size and the branch-free form change no arithmetic.
//!
//! What remained in the general `block` was a frequency loop of run-time length (3 of up to
//! [`MAX_FREQUENCIES`]) and run-time scheme indices (`wr[idx[0]]`…), so the wrapped phases
//! still went through the stack and every block branched on the scheme and the step count.
//! `block_het3` takes the frames in the scheme's order with constant indices, the same
//! operations in the same order (bit-identical, tested). One loaded run on a 2-core Intel Xeon
//! with AVX-512 (`fringe bench --filter phase-shift`, medians of 5): heterodyne 1.79× the
//! read+write floor on AVX-512, 4.38× on AVX2, 6.18× portable; the machine was shared, so
//! only ratios of that one run count.
//!
//! A later profile of `block_het3` on the AMD EPYC (`perf annotate -s fringe_recon::simd::avx2`,
//! `--sort srcline`) found its unwrapping and output loops scalar again: the whole of eqs. 16–25
//! in `vsubss`/`vaddss`/`vmulss`, one pixel at a time, inside a branch per pixel. LLVM unrolls
//! the 8-pixel loops fully before vectorising; with the absolute phase used only by
//! `if valid { abs } else { NaN }` it sank each pixel's unwrapping into a branch on its validity
//! (a select turned into control flow), and the `swap` test in the loop added another branch.
//! Now `swap` is a constant parameter, the absolute phases are kept whole (`black_box`) before
//! a separate output loop, and the NaN select is done on bits with an opaque mask
//! (`select_nan`). Same arithmetic in the same order (outputs bit-identical); on that machine
//! the default build went from 34 ms to 21 ms per 12-frame 2448×2048 decode (medians of 5,
//! the same run's read+write floor 6.3 ms: 5.5× → 3.4×). What remains is the arithmetic
//! itself: `atan2` (about a third of the samples) and the wrapping selects.

use std::f64::consts::TAU as TAU64;

use rayon::prelude::*;

use crate::capture::PatternSpec;
use crate::error::ReconError;
use crate::fastmath::{TAU, atan2, round, wrap_positive};
use crate::fused::{
    ConfidenceSummary, ConfidenceTest, FusedPlan, LLR_BINNED, WrongOrderHistogram,
    wrong_order_probability,
};
use crate::plan::PlanError;
use crate::simd;
pub use crate::simd::SimdPath;
use crate::unwrap::{Scheme, UnwrapMethod};

/// Pixels per block of the inner loops on the AVX2 and portable builds: one AVX2 vector, so
/// every per-block array is one register and the stages never store to and reload from the
/// stack (see the module doc). The AVX-512 build uses [`BLOCK_AVX512`].
pub const BLOCK: usize = 8;
/// Pixels per block on the AVX-512 build: one 16-lane vector.
pub const BLOCK_AVX512: usize = 16;
/// Most frequencies one capture may have.
pub const MAX_FREQUENCIES: usize = 8;
/// Rows per parallel work item.
const BAND_ROWS: usize = 8;
/// Pixels the fused decoder's noise pre-pass samples (whole rows, spread over the image):
/// the median residual then has a relative standard error of about 1%.
const NOISE_SAMPLE_PIXELS: usize = 1 << 15;
/// Fewest rows of that sample, so it sees the whole height of the scene.
const NOISE_SAMPLE_MIN_ROWS: usize = 16;
/// Fewest valid pixels the sample needs; with fewer (a small object) it takes four times
/// the rows, up to all of them.
const NOISE_SAMPLE_MIN_VALID: usize = 1 << 12;

/// A camera sample type the decoder reads directly (`u8` or `u16`; sealed).
pub trait Sample: Copy + Send + Sync + private::Sealed {
    /// The sample as `f32`.
    fn to_f32(self) -> f32;
}
impl Sample for u8 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl Sample for u16 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
mod private {
    use super::{Band, DecodePlan, SimdPath};
    /// Seals [`super::Sample`], and holds the kernel entry as a non-generic method per type so
    /// the kernel is compiled (and optimised) in this crate, never re-instantiated in callers
    /// built at a lower optimisation level.
    #[allow(private_interfaces)]
    pub trait Sealed: Sized {
        fn run_bands(
            plan: &DecodePlan,
            path: SimdPath,
            frames: &[&[Self]],
            bands: Vec<Band<'_>>,
        ) -> super::PassCounts;
    }
    /// The kernel entry for each sample type (the same body, compiled per type here).
    macro_rules! sealed {
        ($($t:ty),*) => {$(
            #[allow(private_interfaces)]
            impl Sealed for $t {
                fn run_bands(
                    plan: &DecodePlan,
                    path: SimdPath,
                    frames: &[&[$t]],
                    bands: Vec<Band<'_>>,
                ) -> super::PassCounts {
                    super::run_bands(plan, path, frames, bands)
                }
            }
        )*};
    }
    sealed!(u8, u16);
}

/// What the fused confidence test found in a pass: valid pixels, pixels masked in the pass
/// (below [`ConfidenceTest::min_llr`]) and the valid pixels by confidence.
#[derive(Default)]
struct PassCounts {
    valid: usize,
    flagged: usize,
    hist: WrongOrderHistogram,
}

impl PassCounts {
    fn merge(mut self, o: PassCounts) -> PassCounts {
        self.valid += o.valid;
        self.flagged += o.flagged;
        self.hist = self.hist.merge(&o.hist);
        self
    }
}

/// Runs every band; returns the fused confidence test's counts over all bands (zero without
/// the fused decoder).
fn run_bands<T: Sample>(
    plan: &DecodePlan,
    path: SimdPath,
    frames: &[&[T]],
    bands: Vec<Band<'_>>,
) -> PassCounts {
    bands
        .into_par_iter()
        .fold(PassCounts::default, |mut acc, mut band| {
            let k = BandKernel { plan, frames, band: &mut band, counts: &mut acc };
            simd::run(path, k);
            acc
        })
        .reduce(PassCounts::default, PassCounts::merge)
}

/// One band of the decode as a [`simd::Kernel`]: blocks of one vector.
struct BandKernel<'p, 'f, 'b, 'o, T> {
    plan: &'p DecodePlan,
    frames: &'f [&'f [T]],
    band: &'b mut Band<'o>,
    counts: &'b mut PassCounts,
}

impl<T: Sample> simd::Kernel for BandKernel<'_, '_, '_, '_, T> {
    type Output = ();
    #[inline(always)]
    fn run<const LANES: usize>(self) {
        band_generic::<T, LANES>(self.plan, self.frames, self.band, self.counts)
    }
}

/// Validity thresholds of the decoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Minimum modulation `B` (grey levels of the input) at every frequency.
    pub min_modulation: f32,
    /// A pixel with any sample at or above this level is saturated (invalid).
    pub saturation: f32,
    /// Minimum background `A` (grey levels): darker pixels are shadow.
    pub min_background: f32,
}

/// The decoder's outputs, each `width × height` row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decoded {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Absolute phase of the highest frequency, rad; NaN where invalid.
    pub phase: Vec<f32>,
    /// Modulation `B` of the highest frequency, grey levels.
    pub modulation: Vec<f32>,
    /// 255 valid, 0 invalid.
    pub mask: Vec<u8>,
}

impl Decoded {
    /// Zeroed outputs for a `width × height` image.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Self { width, height, phase: vec![0.0; n], modulation: vec![0.0; n], mask: vec![0; n] }
    }

    /// Fraction of valid pixels.
    pub fn valid_fraction(&self) -> f64 {
        if self.mask.is_empty() {
            return 0.0;
        }
        self.mask.iter().filter(|&&m| m != 0).count() as f64 / self.mask.len() as f64
    }
}

/// Optional intermediate maps, each `width × height`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Intermediates {
    /// Wrapped phase of each frequency (capture order), in `[0, 2π)`.
    pub wrapped: Vec<Vec<f32>>,
    /// Beat phases of the heterodyne chain, in [`Scheme::beats`] order, in `[0, 2π)`.
    pub beats: Vec<Vec<f32>>,
    /// Fringe order `k` of the highest frequency.
    pub order: Vec<f32>,
    /// Background `A` of the highest frequency, grey levels.
    pub background: Vec<f32>,
}

/// A decode plan: steps, weights, unwrapping scheme and thresholds for one image size.
#[derive(Debug, Clone)]
pub struct DecodePlan {
    width: usize,
    height: usize,
    steps: usize,
    nfreq: usize,
    /// The capture's frequencies, capture order.
    freqs: Vec<u32>,
    cos_w: Vec<f32>,
    sin_w: Vec<f32>,
    /// Pattern offset reduced into `(−π, π]`.
    offset: f32,
    scheme: Scheme,
    /// `Some(shift)` for N = 4, decoded with [`four_step`].
    four_step: Option<f32>,
    hi: usize,
    /// `(min_modulation · N / 2)²`, compared with `C² + S²`.
    c2s2_min: f32,
    saturation: f32,
    /// `min_background · N`, compared with the sum of the highest frequency's samples.
    sum_min: f32,
    b_scale: f32,
    het: [f32; 2],
    hier_ratios: Vec<f32>,
}

impl DecodePlan {
    /// Plans the decode of a `width × height` capture of `pattern`.
    ///
    /// Errors: fewer than 3 steps, more than [`MAX_FREQUENCIES`], an unsolvable frequency set,
    /// or a threshold that is not a finite non-negative number.
    pub fn new(
        pattern: &PatternSpec,
        width: usize,
        height: usize,
        method: UnwrapMethod,
        thresholds: Thresholds,
    ) -> Result<Self, ReconError> {
        let n = pattern.steps as usize;
        if n < 3 {
            return Err(PlanError::TooFewSteps { steps: pattern.steps }.into());
        }
        if pattern.frequencies.len() > MAX_FREQUENCIES {
            let count = pattern.frequencies.len();
            return Err(PlanError::TooManyFrequencies { count, max: MAX_FREQUENCIES }.into());
        }
        for (option, v) in [
            ("min_modulation", thresholds.min_modulation),
            ("saturation", thresholds.saturation),
            ("min_background", thresholds.min_background),
        ] {
            // Saturation may be +inf (never saturated); everything else must be finite.
            if v.is_nan() || v < 0.0 || (v.is_infinite() && option != "saturation") {
                let limit = "a finite number >= 0";
                return Err(PlanError::OutOfRange { option, value: v.into(), limit }.into());
            }
        }
        let scheme = Scheme::plan(&pattern.frequencies, method)?;
        // φ = atan2(−shift·Σ I_k sin δ_k, Σ I_k cos δ_k) − offset, δ_k = 2πk/N (paper eq. 10).
        let shift = f64::from(pattern.shift);
        let (cos_w, sin_w) = (0..n)
            .map(|k| {
                let d = TAU64 * k as f64 / n as f64;
                (d.cos() as f32, (-shift * d.sin()) as f32)
            })
            .unzip();
        let mut off = pattern.offset.rem_euclid(TAU64);
        if off > std::f64::consts::PI {
            off -= TAU64;
        }
        let hi = scheme.highest();
        let het = match &scheme {
            Scheme::Heterodyne3 { freqs: [f1, f2, f3], .. } => {
                let f12 = f64::from(f1 - f2);
                let f123 = f64::from((f1 - f2).abs_diff(f2 - f3));
                [(f12 / f123) as f32, (f64::from(*f1) / f12) as f32]
            }
            Scheme::Heterodyne2 { freqs: [f1, f2], .. } => {
                [0.0, (f64::from(*f1) / f64::from(f1 - f2)) as f32]
            }
            _ => [0.0; 2],
        };
        let hier_ratios = match &scheme {
            Scheme::Hierarchical { freqs, .. } => std::iter::once(1.0)
                .chain(freqs.windows(2).map(|w| (f64::from(w[1]) / f64::from(w[0])) as f32))
                .collect(),
            _ => Vec::new(),
        };
        let half_n = n as f32 / 2.0;
        Ok(Self {
            width,
            height,
            steps: n,
            nfreq: pattern.frequencies.len(),
            freqs: pattern.frequencies.clone(),
            cos_w,
            sin_w,
            offset: off as f32,
            four_step: (n == 4).then_some(f32::from(pattern.shift)),
            scheme,
            hi,
            c2s2_min: (thresholds.min_modulation * half_n).powi(2),
            saturation: thresholds.saturation,
            sum_min: thresholds.min_background * n as f32,
            b_scale: 2.0 / n as f32,
            het,
            hier_ratios,
        })
    }

    /// The unwrapping scheme.
    pub fn scheme(&self) -> &Scheme {
        &self.scheme
    }

    /// Number of frames the plan expects.
    pub fn frame_count(&self) -> usize {
        self.steps * self.nfreq
    }

    /// Empty intermediates of the right shape for this plan.
    pub fn new_intermediates(&self) -> Intermediates {
        let n = self.width * self.height;
        Intermediates {
            wrapped: vec![vec![0.0; n]; self.nfreq],
            beats: vec![vec![0.0; n]; self.scheme.beats().len()],
            order: vec![0.0; n],
            background: vec![0.0; n],
        }
    }

    /// Decodes `frames` (capture order, each `width × height`) on the best SIMD path.
    ///
    /// # Panics
    /// If the number of frames or any buffer's size does not match the plan.
    pub fn decode<T: Sample>(
        &self,
        frames: &[&[T]],
        out: &mut Decoded,
        inter: Option<&mut Intermediates>,
    ) {
        self.decode_with(SimdPath::detect(), frames, out, inter);
    }

    /// [`Self::decode`] on a chosen path (for tests and benchmarks).
    ///
    /// # Panics
    /// As [`Self::decode`], and if `path` is not supported by this CPU.
    pub fn decode_with<T: Sample>(
        &self,
        path: SimdPath,
        frames: &[&[T]],
        out: &mut Decoded,
        inter: Option<&mut Intermediates>,
    ) {
        assert!(path.is_supported(), "SIMD path {path:?} not supported by this CPU");
        let (w, h) = (self.width, self.height);
        let n = w * h;
        assert_eq!(frames.len(), self.frame_count(), "decode: wrong number of frames");
        assert!(frames.iter().all(|f| f.len() == n), "decode: frame size does not match plan");
        assert!(
            out.phase.len() == n && out.modulation.len() == n && out.mask.len() == n,
            "decode: output size does not match plan"
        );
        out.width = w;
        out.height = h;
        let bands = split_bands(self, out, inter, None);
        T::run_bands(self, path, frames, bands);
    }

    /// Decodes `frames` like [`Self::decode`], but unwraps with the fused maximum-likelihood
    /// decoder `fused` ([`crate::fused`]) and applies its confidence test, all inside the same
    /// streaming pass, so no full-size wrapped-phase or margin map is ever built.
    ///
    /// `out.phase` is the fused phase of the highest frequency and `confidence` receives every
    /// pixel's probability of a wrong fringe order ([`crate::fused::wrong_order_probability`]
    /// of its log-likelihood ratio `Λ` against the runner-up order). The pass also bins the
    /// valid pixels by `Λ`; from those bins follows the smallest `Λ` that keeps the expected
    /// wrong orders within `test.max_wrong_rate` of the valid pixels, and one more pass over
    /// the probabilities masks the pixels below it (and below `test.min_llr`) like ones that
    /// fail the modulation test (mask 0, phase NaN; their probability is still written). The
    /// inverse-variance
    /// weights are each frequency's own modulation `B_i²`. When `test.sigma` is `None` the
    /// noise is first estimated on a sample of whole rows spread over the image (about 2^15
    /// pixels: the median residual of its valid pixels), so the whole image is read once more
    /// only where a small object leaves that sample nearly empty. With `inter`, the wrapped
    /// phases, the fused order and the background are filled as by [`Self::decode`]; the beat
    /// maps are left untouched.
    ///
    /// # Panics
    /// As [`Self::decode`], if `fused` was planned for other frequencies, or if `confidence`
    /// is not `width × height` long.
    pub fn decode_fused<T: Sample>(
        &self,
        fused: &FusedPlan,
        frames: &[&[T]],
        out: &mut Decoded,
        confidence: &mut [f32],
        test: ConfidenceTest,
        inter: Option<&mut Intermediates>,
    ) -> ConfidenceSummary {
        self.decode_fused_with(SimdPath::detect(), fused, frames, out, confidence, test, inter)
    }

    /// [`Self::decode_fused`] on a chosen path (for tests and benchmarks).
    ///
    /// # Panics
    /// As [`Self::decode_fused`], and if `path` is not supported by this CPU.
    #[allow(clippy::too_many_arguments)]
    pub fn decode_fused_with<T: Sample>(
        &self,
        path: SimdPath,
        fused: &FusedPlan,
        frames: &[&[T]],
        out: &mut Decoded,
        confidence: &mut [f32],
        test: ConfidenceTest,
        inter: Option<&mut Intermediates>,
    ) -> ConfidenceSummary {
        assert!(path.is_supported(), "SIMD path {path:?} not supported by this CPU");
        let n = self.width * self.height;
        assert_eq!(frames.len(), self.frame_count(), "decode: wrong number of frames");
        assert!(frames.iter().all(|f| f.len() == n), "decode: frame size does not match plan");
        assert!(
            out.phase.len() == n && out.modulation.len() == n && out.mask.len() == n,
            "decode: output size does not match plan"
        );
        assert!(confidence.len() == n, "decode: fused output size does not match plan");
        assert_eq!(fused.frequencies(), &self.freqs[..], "decode: fused plan for another set");
        let kappa = match test.sigma {
            Some(_) => test.kappa(&mut [], self.nfreq, self.steps),
            None => self.sample_kappa(path, fused, frames, &test),
        };
        let k = ConfidenceTest::summary(kappa, self.steps, 0, 0).llr_per_margin;
        out.width = self.width;
        out.height = self.height;
        let fz =
            FusedArgs { plan: fused, confidence: &mut *confidence, llr: Some((k, test.min_llr)) };
        let bands = split_bands(self, out, inter, Some(fz));
        let pass = T::run_bands(self, path, frames, bands);
        // Each doubtful pixel's probability sharpened by its neighbours, then the rate
        // threshold from the whole image's probabilities and the pixels above it.
        crate::fused::refine_with_neighbours(confidence, &out.phase, self.width);
        let hist = crate::fused::histogram_of(confidence, &out.mask, |&m: &u8| m != 0);
        let (rate_llr, wrong, kept) = hist.threshold(test.max_wrong_rate, pass.valid);
        let mut flagged = pass.flagged;
        if rate_llr > test.min_llr {
            flagged += mask_doubtful(confidence, out, wrong_order_probability(rate_llr));
        }
        let mut s = ConfidenceTest::summary(kappa, self.steps, pass.valid, flagged);
        s.min_llr = rate_llr.max(test.min_llr);
        s.expected_wrong = wrong;
        s.expected_wrong_kept = kept;
        s
    }

    /// The noise pre-pass of [`Self::decode_fused`]: `κ` from the median residual of the
    /// valid pixels of whole rows spread evenly over the image.
    fn sample_kappa<T: Sample>(
        &self,
        path: SimdPath,
        fused: &FusedPlan,
        frames: &[&[T]],
        test: &ConfidenceTest,
    ) -> f32 {
        let (w, h) = (self.width, self.height);
        let mut rows = NOISE_SAMPLE_PIXELS.div_ceil(w.max(1)).max(NOISE_SAMPLE_MIN_ROWS).min(h);
        loop {
            let n = rows * w;
            let mut d = Decoded::new(w, rows);
            let (mut margin, mut resid) = (vec![0f32; n], vec![0f32; n]);
            let bands: Vec<Band<'_>> = d
                .phase
                .chunks_mut(w)
                .zip(d.modulation.chunks_mut(w))
                .zip(d.mask.chunks_mut(w))
                .zip(margin.chunks_mut(w).zip(resid.chunks_mut(w)))
                .enumerate()
                .map(|(i, (((phase, modulation), mask), (mg, rs)))| Band {
                    // Row centres of `rows` equal slices of the height: distinct rows.
                    y0: (2 * i + 1) * h / (2 * rows),
                    rows: 1,
                    phase,
                    modulation,
                    mask,
                    inter: None,
                    fused: Some(FusedSlices {
                        plan: fused,
                        confidence: mg,
                        resid: Some(rs),
                        llr: None,
                    }),
                })
                .collect();
            T::run_bands(self, path, frames, bands);
            let mut sample: Vec<f32> = resid
                .iter()
                .zip(&d.mask)
                .filter(|&(r, &m)| m != 0 && r.is_finite())
                .map(|(&r, _)| r)
                .collect();
            if sample.len() >= NOISE_SAMPLE_MIN_VALID || rows == h {
                return test.kappa(&mut sample, self.nfreq, self.steps);
            }
            rows = (rows * 4).min(h);
        }
    }
}

/// Masks the valid pixels of `out` whose probability of a wrong order (`prob`) is above `p_max`
/// (mask 0, phase NaN); returns how many.
fn mask_doubtful(prob: &[f32], out: &mut Decoded, p_max: f32) -> usize {
    const CHUNK: usize = 1 << 14;
    prob.par_chunks(CHUNK)
        .zip(out.mask.par_chunks_mut(CHUNK).zip(out.phase.par_chunks_mut(CHUNK)))
        .map(|(p, (m, ph))| {
            let mut n = 0u32;
            for ((&p, m), ph) in p.iter().zip(m.iter_mut()).zip(ph.iter_mut()) {
                // `!(p <= p_max)`: NaN is masked too. Branch-free, so it vectorises.
                let doubtful = (*m != 0) & !(p <= p_max);
                n += u32::from(doubtful);
                *m = if doubtful { 0 } else { *m };
                *ph = if doubtful { f32::NAN } else { *ph };
            }
            n as usize
        })
        .sum()
}

/// Synthetic 8-bit frames of `pattern` for a `width × height` camera, straight from the formula
/// `I_k = A + B cos(Phi + offset + shift·2πk/N)` with `A = 128`, `B = 100` and a smooth,
/// slightly tilted mapping from camera pixels to projector coordinates (for benchmarks and
/// tests; rendered in parallel).
pub fn synthetic_frames_u8(pattern: &PatternSpec, width: usize, height: usize) -> Vec<Vec<u8>> {
    let n = pattern.steps as usize;
    let mut frames = Vec::with_capacity(pattern.frame_count());
    for &f in &pattern.frequencies {
        for k in 0..n {
            let d = f64::from(pattern.shift) * TAU64 * k as f64 / n as f64 + pattern.offset;
            let mut frame = vec![0u8; width * height];
            frame.par_chunks_mut(width.max(1)).enumerate().for_each(|(y, row)| {
                for (x, v) in row.iter_mut().enumerate() {
                    // Unit phase in [0.02, 0.98)·2π, bent a little by a smooth "surface".
                    let t = x as f64 / width as f64;
                    let bend = 0.01 * (y as f64 / height.max(1) as f64 * 3.0).sin();
                    let phi1 = TAU64 * (0.02 + 0.96 * t + bend);
                    *v = (128.0 + 100.0 * (f64::from(f) * phi1 + d).cos()).round() as u8;
                }
            });
            frames.push(frame);
        }
    }
    frames
}

/// Reads every byte of `frames` once, in parallel bands like the decoder, and returns their
/// sum: the memory-bandwidth floor of a decode, for benchmarks to measure in the same run.
pub fn read_all(frames: &[&[u8]]) -> u64 {
    let len = frames.first().map_or(0, |f| f.len());
    let band = 64 * 1024;
    (0..len.div_ceil(band))
        .into_par_iter()
        .map(|b| {
            let r = b * band..((b + 1) * band).min(len);
            frames
                .iter()
                // Wrapping adds: vectorise even with overflow checks on (dev profile).
                .map(|f| f[r.clone()].iter().fold(0u32, |a, &v| a.wrapping_add(u32::from(v))))
                .map(u64::from)
                .sum::<u64>()
        })
        .sum()
}

/// One band of rows of every output.
pub(crate) struct Band<'a> {
    y0: usize,
    rows: usize,
    phase: &'a mut [f32],
    modulation: &'a mut [f32],
    mask: &'a mut [u8],
    inter: Option<InterBand<'a>>,
    fused: Option<FusedSlices<'a>>,
}

/// The fused decoder's plan, its confidence test and its extra outputs for the whole image.
struct FusedArgs<'a> {
    plan: &'a FusedPlan,
    confidence: &'a mut [f32],
    /// `(Λ per unit of raw margin, min Λ)`: the confidence test.
    llr: Option<(f32, f32)>,
}

/// [`FusedArgs`] for one band or one row of it.
struct FusedSlices<'a> {
    plan: &'a FusedPlan,
    /// `Λ` with a test in `llr`, else the raw margin.
    confidence: &'a mut [f32],
    /// Raw residuals, when wanted (the noise pre-pass).
    resid: Option<&'a mut [f32]>,
    llr: Option<(f32, f32)>,
}

impl FusedSlices<'_> {
    /// The outputs of pixels `r` (relative to this band).
    fn part(&mut self, r: std::ops::Range<usize>) -> FusedSlices<'_> {
        FusedSlices {
            plan: self.plan,
            confidence: &mut self.confidence[r.clone()],
            resid: self.resid.as_mut().map(|s| &mut s[r]),
            llr: self.llr,
        }
    }
}

struct InterBand<'a> {
    wrapped: Vec<&'a mut [f32]>,
    beats: Vec<&'a mut [f32]>,
    order: &'a mut [f32],
    background: &'a mut [f32],
}

fn take<'a, T>(slice: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let (head, tail) = std::mem::take(slice).split_at_mut(n);
    *slice = tail;
    head
}

fn split_bands<'a>(
    plan: &DecodePlan,
    out: &'a mut Decoded,
    inter: Option<&'a mut Intermediates>,
    mut fused: Option<FusedArgs<'a>>,
) -> Vec<Band<'a>> {
    let (w, h) = (plan.width, plan.height);
    let mut phase = out.phase.as_mut_slice();
    let mut modulation = out.modulation.as_mut_slice();
    let mut mask = out.mask.as_mut_slice();
    let mut inter = inter.map(|i| {
        assert!(
            i.wrapped.len() == plan.nfreq
                && i.beats.len() == plan.scheme.beats().len()
                && i.wrapped.iter().chain(&i.beats).all(|v| v.len() == w * h)
                && i.order.len() == w * h
                && i.background.len() == w * h,
            "decode: intermediates do not match plan (use DecodePlan::new_intermediates)"
        );
        (
            i.wrapped.iter_mut().map(|v| v.as_mut_slice()).collect::<Vec<_>>(),
            i.beats.iter_mut().map(|v| v.as_mut_slice()).collect::<Vec<_>>(),
            i.order.as_mut_slice(),
            i.background.as_mut_slice(),
        )
    });
    let mut bands = Vec::with_capacity(h.div_ceil(BAND_ROWS));
    let mut y0 = 0;
    while y0 < h {
        let rows = BAND_ROWS.min(h - y0);
        let len = rows * w;
        let ib = inter.as_mut().map(|(wr, be, or, bg)| InterBand {
            wrapped: wr.iter_mut().map(|s| take(s, len)).collect(),
            beats: be.iter_mut().map(|s| take(s, len)).collect(),
            order: take(or, len),
            background: take(bg, len),
        });
        let fb = fused.as_mut().map(|f| FusedSlices {
            plan: f.plan,
            confidence: take(&mut f.confidence, len),
            resid: None,
            llr: f.llr,
        });
        bands.push(Band {
            y0,
            rows,
            phase: take(&mut phase, len),
            modulation: take(&mut modulation, len),
            mask: take(&mut mask, len),
            inter: ib,
            fused: fb,
        });
        y0 += rows;
    }
    bands
}

/// Decodes one band, adding the fused confidence test's findings to `counts`.
#[inline(always)]
fn band_generic<T: Sample, const B: usize>(
    plan: &DecodePlan,
    frames: &[&[T]],
    band: &mut Band<'_>,
    counts: &mut PassCounts,
) {
    let w = plan.width;
    // The common case on its own kernel: three frequencies, four steps, heterodyne, nothing
    // but phase, modulation and mask written.
    if let (Scheme::Heterodyne3 { idx, swap, .. }, Some(sign), None, None) =
        (&plan.scheme, plan.four_step, &band.inter, &band.fused)
    {
        for r in 0..band.rows {
            let y = band.y0 + r;
            // The frames in the scheme's order `f1, f2, f3`, so every index is a constant.
            let rows: [&[T]; 12] =
                std::array::from_fn(|i| &frames[idx[i / 4] * 4 + i % 4][y * w..(y + 1) * w]);
            let o = r * w..(r + 1) * w;
            let mut out = Het3Out {
                phase: &mut band.phase[o.clone()],
                modulation: &mut band.modulation[o.clone()],
                mask: &mut band.mask[o],
            };
            // `swap` as a constant: a test of it inside the pixel loop kept that loop scalar.
            if *swap {
                row_het3::<T, B, true>(plan, &rows, sign, &mut out);
            } else {
                row_het3::<T, B, false>(plan, &rows, sign, &mut out);
            }
        }
        return;
    }
    let mut rows: Vec<&[T]> = Vec::with_capacity(frames.len());
    for r in 0..band.rows {
        let y = band.y0 + r;
        rows.clear();
        rows.extend(frames.iter().map(|f| &f[y * w..(y + 1) * w]));
        let o = r * w..(r + 1) * w;
        let mut out = RowOut {
            phase: &mut band.phase[o.clone()],
            modulation: &mut band.modulation[o.clone()],
            mask: &mut band.mask[o.clone()],
            inter: band.inter.as_mut().map(|ib| InterRow {
                wrapped: ib.wrapped.iter_mut().map(|s| &mut s[o.clone()]).collect(),
                beats: ib.beats.iter_mut().map(|s| &mut s[o.clone()]).collect(),
                order: &mut ib.order[o.clone()],
                background: &mut ib.background[o.clone()],
            }),
            fused: band.fused.as_mut().map(|fb| fb.part(o.clone())),
            counts: &mut *counts,
        };
        // Fixed-size variants: only as many wrapped-phase rows as frequencies (no zeroing of
        // unused ones), and no intermediate stores when none are asked for.
        match (plan.nfreq <= 3, out.inter.is_some()) {
            (true, false) => row::<T, B, 3, false>(plan, &rows, &mut out),
            (true, true) => row::<T, B, 3, true>(plan, &rows, &mut out),
            (false, false) => row::<T, B, MAX_FREQUENCIES, false>(plan, &rows, &mut out),
            (false, true) => row::<T, B, MAX_FREQUENCIES, true>(plan, &rows, &mut out),
        }
    }
}

/// One row: full blocks, then the tail pixel by pixel.
#[inline(always)]
fn row<T: Sample, const B: usize, const NF: usize, const INTER: bool>(
    plan: &DecodePlan,
    rows: &[&[T]],
    out: &mut RowOut<'_>,
) {
    let w = plan.width;
    let mut x0 = 0;
    while x0 + B <= w {
        block::<T, B, NF, INTER>(plan, rows, x0, out);
        x0 += B;
    }
    while x0 < w {
        block::<T, 1, NF, INTER>(plan, rows, x0, out);
        x0 += 1;
    }
}

struct RowOut<'a> {
    phase: &'a mut [f32],
    modulation: &'a mut [f32],
    mask: &'a mut [u8],
    inter: Option<InterRow<'a>>,
    fused: Option<FusedSlices<'a>>,
    /// The fused confidence test's findings.
    counts: &'a mut PassCounts,
}

struct InterRow<'a> {
    wrapped: Vec<&'a mut [f32]>,
    beats: Vec<&'a mut [f32]>,
    order: &'a mut [f32],
    background: &'a mut [f32],
}

#[inline(always)]
fn arr<T, const B: usize>(s: &[T], x0: usize) -> &[T; B] {
    s[x0..x0 + B].try_into().expect("block in range")
}

#[inline(always)]
fn arr_mut<T, const B: usize>(s: &mut [T], x0: usize) -> &mut [T; B] {
    (&mut s[x0..x0 + B]).try_into().expect("block in range")
}

/// The outputs of one row for [`block_het3`].
struct Het3Out<'a> {
    phase: &'a mut [f32],
    modulation: &'a mut [f32],
    mask: &'a mut [u8],
}

/// [`block`] for three frequencies of four steps, heterodyne-unwrapped, without
/// intermediates: `rows` in the scheme's order (`f1`'s four frames first), so every array is
/// indexed by constants and stays in registers. The same operations in the same order as
/// [`block`], so the same bits.
#[inline(always)]
fn block_het3<T: Sample, const B: usize, const SWAP: bool>(
    p: &DecodePlan,
    rows: &[&[T]; 12],
    sign: f32,
    x0: usize,
    out: &mut Het3Out<'_>,
) {
    let mut wr = [[0.0f32; B]; 3];
    let mut c2s2_least = [f32::INFINITY; B];
    let mut vmax = [0.0f32; B];
    let (mut c2s2_hi, mut sum_hi) = ([0.0f32; B], [0.0f32; B]);
    for (slot, w) in wr.iter_mut().enumerate() {
        let (mut c, mut s, mut sum) = ([0.0f32; B], [0.0f32; B], [0.0f32; B]);
        let fr: [&[T; B]; 4] = std::array::from_fn(|k| arr(rows[4 * slot + k], x0));
        four_step::<T, B>(fr, sign, &mut c, &mut s, &mut sum, &mut vmax);
        let mut c2s2 = [0.0f32; B];
        for j in 0..B {
            c2s2[j] = c[j] * c[j] + s[j] * s[j];
            c2s2_least[j] = if c2s2[j] < c2s2_least[j] { c2s2[j] } else { c2s2_least[j] };
            let ph = wrap_positive(atan2(s[j], c[j]) - p.offset);
            w[j] = if ph >= TAU { ph - TAU } else { ph };
        }
        if slot == 0 {
            (c2s2_hi, sum_hi) = (c2s2, sum);
        }
    }
    let [r12, r1] = p.het;
    let phase: &mut [f32; B] = arr_mut(out.phase, x0);
    let modulation: &mut [f32; B] = arr_mut(out.modulation, x0);
    let mask: &mut [u8; B] = arr_mut(out.mask, x0);
    let [w1, w2, w3] = &wr;
    let mut abs = [0.0f32; B];
    for j in 0..B {
        abs[j] = heterodyne3(w1[j], w2[j], w3[j], SWAP, [r12, r1]).abs;
    }
    // `abs` kept whole: with it folded into the select below, LLVM sank each pixel's whole
    // unwrapping into a branch on its validity, one pixel at a time (seen in a profile).
    let abs = std::hint::black_box(abs);
    let mut keep = [0u32; B];
    for j in 0..B {
        let valid =
            (c2s2_least[j] >= p.c2s2_min) & (vmax[j] < p.saturation) & (sum_hi[j] >= p.sum_min);
        keep[j] = u32::from(valid).wrapping_neg();
        mask[j] = u8::from(valid).wrapping_neg();
    }
    select_nan(&abs, &keep, phase);
    for j in 0..B {
        modulation[j] = c2s2_hi[j].sqrt() * p.b_scale;
    }
}

/// `out = x` where `keep` is all ones, NaN (the bits of [`f32::NAN`]) where it is 0: a select
/// on bits. `keep` goes through `black_box` so LLVM cannot turn the select back into a branch
/// per pixel (which it did when it knew the mask came from a comparison).
#[inline(always)]
fn select_nan<const B: usize>(x: &[f32; B], keep: &[u32; B], out: &mut [f32; B]) {
    let keep = std::hint::black_box(*keep);
    for j in 0..B {
        let m = keep[j];
        out[j] = f32::from_bits((x[j].to_bits() & m) | (f32::NAN.to_bits() & !m));
    }
}

/// One pixel of three-frequency heterodyne unwrapping (paper eqs. 16–25).
struct Heterodyne3 {
    /// The absolute phase of the first frequency.
    abs: f32,
    /// Its fringe order.
    order: f32,
    /// The beat phases `φ₁₂`, `φ₂₃`, `φ₁₂₃`.
    beats: [f32; 3],
}

/// Unwraps wrapped phases `w1, w2, w3` (in the scheme's order; `swap` reverses the second
/// beat) with the ratios `[r12, r1]`: the one body of [`block_het3`] and of the general block.
#[inline(always)]
fn heterodyne3(w1: f32, w2: f32, w3: f32, swap: bool, [r12, r1]: [f32; 2]) -> Heterodyne3 {
    const INV_TAU: f32 = 1.0 / TAU;
    let p12 = wrap_positive(w1 - w2); // eq. 16
    let p23 = wrap_positive(w2 - w3); // eq. 17
    let d = if swap { p23 - p12 } else { p12 - p23 };
    let p123 = wrap_positive(d); // eq. 18
    let k12 = round((r12 * p123 - p12) * INV_TAU); // eq. 22
    let u12 = p12 + TAU * k12; // eq. 23
    let k1 = round((r1 * u12 - w1) * INV_TAU); // eq. 24
    Heterodyne3 { abs: w1 + TAU * k1, order: k1, beats: [p12, p23, p123] } // eq. 25
}

/// One row of [`block_het3`]: full blocks, then the tail pixel by pixel.
#[inline(always)]
fn row_het3<T: Sample, const B: usize, const SWAP: bool>(
    p: &DecodePlan,
    rows: &[&[T]; 12],
    sign: f32,
    out: &mut Het3Out<'_>,
) {
    let w = p.width;
    let mut x0 = 0;
    while x0 + B <= w {
        block_het3::<T, B, SWAP>(p, rows, sign, x0, out);
        x0 += B;
    }
    while x0 < w {
        block_het3::<T, 1, SWAP>(p, rows, sign, x0, out);
        x0 += 1;
    }
}

/// Accumulates `G` frames into the sums of one block.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accumulate<T: Sample, const B: usize, const G: usize>(
    rows: [&[T; B]; G],
    cw: [f32; G],
    sw: [f32; G],
    c: &mut [f32; B],
    s: &mut [f32; B],
    sum: &mut [f32; B],
    vmax: &mut [f32; B],
) {
    for j in 0..B {
        let (mut cj, mut sj, mut aj, mut mj) = (c[j], s[j], sum[j], vmax[j]);
        for g in 0..G {
            let v = rows[g][j].to_f32();
            cj += v * cw[g];
            sj += v * sw[g];
            aj += v;
            mj = if v > mj { v } else { mj };
        }
        c[j] = cj;
        s[j] = sj;
        sum[j] = aj;
        vmax[j] = mj;
    }
}

/// The sums of one block for N = 4, where the weights are 0 and ±1: `C = I0 − I2`,
/// `S = sign·(I3 − I1)` (the general weights `cos(π/2)` etc. are only ~1e-16 from 0, so this is
/// the same sum without the multiplications).
#[inline(always)]
fn four_step<T: Sample, const B: usize>(
    rows: [&[T; B]; 4],
    sign: f32,
    c: &mut [f32; B],
    s: &mut [f32; B],
    sum: &mut [f32; B],
    vmax: &mut [f32; B],
) {
    for j in 0..B {
        let [v0, v1, v2, v3] = rows.map(|r| r[j].to_f32());
        c[j] = v0 - v2;
        s[j] = sign * (v3 - v1);
        sum[j] = (v0 + v2) + (v1 + v3);
        let m01 = if v1 > v0 { v1 } else { v0 };
        let m23 = if v3 > v2 { v3 } else { v2 };
        let m = if m23 > m01 { m23 } else { m01 };
        vmax[j] = if m > vmax[j] { m } else { vmax[j] };
    }
}

/// The sums of one block over every frequency: what [`block`] unwraps and tests.
struct BlockSums<const B: usize, const NF: usize> {
    /// Each frequency's wrapped phase, in `[0, 2π)`.
    wr: [[f32; B]; NF],
    /// Each frequency's squared modulation `B_i²` (the fused decoder's weights); fused mode only.
    wt: [[f32; B]; NF],
    /// The smallest `C² + S²` over the frequencies: compared with the threshold once at the end
    /// (a select on floats; a `bool` array `&=`-ed per frequency kept the output loop scalar).
    c2s2_least: [f32; B],
    /// The brightest sample over every frame.
    vmax: [f32; B],
    /// `C² + S²` of frequency `hi` (the one modulation and background come from).
    c2s2_hi: [f32; B],
    /// The sum of frequency `hi`'s frames.
    sum_hi: [f32; B],
}

/// The absolute phase of one block and what its unwrapping found.
struct Unwrapped<const B: usize> {
    /// The absolute phase of the first frequency.
    abs: [f32; B],
    /// The fringe order (kept only when intermediates are written, or by the fused decoder).
    order: [f32; B],
    /// The heterodyne beat phases (kept only when intermediates are written).
    beats: [[f32; B]; 3],
    /// The fused confidence test (true where it passes or is not run).
    confident: [bool; B],
    /// Its confidence `Λ` (nats), when it is run.
    llr: [f32; B],
}

/// `C`, `S` and the frame sum of one frequency's frames `fr` over pixels `x0..x0+B`, also
/// raising `vmax`: the N = 4 shortcut, else groups of four frames and then the rest.
#[inline(always)]
fn frequency_sums<T: Sample, const B: usize>(
    p: &DecodePlan,
    fr: &[&[T]],
    x0: usize,
    vmax: &mut [f32; B],
) -> ([f32; B], [f32; B], [f32; B]) {
    let n = p.steps;
    let mut c = [0.0f32; B];
    let mut s = [0.0f32; B];
    let mut sum = [0.0f32; B];
    let mut k = 0;
    if let Some(sign) = p.four_step {
        four_step::<T, B>(
            [arr(fr[0], x0), arr(fr[1], x0), arr(fr[2], x0), arr(fr[3], x0)],
            sign,
            &mut c,
            &mut s,
            &mut sum,
            vmax,
        );
        k = n;
    }
    while k + 4 <= n {
        accumulate::<T, B, 4>(
            [arr(fr[k], x0), arr(fr[k + 1], x0), arr(fr[k + 2], x0), arr(fr[k + 3], x0)],
            [p.cos_w[k], p.cos_w[k + 1], p.cos_w[k + 2], p.cos_w[k + 3]],
            [p.sin_w[k], p.sin_w[k + 1], p.sin_w[k + 2], p.sin_w[k + 3]],
            &mut c,
            &mut s,
            &mut sum,
            vmax,
        );
        k += 4;
    }
    match n - k {
        3 => accumulate::<T, B, 3>(
            [arr(fr[k], x0), arr(fr[k + 1], x0), arr(fr[k + 2], x0)],
            [p.cos_w[k], p.cos_w[k + 1], p.cos_w[k + 2]],
            [p.sin_w[k], p.sin_w[k + 1], p.sin_w[k + 2]],
            &mut c,
            &mut s,
            &mut sum,
            vmax,
        ),
        2 => accumulate::<T, B, 2>(
            [arr(fr[k], x0), arr(fr[k + 1], x0)],
            [p.cos_w[k], p.cos_w[k + 1]],
            [p.sin_w[k], p.sin_w[k + 1]],
            &mut c,
            &mut s,
            &mut sum,
            vmax,
        ),
        1 => accumulate::<T, B, 1>(
            [arr(fr[k], x0)],
            [p.cos_w[k]],
            [p.sin_w[k]],
            &mut c,
            &mut s,
            &mut sum,
            vmax,
        ),
        _ => {}
    }
    (c, s, sum)
}

/// The wrapped phases and modulation sums of pixels `x0..x0+B` for every frequency;
/// `fused` says whether the fused decoder's weights are wanted.
#[inline(always)]
fn block_sums<T: Sample, const B: usize, const NF: usize>(
    p: &DecodePlan,
    rows: &[&[T]],
    x0: usize,
    fused: bool,
) -> BlockSums<B, NF> {
    let n = p.steps;
    let b_scale_sq = p.b_scale * p.b_scale;
    let mut out = BlockSums {
        wr: [[0.0f32; B]; NF],
        wt: [[0.0f32; B]; NF],
        c2s2_least: [f32::INFINITY; B],
        vmax: [0.0f32; B],
        c2s2_hi: [0.0f32; B],
        sum_hi: [0.0f32; B],
    };
    for fi in 0..p.nfreq {
        let fr = &rows[fi * n..(fi + 1) * n];
        let (c, s, sum) = frequency_sums::<T, B>(p, fr, x0, &mut out.vmax);
        let w = &mut out.wr[fi];
        let least = &mut out.c2s2_least;
        let mut c2s2 = [0.0f32; B];
        for j in 0..B {
            c2s2[j] = c[j] * c[j] + s[j] * s[j];
            least[j] = if c2s2[j] < least[j] { c2s2[j] } else { least[j] };
            let ph = atan2(s[j], c[j]) - p.offset;
            let ph = wrap_positive(ph);
            w[j] = if ph >= TAU { ph - TAU } else { ph };
        }
        if fused {
            for j in 0..B {
                out.wt[fi][j] = c2s2[j] * b_scale_sq;
            }
        }
        // Outside the loop: a conditional store inside it became masked stores.
        if fi == p.hi {
            out.c2s2_hi = c2s2;
            out.sum_hi = sum;
        }
    }
    out
}

/// Unwraps one block with the fused decoder and runs its confidence test, writing the
/// confidence (and residuals, when wanted) of pixels `x0..x0+B`.
#[inline(always)]
fn unwrap_fused<const B: usize, const NF: usize>(
    p: &DecodePlan,
    fr: &mut FusedSlices<'_>,
    sums: &BlockSums<B, NF>,
    x0: usize,
    u: &mut Unwrapped<B>,
) {
    let nf = p.nfreq;
    let (mut margin, mut resid) = ([0f32; B], [0f32; B]);
    fr.plan.unwrap_block::<B>(
        &sums.wr[..nf],
        &sums.wt[..nf],
        &mut u.abs,
        &mut u.order,
        &mut margin,
        &mut resid,
    );
    if let Some(rs) = fr.resid.as_deref_mut() {
        *arr_mut::<f32, B>(rs, x0) = resid;
    }
    let conf: &mut [f32; B] = arr_mut(fr.confidence, x0);
    match fr.llr {
        Some((k, min)) => {
            for j in 0..B {
                u.llr[j] = margin[j] * k;
                conf[j] = wrong_order_probability(u.llr[j]);
                u.confident[j] = u.llr[j] >= min; // false for NaN too
            }
        }
        None => *conf = margin,
    }
}

/// Unwraps one block temporally by the plan's scheme; orders and beats are kept only when
/// `INTER`.
#[inline(always)]
fn unwrap_temporal<const B: usize, const NF: usize, const INTER: bool>(
    p: &DecodePlan,
    wr: &[[f32; B]; NF],
    u: &mut Unwrapped<B>,
) {
    const INV_TAU: f32 = 1.0 / TAU;
    let (abs, order) = (&mut u.abs, &mut u.order);
    match &p.scheme {
        Scheme::Heterodyne3 { idx, swap, .. } => {
            let [r12, r1] = p.het;
            let (w1, w2, w3) = (&wr[idx[0]], &wr[idx[1]], &wr[idx[2]]);
            let swap = *swap;
            let [b12, b23, b123] = &mut u.beats;
            for j in 0..B {
                let h = heterodyne3(w1[j], w2[j], w3[j], swap, [r12, r1]);
                abs[j] = h.abs;
                if INTER {
                    order[j] = h.order;
                    b12[j] = h.beats[0];
                    b23[j] = h.beats[1];
                    b123[j] = h.beats[2];
                }
            }
        }
        Scheme::Heterodyne2 { idx, .. } => {
            let r1 = p.het[1];
            let (w1, w2) = (&wr[idx[0]], &wr[idx[1]]);
            let b12 = &mut u.beats[0];
            for j in 0..B {
                let p12 = wrap_positive(w1[j] - w2[j]);
                let k1 = round((r1 * p12 - w1[j]) * INV_TAU);
                abs[j] = w1[j] + TAU * k1;
                if INTER {
                    order[j] = k1;
                    b12[j] = p12;
                }
            }
        }
        Scheme::Hierarchical { levels, .. } => {
            *abs = wr[levels[0]];
            for (l, &li) in levels.iter().enumerate().skip(1) {
                let ratio = p.hier_ratios[l];
                let wl = &wr[li];
                for j in 0..B {
                    let k = round((ratio * abs[j] - wl[j]) * INV_TAU);
                    abs[j] = wl[j] + TAU * k;
                    if INTER {
                        order[j] = k;
                    }
                }
            }
        }
    }
}

/// Writes the phase, modulation and mask of pixels `x0..x0+B`; returns which pixels were
/// measured (modulated enough, unsaturated, bright enough), kept by the confidence test or not.
#[inline(always)]
fn write_block<const B: usize, const NF: usize>(
    p: &DecodePlan,
    sums: &BlockSums<B, NF>,
    u: &Unwrapped<B>,
    out: &mut RowOut<'_>,
    x0: usize,
) -> [bool; B] {
    let phase: &mut [f32; B] = arr_mut(out.phase, x0);
    let modulation: &mut [f32; B] = arr_mut(out.modulation, x0);
    let mask: &mut [u8; B] = arr_mut(out.mask, x0);
    let mut measured = [false; B];
    // Branch-free: `&` (not `&&`) and selects on values, so this loop vectorises.
    for j in 0..B {
        measured[j] = (sums.c2s2_least[j] >= p.c2s2_min)
            & (sums.vmax[j] < p.saturation)
            & (sums.sum_hi[j] >= p.sum_min);
        let valid = measured[j] & u.confident[j];
        phase[j] = if valid { u.abs[j] } else { f32::NAN };
        modulation[j] = sums.c2s2_hi[j].sqrt() * p.b_scale;
        mask[j] = u8::from(valid).wrapping_neg();
    }
    measured
}

/// Adds the fused confidence test's findings on pixels `x0..x0+B` to the row's counts.
#[inline(always)]
fn count_fused<const B: usize>(
    measured: &[bool; B],
    u: &Unwrapped<B>,
    out: &mut RowOut<'_>,
    x0: usize,
) {
    let (confident, llr) = (&u.confident, &u.llr);
    let (mut v, mut f, mut doubtful) = (0u32, 0u32, 0u32);
    for j in 0..B {
        v += u32::from(measured[j]);
        f += u32::from(measured[j] & !confident[j]);
        // `!(Λ >= cap)`: NaN is binned (as never kept) too.
        doubtful += u32::from(measured[j] & !(llr[j] >= LLR_BINNED));
    }
    let c = &mut *out.counts;
    c.valid += v as usize;
    c.flagged += f as usize;
    // Most pixels are far from doubtful: only the rare ones are binned one by one.
    c.hist.add_above(u64::from(v - doubtful));
    if doubtful > 0 {
        let conf: &[f32; B] = arr(out.fused.as_ref().expect("fused").confidence, x0);
        for j in 0..B {
            if measured[j] && !(llr[j] >= LLR_BINNED) {
                c.hist.add(llr[j], conf[j]);
            }
        }
    }
}

/// Writes the intermediates of pixels `x0..x0+B`: wrapped phases, beats, orders and the
/// background of `n`-step frequency `hi`.
#[inline(always)]
fn write_inter<const B: usize, const NF: usize>(
    ir: &mut InterRow<'_>,
    sums: &BlockSums<B, NF>,
    u: &Unwrapped<B>,
    n: usize,
    x0: usize,
) {
    for (fi, dst) in ir.wrapped.iter_mut().enumerate() {
        *arr_mut::<f32, B>(dst, x0) = sums.wr[fi];
    }
    for (bi, dst) in ir.beats.iter_mut().enumerate() {
        *arr_mut::<f32, B>(dst, x0) = u.beats[bi];
    }
    *arr_mut::<f32, B>(ir.order, x0) = u.order;
    let bg: &mut [f32; B] = arr_mut(ir.background, x0);
    let inv_n = 1.0 / n as f32;
    for j in 0..B {
        bg[j] = sums.sum_hi[j] * inv_n;
    }
}

/// Decodes pixels `x0..x0+B` of one row.
///
/// `NF` ≥ the plan's frequency count sizes the wrapped-phase rows; `INTER` says whether
/// `out.inter` is set (so beats and orders are only kept when they are written out).
#[inline(always)]
fn block<T: Sample, const B: usize, const NF: usize, const INTER: bool>(
    p: &DecodePlan,
    rows: &[&[T]],
    x0: usize,
    out: &mut RowOut<'_>,
) {
    let fused = out.fused.is_some();
    let sums = block_sums::<T, B, NF>(p, rows, x0, fused);
    let mut u = Unwrapped {
        abs: [0.0f32; B],
        order: [0.0f32; B],
        beats: [[0.0f32; B]; 3],
        confident: [true; B],
        llr: [f32::INFINITY; B],
    };
    if let Some(fr) = out.fused.as_mut() {
        unwrap_fused(p, fr, &sums, x0, &mut u);
    } else {
        unwrap_temporal::<B, NF, INTER>(p, &sums.wr, &mut u);
    }
    let measured = write_block(p, &sums, &u, out, x0);
    if fused {
        count_fused(&measured, &u, out, x0);
    }
    if let Some(ir) = out.inter.as_mut().filter(|_| INTER) {
        write_inter(ir, &sums, &u, p.steps, x0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::Orientation;
    use crate::fused::{ConfidenceTest, FusedOut};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn pattern(freqs: &[u32], steps: u32, shift: i8, offset: f64) -> PatternSpec {
        PatternSpec {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps,
            frequencies: freqs.to_vec(),
            shift,
            offset,
            gamma: None,
        }
    }

    const LOOSE: Thresholds =
        Thresholds { min_modulation: 1.0, saturation: f32::INFINITY, min_background: 0.0 };

    /// Frames of `I_k = A + B cos(Phi_f + offset + shift 2πk/N)`, with `Phi_f = f · phi1[p]`
    /// (`phi1` = unit-frequency phase per pixel), optional Gaussian-ish noise, as `f32` before
    /// quantisation by the caller.
    fn render(
        p: &PatternSpec,
        phi1: &[f64],
        a: &[f64],
        b: &[f64],
        noise: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Vec<f64>> {
        let n = p.steps as usize;
        let mut frames = Vec::new();
        for &f in &p.frequencies {
            for k in 0..n {
                let d = f64::from(p.shift) * TAU64 * k as f64 / n as f64;
                frames.push(
                    (0..phi1.len())
                        .map(|i| {
                            let e: f64 = (0..4).map(|_| rng.random::<f64>() - 0.5).sum::<f64>();
                            a[i] + b[i] * (f64::from(f) * phi1[i] + p.offset + d).cos()
                                + noise * e * 1.732
                        })
                        .collect(),
                );
            }
        }
        frames
    }

    fn to_u16(frames: &[Vec<f64>]) -> Vec<Vec<u16>> {
        frames
            .iter()
            .map(|f| f.iter().map(|&v| v.round().clamp(0.0, 65535.0) as u16).collect())
            .collect()
    }

    fn to_u8(frames: &[Vec<f64>]) -> Vec<Vec<u8>> {
        frames
            .iter()
            .map(|f| f.iter().map(|&v| v.round().clamp(0.0, 255.0) as u8).collect())
            .collect()
    }

    fn run<T: Sample>(
        plan: &DecodePlan,
        path: SimdPath,
        frames: &[Vec<T>],
        w: usize,
        h: usize,
    ) -> (Decoded, Intermediates) {
        let refs: Vec<&[T]> = frames.iter().map(Vec::as_slice).collect();
        let mut out = Decoded::new(w, h);
        let mut inter = plan.new_intermediates();
        plan.decode_with(path, &refs, &mut out, Some(&mut inter));
        (out, inter)
    }

    /// Ideal (noise-free, 16-bit) patterns decode to the true absolute phase within 1e-4 rad,
    /// for heterodyne and hierarchical sets, both shift signs, offsets, N = 3, 4, 5, 12.
    #[test]
    fn ideal_patterns_recover_phi() {
        let (w, h) = (203, 3); // 203 = 3 blocks + a tail of 11
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // Pixel i sees projector column x_i spread across [0, W).
        let phi1: Vec<f64> =
            (0..w * h).map(|i| TAU64 * ((i as f64 * 4.41 + 0.3) % 912.0) / 912.0).collect();
        let a = vec![30000.0; w * h];
        let b = vec![20000.0; w * h];
        for (freqs, steps, shift, offset) in [
            (&[73u32, 64, 56][..], 4, 1, 0.0),
            (&[73, 64, 56], 3, -1, 1.0),
            (&[56, 73, 64], 5, 1, -2.5),
            (&[1, 4, 16, 64], 12, 1, std::f64::consts::PI),
            (&[16, 1], 3, -1, 0.0),
            (&[16, 15], 4, 1, 0.3),
            (&[70, 64, 57], 4, 1, 0.0), // f23 > f12: last beat is φ23 − φ12
        ] {
            let p = pattern(freqs, steps, shift, offset);
            let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Auto, LOOSE).unwrap();
            let frames = to_u16(&render(&p, &phi1, &a, &b, 0.0, &mut rng));
            let hf = f64::from(*freqs.iter().max().unwrap());
            for path in [SimdPath::Portable, SimdPath::detect()] {
                let (out, _) = run(&plan, path, &frames, w, h);
                let worst = (0..w * h)
                    .map(|i| (f64::from(out.phase[i]) - hf * phi1[i]).abs())
                    .fold(0.0, f64::max);
                assert!(worst < 1e-4, "{freqs:?} N={steps} shift={shift}: max error {worst}");
                assert!(out.mask.iter().all(|&m| m == 255));
                let bmax = out.modulation.iter().map(|&m| (f64::from(m) - 20000.0).abs());
                assert!(bmax.fold(0.0, f64::max) < 2.0);
            }
        }
    }

    /// The fused decode inside the streaming pass equals the separate fused kernel run on the
    /// decoder's wrapped phases, on every path; its phase is the true phase of ideal patterns.
    #[test]
    fn fused_in_pass_matches_separate_kernel() {
        let (w, h) = (203, 5);
        let n = w * h;
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let phi1: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 0.98 * TAU64).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(20000.0..30000.0)).collect();
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(5000.0..15000.0)).collect();
        for (freqs, steps) in [(&[73u32, 64, 56][..], 4), (&[1, 8, 64], 5), (&[16, 15], 3)] {
            let p = pattern(freqs, steps, 1, 0.0);
            // Same B at every frequency of a pixel, so the in-pass weights B_i² equal the
            // separate kernel's (one modulation map) up to rounding.
            let frames = to_u16(&render(&p, &phi1, &a, &b, 0.0, &mut rng));
            let refs: Vec<&[u16]> = frames.iter().map(Vec::as_slice).collect();
            let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Auto, LOOSE).unwrap();
            let fused = FusedPlan::new(freqs).unwrap();
            let hf = f64::from(*freqs.iter().max().unwrap());
            // Separate: wrapped phases from the decoder, then the kernel.
            let mut d0 = Decoded::new(w, h);
            let mut inter = plan.new_intermediates();
            plan.decode(&refs, &mut d0, Some(&mut inter));
            let wr: Vec<&[f32]> = inter.wrapped.iter().map(Vec::as_slice).collect();
            let m = vec![d0.modulation.as_slice(); freqs.len()];
            let (mut ph0, mut or0, mut mg0, mut rs0) =
                (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
            fused.decode(
                &wr,
                &m,
                FusedOut { phase: &mut ph0, order: &mut or0, margin: &mut mg0, resid: &mut rs0 },
            );
            for path in SimdPath::ALL.into_iter().filter(|p| p.is_supported()) {
                let mut d = Decoded::new(w, h);
                let mut conf = vec![0f32; n];
                let mut inter2 = plan.new_intermediates();
                // A known σ and no threshold: the confidence is the margin times 1/2κ².
                let test = ConfidenceTest::keep_all(Some(300.0));
                let s = plan.decode_fused_with(
                    path,
                    &fused,
                    &refs,
                    &mut d,
                    &mut conf,
                    test,
                    Some(&mut inter2),
                );
                let kappa = 300.0 * (2.0 / steps as f32).sqrt() / TAU;
                assert!((s.kappa - kappa).abs() < 1e-6 * kappa, "{} vs {kappa}", s.kappa);
                assert_eq!((s.valid, s.flagged), (n, 0), "{freqs:?} {path:?}");
                assert_eq!(d.mask, d0.mask, "{freqs:?} {path:?}");
                assert_eq!(inter2.wrapped, inter.wrapped, "{freqs:?} {path:?}");
                assert_eq!(inter2.order, or0, "{freqs:?} {path:?}: orders");
                // The confidence is the probability of a wrong order, e^−Λ / (1 + e^−Λ).
                let llr0: Vec<f64> = mg0.iter().map(|&m| f64::from(m * s.llr_per_margin)).collect();
                for i in 0..n {
                    // The weights differ a little (per-frequency B_i² against one map).
                    let dp = (d.phase[i] - ph0[i]).abs();
                    assert!(dp < 3e-4, "{freqs:?} {path:?} px {i}: {} vs {}", d.phase[i], ph0[i]);
                    let e = (f64::from(d.phase[i]) - hf * phi1[i]).abs();
                    assert!(e < 2e-4, "{freqs:?} {path:?} px {i}: error {e}");
                    let p = f64::from(conf[i]);
                    if p == 0.0 {
                        // e^−Λ is flushed to 0 beyond Λ = 87.
                        assert!(llr0[i] > 86.9, "{freqs:?} {path:?} px {i}: Λ {}", llr0[i]);
                    } else {
                        // Λ from the probability, against the separate kernel's margin.
                        let llr = ((1.0 - p) / p).ln();
                        assert!(
                            (llr - llr0[i]).abs() < 1e-3 * llr0[i].max(1.0),
                            "{freqs:?} {path:?} px {i}: Λ {llr} vs {}",
                            llr0[i]
                        );
                    }
                }
            }
        }
    }

    /// The confidence test inside the pass: the noise pre-pass finds the camera's σ, the mask
    /// is exactly "measured and p ≤ threshold", the threshold keeps the expected wrong orders
    /// within the rate and no further, a known σ gives the same result, and a small
    /// object (few valid pixels in the sampled rows) makes the pre-pass take more rows.
    #[test]
    fn fused_confidence_test_in_the_pass() {
        let th =
            Thresholds { min_modulation: 500.0, saturation: f32::INFINITY, min_background: 0.0 };
        let sigma = 150.0;
        let p = pattern(&[73, 64, 56], 4, 1, 0.0);
        let fused = FusedPlan::new(&p.frequencies).unwrap();
        // (w, h, rows lit): the whole image, then a band of 100 rows in 4096.
        for (w, h, lit) in [(300usize, 200usize, 0..200), (64, 4096, 2000..2100)] {
            let n = w * h;
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let phi1: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 0.98 * TAU64).collect();
            let a = vec![30000.0; n];
            let b: Vec<f64> = (0..n)
                .map(
                    |i| if lit.contains(&(i / w)) { rng.random_range(1000.0..3000.0) } else { 0.0 },
                )
                .collect();
            let frames = to_u16(&render(&p, &phi1, &a, &b, sigma, &mut rng));
            let refs: Vec<&[u16]> = frames.iter().map(Vec::as_slice).collect();
            let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Auto, th).unwrap();
            let decode = |test: ConfidenceTest| {
                let mut d = Decoded::new(w, h);
                let mut conf = vec![0f32; n];
                let s = plan.decode_fused(&fused, &refs, &mut d, &mut conf, test, None);
                (d, conf, s)
            };
            let (d_all, conf_all, s_all) = decode(ConfidenceTest::keep_all(None));
            assert_eq!(s_all.flagged, 0);
            // A rate of a quarter of what no test would give: something must be masked.
            let rate = s_all.expected_wrong / 4.0;
            let test = ConfidenceTest { max_wrong_rate: rate, ..ConfidenceTest::default() };
            let (d, conf, s) = decode(test);
            let lit_px = lit.len() * w;
            assert_eq!(s.valid, lit_px, "{w}x{h}: every lit pixel is measured");
            assert!((s.sigma - sigma as f32).abs() < 0.05 * sigma as f32, "σ {}", s.sigma);
            assert!(s.flagged > 0 && s.flagged < lit_px / 5, "{} flagged", s.flagged);
            assert_eq!(s_all.kappa, s.kappa);
            assert_eq!(conf_all, conf);
            let p_max = s.max_kept_probability();
            let (mut flagged, mut kept_sum, mut all_sum, mut near_sum) = (0, 0f64, 0f64, 0f64);
            for i in 0..n {
                let measured = d_all.mask[i] != 0;
                let keep = measured && conf[i] <= p_max;
                assert_eq!(d.mask[i] != 0, keep, "px {i}");
                assert_eq!(d.phase[i].is_nan(), !keep, "px {i}");
                flagged += usize::from(measured && !keep);
                if measured {
                    let p = f64::from(conf[i]);
                    all_sum += p;
                    kept_sum += if keep { p } else { 0.0 };
                    // The pixels of the next bin (1/8 nat) below the threshold.
                    let llr = ((1.0 - p) / p).ln();
                    if !keep && llr >= f64::from(s.min_llr) - 0.125 {
                        near_sum += p;
                    }
                }
            }
            assert_eq!(flagged, s.flagged);
            // The kept pixels' expected wrong orders are within the rate, and one bin more
            // would exceed it (the threshold is not stricter than it needs to be).
            let budget = rate * s.valid as f64;
            assert!(kept_sum <= budget * 1.0001, "{kept_sum} > {budget}");
            assert!(kept_sum + near_sum > budget * 0.9999, "{kept_sum} + {near_sum} vs {budget}");
            assert!((s.expected_wrong - all_sum / s.valid as f64).abs() < 1e-3 * s.expected_wrong);
            assert!((s.expected_wrong_kept - kept_sum / s.valid as f64).abs() < 1e-6);
            // The same σ given: the same test.
            let (d_known, conf_known, _) = decode(ConfidenceTest { sigma: Some(s.sigma), ..test });
            assert_eq!(d_known.mask, d.mask);
            for (x, y) in conf_known.iter().zip(&conf) {
                assert!((x - y).abs() <= 1e-4 * y.abs() + 1e-30, "{x} vs {y}");
            }
            // A floor on Λ masks exactly what is below it, on top of the rate.
            let floor = ConfidenceTest { min_llr: s.min_llr + 2.0, ..test };
            let (d_floor, _, s_floor) = decode(floor);
            let p_floor = wrong_order_probability(s.min_llr + 2.0);
            assert_eq!(s_floor.min_llr, s.min_llr + 2.0);
            for i in 0..n {
                let keep = d_all.mask[i] != 0 && conf[i] <= p_floor;
                assert_eq!(d_floor.mask[i] != 0, keep, "px {i}");
            }
        }
    }

    /// A fused plan for the same frequencies in another order is refused, not misread.
    #[test]
    #[should_panic(expected = "fused plan for another set")]
    fn fused_plan_must_match_the_capture_order() {
        let p = pattern(&[73, 64, 56], 4, 1, 0.0);
        let plan = DecodePlan::new(&p, 4, 1, UnwrapMethod::Auto, LOOSE).unwrap();
        let fused = FusedPlan::new(&[73, 56, 64]).unwrap();
        let frames = vec![vec![0u8; 4]; 12];
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        let test = ConfidenceTest::default();
        plan.decode_fused(&fused, &refs, &mut Decoded::new(4, 1), &mut [0f32; 4], test, None);
    }

    /// The straightforward per-pixel heterodyne of the paper, in f64, written from eqs. 10 and
    /// 16–25 with no shared code.
    fn oracle_heterodyne(i: &[[f64; 4]; 3], f: [f64; 3]) -> (f64, f64) {
        let wrapped = |x: &[f64; 4]| {
            let s: f64 = (0..4).map(|k| x[k] * (TAU64 * k as f64 / 4.0).sin()).sum();
            let c: f64 = (0..4).map(|k| x[k] * (TAU64 * k as f64 / 4.0).cos()).sum();
            let p = (-s).atan2(c); // eq. 10
            if p < 0.0 { p + TAU64 } else { p }
        };
        let (p1, p2, p3) = (wrapped(&i[0]), wrapped(&i[1]), wrapped(&i[2]));
        let p12 = if p1 >= p2 { p1 - p2 } else { p1 - p2 + TAU64 }; // eq. 16
        let p23 = if p2 >= p3 { p2 - p3 } else { p2 - p3 + TAU64 }; // eq. 17
        let p123 = if p12 >= p23 { p12 - p23 } else { p12 - p23 + TAU64 }; // eq. 18
        let (f12, f23) = (f[0] - f[1], f[1] - f[2]); // eqs. 19-20
        let f123 = f12 - f23; // eq. 21
        let k12 = ((f12 / f123 * p123 - p12) / TAU64).round(); // eq. 22
        let u12 = p12 + TAU64 * k12; // eq. 23
        let k1 = ((f[0] / f12 * u12 - p1) / TAU64).round(); // eq. 24
        (p1 + TAU64 * k1, k1) // eq. 25
    }

    /// Fast heterodyne decode = slow oracle on seeded random scenes (random phase, A, B, noise).
    #[test]
    fn heterodyne_matches_slow_oracle() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let (w, h) = (157, 13);
        let n = w * h;
        // Away from the pattern edges, where the unit beat itself wraps under noise.
        let phi1: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..0.95) * TAU64).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(60.0..140.0)).collect();
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(40.0..100.0)).collect();
        let p = pattern(&[73, 64, 56], 4, 1, 0.0);
        let frames = to_u8(&render(&p, &phi1, &a, &b, 2.0, &mut rng));
        let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Heterodyne, LOOSE).unwrap();
        let (out, inter) = run(&plan, SimdPath::detect(), &frames, w, h);
        let mut checked = 0;
        for i in 0..n {
            let px: [[f64; 4]; 3] =
                std::array::from_fn(|fi| std::array::from_fn(|k| f64::from(frames[fi * 4 + k][i])));
            let (want, k1) = oracle_heterodyne(&px, [73.0, 64.0, 56.0]);
            // Skip pixels where a rounding argument sits within 1e-3 of a tie (f32 vs f64 may
            // legitimately round differently there); none should exist at this noise level.
            assert_eq!(inter.order[i], k1 as f32, "pixel {i}");
            assert!((f64::from(out.phase[i]) - want).abs() < 2e-4, "pixel {i}");
            checked += 1;
        }
        assert_eq!(checked, n);
        // And the decode is the truth: zero wrong orders at sigma = 2, B >= 40.
        let wrong: Vec<_> = (0..n)
            .filter(|&i| (f64::from(out.phase[i]) - 73.0 * phi1[i]).abs() > 1.0)
            .map(|i| (phi1[i], b[i], out.phase[i]))
            .collect();
        assert!(wrong.is_empty(), "{wrong:?}");
    }

    /// Slow hierarchical oracle: unwrap each level from the previous, in f64.
    #[test]
    fn hierarchical_matches_slow_oracle() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (w, h) = (131, 7);
        let n = w * h;
        let freqs = [1u32, 4, 16, 64];
        let phi1: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * TAU64 * 0.99 + 0.01).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(80.0..140.0)).collect();
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(30.0..100.0)).collect();
        let p = pattern(&freqs, 6, -1, 0.4);
        let frames = to_u8(&render(&p, &phi1, &a, &b, 1.5, &mut rng));
        let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Hierarchical, LOOSE).unwrap();
        let (out, inter) = run(&plan, SimdPath::detect(), &frames, w, h);
        for i in 0..n {
            let wrapped: Vec<f64> = (0..4)
                .map(|fi| {
                    let (mut s, mut c) = (0.0, 0.0);
                    for k in 0..6 {
                        let d = -TAU64 * k as f64 / 6.0;
                        let v = f64::from(frames[fi * 6 + k][i]);
                        s += v * d.sin();
                        c += v * d.cos();
                    }
                    ((-s).atan2(c) - 0.4).rem_euclid(TAU64)
                })
                .collect();
            let mut u = wrapped[0];
            let mut k = 0.0;
            for l in 1..4 {
                let r = f64::from(freqs[l]) / f64::from(freqs[l - 1]);
                k = ((r * u - wrapped[l]) / TAU64).round();
                u = wrapped[l] + TAU64 * k;
            }
            assert_eq!(inter.order[i], k as f32, "pixel {i}");
            assert!((f64::from(out.phase[i]) - u).abs() < 2e-4, "pixel {i}");
            // Same result from the library's own f64 per-pixel path.
            let (u2, k2) = plan.scheme().unwrap_pixel(&wrapped);
            assert!((u2 - u).abs() < 1e-9 && k2 == k as i64);
        }
    }

    /// The SIMD and portable builds agree bit for bit (phase, modulation, mask, intermediates).
    #[test]
    fn simd_and_portable_paths_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (w, h) = (300, 17);
        let n = w * h;
        let phi1: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * TAU64).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..200.0)).collect();
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..120.0)).collect();
        for freqs in [&[73u32, 64, 56][..], &[1, 16]] {
            let p = pattern(freqs, 4, 1, 0.0);
            let frames = to_u8(&render(&p, &phi1, &a, &b, 3.0, &mut rng));
            let th = Thresholds { min_modulation: 10.0, saturation: 255.0, min_background: 20.0 };
            let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Auto, th).unwrap();
            let (o1, i1) = run(&plan, SimdPath::Portable, &frames, w, h);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for path in SimdPath::ALL.into_iter().filter(|p| p.is_supported()) {
                let (o2, i2) = run(&plan, path, &frames, w, h);
                assert_eq!(bits(&o1.phase), bits(&o2.phase), "{path:?}");
                assert_eq!(bits(&o1.modulation), bits(&o2.modulation), "{path:?}");
                assert_eq!(o1.mask, o2.mask, "{path:?}");
                assert_eq!(i1, i2, "{path:?}");
                // Without intermediates (the three-frequency kernel of its own): the same.
                let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
                let mut o3 = Decoded::new(w, h);
                plan.decode_with(path, &refs, &mut o3, None);
                assert_eq!(bits(&o1.phase), bits(&o3.phase), "{path:?} without intermediates");
                assert_eq!(bits(&o1.modulation), bits(&o3.modulation), "{path:?}");
                assert_eq!(o1.mask, o3.mask, "{path:?}");
            }
            // The mask really masks something here (dark, low-B and saturated pixels).
            let f = o1.valid_fraction();
            assert!(f > 0.2 && f < 0.95, "valid fraction {f}");
        }
        // On an x86-64 CI machine we expect the SIMD paths to really be exercised.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert!(SimdPath::Avx2.is_supported() && SimdPath::detect() != SimdPath::Portable);
        }
    }

    /// Each validity rule masks what it should.
    #[test]
    fn mask_rules() {
        let p = pattern(&[1, 8], 4, 1, 0.0);
        let (w, h) = (4, 1);
        // pixel 0 good, 1 low modulation, 2 saturated, 3 dark background.
        let phi1 = vec![1.0; 4];
        let a = vec![120.0, 120.0, 200.0, 15.0];
        let b = vec![60.0, 3.0, 60.0, 10.0];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let frames = to_u8(&render(&p, &phi1, &a, &b, 0.0, &mut rng));
        let th = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 20.0 };
        let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Auto, th).unwrap();
        let (out, _) = run(&plan, SimdPath::Portable, &frames, w, h);
        assert_eq!(out.mask, vec![255, 0, 0, 0]);
        assert!(out.phase[0].is_finite() && out.phase[1..].iter().all(|v| v.is_nan()));
        assert!((out.modulation[1] - 3.0).abs() < 0.6);
    }

    #[test]
    fn plan_rejects_bad_settings() {
        let p = pattern(&[73, 64, 56], 2, 1, 0.0);
        let e = DecodePlan::new(&p, 4, 4, UnwrapMethod::Auto, LOOSE).unwrap_err().to_string();
        assert!(e.contains("steps >= 3"), "{e}");
        let p = pattern(&[73, 64, 56], 4, 1, 0.0);
        let th = Thresholds { min_modulation: f32::NAN, ..LOOSE };
        assert!(DecodePlan::new(&p, 4, 4, UnwrapMethod::Auto, th).is_err());
    }
}
