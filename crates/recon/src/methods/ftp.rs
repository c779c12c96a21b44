//! Fourier transform profilometry (paper §2.2.1) on one frame, then spatial unwrapping, and
//! reference-plane heights when asked for.

use serde_json::json;

use super::heights::reference_heights;
use super::{frame_f32, masked_share, panel, relative_phase};
use crate::decode::Decoded;
use crate::error::ReconError;
use crate::frames::image_path;
use crate::ftp::Ftp;
use crate::pipeline::{DecodeResult, INTERMEDIATE_DIR};
use crate::plan::PlanError;
use crate::spatial::wrapped_diff;
use crate::unwrapping::{Context, Spatial};

/// FTP on one frame, spatial unwrapping, optional reference plane.
pub(crate) fn decode(ctx: &Context<'_>, method: &dyn Spatial) -> Result<DecodeResult, ReconError> {
    let (capture, opts, suite) = (ctx.capture, ctx.opts, ctx.suite);
    let (w, h) = (capture.frames.width, capture.frames.height);
    let spec = &capture.spec;
    let pattern = &spec.pattern;
    let nframes = capture.frames.len();
    let k = suite.frame.unwrap_or(0);
    if k >= nframes {
        return Err(
            PlanError::FrameOutOfRange { option: "frame", index: k, frames: nframes }.into()
        );
    }
    let fi = k / pattern.steps as usize;
    let step = (k % pattern.steps as usize) as u32;
    let f = pattern.frequencies[fi];
    let path = image_path(&capture.dir, spec, k);
    let frame = frame_f32(&capture.frames, k);
    let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
    let second = match suite.second_frame {
        Some((j, kind)) => {
            if j >= nframes || j == k {
                return Err(PlanError::FrameOutOfRange {
                    option: "second_frame",
                    index: j,
                    frames: nframes,
                }
                .into());
            }
            Some((frame_f32(&capture.frames, j), kind))
        }
        None => None,
    };
    let horizontal = pattern.orientation == crate::Orientation::Horizontal;
    // Horizontal fringes: transpose so the carrier runs along x.
    let (fw, fh, fr, sec) = if horizontal {
        let t = crate::ftp::transpose(&frame, w, h);
        let s = second.as_ref().map(|(s, kd)| (crate::ftp::transpose(s, w, h), *kd));
        (h, w, t, s)
    } else {
        (w, h, frame.clone(), second)
    };
    let plan = Ftp::new(fw, fh);
    let mut params = suite.ftp.clone();
    params.spectrum = opts.intermediates;
    let r = plan
        .run(&fr, None, sec.as_ref().map(|(s, kd)| (s.as_slice(), *kd)), saturation, &params)
        .map_err(|e| ReconError::Mismatch { path: path.clone(), message: e.to_string() })?;
    let back = |v: &[f32]| if horizontal { crate::ftp::transpose(v, fw, fh) } else { v.to_vec() };
    let mut warnings = r.warnings.clone();
    // Wrapped projector phase Φ: remove the pattern offset and this step's shift.
    let delta = (pattern.offset + pattern.step_shift(step)) as f32;
    let wrapped: Vec<f32> = back(&r.wrapped.data)
        .into_iter()
        .map(|p| if p.is_finite() { wrapped_diff(p - delta) } else { p })
        .collect();
    let modulation = back(&r.modulation.data);
    let valid: Vec<bool> = (0..w * h)
        .map(|i| {
            wrapped[i].is_finite() && modulation[i] >= opts.min_modulation && frame[i] < saturation
        })
        .collect();
    let nvalid = valid.iter().filter(|&&v| v).count();
    if nvalid == 0 {
        return Err(ReconError::Mismatch {
            path,
            message: format!(
                "FTP: no pixel has modulation >= {} (the mask has no valid pixels)",
                opts.min_modulation
            ),
        });
    }
    masked_share(nvalid, w * h, opts, &mut warnings)?;
    let mut phase = method.unwrap(&wrapped, &modulation, &valid, w, h)?;
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&valid), filt, true);
    }
    warnings.push(relative_phase());
    let mut panels = Vec::new();
    let mut extra = serde_json::Map::new();
    // Report the window in the camera image's axes (swap back for horizontal fringes).
    let mut win = r.window;
    if horizontal {
        win.center = [win.center[1], win.center[0]];
        win.radius = [win.radius[1], win.radius[0]];
    }
    extra.insert(
        "ftp".into(),
        json!({
            "window": {"shape": win.shape.name(), "center": win.center, "radius": win.radius},
            "spectrum": format!("{INTERMEDIATE_DIR}/spectrum.npy"),
            "frame": k,
            "frequency": f,
            "carrier_cycles_per_pixel": r.carrier,
            "peak_ratio": r.peak_ratio,
            "spectrum_dc": [w / 2, h / 2],
            "transposed": horizontal,
            "spatial_unwrap": method.name(),
        }),
    );
    if opts.intermediates {
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/frame_{k}.npy"),
            "frame",
            format!("Captured frame {k} (f = {f}, step {step})"),
            "eq. 3",
            frame.clone(),
        ));
        if let Some(s) = &r.spectrum {
            let data = back(&s.data);
            panels.push(panel(
                format!("{INTERMEDIATE_DIR}/spectrum.npy"),
                "spectrum",
                format!("log10 |FFT| with the {} window on the +1 order", win.shape.name()),
                "eq. 7",
                data,
            ));
        }
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
            "wrapped_phase",
            format!("Wrapped phase (FTP), f = {f}"),
            "eq. 8",
            wrapped.clone(),
        ));
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/unwrapped.npy"),
            "unwrapped_phase",
            format!(
                "Spatially unwrapped phase ({})",
                extra["ftp"]["spatial_unwrap"].as_str().unwrap_or("")
            ),
            "eq. 15",
            phase.clone(),
        ));
    }
    reference_heights(
        capture,
        suite,
        f,
        true,
        &phase,
        &valid,
        &mut panels,
        &mut extra,
        &mut warnings,
    )?;
    let mask: Vec<u8> = phase.iter().map(|p| if p.is_finite() { 255 } else { 0 }).collect();
    let decoded = Decoded { width: w, height: h, phase, modulation, mask };
    Ok(DecodeResult {
        decoded,
        frequency: f,
        method: "ftp".into(),
        unwrap: method.name().into(),
        panels,
        extra,
        warnings,
    })
}
