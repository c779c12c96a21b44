//! The renderer: camera rays into the scene, the projector's light on what they hit, and the
//! camera's response.
//!
//! For camera pixel centre `(u, v)` the ray `camera.ray(u, v)` meets the scene at `P`. `P` is
//! lit when it projects inside the pattern (`projector.project(R·P + T)` within
//! `[−0.5, W−0.5] × [−0.5, H−0.5]`), faces the projector, and the segment from `P` to the
//! projector's centre is unobstructed. The grey level before noise is
//!
//! ```text
//! I = gain · ρ(P) · (ambient + cos θ · (d_ref/d)² · drive^γ)
//! ```
//!
//! with `ρ` the albedo, `θ` the angle of incidence, `d` the distance to the projector centre
//! (`d_ref` = its distance to the reference-plane point on the camera axis), `drive ∈ [0, 1]` the
//! displayed pattern at the projector coordinate of `P`, and `γ` the projector gamma. Then,
//! in order: optional Gaussian defocus blur (camera pixels), shot noise (Gaussian with variance
//! `I · 255/full_well`), Gaussian read noise `σ`, rounding to 8 bits with saturation at 0 and 255.
//!
//! The noise of frame `i`, row `y` comes from ChaCha8 seeded with the seed on stream
//! `(i << 32) | y`, so output is identical for a given seed whatever the thread count. Frames
//! are numbered in capture order: the phase-shifting frames first, then the Gray-code frames
//! (when the simulator has a [`GraySpec`], see [`Simulator::with_gray`]), so every frame gets
//! its own noise.
//!
//! Gray-code frames are binary (drive 0 or 1) and go through the same light, gamma, blur and
//! noise as the sinusoids; with [`Sampling::Analytic`] the stripe edges sit at the exact
//! sub-pixel coordinates `x = k·W/(2f)`, with [`Sampling::Pixels`] the pattern images are
//! sampled like the fringe images.

use fringe_recon::graycode::GraySpec;
use fringe_recon::grid::Grid;
use fringe_recon::patterns::PatternSet;
use fringe_recon::rig::Rig;
use fringe_recon::{Orientation, PatternSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::SimError;
use crate::scene::{Scene, Vec3};

/// How the displayed pattern is evaluated at a projector coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// The continuous sinusoid at the sub-pixel coordinate (decoded-phase error is then limited
    /// by camera noise alone).
    #[default]
    Analytic,
    /// The actual 8-bit pattern images, each DMD pixel piecewise constant (nearest pixel centre
    /// on a rectangular grid; the diamond layout's half-column row offset is not modelled),
    /// averaged over each camera pixel's footprint on the projector (4×4 sub-samples through
    /// the local Jacobian: a sensor pixel integrates its light). The remaining error is the
    /// staircase the camera can resolve: with perfectly sharp optics and a camera pixel
    /// smaller than a DMD column it is real, and `--blur` (defocus) removes it.
    Pixels,
}

impl std::str::FromStr for Sampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "analytic" => Ok(Sampling::Analytic),
            "pixels" => Ok(Sampling::Pixels),
            o => Err(format!("sampling must be 'analytic' or 'pixels', not '{o}'")),
        }
    }
}

impl Sampling {
    /// The name used on the command line and in `truth.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Sampling::Analytic => "analytic",
            Sampling::Pixels => "pixels",
        }
    }
}

/// Radiometry and noise of a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Gaussian read-noise standard deviation, grey levels.
    pub noise_sigma: f64,
    /// Add shot noise (variance proportional to the signal).
    pub shot_noise: bool,
    /// Electrons at grey level 255, for shot noise.
    pub full_well: f64,
    /// Projector gamma: light = drive^gamma.
    pub gamma: f64,
    /// Camera gain: grey levels for full projector light on albedo 1 at normal incidence.
    pub gain: f64,
    /// Ambient light, as a fraction of full projector light.
    pub ambient: f64,
    /// Override the scene's albedo with a uniform value.
    pub albedo: Option<f64>,
    /// Defocus blur standard deviation, camera pixels (0 = none).
    pub blur_sigma: f64,
    /// Noise seed.
    pub seed: u64,
    /// How the pattern is evaluated.
    pub sampling: Sampling,
}

impl Default for SimOptions {
    /// Exposure chosen so that `B` is about 70–115 grey levels on the built-in scenes and
    /// nothing saturates.
    fn default() -> Self {
        Self {
            noise_sigma: 2.0,
            shot_noise: false,
            full_well: 10_000.0,
            gamma: 1.0,
            gain: 200.0,
            ambient: 0.03,
            albedo: None,
            blur_sigma: 0.0,
            seed: 1,
            sampling: Sampling::Analytic,
        }
    }
}

impl SimOptions {
    /// Checks the values; the message names the option and the limit.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |option, value, limit| Err(SimError::OutOfRange { option, value, limit });
        if !(self.noise_sigma.is_finite() && (0.0..=100.0).contains(&self.noise_sigma)) {
            return bad("noise", self.noise_sigma, "0..=100 grey levels");
        }
        if !(self.full_well.is_finite() && self.full_well >= 1.0) {
            return bad("full well", self.full_well, "at least 1 electron");
        }
        if !(self.gamma.is_finite() && (0.1..=10.0).contains(&self.gamma)) {
            return bad("gamma", self.gamma, "between 0.1 and 10");
        }
        if !(self.gain.is_finite() && self.gain > 0.0 && self.gain <= 1e4) {
            return bad("gain", self.gain, "in (0, 10000] grey levels");
        }
        if !(self.ambient.is_finite() && (0.0..=10.0).contains(&self.ambient)) {
            return bad("ambient", self.ambient, "0..=10");
        }
        if let Some(a) = self.albedo
            && !(a.is_finite() && (0.0..=1.0).contains(&a))
        {
            return bad("albedo", a, "0..=1");
        }
        if !(self.blur_sigma.is_finite() && (0.0..=20.0).contains(&self.blur_sigma)) {
            return bad("blur", self.blur_sigma, "0..=20 camera pixels");
        }
        Ok(())
    }
}

/// What the projector shows, evaluated at projector coordinates.
pub trait PatternSource: Sync {
    /// Number of frames.
    fn frames(&self) -> usize;
    /// Drive level in `[0, 1]` of `frame` at projector column `u`, row `v` (pixel centres are
    /// integers; the caller guarantees the point is inside the pattern).
    fn drive(&self, frame: usize, u: f64, v: f64) -> f64;
    /// True when the drive is piecewise constant over projector pixels: the camera pixel then
    /// integrates it over its footprint (sub-sampled), as a real sensor pixel does, instead of
    /// point-sampling it (which would alias the pixel edges into a sawtooth phase error of
    /// ±½ DMD pixel that no real camera shows).
    fn pixelated(&self) -> bool {
        false
    }
}

/// Sub-samples per side of a camera pixel's footprint on a pixelated pattern.
const FOOTPRINT_SAMPLES: usize = 4;

/// The continuous sinusoids of a [`PatternSet`] (with its gamma pre-compensation, if any).
#[derive(Debug, Clone)]
pub struct AnalyticPatterns {
    set: PatternSet,
    frames: Vec<(u32, u32)>,
}

impl AnalyticPatterns {
    /// The analytic form of `set`.
    pub fn new(set: &PatternSet) -> Self {
        let frames =
            set.frequencies.iter().flat_map(|&f| (0..set.steps).map(move |k| (f, k))).collect();
        Self { set: set.clone(), frames }
    }
}

impl PatternSource for AnalyticPatterns {
    fn frames(&self) -> usize {
        self.frames.len()
    }

    fn drive(&self, frame: usize, u: f64, v: f64) -> f64 {
        let (f, k) = self.frames[frame];
        let x = match self.set.orientation {
            Orientation::Vertical => u,
            Orientation::Horizontal => v,
        };
        let d = self.set.ideal(f, k, x) / 255.0;
        match self.set.gamma.filter(|&g| g != 1.0) {
            Some(g) => d.max(0.0).powf(1.0 / g),
            None => d,
        }
    }
}

/// The Gray-code frames of a [`GraySpec`] at exact sub-pixel coordinates (frame `2b`: bit `b`,
/// MSB first; `2b + 1`: its inverse).
#[derive(Debug, Clone)]
pub struct AnalyticGray {
    spec: GraySpec,
    orientation: Orientation,
    extent: u32,
}

impl AnalyticGray {
    /// The code `spec` displayed with the size and orientation of `set`.
    pub fn new(spec: &GraySpec, set: &PatternSet) -> Self {
        Self { spec: spec.clone(), orientation: set.orientation, extent: set.extent() }
    }
}

impl PatternSource for AnalyticGray {
    fn frames(&self) -> usize {
        self.spec.frame_count()
    }

    fn drive(&self, frame: usize, u: f64, v: f64) -> f64 {
        let (b, inverse) = self.spec.frame(frame);
        let x = match self.orientation {
            Orientation::Vertical => u,
            Orientation::Horizontal => v,
        };
        if self.spec.bit_at(b, x, self.extent) != inverse { 1.0 } else { 0.0 }
    }
}

/// Pattern images, each DMD pixel piecewise constant.
#[derive(Debug, Clone)]
pub struct PixelPatterns {
    images: Vec<Grid<u8>>,
}

impl PixelPatterns {
    /// Uses `images` (all the same size) as the displayed frames.
    pub fn new(images: Vec<Grid<u8>>) -> Self {
        Self { images }
    }
}

impl PatternSource for PixelPatterns {
    fn frames(&self) -> usize {
        self.images.len()
    }

    fn drive(&self, frame: usize, u: f64, v: f64) -> f64 {
        let img = &self.images[frame];
        let col = (u.round().max(0.0) as usize).min(img.width - 1);
        let row = (v.round().max(0.0) as usize).min(img.height - 1);
        f64::from(img.data[row * img.width + col]) / 255.0
    }

    fn pixelated(&self) -> bool {
        true
    }
}

/// Per camera pixel, what the camera ray met.
#[derive(Debug, Clone)]
struct Geometry {
    /// Camera-frame z of the hit, NaN for no hit.
    depth: Vec<f32>,
    /// The hit point (NaN for none).
    point: Vec<[f64; 3]>,
    /// Projector coordinate lighting the point (NaN unless lit).
    proj: Vec<[f64; 2]>,
    /// The camera pixel's footprint on the projector: `[∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y]`
    /// (projector pixels per camera pixel; 0 where it cannot be told, e.g. an isolated pixel).
    footprint: Vec<[f64; 4]>,
    /// Grey levels per unit projector light (0 unless lit).
    light: Vec<f64>,
    /// Grey levels from ambient light.
    base: Vec<f64>,
}

/// Ground truth of a simulation, camera-sized maps (row-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Camera width.
    pub width: usize,
    /// Camera height.
    pub height: usize,
    /// Camera-frame z (mm) of the surface seen by each pixel; NaN where the ray hits nothing.
    pub depth: Vec<f32>,
    /// Projector coordinate along the phase axis lighting each pixel's point; NaN where unlit.
    pub projector_x: Vec<f64>,
    /// True modulation `B` (first harmonic, grey levels, before blur); NaN where unlit.
    pub modulation: Vec<f32>,
    /// Surface points seen by the camera, mm, with the true `B` (0 in shadow) as quality.
    pub points: Vec<fringe_recon::io::ply::PlyPoint>,
}

impl Truth {
    /// Fraction of camera pixels that see a lit surface.
    pub fn lit_fraction(&self) -> f64 {
        let lit = self.projector_x.iter().filter(|x| x.is_finite()).count();
        lit as f64 / self.projector_x.len().max(1) as f64
    }
}

/// A scene on a rig with a pattern set: geometry is traced once, frames render on demand.
#[derive(Debug, Clone)]
pub struct Simulator {
    rig: Rig,
    scene: Scene,
    patterns: PatternSet,
    options: SimOptions,
    geometry: Geometry,
    /// First-harmonic amplitude of `drive(φ)^γ` for unit light.
    harmonic: f64,
    pixel_source: Option<PixelPatterns>,
    /// The Gray code shown after the fringes, with its images for pixel sampling.
    gray: Option<(GraySpec, Option<PixelPatterns>)>,
}

impl Simulator {
    /// Traces `scene` through `rig` for `patterns` (whose size must be the projector's).
    pub fn new(
        scene: Scene,
        rig: Rig,
        patterns: PatternSet,
        options: SimOptions,
    ) -> Result<Self, SimError> {
        options.check()?;
        patterns.check()?;
        rig.check()?;
        let projector = (rig.projector.width, rig.projector.height);
        if (patterns.width, patterns.height) != projector {
            return Err(SimError::PatternSize {
                patterns: (patterns.width, patterns.height),
                projector,
            });
        }
        let (width, height) = (rig.camera.width, rig.camera.height);
        let (max_side, max_pixels) = (32768, 64 << 20);
        if u64::from(width) * u64::from(height) > max_pixels
            || width > max_side
            || height > max_side
        {
            return Err(SimError::CameraTooLarge { width, height, max_side, max_pixels });
        }
        let geometry = trace(&scene, &rig, &options);
        let harmonic = first_harmonic(&patterns, options.gamma);
        let pixel_source = (options.sampling == Sampling::Pixels)
            .then(|| PixelPatterns::new(patterns.render_all()));
        Ok(Self { rig, scene, patterns, options, geometry, harmonic, pixel_source, gray: None })
    }

    /// Also shows the Gray code `spec` (after the fringes), which must fit the pattern set
    /// ([`PatternSet::check_gray`]: one of its frequencies, enough bits, a file per frame).
    pub fn with_gray(mut self, spec: GraySpec) -> Result<Self, SimError> {
        self.patterns.check_gray(&spec)?;
        let images = (self.options.sampling == Sampling::Pixels).then(|| {
            PixelPatterns::new(
                (0..spec.frame_count()).map(|j| self.patterns.render_gray(&spec, j)).collect(),
            )
        });
        self.gray = Some((spec, images));
        Ok(self)
    }

    /// The Gray code shown after the fringes, if any.
    pub fn gray(&self) -> Option<&GraySpec> {
        self.gray.as_ref().map(|(spec, _)| spec)
    }

    /// Number of Gray-code frames (0 without a code).
    pub fn gray_frame_count(&self) -> usize {
        self.gray().map_or(0, GraySpec::frame_count)
    }

    /// Renders Gray-code frame `j` (in the order of [`GraySpec::files`]); its noise is that of
    /// capture frame `frame_count() + j`.
    ///
    /// # Panics
    /// If the simulator has no Gray code or `j >= gray_frame_count()`.
    pub fn render_gray(&self, j: usize) -> Grid<u8> {
        let (spec, images) = self.gray.as_ref().expect("the simulator has a Gray code");
        assert!(j < spec.frame_count(), "Gray-code frame index out of range");
        let stream = self.frame_count() + j;
        match images {
            Some(src) => self.render_stream(src, j, stream),
            None => self.render_stream(&AnalyticGray::new(spec, &self.patterns), j, stream),
        }
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The displayed pattern set.
    pub fn patterns(&self) -> &PatternSet {
        &self.patterns
    }

    /// The options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    /// The `[pattern]` table of captures made with this simulator.
    pub fn pattern_spec(&self) -> PatternSpec {
        self.patterns.pattern_spec()
    }

    /// Number of frames (frequencies × steps).
    pub fn frame_count(&self) -> usize {
        self.patterns.frame_count()
    }

    /// The ground truth.
    pub fn truth(&self) -> Truth {
        let g = &self.geometry;
        let axis = match self.patterns.orientation {
            Orientation::Vertical => 0,
            Orientation::Horizontal => 1,
        };
        let projector_x = g.proj.iter().map(|p| p[axis]).collect();
        let modulation: Vec<f32> = g
            .light
            .iter()
            .zip(&g.proj)
            .map(|(&l, p)| if p[0].is_nan() { f32::NAN } else { (l * self.harmonic) as f32 })
            .collect();
        let points = g
            .point
            .iter()
            .zip(&modulation)
            .filter(|(p, _)| p[0].is_finite())
            .map(|(p, &b)| fringe_recon::io::ply::PlyPoint {
                xyz: [p[0] as f32, p[1] as f32, p[2] as f32],
                quality: if b.is_nan() { 0.0 } else { b },
            })
            .collect();
        Truth {
            width: self.rig.camera.width as usize,
            height: self.rig.camera.height as usize,
            depth: g.depth.clone(),
            projector_x,
            modulation,
            points,
        }
    }

    /// Renders frame `index` (frequency-major, step-minor) of the simulator's own patterns.
    ///
    /// # Panics
    /// If `index >= frame_count()`.
    pub fn render(&self, index: usize) -> Grid<u8> {
        assert!(index < self.frame_count(), "frame index out of range");
        match &self.pixel_source {
            Some(src) => self.render_with(src, index),
            None => self.render_with(&AnalyticPatterns::new(&self.patterns), index),
        }
    }

    /// Renders all frames (in parallel).
    pub fn render_all(&self) -> Vec<Grid<u8>> {
        let analytic = AnalyticPatterns::new(&self.patterns);
        let src: &dyn PatternSource = match &self.pixel_source {
            Some(s) => s,
            None => &analytic,
        };
        (0..self.frame_count()).into_par_iter().map(|i| self.render_with(src, i)).collect()
    }

    /// Renders frame `frame` of any pattern source through this scene and camera.
    ///
    /// # Panics
    /// If `frame >= source.frames()`.
    pub fn render_with(&self, source: &dyn PatternSource, frame: usize) -> Grid<u8> {
        self.render_stream(source, frame, frame)
    }

    /// Renders frame `frame` of `source` with the noise of capture frame `stream`.
    fn render_stream(&self, source: &dyn PatternSource, frame: usize, stream: usize) -> Grid<u8> {
        assert!(frame < source.frames(), "frame index out of range");
        let (w, h) = (self.rig.camera.width as usize, self.rig.camera.height as usize);
        let g = &self.geometry;
        let gamma = self.options.gamma;
        let pixelated = source.pixelated();
        let (pw, ph) = (f64::from(self.rig.projector.width), f64::from(self.rig.projector.height));
        let mut linear = vec![0f32; w * h];
        linear.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let i = y * w + x;
                let mut value = g.base[i];
                let p = g.proj[i];
                if g.light[i] > 0.0 {
                    let light_at = |u: f64, v: f64| {
                        let d = source.drive(frame, u, v).clamp(0.0, 1.0);
                        if gamma == 1.0 { d } else { d.powf(gamma) }
                    };
                    let light = if pixelated {
                        // The mean light over the pixel's footprint (mapped through the local
                        // Jacobian), clamped to the pattern like the point sample.
                        let [ux, uy, vx, vy] = g.footprint[i];
                        let (umax, vmax) = (pw - 0.5, ph - 0.5);
                        let mut sum = 0.0;
                        for a in 0..FOOTPRINT_SAMPLES {
                            let sy = (a as f64 + 0.5) / FOOTPRINT_SAMPLES as f64 - 0.5;
                            for b in 0..FOOTPRINT_SAMPLES {
                                let sx = (b as f64 + 0.5) / FOOTPRINT_SAMPLES as f64 - 0.5;
                                let u = (p[0] + ux * sx + uy * sy).clamp(-0.5, umax);
                                let v = (p[1] + vx * sx + vy * sy).clamp(-0.5, vmax);
                                sum += light_at(u, v);
                            }
                        }
                        sum / (FOOTPRINT_SAMPLES * FOOTPRINT_SAMPLES) as f64
                    } else {
                        light_at(p[0], p[1])
                    };
                    value += g.light[i] * light;
                }
                *out = value as f32;
            }
        });
        if self.options.blur_sigma > 0.0 {
            linear = gaussian_blur(&linear, w, h, self.options.blur_sigma);
        }
        let mut data = vec![0u8; w * h];
        let sigma = self.options.noise_sigma;
        let shot = self.options.shot_noise.then_some(255.0 / self.options.full_well);
        data.par_chunks_mut(w).zip(linear.par_chunks(w)).enumerate().for_each(|(y, (out, lin))| {
            let mut rng = ChaCha8Rng::seed_from_u64(self.options.seed);
            rng.set_stream(((stream as u64) << 32) | y as u64);
            for (o, &v) in out.iter_mut().zip(lin) {
                let mut v = f64::from(v);
                if let Some(g) = shot {
                    let n: f64 = rng.sample(StandardNormal);
                    v += (v.max(0.0) * g).sqrt() * n;
                }
                if sigma > 0.0 {
                    let n: f64 = rng.sample(StandardNormal);
                    v += sigma * n;
                }
                *o = v.round().clamp(0.0, 255.0) as u8;
            }
        });
        Grid { width: w, height: h, data }
    }
}

/// Depth, point, projector coordinate, light factor and ambient grey of one pixel.
type PixelTrace = (f32, [f64; 3], [f64; 2], f64, f64);

/// Traces every camera pixel.
fn trace(scene: &Scene, rig: &Rig, options: &SimOptions) -> Geometry {
    let cam = &rig.camera;
    let proj = &rig.projector;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let centre = Vec3::from(rig.pose.projector_centre());
    let d_ref = (Vec3::new(0.0, 0.0, crate::setup::REFERENCE_DISTANCE_MM) - centre).norm();
    let (pw, ph) = (f64::from(proj.width), f64::from(proj.height));
    let rows: Vec<Vec<PixelTrace>> = (0..h)
        .into_par_iter()
        .map(|y| {
            (0..w)
                .map(|x| {
                    let none = (f32::NAN, [f64::NAN; 3], [f64::NAN; 2], 0.0, 0.0);
                    let r = Vec3::from(cam.ray(x as f64, y as f64));
                    let Some(hit) = scene.intersect(&Vec3::zeros(), &r, 1e-6, f64::INFINITY) else {
                        return none;
                    };
                    let p = r * hit.t;
                    let rho = options.albedo.unwrap_or_else(|| scene.albedo.at(&p)).max(0.0);
                    let base = options.gain * rho * options.ambient;
                    let unlit = (p.z as f32, p.into(), [f64::NAN; 2], 0.0, base);
                    let Some((u, v)) = proj.project(rig.pose.apply(p.into())) else {
                        return unlit;
                    };
                    if !(u >= -0.5 && u <= pw - 0.5 && v >= -0.5 && v <= ph - 0.5) {
                        return unlit;
                    }
                    let to_proj = centre - p;
                    let dist = to_proj.norm();
                    let cos_i = hit.normal.dot(&to_proj) / dist;
                    if cos_i <= 0.0 || scene.occluded(&p, &centre, 1e-4) {
                        return unlit;
                    }
                    let light = options.gain * rho * cos_i * (d_ref / dist).powi(2);
                    (p.z as f32, p.into(), [u, v], light, base)
                })
                .collect()
        })
        .collect();
    let mut g = Geometry {
        depth: Vec::with_capacity(w * h),
        point: Vec::with_capacity(w * h),
        proj: Vec::with_capacity(w * h),
        footprint: Vec::new(),
        light: Vec::with_capacity(w * h),
        base: Vec::with_capacity(w * h),
    };
    for (z, p, uv, light, base) in rows.into_iter().flatten() {
        g.depth.push(z);
        g.point.push(p);
        g.proj.push(uv);
        g.light.push(light);
        g.base.push(base);
    }
    g.footprint = footprints(&g.proj, w, h);
    g
}

/// Each lit pixel's footprint on the projector from its neighbours' projector coordinates:
/// per camera axis the smaller of the forward and backward differences (so a depth edge or
/// shadow on one side does not stretch the footprint across it), 0 without a lit neighbour.
fn footprints(proj: &[[f64; 2]], w: usize, h: usize) -> Vec<[f64; 4]> {
    let diff = |i: usize, j: Option<usize>, forward: bool| -> Option<[f64; 2]> {
        let j = j?;
        let (a, b) = (proj[i], proj[j]);
        if !(a[0].is_finite() && b[0].is_finite()) {
            return None;
        }
        let d = [b[0] - a[0], b[1] - a[1]];
        Some(if forward { d } else { [-d[0], -d[1]] })
    };
    let pick = |f: Option<[f64; 2]>, b: Option<[f64; 2]>| -> [f64; 2] {
        match (f, b) {
            (Some(f), Some(b)) => {
                if f[0].hypot(f[1]) <= b[0].hypot(b[1]) {
                    f
                } else {
                    b
                }
            }
            (Some(d), None) | (None, Some(d)) => d,
            (None, None) => [0.0; 2],
        }
    };
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            if !proj[i][0].is_finite() {
                return [0.0; 4];
            }
            let (x, y) = (i % w, i / w);
            let dx = pick(
                diff(i, (x + 1 < w).then(|| i + 1), true),
                diff(i, (x > 0).then(|| i - 1), false),
            );
            let dy = pick(
                diff(i, (y + 1 < h).then(|| i + w), true),
                diff(i, (y > 0).then(|| i - w), false),
            );
            [dx[0], dy[0], dx[1], dy[1]]
        })
        .collect()
}

/// First-harmonic amplitude of the light `drive(φ)^γ` over one period of the analytic pattern
/// (0.5 for an uncompensated pattern and γ = 1), by a 4096-point sum.
fn first_harmonic(set: &PatternSet, gamma: f64) -> f64 {
    let n = 4096;
    let comp = set.gamma.filter(|&g| g != 1.0);
    let (mut c, mut s) = (0.0, 0.0);
    for i in 0..n {
        let phi = std::f64::consts::TAU * i as f64 / n as f64;
        let mut d = 0.5 + 0.5 * phi.cos();
        if let Some(g) = comp {
            d = d.powf(1.0 / g);
        }
        let light = d.powf(gamma);
        c += light * phi.cos();
        s += light * phi.sin();
    }
    2.0 * (c * c + s * s).sqrt() / n as f64
}

/// Separable Gaussian blur with clamped edges.
pub(crate) fn gaussian_blur(img: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> =
        (-radius..=radius).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp() as f32).collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    let clamp = |i: isize, n: usize| i.clamp(0, n as isize - 1) as usize;
    let mut tmp = vec![0f32; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let row = &img[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            *o = kernel
                .iter()
                .enumerate()
                .map(|(j, k)| k * row[clamp(x as isize + j as isize - radius, w)])
                .sum();
        }
    });
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, o)| {
        for (j, k) in kernel.iter().enumerate() {
            let src = &tmp[clamp(y as isize + j as isize - radius, h) * w..][..w];
            for (a, &b) in o.iter_mut().zip(src) {
                *a += k * b;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneKind;
    use crate::setup::{REFERENCE_DISTANCE_MM, default_rig};

    fn sim(kind: SceneKind, options: SimOptions) -> Simulator {
        let scene = Scene::builtin(kind, REFERENCE_DISTANCE_MM);
        Simulator::new(scene, default_rig(320, 256), PatternSet::default(), options).unwrap()
    }

    /// The N-step wrapped phase (the pattern formula), restated.
    fn wrapped(frames: &[Grid<u8>], i: usize, n: usize) -> f64 {
        let (mut s, mut c) = (0.0, 0.0);
        for (k, f) in frames.iter().enumerate() {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            s += f64::from(f.data[i]) * a.sin();
            c += f64::from(f.data[i]) * a.cos();
        }
        (-s).atan2(c)
    }

    fn wrap(x: f64) -> f64 {
        (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }

    #[test]
    fn noiseless_frames_carry_the_true_phase_and_modulation() {
        let s = sim(SceneKind::Sphere, SimOptions { noise_sigma: 0.0, ..Default::default() });
        let truth = s.truth();
        let frames: Vec<_> = (0..4).map(|i| s.render(i)).collect();
        let (mut n, mut worst, mut bs) = (0, 0.0f64, Vec::new());
        for i in 0..truth.projector_x.len() {
            let x = truth.projector_x[i];
            if !x.is_finite() {
                continue;
            }
            let want = std::f64::consts::TAU * 73.0 * x / 912.0;
            let err = wrap(wrapped(&frames, i, 4) - want).abs();
            // 8-bit rounding: σ_q = 1/√12 grey gives ~ (1/√12)·√(2/4)/B rad; bound generously.
            worst = worst.max(err * f64::from(truth.modulation[i]));
            bs.push(truth.modulation[i]);
            n += 1;
        }
        assert!(n > 30_000, "lit pixels {n}");
        assert!(worst < 1.5, "phase error × B {worst}");
        bs.sort_by(f32::total_cmp);
        let (median, hi) = (bs[bs.len() / 2], bs[bs.len() - 1]);
        // B of 60–120 on the objects; it falls to 0 only at grazing incidence.
        assert!(median > 70.0 && hi < 120.0, "B median {median}, max {hi}");
        // Nothing saturates at defaults.
        assert!(frames.iter().all(|f| f.data.iter().all(|&v| v < 255)));
    }

    #[test]
    fn default_exposure_gives_b_60_to_120_without_saturation() {
        for kind in SceneKind::ALL {
            let scene = Scene::builtin(kind, REFERENCE_DISTANCE_MM);
            let opts = SimOptions { noise_sigma: 0.0, ..Default::default() };
            let s =
                Simulator::new(scene, default_rig(160, 128), PatternSet::default(), opts).unwrap();
            let mut b: Vec<f32> =
                s.truth().modulation.into_iter().filter(|b| b.is_finite()).collect();
            b.sort_by(f32::total_cmp);
            let peak = s.render_all().iter().flat_map(|f| f.data.clone()).max().unwrap();
            let (p10, median) = (b[b.len() / 10], b[b.len() / 2]);
            eprintln!(
                "{kind:?}: B p10 {p10} median {median} max {}, peak grey {peak}",
                b[b.len() - 1]
            );
            assert!(p10 > 50.0 && median > 70.0 && b[b.len() - 1] < 125.0, "{kind:?}");
            // Room for ±4σ of the default noise below 255.
            assert!(peak < 245, "{kind:?} peaks at {peak}");
        }
    }

    #[test]
    fn noise_is_seeded_and_has_the_requested_sigma() {
        let opts = SimOptions { noise_sigma: 3.0, seed: 7, ..Default::default() };
        let a = sim(SceneKind::Plane, opts.clone()).render(5);
        let b = sim(SceneKind::Plane, opts.clone()).render(5);
        assert_eq!(a, b);
        let c = sim(SceneKind::Plane, SimOptions { seed: 8, ..opts }).render(5);
        assert_ne!(a, c);
        let clean = sim(SceneKind::Plane, SimOptions { noise_sigma: 0.0, ..Default::default() });
        let clean = clean.render(5);
        let diff: Vec<f64> =
            a.data.iter().zip(&clean.data).map(|(&x, &y)| f64::from(x) - f64::from(y)).collect();
        let mean = diff.iter().sum::<f64>() / diff.len() as f64;
        let var = diff.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / diff.len() as f64;
        // Difference of quantised values: σ² + 2/12 within sampling error.
        assert!(mean.abs() < 0.05 && (var - (9.0 + 1.0 / 6.0)).abs() < 0.3, "{mean} {var}");
    }

    #[test]
    fn first_harmonic_of_gamma() {
        let set = PatternSet::default();
        assert!((first_harmonic(&set, 1.0) - 0.5).abs() < 1e-12);
        // γ = 2: (0.5 + 0.5cos)^2 = 0.375 + 0.5 cos + 0.125 cos 2φ → still 0.5.
        assert!((first_harmonic(&set, 2.0) - 0.5).abs() < 1e-12);
        let comp = PatternSet { gamma: Some(2.2), ..PatternSet::default() };
        assert!((first_harmonic(&comp, 2.2) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn blur_keeps_flat_fields_and_mean() {
        let mut img = vec![10f32; 40 * 30];
        img[15 * 40 + 20] = 1010.0;
        let out = gaussian_blur(&img, 40, 30, 1.5);
        let sum: f32 = out.iter().sum();
        assert!((sum - (10.0 * 1200.0 + 1000.0)).abs() < 0.1);
        assert!(out[0] == 10.0 && out[15 * 40 + 20] < 200.0);
    }

    #[test]
    fn gray_frames_show_the_code_at_the_true_projector_coordinate() {
        let set = PatternSet::default();
        let spec = set.gray_spec(None).unwrap();
        let clean = SimOptions { noise_sigma: 0.0, ..Default::default() };
        for sampling in [Sampling::Analytic, Sampling::Pixels] {
            let s = sim(SceneKind::Sphere, SimOptions { sampling, ..clean.clone() })
                .with_gray(spec.clone())
                .unwrap();
            assert_eq!(s.gray_frame_count(), 16);
            let truth = s.truth();
            let frames: Vec<Grid<u8>> = (0..16).map(|j| s.render_gray(j)).collect();
            let mut checked = 0;
            for i in 0..truth.projector_x.len() {
                let x = truth.projector_x[i];
                if !x.is_finite() || truth.modulation[i] < 20.0 {
                    continue;
                }
                // The projector coordinates the camera pixel sees: a point (analytic), or its
                // footprint's columns (pixels); only bits constant across them are checked.
                let e = match sampling {
                    Sampling::Pixels => {
                        let [ux, uy, ..] = s.geometry.footprint[i];
                        0.5 * (ux.abs() + uy.abs())
                    }
                    Sampling::Analytic => 0.0,
                };
                let span: Vec<f64> = match sampling {
                    Sampling::Pixels => ((x - e).round() as i64..=(x + e).round() as i64)
                        .map(|c| c as f64)
                        .collect(),
                    Sampling::Analytic => vec![x],
                };
                for b in 0..spec.bits {
                    let lit = spec.bit_at(b, span[0], 912);
                    if span.iter().any(|&c| spec.bit_at(b, c, 912) != lit) {
                        continue;
                    }
                    let (on, off) =
                        (frames[2 * b as usize].data[i], frames[2 * b as usize + 1].data[i]);
                    // Lit: ambient + full light; unlit: ambient only (≥ 2B apart).
                    assert_eq!(on > off + 30, lit, "{sampling:?} pixel {i} bit {b}: {on} vs {off}");
                    assert_eq!(
                        off > on + 30,
                        !lit,
                        "{sampling:?} pixel {i} bit {b}: {on} vs {off}"
                    );
                    checked += 1;
                }
            }
            assert!(checked > 150_000, "{sampling:?}: {checked} pixel bits");
        }
    }

    #[test]
    fn gray_frames_have_their_own_noise_and_are_checked() {
        let spec = GraySpec::new(64);
        let noisy = SimOptions { noise_sigma: 3.0, ..Default::default() };
        let a = sim(SceneKind::Plane, noisy.clone()).with_gray(spec.clone()).unwrap();
        let b = sim(SceneKind::Plane, noisy).with_gray(spec.clone()).unwrap();
        assert_eq!(a.render_gray(3), b.render_gray(3));
        let clean = sim(SceneKind::Plane, SimOptions { noise_sigma: 0.0, ..Default::default() })
            .with_gray(spec)
            .unwrap();
        // Noise of Gray frame 0 is not that of fringe frame 0 (streams 12 and 0).
        let residual = |n: &Grid<u8>, c: &Grid<u8>| -> Vec<i16> {
            n.data.iter().zip(&c.data).map(|(&x, &y)| i16::from(x) - i16::from(y)).collect()
        };
        let rg = residual(&a.render_gray(0), &clean.render_gray(0));
        let rf = residual(&a.render(0), &clean.render(0));
        assert!(rg.iter().any(|&v| v != 0));
        let same = rg.iter().zip(&rf).filter(|(x, y)| x == y).count();
        assert!(same < rg.len() / 2, "{same} of {} residuals equal", rg.len());
        let err = sim(SceneKind::Plane, SimOptions::default())
            .with_gray(GraySpec::new(50))
            .unwrap_err()
            .to_string();
        assert!(err.contains("50") && err.contains("[73, 64, 56]"), "{err}");
    }

    /// Pixel sampling: each camera pixel averages the DMD pixels its footprint covers. Where
    /// the footprint lies inside one DMD column the value is that column's; everywhere it lies
    /// between the lightest and darkest columns it touches; and the decoded phase no longer
    /// carries the ±½-column sawtooth of point sampling (RMS 2π·73/912/√12 = 0.145 rad).
    #[test]
    fn pixel_sampling_integrates_the_dmd_pixels_over_the_camera_pixel() {
        let clean =
            SimOptions { noise_sigma: 0.0, sampling: Sampling::Pixels, ..Default::default() };
        // A camera pixel larger than a DMD column (320 wide), and one smaller (1280 wide).
        for (cw, ch, max_rms, min_inside) in [(320, 256, 0.06, 0), (1280, 1024, 0.11, 100_000)] {
            let scene = Scene::builtin(SceneKind::Plane, REFERENCE_DISTANCE_MM);
            let s =
                Simulator::new(scene, default_rig(cw, ch), PatternSet::default(), clean.clone())
                    .unwrap();
            let truth = s.truth();
            let frames: Vec<Grid<u8>> = (0..4).map(|k| s.render(k)).collect();
            let set = PatternSet::default();
            let pattern = set.render(73, 0);
            let g = &s.geometry;
            let (mut inside, mut between, mut sq, mut n) = (0, 0, 0.0, 0);
            for i in 0..truth.projector_x.len() {
                let x = truth.projector_x[i];
                if !x.is_finite() {
                    continue;
                }
                let [ux, uy, ..] = g.footprint[i];
                let e = 0.5 * (ux.abs() + uy.abs());
                assert!(e > 0.1 && e < 3.0, "pixel {i}: footprint half-width {e}");
                let col = |c: f64| f64::from(*pattern.at(c.round().clamp(0.0, 911.0) as usize, 0));
                let value = f64::from(frames[0].data[i]);
                let grey = |pv: f64| g.base[i] + g.light[i] * pv / 255.0;
                if (x - x.round()).abs() + e < 0.49 {
                    // (Rounded from an f32 sum: a hair more than ½ grey.)
                    assert!((value - grey(col(x))).abs() <= 0.501, "pixel {i}: {value}");
                    inside += 1;
                }
                let (lo, hi) = ((x - e).round() as i64, (x + e).round() as i64);
                let vals: Vec<f64> = (lo..=hi).map(|c| grey(col(c as f64))).collect();
                let (mn, mx) =
                    vals.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
                assert!(value >= mn - 0.501 && value <= mx + 0.501, "pixel {i}: {value}");
                between += 1;
                let want = std::f64::consts::TAU * 73.0 * x / 912.0;
                let err = wrap(wrapped(&frames, i, 4) - want);
                sq += err * err;
                n += 1;
            }
            let rms = (sq / n as f64).sqrt();
            eprintln!(
                "{cw}x{ch}: {inside} inside one column, {between} checked, phase RMS {rms:.4}"
            );
            assert!(inside >= min_inside && between > 30_000, "{cw}: {inside} / {between}");
            assert!(rms < max_rms, "{cw}: phase RMS {rms}: the footprint does not average columns");
        }
    }
}
