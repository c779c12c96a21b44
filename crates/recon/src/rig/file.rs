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

/// The file as written: the [`Rig`]'s tables, `projector.addressing`, `[response]`, and the
/// tables other parts of the rig own. Read from the text itself, so an error names its line.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    camera: super::Intrinsics,
    projector: RawProjector,
    pose: super::Pose,
    #[serde(default)]
    reference_plane: Option<super::ReferencePlane>,
    #[serde(default)]
    response: Option<Response>,
    /// Read by the device code (which projector, camera and turntable to open).
    #[serde(default, rename = "devices")]
    _devices: Option<toml::Value>,
    /// Read by the turntable code (the rotation axis).
    #[serde(default, rename = "turntable")]
    _turntable: Option<toml::Value>,
}

/// `[projector]`: the intrinsics plus the optional addressing.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProjector {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    #[serde(default)]
    distortion: [f64; 5],
    #[serde(default)]
    addressing: Option<Addressing>,
}

/// Smallest camera–projector baseline accepted, mm.
const MIN_BASELINE_MM: f64 = 1.0;
/// Largest magnitude accepted for any distortion coefficient.
const MAX_DISTORTION: f64 = 10.0;
/// Radial distortion above this magnitude is unusual for measurement lenses.
const WARN_K1: f64 = 0.5;
/// Camera pixels per side sampled when looking for the volume both devices see.
const VIEW_GRID: usize = 7;
/// Depths sampled (geometrically spaced) when looking for that volume.
const VIEW_DEPTHS: usize = 11;
/// Smallest median angle between camera and projector rays accepted, degrees.
const MIN_ANGLE_DEG: f64 = 1.0;
/// Median ray angles below this are warned about, degrees.
const WARN_ANGLE_DEG: f64 = 5.0;
/// A shared view below this share of the camera's image is warned about.
const WARN_SHARED_VIEW: f64 = 0.1;

/// Angle between two vectors, degrees.
fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = (0..3).map(|i| a[i] * b[i]).sum();
    let na = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// A projector model whose size does not address the patterns' pixels.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "projector is {}x{} in rig.toml but {}x{} patterns with {} addressing need {}x{}",
    projector[0], projector[1], pattern[0], pattern[1], addressing.name(), need[0], need[1]
)]
pub struct ProjectorSizeError {
    /// The projector's width and height in `rig.toml`.
    pub projector: [u32; 2],
    /// The patterns' columns and rows.
    pub pattern: [u32; 2],
    /// The addressing (stated, or native).
    pub addressing: Addressing,
    /// The projector size those patterns need.
    pub need: [u32; 2],
}

impl RigFile {
    /// Parses and checks a `rig.toml` text; `path` only names the file in errors. A wrong type
    /// or an unknown field is named with its line.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RigError> {
        let malformed = |message: String| RigError::Malformed { path: path.to_owned(), message };
        let raw: RawFile = toml::from_str(text)
            .map_err(|e| malformed(crate::io::safe_read::toml_message(&e, text)))?;
        let p = raw.projector;
        let projector = super::Intrinsics {
            width: p.width,
            height: p.height,
            fx: p.fx,
            fy: p.fy,
            cx: p.cx,
            cy: p.cy,
            distortion: p.distortion,
        };
        let rig = Rig {
            camera: raw.camera,
            projector,
            pose: raw.pose,
            reference_plane: raw.reference_plane,
        };
        rig.check().map_err(|source| RigError::Model { path: path.to_owned(), source })?;
        let mut file =
            RigFile { rig, addressing: p.addressing, response: raw.response, warnings: Vec::new() };
        file.warnings = file.plausibility().map_err(malformed)?;
        Ok(file)
    }

    /// Reads a `rig.toml` (a regular file of at most [`crate::io::safe_read::TEXT_LIMIT`]
    /// bytes).
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let text = crate::io::safe_read::read_text(path)?;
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
        if -c[2] > 0.5 * baseline.max(1.0) && -c[2] > 300.0 {
            warnings.push(format!(
                "the projector sits {:.0} mm behind the camera: check pose.translation",
                -c[2]
            ));
        }
        warnings.extend(self.shared_view()?);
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

    /// The depths searched for a volume both devices see: around the reference plane when the
    /// file has one (0.5 to 1.5 times its distance), else 100 mm to 10 m.
    fn view_depths(&self) -> Vec<f64> {
        let (near, far) = match &self.rig.reference_plane {
            Some(r) if r.distance_mm.is_finite() && r.distance_mm > 0.0 => {
                (0.5 * r.distance_mm, 1.5 * r.distance_mm)
            }
            _ => (100.0, 10_000.0),
        };
        (0..VIEW_DEPTHS)
            .map(|i| near * (far / near).powf(i as f64 / (VIEW_DEPTHS - 1) as f64))
            .collect()
    }

    /// Refuses a rig whose projector lights nothing the camera sees, or whose rays meet at less
    /// than [`MIN_ANGLE_DEG`] where they do; warns below [`WARN_ANGLE_DEG`]. The camera's view
    /// is sampled on a [`VIEW_GRID`]² grid of pixels at [`Self::view_depths`].
    fn shared_view(&self) -> Result<Vec<String>, String> {
        let rig = &self.rig;
        let (cam, proj) = (&rig.camera, &rig.projector);
        let centre = rig.pose.projector_centre();
        let depths = self.view_depths();
        let mut angles = Vec::new();
        let mut best = (0usize, 0.0f64);
        for &z in &depths {
            let mut lit = 0;
            for i in 0..VIEW_GRID {
                for j in 0..VIEW_GRID {
                    let u = (i as f64 + 0.5) / VIEW_GRID as f64 * f64::from(cam.width) - 0.5;
                    let v = (j as f64 + 0.5) / VIEW_GRID as f64 * f64::from(cam.height) - 0.5;
                    let r = cam.ray(u, v);
                    let x = [r[0] * z, r[1] * z, z];
                    let Some((pu, pv)) = proj.project(rig.pose.apply(x)) else { continue };
                    let inside = (-0.5..f64::from(proj.width) - 0.5).contains(&pu)
                        && (-0.5..f64::from(proj.height) - 0.5).contains(&pv);
                    if !inside {
                        continue;
                    }
                    lit += 1;
                    let to_proj = [centre[0] - x[0], centre[1] - x[1], centre[2] - x[2]];
                    angles.push(angle_deg([-x[0], -x[1], -x[2]], to_proj));
                }
            }
            if lit > best.0 {
                best = (lit, z);
            }
        }
        let (near, far) = (depths[0], depths[depths.len() - 1]);
        if angles.is_empty() {
            return Err(format!(
                "the projector lights none of the camera's view between {near:.0} and {far:.0} mm: both devices must see the measured volume (check pose, principal points and image sizes)"
            ));
        }
        angles.sort_by(f64::total_cmp);
        let median = angles[angles.len() / 2];
        let baseline = centre.iter().map(|c| c * c).sum::<f64>().sqrt();
        let why = format!(
            "camera and projector rays meet at a median {median:.2}° where both see the volume ({baseline:.0} mm baseline, most overlap at {:.0} mm)",
            best.1
        );
        if !(median >= MIN_ANGLE_DEG) {
            return Err(format!(
                "{why}: triangulation needs at least {MIN_ANGLE_DEG}° (depth error grows as 1/sin of the angle)"
            ));
        }
        let mut warnings = Vec::new();
        if median < WARN_ANGLE_DEG {
            warnings.push(format!(
                "{why}: below {WARN_ANGLE_DEG}° every phase error becomes a large depth error"
            ));
        }
        let share = best.0 as f64 / (VIEW_GRID * VIEW_GRID) as f64;
        if share < WARN_SHARED_VIEW {
            warnings.push(format!(
                "the projector lights only {:.0}% of the camera's view at best ({:.0} mm): check the pose",
                100.0 * share,
                best.1
            ));
        }
        Ok(warnings)
    }

    /// Checks that patterns of `columns × rows` fit this projector: its width must be the
    /// pattern width times the addressing's column scale, and its height the pattern height.
    /// Without a stated addressing, a projector as wide as the pattern is native.
    pub fn check_pattern(&self, columns: u32, rows: u32) -> Result<(), ProjectorSizeError> {
        let p = &self.rig.projector;
        let addressing = self.addressing();
        let want = (f64::from(columns) * addressing.column_scale()) as u32;
        let unstated_native = self.addressing.is_none() && p.width == columns;
        if (p.width != want && !unstated_native) || p.height != rows {
            return Err(ProjectorSizeError {
                projector: [p.width, p.height],
                pattern: [columns, rows],
                addressing,
                need: [want, rows],
            });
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
            pose: Pose { rotation: Pose::rotation_y(0.3), translation: [-170.0, 0.0, 50.0] },
            reference_plane: None,
        }
    }

    #[test]
    fn both_devices_must_see_the_volume_at_a_usable_angle() {
        let path = Path::new("rig.toml");
        assert_eq!(RigFile::parse(&rig().to_toml(), path).unwrap().warnings, Vec::<String>::new());
        // The projector's picture lies far to one side of everything the camera sees.
        let mut r = rig();
        r.projector.cx = 1.0e5;
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("lights none of the camera's view between 100 and 10000 mm"), "{e}");
        // With a reference plane the volume is around its distance.
        r.reference_plane = Some(super::super::ReferencePlane {
            distance_mm: 500.0,
            baseline_mm: 170.0,
            pitch_mm: 5.0,
        });
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(e.contains("between 250 and 750 mm"), "{e}");
        // A 2 mm baseline: the rays meet at well under a degree.
        let mut r = rig();
        r.pose = Pose::identity();
        r.pose.translation = [-2.0, 0.0, 0.0];
        let e = RigFile::parse(&r.to_toml(), path).unwrap_err().to_string();
        assert!(
            e.contains("triangulation needs at least 1°") && e.contains("2 mm baseline"),
            "{e}"
        );
        // The projector 5 m behind the camera: refused or warned, naming why.
        let mut r = rig();
        r.pose.translation[2] += 5000.0;
        match RigFile::parse(&r.to_toml(), path) {
            Ok(f) => assert!(
                f.warnings.iter().any(|w| w.contains("4774 mm behind the camera")),
                "{:?}",
                f.warnings
            ),
            Err(e) => panic!("refused: {e}"),
        }
    }

    #[test]
    fn type_errors_name_the_field_and_the_line_of_the_file() {
        let text = rig().to_toml().replace("fx = 1300.0", "fx = \"wide\"");
        let line = text.lines().position(|l| l.contains("\"wide\"")).unwrap() + 1;
        let e = RigFile::parse(&text, Path::new("rig.toml")).unwrap_err().to_string();
        assert!(e.contains(&format!("line {line} (fx = \"wide\")")), "{e}");
        let text =
            rig().to_toml().replacen("[projector]\n", "[projector]\naddressing = \"tripled\"\n", 1);
        let e = RigFile::parse(&text, Path::new("rig.toml")).unwrap_err().to_string();
        assert!(e.contains("addressing = \"tripled\"") && e.contains("native"), "{e}");
    }

    #[test]
    fn pattern_width_must_match_the_addressing() {
        let mut r = rig();
        r.projector.width = 1824;
        let f = RigFile::parse(&r.to_toml(), Path::new("rig.toml")).unwrap();
        // fx ≈ fy / 2 says native: 1824 columns do not fit 912-column patterns.
        let e = f.check_pattern(912, 1140).unwrap_err();
        assert_eq!((e.projector, e.need), ([1824, 1140], [912, 1140]));
        let e = e.to_string();
        assert!(e.contains("1824x1140") && e.contains("need 912x1140"), "{e}");
        // Doubled addressing (stated, or suggested by fx ≈ fy) fits them.
        r.projector.fx = 2600.0;
        let f = RigFile::parse(&r.to_toml(), Path::new("rig.toml")).unwrap();
        assert!(f.check_pattern(912, 1140).is_ok());
        // A projector as wide as the patterns is native whatever its pixel aspect.
        let mut r = rig();
        r.projector.fx = 2600.0;
        let f = RigFile::parse(&r.to_toml(), Path::new("rig.toml")).unwrap();
        assert!(f.check_pattern(912, 1140).is_ok());
        assert!(f.check_pattern(912, 570).is_err());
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
        assert!(back.check_pattern(456, 1140).unwrap_err().to_string().contains("need 456x1140"));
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
