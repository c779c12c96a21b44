//! Scans on disk: one folder per scan under the scans folder, and the history read from them.
//!
//! ```text
//! SCANS/scan-0007/capture/          the frames (simulated rig: written by the simulator)
//! SCANS/scan-0007/reconstruction/   the output folder of `fringe reconstruct`
//! SCANS/scan-0007/scan.json         what was scanned and how, written last
//! ```
//!
//! A scan is built under a hidden name (`.scan-0007.partial`) and renamed when complete, so an
//! interrupted scan never shows in the history; nothing is kept only in the browser.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use fringe_recon::io::{npy, ply};
use fringe_recon::pipeline::{MANIFEST_FILE, Progress, ReconstructSummary};
use fringe_recon::rig::Rig;
use serde::Serialize;
use serde_json::{Value, json};

use crate::error::StudioError;
use crate::method::{Method, reconstruct};

/// Manifest of a scan folder.
pub const SCAN_FILE: &str = "scan.json";

/// One entry of the scan history.
#[derive(Debug, Clone, Serialize)]
pub struct ScanRecord {
    /// Folder name under the scans folder.
    pub name: String,
    /// The scan manifest.
    pub scan: Value,
    /// Its maps, in reading order (see [`panels`]).
    pub panels: Value,
}

/// Lists the complete scans, newest first.
pub fn history(scans: &Path) -> Vec<ScanRecord> {
    let Ok(rd) = std::fs::read_dir(scans) else { return Vec::new() };
    let mut out: Vec<ScanRecord> = rd
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            if name.starts_with('.') {
                return None;
            }
            let text = std::fs::read_to_string(e.path().join(SCAN_FILE)).ok()?;
            let panels = panels(&e.path());
            Some(ScanRecord { name, scan: serde_json::from_str(&text).ok()?, panels })
        })
        .collect();
    out.sort_by(|a, b| b.name.cmp(&a.name));
    out
}

/// The next free scan name (`scan-0001`, `scan-0002`, …).
pub fn next_name(scans: &Path) -> String {
    let max = std::fs::read_dir(scans)
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    let n = e.file_name().into_string().ok()?;
                    let n = n.trim_start_matches('.').trim_end_matches(".partial").to_owned();
                    n.strip_prefix("scan-")?.parse::<u32>().ok()
                })
                .max()
                .unwrap_or(0)
        })
        .unwrap_or(0);
    format!("scan-{:04}", max + 1)
}

/// Where the frames of a scan come from.
pub enum Capture<'a> {
    /// Render them on the simulated rig.
    Simulated(&'a fringe_sim::Simulator),
    /// Reconstruct an existing capture folder (read only).
    Folder(&'a Path),
}

/// Runs one scan into a new folder of `scans`; returns its name and the summary.
pub fn run(
    scans: &Path,
    capture: Capture<'_>,
    method: &Method,
    progress: &mut dyn Progress,
) -> Result<(String, ReconstructSummary, Option<Value>), StudioError> {
    let name = next_name(scans);
    let partial = scans.join(format!(".{name}.partial"));
    let _ = std::fs::remove_dir_all(&partial);
    std::fs::create_dir_all(&partial).map_err(|e| StudioError::io(&partial, e))?;
    let result = fill(&partial, capture, method, progress);
    let (capture_dir, summary, truth) = match result {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&partial);
            return Err(e);
        }
    };
    let created = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let manifest = json!({
        "created_unix": created,
        "capture": capture_dir,
        "method": method,
        "width": summary.width,
        "height": summary.height,
        "decoder": summary.method,
        "unwrap": summary.unwrap,
        "valid_fraction": summary.valid_fraction,
        "points": summary.points,
        "warnings": summary.warnings,
        "truth": truth,
    });
    let path = partial.join(SCAN_FILE);
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    fringe_recon::io::atomic_write(&path, text.as_bytes())
        .map_err(|e| StudioError::io(&path, e))?;
    let done = scans.join(&name);
    std::fs::rename(&partial, &done).map_err(|e| StudioError::io(&done, e))?;
    Ok((name, summary, truth))
}

fn fill(
    dir: &Path,
    capture: Capture<'_>,
    method: &Method,
    progress: &mut dyn Progress,
) -> Result<(String, ReconstructSummary, Option<Value>), StudioError> {
    let (capture_dir, shown) = match capture {
        Capture::Simulated(sim) => {
            progress.stage("capturing", 1);
            let c = dir.join("capture");
            sim.write_capture(&c)?;
            progress.set(1);
            (c, "capture".to_owned())
        }
        Capture::Folder(p) => (p.to_owned(), p.display().to_string()),
    };
    let recon_dir = dir.join("reconstruction");
    let summary = reconstruct(&capture_dir, &recon_dir, method, progress)?;
    Ok((shown, summary, evaluation(&recon_dir, &capture_dir)))
}

/// Pixels whose true modulation is at least this many grey levels count as strongly lit (as
/// in `fringe demo`).
const STRONG_MODULATION: f64 = 60.0;

/// Errors against the truth of a simulated capture (`None` for a capture without `truth/`),
/// measured by the simulator's evaluator after the reconstruction, never inside it.
fn evaluation(recon_dir: &Path, capture_dir: &Path) -> Option<Value> {
    if !capture_dir.join("truth").is_dir() {
        return None;
    }
    let e = fringe_sim::eval::evaluate(recon_dir, capture_dir, STRONG_MODULATION).ok()?;
    Some(json!({
        "rms_phase_error_rad": e.all.rms_phase_error_rad,
        "rms_depth_error_mm": e.all.rms_depth_error_mm,
        "wrong_order_fraction": e.all.wrong_order_fraction,
        "theory_rms_phase_rad": e.all.theory_rms_phase_rad,
    }))
}

/// The capture folder of scan folder `scan_dir` (from its manifest).
pub fn capture_dir(scan_dir: &Path) -> PathBuf {
    let manifest: Option<Value> = std::fs::read_to_string(scan_dir.join(SCAN_FILE))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    match manifest.as_ref().and_then(|m| m["capture"].as_str()) {
        Some("capture") | None => scan_dir.join("capture"),
        Some(other) => PathBuf::from(other),
    }
}

/// The panels (maps in reading order) of a scan, from its reconstruction manifest.
pub fn panels(scan_dir: &Path) -> Value {
    let recon = scan_dir.join("reconstruction");
    let m: Value = std::fs::read_to_string(recon.join(MANIFEST_FILE))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let mut list = vec![
        json!({"file": "reconstruction/phase.npy", "kind": "unwrapped_phase", "title": "Unwrapped phase", "equation": "eqs. 15, 23, 25"}),
        json!({"file": "reconstruction/modulation.npy", "kind": "modulation", "title": "Modulation B", "equation": "B of eq. 9"}),
    ];
    if recon.join("depth.npy").is_file() {
        list.push(json!({"file": "reconstruction/depth.npy", "kind": "height", "title": "Height above the reference plane", "equation": "Fig. 4 (triangulation)"}));
    }
    if let Some(ps) = m["panels"].as_array() {
        for p in ps {
            let mut p = p.clone();
            if let Some(f) = p["file"].as_str() {
                p["file"] = Value::from(format!("reconstruction/{f}"));
            }
            list.push(p);
        }
    }
    Value::from(list)
}

/// A map of a scan for display: values subsampled to at most `max_width` columns.
pub struct Map {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Values (NaN invalid).
    pub data: Vec<f32>,
    /// Unit of the values.
    pub units: &'static str,
}

/// Loads `file` (a `.npy` inside scan folder `scan_dir`, already checked to be inside it).
/// Depth maps become heights above the rig's reference plane when the rig has one.
pub fn load_map(scan_dir: &Path, file: &Path, max_width: usize) -> Result<Map, StudioError> {
    if file.extension().and_then(|e| e.to_str()) != Some("npy") {
        return Err(StudioError::param("file", "only .npy maps can be shown"));
    }
    let (shape, mut data) = npy::read::<f32>(file)
        .map_err(|e| StudioError::io(file, std::io::Error::other(e.to_string())))?;
    let [h, w] = shape[..] else {
        return Err(StudioError::param("file", format!("{} is not a 2-D map", file.display())));
    };
    let mut units = "";
    if file.file_name().is_some_and(|n| n == "depth.npy") {
        units = "mm";
        let plane = Rig::load(&capture_dir(scan_dir).join("rig.toml"))
            .ok()
            .and_then(|r| r.reference_plane)
            .map(|p| p.distance_mm as f32);
        if let Some(d) = plane {
            data.iter_mut().for_each(|z| *z = d - *z);
        }
    } else if file.to_string_lossy().contains("phase") || file.to_string_lossy().contains("wrapped")
    {
        units = "rad";
    }
    let step = w.div_ceil(max_width.max(1)).max(1);
    let (sw, sh) = (w.div_ceil(step), h.div_ceil(step));
    let mut out = Vec::with_capacity(sw * sh);
    for y in (0..h).step_by(step) {
        for x in (0..w).step_by(step) {
            out.push(data[y * w + x]);
        }
    }
    Ok(Map { width: sw, height: sh, data: out, units })
}

/// The point cloud of a scan, at most `max_points` (evenly decimated), as x, y, z, quality.
pub fn load_cloud(scan_dir: &Path, max_points: usize) -> Result<(usize, Vec<f32>), StudioError> {
    let path = scan_dir.join("reconstruction/points.ply");
    let bytes = std::fs::read(&path).map_err(|e| StudioError::io(&path, e))?;
    let points =
        ply::decode(&bytes).map_err(|m| StudioError::io(&path, std::io::Error::other(m)))?;
    let step = points.len().div_ceil(max_points.max(1)).max(1);
    let mut out = Vec::with_capacity(4 * points.len() / step + 4);
    for p in points.iter().step_by(step) {
        out.extend_from_slice(&[p.xyz[0], p.xyz[1], p.xyz[2], p.quality]);
    }
    Ok((out.len() / 4, out))
}
