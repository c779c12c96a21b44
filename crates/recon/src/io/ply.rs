//! Binary little-endian PLY point clouds (`x y z` float32 in mm, plus a float32 `quality`),
//! the variant MeshLab, CloudCompare and Open3D all read.

use std::path::Path;

/// One point of a cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlyPoint {
    /// Position, mm.
    pub xyz: [f32; 3],
    /// Per-point quality (e.g. modulation); MeshLab shows it as "quality".
    pub quality: f32,
}

/// Encodes points as a binary little-endian PLY file.
pub fn encode(points: &[PlyPoint], comment: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(256 + points.len() * 16);
    write_to(&mut out, points, comment).expect("writing to a Vec cannot fail");
    out
}

/// Points converted per `write_all` call by [`write_to`] (16 KiB).
const CHUNK: usize = 1024;

/// Streams points as a binary little-endian PLY file to `out` (the bytes of [`encode`]), a chunk
/// of points at a time. Give it a buffered writer.
pub fn write_to<W: std::io::Write + ?Sized>(
    out: &mut W,
    points: &[PlyPoint],
    comment: &str,
) -> std::io::Result<()> {
    let mut header = String::from("ply\nformat binary_little_endian 1.0\n");
    for line in comment.lines() {
        header.push_str(&format!("comment {line}\n"));
    }
    header.push_str(&format!(
        "element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\nend_header\n",
        points.len()
    ));
    out.write_all(header.as_bytes())?;
    let mut bytes = Vec::with_capacity(CHUNK * 16);
    for chunk in points.chunks(CHUNK) {
        bytes.clear();
        for p in chunk {
            for v in p.xyz {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.extend_from_slice(&p.quality.to_le_bytes());
        }
        out.write_all(&bytes)?;
    }
    Ok(())
}

/// Writes a PLY file atomically.
pub fn write(path: &Path, points: &[PlyPoint], comment: &str) -> std::io::Result<()> {
    super::atomic_write(path, &encode(points, comment))
}

/// A PLY file this reader does not take (it reads the layout [`encode`] writes).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlyError {
    /// No `end_header` line.
    #[error("no end_header line")]
    NoHeaderEnd,
    /// The header is not text.
    #[error("header is not UTF-8")]
    NotUtf8,
    /// Another storage format than binary little endian.
    #[error("not binary_little_endian")]
    Format,
    /// Other vertex properties than float x, y, z, quality.
    #[error("unexpected vertex properties {found:?} (need float x, y, z, quality)")]
    Properties {
        /// The `property` lines found.
        found: Vec<String>,
    },
    /// No `element vertex N` line.
    #[error("no vertex count")]
    NoVertexCount,
    /// Fewer bytes than the vertex count needs.
    #[error("truncated: {bytes} bytes for {vertices} vertices")]
    Truncated {
        /// Bytes after the header.
        bytes: usize,
        /// The vertex count of the header.
        vertices: usize,
    },
}

/// Reads back a file written by [`encode`] (vertex x, y, z, quality as float32).
pub fn decode(bytes: &[u8]) -> Result<Vec<PlyPoint>, PlyError> {
    let end =
        bytes.windows(11).position(|w| w == b"end_header\n").ok_or(PlyError::NoHeaderEnd)? + 11;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| PlyError::NotUtf8)?;
    if !header.contains("format binary_little_endian 1.0") {
        return Err(PlyError::Format);
    }
    let props: Vec<&str> = header.lines().filter(|l| l.starts_with("property ")).collect();
    if props
        != ["property float x", "property float y", "property float z", "property float quality"]
    {
        return Err(PlyError::Properties { found: props.iter().map(|s| s.to_string()).collect() });
    }
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .and_then(|s| s.trim().parse().ok())
        .ok_or(PlyError::NoVertexCount)?;
    let body = &bytes[end..];
    if body.len() < n.saturating_mul(16) {
        return Err(PlyError::Truncated { bytes: body.len(), vertices: n });
    }
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    Ok(body
        .chunks_exact(16)
        .take(n)
        .map(|c| PlyPoint { xyz: [f(&c[0..]), f(&c[4..]), f(&c[8..])], quality: f(&c[12..]) })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_header() {
        let pts = vec![
            PlyPoint { xyz: [1.0, -2.0, 300.5], quality: 0.5 },
            PlyPoint { xyz: [0.0, 0.0, 1.0], quality: 80.0 },
        ];
        let bytes = encode(&pts, "made by a test");
        let text = String::from_utf8_lossy(&bytes[..100]);
        assert!(text.starts_with(
            "ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex 2\n"
        ));
        assert_eq!(decode(&bytes).unwrap(), pts);
    }
}
