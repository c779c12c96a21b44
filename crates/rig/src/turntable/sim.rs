//! The controller simulator: the firmware's [`Controller`] compiled for the host, driving a
//! virtual STEP/DIR driver and turntable, behind a pseudo-terminal. The host talks to it over
//! a real serial port (the pty's other end), exactly as to a board.
//!
//! The virtual driver counts STEP rising edges by DIR level while ENABLE is active; the home
//! switch is pressed over a sector of the table; time advances by the delays the core asks
//! for, optionally slept for real (scaled) so that a scan sees moves take time.

use std::convert::Infallible;
use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorType, InputPin, OutputPin};
use fringe_firmware::controller::{Controller, Stepper};
use fringe_protocol::link::StageConfig;
use serialport::{SerialPort, TTYPort};

use super::{LinkTurntable, TurntableError};

/// How the simulated stage behaves.
#[derive(Debug, Clone, Copy)]
pub struct SimOptions {
    /// The stage configuration the simulated firmware starts with.
    pub config: StageConfig,
    /// Table position at power-up, microsteps from the switch edge (unknown to the firmware).
    pub start_steps: i64,
    /// Width of the home switch's pressed sector, microsteps.
    pub switch_width: i64,
    /// Real seconds slept per simulated second (0: moves finish at once).
    pub time_scale: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self { config: StageConfig::DEFAULT, start_steps: 3000, switch_width: 200, time_scale: 0.0 }
    }
}

#[derive(Debug, Default)]
struct Driver {
    step_high: bool,
    dir_high: bool,
    enabled: bool,
    pending_ns: u64,
}

/// The virtual driver and table, shared by the pins.
#[derive(Debug)]
struct Rig {
    driver: Mutex<Driver>,
    table: Arc<AtomicI64>,
    steps_per_rev: i64,
    switch_width: i64,
    active_low_enable: bool,
    time_scale: f64,
}

#[derive(Debug)]
struct Pin(Arc<Rig>, Role);

#[derive(Debug, Clone, Copy)]
enum Role {
    Step,
    Dir,
    Enable,
}

impl ErrorType for Pin {
    type Error = Infallible;
}

impl OutputPin for Pin {
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.set(true);
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.set(false);
        Ok(())
    }
}

impl Pin {
    fn set(&mut self, high: bool) {
        let mut d = self.0.driver.lock().unwrap_or_else(|p| p.into_inner());
        match self.1 {
            Role::Step => {
                if high && !d.step_high && d.enabled {
                    let dir = if d.dir_high { 1 } else { -1 };
                    self.0.table.fetch_add(dir, Ordering::Relaxed);
                }
                d.step_high = high;
            }
            Role::Dir => d.dir_high = high,
            Role::Enable => d.enabled = high != self.0.active_low_enable,
        }
    }
}

#[derive(Debug)]
struct Switch(Arc<Rig>);

impl ErrorType for Switch {
    type Error = Infallible;
}

impl InputPin for Switch {
    /// Active low: reads low inside the switch sector.
    fn is_high(&mut self) -> Result<bool, Infallible> {
        let p = self.0.table.load(Ordering::Relaxed).rem_euclid(self.0.steps_per_rev);
        Ok(p >= self.0.switch_width)
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        self.is_high().map(|h| !h)
    }
}

#[derive(Debug)]
struct Clock(Arc<Rig>);

impl DelayNs for Clock {
    fn delay_ns(&mut self, ns: u32) {
        if self.0.time_scale <= 0.0 {
            return;
        }
        // Sleep in slices of ≥ 1 ms: the OS cannot sleep per step.
        let mut d = self.0.driver.lock().unwrap_or_else(|p| p.into_inner());
        d.pending_ns += (f64::from(ns) * self.0.time_scale) as u64;
        if d.pending_ns >= 1_000_000 {
            let sleep = std::mem::take(&mut d.pending_ns);
            drop(d);
            std::thread::sleep(Duration::from_nanos(sleep));
        }
    }
}

/// A running controller simulator. Dropping it stops the thread.
#[derive(Debug)]
pub struct SimController {
    stop: Arc<AtomicBool>,
    table: Arc<AtomicI64>,
    thread: Option<JoinHandle<()>>,
    port_name: Option<String>,
}

impl SimController {
    /// Starts the simulated firmware on one end of a new pty; returns it and a client on the
    /// other end.
    pub fn spawn(options: SimOptions) -> Result<(Self, LinkTurntable<TTYPort>), TurntableError> {
        let (mut host, mut device) = TTYPort::pair()
            .map_err(|e| TurntableError::Port { port: "pty".into(), message: e.to_string() })?;
        let timeout = Duration::from_millis(20);
        for p in [&mut host, &mut device] {
            p.set_timeout(timeout)
                .map_err(|e| TurntableError::Port { port: "pty".into(), message: e.to_string() })?;
        }
        let port_name = host.name();
        let stop = Arc::new(AtomicBool::new(false));
        let table = Arc::new(AtomicI64::new(options.start_steps));
        let controller = build(&options, table.clone())?;
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("turntable-sim".into())
                .spawn(move || serve(controller, device, &stop))?
        };
        let sim = Self { stop, table, thread: Some(thread), port_name };
        Ok((sim, LinkTurntable::new(host)))
    }

    /// The true table position, microsteps from the home switch edge (the simulator's truth,
    /// for tests).
    pub fn true_steps(&self) -> i64 {
        self.table.load(Ordering::Relaxed)
    }

    /// Turns the table behind the firmware's back (a bump, a slipping belt), for tests.
    pub fn disturb(&self, steps: i64) {
        self.table.fetch_add(steps, Ordering::Relaxed);
    }

    /// The pty device of the host end, when the OS names it.
    pub fn port_name(&self) -> Option<&str> {
        self.port_name.as_deref()
    }
}

impl Drop for SimController {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

type SimCore = Controller<Pin, Pin, Pin, Switch, Clock>;

fn build(options: &SimOptions, table: Arc<AtomicI64>) -> Result<SimCore, TurntableError> {
    let c = options.config;
    let spr = fringe_firmware::controller::config::validate(&c)
        .map_err(|error| TurntableError::Controller { request: "configure simulator", error })?;
    let rig = Arc::new(Rig {
        driver: Mutex::new(Driver::default()),
        table,
        steps_per_rev: spr.into(),
        switch_width: options.switch_width,
        active_low_enable: c.enable_active_low,
        time_scale: options.time_scale,
    });
    let stepper = Stepper::new(
        c,
        Pin(rig.clone(), Role::Step),
        Pin(rig.clone(), Role::Dir),
        Pin(rig.clone(), Role::Enable),
        Switch(rig.clone()),
        Clock(rig),
    )
    .map_err(|error| TurntableError::Controller { request: "configure simulator", error })?;
    Ok(Controller::new(stepper, "simulator"))
}

fn serve(mut controller: SimCore, mut port: TTYPort, stop: &AtomicBool) {
    let mut buf = [0u8; 256];
    while !stop.load(Ordering::Relaxed) {
        let n = match port.read(&mut buf) {
            Ok(0) => continue,
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) =>
            {
                continue;
            }
            Err(_) => return,
        };
        let mut out = Vec::new();
        controller.feed(&buf[..n], |frame| out.extend_from_slice(frame));
        if !out.is_empty() && port.write_all(&out).and_then(|_| port.flush()).is_err() {
            return;
        }
    }
}
