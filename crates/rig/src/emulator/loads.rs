//! The emulator's image-load model: how long the DLPC350 takes to load one flash image into a
//! buffer, from the image's size in flash and its compression, as the device reports it for
//! command `0x1A3A` (ticks of 1/18667 ms).
//!
//! Model (the emulator's, not a measured device figure): a fixed set-up of
//! [`LOAD_SETUP_US`], the stored bytes (header + data) read at [`FLASH_BYTES_PER_US`], and
//! every pixel of the 24-bit buffer written at [`WRITE_NS_PER_PIXEL`] plus, for run-length
//! encoded images, [`RLE_NS_PER_PIXEL`] of decoding. An uncompressed 912 × 1140 image loads
//! in about 100 ms, half the 200 ms worst case of the LightCrafter 4500 user's guide; a 4-line
//! image in about 3 ms. An image index with no blob in flash (images reported through
//! [`super::Emulator::with_images`]) loads as an uncompressed full-size image.

use fringe_firmware::image::Place;
use fringe_firmware::image::layout::FLASH_BASE;
use fringe_firmware::image::splash::{
    Compression, PATTERN_HEIGHT, PATTERN_WIDTH, SPLASH_HEADER_SIZE, SplashHeader,
};

use super::flash::{FLASH_SIZE, Flash};

/// Fixed set-up time of one load (µs).
pub const LOAD_SETUP_US: u32 = 1_000;
/// Flash read rate (bytes per µs, i.e. MB/s).
pub const FLASH_BYTES_PER_US: u32 = 32;
/// Buffer write time per pixel (ns).
pub const WRITE_NS_PER_PIXEL: u32 = 2;
/// Extra decoding time per pixel of a run-length encoded image (ns).
pub const RLE_NS_PER_PIXEL: u32 = 6;

/// Modelled load time (µs) of an image stored in `stored_bytes` (header + data) of
/// `width × height` pixels with `compression`.
pub fn load_us(stored_bytes: u64, width: u16, height: u16, compression: Compression) -> u32 {
    let pixels = u64::from(width) * u64::from(height);
    let per_pixel = u64::from(WRITE_NS_PER_PIXEL)
        + if compression == Compression::Rle { u64::from(RLE_NS_PER_PIXEL) } else { 0 };
    let us = u64::from(LOAD_SETUP_US)
        + stored_bytes.div_ceil(u64::from(FLASH_BYTES_PER_US))
        + (pixels * per_pixel).div_ceil(1000);
    u32::try_from(us).unwrap_or(u32::MAX)
}

/// Load time of an uncompressed full-size pattern image.
pub fn uncompressed_us() -> u32 {
    let (w, h) = (PATTERN_WIDTH, PATTERN_HEIGHT);
    let bytes = SPLASH_HEADER_SIZE as u64 + u64::from(w) * u64::from(h) * 3;
    load_us(bytes, w, h, Compression::None)
}

/// Modelled load time (µs) of flash image `index` of the firmware in `flash`.
pub fn image_load_us(flash: &Flash, index: u32) -> u32 {
    blob_header(flash, index)
        .map(|(size, h)| load_us(u64::from(size), h.width, h.height, h.compression))
        .unwrap_or_else(uncompressed_us)
}

/// Size and header of blob `index` in the splash block, when flash holds one.
fn blob_header(flash: &Flash, index: u32) -> Option<(u32, SplashHeader)> {
    let splash = flash.splash_block_offset()?;
    if index >= flash.splash_image_count()? {
        return None;
    }
    let entry = splash + 12 + 8 * index as usize;
    let mut e = [0u8; 8];
    flash.read(entry, &mut e);
    let address = u32::from_le_bytes([e[0], e[1], e[2], e[3]]);
    let size = u32::from_le_bytes([e[4], e[5], e[6], e[7]]);
    let offset = address.checked_sub(FLASH_BASE)? as usize;
    if offset + SPLASH_HEADER_SIZE > FLASH_SIZE {
        return None;
    }
    let mut h = [0u8; SPLASH_HEADER_SIZE];
    flash.read(offset, &mut h);
    let place = Place::SplashBlob { index: index as u16, offset: offset as u32 };
    SplashHeader::parse(&h, place).ok().map(|h| (size, h))
}
