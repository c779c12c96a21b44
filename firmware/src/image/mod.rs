//! The DLP LightCrafter 4500 firmware image (`DLPR350PROM_v4.x.bin`): parse it into a typed
//! description, decode and encode splash (pattern) images, set the default startup sequence
//! and build a new image. Layout per `PROTOCOL.md` §4.
//!
//! ```text
//! file offset = flash address − 0xF9000000
//! 0x000000 ┌──────────────────────────┐
//!          │ bootloader (128 KiB)     │  never erased, never written
//! 0x020000 ├──────────────────────────┤
//!          │ flash table (464 B)      │  signature 0x01234567, region pointers
//!          │ application code, ASIC   │
//!          │ config, APPL_Config_Data │  "ini" defaults: startup sequence, LEDs… (§4.5)
//!          ├──────────────────────────┤ ← Splash_Data[0].address
//!          │ splash block: sig1 sig2 N│  0x12345678 0x87654321, N ≤ 256
//!          │ N × {address, size}      │
//!          │ blob 0: "Splc" hdr + data│  TI: back to back; a blob never straddles
//!          │ blob 1 …                 │  0xFA000000 (CS1/CS2): moved there, gap 0xFF
//!          └──────────────────────────┘ end of file
//! ```
//!
//! # Layout for differential flashing
//! By default `ImageBuilder` lays a new splash block out as TI's builder does
//! ([`SplashLayout::Packed`]). [`SplashLayout::Sectors`], which `fringe firmware build`
//! uses, places the block and its images on the flash's 128 KiB erase sectors instead, so
//! that a change to one image rewrites as few sectors as possible:
//! * the block moves to a sector boundary when the padding is smaller than the data it would
//!   share that sector with;
//! * an image never spans more sectors than its size needs (one that fits in a sector never
//!   straddles a boundary).
//!
//! All gaps hold 0xFF, and the rules are in [`placement`]. With the paper's twelve 8-bit
//! patterns (four 4-line composites) on a TI-sized image, every composite ends up in one
//! sector, and changing one pattern rewrites that sector alone. [`FlashImage::sector_use`]
//! reports how an image's splash data sits on sectors and how much padding it carries.
//!
//! Everything in the core works on caller buffers and never panics on input: malformed
//! images give an [`ImageError`] naming the offset and the field, e.g.
//! `splash blob 3 at 0x15F2000: header signature is 0x00000000, expected 'Splc'`.
//! With feature `alloc`, [`ImageBuilder`] assembles new images and [`synthetic`] makes
//! minimal images following the layout (tests, `fringe firmware new`).
//!
//! # Starting from TI's official firmware
//! No TI binary ships with this project. To put patterns into a real projector:
//! 1. Download TI's LightCrafter 4500 firmware (`DLPR350PROM_v4.4.0.bin`, part of the
//!    "DLPR350" / LightCrafter 4500 GUI download on ti.com). The application-config layout
//!    (v4.0-era or v4.4) is detected from the image; an unknown one is refused, see [`config`].
//! 2. `fringe firmware info DLPR350PROM_v4.4.0.bin` — check it parses (versions, splash
//!    images, default sequence).
//! 3. `fringe firmware build --base DLPR350PROM_v4.4.0.bin --capture DIR --bit-depth 8
//!    --exposure-us 50000 --out NEW.bin` — replaces the splash images with the composites of
//!    the capture's patterns and sets the default startup sequence. The splash block moves to
//!    0x160000 (4 144 bytes of 0xFF padding, printed) so that each composite sits in one
//!    sector ([`SplashLayout::Sectors`]); `--layout packed` keeps TI's placement.
//! 4. `fringe firmware flash NEW.bin` — programs everything after the bootloader, only the
//!    sectors that changed. After a change of one pattern that is the one sector holding its
//!    composite.

pub mod config;
pub mod error;
pub mod layout;
pub mod placement;
pub mod plan;
pub mod sanity;
pub mod splash;

#[cfg(feature = "alloc")]
mod build;
#[cfg(feature = "alloc")]
pub mod info;
#[cfg(feature = "alloc")]
pub mod recipe;
#[cfg(feature = "alloc")]
pub mod synthetic;

#[cfg(feature = "alloc")]
pub use build::ImageBuilder;
pub use config::{AppConfig, ConfigLayout, SeqEntry, StartupSequence};
pub use error::{ImageError, Place, RleProblem};
pub use layout::{FlashTable, Region};
pub use placement::{SectorUse, SplashLayout};
pub use splash::{Composite, Compression, CompressionChoice, SplashHeader};

use layout::{BOOTLOADER_SIZE, CS3_REMAP, FLASH_BASE, FLASH_TABLE_OFFSET, UNUSED, read_u32};

/// First splash-block signature.
pub const SPLASH_SIG1: u32 = 0x1234_5678;
/// Second splash-block signature.
pub const SPLASH_SIG2: u32 = 0x8765_4321;
/// Largest number of splash blobs in a block.
pub const MAX_SPLASH: usize = 256;

/// One splash image (blob) inside a parsed image.
#[derive(Debug, Clone, Copy)]
pub struct SplashBlob<'a> {
    /// Blob index (= flash image index used by the image LUT and 0x1A39).
    pub index: u16,
    /// File offset of the blob (the header).
    pub offset: u32,
    /// The parsed header.
    pub header: SplashHeader,
    /// Header + data bytes.
    pub bytes: &'a [u8],
}

impl<'a> SplashBlob<'a> {
    /// Data after the header.
    pub fn data(&self) -> &'a [u8] {
        &self.bytes[splash::SPLASH_HEADER_SIZE..]
    }

    /// Decodes into `out` (B,R,G per pixel, `header.decoded_len()` bytes).
    pub fn decode_into(&self, out: &mut [u8]) -> Result<(), ImageError> {
        self.header.decode(self.data(), Some(out), self.place())
    }

    /// The error location of this blob.
    pub fn place(&self) -> Place {
        Place::SplashBlob { index: self.index, offset: self.offset }
    }
}

/// The splash block of a parsed image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplashBlock {
    /// File offset of the block.
    pub offset: u32,
    /// Number of blob slots (N).
    pub count: u16,
    /// File offset just after the blob table (`offset + 12 + 8·N`).
    pub table_end: u32,
    /// File offset just after the last used blob (or `table_end`).
    pub data_end: u32,
}

/// A parsed firmware image (borrowing the file bytes).
#[derive(Debug, Clone)]
pub struct FlashImage<'a> {
    bytes: &'a [u8],
    table: FlashTable,
    splash: SplashBlock,
    config_offset: u32,
    config_size: u32,
}

fn addr_to_offset(
    address: u32,
    len: usize,
    place: Place,
    field: &'static str,
) -> Result<u32, ImageError> {
    let a = if address < FLASH_BASE { address.wrapping_add(CS3_REMAP) } else { address };
    let end = FLASH_BASE as u64 + len as u64;
    if (a as u64) < (FLASH_BASE + BOOTLOADER_SIZE) as u64 || a as u64 >= end {
        return Err(ImageError::Address {
            place,
            field,
            address,
            start: FLASH_BASE + BOOTLOADER_SIZE,
            end: end.min(u32::MAX as u64) as u32,
        });
    }
    Ok(a - FLASH_BASE)
}

impl<'a> FlashImage<'a> {
    /// Parses and checks an image: flash table, application config, splash block, every blob
    /// header and every blob's data (RLE streams are walked completely).
    pub fn parse(bytes: &'a [u8]) -> Result<FlashImage<'a>, ImageError> {
        if bytes.len() > layout::MAX_IMAGE_BYTES {
            return Err(ImageError::TooLarge {
                what: "image",
                size: bytes.len() as u64,
                max: layout::MAX_IMAGE_BYTES as u64,
            });
        }
        let table = FlashTable::parse(bytes)?;
        let tplace = Place::FlashTable(FLASH_TABLE_OFFSET);
        let min_after_table = FLASH_TABLE_OFFSET + layout::FLASH_TABLE_SIZE as u32;

        let cfg = table.appl_config[0];
        let config_offset =
            addr_to_offset(cfg.address, bytes.len(), tplace, "APPL_Config_Data[0].address")?;
        if config_offset < min_after_table {
            return Err(ImageError::Address {
                place: tplace,
                field: "APPL_Config_Data[0].address",
                address: cfg.address,
                start: FLASH_BASE + min_after_table,
                end: FLASH_BASE + bytes.len() as u32,
            });
        }
        let config_size =
            if cfg.size == UNUSED { config::CONFIG_MIN_SIZE as u32 } else { cfg.size };
        let cend = config_offset as u64 + config_size as u64;
        if cend > bytes.len() as u64 {
            return Err(ImageError::Truncated {
                place: Place::AppConfig(config_offset),
                field: "APPL_Config_Data[0]",
                end: cend,
                len: bytes.len(),
            });
        }
        AppConfig::new(&bytes[config_offset as usize..cend as usize], config_offset)?;

        let sp = table.splash[0];
        let splash_off = addr_to_offset(sp.address, bytes.len(), tplace, "Splash_Data[0].address")?;
        if splash_off < min_after_table {
            return Err(ImageError::Address {
                place: tplace,
                field: "Splash_Data[0].address",
                address: sp.address,
                start: FLASH_BASE + min_after_table,
                end: FLASH_BASE + bytes.len() as u32,
            });
        }
        let bplace = Place::SplashBlock(splash_off);
        let so = splash_off as usize;
        let sig1 = read_u32(bytes, so, bplace, "sig1")?;
        if sig1 != SPLASH_SIG1 {
            return Err(ImageError::Signature {
                place: bplace,
                field: "sig1",
                found: sig1,
                expected: "0x12345678",
            });
        }
        let sig2 = read_u32(bytes, so + 4, bplace, "sig2")?;
        if sig2 != SPLASH_SIG2 {
            return Err(ImageError::Signature {
                place: bplace,
                field: "sig2",
                found: sig2,
                expected: "0x87654321",
            });
        }
        let count = read_u32(bytes, so + 8, bplace, "blob count")?;
        if count as usize > MAX_SPLASH {
            return Err(ImageError::Limit {
                place: bplace,
                field: "blob count",
                found: count as u64,
                max: MAX_SPLASH as u64,
            });
        }
        let table_end = so + 12 + 8 * count as usize;
        if table_end > bytes.len() {
            return Err(ImageError::Truncated {
                place: bplace,
                field: "blob table",
                end: table_end as u64,
                len: bytes.len(),
            });
        }
        let mut img = FlashImage {
            bytes,
            table,
            splash: SplashBlock {
                offset: splash_off,
                count: count as u16,
                table_end: table_end as u32,
                data_end: table_end as u32,
            },
            config_offset,
            config_size,
        };
        let mut data_end = table_end as u32;
        for i in 0..count as u16 {
            if let Some(b) = img.blob(i)? {
                b.header.decode(b.data(), None, b.place())?;
                data_end = data_end.max(b.offset + b.bytes.len() as u32);
            }
        }
        img.splash.data_end = data_end;
        Ok(img)
    }

    /// The image bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The flash table.
    pub fn table(&self) -> &FlashTable {
        &self.table
    }

    /// The splash block.
    pub fn splash_block(&self) -> SplashBlock {
        self.splash
    }

    /// The application configuration.
    pub fn config(&self) -> AppConfig<'a> {
        let o = self.config_offset as usize;
        // Checked in `parse`.
        AppConfig::new(&self.bytes[o..o + self.config_size as usize], self.config_offset)
            .unwrap_or_else(|_| unreachable!("checked in parse"))
    }

    /// File offset and size of the application configuration.
    pub fn config_region(&self) -> (u32, u32) {
        (self.config_offset, self.config_size)
    }

    /// Number of blob slots.
    pub fn splash_count(&self) -> usize {
        self.splash.count as usize
    }

    /// Blob `index`: `None` for an unused slot (address 0xFFFFFFFF).
    pub fn blob(&self, index: u16) -> Result<Option<SplashBlob<'a>>, ImageError> {
        if index >= self.splash.count {
            return Err(ImageError::NoSuchSplash {
                index: index as usize,
                count: self.splash.count as usize,
            });
        }
        let bplace = Place::SplashBlock(self.splash.offset);
        let e = self.splash.offset as usize + 12 + 8 * index as usize;
        let address = read_u32(self.bytes, e, bplace, "blob address")?;
        let size = read_u32(self.bytes, e + 4, bplace, "blob size")?;
        if address == UNUSED {
            return Ok(None);
        }
        let offset = addr_to_offset(address, self.bytes.len(), bplace, "blob address")?;
        let place = Place::SplashBlob { index, offset };
        if offset < self.splash.table_end {
            return Err(ImageError::Address {
                place,
                field: "blob address",
                address,
                start: FLASH_BASE + self.splash.table_end,
                end: FLASH_BASE + self.bytes.len() as u32,
            });
        }
        let end = offset as u64 + size as u64;
        if end > self.bytes.len() as u64 {
            return Err(ImageError::Truncated { place, field: "blob", end, len: self.bytes.len() });
        }
        let blob = &self.bytes[offset as usize..end as usize];
        let header = SplashHeader::parse(blob, place)?;
        if header.byte_count as u64 + splash::SPLASH_HEADER_SIZE as u64 != size as u64 {
            return Err(ImageError::Value {
                place,
                field: "header byte count + 32",
                found: header.byte_count as u64 + 32,
                expected: "the blob size in the splash table",
            });
        }
        Ok(Some(SplashBlob { index, offset, header, bytes: blob }))
    }

    /// Used blobs in index order (errors cannot occur after a successful [`Self::parse`]).
    pub fn blobs(&self) -> impl Iterator<Item = SplashBlob<'a>> + '_ {
        (0..self.splash.count).filter_map(|i| self.blob(i).ok().flatten())
    }

    /// Consistency of the flash table against this image (used before flashing): every used
    /// region in flash, outside the bootloader, inside the file.
    pub fn check_table(&self) -> Result<(), ImageError> {
        self.table.check_regions(self.bytes.len())
    }
}

#[cfg(feature = "std")]
mod std_io {
    //! std conveniences: read an image file, write one atomically.
    extern crate std;
    use std::{fs, io, path::Path, vec::Vec};

    /// Reads an image file (refusing files over TI's 30 MiB cap before reading them).
    pub fn read_image(path: &Path) -> io::Result<Vec<u8>> {
        let meta = fs::metadata(path)?;
        if !meta.is_file() {
            // A FIFO or device would block or never end.
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                std::format!("{} is not a regular file", path.display()),
            ));
        }
        if meta.len() > super::layout::MAX_IMAGE_BYTES as u64 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                std::format!(
                    "{} is {} bytes, firmware images are at most {} bytes",
                    path.display(),
                    meta.len(),
                    super::layout::MAX_IMAGE_BYTES
                ),
            ));
        }
        fs::read(path)
    }

    /// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
    /// The temporary name `.NAME.tmp-PID-N` is unique within the process and created new, so
    /// an existing file is never overwritten by it; every write, sync and rename error is
    /// returned and the temporary file removed.
    pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
        use std::io::Write;
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = dir.join(std::format!(".{name}.tmp-{}-{n}", std::process::id()));
        let result = fs::File::create_new(&tmp)
            .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
            .and_then(|()| fs::rename(&tmp, path));
        if result.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        result
    }
}

#[cfg(feature = "std")]
pub use std_io::{read_image, write_atomic};
