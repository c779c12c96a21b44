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

/// Reads a transcript file.
pub fn read_file(path: &Path) -> Result<Vec<Record>, TranscriptError> {
    let f = std::fs::File::open(path)
        .map_err(|e| TranscriptError::Io { path: path.display().to_string(), source: e })?;
    read(std::io::BufReader::new(f), &path.display().to_string())
}

/// Reads transcript records from any reader; `name` is used in errors.
pub fn read(reader: impl BufRead, name: &str) -> Result<Vec<Record>, TranscriptError> {
    let mut out = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| TranscriptError::Io { path: name.to_string(), source: e })?;
        if line.trim().is_empty() {
            continue;
        }
        let rec: Record = serde_json::from_str(&line).map_err(|e| TranscriptError::Parse {
            path: name.to_string(),
            line: i + 1,
            message: e.to_string(),
        })?;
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
