//! Every DLPC350 command as a typed message (PROTOCOL.md §2), grouped by family.
//!
//! * [`Payload`] — encode into a caller buffer / decode from payload (or reply-data) bytes.
//! * [`Command`] — a message: 16-bit code, I2C sub-address, direction, ACK policy.
//! * [`Read`] — a read request and the type its reply data decodes to.
//! * [`Register`] — a write whose value can be read back with the same layout ([`Get`]).
//!
//! Constructors check ranges and return [`Error::OutOfRange`](crate::Error::OutOfRange)
//! naming the field and its limits; `decode` applies the same checks, so anything decoded
//! re-encodes to identical bytes.

use core::marker::PhantomData;

use crate::error::{Error, Result, check_buf, check_len};
use crate::frame::Direction;

pub mod bootloader;
pub mod display;
pub mod led;
pub mod message;
pub mod pattern;
pub mod system;
pub mod varexp;

/// Encoding of a payload (host→device) or of reply data (device→host).
pub trait Payload: Sized {
    /// Writes the bytes into `out`, returns how many were written.
    fn encode(&self, out: &mut [u8]) -> Result<usize>;
    /// Parses the bytes (all of them: the length must match), strictly: reserved bits set
    /// or undefined values are errors, so anything decoded re-encodes to identical bytes.
    /// This is what an analyser needs.
    fn decode(bytes: &[u8]) -> Result<Self>;
    /// Parses the reply data of a device the way TI's DLPC350 API reads it: bytes beyond the
    /// ones the value needs are ignored, reserved bits are masked and boolean bytes are
    /// `!= 0` (e.g. power `& 0x03`, test pattern `& 0x0F`, source `& 7`). Too few bytes and
    /// undefined codes are still errors. The default is [`Payload::decode`].
    fn decode_reply(bytes: &[u8]) -> Result<Self> {
        Self::decode(bytes)
    }
}

/// A typed DLPC350 message.
pub trait Command: Payload {
    /// The 16-bit command, `CMD2 << 8 | CMD3` (sent CMD3 first).
    const CODE: u16;
    /// The I2C sub-address, where a source names one.
    const I2C: Option<u8>;
    /// Name as in the fact sheet.
    const NAME: &'static str;
    /// Read (flags bit 7 set) or write.
    const DIRECTION: Direction;
    /// Whether TI's current code (S1) requests an ACK (flags bit 6) for this write; reads
    /// always request their reply. False only for enter/exit programming mode, download
    /// data, compute checksum and software reset (§1.6).
    const ACK: bool = true;
}

/// A read request: its parameters are the payload, its reply data decodes to [`Read::Reply`].
pub trait Read: Command {
    /// What the reply data decodes to.
    type Reply: Payload;
}

/// A write whose value reads back with the same byte layout (a read/write register).
pub trait Register: Command {}

/// Read request for register `R` (no parameters; the reply decodes as `R`).
pub struct Get<R>(PhantomData<R>);

impl<R> Get<R> {
    /// The read request.
    pub const fn new() -> Self {
        Get(PhantomData)
    }
}

impl<R> Default for Get<R> {
    fn default() -> Self {
        Self::new()
    }
}

impl<R> Clone for Get<R> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<R> Copy for Get<R> {}

impl<R> PartialEq for Get<R> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<R> Eq for Get<R> {}

impl<R: Command> core::fmt::Debug for Get<R> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Get<{}>", R::NAME)
    }
}

impl<R: Register> Payload for Get<R> {
    fn encode(&self, _out: &mut [u8]) -> Result<usize> {
        Ok(0)
    }
    fn decode(bytes: &[u8]) -> Result<Self> {
        check_len(R::NAME, bytes, 0)?;
        Ok(Get::new())
    }
}

impl<R: Register> Command for Get<R> {
    const CODE: u16 = R::CODE;
    const I2C: Option<u8> = R::I2C;
    const NAME: &'static str = R::NAME;
    const DIRECTION: Direction = Direction::Read;
}

impl<R: Register> Read for Get<R> {
    type Reply = R;
}

/// Fixed-size payloads: a `[u8; N]` image of the value.
pub(crate) trait Fixed<const N: usize>: Sized {
    /// Reserved bits per byte: must be 0 in a strict decode, masked in a device reply.
    const RESERVED: [u8; N] = [0; N];
    fn to_array(&self) -> [u8; N];
    fn from_array(b: [u8; N]) -> Result<Self>;
    /// Normalises a device reply after masking [`Fixed::RESERVED`] the way TI's code reads
    /// the fields (booleans `!= 0`); the default changes nothing.
    fn tolerate(_b: &mut [u8; N]) {}
}

pub(crate) fn encode_fixed<const N: usize, T: Fixed<N>>(v: &T, out: &mut [u8]) -> Result<usize> {
    check_buf(out, N)?;
    out[..N].copy_from_slice(&v.to_array());
    Ok(N)
}

pub(crate) fn decode_fixed<const N: usize, T: Fixed<N>>(name: &'static str, b: &[u8]) -> Result<T> {
    check_len(name, b, N)?;
    let mut a = [0u8; N];
    a.copy_from_slice(b);
    if let Some(byte) = (0..N).find(|&i| a[i] & T::RESERVED[i] != 0) {
        return Err(Error::ReservedBits { command: name, byte, bits: a[byte] & T::RESERVED[byte] });
    }
    T::from_array(a)
}

/// [`decode_fixed`] for a device reply: at least `N` bytes (more are ignored), reserved bits
/// masked, then [`Fixed::tolerate`].
pub(crate) fn decode_fixed_reply<const N: usize, T: Fixed<N>>(
    name: &'static str,
    b: &[u8],
) -> Result<T> {
    if b.len() < N {
        return Err(Error::PayloadLength { command: name, got: b.len(), min: N, max: N });
    }
    let mut a = [0u8; N];
    a.copy_from_slice(&b[..N]);
    for (v, r) in a.iter_mut().zip(T::RESERVED) {
        *v &= !r;
    }
    T::tolerate(&mut a);
    T::from_array(a)
}

/// Implements `Payload` via `Fixed<N>` and `Command` with the given constants.
macro_rules! fixed_command {
    ($t:ty, $n:literal, $code:literal, $i2c:expr, $name:literal, $dir:ident $(, ack = $ack:expr)?) => {
        impl $crate::command::Payload for $t {
            fn encode(&self, out: &mut [u8]) -> $crate::error::Result<usize> {
                $crate::command::encode_fixed::<$n, _>(self, out)
            }
            fn decode(b: &[u8]) -> $crate::error::Result<Self> {
                $crate::command::decode_fixed::<$n, _>($name, b)
            }
            fn decode_reply(b: &[u8]) -> $crate::error::Result<Self> {
                $crate::command::decode_fixed_reply::<$n, _>($name, b)
            }
        }
        impl $crate::command::Command for $t {
            const CODE: u16 = $code;
            const I2C: Option<u8> = $i2c;
            const NAME: &'static str = $name;
            const DIRECTION: $crate::frame::Direction = $crate::frame::Direction::$dir;
            $(const ACK: bool = $ack;)?
        }
    };
}
pub(crate) use fixed_command;

/// Implements `Payload` via `Fixed<N>` for a reply-data type.
macro_rules! fixed_payload {
    ($t:ty, $n:literal, $name:literal) => {
        impl $crate::command::Payload for $t {
            fn encode(&self, out: &mut [u8]) -> $crate::error::Result<usize> {
                $crate::command::encode_fixed::<$n, _>(self, out)
            }
            fn decode(b: &[u8]) -> $crate::error::Result<Self> {
                $crate::command::decode_fixed::<$n, _>($name, b)
            }
            fn decode_reply(b: &[u8]) -> $crate::error::Result<Self> {
                $crate::command::decode_fixed_reply::<$n, _>($name, b)
            }
        }
    };
}
pub(crate) use fixed_payload;

/// The payload of a command that carries none: encodes to nothing, decodes only from nothing.
macro_rules! empty_payload {
    ($t:ident, $name:literal) => {
        impl $crate::command::Payload for $t {
            fn encode(&self, _out: &mut [u8]) -> $crate::error::Result<usize> {
                Ok(0)
            }
            fn decode(b: &[u8]) -> $crate::error::Result<Self> {
                $crate::error::check_len($name, b, 0)?;
                Ok($t)
            }
        }
    };
}
pub(crate) use empty_payload;

/// A parameterless read request type whose reply decodes to `$reply`.
macro_rules! read_request {
    ($(#[$m:meta])* $t:ident => $reply:ty, $code:literal, $i2c:expr, $name:literal) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $t;
        $crate::command::empty_payload!($t, $name);
        impl $crate::command::Command for $t {
            const CODE: u16 = $code;
            const I2C: Option<u8> = $i2c;
            const NAME: &'static str = $name;
            const DIRECTION: $crate::frame::Direction = $crate::frame::Direction::Read;
        }
        impl $crate::command::Read for $t {
            type Reply = $reply;
        }
    };
}
pub(crate) use read_request;

/// A write command without payload.
macro_rules! empty_write {
    ($(#[$m:meta])* $t:ident, $code:literal, $i2c:expr, $name:literal, ack = $ack:expr) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $t;
        $crate::command::empty_payload!($t, $name);
        impl $crate::command::Command for $t {
            const CODE: u16 = $code;
            const I2C: Option<u8> = $i2c;
            const NAME: &'static str = $name;
            const DIRECTION: $crate::frame::Direction = $crate::frame::Direction::Write;
            const ACK: bool = $ack;
        }
    };
}
pub(crate) use empty_write;

/// A one-byte enum: `#[repr(u8)]`, `from_u8`, and `Fixed<1>`; `reply = f` gives the
/// normalisation of a device reply (a `fn(u8) -> u8`, see [`Fixed::tolerate`]: e.g. TI's
/// mask of the field).
macro_rules! byte_enum {
    ($(#[$m:meta])* pub enum $t:ident { $($(#[$vm:meta])* $v:ident = $n:literal,)+ }
     $(reply = $tol:path)?) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $t {
            $($(#[$vm])* $v = $n,)+
        }
        impl $t {
            /// From the byte value; other values are an error.
            pub fn from_u8(b: u8) -> $crate::error::Result<Self> {
                match b {
                    $($n => Ok(Self::$v),)+
                    v => Err($crate::error::Error::InvalidValue {
                        field: stringify!($t),
                        value: v as u32,
                    }),
                }
            }
        }
        impl $crate::command::Fixed<1> for $t {
            fn to_array(&self) -> [u8; 1] {
                [*self as u8]
            }
            fn from_array(b: [u8; 1]) -> $crate::error::Result<Self> {
                Self::from_u8(b[0])
            }
            $(fn tolerate(b: &mut [u8; 1]) {
                b[0] = $tol(b[0]);
            })?
        }
    };
}
pub(crate) use byte_enum;

/// A one-byte boolean write (0/1) as a newtype.
macro_rules! bool_command {
    ($(#[$m:meta])* $t:ident, $code:literal, $i2c:expr, $name:literal) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $t(pub bool);
        impl $crate::command::Fixed<1> for $t {
            fn to_array(&self) -> [u8; 1] {
                [self.0 as u8]
            }
            fn from_array(b: [u8; 1]) -> $crate::error::Result<Self> {
                Ok($t($crate::error::bool_byte($name, b[0])?))
            }
            fn tolerate(b: &mut [u8; 1]) {
                b[0] = (b[0] != 0) as u8;
            }
        }
        $crate::command::fixed_command!($t, 1, $code, $i2c, $name, Write);
    };
}
pub(crate) use bool_command;

pub(crate) fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

pub(crate) fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}
