//! The world: a scene description resolved into things that render.
//!
//! [`World::build`] turns a [`SceneFile`] into a camera, lights, tessellated
//! surfaces and the hair sources (grooms bound to them, strands read from
//! files), reporting cross-reference problems (unknown surface names,
//! unreadable meshes or strand files, bad NURBS nets) at the place in the
//! file that caused them.

use glam::DVec3;

use crate::camera::{Camera, Lens};
use crate::compensation::Compensation;
use crate::defaults;
use crate::error::InputError;
use crate::geometry::{load_obj, point_bounds, union_bounds, MeshShape, NurbsPatch, Shape, Sphere, Surface};
use crate::groom::{Groom, GroomParams};
use crate::hair_bsdf::{sigma_a_from_melanin, HairBsdf, HairParams};
use crate::hide::Hiding;
use crate::imported::{Colors, Follow, ImportedStrands, Placement, Widths};
use crate::limits::{MAX_HAIRS, MAX_PIXELS, MAX_SHADOW_MAP_BYTES};
use crate::particle::{mean_spacing, Emitted, ImportedPoints, ParticleKind, ParticleSource, RadiusLaw, Volume};
use crate::renormalize::Model;
use crate::scene::{
    CameraDesc, Emitter, FiberDesc, Frame, NonNegative, ParticlesDesc, Positive, Projection, RadiusDistribution, Rgb,
    SceneFile, ShadowMapDesc, ShadowMapKind, StrandsDesc, Vec3,
};
use crate::shade::{Light, Lighting};
use crate::shadow::{ShadowDepth, ShadowSpec};
use crate::strand::{Fiber, Profile, Shading, ShadingModel, Strand};

/// Settings of the render itself.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// How kept fragments are ordered in a pixel.
    pub hiding: Hiding,
    /// The scene's renormalization factor RF.
    pub renormalization_factor: f64,
    /// The scene's estimator of T.
    pub renormalization_model: Model,
    /// A geometric compensation instead, if any.
    pub compensation: Compensation,
    /// Narrowest ribbon for `compensation = "opacity"`, pixels.
    pub min_pixel_width: f64,
    /// Whether a compensation pulls colour toward the mean by √(1/RF).
    pub compensation_contrast: bool,
    /// Whether renormalizing by RF > 1 scales each hair's brightness
    /// variation by √(1/RF).
    pub renormalization_contrast: bool,
    /// Premultiplied RGBA background.
    pub background: [f32; 4],
    /// Opaque sub-samples per pixel along each axis.
    pub samples: u32,
    /// Longest diced piece, pixels.
    pub max_segment_length: f64,
    /// Most pixels between shaded vertices of a hair.
    pub shading_rate: f64,
    /// Tile edge, pixels.
    pub tile_size: u32,
}

/// Where hairs come from.
#[derive(Clone, Debug)]
pub enum HairSource {
    /// Grown procedurally on a surface.
    Groom(Groom),
    /// Read from a strand file.
    Strands(ImportedStrands),
}

impl HairSource {
    /// Its name in messages and statistics.
    pub fn name(&self) -> &str {
        match self {
            HairSource::Groom(g) => &g.name,
            HairSource::Strands(s) => &s.name,
        }
    }

    /// Hairs at density 1.
    pub fn count(&self) -> u64 {
        match self {
            HairSource::Groom(g) => g.params.count,
            HairSource::Strands(s) => s.count(),
        }
    }

    /// The cross-section its hairs are drawn with.
    pub fn profile(&self) -> Profile {
        match self {
            HairSource::Groom(g) => g.params.profile,
            HairSource::Strands(s) => s.profile,
        }
    }

    /// How its hairs are lit.
    pub fn shading(&self) -> &Shading {
        match self {
            HairSource::Groom(g) => &g.params.shading,
            HairSource::Strands(s) => &s.shading,
        }
    }

    /// Grows hair `k` of this source into `out`.
    pub fn grow(&self, surfaces: &[Surface], k: u64, out: &mut Strand) {
        match self {
            HairSource::Groom(g) => g.grow(&surfaces[g.surface], k, out),
            HairSource::Strands(s) => s.grow(k, out),
        }
    }

    /// Hair `k`'s points alone into `out`, and what [`HairSource::dress`]
    /// makes its widths, colours and velocity from: with it, the grown
    /// strand bit for bit.
    pub fn grow_shape(&self, surfaces: &[Surface], k: u64, out: &mut Strand) -> crate::strand::Look {
        match self {
            HairSource::Groom(g) => g.grow_shape(&surfaces[g.surface], k, out),
            HairSource::Strands(s) => s.grow_shape(k, out),
        }
    }

    /// The widths, colours and velocity of a hair of `n` points, from its
    /// `look`, into `out` (its points are left alone).
    pub fn dress(&self, look: crate::strand::Look, n: usize, out: &mut Strand) {
        match self {
            HairSource::Groom(g) => g.dress(look, n, out),
            HairSource::Strands(s) => s.dress(look, n, out),
        }
    }

    /// World bounds of everything this source can grow.
    pub fn bounds(&self, surfaces: &[Surface]) -> (DVec3, DVec3) {
        match self {
            HairSource::Groom(g) => {
                let (lo, hi) = surfaces[g.surface].bounds();
                let reach = DVec3::splat(g.params.length * (1.0 + g.params.length_variation));
                (lo - reach, hi + reach)
            }
            HairSource::Strands(s) => s.bounds(),
        }
    }
}

/// Everything a render needs.
#[derive(Clone, Debug)]
pub struct World {
    /// The camera.
    pub camera: Camera,
    /// Ambient light and lights.
    pub lighting: Lighting,
    /// Per light (distant lights first, as in `lighting`): how its deep
    /// opacity map is made, when it casts shadows.
    pub shadow_specs: Vec<Option<ShadowSpec>>,
    /// Opaque surfaces, tessellated.
    pub surfaces: Vec<Surface>,
    /// Grooms in file order, then strand files in file order: the
    /// generation order of `hiding = "unordered"`.
    pub hairs: Vec<HairSource>,
    /// Particle sources in file order, numbered after every hair.
    pub particles: Vec<ParticleSource>,
    /// Warnings from reading strand files, each once.
    pub warnings: Vec<String>,
    /// How to render.
    pub settings: RenderSettings,
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// A `velocity` key: at rest when not given.
fn velocity(v: Option<Vec3>) -> DVec3 {
    v.map_or(DVec3::ZERO, |v| v3(v.0))
}

/// The Kajiya-Kay keys that `[[groom]]` and `[[strands]]` share.
fn shading(diffuse: NonNegative, specular: NonNegative, exponent: Positive, color: Rgb) -> Shading {
    Shading {
        diffuse: diffuse.get(),
        specular: specular.get(),
        exponent: exponent.get(),
        specular_color: v3(color.0),
        fiber: None,
    }
}

/// The fibre of `shading = "hair"`, from its `fiber` table.
fn fiber(model: ShadingModel, desc: Option<&FiberDesc>) -> Option<Fiber> {
    if model != ShadingModel::Hair {
        return None;
    }
    let d = desc.cloned().unwrap_or_default();
    let base = HairParams::DEFAULT;
    let params = HairParams {
        beta_m: d.roughness.map_or(base.beta_m, |r| r[0].get()),
        beta_n: d.roughness.map_or(base.beta_n, |r| r[1].get()),
        alpha: d.cuticle_tilt.map_or(base.alpha, |a| a.get().to_radians()),
    };
    let preset = d.melanin.map(|m| m.concentrations());
    let sigma_a = (preset.is_some() || d.eumelanin.is_some() || d.pheomelanin.is_some()).then(|| {
        let (e, p) = preset.unwrap_or((0.0, 0.0));
        sigma_a_from_melanin(d.eumelanin.map_or(e, |x| x.get()), d.pheomelanin.map_or(p, |x| x.get()))
    });
    let bsdf = HairBsdf::new(params);
    let dual = d
        .multiple_scattering
        .unwrap_or(true)
        .then(|| crate::dual_scattering::DualScattering::of(params, &bsdf));
    Some(Fiber {
        params,
        bsdf,
        sigma_a,
        dual,
    })
}

impl World {
    /// Bounds of everything in the scene (what `frame = "all"` fits):
    /// `(+inf, −inf)` when it is empty.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        scene_bounds(&self.surfaces, &self.hairs, &self.particles)
    }

    /// The camera's tile grid: the units a render composites
    /// independently ([`crate::RenderOptions::tiles`]).
    pub fn tile_grid(&self) -> crate::render::view::TileGrid {
        crate::render::view::TileGrid::new(self.camera.width, self.camera.height, self.settings.tile_size)
    }

    /// Resolves a scene file into a world, with located errors.
    pub fn build(file: &SceneFile) -> Result<World, InputError> {
        World::build_with(file, &[])
    }

    /// [`World::build`], with strands given in memory (the Python API's
    /// numpy arrays) after the file's own: each is placed and styled by
    /// its `[[strands]]` entry as a strand file would be, and that entry's
    /// `file` only names the curves in messages.
    pub fn build_with(file: &SceneFile, extra: &[(&pelt_strands::Curves, &StrandsDesc)]) -> Result<World, InputError> {
        let d = &file.desc;
        let mut lights = Vec::new();
        for l in &d.distant_light {
            lights.push(Light::Distant {
                direction: v3(l.direction.0).normalize(),
                radiance: v3(l.color.0) * l.intensity.get(),
            });
        }
        for l in &d.point_light {
            lights.push(Light::Point {
                position: v3(l.position.0),
                intensity: v3(l.color.0) * l.intensity.get(),
            });
        }
        let lighting = Lighting {
            ambient: v3(d.ambient.color.0) * d.ambient.intensity.get(),
            lights,
            shadows: Vec::new(),
        };
        // Distant lights come first in `lights`, then point lights: their
        // specs index alike.
        let mut shadow_specs = Vec::new();
        for (i, l) in d.distant_light.iter().enumerate() {
            shadow_specs.push(shadow_spec(
                file,
                &format!("distant_light[{i}]"),
                l.shadows,
                l.shadow_map,
            )?);
        }
        for (i, l) in d.point_light.iter().enumerate() {
            shadow_specs.push(shadow_spec(
                file,
                &format!("point_light[{i}]"),
                l.shadows,
                l.shadow_map,
            )?);
        }

        let mut surfaces: Vec<Surface> = Vec::new();
        for (i, n) in d.nurbs.iter().enumerate() {
            let key = format!("nurbs[{i}]");
            let nd = n.get_ref();
            let points = nd
                .control_points
                .iter()
                .map(|r| r.iter().map(|p| v3(p.0)).collect())
                .collect();
            let weights = nd
                .weights
                .as_ref()
                .map(|w| w.iter().map(|r| r.iter().map(|x| x.get()).collect()).collect());
            let knots = [
                nd.knots_u.as_ref().map(|k| k.iter().map(|x| x.get()).collect()),
                nd.knots_v.as_ref().map(|k| k.iter().map(|x| x.get()).collect()),
            ];
            let patch = NurbsPatch::new(
                [nd.degree_u.get() as usize, nd.degree_v.get() as usize],
                points,
                weights,
                knots,
                nd.tessellation.get() as usize,
            )
            .map_err(|m| file.error(n.span(), key, m.to_string()))?;
            surfaces.push(Surface::new(nd.name.clone(), nd.color.0, Shape::Nurbs(patch)));
        }
        for s in &d.sphere {
            let shape = Shape::Sphere(Sphere {
                center: v3(s.center.0),
                radius: s.radius.get(),
                tessellation: s.tessellation.get(),
            });
            surfaces.push(Surface::new(s.name.clone(), s.color.0, shape));
        }
        for (i, m) in d.mesh.iter().enumerate() {
            let path = file.resolve(m.file.get_ref());
            let mesh = load_obj(&path, m.scale.get(), v3(m.translate.0)).map_err(|e| {
                file.error(
                    m.file.span(),
                    format!("mesh[{i}].file"),
                    format!("{}: {e}", path.display()),
                )
            })?;
            surfaces.push(Surface::new(
                m.name.clone(),
                m.color.0,
                Shape::Mesh(MeshShape::new(mesh)),
            ));
        }
        for (i, s) in surfaces.iter().enumerate() {
            if surfaces[..i].iter().any(|o| o.name == s.name) {
                return Err(InputError::file(
                    &file.path,
                    format!("two surfaces are named '{}'", s.name),
                ));
            }
        }

        let mut hairs = Vec::new();
        let mut total: u64 = 0;
        for (i, g) in d.groom.iter().enumerate() {
            let name = g.surface.get_ref();
            let surface = surfaces.iter().position(|s| &s.name == name).ok_or_else(|| {
                let known: Vec<&str> = surfaces.iter().map(|s| s.name.as_str()).collect();
                file.error(
                    g.surface.span(),
                    format!("groom[{i}].surface"),
                    format!("no surface is named '{name}' (surfaces: {})", known.join(", ")),
                )
            })?;
            total = total.saturating_add(g.count);
            let root_width = g.root_width.get();
            let params = GroomParams {
                count: g.count,
                seed: g.seed,
                length: g.length.get(),
                length_variation: g.length_variation.get(),
                root_width,
                tip_width: g.tip_width.map_or(root_width, |w| w.get()),
                segments: g.segments.get(),
                comb: g.comb.map(|c| v3(c.0).normalize()),
                comb_weight: g.comb_weight.get(),
                jitter: g.jitter.get(),
                gravity: g.gravity.get(),
                gravity_direction: v3(g.gravity_direction.0).normalize(),
                curl: g.curl.get(),
                curl_turns: g.curl_turns.get(),
                root_color: v3(g.root_color.0),
                tip_color: v3(g.tip_color.unwrap_or(g.root_color).0),
                color_variation: g.color_variation.get(),
                clump_size: g.clump_size.get(),
                clump_width_variation: g.clump_width_variation.get(),
                clump: g.clump.get(),
                shading: Shading {
                    fiber: fiber(g.shading, g.fiber.as_ref()),
                    ..shading(g.diffuse, g.specular, g.specular_exponent, g.specular_color)
                },
                profile: g.profile,
                velocity: velocity(g.velocity),
            };
            hairs.push(HairSource::Groom(Groom {
                name: g.name.clone().unwrap_or_else(|| format!("groom{i}")),
                surface,
                params,
            }));
        }
        let mut warnings = Vec::new();
        for (i, sd) in d.strands.iter().enumerate() {
            let imported = load_strands(file, i, sd, &mut warnings)?;
            total = total.saturating_add(imported.count());
            hairs.push(HairSource::Strands(imported));
        }
        for (j, (curves, sd)) in extra.iter().enumerate() {
            let i = d.strands.len() + j;
            let imported = place_strands((*curves).clone(), sd, sd.file.get_ref(), i).map_err(|(k, m)| InputError {
                file: file.path.clone(),
                line: 0,
                column: 0,
                key: format!("strands[{i}].{k}"),
                message: m,
            })?;
            total = total.saturating_add(imported.count());
            hairs.push(HairSource::Strands(imported));
        }
        let mut particles = Vec::new();
        for (i, pd) in d.particles.iter().enumerate() {
            let source = load_particles(file, i, pd, &surfaces)?;
            total = total.saturating_add(source.count());
            particles.push(source);
        }
        if total > MAX_HAIRS {
            return Err(InputError::file(
                &file.path,
                format!("{total} hairs and particles in all: at most {MAX_HAIRS} are supported"),
            ));
        }

        let r = &d.render;
        let bg = r.background.0;
        let bg_alpha = r
            .background_alpha
            .map_or(if bg == [0.0; 3] { 0.0 } else { 1.0 }, |a| a.get());
        let settings = RenderSettings {
            hiding: r.hiding,
            renormalization_factor: r.renormalization_factor.get(),
            renormalization_model: r.renormalization_model,
            compensation: r.compensation,
            min_pixel_width: r.min_pixel_width.get(),
            compensation_contrast: r.compensation_contrast,
            renormalization_contrast: r.renormalization_contrast,
            background: [bg[0] as f32, bg[1] as f32, bg[2] as f32, bg_alpha as f32],
            samples: r.samples.get().min(defaults::MAX_SAMPLES),
            max_segment_length: r.max_segment_length.get(),
            shading_rate: r.shading_rate.get(),
            tile_size: r.tile_size.get().min(defaults::MAX_TILE_SIZE),
        };
        let mut camera = build_camera(file, &surfaces, &hairs, &particles)?;
        camera.shutter = d.camera.get_ref().shutter.0;
        Ok(World {
            camera,
            lighting,
            shadow_specs,
            surfaces,
            hairs,
            particles,
            warnings,
            settings,
        })
    }

    /// Total hairs at density 1.
    pub fn hair_count(&self) -> u64 {
        self.hairs.iter().map(|h| h.count()).sum()
    }

    /// Total particles at density 1.
    pub fn particle_count(&self) -> u64 {
        self.particles.iter().map(|p| p.count()).sum()
    }
}

/// The camera, placed by the scene or fitted to everything (`frame = "all"`).
/// Bounds of everything in a scene: its surfaces and the reach of every
/// hair and particle source; `(+inf, −inf)` when it is empty.
fn scene_bounds(surfaces: &[Surface], hairs: &[HairSource], particles: &[ParticleSource]) -> (DVec3, DVec3) {
    union_bounds(
        surfaces
            .iter()
            .map(|s| s.bounds())
            .chain(hairs.iter().map(|x| x.bounds(surfaces)))
            .chain(particles.iter().map(|x| x.bounds(surfaces))),
    )
}

fn build_camera(
    file: &SceneFile,
    surfaces: &[Surface],
    hairs: &[HairSource],
    particles: &[ParticleSource],
) -> Result<Camera, InputError> {
    let cam: &CameraDesc = file.desc.camera.get_ref();
    let span = file.desc.camera.span();
    let err = |key: &str, m: String| file.error(span.clone(), key, m);
    let [w, h] = cam.resolution.map(|r| r.get());
    if (w as u64) * (h as u64) > MAX_PIXELS {
        return Err(err("camera.resolution", format!("more than {MAX_PIXELS} pixels")));
    }
    let aspect = w as f64 / h as f64;
    let up = v3(cam.up.0);
    let mut lens = match cam.projection {
        Projection::Perspective => Lens::Perspective {
            fov_y: cam.fov.get().to_radians(),
        },
        Projection::Orthographic => Lens::Orthographic {
            width: cam.width.map_or(1.0, |w| w.get()),
        },
    };
    let (position, target) = match cam.frame {
        None => {
            let (Some(p), Some(t)) = (cam.position, cam.look_at) else {
                return Err(err(
                    "camera",
                    "`position` and `look_at` are required unless `frame` is set".into(),
                ));
            };
            if cam.projection == Projection::Orthographic && cam.width.is_none() {
                return Err(err("camera.width", "an orthographic camera needs `width`".into()));
            }
            (v3(p.0), v3(t.0))
        }
        Some(Frame::All) => {
            let dir = match (cam.direction, cam.position, cam.look_at) {
                (Some(d), _, _) => v3(d.0).normalize(),
                (None, Some(p), Some(t)) => (v3(t.0) - v3(p.0))
                    .try_normalize()
                    .ok_or_else(|| err("camera", "look_at must differ from position".into()))?,
                _ => DVec3::NEG_Z,
            };
            let (lo, hi) = scene_bounds(surfaces, hairs, particles);
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(err("camera.frame", "there is nothing in the scene to frame".into()));
            }
            let centre = 0.5 * (lo + hi);
            let grow = 1.0 + cam.margin.get();
            // The camera's axes for this direction, to fit the box's corners.
            let right = dir
                .cross(up)
                .try_normalize()
                .ok_or_else(|| err("camera", "up must not be parallel to the viewing direction".into()))?;
            let true_up = right.cross(dir);
            let corners = (0..8).map(|c| {
                let p = DVec3::new(
                    if c & 1 == 0 { lo.x } else { hi.x },
                    if c & 2 == 0 { lo.y } else { hi.y },
                    if c & 4 == 0 { lo.z } else { hi.z },
                ) - centre;
                (p.dot(right) * grow, p.dot(true_up) * grow, p.dot(dir))
            });
            match lens {
                Lens::Perspective { fov_y } => {
                    // Far enough that every corner projects inside the view.
                    let tan_v = (0.5 * fov_y).tan();
                    let tan_h = tan_v * aspect;
                    let dist = corners
                        .map(|(x, y, z)| (x.abs() / tan_h).max(y.abs() / tan_v) - z)
                        .fold(1e-9, f64::max);
                    (centre - dir * dist, centre)
                }
                Lens::Orthographic { .. } => {
                    let (mut half_w, mut depth) = (1e-9f64, 1e-9f64);
                    for (x, y, z) in corners {
                        half_w = half_w.max(x.abs()).max(y.abs() * aspect);
                        depth = depth.max(z.abs());
                    }
                    lens = Lens::Orthographic { width: 2.0 * half_w };
                    (centre - dir * (2.0 * depth + 1.0), centre)
                }
            }
        }
    };
    let reach = (target - position).length_squared();
    if cam.frame.is_some() && !(position.is_finite() && target.is_finite() && reach.is_finite() && reach > 0.0) {
        // Bounds so large that the fitted distance overflows.
        return Err(err(
            "camera.frame",
            "the scene is too large to frame: its bounds overflow when the camera backs away to fit them".into(),
        ));
    }
    Camera::look_at(position, target, up, lens, w, h).map_err(|m| err("camera", m.to_string()))
}

/// The shadow map a light at `key` asks for, if it casts shadows; one
/// over [`MAX_SHADOW_MAP_BYTES`] is an error.
fn shadow_spec(
    file: &SceneFile,
    key: &str,
    shadows: bool,
    map: Option<ShadowMapDesc>,
) -> Result<Option<ShadowSpec>, InputError> {
    if !shadows {
        return Ok(None);
    }
    let map = map.unwrap_or_default();
    let at = |field: &str, message: String| {
        InputError::at_span(
            &file.path,
            &file.source,
            None,
            format!("{key}.shadow_map.{field}"),
            message,
        )
    };
    let s = match map.kind.unwrap_or(ShadowMapKind::Opacity) {
        ShadowMapKind::Opacity => {
            if map.fragments.is_some() {
                return Err(at("fragments", "applies to kind = \"deep\" only".into()));
            }
            ShadowSpec {
                resolution: map.resolution.map_or(ShadowSpec::DEFAULT.resolution, |r| r.get()),
                depth: ShadowDepth::Layers {
                    layers: map.layers.map_or(ShadowSpec::DEFAULT_LAYERS, |r| r.get()),
                    spacing: map.spacing.map(|s| s.get()),
                },
            }
        }
        ShadowMapKind::Deep => {
            for (field, given) in [("layers", map.layers.is_some()), ("spacing", map.spacing.is_some())] {
                if given {
                    return Err(at(
                        field,
                        "applies to kind = \"opacity\" only; a deep map keeps `fragments` instead".into(),
                    ));
                }
            }
            ShadowSpec {
                resolution: map.resolution.map_or(ShadowSpec::DEEP.resolution, |r| r.get()),
                depth: ShadowDepth::Fragments {
                    kept: map.fragments.map_or(ShadowSpec::DEFAULT_KEPT, |r| r.get()),
                },
            }
        }
    };
    let bytes = s.max_bytes();
    if bytes > MAX_SHADOW_MAP_BYTES {
        let (count, what) = match s.depth {
            ShadowDepth::Layers { layers, .. } => (layers, "layers"),
            ShadowDepth::Fragments { kept } => (kept, "fragments kept"),
        };
        return Err(at(
            "resolution",
            format!(
                "a {0}×{0} shadow map of {1} {what} can take {2} MiB, more than the {3} MiB a map may: \
                 lower its resolution or {what}",
                s.resolution,
                count,
                bytes >> 20,
                MAX_SHADOW_MAP_BYTES >> 20
            ),
        ));
    }
    Ok(Some(s))
}

/// Reads and places one `[[strands]]` entry.
fn load_strands(
    file: &SceneFile,
    i: usize,
    sd: &StrandsDesc,
    warnings: &mut Vec<String>,
) -> Result<ImportedStrands, InputError> {
    let key = format!("strands[{i}]");
    let path = file.resolve(sd.file.get_ref());
    let read = pelt_strands::read_selected(&path, &sd.usd_select())
        .map_err(|e| file.error(sd.file.span(), format!("{key}.file"), e.to_string()))?;
    for w in &read.warnings {
        warnings.push(format!("{}: {w}", path.display()));
    }
    place_strands(read.curves, sd, &path.display().to_string(), i)
        .map_err(|(k, m)| file.error(sd.file.span(), format!("{key}.{k}"), m))
}

/// Places and styles curves as `[[strands]]` entry `i` says; `what` names
/// them in messages. Errors are (the entry's key, message).
fn place_strands(
    s: pelt_strands::Curves,
    sd: &StrandsDesc,
    what: &str,
    i: usize,
) -> Result<ImportedStrands, (&'static str, String)> {
    if s.is_empty() {
        return Err(("file", format!("{what}: no strands")));
    }
    let place = Placement::new(v3(sd.scale.0), v3(sd.rotate.0), v3(sd.translate.0));
    // Kept as the file gives them: 12 bytes a point, with widths and
    // colours up to 28.
    fits_in_memory(s.points.len(), 28, what).map_err(|m| ("file", m))?;

    // Width: the scene's, or the file's scaled with the geometry.
    let widths = match (sd.width, s.widths) {
        (Some(w), _) => Widths::Uniform(w.get()),
        (None, Some(fw)) => Widths::File {
            widths: fw,
            length_scale: place.length_scale(),
            width_scale: sd.width_scale.get(),
        },
        (None, None) => return Err(("width", format!("{what} has no widths: set `width` (world units)"))),
    };
    if let Some((k, w)) = (0..s.points.len())
        .map(|k| (k, widths.at(k)))
        .find(|(_, w)| !(w.is_finite() && *w > 0.0 && *w <= 1e6))
    {
        return Err((
            "width_scale",
            format!("{what}: point {k} gets width {w} after scaling: expected a number > 0 and <= 1e6 (world units)"),
        ));
    }
    let colors = match (sd.root_color, s.colors) {
        (Some(root), _) => Colors::Graded {
            root: v3(root.0),
            tip: v3(sd.tip_color.unwrap_or(root).0),
        },
        (None, Some(fc)) => Colors::File(fc),
        (None, None) => Colors::Uniform(v3(defaults::STRAND_COLOR)),
    };
    let (lo, hi) = union_bounds(s.points.iter().map(|p| {
        let q = place.apply_file(*p);
        (q, q)
    }));
    let follow = Follow {
        count: sd.follow_hairs.get(),
        radius: sd
            .follow_radius
            .map_or(defaults::FOLLOW_RADIUS_FRACTION * (hi - lo).length(), |r| r.get()),
        tip_spread: sd.follow_tip_spread.get(),
    };
    Ok(ImportedStrands {
        name: sd.name.clone().unwrap_or_else(|| format!("strands{i}")),
        points: s.points,
        placement: place,
        offsets: s.offsets,
        widths,
        taper: sd.taper.get(),
        colors,
        guide_bounds: (lo, hi),
        follow,
        color_variation: sd.color_variation.get(),
        seed: sd.seed,
        shading: Shading {
            fiber: fiber(sd.shading, sd.fiber.as_ref()),
            ..shading(sd.diffuse, sd.specular, sd.specular_exponent, sd.specular_color)
        },
        profile: sd.profile,
        velocity: velocity(sd.velocity),
    })
}

/// Whether `points` of a file, at `bytes` each in memory, fit the memory
/// budget before anything is allocated; `what` names the file in the error.
fn fits_in_memory(points: usize, bytes: u64, what: &str) -> Result<(), String> {
    let need = (points as u64).saturating_mul(bytes);
    let budget = crate::limits::default_memory_budget();
    if need > budget {
        return Err(format!(
            "{what}: {points} points need {:.2} GiB, over the {:.2} GiB budget",
            need as f64 / (1u64 << 30) as f64,
            budget as f64 / (1u64 << 30) as f64
        ));
    }
    Ok(())
}

/// A file's points placed in the world. With what goes with them they
/// take about 56 bytes a point, which must fit the memory budget before
/// anything is allocated; `what` names the file in the error.
fn world_points(points: &[[f32; 3]], place: &Placement, what: &str) -> Result<Vec<DVec3>, String> {
    fits_in_memory(points.len(), 56, what)?;
    Ok(points.iter().map(|&p| place.apply_file(p)).collect())
}

/// Resolves one `[[particles]]` entry: an emitter, or a point file read
/// and placed.
fn load_particles(
    file: &SceneFile,
    i: usize,
    spanned: &toml::Spanned<ParticlesDesc>,
    surfaces: &[Surface],
) -> Result<ParticleSource, InputError> {
    let key = format!("particles[{i}]");
    let pd = spanned.get_ref();
    let at = |span: std::ops::Range<usize>, k: &str, m: String| file.error(span, format!("{key}.{k}"), m);
    let whole = |k: &str, m: String| at(spanned.span(), k, m);
    let name = pd.name.clone().unwrap_or_else(|| format!("particles{i}"));
    let emission = v3(pd.emission.0);
    let spread = pd.radius_spread.get();
    let limit = match pd.radius_distribution {
        RadiusDistribution::Constant => f64::INFINITY,
        RadiusDistribution::Uniform => 1.0,
        RadiusDistribution::Lognormal => 3.0,
    };
    if spread > limit {
        return Err(whole(
            "radius_spread",
            format!(
                "{spread} is too wide for a {} distribution: at most {limit}",
                pd.radius_distribution.name()
            ),
        ));
    }
    let kind = match (&pd.emitter, &pd.file) {
        (Some(_), Some(f)) => {
            return Err(at(f.span(), "file", "give either `emitter` or `file`, not both".into()));
        }
        (None, None) => {
            return Err(whole(
                "emitter",
                "particles need an `emitter` (box, sphere, surface) or a point `file`".into(),
            ));
        }
        (Some(kind), None) => {
            let count = pd
                .count
                .ok_or_else(|| whole("count", "an emitter needs `count`, the particles at density 1".into()))?;
            let radius = pd
                .radius
                .ok_or_else(|| whole("radius", "an emitter needs `radius`, world units".into()))?;
            let need = |v: Option<Vec3>, k: &str| {
                v.map(|v| v3(v.0))
                    .ok_or_else(|| whole(k, format!("a {} emitter needs `{k}`", kind.get_ref().name())))
            };
            let volume = match kind.get_ref() {
                Emitter::Box => {
                    let (min, max) = (need(pd.min, "min")?, need(pd.max, "max")?);
                    if !(min.cmple(max).all()) {
                        return Err(whole("max", format!("box max {max} is below min {min} on some axis")));
                    }
                    Volume::Box { min, max }
                }
                Emitter::Sphere => Volume::Ball {
                    center: need(pd.center, "center")?,
                    radius: pd
                        .extent
                        .ok_or_else(|| whole("extent", "a sphere emitter needs `extent`, the ball's radius".into()))?
                        .get(),
                },
                Emitter::Surface => {
                    let s = pd.surface.as_ref().ok_or_else(|| {
                        whole("surface", "a surface emitter needs `surface`, a surface's name".into())
                    })?;
                    let surface = surfaces.iter().position(|x| &x.name == s.get_ref()).ok_or_else(|| {
                        let known: Vec<&str> = surfaces.iter().map(|x| x.name.as_str()).collect();
                        at(
                            s.span(),
                            "surface",
                            format!("no surface is named '{}' (surfaces: {})", s.get_ref(), known.join(", ")),
                        )
                    })?;
                    Volume::Surface {
                        surface,
                        height: pd.height.get(),
                    }
                }
            };
            ParticleKind::Emitted(Emitted {
                count,
                seed: pd.seed,
                volume,
                radius: RadiusLaw {
                    radius: radius.get(),
                    distribution: pd.radius_distribution,
                    spread,
                },
                albedo: v3(pd.color.map_or(defaults::PARTICLE_COLOR, |c| c.0)),
                color_variation: pd.color_variation.get(),
                opacity: pd.opacity.map_or(1.0, |o| o.get()),
                velocity: velocity(pd.velocity),
                velocity_jitter: pd.velocity_jitter.get(),
            })
        }
        (None, Some(f)) => ParticleKind::Points(load_points(file, &key, f, pd)?),
    };
    Ok(ParticleSource { name, kind, emission })
}

/// Reads a point file and places it as `[[particles]]` entry `key` says.
fn load_points(
    file: &SceneFile,
    key: &str,
    f: &toml::Spanned<String>,
    pd: &ParticlesDesc,
) -> Result<ImportedPoints, InputError> {
    let path = file.resolve(f.get_ref());
    let err = |m: String| file.error(f.span(), format!("{key}.file"), m);
    let (_, pts) = pelt_strands::points::read(&path).map_err(|e| err(e.to_string()))?;
    let place = Placement::new(v3(pd.scale.0), v3(pd.rotate.0), v3(pd.translate.0));
    let positions = world_points(&pts.positions, &place, &path.display().to_string()).map_err(err)?;
    let radii: Vec<f32> = match (pd.radius, &pts.radii) {
        (Some(r), _) => vec![r.get() as f32],
        (None, Some(fr)) => {
            let s = place.length_scale() * pd.radius_scale.get();
            fr.iter().map(|&r| (r as f64 * s) as f32).collect()
        }
        (None, None) => {
            return Err(err(format!(
                "{} has no radii (radius, pscale or width): set `radius` (world units)",
                path.display()
            )))
        }
    };
    if let Some((k, r)) = radii
        .iter()
        .enumerate()
        .find(|(_, r)| !(r.is_finite() && **r > 0.0 && **r <= 1e6))
    {
        return Err(err(format!(
            "{}: point {k} gets radius {r} after scaling: expected a number > 0 and <= 1e6 (world units)",
            path.display()
        )));
    }
    let albedo = match (pd.color, pts.colors) {
        (Some(c), _) => vec![c.0.map(|x| x as f32)],
        (None, Some(c)) => c,
        (None, None) => vec![defaults::PARTICLE_COLOR.map(|x| x as f32)],
    };
    let opacity = match (pd.opacity, pts.opacities) {
        (Some(o), _) => vec![o.get() as f32],
        (None, Some(o)) => o,
        (None, None) => vec![1.0],
    };
    // Velocities turn with the points (and scale with them).
    let velocity = match (pd.velocity, pts.velocities) {
        (Some(v), _) => vec![v.0.map(|x| x as f32)],
        (None, Some(vs)) => vs
            .iter()
            .map(|v| {
                let w = place.apply_vector(DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64));
                [w.x as f32, w.y as f32, w.z as f32]
            })
            .collect(),
        (None, None) => vec![[0.0; 3]],
    };
    let (lo, hi) = point_bounds(&positions);
    let spread = pd
        .spread
        .map_or_else(|| mean_spacing(lo, hi, positions.len()), |s| s.get());
    Ok(ImportedPoints {
        positions,
        radii,
        albedo,
        opacity,
        velocity,
        spread,
        seed: pd.seed,
        color_variation: pd.color_variation.get(),
        velocity_jitter: pd.velocity_jitter.get(),
    })
}
