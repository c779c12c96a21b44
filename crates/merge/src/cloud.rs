//! One view: points (mm, camera frame), unit normals, quality weights; PLY in and out.

use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::num::NonZero;
use std::path::Path;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, SymmetricEigen};

use crate::{MergeError, Vec3};

/// A point cloud with normals and a per-point quality (e.g. fringe modulation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct View {
    /// Points, mm.
    pub points: Vec<Vec3>,
    /// Unit normals, pointing out of the surface (towards the camera for a single view).
    pub normals: Vec<Vec3>,
    /// Fusion weight per point (> 0).
    pub quality: Vec<f64>,
}

impl View {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// A view from points and qualities, normals estimated from the `k` nearest neighbours
    /// and turned towards the camera centre (the origin).
    pub fn from_points(points: Vec<Vec3>, quality: Vec<f64>, k: usize) -> Self {
        let normals = estimate_normals(&points, k);
        Self { points, normals, quality }
    }

    /// The view moved by rotation `r` and translation `t`.
    pub fn transformed(&self, r: &Matrix3<f64>, t: &Vec3) -> Self {
        Self {
            points: self.points.iter().map(|p| r * p + t).collect(),
            normals: self.normals.iter().map(|n| r * n).collect(),
            quality: self.quality.clone(),
        }
    }
}

/// A k-d tree over `points` (items are indices).
pub fn tree(points: &[Vec3]) -> ImmutableKdTree<f64, 3> {
    let raw: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    ImmutableKdTree::new_from_slice(&raw)
}

/// Normals by principal components of each point's `k` nearest neighbours (smallest
/// eigenvector of the covariance), oriented towards the origin.
pub fn estimate_normals(points: &[Vec3], k: usize) -> Vec<Vec3> {
    if points.is_empty() {
        return Vec::new();
    }
    let kd = tree(points);
    let k = NonZero::new(k.clamp(3, points.len().max(3))).unwrap_or(NonZero::<usize>::MIN);
    points
        .iter()
        .map(|p| {
            let nn = kd.nearest_n::<SquaredEuclidean>(&[p.x, p.y, p.z], k);
            let mean = nn.iter().map(|n| points[n.item as usize]).sum::<Vec3>() / nn.len() as f64;
            let mut cov = Matrix3::zeros();
            for n in &nn {
                let d = points[n.item as usize] - mean;
                cov += d * d.transpose();
            }
            let eig = SymmetricEigen::new(cov);
            let i = eig.eigenvalues.imin();
            let mut normal: Vec3 = eig.eigenvectors.column(i).into();
            if normal.dot(&-p) < 0.0 {
                normal = -normal;
            }
            normal
        })
        .collect()
}

const HEADER_END: &str = "end_header";

/// Writes `view` as binary little-endian PLY (`x y z nx ny nz quality`, float32), through a
/// temporary file renamed into place.
pub fn write_ply(path: &Path, view: &View) -> Result<(), MergeError> {
    let io = |source| MergeError::Io { path: path.to_path_buf(), source };
    let tmp = temp_sibling(path);
    let mut w = BufWriter::new(std::fs::File::create_new(&tmp).map_err(io)?);
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment fringe merged model, mm\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nproperty float nx\n\
         property float ny\nproperty float nz\nproperty float quality\n{HEADER_END}\n",
        view.len()
    );
    w.write_all(header.as_bytes()).map_err(io)?;
    for i in 0..view.len() {
        let (p, n) = (view.points[i], view.normals[i]);
        for v in [p.x, p.y, p.z, n.x, n.y, n.z, view.quality[i]] {
            w.write_all(&(v as f32).to_le_bytes()).map_err(io)?;
        }
    }
    w.into_inner().map_err(|e| io(e.into_error()))?.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// A fresh temporary sibling of `path`, `.NAME.tmp-PID-N`: unique within the process, and
/// opened with `create_new`, so an existing file is never overwritten through it.
pub(crate) fn temp_sibling(path: &Path) -> std::path::PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// Longest PLY header read, bytes (this crate writes about 250).
const MAX_PLY_HEADER: u64 = 64 << 10;

/// Reads a PLY written by [`write_ply`].
pub fn read_ply(path: &Path) -> Result<View, MergeError> {
    let io = |source| MergeError::Io { path: path.to_path_buf(), source };
    let bad = |message: String| MergeError::Ply { path: path.to_path_buf(), message };
    // A regular file only (a FIFO or a device would block or never end), its header read
    // within a bound, and the vertex count checked against the file's size before allocating.
    let (file, size) = fringe_recon::io::safe_read::open_regular(path)?;
    let mut r = BufReader::new(file);
    let mut header = (&mut r).take(MAX_PLY_HEADER);
    let mut count = None;
    let mut props = 0;
    loop {
        let mut line = String::new();
        if header.read_line(&mut line).map_err(io)? == 0 {
            return Err(bad(format!("no end_header line in the first {MAX_PLY_HEADER} bytes")));
        }
        let line = line.trim();
        if let Some(n) = line.strip_prefix("element vertex ") {
            count = Some(n.parse::<usize>().map_err(|_| bad(format!("bad vertex count '{n}'")))?);
        } else if line.starts_with("property float ") {
            props += 1;
        } else if line.starts_with("format") && line != "format binary_little_endian 1.0" {
            return Err(bad(format!("unsupported {line}")));
        } else if line == HEADER_END {
            break;
        }
    }
    let count = count.ok_or_else(|| bad("no vertex element".into()))?;
    if props != 7 {
        return Err(bad(format!("expected 7 float properties, found {props}")));
    }
    let bytes = count.checked_mul(28).filter(|&b| b as u64 <= size).ok_or_else(|| {
        bad(format!("{count} vertices need {count}x28 bytes but the file has {size}"))
    })?;
    let mut data = vec![0u8; bytes];
    r.read_exact(&mut data).map_err(|e| bad(format!("truncated vertex data: {e}")))?;
    let f = |i: usize| {
        f64::from(f32::from_le_bytes(data[i * 4..i * 4 + 4].try_into().unwrap_or([0; 4])))
    };
    let mut view = View::default();
    for v in 0..count {
        let b = v * 7;
        view.points.push(Vec3::new(f(b), f(b + 1), f(b + 2)));
        view.normals.push(Vec3::new(f(b + 3), f(b + 4), f(b + 5)));
        view.quality.push(f(b + 6));
    }
    Ok(view)
}
