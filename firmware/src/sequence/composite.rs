//! Packing patterns into 24-bit composite images and back (PROTOCOL.md §3.3).
//!
//! A composite is one 24-bit value per pixel, bit *i* = bit plane *i*: bits 0–7 green
//! (G0…G7), 8–15 red, 16–23 blue. Pattern number *n* of depth *d* occupies planes
//! `o + n·s … o + n·s + d − 1` (slot width *s*, offset *o*, see [`BitDepth`]); its LSB sits
//! in the lowest plane. Planes no pattern uses are 0.
//!
//! Everything here works on caller-supplied buffers; `pack_all` (feature `alloc`) wraps it.
//!
//! # Why "four 8-bit patterns in one composite" cannot work
//!
//! An 8-bit pattern needs 8 bit planes, a whole colour channel, and an image has 24 planes:
//! three 8-bit patterns per image, so 12 patterns need 4 images. Four patterns per image
//! leave 6 planes each, i.e. at most 6-bit depth (12 patterns → 3 images). [`explain`] writes
//! this out for any depth and count.

use core::fmt;

use super::depth::{BitDepth, write_planes};

/// Width of the DLP4500 DMD in pattern mode (pixels).
pub const DMD_WIDTH: usize = 912;
/// Height of the DLP4500 DMD in pattern mode (pixels).
pub const DMD_HEIGHT: usize = 1140;
/// Pixels in one full-size pattern or composite.
pub const DMD_PIXELS: usize = DMD_WIDTH * DMD_HEIGHT;

/// What went wrong while packing or unpacking.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PackError {
    /// More patterns than one image of this depth holds.
    #[error("{count} {depth} patterns do not fit in one 24-bit image (at most {max})")]
    TooManyPatterns {
        /// Patterns offered.
        count: usize,
        /// Their depth.
        depth: BitDepth,
        /// Patterns per image at that depth.
        max: u8,
    },
    /// Pattern number outside the image.
    #[error("pattern number {pattern} does not exist at {depth} (0…{})", .max - 1)]
    NoSuchPattern {
        /// Pattern number asked for.
        pattern: u8,
        /// Depth.
        depth: BitDepth,
        /// Patterns per image at that depth.
        max: u8,
    },
    /// A buffer's length differs from the composite's.
    #[error("buffer has {got} pixels, the composite has {expected}")]
    SizeMismatch {
        /// Pixels in the offending buffer.
        got: usize,
        /// Pixels in the composite.
        expected: usize,
    },
    /// A pixel value does not fit in the pattern's depth.
    #[error("pixel {index} has value {value}, above {max}, the largest {depth} value")]
    ValueTooLarge {
        /// Pixel index.
        index: usize,
        /// Its value.
        value: u8,
        /// Largest value at the depth.
        max: u8,
        /// Depth.
        depth: BitDepth,
    },
}

/// Where pattern *k* of a sequence lives: flash image and pattern number inside it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PatternSlot {
    /// Flash image index.
    pub image: u16,
    /// Pattern number inside the image (what the pattern LUT entry carries).
    pub pattern: u8,
}

/// Slot of the `k`-th pattern when patterns are taken consecutively from the bit planes of
/// flash images starting at `image_start` (TI's convention: fill image `K` pattern 0, 1, …,
/// then image `K + 1`).
pub const fn slot_of(depth: BitDepth, image_start: u16, k: usize) -> PatternSlot {
    let per = depth.patterns_per_image() as usize;
    PatternSlot { image: image_start + (k / per) as u16, pattern: (k % per) as u8 }
}

/// Number of 24-bit images `count` patterns of `depth` need.
pub const fn images_needed(depth: BitDepth, count: usize) -> usize {
    count.div_ceil(depth.patterns_per_image() as usize)
}

fn plane_mask(depth: BitDepth, pattern: u8) -> Result<(u32, u32), PackError> {
    let planes = depth.planes(pattern).ok_or(PackError::NoSuchPattern {
        pattern,
        depth,
        max: depth.patterns_per_image(),
    })?;
    let shift = u32::from(planes.start);
    Ok((shift, u32::from(depth.max_value()) << shift))
}

/// Writes `pattern` (values `0…2^d − 1`, one per pixel) into slot `number` of `composite`,
/// leaving the other planes as they are.
pub fn insert(
    depth: BitDepth,
    number: u8,
    pattern: &[u8],
    composite: &mut [u32],
) -> Result<(), PackError> {
    let (shift, mask) = plane_mask(depth, number)?;
    if pattern.len() != composite.len() {
        return Err(PackError::SizeMismatch { got: pattern.len(), expected: composite.len() });
    }
    let max = depth.max_value();
    if let Some(index) = pattern.iter().position(|&v| v > max) {
        return Err(PackError::ValueTooLarge { index, value: pattern[index], max, depth });
    }
    for (word, &value) in composite.iter_mut().zip(pattern) {
        *word = (*word & !mask) | (u32::from(value) << shift);
    }
    Ok(())
}

/// Reads pattern `number` out of `composite` into `out`.
pub fn extract(
    depth: BitDepth,
    number: u8,
    composite: &[u32],
    out: &mut [u8],
) -> Result<(), PackError> {
    let (shift, mask) = plane_mask(depth, number)?;
    if out.len() != composite.len() {
        return Err(PackError::SizeMismatch { got: out.len(), expected: composite.len() });
    }
    for (value, &word) in out.iter_mut().zip(composite) {
        *value = ((word & mask) >> shift) as u8;
    }
    Ok(())
}

/// Packs up to [`BitDepth::patterns_per_image`] patterns into one composite: pattern `i` of
/// the slice goes to pattern number `i`; unused planes are cleared.
pub fn pack(depth: BitDepth, patterns: &[&[u8]], composite: &mut [u32]) -> Result<(), PackError> {
    let max = depth.patterns_per_image();
    if patterns.len() > usize::from(max) {
        return Err(PackError::TooManyPatterns { count: patterns.len(), depth, max });
    }
    composite.fill(0);
    for (number, pattern) in patterns.iter().enumerate() {
        insert(depth, number as u8, pattern, composite)?;
    }
    Ok(())
}

/// The composite value as `[red, green, blue]` bytes (red = planes 8–15, green = 0–7,
/// blue = 16–23), e.g. for a 24-bit BMP or PNG.
pub const fn word_to_rgb(word: u32) -> [u8; 3] {
    [(word >> 8) as u8, word as u8, (word >> 16) as u8]
}

/// Inverse of [`word_to_rgb`].
pub const fn rgb_to_word(rgb: [u8; 3]) -> u32 {
    (rgb[1] as u32) | ((rgb[0] as u32) << 8) | ((rgb[2] as u32) << 16)
}

/// Packs a whole sequence: pattern `k` goes to composite `k / per_image`, number
/// `k % per_image`. All patterns must have the same length.
#[cfg(feature = "alloc")]
pub fn pack_all(
    depth: BitDepth,
    patterns: &[&[u8]],
) -> Result<alloc::vec::Vec<alloc::vec::Vec<u32>>, PackError> {
    let len = patterns.first().map_or(0, |p| p.len());
    let per = usize::from(depth.patterns_per_image());
    patterns
        .chunks(per)
        .map(|chunk| {
            let mut composite = alloc::vec![0u32; len];
            pack(depth, chunk, &mut composite)?;
            Ok(composite)
        })
        .collect()
}

/// Writes, for `count` patterns of `depth`, how many images they need and why, compared with
/// the paper's claim of four 8-bit patterns per composite and with the other depths.
pub fn explain(depth: BitDepth, count: usize, f: &mut dyn fmt::Write) -> fmt::Result {
    let per = depth.patterns_per_image();
    writeln!(
        f,
        "A 24-bit image has 24 bit planes (G0–G7 = bits 0–7, R0–R7 = 8–15, B0–B7 = 16–23)."
    )?;
    writeln!(
        f,
        "A {depth} pattern uses {} planes in a {}-plane slot, so one image holds {per} of them; \
         {count} patterns need {} image(s).",
        depth.bits(),
        depth.slot_width(),
        images_needed(depth, count)
    )?;
    if depth.bits() != depth.slot_width() {
        writeln!(
            f,
            "{depth} patterns are MSB-aligned in their slot (TI's layout): the lowest plane of \
             each slot stays unused."
        )?;
    }
    writeln!(
        f,
        "The paper packs four 8-bit patterns into one composite: that needs 32 planes, but an \
         8-bit pattern fills a whole colour channel, so a composite holds three (12 patterns → 4 \
         images). Four per image leaves 6 planes each: at most 6-bit (12 patterns → 3 images)."
    )?;
    writeln!(f, "Choices for {count} patterns (--bit-depth):")?;
    for d in BitDepth::all() {
        writeln!(
            f,
            "  {d}: {:2} per image → {:3} image(s), min exposure {:5} µs{}",
            d.patterns_per_image(),
            images_needed(d, count),
            d.min_exposure_us(),
            if d == depth { "  ← chosen" } else { "" }
        )?;
    }
    writeln!(f, "Pattern numbers at {depth}:")?;
    for n in 0..per {
        write!(f, "  #{n:2}: ")?;
        if let Some(planes) = depth.planes(n) {
            write_planes(f, planes)?;
        }
        writeln!(f)?;
    }
    Ok(())
}
