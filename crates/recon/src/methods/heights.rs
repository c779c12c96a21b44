//! Heights above a reference plane (paper Fig. 4 model), when asked for.

use serde_json::json;

use super::panel;
use crate::error::ReconError;
use crate::pipeline::{Capture, INTERMEDIATE_DIR, Panel};
use crate::plan::{PlanError, SuiteOptions};
use crate::refplane::RefPlaneError;

/// Reference-plane heights (paper Fig. 4 model) as a `height` panel, when asked for.
pub(crate) fn reference_heights(
    capture: &Capture,
    suite: &SuiteOptions,
    phase: &[f32],
    valid: &[bool],
    panels: &mut Vec<Panel>,
    extra: &mut serde_json::Map<String, serde_json::Value>,
    warnings: &mut Vec<String>,
) -> Result<(), ReconError> {
    if !suite.reference_plane {
        return Ok(());
    }
    let (w, h) = (capture.frames.width, capture.frames.height);
    let Some(rp) = capture.rig.as_ref().and_then(|r| r.reference_plane.clone()) else {
        return Err(PlanError::NoReferencePlane.into());
    };
    let coef = crate::refplane::fit_plane(phase, w, Some(valid))
        .ok_or(RefPlaneError::TooFewPixels { valid: valid.iter().filter(|&&v| v).count() })?;
    let plane = crate::refplane::plane_map(coef, w, h);
    let mut height = crate::refplane::height_map(&rp, phase, &plane)?;
    if let Some(filt) = suite.height_filter {
        height = crate::filters::filter_values(&height, w, h, Some(valid), filt);
    }
    warnings.push(
        "reference plane: the least-squares plane of the phase is taken as the reference phase"
            .into(),
    );
    extra.insert(
        "reference_plane".into(),
        json!({"distance_mm": rp.distance_mm, "baseline_mm": rp.baseline_mm, "pitch_mm": rp.pitch_mm,
               "plane": coef, "formula": "h = L·Δφ / (Δφ + 2π d / p)"}),
    );
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/height.npy"),
        "height",
        "Height above the reference plane, mm (Fig. 4 model)".into(),
        "Fig. 4",
        height,
    ));
    Ok(())
}
