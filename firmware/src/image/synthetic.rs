//! Synthetic images that follow the documented layout (feature `alloc`). No TI binary is
//! available to tests or to the emulator, so these stand in for `DLPR350PROM_v4.x.bin`: the
//! bootloader region and the application code are placeholders (not runnable firmware), the
//! flash table, the application configuration (TI defaults in the chosen layout, v4.4 by default) and the splash block
//! are real.
//!
//! Layout of [`base_image`] (file offsets):
//! `0x00000` placeholder bootloader (128 KiB) · `0x20000` flash table · `0x20200` placeholder
//! application code (`app_code_len` bytes) · next 1 KiB boundary: application config (0x7570
//! bytes) · next 16-byte boundary: splash block with no images.

extern crate alloc;
use alloc::vec;
use alloc::vec::Vec;

use super::config;
use super::error::ImageError;
use super::layout::{BOOTLOADER_SIZE, FLASH_BASE, FLASH_TABLE_OFFSET, FlashTable, Region};
use super::splash::{Composite, CompressionChoice};
use super::{FlashImage, ImageBuilder, SPLASH_SIG1, SPLASH_SIG2};

/// Text at offset 0x40 of the placeholder bootloader.
pub const BOOTLOADER_MARK: &[u8] = b"fringe synthetic bootloader placeholder - not DLPC350 code";

/// Options of a synthetic image.
#[derive(Debug, Clone, Copy)]
pub struct SyntheticOptions<'a> {
    /// Length of the placeholder application code.
    pub app_code_len: usize,
    /// DEFAULT.FIRMWARE_TAG.
    pub tag: &'a [u8],
    /// Layout of the application configuration.
    pub layout: config::ConfigLayout,
}

impl Default for SyntheticOptions<'_> {
    fn default() -> Self {
        SyntheticOptions {
            app_code_len: 256,
            tag: b"fringe synthetic",
            layout: config::ConfigLayout::V4_4,
        }
    }
}

/// Deterministic filler (xorshift) so that checksums of the placeholder regions are not trivial.
fn fill(buf: &mut [u8], seed: u32) {
    let mut s = seed | 1;
    for b in buf {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        *b = (s >> 24) as u8;
    }
}

/// An image with no splash images.
pub fn base_image(opts: &SyntheticOptions<'_>) -> Vec<u8> {
    let mut img = vec![0xFFu8; FLASH_TABLE_OFFSET as usize];
    fill(&mut img[..0x40], 0xB007);
    img[0x40..0x40 + BOOTLOADER_MARK.len()].copy_from_slice(BOOTLOADER_MARK);
    debug_assert_eq!(img.len(), BOOTLOADER_SIZE as usize);

    let app_at = FLASH_TABLE_OFFSET as usize + 0x200;
    let cfg_at = (app_at + opts.app_code_len).div_ceil(0x400) * 0x400;
    let splash_at = (cfg_at + config::TI_CONFIG_SIZE).div_ceil(16) * 16;

    let mut t = FlashTable::empty();
    t.app_code[0] = Region { address: FLASH_BASE + app_at as u32, size: opts.app_code_len as u32 };
    t.appl_config[0] =
        Region { address: FLASH_BASE + cfg_at as u32, size: config::TI_CONFIG_SIZE as u32 };
    t.splash[0] = Region { address: FLASH_BASE + splash_at as u32, size: 12 };
    t.free_address = FLASH_BASE + splash_at as u32;

    img.resize(splash_at + 12, 0xFF);
    let _ = t.write(&mut img[FLASH_TABLE_OFFSET as usize..]);
    fill(&mut img[app_at..app_at + opts.app_code_len], 0xA99);
    let _ = config::write_ti_defaults(
        &mut img[cfg_at..cfg_at + config::TI_CONFIG_SIZE],
        opts.tag,
        opts.layout,
    );
    img[splash_at..splash_at + 4].copy_from_slice(&SPLASH_SIG1.to_le_bytes());
    img[splash_at + 4..splash_at + 8].copy_from_slice(&SPLASH_SIG2.to_le_bytes());
    img[splash_at + 8..splash_at + 12].copy_from_slice(&0u32.to_le_bytes());
    img
}

/// A synthetic image holding `splash` (compression chosen per image).
pub fn minimal_image(
    opts: &SyntheticOptions<'_>,
    splash: &[Composite<'_>],
    choice: CompressionChoice,
) -> Result<Vec<u8>, ImageError> {
    let base = base_image(opts);
    let parsed = FlashImage::parse(&base)?;
    let mut b = ImageBuilder::from_image(&parsed);
    for img in splash {
        b.append_splash(img, choice)?;
    }
    b.build()
}
