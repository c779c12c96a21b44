//! The phase-retrieval method the page asks for, and the one place that runs a reconstruction.
//!
//! [`reconstruct`] is the studio's only call into the reconstruction library: the same entry
//! points `fringe reconstruct` uses (`pipeline::reconstruct_capture`, or the suite's decoders
//! followed by `pipeline::finish`), so the studio never decodes a capture any other way.

use std::path::Path;

use fringe_recon::ftp::{FtpParams, WindowShape};
use fringe_recon::pipeline::{self, Progress, ReconstructOptions, ReconstructSummary};
use fringe_recon::suite::{self, Spatial, SuiteOptions, Temporal};
use fringe_recon::unwrap::{Scheme, UnwrapMethod};
use serde::{Deserialize, Serialize};

use crate::error::StudioError;

/// Unwrapping of a phase-shifting capture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Unwrap {
    /// Heterodyne or hierarchical, as the frequency set allows; fused otherwise.
    #[default]
    Auto,
    /// Multi-frequency heterodyne (paper eqs. 16–25).
    Heterodyne,
    /// Hierarchical from a unit frequency.
    Hierarchical,
    /// Fused maximum likelihood, with per-pixel order confidence.
    Fused,
    /// Number-theoretic (CRT lookup).
    NumberTheoretic,
    /// Spatial quality-guided unwrapping of the highest frequency (relative phase).
    Quality,
    /// Spatial least squares of the highest frequency (relative phase).
    LeastSquares,
}

/// An FTP filter window chosen by hand on the spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// `rectangular`, `hann` or `gaussian`.
    pub shape: WindowName,
    /// Lobe centre `(u, v)` in bins from DC.
    pub center: [f32; 2],
    /// Semi-axes `(rx, ry)` in bins.
    pub radius: [f32; 2],
}

/// Window shape names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WindowName {
    /// Flat.
    Rectangular,
    /// Raised cosine.
    #[default]
    Hann,
    /// Truncated Gaussian.
    Gaussian,
}

impl From<WindowName> for WindowShape {
    fn from(w: WindowName) -> Self {
        match w {
            WindowName::Rectangular => WindowShape::Rectangular,
            WindowName::Hann => WindowShape::Hann,
            WindowName::Gaussian => WindowShape::Gaussian,
        }
    }
}

impl Window {
    /// Checks the window against a `width × height` spectrum.
    pub fn check(&self, width: usize, height: usize) -> Result<(), StudioError> {
        let (hw, hh) = (width as f32 / 2.0, height as f32 / 2.0);
        let [u, v] = self.center;
        let [rx, ry] = self.radius;
        if !(u.is_finite() && v.is_finite() && u > 0.0 && u <= hw && v.abs() < hh) {
            return Err(StudioError::param(
                "window.center",
                format!(
                    "({u}, {v}) must have 0 < u <= {hw} and |v| < {hh} bins (the +1 order half plane)"
                ),
            ));
        }
        if !(rx.is_finite() && ry.is_finite() && rx >= 1.0 && ry >= 1.0 && rx <= hw && ry <= hh) {
            return Err(StudioError::param(
                "window.radius",
                format!("({rx}, {ry}) must be 1..={hw} × 1..={hh} bins"),
            ));
        }
        Ok(())
    }

    /// The FTP parameters of this window.
    pub fn params(&self) -> FtpParams {
        FtpParams {
            window: self.shape.into(),
            center: Some(self.center),
            radius: Some(self.radius),
            ..FtpParams::default()
        }
    }
}

/// The method of a reconstruction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Method {
    /// N-step phase shifting (paper eq. 10) with temporal or spatial unwrapping.
    PhaseShift {
        /// Unwrapping.
        #[serde(default)]
        unwrap: Unwrap,
    },
    /// Fourier transform profilometry of one frame (paper §2.2.1), spatially unwrapped.
    Ftp {
        /// The window; `None`: the automatically detected lobe.
        #[serde(default)]
        window: Option<Window>,
        /// Quality-guided instead of least-squares unwrapping.
        #[serde(default)]
        quality: bool,
    },
}

impl Default for Method {
    fn default() -> Self {
        Method::PhaseShift { unwrap: Unwrap::Auto }
    }
}

/// Reconstructs `capture_dir` into `out_dir` with `method` (the output folder layout of
/// `fringe reconstruct`).
pub fn reconstruct(
    capture_dir: &Path,
    out_dir: &Path,
    method: &Method,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, StudioError> {
    let opts = ReconstructOptions::default();
    let spec = fringe_recon::CaptureSpec::load(capture_dir)?;
    let freqs = &spec.pattern.frequencies;
    let foundation = |m: UnwrapMethod| Scheme::plan(freqs, m).is_ok();
    let mut s = SuiteOptions::default();
    let temporal = match method {
        Method::PhaseShift { unwrap } => {
            if spec.pattern.steps < 3 {
                return Err(StudioError::param(
                    "method",
                    format!(
                        "phase shifting needs steps >= 3 (the capture has {})",
                        spec.pattern.steps
                    ),
                ));
            }
            match unwrap {
                Unwrap::Auto | Unwrap::Heterodyne | Unwrap::Hierarchical => {
                    let m = match unwrap {
                        Unwrap::Heterodyne => UnwrapMethod::Heterodyne,
                        Unwrap::Hierarchical => UnwrapMethod::Hierarchical,
                        _ => UnwrapMethod::Auto,
                    };
                    if foundation(m) {
                        let mut o = opts.clone();
                        o.unwrap = m;
                        return Ok(pipeline::reconstruct_capture(
                            capture_dir,
                            out_dir,
                            &o,
                            progress,
                        )?);
                    }
                    if *unwrap != Unwrap::Auto {
                        return Err(StudioError::param(
                            "unwrap",
                            format!("{unwrap:?} cannot unwrap frequencies {freqs:?}"),
                        ));
                    }
                    Some(Temporal::Fused)
                }
                Unwrap::Fused => Some(Temporal::Fused),
                Unwrap::NumberTheoretic => Some(Temporal::NumberTheoretic),
                Unwrap::Quality => {
                    s.spatial = Spatial::Quality;
                    None
                }
                Unwrap::LeastSquares => None,
            }
        }
        Method::Ftp { window, quality } => {
            if let Some(w) = window {
                s.ftp = w.params();
            }
            if *quality {
                s.spatial = Spatial::Quality;
            }
            let capture = pipeline::load_capture(capture_dir, None, progress)?;
            if let Some(w) = window {
                w.check(capture.frames.width, capture.frames.height)?;
            }
            progress.stage("decoding", 1);
            let result = suite::decode_ftp(&capture, &opts, &s)?;
            return Ok(pipeline::finish(&capture, result, out_dir, &opts, progress)?);
        }
    };
    let capture = pipeline::load_capture(capture_dir, None, progress)?;
    progress.stage("decoding", 1);
    let result = match temporal {
        Some(t) => suite::decode_temporal(&capture, &opts, &s, t)?,
        None => suite::decode_phase_shift_spatial(&capture, &opts, &s)?,
    };
    Ok(pipeline::finish(&capture, result, out_dir, &opts, progress)?)
}
