//! Building a new image from a parsed one (feature `alloc`).

extern crate alloc;
use alloc::vec;
use alloc::vec::Vec;

use super::config::{self, StartupSequence};
use super::error::ImageError;
use super::layout::{self, CS2_BASE, FLASH_BASE};
use super::splash::{Composite, Compression, CompressionChoice, SPLASH_HEADER_SIZE, SplashHeader};
use super::{FlashImage, MAX_SPLASH, SPLASH_SIG1, SPLASH_SIG2};

#[derive(Debug, Clone)]
struct Slot {
    /// Header + data, `None` for an unused slot.
    blob: Option<Vec<u8>>,
}

/// Builds a new image: the original up to the splash block (with the startup sequence patched
/// into the application config when set), then a new splash block. As TI's builder does,
/// nothing else in the flash table changes and whatever followed the old splash block is
/// dropped — unless no splash image changed, in which case the old splash block and
/// everything after it are kept byte for byte, so parse → build → identical bytes.
#[derive(Debug, Clone)]
pub struct ImageBuilder {
    prefix: Vec<u8>,
    splash_offset: u32,
    config: (u32, u32),
    slots: Vec<Slot>,
    original_tail: Option<Vec<u8>>,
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
        }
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
        out.extend_from_slice(&SPLASH_SIG1.to_le_bytes());
        out.extend_from_slice(&SPLASH_SIG2.to_le_bytes());
        out.extend_from_slice(&(n as u32).to_le_bytes());
        let table_at = out.len();
        out.resize(table_at + 8 * n, 0xFF);
        for (i, slot) in self.slots.iter().enumerate() {
            let Some(blob) = &slot.blob else { continue };
            let mut start = out.len() as u64;
            let cs2 = (CS2_BASE - FLASH_BASE) as u64;
            // CS1/CS2 boundary rule: a blob never straddles 0xFA000000.
            if start < cs2 && start + blob.len() as u64 > cs2 {
                out.resize(cs2 as usize, 0xFF);
                start = cs2;
            }
            if start + blob.len() as u64 > layout::MAX_IMAGE_BYTES as u64 {
                return Err(ImageError::TooLarge {
                    what: "image",
                    size: start + blob.len() as u64,
                    max: layout::MAX_IMAGE_BYTES as u64,
                });
            }
            let e = table_at + 8 * i;
            out[e..e + 4].copy_from_slice(&(FLASH_BASE + start as u32).to_le_bytes());
            out[e + 4..e + 8].copy_from_slice(&(blob.len() as u32).to_le_bytes());
            out.extend_from_slice(blob);
        }
        Ok(out)
    }
}
