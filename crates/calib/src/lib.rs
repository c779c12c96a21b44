//! `fringe-calib`: calibration of a projector–camera rig from a calibration folder.
//!
//! ```text
//!  CALIB/pose_*/board.png ──► detect (saddle candidates → 4-sector check → sub-pixel
//!                             gradient refinement → ordered grid)          camera corners
//!  CALIB/pose_*/vertical, horizontal ──► fringe-recon decode plan ──► projector column/row
//!                             per pixel ──► local homography per corner   projector corners
//!  Zhang closed form (camera; projector as an inverse camera) ──► joint Levenberg–Marquardt
//!  over both intrinsics, distortion, the camera→projector pose and every board pose
//!  ──► rig.toml (+ addressing) and a report (residuals, coverage, σ of every parameter,
//!      board flatness from its own fringes, advice)
//! ```
//!
//! * [`board`]: the target (`calib.toml`, `--board 9x7 --square 20`);
//! * [`detect`]: checkerboard corners; [`circles`]: circle-grid centres;
//! * [`zhang`]: homographies and the closed form;
//! * [`model`], [`lm`], [`solve`]: the camera model, the optimiser and the fits;
//! * [`projector`]: decoding fringes into projector corners (diamond-DMD addressing);
//! * [`folder`]: a calibration folder end to end;
//! * [`response`]: the projector–camera response (gamma) from a ramp of grey levels;
//! * [`report`]: the text summary and the HTML report;
//! * [`guided`]: the pose-by-pose capture loop of a real rig.

#![forbid(unsafe_code)]

use std::path::PathBuf;

pub mod board;
pub mod circles;
pub mod detect;
pub mod folder;
pub mod guided;
pub mod lm;
pub mod model;
pub mod projector;
pub mod report;
pub mod response;
pub mod solve;
pub mod zhang;

pub use board::{Board, BoardKind};
pub use folder::{CalibFolder, CalibOptions, Calibration, calibrate};

/// What can go wrong calibrating.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An input file is malformed or out of range.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The `[board]` table of `calib.toml` is invalid.
    #[error("{}: {source}", path.display())]
    Board {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: crate::board::BoardError,
    },
    /// A file is refused (not a regular file, too large) or unreadable.
    #[error(transparent)]
    File(fringe_recon::io::safe_read::InputError),
    /// The folder names no board.
    #[error(
        "{dir}: no calib.toml describing the board: add one ([board] kind = \"checkerboard\", cols, rows, square_mm) or pass --board COLSxROWS --square MM"
    )]
    NoBoard {
        /// The calibration folder.
        dir: PathBuf,
    },
    /// A pose cannot be used.
    #[error("pose {pose}: {message}")]
    Pose {
        /// The pose folder's name.
        pose: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// The rig failed to grab a frame or capture a pose.
    #[error("{step}: {source}")]
    Source {
        /// The live frame or pose.
        step: String,
        /// The device's error.
        source: crate::guided::SourceError,
    },
    /// A fringe folder could not be decoded.
    #[error("{path}: cannot decode the fringes: {message}")]
    Decode {
        /// The capture folder.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// Fewer than three usable poses.
    #[error(
        "{dir}: {usable} usable {detail}, at least 3 needed: capture more poses (10-20 with the board tilted in different directions are best)"
    )]
    TooFewPoses {
        /// The calibration folder.
        dir: PathBuf,
        /// Usable poses found.
        usable: usize,
        /// What was counted.
        detail: String,
    },
    /// The poses do not determine the parameters.
    #[error("degenerate pose set: {0}")]
    Degenerate(#[from] crate::zhang::ZhangError),
    /// The estimated rig fails the checks a reconstruction applies to `rig.toml`.
    #[error("the estimated rig is implausible: {0}")]
    Implausible(#[source] fringe_recon::rig::RigError),
    /// No pose had fringes: the projector cannot be calibrated.
    #[error(
        "{dir}: fewer than 3 poses have both vertical/ and horizontal/ fringe folders: the projector cannot be calibrated"
    )]
    NoProjector {
        /// The calibration folder.
        dir: PathBuf,
    },
    /// A feature this build does not have.
    #[error("{0} is not available in this version")]
    Unsupported(String),
}
