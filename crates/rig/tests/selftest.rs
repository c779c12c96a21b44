//! `fringe dlp selftest`'s library against the DLPC350 emulator: every step passes on a
//! healthy device, and a device that cannot play the sequence fails at a named step with the
//! reason in plain words. Facts restated: flash IDs 0x0020/0x227E (M29W128GL), validation
//! status bit 1 = pattern numbers invalid / images missing.

use fringe_protocol::Device;
use fringe_rig::Emulator;
use fringe_rig::emulator::Mode;
use fringe_rig::selftest::{SelftestTiming, selftest};

#[test]
fn healthy_emulator_passes_every_step() {
    let mut d = Device::new(Emulator::new().with_images(4));
    let r = selftest(&mut d, SelftestTiming::none());
    assert!(r.passed(), "{r}");
    let steps: Vec<&str> = r.steps.iter().map(|s| s.step).collect();
    assert_eq!(
        steps,
        [
            "hardware status",
            "system status",
            "main status",
            "versions",
            "firmware tag",
            "images in flash",
            "flash IDs",
            "upload sequence",
            "validate",
            "start",
            "stop"
        ]
    );
    let text = r.to_string();
    assert!(text.contains("manufacturer 0x0020, device 0x227E"), "{text}");
    assert!(text.contains("application 4.4.0"), "{text}");
    assert!(text.contains("sequencer running") && text.contains("sequencer stopped"), "{text}");
    assert!(text.ends_with("self-test passed (11 steps)"), "{text}");
    // Back in the application firmware, sequencer stopped.
    assert_eq!(d.transport().mode(), Mode::Application);
}

#[test]
fn a_device_without_images_fails_at_a_named_step_in_plain_words() {
    // No firmware image: 0 images in flash, so image 0 of the sequence does not exist.
    let mut d = Device::new(Emulator::new());
    let r = selftest(&mut d, SelftestTiming::none());
    assert!(!r.passed());
    let f = r.first_failure().unwrap();
    assert!(["upload sequence", "validate"].contains(&f.step), "{r}");
    let why = f.outcome.as_ref().unwrap_err();
    assert!(why.contains("refused") || why.contains("rejects"), "{why}");
    // The reads before it still passed, the steps after it are named as not run.
    assert!(r.steps[..6].iter().all(|s| s.outcome.is_ok()), "{r}");
    assert!(r.steps.last().unwrap().outcome.as_ref().unwrap_err().contains("not run"), "{r}");
    assert!(r.to_string().contains("self-test FAILED"), "{r}");
}
