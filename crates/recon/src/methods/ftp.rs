//! Fourier transform profilometry (paper §2.2.1) on one frame, then spatial unwrapping, and
//! reference-plane heights when asked for.

use super::heights::reference_heights;
use super::{frame_f32, masked_share, panel, relative_phase};
use crate::decode::Decoded;
use crate::error::ReconError;
use crate::frames::image_path;
use crate::ftp::Ftp;
use crate::manifest::{Entries, FtpInfo, FtpWindow};
use crate::pipeline::{DecodeResult, INTERMEDIATE_DIR};
use crate::plan::PlanError;
use crate::spatial::wrapped_diff;
use crate::unwrapping::{Context, Spatial};

/// The frame FTP runs on, and the optional second frame that cancels the zero order.
struct Input {
    /// Frame index in the capture.
    k: usize,
    /// Its frequency and phase step.
    f: u32,
    step: u32,
    /// The frame, and the second one with its kind.
    frame: Vec<f32>,
    second: Option<(Vec<f32>, crate::ftp::ZeroOrder)>,
}

/// The frames the request names, checked against the capture.
fn input(ctx: &Context<'_>) -> Result<Input, ReconError> {
    let (capture, suite) = (ctx.capture, ctx.suite);
    let (pattern, nframes) = (&capture.spec.pattern, capture.frames.len());
    let k = suite.frame.unwrap_or(0);
    if k >= nframes {
        return Err(
            PlanError::FrameOutOfRange { option: "frame", index: k, frames: nframes }.into()
        );
    }
    let second = match suite.second_frame {
        Some((j, _)) if j >= nframes || j == k => {
            let e =
                PlanError::FrameOutOfRange { option: "second_frame", index: j, frames: nframes };
            return Err(e.into());
        }
        Some((j, kind)) => Some((frame_f32(&capture.frames, j), kind)),
        None => None,
    };
    Ok(Input {
        k,
        f: pattern.frequencies[k / pattern.steps as usize],
        step: (k % pattern.steps as usize) as u32,
        frame: frame_f32(&capture.frames, k),
        second,
    })
}

/// What FTP gives one frame, in the camera's axes.
struct Wrapped {
    /// The wrapped projector phase Φ.
    phase: Vec<f32>,
    /// The fringe modulation.
    modulation: Vec<f32>,
    /// The transform's result (its window in the camera's axes).
    result: crate::ftp::FtpResult,
    /// The spectrum, when intermediates are asked for.
    spectrum: Option<Vec<f32>>,
}

/// FTP of the input in the camera's axes (horizontal fringes are transposed so the carrier
/// runs along x, and back).
fn wrapped(ctx: &Context<'_>, input: &Input, saturation: f32) -> Result<Wrapped, ReconError> {
    let capture = ctx.capture;
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let horizontal = pattern.orientation == crate::Orientation::Horizontal;
    let turn =
        |v: &[f32], w, h| if horizontal { crate::ftp::transpose(v, w, h) } else { v.to_vec() };
    let (fw, fh) = if horizontal { (h, w) } else { (w, h) };
    let frame = turn(&input.frame, w, h);
    let second = input.second.as_ref().map(|(s, kind)| (turn(s, w, h), *kind));
    let mut params = ctx.suite.ftp.clone();
    params.spectrum = ctx.opts.intermediates;
    let mut r = Ftp::new(fw, fh)
        .run(&frame, None, second.as_ref().map(|(s, k)| (s.as_slice(), *k)), saturation, &params)
        .map_err(|source| ReconError::Ftp {
            path: image_path(&capture.dir, &capture.spec, input.k),
            source,
        })?;
    if horizontal {
        let win = &mut r.window;
        win.center = [win.center[1], win.center[0]];
        win.radius = [win.radius[1], win.radius[0]];
    }
    // Wrapped projector phase Φ: remove the pattern offset and this step's shift.
    let delta = (pattern.offset + pattern.step_shift(input.step)) as f32;
    let wrapped: Vec<f32> = turn(&r.wrapped.data, fw, fh)
        .into_iter()
        .map(|p| if p.is_finite() { wrapped_diff(p - delta) } else { p })
        .collect();
    let modulation = turn(&r.modulation.data, fw, fh);
    let spectrum = r.spectrum.as_ref().map(|s| turn(&s.data, fw, fh));
    Ok(Wrapped { phase: wrapped, modulation, result: r, spectrum })
}

/// FTP on one frame, spatial unwrapping, optional reference plane.
pub(crate) fn decode(ctx: &Context<'_>, method: &dyn Spatial) -> Result<DecodeResult, ReconError> {
    let (capture, opts, suite) = (ctx.capture, ctx.opts, ctx.suite);
    let (w, h) = (capture.frames.width, capture.frames.height);
    let input = input(ctx)?;
    let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
    let Wrapped { phase: wrapped, modulation, result: r, spectrum } =
        wrapped(ctx, &input, saturation)?;
    let frame = &input.frame;
    let valid: Vec<bool> = (0..w * h)
        .map(|i| {
            wrapped[i].is_finite() && modulation[i] >= opts.min_modulation && frame[i] < saturation
        })
        .collect();
    let nvalid = valid.iter().filter(|&&v| v).count();
    if nvalid == 0 {
        return Err(ReconError::FtpBelowModulation {
            path: image_path(&capture.dir, &capture.spec, input.k),
            min_modulation: opts.min_modulation,
        });
    }
    let mut warnings = r.warnings.clone();
    masked_share(nvalid, w * h, opts, &mut warnings)?;
    let mut phase = method.unwrap(&wrapped, &modulation, &valid, w, h)?;
    if let Some(filt) = suite.phase_filter {
        phase = crate::filters::filter_phase(&phase, w, h, Some(&valid), filt, true);
    }
    warnings.push(relative_phase());
    let (f, k) = (input.f, input.k);
    let win = r.window;
    let window = FtpWindow::new(win.shape.name(), win.center, win.radius);
    let ftp = FtpInfo {
        window: Some(window),
        spectrum: Some(format!("{INTERMEDIATE_DIR}/spectrum.npy")),
        frame: Some(k),
        frequency: Some(f),
        carrier_cycles_per_pixel: Some(r.carrier),
        peak_ratio: Some(r.peak_ratio),
        spectrum_dc: Some([w / 2, h / 2]),
        transposed: Some(capture.spec.pattern.orientation == crate::Orientation::Horizontal),
        spatial_unwrap: Some(method.name().into()),
        ..Default::default()
    };
    let mut entries = Entries { ftp: Some(ftp), ..Default::default() };
    let mut panels = Vec::new();
    if opts.intermediates {
        let shape = win.shape.name();
        panels = intermediate_panels(&input, spectrum, shape, &wrapped, &phase, method.name());
    }
    let (p, e, w_) = (&mut panels, &mut entries, &mut warnings);
    reference_heights(capture, suite, f, true, &phase, &valid, p, e, w_)?;
    let mask: Vec<u8> = phase.iter().map(|p| if p.is_finite() { 255 } else { 0 }).collect();
    let decoded = Decoded { width: w, height: h, phase, modulation, mask };
    Ok(DecodeResult {
        decoded,
        frequency: f,
        method: "ftp".into(),
        unwrap: method.name().into(),
        panels,
        entries,
        warnings,
    })
}

/// The frame, spectrum, wrapped and unwrapped panels of `--intermediates`.
fn intermediate_panels(
    input: &Input,
    spectrum: Option<Vec<f32>>,
    shape: &str,
    wrapped: &[f32],
    phase: &[f32],
    unwrap: &str,
) -> Vec<crate::pipeline::Panel> {
    let (f, k, step) = (input.f, input.k, input.step);
    let mut panels = vec![panel(
        format!("{INTERMEDIATE_DIR}/frame_{k}.npy"),
        "frame",
        format!("Captured frame {k} (f = {f}, step {step})"),
        "eq. 3",
        input.frame.clone(),
    )];
    if let Some(data) = spectrum {
        panels.push(panel(
            format!("{INTERMEDIATE_DIR}/spectrum.npy"),
            "spectrum",
            format!("log10 |FFT| with the {shape} window on the +1 order"),
            "eq. 7",
            data,
        ));
    }
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
        "wrapped_phase",
        format!("Wrapped phase (FTP), f = {f}"),
        "eq. 8",
        wrapped.to_vec(),
    ));
    panels.push(panel(
        format!("{INTERMEDIATE_DIR}/unwrapped.npy"),
        "unwrapped_phase",
        format!("Spatially unwrapped phase ({unwrap})"),
        "eq. 15",
        phase.to_vec(),
    ));
    panels
}
