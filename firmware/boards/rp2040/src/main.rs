//! Turntable controller for the Raspberry Pi Pico: the `fringe-firmware` controller core on
//! RP2040 pins, talking to the host over USB CDC serial.
//!
//! Pins: GP2 STEP, GP3 DIR, GP4 ENABLE (active low), GP5 home switch (to GND, pull-up),
//! GP6 projector TRIG_OUT in, GP7 camera trigger out, GP25 the on-board LED (lit when homed).
//!
//! USB is serviced from the main loop and, during moves, from inside the delay the stepper
//! waits in (a deadline-based busy wait on the 1 MHz timer, so rounding never accumulates), so
//! the device stays enumerated and keeps receiving while the table turns. Trigger routing runs
//! in the main loop: captures happen with the table still.
#![no_std]
#![no_main]

use core::cell::RefCell;

use critical_section::Mutex;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::OutputPin;
use fringe_firmware::controller::{Controller, Stepper};
use fringe_protocol::link::StageConfig;
use panic_halt as _;
use rp2040_hal as hal;
use usb_device::class_prelude::UsbBusAllocator;
use usb_device::prelude::{StringDescriptors, UsbDevice, UsbDeviceBuilder, UsbVidPid};
use usbd_serial::SerialPort;

/// Second-stage bootloader for the Pico's W25Q080 flash.
#[unsafe(link_section = ".boot2")]
#[used]
pub static BOOT2_FIRMWARE: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

const XOSC_HZ: u32 = 12_000_000;

struct Usb {
    dev: UsbDevice<'static, hal::usb::UsbBus>,
    serial: SerialPort<'static, hal::usb::UsbBus>,
}

static USB: Mutex<RefCell<Option<Usb>>> = Mutex::new(RefCell::new(None));

/// Services USB once; reads received bytes into `buf` (0 when none).
fn usb_poll(buf: &mut [u8]) -> usize {
    critical_section::with(|cs| {
        let mut usb = USB.borrow_ref_mut(cs);
        let Some(Usb { dev, serial }) = usb.as_mut() else {
            return 0;
        };
        if !dev.poll(&mut [serial]) {
            return 0;
        }
        serial.read(buf).unwrap_or(0)
    })
}

/// Services USB once, without taking received bytes (they wait in the class buffer).
fn usb_keepalive() {
    critical_section::with(|cs| {
        if let Some(Usb { dev, serial }) = USB.borrow_ref_mut(cs).as_mut() {
            dev.poll(&mut [serial]);
        }
    })
}

/// Writes `data` to the host; gives up after 100 ms without progress (port closed).
fn usb_write(timer: &hal::Timer, mut data: &[u8]) {
    let mut last = timer.get_counter().ticks();
    while !data.is_empty() && timer.get_counter().ticks() - last < 100_000 {
        let n = critical_section::with(|cs| {
            let mut usb = USB.borrow_ref_mut(cs);
            let Some(Usb { dev, serial }) = usb.as_mut() else {
                return data.len();
            };
            dev.poll(&mut [serial]);
            serial.write(data).unwrap_or(0)
        });
        if n > 0 {
            data = &data[n..];
            last = timer.get_counter().ticks();
        }
    }
}

/// A delay that waits for a running deadline on the 1 MHz timer and services USB meanwhile.
struct PollingDelay {
    timer: hal::Timer,
    deadline_ns: u64,
}

impl PollingDelay {
    fn now_ns(&self) -> u64 {
        self.timer.get_counter().ticks() * 1000
    }
}

impl DelayNs for PollingDelay {
    fn delay_ns(&mut self, ns: u32) {
        let now = self.now_ns();
        // After idling the deadline is stale: start from now.
        if self.deadline_ns + 50_000 < now {
            self.deadline_ns = now;
        }
        self.deadline_ns += u64::from(ns);
        loop {
            let now = self.now_ns();
            if now >= self.deadline_ns {
                break;
            }
            if self.deadline_ns - now > 40_000 {
                usb_keepalive();
            }
        }
    }
}

#[hal::entry]
fn main() -> ! {
    let mut pac = hal::pac::Peripherals::take().unwrap();
    let mut watchdog = hal::Watchdog::new(pac.WATCHDOG);
    let Ok(clocks) = hal::clocks::init_clocks_and_plls(
        XOSC_HZ,
        pac.XOSC,
        pac.CLOCKS,
        pac.PLL_SYS,
        pac.PLL_USB,
        &mut pac.RESETS,
        &mut watchdog,
    ) else {
        panic!("clocks");
    };
    let sio = hal::Sio::new(pac.SIO);
    let pins = hal::gpio::Pins::new(pac.IO_BANK0, pac.PADS_BANK0, sio.gpio_bank0, &mut pac.RESETS);
    let timer = hal::Timer::new(pac.TIMER, &mut pac.RESETS, &clocks);

    let bus: &'static UsbBusAllocator<hal::usb::UsbBus> = cortex_m::singleton!(
        : UsbBusAllocator<hal::usb::UsbBus> = UsbBusAllocator::new(hal::usb::UsbBus::new(
            pac.USBCTRL_REGS,
            pac.USBCTRL_DPRAM,
            clocks.usb_clock,
            true,
            &mut pac.RESETS,
        ))
    )
    .unwrap();
    let serial = SerialPort::new(bus);
    let dev = UsbDeviceBuilder::new(bus, UsbVidPid(0x16c0, 0x27dd))
        .strings(&[StringDescriptors::default()
            .manufacturer("fringe")
            .product("fringe turntable controller")
            .serial_number("RP2040")])
        .unwrap()
        .device_class(usbd_serial::USB_CLASS_CDC)
        .build();
    critical_section::with(|cs| USB.borrow(cs).replace(Some(Usb { dev, serial })));

    let step = pins.gpio2.into_push_pull_output();
    let dir = pins.gpio3.into_push_pull_output();
    let enable = pins.gpio4.into_push_pull_output();
    let home = pins.gpio5.into_pull_up_input();
    let mut trig_in = pins.gpio6.into_pull_down_input();
    let mut camera = pins.gpio7.into_push_pull_output();
    let mut led = pins.gpio25.into_push_pull_output();
    let delay = PollingDelay { timer, deadline_ns: 0 };
    let Ok(stepper) = Stepper::new(StageConfig::DEFAULT, step, dir, enable, home, delay) else {
        panic!("stage configuration");
    };
    let mut controller = Controller::new(stepper, "rp2040-pico");
    let mut camera_delay = timer;
    let mut buf = [0u8; 64];
    loop {
        let now = timer.get_counter().ticks();
        if let Ok(true) = controller.triggers_mut().poll(&mut trig_in, now) {
            let _ = controller.triggers_mut().fire_camera(&mut camera, &mut camera_delay);
        }
        let n = usb_poll(&mut buf);
        if n > 0 {
            controller.feed(&buf[..n], |frame| usb_write(&timer, frame));
            let _ = if controller.stepper().is_homed() { led.set_high() } else { led.set_low() };
        }
    }
}
