//! `fringe-studio`: the measurement studio, a local web interface to the scanner.
//!
//! ```text
//!  browser ──HTTP──► / (embedded page), /files/SCAN/FILE (downloads), /api/history
//!          ──WS────► /ws: JSON requests in; JSON state/progress/errors and binary frames,
//!                    spectra, maps and point clouds out (see [`wire`])
//!  every request: Host must be the bound address, WebSocket Origin the studio's own
//!  (see [`guard`]); names from the page stay inside the given folders ([`paths`])
//!
//!  live view ──► FrameSource (SimSource: the simulator; CaptureSource: a capture folder)
//!  method    ──► ftp_view (fringe_recon::ftp) and method::reconstruct (fringe_recon)
//!  scan      ──► scan::run: capture folder + reconstruction + scan.json under SCANS/
//! ```

#![forbid(unsafe_code)]

pub mod assets;
pub mod config;
pub mod error;
pub mod ftp_view;
pub mod guard;
pub mod method;
pub mod paths;
pub mod scan;
pub mod server;
pub mod source;
pub mod wire;

pub use config::{Config, DEFAULT_PORT, RigChoice};
pub use error::StudioError;
pub use server::{Rig, Running, start};
