//! The flags of `fringe firmware flash` and the flash they describe (PROTOCOL.md §5 through
//! [`crate::flash`]).
//!
//! On a device (or the emulator) the default is differential: only sectors whose device
//! checksums differ are rewritten (TI's full sequence when they all differ); `--full` sends TI's
//! upload routine message for message. A dry run records TI's full upload sequence; differential
//! flashing needs the device's checksums (`--dry-run --differential` takes them from the emulator
//! model, an erased flash unless `--emulator-flash` preloads one).
//!
//! [`FlashArgs::prepare`] refuses a bad image before any device is opened;
//! [`FlashArgs::run`] flashes it. The struct is a clap flag group with the feature `clap`.

use std::fmt;
use std::path::{Path, PathBuf};

use fringe_firmware::image::sanity::{Finding, check_plausible};
use fringe_firmware::image::{self, FlashImage, ImageError};
use fringe_protocol::{Device, Transport};

use crate::TransportError;
use crate::emulator::{ERASE_MS, Emulator};
use crate::flash::{
    FlashError, FlashMode, FlashOptions, FlashProgress, FlashReport, FlashTiming, ImageCheck,
    check_image, flash,
};
use crate::open::{DeviceArgs, DeviceKind, OpenError, open_transport, refuse_same};
use crate::transport::Recorder;

/// Re-enumeration waits (`--waits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Waits {
    /// TI's waits on the real device and in a dry run (recorded as `delay` records, they
    /// cost no time there), none on the emulator.
    Auto,
    /// TI's waits (5 s after entering programming mode, 5 s close→open, 5 s after open,
    /// 1 s after the flash IDs, 5 s after exit, 5 s close→open).
    Ti,
    /// No waits.
    None,
}

/// The flags of `fringe firmware flash`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct FlashArgs {
    /// Firmware image to flash (whole flash image; the first 128 KiB, the bootloader
    /// region, are never written).
    pub image: PathBuf,
    /// Erase and write every sector (TI's routine message for message) instead of only
    /// the sectors whose device checksums differ. The default of --dry-run.
    #[cfg_attr(feature = "clap", arg(long))]
    pub full: bool,
    /// Compare sector checksums with the device and rewrite only the sectors that
    /// differ: the default on a device. A dry run records TI's full upload sequence;
    /// differential flashing needs the device's checksums, so with --dry-run this flag
    /// asks for it explicitly (the checksums then come from the emulator model).
    #[cfg_attr(feature = "clap", arg(long, conflicts_with_all = ["full", "verify_only"]))]
    pub differential: bool,
    /// Only compare the device's flash with IMAGE; nothing is erased or written.
    #[cfg_attr(feature = "clap", arg(long, conflicts_with = "full"))]
    pub verify_only: bool,
    /// Stay in programming mode at the end (no 0x0030 exit).
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_exit: bool,
    /// Re-enumeration waits.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "auto"))]
    pub waits: Waits,
    /// Emulator: write its flash contents (first IMAGE-length bytes) to FILE afterwards.
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub emulator_flash_out: Option<PathBuf>,
    /// The device to flash.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub device: DeviceArgs,
}

/// Why a flash did not start or did not finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlashRunError {
    /// The image file could not be read.
    #[error("reading {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The image is refused before any device is opened.
    #[error("{}: {reason}", path.display())]
    Refused {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The image is not a valid firmware image.
    #[error("{} is not a valid firmware image", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ImageError,
    },
    /// The device could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The flash stopped.
    #[error(transparent)]
    Flash(#[from] FlashError<TransportError>),
    /// The transcript could not be written.
    #[error("transcript {}", path.display())]
    Transcript {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: TransportError,
    },
    /// The emulator's flash contents could not be written.
    #[error("writing {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// An image read and checked, ready to flash.
#[derive(Debug)]
pub struct Prepared {
    /// The whole image.
    pub bytes: Vec<u8>,
    /// Its length and splash count.
    pub check: ImageCheck,
    /// Plausibility findings that do not block flashing (printed as warnings).
    pub warnings: Vec<Finding>,
}

/// What a flash did.
#[derive(Debug)]
pub struct Flashed {
    /// The flash report.
    pub report: FlashReport,
    /// The emulator's virtual time (ms), when the emulator was the device.
    pub emulator_ms: Option<u64>,
    /// Where the emulator's flash contents were written.
    pub emulator_flash_out: Option<PathBuf>,
    /// The dry run's transcript.
    pub transcript: Option<PathBuf>,
}

impl FlashArgs {
    /// The flash mode the flags ask for: a dry run has no device checksums to compare, so it
    /// sends TI's full sequence unless asked for a differential one.
    pub fn mode(&self) -> FlashMode {
        if self.full {
            FlashMode::Full
        } else if self.verify_only {
            FlashMode::VerifyOnly
        } else if self.differential || !self.device.dry_run {
            FlashMode::Differential
        } else {
            FlashMode::Full
        }
    }

    fn emulated(&self) -> bool {
        !self.device.dry_run && self.device.device == DeviceKind::Emulator
    }

    /// The flash options: the emulator re-enumerates at once (its virtual clock measures the
    /// link), a dry run records TI's waits (virtual time).
    pub fn options(&self) -> FlashOptions {
        let timing = match (self.waits, self.emulated()) {
            (Waits::Ti, _) | (Waits::Auto, false) => FlashTiming::ti(),
            _ => FlashTiming::none(),
        };
        FlashOptions { mode: self.mode(), timing, exit: !self.no_exit, ..FlashOptions::default() }
    }

    /// Reads and checks the image before any device is opened.
    pub fn prepare(&self) -> Result<Prepared, FlashRunError> {
        let path = &self.image;
        let bytes = image::read_image(path)
            .map_err(|source| FlashRunError::Read { path: path.clone(), source })?;
        let refused = |reason: String| FlashRunError::Refused { path: path.clone(), reason };
        let check =
            check_image::<std::convert::Infallible>(&bytes).map_err(|e| refused(e.to_string()))?;
        self.device.check_outputs(&[path])?;
        self.check_flash_out(path)?;
        let parsed = FlashImage::parse(&bytes)
            .map_err(|source| FlashRunError::Invalid { path: path.clone(), source })?;
        let (mut fatal, mut warnings) = (None, Vec::new());
        check_plausible(&parsed, |f| match f.blocks_flashing() {
            true => drop(fatal.get_or_insert(f)),
            false => warnings.push(f),
        });
        if let Some(f) = fatal {
            return Err(refused(f.to_string()));
        }
        Ok(Prepared { bytes, check, warnings })
    }

    /// Refuses an `--emulator-flash-out` that is the image, the emulator's initial flash or a
    /// transcript (it would replace what the run reads or records).
    fn check_flash_out(&self, image: &Path) -> Result<(), OpenError> {
        let Some(out) = &self.emulator_flash_out else { return Ok(()) };
        let d = &self.device;
        let taken = [
            Some(image),
            d.emulator_flash.as_deref(),
            d.transcript.as_deref(),
            d.record.as_deref(),
        ];
        refuse_same("--emulator-flash-out", out, taken.into_iter().flatten())
    }

    /// Flashes `image` (from [`FlashArgs::prepare`]) to the device the flags name.
    pub fn run(
        &self,
        image: &[u8],
        progress: &mut dyn FlashProgress,
    ) -> Result<Flashed, FlashRunError> {
        let opts = self.options();
        let transcript = self.device.transcript.clone();
        if !self.emulated() {
            let mut link = open_transport(&self.device)?;
            let report = self.flash_on(&mut link, image, &opts, progress)?;
            return Ok(Flashed { report, emulator_ms: None, emulator_flash_out: None, transcript });
        }
        // Keep the emulator at hand for its virtual clock and flash contents.
        let mut emu = self.device.emulator()?;
        let Some(path) = &self.device.record else {
            let report = self.flash_on(&mut emu, image, &opts, progress)?;
            return self.finish(&emu, image, report);
        };
        let transcript = |source| FlashRunError::Transcript { path: path.clone(), source };
        let mut rec = Recorder::create(
            emu,
            path,
            "fringe firmware flash",
            "synthetic: fringe DLPC350 emulator",
            true,
        )
        .map_err(transcript)?;
        let report = self.flash_on(&mut rec, image, &opts, progress)?;
        rec.finish().map_err(transcript)?;
        self.finish(rec.inner(), image, report)
    }

    fn flash_on<T: Transport<Error = TransportError>>(
        &self,
        link: &mut T,
        image: &[u8],
        opts: &FlashOptions,
        progress: &mut dyn FlashProgress,
    ) -> Result<FlashReport, FlashRunError> {
        let mut dev = Device::new(link);
        dev.set_timeout_ms(self.device.timeout_ms);
        Ok(flash(&mut dev, image, opts, progress)?)
    }

    /// The emulator's clock, and its flash contents written when asked.
    fn finish(
        &self,
        emu: &Emulator,
        image: &[u8],
        report: FlashReport,
    ) -> Result<Flashed, FlashRunError> {
        if let Some(out) = &self.emulator_flash_out {
            image::write_atomic(out, &emu.flash().to_vec(0, image.len()))
                .map_err(|source| FlashRunError::Write { path: out.clone(), source })?;
        }
        Ok(Flashed {
            report,
            emulator_ms: Some(emu.elapsed_ms()),
            emulator_flash_out: self.emulator_flash_out.clone(),
            transcript: self.device.transcript.clone(),
        })
    }
}

impl fmt::Display for Flashed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.report)?;
        if let Some(ms) = self.emulator_ms {
            writeln!(f, "{}", figures(&self.report, ms))?;
        }
        if let Some(out) = &self.emulator_flash_out {
            writeln!(f, "emulator flash written to {}", out.display())?;
        }
        if let (Some(path), None) = (&self.transcript, self.emulator_ms) {
            writeln!(f, "transcript (dry run, nothing sent): {}", path.display())?;
        }
        Ok(())
    }
}

/// The throughput lines of an emulator run (virtual clock: 1 ms per 64-byte report).
pub fn figures(r: &FlashReport, virtual_ms: u64) -> String {
    let link = r.bytes_downloaded.div_ceil(64);
    let erase = r.sectors_erased as u64 * ERASE_MS;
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
