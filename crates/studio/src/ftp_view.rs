//! FTP on one live frame for the method panel: the log spectrum, the window (automatic or
//! placed by hand) and the wrapped phase it gives, through `fringe_recon::ftp`.

use fringe_recon::ftp::{Ftp, FtpParams};
use serde_json::{Value, json};

use crate::error::StudioError;
use crate::method::Window;
use crate::source::Frame;

/// `(kind, header, payload)` of a binary message.
pub type Part = (&'static str, Value, Vec<u8>);

/// Runs FTP on `frame` with `window` (or the automatic one) inside `roi`; returns the wrapped
/// phase (u8, −π..π → 1..255, 0 masked) and, when asked, the log spectrum (u8, DC at the
/// centre, scaled between its minimum and maximum).
pub fn run(
    frame: &Frame,
    window: Option<Window>,
    roi: Option<[u32; 4]>,
    spectrum: bool,
) -> Result<Vec<Part>, StudioError> {
    let (w, h) = (frame.width, frame.height);
    if let Some(win) = &window {
        win.check(w, h)?;
    }
    let mask = roi.map(|r| roi_mask(r, w, h)).transpose()?;
    let mut params = window.map_or_else(FtpParams::default, |win| win.params());
    params.spectrum = spectrum;
    let values: Vec<f32> = frame.pixels.iter().map(|&p| f32::from(p)).collect();
    let r = Ftp::new(w, h).run(&values, mask.as_deref(), None, 255.0, &params)?;
    let mut parts = Vec::new();
    if let Some(s) = &r.spectrum {
        let (lo, hi) = s.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            if v.is_finite() { (a.min(v), b.max(v)) } else { (a, b) }
        });
        let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
        let px: Vec<u8> =
            s.data.iter().map(|&v| ((v - lo) * scale).clamp(0.0, 255.0) as u8).collect();
        parts.push(("spectrum", json!({"width": s.width, "height": s.height}), px));
    }
    let px: Vec<u8> = r
        .wrapped
        .data
        .iter()
        .map(|&p| {
            if p.is_nan() {
                0
            } else {
                (1.0 + (p + std::f32::consts::PI) / (2.0 * std::f32::consts::PI) * 254.0)
                    .clamp(1.0, 255.0) as u8
            }
        })
        .collect();
    let header = json!({
        "width": w, "height": h, "frame": frame.pattern,
        "window": {"shape": r.window.shape.name(), "center": r.window.center, "radius": r.window.radius},
        "carrier": r.carrier, "peak_ratio": r.peak_ratio, "warnings": r.warnings,
    });
    parts.push(("wrapped", header, px));
    Ok(parts)
}

fn roi_mask([x0, y0, x1, y1]: [u32; 4], w: usize, h: usize) -> Result<Vec<bool>, StudioError> {
    let (x0, y0, x1, y1) = (x0 as usize, y0 as usize, x1 as usize, y1 as usize);
    if x0 + 16 > x1 || y0 + 16 > y1 || x1 > w || y1 > h {
        return Err(StudioError::param(
            "roi",
            format!("[{x0}, {y0}, {x1}, {y1}] must lie within {w}x{h} and be at least 16x16"),
        ));
    }
    let mut m = vec![false; w * h];
    for y in y0..y1 {
        m[y * w + x0..y * w + x1].fill(true);
    }
    Ok(m)
}
