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
//! FTP with a temporal unwrapping method; phase shifting with fewer than 3 steps; option values
//! outside their limits ([`crate::suite::SuiteOptions::check`]).
//!
//! # Adding an unwrapping method
//! One variant of [`Unwrap`] (with its name), its arm in [`Plan::resolve`]'s table of what
//! it needs, and its decoder in a module of its own called from [`Plan::run`].

use std::path::Path;

use crate::capture::CaptureSpec;
use crate::error::ReconError;
use crate::pipeline::{
    self, Capture, DecodeResult, Progress, ReconstructOptions, ReconstructSummary,
};
use crate::suite::{self, Spatial, SuiteOptions, Temporal};
use crate::unwrap::{Scheme, UnwrapMethod};

/// Phase retrieval method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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

/// Unwrapping method: temporal (several frequencies or Gray code) or spatial (one map).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Unwrap {
    /// Chosen from the capture (see the module docs).
    #[default]
    Auto,
    /// Multi-frequency heterodyne (paper eqs. 16–25).
    Heterodyne,
    /// Hierarchical from the unit frequency.
    Hierarchical,
    /// Fused maximum likelihood over every frequency ([`crate::fused`]).
    Fused,
    /// Number-theoretic lookup for coprime sets ([`crate::number_theory`]).
    NumberTheoretic,
    /// Gray code + phase shift ([`crate::graycode`]).
    Gray,
    /// Spatial least squares ([`crate::spatial`]); relative phase.
    LeastSquares,
    /// Spatial quality-guided ([`crate::spatial`]); relative phase.
    Quality,
}

impl Unwrap {
    /// The name used in `reconstruction.json` (and on the command line).
    pub fn name(self) -> &'static str {
        match self {
            Unwrap::Auto => "auto",
            Unwrap::Heterodyne => "heterodyne",
            Unwrap::Hierarchical => "hierarchical",
            Unwrap::Fused => "fused",
            Unwrap::NumberTheoretic => "number-theoretic",
            Unwrap::Gray => "gray",
            Unwrap::LeastSquares => "least-squares",
            Unwrap::Quality => "quality",
        }
    }

    /// True for the spatial methods, whose phase is fixed only up to a constant `2πk`.
    pub fn is_spatial(self) -> bool {
        matches!(self, Unwrap::LeastSquares | Unwrap::Quality)
    }

    fn spatial(self) -> Spatial {
        if self == Unwrap::Quality { Spatial::Quality } else { Spatial::LeastSquares }
    }
}

impl std::fmt::Display for Unwrap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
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
    /// A numeric option is outside its limits.
    #[error("{option} must be {limit} (got {value})")]
    OutOfRange {
        /// The option, in the library's words (`noise_sigma`, `min_confidence`).
        option: &'static str,
        /// The value given.
        value: f32,
        /// The limit, as a phrase.
        limit: &'static str,
    },
}

impl PlanError {
    /// The request field the error is about (`method`, `unwrap`, `noise_sigma`, ...), for
    /// callers that name it in their own terms (a command-line flag, a form field).
    pub fn option(&self) -> &'static str {
        match self {
            PlanError::FtpNeedsSpatial { .. } => "unwrap",
            PlanError::TooFewSteps { .. } => "method",
            PlanError::OutOfRange { option, .. } => option,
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
    /// FTP, fused, Gray code, gamma, filter and reference-plane options (its `spatial` field
    /// is set by the plan).
    pub suite: SuiteOptions,
}

impl Request {
    /// True when an option that only the general decoders implement is asked for.
    fn needs_general_decoder(&self) -> bool {
        self.suite.gamma_correct
            || self.suite.phase_filter.is_some()
            || self.suite.reference_plane
            || self.suite.frame.is_some()
    }
}

/// Which decoder runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    /// The streaming phase-shift decoder with heterodyne/hierarchical unwrapping.
    Streaming(UnwrapMethod),
    /// Phase shifting and a temporal method of the suite.
    Temporal(Temporal),
    /// Phase shifting of the highest frequency, then spatial unwrapping.
    PhaseShiftSpatial,
    /// FTP, then spatial unwrapping.
    Ftp,
}

/// A resolved request: the concrete method and unwrapping, ready to run on its capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The method that runs (never `Auto`).
    pub method: Method,
    /// The unwrapping that runs (never `Auto`).
    pub unwrap: Unwrap,
    route: Route,
    request: Request,
}

impl Plan {
    /// Resolves `request` for a capture described by `spec` (`gray`: its `capture.toml` has a
    /// `[gray]` table, see [`suite::has_gray`]).
    pub fn resolve(spec: &CaptureSpec, gray: bool, request: Request) -> Result<Plan, ReconError> {
        check(&request.suite)?;
        let steps = spec.pattern.steps;
        let freqs = &spec.pattern.frequencies;
        let ftp = match request.method {
            Method::Ftp => true,
            Method::PhaseShift => false,
            Method::Auto => steps == 1 || request.suite.frame.is_some(),
        };
        if ftp {
            let unwrap = match request.unwrap {
                Unwrap::Auto => Unwrap::LeastSquares,
                u if u.is_spatial() => u,
                u => return Err(PlanError::FtpNeedsSpatial { unwrap: u }.into()),
            };
            return Ok(Plan::new(Method::Ftp, unwrap, Route::Ftp, request));
        }
        if steps < 3 {
            return Err(PlanError::TooFewSteps { steps }.into());
        }
        let unwrap = match request.unwrap {
            Unwrap::Auto if gray => Unwrap::Gray,
            // One frequency of several periods: only spatial unwrapping orders its fringes.
            Unwrap::Auto if freqs.len() == 1 && freqs[0] > 1 => Unwrap::Quality,
            Unwrap::Auto => match Scheme::plan(freqs, UnwrapMethod::Auto) {
                Ok(s) if s.method_name() == "hierarchical" => Unwrap::Hierarchical,
                Ok(_) => Unwrap::Heterodyne,
                Err(_) => Unwrap::Fused,
            },
            u => u,
        };
        let route = match unwrap {
            Unwrap::Heterodyne | Unwrap::Hierarchical => {
                let m = if unwrap == Unwrap::Heterodyne {
                    UnwrapMethod::Heterodyne
                } else {
                    UnwrapMethod::Hierarchical
                };
                // The streaming decoder needs a set its own `auto` plans, and none of the
                // general decoders' options.
                if !gray
                    && !request.needs_general_decoder()
                    && Scheme::plan(freqs, UnwrapMethod::Auto).is_ok()
                {
                    Route::Streaming(m)
                } else {
                    Route::Temporal(Temporal::Foundation(m))
                }
            }
            Unwrap::Fused => Route::Temporal(Temporal::Fused),
            Unwrap::NumberTheoretic => Route::Temporal(Temporal::NumberTheoretic),
            Unwrap::Gray => Route::Temporal(Temporal::Gray),
            _ => Route::PhaseShiftSpatial,
        };
        Ok(Plan::new(Method::PhaseShift, unwrap, route, request))
    }

    fn new(method: Method, unwrap: Unwrap, route: Route, mut request: Request) -> Plan {
        request.suite.spatial = unwrap.spatial();
        if let Route::Streaming(m) = route {
            request.options.unwrap = m;
        }
        Plan { method, unwrap, route, request }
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
        let (opts, s) = (&self.request.options, &self.request.suite);
        if let Route::Streaming(_) = self.route {
            return pipeline::decode_phase_shift(capture, opts, progress);
        }
        progress.stage("decoding", 1);
        let result = match self.route {
            Route::Temporal(t) => suite::decode_temporal(capture, opts, s, t)?,
            Route::PhaseShiftSpatial => suite::decode_phase_shift_spatial(capture, opts, s)?,
            Route::Ftp | Route::Streaming(_) => suite::decode_ftp(capture, opts, s)?,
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

/// Checks the numeric options before anything is loaded.
pub(crate) fn check(s: &SuiteOptions) -> Result<(), PlanError> {
    if let Some(v) = s.noise_sigma
        && !(v.is_finite() && v > 0.0)
    {
        return Err(PlanError::OutOfRange {
            option: "noise_sigma",
            value: v,
            limit: "a positive number of grey levels",
        });
    }
    // A negative threshold would accept every pixel: no test at all.
    if let Some(v) = s.min_confidence
        && !(v.is_finite() && v >= 0.0)
    {
        return Err(PlanError::OutOfRange {
            option: "min_confidence",
            value: v,
            limit: "a finite number >= 0 (0 keeps every pixel)",
        });
    }
    Ok(())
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
    let plan = Plan::resolve(&spec, suite::has_gray(dir), request)?;
    let capture = pipeline::load_capture_for(dir, &plan.request.options, progress)?;
    plan.run(&capture, out, progress)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::{ImagesSpec, Orientation, PatternSpec};

    fn spec(steps: u32, frequencies: &[u32]) -> CaptureSpec {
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
        Plan::resolve(&spec(steps, f), gray, r)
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
    fn the_streaming_decoder_runs_only_without_general_options() {
        let p = resolve(4, &[73, 64, 56], false, Method::Auto, Unwrap::Auto).unwrap();
        assert_eq!(p.route, Route::Streaming(UnwrapMethod::Heterodyne));
        let mut r = Request::default();
        r.suite.gamma_correct = true;
        let p = Plan::resolve(&spec(4, &[73, 64, 56]), false, r).unwrap();
        assert_eq!(p.route, Route::Temporal(Temporal::Foundation(UnwrapMethod::Heterodyne)));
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
        let e = Plan::resolve(&spec(4, &[73, 64, 56]), false, r).unwrap_err();
        assert!(e.to_string().contains("noise_sigma") && e.to_string().contains("-1"), "{e}");
    }
}
