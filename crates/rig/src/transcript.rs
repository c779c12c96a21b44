//! The transcript format of `shared/dlpc350/transcripts/` (JSON Lines, one record per line):
//! reading, writing, and hex helpers.

use std::io::{BufRead, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::TranscriptError;

/// One line of a transcript.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Record {
    /// First line: describes the run.
    Meta {
        /// Who produced the traffic (e.g. `fringe`, `ti_dlpc350_api`).
        #[serde(default)]
        source: String,
        /// Scenario name.
        #[serde(default)]
        scenario: String,
        /// Implementation description.
        #[serde(default)]
        implementation: String,
        /// What `hex` holds.
        #[serde(default)]
        wire: String,
        /// Where the replies came from.
        #[serde(default)]
        replies: String,
    },
    /// An API call of the implementation.
    Call {
        /// Function name.
        api: String,
        /// Arguments as passed.
        #[serde(default)]
        args: Value,
    },
    /// Its return value.
    Return {
        /// Return value.
        #[serde(default)]
        value: Value,
    },
    /// One 64-byte HID OUT report.
    Out(OutRecord),
    /// One 64-byte IN report.
    In(InRecord),
    /// Open/close/reset of the device.
    Event {
        /// Event name, e.g. `hid_open 0451 6401`.
        name: String,
    },
    /// A sleep of the implementation.
    Delay {
        /// Seconds.
        seconds: f64,
    },
    /// A remark of the recorder.
    Note {
        /// Text.
        text: String,
    },
}

/// An `out` record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutRecord {
    /// The report ID passed to hidapi (`0`), or `null` when none (pyusb).
    #[serde(default)]
    pub report_id: Option<u8>,
    /// The 64 wire bytes, hex.
    pub hex: String,
    /// Message index/part and, on part 0, the decoded header.
    #[serde(default)]
    pub msg: Value,
    /// Bytes of this report that belong to the message (absent in foreign captures: 0).
    #[serde(default)]
    pub valid_bytes: usize,
    /// `hex` with every byte after the message end set to 0 (absent in foreign captures:
    /// empty).
    #[serde(default)]
    pub canonical_hex: String,
}

/// An `in` record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InRecord {
    /// True when produced by a device model rather than hardware.
    #[serde(default)]
    pub synthetic: bool,
    /// The 64 bytes, hex.
    pub hex: String,
    /// Decoded header of the first report of a reply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reply: Option<Value>,
    /// True on later reports of a long reply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reply_continuation: Option<bool>,
}

/// Largest transcript file read: 256 MiB (a full firmware flash records about 40 MB).
pub const MAX_TRANSCRIPT_BYTES: u64 = 256 << 20;

/// Reads a transcript file: a regular file (not a FIFO or device) of at most
/// [`MAX_TRANSCRIPT_BYTES`].
pub fn read_file(path: &Path) -> Result<Vec<Record>, TranscriptError> {
    let name = path.display().to_string();
    let parse = |message: String| TranscriptError::Parse { path: name.clone(), line: 0, message };
    let meta = std::fs::metadata(path)
        .map_err(|e| TranscriptError::Io { path: name.clone(), source: e })?;
    if !meta.is_file() {
        return Err(parse("not a regular file; only regular files are read".into()));
    }
    if meta.len() > MAX_TRANSCRIPT_BYTES {
        return Err(parse(format!(
            "{} bytes is larger than the limit of {MAX_TRANSCRIPT_BYTES} bytes for a transcript",
            meta.len()
        )));
    }
    let f = std::fs::File::open(path)
        .map_err(|e| TranscriptError::Io { path: name.clone(), source: e })?;
    read(std::io::BufReader::new(std::io::Read::take(f, MAX_TRANSCRIPT_BYTES)), &name)
}

/// Reads transcript records from any reader; `name` is used in errors.
pub fn read(reader: impl BufRead, name: &str) -> Result<Vec<Record>, TranscriptError> {
    let mut out = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| TranscriptError::Io { path: name.to_string(), source: e })?;
        // A UTF-8 byte-order mark (some editors write one) is accepted on the first line.
        let line = if i == 0 { line.trim_start_matches('\u{feff}') } else { &line };
        if line.trim().is_empty() {
            continue;
        }
        let bad = |message: String| TranscriptError::Parse {
            path: name.to_string(),
            line: i + 1,
            message,
        };
        let rec: Record = serde_json::from_str(line).map_err(|e| bad(e.to_string()))?;
        if let Record::Delay { seconds } = rec
            && !(seconds.is_finite() && seconds >= 0.0)
        {
            return Err(bad(format!(
                "delay of {seconds} s: a delay must be a finite number of seconds >= 0"
            )));
        }
        out.push(rec);
    }
    Ok(out)
}

/// Writes one record as a line.
pub fn write_record(w: &mut impl Write, rec: &Record) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, rec)?;
    w.write_all(b"\n")
}

/// Lower-case hex of bytes.
pub fn to_hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Parses hex (even length, 0-9a-fA-F).
pub fn from_hex(s: &str) -> Result<Vec<u8>, TranscriptError> {
    let s = s.trim();
    if !s.len().is_multiple_of(2) {
        return Err(TranscriptError::Hex(s.chars().take(16).collect()));
    }
    (0..s.len())
        .step_by(2)
        .map(|i| {
            s.get(i..i + 2)
                .and_then(|p| u8::from_str_radix(p, 16).ok())
                .ok_or_else(|| TranscriptError::Hex(s.chars().skip(i).take(16).collect()))
        })
        .collect()
}

/// Parses a 64-byte report from hex.
pub fn report_from_hex(s: &str) -> Result<[u8; 64], TranscriptError> {
    let v = from_hex(s)?;
    v.as_slice().try_into().map_err(|_| TranscriptError::ReportSize(v.len()))
}
