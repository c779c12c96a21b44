//! `fringe-rig`: hardware behind traits. Projector, camera and turntable traits; real backends;
//! recording and replay transports; the DLPC350 emulator.
//!
//! DLPC350 transports all implement [`fringe_protocol::Transport`] with
//! [`TransportError`]; use [`DynTransport`] for a boxed one chosen at run time.

pub mod analyse;
pub mod camera;
pub mod devices;
pub mod emulator;
pub mod error;
pub mod flash;
pub mod open;
pub mod projector;
pub mod selftest;
pub mod sequencer_clock;
pub mod transcript;
pub mod transport;
pub mod turntable;

pub use emulator::Emulator;
pub use error::{TranscriptError, TransportError};

/// A boxed DLPC350 transport chosen at run time (hidapi, emulator, recording, replay…).
pub type DynTransport = Box<dyn fringe_protocol::Transport<Error = TransportError> + Send>;
