//! The capture folder: `capture.toml` plus image files.
//!
//! Every capture (from `fringe patterns`, `fringe simulate`, or a real camera) is a folder with
//! a `capture.toml` describing the displayed patterns and listing the image files, frequency-major
//! and step-minor. An optional `rig.toml` beside it carries the calibration ([`crate::rig::Rig`]).
//!
//! ```toml
//! [pattern]
//! width = 912              # projector pixels
//! height = 1140
//! orientation = "vertical" # phase varies along projector columns
//! steps = 4
//! frequencies = [73, 64, 56]
//! shift = 1                # +1: I_k = A + B cos(Phi + offset + 2*pi*k/N); -1: ... - 2*pi*k/N
//! offset = 0.0             # optional: phase origin of the displayed patterns, rad
//! [images]
//! files = ["f73_s0.png", "f73_s1.png"]   # frequency-major, step-minor; relative paths
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::graycode::GraySpec;
use crate::patterns::{MAX_SIDE, MAX_STEPS};

/// File name of the capture description inside a capture folder.
pub const CAPTURE_FILE: &str = "capture.toml";
/// File name of the optional calibration inside a capture folder.
pub const RIG_FILE: &str = "rig.toml";

/// Direction in which the phase varies on the projector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Orientation {
    /// Vertical fringes: phase varies along projector columns (x).
    #[default]
    Vertical,
    /// Horizontal fringes: phase varies along projector rows (y).
    Horizontal,
}

impl Orientation {
    /// Number of projector pixels along which the phase varies, for a `width × height` pattern.
    pub fn extent(self, width: u32, height: u32) -> u32 {
        match self {
            Orientation::Vertical => width,
            Orientation::Horizontal => height,
        }
    }
}

impl std::str::FromStr for Orientation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "vertical" => Ok(Orientation::Vertical),
            "horizontal" => Ok(Orientation::Horizontal),
            other => Err(format!("orientation must be 'vertical' or 'horizontal', not '{other}'")),
        }
    }
}

fn default_shift() -> i8 {
    1
}

/// The `[pattern]` table: what the projector displayed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatternSpec {
    /// Projector pattern width in pixels.
    pub width: u32,
    /// Projector pattern height in pixels.
    pub height: u32,
    /// Along which projector axis the phase varies.
    #[serde(default)]
    pub orientation: Orientation,
    /// Phase steps per frequency (N of the N-step method; 1 for a single FTP frame).
    pub steps: u32,
    /// Fringe periods across the pattern extent, one per frequency, in capture order.
    pub frequencies: Vec<u32>,
    /// Sign of the phase shift: `+1` gives `I_k = A + B cos(Phi + offset + 2*pi*k/N)`,
    /// `-1` gives `... - 2*pi*k/N`.
    #[serde(default = "default_shift")]
    pub shift: i8,
    /// Phase origin of the displayed patterns, in radians (added to every frequency's phase).
    #[serde(default)]
    pub offset: f64,
    /// Projector gamma that the patterns were pre-compensated for (1.0 = none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
}

/// The `[images]` table: the captured files, frequency-major, step-minor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImagesSpec {
    /// Image paths relative to the capture folder (they may go up with `..`); an absolute path
    /// is used as it is, so a capture description can point at images stored elsewhere.
    pub files: Vec<String>,
}

/// A whole `capture.toml`.
///
/// Unknown top-level tables are kept out of the format on purpose: tools may add their own
/// tables (e.g. `[source]`), which are ignored by readers that do not know them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaptureSpec {
    /// What was displayed.
    pub pattern: PatternSpec,
    /// The captured images.
    pub images: ImagesSpec,
    /// The Gray-code frames that number the fringe periods (`fringe patterns --gray`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gray: Option<GraySpec>,
}

/// What can be wrong with a capture folder.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a regular file, too large, or not UTF-8 (the message names the limit).
    #[error(transparent)]
    Input(#[from] crate::io::safe_read::InputError),
    /// The TOML is malformed or has wrong field types.
    #[error("{path}: malformed capture description: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A value is outside what the format allows.
    #[error("{}: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field and the limit.
        source: SpecError,
    },
}

/// A pattern description or file list outside what the format allows; every message names
/// the field and the limit.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// A pattern size of zero or beyond any projector ([`MAX_SIDE`]).
    #[error("pattern.width and pattern.height must be 1..={MAX_SIDE} (got {width}x{height})")]
    Size {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// No steps, or more than [`MAX_STEPS`].
    #[error("pattern.steps must be 1..={MAX_STEPS} (got {steps})")]
    Steps {
        /// The steps given.
        steps: u32,
    },
    /// No frequency.
    #[error("pattern.frequencies must list at least one frequency")]
    NoFrequencies,
    /// A zero frequency.
    #[error("pattern.frequencies must be positive (got 0)")]
    ZeroFrequency,
    /// A frequency with periods shorter than 2 projector pixels.
    #[error(
        "pattern.frequencies: {frequency} is beyond the Nyquist limit of {} periods across the \
         {extent}-pixel pattern extent (a period needs at least 2 projector pixels)",
        extent / 2
    )]
    Nyquist {
        /// The frequency.
        frequency: u32,
        /// Pixels along the phase axis.
        extent: u32,
    },
    /// A shift sign other than ±1.
    #[error("pattern.shift must be 1 or -1 (got {shift})")]
    Shift {
        /// The value given.
        shift: i8,
    },
    /// A non-finite offset.
    #[error("pattern.offset must be a finite number of radians")]
    Offset,
    /// The `[gray]` table cannot describe a Gray code.
    #[error(transparent)]
    Gray(#[from] crate::graycode::GrayTableError),
    /// A file listed twice.
    #[error(
        "images.files lists \"{file}\" twice (entries {first} and {second}); every frame is its \
         own file"
    )]
    Duplicate {
        /// The file.
        file: String,
        /// Its first entry (1-based).
        first: usize,
        /// Its second entry (1-based).
        second: usize,
    },
    /// The file list does not match the pattern set.
    #[error(
        "images.files lists {files} files but frequencies × steps = {frequencies} × {steps} = {}",
        frequencies * steps
    )]
    FileCount {
        /// Files listed.
        files: usize,
        /// Frequencies.
        frequencies: usize,
        /// Steps.
        steps: usize,
    },
}

impl PatternSpec {
    /// The DLP4500's native 912×1140 vertical fringes with the given frequencies and steps,
    /// shift +1, offset 0, no gamma pre-compensation: the defaults of `fringe patterns`.
    pub fn dlp4500(frequencies: &[u32], steps: u32) -> Self {
        Self {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps,
            frequencies: frequencies.to_vec(),
            shift: 1,
            offset: 0.0,
            gamma: None,
        }
    }

    /// Checks the values against the format; the error names the field and the limit.
    pub fn check(&self) -> Result<(), SpecError> {
        let side = 1..=MAX_SIDE;
        if !side.contains(&self.width) || !side.contains(&self.height) {
            return Err(SpecError::Size { width: self.width, height: self.height });
        }
        if !(1..=MAX_STEPS).contains(&self.steps) {
            return Err(SpecError::Steps { steps: self.steps });
        }
        if self.frequencies.is_empty() {
            return Err(SpecError::NoFrequencies);
        }
        if self.frequencies.contains(&0) {
            return Err(SpecError::ZeroFrequency);
        }
        let extent = self.extent();
        if let Some(&f) = self.frequencies.iter().find(|&&f| 2 * u64::from(f) > u64::from(extent)) {
            return Err(SpecError::Nyquist { frequency: f, extent });
        }
        if self.shift != 1 && self.shift != -1 {
            return Err(SpecError::Shift { shift: self.shift });
        }
        if !self.offset.is_finite() {
            return Err(SpecError::Offset);
        }
        Ok(())
    }

    /// Number of frames the pattern set has: `frequencies × steps`.
    pub fn frame_count(&self) -> usize {
        self.frequencies.len() * self.steps as usize
    }

    /// Pixels along which the phase varies (`width` for vertical fringes, else `height`).
    pub fn extent(&self) -> u32 {
        self.orientation.extent(self.width, self.height)
    }

    /// Phase shift of step `k`, in radians, including its sign.
    pub fn step_shift(&self, k: u32) -> f64 {
        f64::from(self.shift) * 2.0 * std::f64::consts::PI * f64::from(k) / f64::from(self.steps)
    }
}

impl CaptureSpec {
    /// Parses and checks a `capture.toml` text; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, CaptureError> {
        let spec: CaptureSpec = toml::from_str(text).map_err(|e| CaptureError::Malformed {
            path: path.to_owned(),
            message: crate::io::safe_read::toml_message(&e, text),
        })?;
        spec.check().map_err(|source| CaptureError::Invalid { path: path.to_owned(), source })?;
        Ok(spec)
    }

    /// Reads `DIR/capture.toml`.
    pub fn load(dir: &Path) -> Result<Self, CaptureError> {
        let path = dir.join(CAPTURE_FILE);
        let text = crate::io::safe_read::read_text(&path).map_err(CaptureError::Input)?;
        Self::parse(&text, &path)
    }

    /// Checks the pattern values and that the file list matches `frequencies × steps`.
    pub fn check(&self) -> Result<(), SpecError> {
        self.pattern.check()?;
        let want = self.pattern.frame_count();
        if self.images.files.len() != want {
            return Err(SpecError::FileCount {
                files: self.images.files.len(),
                frequencies: self.pattern.frequencies.len(),
                steps: self.pattern.steps as usize,
            });
        }
        for (i, f) in self.images.files.iter().enumerate() {
            if let Some(j) = self.images.files[..i].iter().position(|g| g == f) {
                return Err(SpecError::Duplicate { file: f.clone(), first: j + 1, second: i + 1 });
            }
        }
        if let Some(g) = &self.gray {
            g.check()?;
        }
        Ok(())
    }

    /// The TOML text of this description.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("capture spec always serialises")
    }

    /// Index into `images.files` of frequency index `fi`, step `k`.
    pub fn frame_index(&self, fi: usize, k: usize) -> usize {
        fi * self.pattern.steps as usize + k
    }

    /// The conventional file name of frequency `f`, step `k`: `f{f}_s{k}.png`.
    pub fn default_file_name(f: u32, k: u32) -> String {
        format!("f{f}_s{k}.png")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = r#"
[pattern]
width = 912
height = 1140
orientation = "vertical"
steps = 2
frequencies = [73, 64]
shift = 1
offset = 0.0
[images]
files = ["a.png", "b.png", "c.png", "d.png"]
"#;

    #[test]
    fn parses_example_and_round_trips() {
        let spec = CaptureSpec::parse(EXAMPLE, Path::new("capture.toml")).unwrap();
        assert_eq!(spec.pattern.frequencies, vec![73, 64]);
        assert_eq!(spec.frame_index(1, 1), 3);
        let again = CaptureSpec::parse(&spec.to_toml(), Path::new("x")).unwrap();
        assert_eq!(spec, again);
    }

    #[test]
    fn frame_count_mismatch_names_the_numbers() {
        let bad = EXAMPLE.replace(r#", "d.png""#, "");
        let err = CaptureSpec::parse(&bad, Path::new("cap/capture.toml")).unwrap_err().to_string();
        assert!(err.contains("cap/capture.toml"), "{err}");
        assert!(err.contains("3 files") && err.contains("= 4"), "{err}");
    }

    #[test]
    fn malformed_toml_is_an_error_naming_the_file() {
        let err = CaptureSpec::parse("[pattern\nwidth=", Path::new("c.toml")).unwrap_err();
        assert!(err.to_string().starts_with("c.toml: malformed"), "{err}");
    }
}
