//! `fringe firmware`: inspect, extract, create, build and flash DLP LightCrafter 4500 firmware
//! images (format: `fringe_firmware::image`, flashing: `fringe_rig::flash`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use fringe_firmware::folder::{PatternFolder, QUANTISATION};
use fringe_firmware::image::info::{describe, sector_summary};
use fringe_firmware::image::layout::SECTOR_SIZE;
use fringe_firmware::image::recipe::{self, NewSplash, Recipe};
use fringe_firmware::image::sanity::{Finding, check_plausible as check_plausible_image};
use fringe_firmware::image::splash::{PATTERN_HEIGHT, PATTERN_WIDTH, brg_to_rgb_in_place};
use fringe_firmware::image::synthetic::{SyntheticOptions, minimal_image};
use fringe_firmware::image::{
    self, Composite, Compression, CompressionChoice, FlashImage, SplashLayout,
};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, Trigger, plan};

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
            FirmwareCommand::New(a) => a.run(),
            FirmwareCommand::Build(a) => a.run(),
            FirmwareCommand::Flash(a) => a.run(),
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

/// Validates a default sequence with the rules of `fringe dlp sequence` (the sequencer's own
/// validate): an error refuses the build, a warning is printed.
fn check_default_sequence(p: &SequencePlan) -> anyhow::Result<()> {
    let v = fringe_firmware::sequence::validate::validate(p);
    if !v.is_ok() {
        let first = v.findings.first().map(|f| f.to_string()).unwrap_or_default();
        bail!(
            "refusing to build: the default sequence fails offline validation (status 0x{:02x}): {first}",
            v.status.0
        );
    }
    for f in &v.findings {
        eprintln!("warning: default sequence: {f}");
    }
    Ok(())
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

/// Reads a 24-bit image file (PNG/BMP) as stored-order B,R,G bytes.
fn read_rgb_image(path: &Path) -> anyhow::Result<(u16, u16, Vec<u8>)> {
    let img = ::image::open(path).with_context(|| format!("reading {}", path.display()))?;
    let rgb = img.to_rgb8();
    let (w, h) = rgb.dimensions();
    if (w, h) != (PATTERN_WIDTH as u32, PATTERN_HEIGHT as u32) {
        bail!(
            "{}: {w}x{h}, splash images must be {PATTERN_WIDTH}x{PATTERN_HEIGHT}",
            path.display()
        );
    }
    let mut px = rgb.into_raw();
    image::splash::rgb_to_brg_in_place(&mut px);
    Ok((w as u16, h as u16, px))
}

/// Vertical cosine stripes (period 36 px) in all 24 planes: the default splash image of `new`.
fn default_splash() -> Vec<u8> {
    let w = PATTERN_WIDTH as usize;
    let row: Vec<u8> = (0..w)
        .flat_map(|x| {
            let v = 127.5 + 127.5 * (2.0 * std::f64::consts::PI * x as f64 / 36.0).cos();
            [v.round() as u8; 3]
        })
        .collect();
    row.repeat(PATTERN_HEIGHT as usize)
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CompressionArg {
    /// Smallest valid: 4-line, else RLE if smaller, else none.
    Auto,
    /// Uncompressed.
    None,
    /// Run-length encoded.
    Rle,
    /// First four lines only (image must repeat every 4 lines).
    #[value(name = "4line")]
    FourLine,
}

impl CompressionArg {
    fn choice(self) -> CompressionChoice {
        match self {
            CompressionArg::Auto => CompressionChoice::Auto,
            CompressionArg::None => CompressionChoice::Force(Compression::None),
            CompressionArg::Rle => CompressionChoice::Force(Compression::Rle),
            CompressionArg::FourLine => CompressionChoice::Force(Compression::FourLine),
        }
    }
}

#[derive(Debug, clap::Args)]
struct NewArgs {
    /// Output image.
    out: PathBuf,
    /// Splash images (912x1140 PNG/BMP, 24-bit); default: one image of vertical stripes.
    #[arg(long = "splash")]
    splash: Vec<PathBuf>,
    /// Size of the placeholder application code. 256 gives a ~170 KiB image; 1276416 puts the
    /// splash block at 0x15F170, near where TI's v4.4 image has it (0x15EFD0), for realistic
    /// flash times.
    #[arg(long, default_value_t = 256)]
    app_code_bytes: usize,
    /// Compression of the splash images.
    #[arg(long, value_enum, default_value = "auto")]
    compression: CompressionArg,
}

impl NewArgs {
    fn run(self) -> anyhow::Result<()> {
        if self.app_code_bytes > 16 * 1024 * 1024 {
            bail!("--app-code-bytes {} is above the 16 MiB limit", self.app_code_bytes);
        }
        let mut pixels = Vec::new();
        if self.splash.is_empty() {
            pixels.push(default_splash());
        }
        for p in &self.splash {
            pixels.push(read_rgb_image(p)?.2);
        }
        let comps: Vec<Composite> = pixels
            .iter()
            .map(|p| Composite::from_brg(PATTERN_WIDTH, PATTERN_HEIGHT, p))
            .collect::<Result<_, _>>()?;
        let opts = SyntheticOptions { app_code_len: self.app_code_bytes, ..Default::default() };
        let bytes = minimal_image(&opts, &comps, self.compression.choice())?;
        image::write_atomic(&self.out, &bytes)
            .with_context(|| format!("writing {}", self.out.display()))?;
        println!(
            "{}: synthetic image, {} bytes, {} splash images",
            self.out.display(),
            bytes.len(),
            comps.len()
        );
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LayoutArg {
    /// On the flash's 128 KiB erase sectors, so a differential flash of a one-image change
    /// rewrites as few sectors as possible. The splash block moves to the next sector
    /// boundary when the 0xFF padding that needs is smaller than the base-image data it would
    /// share that sector with. No image spans more sectors than its size needs (one that fits
    /// in a sector never straddles a boundary). Gaps hold 0xFF; a full flash sends them, a
    /// differential one skips runs of 4 KiB or more.
    Sectors,
    /// TI's builder: the splash block stays where the base has it, images back to back.
    Packed,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum TriggerArg {
    /// Internal timer.
    Internal,
    /// TRIG_IN_1 rising edge.
    ExternalPositive,
    /// TRIG_IN_1 falling edge.
    ExternalNegative,
    /// Video-port VSYNC.
    Vsync,
}

#[derive(Debug, clap::Args)]
struct BuildArgs {
    /// Base image (TI's DLPR350PROM_v4.4.0.bin, or one from `fringe firmware new`).
    #[arg(long)]
    base: PathBuf,
    /// Pattern folder from `fringe patterns` (capture.toml + pattern PNGs): packed into
    /// composites at --bit-depth, and the default sequence set to show them.
    #[arg(long, conflicts_with = "images")]
    capture: Option<PathBuf>,
    /// 24-bit composite or plain images (912x1140 PNG/BMP), stored as they are.
    #[arg(long, num_args = 1..)]
    images: Vec<PathBuf>,
    /// Bit depth of the patterns (1–8) with --capture.
    #[arg(long, default_value_t = 8)]
    bit_depth: u8,
    /// Index of the first splash image to replace (later ones are appended past the end).
    #[arg(long, default_value_t = 0)]
    first_image: u8,
    /// Drop the base image's splash images after the new ones.
    #[arg(long)]
    drop_others: bool,
    /// Exposure per pattern (µs) of the default sequence; needed with --capture.
    #[arg(long)]
    exposure_us: Option<u32>,
    /// Frame period (µs); default: the exposure (internal trigger) or exposure + 230.
    #[arg(long)]
    period_us: Option<u32>,
    /// Trigger of the default sequence.
    #[arg(long, value_enum, default_value = "internal")]
    trigger: TriggerArg,
    /// Play the sequence once instead of repeating.
    #[arg(long)]
    once: bool,
    /// Do not start the sequence at power-up (DEFAULT.AUTOSTART 0).
    #[arg(long)]
    no_autostart: bool,
    /// Compression of the new splash images.
    #[arg(long, value_enum, default_value = "auto")]
    compression: CompressionArg,
    /// Placement of the splash images in flash (the padding is printed).
    #[arg(long, value_enum, default_value = "sectors")]
    layout: LayoutArg,
    /// Output image.
    #[arg(long)]
    out: PathBuf,
}

impl BuildArgs {
    /// Refuses, before any image is read or encoded, a build whose splash images would not fit
    /// the flash's splash table.
    fn check_splash_count(&self, depth: BitDepth) -> anyhow::Result<()> {
        let patterns = match &self.capture {
            Some(dir) => PatternFolder::open(dir)?.files().len(),
            None => 0,
        };
        let per = depth.patterns_per_image() as usize;
        let planned = self.images.len() + patterns.div_ceil(per);
        let last = self.first_image as usize + planned;
        if last > image::MAX_SPLASH {
            bail!(
                "{planned} new splash images from --first-image {} would end at image {last}; \
                 the splash table holds at most {} images",
                self.first_image,
                image::MAX_SPLASH
            );
        }
        Ok(())
    }

    /// The default sequence of `count` patterns of `depth`, planned and validated.
    fn default_sequence(
        &self,
        count: usize,
        depth: BitDepth,
        exposure: u32,
    ) -> anyhow::Result<SequencePlan> {
        let mut req = PlanRequest::new(count, depth, exposure);
        req.image_start = self.first_image;
        req.period_us = self.period_us;
        req.repeat = !self.once;
        req.trigger = match self.trigger {
            TriggerArg::Internal => Trigger::Internal,
            TriggerArg::ExternalPositive => Trigger::ExternalPositive,
            TriggerArg::ExternalNegative => Trigger::ExternalNegative,
            TriggerArg::Vsync => Trigger::Vsync,
        };
        let p: SequencePlan = plan(&req).context("planning the default sequence")?;
        check_default_sequence(&p)?;
        Ok(p)
    }

    fn run(self) -> anyhow::Result<()> {
        let base = load(&self.base)?;
        let img = parse(&self.base, &base)?;
        let depth = BitDepth::new(self.bit_depth)
            .with_context(|| format!("--bit-depth {} is outside 1..=8", self.bit_depth))?;
        self.check_splash_count(depth)?;
        let mut splash = Vec::new();
        let mut pattern_count = 0;
        if let Some(dir) = &self.capture {
            let folder = PatternFolder::open(dir)?;
            pattern_count = folder.files().len();
            splash
                .extend(folder.composites(depth, QUANTISATION)?.into_iter().map(NewSplash::Planes));
        }
        for p in &self.images {
            splash.push(NewSplash::Brg(read_rgb_image(p)?.2));
        }
        if splash.is_empty() && self.exposure_us.is_none() {
            bail!("nothing to build: give --capture DIR or --images FILE…");
        }
        let first = self.first_image as usize;
        let have = img.splash_block().count as usize;
        if first > have {
            bail!("--first-image {first}: the base image has only {have} splash images");
        }
        if self.capture.is_some() && self.exposure_us.is_none() {
            bail!("--capture needs --exposure-us for the default sequence");
        }
        let count = if pattern_count > 0 {
            pattern_count
        } else {
            splash.len() * depth.patterns_per_image() as usize
        };
        let startup = match self.exposure_us {
            Some(exposure) => {
                Some((self.default_sequence(count, depth, exposure)?, !self.no_autostart))
            }
            None => None,
        };
        let recipe = Recipe {
            layout: match self.layout {
                LayoutArg::Sectors => SplashLayout::LIGHTCRAFTER,
                LayoutArg::Packed => SplashLayout::Packed,
            },
            first_image: first,
            splash,
            compression: self.compression.choice(),
            drop_others: self.drop_others,
            startup,
        };
        let built = recipe::build(&img, &recipe)?;
        for (i, comp) in built.compressions.iter().enumerate() {
            println!("splash image {}: {}", first + i, comp.name());
        }
        if let Some((p, _)) = &recipe.startup {
            println!(
                "default sequence: {} patterns of {} bit from images {}…, exposure {} µs, period {} µs",
                count,
                depth.bits(),
                self.first_image,
                p.exposure_us,
                p.period_us
            );
        }
        let out = built.bytes;
        // Check what we wrote parses back.
        let built = FlashImage::parse(&out).context("internal: the built image does not parse")?;
        image::write_atomic(&self.out, &out)
            .with_context(|| format!("writing {}", self.out.display()))?;
        println!("{}: {} bytes", self.out.display(), out.len());
        let moved = built.splash_block().offset as u64 - img.splash_block().offset as u64;
        let u = built.sector_use(SECTOR_SIZE.try_into()?);
        let padding = moved + u.padding_between;
        println!(
            "layout {}: splash block @0x{:X}{}; {padding} bytes of 0xFF padding ({moved} before the splash block, {} between images: ~{} ms of link time in a full flash; a differential one skips runs of 4 KiB or more)",
            match self.layout {
                LayoutArg::Sectors => "sectors",
                LayoutArg::Packed => "packed",
            },
            u.block_offset,
            if moved > 0 {
                format!(" (moved from 0x{:X} to a sector boundary)", img.splash_block().offset)
            } else {
                String::new()
            },
            u.padding_between,
            padding.div_ceil(64)
        );
        println!("  {}", sector_summary(&u));
        Ok(())
    }
}

/// `fringe firmware flash`: PROTOCOL.md §5 through `fringe_rig::flash`. On a device (or the
/// emulator) the default is differential (only sectors whose device checksums differ are
/// rewritten; TI's full sequence when they all differ); `--full` sends TI's upload routine
/// message for message. A dry run records TI's full upload sequence; differential flashing
/// needs the device's checksums (`--dry-run --differential` takes them from the emulator
/// model, an erased flash unless `--emulator-flash` preloads one).
mod flash {
    use std::path::PathBuf;
    use std::time::Instant;

    use anyhow::Context;
    use clap::ValueEnum;
    use fringe_firmware::image;
    use fringe_protocol::{Device, Transport};
    use fringe_rig::Emulator;
    use fringe_rig::flash::{
        FlashMode, FlashOptions, FlashProgress, FlashReport, FlashTiming, Phase, check_image, flash,
    };
    use fringe_rig::transport::Recorder;

    use super::Finding;
    use indicatif::{ProgressBar, ProgressStyle};

    use fringe_rig::open::{DeviceArgs, DeviceKind, open_transport};

    #[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
    enum Waits {
        /// TI's waits on the real device and in a dry run (recorded as `delay` records, they
        /// cost no time there), none on the emulator.
        Auto,
        /// TI's waits (5 s after entering programming mode, 5 s close→open, 5 s after open,
        /// 1 s after the flash IDs, 5 s after exit, 5 s close→open).
        Ti,
        /// No waits.
        None,
    }

    /// Arguments of `fringe firmware flash`.
    #[derive(Debug, clap::Args)]
    pub struct FlashArgs {
        /// Firmware image to flash (whole flash image; the first 128 KiB, the bootloader
        /// region, are never written).
        image: PathBuf,
        /// Erase and write every sector (TI's routine message for message) instead of only
        /// the sectors whose device checksums differ. The default of --dry-run.
        #[arg(long)]
        full: bool,
        /// Compare sector checksums with the device and rewrite only the sectors that
        /// differ: the default on a device. A dry run records TI's full upload sequence;
        /// differential flashing needs the device's checksums, so with --dry-run this flag
        /// asks for it explicitly (the checksums then come from the emulator model).
        #[arg(long, conflicts_with_all = ["full", "verify_only"])]
        differential: bool,
        /// Only compare the device's flash with IMAGE; nothing is erased or written.
        #[arg(long, conflicts_with = "full")]
        verify_only: bool,
        /// Stay in programming mode at the end (no 0x0030 exit).
        #[arg(long)]
        no_exit: bool,
        /// Re-enumeration waits.
        #[arg(long, value_enum, default_value = "auto")]
        waits: Waits,
        /// Emulator: write its flash contents (first IMAGE-length bytes) to FILE afterwards.
        #[arg(long, value_name = "FILE")]
        emulator_flash_out: Option<PathBuf>,
        #[command(flatten)]
        device: DeviceArgs,
    }

    /// Progress bar: bytes, rate, time left.
    struct Bar {
        bar: Option<ProgressBar>,
    }

    impl FlashProgress for Bar {
        fn begin(&mut self, phase: Phase, total: u64) {
            if let Some(b) = self.bar.take() {
                b.finish_and_clear();
            }
            let (name, template) = match phase {
                Phase::Comparing => (
                    "comparing",
                    "{msg:>11} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} {eta} left",
                ),
                Phase::Erasing => {
                    ("erasing", "{msg:>11} [{bar:40}] {pos}/{len} sectors {eta} left")
                }
                Phase::Downloading => (
                    "downloading",
                    "{msg:>11} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} {eta} left",
                ),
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

    fn run_on<T: Transport>(
        dev: &mut Device<T>,
        image: &[u8],
        opts: &FlashOptions,
    ) -> anyhow::Result<FlashReport>
    where
        T::Error: std::error::Error + Send + Sync + 'static,
    {
        let mut bar = Bar { bar: None };
        let r = flash(dev, image, opts, &mut bar);
        drop(bar);
        Ok(r?)
    }

    /// The throughput lines of an emulator run (virtual clock: 1 ms per 64-byte report).
    pub(super) fn figures(r: &FlashReport, virtual_ms: u64) -> String {
        let link = r.bytes_downloaded.div_ceil(64);
        let erase = r.sectors_erased as u64 * fringe_rig::emulator::ERASE_MS;
        let mut s = format!(
            "emulator virtual time {virtual_ms} ms for {} downloaded bytes; link limit = downloaded bytes / 64 B per ms = {link} ms",
            r.bytes_downloaded
        );
        if link > 0 {
            s += &format!(" (x{:.3})", virtual_ms as f64 / link as f64);
        }
        if erase > 0 {
            s += &format!(
                "; + modelled erase busy {erase} ms ({} sectors) = {} ms (x{:.3})",
                r.sectors_erased,
                link + erase,
                virtual_ms as f64 / (link + erase) as f64
            );
        }
        s
    }

    impl FlashArgs {
        /// Runs the flash.
        pub fn run(self) -> anyhow::Result<()> {
            let bytes = image::read_image(&self.image)
                .with_context(|| format!("reading {}", self.image.display()))?;
            // Refuse a bad image before any device is opened.
            let check = check_image::<std::convert::Infallible>(&bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", self.image.display()))?;
            self.device.check_outputs(&[&self.image])?;
            let parsed = super::FlashImage::parse(&bytes).with_context(|| {
                format!("{} is not a valid firmware image", self.image.display())
            })?;
            super::check_plausible(&self.image, &parsed, Finding::blocks_flashing)?;
            // The emulator as the device: no waits (it re-enumerates at once; its virtual
            // clock measures the link). A dry run records TI's waits (virtual time).
            let emulator = !self.device.dry_run && self.device.device == DeviceKind::Emulator;
            let timing = match (self.waits, emulator) {
                (Waits::Ti, _) | (Waits::Auto, false) => FlashTiming::ti(),
                _ => FlashTiming::none(),
            };
            // A dry run has no device checksums to compare: TI's full sequence unless asked.
            let mode = if self.full {
                FlashMode::Full
            } else if self.verify_only {
                FlashMode::VerifyOnly
            } else if self.differential || !self.device.dry_run {
                FlashMode::Differential
            } else {
                FlashMode::Full
            };
            let opts =
                FlashOptions { mode, timing, exit: !self.no_exit, ..FlashOptions::default() };
            println!(
                "{}: {} bytes, {} splash images; {:?} flash",
                self.image.display(),
                check.len,
                check.splash_count,
                mode
            );
            let start = Instant::now();
            if self.device.device == DeviceKind::Emulator && !self.device.dry_run {
                // Keep the emulator at hand for its virtual clock and flash contents.
                let emu = self.device.emulator()?;
                let finish = |emu: &Emulator, r: &FlashReport| -> anyhow::Result<()> {
                    println!("{r}");
                    println!("{}", figures(r, emu.elapsed_ms()));
                    if let Some(out) = &self.emulator_flash_out {
                        image::write_atomic(out, &emu.flash().to_vec(0, bytes.len()))
                            .with_context(|| format!("writing {}", out.display()))?;
                        println!("emulator flash written to {}", out.display());
                    }
                    Ok(())
                };
                match &self.device.record {
                    Some(path) => {
                        let mut rec = Recorder::create(
                            emu,
                            path,
                            "fringe firmware flash",
                            "synthetic: fringe DLPC350 emulator",
                            true,
                        )
                        .with_context(|| format!("creating {}", path.display()))?;
                        let r = {
                            let mut dev = Device::new(&mut rec);
                            dev.set_timeout_ms(self.device.timeout_ms);
                            run_on(&mut dev, &bytes, &opts)?
                        };
                        rec.finish()?;
                        finish(rec.inner(), &r)?;
                    }
                    None => {
                        let mut emu = emu;
                        let r = {
                            let mut dev = Device::new(&mut emu);
                            dev.set_timeout_ms(self.device.timeout_ms);
                            run_on(&mut dev, &bytes, &opts)?
                        };
                        finish(&emu, &r)?;
                    }
                }
            } else {
                let mut dev = Device::new(open_transport(&self.device)?);
                dev.set_timeout_ms(self.device.timeout_ms);
                let r = run_on(&mut dev, &bytes, &opts)?;
                println!("{r}");
                if let Some(path) = &self.device.transcript {
                    println!("transcript (dry run, nothing sent): {}", path.display());
                }
            }
            println!("done in {:.1} s", start.elapsed().as_secs_f64());
            Ok(())
        }
    }
}
