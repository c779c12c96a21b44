//! `fringe-report`: the teaching report of one reconstruction (`fringe report OUT`).
//!
//! [`build`] reads an OUT folder of `fringe reconstruct` — `reconstruction.json`, the maps it
//! lists under `panels`, `phase.npy`, `modulation.npy`, `mask.png`, `depth.npy`, `points.ply` —
//! and the captured frames of the capture folder the manifest names, and writes
//!
//! - `OUT/report.html`: one self-contained page (inline CSS/JS, images as `data:` URIs, no
//!   network): the captured frames, the log-magnitude spectrum with the FTP filter window, wrapped
//!   phases, beat phases, fringe orders, unwrapped phase, modulation, the error against ground
//!   truth for simulated captures, the height map with colour bar and lateral scale, and an
//!   interactive WebGL view of the point cloud. Every panel names the equation of the paper it
//!   shows and has a caption a teacher can read out;
//! - `OUT/report/NN_kind.png`: a PNG of every panel (the same images the page embeds).
//!
//! Panels are rendered generically by their manifest `kind` ([`kinds::describe`]), so the
//! intermediates of new methods show up without changes here.

#![forbid(unsafe_code)]

mod build;
pub mod cloud;
pub mod example;
pub mod guard;
pub mod html;
pub mod kinds;
pub mod manifest;
pub mod maps;

use std::path::PathBuf;

use fringe_viz::{self as viz, Colormap, MapStyle, Range, VizError};
use image::{Rgba, RgbaImage};

pub use crate::build::build;
use crate::kinds::{Context, KindInfo, Section};
use crate::manifest::{Manifest, ManifestError};
use crate::maps::Map;

/// Errors that stop a report. Problems with single panels do not: they become notes on the
/// page and in [`ReportSummary::notes`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The report file would replace an input (the manifest, a file it lists, a capture file).
    #[error(
        "--out {} would replace {}, an input of the report; write the report elsewhere",
        path.display(),
        input.display()
    )]
    OutputIsInput {
        /// The report file asked for.
        path: PathBuf,
        /// The input it names.
        input: PathBuf,
    },
    /// The OUT folder does not exist.
    #[error("{0}: not a folder (expected the OUT folder of `fringe reconstruct`)")]
    NotAFolder(PathBuf),
    /// `reconstruction.json` is missing or malformed.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// The manifest lists more panels than a report shows.
    #[error("{}: panels lists {count} entries; a report shows at most {max}", path.display())]
    TooManyPanels {
        /// The manifest.
        path: PathBuf,
        /// Entries listed.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// An option is out of range.
    #[error("{option} must be {limit} (got {value})")]
    OutOfRange {
        /// The option (`max points`, `panel side`, `frame side`).
        option: &'static str,
        /// The value given.
        value: usize,
        /// The limit.
        limit: &'static str,
    },
    /// Writing an output failed.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Rendering a panel failed.
    #[error("rendering {what}: {source}")]
    Render {
        /// The panel.
        what: String,
        /// The cause.
        source: VizError,
    },
}

/// Options of [`build`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOptions {
    /// The HTML file; default `OUT/report.html`.
    pub html: Option<PathBuf>,
    /// Folder of the panel PNGs; default `OUT/report`.
    pub png_dir: Option<PathBuf>,
    /// Most points shown in the 3-D view (evenly subsampled); at least 1.
    pub max_points: usize,
    /// Longest side of a map panel, pixels (maps are block-averaged down to it); 64..=8192.
    pub panel_side: usize,
    /// Longest side of a captured-frame panel, pixels; 64..=8192.
    pub frame_side: usize,
    /// Most captured frames shown.
    pub max_frames: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            html: None,
            png_dir: None,
            max_points: 200_000,
            panel_side: 1024,
            frame_side: 640,
            max_frames: 36,
        }
    }
}

impl ReportOptions {
    /// Checks the limits; the message names the option and the limit.
    pub fn check(&self) -> Result<(), ReportError> {
        if self.max_points == 0 || self.max_points > 20_000_000 {
            let (option, value, limit) = ("max points", self.max_points, "1..=20000000");
            return Err(ReportError::OutOfRange { option, value, limit });
        }
        for (option, value) in [("panel side", self.panel_side), ("frame side", self.frame_side)] {
            if !(64..=8192).contains(&value) {
                let limit = "64..=8192 pixels";
                return Err(ReportError::OutOfRange { option, value, limit });
            }
        }
        Ok(())
    }
}

/// What [`build`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportSummary {
    /// The HTML page.
    pub html: PathBuf,
    /// Its size in bytes.
    pub html_bytes: usize,
    /// The panel PNGs, in page order.
    pub pngs: Vec<PathBuf>,
    /// Points shown in the 3-D view.
    pub points_shown: usize,
    /// Points in `points.ply`.
    pub points_total: usize,
    /// What is missing or could not be shown, and why.
    pub notes: Vec<String>,
}

/// A mark drawn on a map, in full-resolution pixel coordinates.
#[derive(Debug, Clone, PartialEq)]
enum Overlay {
    /// The FTP band-pass window: `rect` or elliptical, centre and semi-axes.
    Window { rect: bool, cx: f64, cy: f64, rx: f64, ry: f64, label: String },
    /// A marked point (detected +1 order), with a label.
    Point { x: f64, y: f64, label: String },
}

/// A lateral scale bar: `mm_per_px` at the median depth.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ScaleBar {
    mm_per_px: f64,
    z_mm: f64,
}

/// One panel before rendering.
struct Panel {
    info: KindInfo,
    kind: String,
    source: String,
    map: Map,
    overlays: Vec<Overlay>,
    scale_bar: Option<ScaleBar>,
    max_side: usize,
    spectrum: bool,
}

fn nonempty(s: &Option<String>) -> Option<&str> {
    s.as_deref().map(str::trim).filter(|s| !s.is_empty())
}

/// `δ = 2πk/N` (times the shift sign) as a multiple of π, e.g. `3π/2`.
fn delta_text(k: u32, n: u32, shift: i8) -> String {
    fn gcd(a: i64, b: i64) -> i64 {
        if b == 0 { a.abs() } else { gcd(b, a % b) }
    }
    let (num, den) = (2 * i64::from(k) * i64::from(shift), i64::from(n.max(1)));
    if num == 0 {
        return "0".into();
    }
    let g = gcd(num, den).max(1);
    let (a, b) = (num / g, den / g);
    let sign = if a < 0 { "−" } else { "" };
    let a = a.abs();
    let head = if a == 1 { "π".to_owned() } else { format!("{a}π") };
    if b == 1 { format!("{sign}{head}") } else { format!("{sign}{head}/{b}") }
}

fn fmt_value(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v.abs() >= 1e5 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        let d = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.d$}")
    }
}

fn percentile(data: &[f32], p: f64) -> Option<f32> {
    let mut v: Vec<f32> = data.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f32::total_cmp);
    Some(v[((v.len() - 1) as f64 * p).round() as usize])
}

fn gradient_css(cm: Colormap) -> String {
    let stops: Vec<String> = (0..=10)
        .map(|i| {
            let c = cm.rgb(i as f32 / 10.0);
            format!("rgb({},{},{}) {}%", c[0], c[1], c[2], i * 10)
        })
        .collect();
    format!("linear-gradient(to right, {})", stops.join(", "))
}

fn json_short(v: &serde_json::Value) -> String {
    let s = json_text(v);
    if s.chars().count() > 240 {
        format!("{}…", s.chars().take(240).collect::<String>())
    } else {
        s
    }
}

/// A manifest value as text for people: numbers rounded, arrays as lists, objects as
/// `key = value` pairs (nested in parentheses), not JSON syntax.
fn json_text(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.as_f64().map_or(n.to_string(), fmt_value),
        Value::Array(a) => a.iter().map(json_text).collect::<Vec<_>>().join(", "),
        Value::Object(o) => o
            .iter()
            .map(|(k, v)| {
                let t = json_text(v);
                let t = if matches!(v, Value::Object(_)) { format!("({t})") } else { t };
                format!("{} = {t}", k.replace('_', " "))
            })
            .collect::<Vec<_>>()
            .join("; "),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        Value::Null => "–".into(),
    }
}

/// Draws the marks of a panel on its coloured map (which is `1/factor` of full resolution).
fn draw_overlays(img: &mut RgbaImage, overlays: &[Overlay], factor: f64, s: u32) {
    let cyan = [70, 230, 255, 255];
    let white = Rgba([255, 255, 255, 255]);
    for o in overlays {
        match o {
            Overlay::Window { rect, cx, cy, rx, ry, label } => {
                let (cx, cy, rx, ry) = (cx / factor, cy / factor, rx / factor, ry / factor);
                if *rect {
                    viz::draw_box(
                        img,
                        (cx - rx).round() as i64,
                        (cy - ry).round() as i64,
                        (cx + rx).round() as i64,
                        (cy + ry).round() as i64,
                        s,
                        cyan,
                    );
                } else {
                    viz::draw_ellipse(img, cx, cy, rx, ry, s + 1, cyan);
                }
                let ly = (cy - ry) as i64 - (viz::line_height(s) as i64);
                viz::draw_text(
                    img,
                    label,
                    (cx - rx) as i64 + s as i64,
                    ly.max(0) + s as i64,
                    s,
                    Rgba([0, 0, 0, 255]),
                );
                viz::draw_text(img, label, (cx - rx) as i64, ly.max(0), s, Rgba(cyan));
            }
            Overlay::Point { x, y, label } => {
                let (x, y) = (x / factor, y / factor);
                let r = 7.0 * s as f64;
                viz::draw_ellipse(img, x, y, r, r, s + 1, cyan);
                let (tx, ty) = ((x + r + 3.0 * s as f64) as i64, (y - r) as i64);
                viz::draw_text(img, label, tx + s as i64, ty + s as i64, s, Rgba([0, 0, 0, 255]));
                viz::draw_text(img, label, tx, ty, s, white);
            }
        }
    }
}

/// Draws a lateral scale bar in the bottom-left corner of a map at `1/factor` resolution.
fn draw_scale_bar(img: &mut RgbaImage, bar: ScaleBar, factor: f64, s: u32) {
    let px_mm = 1.0 / (bar.mm_per_px * factor); // display pixels per mm
    let width_mm = img.width() as f64 / px_mm;
    // Largest 1/2/5 × 10^k not above a quarter of the width.
    let target = width_mm / 4.0;
    let mag = 10f64.powf(target.log10().floor());
    let len_mm = [5.0, 2.0, 1.0].iter().map(|m| m * mag).find(|&l| l <= target).unwrap_or(mag);
    let len_px = (len_mm * px_mm).round() as i64;
    if len_px < 4 {
        return;
    }
    let (x0, y0) = (10 * s as i64, img.height() as i64 - 12 * s as i64);
    let th = 4 * s as i64;
    let black = Rgba([0, 0, 0, 255]);
    let white = Rgba([255, 255, 255, 255]);
    for y in y0 - 1..=y0 + th {
        for x in x0 - 1..=x0 + len_px {
            let edge = y == y0 - 1 || y == y0 + th || x == x0 - 1 || x == x0 + len_px;
            if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                img.put_pixel(x as u32, y as u32, if edge { black } else { white });
            }
        }
    }
    let label = format!("{} mm", fmt_value(len_mm));
    let ly = y0 - viz::line_height(s) as i64;
    viz::draw_text(img, &label, x0 + s as i64, ly + s as i64, s, black);
    viz::draw_text(img, &label, x0, ly, s, white);
    let _ = bar.z_mm;
}

/// The central part of a spectrum panel that holds its marks (2.5× their distance from DC, at
/// least ±32 bins), so the ±1 order lobes are large enough to see; `None` when the panel has no
/// marks or the crop would not be smaller.
fn crop_spectrum(p: &Panel) -> Option<(Panel, String)> {
    let (w, h) = (p.map.width as f64, p.map.height as f64);
    let (dcx, dcy) = ((p.map.width / 2) as f64, (p.map.height / 2) as f64);
    let reach = p
        .overlays
        .iter()
        .map(|o| match o {
            Overlay::Window { cx, cy, rx, ry, .. } => {
                ((cx - dcx).abs() + rx).max((cy - dcy).abs() + ry)
            }
            Overlay::Point { x, y, .. } => (x - dcx).abs().max((y - dcy).abs()),
        })
        .fold(0.0f64, f64::max);
    if reach <= 0.0 {
        return None;
    }
    let half = (2.5 * reach).max(32.0).ceil();
    if 2.0 * half >= w.min(h) {
        return None;
    }
    let (x0, y0) = ((dcx - half).max(0.0) as usize, (dcy - half).max(0.0) as usize);
    let (x1, y1) =
        (((dcx + half) as usize).min(p.map.width), ((dcy + half) as usize).min(p.map.height));
    let (cw, ch) = (x1 - x0, y1 - y0);
    let mut data = Vec::with_capacity(cw * ch);
    for y in y0..y1 {
        data.extend_from_slice(&p.map.data[y * p.map.width + x0..y * p.map.width + x1]);
    }
    let shift = |o: &Overlay| match o.clone() {
        Overlay::Window { rect, cx, cy, rx, ry, label } => {
            Overlay::Window { rect, cx: cx - x0 as f64, cy: cy - y0 as f64, rx, ry, label }
        }
        Overlay::Point { x, y, label } => {
            Overlay::Point { x: x - x0 as f64, y: y - y0 as f64, label }
        }
    };
    let panel = Panel {
        info: p.info.clone(),
        kind: p.kind.clone(),
        source: p.source.clone(),
        map: Map { width: cw, height: ch, data },
        overlays: p.overlays.iter().map(shift).collect(),
        scale_bar: None,
        max_side: p.max_side,
        spectrum: false,
    };
    Some((panel, format!("central |u| ≤ {half}, |v| ≤ {half} bins of {w}×{h} shown")))
}

/// Renders a panel to PNG bytes; returns the PNG and a description of the value range.
fn render(p: &Panel, title: &str) -> Result<(Vec<u8>, String), ReportError> {
    let err = |source| ReportError::Render { what: title.to_owned(), source };
    if let Some((cropped, note)) = p.spectrum.then(|| crop_spectrum(p)).flatten() {
        let (png, desc) = render(&cropped, title)?;
        return Ok((png, format!("{desc} · {note}")));
    }
    let (w, h) = (p.map.width, p.map.height);
    let factor = viz::downscale_factor(w, h, p.max_side);
    let (data, nw, nh) = if p.spectrum {
        viz::downscale_max(&p.map.data, w, h, p.max_side)
    } else {
        viz::downscale(&p.map.data, w, h, p.max_side)
    }
    .map_err(err)?;
    let range = viz::resolve_range(&data, p.info.range).unwrap_or((0.0, 1.0));
    let style = MapStyle {
        range: Range::Fixed(range.0, range.1),
        colorbar: p.kind != "mask",
        ..MapStyle::new(p.info.colormap, &p.info.label, &p.info.units).with_title(title)
    };
    let mut img =
        viz::colorize(&data, nw, nh, style.colormap, range, style.invalid).map_err(err)?;
    let s = viz::text_scale(nw as u32, nh as u32);
    draw_overlays(&mut img, &p.overlays, factor as f64, s);
    if let Some(bar) = p.scale_bar {
        draw_scale_bar(&mut img, bar, factor as f64, s);
    }
    let out = viz::decorate(&img, range, &style);
    let png = viz::encode_png(&out).map_err(err)?;
    let units = if p.info.units.is_empty() { String::new() } else { format!(" {}", p.info.units) };
    let desc = format!(
        "colour range {} … {}{units}",
        fmt_value(range.0.into()),
        fmt_value(range.1.into())
    );
    Ok((png, desc))
}

fn section_intro(s: Section, ctx: &Context) -> String {
    let n = ctx.steps.map_or("N".to_owned(), |n| n.to_string());
    match s {
        Section::Frames => {
            if ctx.ftp {
                "The projector shows sine fringes and the camera records how the object distorts \
             them (eq. 3). Fourier transform profilometry needs a single frame."
                    .into()
            } else {
                format!(
                    "The projector shows sine fringes and the camera records how the object distorts \
                 them. Each frequency is shown {n} times, shifted by δ = 2π/{n} each time \
                 (eq. 9; for four steps these are eqs. 11–14), so that background A, contrast B \
                 and phase φ can be solved for at every pixel."
                )
            }
        }
        Section::Spectrum => "The same frame in the frequency domain (§2.2.1). Straight fringes \
             are a single spatial frequency, so they become two bright lobes either side of the \
             centre; the object's shape widens the lobes. FTP cuts one lobe out with a window, so \
             the zero order (background) and noise are suppressed."
            .into(),
        Section::Wrapped => "The arctangent only returns angles between −π and +π, so the phase \
             restarts at every fringe (it is “wrapped”). Each frequency gives one such sawtooth."
            .into(),
        Section::Beats => "Multi-frequency heterodyne (§2.3.2): the difference of two wrapped \
             phases behaves like a fringe of the difference frequency, much wider than either. \
             Repeating this yields a phase with a single fringe across the field."
            .into(),
        Section::Orders => "Unwrapping means finding for every pixel the integer k in \
             φ = φ̂ + 2πk (eq. 15): which fringe, counted from the edge, the pixel lies on."
            .into(),
        Section::Unwrapped => "With the fringe order added, the phase rises smoothly across the \
             whole field. It identifies the projector column that lit each pixel, which is what \
             triangulation needs."
            .into(),
        Section::Quality => "How much to trust each pixel: strong fringe contrast means a \
             precise phase; shadows and dark or shiny surfaces have little contrast and are \
             masked out."
            .into(),
        Section::Error => "The capture was simulated, so the true answer is known. The \
             difference shows how big the random error is and where systematic errors sit."
            .into(),
        Section::Height => "The result: the surface in millimetres. The colour bar gives the \
             height; the white bar in the corner gives the lateral scale."
            .into(),
        Section::Other => "Further intermediate maps written by the reconstruction.".into(),
    }
}

fn pipeline_steps(m: &Manifest, ctx: &Context) -> Vec<(String, String)> {
    let fs: Vec<String> = m.frequencies.iter().map(|f| format!("{f}")).collect();
    let fs = if fs.is_empty() { "?".to_owned() } else { fs.join(", ") };
    let unwrap = m.unwrap.clone().unwrap_or_else(|| "?".into());
    let mut v = Vec::new();
    if ctx.ftp {
        v.push(("Capture one fringe frame.".to_owned(), "eq. 3".to_owned()));
        v.push((
            "2-D Fourier transform: zero order at the centre, ±1 order lobes at ±f₀.".into(),
            "eqs. 4–7".into(),
        ));
        v.push((
            "Window the +1 lobe, inverse transform, take the angle: wrapped phase.".into(),
            "eq. 8".into(),
        ));
        v.push((format!("Unwrap ({unwrap}): φ = φ̂ + 2πk."), "eq. 15".into()));
    } else {
        let n = ctx.steps.map_or("N".into(), |n| n.to_string());
        v.push((
            format!("Capture {n} phase-shifted frames for each frequency f = {fs}."),
            "eq. 9, eqs. 11–14".into(),
        ));
        v.push((
            "Wrapped phase of each frequency from its shifted frames.".into(),
            "eq. 10".into(),
        ));
        if unwrap == "heterodyne" {
            v.push((
                "Beat phases of frequency pairs, then of the beats.".into(),
                "eqs. 16–18".into(),
            ));
            v.push((
                "Beat frequencies f₁₂ = f₁ − f₂, f₂₃ = f₂ − f₃, f₁₂₃ = f₁₂ − f₂₃.".into(),
                "eqs. 19–21".into(),
            ));
            v.push((
                "Fringe orders from the coarsest beat down to f₁, and the unwrapped phase.".into(),
                "eqs. 22–25".into(),
            ));
        } else {
            v.push((
                format!("Fringe orders by {unwrap} unwrapping: φ = φ̂ + 2πk."),
                "eq. 15".into(),
            ));
        }
    }
    v.push((
        "Triangulate: intersect each camera ray with the projector plane of its phase → depth and 3-D points.".into(),
        "Fig. 4 geometry".into(),
    ));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Manifest values read as text, not JSON: rounded numbers, lists, `key = value` pairs.
    #[test]
    fn manifest_values_read_as_text() {
        let v = serde_json::json!({"amplitude_rad": 0.0053424937, "gamma_corrected": false,
            "window": {"center": [12.5, 0], "shape": "hann"}, "note": null});
        assert_eq!(
            json_short(&v),
            "amplitude rad = 0.005342; gamma corrected = no; note = –; \
             window = (center = 12.50, 0; shape = hann)"
        );
        let long = serde_json::json!({"text": "x".repeat(500)});
        assert_eq!(json_short(&long).chars().count(), 241);
    }

    #[test]
    fn delta_is_a_multiple_of_pi() {
        let d: Vec<String> = (0..4).map(|k| delta_text(k, 4, 1)).collect();
        assert_eq!(d, ["0", "π/2", "π", "3π/2"]);
        assert_eq!(delta_text(1, 3, -1), "−2π/3");
        assert_eq!(delta_text(2, 6, 1), "2π/3");
    }

    #[test]
    fn options_are_checked() {
        assert!(ReportOptions::default().check().is_ok());
        let e = ReportOptions { max_points: 0, ..Default::default() }.check().unwrap_err();
        assert!(e.to_string().contains("max points"));
        let e = ReportOptions { panel_side: 10, ..Default::default() }.check().unwrap_err();
        assert!(e.to_string().contains("64..=8192"));
    }
}
