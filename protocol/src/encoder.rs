//! Message encoder: flags and sequence-byte policies of the two reference implementations.

use crate::command::{Command, Read, message::Message};
use crate::error::Result;
use crate::frame::{Direction, Flags, Frame};

/// How the sequence byte is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SeqPolicy {
    /// TI (S1/S4): an 8-bit counter used then incremented on every write; reads send 0.
    Ti,
    /// pycrafter4500 (S5): always 0.
    Zero,
}

/// Which writes request an ACK (flags bit 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AckPolicy {
    /// TI's current code (S1): every write except those with [`Command::ACK`] false.
    Ti,
    /// pycrafter4500: every write (`0x40`).
    Always,
    /// Older TI (S4) and QDSpy (S6): no write requests an ACK (`0x00`); the host must not read.
    Never,
}

/// Builds frames from typed messages, choosing flags and sequence bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Encoder {
    seq: SeqPolicy,
    ack: AckPolicy,
    next: u8,
}

impl Default for Encoder {
    fn default() -> Self {
        Self::ti()
    }
}

impl Encoder {
    /// TI's behaviour (the default): counter sequence, ACK per command.
    pub const fn ti() -> Self {
        Encoder { seq: SeqPolicy::Ti, ack: AckPolicy::Ti, next: 0 }
    }

    /// pycrafter4500's behaviour: sequence 0, every write requests an ACK.
    pub const fn pycrafter() -> Self {
        Encoder { seq: SeqPolicy::Zero, ack: AckPolicy::Always, next: 0 }
    }

    /// Any combination.
    pub const fn new(seq: SeqPolicy, ack: AckPolicy) -> Self {
        Encoder { seq, ack, next: 0 }
    }

    /// The sequence byte the next write will carry (TI policy).
    pub fn next_seq(&self) -> u8 {
        self.next
    }

    /// Sets the counter (TI policy).
    pub fn set_next_seq(&mut self, seq: u8) {
        self.next = seq;
    }

    /// Flags and sequence byte for a message of this direction and ACK preference, advancing
    /// the counter.
    pub fn header_for(&mut self, direction: Direction, command_ack: bool) -> (Flags, u8) {
        match direction {
            Direction::Read => (Flags::read(), 0),
            Direction::Write => {
                let ack = match self.ack {
                    AckPolicy::Ti => command_ack,
                    AckPolicy::Always => true,
                    AckPolicy::Never => false,
                };
                let seq = match self.seq {
                    SeqPolicy::Ti => {
                        let s = self.next;
                        self.next = self.next.wrapping_add(1);
                        s
                    }
                    SeqPolicy::Zero => 0,
                };
                (Flags::write(ack), seq)
            }
        }
    }

    /// Frame of any typed command (write or read request).
    pub fn encode<C: Command>(&mut self, cmd: &C) -> Result<Frame> {
        let (flags, seq) = self.header_for(C::DIRECTION, C::ACK);
        Frame::with_payload(flags, seq, C::CODE, |out| cmd.encode(out))
    }

    /// Frame of a read request.
    pub fn read<R: Read>(&mut self, req: &R) -> Result<Frame> {
        self.encode(req)
    }

    /// Frame of a [`Message`].
    pub fn message(&mut self, msg: &Message) -> Result<Frame> {
        let (flags, seq) = self.header_for(msg.direction(), msg.ack());
        msg.to_frame(flags, seq)
    }
}
