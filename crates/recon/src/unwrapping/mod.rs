//! Unwrapping methods: one [`Unwrap`] vocabulary, and one module per method.
//!
//! Each method is a value implementing [`Temporal`] (it orders the fringes of several
//! wrapped phases, or of one phase and Gray code) or [`Spatial`] (it unwraps one wrapped map,
//! fixing the phase only up to a constant `2πk`). [`Unwrap::method`] is the one table from
//! the vocabulary to the implementations: [`crate::plan`] resolves, checks and dispatches
//! through it and never names a method's decoder.
//!
//! # Adding an unwrapping method
//! 1. A variant of [`Unwrap`] here, with its name in [`Unwrap::name`] and its value in
//!    [`Unwrap::method`] (and in [`Unwrap::ALL`]).
//! 2. A module of its own in this folder (declared below) with a type implementing
//!    [`Temporal`] or [`Spatial`]: its capture check (`check`) and its decoder.
//!
//! Nothing else changes: the plan, the decoders in [`crate::methods`] and the writer of the
//! output folder are the same for every method.

mod fused;
mod gray;
mod least_squares;
mod number_theoretic;
mod quality;
mod scheme;

use crate::capture::CaptureSpec;
use crate::decode::Decoded;
use crate::error::ReconError;
use crate::methods::stage::Wrapped;
use crate::pipeline::{Capture, DecodeResult, ReconstructOptions};
use crate::plan::{PlanError, SuiteOptions};

/// Unwrapping method: temporal (several frequencies or Gray code) or spatial (one map).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Unwrap {
    /// Chosen from the capture (see [`crate::plan`]).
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

/// What a method is: the decoder the plan runs for it.
#[derive(Clone, Copy)]
pub(crate) enum Kind {
    /// Orders fringes over time (several frequencies, or Gray code).
    Temporal(&'static dyn Temporal),
    /// Unwraps one map in space.
    Spatial(&'static dyn Spatial),
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for Unwrap {
    fn value_variants<'a>() -> &'a [Self] {
        &Unwrap::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.help()))
    }
}

impl Unwrap {
    /// Every method, `Auto` first.
    pub const ALL: [Unwrap; 8] = [
        Unwrap::Auto,
        Unwrap::Heterodyne,
        Unwrap::Hierarchical,
        Unwrap::Fused,
        Unwrap::NumberTheoretic,
        Unwrap::Gray,
        Unwrap::LeastSquares,
        Unwrap::Quality,
    ];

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

    /// The method's decoder (`None` for `Auto`, which the plan resolves first).
    pub(crate) fn method(self) -> Option<Kind> {
        Some(match self {
            Unwrap::Auto => return None,
            Unwrap::Heterodyne => Kind::Temporal(&scheme::HETERODYNE),
            Unwrap::Hierarchical => Kind::Temporal(&scheme::HIERARCHICAL),
            Unwrap::Fused => Kind::Temporal(&fused::Fused),
            Unwrap::NumberTheoretic => Kind::Temporal(&number_theoretic::NumberTheoretic),
            Unwrap::Gray => Kind::Temporal(&gray::Gray),
            Unwrap::LeastSquares => Kind::Spatial(&least_squares::LeastSquares),
            Unwrap::Quality => Kind::Spatial(&quality::Quality),
        })
    }

    /// True for the spatial methods, whose phase is fixed only up to a constant `2πk`.
    pub fn is_spatial(self) -> bool {
        matches!(self.method(), Some(Kind::Spatial(_)))
    }

    /// The method of a name ([`Unwrap::name`]), if any.
    pub fn from_name(name: &str) -> Option<Unwrap> {
        Unwrap::ALL.into_iter().find(|u| u.name() == name)
    }

    /// One line on what the method does and needs (command-line help, the studio).
    pub fn help(self) -> &'static str {
        match self {
            Unwrap::Auto => {
                "Gray code when the capture has a [gray] table; quality-guided spatial \
                 unwrapping for a single frequency of several periods; else hierarchical when \
                 the set contains frequency 1, heterodyne when it plans, fused otherwise"
            }
            Unwrap::Heterodyne => "Multi-frequency heterodyne (paper eqs. 16–25), e.g. 73/64/56",
            Unwrap::Hierarchical => "Hierarchical from a unit frequency, e.g. 1/4/16/64",
            Unwrap::Fused => {
                "Fused maximum likelihood over every frequency, with per-pixel order confidence"
            }
            Unwrap::NumberTheoretic => {
                "Number-theoretic (CRT lookup) for frequencies coprime with the highest"
            }
            Unwrap::Gray => {
                "Gray code + phase shift (needs the [gray] table of `fringe patterns --gray`)"
            }
            Unwrap::LeastSquares => {
                "Spatial least squares (FTP, or the highest frequency of a phase-shift capture): \
                 DCT Poisson solver, modulation-weighted PCG with a mask. Relative phase (up to 2πk)"
            }
            Unwrap::Quality => {
                "Spatial quality-guided reliability sorting (FTP, or the highest frequency of a \
                 phase-shift capture). Relative phase (up to 2πk)"
            }
        }
    }
}

impl std::str::FromStr for Unwrap {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Unwrap::from_name(s).ok_or_else(|| {
            let names: Vec<&str> = Unwrap::ALL.iter().map(|u| u.name()).collect();
            format!("unknown unwrapping method '{s}' (one of {})", names.join(", "))
        })
    }
}

impl serde::Serialize for Unwrap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Unwrap {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

impl std::fmt::Display for Unwrap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a decoder is given: the loaded capture and the resolved request.
#[derive(Clone, Copy)]
pub(crate) struct Context<'a> {
    /// The capture.
    pub capture: &'a Capture,
    /// Thresholds and outputs.
    pub opts: &'a ReconstructOptions,
    /// Method options.
    pub suite: &'a SuiteOptions,
}

/// A temporal method's result: the absolute phase and its fringe orders.
pub(crate) struct Orders {
    /// Absolute phase of `frequency` (NaN where invalid).
    pub phase: Vec<f32>,
    /// Fringe order per pixel (intermediate map).
    pub order: Vec<f32>,
    /// Order confidence per pixel (intermediate map).
    pub confidence: Vec<f32>,
    /// Validity after the method's own tests.
    pub valid: Vec<bool>,
    /// The frequency whose phase `phase` is.
    pub frequency: u32,
    /// The manifest's `unwrap` (the scheme a method resolved to, e.g. `hierarchical`).
    pub unwrap: &'static str,
}

/// The wrapped stage of a temporal decode.
pub(crate) struct Stage {
    /// Wrapped phases, modulation, validity and background.
    pub wrapped: Wrapped,
    /// Pixels that passed the modulation and saturation tests.
    pub nvalid: usize,
    /// The fused orders and confidence summary, when the stage computed them in its pass.
    pub streamed: Option<(Orders, crate::fused::ConfidenceSummary)>,
}

/// A temporal unwrapping method.
pub(crate) trait Temporal: Sync {
    /// The name in messages and panel titles.
    fn name(&self) -> &'static str;

    /// Refuses a capture the method cannot decode, before anything is loaded.
    fn check(&self, _spec: &CaptureSpec) -> Result<(), PlanError> {
        Ok(())
    }

    /// A complete decode of its own for this request (a streaming decoder), if the method has
    /// one; `None` runs the general decoder ([`crate::methods::temporal`]).
    fn direct(&self, _ctx: &Context<'_>) -> Option<Result<DecodeResult, ReconError>> {
        None
    }

    /// The wrapped stage (a method that orders the fringes in the same pass, as fused does,
    /// keeps its result in [`Stage::streamed`]).
    fn stage(&self, ctx: &Context<'_>) -> Result<Stage, ReconError> {
        let wrapped = crate::methods::stage::wrapped_stage(ctx.capture, ctx.opts)?;
        let nvalid = wrapped.valid.iter().filter(|&&v| v).count();
        Ok(Stage { wrapped, nvalid, streamed: None })
    }

    /// Orders the fringes of the wrapped stage `st` (after gamma correction, when asked for);
    /// adds its warnings and manifest entries.
    fn orders(
        &self,
        ctx: &Context<'_>,
        st: &mut Stage,
        warnings: &mut Vec<String>,
        entries: &mut crate::manifest::Entries,
    ) -> Result<Orders, ReconError>;

    /// Title of the confidence panel.
    fn confidence_title(&self) -> String {
        format!("Fringe-order confidence ({})", self.name())
    }
}

/// A spatial unwrapping method.
pub(crate) trait Spatial: Sync {
    /// The name in the manifest.
    fn name(&self) -> &'static str;

    /// Unwraps `wrapped` (NaN outside `valid`), with the modulation as a quality or weight.
    fn unwrap(
        &self,
        wrapped: &[f32],
        modulation: &[f32],
        valid: &[bool],
        w: usize,
        h: usize,
    ) -> Result<Vec<f32>, ReconError>;
}

/// The decoded maps of a result, for decoders that assemble one.
pub(crate) fn decoded(
    w: usize,
    h: usize,
    phase: Vec<f32>,
    modulation: Vec<f32>,
    valid: &[bool],
) -> Decoded {
    let mask = valid.iter().map(|&v| if v { 255 } else { 0 }).collect();
    Decoded { width: w, height: h, phase, modulation, mask }
}
