//! The DCT-II and its exact inverse on real FFTs, and the 2-D Neumann Poisson solve built on
//! them (for [`crate::spatial`]'s least-squares unwrapping).
//!
//! A DCT-II of length `N`, `X[k] = Σₙ x[n] cos(πk(2n+1)/2N)`, is one real FFT of the same
//! length (Makhoul 1980): reorder `v = (x₀, x₂, x₄, …, x₅, x₃, x₁)` (even samples forward, odd
//! ones backward), take `V = FFT(v)`, and `X[k] = Re(e^{−iπk/2N} V[k])`,
//! `X[N−k] = −Im(e^{−iπk/2N} V[k])`. The inverse runs the same steps backwards with a
//! complex-to-real FFT: `V[k] = e^{iπk/2N}(X[k] − i X[N−k])`, `v = IFFT(V)`, undo the
//! reordering. A real FFT does half the work of the complex FFT of length `N` that a DCT
//! library's generic conversion uses, which is why this is written here (`realfft` over
//! `rustfft`, the FFTs of [`crate::ftp`]).
//!
//! [`Poisson2d::solve`] transforms the rows in place, then blocks of [`LANES`] adjacent columns
//! (gathered one cache line per row, transformed forward, divided by the Laplacian's eigenvalues
//! and transformed back, then scattered), then the rows back: three passes over the data, no
//! transposed copy and no table of eigenvalues.

use std::sync::Arc;

use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex32;

/// Adjacent columns per task of the column pass: 16 `f32` are one 64-byte cache line.
const LANES: usize = 16;

/// A planned DCT-II of one length and its exact inverse.
pub struct Dct2 {
    n: usize,
    fwd: Arc<dyn RealToComplex<f32>>,
    inv: Arc<dyn ComplexToReal<f32>>,
    /// `e^{−iπk/2N}` for `k = 0..=N/2`.
    twiddle: Vec<Complex32>,
}

impl std::fmt::Debug for Dct2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dct2").field("n", &self.n).finish()
    }
}

/// Per-thread buffers of [`Dct2`].
#[derive(Debug)]
pub struct DctScratch {
    /// The reordered real sequence.
    v: Vec<f32>,
    /// Its half spectrum.
    spec: Vec<Complex32>,
    /// FFT scratch.
    fft: Vec<Complex32>,
}

impl Dct2 {
    /// Plans the transforms of length `n` (at least 1).
    pub fn new(n: usize) -> Self {
        let n = n.max(1);
        let mut planner = RealFftPlanner::<f32>::new();
        let twiddle = (0..=n / 2)
            .map(|k| {
                let a = -std::f64::consts::PI * k as f64 / (2.0 * n as f64);
                Complex32::new(a.cos() as f32, a.sin() as f32)
            })
            .collect();
        Self { n, fwd: planner.plan_fft_forward(n), inv: planner.plan_fft_inverse(n), twiddle }
    }

    /// Length.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a plan has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Buffers for [`Self::forward`] and [`Self::inverse`] on one thread.
    pub fn scratch(&self) -> DctScratch {
        let len = self.fwd.get_scratch_len().max(self.inv.get_scratch_len());
        DctScratch {
            v: vec![0.0; self.n],
            spec: vec![Complex32::new(0.0, 0.0); self.n / 2 + 1],
            fft: vec![Complex32::new(0.0, 0.0); len],
        }
    }

    /// DCT-II of `x` in place: `X[k] = Σₙ x[n] cos(πk(2n+1)/2N)` (no normalisation).
    ///
    /// # Panics
    /// If `x.len()` is not the planned length.
    pub fn forward(&self, x: &mut [f32], s: &mut DctScratch) {
        let n = self.n;
        assert_eq!(x.len(), n, "Dct2::forward: wrong length");
        let half = n.div_ceil(2);
        for m in 0..half {
            s.v[m] = x[2 * m];
        }
        for m in 0..n / 2 {
            s.v[n - 1 - m] = x[2 * m + 1];
        }
        // The lengths are the planned ones, so the transform cannot fail.
        let done = self.fwd.process_with_scratch(&mut s.v, &mut s.spec, &mut s.fft);
        debug_assert!(done.is_ok());
        for (k, (&v, &t)) in s.spec.iter().zip(&self.twiddle).enumerate() {
            let z = v * t;
            x[k] = z.re;
            if k > 0 && n - k > k {
                x[n - k] = -z.im;
            }
        }
    }

    /// The exact inverse of [`Self::forward`], in place.
    ///
    /// # Panics
    /// If `x.len()` is not the planned length.
    pub fn inverse(&self, x: &mut [f32], s: &mut DctScratch) {
        let n = self.n;
        assert_eq!(x.len(), n, "Dct2::inverse: wrong length");
        for (k, (v, &t)) in s.spec.iter_mut().zip(&self.twiddle).enumerate() {
            let other = if k == 0 { 0.0 } else { x[n - k] };
            *v = Complex32::new(x[k], -other) * t.conj();
        }
        // DC, and the Nyquist bin of an even length, are real (their imaginary parts are
        // rounding noise of the products above).
        s.spec[0].im = 0.0;
        if n.is_multiple_of(2) {
            s.spec[n / 2].im = 0.0;
        }
        let done = self.inv.process_with_scratch(&mut s.spec, &mut s.v, &mut s.fft);
        debug_assert!(done.is_ok());
        let scale = 1.0 / n as f32;
        let half = n.div_ceil(2);
        for m in 0..half {
            x[2 * m] = s.v[m] * scale;
        }
        for m in 0..n / 2 {
            x[2 * m + 1] = s.v[n - 1 - m] * scale;
        }
    }
}

/// A planned solver of the Poisson equation `∇²φ = ρ` with Neumann boundaries on a
/// `width × height` grid (the 5-point Laplacian, which the 2-D DCT-II diagonalises).
#[derive(Debug)]
pub struct Poisson2d {
    width: usize,
    height: usize,
    row: Dct2,
    col: Dct2,
    /// `2cos(πk/W) − 2` per column frequency `k`.
    eig_x: Vec<f32>,
    /// `2cos(πl/H) − 2` per row frequency `l`.
    eig_y: Vec<f32>,
}

impl Poisson2d {
    /// Plans a solver for `width × height` grids.
    pub fn new(width: usize, height: usize) -> Self {
        let eig = |n: usize| -> Vec<f32> {
            (0..n.max(1))
                .map(|k| (2.0 * (std::f64::consts::PI * k as f64 / n as f64).cos() - 2.0) as f32)
                .collect()
        };
        Self {
            width,
            height,
            row: Dct2::new(width),
            col: Dct2::new(height),
            eig_x: eig(width),
            eig_y: eig(height),
        }
    }

    /// Grid width.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Grid height.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Solves `∇²φ = rho` in place (Neumann boundaries; the solution of zero mean).
    ///
    /// # Panics
    /// If `rho.len() != width × height`.
    pub fn solve(&self, rho: &mut [f32]) {
        let (w, h) = (self.width, self.height);
        assert_eq!(rho.len(), w * h, "Poisson2d::solve: wrong buffer size");
        rho.par_chunks_mut(w).for_each_init(|| self.row.scratch(), |s, r| self.row.forward(r, s));
        self.columns(rho);
        rho.par_chunks_mut(w).for_each_init(|| self.row.scratch(), |s, r| self.row.inverse(r, s));
    }

    /// The column pass: for each block of [`LANES`] columns, gather, DCT-II, divide by the
    /// eigenvalues `eig_x[k] + eig_y[l]` (0 for the constant mode), inverse DCT-II, scatter.
    ///
    /// Blocks are solved in parallel into buffers of their own, then scattered back row by
    /// row in parallel (no two threads share a row or a buffer).
    fn columns(&self, data: &mut [f32]) {
        let (w, h) = (self.width, self.height);
        let src: &[f32] = data;
        let blocks: Vec<Vec<f32>> = (0..w.div_ceil(LANES))
            .into_par_iter()
            .map_init(|| self.col.scratch(), |s, b| self.column_block(src, b * LANES, s))
            .collect();
        data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (b, cols) in blocks.iter().enumerate() {
                let x0 = b * LANES;
                for (l, v) in row[x0..].iter_mut().take(cols.len() / h).enumerate() {
                    *v = cols[l * h + y];
                }
            }
        });
    }

    /// Columns `x0..x0 + LANES` (fewer at the right edge) of `data` solved along y, one
    /// column after another in the returned buffer.
    fn column_block(&self, data: &[f32], x0: usize, s: &mut DctScratch) -> Vec<f32> {
        let (w, h) = (self.width, self.height);
        let lanes = LANES.min(w - x0);
        let mut cols = vec![0f32; lanes * h];
        for (y, row) in data.chunks_exact(w).enumerate() {
            for (l, &v) in row[x0..x0 + lanes].iter().enumerate() {
                cols[l * h + y] = v;
            }
        }
        for (l, col) in cols.chunks_mut(h).enumerate() {
            let ex = self.eig_x[x0 + l];
            self.col.forward(col, s);
            for (c, &ey) in col.iter_mut().zip(&self.eig_y) {
                let e = ex + ey;
                *c = if e != 0.0 { *c / e } else { 0.0 };
            }
            self.col.inverse(col, s);
        }
        cols
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition, in `f64`.
    fn slow_dct2(x: &[f32]) -> Vec<f64> {
        let n = x.len();
        (0..n)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(m, &v)| {
                        let a = std::f64::consts::PI * k as f64 * (2 * m + 1) as f64;
                        f64::from(v) * (a / (2 * n) as f64).cos()
                    })
                    .sum()
            })
            .collect()
    }

    #[test]
    fn forward_matches_the_definition_and_inverse_undoes_it() {
        for n in [1usize, 2, 3, 7, 8, 17, 64, 153] {
            let x: Vec<f32> = (0..n).map(|i| ((i * 37 % 11) as f32 - 5.0) * 0.3).collect();
            let d = Dct2::new(n);
            let mut s = d.scratch();
            let mut y = x.clone();
            d.forward(&mut y, &mut s);
            let slow = slow_dct2(&x);
            let scale = slow.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (k, (&a, &b)) in y.iter().zip(&slow).enumerate() {
                assert!((f64::from(a) - b).abs() < 1e-5 * scale, "n {n} k {k}: {a} vs {b}");
            }
            d.inverse(&mut y, &mut s);
            for (&a, &b) in y.iter().zip(&x) {
                assert!((a - b).abs() < 1e-5, "n {n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn poisson_solution_has_the_given_laplacian() {
        let (w, h) = (37usize, 20usize);
        // A zero-mean right-hand side (Neumann problems need one).
        let mut rho: Vec<f32> = (0..w * h)
            .map(|i| (((i % w) as f32 * 0.7).sin() + ((i / w) as f32 * 0.4).cos()) * 0.1)
            .collect();
        let mean = rho.iter().sum::<f32>() / rho.len() as f32;
        rho.iter_mut().for_each(|v| *v -= mean);
        let mut phi = rho.clone();
        Poisson2d::new(w, h).solve(&mut phi);
        // The 5-point Neumann Laplacian of φ, by hand.
        for y in 0..h {
            for x in 0..w {
                let p = |xx: usize, yy: usize| phi[yy * w + xx];
                let c = p(x, y);
                let mut l = 0.0;
                if x > 0 {
                    l += p(x - 1, y) - c;
                }
                if x + 1 < w {
                    l += p(x + 1, y) - c;
                }
                if y > 0 {
                    l += p(x, y - 1) - c;
                }
                if y + 1 < h {
                    l += p(x, y + 1) - c;
                }
                assert!((l - rho[y * w + x]).abs() < 1e-4, "({x}, {y}): {l} vs {}", rho[y * w + x]);
            }
        }
    }
}
