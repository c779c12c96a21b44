//! Emulator tests: state, NACKs, validation bits, programming mode, link model, faults.

use fringe_protocol::prelude::*;
use fringe_protocol::{Device, DeviceError};

use super::*;

type Dev = Device<Emulator>;

fn dev() -> Dev {
    Device::new(Emulator::new().with_images(8))
}

fn entry(trig: TriggerType, pat: u8, depth: u8) -> PatternLutEntry {
    PatternLutEntry::new(trig, pat, depth, LedSelect::WHITE).unwrap()
}

/// Writes a fixed-exposure sequence from flash and validates it; returns the status byte.
fn program(d: &mut Dev, exp: u32, per: u32, entries: &[PatternLutEntry], images: &[u8]) -> u8 {
    d.write(&PatternDisplay::Stop).unwrap();
    d.write(&DisplayMode::Pattern).unwrap();
    d.write(&PatternSource::Flash).unwrap();
    let cfg =
        PatternConfig::new(entries.len() as u32, true, entries.len() as u32, images.len() as u32)
            .unwrap();
    d.write(&cfg).unwrap();
    d.write(&TriggerMode::InternalOrExternal).unwrap();
    d.write(&ExposurePeriod::new(exp, per).unwrap()).unwrap();
    d.write(&MailboxControl::ImageLut).unwrap();
    d.write(&MailboxAddress::new(0).unwrap()).unwrap();
    d.write(&MailboxData::images(images).unwrap()).unwrap();
    d.write(&MailboxControl::PatternLut).unwrap();
    d.write(&MailboxAddress::new(0).unwrap()).unwrap();
    d.write(&MailboxData::patterns(entries).unwrap()).unwrap();
    d.write(&MailboxControl::Close).unwrap();
    d.write(&ValidateSequence).unwrap();
    let mut polls = 0;
    loop {
        let v = d.read(&GetValidationStatus).unwrap();
        if !v.busy() {
            assert_eq!(polls, VALIDATION_POLLS, "busy for exactly the modelled polls");
            return v.0;
        }
        polls += 1;
    }
}

#[test]
fn registers_read_back_what_was_written() {
    let mut d = dev();
    assert_eq!(d.get::<DisplayMode>().unwrap(), DisplayMode::Video);
    d.write(&DisplayMode::Pattern).unwrap();
    assert_eq!(d.get::<DisplayMode>().unwrap(), DisplayMode::Pattern);
    let cur = LedCurrent::from_brightness(10, 20, 30);
    d.write(&cur).unwrap();
    assert_eq!(d.get::<LedCurrent>().unwrap(), LedCurrent { red: 245, green: 235, blue: 225 });
    let t = TrigOut1::new(true, 0x10, 0xD5).unwrap();
    d.write(&t).unwrap();
    assert_eq!(d.get::<TrigOut1>().unwrap(), t);
    d.write(&TrigIn1Delay::new(1000).unwrap()).unwrap();
    assert_eq!(d.get::<TrigIn1Delay>().unwrap().delay(), 1000);
    d.write(&LedEnable { sequencer: false, red: true, green: false, blue: true }).unwrap();
    assert!(d.transport().state().led_enable.blue);
    assert_eq!(d.read(&GetImageCount).unwrap(), ImageCount(8));
    assert_eq!(d.read(&GetFirmwareTag).unwrap().as_str(), Some("DLP"));
    assert_eq!(d.read(&GetHardwareStatus).unwrap(), HardwareStatus(1));
}

#[test]
fn lut_writes_read_back_through_the_mailbox() {
    let mut d = dev();
    d.write(&PatternDisplay::Stop).unwrap();
    let entries: Vec<_> =
        (0..24).map(|i| entry(TriggerType::Internal, i, 1).invert(i % 2 == 1)).collect();
    d.write(&MailboxControl::PatternLut).unwrap();
    d.write(&MailboxAddress::new(0).unwrap()).unwrap();
    d.write(&MailboxData::patterns(&entries).unwrap()).unwrap();
    // Per-entry style (pycrafter) overwrites entry 5 only.
    d.write(&MailboxAddress::new(5).unwrap()).unwrap();
    let e5 = entry(TriggerType::ExternalPositive, 7, 1);
    d.write(&MailboxData::patterns(&[e5]).unwrap()).unwrap();
    d.write(&MailboxAddress::new(0).unwrap()).unwrap();
    let back = d.get::<MailboxData>().unwrap();
    let got: Vec<_> = back.pattern_entries().map(|e| e.unwrap()).collect();
    assert_eq!(got.len(), 24);
    assert_eq!(got[5], e5);
    assert_eq!(got[4], entries[4]);
    assert_eq!(d.transport().state().pattern_lut.len(), 24);
}

#[test]
fn unknown_and_out_of_range_messages_are_nacked() {
    let mut d = dev();
    // Unknown command 0x1A99 with an ACK request.
    let f = Frame::new(Flags::write(true), 1, 0x1A99, &[0]).unwrap();
    let err = d.send_frame(&f, "unknown").unwrap_err();
    assert!(err.is_nack(), "{err}");
    // Out of range: pattern config with 200 LUT entries (byte0 = 199).
    let f = Frame::new(Flags::write(true), 2, 0x1A31, &[199, 1, 0, 0]).unwrap();
    assert!(d.send_frame(&f, "cfg").unwrap_err().is_nack());
    // Wrong payload length: display mode with 2 bytes.
    let f = Frame::new(Flags::write(true), 3, 0x1A1B, &[1, 0]).unwrap();
    assert!(d.send_frame(&f, "mode").unwrap_err().is_nack());
    // Bootloader command in application mode.
    assert!(d.write(&SectorErase).unwrap_err().is_nack());
    // Mailbox data with the mailbox closed.
    assert!(d.write(&MailboxData::images(&[0]).unwrap()).unwrap_err().is_nack());
    // The NACK reply carries flags | 0x20 and echoes the sequence byte.
    let mut e = Emulator::new();
    let f = Frame::new(Flags::write(true), 0x42, 0x1A99, &[]).unwrap();
    e.write_report(&f.report(0).unwrap()).unwrap();
    let mut r = [0u8; 64];
    assert!(e.read_report(&mut r, 10).unwrap());
    assert_eq!(&r[..4], &[0x60, 0x42, 0, 0]);
    assert_eq!(d.transport().nacks().len(), 5);
}

#[test]
fn nack_reasons_name_the_command_the_value_and_the_limit() {
    let mut d = dev();
    let f = Frame::new(Flags::write(true), 1, 0x1A99, &[0]).unwrap();
    assert!(d.send_frame(&f, "unknown").unwrap_err().is_nack());
    assert!(d.write(&LoadImage { index: 9 }).unwrap_err().is_nack());
    assert!(d.write(&ImageLoadTiming { start: 6, count: 3 }).unwrap_err().is_nack());
    d.write(&MailboxControl::ImageLut).unwrap();
    d.write(&MailboxAddress::new(60).unwrap()).unwrap();
    assert!(d.write(&MailboxData::images(&[0; 5]).unwrap()).unwrap_err().is_nack());
    d.write(&MailboxControl::PatternLut).unwrap();
    assert!(d.write(&MailboxData::new(&[0; 4]).unwrap()).unwrap_err().is_nack());
    // A sequence below the 8-bit minimum exposure validates with bit 0 and cannot start.
    let e = [entry(TriggerType::Internal, 0, 8).buffer_swap(true)];
    assert_eq!(program(&mut d, 8332, 8332, &e, &[0]), 0x01);
    assert!(d.write(&PatternDisplay::Start).unwrap_err().is_nack());
    // A valid one starts; then exposure writes are refused.
    assert_eq!(program(&mut d, 8333, 8333, &e, &[0]), 0);
    d.write(&PatternDisplay::Start).unwrap();
    assert!(d.write(&ExposurePeriod::new(9000, 9000).unwrap()).unwrap_err().is_nack());
    let unknown = fringe_protocol::Error::UnknownCommand { code: 0x1A99, direction: "write" };
    let want = [
        Nack::Undecodable { code: 0x1A99, error: unknown },
        Nack::ImageNotInFlash { code: 0x1A39, index: 9, images: 8 },
        Nack::ImageRangeNotInFlash { code: 0x1A3A, start: 6, count: 3, images: 8 },
        Nack::ImageLutOverflow { code: 0x1A34, offset: 60, entries: 5, max: 64 },
        Nack::PatternLutPartialEntry { code: 0x1A34, bytes: 4 },
        Nack::StartFailedValidation { code: 0x1A24, status: 0x01, errors: 0x01 },
        Nack::SequenceNotStopped { code: 0x1A29, sequencer: state::Sequencer::Running },
    ];
    assert_eq!(d.transport().nacks(), &want[..]);
    let codes: Vec<u16> = want.iter().map(Nack::code).collect();
    assert_eq!(codes, [0x1A99, 0x1A39, 0x1A3A, 0x1A34, 0x1A34, 0x1A24, 0x1A29]);
    assert_eq!(want[1].to_string(), "0x1A39: image 9 not in flash (8 images)");
    assert_eq!(want[3].to_string(), "0x1A34: image LUT 60+5 entries exceed 64");
}

#[test]
fn bootloader_refusals_and_overruns_carry_their_values() {
    let mut d = Device::new(Emulator::new());
    d.write(&EnterProgrammingMode).unwrap();
    d.reconnect().unwrap();
    assert!(d.write(&SetFlashType(1)).unwrap_err().is_nack());
    d.write(&SetFlashAddress::new(0x20000).unwrap()).unwrap();
    d.write(&SectorErase).unwrap();
    assert!(d.write(&SectorErase).unwrap_err().is_nack());
    while d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().busy() {
        d.delay_ms(50);
    }
    // Download data has no ACK: 6 bytes of a 4-byte download are accepted, 2 dropped.
    d.write(&SetDownloadSize::new(4).unwrap()).unwrap();
    d.write(&DownloadData::new(&[1, 2, 3, 4, 5, 6]).unwrap()).unwrap();
    assert_eq!(d.transport().flash().to_vec(0x20000, 6), [1, 2, 3, 4, 0xFF, 0xFF]);
    let n = d.transport().nacks();
    assert_eq!(n.len(), 3, "{n:?}");
    assert_eq!(n[0], Nack::FlashTypeUnsupported { code: 0x002F, flash_type: 1, supported: 0 });
    match n[1] {
        Nack::FlashBusy { code: 0x0028, now_ms, busy_until_ms } => {
            assert!(now_ms < busy_until_ms && busy_until_ms - now_ms < 1000, "{:?}", n[1]);
        }
        other => panic!("expected a busy refusal of the second erase, got {other:?}"),
    }
    let overrun =
        Nack::DownloadOverrun { code: 0x0025, bytes: 6, dropped: 2, remaining: 4, size: 4 };
    assert_eq!(n[2], overrun);
}

#[test]
fn configuration_needs_a_stopped_sequence_and_start_needs_validation() {
    let mut d = dev();
    let e = [entry(TriggerType::Internal, 0, 8).buffer_swap(true)];
    d.write(&DisplayMode::Pattern).unwrap();
    // Not validated yet: start is refused.
    assert!(d.write(&PatternDisplay::Start).unwrap_err().is_nack());
    assert_eq!(program(&mut d, 10_000, 10_000, &e, &[0]), 0);
    d.write(&PatternDisplay::Start).unwrap();
    assert!(d.read(&GetMainStatus).unwrap().sequencer_running());
    // Running: exposure change refused.
    let err = d.write(&ExposurePeriod::new(9000, 9000).unwrap()).unwrap_err();
    assert!(err.is_nack());
    d.write(&PatternDisplay::Pause).unwrap();
    assert_eq!(d.get::<PatternDisplay>().unwrap(), PatternDisplay::Pause);
    d.write(&PatternDisplay::Stop).unwrap();
    d.write(&ExposurePeriod::new(9000, 9000).unwrap()).unwrap();
    // Changed since validation: start refused again.
    assert!(d.write(&PatternDisplay::Start).unwrap_err().is_nack());
    // Standby refuses configuration.
    d.write(&PowerControl::Standby).unwrap();
    assert!(d.write(&LedCurrent::default()).unwrap_err().is_nack());
    assert_eq!(d.get::<PowerControl>().unwrap(), PowerControl::Standby);
    d.write(&PowerControl::Normal).unwrap();
    d.write(&LedCurrent::default()).unwrap();
}

#[test]
fn validation_bits_follow_the_fact_sheet_rules() {
    let e8 = |p| entry(TriggerType::Internal, p, 8);
    // OK: 8-bit at its minimum exposure 8333, exposure == period.
    assert_eq!(program(&mut dev(), 8333, 8333, &[e8(0).buffer_swap(true)], &[0]), 0);
    // bit 0: below the 8-bit minimum.
    assert_eq!(program(&mut dev(), 8332, 8332, &[e8(0).buffer_swap(true)], &[0]), 0x01);
    // bits 0 and 4: exposure > period (period − exposure is negative, so below 230 too).
    assert_eq!(program(&mut dev(), 9000, 8400, &[e8(0).buffer_swap(true)], &[0]), 0x11);
    // bit 4: period − exposure = 229 < 230; 230 is fine.
    assert_eq!(program(&mut dev(), 9000, 9229, &[e8(0).buffer_swap(true)], &[0]), 0x10);
    assert_eq!(program(&mut dev(), 9000, 9230, &[e8(0).buffer_swap(true)], &[0]), 0);
    // bit 1: 8-bit pattern number 3 does not exist (3 per image).
    assert_eq!(program(&mut dev(), 9000, 9000, &[e8(3).buffer_swap(true)], &[0]), 0x02);
    // bit 1: image index 8 with 8 images in flash.
    assert_eq!(program(&mut dev(), 9000, 9000, &[e8(0).buffer_swap(true)], &[8]), 0x02);
    // bit 1: two buffer swaps but one image entry.
    let two = [e8(0).buffer_swap(true), e8(1).buffer_swap(true)];
    assert_eq!(program(&mut dev(), 9000, 9000, &two, &[0]), 0x02);
    // bit 3: external trigger after a pattern without black fill (repeat: previous = last).
    let ext = [
        entry(TriggerType::ExternalPositive, 0, 1).buffer_swap(true),
        entry(TriggerType::Continue, 1, 1),
    ];
    assert_eq!(program(&mut dev(), 1000, 1500, &ext, &[0]), 0x08);
    let ext_black = [ext[0], ext[1].insert_black(true)];
    assert_eq!(program(&mut dev(), 1000, 1500, &ext_black, &[0]), 0);
    // bit 4: black fill with exposure == period.
    assert_eq!(program(&mut dev(), 1000, 1000, &ext_black, &[0]), 0x10);
    // bit 2: TRIG_OUT_1 from previous after a black-filled pattern.
    let overlap = [
        entry(TriggerType::Internal, 0, 1).buffer_swap(true).insert_black(true),
        entry(TriggerType::Internal, 1, 1).trig_out_prev(true),
    ];
    assert_eq!(program(&mut dev(), 1000, 1500, &overlap, &[0]), 0x04);
    // Combined bits: 0x13 as in the TI validate transcript.
    let bad = [entry(TriggerType::Internal, 13, 2).buffer_swap(true)];
    assert_eq!(program(&mut dev(), 500, 600, &bad, &[0]), 0x13);
}

#[test]
fn var_exp_sequences_validate_per_entry() {
    let mut d = dev();
    d.write(&PatternDisplay::Stop).unwrap();
    d.write(&DisplayMode::Pattern).unwrap();
    d.write(&PatternSource::Flash).unwrap();
    d.write(&TriggerMode::VarExpInternalOrExternal).unwrap();
    d.write(&VarExpConfig::new(2, 2, 1, true).unwrap()).unwrap();
    d.write(&MailboxControl::ImageLut).unwrap();
    d.write(&VarExpLutOffset::new(0).unwrap()).unwrap();
    d.write(&MailboxData::images(&[1]).unwrap()).unwrap();
    d.write(&MailboxControl::VarExpLut).unwrap();
    let a = entry(TriggerType::Internal, 0, 1).buffer_swap(true);
    let b = entry(TriggerType::Internal, 0, 8);
    d.write(&VarExpLutOffset::new(0).unwrap()).unwrap();
    d.write(&VarExpLutData::new(a, 235, 235).unwrap()).unwrap();
    d.write(&VarExpLutOffset::new(1).unwrap()).unwrap();
    d.write(&VarExpLutData::new(b, 8000, 8000).unwrap()).unwrap();
    d.write(&MailboxControl::Close).unwrap();
    d.write(&ValidateSequence).unwrap();
    let v = loop {
        let v = d.read(&GetValidationStatus).unwrap();
        if !v.busy() {
            break v;
        }
    };
    assert_eq!(v.0, 0x01, "8-bit entry below 8333 us");
}

#[test]
fn programming_mode_flash_erase_download_checksum_exit() {
    let mut d = Device::new(Emulator::new());
    d.write(&EnterProgrammingMode).unwrap();
    // Off the bus until reconnect.
    let err = d.read(&BootloaderInfo(InfoSelector::ManufacturerId)).unwrap_err();
    assert!(matches!(err, DeviceError::Transport { .. }), "{err}");
    d.reconnect().unwrap();
    assert_eq!(d.transport().mode(), Mode::Bootloader);
    // Application commands are refused now.
    assert!(d.write(&DisplayMode::Pattern).unwrap_err().is_nack());
    let id = d.read(&BootloaderInfo(InfoSelector::ManufacturerId)).unwrap();
    assert_eq!(id.manufacturer_id(), Some(0x0020));
    let id = d.read(&BootloaderInfo(InfoSelector::DeviceId)).unwrap();
    assert_eq!(id.device_id().map(|v| v & 0xFFFF), Some(0x227E));
    d.write(&SetFlashType(0)).unwrap();
    // Erase sector 1 (0x20000) and poll busy.
    d.write(&SetFlashAddress::new(0x20000).unwrap()).unwrap();
    let t0 = d.transport().clock();
    d.write(&SectorErase).unwrap();
    let mut polls = 0;
    while d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().busy() {
        polls += 1;
        d.delay_ms(10);
    }
    assert!(polls > 10);
    assert!(d.transport().clock() - t0 >= ERASE_MS);
    // Download 1000 bytes in two chunks; the address auto-increments.
    let data: Vec<u8> = (0..1000u32).map(|i| (i * 7) as u8).collect();
    d.write(&SetFlashAddress::new(0x20000).unwrap()).unwrap();
    d.write(&SetDownloadSize::new(1000).unwrap()).unwrap();
    d.write(&DownloadData::new(&data[..504]).unwrap()).unwrap();
    d.write(&DownloadData::new(&data[504..]).unwrap()).unwrap();
    assert_eq!(d.transport().flash().to_vec(0x20000, 1000), data);
    d.write(&ComputeChecksum).unwrap();
    while d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().busy() {}
    let sum = d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().checksum().unwrap();
    assert_eq!(sum, data.iter().map(|&b| b as u32).sum::<u32>());
    // Checksum of any region: one whole sector (erased rest counts 0xFF).
    d.write(&SetFlashAddress::new(0x20000).unwrap()).unwrap();
    d.write(&SetDownloadSize::new(0x20000).unwrap()).unwrap();
    d.write(&ComputeChecksum).unwrap();
    while d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().busy() {}
    let sum2 = d.read(&BootloaderInfo(InfoSelector::Checksum)).unwrap().checksum().unwrap();
    assert_eq!(sum2, sum + 0xFF * (0x20000 - 1000));
    // NOR: programming without erase ANDs.
    d.write(&SetFlashAddress::new(0x20000).unwrap()).unwrap();
    d.write(&SetDownloadSize::new(1).unwrap()).unwrap();
    d.write(&DownloadData::new(&[0x0F]).unwrap()).unwrap();
    assert_eq!(d.transport().flash().byte(0x20000), data[0] & 0x0F);
    assert!(d.transport().bootloader_touches().is_empty());
    assert!(d.transport().bootloader_intact());
    d.write(&ExitProgrammingMode).unwrap();
    d.reconnect().unwrap();
    assert_eq!(d.transport().mode(), Mode::Application);
    assert_eq!(d.get::<DisplayMode>().unwrap(), DisplayMode::Video);
}

#[test]
fn bootloader_region_writes_are_recorded() {
    let mut d = Device::new(Emulator::new());
    d.write(&EnterProgrammingMode).unwrap();
    d.reconnect().unwrap();
    d.write(&SetFlashAddress::new(0).unwrap()).unwrap();
    d.write(&SectorErase).unwrap();
    assert_eq!(d.transport().bootloader_touches().len(), 1);
    assert!(!d.transport().bootloader_intact());
}

#[test]
fn link_cut_fails_every_call_until_reconnect_and_keeps_state() {
    let mut d = Device::new(Emulator::new());
    d.write(&EnterProgrammingMode).unwrap();
    d.reconnect().unwrap();
    d.write(&SetFlashAddress::new(0x40000).unwrap()).unwrap();
    d.write(&SetDownloadSize::new(1008).unwrap()).unwrap();
    d.transport_mut().cut_link_after(10);
    let chunk = DownloadData::new(&[0x11; 504]).unwrap();
    d.write(&chunk).unwrap(); // 8 reports
    let err = d.write(&chunk).unwrap_err(); // cut in the middle
    assert!(matches!(err, DeviceError::Transport { .. }));
    assert!(d.transport().is_disconnected());
    assert!(d.write(&SetFlashType(0)).is_err());
    d.reconnect().unwrap();
    assert_eq!(d.transport().mode(), Mode::Bootloader);
    assert_eq!(d.transport().flash().byte(0x40000), 0x11);
    assert_eq!(d.transport().flash().byte(0x40000 + 504), 0xFF, "partial message dropped");
}

#[test]
fn clock_advances_one_ms_per_report() {
    let mut d = Device::new(Emulator::new());
    let t0 = d.transport().clock();
    d.write(&LedCurrent::default()).unwrap(); // 1 OUT + 1 IN (ACK)
    assert_eq!(d.transport().clock() - t0, 2);
    let t1 = d.transport().clock();
    d.write(&MailboxControl::PatternLut).unwrap();
    let e: Vec<_> = (0..100).map(|i| entry(TriggerType::Internal, i % 24, 1)).collect();
    let t2 = d.transport().clock();
    d.write(&MailboxData::patterns(&e).unwrap()).unwrap(); // 306 bytes → 5 reports + ACK
    assert_eq!(d.transport().clock() - t2, 6);
    assert!(t2 > t1);
    d.delay_ms(500);
    assert_eq!(d.transport().elapsed_ms() - t2, 506);
}

#[test]
fn flash_image_preload_gives_image_count_and_tag() {
    // Minimal image per PROTOCOL.md §4.2/4.3: flash table at 0x20000, config, splash block.
    let mut img = vec![0xFFu8; 0x30000];
    let put =
        |img: &mut Vec<u8>, off: usize, v: u32| img[off..off + 4].copy_from_slice(&v.to_le_bytes());
    put(&mut img, 0x20000, 0x0123_4567);
    put(&mut img, 0x20000 + 112, 0xF902_1000); // APPL_Config_Data[0]
    put(&mut img, 0x20000 + 176, 0xF902_2000); // Splash_Data[0]
    img[0x21004..0x21008].copy_from_slice(b"FRG\0");
    put(&mut img, 0x22000, 0x1234_5678);
    put(&mut img, 0x22004, 0x8765_4321);
    put(&mut img, 0x22008, 5);
    let mut d = Device::new(Emulator::new().with_flash_image(&img));
    assert_eq!(d.read(&GetImageCount).unwrap(), ImageCount(5));
    assert_eq!(d.read(&GetFirmwareTag).unwrap().as_str(), Some("FRG"));
    assert!(d.transport().bootloader_intact());
}
