//! Opening a DLPC350 projector from a device spec: the real one over USB HID, the emulator, or
//! a dry run (encode and record, send nothing; replies come from the emulator model and are
//! marked synthetic), each optionally recorded to a transcript.
//!
//! [`DeviceArgs`] is the spec. With the `clap` feature it is also the flag group every
//! device-touching command flattens (`--device hid|emulator`, `--dry-run --transcript FILE`,
//! `--record FILE`, the emulator options and `--timeout-ms`), which is why its errors name
//! those flags. Check user input *before* calling [`open_transport`], so that a bad value fails
//! before any byte is sent. Recordings are published on drop (temp + rename).

use std::path::{Path, PathBuf};

use fringe_protocol::Device;

use crate::transport::Recorder;
use crate::{DynTransport, Emulator, TransportError};

/// Which device to talk to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum DeviceKind {
    /// The real LightCrafter 4500 over USB HID (0451:6401, interface 0).
    Hid,
    /// The DLPC350 emulator (state lives for this one command).
    Emulator,
}

/// Images the emulator reports in flash when no firmware image is preloaded.
pub const DEFAULT_EMULATOR_IMAGES: u32 = 16;
/// Most images `--emulator-images` may ask for: the image count is one byte on the wire.
pub const MAX_EMULATOR_IMAGES: u32 = 255;

/// The device spec: which projector, how its traffic is recorded, the emulator's flash.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DeviceArgs {
    /// Device: the real projector (`hid`) or the emulator.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "hid"))]
    pub device: DeviceKind,
    /// Encode and record the messages without sending anything (needs --transcript);
    /// replies are synthesised by the emulator model.
    #[cfg_attr(feature = "clap", arg(long, requires = "transcript"))]
    pub dry_run: bool,
    /// Transcript written by --dry-run (JSON Lines, the shared transcript format).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE", requires = "dry_run"))]
    pub transcript: Option<PathBuf>,
    /// Send the messages and record all traffic to FILE (shared transcript format).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE", conflicts_with = "dry_run"))]
    pub record: Option<PathBuf>,
    /// Emulator: preload this flat firmware image (.bin, file offset = flash offset).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub emulator_flash: Option<PathBuf>,
    /// Emulator: number of images in flash when no --emulator-flash is given.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "N", default_value_t = DEFAULT_EMULATOR_IMAGES)
    )]
    pub emulator_images: u32,
    /// Read timeout for replies (ms).
    #[cfg_attr(feature = "clap", arg(long, value_name = "MS", default_value_t = 2000))]
    pub timeout_ms: u32,
}

impl Default for DeviceArgs {
    /// The real projector, nothing recorded, the default emulator flash and a 2 s timeout.
    fn default() -> Self {
        Self {
            device: DeviceKind::Hid,
            dry_run: false,
            transcript: None,
            record: None,
            emulator_flash: None,
            emulator_images: DEFAULT_EMULATOR_IMAGES,
            timeout_ms: 2000,
        }
    }
}

/// Why a device could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenError {
    /// More emulator images than the one-byte count holds.
    #[error("--emulator-images {images}: the flash holds at most {limit} splash images")]
    TooManyImages {
        /// Images asked for.
        images: u32,
        /// [`MAX_EMULATOR_IMAGES`].
        limit: u32,
    },
    /// The emulator's firmware image could not be read.
    #[error("reading firmware image {}", path.display())]
    ReadFlash {
        /// The image file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The emulator's firmware image is not a valid image.
    #[error("--emulator-flash {}: {source}", path.display())]
    BadFlash {
        /// The image file.
        path: PathBuf,
        /// What is wrong with it.
        source: fringe_firmware::image::ImageError,
    },
    /// An output would replace one of the command's inputs (or another output).
    #[error(
        "{flag} {} is an input of this command; writing it would replace that file",
        path.display()
    )]
    OutputIsInput {
        /// `--transcript`, `--record` or `--emulator-flash-out`.
        flag: &'static str,
        /// The file.
        path: PathBuf,
    },
    /// A dry run without a transcript to write.
    #[error("--dry-run needs --transcript FILE")]
    NoTranscript,
    /// The transcript file could not be created.
    #[error("creating {}", path.display())]
    Create {
        /// The transcript file.
        path: PathBuf,
        /// Why.
        #[source]
        source: TransportError,
    },
    /// The USB device could not be opened.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

impl DeviceArgs {
    /// The emulator these flags describe.
    pub fn emulator(&self) -> Result<Emulator, OpenError> {
        if self.emulator_images > MAX_EMULATOR_IMAGES {
            return Err(OpenError::TooManyImages {
                images: self.emulator_images,
                limit: MAX_EMULATOR_IMAGES,
            });
        }
        Ok(match &self.emulator_flash {
            Some(path) => {
                let image = fringe_firmware::image::read_image(path)
                    .map_err(|source| OpenError::ReadFlash { path: path.clone(), source })?;
                fringe_firmware::image::FlashImage::parse(&image)
                    .and_then(|p| p.check_table())
                    .map_err(|source| OpenError::BadFlash { path: path.clone(), source })?;
                Emulator::new().with_flash_image(&image)
            }
            None => Emulator::new().with_images(self.emulator_images),
        })
    }

    /// Refuses a `--transcript`/`--record` file that is one of the command's `inputs` (or the
    /// `--emulator-flash` image): writing it would replace the input.
    pub fn check_outputs(&self, inputs: &[&Path]) -> Result<(), OpenError> {
        let outputs = [("--transcript", &self.transcript), ("--record", &self.record)];
        let flash = self.emulator_flash.as_deref();
        for (flag, out) in outputs {
            if let Some(out) = out {
                refuse_same(flag, out, inputs.iter().copied().chain(flash))?;
            }
        }
        Ok(())
    }
}

/// Refuses output `out` (given with `flag`) when it is one of `taken` (an input, or another
/// output) under any name, a hard link included.
pub fn refuse_same<'a>(
    flag: &'static str,
    out: &Path,
    taken: impl IntoIterator<Item = &'a Path>,
) -> Result<(), OpenError> {
    match taken.into_iter().find(|t| fringe_recon::io::out_dir::same_file(out, t)) {
        Some(_) => Err(OpenError::OutputIsInput { flag, path: out.to_owned() }),
        None => Ok(()),
    }
}

/// Opens the transport the spec selects: hidapi, emulator, dry run (emulator replies, nothing
/// sent), each optionally wrapped in a recorder.
pub fn open_transport(args: &DeviceArgs) -> Result<DynTransport, OpenError> {
    args.check_outputs(&[])?;
    if args.dry_run {
        let path = args.transcript.as_deref().ok_or(OpenError::NoTranscript)?;
        let rec = Recorder::create(
            args.emulator()?,
            path,
            "fringe dlp (dry run)",
            "synthetic: dry run, nothing was sent; replies from the fringe DLPC350 emulator",
            true,
        )
        .map_err(|source| OpenError::Create { path: path.to_owned(), source })?;
        return Ok(Box::new(rec));
    }
    let (inner, replies, synthetic): (DynTransport, &str, bool) = match args.device {
        DeviceKind::Emulator => {
            (Box::new(args.emulator()?), "synthetic: fringe DLPC350 emulator", true)
        }
        DeviceKind::Hid => (open_hid()?, "device (USB HID)", false),
    };
    match &args.record {
        Some(path) => {
            let rec = Recorder::create(inner, path, "fringe dlp", replies, synthetic)
                .map_err(|source| OpenError::Create { path: path.clone(), source })?;
            Ok(Box::new(rec))
        }
        None => Ok(inner),
    }
}

/// [`open_transport`] wrapped in a [`Device`] with the spec's reply timeout.
pub fn open_device(args: &DeviceArgs) -> Result<Device<DynTransport>, OpenError> {
    let mut d = Device::new(open_transport(args)?);
    d.set_timeout_ms(args.timeout_ms);
    Ok(d)
}

#[cfg(feature = "hidapi")]
fn open_hid() -> Result<DynTransport, OpenError> {
    Ok(Box::new(crate::transport::HidTransport::open()?))
}

#[cfg(not(feature = "hidapi"))]
fn open_hid() -> Result<DynTransport, OpenError> {
    Err(TransportError::Hid("built without the hidapi feature".into()).into())
}
