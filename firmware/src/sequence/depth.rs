//! Pattern bit depth and the DLPC350 bit-plane map (PROTOCOL.md §3.3, §3.4).

use core::fmt;
use core::ops::Range;

use fringe_protocol::lut::MIN_EXPOSURE_US;

/// Bit depth of one pattern, 1…8 bit planes.
///
/// Everything the DLPC350 derives from the depth lives here: how many patterns fit in one
/// 24-bit image, where pattern *n* sits in the image (slot width and offset of TI's
/// firmware builder), and the minimum exposure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct BitDepth(u8);

/// Slot width in bit planes per depth 1…8 (TI `StartPatternImageStorage`).
const SLOT_WIDTH: [u8; 8] = [1, 2, 3, 4, 6, 6, 8, 8];
/// Offset of the first slot per depth 1…8: 5- and 7-bit patterns are MSB-aligned in their
/// 6- and 8-bit slots, so their lowest plane is unused.
const SLOT_OFFSET: [u8; 8] = [0, 0, 0, 0, 1, 0, 1, 0];

impl BitDepth {
    /// 1-bit (binary) patterns.
    pub const ONE: Self = Self(1);
    /// 8-bit (full grey) patterns.
    pub const EIGHT: Self = Self(8);

    /// The depth `bits`, or `None` outside 1…8.
    pub const fn new(bits: u8) -> Option<Self> {
        if bits >= 1 && bits <= 8 { Some(Self(bits)) } else { None }
    }

    /// Every depth, 1…8.
    pub fn all() -> impl Iterator<Item = Self> {
        (1..=8).map(Self)
    }

    /// Number of bit planes, 1…8.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Largest pattern value, `2^bits − 1`.
    pub const fn max_value(self) -> u8 {
        ((1u16 << self.0) - 1) as u8
    }

    /// Patterns per 24-bit image: 24, 12, 8, 6, 4, 4, 3, 3 for 1…8 bits.
    pub const fn patterns_per_image(self) -> u8 {
        (24 - self.slot_offset() - self.0) / self.slot_width() + 1
    }

    /// Width of one pattern slot in bit planes.
    pub const fn slot_width(self) -> u8 {
        SLOT_WIDTH[self.0 as usize - 1]
    }

    /// Bit plane where slot 0 starts (1 for 5- and 7-bit, else 0).
    pub const fn slot_offset(self) -> u8 {
        SLOT_OFFSET[self.0 as usize - 1]
    }

    /// Minimum pattern exposure in µs (235, 700, 1570, 1700, 2000, 2500, 4500, 8333).
    pub const fn min_exposure_us(self) -> u32 {
        MIN_EXPOSURE_US[self.0 as usize - 1]
    }

    /// The bit planes (0–7 green, 8–15 red, 16–23 blue) holding pattern number `pattern`,
    /// LSB first, or `None` when the image has no such pattern.
    pub const fn planes(self, pattern: u8) -> Option<Range<u8>> {
        if pattern >= self.patterns_per_image() {
            return None;
        }
        // 5- and 7-bit slots start one plane up, so those patterns fill the top of the slot.
        let lo = self.slot_offset() + pattern * self.slot_width();
        Some(lo..lo + self.0)
    }
}

impl fmt::Display for BitDepth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}-bit", self.0)
    }
}

/// The colour channel and bit of bit plane `plane` (0…23): `('G', 0)` … `('B', 7)`.
pub const fn plane_name(plane: u8) -> (char, u8) {
    let channel = match plane / 8 {
        0 => 'G',
        1 => 'R',
        _ => 'B',
    };
    (channel, plane % 8)
}

/// Writes a bit-plane range as the fact sheet does, MSB first: `G7–G0`, `R0G7G6`, `B1B0R7–R5`.
pub fn write_planes(f: &mut dyn fmt::Write, planes: Range<u8>) -> fmt::Result {
    // Walk from the MSB down, grouping runs inside one channel.
    let mut hi = planes.end;
    while hi > planes.start {
        let top = hi - 1;
        let channel_lo = top - top % 8;
        let lo = if planes.start > channel_lo { planes.start } else { channel_lo };
        let (c, b_hi) = plane_name(top);
        let (_, b_lo) = plane_name(lo);
        match top - lo {
            0 => write!(f, "{c}{b_hi}")?,
            1 => write!(f, "{c}{b_hi}{c}{b_lo}")?,
            _ => write!(f, "{c}{b_hi}–{c}{b_lo}")?,
        }
        hi = lo;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slot map's pattern count is the fact sheet's table, and both crates' depths agree.
    #[test]
    fn slot_map_matches_the_protocol_tables() {
        for d in BitDepth::all() {
            let p = fringe_protocol::lut::BitDepth::new(d.bits()).unwrap();
            assert_eq!(d.patterns_per_image(), p.patterns_per_image(), "{d}");
            assert_eq!(d.min_exposure_us(), p.min_exposure_us(), "{d}");
            let last = d.planes(d.patterns_per_image() - 1).unwrap();
            assert!(last.end <= 24 && d.planes(d.patterns_per_image()).is_none(), "{d}");
        }
    }
}
