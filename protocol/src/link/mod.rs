//! The host ↔ turntable-controller link: typed messages ([`Request`], [`Reply`]) encoded with
//! postcard, each in one COBS frame with a CRC-32 ([`frame`]).
//!
//! ```text
//!  host                                   controller
//!  0x00 COBS(id, Request ‖ crc32) 0x00 ──►  FrameDecoder ─► decode_request ─► handle
//!       ◄── 0x00 COBS(Reply{id, Ok(Answer) | Err(LinkError)} ‖ crc32) 0x00
//! ```
//!
//! Every frame the controller receives is answered: a request with its result, a frame with
//! a bad CRC, broken COBS or an unknown request with the matching [`LinkError`] (and the id,
//! when it can be read). A session starts with [`Request::Hello`], which checks
//! [`PROTOCOL_VERSION`] and reports the firmware version.
//!
//! ```
//! use fringe_protocol::link::{self, FrameDecoder, Request};
//!
//! let mut wire = [0u8; link::MAX_ENCODED];
//! let n = link::encode_request(7, &Request::Goto { angle_udeg: 45_000_000 }, &mut wire)?;
//! let mut decoder: FrameDecoder = FrameDecoder::new();
//! let mut got = None;
//! for &b in &wire[..n] {
//!     if let Some(frame) = decoder.push(b) {
//!         got = Some(link::decode_request(frame.unwrap()).unwrap());
//!     }
//! }
//! assert_eq!(got, Some((7, Request::Goto { angle_udeg: 45_000_000 })));
//! # Ok::<(), link::EncodeError>(())
//! ```

pub mod frame;
pub mod message;

pub use frame::{
    EncodeError, FrameDecoder, MAX_ENCODED, MAX_FRAME, decode_reply, decode_request, encode,
    encode_request,
};
pub use message::{
    Answer, Field, LinkError, MAX_STAMPS, Reply, Request, StageConfig, Status, TriggerConfig,
    Version,
};

/// Version of the link protocol; a controller refuses a host with another one.
pub const PROTOCOL_VERSION: u16 = 1;
