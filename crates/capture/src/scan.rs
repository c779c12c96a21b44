//! A scan: capture into `DIR/capture/`, reconstruct into `DIR/reconstruction/`; on the virtual
//! rig, compare with the ground truth the capture holds.
//!
//! [`reconstruct`] is the only call into reconstruction: the library's plan
//! ([`fringe_recon::plan`]) with its `auto` request, exactly as `fringe reconstruct` runs it.
//! The comparison with the truth is the simulator's one evaluator ([`fringe_sim::eval`]), run
//! on the written folder afterwards.

use std::path::Path;

use fringe_recon::pipeline::{Progress, ReconstructSummary};
use fringe_recon::plan::{self, Request};
pub use fringe_sim::eval::Evaluation;
use fringe_sim::eval::STRONG_MODULATION;

use crate::CaptureError;

/// Reconstructs capture folder `capture` into `out`.
pub fn reconstruct(
    capture: &Path,
    out: &Path,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, CaptureError> {
    Ok(plan::reconstruct(capture, out, Request::default(), progress)?)
}

/// Compares the reconstruction in `recon` with the truth of capture `capture`.
pub fn evaluate(capture: &Path, recon: &Path) -> Result<Evaluation, CaptureError> {
    Ok(fringe_sim::eval::evaluate(recon, capture, STRONG_MODULATION)?)
}
