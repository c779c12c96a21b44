//! Errors of the rig layer.

/// Error of a transport (hidapi, recording, replay, emulator, dry run).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The device is not on the bus (not found, unplugged, re-enumerating, link cut).
    #[error("device disconnected: {0}")]
    Disconnected(String),
    /// The HID layer failed.
    #[error("USB HID: {0}")]
    Hid(String),
    /// A replayed session diverged from the transcript.
    #[error("replay diverged at record {index}: {message}")]
    ReplayMismatch {
        /// Index of the record (0-based line among records).
        index: usize,
        /// What differs.
        message: String,
    },
    /// Writing a recording failed.
    #[error("recording: {0}")]
    Io(#[from] std::io::Error),
    /// A transcript could not be read.
    #[error(transparent)]
    Transcript(#[from] TranscriptError),
}

/// Error reading a transcript.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TranscriptError {
    /// File error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line is not a valid record.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// serde's message.
        message: String,
    },
    /// Bad hex text.
    #[error("invalid hex near {0:?}")]
    Hex(String),
    /// A report is not 64 bytes.
    #[error("report of {0} bytes, expected 64")]
    ReportSize(usize),
}
