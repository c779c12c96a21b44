//! The emulator's flash array: two M29W128GL-like 16 MiB NOR parts with uniform 128 KiB
//! sectors, stored sparsely (an erased sector takes no memory).

/// Flash manufacturer ID reported by the bootloader (Micron/ST M29W128GL).
pub const MANUFACTURER_ID: u16 = 0x0020;
/// Flash device ID reported by the bootloader (M29W128GL).
pub const DEVICE_ID: u16 = 0x227E;
/// Sector size: uniform 128 KiB.
pub const SECTOR_SIZE: usize = 128 * 1024;
/// Total size: two 16 MiB parts (CS1 0xF9000000, CS2 0xFA000000).
pub const FLASH_SIZE: usize = 32 * 1024 * 1024;
/// Number of sectors.
pub const SECTOR_COUNT: usize = FLASH_SIZE / SECTOR_SIZE;
/// The bootloader region, never to be erased or written by a correct host.
pub const BOOTLOADER_SIZE: usize = 128 * 1024;
/// Flash address of offset 0 in the controller's address map.
pub const FLASH_BASE: u32 = 0xF900_0000;

/// NOR flash: erase sets a sector to 0xFF, programming can only clear bits (new = old AND data).
#[derive(Clone)]
pub struct Flash {
    sectors: Vec<Option<Box<[u8]>>>,
}

impl std::fmt::Debug for Flash {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let used = self.sectors.iter().filter(|s| s.is_some()).count();
        write!(f, "Flash {{ {used} of {SECTOR_COUNT} sectors programmed }}")
    }
}

impl Default for Flash {
    fn default() -> Self {
        Self::erased()
    }
}

impl Flash {
    /// All bytes 0xFF.
    pub fn erased() -> Self {
        Flash { sectors: vec![None; SECTOR_COUNT] }
    }

    /// Size in bytes (32 MiB).
    pub fn len(&self) -> usize {
        FLASH_SIZE
    }

    /// Always false (the array has a fixed size).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// One byte (0xFF past the end).
    pub fn byte(&self, offset: usize) -> u8 {
        if offset >= FLASH_SIZE {
            return 0xFF;
        }
        match &self.sectors[offset / SECTOR_SIZE] {
            Some(s) => s[offset % SECTOR_SIZE],
            None => 0xFF,
        }
    }

    /// Copies `buf.len()` bytes from `offset` (0xFF past the end).
    pub fn read(&self, offset: usize, buf: &mut [u8]) {
        let mut pos = offset;
        let mut done = 0;
        while done < buf.len() {
            if pos >= FLASH_SIZE {
                buf[done..].fill(0xFF);
                return;
            }
            let sector = pos / SECTOR_SIZE;
            let within = pos % SECTOR_SIZE;
            let n = (SECTOR_SIZE - within).min(buf.len() - done);
            match &self.sectors[sector] {
                Some(s) => buf[done..done + n].copy_from_slice(&s[within..within + n]),
                None => buf[done..done + n].fill(0xFF),
            }
            done += n;
            pos += n;
        }
    }

    /// `len` bytes from `offset` as a vector.
    pub fn to_vec(&self, offset: usize, len: usize) -> Vec<u8> {
        let mut v = vec![0u8; len];
        self.read(offset, &mut v);
        v
    }

    /// Erases the sector containing `offset`.
    pub fn erase_sector(&mut self, offset: usize) {
        if offset < FLASH_SIZE {
            self.sectors[offset / SECTOR_SIZE] = None;
        }
    }

    /// Programs bytes NOR-style (each byte becomes `old & new`). Bytes past the end are dropped.
    pub fn program(&mut self, offset: usize, data: &[u8]) {
        for (i, &b) in data.iter().enumerate() {
            let pos = offset + i;
            if pos >= FLASH_SIZE {
                break;
            }
            if b == 0xFF {
                continue;
            }
            let s = self.sectors[pos / SECTOR_SIZE]
                .get_or_insert_with(|| vec![0xFF; SECTOR_SIZE].into_boxed_slice());
            s[pos % SECTOR_SIZE] &= b;
        }
    }

    /// Unsigned 32-bit sum of the bytes in [offset, offset + len).
    pub fn checksum(&self, offset: usize, len: usize) -> u32 {
        let mut sum = 0u32;
        let mut pos = offset;
        let end = offset.saturating_add(len);
        while pos < end {
            if pos >= FLASH_SIZE {
                sum = sum.wrapping_add(0xFF * (end - pos) as u32);
                break;
            }
            let sector = pos / SECTOR_SIZE;
            let within = pos % SECTOR_SIZE;
            let n = (SECTOR_SIZE - within).min(end - pos);
            sum = match &self.sectors[sector] {
                Some(s) => s[within..within + n].iter().fold(sum, |a, &b| a.wrapping_add(b as u32)),
                None => sum.wrapping_add(0xFF * n as u32),
            };
            pos += n;
        }
        sum
    }

    /// True if the sector containing `offset` is fully erased.
    pub fn sector_is_erased(&self, offset: usize) -> bool {
        match self.sectors.get(offset / SECTOR_SIZE) {
            Some(Some(s)) => s.iter().all(|&b| b == 0xFF),
            _ => true,
        }
    }

    /// Loads a flat image (file offset 0 = flash offset 0) as a programmer would: every
    /// sector the image touches is erased first.
    pub fn load_image(&mut self, image: &[u8]) {
        let n = image.len().min(FLASH_SIZE);
        for s in (0..n).step_by(SECTOR_SIZE) {
            self.erase_sector(s);
        }
        self.program(0, &image[..n]);
    }

    /// Number of images in the splash block of the firmware in flash, read from the
    /// documented layout (PROTOCOL.md §4.1–4.3): flash table at 0x20000 (signature
    /// 0x01234567), `Splash_Data[0].address` at table offset 176, splash block signatures
    /// 0x12345678 / 0x87654321 then the blob count. `None` when there is no valid firmware.
    pub fn splash_image_count(&self) -> Option<u32> {
        let splash = self.splash_block_offset()?;
        let count = self.u32_at(splash + 8);
        (count <= 256).then_some(count)
    }

    /// File offset of the splash block, if the flash table is valid.
    pub fn splash_block_offset(&self) -> Option<usize> {
        let table = 0x20000;
        if self.u32_at(table) != 0x0123_4567 {
            return None;
        }
        let splash = self.u32_at(table + 176).checked_sub(FLASH_BASE)? as usize;
        if splash >= FLASH_SIZE
            || self.u32_at(splash) != 0x1234_5678
            || self.u32_at(splash + 4) != 0x8765_4321
        {
            return None;
        }
        Some(splash)
    }

    /// The firmware tag of the application config (`APPL_Config_Data[0]` + 4, 32 bytes,
    /// NUL-terminated), if the flash table is valid.
    pub fn firmware_tag(&self) -> Option<Vec<u8>> {
        let table = 0x20000;
        if self.u32_at(table) != 0x0123_4567 {
            return None;
        }
        let cfg = self.u32_at(table + 112).checked_sub(FLASH_BASE)? as usize;
        if cfg + 36 > FLASH_SIZE {
            return None;
        }
        let raw = self.to_vec(cfg + 4, 32);
        let end = raw.iter().position(|&b| b == 0)?;
        Some(raw[..=end].to_vec())
    }

    fn u32_at(&self, offset: usize) -> u32 {
        let mut b = [0u8; 4];
        self.read(offset, &mut b);
        u32::from_le_bytes(b)
    }
}
