//! Flashing against the DLPC350 emulator: TI's procedure message for message, the paper's 12
//! patterns round trip, link cuts at every step with resume, and virtual-clock throughput.
//!
//! Facts restated from PROTOCOL.md §2.7/§5 (not imported): bootloader region 0x00000–0x1FFFF,
//! flash table at 0x20000, 128 KiB sectors (M29W128GL 0x0020/0x227E), ≤ 504-byte downloads,
//! checksum = u32 byte sum, busy = status bit 3.

use fringe_firmware::image::plan::startup_from_plan;
use fringe_firmware::image::synthetic::{SyntheticOptions, base_image};
use fringe_firmware::image::{
    Composite, CompressionChoice, FlashImage, ImageBuilder, SeqEntry, SplashLayout,
};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::pack_all;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, plan};
use fringe_protocol::{Device, Encoder};
use fringe_protocol::{Frame, Message, MessageAssembler, REPORT_LEN, Transport};
use fringe_rig::Emulator;
use fringe_rig::emulator::Mode;
use fringe_rig::flash::{FlashMode, FlashOptions, FlashTiming, NoProgress, flash};

const W: usize = 912;
const H: usize = 1140;

/// The paper's set: 3 frequencies × 4 phase steps, 8-bit vertical cosine fringes.
fn paper_patterns(periods: [f64; 3], phase0: f64) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for f in periods {
        for k in 0..4 {
            let row: Vec<u8> = (0..W)
                .map(|x| {
                    let ph = 2.0 * std::f64::consts::PI * f * x as f64 / W as f64
                        + std::f64::consts::FRAC_PI_2 * k as f64
                        + phase0;
                    (127.5 + 127.5 * ph.cos()).round() as u8
                })
                .collect();
            out.push(row.repeat(H));
        }
    }
    out
}

/// An image holding the patterns packed 3 per 8-bit composite, with the default sequence,
/// in TI's packed layout.
fn build_image(app_code_len: usize, patterns: &[Vec<u8>]) -> (Vec<u8>, Vec<Vec<u32>>) {
    build_image_in(SplashLayout::Packed, app_code_len, patterns)
}

/// [`build_image`] with the given splash layout.
fn build_image_in(
    layout: SplashLayout,
    app_code_len: usize,
    patterns: &[Vec<u8>],
) -> (Vec<u8>, Vec<Vec<u32>>) {
    let base =
        base_image(&SyntheticOptions { app_code_len, tag: b"fringe test", ..Default::default() });
    let parsed = FlashImage::parse(&base).unwrap();
    let mut b = ImageBuilder::from_image(&parsed);
    b.set_layout(layout);
    let depth = BitDepth::new(8).unwrap();
    let refs: Vec<&[u8]> = patterns.iter().map(|p| p.as_slice()).collect();
    let comps = pack_all(depth, &refs).unwrap();
    for c in &comps {
        b.append_splash(
            &Composite::from_planes(W as u16, H as u16, c).unwrap(),
            CompressionChoice::Auto,
        )
        .unwrap();
    }
    let p: SequencePlan = plan(&PlanRequest::new(patterns.len(), depth, 50_000)).unwrap();
    let mut entries = vec![SeqEntry::default(); p.steps().len()];
    b.set_startup(&startup_from_plan(&p, &mut entries, true).unwrap()).unwrap();
    (b.build().unwrap(), comps)
}

fn emu_opts(mode: FlashMode) -> FlashOptions {
    FlashOptions { mode, timing: FlashTiming::none(), ..FlashOptions::default() }
}

fn flash_contents(emu: &Emulator, len: usize) -> Vec<u8> {
    emu.flash().to_vec(0, len)
}

/// Records every message (decoded) and reconnect going through.
struct Recorder<'a> {
    inner: &'a mut Emulator,
    asm: MessageAssembler,
    log: Vec<String>,
}

impl Transport for Recorder<'_> {
    type Error = <Emulator as Transport>::Error;
    fn write_report(&mut self, r: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        if let Ok(Some(frame)) = self.asm.push(r) {
            self.log.push(describe(&frame));
        }
        self.inner.write_report(r)
    }
    fn read_report(&mut self, r: &mut [u8; REPORT_LEN], t: u32) -> Result<bool, Self::Error> {
        self.inner.read_report(r, t)
    }
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.log.push("reconnect".into());
        self.inner.reconnect()
    }
    fn delay_ms(&mut self, ms: u32) {
        self.inner.delay_ms(ms)
    }
}

fn describe(frame: &Frame) -> String {
    let code = frame.code();
    let flags = frame.flags().0;
    match Message::from_frame(frame) {
        Ok(Message::DownloadData(d)) => {
            format!("{code:04x}/{flags:02x} {} bytes", d.as_bytes().len())
        }
        Ok(m) => format!("{code:04x}/{flags:02x} {m:?}"),
        Err(e) => format!("{code:04x} undecodable: {e}"),
    }
}

/// Flashes `image` to `emu` through a [`Recorder`]; returns the report and the decoded log.
fn recorded_flash(
    emu: &mut Emulator,
    image: &[u8],
    mode: FlashMode,
) -> (fringe_rig::flash::FlashReport, Vec<String>) {
    let mut rec = Recorder { inner: emu, asm: MessageAssembler::new(), log: Vec::new() };
    let mut dev = Device::with_encoder(&mut rec, Encoder::ti());
    let report = flash(&mut dev, image, &emu_opts(mode), &mut NoProgress).unwrap();
    assert!(report.verified);
    (report, rec.log)
}

/// Collapses runs of status reads (their number depends on the erase/checksum time) into
/// one "STATUS xN" line.
fn collapse_status(log: Vec<String>) -> Vec<String> {
    let mut seq: Vec<String> = Vec::new();
    let mut run = 0;
    for l in log.into_iter().chain(std::iter::once(String::new())) {
        if l == "0015/c0 BootloaderInfo(BootloaderInfo(Checksum))" {
            run += 1;
            continue;
        }
        if run > 0 {
            seq.push(format!("STATUS x{run}"));
            run = 0;
        }
        if !l.is_empty() {
            seq.push(l);
        }
    }
    seq
}

#[test]
fn full_mode_sends_ti_upload_routine_message_for_message() {
    let (image, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.0));
    let len = image.len();
    let mut emu = Emulator::new();
    let (_, log) = recorded_flash(&mut emu, &image, FlashMode::Full);
    let seq = collapse_status(log);
    let s: Vec<&str> = seq.iter().map(|s| s.as_str()).collect();
    // S2: enter (no ACK, flags 0x00), re-open, enter again, IDs, flash type 0.
    assert!(s[0].starts_with("3001/00"), "{}", s[0]);
    assert_eq!(s[1], "reconnect");
    assert!(s[2].starts_with("3001/00"));
    assert!(s[3].contains("ManufacturerId") && s[3].starts_with("0015/c0"));
    assert!(s[4].contains("DeviceId") && s[4].starts_with("0015/c0"));
    assert!(s[5].starts_with("002f/40") && s[5].contains("SetFlashType(0)"), "{}", s[5]);
    // Erase sectors 1 (0x20000) .. the one holding the file end, each: address, erase, poll.
    let last = len / 0x20000; // len is not a multiple of 128 KiB here
    let mut i = 6;
    for sector in 1..=last {
        assert!(
            s[i].starts_with("0029/40") && s[i].contains(&format!("address: {}", sector * 0x20000)),
            "{}",
            s[i]
        );
        assert!(s[i + 1].starts_with("0028/40"), "{}", s[i + 1]);
        assert!(s[i + 2].starts_with("STATUS x"), "{}", s[i + 2]);
        i += 3;
    }
    // Address 0x20000, size = len − 0x20000, then 504-byte chunks (no ACK).
    assert!(s[i].starts_with("0029/40") && s[i].contains("address: 131072"), "{}", s[i]);
    assert!(
        s[i + 1].starts_with("002c/40") && s[i + 1].contains(&format!("size: {}", len - 0x20000))
    );
    i += 2;
    let chunks = (len - 0x20000).div_ceil(504);
    for c in 0..chunks {
        let n = if c + 1 == chunks { len - 0x20000 - 504 * c } else { 504 };
        assert_eq!(s[i + c], format!("0025/00 {n} bytes"));
    }
    i += chunks;
    // Compute checksum (no ACK), poll, read, exit 0x02 (no ACK), re-open.
    // (≥ 1 busy poll, then the read of the checksum: the same 0015/0x00 message.)
    assert!(s[i].starts_with("0026/00"), "{}", s[i]);
    let n: usize = s[i + 1].strip_prefix("STATUS x").unwrap().parse().unwrap();
    assert!(n >= 2, "{}", s[i + 1]);
    assert!(
        s[i + 2].starts_with("0030/00") && s[i + 2].contains("ExitProgrammingMode"),
        "{}",
        s[i + 2]
    );
    assert_eq!(s[i + 3], "reconnect");
    assert_eq!(s.len(), i + 4);
    assert_eq!(emu.mode(), Mode::Application);
    assert!(emu.bootloader_intact() && emu.bootloader_touches().is_empty());
    assert_eq!(flash_contents(&emu, len)[0x20000..], image[0x20000..]);
}

/// Differential flashing where every sector differs (here: an erased device, whose blank
/// sectors a partial update would program without erasing) sends, after its comparison,
/// exactly what `--full` sends: every sector erased, one address/size/download run, the
/// checksum of that run. Nothing precedes the first 0x3001 and no status read follows the
/// flash IDs (the device is idle).
#[test]
fn differential_with_every_sector_dirty_is_ti_sequence() {
    // ~470 KB: sectors 0x20000, 0x40000, 0x60000.
    let (image, _) = build_image(300_000, &paper_patterns([70.0, 64.0, 59.0], 0.0)[..3]);
    assert!(image.len() > 0x60000 && image.len() < 0x80000, "{}", image.len());
    let (full, full_log) = recorded_flash(&mut Emulator::new(), &image, FlashMode::Full);
    let (diff, diff_log) = recorded_flash(&mut Emulator::new(), &image, FlashMode::Differential);
    let full_log = collapse_status(full_log);
    let mut diff_log = collapse_status(diff_log);
    assert_eq!((full.sectors_erased, diff.sectors_erased), (3, 3));
    assert_eq!(diff.download_messages, full.download_messages);
    // The comparison block: after 0x002F, up to the 0x0029 of the first erase.
    assert!(diff_log[5].starts_with("002f/40"), "{}", diff_log[5]);
    let first_erase = diff_log.iter().position(|l| l.starts_with("0028/40")).unwrap();
    let compare: Vec<String> = diff_log.drain(6..first_erase - 1).collect();
    assert!(!compare.is_empty());
    for l in &compare {
        assert!(
            ["0029/40", "002c/40", "0026/00", "STATUS x"].iter().any(|p| l.starts_with(p)),
            "comparison sends {l}"
        );
    }
    assert_eq!(diff_log, full_log);
}

/// The user's transport kept a stale handle (the link dropped and nobody re-opened): the
/// first 0x3001 fails, the flasher re-opens and probes once, and resumes when the bootloader
/// answers; otherwise it enters programming mode as usual.
#[test]
fn stale_handle_falls_back_to_the_probe_and_resumes() {
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let (old, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.5)[..3]);
    let (image, _) = build_image(256, &pats[..3]);
    let opts = FlashOptions {
        mode: FlashMode::Differential,
        timing: FlashTiming { poll_interval_ms: 100, ..FlashTiming::none() },
        ..FlashOptions::default()
    };
    let total = {
        let mut emu = Emulator::new().with_flash_image(&old);
        let mut dev = Device::new(&mut emu);
        flash(&mut dev, &image, &opts, &mut NoProgress).unwrap();
        emu.reports()
    };
    let mut resumed = 0;
    for cut in (0..total).step_by(97) {
        let mut emu = Emulator::new().with_flash_image(&old);
        let boot = flash_contents(&emu, 0x20000);
        emu.cut_link_after(cut);
        let first = {
            let mut dev = Device::new(&mut emu);
            flash(&mut dev, &image, &opts, &mut NoProgress)
        };
        if cut == 0 {
            // The very first 0x3001 hit the cut: the fallback re-opened within the same run,
            // found the application firmware, and flashed.
            let r = first.unwrap();
            assert!(!r.resumed);
            assert!(flash_contents(&emu, image.len())[0x20000..] == image[0x20000..]);
            continue;
        }
        assert!(first.is_err() && emu.is_disconnected(), "cut {cut}");
        let was_bootloader = emu.mode() == Mode::Bootloader;
        // No reconnect: the same (stale) transport is used again.
        let r = {
            let mut dev = Device::new(&mut emu);
            flash(&mut dev, &image, &opts, &mut NoProgress)
        };
        let r = r.unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        // Every later cut falls after the first 0x3001 reached the device.
        assert!(was_bootloader, "cut {cut}");
        assert!(r.resumed, "cut {cut}");
        resumed += 1;
        assert_eq!(emu.mode(), Mode::Application);
        assert!(emu.bootloader_touches().is_empty() && flash_contents(&emu, 0x20000) == boot);
        assert!(flash_contents(&emu, image.len())[0x20000..] == image[0x20000..], "cut {cut}");
    }
    assert!(resumed > 5, "{resumed}");
}

#[test]
fn paper_patterns_flash_and_parse_back() {
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let (image, comps) = build_image(256, &pats);
    let mut emu = Emulator::new();
    let mut dev = Device::new(&mut emu);
    let r = flash(&mut dev, &image, &emu_opts(FlashMode::Differential), &mut NoProgress).unwrap();
    assert!(r.verified);
    let flashed = flash_contents(&emu, image.len());
    let parsed = FlashImage::parse(&flashed).unwrap();
    let blobs: Vec<_> = parsed.blobs().collect();
    assert_eq!(blobs.len(), 4, "12 8-bit patterns → 4 composites");
    for (b, c) in blobs.iter().zip(&comps) {
        let mut px = vec![0u8; b.header.decoded_len()];
        b.decode_into(&mut px).unwrap();
        // Stored B,R,G = planes 16–23, 8–15, 0–7.
        let want: Vec<u8> =
            c.iter().flat_map(|&w| [(w >> 16) as u8, (w >> 8) as u8, w as u8]).collect();
        assert!(px == want, "composite {} differs after flashing", b.index);
    }
    // Pattern k = composite k/3, planes 8(k%3)..: check one pixel of pattern 4 (G of image 1).
    let mut px = vec![0u8; blobs[1].header.decoded_len()];
    blobs[1].decode_into(&mut px).unwrap();
    assert_eq!(px[3 * 100 + 2], pats[3][100], "pattern 3 = image 1 green");
    assert_eq!(px[3 * 100 + 1], pats[4][100], "pattern 4 = image 1 red");
    assert!(emu.bootloader_intact());
    assert_eq!(emu.images_in_flash(), 4);
}

#[test]
fn refuses_before_erasing() {
    let (image, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.0));
    // Bad flash table: signature.
    let mut bad = image.clone();
    bad[0x20000] ^= 0xFF;
    let mut emu = Emulator::new();
    let mut dev = Device::new(&mut emu);
    let e = flash(&mut dev, &bad, &emu_opts(FlashMode::Full), &mut NoProgress).unwrap_err();
    assert!(e.to_string().contains("flash table at 0x20000: signature"), "{e}");
    // An image no larger than the bootloader region.
    let e = flash(&mut dev, &image[..0x20000], &emu_opts(FlashMode::Full), &mut NoProgress)
        .unwrap_err();
    assert!(e.to_string().contains("bootloader region"), "{e}");
    // A table region pointing into the bootloader.
    let mut bad = image.clone();
    bad[0x20000 + 16..0x20000 + 20].copy_from_slice(&0xF900_1000u32.to_le_bytes());
    let e = flash(&mut dev, &bad, &emu_opts(FlashMode::Full), &mut NoProgress).unwrap_err();
    assert!(e.to_string().contains("AppCode"), "{e}");
    assert_eq!(emu.reports(), 0, "nothing was sent");
}

#[test]
fn verify_only_reports_differences_without_writing() {
    let (a, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.0));
    let (b, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 1.0));
    let mut emu = Emulator::new().with_flash_image(&a);
    let before = flash_contents(&emu, a.len());
    let mut dev = Device::new(&mut emu);
    flash(&mut dev, &a, &emu_opts(FlashMode::VerifyOnly), &mut NoProgress).unwrap();
    dev.reconnect().unwrap();
    let e = flash(&mut dev, &b, &emu_opts(FlashMode::VerifyOnly), &mut NoProgress).unwrap_err();
    assert!(e.to_string().starts_with("verify: 1 of 1 sectors differ"), "{e}");
    assert_eq!(flash_contents(&emu, a.len()), before);
}

/// Every pattern's rows rotated by 5 pixels: each composite holds the same bytes in other
/// places, so byte sums are unchanged; the differential check must still see the change
/// (partial sums) and rewrite it.
#[test]
fn differential_detects_content_that_only_moved() {
    let pats = paper_patterns([16.0, 16.0, 16.0], 0.0);
    let moved: Vec<Vec<u8>> = pats
        .iter()
        .map(|p| {
            p.chunks(W)
                .flat_map(|row| {
                    let mut r = row.to_vec();
                    r.rotate_left(5);
                    r
                })
                .collect()
        })
        .collect();
    let (a, _) = build_image(256, &pats);
    let (b, _) = build_image(256, &moved);
    assert_eq!(a.len(), b.len());
    assert_ne!(a, b);
    // The premise, per 128 KiB sector: sectors that differ, and among them those whose bytes
    // only moved (same byte sum), which a sum comparison would take as unchanged.
    let sectors: Vec<(usize, usize)> =
        (0x20000..a.len()).step_by(0x20000).map(|s| (s, (s + 0x20000).min(a.len()))).collect();
    let sum = |v: &[u8], (s, e): (usize, usize)| v[s..e].iter().map(|&x| x as u64).sum::<u64>();
    let differ: Vec<(usize, usize)> =
        sectors.iter().copied().filter(|&(s, e)| a[s..e] != b[s..e]).collect();
    let moved: Vec<(usize, usize)> =
        differ.iter().copied().filter(|&r| sum(&a, r) == sum(&b, r)).collect();
    assert!(!moved.is_empty(), "no sector whose content only moved: the test's premise fails");
    let mut emu = Emulator::new().with_flash_image(&a);
    let mut dev = Device::new(&mut emu);
    let r = flash(&mut dev, &b, &emu_opts(FlashMode::Differential), &mut NoProgress).unwrap();
    // Every differing sector is rewritten, the only-moved ones included.
    let written = r.sectors_written as usize;
    assert!(written >= differ.len(), "{written} written, {} differ", differ.len());
    let after = flash_contents(&emu, b.len());
    for (s, e) in moved {
        assert_eq!(after[s..e], b[s..e], "sector at {s:#x} (content only moved) not rewritten");
    }
    assert_eq!(after[0x20000..], b[0x20000..]);
}

/// A pattern replaced by one whose byte sum is the same (cosine fringes of any frequency sum
/// to ~127.5 per pixel over a line) leaves every sector's whole sum unchanged: the comparison
/// must still see it. Before window cuts inside each splash image, this flash reported
/// "verified" with 0 sectors written and left the old composite on the device.
#[test]
fn differential_sees_a_pattern_replaced_by_one_of_the_same_sum() {
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let row_sum = |p: &[u8]| p[..W].iter().map(|&v| v as u32).sum::<u32>();
    // Pattern 9 (composite 3, green planes): frequency 59, step 0. Find another frequency
    // with exactly its row sum.
    let want = row_sum(&pats[9]);
    let f = (30..120)
        .map(|f| f as f64)
        .find(|&f| f != 59.0 && row_sum(&paper_patterns([f, f, f], 0.0)[0]) == want)
        .expect("a frequency with the same row sum");
    let mut changed = pats.clone();
    changed[9] = paper_patterns([f, f, f], 0.0)[0].clone();
    for layout in [SplashLayout::Packed, SplashLayout::LIGHTCRAFTER] {
        let (a, _) = build_image_in(layout, 256, &pats);
        let (b, _) = build_image_in(layout, 256, &changed);
        assert_eq!(a.len(), b.len());
        assert_ne!(a, b);
        for s in (0x20000..a.len()).step_by(0x20000) {
            let e = (s + 0x20000).min(a.len());
            let sum = |v: &[u8]| v[s..e].iter().map(|&x| x as u32).sum::<u32>();
            assert_eq!(sum(&a), sum(&b), "sector 0x{s:X}: whole sums agree");
        }
        let (d, _) = differential_onto(&a, &b);
        assert_eq!(d.sectors_written, 1, "{layout:?}");
    }
}

/// Collects the flasher's notes.
#[derive(Default)]
struct Notes(Vec<String>);

impl fringe_rig::flash::FlashProgress for Notes {
    fn note(&mut self, text: &str) {
        self.0.push(text.to_string());
    }
}

#[test]
fn link_cut_at_every_step_then_rerun_completes() {
    // Small image (3 patterns = 1 composite; 1 sector after the bootloader) over a device
    // holding another image.
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let old_pats = paper_patterns([70.0, 64.0, 59.0], 0.5);
    let (old, _) = build_image(256, &old_pats[..3]);
    let (image, _) = build_image(256, &pats[..3]);
    let timing = FlashTiming { poll_interval_ms: 100, ..FlashTiming::none() };
    let mut cuts = 0;
    let mut surfaced = 0;
    let mut busy_reruns = 0;
    for (mode, stride) in [(FlashMode::Differential, 1), (FlashMode::Full, 3)] {
        let opts = FlashOptions { mode, timing, ..FlashOptions::default() };
        // Reports of an uninterrupted run.
        let total = {
            let mut emu = Emulator::new().with_flash_image(&old);
            let mut dev = Device::new(&mut emu);
            flash(&mut dev, &image, &opts, &mut NoProgress).unwrap();
            emu.reports()
        };
        assert!(total > 300, "{total} reports");
        for cut in (0..total).step_by(stride) {
            let mut emu = Emulator::new().with_flash_image(&old);
            let boot = flash_contents(&emu, 0x20000);
            emu.cut_link_after(cut);
            let r = {
                let mut dev = Device::new(&mut emu);
                flash(&mut dev, &image, &opts, &mut NoProgress)
            };
            surfaced += r.is_err() as usize;
            // The user re-runs the command: the USB device is opened afresh.
            emu.reconnect().unwrap();
            let busy_left = emu.busy();
            let mut dev = Device::new(&mut emu);
            let mut notes = Notes::default();
            let r2 = flash(&mut dev, &image, &opts, &mut notes);
            assert!(r2.is_ok(), "cut {cut} ({mode:?}): re-run failed: {}", r2.unwrap_err());
            assert_eq!(emu.mode(), Mode::Application, "cut {cut}");
            assert!(emu.bootloader_touches().is_empty(), "cut {cut}: bootloader written");
            assert!(flash_contents(&emu, 0x20000) == boot, "cut {cut}: bootloader changed");
            assert!(flash_contents(&emu, image.len())[0x20000..] == image[0x20000..], "cut {cut}");
            // The handle worked: TI's steps resumed it, no probe. Only a flash left busy is
            // waited for (seen in the ID replies; a short checksum may end before them).
            assert!(!r2.unwrap().resumed, "cut {cut}");
            let waited = notes.0.iter().any(|n| n.starts_with("flash busy"));
            assert!(!waited || busy_left, "cut {cut}: waited for an idle flash");
            busy_reruns += waited as usize;
            cuts += 1;
        }
    }
    eprintln!(
        "link-cut sweep: {cuts} cut points ({surfaced} interrupted a run, {busy_reruns} re-runs found the flash busy), all completed on re-run"
    );
    assert!(cuts > 500 && surfaced + 10 > cuts && busy_reruns > 10);
}

/// Placeholder application code that puts the splash block where TI's v4.4 image has it
/// (0x15EFD0; here 0x15F170, 3 728 bytes short of the sector boundary 0x160000).
const TI_SIZED_APP: usize = 0x157C00 - 0x20200;

/// A checkerboard of `cell`-pixel squares (0/255): a projector-calibration target. Not
/// 4-line periodic, so its composite is RLE-compressed, and its RLE size depends on where
/// the cells of the composite's three patterns meet.
fn checkerboard(cell: usize) -> Vec<u8> {
    (0..W * H)
        .map(|i| if (i % W / cell + i / W / cell).is_multiple_of(2) { 255 } else { 0 })
        .collect()
}

/// Flashes `image` differentially onto an emulator holding `old`; returns the report and
/// the virtual time it took. Checks the flash holds `image` afterwards.
fn differential_onto(old: &[u8], image: &[u8]) -> (fringe_rig::flash::FlashReport, u64) {
    let mut emu = Emulator::new().with_flash_image(old);
    let t0 = emu.elapsed_ms();
    let r = {
        let mut dev = Device::new(&mut emu);
        flash(&mut dev, image, &emu_opts(FlashMode::Differential), &mut NoProgress).unwrap()
    };
    assert!(flash_contents(&emu, image.len())[0x20000..] == image[0x20000..]);
    (r, emu.elapsed_ms() - t0)
}

/// Virtual-clock throughput (1 ms per 64-byte report, 1 s per sector erase) on an image of
/// TI's size in the sector-aware layout `fringe firmware build` writes: the full flash at
/// the link + erase limit, and a one-pattern change at most 10% of it for each of the
/// paper's 12 patterns and for a change that alters a composite's compressed size.
#[test]
fn throughput_full_and_one_pattern_change() {
    let layout = SplashLayout::LIGHTCRAFTER;
    let app = TI_SIZED_APP;
    let (old, _) = build_image_in(layout, app, &paper_patterns([70.0, 64.0, 59.0], 0.3));
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let (image, _) = build_image_in(layout, app, &pats);
    // The layout: splash block on the boundary 0x160000, the four composites in that sector.
    let parsed = FlashImage::parse(&image).unwrap();
    assert_eq!(parsed.splash_block().offset, 0x160000);
    assert!(
        parsed
            .blobs()
            .all(|b| b.offset >= 0x160000 && b.offset as usize + b.bytes.len() <= 0x180000)
    );
    assert!(image[0x15F170..0x160000].iter().all(|&b| b == 0xFF));

    // Full flash (TI's routine) over a device holding other firmware.
    let mut emu = Emulator::new().with_flash_image(&old);
    let t0 = emu.elapsed_ms();
    let full = {
        let mut dev = Device::new(&mut emu);
        flash(&mut dev, &image, &emu_opts(FlashMode::Full), &mut NoProgress).unwrap()
    };
    let t_full = emu.elapsed_ms() - t0;
    let link = full.bytes_downloaded.div_ceil(64);
    let erase = full.sectors_erased as u64 * 1000; // emulator: 1 s per 128 KiB block erase
    let limit = link + erase;
    eprintln!(
        "full: {} bytes, {} sectors erased, {t_full} ms; link limit {link} ms (bytes/64 per ms, x{:.3}) + erase {erase} ms = {limit} ms; ratio {:.3}",
        full.bytes_downloaded,
        full.sectors_erased,
        t_full as f64 / link as f64,
        t_full as f64 / limit as f64
    );
    assert_eq!(full.bytes_downloaded as usize, image.len() - 0x20000);
    assert!(t_full as f64 <= 1.10 * limit as f64);

    // Differential onto an erased device: every sector differs, so after the comparison it is
    // TI's sequence (every sector erased, one download run); comparing costs little.
    let (r, t_fresh) = differential_onto(&[], &image);
    let link = r.bytes_downloaded.div_ceil(64);
    let limit = link + r.sectors_erased as u64 * 1000;
    eprintln!(
        "differential to an erased device: {} bytes, {} sectors erased, {t_fresh} ms; link limit {link} ms + erase = {limit} ms; ratio {:.3}",
        r.bytes_downloaded,
        r.sectors_erased,
        t_fresh as f64 / limit as f64
    );
    assert_eq!((r.sectors_erased, r.sectors_written), (r.sectors_total, r.sectors_total));
    assert_eq!((r.bytes_downloaded, r.bytes_skipped), (full.bytes_downloaded, 0));
    assert!(t_fresh as f64 <= 1.10 * limit as f64);

    // Each of the 12 patterns changed in turn (another frequency and phase), differentially
    // onto the device holding `image`: one sector rewritten, at most 10% of the full flash.
    let other = paper_patterns([61.0, 61.0, 61.0], 0.7);
    let mut worst = 0.0f64;
    for k in 0..pats.len() {
        let mut changed = pats.clone();
        changed[k] = other[k % 4].clone();
        let (image2, _) = build_image_in(layout, app, &changed);
        let (d, t) = differential_onto(&image, &image2);
        let pct = 100.0 * t as f64 / t_full as f64;
        eprintln!(
            "pattern {k:>2} (composite {}): {} of {} sectors rewritten, {} bytes, {t} ms = {pct:.1}% of the full flash",
            k / 3,
            d.sectors_written,
            d.sectors_total,
            d.bytes_downloaded
        );
        assert_eq!((d.sectors_written, d.sectors_erased), (1, 1), "pattern {k}");
        assert!(pct <= 10.0, "pattern {k}: {pct:.1}% of the full flash");
        worst = worst.max(pct);
    }
    eprintln!("one-pattern change: at most {worst:.1}% of the full flash");

    // The same change in composite 0 with TI's packed layout, for comparison (reported):
    // composite 0 straddles 0x160000 there, so two sectors, one of them a full 128 KiB of
    // application data, are rewritten.
    let (packed, _) = build_image_in(SplashLayout::Packed, app, &pats);
    let mut changed = pats.clone();
    changed[0] = other[0].clone();
    let (packed2, _) = build_image_in(SplashLayout::Packed, app, &changed);
    let (d, t) = differential_onto(&packed, &packed2);
    eprintln!(
        "packed layout, pattern 0: {} sectors rewritten, {t} ms = {:.1}% of the full flash",
        d.sectors_written,
        100.0 * t as f64 / t_full as f64
    );

    // A change that alters a composite's compressed size: composite 0 holds three
    // checkerboards (RLE); one of them gets another cell size, which changes where cells meet
    // on every line and so the RLE size. The blob table changes too; it shares its sector
    // with the composites, not with the application data.
    let mut set = pats.clone();
    set[..3].clone_from_slice(&[checkerboard(228), checkerboard(456), checkerboard(304)]);
    let mut set2 = set.clone();
    set2[1] = checkerboard(152);
    let (a, _) = build_image_in(layout, app, &set);
    let (b, _) = build_image_in(layout, app, &set2);
    let blobs = |img: &[u8]| -> Vec<(u32, usize)> {
        FlashImage::parse(img).unwrap().blobs().map(|b| (b.offset, b.bytes.len())).collect()
    };
    let (ba, bb) = (blobs(&a), blobs(&b));
    let rle = fringe_firmware::image::Compression::Rle;
    assert_eq!(FlashImage::parse(&a).unwrap().blobs().next().unwrap().header.compression, rle);
    assert!(bb[0].1 > ba[0].1 + 4096, "RLE size {} → {}", ba[0].1, bb[0].1);
    assert!(bb.iter().all(|&(o, n)| o >= 0x160000 && o as usize + n <= 0x180000));
    for (from, to, what) in [(&a, &b, "grows"), (&b, &a, "shrinks")] {
        let (d, t) = differential_onto(from, to);
        let pct = 100.0 * t as f64 / t_full as f64;
        eprintln!(
            "composite 0 {what} ({} → {} bytes): {} of {} sectors rewritten, {} bytes, {t} ms = {pct:.1}% of the full flash",
            if what == "grows" { ba[0].1 } else { bb[0].1 },
            if what == "grows" { bb[0].1 } else { ba[0].1 },
            d.sectors_written,
            d.sectors_total,
            d.bytes_downloaded
        );
        assert_eq!(d.sectors_written, 1, "{what}");
        assert!(pct <= 10.0, "composite 0 {what}: {pct:.1}% of the full flash");
    }
}

/// A partial update does not download the 0xFF padding of a sector it has just erased: a
/// large image that the sector-aware layout moved to the next boundary leaves ~95 KB of
/// padding after the composites; changing a composite sends only their bytes.
#[test]
fn partial_update_skips_erased_padding() {
    let pats = paper_patterns([70.0, 64.0, 59.0], 0.0);
    let noise: Vec<u32> = {
        let mut s = 0x9E37_79B9u32;
        (0..W * H)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                s & 0xFF_FFFF
            })
            .collect()
    };
    let build = |pats: &[Vec<u8>]| {
        let (img, _) = build_image_in(SplashLayout::LIGHTCRAFTER, TI_SIZED_APP, &pats[..9]);
        let mut b = ImageBuilder::from_image(&FlashImage::parse(&img).unwrap());
        b.set_layout(SplashLayout::LIGHTCRAFTER);
        let c = Composite::from_rgb(W as u16, H as u16, &noise).unwrap();
        b.append_splash(&c, CompressionChoice::Auto).unwrap(); // raw: 3 119 104 bytes
        b.build().unwrap()
    };
    let a = build(&pats);
    let mut changed = pats.clone();
    changed[4] = paper_patterns([61.0, 61.0, 61.0], 0.7)[0].clone();
    let b = build(&changed);
    let big = FlashImage::parse(&b).unwrap().blob(3).unwrap().unwrap();
    assert_eq!(big.offset, 0x180000, "moved to the boundary: 24 sectors instead of 25");
    let data_end = 0x160000 + 12 + 8 * 4 + 3 * 10_976;
    assert!(b[data_end..0x180000].iter().all(|&x| x == 0xFF));

    let mut emu = Emulator::new().with_flash_image(&a);
    let (d, log) = recorded_flash(&mut emu, &b, FlashMode::Differential);
    assert_eq!((d.sectors_written, d.sectors_erased), (1, 1));
    // Sent: the composites' sector up to the padding (rounded up to 64 bytes), not 128 KiB.
    let last = b[..0x180000].iter().rposition(|&x| x != 0xFF).unwrap() + 1;
    assert!(last > data_end - 64);
    let sent = (last as u64).next_multiple_of(64) - 0x160000;
    assert_eq!((d.bytes_downloaded, d.bytes_skipped), (sent, 0x20000 - sent));
    assert!(log.iter().any(|l| l.starts_with("002c/40") && l.contains(&format!("size: {sent}"))));
    assert_eq!(flash_contents(&emu, b.len())[0x20000..], b[0x20000..]);
}

/// Makes the emulator's flash report another manufacturer ID (reply bytes 10–11 of a
/// `0x0015`/0x0C read), and records which commands went out.
struct ForeignFlash<'a> {
    inner: &'a mut Emulator,
    asm: MessageAssembler,
    last: Option<(u16, Vec<u8>)>,
    sent: Vec<u16>,
}

impl Transport for ForeignFlash<'_> {
    type Error = <Emulator as Transport>::Error;
    fn write_report(&mut self, r: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        if let Ok(Some(frame)) = self.asm.push(r) {
            self.sent.push(frame.code());
            self.last = Some((frame.code(), frame.payload().to_vec()));
        }
        self.inner.write_report(r)
    }
    fn read_report(&mut self, r: &mut [u8; REPORT_LEN], t: u32) -> Result<bool, Self::Error> {
        let got = self.inner.read_report(r, t)?;
        if got && self.last == Some((0x0015, vec![0x0C])) {
            r[10] = 0x89; // Intel, not a LightCrafter 4500 part
            r[11] = 0x00;
        }
        Ok(got)
    }
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.inner.reconnect()
    }
}

#[test]
fn unknown_flash_id_is_refused_before_erasing() {
    let (image, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.0));
    let (old, _) = build_image(256, &paper_patterns([70.0, 64.0, 59.0], 0.4));
    let mut emu = Emulator::new().with_flash_image(&old);
    let before = flash_contents(&emu, old.len());
    let mut t = ForeignFlash {
        inner: &mut emu,
        asm: MessageAssembler::new(),
        last: None,
        sent: Vec::new(),
    };
    let mut dev = Device::new(&mut t);
    let e = flash(&mut dev, &image, &emu_opts(FlashMode::Full), &mut NoProgress).unwrap_err();
    assert!(
        e.to_string().starts_with("flash IDs manufacturer 0x0089 device 0x227E are not a known"),
        "{e}"
    );
    assert!(!t.sent.contains(&0x0028) && !t.sent.contains(&0x0025) && !t.sent.contains(&0x002F));
    assert_eq!(flash_contents(&emu, old.len()), before);
}

/// A device that ignores a checksum length below one 128 KiB sector (it sums a whole sector
/// from the address instead): `0x002C` sizes under 0x20000 are raised to 0x20000 on the way.
/// Downloads of the whole image range are left as they are.
struct SectorSums<'a> {
    inner: &'a mut Emulator,
}

impl Transport for SectorSums<'_> {
    type Error = <Emulator as Transport>::Error;
    fn write_report(&mut self, r: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        let mut r = *r;
        // Message start: flags, seq, length (2), command LE at 4..6, payload from 6.
        if r[4..6] == [0x2C, 0x00] && u16::from_le_bytes([r[2], r[3]]) == 6 {
            let size = u32::from_le_bytes([r[6], r[7], r[8], r[9]]);
            r[6..10].copy_from_slice(&size.max(0x20000).to_le_bytes());
        }
        self.inner.write_report(&r)
    }
    fn read_report(&mut self, r: &mut [u8; REPORT_LEN], t: u32) -> Result<bool, Self::Error> {
        self.inner.read_report(r, t)
    }
    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.inner.reconnect()
    }
    fn delay_ms(&mut self, ms: u32) {
        self.inner.delay_ms(ms)
    }
}

/// Differential flashing needs checksums of chosen ranges, which TI's routine never asks for:
/// a device whose range sums do not add up (here: lengths ignored) gets a full flash with a
/// message, and ends with the image; an honest device passes the self-test and gets a
/// partial update.
#[test]
fn differential_self_test_falls_back_to_a_full_flash() {
    let (a, _) = build_image(300_000, &paper_patterns([70.0, 64.0, 59.0], 0.0));
    let (b, _) = build_image(300_000, &paper_patterns([70.0, 64.0, 56.0], 0.0));
    assert!(b.len() > 0x60000);
    let mut emu = Emulator::new().with_flash_image(&a);
    let mut notes = Notes::default();
    let r = {
        let mut dev = Device::new(SectorSums { inner: &mut emu });
        flash(&mut dev, &b, &emu_opts(FlashMode::Differential), &mut notes).unwrap()
    };
    assert!(notes.0.iter().any(|n| n.contains("flashing every sector instead")), "{:?}", notes.0);
    assert_eq!(r.sectors_written, r.sectors_total);
    assert!(r.verified);
    assert_eq!(flash_contents(&emu, b.len())[0x20000..], b[0x20000..]);

    let mut emu = Emulator::new().with_flash_image(&a);
    let mut notes = Notes::default();
    let mut dev = Device::new(&mut emu);
    let r = flash(&mut dev, &b, &emu_opts(FlashMode::Differential), &mut notes).unwrap();
    assert!(notes.0.is_empty(), "{:?}", notes.0);
    assert!(r.sectors_written < r.sectors_total, "{r}");
}
