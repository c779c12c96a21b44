//! The phase-retrieval method the page asks for, and the one place that runs a reconstruction.
//!
//! [`reconstruct`] is the studio's only call into the reconstruction library: the library's
//! plan ([`fringe_recon::plan`]), as `fringe reconstruct` uses it, so the studio never decides
//! or decodes a capture any other way.

use std::path::Path;

use fringe_recon::ftp::{FtpParams, WindowShape};
use fringe_recon::pipeline::{self, Progress, ReconstructSummary};
use fringe_recon::plan::{self, Plan, Request};
use serde::{Deserialize, Serialize};

use crate::error::StudioError;

/// An FTP filter window chosen by hand on the spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// `rectangular`, `hann`, `gaussian` or `tukey`.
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
    /// Flat top with raised-cosine edges (the reconstruction's default).
    Tukey,
}

impl From<WindowName> for WindowShape {
    fn from(w: WindowName) -> Self {
        match w {
            WindowName::Rectangular => WindowShape::Rectangular,
            WindowName::Hann => WindowShape::Hann,
            WindowName::Gaussian => WindowShape::Gaussian,
            WindowName::Tukey => WindowShape::Tukey,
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
        unwrap: plan::Unwrap,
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
        Method::PhaseShift { unwrap: plan::Unwrap::Auto }
    }
}

/// Reconstructs `capture_dir` into `out_dir` with `method` (the output folder layout of
/// `fringe reconstruct`): the page's choice becomes a [`plan::Request`], and the library's
/// plan decides and runs exactly as for `fringe reconstruct`.
pub fn reconstruct(
    capture_dir: &Path,
    out_dir: &Path,
    method: &Method,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, StudioError> {
    let mut request = method.request();
    // The studio shows the intermediate maps of its scans.
    request.options.intermediates = true;
    pipeline::check_output(capture_dir, out_dir)?;
    let spec = fringe_recon::CaptureSpec::load(capture_dir)?;
    let plan = Plan::resolve(&spec, request)?;
    let capture = pipeline::load_capture_for(capture_dir, &plan.request().options, progress)?;
    if let Method::Ftp { window: Some(w), .. } = method {
        w.check(capture.frames.width, capture.frames.height)?;
    }
    Ok(plan.run(&capture, out_dir, progress)?)
}

impl Method {
    /// The library request of this choice.
    pub fn request(&self) -> Request {
        let mut r = Request::default();
        match self {
            Method::PhaseShift { unwrap } => {
                r.method = plan::Method::PhaseShift;
                r.unwrap = *unwrap;
            }
            Method::Ftp { window, quality } => {
                r.method = plan::Method::Ftp;
                r.unwrap =
                    if *quality { plan::Unwrap::Quality } else { plan::Unwrap::LeastSquares };
                if let Some(w) = window {
                    r.suite.ftp = w.params();
                }
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The page's unwrapping menu offers exactly the library's methods by their library names,
    /// less Gray code (the studio's scans project no Gray-code frames), and the page as written
    /// names none itself.
    #[test]
    fn the_unwrapping_menu_is_the_library_vocabulary() {
        let raw = crate::assets::INDEX_HTML;
        let start = raw.find(r#"<select id="unwrap">"#).expect("unwrap menu");
        assert!(!raw[start..].split("</select>").next().unwrap().contains("<option"));
        let html = crate::assets::index_html();
        let start = html.find(r#"<select id="unwrap">"#).expect("unwrap menu");
        let menu = &html[start..start + html[start..].find("</select>").expect("menu end")];
        let offered: Vec<&str> =
            menu.split(r#"value=""#).skip(1).filter_map(|s| s.split('"').next()).collect();
        let expected: Vec<&str> = plan::Unwrap::ALL
            .iter()
            .filter(|u| **u != plan::Unwrap::Gray)
            .map(|u| u.name())
            .collect();
        let mut sorted = offered.clone();
        sorted.sort_unstable();
        let mut want = expected.clone();
        want.sort_unstable();
        assert_eq!(sorted, want, "menu {offered:?}");
        // And each parses as the page sends it.
        for name in offered {
            let m: Method = serde_json::from_value(
                serde_json::json!({"method": "phase-shift", "unwrap": name}),
            )
            .unwrap();
            assert_eq!(m.request().unwrap.name(), name);
        }
    }
}
