//! False-colour rendering of H×W maps (phase, modulation, height, error, spectra) to RGBA
//! images with a labelled colour bar, and PNG output.
//!
//! The pieces compose:
//! - [`colorize`] maps each value of a row-major `&[f32]` to a colour ([`Colormap`]); NaN (and
//!   ±inf) pixels are invalid and painted [`MapStyle::invalid`].
//! - [`decorate`] puts a coloured map (possibly with overlays drawn on it) on a white canvas
//!   with an optional title and a colour bar with tick labels, quantity name and units.
//! - [`render_map`] does both; [`save_png`] / [`encode_png`] write the result.
//!
//! ```
//! use fringe_recon::viz::{self, Colormap, MapStyle, Range};
//! let (w, h) = (64, 48);
//! let data: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.1).collect();
//! let style = MapStyle::new(Colormap::Viridis, "height", "mm").with_title("Height map");
//! let img = viz::render_map(&data, w, h, &style).unwrap();
//! assert!(img.width() > w as u32 && img.height() > h as u32);
//! # let _ = Range::Auto;
//! ```
//!
//! Text is drawn with a small 5×7 bitmap font defined in this module: the image crate has no
//! text rendering, and a font crate plus a font file would be far more than tick labels need.

use std::path::Path;

use image::{Rgba, RgbaImage};

/// Errors of rendering and writing maps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VizError {
    /// The data length is not `width * height`.
    #[error("map data has {got} values, expected {width}×{height} = {}", width * height)]
    SizeMismatch {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
        /// Values given.
        got: usize,
    },
    /// Width or height is zero, or too large for an image (limit 65535 per side).
    #[error("map size {width}×{height} is not drawable (each side must be 1..=65535)")]
    BadSize {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] image::ImageError),
    /// Writing the file failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// A colour map: a function from `t` in `[0, 1]` to an sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Colormap {
    /// Perceptually uniform blue–green–yellow (matplotlib's viridis, sampled at 10 stops):
    /// heights, unwrapped phase, modulation, orders.
    #[default]
    Viridis,
    /// Perceptually ordered black–purple–orange–yellow (inferno-like): spectra and other
    /// quantities spanning decades.
    Inferno,
    /// Cyclic (twilight-like, light–blue–dark–red–light): `t = 0` and `t = 1` are the same
    /// colour, so a wrapped phase shows no false edge at ±π.
    Cyclic,
    /// Diverging blue–white–red: signed errors centred on zero.
    Diverging,
    /// Black to white.
    Grey,
}

const VIRIDIS: [[u8; 3]; 10] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x28, 0x78],
    [0x3e, 0x4a, 0x89],
    [0x31, 0x68, 0x8e],
    [0x26, 0x82, 0x8e],
    [0x1f, 0x9e, 0x89],
    [0x35, 0xb7, 0x79],
    [0x6d, 0xcd, 0x59],
    [0xb4, 0xde, 0x2c],
    [0xfd, 0xe7, 0x25],
];
const INFERNO: [[u8; 3]; 9] = [
    [0x00, 0x00, 0x04],
    [0x1f, 0x0c, 0x48],
    [0x55, 0x0f, 0x6d],
    [0x88, 0x22, 0x6a],
    [0xba, 0x36, 0x55],
    [0xe3, 0x59, 0x33],
    [0xf9, 0x8e, 0x09],
    [0xf6, 0xd2, 0x46],
    [0xfc, 0xff, 0xa4],
];
// Closed loop: the last stop equals the first.
const CYCLIC: [[u8; 3]; 9] = [
    [0xe2, 0xd9, 0xe2],
    [0x9b, 0xb1, 0xcd],
    [0x5e, 0x7f, 0xbd],
    [0x5a, 0x3f, 0x9e],
    [0x2f, 0x14, 0x36],
    [0x7f, 0x2a, 0x4c],
    [0xb4, 0x52, 0x3f],
    [0xd1, 0x9a, 0x85],
    [0xe2, 0xd9, 0xe2],
];
const DIVERGING: [[u8; 3]; 5] = [
    [0x3b, 0x4c, 0xc0],
    [0x8d, 0xb0, 0xfe],
    [0xdd, 0xdd, 0xdd],
    [0xf4, 0x9a, 0x7b],
    [0xb4, 0x04, 0x26],
];

fn lerp_stops(stops: &[[u8; 3]], t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let pos = t * (stops.len() - 1) as f32;
    let i = (pos.floor() as usize).min(stops.len() - 2);
    let f = pos - i as f32;
    let (a, b) = (stops[i], stops[i + 1]);
    std::array::from_fn(|c| (a[c] as f32 + (b[c] as f32 - a[c] as f32) * f).round() as u8)
}

impl Colormap {
    /// The colour at `t` (clamped to `[0, 1]`; for [`Colormap::Cyclic`] taken modulo 1).
    pub fn rgb(self, t: f32) -> [u8; 3] {
        match self {
            Colormap::Viridis => lerp_stops(&VIRIDIS, t),
            Colormap::Inferno => lerp_stops(&INFERNO, t),
            Colormap::Cyclic => {
                lerp_stops(&CYCLIC, if t.is_finite() { t.rem_euclid(1.0) } else { 0.0 })
            }
            Colormap::Diverging => lerp_stops(&DIVERGING, t),
            Colormap::Grey => {
                let g = (if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 255.0).round() as u8;
                [g, g, g]
            }
        }
    }

    /// Lower-case name (`viridis`, `inferno`, `cyclic`, `diverging`, `grey`).
    pub fn name(self) -> &'static str {
        match self {
            Colormap::Viridis => "viridis",
            Colormap::Inferno => "inferno",
            Colormap::Cyclic => "cyclic",
            Colormap::Diverging => "diverging",
            Colormap::Grey => "grey",
        }
    }
}

/// How the value range mapped onto the colour map is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Range {
    /// Minimum to maximum of the finite values.
    #[default]
    Auto,
    /// The 1st to 99th percentile of the finite values: one hot pixel does not wash out the map.
    Robust,
    /// Symmetric about zero: `±max|v|` (robust, 99th percentile of `|v|`), for signed errors.
    Symmetric,
    /// Exactly `lo..hi`; values outside are clamped to the end colours.
    Fixed(f32, f32),
}

/// Style of a rendered map: colour map, range, the quantity shown and its units, title.
#[derive(Debug, Clone, PartialEq)]
pub struct MapStyle {
    /// The colour map.
    pub colormap: Colormap,
    /// Value range.
    pub range: Range,
    /// Quantity name shown along the colour bar (e.g. `height`); empty for none.
    pub label: String,
    /// Units shown with the label (e.g. `mm`, `rad`); empty for none.
    pub units: String,
    /// Title drawn above the map; `None` for none.
    pub title: Option<String>,
    /// Colour of invalid (NaN) pixels, RGBA.
    pub invalid: [u8; 4],
    /// Draw the colour bar (default true).
    pub colorbar: bool,
    /// Label ticks in multiples of π (default: automatically, when the range is `±π`-like and
    /// the units are `rad`).
    pub pi_ticks: Option<bool>,
}

impl MapStyle {
    /// A style with [`Range::Auto`], no title, dark grey invalid pixels and a colour bar.
    pub fn new(colormap: Colormap, label: &str, units: &str) -> Self {
        Self {
            colormap,
            range: Range::Auto,
            label: label.to_owned(),
            units: units.to_owned(),
            title: None,
            invalid: [60, 60, 60, 255],
            colorbar: true,
            pi_ticks: None,
        }
    }

    /// Sets the title.
    pub fn with_title(mut self, title: &str) -> Self {
        self.title = Some(title.to_owned());
        self
    }

    /// Sets the range.
    pub fn with_range(mut self, range: Range) -> Self {
        self.range = range;
        self
    }
}

fn check(data: &[f32], width: usize, height: usize) -> Result<(), VizError> {
    if width == 0 || height == 0 || width > 65535 || height > 65535 {
        return Err(VizError::BadSize { width, height });
    }
    if data.len() != width * height {
        return Err(VizError::SizeMismatch { width, height, got: data.len() });
    }
    Ok(())
}

fn percentile_sorted(sorted: &[f32], p: f32) -> f32 {
    let idx = ((sorted.len() - 1) as f32 * p).round() as usize;
    sorted[idx.min(sorted.len() - 1)]
}

/// Resolves a [`Range`] against the data: `None` when no value is finite. A degenerate range
/// (all values equal) is widened to `v ± max(0.5, 0.001·|v|)` so it maps.
pub fn resolve_range(data: &[f32], range: Range) -> Option<(f32, f32)> {
    let (lo, hi) = match range {
        Range::Fixed(lo, hi) => (lo.min(hi), lo.max(hi)),
        Range::Auto => {
            let mut it = data.iter().copied().filter(|v| v.is_finite());
            let first = it.next()?;
            it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v)))
        }
        Range::Robust | Range::Symmetric => {
            // Subsample big maps: percentiles of ~1M values are plenty.
            let step = (data.len() / 1_000_000).max(1);
            let mut v: Vec<f32> = data
                .iter()
                .step_by(step)
                .copied()
                .filter(|v| v.is_finite())
                .map(|v| if matches!(range, Range::Symmetric) { v.abs() } else { v })
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_unstable_by(f32::total_cmp);
            if matches!(range, Range::Symmetric) {
                let m = percentile_sorted(&v, 0.99);
                (-m, m)
            } else {
                (percentile_sorted(&v, 0.01), percentile_sorted(&v, 0.99))
            }
        }
    };
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    if hi - lo <= f32::EPSILON * lo.abs().max(hi.abs()).max(1.0) * 4.0 {
        let pad = (lo.abs() * 1e-3).max(0.5);
        return Some((lo - pad, hi + pad));
    }
    Some((lo, hi))
}

/// Maps each value to a colour, without title or colour bar: a `width × height` image.
/// Invalid (non-finite) values get `invalid`. `range` is the resolved `(lo, hi)`.
pub fn colorize(
    data: &[f32],
    width: usize,
    height: usize,
    colormap: Colormap,
    range: (f32, f32),
    invalid: [u8; 4],
) -> Result<RgbaImage, VizError> {
    check(data, width, height)?;
    // 256-entry lookup table: 8-bit output cannot show finer steps anyway.
    let lut: Vec<[u8; 3]> = (0..256).map(|i| colormap.rgb(i as f32 / 255.0)).collect();
    let (lo, hi) = range;
    let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
    let mut buf = Vec::with_capacity(width * height * 4);
    for &v in data {
        if v.is_finite() {
            let c = lut[((v - lo) * scale).round().clamp(0.0, 255.0) as usize];
            buf.extend_from_slice(&[c[0], c[1], c[2], 255]);
        } else {
            buf.extend_from_slice(&invalid);
        }
    }
    Ok(RgbaImage::from_raw(width as u32, height as u32, buf).expect("buffer sized above"))
}

/// Text scale (integer pixel multiple of the 5×7 font) suited to a map of this size.
pub fn text_scale(width: u32, height: u32) -> u32 {
    (width.max(height) / 450).clamp(1, 4)
}

/// Puts a coloured `map` on a white canvas with the style's title and colour bar (for the
/// value range `range`, which must be the one `map` was coloured with).
pub fn decorate(map: &RgbaImage, range: (f32, f32), style: &MapStyle) -> RgbaImage {
    let s = text_scale(map.width(), map.height());
    let margin = 8 * s;
    let line = LINE_HEIGHT * s;
    let ts = s * 2; // title scale
    let title_h = if style.title.is_some() { LINE_HEIGHT * ts + margin / 2 } else { 0 };

    let ticks = minus(ticks_for(range, style));
    let tick_w = ticks.iter().map(|(_, t)| text_width(t, s)).max().unwrap_or(0);
    let bar_w = 16 * s;
    let axis_label = match (style.label.is_empty(), style.units.is_empty()) {
        (true, true) => String::new(),
        (false, true) => style.label.clone(),
        (true, false) => format!("[{}]", style.units),
        (false, false) => format!("{} [{}]", style.label, style.units),
    };
    let side_w = if style.colorbar {
        let label_w = if axis_label.is_empty() { 0 } else { line + 2 * s };
        margin * 2 + bar_w + 6 * s + tick_w + 3 * s + label_w
    } else {
        0
    };
    let title_w = style.title.as_deref().map_or(0, |t| text_width(t, ts));
    let content_w = map.width() + side_w;
    let width = content_w.max(title_w) + 2 * margin;
    let height = map.height() + 2 * margin + title_h;
    let mut canvas = RgbaImage::from_pixel(width, height, Rgba([255, 255, 255, 255]));
    let black = Rgba([20, 20, 20, 255]);

    if let Some(title) = &style.title {
        draw_text(&mut canvas, title, margin as i64, (margin / 2) as i64, ts, black);
    }
    let mx = margin;
    let my = margin + title_h;
    image::imageops::overlay(&mut canvas, map, mx as i64, my as i64);

    if style.colorbar {
        let bx = mx + map.width() + margin * 2;
        let by = my;
        let bh = map.height();
        for y in 0..bh {
            // Top of the bar is the high end.
            let t = if bh > 1 { 1.0 - y as f32 / (bh - 1) as f32 } else { 0.5 };
            let c = style.colormap.rgb(t);
            for x in 0..bar_w {
                canvas.put_pixel(bx + x, by + y, Rgba([c[0], c[1], c[2], 255]));
            }
        }
        draw_rect(&mut canvas, bx as i64 - 1, by as i64 - 1, bar_w + 2, bh + 2, black);
        let (lo, hi) = range;
        for (v, text) in &ticks {
            let frac = if hi > lo { ((v - lo) / (hi - lo)) as f64 } else { 0.5 };
            let y = by as f64 + (1.0 - frac) * (bh.saturating_sub(1)) as f64;
            let y = y.round() as i64;
            for x in 0..3 * s {
                put(&mut canvas, (bx + bar_w + 1 + x) as i64, y, black);
                put(&mut canvas, (bx + x) as i64, y, black);
            }
            let ty = y - (GLYPH_H * s / 2) as i64;
            let ty = ty.clamp(0, height as i64 - (GLYPH_H * s) as i64);
            draw_text(&mut canvas, text, (bx + bar_w + 6 * s) as i64, ty, s, black);
        }
        if !axis_label.is_empty() {
            let lx = bx + bar_w + 6 * s + tick_w + 3 * s;
            let lw = text_width(&axis_label, s) as i64;
            // Rotated 90° counter-clockwise, centred on the bar.
            let cy = by as i64 + bh as i64 / 2 + lw / 2;
            draw_text_vertical(
                &mut canvas,
                &axis_label,
                lx as i64,
                cy.min(height as i64 - 1),
                s,
                black,
            );
        }
    }
    canvas
}

/// Colours a map and decorates it with the style's title and colour bar.
///
/// With [`Range::Auto`], a [`Colormap::Cyclic`] map in units of `rad` spans exactly `-π..π`.
/// A map with no finite value is drawn all-invalid with a `0..1` bar.
pub fn render_map(
    data: &[f32],
    width: usize,
    height: usize,
    style: &MapStyle,
) -> Result<RgbaImage, VizError> {
    check(data, width, height)?;
    let range = match style.range {
        // A wrapped phase is shown on its full period, so the cyclic map closes on itself.
        Range::Auto if style.colormap == Colormap::Cyclic && style.units == "rad" => {
            let pi = std::f32::consts::PI;
            (-pi, pi)
        }
        r => resolve_range(data, r).unwrap_or((0.0, 1.0)),
    };
    let map = colorize(data, width, height, style.colormap, range, style.invalid)?;
    Ok(decorate(&map, range, style))
}

/// Encodes an image as PNG bytes: as 8-bit grey when every pixel is an opaque grey, as RGB
/// when every pixel is opaque, else as RGBA (smaller files, same pixels when decoded to RGBA).
pub fn encode_png(img: &RgbaImage) -> Result<Vec<u8>, VizError> {
    let mut out = std::io::Cursor::new(Vec::new());
    let opaque = img.pixels().all(|p| p.0[3] == 255);
    let grey = opaque && img.pixels().all(|p| p.0[0] == p.0[1] && p.0[1] == p.0[2]);
    if grey {
        image::DynamicImage::ImageRgba8(img.clone())
            .into_luma8()
            .write_to(&mut out, image::ImageFormat::Png)?;
    } else if opaque {
        image::DynamicImage::ImageRgba8(img.clone())
            .into_rgb8()
            .write_to(&mut out, image::ImageFormat::Png)?;
    } else {
        img.write_to(&mut out, image::ImageFormat::Png)?;
    }
    Ok(out.into_inner())
}

/// Writes an image as PNG, atomically (temporary name, then rename).
pub fn save_png(path: &Path, img: &RgbaImage) -> Result<(), VizError> {
    let bytes = encode_png(img)?;
    crate::io::atomic_write(path, &bytes)
        .map_err(|source| VizError::Io { path: path.display().to_string(), source })
}

/// The integer factor by which [`downscale`] shrinks a `width × height` map so that neither
/// side exceeds `max_side` (1 when it already fits).
pub fn downscale_factor(width: usize, height: usize, max_side: usize) -> usize {
    width.max(height).div_ceil(max_side.max(1)).max(1)
}

/// Shrinks a map by [`downscale_factor`], averaging the finite values of each block (a block
/// with none stays NaN). Returns `(data, width, height)`; the data unchanged when it fits.
pub fn downscale(
    data: &[f32],
    width: usize,
    height: usize,
    max_side: usize,
) -> Result<(Vec<f32>, usize, usize), VizError> {
    reduce(data, width, height, max_side, false)
}

/// Like [`downscale`] but keeps the maximum of each block: narrow peaks (spectrum lobes) and
/// thin bright lines stay visible.
pub fn downscale_max(
    data: &[f32],
    width: usize,
    height: usize,
    max_side: usize,
) -> Result<(Vec<f32>, usize, usize), VizError> {
    reduce(data, width, height, max_side, true)
}

fn reduce(
    data: &[f32],
    width: usize,
    height: usize,
    max_side: usize,
    max: bool,
) -> Result<(Vec<f32>, usize, usize), VizError> {
    check(data, width, height)?;
    let f = downscale_factor(width, height, max_side);
    if f <= 1 {
        return Ok((data.to_vec(), width, height));
    }
    let (nw, nh) = (width.div_ceil(f), height.div_ceil(f));
    let mut acc = vec![if max { f64::NEG_INFINITY } else { 0.0 }; nw * nh];
    let mut cnt = vec![0u32; nw * nh];
    for y in 0..height {
        let row = &data[y * width..(y + 1) * width];
        let o = (y / f) * nw;
        for (x, &v) in row.iter().enumerate() {
            if v.is_finite() {
                let a = &mut acc[o + x / f];
                *a = if max { a.max(f64::from(v)) } else { *a + f64::from(v) };
                cnt[o + x / f] += 1;
            }
        }
    }
    let out = acc
        .iter()
        .zip(&cnt)
        .map(|(&s, &c)| match (c, max) {
            (0, _) => f32::NAN,
            (_, true) => s as f32,
            (c, false) => (s / f64::from(c)) as f32,
        })
        .collect();
    Ok((out, nw, nh))
}

// ---------------------------------------------------------------------------------------------
// Ticks

/// The tick values and their labels for a colour bar over `range`.
fn ticks_for(range: (f32, f32), style: &MapStyle) -> Vec<(f32, String)> {
    let (lo, hi) = range;
    let pi = std::f32::consts::PI;
    let pi_like = style.units == "rad" && (hi - lo) >= pi * 0.9;
    if style.pi_ticks.unwrap_or(pi_like) {
        let span = (hi - lo) / pi;
        // Step in halves of π when the span is small, else whole multiples (1, 2, 5, ... π).
        let step_pi = if span <= 3.0 { 0.5 } else { nice_step(span as f64 / 5.0) as f32 };
        let first = (lo / pi / step_pi).ceil() as i64;
        let last = (hi / pi / step_pi).floor() as i64;
        return (first..=last)
            .map(|i| {
                let m = i as f32 * step_pi;
                (m * pi, pi_label(m))
            })
            .collect();
    }
    nice_ticks(lo as f64, hi as f64, 5).into_iter().map(|(v, t)| (v as f32, t)).collect()
}

/// Tick labels use the typographic minus sign `−`, wider than a hyphen and easier to read.
fn minus(mut ticks: Vec<(f32, String)>) -> Vec<(f32, String)> {
    for (_, t) in &mut ticks {
        if let Some(rest) = t.strip_prefix('-') {
            *t = format!("−{rest}");
        }
    }
    ticks
}

fn pi_label(m: f32) -> String {
    let twice = (m * 2.0).round() as i64;
    if twice == 0 {
        return "0".into();
    }
    let sign = if twice < 0 { "-" } else { "" };
    let a = twice.abs();
    if a % 2 == 1 {
        if a == 1 { format!("{sign}π/2") } else { format!("{sign}{a}π/2") }
    } else if a == 2 {
        format!("{sign}π")
    } else {
        format!("{sign}{}π", a / 2)
    }
}

/// A "nice" step (1, 2 or 5 times a power of ten) near `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let n = raw / mag;
    let m = if n < 1.5 {
        1.0
    } else if n < 3.0 {
        2.0
    } else if n < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Up to about `target` nicely rounded ticks inside `lo..=hi`, with labels of just enough
/// decimals (or exponent notation for very large/small values).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<(f64, String)> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![(lo, format_tick(lo, 1.0))];
    }
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|i| {
            let v = i as f64 * step;
            (v, format_tick(v, step))
        })
        .collect()
}

fn format_tick(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
    let big = v.abs().max(step);
    if big >= 1e6 || (step < 1e-4 && v != 0.0) {
        return format!("{v:.1e}");
    }
    let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
    format!("{v:.decimals$}")
}

// ---------------------------------------------------------------------------------------------
// Drawing primitives

fn put(img: &mut RgbaImage, x: i64, y: i64, c: Rgba<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn draw_rect(img: &mut RgbaImage, x: i64, y: i64, w: u32, h: u32, c: Rgba<u8>) {
    for i in 0..w as i64 {
        put(img, x + i, y, c);
        put(img, x + i, y + h as i64 - 1, c);
    }
    for j in 0..h as i64 {
        put(img, x, y + j, c);
        put(img, x + w as i64 - 1, y + j, c);
    }
}

/// Draws a 1-pixel (times `thickness`) ellipse outline centred on `(cx, cy)` with semi-axes
/// `(rx, ry)` pixels — e.g. an FTP filter window on a spectrum.
pub fn draw_ellipse(
    img: &mut RgbaImage,
    cx: f64,
    cy: f64,
    rx: f64,
    ry: f64,
    thickness: u32,
    colour: [u8; 4],
) {
    let n = ((rx.abs() + ry.abs()) * 8.0).clamp(32.0, 20000.0) as usize;
    let t = thickness.max(1) as i64;
    for i in 0..n {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        let x = (cx + rx * a.cos()).round() as i64;
        let y = (cy + ry * a.sin()).round() as i64;
        for dy in 0..t {
            for dx in 0..t {
                put(img, x + dx - t / 2, y + dy - t / 2, Rgba(colour));
            }
        }
    }
}

/// Draws an axis-aligned rectangle outline from `(x0, y0)` to `(x1, y1)` (inclusive).
pub fn draw_box(
    img: &mut RgbaImage,
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
    thickness: u32,
    colour: [u8; 4],
) {
    for k in 0..thickness.max(1) as i64 {
        let (w, h) = ((x1 - x0 - 2 * k + 1).max(1) as u32, (y1 - y0 - 2 * k + 1).max(1) as u32);
        draw_rect(img, x0 + k, y0 + k, w, h, Rgba(colour));
    }
}

// ---------------------------------------------------------------------------------------------
// Bitmap font

/// Glyph cell: 5 columns; 7 rows above the baseline, 2 descender rows below.
const GLYPH_W: u32 = 5;
const GLYPH_H: u32 = 7;
const ADVANCE: u32 = 6;
const LINE_HEIGHT: u32 = 11;

/// Glyph rows, top to bottom, `#` = ink; rows 8 and 9 (when present) are descenders.
fn glyph(c: char) -> &'static str {
    match c {
        ' ' => ".....",
        '!' => "..#../..#../..#../..#../..#../...../..#..",
        '"' => ".#.#./.#.#.",
        '#' => ".#.#./#####/.#.#./.#.#./#####/.#.#.",
        '$' => "..#../.####/#.#../.###./..#.#/####./..#..",
        '%' => "##..#/##.#./...#./..#../.#.../.#.##/#..##",
        '&' => ".##../#..#./#.#../.#.../#.#.#/#..#./.##.#",
        '\'' | '’' => "..#../..#..",
        '(' => "...#./..#../.#.../.#.../.#.../..#../...#.",
        ')' => ".#.../..#../...#./...#./...#./..#../.#...",
        '*' => "...../..#../#.#.#/.###./#.#.#/..#..",
        '+' => "...../..#../..#../#####/..#../..#..",
        ',' => "...../...../...../...../.##../..#../.#...",
        '-' => "...../...../...../.###.",
        '−' | '–' | '—' => "...../...../...../#####",
        '.' => "...../...../...../...../...../.##../.##..",
        '/' => "...../....#/...#./..#../.#.../#....",
        '0' => ".###./#...#/#..##/#.#.#/##..#/#...#/.###.",
        '1' => "..#../.##../..#../..#../..#../..#../.###.",
        '2' => ".###./#...#/....#/...#./..#../.#.../#####",
        '3' => "#####/...#./..#../...#./....#/#...#/.###.",
        '4' => "...#./..##./.#.#./#..#./#####/...#./...#.",
        '5' => "#####/#..../####./....#/....#/#...#/.###.",
        '6' => "..##./.#.../#..../####./#...#/#...#/.###.",
        '7' => "#####/....#/...#./..#../.#.../.#.../.#...",
        '8' => ".###./#...#/#...#/.###./#...#/#...#/.###.",
        '9' => ".###./#...#/#...#/.####/....#/...#./.##..",
        ':' => "...../.##../.##../...../.##../.##..",
        ';' => "...../.##../.##../...../.##../..#../.#...",
        '<' => "...#./..#../.#.../#..../.#.../..#../...#.",
        '=' => "...../...../#####/...../#####",
        '>' => ".#.../..#../...#./....#/...#./..#../.#...",
        '?' => ".###./#...#/....#/...#./..#../...../..#..",
        '@' => ".###./#...#/....#/.##.#/#.#.#/#.#.#/.###.",
        'A' => ".###./#...#/#...#/#####/#...#/#...#/#...#",
        'B' => "####./#...#/#...#/####./#...#/#...#/####.",
        'C' => ".###./#...#/#..../#..../#..../#...#/.###.",
        'D' => "###../#..#./#...#/#...#/#...#/#..#./###..",
        'E' => "#####/#..../#..../####./#..../#..../#####",
        'F' => "#####/#..../#..../####./#..../#..../#....",
        'G' => ".###./#...#/#..../#.###/#...#/#...#/.####",
        'H' => "#...#/#...#/#...#/#####/#...#/#...#/#...#",
        'I' => ".###./..#../..#../..#../..#../..#../.###.",
        'J' => "..###/...#./...#./...#./...#./#..#./.##..",
        'K' => "#...#/#..#./#.#../##.../#.#../#..#./#...#",
        'L' => "#..../#..../#..../#..../#..../#..../#####",
        'M' => "#...#/##.##/#.#.#/#.#.#/#...#/#...#/#...#",
        'N' => "#...#/#...#/##..#/#.#.#/#..##/#...#/#...#",
        'O' => ".###./#...#/#...#/#...#/#...#/#...#/.###.",
        'P' => "####./#...#/#...#/####./#..../#..../#....",
        'Q' => ".###./#...#/#...#/#...#/#.#.#/#..#./.##.#",
        'R' => "####./#...#/#...#/####./#.#../#..#./#...#",
        'S' => ".####/#..../#..../.###./....#/....#/####.",
        'T' => "#####/..#../..#../..#../..#../..#../..#..",
        'U' => "#...#/#...#/#...#/#...#/#...#/#...#/.###.",
        'V' => "#...#/#...#/#...#/#...#/#...#/.#.#./..#..",
        'W' => "#...#/#...#/#...#/#.#.#/#.#.#/#.#.#/.#.#.",
        'X' => "#...#/#...#/.#.#./..#../.#.#./#...#/#...#",
        'Y' => "#...#/#...#/.#.#./..#../..#../..#../..#..",
        'Z' => "#####/....#/...#./..#../.#.../#..../#####",
        '[' => ".###./.#.../.#.../.#.../.#.../.#.../.###.",
        '\\' => "...../#..../.#.../..#../...#./....#",
        ']' => ".###./...#./...#./...#./...#./...#./.###.",
        '^' => "..#../.#.#./#...#",
        '_' => "...../...../...../...../...../...../#####",
        '`' => ".#.../..#..",
        'a' => "...../...../.###./....#/.####/#...#/.####",
        'b' => "#..../#..../#.##./##..#/#...#/#...#/####.",
        'c' => "...../...../.###./#..../#..../#...#/.###.",
        'd' => "....#/....#/.##.#/#..##/#...#/#...#/.####",
        'e' => "...../...../.###./#...#/#####/#..../.###.",
        'f' => "..##./.#..#/.#.../###../.#.../.#.../.#...",
        'g' => "...../...../.####/#...#/#...#/#...#/.####/....#/.###.",
        'h' => "#..../#..../#.##./##..#/#...#/#...#/#...#",
        'i' => "..#../...../.##../..#../..#../..#../.###.",
        'j' => "...#./...../..##./...#./...#./...#./...#./#..#./.##..",
        'k' => "#..../#..../#..#./#.#../##.../#.#../#..#.",
        'l' => ".##../..#../..#../..#../..#../..#../.###.",
        'm' => "...../...../##.#./#.#.#/#.#.#/#...#/#...#",
        'n' => "...../...../#.##./##..#/#...#/#...#/#...#",
        'o' => "...../...../.###./#...#/#...#/#...#/.###.",
        'p' => "...../...../####./#...#/#...#/#...#/####./#..../#....",
        'q' => "...../...../.####/#...#/#...#/#...#/.####/....#/....#",
        'r' => "...../...../#.##./##..#/#..../#..../#....",
        's' => "...../...../.####/#..../.###./....#/####.",
        't' => ".#.../.#.../###../.#.../.#.../.#..#/..##.",
        'u' => "...../...../#...#/#...#/#...#/#..##/.##.#",
        'v' => "...../...../#...#/#...#/#...#/.#.#./..#..",
        'w' => "...../...../#...#/#...#/#.#.#/#.#.#/.#.#.",
        'x' => "...../...../#...#/.#.#./..#../.#.#./#...#",
        'y' => "...../...../#...#/#...#/#...#/#...#/.####/....#/.###.",
        'z' => "...../...../#####/...#./..#../.#.../#####",
        '{' => "...#./..#../..#../.#.../..#../..#../...#.",
        '|' => "..#../..#../..#../..#../..#../..#../..#..",
        '}' => ".#.../..#../..#../...#./..#../..#../.#...",
        '~' => "...../...../.#.../#.#.#/...#.",
        'π' => "...../...../#####/.#.#./.#.#./.#.#./.#..#",
        'φ' | 'ϕ' => "..#../..#../.###./#.#.#/#.#.#/#.#.#/.###./..#../..#..",
        'σ' => "...../...../.####/#..#./#...#/#...#/.###.",
        'δ' => "..##./.#.../..#../.###./#...#/#...#/.###.",
        'Σ' => "#####/.#.../..#../...#./..#../.#.../#####",
        'Φ' => ".###./..#../.###./#.#.#/.###./..#../.###.",
        '→' => "...../..#../...#./#####/...#./..#..",
        '…' => "...../...../...../...../...../...../#.#.#",
        '₀' => "...../...../...../...../.###./.#.#./.#.#./.#.#./.###.",
        '₁' => "...../...../...../...../..#../.##../..#../..#../.###.",
        '₂' => "...../...../...../...../.###./...#./.###./.#.../.###.",
        '₃' => "...../...../...../...../.###./...#./..##./...#./.###.",
        '₄' => "...../...../...../...../.#.#./.#.#./.###./...#./...#.",
        '₅' => "...../...../...../...../.###./.#.../.###./...#./.###.",
        '₆' => "...../...../...../...../.###./.#.../.###./.#.#./.###.",
        '₇' => "...../...../...../...../.###./...#./...#./..#../..#..",
        '₈' => "...../...../...../...../.###./.#.#./.###./.#.#./.###.",
        '₉' => "...../...../...../...../.###./.#.#./.###./...#./.###.",
        'Δ' => "...../..#../..#../.#.#./.#.#./#...#/#####",
        'λ' => "#..../.#.../.#.../..#../.#.#./#...#/#...#",
        'θ' => ".###./#...#/#...#/#####/#...#/#...#/.###.",
        '°' => ".##../#..#./.##..",
        'µ' | 'μ' => "...../...../#...#/#...#/#...#/#..##/###.#/#..../#....",
        '×' => "...../...../#...#/.#.#./..#../.#.#./#...#",
        '·' => "...../...../...../..#..",
        '±' => "..#../..#../#####/..#../..#../...../#####",
        '²' => ".##../...#./..#../.###.",
        '≈' => "...../.#..#/#.##./...../.#..#/#.##.",
        '≤' => "...#./..#../.#.../..#../...#./...../#####",
        '≥' => ".#.../..#../...#./..#../.#.../...../#####",
        _ => ".###./#...#/....#/...#./..#../...../..#..",
    }
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().filter(|&c| !is_combining(c)).count() as u32;
    if n == 0 { 0 } else { (n * ADVANCE - 1) * scale }
}

/// Height of one text line (including descenders and spacing) at `scale`.
pub fn line_height(scale: u32) -> u32 {
    LINE_HEIGHT * scale
}

/// Combining diacritics (e.g. the hat of `φ̂`): drawn as a small hat over the previous glyph.
fn is_combining(c: char) -> bool {
    ('\u{0300}'..='\u{036f}').contains(&c)
}

fn draw_glyphs(text: &str, scale: u32, mut plot: impl FnMut(i64, i64)) {
    let mut i = 0usize;
    for c in text.chars() {
        if is_combining(c) {
            // A two-pixel-high caret above the cell of the previous character.
            let ox = (i.saturating_sub(1) as u32 * ADVANCE * scale) as i64;
            for (dx, dy) in [(1, -1), (2, -2), (3, -1)] {
                for sy in 0..scale as i64 {
                    for sx in 0..scale as i64 {
                        plot(ox + dx * scale as i64 + sx, dy * scale as i64 + sy);
                    }
                }
            }
            continue;
        }
        i += 1;
        let i = i - 1;
        let ox = (i as u32 * ADVANCE * scale) as i64;
        for (row, bits) in glyph(c).split('/').enumerate() {
            for (col, b) in bits.bytes().enumerate() {
                if b != b'#' || col as u32 >= GLYPH_W {
                    continue;
                }
                for dy in 0..scale as i64 {
                    for dx in 0..scale as i64 {
                        plot(ox + col as i64 * scale as i64 + dx, row as i64 * scale as i64 + dy);
                    }
                }
            }
        }
    }
}

/// Draws `text` with its top-left corner at `(x, y)`, each font pixel `scale`×`scale`.
pub fn draw_text(img: &mut RgbaImage, text: &str, x: i64, y: i64, scale: u32, colour: Rgba<u8>) {
    draw_glyphs(text, scale, |dx, dy| put(img, x + dx, y + dy, colour));
}

/// Draws `text` rotated 90° counter-clockwise (reading bottom to top), starting at `(x, y)`
/// (the bottom-left corner of the rotated text).
pub fn draw_text_vertical(
    img: &mut RgbaImage,
    text: &str,
    x: i64,
    y: i64,
    scale: u32,
    colour: Rgba<u8>,
) {
    draw_glyphs(text, scale, |dx, dy| put(img, x + dy, y - dx, colour));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colormaps_hit_their_end_stops() {
        assert_eq!(Colormap::Viridis.rgb(0.0), [0x44, 0x01, 0x54]);
        assert_eq!(Colormap::Viridis.rgb(1.0), [0xfd, 0xe7, 0x25]);
        assert_eq!(Colormap::Grey.rgb(0.5), [128, 128, 128]);
        // Cyclic: both ends the same colour, and wrapping is modulo 1.
        assert_eq!(Colormap::Cyclic.rgb(0.0), Colormap::Cyclic.rgb(1.0));
        assert_eq!(Colormap::Cyclic.rgb(0.25), Colormap::Cyclic.rgb(1.25));
        // Viridis lightness increases monotonically (sum of channels as a crude proxy).
        let l: Vec<u32> = (0..=20)
            .map(|i| Colormap::Viridis.rgb(i as f32 / 20.0))
            .map(|c| 299 * c[0] as u32 + 587 * c[1] as u32 + 114 * c[2] as u32)
            .collect();
        assert!(l.windows(2).all(|w| w[1] >= w[0]), "{l:?}");
    }

    #[test]
    fn colorize_maps_range_and_marks_nan() {
        let data = [0.0, 1.0, f32::NAN, 0.5];
        let img = colorize(&data, 2, 2, Colormap::Grey, (0.0, 1.0), [1, 2, 3, 4]).unwrap();
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0, 255]);
        assert_eq!(img.get_pixel(1, 0).0, [255, 255, 255, 255]);
        assert_eq!(img.get_pixel(0, 1).0, [1, 2, 3, 4]);
        assert_eq!(img.get_pixel(1, 1).0, [128, 128, 128, 255]);
        assert!(matches!(
            colorize(&data, 3, 2, Colormap::Grey, (0.0, 1.0), [0; 4]),
            Err(VizError::SizeMismatch { got: 4, .. })
        ));
        assert!(matches!(
            render_map(&[], 0, 0, &MapStyle::new(Colormap::Grey, "", "")),
            Err(VizError::BadSize { .. })
        ));
    }

    #[test]
    fn ranges_resolve() {
        let mut v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        v.push(f32::NAN);
        v.push(1e9); // one hot pixel
        assert_eq!(resolve_range(&v, Range::Auto), Some((0.0, 1e9)));
        let (lo, hi) = resolve_range(&v, Range::Robust).unwrap();
        assert!(lo <= 2.0 && (98.0..=100.0).contains(&hi), "{lo} {hi}");
        assert_eq!(resolve_range(&[f32::NAN], Range::Auto), None);
        assert_eq!(resolve_range(&[3.0, 3.0], Range::Auto), Some((2.5, 3.5)));
        assert_eq!(resolve_range(&[-2.0, 1.0], Range::Symmetric), Some((-2.0, 2.0)));
        assert_eq!(resolve_range(&[0.0], Range::Fixed(2.0, -1.0)), Some((-1.0, 2.0)));
    }

    #[test]
    fn ticks_are_nice() {
        let t = nice_ticks(0.0, 10.0, 5);
        let labels: Vec<&str> = t.iter().map(|(_, s)| s.as_str()).collect();
        assert_eq!(labels, ["0", "2", "4", "6", "8", "10"]);
        let t = nice_ticks(-0.013, 0.021, 4);
        let labels: Vec<&str> = t.iter().map(|(_, s)| s.as_str()).collect();
        assert_eq!(labels, ["-0.01", "0.00", "0.01", "0.02"]);
        let style = MapStyle::new(Colormap::Cyclic, "phase", "rad");
        let pi = std::f32::consts::PI;
        let t = ticks_for((-pi, pi), &style);
        let labels: Vec<&str> = t.iter().map(|(_, s)| s.as_str()).collect();
        assert_eq!(labels, ["-π", "-π/2", "0", "π/2", "π"]);
    }

    #[test]
    fn text_draws_ink_inside_its_box() {
        let mut img = RgbaImage::from_pixel(60, 20, Rgba([255; 4]));
        draw_text(&mut img, "0.5 mm", 1, 1, 1, Rgba([0, 0, 0, 255]));
        let ink: Vec<(u32, u32)> = img
            .enumerate_pixels()
            .filter(|(_, _, p)| p.0[0] == 0)
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(ink.len() > 30);
        let w = text_width("0.5 mm", 1);
        assert!(ink.iter().all(|&(x, y)| (1..1 + w).contains(&x) && (1..8).contains(&y)));
        // Every printable ASCII character has a glyph of 5 columns and at most 9 rows.
        for c in (32u8..127).map(char::from) {
            let g = glyph(c);
            assert!(g.split('/').all(|r| r.len() == 5) && g.split('/').count() <= 9, "{c:?}");
        }
    }

    #[test]
    fn rendered_map_has_bar_title_and_png_round_trip() {
        let (w, h) = (40, 30);
        let data: Vec<f32> =
            (0..w * h).map(|i| if i == 5 { f32::NAN } else { (i % w) as f32 }).collect();
        let style = MapStyle::new(Colormap::Viridis, "height", "mm").with_title("Height");
        let img = render_map(&data, w, h, &style).unwrap();
        assert!(img.width() as usize > w + 40);
        // The map is pasted 1:1 somewhere: its first-column colour (value 0) must appear.
        let c0 = Colormap::Viridis.rgb(0.0);
        assert!(img.pixels().any(|p| p.0[..3] == c0));
        // The NaN pixel's colour too.
        assert!(img.pixels().any(|p| p.0 == style.invalid));
        let png = encode_png(&img).unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgba8();
        assert_eq!(back, img);
        // Grey images are stored as 8-bit grey, and still decode to the same pixels.
        let grey = render_map(&data, w, h, &MapStyle::new(Colormap::Grey, "I", "")).unwrap();
        let grey_png = encode_png(&grey).unwrap();
        let dec = image::load_from_memory(&grey_png).unwrap();
        assert_eq!(dec.color(), image::ColorType::L8);
        assert_eq!(dec.to_rgba8(), grey);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.png");
        save_png(&path, &img).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), png);
    }

    #[test]
    fn downscale_averages_finite_values() {
        let data = [1.0, 3.0, f32::NAN, f32::NAN, 5.0, 7.0, f32::NAN, f32::NAN];
        let (d, w, h) = downscale(&data, 4, 2, 2).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(d[0], 4.0);
        assert!(d[1].is_nan());
        let (d, _, _) = downscale_max(&data, 4, 2, 2).unwrap();
        assert_eq!(d[0], 7.0);
        assert!(d[1].is_nan());
        assert_eq!(downscale_factor(2448, 2048, 1024), 3);
        assert_eq!(downscale_factor(100, 50, 1024), 1);
    }
}
