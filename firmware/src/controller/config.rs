//! Checking a [`StageConfig`] and the unit conversions it implies.

use fringe_protocol::link::{Field, LinkError, StageConfig};

/// Microdegrees in one table turn.
pub const UDEG_PER_REV: i64 = 360_000_000;

/// Largest cruise or homing speed, microsteps/s (5 µs per step).
pub const MAX_SPEED_SPS: u32 = 200_000;

/// Largest number of microsteps per table turn.
pub const MAX_STEPS_PER_REV: u32 = 1 << 30;

fn check(field: Field, value: i64, min: i64, max: i64) -> Result<(), LinkError> {
    if value < min || value > max {
        return Err(LinkError::OutOfRange { field, value, min, max });
    }
    Ok(())
}

/// Checks every field of `cfg` against its limit; returns the microsteps per table turn.
pub fn validate(cfg: &StageConfig) -> Result<u32, LinkError> {
    check(Field::FullStepsPerRev, cfg.full_steps_per_rev.into(), 1, 10_000)?;
    check(Field::Microsteps, cfg.microsteps.into(), 1, 256)?;
    check(Field::GearNum, cfg.gear_num.into(), 1, i64::from(u16::MAX))?;
    check(Field::GearDen, cfg.gear_den.into(), 1, i64::from(u16::MAX))?;
    let motor = i64::from(cfg.full_steps_per_rev) * i64::from(cfg.microsteps);
    let num = motor * i64::from(cfg.gear_num);
    let den = i64::from(cfg.gear_den);
    if num % den != 0 {
        // Not a whole number of microsteps per table turn: report the fractional quotient's floor.
        return Err(LinkError::OutOfRange {
            field: Field::StepsPerRev,
            value: num / den,
            min: 1,
            max: i64::from(MAX_STEPS_PER_REV),
        });
    }
    let spr = num / den;
    check(Field::StepsPerRev, spr, 4, MAX_STEPS_PER_REV.into())?;
    check(Field::MaxSpeed, cfg.max_speed_sps.into(), 1, MAX_SPEED_SPS.into())?;
    check(Field::Accel, cfg.accel_sps2.into(), 1, 50_000_000)?;
    check(Field::HomeSpeed, cfg.home_speed_sps.into(), 1, cfg.max_speed_sps.into())?;
    // The STEP pulse may fill at most half of the shortest step interval.
    let fastest = cfg.max_speed_sps.max(cfg.home_speed_sps);
    check(Field::PulseWidth, cfg.pulse_ns.into(), 1, (500_000_000 / fastest).into())?;
    check(Field::Settle, cfg.settle_ms.into(), 0, 60_000)?;
    check(Field::IndexWindow, cfg.index_window_steps.into(), 0, spr / 4)?;
    check(Field::HomeOffset, cfg.home_offset_steps.into(), -spr, spr)?;
    Ok(spr as u32)
}

/// The microstep nearest to table angle `udeg` (not wrapped).
pub fn udeg_to_steps(udeg: i32, steps_per_rev: u32) -> i64 {
    let num = i64::from(udeg) * i64::from(steps_per_rev);
    let half = UDEG_PER_REV / 2;
    if num >= 0 { (num + half) / UDEG_PER_REV } else { (num - half) / UDEG_PER_REV }
}

/// Table angle in `[0, 360°)` of absolute position `steps`, microdegrees (rounded).
pub fn steps_to_udeg(steps: i64, steps_per_rev: u32) -> i32 {
    let spr = i64::from(steps_per_rev);
    let m = steps.rem_euclid(spr);
    (((m * UDEG_PER_REV) + spr / 2) / spr % UDEG_PER_REV) as i32
}

/// The signed move from `position` to the table angle of `target` (any turn), the short way:
/// in `(−spr/2, spr/2]`.
pub fn shortest(position: i64, target: i64, steps_per_rev: u32) -> i64 {
    let spr = i64::from(steps_per_rev);
    let mut d = (target - position).rem_euclid(spr);
    if d > spr / 2 {
        d -= spr;
    }
    d
}
