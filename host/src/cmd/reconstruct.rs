//! `fringe reconstruct DIR --out OUT`: decode a capture folder to phase, modulation, mask, and
//! with a `rig.toml` depth and a point cloud (folder layout: `fringe_recon::pipeline`).

use std::path::PathBuf;

use crate::term::Bar;
use anyhow::Context;
use fringe_recon::ReconError;
use fringe_recon::ftp::{WindowShape, ZeroOrder};
use fringe_recon::pipeline::{Progress, ReconstructOptions};
use fringe_recon::plan::SuiteOptions;
use fringe_recon::plan::{self, Method, Request, Unwrap};

/// Arguments of `fringe reconstruct`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Capture folder (capture.toml, images, optional rig.toml; a truth/ folder is not read).
    pub dir: PathBuf,
    /// Output folder: new, empty, or a previous reconstruction (replaced as a whole); never the
    /// capture folder, inside it or containing it.
    #[arg(long)]
    pub out: PathBuf,
    /// Phase retrieval method.
    #[arg(long, value_enum, default_value_t = Method::Auto)]
    pub method: Method,
    /// Unwrapping method (temporal for phase shifting, spatial for FTP).
    #[arg(long, value_enum, default_value_t = Unwrap::Auto)]
    pub unwrap: Unwrap,
    /// FTP: the frame (index into images.files) to use [default: 0].
    #[arg(long)]
    pub frame: Option<usize>,
    /// FTP: a second frame that cancels the zero order (see --second-kind).
    #[arg(long)]
    pub second_frame: Option<usize>,
    /// FTP: what the second frame is.
    #[arg(long, value_enum, default_value_t = ZeroOrder::PiShifted, requires = "second_frame")]
    pub second_kind: ZeroOrder,
    /// FTP: filter window shape.
    #[arg(long, value_enum, default_value_t = WindowShape::Tukey)]
    pub window: WindowShape,
    /// FTP: window centre U,V in FFT bins from DC [default: detected +1 order lobe].
    #[arg(long, value_parser = parse_pair)]
    pub window_center: Option<[f32; 2]>,
    /// FTP: window semi-axes RX,RY in bins [default: from the lobe's measured extent].
    #[arg(long, value_parser = parse_pair)]
    pub window_radius: Option<[f32; 2]>,
    /// Fused: camera noise sigma in grey levels [default: estimated from the residuals].
    #[arg(long, allow_hyphen_values = true)]
    pub noise_sigma: Option<f32>,
    /// Minimum fringe-order confidence (number-theoretic and gray: 0..1, default 0.3; fused:
    /// a log-likelihood-ratio floor in nats on top of --max-wrong-rate, default none); lower
    /// pixels are masked.
    #[arg(long, allow_hyphen_values = true)]
    pub min_confidence: Option<f32>,
    /// Fused: the largest expected share of wrong fringe orders among the kept pixels; the
    /// pixels most likely wrong are masked until it is met [default: 1e-4].
    #[arg(long, allow_hyphen_values = true)]
    pub max_wrong_rate: Option<f64>,
    /// Estimate the projector-camera gamma from the harmonics (N >= 4) and remove the ripple.
    #[arg(long)]
    pub gamma_correct: bool,
    /// Noise filter on the phase via sin/cos: gaussian:SIGMA, median:RADIUS or
    /// bilateral:SIGMA_S:SIGMA_R.
    #[arg(long, value_parser = clap::value_parser!(fringe_recon::filters::Filter))]
    pub filter: Option<fringe_recon::filters::Filter>,
    /// Noise filter on reference-plane heights (same syntax as --filter).
    #[arg(long, value_parser = clap::value_parser!(fringe_recon::filters::Filter))]
    pub height_filter: Option<fringe_recon::filters::Filter>,
    /// Heights above the reference plane with rig.toml's [reference_plane] model (paper Fig. 4).
    #[arg(long)]
    pub reference_plane: bool,
    /// Minimum modulation B (grey levels) at every frequency for a valid pixel.
    #[arg(long, default_value_t = 5.0)]
    pub min_modulation: f32,
    /// Saturation level: pixels with any sample at or above it are invalid
    /// [default: full scale, 255 for 8-bit or 65535 for 16-bit input].
    #[arg(long)]
    pub saturation: Option<f32>,
    /// Minimum background A (grey levels) for a valid pixel (shadow test; 0 = off).
    #[arg(long, default_value_t = 0.0)]
    pub min_background: f32,
    /// Calibration to use instead of DIR/rig.toml.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Also write the intermediate/ maps (wrapped phases, beats, fringe order, background, ...)
    /// that `fringe report` shows.
    #[arg(long)]
    pub intermediates: bool,
    /// Do not write intermediate/ maps (the default; kept so existing scripts still run).
    #[arg(long, hide = true, conflicts_with = "intermediates")]
    pub no_intermediates: bool,
    /// Print the time of each stage (read, decode, unwrap, triangulate, write).
    #[arg(long, short = 'v')]
    pub verbose: bool,
    /// Do not triangulate even when a rig is available.
    #[arg(long)]
    pub no_triangulate: bool,
    /// Allow images.files entries outside the capture folder (absolute paths, `..`, links).
    #[arg(long)]
    pub allow_outside_files: bool,
}

impl Cmd {
    /// The library options these arguments ask for.
    pub fn options(&self) -> ReconstructOptions {
        let mut o = ReconstructOptions::default();
        o.min_modulation = self.min_modulation;
        o.saturation = self.saturation;
        o.min_background = self.min_background;
        o.intermediates = self.intermediates && !self.no_intermediates;
        o.triangulate = !self.no_triangulate;
        o.rig = self.rig.clone();
        o.allow_outside_files = self.allow_outside_files;
        o
    }

    /// The library request these arguments ask for.
    pub fn request(&self) -> Request {
        let mut r = Request::default();
        r.method = self.method;
        r.unwrap = self.unwrap;
        r.options = self.options();
        r.suite = self.suite_options();
        r
    }

    /// The suite's options these arguments ask for.
    pub fn suite_options(&self) -> SuiteOptions {
        let mut s = SuiteOptions::default();
        s.frame = self.frame;
        s.second_frame = self.second_frame.map(|k| (k, self.second_kind));
        s.ftp.window = self.window;
        s.ftp.center = self.window_center;
        s.ftp.radius = self.window_radius;
        s.noise_sigma = self.noise_sigma;
        s.min_confidence = self.min_confidence;
        s.max_wrong_rate = self.max_wrong_rate;
        s.gamma_correct = self.gamma_correct;
        s.phase_filter = self.filter;
        s.height_filter = self.height_filter;
        s.reference_plane = self.reference_plane;
        s
    }

    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let mut bar = Bar::new();
        let summary = plan::reconstruct(&self.dir, &self.out, self.request(), &mut bar)
            .map_err(with_flag)
            .with_context(|| format!("reconstructing {}", self.dir.display()))?;
        bar.finish();
        println!("{}: {summary}", self.out.display());
        if self.verbose {
            println!("{}", summary.timings);
        }
        Ok(())
    }
}

/// Parses `U,V` or `RX,RY` (two finite numbers).
fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("'{s}' must be two numbers A,B"))?;
    let p = |v: &str| v.trim().parse::<f32>().ok().filter(|x| x.is_finite());
    match (p(a), p(b)) {
        (Some(a), Some(b)) => Ok([a, b]),
        _ => Err(format!("'{s}' must be two numbers A,B")),
    }
}

/// The command-line flag of a request field.
fn flag(option: &str) -> String {
    format!("--{}", option.replace('_', "-"))
}

/// A refused request, with the flag that asked for it.
fn with_flag(e: ReconError) -> anyhow::Error {
    match &e {
        ReconError::Plan(p) => {
            let f = flag(p.option());
            anyhow::Error::new(e).context(format!("invalid {f}"))
        }
        ReconError::AllOrdersMasked { .. } => {
            let hint = format!(
                "fringe-order confidence ({}, {}, {})",
                flag("min_confidence"),
                flag("max_wrong_rate"),
                flag("noise_sigma")
            );
            anyhow::Error::new(e).context(hint)
        }
        ReconError::NoValidPixels(why) => anyhow::anyhow!("{}", why.describe(&flag)),
        _ => e.into(),
    }
}
