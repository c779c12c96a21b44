//! Driving the DLPC350 over I2C with embedded-hal 1.0, so a microcontroller can send the same
//! plans as the USB host ([`crate::sequence::send::execute`] works over [`I2cDlpc350`]).
//!
//! # Framing assumed
//! * 7-bit device address [`DEFAULT_ADDRESS`] = 0x1A (the firmware's application config
//!   stores 0x34 and 0x3A, the 8-bit write addresses of the DLPC350's two I2C ports, i.e.
//!   7-bit 0x1A and 0x1D; PROTOCOL.md §4.5);
//! * a write is one I2C write transaction: the command's sub-address byte, then the same
//!   payload bytes as over USB (no USB header, no length, no command code);
//! * a read follows the DLPC350 Programmer's Guide §1.1.2 "I2C Read Transaction Sequence"
//!   (as quoted on TI's E2E forum, thread 461707): the host writes the sub-address byte (plus
//!   any read parameters) and ends with a stop; then it reads a **status byte** followed by
//!   the reply data. Bit 0 set = the command was done (a successful one reads exactly
//!   `0x01`); bit 0 clear = not ready, and the read is repeated (up to [`READ_POLLS`] times,
//!   [`I2cError::NotReady`] after that); bit 1 set = the command failed
//!   ([`I2cError::Failed`]).
//!
//! Sub-addresses come from the command types ([`fringe_protocol::Command::I2C`]). No source
//! gives one for TRIG_OUT_2 (`0x1A1E`), which TI's SDK bring-up sends; pass one with
//! [`I2cDlpc350::with_sub_addresses`] if you have it — without it
//! [`crate::sequence::send::execute`] with that bring-up fails with
//! [`I2cError::NoSubAddress`] before any byte moves.

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use fringe_protocol::lut::ValidationStatus;
use fringe_protocol::{Command, Direction, MAX_PAYLOAD_LEN, Message, Payload, Read};

use crate::sequence::send::Link;

/// 7-bit I2C address of the DLPC350's first port.
pub const DEFAULT_ADDRESS: u8 = 0x1A;
/// Status-byte reads before a read gives up ([`I2cError::NotReady`]).
pub const READ_POLLS: u32 = 100;
/// Wait between status-byte reads (ms).
pub const READ_POLL_MS: u32 = 1;

/// An I2C exchange that failed.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum I2cError<E> {
    /// The bus failed.
    #[error("{name} (0x{code:04x}): I2C bus error {source:?}")]
    Bus {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// The bus error.
        source: E,
    },
    /// The status byte of a read has bit 1 set: the device reports the command failed.
    #[error("{name} (0x{code:04x}): the device reports the command failed (status 0x{status:02x})")]
    Failed {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// The status byte.
        status: u8,
    },
    /// The status byte never had bit 0 set.
    #[error("{name} (0x{code:04x}): no reply after {polls} status reads (status 0x{status:02x})")]
    NotReady {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// Reads made.
        polls: u32,
        /// The last status byte.
        status: u8,
    },
    /// The command has no known I2C sub-address.
    #[error("{name} (0x{code:04x}) has no known I2C sub-address")]
    NoSubAddress {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
    },
    /// Encoding or reply decoding failed.
    #[error("{name} (0x{code:04x}): {source}")]
    Protocol {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// What went wrong.
        source: fringe_protocol::Error,
    },
}

/// A DLPC350 on an I2C bus.
#[derive(Debug)]
pub struct I2cDlpc350<I, D> {
    i2c: I,
    delay: D,
    address: u8,
    extra: &'static [(u16, u8)],
}

impl<I: I2c, D: DelayNs> I2cDlpc350<I, D> {
    /// The controller at [`DEFAULT_ADDRESS`].
    pub fn new(i2c: I, delay: D) -> Self {
        Self { i2c, delay, address: DEFAULT_ADDRESS, extra: &[] }
    }

    /// Uses another 7-bit address.
    pub fn with_address(mut self, address: u8) -> Self {
        self.address = address;
        self
    }

    /// Adds `(command code, sub-address)` pairs for commands whose type has none.
    pub fn with_sub_addresses(mut self, extra: &'static [(u16, u8)]) -> Self {
        self.extra = extra;
        self
    }

    /// Gives the bus and the delay back.
    pub fn release(self) -> (I, D) {
        (self.i2c, self.delay)
    }

    fn sub_address(
        &self,
        code: u16,
        i2c: Option<u8>,
        name: &'static str,
    ) -> Result<u8, I2cError<I::Error>> {
        i2c.or_else(|| self.extra.iter().find(|(c, _)| *c == code).map(|&(_, s)| s))
            .ok_or(I2cError::NoSubAddress { code, name })
    }

    /// Sends a write message (sub-address byte, then its payload).
    pub fn write_message(&mut self, msg: &Message) -> Result<(), I2cError<I::Error>> {
        let (code, name) = (msg.code(), msg.name());
        if msg.direction() == Direction::Read {
            return Err(I2cError::Protocol {
                code,
                name,
                source: fringe_protocol::Error::UnknownCommand { code, direction: "write" },
            });
        }
        let sub = self.sub_address(code, msg.i2c(), name)?;
        let mut buf = [0u8; 1 + MAX_PAYLOAD_LEN];
        buf[0] = sub;
        let n = msg.encode_payload(&mut buf[1..]).map_err(|source| I2cError::Protocol {
            code,
            name,
            source,
        })?;
        self.i2c.write(self.address, &buf[..=n]).map_err(|source| I2cError::Bus {
            code,
            name,
            source,
        })
    }

    /// Sends a typed write command.
    pub fn write<C: Command>(&mut self, cmd: &C) -> Result<(), I2cError<I::Error>> {
        let sub = self.sub_address(C::CODE, C::I2C, C::NAME)?;
        let mut buf = [0u8; 1 + MAX_PAYLOAD_LEN];
        buf[0] = sub;
        let proto = |source| I2cError::Protocol { code: C::CODE, name: C::NAME, source };
        let n = cmd.encode(&mut buf[1..]).map_err(proto)?;
        self.i2c.write(self.address, &buf[..=n]).map_err(|source| I2cError::Bus {
            code: C::CODE,
            name: C::NAME,
            source,
        })
    }

    /// Sends a read request and decodes `reply_len` reply bytes (after the status byte;
    /// framing in the module docs).
    pub fn read<R: Read>(
        &mut self,
        req: &R,
        reply_len: usize,
    ) -> Result<R::Reply, I2cError<I::Error>> {
        let sub = self.sub_address(R::CODE, R::I2C, R::NAME)?;
        let proto = |source| I2cError::Protocol { code: R::CODE, name: R::NAME, source };
        let mut cmd = [0u8; 1 + 8];
        cmd[0] = sub;
        let n = req.encode(&mut cmd[1..]).map_err(proto)?;
        let mut buf = [0u8; 1 + MAX_PAYLOAD_LEN];
        let buf =
            buf.get_mut(..=reply_len).ok_or(proto(fringe_protocol::Error::BufferTooSmall {
                needed: reply_len,
                got: MAX_PAYLOAD_LEN,
            }))?;
        let bus = |source| I2cError::Bus { code: R::CODE, name: R::NAME, source };
        self.i2c.write(self.address, &cmd[..=n]).map_err(bus)?;
        let mut polls = 0;
        loop {
            self.i2c.read(self.address, buf).map_err(bus)?;
            polls += 1;
            let status = buf[0];
            if status & 0x02 != 0 {
                return Err(I2cError::Failed { code: R::CODE, name: R::NAME, status });
            }
            if status & 0x01 != 0 {
                break;
            }
            if polls >= READ_POLLS {
                return Err(I2cError::NotReady { code: R::CODE, name: R::NAME, polls, status });
            }
            self.delay.delay_ms(READ_POLL_MS);
        }
        <R::Reply as Payload>::decode(&buf[1..]).map_err(proto)
    }
}

impl<I: I2c, D: DelayNs> Link for I2cDlpc350<I, D> {
    type Error = I2cError<I::Error>;
    fn send(&mut self, msg: &Message) -> Result<(), Self::Error> {
        self.write_message(msg)
    }
    fn validation_status(&mut self) -> Result<ValidationStatus, Self::Error> {
        self.read(&fringe_protocol::command::pattern::GetValidationStatus, 1)
    }
    fn delay_ms(&mut self, ms: u32) {
        self.delay.delay_ms(ms);
    }
    fn check(&mut self, msg: &Message) -> Result<(), Self::Error> {
        self.sub_address(msg.code(), msg.i2c(), msg.name()).map(|_| ())
    }
    fn hardware_status(
        &mut self,
    ) -> Result<Option<fringe_protocol::command::system::HardwareStatus>, Self::Error> {
        self.read(&fringe_protocol::command::system::GetHardwareStatus, 1).map(Some)
    }
    fn status(&mut self) -> Result<Option<crate::sequence::send::DeviceStatus>, Self::Error> {
        use fringe_protocol::command::system::{GetHardwareStatus, GetMainStatus, GetSystemStatus};
        Ok(Some(crate::sequence::send::DeviceStatus {
            hardware: self.read(&GetHardwareStatus, 1)?,
            system: Some(self.read(&GetSystemStatus, 1)?),
            main: Some(self.read(&GetMainStatus, 1)?),
        }))
    }
}
