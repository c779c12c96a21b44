//! NumPy peers: the same work as one of our cases, vectorised in NumPy on the same synthetic
//! input and timed in the same run, so each speed-up is a ratio of one run, never a figure of
//! another machine.
//!
//! | peer | our case | what NumPy does |
//! |---|---|---|
//! | `numpy-heterodyne` | `phase-shift-heterodyne` | 12 frames (4 steps × 73/64/56) → wrapped phases, modulation, the heterodyne chain and the mask, whole-array `float32` |
//! | `numpy-ftp` | `ftp-one-frame` | `np.fft.rfft2` of one frame, a Hann window on the +1 lobe (found as the spectrum's peak), `ifft2` of the windowed half spectrum, `np.angle` |
//!
//! A peer needs `python3` with NumPy on the `PATH` (`pip install numpy`). Without them the
//! peer's row says it is unavailable and why ([`NumpyError`]), and the bench goes on. Each
//! script times one warm-up run and then the timed runs itself, so neither the interpreter's
//! start nor reading the input is in the figures.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::synthetic_frames_u8;

use crate::Options;

/// Why a NumPy peer could not be timed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NumpyError {
    /// `python3` could not be started.
    #[error("python3 is not on the PATH ({0}); the NumPy peers need python3 with NumPy")]
    NoPython(#[source] std::io::Error),
    /// `python3` runs but has no NumPy.
    #[error("python3 has no NumPy module (pip install numpy)")]
    NoNumpy,
    /// The peer's script failed; its last line of error output.
    #[error("the NumPy script failed: {0}")]
    Script(String),
    /// The script printed something other than three timings.
    #[error("unexpected output of the NumPy script: {0:?}")]
    Output(String),
    /// The input could not be written for the script.
    #[error("{path}: cannot write the peer's input: {source}")]
    Input {
        /// The temporary file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// One NumPy peer of one of our cases.
#[derive(Debug, Clone, Copy)]
pub struct Peer {
    /// Name in bench output (`numpy-…`).
    pub name: &'static str,
    /// The case of ours it does the work of.
    pub ours: &'static str,
    /// Input frames.
    pub frames: usize,
    /// How many times faster than the peer ours should be.
    pub goal_speedup: f64,
    /// The script: `argv` is `path width height repeat`; prints `min median max` in ms.
    script: &'static str,
    /// The input file's bytes for a `w × h` camera.
    input: fn(usize, usize) -> Vec<u8>,
}

/// Every peer.
pub const PEERS: [Peer; 2] = [
    Peer {
        name: "numpy-heterodyne",
        ours: crate::DEFAULT_DECODER_CASE,
        frames: 12,
        goal_speedup: 80.0,
        script: HETERODYNE,
        input: heterodyne_input,
    },
    Peer {
        name: "numpy-ftp",
        ours: "ftp-one-frame",
        frames: 1,
        goal_speedup: 10.0,
        script: FTP,
        input: ftp_input,
    },
];

/// The timing loop every script ends with: one warm-up, `repeat` timed runs of `run()`.
const TIMING: &str = r#"
run()
ms = []
for _ in range(repeat):
    t = time.perf_counter()
    run()
    ms.append((time.perf_counter() - t) * 1e3)
ms.sort()
n = len(ms)
med = ms[n // 2] if n % 2 else 0.5 * (ms[n // 2 - 1] + ms[n // 2])
print(ms[0], med, ms[-1])
"#;

/// The 12-frame decode: wrapped phases (4 steps), modulation, the heterodyne chain 73/64/56
/// and the validity mask, all whole-array operations in `float32`.
const HETERODYNE: &str = r#"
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

def run():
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
"#;

/// FTP of one `float32` frame: the real-to-complex spectrum, the +1 lobe found as the peak away
/// from DC, a separable Hann window on it (half-width half the lobe's distance to DC), the
/// inverse of the windowed half spectrum (zero elsewhere) and its angle.
const FTP: &str = r#"
import sys, time
import numpy as np
path, w, h, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
frame = np.fromfile(path, dtype=np.float32).reshape(h, w)
hw = w // 2 + 1

def hann(offsets, r):
    return np.where(np.abs(offsets) < r, 0.5 + 0.5 * np.cos(np.pi * offsets / r), 0.0).astype(np.float32)

def run():
    spec = np.fft.rfft2(frame)
    mag = np.abs(spec)
    mag[:, :3] = 0
    ky, kx = np.unravel_index(np.argmax(mag), mag.shape)
    r = max(kx / 2.0, 1.0)
    dy = (np.arange(h) - ky + h // 2) % h - h // 2
    dx = np.arange(hw) - kx
    full = np.zeros((h, w), dtype=np.complex64)
    full[:, :hw] = spec * (hann(dy, r)[:, None] * hann(dx, r)[None, :])
    return np.angle(np.fft.ifft2(full))
"#;

fn heterodyne_input(w: usize, h: usize) -> Vec<u8> {
    synthetic_frames_u8(&PatternSpec::dlp4500(&[73, 64, 56], 4), w, h).concat()
}

/// The frame of our `ftp-one-frame` case, as little-endian `f32`.
fn ftp_input(w: usize, h: usize) -> Vec<u8> {
    let f = crate::suite::ftp_frame(w, h);
    f.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// One peer's outcome.
#[derive(Debug)]
pub struct PeerRow {
    /// The peer.
    pub peer: Peer,
    /// `[min, median, max]` ms of the peer's timed runs, or why it could not run.
    pub timing: Result<[f64; 3], NumpyError>,
    /// Median ms of our case in the same run (`None`: it did not run).
    pub ours_median_ms: Option<f64>,
}

impl PeerRow {
    /// How many times faster ours was than the peer in this run (when both ran).
    pub fn speedup(&self) -> Option<f64> {
        let peer = self.timing.as_ref().ok()?[1];
        self.ours_median_ms.map(|ours| peer / ours)
    }
}

/// True when `opts.filter` selects a peer whose case of ours is `case` (so that case runs too
/// and the ratio is of one run).
pub fn wanted_by_peer(opts: &Options, case: &str) -> bool {
    PEERS.iter().any(|p| p.ours == case && selected(opts, p))
}

fn selected(opts: &Options, p: &Peer) -> bool {
    opts.filter.as_deref().is_none_or(|f| p.name.contains(f))
}

/// Times every peer `opts.filter` selects, handing each row to `report`; `medians` are our
/// cases' medians (ms) of the same run. Returns how many peers the filter selected.
pub fn run(
    opts: &Options,
    medians: &BTreeMap<String, f64>,
    mut report: impl FnMut(&PeerRow),
) -> usize {
    let chosen: Vec<&Peer> = PEERS.iter().filter(|p| selected(opts, p)).collect();
    let numpy = if chosen.is_empty() { Ok(()) } else { numpy_available() };
    for &peer in &chosen {
        let timing = match &numpy {
            Ok(()) => time(peer, opts),
            Err(e) => Err(again(e)),
        };
        report(&PeerRow { peer: *peer, timing, ours_median_ms: medians.get(peer.ours).copied() });
    }
    chosen.len()
}

/// The same error again (one check of NumPy answers for every peer).
fn again(e: &NumpyError) -> NumpyError {
    match e {
        NumpyError::NoPython(io) => {
            NumpyError::NoPython(std::io::Error::new(io.kind(), io.to_string()))
        }
        NumpyError::NoNumpy => NumpyError::NoNumpy,
        other => NumpyError::Script(other.to_string()),
    }
}

/// `python3` runs and imports NumPy.
fn numpy_available() -> Result<(), NumpyError> {
    let out = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map_err(NumpyError::NoPython)?;
    if out.status.success() { Ok(()) } else { Err(NumpyError::NoNumpy) }
}

/// `[min, median, max]` ms of `opts.repeat` runs of the peer on a `opts.size` input.
fn time(peer: &Peer, opts: &Options) -> Result<[f64; 3], NumpyError> {
    let (w, h) = opts.size;
    let path =
        std::env::temp_dir().join(format!("fringe-bench-{}-{}.bin", peer.name, std::process::id()));
    let written = write_input(&path, &(peer.input)(w, h));
    let out = written.and_then(|()| {
        Command::new("python3")
            .arg("-c")
            .arg(format!("{}{TIMING}", peer.script))
            .arg(&path)
            .args([w.to_string(), h.to_string(), opts.repeat.to_string()])
            .output()
            .map_err(NumpyError::NoPython)
    });
    let _ = std::fs::remove_file(&path);
    let out = out?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(NumpyError::Script(err.lines().last().unwrap_or("no error output").into()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text.split_whitespace().filter_map(|t| t.parse().ok()).collect();
    match v[..] {
        [min, med, max] if min > 0.0 && min <= med && med <= max => Ok([min, med, max]),
        _ => Err(NumpyError::Output(text.into_owned())),
    }
}

fn write_input(path: &Path, bytes: &[u8]) -> Result<(), NumpyError> {
    let write = || -> std::io::Result<()> {
        let mut file = std::fs::File::create(path)?;
        file.write_all(bytes)?;
        file.flush()
    };
    write().map_err(|source| NumpyError::Input { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every peer's script runs on a small input and reports ordered positive timings (a
    /// script error fails the test when NumPy is present); skipped, with a message, without
    /// NumPy.
    #[test]
    fn every_peer_runs_or_says_why() {
        let opts = Options { size: (64, 48), repeat: 2, filter: None };
        let mut rows = Vec::new();
        let n = run(&opts, &BTreeMap::from([(crate::DEFAULT_DECODER_CASE.into(), 1.0)]), |r| {
            rows.push((
                r.peer.name,
                r.timing.as_ref().map(|t| t[1]).map_err(|e| e.to_string()),
                r.speedup(),
            ))
        });
        assert_eq!(n, PEERS.len());
        for (name, timing, speedup) in rows {
            match timing {
                Ok(med) => {
                    assert!(med > 0.0, "{name}");
                    // Ours ran (median 1 ms) only for the heterodyne peer.
                    assert_eq!(speedup.is_some(), name == "numpy-heterodyne", "{name}");
                }
                Err(e) => {
                    eprintln!("{name} unavailable: {e}");
                    assert!(numpy_available().is_err(), "{name} failed with NumPy present: {e}");
                }
            }
        }
    }

    #[test]
    fn a_peer_selects_its_case() {
        let opts = Options { size: (8, 8), repeat: 1, filter: Some("numpy-ftp".into()) };
        assert!(wanted_by_peer(&opts, "ftp-one-frame"));
        assert!(!wanted_by_peer(&opts, crate::DEFAULT_DECODER_CASE));
    }
}
