//! The emulator's implementation of the validate command (`0x1A1A`): the fact sheet's rules
//! (PROTOCOL.md §2.4, §3.4) checked over the stored state.
//!
//! Rules, for the entries in use (fixed exposure, trigger modes 0–2: the first
//! `PatternConfig::lut_entries` of the pattern LUT with the common exposure/period; variable
//! exposure, modes 3–4: the first `VarExpConfig::lut_entries` of the var-exp LUT, each with its
//! own exposure/period). "Previous entry" of entry i is i−1; for entry 0 it is the last entry
//! in use when the sequence repeats, none otherwise.
//!
//! * **bit 0** (exposure/period invalid): exposure or period is 0, exposure > period, or
//!   exposure < the minimum for the entry's bit depth (235, 700, 1570, 1700, 2000, 2500, 4500,
//!   8333 µs for 1…8 bits).
//! * **bit 1** (pattern numbers / LUT invalid): fewer entries written than configured; a
//!   pattern number ≥ patterns per image of its depth (24, 12, 8, 6, 4, 4, 3, 3); and with the
//!   flash source: fewer image-LUT entries written than configured, an image index ≥ the number
//!   of images in flash, or more buffer-swap entries than configured image entries.
//! * **bit 2** (warning): an entry with TRIG_OUT_1-from-previous whose previous entry inserts
//!   black, or every entry in use with TRIG_OUT_1-from-previous (continuous request).
//! * **bit 3** (warning): an externally triggered entry whose previous entry does not insert
//!   black.
//! * **bit 4** (warning): exposure < period with period − exposure < 230 µs, or an entry with
//!   insert-black whose period − exposure < 230 µs.

use fringe_protocol::lut::{BitDepth, PERIOD_DIFFERENCE_MIN_US, PatternLutEntry, ValidationStatus};
use fringe_protocol::prelude::PatternSource;

use super::state::AppState;

/// Validates the stored sequence; `images_in_flash` bounds the image indexes.
pub fn validate(state: &AppState, images_in_flash: u32) -> ValidationStatus {
    let mut bits = 0u8;
    let var_exp = state.trigger_mode.is_var_exp();
    // (entry, exposure, period) of each entry in use.
    let mut used: Vec<(PatternLutEntry, u32, u32)> = Vec::new();
    let (n, repeat, images) = if var_exp {
        let c = state.var_exp_config;
        (c.lut_entries() as usize, c.repeat, c.images() as usize)
    } else {
        let c = state.pattern_config;
        (c.lut_entries() as usize, c.repeat, c.images() as usize)
    };
    if var_exp {
        for i in 0..n {
            match state.var_exp_lut.get(i).copied().flatten() {
                Some(d) => used.push((d.entry, d.exposure_us(), d.period_us())),
                None => bits |= ValidationStatus::PATTERN_INVALID,
            }
        }
    } else {
        if state.pattern_lut.len() < n {
            bits |= ValidationStatus::PATTERN_INVALID;
        }
        let (e, p) = (state.exposure.exposure_us(), state.exposure.period_us());
        used.extend(state.pattern_lut.iter().take(n).map(|&x| (x, e, p)));
    }

    for &(entry, exp, per) in &used {
        bits |= exposure_bits(entry.depth(), exp, per, entry.insert_black);
        if !entry.pattern_fits_depth() {
            bits |= ValidationStatus::PATTERN_INVALID;
        }
    }
    if !var_exp && used.is_empty() {
        let (e, p) = (state.exposure.exposure_us(), state.exposure.period_us());
        if e == 0 || p == 0 || e > p {
            bits |= ValidationStatus::EXPOSURE_INVALID;
        }
    }

    if state.pattern_source == PatternSource::Flash {
        if state.image_lut.len() < images {
            bits |= ValidationStatus::PATTERN_INVALID;
        }
        if state.image_lut.iter().take(images).any(|&i| i as u32 >= images_in_flash) {
            bits |= ValidationStatus::PATTERN_INVALID;
        }
        let swaps = used.iter().filter(|(e, _, _)| e.buffer_swap).count();
        if swaps > images {
            bits |= ValidationStatus::PATTERN_INVALID;
        }
    }

    let m = used.len();
    let prev = |i: usize| -> Option<&PatternLutEntry> {
        if i > 0 {
            Some(&used[i - 1].0)
        } else if repeat && m > 0 {
            Some(&used[m - 1].0)
        } else {
            None
        }
    };
    for (i, (e, _, _)) in used.iter().enumerate() {
        if e.trig_out_prev && prev(i).is_some_and(|p| p.insert_black) {
            bits |= ValidationStatus::TRIG_OUT_OVERLAP;
        }
        if e.trigger.is_external() && prev(i).is_some_and(|p| !p.insert_black) {
            bits |= ValidationStatus::BLACK_NOT_INSERTED;
        }
    }
    if m > 0 && used.iter().all(|(e, _, _)| e.trig_out_prev) {
        bits |= ValidationStatus::TRIG_OUT_OVERLAP;
    }
    ValidationStatus(bits)
}

fn exposure_bits(depth: BitDepth, exp: u32, per: u32, black: bool) -> u8 {
    let mut bits = 0;
    if exp == 0 || per == 0 || exp > per || exp < depth.min_exposure_us() {
        bits |= ValidationStatus::EXPOSURE_INVALID;
    }
    // Period − exposure below the margin, read literally: an exposure longer than the period
    // (negative difference) breaks the margin too, besides setting b0.
    if exp != per && per.saturating_sub(exp) < PERIOD_DIFFERENCE_MIN_US {
        bits |= ValidationStatus::PERIOD_MARGIN;
    }
    if black && per.saturating_sub(exp) < PERIOD_DIFFERENCE_MIN_US {
        bits |= ValidationStatus::PERIOD_MARGIN;
    }
    bits
}
