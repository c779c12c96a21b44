//! Projector–camera gamma: estimate it from the captured harmonics and remove the phase ripple.
//!
//! A projector with gamma `γ` shows `((1 + cos θ)/2)^γ = cos^{2γ}(θ/2)` instead of a sinusoid.
//! Its Fourier coefficients obey `c_m / c_{m−1} = (γ − m + 1)/(γ + m)` (a Beta-function
//! identity), so `r = c₂/c₁ = (γ − 1)/(γ + 2)` and `γ = (1 + 2r)/(1 − r)`. The camera's gain,
//! albedo and ambient light are affine and leave the ratios unchanged.
//!
//! # Which harmonics an N-step capture sees
//! The N-step DFT has bins `0..N`; harmonic `m` lands in bins `±m mod N`. Bin 1 (the phase)
//! collects harmonics `m ≡ ±1 (mod N)`: 1, N−1, N+1, 2N−1…, so the phase error is a ripple
//! `ψ − Φ = arg(1 + ρ_{N−1} e^{−iNΦ} + ρ_{N+1} e^{iNΦ} + …)`, `ρ_m = c_m/c₁`, at N times the
//! fringe frequency. Bin 2 sees harmonic 2 alone when `N ≥ 5` (complex, `∝ e^{2iΦ}`) and as
//! `2 c₂ cos 2Φ` when `N = 4` (the bin is its own conjugate); both let us estimate `r`. With
//! `N = 3` the second harmonic aliases into bin 1 (`−2 ≡ 1 mod 3`) and no harmonic is
//! observable: gamma cannot be estimated from the capture (state it, or pre-compensate the
//! patterns with `fringe patterns --gamma`).
//!
//! # Correction
//! Given `γ`, every `ρ_m` follows from the recurrence, and the true phase solves
//! `Φ = ψ − arg(1 + Σ ρ e^{±iNΦ})`, found by three fixed-point iterations (the map contracts
//! by about `N·|ρ|`, tiny for real gammas). The ripple metric is the amplitude of the `NΦ`
//! component of the phase's deviation from its one-period running mean, along rows.

use std::f32::consts::TAU;

/// Errors of gamma estimation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GammaError {
    /// Too few steps to see a harmonic.
    #[error(
        "gamma cannot be estimated from a {steps}-step capture: harmonic 2 aliases into the phase bin (need N >= 4)"
    )]
    TooFewSteps {
        /// The number of steps.
        steps: usize,
    },
    /// Not enough valid pixels.
    #[error("gamma estimation needs valid pixels with fringes ({valid} usable)")]
    NoData {
        /// Usable pixels.
        valid: usize,
    },
}

/// `c_m / c_1` for a projector gamma `γ`, `m ≥ 1`.
pub fn harmonic_ratio(gamma: f64, m: usize) -> f64 {
    let mut r = 1.0;
    for j in 2..=m {
        let j = j as f64;
        r *= (gamma - j + 1.0) / (gamma + j);
    }
    r
}

/// `γ` from `r = c₂/c₁`.
pub fn gamma_from_ratio(r: f64) -> f64 {
    (1.0 + 2.0 * r) / (1.0 - r)
}

/// Estimates `γ` from the `steps` frames of one frequency (`I_k = A + B cos(Φ + shift·2πk/N)`),
/// over pixels where `valid` holds. Returns `(γ, c₂/c₁)`.
pub fn estimate(frames: &[&[f32]], shift: i8, valid: &[bool]) -> Result<(f64, f64), GammaError> {
    let n = frames.len();
    if n < 4 {
        return Err(GammaError::TooFewSteps { steps: n });
    }
    let s = f64::from(shift);
    let (c1w, s1w): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|k| {
            let d = s * TAU as f64 * k as f64 / n as f64;
            (d.cos(), -d.sin())
        })
        .unzip();
    let (c2w, s2w): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|k| {
            let d = 2.0 * s * TAU as f64 * k as f64 / n as f64;
            (d.cos(), -d.sin())
        })
        .unzip();
    let (mut num, mut den, mut used) = (0f64, 0f64, 0usize);
    let mut per_pixel = Vec::new();
    for p in 0..valid.len() {
        if !valid[p] {
            continue;
        }
        let (mut re1, mut im1, mut re2, mut im2) = (0f64, 0f64, 0f64, 0f64);
        for k in 0..n {
            let v = f64::from(frames[k][p]);
            re1 += v * c1w[k];
            im1 += v * s1w[k];
            re2 += v * c2w[k];
            im2 += v * s2w[k];
        }
        let mag1 = (re1 * re1 + im1 * im1).sqrt();
        if mag1 < 1e-6 {
            continue;
        }
        let phi = im1.atan2(re1);
        let (c2p, s2p) = ((2.0 * phi).cos(), (2.0 * phi).sin());
        used += 1;
        if n == 4 {
            // X₂ = 2·(N/2)c₂ cos 2Φ (real): least squares over pixels.
            num += re2 / mag1 * 2.0 * c2p;
            den += 4.0 * c2p * c2p;
        } else {
            // Re(X₂ e^{−2iΦ}) / |X₁| = c₂/c₁.
            per_pixel.push((re2 * c2p + im2 * s2p) / mag1);
        }
    }
    let r = if n == 4 {
        if used < 16 || den <= 0.0 {
            return Err(GammaError::NoData { valid: used });
        }
        num / den
    } else {
        if per_pixel.len() < 16 {
            return Err(GammaError::NoData { valid: per_pixel.len() });
        }
        let mid = per_pixel.len() / 2;
        *per_pixel.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1
    };
    Ok((gamma_from_ratio(r), r))
}

/// A planned ripple correction for gamma `γ` and `N` steps.
#[derive(Debug, Clone)]
pub struct RippleCorrection {
    steps: usize,
    /// `(multiple j of NΦ, ρ for e^{+ijNΦ}, ρ for e^{−ijNΦ})`.
    terms: Vec<(f32, f32, f32)>,
}

impl RippleCorrection {
    /// Plans the correction (harmonics up to `3N + 1`).
    pub fn new(gamma: f64, steps: usize) -> Self {
        let terms = (1..=3)
            .map(|j| {
                let plus = harmonic_ratio(gamma, j * steps + 1);
                let minus = harmonic_ratio(gamma, j * steps - 1);
                (j as f32, plus as f32, minus as f32)
            })
            .collect();
        Self { steps, terms }
    }

    /// Phase error `ψ − Φ` at true phase `Φ`.
    #[inline]
    pub fn error_at(&self, phi: f32) -> f32 {
        let n = self.steps as f32;
        let (mut re, mut im) = (1f32, 0f32);
        for &(j, plus, minus) in &self.terms {
            let (s, c) = (j * n * phi).sin_cos();
            re += (plus + minus) * c;
            im += (plus - minus) * s;
        }
        im.atan2(re)
    }

    /// The corrected phase for a measured (wrapped or absolute) phase `psi`.
    #[inline]
    pub fn correct(&self, psi: f32) -> f32 {
        let mut phi = psi;
        for _ in 0..3 {
            phi = psi - self.error_at(phi);
        }
        phi
    }

    /// Corrects a map in place (NaN stays NaN).
    pub fn correct_map(&self, phase: &mut [f32]) {
        use rayon::prelude::*;
        phase.par_iter_mut().for_each(|p| {
            if p.is_finite() {
                *p = self.correct(*p);
            }
        });
    }
}

/// Ripple metric: amplitude (rad) of the `N·Φ` component of the deviation of the absolute
/// phase `phase` (row-major `width` wide, NaN invalid) from its running mean over one fringe
/// period along rows. `None` when there is too little data.
pub fn ripple_amplitude(phase: &[f32], width: usize, steps: usize) -> Option<f32> {
    // Fringe period in pixels from the median phase gradient.
    let mut grads: Vec<f32> = phase
        .chunks(width)
        .flat_map(|r| r.windows(2).map(|w| (w[1] - w[0]).abs()))
        .filter(|g| g.is_finite() && *g > 0.0)
        .step_by(5)
        .collect();
    if grads.len() < 16 {
        return None;
    }
    let mid = grads.len() / 2;
    let g = *grads.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
    let period = (TAU / g).round().max(2.0) as usize;
    if period >= width {
        return None;
    }
    let n = steps as f32;
    let (mut sc, mut ss, mut cc, mut s2, mut cnt) = (0f64, 0f64, 0f64, 0f64, 0usize);
    for row in phase.chunks(width) {
        let mut x = 0;
        while x + period <= row.len() {
            let win = &row[x..x + period];
            if win.iter().all(|v| v.is_finite()) {
                let mean = win.iter().map(|&v| f64::from(v)).sum::<f64>() / period as f64;
                // Remove the linear trend: the running mean is centred at the window middle.
                let c = x + period / 2;
                let slope = f64::from(win[period - 1] - win[0]) / (period - 1) as f64;
                let centre = mean + slope * ((period / 2) as f64 - (period - 1) as f64 / 2.0);
                let r = f64::from(row[c]) - centre;
                let (s, co) = (n * row[c]).sin_cos();
                sc += r * f64::from(co);
                ss += r * f64::from(s);
                cc += f64::from(co * co);
                s2 += f64::from(s * s);
                cnt += 1;
            }
            x += 3;
        }
    }
    if cnt < 64 {
        return None;
    }
    let a = sc / cc.max(1e-12);
    let b = ss / s2.max(1e-12);
    Some((a * a + b * b).sqrt() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames_with_gamma(gamma: f64, n: usize, w: usize, h: usize) -> (Vec<Vec<f32>>, Vec<f32>) {
        let mut frames = vec![vec![0f32; w * h]; n];
        let mut truth = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let phi = TAU as f64 * 9.0 * x as f64 / w as f64 + 0.3 * y as f64 / h as f64;
                truth[y * w + x] = phi as f32;
                for (k, f) in frames.iter_mut().enumerate() {
                    let th = phi + TAU as f64 * k as f64 / n as f64;
                    let proj = (0.5 + 0.5 * th.cos()).powf(gamma);
                    f[y * w + x] = (20.0 + 200.0 * proj) as f32;
                }
            }
        }
        (frames, truth)
    }

    fn n_step(frames: &[Vec<f32>], p: usize) -> f32 {
        let n = frames.len();
        let (mut c, mut s) = (0f32, 0f32);
        for (k, f) in frames.iter().enumerate() {
            let d = TAU * k as f32 / n as f32;
            c += f[p] * d.cos();
            s -= f[p] * d.sin();
        }
        s.atan2(c)
    }

    #[test]
    fn ratio_formula_matches_numeric_fourier_series() {
        for gamma in [1.0f64, 1.8, 2.2, 3.0] {
            let m = 4096;
            let coef = |h: usize| -> f64 {
                (0..m)
                    .map(|i| {
                        let th = std::f64::consts::TAU * i as f64 / m as f64;
                        (0.5 + 0.5 * th.cos()).powf(gamma) * (h as f64 * th).cos()
                    })
                    .sum::<f64>()
            };
            for h in 2..6 {
                let want = coef(h) / coef(1);
                assert!((harmonic_ratio(gamma, h) - want).abs() < 1e-6, "γ {gamma} m {h}");
            }
        }
    }

    #[test]
    fn estimates_gamma_and_removes_ripple() {
        for n in [4usize, 5, 6] {
            let (w, h) = (256, 16);
            let (frames, truth) = frames_with_gamma(2.2, n, w, h);
            let refs: Vec<&[f32]> = frames.iter().map(|f| f.as_slice()).collect();
            let valid = vec![true; w * h];
            let (g, _) = estimate(&refs, 1, &valid).unwrap();
            assert!((g - 2.2).abs() < 0.05, "N={n}: gamma {g}");
            let corr = RippleCorrection::new(g, n);
            let (mut before, mut after) = (0f32, 0f32);
            let mut measured = vec![0f32; w * h];
            for p in 0..w * h {
                let psi = n_step(&frames, p);
                measured[p] = truth[p] + crate::spatial::wrapped_diff(psi - truth[p]);
                before = before.max(crate::spatial::wrapped_diff(psi - truth[p]).abs());
                after = after.max(crate::spatial::wrapped_diff(corr.correct(psi) - truth[p]).abs());
            }
            assert!(before > 0.01 || n > 4, "N={n}: ripple before {before}");
            assert!(after < 2e-3, "N={n}: ripple after {after} (before {before})");
            let amp = ripple_amplitude(&measured, w, n).unwrap();
            if n == 4 {
                assert!((amp - before).abs() < 0.3 * before, "metric {amp} vs {before}");
            }
        }
    }

    #[test]
    fn three_steps_is_an_error() {
        let f = vec![0f32; 4];
        let refs = [f.as_slice(), f.as_slice(), f.as_slice()];
        assert!(matches!(estimate(&refs, 1, &[true; 4]), Err(GammaError::TooFewSteps { .. })));
    }
}
