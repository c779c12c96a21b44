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
use fringe_recon::Orientation;
use fringe_recon::graycode::GraySpec;
use fringe_recon::patterns::PatternSet;

/// The pattern-set flags shared by `fringe patterns` and `fringe simulate`.
#[derive(Debug, Clone, clap::Args)]
pub struct PatternArgs {
    /// Fringe periods across the pattern width (vertical) or height (horizontal), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "73,64,56")]
    pub frequencies: Vec<u32>,
    /// Phase steps per frequency (N).
    #[arg(long, default_value_t = 4)]
    pub steps: u32,
    /// `vertical` (phase along columns) or `horizontal` (phase along rows).
    #[arg(long, default_value = "vertical")]
    pub orientation: Orientation,
    /// Sign of the phase shift: 1 gives +2πk/N, -1 gives −2πk/N.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    pub shift: i8,
    /// Phase origin of the patterns, rad.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub offset: f64,
    /// Bits per displayed level, 1–8 (1 is ordered-dithered with an 8×8 Bayer matrix).
    #[arg(long, default_value_t = 8)]
    pub bit_depth: u8,
    /// Also a Gray code numbering the fringes (gray_b{b}.png + gray_b{b}_inv.png, MSB first, and
    /// a [gray] table in capture.toml), for `fringe reconstruct --unwrap gray`.
    #[arg(long)]
    pub gray: bool,
    /// The frequency the Gray code numbers, one of --frequencies (default: the highest).
    #[arg(long, requires = "gray")]
    pub gray_frequency: Option<u32>,
}

impl PatternArgs {
    /// The pattern set of a `width × height` projector with gamma pre-compensation `gamma`.
    pub fn set(&self, width: u32, height: u32, gamma: Option<f64>) -> PatternSet {
        PatternSet {
            width,
            height,
            orientation: self.orientation,
            steps: self.steps,
            frequencies: self.frequencies.clone(),
            shift: self.shift,
            offset: self.offset,
            gamma,
            bit_depth: self.bit_depth,
        }
    }

    /// The Gray code these flags ask for with pattern set `set` (`None` without `--gray`).
    pub fn gray_spec(&self, set: &PatternSet) -> anyhow::Result<Option<GraySpec>> {
        if !self.gray {
            return Ok(None);
        }
        if let Some(f) = self.gray_frequency
            && !set.frequencies.contains(&f)
        {
            anyhow::bail!(
                "--gray-frequency {f} is not one of the frequencies {}",
                join(&set.frequencies)
            );
        }
        Ok(Some(set.gray_spec(self.gray_frequency)?))
    }
}

/// `73,64,56`.
fn join(values: &[u32]) -> String {
    values.iter().map(u32::to_string).collect::<Vec<_>>().join(",")
}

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

/// `, 16 Gray-code patterns (8 bits numbering the 146 half periods of frequency 73)`.
pub fn gray_summary(g: &GraySpec) -> String {
    format!(
        ", {} Gray-code patterns ({} bits numbering the {} half periods of frequency {})",
        g.files.len(),
        g.bits,
        2 * g.frequency,
        g.frequency
    )
}

/// `vertical` or `horizontal`.
pub fn orientation_name(o: Orientation) -> &'static str {
    match o {
        Orientation::Vertical => "vertical",
        Orientation::Horizontal => "horizontal",
    }
}
