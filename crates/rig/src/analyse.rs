//! The protocol analyser behind `fringe dlp decode`: every OUT message of a transcript
//! reassembled, typed, re-encoded and compared with the recorded bytes (and `canonical_hex`
//! when the recorder wrote one); every IN reply parsed, for reads as the request's reply type.
//! One line per message and reply, and a `PROBLEM` line for anything unknown, malformed or not
//! re-encoding identically.

use std::io::Write;

use fringe_protocol::prelude::*;
use fringe_protocol::{Frame, Message, MessageAssembler, ReplyAssembler, ReplyData};

use crate::transcript::{self, OutRecord, Record};

/// What the analyser counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Analysis {
    /// Messages reassembled from OUT reports.
    pub messages: usize,
    /// Replies reassembled from IN reports.
    pub replies: usize,
    /// Problems reported (each has a `PROBLEM` line).
    pub problems: usize,
    /// The transcript ends inside a reply (not counted as a problem: a recording may stop
    /// before the device's last reply).
    pub reply_open: bool,
}

/// Mailbox state tracked while decoding, to interpret mailbox data.
#[derive(Clone, Copy, PartialEq)]
enum Open {
    Closed,
    Images,
    Patterns,
    VarExp,
}

/// Analyses `records` (in file order; line numbers count from 1), writing one line per
/// message and reply to `o` (only the `PROBLEM` lines when `quiet`).
pub fn analyse(records: &[Record], quiet: bool, o: &mut dyn Write) -> std::io::Result<Analysis> {
    let mut a = Analyser {
        st: Analysis::default(),
        asm: MessageAssembler::new(),
        canon: Vec::new(),
        first_line: 0,
        last: None,
        open: Open::Closed,
        quiet,
    };
    let mut replies = ReplyAssembler::new();
    for (line, rec) in records.iter().enumerate() {
        let line = line + 1;
        match rec {
            Record::Meta { source, scenario, .. } if !quiet => {
                writeln!(o, "# {source} {scenario}")?;
            }
            Record::Out(out) => a.out_record(o, line, out)?,
            Record::In(inr) => {
                reply_record(o, &mut a.st, &mut replies, &a.last, a.open, quiet, line, inr)?
            }
            Record::Call { api, args } if !quiet => writeln!(o, "# call {api} {args}")?,
            Record::Note { text } if !quiet => writeln!(o, "# note {text}")?,
            Record::Event { name } if !quiet => writeln!(o, "# event {name}")?,
            _ => {}
        }
    }
    if !a.asm.is_idle() {
        problem(o, &mut a.st, a.first_line, "transcript ends inside a message")?;
    }
    a.st.reply_open = !replies.is_idle();
    Ok(a.st)
}

/// The analyser's state between OUT records.
struct Analyser {
    /// What was counted so far.
    st: Analysis,
    /// Reassembles messages from OUT reports.
    asm: MessageAssembler,
    /// The current message's reports so far: the recorded bytes, and `canonical_hex` when the
    /// recorder wrote one.
    canon: Vec<([u8; 64], Option<[u8; 64]>)>,
    /// The line of the current message's first report.
    first_line: usize,
    /// The last message decoded: what the next reply answers.
    last: Option<Message>,
    /// The mailbox state.
    open: Open,
    /// Only `PROBLEM` lines are written.
    quiet: bool,
}

impl Analyser {
    /// One OUT record (line `line`): its report added to the message being reassembled, and the
    /// message analysed once complete.
    fn out_record(
        &mut self,
        o: &mut dyn Write,
        line: usize,
        out: &OutRecord,
    ) -> std::io::Result<()> {
        let hex = match transcript::report_from_hex(&out.hex) {
            Ok(h) => h,
            Err(e) => return problem(o, &mut self.st, line, &format!("OUT report: {e}")),
        };
        // canonical_hex when the recorder wrote one (foreign captures may lack it).
        let c = if out.canonical_hex.is_empty() {
            None
        } else {
            match transcript::report_from_hex(&out.canonical_hex) {
                Ok(c) => Some(c),
                Err(e) => {
                    problem(o, &mut self.st, line, &format!("canonical_hex: {e}"))?;
                    None
                }
            }
        };
        if self.asm.is_idle() {
            self.first_line = line;
            self.canon.clear();
        }
        self.canon.push((hex, c));
        match self.asm.push(&hex) {
            Ok(Some(frame)) => self.message(o, &frame),
            Ok(None) => Ok(()),
            Err(e) => {
                problem(o, &mut self.st, line, &format!("malformed message: {e}"))?;
                self.canon.clear();
                Ok(())
            }
        }
    }

    /// One reassembled message: described, re-encoded and compared with its recorded reports;
    /// mailbox controls also change the mailbox state.
    fn message(&mut self, o: &mut dyn Write, frame: &Frame) -> std::io::Result<()> {
        self.st.messages += 1;
        let h = frame.header();
        let head = format!(
            "line {:>4}  {} seq {:>3} flags 0x{:02x}  0x{:04x}",
            self.first_line,
            if h.flags.is_read() { "R" } else { "W" },
            h.seq,
            h.flags.0,
            frame.code()
        );
        let msg = match Message::from_frame(frame) {
            Ok(m) => m,
            Err(e) => {
                problem(o, &mut self.st, self.first_line, &format!("{head}  {e}"))?;
                self.last = None;
                return Ok(());
            }
        };
        if !self.quiet {
            writeln!(o, "{head}  {}: {}", msg.name(), describe(&msg, self.open))?;
        }
        self.check_reencoding(o, &msg, frame)?;
        if let Message::MailboxControl(m) = &msg {
            self.open = match m {
                MailboxControl::Close => Open::Closed,
                MailboxControl::ImageLut => Open::Images,
                MailboxControl::PatternLut => Open::Patterns,
                MailboxControl::VarExpLut => Open::VarExp,
            };
        }
        self.last = Some(msg);
        Ok(())
    }

    /// Re-encodes `msg` as `frame` was sent and reports the first report that differs from the
    /// recorded one: the valid bytes must equal the wire bytes; with `canonical_hex`, all 64.
    fn check_reencoding(
        &mut self,
        o: &mut dyn Write,
        msg: &Message,
        frame: &Frame,
    ) -> std::io::Result<()> {
        let again = match msg.to_frame(frame.flags(), frame.seq()) {
            Ok(again) => again,
            Err(e) => {
                return problem(o, &mut self.st, self.first_line, &format!("re-encoding: {e}"));
            }
        };
        let ours: Vec<[u8; 64]> = again.reports().collect();
        let canon = &self.canon;
        let differs = |i: usize| -> bool {
            let n = again.valid_bytes(i);
            match (ours.get(i), canon.get(i)) {
                (Some(a), Some((raw, c))) => a[..n] != raw[..n] || c.is_some_and(|c| c != *a),
                _ => true,
            }
        };
        let n = ours.len().max(canon.len());
        if let Some(i) = (0..n).find(|&i| differs(i)) {
            let rec = canon
                .get(i)
                .map(|(raw, c)| transcript::to_hex(c.as_ref().unwrap_or(raw)))
                .unwrap_or_default();
            let enc = ours.get(i).map(|r| transcript::to_hex(r)).unwrap_or_default();
            problem(
                o,
                &mut self.st,
                self.first_line,
                &format!(
                    "re-encoding differs in report {i}:\n      recorded {rec}\n      encoded  {enc}"
                ),
            )?;
        }
        Ok(())
    }
}

/// One IN record: the reply it completes (if any), parsed as the reply to `last`.
#[allow(clippy::too_many_arguments)]
fn reply_record(
    o: &mut dyn Write,
    st: &mut Analysis,
    replies: &mut ReplyAssembler,
    last: &Option<Message>,
    open: Open,
    quiet: bool,
    line: usize,
    inr: &crate::transcript::InRecord,
) -> std::io::Result<()> {
    let report = match transcript::report_from_hex(&inr.hex) {
        Ok(r) => r,
        Err(e) => {
            problem(o, st, line, &format!("IN report: {e}"))?;
            return Ok(());
        }
    };
    let reply = match replies.push(&report) {
        Ok(Some(r)) => r,
        Ok(None) => return Ok(()),
        Err(e) => {
            problem(o, st, line, &format!("malformed reply: {e}"))?;
            return Ok(());
        }
    };
    st.replies += 1;
    let read = last.as_ref().is_some_and(|m| m.direction() == Direction::Read);
    let text = match (reply.check(read), last) {
        (Err(e), _) => format!("{e}"),
        (Ok(data), Some(m)) if read => match m.parse_reply(data) {
            Ok(Some(d)) => describe_reply(&d, open),
            Ok(None) => "ACK".into(),
            Err(e) => {
                problem(o, st, line, &format!("reply to {}: {e}", m.name()))?;
                return Ok(());
            }
        },
        (Ok([]), _) => "ACK".into(),
        (Ok(data), _) => format!("ACK with data {}", transcript::to_hex(data)),
    };
    if !quiet {
        writeln!(
            o,
            "line {line:>4}    <- flags 0x{:02x} seq {:>3}  {text}",
            reply.flags().0,
            reply.seq()
        )?;
    }
    Ok(())
}

fn problem(o: &mut dyn Write, st: &mut Analysis, line: usize, text: &str) -> std::io::Result<()> {
    st.problems += 1;
    writeln!(o, "line {line:>4}  PROBLEM: {text}")
}

fn entries_text(bytes: &[u8]) -> String {
    let mut s = String::new();
    for (i, c) in bytes.chunks(3).enumerate() {
        let part = match (c.len() == 3).then(|| PatternLutEntry::from_bytes([c[0], c[1], c[2]])) {
            Some(Ok(e)) => format!(
                "[{i}] pat {} {}-bit {:?} led {}{}{}{}{}",
                e.pattern(),
                e.depth().get(),
                e.trigger,
                e.led.bits(),
                if e.invert { " invert" } else { "" },
                if e.insert_black { " black" } else { "" },
                if e.buffer_swap { " swap" } else { "" },
                if e.trig_out_prev { " trig-out-prev" } else { "" }
            ),
            Some(Err(err)) => format!("[{i}] invalid entry: {err}"),
            None => format!("[{i}] partial entry {}", transcript::to_hex(c)),
        };
        if !s.is_empty() {
            s.push_str("; ");
        }
        s.push_str(&part);
    }
    s
}

fn mailbox_text(bytes: &[u8], open: Open) -> String {
    match open {
        Open::Images => format!("image LUT {:?}", bytes),
        Open::Patterns => format!("pattern LUT {}", entries_text(bytes)),
        _ => format!("{} bytes {}", bytes.len(), transcript::to_hex(bytes)),
    }
}

fn describe(msg: &Message, open: Open) -> String {
    match msg {
        Message::MailboxData(d) => mailbox_text(d.as_bytes(), open),
        Message::DownloadData(d) => format!("{} bytes", d.as_bytes().len()),
        Message::LedCurrent(c) => {
            let [r, g, b] = c.brightness();
            format!("{c:?} (EVM brightness {r},{g},{b})")
        }
        m => format!("{m:?}"),
    }
}

fn describe_reply(d: &ReplyData, open: Open) -> String {
    match d {
        ReplyData::GetMailboxData(m) => mailbox_text(m.as_bytes(), open),
        ReplyData::GetValidationStatus(v) => {
            let reasons: Vec<&str> = v.reasons().collect();
            if reasons.is_empty() {
                format!("validation 0x{:02x}: ok", v.0)
            } else {
                format!("validation 0x{:02x}: {}", v.0, reasons.join(", "))
            }
        }
        ReplyData::GetFirmwareTag(t) => format!("tag {:?}", t.as_str()),
        d => format!("{d:?}"),
    }
}
