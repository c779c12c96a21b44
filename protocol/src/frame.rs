//! USB HID framing (PROTOCOL.md §1.2–1.5).
//!
//! A *message* is `flags, sequence, length (u16 LE), command (u16 LE: CMD3 first, then CMD2),
//! payload`. The length field counts the bytes after the 4-byte header (2 + payload). The
//! message is cut into consecutive 64-byte reports with no header repeated and the last report
//! zero-padded. A message is at most 512 bytes ([`MAX_MESSAGE_LEN`]).
//!
//! A *reply* is `flags, sequence, length (u16 LE) = number of data bytes, data…` — it does not
//! repeat the command; replies longer than 60 data bytes continue in further raw 64-byte reports.

use crate::error::{Error, Result};

/// Size of one HID report on the wire, both directions (no report ID byte).
pub const REPORT_LEN: usize = 64;
/// Size of the message header (flags, sequence, length).
pub const HEADER_LEN: usize = 4;
/// Maximum message size, header included (`HID_MESSAGE_MAX_SIZE` of TI's code).
pub const MAX_MESSAGE_LEN: usize = 512;
/// Maximum payload bytes of one message: 512 − 4 header − 2 command bytes.
pub const MAX_PAYLOAD_LEN: usize = MAX_MESSAGE_LEN - HEADER_LEN - 2;
/// Maximum data bytes of one reply: 512 − 4 header bytes.
pub const MAX_REPLY_DATA_LEN: usize = MAX_MESSAGE_LEN - HEADER_LEN;

/// The flags byte of a message or reply header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Flags(pub u8);

impl Flags {
    /// Bit 7: read (1) or write (0).
    pub const READ: u8 = 0x80;
    /// Bit 6: the host wants a reply / ACK.
    pub const REPLY: u8 = 0x40;
    /// Bit 5: NACK / error, set by the device in a reply.
    pub const NACK: u8 = 0x20;
    /// Bits 2:0: destination (0 = projector control).
    pub const DEST_MASK: u8 = 0x07;

    /// Flags of a read request: `0xC0`.
    pub const fn read() -> Self {
        Flags(Self::READ | Self::REPLY)
    }

    /// Flags of a write, with or without an ACK requested (`0x40` / `0x00`).
    pub const fn write(ack: bool) -> Self {
        Flags(if ack { Self::REPLY } else { 0 })
    }

    /// Bit 7 set: a read.
    pub const fn is_read(self) -> bool {
        self.0 & Self::READ != 0
    }

    /// Bit 6 set: reply requested.
    pub const fn wants_reply(self) -> bool {
        self.0 & Self::REPLY != 0
    }

    /// Bit 5 set: the device reports an error.
    pub const fn is_nack(self) -> bool {
        self.0 & Self::NACK != 0
    }

    /// Destination field, bits 2:0.
    pub const fn destination(self) -> u8 {
        self.0 & Self::DEST_MASK
    }

    /// The message direction encoded in bit 7.
    pub const fn direction(self) -> Direction {
        if self.is_read() { Direction::Read } else { Direction::Write }
    }
}

/// Direction of a message: host writes a value, or host reads one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Flags bit 7 clear.
    Write,
    /// Flags bit 7 set.
    Read,
}

impl Direction {
    /// `"read"` or `"write"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Direction::Write => "write",
            Direction::Read => "read",
        }
    }
}

/// A 4-byte header: flags, sequence, length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Header {
    /// Flags byte.
    pub flags: Flags,
    /// Sequence byte (echoed by the device).
    pub seq: u8,
    /// Length field: bytes after the header.
    pub length: u16,
}

impl Header {
    /// Parses the first 4 bytes of `bytes`.
    pub fn parse(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < HEADER_LEN {
            return Err(Error::Truncated { needed: HEADER_LEN, got: bytes.len() });
        }
        Ok(Header {
            flags: Flags(bytes[0]),
            seq: bytes[1],
            length: u16::from_le_bytes([bytes[2], bytes[3]]),
        })
    }

    /// The 4 header bytes.
    pub fn to_bytes(self) -> [u8; HEADER_LEN] {
        let l = self.length.to_le_bytes();
        [self.flags.0, self.seq, l[0], l[1]]
    }
}

/// Number of 64-byte reports a message of `len` bytes (header included) occupies.
pub const fn report_count(len: usize) -> usize {
    len.div_ceil(REPORT_LEN)
}

/// One complete host-to-device message, stored contiguously (no allocation).
#[derive(Clone, PartialEq, Eq)]
pub struct Frame {
    buf: [u8; MAX_MESSAGE_LEN],
    len: usize,
}

impl core::fmt::Debug for Frame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Frame")
            .field("flags", &self.flags())
            .field("seq", &self.seq())
            .field("code", &format_args!("0x{:04x}", self.code()))
            .field("payload", &self.payload())
            .finish()
    }
}

impl Frame {
    /// Builds a message from its parts. Fails if it would exceed 512 bytes.
    pub fn new(flags: Flags, seq: u8, code: u16, payload: &[u8]) -> Result<Self> {
        let mut frame = Self::empty(flags, seq, code);
        let len = HEADER_LEN + 2 + payload.len();
        if len > MAX_MESSAGE_LEN {
            return Err(Error::MessageTooLong { len, max: MAX_MESSAGE_LEN });
        }
        frame.buf[6..len].copy_from_slice(payload);
        frame.set_payload_len(payload.len());
        Ok(frame)
    }

    /// Builds a message whose payload is produced by `fill` writing into the payload area
    /// (at most [`MAX_PAYLOAD_LEN`] bytes) and returning the number of bytes written.
    pub fn with_payload(
        flags: Flags,
        seq: u8,
        code: u16,
        fill: impl FnOnce(&mut [u8]) -> Result<usize>,
    ) -> Result<Self> {
        let mut frame = Self::empty(flags, seq, code);
        let n = fill(&mut frame.buf[6..])?;
        if n > MAX_PAYLOAD_LEN {
            return Err(Error::MessageTooLong { len: n + 6, max: MAX_MESSAGE_LEN });
        }
        frame.set_payload_len(n);
        Ok(frame)
    }

    fn empty(flags: Flags, seq: u8, code: u16) -> Self {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        buf[0] = flags.0;
        buf[1] = seq;
        buf[4..6].copy_from_slice(&code.to_le_bytes());
        Frame { buf, len: 6 }
    }

    fn set_payload_len(&mut self, n: usize) {
        self.len = 6 + n;
        let length = (2 + n) as u16;
        self.buf[2..4].copy_from_slice(&length.to_le_bytes());
    }

    /// Parses a complete message from its contiguous bytes (header first). Bytes after the
    /// message's end are ignored.
    pub fn parse(bytes: &[u8]) -> Result<Self> {
        let header = Header::parse(bytes)?;
        if header.length < 2 {
            return Err(Error::BadLength { length: header.length });
        }
        let len = HEADER_LEN + header.length as usize;
        if len > MAX_MESSAGE_LEN {
            return Err(Error::MessageTooLong { len, max: MAX_MESSAGE_LEN });
        }
        if bytes.len() < len {
            return Err(Error::Truncated { needed: len, got: bytes.len() });
        }
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        buf[..len].copy_from_slice(&bytes[..len]);
        Ok(Frame { buf, len })
    }

    /// The message bytes: header, command, payload.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// Total length (header + command + payload).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// The header.
    pub fn header(&self) -> Header {
        Header {
            flags: self.flags(),
            seq: self.seq(),
            length: u16::from_le_bytes([self.buf[2], self.buf[3]]),
        }
    }

    /// Flags byte.
    pub fn flags(&self) -> Flags {
        Flags(self.buf[0])
    }

    /// Sequence byte.
    pub fn seq(&self) -> u8 {
        self.buf[1]
    }

    /// The 16-bit command (`CMD2 << 8 | CMD3`).
    pub fn code(&self) -> u16 {
        u16::from_le_bytes([self.buf[4], self.buf[5]])
    }

    /// The payload bytes after the command.
    pub fn payload(&self) -> &[u8] {
        &self.buf[6..self.len]
    }

    /// Number of 64-byte reports this message occupies.
    pub fn report_count(&self) -> usize {
        report_count(self.len)
    }

    /// Report `i` (0-based) as sent on the wire: 64 bytes, zero-padded after the message end.
    /// Returns `None` past the last report.
    pub fn report(&self, i: usize) -> Option<[u8; REPORT_LEN]> {
        let start = i * REPORT_LEN;
        if start >= self.len {
            return None;
        }
        let end = (start + REPORT_LEN).min(self.len);
        let mut r = [0u8; REPORT_LEN];
        r[..end - start].copy_from_slice(&self.buf[start..end]);
        Some(r)
    }

    /// Number of bytes of report `i` that belong to the message (the rest is padding).
    pub fn valid_bytes(&self, i: usize) -> usize {
        self.len.saturating_sub(i * REPORT_LEN).min(REPORT_LEN)
    }

    /// All reports of the message, in order.
    pub fn reports(&self) -> impl Iterator<Item = [u8; REPORT_LEN]> + '_ {
        (0..self.report_count()).filter_map(|i| self.report(i))
    }
}

/// Reassembles host-to-device messages from a stream of 64-byte OUT reports.
#[derive(Clone)]
pub struct MessageAssembler {
    buf: [u8; MAX_MESSAGE_LEN],
    have: usize,
    need: usize,
}

impl core::fmt::Debug for MessageAssembler {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MessageAssembler")
            .field("have", &self.have)
            .field("need", &self.need)
            .finish()
    }
}

impl Default for MessageAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl MessageAssembler {
    /// An assembler waiting for the first report of a message.
    pub const fn new() -> Self {
        MessageAssembler { buf: [0; MAX_MESSAGE_LEN], have: 0, need: 0 }
    }

    /// True when between messages.
    pub fn is_idle(&self) -> bool {
        self.need == 0
    }

    /// Index (0-based) of the next report within the current message.
    pub fn next_part(&self) -> usize {
        self.have / REPORT_LEN
    }

    /// Forgets any partial message.
    pub fn reset(&mut self) {
        self.have = 0;
        self.need = 0;
    }

    /// Feeds one report (up to 64 bytes; shorter ones are treated as zero-padded). Returns the
    /// message once its last report has arrived. On an error the assembler is reset.
    pub fn push(&mut self, report: &[u8]) -> Result<Option<Frame>> {
        if report.len() > REPORT_LEN {
            self.reset();
            return Err(Error::ReportSize { got: report.len(), expected: REPORT_LEN });
        }
        if self.need == 0 {
            let header = match Header::parse(report) {
                Ok(h) => h,
                Err(e) => {
                    self.reset();
                    return Err(e);
                }
            };
            if header.length < 2 {
                return Err(Error::BadLength { length: header.length });
            }
            let need = HEADER_LEN + header.length as usize;
            if need > MAX_MESSAGE_LEN {
                return Err(Error::MessageTooLong { len: need, max: MAX_MESSAGE_LEN });
            }
            self.need = need;
            self.have = 0;
        }
        let take = (self.need - self.have).min(REPORT_LEN);
        let avail = take.min(report.len());
        self.buf[self.have..self.have + avail].copy_from_slice(&report[..avail]);
        self.buf[self.have + avail..self.have + take].fill(0);
        self.have += take;
        if self.have == self.need {
            let frame = Frame::parse(&self.buf[..self.need]);
            self.reset();
            frame.map(Some)
        } else {
            Ok(None)
        }
    }
}

/// A device-to-host reply: header plus up to 508 data bytes.
#[derive(Clone, PartialEq, Eq)]
pub struct Reply {
    header: Header,
    data: [u8; MAX_REPLY_DATA_LEN],
    len: usize,
}

impl core::fmt::Debug for Reply {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Reply").field("header", &self.header).field("data", &self.data()).finish()
    }
}

impl Reply {
    /// Builds a reply (as a device would send it).
    pub fn new(flags: Flags, seq: u8, data: &[u8]) -> Result<Self> {
        if data.len() > MAX_REPLY_DATA_LEN {
            return Err(Error::MessageTooLong {
                len: data.len() + HEADER_LEN,
                max: MAX_MESSAGE_LEN,
            });
        }
        let mut buf = [0u8; MAX_REPLY_DATA_LEN];
        buf[..data.len()].copy_from_slice(data);
        Ok(Reply {
            header: Header { flags, seq, length: data.len() as u16 },
            data: buf,
            len: data.len(),
        })
    }

    /// The reply header.
    pub fn header(&self) -> Header {
        self.header
    }

    /// Flags byte.
    pub fn flags(&self) -> Flags {
        self.header.flags
    }

    /// Echoed sequence byte.
    pub fn seq(&self) -> u8 {
        self.header.seq
    }

    /// The data bytes (length given by the header).
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len]
    }

    /// `Err(Nack)` if bit 5 is set; for a read also `Err(EmptyReply)` when no data came back
    /// (TI's rule, PROTOCOL.md §1.5).
    pub fn check(&self, read: bool) -> Result<&[u8]> {
        if self.header.flags.is_nack() {
            return Err(Error::Nack { flags: self.header.flags.0 });
        }
        if read && self.len == 0 {
            return Err(Error::EmptyReply);
        }
        Ok(self.data())
    }

    /// Number of 64-byte IN reports the reply occupies.
    pub fn report_count(&self) -> usize {
        report_count(HEADER_LEN + self.len)
    }

    /// IN report `i` of this reply (zero-padded).
    pub fn report(&self, i: usize) -> Option<[u8; REPORT_LEN]> {
        let total = HEADER_LEN + self.len;
        let start = i * REPORT_LEN;
        if start >= total.max(1) {
            return None;
        }
        let mut r = [0u8; REPORT_LEN];
        for (k, b) in r.iter_mut().enumerate() {
            let pos = start + k;
            if pos >= total {
                break;
            }
            *b = if pos < HEADER_LEN {
                self.header.to_bytes()[pos]
            } else {
                self.data[pos - HEADER_LEN]
            };
        }
        Some(r)
    }
}

/// Reassembles a reply from IN reports: the first carries the header and 60 data bytes, later
/// ones 64 raw data bytes each.
#[derive(Clone, Debug)]
pub struct ReplyAssembler {
    reply: Option<Reply>,
    need: usize,
}

impl Default for ReplyAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl ReplyAssembler {
    /// An assembler waiting for the first report of a reply.
    pub const fn new() -> Self {
        ReplyAssembler { reply: None, need: 0 }
    }

    /// True when no reply is partially assembled.
    pub fn is_idle(&self) -> bool {
        self.reply.is_none()
    }

    /// Forgets any partial reply.
    pub fn reset(&mut self) {
        self.reply = None;
        self.need = 0;
    }

    /// Feeds one IN report. Returns the complete reply after its last report. Never panics;
    /// a length field beyond 508 is an error.
    pub fn push(&mut self, report: &[u8]) -> Result<Option<Reply>> {
        if report.len() > REPORT_LEN {
            self.reset();
            return Err(Error::ReportSize { got: report.len(), expected: REPORT_LEN });
        }
        let (mut reply, body) = match self.reply.take() {
            None => {
                let header = Header::parse(report)?;
                let need = header.length as usize;
                if need > MAX_REPLY_DATA_LEN {
                    return Err(Error::MessageTooLong {
                        len: need + HEADER_LEN,
                        max: MAX_MESSAGE_LEN,
                    });
                }
                self.need = need;
                let reply = Reply { header, data: [0; MAX_REPLY_DATA_LEN], len: 0 };
                (reply, &report[HEADER_LEN..])
            }
            Some(r) => (r, report),
        };
        let take = (self.need - reply.len).min(body.len());
        reply.data[reply.len..reply.len + take].copy_from_slice(&body[..take]);
        reply.len += take;
        if reply.len >= self.need {
            self.need = 0;
            Ok(Some(reply))
        } else {
            self.reply = Some(reply);
            Ok(None)
        }
    }
}

/// Parses a single-report reply (convenience for replies of ≤ 60 data bytes).
pub fn parse_reply(report: &[u8]) -> Result<Reply> {
    let mut asm = ReplyAssembler::new();
    match asm.push(report)? {
        Some(r) => Ok(r),
        None => {
            let h = Header::parse(report)?;
            Err(Error::Truncated { needed: HEADER_LEN + h.length as usize, got: report.len() })
        }
    }
}
