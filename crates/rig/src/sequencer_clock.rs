//! The timeline of a running pattern sequence, read from the emulator's state: when each
//! pattern is lit and when TRIG_OUT_1 rises. This is what a camera wired to TRIG_OUT_1 sees.
//!
//! Times are ns from the start of the sequence (the first pattern's frame period begins at
//! 0). Pattern `k` (display order) is lit during `[kP, kP + E)`; TRIG_OUT_1 rises at
//! `kP + d`, with `d` from the rising-edge delay code ([`trig_out_delay_ns`]). A sequence
//! played once ends after its `patterns`; a repeating one wraps.
//!
//! Only the internal-trigger fixed-exposure modes are modelled (trigger mode 1 with LUT
//! trigger type internal); anything else reports no timeline.

use fringe_firmware::sequence::timing::trig_out_delay_ns;
use fringe_protocol::prelude::{DisplayMode, TriggerMode};

use crate::Emulator;
use crate::emulator::state::Sequencer;

/// A started sequence as the sequencer plays it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunningSequence {
    /// Patterns per pass.
    pub patterns: u32,
    /// Repeats forever (true) or plays once.
    pub repeat: bool,
    /// Pattern exposure, µs.
    pub exposure_us: u32,
    /// Frame period, µs.
    pub period_us: u32,
    /// TRIG_OUT_1 rising edge relative to each pattern's period start, ns.
    pub trig_out1_delay_ns: i32,
    /// TRIG_OUT_1 active low.
    pub trig_out1_inverted: bool,
}

impl RunningSequence {
    /// The sequence `emulator` is playing, or `None` when its sequencer is not running a
    /// fixed-exposure pattern sequence.
    pub fn of(emulator: &Emulator) -> Option<Self> {
        let s = emulator.state();
        if s.sequencer != Sequencer::Running
            || s.display_mode != DisplayMode::Pattern
            || s.trigger_mode != TriggerMode::InternalOrExternal
        {
            return None;
        }
        Some(Self {
            patterns: s.pattern_config.patterns(),
            repeat: s.pattern_config.repeat,
            exposure_us: s.exposure.exposure_us(),
            period_us: s.exposure.period_us(),
            trig_out1_delay_ns: trig_out_delay_ns(s.trig_out1.rising()),
            trig_out1_inverted: s.trig_out1.invert,
        })
    }

    /// Period, ns.
    pub fn period_ns(&self) -> i64 {
        i64::from(self.period_us) * 1000
    }

    /// Whether display slot `k` (0, 1, …) is played.
    pub fn plays(&self, k: u64) -> bool {
        self.repeat || k < u64::from(self.patterns)
    }

    /// Pattern shown in display slot `k` (its index within the pass).
    pub fn pattern_of(&self, k: u64) -> usize {
        (k % u64::from(self.patterns.max(1))) as usize
    }

    /// Time TRIG_OUT_1 rises for slot `k`, or `None` past the end of a play-once sequence.
    pub fn trig_out1_ns(&self, k: u64) -> Option<i64> {
        self.plays(k).then(|| k as i64 * self.period_ns() + i64::from(self.trig_out1_delay_ns))
    }

    /// The light falling into the window `[start_ns, end_ns)`: `(pattern, lit ns)` per
    /// pattern that is lit during it, in display order.
    pub fn light_in(&self, start_ns: i64, end_ns: i64) -> Vec<(usize, i64)> {
        let p = self.period_ns().max(1);
        let e = i64::from(self.exposure_us) * 1000;
        let first = start_ns.div_euclid(p).max(0);
        let last = (end_ns - 1).div_euclid(p);
        (first..=last)
            .filter(|&k| k >= 0 && self.plays(k as u64))
            .filter_map(|k| {
                let lit = (k * p + e).min(end_ns) - (k * p).max(start_ns);
                (lit > 0).then(|| (self.pattern_of(k as u64), lit))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq() -> RunningSequence {
        RunningSequence {
            patterns: 3,
            repeat: false,
            exposure_us: 8000,
            period_us: 10_000,
            trig_out1_delay_ns: -1072,
            trig_out1_inverted: false,
        }
    }

    #[test]
    fn edges_and_light_follow_the_period() {
        let s = seq();
        assert_eq!(s.trig_out1_ns(0), Some(-1072));
        assert_eq!(s.trig_out1_ns(2), Some(20_000_000 - 1072));
        assert_eq!(s.trig_out1_ns(3), None);
        // A window covering pattern 1's light sees only pattern 1.
        assert_eq!(s.light_in(9_999_000, 18_500_000), vec![(1, 8_000_000)]);
        // Shifted by half a period: the end of 1 and the start of 2.
        assert_eq!(s.light_in(15_000_000, 23_000_000), vec![(1, 3_000_000), (2, 3_000_000)]);
        // Past the end of a play-once sequence: dark.
        assert!(s.light_in(30_000_000, 38_000_000).is_empty());
        let r = RunningSequence { repeat: true, ..s };
        assert_eq!(r.light_in(30_000_000, 38_000_000), vec![(0, 8_000_000)]);
    }

    #[test]
    fn a_stopped_emulator_has_no_timeline() {
        assert_eq!(RunningSequence::of(&Emulator::new()), None);
    }
}
