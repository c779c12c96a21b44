//! Benchmark cases of the whole reconstruction (registered into `fringe bench`):
//!
//! * `reconstruct-12x2448x2048-png`: `fringe reconstruct` of a 12-frame 8-bit PNG capture folder
//!   with a rig (frames read and decoded, phase decoded, triangulated, every output written);
//! * `png-decode-12-frames`: only loading the same frames, the floor of that job;
//! * `ftp-one-frame-numpy`: NumPy's FFT-based FTP of the `ftp-one-frame` input (`rfft2`, a
//!   window on the +1 lobe, `ifft2`, angle) in a Python process kept running, so only the
//!   computation is timed; skipped with a message when Python or NumPy is missing.
//!
//! The capture is written once per case into a temporary folder that is removed afterwards.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use anyhow::{Context, bail};
use fringe_recon::capture::{CaptureSpec, ImagesSpec, PatternSpec};
use fringe_recon::decode::synthetic_frames_u8;
use fringe_recon::pipeline::NoProgress;
use fringe_recon::plan::{self, Request};

use super::bench::{Case, Runner, Skipped};

/// A folder removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(kind: &str) -> anyhow::Result<Self> {
        let p = std::env::temp_dir().join(format!("fringe-bench-{kind}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).with_context(|| format!("creating {}", p.display()))?;
        Ok(Self(p))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes a 12-frame capture (73/64/56 × 4 steps, read noise of about 2 grey levels, so the
/// PNGs compress like real frames) with the simulator's default rig for a `w × h` camera.
fn write_capture(dir: &Path, w: usize, h: usize) -> anyhow::Result<()> {
    let pattern = PatternSpec::dlp4500(&[73, 64, 56], 4);
    let frames = synthetic_frames_u8(&pattern, w, h);
    let mut files = Vec::new();
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    for (i, mut frame) in frames.into_iter().enumerate() {
        for v in frame.iter_mut() {
            // xorshift64; three uniform bytes summed: about Gaussian, σ ≈ 2 grey levels.
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let b = seed.to_le_bytes();
            let n = (i32::from(b[0] % 5) + i32::from(b[1] % 5) + i32::from(b[2] % 5)) - 6;
            *v = (i32::from(*v) + n).clamp(0, 255) as u8;
        }
        let (f, k) = (pattern.frequencies[i / 4], (i % 4) as u32);
        let name = CaptureSpec::default_file_name(f, k);
        image::GrayImage::from_raw(w as u32, h as u32, frame)
            .context("frame size")?
            .save(dir.join(&name))
            .with_context(|| format!("writing {name}"))?;
        files.push(name);
    }
    let spec = CaptureSpec { pattern, images: ImagesSpec { files } };
    std::fs::write(dir.join(fringe_recon::capture::CAPTURE_FILE), spec.to_toml())?;
    let rig = fringe_sim::setup::default_rig(w as u32, h as u32);
    std::fs::write(dir.join(fringe_recon::capture::RIG_FILE), rig.to_toml())?;
    Ok(())
}

/// Appends the cases of this module.
pub fn extra_cases(size: (usize, usize), v: &mut Vec<Case>) {
    let bytes = 12 * size.0 * size.1;
    v.push(Case {
        name: "png-decode-12-frames".into(),
        frames: 12,
        input_bytes: bytes,
        output_bytes: bytes,
        setup: Box::new(|w, h| {
            let tmp = TempDir::new("png")?;
            write_capture(&tmp.0, w, h)?;
            let spec = CaptureSpec::load(&tmp.0)?;
            Ok(Box::new(move || {
                let f = fringe_recon::frames::load_frames(&tmp.0, &spec, |_| {})
                    .expect("the bench capture loads");
                std::hint::black_box(&f);
            }) as Runner)
        }),
    });
    v.push(Case {
        name: "reconstruct-12x2448x2048-png".into(),
        frames: 12,
        input_bytes: bytes,
        // phase, modulation, depth (f32), mask, points (16 bytes per valid pixel).
        output_bytes: (4 + 4 + 4 + 1 + 16) * size.0 * size.1,
        setup: Box::new(|w, h| {
            let tmp = TempDir::new("reconstruct")?;
            let cap = tmp.0.join("capture");
            std::fs::create_dir(&cap)?;
            write_capture(&cap, w, h)?;
            let out = tmp.0.join("out");
            Ok(Box::new(move || {
                let s = plan::reconstruct(&cap, &out, Request::default(), &mut NoProgress)
                    .expect("the bench capture reconstructs");
                std::hint::black_box(&s);
                let _ = &tmp;
            }) as Runner)
        }),
    });
    v.push(Case {
        name: "ftp-one-frame-numpy".into(),
        frames: 1,
        input_bytes: 4 * size.0 * size.1,
        output_bytes: 8 * size.0 * size.1,
        setup: Box::new(|w, h| {
            let mut peer = NumpyFtp::start(&super::bench_suite::ftp_frame(w, h), w, h)?;
            Ok(Box::new(move || peer.run().expect("the NumPy FTP process answers")) as Runner)
        }),
    });
}

/// NumPy FTP of one frame read from an `.npy` file, run once per line on standard input:
/// zero mean, `rfft2`, the +1 lobe found as the row-power peak away from DC, a Hann window of
/// radius `|c|` on it, `ifft2` of the half plane, `angle`.
const NUMPY_FTP: &str = r#"
import sys
try:
    import numpy as np
except ImportError:
    print("no numpy", flush=True)
    sys.exit(0)
frame = np.load(sys.argv[1]).astype(np.float32)
H, W = frame.shape
def ftp(I):
    F = np.fft.rfft2(I - I.mean())
    prof = (np.abs(F) ** 2).sum(axis=0)
    u = 2
    while u + 1 < prof.size and prof[u + 1] < prof[u]:
        u += 1
    u0 = u + int(np.argmax(prof[u:]))
    v0 = int(np.argmax(np.abs(F[:, u0])))
    v0 = v0 - H if v0 > H // 2 else v0
    uu = np.arange(F.shape[1])[None, :]
    vv = np.fft.fftfreq(H, 1.0 / H)[:, None]
    r = float(u0)
    rho = np.sqrt(((uu - u0) / r) ** 2 + ((vv - v0) / (r * H / W)) ** 2)
    win = np.where(rho < 1, 0.5 * (1 + np.cos(np.pi * rho)), 0)
    G = np.zeros((H, W), np.complex64)
    G[:, : F.shape[1]] = F * win
    return np.angle(np.fft.ifft2(G))
print("ready", flush=True)
for line in sys.stdin:
    ftp(frame)
    print("done", flush=True)
"#;

/// A running Python process that times nothing itself: it runs [`NUMPY_FTP`] once per request.
struct NumpyFtp {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    _dir: TempDir,
}

impl NumpyFtp {
    /// Starts the process on `frame`; [`Skipped`] when Python or NumPy is missing.
    fn start(frame: &[f32], w: usize, h: usize) -> anyhow::Result<Self> {
        let dir = TempDir::new("numpy")?;
        let path = dir.0.join("frame.npy");
        fringe_recon::io::npy::write(&path, &[h, w], frame)?;
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        let mut child = match Command::new(&python)
            .arg("-c")
            .arg(NUMPY_FTP)
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
        {
            Ok(c) => c,
            Err(e) => bail!(Skipped(format!("cannot run {python} ({e}): no NumPy peer"))),
        };
        let stdin = child.stdin.take().context("python stdin")?;
        let mut stdout = BufReader::new(child.stdout.take().context("python stdout")?);
        let mut line = String::new();
        stdout.read_line(&mut line)?;
        match line.trim() {
            "ready" => Ok(Self { child, stdin, stdout, _dir: dir }),
            "no numpy" => bail!(Skipped(format!("{python} has no numpy: no NumPy peer"))),
            other => bail!("the NumPy FTP process did not start: {other:?}"),
        }
    }

    /// One FTP of the frame.
    fn run(&mut self) -> anyhow::Result<()> {
        writeln!(self.stdin, "run")?;
        self.stdin.flush()?;
        let mut line = String::new();
        self.stdout.read_line(&mut line)?;
        if line.trim() != "done" {
            bail!("the NumPy FTP process answered {line:?}");
        }
        Ok(())
    }
}

impl Drop for NumpyFtp {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
