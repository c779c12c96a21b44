//! The decoders behind [`crate::plan`]: each turns a loaded [`Capture`] into a
//! [`DecodeResult`], which [`crate::pipeline::finish`] triangulates and writes.
//!
//! * [`temporal`]: N-step phase shifting of every frequency, then a temporal unwrapping method
//!   ([`crate::unwrapping`]) orders the fringes; gamma ripple removal and the phase filter apply.
//! * [`spatial`]: N-step phase shifting of the highest frequency, then a spatial unwrapping
//!   method (single-frequency captures such as the classic three-step scans).
//! * [`ftp`]: Fourier transform profilometry on one frame, then a spatial unwrapping method.
//!
//! The shared pieces live here: the wrapped-phase stage ([`stage`]), reference-plane heights
//! ([`heights`]) and the panels and warnings every decoder writes.

pub(crate) mod ftp;
pub(crate) mod heights;
pub(crate) mod spatial;
pub(crate) mod stage;
pub(crate) mod temporal;

use crate::error::ReconError;
use crate::frames::{FrameData, FrameSet};
use crate::pipeline::{INTERMEDIATE_DIR, Panel, ReconstructOptions, share};

/// Frame `i` of `frames` as `f32` grey levels.
pub(crate) fn frame_f32(frames: &FrameSet, i: usize) -> Vec<f32> {
    match &frames.data {
        FrameData::U8(f) => f[i].iter().map(|&v| f32::from(v)).collect(),
        FrameData::U16(f) => f[i].iter().map(|&v| f32::from(v)).collect(),
    }
}

/// An intermediate map for the manifest's `panels`.
pub(crate) fn panel(
    file: String,
    kind: &str,
    title: String,
    equation: &str,
    data: Vec<f32>,
) -> Panel {
    Panel { file, kind: kind.into(), title, equation: equation.into(), data }
}

/// The wrapped-phase panel of frequency `f` (`corrected`: after gamma-ripple removal).
pub(crate) fn wrapped_panel(f: u32, corrected: bool, data: Vec<f32>) -> Panel {
    let note = if corrected { " (gamma ripple removed)" } else { "" };
    panel(
        format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
        "wrapped_phase",
        format!("Wrapped phase, f = {f}{note}"),
        "eq. 10",
        data,
    )
}

/// `nvalid` of `n` pixels passed the modulation and saturation tests: an error when none did,
/// else a warning with the share that did not (when any).
pub(crate) fn masked_share(
    nvalid: usize,
    n: usize,
    opts: &ReconstructOptions,
    warnings: &mut Vec<String>,
) -> Result<(), ReconError> {
    if nvalid == 0 {
        return Err(ReconError::BelowModulation { min_modulation: opts.min_modulation });
    }
    if nvalid < n {
        warnings.push(format!(
            "{} of pixels below modulation threshold {} or saturated",
            share(n - nvalid, n),
            opts.min_modulation
        ));
    }
    Ok(())
}

/// The warning of a spatially unwrapped phase: written as decoded, right only up to a
/// constant `2πk` (the manifest's `phase_reference` is `relative`).
pub(crate) fn relative_phase() -> String {
    "spatial unwrapping fixes the phase only up to a constant 2πk (the absolute fringe order \
     is unknown, so depth and points are offset by it): a temporal unwrapping method with \
     several frequencies or Gray code gives absolute phase"
        .into()
}

/// The manifest's `ripple` entry: the amplitude of the `N·Φ` ripple left in `phase`.
pub(crate) fn ripple_entry(
    phase: &[f32],
    width: usize,
    steps: usize,
    gamma_corrected: bool,
    entries: &mut crate::manifest::Entries,
) {
    if let Some(a) = crate::gamma::ripple_amplitude(phase, width, steps) {
        entries.ripple = Some(crate::manifest::RippleInfo {
            amplitude_rad: Some(a),
            gamma_corrected: Some(gamma_corrected),
            definition: Some(
                "amplitude of the N·Φ component of the phase minus its one-period running mean"
                    .into(),
            ),
            ..Default::default()
        });
    }
}

/// Index of the highest frequency of `freqs` (the one whose phase is written).
pub(crate) fn highest(freqs: &[u32]) -> usize {
    (0..freqs.len()).max_by_key(|&i| freqs[i]).unwrap_or(0)
}
