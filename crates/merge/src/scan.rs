//! The multi-angle scan: for each table angle rotate, settle, capture and reconstruct (a step
//! the caller supplies), keep the view as `DIR/angle_NNN/`, then merge into `DIR/merged.ply`.
//!
//! Each angle is captured into `DIR/angle_NNN.partial/` and renamed to `DIR/angle_NNN/` once
//! its `view.ply` is written, so an angle folder is complete by construction: a run
//! interrupted anywhere resumes by skipping the complete folders and redoing the rest.

use std::path::{Path, PathBuf};

use fringe_rig::turntable::Turntable;

use crate::MergeError;
use crate::axis::Axis;
use crate::cloud::{View, read_ply, write_ply};
use crate::fuse::{FuseOptions, fuse};
use crate::icp::{IcpOptions, icp_point_to_plane};

/// The table angles of a scan.
#[derive(Debug, Clone, PartialEq)]
pub struct AnglePlan {
    /// Angles, degrees in `[0, 360)`, increasing.
    pub angles_deg: Vec<f64>,
}

impl AnglePlan {
    /// `count` angles evenly round the table (`--angles N`), 1..=360.
    pub fn count(count: u32) -> Result<Self, MergeError> {
        let (min, max) = (1, 360);
        if !(min..=max).contains(&count) {
            return Err(MergeError::AngleCount { count, min, max });
        }
        Self::step(360.0 / f64::from(count))
    }

    /// Angles `0, step, 2·step, …` below 360° (`--step-deg`), step in `[1, 360]`.
    pub fn step(step_deg: f64) -> Result<Self, MergeError> {
        let (min, max) = (1.0, 360.0);
        if !(min..=max).contains(&step_deg) {
            return Err(MergeError::AngleStep { step_deg, min, max });
        }
        let n = (360.0 / step_deg - 1e-9).floor() as usize + 1;
        Ok(Self { angles_deg: (0..n).map(|i| i as f64 * step_deg).collect() })
    }

    /// The folder name of `deg`: `angle_NNN` with the angle in whole degrees.
    pub fn folder(deg: f64) -> String {
        format!("angle_{:03}", deg.round() as i64)
    }
}

/// How views are merged.
#[derive(Debug, Clone, Copy, Default)]
pub struct MergeOptions {
    /// ICP settings (refining each view against the others).
    pub icp: IcpOptions,
    /// Rounds of ICP over all views (0: trust the axis alone).
    pub icp_rounds: usize,
    /// Fusion settings.
    pub fuse: FuseOptions,
}

/// What a scan did.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanSummary {
    /// Angles captured in this run.
    pub captured: Vec<f64>,
    /// Angles found complete from an earlier run.
    pub resumed: Vec<f64>,
    /// Points in the merged model.
    pub merged_points: usize,
    /// The merged model.
    pub merged: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> MergeError + '_ {
    move |source| MergeError::Io { path: path.to_path_buf(), source }
}

/// Runs the scan of `plan` into `dir`: for each angle without a complete folder, turns the
/// table there and calls `capture(angle, folder)` to capture and reconstruct one view into
/// `folder` (camera frame); then merges all views about `axis` into `dir/merged.ply`.
pub fn run_multi_angle<E: std::fmt::Display>(
    dir: &Path,
    plan: &AnglePlan,
    table: &mut dyn Turntable,
    axis: &Axis,
    opts: &MergeOptions,
    mut capture: impl FnMut(f64, &Path) -> Result<View, E>,
) -> Result<ScanSummary, MergeError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut views = Vec::new();
    let (mut captured, mut resumed) = (Vec::new(), Vec::new());
    for &deg in &plan.angles_deg {
        let done = dir.join(AnglePlan::folder(deg));
        if done.join("view.ply").is_file() {
            views.push((deg, read_ply(&done.join("view.ply"))?));
            resumed.push(deg);
            continue;
        }
        let partial = dir.join(format!("{}.partial", AnglePlan::folder(deg)));
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
        }
        std::fs::create_dir_all(&partial).map_err(io(&partial))?;
        table.goto_deg(deg)?;
        let view = capture(deg, &partial)
            .map_err(|e| MergeError::View { angle_deg: deg, message: e.to_string() })?;
        write_ply(&partial.join("view.ply"), &view)?;
        std::fs::rename(&partial, &done).map_err(io(&done))?;
        views.push((deg, view));
        captured.push(deg);
    }
    let merged = merge_views(&views, axis, opts);
    let path = dir.join("merged.ply");
    write_ply(&path, &merged)?;
    Ok(ScanSummary { captured, resumed, merged_points: merged.len(), merged: path })
}

/// Views `(table angle, camera-frame cloud)` brought into the 0° frame by `axis`, refined by
/// ICP, and fused. The first view stays fixed; in the first ICP round the others are registered
/// in order of their angle from it, each against the views already placed (so every view is
/// anchored to refined ones, not to the axis error of its neighbours); later rounds register
/// each view against all the others.
pub fn merge_views(views: &[(f64, View)], axis: &Axis, opts: &MergeOptions) -> View {
    let mut placed: Vec<View> = views
        .iter()
        .map(|(deg, v)| {
            let (r, t) = axis.to_reference(*deg);
            v.transformed(&r, &t)
        })
        .collect();
    if views.is_empty() {
        return View::default();
    }
    let from_first = |deg: f64| {
        let d = (deg - views[0].0).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let mut order: Vec<usize> = (1..views.len()).collect();
    order.sort_by(|&a, &b| from_first(views[a].0).total_cmp(&from_first(views[b].0)));
    for round in 0..opts.icp_rounds {
        let mut done = vec![0usize];
        for &i in &order {
            let partners: &[usize] = if round == 0 { &done } else { &[] };
            let target = union(&placed, |j| j != i && (round > 0 || partners.contains(&j)));
            let (r, t, _) = icp_point_to_plane(&placed[i], &target, &opts.icp);
            placed[i] = placed[i].transformed(&r, &t);
            done.push(i);
        }
    }
    fuse(&placed, &opts.fuse)
}

/// Most points of an ICP target: point-to-plane needs the surface, not every sample, and the
/// k-d tree build over the union dominates otherwise.
const MAX_TARGET: usize = 300_000;

fn union(views: &[View], keep: impl Fn(usize) -> bool) -> View {
    let total: usize =
        views.iter().enumerate().filter(|(j, _)| keep(*j)).map(|(_, v)| v.len()).sum();
    let stride = total.div_ceil(MAX_TARGET).max(1);
    let mut out = View::default();
    for (_, v) in views.iter().enumerate().filter(|(j, _)| keep(*j)) {
        out.points.extend(v.points.iter().step_by(stride));
        out.normals.extend(v.normals.iter().step_by(stride));
        out.quality.extend(v.quality.iter().step_by(stride));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_plans_out_of_range_name_the_value_and_the_limit() {
        let e = AnglePlan::count(361).unwrap_err();
        assert!(matches!(e, MergeError::AngleCount { count: 361, min: 1, max: 360 }), "{e:?}");
        assert_eq!(e.to_string(), "--angles 361 is out of range (1..=360)");
        let e = AnglePlan::step(0.5).unwrap_err();
        assert!(matches!(e, MergeError::AngleStep { step_deg: 0.5, .. }), "{e:?}");
        assert!(matches!(AnglePlan::step(f64::NAN), Err(MergeError::AngleStep { .. })));
        assert_eq!(AnglePlan::count(360).unwrap().angles_deg.len(), 360);
    }
}
