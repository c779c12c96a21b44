//! Fusion of overlapping views: points binned in a voxel grid; inside a voxel, points whose
//! normals agree are averaged with their quality as weight (so the two sides of a thin wall
//! never mix), one output point per group.

use std::collections::HashMap;

use crate::Vec3;
use crate::cloud::View;

/// Fusion settings.
#[derive(Debug, Clone, Copy)]
pub struct FuseOptions {
    /// Voxel edge, mm (about the sampling step of one view).
    pub voxel: f64,
    /// Points join a group when their normal's cosine to its mean is at least this.
    pub normal_cos: f64,
}

impl Default for FuseOptions {
    fn default() -> Self {
        Self { voxel: 0.5, normal_cos: 0.5 }
    }
}

#[derive(Debug, Clone)]
struct Group {
    p: Vec3,
    n: Vec3,
    w: f64,
}

/// One quality-weighted cloud from `views` (all in the same frame).
pub fn fuse(views: &[View], opts: &FuseOptions) -> View {
    let mut cells: HashMap<(i64, i64, i64), Vec<Group>> = HashMap::new();
    for v in views {
        for i in 0..v.len() {
            let (p, n, w) = (v.points[i], v.normals[i], v.quality[i].max(1e-9));
            let key = (
                (p.x / opts.voxel).floor() as i64,
                (p.y / opts.voxel).floor() as i64,
                (p.z / opts.voxel).floor() as i64,
            );
            let groups = cells.entry(key).or_default();
            match groups.iter_mut().find(|g| g.n.normalize().dot(&n) >= opts.normal_cos) {
                Some(g) => {
                    g.p += p * w;
                    g.n += n * w;
                    g.w += w;
                }
                None => groups.push(Group { p: p * w, n: n * w, w }),
            }
        }
    }
    let mut keys: Vec<_> = cells.keys().copied().collect();
    keys.sort_unstable();
    let mut out = View::default();
    for k in keys {
        for g in &cells[&k] {
            out.points.push(g.p / g.w);
            out.normals.push(g.n.normalize());
            out.quality.push(g.w);
        }
    }
    out
}
