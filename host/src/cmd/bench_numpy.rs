//! The NumPy peer of `fringe bench`: the same 12-frame four-step three-frequency heterodyne
//! decode (73/64/56), vectorised in NumPy, on the same synthetic frames, timed in the same run,
//! so the speed-up over it is a ratio of one run, never a figure of another machine.
//!
//! It needs `python3` with NumPy on the `PATH` (`pip install numpy`); without them the bench
//! says the peer is unavailable and why, and goes on.

use std::io::Write;
use std::process::Command;

use anyhow::{Context, bail};
use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::synthetic_frames_u8;

/// Name of the peer in bench output.
pub const NUMPY_CASE: &str = "numpy-heterodyne";

/// The decode in NumPy: wrapped phases (eq. 10 for N = 4), modulation, the heterodyne chain
/// (eqs. 16–25) and the validity mask, all as whole-array operations in `float32`. It times
/// one warm-up and `repeat` runs itself (no interpreter start or file read in the figures)
/// and prints `min median max` in ms.
const SCRIPT: &str = r#"
import sys, time
import numpy as np
path, w, h, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
frames = np.fromfile(path, dtype=np.uint8).reshape(12, h, w)
TAU = np.float32(2 * np.pi)
R12, R1 = np.float32(9.0 / 1.0), np.float32(73.0 / 9.0)

def wrapped(i):
    x = frames[4 * i:4 * i + 4].astype(np.float32)
    c = x[0] - x[2]
    s = x[3] - x[1]
    ph = np.mod(np.arctan2(s, c), TAU)
    return ph, np.sqrt(c * c + s * s) * np.float32(0.5), x.max(axis=0)

def decode():
    (p1, b1, m1), (p2, b2, m2), (p3, b3, m3) = wrapped(0), wrapped(1), wrapped(2)
    p12 = np.mod(p1 - p2, TAU)
    p23 = np.mod(p2 - p3, TAU)
    p123 = np.mod(p12 - p23, TAU)
    k12 = np.round((R12 * p123 - p12) / TAU)
    u12 = p12 + TAU * k12
    k1 = np.round((R1 * u12 - p1) / TAU)
    mask = (np.minimum(np.minimum(b1, b2), b3) >= 5) & (np.maximum(np.maximum(m1, m2), m3) < 255)
    phase = np.where(mask, p1 + TAU * k1, np.float32(np.nan))
    return phase, b1, mask.astype(np.uint8) * np.uint8(255)

decode()
ms = []
for _ in range(repeat):
    t = time.perf_counter()
    decode()
    ms.append((time.perf_counter() - t) * 1e3)
ms.sort()
n = len(ms)
med = ms[n // 2] if n % 2 else 0.5 * (ms[n // 2 - 1] + ms[n // 2])
print(ms[0], med, ms[-1])
"#;

/// `[min, median, max]` ms of the NumPy decode of `w × h` frames, or why it could not run.
pub fn time_numpy(w: usize, h: usize, repeat: usize) -> anyhow::Result<[f64; 3]> {
    let frames = synthetic_frames_u8(&PatternSpec::dlp4500(&[73, 64, 56], 4), w, h);
    let path = std::env::temp_dir().join(format!("fringe-bench-numpy-{}.u8", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path)?);
        frames.iter().try_for_each(|f| file.write_all(f))?;
        file.flush()
    };
    let written = write().with_context(|| format!("writing the frames to {}", path.display()));
    drop(frames);
    let out = written.and_then(|()| {
        Command::new("python3")
            .arg("-c")
            .arg(SCRIPT)
            .arg(&path)
            .args([w.to_string(), h.to_string(), repeat.to_string()])
            .output()
            .context("python3 is not on the PATH")
    });
    let _ = std::fs::remove_file(&path);
    let out = out?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("no error output");
        bail!("python3 failed ({last}); the peer needs NumPy (pip install numpy)");
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text.split_whitespace().filter_map(|t| t.parse().ok()).collect();
    match v[..] {
        [min, med, max] => Ok([min, med, max]),
        _ => bail!("unexpected output of the NumPy peer: {text:?}"),
    }
}
