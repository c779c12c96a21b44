//! The planner against the shared reference transcripts: given the same sequence as TI's
//! `dlpc350_api` and pycrafter4500, it produces the same messages — same command codes and
//! payload bytes in the same order; LUT writes are compared by the LUT content they leave in
//! each mailbox (how an implementation splits them into messages may differ). Where our split
//! style matches the recorded one, the reports are also compared byte for byte.

use std::path::PathBuf;

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, Trigger, plan};
use fringe_firmware::sequence::send::{Link, LutStyle, SendOptions, execute, setup_messages};
use fringe_firmware::sequence::validate::validate;
use fringe_protocol::command::pattern::{PatternDisplay, PatternSource, ValidateSequence};
use fringe_protocol::lut::{LedSelect, ValidationStatus};
use fringe_protocol::{Encoder, Message};

/// One message of a transcript: flags, command code, payload.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Msg {
    flags: u8,
    cmd: u16,
    payload: Vec<u8>,
}

/// A message after LUT normalisation.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Norm {
    /// Any non-mailbox write: command code and payload.
    Write(u16, Vec<u8>),
    /// The content left in mailbox `box` (1 image LUT, 2 pattern LUT, 3 var-exp) at close.
    Lut(u8, Vec<u8>),
}

fn transcript(name: &str) -> Option<PathBuf> {
    let local = fringe_tests::fixtures_dir().join("transcripts").join(name);
    if local.is_file() {
        return Some(local);
    }
    let shared = fringe_tests::shared_dir()?.join("dlpc350").join("transcripts").join(name);
    shared.is_file().then_some(shared)
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

/// OUT messages of a transcript (reports reassembled) and the canonical OUT reports.
fn read_out(name: &str) -> Option<(Vec<Msg>, Vec<Vec<u8>>)> {
    let path = transcript(name)?;
    let text = std::fs::read_to_string(path).unwrap();
    let mut msgs = Vec::new();
    let mut reports = Vec::new();
    let mut cur: Vec<u8> = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["type"] != "out" {
            continue;
        }
        let canon = unhex(v["canonical_hex"].as_str().unwrap());
        reports.push(canon.clone());
        let valid = v["valid_bytes"].as_u64().unwrap() as usize;
        let part = v["msg"]["part"].as_u64().unwrap();
        let parts = v["msg"]["parts"].as_u64().unwrap();
        if part == 0 {
            cur.clear();
        }
        cur.extend_from_slice(&canon[..valid]);
        if part + 1 == parts {
            let len = u16::from_le_bytes([cur[2], cur[3]]) as usize;
            assert_eq!(cur.len(), 4 + len, "{name}: message length");
            msgs.push(Msg {
                flags: cur[0],
                cmd: u16::from_le_bytes([cur[4], cur[5]]),
                payload: cur[6..].to_vec(),
            });
        }
    }
    Some((msgs, reports))
}

/// Writes only, with mailbox traffic folded into LUT contents. Command codes restated from
/// PROTOCOL.md §2.4/2.5: 0x1A33 mailbox control, 0x1A32 mailbox offset, 0x1A34 mailbox data,
/// 0x1A3F var-exp offset, 0x1A3E var-exp data.
fn normalise(msgs: &[Msg]) -> Vec<Norm> {
    let mut out = Vec::new();
    let mut open: u8 = 0;
    let mut offset = 0usize;
    let mut lut: Vec<u8> = Vec::new();
    for m in msgs.iter().filter(|m| m.flags & 0x80 == 0) {
        match m.cmd {
            0x1A33 => {
                if open != 0 {
                    out.push(Norm::Lut(open, std::mem::take(&mut lut)));
                }
                open = m.payload[0];
                offset = 0;
            }
            0x1A32 => offset = usize::from(m.payload[0]),
            0x1A3F => offset = usize::from(u16::from_le_bytes([m.payload[0], m.payload[1]])),
            0x1A34 | 0x1A3E => {
                let width = match (m.cmd, open) {
                    (0x1A3E, _) => 12,
                    (_, 1) => 1,
                    _ => 3,
                };
                let start = offset * width;
                if lut.len() < start + m.payload.len() {
                    lut.resize(start + m.payload.len(), 0);
                }
                lut[start..start + m.payload.len()].copy_from_slice(&m.payload);
                if m.cmd == 0x1A3E {
                    offset += 1;
                }
            }
            cmd => out.push(Norm::Write(cmd, m.payload.clone())),
        }
    }
    out
}

/// Our messages for `plan`: setup, validate write, validate read, start.
fn ours<const N: usize, const I: usize>(
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
) -> Vec<Message> {
    let mut v = Vec::new();
    setup_messages(plan, opts, |m| {
        v.push(m);
        Ok::<(), ()>(())
    })
    .unwrap();
    v.push(ValidateSequence.into());
    v.push(Message::GetValidationStatus(fringe_protocol::command::pattern::GetValidationStatus));
    v.push(PatternDisplay::Start.into());
    v
}

fn to_msgs(messages: &[Message]) -> Vec<Msg> {
    messages
        .iter()
        .map(|m| {
            let mut buf = [0u8; 512];
            let n = m.encode_payload(&mut buf).unwrap();
            let read = m.direction() == fringe_protocol::Direction::Read;
            Msg { flags: if read { 0xC0 } else { 0x40 }, cmd: m.code(), payload: buf[..n].to_vec() }
        })
        .collect()
}

fn reports(messages: &[Message], mut enc: Encoder) -> Vec<Vec<u8>> {
    messages
        .iter()
        .flat_map(|m| enc.message(m).unwrap().reports().map(|r| r.to_vec()).collect::<Vec<_>>())
        .collect()
}

/// A link that records and answers validation with 0 (done, no bits).
#[derive(Default)]
struct Recorder(Vec<Message>);

impl Link for Recorder {
    type Error = ();
    fn send(&mut self, msg: &Message) -> Result<(), ()> {
        self.0.push(msg.clone());
        Ok(())
    }
    fn validation_status(&mut self) -> Result<ValidationStatus, ()> {
        self.0.push(Message::GetValidationStatus(
            fringe_protocol::command::pattern::GetValidationStatus,
        ));
        Ok(ValidationStatus(0))
    }
    fn delay_ms(&mut self, _ms: u32) {}
}

#[test]
fn ti_1bit_32_patterns() {
    let Some((theirs, their_reports)) = read_out("ti_dlpc350_api-seq_1bit_32pat.jsonl") else {
        eprintln!("skipping: transcript not found");
        return;
    };
    // 32 × 1-bit blue patterns from images 5 and 6, external trigger on the first pattern,
    // 1000 µs exposure in a 1500 µs period, played once.
    let req = PlanRequest {
        image_start: 5,
        trigger: Trigger::ExternalPositive,
        trigger_first_only: true,
        led: LedSelect::BLUE,
        period_us: Some(1500),
        ..PlanRequest::new(32, BitDepth::new(1).unwrap(), 1000)
    };
    let p: SequencePlan = plan(&req).unwrap();
    assert!(validate(&p).is_clean(), "{:?}", validate(&p));
    assert_eq!(p.images(), [5, 6]);
    let opts = SendOptions::ti();
    let mine = ours(&p, &opts);
    assert_eq!(normalise(&to_msgs(&mine)), normalise(&theirs));
    // Same split (one bulk LUT message) and TI's encoder: byte-identical reports.
    assert_eq!(reports(&mine, Encoder::ti()), their_reports);
    // The image LUT really went out as 06 05 (TI's two-entry swap).
    assert!(normalise(&theirs).contains(&Norm::Lut(1, vec![6, 5])));
    // execute() sends the same stream.
    let mut rec = Recorder::default();
    execute(&mut rec, &p, &opts).unwrap();
    assert_eq!(rec.0, mine);
}

#[test]
fn pycrafter_8bit_3freq_4step() {
    let Some((theirs, their_reports)) = read_out("pycrafter4500-seq_8bit_3freq4step_flash.jsonl")
    else {
        eprintln!("skipping: transcript not found");
        return;
    };
    // 12 × 8-bit white patterns from images 0–3, internal trigger, 50 000 µs = period, repeat.
    let req = PlanRequest {
        repeat: true,
        source: PatternSource::Flash,
        ..PlanRequest::new(12, BitDepth::new(8).unwrap(), 50_000)
    };
    let p: SequencePlan = plan(&req).unwrap();
    assert!(validate(&p).is_clean());
    assert_eq!(p.images(), [0, 1, 2, 3]);
    // Bulk (TI) split: same normalised messages.
    let bulk = ours(&p, &SendOptions::ti());
    assert_eq!(normalise(&to_msgs(&bulk)), normalise(&theirs));
    // Per-entry split as pycrafter does, its encoder: byte-identical writes. pycrafter never
    // reads the validation status; we do (poll until bit 7 clears).
    let opts = SendOptions { lut_style: LutStyle::PerEntry, ..SendOptions::ti() };
    let per_entry: Vec<Message> = ours(&p, &opts)
        .into_iter()
        .filter(|m| m.direction() == fringe_protocol::Direction::Write)
        .collect();
    assert_eq!(reports(&per_entry, Encoder::pycrafter()), their_reports);
}

#[test]
fn normalisation_catches_lut_differences() {
    // The comparison is not vacuous: one flipped LUT bit or a reordered write shows up.
    let Some((theirs, _)) = read_out("pycrafter4500-seq_8bit_3freq4step_flash.jsonl") else {
        return;
    };
    let p: SequencePlan = plan(&PlanRequest {
        repeat: true,
        ..PlanRequest::new(12, BitDepth::new(8).unwrap(), 50_000)
    })
    .unwrap();
    let mut mine = to_msgs(&ours(&p, &SendOptions::ti()));
    let lut = mine.iter_mut().find(|m| m.cmd == 0x1A34 && m.payload.len() == 36).unwrap();
    lut.payload[4] ^= 0x10; // LED bits of entry 1
    assert_ne!(normalise(&mine), normalise(&theirs));
    let mut mine = to_msgs(&ours(&p, &SendOptions::ti()));
    mine.swap(3, 4); // config and trigger mode
    assert_ne!(normalise(&mine), normalise(&theirs));
}
