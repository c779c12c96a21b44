//! Pixel drawing: filled rectangles, ellipse outlines and boxes.

use image::{Rgba, RgbaImage};

pub(crate) fn put(img: &mut RgbaImage, x: i64, y: i64, c: Rgba<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

pub(crate) fn draw_rect(img: &mut RgbaImage, x: i64, y: i64, w: u32, h: u32, c: Rgba<u8>) {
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
