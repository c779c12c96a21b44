//! The reconstruction suite inside `fringe reconstruct`: FTP with spatial unwrapping, and the
//! temporal decoders beyond heterodyne/hierarchical (fused ML, number-theoretic, Gray code),
//! with gamma ripple removal, noise filters and reference-plane heights.
//!
//! Each entry point turns a loaded [`Capture`] into a [`DecodeResult`], which
//! [`crate::pipeline::finish`] triangulates and writes. The wrapped
//! phases come from the foundation decoder ([`DecodePlan`] with intermediates) whenever its
//! frequency set allows; otherwise (e.g. a coprime set without a unit beat, or a single
//! frequency with Gray code) from a plain N-step pass here.

use std::path::Path;

use rayon::prelude::*;
use serde_json::json;

use crate::decode::{DecodePlan, Decoded, Thresholds};
use crate::error::ReconError;
use crate::fastmath::TAU;
use crate::filters::Filter;
use crate::frames::{FrameData, FrameSet, image_path};
use crate::ftp::{Ftp, FtpParams, WindowShape, ZeroOrder};
use crate::fused::{ConfidenceSummary, ConfidenceTest, FusedOut, FusedPlan, finish_confidence};
use crate::gamma::{RippleCorrection, ripple_amplitude};
use crate::graycode::GraySpec;
use crate::number_theory::NumberTheoreticPlan;
use crate::pipeline::{Capture, DecodeResult, INTERMEDIATE_DIR, Panel, ReconstructOptions};
use crate::spatial::{PoissonDct, quality_guided, weighted_least_squares, wrapped_diff};
use crate::unwrap::UnwrapMethod;

/// Temporal unwrapping methods of the suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Temporal {
    /// Fused maximum likelihood over every frequency ([`crate::fused`]).
    Fused,
    /// Number-theoretic for coprime sets ([`crate::number_theory`]).
    NumberTheoretic,
    /// Gray code + phase shift ([`crate::graycode`]).
    Gray,
    /// The foundation's heterodyne or hierarchical, chosen by the set (used when a suite-only
    /// option such as gamma correction or a filter is asked for).
    Foundation(UnwrapMethod),
}

impl Temporal {
    /// Name in `reconstruction.json`.
    pub fn name(self) -> &'static str {
        match self {
            Temporal::Fused => "fused",
            Temporal::NumberTheoretic => "number-theoretic",
            Temporal::Gray => "gray",
            Temporal::Foundation(m) => m.name(),
        }
    }
}

/// Spatial unwrapping methods (for FTP).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spatial {
    /// Least squares: DCT when nothing is masked, else modulation-weighted PCG.
    LeastSquares,
    /// Quality-guided (reliability sorting).
    Quality,
}

/// Options of the suite's decoders (beyond [`ReconstructOptions`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SuiteOptions {
    /// FTP: frame index in `images.files` (default 0).
    pub frame: Option<usize>,
    /// FTP: a second frame cancelling the zero order.
    pub second_frame: Option<(usize, ZeroOrder)>,
    /// FTP parameters (window shape, centre, radius...).
    pub ftp: FtpParams,
    /// Spatial unwrapper for FTP.
    pub spatial: Spatial,
    /// Fused: camera noise σ in grey levels if known (else estimated).
    pub noise_sigma: Option<f32>,
    /// Minimum confidence: fused log-likelihood ratio (nats), or 0..1 for number-theoretic and
    /// Gray code. `None`: 12 for fused, 0.3 for the others.
    pub min_confidence: Option<f32>,
    /// Estimate the gamma from the harmonics and remove the ripple.
    pub gamma_correct: bool,
    /// Noise filter on the phase (through sin/cos).
    pub phase_filter: Option<Filter>,
    /// Noise filter on the reference-plane heights.
    pub height_filter: Option<Filter>,
    /// Subtract the reference plane (fitted plane of the phase) and compute heights with the
    /// rig's `[reference_plane]` model.
    pub reference_plane: bool,
}

impl Default for SuiteOptions {
    fn default() -> Self {
        Self {
            frame: None,
            second_frame: None,
            ftp: FtpParams::default(),
            spatial: Spatial::LeastSquares,
            noise_sigma: None,
            min_confidence: None,
            gamma_correct: false,
            phase_filter: None,
            height_filter: None,
            reference_plane: false,
        }
    }
}

fn frame_f32(frames: &FrameSet, i: usize) -> Vec<f32> {
    match &frames.data {
        FrameData::U8(f) => f[i].iter().map(|&v| f32::from(v)).collect(),
        FrameData::U16(f) => f[i].iter().map(|&v| f32::from(v)).collect(),
    }
}

fn panel(file: String, kind: &str, title: String, equation: &str, data: Vec<f32>) -> Panel {
    Panel { file, kind: kind.into(), title, equation: equation.into(), data }
}

use crate::pipeline::share as pct;

/// Spatial unwrapping of `wrapped` (NaN outside `valid`): modulation-weighted least squares
/// (weights = modulation over its 95th percentile, capped at 1) or quality-guided with the
/// modulation as quality.
fn spatial_unwrap(
    wrapped: &[f32],
    modulation: &[f32],
    valid: &[bool],
    w: usize,
    h: usize,
    method: Spatial,
) -> Result<Vec<f32>, ReconError> {
    match method {
        Spatial::LeastSquares => {
            let solver = PoissonDct::new(w, h);
            let mut sorted: Vec<f32> =
                modulation.iter().zip(valid).filter(|(_, v)| **v).map(|(m, _)| *m).collect();
            if sorted.is_empty() {
                return Err(ReconError::Option(
                    "spatial unwrapping: the mask has no valid pixels".into(),
                ));
            }
            let p95 = {
                let i = (sorted.len() * 95 / 100).min(sorted.len() - 1);
                *sorted.select_nth_unstable_by(i, |a, b| a.total_cmp(b)).1
            };
            let weights: Vec<f32> =
                modulation.iter().map(|m| (m / p95.max(1e-6)).min(1.0)).collect();
            let res = weighted_least_squares(
                wrapped,
                w,
                h,
                Some(valid),
                Some(&weights),
                &solver,
                1e-4,
                60,
            )
            .map_err(|e| ReconError::Option(e.to_string()))?;
            Ok(res.phase)
        }
        Spatial::Quality => quality_guided(wrapped, w, h, Some(valid), Some(modulation))
            .map_err(|e| ReconError::Option(e.to_string())),
    }
}

impl Spatial {
    /// Name in `reconstruction.json` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Spatial::LeastSquares => "least-squares",
            Spatial::Quality => "quality",
        }
    }
}

impl SuiteOptions {
    /// Checks the numeric options: `noise_sigma` finite and > 0, `min_confidence` finite and
    /// >= 0 (a negative threshold would accept every pixel: no test at all).
    pub fn check(&self) -> Result<(), ReconError> {
        Ok(crate::plan::check(self)?)
    }
}

/// `nvalid` of `n` pixels passed the modulation and saturation tests: an error when none did,
/// else a warning with the share that did not (when any).
fn masked_share(
    nvalid: usize,
    n: usize,
    opts: &ReconstructOptions,
    warnings: &mut Vec<String>,
) -> Result<(), ReconError> {
    if nvalid == 0 {
        return Err(ReconError::Option(format!(
            "no pixel passes the modulation threshold {} (and saturation test): the mask has no valid pixels",
            opts.min_modulation
        )));
    }
    if nvalid < n {
        warnings.push(format!(
            "{} of pixels below modulation threshold {} or saturated",
            pct(n - nvalid, n),
            opts.min_modulation
        ));
    }
    Ok(())
}

/// The warning of a spatially unwrapped phase: written as decoded, right only up to a
/// constant `2πk` (the manifest's `phase_reference` is `relative`).
fn relative_phase() -> String {
    "spatial unwrapping fixes the phase only up to a constant 2πk (the absolute fringe order \
     is unknown, so depth and points are offset by it): a temporal unwrapping method with \
     several frequencies or Gray code gives absolute phase"
        .into()
}

/// FTP on one frame, spatial unwrapping, optional reference plane.
pub fn decode_ftp(
    capture: &Capture,
    opts: &ReconstructOptions,
    suite: &SuiteOptions,
) -> Result<DecodeResult, ReconError> {
    suite.check()?;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let spec = &capture.spec;
    let pattern = &spec.pattern;
    let nframes = capture.frames.len();
    let k = suite.frame.unwrap_or(0);
    if k >= nframes {
        return Err(ReconError::Option(format!(
            "--frame {k} is out of range: the capture has {nframes} frames (0..{})",
            nframes - 1
        )));
    }
    let fi = k / pattern.steps as usize;
    let step = (k % pattern.steps as usize) as u32;
    let f = pattern.frequencies[fi];
    let path = image_path(&capture.dir, spec, k);
    let frame = frame_f32(&capture.frames, k);
    let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
    let second = match suite.second_frame {
        Some((j, kind)) => {
            if j >= nframes || j == k {
                return Err(ReconError::Option(format!(
                    "--second-frame {j} must be another frame of the capture (0..{})",
                    nframes - 1
                )));
            }
            Some((frame_f32(&capture.frames, j), kind))
        }
        None => None,
    };
    let horizontal = pattern.orientation == crate::Orientation::Horizontal;
    // Horizontal fringes: transpose so the carrier runs along x.
    let (fw, fh, fr, sec) = if horizontal {
        let t = crate::ftp::transpose(&frame, w, h);
        let s = second.as_ref().map(|(s, kd)| (crate::ftp::transpose(s, w, h), *kd));
        (h, w, t, s)
    } else {
        (w, h, frame.clone(), second)
    };
    let plan = Ftp::new(fw, fh);
    let mut params = suite.ftp.clone();
    params.spectrum = opts.intermediates;
    let r = plan
        .run(&fr, None, sec.as_ref().map(|(s, kd)| (s.as_slice(), *kd)), saturation, &params)
        .map_err(|e| ReconError::Mismatch { path: path.clone(), message: e.to_string() })?;
    let back = |v: &[f32]| if horizontal { crate::ftp::transpose(v, fw, fh) } else { v.to_vec() };
    let mut warnings = r.warnings.clone();
    // Wrapped projector phase Φ: remove the pattern offset and this step's shift.
    let delta = (pattern.offset + pattern.step_shift(step)) as f32;
    let wrapped: Vec<f32> = back(&r.wrapped.data)
        .into_iter()
        .map(|p| if p.is_finite() { wrapped_diff(p - delta) } else { p })
        .collect();
    let modulation = back(&r.modulation.data);
    let valid: Vec<bool> = (0..w * h)
        .map(|i| {
            wrapped[i].is_finite() && modulation[i] >= opts.min_modulation && frame[i] < saturation
        })
        .collect();
    let nvalid = valid.iter().filter(|&&v| v).count();
    if nvalid == 0 {
        return Err(ReconError::Mismatch {
            path,
            message: format!(
                "FTP: no pixel has modulation >= {} (the mask has no valid pixels)",
                opts.min_modulation
            ),
        });
    }
    masked_share(nvalid, w * h, opts, &mut warnings)?;
    let mut phase = spatial_unwrap(&wrapped, &modulation, &valid, w, h, suite.spatial)?;
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&valid), filt, true);
    }
    warnings.push(relative_phase());
    let mut panels = Vec::new();
    let mut extra = serde_json::Map::new();
    // Report the window in the camera image's axes (swap back for horizontal fringes).
    let mut win = r.window;
    if horizontal {
        win.center = [win.center[1], win.center[0]];
        win.radius = [win.radius[1], win.radius[0]];
    }
    extra.insert(
        "ftp".into(),
        json!({
            "window": {"shape": win.shape.name(), "center": win.center, "radius": win.radius},
            "spectrum": format!("{INTERMEDIATE_DIR}/spectrum.npy"),
            "frame": k,
            "frequency": f,
            "carrier_cycles_per_pixel": r.carrier,
            "peak_ratio": r.peak_ratio,
            "spectrum_dc": [w / 2, h / 2],
            "transposed": horizontal,
            "spatial_unwrap": suite.spatial.name(),
        }),
    );
    if opts.intermediates {
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/frame_{k}.npy"),
            "frame",
            format!("Captured frame {k} (f = {f}, step {step})"),
            "eq. 3",
            frame.clone(),
        ));
        if let Some(s) = &r.spectrum {
            let data = back(&s.data);
            panels.push(panel(
                format!("{INTERMEDIATE_DIR}/spectrum.npy"),
                "spectrum",
                format!("log10 |FFT| with the {} window on the +1 order", win.shape.name()),
                "eq. 7",
                data,
            ));
        }
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
            "wrapped_phase",
            format!("Wrapped phase (FTP), f = {f}"),
            "eq. 8",
            wrapped.clone(),
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/unwrapped.npy"),
            "unwrapped_phase",
            format!(
                "Spatially unwrapped phase ({})",
                extra["ftp"]["spatial_unwrap"].as_str().unwrap_or("")
            ),
            "eq. 15",
            phase.clone(),
        ));
    }
    reference_heights(capture, suite, &phase, &valid, &mut panels, &mut extra, &mut warnings)?;
    let mask: Vec<u8> = phase.iter().map(|p| if p.is_finite() { 255 } else { 0 }).collect();
    let decoded = Decoded { width: w, height: h, phase, modulation, mask };
    Ok(DecodeResult {
        decoded,
        frequency: f,
        method: "ftp".into(),
        unwrap: suite.spatial.name().into(),
        panels,
        extra,
        warnings,
    })
}

/// N-step phase shifting of one frequency (the highest of the capture), then spatial
/// unwrapping (`suite.spatial`): for single-frequency captures such as the classic three-step
/// scans, where no temporal unwrapping is possible. Gamma correction and the phase filter
/// apply as for the temporal methods. Like FTP, the result is fixed only up to a constant
/// `2πk`; it is written as decoded (`phase_reference = "relative"` in the manifest).
pub fn decode_phase_shift_spatial(
    capture: &Capture,
    opts: &ReconstructOptions,
    suite: &SuiteOptions,
) -> Result<DecodeResult, ReconError> {
    suite.check()?;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let n = w * h;
    let pattern = &capture.spec.pattern;
    if pattern.steps < 3 {
        return Err(ReconError::Option(format!(
            "phase shifting needs steps >= 3 (the capture has {}); use --method ftp",
            pattern.steps
        )));
    }
    let freqs = &pattern.frequencies;
    let hi = (0..freqs.len()).max_by_key(|&i| freqs[i]).expect("frequencies");
    let f = freqs[hi];
    let mut st = wrapped_stage(capture, opts)?;
    let mut warnings = Vec::new();
    let mut extra = serde_json::Map::new();
    let nvalid = st.valid.iter().filter(|&&v| v).count();
    masked_share(nvalid, n, opts, &mut warnings)?;
    if freqs.len() > 1 {
        warnings.push(format!(
            "spatial unwrapping uses only the highest frequency ({f}); the capture's other \
             frequencies {:?} are not used (a temporal --unwrap uses them all)",
            freqs.iter().filter(|&&g| g != f).collect::<Vec<_>>()
        ));
    }
    let correction = if suite.gamma_correct {
        Some(correct_gamma(capture, &mut st, hi, &mut extra)?)
    } else {
        None
    };
    let modulation = std::mem::take(&mut st.weight[hi]);
    let mut phase = spatial_unwrap(&st.wrapped[hi], &modulation, &st.valid, w, h, suite.spatial)?;
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&st.valid), filt, true);
    }
    warnings.push(relative_phase());
    if let Some(a) = ripple_amplitude(&phase, w, pattern.steps as usize) {
        extra.insert(
            "ripple".into(),
            json!({"amplitude_rad": a, "gamma_corrected": correction.is_some(),
                   "definition": "amplitude of the N·Φ component of the phase minus its one-period running mean"}),
        );
    }
    extra.insert(
        "spatial".into(),
        json!({"frequency": f, "spatial_unwrap": suite.spatial.name(), "steps": pattern.steps}),
    );
    let mut panels = Vec::new();
    if opts.intermediates {
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
            "wrapped_phase",
            format!(
                "Wrapped phase, f = {f}{}",
                if correction.is_some() { " (gamma ripple removed)" } else { "" }
            ),
            "eq. 10",
            std::mem::take(&mut st.wrapped[hi]),
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/unwrapped.npy"),
            "unwrapped_phase",
            format!("Spatially unwrapped phase ({})", suite.spatial.name()),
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
    reference_heights(capture, suite, &phase, &valid, &mut panels, &mut extra, &mut warnings)?;
    let mask = valid.iter().map(|&v| if v { 255 } else { 0 }).collect();
    Ok(DecodeResult {
        decoded: Decoded { width: w, height: h, phase, modulation, mask },
        frequency: f,
        method: "phase-shift".into(),
        unwrap: suite.spatial.name().into(),
        panels,
        extra,
        warnings,
    })
}

/// Reference-plane heights (paper Fig. 4 model) as a `height` panel, when asked for.
fn reference_heights(
    capture: &Capture,
    suite: &SuiteOptions,
    phase: &[f32],
    valid: &[bool],
    panels: &mut Vec<Panel>,
    extra: &mut serde_json::Map<String, serde_json::Value>,
    warnings: &mut Vec<String>,
) -> Result<(), ReconError> {
    if !suite.reference_plane {
        return Ok(());
    }
    let (w, h) = (capture.frames.width, capture.frames.height);
    let Some(rp) = capture.rig.as_ref().and_then(|r| r.reference_plane.clone()) else {
        return Err(ReconError::Option(
            "--reference-plane needs a rig.toml with a [reference_plane] table (distance_mm, \
             baseline_mm, pitch_mm)"
                .into(),
        ));
    };
    let coef = crate::refplane::fit_plane(phase, w, Some(valid)).ok_or_else(|| {
        ReconError::Option("reference plane: fewer than 3 valid pixels to fit".into())
    })?;
    let plane = crate::refplane::plane_map(coef, w, h);
    let mut height = crate::refplane::height_map(&rp, phase, &plane)
        .map_err(|e| ReconError::Option(e.to_string()))?;
    if let Some(filt) = suite.height_filter {
        height = crate::filters::filter_values(&height, w, h, Some(valid), filt);
    }
    warnings.push(
        "reference plane: the least-squares plane of the phase is taken as the reference phase"
            .into(),
    );
    extra.insert(
        "reference_plane".into(),
        json!({"distance_mm": rp.distance_mm, "baseline_mm": rp.baseline_mm, "pitch_mm": rp.pitch_mm,
               "plane": coef, "formula": "h = L·Δφ / (Δφ + 2π d / p)"}),
    );
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/height.npy"),
        "height",
        "Height above the reference plane, mm (Fig. 4 model)".into(),
        "Fig. 4",
        height,
    ));
    Ok(())
}

/// Wrapped phases (`[0, 2π)`), modulations `B` per frequency, validity, highest modulation and background.
struct Wrapped {
    wrapped: Vec<Vec<f32>>,
    weight: Vec<Vec<f32>>,
    valid: Vec<bool>,
    modulation: Vec<f32>,
    background: Vec<f32>,
}

/// The fused decode's maps from the streaming pass ([`DecodePlan::decode_fused`]).
struct FusedPass {
    phase: Vec<f32>,
    /// Fringe orders (only with `--intermediates`, else empty).
    order: Vec<f32>,
    /// Confidence `Λ`, nats.
    confidence: Vec<f32>,
    summary: ConfidenceSummary,
}

/// The wrapped stage, the fused kernel and its confidence test in one streaming pass, when the
/// foundation decoder plans the set and nothing has to change the wrapped phases in between
/// (no gamma correction). `None` otherwise. The wrapped maps are only kept with
/// `--intermediates`. The returned validity already excludes the pixels the test masked.
fn fused_pass(
    capture: &Capture,
    opts: &ReconstructOptions,
    plan: &FusedPlan,
    test: ConfidenceTest,
) -> Option<(Wrapped, FusedPass)> {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let n = w * h;
    let pattern = &capture.spec.pattern;
    let th = Thresholds {
        min_modulation: opts.min_modulation,
        saturation: opts.saturation.unwrap_or(capture.frames.full_scale()),
        min_background: opts.min_background,
    };
    let dp = DecodePlan::new(pattern, w, h, UnwrapMethod::Auto, th).ok()?;
    let mut decoded = Decoded::new(w, h);
    let mut inter = opts.intermediates.then(|| dp.new_intermediates());
    let mut confidence = vec![0f32; n];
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
    let fp = FusedPass { phase: decoded.phase, order, confidence, summary };
    let st = Wrapped {
        wrapped,
        weight: Vec::new(),
        valid: decoded.mask.par_iter().map(|&m| m != 0).collect(),
        modulation: decoded.modulation,
        background,
    };
    Some((st, fp))
}

fn wrapped_stage(capture: &Capture, opts: &ReconstructOptions) -> Result<Wrapped, ReconError> {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
    let th = Thresholds {
        min_modulation: opts.min_modulation,
        saturation,
        min_background: opts.min_background,
    };
    let nf = pattern.frequencies.len();
    let hi = (0..nf).max_by_key(|&i| pattern.frequencies[i]).expect("frequencies");
    // The foundation decoder's wrapped-phase stage when its scheme accepts the set.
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
        return Err(ReconError::Option(format!(
            "temporal unwrapping needs N-step phase shifting with steps >= 3 (got {}); use --method ftp",
            pattern.steps
        )));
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

fn load_gray(capture: &Capture) -> Result<(GraySpec, Vec<Vec<f32>>), ReconError> {
    let path = capture.dir.join(crate::capture::CAPTURE_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ReconError::Mismatch { path: path.clone(), message: e.to_string() })?;
    let spec = GraySpec::from_capture_toml(&text, &path)
        .map_err(|m| ReconError::Mismatch { path: path.clone(), message: m })?
        .ok_or_else(|| ReconError::Mismatch {
            path: path.clone(),
            message: "--unwrap gray needs a [gray] table (fringe patterns --gray writes it)".into(),
        })?;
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

/// Gamma: estimates it from the frames of frequency `hi` ([`crate::gamma::estimate`]) and
/// removes its ripple from every wrapped phase of `st`; records it in `extra`.
fn correct_gamma(
    capture: &Capture,
    st: &mut Wrapped,
    hi: usize,
    extra: &mut serde_json::Map<String, serde_json::Value>,
) -> Result<f64, ReconError> {
    let pattern = &capture.spec.pattern;
    let steps = pattern.steps as usize;
    let frames: Vec<Vec<f32>> =
        (0..steps).map(|k| frame_f32(&capture.frames, capture.spec.frame_index(hi, k))).collect();
    let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
    let (g, r) = crate::gamma::estimate(&refs, pattern.shift, &st.valid)
        .map_err(|e| ReconError::Option(e.to_string()))?;
    let corr = RippleCorrection::new(g, steps);
    for wr in st.wrapped.iter_mut() {
        wr.par_iter_mut().for_each(|p| {
            let c = corr.correct(*p).rem_euclid(TAU);
            *p = if c >= TAU { 0.0 } else { c };
        });
    }
    extra.insert("gamma".into(), json!({"estimated": g, "harmonic_ratio_c2_c1": r}));
    Ok(g)
}

/// Temporal decoding with the suite's methods, gamma correction and filters.
pub fn decode_temporal(
    capture: &Capture,
    opts: &ReconstructOptions,
    suite: &SuiteOptions,
    method: Temporal,
) -> Result<DecodeResult, ReconError> {
    suite.check()?;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let n = w * h;
    let pattern = &capture.spec.pattern;
    let freqs = pattern.frequencies.clone();
    let steps = pattern.steps as usize;
    // Fused without gamma correction: one streaming pass, no full-size wrapped maps.
    // (A set the fused decoder rejects takes the general path, which reports why.)
    let fused_plan = match method {
        Temporal::Fused => FusedPlan::new(&freqs).ok(),
        _ => None,
    };
    let test =
        ConfidenceTest { sigma: suite.noise_sigma, min_llr: suite.min_confidence.unwrap_or(12.0) };
    let streamed = fused_plan
        .as_ref()
        .filter(|_| !suite.gamma_correct)
        .and_then(|fp| fused_pass(capture, opts, fp, test));
    let (mut st, mut streamed) = match streamed {
        Some((st, fp)) => (st, Some(fp)),
        None => (wrapped_stage(capture, opts)?, None),
    };
    let mut warnings = Vec::new();
    let mut extra = serde_json::Map::new();
    // (The streamed fused pass has already applied its confidence test to `st.valid`.)
    let nvalid0 = match &streamed {
        Some(fp) => fp.summary.valid,
        None => st.valid.iter().filter(|&&v| v).count(),
    };
    masked_share(nvalid0, n, opts, &mut warnings)?;
    let hi = (0..freqs.len()).max_by_key(|&i| freqs[i]).expect("frequencies");
    let correction = if suite.gamma_correct {
        Some(correct_gamma(capture, &mut st, hi, &mut extra)?)
    } else {
        None
    };
    // Each method fills these (the streamed fused pass hands over its own maps).
    let (mut phase, mut order, mut confidence): (Vec<f32>, Vec<f32>, Vec<f32>);
    let mut valid = st.valid.clone();
    let mut frequency = freqs[hi];
    // The scheme `auto` resolved to, for the foundation's methods.
    let mut unwrap_name = method.name();
    match method {
        Temporal::Fused => {
            let plan = match fused_plan {
                Some(p) => p,
                None => FusedPlan::new(&freqs)?,
            };
            let min = test.min_llr;
            let s = if let Some(fp) = streamed.take() {
                (phase, order, confidence) = (fp.phase, fp.order, fp.confidence);
                fp.summary
            } else {
                (phase, order, confidence) = (vec![f32::NAN; n], vec![0f32; n], vec![0f32; n]);
                let wr: Vec<&[f32]> = st.wrapped.iter().map(Vec::as_slice).collect();
                let wt: Vec<&[f32]> = st.weight.iter().map(Vec::as_slice).collect();
                let mut resid = vec![0f32; n];
                plan.decode(
                    &wr,
                    &wt,
                    FusedOut {
                        phase: &mut phase,
                        order: &mut order,
                        margin: &mut confidence,
                        resid: &mut resid,
                    },
                );
                let s = finish_confidence(
                    &confidence,
                    &resid,
                    &mut valid,
                    freqs.len(),
                    steps,
                    test.sigma,
                    min,
                );
                // The confidence map is only written with the intermediates.
                if opts.intermediates {
                    s.to_llr(&mut confidence);
                }
                s
            };
            if s.flagged > 0 {
                warnings.push(format!(
                    "{} of valid pixels masked: fringe-order confidence (log-likelihood ratio) below {min}",
                    pct(s.flagged, s.valid)
                ));
            }
            extra.insert(
                "fused".into(),
                json!({"noise_sigma": s.sigma, "kappa": s.kappa, "flagged": s.flagged,
                       "min_confidence": min, "min_lattice_distance_cycles": plan.min_distance()}),
            );
        }
        Temporal::NumberTheoretic => {
            let plan = NumberTheoreticPlan::new(&freqs)?;
            (phase, order, confidence) = (vec![f32::NAN; n], vec![0f32; n], vec![0f32; n]);
            let wr: Vec<&[f32]> = st.wrapped.iter().map(Vec::as_slice).collect();
            plan.decode(&wr, &st.valid, &mut phase, &mut order, &mut confidence);
            let min = suite.min_confidence.unwrap_or(0.3);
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
                    pct(flagged, nvalid0)
                ));
            }
        }
        Temporal::Gray => {
            let (spec, frames) = load_gray(capture)?;
            let Some(gi) = freqs.iter().position(|&f| f == spec.frequency) else {
                return Err(ReconError::Option(format!(
                    "[gray] frequency {} is not one of the capture's frequencies {freqs:?}",
                    spec.frequency
                )));
            };
            let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
            let modulation: Vec<f32> = st.weight[gi].clone();
            let min = suite.min_confidence.unwrap_or(0.3);
            let d =
                crate::graycode::decode(&spec, &refs, &st.wrapped[gi], &modulation, &st.valid, min);
            let flagged = st.valid.iter().zip(&d.valid).filter(|(a, b)| **a && !**b).count();
            if flagged > 0 {
                warnings.push(format!(
                    "{} of valid pixels masked: Gray-code bit contrast or code/phase consistency below {min}",
                    pct(flagged, nvalid0)
                ));
            }
            phase = d.phase;
            order = d.order;
            confidence = d.confidence;
            valid = d.valid;
            frequency = spec.frequency;
        }
        Temporal::Foundation(m) => {
            let scheme = crate::unwrap::Scheme::plan(&freqs, m)?;
            (phase, order, confidence) = (vec![f32::NAN; n], vec![0f32; n], vec![1f32; n]);
            let wr = &st.wrapped;
            phase.par_iter_mut().zip(order.par_iter_mut()).enumerate().for_each(|(p, (ph, or))| {
                let v: Vec<f64> = wr.iter().map(|w| f64::from(w[p])).collect();
                let (u, k) = scheme.unwrap_pixel(&v);
                *ph = u as f32;
                *or = k as f32;
            });
            frequency = scheme.highest_frequency();
            unwrap_name = scheme.method_name();
        }
    }
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&valid), filt, true);
    }
    for p in 0..n {
        if !valid[p] || !phase[p].is_finite() {
            phase[p] = f32::NAN;
            valid[p] = false;
        }
    }
    if !valid.iter().any(|&v| v) {
        return Err(ReconError::Option(format!(
            "{} masked every one of the {nvalid0} pixels that passed the modulation test \
             (fringe-order confidence below {}): nothing to output; lower --min-confidence or \
             check --noise-sigma",
            method.name(),
            suite.min_confidence.map_or_else(|| "the default".to_owned(), |m| m.to_string())
        )));
    }
    if let Some(a) = ripple_amplitude(&phase, w, steps) {
        extra.insert(
            "ripple".into(),
            json!({"amplitude_rad": a, "gamma_corrected": correction.is_some(),
                   "definition": "amplitude of the N·Φ component of the phase minus its one-period running mean"}),
        );
    }
    let mut panels = Vec::new();
    if opts.intermediates {
        for (fi, wr) in st.wrapped.iter().enumerate() {
            let f = freqs[fi];
            panels.push(panel(
                format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
                "wrapped_phase",
                format!(
                    "Wrapped phase, f = {f}{}",
                    if correction.is_some() { " (gamma ripple removed)" } else { "" }
                ),
                "eq. 10",
                wr.clone(),
            ));
        }
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/order.npy"),
            "fringe_order",
            format!("Fringe order k ({}), f = {frequency}", method.name()),
            "eq. 15",
            order,
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/confidence.npy"),
            "confidence",
            match method {
                Temporal::Fused => {
                    "Fringe-order confidence: log-likelihood ratio vs the runner-up (nats)".into()
                }
                _ => format!("Fringe-order confidence ({})", method.name()),
            },
            "",
            confidence,
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/background.npy"),
            "background",
            format!("Background A, f = {}", freqs[hi]),
            "",
            std::mem::take(&mut st.background),
        ));
    }
    reference_heights(capture, suite, &phase, &valid, &mut panels, &mut extra, &mut warnings)?;
    let mask = valid.iter().map(|&v| if v { 255 } else { 0 }).collect();
    Ok(DecodeResult {
        decoded: Decoded { width: w, height: h, phase, modulation: st.modulation, mask },
        frequency,
        method: "phase-shift".into(),
        unwrap: unwrap_name.into(),
        panels,
        extra,
        warnings,
    })
}

/// Parses `U,V` or `RX,RY` (two finite numbers).
pub fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("'{s}' must be two numbers A,B"))?;
    let p = |v: &str| v.trim().parse::<f32>().ok().filter(|x| x.is_finite());
    match (p(a), p(b)) {
        (Some(a), Some(b)) => Ok([a, b]),
        _ => Err(format!("'{s}' must be two numbers A,B")),
    }
}

/// The window shapes, for CLI help.
pub const WINDOWS: [WindowShape; 4] =
    [WindowShape::Rectangular, WindowShape::Hann, WindowShape::Gaussian, WindowShape::Tukey];

/// True when `dir` has a `[gray]` table in its `capture.toml`.
///
/// A present but malformed table counts too, so that `auto` picks Gray decoding and its
/// loader reports what is wrong with the table instead of silently decoding without it.
pub fn has_gray(dir: &Path) -> bool {
    let path = dir.join(crate::capture::CAPTURE_FILE);
    std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("gray"))
}
