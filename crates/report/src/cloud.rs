//! The point cloud of a reconstruction for the report: read `points.ply`, subsample to a
//! maximum count, colour by height or quality, pack for the WebGL viewer, and render a static
//! view (the PNG panel, and the fallback where WebGL is unavailable).

use fringe_recon::io::ply::PlyPoint;
use fringe_viz::{self as viz, Colormap, MapStyle, Range};
use image::{Rgba, RgbaImage};

/// A subsampled, coloured point cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct Cloud {
    /// Points kept, in camera coordinates (mm).
    pub points: Vec<PlyPoint>,
    /// Points in the file (finite ones).
    pub total: usize,
    /// Depth of the far reference: height is `z_far − z` (mm).
    pub z_far: f32,
    /// Height range `(lo, hi)` mapped to the colour map, mm.
    pub height_range: (f32, f32),
    /// Quality range `(lo, hi)` mapped to the colour map.
    pub quality_range: (f32, f32),
}

fn robust(v: &mut [f32]) -> (f32, f32) {
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_unstable_by(f32::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = (at(0.01), at(0.99));
    if hi > lo { (lo, hi) } else { (lo - 0.5, hi + 0.5) }
}

impl Cloud {
    /// Keeps the finite points, at most `max_points` of them, evenly spread over the file
    /// order (a camera-ordered cloud stays evenly covered).
    pub fn new(all: &[PlyPoint], max_points: usize) -> Self {
        let finite: Vec<PlyPoint> =
            all.iter().copied().filter(|p| p.xyz.iter().all(|c| c.is_finite())).collect();
        let total = finite.len();
        let keep = max_points.min(total);
        let points: Vec<PlyPoint> = if keep == total {
            finite
        } else {
            (0..keep).map(|i| finite[i * total / keep]).collect()
        };
        let mut z: Vec<f32> = points.iter().map(|p| p.xyz[2]).collect();
        let (z_near, z_far) = robust(&mut z);
        let mut q: Vec<f32> = points.iter().map(|p| p.quality).filter(|q| q.is_finite()).collect();
        let quality_range = robust(&mut q);
        Self { points, total, z_far, height_range: (0.0, z_far - z_near), quality_range }
    }

    /// Height of a point above the far reference, mm.
    pub fn height(&self, p: &PlyPoint) -> f32 {
        self.z_far - p.xyz[2]
    }

    fn t(v: f32, (lo, hi): (f32, f32)) -> f32 {
        if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }
    }

    /// Colour of a point by height.
    pub fn height_colour(&self, p: &PlyPoint) -> [u8; 3] {
        Colormap::Viridis.rgb(Self::t(self.height(p), self.height_range))
    }

    /// Colour of a point by quality.
    pub fn quality_colour(&self, p: &PlyPoint) -> [u8; 3] {
        Colormap::Inferno.rgb(Self::t(p.quality, self.quality_range) * 0.85 + 0.15)
    }

    /// Centre of the robust bounding box and its largest side (mm), camera coordinates.
    pub fn centre_extent(&self) -> ([f32; 3], f32) {
        let mut c = [0f32; 3];
        let mut ext = 0f32;
        for (a, cc) in c.iter_mut().enumerate() {
            let mut v: Vec<f32> = self.points.iter().map(|p| p.xyz[a]).collect();
            let (lo, hi) = robust(&mut v);
            *cc = (lo + hi) / 2.0;
            ext = ext.max(hi - lo);
        }
        (c, ext.max(1e-3))
    }

    /// The packed little-endian buffer the viewer reads: `n × 3` f32 positions (viewer frame:
    /// x right, y up, z towards the viewer, centred, mm), then `n × 3` u8 height colours, then
    /// `n × 3` u8 quality colours.
    pub fn pack(&self) -> Vec<u8> {
        let (c, _) = self.centre_extent();
        let n = self.points.len();
        let mut out = Vec::with_capacity(n * 18);
        for p in &self.points {
            let v = [p.xyz[0] - c[0], -(p.xyz[1] - c[1]), -(p.xyz[2] - c[2])];
            for x in v {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        for p in &self.points {
            out.extend_from_slice(&self.height_colour(p));
        }
        for p in &self.points {
            out.extend_from_slice(&self.quality_colour(p));
        }
        out
    }

    /// A static view from above-left (yaw 30°, pitch 25°), orthographic, z-buffered, coloured by
    /// height, with a height colour bar; `None` for an empty cloud.
    pub fn render(&self, width: u32, height: u32, title: &str) -> Option<RgbaImage> {
        if self.points.is_empty() || width < 16 || height < 16 {
            return None;
        }
        let (c, ext) = self.centre_extent();
        let (yaw, pitch) = (30f32.to_radians(), 25f32.to_radians());
        let (sy, cy, sp, cp) = (yaw.sin(), yaw.cos(), pitch.sin(), pitch.cos());
        let view = |p: &PlyPoint| {
            // Viewer frame (y up, z to the viewer), then rotate about y (yaw) and x (pitch).
            let (x, y, z) = (p.xyz[0] - c[0], -(p.xyz[1] - c[1]), -(p.xyz[2] - c[2]));
            let (x1, z1) = (cy * x + sy * z, -sy * x + cy * z);
            let (y2, z2) = (cp * y - sp * z1, sp * y + cp * z1);
            (x1, y2, z2)
        };
        let scale = 0.9 * width.min(height) as f32 / (ext * 1.3);
        let splat = if self.points.len() as f32 > (width * height) as f32 * 0.25 { 1 } else { 2 };
        let mut img = RgbaImage::from_pixel(width, height, Rgba([28, 30, 36, 255]));
        let mut zbuf = vec![f32::NEG_INFINITY; (width * height) as usize];
        for p in &self.points {
            let (x, y, z) = view(p);
            let px = (width as f32 / 2.0 + x * scale).round() as i64;
            let py = (height as f32 / 2.0 - y * scale).round() as i64;
            let col = self.height_colour(p);
            for dy in 0..splat {
                for dx in 0..splat {
                    let (qx, qy) = (px + dx, py + dy);
                    if qx < 0 || qy < 0 || qx >= width as i64 || qy >= height as i64 {
                        continue;
                    }
                    let i = (qy as u32 * width + qx as u32) as usize;
                    if z > zbuf[i] {
                        zbuf[i] = z;
                        img.put_pixel(qx as u32, qy as u32, Rgba([col[0], col[1], col[2], 255]));
                    }
                }
            }
        }
        let style = MapStyle {
            range: Range::Fixed(self.height_range.0, self.height_range.1),
            ..MapStyle::new(Colormap::Viridis, "height", "mm").with_title(title)
        };
        Some(viz::decorate(&img, self.height_range, &style))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x: f32, y: f32, z: f32, q: f32) -> PlyPoint {
        PlyPoint { xyz: [x, y, z], quality: q }
    }

    #[test]
    fn subsamples_evenly_and_drops_nan() {
        let mut pts: Vec<PlyPoint> =
            (0..1000).map(|i| pt(i as f32, 0.0, 500.0 + i as f32 * 0.01, 1.0)).collect();
        pts[3].xyz[0] = f32::NAN;
        let c = Cloud::new(&pts, 100);
        assert_eq!(c.total, 999);
        assert_eq!(c.points.len(), 100);
        // Evenly spread: first kept point near the start, last near the end.
        assert!(c.points[0].xyz[0] < 2.0 && c.points[99].xyz[0] > 980.0);
        let all = Cloud::new(&pts, 5000);
        assert_eq!(all.points.len(), 999);
    }

    #[test]
    fn pack_layout_and_height_colours() {
        let pts =
            vec![pt(0.0, 0.0, 600.0, 0.0), pt(10.0, 10.0, 500.0, 1.0), pt(5.0, 5.0, 550.0, 0.5)];
        let c = Cloud::new(&pts, 10);
        let b = c.pack();
        assert_eq!(b.len(), 3 * 18);
        // Nearest point (z = 500) is the highest: top colour of the map.
        assert_eq!(c.height_colour(&pts[1]), Colormap::Viridis.rgb(1.0));
        assert_eq!(c.height_colour(&pts[0]), Colormap::Viridis.rgb(0.0));
        // Positions: centred, y and z flipped (viewer frame).
        let f = |i: usize| f32::from_le_bytes(b[i * 4..i * 4 + 4].try_into().unwrap());
        assert_eq!((f(0), f(1), f(2)), (-5.0, 5.0, -50.0));
        assert_eq!(&b[36..39], &c.height_colour(&pts[0]));
        assert!(c.render(200, 150, "cloud").is_some());
        assert!(Cloud::new(&[], 10).render(200, 150, "x").is_none());
    }
}
