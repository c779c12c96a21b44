//! Spatial phase unwrapping of one wrapped-phase map (for FTP, or any single frequency).
//!
//! * [`PoissonDct`] / [`least_squares`]: unweighted least squares (Ghiglia & Romero 1994). The
//!   unwrapped `φ` minimising `Σ (φ_{j+1} − φ_j − W(ψ_{j+1} − ψ_j))²` over all horizontal and
//!   vertical neighbour pairs solves the Poisson equation `∇²φ = ρ` with Neumann boundaries,
//!   `ρ` the divergence of the wrapped gradients; the DCT-II diagonalises it: divide by
//!   `2cos(πk/W) + 2cos(πl/H) − 4` and transform back ([`crate::dct`], on real FFTs).
//! * [`weighted_least_squares`]: the same cost with per-edge weights `min(w_a, w_b)` (weights
//!   from the modulation, 0 on masked pixels), by preconditioned conjugate gradients with the
//!   unweighted DCT solver as preconditioner. A masked hole simply has zero weight.
//! * [`quality_guided`]: reliability-sorting unwrapping (Herráez et al. 2002): each pixel's
//!   reliability is the inverse of its wrapped second differences (horizontal, vertical, both
//!   diagonals); edges are unwrapped in decreasing `R_a + R_b` order, merging groups with a
//!   union-find that stores each pixel's fringe order relative to its root. Masked pixels take
//!   no part.
//!
//! Least squares gives a smooth `φ` that is not exactly `ψ + 2πk`; with `congruent = true` (the
//! usual practice) each pixel takes the order `k = round((φ − ψ)/2π)` so the output is the
//! wrapped phase plus an integer number of turns, as from every other unwrapper. Spatial
//! unwrapping fixes the phase only up to one constant `2πk` per connected region.

use std::f32::consts::PI;

use rayon::prelude::*;

use crate::dct::Poisson2d;

const TWO_PI: f32 = 2.0 * PI;

/// `d − 2π round(d / 2π)`: the wrapped difference in `[−π, π]`.
#[inline(always)]
pub fn wrapped_diff(d: f32) -> f32 {
    d - TWO_PI * (d / TWO_PI).round()
}

/// Errors of the spatial unwrappers.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UnwrapError {
    /// An input does not hold one value per pixel of the image.
    #[error("unwrap: {what} has {len} values, not the {width}x{height} image's {}", width * height)]
    Shape {
        /// `phase`, `mask`, `weights` or `quality`.
        what: &'static str,
        /// Values it holds.
        len: usize,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// A solver planned for one size was given an image of another.
    #[error("unwrap: the solver is planned for {planned:?} but the image is {width}x{height}")]
    SolverSize {
        /// The solver's width and height.
        planned: [usize; 2],
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// The mask leaves nothing to unwrap.
    #[error("unwrap: the mask has no valid pixels ({width}x{height} image)")]
    EmptyMask {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
}

/// A planned DCT Poisson solver for `width × height` images ([`crate::dct::Poisson2d`]: the
/// DCT-II on real FFTs, no transposed copies).
pub struct PoissonDct {
    width: usize,
    height: usize,
    solver: Poisson2d,
}

impl std::fmt::Debug for PoissonDct {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoissonDct")
            .field("width", &self.width)
            .field("height", &self.height)
            .finish()
    }
}

impl PoissonDct {
    /// Plans a solver.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, solver: Poisson2d::new(width, height) }
    }

    /// Solves `∇²φ = rho` (Neumann boundaries, zero mean), in place; `rho` row-major.
    ///
    /// # Panics
    /// If `rho.len() != width * height`.
    pub fn solve(&self, rho: &mut [f32]) {
        assert_eq!(rho.len(), self.width * self.height, "PoissonDct::solve: wrong buffer size");
        self.solver.solve(rho);
    }
}

/// Divergence of the wrapped gradients of `psi` with per-edge weights (`None`: all 1).
/// Returns `Qᵀ W Δψ` up to sign: `ρ = Σ_edges w_e (Δψ_e)` with the Laplacian's sign.
/// Non-finite values of `psi` count as 0.
fn divergence(psi: &[f32], w: usize, h: usize, wx: Option<&[f32]>, wy: Option<&[f32]>) -> Vec<f32> {
    let mut rho = vec![0f32; w * h];
    rho.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        with_rounding(|| divergence_row(psi, w, h, y, wx, wy, out));
    });
    rho
}

/// Runs `f` compiled for AVX2 when the CPU has it: `round`, which the wrapped differences
/// need four times per pixel, is a library call on the x86-64 baseline and one instruction
/// with SSE4.1/AVX2, where the loops also vectorise. The same IEEE operations either way.
#[inline(always)]
fn with_rounding<R>(f: impl FnOnce() -> R) -> R {
    crate::simd::run(crate::simd::SimdPath::detect(), crate::simd::Plain(f))
}

/// Row `y` of [`divergence`] into `out`.
#[inline(always)]
fn divergence_row(
    psi: &[f32],
    w: usize,
    h: usize,
    y: usize,
    wx: Option<&[f32]>,
    wy: Option<&[f32]>,
    out: &mut [f32],
) {
    let psi = |i: usize| if psi[i].is_finite() { psi[i] } else { 0.0 };
    for (x, o) in out.iter_mut().enumerate() {
        let i = y * w + x;
        let mut s = 0f32;
        if x + 1 < w {
            s += wx.map_or(1.0, |a| a[i]) * wrapped_diff(psi(i + 1) - psi(i));
        }
        if x > 0 {
            s -= wx.map_or(1.0, |a| a[i - 1]) * wrapped_diff(psi(i) - psi(i - 1));
        }
        if y + 1 < h {
            s += wy.map_or(1.0, |a| a[i]) * wrapped_diff(psi(i + w) - psi(i));
        }
        if y > 0 {
            s -= wy.map_or(1.0, |a| a[i - w]) * wrapped_diff(psi(i) - psi(i - w));
        }
        *o = s;
    }
}

/// Weighted Laplacian `−Qᵀ W Q p` (negative semi-definite), written into `out`.
fn weighted_laplacian(p: &[f32], w: usize, wx: &[f32], wy: &[f32], out: &mut [f32]) {
    let h = p.len() / w;
    out.par_chunks_mut(w).enumerate().for_each(|(y, o)| {
        for x in 0..w {
            let i = y * w + x;
            let mut s = 0f32;
            if x + 1 < w {
                s += wx[i] * (p[i + 1] - p[i]);
            }
            if x > 0 {
                s -= wx[i - 1] * (p[i] - p[i - 1]);
            }
            if y + 1 < h {
                s += wy[i] * (p[i + w] - p[i]);
            }
            if y > 0 {
                s -= wy[i - w] * (p[i] - p[i - w]);
            }
            o[x] = s;
        }
    });
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.par_chunks(4096)
        .zip(b.par_chunks(4096))
        .map(|(x, y)| x.iter().zip(y).map(|(&p, &q)| f64::from(p) * f64::from(q)).sum::<f64>())
        .sum()
}

/// Replaces `phi` by `psi + 2π round((phi − psi)/2π)` where valid, NaN elsewhere.
fn make_congruent(phi: &mut [f32], psi: &[f32], mask: Option<&[bool]>) {
    const CHUNK: usize = 1 << 14;
    phi.par_chunks_mut(CHUNK).zip(psi.par_chunks(CHUNK)).enumerate().for_each(|(c, (p, q))| {
        let m = mask.map(|m| &m[c * CHUNK..c * CHUNK + p.len()]);
        with_rounding(|| {
            for (i, (p, &q)) in p.iter_mut().zip(q).enumerate() {
                let valid = m.is_none_or(|m| m[i]) && q.is_finite();
                let k = ((*p - q) / TWO_PI).round();
                *p = if valid { q + TWO_PI * k } else { f32::NAN };
            }
        });
    });
}

/// Fails unless `len` is one value per pixel of a `width × height` image.
fn check_len(
    what: &'static str,
    len: usize,
    width: usize,
    height: usize,
) -> Result<(), UnwrapError> {
    if len == width * height {
        Ok(())
    } else {
        Err(UnwrapError::Shape { what, len, width, height })
    }
}

fn check(psi: &[f32], w: usize, h: usize, mask: Option<&[bool]>) -> Result<(), UnwrapError> {
    check_len("phase", psi.len(), w, h)?;
    if let Some(m) = mask {
        check_len("mask", m.len(), w, h)?;
    }
    let any = match mask {
        Some(m) => m.iter().zip(psi).any(|(&v, p)| v && p.is_finite()),
        None => psi.iter().any(|p| p.is_finite()),
    };
    if !any {
        return Err(UnwrapError::EmptyMask { width: w, height: h });
    }
    Ok(())
}

/// Unweighted least-squares unwrapping by the DCT (no mask; NaNs count as 0 phase).
///
/// With `congruent`, the result is `psi + 2πk`; otherwise the smooth least-squares solution.
pub fn least_squares(
    psi: &[f32],
    width: usize,
    height: usize,
    solver: &PoissonDct,
    congruent: bool,
) -> Result<Vec<f32>, UnwrapError> {
    check(psi, width, height, None)?;
    if solver.width != width || solver.height != height {
        let planned = [solver.width, solver.height];
        return Err(UnwrapError::SolverSize { planned, width, height });
    }
    let mut phi = divergence(psi, width, height, None, None);
    solver.solve(&mut phi);
    if congruent {
        make_congruent(&mut phi, psi, None);
    }
    Ok(phi)
}

/// Outcome of [`weighted_least_squares`].
#[derive(Debug, Clone)]
pub struct WlsResult {
    /// Unwrapped phase (NaN where masked).
    pub phase: Vec<f32>,
    /// PCG iterations run.
    pub iterations: usize,
    /// Final relative residual `|r| / |b|`.
    pub residual: f64,
}

/// Weighted least-squares unwrapping by preconditioned conjugate gradients.
///
/// `weights` (≥ 0, e.g. the modulation normalised to its 95th percentile; `None`: 1) and `mask`
/// (true = valid) give each edge the weight `min(w_a, w_b)`, zero where either end is masked.
/// Stops at relative residual `tol` or `max_iter` iterations.
#[allow(clippy::too_many_arguments)]
pub fn weighted_least_squares(
    psi: &[f32],
    width: usize,
    height: usize,
    mask: Option<&[bool]>,
    weights: Option<&[f32]>,
    solver: &PoissonDct,
    tol: f64,
    max_iter: usize,
) -> Result<WlsResult, UnwrapError> {
    let (w, h) = (width, height);
    check(psi, w, h, mask)?;
    if let Some(q) = weights {
        check_len("weights", q.len(), w, h)?;
    }
    let pix_w = |i: usize| -> f32 {
        if mask.is_some_and(|m| !m[i]) || !psi[i].is_finite() {
            return 0.0;
        }
        weights.map_or(1.0, |q| if q[i].is_finite() { q[i].clamp(0.0, 1.0) } else { 0.0 })
    };
    let pw: Vec<f32> = (0..w * h).into_par_iter().map(pix_w).collect();
    let mut wx = vec![0f32; w * h];
    let mut wy = vec![0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x + 1 < w {
                wx[i] = pw[i].min(pw[i + 1]);
            }
            if y + 1 < h {
                wy[i] = pw[i].min(pw[i + w]);
            }
        }
    }
    let clean: Vec<f32> = psi.iter().map(|&p| if p.is_finite() { p } else { 0.0 }).collect();
    // Solve L_w φ = ρ_w (L_w the weighted Laplacian); A = −L_w is positive semi-definite.
    let rho = divergence(&clean, w, h, Some(&wx), Some(&wy));
    let mut r: Vec<f32> = rho.iter().map(|&v| -v).collect(); // b = −ρ, φ0 = 0
    let bnorm = dot(&r, &r).sqrt();
    let mut phi = vec![0f32; w * h];
    let mut iterations = 0;
    let mut residual = 0.0;
    if bnorm > 0.0 {
        // Preconditioner M = −L (unweighted): z = −solve(r).
        let precondition = |r: &[f32]| -> Vec<f32> {
            let mut z = r.to_vec();
            solver.solve(&mut z);
            z.iter_mut().for_each(|v| *v = -*v);
            z
        };
        let mut z = precondition(&r);
        let mut p = z.clone();
        let mut rz = dot(&r, &z);
        let mut ap = vec![0f32; w * h];
        residual = 1.0;
        while iterations < max_iter {
            weighted_laplacian(&p, w, &wx, &wy, &mut ap);
            ap.iter_mut().for_each(|v| *v = -*v);
            let pap = dot(&p, &ap);
            if !(pap > 0.0) {
                break;
            }
            let alpha = (rz / pap) as f32;
            phi.par_iter_mut().zip(p.par_iter()).for_each(|(f, &q)| *f += alpha * q);
            r.par_iter_mut().zip(ap.par_iter()).for_each(|(f, &q)| *f -= alpha * q);
            iterations += 1;
            residual = dot(&r, &r).sqrt() / bnorm;
            if residual < tol {
                break;
            }
            z = precondition(&r);
            let rz_new = dot(&r, &z);
            let beta = (rz_new / rz) as f32;
            rz = rz_new;
            p.par_iter_mut().zip(z.par_iter()).for_each(|(q, &zz)| *q = zz + beta * *q);
        }
    }
    make_congruent(&mut phi, psi, mask);
    // Pixels whose weight is zero (valid but isolated) keep their own wrapped value.
    Ok(WlsResult { phase: phi, iterations, residual })
}

/// Reliability-sorting (quality-guided) unwrapping, Herráez et al. 2002.
///
/// `quality` (optional, larger = better, e.g. modulation) multiplies the second-difference
/// reliability. Returns `psi + 2πk` where valid, NaN where masked.
pub fn quality_guided(
    psi: &[f32],
    width: usize,
    height: usize,
    mask: Option<&[bool]>,
    quality: Option<&[f32]>,
) -> Result<Vec<f32>, UnwrapError> {
    let (w, h) = (width, height);
    check(psi, w, h, mask)?;
    if let Some(q) = quality {
        check_len("quality", q.len(), w, h)?;
    }
    let valid: Vec<bool> =
        (0..w * h).map(|i| mask.is_none_or(|m| m[i]) && psi[i].is_finite()).collect();
    // Pixel reliability from wrapped second differences (border pixels use what exists).
    let mut rel = vec![0f32; w * h];
    rel.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        for x in 0..w {
            let i = y * w + x;
            if !valid[i] {
                continue;
            }
            let at = |dx: isize, dy: isize| -> Option<f32> {
                let (xx, yy) = (x as isize + dx, y as isize + dy);
                if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                    return None;
                }
                let j = yy as usize * w + xx as usize;
                valid[j].then_some(psi[j])
            };
            let c = psi[i];
            let mut d2 = 0f32;
            let mut terms = 0;
            for (dx, dy) in [(1, 0), (0, 1), (1, 1), (1, -1)] {
                if let (Some(a), Some(b)) = (at(-dx, -dy), at(dx, dy)) {
                    let s = wrapped_diff(a - c) - wrapped_diff(c - b);
                    d2 += s * s;
                    terms += 1;
                }
            }
            let d = if terms > 0 { (d2 * 4.0 / terms as f32).sqrt() } else { 10.0 };
            let q = quality.map_or(1.0, |q| if q[i].is_finite() { q[i].max(0.0) } else { 0.0 });
            out[x] = q / (d + 1e-6);
        }
    });
    // Edges: index 2i = horizontal (i, i+1), 2i+1 = vertical (i, i+w); key sorts descending.
    let mut edges: Vec<u64> = Vec::with_capacity(2 * w * h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !valid[i] {
                continue;
            }
            if x + 1 < w && valid[i + 1] {
                edges.push(edge_key(rel[i] + rel[i + 1], 2 * i));
            }
            if y + 1 < h && valid[i + w] {
                edges.push(edge_key(rel[i] + rel[i + w], 2 * i + 1));
            }
        }
    }
    edges.par_sort_unstable();
    let mut uf = OrderUnionFind::new(w * h);
    for key in edges {
        let e = (key & 0xffff_ffff) as usize;
        let a = e / 2;
        let b = if e.is_multiple_of(2) { a + 1 } else { a + w };
        let r = (wrapped_diff(psi[b] - psi[a]) - (psi[b] - psi[a])) / TWO_PI;
        // φ_b − φ_a = W(ψ_b − ψ_a)  ⇔  k_b − k_a = round((W(Δψ) − Δψ)/2π).
        uf.union(a, b, r.round() as i32);
    }
    let mut out = vec![f32::NAN; w * h];
    for i in 0..w * h {
        if valid[i] {
            let (_, k) = uf.find(i);
            out[i] = psi[i] + TWO_PI * k as f32;
        }
    }
    Ok(out)
}

/// Sort key: larger reliability first (bits inverted), then edge index.
fn edge_key(reliability: f32, edge: usize) -> u64 {
    // Positive floats order like their bit patterns.
    let bits = reliability.max(0.0).to_bits();
    (u64::from(!bits) << 32) | (edge as u64 & 0xffff_ffff)
}

/// Union-find whose nodes carry their fringe order relative to their parent.
struct OrderUnionFind {
    parent: Vec<u32>,
    offset: Vec<i32>,
    size: Vec<u32>,
}

impl OrderUnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), offset: vec![0; n], size: vec![1; n] }
    }

    /// Root of `i` and the order of `i` relative to it (path compressed).
    fn find(&mut self, i: usize) -> (usize, i32) {
        let mut path = Vec::new();
        let mut x = i;
        while self.parent[x] as usize != x {
            path.push(x);
            x = self.parent[x] as usize;
        }
        let root = x;
        // Walk back from the node nearest the root, accumulating offsets.
        let mut acc = 0i32;
        for &node in path.iter().rev() {
            acc += self.offset[node];
            self.offset[node] = acc;
            self.parent[node] = root as u32;
        }
        (root, if i == root { 0 } else { self.offset[i] })
    }

    /// Joins the groups of `a` and `b` so that `k_b − k_a = d`.
    fn union(&mut self, a: usize, b: usize, d: i32) {
        let (ra, ka) = self.find(a);
        let (rb, kb) = self.find(b);
        if ra == rb {
            return;
        }
        // k_a = K_ra + ka, k_b = K_rb + kb: K_rb − K_ra = d + ka − kb.
        let rel = d + ka - kb;
        if self.size[ra] >= self.size[rb] {
            self.parent[rb] = ra as u32;
            self.offset[rb] = rel;
            self.size[ra] += self.size[rb];
        } else {
            self.parent[ra] = rb as u32;
            self.offset[ra] = -rel;
            self.size[rb] += self.size[ra];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A smooth phase (tilt + bump) up to ~60 rad, wrapped, with optional noise.
    fn smooth(w: usize, h: usize, sigma: f32) -> (Vec<f32>, Vec<f32>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = Normal::new(0.0f32, sigma.max(1e-9)).unwrap();
        let mut truth = vec![0f32; w * h];
        let mut psi = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f32 / w as f32 - 0.4, y as f32 / h as f32 - 0.6);
                let t = 40.0 * x as f32 / w as f32
                    + 12.0 * y as f32 / h as f32
                    + 15.0 * (-(xf * xf + yf * yf) / 0.05).exp();
                truth[y * w + x] = t;
                let noisy = t + if sigma > 0.0 { n.sample(&mut rng) } else { 0.0 };
                psi[y * w + x] = wrapped_diff(noisy);
            }
        }
        (truth, psi)
    }

    /// Number of valid pixels whose order differs from the most common offset.
    fn order_errors(out: &[f32], truth: &[f32], mask: Option<&[bool]>) -> usize {
        let ks: Vec<i64> = out
            .iter()
            .zip(truth)
            .enumerate()
            .filter(|(i, (o, _))| mask.is_none_or(|m| m[*i]) && o.is_finite())
            .map(|(_, (o, t))| ((o - t) / TWO_PI).round() as i64)
            .collect();
        let mut sorted = ks.clone();
        sorted.sort_unstable();
        let median = sorted[sorted.len() / 2];
        ks.iter().filter(|&&k| k != median).count()
    }

    #[test]
    fn dct_solver_scaling_recovers_a_smooth_field() {
        let (w, h) = (48, 36);
        let (truth, psi) = smooth(w, h, 0.0);
        let solver = PoissonDct::new(w, h);
        let raw = least_squares(&psi, w, h, &solver, false).unwrap();
        // Exact gradients (no residues): LS solution equals truth up to a constant.
        let off: f32 = raw.iter().zip(&truth).map(|(a, b)| a - b).sum::<f32>() / (w * h) as f32;
        let worst = raw.iter().zip(&truth).map(|(a, b)| (a - b - off).abs()).fold(0f32, f32::max);
        assert!(worst < 1e-3, "worst {worst}");
    }

    #[test]
    fn least_squares_has_no_order_errors_on_noisy_smooth_phase() {
        let (w, h) = (160, 120);
        let (truth, psi) = smooth(w, h, 0.3);
        let solver = PoissonDct::new(w, h);
        let out = least_squares(&psi, w, h, &solver, true).unwrap();
        assert_eq!(order_errors(&out, &truth, None), 0);
    }

    #[test]
    fn weighted_least_squares_handles_a_masked_hole() {
        let (w, h) = (128, 96);
        let (truth, mut psi) = smooth(w, h, 0.1);
        let mut mask = vec![true; w * h];
        // A hole full of garbage phase in the middle.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let garbage = rand_distr::Uniform::new(-PI, PI).unwrap();
        for y in 30..70 {
            for x in 40..90 {
                mask[y * w + x] = false;
                psi[y * w + x] = garbage.sample(&mut rng);
            }
        }
        let solver = PoissonDct::new(w, h);
        // The unweighted solver is corrupted by the hole…
        let plain = least_squares(&psi, w, h, &solver, true).unwrap();
        assert!(order_errors(&plain, &truth, Some(&mask)) > 0);
        // …the weighted one is not.
        let r = weighted_least_squares(&psi, w, h, Some(&mask), None, &solver, 1e-5, 200).unwrap();
        assert_eq!(order_errors(&r.phase, &truth, Some(&mask)), 0, "iters {}", r.iterations);
        assert!(r.phase[50 * w + 60].is_nan());
    }

    #[test]
    fn quality_guided_honours_mask_and_has_no_order_errors() {
        let (w, h) = (128, 96);
        let (truth, mut psi) = smooth(w, h, 0.3);
        let mut mask = vec![true; w * h];
        for y in 20..60 {
            for x in 30..50 {
                mask[y * w + x] = false;
                psi[y * w + x] = 0.0;
            }
        }
        let out = quality_guided(&psi, w, h, Some(&mask), None).unwrap();
        assert_eq!(order_errors(&out, &truth, Some(&mask)), 0);
        assert!(out[30 * w + 40].is_nan());
    }

    #[test]
    fn empty_mask_is_an_error() {
        let solver = PoissonDct::new(8, 8);
        let psi = vec![0f32; 64];
        let mask = vec![false; 64];
        let e = weighted_least_squares(&psi, 8, 8, Some(&mask), None, &solver, 1e-6, 10);
        assert!(matches!(e, Err(UnwrapError::EmptyMask { .. })));
        assert!(quality_guided(&psi, 8, 8, Some(&mask), None).is_err());
    }
}
