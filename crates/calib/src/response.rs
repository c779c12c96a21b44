//! The projector–camera response from a ramp of flat grey levels.
//!
//! The projector shows uniform levels `l` (e.g. 0, 16, …, 255) on a white target and the camera
//! records the mean grey level `g` of a central window at each. The response
//! `g = offset + gain · (l / 255)^γ` is fitted by least squares; `γ` is what pattern generation
//! pre-compensates (`PatternSpec::gamma`) and decoding assumes. An uncorrected `γ ≠ 1` turns
//! each sinusoid into harmonics that an N-step decoder aliases into a phase ripple of `N`
//! periods per fringe.

use fringe_recon::rig::Response;

use crate::lm;

/// Why a ramp cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ResponseError {
    /// Too few levels, or levels and grey values of different lengths.
    #[error(
        "a response needs at least 4 distinct levels with one grey value each (got {levels} levels, {grey} values)"
    )]
    TooFew {
        /// Levels given.
        levels: usize,
        /// Grey values given.
        grey: usize,
    },
    /// The camera saw no change along the ramp.
    #[error(
        "the camera grey level does not rise along the ramp ({low:.1} to {high:.1}): is the projector on and the target lit?"
    )]
    Flat {
        /// Grey at the lowest level.
        low: f64,
        /// Grey at the highest level.
        high: f64,
    },
}

/// Fits the response to mean grey levels `grey` measured at displayed `levels`. Saturated
/// samples (grey ≥ 254.5) are left out.
pub fn fit_response(levels: &[u8], grey: &[f64]) -> Result<Response, ResponseError> {
    let pairs: Vec<(f64, f64)> = levels
        .iter()
        .zip(grey)
        .filter(|(_, g)| g.is_finite() && **g < 254.5)
        .map(|(&l, &g)| (f64::from(l) / 255.0, g))
        .collect();
    if pairs.len() < 4 || levels.len() != grey.len() {
        return Err(ResponseError::TooFew { levels: levels.len(), grey: grey.len() });
    }
    let (lo, hi) = (pairs.first().expect("non-empty"), pairs.last().expect("non-empty"));
    if !(hi.1 - lo.1 > 5.0) {
        return Err(ResponseError::Flat { low: lo.1, high: hi.1 });
    }
    let m = pairs.len();
    let f = |p: &[f64], out: &mut [f64]| {
        for (o, &(x, g)) in out.iter_mut().zip(&pairs) {
            *o = p[0] + p[1] * x.powf(p[2]) - g;
        }
    };
    let start = vec![lo.1, (hi.1 - lo.1) / (hi.0 - lo.0).max(1e-3), 2.0];
    let fit = lm::fit(start, &[false; 3], m, &f);
    Ok(Response {
        gamma: fit.params[2],
        offset: fit.params[0],
        gain: fit.params[1],
        levels: levels.to_vec(),
        grey: grey.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ramp rendered with a known response (plus deterministic ±0.5 grey dither) gives it back.
    #[test]
    fn recovers_a_known_gamma() {
        let levels: Vec<u8> = (0..=16).map(|k| (k * 16).min(255) as u8).collect();
        let grey: Vec<f64> = levels
            .iter()
            .enumerate()
            .map(|(k, &l)| {
                7.0 + 200.0 * (f64::from(l) / 255.0).powf(2.2) + if k % 2 == 0 { 0.5 } else { -0.5 }
            })
            .collect();
        let r = fit_response(&levels, &grey).unwrap();
        assert!((r.gamma - 2.2).abs() < 0.02, "{r:?}");
        assert!((r.offset - 7.0).abs() < 0.6 && (r.gain - 200.0).abs() < 1.5, "{r:?}");
        assert!(matches!(
            fit_response(&levels[..3], &grey[..3]),
            Err(ResponseError::TooFew { .. })
        ));
        assert!(matches!(
            fit_response(&levels, &vec![10.0; levels.len()]),
            Err(ResponseError::Flat { .. })
        ));
    }
}
