//! Colour-bar ticks: round steps (1, 2, 5 × 10ⁿ) and multiples of π for phase.

use crate::map::MapStyle;
/// The tick values and their labels for a colour bar over `range`.
pub(crate) fn ticks_for(range: (f32, f32), style: &MapStyle) -> Vec<(f32, String)> {
    let (lo, hi) = range;
    let pi = std::f32::consts::PI;
    let pi_like = style.units == "rad" && (hi - lo) >= pi * 0.9;
    if style.pi_ticks.unwrap_or(pi_like) {
        let span = (hi - lo) / pi;
        // Step in halves of π when the span is small, else whole multiples (1, 2, 5, ... π).
        let step_pi = if span <= 3.0 { 0.5 } else { nice_step(span as f64 / 5.0) as f32 };
        let first = (lo / pi / step_pi).ceil() as i64;
        let last = (hi / pi / step_pi).floor() as i64;
        return (first..=last)
            .map(|i| {
                let m = i as f32 * step_pi;
                (m * pi, pi_label(m))
            })
            .collect();
    }
    nice_ticks(lo as f64, hi as f64, 5).into_iter().map(|(v, t)| (v as f32, t)).collect()
}

/// Tick labels use the typographic minus sign `−`, wider than a hyphen and easier to read.
pub(crate) fn minus(mut ticks: Vec<(f32, String)>) -> Vec<(f32, String)> {
    for (_, t) in &mut ticks {
        if let Some(rest) = t.strip_prefix('-') {
            *t = format!("−{rest}");
        }
    }
    ticks
}

fn pi_label(m: f32) -> String {
    let twice = (m * 2.0).round() as i64;
    if twice == 0 {
        return "0".into();
    }
    let sign = if twice < 0 { "-" } else { "" };
    let a = twice.abs();
    if a % 2 == 1 {
        if a == 1 { format!("{sign}π/2") } else { format!("{sign}{a}π/2") }
    } else if a == 2 {
        format!("{sign}π")
    } else {
        format!("{sign}{}π", a / 2)
    }
}

/// A "nice" step (1, 2 or 5 times a power of ten) near `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let n = raw / mag;
    let m = if n < 1.5 {
        1.0
    } else if n < 3.0 {
        2.0
    } else if n < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Up to about `target` nicely rounded ticks inside `lo..=hi`, with labels of just enough
/// decimals (or exponent notation for very large/small values).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<(f64, String)> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![(lo, format_tick(lo, 1.0))];
    }
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|i| {
            let v = i as f64 * step;
            (v, format_tick(v, step))
        })
        .collect()
}

fn format_tick(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
    let big = v.abs().max(step);
    if big >= 1e6 || (step < 1e-4 && v != 0.0) {
        return format!("{v:.1e}");
    }
    let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
    format!("{v:.decimals$}")
}

// ---------------------------------------------------------------------------------------------
// Drawing primitives
