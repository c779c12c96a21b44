//! A transport wrapper that records all traffic in the shared transcript format
//! (`shared/dlpc350/transcripts/README.md`), written atomically (temp name + rename on
//! [`Recorder::finish`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use fringe_protocol::frame::{HEADER_LEN, Header, report_count};
use fringe_protocol::{REPORT_LEN, Transport};
use serde_json::json;

use crate::error::TransportError;
use crate::transcript::{InRecord, OutRecord, Record, to_hex, write_record};

/// Records every report passing through to `inner`.
pub struct Recorder<T> {
    inner: T,
    out: Option<BufWriter<File>>,
    tmp: PathBuf,
    path: PathBuf,
    synthetic: bool,
    msg_index: usize,
    part: usize,
    parts: usize,
    total: usize,
    reply_left: usize,
}

impl<T> std::fmt::Debug for Recorder<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("path", &self.path).finish()
    }
}

impl<T: Transport<Error = TransportError>> Recorder<T> {
    /// Starts a recording at `path` (written to `path.tmp` until `finish`). `scenario` and
    /// `replies` go into the meta line; `synthetic` marks IN reports as made by a model.
    pub fn create(
        inner: T,
        path: &Path,
        scenario: &str,
        replies: &str,
        synthetic: bool,
    ) -> Result<Self, TransportError> {
        if path.is_dir() {
            // Found now, not at the final rename after the whole run.
            return Err(std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                format!("{} is a directory, not a transcript file", path.display()),
            )
            .into());
        }
        let tmp = unique_temp(path);
        let mut out = BufWriter::new(File::create_new(&tmp)?);
        write_record(
            &mut out,
            &Record::Meta {
                source: "fringe".into(),
                scenario: scenario.into(),
                implementation: format!("fringe {} (fringe-protocol)", env!("CARGO_PKG_VERSION")),
                wire: "hex = the 64 bytes on the wire (hidapi gets a leading report-ID byte 0x00)"
                    .into(),
                replies: replies.into(),
            },
        )?;
        Ok(Recorder {
            inner,
            out: Some(out),
            tmp,
            path: path.to_owned(),
            synthetic,
            msg_index: 0,
            part: 0,
            parts: 0,
            total: 0,
            reply_left: 0,
        })
    }

    /// Adds a record (e.g. a `call` or `note`).
    pub fn record(&mut self, rec: &Record) -> Result<(), TransportError> {
        if let Some(out) = self.out.as_mut() {
            write_record(out, rec)?;
        }
        Ok(())
    }

    /// Adds a `note` record.
    pub fn note(&mut self, text: &str) -> Result<(), TransportError> {
        self.record(&Record::Note { text: text.into() })
    }

    /// The wrapped transport.
    pub fn inner(&self) -> &T {
        &self.inner
    }

    /// The wrapped transport, mutably.
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    /// Flushes and moves the recording to its final name (also done on drop, so a recording
    /// cut short by an error is kept).
    pub fn finish(&mut self) -> Result<(), TransportError> {
        self.close()
    }

    fn record_out(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), TransportError> {
        let msg;
        if self.part >= self.parts {
            // First report of a new message.
            self.part = 0;
            let h = Header::parse(report).map_err(|e| TransportError::Hid(e.to_string()))?;
            self.total = HEADER_LEN + h.length as usize;
            self.parts = report_count(self.total).max(1);
            let cmd = u16::from_le_bytes([report[4], report[5]]);
            msg = json!({
                "index": self.msg_index, "part": 0, "parts": self.parts,
                "flags": format!("0x{:02x}", h.flags.0), "seq": h.seq, "length": h.length,
                "cmd": format!("0x{cmd:04x}"), "cmd_bytes_on_wire": to_hex(&report[4..6]),
            });
            self.msg_index += 1;
        } else {
            msg = json!({"index": self.msg_index - 1, "part": self.part, "parts": self.parts});
        }
        let valid = self.total.saturating_sub(self.part * REPORT_LEN).min(REPORT_LEN);
        let mut canon = *report;
        canon[valid..].fill(0);
        self.part += 1;
        self.record(&Record::Out(OutRecord {
            report_id: Some(0),
            hex: to_hex(report),
            msg,
            valid_bytes: valid,
            canonical_hex: to_hex(&canon),
        }))
    }

    fn record_in(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), TransportError> {
        let (reply, cont) = if self.reply_left == 0 {
            let h = Header::parse(report).map_err(|e| TransportError::Hid(e.to_string()))?;
            let len = h.length as usize;
            let first = len.min(REPORT_LEN - HEADER_LEN);
            self.reply_left = len - first;
            let data = to_hex(&report[HEADER_LEN..HEADER_LEN + first]);
            let reply = json!({
                "flags": format!("0x{:02x}", h.flags.0), "seq": h.seq, "length": h.length,
                "data": data,
            });
            (Some(reply), None)
        } else {
            self.reply_left = self.reply_left.saturating_sub(REPORT_LEN);
            (None, Some(true))
        };
        self.record(&Record::In(InRecord {
            synthetic: self.synthetic,
            hex: to_hex(report),
            reply,
            reply_continuation: cont,
        }))
    }
}

/// A fresh temporary sibling of `path`, `PATH.tmp-PID-N` (never an existing file's name).
fn unique_temp(path: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp-{}-{n}", std::process::id()));
    PathBuf::from(tmp)
}

/// Recordings a dropped [`Recorder`] could not publish, until [`check_dropped`] reports them.
static UNPUBLISHED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Fails when a [`Recorder`] dropped without [`Recorder::finish`] (e.g. behind a boxed
/// transport) could not write its transcript; the message names each file, the OS error and
/// where the data was kept. A program calls this before it reports success.
pub fn check_dropped() -> Result<(), TransportError> {
    let failed = std::mem::take(&mut *UNPUBLISHED.lock().unwrap_or_else(|e| e.into_inner()));
    if failed.is_empty() { Ok(()) } else { Err(std::io::Error::other(failed.join("; ")).into()) }
}

impl<T> Recorder<T> {
    /// Flushes, syncs and renames the recording to its name; an error names the file and the
    /// temporary file the data stays in.
    fn close(&mut self) -> Result<(), TransportError> {
        if let Some(mut out) = self.out.take() {
            let published = out
                .flush()
                .and_then(|()| out.get_ref().sync_all())
                .and_then(|()| std::fs::rename(&self.tmp, &self.path));
            published.map_err(|e| {
                let text = e.to_string();
                let text = text.split(" (os error ").next().unwrap_or(&text).to_owned();
                std::io::Error::new(
                    e.kind(),
                    format!(
                        "{}: cannot write: {text}; the recording is kept in {}",
                        self.path.display(),
                        self.tmp.display()
                    ),
                )
            })?;
        }
        Ok(())
    }
}

impl<T> Drop for Recorder<T> {
    fn drop(&mut self) {
        // An unfinished recording is still useful: flush and publish it; a failure is kept
        // for `check_dropped`, since a drop cannot return it.
        if self.out.is_some()
            && let Err(e) = self.close()
        {
            UNPUBLISHED.lock().unwrap_or_else(|e| e.into_inner()).push(e.to_string());
        }
    }
}

impl<T: Transport<Error = TransportError>> Transport for Recorder<T> {
    type Error = TransportError;

    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        self.record_out(report)?;
        self.inner.write_report(report)
    }

    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        let got = self.inner.read_report(report, timeout_ms)?;
        if got {
            self.record_in(report)?;
        } else {
            self.note(&format!("read timeout after {timeout_ms} ms"))?;
        }
        Ok(got)
    }

    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.record(&Record::Event { name: "reconnect".into() })?;
        self.part = self.parts;
        self.reply_left = 0;
        self.inner.reconnect()
    }

    fn delay_ms(&mut self, ms: u32) {
        let _ = self.record(&Record::Delay { seconds: ms as f64 / 1000.0 });
        self.inner.delay_ms(ms)
    }
}

#[cfg(test)]
mod tests {
    use fringe_protocol::Device;
    use fringe_protocol::prelude::*;

    use super::Recorder;
    use crate::Emulator;
    use crate::transcript::{Record, read_file};
    use crate::transport::Replay;

    fn session<T: Transport>(d: &mut Device<T>) -> Vec<PatternLutEntry>
    where
        T::Error: std::fmt::Debug,
    {
        let lut: Vec<_> = (0..30u8)
            .map(|i| {
                PatternLutEntry::new(TriggerType::Internal, i % 24, 1, LedSelect::RED).unwrap()
            })
            .collect();
        d.write(&MailboxControl::PatternLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        d.write(&MailboxData::patterns(&lut).unwrap()).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        let back = d.get::<MailboxData>().unwrap();
        d.write(&MailboxControl::Close).unwrap();
        d.delay_ms(20);
        back.pattern_entries().map(|e| e.unwrap()).collect()
    }

    /// A multi-report write and a multi-report reply are recorded with the right part
    /// numbers, valid bytes and continuation flags, and the recording replays.
    #[test]
    fn records_multi_report_traffic_and_replays_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lut.jsonl");
        let rec = Recorder::create(Emulator::new(), &path, "lut", "synthetic", true).unwrap();
        let mut d = Device::new(rec);
        let back = session(&mut d);
        assert_eq!(back.len(), 30);
        drop(d); // publishes the file
        assert!(!dir.path().join("lut.jsonl.tmp").exists());
        let recs = read_file(&path).unwrap();
        let outs: Vec<_> = recs
            .iter()
            .filter_map(|r| if let Record::Out(o) = r { Some(o) } else { None })
            .collect();
        // 90 payload bytes → length 92 → 96 bytes → 2 reports (64 + 32 valid).
        let split: Vec<_> = outs.iter().filter(|o| o.msg["parts"] == 2).collect();
        assert_eq!(split.len(), 2);
        assert_eq!((split[0].valid_bytes, split[1].valid_bytes), (64, 32));
        assert_eq!(split[1].msg["part"], 1);
        let conts = recs
            .iter()
            .filter(|r| matches!(r, Record::In(i) if i.reply_continuation == Some(true)))
            .count();
        assert_eq!(conts, 1, "90-byte reply = 2 IN reports");
        assert!(recs.iter().any(|r| matches!(r, Record::Delay { .. })));
        let mut again = Device::new(Replay::new(&recs).unwrap());
        assert_eq!(session(&mut again), back);
        again.transport().finish().unwrap();
    }

    /// A different message fails the replay at the first differing report.
    #[test]
    fn replay_fails_at_first_difference() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.jsonl");
        let mut rec = Recorder::create(Emulator::new(), &path, "a", "synthetic", true).unwrap();
        {
            let mut d = Device::new(&mut rec);
            d.write(&DisplayMode::Pattern).unwrap();
        }
        rec.finish().unwrap();
        let mut d = Device::new(Replay::from_file(&path).unwrap());
        let err = d.write(&DisplayMode::Video).unwrap_err();
        assert!(err.to_string().contains("OUT differs"), "{err}");
    }

    /// A recording that cannot be put in place is an error, from `finish` and from a drop,
    /// naming the file and where its data stayed; temporary names never reuse a file.
    #[test]
    fn a_failed_publish_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.jsonl");
        let mut rec = Recorder::create(Emulator::new(), &path, "a", "synthetic", true).unwrap();
        let other = Recorder::create(Emulator::new(), &path, "b", "synthetic", true).unwrap();
        assert_ne!(rec.tmp, other.tmp, "two recordings of one file share a temporary name");
        drop(other);
        std::fs::remove_file(&path).unwrap();
        // The target turns into a non-empty folder before the end: the rename fails.
        std::fs::create_dir_all(path.join("x")).unwrap();
        let e = rec.finish().unwrap_err().to_string();
        assert!(e.contains("t.jsonl: cannot write") && e.contains("kept in"), "{e}");
        assert!(!e.contains("os error"), "{e}");
        let rec = Recorder::create(Emulator::new(), &dir.path().join("u.jsonl"), "c", "s", true);
        let rec = rec.unwrap();
        std::fs::create_dir_all(dir.path().join("u.jsonl/x")).unwrap();
        drop(rec);
        let e = super::check_dropped().unwrap_err().to_string();
        assert!(e.contains("u.jsonl: cannot write") && e.contains("kept in"), "{e}");
        assert!(super::check_dropped().is_ok(), "a failure is reported once");
    }
}
