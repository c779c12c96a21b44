//! Errors of the protocol layer: construction (range checks), encoding, decoding and framing.

/// An error of the DLPC350 protocol layer.
///
/// Every variant names the field or command concerned and, for range errors, the limit, so a
/// command-line tool can print it as-is before any byte reaches a device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A field value is outside the range the device accepts.
    #[error("{field} = {value} is out of range (allowed {min}..={max})")]
    OutOfRange {
        /// Field name, e.g. `"PatternConfig.lut_entries"`.
        field: &'static str,
        /// The rejected value.
        value: u32,
        /// Smallest allowed value.
        min: u32,
        /// Largest allowed value.
        max: u32,
    },
    /// A field holds a value that is not one of its defined codes (or sets reserved bits).
    #[error("{field} = 0x{value:x} is not a defined value")]
    InvalidValue {
        /// Field name.
        field: &'static str,
        /// The rejected raw value.
        value: u32,
    },
    /// Reserved bits are set (a device reply masks them; a strict decode names them).
    #[error("{command}: reserved bits 0x{bits:02x} set in byte {byte}")]
    ReservedBits {
        /// Command name.
        command: &'static str,
        /// Byte index in the payload or reply data.
        byte: usize,
        /// The reserved bits that are set.
        bits: u8,
    },
    /// The payload of a command has the wrong number of bytes.
    #[error("{command}: payload has {got} bytes, expected {min}..={max}")]
    PayloadLength {
        /// Command name.
        command: &'static str,
        /// Bytes present.
        got: usize,
        /// Smallest allowed payload length.
        min: usize,
        /// Largest allowed payload length.
        max: usize,
    },
    /// The caller's buffer is too small for the encoding.
    #[error("buffer of {got} bytes is too small, {needed} needed")]
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// A message (header + command + payload) would exceed the device's 512-byte limit.
    #[error("message of {len} bytes exceeds the {max}-byte limit")]
    MessageTooLong {
        /// Total message length (header + command + payload).
        len: usize,
        /// The limit, 512.
        max: usize,
    },
    /// The length field of a message header is impossible (below 2: no command bytes).
    #[error("length field {length} is too small (a message carries at least the 2 command bytes)")]
    BadLength {
        /// The length field.
        length: u16,
    },
    /// The bytes end before the message or reply does.
    #[error("truncated: {got} of {needed} bytes")]
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// No command with this code (in this direction) is known.
    #[error("unknown {direction} command 0x{code:04x}")]
    UnknownCommand {
        /// The 16-bit command code.
        code: u16,
        /// `"read"` or `"write"`.
        direction: &'static str,
    },
    /// The device answered with the NACK/error flag (bit 5) set.
    #[error("device NACK (flags 0x{flags:02x})")]
    Nack {
        /// The reply's flags byte.
        flags: u8,
    },
    /// A read reply carried no data (TI's code treats length 0 as failure).
    #[error("read reply carries no data")]
    EmptyReply,
    /// A report has the wrong size.
    #[error("report of {got} bytes, expected {expected}")]
    ReportSize {
        /// Bytes given.
        got: usize,
        /// Bytes expected (64).
        expected: usize,
    },
}

/// Result alias of this crate.
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Checks `min <= value <= max`, naming the field in the error.
pub(crate) fn check_range(field: &'static str, value: u32, min: u32, max: u32) -> Result<()> {
    if value < min || value > max {
        Err(Error::OutOfRange { field, value, min, max })
    } else {
        Ok(())
    }
}

/// Checks that a payload has exactly `len` bytes.
pub(crate) fn check_len(command: &'static str, payload: &[u8], len: usize) -> Result<()> {
    if payload.len() != len {
        Err(Error::PayloadLength { command, got: payload.len(), min: len, max: len })
    } else {
        Ok(())
    }
}

/// Checks that an output buffer holds `needed` bytes.
pub(crate) fn check_buf(out: &[u8], needed: usize) -> Result<()> {
    if out.len() < needed { Err(Error::BufferTooSmall { needed, got: out.len() }) } else { Ok(()) }
}

/// Decodes a boolean byte that must be 0 or 1.
pub(crate) fn bool_byte(field: &'static str, b: u8) -> Result<bool> {
    match b {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(Error::InvalidValue { field, value: v as u32 }),
    }
}
