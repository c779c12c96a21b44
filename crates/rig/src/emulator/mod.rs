//! A DLPC350 model implementing [`Transport`]: application firmware state, validation,
//! programming mode with a NOR flash array, a virtual USB link clock and fault injection.
//!
//! # Behaviour
//! * Reassembles OUT reports into messages, decodes them with [`Message`]; unknown commands,
//!   malformed or out-of-range payloads, and commands not allowed in the current state are
//!   NACKed (reply flags bit 5; a reply is only sent when the message asked for one).
//!   Each refusal is a typed [`Nack`] (the command, the offending value and the limit), kept
//!   in [`Emulator::nacks`]; the handlers live in one module per command family, mirroring
//!   `fringe_protocol::command`.
//! * Writes request an ACK with flags bit 6; the ACK is `flags seq 00 00`. Reads answer
//!   `flags seq len data…` from the stored state (multi-report when longer than 60 bytes).
//! * Ordering rules enforced (S1 comments): while the sequencer runs or is paused, writes of
//!   pattern source, trigger mode, exposure, LUT config, mailbox, var-exp LUT, trigger in/out
//!   and invert are NACKed; in standby only power control, reset and reads are accepted.
//!   Start is NACKed unless in pattern mode and validated (no error bit) since the last
//!   configuration change.
//! * Validate: status reads report bit 7 (running) for [`VALIDATION_POLLS`] polls, then the
//!   bits of [`validate::validate`].
//! * Programming mode: `0x3001` → the device re-enumerates (every transport call fails with
//!   [`TransportError::Disconnected`] until [`Transport::reconnect`]); then only bootloader
//!   commands. Flash IDs 0x0020 / 0x227E (M29W128GL), uniform 128 KiB sectors, 32 MiB.
//!   `0x0030`/0x02 reboots into application mode (re-enumerates again).
//!
//! # Link and timing model (for throughput figures)
//! A virtual clock advances **1 ms per 64-byte report in either direction** (USB full-speed
//! interrupt endpoint: one report per 1 ms frame). A read that finds no reply waits its whole
//! timeout. [`Transport::delay_ms`] advances the clock. Busy times, seen by polling bit 3 of a
//! `0x0015` reply: **sector erase 1000 ms per 128 KiB sector** (M29W128GL block erase is
//! specified at about 0.8 s typical; we round up to 1 s, which keeps erase visible in the
//! totals); **checksum 1 ms per 16 KiB summed** (16 MB/s, a NOR
//! read rate of the order of the 90 ns random-access time of the part for 2-byte words).
//! Download data costs only its reports (the bootloader programs while the next report is on
//! the wire; TI's updater sends downloads back to back without polling).
//!
//! # Checksum region
//! `0x0026` sums the bytes of **[address, address + size)** where address is the last
//! `0x0029` value and size the last `0x002C` value — not the auto-incremented download
//! pointer — so a host may checksum any region (e.g. one sector) without downloading.

mod commands;
pub mod flash;
pub mod loads;
pub mod nack;
pub mod state;
pub mod validate;

use std::collections::VecDeque;

use fringe_protocol::prelude::*;
use fringe_protocol::{MessageAssembler, REPORT_LEN};

use crate::error::TransportError;
use flash::{BOOTLOADER_SIZE, Flash};
pub use nack::Nack;
use state::AppState;

/// Status reads that report "validation running" after a validate write.
pub const VALIDATION_POLLS: u8 = 2;
/// Modelled sector erase time (ms per 128 KiB sector).
pub const ERASE_MS: u64 = 1000;
/// Modelled checksum speed: bytes summed per ms.
pub const CHECKSUM_BYTES_PER_MS: u64 = 16 * 1024;

/// Application firmware or bootloader.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Normal firmware.
    Application,
    /// Programming mode.
    Bootloader,
}

/// One write or erase of the bootloader region (offsets < 128 KiB) by the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BootloaderTouch {
    /// `"erase"` or `"program"`.
    pub kind: &'static str,
    /// Flash offset.
    pub offset: usize,
    /// Bytes concerned.
    pub len: usize,
    /// Virtual time (ms).
    pub at_ms: u64,
}

#[derive(Debug, Clone, Default)]
struct Bootloader {
    flash_type: Option<u8>,
    address: usize,
    pointer: usize,
    size: usize,
    remaining: usize,
    busy_until: u64,
    checksum: u32,
    pending_checksum: Option<u32>,
}

/// The emulated DLPC350. See the module docs for the model.
#[derive(Debug, Clone)]
pub struct Emulator {
    mode: Mode,
    app: AppState,
    flash: Flash,
    image_override: Option<u32>,
    bl: Bootloader,
    rx: MessageAssembler,
    tx: VecDeque<[u8; REPORT_LEN]>,
    clock_ms: u64,
    reports: u64,
    cut_at: Option<u64>,
    link_cut: bool,
    off_bus: bool,
    nacks: Vec<Nack>,
    touches: Vec<BootloaderTouch>,
    messages: u64,
    reboots: u32,
}

impl Default for Emulator {
    fn default() -> Self {
        Self::new()
    }
}

/// Bytes the emulator puts in the bootloader region at creation (so that a host overwriting
/// it is detectable): a recognisable pattern, then 0xFF.
fn bootloader_code() -> Vec<u8> {
    (0..0x6B4C).map(|i| (i as u32).wrapping_mul(2_654_435_761).to_le_bytes()[3]).collect()
}

impl Emulator {
    /// A device in application mode, power-on defaults, erased flash except a modelled
    /// bootloader in the first 128 KiB; no firmware image, so 0 images in flash (see
    /// [`Emulator::with_images`] and [`Emulator::with_flash_image`]).
    pub fn new() -> Self {
        let mut flash = Flash::erased();
        flash.program(0, &bootloader_code());
        Emulator {
            mode: Mode::Application,
            app: AppState::power_on(),
            flash,
            image_override: None,
            bl: Bootloader::default(),
            rx: MessageAssembler::new(),
            tx: VecDeque::new(),
            clock_ms: 0,
            reports: 0,
            cut_at: None,
            link_cut: false,
            off_bus: false,
            nacks: Vec::new(),
            touches: Vec::new(),
            messages: 0,
            reboots: 0,
        }
    }

    /// Reports `n` images in flash regardless of the flash contents (for tests that need
    /// flash images but no firmware file).
    pub fn with_images(mut self, n: u32) -> Self {
        self.image_override = Some(n);
        self
    }

    /// Preloads a flat firmware image (file offset = flash offset, PROTOCOL.md §4.1), as if
    /// programmed by a correct flasher: its bytes beyond 128 KiB replace the flash contents
    /// and the bootloader region keeps the modelled bootloader unless the image carries one.
    pub fn with_flash_image(mut self, image: &[u8]) -> Self {
        let keep = self.flash.to_vec(0, BOOTLOADER_SIZE);
        self.flash.load_image(image);
        if image.len() < BOOTLOADER_SIZE || image[..BOOTLOADER_SIZE].iter().all(|&b| b == 0xFF) {
            self.flash.erase_sector(0);
            self.flash.program(0, &keep);
        }
        self
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Application state (valid in application mode; kept across programming mode until reboot).
    pub fn state(&self) -> &AppState {
        &self.app
    }

    /// Read access to the flash array.
    pub fn flash(&self) -> &Flash {
        &self.flash
    }

    /// Modelled load time (µs) of flash image `index`, what `0x1A3A` reports for it
    /// ([`loads`]).
    pub fn image_load_us(&self, index: u32) -> u32 {
        loads::image_load_us(&self.flash, index)
    }

    /// Number of images the firmware reports (`0x1A42`): the override, else the splash block
    /// count of the image in flash, else 0.
    pub fn images_in_flash(&self) -> u32 {
        self.image_override.or_else(|| self.flash.splash_image_count()).unwrap_or(0)
    }

    /// Virtual time in ms.
    pub fn clock(&self) -> u64 {
        self.clock_ms
    }

    /// Same as [`Emulator::clock`].
    pub fn elapsed_ms(&self) -> u64 {
        self.clock_ms
    }

    /// Reports moved so far (both directions).
    pub fn reports(&self) -> u64 {
        self.reports
    }

    /// Complete messages received so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Number of reboots (programming-mode enter/exit, software reset).
    pub fn reboots(&self) -> u32 {
        self.reboots
    }

    /// Every NACK so far, in order, with its typed reason; also the download overruns the
    /// device accepted ([`Nack::DownloadOverrun`]).
    pub fn nacks(&self) -> &[Nack] {
        &self.nacks
    }

    /// Every erase or program of the bootloader region (should stay empty).
    pub fn bootloader_touches(&self) -> &[BootloaderTouch] {
        &self.touches
    }

    /// True when the bootloader region still holds the modelled bootloader.
    pub fn bootloader_intact(&self) -> bool {
        let code = bootloader_code();
        let now = self.flash.to_vec(0, BOOTLOADER_SIZE);
        now[..code.len()] == code[..] && now[code.len()..].iter().all(|&b| b == 0xFF)
    }

    /// Fault injection: after `n` more reports (either direction) the link drops; every
    /// transport call then fails with [`TransportError::Disconnected`] until `reconnect()`.
    /// Device state (flash, mode, partial downloads) persists.
    pub fn cut_link_after(&mut self, n: u64) {
        self.cut_at = Some(self.reports + n);
    }

    /// True while the link is cut or the device is off the bus (re-enumerating).
    pub fn is_disconnected(&self) -> bool {
        self.link_cut || self.off_bus
    }

    /// Flash busy (erase or checksum running) at the current virtual time.
    pub fn busy(&self) -> bool {
        self.clock_ms < self.bl.busy_until
    }

    fn link_check(&self) -> Result<(), TransportError> {
        if self.link_cut {
            Err(TransportError::Disconnected("link cut (emulator fault injection)".into()))
        } else if self.off_bus {
            Err(TransportError::Disconnected(
                "device re-enumerating (emulator): reconnect() to re-open".into(),
            ))
        } else {
            Ok(())
        }
    }

    fn tick(&mut self) -> Result<(), TransportError> {
        self.link_check()?;
        if let Some(at) = self.cut_at
            && self.reports >= at
        {
            self.cut_at = None;
            self.link_cut = true;
            self.rx.reset();
            self.tx.clear();
            return self.link_check();
        }
        self.reports += 1;
        self.clock_ms += 1;
        Ok(())
    }

    fn reboot(&mut self, mode: Mode) {
        self.mode = mode;
        if mode == Mode::Application {
            self.app = AppState::power_on();
        }
        self.bl = Bootloader::default();
        self.off_bus = true;
        self.rx.reset();
        self.tx.clear();
        self.reboots += 1;
    }

    fn queue_reply(&mut self, flags: u8, seq: u8, data: &[u8]) {
        if let Ok(reply) = Reply::new(Flags(flags), seq, data) {
            for i in 0..reply.report_count() {
                if let Some(r) = reply.report(i) {
                    self.tx.push_back(r);
                }
            }
        }
    }

    fn on_frame(&mut self, frame: &Frame) {
        self.messages += 1;
        let flags = frame.flags();
        let result = Message::from_frame(frame)
            .map_err(|error| Nack::Undecodable { code: frame.code(), error })
            .and_then(|msg| commands::handle(self, &msg));
        let answer = flags.is_read() || flags.wants_reply();
        match result {
            Ok(accepted) => {
                self.nacks.extend(accepted.dropped);
                if answer {
                    let mut buf = [0u8; fringe_protocol::frame::MAX_REPLY_DATA_LEN];
                    let n = accepted.data.map(|d| d.encode(&mut buf).unwrap_or(0)).unwrap_or(0);
                    self.queue_reply(flags.0, frame.seq(), &buf[..n]);
                }
            }
            Err(nack) => {
                self.nacks.push(nack);
                if answer {
                    self.queue_reply(flags.0 | Flags::NACK, frame.seq(), &[]);
                }
            }
        }
    }
}

impl Transport for Emulator {
    type Error = TransportError;

    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        self.tick()?;
        match self.rx.push(report) {
            Ok(Some(frame)) => self.on_frame(&frame),
            Ok(None) => {}
            Err(e) => {
                let flags = Flags(report[0]);
                self.nacks.push(Nack::MalformedFrame { error: e });
                if flags.is_read() || flags.wants_reply() {
                    self.queue_reply(flags.0 | Flags::NACK, report[1], &[]);
                }
            }
        }
        Ok(())
    }

    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        self.link_check()?;
        if self.tx.is_empty() {
            self.clock_ms += timeout_ms as u64;
            return Ok(false);
        }
        self.tick()?;
        match self.tx.pop_front() {
            Some(r) => {
                *report = r;
                Ok(true)
            }
            None => Ok(false),
        }
    }

    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.link_cut = false;
        self.off_bus = false;
        self.rx.reset();
        self.tx.clear();
        Ok(())
    }

    fn delay_ms(&mut self, ms: u32) {
        self.clock_ms += ms as u64;
    }
}

#[cfg(test)]
mod tests;
