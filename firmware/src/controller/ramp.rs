//! Trapezoidal velocity ramps, planned in exact integer nanoseconds.
//!
//! A move of `n` steps accelerates at `a` steps/s² up to `v` steps/s, cruises, and decelerates
//! at `a` to stop on step `n` (a triangle when `n·a < v²`: it never reaches `v`). Step `i` is
//! emitted when the ideal position `s(t)` reaches `i`:
//!
//! ```text
//!   accelerating  (2·a·i ≤ v²):      t(i) = √(2i/a)
//!   cruising:                        t(i) = i/v + v/(2a)
//!   decelerating  (2·a·(n−i) ≤ v²):  t(i) = T − √(2(n−i)/a),   T = n/v + v/a
//!   triangle:                        T = 2·√(n/a), halves split at n/2
//! ```
//!
//! Each time is computed from the formula directly (not by adding intervals), rounded down to
//! a nanosecond, so the timing error never accumulates over a long move.

/// The step times of one move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ramp {
    steps: u32,
    speed: u64,
    accel: u64,
    triangle: bool,
    total_ns: u64,
}

const NS: u128 = 1_000_000_000;

/// `√(2k/a)` seconds in ns.
fn accel_time_ns(k: u64, accel: u64) -> u64 {
    ((2 * k as u128 * NS * NS) / accel as u128).isqrt() as u64
}

impl Ramp {
    /// A ramp of `steps` steps with cruise speed `speed` steps/s and acceleration `accel`
    /// steps/s² (both ≥ 1; checked by the stage configuration).
    pub fn new(steps: u32, speed: u32, accel: u32) -> Self {
        let (v, a) = (speed.max(1) as u64, accel.max(1) as u64);
        let n = steps as u64;
        let triangle = n * a < v * v;
        let total_ns = if triangle {
            ((4 * n as u128 * NS * NS) / a as u128).isqrt() as u64
        } else {
            (n as u128 * NS / v as u128 + v as u128 * NS / a as u128) as u64
        };
        Self { steps, speed: v, accel: a, triangle, total_ns }
    }

    /// Number of steps.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Duration of the whole move, ns (the time of the last step).
    pub fn total_ns(&self) -> u64 {
        self.total_ns
    }

    /// Time of step `i` (0 = start, `steps` = last step), ns.
    pub fn time_ns(&self, i: u32) -> u64 {
        let (i, n, v, a) = (i.min(self.steps) as u64, self.steps as u64, self.speed, self.accel);
        if i == n {
            return self.total_ns;
        }
        let in_accel = if self.triangle { 2 * i <= n } else { 2 * a * i <= v * v };
        let in_decel = if self.triangle { true } else { 2 * a * (n - i) <= v * v };
        if in_accel {
            accel_time_ns(i, a)
        } else if in_decel {
            self.total_ns.saturating_sub(accel_time_ns(n - i, a))
        } else {
            (i as u128 * NS / v as u128 + v as u128 * NS / (2 * a as u128)) as u64
        }
    }

    /// Time between step `i − 1` and step `i` (1 ≤ i ≤ steps), ns.
    pub fn interval_ns(&self, i: u32) -> u64 {
        self.time_ns(i) - self.time_ns(i.saturating_sub(1))
    }
}
