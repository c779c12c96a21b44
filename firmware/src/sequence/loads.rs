//! Image-load timing: can the sequencer load every flash image in time?
//!
//! # Model
//! The DLPC350 has two 24-plane image buffers. A sequence of at most [`BUFFER_IMAGES`]
//! image-LUT entries fits in them: both are filled before the start and nothing is loaded
//! while it plays (a repeating pass shows the same two buffers again). With more entries only
//! one image is preloaded (TI's LightCrafter 4500 SDK, `lcr4500.cpp`: "If there are more
//! images than the buffer can hold, only one image is preloaded"): entry 0 is in a buffer at
//! the start, and while entry *j* is shown the other buffer loads entry *j* + 1. So every
//! buffer swap after the first needs the display time of the entry before it (the sum of the
//! periods of its patterns) to cover the load of the entry it swaps in. A repeating sequence
//! has one more swap: back from the last entry to entry 0, which has to be loaded again while
//! the last entry is shown (TI's SDK does not check this one).
//!
//! When a load does not fit, the sequencer waits for it, and the pattern timing the camera was
//! planned for no longer holds: [`check_loads`] refuses such a plan, names the tightest swap
//! and says what would fix it. [`Swap::stall_us`] is the wait, used for scan-time estimates.
//!
//! # Load times
//! The device measures the load time of one or more flash images on request: command
//! `0x1A3A` written with (first image, count), then read back as a 32-bit count of
//! 18667 ticks per ms (TI's `DLPC350_MeasureImageLoadTiming` / `DLPC350_ReadImageLoadTiming`).
//! [`super::send::measure_loads`] measures each image of a plan that way. The time depends
//! on the image's size in flash and its compression; the LightCrafter 4500 user's guide gives
//! 200 ms as the worst case ([`super::timing::WORST_CASE_IMAGE_LOAD_US`]), the figure to
//! assume when the device cannot be asked.

use fringe_protocol::command::pattern::PatternSource;

use super::plan::SequencePlan;

/// Image-LUT entries the two buffers hold without loading during the sequence.
pub const BUFFER_IMAGES: usize = 2;
/// Ticks per millisecond of the image-load timer (`0x1A3A` read).
pub const LOAD_TICKS_PER_MS: u32 = 18_667;

/// Converts an `0x1A3A` tick count to µs, rounded up (a load is never shorter than this).
pub const fn load_ticks_to_us(ticks: u32) -> u32 {
    let us = (ticks as u64 * 1000).div_ceil(LOAD_TICKS_PER_MS as u64);
    if us > u32::MAX as u64 { u32::MAX } else { us as u32 }
}

/// Converts µs to the `0x1A3A` tick count the device reports for a load of that length.
pub const fn load_us_to_ticks(us: u32) -> u32 {
    let t = us as u64 * LOAD_TICKS_PER_MS as u64 / 1000;
    if t > u32::MAX as u64 { u32::MAX } else { t as u32 }
}

/// One buffer swap that needs a load: entry `slot` is swapped in after entry `shown_slot`
/// was displayed for `display_us`, and loading it takes `load_us`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Swap {
    /// Image-LUT entry swapped in.
    pub slot: usize,
    /// Its flash image index.
    pub image: u8,
    /// Image-LUT entry shown while it loads.
    pub shown_slot: usize,
    /// That entry's flash image index.
    pub shown_image: u8,
    /// How long `shown_slot` is displayed (µs).
    pub display_us: u64,
    /// Patterns of `shown_slot` (LUT entries between the two swaps).
    pub shown_patterns: usize,
    /// Load time of `image` (µs).
    pub load_us: u32,
    /// True for the swap from the last entry back to entry 0 of a repeating sequence.
    pub wrap: bool,
}

impl Swap {
    /// Display time left over after the load (µs); negative when the load does not fit.
    pub const fn margin_us(&self) -> i64 {
        self.display_us as i64 - self.load_us as i64
    }

    /// How long the sequencer waits for the load (µs), 0 when it fits.
    pub const fn stall_us(&self) -> u64 {
        (self.load_us as u64).saturating_sub(self.display_us)
    }

    /// The shortest fixed period that makes this load fit: `load / patterns`, rounded up.
    pub const fn min_period_us(&self) -> u32 {
        if self.shown_patterns == 0 {
            return self.load_us;
        }
        (self.load_us as u64).div_ceil(self.shown_patterns as u64) as u32
    }
}

impl core::fmt::Display for Swap {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "swap to image-LUT entry {} (flash image {}{}) after entry {} (flash image {}): \
             shown {} µs, load {} µs, margin {} µs",
            self.slot,
            self.image,
            if self.wrap { ", the wrap of a repeating sequence" } else { "" },
            self.shown_slot,
            self.shown_image,
            self.display_us,
            self.load_us,
            self.margin_us()
        )
    }
}

/// A plan whose image loads cannot keep up with its timing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// At least one load takes longer than the display time before it.
    #[error(
        "image loads cannot keep up: {worst}; the sequencer would stall. Fix: lengthen the \
         period to at least {min_period_us} µs{var}, use at most {BUFFER_IMAGES} images (they \
         stay in the buffers), or store the images with a smaller compression so that they \
         load faster",
        var = if *var_exp { " (per pattern of the entry shown before it)" } else { "" }
    )]
    TooSlow {
        /// The swap with the largest shortfall.
        worst: Swap,
        /// Shortest fixed period with which every load fits.
        min_period_us: u32,
        /// True when the plan uses per-pattern (variable) exposure.
        var_exp: bool,
    },
}

/// True when `plan` loads images while it plays (flash source, more than [`BUFFER_IMAGES`]
/// image-LUT entries).
pub fn needs_loads<const N: usize, const I: usize>(plan: &SequencePlan<N, I>) -> bool {
    plan.source == PatternSource::Flash && plan.images().len() > BUFFER_IMAGES
}

/// Calls `f` with every swap of one pass of `plan` that needs a load, in display order (the
/// wrap last), with load times from `load_us(flash image)`. Nothing when no load is needed.
pub fn for_each_swap<const N: usize, const I: usize>(
    plan: &SequencePlan<N, I>,
    load_us: impl Fn(u8) -> u32,
    mut f: impl FnMut(Swap),
) {
    if !needs_loads(plan) {
        return;
    }
    let images = plan.images();
    // Display time and pattern count of each image-LUT entry.
    let shown = |slot: usize| -> (u64, usize) {
        let mut t = 0u64;
        let mut n = 0usize;
        for i in 0..plan.steps().len() {
            if plan.image_slot(i) == Some(slot) {
                t += u64::from(plan.timing(i).1);
                n += 1;
            }
        }
        (t, n)
    };
    let swap = |slot: usize, shown_slot: usize, wrap: bool| {
        let (display_us, shown_patterns) = shown(shown_slot);
        Swap {
            slot,
            image: images[slot],
            shown_slot,
            shown_image: images[shown_slot],
            display_us,
            shown_patterns,
            load_us: load_us(images[slot]),
            wrap,
        }
    };
    for slot in 1..images.len() {
        f(swap(slot, slot - 1, false));
    }
    if plan.repeat {
        f(swap(0, images.len() - 1, true));
    }
}

/// Checks that every load of `plan` fits (model in the module docs). Returns the tightest
/// swap (smallest margin), `None` when the plan loads nothing while it plays.
pub fn check_loads<const N: usize, const I: usize>(
    plan: &SequencePlan<N, I>,
    load_us: impl Fn(u8) -> u32,
) -> Result<Option<Swap>, LoadError> {
    let mut tightest: Option<Swap> = None;
    let mut min_period_us = 0u32;
    for_each_swap(plan, load_us, |s| {
        if tightest.is_none_or(|t| s.margin_us() < t.margin_us()) {
            tightest = Some(s);
        }
        min_period_us = min_period_us.max(s.min_period_us());
    });
    match tightest {
        Some(worst) if worst.margin_us() < 0 => {
            Err(LoadError::TooSlow { worst, min_period_us, var_exp: plan.is_var_exp() })
        }
        t => Ok(t),
    }
}
