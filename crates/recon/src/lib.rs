//! `fringe-recon`: fringe-projection reconstruction.
//!
//! Phase shifting, Fourier transform profilometry, temporal and spatial unwrapping,
//! calibration models, triangulation and point clouds. Depends on no hardware crate.
//!
//! # Phase convention
//! The absolute phase of frequency `f` at projector column `x` (vertical fringes; rows for
//! horizontal fringes) is `Phi = 2*pi*f*x/W`, `W` the pattern width (height). So
//! `Phi / (2*pi*f) * W` is the projector column. Captured frame `k` of `N` obeys
//! `I_k = A + B*cos(Phi + offset + shift*2*pi*k/N)` (see [`capture::PatternSpec`]).

pub mod capture;
pub mod grid;
pub mod io;
pub mod rig;

pub use capture::{CaptureSpec, Orientation, PatternSpec};
pub use grid::Grid;
pub use rig::{CameraModel, Pose, ProjectorModel, Rig};
