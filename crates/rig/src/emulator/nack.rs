//! Why the emulated DLPC350 refused a message: one typed reason per rule of the device model,
//! carrying the command code, the offending value and the limit it broke.
//!
//! Command handlers return these as `Err`; the emulator records every one (see
//! [`super::Emulator::nacks`]) and answers with the NACK flag when the message asked for a
//! reply. [`Nack::DownloadOverrun`] is the one entry recorded for a message the device
//! accepts (it ACKs and drops the extra bytes).

use fringe_protocol::Error as ProtocolError;

use super::state::Sequencer;

/// A refusal of the emulated DLPC350 (or, for [`Nack::DownloadOverrun`], a loss it accepted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Nack {
    /// The reports did not assemble into a frame (no command code is known: 0).
    #[error("malformed frame: {error}")]
    MalformedFrame {
        /// What is wrong with the frame.
        error: ProtocolError,
    },
    /// The frame carries an unknown command or a malformed or out-of-range payload.
    #[error("0x{code:04X}: {error}")]
    Undecodable {
        /// Command code of the frame.
        code: u16,
        /// What the decoder refused.
        error: ProtocolError,
    },
    /// An application command arrived while the device is in programming mode.
    #[error("0x{code:04X}: application command in programming mode")]
    ApplicationCommandInProgrammingMode {
        /// Command code.
        code: u16,
    },
    /// A bootloader command arrived in application mode (only 0x3001 enters programming mode).
    #[error(
        "0x{code:04X}: bootloader command in application mode (enter programming mode with 0x3001 first)"
    )]
    BootloaderCommandInApplicationMode {
        /// Command code.
        code: u16,
    },
    /// A message no application-mode handler accepts.
    #[error("0x{code:04X}: not an application command")]
    NotApplicationCommand {
        /// Command code.
        code: u16,
    },
    /// A message no programming-mode handler accepts.
    #[error("0x{code:04X}: not a bootloader command")]
    NotBootloaderCommand {
        /// Command code.
        code: u16,
    },
    /// A command the emulator does not model (memory access, BL_SPL_MODE).
    #[error("0x{code:04X}: {command} is not modelled")]
    NotModelled {
        /// Command code.
        code: u16,
        /// The command's name in the fact sheet.
        command: &'static str,
    },
    /// Bootloader status `0x0000`: TI's readback does not work; `0x0015` is the status read.
    #[error("0x{code:04X}: bootloader status readback does not work (use 0x0015)")]
    BootloaderStatusReadback {
        /// Command code.
        code: u16,
    },
    /// A flash type other than the M29W128GL's.
    #[error("0x{code:04X}: flash type {flash_type} is not the M29W128GL's ({supported})")]
    FlashTypeUnsupported {
        /// Command code.
        code: u16,
        /// The type asked for.
        flash_type: u8,
        /// The only type the device's flash has.
        supported: u8,
    },
    /// Erase, checksum or exit while an erase or checksum is still running.
    #[error("0x{code:04X}: flash busy until {busy_until_ms} ms (now {now_ms} ms)")]
    FlashBusy {
        /// Command code.
        code: u16,
        /// Virtual time of the command (ms).
        now_ms: u64,
        /// Virtual time at which the flash becomes ready (ms).
        busy_until_ms: u64,
    },
    /// Download data while the flash is busy: the bytes are lost.
    #[error(
        "0x{code:04X}: download while flash busy: {bytes} bytes lost (busy until {busy_until_ms} ms, now {now_ms} ms)"
    )]
    DownloadWhileBusy {
        /// Command code.
        code: u16,
        /// Bytes the message carried.
        bytes: usize,
        /// Virtual time of the command (ms).
        now_ms: u64,
        /// Virtual time at which the flash becomes ready (ms).
        busy_until_ms: u64,
    },
    /// Download data beyond the announced size: accepted (ACKed), the extra bytes dropped.
    #[error(
        "0x{code:04X}: {dropped} of {bytes} bytes beyond the download size dropped ({remaining} of {size} bytes were left)"
    )]
    DownloadOverrun {
        /// Command code.
        code: u16,
        /// Bytes the message carried.
        bytes: usize,
        /// Bytes dropped.
        dropped: usize,
        /// Bytes of the download still expected before this message.
        remaining: usize,
        /// The announced download size (`0x002C`).
        size: usize,
    },
    /// In standby only power control, software reset and reads are accepted.
    #[error("0x{code:04X}: device in standby: leave standby first (power control 0x0200)")]
    Standby {
        /// Command code.
        code: u16,
    },
    /// An image index at or beyond the number of images in flash.
    #[error("0x{code:04X}: image {index} not in flash ({images} images)")]
    ImageNotInFlash {
        /// Command code.
        code: u16,
        /// The image asked for.
        index: u32,
        /// Images in flash.
        images: u32,
    },
    /// An image range that is empty or reaches beyond the images in flash.
    #[error(
        "0x{code:04X}: images {start}+{count} not in flash ({images} images; count at least 1)"
    )]
    ImageRangeNotInFlash {
        /// Command code.
        code: u16,
        /// First image.
        start: u32,
        /// Number of images.
        count: u32,
        /// Images in flash.
        images: u32,
    },
    /// Pattern sequence start while the display is in video mode.
    #[error("0x{code:04X}: start in video mode (display mode 0x1A1B must be pattern mode)")]
    StartInVideoMode {
        /// Command code.
        code: u16,
    },
    /// Pattern sequence start without a validation since the last configuration change.
    #[error("0x{code:04X}: start: sequence not validated since its last change (0x1A1A)")]
    StartNotValidated {
        /// Command code.
        code: u16,
    },
    /// Pattern sequence start after a validation that set an error bit.
    #[error(
        "0x{code:04X}: start: sequence failed validation (0x{status:02x}; error bits 0x{errors:02x})"
    )]
    StartFailedValidation {
        /// Command code.
        code: u16,
        /// The validation status byte.
        status: u8,
        /// The error bits that forbid a start.
        errors: u8,
    },
    /// A configuration change while the sequencer runs or is paused.
    #[error(
        "0x{code:04X}: stop the pattern sequence before changing its configuration (sequencer {sequencer:?})"
    )]
    SequenceNotStopped {
        /// Command code.
        code: u16,
        /// The sequencer's state.
        sequencer: Sequencer,
    },
    /// Validation while the sequencer runs or is paused.
    #[error("0x{code:04X}: validate while the sequence runs (sequencer {sequencer:?})")]
    ValidateWhileRunning {
        /// Command code.
        code: u16,
        /// The sequencer's state.
        sequencer: Sequencer,
    },
    /// Image load time read without an image load timing request (`0x1A3A` write).
    #[error("0x{code:04X}: no image load timing requested")]
    NoImageLoadTiming {
        /// Command code.
        code: u16,
    },
    /// Mailbox data read or written with the mailbox closed.
    #[error("0x{code:04X}: mailbox closed (open a LUT with 0x1A33 first)")]
    MailboxClosed {
        /// Command code.
        code: u16,
    },
    /// Mailbox data with the var-exp LUT open: its entries go through 0x1A3E.
    #[error("0x{code:04X}: the var-exp LUT is read and written with 0x1A3E, not the mailbox")]
    VarExpLutThroughMailbox {
        /// Command code.
        code: u16,
    },
    /// Mailbox read at an offset where the open LUT holds nothing.
    #[error("0x{code:04X}: open LUT is empty at offset {offset} ({entries} entries written)")]
    MailboxEmpty {
        /// Command code.
        code: u16,
        /// The mailbox offset.
        offset: usize,
        /// Entries written to the open LUT.
        entries: usize,
    },
    /// Image-LUT data reaching beyond the LUT's size.
    #[error("0x{code:04X}: image LUT {offset}+{entries} entries exceed {max}")]
    ImageLutOverflow {
        /// Command code.
        code: u16,
        /// The mailbox offset.
        offset: usize,
        /// Entries in the message.
        entries: usize,
        /// Entries the LUT holds in the current trigger mode.
        max: usize,
    },
    /// Pattern-LUT data whose length is not whole 3-byte entries.
    #[error("0x{code:04X}: pattern LUT data of {bytes} bytes is not a multiple of 3 bytes")]
    PatternLutPartialEntry {
        /// Command code.
        code: u16,
        /// Bytes in the message.
        bytes: usize,
    },
    /// Pattern-LUT data reaching beyond the LUT's size.
    #[error("0x{code:04X}: pattern LUT {offset}+{entries} entries exceed {max}")]
    PatternLutOverflow {
        /// Command code.
        code: u16,
        /// The mailbox offset.
        offset: usize,
        /// Entries in the message.
        entries: usize,
        /// Entries the LUT holds.
        max: usize,
    },
    /// A pattern-LUT entry that does not decode.
    #[error("0x{code:04X}: pattern LUT entry {index} of the message: {error}")]
    PatternLutEntry {
        /// Command code.
        code: u16,
        /// Entry index within the message.
        index: usize,
        /// What the decoder refused.
        error: ProtocolError,
    },
    /// Var-exp LUT read of an entry never written.
    #[error("0x{code:04X}: var-exp LUT entry {index} not written")]
    VarExpEntryNotWritten {
        /// Command code.
        code: u16,
        /// The entry (var-exp offset).
        index: usize,
    },
    /// Validation status read before any validation since the last configuration change.
    #[error("0x{code:04X}: no validation started (0x1A1A)")]
    NoValidation {
        /// Command code.
        code: u16,
    },
}

impl Nack {
    /// The command code concerned (0 for a malformed frame).
    pub fn code(&self) -> u16 {
        use Nack::*;
        match *self {
            MalformedFrame { .. } => 0,
            Undecodable { code, .. }
            | ApplicationCommandInProgrammingMode { code }
            | BootloaderCommandInApplicationMode { code }
            | NotApplicationCommand { code }
            | NotBootloaderCommand { code }
            | NotModelled { code, .. }
            | BootloaderStatusReadback { code }
            | FlashTypeUnsupported { code, .. }
            | FlashBusy { code, .. }
            | DownloadWhileBusy { code, .. }
            | DownloadOverrun { code, .. }
            | Standby { code }
            | ImageNotInFlash { code, .. }
            | ImageRangeNotInFlash { code, .. }
            | StartInVideoMode { code }
            | StartNotValidated { code }
            | StartFailedValidation { code, .. }
            | SequenceNotStopped { code, .. }
            | ValidateWhileRunning { code, .. }
            | NoImageLoadTiming { code }
            | MailboxClosed { code }
            | VarExpLutThroughMailbox { code }
            | MailboxEmpty { code, .. }
            | ImageLutOverflow { code, .. }
            | PatternLutPartialEntry { code, .. }
            | PatternLutOverflow { code, .. }
            | PatternLutEntry { code, .. }
            | VarExpEntryNotWritten { code, .. }
            | NoValidation { code } => code,
        }
    }
}
