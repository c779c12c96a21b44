//! Point-to-plane ICP (Chen & Medioni): minimise Σ ((R s + t − d)·n)² over matched pairs,
//! linearised in a small rotation each iteration and solved as a 6×6 system.

use kiddo::SquaredEuclidean;
use nalgebra::{Matrix3, Matrix6, Rotation3, Vector6};

use crate::Vec3;
use crate::cloud::{View, tree};

/// ICP settings.
#[derive(Debug, Clone, Copy)]
pub struct IcpOptions {
    /// Pairs farther apart than this are ignored, mm.
    pub max_distance: f64,
    /// Iteration limit.
    pub iterations: usize,
    /// Stop when an update moves less than this (radians + mm).
    pub tolerance: f64,
    /// Pairs whose normals disagree more (cosine below) are ignored.
    pub min_normal_cos: f64,
    /// Source points used per iteration at most (an even stride through the view): six
    /// unknowns need thousands of pairs, not millions.
    pub max_samples: usize,
}

impl Default for IcpOptions {
    fn default() -> Self {
        Self {
            max_distance: 2.0,
            iterations: 40,
            tolerance: 1e-7,
            min_normal_cos: 0.7,
            max_samples: 20_000,
        }
    }
}

/// The rigid motion `(R, t)` that best lays `source` onto `target` (which has normals),
/// starting from identity, and the RMS point-to-plane residual of the last iteration.
pub fn icp_point_to_plane(
    source: &View,
    target: &View,
    opts: &IcpOptions,
) -> (Matrix3<f64>, Vec3, f64) {
    let mut r = Matrix3::identity();
    let mut t = Vec3::zeros();
    let mut rms = f64::NAN;
    if source.is_empty() || target.len() < 6 {
        return (r, t, rms);
    }
    let kd = tree(&target.points);
    // Linearise about the source's centroid: rotation and translation then decouple, where
    // about the camera centre (hundreds of mm away) they nearly cancel each other.
    let centroid = source.points.iter().sum::<Vec3>() / source.len() as f64;
    let max_sq = opts.max_distance * opts.max_distance;
    for _ in 0..opts.iterations {
        let mut a = Matrix6::zeros();
        let mut b = Vector6::zeros();
        let (mut sum, mut count) = (0.0, 0usize);
        let stride = source.len().div_ceil(opts.max_samples.max(1));
        for (p, n) in source.points.iter().zip(&source.normals).step_by(stride) {
            let s = r * p + t;
            let nn = kd.nearest_one::<SquaredEuclidean>(&[s.x, s.y, s.z]);
            if nn.distance > max_sq {
                continue;
            }
            let i = nn.item as usize;
            let (d, dn) = (target.points[i], target.normals[i]);
            if (r * n).dot(&dn) < opts.min_normal_cos {
                continue;
            }
            let res = (s - d).dot(&dn);
            let c = (s - centroid).cross(&dn);
            let j = Vector6::new(c.x, c.y, c.z, dn.x, dn.y, dn.z);
            a += j * j.transpose();
            b -= j * res;
            sum += res * res;
            count += 1;
        }
        if count < 6 {
            break;
        }
        rms = (sum / count as f64).sqrt();
        let Some(x) = a.lu().solve(&b) else {
            break;
        };
        let w = Vec3::new(x[0], x[1], x[2]);
        let dt = Vec3::new(x[3], x[4], x[5]);
        let dr = Rotation3::new(w).into_inner();
        r = dr * r;
        t = dr * (t - centroid) + centroid + dt;
        if w.norm() + dt.norm() < opts.tolerance {
            break;
        }
    }
    (r, t, rms)
}
