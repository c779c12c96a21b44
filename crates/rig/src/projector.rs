//! The projector as a capture sees it: play a planned pattern sequence, stop it.
//!
//! Implemented for every DLPC350 [`Device`] (hidapi, the emulator, recordings): playing
//! validates the plan offline, sends it, lets the device validate it and starts it
//! ([`fringe_firmware::sequence::send::execute`]).

use fringe_firmware::sequence::plan::SequencePlan;
use fringe_firmware::sequence::send::{SendError, SendOptions, execute};
use fringe_protocol::prelude::PatternDisplay;
use fringe_protocol::{Device, DeviceError, Transport};

/// A projector that plays planned sequences.
pub trait SequenceProjector {
    /// Loads `plan`, validates it and starts it.
    fn play(&mut self, plan: &SequencePlan) -> Result<(), ProjectorError>;
    /// Stops the sequencer (the next play begins at the first pattern).
    fn stop(&mut self) -> Result<(), ProjectorError>;
}

/// Why a sequence did not play.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProjectorError {
    /// The device NACKed a command.
    #[error("projector NACK: {0}")]
    Nack(String),
    /// The link failed (USB error, disconnect, timeout).
    #[error("projector link: {0}")]
    Link(String),
    /// The plan was refused (offline or by the device's validation).
    #[error("projector refused the sequence: {0}")]
    Refused(String),
}

fn classify<E: std::fmt::Display>(e: DeviceError<E>) -> ProjectorError {
    if e.is_nack() {
        ProjectorError::Nack(e.to_string())
    } else {
        ProjectorError::Link(e.to_string())
    }
}

impl<T: Transport> SequenceProjector for Device<T>
where
    T::Error: std::fmt::Display,
{
    fn play(&mut self, plan: &SequencePlan) -> Result<(), ProjectorError> {
        match execute(self, plan, &SendOptions::ti()) {
            Ok(_) => Ok(()),
            Err(SendError::Link(e)) => Err(classify(e)),
            Err(e) => Err(ProjectorError::Refused(e.to_string())),
        }
    }

    fn stop(&mut self) -> Result<(), ProjectorError> {
        self.send(&PatternDisplay::Stop.into()).map(|_| ()).map_err(classify)
    }
}
