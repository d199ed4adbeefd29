//! The scene description: what a TOML scene file may say, checked on read.
//!
//! Every number is validated while it is deserialized (see [`Finite`],
//! [`Positive`], …), so a bad value is reported with the exact line, column
//! and key that holds it. Cross-references (a groom naming a surface, a mesh
//! naming a file) are resolved by [`crate::world::World::build`], which keeps
//! the spans recorded here for its own errors.
//!
//! The field-by-field reference is `docs/scene-format.md`.

use std::num::NonZeroU32;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::InputError;

// ---------------------------------------------------------------------------
// Validated scalars and vectors.

macro_rules! checked_f64 {
    ($(#[$doc:meta])* $name:ident, $check:expr, $what:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd, Deserialize)]
        #[serde(try_from = "f64")]
        pub struct $name(pub f64);

        impl TryFrom<f64> for $name {
            type Error = String;
            fn try_from(v: f64) -> Result<Self, String> {
                let ok: fn(f64) -> bool = $check;
                if ok(v) {
                    Ok($name(v))
                } else {
                    Err(format!("{v} is out of range: expected {}", $what))
                }
            }
        }

        impl $name {
            pub fn get(self) -> f64 {
                self.0
            }
        }
    };
}

checked_f64!(
    /// Any finite number.
    Finite, |v| v.is_finite(), "a finite number");
checked_f64!(
    /// A finite number ≥ 0.
    NonNegative, |v| v.is_finite() && v >= 0.0, "a finite number >= 0");
checked_f64!(
    /// A finite number > 0.
    Positive, |v| v.is_finite() && v > 0.0, "a finite number > 0");
checked_f64!(
    /// A number in [0, 1].
    Unit, |v| (0.0..=1.0).contains(&v), "a number in [0, 1]");

macro_rules! checked_vec3 {
    ($(#[$doc:meta])* $name:ident, $check:expr, $what:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
        #[serde(try_from = "[f64; 3]")]
        pub struct $name(pub [f64; 3]);

        impl TryFrom<[f64; 3]> for $name {
            type Error = String;
            fn try_from(v: [f64; 3]) -> Result<Self, String> {
                let ok: fn(&[f64; 3]) -> bool = $check;
                if ok(&v) {
                    Ok($name(v))
                } else {
                    Err(format!("{v:?} is not {}", $what))
                }
            }
        }
    };
}

checked_vec3!(
    /// A point or vector with finite components.
    Vec3, |v| v.iter().all(|c| c.is_finite()), "a point: expected three finite numbers");
checked_vec3!(
    /// A direction: finite and not zero.
    Direction,
    |v| v.iter().all(|c| c.is_finite()) && v.iter().map(|c| c * c).sum::<f64>() > 1e-24,
    "a direction: expected a finite, non-zero vector");
checked_vec3!(
    /// A linear RGB colour, each channel finite and ≥ 0.
    Rgb, |v| v.iter().all(|c| c.is_finite() && *c >= 0.0), "a colour: expected three finite numbers >= 0");

// ---------------------------------------------------------------------------
// The file's tables.

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    pub camera: Spanned<CameraDesc>,
    #[serde(default)]
    pub render: RenderDesc,
    #[serde(default)]
    pub ambient: AmbientDesc,
    #[serde(default)]
    pub distant_light: Vec<DistantLightDesc>,
    #[serde(default)]
    pub point_light: Vec<PointLightDesc>,
    #[serde(default)]
    pub nurbs: Vec<Spanned<NurbsDesc>>,
    #[serde(default)]
    pub sphere: Vec<SphereDesc>,
    #[serde(default)]
    pub mesh: Vec<MeshDesc>,
    #[serde(default)]
    pub groom: Vec<GroomDesc>,
    #[serde(default)]
    pub strands: Vec<StrandsDesc>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    #[default]
    Perspective,
    Orthographic,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    #[serde(default)]
    pub projection: Projection,
    /// Required unless `frame` is set.
    #[serde(default)]
    pub position: Option<Vec3>,
    /// Required unless `frame` is set.
    #[serde(default)]
    pub look_at: Option<Vec3>,
    /// `"all"`: place the camera to fit everything in the scene.
    #[serde(default)]
    pub frame: Option<Frame>,
    /// The viewing direction when framing; default: from `position` to
    /// `look_at` when both are given, else -z.
    #[serde(default)]
    pub direction: Option<Direction>,
    /// Extra room around the framed bounds, as a fraction of their size.
    #[serde(default = "default_margin")]
    pub margin: NonNegative,
    #[serde(default = "default_up")]
    pub up: Direction,
    /// Vertical field of view in degrees (perspective).
    #[serde(default = "default_fov")]
    pub fov: Positive,
    /// Width of the view in world units (orthographic).
    #[serde(default)]
    pub width: Option<Positive>,
    /// Image size in pixels, `[width, height]`.
    pub resolution: [NonZeroU32; 2],
}

/// What `camera.frame` fits in the view.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    All,
}

fn default_margin() -> NonNegative {
    NonNegative(0.05)
}

fn default_up() -> Direction {
    Direction([0.0, 1.0, 0.0])
}
fn default_fov() -> Positive {
    Positive(40.0)
}

/// How kept hair fragments are ordered within a pixel before compositing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Hiding {
    /// Far to near, so that the last hair composited is the nearest.
    #[default]
    Depth,
    /// Generation order, as the paper's equations literally read.
    Unordered,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderDesc {
    #[serde(default)]
    pub hiding: Hiding,
    /// The paper's `RenormalizationFactor`: effective hairs per rendered hair.
    #[serde(default = "one")]
    pub renormalization_factor: Positive,
    /// The estimator of the transfer function T.
    #[serde(default)]
    pub renormalization_model: crate::renormalize::Model,
    /// Compensate for missing hairs in geometry instead of in the image.
    #[serde(default)]
    pub compensation: Compensation,
    /// Narrowest ribbon, in pixels, for `compensation = "opacity"`.
    #[serde(default = "one")]
    pub min_pixel_width: Positive,
    /// Pull widened hairs' colour toward the mean by √(1/RF) (Cook et al.).
    #[serde(default = "yes")]
    pub compensation_contrast: bool,
    /// Premultiplied colour behind everything.
    #[serde(default = "black")]
    pub background: Rgb,
    #[serde(default)]
    pub background_alpha: Option<Unit>,
    /// Opaque z-buffer sub-samples per pixel along each axis.
    #[serde(default = "default_samples")]
    pub samples: NonZeroU32,
    /// Longest diced hair segment, in pixels.
    #[serde(default = "one")]
    pub max_segment_length: Positive,
    /// Square tile edge in pixels: the unit of parallel work and of memory.
    #[serde(default = "default_tile")]
    pub tile_size: NonZeroU32,
}

fn yes() -> bool {
    true
}

/// Geometric compensation for missing hairs, the production baselines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Compensation {
    /// Renormalize in the image (the paper's method), or not at all.
    #[default]
    None,
    /// Widen each hair so its expected coverage matches RF hairs
    /// (Cook, Halstead, Planck and Ryu 2007, eq. 6).
    Widen,
    /// The same coverage through ribbons at least `min_pixel_width` wide,
    /// made transparent to match (the min-pixel-width family).
    Opacity,
}

impl std::str::FromStr for Compensation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Compensation::None),
            "widen" => Ok(Compensation::Widen),
            "opacity" => Ok(Compensation::Opacity),
            _ => Err(format!("unknown compensation '{s}': expected none, widen or opacity")),
        }
    }
}

impl Default for RenderDesc {
    fn default() -> Self {
        RenderDesc {
            hiding: Hiding::Depth,
            renormalization_factor: one(),
            renormalization_model: Default::default(),
            compensation: Compensation::None,
            min_pixel_width: one(),
            compensation_contrast: true,
            background: black(),
            background_alpha: None,
            samples: default_samples(),
            max_segment_length: one(),
            tile_size: default_tile(),
        }
    }
}

fn one() -> Positive {
    Positive(1.0)
}
fn black() -> Rgb {
    Rgb([0.0; 3])
}
fn default_samples() -> NonZeroU32 {
    NonZeroU32::new(4).unwrap()
}
fn default_tile() -> NonZeroU32 {
    NonZeroU32::new(64).unwrap()
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmbientDesc {
    #[serde(default = "white")]
    pub color: Rgb,
    #[serde(default)]
    pub intensity: NonNegative,
}

impl Default for AmbientDesc {
    fn default() -> Self {
        AmbientDesc {
            color: white(),
            intensity: NonNegative(0.0),
        }
    }
}

fn white() -> Rgb {
    Rgb([1.0; 3])
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistantLightDesc {
    /// The direction the light travels, from the light into the scene.
    pub direction: Direction,
    #[serde(default = "white")]
    pub color: Rgb,
    #[serde(default = "one_nn")]
    pub intensity: NonNegative,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointLightDesc {
    pub position: Vec3,
    #[serde(default = "white")]
    pub color: Rgb,
    /// Radiant intensity: irradiance at distance d is intensity / d².
    #[serde(default = "one_nn")]
    pub intensity: NonNegative,
}

fn one_nn() -> NonNegative {
    NonNegative(1.0)
}

/// A rational B-spline patch, given by its control net.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NurbsDesc {
    pub name: String,
    pub degree_u: NonZeroU32,
    pub degree_v: NonZeroU32,
    /// `control_points[i][j]`: i runs along u, j along v.
    pub control_points: Vec<Vec<Vec3>>,
    /// Same shape as the control net; all 1 when absent.
    #[serde(default)]
    pub weights: Option<Vec<Vec<Positive>>>,
    /// Non-decreasing, `count_u + degree_u + 1` long; clamped uniform when absent.
    #[serde(default)]
    pub knots_u: Option<Vec<Finite>>,
    #[serde(default)]
    pub knots_v: Option<Vec<Finite>>,
    #[serde(default = "grey")]
    pub color: Rgb,
    /// Quads per parameter direction for hiding and for sampling roots.
    #[serde(default = "default_tess")]
    pub tessellation: NonZeroU32,
}

fn grey() -> Rgb {
    Rgb([0.5; 3])
}
fn default_tess() -> NonZeroU32 {
    NonZeroU32::new(96).unwrap()
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereDesc {
    pub name: String,
    pub center: Vec3,
    pub radius: Positive,
    #[serde(default = "grey")]
    pub color: Rgb,
    #[serde(default = "default_tess")]
    pub tessellation: NonZeroU32,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDesc {
    pub name: String,
    /// An OBJ file, relative to the scene file.
    pub file: Spanned<String>,
    #[serde(default = "grey")]
    pub color: Rgb,
    #[serde(default = "unit_scale")]
    pub scale: Positive,
    #[serde(default = "zero3")]
    pub translate: Vec3,
}

fn unit_scale() -> Positive {
    Positive(1.0)
}
fn zero3() -> Vec3 {
    Vec3([0.0; 3])
}

/// Hair grown on a named surface.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroomDesc {
    #[serde(default)]
    pub name: Option<String>,
    /// The `name` of a `[[nurbs]]`, `[[sphere]]` or `[[mesh]]`.
    pub surface: Spanned<String>,
    pub count: u64,
    #[serde(default)]
    pub seed: u64,
    pub length: Positive,
    /// Relative: each hair's length is `length · (1 + v·u)`, u uniform in [-1, 1].
    #[serde(default)]
    pub length_variation: Unit,
    /// World-space width at the root.
    pub root_width: Positive,
    /// World-space width at the tip.
    #[serde(default)]
    pub tip_width: Option<NonNegative>,
    #[serde(default = "default_segments")]
    pub segments: NonZeroU32,
    /// World direction the hair is combed toward (projected onto the surface).
    #[serde(default)]
    pub comb: Option<Direction>,
    /// 0: along the normal, 1: flat along the comb direction.
    #[serde(default)]
    pub comb_weight: Unit,
    /// Random tilt of each hair's root direction, in radians.
    #[serde(default)]
    pub jitter: NonNegative,
    /// How strongly the hair bends toward `gravity_direction` over its length.
    #[serde(default)]
    pub gravity: NonNegative,
    #[serde(default = "down")]
    pub gravity_direction: Direction,
    /// Curl radius as a fraction of the hair length.
    #[serde(default)]
    pub curl: NonNegative,
    /// Curl turns over the hair's length.
    #[serde(default = "default_curl_turns")]
    pub curl_turns: NonNegative,
    pub root_color: Rgb,
    #[serde(default)]
    pub tip_color: Option<Rgb>,
    /// Relative per-hair brightness variation.
    #[serde(default)]
    pub color_variation: Unit,
    /// Edge of the cubic cells that group roots into clumps (world units);
    /// 0 for no clumps.
    #[serde(default)]
    pub clump_size: NonNegative,
    /// Hairs of one clump share a width factor `1 + v·u`, u uniform in
    /// [−1, 1] per clump.
    #[serde(default)]
    pub clump_width_variation: Unit,
    /// Kajiya-Kay diffuse weight.
    #[serde(default = "default_kd")]
    pub diffuse: NonNegative,
    /// Kajiya-Kay specular weight.
    #[serde(default = "default_ks")]
    pub specular: NonNegative,
    /// Kajiya-Kay specular exponent.
    #[serde(default = "default_exponent")]
    pub specular_exponent: Positive,
    #[serde(default = "white")]
    pub specular_color: Rgb,
}

fn default_segments() -> NonZeroU32 {
    NonZeroU32::new(8).unwrap()
}
fn down() -> Direction {
    Direction([0.0, -1.0, 0.0])
}
fn default_curl_turns() -> NonNegative {
    NonNegative(2.0)
}
fn default_kd() -> NonNegative {
    NonNegative(0.8)
}
fn default_ks() -> NonNegative {
    NonNegative(0.2)
}
fn default_exponent() -> Positive {
    Positive(40.0)
}

/// A scale: one number for all axes, or one per axis. Components must be
/// non-zero; a negative one mirrors.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "ScaleInput")]
pub struct Scale(pub [f64; 3]);

#[derive(Deserialize)]
#[serde(untagged)]
enum ScaleInput {
    Uniform(f64),
    Axes([f64; 3]),
}

impl TryFrom<ScaleInput> for Scale {
    type Error = String;
    fn try_from(v: ScaleInput) -> Result<Self, String> {
        let a = match v {
            ScaleInput::Uniform(s) => [s; 3],
            ScaleInput::Axes(a) => a,
        };
        if a.iter().all(|c| c.is_finite() && *c != 0.0) {
            Ok(Scale(a))
        } else {
            Err(format!("{a:?} is not a scale: expected finite, non-zero numbers"))
        }
    }
}

fn unit_scale3() -> Scale {
    Scale([1.0; 3])
}

/// Strands read from a file (`.hair`, `.tfx`, `.obj` polylines).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrandsDesc {
    #[serde(default)]
    pub name: Option<String>,
    /// The strand file, relative to the scene file.
    pub file: Spanned<String>,
    #[serde(default = "unit_scale3")]
    pub scale: Scale,
    /// XYZ Euler angles in degrees: about x, then y, then z.
    #[serde(default = "zero3")]
    pub rotate: Vec3,
    #[serde(default = "zero3")]
    pub translate: Vec3,
    /// World-space width at the root, replacing the file's widths.
    #[serde(default)]
    pub width: Option<Positive>,
    /// Multiplies the file's widths (after the transform's scale).
    #[serde(default = "unit_scale")]
    pub width_scale: Positive,
    /// Width falls linearly to `(1 − taper)` of the root's at the tip.
    #[serde(default)]
    pub taper: Unit,
    /// Albedo at the root, replacing the file's colours.
    #[serde(default)]
    pub root_color: Option<Rgb>,
    #[serde(default)]
    pub tip_color: Option<Rgb>,
    #[serde(default)]
    pub color_variation: Unit,
    #[serde(default = "default_kd")]
    pub diffuse: NonNegative,
    #[serde(default = "default_ks")]
    pub specular: NonNegative,
    #[serde(default = "default_exponent")]
    pub specular_exponent: Positive,
    #[serde(default = "white")]
    pub specular_color: Rgb,
    /// Follow hairs grown around each guide strand.
    #[serde(default)]
    pub follow_hairs: u32,
    /// Radius of the disc follow roots spread over (world units);
    /// default 1% of the strands' bounding diagonal.
    #[serde(default)]
    pub follow_radius: Option<NonNegative>,
    /// The follow offset grows to `follow_radius · (1 + follow_tip_spread)` at the tip.
    #[serde(default = "one_nn")]
    pub follow_tip_spread: NonNegative,
    #[serde(default)]
    pub seed: u64,
}

/// A parsed scene file, with what is needed to report errors in it later.
#[derive(Clone, Debug)]
pub struct SceneFile {
    pub desc: SceneDesc,
    pub path: PathBuf,
    pub source: String,
}

impl SceneFile {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<SceneFile, InputError> {
        let source =
            std::fs::read_to_string(path).map_err(|e| InputError::file(path, format!("cannot read scene: {e}")))?;
        SceneFile::parse(path, source)
    }

    /// Parses scene text; `path` names it in errors and anchors relative paths.
    pub fn parse(path: &Path, source: String) -> Result<SceneFile, InputError> {
        let de = toml::Deserializer::new(&source);
        let desc: SceneDesc = serde_path_to_error::deserialize(de).map_err(|e| {
            // `toml::Spanned` shows up in the path as a private field.
            let key = e.path().to_string().replace(".$__serde_spanned_private_value", "");
            let inner = e.into_inner();
            let key = if key == "." { String::new() } else { key };
            InputError::at_span(path, &source, inner.span(), key, inner.message())
        })?;
        Ok(SceneFile {
            desc,
            path: path.to_path_buf(),
            source,
        })
    }

    /// An error at a span of this file.
    pub fn error(
        &self,
        span: std::ops::Range<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> InputError {
        InputError::at_span(&self.path, &self.source, Some(span), key, message)
    }

    /// A path written in the scene, taken relative to the scene's folder.
    pub fn resolve(&self, relative: &str) -> PathBuf {
        let p = Path::new(relative);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.path.parent().unwrap_or(Path::new(".")).join(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
resolution = [64, 48]
"#;

    fn parse(extra: &str) -> Result<SceneFile, InputError> {
        SceneFile::parse(Path::new("t.toml"), format!("{MINIMAL}{extra}"))
    }

    #[test]
    fn minimal_scene_takes_defaults() {
        let s = parse("").unwrap();
        assert_eq!(s.desc.render.renormalization_factor.get(), 1.0);
        assert_eq!(s.desc.render.hiding, Hiding::Depth);
        assert_eq!(s.desc.camera.get_ref().resolution[0].get(), 64);
    }

    fn err(extra: &str) -> String {
        parse(extra).unwrap_err().to_string()
    }

    #[test]
    fn unknown_key_is_located() {
        let e = err("[render]\nhidng = \"depth\"\n");
        assert!(e.starts_with("t.toml:7:"), "{e}");
        assert!(e.contains("unknown field `hidng`"), "{e}");
    }

    #[test]
    fn negative_count_is_located() {
        let e = err("[[groom]]\nsurface = \"s\"\ncount = -5\nlength = 1\nroot_width = 0.1\nroot_color = [1,1,1]\n");
        assert!(e.starts_with("t.toml:8:"), "{e}");
        assert!(e.contains("groom[0].count"), "{e}");
    }

    #[test]
    fn nan_is_rejected() {
        let e = err("[render]\nrenormalization_factor = nan\n");
        assert!(e.starts_with("t.toml:7:"), "{e}");
        assert!(e.contains("render.renormalization_factor"), "{e}");
        assert!(e.contains("NaN is out of range"), "{e}");
    }

    #[test]
    fn wrong_type_is_located() {
        let e = err("[render]\nsamples = \"four\"\n");
        assert!(e.starts_with("t.toml:7:"), "{e}");
        assert!(e.contains("render.samples"), "{e}");
    }

    #[test]
    fn zero_resolution_is_rejected() {
        let s = MINIMAL.replace("[64, 48]", "[0, 48]");
        let e = SceneFile::parse(Path::new("t.toml"), s).unwrap_err().to_string();
        assert!(e.starts_with("t.toml:5:"), "{e}");
        assert!(e.contains("camera.resolution"), "{e}");
    }
}
