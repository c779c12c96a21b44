//! `fringe-merge`: turn the views of a turntable scan into one model.
//!
//! ```text
//!  view θ (camera frame) ──► Axis::to_reference(θ) ──► ICP refine (point-to-plane, k-d tree)
//!        ──► fuse (voxel grid, quality-weighted, sides kept apart by normal) ──► merged.ply
//!  sphere target at several θ ──► fit_sphere per view ──► calibrate_axis (plane + circle fit)
//! ```
//!
//! * [`cloud`]: a view's points, normals and quality; normal estimation; PLY in and out;
//! * [`axis`]: the turntable axis, its calibration from sphere centres;
//! * [`calibrate`]: the sphere found in cluttered views, the axis stored in `rig.toml`;
//! * [`icp`]: point-to-plane ICP;
//! * [`fuse`]: weighted fusion of overlapping views;
//! * [`scan`]: the multi-angle scan (rotate, settle, capture, keep each angle's folder,
//!   resume, merge), over any capture-and-reconstruct step.
//!
//! The merged model is a point cloud with normals (a mesh — Poisson or ball pivoting — is a
//! later step over it).

#![forbid(unsafe_code)]

use std::path::PathBuf;

pub mod axis;
pub mod calibrate;
pub mod cloud;
pub mod fuse;
pub mod icp;
pub mod scan;

pub use axis::{Axis, AxisFit, calibrate_axis, fit_sphere};
pub use calibrate::{calibrate_from_views, find_sphere, read_scan, store_axis};
pub use cloud::View;
pub use fuse::{FuseOptions, fuse};
pub use icp::{IcpOptions, icp_point_to_plane};
pub use scan::{AnglePlan, MergeOptions, ScanSummary, merge_views, run_multi_angle};

/// Data a geometric fit cannot use, with the counts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// Fewer points than a sphere needs.
    #[error("a sphere needs at least 4 points, got {points}")]
    TooFewPoints {
        /// Points given.
        points: usize,
    },
    /// All points on one plane.
    #[error("sphere points are coplanar")]
    Coplanar,
    /// No sphere of the asked radius among the points.
    #[error("no sphere of that radius found")]
    NoSphere,
    /// The target seen at fewer than 3 table angles.
    #[error("axis calibration needs the target at 3 or more angles, got {angles}")]
    TooFewAngles {
        /// Angles given.
        angles: usize,
    },
    /// The target centres lie on one line.
    #[error("target centres are collinear")]
    Collinear,
}

/// What can go wrong merging or scanning.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    /// The number of table angles is out of range.
    #[error("--angles {count} is out of range ({min}..={max})")]
    AngleCount {
        /// The count asked for.
        count: u32,
        /// Fewest angles (1).
        min: u32,
        /// Most angles (360, one per degree).
        max: u32,
    },
    /// The angle step is out of range (or not a number).
    #[error("--step-deg {step_deg} is out of range ({min}..={max})")]
    AngleStep {
        /// The step asked for, degrees.
        step_deg: f64,
        /// Smallest step, degrees (1).
        min: f64,
        /// Largest step, degrees (360).
        max: f64,
    },
    /// An existing rig file is not TOML.
    #[error("{}: not TOML: {source}", path.display())]
    RigFileSyntax {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: toml::de::Error,
    },
    /// The rig file with the turntable table could not be serialised.
    #[error("{}: cannot write the turntable table: {source}", path.display())]
    RigFileEncode {
        /// The file.
        path: PathBuf,
        /// The serialiser's error.
        source: toml::ser::Error,
    },
    /// Too few or degenerate data for a fit.
    #[error(transparent)]
    Degenerate(#[from] FitError),
    /// A file could not be read or written (the OS error is the source).
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A file is refused (not a regular file, too large) or unreadable.
    #[error(transparent)]
    Input(#[from] fringe_recon::io::safe_read::InputError),
    /// A PLY file is not one this crate wrote.
    #[error("{path}: {message}")]
    Ply {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The turntable failed.
    #[error(transparent)]
    Turntable(#[from] fringe_rig::turntable::TurntableError),
    /// Capturing or reconstructing a view failed.
    #[error("view at {angle_deg}°: {message}")]
    View {
        /// The table angle.
        angle_deg: f64,
        /// The capture step's error chain.
        message: String,
    },
}

/// A 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;
