//! Offline validation mirroring the DLPC350's validate command (`0x1A1A`) bit by bit.
//!
//! The device answers the validate command with a status byte; [`validate`] computes the same
//! byte from a plan before anything is sent, with one [`Finding`] per reason:
//!
//! | bit | device meaning (PROTOCOL.md §2.4) | our rule, per LUT entry *i* (prev = *i − 1*; for *i = 0* the last entry when repeating) |
//! |-----|-----------------------------------|-------------------------------------------|
//! | b0 | exposure or frame period invalid | exposure < minimum for the entry's bit depth, exposure > period, or either > 200 000 000 µs |
//! | b1 | pattern number(s) invalid | pattern number ≥ patterns per image of its depth (e.g. 8-bit: 0…2); from flash: more buffer swaps than image-LUT entries, or (when the flash image count is known, [`validate_with_flash`]) an image index beyond it |
//! | b2 | continuous TRIG_OUT_1 request or overlapping black sectors (warning) | TRIG_OUT_1-from-previous set while prev has black fill, or set on every entry |
//! | b3 | post-vector (black) not inserted before an externally triggered vector (warning) | entry with trigger type external (1/2), prev without black fill — in every trigger mode: the fact sheet's wording names the entry's trigger type, and in VSYNC mode type 1 is how the first entry waits for VSYNC |
//! | b4 | frame period − exposure < 230 µs (warning) | period − exposure < 230 (signed, so an exposure longer than the period sets it too) unless exposure = period without black fill |
//!
//! b0/b1 are errors (the sequence cannot run); b2–b4 are warnings the device lets through but
//! that mean the projected timing is not what was asked for. Limits the device enforces on
//! the commands themselves (LUT sizes, counts) are checked when the plan is built
//! ([`super::plan::PlanError`]) and by the message constructors.

use core::fmt;

use fringe_protocol::command::pattern::PatternSource;
use fringe_protocol::lut::ValidationStatus;

use super::depth::BitDepth;
use super::plan::SequencePlan;
use super::timing::{MAX_EXPOSURE_US, PERIOD_GAP_US};

/// One reason for a status bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Finding {
    /// b0: exposure below the depth's minimum.
    ExposureTooShort {
        /// LUT entry.
        entry: u16,
        /// Exposure.
        exposure_us: u32,
        /// Depth bits.
        depth: u8,
        /// Minimum.
        min_us: u32,
    },
    /// b0: exposure above the period.
    ExposureAbovePeriod {
        /// LUT entry.
        entry: u16,
        /// Exposure.
        exposure_us: u32,
        /// Period.
        period_us: u32,
    },
    /// b0: exposure or period above 200 000 000 µs.
    TooLong {
        /// LUT entry.
        entry: u16,
        /// Offending value.
        value_us: u32,
    },
    /// b1: pattern number not in an image of that depth.
    PatternNumber {
        /// LUT entry.
        entry: u16,
        /// Pattern number.
        pattern: u8,
        /// Depth bits.
        depth: u8,
        /// Patterns per image at that depth.
        per_image: u8,
    },
    /// b1: more buffer swaps than image-LUT entries.
    TooManySwaps {
        /// Entries with buffer swap.
        swaps: u16,
        /// Image-LUT entries.
        images: u16,
    },
    /// b1: an image-LUT entry names an image the flash does not hold.
    NoSuchImage {
        /// Image-LUT slot.
        slot: u16,
        /// Image index.
        image: u8,
        /// Images in flash.
        in_flash: u32,
    },
    /// b2: TRIG_OUT_1-from-previous after a black fill.
    TrigOutAfterBlack {
        /// LUT entry.
        entry: u16,
    },
    /// b2: every entry continues TRIG_OUT_1 from the previous one.
    TrigOutContinuous,
    /// b3: externally triggered entry after one without black fill.
    NoBlackBeforeExternal {
        /// LUT entry.
        entry: u16,
        /// The entry before it.
        previous: u16,
    },
    /// b4: period − exposure below 230 µs (negative when the exposure is longer).
    ShortGap {
        /// LUT entry.
        entry: u16,
        /// period − exposure.
        gap_us: i32,
        /// Whether the entry has black fill (then 0 is too short as well).
        black: bool,
    },
}

impl Finding {
    /// The status bit this finding sets.
    pub const fn bit(&self) -> u8 {
        match self {
            Self::ExposureTooShort { .. }
            | Self::ExposureAbovePeriod { .. }
            | Self::TooLong { .. } => ValidationStatus::EXPOSURE_INVALID,
            Self::PatternNumber { .. } | Self::TooManySwaps { .. } | Self::NoSuchImage { .. } => {
                ValidationStatus::PATTERN_INVALID
            }
            Self::TrigOutAfterBlack { .. } | Self::TrigOutContinuous => {
                ValidationStatus::TRIG_OUT_OVERLAP
            }
            Self::NoBlackBeforeExternal { .. } => ValidationStatus::BLACK_NOT_INSERTED,
            Self::ShortGap { .. } => ValidationStatus::PERIOD_MARGIN,
        }
    }

    /// True for the error bits b0/b1.
    pub const fn is_error(&self) -> bool {
        self.bit() & ValidationStatus::ERRORS != 0
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::ExposureTooShort { entry, exposure_us, depth, min_us } => write!(
                f,
                "b0 exposure invalid: entry {entry}: exposure {exposure_us} µs is below the \
                 {depth}-bit minimum of {min_us} µs"
            ),
            Self::ExposureAbovePeriod { entry, exposure_us, period_us } => write!(
                f,
                "b0 exposure invalid: entry {entry}: exposure {exposure_us} µs is longer than \
                 the frame period {period_us} µs"
            ),
            Self::TooLong { entry, value_us } => write!(
                f,
                "b0 exposure invalid: entry {entry}: {value_us} µs is above the maximum of \
                 {MAX_EXPOSURE_US} µs"
            ),
            Self::PatternNumber { entry, pattern, depth, per_image } => write!(
                f,
                "b1 pattern number invalid: entry {entry}: pattern {pattern} does not exist at \
                 {depth}-bit (0…{})",
                per_image.saturating_sub(1)
            ),
            Self::TooManySwaps { swaps, images } => write!(
                f,
                "b1 pattern LUT invalid: {swaps} entries swap buffers but the image LUT has \
                 {images} entries"
            ),
            Self::NoSuchImage { slot, image, in_flash } => write!(
                f,
                "b1 image LUT invalid: entry {slot} names flash image {image}, the flash holds \
                 {in_flash} images (0…{})",
                in_flash.saturating_sub(1)
            ),
            Self::TrigOutAfterBlack { entry } => write!(
                f,
                "b2 warning: entry {entry} keeps TRIG_OUT_1 high from the previous pattern, \
                 which ends with black fill (overlapping black sectors)"
            ),
            Self::TrigOutContinuous => write!(
                f,
                "b2 warning: every entry keeps TRIG_OUT_1 from the previous one (continuous \
                 TRIG_OUT_1 request)"
            ),
            Self::NoBlackBeforeExternal { entry, previous } => write!(
                f,
                "b3 warning: entry {entry} waits for an external trigger but entry {previous} \
                 before it has no black fill"
            ),
            Self::ShortGap { entry, gap_us, black } => {
                if black {
                    write!(
                        f,
                        "b4 warning: entry {entry}: black fill needs period − exposure ≥ \
                         {PERIOD_GAP_US} µs, got {gap_us} µs"
                    )
                } else {
                    write!(
                        f,
                        "b4 warning: entry {entry}: period − exposure = {gap_us} µs, must be 0 \
                         or ≥ {PERIOD_GAP_US} µs"
                    )
                }
            }
        }
    }
}

/// Most findings kept (the status byte is always complete).
pub const MAX_FINDINGS: usize = 16;

/// Result of [`validate`].
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Validation {
    /// The status byte the device should report (bit 7 clear).
    pub status: ValidationStatus,
    /// Reasons, first [`MAX_FINDINGS`] in entry order.
    pub findings: heapless::Vec<Finding, MAX_FINDINGS>,
}

impl Validation {
    /// No error bit (b0/b1) set.
    pub fn is_ok(&self) -> bool {
        self.status.is_ok()
    }

    /// No bit set at all.
    pub fn is_clean(&self) -> bool {
        self.status.0 == 0
    }

    fn add(&mut self, finding: Finding) {
        self.status.0 |= finding.bit();
        let _ = self.findings.push(finding);
    }
}

/// Computes the validate status of `plan` (rules in the module docs), not knowing how many
/// images the flash holds.
pub fn validate<const N: usize, const I: usize>(plan: &SequencePlan<N, I>) -> Validation {
    validate_with_flash(plan, None)
}

/// [`validate`], also checking the image LUT against `images_in_flash` (e.g. read from the
/// device with `0x1A42`).
pub fn validate_with_flash<const N: usize, const I: usize>(
    plan: &SequencePlan<N, I>,
    images_in_flash: Option<u32>,
) -> Validation {
    let mut v = Validation::default();
    let steps = plan.steps();
    let n = steps.len();
    for (i, step) in steps.iter().enumerate() {
        let entry = i as u16;
        let e = &step.entry;
        let depth = e.depth().get();
        let (exp, per) = plan.timing(i);
        // b0
        let min = BitDepth::new(depth).map_or(u32::MAX, |d| d.min_exposure_us());
        if exp > MAX_EXPOSURE_US || per > MAX_EXPOSURE_US {
            v.add(Finding::TooLong { entry, value_us: exp.max(per) });
        } else if exp < min {
            v.add(Finding::ExposureTooShort { entry, exposure_us: exp, depth, min_us: min });
        } else if exp > per {
            v.add(Finding::ExposureAbovePeriod { entry, exposure_us: exp, period_us: per });
        }
        // b1
        if !e.pattern_fits_depth() {
            v.add(Finding::PatternNumber {
                entry,
                pattern: e.pattern(),
                depth,
                per_image: e.depth().patterns_per_image(),
            });
        }
        let prev = if i > 0 {
            Some(i - 1)
        } else if plan.repeat {
            Some(n - 1)
        } else {
            None
        };
        // b2
        if e.trig_out_prev
            && let Some(p) = prev
            && steps[p].entry.insert_black
        {
            v.add(Finding::TrigOutAfterBlack { entry });
        }
        // b3
        if e.trigger.is_external()
            && let Some(p) = prev
            && !steps[p].entry.insert_black
        {
            v.add(Finding::NoBlackBeforeExternal { entry, previous: p as u16 });
        }
        // b4: period − exposure (signed) below 230 µs, except exposure = period without black.
        let gap = i64::from(per) - i64::from(exp);
        if gap < i64::from(PERIOD_GAP_US) && (gap != 0 || e.insert_black) {
            v.add(Finding::ShortGap { entry, gap_us: gap as i32, black: e.insert_black });
        }
    }
    if plan.source == PatternSource::Flash {
        let swaps = steps.iter().filter(|s| s.entry.buffer_swap).count();
        if swaps > plan.images().len() {
            v.add(Finding::TooManySwaps {
                swaps: swaps as u16,
                images: plan.images().len() as u16,
            });
        }
        if let Some(in_flash) = images_in_flash {
            for (slot, &image) in plan.images().iter().enumerate() {
                if u32::from(image) >= in_flash {
                    v.add(Finding::NoSuchImage { slot: slot as u16, image, in_flash });
                }
            }
        }
    }
    if n > 0 && steps.iter().all(|s| s.entry.trig_out_prev) {
        v.add(Finding::TrigOutContinuous);
    }
    v
}
