//! `fringe dlp sequence`: plan a pattern sequence, print it, validate it offline, send it in
//! the device's order (PROTOCOL.md §3.5), and with `--capture` write the composite images.
//!
//! Raw flags resolve to a validated [`SequencePlan`] before any device is opened: anything the
//! device would refuse is refused here with the reason, and no byte is sent.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::ValueEnum;
use fringe_firmware::folder::{PatternFolder, composite_rgb};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::{self, DMD_HEIGHT, DMD_WIDTH, images_needed};
use fringe_firmware::sequence::dither::Dither;
use fringe_firmware::sequence::loads::{check_loads, needs_loads};
use fringe_firmware::sequence::plan::{self, PlanRequest, SequencePlan, Trigger};
use fringe_firmware::sequence::send::{LutStyle, SendError, SendOptions, run};
use fringe_firmware::sequence::timing::{CameraTiming, WORST_CASE_IMAGE_LOAD_US, plan_camera};
use fringe_firmware::sequence::validate::{Validation, validate};
use fringe_protocol::command::pattern::PatternSource;
use fringe_protocol::lut::LedSelect;

/// Arguments of `fringe dlp sequence`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("patterns").required(true).args(["capture", "count"])))]
pub struct Cmd {
    /// Capture folder (`capture.toml` + 8-bit PNG patterns, from `fringe patterns`): its
    /// patterns are planned, and packed into 24-bit composites written as BMP and PNG.
    #[arg(long, value_name = "DIR")]
    capture: Option<PathBuf>,
    /// Number of patterns (already in flash), instead of --capture.
    #[arg(long, value_name = "N")]
    count: Option<usize>,
    /// Bit depth of every pattern, 1…8.
    #[arg(long, value_name = "B", value_parser = clap::value_parser!(u8).range(1..=8))]
    bit_depth: u8,
    /// Pattern exposure (µs).
    #[arg(long, value_name = "E")]
    exposure_us: u32,
    /// Frame period (µs); default: the exposure, or exposure + 230 µs when patterns wait for
    /// a trigger (room for the black fill), or what the camera needs.
    #[arg(long, value_name = "P")]
    period_us: Option<u32>,
    /// What advances the sequence.
    #[arg(long, value_enum)]
    trigger: TriggerArg,
    /// Where the bit planes come from.
    #[arg(long, value_enum)]
    source: SourceArg,
    /// LEDs lit during the patterns.
    #[arg(long, value_enum, default_value = "white")]
    led: LedArg,
    /// First flash image holding the patterns (patterns fill images K, K+1, … bit plane by
    /// bit plane in the device's order).
    #[arg(long, value_name = "K", default_value_t = 0)]
    image_start: u8,
    /// Repeat the sequence instead of playing it once.
    #[arg(long)]
    repeat: bool,
    /// Camera exposure (µs): plan period and TRIG_OUT_1 delay so that each camera exposure
    /// lies inside one pattern.
    #[arg(long, value_name = "C")]
    camera_exposure_us: Option<u32>,
    /// Explain how patterns pack into 24-bit images at each bit depth.
    #[arg(long)]
    explain: bool,

    /// Camera readout dead time after each exposure (µs), with --camera-exposure-us.
    #[arg(long, value_name = "US", default_value_t = 0, requires = "camera_exposure_us")]
    camera_readout_us: u32,
    /// Camera delay from trigger edge to exposure start (ns), with --camera-exposure-us.
    #[arg(long, value_name = "NS", default_value_t = 0, requires = "camera_exposure_us")]
    camera_trigger_delay_ns: u32,
    /// With an external trigger: only the first pattern waits for it.
    #[arg(long)]
    trigger_first_only: bool,
    /// Invert every pattern.
    #[arg(long)]
    invert: bool,
    /// Time to load one image from flash (µs) assumed by the plan printed before sending and
    /// by --plan-only, which warn when it cannot keep up (default: the 200 ms worst case).
    /// When sending, each image's load time is measured on the device (0x1A3A) and a plan
    /// whose loads cannot keep up is refused before it is configured.
    #[arg(long, value_name = "US", default_value_t = WORST_CASE_IMAGE_LOAD_US)]
    image_load_us: u32,
    /// How 8-bit patterns are reduced to lower depths (with --capture).
    #[arg(long, value_enum, default_value = "floyd-steinberg", conflicts_with = "count")]
    dither: DitherArg,
    /// Where the composites go (with --capture); default `DIR/composites`.
    #[arg(long, value_name = "DIR")]
    composites: Option<PathBuf>,
    /// Pattern-LUT messages: one bulk write (TI) or one per entry (pycrafter4500).
    #[arg(long, value_enum, default_value = "bulk")]
    lut_style: LutStyleArg,
    /// Send the image LUT in display order even with two entries (TI reverses them).
    #[arg(long)]
    no_ti_image_swap: bool,
    /// Send even when offline validation reports warnings (status bits 2–4).
    #[arg(long)]
    allow_warnings: bool,
    /// Plan, print and validate only; open no device.
    #[arg(long, conflicts_with = "dry_run")]
    plan_only: bool,
    #[command(flatten)]
    device: fringe_rig::open::DeviceArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TriggerArg {
    Internal,
    ExternalPositive,
    ExternalNegative,
    Vsync,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SourceArg {
    Flash,
    Video,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LedArg {
    None,
    Red,
    Green,
    Yellow,
    Blue,
    Magenta,
    Cyan,
    White,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DitherArg {
    Round,
    Ordered,
    FloydSteinberg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LutStyleArg {
    Bulk,
    PerEntry,
}

impl LedArg {
    fn select(self) -> LedSelect {
        match self {
            LedArg::None => LedSelect::NONE,
            LedArg::Red => LedSelect::RED,
            LedArg::Green => LedSelect::GREEN,
            LedArg::Yellow => LedSelect::YELLOW,
            LedArg::Blue => LedSelect::BLUE,
            LedArg::Magenta => LedSelect::MAGENTA,
            LedArg::Cyan => LedSelect::CYAN,
            LedArg::White => LedSelect::WHITE,
        }
    }
}

/// The resolved, validated sequence.
struct Resolved {
    plan: SequencePlan,
    validation: Validation,
    /// The pattern folder (with --capture).
    folder: Option<PatternFolder>,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let resolved = self.resolve()?;
        let mut out = String::new();
        self.print(&resolved, &mut out)?;
        print!("{out}");
        let v = &resolved.validation;
        if !v.is_ok() || (!self.allow_warnings && !v.is_clean()) {
            let first = v.findings.first().map(|f| f.to_string()).unwrap_or_default();
            bail!(
                "refusing to send: offline validation status 0x{:02x}: {first}{}",
                v.status.0,
                if v.is_ok() { " (use --allow-warnings to send anyway)" } else { "" }
            );
        }
        if let Some(dir) = &self.capture {
            let target = self.composites.clone().unwrap_or_else(|| dir.join("composites"));
            self.write_composites(&resolved, &target)?;
        }
        if self.plan_only {
            return Ok(());
        }
        self.send(&resolved.plan)
    }

    fn request(&self, count: usize, depth: BitDepth, period_us: Option<u32>) -> PlanRequest {
        PlanRequest {
            count,
            depth,
            image_start: self.image_start,
            trigger: match self.trigger {
                TriggerArg::Internal => Trigger::Internal,
                TriggerArg::ExternalPositive => Trigger::ExternalPositive,
                TriggerArg::ExternalNegative => Trigger::ExternalNegative,
                TriggerArg::Vsync => Trigger::Vsync,
            },
            trigger_first_only: self.trigger_first_only,
            source: match self.source {
                SourceArg::Flash => PatternSource::Flash,
                SourceArg::Video => PatternSource::VideoPort,
            },
            led: self.led.select(),
            exposure_us: self.exposure_us,
            period_us,
            repeat: self.repeat,
            invert: self.invert,
            insert_black: None,
            variable_exposure: false,
        }
    }

    /// Combinations clap cannot see: a value-dependent conflict, named with both options.
    fn check_combinations(&self) -> anyhow::Result<()> {
        if self.trigger_first_only && self.trigger == TriggerArg::Internal {
            bail!(
                "--trigger-first-only needs an external trigger; with --trigger internal no \
                 pattern waits for one"
            );
        }
        if self.count.is_some() && self.composites.is_some() {
            bail!(
                "--composites is where --capture's composites go; with --count nothing is written"
            );
        }
        Ok(())
    }

    fn resolve(&self) -> anyhow::Result<Resolved> {
        self.check_combinations()?;
        let depth = BitDepth::new(self.bit_depth)
            .with_context(|| format!("--bit-depth {} is outside 1…8", self.bit_depth))?;
        let folder = self.capture.as_deref().map(PatternFolder::open).transpose()?;
        let count = match (self.count, &folder) {
            (Some(n), None) => n,
            (None, Some(f)) => f.files().len(),
            _ => bail!("give exactly one of --capture DIR and --count N"),
        };
        if self.capture.is_some() && self.source == SourceArg::Video {
            bail!("--capture writes flash composites; it needs --source flash");
        }
        let mut period = self.period_us;
        let mut trig_out1 = None;
        if let Some(c) = self.camera_exposure_us {
            let camera = CameraTiming {
                exposure_min_us: c,
                exposure_max_us: c,
                readout_us: self.camera_readout_us,
                trigger_delay_ns: self.camera_trigger_delay_ns,
            };
            let sync = plan_camera(depth, &camera, Some(self.exposure_us), self.period_us)
                .context("camera sync (--camera-exposure-us)")?;
            period = Some(sync.period_us);
            trig_out1 =
                Some((sync.trig_out_rising, fringe_firmware::sequence::timing::TRIG_OUT_ZERO));
        }
        let req = self.request(count, depth, period);
        let mut plan: SequencePlan = plan::plan(&req)?;
        plan.trig_out1 = trig_out1;
        let validation = validate(&plan);
        Ok(Resolved { plan, validation, folder })
    }

    fn print(&self, r: &Resolved, out: &mut String) -> anyhow::Result<()> {
        let depth = BitDepth::new(self.bit_depth).context("bit depth")?;
        let count = r.plan.steps().len();
        if self.explain {
            composite::explain(depth, count, out)?;
            writeln!(out)?;
        }
        writeln!(
            out,
            "{count} {depth} patterns → {} image(s) of {} patterns (bit planes: G0–G7 = 0–7, \
             R0–R7 = 8–15, B0–B7 = 16–23)",
            images_needed(depth, count),
            depth.patterns_per_image()
        )?;
        if let (Some(c), Some((rising, _))) = (self.camera_exposure_us, r.plan.trig_out1) {
            writeln!(
                out,
                "camera: exposure {c} µs, TRIG_OUT_1 rising delay code 0x{rising:02x} ({:+.3} µs)",
                f64::from(fringe_firmware::sequence::timing::trig_out_delay_ns(rising)) / 1000.0
            )?;
        }
        plan::describe(&r.plan, self.image_load_us, out)?;
        if needs_loads(&r.plan) {
            match check_loads(&r.plan, |_| self.image_load_us) {
                Ok(Some(s)) => writeln!(
                    out,
                    "image loads (assuming {} µs each; measured on the device before sending): \
                     tightest {s}",
                    self.image_load_us
                )?,
                Ok(None) => {}
                Err(e) => writeln!(
                    out,
                    "warning: assuming {} µs per image load: {e} (the device's measured loads \
                     decide when sending)",
                    self.image_load_us
                )?,
            }
        }
        if r.validation.is_clean() {
            writeln!(out, "offline validation: OK (status 0x00)")?;
        } else {
            writeln!(out, "offline validation: status 0x{:02x}", r.validation.status.0)?;
            for f in &r.validation.findings {
                writeln!(out, "  {f}")?;
            }
        }
        Ok(())
    }

    fn write_composites(&self, r: &Resolved, dir: &Path) -> anyhow::Result<()> {
        let depth = BitDepth::new(self.bit_depth).context("bit depth")?;
        let method = match self.dither {
            DitherArg::Round => Dither::Round,
            DitherArg::Ordered => Dither::Ordered,
            DitherArg::FloydSteinberg => Dither::FloydSteinberg,
        };
        let per = usize::from(depth.patterns_per_image());
        let Some(folder) = &r.folder else { return Ok(()) };
        let composites = folder.composites(depth, method)?;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        for (j, words) in composites.iter().enumerate() {
            let chunk = (folder.files().len() - j * per).min(per);
            let rgb = composite_rgb(words);
            let img = image::RgbImage::from_raw(DMD_WIDTH as u32, DMD_HEIGHT as u32, rgb)
                .context("composite buffer size")?;
            let index = usize::from(self.image_start) + j;
            for (ext, format) in
                [("bmp", image::ImageFormat::Bmp), ("png", image::ImageFormat::Png)]
            {
                let path = dir.join(format!("image_{index:03}.{ext}"));
                let tmp = dir.join(format!(".image_{index:03}.{ext}.tmp"));
                img.save_with_format(&tmp, format)
                    .with_context(|| format!("{}: cannot write", tmp.display()))?;
                std::fs::rename(&tmp, &path)
                    .with_context(|| format!("{}: cannot rename", path.display()))?;
            }
            println!("wrote {}/image_{index:03}.bmp and .png ({chunk} patterns)", dir.display());
        }
        Ok(())
    }

    fn options(&self) -> SendOptions {
        SendOptions {
            lut_style: match self.lut_style {
                LutStyleArg::Bulk => LutStyle::Bulk,
                LutStyleArg::PerEntry => LutStyle::PerEntry,
            },
            ti_image_swap: !self.no_ti_image_swap,
            allow_warnings: self.allow_warnings,
            ..SendOptions::ti_sdk()
        }
    }

    fn send(&self, plan: &SequencePlan) -> anyhow::Result<()> {
        let opts = self.options();
        let mut device =
            fringe_protocol::Device::new(fringe_rig::open::open_transport(&self.device)?);
        device.set_timeout_ms(self.device.timeout_ms);
        match run(&mut device, plan, &opts) {
            Ok(sent) => {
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
            Err(SendError::Loads(e)) => {
                bail!("refusing the sequence (measured on the device with 0x1A3A): {e}")
            }
            Err(SendError::DeviceRejected(status)) => bail!(
                "the device rejected the sequence (validate status 0x{:02x}: {}); not started",
                status.0,
                status.reasons().collect::<Vec<_>>().join("; ")
            ),
            Err(e) => Err(anyhow::Error::new(e).context("sending the sequence")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        cmd: Cmd,
    }

    fn parse(args: &[&str]) -> Cmd {
        Cli::try_parse_from(std::iter::once("sequence").chain(args.iter().copied())).unwrap().cmd
    }

    /// 4-bit level of pattern `k` at pixel (x, y).
    fn level(k: usize, x: usize, y: usize) -> u8 {
        ((x / 7 + y * 3 + k * 5) % 16) as u8
    }

    #[test]
    fn capture_composites_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut files = Vec::new();
        for k in 0..6 {
            let name = format!("p{k}.png");
            let img = image::GrayImage::from_fn(DMD_WIDTH as u32, DMD_HEIGHT as u32, |x, y| {
                // 8-bit values that quantise exactly to 4-bit levels (v = 17·L).
                image::Luma([level(k, x as usize, y as usize) * 17])
            });
            img.save(dir.path().join(&name)).unwrap();
            files.push(format!("\"{name}\""));
        }
        let toml = format!(
            "[pattern]\nwidth = 912\nheight = 1140\norientation = \"vertical\"\nsteps = 6\n\
             frequencies = [1]\nshift = 1\n[images]\nfiles = [{}]\n",
            files.join(", ")
        );
        std::fs::write(dir.path().join("capture.toml"), toml).unwrap();
        let capture = dir.path().to_str().unwrap();
        let cmd = parse(&[
            "--capture",
            capture,
            "--bit-depth",
            "4",
            "--exposure-us",
            "2000",
            "--trigger",
            "internal",
            "--source",
            "flash",
            "--image-start",
            "2",
            "--dither",
            "round",
            "--plan-only",
        ]);
        cmd.run().unwrap();
        let bmp_path = dir.path().join("composites").join("image_002.bmp");
        let bmp = std::fs::read(&bmp_path).unwrap();
        assert_eq!(&bmp[..2], b"BM");
        assert_eq!(u16::from_le_bytes([bmp[28], bmp[29]]), 24, "24-bit BMP");
        let from_bmp = image::open(&bmp_path).unwrap().to_rgb8();
        let from_png =
            image::open(dir.path().join("composites").join("image_002.png")).unwrap().to_rgb8();
        assert_eq!(from_bmp, from_png);
        let words: Vec<u32> =
            from_bmp.pixels().map(|p| composite::rgb_to_word([p[0], p[1], p[2]])).collect();
        let depth = BitDepth::new(4).unwrap();
        for k in 0..6 {
            let mut out = vec![0u8; words.len()];
            composite::extract(depth, k as u8, &words, &mut out).unwrap();
            for (i, &v) in out.iter().enumerate().step_by(997) {
                assert_eq!(v, level(k, i % DMD_WIDTH, i / DMD_WIDTH), "pattern {k} pixel {i}");
            }
        }
        // Pattern 2 of 4-bit sits in R3–R0: the red byte's low nibble.
        let p = from_bmp.get_pixel(7 * 3, 0);
        assert_eq!(p[0] & 0x0F, level(2, 21, 0));
    }

    #[test]
    fn refuses_before_opening_a_device() {
        // 5000 µs is below the 8-bit minimum: refused with the reason, no device opened
        // (the default device is the real projector, absent here).
        let cmd = parse(&[
            "--count",
            "12",
            "--bit-depth",
            "8",
            "--exposure-us",
            "5000",
            "--trigger",
            "internal",
            "--source",
            "flash",
        ]);
        let err = cmd.run().unwrap_err().to_string();
        assert!(err.contains("8333"), "{err}");
        assert!(err.contains("refusing to send"), "{err}");
    }

    #[test]
    fn sends_to_the_emulator_in_a_dry_run() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("seq.jsonl");
        let cmd = parse(&[
            "--count",
            "32",
            "--bit-depth",
            "1",
            "--exposure-us",
            "1000",
            "--period-us",
            "1500",
            "--trigger",
            "external-positive",
            "--trigger-first-only",
            "--source",
            "flash",
            "--led",
            "blue",
            "--image-start",
            "5",
            "--device",
            "emulator",
            "--dry-run",
            "--transcript",
            t.to_str().unwrap(),
        ]);
        cmd.run().unwrap();
        let text = std::fs::read_to_string(&t).unwrap();
        // The pattern LUT data message of TI's transcript (first report after flags and
        // sequence byte: 98-byte length, 0x1A34, the entries); the bring-up messages before
        // it shift the sequence byte.
        assert!(text.contains("6200341a014106074102"), "LUT message missing");
        assert!(text.contains("\"0x1a24\""));
    }
}
