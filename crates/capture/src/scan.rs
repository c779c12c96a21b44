//! A scan: capture into `DIR/capture/`, reconstruct into `DIR/reconstruction/`; on the virtual
//! rig, compare with the ground truth the capture holds.
//!
//! [`reconstruct`] is the only call into the reconstruction pipeline: the same entry point
//! `fringe reconstruct` uses, with its default choices.

use std::path::Path;

use fringe_recon::io::npy;
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::{
    Progress, ReconstructOptions, ReconstructSummary, reconstruct_capture,
};
use fringe_sim::eval::{Comparison, ErrorStats, TruthMaps, compare};

use crate::CaptureError;

/// Modulation above which a scan must have no wrong fringe order (at σ = 2).
pub const STRONG_MODULATION: f64 = 60.0;

/// Reconstructs capture folder `capture` into `out`.
pub fn reconstruct(
    capture: &Path,
    out: &Path,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, CaptureError> {
    Ok(reconstruct_capture(capture, out, &ReconstructOptions::default(), progress)?)
}

/// Error of a reconstruction against the virtual rig's truth.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Over every valid lit pixel.
    pub all: ErrorStats,
    /// Where the true modulation is at least [`STRONG_MODULATION`].
    pub strong: ErrorStats,
}

fn load(path: &Path) -> Result<Vec<f32>, CaptureError> {
    npy::read::<f32>(path)
        .map(|(_, d)| d)
        .map_err(|e| CaptureError::Invalid(format!("{}: {e}", path.display())))
}

/// Compares the reconstruction in `recon` with the truth of capture `capture` (patterns
/// `set`, camera noise `noise_sigma`).
pub fn evaluate(
    capture: &Path,
    recon: &Path,
    set: &PatternSet,
    noise_sigma: f64,
) -> Result<Evaluation, CaptureError> {
    let truth = TruthMaps::load(capture)?;
    let phase = load(&recon.join("phase.npy"))?;
    let depth_path = recon.join("depth.npy");
    let depth = if depth_path.is_file() { Some(load(&depth_path)?) } else { None };
    let base = Comparison {
        phase: &phase,
        depth: depth.as_deref(),
        frequency: set.frequencies.first().copied().unwrap_or(1),
        extent: set.extent(),
        steps: set.steps,
        noise_sigma,
        min_modulation: 0.0,
    };
    let all = compare(&truth, &base);
    let strong = compare(&truth, &Comparison { min_modulation: STRONG_MODULATION, ..base });
    Ok(Evaluation { all, strong })
}
