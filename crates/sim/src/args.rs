//! The simulator flags shared by `fringe simulate`, `fringe demo` and `fringe studio` (clap
//! flag groups, feature `clap`).

/// A camera size `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraSize {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

impl std::str::FromStr for CameraSize {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("camera size must be WIDTHxHEIGHT, e.g. 1280x1024 (got '{s}')");
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let (width, height): (u32, u32) =
            (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
        if !(8..=16384).contains(&width) || !(8..=16384).contains(&height) {
            return Err(format!(
                "camera size {width}x{height} is out of range: 8..=16384 per side"
            ));
        }
        Ok(Self { width, height })
    }
}

impl std::fmt::Display for CameraSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// Radiometry and noise flags shared by `fringe simulate` and `fringe demo`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SimArgs {
    /// Gaussian camera noise σ, grey levels.
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    pub noise: f64,
    /// Noise seed (the same seed gives identical output).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Camera size WIDTHxHEIGHT (the default camera's focal length scales with the width).
    #[arg(long, default_value = "1280x1024")]
    pub camera: CameraSize,
}
