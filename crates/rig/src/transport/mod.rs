//! DLPC350 transports: hidapi (real device), recording, replay, and dry run. All implement
//! [`fringe_protocol::Transport`] with [`crate::TransportError`].

#[cfg(feature = "hidapi")]
pub mod hid;
pub mod record;
pub mod replay;

#[cfg(feature = "hidapi")]
pub use hid::HidTransport;
pub use record::Recorder;
pub use replay::Replay;
