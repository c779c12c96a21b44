//! The controller simulator behind a pseudo-terminal, driven through the serial client: the
//! virtual table's true position is checked after every move.

use std::io::Write;

use fringe_protocol::link::{LinkError, Request};
use fringe_rig::turntable::{SimController, SimOptions, Turntable, TurntableError, status_deg};

#[test]
fn host_homes_and_turns_the_simulated_table_over_a_pty() {
    let (sim, mut tt) = SimController::spawn(SimOptions::default()).unwrap();
    let hello = tt.hello().unwrap();
    assert_eq!(hello.board, "simulator");
    assert_eq!(hello.protocol, fringe_protocol::link::PROTOCOL_VERSION);
    let st = tt.status().unwrap();
    assert!(!st.homed && !st.enabled);
    // Absolute moves before homing are refused with the reason.
    let err = tt.goto_deg(10.0).unwrap_err();
    assert!(matches!(err, TurntableError::Controller { error: LinkError::NotHomed, .. }), "{err}");
    let st = tt.home().unwrap();
    assert!(st.homed);
    assert_eq!(st.position_steps, 0);
    let spr = i64::from(st.steps_per_rev);
    // The switch sector starts at true position 0 (mod one turn): homing ends on its edge.
    let edge = sim.true_steps();
    assert_eq!(edge.rem_euclid(spr), 0);
    for (deg, expect) in [(90.0, 3200), (350.0, -356), (-45.0, -1600), (720.0, 0), (180.0, 6400)] {
        let st = tt.goto_deg(deg).unwrap();
        assert_eq!(st.position_steps, expect, "goto {deg}");
        assert_eq!(sim.true_steps() - edge, expect, "true table after goto {deg}");
        let want = f64::rem_euclid(deg, 360.0);
        assert!((status_deg(&st) - want).abs() < 0.03, "{} vs {want}", status_deg(&st));
    }
}

#[test]
fn garbage_on_the_line_gets_error_replies_and_the_next_request_works() {
    let (_sim, tt) = SimController::spawn(SimOptions::default()).unwrap();
    let mut port = tt.release();
    port.write_all(&[0x13, 0x37, 0x00, 0xFF, 0x01, 0x02, 0x00]).unwrap();
    let mut tt = fringe_rig::turntable::LinkTurntable::new(port);
    // Error replies to the garbage carry no id and are not mistaken for the answer.
    assert_eq!(tt.status().unwrap().position_steps, 0);
    let err = tt.request(Request::Hello { protocol: 99 }).unwrap_err();
    assert!(
        matches!(
            err,
            TurntableError::Controller { error: LinkError::VersionMismatch { host: 99, .. }, .. }
        ),
        "{err}"
    );
}
