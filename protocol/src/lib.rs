//! `fringe-protocol`: the DLPC350 (DLP LightCrafter 4500) wire protocol — USB HID framing,
//! every command as a typed message with its exact byte encoding and I2C sub-address, reply
//! parsing, and a byte-moving [`Transport`] trait. `no_std`; encoding needs no allocation.
//! See `SPEC.md` for what is stable, and `../shared/dlpc350/PROTOCOL.md` for the facts.
//!
//! # Usage
//!
//! ```
//! use fringe_protocol::prelude::*;
//!
//! // A typed command: code, I2C sub-address, payload, range-checked construction.
//! let cfg = PatternConfig::new(12, true, 12, 4)?;
//! assert_eq!(PatternConfig::CODE, 0x1A31);
//! assert_eq!(PatternConfig::I2C, Some(0x75));
//! let mut buf = [0u8; 4];
//! assert_eq!(cfg.encode(&mut buf)?, 4);
//! assert_eq!(buf, [11, 1, 11, 3]); // counts are sent as N - 1
//! assert!(PatternConfig::new(129, true, 1, 1).is_err()); // "…lut_entries = 129 is out of range (1..=128)"
//!
//! // A message frame (header + command + payload), cut into 64-byte reports.
//! let mut enc = Encoder::ti(); // TI: sequence counter on writes, ACK requested
//! let frame = enc.encode(&PatternDisplay::Stop)?;
//! assert_eq!(frame.report(0).unwrap()[..7], [0x40, 0x00, 0x03, 0x00, 0x24, 0x1A, 0x00]);
//!
//! // Pattern-LUT entries (3 bytes each) go through the mailbox.
//! let e = PatternLutEntry::new(TriggerType::Internal, 0, 8, LedSelect::WHITE)?.buffer_swap(true);
//! assert_eq!(e.to_bytes(), [0x00, 0x78, 0x04]);
//! let data = MailboxData::patterns(&[e])?;
//!
//! // Decoding any message (analysers, emulators):
//! let msg = Message::from_frame(&frame)?;
//! assert_eq!(msg, Message::PatternDisplay(PatternDisplay::Stop));
//! # let _ = data;
//! # Ok::<(), fringe_protocol::Error>(())
//! ```
//!
//! With a transport: `Device::new(transport)` then `device.write(&DisplayMode::Pattern)?`,
//! `device.get::<LedCurrent>()?`, `device.read(&GetMainStatus)?`, `device.send(&message)?`.
//! Programming-mode (bootloader) commands are in [`command::bootloader`].
//!
//! The host ↔ controller link of the turntable and trigger board is in [`link`]: its messages
//! are `serde` types sent as `postcard` frames, which is what this crate's `serde` and
//! `postcard` dependencies are for (the DLPC350 protocol itself uses neither).
#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod command;
pub mod encoder;
pub mod error;
pub mod frame;
pub mod link;
pub mod lut;
pub mod transport;

pub use command::message::{Message, ReplyData};
pub use command::{Command, Get, Payload, Read, Register};
pub use encoder::{AckPolicy, Encoder, SeqPolicy};
pub use error::{Error, Result};
pub use frame::{
    Direction, Flags, Frame, Header, MAX_MESSAGE_LEN, MAX_PAYLOAD_LEN, MessageAssembler,
    REPORT_LEN, Reply, ReplyAssembler,
};
pub use transport::{Device, DeviceError, Transport};

/// Everything needed to build and send messages.
pub mod prelude {
    pub use crate::command::bootloader::*;
    pub use crate::command::display::*;
    pub use crate::command::led::*;
    pub use crate::command::pattern::*;
    pub use crate::command::system::*;
    pub use crate::command::varexp::*;
    pub use crate::lut::*;
    pub use crate::{
        Command, Device, Direction, Encoder, Flags, Frame, Get, Message, Payload, Read, Register,
        Reply, Transport,
    };
}
