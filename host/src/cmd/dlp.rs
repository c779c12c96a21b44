//! `fringe dlp`: talk to the DLPC350 (real projector over USB HID, or the emulator), and
//! `fringe dlp decode`, a protocol analyser for transcripts.
//!
//! Device flags and opening: [`fringe_rig::open`]; the analyser: [`fringe_rig::analyse`].

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::{Subcommand, ValueEnum};
use fringe_protocol::Message;
use fringe_protocol::prelude::*;
use fringe_rig::analyse::analyse;
use fringe_rig::open::{DeviceArgs, DeviceKind, open_device};
use fringe_rig::transcript::{self, Record};

/// Arguments of `fringe dlp`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    #[command(subcommand)]
    command: DlpCommand,
}

#[derive(Debug, Subcommand)]
enum DlpCommand {
    /// Status, firmware version, tag and images in flash.
    Info(Simple),
    /// Stop the sequence and enter standby (low power, DMD off).
    Standby(Simple),
    /// Leave standby.
    Wake(Simple),
    /// Stop the sequence and switch to video mode.
    Video(Simple),
    /// Stop the sequence and switch to pattern (structured-light) mode.
    Pattern(Simple),
    /// Start the pattern sequence (it must have been validated).
    Start(Simple),
    /// Stop the pattern sequence (the next start begins at the first pattern).
    Stop(Simple),
    /// Pause the pattern sequence (the next start re-displays the current pattern).
    Pause(Simple),
    /// Software reset: the controller reboots and drops off the bus for a few seconds.
    Reset(Simple),
    /// Set LED currents and/or enables.
    Led(LedArgs),
    /// Show or set TRIG_OUT_1/2 and TRIG_IN_1/2.
    Trigger(TriggerArgs),
    /// Decode a transcript (JSON Lines, shared format): every message typed, re-encoded and
    /// compared; exits non-zero on any unknown, malformed or non-identical message.
    Decode(DecodeArgs),
    /// Plan, validate and send a pattern sequence.
    Sequence(super::dlp_sequence::Cmd),
    /// Check a projector: status, versions, flash IDs (via programming mode, nothing
    /// written), then a two-pattern sequence validated, started and stopped.
    Selftest(Simple),
}

/// Subcommands with only device flags.
#[derive(Debug, clap::Args)]
struct Simple {
    #[command(flatten)]
    device: DeviceArgs,
}

/// `fringe dlp led`.
#[derive(Debug, clap::Args)]
struct LedArgs {
    /// LED currents R,G,B, each 0…255 as brightness (255 = most light). The LightCrafter 4500
    /// EVM drives its LEDs inverted, so `255 − value` is sent (like TI's SDK); use --raw to
    /// send the bytes as given.
    #[arg(long, value_name = "R,G,B")]
    current: Option<String>,
    /// Send --current values unchanged (no EVM inversion).
    #[arg(long)]
    raw: bool,
    /// LED enables: `sequencer` (the pattern sequence switches the LEDs), `none`, or a list
    /// of `red`, `green`, `blue` (manual).
    #[arg(long, value_name = "SPEC")]
    enable: Option<String>,
    #[command(flatten)]
    device: DeviceArgs,
}

/// `fringe dlp trigger`. Without options: print the current settings. Delay codes are
/// 107.2 ns steps with 0xBB = 0 (TRIG_OUT_1: 0…0xD5, −20.05…+2.79 µs). The sequence is stopped
/// before any change (the device requires it).
#[derive(Debug, clap::Args)]
struct TriggerArgs {
    /// TRIG_OUT_1 polarity.
    #[arg(long, value_enum)]
    out1_polarity: Option<Polarity>,
    /// TRIG_OUT_1 rising-edge delay code (0…0xD5).
    #[arg(long, value_name = "CODE", value_parser = parse_u8)]
    out1_rising: Option<u8>,
    /// TRIG_OUT_1 falling-edge delay code (0…0xD5).
    #[arg(long, value_name = "CODE", value_parser = parse_u8)]
    out1_falling: Option<u8>,
    /// TRIG_OUT_2 polarity.
    #[arg(long, value_enum)]
    out2_polarity: Option<Polarity>,
    /// TRIG_OUT_2 rising-edge delay code (0…255).
    #[arg(long, value_name = "CODE", value_parser = parse_u8)]
    out2_rising: Option<u8>,
    /// TRIG_IN_1 delay in 107.2 ns steps (0…0x7FFFF).
    #[arg(long, value_name = "STEPS", value_parser = parse_u32)]
    in1_delay: Option<u32>,
    /// TRIG_IN_2 edge that advances (trigger mode 2).
    #[arg(long, value_enum)]
    in2_edge: Option<Edge>,
    #[command(flatten)]
    device: DeviceArgs,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Polarity {
    /// Active high.
    High,
    /// Active low (inverted).
    Low,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Edge {
    /// Rising edge.
    Rising,
    /// Falling edge.
    Falling,
}

/// `fringe dlp decode`.
#[derive(Debug, clap::Args)]
struct DecodeArgs {
    /// Transcript in the shared JSON Lines format.
    file: PathBuf,
    /// Print only problems and the summary.
    #[arg(long, short)]
    quiet: bool,
}

fn parse_u32(s: &str) -> Result<u32, String> {
    let t = s.trim();
    let r = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16),
        None => t.parse(),
    };
    r.map_err(|_| format!("`{s}` is not a number (decimal or 0x-hex)"))
}

fn parse_u8(s: &str) -> Result<u8, String> {
    let v = parse_u32(s)?;
    u8::try_from(v).map_err(|_| format!("{v} is out of range (0..=255)"))
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            DlpCommand::Info(a) => info(&a.device),
            DlpCommand::Standby(a) => {
                send(&a.device, &[PatternDisplay::Stop.into(), PowerControl::Standby.into()])
            }
            DlpCommand::Wake(a) => send(&a.device, &[PowerControl::Normal.into()]),
            DlpCommand::Video(a) => {
                send(&a.device, &[PatternDisplay::Stop.into(), DisplayMode::Video.into()])
            }
            DlpCommand::Pattern(a) => {
                send(&a.device, &[PatternDisplay::Stop.into(), DisplayMode::Pattern.into()])
            }
            DlpCommand::Start(a) => send(&a.device, &[PatternDisplay::Start.into()]),
            DlpCommand::Stop(a) => send(&a.device, &[PatternDisplay::Stop.into()]),
            DlpCommand::Pause(a) => send(&a.device, &[PatternDisplay::Pause.into()]),
            DlpCommand::Reset(a) => {
                send(&a.device, &[SoftwareReset.into()])?;
                println!("reset sent: the projector reboots (allow a few seconds)");
                Ok(())
            }
            DlpCommand::Led(a) => led(a),
            DlpCommand::Trigger(a) => trigger(a),
            DlpCommand::Decode(a) => decode(&a.file, a.quiet),
            DlpCommand::Sequence(c) => c.run(),
            DlpCommand::Selftest(a) => selftest(&a.device),
        }
    }
}

/// `fringe dlp selftest`: the library's self-test, printed step by step.
fn selftest(args: &DeviceArgs) -> anyhow::Result<()> {
    use fringe_rig::selftest::{SelftestTiming, selftest};
    let timing = match (args.dry_run, args.device) {
        (false, DeviceKind::Hid) => SelftestTiming::ti(),
        _ => SelftestTiming::none(),
    };
    let mut d = open_device(args)?;
    let report = selftest(&mut d, timing);
    println!("{report}");
    match report.first_failure() {
        None => Ok(()),
        Some(f) => bail!("self-test failed at {}", f.step),
    }
}

/// Sends prepared messages in order (all built and checked before the device is opened).
fn send(args: &DeviceArgs, msgs: &[Message]) -> anyhow::Result<()> {
    let mut d = open_device(args)?;
    for m in msgs {
        d.send(m)?;
    }
    Ok(())
}

fn info(args: &DeviceArgs) -> anyhow::Result<()> {
    let mut d = open_device(args)?;
    let hw = d.read(&GetHardwareStatus)?;
    let sys = d.read(&GetSystemStatus)?;
    let main = d.read(&GetMainStatus)?;
    let ver = d.read(&GetVersion)?;
    let tag = d.read(&GetFirmwareTag)?;
    let images = d.read(&GetImageCount)?;
    let power = d.get::<PowerControl>()?;
    let mode = d.get::<DisplayMode>()?;
    let led = d.get::<LedCurrent>()?;
    let mut o = std::io::stdout().lock();
    writeln!(o, "firmware      application {}, API {}", ver.application, ver.api)?;
    writeln!(o, "              sw-config {}, sequence-config {}", ver.sw_config, ver.seq_config)?;
    writeln!(o, "tag           {}", tag.as_str().unwrap_or("(not text)"))?;
    writeln!(o, "images        {} in flash", images.0)?;
    writeln!(o, "power         {power:?}")?;
    writeln!(o, "display mode  {mode:?}")?;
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
    )?;
    Ok(())
}

fn ok(b: bool) -> &'static str {
    if b { "ok" } else { "FAILED" }
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn led(a: LedArgs) -> anyhow::Result<()> {
    let mut msgs: Vec<Message> = Vec::new();
    if let Some(spec) = &a.enable {
        msgs.push(parse_enable(spec)?.into());
    }
    if let Some(cur) = &a.current {
        let v = parse_rgb(cur)?;
        let c = if a.raw {
            LedCurrent { red: v[0], green: v[1], blue: v[2] }
        } else {
            LedCurrent::from_brightness(v[0], v[1], v[2])
        };
        msgs.push(c.into());
    }
    if msgs.is_empty() {
        bail!("nothing to do: give --current R,G,B and/or --enable SPEC");
    }
    send(&a.device, &msgs)
}

fn parse_rgb(s: &str) -> anyhow::Result<[u8; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--current takes three values R,G,B, got `{s}`");
    }
    let mut out = [0u8; 3];
    for (i, (p, name)) in parts.iter().zip(["red", "green", "blue"]).enumerate() {
        let v = parse_u32(p).map_err(anyhow::Error::msg)?;
        if v > 255 {
            bail!("LED current {name} = {v} is out of range (0..=255)");
        }
        out[i] = v as u8;
    }
    Ok(out)
}

fn parse_enable(s: &str) -> anyhow::Result<LedEnable> {
    let mut e = LedEnable::default();
    let words: Vec<String> = s.split(',').map(|w| w.trim().to_ascii_lowercase()).collect();
    for exclusive in ["none", "sequencer", "seq"] {
        if words.len() > 1 && words.iter().any(|w| w == exclusive) {
            bail!("--enable {s}: `{exclusive}` cannot be combined with other LED enables");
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
            _ => bail!("--enable: unknown LED `{w}` (sequencer, none, red, green, blue, white)"),
        }
    }
    Ok(e)
}

fn trigger(a: TriggerArgs) -> anyhow::Result<()> {
    let set_out1 = a.out1_polarity.is_some() || a.out1_rising.is_some() || a.out1_falling.is_some();
    let set_out2 = a.out2_polarity.is_some() || a.out2_rising.is_some();
    let changes = set_out1 || set_out2 || a.in1_delay.is_some() || a.in2_edge.is_some();
    if !changes {
        let mut d = open_device(&a.device)?;
        let o1 = d.get::<TrigOut1>()?;
        let o2 = d.get::<TrigOut2>()?;
        let i1 = d.get::<TrigIn1Delay>()?;
        let i2 = d.get::<TrigIn2Polarity>()?;
        let ns = |c: u8| StrobeDelay::delay_ns(c);
        println!(
            "TRIG_OUT_1  {}, rising 0x{:02x} ({:+.1} ns), falling 0x{:02x} ({:+.1} ns)",
            if o1.invert { "active low" } else { "active high" },
            o1.rising(),
            ns(o1.rising()),
            o1.falling(),
            ns(o1.falling())
        );
        println!(
            "TRIG_OUT_2  {}, rising 0x{:02x} ({:+.1} ns)",
            if o2.invert { "active low" } else { "active high" },
            o2.rising,
            ns(o2.rising)
        );
        println!("TRIG_IN_1   delay {} steps ({:.1} us)", i1.delay(), i1.delay() as f64 * 0.1072);
        println!("TRIG_IN_2   advances on {:?} edge", i2);
        return Ok(());
    }
    // Check everything before opening the device. Unset fields of a partly given output keep
    // the fact sheet defaults (active high, 0xBB = no delay).
    let mut msgs: Vec<Message> = vec![PatternDisplay::Stop.into()];
    if set_out1 {
        let t = TrigOut1::new(
            matches!(a.out1_polarity, Some(Polarity::Low)),
            a.out1_rising.unwrap_or(0xBB),
            a.out1_falling.unwrap_or(0xBB),
        )?;
        msgs.push(t.into());
    }
    if set_out2 {
        let t = TrigOut2 {
            invert: matches!(a.out2_polarity, Some(Polarity::Low)),
            rising: a.out2_rising.unwrap_or(0xBB),
        };
        msgs.push(t.into());
    }
    if let Some(d) = a.in1_delay {
        msgs.push(TrigIn1Delay::new(d)?.into());
    }
    if let Some(e) = a.in2_edge {
        msgs.push(
            match e {
                Edge::Rising => TrigIn2Polarity::Rising,
                Edge::Falling => TrigIn2Polarity::Falling,
            }
            .into(),
        );
    }
    send(&a.device, &msgs)
}

// ---------------------------------------------------------------------------------------
// Protocol analyser: `fringe_rig::analyse`.

fn decode(path: &Path, quiet: bool) -> anyhow::Result<()> {
    let records = transcript::read_file(path)?;
    if !records.iter().any(|r| matches!(r, Record::Out(_))) {
        anyhow::bail!(
            "{}: {} records and no OUT record: a transcript with nothing to check",
            path.display(),
            records.len()
        );
    }
    let mut o = std::io::BufWriter::new(std::io::stdout().lock());
    let st = analyse(&records, quiet, &mut o)?;
    writeln!(
        o,
        "{}: {} messages, {} replies, {} problems",
        path.display(),
        st.messages,
        st.replies,
        st.problems
    )?;
    o.flush()?;
    if st.problems > 0 {
        bail!(
            "{}: {} problem(s) (unknown, malformed or not re-encoding identically)",
            path.display(),
            st.problems
        );
    }
    Ok(())
}
