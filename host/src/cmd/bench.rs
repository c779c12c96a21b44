//! `fringe bench`: timings of the decoders on synthetic frames made in memory (the cases and
//! their timing live in `fringe_bench`; this maps the flags and prints).

use anyhow::bail;
use fringe_bench::compare::{self, NoiseRow};
use fringe_bench::numpy::PeerRow;
use fringe_bench::{DEFAULT_DECODER_CASE, FLOOR_CASE, Options, Row};
use fringe_recon::decode::SimdPath;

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
    /// this many times the read+write memory floor measured in the same run (fastest run
    /// against fastest run, so a loaded machine slows both alike).
    #[arg(long, value_name = "RATIO")]
    pub fail_above_floor: Option<f64>,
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

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        if self.repeat == 0 {
            bail!("--repeat must be at least 1");
        }
        if self.compare {
            return run_compare(self.json, self.size, self.repeat);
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
        let opts = Options { size: self.size, repeat: self.repeat, filter: self.filter.clone() };
        let summary = fringe_bench::run(&opts, |row| self.print(row, threads))?;
        let peers = fringe_bench::numpy::run(&opts, &summary.medians, |p| self.print_peer(p));
        if summary.matched + peers == 0 {
            bail!("no bench case matches --filter {:?}", self.filter.unwrap_or_default());
        }
        self.check_floor(summary.default_best_ratio)
    }

    /// One row, as a table line or a JSON object.
    fn print(&self, r: &Row, threads: usize) {
        let (w, h) = self.size;
        if self.json {
            let line = serde_json::json!({
                "name": r.name, "width": w, "height": h, "frames": r.frames,
                "median_ms": round3(r.median_ms), "min_ms": round3(r.min_ms),
                "max_ms": round3(r.max_ms),
                "repeat": self.repeat, "threads": threads,
                "input_bytes": r.input_bytes, "output_bytes": r.output_bytes,
                "floor_case": FLOOR_CASE,
                "memory_floor_ms": round3(r.memory_floor_ms),
                "ratio_to_floor": round3(r.ratio_to_floor),
                "peak_rss_bytes": r.peak_rss_bytes,
            });
            let mut line = line;
            if let Some((peer, ratio)) = &r.peer {
                line["peer_case"] = peer.as_str().into();
                line["ratio_to_peer"] = round3(*ratio).into();
            }
            println!("{line}");
        } else {
            println!(
                "{:<34} {:>2} frames  median {:>8.2} ms  (min {:.2}, max {:.2})  {:.2}x memory floor ({:.1} ms)",
                r.name,
                r.frames,
                r.median_ms,
                r.min_ms,
                r.max_ms,
                r.ratio_to_floor,
                r.memory_floor_ms
            );
            let peak = r.peak_rss_bytes.map_or("unavailable".into(), |b| format!("{} MB", b >> 20));
            match &r.peer {
                Some((peer, ratio)) => println!("{:<34} peak RSS {peak}, {ratio:.2}x {peer}", ""),
                None if r.name.starts_with("reconstruct-") => {
                    println!("{:<34} peak RSS {peak}", "")
                }
                None => {}
            }
        }
    }

    /// One NumPy peer: its timing and our case's speed-up over it, or why it could not run.
    fn print_peer(&self, r: &PeerRow) {
        let (w, h) = self.size;
        let (p, speedup) = (r.peer, r.speedup().map(round3));
        match (&r.timing, self.json) {
            (Ok([min, med, max]), true) => {
                let line = serde_json::json!({
                    "name": p.name, "width": w, "height": h, "frames": p.frames,
                    "median_ms": round3(*med), "min_ms": round3(*min), "max_ms": round3(*max),
                    "repeat": self.repeat, "available": true, "ours": p.ours,
                    "ours_median_ms": r.ours_median_ms.map(round3), "speedup": speedup,
                    "goal_speedup": p.goal_speedup,
                });
                println!("{line}");
            }
            (Ok([min, med, max]), false) => println!(
                "{:<34} {:>2} frames  median {med:>8.2} ms  (min {min:.2}, max {max:.2})  {}",
                p.name,
                p.frames,
                speedup.map_or_else(
                    || format!("({} did not run)", p.ours),
                    |s| format!("{} is {s:.1}x faster (goal >= {}x)", p.ours, p.goal_speedup)
                )
            ),
            (Err(e), true) => {
                let line = serde_json::json!({
                    "name": p.name, "width": w, "height": h, "frames": p.frames,
                    "repeat": self.repeat, "available": false, "reason": e.to_string(),
                    "ours": p.ours,
                });
                println!("{line}");
            }
            (Err(e), false) => println!("{:<34} unavailable: {e}", p.name),
        }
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
                 (fastest runs; limit {limit}x)"
            ),
            Some(_) => Ok(()),
        }
    }
}

/// `fringe bench --compare`: the speed ratio at `size`, then one line per noise level.
fn run_compare(json: bool, size: (usize, usize), repeat: usize) -> anyhow::Result<()> {
    let s = compare::speed(size, repeat)?;
    let (w, h) = (s.width, s.height);
    let (mh, mf) = (s.heterodyne_median_ms, s.fused_median_ms);
    if json {
        println!(
            "{}",
            serde_json::json!({"name": "fused-vs-heterodyne", "width": w, "height": h, "frames": 12,
                "heterodyne_median_ms": mh, "fused_median_ms": mf, "ratio": s.ratio()})
        );
    } else {
        println!(
            "fused vs heterodyne ({w}x{h}, 12 frames): heterodyne {mh:.2} ms, fused {mf:.2} ms, ratio {:.2}",
            s.ratio()
        );
        let (cw, ch) = compare::CAMERA;
        println!("\nFTP vs four-step three-frequency (73/64/56), demo object, {cw}x{ch} camera");
        println!(
            "{:>6}  {:>12} {:>9}  {:>14} {:>9}  {:>12}",
            "sigma", "FTP rms rad", "FTP wrong", "4-step het rms", "het wrong", "fused rms"
        );
    }
    for sigma in compare::NOISE_SIGMAS {
        print_noise_row(json, &compare::noise_row(sigma)?);
    }
    if !json {
        println!(
            "\nFTP uses 1 frame, phase shifting 12: FTP is faster but its error is several times \
             larger and grows with noise (paper Fig. 16)."
        );
    }
    Ok(())
}

fn print_noise_row(json: bool, r: &NoiseRow) {
    let (cw, ch) = compare::CAMERA;
    let (ftp_rms, ftp_wrong) = (r.ftp.rms_phase_error_rad, r.ftp.wrong_order_fraction);
    let (het_rms, het_wrong) =
        (r.heterodyne.rms_phase_error_rad, r.heterodyne.wrong_order_fraction);
    let (fused_rms, sigma) = (r.fused.rms_phase_error_rad, r.sigma);
    if json {
        println!(
            "{}",
            serde_json::json!({"name": "compare-ftp-vs-phase-shift", "sigma": sigma,
                "width": cw, "height": ch, "ftp_rms_rad": ftp_rms, "ftp_wrong_fraction": ftp_wrong,
                "phase_shift_rms_rad": het_rms, "phase_shift_wrong_fraction": het_wrong,
                "fused_rms_rad": fused_rms})
        );
    } else {
        println!(
            "{sigma:>6}  {ftp_rms:>12.4} {:>8.3}%  {het_rms:>14.4} {:>8.3}%  {fused_rms:>12.4}",
            100.0 * ftp_wrong,
            100.0 * het_wrong
        );
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}
