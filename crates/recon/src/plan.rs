//! One reconstruction plan: what runs on a capture, decided in one place.
//!
//! A caller (the command line, a scan, the studio, a test) fills a [`Request`] — phase
//! retrieval [`Method`], [`Unwrap`]ping method and options, `Auto` by default — and
//! [`Plan::resolve`] turns it, together with the capture's description, into a [`Plan`] whose
//! method and unwrapping are concrete, or refuses it with a [`PlanError`] naming the option.
//! [`Plan::run`] then decodes a loaded capture and writes the output folder;
//! [`reconstruct`] does all three steps for a capture folder.
//!
//! # The `auto` policy
//! * Method: FTP when the capture has one step (or an FTP frame is asked for), else N-step
//!   phase shifting.
//! * Unwrapping of a phase-shift capture: Gray code when `capture.toml` has a `[gray]` table;
//!   quality-guided spatial unwrapping for a single frequency of several periods; else
//!   hierarchical when the set contains frequency 1, heterodyne when its beats reach 1, fused
//!   maximum likelihood otherwise.
//! * Unwrapping of FTP: least squares (FTP has one frame, so only spatial methods apply).
//!
//! # Refused combinations
//! FTP with a temporal unwrapping method; phase shifting with fewer than 3 steps; a method the
//! capture cannot feed (Gray code without a `[gray]` table); option values outside their
//! limits ([`SuiteOptions::check`]); an FTP frame outside the capture.
//!
//! # Adding an unwrapping method
//! Files a new method needs, and nothing else:
//! 1. `crates/recon/src/unwrapping/mod.rs`: a variant of [`Unwrap`], its name and its value in
//!    the table `Unwrap::method` (and in `Unwrap::ALL`), and the `mod` line of its module.
//! 2. `crates/recon/src/unwrapping/<method>.rs`: a type implementing the `Temporal` or
//!    `Spatial` trait of [`crate::unwrapping`] — its capture check and its decoder.
//!
//! [`Plan::resolve`] and [`Plan::decode`] dispatch through that table and need no new arm.

use std::path::Path;

use crate::capture::CaptureSpec;
use crate::error::ReconError;
use crate::filters::Filter;
use crate::ftp::{FtpParams, ZeroOrder};
use crate::methods;
use crate::pipeline::{
    self, Capture, DecodeResult, Progress, ReconstructOptions, ReconstructSummary,
};
use crate::unwrap::{Scheme, UnwrapMethod};
pub use crate::unwrapping::Unwrap;
use crate::unwrapping::{Context, Kind};

/// Phase retrieval method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum Method {
    /// FTP when the capture has one step, else phase shifting.
    #[default]
    Auto,
    /// N-step phase shifting (paper eq. 10).
    PhaseShift,
    /// Fourier transform profilometry on one frame (paper §2.2.1).
    Ftp,
}

impl Method {
    /// The name used in `reconstruction.json` (and on the command line).
    pub fn name(self) -> &'static str {
        match self {
            Method::Auto => "auto",
            Method::PhaseShift => "phase-shift",
            Method::Ftp => "ftp",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A combination of request and capture that cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// FTP decodes one frame, so only spatial unwrapping applies.
    #[error(
        "method ftp decodes one frame, so it needs spatial unwrapping (least-squares or \
         quality), not {unwrap}"
    )]
    FtpNeedsSpatial {
        /// The temporal method asked for.
        unwrap: Unwrap,
    },
    /// Phase shifting needs at least three steps.
    #[error("phase shifting needs steps >= 3 (the capture has {steps}); use method ftp")]
    TooFewSteps {
        /// The capture's steps.
        steps: u32,
    },
    /// Gray-code unwrapping needs the code frames.
    #[error(
        "unwrap method gray needs a [gray] table in capture.toml (fringe patterns --gray writes \
         it)"
    )]
    NoGrayTable,
    /// Reference-plane heights need the model's parameters.
    #[error(
        "reference-plane heights need a rig.toml with a [reference_plane] table (distance_mm, \
         baseline_mm, pitch_mm)"
    )]
    NoReferencePlane,
    /// A frame index outside the capture (or the FTP frame itself as its second frame).
    #[error(
        "{option} {index} must be another frame of the capture, which has {frames} (0..{last})",
        last = frames.saturating_sub(1)
    )]
    FrameOutOfRange {
        /// `frame` or `second_frame`.
        option: &'static str,
        /// The index given.
        index: usize,
        /// Frames in the capture.
        frames: usize,
    },
    /// More frequencies than the decoder holds.
    #[error("at most {max} frequencies are supported (the capture has {count})")]
    TooManyFrequencies {
        /// The capture's frequencies.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// An option the resolved method does not use (it would be ignored silently).
    #[error("{option} is not used by {used_by}: {hint}")]
    NotUsed {
        /// The option, in the library's words.
        option: &'static str,
        /// The method and unwrapping that run (`phase-shift with heterodyne unwrapping`).
        used_by: String,
        /// Which methods use it.
        hint: &'static str,
    },
    /// A numeric option is outside its limits.
    #[error("{option} must be {limit} (got {value})")]
    OutOfRange {
        /// The option, in the library's words (`noise_sigma`, `min_confidence`).
        option: &'static str,
        /// The value given.
        value: f64,
        /// The limit, as a phrase.
        limit: &'static str,
    },
}

impl PlanError {
    /// The request field the error is about (`method`, `unwrap`, `noise_sigma`, ...), for
    /// callers that name it in their own terms (a command-line flag, a form field).
    pub fn option(&self) -> &'static str {
        match self {
            PlanError::FtpNeedsSpatial { .. } | PlanError::NoGrayTable => "unwrap",
            PlanError::TooFewSteps { .. } | PlanError::TooManyFrequencies { .. } => "method",
            PlanError::NoReferencePlane => "reference_plane",
            PlanError::FrameOutOfRange { option, .. }
            | PlanError::OutOfRange { option, .. }
            | PlanError::NotUsed { option, .. } => option,
        }
    }
}

/// What a caller asks for. `Request::default()` is the `auto` reconstruction.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub struct Request {
    /// Phase retrieval method.
    pub method: Method,
    /// Unwrapping method.
    pub unwrap: Unwrap,
    /// Thresholds, outputs and calibration (its `unwrap` field is set by the plan).
    pub options: ReconstructOptions,
    /// FTP, fused, Gray code, gamma, filter and reference-plane options.
    pub suite: SuiteOptions,
}

/// Options of the method decoders (beyond [`ReconstructOptions`]): FTP, fused, Gray code,
/// gamma, filters and reference-plane heights.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub struct SuiteOptions {
    /// FTP: frame index in `images.files` (default 0).
    pub frame: Option<usize>,
    /// FTP: a second frame cancelling the zero order.
    pub second_frame: Option<(usize, ZeroOrder)>,
    /// FTP parameters (window shape, centre, radius...).
    pub ftp: FtpParams,
    /// Fused: camera noise σ in grey levels if known (else estimated).
    pub noise_sigma: Option<f32>,
    /// Minimum confidence: 0..1 for number-theoretic and Gray code (`None`: 0.3); for fused a
    /// floor on the log-likelihood ratio (nats) on top of `max_wrong_rate` (`None`: no floor).
    pub min_confidence: Option<f32>,
    /// Fused: the largest expected share of wrong fringe orders among the kept pixels; the
    /// most doubtful pixels are masked until it is met (`None`:
    /// [`crate::fused::DEFAULT_MAX_WRONG_RATE`]).
    pub max_wrong_rate: Option<f64>,
    /// Estimate the gamma from the harmonics and remove the ripple.
    pub gamma_correct: bool,
    /// Noise filter on the phase (through sin/cos).
    pub phase_filter: Option<Filter>,
    /// Noise filter on the reference-plane heights.
    pub height_filter: Option<Filter>,
    /// Subtract the reference plane (fitted plane of the phase) and compute heights with the
    /// rig's `[reference_plane]` model.
    pub reference_plane: bool,
}

impl SuiteOptions {
    /// Checks the numeric options: `noise_sigma` finite and > 0, `max_wrong_rate` in (0, 1),
    /// `min_confidence` finite and at least 0 (a negative threshold would accept every pixel:
    /// no test at all).
    pub fn check(&self) -> Result<(), PlanError> {
        if let Some(v) = self.noise_sigma
            && !(v.is_finite() && v > 0.0)
        {
            return Err(PlanError::OutOfRange {
                option: "noise_sigma",
                value: v.into(),
                limit: "a positive number of grey levels",
            });
        }
        if let Some(v) = self.min_confidence
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(PlanError::OutOfRange {
                option: "min_confidence",
                value: v.into(),
                limit: "a finite number >= 0 (0 keeps every pixel)",
            });
        }
        if let Some(v) = self.max_wrong_rate
            && !(v > 0.0 && v < 1.0)
        {
            return Err(PlanError::OutOfRange {
                option: "max_wrong_rate",
                value: v,
                limit: "a share of pixels above 0 and below 1 (e.g. 1e-4)",
            });
        }
        Ok(())
    }
}

/// A resolved request: the concrete method and unwrapping, ready to run on its capture.
#[derive(Clone)]
pub struct Plan {
    /// The method that runs (never `Auto`).
    pub method: Method,
    /// The unwrapping that runs (never `Auto`).
    pub unwrap: Unwrap,
    kind: Kind,
    request: Request,
}

impl std::fmt::Debug for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plan")
            .field("method", &self.method)
            .field("unwrap", &self.unwrap)
            .field("request", &self.request)
            .finish()
    }
}

impl Plan {
    /// Resolves `request` for a capture described by `spec`.
    pub fn resolve(spec: &CaptureSpec, request: Request) -> Result<Plan, ReconError> {
        request.suite.check()?;
        check_frames(spec, &request.suite)?;
        let steps = spec.pattern.steps;
        let ftp = match request.method {
            Method::Ftp => true,
            Method::PhaseShift => false,
            Method::Auto => steps == 1 || request.suite.frame.is_some(),
        };
        let unwrap = match request.unwrap {
            Unwrap::Auto if ftp => Unwrap::LeastSquares,
            Unwrap::Auto => auto_unwrap(spec),
            u => u,
        };
        let Some(kind) = unwrap.method() else { unreachable!("auto is resolved above") };
        if ftp {
            if !unwrap.is_spatial() {
                return Err(PlanError::FtpNeedsSpatial { unwrap }.into());
            }
            check_used(Method::Ftp, unwrap, &request.suite)?;
            return Ok(Plan { method: Method::Ftp, unwrap, kind, request });
        }
        if steps < 3 {
            return Err(PlanError::TooFewSteps { steps }.into());
        }
        if let Kind::Temporal(t) = kind {
            t.check(spec)?;
        }
        check_used(Method::PhaseShift, unwrap, &request.suite)?;
        Ok(Plan { method: Method::PhaseShift, unwrap, kind, request })
    }

    /// The request this plan resolved.
    pub fn request(&self) -> &Request {
        &self.request
    }

    /// Decodes `capture` (which must be the capture the plan was resolved for).
    pub fn decode(
        &self,
        capture: &Capture,
        progress: &mut dyn Progress,
    ) -> Result<DecodeResult, ReconError> {
        let ctx = Context { capture, opts: &self.request.options, suite: &self.request.suite };
        progress.stage("decoding", 1);
        let result = match (self.method, self.kind) {
            (Method::Ftp, Kind::Spatial(s)) => methods::ftp::decode(&ctx, s)?,
            (_, Kind::Spatial(s)) => methods::spatial::decode(&ctx, s)?,
            (_, Kind::Temporal(t)) => methods::temporal::decode(&ctx, t)?,
        };
        progress.set(1);
        Ok(result)
    }

    /// Decodes `capture` and writes the output folder `out` (manifest last).
    pub fn run(
        &self,
        capture: &Capture,
        out: &Path,
        progress: &mut dyn Progress,
    ) -> Result<ReconstructSummary, ReconError> {
        let start = std::time::Instant::now();
        let result = self.decode(capture, progress)?;
        let decode = start.elapsed().as_secs_f64();
        pipeline::finish_timed(capture, result, out, &self.request.options, progress, decode)
    }
}

/// The `auto` unwrapping of a phase-shift capture (see the module docs).
fn auto_unwrap(spec: &CaptureSpec) -> Unwrap {
    let freqs = &spec.pattern.frequencies;
    if spec.gray.is_some() {
        return Unwrap::Gray;
    }
    // One frequency of several periods: only spatial unwrapping orders its fringes.
    if freqs.len() == 1 && freqs[0] > 1 {
        return Unwrap::Quality;
    }
    match Scheme::plan(freqs, UnwrapMethod::Auto) {
        Ok(s) if s.method_name() == "hierarchical" => Unwrap::Hierarchical,
        Ok(_) => Unwrap::Heterodyne,
        Err(_) => Unwrap::Fused,
    }
}

/// Refuses an option that `method` with `unwrap` would ignore.
fn check_used(method: Method, unwrap: Unwrap, s: &SuiteOptions) -> Result<(), PlanError> {
    let ftp = method == Method::Ftp;
    let fused = unwrap == Unwrap::Fused;
    let confidence = matches!(unwrap, Unwrap::Fused | Unwrap::Gray | Unwrap::NumberTheoretic);
    let unused: [(&'static str, bool, &'static str); 8] = [
        ("noise_sigma", s.noise_sigma.is_some() && !fused, "only fused unwrapping"),
        ("max_wrong_rate", s.max_wrong_rate.is_some() && !fused, "only fused unwrapping"),
        (
            "min_confidence",
            s.min_confidence.is_some() && !confidence,
            "fused, gray and number-theoretic unwrapping",
        ),
        ("frame", s.frame.is_some() && !ftp, "only method ftp"),
        ("second_frame", s.second_frame.is_some() && !ftp, "only method ftp"),
        ("window", s.ftp != crate::ftp::FtpParams::default() && !ftp, "only method ftp"),
        ("gamma_correct", s.gamma_correct && ftp, "phase shifting (ftp decodes one frame)"),
        (
            "height_filter",
            s.height_filter.is_some() && !s.reference_plane,
            "reference-plane heights (reference_plane)",
        ),
    ];
    match unused.into_iter().find(|u| u.1) {
        Some((option, _, hint)) => {
            let used_by = format!("{} with {} unwrapping", method.name(), unwrap.name());
            Err(PlanError::NotUsed { option, used_by, hint })
        }
        None => Ok(()),
    }
}

/// The FTP frame and second frame must be frames of the capture.
fn check_frames(spec: &CaptureSpec, s: &SuiteOptions) -> Result<(), PlanError> {
    let frames = spec.images.files.len();
    let k = s.frame.unwrap_or(0);
    if s.frame.is_some() && k >= frames {
        return Err(PlanError::FrameOutOfRange { option: "frame", index: k, frames });
    }
    match s.second_frame {
        Some((j, _)) if j >= frames || j == k => {
            Err(PlanError::FrameOutOfRange { option: "second_frame", index: j, frames })
        }
        _ => Ok(()),
    }
}

/// Reconstructs the capture folder `dir` into `out`: reads `capture.toml`, resolves `request`,
/// loads and checks every frame (and the rig), decodes and writes.
pub fn reconstruct(
    dir: &Path,
    out: &Path,
    request: Request,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, ReconError> {
    pipeline::check_output(dir, out)?;
    let spec = CaptureSpec::load(dir)?;
    let plan = Plan::resolve(&spec, request)?;
    let capture = pipeline::load_capture_for(dir, &plan.request.options, progress)?;
    plan.run(&capture, out, progress)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::{ImagesSpec, Orientation, PatternSpec};

    fn spec(steps: u32, frequencies: &[u32], gray: bool) -> CaptureSpec {
        CaptureSpec {
            pattern: PatternSpec {
                width: 912,
                height: 1140,
                orientation: Orientation::Vertical,
                steps,
                frequencies: frequencies.to_vec(),
                shift: 1,
                offset: 0.0,
                gamma: None,
            },
            images: ImagesSpec { files: Vec::new() },
            gray: gray.then(|| crate::graycode::GraySpec::new(frequencies[0])),
        }
    }

    fn resolve(
        steps: u32,
        f: &[u32],
        gray: bool,
        m: Method,
        u: Unwrap,
    ) -> Result<Plan, ReconError> {
        let r = Request { method: m, unwrap: u, ..Request::default() };
        Plan::resolve(&spec(steps, f, gray), r)
    }

    fn auto(steps: u32, f: &[u32], gray: bool) -> (Method, Unwrap) {
        let p = resolve(steps, f, gray, Method::Auto, Unwrap::Auto).unwrap();
        (p.method, p.unwrap)
    }

    #[test]
    fn auto_policy() {
        use Method::*;
        assert_eq!(auto(4, &[73, 64, 56], false), (PhaseShift, Unwrap::Heterodyne));
        assert_eq!(auto(4, &[1, 4, 16, 64], false), (PhaseShift, Unwrap::Hierarchical));
        assert_eq!(auto(4, &[73, 64, 56], true), (PhaseShift, Unwrap::Gray));
        assert_eq!(auto(3, &[16], false), (PhaseShift, Unwrap::Quality));
        assert_eq!(auto(3, &[1], false), (PhaseShift, Unwrap::Hierarchical));
        assert_eq!(auto(4, &[71, 67], false), (PhaseShift, Unwrap::Fused));
        assert_eq!(auto(1, &[20], false), (Ftp, Unwrap::LeastSquares));
    }

    #[test]
    fn gray_needs_its_table_and_frames_must_exist() {
        let e = resolve(4, &[16], false, Method::Auto, Unwrap::Gray).unwrap_err();
        assert!(matches!(e, ReconError::Plan(PlanError::NoGrayTable)), "{e}");
        let mut r = Request::default();
        r.suite.frame = Some(3);
        let e = Plan::resolve(&spec(1, &[20], false), r).unwrap_err();
        let ReconError::Plan(p) = &e else { panic!("{e}") };
        assert_eq!(p, &PlanError::FrameOutOfRange { option: "frame", index: 3, frames: 0 });
        assert_eq!(p.option(), "frame");
    }

    #[test]
    fn every_method_has_a_decoder_and_a_name() {
        for u in Unwrap::ALL {
            assert_eq!(Unwrap::from_name(u.name()), Some(u));
            assert_eq!(u.method().is_none(), u == Unwrap::Auto, "{u}");
        }
    }

    #[test]
    fn refused_combinations_name_the_option() {
        for u in [Unwrap::Heterodyne, Unwrap::Fused, Unwrap::Gray, Unwrap::NumberTheoretic] {
            let e = resolve(4, &[73, 64, 56], false, Method::Ftp, u).unwrap_err();
            let ReconError::Plan(p) = &e else { panic!("{e}") };
            assert_eq!(p.option(), "unwrap");
            assert!(e.to_string().contains(u.name()), "{e}");
        }
        let e = resolve(2, &[16], false, Method::PhaseShift, Unwrap::Auto).unwrap_err();
        assert!(matches!(e, ReconError::Plan(PlanError::TooFewSteps { steps: 2 })), "{e}");
        let mut r = Request::default();
        r.suite.noise_sigma = Some(-1.0);
        let e = Plan::resolve(&spec(4, &[73, 64, 56], false), r).unwrap_err();
        assert!(e.to_string().contains("noise_sigma") && e.to_string().contains("-1"), "{e}");
    }
}
