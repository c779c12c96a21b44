//! Heights above a reference plane (paper Fig. 4 model), when asked for.

use super::panel;
use crate::error::ReconError;
use crate::manifest::ReferencePlaneInfo;
use crate::pipeline::{Capture, INTERMEDIATE_DIR, Panel};
use crate::plan::{PlanError, SuiteOptions};
use crate::refplane::RefPlaneError;

/// Reference-plane heights (paper Fig. 4 model) as a `height` panel, when asked for.
///
/// The reference phase is the phase the plane `z = distance_mm` (camera frame) shows, computed
/// from the calibrated rig: each camera ray meets the plane, and the projector column (row for
/// horizontal fringes) of that point gives the phase of `frequency`. (A least-squares plane
/// fitted to the measured phase is not the reference: perspective and the projector's toe-in
/// make the reference phase non-linear across the image, and the object itself tilts the fit;
/// on the default rig that gave tens of millimetres of height error.)
#[allow(clippy::too_many_arguments)]
pub(crate) fn reference_heights(
    capture: &Capture,
    suite: &SuiteOptions,
    frequency: u32,
    relative: bool,
    phase: &[f32],
    valid: &[bool],
    panels: &mut Vec<Panel>,
    entries: &mut crate::manifest::Entries,
    _warnings: &mut Vec<String>,
) -> Result<(), ReconError> {
    if !suite.reference_plane {
        return Ok(());
    }
    let (w, h) = (capture.frames.width, capture.frames.height);
    let Some(rp) = capture.rig.as_ref().and_then(|r| r.reference_plane.clone()) else {
        return Err(PlanError::NoReferencePlane.into());
    };
    let nvalid = valid.iter().filter(|&&v| v).count();
    if nvalid == 0 {
        return Err(RefPlaneError::TooFewPixels { valid: 0 }.into());
    }
    let rig = capture.rig.as_ref().expect("a reference plane comes with its rig");
    let pattern = &capture.spec.pattern;
    let mut plane = reference_phase(rig, pattern, frequency, w, h, rp.distance_mm);
    // A relative phase (spatial unwrapping) is off by an unknown 2πk: take the k that puts the
    // median of the difference nearest zero (most of the view on the reference plane).
    let offset = if relative { median_periods(phase, &plane, valid) } else { 0.0 };
    plane.iter_mut().for_each(|p| *p += offset);
    let mut height = crate::refplane::height_map(&rp, phase, &plane)?;
    if let Some(filt) = suite.height_filter {
        height = crate::filters::filter_values(&height, w, h, Some(valid), filt);
    }
    entries.reference_plane = Some(ReferencePlaneInfo {
        distance_mm: Some(rp.distance_mm),
        baseline_mm: Some(rp.baseline_mm),
        pitch_mm: Some(rp.pitch_mm),
        reference_phase: Some("the calibrated rig's phase of the plane z = distance_mm".into()),
        aligned_periods: Some(offset / std::f32::consts::TAU),
        formula: Some("h = L·Δφ / (Δφ + 2π d / p)".into()),
        ..Default::default()
    });
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/height.npy"),
        "height",
        "Height above the reference plane, mm (Fig. 4 model)".into(),
        "Fig. 4",
        height,
    ));
    Ok(())
}

/// The absolute phase of `frequency` that the plane `z = distance` shows at each camera pixel
/// (NaN where the projector does not light it).
fn reference_phase(
    rig: &crate::rig::Rig,
    pattern: &crate::capture::PatternSpec,
    frequency: u32,
    w: usize,
    h: usize,
    distance: f64,
) -> Vec<f32> {
    let vertical = pattern.orientation == crate::Orientation::Vertical;
    let scale = std::f64::consts::TAU * f64::from(frequency) / f64::from(pattern.extent());
    (0..w * h)
        .map(|i| {
            let d = rig.camera.ray((i % w) as f64, (i / w) as f64);
            let x = [d[0] / d[2] * distance, d[1] / d[2] * distance, distance];
            match rig.projector.project(rig.pose.apply(x)) {
                Some((col, row)) => (scale * if vertical { col } else { row }) as f32,
                None => f32::NAN,
            }
        })
        .collect()
}

/// `2πk` with `k` the median of `(phase − reference) / 2π` over valid pixels, rounded.
fn median_periods(phase: &[f32], reference: &[f32], valid: &[bool]) -> f32 {
    let tau = std::f32::consts::TAU;
    let mut k: Vec<f32> = (0..phase.len())
        .filter(|&i| valid[i] && phase[i].is_finite() && reference[i].is_finite())
        .map(|i| ((phase[i] - reference[i]) / tau).round())
        .collect();
    if k.is_empty() {
        return 0.0;
    }
    let mid = k.len() / 2;
    tau * *k.select_nth_unstable_by(mid, f32::total_cmp).1
}
