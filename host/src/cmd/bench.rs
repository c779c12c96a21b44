//! `fringe bench`: timings of the decoders on synthetic frames made in memory (the cases and
//! their timing live in `fringe_bench`; this maps the flags and prints).

use anyhow::bail;
use fringe_bench::compare;
use fringe_bench::lines::Lines;
use fringe_bench::{DEFAULT_DECODER_CASE, Options};
use fringe_recon::decode::SimdPath;
use fringe_sim::args::CameraSize;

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
    #[arg(long, default_value = "2448x2048")]
    pub size: CameraSize,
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

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        if self.repeat == 0 {
            bail!("--repeat must be at least 1");
        }
        let size = (self.size.width as usize, self.size.height as usize);
        let threads = rayon::current_num_threads();
        let lines = Lines { json: self.json, size, repeat: self.repeat, threads };
        if self.compare {
            return run_compare(&lines);
        }
        if !self.json {
            let (w, h) = size;
            println!(
                "fringe bench: {w}x{h}, {} timed runs per case, {threads} threads, SIMD {:?}",
                self.repeat,
                SimdPath::detect()
            );
        }
        let opts = Options { size, repeat: self.repeat, filter: self.filter.clone() };
        let summary = fringe_bench::run(&opts, |row| println!("{}", lines.row(row)))?;
        let peers =
            fringe_bench::numpy::run(&opts, &summary.medians, |p| println!("{}", lines.peer(p)));
        if summary.matched + peers == 0 {
            bail!("no bench case matches --filter {:?}", self.filter.unwrap_or_default());
        }
        self.check_floor(summary.default_best_ratio)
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

/// `fringe bench --compare`: the speed ratio, then one line per noise level.
fn run_compare(lines: &Lines) -> anyhow::Result<()> {
    println!("{}", lines.speed(&compare::speed(lines.size, lines.repeat)?));
    for sigma in compare::NOISE_SIGMAS {
        println!("{}", lines.noise(&compare::noise_row(sigma)?));
    }
    if !lines.json {
        println!(
            "\nFTP uses 1 frame, phase shifting 12: FTP is faster but its error is several times \
             larger and grows with noise (paper Fig. 16)."
        );
    }
    Ok(())
}
