//! The comparison of `fringe bench --compare`: the fused/heterodyne speed ratio, and FTP
//! against four-step three-frequency decoding across noise levels on the same simulated object
//! (the paper's Fig. 16 comparison, as numbers).
//!
//! Every method runs through the shipped reconstruction plan ([`Plan::resolve`] and
//! [`Plan::decode`], as `fringe reconstruct --method ftp` / `--unwrap heterodyne` / `--unwrap
//! fused` run it), and every error comes from the simulator's evaluator against its truth
//! ([`fringe_sim::eval::compare`]; FTP's relative phase is aligned by
//! [`fringe_sim::eval::align_relative`] first).

use std::path::PathBuf;
use std::time::Instant;

use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{DecodePlan, Decoded, Thresholds, synthetic_frames_u8};
use fringe_recon::frames::{FrameData, FrameSet};
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::{Capture, NoProgress};
use fringe_recon::plan::{Method, Plan, Request, Unwrap};
use fringe_recon::unwrap::UnwrapMethod;
use fringe_sim::eval::{Comparison, ErrorStats, TruthMaps, align_relative, compare};

use crate::{BenchError, FusedBench};

/// Noise levels σ (grey levels) of the comparison.
pub const NOISE_SIGMAS: std::ops::RangeInclusive<u32> = 0..=8;
/// Camera size of the simulated demo object the errors are measured on.
pub const CAMERA: (usize, usize) = (640, 512);
/// The frequencies and steps of the phase-shift side.
const FREQUENCIES: [u32; 3] = [73, 64, 56];
const STEPS: u32 = 4;

/// The fused decode's speed against the heterodyne decode's, timed interleaved in one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedRatio {
    /// Camera width.
    pub width: usize,
    /// Camera height.
    pub height: usize,
    /// Median heterodyne decode, ms.
    pub heterodyne_median_ms: f64,
    /// Median fused decode, ms.
    pub fused_median_ms: f64,
}

impl SpeedRatio {
    /// `fused_median_ms / heterodyne_median_ms`.
    pub fn ratio(&self) -> f64 {
        self.fused_median_ms / self.heterodyne_median_ms
    }
}

/// Phase errors of the three methods at one noise level.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseRow {
    /// Noise σ, grey levels.
    pub sigma: u32,
    /// FTP (one frame, least-squares unwrapping, aligned to the truth).
    pub ftp: ErrorStats,
    /// Four-step three-frequency heterodyne.
    pub heterodyne: ErrorStats,
    /// Four-step three-frequency fused.
    pub fused: ErrorStats,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Times the heterodyne and the fused decode of synthetic frames of `size`, interleaved,
/// `repeat` times (at least 3) after one warm-up each.
pub fn speed(size: (usize, usize), repeat: usize) -> Result<SpeedRatio, BenchError> {
    let (w, h) = size;
    let spec = PatternSpec::dlp4500(&FREQUENCIES, STEPS);
    let data = synthetic_frames_u8(&spec, w, h);
    let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
    let th = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };
    let het = DecodePlan::new(&spec, w, h, UnwrapMethod::Heterodyne, th)?;
    let mut out = Decoded::new(w, h);
    let mut fb = FusedBench::new(w, h)?;
    het.decode(&refs, &mut out, None);
    fb.run(&refs);
    let (mut th, mut tf) = (Vec::new(), Vec::new());
    for _ in 0..repeat.max(3) {
        let t = Instant::now();
        het.decode(&refs, &mut out, None);
        th.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        fb.run(&refs);
        tf.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(SpeedRatio {
        width: w,
        height: h,
        heterodyne_median_ms: median(th),
        fused_median_ms: median(tf),
    })
}

/// Renders the demo object at noise `sigma` ([`CAMERA`], 73/64/56, four steps, seed 3) and
/// measures FTP on its first frame, heterodyne and fused against the simulator's truth.
pub fn noise_row(sigma: u32) -> Result<NoiseRow, BenchError> {
    let (cw, ch) = CAMERA;
    let set = PatternSet::from_spec(&PatternSpec::dlp4500(&FREQUENCIES, STEPS));
    let opts = fringe_sim::SimOptions {
        noise_sigma: f64::from(sigma),
        seed: 3,
        ..fringe_sim::SimOptions::default()
    };
    let sim = fringe_sim::builtin(fringe_sim::SceneKind::Demo, cw as u32, ch as u32, set, opts)
        .map_err(BenchError::Sim)?;
    let frames: Vec<Vec<u8>> = sim.render_all().into_iter().map(|g| g.data).collect();
    let t = sim.truth();
    let truth = TruthMaps {
        width: t.width,
        height: t.height,
        depth: t.depth,
        projector_x: t.projector_x,
        modulation: t.modulation,
    };
    let capture = Capture {
        dir: PathBuf::from("simulated-demo"),
        spec: sim.capture_spec(),
        frames: FrameSet { width: cw, height: ch, data: FrameData::U8(frames) },
        rig: None,
        rig_warnings: Vec::new(),
        read_seconds: 0.0,
    };
    let noise = f64::from(sigma);
    Ok(NoiseRow {
        sigma,
        ftp: errors(&capture, &truth, Method::Ftp, Unwrap::Auto, noise)?,
        heterodyne: errors(&capture, &truth, Method::PhaseShift, Unwrap::Heterodyne, noise)?,
        fused: errors(&capture, &truth, Method::PhaseShift, Unwrap::Fused, noise)?,
    })
}

/// Decodes `capture` with `method`/`unwrap` through the plan and compares the phase with the
/// truth over every lit pixel (a spatially unwrapped phase aligned first).
fn errors(
    capture: &Capture,
    truth: &TruthMaps,
    method: Method,
    unwrap: Unwrap,
    noise_sigma: f64,
) -> Result<ErrorStats, BenchError> {
    let mut request = Request::default();
    request.method = method;
    request.unwrap = unwrap;
    request.options.intermediates = false;
    request.options.triangulate = false;
    let plan = Plan::resolve(&capture.spec, request)?;
    let mut result = plan.decode(capture, &mut NoProgress)?;
    let extent = capture.spec.pattern.extent();
    let phase = &mut result.decoded.phase;
    if plan.unwrap.is_spatial() {
        align_relative(truth, phase, result.frequency, extent);
    }
    Ok(compare(
        truth,
        &Comparison {
            phase,
            depth: None,
            frequency: result.frequency,
            extent,
            steps: capture.spec.pattern.steps,
            noise_sigma,
            min_modulation: 0.0,
        },
    ))
}
