//! What each panel `kind` is: its section of the report, colour map and units, the paper's
//! equation (numbering of `fringe-projection-paper.txt`) and a plain-language caption.
//!
//! Unknown kinds get a generic description, so a new method's intermediates show up without
//! changes here; the manifest's own `title`, `equation`, `units` and `caption` always win.

use fringe_viz::{Colormap, Range};

/// Sections of the report, in teaching order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Section {
    /// Captured frames.
    Frames,
    /// Frequency domain (spectrum, FTP window).
    Spectrum,
    /// Wrapped phase per frequency.
    Wrapped,
    /// Heterodyne beat phases.
    Beats,
    /// Fringe orders and their confidence.
    Orders,
    /// Unwrapped phase.
    Unwrapped,
    /// Modulation, background, mask.
    Quality,
    /// Error against ground truth.
    Error,
    /// Height map.
    Height,
    /// Intermediates of kinds this report does not know.
    Other,
}

impl Section {
    /// All sections in order.
    pub const ALL: [Section; 10] = [
        Section::Frames,
        Section::Spectrum,
        Section::Wrapped,
        Section::Beats,
        Section::Orders,
        Section::Unwrapped,
        Section::Quality,
        Section::Error,
        Section::Height,
        Section::Other,
    ];

    /// HTML anchor.
    pub fn id(self) -> &'static str {
        match self {
            Section::Frames => "frames",
            Section::Spectrum => "spectrum",
            Section::Wrapped => "wrapped",
            Section::Beats => "beats",
            Section::Orders => "orders",
            Section::Unwrapped => "unwrapped",
            Section::Quality => "quality",
            Section::Error => "error",
            Section::Height => "height",
            Section::Other => "other",
        }
    }

    /// Heading.
    pub fn title(self) -> &'static str {
        match self {
            Section::Frames => "Captured frames",
            Section::Spectrum => "Frequency domain: the spectrum",
            Section::Wrapped => "Wrapped phase",
            Section::Beats => "Heterodyne beat phases",
            Section::Orders => "Fringe orders",
            Section::Unwrapped => "Unwrapped (absolute) phase",
            Section::Quality => "Modulation and valid pixels",
            Section::Error => "Error against ground truth",
            Section::Height => "Height map",
            Section::Other => "Other intermediates",
        }
    }
}

/// What the report needs to know about the reconstruction to describe a panel.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// `--method ftp`.
    pub ftp: bool,
    /// Unwrapping method name (`heterodyne`, ...), if known.
    pub unwrap: Option<String>,
    /// Fringe frequencies in capture order.
    pub frequencies: Vec<f64>,
    /// Phase steps per frequency.
    pub steps: Option<u32>,
}

/// The description of one panel kind.
#[derive(Debug, Clone, PartialEq)]
pub struct KindInfo {
    /// Section of the report.
    pub section: Section,
    /// Colour map.
    pub colormap: Colormap,
    /// Value range.
    pub range: Range,
    /// Quantity shown on the colour bar.
    pub label: String,
    /// Units.
    pub units: String,
    /// Title when the manifest gives none.
    pub title: String,
    /// The paper's equation(s).
    pub equation: String,
    /// Plain-language caption.
    pub caption: String,
}

fn fmt_f(f: f64) -> String {
    if f.fract() == 0.0 { format!("{f:.0}") } else { format!("{f}") }
}

/// The number in a name like `wrapped_f73` / `beat_f12`, as text.
fn suffix_after_f(stem: &str) -> Option<&str> {
    let i = stem.rfind("_f")?;
    let s = &stem[i + 2..];
    (!s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric())).then_some(s)
}

/// The beat frequencies of eqs. 19–21 for three frequencies, as a sentence.
fn beat_sentence(f: &[f64]) -> String {
    match f {
        [f1, f2, f3] => {
            let (f12, f23) = (f1 - f2, f2 - f3);
            format!(
                "Here f₁ = {}, f₂ = {}, f₃ = {}: f₁₂ = f₁ − f₂ = {} (eq. 19), f₂₃ = f₂ − f₃ = {} \
                 (eq. 20) and f₁₂₃ = f₁₂ − f₂₃ = {} (eq. 21).",
                fmt_f(*f1),
                fmt_f(*f2),
                fmt_f(*f3),
                fmt_f(f12),
                fmt_f(f23),
                fmt_f(f12 - f23)
            )
        }
        [f1, f2] => format!(
            "Here f₁ = {}, f₂ = {}: the beat is f₁₂ = f₁ − f₂ = {} (eq. 19).",
            fmt_f(*f1),
            fmt_f(*f2),
            fmt_f(f1 - f2)
        ),
        _ => String::new(),
    }
}

/// Describes a panel of `kind` read from `file` (used for names like `wrapped_f73.npy`).
pub fn describe(kind: &str, file: &str, ctx: &Context) -> KindInfo {
    let v = Names {
        pi: std::f32::consts::PI,
        stem: std::path::Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        n: ctx.steps.map_or("N".to_owned(), |n| n.to_string()),
        heterodyne: matches!(ctx.unwrap.as_deref(), None | Some("heterodyne")),
    };
    capture_kind(kind, ctx, &v)
        .or_else(|| phase_kind(kind, ctx, &v))
        .unwrap_or_else(|| map_kind(kind, ctx, &v))
}

/// What the descriptions are written with.
struct Names {
    pi: f32,
    /// The file name without extension.
    stem: String,
    /// The step count, or `N`.
    n: String,
    /// The unwrapping is heterodyne (or unknown).
    heterodyne: bool,
}

/// A description with its section, colour map, range, quantity and units (texts empty).
fn base(section: Section, colormap: Colormap, range: Range, label: &str, units: &str) -> KindInfo {
    KindInfo {
        section,
        colormap,
        range,
        label: label.to_owned(),
        units: units.to_owned(),
        title: String::new(),
        equation: String::new(),
        caption: String::new(),
    }
}

/// Captured frames and spectra.
#[allow(unused_variables)]
fn capture_kind(kind: &str, ctx: &Context, v: &Names) -> Option<KindInfo> {
    let (pi, stem, n, heterodyne) = (v.pi, &v.stem, &v.n, v.heterodyne);
    let info = match kind {
        "frame" => KindInfo {
            title: format!("Captured frame {stem}"),
            equation: if ctx.ftp {
                "eq. 3".into()
            } else {
                "eq. 9 (four-step: eqs. 11–14)".into()
            },
            caption: "What the camera saw: one projected sine pattern. The object bends the \
                      straight fringes, and that bending encodes its height. The brightness \
                      follows I = A + B·cos(φ + δ)."
                .into(),
            ..base(Section::Frames, Colormap::Grey, Range::Auto, "intensity", "grey levels")
        },
        "spectrum" => KindInfo {
            title: "Log-magnitude spectrum".into(),
            equation: "eq. 7 (filtered lobe → eq. 8)".into(),
            caption: "The 2-D Fourier transform of one frame, log scale, zero frequency in the \
                      centre. The central peak is the background A (zero order); the two side \
                      lobes at ±f₀ are the fringes and carry the object's phase (eq. 7). FTP \
                      keeps one side lobe inside the filter window, transforms it back and takes \
                      the angle of the complex result (eq. 8)."
                .into(),
            ..base(Section::Spectrum, Colormap::Inferno, Range::Robust, "log10 |G|", "")
        },
        _ => return None,
    };
    Some(info)
}

/// Phase maps: wrapped, beat, order, confidence, unwrapped.
#[allow(unused_variables)]
fn phase_kind(kind: &str, ctx: &Context, v: &Names) -> Option<KindInfo> {
    let (pi, stem, n, heterodyne) = (v.pi, &v.stem, &v.n, v.heterodyne);
    let info = match kind {
        "wrapped_phase" => {
            let f = suffix_after_f(stem).map(|f| format!(", f = {f}")).unwrap_or_default();
            KindInfo {
                title: format!("Wrapped phase{f}"),
                equation: if ctx.ftp { "eq. 8".into() } else { "eq. 10".into() },
                caption: if ctx.ftp {
                    "The phase of the fringes at every pixel, the angle of the filtered complex \
                     signal (eq. 8). It is only known modulo 2π, so it jumps from +π back to −π \
                     once per fringe. The cyclic colour map has no seam at ±π."
                        .into()
                } else {
                    format!(
                        "The phase of the fringe at every pixel, from the {n} shifted frames of \
                         this frequency: φ̂ = −atan(Σ Iᵢ sin δᵢ / Σ Iᵢ cos δᵢ) (eq. 10). It is only \
                         known modulo 2π, so it jumps from +π back to −π once per fringe: a \
                         sawtooth. The cyclic colour map has no seam at ±π."
                    )
                },
                ..base(
                    Section::Wrapped,
                    Colormap::Cyclic,
                    Range::Fixed(-pi, pi),
                    "wrapped phase",
                    "rad",
                )
            }
        }
        "beat_phase" => {
            let name =
                suffix_after_f(stem).map(|s| format!(" φ̂{}", subscript(s))).unwrap_or_default();
            KindInfo {
                title: format!("Beat phase{name}"),
                equation: "eqs. 16–18 (beat frequencies eqs. 19–21)".into(),
                caption: format!(
                    "Subtracting the wrapped phases of two nearby frequencies (modulo 2π) gives \
                     the phase of a much wider “beat” fringe, of frequency f₁ − f₂ \
                     (eqs. 16–17, 19–20); the beat of two beats is wider still (eqs. 18, 21). \
                     When the last beat has frequency 1 it spans the whole field without a jump \
                     and needs no unwrapping. {} (The paper prints the second case of eqs. 16–18 \
                     as φ̂₂ − φ̂₁ + 2π; it is φ̂₁ − φ̂₂ + 2π, i.e. the difference modulo 2π, and \
                     eq. 18 defines φ̂₁₂₃.)",
                    beat_sentence(&ctx.frequencies)
                ),
                ..base(Section::Beats, Colormap::Cyclic, Range::Fixed(-pi, pi), "beat phase", "rad")
            }
        }
        "fringe_order" => KindInfo {
            title: "Fringe order k".into(),
            equation: if heterodyne {
                "eqs. 22, 24 (k of eq. 15)".into()
            } else {
                "k of eq. 15".into()
            },
            caption: if heterodyne {
                "The integer k that says on which fringe each pixel lies, found by scaling the \
                 coarser unwrapped phase to the finer frequency and rounding: \
                 k = round((f/f_coarse · φ_coarse − φ̂)/2π) (eqs. 22, 24). Each step of the \
                 staircase is one fringe; isolated specks would be wrong orders. (The paper \
                 prints eq. 22 with f₁₂/f₂₃; the ratio that scales φ̂₁₂₃ to f₁₂ is f₁₂/f₁₂₃. Eq. 24 \
                 needs the unwrapped φ₁₂ of eq. 23, not the wrapped φ̂₁₂.)"
                    .into()
            } else {
                "The integer k that says on which fringe each pixel lies (eq. 15: φ = φ̂ + 2πk). \
                 Each step of the staircase is one fringe; isolated specks would be wrong orders."
                    .into()
            },
            ..base(Section::Orders, Colormap::Viridis, Range::Auto, "fringe order k", "")
        },
        "confidence" => KindInfo {
            title: "Fringe-order confidence".into(),
            equation: "not in the paper".into(),
            caption: "How sure the decoder is of each fringe order: high = the rounding in the \
                      order calculation was far from a tie, low = nearly a coin flip. Pixels \
                      below the threshold are masked instead of being output wrong."
                .into(),
            ..base(Section::Orders, Colormap::Viridis, Range::Auto, "confidence", "")
        },
        "unwrapped_phase" => KindInfo {
            title: "Unwrapped phase φ".into(),
            equation: if heterodyne { "eqs. 23, 25 (eq. 15)".into() } else { "eq. 15".into() },
            caption: "The continuous (absolute) phase φ = φ̂ + 2πk (eqs. 15, 23, 25): a smooth \
                      ramp across the field, 2π per fringe of the highest frequency. Its value \
                      tells which projector column lit the pixel; the object shows as a \
                      distortion of the ramp."
                .into(),
            ..base(Section::Unwrapped, Colormap::Viridis, Range::Auto, "absolute phase", "rad")
        },
        _ => return None,
    };
    Some(info)
}

/// The other maps: modulation, background, mask, errors, height, and any other kind.
#[allow(unused_variables)]
fn map_kind(kind: &str, ctx: &Context, v: &Names) -> KindInfo {
    let (pi, stem, n, heterodyne) = (v.pi, &v.stem, &v.n, v.heterodyne);
    match kind {
        "modulation" => KindInfo {
            title: "Modulation B".into(),
            equation: "B of eq. 9".into(),
            caption: if ctx.ftp {
                "The fringe contrast B at each pixel (grey levels), twice the magnitude of the \
                 filtered complex signal. Dark = shadow, dark or shiny surfaces where the phase \
                 cannot be trusted; those pixels are masked."
                    .into()
            } else {
                format!(
                    "The fringe contrast B at each pixel (grey levels), from the same sums as \
                     eq. 10: B = (2/{n})·√((Σ Iᵢ sin δᵢ)² + (Σ Iᵢ cos δᵢ)²). Dark = shadow, dark \
                     or shiny surfaces where the phase cannot be trusted; those pixels are masked."
                )
            },
            ..base(Section::Quality, Colormap::Viridis, Range::Auto, "modulation B", "grey levels")
        },
        "background" => KindInfo {
            title: "Background A".into(),
            equation: "A of eq. 9".into(),
            caption: format!(
                "The average brightness A = (1/{n})·Σ Iᵢ of the shifted frames: the scene as if \
                 lit by uniform grey light, without fringes."
            ),
            ..base(Section::Quality, Colormap::Grey, Range::Auto, "background A", "grey levels")
        },
        "mask" => KindInfo {
            title: "Valid pixels (mask)".into(),
            equation: "—".into(),
            caption: "White = pixels with a measurement, black = masked (low modulation, \
                      shadow, or an unreliable fringe order)."
                .into(),
            ..base(Section::Quality, Colormap::Grey, Range::Fixed(0.0, 255.0), "", "")
        },
        "error" => KindInfo {
            title: "Phase error vs. ground truth".into(),
            equation: "not in the paper (its Fig. 16 compares methods this way)".into(),
            caption: "Measured minus true phase from the simulator (blue = too small, red = too \
                      large). Camera noise shows as fine grain; a wrong fringe order would show \
                      as a patch off by 2π; masked pixels are grey."
                .into(),
            ..base(Section::Error, Colormap::Diverging, Range::Symmetric, "phase error", "rad")
        },
        "height" => KindInfo {
            title: "Height map".into(),
            equation: "Fig. 4 geometry, eqs. 1–2".into(),
            caption: "The surface height in millimetres in false colour: the phase change the \
                      object causes (eqs. 1–2) turned into height by the calibrated geometry of \
                      camera and projector (Fig. 4)."
                .into(),
            ..base(Section::Height, Colormap::Viridis, Range::Robust, "height", "mm")
        },
        other => KindInfo {
            title: other.replace('_', " "),
            equation: "—".into(),
            caption: format!(
                "Intermediate map of kind “{other}” written by the reconstruction (shown with \
                 a generic colour map; range 1st–99th percentile)."
            ),
            ..base(Section::Other, Colormap::Viridis, Range::Robust, other, "")
        },
    }
}

fn subscript(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '0'..='9' => char::from_u32(0x2080 + (c as u32 - '0' as u32)).unwrap_or(c),
            c => c,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx() -> Context {
        Context {
            ftp: false,
            unwrap: Some("heterodyne".into()),
            frequencies: vec![73.0, 64.0, 56.0],
            steps: Some(4),
        }
    }

    #[test]
    fn equations_follow_the_paper_numbering() {
        // Restated from the paper: eq. 10 wrapped phase (N-step), eq. 8 FTP arctangent,
        // eq. 7 spectrum, eqs. 16–18 beats, 19–21 beat frequencies, 22–25 orders/unwrapping.
        let c = ctx();
        assert_eq!(
            describe("wrapped_phase", "intermediate/wrapped_f73.npy", &c).equation,
            "eq. 10"
        );
        assert_eq!(
            describe("wrapped_phase", "intermediate/wrapped_f73.npy", &c).title,
            "Wrapped phase, f = 73"
        );
        let ftp = Context { ftp: true, ..ctx() };
        assert_eq!(describe("wrapped_phase", "w.npy", &ftp).equation, "eq. 8");
        assert!(describe("spectrum", "s.npy", &c).equation.starts_with("eq. 7"));
        let b = describe("beat_phase", "intermediate/beat_f12.npy", &c);
        assert!(b.equation.contains("16–18") && b.equation.contains("19–21"));
        assert_eq!(b.title, "Beat phase φ̂₁₂");
        assert!(
            b.caption.contains("f₁₂ = f₁ − f₂ = 9") && b.caption.contains("f₁₂₃ = f₁₂ − f₂₃ = 1"),
            "{}",
            b.caption
        );
        assert!(describe("fringe_order", "order.npy", &c).equation.contains("22, 24"));
        assert!(describe("unwrapped_phase", "u.npy", &c).equation.contains("23, 25"));
    }

    #[test]
    fn unknown_kinds_are_shown_generically() {
        let k = describe("gamma_ripple", "intermediate/ripple.npy", &ctx());
        assert_eq!(k.section, Section::Other);
        assert_eq!(k.title, "gamma ripple");
    }
}
