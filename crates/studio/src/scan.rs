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
use fringe_recon::manifest::{Manifest, PanelEntry};
use fringe_recon::pipeline::{Progress, ReconstructSummary};
use fringe_recon::rig::Rig;
use fringe_sim::eval::STRONG_MODULATION;
use serde::{Deserialize, Serialize};

use crate::error::StudioError;
use crate::method::{Method, reconstruct};

/// Manifest of a scan folder.
pub const SCAN_FILE: &str = "scan.json";

/// `scan.json`, written last into a scan folder: what was scanned and how it came out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanManifest {
    /// Seconds since the Unix epoch when the scan finished.
    pub created_unix: u64,
    /// `capture` (the scan's own folder) or the path of the capture folder reconstructed.
    pub capture: String,
    /// The reconstruction asked for.
    pub method: Method,
    /// Map width, pixels.
    pub width: usize,
    /// Map height, pixels.
    pub height: usize,
    /// The phase method that ran (`phase-shift`, `ftp`).
    pub decoder: String,
    /// The unwrapping that ran.
    pub unwrap: String,
    /// Fraction of valid pixels.
    pub valid_fraction: f64,
    /// Triangulated points.
    pub points: usize,
    /// Warnings of the reconstruction.
    pub warnings: Vec<String>,
    /// Errors against the simulator's truth (simulated captures only).
    pub truth: Option<TruthErrors>,
}

/// Errors of a scan against the truth of its simulated capture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthErrors {
    /// RMS phase error over the compared pixels, radians.
    pub rms_phase_error_rad: f64,
    /// RMS depth error, mm (with a rig).
    pub rms_depth_error_mm: Option<f64>,
    /// Share of the compared pixels with a wrong fringe order.
    pub wrong_order_fraction: f64,
    /// The phase error the noise alone explains, radians.
    pub theory_rms_phase_rad: f64,
}

/// One entry of the scan history.
#[derive(Debug, Clone, Serialize)]
pub struct ScanRecord {
    /// Folder name under the scans folder.
    pub name: String,
    /// The scan manifest.
    pub scan: ScanManifest,
    /// Its maps, in reading order (see [`panels`]).
    pub panels: Vec<PanelEntry>,
}

/// Reads the `scan.json` of scan folder `dir` (`None`: absent or not a scan manifest).
fn read_manifest(dir: &Path) -> Option<ScanManifest> {
    let text = fringe_recon::io::safe_read::read_text(&dir.join(SCAN_FILE)).ok()?;
    serde_json::from_str(&text).ok()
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
            let scan = read_manifest(&e.path())?;
            Some(ScanRecord { name, scan, panels: panels(&e.path()) })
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
) -> Result<(String, ReconstructSummary, Option<TruthErrors>), StudioError> {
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
    let manifest = ScanManifest {
        created_unix: created,
        capture: capture_dir,
        method: method.clone(),
        width: summary.width,
        height: summary.height,
        decoder: summary.method.clone(),
        unwrap: summary.unwrap.clone(),
        valid_fraction: summary.valid_fraction,
        points: summary.points,
        warnings: summary.warnings.clone(),
        truth,
    };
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
) -> Result<(String, ReconstructSummary, Option<TruthErrors>), StudioError> {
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

/// Errors against the truth of a simulated capture (`None` for a capture without `truth/`),
/// measured by the simulator's evaluator after the reconstruction, never inside it.
fn evaluation(recon_dir: &Path, capture_dir: &Path) -> Option<TruthErrors> {
    if !capture_dir.join("truth").is_dir() {
        return None;
    }
    let e = fringe_sim::eval::evaluate(recon_dir, capture_dir, STRONG_MODULATION).ok()?;
    Some(TruthErrors {
        rms_phase_error_rad: e.all.rms_phase_error_rad,
        rms_depth_error_mm: e.all.rms_depth_error_mm,
        wrong_order_fraction: e.all.wrong_order_fraction,
        theory_rms_phase_rad: e.all.theory_rms_phase_rad,
    })
}

/// The capture folder of scan folder `scan_dir` (from its manifest).
pub fn capture_dir(scan_dir: &Path) -> PathBuf {
    match read_manifest(scan_dir).as_ref().map(|m| m.capture.as_str()) {
        Some("capture") | None => scan_dir.join("capture"),
        Some(other) => PathBuf::from(other),
    }
}

/// The panels (maps in reading order) of a scan: its phase, modulation and depth, then the
/// maps its reconstruction manifest lists (paths relative to the scan folder).
pub fn panels(scan_dir: &Path) -> Vec<PanelEntry> {
    let recon = scan_dir.join("reconstruction");
    let mut list = vec![
        PanelEntry::new(
            "reconstruction/phase.npy",
            "unwrapped_phase",
            "Unwrapped phase",
            "eqs. 15, 23, 25",
        ),
        PanelEntry::new(
            "reconstruction/modulation.npy",
            "modulation",
            "Modulation B",
            "B of eq. 9",
        ),
    ];
    if recon.join("depth.npy").is_file() {
        list.push(PanelEntry::new(
            "reconstruction/depth.npy",
            "height",
            "Height above the reference plane",
            "Fig. 4 (triangulation)",
        ));
    }
    let listed = Manifest::load(&recon).map(|m| m.panels).unwrap_or_default();
    list.extend(listed.into_iter().map(|mut p| {
        p.file = format!("reconstruction/{}", p.file);
        p
    }));
    list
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
        ply::decode(&bytes).map_err(|e| StudioError::io(&path, std::io::Error::other(e)))?;
    let step = points.len().div_ceil(max_points.max(1)).max(1);
    let mut out = Vec::with_capacity(4 * points.len() / step + 4);
    for p in points.iter().step_by(step) {
        out.extend_from_slice(&[p.xyz[0], p.xyz[1], p.xyz[2], p.quality]);
    }
    Ok((out.len() / 4, out))
}
