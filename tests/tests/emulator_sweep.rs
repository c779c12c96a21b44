//! The offline validator against the DLPC350 emulator over a seeded random sweep of plans:
//! for every plan, the status byte the emulator's validate command reports equals the one the
//! offline validator computed (so the emulator accepts exactly the plans the validator
//! accepts), and the emulator starts exactly the plans without error bits.

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, Trigger, plan};
use fringe_firmware::sequence::send::{LutStyle, SendOptions, setup_messages};
use fringe_firmware::sequence::validate::validate_with_flash;
use fringe_protocol::command::pattern::{
    GetValidationStatus, PatternDisplay, PatternSource, ValidateSequence,
};
use fringe_protocol::lut::{LedSelect, PatternLutEntry};
use fringe_protocol::{Device, Message};
use fringe_rig::Emulator;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PLANS: usize = 3000;
const IMAGES_IN_FLASH: u32 = 40;

type Plan = SequencePlan<1824, 256>;

fn random_request(rng: &mut ChaCha8Rng) -> PlanRequest {
    let depth = BitDepth::new(rng.random_range(1..=8)).unwrap();
    let var = rng.random_bool(0.2);
    let count: usize =
        if rng.random_bool(0.1) { rng.random_range(1..=128) } else { rng.random_range(1..=30) };
    let min = depth.min_exposure_us();
    // Exposures around the depth's minimum, sometimes far above.
    let exposure = match rng.random_range(0..4) {
        0 => min.saturating_sub(rng.random_range(0..=50)),
        1 => min + rng.random_range(0..=50),
        2 => rng.random_range(0..=20_000),
        _ => rng.random_range(min..=200_000),
    };
    let period = match rng.random_range(0..5) {
        0 => None,
        1 => Some(exposure),
        2 => Some(exposure + rng.random_range(1..=260)),
        3 => Some(exposure.saturating_sub(rng.random_range(0..=300))),
        _ => Some(exposure + rng.random_range(0..=5000)),
    };
    let trigger =
        [Trigger::Internal, Trigger::ExternalPositive, Trigger::ExternalNegative, Trigger::Vsync]
            [rng.random_range(0..4)];
    let images = count.div_ceil(usize::from(depth.patterns_per_image()));
    let image_start =
        rng.random_range(0..=(IMAGES_IN_FLASH as usize + 2).saturating_sub(images).min(255)) as u8;
    PlanRequest {
        count,
        depth,
        image_start,
        trigger,
        trigger_first_only: rng.random_bool(0.3),
        source: if rng.random_bool(0.8) { PatternSource::Flash } else { PatternSource::VideoPort },
        led: LedSelect::new(rng.random_range(0..=7)).unwrap(),
        exposure_us: exposure,
        period_us: period,
        repeat: rng.random_bool(0.5),
        invert: rng.random_bool(0.1),
        insert_black: match rng.random_range(0..4) {
            0 => Some(true),
            1 => Some(false),
            _ => None,
        },
        variable_exposure: var,
    }
}

/// Random edits of a planned sequence: flags, pattern numbers, depths, per-step timing.
fn mutate(p: &mut Plan, rng: &mut ChaCha8Rng) {
    let var = p.is_var_exp();
    let n = p.steps().len();
    for _ in 0..rng.random_range(0..3) {
        let i = rng.random_range(0..n);
        let s = &mut p.steps_mut()[i];
        let e = s.entry;
        match rng.random_range(0..6) {
            0 => s.entry = e.trig_out_prev(!e.trig_out_prev),
            1 => s.entry = e.insert_black(!e.insert_black),
            2 => s.entry = e.buffer_swap(!e.buffer_swap),
            3 => {
                // A pattern number near the depth's limit.
                let per = e.depth().patterns_per_image();
                let pat = (per + rng.random_range(0..3))
                    .saturating_sub(2)
                    .min(PatternLutEntry::MAX_PATTERN);
                s.entry = PatternLutEntry::new(e.trigger, pat, e.depth().get(), e.led)
                    .unwrap()
                    .invert(e.invert)
                    .insert_black(e.insert_black)
                    .buffer_swap(e.buffer_swap)
                    .trig_out_prev(e.trig_out_prev);
            }
            4 => {
                let depth = rng.random_range(1..=8);
                let pat = e.pattern().min(23);
                s.entry = PatternLutEntry::new(e.trigger, pat, depth, e.led)
                    .unwrap()
                    .insert_black(e.insert_black)
                    .buffer_swap(e.buffer_swap);
            }
            _ if var => {
                s.exposure_us = s.exposure_us.saturating_sub(rng.random_range(0..400));
                s.period_us = s.exposure_us + rng.random_range(0..400);
            }
            _ => s.entry = e.trig_out_prev(true),
        }
    }
}

#[test]
fn emulator_agrees_with_offline_validation() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_0005);
    let mut device = Device::new(Emulator::new().with_images(IMAGES_IN_FLASH));
    let (mut planned, mut accepted, mut rejected, mut warned) = (0, 0, 0, 0);
    let mut mismatches = Vec::new();
    while planned < PLANS {
        let req = random_request(&mut rng);
        let Ok(mut p) = plan::<1824, 256>(&req) else { continue };
        if rng.random_bool(0.5) {
            mutate(&mut p, &mut rng);
        }
        planned += 1;
        let offline = validate_with_flash(&p, Some(IMAGES_IN_FLASH)).status;
        let opts = SendOptions {
            lut_style: if rng.random_bool(0.2) { LutStyle::PerEntry } else { LutStyle::Bulk },
            ..SendOptions::ti()
        };
        let mut msgs: Vec<Message> = Vec::new();
        setup_messages(&p, &opts, |m| {
            msgs.push(m);
            Ok::<(), ()>(())
        })
        .expect("planned sequences encode");
        for m in &msgs {
            device.send(m).unwrap_or_else(|e| panic!("plan {planned}: {} NACKed: {e}", m.name()));
        }
        device.write(&ValidateSequence).unwrap();
        let status = loop {
            let s = device.read(&GetValidationStatus).unwrap();
            if !s.busy() {
                break s;
            }
        };
        let same = status == offline;
        if !same || status.is_ok() != offline.is_ok() {
            mismatches.push(format!(
                "plan {planned}: emulator 0x{:02x}, offline 0x{:02x}, {req:?}",
                status.0, offline.0
            ));
        }
        let start = device.write(&PatternDisplay::Start);
        if offline.is_ok() {
            accepted += 1;
            if offline.0 != 0 {
                warned += 1;
            }
            assert!(start.is_ok(), "plan {planned}: start refused: {start:?}");
        } else {
            rejected += 1;
            assert!(start.is_err_and(|e| e.is_nack()), "plan {planned}: invalid plan started");
        }
    }
    eprintln!("{PLANS} plans: {accepted} accepted ({warned} with warnings), {rejected} rejected");
    assert!(
        mismatches.is_empty(),
        "{} of {PLANS} disagree:\n{}",
        mismatches.len(),
        mismatches[..mismatches.len().min(10)].join("\n")
    );
    // The sweep covers both outcomes in earnest.
    assert!(
        accepted > PLANS / 5 && rejected > PLANS / 5,
        "accepted {accepted}, rejected {rejected}"
    );
    assert!(warned > 50, "only {warned} plans with warnings");
}
