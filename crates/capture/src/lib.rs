//! `fringe-capture`: hardware-triggered synchronized capture and scans.
//!
//! ```text
//!  CaptureRequest ─► Prepared (pattern set, frame names, the virtual rig's simulator)
//!        │
//!  CapturePlan::new: planner → exposure, period, TRIG_OUT_1 delay, camera exposure,
//!        │           window tolerances, arrival budget
//!  capture(): per attempt: stop, configure + arm camera, play sequence, receive,
//!        │    verify each frame (SyncVerifier), write it (PartialCapture), retry on a fault
//!  PartialCapture::finish: manifest last, DIR.partial → DIR
//!  scan::reconstruct: the one call into the reconstruction pipeline
//! ```
//!
//! * [`plan`]: camera timing and the projector sequence from the planner;
//! * [`verify`]: sync verification and the faults it names;
//! * [`store`]: `DIR.partial/`, `frames.jsonl`, resume, manifest last;
//! * [`run`]: the attempt loop;
//! * [`session`]: what is captured (`request.json`) and the virtual rig;
//! * [`scan`]: capture + reconstruction (+ evaluation on the virtual rig);
//! * [`bench`]: host overhead per frame.

use std::path::PathBuf;

#[cfg(feature = "clap")]
pub mod args;
pub mod bench;
pub mod plan;
pub mod run;
pub mod scan;
pub mod session;
pub mod store;
pub mod verify;

pub use plan::CapturePlan;
pub use run::{AttemptFailure, CaptureOptions, CaptureReport, capture};
pub use store::{FrameFormat, PartialCapture};
pub use verify::{SyncFault, SyncVerifier};

/// What can go wrong capturing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// A request or option is invalid; the message names it and the limit.
    #[error("{0}")]
    Invalid(String),
    /// The camera/projector timing cannot be planned.
    #[error("camera sync: {0}")]
    Sync(#[from] fringe_firmware::sequence::timing::SyncError),
    /// The sequence cannot be planned.
    #[error("sequence: {0}")]
    Plan(#[from] fringe_firmware::sequence::plan::PlanError),
    /// The camera failed (not a sync fault).
    #[error(transparent)]
    Camera(#[from] fringe_rig::camera::CameraError),
    /// The projector failed (not a NACK, which is retried).
    #[error(transparent)]
    Projector(#[from] fringe_rig::projector::ProjectorError),
    /// Every attempt failed.
    #[error("capture failed after {attempts} attempt(s); last: {message}")]
    SyncFailed {
        /// Attempts made.
        attempts: u32,
        /// The last failure.
        message: String,
        /// Every failure.
        failures: Vec<AttemptFailure>,
    },
    /// Stopped before the end; the partial capture can be resumed.
    #[error("interrupted; resume with --resume {}", partial.display())]
    Interrupted {
        /// The partial folder.
        partial: PathBuf,
    },
    /// The manifest was asked for with frames missing.
    #[error("{missing} frame(s) missing (first: pattern {first})")]
    Incomplete {
        /// Frames missing.
        missing: usize,
        /// First missing pattern.
        first: usize,
    },
    /// A frame could not be encoded.
    #[error("{path}: {message}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The virtual rig failed.
    #[error(transparent)]
    Sim(#[from] fringe_sim::SimError),
    /// Reconstruction failed.
    #[error("reconstruction: {0}")]
    Reconstruct(#[from] fringe_recon::ReconError),
}
