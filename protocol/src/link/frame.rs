//! Framing of the controller link: `0x00, COBS(postcard(message) ‖ CRC-32 LE), 0x00`.
//!
//! The leading delimiter ends whatever garbage came before, so a frame sent after line noise
//! still arrives whole; empty frames (two delimiters in a row) are ignored. The CRC is IEEE
//! CRC-32 (the zlib/Ethernet one) over the postcard bytes.

use serde::Serialize;

use super::message::{LinkError, Reply, Request};

/// Longest decoded frame (postcard bytes plus CRC) either side accepts.
pub const MAX_FRAME: usize = 192;

/// Buffer size that holds any encoded frame including both delimiters.
pub const MAX_ENCODED: usize = cobs::max_encoding_length(MAX_FRAME) + 2;

const CRC_LEN: usize = 4;

/// Why a message could not be put into a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// The message does not fit in [`MAX_FRAME`] bytes or the output buffer.
    #[error("message does not fit the frame buffer")]
    TooLong,
}

/// Encodes `message` as one frame with both delimiters into `out`; returns the length.
pub fn encode<T: Serialize>(message: &T, out: &mut [u8]) -> Result<usize, EncodeError> {
    let mut raw = [0u8; MAX_FRAME];
    let body = postcard::to_slice(message, &mut raw[..MAX_FRAME - CRC_LEN])
        .map_err(|_| EncodeError::TooLong)?
        .len();
    let crc = crc32fast::hash(&raw[..body]);
    raw[body..body + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    let len = body + CRC_LEN;
    if out.len() < cobs::max_encoding_length(len) + 2 {
        return Err(EncodeError::TooLong);
    }
    out[0] = 0;
    let n = cobs::encode(&raw[..len], &mut out[1..]);
    out[1 + n] = 0;
    Ok(n + 2)
}

/// Encodes request `request` with id `id`.
pub fn encode_request(id: u16, request: &Request, out: &mut [u8]) -> Result<usize, EncodeError> {
    encode(&(id, request), out)
}

/// Reads the request out of a checked frame body (from [`FrameDecoder`]). An intact frame whose
/// request is unknown still yields its id, so the error reply can name it.
pub fn decode_request(body: &[u8]) -> Result<(u16, Request), (Option<u16>, LinkError)> {
    let (id, rest) =
        postcard::take_from_bytes::<u16>(body).map_err(|_| (None, LinkError::Truncated))?;
    match postcard::take_from_bytes::<Request>(rest) {
        Ok((request, [])) => Ok((id, request)),
        _ => Err((Some(id), LinkError::UnknownRequest)),
    }
}

/// Reads a reply out of a checked frame body.
pub fn decode_reply(body: &[u8]) -> Result<Reply, LinkError> {
    match postcard::take_from_bytes::<Reply>(body) {
        Ok((reply, [])) => Ok(reply),
        _ => Err(LinkError::UnknownRequest),
    }
}

/// Collects bytes into frames, checking COBS and CRC. Never panics, whatever the input; a frame
/// longer than `N` is dropped up to its delimiter and reported once.
#[derive(Debug)]
pub struct FrameDecoder<const N: usize = MAX_FRAME> {
    buf: [u8; N],
    len: usize,
    overflow: bool,
}

impl<const N: usize> Default for FrameDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameDecoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self { buf: [0; N], len: 0, overflow: false }
    }

    /// Takes one byte. At a delimiter that ends a non-empty frame, returns the frame's body
    /// (postcard bytes, CRC removed) or why it is unusable.
    pub fn push(&mut self, byte: u8) -> Option<Result<&[u8], LinkError>> {
        if byte != 0 {
            if self.len < N {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflow = true;
            }
            return None;
        }
        let len = core::mem::take(&mut self.len);
        if core::mem::take(&mut self.overflow) {
            return Some(Err(LinkError::TooLong { max: N as u16 }));
        }
        if len == 0 {
            return None;
        }
        Some(self.check(len))
    }

    fn check(&mut self, len: usize) -> Result<&[u8], LinkError> {
        let n = cobs::decode_in_place(&mut self.buf[..len]).map_err(|_| LinkError::BadFraming)?;
        if n <= CRC_LEN {
            return Err(LinkError::Truncated);
        }
        let (body, crc) = self.buf[..n].split_at(n - CRC_LEN);
        let expected = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if crc32fast::hash(body) != expected {
            return Err(LinkError::BadCrc);
        }
        Ok(body)
    }
}
