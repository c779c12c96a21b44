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

#![forbid(unsafe_code)]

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
    /// The pattern set or its Gray code cannot be displayed (names the parameter and limit).
    #[error(transparent)]
    Patterns(#[from] fringe_recon::patterns::PatternError),
    /// The pattern bit depth is outside what the projector displays.
    #[error("bit depth {depth} is outside {min}…{max}")]
    BitDepth {
        /// The requested depth.
        depth: u8,
        /// Smallest depth (1).
        min: u8,
        /// Largest depth (8).
        max: u8,
    },
    /// The virtual rig's scene name is not one of the built-in scenes.
    #[error("unknown scene '{name}': choose one of {}", scene_names())]
    UnknownScene {
        /// The name asked for.
        name: String,
    },
    /// The rig calibration file could not be read.
    #[error(transparent)]
    Calibration(#[from] fringe_recon::rig::RigError),
    /// The capture folder exists already.
    #[error("{} already exists; choose another --out or remove it", target.display())]
    TargetExists {
        /// The capture folder.
        target: PathBuf,
    },
    /// An interrupted capture of the same folder is in the way.
    #[error(
        "{0} holds an interrupted capture: complete it with --resume {0} or remove it with \
         --discard {0}",
        partial.display()
    )]
    InterruptedInTheWay {
        /// The `DIR.partial` folder.
        partial: PathBuf,
    },
    /// A resume was asked for a folder whose name does not end in `.partial`.
    #[error("{}: --resume takes a NAME.partial folder", path.display())]
    NotPartialName {
        /// The folder given.
        path: PathBuf,
    },
    /// Discard was asked for a folder that is not an interrupted capture.
    #[error(
        "{} is not an interrupted capture (a NAME.partial folder with {})",
        path.display(),
        store::REQUEST_FILE
    )]
    NotInterrupted {
        /// The folder given.
        path: PathBuf,
    },
    /// Both the finished capture and its interrupted folder exist.
    #[error("{} already exists next to {}; remove one of them", target.display(), partial.display())]
    TargetBesidePartial {
        /// The finished capture folder.
        target: PathBuf,
        /// The `DIR.partial` folder.
        partial: PathBuf,
    },
    /// The request recorded in an interrupted capture does not parse.
    #[error("{}: unreadable request: {source}", partial.display())]
    UnreadableRequest {
        /// The `DIR.partial` folder.
        partial: PathBuf,
        /// The parser's error.
        source: serde_json::Error,
    },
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
    #[error("{path}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: store::EncodeError,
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

/// The built-in scene names, for [`CaptureError::UnknownScene`].
fn scene_names() -> String {
    let names: Vec<&str> = fringe_sim::SceneKind::ALL.iter().map(|k| k.name()).collect();
    names.join(", ")
}
