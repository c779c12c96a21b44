//! The default startup sequence from the sequence planner's plan.

use super::config::{SeqEntry, StartupSequence};
use super::error::ImageError;
use crate::sequence::plan::SequencePlan;

/// The startup sequence of `plan`: its pattern LUT (with per-step timing in variable-exposure
/// modes) copied into `entries` (≥ the plan's steps), its image LUT, mode, timing and counts.
/// `autostart` sets DEFAULT.AUTOSTART (the firmware starts the sequence at power-up) and
/// selects pattern display mode.
pub fn startup_from_plan<'a, const N: usize, const I: usize>(
    plan: &'a SequencePlan<N, I>,
    entries: &'a mut [SeqEntry],
    autostart: bool,
) -> Result<StartupSequence<'a>, ImageError> {
    let steps = plan.steps();
    if entries.len() < steps.len() {
        return Err(ImageError::BufferTooSmall { need: steps.len(), have: entries.len() });
    }
    let var = plan.is_var_exp();
    for (e, s) in entries.iter_mut().zip(steps) {
        *e = SeqEntry {
            lut: s.entry.to_bytes(),
            exposure_us: if var { s.exposure_us } else { 0 },
            period_us: if var { s.period_us } else { 0 },
        };
    }
    Ok(StartupSequence {
        pattern_mode: true,
        autostart,
        source: plan.source as u8,
        trigger_mode: plan.trigger_mode as u8,
        exposure_us: plan.exposure_us,
        period_us: plan.period_us,
        repeat: plan.repeat,
        num_patterns: plan.patterns,
        image_lut: plan.images(),
        entries: &entries[..steps.len()],
    })
}
