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

// The only unsafe operation is the call of a `#[target_feature]` kernel ([`simd`]).
#![deny(unsafe_code)]

pub mod capture;
pub mod dct;
pub mod decode;
pub mod error;
pub mod fastmath;
pub mod filters;
pub mod floor;
pub mod frames;
pub mod ftp;
pub mod fused;
pub mod gamma;
pub mod graycode;
pub mod grid;
pub mod io;
pub mod manifest;
mod methods;
pub mod number_theory;
pub mod patterns;
pub mod pipeline;
pub mod plan;
pub mod refplane;
pub mod rig;
pub mod simd;
pub mod spatial;
pub mod triangulate;
pub mod unwrap;
pub mod unwrapping;
pub mod validity;

pub use capture::{CaptureSpec, Orientation, PatternSpec};
pub use error::ReconError;
pub use grid::Grid;
pub use rig::{CameraModel, Pose, ProjectorModel, Rig};
