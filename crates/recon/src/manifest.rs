//! `reconstruction.json`, the manifest written last into an output folder: one type for the
//! writer ([`crate::pipeline::finish`]) and every reader (the report, the evaluator, scans).
//!
//! Reading is lenient: every field may be missing (an older or a hand-written manifest), and
//! fields this version does not know are kept in [`Manifest::extra`]. Writing emits the
//! fields that are set, in key order, pretty-printed. A decoder's own entries (`ftp`,
//! `spatial`, `fused`, `gamma`, `ripple`, `reference_plane`, `triangulation`) are typed
//! tables of [`Entries`], which the decoder fills and the manifest carries as they are.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::io::safe_read::{self, InputError};
use crate::pipeline::StageTimes;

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
    /// Warnings of the reconstruction.
    pub warnings: Vec<String>,
    /// Seconds per stage of the reconstruction, when measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage_seconds: Option<StageTimes>,
    /// The decoder's own tables (top-level keys of the file).
    #[serde(flatten)]
    pub entries: Entries,
    /// Every entry this version does not know.
    #[serde(flatten)]
    pub extra: BTreeMap<String, Value>,
}

/// The decoder's own tables, each present when its step ran.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct Entries {
    /// The FTP filter (the FTP method).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ftp: Option<FtpInfo>,
    /// The wrapped phase a spatial method unwrapped (phase shifting with spatial unwrapping).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spatial: Option<SpatialInfo>,
    /// The fused decoder's noise model and confidence test.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fused: Option<FusedInfo>,
    /// The gamma estimated from the frames (`gamma_correct`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<GammaInfo>,
    /// The residual N·Φ ripple of the phase.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ripple: Option<RippleInfo>,
    /// Heights above a reference plane (`reference_plane`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_plane: Option<ReferencePlaneInfo>,
    /// The rig's depth sensitivity across the fringes (with a rig).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub triangulation: Option<TriangulationInfo>,
}

/// Writes `None` fields as nothing (every field of a table below is optional on reading).
macro_rules! optional_table {
    ($(#[$doc:meta])* $name:ident { $($(#[$fdoc:meta])* $field:ident: $ty:ty,)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(default)]
        #[non_exhaustive]
        pub struct $name {
            $($(#[$fdoc])* #[serde(skip_serializing_if = "Option::is_none")] pub $field: Option<$ty>,)*
            /// Entries this version does not know.
            #[serde(flatten)]
            pub extra: BTreeMap<String, Value>,
        }
    };
}

optional_table! {
    /// The `spatial` table.
    SpatialInfo {
        /// Frequency whose wrapped phase was unwrapped.
        frequency: u32,
        /// The spatial method's name.
        spatial_unwrap: String,
        /// Phase steps.
        steps: u32,
    }
}

optional_table! {
    /// The `fused` table: the noise model and the fringe-order confidence test.
    FusedInfo {
        /// Camera noise σ, grey levels.
        noise_sigma: f32,
        /// Phase-noise scale, cycles × grey levels.
        kappa: f32,
        /// Pixels masked by the test.
        flagged: usize,
        /// The smallest confidence kept, nats (absent: nothing was flagged).
        min_confidence: f32,
        /// The expected wrong-order share asked for among the pixels kept.
        max_wrong_rate: f64,
        /// Share of the valid pixels masked by the test.
        flagged_share: f64,
        /// Expected wrong-order share without the test.
        expected_wrong_share: f64,
        /// Expected wrong-order share among the pixels kept.
        expected_wrong_share_kept: f64,
        /// Smallest distance between two lattice points of the frequency set, cycles.
        min_lattice_distance_cycles: f64,
    }
}

optional_table! {
    /// The `gamma` table.
    GammaInfo {
        /// Estimated projector-camera gamma.
        estimated: f64,
        /// Ratio of the second to the first harmonic of the frames.
        harmonic_ratio_c2_c1: f64,
    }
}

optional_table! {
    /// The `ripple` table.
    RippleInfo {
        /// Amplitude of the N·Φ component of the phase, radians.
        amplitude_rad: f32,
        /// Whether the phase was gamma corrected.
        gamma_corrected: bool,
        /// What the amplitude measures.
        definition: String,
    }
}

optional_table! {
    /// The `reference_plane` table.
    ReferencePlaneInfo {
        /// Distance of the plane from the camera-projector baseline, mm.
        distance_mm: f64,
        /// Camera-projector baseline, mm.
        baseline_mm: f64,
        /// Fringe pitch on the plane, mm.
        pitch_mm: f64,
        /// Where the plane's phase came from.
        reference_phase: String,
        /// Whole periods added to align a relative phase with the plane.
        aligned_periods: f32,
        /// The height formula.
        formula: String,
    }
}

optional_table! {
    /// The `triangulation` table.
    TriangulationInfo {
        /// Median depth change per milliradian of projector angle across the fringes, mm.
        depth_mm_per_mrad: f64,
        /// The same for fringes of the other orientation, mm.
        other_orientation_depth_mm_per_mrad: f64,
        /// What the figures measure.
        definition: String,
    }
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

optional_table! {
    /// The `ftp` table: the filter window used on the spectrum.
    FtpInfo {
        /// The window.
        window: FtpWindow,
        /// The spectrum map (`log10` magnitude, fft-shifted), relative to OUT.
        spectrum: String,
        /// Index of the frame transformed.
        frame: usize,
        /// Its fringe frequency.
        frequency: u32,
        /// The carrier found, cycles per pixel `(x, y)`.
        carrier_cycles_per_pixel: [f32; 2],
        /// Ratio of the lobe's peak power to the median power of its half-plane.
        peak_ratio: f32,
        /// The DC pixel `(x, y)` of the spectrum map.
        spectrum_dc: [usize; 2],
        /// True when the frames were transposed (horizontal fringes).
        transposed: bool,
        /// The spatial method that unwrapped the phase.
        spatial_unwrap: String,
    }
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
    pub center: [f32; 2],
    /// Semi-axes `(rx, ry)`.
    pub radius: [f32; 2],
}

impl FtpWindow {
    /// A window of `shape` (`rectangular`, `hann`, `gaussian`) at `center` with `radius`.
    pub fn new(shape: &str, center: [f32; 2], radius: [f32; 2]) -> Self {
        Self { shape: shape.into(), center, radius }
    }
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
        self.method.as_deref() == Some("ftp") || self.entries.ftp.is_some()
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A manifest as a file of the format: the decoder tables at the top level, unknown
    /// entries kept, each typed field read back from the text.
    #[test]
    fn decoder_tables_are_top_level_keys_and_read_back_typed() {
        let text = r#"{"method":"phase-shift","unwrap":"fused","frequencies":[73,64,56],
          "fused":{"noise_sigma":2.0,"flagged":17,"min_confidence":null,"max_wrong_rate":0.0001,
                   "future_field":true},
          "ripple":{"amplitude_rad":0.004,"gamma_corrected":false},
          "stage_seconds":{"read":0.5,"decode":0.25,"unwrap":null,"triangulate":0.0,"write":0.125},
          "something_new":{"x":1}}"#;
        let m = Manifest::parse(text, Path::new("m.json")).unwrap();
        let f = m.entries.fused.as_ref().unwrap();
        assert_eq!((f.noise_sigma, f.flagged, f.min_confidence), (Some(2.0), Some(17), None));
        assert_eq!(f.max_wrong_rate, Some(1e-4));
        assert_eq!(f.extra["future_field"], true);
        assert_eq!(m.entries.ripple.as_ref().unwrap().amplitude_rad, Some(0.004));
        let t = m.stage_seconds.unwrap();
        assert_eq!((t.read, t.decode, t.unwrap, t.write), (0.5, 0.25, None, 0.125));
        assert!(m.entries.ftp.is_none() && m.entries.gamma.is_none());
        assert_eq!(m.extra.keys().collect::<Vec<_>>(), ["something_new"]);

        let back: Value = serde_json::from_slice(&m.to_json()).unwrap();
        let keys: Vec<&str> = back.as_object().unwrap().keys().map(String::as_str).collect();
        for k in ["fused", "ripple", "stage_seconds", "something_new"] {
            assert!(keys.contains(&k), "{k} missing from {keys:?}");
        }
        assert!(!keys.contains(&"ftp") && !keys.contains(&"entries"), "{keys:?}");
        assert_eq!(back["fused"]["flagged"], 17);
        assert_eq!(back["fused"]["future_field"], true);
        assert_eq!(Manifest::parse(&back.to_string(), Path::new("m.json")).unwrap(), m);
    }
}
