//! `reconstruction.json`, the manifest `fringe reconstruct` writes last into its OUT folder.
//!
//! Reading is lenient: every field is optional (a missing field is shown as unknown) and
//! fields we do not know are kept in [`Manifest::extra`] and listed in the report, so a newer
//! writer never breaks an older report.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_json::Value;

use crate::ReportError;

/// File name of the manifest inside an OUT folder (defined where the manifest is written).
pub use fringe_recon::pipeline::MANIFEST_FILE;

/// The manifest of one reconstruction.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Manifest {
    /// Writer (`fringe`).
    pub tool: Option<String>,
    /// Writer version.
    pub version: Option<String>,
    /// Absolute path of the capture folder that was reconstructed.
    pub capture: Option<String>,
    /// Phase method (`phase-shift`, `ftp`, ...).
    pub method: Option<String>,
    /// Unwrapping method (`heterodyne`, `least-squares`, ...).
    pub unwrap: Option<String>,
    /// Map width, pixels.
    pub width: Option<usize>,
    /// Map height, pixels.
    pub height: Option<usize>,
    /// Fringe frequencies, in the capture's order.
    pub frequencies: Vec<f64>,
    /// Phase steps per frequency.
    pub steps: Option<u32>,
    /// Fraction of valid pixels.
    pub valid_fraction: Option<f64>,
    /// Output files (relative to OUT).
    pub files: Vec<String>,
    /// Errors against the simulator's ground truth (only for simulated captures).
    pub truth: Option<BTreeMap<String, Value>>,
    /// Intermediate maps to show.
    pub panels: Vec<PanelEntry>,
    /// The FTP filter (only for `--method ftp`).
    pub ftp: Option<FtpInfo>,
    /// Warnings of the reconstruction.
    pub warnings: Vec<String>,
    /// Fields this reader does not know.
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

/// One intermediate map listed in `panels`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct PanelEntry {
    /// `.npy` (float32 H×W; other numeric dtypes are converted) or `.png` file, relative to OUT.
    pub file: String,
    /// What the map is: `frame`, `wrapped_phase`, `beat_phase`, `fringe_order`, `confidence`,
    /// `unwrapped_phase`, `background`, `modulation`, `spectrum`, `error`, `height`, or any
    /// other name (shown generically).
    pub kind: String,
    /// Title; a default is derived from the kind when absent.
    pub title: Option<String>,
    /// Equation of the paper, e.g. `eq. 10`; a default is derived from the kind when absent.
    pub equation: Option<String>,
    /// Units of the values (optional; the kind's default otherwise).
    pub units: Option<String>,
    /// A caption to show instead of the kind's default one (optional).
    pub caption: Option<String>,
}

/// The `ftp` table: the filter window used on the spectrum.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct FtpInfo {
    /// The window.
    pub window: Option<FtpWindow>,
    /// The spectrum map (`log10` magnitude, fft-shifted), relative to OUT.
    pub spectrum: Option<String>,
    /// Fields this reader does not know.
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

/// The FTP filter window: centre and semi-axes in bins of the fft-shifted spectrum, relative to
/// DC (`u` along x, `v` along y, signed): pixel `(W/2 + u, H/2 + v)` of the spectrum image.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct FtpWindow {
    /// `rectangular`, `hann` or `gaussian`.
    pub shape: String,
    /// Centre `(u, v)`.
    pub center: [f64; 2],
    /// Semi-axes `(rx, ry)`.
    pub radius: [f64; 2],
}

impl Manifest {
    /// Parses manifest text; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ReportError> {
        serde_json::from_str(text)
            .map_err(|e| ReportError::Manifest { path: path.to_path_buf(), message: e.to_string() })
    }

    /// Reads `OUT/reconstruction.json`.
    pub fn load(out_dir: &Path) -> Result<Self, ReportError> {
        let path = out_dir.join(MANIFEST_FILE);
        let text = fringe_recon::io::safe_read::read_text(&path).map_err(|e| {
            use fringe_recon::io::safe_read::InputError;
            ReportError::Manifest {
                path: path.clone(),
                message: match &e {
                    InputError::Io { source, .. }
                        if source.kind() == std::io::ErrorKind::NotFound =>
                    {
                        "not found: is this the OUT folder of `fringe reconstruct`?".into()
                    }
                    _ => e
                        .to_string()
                        .trim_start_matches(&format!("{}: ", path.display()))
                        .to_owned(),
                },
            }
        })?;
        Self::parse(&text, &path)
    }

    /// True for the FTP method.
    pub fn is_ftp(&self) -> bool {
        self.method.as_deref() == Some("ftp") || self.ftp.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_contract_example_and_keeps_unknown_fields() {
        let text = r#"{"tool":"fringe","version":"0.1.0","capture":"/abs/cap","method":"phase-shift",
          "unwrap":"heterodyne","width":1280,"height":1024,"frequencies":[73,64,56],"steps":4,
          "valid_fraction":0.93,"files":["phase.npy","modulation.npy"],
          "truth":{"rms_phase_error_rad":0.0061,"wrong_order_fraction":0.0},
          "panels":[{"file":"intermediate/wrapped_f73.npy","kind":"wrapped_phase","title":"Wrapped phase, f = 73","equation":"eq. 10"}],
          "ftp":{"window":{"shape":"hann","center":[40.5,-1.0],"radius":[20,18]},"spectrum":"intermediate/spectrum.npy"},
          "warnings":["12.5% of pixels below modulation threshold 5.0"],
          "gamma":{"estimated":2.2}}"#;
        let m = Manifest::parse(text, Path::new("x.json")).unwrap();
        assert_eq!(m.width, Some(1280));
        assert_eq!(m.frequencies, [73.0, 64.0, 56.0]);
        assert_eq!(m.panels[0].kind, "wrapped_phase");
        assert_eq!(m.panels[0].equation.as_deref(), Some("eq. 10"));
        let w = m.ftp.as_ref().unwrap().window.as_ref().unwrap();
        assert_eq!((w.shape.as_str(), w.center, w.radius), ("hann", [40.5, -1.0], [20.0, 18.0]));
        assert!(m.is_ftp());
        assert!(m.extra.contains_key("gamma"));
        assert_eq!(m.truth.unwrap()["rms_phase_error_rad"], 0.0061);
    }

    #[test]
    fn bad_json_names_the_file() {
        let e = Manifest::parse("{", Path::new("/o/reconstruction.json")).unwrap_err();
        assert!(e.to_string().contains("/o/reconstruction.json"), "{e}");
        let e = Manifest::load(Path::new("/nonexistent-dir")).unwrap_err();
        assert!(e.to_string().contains("not found"), "{e}");
    }
}
