//! Address space and flash table (PROTOCOL.md §4.1, §4.2).

use super::error::{ImageError, Place};

/// Flash address of the first byte of the image (chip select 1 base).
pub const FLASH_BASE: u32 = 0xF900_0000;
/// Flash address of chip select 2 (second 16 MiB chip); blobs never straddle it.
pub const CS2_BASE: u32 = 0xFA00_0000;
/// End (exclusive) of the LightCrafter 4500 flash address space (CS1 + CS2, no CS3).
pub const FLASH_END: u32 = 0xFB00_0000;
/// Added to a blob address below [`FLASH_BASE`] when reading (TI's CS3 remap).
pub const CS3_REMAP: u32 = 0x0300_0000;
/// Size of the bootloader region at the start of flash; never erased or written.
pub const BOOTLOADER_SIZE: u32 = 0x2_0000;
/// File offset of the flash table.
pub const FLASH_TABLE_OFFSET: u32 = 0x2_0000;
/// Offset where old images keep their flash table (inside the bootloader region; refused).
pub const OLD_FLASH_TABLE_OFFSET: u32 = 0x8000;
/// Flash-table signature.
pub const FLASH_TABLE_SIGNATURE: u32 = 0x0123_4567;
/// Size of the flash table in bytes.
pub const FLASH_TABLE_SIZE: usize = 464;
/// TI's cap on firmware images (`MAX_FIRMWARE_BYTES`, 30 MiB).
pub const MAX_IMAGE_BYTES: usize = 31_457_280;
/// An unused 32-bit field.
pub const UNUSED: u32 = 0xFFFF_FFFF;
/// Erase sector of the LightCrafter 4500's flash: the M29W128GL has uniform 128 KiB sectors
/// (PROTOCOL.md §5); a multiple of the S29GL032A's 64 KiB main sectors, and 0xFA000000 (CS2)
/// is a multiple of it.
pub const SECTOR_SIZE: u32 = 0x2_0000;
/// Byte offset of `Splash_Data[0].address` inside the flash table.
pub const SPLASH_DATA_FIELD: usize = 176;

pub(crate) fn read_u32(
    data: &[u8],
    off: usize,
    place: Place,
    field: &'static str,
) -> Result<u32, ImageError> {
    let end = off.checked_add(4).filter(|&e| e <= data.len()).ok_or(ImageError::Truncated {
        place,
        field,
        end: off as u64 + 4,
        len: data.len(),
    })?;
    let b = &data[off..end];
    Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

pub(crate) fn put_u32(out: &mut [u8], off: usize, v: u32) {
    out[off..off + 4].copy_from_slice(&v.to_le_bytes());
}

/// File offset of a flash address, if it lies in the flash address space.
pub fn file_offset(address: u32) -> Option<u32> {
    if (FLASH_BASE..FLASH_END).contains(&address) { Some(address - FLASH_BASE) } else { None }
}

/// One flash-table entry: a flash address and a byte count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Region {
    /// Flash address (e.g. `0xF9093C00`), `0xFFFFFFFF` when unused.
    pub address: u32,
    /// Byte count, `0xFFFFFFFF` when unused.
    pub size: u32,
}

impl Region {
    /// An unused entry (`0xFFFFFFFF`, `0xFFFFFFFF`).
    pub const UNUSED: Region = Region { address: UNUSED, size: UNUSED };

    /// True when the entry does not describe any data.
    pub fn is_unused(&self) -> bool {
        self.address == UNUSED || self.size == UNUSED || self.size == 0
    }
}

/// The flash table (464 bytes at file offset 0x20000), field by field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlashTable {
    /// Signature, `0x01234567`.
    pub signature: u32,
    /// Boot address (TI images: 0xF9000000).
    pub boot_address: u32,
    /// Table version (TI images: 0x13).
    pub version: u32,
    /// First free flash address.
    pub free_address: u32,
    /// Application code.
    pub app_code: [Region; 4],
    /// ASIC configuration data.
    pub asic_config: [Region; 4],
    /// Sequences.
    pub sequence: [Region; 4],
    /// Application configuration; `[0]` is the "ini" defaults (§4.5).
    pub appl_config: [Region; 4],
    /// OSD data.
    pub osd: [Region; 4],
    /// Splash data; `[0].address` is the start of the splash block.
    pub splash: [Region; 4],
    /// Other application binaries.
    pub appl_other: [Region; 4],
    /// Second splash table.
    pub splash2: [Region; 12],
    /// Batch files.
    pub batch: [Region; 16],
}

/// Names and byte offsets of the region groups of the flash table.
pub const TABLE_GROUPS: [(&str, usize, usize); 9] = [
    ("AppCode", 16, 4),
    ("ASIC_Config_Data", 48, 4),
    ("Sequence", 80, 4),
    ("APPL_Config_Data", 112, 4),
    ("OSD_Data", 144, 4),
    ("Splash_Data", 176, 4),
    ("APPL_OtherBinary", 208, 4),
    ("Splash_Data2", 240, 12),
    ("Batch_File", 336, 16),
];

/// Index of `Splash_Data` in [`TABLE_GROUPS`].
pub const SPLASH_GROUP: usize = 5;

impl FlashTable {
    /// A table with every region unused and the TI header values.
    pub fn empty() -> FlashTable {
        FlashTable {
            signature: FLASH_TABLE_SIGNATURE,
            boot_address: FLASH_BASE,
            version: 0x13,
            free_address: UNUSED,
            app_code: [Region::UNUSED; 4],
            asic_config: [Region::UNUSED; 4],
            sequence: [Region::UNUSED; 4],
            appl_config: [Region::UNUSED; 4],
            osd: [Region::UNUSED; 4],
            splash: [Region::UNUSED; 4],
            appl_other: [Region::UNUSED; 4],
            splash2: [Region::UNUSED; 12],
            batch: [Region::UNUSED; 16],
        }
    }

    /// Parses the table at file offset 0x20000 of `image` and checks its signature.
    pub fn parse(image: &[u8]) -> Result<FlashTable, ImageError> {
        let base = FLASH_TABLE_OFFSET as usize;
        let place = Place::FlashTable(FLASH_TABLE_OFFSET);
        if image.len() < base + FLASH_TABLE_SIZE {
            return Err(ImageError::Truncated {
                place,
                field: "flash table",
                end: (base + FLASH_TABLE_SIZE) as u64,
                len: image.len(),
            });
        }
        let sig = read_u32(image, base, place, "signature")?;
        if sig != FLASH_TABLE_SIGNATURE {
            // Old images keep the table at 0x8000, inside the bootloader sector: say so.
            let old = read_u32(image, OLD_FLASH_TABLE_OFFSET as usize, place, "signature")?;
            return Err(ImageError::Signature {
                place,
                field: "signature",
                found: sig,
                expected: if old == FLASH_TABLE_SIGNATURE {
                    "0x01234567 (this old-layout image has its table at 0x8000, inside the bootloader region: not supported)"
                } else {
                    "0x01234567"
                },
            });
        }
        let t = &image[base..base + FLASH_TABLE_SIZE];
        let w = |o: usize| u32::from_le_bytes([t[o], t[o + 1], t[o + 2], t[o + 3]]);
        let r = |o: usize| Region { address: w(o), size: w(o + 4) };
        fn group<const N: usize>(r: &dyn Fn(usize) -> Region, start: usize) -> [Region; N] {
            core::array::from_fn(|i| r(start + 8 * i))
        }
        Ok(FlashTable {
            signature: sig,
            boot_address: w(4),
            version: w(8),
            free_address: w(12),
            app_code: group(&r, 16),
            asic_config: group(&r, 48),
            sequence: group(&r, 80),
            appl_config: group(&r, 112),
            osd: group(&r, 144),
            splash: group(&r, 176),
            appl_other: group(&r, 208),
            splash2: group(&r, 240),
            batch: group(&r, 336),
        })
    }

    /// The regions of group `g` (index into [`TABLE_GROUPS`]).
    pub fn group(&self, g: usize) -> &[Region] {
        match g {
            0 => &self.app_code,
            1 => &self.asic_config,
            2 => &self.sequence,
            3 => &self.appl_config,
            4 => &self.osd,
            5 => &self.splash,
            6 => &self.appl_other,
            7 => &self.splash2,
            _ => &self.batch,
        }
    }

    /// Writes the 464 table bytes into `out[..464]`.
    pub fn write(&self, out: &mut [u8]) -> Result<(), ImageError> {
        if out.len() < FLASH_TABLE_SIZE {
            return Err(ImageError::BufferTooSmall { need: FLASH_TABLE_SIZE, have: out.len() });
        }
        put_u32(out, 0, self.signature);
        put_u32(out, 4, self.boot_address);
        put_u32(out, 8, self.version);
        put_u32(out, 12, self.free_address);
        for (g, &(_, start, n)) in TABLE_GROUPS.iter().enumerate() {
            for (i, reg) in self.group(g).iter().take(n).enumerate() {
                put_u32(out, start + 8 * i, reg.address);
                put_u32(out, start + 8 * i + 4, reg.size);
            }
        }
        Ok(())
    }

    /// Checks that every used region lies in the flash address space, outside the
    /// bootloader region and inside an image of `image_len` bytes. Returns the first problem.
    ///
    /// Of the splash entries only `Splash_Data[0].address` is checked: TI's firmware and
    /// tools (`dlpc350_firmware.cpp`) only ever use `Splash_Data[0]`, and TI's builder leaves
    /// its size and the entries `[1]`…`[3]` stale (TI's v4.4.0 image keeps `[1]`/`[2]` of an
    /// older splash set; after a rebuild they can point past the end of the new image).
    pub fn check_regions(&self, image_len: usize) -> Result<(), ImageError> {
        let place = Place::FlashTable(FLASH_TABLE_OFFSET);
        let lo = FLASH_BASE + BOOTLOADER_SIZE;
        let hi = FLASH_BASE.wrapping_add(image_len.min(u32::MAX as usize) as u32);
        for (g, &(name, _, _)) in TABLE_GROUPS.iter().enumerate() {
            for (i, reg) in self.group(g).iter().enumerate() {
                if reg.is_unused() || (g == SPLASH_GROUP && i > 0) {
                    continue;
                }
                if reg.address < lo || reg.address >= hi {
                    return Err(ImageError::Address {
                        place,
                        field: name,
                        address: reg.address,
                        start: lo,
                        end: hi,
                    });
                }
                let skip_size = g == SPLASH_GROUP;
                if !skip_size && (reg.address as u64 + reg.size as u64) > hi as u64 {
                    return Err(ImageError::Truncated {
                        place,
                        field: name,
                        end: (reg.address - FLASH_BASE) as u64 + reg.size as u64,
                        len: image_len,
                    });
                }
            }
        }
        Ok(())
    }
}
