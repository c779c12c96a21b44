//! A camera that replays image files (a capture folder's frames, in order) as if they were
//! streamed: frame IDs count from 0, timestamps are spaced by a fixed period, and the stream
//! ends with [`CameraError::Timeout`] after the last file. Useful to run the capture chain on
//! recorded data and to replay real captures.

use std::path::PathBuf;

use super::{Camera, CameraError, CameraInfo, CameraSettings, Frame, PixelFormat};

/// Replays `files` (PNG, TIFF or BMP; 8- or 16-bit grey) as a stream.
#[derive(Debug, Clone)]
pub struct FolderCamera {
    files: Vec<PathBuf>,
    info: CameraInfo,
    period_ns: u64,
    settings: CameraSettings,
    next: Option<usize>,
    clock_ns: u64,
}

fn decode(path: &PathBuf) -> Result<(u32, u32, PixelFormat, Vec<u8>), CameraError> {
    let err = |message: String| CameraError::File { path: path.clone(), message };
    let img = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(e.to_string()))?;
    let (w, h) = (img.width(), img.height());
    Ok(match img {
        image::DynamicImage::ImageLuma8(b) => (w, h, PixelFormat::Mono8, b.into_raw()),
        image::DynamicImage::ImageLuma16(b) => {
            let data = b.into_raw().iter().flat_map(|v| v.to_le_bytes()).collect();
            (w, h, PixelFormat::Mono16, data)
        }
        other => (w, h, PixelFormat::Mono8, other.into_luma8().into_raw()),
    })
}

impl FolderCamera {
    /// A camera replaying `files` at one frame per `period_us`. The first file fixes the
    /// sensor size and pixel format.
    pub fn new(files: Vec<PathBuf>, period_us: u32) -> Result<Self, CameraError> {
        let first =
            files.first().ok_or_else(|| CameraError::NotFound("an empty file list".into()))?;
        let (width, height, format, _) = decode(first)?;
        let info = CameraInfo {
            vendor: "fringe".into(),
            model: "folder replay".into(),
            serial: first.parent().map_or_else(String::new, |p| p.display().to_string()),
            firmware: env!("CARGO_PKG_VERSION").into(),
            width,
            height,
            exposure_range_us: (0.0, f64::MAX),
            gain_range_db: (0.0, 0.0),
            pixel_formats: vec![format],
            readout_us: 0,
            trigger_latency_ns: 0,
        };
        let settings = CameraSettings { pixel_format: format, ..CameraSettings::default() };
        Ok(Self {
            files,
            info,
            period_ns: u64::from(period_us) * 1000,
            settings,
            next: None,
            clock_ns: 0,
        })
    }
}

impl Camera for FolderCamera {
    fn info(&self) -> &CameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &CameraSettings) -> Result<(), CameraError> {
        if self.next.is_some() {
            return Err(CameraError::State("streaming; stop it before configuring"));
        }
        self.info.check(settings)?;
        if settings.roi.is_some() {
            return Err(CameraError::invalid("ROI", "set", "none: a replay has the recorded size"));
        }
        self.settings = settings.clone();
        Ok(())
    }

    fn start(&mut self) -> Result<(), CameraError> {
        self.next = Some(0);
        Ok(())
    }

    fn stop(&mut self) -> Result<(), CameraError> {
        self.next = None;
        Ok(())
    }

    fn next_frame(&mut self, timeout_ms: u32) -> Result<Frame, CameraError> {
        let i = self.next.ok_or(CameraError::State("not streaming"))?;
        let Some(path) = self.files.get(i) else {
            self.clock_ns += u64::from(timeout_ms) * 1_000_000;
            return Err(CameraError::Timeout { timeout_ms });
        };
        let (width, height, format, data) = decode(path)?;
        if (width, height, format)
            != (self.info.width, self.info.height, self.settings.pixel_format)
        {
            return Err(CameraError::File {
                path: path.clone(),
                message: format!(
                    "{width}x{height} {} differs from the first file's {}x{} {}",
                    format.name(),
                    self.info.width,
                    self.info.height,
                    self.settings.pixel_format.name()
                ),
            });
        }
        let timestamp_ns = i as u64 * self.period_ns;
        self.clock_ns = self.clock_ns.max(timestamp_ns + self.period_ns);
        self.next = Some(i + 1);
        Ok(Frame {
            frame_id: i as u64,
            timestamp_ns,
            arrival_ns: self.clock_ns,
            exposure_us: self.settings.exposure_us,
            width,
            height,
            format,
            data,
        })
    }

    fn host_time_ns(&self) -> u64 {
        self.clock_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replays_files_in_order_then_times_out() {
        let dir = tempfile::tempdir().unwrap();
        let mut files = Vec::new();
        for k in 0..3u8 {
            let p = dir.path().join(format!("f{k}.png"));
            image::GrayImage::from_pixel(4, 2, image::Luma([10 * k])).save(&p).unwrap();
            files.push(p);
        }
        let p16 = dir.path().join("deep.png");
        image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(4, 2, image::Luma([4095u16]))
            .save(&p16)
            .unwrap();
        let mut cam = FolderCamera::new(files, 20_000).unwrap();
        assert!(matches!(cam.next_frame(5), Err(CameraError::State(_))));
        cam.start().unwrap();
        for k in 0..3u8 {
            let f = cam.next_frame(5).unwrap();
            assert_eq!((f.frame_id, f.timestamp_ns), (u64::from(k), u64::from(k) * 20_000_000));
            assert_eq!(f.data, vec![10 * k; 8]);
        }
        assert!(matches!(cam.next_frame(5), Err(CameraError::Timeout { timeout_ms: 5 })));
        let mut deep = FolderCamera::new(vec![p16], 1000).unwrap();
        deep.start().unwrap();
        let f = deep.next_frame(1).unwrap();
        assert_eq!((f.format, &f.data[..2]), (PixelFormat::Mono16, &[0xFF, 0x0F][..]));
    }
}
