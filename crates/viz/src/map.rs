//! Maps to images: value ranges, colouring, the decorated canvas with title and colour bar,
//! PNG encoding and display-size reduction.

use image::{Rgba, RgbaImage};

use crate::VizError;
use crate::colormap::Colormap;
use crate::draw::{draw_rect, put};
use crate::font::{GLYPH_H, LINE_HEIGHT, draw_text, draw_text_vertical, text_width};
use crate::ticks::{minus, ticks_for};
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
