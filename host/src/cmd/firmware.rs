//! `fringe firmware`: inspect, extract, create, build and flash DLP LightCrafter 4500 firmware
//! images (format: `fringe_firmware::image`, flashing: `fringe_rig::flash`).

use fringe_firmware::build::{BuildArgs, NewArgs};
use fringe_firmware::inspect::{ExtractArgs, InfoArgs};

/// Arguments of `fringe firmware`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    #[command(subcommand)]
    command: FirmwareCommand,
}

#[derive(Debug, clap::Subcommand)]
enum FirmwareCommand {
    /// Print versions, flash table, splash images (size, compression) and the default sequence.
    Info(InfoArgs),
    /// Write every splash image of IMAGE as PNG into DIR.
    Extract(ExtractArgs),
    /// Make a minimal synthetic image following the documented layout (for the emulator).
    New(NewArgs),
    /// Build a new image from a base image, patterns or composites, and a default sequence;
    /// splash images are laid out on the flash's erase sectors (see --layout).
    Build(BuildArgs),
    /// Flash an image to the projector (or the emulator): differential, verified, resumable.
    Flash(flash::FlashArgs),
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            FirmwareCommand::Info(a) => info(&a),
            FirmwareCommand::Extract(a) => extract(&a),
            FirmwareCommand::New(a) => new(&a),
            FirmwareCommand::Build(a) => build(&a),
            FirmwareCommand::Flash(a) => flash::run(&a),
        }
    }
}

/// Prints each warning on stderr.
fn warn(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

fn info(a: &InfoArgs) -> anyhow::Result<()> {
    let mut warnings = Vec::new();
    let checked = a.run(&mut warnings, |text| print!("{text}"));
    warn(&warnings);
    Ok(checked?)
}

fn extract(a: &ExtractArgs) -> anyhow::Result<()> {
    let mut warnings = Vec::new();
    let n = a.run(&mut warnings, |e| println!("{e}"));
    warn(&warnings);
    println!("{} splash images written to {}", n?, a.dir.display());
    Ok(())
}

fn new(a: &NewArgs) -> anyhow::Result<()> {
    let (len, count) = a.run()?;
    println!("{}: synthetic image, {len} bytes, {count} splash images", a.out.display());
    Ok(())
}

fn build(a: &BuildArgs) -> anyhow::Result<()> {
    let mut warnings = Vec::new();
    let built = a.run(&mut warnings);
    warn(&warnings);
    print!("{}", built?);
    Ok(())
}

/// `fringe firmware flash` (`fringe_rig::flash_args`), with a progress bar.
mod flash {
    use std::time::Instant;

    use crate::term::Bar;

    pub use fringe_rig::flash_args::FlashArgs;

    /// Runs the flash.
    pub fn run(args: &FlashArgs) -> anyhow::Result<()> {
        let image = args.prepare()?;
        for f in &image.warnings {
            eprintln!("warning: {}: {f}", args.image.display());
        }
        println!(
            "{}: {} bytes, {} splash images; {:?} flash",
            args.image.display(),
            image.check.len,
            image.check.splash_count,
            args.mode()
        );
        let start = Instant::now();
        let done = args.run(&image.bytes, &mut Bar::new())?;
        print!("{done}");
        println!("done in {:.1} s", start.elapsed().as_secs_f64());
        Ok(())
    }
}
