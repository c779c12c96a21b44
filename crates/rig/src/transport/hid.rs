//! The real LightCrafter 4500 over USB HID (hidapi, pure-Rust `linux-native-basic-udev`
//! backend on Linux: no system library needed).
//!
//! Opens VID 0x0451 / PID 0x6401, HID interface 0. Writes are 65 bytes (report ID 0 + the 64
//! report bytes), reads 64 bytes with a timeout.

use std::time::{Duration, Instant};

use fringe_protocol::{REPORT_LEN, Transport};
use hidapi::{HidApi, HidDevice};

use crate::error::TransportError;

/// USB vendor ID of the LightCrafter 4500 (Texas Instruments).
pub const VENDOR_ID: u16 = 0x0451;
/// USB product ID (application and bootloader alike).
pub const PRODUCT_ID: u16 = 0x6401;
/// The HID interface carrying the control protocol.
pub const INTERFACE: i32 = 0;

/// A hidapi connection to the projector.
pub struct HidTransport {
    api: HidApi,
    device: Option<HidDevice>,
    /// How long `reconnect()` keeps looking for the re-enumerated device.
    pub reconnect_timeout: Duration,
}

impl std::fmt::Debug for HidTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HidTransport").field("open", &self.device.is_some()).finish()
    }
}

fn hid_err(e: hidapi::HidError) -> TransportError {
    TransportError::Hid(e.to_string())
}

impl HidTransport {
    /// Opens the first 0451:6401 device on interface 0.
    pub fn open() -> Result<Self, TransportError> {
        let api = HidApi::new().map_err(hid_err)?;
        let mut t = HidTransport { api, device: None, reconnect_timeout: Duration::from_secs(20) };
        t.device = Some(t.find_and_open()?);
        Ok(t)
    }

    fn find_and_open(&mut self) -> Result<HidDevice, TransportError> {
        self.api.refresh_devices().map_err(hid_err)?;
        let info = self
            .api
            .device_list()
            .find(|d| {
                d.vendor_id() == VENDOR_ID
                    && d.product_id() == PRODUCT_ID
                    && (d.interface_number() == INTERFACE || d.interface_number() == -1)
            })
            .ok_or_else(|| {
                TransportError::Disconnected(format!(
                    "no LightCrafter 4500 (USB {VENDOR_ID:04x}:{PRODUCT_ID:04x}, interface \
                     {INTERFACE}) found; check the cable and /dev/hidraw* permissions"
                ))
            })?;
        let path = info.path().to_owned();
        self.api.open_path(&path).map_err(hid_err)
    }

    fn dev(&self) -> Result<&HidDevice, TransportError> {
        self.device.as_ref().ok_or_else(|| TransportError::Disconnected("device closed".into()))
    }
}

impl Transport for HidTransport {
    type Error = TransportError;

    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        let mut buf = [0u8; REPORT_LEN + 1];
        buf[1..].copy_from_slice(report);
        let n = self.dev()?.write(&buf).map_err(hid_err)?;
        if n < REPORT_LEN {
            return Err(TransportError::Hid(format!("short write: {n} of 65 bytes")));
        }
        Ok(())
    }

    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        let timeout = timeout_ms.min(i32::MAX as u32) as i32;
        let n = self.dev()?.read_timeout(report, timeout).map_err(hid_err)?;
        if n > 0 && n < REPORT_LEN {
            report[n..].fill(0);
        }
        Ok(n > 0)
    }

    fn reconnect(&mut self) -> Result<(), Self::Error> {
        self.device = None;
        let start = Instant::now();
        loop {
            match self.find_and_open() {
                Ok(d) => {
                    self.device = Some(d);
                    return Ok(());
                }
                Err(e) if start.elapsed() >= self.reconnect_timeout => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(250)),
            }
        }
    }

    fn delay_ms(&mut self, ms: u32) {
        std::thread::sleep(Duration::from_millis(ms as u64));
    }
}
