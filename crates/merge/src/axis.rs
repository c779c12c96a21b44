//! The turntable axis in camera coordinates, and its calibration from a sphere target.
//!
//! The table turns the object by +θ about the line through `point` along `dir` (right-handed):
//! a point at `p₀` when the table reads 0° is seen at `R(θ)(p₀ − q) + q`. Calibration scans a
//! sphere placed off the axis at several angles: its centre traces a circle, whose plane's
//! normal is the axis direction and whose centre is a point of the axis.

use nalgebra::{Matrix3, Matrix4, Rotation3, SymmetricEigen, Unit, Vector4};

use crate::{FitError, MergeError, Vec3};

/// A rotation axis: a point on it and its unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// A point of the axis (the foot of the camera centre on it), mm.
    pub point: Vec3,
    /// Unit direction; the table angle grows right-handed about it.
    pub dir: Vec3,
}

impl Axis {
    /// An axis through `point` along `dir` (normalised), `point` moved to the foot of the
    /// origin so two fits of one axis compare directly.
    pub fn new(point: Vec3, dir: Vec3) -> Self {
        let dir = dir.normalize();
        let point = point - dir * point.dot(&dir);
        Self { point, dir }
    }

    /// Rotation and translation taking a point seen at table angle `deg` to where it is at 0°.
    pub fn to_reference(&self, deg: f64) -> (Matrix3<f64>, Vec3) {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(self.dir), -deg.to_radians());
        let m = *r.matrix();
        (m, self.point - m * self.point)
    }

    /// Angle between the directions, degrees, and the distance of `other`'s point from this
    /// axis, mm.
    pub fn error_to(&self, other: &Axis) -> (f64, f64) {
        let cos = self.dir.dot(&other.dir).clamp(-1.0, 1.0);
        let d = other.point - self.point;
        (cos.acos().to_degrees(), (d - self.dir * d.dot(&self.dir)).norm())
    }
}

/// Sphere centre and radius, least squares (`|p|² = 2c·p + r² − |c|²`, linear).
pub fn fit_sphere(points: &[Vec3]) -> Result<(Vec3, f64), MergeError> {
    if points.len() < 4 {
        return Err(FitError::TooFewPoints { points: points.len() }.into());
    }
    let mut a = Matrix4::zeros();
    let mut b = Vector4::zeros();
    for p in points {
        let row = Vector4::new(2.0 * p.x, 2.0 * p.y, 2.0 * p.z, 1.0);
        a += row * row.transpose();
        b += row * p.norm_squared();
    }
    let x = a.lu().solve(&b).ok_or(FitError::Coplanar)?;
    let c = Vec3::new(x[0], x[1], x[2]);
    Ok((c, (x[3] + c.norm_squared()).max(0.0).sqrt()))
}

/// An axis fit and how well the centres lie on its circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFit {
    /// The axis.
    pub axis: Axis,
    /// Radius of the centres' circle, mm.
    pub radius: f64,
    /// RMS distance of the centres from the fitted circle, mm.
    pub rms_mm: f64,
}

/// The axis from target centres `(table angle in degrees, centre)` at ≥ 3 angles.
pub fn calibrate_axis(centres: &[(f64, Vec3)]) -> Result<AxisFit, MergeError> {
    if centres.len() < 3 {
        return Err(FitError::TooFewAngles { angles: centres.len() }.into());
    }
    let n = centres.len() as f64;
    let mean = centres.iter().map(|c| c.1).sum::<Vec3>() / n;
    let mut cov = Matrix3::zeros();
    for (_, c) in centres {
        let d = c - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let mut dir: Vec3 = eig.eigenvectors.column(eig.eigenvalues.imin()).into();
    // Right-handed about `dir`: the centres advance like the table angle.
    let mut sense = 0.0;
    for (ta, ca) in centres {
        for (tb, cb) in centres {
            sense += (tb - ta).to_radians().sin() * dir.dot(&(ca - mean).cross(&(cb - mean)));
        }
    }
    if sense < 0.0 {
        dir = -dir;
    }
    // Circle in the plane (algebraic fit: x² + y² = 2ax + 2by + c).
    let u = dir.cross(&if dir.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() }).normalize();
    let v = dir.cross(&u);
    let mut a = Matrix3::zeros();
    let mut b = Vec3::zeros();
    for (_, c) in centres {
        let d = c - mean;
        let (x, y) = (d.dot(&u), d.dot(&v));
        let row = Vec3::new(2.0 * x, 2.0 * y, 1.0);
        a += row * row.transpose();
        b += row * (x * x + y * y);
    }
    let s = a.lu().solve(&b).ok_or(FitError::Collinear)?;
    let centre = mean + u * s[0] + v * s[1];
    let radius = (s[2] + s[0] * s[0] + s[1] * s[1]).max(0.0).sqrt();
    let rms = (centres
        .iter()
        .map(|(_, c)| {
            let d = c - centre;
            let inplane = (d - dir * d.dot(&dir)).norm();
            (inplane - radius).powi(2) + d.dot(&dir).powi(2)
        })
        .sum::<f64>()
        / n)
        .sqrt();
    Ok(AxisFit { axis: Axis::new(centre, dir), radius, rms_mm: rms })
}
