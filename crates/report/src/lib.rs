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

pub mod cloud;
pub mod example;
pub mod guard;
pub mod html;
pub mod kinds;
pub mod manifest;
pub mod maps;

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CaptureSpec, RIG_FILE};
use fringe_recon::io::ply;
use fringe_recon::rig::Rig;
use fringe_recon::viz::{self, Colormap, MapStyle, Range, VizError};
use image::{Rgba, RgbaImage};

use crate::cloud::Cloud;
use crate::html::{CloudHtml, FigureHtml, PageHtml};
use crate::kinds::{Context, KindInfo, Section};
use crate::manifest::Manifest;
use crate::maps::Map;

/// Errors that stop a report. Problems with single panels do not: they become notes on the
/// page and in [`ReportSummary::notes`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The OUT folder does not exist.
    #[error("{0}: not a folder (expected the OUT folder of `fringe reconstruct`)")]
    NotAFolder(PathBuf),
    /// `reconstruction.json` is missing or malformed.
    #[error("{path}: {message}")]
    Manifest {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An option is out of range.
    #[error("{0}")]
    Option(String),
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
            return Err(ReportError::Option(format!(
                "max points must be 1..=20000000 (got {})",
                self.max_points
            )));
        }
        for (name, v) in [("panel side", self.panel_side), ("frame side", self.frame_side)] {
            if !(64..=8192).contains(&v) {
                return Err(ReportError::Option(format!(
                    "{name} must be 64..=8192 pixels (got {v})"
                )));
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

/// Writes the report of OUT folder `out_dir`; see the crate docs.
pub fn build(out_dir: &Path, opts: &ReportOptions) -> Result<ReportSummary, ReportError> {
    opts.check()?;
    if !out_dir.is_dir() {
        return Err(ReportError::NotAFolder(out_dir.to_path_buf()));
    }
    let m = Manifest::load(out_dir)?;
    guard::check_panel_count(&m, &out_dir.join(manifest::MANIFEST_FILE))?;
    let ctx = Context {
        ftp: m.is_ftp(),
        unwrap: m.unwrap.clone(),
        frequencies: m.frequencies.clone(),
        steps: m.steps,
    };
    let mut notes: Vec<String> = Vec::new();
    let mut panels: Vec<Panel> = Vec::new();

    // ---- captured frames (from the capture folder)
    let capture_dir = m.capture.as_ref().map(PathBuf::from);
    let mut first_frame: Option<(Map, String)> = None;
    let mut rig: Option<Rig> = None;
    match &capture_dir {
        Some(dir) if dir.is_dir() => {
            let rig_path = dir.join(RIG_FILE);
            if rig_path.is_file() {
                match Rig::load(&rig_path) {
                    Ok(r) => rig = Some(r),
                    Err(e) => notes.push(format!("rig.toml not used: {e}")),
                }
            }
            match CaptureSpec::load(dir) {
                Ok(spec) => {
                    let steps = spec.pattern.steps.max(1) as usize;
                    let total = spec.images.files.len();
                    if total > opts.max_frames {
                        notes.push(format!(
                            "The capture has {total} frames; the first {} are shown.",
                            opts.max_frames
                        ));
                    }
                    for (i, file) in spec.images.files.iter().enumerate().take(opts.max_frames) {
                        let path = dir.join(file);
                        let img = std::fs::read(&path)
                            .map_err(|e| e.to_string())
                            .and_then(|b| maps::decode_image(&b));
                        let img = match img {
                            Ok(g) => g,
                            Err(e) => {
                                notes.push(format!("frame {} not shown: {e}", path.display()));
                                continue;
                            }
                        };
                        let (fi, k) = (i / steps, (i % steps) as u32);
                        let f = spec.pattern.frequencies.get(fi).copied().unwrap_or(0);
                        let delta = delta_text(k, spec.pattern.steps, spec.pattern.shift);
                        let mut info = kinds::describe("frame", file, &ctx);
                        info.title = if spec.pattern.steps > 1 {
                            format!("Frame f = {f}, step k = {k} (δ = {delta})")
                        } else {
                            format!("Frame f = {f}")
                        };
                        info.range = Range::Fixed(0.0, img.full_scale);
                        if first_frame.is_none() {
                            first_frame = Some((img.map.clone(), file.clone()));
                        }
                        panels.push(Panel {
                            info,
                            kind: "frame".into(),
                            source: format!("capture: {}", path.display()),
                            map: img.map,
                            overlays: Vec::new(),
                            scale_bar: None,
                            max_side: opts.frame_side,
                            spectrum: false,
                        });
                    }
                }
                Err(e) => notes.push(format!("Captured frames not shown: {e}")),
            }
        }
        Some(dir) => notes.push(format!(
            "Captured frames not shown: the capture folder {} named in the manifest is not there.",
            dir.display()
        )),
        None => {
            notes.push("Captured frames not shown: the manifest names no capture folder.".into())
        }
    }

    // ---- listed panels, rendered generically by kind
    // DC pixel of the shifted spectrum: `ftp.spectrum_dc` when the writer states it, else
    // `(W/2, H/2)` (the output folder's fft-shift convention).
    let dc = m.ftp.as_ref().and_then(|f| f.extra.get("spectrum_dc")).and_then(|v| {
        let a = v.as_array()?;
        Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?])
    });
    let window_overlay = |w: &manifest::FtpWindow, width: usize, height: usize| Overlay::Window {
        rect: w.shape.starts_with("rect"),
        cx: dc.map_or((width / 2) as f64, |d| d[0]) + w.center[0],
        cy: dc.map_or((height / 2) as f64, |d| d[1]) + w.center[1],
        rx: w.radius[0].abs(),
        ry: w.radius[1].abs(),
        label: format!("{} window", w.shape),
    };
    let ftp_window = m.ftp.as_ref().and_then(|f| f.window.clone());
    if m.panels.is_empty() {
        notes.push(
            "No intermediate maps (wrapped phases, beats, fringe orders): reconstruct with \
             `fringe reconstruct ... --intermediates` to have them in the report."
                .into(),
        );
    }
    let mut listed: Vec<&str> = Vec::new();
    for entry in &m.panels {
        let path = match guard::panel_path(out_dir, &entry.file, &m) {
            Ok(p) => p,
            Err(e) => {
                notes.push(format!("panel {} ({}) not shown: {e}", entry.file, entry.kind));
                continue;
            }
        };
        let map = match maps::read_map(&path) {
            Ok(map) => map,
            Err(e) => {
                notes.push(format!("panel {} ({}) not shown: {e}", entry.file, entry.kind));
                continue;
            }
        };
        let mut info = kinds::describe(&entry.kind, &entry.file, &ctx);
        if let Some(t) = nonempty(&entry.title) {
            info.title = t.to_owned();
        }
        if let Some(eq) = nonempty(&entry.equation) {
            info.equation = eq.to_owned();
        }
        if let Some(u) = nonempty(&entry.units) {
            info.units = u.to_owned();
        }
        if let Some(c) = nonempty(&entry.caption) {
            info.caption = c.to_owned();
        }
        let mut overlays = Vec::new();
        if let (true, Some(w)) = (entry.kind == "spectrum", &ftp_window) {
            overlays.push(window_overlay(w, map.width, map.height));
        }
        listed.push(entry.kind.as_str());
        panels.push(Panel {
            spectrum: entry.kind == "spectrum",
            info,
            kind: entry.kind.clone(),
            source: entry.file.clone(),
            map,
            overlays,
            scale_bar: None,
            max_side: opts.panel_side,
        });
    }
    let has = |k: &str| listed.contains(&k);

    // ---- spectrum: from the manifest's ftp table, or computed here from one frame
    if !has("spectrum") {
        let ftp_spec = m.ftp.as_ref().and_then(|f| f.spectrum.clone());
        let from_file = ftp_spec.as_ref().and_then(|f| match maps::read_map(&out_dir.join(f)) {
            Ok(map) => Some((map, f.clone())),
            Err(e) => {
                notes.push(format!("FTP spectrum {f} not shown: {e}"));
                None
            }
        });
        if let Some((map, file)) = from_file {
            let mut info = kinds::describe("spectrum", &file, &ctx);
            info.title = "Log-magnitude spectrum with the FTP filter window".into();
            let overlays =
                ftp_window.iter().map(|w| window_overlay(w, map.width, map.height)).collect();
            panels.push(Panel {
                info,
                kind: "spectrum".into(),
                source: file,
                map,
                overlays,
                scale_bar: None,
                max_side: opts.panel_side,
                spectrum: true,
            });
        } else if let Some((frame, file)) = &first_frame {
            let spec = maps::log_spectrum(frame);
            let mut info = kinds::describe("spectrum", "spectrum", &ctx);
            info.title = format!("Log-magnitude spectrum of frame {file}");
            info.equation = "eq. 7".into();
            let mut overlays = Vec::new();
            let peak = maps::first_order_peak(&spec);
            if let Some([u, v]) = peak {
                overlays.push(Overlay::Point {
                    x: (spec.width / 2) as f64 + u,
                    y: (spec.height / 2) as f64 + v,
                    label: "+1 order".into(),
                });
            }
            info.caption = format!(
                "{} This reconstruction used {} and no FTP filter was applied: the report \
                 computed this spectrum of frame {file} itself (mean removed, borders tapered) \
                 and marked the strongest first-order lobe{}; the centre of the spectrum is \
                 shown enlarged.",
                info.caption,
                m.method.as_deref().unwrap_or("phase shifting"),
                peak.map(|[u, v]| format!(" at (u, v) = ({u:.0}, {v:.0}) bins"))
                    .unwrap_or_default()
            );
            panels.push(Panel {
                info,
                kind: "spectrum".into(),
                source: format!("computed from capture frame {file}"),
                map: spec,
                overlays,
                scale_bar: None,
                max_side: opts.panel_side,
                spectrum: true,
            });
        } else {
            notes.push("No spectrum shown: no FTP spectrum in the manifest and no captured frame to transform.".into());
        }
    }

    // ---- standard outputs not listed as panels
    let phase_f = m
        .extra
        .get("phase_frequency")
        .map(json_short)
        .or_else(|| m.frequencies.first().map(|f| format!("{f}")));
    let add_file = |kind: &str,
                    file: &str,
                    title: Option<String>,
                    panels: &mut Vec<Panel>,
                    notes: &mut Vec<String>| {
        let path = out_dir.join(file);
        if !path.is_file() {
            return None;
        }
        match maps::read_map(&path) {
            Ok(map) => {
                let mut info = kinds::describe(kind, file, &ctx);
                if let Some(t) = title {
                    info.title = t;
                }
                panels.push(Panel {
                    info,
                    kind: kind.into(),
                    source: file.into(),
                    map: map.clone(),
                    overlays: Vec::new(),
                    scale_bar: None,
                    max_side: opts.panel_side,
                    spectrum: false,
                });
                Some(map)
            }
            Err(e) => {
                notes.push(format!("{file} not shown: {e}"));
                None
            }
        }
    };
    if !has("unwrapped_phase") {
        let t = phase_f.as_ref().map(|f| format!("Unwrapped phase φ, f = {f}"));
        add_file("unwrapped_phase", "phase.npy", t, &mut panels, &mut notes);
    }
    if !has("modulation") {
        add_file("modulation", "modulation.npy", None, &mut panels, &mut notes);
    }
    if !has("mask") {
        add_file("mask", "mask.png", None, &mut panels, &mut notes);
    }

    // Depth: height map (unless listed), lateral scale, depth error fallback.
    let depth = out_dir.join("depth.npy");
    let depth = if depth.is_file() {
        match maps::read_map(&depth) {
            Ok(d) => Some(d),
            Err(e) => {
                notes.push(format!("depth.npy not used: {e}"));
                None
            }
        }
    } else {
        None
    };
    let scale_bar = match (&rig, &depth) {
        (Some(r), Some(d)) => percentile(&d.data, 0.5)
            .map(|z| ScaleBar { mm_per_px: f64::from(z) / r.camera.fx, z_mm: f64::from(z) }),
        _ => None,
    };
    if has("height") {
        for p in panels.iter_mut().filter(|p| p.kind == "height") {
            p.scale_bar = scale_bar;
        }
    } else if let Some(d) = &depth {
        if let Some(z_far) = percentile(&d.data, 0.99) {
            let data = d.data.iter().map(|&z| z_far - z).collect();
            let mut info = kinds::describe("height", "depth.npy", &ctx);
            info.title = "Height map".into();
            info.caption = format!(
                "{} Computed from depth.npy as h = z_far − z: the height towards the camera above \
                 the farthest surface (z_far = {} mm, the 99th percentile of the depth). Yellow = \
                 closest to the camera.{}",
                info.caption,
                fmt_value(z_far.into()),
                scale_bar
                    .map(|b| format!(
                        " The scale bar is the lateral size at the median depth z = {} mm.",
                        fmt_value(b.z_mm)
                    ))
                    .unwrap_or_default()
            );
            panels.push(Panel {
                info,
                kind: "height".into(),
                source: "depth.npy".into(),
                map: Map { width: d.width, height: d.height, data },
                overlays: Vec::new(),
                scale_bar,
                max_side: opts.panel_side,
                spectrum: false,
            });
        }
    } else {
        notes.push("No height map: the OUT folder has no depth.npy (reconstruct with a rig.toml to get one).".into());
    }
    // The phase error map of `fringe eval` (evaluation.json), when no error panel is listed.
    let eval_map = out_dir.join("phase_error.npy");
    if !has("error") && out_dir.join("evaluation.json").is_file() && eval_map.is_file() {
        match maps::read_map(&eval_map) {
            Ok(map) => {
                let mut info = kinds::describe("error", "phase_error.npy", &ctx);
                info.title = "Phase error vs. ground truth (fringe eval)".into();
                panels.push(Panel {
                    info,
                    kind: "error".into(),
                    source: "phase_error.npy".into(),
                    map,
                    overlays: Vec::new(),
                    scale_bar: None,
                    max_side: opts.panel_side,
                    spectrum: false,
                });
            }
            Err(e) => notes.push(format!("Phase error map not shown: {e}")),
        }
    }
    // The depth error is shown next to a listed (phase) error map, unless one is listed.
    let depth_error_listed = m.panels.iter().any(|p| p.kind == "error" && p.file.contains("depth"));
    if !depth_error_listed {
        let truth_depth = capture_dir.as_ref().map(|d| d.join("truth").join("depth.npy"));
        match (&depth, truth_depth.filter(|p| p.is_file())) {
            (Some(d), Some(tp)) => match maps::read_map(&tp) {
                Ok(t) if (t.width, t.height) == (d.width, d.height) => {
                    let data = d.data.iter().zip(&t.data).map(|(a, b)| a - b).collect();
                    let mut info = kinds::describe("error", "depth_error", &ctx);
                    info.title = "Depth error vs. ground truth".into();
                    info.label = "depth error".into();
                    info.units = "mm".into();
                    info.caption = "Measured minus true depth from the simulator, mm (blue = \
                                    measured too near, red = too far). Noise shows as fine \
                                    grain; masked pixels are grey."
                        .into();
                    panels.push(Panel {
                        info,
                        kind: "error".into(),
                        source: format!("depth.npy − {}", tp.display()),
                        map: Map { width: d.width, height: d.height, data },
                        overlays: Vec::new(),
                        scale_bar: None,
                        max_side: opts.panel_side,
                        spectrum: false,
                    });
                }
                Ok(_) => notes
                    .push("Depth error not shown: truth/depth.npy has a different size.".into()),
                Err(e) => notes.push(format!("Depth error not shown: {e}")),
            },
            _ if m.truth.is_some() && !has("error") => notes.push(
                "No error map: the manifest lists no error panel and there is no depth to compare."
                    .into(),
            ),
            _ => {}
        }
    }

    // ---- order, number, render, write PNGs
    panels.sort_by_key(|p| p.info.section); // stable: keeps manifest order within a section
    let png_dir = opts.png_dir.clone().unwrap_or_else(|| out_dir.join("report"));
    std::fs::create_dir_all(&png_dir)
        .map_err(|source| ReportError::Write { path: png_dir.clone(), source })?;
    let mut pngs = Vec::new();
    let mut sections: Vec<(Section, String, Vec<FigureHtml>)> =
        Section::ALL.iter().map(|&s| (s, section_intro(s, &ctx), Vec::new())).collect();
    let safe = |k: &str| -> String {
        k.chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' })
            .collect()
    };
    for (i, p) in panels.iter().enumerate() {
        let number = i + 1;
        let title = format!("{number}. {}", p.info.title);
        let (png, range) = render(p, &title)?;
        let name = format!("{number:02}_{}.png", safe(&p.kind));
        let path = png_dir.join(&name);
        fringe_recon::io::atomic_write(&path, &png)
            .map_err(|source| ReportError::Write { path: path.clone(), source })?;
        let valid = p.map.valid_fraction();
        let source = format!(
            "{} · {}×{} · valid {:.1}% · {} · PNG {}",
            p.source,
            p.map.width,
            p.map.height,
            100.0 * valid,
            range,
            path.strip_prefix(out_dir).unwrap_or(&path).display()
        );
        let idx = Section::ALL.iter().position(|&s| s == p.info.section).unwrap_or(0);
        // Frames share one caption: show it on the first only.
        let repeat =
            p.kind == "frame" && sections[idx].2.iter().any(|f| f.caption == p.info.caption);
        sections[idx].2.push(FigureHtml {
            number,
            title: p.info.title.clone(),
            equation: p.info.equation.clone(),
            caption: if repeat { String::new() } else { p.info.caption.clone() },
            source,
            png,
        });
        pngs.push(path);
    }

    // ---- point cloud
    let ply_path = out_dir.join("points.ply");
    let mut points = (0, 0);
    let cloud = if !ply_path.is_file() {
        Err("No point cloud: the OUT folder has no points.ply (reconstruct with a rig.toml to get one).".to_owned())
    } else {
        match std::fs::read(&ply_path).map_err(|e| e.to_string()).and_then(|b| ply::decode(&b)) {
            Err(e) => Err(format!("points.ply could not be read: {e}")),
            Ok(all) if all.is_empty() => Err("points.ply holds no points.".into()),
            Ok(all) => {
                let c = Cloud::new(&all, opts.max_points);
                points = (c.points.len(), c.total);
                let number = panels.len() + 1;
                let name = format!("{number:02}_points.png");
                let title = format!("{number}. Point cloud (fixed view, coloured by height)");
                let fallback = c.render(960, 620, &title);
                let fallback_png =
                    match &fallback {
                        Some(img) => Some(viz::encode_png(img).map_err(|source| {
                            ReportError::Render { what: title.clone(), source }
                        })?),
                        None => None,
                    };
                if let Some(png) = &fallback_png {
                    let path = png_dir.join(&name);
                    fringe_recon::io::atomic_write(&path, png)
                        .map_err(|source| ReportError::Write { path: path.clone(), source })?;
                    pngs.push(path);
                }
                let (_, extent) = c.centre_extent();
                let meta = serde_json::json!({
                    "n": c.points.len(), "total": c.total, "extent": extent,
                    "height_range_mm": [c.height_range.0, c.height_range.1],
                    "quality_range": [c.quality_range.0, c.quality_range.1],
                });
                Ok(CloudHtml {
                    number,
                    meta_json: meta.to_string(),
                    packed: c.pack(),
                    fallback_png,
                    caption: format!(
                        "Every valid pixel as a point in camera coordinates (mm). Colour by height \
                         (h = z_far − z, towards the camera, z_far = {} mm) or by quality (the \
                         modulation B of the pixel: bright = strong fringes, precise). {} of {} \
                         points shown{}.",
                        fmt_value(c.z_far.into()),
                        c.points.len(),
                        c.total,
                        if c.points.len() < c.total {
                            " (evenly subsampled; raise --max-points for more)"
                        } else {
                            ""
                        }
                    ),
                    legends: vec![
                        (
                            "height".into(),
                            gradient_css(Colormap::Viridis),
                            format!("{} mm", fmt_value(c.height_range.0.into())),
                            format!("{} mm", fmt_value(c.height_range.1.into())),
                        ),
                        (
                            "quality".into(),
                            gradient_css(Colormap::Inferno),
                            fmt_value(c.quality_range.0.into()),
                            fmt_value(c.quality_range.1.into()),
                        ),
                    ],
                    source: format!(
                        "points.ply · PNG {}/{name}",
                        png_dir.strip_prefix(out_dir).unwrap_or(&png_dir).display()
                    ),
                })
            }
        }
    };
    if let Err(why) = &cloud {
        notes.push(why.clone());
    }

    // ---- summary and page
    let mut summary: Vec<(String, String)> =
        vec![("OUT folder".into(), out_dir.display().to_string())];
    let mut row = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            summary.push((k.to_owned(), v));
        }
    };
    row("Capture", m.capture.clone());
    row("Method", m.method.clone());
    row("Unwrapping", m.unwrap.clone());
    row("Image size", m.width.zip(m.height).map(|(w, h)| format!("{w} × {h} pixels")));
    row(
        "Frequencies",
        (!m.frequencies.is_empty())
            .then(|| m.frequencies.iter().map(|f| format!("{f}")).collect::<Vec<_>>().join(", ")),
    );
    row("Phase steps", m.steps.map(|s| s.to_string()));
    row("Valid pixels", m.valid_fraction.map(|v| format!("{:.2}%", 100.0 * v)));
    if let Some(t) = &m.truth {
        for (k, v) in t {
            row(&format!("truth: {}", k.replace('_', " ")), Some(json_short(v)));
        }
    }
    if let Some(f) = &m.ftp {
        if let Some(w) = &f.window {
            row(
                "FTP window",
                Some(format!(
                    "{} centre (u, v) = ({}, {}) bins, semi-axes ({}, {}) bins",
                    w.shape,
                    fmt_value(w.center[0]),
                    fmt_value(w.center[1]),
                    fmt_value(w.radius[0]),
                    fmt_value(w.radius[1])
                )),
            );
        }
        for (k, v) in &f.extra {
            row(&format!("FTP {}", k.replace('_', " ")), Some(json_short(v)));
        }
    }
    for (k, v) in &m.extra {
        row(&k.replace('_', " "), Some(json_short(v)));
    }
    row(
        "Written by",
        Some(format!(
            "{} {}",
            m.tool.as_deref().unwrap_or("?"),
            m.version.as_deref().unwrap_or("")
        )),
    );

    let page = PageHtml {
        title: "Fringe projection: how this scan was reconstructed".into(),
        subtitle: format!(
            "{} · {} · {}",
            m.capture.as_deref().unwrap_or("unknown capture"),
            m.method.as_deref().unwrap_or("?"),
            m.unwrap.as_deref().unwrap_or("?")
        ),
        summary,
        steps: pipeline_steps(&m, &ctx),
        warnings: m.warnings.clone(),
        notes: notes.clone(),
        sections,
        cloud,
        footer: "Equation numbers refer to the fringe-projection paper in the project's \
                 reference folder (§2.2 phase calculation, §2.3 multi-frequency heterodyne). \
                 Written by fringe report; the page is self-contained and works offline."
            .into(),
    };
    let text = html::page(&page);
    let html_path = opts.html.clone().unwrap_or_else(|| out_dir.join("report.html"));
    fringe_recon::io::atomic_write(&html_path, text.as_bytes())
        .map_err(|source| ReportError::Write { path: html_path.clone(), source })?;
    Ok(ReportSummary {
        html: html_path,
        html_bytes: text.len(),
        pngs,
        points_shown: points.0,
        points_total: points.1,
        notes,
    })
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
