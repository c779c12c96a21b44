//! `fringe-sim`: the virtual rig. Ray-cast scenes rendered through a pinhole camera and a
//! pinhole projector, with known ground truth.
//!
//! ```text
//!  Scene (plane + sphere / steps / bust relief)         camera frame, mm, camera looks along +z
//!    ▲ camera ray per pixel centre (Intrinsics::ray, distortion removed)
//!    │ hit P ──► projector coordinate (Intrinsics::project of R·P + T) ──► displayed pattern
//!    │           shadow test: segment P → projector centre unobstructed, facing the projector
//!    ▼
//!  I = gain·ρ·(ambient + cosθ·(d_ref/d)²·drive^γ) → blur → shot + read noise → 8-bit
//! ```
//!
//! * [`scene`]: shapes, albedo and the built-in scenes;
//! * [`setup`]: the default DLP4500 + camera rig;
//! * [`render`]: the [`Simulator`] (geometry traced once, frames on demand, seeded noise);
//! * [`calib`]: simulated calibration folders (a checkerboard in N poses);
//! * [`capture`]: writing a capture folder with `truth/` and `rig.toml`;
//! * [`eval`]: error of a reconstruction against the truth.

#![forbid(unsafe_code)]

use std::path::PathBuf;

#[cfg(feature = "clap")]
pub mod args;
pub mod calib;
pub mod capture;
pub mod demo;
pub mod eval;
pub mod guided;
#[cfg(feature = "clap")]
pub mod pattern_args;
pub mod render;
pub mod rig;
pub mod scene;
pub mod setup;

pub use capture::{TruthInfo, Written};
pub use render::{Sampling, SimOptions, Simulator, Truth};
pub use scene::{Scene, SceneKind};

/// What can go wrong simulating.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// An option is outside its range.
    #[error("{option} must be {limit} (got {value})")]
    OutOfRange {
        /// The option, in the words of the messages (`"noise"`, `"poses"`, …).
        option: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, with its unit.
        limit: &'static str,
    },
    /// The calibration board's inner-corner counts are out of range.
    #[error("board must have {min}..={max} inner corners per side (got {cols}x{rows})")]
    BoardCorners {
        /// Inner corners per row.
        cols: u32,
        /// Inner corners per column.
        rows: u32,
        /// Fewest per side.
        min: u32,
        /// Most per side.
        max: u32,
    },
    /// The pattern set (or its Gray code) cannot be displayed.
    #[error(transparent)]
    Patterns(#[from] fringe_recon::patterns::PatternError),
    /// The output folder is refused (another folder, not writable) or could not be put in
    /// place.
    #[error(transparent)]
    Output(#[from] fringe_recon::io::out_dir::OutputError),
    /// A file is refused (not a regular file, too large) or unreadable.
    #[error(transparent)]
    Input(#[from] fringe_recon::io::safe_read::InputError),
    /// The camera, projector or pose model is invalid.
    #[error(transparent)]
    RigModel(#[from] fringe_recon::rig::ModelError),
    /// The pattern size differs from the projector's.
    #[error(
        "pattern size {}x{} does not match the projector's {}x{}",
        patterns.0, patterns.1, projector.0, projector.1
    )]
    PatternSize {
        /// Pattern width and height.
        patterns: (u32, u32),
        /// Projector width and height.
        projector: (u32, u32),
    },
    /// The camera image is larger than the simulator renders.
    #[error(
        "camera {width}x{height} is too large: at most {max_side} per side and {} Mpixel",
        max_pixels >> 20
    )]
    CameraTooLarge {
        /// Camera width.
        width: u32,
        /// Camera height.
        height: u32,
        /// Largest side.
        max_side: u32,
        /// Most pixels.
        max_pixels: u64,
    },
    /// An image could not be encoded.
    #[error("{}: cannot encode PNG: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
    /// A TOML file does not parse.
    #[error("{}: {source}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: toml::de::Error,
    },
    /// The output path exists and is not a folder.
    #[error("{}: exists and is not a folder", path.display())]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// A `.npy` map could not be read.
    #[error("{}: {source}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: fringe_recon::io::npy::NpyError,
    },
    /// The truth maps of a capture differ in shape.
    #[error(
        "{}: truth maps have different shapes {depth:?}, {projector_x:?}, {modulation:?}",
        dir.display()
    )]
    TruthShapes {
        /// The truth folder.
        dir: PathBuf,
        /// Shape of `depth.npy`.
        depth: Vec<usize>,
        /// Shape of `projector_x.npy`.
        projector_x: Vec<usize>,
        /// Shape of `modulation.npy`.
        modulation: Vec<usize>,
    },
    /// A file lacks a field the evaluation needs.
    #[error("{}: no {field}", path.display())]
    MissingField {
        /// The file.
        path: PathBuf,
        /// The field.
        field: &'static str,
    },
    /// A reconstructed map has another size than the truth.
    #[error("{}: {pixels} pixels but the truth has {width}x{height}", path.display())]
    MapSize {
        /// The map file.
        path: PathBuf,
        /// Its pixels.
        pixels: usize,
        /// Truth width.
        width: usize,
        /// Truth height.
        height: usize,
    },
    /// The reconstruction's manifest could not be read.
    #[error(transparent)]
    Manifest(#[from] fringe_recon::manifest::ManifestError),
    /// The capture's description could not be read.
    #[error(transparent)]
    Capture(#[from] fringe_recon::capture::CaptureError),
    /// The phase-error picture could not be drawn.
    #[error("{}: {source}", path.display())]
    Picture {
        /// The file.
        path: PathBuf,
        /// The drawing error.
        source: fringe_viz::VizError,
    },
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// A simulator for built-in scene `kind` on the default rig with a `width × height` camera.
pub fn builtin(
    kind: SceneKind,
    width: u32,
    height: u32,
    patterns: fringe_recon::patterns::PatternSet,
    options: SimOptions,
) -> Result<Simulator, SimError> {
    let scene = Scene::builtin(kind, setup::REFERENCE_DISTANCE_MM);
    Simulator::new(scene, setup::default_rig(width, height), patterns, options)
}
