//! `fringe dlp`: talk to the DLPC350 (real projector over USB HID, or the emulator), and
//! `fringe dlp decode`, a protocol analyser for transcripts.
//!
//! Device flags and opening: [`fringe_rig::open`]; the analyser: [`fringe_rig::analyse`].

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::Subcommand;
use fringe_protocol::Message;
use fringe_protocol::prelude::*;
use fringe_rig::analyse::analyse;
use fringe_rig::control::{Info, LedArgs, TriggerArgs, TriggerSettings, send};
use fringe_rig::open::{DeviceArgs, DeviceKind, open_device};
use fringe_rig::sequence::SequenceArgs;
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
    Sequence(SequenceArgs),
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

/// `fringe dlp decode`.
#[derive(Debug, clap::Args)]
struct DecodeArgs {
    /// Transcript in the shared JSON Lines format.
    file: PathBuf,
    /// Print only problems and the summary.
    #[arg(long, short)]
    quiet: bool,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        use DlpCommand as C;
        let stop: Message = PatternDisplay::Stop.into();
        let (a, msgs): (Simple, Vec<Message>) = match self.command {
            C::Info(a) => return info(&a.device),
            C::Led(a) => return led(&a),
            C::Trigger(a) => return trigger(&a),
            C::Decode(a) => return decode(&a.file, a.quiet),
            C::Sequence(c) => return sequence(&c),
            C::Selftest(a) => return selftest(&a.device),
            C::Standby(a) => (a, vec![stop, PowerControl::Standby.into()]),
            C::Wake(a) => (a, vec![PowerControl::Normal.into()]),
            C::Video(a) => (a, vec![stop, DisplayMode::Video.into()]),
            C::Pattern(a) => (a, vec![stop, DisplayMode::Pattern.into()]),
            C::Start(a) => (a, vec![PatternDisplay::Start.into()]),
            C::Stop(a) => (a, vec![stop]),
            C::Pause(a) => (a, vec![PatternDisplay::Pause.into()]),
            C::Reset(a) => (a, vec![SoftwareReset.into()]),
        };
        let reset = matches!(msgs.as_slice(), [Message::SoftwareReset(_)]);
        send(&a.device, &msgs)?;
        if reset {
            println!("reset sent: the projector reboots (allow a few seconds)");
        }
        Ok(())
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

fn info(args: &DeviceArgs) -> anyhow::Result<()> {
    let info = Info::read(&mut open_device(args)?)?;
    print!("{info}");
    Ok(())
}

fn led(a: &LedArgs) -> anyhow::Result<()> {
    Ok(send(&a.device, &a.messages()?)?)
}

fn trigger(a: &TriggerArgs) -> anyhow::Result<()> {
    let msgs = a.messages()?;
    if msgs.is_empty() {
        print!("{}", TriggerSettings::read(&mut open_device(&a.device)?)?);
        return Ok(());
    }
    Ok(send(&a.device, &msgs)?)
}

/// `fringe dlp sequence`: plan, print, validate offline, write the composites (with
/// `--capture`) and send in the device's order (PROTOCOL.md §3.5; `fringe_rig::sequence`).
fn sequence(cmd: &SequenceArgs) -> anyhow::Result<()> {
    let resolved = cmd.resolve()?;
    print!("{}", cmd.describe(&resolved)?);
    cmd.check_sendable(&resolved)?;
    if let Some(dir) = cmd.composites_dir() {
        for (stem, chunk) in cmd.write_composites(&resolved, &dir)? {
            println!("wrote {}.bmp and .png ({chunk} patterns)", stem.display());
        }
    }
    if cmd.plan_only {
        return Ok(());
    }
    let sent = cmd.send(&resolved.plan)?;
    if let Some(s) = sent.tightest {
        println!("image loads measured on the device (0x1A3A): tightest {s}");
    }
    let status = sent.status;
    println!(
        "device validation: status 0x{:02x}{}; sequence started",
        status.0,
        status.reasons().map(|r| format!(", {r}")).collect::<String>()
    );
    Ok(())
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
