//! Turntable controller core: exact pin/delay transactions, ramp timing against the planned
//! velocity profile, exact positions after many random moves, homing, limits, stalls, trigger
//! routing, and the request loop under a random byte stream.

use std::cell::RefCell;
use std::convert::Infallible;
use std::rc::Rc;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorType, InputPin, OutputPin};
use embedded_hal_mock::eh1::delay::{CheckedDelay, Transaction as D};
use embedded_hal_mock::eh1::digital::{Mock as Pin, State, Transaction as P};
use fringe_firmware::controller::{Controller, Stepper, TriggerRouter};
use fringe_protocol::link::{
    self, Answer, FrameDecoder, LinkError, Reply, Request, StageConfig, TriggerConfig,
};
use rand::{Rng, SeedableRng};

fn cfg() -> StageConfig {
    StageConfig { settle_ms: 0, ..StageConfig::DEFAULT }
}

// ---------------------------------------------------------------- exact transactions

#[test]
fn two_step_move_emits_the_planned_pins_and_delays() {
    // a = 2e6 steps/s², 2 steps, v = 10 000 (never reached: triangle). t(1) = √(2/a) = 1 ms,
    // T = 2·√(n/a) = 2 ms. STEP high 2 µs, DIR setup 1 µs.
    let c = StageConfig { accel_sps2: 2_000_000, max_speed_sps: 10_000, ..cfg() };
    let step = Pin::new(&[
        P::set(State::Low),
        P::set(State::High),
        P::set(State::Low),
        P::set(State::High),
        P::set(State::Low),
    ]);
    let dir = Pin::new(&[P::set(State::High)]);
    // ENABLE active low: driven high (off) at start, low when enabled.
    let en = Pin::new(&[P::set(State::High), P::set(State::Low)]);
    let home = Pin::new(&[]);
    let delay = CheckedDelay::new(&[
        D::delay_ns(1000),
        D::delay_ns(1_000_000),
        D::delay_ns(2000),
        D::delay_ns(998_000),
        D::delay_ns(2000),
    ]);
    let mut s = Stepper::new(c, step, dir, en, home, delay).unwrap();
    s.set_enabled(true).unwrap();
    s.move_by(2).unwrap();
    assert_eq!(s.position(), 2);
    let (mut step, mut dir, mut en, mut home, mut delay) = s.release();
    step.done();
    dir.done();
    en.done();
    home.done();
    delay.done();
}

#[test]
fn homing_backs_off_then_stops_at_the_switch_edge() {
    // Switch active low. Not pressed at start (no back-off steps), pressed after two steps.
    let c = StageConfig { home_speed_sps: 1000, home_offset_steps: -7, ..cfg() };
    let step = Pin::new(&[
        P::set(State::Low),
        P::set(State::High),
        P::set(State::Low),
        P::set(State::High),
        P::set(State::Low),
    ]);
    let dir = Pin::new(&[P::set(State::Low), P::set(State::High)]);
    let en = Pin::new(&[P::set(State::High), P::set(State::Low)]);
    let home = Pin::new(&[
        P::get(State::High), // back-off: already released
        P::get(State::High),
        P::get(State::High),
        P::get(State::Low), // pressed
    ]);
    let delay = CheckedDelay::new(&[
        D::delay_ns(1000), // DIR setup (backwards)
        D::delay_ns(1000), // DIR setup (forwards)
        D::delay_ns(2000),
        D::delay_ns(998_000), // 1 ms per step at 1000 steps/s
        D::delay_ns(2000),
        D::delay_ns(998_000),
    ]);
    let mut s = Stepper::new(c, step, dir, en, home, delay).unwrap();
    s.set_enabled(true).unwrap();
    s.home().unwrap();
    assert!(s.is_homed());
    assert_eq!(s.position(), -7);
    let (mut step, mut dir, mut en, mut home, mut delay) = s.release();
    step.done();
    dir.done();
    en.done();
    home.done();
    delay.done();
}

// ---------------------------------------------------------------- a model of the driver

/// A STEP/DIR driver and turntable: counts STEP rising edges by DIR, time advanced by the
/// delays, home switch pressed over `[switch_at, switch_at + switch_width)` of the table turn.
#[derive(Debug, Default)]
struct Model {
    now_ns: u64,
    step_high: bool,
    dir_high: bool,
    enabled: bool,
    table: i64,
    edges: Vec<u64>,
    record: bool,
    steps_per_rev: i64,
    switch_at: i64,
    switch_width: i64,
    slip_every: u64,
    count: u64,
}

type Shared = Rc<RefCell<Model>>;
#[derive(Debug)]
struct StepPin(Shared);
#[derive(Debug)]
struct DirPin(Shared);
#[derive(Debug)]
struct EnPin(Shared);
#[derive(Debug)]
struct HomePin(Shared);
#[derive(Debug)]
struct Clock(Shared);

impl ErrorType for StepPin {
    type Error = Infallible;
}
impl ErrorType for DirPin {
    type Error = Infallible;
}
impl ErrorType for EnPin {
    type Error = Infallible;
}
impl ErrorType for HomePin {
    type Error = Infallible;
}
impl OutputPin for StepPin {
    fn set_high(&mut self) -> Result<(), Infallible> {
        let mut m = self.0.borrow_mut();
        if !m.step_high && m.enabled {
            m.count += 1;
            // A slipping belt: every `slip_every`-th step does not turn the table.
            if m.slip_every == 0 || !m.count.is_multiple_of(m.slip_every) {
                m.table += if m.dir_high { 1 } else { -1 };
            }
            if m.record {
                let t = m.now_ns;
                m.edges.push(t);
            }
        }
        m.step_high = true;
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.0.borrow_mut().step_high = false;
        Ok(())
    }
}
impl OutputPin for DirPin {
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.0.borrow_mut().dir_high = true;
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.0.borrow_mut().dir_high = false;
        Ok(())
    }
}
impl OutputPin for EnPin {
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.0.borrow_mut().enabled = false; // active low
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.0.borrow_mut().enabled = true;
        Ok(())
    }
}
impl InputPin for HomePin {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        let m = self.0.borrow();
        let p = (m.table - m.switch_at).rem_euclid(m.steps_per_rev);
        Ok(p >= m.switch_width) // active low
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        self.is_high().map(|h| !h)
    }
}
impl DelayNs for Clock {
    fn delay_ns(&mut self, ns: u32) {
        self.0.borrow_mut().now_ns += u64::from(ns);
    }
}

type ModelStepper = Stepper<StepPin, DirPin, EnPin, HomePin, Clock>;

fn model_stage(c: StageConfig, table_at: i64) -> (ModelStepper, Shared) {
    let spr = i64::from(c.full_steps_per_rev) * i64::from(c.microsteps) * i64::from(c.gear_num)
        / i64::from(c.gear_den);
    let m = Rc::new(RefCell::new(Model {
        steps_per_rev: spr,
        switch_at: 100,
        switch_width: spr / 20,
        table: table_at,
        ..Model::default()
    }));
    let s = Stepper::new(
        c,
        StepPin(m.clone()),
        DirPin(m.clone()),
        EnPin(m.clone()),
        HomePin(m.clone()),
        Clock(m.clone()),
    )
    .unwrap();
    (s, m)
}

// ---------------------------------------------------------------- ramp timing

/// The planned profile: v(t) = min(a·t, v_max, a·(T − t)), T from the move's length.
fn planned_speed(t: f64, n: f64, v: f64, a: f64) -> f64 {
    let total = if n * a >= v * v { n / v + v / a } else { 2.0 * (n / a).sqrt() };
    (a * t).min(v).min(a * (total - t))
}

#[test]
fn step_edges_follow_the_planned_velocity_profile_within_one_percent() {
    for (n, v, a) in [
        (20_000u32, 3200u32, 6400u32),
        (500, 3200, 6400),
        (12_345, 40_000, 250_000),
        (3, 1000, 100),
    ] {
        let c = StageConfig { max_speed_sps: v, accel_sps2: a, pulse_ns: 1000, ..cfg() };
        let (mut s, m) = model_stage(c, 0);
        s.set_enabled(true).unwrap();
        m.borrow_mut().record = true;
        let start = m.borrow().now_ns + u64::from(c.dir_setup_ns);
        s.move_by(i64::from(n)).unwrap();
        let m = m.borrow();
        assert_eq!(m.edges.len(), n as usize);
        let (vf, af, nf) = (f64::from(v), f64::from(a), f64::from(n));
        let mut prev = 0.0;
        for (i, &e) in m.edges.iter().enumerate() {
            let t = (e - start) as f64 * 1e-9;
            // The mean speed over one step interval equals the profile at its midpoint.
            let measured = 1.0 / (t - prev);
            let planned = planned_speed(0.5 * (t + prev), nf, vf, af);
            let err = (measured - planned).abs() / planned;
            // Where the interval straddles a corner of the profile the midpoint rule is not
            // exact; compare against the mean of the profile over the interval there.
            let mean = (0..=100)
                .map(|k| planned_speed(prev + (t - prev) * k as f64 / 100.0, nf, vf, af))
                .sum::<f64>()
                / 101.0;
            let err_mean = (measured - mean).abs() / mean;
            assert!(
                err < 0.01 || err_mean < 0.01,
                "n={n} v={v} a={a} step {}: {measured:.2} steps/s, planned {planned:.2}",
                i + 1
            );
            prev = t;
        }
        let total = if nf * af >= vf * vf { nf / vf + vf / af } else { 2.0 * (nf / af).sqrt() };
        assert!((prev - total).abs() < 1e-6, "move took {prev} s, planned {total} s");
    }
}

// ---------------------------------------------------------------- exact positions

/// Nearest microstep to `udeg`, restated: round(udeg · spr / 360e6), ties away from zero.
fn nearest_step(udeg: i32, spr: i64) -> i64 {
    (f64::from(udeg) * spr as f64 / 360e6).round() as i64
}

#[test]
fn ten_thousand_random_moves_end_at_the_exact_step() {
    let c = StageConfig {
        full_steps_per_rev: 200,
        microsteps: 2,
        gear_num: 3,
        gear_den: 2,
        max_speed_sps: 20_000,
        accel_sps2: 400_000,
        pulse_ns: 1000,
        ..cfg()
    };
    let spr = 600i64;
    let (mut s, m) = model_stage(c, 37);
    s.set_enabled(true).unwrap();
    s.home().unwrap();
    // After homing the table sits at the switch edge, which is angle zero here.
    let zero = m.borrow().table - s.position();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10_000);
    for k in 0..10_000 {
        let before = s.position();
        let expected = if rng.random_bool(0.5) {
            let udeg = rng.random_range(-720_000_000..720_000_000);
            s.goto_angle(udeg).unwrap();
            let d = s.position() - before;
            assert!(d.abs() <= spr / 2, "move {k}: {d} steps is not the short way");
            assert_eq!(s.position().rem_euclid(spr), nearest_step(udeg, spr).rem_euclid(spr));
            before + d
        } else {
            let steps = rng.random_range(-700..=700);
            s.move_by(steps).unwrap();
            before + steps
        };
        assert_eq!(s.position(), expected, "move {k}");
        assert_eq!(m.borrow().table - zero, expected, "move {k}: driver count differs");
    }
}

// ---------------------------------------------------------------- limits and faults

#[test]
fn absolute_moves_need_homing_and_an_enabled_motor() {
    let (mut s, _) = model_stage(cfg(), 0);
    assert_eq!(s.move_by(10), Err(LinkError::Disabled));
    s.set_enabled(true).unwrap();
    assert_eq!(s.goto_angle(1), Err(LinkError::NotHomed));
}

#[test]
fn travel_limit_takes_the_long_way_or_refuses() {
    let c = StageConfig {
        travel_limit_steps: 12_800 * 3 / 4,
        max_speed_sps: 200_000,
        accel_sps2: 50_000_000,
        ..cfg()
    };
    let (mut s, _) = model_stage(c, 0);
    s.set_enabled(true).unwrap();
    s.home().unwrap();
    s.goto_angle(170_000_000).unwrap(); // +6044
    assert_eq!(s.position(), 6044);
    // 260°: the short way (+90° → 9244) stays inside ±9600.
    s.goto_angle(260_000_000).unwrap();
    assert_eq!(s.position(), 9244);
    // 300° the short way is +40° → 10 667 > 9600: the long way (−320°) is taken.
    s.goto_angle(300_000_000).unwrap();
    assert_eq!(s.position(), 10_667 - 12_800);
    assert_eq!(s.move_by(-9000), Err(LinkError::Limit { target: -2133 - 9000, limit: 9600 }));
}

#[test]
fn home_switch_never_seen_is_reported() {
    let (mut s, m) = model_stage(cfg(), 0);
    m.borrow_mut().switch_width = 0;
    s.set_enabled(true).unwrap();
    assert_eq!(s.home(), Err(LinkError::HomeNotFound { searched: 16_000 }));
    assert!(!s.is_homed());
}

#[test]
fn slipping_table_is_caught_at_the_index() {
    let c = StageConfig {
        index_window_steps: 700,
        max_speed_sps: 200_000,
        accel_sps2: 50_000_000,
        ..cfg()
    };
    let (mut s, m) = model_stage(c, 0);
    s.set_enabled(true).unwrap();
    s.home().unwrap();
    // Without slip, whole turns pass the index cleanly.
    for _ in 0..3 {
        s.move_by(12_800).unwrap();
    }
    m.borrow_mut().slip_every = 10;
    let r = (0..3).try_for_each(|_| s.move_by(12_800));
    assert!(matches!(r, Err(LinkError::Stall { .. })), "{r:?}");
    assert!(!s.is_homed());
}

#[test]
fn bad_configuration_is_refused_with_the_limit() {
    let bad = StageConfig { gear_num: 3, gear_den: 7, ..cfg() };
    let (s, _) = model_stage(cfg(), 0);
    let (step, dir, en, home, clock) = s.release();
    let err = Stepper::new(bad, step, dir, en, home, clock).unwrap_err();
    assert!(matches!(err, LinkError::OutOfRange { field: link::Field::StepsPerRev, .. }));
    let c = StageConfig { max_speed_sps: 300_000, ..cfg() };
    let (s, _) = model_stage(cfg(), 0);
    let (step, dir, en, home, clock) = s.release();
    let err = Stepper::new(c, step, dir, en, home, clock).unwrap_err();
    assert_eq!(err.to_string(), "max_speed_sps = 300000 is out of range (1..=200000)");
}

// ---------------------------------------------------------------- triggers

#[test]
fn triggers_are_counted_stamped_and_divided() {
    let mut r: TriggerRouter<4> = TriggerRouter::new();
    r.configure(TriggerConfig { camera: true, divider: 3, width_us: 50 }).unwrap();
    let fired: Vec<bool> = (0..7).map(|k| r.on_pulse(1000 * k)).collect();
    assert_eq!(fired, [true, false, false, true, false, false, true]);
    let (stamps, dropped) = r.take_stamps();
    assert_eq!(stamps.as_slice(), &[0, 1000, 2000, 3000]);
    assert_eq!(dropped, 3);
    assert_eq!(r.count(), 7);
    // Polled input: only rising edges count.
    let mut input = Pin::new(&[
        P::get(State::Low),
        P::get(State::High),
        P::get(State::High),
        P::get(State::Low),
        P::get(State::High),
    ]);
    r.configure(TriggerConfig { camera: false, divider: 1, width_us: 50 }).unwrap();
    for t in 0..5 {
        r.poll(&mut input, t).unwrap();
    }
    input.done();
    assert_eq!(r.count(), 2);
    assert_eq!(r.take_stamps().0.as_slice(), &[1, 4]);
    // The camera pulse: high, width, low.
    let mut cam = Pin::new(&[P::set(State::High), P::set(State::Low)]);
    let mut delay = CheckedDelay::new(&[D::delay_us(50)]);
    r.fire_camera(&mut cam, &mut delay).unwrap();
    cam.done();
    delay.done();
    assert_eq!(r.camera_count(), 1);
    assert!(r.configure(TriggerConfig { camera: true, divider: 0, width_us: 5 }).is_err());
}

// ---------------------------------------------------------------- the request loop

fn replies(bytes: &[u8]) -> Vec<Reply> {
    let mut dec: FrameDecoder = FrameDecoder::new();
    let mut out = Vec::new();
    for &b in bytes {
        if let Some(f) = dec.push(b) {
            out.push(link::decode_reply(f.expect("controller frames are intact")).unwrap());
        }
    }
    out
}

#[test]
fn hello_checks_the_version() {
    let (s, _) = model_stage(cfg(), 0);
    let mut c = Controller::new(s, "test");
    match c.handle(Request::Hello { protocol: link::PROTOCOL_VERSION }).unwrap() {
        Answer::Hello { protocol, firmware, board } => {
            assert_eq!(protocol, link::PROTOCOL_VERSION);
            assert_eq!(firmware.minor, env!("CARGO_PKG_VERSION_MINOR").parse::<u16>().unwrap());
            assert_eq!(board.as_str(), "test");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        c.handle(Request::Hello { protocol: 99 }),
        Err(LinkError::VersionMismatch { host: 99, controller: link::PROTOCOL_VERSION })
    );
}

#[test]
fn random_byte_stream_loses_no_request() {
    let c = StageConfig { max_speed_sps: 200_000, accel_sps2: 50_000_000, ..cfg() };
    let (s, m) = model_stage(c, 0);
    let mut ctl = Controller::new(s, "test");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0xF022);
    let mut out = Vec::new();
    let mut wire = [0u8; link::MAX_ENCODED];
    let mut expect = 0i64;
    let n = link::encode_request(0, &Request::Enable(true), &mut wire).unwrap();
    ctl.feed(&wire[..n], |r| out.extend_from_slice(r));
    for id in 1..=3000u16 {
        // Garbage: random bytes, sometimes a real frame cut short or with a flipped bit.
        let mut noise: Vec<u8> = (0..rng.random_range(0..64)).map(|_| rng.random()).collect();
        if rng.random_bool(0.3) {
            let n = link::encode_request(9999, &Request::Move { steps: 1 }, &mut wire).unwrap();
            let mut f = wire[..n].to_vec();
            if rng.random_bool(0.5) {
                f.truncate(rng.random_range(1..n - 1));
            } else {
                let k = rng.random_range(1..n - 1);
                f[k] ^= 1 << rng.random_range(0..8);
                if f[k] == 0 {
                    f[k] = 0x80;
                }
            }
            noise.extend(f);
        }
        ctl.feed(&noise, |r| out.extend_from_slice(r));
        let steps = rng.random_range(-50..50);
        expect += i64::from(steps);
        let n = link::encode_request(id, &Request::Move { steps }, &mut wire).unwrap();
        ctl.feed(&wire[..n], |r| out.extend_from_slice(r));
    }
    let replies = replies(&out);
    let mut answered = vec![0u32; 3001];
    for r in &replies {
        match (r.id, &r.result) {
            (Some(id), Ok(Answer::Done(_))) if id <= 3000 => answered[id as usize] += 1,
            (_, Err(_)) => {}
            other => panic!("unexpected reply {other:?}"),
        }
    }
    assert!(answered.iter().all(|&n| n == 1), "a request was lost or answered twice");
    assert!(replies.iter().filter(|r| r.result.is_err()).count() > 500);
    assert_eq!(ctl.stepper().position(), expect);
    assert_eq!(m.borrow().table, expect);
}

#[test]
fn a_repeated_id_is_answered_again_not_carried_out_twice() {
    let (s, m) = model_stage(cfg(), 0);
    let mut ctl = Controller::new(s, "test");
    let mut wire = [0u8; link::MAX_ENCODED];
    let mut out = Vec::new();
    for (id, req) in [
        (1, Request::Enable(true)),
        (2, Request::Move { steps: 5 }),
        (2, Request::Move { steps: 5 }),
    ] {
        let n = link::encode_request(id, &req, &mut wire).unwrap();
        ctl.feed(&wire[..n], |r| out.extend_from_slice(r));
    }
    let r = replies(&out);
    assert_eq!(r.len(), 3);
    assert_eq!(r[1], r[2]);
    assert_eq!(m.borrow().table, 5);
}
