//! Sending a sequence the way TI's SDK does, against the DLPC350 emulator.
//!
//! Restated from TI's LightCrafter 4500 SDK (`lcr4500.cpp`, `CreateSendStartSequenceLut`):
//! power normal before anything else reaches the device, and for variable-exposure
//! sequences the var-exp configuration (0x1A40) only after the image LUT (mailbox 1) and the
//! var-exp pattern LUT (mailbox 3, 0x1A3F offset + 0x1A3E data per entry).

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, plan};
use fringe_firmware::sequence::send::{SendOptions, execute, setup_messages};
use fringe_protocol::Device;
use fringe_protocol::command::system::PowerControl;
use fringe_rig::Emulator;

fn six_8bit() -> SequencePlan {
    plan(&PlanRequest { repeat: true, ..PlanRequest::new(6, BitDepth::new(8).unwrap(), 10_000) })
        .unwrap()
}

#[test]
fn upload_after_standby_wakes_the_device_first() {
    let mut d = Device::new(Emulator::new().with_images(4));
    d.write(&PowerControl::Standby).unwrap();
    // TI's API order (no bring-up) goes to a sleeping device and is refused …
    assert!(execute(&mut d, &six_8bit(), &SendOptions::ti()).is_err());
    // … the SDK bring-up wakes it first and the sequence starts.
    let status = execute(&mut d, &six_8bit(), &SendOptions::ti_sdk()).unwrap();
    assert_eq!(status.0, 0);
    assert_eq!(d.transport().state().power, PowerControl::Normal);
}

#[test]
fn var_exp_config_follows_both_luts() {
    let req = PlanRequest {
        variable_exposure: true,
        ..PlanRequest::new(6, BitDepth::new(8).unwrap(), 10_000)
    };
    let p: SequencePlan<1824, 256> = plan(&req).unwrap();
    for opts in [SendOptions::ti(), SendOptions::ti_sdk()] {
        let mut codes = Vec::new();
        setup_messages(&p, &opts, |m| {
            codes.push((m.code(), m.clone()));
            Ok::<(), ()>(())
        })
        .unwrap();
        let last_lut = codes.iter().rposition(|(c, _)| *c == 0x1A3E).unwrap();
        let config = codes.iter().position(|(c, _)| *c == 0x1A40).unwrap();
        let image_lut = codes.iter().position(|(c, _)| *c == 0x1A34).unwrap();
        assert!(
            image_lut < last_lut && last_lut < config,
            "{:x?}",
            codes.iter().map(|c| c.0).collect::<Vec<_>>()
        );
        assert_eq!(config, codes.len() - 1, "0x1A40 is the last setup message");
    }
    // And the emulator accepts the order: validation passes and the sequence starts.
    let mut d = Device::new(Emulator::new().with_images(4));
    assert_eq!(execute(&mut d, &p, &SendOptions::ti_sdk()).unwrap().0, 0);
}
