//! Times the merge of 8 synthetic views of a box sampled every 0.25 mm (about 200 000 points
//! a view, what a 1280×1024 camera sees of a 80 mm object): normals, ICP, fusion. `cargo run --release -p fringe-merge --example merge_timing`.

use std::time::Instant;

use fringe_merge::{Axis, MergeOptions, Vec3, View, merge_views};
use nalgebra::{Matrix3, Rotation3, Unit};

fn main() {
    let a = 20f64.to_radians();
    let table = Vec3::new(0.0, 0.0, 400.0);
    let axis = Axis::new(table, Vec3::new(0.0, -a.cos(), -a.sin()));
    let up = axis.dir;
    let u = up.cross(&Vec3::z()).normalize();
    let m = Matrix3::from_columns(&[u, up, u.cross(&up)]);
    let (half, step) = (Vec3::new(40.0, 30.0, 35.0), 0.25);
    let mut samples = Vec::new();
    for ax in 0..3 {
        for sign in [-1.0, 1.0] {
            if ax == 1 && sign < 0.0 {
                continue;
            }
            let (i, j) = ((ax + 1) % 3, (ax + 2) % 3);
            for p in 0..=(2.0 * half[i] / step) as i64 {
                for q in 0..=(2.0 * half[j] / step) as i64 {
                    let mut x = Vec3::new(0.0, 30.0, 0.0);
                    x[ax] += sign * half[ax];
                    x[i] += -half[i] + p as f64 * step;
                    x[j] += -half[j] + q as f64 * step;
                    let mut n = Vec3::zeros();
                    n[ax] = sign;
                    samples.push((x, n));
                }
            }
        }
    }
    let t0 = Instant::now();
    let views: Vec<(f64, View)> = (0..8)
        .map(|k| {
            let deg = 45.0 * f64::from(k);
            let r = Rotation3::from_axis_angle(&Unit::new_normalize(up), deg.to_radians());
            let rm = r.matrix() * m;
            let (mut pts, mut q) = (Vec::new(), Vec::new());
            for (p, n) in &samples {
                let (pc, nc) = (rm * p + table, rm * n);
                let cos = -nc.dot(&pc.normalize());
                if cos > 0.15 {
                    pts.push(pc);
                    q.push(cos);
                }
            }
            (deg, View::from_points(pts, q, 12))
        })
        .collect();
    let n: usize = views.iter().map(|v| v.1.len()).sum();
    println!("8 views, {n} points: sampling + normals {:.2} s", t0.elapsed().as_secs_f64());
    let t1 = Instant::now();
    let opts = MergeOptions { icp_rounds: 2, ..MergeOptions::default() };
    let merged = merge_views(&views, &axis, &opts);
    println!(
        "ICP (2 rounds) + fusion: {:.2} s, {} merged points",
        t1.elapsed().as_secs_f64(),
        merged.len()
    );
    let t2 = Instant::now();
    let merged0 = merge_views(&views, &axis, &MergeOptions::default());
    println!("fusion alone: {:.2} s, {} merged points", t2.elapsed().as_secs_f64(), merged0.len());
}
