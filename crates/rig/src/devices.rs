//! The `[devices]` section of `rig.toml` (which projector and camera a capture uses, with the
//! camera's settings) and the listing behind `fringe devices`.
//!
//! ```toml
//! [devices]
//! projector = "hid"              # the DLPC350 over USB HID (0451:6401), or "emulator"
//!
//! [devices.camera]
//! backend = "u3v"                # USB3 Vision; "v4l" (UVC, software sync), "sim", "folder"
//! serial = "FCW21010123"         # or index = 0
//! exposure_us = 4300.0
//! gain_db = 0.0
//! pixel_format = "Mono8"         # Mono8, Mono12, Mono16
//! trigger_source = "Line0"
//! ```
//!
//! The calibration tables of `rig.toml` stay where they are; readers of the calibration ignore
//! `[devices]`.

use std::path::Path;

use serde::Deserialize;

use crate::camera::{CameraSettings, PixelFormat, TriggerSettings, TriggerSource};

/// USB vendor:product of the DLPC350 (LightCrafter 4500).
pub const DLPC350_USB_ID: (u16, u16) = (0x0451, 0x6401);

/// USB vendor IDs of common USB3 Vision camera makers (for udev rules and listings).
pub const U3V_VENDORS: [(u16, &str); 8] = [
    (0x2ba2, "Daheng Imaging"),
    (0x1e10, "Teledyne FLIR (Point Grey)"),
    (0x2676, "Basler"),
    (0x1ab2, "Allied Vision"),
    (0x199e, "The Imaging Source"),
    (0x20f7, "XIMEA"),
    (0x3452, "Hikrobot"),
    (0x0547, "IDS / Cypress FX3"),
];

/// Which projector a rig uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ProjectorBackend {
    /// The DLPC350 over USB HID.
    #[default]
    Hid,
    /// The DLPC350 emulator (virtual rig).
    Emulator,
}

impl ProjectorBackend {
    /// The config name.
    pub const fn name(self) -> &'static str {
        match self {
            ProjectorBackend::Hid => "hid",
            ProjectorBackend::Emulator => "emulator",
        }
    }
}

/// Which camera backend a rig uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CameraBackend {
    /// USB3 Vision (GenICam), hardware triggered on Line0.
    #[default]
    U3v,
    /// V4L2 (UVC webcams), software synchronised.
    V4l,
    /// The simulated camera of the virtual rig.
    Sim,
    /// Replay of a capture folder.
    Folder,
}

impl CameraBackend {
    /// The config name.
    pub const fn name(self) -> &'static str {
        match self {
            CameraBackend::U3v => "u3v",
            CameraBackend::V4l => "v4l",
            CameraBackend::Sim => "sim",
            CameraBackend::Folder => "folder",
        }
    }
}

/// `[devices.camera]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Backend.
    #[serde(default)]
    pub backend: CameraBackend,
    /// Open by serial number.
    pub serial: Option<String>,
    /// Open by enumeration index (when no serial is given).
    pub index: Option<usize>,
    /// `ExposureTime`, µs (the planner chooses it when absent).
    pub exposure_us: Option<f64>,
    /// `Gain`, dB.
    #[serde(default)]
    pub gain_db: f64,
    /// `PixelFormat`.
    pub pixel_format: Option<String>,
    /// `TriggerSource` (`Line0`, `Line1`).
    pub trigger_source: Option<String>,
    /// `TriggerDelay`, µs.
    #[serde(default)]
    pub trigger_delay_us: f64,
    /// V4L2 device path (`/dev/video0`) or replay folder.
    pub path: Option<String>,
}

/// `[devices]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DevicesConfig {
    /// The projector.
    #[serde(default)]
    pub projector: ProjectorBackend,
    /// The camera.
    #[serde(default)]
    pub camera: CameraConfig,
    /// The turntable controller's serial port.
    pub turntable: Option<String>,
}

/// Why `[devices]` cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DevicesError {
    /// The file is refused (not a regular file, too large) or unreadable.
    #[error(transparent)]
    Input(#[from] fringe_recon::io::safe_read::InputError),
    /// Malformed or missing section, or a bad value.
    #[error("{path}: [devices]: {message}")]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl DevicesConfig {
    /// Reads the `[devices]` section of `rig.toml` at `path`.
    pub fn load(path: &Path) -> Result<Self, DevicesError> {
        Self::parse(&fringe_recon::io::safe_read::read_text(path)?, path)
    }

    /// Parses the `[devices]` section of a `rig.toml` text (`path` names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self, DevicesError> {
        let invalid = |message: String| DevicesError::Invalid { path: path.to_owned(), message };
        let mut table: toml::Table =
            text.parse().map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        let devices = table
            .remove("devices")
            .ok_or_else(|| invalid("missing; `fringe devices` prints the lines to add".into()))?;
        let cfg: DevicesConfig =
            devices.try_into().map_err(|e: toml::de::Error| invalid(e.to_string()))?;
        cfg.camera_settings().map_err(|e| invalid(e.to_string()))?;
        Ok(cfg)
    }

    /// The camera settings the section asks for (the planner fills in the exposure).
    pub fn camera_settings(&self) -> Result<CameraSettings, crate::camera::CameraError> {
        let c = &self.camera;
        let pixel_format = match &c.pixel_format {
            Some(p) => p.parse()?,
            None => PixelFormat::Mono8,
        };
        let source = match c.trigger_source.as_deref() {
            None | Some("Line0") => TriggerSource::Line0,
            Some("Line1") => TriggerSource::Line1,
            Some(other) => {
                return Err(crate::camera::CameraError::invalid(
                    "TriggerSource",
                    other,
                    "Line0 or Line1",
                ));
            }
        };
        Ok(CameraSettings {
            exposure_us: c.exposure_us.unwrap_or(CameraSettings::default().exposure_us),
            gain_db: c.gain_db,
            pixel_format,
            roi: None,
            trigger: TriggerSettings {
                source,
                delay_us: c.trigger_delay_us,
                ..TriggerSettings::default()
            },
        })
    }
}

/// One device found by [`list`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Found {
    /// `projector`, `camera` or `serial`.
    pub kind: &'static str,
    /// Human description (vendor, model, serial, firmware as far as readable).
    pub description: String,
    /// The `[devices]` lines selecting it.
    pub config: String,
}

/// Lists DLPC350 projectors over hidapi (empty without the `hidapi` feature). USB errors come
/// back as text, never as a panic.
pub fn list_projectors() -> Result<Vec<Found>, String> {
    #[cfg(feature = "hidapi")]
    {
        let api = hidapi::HidApi::new().map_err(|e| format!("HID unavailable: {e}"))?;
        Ok(api
            .device_list()
            .filter(|d| (d.vendor_id(), d.product_id()) == DLPC350_USB_ID)
            .map(|d| Found {
                kind: "projector",
                description: format!(
                    "DLPC350 (LightCrafter 4500) {:04x}:{:04x} at {} serial {}",
                    d.vendor_id(),
                    d.product_id(),
                    d.path().to_string_lossy(),
                    d.serial_number().unwrap_or("?")
                ),
                config: "[devices]\nprojector = \"hid\"".into(),
            })
            .collect())
    }
    #[cfg(not(feature = "hidapi"))]
    Ok(Vec::new())
}

/// USB3 Vision interface class/subclass (miscellaneous, U3V).
const U3V_CLASS: (u8, u8) = (0xEF, 0x05);

/// Lists USB3 Vision cameras: devices with a U3V interface or from a known U3V vendor, with
/// vendor, model and serial from their string descriptors (when the device can be opened) and
/// the firmware release from `bcdDevice`. libusb is initialised through `rusb::Context::new()`
/// first, so a machine without USB gets "USB unavailable" instead of a panic.
#[cfg(feature = "usb")]
pub fn list_cameras() -> Result<Vec<Found>, String> {
    use rusb::UsbContext;
    let ctx = rusb::Context::new().map_err(|e| format!("USB unavailable: {e}"))?;
    let devices = ctx.devices().map_err(|e| format!("USB unavailable: {e}"))?;
    let mut found = Vec::new();
    for (index, d) in devices.iter().filter(is_u3v).enumerate() {
        let Ok(desc) = d.device_descriptor() else { continue };
        let v = desc.device_version();
        let firmware = format!("{}.{}.{}", v.major(), v.minor(), v.sub_minor());
        let vendor_name = U3V_VENDORS
            .iter()
            .find(|(id, _)| *id == desc.vendor_id())
            .map_or("USB3 Vision", |(_, n)| *n);
        let (model, serial) = match d.open() {
            Ok(h) => (
                h.read_product_string_ascii(&desc).unwrap_or_else(|_| "?".into()),
                h.read_serial_number_string_ascii(&desc).ok(),
            ),
            Err(e) => (format!("(cannot open: {e}; see `fringe setup udev`)"), None),
        };
        let select = match &serial {
            Some(s) => format!("serial = \"{s}\""),
            None => format!("index = {index}"),
        };
        found.push(Found {
            kind: "camera",
            description: format!(
                "{vendor_name} {:04x}:{:04x} {model}, serial {}, firmware {firmware}, bus {} address {}",
                desc.vendor_id(),
                desc.product_id(),
                serial.as_deref().unwrap_or("?"),
                d.bus_number(),
                d.address()
            ),
            config: format!("[devices.camera]\nbackend = \"u3v\"\n{select}"),
        });
    }
    Ok(found)
}

#[cfg(feature = "usb")]
fn is_u3v<T: rusb::UsbContext>(d: &rusb::Device<T>) -> bool {
    let Ok(desc) = d.device_descriptor() else { return false };
    if U3V_VENDORS.iter().any(|(id, _)| *id == desc.vendor_id() && *id != 0x0547) {
        return true;
    }
    let Ok(cfg) = d.config_descriptor(0) else { return false };
    cfg.interfaces()
        .any(|i| i.descriptors().any(|a| (a.class_code(), a.sub_class_code()) == U3V_CLASS))
}

/// Without the `usb` feature no USB camera can be listed.
#[cfg(not(feature = "usb"))]
pub fn list_cameras() -> Result<Vec<Found>, String> {
    Err("USB unavailable: fringe-rig was built without the `usb` feature".into())
}

/// Serial ports that may be the turntable controller (Linux: `/dev/ttyACM*`, `/dev/ttyUSB*`).
pub fn list_serial_ports() -> Vec<Found> {
    let mut ports: Vec<String> = std::fs::read_dir("/dev")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("ttyACM") || n.starts_with("ttyUSB"))
                .collect()
        })
        .unwrap_or_default();
    ports.sort();
    ports
        .into_iter()
        .map(|n| Found {
            kind: "serial",
            description: format!("/dev/{n}"),
            config: format!("turntable = \"/dev/{n}\""),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_section_parses_and_checks_its_values() {
        let text = "[camera]\nwidth = 1\n\n[devices]\nprojector = \"emulator\"\n\n[devices.camera]\nbackend = \"sim\"\npixel_format = \"Mono12\"\n";
        let d = DevicesConfig::parse(text, Path::new("rig.toml")).unwrap();
        assert_eq!(
            (d.projector, d.camera.backend),
            (ProjectorBackend::Emulator, CameraBackend::Sim)
        );
        assert_eq!(d.camera_settings().unwrap().pixel_format, PixelFormat::Mono12);
        let bad = text.replace("Mono12", "Mono10");
        let e = DevicesConfig::parse(&bad, Path::new("rig.toml")).unwrap_err().to_string();
        assert!(e.contains("PixelFormat") && e.contains("Mono8, Mono12 or Mono16"), "{e}");
        let e = DevicesConfig::parse("[camera]\n", Path::new("r.toml")).unwrap_err().to_string();
        assert!(e.contains("[devices]: missing"), "{e}");
    }
}
