//! End-to-end cases (registered into [`crate::cases`]): a whole `fringe reconstruct` of a
//! 12-frame 8-bit PNG capture folder, and beside it the parallel decode of the same 12 PNG
//! files, the floor of that job. Both read a capture the simulator writes once into a temporary
//! folder when the case is set up.
//!
//! Peak memory: on Linux each timed run starts by resetting the process's peak resident set
//! (writing `5` to `/proc/self/clear_refs`) and ends by reading it back (`VmHWM` in
//! `/proc/self/status`), so [`crate::Row::peak_rss_bytes`] is the largest resident set during
//! one run, the process's baseline included. Elsewhere it is unavailable (`None`).

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CaptureSpec, PatternSpec};
use fringe_recon::error::ReconError;
use fringe_recon::frames::load_frames;
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::NoProgress;
use fringe_recon::plan::{Request, reconstruct};
use fringe_sim::{SceneKind, SimOptions};

use crate::{BenchError, Case, Runner};

/// Name of the PNG decode case: the floor of [`reconstruct_name`].
pub const PNG_DECODE_CASE: &str = "png-decode-12-frames";

/// Frames of the capture: 73/64/56 periods, 4 steps.
const FRAMES: usize = 12;

/// Name of the whole-reconstruction case for a `w × h` camera:
/// `reconstruct-12x2448x2048-png` at the default size.
pub fn reconstruct_name((w, h): (usize, usize)) -> String {
    format!("reconstruct-{FRAMES}x{w}x{h}-png")
}

/// The case whose median a case's is compared with in the same run, if it has one.
pub fn peer_of(name: &str) -> Option<&'static str> {
    name.starts_with(&format!("reconstruct-{FRAMES}x")).then_some(PNG_DECODE_CASE)
}

/// A simulated capture folder (demo relief, σ = 2, with its rig) in a temporary folder that is
/// removed when this is dropped.
struct TempCapture {
    root: tempfile::TempDir,
}

impl TempCapture {
    fn new(w: usize, h: usize) -> Result<Self, BenchError> {
        let root = tempfile::Builder::new()
            .prefix("fringe-bench-e2e-")
            .tempdir()
            .map_err(BenchError::TempDir)?;
        let spec = PatternSpec::dlp4500(&[73, 64, 56], 4);
        let opts = SimOptions { noise_sigma: 2.0, seed: 1, ..SimOptions::default() };
        let sim = fringe_sim::builtin(
            SceneKind::Demo,
            w as u32,
            h as u32,
            PatternSet::from_spec(&spec),
            opts,
        )
        .map_err(BenchError::Sim)?;
        let capture = root.path().join("capture");
        sim.write_capture(&capture).map_err(BenchError::Sim)?;
        Ok(Self { root })
    }

    fn capture(&self) -> PathBuf {
        self.root.path().join("capture")
    }

    /// The output folder: every run replaces the previous run's, as `fringe reconstruct` does
    /// when run again into the same folder.
    fn output(&self) -> PathBuf {
        self.root.path().join("out")
    }
}

/// Decodes the frames of `dir` as the reconstruction loads them (in parallel, straight into the
/// decoder's input).
fn decode_pngs(dir: &Path, spec: &CaptureSpec) {
    let frames = load_frames(dir, spec, |_| {}).expect("the frames written at setup");
    std::hint::black_box(&frames);
}

/// Appends the end-to-end cases: the PNG decode first, so that the reconstruction's ratio to
/// it is known when the reconstruction's row is reported.
pub fn extra_cases(size: (usize, usize), v: &mut Vec<Case>) {
    let pixels = size.0 * size.1;
    v.push(Case {
        name: PNG_DECODE_CASE.into(),
        frames: FRAMES,
        // The decoded bytes (the files are smaller): what the decoder's input holds.
        input_bytes: FRAMES * pixels,
        output_bytes: FRAMES * pixels,
        setup: Box::new(|w, h| {
            let t = TempCapture::new(w, h)?;
            let spec = CaptureSpec::load(&t.capture()).map_err(ReconError::from)?;
            Ok(Box::new(move || decode_pngs(&t.capture(), &spec)) as Runner)
        }),
    });
    v.push(Case {
        name: reconstruct_name(size),
        frames: FRAMES,
        input_bytes: FRAMES * pixels,
        // The decode's phase, modulation (f32) and mask: less than what is written.
        output_bytes: 9 * pixels,
        setup: Box::new(|w, h| {
            let t = TempCapture::new(w, h)?;
            Ok(Box::new(move || {
                let out = t.output();
                let r = reconstruct(&t.capture(), &out, Request::default(), &mut NoProgress)
                    .expect("the capture written at setup reconstructs");
                std::hint::black_box(&r);
            }) as Runner)
        }),
    });
}

/// Resets the peak resident set of this process (Linux); false where that is unavailable.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", b"5").is_ok()
}

/// The peak resident set of this process since the last [`reset_peak_rss`], bytes (`VmHWM`);
/// `None` where unavailable.
pub fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 =
        line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb * 1024)
}
