//! `fringe`: structured-light 3D measurement with a DLP LightCrafter 4500, a camera and a
//! turntable. A thin binary over the libraries: each subcommand lives in `cmd/<verb>.rs`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod term;

/// fringe: fringe-projection 3D scanning toolchain (patterns, projector, simulator, reconstruction).
#[derive(Debug, Parser)]
#[command(name = "fringe", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Generate fringe patterns (PNG) and their capture.toml.
    Patterns(cmd::patterns::Cmd),
    /// Render a capture on the virtual rig, with ground truth.
    Simulate(cmd::simulate::Cmd),
    /// Estimate a rig.toml from a calibration folder (or a simulated one with --rig sim).
    Calibrate(cmd::calibrate::Cmd),
    /// Decode a capture folder to phase, modulation, mask, depth and a point cloud.
    Reconstruct(cmd::reconstruct::Cmd),
    /// Errors of a reconstruction against its simulated capture's ground truth.
    Eval(cmd::eval::Cmd),
    /// The main job on the built-in simulated rig: simulate, reconstruct, report errors.
    Demo(cmd::demo::Cmd),
    /// Benchmarks of the decoders.
    Bench(cmd::bench::Cmd),
    /// Write the teaching report (HTML + PNG panels) of a reconstruction.
    Report(cmd::report::Cmd),
    /// Talk to the DLPC350 projector (or its emulator).
    Dlp(cmd::dlp::Cmd),
    /// Build, inspect and flash DLP4500 firmware images.
    Firmware(cmd::firmware::Cmd),
    /// Drive the turntable controller: home, goto DEG, status.
    Turntable(cmd::turntable::Cmd),
    /// The measurement studio: a local web interface (live view, methods, scans, 3-D view).
    Studio(cmd::studio::Cmd),
    /// Hardware-triggered synchronized capture into a capture folder (resumable).
    Capture(cmd::capture::Cmd),
    /// Capture and reconstruct in one go (`--rig sim`: the built-in virtual rig).
    Scan(cmd::scan::Cmd),
    /// List connected projectors, cameras and serial ports, with their [devices] lines.
    Devices(cmd::devices::Cmd),
    /// Set up the machine (udev rules for the projector, cameras and turntable).
    Setup(cmd::setup::Cmd),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Patterns(c) => c.run(),
        Command::Simulate(c) => c.run(),
        Command::Calibrate(c) => c.run(),
        Command::Reconstruct(c) => c.run(),
        Command::Eval(c) => c.run(),
        Command::Demo(c) => c.run(),
        Command::Bench(c) => c.run(),
        Command::Report(c) => c.run(),
        Command::Dlp(c) => c.run(),
        Command::Firmware(c) => c.run(),
        Command::Turntable(c) => c.run(),
        Command::Studio(c) => c.run(),
        Command::Capture(c) => c.run(),
        Command::Scan(c) => c.run(),
        Command::Devices(c) => c.run(),
        Command::Setup(c) => c.run(),
    }
}

/// Restores the default action of SIGPIPE (Rust ignores it), so that output piped into a
/// reader that stops early (`fringe bench | head -3`) ends the process quietly, like any Unix
/// tool, instead of making `println!` panic on the closed pipe.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The error chain on one line, `outer: inner: ...`, without repeating itself: a cause whose text
/// the line already holds is left out, and an inner message that starts with the outer one's
/// last part (`capture.toml: capture.toml: ...`) is not repeated.
fn chain_text(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        // An OS error's text may already be in the line without its " (os error N)" suffix.
        let bare = text.find(" (os error ").map_or(text.as_str(), |i| &text[..i]);
        if line.contains(bare) {
            continue;
        }
        if line.is_empty() {
            line = text;
        } else if let Some(rest) = text.strip_prefix(&line) {
            line.push_str(rest);
        } else {
            let last = line.rsplit(": ").next().unwrap_or_default().to_owned();
            match text.strip_prefix(&format!("{last}: ")) {
                Some(rest) if !last.is_empty() => line = format!("{line}: {rest}"),
                _ => line = format!("{line}: {text}"),
            }
        }
    }
    line
}

fn main() -> ExitCode {
    #[cfg(unix)]
    default_sigpipe();
    let cli = Cli::parse();
    // A transcript a dropped recorder could not write is an error too.
    let result = run(cli).and_then(|()| Ok(fringe_rig::transport::record::check_dropped()?));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // A closed pipe (e.g. `fringe dlp decode x | head`) is not an error.
            if err.chain().any(|e| {
                e.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {}", chain_text(&err));
            if let Err(e) = fringe_rig::transport::record::check_dropped() {
                eprintln!("error: {e}");
            }
            ExitCode::from(2)
        }
    }
}
