//! Number-theoretic temporal unwrapping for coprime frequency pairs (CRT style, with a lookup).
//!
//! With `u_i = ψ_i/2π ∈ [0, 1)` and orders `k_i` (`u_i + k_i = f_i t`), for the highest
//! frequency `h` and any other `j`:
//! `f_j u_h − f_h u_j = f_h k_j − f_j k_h =: m_j`, an integer. When `gcd(f_h, f_j) = 1` the
//! Chinese remainder theorem makes `m_j` name the pair `(k_h, k_j)` uniquely over one pattern
//! width, so a table built once from every segment of `t ∈ [0, 1)` maps `round(m̃_j)` to `k_h`.
//! Every other frequency gives an independent vote; the rounding residual `|m̃_j − m_j|` (0 for
//! noise-free data, 0.5 at the decision boundary) measures how safe each vote is.
//!
//! Per-pixel confidence: `1 − 2·max_j |m̃_j − m_j|` (1 = exact, 0 = at a boundary), and 0 when the
//! votes disagree or a vote falls outside the table. Pixels below the threshold are masked.

use std::f32::consts::TAU;

use crate::error::ReconError;
use crate::unwrap::UnwrapRule;

/// A planned number-theoretic decoder.
#[derive(Debug, Clone)]
pub struct NumberTheoreticPlan {
    freqs: Vec<u32>,
    hi: usize,
    /// Per other frequency: `(index, offset, table m + offset → k_h or −1)`.
    tables: Vec<(usize, i64, Vec<i32>)>,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

impl NumberTheoreticPlan {
    /// Plans the decoder; every frequency must be coprime with the highest.
    pub fn new(freqs: &[u32]) -> Result<Self, ReconError> {
        let err = |rule| crate::unwrap::unwrap_err(freqs, rule);
        if freqs.len() < 2 {
            let method = "number-theoretic decoding";
            return Err(err(UnwrapRule::Count { method, min: 2, max: None, count: freqs.len() }));
        }
        let hi = (0..freqs.len()).max_by_key(|&i| freqs[i]).expect("non-empty");
        let fh = freqs[hi];
        let mut tables = Vec::new();
        for (j, &fj) in freqs.iter().enumerate() {
            if j == hi {
                continue;
            }
            if fj == fh || fj == 0 {
                return Err(err(UnwrapRule::NotDistinct));
            }
            let g = gcd(fh, fj);
            if g != 1 {
                return Err(err(UnwrapRule::NotCoprime { a: fh, b: fj, gcd: g }));
            }
            // Segments of t in [0, 1): breakpoints a/fh and b/fj (compare as integers a·fj, b·fh).
            let (fh64, fj64) = (i64::from(fh), i64::from(fj));
            let off = fh64 + fj64;
            let mut table = vec![-1i32; (2 * off + 1) as usize];
            let (mut a, mut b) = (0i64, 0i64); // current k_h, k_j
            loop {
                let m = fh64 * b - fj64 * a;
                let slot = &mut table[(m + off) as usize];
                if *slot >= 0 && *slot != a as i32 {
                    return Err(err(UnwrapRule::NotUnique { a: fh, b: fj }));
                }
                *slot = a as i32;
                // Next breakpoint: (a+1)/fh or (b+1)/fj.
                let next_a = (a + 1) * fj64;
                let next_b = (b + 1) * fh64;
                if next_a <= next_b {
                    a += 1;
                }
                if next_b <= next_a {
                    b += 1;
                }
                if a >= fh64 || b >= fj64 {
                    break;
                }
            }
            tables.push((j, off, table));
        }
        Ok(Self { freqs: freqs.to_vec(), hi, tables })
    }

    /// Capture index of the highest frequency.
    pub fn highest(&self) -> usize {
        self.hi
    }

    /// Unwraps one pixel from its wrapped phases (capture order, `[0, 2π)`): the absolute
    /// phase of the highest frequency, its order, and the confidence in `[0, 1]`.
    #[inline]
    pub fn unwrap_pixel(&self, wrapped: &[f32]) -> (f32, f32, f32) {
        let uh = wrapped[self.hi] / TAU;
        let fh = self.freqs[self.hi] as f32;
        let mut k = i32::MIN;
        let mut worst = 0f32;
        let mut agree = true;
        for (j, off, table) in &self.tables {
            let uj = wrapped[*j] / TAU;
            let mt = self.freqs[*j] as f32 * uh - fh * uj;
            let m = mt.round();
            worst = worst.max((mt - m).abs());
            let idx = m as i64 + off;
            let kj =
                if idx >= 0 && (idx as usize) < table.len() { table[idx as usize] } else { -1 };
            if kj < 0 || (k != i32::MIN && kj != k) {
                agree = false;
            }
            k = kj;
        }
        let conf = if agree { (1.0 - 2.0 * worst).max(0.0) } else { 0.0 };
        let kf = k.max(0) as f32;
        (TAU * (uh + kf), kf, conf)
    }

    /// Decodes whole maps; pixels with `valid[p]` false are skipped (NaN).
    pub fn decode(
        &self,
        wrapped: &[&[f32]],
        valid: &[bool],
        phase: &mut [f32],
        order: &mut [f32],
        confidence: &mut [f32],
    ) {
        use rayon::prelude::*;
        let n = self.freqs.len();
        phase
            .par_iter_mut()
            .zip(order.par_iter_mut())
            .zip(confidence.par_iter_mut())
            .enumerate()
            .for_each(|(p, ((ph, or), cf))| {
                if !valid[p] {
                    (*ph, *or, *cf) = (f32::NAN, 0.0, 0.0);
                    return;
                }
                let mut w = [0f32; 8];
                for i in 0..n.min(8) {
                    w[i] = wrapped[i][p];
                }
                (*ph, *or, *cf) = self.unwrap_pixel(&w[..n]);
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrapped_at(freqs: &[u32], t: f64, noise: &[f64]) -> Vec<f32> {
        freqs
            .iter()
            .zip(noise)
            .map(|(&f, &n)| {
                let p = (std::f64::consts::TAU * f64::from(f) * t + n)
                    .rem_euclid(std::f64::consts::TAU) as f32;
                if p >= TAU { 0.0 } else { p }
            })
            .collect()
    }

    #[test]
    fn coprime_sets_decode_exactly_without_noise() {
        for freqs in [vec![7u32, 9], vec![11, 13, 15], vec![64, 63, 61]] {
            let plan = NumberTheoreticPlan::new(&freqs).unwrap();
            let fh = f64::from(*freqs.iter().max().unwrap());
            for i in 0..2000 {
                let t = (i as f64 + 0.5) / 2000.0;
                let w = wrapped_at(&freqs, t, &[0.0; 3]);
                let (ph, k, c) = plan.unwrap_pixel(&w);
                let want = std::f64::consts::TAU * fh * t;
                assert!((f64::from(ph) - want).abs() < 1e-3, "{freqs:?} t {t}: {ph} vs {want}");
                assert_eq!(k, (fh * t).floor() as f32);
                assert!(c > 0.99);
            }
        }
    }

    #[test]
    fn small_noise_is_tolerated_and_large_noise_flagged() {
        let freqs = [11u32, 13, 15];
        let plan = NumberTheoreticPlan::new(&freqs).unwrap();
        let mut wrong_confident = 0;
        let mut s = 1u64;
        for i in 0..5000 {
            let t = 0.01 + 0.98 * (i as f64 / 5000.0);
            let noise: Vec<f64> = (0..3)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                    ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.6
                })
                .collect();
            let w = wrapped_at(&freqs, t, &noise);
            let (ph, _, c) = plan.unwrap_pixel(&w);
            let want = std::f64::consts::TAU * 15.0 * t;
            if (f64::from(ph) - want).abs() > 1.0 && c > 0.5 {
                wrong_confident += 1;
            }
        }
        assert_eq!(wrong_confident, 0);
    }

    #[test]
    fn non_coprime_is_an_error() {
        let e = NumberTheoreticPlan::new(&[64, 56]).unwrap_err().to_string();
        assert!(e.contains("gcd(64, 56) = 8"), "{e}");
        assert!(NumberTheoreticPlan::new(&[64]).is_err());
    }
}
