//! Where a new splash block and its images go in flash ([`SplashLayout`], the rule
//! `ImageBuilder` follows), and how a parsed image's splash data sits
//! on the flash's erase sectors ([`SectorUse`], what `fringe firmware info` prints).
//!
//! # Why placement matters
//! NOR flash is erased a whole sector at a time (128 KiB on the LightCrafter 4500,
//! [`SECTOR_SIZE`]), so a differential flash rewrites whole sectors: a changed image costs one
//! erase (about 1 s) for every sector it touches, plus sending again whatever else those
//! sectors hold. TI's builder packs the images back to back right after the blob table
//! (PROTOCOL.md §4.3). An 11 KB image can then straddle a sector boundary, which means two
//! erases and a whole 128 KiB sector of other data sent again. The splash block also shares
//! its first sector with the end of the application data, which any change to an image's
//! *size* (an entry of the blob table) then rewrites too.
//!
//! # The rules of [`SplashLayout::Sectors`]
//! 1. **Splash block.** It moves to the next sector boundary when the 0xFF padding that needs
//!    is smaller than the base image's data it would otherwise share that sector with. For
//!    TI's v4.4 image (block at 0x15EFD0) that is 4 144 bytes of padding instead of sharing
//!    126 928 bytes. `Splash_Data[0].address` in the flash table then points to the new place:
//!    the firmware finds the block through that field, and TI's images already differ in it.
//!    Otherwise the block stays where the base image has it, as TI's builder leaves it.
//! 2. **Images**, in index order. An image moves to the next sector boundary (the gap is
//!    filled with 0xFF) when it then spans fewer sectors. So an image that fits in one sector
//!    never straddles a boundary, and a larger one starts on a boundary when that saves it a
//!    sector. The padding before an image is therefore always smaller than the image and
//!    than a sector.
//! 3. TI's CS1/CS2 rule still applies: no image straddles 0xFA000000.
//!
//! Images that share a sector are rewritten together, at no extra cost: the sector is erased
//! anyway. When an image changes size, the images after it in the same sector move with it.
//! Images in later sectors keep their place as long as the growth fits in the free tail of the
//! changed image's last sector. A larger growth pushes the next image into the next sector and
//! shifts the ones after it. A fixed rule cannot avoid that without knowing the image it
//! replaces, because reserving room only moves the threshold. Giving every image a sector of
//! its own would make any growth safe, but it costs up to 128 KiB of padding per image
//! (468 KB for the paper's four 11 KB composites) in every full flash.
//!
//! Padding costs link time only in a full flash. A differential flash does not download the
//! long 0xFF runs (4 KiB or more) of a sector it has just erased.

use core::num::NonZeroU32;

use super::FlashImage;
use super::layout::{FLASH_TABLE_OFFSET, FLASH_TABLE_SIZE, SECTOR_SIZE};

/// Number of `sector`-byte sectors that `[start, start + len)` touches (0 when `len` is 0).
pub fn sectors_spanned(start: u64, len: u64, sector: u64) -> u64 {
    if len == 0 || sector == 0 {
        return 0;
    }
    (start + len - 1) / sector - start / sector + 1
}

/// How `ImageBuilder` (feature `alloc`) places a new splash block and its images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SplashLayout {
    /// TI's builder (PROTOCOL.md §4.3): the splash block stays where the base image has it,
    /// and the images go back to back right after the blob table. Only the CS1/CS2 rule moves
    /// an image. This is the default, and what `synthetic` images use.
    #[default]
    Packed,
    /// Sector-aware placement for differential flashing, on sectors of this many bytes (see
    /// the [module docs](self)).
    Sectors(NonZeroU32),
}

impl SplashLayout {
    /// Sector-aware placement on the LightCrafter 4500's 128 KiB sectors.
    pub const LIGHTCRAFTER: SplashLayout =
        SplashLayout::Sectors(match NonZeroU32::new(SECTOR_SIZE) {
            Some(n) => n,
            None => panic!("SECTOR_SIZE is not zero"),
        });

    /// File offset of the splash block when the base image's data ends at `prefix_end` (the
    /// base's splash block offset). Rule 1 of the module docs.
    pub fn block_start(self, prefix_end: u64) -> u64 {
        match self {
            SplashLayout::Packed => prefix_end,
            SplashLayout::Sectors(s) => {
                let s = s.get() as u64;
                let shared = prefix_end % s;
                let padding = (s - shared) % s;
                if padding < shared { prefix_end + padding } else { prefix_end }
            }
        }
    }

    /// File offset of an image of `len` bytes when the data before it ends at `pos`. Rule 2
    /// of the module docs. The CS1/CS2 rule is applied by the builder afterwards.
    pub fn image_start(self, pos: u64, len: u64) -> u64 {
        match self {
            SplashLayout::Packed => pos,
            SplashLayout::Sectors(s) => {
                let s = s.get() as u64;
                let up = pos.next_multiple_of(s);
                if sectors_spanned(up, len, s) < sectors_spanned(pos, len, s) { up } else { pos }
            }
        }
    }
}

/// How the splash data of a parsed image sits on erase sectors: what a one-image change
/// costs a differential flash, and how much padding a full flash sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SectorUse {
    /// The sector size these figures are for.
    pub sector_size: u32,
    /// File offset of the splash block.
    pub block_offset: u32,
    /// The splash block starts on a sector boundary.
    pub block_aligned: bool,
    /// 0xFF bytes just before the splash block: the padding of rule 1, or erased space the
    /// base image had there. Counted back to the flash table at most.
    pub padding_before_block: u32,
    /// Bytes after the blob table, up to the end of the last image, that belong to no image:
    /// the padding of rule 2 and of the CS1/CS2 rule.
    pub padding_between: u64,
    /// Used images.
    pub images: u16,
    /// Images that span more sectors than their size needs. A change to one of them erases
    /// an extra sector and sends again what the other images in it hold.
    pub extra_sector: u16,
    /// Sectors holding splash data (from the block start to the end of the last image).
    pub sectors: u32,
    /// Bytes between the end of the splash data and the end of its last sector.
    pub free_in_last_sector: u32,
}

impl FlashImage<'_> {
    /// The sector use of this image's splash data, on sectors of `sector_size` bytes.
    pub fn sector_use(&self, sector_size: NonZeroU32) -> SectorUse {
        let s = sector_size.get() as u64;
        let sb = self.splash_block();
        let bytes = self.bytes();
        let floor = FLASH_TABLE_OFFSET as usize + FLASH_TABLE_SIZE;
        let padding_before_block = bytes[floor.min(sb.offset as usize)..sb.offset as usize]
            .iter()
            .rev()
            .take_while(|&&b| b == 0xFF)
            .count() as u32;

        // Used blobs by offset (no allocation: at most MAX_SPLASH of them).
        let mut spans = [(0u32, 0u32); super::MAX_SPLASH];
        let mut n = 0;
        let mut extra_sector = 0u16;
        for b in self.blobs() {
            let len = b.bytes.len() as u64;
            if sectors_spanned(b.offset as u64, len, s) > len.div_ceil(s) {
                extra_sector += 1;
            }
            spans[n] = (b.offset, b.offset + b.bytes.len() as u32);
            n += 1;
        }
        let spans = &mut spans[..n];
        spans.sort_unstable();
        let mut cursor = sb.table_end;
        let mut padding_between = 0u64;
        for &(start, end) in spans.iter() {
            if start > cursor {
                padding_between += (start - cursor) as u64;
            }
            cursor = cursor.max(end);
        }
        let data_end = sb.data_end as u64;
        let sectors = sectors_spanned(sb.offset as u64, data_end - sb.offset as u64, s) as u32;
        SectorUse {
            sector_size: sector_size.get(),
            block_offset: sb.offset,
            block_aligned: (sb.offset as u64).is_multiple_of(s),
            padding_before_block,
            padding_between,
            images: n as u16,
            extra_sector,
            sectors,
            free_in_last_sector: ((s - data_end % s) % s) as u32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = SECTOR_SIZE as u64;

    #[test]
    fn sectors_spanned_counts_touched_sectors() {
        assert_eq!(sectors_spanned(0, 0, S), 0);
        assert_eq!(sectors_spanned(0, 1, S), 1);
        assert_eq!(sectors_spanned(0, S, S), 1);
        assert_eq!(sectors_spanned(1, S, S), 2);
        assert_eq!(sectors_spanned(S - 1, 2, S), 2);
        assert_eq!(sectors_spanned(3 * S, 2 * S + 1, S), 3);
    }

    #[test]
    fn block_moves_only_when_padding_is_smaller_than_the_shared_data() {
        let l = SplashLayout::LIGHTCRAFTER;
        // TI v4.4: block at 0x15EFD0, 0x1EFD0 bytes of the sector before it are base data.
        assert_eq!(l.block_start(0x15_EFD0), 0x16_0000);
        // A small synthetic base (block at 0x27970): 99 984 bytes of padding to share 31 088.
        assert_eq!(l.block_start(0x2_7970), 0x2_7970);
        assert_eq!(l.block_start(0x4_0000), 0x4_0000);
        assert_eq!(SplashLayout::Packed.block_start(0x15_EFD0), 0x15_EFD0);
    }

    #[test]
    fn images_move_only_to_span_fewer_sectors() {
        let l = SplashLayout::LIGHTCRAFTER;
        // Fits before the boundary: stays.
        assert_eq!(l.image_start(S - 100, 100), S - 100);
        // Would straddle: moves; the padding (99) is less than the image (101).
        assert_eq!(l.image_start(S - 99, 101), S);
        // Larger than a sector: moves only when that saves one.
        assert_eq!(l.image_start(S + 10, 2 * S), 2 * S); // 3 sectors where it is, 2 aligned
        assert_eq!(l.image_start(S + 10, 2 * S - 20), S + 10); // 2 sectors either way
        assert_eq!(l.image_start(2 * S, 5), 2 * S);
        assert_eq!(SplashLayout::Packed.image_start(S - 99, 101), S - 99);
        // Padding is always below the image size and a sector.
        for pos in (0..3 * S).step_by(4099) {
            for len in [1, 10_976, S - 1, S, S + 1, 3 * S + 17] {
                let at = l.image_start(pos, len);
                assert!(at >= pos && at - pos < len.min(S), "pos {pos} len {len}");
                // Every image spans the fewest sectors its size allows.
                assert_eq!(sectors_spanned(at, len, S), len.div_ceil(S), "pos {pos} len {len}");
            }
        }
    }
}
