//! The request and answer types of the host ↔ turntable-controller link.
//!
//! Every [`Request`] gets exactly one [`Reply`], which echoes the request's id and carries either
//! an [`Answer`] or a typed [`LinkError`]. Angles travel as integer microdegrees and positions as
//! integer microsteps, so nothing on the wire is rounded twice.

use serde::{Deserialize, Serialize};

/// Most trigger timestamps one [`Answer::Triggers`] carries (the rest stay queued).
pub const MAX_STAMPS: usize = 16;

/// A firmware's semantic version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Version {
    /// Incompatible changes.
    pub major: u16,
    /// Added features.
    pub minor: u16,
    /// Fixes.
    pub patch: u16,
}

/// The mechanics and driver timing of a turntable stage.
///
/// Speeds and accelerations are in microsteps of the motor (what the STEP pin counts); the table
/// turns once every `full_steps_per_rev · microsteps · gear_num / gear_den` of them, which must be
/// a whole number so that angle zero is the same microstep on every turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageConfig {
    /// Motor full steps per motor turn (200 for a 1.8° motor).
    pub full_steps_per_rev: u16,
    /// Driver microstepping (1, 2, 4 … 256), as set on the driver's MS pins or UART.
    pub microsteps: u16,
    /// Motor turns per table turn, numerator (e.g. 144 for a 144:1 worm).
    pub gear_num: u16,
    /// Motor turns per table turn, denominator.
    pub gear_den: u16,
    /// Cruise speed, microsteps per second.
    pub max_speed_sps: u32,
    /// Acceleration and deceleration, microsteps per second².
    pub accel_sps2: u32,
    /// STEP high time, ns (A4988: ≥ 1000, TMC2209: ≥ 100).
    pub pulse_ns: u32,
    /// Wait after a DIR change before the next STEP edge, ns (A4988: ≥ 200).
    pub dir_setup_ns: u32,
    /// ENABLE is active low (A4988, TMC2209 EN pin).
    pub enable_active_low: bool,
    /// The home switch reads low when pressed (a switch to ground with a pull-up).
    pub home_active_low: bool,
    /// Homing searches in the positive direction.
    pub home_positive: bool,
    /// Homing speed, microsteps per second (constant, no ramp).
    pub home_speed_sps: u32,
    /// Table position of the home switch's edge, microsteps from angle zero.
    pub home_offset_steps: i32,
    /// Half-width of the positions where the home switch may read pressed, microsteps; the
    /// switch pressed outside it, or never pressed while passing its edge, is a stall
    /// (lost steps). 0 turns the check off.
    pub index_window_steps: u32,
    /// Travel limit either side of angle zero for a stage with a cable, microsteps; 0 means
    /// endless rotation.
    pub travel_limit_steps: u32,
    /// Wait after every move before it is reported done, ms (vibration settling).
    pub settle_ms: u32,
}

impl StageConfig {
    /// A 1.8° motor, 16 microsteps, 4:1 belt (12 800 microsteps per table turn), A4988 timing:
    /// 90°/s cruise, 180°/s².
    pub const DEFAULT: StageConfig = StageConfig {
        full_steps_per_rev: 200,
        microsteps: 16,
        gear_num: 4,
        gear_den: 1,
        max_speed_sps: 3200,
        accel_sps2: 6400,
        pulse_ns: 2000,
        dir_setup_ns: 1000,
        enable_active_low: true,
        home_active_low: true,
        home_positive: true,
        home_speed_sps: 800,
        home_offset_steps: 0,
        index_window_steps: 0,
        travel_limit_steps: 0,
        settle_ms: 200,
    };
}

impl Default for StageConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How projector trigger-out pulses are routed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TriggerConfig {
    /// Generate a camera trigger pulse from the projector's trigger-out.
    pub camera: bool,
    /// Fire the camera on every `divider`-th projector pulse (1 = every one; 0 is refused).
    pub divider: u16,
    /// Camera trigger pulse width, µs.
    pub width_us: u32,
}

/// A request from the host. New variants are added at the end only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Request {
    /// Exchange versions; the host sends its link protocol version.
    Hello {
        /// The host's [`super::PROTOCOL_VERSION`].
        protocol: u16,
    },
    /// Report position and state.
    Status,
    /// Find the home switch and set angle zero from it.
    Home,
    /// Turn to an absolute table angle the shortest way (within travel limits).
    Goto {
        /// Target angle, microdegrees (any value; taken modulo one turn).
        angle_udeg: i32,
    },
    /// Turn by a relative number of microsteps.
    Move {
        /// Signed microsteps.
        steps: i32,
    },
    /// Energise (true) or free (false) the motor.
    Enable(bool),
    /// Read the stage configuration.
    GetConfig,
    /// Replace the stage configuration (checked first; clears the homed state).
    SetConfig(StageConfig),
    /// Set up trigger routing (clears the trigger counters).
    Trigger(TriggerConfig),
    /// Take up to [`MAX_STAMPS`] queued projector-pulse timestamps.
    ReadTriggers,
}

/// What the controller reports about itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Status {
    /// Absolute position, microsteps from angle zero (never wrapped).
    pub position_steps: i64,
    /// Table angle in `[0, 360°)`, microdegrees.
    pub angle_udeg: i32,
    /// Microsteps per table turn.
    pub steps_per_rev: u32,
    /// Angle zero has been set by homing.
    pub homed: bool,
    /// The motor is energised.
    pub enabled: bool,
    /// Projector trigger pulses counted since routing was set up.
    pub triggers: u32,
    /// Camera trigger pulses generated.
    pub camera_triggers: u32,
}

/// The result of a request that succeeded.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Answer {
    /// Reply to [`Request::Hello`].
    Hello {
        /// The controller's link protocol version.
        protocol: u16,
        /// The firmware version.
        firmware: Version,
        /// Board name ("rp2040-pico", "simulator" …).
        board: heapless::String<24>,
    },
    /// The request was carried out; the state afterwards.
    Done(Status),
    /// Reply to [`Request::GetConfig`].
    Config(StageConfig),
    /// Reply to [`Request::ReadTriggers`].
    Triggers {
        /// Projector pulses counted in total.
        count: u32,
        /// Timestamps (µs, controller clock) of the oldest queued pulses.
        stamps_us: heapless::Vec<u64, MAX_STAMPS>,
        /// Pulses whose timestamp was dropped because the queue was full.
        dropped: u32,
    },
}

/// A configurable value, as named in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Field {
    /// [`StageConfig::full_steps_per_rev`].
    FullStepsPerRev,
    /// [`StageConfig::microsteps`].
    Microsteps,
    /// [`StageConfig::gear_num`].
    GearNum,
    /// [`StageConfig::gear_den`].
    GearDen,
    /// Microsteps per table turn (`full_steps_per_rev · microsteps · gear_num / gear_den`, whole).
    StepsPerRev,
    /// [`StageConfig::max_speed_sps`].
    MaxSpeed,
    /// [`StageConfig::accel_sps2`].
    Accel,
    /// [`StageConfig::pulse_ns`].
    PulseWidth,
    /// [`StageConfig::home_speed_sps`].
    HomeSpeed,
    /// [`StageConfig::settle_ms`].
    Settle,
    /// [`TriggerConfig::divider`].
    Divider,
    /// [`TriggerConfig::width_us`].
    TriggerWidth,
    /// [`StageConfig::index_window_steps`].
    IndexWindow,
    /// [`StageConfig::home_offset_steps`].
    HomeOffset,
}

impl core::fmt::Display for Field {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = match self {
            Field::FullStepsPerRev => "full_steps_per_rev",
            Field::Microsteps => "microsteps",
            Field::GearNum => "gear_num",
            Field::GearDen => "gear_den",
            Field::StepsPerRev => "steps_per_rev",
            Field::MaxSpeed => "max_speed_sps",
            Field::Accel => "accel_sps2",
            Field::PulseWidth => "pulse_ns",
            Field::HomeSpeed => "home_speed_sps",
            Field::Settle => "settle_ms",
            Field::Divider => "divider",
            Field::TriggerWidth => "width_us",
            Field::IndexWindow => "index_window_steps",
            Field::HomeOffset => "home_offset_steps",
        };
        f.write_str(name)
    }
}

/// Why a request failed (or why a frame could not be read as one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The frame's COBS encoding is broken.
    #[error("frame is not valid COBS")]
    BadFraming,
    /// The frame's CRC-32 does not match its contents.
    #[error("frame CRC mismatch")]
    BadCrc,
    /// The frame is longer than the controller's buffer.
    #[error("frame longer than {max} bytes")]
    TooLong {
        /// The limit, bytes.
        max: u16,
    },
    /// The frame is too short to hold an id and a CRC.
    #[error("frame truncated")]
    Truncated,
    /// The frame is intact but its request is unknown (a newer host?).
    #[error("unknown request")]
    UnknownRequest,
    /// The host speaks another link protocol version.
    #[error("link protocol {host} is not supported (controller speaks {controller})")]
    VersionMismatch {
        /// The host's version.
        host: u16,
        /// The controller's version.
        controller: u16,
    },
    /// A configuration value is out of range.
    #[error("{field} = {value} is out of range ({min}..={max})")]
    OutOfRange {
        /// Which field.
        field: Field,
        /// The value given.
        value: i64,
        /// Smallest allowed.
        min: i64,
        /// Largest allowed.
        max: i64,
    },
    /// An absolute move was asked for before homing.
    #[error("stage is not homed")]
    NotHomed,
    /// The motor is disabled.
    #[error("motor is disabled")]
    Disabled,
    /// The home switch was not found within the search distance.
    #[error("home switch not found within {searched} microsteps")]
    HomeNotFound {
        /// Microsteps searched.
        searched: u32,
    },
    /// The home switch disagreed with the counted position: steps were lost. The stage must be
    /// homed again.
    #[error("stall: index seen at {position} microsteps, expected {expected}")]
    Stall {
        /// Counted position when the disagreement was found.
        position: i64,
        /// Where the switch edge should have been.
        expected: i64,
    },
    /// The move would leave the travel limits.
    #[error("target {target} microsteps is outside the travel limit ±{limit}")]
    Limit {
        /// The target position.
        target: i64,
        /// The limit.
        limit: u32,
    },
    /// A pin or other hardware operation failed.
    #[error("hardware fault")]
    Hardware,
}

/// The answer to one request: its id (none when the frame was too damaged to read one) and
/// the result.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reply {
    /// The id of the request answered.
    pub id: Option<u16>,
    /// What happened.
    pub result: Result<Answer, LinkError>,
}
