//! Cameras behind one trait: settings in GenICam SFNC terms, hardware-triggered streaming,
//! frames carrying the device's own frame ID and timestamp.
//!
//! ```text
//!  CameraSettings ──configure──► Camera ──start──► (armed: waits for Line0 edges)
//!   exposure, gain, Mono8/12/16,         │
//!   ROI, TriggerSelector=FrameStart,     ▼ one frame per trigger edge
//!   TriggerMode=On, TriggerSource=Line0, next_frame(timeout) → Frame { frame_id, timestamp_ns,
//!   TriggerActivation=RisingEdge                                     arrival_ns, pixels }
//! ```
//!
//! Backends: [`folder::FolderCamera`] (replays a capture folder), the simulated camera of
//! `fringe-sim` (driven by the emulated projector's TRIG_OUT_1). Nothing here enumerates
//! USB; see [`crate::devices`].

pub mod folder;

use std::path::PathBuf;

/// Pixel formats (GenICam PFNC names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum PixelFormat {
    /// 8 bits per pixel, one byte.
    Mono8,
    /// 12 significant bits stored in 16 (little endian, low-aligned).
    Mono12,
    /// 16 bits per pixel.
    Mono16,
}

impl PixelFormat {
    /// Significant bits per pixel.
    pub const fn bits(self) -> u8 {
        match self {
            PixelFormat::Mono8 => 8,
            PixelFormat::Mono12 => 12,
            PixelFormat::Mono16 => 16,
        }
    }

    /// Bytes per stored pixel.
    pub const fn bytes(self) -> usize {
        match self {
            PixelFormat::Mono8 => 1,
            _ => 2,
        }
    }

    /// The PFNC name (`Mono8`, …).
    pub const fn name(self) -> &'static str {
        match self {
            PixelFormat::Mono8 => "Mono8",
            PixelFormat::Mono12 => "Mono12",
            PixelFormat::Mono16 => "Mono16",
        }
    }
}

impl std::str::FromStr for PixelFormat {
    type Err = CameraError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "mono8" => Ok(PixelFormat::Mono8),
            "mono12" => Ok(PixelFormat::Mono12),
            "mono16" => Ok(PixelFormat::Mono16),
            _ => Err(CameraError::Invalid {
                setting: "PixelFormat",
                value: s.to_owned(),
                limit: "Mono8, Mono12 or Mono16".into(),
            }),
        }
    }
}

/// A region of interest on the sensor (GenICam `OffsetX`, `OffsetY`, `Width`, `Height`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Roi {
    /// First column.
    pub x: u32,
    /// First row.
    pub y: u32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

/// `TriggerSource`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum TriggerSource {
    /// Opto-isolated input line 0 (wired to the projector's TRIG_OUT_1).
    Line0,
    /// Input line 1.
    Line1,
    /// Host-issued software trigger (no hardware sync).
    Software,
}

/// `TriggerActivation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum TriggerActivation {
    /// Rising edge.
    RisingEdge,
    /// Falling edge.
    FallingEdge,
}

/// Frame-start trigger settings (`TriggerSelector=FrameStart`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TriggerSettings {
    /// `TriggerMode=On` (true) or free running.
    pub enabled: bool,
    /// `TriggerSource`.
    pub source: TriggerSource,
    /// `TriggerActivation`.
    pub activation: TriggerActivation,
    /// `TriggerDelay`, µs (added by the camera between edge and exposure start).
    pub delay_us: f64,
}

impl Default for TriggerSettings {
    /// Hardware trigger on Line0's rising edge, no delay.
    fn default() -> Self {
        Self {
            enabled: true,
            source: TriggerSource::Line0,
            activation: TriggerActivation::RisingEdge,
            delay_us: 0.0,
        }
    }
}

impl TriggerSettings {
    /// The SFNC feature writes these settings stand for, in the order a GenICam camera wants
    /// them (`TriggerSelector` first, `TriggerMode` last so the camera arms fully configured).
    pub fn sfnc_features(&self) -> [(&'static str, String); 5] {
        let source = match self.source {
            TriggerSource::Line0 => "Line0",
            TriggerSource::Line1 => "Line1",
            TriggerSource::Software => "Software",
        };
        let activation = match self.activation {
            TriggerActivation::RisingEdge => "RisingEdge",
            TriggerActivation::FallingEdge => "FallingEdge",
        };
        [
            ("TriggerSelector", "FrameStart".into()),
            ("TriggerSource", source.into()),
            ("TriggerActivation", activation.into()),
            ("TriggerDelay", format!("{}", self.delay_us)),
            ("TriggerMode", if self.enabled { "On" } else { "Off" }.into()),
        ]
    }
}

/// Everything a capture sets on the camera.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraSettings {
    /// `ExposureTime`, µs.
    pub exposure_us: f64,
    /// `Gain`, dB.
    pub gain_db: f64,
    /// `PixelFormat`.
    pub pixel_format: PixelFormat,
    /// Region of interest (`None`: the full sensor).
    pub roi: Option<Roi>,
    /// Frame-start trigger.
    pub trigger: TriggerSettings,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            exposure_us: 10_000.0,
            gain_db: 0.0,
            pixel_format: PixelFormat::Mono8,
            roi: None,
            trigger: TriggerSettings::default(),
        }
    }
}

/// What a camera says about itself, and the limits settings are checked against.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraInfo {
    /// `DeviceVendorName`.
    pub vendor: String,
    /// `DeviceModelName`.
    pub model: String,
    /// `DeviceSerialNumber`.
    pub serial: String,
    /// `DeviceFirmwareVersion`.
    pub firmware: String,
    /// Sensor columns.
    pub width: u32,
    /// Sensor rows.
    pub height: u32,
    /// Exposure range, µs.
    pub exposure_range_us: (f64, f64),
    /// Gain range, dB.
    pub gain_range_db: (f64, f64),
    /// Pixel formats offered.
    pub pixel_formats: Vec<PixelFormat>,
    /// Time after an exposure before the next trigger is accepted, µs (1 / max frame rate
    /// minus the exposure for a sensor that does not overlap exposure and readout).
    pub readout_us: u32,
    /// Delay from trigger edge to exposure start, ns (hardware latency, before `TriggerDelay`).
    pub trigger_latency_ns: u32,
}

impl CameraInfo {
    /// Checks `s` against the limits; the error names the setting and the limit.
    pub fn check(&self, s: &CameraSettings) -> Result<(), CameraError> {
        let (lo, hi) = self.exposure_range_us;
        if !(s.exposure_us >= lo && s.exposure_us <= hi) {
            return Err(CameraError::invalid(
                "ExposureTime",
                s.exposure_us,
                format!("{lo}…{hi} µs"),
            ));
        }
        let (lo, hi) = self.gain_range_db;
        if !(s.gain_db >= lo && s.gain_db <= hi) {
            return Err(CameraError::invalid("Gain", s.gain_db, format!("{lo}…{hi} dB")));
        }
        if !self.pixel_formats.contains(&s.pixel_format) {
            let offered: Vec<_> = self.pixel_formats.iter().map(|p| p.name()).collect();
            return Err(CameraError::invalid(
                "PixelFormat",
                s.pixel_format.name(),
                offered.join(", "),
            ));
        }
        if let Some(r) = s.roi {
            let fits = r.width > 0
                && r.height > 0
                && u64::from(r.x) + u64::from(r.width) <= u64::from(self.width)
                && u64::from(r.y) + u64::from(r.height) <= u64::from(self.height);
            if !fits {
                return Err(CameraError::invalid(
                    "ROI",
                    format!("{}x{}+{}+{}", r.width, r.height, r.x, r.y),
                    format!("inside the {}x{} sensor", self.width, self.height),
                ));
            }
        }
        if !(s.trigger.delay_us >= 0.0 && s.trigger.delay_us <= 1_000_000.0) {
            return Err(CameraError::invalid("TriggerDelay", s.trigger.delay_us, "0…1000000 µs"));
        }
        Ok(())
    }

    /// Image size with settings `s`.
    pub fn frame_size(&self, s: &CameraSettings) -> (u32, u32) {
        s.roi.map_or((self.width, self.height), |r| (r.width, r.height))
    }
}

/// One image as the camera delivered it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The device's frame (block) ID: consecutive while streaming without loss.
    pub frame_id: u64,
    /// Device timestamp of exposure start, ns (the device's clock).
    pub timestamp_ns: u64,
    /// Host time the frame arrived, ns on [`Camera::host_time_ns`]'s clock.
    pub arrival_ns: u64,
    /// Exposure the frame was taken with, µs.
    pub exposure_us: f64,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Pixel format of `data`.
    pub format: PixelFormat,
    /// Row-major pixels: one byte each for Mono8, two (little endian) otherwise.
    pub data: Vec<u8>,
}

/// A camera: configure, start streaming, receive frames, stop.
pub trait Camera {
    /// Identity and limits.
    fn info(&self) -> &CameraInfo;
    /// Applies `settings` (checked against [`Camera::info`] first; nothing is written when
    /// they are invalid). Only while stopped.
    fn configure(&mut self, settings: &CameraSettings) -> Result<(), CameraError>;
    /// Starts streaming: with a hardware trigger, the camera now waits for edges.
    fn start(&mut self) -> Result<(), CameraError>;
    /// Stops streaming and drops frames not yet received.
    fn stop(&mut self) -> Result<(), CameraError>;
    /// The next frame, or [`CameraError::Timeout`] when none arrives within `timeout_ms`.
    fn next_frame(&mut self, timeout_ms: u32) -> Result<Frame, CameraError>;
    /// Now, on the clock of [`Frame::arrival_ns`] (host monotonic time, or the simulated clock).
    fn host_time_ns(&self) -> u64;
}

impl<C: Camera + ?Sized> Camera for Box<C> {
    fn info(&self) -> &CameraInfo {
        (**self).info()
    }
    fn configure(&mut self, settings: &CameraSettings) -> Result<(), CameraError> {
        (**self).configure(settings)
    }
    fn start(&mut self) -> Result<(), CameraError> {
        (**self).start()
    }
    fn stop(&mut self) -> Result<(), CameraError> {
        (**self).stop()
    }
    fn next_frame(&mut self, timeout_ms: u32) -> Result<Frame, CameraError> {
        (**self).next_frame(timeout_ms)
    }
    fn host_time_ns(&self) -> u64 {
        (**self).host_time_ns()
    }
}

/// What can go wrong with a camera.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// USB could not be initialised (no libusb, no permissions, a container without USB).
    #[error("USB unavailable: {0}")]
    UsbUnavailable(String),
    /// No camera matches.
    #[error("no camera matches {0}")]
    NotFound(String),
    /// A setting is out of the camera's range.
    #[error("camera setting {setting} = {value} is out of range: {limit}")]
    Invalid {
        /// The SFNC feature name.
        setting: &'static str,
        /// The value asked for.
        value: String,
        /// The allowed range or set.
        limit: String,
    },
    /// Nothing arrived in time.
    #[error("no frame within {timeout_ms} ms")]
    Timeout {
        /// The timeout.
        timeout_ms: u32,
    },
    /// The operation needs the camera to be streaming (or stopped).
    #[error("camera is {0}")]
    State(&'static str),
    /// The device or its driver reported a failure.
    #[error("camera: {0}")]
    Device(String),
    /// A file (folder camera) could not be read.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl CameraError {
    /// An [`CameraError::Invalid`] from displayable parts.
    pub fn invalid(
        setting: &'static str,
        value: impl std::fmt::Display,
        limit: impl Into<String>,
    ) -> Self {
        CameraError::Invalid { setting, value: value.to_string(), limit: limit.into() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> CameraInfo {
        CameraInfo {
            vendor: "v".into(),
            model: "m".into(),
            serial: "s".into(),
            firmware: "f".into(),
            width: 2448,
            height: 2048,
            exposure_range_us: (20.0, 1_000_000.0),
            gain_range_db: (0.0, 24.0),
            pixel_formats: vec![PixelFormat::Mono8, PixelFormat::Mono12],
            readout_us: 10_000,
            trigger_latency_ns: 0,
        }
    }

    #[test]
    fn settings_outside_the_limits_name_the_feature() {
        let i = info();
        assert!(i.check(&CameraSettings::default()).is_ok());
        let bad = CameraSettings { exposure_us: 5.0, ..Default::default() };
        let e = i.check(&bad).unwrap_err().to_string();
        assert!(e.contains("ExposureTime") && e.contains("20…1000000"), "{e}");
        let bad = CameraSettings { pixel_format: PixelFormat::Mono16, ..Default::default() };
        assert!(i.check(&bad).unwrap_err().to_string().contains("Mono8, Mono12"));
        let roi = Roi { x: 2000, y: 0, width: 449, height: 10 };
        let bad = CameraSettings { roi: Some(roi), ..Default::default() };
        assert!(i.check(&bad).unwrap_err().to_string().contains("2448x2048"));
    }

    #[test]
    fn trigger_features_follow_sfnc() {
        let f = TriggerSettings::default().sfnc_features();
        assert_eq!(f[0], ("TriggerSelector", "FrameStart".to_string()));
        assert_eq!(f[1], ("TriggerSource", "Line0".to_string()));
        assert_eq!(f[2], ("TriggerActivation", "RisingEdge".to_string()));
        assert_eq!(f[4], ("TriggerMode", "On".to_string()));
    }
}
