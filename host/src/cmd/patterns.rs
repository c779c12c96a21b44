//! `fringe patterns`: write phase-shifted fringe patterns (8-bit PNGs) and their `capture.toml`.
//!
//! Frame `k` of frequency `f`, at pixel centre index `x` along the phase axis (columns for
//! vertical fringes, `W` = width; rows for horizontal ones, `W` = height):
//! `round(255·(0.5 + 0.5·cos(2π f x/W + offset + shift·2πk/N)))`, optionally gamma
//! pre-compensated and quantised to fewer bits (see `fringe_recon::patterns`).
//!
//! With `--gray`, also the Gray code numbering the half periods of one frequency (the highest,
//! or `--gray-frequency F`): `gray_b{b}.png` and `gray_b{b}_inv.png`, MSB first, 0/255, and a
//! `[gray]` table in `capture.toml` (see `fringe_recon::graycode`), for `--unwrap gray`.

use std::path::PathBuf;

use anyhow::Context;
use fringe_sim::pattern_args::{PatternArgs, gray_summary, orientation_name};

/// Arguments of `fringe patterns`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Pattern width, pixels (DLP4500: 912 diamond columns).
    #[arg(long, default_value_t = 912)]
    pub width: u32,
    /// Pattern height, pixels (DLP4500: 1140 rows).
    #[arg(long, default_value_t = 1140)]
    pub height: u32,
    /// Pre-compensate a projector gamma G: value' = 255·(value/255)^(1/G).
    #[arg(long, allow_hyphen_values = true)]
    pub gamma: Option<f64>,
    #[command(flatten)]
    pub pattern: PatternArgs,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let set = self.pattern.set(self.width, self.height, self.gamma);
        set.check()?;
        let gray = self.pattern.gray_spec(&set)?;
        let spec = set
            .write_with_gray(&self.out, gray.as_ref())
            .with_context(|| format!("writing patterns to {}", self.out.display()))?;
        println!(
            "wrote {} patterns ({}x{}, {} fringes, frequencies {:?}, {} steps, {}-bit){} and capture.toml to {}",
            spec.images.files.len(),
            set.width,
            set.height,
            orientation_name(set.orientation),
            set.frequencies,
            set.steps,
            set.bit_depth,
            gray.as_ref().map(gray_summary).unwrap_or_default(),
            self.out.display()
        );
        Ok(())
    }
}
