//! Fused maximum-likelihood temporal unwrapping: every frequency at once.
//!
//! # Model
//! With `t = x / W` the projector coordinate and `u_i = ψ_i / 2π ∈ [0, 1)` the wrapped phase of
//! frequency `f_i` in cycles, the orders `k_i` satisfy `u_i + k_i = f_i t + n_i` with noise
//! `n_i` of standard deviation `σ_i = sqrt(2/N)·σ / (2π B_i)` (the N-step phase noise). For equal
//! noise the maximum-likelihood orders minimise the distance of `u + k` to the line `ℝ·f`, i.e.
//! `|P (u + k)|²` with `P = I − f fᵀ/|f|²` the projection orthogonal to `f`.
//!
//! # Closed form plus a bounded search (not a brute force over orders)
//! `{P k : k ∈ ℤⁿ}` is an `(n−1)`-dimensional lattice `Λ` (each point is one consistent order
//! vector, up to adding whole multiples of `f`, which moves `t` by one pattern width). The plan
//! builds an integer basis of `ℤⁿ` that contains `f` (extended Euclid), projects the other
//! `n − 1` vectors, and LLL-reduces them, so that the ML decision is *the nearest lattice point*
//! to `−P u`. Per pixel: the lattice coordinates `c = C u` (one small matrix product), Babai
//! rounding, and the `3^(n−1)` neighbours of the rounded point (9 for three frequencies) are
//! compared — in the reduced basis the nearest point is always among them. This is the same
//! answer as searching all `Σ f_i` order combinations, at a fixed, small cost and with no
//! branches, so it vectorises like the heterodyne chain.
//!
//! The final phase is the **inverse-variance weighted** least-squares fit of all frequencies
//! with their orders: `t̂ = Σ w_i f_i (u_i + k_i) / Σ w_i f_i²`, `w_i ∝ B_i²`; the output is
//! `Φ = 2π f_hi t̂` of the highest frequency, whose variance is the Cramér–Rao bound
//! `σ_Φ² = f_hi² / Σ (f_i² / σ_{φ,i}²)`.
//!
//! # Confidence
//! With `d₁, d₂` the distances of `−P u` to the best and the runner-up lattice point, the
//! log-likelihood ratio of the chosen orders against the best alternative is
//! `Λ = (d₂² − d₁²) / (2 σ_u²)`, and the posterior probability that the choice is wrong is
//! about `e^(−Λ)`. `Λ` (in nats) is the per-pixel confidence; pixels below a threshold (default
//! 12, i.e. wrong with probability below 1e-5) are masked rather than output wrong. The noise
//! scale comes from the data: the residual `d₁²` is `σ_u² χ²(n−1)` with `σ_u ∝ 1/B`, so the
//! median of `d₁² B²` gives `κ² = (sqrt(2/N) σ / 2π)²` (or the caller states σ).
//!
//! Frequencies with a common factor `g` cannot be told apart `g`-fold (error), and the smallest
//! lattice distance says how much noise a set tolerates.

use std::f32::consts::{PI, TAU};

use rayon::prelude::*;

use crate::error::ReconError;
use crate::fastmath::round;
use crate::simd::SimdPath;
use crate::unwrap::{UnwrapRule, unwrap_err};

/// Most frequencies the fused decoder handles (3^(n−1) candidates per pixel).
pub const MAX_FUSED: usize = 6;

/// A planned fused decoder for one frequency set (capture order).
#[derive(Debug, Clone)]
pub struct FusedPlan {
    freqs: Vec<u32>,
    hi: usize,
    /// The lattice's matrices and candidate offsets at the fixed sizes of this set, built once
    /// (building them per block of pixels was most of the decoder's time).
    lattice: Lattices,
    /// Smallest distance between lattice points, cycles.
    min_distance: f64,
    /// `t` is reported in `[−eps, 1 − eps)`, `eps = 0.02 / f_hi` (well below one projector pixel).
    eps: f32,
}

/// Per-pixel outputs of the fused kernel (row-major slices of one image or band).
#[derive(Debug)]
pub struct FusedOut<'a> {
    /// Absolute phase of the highest frequency (fused estimate), rad.
    pub phase: &'a mut [f32],
    /// Fringe order of the highest frequency.
    pub order: &'a mut [f32],
    /// `(d₂² − d₁²)·B²`: squared-distance gap to the runner-up times the smallest weight,
    /// cycles² × grey² (turned into a probability of a wrong order by [`finish_confidence`]).
    pub margin: &'a mut [f32],
    /// Squared residual times the effective modulation², cycles² × grey².
    pub resid: &'a mut [f32],
}

fn gcd(a: i64, b: i64) -> i64 {
    if b == 0 { a.abs() } else { gcd(b, a % b) }
}

impl FusedPlan {
    /// Plans the fused decoder for `freqs` (capture order).
    ///
    /// Errors: fewer than 2 or more than [`MAX_FUSED`] frequencies, repeated frequencies, or a
    /// common factor (the phase would be ambiguous).
    pub fn new(freqs: &[u32]) -> Result<Self, ReconError> {
        let n = freqs.len();
        if !(2..=MAX_FUSED).contains(&n) {
            let method = "fused decoding";
            let rule = UnwrapRule::Count { method, min: 2, max: Some(MAX_FUSED), count: n };
            return Err(unwrap_err(freqs, rule));
        }
        let mut s = freqs.to_vec();
        s.sort_unstable();
        if s.windows(2).any(|w| w[0] == w[1]) || s[0] == 0 {
            return Err(unwrap_err(freqs, UnwrapRule::NotDistinct));
        }
        let f: Vec<i64> = freqs.iter().map(|&x| i64::from(x)).collect();
        let g = f.iter().fold(0, |a, &b| gcd(a, b));
        if g != 1 {
            return Err(unwrap_err(freqs, UnwrapRule::CommonFactor { factor: g }));
        }
        // Unimodular M with first column f (M = U⁻¹ where U f = e₁ by integer row operations).
        let mut v = f.clone();
        let mut m: Vec<Vec<i64>> =
            (0..n).map(|i| (0..n).map(|j| i64::from(i == j)).collect()).collect();
        // Row op `v_i -= q v_j`  ⇒  M ← M (I + q E_ij): column j of M += q · column i.
        loop {
            let nz: Vec<usize> = (0..n).filter(|&i| v[i] != 0).collect();
            if nz.len() <= 1 {
                break;
            }
            let j = *nz.iter().min_by_key(|&&i| v[i].abs()).expect("nonzero");
            for &i in &nz {
                if i != j {
                    let q = v[i] / v[j];
                    v[i] -= q * v[j];
                    for row in m.iter_mut() {
                        row[j] += q * row[i];
                    }
                }
            }
        }
        let p = (0..n).find(|&i| v[i] != 0).expect("gcd 1");
        if p != 0 {
            v.swap(0, p);
            for row in m.iter_mut() {
                row.swap(0, p);
            }
        }
        if v[0] < 0 {
            for row in m.iter_mut() {
                row[0] = -row[0];
            }
        }
        debug_assert!((0..n).all(|i| m[i][0] == f[i]));
        // Projected basis of the other columns, then LLL.
        let f2: f64 = f.iter().map(|&x| (x * x) as f64).sum();
        let project = |g: &[i64]| -> Vec<f64> {
            let dot: f64 = g.iter().zip(&f).map(|(&a, &b)| (a * b) as f64).sum();
            g.iter().zip(&f).map(|(&a, &b)| a as f64 - dot / f2 * b as f64).collect()
        };
        let mut ints: Vec<Vec<i64>> = (1..n).map(|c| (0..n).map(|r| m[r][c]).collect()).collect();
        lll(&mut ints, &project);
        let d = n - 1;
        let bvec: Vec<Vec<f64>> = ints.iter().map(|g| project(g)).collect();
        let gram = nalgebra::DMatrix::from_fn(d, d, |a, b| {
            bvec[a].iter().zip(&bvec[b]).map(|(x, y)| x * y).sum::<f64>()
        });
        let ginv =
            gram.clone().try_inverse().ok_or_else(|| unwrap_err(freqs, UnwrapRule::Degenerate))?;
        // C = −G⁻¹ Bᵀ.
        let mut coord = vec![0f32; d * n];
        for a in 0..d {
            for i in 0..n {
                let s: f64 = (0..d).map(|b| ginv[(a, b)] * bvec[b][i]).sum();
                coord[a * n + i] = (-s) as f32;
            }
        }
        // Shortest nonzero vector among the 3^d − 1 small combinations of the reduced basis.
        let mut min_distance = f64::INFINITY;
        for ci in 1..3usize.pow(d as u32) {
            let delta: Vec<f64> =
                (0..d).map(|k| ((ci / 3usize.pow(k as u32)) % 3) as f64 - 1.0).collect();
            let q: f64 = (0..d)
                .flat_map(|a| (0..d).map(move |b| (a, b)))
                .map(|(a, b)| delta[a] * gram[(a, b)] * delta[b])
                .sum();
            if q > 1e-12 {
                min_distance = min_distance.min(q.sqrt());
            }
        }
        let hi = (0..n).max_by_key(|&i| freqs[i]).expect("n >= 2");
        let gram: Vec<f32> = gram.iter().map(|&x| x as f32).collect();
        let basis: Vec<f32> = ints.iter().flatten().map(|&x| x as f32).collect();
        let fr: Vec<f32> = freqs.iter().map(|&f| f as f32).collect();
        Ok(Self {
            freqs: freqs.to_vec(),
            hi,
            lattice: Lattices::new(&coord, &gram, &basis, &fr),
            min_distance,
            eps: 0.02 / freqs[hi] as f32,
        })
    }

    /// The frequencies, capture order.
    pub fn frequencies(&self) -> &[u32] {
        &self.freqs
    }

    /// Capture index of the highest frequency.
    pub fn highest(&self) -> usize {
        self.hi
    }

    /// Smallest distance between two order hypotheses, in cycles: the set tolerates phase noise
    /// well below half of it (for 73/64/56 it is about 0.1 cycle, twice the heterodyne chain's
    /// margin).
    pub fn min_distance(&self) -> f64 {
        self.min_distance
    }

    /// Unwraps one block of `B` pixels.
    ///
    /// `wrapped[i]` is the wrapped phase of frequency `i` (capture order) in `[0, 2π)`;
    /// `weight_sq[i]` its inverse-variance weight, the squared modulation `B_i²`. Writes the
    /// fused phase, the order of the highest frequency, and the raw
    /// margin and residual (see [`finish_confidence`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn unwrap_block<const B: usize>(
        &self,
        wrapped: &[[f32; B]],
        weight_sq: &[[f32; B]],
        phase: &mut [f32; B],
        order: &mut [f32; B],
        margin: &mut [f32; B],
        resid: &mut [f32; B],
    ) {
        let (w, ws) = (wrapped, weight_sq);
        match &self.lattice {
            Lattices::N2(l) => self.block_nd::<2, 1, 3, B>(l, w, ws, phase, order, margin, resid),
            Lattices::N3(l) => self.block_nd::<3, 2, 9, B>(l, w, ws, phase, order, margin, resid),
            Lattices::N4(l) => self.block_nd::<4, 3, 27, B>(l, w, ws, phase, order, margin, resid),
            Lattices::N5(l) => self.block_nd::<5, 4, 81, B>(l, w, ws, phase, order, margin, resid),
            Lattices::N6(l) => self.block_nd::<6, 5, 243, B>(l, w, ws, phase, order, margin, resid),
        }
    }

    /// [`FusedPlan::unwrap_block`] at fixed sizes: `N` frequencies, `D = N − 1` lattice
    /// dimensions, `K = 3^D` candidate offsets.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_nd<const N: usize, const D: usize, const K: usize, const B: usize>(
        &self,
        lat: &Lattice<N, D, K>,
        wrapped: &[[f32; B]],
        weight_sq: &[[f32; B]],
        phase: &mut [f32; B],
        order: &mut [f32; B],
        margin: &mut [f32; B],
        resid: &mut [f32; B],
    ) {
        let (gb, fr) = (&lat.gb, &lat.fr);
        // Fixed-size views: no bounds checks in the pixel loop, so it vectorises.
        let wrapped: &[[f32; B]; N] = wrapped.try_into().expect("one wrapped map per frequency");
        let weight_sq: &[[f32; B]; N] = weight_sq.try_into().expect("one weight map per frequency");
        let hi = self.hi.min(N - 1);
        let f_hi = fr[hi];
        let gb_hi: [f32; D] = std::array::from_fn(|d| gb[d][hi]);
        let eps = self.eps;
        // Every step below is a loop over the block's pixels `j` with a fixed body, so each
        // vectorises (a per-pixel body holding the whole candidate search did not).
        let (u, a, e0) = babai::<N, D, B>(&lat.cm, wrapped);
        let (g, base) = quadratic::<D, B>(&lat.gm, &e0);
        // Best and runner-up by min/max alone: each candidate's index is stored in the low
        // mantissa bits of its distance, so the float order is kept and the
        // winner's index comes back out of `best` (a relative perturbation below 2^-15,
        // far below the noise). Cheaper than tracking the winner with selects.
        let tag_bits = usize::BITS - (K - 1).leading_zeros();
        let keep = !((1u32 << tag_bits) - 1);
        let (best, second) = if D == 2 {
            nearest_nine::<D, K, B>(&lat.cc, &g, &base, keep)
        } else {
            nearest::<N, D, K, B>(lat, &g, &base, keep)
        };
        let bd = winner_offsets::<D, B>(&best, keep);
        // Orders of every frequency, then the weighted fit.
        for j in 0..B {
            let mut k = [0f32; N];
            let mut k_hi = 0f32;
            for d in 0..D {
                let alpha = a[d][j] + bd[d][j];
                for i in 0..N {
                    k[i] += alpha * gb[d][i];
                }
                // Not `k[hi]`: a run-time index into `k` would keep the loop scalar.
                k_hi += alpha * gb_hi[d];
            }
            let (mut num, mut den, mut wmin) = (0f32, 0f32, f32::INFINITY);
            for i in 0..N {
                let w = weight_sq[i][j];
                num += w * fr[i] * (u[i][j] + k[i]);
                den += w * fr[i] * fr[i];
                wmin = if w < wmin { w } else { wmin };
            }
            let mut t = if den > 0.0 { num / den } else { 0.0 };
            let m = round(t + eps - 0.5);
            t -= m;
            let k_hi = k_hi - m * f_hi;
            let wmin = if wmin > 0.0 { wmin } else { 0.0 };
            // The residual cannot be negative; rounding in the expanded form can make it so.
            let b1 = if best[j] > 0.0 { best[j] } else { 0.0 };
            phase[j] = TAU * f_hi * t;
            order[j] = k_hi;
            margin[j] = (second[j] - best[j]) * wmin;
            resid[j] = b1 * wmin;
        }
    }

    /// Decodes whole images: `wrapped[i]` and modulation `weight[i]` per frequency (capture order), each
    /// `out.*.len()` long. Runs on both cores, AVX2 when the CPU has it.
    ///
    /// # Panics
    /// If the slice counts or lengths disagree.
    pub fn decode(&self, wrapped: &[&[f32]], weight: &[&[f32]], out: FusedOut<'_>) {
        let n = self.freqs.len();
        let len = out.phase.len();
        assert!(wrapped.len() == n && weight.len() == n, "fused: one map per frequency");
        assert!(
            wrapped.iter().chain(weight).all(|s| s.len() == len)
                && out.order.len() == len
                && out.margin.len() == len
                && out.resid.len() == len,
            "fused: buffer sizes differ"
        );
        const CHUNK: usize = 4096;
        out.phase
            .par_chunks_mut(CHUNK)
            .zip(out.order.par_chunks_mut(CHUNK))
            .zip(out.margin.par_chunks_mut(CHUNK))
            .zip(out.resid.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(ci, (((ph, or), mg), rs))| {
                let start = ci * CHUNK;
                run_chunk_on(SimdPath::detect(), self, wrapped, weight, start, ph, or, mg, rs);
            });
    }
}

/// [`FusedPlan`]'s matrices at fixed sizes: `N` frequencies, `D = N − 1` lattice dimensions,
/// `K = 3^D` candidate offsets.
#[derive(Debug, Clone)]
struct Lattice<const N: usize, const D: usize, const K: usize> {
    /// `C`: the lattice coordinates of `−P u`.
    cm: [[f32; N]; D],
    /// The Gram matrix `G` of the reduced basis.
    gm: [[f32; D]; D],
    /// The integer basis vectors `g_d`.
    gb: [[f32; N]; D],
    /// The frequencies, capture order.
    fr: [f32; N],
    /// The candidate offsets `c ∈ {−1, 0, 1}^D`: digit `d` of candidate `ci` is base-3 digit
    /// `d` of `ci`, minus one.
    cands: [[f32; D]; K],
    /// `cᵀG c` of each candidate.
    cc: [f32; K],
}

impl<const N: usize, const D: usize, const K: usize> Lattice<N, D, K> {
    /// The matrices of a plan (`coord` and `basis` row-major `D × N`, `gram` `D × D`) and the
    /// frequencies `fr`, at these sizes.
    fn new(coord: &[f32], gram: &[f32], basis: &[f32], fr: &[f32]) -> Box<Self> {
        let gm: [[f32; D]; D] = std::array::from_fn(|a| std::array::from_fn(|b| gram[a * D + b]));
        let cands: [[f32; D]; K] = std::array::from_fn(|ci| {
            std::array::from_fn(|d| ((ci / 3usize.pow(d as u32)) % 3) as f32 - 1.0)
        });
        let cc: [f32; K] = std::array::from_fn(|ci| {
            let c = &cands[ci];
            (0..D).map(|x| c[x] * (0..D).map(|y| gm[x][y] * c[y]).sum::<f32>()).sum()
        });
        Box::new(Lattice {
            cm: std::array::from_fn(|a| std::array::from_fn(|i| coord[a * N + i])),
            gm,
            gb: std::array::from_fn(|a| std::array::from_fn(|i| basis[a * N + i])),
            fr: std::array::from_fn(|i| fr[i]),
            cands,
            cc,
        })
    }
}

/// A plan's [`Lattice`] at its number of frequencies (2 to [`MAX_FUSED`]).
#[derive(Debug, Clone)]
enum Lattices {
    N2(Box<Lattice<2, 1, 3>>),
    N3(Box<Lattice<3, 2, 9>>),
    N4(Box<Lattice<4, 3, 27>>),
    N5(Box<Lattice<5, 4, 81>>),
    N6(Box<Lattice<6, 5, 243>>),
}

impl Lattices {
    /// See [`Lattice::new`]; the count is `fr.len()`.
    fn new(coord: &[f32], gram: &[f32], basis: &[f32], fr: &[f32]) -> Self {
        let a = (coord, gram, basis, fr);
        match fr.len() {
            2 => Lattices::N2(Lattice::new(a.0, a.1, a.2, a.3)),
            3 => Lattices::N3(Lattice::new(a.0, a.1, a.2, a.3)),
            4 => Lattices::N4(Lattice::new(a.0, a.1, a.2, a.3)),
            5 => Lattices::N5(Lattice::new(a.0, a.1, a.2, a.3)),
            _ => Lattices::N6(Lattice::new(a.0, a.1, a.2, a.3)),
        }
    }
}

/// Babai rounding of one block: the wrapped phases in cycles `u`, the lattice coordinates
/// `c = C u` rounded to `a`, and the offset `e0 = a − c`.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn babai<const N: usize, const D: usize, const B: usize>(
    cm: &[[f32; N]; D],
    wrapped: &[[f32; B]; N],
) -> ([[f32; B]; N], [[f32; B]; D], [[f32; B]; D]) {
    const INV_TAU: f32 = 1.0 / TAU;
    let mut u = [[0f32; B]; N];
    for i in 0..N {
        for j in 0..B {
            u[i][j] = wrapped[i][j] * INV_TAU;
        }
    }
    let mut a = [[0f32; B]; D];
    let mut e0 = [[0f32; B]; D];
    for d in 0..D {
        for j in 0..B {
            let mut c = 0f32;
            for i in 0..N {
                c += cm[d][i] * u[i][j];
            }
            a[d][j] = round(c);
            e0[d][j] = a[d][j] - c;
        }
    }
    (u, a, e0)
}

/// The parts of the distance `q(e0 + c) = e0ᵀG e0 + 2 cᵀ(G e0) + cᵀG c` that do not depend
/// on the candidate `c`: `(2 G e0, e0ᵀG e0)`, one product `G e0` per pixel, so each candidate
/// then costs two multiply-adds.
#[inline(always)]
fn quadratic<const D: usize, const B: usize>(
    gm: &[[f32; D]; D],
    e0: &[[f32; B]; D],
) -> ([[f32; B]; D], [f32; B]) {
    let mut g = [[0f32; B]; D];
    let mut base = [0f32; B];
    for x in 0..D {
        for j in 0..B {
            let mut r = 0f32;
            for y in 0..D {
                r += gm[x][y] * e0[y][j];
            }
            g[x][j] = r + r;
            base[j] += e0[x][j] * r;
        }
    }
    (g, base)
}

/// The best and runner-up tagged distances for three frequencies (the paper's case, `D = 2`):
/// the nine candidates `c ∈ {−1,0,1}²` unrolled, so `c·g` is sums, not products (the same
/// values as [`nearest`]). Tagged with the two offsets in two bits each.
#[inline(always)]
fn nearest_nine<const D: usize, const K: usize, const B: usize>(
    cc: &[f32; K],
    g: &[[f32; B]; D],
    base: &[f32; B],
    keep: u32,
) -> ([f32; B], [f32; B]) {
    let mut best = [f32::INFINITY; B];
    let mut second = [f32::INFINITY; B];
    let cc9: &[f32; 9] = cc[..].try_into().expect("nine candidates for D = 2");
    for j in 0..B {
        let (q0, q1) = (g[0][j], g[D - 1][j]);
        let rows = [base[j] - q1, base[j], base[j] + q1];
        let cols = [-q0, 0.0, q0];
        let (mut bst, mut snd) = (f32::INFINITY, f32::INFINITY);
        for (c1, &r) in rows.iter().enumerate() {
            for (c0, &c) in cols.iter().enumerate() {
                let ci = 3 * c1 + c0;
                let q = (r + c) + cc9[ci];
                // Tagged with the two offsets in two bits each (decoded by masks).
                let tag = (c1 << 2 | c0) as u32;
                let q = f32::from_bits((q.to_bits() & keep) | tag);
                let hi_q = if q > bst { q } else { bst };
                snd = if hi_q < snd { hi_q } else { snd };
                bst = if q < bst { q } else { bst };
            }
        }
        best[j] = bst;
        second[j] = snd;
    }
    (best, second)
}

/// The best and runner-up distances over every candidate, each tagged with its index.
#[inline(always)]
fn nearest<const N: usize, const D: usize, const K: usize, const B: usize>(
    lat: &Lattice<N, D, K>,
    g: &[[f32; B]; D],
    base: &[f32; B],
    keep: u32,
) -> ([f32; B], [f32; B]) {
    let mut best = [f32::INFINITY; B];
    let mut second = [f32::INFINITY; B];
    for (ci, (cand, &ccv)) in lat.cands.iter().zip(&lat.cc).enumerate() {
        let tag = ci as u32;
        for j in 0..B {
            let mut q = base[j] + ccv;
            for d in 0..D {
                q += cand[d] * g[d][j];
            }
            // (Float compares: a tiny negative q from rounding stays in order.)
            let q = f32::from_bits((q.to_bits() & keep) | tag);
            let hi_q = if q > best[j] { q } else { best[j] };
            second[j] = if hi_q < second[j] { hi_q } else { second[j] };
            best[j] = if q < best[j] { q } else { best[j] };
        }
    }
    (best, second)
}

/// The winner's offsets from the tag in `best`: base-3 digits of its index, minus one (for
/// `D = 2` two 2-bit fields).
#[inline(always)]
fn winner_offsets<const D: usize, const B: usize>(best: &[f32; B], keep: u32) -> [[f32; B]; D] {
    let mut bd = [[0f32; B]; D];
    if D == 2 {
        for j in 0..B {
            let t = best[j].to_bits() & !keep;
            bd[0][j] = (t & 3) as f32 - 1.0;
            bd[D - 1][j] = (t >> 2) as f32 - 1.0;
        }
    } else {
        for j in 0..B {
            let mut idx = (best[j].to_bits() & !keep) as f32;
            for d in 0..D {
                // floor(idx / 3) for a small non-negative integer idx.
                let q3 = round((idx - 1.0) * (1.0 / 3.0));
                bd[d][j] = idx - 3.0 * q3 - 1.0;
                idx = q3;
            }
        }
    }
    bd
}

crate::simd::simd_fn! {
    /// [`chunk_generic`] on the best SIMD path of this CPU.
    fn run_chunk_on = chunk_generic(
        plan: &FusedPlan,
        wrapped: &[&[f32]],
        weight: &[&[f32]],
        start: usize,
        ph: &mut [f32],
        or: &mut [f32],
        mg: &mut [f32],
        rs: &mut [f32],
    )
}

/// The per-chunk loop of [`FusedPlan::decode`] (compiled per SIMD path by [`run_chunk_on`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn chunk_generic(
    plan: &FusedPlan,
    wrapped: &[&[f32]],
    weight: &[&[f32]],
    start: usize,
    ph: &mut [f32],
    or: &mut [f32],
    mg: &mut [f32],
    rs: &mut [f32],
) {
    const B: usize = 32;
    let n = plan.freqs.len();
    let len = ph.len();
    let mut x = 0;
    let mut wr = [[0f32; B]; MAX_FUSED];
    let mut wt = [[0f32; B]; MAX_FUSED];
    while x < len {
        let m = B.min(len - x);
        for i in 0..n {
            wr[i][..m].copy_from_slice(&wrapped[i][start + x..start + x + m]);
            for (d, &b) in wt[i][..m].iter_mut().zip(&weight[i][start + x..start + x + m]) {
                *d = b * b;
            }
        }
        let (mut p, mut o, mut g, mut r) = ([0f32; B], [0f32; B], [0f32; B], [0f32; B]);
        plan.unwrap_block::<B>(&wr[..n], &wt[..n], &mut p, &mut o, &mut g, &mut r);
        ph[x..x + m].copy_from_slice(&p[..m]);
        or[x..x + m].copy_from_slice(&o[..m]);
        mg[x..x + m].copy_from_slice(&g[..m]);
        rs[x..x + m].copy_from_slice(&r[..m]);
        x += m;
    }
}

/// The default of [`ConfidenceTest::max_wrong_rate`]: at most one wrong fringe order in
/// 10 000 measured pixels is expected among the pixels kept.
pub const DEFAULT_MAX_WRONG_RATE: f64 = 1e-4;

/// Summary of the confidence pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceSummary {
    /// Phase-noise scale `sqrt(2/N)·σ/2π` (cycles × grey levels) used.
    pub kappa: f32,
    /// The camera noise σ (grey levels) this corresponds to.
    pub sigma: f32,
    /// Valid pixels before the confidence test.
    pub valid: usize,
    /// Pixels masked because their probability of a wrong order was too high.
    pub flagged: usize,
    /// Log-likelihood ratio per unit of raw margin, `1 / 2κ²`.
    pub llr_per_margin: f32,
    /// The smallest confidence `Λ` (nats) kept: the rate threshold, or the caller's
    /// [`ConfidenceTest::min_llr`] when that is higher (−∞: nothing was flagged).
    pub min_llr: f32,
    /// Expected share of the valid pixels with a wrong order and no test (the sum of their
    /// probabilities of a wrong order over their count).
    pub expected_wrong: f64,
    /// Expected share of the valid pixels that are wrong and kept: at most the rate asked for
    /// (an upper bound when [`ConfidenceTest::min_llr`] masks more).
    pub expected_wrong_kept: f64,
}

impl ConfidenceSummary {
    /// The largest probability of a wrong order kept (1 when the test masked nothing).
    pub fn max_kept_probability(&self) -> f32 {
        if self.min_llr == f32::NEG_INFINITY { 1.0 } else { wrong_order_probability(self.min_llr) }
    }

    /// Share of the valid pixels masked by the test.
    pub fn flagged_share(&self) -> f64 {
        self.flagged as f64 / self.valid.max(1) as f64
    }
}

/// The probability that the chosen orders are wrong given their confidence `Λ` (nats):
/// `e^−Λ / (1 + e^−Λ)`, the runner-up's posterior share when the two hypotheses are equally
/// likely a priori (more distant alternatives add terms below `e^−4Λ`). NaN stays NaN.
#[inline(always)]
pub fn wrong_order_probability(llr: f32) -> f32 {
    let e = crate::fastmath::exp_neg(llr);
    e / (1.0 + e)
}

/// Median of `χ²` with `k` degrees of freedom (Wilson–Hilferty).
fn chi2_median(k: usize) -> f32 {
    let k = k as f32;
    k * (1.0 - 2.0 / (9.0 * k)).powi(3)
}

/// The confidence test of the fused decoder: the camera noise (known, or estimated from the
/// residuals) and the wrong-order rate the kept pixels may have.
///
/// Each valid pixel's probability of a wrong order `p` follows from its confidence `Λ`
/// ([`wrong_order_probability`]). The test keeps the pixels of smallest `p` for as long as
/// the sum of their `p` (the expected number of wrong orders among them) stays within
/// `max_wrong_rate` × the valid pixels, and masks the rest: a threshold on `Λ` chosen from
/// the image, so a clean image loses nothing and a noisy one loses only its doubtful pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceTest {
    /// Camera noise σ in grey levels if known; `None` estimates it from the median residual.
    pub sigma: Option<f32>,
    /// Largest expected share of the valid pixels with a wrong order that may be kept
    /// (`0 < rate < 1`; [`DEFAULT_MAX_WRONG_RATE`]).
    pub max_wrong_rate: f64,
    /// Pixels whose confidence `Λ` (nats) is below this are masked as well
    /// (`f32::NEG_INFINITY`: no such floor).
    pub min_llr: f32,
}

impl Default for ConfidenceTest {
    fn default() -> Self {
        Self { sigma: None, max_wrong_rate: DEFAULT_MAX_WRONG_RATE, min_llr: f32::NEG_INFINITY }
    }
}

impl ConfidenceTest {
    /// No test: every valid pixel is kept (the confidence map is still computed).
    pub fn keep_all(sigma: Option<f32>) -> Self {
        Self { sigma, max_wrong_rate: 1.0, min_llr: f32::NEG_INFINITY }
    }

    /// `sqrt(2/N)/2π`: phase noise in cycles per grey level of camera noise, times `B`.
    pub(crate) fn phase_factor(steps: usize) -> f32 {
        (2.0 / steps as f32).sqrt() / TAU
    }

    /// The phase-noise scale `κ` (see [`ConfidenceSummary::kappa`]): from `sigma` when known,
    /// else from the median of `resid` (valid pixels' raw residuals, reordered in place;
    /// `n_freq − 1` degrees of freedom). Never zero or NaN: with nothing to estimate from it
    /// is tiny, so every pixel fails the test rather than passing it.
    pub(crate) fn kappa(&self, resid: &mut [f32], n_freq: usize, steps: usize) -> f32 {
        let kappa = match self.sigma {
            Some(s) => s * Self::phase_factor(steps),
            None if resid.is_empty() => f32::NAN,
            None => {
                let mid = resid.len() / 2;
                let med = *resid.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
                (med / chi2_median(n_freq - 1)).sqrt()
            }
        };
        if kappa.is_finite() && kappa > 0.0 { kappa } else { 1e-6 }
    }

    /// The summary of a test run with `kappa` that found `valid` pixels and masked `flagged`
    /// (the shares and threshold left for the caller to fill).
    pub(crate) fn summary(
        kappa: f32,
        steps: usize,
        valid: usize,
        flagged: usize,
    ) -> ConfidenceSummary {
        ConfidenceSummary {
            kappa,
            sigma: kappa / Self::phase_factor(steps),
            valid,
            flagged,
            llr_per_margin: 1.0 / (2.0 * kappa * kappa),
            min_llr: f32::NEG_INFINITY,
            expected_wrong: 0.0,
            expected_wrong_kept: 0.0,
        }
    }
}

/// Bins of [`WrongOrderHistogram`] per nat of `Λ`.
const BINS_PER_NAT: f32 = 8.0;
/// `Λ` at and above which pixels are not binned: their probability of a wrong order is below
/// `e^−40` ≈ 4e-18, so even all of them together never reach a rate worth a threshold.
pub(crate) const LLR_BINNED: f32 = 40.0;
const BINS: usize = (LLR_BINNED * BINS_PER_NAT) as usize;

/// Valid pixels by confidence `Λ` (bins of 1/8 nat below [`LLR_BINNED`]): their count and the
/// sum of their probabilities of a wrong order, from which the rate threshold follows.
#[derive(Debug, Clone)]
pub(crate) struct WrongOrderHistogram {
    count: Vec<u32>,
    psum: Vec<f64>,
    /// Valid pixels with `Λ ≥ LLR_BINNED` (or a NaN `Λ`, which is never kept).
    above: u64,
    nan: u64,
}

impl Default for WrongOrderHistogram {
    fn default() -> Self {
        Self { count: vec![0; BINS], psum: vec![0.0; BINS], above: 0, nan: 0 }
    }
}

impl WrongOrderHistogram {
    /// Adds one valid pixel of confidence `llr` and wrong-order probability `p`.
    #[inline]
    pub(crate) fn add(&mut self, llr: f32, p: f32) {
        if llr.is_nan() {
            self.nan += 1;
        } else if llr < LLR_BINNED {
            // Λ ≥ 0 (the runner-up is never nearer), so the bin is in range.
            let b = ((llr.max(0.0) * BINS_PER_NAT) as usize).min(BINS - 1);
            self.count[b] += 1;
            self.psum[b] += f64::from(p);
        } else {
            self.above += 1;
        }
    }

    /// Adds pixels with `Λ ≥ LLR_BINNED` without binning them.
    pub(crate) fn add_above(&mut self, n: u64) {
        self.above += n;
    }

    /// Both histograms' pixels.
    pub(crate) fn merge(mut self, o: &Self) -> Self {
        for b in 0..BINS {
            self.count[b] += o.count[b];
            self.psum[b] += o.psum[b];
        }
        self.above += o.above;
        self.nan += o.nan;
        self
    }

    /// The smallest `Λ` to keep for an expected wrong-order share of at most `rate` of the
    /// `valid` pixels: `(threshold, expected wrong share with no test, kept)`. The threshold is
    /// a bin edge (−∞ when every pixel fits, NaN pixels aside).
    pub(crate) fn threshold(&self, rate: f64, valid: usize) -> (f32, f64, f64) {
        let n = valid.max(1) as f64;
        let budget = rate * n;
        // Upper bound of what the unbinned pixels contribute.
        let above = self.above as f64 * f64::from(wrong_order_probability(LLR_BINNED));
        let total = above + self.psum.iter().sum::<f64>();
        if total <= budget {
            return (f32::NEG_INFINITY, total / n, total / n);
        }
        let mut kept = above;
        for b in (0..BINS).rev() {
            if kept + self.psum[b] > budget {
                return ((b + 1) as f32 / BINS_PER_NAT, total / n, kept / n);
            }
            kept += self.psum[b];
        }
        (0.0, total / n, kept / n)
    }
}

/// How much a neighbourhood that agrees with a pixel's phase lowers its odds of a wrong order
/// (and one that disagrees raises them): the probability that the agreeing neighbours share
/// the same wrong order, or that a right order disagrees with a neighbourhood that agrees
/// with itself (a step of the surface). A stated, conservative figure: noise-driven wrong
/// orders of independent pixels coincide far more rarely.
pub const NEIGHBOUR_ODDS: f32 = 1e-3;
/// Only pixels at least this likely wrong are looked at again (the rest cannot matter).
const REFINE_ABOVE: f32 = 1e-9;
/// Neighbours used as evidence must be at most this likely wrong themselves.
const NEIGHBOUR_MAX_P: f32 = 0.02;
/// Pairs of opposite neighbours (offsets of one side), at distances 1 and 2.
const PAIRS: [(isize, isize); 8] =
    [(1, 0), (0, 1), (1, 1), (1, -1), (2, 0), (0, 2), (2, 2), (2, -2)];

/// Sharpens each doubtful pixel's probability of a wrong order `prob` with its neighbours.
///
/// A wrong order moves a pixel's phase by at least π from the truth, while the surface's
/// phase is smooth: the midpoint of two opposite confident neighbours predicts it to within
/// the noise. For every pixel of `prob > 1e-9` with at least three such pair predictions (of
/// eight, at distances 1 and 2) that agree with each other within π/4, the median deviation
/// from them is evidence: below π/2 the odds of a wrong order are multiplied by
/// [`NEIGHBOUR_ODDS`], above it divided by it (Bayes' rule with those two likelihoods).
/// Pixels whose neighbours are too few, doubtful or disagree (an edge) keep their own
/// probability. `phase` is the absolute phase (NaN where not measured), `width` its row
/// length; `prob` is rewritten in place.
pub fn refine_with_neighbours(prob: &mut [f32], phase: &[f32], width: usize) {
    if width == 0 {
        return;
    }
    // The few changed pixels are collected first, so the map is not copied to read the
    // neighbours' own probabilities.
    let own: &[f32] = prob;
    let changes: Vec<(usize, f32)> = own
        .par_chunks(width)
        .enumerate()
        .flat_map_iter(|(y, row)| {
            // The cheap test first: nearly every pixel is far from doubtful.
            row.iter().enumerate().filter(|&(_, &p)| p > REFINE_ABOVE).filter_map(move |(x, &p)| {
                refined(own, phase, width, x, y, p).map(|q| (y * width + x, q))
            })
        })
        .collect();
    for (i, q) in changes {
        prob[i] = q;
    }
}

/// The neighbour-sharpened probability of pixel `(x, y)` of probability `p` (see
/// [`refine_with_neighbours`]), `None` where it keeps its own.
fn refined(own: &[f32], phase: &[f32], width: usize, x: usize, y: usize, p: f32) -> Option<f32> {
    let h = phase.len() / width;
    let i = y * width + x;
    if !(p > REFINE_ABOVE) || !phase[i].is_finite() {
        return None;
    }
    let (xi, yi, w) = (x as isize, y as isize, width as isize);
    let at = |dx: isize, dy: isize| {
        let (xa, ya) = (xi + dx, yi + dy);
        let inside = xa >= 0 && xa < w && ya >= 0 && (ya as usize) < h;
        let j = (ya * w + xa) as usize;
        (inside && phase[j].is_finite() && own[j] <= NEIGHBOUR_MAX_P).then(|| phase[j])
    };
    let mut d = [0f32; PAIRS.len()];
    let mut m = 0;
    for &(dx, dy) in &PAIRS {
        if let (Some(a), Some(b)) = (at(-dx, -dy), at(dx, dy)) {
            d[m] = phase[i] - 0.5 * (a + b);
            m += 1;
        }
    }
    if m < 3 {
        return None;
    }
    let d = &mut d[..m];
    d.sort_by(f32::total_cmp);
    let med = d[m / 2];
    let agree = d.iter().filter(|&&v| (v - med).abs() <= PI / 4.0).count();
    if agree < 3 || 2 * agree < m {
        return None;
    }
    let odds = p / (1.0 - p);
    let odds = if med.abs() < PI / 2.0 { odds * NEIGHBOUR_ODDS } else { odds / NEIGHBOUR_ODDS };
    Some(if odds.is_finite() { odds / (1.0 + odds) } else { 1.0 })
}

/// The histogram of the valid pixels (`is_valid`) by their probability of a wrong order.
pub(crate) fn histogram_of<V: Sync>(
    prob: &[f32],
    valid: &[V],
    is_valid: impl Fn(&V) -> bool + Sync,
) -> WrongOrderHistogram {
    const CHUNK: usize = 1 << 14;
    prob.par_chunks(CHUNK)
        .zip(valid.par_chunks(CHUNK))
        .map(|(p, v)| {
            let mut hist = WrongOrderHistogram::default();
            for (&p, v) in p.iter().zip(v) {
                if !is_valid(v) {
                    continue;
                }
                // Most pixels are far from doubtful: below 1e-18, `Λ = ln((1 − p)/p)` > 41.4
                // is above the binned range whatever its rounding, so no logarithm is needed.
                if p < 1e-18 {
                    hist.add_above(1);
                } else {
                    hist.add(((1.0 - p) / p).ln(), p);
                }
            }
            hist
        })
        .reduce(WrongOrderHistogram::default, |a, b| a.merge(&b))
}

/// Applies the confidence test to whole maps: turns the raw `margin`s into probabilities of a
/// wrong order in place (the confidence map) and clears `valid` where the test masks the
/// pixel. (The streaming decode applies the same test in its pass:
/// [`crate::decode::DecodePlan::decode_fused`].)
///
/// `test.sigma`: the camera noise in grey levels if known; otherwise it is estimated from the
/// median residual of the valid pixels (`n_freq − 1` degrees of freedom). `steps` is N of the
/// N-step. `phase` (the absolute phase, NaN where not measured; rows of `width`) sharpens
/// the probabilities of doubtful pixels with their neighbours ([`refine_with_neighbours`]).
#[allow(clippy::too_many_arguments)]
pub fn finish_confidence(
    margin: &mut [f32],
    resid: &[f32],
    phase: &[f32],
    width: usize,
    valid: &mut [bool],
    n_freq: usize,
    steps: usize,
    test: ConfidenceTest,
) -> ConfidenceSummary {
    // Median over a regular subsample of at most ~2^15 pixels (relative standard error about
    // 1%).
    let mut sample: Vec<f32> = match test.sigma {
        Some(_) => Vec::new(),
        None => {
            let stride = (resid.len() >> 15).max(1) | 1;
            (0..resid.len())
                .step_by(stride)
                .filter(|&p| valid[p] && resid[p].is_finite())
                .map(|p| resid[p])
                .collect()
        }
    };
    let kappa = test.kappa(&mut sample, n_freq, steps);
    let k = 1.0 / (2.0 * kappa * kappa);
    const CHUNK: usize = 1 << 14;
    margin.par_chunks_mut(CHUNK).for_each(|m| {
        for m in m {
            *m = wrong_order_probability(*m * k);
        }
    });
    refine_with_neighbours(margin, phase, width);
    let hist = histogram_of(margin, valid, |v: &bool| *v);
    let nvalid = valid.iter().filter(|&&v| v).count();
    let (rate_llr, wrong, kept) = hist.threshold(test.max_wrong_rate, nvalid);
    let min_llr = rate_llr.max(test.min_llr);
    let p_min = wrong_order_probability(min_llr);
    let flagged = flag_doubtful(margin, valid, p_min, |v: &bool| *v, |v: &mut bool| *v = false);
    let mut s = ConfidenceTest::summary(kappa, steps, nvalid, flagged);
    s.min_llr = min_llr;
    s.expected_wrong = wrong;
    s.expected_wrong_kept = kept;
    s
}

/// Masks (with `clear`) every pixel `is_valid` and with a probability of a wrong order above
/// `p_max` (or NaN); returns how many it masked. Runs on every core.
pub(crate) fn flag_doubtful<V: Send>(
    prob: &[f32],
    valid: &mut [V],
    p_max: f32,
    is_valid: impl Fn(&V) -> bool + Sync,
    clear: impl Fn(&mut V) + Sync,
) -> usize {
    const CHUNK: usize = 1 << 14;
    prob.par_chunks(CHUNK)
        .zip(valid.par_chunks_mut(CHUNK))
        .map(|(p, v)| {
            let mut n = 0;
            for (&p, v) in p.iter().zip(v) {
                // `!(p <= p_max)`: NaN fails too.
                if is_valid(v) && !(p <= p_max) {
                    clear(v);
                    n += 1;
                }
            }
            n
        })
        .sum()
}

/// LLL reduction (δ = 0.99) of integer vectors under the metric of their projections.
fn lll(ints: &mut [Vec<i64>], project: &dyn Fn(&[i64]) -> Vec<f64>) {
    let d = ints.len();
    if d < 2 {
        return;
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut k = 1;
    let mut guard = 0;
    while k < d && guard < 10_000 {
        guard += 1;
        // Gram–Schmidt of the projected vectors.
        let b: Vec<Vec<f64>> = ints.iter().map(|g| project(g)).collect();
        let mut bs: Vec<Vec<f64>> = Vec::with_capacity(d);
        let mut mu = vec![vec![0f64; d]; d];
        for i in 0..d {
            let mut v = b[i].clone();
            for j in 0..i {
                mu[i][j] = dot(&b[i], &bs[j]) / dot(&bs[j], &bs[j]).max(1e-300);
                for (x, y) in v.iter_mut().zip(&bs[j]) {
                    *x -= mu[i][j] * y;
                }
            }
            bs.push(v);
        }
        // Size-reduce b_k.
        let mut changed = false;
        for j in (0..k).rev() {
            let q = mu[k][j].round() as i64;
            if q != 0 {
                let (lo, hi) = ints.split_at_mut(k);
                for (x, y) in hi[0].iter_mut().zip(&lo[j]) {
                    *x -= q * y;
                }
                changed = true;
            }
        }
        if changed {
            continue;
        }
        let lhs = dot(&bs[k], &bs[k]);
        let rhs = (0.99 - mu[k][k - 1].powi(2)) * dot(&bs[k - 1], &bs[k - 1]);
        if lhs >= rhs {
            k += 1;
        } else {
            ints.swap(k, k - 1);
            k = (k - 1).max(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over every t segment: the order vector minimising |P(u+k)|².
    fn brute(freqs: &[u32], u: &[f64]) -> i64 {
        let f: Vec<f64> = freqs.iter().map(|&x| f64::from(x)).collect();
        let f2: f64 = f.iter().map(|x| x * x).sum();
        let hi = (0..f.len()).max_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap();
        let mut best = (f64::INFINITY, 0i64);
        let n = f.len();
        for kh in 0..(f[hi] as i64) {
            // Every order vector within ±2 of the rounding from this order of the highest
            // frequency (3 frequencies: 25 combinations per kh).
            let t0 = (u[hi] + kh as f64) / f[hi];
            let base: Vec<f64> = (0..n).map(|i| (f[i] * t0 - u[i]).round()).collect();
            let others: Vec<usize> = (0..n).filter(|&i| i != hi).collect();
            for combo in 0..5usize.pow(others.len() as u32) {
                let mut k = base.clone();
                k[hi] = kh as f64;
                for (j, &i) in others.iter().enumerate() {
                    k[i] += ((combo / 5usize.pow(j as u32)) % 5) as f64 - 2.0;
                }
                let v: Vec<f64> = (0..n).map(|i| u[i] + k[i]).collect();
                let t = v.iter().zip(&f).map(|(a, b)| a * b).sum::<f64>() / f2;
                let c: f64 = v.iter().zip(&f).map(|(a, b)| (a - b * t).powi(2)).sum();
                if c < best.0 - 1e-12 {
                    best = (c, kh);
                }
            }
        }
        best.1
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    fn normal(seed: &mut u64) -> f64 {
        let (a, b) = (lcg(seed).max(1e-300), lcg(seed));
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    fn run(
        plan: &FusedPlan,
        freqs: &[u32],
        ts: &[f64],
        noise: f64,
        seed: &mut u64,
    ) -> Vec<(f32, f32, f32, f32)> {
        let n = freqs.len();
        let len = ts.len();
        let mut wr = vec![vec![0f32; len]; n];
        for (p, &t) in ts.iter().enumerate() {
            for i in 0..n {
                let ph = std::f64::consts::TAU * f64::from(freqs[i]) * t + noise * normal(seed);
                wr[i][p] = ph.rem_euclid(std::f64::consts::TAU) as f32;
                if wr[i][p] >= TAU {
                    wr[i][p] = 0.0;
                }
            }
        }
        let wt = vec![vec![1f32; len]; n];
        let (mut ph, mut or, mut mg, mut rs) =
            (vec![0f32; len], vec![0f32; len], vec![0f32; len], vec![0f32; len]);
        let wrs: Vec<&[f32]> = wr.iter().map(|v| v.as_slice()).collect();
        let wts: Vec<&[f32]> = wt.iter().map(|v| v.as_slice()).collect();
        plan.decode(
            &wrs,
            &wts,
            FusedOut { phase: &mut ph, order: &mut or, margin: &mut mg, resid: &mut rs },
        );
        (0..len).map(|p| (ph[p], or[p], mg[p], rs[p])).collect()
    }

    #[test]
    fn noise_free_decode_is_exact_for_several_sets() {
        for freqs in [
            vec![73u32, 64, 56],
            vec![64, 56, 73],
            vec![16, 15],
            vec![64, 16, 4, 1],
            vec![9, 11, 13],
            vec![100, 99, 90, 81, 70],
        ] {
            let plan = FusedPlan::new(&freqs).unwrap();
            let ts: Vec<f64> = (0..3000).map(|i| (i as f64 + 0.5) / 3000.0 * 0.998).collect();
            let mut seed = 1;
            let out = run(&plan, &freqs, &ts, 0.0, &mut seed);
            let fh = f64::from(*freqs.iter().max().unwrap());
            for (p, &t) in ts.iter().enumerate() {
                let want = std::f64::consts::TAU * fh * t;
                assert!(
                    (f64::from(out[p].0) - want).abs() < 2e-3,
                    "{freqs:?} t={t}: {} vs {want}",
                    out[p].0
                );
            }
        }
    }

    #[test]
    fn matches_brute_force_ml_under_noise() {
        let freqs = [73u32, 64, 56];
        let plan = FusedPlan::new(&freqs).unwrap();
        let mut seed = 42;
        let ts: Vec<f64> = (0..4000).map(|_| 0.01 + 0.98 * lcg(&mut seed)).collect();
        // Heavy noise so that many decisions are hard.
        let mut s2 = 7;
        let noise = 0.25;
        let out = run(&plan, &freqs, &ts, noise, &mut s2);
        // Recreate the same wrapped phases for the brute force.
        let mut s3 = 7;
        let mut disagree = 0;
        for (p, &t) in ts.iter().enumerate() {
            let u: Vec<f64> = freqs
                .iter()
                .map(|&f| {
                    let ph = std::f64::consts::TAU * f64::from(f) * t + noise * normal(&mut s3);
                    ph.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU
                })
                .collect();
            if brute(&freqs, &u) != out[p].1 as i64 {
                if disagree < 3 {
                    eprintln!(
                        "t {t} u {u:?} brute {} kernel {} margin {}",
                        brute(&freqs, &u),
                        out[p].1,
                        out[p].2
                    );
                }
                disagree += 1;
            }
        }
        assert!(disagree <= 4, "{disagree} of {} disagree with the brute force", ts.len());
    }

    #[test]
    fn ambiguous_and_bad_sets_are_errors() {
        let e = FusedPlan::new(&[64, 56, 48]).unwrap_err().to_string();
        assert!(e.contains("factor 8"), "{e}");
        assert!(FusedPlan::new(&[64]).is_err());
        assert!(FusedPlan::new(&[64, 64]).is_err());
        let p = FusedPlan::new(&[73, 64, 56]).unwrap();
        assert!(p.min_distance() > 0.08 && p.min_distance() < 0.2, "{}", p.min_distance());
    }

    #[test]
    fn confidence_flags_every_wrong_pixel() {
        let freqs = [73u32, 64, 56];
        let plan = FusedPlan::new(&freqs).unwrap();
        let mut seed = 3;
        let ts: Vec<f64> = (0..60000).map(|_| 0.01 + 0.98 * lcg(&mut seed)).collect();
        let noise = 0.08; // rad per frequency: some decisions go wrong
        let out = run(&plan, &freqs, &ts, noise, &mut seed);
        let mut margin: Vec<f32> = out.iter().map(|o| o.2).collect();
        let resid: Vec<f32> = out.iter().map(|o| o.3).collect();
        let mut valid = vec![true; ts.len()];
        let test = ConfidenceTest { min_llr: 12.0, ..ConfidenceTest::default() };
        // One row of unrelated pixels: no neighbourhood agrees, so none is sharpened.
        let phase: Vec<f32> = out.iter().map(|o| o.0).collect();
        let s = finish_confidence(&mut margin, &resid, &phase, ts.len(), &mut valid, 3, 4, test);
        // The mask is exactly the probability map's threshold.
        let p_max = s.max_kept_probability();
        assert!(s.min_llr >= 12.0);
        assert!(margin.iter().zip(&valid).all(|(&p, &v)| v == (p <= p_max)));
        // Estimated kappa ≈ noise / 2π (weights are 1, so B_eff = 1).
        let want = (noise / std::f64::consts::TAU) as f32;
        assert!((s.kappa - want).abs() < 0.1 * want, "kappa {} vs {want}", s.kappa);
        let mut wrong = 0;
        let mut wrong_unflagged = 0;
        for (p, &t) in ts.iter().enumerate() {
            let truth = std::f64::consts::TAU * 73.0 * t;
            if (f64::from(out[p].0) - truth).abs() > std::f64::consts::PI {
                wrong += 1;
                if valid[p] {
                    wrong_unflagged += 1;
                }
            }
        }
        eprintln!("wrong {wrong} flagged {} of {}", s.flagged, ts.len());
        assert!(wrong > 5, "test needs some errors ({wrong})");
        assert_eq!(wrong_unflagged, 0, "{wrong} wrong, flagged {}", s.flagged);
        assert!(s.flagged < ts.len() / 10);
    }
}
