//! The lines `fringe bench` prints: a table for people, or one JSON object per line for
//! scripts (the field names are part of the command's output format).

use serde_json::{Value, json};

use crate::compare::{self, NoiseRow, SpeedRatio};
use crate::numpy::PeerRow;
use crate::{FLOOR_CASE, Row};

/// How a run's lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lines {
    /// JSON Lines instead of a table.
    pub json: bool,
    /// Camera image size (width, height).
    pub size: (usize, usize),
    /// Timed runs per case.
    pub repeat: usize,
    /// Worker threads of the run.
    pub threads: usize,
}

/// `x` rounded to three decimals (the JSON figures).
fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

impl Lines {
    /// One case: a JSON object, or a table line plus a peak-RSS/peer line where it has one.
    pub fn row(&self, r: &Row) -> String {
        let (w, h) = self.size;
        if self.json {
            let mut line = json!({
                "name": r.name, "width": w, "height": h, "frames": r.frames,
                "median_ms": round3(r.median_ms), "min_ms": round3(r.min_ms),
                "max_ms": round3(r.max_ms), "repeat": self.repeat, "threads": self.threads,
                "input_bytes": r.input_bytes, "output_bytes": r.output_bytes,
                "floor_case": FLOOR_CASE, "memory_floor_ms": round3(r.memory_floor_ms),
                "ratio_to_floor": round3(r.ratio_to_floor), "peak_rss_bytes": r.peak_rss_bytes,
            });
            if let Some((peer, ratio)) = &r.peer {
                line["peer_case"] = peer.as_str().into();
                line["ratio_to_peer"] = round3(*ratio).into();
            }
            return line.to_string();
        }
        let mut text = format!(
            "{:<34} {:>2} frames  median {:>8.2} ms  (min {:.2}, max {:.2})  {:.2}x memory floor ({:.1} ms)",
            r.name, r.frames, r.median_ms, r.min_ms, r.max_ms, r.ratio_to_floor, r.memory_floor_ms
        );
        let peak = r.peak_rss_bytes.map_or("unavailable".into(), |b| format!("{} MB", b >> 20));
        match &r.peer {
            Some((peer, ratio)) => {
                text += &format!("\n{:<34} peak RSS {peak}, {ratio:.2}x {peer}", "")
            }
            None if r.name.starts_with("reconstruct-") => {
                text += &format!("\n{:<34} peak RSS {peak}", "")
            }
            None => {}
        }
        text
    }

    /// One NumPy peer: its timing and our case's speed-up over it, or why it could not run.
    pub fn peer(&self, r: &PeerRow) -> String {
        let (w, h) = self.size;
        let (p, speedup) = (r.peer, r.speedup().map(round3));
        let mut line = json!({
            "name": p.name, "width": w, "height": h, "frames": p.frames,
            "repeat": self.repeat, "available": r.timing.is_ok(), "ours": p.ours,
        });
        match (&r.timing, self.json) {
            (Ok([min, med, max]), true) => {
                line["median_ms"] = round3(*med).into();
                line["min_ms"] = round3(*min).into();
                line["max_ms"] = round3(*max).into();
                line["ours_median_ms"] = r.ours_median_ms.map(round3).into();
                line["speedup"] = speedup.into();
                line["goal_speedup"] = p.goal_speedup.into();
                line.to_string()
            }
            (Ok([min, med, max]), false) => format!(
                "{:<34} {:>2} frames  median {med:>8.2} ms  (min {min:.2}, max {max:.2})  {}",
                p.name,
                p.frames,
                speedup.map_or_else(
                    || format!("({} did not run)", p.ours),
                    |s| format!("{} is {s:.1}x faster (goal >= {}x)", p.ours, p.goal_speedup)
                )
            ),
            (Err(e), true) => {
                line["reason"] = e.to_string().into();
                line.to_string()
            }
            (Err(e), false) => format!("{:<34} unavailable: {e}", p.name),
        }
    }

    /// The fused/heterodyne speed ratio, and for the table the heading of the noise rows.
    pub fn speed(&self, s: &SpeedRatio) -> String {
        let (w, h) = (s.width, s.height);
        let (mh, mf) = (s.heterodyne_median_ms, s.fused_median_ms);
        if self.json {
            return json!({"name": "fused-vs-heterodyne", "width": w, "height": h, "frames": 12,
                "heterodyne_median_ms": mh, "fused_median_ms": mf, "ratio": s.ratio()})
            .to_string();
        }
        let (cw, ch) = compare::CAMERA;
        format!(
            "fused vs heterodyne ({w}x{h}, 12 frames): heterodyne {mh:.2} ms, fused {mf:.2} ms, ratio {:.2}\n\
             \nFTP vs four-step three-frequency (73/64/56), demo object, {cw}x{ch} camera\n\
             {:>6}  {:>12} {:>9}  {:>14} {:>9}  {:>12}",
            s.ratio(),
            "sigma",
            "FTP rms rad",
            "FTP wrong",
            "4-step het rms",
            "het wrong",
            "fused rms"
        )
    }

    /// One noise level of the FTP vs phase-shift comparison.
    pub fn noise(&self, r: &NoiseRow) -> String {
        let (ftp_rms, ftp_wrong) = (r.ftp.rms_phase_error_rad, r.ftp.wrong_order_fraction);
        let (het_rms, het_wrong) =
            (r.heterodyne.rms_phase_error_rad, r.heterodyne.wrong_order_fraction);
        let (fused_rms, sigma) = (r.fused.rms_phase_error_rad, r.sigma);
        if !self.json {
            let (fw, hw) = (100.0 * ftp_wrong, 100.0 * het_wrong);
            return format!(
                "{sigma:>6}  {ftp_rms:>12.4} {fw:>8.3}%  {het_rms:>14.4} {hw:>8.3}%  {fused_rms:>12.4}"
            );
        }
        let (cw, ch) = compare::CAMERA;
        let line: Value = json!({"name": "compare-ftp-vs-phase-shift", "sigma": sigma,
            "width": cw, "height": ch, "ftp_rms_rad": ftp_rms, "ftp_wrong_fraction": ftp_wrong,
            "phase_shift_rms_rad": het_rms, "phase_shift_wrong_fraction": het_wrong,
            "fused_rms_rad": fused_rms});
        line.to_string()
    }
}
