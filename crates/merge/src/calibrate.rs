//! Turntable axis calibration from a scan of a sphere target at several table angles, and its
//! record in `rig.toml` (`[turntable]`).
//!
//! Each view holds the sphere and whatever else the camera saw (the table top, the stand), so
//! the sphere is found by RANSAC: spheres through random 4-point samples, scored by the points
//! within `tol` of their surface (with the nominal radius, when given, within 10 %), refit by
//! least squares on the best one's inliers.

use std::path::Path;

use rand::{Rng, SeedableRng};

use fringe_recon::io::safe_read::{InputError, read_text};

use crate::axis::{AxisFit, calibrate_axis, fit_sphere};
use crate::cloud::View;
use crate::{FitError, MergeError, Vec3};

/// A sphere in a cluttered cloud: centre, radius, inlier count.
pub fn find_sphere(
    points: &[Vec3],
    radius_mm: Option<f64>,
    tol_mm: f64,
) -> Result<(Vec3, f64, usize), MergeError> {
    if points.len() < 4 {
        return Err(FitError::TooFewPoints { points: points.len() }.into());
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x5F4E);
    let mut best: Option<(Vec3, f64, usize)> = None;
    for _ in 0..400 {
        let sample: Vec<Vec3> = (0..4).map(|_| points[rng.random_range(0..points.len())]).collect();
        let Ok((c, r)) = fit_sphere(&sample) else {
            continue;
        };
        if !r.is_finite() || radius_mm.is_some_and(|want| (r - want).abs() > 0.1 * want) {
            continue;
        }
        let inliers = points.iter().filter(|p| ((*p - c).norm() - r).abs() < tol_mm).count();
        if best.is_none_or(|b| inliers > b.2) {
            best = Some((c, r, inliers));
        }
    }
    let (c, r, _) = best.ok_or(FitError::NoSphere)?;
    let inl: Vec<Vec3> =
        points.iter().copied().filter(|p| ((p - c).norm() - r).abs() < tol_mm).collect();
    let (c, r) = fit_sphere(&inl)?;
    Ok((c, r, inl.len()))
}

/// The axis from views `(table angle, cloud)` of a sphere target.
pub fn calibrate_from_views(
    views: &[(f64, View)],
    radius_mm: Option<f64>,
    tol_mm: f64,
) -> Result<AxisFit, MergeError> {
    let centres = views
        .iter()
        .map(|(deg, v)| find_sphere(&v.points, radius_mm, tol_mm).map(|s| (*deg, s.0)))
        .collect::<Result<Vec<_>, _>>()?;
    calibrate_axis(&centres)
}

/// Writes `fit` as the `[turntable]` table of `rig.toml` at `path`, keeping the rest of the
/// file (created when missing); written to a temporary file and renamed.
///
/// The existing file is read as every text input is ([`read_text`]: a regular file within
/// the text limit).
pub fn store_axis(path: &Path, fit: &AxisFit) -> Result<(), MergeError> {
    let io = |source| MergeError::Io { path: path.to_path_buf(), source };
    let mut doc: toml::Table = match read_text(path) {
        Ok(text) => text
            .parse()
            .map_err(|source| MergeError::RigFileSyntax { path: path.to_path_buf(), source })?,
        Err(InputError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            toml::Table::new()
        }
        Err(e) => return Err(e.into()),
    };
    let v = |x: Vec3| toml::Value::Array(vec![x.x.into(), x.y.into(), x.z.into()]);
    let mut t = toml::Table::new();
    t.insert("axis_point_mm".into(), v(fit.axis.point));
    t.insert("axis_dir".into(), v(fit.axis.dir));
    t.insert("target_circle_radius_mm".into(), fit.radius.into());
    t.insert("fit_rms_mm".into(), fit.rms_mm.into());
    doc.insert("turntable".into(), toml::Value::Table(t));
    let text = toml::to_string(&doc)
        .map_err(|source| MergeError::RigFileEncode { path: path.to_path_buf(), source })?;
    let tmp = crate::cloud::temp_sibling(path);
    let written = std::fs::File::create_new(&tmp)
        .and_then(|mut f| {
            std::io::Write::write_all(&mut f, text.as_bytes()).and_then(|()| f.sync_all())
        })
        .and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written.map_err(io)
}

/// Reads the views of a scan folder: every complete `angle_NNN/view.ply`, with its angle.
pub fn read_scan(dir: &Path) -> Result<Vec<(f64, View)>, MergeError> {
    let io = |source| MergeError::Io { path: dir.to_path_buf(), source };
    let mut views = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(deg) = name.strip_prefix("angle_").and_then(|n| n.parse::<f64>().ok()) else {
            continue;
        };
        let ply = entry.path().join("view.ply");
        if ply.is_file() {
            views.push((deg, crate::cloud::read_ply(&ply)?));
        }
    }
    views.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(views)
}
