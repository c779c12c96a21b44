//! The capture folder, written so that nothing captured is lost.
//!
//! ```text
//! DIR.partial/request.json   what is being captured (written first; `--resume` reads it)
//! DIR.partial/<frame files>  each written atomically (temporary name, then rename) on arrival
//! DIR.partial/frames.jsonl   one line per verified frame, appended after its file is in
//!                            place; one line per failed attempt with the fault
//! DIR.partial/capture.toml   the manifest, written last
//! DIR                        DIR.partial renamed once the manifest is in place
//! ```
//!
//! A frame counts as captured when its file exists and `frames.jsonl` has its line; a process
//! killed between the two re-captures that frame on resume. `DIR` itself only ever appears
//! complete.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use fringe_recon::io::atomic_write;
use fringe_rig::camera::{Frame, PixelFormat};
use serde::{Deserialize, Serialize};

use crate::CaptureError;

/// Name of the request file in a partial capture.
pub const REQUEST_FILE: &str = "request.json";
/// Name of the per-frame log.
pub const FRAMES_FILE: &str = "frames.jsonl";

/// Image file format of the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameFormat {
    /// PNG (8- or 16-bit grey).
    #[default]
    Png,
    /// BMP (8-bit grey only; no compression: the cheapest to write).
    Bmp,
}

impl FrameFormat {
    /// File extension.
    pub const fn extension(self) -> &'static str {
        match self {
            FrameFormat::Png => "png",
            FrameFormat::Bmp => "bmp",
        }
    }

    /// Writes `frame` to `path` through a temporary sibling and a rename (no fsync here:
    /// [`PartialCapture::finish`] syncs; a frame torn by a power loss has the wrong length
    /// and is captured again on resume). `scratch` is reused between frames.
    pub fn write(
        self,
        frame: &Frame,
        path: &Path,
        scratch: &mut Vec<u8>,
    ) -> Result<u64, EncodeError> {
        let tmp = fringe_recon::io::temp_name(path);
        let result = (|| {
            let mut f = File::create_new(&tmp)?;
            let n = match (self, frame.format) {
                (FrameFormat::Bmp, PixelFormat::Mono8) => write_bmp8(&mut f, frame)?,
                (FrameFormat::Bmp, other) => {
                    return Err(EncodeError::BmpDepth { format: other.name() });
                }
                (FrameFormat::Png, _) => {
                    encode_png(frame, scratch)?;
                    f.write_all(scratch)?;
                    scratch.len() as u64
                }
            };
            drop(f);
            std::fs::rename(&tmp, path)?;
            Ok(n)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

/// Why a frame file could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// BMP frames are 8-bit grey.
    #[error("BMP holds 8-bit grey only, not {format}; use png")]
    BmpDepth {
        /// The frame's pixel format.
        format: &'static str,
    },
    /// The PNG encoder failed.
    #[error("cannot encode PNG: {0}")]
    Png(#[from] image::ImageError),
    /// Creating, writing or renaming the file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// PNG, 8- or 16-bit grey (16-bit samples big endian, as PNG stores them).
fn encode_png(frame: &Frame, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    out.clear();
    let (w, h) = (frame.width, frame.height);
    let be: Vec<u8>;
    let (data, colour) = match frame.format {
        PixelFormat::Mono8 => (&frame.data[..], image::ExtendedColorType::L8),
        _ => {
            be = frame.data.chunks_exact(2).flat_map(|c| [c[1], c[0]]).collect();
            (&be[..], image::ExtendedColorType::L16)
        }
    };
    let cursor = &mut std::io::Cursor::new(out);
    Ok(image::write_buffer_with_format(cursor, data, w, h, colour, image::ImageFormat::Png)?)
}

/// An 8-bit grey-palette BMP stored top-down (negative height), written straight from the
/// frame buffer: no encoder pass and no copy when rows are a multiple of 4 bytes. Our own
/// writer because this is the per-frame hot path (5 MB at 70 fps on the 2448×2048 camera);
/// `image`'s BMP encoder flips rows into a second buffer first.
fn write_bmp8(f: &mut File, frame: &Frame) -> Result<u64, std::io::Error> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let stride = (w + 3) & !3;
    let offset = 14 + 40 + 1024;
    let size = offset + stride * h;
    let mut head = Vec::with_capacity(offset);
    head.extend_from_slice(b"BM");
    head.extend_from_slice(&(size as u32).to_le_bytes());
    head.extend_from_slice(&0u32.to_le_bytes());
    head.extend_from_slice(&(offset as u32).to_le_bytes());
    head.extend_from_slice(&40u32.to_le_bytes());
    head.extend_from_slice(&(w as i32).to_le_bytes());
    head.extend_from_slice(&(-(h as i32)).to_le_bytes());
    head.extend_from_slice(&1u16.to_le_bytes());
    head.extend_from_slice(&8u16.to_le_bytes());
    head.extend_from_slice(&0u32.to_le_bytes());
    head.extend_from_slice(&((stride * h) as u32).to_le_bytes());
    head.extend_from_slice(&2835u32.to_le_bytes());
    head.extend_from_slice(&2835u32.to_le_bytes());
    head.extend_from_slice(&256u32.to_le_bytes());
    head.extend_from_slice(&0u32.to_le_bytes());
    for i in 0..=255u8 {
        head.extend_from_slice(&[i, i, i, 0]);
    }
    f.write_all(&head)?;
    if stride == w {
        f.write_all(&frame.data[..w * h])?;
    } else {
        let mut row = vec![0u8; stride];
        for r in frame.data.chunks_exact(w).take(h) {
            row[..w].copy_from_slice(r);
            f.write_all(&row)?;
        }
    }
    Ok(size as u64)
}

/// One line of `frames.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Pattern index (display order).
    pub pattern: usize,
    /// Frame file, or `null` for a fault line.
    pub file: Option<String>,
    /// Device frame ID.
    pub frame_id: Option<u64>,
    /// Device timestamp, ns.
    pub timestamp_ns: Option<u64>,
    /// Host arrival time, ns since the projector start of the attempt.
    pub arrival_ns: Option<u64>,
    /// Camera exposure, µs.
    pub exposure_us: Option<f64>,
    /// Attempt (1-based, counting across resumes).
    pub attempt: u32,
    /// `ok`, or the fault's name (`drop-trigger`, …).
    pub status: String,
    /// File length (frame lines only): a torn file has another and is captured again.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub bytes: Option<u64>,
    /// The fault's description (fault lines only).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub message: Option<String>,
}

/// A capture being written into `DIR.partial/`.
#[derive(Debug)]
pub struct PartialCapture {
    dir: PathBuf,
    target: PathBuf,
    files: Vec<String>,
    done: Vec<bool>,
    log: File,
    attempts: u32,
    buf: Vec<u8>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CaptureError + '_ {
    move |source| CaptureError::Io { path: path.to_owned(), source }
}

/// `DIR.partial` for `DIR`.
pub fn partial_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "capture".into());
    name.push(".partial");
    target.with_file_name(name)
}

/// `DIR` for `DIR.partial`, or `None` when the name does not end in `.partial`.
pub fn target_of(partial: &Path) -> Option<PathBuf> {
    let name = partial.file_name()?.to_str()?;
    let stem = name.strip_suffix(".partial").filter(|s| !s.is_empty())?;
    Some(partial.with_file_name(stem))
}

/// Removes an interrupted capture `DIR.partial/` (refusing any other folder).
pub fn discard(partial: &Path) -> Result<(), CaptureError> {
    if target_of(partial).is_none() || !partial.join(REQUEST_FILE).is_file() {
        return Err(CaptureError::NotInterrupted { path: partial.to_owned() });
    }
    std::fs::remove_dir_all(partial).map_err(io(partial))
}

impl PartialCapture {
    /// Starts a new capture of `files` into `target` (via `target.partial/`), recording
    /// `request` for a later resume.
    pub fn create(target: &Path, files: Vec<String>, request: &str) -> Result<Self, CaptureError> {
        let dir = partial_path(target);
        if target.exists() {
            return Err(CaptureError::TargetExists { target: target.to_owned() });
        }
        if dir.exists() {
            return Err(CaptureError::InterruptedInTheWay { partial: dir });
        }
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let path = dir.join(REQUEST_FILE);
        atomic_write(&path, request.as_bytes()).map_err(io(&path))?;
        Self::open(dir, target.to_owned(), files)
    }

    /// Reopens `partial` (a `DIR.partial/` folder); returns it and the recorded request.
    pub fn resume(partial: &Path) -> Result<(Self, String), CaptureError> {
        let target = target_of(partial)
            .ok_or_else(|| CaptureError::NotPartialName { path: partial.to_owned() })?;
        let path = partial.join(REQUEST_FILE);
        let request = std::fs::read_to_string(&path).map_err(io(&path))?;
        if target.exists() {
            return Err(CaptureError::TargetBesidePartial { target, partial: partial.to_owned() });
        }
        Ok((Self::open(partial.to_owned(), target, Vec::new())?, request))
    }

    /// Sets the frame list of a resumed capture (from its request) and reads which frames
    /// are already captured.
    pub fn set_files(&mut self, files: Vec<String>) {
        self.done = vec![false; files.len()];
        self.files = files;
        self.scan_log();
    }

    fn open(dir: PathBuf, target: PathBuf, files: Vec<String>) -> Result<Self, CaptureError> {
        let path = dir.join(FRAMES_FILE);
        let log = OpenOptions::new().create(true).append(true).open(&path).map_err(io(&path))?;
        let done = vec![false; files.len()];
        let mut me = Self { dir, target, files, done, log, attempts: 0, buf: Vec::new() };
        me.scan_log();
        Ok(me)
    }

    /// Reads `frames.jsonl`: verified frames whose file exists are done; a torn last line
    /// (power loss) is ignored.
    fn scan_log(&mut self) {
        let text = std::fs::read_to_string(self.dir.join(FRAMES_FILE)).unwrap_or_default();
        for rec in text.lines().filter_map(|l| serde_json::from_str::<FrameRecord>(l).ok()) {
            self.attempts = self.attempts.max(rec.attempt);
            let ok = rec.status == "ok"
                && rec.pattern < self.files.len()
                && rec.file.as_deref() == Some(self.files[rec.pattern].as_str())
                && std::fs::metadata(self.dir.join(&self.files[rec.pattern]))
                    .is_ok_and(|m| m.is_file() && Some(m.len()) == rec.bytes);
            if ok {
                self.done[rec.pattern] = true;
            }
        }
    }

    /// The staging folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Attempts recorded so far (across resumes).
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Whether pattern `i` is captured and verified.
    pub fn has(&self, i: usize) -> bool {
        self.done.get(i).copied().unwrap_or(false)
    }

    /// Patterns still to capture.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.done.len()).filter(|&i| !self.done[i]).collect()
    }

    /// Begins attempt number `attempts() + 1`; returns it.
    pub fn next_attempt(&mut self) -> u32 {
        self.attempts += 1;
        self.attempts
    }

    fn append(&mut self, rec: &FrameRecord) -> Result<(), CaptureError> {
        let mut line = serde_json::to_string(rec).expect("records serialise");
        line.push('\n');
        let path = self.dir.join(FRAMES_FILE);
        self.log.write_all(line.as_bytes()).map_err(io(&path))
    }

    /// Writes the verified frame of pattern `i` (atomically), then its `frames.jsonl` line.
    pub fn write_frame(
        &mut self,
        i: usize,
        frame: &Frame,
        arrival_ns: u64,
        attempt: u32,
        format: FrameFormat,
    ) -> Result<(), CaptureError> {
        let name = self.files[i].clone();
        let path = self.dir.join(&name);
        let bytes = format
            .write(frame, &path, &mut self.buf)
            .map_err(|source| CaptureError::Encode { path: path.clone(), source })?;
        self.append(&FrameRecord {
            pattern: i,
            file: Some(name),
            frame_id: Some(frame.frame_id),
            timestamp_ns: Some(frame.timestamp_ns),
            arrival_ns: Some(arrival_ns),
            exposure_us: Some(frame.exposure_us),
            attempt,
            status: "ok".into(),
            bytes: Some(bytes),
            message: None,
        })?;
        self.done[i] = true;
        Ok(())
    }

    /// Records a failed attempt.
    pub fn record_fault(
        &mut self,
        attempt: u32,
        pattern: usize,
        frame: Option<&Frame>,
        name: &str,
        message: &str,
    ) -> Result<(), CaptureError> {
        self.append(&FrameRecord {
            pattern,
            file: None,
            frame_id: frame.map(|f| f.frame_id),
            timestamp_ns: frame.map(|f| f.timestamp_ns),
            arrival_ns: frame.map(|f| f.arrival_ns),
            exposure_us: frame.map(|f| f.exposure_us),
            attempt,
            status: name.to_owned(),
            bytes: None,
            message: Some(message.to_owned()),
        })
    }

    /// Writes the manifest last and renames the folder into place; returns the final path.
    /// Refuses while frames are missing.
    pub fn finish(self, manifest: &str) -> Result<PathBuf, CaptureError> {
        let missing = self.missing();
        if let Some(&first) = missing.first() {
            return Err(CaptureError::Incomplete { missing: missing.len(), first });
        }
        for name in &self.files {
            let path = self.dir.join(name);
            File::open(&path).and_then(|f| f.sync_all()).map_err(io(&path))?;
        }
        let log = self.dir.join(FRAMES_FILE);
        self.log.sync_all().map_err(io(&log))?;
        let path = self.dir.join(fringe_recon::capture::CAPTURE_FILE);
        atomic_write(&path, manifest.as_bytes()).map_err(io(&path))?;
        std::fs::rename(&self.dir, &self.target).map_err(io(&self.target))?;
        Ok(self.target)
    }
}
