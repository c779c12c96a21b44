//! Turntables: the [`Turntable`] trait, the link client that speaks to the controller firmware
//! over any byte stream ([`LinkTurntable`]), the serial-port backend ([`open_serial`]) and the
//! controller simulator ([`SimController`]: the same firmware core behind a pseudo-terminal).
//!
//! ```text
//!  fringe turntable / scan ──► Turntable ──► LinkTurntable<P: Read + Write>
//!                                             ├─ serial port (USB CDC, /dev/ttyACM0)
//!                                             └─ pty ◄──► SimController thread:
//!                                                firmware Controller + virtual STEP/DIR driver
//! ```

mod client;
mod sim;

pub use client::{LinkTurntable, open_serial};
pub use sim::{SimController, SimOptions};

use fringe_protocol::link::{LinkError, StageConfig, Status, Version};

/// What can go wrong talking to a turntable.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TurntableError {
    /// The port could not be opened or failed.
    #[error("turntable port {port}: {message}")]
    Port {
        /// The port's path.
        port: String,
        /// The OS or driver message.
        message: String,
    },
    /// Reading or writing the port failed.
    #[error("turntable link: {0}")]
    Io(#[from] std::io::Error),
    /// No reply within the time allowed.
    #[error("turntable did not answer request {id} ({request}) within {ms} ms")]
    Timeout {
        /// The request id.
        id: u16,
        /// The request's name.
        request: &'static str,
        /// The time waited.
        ms: u64,
    },
    /// The controller refused or failed a request.
    #[error("turntable {request}: {error}")]
    Controller {
        /// The request's name.
        request: &'static str,
        /// The controller's reason.
        error: LinkError,
    },
    /// The controller answered with something that does not fit the request.
    #[error("turntable {request}: unexpected answer")]
    Unexpected {
        /// The request's name.
        request: &'static str,
    },
    /// An angle that is not a finite number.
    #[error("angle {0} is not a finite number of degrees")]
    BadAngle(f64),
}

/// Who answered a hello.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerInfo {
    /// Link protocol version.
    pub protocol: u16,
    /// Firmware version.
    pub firmware: Version,
    /// Board name.
    pub board: String,
}

/// A rotary stage under the object.
pub trait Turntable {
    /// Checks the link version and names the controller.
    fn hello(&mut self) -> Result<ControllerInfo, TurntableError>;
    /// Position and state.
    fn status(&mut self) -> Result<Status, TurntableError>;
    /// Energises the motor and finds the home switch.
    fn home(&mut self) -> Result<Status, TurntableError>;
    /// Turns to table angle `deg` (any value, taken modulo 360°) the short way, settled.
    fn goto_deg(&mut self, deg: f64) -> Result<Status, TurntableError>;
    /// The stage configuration.
    fn config(&mut self) -> Result<StageConfig, TurntableError>;
}

/// Table angle of a status, degrees in `[0, 360)`.
pub fn status_deg(status: &Status) -> f64 {
    f64::from(status.angle_udeg) * 1e-6
}

/// `deg` as microdegrees in `[0, 360°)`.
pub fn deg_to_udeg(deg: f64) -> Result<i32, TurntableError> {
    if !deg.is_finite() {
        return Err(TurntableError::BadAngle(deg));
    }
    let u = (deg.rem_euclid(360.0) * 1e6).round() as i64;
    Ok((u % 360_000_000) as i32)
}
