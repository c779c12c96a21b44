//! Zhang's closed form: homographies board → image, intrinsics from their constraints,
//! and a pose per view (Z. Zhang, "A flexible new technique for camera calibration", 2000).
//!
//! Each homography `H = [h1 h2 h3] ∝ K [r1 r2 t]` gives two linear constraints on
//! `B = K⁻ᵀ K⁻¹`: `h1ᵀ B h2 = 0` and `h1ᵀ B h1 = h2ᵀ B h2`. Three views in general position
//! fix `B` (up to scale), hence `K`. Views that all share one orientation give dependent
//! constraints: that set is reported as degenerate.

use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};

/// Why the closed form failed: the views do not constrain the intrinsics of `device` (e.g. all
/// boards parallel).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the poses do not constrain the {device} ({reason}): tilt the board differently between \
     poses, by at least 10° about both axes"
)]
pub struct ZhangError {
    /// `camera` or `projector`.
    pub device: &'static str,
    /// What the views lack.
    pub reason: Degeneracy,
}

/// What a set of views lacks for the closed form.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Degeneracy {
    /// Fewer than three views.
    #[error("{views} views, 3 needed")]
    TooFewViews {
        /// Views given.
        views: usize,
    },
    /// A view with fewer than four usable corners.
    #[error("a view has too few corners")]
    TooFewCorners,
    /// The constraints of the views are linearly dependent.
    #[error("the views give dependent constraints")]
    Dependent,
    /// The constraint system has no null vector.
    #[error("no null vector")]
    NoNullVector,
    /// The solution has an imaginary focal length.
    #[error("the closed form gives no real focal length")]
    NoRealFocal,
    /// Every board faces (nearly) the same way.
    #[error("all boards within {spread_deg:.1}° of one orientation")]
    Parallel {
        /// Largest angle between two board normals, degrees.
        spread_deg: f64,
    },
}

impl From<Degeneracy> for ZhangError {
    fn from(reason: Degeneracy) -> Self {
        ZhangError { device: "camera", reason }
    }
}

/// The homography (normalised DLT, SVD) mapping board points `(X, Y)` to image points.
pub fn homography(board: &[[f64; 2]], image: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = board.len();
    if n < 4 || image.len() != n {
        return None;
    }
    let (ta, tb) = (normaliser(board), normaliser(image));
    let mut a = DMatrix::<f64>::zeros(2 * n, 9);
    for k in 0..n {
        let p = ta * Vector3::new(board[k][0], board[k][1], 1.0);
        let q = tb * Vector3::new(image[k][0], image[k][1], 1.0);
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for c in 0..9 {
            a[(2 * k, c)] = r1[c];
            a[(2 * k + 1, c)] = r2[c];
        }
    }
    let h = smallest_right_singular(&a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = tb.try_inverse()? * hn * ta;
    let s = h[(2, 2)];
    (s.abs() > 1e-15).then(|| h / s)
}

/// Applies homography `h` to point `p`.
pub fn apply(h: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let q = h * Vector3::new(p[0], p[1], 1.0);
    [q.x / q.z, q.y / q.z]
}

/// Hartley normalisation: centroid to the origin, mean distance √2.
fn normaliser(pts: &[[f64; 2]]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let d = pts.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// The right singular vector of the smallest singular value of `a`.
fn smallest_right_singular(a: &DMatrix<f64>) -> Option<Vec<f64>> {
    // Eigen-decomposition of AᵀA (small: 9×9 or 6×6) is enough and robust here.
    let ata = a.transpose() * a;
    let eig = ata.symmetric_eigen();
    let (k, _) = eig.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(eig.eigenvectors.column(k).iter().copied().collect())
}

/// Intrinsics `(fx, fy, cx, cy)` from three or more homographies (skew dropped), their
/// image points first brought to the unit scale of `image` (centroid and spread of all image
/// points) so the constraints are well conditioned.
pub fn intrinsics_normalised(
    hs: &[Matrix3<f64>],
    image: &[[f64; 2]],
) -> Result<[f64; 4], ZhangError> {
    let n = normaliser(image);
    let hn: Vec<Matrix3<f64>> = hs.iter().map(|h| n * h).collect();
    let k = intrinsics(&hn)?;
    let (s, tx, ty) = (n[(0, 0)], n[(0, 2)], n[(1, 2)]);
    Ok([k[0] / s, k[1] / s, (k[2] - tx) / s, (k[3] - ty) / s])
}

/// Intrinsics `(fx, fy, cx, cy)` from three or more homographies (skew dropped).
pub fn intrinsics(hs: &[Matrix3<f64>]) -> Result<[f64; 4], ZhangError> {
    if hs.len() < 3 {
        return Err(Degeneracy::TooFewViews { views: hs.len() }.into());
    }
    let v = |h: &Matrix3<f64>, i: usize, j: usize| {
        let (a, b) = (h.column(i), h.column(j));
        [
            a[0] * b[0],
            a[0] * b[1] + a[1] * b[0],
            a[1] * b[1],
            a[2] * b[0] + a[0] * b[2],
            a[2] * b[1] + a[1] * b[2],
            a[2] * b[2],
        ]
    };
    let mut m = DMatrix::<f64>::zeros(2 * hs.len(), 6);
    for (k, h) in hs.iter().enumerate() {
        // Scale each homography so the constraints weigh alike.
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let v12 = v(&h, 0, 1);
        let (v11, v22) = (v(&h, 0, 0), v(&h, 1, 1));
        for c in 0..6 {
            m[(2 * k, c)] = v12[c];
            m[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    let sv = m.clone().svd(false, false);
    let s = &sv.singular_values;
    let (smax, mut sorted) = (s.max(), s.iter().copied().collect::<Vec<_>>());
    sorted.sort_by(f64::total_cmp);
    // The constraint matrix must have rank 5 (one null vector).
    if sorted.len() < 2 || sorted[1] < 1e-9 * smax {
        return Err(Degeneracy::Dependent.into());
    }
    let svd = m.svd(false, true);
    let vt = svd.v_t.ok_or(Degeneracy::NoNullVector)?;
    let (kmin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or(Degeneracy::NoNullVector)?;
    let b: Vec<f64> = vt.row(kmin).iter().copied().collect();
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let cy = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + cy * (b12 * b13 - b11 * b23)) / b11;
    let fx2 = lambda / b11;
    let fy2 = lambda * b11 / den;
    if !(fx2 > 0.0 && fy2 > 0.0 && fx2.is_finite() && fy2.is_finite()) {
        return Err(Degeneracy::NoRealFocal.into());
    }
    let (fx, fy) = (fx2.sqrt(), fy2.sqrt());
    let skew = -b12 * fx2 * fy / lambda;
    let cx = skew * cy / fy - b13 * fx2 / lambda;
    Ok([fx, fy, cx, cy])
}

/// The board-to-device pose of a view from its homography and the intrinsics.
pub fn extrinsics(k: [f64; 4], h: &Matrix3<f64>) -> (Rotation3<f64>, Vector3<f64>) {
    let kinv =
        Matrix3::new(1.0 / k[0], 0.0, -k[2] / k[0], 0.0, 1.0 / k[1], -k[3] / k[1], 0.0, 0.0, 1.0);
    let (h1, h2, h3) = (kinv * h.column(0), kinv * h.column(1), kinv * h.column(2));
    let mut lambda = 1.0 / h1.norm();
    // The board must be in front of the device.
    if (h3 * lambda).z < 0.0 {
        lambda = -lambda;
    }
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        r = -r;
    }
    (Rotation3::from_matrix_unchecked(r), h3 * lambda)
}
