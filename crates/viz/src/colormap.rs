//! Colour maps: perceptual (viridis, inferno), cyclic for wrapped phase, diverging for
//! signed errors, and grey.

/// A colour map: a function from `t` in `[0, 1]` to an sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Colormap {
    /// Perceptually uniform blue–green–yellow (matplotlib's viridis, sampled at 10 stops):
    /// heights, unwrapped phase, modulation, orders.
    #[default]
    Viridis,
    /// Perceptually ordered black–purple–orange–yellow (inferno-like): spectra and other
    /// quantities spanning decades.
    Inferno,
    /// Cyclic (twilight-like, light–blue–dark–red–light): `t = 0` and `t = 1` are the same
    /// colour, so a wrapped phase shows no false edge at ±π.
    Cyclic,
    /// Diverging blue–white–red: signed errors centred on zero.
    Diverging,
    /// Black to white.
    Grey,
}

const VIRIDIS: [[u8; 3]; 10] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x28, 0x78],
    [0x3e, 0x4a, 0x89],
    [0x31, 0x68, 0x8e],
    [0x26, 0x82, 0x8e],
    [0x1f, 0x9e, 0x89],
    [0x35, 0xb7, 0x79],
    [0x6d, 0xcd, 0x59],
    [0xb4, 0xde, 0x2c],
    [0xfd, 0xe7, 0x25],
];
const INFERNO: [[u8; 3]; 9] = [
    [0x00, 0x00, 0x04],
    [0x1f, 0x0c, 0x48],
    [0x55, 0x0f, 0x6d],
    [0x88, 0x22, 0x6a],
    [0xba, 0x36, 0x55],
    [0xe3, 0x59, 0x33],
    [0xf9, 0x8e, 0x09],
    [0xf6, 0xd2, 0x46],
    [0xfc, 0xff, 0xa4],
];
// Closed loop: the last stop equals the first.
const CYCLIC: [[u8; 3]; 9] = [
    [0xe2, 0xd9, 0xe2],
    [0x9b, 0xb1, 0xcd],
    [0x5e, 0x7f, 0xbd],
    [0x5a, 0x3f, 0x9e],
    [0x2f, 0x14, 0x36],
    [0x7f, 0x2a, 0x4c],
    [0xb4, 0x52, 0x3f],
    [0xd1, 0x9a, 0x85],
    [0xe2, 0xd9, 0xe2],
];
const DIVERGING: [[u8; 3]; 5] = [
    [0x3b, 0x4c, 0xc0],
    [0x8d, 0xb0, 0xfe],
    [0xdd, 0xdd, 0xdd],
    [0xf4, 0x9a, 0x7b],
    [0xb4, 0x04, 0x26],
];

fn lerp_stops(stops: &[[u8; 3]], t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let pos = t * (stops.len() - 1) as f32;
    let i = (pos.floor() as usize).min(stops.len() - 2);
    let f = pos - i as f32;
    let (a, b) = (stops[i], stops[i + 1]);
    std::array::from_fn(|c| (a[c] as f32 + (b[c] as f32 - a[c] as f32) * f).round() as u8)
}

impl Colormap {
    /// The colour at `t` (clamped to `[0, 1]`; for [`Colormap::Cyclic`] taken modulo 1).
    pub fn rgb(self, t: f32) -> [u8; 3] {
        match self {
            Colormap::Viridis => lerp_stops(&VIRIDIS, t),
            Colormap::Inferno => lerp_stops(&INFERNO, t),
            Colormap::Cyclic => {
                lerp_stops(&CYCLIC, if t.is_finite() { t.rem_euclid(1.0) } else { 0.0 })
            }
            Colormap::Diverging => lerp_stops(&DIVERGING, t),
            Colormap::Grey => {
                let g = (if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 255.0).round() as u8;
                [g, g, g]
            }
        }
    }

    /// Lower-case name (`viridis`, `inferno`, `cyclic`, `diverging`, `grey`).
    pub fn name(self) -> &'static str {
        match self {
            Colormap::Viridis => "viridis",
            Colormap::Inferno => "inferno",
            Colormap::Cyclic => "cyclic",
            Colormap::Diverging => "diverging",
            Colormap::Grey => "grey",
        }
    }
}
