//! `fringe bench`: timings of the decoders on synthetic frames made in memory.
//!
//! Cases are a list ([`cases`]); other modules add theirs by appending to it (see the
//! `extra_cases` hook). Each case builds its own input when it runs and drops it afterwards.
//!
//! Every ratio is measured in the same run: the `memory-floor-read-write` case (the decoder's
//! input bytes in, its output bytes out, all threads) always runs first, and each case's
//! `ratio_to_floor` is its median over that floor's median scaled to the case's bytes moved.

use std::time::Instant;

use anyhow::{Context, bail};
use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{
    DecodePlan, Decoded, SimdPath, Thresholds, read_all, synthetic_frames_u8,
};
use fringe_recon::floor;
use fringe_recon::unwrap::UnwrapMethod;

/// Name of the floor case every ratio is measured against.
const FLOOR_CASE: &str = "memory-floor-read-write";
/// The default decoder: the case `--fail-above-floor` checks.
const DEFAULT_DECODER_CASE: &str = "phase-shift-heterodyne";
/// Bytes a decode writes per pixel: phase and modulation (`f32`) and the mask (`u8`).
const DECODE_OUT_BYTES: usize = 4 + 4 + 1;

/// Arguments of `fringe bench`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Print one JSON object per line instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Timed runs per case (after one warm-up run).
    #[arg(long, default_value_t = 15)]
    pub repeat: usize,
    /// Camera image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "2448x2048", value_parser = parse_size)]
    pub size: (usize, usize),
    /// Only run cases whose name contains this text.
    #[arg(long)]
    pub filter: Option<String>,
    /// Print the fused/heterodyne speed ratio and, for noise σ 0–8, the RMS phase error of FTP
    /// vs four-step three-frequency decoding on the simulated demo object (paper Fig. 16).
    #[arg(long)]
    pub compare: bool,
    /// Exit with an error when the default decoder (`phase-shift-heterodyne`) takes more than
    /// this many times the read+write memory floor measured in the same run.
    #[arg(long, value_name = "RATIO")]
    pub fail_above_floor: Option<f64>,
}

/// A case's setup error that skips the case with a message instead of failing the run (a peer
/// whose tools are missing).
#[derive(Debug)]
pub struct Skipped(pub String);

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Skipped {}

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
    pub setup: Box<dyn Fn(usize, usize) -> anyhow::Result<Runner>>,
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or("size must be WIDTHxHEIGHT, e.g. 2448x2048")?;
    let p = |v: &str| v.trim().parse::<usize>().map_err(|_| format!("bad size number '{v}'"));
    let (w, h) = (p(w)?, p(h)?);
    if w == 0 || h == 0 || w > 65536 || h > 65536 {
        return Err(format!("size must be 1..=65536 per side (got {w}x{h})"));
    }
    Ok((w, h))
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
                bail!("SIMD path {path:?} is not supported by this CPU");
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
) -> anyhow::Result<()> {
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
        bail!("the {path:?} build's decode differs from the {default:?} build's");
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
    super::bench_suite::extra_cases(size, v);
    super::bench_recon::extra_cases(size, v);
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

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) }
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        if self.repeat == 0 {
            bail!("--repeat must be at least 1");
        }
        if self.compare {
            return super::bench_suite::compare(self.json, self.size, self.repeat);
        }
        let (w, h) = self.size;
        let threads = rayon::current_num_threads();
        if !self.json {
            println!(
                "fringe bench: {w}x{h}, {} timed runs per case, {threads} threads, SIMD {:?}",
                self.repeat,
                SimdPath::detect()
            );
        }
        let mut all = cases(self.size);
        // The floor first, always: every ratio of this run is against it.
        let floor_case = all.remove(0);
        debug_assert_eq!(floor_case.name, FLOOR_CASE);
        let floor = self.time(&floor_case, (w, h))?;
        let floor_bytes = (floor_case.input_bytes + floor_case.output_bytes) as f64;
        let ms_per_byte = floor[1] / floor_bytes;
        let mut worst = None;
        let (mut ran, mut matched) = (0, 0);
        for case in std::iter::once(floor_case).chain(all) {
            let wanted = self.filter.as_deref().is_none_or(|f| case.name.contains(f));
            matched += usize::from(wanted);
            if ran > 0 && !wanted {
                continue;
            }
            let [min, med, max] = if ran == 0 {
                floor
            } else {
                match self.time(&case, (w, h)) {
                    Ok(t) => t,
                    Err(e) if e.downcast_ref::<Skipped>().is_some() => {
                        let why = e.downcast_ref::<Skipped>().map(|s| s.0.clone());
                        if self.json {
                            let line = serde_json::json!({"name": case.name, "skipped": why});
                            println!("{line}");
                        } else {
                            println!("{:<34} skipped: {}", case.name, why.unwrap_or_default());
                        }
                        continue;
                    }
                    Err(e) => return Err(e),
                }
            };
            ran += 1;
            let floor_ms = (case.input_bytes + case.output_bytes) as f64 * ms_per_byte;
            let ratio = med / floor_ms;
            if case.name == DEFAULT_DECODER_CASE {
                worst = Some(ratio);
            }
            if self.json {
                let line = serde_json::json!({
                    "name": case.name, "width": w, "height": h, "frames": case.frames,
                    "median_ms": round3(med), "min_ms": round3(min), "max_ms": round3(max),
                    "repeat": self.repeat, "threads": threads,
                    "input_bytes": case.input_bytes, "output_bytes": case.output_bytes,
                    "floor_case": FLOOR_CASE,
                    "memory_floor_ms": round3(floor_ms), "ratio_to_floor": round3(ratio),
                });
                println!("{line}");
            } else {
                println!(
                    "{:<34} {:>2} frames  median {:>8.2} ms  (min {:.2}, max {:.2})  {:.2}x memory floor ({:.1} ms)",
                    case.name, case.frames, med, min, max, ratio, floor_ms
                );
            }
        }
        if matched == 0 {
            bail!("no bench case matches --filter {:?}", self.filter.unwrap_or_default());
        }
        self.check_floor(worst)
    }

    /// `[min, median, max]` ms of `repeat` timed runs of `case` after one warm-up run.
    fn time(&self, case: &Case, (w, h): (usize, usize)) -> anyhow::Result<[f64; 3]> {
        let mut run = (case.setup)(w, h).with_context(|| format!("case {}", case.name))?;
        run(); // warm-up
        let mut ms: Vec<f64> = (0..self.repeat)
            .map(|_| {
                let t = Instant::now();
                run();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        Ok([ms[0], median(&ms), ms[ms.len() - 1]])
    }

    /// The `--fail-above-floor` check on the default decoder's ratio (`None`: it did not run).
    fn check_floor(&self, ratio: Option<f64>) -> anyhow::Result<()> {
        let Some(limit) = self.fail_above_floor else { return Ok(()) };
        match ratio {
            None => {
                bail!("--fail-above-floor needs the {DEFAULT_DECODER_CASE} case (check --filter)")
            }
            Some(r) if r > limit => bail!(
                "{DEFAULT_DECODER_CASE} took {r:.2}x the read+write memory floor of this run \
                 (limit {limit}x)"
            ),
            Some(_) => Ok(()),
        }
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
