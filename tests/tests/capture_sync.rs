//! Synchronized capture on the virtual rig: the emulator's sequencer triggers the simulated
//! camera; every injected fault must be detected, named and recovered by a retry with frames
//! byte-identical to an undisturbed capture; a capture interrupted at any frame and resumed
//! must give the same bytes as an uninterrupted one.

use std::collections::BTreeMap;
use std::path::Path;

use fringe_capture::session::{self, CaptureRequest, Hooks, PatternRequest, SimRequest};
use fringe_capture::store::{FRAMES_FILE, FrameRecord, partial_path};
use fringe_capture::{CaptureError, CaptureOptions, FrameFormat};
use fringe_recon::Orientation;
use fringe_recon::pipeline::Progress;
use fringe_sim::rig::{Fault, FaultKind, Pace};

struct Quiet;

impl Progress for Quiet {
    fn stage(&mut self, _: &str, _: u64) {}
    fn set(&mut self, _: u64) {}
    fn finish(&mut self) {}
}

fn request(format: FrameFormat) -> CaptureRequest {
    CaptureRequest {
        patterns: PatternRequest {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps: 4,
            frequencies: vec![73, 64, 56],
            shift: 1,
            offset: 0.0,
            gamma: None,
            bit_depth: 8,
            gray: false,
            gray_frequency: None,
        },
        rig: SimRequest {
            scene: "demo".into(),
            seed: 11,
            noise: 2.0,
            camera: [96, 80],
            rig_file: None,
        },
        format,
    }
}

fn run(
    req: &CaptureRequest,
    out: &Path,
    faults: &[Fault],
    retries: u32,
    stop_after: Option<usize>,
) -> (Result<session::Finished, CaptureError>, Vec<String>) {
    let mut notes = Vec::new();
    let hooks = Hooks {
        faults,
        pace: Pace::Fast,
        options: CaptureOptions { retries, stop_after_frames: stop_after, ..Default::default() },
        progress: &mut Quiet,
        note: &mut |m: &str| notes.push(m.to_owned()),
    };
    let r = session::start(req, out, hooks);
    (r, notes)
}

/// Every frame file of a capture folder, by name.
fn frames(dir: &Path, ext: &str) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .map(|p| {
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
        })
        .collect()
}

fn records(dir: &Path) -> Vec<FrameRecord> {
    std::fs::read_to_string(dir.join(FRAMES_FILE))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_clean_capture_is_complete_and_in_sync() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("clean");
    let (r, notes) = run(&request(FrameFormat::Png), &out, &[], 2, None);
    let done = r.unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    assert_eq!((done.report.attempts, done.report.written), (1, 12));
    assert!(!partial_path(&out).exists());
    let spec = fringe_recon::capture::CaptureSpec::load(&out).unwrap();
    assert_eq!(spec.images.files.len(), 12);
    let recs = records(&out);
    assert_eq!(recs.len(), 12);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!((r.pattern, r.frame_id, r.status.as_str()), (i, Some(i as u64), "ok"));
    }
    // Device timestamps are spaced by exactly the planned period.
    let p = u64::from(done.plan.sync.period_us) * 1000;
    let t: Vec<u64> = recs.iter().map(|r| r.timestamp_ns.unwrap()).collect();
    assert!(t.windows(2).all(|w| w[1] - w[0] == p), "{t:?} vs {p}");
    // The camera window lies inside each pattern's period and covers its light (8-bit).
    let s = done.plan.sync;
    assert!(s.camera_start_ns <= 0);
    assert!(
        s.camera_start_ns + i64::from(s.camera_exposure_us) * 1000
            >= i64::from(s.exposure_us) * 1000
    );
    // The frames are the simulator's own renders of each pattern (no mix-up, no blend).
    let sim = request(FrameFormat::Png).prepare().unwrap().sim;
    for (i, name) in spec.images.files.iter().enumerate() {
        let img = image::open(out.join(name)).unwrap().into_luma8();
        assert_eq!(img.into_raw(), sim.render(i).data, "{name}");
    }
}

#[test]
fn every_fault_is_detected_named_and_recovered_byte_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let req = request(FrameFormat::Bmp);
    let clean = tmp.path().join("clean");
    run(&req, &clean, &[], 0, None).0.unwrap();
    let reference = frames(&clean, "bmp");
    assert_eq!(reference.len(), 12);
    for kind in FaultKind::ALL {
        let fault = Fault { kind, pattern: 5 };
        let out = tmp.path().join(kind.name());
        let (r, notes) = run(&req, &out, &[fault], 2, None);
        let done = r.unwrap_or_else(|e| panic!("{fault}: {e}"));
        assert_eq!(done.report.failures.len(), 1, "{fault}: {notes:?}");
        let failure = &done.report.failures[0];
        assert_eq!(failure.fault.name(), kind.name(), "{fault}: {failure}");
        // A duplicate shows in the slot after its pattern; a NACK before any frame.
        let slot = match kind {
            FaultKind::ProjectorNack => None,
            FaultKind::DuplicateFrame => Some(6),
            _ => Some(5),
        };
        assert_eq!(failure.pattern, slot, "{fault}: {failure}");
        assert!(notes[0].contains(kind.name()), "{notes:?}");
        let recs = records(&out);
        assert!(recs.iter().any(|r| r.status == kind.name() && r.attempt == 1), "{fault}");
        assert_eq!(frames(&out, "bmp"), reference, "{fault}: frames differ");

        // Without retries: a non-zero result naming the fault, and no complete folder.
        let out0 = tmp.path().join(format!("{}-0", kind.name()));
        let (r, _) = run(&req, &out0, &[fault], 0, None);
        match r {
            Err(CaptureError::SyncFailed { message, .. }) => {
                assert!(message.contains(kind.name()), "{message}")
            }
            other => panic!("{fault} with --retries 0: {other:?}"),
        }
        assert!(!out0.exists());
        let partial = partial_path(&out0);
        assert!(!partial.join("capture.toml").exists());
    }
}

#[test]
fn an_interrupted_capture_resumes_to_identical_frames_at_every_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let req = request(FrameFormat::Bmp);
    let clean = tmp.path().join("clean");
    run(&req, &clean, &[], 0, None).0.unwrap();
    let reference = frames(&clean, "bmp");
    for k in 0..12 {
        let out = tmp.path().join(format!("cut{k}"));
        let (r, _) = run(&req, &out, &[], 2, Some(k));
        assert!(matches!(r, Err(CaptureError::Interrupted { .. })), "cut at {k}: {r:?}");
        assert!(!out.exists());
        let partial = partial_path(&out);
        assert_eq!(frames(&partial, "bmp").len(), k);
        let hooks = Hooks {
            faults: &[],
            pace: Pace::Fast,
            options: CaptureOptions::default(),
            progress: &mut Quiet,
            note: &mut |_| {},
        };
        let done = session::resume(&partial, hooks).unwrap();
        assert_eq!((done.report.kept, done.report.written), (k, 12 - k));
        assert!(!partial.exists());
        assert_eq!(frames(&out, "bmp"), reference, "cut at {k}");
    }
    // A torn frame (length differs from its record) is captured again.
    let out = tmp.path().join("torn");
    run(&req, &out, &[], 2, Some(4)).0.unwrap_err();
    let partial = partial_path(&out);
    std::fs::write(partial.join("f73_s2.bmp"), b"BM").unwrap();
    let hooks = Hooks {
        faults: &[],
        pace: Pace::Fast,
        options: CaptureOptions::default(),
        progress: &mut Quiet,
        note: &mut |_| {},
    };
    let done = session::resume(&partial, hooks).unwrap();
    assert_eq!(done.report.written, 9);
    assert_eq!(frames(&out, "bmp"), reference);
}

/// Opt-in hardware check (`FRINGE_HW=1`, one thread): the rig's USB3 Vision camera
/// enumerates through libusb.
#[test]
fn hardware_camera_enumerates() {
    if std::env::var_os("FRINGE_HW").is_none() {
        eprintln!("skipped: set FRINGE_HW=1 with the rig connected");
        return;
    }
    let cameras = fringe_rig::devices::list_cameras().expect("USB available");
    assert!(!cameras.is_empty(), "no USB3 Vision camera found");
}
