//! The planner's conventions, its limits, the buffer-load model and the offline validator:
//! each status bit on both sides of its rule. Bit values restated from PROTOCOL.md §2.4.

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanError, PlanRequest, SequencePlan, Step, Trigger, plan};
use fringe_firmware::sequence::validate::{Finding, validate, validate_with_flash};
use fringe_protocol::command::pattern::{PatternSource, TriggerMode};
use fringe_protocol::lut::{LedSelect, PatternLutEntry, TriggerType};

const B0_EXPOSURE: u8 = 0x01;
const B1_PATTERN: u8 = 0x02;
const B2_TRIG_OUT: u8 = 0x04;
const B3_NO_BLACK: u8 = 0x08;
const B4_GAP: u8 = 0x10;

fn d(bits: u8) -> BitDepth {
    BitDepth::new(bits).unwrap()
}

fn status(p: &SequencePlan) -> u8 {
    validate(p).status.0
}

fn req(count: usize, bits: u8, exposure: u32) -> PlanRequest {
    PlanRequest::new(count, d(bits), exposure)
}

/// A hand-made fixed-exposure plan from raw entries.
fn manual(
    entries: &[PatternLutEntry],
    exposure: u32,
    period: u32,
    mode: TriggerMode,
    repeat: bool,
) -> SequencePlan {
    let mut p = SequencePlan::empty(PatternSource::Flash, mode);
    p.exposure_us = exposure;
    p.period_us = period;
    p.repeat = repeat;
    p.patterns = entries.len() as u16;
    for e in entries {
        p.push_step(Step { entry: *e, exposure_us: exposure, period_us: period }).unwrap();
    }
    p.push_image(0).unwrap();
    p
}

fn entry(trigger: TriggerType, pattern: u8, bits: u8) -> PatternLutEntry {
    PatternLutEntry::new(trigger, pattern, bits, LedSelect::WHITE).unwrap()
}

#[test]
fn conventions_internal() {
    let p: SequencePlan = plan(&req(12, 8, 50_000)).unwrap();
    assert_eq!(p.trigger_mode, TriggerMode::InternalOrExternal);
    assert_eq!(p.images(), [0, 1, 2, 3]);
    for (k, s) in p.steps().iter().enumerate() {
        assert_eq!(s.entry.pattern() as usize, k % 3);
        assert_eq!(s.entry.buffer_swap, k % 3 == 0);
        assert!(!s.entry.insert_black);
        assert_eq!(s.entry.trigger, TriggerType::Internal);
    }
    assert_eq!(p.period_us, 50_000);
}

#[test]
fn conventions_external_every_pattern() {
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::ExternalNegative,
        image_start: 3,
        ..req(8, 6, 3000)
    })
    .unwrap();
    // Default period leaves room for the black fill each triggered pattern needs before it.
    assert_eq!(p.period_us, 3000 + 230);
    assert_eq!(p.images(), [3, 4]);
    assert!(p.steps().iter().all(|s| s.entry.trigger == TriggerType::ExternalNegative));
    assert!(p.steps().iter().all(|s| s.entry.insert_black));
    assert_eq!(status(&p), 0);
}

#[test]
fn conventions_vsync() {
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::Vsync,
        source: PatternSource::VideoPort,
        ..req(3, 7, 4504)
    })
    .unwrap();
    assert_eq!(p.trigger_mode, TriggerMode::Vsync);
    assert!(p.images().is_empty());
    let t: Vec<TriggerType> = p.steps().iter().map(|s| s.entry.trigger).collect();
    assert_eq!(t, [TriggerType::ExternalPositive, TriggerType::Continue, TriggerType::Continue]);
    assert!(p.steps().iter().all(|s| !s.entry.buffer_swap));
    assert_eq!(status(&p), 0);
    // Repeating, the first pattern waits for VSYNC after the last one: black fill before it,
    // and the default period leaves room for it.
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::Vsync,
        repeat: true,
        source: PatternSource::VideoPort,
        ..req(3, 7, 4504)
    })
    .unwrap();
    assert_eq!(p.period_us, 4504 + 230);
    assert!(p.steps()[2].entry.insert_black);
    assert_eq!(status(&p), 0);
}

#[test]
fn b1_image_lut() {
    // Two buffer swaps, one image entry.
    let two = [
        entry(TriggerType::Internal, 0, 8).buffer_swap(true),
        entry(TriggerType::Internal, 1, 8).buffer_swap(true),
    ];
    let v = validate(&manual(&two, 9000, 9000, TriggerMode::InternalOrExternal, false));
    assert_eq!(v.status.0, B1_PATTERN);
    assert!(matches!(v.findings[0], Finding::TooManySwaps { swaps: 2, images: 1 }));
    assert_eq!(status(&manual(&two[..1], 9000, 9000, TriggerMode::InternalOrExternal, false)), 0);
    // Image indexes against the flash content: images 5, 6 need at least 7 images.
    let p: SequencePlan = plan(&PlanRequest { image_start: 5, ..req(6, 8, 9000) }).unwrap();
    assert_eq!(validate_with_flash(&p, Some(7)).status.0, 0);
    let v = validate_with_flash(&p, Some(6));
    assert_eq!(v.status.0, B1_PATTERN);
    assert!(matches!(v.findings[0], Finding::NoSuchImage { slot: 1, image: 6, in_flash: 6 }));
}

#[test]
fn limits() {
    assert!(plan::<128, 64>(&req(128, 1, 1000)).is_ok());
    assert_eq!(
        plan::<128, 64>(&req(129, 1, 1000)),
        Err(PlanError::TooManyEntries { count: 129, max: 128 })
    );
    assert_eq!(plan::<128, 64>(&req(0, 1, 1000)), Err(PlanError::Empty));
    // Variable exposure: up to 1824 entries and 256 images.
    let var = |n| PlanRequest { variable_exposure: true, ..req(n, 1, 1000) };
    assert!(plan::<1824, 256>(&var(1824)).is_ok());
    assert!(matches!(
        plan::<1824, 256>(&var(1825)),
        Err(PlanError::TooManyEntries { max: 1824, .. })
    ));
    let var8 = |n| PlanRequest { variable_exposure: true, ..req(n, 8, 10_000) };
    assert!(plan::<1824, 256>(&var8(768)).is_ok()); // 256 images
    assert_eq!(
        plan::<1824, 256>(&var8(769)),
        Err(PlanError::TooManyImages { count: 257, max: 256 })
    );
    // Image indexes stop at 255.
    let at = |start| PlanRequest { image_start: start, ..req(24, 8, 10_000) };
    assert!(plan::<128, 64>(&at(248)).is_ok()); // images 248…255
    assert!(matches!(plan::<128, 64>(&at(249)), Err(PlanError::ImageIndex { .. })));
}

#[test]
fn buffer_load_model() {
    const LOAD: u32 = 200_000;
    // Two images stay in the two buffers: no cost however fast, repeating or not.
    let p: SequencePlan = plan(&req(6, 8, 8333)).unwrap();
    assert_eq!(p.scan_time(LOAD).stall_us, 0);
    assert_eq!(p.scan_time(LOAD).total_us(), 6 * 8333);
    let p: SequencePlan = plan(&PlanRequest { repeat: true, ..req(6, 8, 8333) }).unwrap();
    assert_eq!(p.scan_time(LOAD).stall_us, 0);
    // Four images at 3 × 50 ms = 150 ms each: only image 0 is preloaded, so images 1, 2 and
    // 3 each load while the one before is shown, 50 ms short each.
    let p: SequencePlan = plan(&req(12, 8, 50_000)).unwrap();
    let t = p.scan_time(LOAD);
    assert_eq!(t.stall_us, 3 * 50_000);
    assert_eq!(t.total_us(), 12 * 50_000 + 150_000);
    // Repeating: the wrap back to image 0 loads it again while image 3 is shown.
    let p: SequencePlan = plan(&PlanRequest { repeat: true, ..req(12, 8, 50_000) }).unwrap();
    assert_eq!(p.scan_time(LOAD).stall_us, 4 * 50_000);
    // 3 × 66 667 µs = 200 001 µs ≥ 200 000: no stall; 3 × 66 666 = 199 998: 2 µs each.
    let p: SequencePlan = plan(&req(12, 8, 66_667)).unwrap();
    assert_eq!(p.scan_time(LOAD).stall_us, 0);
    let p: SequencePlan = plan(&req(12, 8, 66_666)).unwrap();
    assert_eq!(p.scan_time(LOAD).stall_us, 3 * 2);
    // Per-image load times: only a slow image 2 (shown after image 1) stalls.
    let p: SequencePlan = plan(&req(12, 8, 50_000)).unwrap();
    let t = p.scan_time_with(|image| if image == 2 { 170_000 } else { 100_000 });
    assert_eq!((t.stall_us, t.worst_stall), (20_000, Some((2, 20_000))));
}

#[test]
fn b0_exposure_minimum() {
    for bits in 1..=8u8 {
        let min = [235, 700, 1570, 1700, 2000, 2500, 4500, 8333][bits as usize - 1];
        let ok: SequencePlan = plan(&req(3, bits, min)).unwrap();
        assert_eq!(status(&ok), 0, "{bits}-bit at {min}");
        let bad: SequencePlan = plan(&req(3, bits, min - 1)).unwrap();
        assert_eq!(status(&bad), B0_EXPOSURE, "{bits}-bit at {}", min - 1);
        assert!(matches!(validate(&bad).findings[0], Finding::ExposureTooShort { .. }));
    }
}

#[test]
fn b0_exposure_above_period() {
    let e = [entry(TriggerType::Internal, 0, 1).buffer_swap(true)];
    assert_eq!(status(&manual(&e, 1000, 1000, TriggerMode::InternalOrExternal, false)), 0);
    // Also b4: period − exposure = −1 µs is below 230 µs.
    assert_eq!(
        status(&manual(&e, 1001, 1000, TriggerMode::InternalOrExternal, false)),
        B0_EXPOSURE | B4_GAP
    );
}

#[test]
fn b1_pattern_number() {
    let m = |pat| {
        manual(
            &[entry(TriggerType::Internal, pat, 8).buffer_swap(true)],
            9000,
            9000,
            TriggerMode::InternalOrExternal,
            false,
        )
    };
    assert_eq!(status(&m(2)), 0);
    assert_eq!(status(&m(3)), B1_PATTERN);
    let m5 = |pat| {
        manual(
            &[entry(TriggerType::Internal, pat, 5).buffer_swap(true)],
            9000,
            9000,
            TriggerMode::InternalOrExternal,
            false,
        )
    };
    assert_eq!(status(&m5(3)), 0);
    assert_eq!(status(&m5(4)), B1_PATTERN);
}

#[test]
fn b2_trig_out_prev() {
    let mode = TriggerMode::InternalOrExternal;
    let a = entry(TriggerType::Internal, 0, 1).buffer_swap(true);
    let b = entry(TriggerType::Internal, 1, 1).trig_out_prev(true);
    // Sharing TRIG_OUT_1 with a previous pattern without black: fine.
    assert_eq!(status(&manual(&[a, b], 1000, 1000, mode, false)), 0);
    // After a black fill: overlapping black sectors.
    let a_black = a.insert_black(true);
    assert_eq!(status(&manual(&[a_black, b], 1000, 1230, mode, false)), B2_TRIG_OUT);
    // Every entry continuing TRIG_OUT_1: continuous request.
    let all = [a.trig_out_prev(true), b];
    let v = validate(&manual(&all, 1000, 1000, mode, false));
    assert_eq!(v.status.0, B2_TRIG_OUT);
    assert!(v.findings.contains(&Finding::TrigOutContinuous));
}

#[test]
fn b3_black_before_external() {
    let mode = TriggerMode::InternalOrExternal;
    let a = entry(TriggerType::Internal, 0, 1).buffer_swap(true);
    let x = entry(TriggerType::ExternalPositive, 1, 1);
    assert_eq!(status(&manual(&[a, x], 1000, 1000, mode, false)), B3_NO_BLACK);
    assert_eq!(status(&manual(&[a.insert_black(true), x], 1000, 1230, mode, false)), 0);
    // The first entry's predecessor is the last one only when repeating.
    let first = [x.buffer_swap(true), entry(TriggerType::Continue, 1, 1)];
    assert_eq!(status(&manual(&first, 1000, 1000, mode, false)), 0);
    assert_eq!(status(&manual(&first, 1000, 1000, mode, true)), B3_NO_BLACK);
    // The rule names the entry's trigger type, so it holds in VSYNC mode too.
    assert_eq!(status(&manual(&[a, x], 1000, 1000, TriggerMode::Vsync, false)), B3_NO_BLACK);
    // And the planner sets black before every triggered pattern itself.
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::ExternalPositive,
        repeat: true,
        period_us: Some(1230),
        ..req(4, 1, 1000)
    })
    .unwrap();
    assert_eq!(status(&p), 0);
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::ExternalPositive,
        insert_black: Some(false),
        period_us: Some(1000),
        ..req(4, 1, 1000)
    })
    .unwrap();
    assert_eq!(status(&p), B3_NO_BLACK);
}

#[test]
fn b4_period_margin() {
    let mode = TriggerMode::InternalOrExternal;
    let a = entry(TriggerType::Internal, 0, 1).buffer_swap(true);
    assert_eq!(status(&manual(&[a], 1000, 1230, mode, false)), 0);
    assert_eq!(status(&manual(&[a], 1000, 1229, mode, false)), B4_GAP);
    assert_eq!(status(&manual(&[a], 1000, 1001, mode, false)), B4_GAP);
    // Black fill needs the 230 µs too, even when exposure = period.
    let black = a.insert_black(true);
    assert_eq!(status(&manual(&[black], 1000, 1000, mode, false)), B4_GAP);
    assert_eq!(status(&manual(&[black], 1000, 1230, mode, false)), 0);
    let v = validate(&manual(&[a], 1000, 1229, mode, false));
    let text = v.findings[0].to_string();
    assert!(text.contains("229") && text.contains("230"), "{text}");
}

#[test]
fn variable_exposure_checks_each_step() {
    let mut p: SequencePlan<1824, 256> =
        plan(&PlanRequest { variable_exposure: true, ..req(6, 8, 10_000) }).unwrap();
    assert_eq!(p.trigger_mode, TriggerMode::VarExpInternalOrExternal);
    assert_eq!(validate(&p).status.0, 0);
    p.steps_mut()[4].exposure_us = 8332;
    p.steps_mut()[4].period_us = 8332;
    let v = validate(&p);
    assert_eq!(v.status.0, B0_EXPOSURE);
    assert!(matches!(v.findings[0], Finding::ExposureTooShort { entry: 4, .. }));
}

/// TI's SDK (`lcr4500.cpp`) sets black fill on every pattern whose trigger is not internal,
/// and on the pattern before an externally triggered one; internal ones with exposure =
/// period get none.
#[test]
fn externally_triggered_patterns_get_black_fill() {
    let p: SequencePlan = plan(&PlanRequest {
        trigger: Trigger::ExternalPositive,
        trigger_first_only: true,
        period_us: Some(10_000),
        ..req(6, 8, 10_000)
    })
    .unwrap();
    let black: Vec<bool> = p.steps().iter().map(|s| s.entry.insert_black).collect();
    assert_eq!(black, [true, false, false, false, false, false]);
    assert_eq!(p.steps()[0].entry.trigger, TriggerType::ExternalPositive);
    // Every pattern triggered: black fill on all, and the default period leaves room for it.
    let p: SequencePlan =
        plan(&PlanRequest { trigger: Trigger::ExternalPositive, ..req(3, 8, 10_000) }).unwrap();
    assert!(p.steps().iter().all(|s| s.entry.insert_black));
    assert_eq!(p.period_us, 10_000 + 230);
}

/// A link whose device validates everything and reports `hw` as its hardware status once
/// the validate command was sent (init-OK only before).
struct StatusLink {
    hw: u8,
    sent: Vec<u16>,
}

impl fringe_firmware::sequence::send::Link for StatusLink {
    type Error = std::convert::Infallible;
    fn send(&mut self, msg: &fringe_protocol::Message) -> Result<(), Self::Error> {
        self.sent.push(msg.code());
        Ok(())
    }
    fn validation_status(&mut self) -> Result<fringe_protocol::lut::ValidationStatus, Self::Error> {
        Ok(fringe_protocol::lut::ValidationStatus(0))
    }
    fn delay_ms(&mut self, _ms: u32) {}
    fn hardware_status(
        &mut self,
    ) -> Result<Option<fringe_protocol::command::system::HardwareStatus>, Self::Error> {
        let validated = self.sent.contains(&0x1A1A);
        Ok(Some(fringe_protocol::command::system::HardwareStatus(if validated {
            self.hw
        } else {
            0x01
        })))
    }
}

/// With TI's SDK bring-up, a hardware status with the sequencer-abort bit (b6) after
/// validation stops before the start, with a message naming it; a clean status (b0 only)
/// starts the sequence.
#[test]
fn hardware_fault_after_validation_stops_before_start() {
    use fringe_firmware::sequence::send::{SendOptions, execute};
    let p: SequencePlan = plan(&req(3, 8, 10_000)).unwrap();
    let mut link = StatusLink { hw: 0x41, sent: Vec::new() };
    let e = execute(&mut link, &p, &SendOptions::ti_sdk()).unwrap_err();
    assert!(e.to_string().contains("sequencer aborted") && e.to_string().contains("validation"));
    assert_eq!(link.sent.last(), Some(&0x1A1A), "no start after the fault");
    let mut link = StatusLink { hw: 0x01, sent: Vec::new() };
    execute(&mut link, &p, &SendOptions::ti_sdk()).unwrap();
    assert_eq!(link.sent.last(), Some(&0x1A24));
    assert_eq!(link.sent[..2], [0x0200, 0x1A24], "power normal, then stop");
}
