//! False-colour rendering of H×W maps (phase, modulation, height, error, spectra) to RGBA
//! images with a labelled colour bar, and PNG output.
//!
//! The pieces compose:
//! - [`colorize`] maps each value of a row-major `&[f32]` to a colour ([`Colormap`]); NaN (and
//!   ±inf) pixels are invalid and painted [`MapStyle::invalid`].
//! - [`decorate`] puts a coloured map (possibly with overlays drawn on it) on a white canvas
//!   with an optional title and a colour bar with tick labels, quantity name and units.
//! - [`render_map`] does both; [`encode_png`] encodes the result;
//!   [`downscale`] / [`downscale_max`] shrink a map for display.
//!
//! ```
//! use fringe_viz::{Colormap, MapStyle, Range};
//! let (w, h) = (64, 48);
//! let data: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.1).collect();
//! let style = MapStyle::new(Colormap::Viridis, "height", "mm").with_title("Height map");
//! let img = fringe_viz::render_map(&data, w, h, &style).unwrap();
//! assert!(img.width() > w as u32 && img.height() > h as u32);
//! # let _ = Range::Auto;
//! ```
//!
//! Text is drawn with a small 5×7 bitmap font of [`font`]: the image crate has no
//! text rendering, and a font crate plus a font file would be far more than tick labels need.

mod colormap;
mod draw;
mod font;
mod map;
mod ticks;

pub use colormap::Colormap;
pub use draw::{draw_box, draw_ellipse};
pub use font::{draw_text, draw_text_vertical, line_height, text_width};
pub use map::{
    MapStyle, Range, colorize, decorate, downscale, downscale_factor, downscale_max, encode_png,
    render_map, resolve_range, text_scale,
};
pub use ticks::nice_ticks;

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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::font::glyph;
    use crate::ticks::ticks_for;
    use image::{Rgba, RgbaImage};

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
