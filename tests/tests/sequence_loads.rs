//! Image-load timing against the DLPC350 emulator: load times measured with `0x1A3A` as TI's
//! SDK does (write first image + count, read ticks at 18667 per ms), then the planner's check
//! of every buffer swap of a repeating 3-composite sequence.
//!
//! The model restated (TI's `lcr4500.cpp`: with more images than the two buffers hold, only
//! one is preloaded): images 1 and 2 load while the image before them is shown, and the wrap
//! back to image 0 loads it while image 2 is shown. Each 8-bit composite holds 3 patterns, so
//! the period must be at least the slowest load / 3.

use fringe_firmware::image::synthetic::{SyntheticOptions, base_image};
use fringe_firmware::image::{
    Composite, Compression, CompressionChoice, FlashImage, ImageBuilder, SplashLayout,
};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::pack_all;
use fringe_firmware::sequence::loads::{LoadError, check_loads};
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, plan};
use fringe_firmware::sequence::send::{SendError, SendOptions, measure_loads, run};
use fringe_protocol::Device;
use fringe_protocol::command::display::{DisplayMode, GetImageLoadTime, ImageLoadTiming};
use fringe_protocol::command::system::PowerControl;
use fringe_rig::Emulator;

const W: usize = 912;
const H: usize = 1140;

/// An emulator whose flash holds 9 noisy 8-bit patterns in 3 composites stored with
/// `compression`.
fn emulator(compression: Compression) -> Emulator {
    let base = base_image(&SyntheticOptions { tag: b"fringe loads", ..Default::default() });
    let mut b = ImageBuilder::from_image(&FlashImage::parse(&base).unwrap());
    b.set_layout(SplashLayout::Packed);
    let mut x: u32 = 12345;
    let patterns: Vec<Vec<u8>> = (0..9)
        .map(|k| {
            if compression == Compression::FourLine {
                // Vertical fringes repeat every line: 4-line compression applies.
                (0..W * H).map(|i| ((i % W) * (k + 1) % 256) as u8).collect()
            } else {
                (0..W * H)
                    .map(|_| {
                        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                        (x >> 24) as u8
                    })
                    .collect()
            }
        })
        .collect();
    let refs: Vec<&[u8]> = patterns.iter().map(|p| p.as_slice()).collect();
    for c in pack_all(BitDepth::new(8).unwrap(), &refs).unwrap() {
        let comp = Composite::from_planes(W as u16, H as u16, &c).unwrap();
        b.append_splash(&comp, CompressionChoice::Force(compression)).unwrap();
    }
    Emulator::new().with_flash_image(&b.build().unwrap())
}

fn repeating(period_us: u32) -> SequencePlan {
    let depth = BitDepth::new(8).unwrap();
    let req = PlanRequest {
        repeat: true,
        period_us: Some(period_us),
        ..PlanRequest::new(9, depth, 8333)
    };
    plan(&req).unwrap()
}

#[test]
fn load_time_is_measured_with_0x1a3a() {
    let emu = emulator(Compression::None);
    let expected = emu.image_load_us(1);
    let mut d = Device::new(emu);
    d.write(&ImageLoadTiming { start: 1, count: 1 }).unwrap();
    let ticks = d.read(&GetImageLoadTime).unwrap().0;
    // 18667 ticks per ms (TI's DLPC350_ReadImageLoadTiming).
    assert_eq!(ticks, (u64::from(expected) * 18667 / 1000) as u32);
    // Two images measured together take both loads.
    d.write(&ImageLoadTiming { start: 0, count: 2 }).unwrap();
    let two = d.read(&GetImageLoadTime).unwrap().0;
    assert!(two > ticks + ticks / 2, "{two} vs {ticks}");
    // No such image: NACK naming nothing sent beyond the flash.
    assert!(d.write(&ImageLoadTiming { start: 2, count: 5 }).is_err());
}

#[test]
fn smaller_compression_loads_faster() {
    let none = emulator(Compression::None).image_load_us(0);
    let four = emulator(Compression::FourLine).image_load_us(0);
    assert!(four * 10 < none, "4-line {four} µs, uncompressed {none} µs");
}

#[test]
fn repeating_three_composites_refused_until_the_period_covers_the_loads() {
    let mut d = Device::new(emulator(Compression::None));
    // Measured, as the device reports it.
    let probe = repeating(20_000);
    let mut load = [0u32; 256];
    assert!(measure_loads(&mut d, &probe, |i, us| load[usize::from(i)] = us).unwrap());
    let slowest = load[..3].iter().copied().max().unwrap();
    assert!(slowest > 3 * 20_000, "an uncompressed image takes longer than 60 ms");
    let need = slowest.div_ceil(3);

    // 3 × 20 ms per composite cannot cover a load.
    let err = check_loads(&probe, |i| load[usize::from(i)]).unwrap_err();
    let LoadError::TooSlow { worst, min_period_us, .. } = err else { panic!("{err:?}") };
    assert_eq!(min_period_us, need);
    assert!(worst.margin_us() < 0);
    let text = err.to_string();
    assert!(text.contains("lengthen the period") && text.contains(&need.to_string()), "{text}");
    assert!(text.contains("compression") && text.contains("at most 2 images"), "{text}");

    // One µs short of the slowest load still fails (the wrap counts too) …
    assert!(check_loads(&repeating(need - 1), |i| load[usize::from(i)]).is_err());
    // … and the period that covers it passes, with the tightest swap reported.
    let ok = repeating(need);
    let tightest = check_loads(&ok, |i| load[usize::from(i)]).unwrap().unwrap();
    assert!(tightest.margin_us() >= 0 && tightest.margin_us() < 3);

    // The same through sending with TI's SDK bring-up: refused after power, stop and the
    // measurements, before any configuration; accepted and started with the longer period.
    let err = run(&mut d, &probe, &SendOptions::ti_sdk()).unwrap_err();
    assert!(matches!(err, SendError::Loads(_)), "{err}");
    let st = d.transport().state();
    assert_eq!(st.display_mode, DisplayMode::Video, "nothing configured");
    assert_eq!(st.power, PowerControl::Normal);
    let sent = run(&mut d, &ok, &SendOptions::ti_sdk()).unwrap();
    assert!(sent.loads_measured);
    assert_eq!(sent.tightest.map(|s| s.margin_us()), Some(tightest.margin_us()));
}

#[test]
fn two_composites_stay_in_the_buffers() {
    let depth = BitDepth::new(8).unwrap();
    let two: SequencePlan =
        plan(&PlanRequest { repeat: true, ..PlanRequest::new(6, depth, 8333) }).unwrap();
    // However slow the loads, nothing is loaded while two images play.
    assert_eq!(check_loads(&two, |_| 10_000_000), Ok(None));
}
