//! Quantising 8-bit patterns to lower bit depths for the fast modes.
//!
//! An 8-bit grey value `v` maps to the level `v · (2^d − 1) / 255` of a `d`-bit pattern.
//! Plain rounding makes banding at low depths; ordered (Bayer 8×8) or error-diffusion
//! (Floyd–Steinberg) dithering trade it for fine noise that averages out over the camera's
//! pixel footprint — the usual trick for projecting sinusoids with binary patterns.

use super::depth::BitDepth;

/// How to quantise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum Dither {
    /// Round to the nearest level.
    #[default]
    Round,
    /// Ordered dithering with an 8×8 Bayer threshold matrix.
    Ordered,
    /// Floyd–Steinberg error diffusion (serpentine scan); needs [`scratch_len`] of scratch.
    FloydSteinberg,
}

/// What went wrong while quantising.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DitherError {
    /// Width 0 or the source is not a whole number of rows.
    #[error("{len} pixels are not whole rows of width {width}")]
    BadShape {
        /// Source pixels.
        len: usize,
        /// Row width.
        width: usize,
    },
    /// Output buffer length differs from the source.
    #[error("output has {got} pixels, source has {expected}")]
    OutputSize {
        /// Output pixels.
        got: usize,
        /// Source pixels.
        expected: usize,
    },
    /// Scratch buffer too short for error diffusion.
    #[error("scratch has {got} entries, error diffusion needs {needed}")]
    Scratch {
        /// Scratch length.
        got: usize,
        /// Needed length.
        needed: usize,
    },
}

/// Scratch (`i16` entries) the method needs for rows of `width` pixels.
pub const fn scratch_len(method: Dither, width: usize) -> usize {
    match method {
        Dither::FloydSteinberg => 2 * (width + 2),
        _ => 0,
    }
}

/// The 8-bit grey value that `level` of `depth` stands for (`level · 255 / (2^d − 1)`).
pub const fn expand(level: u8, depth: BitDepth) -> u8 {
    let max = depth.max_value() as u32;
    let level = if (level as u32) > max { max } else { level as u32 };
    ((level * 255 + max / 2) / max) as u8
}

/// Quantises the 8-bit pattern `src` (rows of `width` pixels) to `depth` levels into `out`
/// (values `0…2^d − 1`, ready for [`super::composite::insert`]).
pub fn quantize(
    src: &[u8],
    width: usize,
    depth: BitDepth,
    method: Dither,
    out: &mut [u8],
    scratch: &mut [i16],
) -> Result<(), DitherError> {
    if width == 0 || !src.len().is_multiple_of(width) {
        return Err(DitherError::BadShape { len: src.len(), width });
    }
    if out.len() != src.len() {
        return Err(DitherError::OutputSize { got: out.len(), expected: src.len() });
    }
    let max = i32::from(depth.max_value());
    match method {
        Dither::Round => {
            for (o, &v) in out.iter_mut().zip(src) {
                *o = ((i32::from(v) * max + 127) / 255) as u8;
            }
        }
        Dither::Ordered => {
            for (i, (o, &v)) in out.iter_mut().zip(src).enumerate() {
                let (x, y) = (i % width, i / width);
                // Scaled value in 1/64 level steps; threshold (t + 0.5)/64 of one level.
                let scaled = i32::from(v) * max * 64 / 255;
                let level = scaled / 64;
                let frac = scaled % 64;
                let t = i32::from(fringe_dither::index(x, y));
                *o = (level + i32::from(frac > t)).min(max) as u8;
            }
        }
        Dither::FloydSteinberg => {
            let needed = scratch_len(method, width);
            if scratch.len() < needed {
                return Err(DitherError::Scratch { got: scratch.len(), needed });
            }
            // Errors in 1/16 of an 8-bit grey step; `cur`/`next` are rows padded by one pixel
            // each side. Worst case |err| ≤ 255·16, well inside i16.
            let (cur, rest) = scratch[..needed].split_at_mut(width + 2);
            let next = &mut rest[..width + 2];
            cur.fill(0);
            next.fill(0);
            let rows = src.len() / width;
            for y in 0..rows {
                let forward = y % 2 == 0;
                for step in 0..width {
                    let x = if forward { step } else { width - 1 - step };
                    let i = y * width + x;
                    let want = i32::from(src[i]) * 16 + i32::from(cur[x + 1]);
                    let level = ((want * max + 255 * 8) / (255 * 16)).clamp(0, max);
                    out[i] = level as u8;
                    let err = want - level * 255 * 16 / max;
                    // Spread 7/16 ahead, 3/16 behind-below, 5/16 below, 1/16 ahead-below.
                    let (ahead, behind) = if forward { (x + 2, x) } else { (x, x + 2) };
                    cur[ahead] = (i32::from(cur[ahead]) + err * 7 / 16) as i16;
                    next[behind] = (i32::from(next[behind]) + err * 3 / 16) as i16;
                    next[x + 1] = (i32::from(next[x + 1]) + err * 5 / 16) as i16;
                    next[ahead] = (i32::from(next[ahead]) + err / 16) as i16;
                }
                cur.copy_from_slice(next);
                next.fill(0);
            }
        }
    }
    Ok(())
}
