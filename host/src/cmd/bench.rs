//! `fringe bench`: timings of the decoders on synthetic frames made in memory.
//!
//! Cases are a list ([`cases`]); other modules add theirs by appending to it (see the
//! `extra_cases` hook). Each case builds its own input when it runs and drops it afterwards.

use std::time::Instant;

use anyhow::{Context, bail};
use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{
    DecodePlan, Decoded, SimdPath, Thresholds, read_all, synthetic_frames_u8,
};
use fringe_recon::unwrap::UnwrapMethod;

/// Reading 60 MB (12 × 2448 × 2048 bytes) once takes 5.7 ms on this machine kind
/// (PERFORMANCE.md): the floor for any decode of that input. Scaled by input bytes.
const FLOOR_MS_PER_BYTE: f64 = 5.7 / (12.0 * 2448.0 * 2048.0);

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
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                plan.decode_with(path, &refs, &mut out, None);
                std::hint::black_box(&out);
            }))
        }),
    }
}

/// Reading the 12 frames once: the memory floor, measured in the same run.
fn floor_case(size: (usize, usize)) -> Case {
    let frames = 12;
    Case {
        name: "memory-floor-read-12-frames".into(),
        frames,
        input_bytes: frames * size.0 * size.1,
        setup: Box::new(move |w, h| {
            let data: Vec<Vec<u8>> = (0..frames).map(|i| vec![i as u8; w * h]).collect();
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                std::hint::black_box(read_all(&refs));
            }))
        }),
    }
}

/// All cases for a `size` camera.
pub fn cases(size: (usize, usize)) -> Vec<Case> {
    let mut v = vec![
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
    // Capture host overhead: receive, verify, write 12 Mono8 frames (BMP) per run.
    v.push(Case {
        name: "capture-overhead-per-frame".into(),
        frames: 12,
        input_bytes: 12 * size.0 * size.1,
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
        let mut ran = 0;
        for case in cases(self.size) {
            if self.filter.as_deref().is_some_and(|f| !case.name.contains(f)) {
                continue;
            }
            ran += 1;
            let mut run = (case.setup)(w, h).with_context(|| format!("case {}", case.name))?;
            run(); // warm-up
            let mut ms: Vec<f64> = (0..self.repeat)
                .map(|_| {
                    let t = Instant::now();
                    run();
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            drop(run);
            ms.sort_by(f64::total_cmp);
            let (med, min, max) = (median(&ms), ms[0], ms[ms.len() - 1]);
            let floor = case.input_bytes as f64 * FLOOR_MS_PER_BYTE;
            if self.json {
                let line = serde_json::json!({
                    "name": case.name, "width": w, "height": h, "frames": case.frames,
                    "median_ms": round3(med), "min_ms": round3(min), "max_ms": round3(max),
                    "repeat": self.repeat, "threads": threads,
                    "memory_floor_ms": round3(floor), "ratio_to_floor": round3(med / floor),
                });
                println!("{line}");
            } else {
                println!(
                    "{:<34} {:>2} frames  median {:>8.2} ms  (min {:.2}, max {:.2})  {:.2}x memory floor ({:.1} ms)",
                    case.name,
                    case.frames,
                    med,
                    min,
                    max,
                    med / floor,
                    floor
                );
            }
        }
        if ran == 0 {
            bail!("no bench case matches --filter {:?}", self.filter.unwrap_or_default());
        }
        Ok(())
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
