//! The error type of the decoding pipeline.

use std::path::PathBuf;

use crate::capture::CaptureError;
use crate::rig::RigError;

/// Everything that can go wrong while loading and decoding a capture.
///
/// Every variant's message names the file (or the setting) and what is wrong, on one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReconError {
    /// `capture.toml` is missing, malformed or inconsistent.
    #[error(transparent)]
    Capture(#[from] CaptureError),
    /// `rig.toml` is unreadable or malformed.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// An image file could not be read or decoded.
    #[error("{}: cannot read image: {source}", path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What failed.
        source: crate::frames::ImageReadError,
    },
    /// A frame's header could not be read or is refused.
    #[error(transparent)]
    Header(#[from] crate::io::image_header::FrameHeaderError),
    /// `images.files` lists no frame.
    #[error("{}: images.files is empty", path.display())]
    NoFrames {
        /// The `capture.toml`.
        path: PathBuf,
    },
    /// A decoded frame differs from the first in size or bit depth.
    #[error(
        "{}: image is {}x{} {}-bit but {} is {}x{} {}-bit; all frames must have the same size and \
         bit depth",
        path.display(), this.0, this.1, this.2, first.display(), that.0, that.1, that.2
    )]
    Decoded {
        /// The frame.
        path: PathBuf,
        /// The first frame.
        first: PathBuf,
        /// Its width, height and bits.
        this: (usize, usize, u8),
        /// The first frame's.
        that: (usize, usize, u8),
    },
    /// An image that must match the frames (a Gray-code frame) has another size.
    #[error(
        "{}: image is {}x{} but the frames are {}x{}",
        path.display(), image[0], image[1], frames[0], frames[1]
    )]
    ImageSize {
        /// The image.
        path: PathBuf,
        /// Its width and height.
        image: [usize; 2],
        /// The frames' width and height.
        frames: [usize; 2],
    },
    /// FTP failed on a frame.
    #[error("{}: {source}", path.display())]
    Ftp {
        /// The frame.
        path: PathBuf,
        /// What failed.
        source: crate::ftp::FtpError,
    },
    /// No pixel of the FTP frame passes the modulation threshold.
    #[error(
        "{}: FTP: no pixel has modulation >= {min_modulation} (the mask has no valid pixels)",
        path.display()
    )]
    FtpBelowModulation {
        /// The frame.
        path: PathBuf,
        /// The threshold, grey levels.
        min_modulation: f32,
    },
    /// A frame's header is refused: its size, sample format, or a mismatch with the first.
    #[error("{}: cannot read image: {source}", path.display())]
    Frame {
        /// The frame.
        path: PathBuf,
        /// What its header breaks.
        source: crate::io::image_header::FrameError,
    },
    /// Two entries of `images.files` name one file.
    #[error(
        "{}: images.files entries {} (\"{}\") and {} (\"{}\") are the same file; every frame is \
         its own file",
        path.display(), entries[0], names[0], entries[1], names[1]
    )]
    SameFile {
        /// The file.
        path: PathBuf,
        /// The two names.
        names: [String; 2],
        /// Their entries (1-based).
        entries: [usize; 2],
    },
    /// The frames together are too large to decode.
    #[error(
        "{}: cannot read image: the frames up to this one take {total} bytes decoded, above \
         the limit of {limit} bytes for one capture",
        path.display()
    )]
    CaptureTooLarge {
        /// The frame that crossed the limit.
        path: PathBuf,
        /// Bytes of the frames up to it, decoded.
        total: u64,
        /// The limit ([`crate::frames::MAX_CAPTURE_BYTES`]).
        limit: u64,
    },
    /// The rig's projector does not address the capture's pattern pixels.
    #[error(
        "{}: {source} (pattern.width and pattern.height of {})",
        path.display(),
        crate::capture::CAPTURE_FILE
    )]
    ProjectorSize {
        /// The rig file.
        path: PathBuf,
        /// The sizes.
        source: crate::rig::ProjectorSizeError,
    },
    /// The rig's camera is not the size of the frames.
    #[error(
        "{}: camera is {}x{} but the frames are {}x{} ({first})",
        path.display(), camera[0], camera[1], frames[0], frames[1]
    )]
    CameraSize {
        /// The rig file.
        path: PathBuf,
        /// The camera's width and height in the rig.
        camera: [u32; 2],
        /// The frames' width and height.
        frames: [u32; 2],
        /// The first frame's name.
        first: String,
    },
    /// The frequency set cannot be unwrapped by the requested method.
    #[error("cannot unwrap frequencies {frequencies:?}: {rule}")]
    Unwrap {
        /// The capture's frequencies.
        frequencies: Vec<u32>,
        /// The rule the set breaks.
        rule: crate::unwrap::UnwrapRule,
    },
    /// The request cannot run on this capture ([`crate::plan`]).
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    /// A spatial unwrapping solver failed.
    #[error(transparent)]
    Spatial(#[from] crate::spatial::UnwrapError),
    /// Gamma could not be estimated from the frames.
    #[error(transparent)]
    Gamma(#[from] crate::gamma::GammaError),
    /// Reference-plane heights could not be computed.
    #[error(transparent)]
    ReferencePlane(#[from] crate::refplane::RefPlaneError),
    /// The `[gray]` table's frequency is not one of the capture's.
    #[error("[gray] frequency {frequency} is not one of the capture's frequencies {frequencies:?}")]
    GrayFrequency {
        /// The `[gray]` table's frequency.
        frequency: u32,
        /// The capture's frequencies.
        frequencies: Vec<u32>,
    },
    /// No pixel passed the modulation (and saturation) test.
    #[error(
        "no pixel passes the modulation threshold {min_modulation} (and saturation test): the \
         mask has no valid pixels"
    )]
    BelowModulation {
        /// The threshold, grey levels.
        min_modulation: f32,
    },
    /// A temporal method's order test masked every pixel that passed the modulation test.
    #[error(
        "{method} masked every one of the {pixels} pixels that passed the modulation test \
         (fringe-order confidence below {}): nothing to output; lower min_confidence, raise \
         max_wrong_rate (fused) or check noise_sigma",
        min_confidence.map_or_else(|| "the default".to_owned(), |m| m.to_string())
    )]
    AllOrdersMasked {
        /// The unwrapping method.
        method: &'static str,
        /// Pixels that passed the modulation test.
        pixels: usize,
        /// The threshold asked for (`None`: the method's default).
        min_confidence: Option<f32>,
    },
    /// The decode masked every pixel; the message names the tests that rejected them.
    #[error("{0}")]
    NoValidPixels(crate::validity::NoValidPixels),
    /// A file refused before reading (not regular, too large, outside its folder).
    #[error(transparent)]
    Input(#[from] crate::io::safe_read::InputError),
    /// The output folder is refused or could not be written.
    #[error(transparent)]
    Output(#[from] crate::io::out_dir::OutputError),
    /// Writing an output failed.
    #[error("{path}: cannot write: {source}")]
    Write {
        /// The output file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}
