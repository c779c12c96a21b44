//! Temporal phase unwrapping: which scheme a frequency set allows, and its per-pixel maths.
//!
//! Two families, chosen from the capture's frequency set (fringe periods across the pattern):
//!
//! * **Heterodyne** (paper §2.3.2, eqs. 16–25), for three frequencies `f1 > f2 > f3` without a
//!   unit frequency whose final beat `f123 = |f12 − f23|` is 1 (73/64/56 → beats 9, 8, 1):
//!   `φ12 = wrap(φ1 − φ2)`, `φ23 = wrap(φ2 − φ3)`, `φ123 = wrap(φ12 − φ23)` (eqs. 16–18,
//!   `wrap` maps into `[0, 2π)`; as printed, the second case of eqs. 16–18 reads `φ2 − φ1 + 2π`,
//!   a sign slip: the continuous beat is `φ1 − φ2 + 2π`), then
//!   `k12 = round((f12/f123 · φ123 − φ12) / 2π)`, `Φ12 = φ12 + 2π k12` (eqs. 22–23; the paper
//!   prints the ratio as `f12/f23`, but only `f12/f123` scales the unit beat onto `φ12`, and for
//!   73/64/56 it is 9), and `k1 = round((f1/f12 · Φ12 − φ1) / 2π)`, `Φ1 = φ1 + 2π k1`
//!   (eqs. 24–25). When `f23 > f12` the last beat is `wrap(φ23 − φ12)`. A two-frequency set whose
//!   difference is 1 is the same chain one level shorter.
//! * **Hierarchical** (multi-frequency temporal unwrapping), for a set containing the unit
//!   frequency (e.g. 1/4/16/64 or 1/16): the unit level's wrapped phase in `[0, 2π)` is absolute;
//!   each next level (ascending) gets `k = round((f/f_prev · Φ_prev − φ) / 2π)`, `Φ = φ + 2π k`.
//!
//! Both end with the absolute phase of the highest frequency. Wrapped phases are in `[0, 2π)`.

use std::f64::consts::TAU;

use crate::error::ReconError;

/// The scheme of the streaming kernel ([`crate::decode::DecodePlan`], [`Scheme::plan`]).
///
/// Callers choose an unwrapping with [`crate::plan::Unwrap`], whose `heterodyne` and
/// `hierarchical` run this kernel; this type is the kernel's own parameter, for code that drives
/// the kernel directly (benchmarks, the kernel's tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum UnwrapMethod {
    /// Hierarchical when the set contains frequency 1, else heterodyne.
    #[default]
    Auto,
    /// Multi-frequency heterodyne (paper eqs. 16–25).
    Heterodyne,
    /// Hierarchical multi-frequency from a unit frequency.
    Hierarchical,
}

impl UnwrapMethod {
    /// The name in messages (the names of [`crate::plan::Unwrap`] for the two schemes).
    pub fn name(self) -> &'static str {
        match self {
            UnwrapMethod::Auto => "auto",
            UnwrapMethod::Heterodyne => "heterodyne",
            UnwrapMethod::Hierarchical => "hierarchical",
        }
    }
}

/// A planned unwrapping scheme; indices refer to the capture's frequency order.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Scheme {
    /// Three-frequency heterodyne, `idx` = indices of `f1 > f2 > f3`.
    Heterodyne3 {
        /// Capture indices of `f1 > f2 > f3`.
        idx: [usize; 3],
        /// The frequencies `f1, f2, f3`.
        freqs: [u32; 3],
        /// True when `f23 > f12`, so `φ123 = wrap(φ23 − φ12)`.
        swap: bool,
    },
    /// Two-frequency heterodyne, `f1 − f2 = 1`.
    Heterodyne2 {
        /// Capture indices of `f1 > f2`.
        idx: [usize; 2],
        /// The frequencies.
        freqs: [u32; 2],
    },
    /// Hierarchical: capture indices in ascending frequency, the first of frequency 1.
    Hierarchical {
        /// Capture indices, ascending frequency.
        levels: Vec<usize>,
        /// The frequencies, ascending, starting at 1.
        freqs: Vec<u32>,
    },
}

/// A rule of a temporal unwrapping method that a frequency set breaks, with the values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum UnwrapRule {
    /// Two frequencies are equal (or one is 0).
    #[error("frequencies must be distinct and positive")]
    NotDistinct,
    /// Hierarchical unwrapping starts from one fringe across the pattern.
    #[error(
        "hierarchical unwrapping needs the unit frequency 1 (one fringe across the pattern) in \
         the set"
    )]
    NoUnitFrequency,
    /// Three frequencies whose beat of beats is not 1.
    #[error(
        "three-frequency heterodyne needs a final beat of 1, but f12 = {} − {} = {}, f23 = {} − \
         {} = {}, f123 = {}",
        f[0], f[1], beats[0], f[1], f[2], beats[1], beats[2]
    )]
    Beat3 {
        /// The frequencies, descending.
        f: [u32; 3],
        /// `f12`, `f23` and `f123`.
        beats: [u32; 3],
    },
    /// Two frequencies that differ by more than 1.
    #[error("two-frequency heterodyne needs f1 − f2 = 1 (got {beat})")]
    Beat2 {
        /// `f1 − f2`.
        beat: u32,
    },
    /// A method given too few or too many frequencies.
    #[error("{method} needs {} frequencies (got {count})", count_range(*min, *max))]
    Count {
        /// `heterodyne unwrapping`, `number-theoretic decoding`, `fused decoding`.
        method: &'static str,
        /// Fewest frequencies.
        min: usize,
        /// Most frequencies (`None`: no limit).
        max: Option<usize>,
        /// Frequencies given.
        count: usize,
    },
    /// Neither scheme of `auto` applies.
    #[error("no unit frequency for hierarchical unwrapping, and heterodyne fails: {0}")]
    NeitherScheme(Box<UnwrapRule>),
    /// Two frequencies with a common factor (number-theoretic decoding).
    #[error("number-theoretic decoding needs coprime frequencies, but gcd({a}, {b}) = {gcd}")]
    NotCoprime {
        /// The highest frequency.
        a: u32,
        /// The other.
        b: u32,
        /// Their greatest common divisor.
        gcd: u32,
    },
    /// Two fringe orders with the same difference (number-theoretic decoding).
    #[error("orders of {a} and {b} are not unique")]
    NotUnique {
        /// The highest frequency.
        a: u32,
        /// The other.
        b: u32,
    },
    /// A factor common to every frequency (fused decoding).
    #[error(
        "the frequencies share the factor {factor}, so every phase is ambiguous {factor}-fold \
         (no combination has a unit beat)"
    )]
    CommonFactor {
        /// The factor.
        factor: i64,
    },
    /// The fused lattice is degenerate (an internal error: a singular Gram matrix).
    #[error("degenerate lattice (internal error: singular Gram matrix)")]
    Degenerate,
}

/// `2 to 3`, or `at least 2` without an upper limit.
fn count_range(min: usize, max: Option<usize>) -> String {
    max.map_or_else(|| format!("at least {min}"), |max| format!("{min} to {max}"))
}

/// The error of frequency set `freqs` breaking `rule`.
pub(crate) fn unwrap_err(freqs: &[u32], rule: UnwrapRule) -> ReconError {
    ReconError::Unwrap { frequencies: freqs.to_vec(), rule }
}

impl Scheme {
    /// Chooses the scheme for `freqs` (capture order) and `method`.
    pub fn plan(freqs: &[u32], method: UnwrapMethod) -> Result<Scheme, ReconError> {
        let mut sorted = freqs.to_vec();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(unwrap_err(freqs, UnwrapRule::NotDistinct));
        }
        match method {
            UnwrapMethod::Hierarchical => Self::hierarchical(freqs),
            UnwrapMethod::Heterodyne => Self::heterodyne(freqs),
            _ => {
                if freqs.contains(&1) {
                    Self::hierarchical(freqs)
                } else {
                    Self::heterodyne(freqs).map_err(|e| match e {
                        ReconError::Unwrap { frequencies, rule } => ReconError::Unwrap {
                            frequencies,
                            rule: UnwrapRule::NeitherScheme(Box::new(rule)),
                        },
                        other => other,
                    })
                }
            }
        }
    }

    fn hierarchical(freqs: &[u32]) -> Result<Scheme, ReconError> {
        let mut levels: Vec<usize> = (0..freqs.len()).collect();
        levels.sort_by_key(|&i| freqs[i]);
        if freqs[levels[0]] != 1 {
            return Err(unwrap_err(freqs, UnwrapRule::NoUnitFrequency));
        }
        let sorted = levels.iter().map(|&i| freqs[i]).collect();
        Ok(Scheme::Hierarchical { levels, freqs: sorted })
    }

    fn heterodyne(freqs: &[u32]) -> Result<Scheme, ReconError> {
        let mut idx: Vec<usize> = (0..freqs.len()).collect();
        idx.sort_by_key(|&i| std::cmp::Reverse(freqs[i]));
        match *idx.as_slice() {
            [a, b, c] => {
                let (f1, f2, f3) = (freqs[a], freqs[b], freqs[c]);
                let (f12, f23) = (f1 - f2, f2 - f3);
                let f123 = f12.abs_diff(f23);
                if f123 != 1 {
                    let rule = UnwrapRule::Beat3 { f: [f1, f2, f3], beats: [f12, f23, f123] };
                    return Err(unwrap_err(freqs, rule));
                }
                Ok(Scheme::Heterodyne3 { idx: [a, b, c], freqs: [f1, f2, f3], swap: f23 > f12 })
            }
            [a, b] => {
                let (f1, f2) = (freqs[a], freqs[b]);
                if f1 - f2 != 1 {
                    return Err(unwrap_err(freqs, UnwrapRule::Beat2 { beat: f1 - f2 }));
                }
                Ok(Scheme::Heterodyne2 { idx: [a, b], freqs: [f1, f2] })
            }
            _ => {
                let method = "heterodyne unwrapping";
                let rule = UnwrapRule::Count { method, min: 2, max: Some(3), count: freqs.len() };
                Err(unwrap_err(freqs, rule))
            }
        }
    }

    /// The method name for `reconstruction.json`.
    pub fn method_name(&self) -> &'static str {
        match self {
            Scheme::Heterodyne3 { .. } | Scheme::Heterodyne2 { .. } => "heterodyne",
            Scheme::Hierarchical { .. } => "hierarchical",
        }
    }

    /// Capture index of the highest frequency (whose absolute phase is the output).
    pub fn highest(&self) -> usize {
        match self {
            Scheme::Heterodyne3 { idx, .. } => idx[0],
            Scheme::Heterodyne2 { idx, .. } => idx[0],
            Scheme::Hierarchical { levels, .. } => *levels.last().expect("at least one level"),
        }
    }

    /// The highest frequency.
    pub fn highest_frequency(&self) -> u32 {
        match self {
            Scheme::Heterodyne3 { freqs, .. } => freqs[0],
            Scheme::Heterodyne2 { freqs, .. } => freqs[0],
            Scheme::Hierarchical { freqs, .. } => *freqs.last().expect("at least one level"),
        }
    }

    /// Names, beat frequencies and paper equations of the beat phases this scheme forms
    /// (empty for hierarchical).
    pub fn beats(&self) -> Vec<Beat> {
        match *self {
            Scheme::Heterodyne3 { freqs: [f1, f2, f3], .. } => vec![
                Beat { name: "f12", frequency: f1 - f2, equation: "eq. 16" },
                Beat { name: "f23", frequency: f2 - f3, equation: "eq. 17" },
                Beat { name: "f123", frequency: 1, equation: "eq. 18" },
            ],
            Scheme::Heterodyne2 { freqs: [f1, f2], .. } => {
                vec![Beat { name: "f12", frequency: f1 - f2, equation: "eq. 16" }]
            }
            Scheme::Hierarchical { .. } => Vec::new(),
        }
    }

    /// Unwraps one pixel in `f64` from its wrapped phases (capture order, each in `[0, 2π)`):
    /// returns the absolute phase of the highest frequency and its fringe order.
    ///
    /// The straightforward per-pixel version of what the fast decoder does in `f32`.
    pub fn unwrap_pixel(&self, wrapped: &[f64]) -> (f64, i64) {
        let wrap = |x: f64| if x < 0.0 { x + TAU } else { x };
        let step = |coarse: f64, ratio: f64, fine: f64| -> (f64, f64) {
            let k = ((ratio * coarse - fine) / TAU).round_ties_even();
            (fine + TAU * k, k)
        };
        match self {
            Scheme::Heterodyne3 { idx, freqs: [f1, f2, f3], swap } => {
                let (p1, p2, p3) = (wrapped[idx[0]], wrapped[idx[1]], wrapped[idx[2]]);
                let p12 = wrap(p1 - p2);
                let p23 = wrap(p2 - p3);
                let p123 = if *swap { wrap(p23 - p12) } else { wrap(p12 - p23) };
                let f12 = f64::from(f1 - f2);
                let f123 = f64::from((f1 - f2).abs_diff(f2 - f3));
                let (u12, _) = step(p123, f12 / f123, p12);
                let (u1, k1) = step(u12, f64::from(*f1) / f12, p1);
                (u1, k1 as i64)
            }
            Scheme::Heterodyne2 { idx, freqs: [f1, f2] } => {
                let (p1, p2) = (wrapped[idx[0]], wrapped[idx[1]]);
                let beat = wrap(p1 - p2);
                let (u1, k1) = step(beat, f64::from(*f1) / f64::from(f1 - f2), p1);
                (u1, k1 as i64)
            }
            Scheme::Hierarchical { levels, freqs } => {
                let mut u = wrapped[levels[0]];
                let mut k = 0.0;
                for l in 1..levels.len() {
                    let ratio = f64::from(freqs[l]) / f64::from(freqs[l - 1]);
                    (u, k) = step(u, ratio, wrapped[levels[l]]);
                }
                (u, k as i64)
            }
        }
    }
}

/// A beat phase formed by heterodyne unwrapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Beat {
    /// File-name part, `f12` for `φ12`.
    pub name: &'static str,
    /// Its fringe frequency.
    pub frequency: u32,
    /// The paper equation that forms it.
    pub equation: &'static str,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_picks_from_the_set() {
        let s = Scheme::plan(&[73, 64, 56], UnwrapMethod::Auto).unwrap();
        assert_eq!(s, Scheme::Heterodyne3 { idx: [0, 1, 2], freqs: [73, 64, 56], swap: false });
        assert_eq!(s.highest_frequency(), 73);
        let s = Scheme::plan(&[16, 1], UnwrapMethod::Auto).unwrap();
        assert_eq!(s, Scheme::Hierarchical { levels: vec![1, 0], freqs: vec![1, 16] });
        assert_eq!(s.highest(), 0);
        let s = Scheme::plan(&[56, 73, 64], UnwrapMethod::Heterodyne).unwrap();
        assert_eq!(s, Scheme::Heterodyne3 { idx: [1, 2, 0], freqs: [73, 64, 56], swap: false });
        assert!(matches!(
            Scheme::plan(&[70, 64, 57], UnwrapMethod::Auto).unwrap(),
            Scheme::Heterodyne3 { swap: true, .. }
        ));
        assert!(matches!(
            Scheme::plan(&[16, 15], UnwrapMethod::Auto).unwrap(),
            Scheme::Heterodyne2 { .. }
        ));
    }

    #[test]
    fn unsolvable_sets_say_why() {
        // 73 − 64 = 9, 64 − 50 = 14, |9 − 14| = 5.
        match Scheme::plan(&[73, 64, 50], UnwrapMethod::Heterodyne) {
            Err(ReconError::Unwrap { frequencies, rule: UnwrapRule::Beat3 { f, beats } }) => {
                assert_eq!((frequencies, f, beats), (vec![73, 64, 50], [73, 64, 50], [9, 14, 5]));
            }
            other => panic!("{other:?}"),
        }
        let e = Scheme::plan(&[73, 64, 50], UnwrapMethod::Heterodyne).unwrap_err().to_string();
        assert!(e.contains("f123 = 5") && e.contains("[73, 64, 50]"), "{e}");
        let e = Scheme::plan(&[4, 16, 64], UnwrapMethod::Hierarchical).unwrap_err().to_string();
        assert!(e.contains("unit frequency"), "{e}");
        let e = Scheme::plan(&[4, 16, 64], UnwrapMethod::Auto).unwrap_err().to_string();
        assert!(e.contains("no unit frequency"), "{e}");
        let e = Scheme::plan(&[8, 8, 1], UnwrapMethod::Auto).unwrap_err().to_string();
        assert!(e.contains("distinct"), "{e}");
        assert!(Scheme::plan(&[20], UnwrapMethod::Auto).is_err());
        assert!(Scheme::plan(&[1], UnwrapMethod::Auto).is_ok());
    }

    #[test]
    fn beats_of_the_paper_set() {
        let s = Scheme::plan(&[73, 64, 56], UnwrapMethod::Auto).unwrap();
        let f: Vec<u32> = s.beats().iter().map(|b| b.frequency).collect();
        assert_eq!(f, vec![9, 8, 1]);
    }
}
