//! NumPy `.npy` version 1.0 files (little-endian, C order), written and read by hand: the format
//! is a 10-byte preamble plus a Python-dict header, and writing it ourselves keeps the files exactly
//! what `numpy.load` expects without pulling in a crate for 60 lines.

use std::path::Path;

/// Element types we store.
pub trait NpyElement: Copy {
    /// The NumPy dtype descriptor, e.g. `<f4`.
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `self`.
    fn put(self, out: &mut Vec<u8>);
    /// Reads one value from 8 or fewer little-endian bytes.
    fn get(bytes: &[u8]) -> Self;
    /// Size in bytes.
    const SIZE: usize;
}

macro_rules! element {
    ($t:ty, $descr:literal) => {
        impl NpyElement for $t {
            const DESCR: &'static str = $descr;
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(bytes: &[u8]) -> Self {
                let mut b = [0u8; std::mem::size_of::<$t>()];
                b.copy_from_slice(&bytes[..std::mem::size_of::<$t>()]);
                <$t>::from_le_bytes(b)
            }
        }
    };
}
element!(f32, "<f4");
element!(f64, "<f8");
element!(u8, "|u1");
element!(u16, "<u2");
element!(i32, "<i4");
element!(u32, "<u4");

/// Encodes `data` with the given `shape` (C order) as `.npy` bytes.
///
/// # Panics
/// If the product of `shape` is not `data.len()`.
pub fn encode<T: NpyElement>(shape: &[usize], data: &[T]) -> Vec<u8> {
    let mut out = Vec::with_capacity(128 + data.len() * T::SIZE);
    write_to(&mut out, shape, data).expect("writing to a Vec cannot fail");
    out
}

/// The preamble and header of an `.npy` file of `T` with `shape`: `\x93NUMPY`, version 1.0,
/// the header length, and the Python-dict header padded to a multiple of 64 bytes.
fn preamble<T: NpyElement>(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text =
        if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header =
        format!("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", T::DESCR, shape_text);
    // Preamble (10 bytes) + header + '\n' must be a multiple of 64.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out
}

/// Values converted per `write_all` call by [`write_to`]: 16 KiB of `f32`.
const CHUNK: usize = 4096;

/// Streams `data` with the given `shape` as `.npy` to `out` (the bytes of [`encode`]), converting
/// a chunk of values at a time, so no copy of the whole array is made. Give it a buffered writer.
///
/// # Panics
/// If the product of `shape` is not `data.len()`.
pub fn write_to<T: NpyElement, W: std::io::Write + ?Sized>(
    out: &mut W,
    shape: &[usize],
    data: &[T],
) -> std::io::Result<()> {
    assert_eq!(shape.iter().product::<usize>(), data.len(), "npy shape does not match data");
    out.write_all(&preamble::<T>(shape))?;
    let mut bytes = Vec::with_capacity(CHUNK * T::SIZE);
    for chunk in data.chunks(CHUNK) {
        bytes.clear();
        for &v in chunk {
            v.put(&mut bytes);
        }
        out.write_all(&bytes)?;
    }
    Ok(())
}

/// Writes `data` (shape `shape`) to `path` atomically.
pub fn write<T: NpyElement>(path: &Path, shape: &[usize], data: &[T]) -> std::io::Result<()> {
    super::atomic_write(path, &encode(shape, data))
}

/// What can be wrong with an `.npy` file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NpyError {
    /// Reading failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The file is refused (not a regular file, larger than [`MAX_NPY_BYTES`]) or unreadable.
    #[error(transparent)]
    Input(#[from] super::safe_read::InputError),
    /// Not a version 1/2 `.npy` file.
    #[error("not a supported .npy file: {0}")]
    Format(String),
    /// A `.npy` file of another element type.
    #[error("not a supported .npy file: dtype is not {expected} (header {header})")]
    Dtype {
        /// The dtype asked for (`<f4`, ...).
        expected: &'static str,
        /// The file's header.
        header: String,
    },
}

/// Decodes `.npy` bytes of element type `T`; returns `(shape, data)`.
pub fn decode<T: NpyElement>(bytes: &[u8]) -> Result<(Vec<usize>, Vec<T>), NpyError> {
    let bad = |m: &str| NpyError::Format(m.to_owned());
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("missing \\x93NUMPY magic"));
    }
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => {
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(NpyError::Format(format!("unsupported version {v}"))),
    };
    let header = bytes
        .get(start..start + hlen)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("truncated or non-UTF-8 header"))?;
    if !header.contains(&format!("'descr': '{}'", T::DESCR)) {
        return Err(NpyError::Dtype { expected: T::DESCR, header: header.to_owned() });
    }
    if header.contains("'fortran_order': True") {
        return Err(bad("Fortran order is not supported"));
    }
    let shape_text = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad("no shape in header"))?;
    let shape: Vec<usize> = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad("bad shape")))
        .collect::<Result<_, _>>()?;
    // Checked: a header may claim any shape.
    let n = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    let need = n.and_then(|n| n.checked_mul(T::SIZE));
    let (Some(n), Some(need)) = (n, need) else {
        return Err(NpyError::Format(format!("shape {shape:?} is larger than any array")));
    };
    let body = &bytes[start + hlen..];
    if body.len() < need {
        return Err(NpyError::Format(format!(
            "data truncated: {} bytes for {n} elements",
            body.len()
        )));
    }
    let data = body.chunks_exact(T::SIZE).take(n).map(T::get).collect();
    Ok((shape, data))
}

/// Largest `.npy` file read, bytes: a map of the largest frame
/// ([`MAX_FRAME_PIXELS`](super::image_header::MAX_FRAME_PIXELS)) in `f64`, and its header.
pub const MAX_NPY_BYTES: u64 = super::image_header::MAX_FRAME_PIXELS * 8 + (1 << 20);

/// Reads an `.npy` file of element type `T`: a regular file of at most [`MAX_NPY_BYTES`].
pub fn read<T: NpyElement>(path: &Path) -> Result<(Vec<usize>, Vec<T>), NpyError> {
    decode(&super::safe_read::read_bytes(path, MAX_NPY_BYTES)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_or_overflowing_shapes_are_errors() {
        let mut bytes = encode(&[2usize, 3], &[0f32; 6]);
        let header = String::from_utf8_lossy(&bytes[10..]).into_owned();
        let big = header.replace("(2, 3)", "(18446744073709551615, 3)");
        bytes.truncate(10);
        bytes[8..10].copy_from_slice(&(big.len() as u16).to_le_bytes());
        bytes.extend_from_slice(big.as_bytes());
        let e = decode::<f32>(&bytes).unwrap_err().to_string();
        assert!(e.contains("larger than any array"), "{e}");
        let e = read::<f32>(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }

    #[test]
    fn header_is_64_aligned_and_round_trips() {
        let data: Vec<f32> = (0..6).map(|i| i as f32 * 0.5).collect();
        let bytes = encode(&[2, 3], &data);
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let text = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
        assert!(text.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(text.ends_with('\n'));
        let (shape, back) = decode::<f32>(&bytes).unwrap();
        assert_eq!(shape, vec![2, 3]);
        assert_eq!(back, data);
        assert!(decode::<f64>(&bytes).is_err());
    }

    #[test]
    fn one_dimensional_shape_has_trailing_comma() {
        let bytes = encode(&[3], &[1u8, 2, 3]);
        let text = String::from_utf8_lossy(&bytes[10..]).into_owned();
        assert!(text.contains("'shape': (3,)"));
    }
}
