//! `fringe dlp`: talk to the DLPC350 (real projector over USB HID, or the emulator), and
//! `fringe dlp decode`, a protocol analyser for transcripts.
//!
//! **For other subcommands (`dlp sequence`, `firmware flash`):** reuse the device flags with
//! `#[command(flatten)] device: super::dlp::DeviceArgs` and get a transport with
//! `super::dlp::open_transport(&device)?` (a boxed [`fringe_rig::DynTransport`]; wrap it in
//! `fringe_protocol::Device::new(..)`). That gives every command `--device hid|emulator`,
//! `--dry-run --transcript FILE` (encode and record, send nothing; replies come from the
//! emulator model and are marked synthetic), `--record FILE` (send and record), the emulator
//! options and `--timeout-ms`. Check user input *before* calling `open_transport`, so that a
//! bad value fails before any byte is sent. Recordings are published on drop (temp + rename).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use fringe_protocol::prelude::*;
use fringe_protocol::{Device, Message, MessageAssembler, ReplyAssembler, ReplyData};
use fringe_rig::transcript::{self, Record};
use fringe_rig::transport::Recorder;
use fringe_rig::{DynTransport, Emulator};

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

/// Which device to talk to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DeviceKind {
    /// The real LightCrafter 4500 over USB HID (0451:6401, interface 0).
    Hid,
    /// The DLPC350 emulator (state lives for this one command).
    Emulator,
}

/// Images the command-line emulator reports in flash when no firmware image is preloaded.
pub const DEFAULT_EMULATOR_IMAGES: u32 = 16;
/// Most images `--emulator-images` may ask for: the image count is one byte on the wire.
pub const MAX_EMULATOR_IMAGES: u32 = 255;

/// Device flags shared by every device-touching subcommand (`#[command(flatten)]`).
#[derive(Debug, Clone, clap::Args)]
pub struct DeviceArgs {
    /// Device: the real projector (`hid`) or the emulator.
    #[arg(long, value_enum, default_value = "hid")]
    pub device: DeviceKind,
    /// Encode and record the messages without sending anything (needs --transcript);
    /// replies are synthesised by the emulator model.
    #[arg(long, requires = "transcript")]
    pub dry_run: bool,
    /// Transcript written by --dry-run (JSON Lines, the shared transcript format).
    #[arg(long, value_name = "FILE", requires = "dry_run")]
    pub transcript: Option<PathBuf>,
    /// Send the messages and record all traffic to FILE (shared transcript format).
    #[arg(long, value_name = "FILE", conflicts_with = "dry_run")]
    pub record: Option<PathBuf>,
    /// Emulator: preload this flat firmware image (.bin, file offset = flash offset).
    #[arg(long, value_name = "FILE")]
    pub emulator_flash: Option<PathBuf>,
    /// Emulator: number of images in flash when no --emulator-flash is given.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_EMULATOR_IMAGES)]
    pub emulator_images: u32,
    /// Read timeout for replies (ms).
    #[arg(long, value_name = "MS", default_value_t = 2000)]
    pub timeout_ms: u32,
}

impl DeviceArgs {
    /// The emulator these flags describe.
    pub fn emulator(&self) -> anyhow::Result<Emulator> {
        if self.emulator_images > MAX_EMULATOR_IMAGES {
            anyhow::bail!(
                "--emulator-images {}: the flash holds at most {MAX_EMULATOR_IMAGES} splash images",
                self.emulator_images
            );
        }
        Ok(match &self.emulator_flash {
            Some(path) => {
                let image = fringe_firmware::image::read_image(path)
                    .with_context(|| format!("reading firmware image {}", path.display()))?;
                fringe_firmware::image::FlashImage::parse(&image)
                    .and_then(|p| p.check_table())
                    .map_err(|e| anyhow::anyhow!("--emulator-flash {}: {e}", path.display()))?;
                Emulator::new().with_flash_image(&image)
            }
            None => Emulator::new().with_images(self.emulator_images),
        })
    }

    /// Refuses a `--transcript`/`--record` file that is one of the command's `inputs` (or the
    /// `--emulator-flash` image): writing it would replace the input.
    pub fn check_outputs(&self, inputs: &[&Path]) -> anyhow::Result<()> {
        use fringe_recon::io::out_dir::resolve_lenient;
        let outputs = [("--transcript", &self.transcript), ("--record", &self.record)];
        let flash = self.emulator_flash.as_deref();
        for (flag, out) in outputs {
            let Some(out) = out else { continue };
            for input in inputs.iter().copied().chain(flash) {
                if resolve_lenient(out) == resolve_lenient(input) {
                    anyhow::bail!(
                        "{flag} {} is an input of this command; writing the transcript would replace it",
                        out.display()
                    );
                }
            }
        }
        Ok(())
    }
}

/// Opens the transport the flags select: hidapi, emulator, dry run (emulator replies, nothing
/// sent), each optionally wrapped in a recorder.
pub fn open_transport(args: &DeviceArgs) -> anyhow::Result<DynTransport> {
    args.check_outputs(&[])?;
    if args.dry_run {
        let path = args.transcript.as_deref().context("--dry-run needs --transcript FILE")?;
        let rec = Recorder::create(
            args.emulator()?,
            path,
            "fringe dlp (dry run)",
            "synthetic: dry run, nothing was sent; replies from the fringe DLPC350 emulator",
            true,
        )
        .with_context(|| format!("creating {}", path.display()))?;
        return Ok(Box::new(rec));
    }
    let (inner, replies, synthetic): (DynTransport, &str, bool) = match args.device {
        DeviceKind::Emulator => {
            (Box::new(args.emulator()?), "synthetic: fringe DLPC350 emulator", true)
        }
        DeviceKind::Hid => (Box::new(open_hid()?), "device (USB HID)", false),
    };
    match &args.record {
        Some(path) => {
            let rec = Recorder::create(inner, path, "fringe dlp", replies, synthetic)
                .with_context(|| format!("creating {}", path.display()))?;
            Ok(Box::new(rec))
        }
        None => Ok(inner),
    }
}

fn open_hid() -> anyhow::Result<fringe_rig::transport::HidTransport> {
    Ok(fringe_rig::transport::HidTransport::open()?)
}

fn open_device(args: &DeviceArgs) -> anyhow::Result<Device<DynTransport>> {
    let mut d = Device::new(open_transport(args)?);
    d.set_timeout_ms(args.timeout_ms);
    Ok(d)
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
// Protocol analyser.

#[derive(Default)]
struct DecodeStats {
    messages: usize,
    replies: usize,
    problems: usize,
}

/// Mailbox state tracked while decoding, to interpret mailbox data.
#[derive(Clone, Copy, PartialEq)]
enum Open {
    Closed,
    Images,
    Patterns,
    VarExp,
}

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
    let mut st = DecodeStats::default();
    let mut asm = MessageAssembler::new();
    let mut replies = ReplyAssembler::new();
    let mut canon: Vec<([u8; 64], Option<[u8; 64]>)> = Vec::new();
    let mut first_line = 0usize;
    let mut last: Option<Message> = None;
    let mut open = Open::Closed;
    for (line, rec) in records.iter().enumerate() {
        let line = line + 1;
        match rec {
            Record::Meta { source, scenario, .. } if !quiet => {
                writeln!(o, "# {source} {scenario}")?;
            }
            Record::Out(out) => {
                let hex = match transcript::report_from_hex(&out.hex) {
                    Ok(h) => h,
                    Err(e) => {
                        problem(&mut o, &mut st, line, &format!("OUT report: {e}"))?;
                        continue;
                    }
                };
                // canonical_hex when the recorder wrote one (foreign captures may lack it).
                let c = if out.canonical_hex.is_empty() {
                    None
                } else {
                    match transcript::report_from_hex(&out.canonical_hex) {
                        Ok(c) => Some(c),
                        Err(e) => {
                            problem(&mut o, &mut st, line, &format!("canonical_hex: {e}"))?;
                            None
                        }
                    }
                };
                if asm.is_idle() {
                    first_line = line;
                    canon.clear();
                }
                canon.push((hex, c));
                let frame = match asm.push(&hex) {
                    Ok(Some(f)) => f,
                    Ok(None) => continue,
                    Err(e) => {
                        problem(&mut o, &mut st, line, &format!("malformed message: {e}"))?;
                        canon.clear();
                        continue;
                    }
                };
                st.messages += 1;
                let h = frame.header();
                let head = format!(
                    "line {first_line:>4}  {} seq {:>3} flags 0x{:02x}  0x{:04x}",
                    if h.flags.is_read() { "R" } else { "W" },
                    h.seq,
                    h.flags.0,
                    frame.code()
                );
                let msg = match Message::from_frame(&frame) {
                    Ok(m) => m,
                    Err(e) => {
                        problem(&mut o, &mut st, first_line, &format!("{head}  {e}"))?;
                        last = None;
                        continue;
                    }
                };
                if !quiet {
                    writeln!(o, "{head}  {}: {}", msg.name(), describe(&msg, open))?;
                }
                match msg.to_frame(frame.flags(), frame.seq()) {
                    Ok(again) => {
                        let ours: Vec<[u8; 64]> = again.reports().collect();
                        // Valid bytes must equal the wire bytes; with canonical_hex, all 64.
                        let differs = |i: usize| -> bool {
                            let n = again.valid_bytes(i);
                            match (ours.get(i), canon.get(i)) {
                                (Some(a), Some((raw, c))) => {
                                    a[..n] != raw[..n] || c.is_some_and(|c| c != *a)
                                }
                                _ => true,
                            }
                        };
                        let n = ours.len().max(canon.len());
                        if let Some(i) = (0..n).find(|&i| differs(i)) {
                            let rec = canon
                                .get(i)
                                .map(|(raw, c)| transcript::to_hex(c.as_ref().unwrap_or(raw)))
                                .unwrap_or_default();
                            let enc =
                                ours.get(i).map(|r| transcript::to_hex(r)).unwrap_or_default();
                            problem(
                                &mut o,
                                &mut st,
                                first_line,
                                &format!(
                                    "re-encoding differs in report {i}:\n      recorded {rec}\n      encoded  {enc}"
                                ),
                            )?;
                        }
                    }
                    Err(e) => problem(&mut o, &mut st, first_line, &format!("re-encoding: {e}"))?,
                }
                if let Message::MailboxControl(m) = &msg {
                    open = match m {
                        MailboxControl::Close => Open::Closed,
                        MailboxControl::ImageLut => Open::Images,
                        MailboxControl::PatternLut => Open::Patterns,
                        MailboxControl::VarExpLut => Open::VarExp,
                    };
                }
                last = Some(msg);
            }
            Record::In(inr) => {
                let report = match transcript::report_from_hex(&inr.hex) {
                    Ok(r) => r,
                    Err(e) => {
                        problem(&mut o, &mut st, line, &format!("IN report: {e}"))?;
                        continue;
                    }
                };
                let reply = match replies.push(&report) {
                    Ok(Some(r)) => r,
                    Ok(None) => continue,
                    Err(e) => {
                        problem(&mut o, &mut st, line, &format!("malformed reply: {e}"))?;
                        continue;
                    }
                };
                st.replies += 1;
                let read = last.as_ref().is_some_and(|m| m.direction() == Direction::Read);
                let text = match (reply.check(read), &last) {
                    (Err(e), _) => format!("{e}"),
                    (Ok(data), Some(m)) if read => match m.parse_reply(data) {
                        Ok(Some(d)) => describe_reply(&d, open),
                        Ok(None) => "ACK".into(),
                        Err(e) => {
                            problem(&mut o, &mut st, line, &format!("reply to {}: {e}", m.name()))?;
                            continue;
                        }
                    },
                    (Ok([]), _) => "ACK".into(),
                    (Ok(data), _) => format!("ACK with data {}", transcript::to_hex(data)),
                };
                if !quiet {
                    writeln!(
                        o,
                        "line {line:>4}    <- flags 0x{:02x} seq {:>3}  {text}",
                        reply.flags().0,
                        reply.seq()
                    )?;
                }
            }
            Record::Call { api, args } if !quiet => writeln!(o, "# call {api} {args}")?,
            Record::Note { text } if !quiet => writeln!(o, "# note {text}")?,
            Record::Event { name } if !quiet => writeln!(o, "# event {name}")?,
            _ => {}
        }
    }
    if !asm.is_idle() {
        problem(&mut o, &mut st, first_line, "transcript ends inside a message")?;
    }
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

fn problem(
    o: &mut impl Write,
    st: &mut DecodeStats,
    line: usize,
    text: &str,
) -> std::io::Result<()> {
    st.problems += 1;
    writeln!(o, "line {line:>4}  PROBLEM: {text}")
}

fn entries_text(bytes: &[u8]) -> String {
    let mut s = String::new();
    for (i, c) in bytes.chunks(3).enumerate() {
        let part = match (c.len() == 3).then(|| PatternLutEntry::from_bytes([c[0], c[1], c[2]])) {
            Some(Ok(e)) => format!(
                "[{i}] pat {} {}-bit {:?} led {}{}{}{}{}",
                e.pattern(),
                e.depth().get(),
                e.trigger,
                e.led.bits(),
                if e.invert { " invert" } else { "" },
                if e.insert_black { " black" } else { "" },
                if e.buffer_swap { " swap" } else { "" },
                if e.trig_out_prev { " trig-out-prev" } else { "" }
            ),
            Some(Err(err)) => format!("[{i}] invalid entry: {err}"),
            None => format!("[{i}] partial entry {}", transcript::to_hex(c)),
        };
        if !s.is_empty() {
            s.push_str("; ");
        }
        s.push_str(&part);
    }
    s
}

fn mailbox_text(bytes: &[u8], open: Open) -> String {
    match open {
        Open::Images => format!("image LUT {:?}", bytes),
        Open::Patterns => format!("pattern LUT {}", entries_text(bytes)),
        _ => format!("{} bytes {}", bytes.len(), transcript::to_hex(bytes)),
    }
}

fn describe(msg: &Message, open: Open) -> String {
    match msg {
        Message::MailboxData(d) => mailbox_text(d.as_bytes(), open),
        Message::DownloadData(d) => format!("{} bytes", d.as_bytes().len()),
        Message::LedCurrent(c) => {
            let [r, g, b] = c.brightness();
            format!("{c:?} (EVM brightness {r},{g},{b})")
        }
        m => format!("{m:?}"),
    }
}

fn describe_reply(d: &ReplyData, open: Open) -> String {
    match d {
        ReplyData::GetMailboxData(m) => mailbox_text(m.as_bytes(), open),
        ReplyData::GetValidationStatus(v) => {
            let reasons: Vec<&str> = v.reasons().collect();
            if reasons.is_empty() {
                format!("validation 0x{:02x}: ok", v.0)
            } else {
                format!("validation 0x{:02x}: {}", v.0, reasons.join(", "))
            }
        }
        ReplyData::GetFirmwareTag(t) => format!("tag {:?}", t.as_str()),
        d => format!("{d:?}"),
    }
}
