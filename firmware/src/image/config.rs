//! The application configuration ("ini" defaults, `APPL_Config_Data[0]`, PROTOCOL.md §4.5):
//! default display mode, startup pattern sequence, LUTs, exposure, trigger settings, LEDs.
//!
//! # Layouts per firmware release
//! TI's builder (`dlpc350_firmware.cpp`, table `g_iniParam_Info`) writes each field at a fixed
//! byte offset, and that table changed between releases. Two layouts are established:
//!
//! | layout | what differs from byte 29651 on | `USB_SRL[0]` | `SPLASHSTARTUPTIMEOUT` | `SPLASHATSTARTUPENABLE` | `BRILLIANTCOLORLOOK` |
//! |---|---|---|---|---|---|
//! | [`ConfigLayout::V4_0`] | nothing (TI's v4.0-era table) | 29656 | 29676 | 29680 | 29750 |
//! | [`ConfigLayout::V4_4`] | `PERIPHERALS.I2CBUSYGPIO_ENABLE`/`_SELECT` at 29651/29652 | 29658 | 29678 | 29682 | 29752 |
//!
//! Every field before byte 29651 (startup sequence, LUTs, LEDs, triggers) sits at the same
//! offset in both. The v4.4 offsets are checked byte by byte on TI's `DLPR350PROM_v4.4.0.bin`
//! (TI's own v4.4-era table still comments `USB_SRL` at 29656/29664, but the image holds it at
//! 29658/29666; the image wins).
//!
//! [`ConfigLayout::detect`] reads the layout from the image itself: the USB serial strings
//! (`PERIPHERALS.USB_SRL`, UTF-16 "LCR2"/"LCR3", which TI's tools never rewrite) sit at 29656
//! in one layout and 29658 in the other. An image where they are in neither place, or in
//! both, is refused with [`ImageError::UnknownConfigLayout`]: a guessed layout would misread
//! or miswrite the tail fields.

use super::error::{ImageError, Place};

/// Which firmware release's byte layout the configuration follows (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum ConfigLayout {
    /// TI's v4.0-era table: no I2C busy GPIO fields, `USB_SRL` at 29656.
    V4_0,
    /// TI firmware v4.4.0: two I2C busy GPIO bytes at 29651/29652, `USB_SRL` at 29658.
    #[default]
    V4_4,
}

/// What a valid `PERIPHERALS.USB_SRL` pair starts with: UTF-16LE "LCR".
const USB_SERIAL_MARK: [u8; 6] = [b'L', 0, b'C', 0, b'R', 0];

impl ConfigLayout {
    /// Every layout this crate reads and writes.
    pub const ALL: [ConfigLayout; 2] = [ConfigLayout::V4_0, ConfigLayout::V4_4];

    /// Short name for reports ("v4.0", "v4.4").
    pub fn name(self) -> &'static str {
        match self {
            ConfigLayout::V4_0 => "v4.0",
            ConfigLayout::V4_4 => "v4.4",
        }
    }

    /// Bytes the layout inserts at 29651 relative to the v4.0-era table.
    const fn shift(self) -> usize {
        match self {
            ConfigLayout::V4_0 => 0,
            ConfigLayout::V4_4 => 2,
        }
    }

    /// Offset of PERIPHERALS.USB_SRL\[0\] (8 bytes, UTF-16; `[1]` follows).
    pub const fn usb_serial(self) -> usize {
        29656 + self.shift()
    }

    /// Offset of DATAPATH.SPLASHSTARTUPTIMEOUT (u16 ms).
    pub const fn splash_startup_timeout(self) -> usize {
        29676 + self.shift()
    }

    /// Offset of DATAPATH.SPLASHATSTARTUPENABLE.
    pub const fn splash_at_startup(self) -> usize {
        29680 + self.shift()
    }

    /// Offset of MACHINE_DATA.COLORPROFILE_0_BRILLIANTCOLORLOOK (the last field).
    pub const fn brilliant_color_look(self) -> usize {
        29750 + self.shift()
    }

    /// Smallest configuration holding every field of this layout.
    pub const fn min_size(self) -> usize {
        self.brilliant_color_look() + 1
    }

    fn has_serial(self, cfg: &[u8]) -> bool {
        let o = self.usb_serial();
        cfg.get(o..o + 6) == Some(&USB_SERIAL_MARK[..])
            && cfg.get(o + 8..o + 14) == Some(&USB_SERIAL_MARK[..])
    }

    /// Reads the layout from the configuration bytes (see the module doc); `offset` is the
    /// file offset, for the error.
    pub fn detect(cfg: &[u8], offset: u32) -> Result<ConfigLayout, ImageError> {
        let mut found = ConfigLayout::ALL.iter().copied().filter(|l| l.has_serial(cfg));
        match (found.next(), found.next()) {
            (Some(l), None) => Ok(l),
            _ => Err(ImageError::UnknownConfigLayout { place: Place::AppConfig(offset) }),
        }
    }
}

/// Field offsets shared by every layout (bytes from the start of the configuration).
pub mod offsets {
    /// APPCONFIG.VERSION subminor, minor, major (3 bytes).
    pub const VERSION: usize = 0;
    /// DEFAULT.FIRMWARE_TAG (32 bytes, NUL terminated).
    pub const FIRMWARE_TAG: usize = 4;
    /// DEFAULT.AUTOSTART.
    pub const AUTOSTART: usize = 36;
    /// DEFAULT.DISPMODE (0 video, 1 pattern).
    pub const DISPMODE: usize = 37;
    /// DEFAULT.SHORT_FLIP.
    pub const SHORT_FLIP: usize = 38;
    /// DEFAULT.LONG_FLIP.
    pub const LONG_FLIP: usize = 39;
    /// DEFAULT.TRIG_OUT_1.POL, RDELAY, FDELAY.
    pub const TRIG_OUT_1: usize = 104;
    /// DEFAULT.TRIG_OUT_2.POL, WIDTH.
    pub const TRIG_OUT_2: usize = 108;
    /// DEFAULT.TRIG_IN_1.DELAY (u32).
    pub const TRIG_IN_1_DELAY: usize = 112;
    /// DEFAULT.TRIG_IN_2.POL.
    pub const TRIG_IN_2_POL: usize = 124;
    /// DEFAULT.INVERTDATA.
    pub const INVERTDATA: usize = 140;
    /// DEFAULT.LEDCURRENT_RED, _GRN, _BLU.
    pub const LED_CURRENT: usize = 149;
    /// PATTERNCONFIG.PAT_EXPOSURE (u32 µs).
    pub const PAT_EXPOSURE: usize = 156;
    /// PATTERNCONFIG.PAT_PERIOD (u32 µs).
    pub const PAT_PERIOD: usize = 160;
    /// PATTERNCONFIG.PAT_MODE (0 video port, 3 flash).
    pub const PAT_MODE: usize = 164;
    /// PATTERNCONFIG.TRIG_MODE (0…4).
    pub const TRIG_MODE: usize = 165;
    /// PATTERNCONFIG.PAT_REPEAT.
    pub const PAT_REPEAT: usize = 166;
    /// PATTERNCONFIG.NUM_LUT_ENTRIES (u16, N−1).
    pub const NUM_LUT_ENTRIES: usize = 168;
    /// PATTERNCONFIG.NUM_PATTERNS (u16, N−1).
    pub const NUM_PATTERNS: usize = 170;
    /// PATTERNCONFIG.NUM_SPLASH (u16, N−1).
    pub const NUM_SPLASH: usize = 172;
    /// DEFAULT.SPLASHLUT (256 bytes).
    pub const SPLASHLUT: usize = 176;
    /// DEFAULT.SEQPATLUT (1824 × 16 bytes).
    pub const SEQPATLUT: usize = 432;
    /// DEFAULT.LED_ENABLE_MAN_MODE, MAN_ENABLE_RED/GRN/BLU_LED.
    pub const LED_MANUAL: usize = 29616;
    /// PERIPHERALS.I2CADDRESS\[0\], \[1\].
    pub const I2C_ADDRESS: usize = 29649;
}

/// Smallest configuration size holding every field of every layout (TI images: 0x7570).
pub const CONFIG_MIN_SIZE: usize = ConfigLayout::V4_4.min_size();
/// Size TI gives the configuration region.
pub const TI_CONFIG_SIZE: usize = 0x7570;
/// Pattern LUT entries in fixed-exposure trigger modes 0–2.
pub const MAX_LUT_ENTRIES: usize = 128;
/// Pattern LUT entries in variable-exposure trigger modes 3/4.
pub const MAX_VAR_EXP_LUT_ENTRIES: usize = 1824;
/// Image LUT entries in trigger modes 0–2.
pub const MAX_IMAGE_LUT: usize = 64;
/// Image LUT entries in trigger modes 3/4.
pub const MAX_VAR_EXP_IMAGE_LUT: usize = 256;
/// Patterns to display (N−1 fits 0x1A31 byte 2).
pub const MAX_PATTERNS: usize = 256;

/// One SEQPATLUT entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqEntry {
    /// The 3-byte pattern LUT entry as sent over USB (PROTOCOL.md §3.1, byte 0 first).
    pub lut: [u8; 3],
    /// Exposure µs (variable-exposure modes only; 0 otherwise).
    pub exposure_us: u32,
    /// Frame period µs (variable-exposure modes only; 0 otherwise).
    pub period_us: u32,
}

/// The default startup sequence: the §4.5 fields the firmware uses at power-up.
///
/// This mirrors the planner's output fields one to one: `entries` = pattern LUT, `image_lut` =
/// flash image indexes in display order (not yet swapped: the 2-entry TI quirk is applied when
/// written), counts are real counts (stored N−1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StartupSequence<'a> {
    /// DEFAULT.DISPMODE: true = pattern mode.
    pub pattern_mode: bool,
    /// DEFAULT.AUTOSTART.
    pub autostart: bool,
    /// PAT_MODE: 0 video port, 3 flash.
    pub source: u8,
    /// TRIG_MODE 0…4 (like 0x1A23).
    pub trigger_mode: u8,
    /// PAT_EXPOSURE µs.
    pub exposure_us: u32,
    /// PAT_PERIOD µs.
    pub period_us: u32,
    /// PAT_REPEAT.
    pub repeat: bool,
    /// Patterns to display (1…256).
    pub num_patterns: u16,
    /// Image LUT in display order.
    pub image_lut: &'a [u8],
    /// Pattern LUT entries.
    pub entries: &'a [SeqEntry],
}

fn var_exp(trigger_mode: u8) -> bool {
    matches!(trigger_mode, 3 | 4)
}

/// Read access to a configuration region (`bytes` = the region, at least
/// [`CONFIG_MIN_SIZE`]).
#[derive(Debug, Clone, Copy)]
pub struct AppConfig<'a> {
    bytes: &'a [u8],
    offset: u32,
    layout: ConfigLayout,
}

impl<'a> AppConfig<'a> {
    /// Wraps the configuration bytes found at file offset `offset`, detecting their layout
    /// ([`ConfigLayout::detect`]).
    pub fn new(bytes: &'a [u8], offset: u32) -> Result<Self, ImageError> {
        let layout = ConfigLayout::detect(bytes, offset)?;
        if bytes.len() < layout.min_size() {
            return Err(ImageError::Value {
                place: Place::AppConfig(offset),
                field: "APPL_Config_Data[0] size",
                found: bytes.len() as u64,
                expected: "at least the last field of its layout (TI: 0x7570 bytes)",
            });
        }
        Ok(AppConfig { bytes, offset, layout })
    }

    /// The layout the configuration follows.
    pub fn layout(&self) -> ConfigLayout {
        self.layout
    }

    /// DATAPATH.SPLASHSTARTUPTIMEOUT in ms.
    pub fn splash_startup_timeout_ms(&self) -> u16 {
        self.u16(self.layout.splash_startup_timeout())
    }

    /// DATAPATH.SPLASHATSTARTUPENABLE.
    pub fn splash_at_startup(&self) -> bool {
        self.bytes[self.layout.splash_at_startup()] != 0
    }

    /// File offset of the configuration.
    pub fn offset(&self) -> u32 {
        self.offset
    }

    /// The raw bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    fn u16(&self, o: usize) -> u16 {
        u16::from_le_bytes([self.bytes[o], self.bytes[o + 1]])
    }

    fn u32(&self, o: usize) -> u32 {
        let b = &self.bytes[o..o + 4];
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// APPCONFIG.VERSION as (major, minor, subminor).
    pub fn version(&self) -> (u8, u8, u8) {
        (self.bytes[2], self.bytes[1], self.bytes[0])
    }

    /// DEFAULT.FIRMWARE_TAG bytes up to the first NUL.
    pub fn firmware_tag(&self) -> &'a [u8] {
        let t = &self.bytes[offsets::FIRMWARE_TAG..offsets::FIRMWARE_TAG + 32];
        let n = t.iter().position(|&b| b == 0).unwrap_or(32);
        &t[..n]
    }

    /// LED current bytes (red, green, blue) as stored (EVM: bigger byte = less light).
    pub fn led_currents(&self) -> [u8; 3] {
        let o = offsets::LED_CURRENT;
        [self.bytes[o], self.bytes[o + 1], self.bytes[o + 2]]
    }

    /// TRIG_OUT_1 polarity, rising and falling delay.
    pub fn trig_out_1(&self) -> [u8; 3] {
        let o = offsets::TRIG_OUT_1;
        [self.bytes[o], self.bytes[o + 1], self.bytes[o + 2]]
    }

    /// TRIG_IN_1 delay.
    pub fn trig_in_1_delay(&self) -> u32 {
        self.u32(offsets::TRIG_IN_1_DELAY)
    }

    /// Stored number of pattern LUT entries (N−1 + 1 = N).
    pub fn lut_entries(&self) -> usize {
        self.u16(offsets::NUM_LUT_ENTRIES) as usize + 1
    }

    /// Stored number of image LUT entries.
    pub fn image_lut_len(&self) -> usize {
        self.u16(offsets::NUM_SPLASH) as usize + 1
    }

    /// Trigger mode.
    pub fn trigger_mode(&self) -> u8 {
        self.bytes[offsets::TRIG_MODE]
    }

    /// The startup sequence; LUTs are copied into the caller's buffers (`image_lut` ≥ 256,
    /// `entries` ≥ 1824 are always enough). Counts beyond the format's limits are errors.
    pub fn startup<'b>(
        &self,
        image_lut: &'b mut [u8],
        entries: &'b mut [SeqEntry],
    ) -> Result<StartupSequence<'b>, ImageError> {
        let place = Place::AppConfig(self.offset);
        let tm = self.trigger_mode();
        let (max_lut, max_img) = if var_exp(tm) {
            (MAX_VAR_EXP_LUT_ENTRIES, MAX_VAR_EXP_IMAGE_LUT)
        } else {
            (MAX_LUT_ENTRIES, MAX_IMAGE_LUT)
        };
        let n_lut = self.lut_entries();
        if n_lut > max_lut {
            return Err(ImageError::Limit {
                place,
                field: "NUM_LUT_ENTRIES + 1",
                found: n_lut as u64,
                max: max_lut as u64,
            });
        }
        let n_img = self.image_lut_len();
        if n_img > max_img {
            return Err(ImageError::Limit {
                place,
                field: "NUM_SPLASH + 1",
                found: n_img as u64,
                max: max_img as u64,
            });
        }
        if image_lut.len() < n_img {
            return Err(ImageError::BufferTooSmall { need: n_img, have: image_lut.len() });
        }
        if entries.len() < n_lut {
            return Err(ImageError::BufferTooSmall { need: n_lut, have: entries.len() });
        }
        let lut = &self.bytes[offsets::SPLASHLUT..offsets::SPLASHLUT + n_img];
        image_lut[..n_img].copy_from_slice(lut);
        if n_img == 2 {
            image_lut.swap(0, 1); // TI stores two entries reversed
        }
        for (i, e) in entries[..n_lut].iter_mut().enumerate() {
            let o = offsets::SEQPATLUT + 16 * i;
            let b = &self.bytes[o..o + 16];
            *e = SeqEntry {
                lut: [b[1], b[2], b[3]],
                exposure_us: if var_exp(tm) { self.u32(o + 4) } else { 0 },
                period_us: if var_exp(tm) { self.u32(o + 8) } else { 0 },
            };
        }
        Ok(StartupSequence {
            pattern_mode: self.bytes[offsets::DISPMODE] == 1,
            autostart: self.bytes[offsets::AUTOSTART] != 0,
            source: self.bytes[offsets::PAT_MODE],
            trigger_mode: tm,
            exposure_us: self.u32(offsets::PAT_EXPOSURE),
            period_us: self.u32(offsets::PAT_PERIOD),
            repeat: self.bytes[offsets::PAT_REPEAT] != 0,
            num_patterns: self.u16(offsets::NUM_PATTERNS).saturating_add(1),
            image_lut: &image_lut[..n_img],
            entries: &entries[..n_lut],
        })
    }
}

fn check(field: &'static str, v: u64, min: u64, max: u64) -> Result<(), ImageError> {
    if v < min || v > max {
        return Err(ImageError::Sequence { field, found: v, min, max });
    }
    Ok(())
}

/// Checks a startup sequence against the format's limits.
pub fn validate_startup(seq: &StartupSequence<'_>) -> Result<(), ImageError> {
    check("trigger mode", seq.trigger_mode as u64, 0, 4)?;
    if seq.source != 0 && seq.source != 3 {
        return Err(ImageError::Sequence {
            field: "source",
            found: seq.source as u64,
            min: 0,
            max: 3,
        });
    }
    let (max_lut, max_img) = if var_exp(seq.trigger_mode) {
        (MAX_VAR_EXP_LUT_ENTRIES, MAX_VAR_EXP_IMAGE_LUT)
    } else {
        (MAX_LUT_ENTRIES, MAX_IMAGE_LUT)
    };
    check("pattern LUT entries", seq.entries.len() as u64, 1, max_lut as u64)?;
    check("image LUT entries", seq.image_lut.len() as u64, 1, max_img as u64)?;
    check("patterns to display", seq.num_patterns as u64, 1, MAX_PATTERNS as u64)?;
    Ok(())
}

/// Writes a startup sequence into configuration bytes `cfg` (the region, ≥
/// [`CONFIG_MIN_SIZE`]) the way TI's builder does: counts stored N−1, the two-entry image LUT
/// reversed, 16 bytes per SEQPATLUT entry (byte 0 reserved = 0, bytes 1–3 the LUT entry, then
/// exposure/period in variable-exposure modes or zeros). Bytes beyond the new entries keep
/// their old values, as with TI's builder.
pub fn write_startup(cfg: &mut [u8], seq: &StartupSequence<'_>) -> Result<(), ImageError> {
    validate_startup(seq)?;
    if cfg.len() < CONFIG_MIN_SIZE {
        return Err(ImageError::BufferTooSmall { need: CONFIG_MIN_SIZE, have: cfg.len() });
    }
    cfg[offsets::DISPMODE] = seq.pattern_mode as u8;
    cfg[offsets::AUTOSTART] = seq.autostart as u8;
    cfg[offsets::PAT_EXPOSURE..offsets::PAT_EXPOSURE + 4]
        .copy_from_slice(&seq.exposure_us.to_le_bytes());
    cfg[offsets::PAT_PERIOD..offsets::PAT_PERIOD + 4].copy_from_slice(&seq.period_us.to_le_bytes());
    cfg[offsets::PAT_MODE] = seq.source;
    cfg[offsets::TRIG_MODE] = seq.trigger_mode;
    cfg[offsets::PAT_REPEAT] = seq.repeat as u8;
    let put16 = |cfg: &mut [u8], o: usize, v: usize| {
        cfg[o..o + 2].copy_from_slice(&((v - 1) as u16).to_le_bytes())
    };
    put16(cfg, offsets::NUM_LUT_ENTRIES, seq.entries.len());
    put16(cfg, offsets::NUM_PATTERNS, seq.num_patterns as usize);
    put16(cfg, offsets::NUM_SPLASH, seq.image_lut.len());
    let lut = &mut cfg[offsets::SPLASHLUT..offsets::SPLASHLUT + seq.image_lut.len()];
    lut.copy_from_slice(seq.image_lut);
    if lut.len() == 2 {
        lut.swap(0, 1);
    }
    let ve = var_exp(seq.trigger_mode);
    for (i, e) in seq.entries.iter().enumerate() {
        let o = offsets::SEQPATLUT + 16 * i;
        let b = &mut cfg[o..o + 16];
        b.fill(0);
        b[1..4].copy_from_slice(&e.lut);
        if ve {
            b[4..8].copy_from_slice(&e.exposure_us.to_le_bytes());
            b[8..12].copy_from_slice(&e.period_us.to_le_bytes());
        }
    }
    Ok(())
}

/// Fills `cfg` (≥ [`CONFIG_MIN_SIZE`]) with TI's documented defaults (§4.5 "TI default"
/// column; other bytes 0) in `layout`: video mode, LED currents 0x97/0x78/0x7D, 500 ms
/// exposure/period, flash source, trigger mode 1, three LUT entries 0x061800, 0x022804,
/// 0x024808, image LUT \[1\], USB serials "LCR2"/"LCR3".
pub fn write_ti_defaults(
    cfg: &mut [u8],
    tag: &[u8],
    layout: ConfigLayout,
) -> Result<(), ImageError> {
    if cfg.len() < CONFIG_MIN_SIZE {
        return Err(ImageError::BufferTooSmall { need: CONFIG_MIN_SIZE, have: cfg.len() });
    }
    cfg.fill(0);
    cfg[offsets::VERSION + 2] = 3;
    let n = tag.len().min(31);
    cfg[offsets::FIRMWARE_TAG..offsets::FIRMWARE_TAG + n].copy_from_slice(&tag[..n]);
    cfg[41] = 1; // PORTCONFIG.BPP
    cfg[100..104].copy_from_slice(&[4, 1, 1, 0]); // ABC_MUX, PIX_MODE, SWAP_POL, FLD_SEL
    cfg[offsets::TRIG_OUT_1..offsets::TRIG_OUT_1 + 3].copy_from_slice(&[0, 0xBB, 0xBB]);
    cfg[offsets::TRIG_OUT_2..offsets::TRIG_OUT_2 + 2].copy_from_slice(&[0, 0xBB]);
    for o in [128, 129, 132, 133, 136, 137] {
        cfg[o] = 0xBB; // LED strobe delays
    }
    cfg[offsets::LED_CURRENT..offsets::LED_CURRENT + 3].copy_from_slice(&[0x97, 0x78, 0x7D]);
    cfg[offsets::I2C_ADDRESS] = 0x34;
    cfg[offsets::I2C_ADDRESS + 1] = 0x3A;
    for (i, c) in b"LCR2LCR3".iter().enumerate() {
        cfg[layout.usb_serial() + 2 * i] = *c;
    }
    let t = layout.splash_startup_timeout();
    cfg[t..t + 2].copy_from_slice(&5000u16.to_le_bytes());
    cfg[layout.splash_at_startup()] = 1;
    let entries = [
        SeqEntry { lut: [0x00, 0x18, 0x06], ..Default::default() },
        SeqEntry { lut: [0x04, 0x28, 0x02], ..Default::default() },
        SeqEntry { lut: [0x08, 0x48, 0x02], ..Default::default() },
    ];
    write_startup(
        cfg,
        &StartupSequence {
            pattern_mode: false,
            autostart: false,
            source: 3,
            trigger_mode: 1,
            exposure_us: 500_000,
            period_us: 500_000,
            repeat: true,
            num_patterns: 3,
            image_lut: &[1],
            entries: &entries,
        },
    )
}
