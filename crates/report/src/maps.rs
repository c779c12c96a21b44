//! Reading the maps a report shows: `.npy` intermediates (any numeric dtype, converted to
//! `f32`), 8/16-bit PNG/BMP images (mask, captured frames), and the log-magnitude spectrum of a
//! frame when the reconstruction did not provide one.

use std::path::Path;
use std::sync::Arc;

use fringe_recon::io::npy;
use fringe_recon::io::safe_read::read_bytes;
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

/// A row-major `height × width` map of `f32` values (NaN = invalid).
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Values.
    pub data: Vec<f32>,
}

impl Map {
    /// Fraction of finite values.
    pub fn valid_fraction(&self) -> f64 {
        let n = self.data.iter().filter(|v| v.is_finite()).count();
        n as f64 / self.data.len().max(1) as f64
    }

    /// `(min, max)` of the finite values.
    pub fn min_max(&self) -> Option<(f32, f32)> {
        let mut it = self.data.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}

/// Why a map file cannot be shown.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// The file could not be read.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Not a `.npy` file this reader knows.
    #[error(transparent)]
    Npy(#[from] npy::NpyError),
    /// A `.npy` file of another element type.
    #[error("unsupported dtype (need f4, f8, u1, u2, i4 or u4)")]
    Dtype,
    /// Not a 2-D array.
    #[error("expected a 2-D H×W array, got shape {shape:?}")]
    Shape {
        /// The array's shape.
        shape: Vec<usize>,
    },
    /// The image could not be decoded.
    #[error(transparent)]
    Image(#[from] image::ImageError),
    /// The file is refused (outside the folder, not a regular file, larger than a map of the
    /// manifest's size can be) or unreadable.
    #[error(transparent)]
    Refused(#[from] fringe_recon::io::safe_read::InputError),
}

fn from_shape(shape: &[usize], data: Vec<f32>) -> Result<Map, MapError> {
    match *shape {
        [h, w] if h > 0 && w > 0 => Ok(Map { width: w, height: h, data }),
        _ => Err(MapError::Shape { shape: shape.to_vec() }),
    }
}

/// A decoded array: shape and values.
type Decoded = (Vec<usize>, Vec<f32>);

/// Decodes a 2-D `.npy` map of dtype f4, f8, u1, u2, i4 or u4 into `f32`.
pub fn decode_npy(bytes: &[u8]) -> Result<Map, MapError> {
    fn conv<T: npy::NpyElement>(
        bytes: &[u8],
        f: impl Fn(T) -> f32,
    ) -> Option<Result<Decoded, MapError>> {
        match npy::decode::<T>(bytes) {
            Ok((shape, data)) => Some(Ok((shape, data.into_iter().map(f).collect()))),
            Err(npy::NpyError::Dtype { .. }) => None,
            Err(e) => Some(Err(e.into())),
        }
    }
    let r = conv::<f32>(bytes, |v| v)
        .or_else(|| conv::<f64>(bytes, |v| v as f32))
        .or_else(|| conv::<u8>(bytes, f32::from))
        .or_else(|| conv::<u16>(bytes, f32::from))
        .or_else(|| conv::<i32>(bytes, |v| v as f32))
        .or_else(|| conv::<u32>(bytes, |v| v as f32))
        .unwrap_or(Err(MapError::Dtype))?;
    from_shape(&r.0, r.1)
}

/// A grey image and the full scale of its samples (255 or 65535).
#[derive(Debug, Clone, PartialEq)]
pub struct GreyImage {
    /// The samples as a map.
    pub map: Map,
    /// 255 for 8-bit images, 65535 for 16-bit.
    pub full_scale: f32,
}

/// Decodes a PNG/BMP image to grey (Rec. 709 luma for colour), keeping 16-bit precision; the
/// decoder may allocate at most `max_alloc` bytes (a small file can claim a huge image).
pub fn decode_image(bytes: &[u8], max_alloc: u64) -> Result<GreyImage, MapError> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format()?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(max_alloc);
    reader.limits(limits);
    let img = reader.decode()?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let sixteen = matches!(
        img.color(),
        image::ColorType::L16
            | image::ColorType::La16
            | image::ColorType::Rgb16
            | image::ColorType::Rgba16
    );
    let (data, full_scale) = if sixteen {
        (img.to_luma16().into_raw().into_iter().map(f32::from).collect(), 65535.0)
    } else {
        (img.to_luma8().into_raw().into_iter().map(f32::from).collect(), 255.0)
    };
    Ok(GreyImage { map: Map { width: w, height: h, data }, full_scale })
}

/// Reads a map from an `.npy` or image file of at most `limit` bytes (a regular file: a FIFO,
/// a device or a larger file is refused before anything is read), decoded within the same
/// budget.
pub fn read_map(path: &Path, limit: u64) -> Result<Map, MapError> {
    let bytes = read_bytes(path, limit)?;
    let is_npy = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    if is_npy { decode_npy(&bytes) } else { decode_image(&bytes, limit).map(|g| g.map) }
}

/// Tukey window of `n` samples with taper fraction `alpha` (cosine ramps over `alpha·n/2`
/// samples at each end, 1 in between).
fn tukey(i: usize, n: usize, alpha: f64) -> f64 {
    let ramp = alpha * n as f64 / 2.0;
    let d = (i as f64 + 0.5).min(n as f64 - i as f64 - 0.5);
    if ramp <= 0.0 || d >= ramp {
        1.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * d / ramp).cos())
    }
}

/// The log-magnitude spectrum `log10(1 + |G(u, v)|)` of a frame, fft-shifted: pixel
/// `(W/2 + u, H/2 + v)` holds frequency `(u, v)` (the convention of the manifest's
/// `ftp.window`). The frame is tapered by a Tukey window (10% cosine ramps at each border) and
/// its weighted mean removed, so the image edges do not smear a bright cross through the
/// spectrum and the zero order is empty; NaN pixels count as the mean.
pub fn log_spectrum(frame: &Map) -> Map {
    let (w, h) = (frame.width, frame.height);
    let wx: Vec<f64> = (0..w).map(|x| tukey(x, w, 0.2)).collect();
    let wy: Vec<f64> = (0..h).map(|y| tukey(y, h, 0.2)).collect();
    let (mut num, mut den) = (0.0, 0.0);
    for (i, &v) in frame.data.iter().enumerate() {
        if v.is_finite() {
            let wt = wx[i % w] * wy[i / w];
            num += wt * f64::from(v);
            den += wt;
        }
    }
    let mean = if den > 0.0 { num / den } else { 0.0 };
    let mut buf: Vec<Complex32> = frame
        .data
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let d = if v.is_finite() { f64::from(v) - mean } else { 0.0 };
            Complex32::new((d * wx[i % w] * wy[i / w]) as f32, 0.0)
        })
        .collect();
    let mut planner = FftPlanner::<f32>::new();
    let row: Arc<dyn Fft<f32>> = planner.plan_fft_forward(w);
    let col: Arc<dyn Fft<f32>> = planner.plan_fft_forward(h);
    // Rows in place (rustfft processes consecutive chunks of its length), then columns on a
    // transposed copy.
    row.process(&mut buf);
    let mut t = vec![Complex32::new(0.0, 0.0); w * h];
    for y in 0..h {
        for x in 0..w {
            t[x * h + y] = buf[y * w + x];
        }
    }
    col.process(&mut t);
    let mut data = vec![0f32; w * h];
    for (yy, out) in data.chunks_mut(w).enumerate() {
        let v = (yy + h - h / 2) % h;
        for (xx, o) in out.iter_mut().enumerate() {
            let u = (xx + w - w / 2) % w;
            *o = (1.0 + t[u * h + v].norm()).log10();
        }
    }
    Map { width: w, height: h, data }
}

/// The strongest peak of a shifted spectrum away from DC (outside a radius of 2% of the size,
/// at least 3 bins), in bins relative to DC; only the half-plane `u > 0` (or `u = 0, v > 0`),
/// so of the conjugate pair the +1 order is returned.
pub fn first_order_peak(spec: &Map) -> Option<[f64; 2]> {
    let (w, h) = (spec.width as i64, spec.height as i64);
    let r = ((w.max(h) as f64 * 0.02).max(3.0)) as i64;
    let mut best: Option<(f32, [f64; 2])> = None;
    for yy in 0..h {
        let v = yy - h / 2;
        for xx in 0..w {
            let u = xx - w / 2;
            if u < 0 || (u == 0 && v <= 0) || u * u + v * v <= r * r {
                continue;
            }
            let m = spec.data[(yy * w + xx) as usize];
            if m.is_finite() && best.is_none_or(|(b, _)| m > b) {
                best = Some((m, [u as f64, v as f64]));
            }
        }
    }
    best.map(|(_, p)| p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_of_any_numeric_dtype_reads_as_f32() {
        let b = npy::encode(&[2, 3], &[1.5f64, 2.0, 3.0, 4.0, 5.0, f64::NAN]);
        let m = decode_npy(&b).unwrap();
        assert_eq!((m.width, m.height), (3, 2));
        assert_eq!(m.data[..5], [1.5, 2.0, 3.0, 4.0, 5.0]);
        assert!(m.data[5].is_nan());
        let b = npy::encode(&[1, 2], &[-3i32, 7]);
        assert_eq!(decode_npy(&b).unwrap().data, [-3.0, 7.0]);
        let b = npy::encode(&[4], &[1f32, 2.0, 3.0, 4.0]);
        assert!(decode_npy(&b).unwrap_err().to_string().contains("2-D"));
        assert!(decode_npy(b"garbage").is_err());
    }

    #[test]
    fn sixteen_bit_png_keeps_its_precision() {
        let img = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 1, vec![1000u16, 65535])
            .unwrap();
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        let g = decode_image(png.get_ref(), 1 << 20).unwrap();
        assert_eq!(g.full_scale, 65535.0);
        assert_eq!(g.map.data, [1000.0, 65535.0]);
    }

    #[test]
    fn spectrum_peaks_at_the_fringe_frequency() {
        // 64×32 frame with 5 fringes across x and 2 along y: the +1 order is at (u, v) = (5, 2).
        let (w, h) = (64usize, 32usize);
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let ph = std::f32::consts::TAU * (5.0 * x / w as f32 + 2.0 * y / h as f32);
                100.0 + 50.0 * ph.cos()
            })
            .collect();
        let s = log_spectrum(&Map { width: w, height: h, data });
        assert_eq!(first_order_peak(&s), Some([5.0, 2.0]));
        // The mean is removed: DC is (numerically) empty.
        assert!(s.data[(h / 2) * w + w / 2] < 0.01);
        // Conjugate lobe at (−5, −2) equally strong.
        let a = s.data[(h / 2 + 2) * w + w / 2 + 5];
        let b = s.data[(h / 2 - 2) * w + w / 2 - 5];
        assert!((a - b).abs() < 1e-3 && a > 4.0, "{a} {b}");
    }
}
