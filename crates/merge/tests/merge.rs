//! Multi-angle merging on a synthetic turntable: a box (closed object, not symmetric about the
//! axis) seen by a camera looking down 20°, each view sampled on the faces the camera sees with
//! noise along the ray; truth is the analytic box. Axis calibration from a sphere target scanned
//! the same way; the scan loop with the controller simulator on a pty, interrupted and resumed.

use fringe_merge::{
    AnglePlan, Axis, MergeOptions, Vec3, View, calibrate_axis, cloud, fit_sphere, merge_views,
    run_multi_angle,
};
use fringe_rig::turntable::{SimController, SimOptions, Turntable};
use nalgebra::{Matrix3, Rotation3, Unit};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

const SIGMA_MM: f64 = 0.05;
const SPACING_MM: f64 = 0.7;

/// Centre of the table top, camera frame, mm.
const TABLE: [f64; 3] = [3.0, 1.0, 400.0];

/// The true rig: axis through the table centre, tilted 20° (the camera looks down on it).
fn true_axis() -> Axis {
    let a = 20f64.to_radians();
    Axis::new(Vec3::from(TABLE), Vec3::new(0.0, -a.cos(), -a.sin()))
}

/// Table frame → camera frame at table angle `deg`.
fn table_to_camera(axis: &Axis, deg: f64) -> (Matrix3<f64>, Vec3) {
    let up = axis.dir;
    let u = up.cross(&Vec3::z()).normalize();
    let w = u.cross(&up);
    let m = Matrix3::from_columns(&[u, up, w]);
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(up), deg.to_radians()).into_inner();
    let table = Vec3::from(TABLE);
    // The table centre lies on the axis.
    assert!(Axis::new(table, up).error_to(axis).1 < 1e-9);
    (r * m, table)
}

/// The box, in table coordinates: centre off the axis, turned 17° on the table.
struct BoxObject {
    centre: Vec3,
    half: Vec3,
    turn: Matrix3<f64>,
}

fn object() -> BoxObject {
    BoxObject {
        centre: Vec3::new(6.0, 25.0, -4.0),
        half: Vec3::new(30.0, 20.0, 22.0),
        turn: Rotation3::from_axis_angle(&Vec3::y_axis(), 17f64.to_radians()).into_inner(),
    }
}

impl BoxObject {
    /// Surface samples `(point, outward normal)` in table coordinates; the bottom face (on
    /// the table) is left out.
    fn samples(&self, step: f64) -> Vec<(Vec3, Vec3)> {
        let mut out = Vec::new();
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                if axis == 1 && sign < 0.0 {
                    continue;
                }
                let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
                let (ni, nj) =
                    ((2.0 * self.half[i] / step) as i64, (2.0 * self.half[j] / step) as i64);
                for a in 0..=ni {
                    for b in 0..=nj {
                        let mut p = Vec3::zeros();
                        p[axis] = sign * self.half[axis];
                        p[i] = -self.half[i] + a as f64 * step;
                        p[j] = -self.half[j] + b as f64 * step;
                        let mut n = Vec3::zeros();
                        n[axis] = sign;
                        out.push((self.centre + self.turn * p, self.turn * n));
                    }
                }
            }
        }
        out
    }

    /// Distance of table-frame point `p` to the box surface.
    fn distance(&self, p: &Vec3) -> f64 {
        let l = self.turn.transpose() * (p - self.centre);
        let q = l.abs() - self.half;
        let outside = q.sup(&Vec3::zeros()).norm();
        (outside + q.max().min(0.0)).abs()
    }
}

/// One view at table angle `deg`: visible samples, noise along the camera ray growing with
/// the incidence angle, quality = cos(incidence).
fn view_of(samples: &[(Vec3, Vec3)], axis: &Axis, deg: f64, seed: u64) -> View {
    let (m, t) = table_to_camera(axis, deg);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut pts, mut q) = (Vec::new(), Vec::new());
    for (p, n) in samples {
        let (pc, nc) = (m * p + t, m * n);
        let ray = pc.normalize();
        let cos = -nc.dot(&ray);
        if cos < 0.15 {
            continue;
        }
        let noise = Normal::new(0.0, SIGMA_MM / cos).unwrap().sample(&mut rng);
        // A little jitter in the sampling too, like pixels landing anywhere on the surface.
        let jitter = Vec3::new(rng.random_range(-0.2..0.2), 0.0, rng.random_range(-0.2..0.2));
        let jitter = jitter - nc * jitter.dot(&nc);
        pts.push(pc + jitter + ray * noise);
        q.push(cos);
    }
    View::from_points(pts, q, 12)
}

fn sphere_view(centre_tab: Vec3, radius: f64, axis: &Axis, deg: f64, seed: u64) -> Vec<Vec3> {
    let mut samples = Vec::new();
    let n = 60;
    for a in 0..n {
        for b in 0..2 * n {
            let th = std::f64::consts::PI * (a as f64 + 0.5) / n as f64;
            let ph = std::f64::consts::PI * b as f64 / n as f64;
            let nrm = Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            samples.push((centre_tab + nrm * radius, nrm));
        }
    }
    view_of(&samples, axis, deg, seed).points
}

fn calibrated_axis() -> (Axis, f64, f64) {
    let truth = true_axis();
    let centre = Vec3::new(40.0, 30.0, 10.0);
    let centres: Vec<(f64, Vec3)> = (0..8)
        .map(|k| {
            let deg = 45.0 * k as f64;
            (deg, fit_sphere(&sphere_view(centre, 12.5, &truth, deg, 100 + k)).unwrap().0)
        })
        .collect();
    let fit = calibrate_axis(&centres).unwrap();
    let (deg_err, mm_err) = truth.error_to(&fit.axis);
    (fit.axis, deg_err, mm_err)
}

#[test]
fn axis_calibration_from_a_sphere_recovers_the_axis() {
    let (_, deg_err, mm_err) = calibrated_axis();
    println!("axis calibration error: direction {deg_err:.4}°, position {mm_err:.4} mm");
    assert!(deg_err < 0.05, "{deg_err}°");
    assert!(mm_err < 0.05, "{mm_err} mm");
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = values.fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
    (s / n as f64).sqrt()
}

#[test]
fn eight_views_merge_within_the_single_view_error_and_cover_the_visible_surface() {
    let truth_axis = true_axis();
    let (axis, deg_err, mm_err) = calibrated_axis();
    let obj = object();
    let samples = obj.samples(SPACING_MM);
    let views: Vec<(f64, View)> = (0..8)
        .map(|k| (45.0 * k as f64, view_of(&samples, &truth_axis, 45.0 * k as f64, k)))
        .collect();
    // Truth of each view: back to table coordinates through the true axis.
    let (m0, t0) = table_to_camera(&truth_axis, 0.0);
    let to_table = |p: &Vec3| m0.transpose() * (p - t0);
    let single = {
        let (m, t) = table_to_camera(&truth_axis, 45.0);
        rms(views[1].1.points.iter().map(|p| obj.distance(&(m.transpose() * (p - t)))))
    };
    let opts = MergeOptions { icp_rounds: 2, ..MergeOptions::default() };
    let merged = merge_views(&views, &axis, &opts);
    let merged_rms = rms(merged.points.iter().map(|p| obj.distance(&to_table(p))));
    // Coverage of the surface the camera sees from its elevation (all but the bottom face).
    let truth_pts: Vec<Vec3> = obj.samples(1.0).iter().map(|(p, _)| m0 * p + t0).collect();
    let kd = cloud::tree(&merged.points);
    let covered = truth_pts
        .iter()
        .filter(|p| kd.nearest_one::<kiddo::SquaredEuclidean>(&[p.x, p.y, p.z]).distance < 1.0)
        .count() as f64
        / truth_pts.len() as f64;
    println!(
        "axis error {deg_err:.4}° {mm_err:.4} mm; single view RMS {single:.4} mm; merged RMS \
         {merged_rms:.4} mm ({} points); coverage {:.2}%",
        merged.len(),
        100.0 * covered
    );
    assert!(merged_rms <= 1.5 * single, "merged {merged_rms} vs single {single}");
    assert!(covered >= 0.95, "coverage {covered}");
    // Without the axis (views left where the camera saw them) the merge is far off: the
    // check above can fail.
    let unaligned =
        merge_views(&views, &Axis::new(truth_axis.point, Vec3::x()), &MergeOptions::default());
    let bad = rms(unaligned.points.iter().map(|p| obj.distance(&to_table(p))));
    assert!(bad > 10.0 * single, "{bad}");
}

#[test]
fn icp_repairs_a_poorly_calibrated_axis() {
    let truth_axis = true_axis();
    let obj = object();
    let samples = obj.samples(1.0);
    let views: Vec<(f64, View)> = (0..8)
        .map(|k| (45.0 * k as f64, view_of(&samples, &truth_axis, 45.0 * k as f64, 50 + k)))
        .collect();
    let (m0, t0) = table_to_camera(&truth_axis, 0.0);
    let err_of =
        |v: &View| rms(v.points.iter().map(|p| obj.distance(&(m0.transpose() * (p - t0)))));
    // Axis 0.3° off and 0.5 mm aside.
    let tilt = Rotation3::from_axis_angle(&Vec3::x_axis(), 0.3f64.to_radians());
    let wrong = Axis::new(truth_axis.point + Vec3::new(0.5, 0.0, 0.0), tilt * truth_axis.dir);
    let raw = err_of(&merge_views(&views, &wrong, &MergeOptions::default()));
    let opts = MergeOptions { icp_rounds: 2, ..MergeOptions::default() };
    let refined = err_of(&merge_views(&views, &wrong, &opts));
    println!("poor axis: merged RMS {raw:.4} mm without ICP, {refined:.4} mm with");
    assert!(raw > 0.15, "{raw}");
    assert!(refined < 0.1, "{refined}");
}

#[test]
fn scan_loop_keeps_angle_folders_and_resumes_after_interruption() {
    let dir = tempfile::tempdir().unwrap();
    let axis = true_axis();
    let obj = object();
    let samples = obj.samples(2.0);
    let plan = AnglePlan::count(4).unwrap();
    assert_eq!(plan.angles_deg, [0.0, 90.0, 180.0, 270.0]);
    assert_eq!(AnglePlan::step(45.0).unwrap().angles_deg.len(), 8);
    assert!(AnglePlan::count(0).is_err());
    let (sim, mut table) = SimController::spawn(SimOptions::default()).unwrap();
    table.home().unwrap();
    let opts = MergeOptions::default();
    // First run: the capture fails at 180° (a cable pulled).
    let err = run_multi_angle(dir.path(), &plan, &mut table, &axis, &opts, |deg, _| {
        if deg == 180.0 {
            Err("camera lost".to_string())
        } else {
            Ok(view_of(&samples, &axis, deg, 1))
        }
    })
    .unwrap_err();
    assert!(err.to_string().contains("180"), "{err}");
    assert!(dir.path().join("angle_090/view.ply").is_file());
    assert!(dir.path().join("angle_180.partial").is_dir());
    // Second run: 0° and 90° are taken from their folders; the table is at each angle when
    // its view is captured.
    let spr = table.status().unwrap().steps_per_rev as f64;
    let edge = sim.true_steps() - table.status().unwrap().position_steps;
    let summary = run_multi_angle(dir.path(), &plan, &mut table, &axis, &opts, |deg, _| {
        let at = (sim.true_steps() - edge) as f64 * 360.0 / spr;
        assert!((at.rem_euclid(360.0) - deg).abs() < 0.05, "table at {at}, capturing {deg}");
        Ok::<_, String>(view_of(&samples, &axis, deg, 1))
    })
    .unwrap();
    assert_eq!(summary.resumed, [0.0, 90.0]);
    assert_eq!(summary.captured, [180.0, 270.0]);
    assert!(!dir.path().join("angle_180.partial").exists());
    let back = cloud::read_ply(&summary.merged).unwrap();
    assert_eq!(back.len(), summary.merged_points);
    assert!(back.len() > 1000);
}

#[test]
fn axis_calibration_from_cluttered_scan_folders_is_stored_in_rig_toml() {
    let dir = tempfile::tempdir().unwrap();
    let truth = true_axis();
    let (m0, t0) = table_to_camera(&truth, 0.0);
    for k in 0..6 {
        let deg = 60.0 * k as f64;
        let mut v = View {
            points: sphere_view(Vec3::new(40.0, 30.0, 10.0), 12.5, &truth, deg, 7 + k),
            ..View::default()
        };
        // The table top around it, seen in every view.
        for i in -40..40 {
            for j in -40..40 {
                v.points.push(m0 * Vec3::new(i as f64 * 1.5, 0.0, j as f64 * 1.5) + t0);
            }
        }
        v.normals = vec![Vec3::z(); v.points.len()];
        v.quality = vec![1.0; v.points.len()];
        let folder = dir.path().join(AnglePlan::folder(deg));
        std::fs::create_dir_all(&folder).unwrap();
        cloud::write_ply(&folder.join("view.ply"), &v).unwrap();
    }
    let views = fringe_merge::read_scan(dir.path()).unwrap();
    assert_eq!(views.len(), 6);
    let fit = fringe_merge::calibrate_from_views(&views, Some(12.5), 0.3).unwrap();
    let (deg_err, mm_err) = truth.error_to(&fit.axis);
    println!("cluttered sphere scan: axis error {deg_err:.4}°, {mm_err:.4} mm");
    assert!(deg_err < 0.1 && mm_err < 0.1, "{deg_err}° {mm_err} mm");
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, "[camera]\nwidth = 1280\n").unwrap();
    fringe_merge::store_axis(&rig, &fit).unwrap();
    let back: toml::Table = std::fs::read_to_string(&rig).unwrap().parse().unwrap();
    assert_eq!(back["camera"]["width"].as_integer(), Some(1280));
    let dir_z = back["turntable"]["axis_dir"][2].as_float().unwrap();
    assert!((dir_z - fit.axis.dir.z).abs() < 1e-12);
}

/// A PLY whose header promises more vertices than the file holds, one whose header never
/// ends, and a FIFO are refused before anything is allocated or read for ever.
#[test]
fn damaged_ply_files_are_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let header = "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n\
                  property float x\nproperty float y\nproperty float z\nproperty float nx\n\
                  property float ny\nproperty float nz\nproperty float quality\nend_header\n";
    let big = dir.path().join("big.ply");
    std::fs::write(&big, format!("{header}{}", "\0".repeat(56))).unwrap();
    let e = cloud::read_ply(&big).unwrap_err().to_string();
    assert!(e.contains("2000000000 vertices") && e.contains("the file has"), "{e}");
    let endless = dir.path().join("endless.ply");
    std::fs::write(&endless, vec![b'x'; 100_000]).unwrap();
    let e = cloud::read_ply(&endless).unwrap_err().to_string();
    assert!(e.contains("no end_header line in the first 65536 bytes"), "{e}");
    let fifo = dir.path().join("fifo.ply");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let e = cloud::read_ply(&fifo).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
}
