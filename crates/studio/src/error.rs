//! What can go wrong in the studio, classified by fault.

use std::path::PathBuf;

/// A studio error; the message names the problem and, for parameters, the limit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudioError {
    /// A parameter from the page or the command line is out of range.
    #[error("{name}: {message}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// What is wrong and the allowed range.
        message: String,
    },
    /// A message from the page could not be understood.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// A path leaves the folders the studio was given.
    #[error("path '{0}' is outside the studio's folders")]
    OutsideRoots(String),
    /// A file or folder does not exist.
    #[error("{}: not found", .0.display())]
    NotFound(PathBuf),
    /// The simulator refused its parameters.
    #[error(transparent)]
    Sim(#[from] fringe_sim::SimError),
    /// A capture description is wrong.
    #[error(transparent)]
    Capture(#[from] fringe_recon::capture::CaptureError),
    /// Reconstruction failed.
    #[error(transparent)]
    Recon(#[from] fringe_recon::ReconError),
    /// FTP failed on the frame.
    #[error(transparent)]
    Ftp(#[from] fringe_recon::ftp::FtpError),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Something is busy (a scan is running).
    #[error("{0}")]
    Busy(String),
}

impl StudioError {
    /// A parameter error.
    pub fn param(name: &'static str, message: impl Into<String>) -> Self {
        StudioError::Parameter { name, message: message.into() }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        StudioError::Io { path: path.into(), source }
    }
}
