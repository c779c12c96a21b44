//! Trigger routing: count the projector's trigger-out pulses, timestamp them, and optionally
//! derive a camera trigger from every `divider`-th one.
//!
//! On a board the projector's TRIG_OUT edge raises an interrupt that calls
//! [`TriggerRouter::on_pulse`] with the monotonic clock; [`TriggerRouter::poll`] does the same
//! from a polled input. When it returns `true` the caller fires [`TriggerRouter::fire_camera`].

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{InputPin, OutputPin};
use fringe_protocol::link::{Field, LinkError, MAX_STAMPS, TriggerConfig};
use heapless::{Deque, Vec};

/// Longest camera trigger pulse, µs.
pub const MAX_WIDTH_US: u32 = 100_000;

/// Counts, timestamps and routes trigger pulses; `N` timestamps are queued.
#[derive(Debug)]
pub struct TriggerRouter<const N: usize = 64> {
    cfg: TriggerConfig,
    count: u32,
    camera: u32,
    stamps: Deque<u64, N>,
    dropped: u32,
    last_high: bool,
}

impl<const N: usize> Default for TriggerRouter<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> TriggerRouter<N> {
    /// Counting only, no camera trigger.
    pub const fn new() -> Self {
        Self {
            cfg: TriggerConfig { camera: false, divider: 1, width_us: 10 },
            count: 0,
            camera: 0,
            stamps: Deque::new(),
            dropped: 0,
            last_high: false,
        }
    }

    /// Sets the routing after checking it; clears counters and the queue.
    pub fn configure(&mut self, cfg: TriggerConfig) -> Result<(), LinkError> {
        if cfg.divider == 0 {
            return Err(out_of_range(Field::Divider, cfg.divider.into(), 1, u16::MAX.into()));
        }
        if cfg.width_us == 0 || cfg.width_us > MAX_WIDTH_US {
            return Err(out_of_range(
                Field::TriggerWidth,
                cfg.width_us.into(),
                1,
                MAX_WIDTH_US.into(),
            ));
        }
        *self = Self::new();
        self.cfg = cfg;
        Ok(())
    }

    /// Records one projector pulse at `now_us`; returns whether a camera trigger is due.
    pub fn on_pulse(&mut self, now_us: u64) -> bool {
        self.count = self.count.wrapping_add(1);
        if self.stamps.push_back(now_us).is_err() {
            self.dropped = self.dropped.wrapping_add(1);
        }
        self.cfg.camera && (self.count.wrapping_sub(1)).is_multiple_of(u32::from(self.cfg.divider))
    }

    /// Samples the projector trigger input; a rising edge is a pulse (see [`Self::on_pulse`]).
    pub fn poll<P: InputPin>(&mut self, pin: &mut P, now_us: u64) -> Result<bool, LinkError> {
        let high = pin.is_high().map_err(|_| LinkError::Hardware)?;
        let rising = high && !self.last_high;
        self.last_high = high;
        Ok(rising && self.on_pulse(now_us))
    }

    /// Emits one camera trigger pulse of the configured width.
    pub fn fire_camera<P: OutputPin, D: DelayNs>(
        &mut self,
        pin: &mut P,
        delay: &mut D,
    ) -> Result<(), LinkError> {
        pin.set_high().map_err(|_| LinkError::Hardware)?;
        delay.delay_us(self.cfg.width_us);
        pin.set_low().map_err(|_| LinkError::Hardware)?;
        self.camera = self.camera.wrapping_add(1);
        Ok(())
    }

    /// Projector pulses counted.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Camera pulses generated.
    pub fn camera_count(&self) -> u32 {
        self.camera
    }

    /// Takes up to [`MAX_STAMPS`] of the oldest timestamps; returns them and the number of
    /// pulses whose timestamp was dropped so far.
    pub fn take_stamps(&mut self) -> (Vec<u64, MAX_STAMPS>, u32) {
        let mut out = Vec::new();
        while out.len() < MAX_STAMPS {
            match self.stamps.pop_front() {
                Some(t) => {
                    let _ = out.push(t);
                }
                None => break,
            }
        }
        (out, self.dropped)
    }
}

fn out_of_range(field: Field, value: i64, min: i64, max: i64) -> LinkError {
    LinkError::OutOfRange { field, value, min, max }
}
