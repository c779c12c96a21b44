//! Golden bytes for every DLPC350 command, written out from the fact sheet
//! (shared/dlpc350/PROTOCOL.md §1–2, §3.1), not taken from the crate's constants; plus a
//! round trip (decode → identical value, re-encode → identical bytes) for every message, the
//! range checks, and reply parsing that never panics.

use std::fmt::Debug;

use fringe_protocol::prelude::*;
use fringe_protocol::{
    Direction, Encoder, Error, Message, MessageAssembler, ReplyAssembler, frame::parse_reply,
};
use rand::{Rng, SeedableRng};

/// Encodes `msg` with TI's encoder (first write: sequence 0), checks code, I2C address and
/// the message bytes `wire` (header + command + payload), zero padding, and the round trip.
fn test_one<C>(msg: C, code: u16, i2c: Option<u8>, wire: &[u8])
where
    C: Command + PartialEq + Debug + Clone + Into<Message>,
{
    assert_eq!(C::CODE, code, "{msg:?}: code");
    assert_eq!(C::I2C, i2c, "{msg:?}: I2C sub-address");
    // Header fields from the fact sheet.
    let is_read = wire[0] & 0x80 != 0;
    assert_eq!(C::DIRECTION == Direction::Read, is_read, "{msg:?}: direction");
    assert_eq!(u16::from_le_bytes([wire[2], wire[3]]) as usize, wire.len() - 4, "test data");
    assert_eq!(u16::from_le_bytes([wire[4], wire[5]]), code, "test data");
    let frame = Encoder::ti().encode(&msg).unwrap();
    assert_eq!(frame.as_bytes(), wire, "{msg:?}");
    // Reports: 64 bytes each, no header repeated, zero padding.
    let reports: Vec<[u8; 64]> = frame.reports().collect();
    assert_eq!(reports.len(), wire.len().div_ceil(64));
    let flat: Vec<u8> = reports.concat();
    assert_eq!(&flat[..wire.len()], wire);
    assert!(flat[wire.len()..].iter().all(|&b| b == 0));
    // Round trip: typed decode, generic decode, re-encode.
    let payload = &wire[6..];
    assert_eq!(C::decode(payload).unwrap(), msg, "decode");
    let mut buf = [0u8; 512];
    let n = msg.encode(&mut buf).unwrap();
    assert_eq!(&buf[..n], payload);
    let any = Message::from_frame(&frame).unwrap();
    assert_eq!(any, msg.clone().into());
    assert_eq!(any.code(), code);
    assert_eq!(any.i2c(), i2c);
    let again = any.to_frame(frame.flags(), frame.seq()).unwrap();
    assert_eq!(again.as_bytes(), wire);
    // Through the report assembler.
    let mut asm = MessageAssembler::new();
    let mut got = None;
    for r in &reports {
        got = asm.push(r).unwrap();
    }
    assert_eq!(got.unwrap().as_bytes(), wire);
    // Too small a buffer is an error, not a panic.
    if !payload.is_empty() {
        let mut small = vec![0u8; payload.len() - 1];
        assert!(matches!(msg.encode(&mut small), Err(Error::BufferTooSmall { .. })));
    }
}

/// A read request with no parameters: `c0 00 02 00 <cmd lo> <cmd hi>`.
fn read_wire(code: u16) -> Vec<u8> {
    vec![0xC0, 0x00, 0x02, 0x00, code as u8, (code >> 8) as u8]
}

/// A write with ACK, sequence 0: `40 00 <len> <cmd> <payload>`.
fn w(code: u16, payload: &[u8]) -> Vec<u8> {
    let len = (payload.len() + 2) as u16;
    let mut v = vec![0x40, 0x00, len as u8, (len >> 8) as u8, code as u8, (code >> 8) as u8];
    v.extend_from_slice(payload);
    v
}

/// A write without ACK (flags 0x00).
fn w_noack(code: u16, payload: &[u8]) -> Vec<u8> {
    let mut v = w(code, payload);
    v[0] = 0x00;
    v
}

fn get<R>(code: u16, i2c: Option<u8>)
where
    R: Register + PartialEq + Debug + Clone,
    Get<R>: Into<Message>,
{
    test_one(Get::<R>::new(), code, i2c, &read_wire(code));
}

#[test]
fn system_commands() {
    test_one(PowerControl::Standby, 0x0200, Some(0x07), &w(0x0200, &[1]));
    test_one(PowerControl::Normal, 0x0200, Some(0x07), &w(0x0200, &[0]));
    get::<PowerControl>(0x0200, Some(0x07));
    test_one(SoftwareReset, 0x0802, None, &[0x00, 0x00, 0x02, 0x00, 0x02, 0x08]);
    test_one(GetHardwareStatus, 0x1A0A, Some(0x20), &read_wire(0x1A0A));
    test_one(GetSystemStatus, 0x1A0B, Some(0x21), &read_wire(0x1A0B));
    test_one(GetMainStatus, 0x1A0C, Some(0x22), &read_wire(0x1A0C));
    test_one(GetVersion, 0x0205, Some(0x11), &read_wire(0x0205));
    test_one(GetFirmwareTag, 0x1AFF, Some(0x5E), &read_wire(0x1AFF));
    test_one(GetImageCount, 0x1A42, Some(0x0C), &read_wire(0x1A42));
    // Memory read: length field 6, address LE.
    test_one(
        MemoryRead { address: 0xF909_3400 },
        0x1A16,
        None,
        &[0xC0, 0x00, 0x06, 0x00, 0x16, 0x1A, 0x00, 0x34, 0x09, 0xF9],
    );
    // Memory write: length 11, 00 + address + data.
    test_one(
        MemoryWrite { address: 0x1234_5678, value: 0xAABB_CCDD },
        0x1A16,
        None,
        &w(0x1A16, &[0x00, 0x78, 0x56, 0x34, 0x12, 0xDD, 0xCC, 0xBB, 0xAA]),
    );
    test_one(BufferFreeze(true), 0x100A, Some(0x7C), &w(0x100A, &[1]));
    test_one(DmdPark(true), 0x0609, None, &w(0x0609, &[1]));
    test_one(GammaCorrection { enable: true }, 0x1A0E, None, &w(0x1A0E, &[0x80]));
    test_one(GammaCorrection { enable: false }, 0x1A0E, None, &w(0x1A0E, &[0x00]));
    test_one(GetVideoSignalStatus, 0x071C, Some(0x01), &read_wire(0x071C));
}

#[test]
fn display_commands() {
    test_one(DisplayMode::Pattern, 0x1A1B, Some(0x69), &w(0x1A1B, &[1]));
    test_one(DisplayMode::Video, 0x1A1B, Some(0x69), &w(0x1A1B, &[0]));
    get::<DisplayMode>(0x1A1B, Some(0x69));
    // Source flash (2), 16-bit parallel (3 << 3).
    let src = InputSource { source: Source::Flash, width: ParallelWidth::Bits16 };
    test_one(src, 0x1A00, Some(0x00), &w(0x1A00, &[0x1A]));
    get::<InputSource>(0x1A00, Some(0x00));
    test_one(PixelFormat::YCrCb422, 0x1A02, Some(0x02), &w(0x1A02, &[2]));
    get::<PixelFormat>(0x1A02, Some(0x02));
    test_one(PortClock::C, 0x1A03, Some(0x03), &w(0x1A03, &[2]));
    get::<PortClock>(0x1A03, Some(0x03));
    test_one(DataChannelSwap::new(true, 5).unwrap(), 0x1A37, Some(0x04), &w(0x1A37, &[0x85]));
    get::<DataChannelSwap>(0x1A37, Some(0x04));
    // mapping 2 (bits 7:6), swap polarity (b3), field select 5.
    test_one(FpdMode::new(2, true, 5).unwrap(), 0x1A04, Some(0x05), &w(0x1A04, &[0x8D]));
    get::<FpdMode>(0x1A04, Some(0x05));
    test_one(TestPattern::Checkerboard, 0x1203, Some(0x0A), &w(0x1203, &[7]));
    test_one(TestPattern::StepBars, 0x1203, Some(0x0A), &w(0x1203, &[0x0A]));
    get::<TestPattern>(0x1203, Some(0x0A));
    let col = TestPatternColor::new([0x3FF, 0x100, 0x001], [0, 0x2AA, 0x155]).unwrap();
    test_one(
        col,
        0x1204,
        Some(0x1A),
        &w(0x1204, &[0xFF, 0x03, 0x00, 0x01, 0x01, 0x00, 0x00, 0x00, 0xAA, 0x02, 0x55, 0x01]),
    );
    get::<TestPatternColor>(0x1204, Some(0x1A));
    test_one(LoadImage { index: 3 }, 0x1A39, Some(0x7F), &w(0x1A39, &[3]));
    get::<LoadImage>(0x1A39, Some(0x7F));
    test_one(ImageLoadTiming { start: 1, count: 4 }, 0x1A3A, None, &w(0x1A3A, &[1, 4]));
    test_one(GetImageLoadTime, 0x1A3A, None, &read_wire(0x1A3A));
    test_one(LongAxisFlip(true), 0x1008, Some(0x08), &w(0x1008, &[1]));
    get::<LongAxisFlip>(0x1008, Some(0x08));
    test_one(ShortAxisFlip(true), 0x1009, Some(0x09), &w(0x1009, &[1]));
    get::<ShortAxisFlip>(0x1009, Some(0x09));
    let area = DisplayArea::new(
        Rect { x: 0, y: 0, width: 912, height: 570 },
        Rect { x: 16, y: 8, width: 1264, height: 792 },
    )
    .unwrap();
    test_one(
        area,
        0x1000,
        Some(0x7E),
        &w(0x1000, &[0, 0, 0, 0, 0x90, 0x03, 0x3A, 0x02, 16, 0, 8, 0, 0xF0, 0x04, 0x18, 0x03]),
    );
    get::<DisplayArea>(0x1000, Some(0x7E));
}

#[test]
fn led_commands() {
    let seq = LedEnable { sequencer: true, red: false, green: false, blue: false };
    test_one(seq, 0x1A07, Some(0x10), &w(0x1A07, &[0x08]));
    let gb = LedEnable { sequencer: false, red: false, green: true, blue: true };
    test_one(gb, 0x1A07, Some(0x10), &w(0x1A07, &[0x06]));
    get::<LedEnable>(0x1A07, Some(0x10));
    let cur = LedCurrent { red: 0x97, green: 0x78, blue: 0x7D };
    test_one(cur, 0x0B01, Some(0x4B), &w(0x0B01, &[0x97, 0x78, 0x7D]));
    get::<LedCurrent>(0x0B01, Some(0x4B));
    // EVM inversion: brightness 104/135/130 → bytes 0x97/0x78/0x7D (fact sheet §2.3).
    assert_eq!(LedCurrent::from_brightness(104, 135, 130), cur);
    assert_eq!(cur.brightness(), [104, 135, 130]);
    test_one(LedPwmPolarity::Inverted, 0x1A05, Some(0x0B), &w(0x1A05, &[1]));
    get::<LedPwmPolarity>(0x1A05, Some(0x0B));
    let d = StrobeDelay { rising: 0x00, falling: 0xFF };
    test_one(RedStrobeDelay(d), 0x1A1F, Some(0x6C), &w(0x1A1F, &[0x00, 0xFF]));
    test_one(GreenStrobeDelay(d), 0x1A20, Some(0x6D), &w(0x1A20, &[0x00, 0xFF]));
    test_one(BlueStrobeDelay(d), 0x1A21, Some(0x6E), &w(0x1A21, &[0x00, 0xFF]));
    get::<RedStrobeDelay>(0x1A1F, Some(0x6C));
    get::<GreenStrobeDelay>(0x1A20, Some(0x6D));
    get::<BlueStrobeDelay>(0x1A21, Some(0x6E));
    // 0xBB = 0 ns, 107.2 ns per step.
    assert_eq!(StrobeDelay::delay_ns(0xBB), 0.0);
    assert!((StrobeDelay::delay_ns(0xBC) - 107.2).abs() < 1e-3);
}

#[test]
fn pattern_commands() {
    test_one(PatternDisplay::Stop, 0x1A24, Some(0x65), &w(0x1A24, &[0]));
    test_one(PatternDisplay::Pause, 0x1A24, Some(0x65), &w(0x1A24, &[1]));
    test_one(PatternDisplay::Start, 0x1A24, Some(0x65), &w(0x1A24, &[2]));
    get::<PatternDisplay>(0x1A24, Some(0x65));
    test_one(PatternSource::VideoPort, 0x1A22, Some(0x6F), &w(0x1A22, &[0]));
    test_one(PatternSource::Flash, 0x1A22, Some(0x6F), &w(0x1A22, &[3]));
    get::<PatternSource>(0x1A22, Some(0x6F));
    for (m, b) in [
        (TriggerMode::Vsync, 0),
        (TriggerMode::InternalOrExternal, 1),
        (TriggerMode::Alternating, 2),
        (TriggerMode::VarExpInternalOrExternal, 3),
        (TriggerMode::VarExpVsync, 4),
    ] {
        test_one(m, 0x1A23, Some(0x70), &w(0x1A23, &[b]));
    }
    get::<TriggerMode>(0x1A23, Some(0x70));
    // exposure 50 000 µs = 0x0000C350 then period.
    test_one(
        ExposurePeriod::new(50_000, 50_230).unwrap(),
        0x1A29,
        Some(0x66),
        &w(0x1A29, &[0x50, 0xC3, 0, 0, 0x36, 0xC4, 0, 0]),
    );
    get::<ExposurePeriod>(0x1A29, Some(0x66));
    // 128 entries, repeat, 256 patterns, 64 images → N − 1 each.
    test_one(
        PatternConfig::new(128, true, 256, 64).unwrap(),
        0x1A31,
        Some(0x75),
        &w(0x1A31, &[127, 1, 255, 63]),
    );
    test_one(
        PatternConfig::new(32, false, 32, 2).unwrap(),
        0x1A31,
        Some(0x75),
        &w(0x1A31, &[0x1F, 0, 0x1F, 1]),
    );
    get::<PatternConfig>(0x1A31, Some(0x75));
    test_one(MailboxAddress::new(127).unwrap(), 0x1A32, Some(0x76), &w(0x1A32, &[127]));
    for (m, b) in [
        (MailboxControl::Close, 0),
        (MailboxControl::ImageLut, 1),
        (MailboxControl::PatternLut, 2),
        (MailboxControl::VarExpLut, 3),
    ] {
        test_one(m, 0x1A33, Some(0x77), &w(0x1A33, &[b]));
    }
    test_one(
        MailboxData::images(&[0, 1, 2, 1]).unwrap(),
        0x1A34,
        Some(0x78),
        &w(0x1A34, &[0, 1, 2, 1]),
    );
    get::<MailboxData>(0x1A34, Some(0x78));
    test_one(ValidateSequence, 0x1A1A, Some(0x7D), &w(0x1A1A, &[0]));
    test_one(GetValidationStatus, 0x1A1A, Some(0x7D), &read_wire(0x1A1A));
    test_one(InvertData(true), 0x1A30, Some(0x74), &w(0x1A30, &[1]));
    test_one(
        TrigOut1::new(true, 0x00, 0xD5).unwrap(),
        0x1A1D,
        Some(0x6A),
        &w(0x1A1D, &[1, 0x00, 0xD5]),
    );
    get::<TrigOut1>(0x1A1D, Some(0x6A));
    // TRIG_OUT_2: 2 payload bytes (S1), length field 4.
    test_one(TrigOut2 { invert: true, rising: 200 }, 0x1A1E, None, &w(0x1A1E, &[1, 0xC8]));
    get::<TrigOut2>(0x1A1E, None);
    test_one(
        TrigIn1Delay::new(0x7FFFF).unwrap(),
        0x1A35,
        Some(0x79),
        &w(0x1A35, &[0xFF, 0xFF, 0x07, 0]),
    );
    get::<TrigIn1Delay>(0x1A35, Some(0x79));
    test_one(TrigIn2Polarity::Falling, 0x1A36, Some(0x7A), &w(0x1A36, &[1]));
    get::<TrigIn2Polarity>(0x1A36, Some(0x7A));
}

#[test]
fn pattern_lut_entry_bits() {
    // byte0 = pat << 2 | trig, byte1 = led << 4 | depth, byte2 = tprev<<3 | swap<<2 | black<<1 | inv
    let e = PatternLutEntry::new(TriggerType::Internal, 0, 8, LedSelect::WHITE)
        .unwrap()
        .buffer_swap(true);
    assert_eq!(e.to_bytes(), [0x00, 0x78, 0x04]); // pycrafter 8-bit #0
    let e = PatternLutEntry::new(TriggerType::Continue, 1, 7, LedSelect::WHITE).unwrap();
    assert_eq!(e.to_bytes(), [0x07, 0x77, 0x00]); // pycrafter default #1
    let e = PatternLutEntry::new(TriggerType::ExternalPositive, 0, 1, LedSelect::BLUE)
        .unwrap()
        .insert_black(true)
        .buffer_swap(true);
    assert_eq!(e.to_bytes(), [0x01, 0x41, 0x06]); // TI 1-bit #0
    let e = PatternLutEntry::new(TriggerType::ExternalNegative, 24, 1, LedSelect::RED)
        .unwrap()
        .invert(true)
        .trig_out_prev(true);
    assert_eq!(e.to_bytes(), [24 << 2 | 2, 0x11, 0x09]);
    assert_eq!(e.to_word(), 0x09_11_62);
    assert_eq!(PatternLutEntry::from_word(0x09_11_62).unwrap(), e);
    // Every valid combination round-trips through its 3 bytes.
    for trig in 0..4u8 {
        for pat in 0..=24u8 {
            for depth in 1..=8u8 {
                for led in 0..8u8 {
                    for flags in 0..16u8 {
                        let b = [pat << 2 | trig, led << 4 | depth, flags];
                        let e = PatternLutEntry::from_bytes(b).unwrap();
                        assert_eq!(e.to_bytes(), b);
                    }
                }
            }
        }
    }
    // Reserved bits, depth 0 / 9, pattern 25 are rejected.
    assert!(PatternLutEntry::from_bytes([0, 0x81, 0]).is_err());
    assert!(PatternLutEntry::from_bytes([0, 0x01, 0x10]).is_err());
    assert!(PatternLutEntry::from_bytes([0, 0x00, 0]).is_err());
    assert!(PatternLutEntry::from_bytes([0, 0x09, 0]).is_err());
    assert!(PatternLutEntry::from_bytes([25 << 2, 0x01, 0]).is_err());
    // Patterns per image and minimum exposures (§3.3, §3.4).
    let ppi: Vec<u8> = (1..=8).map(|d| BitDepth::new(d).unwrap().patterns_per_image()).collect();
    assert_eq!(ppi, [24, 12, 8, 6, 4, 4, 3, 3]);
    let min: Vec<u32> = (1..=8).map(|d| BitDepth::new(d).unwrap().min_exposure_us()).collect();
    assert_eq!(min, [235, 700, 1570, 1700, 2000, 2500, 4500, 8333]);
}

#[test]
fn long_mailbox_write_splits_into_reports_without_repeated_header() {
    // 32 × 3 = 96 payload bytes → length 98 → 102 bytes → 2 reports (TI seq_1bit_32pat).
    let entries: Vec<_> = (0..32u8)
        .map(|i| PatternLutEntry::new(TriggerType::Continue, i % 24, 1, LedSelect::BLUE).unwrap())
        .collect();
    let m = MailboxData::patterns(&entries).unwrap();
    let f = Encoder::ti().encode(&m).unwrap();
    assert_eq!(&f.as_bytes()[..6], &[0x40, 0x00, 98, 0x00, 0x34, 0x1A]);
    let r: Vec<_> = f.reports().collect();
    assert_eq!(r.len(), 2);
    assert_eq!(f.valid_bytes(0), 64);
    assert_eq!(f.valid_bytes(1), 38);
    // Report 1 continues the payload at payload byte 58.
    assert_eq!(r[1][0], m.as_bytes()[58]);
    // The 512-byte limit: 506 payload bytes fit, 507 do not.
    assert!(MailboxData::new(&[0u8; 506]).is_ok());
    let e = MailboxData::new(&[0u8; 507]).unwrap_err();
    assert_eq!(e, Error::OutOfRange { field: "MailboxData length", value: 507, min: 1, max: 506 });
    let f = Frame::new(Flags::write(true), 0, 0x1A34, &[0u8; 506]).unwrap();
    assert_eq!(f.len(), 512);
    assert_eq!(f.report_count(), 8);
    assert!(matches!(
        Frame::new(Flags::write(true), 0, 0x1A34, &[0u8; 507]),
        Err(Error::MessageTooLong { len: 513, max: 512 })
    ));
}

#[test]
fn var_exp_commands() {
    let e = PatternLutEntry::new(TriggerType::Internal, 2, 8, LedSelect::GREEN).unwrap();
    test_one(
        VarExpLutData::new(e, 10_000, 10_230).unwrap(),
        0x1A3E,
        Some(0x5C),
        &w(0x1A3E, &[0x08, 0x28, 0x00, 0x00, 0x10, 0x27, 0, 0, 0xF6, 0x27, 0, 0]),
    );
    get::<VarExpLutData>(0x1A3E, Some(0x5C));
    test_one(VarExpLutOffset::new(1823).unwrap(), 0x1A3F, Some(0x5D), &w(0x1A3F, &[0x1F, 0x07]));
    test_one(
        VarExpConfig::new(1824, 300, 256, true).unwrap(),
        0x1A40,
        Some(0x5B),
        &w(0x1A40, &[0x1F, 0x07, 0x2B, 0x01, 0xFF, 1]),
    );
    get::<VarExpConfig>(0x1A40, Some(0x5B));
}

#[test]
fn bootloader_commands() {
    // Enter programming mode: length 2, no payload byte, no ACK.
    test_one(EnterProgrammingMode, 0x3001, None, &[0x00, 0x00, 0x02, 0x00, 0x01, 0x30]);
    test_one(
        BootloaderInfo(InfoSelector::ManufacturerId),
        0x0015,
        None,
        &[0xC0, 0x00, 0x03, 0x00, 0x15, 0x00, 0x0C],
    );
    test_one(
        BootloaderInfo(InfoSelector::DeviceId),
        0x0015,
        None,
        &[0xC0, 0x00, 0x03, 0x00, 0x15, 0x00, 0x0D],
    );
    test_one(
        BootloaderInfo(InfoSelector::Checksum),
        0x0015,
        None,
        &[0xC0, 0x00, 0x03, 0x00, 0x15, 0x00, 0x00],
    );
    test_one(GetBootloaderStatus, 0x0000, None, &read_wire(0x0000));
    test_one(SetFlashType(0), 0x002F, None, &w(0x002F, &[0]));
    test_one(SetFlashAddress::new(0x20000).unwrap(), 0x0029, None, &w(0x0029, &[0, 0, 2, 0]));
    test_one(SectorErase, 0x0028, None, &w(0x0028, &[]));
    test_one(
        SetDownloadSize::new(0x1E2074).unwrap(),
        0x002C,
        None,
        &w(0x002C, &[0x74, 0x20, 0x1E, 0]),
    );
    // Download: ≤ 504 bytes, length field 506 = 0x01FA, 8 reports, no ACK.
    let data: Vec<u8> = (0..504u32).map(|i| i as u8).collect();
    let mut wire = vec![0x00, 0x00, 0xFA, 0x01, 0x25, 0x00];
    wire.extend_from_slice(&data);
    test_one(DownloadData::new(&data).unwrap(), 0x0025, None, &wire);
    assert_eq!(Encoder::ti().encode(&DownloadData::new(&data).unwrap()).unwrap().report_count(), 8);
    assert!(DownloadData::new(&[0u8; 505]).is_err());
    test_one(ComputeChecksum, 0x0026, None, &w_noack(0x0026, &[]));
    test_one(ExitProgrammingMode, 0x0030, None, &w_noack(0x0030, &[0x02]));
    test_one(BlSplMode(1), 0x0023, None, &w(0x0023, &[1]));
    // Reply accessors: status byte 0 (bit 3 busy), IDs and checksum at data[6..].
    let mut d = [0u8; 16];
    d[0] = 0x08;
    d[6..10].copy_from_slice(&0x1234_5678u32.to_le_bytes());
    d[12..16].copy_from_slice(&1u32.to_le_bytes());
    let r = BootloaderReply::decode(&d).unwrap();
    assert!(r.busy());
    assert_eq!(r.checksum(), Some(0x1234_5678));
    assert_eq!(r.manufacturer_id(), Some(0x5678));
    assert_eq!(r.device_id(), Some(0x1_1234_5678));
}

#[test]
fn ti_sequence_counter_and_pycrafter_zero() {
    let mut ti = Encoder::ti();
    let seqs: Vec<u8> = [
        ti.encode(&PatternDisplay::Stop).unwrap(),
        ti.encode(&Get::<DisplayMode>::new()).unwrap(),
        ti.encode(&DisplayMode::Pattern).unwrap(),
        ti.encode(&DownloadData::new(&[1]).unwrap()).unwrap(),
        ti.encode(&LedCurrent::default()).unwrap(),
    ]
    .iter()
    .map(|f| f.seq())
    .collect();
    assert_eq!(seqs, [0, 0, 1, 2, 3], "writes count, reads send 0");
    ti.set_next_seq(255);
    assert_eq!(ti.encode(&PatternDisplay::Stop).unwrap().seq(), 255);
    assert_eq!(ti.encode(&PatternDisplay::Stop).unwrap().seq(), 0, "wraps");
    let mut py = Encoder::pycrafter();
    let f = py.encode(&DownloadData::new(&[1]).unwrap()).unwrap();
    assert_eq!((f.flags().0, f.seq()), (0x40, 0), "pycrafter ACKs every write");
    let mut never =
        Encoder::new(fringe_protocol::SeqPolicy::Zero, fringe_protocol::AckPolicy::Never);
    assert_eq!(never.encode(&LedCurrent::default()).unwrap().flags().0, 0x00);
    assert_eq!(never.encode(&GetMainStatus).unwrap().flags().0, 0xC0);
}

#[test]
fn constructors_check_ranges_and_name_the_field() {
    let e = PatternConfig::new(129, true, 1, 1).unwrap_err();
    assert_eq!(
        e,
        Error::OutOfRange { field: "PatternConfig.lut_entries", value: 129, min: 1, max: 128 }
    );
    assert_eq!(e.to_string(), "PatternConfig.lut_entries = 129 is out of range (allowed 1..=128)");
    assert!(PatternConfig::new(0, true, 1, 1).is_err());
    assert!(PatternConfig::new(1, true, 257, 1).is_err());
    assert!(PatternConfig::new(1, true, 1, 65).is_err());
    assert!(MailboxAddress::new(128).is_err());
    assert!(TrigOut1::new(false, 0xD6, 0).is_err());
    assert!(TrigIn1Delay::new(0x80000).is_err());
    assert!(ExposurePeriod::new(200_000_001, 1).is_err());
    assert!(VarExpLutOffset::new(1824).is_err());
    assert!(VarExpConfig::new(1825, 1, 1, true).is_err());
    assert!(VarExpConfig::new(1, 1, 257, true).is_err());
    assert!(SetFlashAddress::new(32 << 20).is_err());
    assert!(SetDownloadSize::new(0).is_err());
    assert!(TestPatternColor::new([0x400, 0, 0], [0; 3]).is_err());
    assert!(DataChannelSwap::new(false, 6).is_err());
    assert!(MailboxData::images(&[0; 65]).is_err());
    assert!(PatternLutEntry::new(TriggerType::Internal, 25, 1, LedSelect::RED).is_err());
    assert!(PatternLutEntry::new(TriggerType::Internal, 0, 9, LedSelect::RED).is_err());
    assert!(LedSelect::new(8).is_err());
    assert!(FirmwareTag::new(&"x".repeat(32)).is_err());
    // Decoding applies the same checks (so the device-side NACK and the analyser agree).
    assert!(PatternConfig::decode(&[128, 1, 0, 0]).is_err());
    assert!(PatternConfig::decode(&[0, 2, 0, 0]).is_err(), "repeat must be 0/1");
    assert!(DisplayMode::decode(&[2]).is_err());
    assert!(DisplayMode::decode(&[1, 0]).is_err());
    assert!(TrigOut2::decode(&[0, 0xBB, 0xBB]).is_err(), "S4's 3-byte form is not S1's");
    assert!(ExitProgrammingMode::decode(&[1]).is_err());
    assert!(Message::decode(Direction::Write, 0x1A99, &[]).is_err());
}

#[test]
fn replies_parse() {
    // Single report: flags, seq, length, data at byte 4.
    let mut r = [0u8; 64];
    r[..7].copy_from_slice(&[0xC0, 0x00, 0x03, 0x00, 0x97, 0x78, 0x7D]);
    let reply = parse_reply(&r).unwrap();
    assert_eq!(reply.data(), &[0x97, 0x78, 0x7D]);
    assert_eq!(LedCurrent::decode(reply.check(true).unwrap()).unwrap().red, 0x97);
    // NACK (bit 5) and empty read replies are errors.
    r[0] = 0xE0;
    assert!(matches!(parse_reply(&r).unwrap().check(true), Err(Error::Nack { flags: 0xE0 })));
    let ack = parse_reply(&[0x40, 7, 0, 0]).unwrap();
    assert!(ack.check(false).is_ok());
    assert!(matches!(ack.check(true), Err(Error::EmptyReply)));
    // Two-report reply: 72 data bytes = 60 + 12.
    let data: Vec<u8> = (0..72).collect();
    let reply = Reply::new(Flags::read(), 0, &data).unwrap();
    assert_eq!(reply.report_count(), 2);
    let mut asm = ReplyAssembler::new();
    assert!(asm.push(&reply.report(0).unwrap()).unwrap().is_none());
    let got = asm.push(&reply.report(1).unwrap()).unwrap().unwrap();
    assert_eq!(got.data(), &data[..]);
    // Length beyond 508 is an error.
    assert!(parse_reply(&[0xC0, 0, 0xFD, 0x01]).is_err());
}

/// Reply and message parsing never panic, whatever bytes arrive (a seeded random loop; the
/// cargo-fuzz targets in protocol/fuzz run the same code for minutes).
#[test]
fn parsing_random_bytes_never_panics() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xD1C350);
    let mut decoded = 0;
    for i in 0..20_000 {
        let len = rng.random_range(0..=64);
        let mut r = [0u8; 64];
        rng.fill(&mut r[..]);
        // Bias some lengths to small values so multi-report paths and decodes are exercised.
        if i % 2 == 0 {
            r[2] = rng.random_range(0..80);
            r[3] = 0;
        }
        let bytes = &r[..len];
        let _ = parse_reply(bytes);
        let mut asm = ReplyAssembler::new();
        for _ in 0..3 {
            let _ = asm.push(bytes);
        }
        let mut m = MessageAssembler::new();
        if let Ok(Some(f)) = m.push(bytes)
            && let Ok(msg) = Message::from_frame(&f)
        {
            decoded += 1;
            let again = msg.to_frame(f.flags(), f.seq()).unwrap();
            assert_eq!(again.as_bytes(), f.as_bytes(), "{msg:?}");
            let _ = msg.parse_reply(&bytes[len.min(4)..]);
        }
        for dir in [Direction::Read, Direction::Write] {
            let code = u16::from_le_bytes([r[4], r[5]]);
            let _ = Message::decode(dir, code, &bytes[len.min(6)..]);
            let _ = Message::decode(dir, 0x1A00 | r[4] as u16, &bytes[len.min(6)..]);
        }
    }
    assert!(decoded > 0);
}

/// Every read of the command table: for each code, the shortest zero payload (0–8 bytes) that
/// decodes as a read request. Generated, so a new read command is covered without a new line.
fn every_read() -> Vec<Message> {
    (0..=u16::MAX)
        .filter_map(|code| {
            (0..=8).find_map(|n| Message::decode(Direction::Read, code, &[0u8; 8][..n]).ok())
        })
        .collect()
}

/// The shortest reply data that a strict decode accepts for `msg`: zeros, ones, or the bytes
/// 00 18 06 00 repeated (TI's default pattern-LUT entry 0x061800; as u32 words 399 360 µs).
fn valid_reply(msg: &Message) -> Vec<u8> {
    (1..=64)
        .flat_map(|n| {
            let words = [0u8, 0x18, 0x06, 0].iter().copied().cycle().take(n).collect();
            [vec![0u8; n], vec![1u8; n], words]
        })
        .find(|d| msg.parse_reply(d).is_ok())
        .unwrap_or_else(|| panic!("{}: no valid reply of up to 64 bytes", msg.name()))
}

/// Answers every request with one prepared reply (flags, data), echoing its sequence byte.
struct OneReply {
    flags: u8,
    data: Vec<u8>,
    seq: Option<u8>,
    reports: std::collections::VecDeque<[u8; 64]>,
}

impl Transport for OneReply {
    type Error = std::convert::Infallible;
    fn write_report(&mut self, report: &[u8; 64]) -> Result<(), Self::Error> {
        if self.seq.is_none() {
            self.seq = Some(report[1]);
            let reply = fringe_protocol::frame::Reply::new(
                fringe_protocol::frame::Flags(self.flags),
                report[1],
                &self.data,
            )
            .unwrap();
            self.reports = (0..reply.report_count()).filter_map(|i| reply.report(i)).collect();
        }
        Ok(())
    }
    fn read_report(&mut self, report: &mut [u8; 64], _: u32) -> Result<bool, Self::Error> {
        match self.reports.pop_front() {
            Some(r) => {
                *report = r;
                Ok(true)
            }
            None => Ok(false),
        }
    }
}

/// Sends `msg` to a device answering `data` with `flags`; the decoded reply or the error text.
fn ask(msg: &Message, flags: u8, data: &[u8]) -> Result<fringe_protocol::ReplyData, String> {
    let t = OneReply { flags, data: data.to_vec(), seq: None, reports: Default::default() };
    let mut dev = fringe_protocol::Device::new(t);
    match dev.send(msg) {
        Ok(Some(d)) => Ok(d),
        Ok(None) => Err("no reply data".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// As TI's code reads replies (only "not empty" is checked): every read of the table accepts
/// a reply padded with extra bytes and decodes it to the same value; a reply one byte short,
/// an empty one and a NACK are errors naming the command. Reply flags: 0x80 (read reply),
/// NACK = bit 5 (PROTOCOL.md §1.5).
#[test]
fn every_read_accepts_padded_replies_and_refuses_short_ones_and_nacks() {
    let reads = every_read();
    assert!(reads.len() >= 40, "only {} reads found", reads.len());
    for msg in &reads {
        let name = msg.name();
        let data = valid_reply(msg);
        let want = ask(msg, 0x80, &data).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut padded = data.clone();
        padded.extend_from_slice(&[0xA5; 7]);
        match msg.parse_reply(&padded) {
            // Fixed layout: the padding is ignored.
            Err(_) => assert_eq!(ask(msg, 0x80, &padded), Ok(want), "{name}: padded reply"),
            // Variable length (firmware tag, bootloader info): the padding is data.
            Ok(_) => assert!(ask(msg, 0x80, &padded).is_ok(), "{name}: padded reply"),
        }
        let short = ask(msg, 0x80, &data[..data.len() - 1]);
        if data.len() > 1 || short.is_err() {
            let e = short.expect_err(name);
            assert!(e.contains(name), "{name}: short reply error {e:?}");
        }
        let e = ask(msg, 0x80, &[]).expect_err(name);
        assert!(e.contains(name) && e.contains("no data"), "{name}: {e}");
        let e = ask(msg, 0xA0, &data).expect_err(name);
        assert!(e.contains(name) && e.contains("NACK"), "{name}: {e}");
    }
}

/// Reserved bits and booleans as TI's API reads them (restated from TI's DLPC350 API: power
/// `& 0x03` → standby when non-zero, test pattern `& 0x0F`, source bits 2:0 and width 5:3,
/// LED enable bits 3:0, booleans `!= 0`): a device reply with them set decodes like the
/// clean one, while the strict decode of the analyser names the reserved bits.
#[test]
fn replies_with_reserved_bits_decode_as_ti_reads_them() {
    let get = |code: u16| Message::decode(Direction::Read, code, &[]).unwrap();
    // (read code, clean reply, reply with reserved bits / non-0/1 boolean)
    let cases: &[(u16, &[u8], &[u8])] = &[
        (0x0200, &[1], &[0x02]),    // power: bits 1:0 ≠ 0 = standby
        (0x0200, &[0], &[0xFC]),    // power: bits 7:2 ignored
        (0x1203, &[7], &[0xF7]),    // test pattern & 0x0F
        (0x1A00, &[0x02], &[0xC2]), // input source: bits 7:6 reserved
        (0x1A07, &[0x08], &[0xF8]), // LED enable: bits 7:4 reserved
        (0x1A37, &[0x81], &[0xF9]), // data channel swap: bits 6:3 reserved
        (0x1008, &[1], &[0x80]),    // long-axis flip: boolean != 0
        (0x1009, &[1], &[0x02]),    // short-axis flip
        (0x1A1D, &[1, 0xBB, 0xBB], &[0x40, 0xBB, 0xBB]), // TRIG_OUT_1 invert
        (0x1A1E, &[1, 0xBB], &[0x04, 0xBB]), // TRIG_OUT_2 invert
        (0x1A31, &[2, 1, 2, 0], &[2, 0x09, 2, 0]), // pattern LUT repeat
    ];
    for &(code, clean, dirty) in cases {
        let msg = get(code);
        let want = msg.parse_reply(clean).unwrap_or_else(|e| panic!("{code:04x}: {e}"));
        assert_eq!(ask(&msg, 0x80, dirty).ok(), want, "0x{code:04x} {dirty:02x?}");
        assert!(msg.parse_reply(dirty).is_err(), "0x{code:04x}: strict decode accepted it");
    }
    // The analyser's strict decode names the reserved bits.
    let e = get(0x1A00).parse_reply(&[0xC2]).unwrap_err();
    assert_eq!(e.to_string(), "Input source select: reserved bits 0xc0 set in byte 0");
}
