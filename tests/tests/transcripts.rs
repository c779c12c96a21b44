//! Every recorded transcript (tests/transcripts/, copied from shared/dlpc350/transcripts/)
//! replays byte-exact: each OUT message is reassembled, decoded as a typed command, re-encoded
//! and compared with `canonical_hex` report by report; each IN reply parses and, for reads,
//! decodes as the request's reply type.

use std::path::PathBuf;

use fringe_rig::analyse::analyse;
use fringe_rig::transcript::{self, Record};

fn transcript_files() -> Vec<PathBuf> {
    let dir = fringe_tests::fixtures_dir().join("transcripts");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/transcripts exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .collect();
    files.sort();
    assert!(files.len() >= 11, "expected the 11 shared transcripts, found {}", files.len());
    files
}

/// The fixture copies are identical to the shared originals (when the shared folder exists).
#[test]
fn fixtures_match_shared_originals() {
    let Some(shared) = fringe_tests::shared_dir() else { return };
    let shared = shared.join("dlpc350").join("transcripts");
    for f in transcript_files() {
        let orig = shared.join(f.file_name().unwrap());
        if orig.exists() {
            assert_eq!(std::fs::read(&f).unwrap(), std::fs::read(&orig).unwrap(), "{f:?}");
        }
    }
}

/// Every transcript passes the protocol analyser of `fringe dlp decode` without a problem
/// (each message typed and re-encoded byte-exact, each reply parsed), and its OUT records hold
/// the shared format's `canonical_hex`: the wire bytes with everything after the message end
/// zeroed.
#[test]
fn every_message_decodes_and_reencodes_byte_exact() {
    let mut total_messages = 0;
    for path in transcript_files() {
        let records = transcript::read_file(&path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        for rec in &records {
            if let Record::Out(o) = rec {
                let hex = transcript::report_from_hex(&o.hex).unwrap();
                let c = transcript::report_from_hex(&o.canonical_hex).unwrap();
                assert_eq!(hex[..o.valid_bytes], c[..o.valid_bytes], "{name}");
                assert!(c[o.valid_bytes..].iter().all(|&b| b == 0), "{name}");
            }
        }
        let mut lines = Vec::new();
        let a = analyse(&records, true, &mut lines).unwrap();
        let text = String::from_utf8_lossy(&lines);
        assert_eq!(a.problems, 0, "{name}:\n{text}");
        assert!(!a.reply_open, "{name}: unfinished reply");
        let outs = records.iter().filter(|r| matches!(r, Record::Out(_))).count();
        assert!(a.messages > 0 && a.messages <= outs, "{name}: {a:?}");
        total_messages += a.messages;
    }
    assert!(total_messages > 100, "{total_messages}");
}

/// The analyser reports what it must: a recorded `canonical_hex` the encoder does not produce
/// (a non-zero byte after the message end), and a transcript that ends inside a message (cut
/// after the first report of a message that spans several).
#[test]
fn analyser_reports_a_changed_report_and_a_cut_message() {
    let (mut changed, mut cut) = (false, false);
    for path in transcript_files() {
        let records = transcript::read_file(&path).unwrap();
        let outs: Vec<usize> =
            (0..records.len()).filter(|&i| matches!(records[i], Record::Out(_))).collect();
        let valid = |i: usize| match &records[i] {
            Record::Out(o) => o.valid_bytes,
            _ => 0,
        };
        if let Some(&i) = outs.iter().find(|&&i| (1..64).contains(&valid(i))) {
            let mut r = records.clone();
            if let Record::Out(o) = &mut r[i] {
                let mut c = transcript::report_from_hex(&o.canonical_hex).unwrap();
                c[63] = 0xAA;
                o.canonical_hex = transcript::to_hex(&c);
            }
            let mut lines = Vec::new();
            let a = analyse(&r, true, &mut lines).unwrap();
            let text = String::from_utf8_lossy(&lines);
            assert_eq!(a.problems, 1, "{}: {text}", path.display());
            assert!(text.contains("re-encoding differs in report"), "{text}");
            changed = true;
        }
        // A message of several reports: a full report followed by another OUT report.
        if let Some(w) = outs.windows(2).find(|w| valid(w[0]) == 64 && w[1] == w[0] + 1) {
            let r: Vec<Record> = records[..=w[0]].to_vec();
            let mut lines = Vec::new();
            let a = analyse(&r, true, &mut lines).unwrap();
            let text = String::from_utf8_lossy(&lines);
            if text.contains("transcript ends inside a message") {
                assert!(a.problems >= 1, "{a:?}");
                cut = true;
            }
        }
    }
    assert!(changed && cut, "changed {changed}, cut {cut}");
}

// ---------------------------------------------------------------------------------------
// The crate's own calls produce the recorded messages (replayed through `Replay`, which
// fails at the first differing OUT report; the recorded replies drive reply parsing).

mod own_calls {
    use fringe_protocol::prelude::*;
    use fringe_protocol::{Device, Encoder};
    use fringe_rig::transport::Replay;

    fn replay(name: &str, encoder: Encoder) -> Device<Replay> {
        let path = fringe_tests::fixtures_dir().join("transcripts").join(format!("{name}.jsonl"));
        Device::with_encoder(Replay::from_file(&path).unwrap(), encoder)
    }

    fn done(d: Device<Replay>) {
        d.transport().finish().unwrap();
    }

    fn e(trig: TriggerType, pat: u8, depth: u8, led: LedSelect) -> PatternLutEntry {
        PatternLutEntry::new(trig, pat, depth, led).unwrap()
    }

    pub fn ti_pattern_mode_switch<T: Transport>(d: &mut Device<T>)
    where
        T::Error: std::fmt::Debug,
    {
        d.write(&PatternDisplay::Stop).unwrap();
        assert_eq!(d.get::<DisplayMode>().unwrap(), DisplayMode::Video);
        d.write(&DisplayMode::Pattern).unwrap();
        assert_eq!(d.get::<DisplayMode>().unwrap(), DisplayMode::Pattern);
    }

    #[test]
    fn ti_pattern_mode_switch_replays() {
        let mut d = replay("ti_dlpc350_api-pattern_mode_switch", Encoder::ti());
        ti_pattern_mode_switch(&mut d);
        done(d);
    }

    /// Same calls against the emulator, recorded: the recording's OUT reports equal TI's.
    #[test]
    fn recording_of_own_calls_matches_ti_out_reports() {
        use fringe_rig::transcript::{Record, read_file};
        use fringe_rig::transport::Recorder;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.jsonl");
        let rec = Recorder::create(
            fringe_rig::Emulator::new(),
            &path,
            "pattern_mode_switch",
            "synthetic, fringe emulator",
            true,
        )
        .unwrap();
        let mut d = Device::new(rec);
        ti_pattern_mode_switch(&mut d);
        d.transport_mut().finish().unwrap();
        let outs = |recs: Vec<Record>| -> Vec<(String, usize)> {
            recs.into_iter()
                .filter_map(|r| match r {
                    Record::Out(o) => Some((o.canonical_hex, o.valid_bytes)),
                    _ => None,
                })
                .collect()
        };
        let ours = read_file(&path).unwrap();
        assert!(matches!(ours[0], Record::Meta { .. }));
        let theirs = read_file(
            &fringe_tests::fixtures_dir()
                .join("transcripts")
                .join("ti_dlpc350_api-pattern_mode_switch.jsonl"),
        )
        .unwrap();
        assert_eq!(outs(ours.clone()), outs(theirs));
        // and the recording replays against itself
        let mut again = Device::new(fringe_rig::transport::Replay::new(&ours).unwrap());
        ti_pattern_mode_switch(&mut again);
        again.transport().finish().unwrap();
    }

    #[test]
    fn ti_led_control_replays() {
        let mut d = replay("ti_dlpc350_api-led_control", Encoder::ti());
        d.write(&LedPwmPolarity::Normal).unwrap();
        d.write(&LedEnable::SEQUENCER).unwrap();
        d.write(&LedEnable { sequencer: false, red: false, green: true, blue: true }).unwrap();
        let en = d.get::<LedEnable>().unwrap();
        assert!(!en.sequencer && !en.red && en.green && en.blue);
        d.write(&LedCurrent { red: 151, green: 120, blue: 125 }).unwrap();
        assert_eq!(d.get::<LedCurrent>().unwrap(), LedCurrent { red: 151, green: 120, blue: 125 });
        done(d);
    }

    #[test]
    fn ti_trigger_config_replays() {
        let mut d = replay("ti_dlpc350_api-trigger_config", Encoder::ti());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&TrigOut1::new(false, 187, 187).unwrap()).unwrap();
        d.write(&TrigOut2 { invert: true, rising: 200 }).unwrap();
        assert_eq!(d.get::<TrigOut1>().unwrap(), TrigOut1::new(false, 187, 187).unwrap());
        d.write(&TrigIn1Delay::new(1000).unwrap()).unwrap();
        assert_eq!(d.get::<TrigIn1Delay>().unwrap().delay(), 1000);
        d.write(&TrigIn2Polarity::Falling).unwrap();
        assert_eq!(d.get::<TrigIn2Polarity>().unwrap(), TrigIn2Polarity::Falling);
        d.write(&RedStrobeDelay(StrobeDelay { rising: 187, falling: 187 })).unwrap();
        d.write(&InvertData(false)).unwrap();
        done(d);
    }

    #[test]
    fn ti_validate_status_bits_replays() {
        let mut d = replay("ti_dlpc350_api-validate_status_bits", Encoder::ti());
        d.write(&ValidateSequence).unwrap();
        let polls: Vec<u8> = (0..3).map(|_| d.read(&GetValidationStatus).unwrap().0).collect();
        assert_eq!(polls, [0x80, 0x80, 0x00]);
        d.write(&ValidateSequence).unwrap();
        assert!(d.read(&GetValidationStatus).unwrap().busy());
        let v = d.read(&GetValidationStatus).unwrap();
        assert_eq!(v.0, 0x13);
        assert!(!v.is_ok());
        assert_eq!(v.reasons().count(), 3);
        done(d);
    }

    fn lut_24() -> Vec<PatternLutEntry> {
        (0..24u8)
            .map(|i| {
                e(TriggerType::Internal, i, 1, LedSelect::WHITE)
                    .invert(i % 2 == 1)
                    .buffer_swap(i == 0)
            })
            .collect()
    }

    #[test]
    fn ti_lut_readback_replays() {
        let mut d = replay("ti_dlpc350_api-lut_readback", Encoder::ti());
        let lut = lut_24();
        d.write(&MailboxControl::PatternLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        d.write(&MailboxData::patterns(&lut).unwrap()).unwrap();
        d.write(&MailboxControl::Close).unwrap();
        d.write(&MailboxControl::PatternLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        let back = d.get::<MailboxData>().unwrap();
        let back: Vec<_> = back.pattern_entries().map(|x| x.unwrap()).collect();
        assert_eq!(back, lut);
        assert!(back[1].invert && !back[1].buffer_swap && back[1].pattern() == 1);
        d.write(&MailboxControl::Close).unwrap();
        done(d);
    }

    #[test]
    fn ti_seq_1bit_32pat_replays() {
        let mut d = replay("ti_dlpc350_api-seq_1bit_32pat", Encoder::ti());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&DisplayMode::Pattern).unwrap();
        d.write(&PatternSource::Flash).unwrap();
        d.write(&PatternConfig::new(32, false, 32, 2).unwrap()).unwrap();
        d.write(&TriggerMode::InternalOrExternal).unwrap();
        d.write(&ExposurePeriod::new(1000, 1500).unwrap()).unwrap();
        d.write(&MailboxControl::ImageLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        // TI's 2-entry order swap: images [5, 6] go on the wire as 06 05.
        d.write(&MailboxData::images(&[6, 5]).unwrap()).unwrap();
        d.write(&MailboxControl::Close).unwrap();
        let lut: Vec<_> = (0..32u8)
            .map(|i| {
                let trig =
                    if i == 0 { TriggerType::ExternalPositive } else { TriggerType::Continue };
                e(trig, i % 24, 1, LedSelect::BLUE).insert_black(true).buffer_swap(i % 24 == 0)
            })
            .collect();
        d.write(&MailboxControl::PatternLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        d.write(&MailboxData::patterns(&lut).unwrap()).unwrap();
        d.write(&MailboxControl::Close).unwrap();
        d.write(&ValidateSequence).unwrap();
        assert!(d.read(&GetValidationStatus).unwrap().is_ok());
        d.write(&PatternDisplay::Start).unwrap();
        done(d);
    }

    #[test]
    fn pycrafter_standby_wake_replays() {
        let mut d = replay("pycrafter4500-standby_wake", Encoder::pycrafter());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&PowerControl::Standby).unwrap();
        d.write(&PowerControl::Normal).unwrap();
        done(d);
    }

    #[test]
    fn pycrafter_gamma_status_replays() {
        let mut d = replay("pycrafter4500-gamma_status", Encoder::pycrafter());
        d.write(&GammaCorrection { enable: true }).unwrap();
        let s = d.read(&GetMainStatus).unwrap();
        assert!(
            !s.dmd_parked() && s.sequencer_running() && !s.buffer_frozen() && s.gamma_enabled()
        );
        done(d);
    }

    #[test]
    fn pycrafter_long_write_split_replays() {
        let mut d = replay("pycrafter4500-long_write_split", Encoder::pycrafter());
        d.write(&MailboxControl::ImageLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        let idx: Vec<u8> = (0..64).collect();
        d.write(&MailboxData::images(&idx).unwrap()).unwrap();
        d.write(&MailboxControl::Close).unwrap();
        done(d);
    }

    /// pycrafter's one-entry-per-message LUT style.
    fn py_lut<T: Transport>(d: &mut Device<T>, entries: &[PatternLutEntry])
    where
        T::Error: std::fmt::Debug,
    {
        d.write(&MailboxControl::PatternLut).unwrap();
        for (i, en) in entries.iter().enumerate() {
            d.write(&MailboxAddress::new(i as u32).unwrap()).unwrap();
            d.write(&MailboxData::patterns(&[*en]).unwrap()).unwrap();
        }
        d.write(&MailboxControl::Close).unwrap();
    }

    #[test]
    fn pycrafter_pattern_mode_default_replays() {
        let mut d = replay("pycrafter4500-pattern_mode_default", Encoder::pycrafter());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&DisplayMode::Pattern).unwrap();
        d.write(&PatternSource::VideoPort).unwrap();
        // pycrafter sends its num_images argument (0) unchanged: a count of 1.
        d.write(&PatternConfig::new(3, true, 3, 1).unwrap()).unwrap();
        d.write(&TriggerMode::Vsync).unwrap();
        d.write(&ExposurePeriod::new(4504, 4504).unwrap()).unwrap();
        let lut: Vec<_> = (0..3u8)
            .map(|i| {
                let trig =
                    if i == 0 { TriggerType::ExternalPositive } else { TriggerType::Continue };
                e(trig, i, 7, LedSelect::WHITE)
            })
            .collect();
        py_lut(&mut d, &lut);
        d.write(&ValidateSequence).unwrap();
        d.write(&PatternDisplay::Start).unwrap();
        d.write(&PatternDisplay::Start).unwrap();
        done(d);
    }

    #[test]
    fn pycrafter_seq_8bit_3freq4step_flash_replays() {
        let mut d = replay("pycrafter4500-seq_8bit_3freq4step_flash", Encoder::pycrafter());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&DisplayMode::Pattern).unwrap();
        d.write(&PatternSource::Flash).unwrap();
        d.write(&PatternConfig::new(12, true, 12, 4).unwrap()).unwrap();
        d.write(&TriggerMode::InternalOrExternal).unwrap();
        d.write(&ExposurePeriod::new(50_000, 50_000).unwrap()).unwrap();
        d.write(&MailboxControl::ImageLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        d.write(&MailboxData::images(&[0, 1, 2, 3]).unwrap()).unwrap();
        d.write(&MailboxControl::Close).unwrap();
        let lut: Vec<_> = (0..12u8)
            .map(|k| e(TriggerType::Internal, k % 3, 8, LedSelect::WHITE).buffer_swap(k % 3 == 0))
            .collect();
        py_lut(&mut d, &lut);
        d.write(&ValidateSequence).unwrap();
        d.write(&PatternDisplay::Start).unwrap();
        done(d);
    }

    /// The shared sequences are accepted by the emulator (validation clean, start accepted).
    #[test]
    fn shared_sequences_validate_on_the_emulator() {
        let mut d =
            Device::with_encoder(fringe_rig::Emulator::new().with_images(8), Encoder::pycrafter());
        d.write(&PatternDisplay::Stop).unwrap();
        d.write(&DisplayMode::Pattern).unwrap();
        d.write(&PatternSource::Flash).unwrap();
        d.write(&PatternConfig::new(12, true, 12, 4).unwrap()).unwrap();
        d.write(&TriggerMode::InternalOrExternal).unwrap();
        d.write(&ExposurePeriod::new(50_000, 50_000).unwrap()).unwrap();
        d.write(&MailboxControl::ImageLut).unwrap();
        d.write(&MailboxAddress::new(0).unwrap()).unwrap();
        d.write(&MailboxData::images(&[0, 1, 2, 3]).unwrap()).unwrap();
        let lut: Vec<_> = (0..12u8)
            .map(|k| e(TriggerType::Internal, k % 3, 8, LedSelect::WHITE).buffer_swap(k % 3 == 0))
            .collect();
        py_lut(&mut d, &lut);
        d.write(&ValidateSequence).unwrap();
        let v = loop {
            let v = d.read(&GetValidationStatus).unwrap();
            if !v.busy() {
                break v;
            }
        };
        assert_eq!(v.0, 0);
        d.write(&PatternDisplay::Start).unwrap();
        assert!(d.read(&GetMainStatus).unwrap().sequencer_running());
        assert_eq!(d.transport().state().pattern_lut, lut);
        assert_eq!(d.transport().state().image_lut, [0, 1, 2, 3]);
    }
}
