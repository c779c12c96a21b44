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

use std::path::PathBuf;

#[cfg(feature = "clap")]
pub mod args;
pub mod calib;
pub mod capture;
pub mod eval;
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
    /// A parameter is out of range; the message names it and the limit.
    #[error("{0}")]
    Invalid(String),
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
