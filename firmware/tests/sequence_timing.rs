//! Every timing rule on both sides of its limit. Limits restated from PROTOCOL.md §3.4 and
//! the LightCrafter 4500 user's guide, not imported from the crate.

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::timing::{
    CameraTiming, SyncError, TimingError, check_exposure, load_stall_us, min_period_us,
    plan_camera, trig_out_delay_ns,
};

/// Minimum exposure per depth 1…8 (µs).
const MIN_EXPOSURE: [u32; 8] = [235, 700, 1570, 1700, 2000, 2500, 4500, 8333];
/// Exposure must equal the period or be at least this much shorter; black fill needs it too.
const GAP: u32 = 230;
/// TI SDK maximum exposure/period (µs).
const MAX: u32 = 200_000_000;
/// Worst-case image load (µs): 200 ms.
const LOAD: u32 = 200_000;

fn depth(bits: u8) -> BitDepth {
    BitDepth::new(bits).unwrap()
}

#[test]
fn minimum_exposure_per_depth() {
    for (i, &min) in MIN_EXPOSURE.iter().enumerate() {
        let d = depth(i as u8 + 1);
        assert_eq!(d.min_exposure_us(), min);
        assert_eq!(check_exposure(d, min, min, false), Ok(()), "{d} at minimum");
        assert_eq!(
            check_exposure(d, min - 1, min - 1, false),
            Err(TimingError::ExposureTooShort { exposure_us: min - 1, depth: d, min_us: min }),
            "{d} below minimum"
        );
    }
}

#[test]
fn exposure_equals_period_or_230_shorter() {
    let d = depth(1);
    let e = 1000;
    assert_eq!(check_exposure(d, e, e, false), Ok(()));
    assert_eq!(check_exposure(d, e, e + GAP, false), Ok(()));
    assert_eq!(
        check_exposure(d, e, e + GAP - 1, false),
        Err(TimingError::GapTooShort { gap_us: GAP - 1, exposure_us: e, period_us: e + GAP - 1 })
    );
    assert!(matches!(check_exposure(d, e, e + 1, false), Err(TimingError::GapTooShort { .. })));
}

#[test]
fn exposure_not_above_period() {
    let d = depth(8);
    assert_eq!(check_exposure(d, 10_000, 10_000, false), Ok(()));
    assert_eq!(
        check_exposure(d, 10_001, 10_000, false),
        Err(TimingError::ExposureAbovePeriod { exposure_us: 10_001, period_us: 10_000 })
    );
}

#[test]
fn black_fill_needs_230() {
    let d = depth(1);
    assert_eq!(check_exposure(d, 1000, 1000 + GAP, true), Ok(()));
    assert!(matches!(
        check_exposure(d, 1000, 1000, true),
        Err(TimingError::NoRoomForBlack { gap_us: 0, .. })
    ));
    // 229 is already a plain gap violation; the black rule is the only one at 0.
    assert!(check_exposure(d, 1000, 1000 + GAP - 1, true).is_err());
}

#[test]
fn maximum_exposure_and_period() {
    let d = depth(8);
    assert_eq!(check_exposure(d, MAX, MAX, false), Ok(()));
    assert!(matches!(
        check_exposure(d, MAX + 1, MAX + 1, false),
        Err(TimingError::TooLong { what: "exposure", .. })
    ));
    assert!(matches!(
        check_exposure(d, MAX - GAP, MAX + 1, false),
        Err(TimingError::TooLong { what: "period", .. })
    ));
}

#[test]
fn shortest_period() {
    assert_eq!(min_period_us(1000, 1000, false), 1000);
    assert_eq!(min_period_us(1000, 999, false), 1000);
    // Needing even 1 µs more forces the 230 µs gap.
    assert_eq!(min_period_us(1000, 1001, false), 1000 + GAP);
    assert_eq!(min_period_us(1000, 5000, false), 5000);
    assert_eq!(min_period_us(1000, 0, true), 1000 + GAP);
}

#[test]
fn image_load_stall() {
    assert_eq!(load_stall_us(u64::from(LOAD), LOAD), 0);
    assert_eq!(load_stall_us(u64::from(LOAD) + 1, LOAD), 0);
    assert_eq!(load_stall_us(u64::from(LOAD) - 1, LOAD), 1);
    assert_eq!(load_stall_us(150_000, LOAD), 50_000);
}

#[test]
fn trig_out_delay_codes() {
    // 107.2 ns per step, 0xBB = 0, 0x00 = −20.05 µs, 0xD5 = +2.787 µs.
    assert_eq!(trig_out_delay_ns(0xBB), 0);
    assert_eq!(trig_out_delay_ns(0x00), -20046);
    assert_eq!(trig_out_delay_ns(0xD5), 2787);
}

#[test]
fn grey_camera_covers_the_pattern() {
    let cam = CameraTiming::fixed(10_000);
    let s = plan_camera(depth(8), &cam, None, None).unwrap();
    assert_eq!((s.exposure_us, s.period_us, s.camera_exposure_us), (10_000, 10_000, 10_000));
    assert_eq!(s.trig_out_rising, 0xBB);
    assert_eq!(s.camera_start_ns, 0);
}

#[test]
fn grey_trigger_delay_limit() {
    // TRIG_OUT_1 can come at most 20.046 µs early: a 20 046 ns camera delay still starts the
    // camera with the pattern, 20 047 ns does not.
    let mut cam = CameraTiming::fixed(10_000);
    cam.trigger_delay_ns = 20_046;
    let s = plan_camera(depth(8), &cam, None, None).unwrap();
    assert_eq!(s.trig_out_rising, 0x00);
    assert!(s.camera_start_ns <= 0);
    cam.trigger_delay_ns = 20_047;
    assert!(matches!(plan_camera(depth(8), &cam, None, None), Err(SyncError::TriggerDelay { .. })));
    // A delay between two steps: the camera starts up to one step early, so its window ends
    // before the next pattern and the period grows by the 230 µs gap.
    cam.trigger_delay_ns = 5_000;
    let s = plan_camera(depth(8), &cam, None, None).unwrap();
    assert!(s.camera_start_ns <= 0 && s.camera_start_ns > -108, "{s:?}");
    assert!(
        i64::from(s.camera_exposure_us) * 1000 + s.camera_start_ns
            >= i64::from(s.exposure_us) * 1000
    );
    assert!(s.period_us >= s.exposure_us + GAP, "{s:?}");
}

#[test]
fn grey_camera_max_exposure_limit() {
    let cam = CameraTiming {
        exposure_min_us: 100,
        exposure_max_us: 8333,
        readout_us: 0,
        trigger_delay_ns: 0,
    };
    let s = plan_camera(depth(8), &cam, None, None).unwrap();
    assert_eq!((s.exposure_us, s.camera_exposure_us), (8333, 8333));
    let cam = CameraTiming { exposure_max_us: 8332, ..cam };
    assert!(matches!(
        plan_camera(depth(8), &cam, None, None),
        Err(SyncError::CameraTooShort { needed_us: 8333, .. })
    ));
}

#[test]
fn binary_camera_inside_the_pattern() {
    let cam = CameraTiming {
        exposure_min_us: 1000,
        exposure_max_us: 1000,
        readout_us: 0,
        trigger_delay_ns: 3000,
    };
    let s = plan_camera(depth(1), &cam, None, None).unwrap();
    assert!(s.camera_start_ns >= 0 && s.camera_start_ns < 108, "{s:?}");
    assert!(s.camera_start_ns + 1_000_000 <= i64::from(s.exposure_us) * 1000);
    assert_eq!(s.period_us, s.exposure_us);
    // Given exposure: the window must fit, 1 µs less does not.
    let e = s.exposure_us;
    assert!(plan_camera(depth(1), &cam, Some(e), None).is_ok());
    assert!(matches!(
        plan_camera(depth(1), &cam, Some(e - 1), None),
        Err(SyncError::Mismatch { .. })
    ));
}

#[test]
fn readout_sets_the_period() {
    // Camera ready again after exposure + readout: period ≥ C + readout.
    let cam = CameraTiming {
        exposure_min_us: 10_000,
        exposure_max_us: 10_000,
        readout_us: 100,
        trigger_delay_ns: 0,
    };
    let s = plan_camera(depth(8), &cam, Some(10_000), None).unwrap();
    assert_eq!(s.period_us, 10_000 + GAP);
    assert!(matches!(
        plan_camera(depth(8), &cam, Some(10_000), Some(10_099)),
        Err(SyncError::PeriodTooShort { needed_us: 10_100, .. })
    ));
    // 10 100 satisfies the camera but breaks the 230 µs rule; 10 230 is fine.
    assert!(matches!(
        plan_camera(depth(8), &cam, Some(10_000), Some(10_100)),
        Err(SyncError::Timing(TimingError::GapTooShort { .. }))
    ));
    assert!(plan_camera(depth(8), &cam, Some(10_000), Some(10_000 + GAP)).is_ok());
    // Binary: a longer steady exposure costs nothing, so exposure = period = C + readout.
    let s = plan_camera(depth(1), &cam, None, None).unwrap();
    assert_eq!((s.exposure_us, s.period_us), (10_100, 10_100));
}
