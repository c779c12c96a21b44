//! Timing rules of the DLPC350 pattern sequencer and camera trigger sync.
//!
//! # Projector rules (PROTOCOL.md §3.4)
//! * exposure ≥ the minimum for the pattern's bit depth ([`BitDepth::min_exposure_us`]);
//! * exposure ≤ frame period, and either exposure = period or period − exposure ≥ 230 µs
//!   ([`PERIOD_GAP_US`]); a pattern with black fill needs the same 230 µs of dark time;
//! * exposure and period ≤ [`MAX_EXPOSURE_US`] (TI SDK limit);
//! * LUT sizes: ≤ 128 pattern entries, ≤ 256 patterns, ≤ 64 image entries with fixed exposure;
//!   ≤ 1824 entries and ≤ 256 image entries with variable exposure.
//!
//! # Buffer-load model
//! Which buffer swaps need an image load and whether each fits is in [`super::loads`]: with
//! more images than the two buffers hold only one is preloaded, and every later swap
//! (including the wrap of a repeating sequence) needs the display time of the image before it
//! to cover the load. Load times are measured on the device (`0x1A3A`); without a device,
//! [`WORST_CASE_IMAGE_LOAD_US`] (LightCrafter 4500 user's guide) is the figure to assume.
//! The device's validate command does not check this rule.
//!
//! # Camera sync model (times relative to the start of a pattern's frame period)
//! * The pattern is lit during `[0, E)` and dark during `[E, P)` (E = exposure, P = period).
//! * TRIG_OUT_1 rises at `d_out`, programmable in 107.2 ns steps from −20.05 µs to +2.787 µs
//!   ([`trig_out_delay_ns`]). The camera starts exposing `td` (its trigger delay) later, at
//!   `s = d_out + td`, for `C` µs, and is ready for the next trigger `readout` after that
//!   (no overlap of exposure and readout assumed): `P ≥ C + readout`.
//! * The camera window must see light of one pattern only: `s ≥ −(P − E)` (after the previous
//!   pattern's light) and `s + C ≤ P` (before the next one).
//! * 1-bit patterns are steady during the exposure: the window lies inside it, `s ≥ 0`,
//!   `s + C ≤ E`.
//! * Deeper patterns are built from binary-weighted bit planes over the whole exposure (PWM):
//!   the window must cover it, `s ≤ 0` and `s + C ≥ E`, which needs `td ≤ 20.05 µs`.

use super::depth::BitDepth;

/// Minimum dark time between exposure end and period end, and of a black fill (µs).
pub const PERIOD_GAP_US: u32 = 230;
/// Largest exposure or period the TI SDK accepts (µs).
pub const MAX_EXPOSURE_US: u32 = 200_000_000;
/// Pattern LUT entries with fixed exposure.
pub const MAX_LUT_ENTRIES: usize = 128;
/// Pattern LUT entries with variable exposure.
pub const MAX_VAR_EXP_LUT_ENTRIES: usize = 1824;
/// Patterns to display (pattern config byte 2 + 1).
pub const MAX_PATTERNS: usize = 256;
/// Image LUT entries with fixed exposure.
pub const MAX_IMAGE_ENTRIES: usize = 64;
/// Image LUT entries with variable exposure.
pub const MAX_VAR_EXP_IMAGE_ENTRIES: usize = 256;
/// Images the two 24-plane buffers hold: a sequence of at most this many loads nothing
/// while it plays (with more, only one is preloaded: [`super::loads`]).
pub const PRELOADED_IMAGES: usize = super::loads::BUFFER_IMAGES;
/// Worst-case time to load one 24-bit image from flash (µs), the LightCrafter 4500 user's
/// guide figure; the real one depends on the image and is measured with `0x1A3A`.
pub const WORST_CASE_IMAGE_LOAD_US: u32 = 200_000;

/// TRIG_OUT_1 delay register value for zero delay.
pub const TRIG_OUT_ZERO: u8 = 0xBB;
/// Largest TRIG_OUT_1 delay register value (+2.787 µs).
pub const TRIG_OUT_MAX: u8 = 0xD5;

/// Delay in ns of TRIG_OUT_1 register value `reg` (107.2 ns per step, 0xBB = 0).
pub const fn trig_out_delay_ns(reg: u8) -> i32 {
    (reg as i32 - TRIG_OUT_ZERO as i32) * 1072 / 10
}

/// A broken projector timing rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TimingError {
    /// Exposure below the depth's minimum.
    #[error("exposure {exposure_us} µs is below the {depth} minimum of {min_us} µs")]
    ExposureTooShort {
        /// Exposure asked for.
        exposure_us: u32,
        /// Depth.
        depth: BitDepth,
        /// Minimum for the depth.
        min_us: u32,
    },
    /// Exposure or period above the maximum.
    #[error("{what} {value_us} µs is above the maximum of {MAX_EXPOSURE_US} µs")]
    TooLong {
        /// "exposure" or "period".
        what: &'static str,
        /// The value.
        value_us: u32,
    },
    /// Exposure longer than the period.
    #[error("exposure {exposure_us} µs is longer than the frame period {period_us} µs")]
    ExposureAbovePeriod {
        /// Exposure.
        exposure_us: u32,
        /// Period.
        period_us: u32,
    },
    /// 0 < period − exposure < 230 µs.
    #[error(
        "period − exposure = {gap_us} µs: must be 0 or at least {PERIOD_GAP_US} µs \
         (exposure {exposure_us} µs, period {period_us} µs)"
    )]
    GapTooShort {
        /// period − exposure.
        gap_us: u32,
        /// Exposure.
        exposure_us: u32,
        /// Period.
        period_us: u32,
    },
    /// Black fill without 230 µs of dark time.
    #[error(
        "black fill needs period − exposure ≥ {PERIOD_GAP_US} µs, got {gap_us} µs \
         (exposure {exposure_us} µs, period {period_us} µs)"
    )]
    NoRoomForBlack {
        /// period − exposure.
        gap_us: u32,
        /// Exposure.
        exposure_us: u32,
        /// Period.
        period_us: u32,
    },
}

/// Checks one pattern's exposure and period against the projector rules.
pub fn check_exposure(
    depth: BitDepth,
    exposure_us: u32,
    period_us: u32,
    insert_black: bool,
) -> Result<(), TimingError> {
    if exposure_us < depth.min_exposure_us() {
        return Err(TimingError::ExposureTooShort {
            exposure_us,
            depth,
            min_us: depth.min_exposure_us(),
        });
    }
    if exposure_us > MAX_EXPOSURE_US {
        return Err(TimingError::TooLong { what: "exposure", value_us: exposure_us });
    }
    if period_us > MAX_EXPOSURE_US {
        return Err(TimingError::TooLong { what: "period", value_us: period_us });
    }
    if exposure_us > period_us {
        return Err(TimingError::ExposureAbovePeriod { exposure_us, period_us });
    }
    let gap_us = period_us - exposure_us;
    if gap_us != 0 && gap_us < PERIOD_GAP_US {
        return Err(TimingError::GapTooShort { gap_us, exposure_us, period_us });
    }
    if insert_black && gap_us < PERIOD_GAP_US {
        return Err(TimingError::NoRoomForBlack { gap_us, exposure_us, period_us });
    }
    Ok(())
}

/// Shortest legal period for `exposure_us` that is at least `at_least_us`: the exposure
/// itself when that suffices (and no black fill is wanted), else ≥ exposure + 230 µs.
pub const fn min_period_us(exposure_us: u32, at_least_us: u32, insert_black: bool) -> u32 {
    if !insert_black && at_least_us <= exposure_us {
        return exposure_us;
    }
    let floor = exposure_us + PERIOD_GAP_US;
    if at_least_us > floor { at_least_us } else { floor }
}

/// Stall (µs) before an image whose predecessor was displayed for `display_us`, when an
/// image load takes `load_us` (buffer-load model in the module docs).
pub const fn load_stall_us(display_us: u64, load_us: u32) -> u64 {
    (load_us as u64).saturating_sub(display_us)
}

/// Timing of the camera that watches the patterns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CameraTiming {
    /// Shortest exposure the camera can do (µs).
    pub exposure_min_us: u32,
    /// Longest exposure the camera can do (µs).
    pub exposure_max_us: u32,
    /// Time after an exposure before the camera accepts the next trigger (µs).
    pub readout_us: u32,
    /// Delay from trigger edge to exposure start (ns).
    pub trigger_delay_ns: u32,
}

impl CameraTiming {
    /// A camera with one fixed exposure, no readout dead time and no trigger delay.
    pub const fn fixed(exposure_us: u32) -> Self {
        Self {
            exposure_min_us: exposure_us,
            exposure_max_us: exposure_us,
            readout_us: 0,
            trigger_delay_ns: 0,
        }
    }
}

/// A trigger-synchronised projector/camera timing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CameraSync {
    /// Pattern exposure (µs).
    pub exposure_us: u32,
    /// Pattern frame period (µs).
    pub period_us: u32,
    /// Camera exposure (µs).
    pub camera_exposure_us: u32,
    /// TRIG_OUT_1 rising-edge delay register value (0xBB = 0 µs).
    pub trig_out_rising: u8,
    /// Camera exposure start relative to the pattern start (ns).
    pub camera_start_ns: i64,
}

/// Why no camera sync exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SyncError {
    /// Camera exposure range empty.
    #[error("camera exposure range {min_us}…{max_us} µs is empty")]
    EmptyRange {
        /// Minimum.
        min_us: u32,
        /// Maximum.
        max_us: u32,
    },
    /// A grey-level pattern needs the camera to start no later than the pattern.
    #[error(
        "camera trigger delay {delay_ns} ns exceeds the 20050 ns TRIG_OUT_1 can advance: a \
         camera exposure cannot cover a whole {depth} pattern"
    )]
    TriggerDelay {
        /// Camera trigger delay.
        delay_ns: u32,
        /// Depth.
        depth: BitDepth,
    },
    /// The camera cannot expose long enough.
    #[error(
        "a {depth} pattern is lit for at least {needed_us} µs, longer than the camera's maximum \
         exposure of {max_us} µs"
    )]
    CameraTooShort {
        /// Depth.
        depth: BitDepth,
        /// Camera exposure needed.
        needed_us: u32,
        /// Camera maximum.
        max_us: u32,
    },
    /// The given projector exposure does not match the camera.
    #[error("camera exposure {camera_us} µs {reason} the pattern exposure of {exposure_us} µs")]
    Mismatch {
        /// Camera exposure.
        camera_us: u32,
        /// Projector exposure.
        exposure_us: u32,
        /// "does not fit inside" or "does not cover".
        reason: &'static str,
    },
    /// The given period is too short for the camera or the window.
    #[error("period {period_us} µs is shorter than the {needed_us} µs the camera needs ({why})")]
    PeriodTooShort {
        /// Period.
        period_us: u32,
        /// Needed.
        needed_us: u32,
        /// Which constraint.
        why: &'static str,
    },
    /// The resulting projector timing breaks a projector rule.
    #[error(transparent)]
    Timing(#[from] TimingError),
}

const fn ceil_us(ns: i64) -> i64 {
    (ns + 999).div_euclid(1000)
}

/// Plans exposure, period and the TRIG_OUT_1 delay so that every camera exposure lies inside
/// one pattern (model in the module docs).
///
/// `exposure_us`/`period_us` fix the projector side when given; otherwise the shortest period
/// is chosen. The camera exposure is taken from its range (`exposure_min_us` when it fits).
pub fn plan_camera(
    depth: BitDepth,
    camera: &CameraTiming,
    exposure_us: Option<u32>,
    period_us: Option<u32>,
) -> Result<CameraSync, SyncError> {
    if camera.exposure_min_us > camera.exposure_max_us || camera.exposure_max_us == 0 {
        return Err(SyncError::EmptyRange {
            min_us: camera.exposure_min_us,
            max_us: camera.exposure_max_us,
        });
    }
    let td = i64::from(camera.trigger_delay_ns);
    let readout = i64::from(camera.readout_us);
    let binary = depth.bits() == 1;
    // TRIG_OUT_1 register: binary wants the earliest start ≥ 0, grey the latest start ≤ 0.
    let reg = if binary {
        (0..=TRIG_OUT_MAX)
            .find(|&r| i64::from(trig_out_delay_ns(r)) + td >= 0)
            .unwrap_or(TRIG_OUT_MAX)
    } else {
        match (0..=TRIG_OUT_MAX).rev().find(|&r| i64::from(trig_out_delay_ns(r)) + td <= 0) {
            Some(r) => r,
            None => {
                return Err(SyncError::TriggerDelay { delay_ns: camera.trigger_delay_ns, depth });
            }
        }
    };
    let s = i64::from(trig_out_delay_ns(reg)) + td; // camera start, ns
    let cmin = i64::from(camera.exposure_min_us);
    let cmax = i64::from(camera.exposure_max_us);
    let min_exp = i64::from(depth.min_exposure_us());

    // Camera exposure C and projector exposure E (µs).
    let (c, e) = if binary {
        // Inside the light: s + C ≤ E.
        let c = cmin;
        let e_needed = ceil_us(s + c * 1000).max(min_exp);
        let e = match exposure_us {
            Some(e) => {
                let e = i64::from(e);
                if e < ceil_us(s + c * 1000) {
                    return Err(SyncError::Mismatch {
                        camera_us: c as u32,
                        exposure_us: e as u32,
                        reason: "does not fit inside",
                    });
                }
                e
            }
            None => e_needed,
        };
        (c, e)
    } else {
        // Covering the light: s ≤ 0 and s + C ≥ E.
        let e = match exposure_us {
            Some(e) => i64::from(e),
            None => (cmin + s.div_euclid(1000)).max(min_exp),
        };
        let c_needed = ceil_us(e * 1000 - s);
        let c = c_needed.max(cmin);
        if c > cmax {
            return Err(if exposure_us.is_some() {
                SyncError::Mismatch {
                    camera_us: cmax as u32,
                    exposure_us: e as u32,
                    reason: "cannot cover",
                }
            } else {
                SyncError::CameraTooShort { depth, needed_us: c as u32, max_us: cmax as u32 }
            });
        }
        (c, e)
    };
    let e_u = u32::try_from(e).unwrap_or(u32::MAX);
    // Period: camera ready (P ≥ C + readout), window before the next light (s + C ≤ P),
    // window after the previous light (P − E ≥ −s).
    let ready = c + readout;
    let window_end = ceil_us(s + c * 1000);
    let after_prev = e + ceil_us(-s).max(0);
    let need = ready.max(window_end).max(after_prev);
    let need_u = u32::try_from(need).unwrap_or(u32::MAX);
    let p = match period_us {
        Some(p) => {
            let (why, n) = if i64::from(p) < ready {
                ("exposure + readout", ready)
            } else if i64::from(p) < window_end {
                ("camera window end", window_end)
            } else if i64::from(p) < after_prev {
                ("dark time before the camera starts", after_prev)
            } else {
                ("", 0)
            };
            if n > 0 {
                return Err(SyncError::PeriodTooShort { period_us: p, needed_us: n as u32, why });
            }
            p
        }
        None if binary && exposure_us.is_none() && need > e => {
            // A longer steady exposure costs nothing for binary patterns: make E = P.
            check_exposure(depth, need_u, need_u, false)?;
            return Ok(CameraSync {
                exposure_us: need_u,
                period_us: need_u,
                camera_exposure_us: c as u32,
                trig_out_rising: reg,
                camera_start_ns: s,
            });
        }
        None => min_period_us(e_u, need_u, false),
    };
    check_exposure(depth, e_u, p, false)?;
    Ok(CameraSync {
        exposure_us: e_u,
        period_us: p,
        camera_exposure_us: c as u32,
        trig_out_rising: reg,
        camera_start_ns: s,
    })
}
