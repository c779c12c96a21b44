//! The whole `rig.toml` file: the [`Rig`] plus what calibration adds around it — the
//! projector's column addressing and the projector–camera response — and the plausibility
//! checks that catch a calibration gone wrong before it triangulates nonsense.
//!
//! ```toml
//! [projector]
//! addressing = "native"    # or "doubled": 1824 columns for the DLP4500's 912 diamond columns
//! ...
//! [response]               # camera grey level = offset + gain * (level / 255) ^ gamma
//! gamma = 2.2
//! offset = 6.0
//! gain = 180.0
//! levels = [0, 32, ...]    # the ramp it was fitted to
//! grey = [6.1, 7.0, ...]
//! ```
//!
//! Both entries are optional: files written before they existed read as before.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Rig, RigError};

/// How the projector's columns are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Addressing {
    /// The pattern's own columns (912 on the DLP4500, where `fx ≈ fy / 2`).
    #[default]
    Native,
    /// Every diamond column counted twice (1824 on the DLP4500, `fx ≈ fy`; SLStudio's choice).
    Doubled,
}

impl Addressing {
    /// Projector columns per pattern column.
    pub fn column_scale(self) -> f64 {
        match self {
            Addressing::Native => 1.0,
            Addressing::Doubled => 2.0,
        }
    }

    /// The name used in `rig.toml` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Addressing::Native => "native",
            Addressing::Doubled => "doubled",
        }
    }
}

impl std::str::FromStr for Addressing {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "native" => Ok(Addressing::Native),
            "doubled" => Ok(Addressing::Doubled),
            o => Err(format!("addressing must be 'native' or 'doubled', not '{o}'")),
        }
    }
}

/// The projector–camera response measured from a ramp of flat grey levels:
/// `grey = offset + gain · (level / 255)^gamma`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Response {
    /// Exponent of the response (1 = linear).
    pub gamma: f64,
    /// Camera grey level at projector level 0 (ambient and black level).
    pub offset: f64,
    /// Camera grey levels added by full projector light.
    pub gain: f64,
    /// Displayed levels of the ramp.
    #[serde(default)]
    pub levels: Vec<u8>,
    /// Mean camera grey level measured at each.
    #[serde(default)]
    pub grey: Vec<f64>,
}

/// A `rig.toml` with its optional calibration entries and the warnings its checks raised.
#[derive(Debug, Clone, PartialEq)]
pub struct RigFile {
    /// The models and the pose.
    pub rig: Rig,
    /// `projector.addressing`, if stated.
    pub addressing: Option<Addressing>,
    /// `[response]`, if measured.
    pub response: Option<Response>,
    /// Implausible but usable values, each naming the value and why.
    pub warnings: Vec<String>,
}

/// Tables of a `rig.toml` that other parts of the rig own (`[devices]`: which projector,
/// camera and turntable to open; `[turntable]`: the rotation axis), ignored here.
const OTHER_TABLES: &[&str] = &["devices", "turntable"];

/// Smallest camera–projector baseline accepted, mm.
const MIN_BASELINE_MM: f64 = 1.0;
/// Largest magnitude accepted for any distortion coefficient.
const MAX_DISTORTION: f64 = 10.0;
/// Radial distortion above this magnitude is unusual for measurement lenses.
const WARN_K1: f64 = 0.5;

impl RigFile {
    /// Parses and checks a `rig.toml` text; `path` only names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RigError> {
        let malformed = |message: String| RigError::Malformed { path: path.to_owned(), message };
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e: toml::de::Error| malformed(e.message().to_owned()))?;
        let addressing = match table.get_mut("projector").and_then(|p| p.as_table_mut()) {
            Some(p) => match p.remove("addressing") {
                Some(v) => {
                    let s = v
                        .as_str()
                        .ok_or_else(|| malformed("projector.addressing must be a string".into()))?;
                    Some(s.parse::<Addressing>().map_err(|e| malformed(format!("projector.{e}")))?)
                }
                None => None,
            },
            None => None,
        };
        // The device settings and the turntable axis share the file but are read by the
        // capture and turntable code; they are not camera–projector calibration.
        for other in OTHER_TABLES {
            table.remove(*other);
        }
        let response = match table.remove("response") {
            Some(v) => Some(
                v.try_into::<Response>()
                    .map_err(|e| malformed(format!("[response]: {}", e.message())))?,
            ),
            None => None,
        };
        let core = toml::to_string(&table).map_err(|e| malformed(e.to_string()))?;
        let rig = Rig::parse_core(&core, path)?;
        let mut file = RigFile { rig, addressing, response, warnings: Vec::new() };
        file.warnings = file.plausibility().map_err(malformed)?;
        Ok(file)
    }

    /// Reads a `rig.toml`.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| RigError::Io { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    /// The addressing stated, or else the one the focal lengths suggest (`fx ≈ fy / 2`:
    /// native; `fx ≈ fy`: doubled).
    pub fn addressing(&self) -> Addressing {
        self.addressing.unwrap_or_else(|| {
            let ratio = self.rig.projector.fx / self.rig.projector.fy;
            if ratio > 0.75 { Addressing::Doubled } else { Addressing::Native }
        })
    }

    /// Refuses what cannot be a rig and lists what is merely unusual.
    fn plausibility(&self) -> Result<Vec<String>, String> {
        let rig = &self.rig;
        let mut warnings = Vec::new();
        if rig.pose.rotation.iter().flatten().any(|v| !v.is_finite()) {
            return Err("pose.rotation is not orthonormal: it contains NaN or infinity".into());
        }
        let c = rig.pose.projector_centre();
        let baseline = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        if !(baseline >= MIN_BASELINE_MM) {
            return Err(format!(
                "pose.translation puts the projector {baseline:.3} mm from the camera: a rig needs a baseline of at least {MIN_BASELINE_MM} mm (is the translation in metres?)"
            ));
        }
        for (name, k) in [("camera", &rig.camera), ("projector", &rig.projector)] {
            if let Some(d) = k.distortion.iter().find(|d| d.abs() > MAX_DISTORTION) {
                return Err(format!(
                    "{name}.distortion has {d}: coefficients beyond ±{MAX_DISTORTION} are not a lens"
                ));
            }
            if k.distortion[0].abs() > WARN_K1 {
                warnings.push(format!(
                    "{name}.distortion k1 = {} is unusually strong (|k1| > {WARN_K1})",
                    k.distortion[0]
                ));
            }
        }
        // The camera's view at working distances must lie in front of the projector.
        let ahead = [200.0, 500.0, 2000.0].iter().any(|&z| rig.pose.apply([0.0, 0.0, z])[2] > 0.0);
        if !ahead {
            return Err(
                "pose puts everything the camera sees behind the projector (check the sign of the rotation or translation: X_proj = R * X_cam + T)"
                    .into(),
            );
        }
        if c[2] > 0.5 * baseline.max(1.0) && c[2] > 300.0 {
            warnings.push(format!(
                "the projector sits {:.0} mm in front of the camera: check pose.translation",
                c[2]
            ));
        }
        let p = &rig.projector;
        let ratio = p.fx / p.fy;
        match self.addressing {
            Some(Addressing::Native) if ratio > 0.75 => warnings.push(format!(
                "projector.addressing = \"native\" but fx/fy = {ratio:.2}: a DLP4500 in native addressing has fx ≈ fy/2"
            )),
            Some(Addressing::Doubled) if ratio < 0.75 => warnings.push(format!(
                "projector.addressing = \"doubled\" but fx/fy = {ratio:.2}: doubled addressing has fx ≈ fy"
            )),
            _ => {}
        }
        Ok(warnings)
    }

    /// Checks that patterns of `columns × rows` fit this projector: its width must be the
    /// pattern width times the addressing's column scale, and its height the pattern height.
    pub fn check_pattern(&self, columns: u32, rows: u32) -> Result<(), String> {
        let p = &self.rig.projector;
        let a = self.addressing();
        let want = (f64::from(columns) * a.column_scale()) as u32;
        if p.width != want || p.height != rows {
            return Err(format!(
                "projector is {}x{} in rig.toml but {columns}x{rows} patterns with {} addressing need {want}x{rows}",
                p.width,
                p.height,
                a.name()
            ));
        }
        Ok(())
    }

    /// The TOML text: the rig's (with its conventions header), the addressing inside
    /// `[projector]`, and `[response]`.
    pub fn to_toml(&self) -> String {
        let mut text = self.rig.to_toml();
        if let Some(a) = self.addressing {
            let line = format!(
                "# {} addressing: projector columns are {}\naddressing = \"{}\"\n",
                a.name(),
                match a {
                    Addressing::Native => "the pattern's own (DLP4500: 912, fx ~ fy/2)",
                    Addressing::Doubled => "twice the pattern's (DLP4500: 1824, fx ~ fy)",
                },
                a.name()
            );
            text = text.replacen("[projector]\n", &format!("[projector]\n{line}"), 1);
        }
        if let Some(r) = &self.response {
            let body = toml::to_string(r).expect("response serialises");
            text.push_str(&format!(
                "\n# Projector-camera response: grey = offset + gain * (level / 255) ^ gamma\n[response]\n{body}"
            ));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{Intrinsics, Pose};

    fn rig() -> Rig {
        let k = Intrinsics {
            width: 912,
            height: 1140,
            fx: 1300.0,
            fy: 2600.0,
            cx: 456.0,
            cy: 1100.0,
            distortion: [0.0; 5],
        };
        Rig {
            camera: Intrinsics { width: 1280, height: 1024, fx: 2700.0, fy: 2700.0, ..k.clone() },
            projector: k,
            pose: Pose { rotation: Pose::rotation_y(-0.3), translation: [-170.0, 0.0, 50.0] },
            reference_plane: None,
        }
    }

    #[test]
    fn device_and_turntable_tables_are_left_to_their_readers() {
        let text = format!(
            "{}\n[devices.camera]\nkind = \"sim\"\n\n[turntable]\naxis_point_mm = [0.0, 0.0, 500.0]\n",
            rig().to_toml()
        );
        let file = RigFile::parse(&text, Path::new("rig.toml")).unwrap();
        assert_eq!(file.rig, rig());
        // Any other unknown table is still refused.
        let bad = format!("{}\n[camera_extra]\nx = 1\n", rig().to_toml());
        assert!(RigFile::parse(&bad, Path::new("rig.toml")).is_err());
    }

    #[test]
    fn addressing_and_response_round_trip() {
        let file = RigFile {
            rig: rig(),
            addressing: Some(Addressing::Native),
            response: Some(Response {
                gamma: 2.2,
                offset: 5.0,
                gain: 190.0,
                levels: vec![0, 128, 255],
                grey: vec![5.0, 46.0, 195.0],
            }),
            warnings: vec![],
        };
        let text = file.to_toml();
        let back = RigFile::parse(&text, Path::new("rig.toml")).unwrap();
        assert_eq!(back, file);
        // The plain reader accepts the same file.
        assert_eq!(Rig::parse(&text, Path::new("rig.toml")).unwrap(), file.rig);
        assert!(back.check_pattern(912, 1140).is_ok());
        assert!(back.check_pattern(456, 1140).unwrap_err().contains("need 456x1140"));
    }

    #[test]
    fn implausible_geometry_is_refused_with_the_reason() {
        let path = Path::new("rig.toml");
        let mut r = rig();
        r.pose.translation = [0.0; 3];
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("baseline"), "{e}");
        let mut r = rig();
        r.projector.distortion[0] = 40.0;
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("not a lens"), "{e}");
        let mut r = rig();
        r.pose.rotation = Pose::rotation_y(std::f64::consts::PI);
        r.pose.translation = [0.0, 0.0, -100.0];
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("behind the projector"), "{e}");
        let text =
            rig().to_toml().replacen("[projector]\n", "[projector]\naddressing = \"doubled\"\n", 1);
        let f = RigFile::parse(&text, path).unwrap();
        assert!(f.warnings.iter().any(|w| w.contains("fx ≈ fy")), "{:?}", f.warnings);
        let mut r = rig();
        r.pose.rotation[1][1] = f64::NAN;
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("orthonormal"), "{e}");
    }
}
