//! Least squares through the `levenberg-marquardt` crate: a problem is a residual function of
//! a parameter vector with some parameters held fixed. The Jacobian is taken by central
//! differences (our residuals are a few thousand reprojections: cheap), and the covariance of
//! the free parameters is `σ² (JᵀJ)⁻¹` with `σ²` the residual variance.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// A residual function: fills `out` (fixed length) from the full parameter vector.
pub type Residuals<'a> = dyn Fn(&[f64], &mut [f64]) + Sync + 'a;

struct Problem<'a> {
    full: Vec<f64>,
    free: Vec<usize>,
    m: usize,
    f: &'a Residuals<'a>,
}

impl Problem<'_> {
    fn eval(&self, full: &[f64]) -> DVector<f64> {
        let mut r = vec![0.0; self.m];
        (self.f)(full, &mut r);
        DVector::from_vec(r)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        for (k, &i) in self.free.iter().enumerate() {
            self.full[i] = x[k];
        }
    }

    fn params(&self) -> DVector<f64> {
        DVector::from_iterator(self.free.len(), self.free.iter().map(|&i| self.full[i]))
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let r = self.eval(&self.full);
        r.iter().all(|v| v.is_finite()).then_some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        use rayon::prelude::*;
        let cols: Vec<DVector<f64>> = self
            .free
            .par_iter()
            .map(|&i| {
                let h = 1e-6 * self.full[i].abs().max(1e-2);
                let mut p = self.full.clone();
                p[i] += h;
                let a = self.eval(&p);
                p[i] -= 2.0 * h;
                let b = self.eval(&p);
                (a - b) / (2.0 * h)
            })
            .collect();
        let j = DMatrix::from_columns(&cols);
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// The outcome of a fit.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The full parameter vector at the optimum.
    pub params: Vec<f64>,
    /// Residuals at the optimum.
    pub residuals: Vec<f64>,
    /// Standard deviation of every parameter (0 for fixed ones; NaN if not determined).
    pub std_dev: Vec<f64>,
    /// Whether the optimiser reported convergence.
    pub converged: bool,
}

/// Minimises `Σ f(p)²` over the parameters not marked in `fixed`, from `start`; `m` residuals.
pub fn fit(start: Vec<f64>, fixed: &[bool], m: usize, f: &Residuals<'_>) -> Fit {
    let free: Vec<usize> = (0..start.len()).filter(|&i| !fixed[i]).collect();
    let problem = Problem { full: start, free: free.clone(), m, f };
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(1e-12)
        .with_xtol(1e-12)
        .with_gtol(1e-12)
        .with_patience(200)
        .minimize(problem);
    let residuals = problem.eval(&problem.full);
    let mut std_dev = vec![0.0; problem.full.len()];
    if let Some(j) = problem.jacobian() {
        let dof = (m as f64 - free.len() as f64).max(1.0);
        let sigma2 = residuals.norm_squared() / dof;
        if let Some(inv) = (j.transpose() * &j).try_inverse() {
            for (k, &i) in free.iter().enumerate() {
                std_dev[i] = (inv[(k, k)] * sigma2).max(0.0).sqrt();
            }
        } else {
            for &i in &free {
                std_dev[i] = f64::NAN;
            }
        }
    }
    Fit {
        converged: report.termination.was_successful(),
        params: problem.full,
        residuals: residuals.iter().copied().collect(),
        std_dev,
    }
}
