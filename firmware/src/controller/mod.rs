//! The turntable controller core: hardware-independent, generic over embedded-hal 1.0.
//!
//! ```text
//!  host ─USB CDC─► Controller::feed ─► FrameDecoder ─► Request ─► Stepper / TriggerRouter
//!                       ◄─ one Reply frame per frame received ◄──┘
//!  Stepper:  STEP/DIR/ENABLE (OutputPin), home switch (InputPin), DelayNs
//!            trapezoidal Ramp, homing, shortest absolute moves, travel limit, index check
//!  TriggerRouter: projector TRIG_OUT pulses counted + timestamped, camera trigger derived
//! ```
//!
//! * [`config`]: checks a [`StageConfig`](fringe_protocol::link::StageConfig); angle ↔ step;
//! * [`ramp`]: the trapezoidal profile in exact nanoseconds;
//! * [`stepper`]: the stage driver;
//! * [`trigger`]: trigger counting and routing;
//! * [`service`]: the request loop over the link of `fringe_protocol::link`.

pub mod config;
pub mod ramp;
pub mod service;
pub mod stepper;
pub mod trigger;

pub use ramp::Ramp;
pub use service::{Controller, FIRMWARE_VERSION};
pub use stepper::Stepper;
pub use trigger::TriggerRouter;
