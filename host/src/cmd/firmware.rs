//! `fringe firmware`: inspect, extract, create, build and flash DLP LightCrafter 4500 firmware
//! images (format: `fringe_firmware::image`, flashing: `fringe_rig::flash`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Subcommand;
use fringe_firmware::build::{BuildArgs, NewArgs};
use fringe_firmware::image::info::describe;
use fringe_firmware::image::sanity::{Finding, check_plausible as check_plausible_image};
use fringe_firmware::image::splash::brg_to_rgb_in_place;
use fringe_firmware::image::{self, FlashImage};

/// Arguments of `fringe firmware`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    #[command(subcommand)]
    command: FirmwareCommand,
}

#[derive(Debug, Subcommand)]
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
            FirmwareCommand::Info(a) => a.run(),
            FirmwareCommand::Extract(a) => a.run(),
            FirmwareCommand::New(a) => new(&a),
            FirmwareCommand::Build(a) => build(&a),
            FirmwareCommand::Flash(a) => flash::run(&a),
        }
    }
}

fn load(path: &Path) -> anyhow::Result<Vec<u8>> {
    image::read_image(path).with_context(|| format!("reading {}", path.display()))
}

fn parse<'a>(path: &Path, bytes: &'a [u8]) -> anyhow::Result<FlashImage<'a>> {
    FlashImage::parse(bytes)
        .with_context(|| format!("{} is not a valid firmware image", path.display()))
}

/// Prints the plausibility findings of `img` as warnings and fails on the first one that
/// `fatal` rejects (see `fringe_firmware::image::sanity`).
pub fn check_plausible(
    path: &Path,
    img: &FlashImage<'_>,
    fatal: fn(&Finding) -> bool,
) -> anyhow::Result<()> {
    let mut first_fatal = None;
    check_plausible_image(img, |f| {
        if fatal(&f) {
            first_fatal.get_or_insert(f);
        } else {
            eprintln!("warning: {}: {f}", path.display());
        }
    });
    match first_fatal {
        Some(f) => bail!("{}: {f}", path.display()),
        None => Ok(()),
    }
}

#[derive(Debug, clap::Args)]
struct InfoArgs {
    /// Firmware image (.bin).
    image: PathBuf,
}

impl InfoArgs {
    fn run(self) -> anyhow::Result<()> {
        let bytes = load(&self.image)?;
        let img = parse(&self.image, &bytes)?;
        print!("{}", describe(&img));
        check_plausible(&self.image, &img, Finding::is_error)
    }
}

#[derive(Debug, clap::Args)]
struct ExtractArgs {
    /// Firmware image (.bin).
    image: PathBuf,
    /// Output folder (created if missing); files `splash_NNN.png`.
    dir: PathBuf,
}

fn encode_png(width: u32, height: u32, rgb: Vec<u8>) -> anyhow::Result<Vec<u8>> {
    let buf = ::image::RgbImage::from_raw(width, height, rgb).context("image buffer size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, ::image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

impl ExtractArgs {
    fn run(self) -> anyhow::Result<()> {
        let bytes = load(&self.image)?;
        let img = parse(&self.image, &bytes)?;
        check_plausible(&self.image, &img, Finding::is_error)?;
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let mut n = 0;
        for b in img.blobs() {
            let mut px = vec![0u8; b.header.decoded_len()];
            b.decode_into(&mut px)?;
            brg_to_rgb_in_place(&mut px);
            let png = encode_png(b.header.width as u32, b.header.height as u32, px)?;
            let path = self.dir.join(format!("splash_{:03}.png", b.index));
            image::write_atomic(&path, &png)
                .with_context(|| format!("writing {}", path.display()))?;
            println!(
                "{}: {}x{}, {}",
                path.display(),
                b.header.width,
                b.header.height,
                b.header.compression.name()
            );
            n += 1;
        }
        println!("{n} splash images written to {}", self.dir.display());
        Ok(())
    }
}

fn new(a: &NewArgs) -> anyhow::Result<()> {
    let (len, count) = a.run()?;
    println!("{}: synthetic image, {len} bytes, {count} splash images", a.out.display());
    Ok(())
}

fn build(a: &BuildArgs) -> anyhow::Result<()> {
    let mut warnings = Vec::new();
    let built = a.run(&mut warnings);
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    print!("{}", built?);
    Ok(())
}

/// `fringe firmware flash` (`fringe_rig::flash_args`), with a progress bar.
mod flash {
    use std::time::Instant;

    use fringe_rig::flash::{FlashProgress, Phase};
    use indicatif::{ProgressBar, ProgressStyle};

    pub use fringe_rig::flash_args::FlashArgs;

    /// Progress bar: bytes, rate, time left.
    #[derive(Default)]
    struct Bar {
        bar: Option<ProgressBar>,
    }

    impl FlashProgress for Bar {
        fn begin(&mut self, phase: Phase, total: u64) {
            if let Some(b) = self.bar.take() {
                b.finish_and_clear();
            }
            let bytes = "{msg:>11} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} {eta} left";
            let (name, template) = match phase {
                Phase::Comparing => ("comparing", bytes),
                Phase::Erasing => {
                    ("erasing", "{msg:>11} [{bar:40}] {pos}/{len} sectors {eta} left")
                }
                Phase::Downloading => ("downloading", bytes),
                Phase::Verifying => ("verifying", "{msg:>11} {spinner}"),
            };
            let b = ProgressBar::new(total);
            if let Ok(style) = ProgressStyle::with_template(template) {
                b.set_style(style.progress_chars("=> "));
            }
            b.set_message(name);
            self.bar = Some(b);
        }
        fn advance(&mut self, n: u64) {
            if let Some(b) = &self.bar {
                b.inc(n);
            }
        }
        fn note(&mut self, text: &str) {
            match &self.bar {
                Some(b) => b.println(text),
                None => eprintln!("{text}"),
            }
        }
    }

    impl Drop for Bar {
        fn drop(&mut self) {
            if let Some(b) = self.bar.take() {
                b.finish_and_clear();
            }
        }
    }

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
        let done = args.run(&image.bytes, &mut Bar::default())?;
        print!("{done}");
        println!("done in {:.1} s", start.elapsed().as_secs_f64());
        Ok(())
    }
}
