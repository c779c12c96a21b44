//! Timings of fringe's decoders on synthetic frames made in memory (`fringe bench`).
//!
//! Cases are a list ([`cases`]); other modules add theirs by appending to it (see the
//! `extra_cases` hook). Each case builds its own input when it runs and drops it afterwards.
//!
//! Every ratio is measured in the same run: the `memory-floor-read-write` case (the decoder's
//! input bytes in, its output bytes out, all threads) always runs first, and each case's
//! `ratio_to_floor` is its median over that floor's median scaled to the case's bytes moved.
//! [`compare`] holds the FTP vs phase-shift comparison (`fringe bench --compare`); [`e2e`] the
//! whole reconstruction of a PNG capture folder beside its PNG decode, with peak memory.

#![forbid(unsafe_code)]

pub mod compare;
pub mod e2e;
pub mod lines;
pub mod numpy;
mod suite;

use std::collections::BTreeMap;
use std::time::Instant;

use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{
    DecodePlan, Decoded, SimdPath, Thresholds, read_all, synthetic_frames_u8,
};
use fringe_recon::error::ReconError;
use fringe_recon::floor;
use fringe_recon::unwrap::UnwrapMethod;

pub use suite::FusedBench;

/// Name of the floor case every ratio is measured against.
pub const FLOOR_CASE: &str = "memory-floor-read-write";
/// The default decoder: the case whose ratio [`Summary::default_ratio`] reports.
pub const DEFAULT_DECODER_CASE: &str = "phase-shift-heterodyne";
/// Bytes a decode writes per pixel: phase and modulation (`f32`) and the mask (`u8`).
const DECODE_OUT_BYTES: usize = 4 + 4 + 1;

/// What can go wrong preparing or running a benchmark.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// A decoder could not be planned or run.
    #[error(transparent)]
    Recon(#[from] ReconError),
    /// The capture path could not be prepared.
    #[error(transparent)]
    Capture(#[from] fringe_capture::CaptureError),
    /// The simulator could not render the comparison object.
    #[error("simulator")]
    Sim(#[source] fringe_sim::SimError),
    /// A SIMD build was asked for that this CPU cannot run.
    #[error("SIMD path {0:?} is not supported by this CPU")]
    Unsupported(SimdPath),
    /// A SIMD build decoded differently from the default build.
    #[error("the {path:?} build's decode differs from the {default:?} build's")]
    BuildsDiffer {
        /// The build checked.
        path: SimdPath,
        /// The default build it was checked against.
        default: SimdPath,
    },
    /// The temporary folder of an end-to-end case could not be made.
    #[error("temporary folder for the capture")]
    TempDir(#[source] std::io::Error),
    /// Timed runs per case must be at least 1.
    #[error("timed runs per case must be at least 1 (got {0})")]
    NoRuns(usize),
    /// A case failed to prepare; the source says why.
    #[error("case {name}")]
    Case {
        /// The case.
        name: String,
        /// Why it failed.
        #[source]
        source: Box<BenchError>,
    },
}

/// A prepared case: a closure that runs the work once.
pub type Runner = Box<dyn FnMut()>;

/// A benchmark case.
pub struct Case {
    /// Name (stable; used in JSON output).
    pub name: String,
    /// Number of input frames.
    pub frames: usize,
    /// Bytes of input read per run (for the memory-floor ratio).
    pub input_bytes: usize,
    /// Bytes of output written per run (for the memory-floor ratio).
    pub output_bytes: usize,
    /// Builds the input for a `width × height` camera and returns the runner.
    pub setup: Box<dyn Fn(usize, usize) -> Result<Runner, BenchError>>,
}

/// A phase-shift decode case: `freqs × steps` 8-bit frames to phase + modulation + mask.
fn phase_shift_case(
    name: &str,
    freqs: &'static [u32],
    steps: u32,
    method: UnwrapMethod,
    path: Option<SimdPath>,
    size: (usize, usize),
) -> Case {
    let frames = freqs.len() * steps as usize;
    Case {
        name: name.into(),
        frames,
        input_bytes: frames * size.0 * size.1,
        output_bytes: DECODE_OUT_BYTES * size.0 * size.1,
        setup: Box::new(move |w, h| {
            let p = PatternSpec::dlp4500(freqs, steps);
            let th = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };
            let plan = DecodePlan::new(&p, w, h, method, th)?;
            let data = synthetic_frames_u8(&p, w, h);
            let mut out = Decoded::new(w, h);
            let path = path.unwrap_or_else(SimdPath::detect);
            if !path.is_supported() {
                return Err(BenchError::Unsupported(path));
            }
            let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
            check_against_default(&plan, path, &refs, (w, h))?;
            drop(refs);
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                plan.decode_with(path, &refs, &mut out, None);
                std::hint::black_box(&out);
            }))
        }),
    }
}

/// Decodes `frames` (`w × h`) on `path` and on the default path: an error unless every output
/// agrees bit for bit (both builds are plain IEEE arithmetic in the same order).
fn check_against_default(
    plan: &DecodePlan,
    path: SimdPath,
    frames: &[&[u8]],
    (w, h): (usize, usize),
) -> Result<(), BenchError> {
    let default = SimdPath::detect();
    if path == default {
        return Ok(());
    }
    let (mut a, mut b) = (Decoded::new(w, h), Decoded::new(w, h));
    plan.decode_with(path, frames, &mut a, None);
    plan.decode_with(default, frames, &mut b, None);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    if bits(&a.phase) != bits(&b.phase)
        || bits(&a.modulation) != bits(&b.modulation)
        || a.mask != b.mask
    {
        return Err(BenchError::BuildsDiffer { path, default });
    }
    Ok(())
}

/// Reading the 12 frames once (no writes).
fn floor_case(size: (usize, usize)) -> Case {
    let frames = 12;
    Case {
        name: "memory-floor-read-12-frames".into(),
        frames,
        input_bytes: frames * size.0 * size.1,
        output_bytes: 0,
        setup: Box::new(move |w, h| {
            let data: Vec<Vec<u8>> = (0..frames).map(|i| vec![i as u8; w * h]).collect();
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                std::hint::black_box(read_all(&refs));
            }))
        }),
    }
}

/// The decoder's traffic with no decoding: 12 frames in, phase + modulation + mask out.
fn read_write_floor_case(size: (usize, usize)) -> Case {
    let frames = 12;
    Case {
        name: FLOOR_CASE.into(),
        frames,
        input_bytes: frames * size.0 * size.1,
        output_bytes: DECODE_OUT_BYTES * size.0 * size.1,
        setup: Box::new(move |w, h| {
            let data: Vec<Vec<u8>> = (0..frames).map(|i| vec![i as u8; w * h]).collect();
            let mut out = Decoded::new(w, h);
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                floor::read_write(&refs, &mut out);
                std::hint::black_box(&out);
            }))
        }),
    }
}

/// All cases for a `size` camera; the read+write floor first.
pub fn cases(size: (usize, usize)) -> Vec<Case> {
    let mut v = vec![
        read_write_floor_case(size),
        floor_case(size),
        phase_shift_case(
            "phase-shift-heterodyne",
            &[73, 64, 56],
            4,
            UnwrapMethod::Heterodyne,
            None,
            size,
        ),
        phase_shift_case(
            "phase-shift-hierarchical",
            &[1, 8, 64],
            4,
            UnwrapMethod::Hierarchical,
            None,
            size,
        ),
        phase_shift_case(
            "phase-shift-heterodyne-portable",
            &[73, 64, 56],
            4,
            UnwrapMethod::Heterodyne,
            Some(SimdPath::Portable),
            size,
        ),
    ];
    // The AVX2 build too when the default is a wider one, so both show in one run.
    if SimdPath::detect() != SimdPath::Avx2 && SimdPath::Avx2.is_supported() {
        v.push(phase_shift_case(
            "phase-shift-heterodyne-avx2",
            &[73, 64, 56],
            4,
            UnwrapMethod::Heterodyne,
            Some(SimdPath::Avx2),
            size,
        ));
    }
    extra_cases(size, &mut v);
    v
}

/// Hook for cases defined in other modules (FTP, least squares, ...): append to `v`.
fn extra_cases(size: (usize, usize), v: &mut Vec<Case>) {
    suite::extra_cases(size, v);
    e2e::extra_cases(size, v);
    // Capture host overhead: receive, verify, write 12 Mono8 frames (BMP) per run.
    v.push(Case {
        name: "capture-overhead-per-frame".into(),
        frames: 12,
        input_bytes: 12 * size.0 * size.1,
        // Every received frame is written once.
        output_bytes: 12 * size.0 * size.1,
        setup: Box::new(|w, h| {
            let dir = std::env::temp_dir().join(format!("fringe-bench-{}", std::process::id()));
            let format = fringe_capture::FrameFormat::Bmp;
            let mut b =
                fringe_capture::bench::OverheadBench::new(w as u32, h as u32, 12, format, &dir)?;
            Ok(Box::new(move || b.run().expect("capture overhead run")))
        }),
    });
}

/// Median of sorted values.
fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) }
}

/// What to run: camera size, timed runs per case and a name filter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// Camera image size (width, height).
    pub size: (usize, usize),
    /// Timed runs per case (after one warm-up run); at least 1.
    pub repeat: usize,
    /// Only run cases whose name contains this text (the floor case always runs).
    pub filter: Option<String>,
}

/// One timed case.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Case name.
    pub name: String,
    /// Number of input frames.
    pub frames: usize,
    /// Fastest run, ms.
    pub min_ms: f64,
    /// Median run, ms.
    pub median_ms: f64,
    /// Slowest run, ms.
    pub max_ms: f64,
    /// Bytes read per run.
    pub input_bytes: usize,
    /// Bytes written per run.
    pub output_bytes: usize,
    /// The floor's time for this case's bytes, ms.
    pub memory_floor_ms: f64,
    /// `median_ms / memory_floor_ms`.
    pub ratio_to_floor: f64,
    /// Largest resident set of the process during a timed run, bytes (see [`e2e`]); `None`
    /// where the system does not tell.
    pub peak_rss_bytes: Option<u64>,
    /// The case this one is compared with in the same run and `median_ms` over its median,
    /// when that case ran first (`reconstruct-…-png` over `png-decode-12-frames`).
    pub peer: Option<(String, f64)>,
}

/// What a run found beyond its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Cases whose name matched the filter (0: the filter matched nothing).
    pub matched: usize,
    /// The ratio of [`DEFAULT_DECODER_CASE`] to the floor, when it ran.
    pub default_ratio: Option<f64>,
    /// The same ratio of the fastest runs (the decoder's and the floor's): what each takes
    /// when the machine lets it, so the figure a gate on a shared machine should use.
    pub default_best_ratio: Option<f64>,
    /// Median ms of every case that ran, by name (for the peers of [`numpy`]).
    pub medians: BTreeMap<String, f64>,
}

/// Runs the floor case, then every case matching `opts.filter`, handing each [`Row`] to
/// `report` as soon as it is timed.
pub fn run(opts: &Options, mut report: impl FnMut(&Row)) -> Result<Summary, BenchError> {
    if opts.repeat == 0 {
        return Err(BenchError::NoRuns(opts.repeat));
    }
    let mut all = cases(opts.size);
    // The floor first, always: every ratio of this run is against it.
    let floor_case = all.remove(0);
    debug_assert_eq!(floor_case.name, FLOOR_CASE);
    let floor = time(&floor_case, opts)?;
    let floor_bytes = (floor_case.input_bytes + floor_case.output_bytes) as f64;
    let ms_per_byte = floor.0[1] / floor_bytes;
    let mut summary = Summary {
        matched: 0,
        default_ratio: None,
        default_best_ratio: None,
        medians: BTreeMap::new(),
    };
    let mut ran = 0;
    for case in std::iter::once(floor_case).chain(all) {
        let wanted = opts.filter.as_deref().is_none_or(|f| case.name.contains(f));
        summary.matched += usize::from(wanted);
        // A NumPy peer's case runs with it, so its speed-up is of this run.
        if ran > 0 && !wanted && !numpy::wanted_by_peer(opts, &case.name) {
            continue;
        }
        let ([min, med, max], peak) = if ran == 0 { floor } else { time(&case, opts)? };
        ran += 1;
        let peer = e2e::peer_of(&case.name)
            .and_then(|p| summary.medians.get(p).map(|m| (p.to_owned(), med / m)));
        let floor_ms = (case.input_bytes + case.output_bytes) as f64 * ms_per_byte;
        let ratio = med / floor_ms;
        if case.name == DEFAULT_DECODER_CASE {
            summary.default_ratio = Some(ratio);
            let bytes = (case.input_bytes + case.output_bytes) as f64;
            summary.default_best_ratio = Some(min / (bytes * floor.0[0] / floor_bytes));
        }
        summary.medians.insert(case.name.clone(), med);
        report(&Row {
            name: case.name,
            frames: case.frames,
            min_ms: min,
            median_ms: med,
            max_ms: max,
            input_bytes: case.input_bytes,
            output_bytes: case.output_bytes,
            memory_floor_ms: floor_ms,
            ratio_to_floor: ratio,
            peak_rss_bytes: peak,
            peer,
        });
    }
    Ok(summary)
}

/// `[min, median, max]` ms of `repeat` timed runs of `case` after one warm-up run, and the
/// largest peak resident set of those runs (each measured from a reset before it).
fn time(case: &Case, opts: &Options) -> Result<([f64; 3], Option<u64>), BenchError> {
    let (w, h) = opts.size;
    let mut run = (case.setup)(w, h)
        .map_err(|e| BenchError::Case { name: case.name.clone(), source: Box::new(e) })?;
    run(); // warm-up
    let mut peak: Option<u64> = None;
    let mut ms: Vec<f64> = (0..opts.repeat)
        .map(|_| {
            let reset = e2e::reset_peak_rss();
            let t = Instant::now();
            run();
            let elapsed = t.elapsed().as_secs_f64() * 1e3;
            if let Some(p) = e2e::peak_rss().filter(|_| reset) {
                peak = Some(peak.map_or(p, |q| q.max(p)));
            }
            elapsed
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    Ok(([ms[0], median(&ms), ms[ms.len() - 1]], peak))
}
