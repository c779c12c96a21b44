//! `reconstruction.json`, the manifest written last into an output folder: one type for the
//! writer ([`crate::pipeline::finish`]) and every reader (the report, the evaluator, scans).
//!
//! Reading is lenient: every field may be missing (an older or a hand-written manifest), and
//! fields this version does not know are kept in [`Manifest::extra`]. Writing emits the
//! fields that are set, in key order, pretty-printed; a decoder's own entries (`ftp`, `fused`,
//! `gamma`, `ripple`, `reference_plane`, `triangulation`, ...) go in `extra`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::io::safe_read::{self, InputError};

/// File name of the manifest in the output folder.
pub const MANIFEST_FILE: &str = "reconstruction.json";

/// The manifest of one reconstruction.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct Manifest {
    /// Writer (`fringe`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool: Option<String>,
    /// Writer version.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// Absolute path of the capture folder that was reconstructed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capture: Option<String>,
    /// The capture path's bytes, when it is not UTF-8 (JSON text is Unicode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capture_path_bytes: Option<Vec<u8>>,
    /// Phase method (`phase-shift`, `ftp`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Unwrapping method (`heterodyne`, `least-squares`, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unwrap: Option<String>,
    /// Map width, pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<usize>,
    /// Map height, pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<usize>,
    /// Fringe frequencies, in the capture's order.
    pub frequencies: Vec<u32>,
    /// Phase steps per frequency.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps: Option<u32>,
    /// Fringe orientation (`vertical`, `horizontal`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<String>,
    /// Frequency whose phase `phase.npy` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_frequency: Option<u32>,
    /// `absolute`, or `relative` for a spatially unwrapped phase (right up to a constant 2πk).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_reference: Option<String>,
    /// Fraction of valid pixels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valid_fraction: Option<f64>,
    /// The modulation threshold used, grey levels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_modulation: Option<f32>,
    /// Triangulated points (with a rig).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<usize>,
    /// Output files (relative to the folder), the manifest last.
    pub files: Vec<String>,
    /// Intermediate maps to show.
    pub panels: Vec<PanelEntry>,
    /// The FTP filter (only for the FTP method).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ftp: Option<FtpInfo>,
    /// Warnings of the reconstruction.
    pub warnings: Vec<String>,
    /// Seconds per stage of the reconstruction, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings: Option<BTreeMap<String, f64>>,
    /// Every other entry (decoder entries, and fields this version does not know).
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

/// One intermediate map listed in `panels`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct PanelEntry {
    /// `.npy` (float32 H×W; other numeric dtypes are converted) or `.png` file, relative to OUT.
    pub file: String,
    /// What the map is: `frame`, `wrapped_phase`, `beat_phase`, `fringe_order`, `confidence`,
    /// `unwrapped_phase`, `background`, `modulation`, `spectrum`, `error`, `height`, or any
    /// other name (shown generically).
    pub kind: String,
    /// Title; a default is derived from the kind when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// Equation of the paper, e.g. `eq. 10` (may be empty); a default is derived from the kind
    /// when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equation: Option<String>,
    /// Units of the values (optional; the kind's default otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
    /// A caption to show instead of the kind's default one (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub caption: Option<String>,
}

impl PanelEntry {
    /// An entry with a title and an equation (empty: none).
    pub fn new(file: &str, kind: &str, title: &str, equation: &str) -> Self {
        Self {
            file: file.into(),
            kind: kind.into(),
            title: Some(title.into()),
            equation: Some(equation.into()),
            units: None,
            caption: None,
        }
    }
}

/// The `ftp` table: the filter window used on the spectrum.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct FtpInfo {
    /// The window.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<FtpWindow>,
    /// The spectrum map (`log10` magnitude, fft-shifted), relative to OUT.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spectrum: Option<String>,
    /// Every other entry (frame, carrier, peak ratio, ...).
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

/// The FTP filter window: centre and semi-axes in bins of the fft-shifted spectrum, relative to
/// DC (`u` along x, `v` along y, signed): pixel `(W/2 + u, H/2 + v)` of the spectrum image.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct FtpWindow {
    /// `rectangular`, `hann` or `gaussian`.
    pub shape: String,
    /// Centre `(u, v)`.
    pub center: [f64; 2],
    /// Semi-axes `(rx, ry)`.
    pub radius: [f64; 2],
}

/// A manifest that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ManifestError {
    /// The folder has no manifest.
    #[error("{}: not found: is this an output folder of `fringe reconstruct`?", path.display())]
    NotFound {
        /// The manifest's path.
        path: PathBuf,
    },
    /// The file is refused or unreadable.
    #[error(transparent)]
    Input(InputError),
    /// The text is not a manifest.
    #[error("{}: {message}", path.display())]
    Malformed {
        /// The manifest's path.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
}

impl ManifestError {
    /// The manifest file the error is about.
    pub fn path(&self) -> Option<&Path> {
        match self {
            ManifestError::NotFound { path } | ManifestError::Malformed { path, .. } => Some(path),
            ManifestError::Input(_) => None,
        }
    }
}

impl Manifest {
    /// Parses manifest text; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ManifestError> {
        serde_json::from_str(text).map_err(|e| ManifestError::Malformed {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Reads `OUT/reconstruction.json`.
    pub fn load(out_dir: &Path) -> Result<Self, ManifestError> {
        let path = out_dir.join(MANIFEST_FILE);
        let text = safe_read::read_text(&path).map_err(|e| match e {
            InputError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
                ManifestError::NotFound { path: path.clone() }
            }
            e => ManifestError::Input(e),
        })?;
        Self::parse(&text, &path)
    }

    /// The manifest as pretty-printed JSON, keys in order.
    pub fn to_json(&self) -> Vec<u8> {
        // Through a `Value`, whose map keeps its keys sorted: the flattened entries and the
        // fields come out in one order.
        let v = serde_json::to_value(self).expect("a manifest is JSON");
        serde_json::to_vec_pretty(&v).expect("json serialises")
    }

    /// True for the FTP method.
    pub fn is_ftp(&self) -> bool {
        self.method.as_deref() == Some("ftp") || self.ftp.is_some()
    }

    /// True when the phase is relative (spatial unwrapping): from `phase_reference`, or for
    /// manifests without it from the unwrapping method's name.
    pub fn is_relative(&self) -> bool {
        match self.phase_reference.as_deref() {
            Some(r) => r == "relative",
            None => crate::pipeline::is_relative(self.unwrap.as_deref().unwrap_or("")),
        }
    }
}
