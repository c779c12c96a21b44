//! The I2C transport against embedded-hal-mock: a whole plan goes out as sub-address +
//! payload writes in the order of PROTOCOL.md §3.5, validation is polled with the status-byte read framing.
//! Sub-addresses restated from PROTOCOL.md §2.4 and, for display mode (0x69), pattern source
//! (0x6F) and trigger mode (0x70), from the programmer's guide example quoted on TI's E2E
//! forum (thread 311314).

use embedded_hal::i2c::ErrorKind;
use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use fringe_firmware::i2c::{I2cDlpc350, I2cError};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, plan};
use fringe_firmware::sequence::send::{SendError, SendOptions, execute};
use fringe_protocol::command::display::DisplayMode;

const ADDR: u8 = 0x1A;
/// A stand-in for TRIG_OUT_2 (0x1A1E), whose sub-address no source gives, to see it used.
const EXTRA: &[(u16, u8)] = &[(0x1A1E, 0xF1)];

fn plan_6x8bit() -> SequencePlan {
    plan(&PlanRequest { repeat: true, ..PlanRequest::new(6, BitDepth::new(8).unwrap(), 10_000) })
        .unwrap()
}

fn setup_writes() -> Vec<T> {
    vec![
        T::write(ADDR, vec![0x65, 0x00]),                   // stop
        T::write(ADDR, vec![0x69, 0x01]),                   // display mode: pattern
        T::write(ADDR, vec![0x6F, 0x03]),                   // source: flash
        T::write(ADDR, vec![0x75, 0x05, 0x01, 0x05, 0x01]), // 6 entries, repeat, 6, 2 images
        T::write(ADDR, vec![0x70, 0x01]),                   // trigger mode 1
        T::write(ADDR, vec![0x66, 0x10, 0x27, 0, 0, 0x10, 0x27, 0, 0]), // 10 000 / 10 000 µs
        T::write(ADDR, vec![0x77, 0x01]),                   // open image LUT
        T::write(ADDR, vec![0x76, 0x00]),
        T::write(ADDR, vec![0x78, 0x01, 0x00]), // TI's 2-entry swap of [0, 1]
        T::write(ADDR, vec![0x77, 0x00]),
        T::write(ADDR, vec![0x77, 0x02]), // open pattern LUT
        T::write(ADDR, vec![0x76, 0x00]),
        T::write(
            ADDR,
            vec![
                0x78, 0x00, 0x78, 0x04, 0x04, 0x78, 0x00, 0x08, 0x78, 0x00, 0x00, 0x78, 0x04, 0x04,
                0x78, 0x00, 0x08, 0x78, 0x00,
            ],
        ),
        T::write(ADDR, vec![0x77, 0x00]), // close
        T::write(ADDR, vec![0x7D, 0x00]), // validate
    ]
}

#[test]
fn plan_over_i2c() {
    let mut expect = setup_writes();
    // Reads: sub-address written, then status byte (0x01 = done) + data.
    expect.push(T::write(ADDR, vec![0x7D]));
    expect.push(T::read(ADDR, vec![0x01, 0x80])); // validation busy
    expect.push(T::write(ADDR, vec![0x7D]));
    expect.push(T::read(ADDR, vec![0x00, 0x00])); // status byte: not ready yet, read again
    expect.push(T::read(ADDR, vec![0x01, 0x00])); // done, clean
    expect.push(T::write(ADDR, vec![0x65, 0x02])); // start
    let mut link = I2cDlpc350::new(Mock::new(&expect), NoopDelay::new()).with_sub_addresses(EXTRA);
    let status = execute(&mut link, &plan_6x8bit(), &SendOptions::ti()).unwrap();
    assert_eq!(status.0, 0);
    let (mut bus, _) = link.release();
    bus.done();
}

#[test]
fn device_rejection_stops_before_start() {
    let mut expect = setup_writes();
    expect.push(T::write(ADDR, vec![0x7D]));
    expect.push(T::read(ADDR, vec![0x01, 0x02])); // pattern numbers invalid
    let mut link = I2cDlpc350::new(Mock::new(&expect), NoopDelay::new()).with_sub_addresses(EXTRA);
    let err = execute(&mut link, &plan_6x8bit(), &SendOptions::ti()).unwrap_err();
    assert!(matches!(err, SendError::DeviceRejected(s) if s.0 == 0x02));
    let (mut bus, _) = link.release();
    bus.done();
}

#[test]
fn missing_sub_address_fails_before_the_bus() {
    // TRIG_OUT_2 (sent by TI's SDK bring-up) has no sub-address: nothing goes out, not even
    // the power or stop command.
    let expect: [T; 0] = [];
    let mut link = I2cDlpc350::new(Mock::new(&expect), NoopDelay::new());
    let err = execute(&mut link, &plan_6x8bit(), &SendOptions::ti_sdk()).unwrap_err();
    assert!(matches!(err, SendError::Link(I2cError::NoSubAddress { code: 0x1A1E, .. })), "{err:?}");
    let (mut bus, _) = link.release();
    bus.done();
}

#[test]
fn bus_errors_carry_the_command() {
    let expect = [T::write(ADDR, vec![0x69, 0x01]).with_error(ErrorKind::Other)];
    let mut link = I2cDlpc350::new(Mock::new(&expect), NoopDelay::new())
        .with_sub_addresses(EXTRA)
        .with_address(ADDR);
    let err = link.write(&DisplayMode::Pattern).unwrap_err();
    assert!(matches!(err, I2cError::Bus { code: 0x1A1B, source: ErrorKind::Other, .. }));
    let (mut bus, _) = link.release();
    bus.done();
}

#[test]
fn read_status_byte_bit_1_is_a_failure() {
    let expect = [T::write(ADDR, vec![0x7D]), T::read(ADDR, vec![0x03, 0x00])];
    let mut link = I2cDlpc350::new(Mock::new(&expect), NoopDelay::new());
    let err = link.read(&fringe_protocol::command::pattern::GetValidationStatus, 1).unwrap_err();
    assert!(matches!(err, I2cError::Failed { code: 0x1A1A, status: 0x03, .. }), "{err:?}");
    assert!(err.to_string().contains("failed"));
    let (mut bus, _) = link.release();
    bus.done();
}
