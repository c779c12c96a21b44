//! The application configuration ("ini" defaults, `APPL_Config_Data[0]`, PROTOCOL.md §4.5):
//! default display mode, startup pattern sequence, LUTs, exposure, trigger settings, LEDs.
//!
//! **Offsets are firmware-version specific.** They are those of TI firmware **v4.4.0**
//! (`DLPR350PROM_v4.4.0.bin`, verified field by field there); v4.0.0 shifts everything from
//! byte 167 on by 1–2 bytes. [`ConfigLayout`] names the layout; only v4.4 is implemented, and
//! the parser does not guess: a v4.0 image would be read with the wrong LUT offsets.

use super::error::{ImageError, Place};

/// Which firmware version's byte layout the configuration follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum ConfigLayout {
    /// TI firmware v4.4.0 (the only layout implemented).
    #[default]
    V4_4,
}

/// Field offsets of the v4.4 layout (bytes from the start of the configuration).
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
    /// DATAPATH.SPLASHSTARTUPTIMEOUT (u16 ms).
    pub const SPLASH_STARTUP_TIMEOUT: usize = 29676;
    /// DATAPATH.SPLASHATSTARTUPENABLE.
    pub const SPLASH_AT_STARTUP: usize = 29680;
    /// MACHINE_DATA.COLORPROFILE_0_BRILLIANTCOLORLOOK (last field).
    pub const BRILLIANT_COLOR_LOOK: usize = 29750;
}

/// Smallest configuration size holding every v4.4 field (TI images: 0x7570).
pub const CONFIG_MIN_SIZE: usize = offsets::BRILLIANT_COLOR_LOOK + 1;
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
}

impl<'a> AppConfig<'a> {
    /// Wraps the configuration bytes found at file offset `offset`.
    pub fn new(bytes: &'a [u8], offset: u32) -> Result<Self, ImageError> {
        if bytes.len() < CONFIG_MIN_SIZE {
            return Err(ImageError::Value {
                place: Place::AppConfig(offset),
                field: "APPL_Config_Data[0] size",
                found: bytes.len() as u64,
                expected: "at least 29751 bytes (v4.4 layout; TI: 0x7570)",
            });
        }
        Ok(AppConfig { bytes, offset })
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
/// column; other bytes 0): video mode, LED currents 0x97/0x78/0x7D, 500 ms exposure/period,
/// flash source, trigger mode 1, three LUT entries 0x061800, 0x022804, 0x024808, image LUT \[1\].
pub fn write_ti_defaults(cfg: &mut [u8], tag: &[u8]) -> Result<(), ImageError> {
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
    cfg[29649] = 0x34;
    cfg[29650] = 0x3A;
    cfg[offsets::SPLASH_STARTUP_TIMEOUT..offsets::SPLASH_STARTUP_TIMEOUT + 2]
        .copy_from_slice(&5000u16.to_le_bytes());
    cfg[offsets::SPLASH_AT_STARTUP] = 1;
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
