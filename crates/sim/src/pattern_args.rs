//! The pattern-set flags (of [`fringe_recon::patterns`]) shared by `fringe patterns`, `fringe simulate`, `fringe capture` and
//! `fringe scan` (a clap flag group, feature `clap`), and the one-line summaries those commands
//! print. Errors name the flags because this group defines them.

use fringe_recon::Orientation;
use fringe_recon::graycode::GraySpec;
use fringe_recon::patterns::{PatternError, PatternSet};

/// What is wrong with the pattern flags.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PatternArgsError {
    /// `--gray-frequency` names a frequency the set does not have.
    #[error("--gray-frequency {frequency} is not one of the frequencies {frequencies}")]
    GrayFrequency {
        /// The frequency asked for.
        frequency: u32,
        /// The set's frequencies, comma separated.
        frequencies: String,
    },
    /// The set refuses the Gray code.
    #[error(transparent)]
    Pattern(#[from] PatternError),
}

/// The pattern-set flags shared by `fringe patterns` and `fringe simulate`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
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
    pub fn gray_spec(&self, set: &PatternSet) -> Result<Option<GraySpec>, PatternArgsError> {
        if !self.gray {
            return Ok(None);
        }
        if let Some(f) = self.gray_frequency
            && !set.frequencies.contains(&f)
        {
            return Err(PatternArgsError::GrayFrequency {
                frequency: f,
                frequencies: join(&set.frequencies),
            });
        }
        Ok(Some(set.gray_spec(self.gray_frequency)?))
    }
}

/// `73,64,56`.
fn join(values: &[u32]) -> String {
    values.iter().map(u32::to_string).collect::<Vec<_>>().join(",")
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
