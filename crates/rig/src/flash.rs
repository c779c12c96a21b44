//! Flashing a firmware image over the DLPC350 bootloader (PROTOCOL.md §5), safely and fast.
//!
//! # The procedure
//! [`FlashMode::Full`] sends exactly the messages of TI's own upload routine (S2
//! `LCr4500::UploadFirmware`), in its order:
//!
//! 1. `0x3001` enter programming mode (no ACK); wait; close/re-open the HID device; wait;
//! 2. `0x3001` again (harmless in the bootloader, TI does it);
//! 3. `0x0015`/0x0C manufacturer ID, `0x0015`/0x0D device ID, looked up in the embedded flash
//!    parameter table ([`FLASH_PARTS`]); wait;
//! 4. `0x002F` set flash type (the table's "Alg" value);
//! 5. per sector from the one holding 0x20000 to the one holding the file end (not that one
//!    when the file ends exactly on its start): `0x0029` address, `0x0028` erase, poll
//!    `0x0015`/0x00 until status bit 3 (busy) clears;
//! 6. `0x0029` 0x20000, `0x002C` file size − 0x20000;
//! 7. the bytes from 0x20000 on in `0x0025` messages of ≤ 504 bytes (no ACK);
//! 8. `0x0026` compute checksum (no ACK), poll busy, `0x0015`/0x00 read checksum, compare with
//!    the host's u32 sum of the downloaded bytes;
//! 9. `0x0030` 0x02 exit programming mode (no ACK); wait; close/re-open.
//!
//! The waits of S2 (5 s, 5 s, 5 s, 1 s, 5 s, 5 s) are real-device waits for re-enumeration:
//! [`FlashTiming::ti`] has them, [`FlashTiming::none`] (for the emulator) has none. They go
//! through [`Transport::delay_ms`], virtual time on the emulator (a dry run records them as
//! `delay` records). `Transport::reconnect` is close + open, so S2's "wait, close, wait, open"
//! becomes both waits, then reconnect.
//!
//! # Resume
//! No mode sends anything before step 1: TI's flow is already resume-safe. If a previous run
//! lost the link, the device is still in the bootloader, where the first `0x3001` is a
//! harmless no-op and the close/re-open works whether or not the device re-enumerated.
//! Only when that first `0x3001` cannot be sent at all (a stale handle) is the device
//! re-opened and asked with one `0x0015` read whether the bootloader answers
//! ([`FlashReport::resumed`]); if it does, the application-mode steps are skipped.
//! An erase or checksum an interrupted run left running shows in byte 0 (status bit 3) of
//! the `0x0015` ID replies of step 3, which TI reads anyway: only when that byte says busy
//! is the status polled before going on, so a clean run sends no extra message.
//!
//! # Differential flashing
//! [`FlashMode::Differential`] (the default of `fringe firmware flash` on a device) asks the
//! device for checksums of each sector's part of the image after step 4 (`0x0029` start,
//! `0x002C` length, `0x0026`, poll, read) and erases and downloads only sectors that differ,
//! then checks the whole range as step 8. It first self-tests range checksums (four sums in
//! the first sector after the bootloader must be consistent); a device that fails gets a
//! full flash, with a message.
//!
//! The device's checksum is a plain byte sum. It cannot see bytes that merely move (a
//! phase-shifted fringe row has the same sum), nor a pattern replaced by one with the same
//! sum. The second case is the normal one for fringes: a cosine pattern of any frequency sums
//! to almost exactly 127.5 per pixel over whole lines. So when a sector's whole sum agrees, it
//! is checked again as the sums of windows between cut points ([`probe_cuts`]). There are
//! [`GENERIC_CUTS`] cuts at irregular fractions of the sector, and two more at odd offsets
//! inside every splash image of the new image that the sector holds. The sum of a partial
//! line changes with the pattern's frequency and phase even when the sum of whole lines does
//! not. The cost is a few reports per window, against ~2000 to rewrite a sector. A change that
//! keeps the sum of every window (two bytes swapped inside one window, say a permutation of
//! the startup sequence's LUT entries) still goes unseen: sums cannot rule that out.
//!
//! When only some sectors differ, a differing sector whose sum is 0xFF × its
//! length is exactly all-0xFF (no byte exceeds 0xFF and 255 × 128 KiB cannot wrap a u32): it
//! is already erased and is programmed without erasing (saving the part's ~1 s block erase).
//! When **every** sector differs, the rest is exactly TI's steps 5–9: every sector erased,
//! one `0x0029`/`0x002C`/`0x0025…` run over the whole image, the checksum of that run.
//! When only some differ, each run of adjacent rewritten sectors gets its own `0x0029`/`0x002C`
//! pair. The run also leaves out the 0xFF stretches of at least [`SKIP_ERASED_MIN`] bytes
//! (the padding of a sector-aware image layout, erased space in the application area):
//! those sectors have just been erased, or were found blank, so the flash already holds
//! 0xFF there. Each piece after a gap costs one more address/size pair, 4 reports, against 64
//! bytes a report saved. The final checksum covers the skipped bytes too.
//!
//! Differential flashing needs the device's checksums: a dry run (no device, replies from the
//! emulator model) therefore records TI's full upload sequence ([`FlashMode::Full`]) unless
//! differential mode is asked for explicitly.
//!
//! # Safety
//! Before anything is erased: the image must parse ([`FlashImage::parse`]), its flash table be
//! consistent, it must not exceed the flash part, the device's flash IDs must be in the table,
//! and the sector holding 0x20000 must start there (else erasing it would hit the
//! bootloader). Sector 0 / the bootloader region (0x00000–0x1FFFF) is never erased or written:
//! every address sent is checked against it. If the link drops, the device stays in the
//! bootloader, which is never touched, and re-running completes the job.

use core::fmt;

use fringe_firmware::image::{FlashImage, ImageError, layout};
use fringe_protocol::command::bootloader::{
    BootloaderInfo, BootloaderReply, ComputeChecksum, DownloadData, EnterProgrammingMode,
    ExitProgrammingMode, InfoSelector, SectorErase, SetDownloadSize, SetFlashAddress, SetFlashType,
};
use fringe_protocol::{Device, DeviceError, Transport};

/// First byte the flasher writes: everything below is the bootloader.
pub const FLASH_START: u32 = layout::BOOTLOADER_SIZE;
/// Largest download chunk (`0x0025` payload).
pub const CHUNK: usize = DownloadData::MAX_LEN;
/// Cuts at irregular fractions of every sector compared in differential mode; splash images
/// add their own (see [`probe_cuts`]).
pub const GENERIC_CUTS: usize = 2;
/// Shortest run of 0xFF bytes a partial differential update leaves out of a rewritten
/// sector (see the module docs). An extra `0x0029`/`0x002C` pair costs 4 reports, the time
/// of 256 downloaded bytes; this threshold is well above that.
pub const SKIP_ERASED_MIN: u32 = 4096;
/// Pieces of a download after a skipped 0xFF run start and end on multiples of this (or at
/// a sector part's ends). That is a conservative choice, not a documented requirement:
/// TI's routine only ever starts at 0x20000.
const SKIP_ALIGN: u32 = 64;

/// Sector layout of a flash part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SectorMap {
    /// `count` sectors of `size` bytes.
    Uniform {
        /// Sector size.
        size: u32,
        /// Number of sectors.
        count: u32,
    },
    /// `boot_count` boot sectors of `boot_size`, then main sectors of `main_size` up to `total`.
    BootBlock {
        /// Boot sector size.
        boot_size: u32,
        /// Number of boot sectors.
        boot_count: u32,
        /// Main sector size.
        main_size: u32,
        /// Part size.
        total: u32,
    },
}

/// One row of TI's flash parameter table (`DLPC350_FlashDeviceParameters.txt`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlashPart {
    /// Manufacturer.
    pub vendor: &'static str,
    /// Part name.
    pub name: &'static str,
    /// Manufacturer ID (`0x0015`/0x0C).
    pub manufacturer_id: u16,
    /// Device ID, low 16 bits (`0x0015`/0x0D; TI masks to 16 bits).
    pub device_id: u16,
    /// "Alg/Type" column, sent with `0x002F`.
    pub flash_type: u8,
    /// Sectors.
    pub sectors: SectorMap,
}

/// The LightCrafter 4500 rows of TI's table. M29W128GL: 256 uniform 128 KiB sectors listed
/// (32 MiB: the EVM's two 16 MiB chips; the table's typo `0x204000` lies past entry 256).
/// S29GL032A: 8 × 8 KiB boot sectors, then 64 KiB sectors to 4 MiB (71 sectors).
pub const FLASH_PARTS: [FlashPart; 2] = [
    FlashPart {
        vendor: "STM/Micron",
        name: "M29W128GL",
        manufacturer_id: 0x0020,
        device_id: 0x227E,
        flash_type: 0,
        sectors: SectorMap::Uniform { size: 0x2_0000, count: 256 },
    },
    FlashPart {
        vendor: "Spansion",
        name: "S29GL032A",
        manufacturer_id: 0x0001,
        device_id: 0x227E,
        flash_type: 0,
        sectors: SectorMap::BootBlock {
            boot_size: 0x2000,
            boot_count: 8,
            main_size: 0x1_0000,
            total: 0x40_0000,
        },
    },
];

impl FlashPart {
    /// Looks a part up by its IDs (device ID compared on its low 16 bits, as TI does).
    pub fn lookup(manufacturer_id: u16, device_id: u64) -> Option<&'static FlashPart> {
        FLASH_PARTS.iter().find(|p| {
            p.manufacturer_id == manufacturer_id && p.device_id as u64 == device_id & 0xFFFF
        })
    }

    /// Part size in bytes.
    pub fn size(&self) -> u32 {
        match self.sectors {
            SectorMap::Uniform { size, count } => size * count,
            SectorMap::BootBlock { total, .. } => total,
        }
    }

    /// Number of sectors.
    pub fn sector_count(&self) -> u32 {
        match self.sectors {
            SectorMap::Uniform { count, .. } => count,
            SectorMap::BootBlock { boot_size, boot_count, main_size, total } => {
                let boot = boot_size * boot_count;
                boot_count + (total - boot.next_multiple_of(main_size)) / main_size
            }
        }
    }

    /// Start address of sector `i` (`i < sector_count`).
    pub fn sector_start(&self, i: u32) -> u32 {
        match self.sectors {
            SectorMap::Uniform { size, .. } => i * size,
            SectorMap::BootBlock { boot_size, boot_count, main_size, .. } => {
                if i < boot_count {
                    i * boot_size
                } else {
                    // TI's S29GL032A row: 0, 0x2000 … 0xE000, then 0x10000, 0x20000, …
                    (boot_size * boot_count).next_multiple_of(main_size)
                        + (i - boot_count) * main_size
                }
            }
        }
    }

    /// End (exclusive) of sector `i`.
    pub fn sector_end(&self, i: u32) -> u32 {
        if i + 1 < self.sector_count() { self.sector_start(i + 1) } else { self.size() }
    }

    /// Index of the sector holding `addr` (TI `GetSectorNum`: the last sector starting at or
    /// below `addr`).
    pub fn sector_of(&self, addr: u32) -> u32 {
        let n = self.sector_count();
        let mut lo = 0;
        let mut hi = n; // first sector starting above addr is in (lo, hi]
        while lo + 1 < hi {
            let mid = (lo + hi) / 2;
            if self.sector_start(mid) <= addr { lo = mid } else { hi = mid }
        }
        lo
    }
}

/// What to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FlashMode {
    /// Check sectors on the device first, rewrite only those that differ (TI's erase-all and
    /// single download when every sector differs).
    #[default]
    Differential,
    /// Erase and write every sector: TI's routine message for message (what a dry run uses,
    /// having no device checksums to compare).
    Full,
    /// Only compare the device's flash with the image (nothing erased or written).
    VerifyOnly,
}

/// Waits of the procedure (ms). See the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlashTiming {
    /// After the first `0x3001` (S2: 5000).
    pub after_enter_ms: u32,
    /// Between closing and re-opening the device (S2: 5000).
    pub reopen_ms: u32,
    /// After re-opening, before the second `0x3001` (S2: 5000).
    pub after_open_ms: u32,
    /// After reading the flash IDs (S2: 1000).
    pub after_ids_ms: u32,
    /// After `0x0030` exit, before closing (S2: 5000).
    pub after_exit_ms: u32,
    /// Between each busy poll (S2: 0, it polls back to back).
    pub poll_interval_ms: u32,
}

impl FlashTiming {
    /// TI's waits (real hardware).
    pub const fn ti() -> Self {
        FlashTiming {
            after_enter_ms: 5000,
            reopen_ms: 5000,
            after_open_ms: 5000,
            after_ids_ms: 1000,
            after_exit_ms: 5000,
            poll_interval_ms: 0,
        }
    }

    /// No waits (the emulator re-enumerates instantly).
    pub const fn none() -> Self {
        FlashTiming {
            after_enter_ms: 0,
            reopen_ms: 0,
            after_open_ms: 0,
            after_ids_ms: 0,
            after_exit_ms: 0,
            poll_interval_ms: 0,
        }
    }
}

/// Options of [`flash`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlashOptions {
    /// Differential, full or verify only.
    pub mode: FlashMode,
    /// Waits.
    pub timing: FlashTiming,
    /// Busy polls before giving up on one erase/checksum.
    pub max_polls: u32,
    /// Send `0x0030` exit and re-open at the end (false leaves the device in programming mode).
    pub exit: bool,
}

impl Default for FlashOptions {
    fn default() -> Self {
        FlashOptions {
            mode: FlashMode::Differential,
            timing: FlashTiming::ti(),
            max_polls: 1_000_000,
            exit: true,
        }
    }
}

/// Phases reported to a [`FlashProgress`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Comparing sector checksums with the device.
    Comparing,
    /// Erasing sectors.
    Erasing,
    /// Downloading bytes.
    Downloading,
    /// Final checksum.
    Verifying,
}

/// Progress callbacks (the host draws a bar; tests may record).
pub trait FlashProgress {
    /// A phase starts; `total` = bytes (downloading/comparing) or sectors (erasing).
    fn begin(&mut self, phase: Phase, total: u64) {
        let _ = (phase, total);
    }
    /// `n` more units of the current phase done.
    fn advance(&mut self, n: u64) {
        let _ = n;
    }
    /// A line of information (e.g. "device already in programming mode").
    fn note(&mut self, text: &str) {
        let _ = text;
    }
}

/// No progress output.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;
impl FlashProgress for NoProgress {}

/// Outcome of a flash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlashReport {
    /// The flash part found.
    pub part: &'static FlashPart,
    /// The first `0x3001` could not be sent, and the re-opened device answered in
    /// programming mode (an interrupted run resumed through the fallback probe). A device
    /// left in programming mode whose handle still works resumes through TI's own steps and
    /// reports `false`.
    pub resumed: bool,
    /// Sectors the image covers after the bootloader.
    pub sectors_total: u32,
    /// Sectors rewritten.
    pub sectors_written: u32,
    /// Sectors erased (a partial differential update skips differing sectors found already
    /// blank; when every sector differs, all are erased as TI does).
    pub sectors_erased: u32,
    /// Sectors whose content already matched.
    pub sectors_skipped: u32,
    /// Image bytes sent with `0x0025`.
    pub bytes_downloaded: u64,
    /// Bytes of rewritten sectors not sent because they are 0xFF and the flash there is
    /// erased (partial differential updates only; see [`SKIP_ERASED_MIN`]).
    pub bytes_skipped: u64,
    /// `0x0025` messages.
    pub download_messages: u64,
    /// Checksum computations requested.
    pub checksums: u32,
    /// Host checksum of [0x20000, end) (u32 byte sum).
    pub checksum: u32,
    /// Whether the device's final checksum matched.
    pub verified: bool,
}

/// Why a flash stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlashError<E> {
    /// The image is malformed (nothing was sent).
    #[error("image refused: {0}")]
    Image(#[from] ImageError),
    /// The image is not larger than the bootloader region: nothing to flash.
    #[error(
        "image refused: it is {len} bytes, not more than the 0x20000-byte bootloader region it must not overwrite"
    )]
    NothingToFlash {
        /// Image length.
        len: usize,
    },
    /// The image does not fit the flash part.
    #[error("image refused: {len} bytes do not fit the {part} flash ({size} bytes)")]
    TooLarge {
        /// Image length.
        len: usize,
        /// Part name.
        part: &'static str,
        /// Part size.
        size: u32,
    },
    /// The device's flash IDs are not in the parameter table.
    #[error(
        "flash IDs manufacturer 0x{manufacturer:04X} device 0x{device:X} are not a known LightCrafter 4500 part (M29W128GL 0x0020/0x227E, S29GL032A 0x0001/0x227E); nothing erased"
    )]
    UnknownFlash {
        /// Manufacturer ID.
        manufacturer: u16,
        /// Device ID.
        device: u64,
    },
    /// The sector holding 0x20000 starts below it: erasing it would erase the bootloader.
    #[error(
        "refusing: the {part} sector holding 0x20000 starts at 0x{start:X}, erasing it would erase the bootloader"
    )]
    BootloaderSector {
        /// Part name.
        part: &'static str,
        /// Sector start.
        start: u32,
    },
    /// A bootloader reply lacked a field.
    #[error("{what}: the bootloader reply is too short ({len} data bytes)")]
    ShortReply {
        /// Which read.
        what: &'static str,
        /// Data bytes received.
        len: usize,
    },
    /// The busy bit never cleared.
    #[error("{what}: flash still busy after {polls} status polls")]
    Busy {
        /// What was running.
        what: &'static str,
        /// Polls made.
        polls: u32,
    },
    /// The device's checksum differs from the host's.
    #[error(
        "checksum mismatch over 0x{start:X}..0x{end:X}: device 0x{device:08X}, image 0x{host:08X}; the device stays in programming mode (bootloader intact) — run the flash again"
    )]
    Checksum {
        /// Range start.
        start: u32,
        /// Range end.
        end: u32,
        /// Device sum.
        device: u32,
        /// Host sum.
        host: u32,
    },
    /// Verify-only found differences.
    #[error(
        "verify: {sectors} of {total} sectors differ from the image (first at 0x{first:X}); nothing was written, the device stays in programming mode"
    )]
    VerifyFailed {
        /// Sectors that differ.
        sectors: u32,
        /// Sectors checked.
        total: u32,
        /// First differing sector start.
        first: u32,
    },
    /// A message exchange failed (link lost…). The device may be left in programming mode
    /// with its bootloader intact; run the flash again to finish.
    #[error(
        "{0} — if this happened mid-flash the device is in programming mode with its bootloader intact: run the same flash command again to finish"
    )]
    Device(DeviceError<E>),
    /// A command could not be built (address outside the flash…).
    #[error("internal: {0}")]
    Protocol(fringe_protocol::Error),
}

impl<E> From<DeviceError<E>> for FlashError<E> {
    fn from(e: DeviceError<E>) -> Self {
        FlashError::Device(e)
    }
}

/// u32 byte sum (the bootloader's checksum).
pub fn byte_sum(bytes: &[u8]) -> u32 {
    bytes.iter().fold(0u32, |s, &b| s.wrapping_add(b as u32))
}

/// What [`check_image`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageCheck {
    /// Image length.
    pub len: usize,
    /// Splash images.
    pub splash_count: usize,
}

/// Checks an image before anything is sent: it parses, its flash table is consistent, and it
/// extends past the bootloader region.
pub fn check_image<E>(image: &[u8]) -> Result<ImageCheck, FlashError<E>> {
    if image.len() <= FLASH_START as usize {
        return Err(FlashError::NothingToFlash { len: image.len() });
    }
    let parsed = FlashImage::parse(image)?;
    parsed.check_table()?;
    Ok(ImageCheck { len: image.len(), splash_count: parsed.splash_count() })
}

struct Flasher<'d, 'p, T: Transport> {
    dev: &'d mut Device<T>,
    opts: FlashOptions,
    progress: &'p mut dyn FlashProgress,
    checksums: u32,
}

impl<T: Transport> Flasher<'_, '_, T> {
    /// S2 step 4: the flash IDs, the part they name and the sectors `first..=last` an image
    /// of `len` bytes covers; then waits out an operation an interrupted run left running.
    fn identify(
        &mut self,
        len: u32,
    ) -> Result<(&'static FlashPart, u32, u32), FlashError<T::Error>> {
        let man = self.dev.read(&BootloaderInfo(InfoSelector::ManufacturerId))?;
        let manufacturer = man
            .manufacturer_id()
            .ok_or(FlashError::ShortReply { what: "manufacturer ID", len: man.0.len() })?;
        let devr = self.dev.read(&BootloaderInfo(InfoSelector::DeviceId))?;
        let device = devr
            .device_id()
            .ok_or(FlashError::ShortReply { what: "device ID", len: devr.0.len() })?;
        let part = FlashPart::lookup(manufacturer, device)
            .ok_or(FlashError::UnknownFlash { manufacturer, device })?;
        if len > part.size() {
            return Err(FlashError::TooLarge {
                len: len as usize,
                part: part.name,
                size: part.size(),
            });
        }
        let first = part.sector_of(FLASH_START);
        if part.sector_start(first) != FLASH_START {
            return Err(FlashError::BootloaderSector {
                part: part.name,
                start: part.sector_start(first),
            });
        }
        let mut last = part.sector_of(len);
        if part.sector_start(last) == len {
            last -= 1;
        }
        wait(self.dev, self.opts.timing.after_ids_ms);
        // Not S2, and only after an interrupted run: an erase or checksum still running
        // (status bit 3 of the latest ID reply) would swallow the messages without ACK that
        // follow.
        if devr.busy() {
            self.progress.note("flash busy with an operation an interrupted run started: waiting");
            self.wait_ready("previous operation")?;
        }
        Ok((part, first, last))
    }

    /// Compares sector `s` (flash offsets `a..e`) with `image`: `None` when it holds the
    /// same bytes, else `(s, needs erase)`.
    fn compare_sector(
        &mut self,
        image: &[u8],
        s: u32,
        a: u32,
        e: u32,
        images: &[(u32, u32)],
    ) -> Result<Option<(u32, bool)>, FlashError<T::Error>> {
        let n = e - a;
        let whole = self.device_sum(a, n)?;
        if whole != byte_sum(&image[a as usize..e as usize]) {
            // A sum of 0xFF per byte means every byte is 0xFF (no byte exceeds it, no wrap
            // below 16 MiB): already erased, program without erasing.
            return Ok(Some((s, whole as u64 != 0xFF * n as u64)));
        }
        // Same sum: confirm with window sums (content that moved, or a pattern replaced by
        // one of the same sum).
        let mut from = a;
        for c in probe_cuts(a, e, s, images) {
            if self.device_sum(from, c - from)? != byte_sum(&image[from as usize..c as usize]) {
                return Ok(Some((s, true)));
            }
            from = c;
        }
        Ok(None)
    }

    /// S2 steps 6–8 for the `dirty` sectors `(sector, needs erase)`: erase, then address,
    /// size and download. Returns whether the last range set is the whole `[0x20000, end)`.
    fn write_sectors(
        &mut self,
        image: &[u8],
        part: &FlashPart,
        dirty: &mut [(u32, bool)],
        report: &mut FlashReport,
    ) -> Result<bool, FlashError<T::Error>> {
        let len = image.len() as u32;
        if dirty.len() as u32 == report.sectors_total {
            // Every sector differs (or Full): exactly TI's steps — erase every sector, even
            // one found blank, and one address/size/download run over the whole range.
            dirty.iter_mut().for_each(|d| d.1 = true);
        }
        // S2 step 6: erase.
        let erase: Vec<u32> = dirty.iter().filter(|d| d.1).map(|d| d.0).collect();
        self.progress.begin(Phase::Erasing, erase.len() as u64);
        for &s in &erase {
            self.erase(part, s)?;
            self.progress.advance(1);
        }
        report.sectors_erased = erase.len() as u32;
        let dirty: Vec<u32> = dirty.iter().map(|d| d.0).collect();
        report.sectors_written = dirty.len() as u32;
        // S2 steps 7–8: address, size, download. Every sector rewritten: one run over
        // [0x20000, end), as S2. Otherwise one run per group of adjacent sectors, without
        // their long 0xFF stretches.
        let partial = (dirty.len() as u32) < report.sectors_total;
        let mut runs: Vec<(u32, u32)> = Vec::new();
        for &s in &dirty {
            let (a, e) = (part.sector_start(s).max(FLASH_START), part.sector_end(s).min(len));
            let before = runs.len();
            if partial {
                data_pieces(image, a, e, &mut runs);
            } else {
                runs.push((a, e));
            }
            report.bytes_skipped +=
                (e - a) as u64 - runs[before..].iter().map(|r| (r.1 - r.0) as u64).sum::<u64>();
            // Join with the previous sector's last piece when they touch.
            if before > 0 && runs.len() > before && runs[before - 1].1 == runs[before].0 {
                runs[before - 1].1 = runs[before].1;
                runs.remove(before);
            }
        }
        let total: u64 = runs.iter().map(|r| (r.1 - r.0) as u64).sum();
        self.progress.begin(Phase::Downloading, total);
        let mut whole_range_set = false;
        for &(a, e) in &runs {
            self.set_address(a)?;
            self.set_size(e - a)?;
            self.download(&image[a as usize..e as usize], report)?;
            whole_range_set = (a, e) == (FLASH_START, len);
        }
        Ok(whole_range_set)
    }

    fn status(&mut self) -> Result<BootloaderReply, FlashError<T::Error>> {
        Ok(self.dev.read(&BootloaderInfo(InfoSelector::Checksum))?)
    }

    fn wait_ready(&mut self, what: &'static str) -> Result<BootloaderReply, FlashError<T::Error>> {
        let mut polls = 0;
        loop {
            let r = self.status()?;
            polls += 1;
            if !r.busy() {
                return Ok(r);
            }
            if polls >= self.opts.max_polls {
                return Err(FlashError::Busy { what, polls });
            }
            if self.opts.timing.poll_interval_ms > 0 {
                wait(self.dev, self.opts.timing.poll_interval_ms);
            }
        }
    }

    fn reconnect(&mut self, code: u16, name: &'static str) -> Result<(), FlashError<T::Error>> {
        self.dev
            .reconnect()
            .map_err(|source| FlashError::Device(DeviceError::Transport { code, name, source }))
    }

    /// S2 steps 1–2: `0x3001`, wait, close/re-open, wait. Returns true when the device was
    /// found already in programming mode by the fallback probe (see the module docs).
    fn enter(&mut self) -> Result<bool, FlashError<T::Error>> {
        let t = self.opts.timing;
        match self.dev.write(&EnterProgrammingMode) {
            Ok(()) => {}
            // The handle is stale (the link dropped, or the device re-enumerated since it was
            // opened): re-open, and ask whether the bootloader answers before entering.
            Err(DeviceError::Transport { .. }) => {
                self.reconnect(0x3001, "re-open after enter programming mode failed")?;
                match self.dev.read(&BootloaderInfo(InfoSelector::Checksum)) {
                    Ok(_) => {
                        self.progress.note("device already in programming mode: resuming");
                        return Ok(true);
                    }
                    Err(e @ DeviceError::Transport { .. }) => return Err(e.into()),
                    // NACK or silence: the application firmware, enter as usual.
                    Err(_) => self.dev.write(&EnterProgrammingMode)?,
                }
            }
            Err(e) => return Err(e.into()),
        }
        wait(self.dev, t.after_enter_ms);
        wait(self.dev, t.reopen_ms);
        self.reconnect(0x3001, "reconnect after entering programming mode")?;
        wait(self.dev, t.after_open_ms);
        Ok(false)
    }

    fn set_address(&mut self, addr: u32) -> Result<(), FlashError<T::Error>> {
        // Invariant: nothing below 0x20000 is ever addressed.
        if addr < FLASH_START {
            return Err(FlashError::BootloaderSector { part: "flash", start: addr });
        }
        let cmd = SetFlashAddress::new(addr).map_err(FlashError::Protocol)?;
        Ok(self.dev.write(&cmd)?)
    }

    fn set_size(&mut self, size: u32) -> Result<(), FlashError<T::Error>> {
        let cmd = SetDownloadSize::new(size).map_err(FlashError::Protocol)?;
        Ok(self.dev.write(&cmd)?)
    }

    /// Checksum of [addr, addr + len) computed by the device.
    fn device_sum(&mut self, addr: u32, len: u32) -> Result<u32, FlashError<T::Error>> {
        self.set_address(addr)?;
        self.set_size(len)?;
        self.compute_and_read()
    }

    /// Self-test of range checksums before a differential flash relies on them (TI's
    /// routine only ever asks for the checksum of the whole image, never of a chosen range).
    /// The model every honest device follows, whatever its flash holds: the sums of the two
    /// halves of the first sector after the bootloader add up to the sum of the whole
    /// sector, and a one-byte range sums to at most 0xFF. A device that ignores the start or
    /// the length fails it. The bootloader region itself is never addressed (see
    /// [`Flasher::set_address`]), so it is not used as the known range.
    fn range_sums_work(&mut self, sector_end: u32) -> Result<bool, FlashError<T::Error>> {
        let (a, e) = (FLASH_START, sector_end);
        if e - a < 2 {
            return Ok(true); // Nothing to halve; the comparison is one byte anyway.
        }
        let mid = a + (e - a) / 2;
        let whole = self.device_sum(a, e - a)?;
        let first = self.device_sum(a, mid - a)?;
        let second = self.device_sum(mid, e - mid)?;
        let one = self.device_sum(a, 1)?;
        Ok(first.wrapping_add(second) == whole && one <= 0xFF && first != whole)
    }

    fn compute_and_read(&mut self) -> Result<u32, FlashError<T::Error>> {
        self.dev.write(&ComputeChecksum)?;
        self.checksums += 1;
        self.wait_ready("checksum")?;
        let r = self.status()?;
        r.checksum().ok_or(FlashError::ShortReply { what: "checksum read", len: r.0.len() })
    }

    fn erase(&mut self, part: &FlashPart, sector: u32) -> Result<(), FlashError<T::Error>> {
        let start = part.sector_start(sector);
        self.set_address(start)?;
        match self.dev.write(&SectorErase) {
            // Still busy from an erase/checksum an interrupted run started: wait, retry once.
            Err(e) if e.is_nack() => {
                self.wait_ready("previous operation")?;
                self.dev.write(&SectorErase)?;
            }
            r => r?,
        }
        self.wait_ready("sector erase")?;
        Ok(())
    }

    fn download(
        &mut self,
        bytes: &[u8],
        report: &mut FlashReport,
    ) -> Result<(), FlashError<T::Error>> {
        for chunk in bytes.chunks(CHUNK) {
            let cmd = DownloadData::new(chunk).map_err(FlashError::Protocol)?;
            self.dev.write(&cmd)?;
            report.bytes_downloaded += chunk.len() as u64;
            report.download_messages += 1;
            self.progress.advance(chunk.len() as u64);
        }
        Ok(())
    }
}

/// Window boundaries for checking the sector part `[a, e)` of sector `sector` once its whole
/// sum agrees: the windows are `[a, c0)`, `[c0, c1)`, … `[cn, e)`. The sum of the last window
/// follows from the whole sum, so it is not asked for.
///
/// * [`GENERIC_CUTS`] cuts at irregular fractions of the part (0.382…, 0.7236…), offset by a
///   sector-dependent odd number. They are not multiples of a line or a pixel, so periodic
///   content shifted in place changes a window sum.
/// * Two cuts inside each of the new image's splash images (`images`: file offset ranges)
///   that overlap the part, at odd offsets from the image start (0.2763… and 0.618… of the
///   overlap). Pixel lines start at even offsets, so each cut splits a line, and a replaced
///   pattern changes the sums of the partial lines even when it keeps the image's total.
pub fn probe_cuts(a: u32, e: u32, sector: u32, images: &[(u32, u32)]) -> Vec<u32> {
    let len = e.saturating_sub(a);
    let c0 = ((len as u64 * 382) / 1000) as u32 + (sector * 2 + 1) % 97;
    let c1 = ((len as u64 * 7236) / 10000) as u32 + (sector * 6 + 5) % 89;
    let mut cuts = vec![a.saturating_add(c0), a.saturating_add(c1)];
    for &(s, t) in images {
        let (s, t) = (s.max(a), t.min(e));
        if t < s + 3 {
            continue;
        }
        let n = (t - s) as u64;
        for frac in [2763, 6180] {
            cuts.push(s + ((n * frac / 10_000) as u32 | 1).min(t - s - 1));
        }
    }
    cuts.retain(|&c| c > a && c < e);
    cuts.sort_unstable();
    cuts.dedup();
    cuts
}

/// Appends to `out` the pieces of `image[a..e]` (one sector part) left once its 0xFF runs of at
/// least [`SKIP_ERASED_MIN`] bytes are taken out. Piece boundaries inside the part are
/// multiples of [`SKIP_ALIGN`], and only whole 0xFF bytes are skipped.
fn data_pieces(image: &[u8], a: u32, e: u32, out: &mut Vec<(u32, u32)>) {
    let mut piece = a; // start of the piece being collected
    let mut i = a;
    while i < e {
        if image[i as usize] != 0xFF {
            i += 1;
            continue;
        }
        let run = i;
        while i < e && image[i as usize] == 0xFF {
            i += 1;
        }
        // Shrink the run to aligned bounds (the part's own ends need no alignment).
        let from = if run == a { a } else { run.next_multiple_of(SKIP_ALIGN) };
        let to = if i == e { e } else { i / SKIP_ALIGN * SKIP_ALIGN };
        if to > from && to - from >= SKIP_ERASED_MIN {
            if from > piece {
                out.push((piece, from));
            }
            piece = to;
        }
    }
    if e > piece {
        out.push((piece, e));
    }
}

/// Waits `ms` through the transport (nothing recorded for 0).
fn wait<T: Transport>(dev: &mut Device<T>, ms: u32) {
    if ms > 0 {
        dev.delay_ms(ms);
    }
}

/// Flashes `image` (a whole flash image, file offset 0 = 0xF9000000) through `dev`.
pub fn flash<T: Transport>(
    dev: &mut Device<T>,
    image: &[u8],
    opts: &FlashOptions,
    progress: &mut dyn FlashProgress,
) -> Result<FlashReport, FlashError<T::Error>> {
    check_image::<T::Error>(image)?;
    // The new image's splash images (file offset ranges): the comparison cuts inside them.
    let images: Vec<(u32, u32)> = match opts.mode {
        FlashMode::Full => Vec::new(),
        _ => FlashImage::parse(image)?
            .blobs()
            .map(|b| (b.offset, b.offset + b.bytes.len() as u32))
            .collect(),
    };
    let len = image.len() as u32;
    let t = opts.timing;
    let mut f = Flasher { dev, opts: *opts, progress, checksums: 0 };

    // S2 steps 1–3 (the fallback probe only when the first 0x3001 cannot be sent).
    let resumed = f.enter()?;
    f.dev.write(&EnterProgrammingMode)?;

    let (part, first, last) = f.identify(len)?;

    let host_sum = byte_sum(&image[FLASH_START as usize..]);
    let mut report = FlashReport {
        part,
        resumed,
        sectors_total: last - first + 1,
        sectors_written: 0,
        sectors_erased: 0,
        sectors_skipped: 0,
        bytes_downloaded: 0,
        bytes_skipped: 0,
        download_messages: 0,
        checksums: 0,
        checksum: host_sum,
        verified: false,
    };

    // S2 step 5: flash type.
    if opts.mode != FlashMode::VerifyOnly {
        f.dev.write(&SetFlashType(part.flash_type))?;
    }

    // Which sectors to write.
    let sector_part = |s: u32| -> (u32, u32) {
        let a = part.sector_start(s).max(FLASH_START);
        (a, part.sector_end(s).min(len))
    };
    // (sector, needs erase)
    let mut dirty: Vec<(u32, bool)> = Vec::new();
    // The last 0x0029/0x002C pair sent is [0x20000, end) (the state S2's step 9 relies on).
    let mut whole_range_set = false;
    let mut mode = opts.mode;
    if mode == FlashMode::Differential && !f.range_sums_work(sector_part(first).1)? {
        f.progress.note(
            "differential flash: the device's range checksums do not follow the model (two halves of a sector must add up to the whole): flashing every sector instead",
        );
        mode = FlashMode::Full;
    }
    match mode {
        FlashMode::Full => dirty.extend((first..=last).map(|s| (s, true))),
        FlashMode::Differential | FlashMode::VerifyOnly => {
            f.progress.begin(Phase::Comparing, (len - FLASH_START) as u64);
            for s in first..=last {
                let (a, e) = sector_part(s);
                dirty.extend(f.compare_sector(image, s, a, e, &images)?);
                f.progress.advance((e - a) as u64);
            }
        }
    }
    report.sectors_skipped = report.sectors_total - dirty.len() as u32;

    if opts.mode == FlashMode::VerifyOnly {
        report.checksums = f.checksums;
        if let Some(&(s, _)) = dirty.first() {
            return Err(FlashError::VerifyFailed {
                sectors: dirty.len() as u32,
                total: report.sectors_total,
                first: part.sector_start(s),
            });
        }
    } else {
        whole_range_set = f.write_sectors(image, part, &mut dirty, &mut report)?;
    }

    // S2 step 9: checksum of the whole range. After a single run over the whole range (Full,
    // or every sector rewritten) address/size are still those of step 7: exactly S2, no new
    // 0x0029/0x002C. Otherwise set them again.
    f.progress.begin(Phase::Verifying, 1);
    let device_sum = if whole_range_set {
        f.compute_and_read()?
    } else {
        f.device_sum(FLASH_START, len - FLASH_START)?
    };
    f.progress.advance(1);
    report.checksums = f.checksums;
    if device_sum != host_sum {
        return Err(FlashError::Checksum {
            start: FLASH_START,
            end: len,
            device: device_sum,
            host: host_sum,
        });
    }
    report.verified = true;

    // S2 step 10: exit, boot the new firmware.
    if opts.exit {
        f.dev.write(&ExitProgrammingMode)?;
        wait(f.dev, t.after_exit_ms);
        wait(f.dev, t.reopen_ms);
        f.reconnect(0x0030, "reconnect after leaving programming mode")?;
    }
    Ok(report)
}

impl fmt::Display for FlashReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {}: {} sectors, {} written ({} erased), {} unchanged; {} bytes downloaded in {} messages",
            self.part.vendor,
            self.part.name,
            self.sectors_total,
            self.sectors_written,
            self.sectors_erased,
            self.sectors_skipped,
            self.bytes_downloaded,
            self.download_messages,
        )?;
        if self.bytes_skipped > 0 {
            write!(f, " ({} bytes already erased not sent)", self.bytes_skipped)?;
        }
        write!(
            f,
            "; checksum 0x{:08X} {}",
            self.checksum,
            if self.verified { "verified" } else { "NOT verified" }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sector addresses restated from TI's `DLPC350_FlashDeviceParameters.txt` rows.
    #[test]
    fn sector_maps_match_ti_table() {
        let m29 = FlashPart::lookup(0x0020, 0x227E).unwrap();
        assert_eq!(m29.name, "M29W128GL");
        assert_eq!((m29.sector_count(), m29.size()), (256, 0x200_0000));
        assert_eq!(m29.sector_start(1), 0x20000);
        assert_eq!(m29.sector_start(255), 0x1FE_0000);
        assert_eq!(m29.sector_of(0x20000), 1);
        assert_eq!(m29.sector_of(0x3FFFF), 1);
        let s29 = FlashPart::lookup(0x0001, 0xFFFF_0000_227E).unwrap();
        assert_eq!(s29.name, "S29GL032A");
        assert_eq!(s29.sector_count(), 71);
        let starts: Vec<u32> = (0..12).map(|i| s29.sector_start(i)).collect();
        assert_eq!(
            starts,
            [
                0, 0x2000, 0x4000, 0x6000, 0x8000, 0xA000, 0xC000, 0xE000, 0x10000, 0x20000,
                0x30000, 0x40000
            ]
        );
        assert_eq!(s29.sector_start(70), 0x3F_0000);
        assert_eq!(s29.sector_end(70), 0x40_0000);
        assert_eq!(s29.sector_of(0x20000), 9);
        assert_eq!(s29.sector_of(0xF000), 7);
        assert!(FlashPart::lookup(0x0020, 0x2249).is_none());
    }

    /// Pieces of a sector part: every non-0xFF byte covered, only 0xFF runs of at least
    /// `SKIP_ERASED_MIN` skipped, inner boundaries aligned.
    #[test]
    fn data_pieces_skip_only_long_erased_runs() {
        let min = SKIP_ERASED_MIN as usize;
        let a = 0x4_0000u32;
        let len = 0x2_0000usize;
        let mut img = vec![0u8; a as usize + len];
        let pieces = |img: &[u8], e: u32| {
            let mut v = Vec::new();
            data_pieces(img, a, e, &mut v);
            v
        };
        let e = a + len as u32;
        assert_eq!(pieces(&img, e), [(a, e)]);
        // A run one byte short of the threshold is sent.
        img[a as usize + 1000..a as usize + 1000 + min - 1].fill(0xFF);
        assert_eq!(pieces(&img, e), [(a, e)]);
        // Trailing padding (a sector-aware layout's gap), leading padding, one in the middle.
        img[a as usize + 1000..a as usize + 1000 + min - 1].fill(0);
        img[a as usize + 70_001..].fill(0xFF);
        img[a as usize..a as usize + 5000].fill(0xFF);
        img[a as usize + 20_003..a as usize + 40_010].fill(0xFF);
        let v = pieces(&img, e);
        assert_eq!(v, [(a + 4992, a + 20_032), (a + 40_000, a + 70_016)]);
        // Every skipped byte is 0xFF, every piece boundary inside the part aligned.
        let mut covered = vec![false; len];
        for &(s, t) in &v {
            covered[(s - a) as usize..(t - a) as usize].fill(true);
            for x in [s, t] {
                assert!(x == a || x == e || x % SKIP_ALIGN == 0, "0x{x:X}");
            }
        }
        assert!((0..len).all(|i| covered[i] || img[a as usize + i] == 0xFF));
        // An odd part end (the file end) needs no alignment; an all-0xFF part sends nothing.
        assert_eq!(pieces(&img, a + 30_001), [(a + 4992, a + 20_032)]);
        img[a as usize..].fill(0xFF);
        assert!(pieces(&img, e).is_empty());
    }

    /// Cuts lie strictly inside the part, two in every image it holds, at odd offsets from
    /// the image start (never on a pixel-line start).
    #[test]
    fn probe_cuts_split_every_image() {
        let (a, e) = (0x16_0000u32, 0x16_ABA0u32);
        let imgs: Vec<(u32, u32)> =
            (0..4).map(|i| (a + 44 + i * 10_976, a + 44 + (i + 1) * 10_976)).collect();
        let cuts = probe_cuts(a, e, 11, &imgs);
        assert!(cuts.windows(2).all(|w| w[0] < w[1]) && cuts.iter().all(|&c| a < c && c < e));
        for &(s, t) in &imgs {
            let inside: Vec<u32> = cuts.iter().copied().filter(|&c| s < c && c < t).collect();
            assert!(inside.len() >= 2, "image at 0x{s:X}: {inside:?}");
            assert!(inside.iter().any(|&c| (c - s) % 2 == 1));
        }
        // An image reaching into the part from the previous sector is cut where it overlaps.
        let cuts = probe_cuts(a, e, 11, &[(a - 5000, a + 3000)]);
        assert_eq!(cuts.iter().filter(|&&c| c < a + 3000).count(), 2);
        // No images: the generic cuts only; a tiny part: none outside it.
        assert_eq!(probe_cuts(a, e, 11, &[]).len(), GENERIC_CUTS);
        assert!(probe_cuts(a, a + 1, 11, &[(a, a + 1)]).is_empty());
    }

    #[test]
    fn byte_sum_wraps_like_the_bootloader() {
        assert_eq!(byte_sum(&[0xFF; 3]), 765);
        assert_eq!(byte_sum(&[]), 0);
    }
}
