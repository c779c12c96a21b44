//! The stepper stage: STEP/DIR/ENABLE outputs, a home switch, a delay source.
//!
//! Position is an `i64` count of microsteps from angle zero, changed by exactly one per STEP
//! pulse emitted; angles are derived from it, never accumulated, so thousands of moves leave
//! no drift. Pin errors become [`LinkError::Hardware`].

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{InputPin, OutputPin};
use fringe_protocol::link::{LinkError, StageConfig};

use super::config::{self, shortest, steps_to_udeg, udeg_to_steps};
use super::ramp::Ramp;

/// The longest single `delay_ns` call (longer waits are split).
const MAX_DELAY_NS: u64 = 1_000_000_000;

/// A turntable stage driven by a STEP/DIR driver (A4988, DRV8825, TMC2209 in STEP/DIR mode).
#[derive(Debug)]
pub struct Stepper<STEP, DIR, EN, HOME, D> {
    step: STEP,
    dir: DIR,
    enable: EN,
    home: HOME,
    delay: D,
    cfg: StageConfig,
    steps_per_rev: u32,
    position: i64,
    homed: bool,
    enabled: bool,
    forward: Option<bool>,
}

fn hw<E>(_: E) -> LinkError {
    LinkError::Hardware
}

impl<STEP, DIR, EN, HOME, D> Stepper<STEP, DIR, EN, HOME, D>
where
    STEP: OutputPin,
    DIR: OutputPin,
    EN: OutputPin,
    HOME: InputPin,
    D: DelayNs,
{
    /// Takes the pins and delay; checks `cfg`. The motor starts disabled (ENABLE driven
    /// inactive, STEP low) and not homed.
    pub fn new(
        cfg: StageConfig,
        step: STEP,
        dir: DIR,
        enable: EN,
        home: HOME,
        delay: D,
    ) -> Result<Self, LinkError> {
        let steps_per_rev = config::validate(&cfg)?;
        let mut s = Self {
            step,
            dir,
            enable,
            home,
            delay,
            cfg,
            steps_per_rev,
            position: 0,
            homed: false,
            enabled: false,
            forward: None,
        };
        s.step.set_low().map_err(hw)?;
        s.set_enabled(false)?;
        Ok(s)
    }

    /// Gives the pins and delay back.
    pub fn release(self) -> (STEP, DIR, EN, HOME, D) {
        (self.step, self.dir, self.enable, self.home, self.delay)
    }

    /// The configuration in force.
    pub fn config(&self) -> &StageConfig {
        &self.cfg
    }

    /// Replaces the configuration after checking it; the stage must be homed again.
    pub fn set_config(&mut self, cfg: StageConfig) -> Result<(), LinkError> {
        self.steps_per_rev = config::validate(&cfg)?;
        let enabled = self.enabled;
        self.cfg = cfg;
        self.homed = false;
        self.set_enabled(enabled)
    }

    /// Microsteps per table turn.
    pub fn steps_per_rev(&self) -> u32 {
        self.steps_per_rev
    }

    /// Absolute position, microsteps from angle zero.
    pub fn position(&self) -> i64 {
        self.position
    }

    /// Table angle in `[0, 360°)`, microdegrees.
    pub fn angle_udeg(&self) -> i32 {
        steps_to_udeg(self.position, self.steps_per_rev)
    }

    /// Angle zero has been set by [`Stepper::home`].
    pub fn is_homed(&self) -> bool {
        self.homed
    }

    /// The motor is energised.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// Energises or frees the motor. Freeing it loses the homed state (the table may turn).
    pub fn set_enabled(&mut self, on: bool) -> Result<(), LinkError> {
        let high = on != self.cfg.enable_active_low;
        if high {
            self.enable.set_high().map_err(hw)?;
        } else {
            self.enable.set_low().map_err(hw)?;
        }
        if !on {
            self.homed = false;
        }
        self.enabled = on;
        Ok(())
    }

    /// Turns to table angle `udeg` the shortest way allowed by the travel limit.
    pub fn goto_angle(&mut self, udeg: i32) -> Result<(), LinkError> {
        if !self.homed {
            return Err(LinkError::NotHomed);
        }
        let target = udeg_to_steps(udeg, self.steps_per_rev);
        let mut d = shortest(self.position, target, self.steps_per_rev);
        let limit = self.cfg.travel_limit_steps;
        if limit > 0 && (self.position + d).unsigned_abs() > u64::from(limit) {
            // The other way round, if that one stays inside.
            let spr = i64::from(self.steps_per_rev);
            let other = if d > 0 { d - spr } else { d + spr };
            if (self.position + other).unsigned_abs() > u64::from(limit) {
                return Err(LinkError::Limit { target: self.position + d, limit });
            }
            d = other;
        }
        self.move_by(d)
    }

    /// Turns by `delta` microsteps on a trapezoidal ramp, then waits the settling time.
    pub fn move_by(&mut self, delta: i64) -> Result<(), LinkError> {
        if !self.enabled {
            return Err(LinkError::Disabled);
        }
        let limit = self.cfg.travel_limit_steps;
        if limit > 0 && self.homed && (self.position + delta).unsigned_abs() > u64::from(limit) {
            return Err(LinkError::Limit { target: self.position + delta, limit });
        }
        let n = u32::try_from(delta.unsigned_abs())
            .map_err(|_| LinkError::Limit { target: self.position + delta, limit: u32::MAX })?;
        if n == 0 {
            return Ok(());
        }
        self.set_direction(delta > 0)?;
        let ramp = Ramp::new(n, self.cfg.max_speed_sps, self.cfg.accel_sps2);
        let pulse = u64::from(self.cfg.pulse_ns);
        let mut last = 0;
        for i in 1..=n {
            let t = ramp.time_ns(i);
            let busy = if i > 1 { pulse } else { 0 };
            self.wait((t - last).saturating_sub(busy));
            self.pulse(delta > 0)?;
            last = t;
            self.check_index()?;
        }
        self.settle()
    }

    /// Finds the home switch at the homing speed (backing off first if it is already pressed)
    /// and sets the position of its edge to `home_offset_steps`.
    pub fn home(&mut self) -> Result<(), LinkError> {
        if !self.enabled {
            return Err(LinkError::Disabled);
        }
        self.homed = false;
        let fwd = self.cfg.home_positive;
        let spr = self.steps_per_rev;
        let back_off = spr / 4;
        self.crawl(!fwd, back_off, false)?;
        self.crawl(fwd, spr + spr / 4, true)?;
        self.position = i64::from(self.cfg.home_offset_steps);
        self.homed = true;
        self.settle()
    }

    /// Steps at the homing speed in direction `fwd` until the switch reads `pressed`, at most
    /// `max` steps.
    fn crawl(&mut self, fwd: bool, max: u32, pressed: bool) -> Result<(), LinkError> {
        let interval = 1_000_000_000 / u64::from(self.cfg.home_speed_sps);
        let pulse = u64::from(self.cfg.pulse_ns);
        self.set_direction(fwd)?;
        for _ in 0..max {
            if self.switch_pressed()? == pressed {
                return Ok(());
            }
            self.pulse(fwd)?;
            self.wait(interval.saturating_sub(pulse));
        }
        if self.switch_pressed()? == pressed {
            return Ok(());
        }
        Err(LinkError::HomeNotFound { searched: max })
    }

    fn switch_pressed(&mut self) -> Result<bool, LinkError> {
        let high = self.home.is_high().map_err(hw)?;
        Ok(high != self.cfg.home_active_low)
    }

    /// With an index window set and the stage homed: the switch pressed away from its edge
    /// means the counted position no longer matches the table (lost steps).
    fn check_index(&mut self) -> Result<(), LinkError> {
        let window = i64::from(self.cfg.index_window_steps);
        if window == 0 || !self.homed {
            return Ok(());
        }
        let offset = i64::from(self.cfg.home_offset_steps);
        let from_edge = shortest(offset, self.position, self.steps_per_rev);
        if from_edge.abs() > window && self.switch_pressed()? {
            self.homed = false;
            return Err(LinkError::Stall {
                position: self.position,
                expected: self.position - from_edge,
            });
        }
        Ok(())
    }

    fn set_direction(&mut self, fwd: bool) -> Result<(), LinkError> {
        if self.forward == Some(fwd) {
            return Ok(());
        }
        if fwd {
            self.dir.set_high().map_err(hw)?;
        } else {
            self.dir.set_low().map_err(hw)?;
        }
        self.forward = Some(fwd);
        self.wait(self.cfg.dir_setup_ns.into());
        Ok(())
    }

    fn pulse(&mut self, fwd: bool) -> Result<(), LinkError> {
        self.step.set_high().map_err(hw)?;
        self.wait(self.cfg.pulse_ns.into());
        self.step.set_low().map_err(hw)?;
        self.position += if fwd { 1 } else { -1 };
        Ok(())
    }

    fn settle(&mut self) -> Result<(), LinkError> {
        self.wait(u64::from(self.cfg.settle_ms) * 1_000_000);
        Ok(())
    }

    fn wait(&mut self, mut ns: u64) {
        while ns > 0 {
            let chunk = ns.min(MAX_DELAY_NS);
            self.delay.delay_ns(chunk as u32);
            ns -= chunk;
        }
    }
}
