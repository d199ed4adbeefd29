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

use crate::compensation::Compensation;
use crate::defaults as d;
use crate::error::InputError;
use crate::hide::Hiding;
use crate::renormalize::Model;
use crate::strand::{MelaninPreset, Profile, ShadingModel};

// ---------------------------------------------------------------------------
// Validated scalars and vectors.

/// A number as messages show it: plain when it reads well, else in
/// scientific notation (`1e30`, not thirty-one digits).
pub fn shown_number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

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
                    Err(format!("{} is out of range: expected {}", shown_number(v), $what))
                }
            }
        }

        impl $name {
            /// The number.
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
        #[serde(try_from = "Vec<f64>")]
        pub struct $name(pub [f64; 3]);

        impl TryFrom<Vec<f64>> for $name {
            type Error = String;
            fn try_from(v: Vec<f64>) -> Result<Self, String> {
                // Exactly three: a fourth number is a mistake, not padding.
                let v: [f64; 3] = v
                    .try_into()
                    .map_err(|v: Vec<f64>| format!("{} numbers given: expected exactly 3", v.len()))?;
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

/// A whole number in `[MIN, MAX]`. The bounds of each key that uses it
/// are where the work or memory of a render would explode; each is
/// explained in `docs/scene-format.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(try_from = "i64")]
pub struct Count<const MIN: u32, const MAX: u32>(u32);

impl<const MIN: u32, const MAX: u32> TryFrom<i64> for Count<MIN, MAX> {
    type Error = String;
    fn try_from(v: i64) -> Result<Self, String> {
        if (MIN as i64..=MAX as i64).contains(&v) {
            Ok(Count(v as u32))
        } else {
            Err(format!(
                "{v} is out of range: expected a whole number from {MIN} to {MAX}"
            ))
        }
    }
}

impl<const MIN: u32, const MAX: u32> Default for Count<MIN, MAX> {
    fn default() -> Self {
        Count(MIN)
    }
}

impl<const MIN: u32, const MAX: u32> Count<MIN, MAX> {
    /// The number.
    pub fn get(self) -> u32 {
        self.0
    }

    /// `v`, which must lie in range (for defaults).
    pub const fn new(v: u32) -> Self {
        assert!(v >= MIN && v <= MAX);
        Count(v)
    }
}

/// `groom.segments`: polyline segments per hair.
pub type Segments = Count<1, { d::MAX_SEGMENTS }>;
/// `nurbs.tessellation`, `sphere.tessellation`: quads per direction.
pub type Tessellation = Count<1, { d::MAX_TESSELLATION }>;
/// `strands.follow_hairs`: follow hairs per guide.
pub type FollowHairs = Count<0, { d::MAX_FOLLOW_HAIRS }>;
/// `render.tile_size`, pixels.
pub type TileSize = Count<{ d::MIN_TILE_SIZE }, { d::MAX_TILE_SIZE }>;

checked_f64!(
    /// `render.max_segment_length`: at least 0.01 pixel, or dicing runs away.
    SegmentLength, |v| v.is_finite() && v >= 0.01, "a finite number >= 0.01 (pixels)");
checked_f64!(
    /// `render.shading_rate`: pixels between shaded vertices, > 0; `inf`
    /// shades only at the strand's own vertices.
    ShadingRate, |v| v > 0.0, "a number > 0 (pixels), or inf");
checked_f64!(
    /// A hair width, world units: positive, at most 1e6 (wider overflows pixel widths).
    Width, |v| v.is_finite() && v > 0.0 && v <= 1e6, "a number > 0 and <= 1e6 (world units)");
checked_f64!(
    /// A tip width, world units: 0 to 1e6.
    TipWidth, |v| v.is_finite() && (0.0..=1e6).contains(&v), "a number from 0 to 1e6 (world units)");
checked_f64!(
    /// A factor on widths: positive, at most 1e6.
    WidthScale, |v| v.is_finite() && v > 0.0 && v <= 1e6, "a number > 0 and <= 1e6");

// ---------------------------------------------------------------------------
// The file's tables.

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// `[camera]`.
    pub camera: Spanned<CameraDesc>,
    #[serde(default)]
    /// `[render]`.
    pub render: RenderDesc,
    #[serde(default)]
    /// `[ambient]`.
    pub ambient: AmbientDesc,
    #[serde(default)]
    /// `[[distant_light]]`.
    pub distant_light: Vec<DistantLightDesc>,
    #[serde(default)]
    /// `[[point_light]]`.
    pub point_light: Vec<PointLightDesc>,
    #[serde(default)]
    /// `[[nurbs]]`.
    pub nurbs: Vec<Spanned<NurbsDesc>>,
    #[serde(default)]
    /// `[[sphere]]`.
    pub sphere: Vec<SphereDesc>,
    #[serde(default)]
    /// `[[mesh]]`.
    pub mesh: Vec<MeshDesc>,
    #[serde(default)]
    /// `[[groom]]`.
    pub groom: Vec<GroomDesc>,
    #[serde(default)]
    /// `[[strands]]`.
    pub strands: Vec<StrandsDesc>,
    #[serde(default)]
    /// `[[particles]]`.
    pub particles: Vec<Spanned<ParticlesDesc>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
/// `camera.projection`.
pub enum Projection {
    #[default]
    /// A pinhole camera with `fov`.
    Perspective,
    /// Parallel projection with `width`.
    Orthographic,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[camera]`: where the camera is and what it sees.
pub struct CameraDesc {
    #[serde(default)]
    /// Perspective or orthographic.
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
    /// The world's up, for the camera's roll.
    pub up: Direction,
    /// Vertical field of view in degrees (perspective).
    #[serde(default = "default_fov")]
    pub fov: Positive,
    /// Width of the view in world units (orthographic).
    #[serde(default)]
    pub width: Option<Positive>,
    /// Image size in pixels, `[width, height]`.
    pub resolution: Resolution,
    /// `[open, close]`: the times the shutter is open between, in the
    /// units velocities are given in; default `[0, 0]`, no motion blur.
    #[serde(default)]
    pub shutter: Shutter,
}

/// `camera.shutter`: `[open, close]`, finite, `open <= close`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(try_from = "Vec<f64>")]
pub struct Shutter(pub [f64; 2]);

impl TryFrom<Vec<f64>> for Shutter {
    type Error = String;
    fn try_from(v: Vec<f64>) -> Result<Self, String> {
        let [a, b]: [f64; 2] = v
            .try_into()
            .map_err(|v: Vec<f64>| format!("{} numbers given: expected exactly 2, [open, close]", v.len()))?;
        if !(a.is_finite() && b.is_finite() && a <= b && (b - a) <= 1e12) {
            return Err(format!(
                "[{}, {}] is not a shutter interval: expected finite [open, close] with open <= close",
                shown_number(a),
                shown_number(b)
            ));
        }
        Ok(Shutter([a, b]))
    }
}

/// `camera.resolution`: `[width, height]`, each at least 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(try_from = "Vec<i64>")]
pub struct Resolution(pub [NonZeroU32; 2]);

impl TryFrom<Vec<i64>> for Resolution {
    type Error = String;
    fn try_from(v: Vec<i64>) -> Result<Self, String> {
        let [w, h]: [i64; 2] = v
            .try_into()
            .map_err(|v: Vec<i64>| format!("{} numbers given: expected exactly 2, [width, height]", v.len()))?;
        let dim = |x: i64| {
            u32::try_from(x)
                .ok()
                .and_then(NonZeroU32::new)
                .ok_or_else(|| format!("{x} is out of range: expected a whole number from 1 to {}", u32::MAX))
        };
        Ok(Resolution([dim(w)?, dim(h)?]))
    }
}

impl Resolution {
    /// `[width, height]`.
    pub fn map<T>(self, f: impl FnMut(NonZeroU32) -> T) -> [T; 2] {
        self.0.map(f)
    }
}

/// What `camera.frame` fits in the view.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// Everything: surfaces and hair.
    All,
}

fn default_margin() -> NonNegative {
    NonNegative(d::FRAME_MARGIN)
}

fn default_up() -> Direction {
    Direction(d::UP)
}
fn default_fov() -> Positive {
    Positive(d::FOV_DEGREES)
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[render]`: how hair is hidden, renormalized and sampled.
pub struct RenderDesc {
    #[serde(default)]
    /// How kept fragments are ordered in a pixel.
    pub hiding: Hiding,
    /// The paper's `RenormalizationFactor`: effective hairs per rendered hair.
    #[serde(default = "default_rf")]
    pub renormalization_factor: Positive,
    /// The estimator of the transfer function T.
    #[serde(default)]
    pub renormalization_model: Model,
    /// Compensate for missing hairs in geometry instead of in the image.
    #[serde(default)]
    pub compensation: Compensation,
    /// Narrowest ribbon, in pixels, for `compensation = "opacity"`.
    #[serde(default = "default_min_pixel_width")]
    pub min_pixel_width: Positive,
    /// Pull widened hairs' colour toward the mean by √(1/RF) (Cook et al.).
    #[serde(default = "default_contrast")]
    pub compensation_contrast: bool,
    /// Renormalizing by RF > 1, scale each hair's and particle's brightness variation by
    /// √(1/RF) (Cook et al.'s contrast, on the variation alone).
    #[serde(default = "default_renormalization_contrast")]
    pub renormalization_contrast: bool,
    /// Premultiplied colour behind everything.
    #[serde(default = "black")]
    pub background: Rgb,
    #[serde(default)]
    /// Background alpha; default 0 for black, else 1.
    pub background_alpha: Option<Unit>,
    /// Opaque z-buffer sub-samples per pixel along each axis.
    #[serde(default = "default_samples")]
    pub samples: NonZeroU32,
    /// Longest diced hair segment, in pixels.
    #[serde(default = "default_max_segment_length")]
    pub max_segment_length: SegmentLength,
    /// Most pixels between shaded vertices along a hair.
    #[serde(default = "default_shading_rate")]
    pub shading_rate: ShadingRate,
    /// Square tile edge in pixels: the unit of parallel work and of memory.
    #[serde(default = "default_tile")]
    pub tile_size: TileSize,
}

fn default_contrast() -> bool {
    d::COMPENSATION_CONTRAST
}

fn default_renormalization_contrast() -> bool {
    d::RENORMALIZATION_CONTRAST
}

impl Default for RenderDesc {
    fn default() -> Self {
        RenderDesc {
            hiding: Hiding::Depth,
            renormalization_factor: default_rf(),
            renormalization_model: Model::default(),
            compensation: Compensation::None,
            min_pixel_width: default_min_pixel_width(),
            compensation_contrast: default_contrast(),
            renormalization_contrast: default_renormalization_contrast(),
            background: black(),
            background_alpha: None,
            samples: default_samples(),
            max_segment_length: default_max_segment_length(),
            shading_rate: default_shading_rate(),
            tile_size: default_tile(),
        }
    }
}

fn default_rf() -> Positive {
    Positive(d::RENORMALIZATION_FACTOR)
}
fn default_min_pixel_width() -> Positive {
    Positive(d::MIN_PIXEL_WIDTH)
}
fn default_max_segment_length() -> SegmentLength {
    SegmentLength(d::MAX_SEGMENT_LENGTH)
}
fn default_shading_rate() -> ShadingRate {
    ShadingRate(d::SHADING_RATE)
}
fn black() -> Rgb {
    Rgb(d::BACKGROUND)
}
fn default_samples() -> NonZeroU32 {
    NonZeroU32::new(d::SAMPLES).unwrap()
}
fn default_tile() -> TileSize {
    TileSize::new(d::TILE_SIZE)
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[ambient]`: light from everywhere.
pub struct AmbientDesc {
    #[serde(default = "white")]
    /// Linear colour.
    pub color: Rgb,
    #[serde(default)]
    /// Multiplies the colour.
    pub intensity: NonNegative,
}

impl Default for AmbientDesc {
    fn default() -> Self {
        AmbientDesc {
            color: white(),
            intensity: NonNegative(d::AMBIENT_INTENSITY),
        }
    }
}

fn white() -> Rgb {
    Rgb(d::LIGHT_COLOR)
}
fn specular_white() -> Rgb {
    Rgb(d::SPECULAR_COLOR)
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[[distant_light]]`: parallel light, as from the sun.
pub struct DistantLightDesc {
    /// The direction the light travels, from the light into the scene.
    pub direction: Direction,
    #[serde(default = "white")]
    /// Linear colour.
    pub color: Rgb,
    #[serde(default = "default_intensity")]
    /// Multiplies the colour: the radiance.
    pub intensity: NonNegative,
    /// Whether hair casts a deep opacity shadow from this light; default
    /// true.
    #[serde(default = "default_shadows")]
    pub shadows: bool,
    /// How its shadow map is made.
    #[serde(default)]
    pub shadow_map: Option<ShadowMapDesc>,
}

/// A light's shadow map: `shadow_map = { kind, resolution, layers, spacing,
/// fragments }`.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadowMapDesc {
    /// `"opacity"` (a deep opacity map, the default) or `"deep"` (a deep
    /// shadow map of fragments).
    #[serde(default)]
    pub kind: Option<ShadowMapKind>,
    /// Texels across; default 512 (`"opacity"`) or 2048 (`"deep"`).
    #[serde(default)]
    pub resolution: Option<ShadowResolution>,
    /// Opacity layers (`"opacity"` only); default 64.
    #[serde(default)]
    pub layers: Option<ShadowLayers>,
    /// The depth of one layer, world units (`"opacity"` only); default the
    /// scene's extent along the light over four times the layer count.
    #[serde(default)]
    pub spacing: Option<Positive>,
    /// Fragments each texel keeps apart (`"deep"` only), the rest merged
    /// into the last; default 16.
    #[serde(default)]
    pub fragments: Option<ShadowLayers>,
}

/// What a shadow map keeps along the light.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowMapKind {
    /// Optical depth in layers (Kim & Neumann 2001).
    Opacity,
    /// Fragments, each with its hair (Lokovic & Veach 2000).
    Deep,
}

/// A shadow map's resolution: 1 to 8192 texels across.
pub type ShadowResolution = Count<1, 8192>;
/// A shadow map's layer (or kept fragment) count: 1 to 256.
pub type ShadowLayers = Count<1, 256>;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[[point_light]]`: light from a point.
pub struct PointLightDesc {
    /// Where the light is, world space.
    pub position: Vec3,
    #[serde(default = "white")]
    /// Linear colour.
    pub color: Rgb,
    /// Radiant intensity: irradiance at distance d is intensity / d².
    #[serde(default = "default_intensity")]
    pub intensity: NonNegative,
    /// Whether hair casts a deep opacity shadow from this light; default
    /// true.
    #[serde(default = "default_shadows")]
    pub shadows: bool,
    /// How its shadow map is made.
    #[serde(default)]
    pub shadow_map: Option<ShadowMapDesc>,
}

fn default_shadows() -> bool {
    d::SHADOWS
}

fn default_intensity() -> NonNegative {
    NonNegative(d::LIGHT_INTENSITY)
}

/// A rational B-spline patch, given by its control net.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NurbsDesc {
    /// The name grooms refer to.
    pub name: String,
    /// Degree along u.
    pub degree_u: NonZeroU32,
    /// Degree along v.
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
    /// The same along v.
    pub knots_v: Option<Vec<Finite>>,
    #[serde(default = "grey")]
    /// Linear albedo.
    pub color: Rgb,
    /// Quads per parameter direction for hiding and for sampling roots.
    #[serde(default = "default_tess")]
    pub tessellation: Tessellation,
}

fn grey() -> Rgb {
    Rgb(d::SURFACE_COLOR)
}
fn default_tess() -> Tessellation {
    Tessellation::new(d::TESSELLATION)
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[[sphere]]`.
pub struct SphereDesc {
    /// The name grooms refer to.
    pub name: String,
    /// Centre, world space.
    pub center: Vec3,
    /// Radius, world units.
    pub radius: Positive,
    #[serde(default = "grey")]
    /// Linear albedo.
    pub color: Rgb,
    #[serde(default = "default_tess")]
    /// Latitude bands; twice as many longitude steps.
    pub tessellation: Tessellation,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
/// `[[mesh]]`: triangles from an OBJ file.
pub struct MeshDesc {
    /// The name grooms refer to.
    pub name: String,
    /// An OBJ file, relative to the scene file.
    pub file: Spanned<String>,
    #[serde(default = "grey")]
    /// Linear albedo.
    pub color: Rgb,
    #[serde(default = "unit_scale")]
    /// Uniform scale, applied first.
    pub scale: Positive,
    #[serde(default = "zero3")]
    /// Translation, applied after the scale.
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
    /// Its name in messages; default `groomN`.
    pub name: Option<String>,
    /// The `name` of a `[[nurbs]]`, `[[sphere]]` or `[[mesh]]`.
    pub surface: Spanned<String>,
    /// Hairs at density 1.
    pub count: u64,
    #[serde(default)]
    /// Seed of every hair's random stream.
    pub seed: u64,
    /// Mean hair length, world units.
    pub length: Positive,
    /// Relative: each hair's length is `length · (1 + v·u)`, u uniform in [-1, 1].
    #[serde(default)]
    pub length_variation: Unit,
    /// World-space width at the root.
    pub root_width: Width,
    /// World-space width at the tip.
    #[serde(default)]
    pub tip_width: Option<TipWidth>,
    #[serde(default = "default_segments")]
    /// Polyline segments per hair.
    pub segments: Segments,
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
    /// Which way gravity pulls.
    pub gravity_direction: Direction,
    /// Curl radius as a fraction of the hair length.
    #[serde(default)]
    pub curl: NonNegative,
    /// Curl turns over the hair's length.
    #[serde(default = "default_curl_turns")]
    pub curl_turns: NonNegative,
    /// Linear albedo at the root.
    pub root_color: Rgb,
    #[serde(default)]
    /// Linear albedo at the tip; default the root's.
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
    /// How far the hairs of a clump draw together toward its centre at
    /// the tip, 0 (not at all) to 1 (all tips on its centre line).
    #[serde(default)]
    pub clump: Unit,
    /// Kajiya-Kay diffuse weight.
    #[serde(default = "default_kd")]
    pub diffuse: NonNegative,
    /// Kajiya-Kay specular weight.
    #[serde(default = "default_ks")]
    pub specular: NonNegative,
    /// Kajiya-Kay specular exponent.
    #[serde(default = "default_exponent")]
    pub specular_exponent: Positive,
    #[serde(default = "specular_white")]
    /// Colour of the specular highlight.
    pub specular_color: Rgb,
    /// `ribbon` (the paper's flat ribbon) or `round` (exact silhouette
    /// width and a round tip).
    #[serde(default)]
    pub profile: Profile,
    /// `kajiya-kay` (the paper's) or `hair` (the physically based fibre).
    #[serde(default)]
    pub shading: ShadingModel,
    /// The fibre's parameters, with `shading = "hair"`.
    #[serde(default)]
    pub fiber: Option<FiberDesc>,
    /// World velocity of every hair (units per unit of shutter time), for
    /// motion blur; default at rest.
    #[serde(default)]
    pub velocity: Option<Vec3>,
}

fn default_segments() -> Segments {
    Segments::new(d::SEGMENTS)
}
fn down() -> Direction {
    Direction(d::GRAVITY_DIRECTION)
}
fn default_curl_turns() -> NonNegative {
    NonNegative(d::CURL_TURNS)
}
fn default_kd() -> NonNegative {
    NonNegative(d::DIFFUSE)
}
fn default_ks() -> NonNegative {
    NonNegative(d::SPECULAR)
}
fn default_exponent() -> Positive {
    Positive(d::SPECULAR_EXPONENT)
}
fn default_tip_spread() -> NonNegative {
    NonNegative(d::FOLLOW_TIP_SPREAD)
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

fn unit_width_scale() -> WidthScale {
    WidthScale(1.0)
}

fn unit_scale3() -> Scale {
    Scale([1.0; 3])
}

/// A hair fibre's parameters (`shading = "hair"`): its absorption, by a
/// melanin preset or concentrations (default: the hair's colours, taken
/// as the fibre's reflectance), its roughness and its cuticle tilt.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FiberDesc {
    /// `black`, `brown`, `blond` or `red`.
    #[serde(default)]
    pub melanin: Option<MelaninPreset>,
    /// Eumelanin concentration, replacing the preset's.
    #[serde(default)]
    pub eumelanin: Option<NonNegative>,
    /// Pheomelanin concentration, replacing the preset's.
    #[serde(default)]
    pub pheomelanin: Option<NonNegative>,
    /// Longitudinal and azimuthal roughness β_m, β_n; default [0.3, 0.3].
    #[serde(default)]
    pub roughness: Option<[Unit; 2]>,
    /// Tilt of the cuticle scales, degrees; default 2.
    #[serde(default)]
    pub cuticle_tilt: Option<Finite>,
    /// Light scattered from hair to hair, by dual scattering
    /// ([`crate::dual_scattering`]); default true. False: single
    /// scattering only.
    #[serde(default)]
    pub multiple_scattering: Option<bool>,
}

/// Strands read from a file (`.hair`, `.tfx`, `.obj` polylines, USD).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrandsDesc {
    #[serde(default)]
    /// Its name in messages; default `strandsN`.
    pub name: Option<String>,
    /// The strand file, relative to the scene file.
    pub file: Spanned<String>,
    /// For a USD file, the prim whose curves (at or under it) are read;
    /// default every drawn `BasisCurves` prim.
    #[serde(default)]
    pub prim: Option<String>,
    /// For a USD file, the time code to read (the frame of an animated
    /// groom); default the default values.
    #[serde(default)]
    pub time: Option<f64>,
    #[serde(default = "unit_scale3")]
    /// Scale, applied first.
    pub scale: Scale,
    /// XYZ Euler angles in degrees: about x, then y, then z.
    #[serde(default = "zero3")]
    pub rotate: Vec3,
    #[serde(default = "zero3")]
    /// Translation, applied last.
    pub translate: Vec3,
    /// World-space width at the root, replacing the file's widths.
    #[serde(default)]
    pub width: Option<Width>,
    /// Multiplies the file's widths (after the transform's scale).
    #[serde(default = "unit_width_scale")]
    pub width_scale: WidthScale,
    /// Width falls linearly to `(1 − taper)` of the root's at the tip.
    #[serde(default)]
    pub taper: Unit,
    /// Albedo at the root, replacing the file's colours.
    #[serde(default)]
    pub root_color: Option<Rgb>,
    #[serde(default)]
    /// Albedo at the tip; default the root's.
    pub tip_color: Option<Rgb>,
    #[serde(default)]
    /// Relative per-hair brightness variation.
    pub color_variation: Unit,
    #[serde(default = "default_kd")]
    /// Kajiya-Kay diffuse weight.
    pub diffuse: NonNegative,
    #[serde(default = "default_ks")]
    /// Kajiya-Kay specular weight.
    pub specular: NonNegative,
    #[serde(default = "default_exponent")]
    /// Kajiya-Kay specular exponent.
    pub specular_exponent: Positive,
    #[serde(default = "specular_white")]
    /// Colour of the specular highlight.
    pub specular_color: Rgb,
    /// `ribbon` or `round`, as for grooms.
    #[serde(default)]
    pub profile: Profile,
    /// `kajiya-kay` or `hair`, as for grooms.
    #[serde(default)]
    pub shading: ShadingModel,
    /// The fibre's parameters, as for grooms.
    #[serde(default)]
    pub fiber: Option<FiberDesc>,
    /// Follow hairs grown around each guide strand.
    #[serde(default)]
    pub follow_hairs: FollowHairs,
    /// Radius of the disc follow roots spread over (world units);
    /// default 1% of the strands' bounding diagonal.
    #[serde(default)]
    pub follow_radius: Option<NonNegative>,
    /// The follow offset grows to `follow_radius · (1 + follow_tip_spread)` at the tip.
    #[serde(default = "default_tip_spread")]
    pub follow_tip_spread: NonNegative,
    #[serde(default)]
    /// Seed of the follow hairs' random streams.
    pub seed: u64,
    /// World velocity of every strand, for motion blur; default at rest.
    #[serde(default)]
    pub velocity: Option<Vec3>,
}

impl StrandsDesc {
    /// The USD prim and time this entry reads.
    pub fn usd_select(&self) -> pelt_strands::usd::Select {
        pelt_strands::usd::Select {
            prim: self.prim.clone(),
            time: self.time,
        }
    }
}

checked_f64!(
    /// A particle radius, world units: positive, at most 1e6.
    Radius, |v| v.is_finite() && v > 0.0 && v <= 1e6, "a number > 0 and <= 1e6 (world units)");

crate::named_enum! {
    /// Where an emitter puts its particles.
    pub enum Emitter: "particle emitter", default Box {
        /// Uniform in the box `[min, max]`.
        Box = "box",
        /// Uniform in the ball of `extent` around `center`.
        Sphere = "sphere",
        /// Uniform over a named surface's area, up to `height` above it.
        Surface = "surface",
    }
}

crate::named_enum! {
    /// How particle radii are spread around `radius`.
    pub enum RadiusDistribution: "radius distribution", default Constant {
        /// Every particle has `radius`.
        Constant = "constant",
        /// `radius · (1 + spread·u)`, u uniform in [−1, 1] (spread ≤ 1).
        Uniform = "uniform",
        /// `radius · exp(spread·g)`, g standard normal: `radius` is the median.
        Lognormal = "lognormal",
    }
}

/// Particles: from an emitter, or read from a point file (PLY, CSV).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesDesc {
    #[serde(default)]
    /// Its name in messages; default `particlesN`.
    pub name: Option<String>,
    /// `box`, `sphere` or `surface`; exclusive with `file`.
    #[serde(default)]
    pub emitter: Option<Spanned<Emitter>>,
    /// A point file (`.ply`, `.csv`), relative to the scene file.
    #[serde(default)]
    pub file: Option<Spanned<String>>,
    /// Particles at density 1 (emitters).
    #[serde(default)]
    pub count: Option<u64>,
    #[serde(default)]
    /// Seed of every particle's random stream.
    pub seed: u64,
    /// `box`: lower corner.
    #[serde(default)]
    pub min: Option<Vec3>,
    /// `box`: upper corner.
    #[serde(default)]
    pub max: Option<Vec3>,
    /// `sphere`: centre.
    #[serde(default)]
    pub center: Option<Vec3>,
    /// `sphere`: radius of the ball, world units.
    #[serde(default)]
    pub extent: Option<Positive>,
    /// `surface`: the `name` of a `[[nurbs]]`, `[[sphere]]` or `[[mesh]]`.
    #[serde(default)]
    pub surface: Option<Spanned<String>>,
    /// `surface`: particles lie up to this far above it, along its normal.
    #[serde(default)]
    pub height: NonNegative,
    /// Point files: scale, applied first.
    #[serde(default = "unit_scale3")]
    pub scale: Scale,
    /// Point files: XYZ Euler angles in degrees.
    #[serde(default = "zero3")]
    pub rotate: Vec3,
    /// Point files: translation, applied last.
    #[serde(default = "zero3")]
    pub translate: Vec3,
    /// World radius (the median, with a spread); for point files it
    /// replaces the file's radii.
    #[serde(default)]
    pub radius: Option<Radius>,
    /// Point files: multiplies the file's radii (after the transform's scale).
    #[serde(default = "unit_width_scale")]
    pub radius_scale: WidthScale,
    /// `constant`, `uniform` or `lognormal`.
    #[serde(default)]
    pub radius_distribution: RadiusDistribution,
    /// The distribution's spread: a fraction (uniform, at most 1) or the
    /// standard deviation of ln r (lognormal, at most 3).
    #[serde(default)]
    pub radius_spread: NonNegative,
    /// Linear albedo; for point files it replaces the file's colours.
    #[serde(default)]
    pub color: Option<Rgb>,
    /// Relative per-particle brightness variation.
    #[serde(default)]
    pub color_variation: Unit,
    /// Fraction of light a particle stops; for point files it replaces
    /// the file's opacities.
    #[serde(default)]
    pub opacity: Option<Unit>,
    /// Radiance a particle emits (sparks), added to what it reflects.
    #[serde(default = "black")]
    pub emission: Rgb,
    /// World velocity (units per unit of shutter time); for point files
    /// it replaces the file's velocities.
    #[serde(default)]
    pub velocity: Option<Vec3>,
    /// Each particle's velocity adds a uniform draw from the ball of this
    /// radius.
    #[serde(default)]
    pub velocity_jitter: NonNegative,
    /// Point files at `--density` above 1: copy k > 0 of a point lies
    /// uniformly in the ball of this radius around it; default the mean
    /// spacing of the points.
    #[serde(default)]
    pub spread: Option<NonNegative>,
}

/// The key at fault in a deserialization error, as messages name it
/// (`groom[0].count`); `toml::Spanned` shows up in the path as a private
/// field, which is dropped.
fn error_key<E>(e: &serde_path_to_error::Error<E>) -> String {
    let key = e.path().to_string().replace(".$__serde_spanned_private_value", "");
    if key == "." {
        String::new()
    } else {
        key
    }
}

/// The largest scene file read: scenes are text that people write.
pub const MAX_SCENE_BYTES: u64 = 64 << 20;

/// A parsed scene file, with what is needed to report errors in it later.
#[derive(Clone, Debug)]
pub struct SceneFile {
    /// What the file says.
    pub desc: SceneDesc,
    /// Where it was read from.
    pub path: PathBuf,
    /// Its text, for locating errors.
    pub source: String,
}

impl SceneFile {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<SceneFile, InputError> {
        let bytes = pelt_strands::files::read_regular(path, MAX_SCENE_BYTES)
            .map_err(|e| InputError::file(path, e.to_string().replacen("cannot read", "cannot read scene", 1)))?;
        let source = String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
            InputError {
                file: path.to_path_buf(),
                line,
                column: 0,
                key: String::new(),
                message: "the scene is not UTF-8 text".into(),
            }
        })?;
        SceneFile::parse(path, source)
    }

    /// Parses scene text; `path` names it in errors and anchors relative paths.
    pub fn parse(path: &Path, source: String) -> Result<SceneFile, InputError> {
        let de = toml::Deserializer::new(&source);
        let desc: SceneDesc = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = error_key(&e);
            let inner = e.into_inner();
            InputError::at_span(path, &source, inner.span(), key, inner.message())
        })?;
        Ok(SceneFile {
            desc,
            path: path.to_path_buf(),
            source,
        })
    }

    /// One more `[[strands]]` entry, given as the TOML text of a document
    /// that holds just it (the Python API's options for strands made from
    /// arrays), read and checked as the scene's own entries are. Errors name
    /// it `strands[index]`, in this file.
    pub fn parse_strands_entry(&self, text: &str, index: usize) -> Result<StrandsDesc, InputError> {
        #[derive(Deserialize)]
        struct Only {
            strands: Vec<StrandsDesc>,
        }
        let only: Result<Only, _> = serde_path_to_error::deserialize(toml::Deserializer::new(text));
        match only {
            Ok(mut o) if o.strands.len() == 1 => Ok(o.strands.remove(0)),
            Ok(o) => Err(InputError::file(
                &self.path,
                format!("{} strands entries given: expected exactly one", o.strands.len()),
            )),
            Err(e) => {
                let key = error_key(&e).replacen("strands[0]", &format!("strands[{index}]"), 1);
                Err(InputError {
                    file: self.path.clone(),
                    line: 0,
                    column: 0,
                    key,
                    message: e.into_inner().message().to_string(),
                })
            }
        }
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
        assert_eq!(s.desc.camera.get_ref().resolution.0[0].get(), 64);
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
