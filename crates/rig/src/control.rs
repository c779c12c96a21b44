//! DLPC350 controls from the flags of `fringe dlp led`, `fringe dlp trigger` and
//! `fringe dlp info`: every message built and checked before the device is opened, and the
//! device's settings read back as text.
//!
//! The argument structs are clap flag groups with the feature `clap`.

use std::fmt;

use fringe_protocol::prelude::*;
use fringe_protocol::{Device, DeviceError, Message, Transport};

use crate::TransportError;
use crate::open::{DeviceArgs, OpenError, open_device};

/// Why a control was not sent.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// A flag value is not valid; the message names the flag and the limit.
    #[error("{0}")]
    Flag(String),
    /// A message could not be built (a limit of the command).
    #[error(transparent)]
    Protocol(#[from] fringe_protocol::Error),
    /// The device could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The device did not answer as expected.
    #[error(transparent)]
    Device(#[from] DeviceError<TransportError>),
}

fn flag<T>(text: String) -> Result<T, ControlError> {
    Err(ControlError::Flag(text))
}

/// A number in decimal or `0x` hex.
pub fn parse_u32(s: &str) -> Result<u32, String> {
    let t = s.trim();
    let r = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => t.parse(),
    };
    r.map_err(|_| format!("`{s}` is not a number (decimal or 0x-hex)"))
}

/// A byte in decimal or `0x` hex.
pub fn parse_u8(s: &str) -> Result<u8, String> {
    let v = parse_u32(s)?;
    u8::try_from(v).map_err(|_| format!("{v} is out of range (0..=255)"))
}

/// Sends prepared messages in order (all built and checked before the device is opened).
pub fn send(args: &DeviceArgs, msgs: &[Message]) -> Result<(), ControlError> {
    let mut d = open_device(args)?;
    for m in msgs {
        d.send(m)?;
    }
    Ok(())
}

/// The flags of `fringe dlp led`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct LedArgs {
    /// LED currents R,G,B, each 0…255 as brightness (255 = most light). The LightCrafter 4500
    /// EVM drives its LEDs inverted, so `255 − value` is sent (like TI's SDK); use --raw to
    /// send the bytes as given.
    #[cfg_attr(feature = "clap", arg(long, value_name = "R,G,B"))]
    pub current: Option<String>,
    /// Send --current values unchanged (no EVM inversion).
    #[cfg_attr(feature = "clap", arg(long))]
    pub raw: bool,
    /// LED enables: `sequencer` (the pattern sequence switches the LEDs), `none`, or a list
    /// of `red`, `green`, `blue` (manual).
    #[cfg_attr(feature = "clap", arg(long, value_name = "SPEC"))]
    pub enable: Option<String>,
    /// The device.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub device: DeviceArgs,
}

impl LedArgs {
    /// The messages the flags ask for.
    pub fn messages(&self) -> Result<Vec<Message>, ControlError> {
        let mut msgs: Vec<Message> = Vec::new();
        if let Some(spec) = &self.enable {
            msgs.push(parse_enable(spec)?.into());
        }
        if let Some(cur) = &self.current {
            let [r, g, b] = parse_rgb(cur)?;
            let c = match self.raw {
                true => LedCurrent { red: r, green: g, blue: b },
                false => LedCurrent::from_brightness(r, g, b),
            };
            msgs.push(c.into());
        }
        if msgs.is_empty() {
            return flag("nothing to do: give --current R,G,B and/or --enable SPEC".into());
        }
        Ok(msgs)
    }
}

fn parse_rgb(s: &str) -> Result<[u8; 3], ControlError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return flag(format!("--current takes three values R,G,B, got `{s}`"));
    }
    let mut out = [0u8; 3];
    for (i, (p, name)) in parts.iter().zip(["red", "green", "blue"]).enumerate() {
        let v = parse_u32(p).map_err(ControlError::Flag)?;
        if v > 255 {
            return flag(format!("LED current {name} = {v} is out of range (0..=255)"));
        }
        out[i] = v as u8;
    }
    Ok(out)
}

fn parse_enable(s: &str) -> Result<LedEnable, ControlError> {
    let mut e = LedEnable::default();
    let words: Vec<String> = s.split(',').map(|w| w.trim().to_ascii_lowercase()).collect();
    for exclusive in ["none", "sequencer", "seq"] {
        if words.len() > 1 && words.iter().any(|w| w == exclusive) {
            return flag(format!(
                "--enable {s}: `{exclusive}` cannot be combined with other LED enables"
            ));
        }
    }
    for w in words {
        match w.as_str() {
            "sequencer" | "seq" => e.sequencer = true,
            "none" => {}
            "red" | "r" => e.red = true,
            "green" | "g" => e.green = true,
            "blue" | "b" => e.blue = true,
            "white" => (e.red, e.green, e.blue) = (true, true, true),
            _ => {
                return flag(format!(
                    "--enable: unknown LED `{w}` (sequencer, none, red, green, blue, white)"
                ));
            }
        }
    }
    Ok(e)
}

/// Output polarity (`--out1-polarity`, `--out2-polarity`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Polarity {
    /// Active high.
    High,
    /// Active low (inverted).
    Low,
}

/// TRIG_IN_2 edge (`--in2-edge`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Edge {
    /// Rising edge.
    Rising,
    /// Falling edge.
    Falling,
}

/// The flags of `fringe dlp trigger`. Without options: print the current settings. Delay
/// codes are 107.2 ns steps with 0xBB = 0 (TRIG_OUT_1: 0…0xD5, −20.05…+2.79 µs). The sequence
/// is stopped before any change (the device requires it).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct TriggerArgs {
    /// TRIG_OUT_1 polarity.
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub out1_polarity: Option<Polarity>,
    /// TRIG_OUT_1 rising-edge delay code (0…0xD5).
    #[cfg_attr(feature = "clap", arg(long, value_name = "CODE", value_parser = parse_u8))]
    pub out1_rising: Option<u8>,
    /// TRIG_OUT_1 falling-edge delay code (0…0xD5).
    #[cfg_attr(feature = "clap", arg(long, value_name = "CODE", value_parser = parse_u8))]
    pub out1_falling: Option<u8>,
    /// TRIG_OUT_2 polarity.
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub out2_polarity: Option<Polarity>,
    /// TRIG_OUT_2 rising-edge delay code (0…255).
    #[cfg_attr(feature = "clap", arg(long, value_name = "CODE", value_parser = parse_u8))]
    pub out2_rising: Option<u8>,
    /// TRIG_IN_1 delay in 107.2 ns steps (0…0x7FFFF).
    #[cfg_attr(feature = "clap", arg(long, value_name = "STEPS", value_parser = parse_u32))]
    pub in1_delay: Option<u32>,
    /// TRIG_IN_2 edge that advances (trigger mode 2).
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub in2_edge: Option<Edge>,
    /// The device.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub device: DeviceArgs,
}

impl TriggerArgs {
    /// The messages the flags ask for, the sequence stop first; empty when nothing is to
    /// change. Unset fields of a partly given output keep the fact sheet defaults (active
    /// high, 0xBB = no delay).
    pub fn messages(&self) -> Result<Vec<Message>, ControlError> {
        let out1 = self.out1_polarity.is_some()
            || self.out1_rising.is_some()
            || self.out1_falling.is_some();
        let out2 = self.out2_polarity.is_some() || self.out2_rising.is_some();
        if !(out1 || out2 || self.in1_delay.is_some() || self.in2_edge.is_some()) {
            return Ok(Vec::new());
        }
        let mut msgs: Vec<Message> = vec![PatternDisplay::Stop.into()];
        if out1 {
            let low = self.out1_polarity == Some(Polarity::Low);
            let (r, f) = (self.out1_rising.unwrap_or(0xBB), self.out1_falling.unwrap_or(0xBB));
            msgs.push(TrigOut1::new(low, r, f)?.into());
        }
        if out2 {
            let invert = self.out2_polarity == Some(Polarity::Low);
            msgs.push(TrigOut2 { invert, rising: self.out2_rising.unwrap_or(0xBB) }.into());
        }
        if let Some(d) = self.in1_delay {
            msgs.push(TrigIn1Delay::new(d)?.into());
        }
        if let Some(e) = self.in2_edge {
            let p = match e {
                Edge::Rising => TrigIn2Polarity::Rising,
                Edge::Falling => TrigIn2Polarity::Falling,
            };
            msgs.push(p.into());
        }
        Ok(msgs)
    }
}

/// The trigger settings of a device, as `fringe dlp trigger` prints them.
#[derive(Debug, Clone)]
pub struct TriggerSettings {
    out1: TrigOut1,
    out2: TrigOut2,
    in1: TrigIn1Delay,
    in2: TrigIn2Polarity,
}

impl TriggerSettings {
    /// Reads them.
    pub fn read<T: Transport<Error = TransportError>>(
        d: &mut Device<T>,
    ) -> Result<Self, ControlError> {
        Ok(Self { out1: d.get()?, out2: d.get()?, in1: d.get()?, in2: d.get()? })
    }
}

impl fmt::Display for TriggerSettings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ns = StrobeDelay::delay_ns;
        let level = |inv: bool| if inv { "active low" } else { "active high" };
        let (o1, o2) = (&self.out1, &self.out2);
        writeln!(
            f,
            "TRIG_OUT_1  {}, rising 0x{:02x} ({:+.1} ns), falling 0x{:02x} ({:+.1} ns)",
            level(o1.invert),
            o1.rising(),
            ns(o1.rising()),
            o1.falling(),
            ns(o1.falling())
        )?;
        writeln!(
            f,
            "TRIG_OUT_2  {}, rising 0x{:02x} ({:+.1} ns)",
            level(o2.invert),
            o2.rising,
            ns(o2.rising)
        )?;
        let d = self.in1.delay();
        writeln!(f, "TRIG_IN_1   delay {d} steps ({:.1} us)", d as f64 * 0.1072)?;
        writeln!(f, "TRIG_IN_2   advances on {:?} edge", self.in2)
    }
}

/// What `fringe dlp info` prints: status, versions, tag, images in flash, power, mode, LEDs.
#[derive(Debug, Clone)]
pub struct Info {
    hw: HardwareStatus,
    sys: SystemStatus,
    main: MainStatus,
    version: Version,
    tag: FirmwareTag,
    images: ImageCount,
    power: PowerControl,
    mode: DisplayMode,
    led: LedCurrent,
}

impl Info {
    /// Reads it.
    pub fn read<T: Transport<Error = TransportError>>(
        d: &mut Device<T>,
    ) -> Result<Self, ControlError> {
        Ok(Self {
            hw: d.read(&GetHardwareStatus)?,
            sys: d.read(&GetSystemStatus)?,
            main: d.read(&GetMainStatus)?,
            version: d.read(&GetVersion)?,
            tag: d.read(&GetFirmwareTag)?,
            images: d.read(&GetImageCount)?,
            power: d.get()?,
            mode: d.get()?,
            led: d.get()?,
        })
    }
}

fn ok(b: bool) -> &'static str {
    if b { "ok" } else { "FAILED" }
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

impl fmt::Display for Info {
    fn fmt(&self, o: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (ver, hw, sys, main, led) = (&self.version, self.hw, self.sys, self.main, &self.led);
        writeln!(o, "firmware      application {}, API {}", ver.application, ver.api)?;
        writeln!(
            o,
            "              sw-config {}, sequence-config {}",
            ver.sw_config, ver.seq_config
        )?;
        writeln!(o, "tag           {}", self.tag.as_str().unwrap_or("(not text)"))?;
        writeln!(o, "images        {} in flash", self.images.0)?;
        writeln!(o, "power         {:?}", self.power)?;
        writeln!(o, "display mode  {:?}", self.mode)?;
        writeln!(
            o,
            "hardware      0x{:02x}: init {}, DMD error {}, swap error {}, sequencer abort {}, sequencer error {}",
            hw.0,
            ok(hw.init_ok()),
            yes(hw.dmd_error()),
            yes(hw.swap_error()),
            yes(hw.sequencer_abort()),
            yes(hw.sequencer_error())
        )?;
        writeln!(o, "system        0x{:02x}: memory test {}", sys.0, ok(sys.memory_test_ok()))?;
        writeln!(
            o,
            "main          0x{:02x}: DMD parked {}, sequencer running {}, buffer frozen {}, gamma {}",
            main.0,
            yes(main.dmd_parked()),
            yes(main.sequencer_running()),
            yes(main.buffer_frozen()),
            yes(main.gamma_enabled())
        )?;
        let [r, g, b] = led.brightness();
        writeln!(
            o,
            "LED current   bytes {},{},{} (EVM brightness {r},{g},{b})",
            led.red, led.green, led.blue
        )
    }
}
