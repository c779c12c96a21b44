//! The byte-moving transport trait and [`Device`], the one send boundary that turns typed
//! commands into reports and replies into typed values (errors tagged with the command).

use crate::command::{Command, Get, Read, Register, message::Message, message::ReplyData};
use crate::encoder::Encoder;
use crate::error::Error;
use crate::frame::{Frame, REPORT_LEN, Reply, ReplyAssembler};

/// Moves 64-byte HID reports; knows nothing of the protocol.
pub trait Transport {
    /// Transport failure (USB error, disconnect, replay divergence…).
    type Error;

    /// Sends one OUT report (64 bytes, no report-ID byte).
    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error>;

    /// Receives one IN report; `Ok(false)` when nothing arrived within `timeout_ms`.
    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error>;

    /// Closes and re-opens the device after it re-enumerated (programming mode enter/exit,
    /// software reset). Default: nothing to do.
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }

    /// Waits `ms` milliseconds (real time on hardware, virtual time on the emulator).
    fn delay_ms(&mut self, ms: u32) {
        let _ = ms;
    }
}

impl<T: Transport + ?Sized> Transport for &mut T {
    type Error = T::Error;
    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        (**self).write_report(report)
    }
    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        (**self).read_report(report, timeout_ms)
    }
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        (**self).reconnect()
    }
    fn delay_ms(&mut self, ms: u32) {
        (**self).delay_ms(ms)
    }
}

#[cfg(feature = "alloc")]
impl<T: Transport + ?Sized> Transport for alloc::boxed::Box<T> {
    type Error = T::Error;
    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        (**self).write_report(report)
    }
    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        (**self).read_report(report, timeout_ms)
    }
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        (**self).reconnect()
    }
    fn delay_ms(&mut self, ms: u32) {
        (**self).delay_ms(ms)
    }
}

/// A failed exchange with the device, tagged with the command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DeviceError<E> {
    /// The transport failed.
    #[error("{name} (0x{code:04x}): {source}")]
    Transport {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// The transport's error.
        source: E,
    },
    /// Encoding, reply parsing, or a NACK.
    #[error("{name} (0x{code:04x}): {source}")]
    Protocol {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// What went wrong.
        source: Error,
    },
    /// No reply arrived in time.
    #[error("{name} (0x{code:04x}): no reply within {timeout_ms} ms")]
    Timeout {
        /// Command code.
        code: u16,
        /// Command name.
        name: &'static str,
        /// The timeout.
        timeout_ms: u32,
    },
}

impl<E> DeviceError<E> {
    /// The command code the error belongs to.
    pub fn code(&self) -> u16 {
        match self {
            DeviceError::Transport { code, .. }
            | DeviceError::Protocol { code, .. }
            | DeviceError::Timeout { code, .. } => *code,
        }
    }

    /// True when the device answered with a NACK.
    pub fn is_nack(&self) -> bool {
        matches!(self, DeviceError::Protocol { source: Error::Nack { .. }, .. })
    }
}

/// A DLPC350 driven over a [`Transport`].
#[derive(Debug)]
pub struct Device<T> {
    transport: T,
    encoder: Encoder,
    timeout_ms: u32,
}

impl<T: Transport> Device<T> {
    /// Read timeout of TI's and QDSpy's code.
    pub const DEFAULT_TIMEOUT_MS: u32 = 2000;

    /// A device with TI's encoder policy and a 2000 ms read timeout.
    pub fn new(transport: T) -> Self {
        Self::with_encoder(transport, Encoder::ti())
    }

    /// A device with a chosen encoder policy.
    pub fn with_encoder(transport: T, encoder: Encoder) -> Self {
        Device { transport, encoder, timeout_ms: Self::DEFAULT_TIMEOUT_MS }
    }

    /// Sets the read timeout.
    pub fn set_timeout_ms(&mut self, ms: u32) {
        self.timeout_ms = ms;
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The transport, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// The encoder (sequence counter).
    pub fn encoder_mut(&mut self) -> &mut Encoder {
        &mut self.encoder
    }

    /// Gives the transport back.
    pub fn release(self) -> T {
        self.transport
    }

    /// Re-opens the device after re-enumeration.
    pub fn reconnect(&mut self) -> Result<(), T::Error> {
        self.transport.reconnect()
    }

    /// Waits (virtual time on the emulator).
    pub fn delay_ms(&mut self, ms: u32) {
        self.transport.delay_ms(ms)
    }

    /// Sends a prepared frame and, if it requests one, reads and checks the reply.
    pub fn send_frame(
        &mut self,
        frame: &Frame,
        name: &'static str,
    ) -> Result<Option<Reply>, DeviceError<T::Error>> {
        let code = frame.code();
        for report in frame.reports() {
            self.transport.write_report(&report).map_err(|source| DeviceError::Transport {
                code,
                name,
                source,
            })?;
        }
        if !frame.flags().wants_reply() {
            return Ok(None);
        }
        let mut asm = ReplyAssembler::new();
        let mut report = [0u8; REPORT_LEN];
        loop {
            let got = self
                .transport
                .read_report(&mut report, self.timeout_ms)
                .map_err(|source| DeviceError::Transport { code, name, source })?;
            if !got {
                return Err(DeviceError::Timeout { code, name, timeout_ms: self.timeout_ms });
            }
            let proto = |source| DeviceError::Protocol { code, name, source };
            if let Some(reply) = asm.push(&report).map_err(proto)? {
                reply.check(frame.flags().is_read()).map_err(proto)?;
                return Ok(Some(reply));
            }
        }
    }

    /// Sends a write command (reading its ACK if the policy requests one).
    pub fn write<C: Command>(&mut self, cmd: &C) -> Result<(), DeviceError<T::Error>> {
        let frame = self.encoder.encode(cmd).map_err(|source| DeviceError::Protocol {
            code: C::CODE,
            name: C::NAME,
            source,
        })?;
        self.send_frame(&frame, C::NAME).map(|_| ())
    }

    /// Sends a read request and decodes its reply.
    pub fn read<R: Read>(&mut self, req: &R) -> Result<R::Reply, DeviceError<T::Error>> {
        let proto = |source| DeviceError::Protocol { code: R::CODE, name: R::NAME, source };
        let frame = self.encoder.read(req).map_err(proto)?;
        let reply = self.send_frame(&frame, R::NAME)?;
        match reply {
            Some(r) => <R::Reply as crate::command::Payload>::decode_reply(r.data()).map_err(proto),
            None => Err(proto(Error::EmptyReply)),
        }
    }

    /// Reads back a register.
    pub fn get<R: Register>(&mut self) -> Result<R, DeviceError<T::Error>> {
        self.read(&Get::<R>::new())
    }

    /// Sends any message; returns the decoded reply of a read.
    pub fn send(&mut self, msg: &Message) -> Result<Option<ReplyData>, DeviceError<T::Error>> {
        let proto = |source| DeviceError::Protocol { code: msg.code(), name: msg.name(), source };
        let frame = self.encoder.message(msg).map_err(proto)?;
        match self.send_frame(&frame, msg.name())? {
            Some(r) if frame.flags().is_read() => msg.parse_device_reply(r.data()).map_err(proto),
            _ => Ok(None),
        }
    }
}
