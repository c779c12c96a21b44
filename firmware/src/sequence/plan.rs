//! Sequence plans: pattern LUT, image LUT, pattern config and timing for one sequence.
//!
//! [`plan`] turns a [`PlanRequest`] ("N patterns of depth d from flash image K, this exposure,
//! this trigger") into a [`SequencePlan`] following TI's conventions (S2, PROTOCOL.md §3):
//!
//! * pattern *k* is pattern number `k % per_image` of image `K + k / per_image` (bit planes
//!   consumed in the device's documented order, [`super::composite::slot_of`]);
//! * the image LUT lists each image once in display order; the first pattern of every image
//!   has the buffer-swap bit (the very first one too, so the sequencer loads image LUT entry 0);
//! * black fill after a pattern when its exposure is shorter than its period, when it is
//!   externally triggered itself (as TI's SDK sets it), or when the next pattern waits for an
//!   external trigger (otherwise the device warns, status bit 3);
//! * TRIG_OUT_2 fires once per pass (patterns to display = LUT entries).
//!
//! A plan holds its own capacity: `SequencePlan<128, 64>` (the fixed-exposure limits) by
//! default, `SequencePlan<1824, 256>` for long variable-exposure sequences.

use core::fmt;

use fringe_protocol::command::pattern::{PatternSource, TriggerMode};
use fringe_protocol::lut::{LedSelect, PatternLutEntry, TriggerType};

use super::composite::slot_of;
use super::depth::{BitDepth, write_planes};
use super::timing::{
    MAX_EXPOSURE_US, MAX_IMAGE_ENTRIES, MAX_LUT_ENTRIES, MAX_PATTERNS, MAX_VAR_EXP_IMAGE_ENTRIES,
    MAX_VAR_EXP_LUT_ENTRIES, PERIOD_GAP_US,
};

/// How the sequence advances.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    /// The internal timer advances every period.
    Internal,
    /// TRIG_IN_1 rising edges advance (trigger mode 1, LUT trigger type 1).
    ExternalPositive,
    /// TRIG_IN_1 falling edges advance (trigger mode 1, LUT trigger type 2).
    ExternalNegative,
    /// The video port's VSYNC starts each pass (trigger mode 0).
    Vsync,
}

/// What to plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanRequest {
    /// Number of patterns (≥ 1).
    pub count: usize,
    /// Bit depth of every pattern.
    pub depth: BitDepth,
    /// First flash image (patterns fill images `image_start`, `image_start + 1`, …).
    pub image_start: u8,
    /// Trigger.
    pub trigger: Trigger,
    /// With an external trigger: only the first pattern waits for it, the rest follow on the
    /// internal timer (LUT trigger type 3, "continue"). Without: every pattern waits.
    pub trigger_first_only: bool,
    /// Where the bit planes come from.
    pub source: PatternSource,
    /// LEDs lit during each pattern.
    pub led: LedSelect,
    /// Exposure per pattern (µs).
    pub exposure_us: u32,
    /// Frame period per pattern (µs); `None`: the exposure, or exposure + 230 µs when a
    /// pattern waits for a trigger after another one (external trigger; VSYNC with repeat):
    /// room for the black fill it needs before it.
    pub period_us: Option<u32>,
    /// Repeat the sequence forever instead of playing it once.
    pub repeat: bool,
    /// Invert every pattern.
    pub invert: bool,
    /// Force black fill on (`Some(true)`) or off on every pattern; `None`: TI's rule.
    pub insert_black: Option<bool>,
    /// Use the variable-exposure LUT (trigger mode 3/4; per-step timing).
    pub variable_exposure: bool,
}

impl PlanRequest {
    /// `count` patterns of `depth` from flash image 0, internal trigger, white, played once.
    pub const fn new(count: usize, depth: BitDepth, exposure_us: u32) -> Self {
        Self {
            count,
            depth,
            image_start: 0,
            trigger: Trigger::Internal,
            trigger_first_only: false,
            source: PatternSource::Flash,
            led: LedSelect::WHITE,
            exposure_us,
            period_us: None,
            repeat: false,
            invert: false,
            insert_black: None,
            variable_exposure: false,
        }
    }

    /// The period the plan will use.
    pub fn period(&self) -> u32 {
        match self.period_us {
            Some(p) => p,
            None => {
                // Some pattern waits for a trigger (VSYNC too): it gets black fill, which
                // needs the gap.
                let waits = !matches!(self.trigger, Trigger::Internal);
                if waits && self.insert_black.is_none_or(|b| b) {
                    self.exposure_us.saturating_add(PERIOD_GAP_US)
                } else {
                    self.exposure_us
                }
            }
        }
    }
}

/// Why a plan cannot be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// No patterns.
    #[error("a sequence needs at least one pattern")]
    Empty,
    /// More LUT entries than the device (or the plan's capacity) holds.
    #[error("{count} patterns need {count} pattern-LUT entries, the limit is {max}")]
    TooManyEntries {
        /// Entries needed.
        count: usize,
        /// Limit.
        max: usize,
    },
    /// More image-LUT entries than allowed.
    #[error("the sequence needs {count} flash images, the image LUT holds at most {max}")]
    TooManyImages {
        /// Images needed.
        count: usize,
        /// Limit.
        max: usize,
    },
    /// An image index beyond 255.
    #[error("patterns run past flash image 255 (start {start}, {count} images)")]
    ImageIndex {
        /// First image.
        start: u8,
        /// Images needed.
        count: usize,
    },
    /// Exposure or period beyond the 32-bit device range.
    #[error("{what} {value_us} µs is above the maximum of {MAX_EXPOSURE_US} µs")]
    TooLong {
        /// "exposure" or "period".
        what: &'static str,
        /// Value.
        value_us: u32,
    },
    /// A protocol-level construction failed.
    #[error(transparent)]
    Protocol(#[from] fringe_protocol::Error),
}

/// One LUT entry with the timing it is displayed with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Step {
    /// The pattern LUT entry.
    pub entry: PatternLutEntry,
    /// Exposure (µs): the sequence's in fixed-exposure mode, the entry's own in var-exp.
    pub exposure_us: u32,
    /// Frame period (µs), likewise.
    pub period_us: u32,
}

/// A planned sequence: everything the DLPC350 is sent, in plan form.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SequencePlan<const N: usize = MAX_LUT_ENTRIES, const I: usize = MAX_IMAGE_ENTRIES> {
    /// Data source.
    pub source: PatternSource,
    /// Pattern trigger mode (0x1A23).
    pub trigger_mode: TriggerMode,
    /// Repeat (pattern config byte 1).
    pub repeat: bool,
    /// Patterns to display (pattern config byte 2 + 1; TRIG_OUT_2 count in repeat mode).
    pub patterns: u16,
    /// Fixed-exposure exposure (µs).
    pub exposure_us: u32,
    /// Fixed-exposure period (µs).
    pub period_us: u32,
    /// TRIG_OUT_1 rising/falling delay codes to send (from camera planning), if any.
    pub trig_out1: Option<(u8, u8)>,
    steps: heapless::Vec<Step, N>,
    images: heapless::Vec<u8, I>,
}

impl<const N: usize, const I: usize> SequencePlan<N, I> {
    /// An empty plan (no steps, no images) with the given mode; fill it with
    /// [`push_step`](Self::push_step) and [`push_image`](Self::push_image).
    pub const fn empty(source: PatternSource, trigger_mode: TriggerMode) -> Self {
        Self {
            source,
            trigger_mode,
            repeat: false,
            patterns: 0,
            exposure_us: 0,
            period_us: 0,
            trig_out1: None,
            steps: heapless::Vec::new(),
            images: heapless::Vec::new(),
        }
    }

    /// Appends a LUT entry with its timing; `Err` returns it when the plan is full.
    pub fn push_step(&mut self, step: Step) -> Result<(), Step> {
        self.steps.push(step)
    }

    /// Appends an image-LUT entry; `Err` returns it when the plan is full.
    pub fn push_image(&mut self, image: u8) -> Result<(), u8> {
        self.images.push(image)
    }

    /// The LUT entries with their timing, in display order.
    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// Mutable access to the steps (e.g. per-step exposure in var-exp mode).
    pub fn steps_mut(&mut self) -> &mut [Step] {
        &mut self.steps
    }

    /// The image LUT in display order (as the sequencer uses it, not TI's swapped wire order).
    pub fn images(&self) -> &[u8] {
        &self.images
    }

    /// True in trigger modes 3/4.
    pub fn is_var_exp(&self) -> bool {
        self.trigger_mode.is_var_exp()
    }

    /// Exposure and period of step `i` as the device will use them.
    pub fn timing(&self, i: usize) -> (u32, u32) {
        if self.is_var_exp() {
            let s = &self.steps[i];
            (s.exposure_us, s.period_us)
        } else {
            (self.exposure_us, self.period_us)
        }
    }

    /// Index of the image-LUT entry step `i` shows (counting buffer swaps), or `None` before
    /// the first swap.
    pub fn image_slot(&self, i: usize) -> Option<usize> {
        let swaps = self.steps[..=i].iter().filter(|s| s.entry.buffer_swap).count();
        swaps.checked_sub(1)
    }

    /// Time of one pass through the sequence, including modelled image-load stalls with
    /// every image taking `load_us` to load (see [`super::loads`]).
    pub fn scan_time(&self, load_us: u32) -> ScanTime {
        self.scan_time_with(|_| load_us)
    }

    /// [`Self::scan_time`] with a load time per flash image (e.g. measured with `0x1A3A`).
    /// A repeating sequence's pass includes the wrap back to its first image.
    pub fn scan_time_with(&self, load_us: impl Fn(u8) -> u32) -> ScanTime {
        let display: u64 = (0..self.steps.len()).map(|i| u64::from(self.timing(i).1)).sum();
        let mut stall: u64 = 0;
        let mut worst: Option<(usize, u64)> = None;
        super::loads::for_each_swap(self, load_us, |s| {
            let w = s.stall_us();
            if w > 0 {
                stall += w;
                if worst.is_none_or(|(_, x)| w > x) {
                    worst = Some((s.slot, w));
                }
            }
        });
        ScanTime { display_us: display, stall_us: stall, worst_stall: worst }
    }
}

/// Duration of one pass through a sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScanTime {
    /// Sum of frame periods (µs).
    pub display_us: u64,
    /// Modelled image-load stalls (µs).
    pub stall_us: u64,
    /// Image-LUT slot with the longest stall and that stall (µs).
    pub worst_stall: Option<(usize, u64)>,
}

impl ScanTime {
    /// Display plus stalls (µs).
    pub const fn total_us(&self) -> u64 {
        self.display_us + self.stall_us
    }
}

/// Plans a sequence (conventions in the module docs).
pub fn plan<const N: usize, const I: usize>(
    req: &PlanRequest,
) -> Result<SequencePlan<N, I>, PlanError> {
    if req.count == 0 {
        return Err(PlanError::Empty);
    }
    let (max_entries, max_images) = if req.variable_exposure {
        (MAX_VAR_EXP_LUT_ENTRIES, MAX_VAR_EXP_IMAGE_ENTRIES)
    } else {
        (MAX_LUT_ENTRIES, MAX_IMAGE_ENTRIES)
    };
    let max_entries = max_entries.min(N);
    if req.count > max_entries {
        return Err(PlanError::TooManyEntries { count: req.count, max: max_entries });
    }
    // Patterns to display = entries (≤ 1824 < u16::MAX, ≤ 256 with fixed exposure).
    let patterns = req.count.min(if req.variable_exposure { max_entries } else { MAX_PATTERNS });
    if req.exposure_us > MAX_EXPOSURE_US {
        return Err(PlanError::TooLong { what: "exposure", value_us: req.exposure_us });
    }
    let period = req.period();
    if period > MAX_EXPOSURE_US {
        return Err(PlanError::TooLong { what: "period", value_us: period });
    }
    let trigger_mode = match (req.trigger, req.variable_exposure) {
        (Trigger::Vsync, false) => TriggerMode::Vsync,
        (Trigger::Vsync, true) => TriggerMode::VarExpVsync,
        (_, false) => TriggerMode::InternalOrExternal,
        (_, true) => TriggerMode::VarExpInternalOrExternal,
    };
    let mut out = SequencePlan::<N, I>::empty(req.source, trigger_mode);
    out.repeat = req.repeat;
    out.patterns = patterns as u16;
    out.exposure_us = req.exposure_us;
    out.period_us = period;

    let flash = req.source == PatternSource::Flash;
    if flash {
        let images = super::composite::images_needed(req.depth, req.count);
        let max_images = max_images.min(I);
        if images > max_images {
            return Err(PlanError::TooManyImages { count: images, max: max_images });
        }
        if usize::from(req.image_start) + images > 256 {
            return Err(PlanError::ImageIndex { start: req.image_start, count: images });
        }
        for j in 0..images {
            // Capacity checked above.
            let _ = out.images.push(req.image_start + j as u8);
        }
    }

    let trigger_of = |k: usize| -> TriggerType {
        match req.trigger {
            Trigger::Internal => TriggerType::Internal,
            Trigger::Vsync => {
                if k == 0 {
                    TriggerType::ExternalPositive
                } else {
                    TriggerType::Continue
                }
            }
            Trigger::ExternalPositive | Trigger::ExternalNegative => {
                if k > 0 && req.trigger_first_only {
                    TriggerType::Continue
                } else if req.trigger == Trigger::ExternalPositive {
                    TriggerType::ExternalPositive
                } else {
                    TriggerType::ExternalNegative
                }
            }
        }
    };
    // Entries waiting for a trigger (in VSYNC mode the first one waits for VSYNC).
    let external = |k: usize| trigger_of(k).is_external();
    let per = usize::from(req.depth.patterns_per_image());
    for k in 0..req.count {
        let slot = slot_of(req.depth, 0, k);
        let next = (k + 1) % req.count;
        // TI's SDK (`lcr4500.cpp`): black fill when exposure ≠ period, on every externally
        // triggered pattern, and on the pattern before one.
        let black = req.insert_black.unwrap_or(
            req.exposure_us != period
                || external(k)
                || (external(next) && (next != 0 || req.repeat || req.count == 1)),
        );
        let first_of_image = k % per == 0;
        // From flash every image starts with a buffer swap (the first too); from the video
        // port each further 24-plane frame does.
        let swap = if flash { first_of_image } else { first_of_image && k > 0 };
        let entry = PatternLutEntry::new(trigger_of(k), slot.pattern, req.depth.bits(), req.led)?
            .invert(req.invert)
            .insert_black(black)
            .buffer_swap(swap);
        let step = Step { entry, exposure_us: req.exposure_us, period_us: period };
        // Capacity checked above.
        let _ = out.steps.push(step);
    }
    Ok(out)
}

/// Writes the plan as a table: which pattern is in which image and bit planes, its LUT
/// flags and timing, then the scan time (image load `load_us`).
pub fn describe<const N: usize, const I: usize>(
    plan: &SequencePlan<N, I>,
    load_us: u32,
    f: &mut dyn fmt::Write,
) -> fmt::Result {
    writeln!(
        f,
        "source {:?}, trigger mode {:?}, {} LUT entries, {} patterns, {}, images {:?}",
        plan.source,
        plan.trigger_mode,
        plan.steps.len(),
        plan.patterns,
        if plan.repeat { "repeat" } else { "play once" },
        plan.images.as_slice()
    )?;
    if !plan.is_var_exp() {
        writeln!(f, "exposure {} µs, period {} µs", plan.exposure_us, plan.period_us)?;
    }
    writeln!(
        f,
        "  #    image  pat  depth  planes              trigger  led  flags       exp/period µs"
    )?;
    for (i, s) in plan.steps.iter().enumerate() {
        let e = &s.entry;
        let image = match (plan.source, plan.image_slot(i)) {
            (PatternSource::Flash, Some(slot)) => match plan.images.get(slot) {
                Some(img) => heapless_fmt_u8(*img),
                None => Short::from("?"),
            },
            (PatternSource::Flash, None) => Short::from("-"),
            _ => Short::from("video"),
        };
        let mut planes = Short::new();
        match BitDepth::new(e.depth().get()).and_then(|d| d.planes(e.pattern())) {
            Some(p) => write_planes(&mut planes, p)?,
            None => planes.push_str("invalid"),
        }
        let (exp, per) = plan.timing(i);
        writeln!(
            f,
            "  {i:<4} {:<6} {:<4} {:<6} {:<19} {:<8} {:<4} {}{}{}{}        {exp}/{per}",
            image.as_str(),
            e.pattern(),
            e.depth().get(),
            planes.as_str(),
            match e.trigger {
                TriggerType::Internal => "int",
                TriggerType::ExternalPositive => "ext+",
                TriggerType::ExternalNegative => "ext-",
                TriggerType::Continue => "cont",
            },
            e.led.bits(),
            if e.buffer_swap { 'S' } else { '.' },
            if e.insert_black { 'B' } else { '.' },
            if e.invert { 'I' } else { '.' },
            if e.trig_out_prev { 'P' } else { '.' },
        )?;
    }
    writeln!(f, "  flags: S buffer swap, B black fill, I invert, P TRIG_OUT_1 from previous")?;
    let t = plan.scan_time(load_us);
    write!(f, "scan time {:.3} ms per pass", t.total_us() as f64 / 1000.0)?;
    if t.stall_us > 0 {
        write!(f, " (incl. {:.3} ms modelled image-load stalls)", t.stall_us as f64 / 1000.0)?;
    }
    writeln!(f)
}

/// A short stack string for table cells.
struct Short {
    buf: [u8; 32],
    len: usize,
}

impl Short {
    const fn new() -> Self {
        Self { buf: [0; 32], len: 0 }
    }
    fn from(s: &str) -> Self {
        let mut out = Self::new();
        out.push_str(s);
        out
    }
    fn push_str(&mut self, s: &str) {
        for &b in s.as_bytes() {
            if self.len < self.buf.len() {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
    }
    fn as_str(&self) -> &str {
        // Only whole UTF-8 strings are pushed unless truncated; fall back to "…".
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("…")
    }
}

impl fmt::Write for Short {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push_str(s);
        Ok(())
    }
}

fn heapless_fmt_u8(v: u8) -> Short {
    let mut s = Short::new();
    let _ = fmt::Write::write_fmt(&mut s, format_args!("{v}"));
    s
}
