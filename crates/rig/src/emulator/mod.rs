//! A DLPC350 model implementing [`Transport`]: application firmware state, validation,
//! programming mode with a NOR flash array, a virtual USB link clock and fault injection.
//!
//! # Behaviour
//! * Reassembles OUT reports into messages, decodes them with [`Message`]; unknown commands,
//!   malformed or out-of-range payloads, and commands not allowed in the current state are
//!   NACKed (reply flags bit 5; a reply is only sent when the message asked for one).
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
//! specified at about 0.8 s typical; we round up to 1 s, the order the brief suggests and that
//! keeps erase visible in the totals); **checksum 1 ms per 16 KiB summed** (16 MB/s, a NOR
//! read rate of the order of the 90 ns random-access time of the part for 2-byte words).
//! Download data costs only its reports (the bootloader programs while the next report is on
//! the wire; TI's updater sends downloads back to back without polling).
//!
//! # Checksum region
//! `0x0026` sums the bytes of **[address, address + size)** where address is the last
//! `0x0029` value and size the last `0x002C` value — not the auto-incremented download
//! pointer — so a host may checksum any region (e.g. one sector) without downloading.

pub mod flash;
pub mod loads;
pub mod state;
pub mod validate;

use std::collections::VecDeque;

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;
use fringe_protocol::{MessageAssembler, REPORT_LEN};

use crate::error::TransportError;
use flash::{BOOTLOADER_SIZE, DEVICE_ID, FLASH_SIZE, Flash, MANUFACTURER_ID, SECTOR_SIZE};
use fringe_firmware::sequence::loads::load_us_to_ticks;
use state::{AppState, Mailbox, Sequencer};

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

/// A NACK the emulator sent (or would have sent for a message without reply request).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Nack {
    /// Command code (0 when the frame itself was malformed).
    pub code: u16,
    /// Why.
    pub reason: String,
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

    /// Every NACK so far.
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

    fn nack<T>(&mut self, code: u16, reason: impl Into<String>) -> Result<T, ()> {
        self.nacks.push(Nack { code, reason: reason.into() });
        Err(())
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
        let result = match Message::from_frame(frame) {
            Ok(msg) => self.handle(&msg),
            Err(e) => self.nack(frame.code(), e.to_string()),
        };
        let answer = flags.is_read() || flags.wants_reply();
        match result {
            Ok(data) if answer => {
                let mut buf = [0u8; fringe_protocol::frame::MAX_REPLY_DATA_LEN];
                let n = data.map(|d| d.encode(&mut buf).unwrap_or(0)).unwrap_or(0);
                self.queue_reply(flags.0, frame.seq(), &buf[..n]);
            }
            Err(()) if answer => self.queue_reply(flags.0 | Flags::NACK, frame.seq(), &[]),
            _ => {}
        }
    }

    /// Executes one message; `Ok(Some)` = read reply data, `Ok(None)` = ACK, `Err` = NACK.
    fn handle(&mut self, msg: &Message) -> Result<Option<ReplyData>, ()> {
        let code = msg.code();
        let is_bl = code < 0x0100 || code == 0x3001;
        match self.mode {
            Mode::Bootloader if !is_bl => {
                return self.nack(code, "application command in programming mode");
            }
            Mode::Application if is_bl && code != 0x3001 => {
                return self.nack(code, "bootloader command in application mode");
            }
            Mode::Bootloader => return self.handle_bootloader(msg),
            Mode::Application => {}
        }
        self.handle_app(msg)
    }

    fn handle_bootloader(&mut self, msg: &Message) -> Result<Option<ReplyData>, ()> {
        let code = msg.code();
        let busy = self.busy();
        if !busy && let Some(sum) = self.bl.pending_checksum.take() {
            self.bl.checksum = sum;
        }
        let bl = &mut self.bl;
        match msg {
            Message::EnterProgrammingMode(_) => Ok(None),
            Message::BootloaderInfo(BootloaderInfo(sel)) => {
                let mut d = [0u8; 16];
                d[0] = if busy { BootloaderReply::BUSY } else { 0 };
                match sel {
                    InfoSelector::Checksum => d[6..10].copy_from_slice(&bl.checksum.to_le_bytes()),
                    InfoSelector::ManufacturerId => {
                        d[6..8].copy_from_slice(&MANUFACTURER_ID.to_le_bytes())
                    }
                    InfoSelector::DeviceId => d[6..8].copy_from_slice(&DEVICE_ID.to_le_bytes()),
                }
                let reply = BootloaderReply(heapless::Vec::from_slice(&d).unwrap_or_default());
                Ok(Some(ReplyData::BootloaderInfo(reply)))
            }
            Message::GetBootloaderStatus(_) => {
                self.nack(code, "bootloader status readback does not work (use 0x0015)")
            }
            Message::SetFlashType(SetFlashType(t)) => {
                if *t != 0 {
                    return self.nack(code, format!("flash type {t} is not the M29W128GL's (0)"));
                }
                bl.flash_type = Some(*t);
                Ok(None)
            }
            Message::SetFlashAddress(a) => {
                bl.address = a.address() as usize;
                bl.pointer = bl.address;
                Ok(None)
            }
            Message::SetDownloadSize(s) => {
                bl.size = s.size() as usize;
                bl.remaining = bl.size;
                bl.pointer = bl.address;
                Ok(None)
            }
            Message::SectorErase(_) => {
                if busy {
                    return self.nack(code, "erase while flash busy");
                }
                let start = bl.address / SECTOR_SIZE * SECTOR_SIZE;
                bl.busy_until = self.clock_ms + ERASE_MS;
                if start < BOOTLOADER_SIZE {
                    self.touches.push(BootloaderTouch {
                        kind: "erase",
                        offset: start,
                        len: SECTOR_SIZE,
                        at_ms: self.clock_ms,
                    });
                }
                self.flash.erase_sector(start);
                Ok(None)
            }
            Message::DownloadData(d) => {
                if busy {
                    return self.nack(code, "download while flash busy: data lost");
                }
                let bytes = d.as_bytes();
                let n = bytes.len().min(bl.remaining);
                let at = bl.pointer;
                if n < bytes.len() {
                    let extra = bytes.len() - n;
                    self.nacks.push(Nack {
                        code,
                        reason: format!("{extra} bytes beyond the download size dropped"),
                    });
                }
                bl.pointer += n;
                bl.remaining -= n;
                if at < BOOTLOADER_SIZE && n > 0 {
                    self.touches.push(BootloaderTouch {
                        kind: "program",
                        offset: at,
                        len: n.min(BOOTLOADER_SIZE - at),
                        at_ms: self.clock_ms,
                    });
                }
                self.flash.program(at, &bytes[..n]);
                Ok(None)
            }
            Message::ComputeChecksum(_) => {
                if busy {
                    return self.nack(code, "checksum while flash busy");
                }
                let len = bl.size.min(FLASH_SIZE.saturating_sub(bl.address));
                bl.pending_checksum = Some(self.flash.checksum(bl.address, len));
                bl.busy_until = self.clock_ms + (len as u64).div_ceil(CHECKSUM_BYTES_PER_MS);
                if bl.busy_until == self.clock_ms {
                    bl.checksum = bl.pending_checksum.take().unwrap_or(0);
                }
                Ok(None)
            }
            Message::ExitProgrammingMode(_) => {
                if busy {
                    return self.nack(code, "exit while flash busy");
                }
                self.reboot(Mode::Application);
                Ok(None)
            }
            Message::BlSplMode(_) => self.nack(code, "BL_SPL_MODE is not modelled"),
            _ => self.nack(code, "not a bootloader command"),
        }
    }

    fn config_change(&mut self, code: u16) -> Result<(), ()> {
        if self.app.sequencer != Sequencer::Stopped {
            self.nack(code, "stop the pattern sequence before changing its configuration")?;
        }
        self.app.validation = None;
        self.app.validation_polls_left = 0;
        Ok(())
    }

    fn handle_app(&mut self, msg: &Message) -> Result<Option<ReplyData>, ()> {
        let code = msg.code();
        let read = msg.direction() == Direction::Read;
        if self.app.power == PowerControl::Standby
            && !read
            && !matches!(msg, Message::PowerControl(_) | Message::SoftwareReset(_))
        {
            return self.nack(code, "device in standby: leave standby first");
        }
        let images = self.images_in_flash();
        let s = &mut self.app;
        use Message as M;
        let reply = match msg {
            M::PowerControl(p) => {
                if *p == PowerControl::Standby {
                    s.sequencer = Sequencer::Stopped;
                }
                s.power = *p;
                None
            }
            M::SoftwareReset(_) => {
                self.reboot(Mode::Application);
                None
            }
            M::EnterProgrammingMode(_) => {
                self.app.sequencer = Sequencer::Stopped;
                self.reboot(Mode::Bootloader);
                None
            }
            M::MemoryWrite(_) => return self.nack(code, "memory write is not modelled"),
            M::BufferFreeze(BufferFreeze(b)) => {
                s.buffer_frozen = *b;
                None
            }
            M::DmdPark(DmdPark(b)) => {
                s.dmd_parked = *b;
                None
            }
            M::GammaCorrection(g) => {
                s.gamma = g.enable;
                None
            }
            M::DisplayMode(m) => {
                if *m != s.display_mode {
                    s.sequencer = Sequencer::Stopped;
                    s.validation = None;
                }
                s.display_mode = *m;
                None
            }
            M::InputSource(v) => {
                s.input_source = *v;
                None
            }
            M::PixelFormat(v) => {
                s.pixel_format = *v;
                None
            }
            M::PortClock(v) => {
                s.port_clock = *v;
                None
            }
            M::DataChannelSwap(v) => {
                s.channel_swap = *v;
                None
            }
            M::FpdMode(v) => {
                s.fpd_mode = *v;
                None
            }
            M::TestPattern(v) => {
                s.test_pattern = *v;
                None
            }
            M::TestPatternColor(v) => {
                s.test_pattern_color = *v;
                None
            }
            M::LoadImage(v) => {
                if v.index as u32 >= images {
                    return self.nack(code, format!("image {} not in flash ({images})", v.index));
                }
                s.loaded_image = *v;
                None
            }
            M::ImageLoadTiming(v) => {
                if v.count == 0 || v.start as u32 + v.count as u32 > images {
                    return self.nack(code, format!("images {}+{} not in flash", v.start, v.count));
                }
                s.image_load_timing = Some(*v);
                None
            }
            M::LongAxisFlip(v) => {
                s.long_axis_flip = v.0;
                None
            }
            M::ShortAxisFlip(v) => {
                s.short_axis_flip = v.0;
                None
            }
            M::DisplayArea(v) => {
                s.display_area = *v;
                None
            }
            M::LedEnable(v) => {
                s.led_enable = *v;
                None
            }
            M::LedCurrent(v) => {
                s.led_current = *v;
                None
            }
            M::LedPwmPolarity(v) => {
                s.led_polarity = *v;
                None
            }
            M::RedStrobeDelay(v) => {
                s.strobe[0] = v.0;
                None
            }
            M::GreenStrobeDelay(v) => {
                s.strobe[1] = v.0;
                None
            }
            M::BlueStrobeDelay(v) => {
                s.strobe[2] = v.0;
                None
            }
            M::PatternDisplay(action) => {
                match action {
                    PatternDisplay::Stop => s.sequencer = Sequencer::Stopped,
                    PatternDisplay::Pause => {
                        if s.sequencer == Sequencer::Running {
                            s.sequencer = Sequencer::Paused;
                        }
                    }
                    PatternDisplay::Start => {
                        if s.display_mode != DisplayMode::Pattern {
                            return self.nack(code, "start in video mode");
                        }
                        if s.sequencer == Sequencer::Stopped {
                            // A validation still running has finished by now.
                            s.validation_polls_left = 0;
                            match s.validation {
                                Some(v) if v.0 & ValidationStatus::ERRORS == 0 => {}
                                Some(v) => {
                                    return self.nack(
                                        code,
                                        format!(
                                            "start: sequence failed validation (0x{:02x})",
                                            v.0
                                        ),
                                    );
                                }
                                None => {
                                    return self.nack(code, "start: sequence not validated");
                                }
                            }
                        }
                        s.sequencer = Sequencer::Running;
                    }
                }
                None
            }
            M::PatternSource(v) => {
                self.config_change(code)?;
                self.app.pattern_source = *v;
                None
            }
            M::TriggerMode(v) => {
                self.config_change(code)?;
                self.app.trigger_mode = *v;
                None
            }
            M::ExposurePeriod(v) => {
                self.config_change(code)?;
                self.app.exposure = *v;
                None
            }
            M::PatternConfig(v) => {
                self.config_change(code)?;
                self.app.pattern_config = *v;
                None
            }
            M::VarExpConfig(v) => {
                self.config_change(code)?;
                self.app.var_exp_config = *v;
                None
            }
            M::MailboxControl(v) => {
                self.config_change(code)?;
                let s = &mut self.app;
                s.mailbox = match v {
                    MailboxControl::Close => Mailbox::Closed,
                    MailboxControl::ImageLut => Mailbox::ImageLut,
                    MailboxControl::PatternLut => Mailbox::PatternLut,
                    MailboxControl::VarExpLut => Mailbox::VarExpLut,
                };
                s.mailbox_offset = 0;
                None
            }
            M::MailboxAddress(v) => {
                self.config_change(code)?;
                self.app.mailbox_offset = v.offset() as usize;
                None
            }
            M::VarExpLutOffset(v) => {
                self.config_change(code)?;
                self.app.var_exp_offset = v.index() as usize;
                self.app.mailbox_offset = v.index() as usize;
                None
            }
            M::MailboxData(d) => {
                self.config_change(code)?;
                self.mailbox_write(code, d.as_bytes())?;
                None
            }
            M::VarExpLutData(d) => {
                self.config_change(code)?;
                let s = &mut self.app;
                let i = s.var_exp_offset;
                if s.var_exp_lut.len() <= i {
                    s.var_exp_lut.resize(i + 1, None);
                }
                s.var_exp_lut[i] = Some(*d);
                if i + 1 < fringe_protocol::lut::MAX_VAR_EXP_LUT_ENTRIES {
                    s.var_exp_offset = i + 1;
                }
                None
            }
            M::ValidateSequence(_) => {
                if self.app.sequencer != Sequencer::Stopped {
                    return self.nack(code, "validate while the sequence runs");
                }
                let v = validate::validate(&self.app, images);
                self.app.validation = Some(v);
                self.app.validation_polls_left = VALIDATION_POLLS;
                None
            }
            M::InvertData(v) => {
                self.config_change(code)?;
                self.app.invert_data = v.0;
                None
            }
            M::TrigOut1(v) => {
                self.config_change(code)?;
                self.app.trig_out1 = *v;
                None
            }
            M::TrigOut2(v) => {
                self.config_change(code)?;
                self.app.trig_out2 = *v;
                None
            }
            M::TrigIn1Delay(v) => {
                self.config_change(code)?;
                self.app.trig_in1_delay = *v;
                None
            }
            M::TrigIn2Polarity(v) => {
                self.config_change(code)?;
                self.app.trig_in2 = *v;
                None
            }
            // Reads
            M::GetPowerControl(_) => Some(ReplyData::GetPowerControl(s.power)),
            M::GetHardwareStatus(_) => Some(ReplyData::GetHardwareStatus(HardwareStatus(0x01))),
            M::GetSystemStatus(_) => Some(ReplyData::GetSystemStatus(SystemStatus(0x01))),
            M::GetMainStatus(_) => Some(ReplyData::GetMainStatus(s.main_status())),
            M::GetVersion(_) => Some(ReplyData::GetVersion(Version {
                application: Revision::new(4, 4, 0),
                api: Revision::new(2, 1, 0),
                sw_config: Revision::new(3, 0, 0),
                seq_config: Revision::new(1, 0, 0),
            })),
            M::GetFirmwareTag(_) => {
                let tag = self.flash.firmware_tag().unwrap_or_else(|| b"DLP\0".to_vec());
                let tag = FirmwareTag(heapless::Vec::from_slice(&tag).unwrap_or_default());
                Some(ReplyData::GetFirmwareTag(tag))
            }
            M::GetImageCount(_) => {
                Some(ReplyData::GetImageCount(ImageCount(images.min(255) as u8)))
            }
            M::MemoryRead(_) => return self.nack(code, "memory read is not modelled"),
            M::GetVideoSignalStatus(_) => {
                Some(ReplyData::GetVideoSignalStatus(VideoSignalStatus([0; 28])))
            }
            M::GetDisplayMode(_) => Some(ReplyData::GetDisplayMode(s.display_mode)),
            M::GetInputSource(_) => Some(ReplyData::GetInputSource(s.input_source)),
            M::GetPixelFormat(_) => Some(ReplyData::GetPixelFormat(s.pixel_format)),
            M::GetPortClock(_) => Some(ReplyData::GetPortClock(s.port_clock)),
            M::GetDataChannelSwap(_) => Some(ReplyData::GetDataChannelSwap(s.channel_swap)),
            M::GetFpdMode(_) => Some(ReplyData::GetFpdMode(s.fpd_mode)),
            M::GetTestPattern(_) => Some(ReplyData::GetTestPattern(s.test_pattern)),
            M::GetTestPatternColor(_) => Some(ReplyData::GetTestPatternColor(s.test_pattern_color)),
            M::GetLoadImage(_) => Some(ReplyData::GetLoadImage(s.loaded_image)),
            M::GetImageLoadTime(_) => match s.image_load_timing {
                // The images' total load time in the load model (module `loads`).
                Some(t) => {
                    let us: u64 = (u32::from(t.start)..u32::from(t.start) + u32::from(t.count))
                        .map(|i| u64::from(loads::image_load_us(&self.flash, i)))
                        .sum();
                    let ticks = load_us_to_ticks(u32::try_from(us).unwrap_or(u32::MAX));
                    Some(ReplyData::GetImageLoadTime(ImageLoadTime(ticks)))
                }
                None => return self.nack(code, "no image load timing requested"),
            },
            M::GetLongAxisFlip(_) => {
                Some(ReplyData::GetLongAxisFlip(LongAxisFlip(s.long_axis_flip)))
            }
            M::GetShortAxisFlip(_) => {
                Some(ReplyData::GetShortAxisFlip(ShortAxisFlip(s.short_axis_flip)))
            }
            M::GetDisplayArea(_) => Some(ReplyData::GetDisplayArea(s.display_area)),
            M::GetLedEnable(_) => Some(ReplyData::GetLedEnable(s.led_enable)),
            M::GetLedCurrent(_) => Some(ReplyData::GetLedCurrent(s.led_current)),
            M::GetLedPwmPolarity(_) => Some(ReplyData::GetLedPwmPolarity(s.led_polarity)),
            M::GetRedStrobeDelay(_) => {
                Some(ReplyData::GetRedStrobeDelay(RedStrobeDelay(s.strobe[0])))
            }
            M::GetGreenStrobeDelay(_) => {
                Some(ReplyData::GetGreenStrobeDelay(GreenStrobeDelay(s.strobe[1])))
            }
            M::GetBlueStrobeDelay(_) => {
                Some(ReplyData::GetBlueStrobeDelay(BlueStrobeDelay(s.strobe[2])))
            }
            M::GetPatternDisplay(_) => Some(ReplyData::GetPatternDisplay(match s.sequencer {
                Sequencer::Stopped => PatternDisplay::Stop,
                Sequencer::Paused => PatternDisplay::Pause,
                Sequencer::Running => PatternDisplay::Start,
            })),
            M::GetPatternSource(_) => Some(ReplyData::GetPatternSource(s.pattern_source)),
            M::GetTriggerMode(_) => Some(ReplyData::GetTriggerMode(s.trigger_mode)),
            M::GetExposurePeriod(_) => Some(ReplyData::GetExposurePeriod(s.exposure)),
            M::GetPatternConfig(_) => Some(ReplyData::GetPatternConfig(s.pattern_config)),
            M::GetVarExpConfig(_) => Some(ReplyData::GetVarExpConfig(s.var_exp_config)),
            M::GetMailboxData(_) => {
                let bytes: Vec<u8> = match s.mailbox {
                    Mailbox::Closed => return self.nack(code, "mailbox closed"),
                    Mailbox::ImageLut => {
                        s.image_lut.iter().skip(s.mailbox_offset).copied().collect()
                    }
                    Mailbox::PatternLut => s
                        .pattern_lut
                        .iter()
                        .skip(s.mailbox_offset)
                        .flat_map(|e| e.to_bytes())
                        .collect(),
                    Mailbox::VarExpLut => return self.nack(code, "var-exp LUT reads use 0x1A3E"),
                };
                match MailboxData::new(&bytes) {
                    Ok(d) => Some(ReplyData::GetMailboxData(d)),
                    Err(_) => return self.nack(code, "open LUT is empty at this offset"),
                }
            }
            M::GetTrigOut1(_) => Some(ReplyData::GetTrigOut1(s.trig_out1)),
            M::GetTrigOut2(_) => Some(ReplyData::GetTrigOut2(s.trig_out2)),
            M::GetTrigIn1Delay(_) => Some(ReplyData::GetTrigIn1Delay(s.trig_in1_delay)),
            M::GetTrigIn2Polarity(_) => Some(ReplyData::GetTrigIn2Polarity(s.trig_in2)),
            M::GetVarExpLutData(_) => {
                match s.var_exp_lut.get(s.var_exp_offset).copied().flatten() {
                    Some(d) => Some(ReplyData::GetVarExpLutData(d)),
                    None => return self.nack(code, "var-exp LUT entry not written"),
                }
            }
            M::GetValidationStatus(_) => {
                let v = match s.validation {
                    None => return self.nack(code, "no validation started"),
                    Some(_) if s.validation_polls_left > 0 => {
                        s.validation_polls_left -= 1;
                        ValidationStatus(ValidationStatus::BUSY)
                    }
                    Some(v) => v,
                };
                Some(ReplyData::GetValidationStatus(v))
            }
            M::SetFlashType(_)
            | M::SetFlashAddress(_)
            | M::SectorErase(_)
            | M::SetDownloadSize(_)
            | M::DownloadData(_)
            | M::ComputeChecksum(_)
            | M::ExitProgrammingMode(_)
            | M::BlSplMode(_)
            | M::BootloaderInfo(_)
            | M::GetBootloaderStatus(_) => {
                return self.nack(code, "not an application command");
            }
        };
        Ok(reply)
    }

    fn mailbox_write(&mut self, code: u16, bytes: &[u8]) -> Result<(), ()> {
        let s = &mut self.app;
        let off = s.mailbox_offset;
        let var_exp = s.trigger_mode.is_var_exp();
        match s.mailbox {
            Mailbox::Closed => return self.nack(code, "mailbox data with the mailbox closed"),
            Mailbox::ImageLut => {
                let max = if var_exp {
                    fringe_protocol::lut::MAX_VAR_EXP_IMAGE_ENTRIES
                } else {
                    fringe_protocol::lut::MAX_IMAGE_LUT_ENTRIES
                };
                if off + bytes.len() > max {
                    let n = bytes.len();
                    return self.nack(code, format!("image LUT {off}+{n} entries exceed {max}"));
                }
                let s = &mut self.app;
                if s.image_lut.len() < off + bytes.len() {
                    s.image_lut.resize(off + bytes.len(), 0);
                }
                s.image_lut[off..off + bytes.len()].copy_from_slice(bytes);
                s.mailbox_offset = off + bytes.len();
            }
            Mailbox::PatternLut => {
                if !bytes.len().is_multiple_of(3) {
                    return self.nack(code, "pattern LUT data is not a multiple of 3 bytes");
                }
                let n = bytes.len() / 3;
                if off + n > fringe_protocol::lut::MAX_PATTERN_LUT_ENTRIES {
                    return self.nack(code, format!("pattern LUT {off}+{n} entries exceed 128"));
                }
                let mut entries = Vec::with_capacity(n);
                for c in bytes.chunks(3) {
                    match PatternLutEntry::from_bytes([c[0], c[1], c[2]]) {
                        Ok(e) => entries.push(e),
                        Err(e) => return self.nack(code, format!("pattern LUT entry: {e}")),
                    }
                }
                let s = &mut self.app;
                if s.pattern_lut.len() < off + n {
                    let fill = entries[0];
                    s.pattern_lut.resize(off + n, fill);
                }
                s.pattern_lut[off..off + n].copy_from_slice(&entries);
                s.mailbox_offset = off + n;
            }
            Mailbox::VarExpLut => {
                return self.nack(code, "var-exp LUT entries are written with 0x1A3E");
            }
        }
        Ok(())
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
                self.nacks.push(Nack { code: 0, reason: format!("malformed frame: {e}") });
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
