//! Building a new image from a parsed one (feature `alloc`).

extern crate alloc;
use alloc::vec;
use alloc::vec::Vec;

use super::config::{self, StartupSequence};
use super::error::ImageError;
use super::layout::{self, CS2_BASE, FLASH_BASE, FLASH_TABLE_OFFSET, SPLASH_DATA_FIELD};
use super::placement::SplashLayout;
use super::splash::{Composite, Compression, CompressionChoice, SPLASH_HEADER_SIZE, SplashHeader};
use super::{FlashImage, MAX_SPLASH, SPLASH_SIG1, SPLASH_SIG2};

#[derive(Debug, Clone)]
struct Slot {
    /// Header + data, `None` for an unused slot.
    blob: Option<Vec<u8>>,
}

/// Builds a new image: the original up to the splash block (with the startup sequence patched
/// into the application config when set), then a new splash block placed by the
/// [`SplashLayout`] (TI's packed layout unless [`Self::set_layout`] says otherwise). As TI's
/// builder does, whatever followed the old splash block is dropped. Unlike TI's builder, the
/// flash table of a rebuilt image is made consistent: `Splash_Data[0]` gives the block's
/// address and the sectors it occupies, and the entries `[1]`…`[3]` (stale in TI's images, never used by TI's
/// firmware) are marked unused, so that no table entry points past the end of the new image.
/// Nothing else in the table changes. When no splash image changed, the old splash block and everything after it are
/// kept byte for byte, whatever the layout: parse → build → identical bytes.
#[derive(Debug, Clone)]
pub struct ImageBuilder {
    prefix: Vec<u8>,
    splash_offset: u32,
    config: (u32, u32),
    slots: Vec<Slot>,
    original_tail: Option<Vec<u8>>,
    layout: SplashLayout,
}

impl ImageBuilder {
    /// Starts from a parsed image (copies what it needs).
    pub fn from_image(image: &FlashImage<'_>) -> ImageBuilder {
        let bytes = image.bytes();
        let sb = image.splash_block();
        let slots = (0..sb.count)
            .map(|i| Slot { blob: image.blob(i).ok().flatten().map(|b| b.bytes.to_vec()) })
            .collect();
        ImageBuilder {
            prefix: bytes[..sb.offset as usize].to_vec(),
            splash_offset: sb.offset,
            config: image.config_region(),
            slots,
            original_tail: Some(bytes[sb.offset as usize..].to_vec()),
            layout: SplashLayout::Packed,
        }
    }

    /// How the splash block is laid out when it is rebuilt (some splash image changed).
    pub fn set_layout(&mut self, layout: SplashLayout) {
        self.layout = layout;
    }

    /// The layout of [`Self::set_layout`].
    pub fn layout(&self) -> SplashLayout {
        self.layout
    }

    /// Number of splash slots.
    pub fn splash_count(&self) -> usize {
        self.slots.len()
    }

    fn encode(
        img: &Composite<'_>,
        choice: CompressionChoice,
    ) -> Result<(Vec<u8>, Compression), ImageError> {
        let (_, len) = img.resolve(choice)?;
        let mut buf = vec![0u8; SPLASH_HEADER_SIZE + len];
        let (n, comp) = img.encode_blob(choice, &mut buf)?;
        buf.truncate(n);
        Ok((buf, comp))
    }

    /// Replaces splash image `index` and returns the compression chosen.
    pub fn replace_splash(
        &mut self,
        index: usize,
        img: &Composite<'_>,
        choice: CompressionChoice,
    ) -> Result<Compression, ImageError> {
        let count = self.slots.len();
        let slot = self.slots.get_mut(index).ok_or(ImageError::NoSuchSplash { index, count })?;
        let (blob, comp) = Self::encode(img, choice)?;
        if slot.blob.as_deref() != Some(&blob[..]) {
            slot.blob = Some(blob);
            self.original_tail = None;
        }
        Ok(comp)
    }

    /// Appends a splash image; returns its index and compression.
    pub fn append_splash(
        &mut self,
        img: &Composite<'_>,
        choice: CompressionChoice,
    ) -> Result<(usize, Compression), ImageError> {
        if self.slots.len() >= MAX_SPLASH {
            return Err(ImageError::TooLarge {
                what: "splash image count",
                size: self.slots.len() as u64 + 1,
                max: MAX_SPLASH as u64,
            });
        }
        let (blob, comp) = Self::encode(img, choice)?;
        self.slots.push(Slot { blob: Some(blob) });
        self.original_tail = None;
        Ok((self.slots.len() - 1, comp))
    }

    /// Keeps only the first `n` splash slots.
    pub fn truncate_splash(&mut self, n: usize) {
        if n < self.slots.len() {
            self.slots.truncate(n);
            self.original_tail = None;
        }
    }

    /// Writes the default startup sequence into the application config.
    pub fn set_startup(&mut self, seq: &StartupSequence<'_>) -> Result<(), ImageError> {
        let (off, size) = (self.config.0 as usize, self.config.1 as usize);
        // The config normally precedes the splash block; if it does not, patch the tail.
        if off + size <= self.prefix.len() {
            config::write_startup(&mut self.prefix[off..off + size], seq)
        } else {
            let tail = self.original_tail.as_mut().ok_or(ImageError::Value {
                place: super::Place::AppConfig(self.config.0),
                field: "position",
                found: off as u64,
                expected: "before the splash block when splash images change",
            })?;
            let s = off - self.splash_offset as usize;
            config::write_startup(&mut tail[s..s + size], seq)
        }
    }

    /// Header of splash slot `index` (for reports).
    pub fn splash_header(&self, index: usize) -> Option<SplashHeader> {
        let b = self.slots.get(index)?.blob.as_ref()?;
        SplashHeader::parse(b, super::Place::Image).ok()
    }

    /// The new image.
    pub fn build(&self) -> Result<Vec<u8>, ImageError> {
        if let Some(tail) = &self.original_tail {
            let mut out = self.prefix.clone();
            out.extend_from_slice(tail);
            return Ok(out);
        }
        let mut out = self.prefix.clone();
        let n = self.slots.len();
        let block = self.layout.block_start(out.len() as u64);
        let table_end = block + 12 + 8 * n as u64;
        if table_end > layout::MAX_IMAGE_BYTES as u64 {
            return Err(ImageError::TooLarge {
                what: "image",
                size: table_end,
                max: layout::MAX_IMAGE_BYTES as u64,
            });
        }
        if block > out.len() as u64 {
            // Moved to a sector boundary: 0xFF (erased) padding before it.
            out.resize(block as usize, 0xFF);
        }
        out.extend_from_slice(&SPLASH_SIG1.to_le_bytes());
        out.extend_from_slice(&SPLASH_SIG2.to_le_bytes());
        out.extend_from_slice(&(n as u32).to_le_bytes());
        let table_at = out.len();
        out.resize(table_at + 8 * n, 0xFF);
        for (i, slot) in self.slots.iter().enumerate() {
            let Some(blob) = &slot.blob else { continue };
            let mut start = self.layout.image_start(out.len() as u64, blob.len() as u64);
            let cs2 = (CS2_BASE - FLASH_BASE) as u64;
            // CS1/CS2 boundary rule: a blob never straddles 0xFA000000.
            if start < cs2 && start + blob.len() as u64 > cs2 {
                start = cs2;
            }
            if start + blob.len() as u64 > layout::MAX_IMAGE_BYTES as u64 {
                return Err(ImageError::TooLarge {
                    what: "image",
                    size: start + blob.len() as u64,
                    max: layout::MAX_IMAGE_BYTES as u64,
                });
            }
            // Gaps (layout or CS2 rule) hold 0xFF, the erased state.
            out.resize(start as usize, 0xFF);
            let e = table_at + 8 * i;
            out[e..e + 4].copy_from_slice(&(FLASH_BASE + start as u32).to_le_bytes());
            out[e + 4..e + 8].copy_from_slice(&(blob.len() as u32).to_le_bytes());
            out.extend_from_slice(blob);
        }
        write_splash_entries(&mut out, block as u32);
        Ok(out)
    }
}

/// Points `Splash_Data[0]` at the splash block at file offset `block` and marks
/// `Splash_Data[1..4]` unused. The size given is the flash the block occupies in whole erase
/// sectors (from its address to the end of the sector holding its last byte): a change that
/// keeps the splash data inside the same sectors leaves the flash-table sector, with its
/// 128 KiB of application code, untouched by a differential flash.
fn write_splash_entries(out: &mut [u8], block: u32) {
    let field = FLASH_TABLE_OFFSET as usize + SPLASH_DATA_FIELD;
    let end = (out.len() as u32).div_ceil(layout::SECTOR_SIZE) * layout::SECTOR_SIZE;
    layout::put_u32(out, field, FLASH_BASE + block);
    layout::put_u32(out, field + 4, end - block);
    for i in 1..4 {
        layout::put_u32(out, field + 8 * i, layout::UNUSED);
        layout::put_u32(out, field + 8 * i + 4, layout::UNUSED);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::layout::SECTOR_SIZE;
    use crate::image::synthetic::{SyntheticOptions, base_image};

    const S: usize = SECTOR_SIZE as usize;
    /// Placeholder application code that puts the splash block at 0x15F170, just short of the
    /// sector boundary 0x160000, as in TI's v4.4 image (0x15EFD0).
    const TI_LIKE_APP: usize = 0x15_7C00 - 0x2_0200;

    /// A 912-pixel-wide raw image of `lines` lines (32 + 2736·lines bytes), content `seed`.
    fn raw(lines: u16, seed: u32) -> Vec<u32> {
        (0..912 * lines as u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) ^ seed) & 0xFF_FFFF)
            .collect()
    }

    fn builder(app_code_len: usize, layout: SplashLayout) -> ImageBuilder {
        let base = base_image(&SyntheticOptions {
            app_code_len,
            tag: b"placement test",
            ..Default::default()
        });
        let mut b = ImageBuilder::from_image(&FlashImage::parse(&base).unwrap());
        b.set_layout(layout);
        b
    }

    fn append(b: &mut ImageBuilder, px: &[u32]) {
        let c = Composite::from_rgb(912, (px.len() / 912) as u16, px).unwrap();
        b.append_splash(&c, CompressionChoice::Force(Compression::None)).unwrap();
    }

    fn le32(b: &[u8], o: usize) -> u32 {
        u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
    }

    /// (offset, len) of every used blob.
    fn spans(bytes: &[u8]) -> Vec<(usize, usize)> {
        FlashImage::parse(bytes)
            .unwrap()
            .blobs()
            .map(|b| (b.offset as usize, b.bytes.len()))
            .collect()
    }

    /// Sector starts where `a` and `b` differ (compared over the longer length, 0xFF past the
    /// end: erased flash).
    fn differing_sectors(a: &[u8], b: &[u8]) -> Vec<usize> {
        let at = |v: &[u8], i: usize| v.get(i).copied().unwrap_or(0xFF);
        (0..a.len().max(b.len()).div_ceil(S))
            .filter(|&s| (s * S..(s + 1) * S).any(|i| at(a, i) != at(b, i)))
            .map(|s| s * S)
            .collect()
    }

    #[test]
    fn sector_layout_moves_the_block_and_keeps_small_images_off_boundaries() {
        let imgs: Vec<Vec<u32>> = (0..4).map(|i| raw(4, i)).collect(); // 10 976 bytes each
        let mut packed = builder(TI_LIKE_APP, SplashLayout::Packed);
        let mut sectors = builder(TI_LIKE_APP, SplashLayout::LIGHTCRAFTER);
        for px in &imgs {
            append(&mut packed, px);
            append(&mut sectors, px);
        }
        let p = packed.build().unwrap();
        let s = sectors.build().unwrap();
        // TI's packing: blob 0 right after the table at 0x15F170, straddling 0x160000.
        assert_eq!(le32(&p, 0x2_0000 + 176), 0xF915_F170);
        assert_eq!(spans(&p)[0], (0x15_F170 + 12 + 32, 10_976));
        let pu = FlashImage::parse(&p).unwrap().sector_use(SECTOR_SIZE.try_into().unwrap());
        assert_eq!((pu.block_aligned, pu.extra_sector, pu.sectors), (false, 1, 2));

        // Sector layout: the block at 0x160000, the flash table pointing there, 0xFF before it,
        // the base unchanged otherwise. `Splash_Data[0]` is address and size: both differ,
        // since the size counts whole sectors from the block's address.
        assert_eq!(le32(&s, 0x2_0000 + 176), 0xF916_0000);
        assert!(s[0x15_F170..0x16_0000].iter().all(|&b| b == 0xFF));
        let field = 0x2_0000 + 176..0x2_0000 + 184;
        assert!(
            s[..field.start] == p[..field.start]
                && s[field.end..0x15_F170] == p[field.end..0x15_F170]
        );
        assert_eq!(le32(&s, 0x16_0000), 0x1234_5678);
        let starts: Vec<usize> = spans(&s).iter().map(|x| x.0).collect();
        let first = 0x16_0000 + 12 + 32;
        assert_eq!(starts, [first, first + 10_976, first + 2 * 10_976, first + 3 * 10_976]);
        let su = FlashImage::parse(&s).unwrap().sector_use(SECTOR_SIZE.try_into().unwrap());
        assert_eq!(
            (su.block_aligned, su.padding_before_block, su.padding_between, su.extra_sector),
            (true, 0x16_0000 - 0x15_F170, 0, 0)
        );
        assert_eq!(
            (su.images, su.sectors, su.free_in_last_sector as usize),
            (4, 1, 0x18_0000 - s.len())
        );

        // Changing any one image (same size) differs in that one sector only.
        for k in 0..4 {
            let mut b = ImageBuilder::from_image(&FlashImage::parse(&s).unwrap());
            b.set_layout(SplashLayout::LIGHTCRAFTER);
            let px = raw(4, 100 + k as u32);
            let c = Composite::from_rgb(912, 4, &px).unwrap();
            b.replace_splash(k, &c, CompressionChoice::Force(Compression::None)).unwrap();
            let out = b.build().unwrap();
            assert_eq!(differing_sectors(&s, &out), [0x16_0000], "image {k}");
        }
    }

    #[test]
    fn small_base_keeps_its_block_when_padding_would_cost_more() {
        // Block at 0x27970: 31 088 bytes of base data share its sector, 99 984 of padding
        // would be needed to avoid that.
        let mut b = builder(256, SplashLayout::LIGHTCRAFTER);
        append(&mut b, &raw(4, 1));
        let out = b.build().unwrap();
        assert_eq!(le32(&out, 0x2_0000 + 176), 0xF902_7970);
        assert_eq!(spans(&out), [(0x2_7970 + 12 + 8, 10_976)]);
    }

    #[test]
    fn rebuilds_of_a_sector_laid_out_image_keep_its_layout() {
        let mut b = builder(TI_LIKE_APP, SplashLayout::LIGHTCRAFTER);
        for i in 0..3 {
            append(&mut b, &raw(4, i));
        }
        // 246 272 bytes: 3 sectors where the data ends, 2 from the next boundary.
        append(&mut b, &raw(90, 9));
        let bytes = b.build().unwrap();
        let img = FlashImage::parse(&bytes).unwrap();
        assert_eq!(spans(&bytes)[3].0, 0x18_0000);
        // Unchanged: identical, whatever the layout.
        for layout in [SplashLayout::Packed, SplashLayout::LIGHTCRAFTER] {
            let mut r = ImageBuilder::from_image(&img);
            r.set_layout(layout);
            assert!(r.build().unwrap() == bytes);
        }
        // The same images again (re-encoded from their pixels): identical too.
        let mut r = ImageBuilder::from_image(&img);
        r.set_layout(SplashLayout::LIGHTCRAFTER);
        for blob in img.blobs() {
            let mut brg = vec![0u8; blob.header.decoded_len()];
            blob.decode_into(&mut brg).unwrap();
            let c = Composite::from_brg(blob.header.width, blob.header.height, &brg).unwrap();
            r.replace_splash(blob.index as usize, &c, CompressionChoice::Force(Compression::None))
                .unwrap();
        }
        assert!(r.build().unwrap() == bytes);
        // A changed image with a sector-laid-out base: the block stays put.
        let px = raw(4, 77);
        let c = Composite::from_rgb(912, 4, &px).unwrap();
        r.replace_splash(1, &c, CompressionChoice::Force(Compression::None)).unwrap();
        let out = r.build().unwrap();
        assert_eq!(
            spans(&out).iter().map(|x| x.0).collect::<Vec<_>>(),
            spans(&bytes).iter().map(|x| x.0).collect::<Vec<_>>()
        );
        assert_eq!(differing_sectors(&bytes, &out), [0x16_0000]);
    }

    #[test]
    fn growth_within_the_sector_tail_moves_no_image_in_another_sector() {
        // 16 images of 10 976 bytes: 11 fit in the block's sector (10 196 bytes left), 5 in
        // the next.
        let imgs: Vec<Vec<u32>> = (0..16).map(|i| raw(4, i)).collect();
        let mut b = builder(TI_LIKE_APP, SplashLayout::LIGHTCRAFTER);
        for px in &imgs {
            append(&mut b, px);
        }
        let old = b.build().unwrap();
        let before = spans(&old);
        assert_eq!(before[11].0, 0x18_0000);
        assert_eq!(0x18_0000 - (before[10].0 + before[10].1), 10_196);
        let grown = |lines: u16| {
            let mut b = ImageBuilder::from_image(&FlashImage::parse(&old).unwrap());
            b.set_layout(SplashLayout::LIGHTCRAFTER);
            let px = raw(lines, 55);
            let c = Composite::from_rgb(912, lines, &px).unwrap();
            b.replace_splash(2, &c, CompressionChoice::Force(Compression::None)).unwrap();
            b.build().unwrap()
        };
        // Image 2 grows by 8 208 bytes: images 3–10 move within the sector, 11–15 stay.
        let new = grown(7);
        let after = spans(&new);
        assert_eq!(after[2].1, 32 + 7 * 2736);
        assert_eq!(after[3].0, before[3].0 + 3 * 2736);
        assert_eq!(after[11..], before[11..]);
        assert_eq!(differing_sectors(&old, &new), [0x16_0000]);
        // By 10 944 bytes, more than the tail: image 10 goes to the next sector, which then
        // differs too (the limit of a rule that does not know the image it replaces).
        let new = grown(8);
        assert_eq!(spans(&new)[10].0, 0x18_0000);
        assert_eq!(differing_sectors(&old, &new), [0x16_0000, 0x18_0000]);
    }
}
