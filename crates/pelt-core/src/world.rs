//! The world: a scene description resolved into things that render.
//!
//! [`World::build`] turns a [`SceneFile`] into a camera, lights, tessellated
//! surfaces and grooms bound to them, reporting cross-reference problems
//! (unknown surface names, unreadable meshes, bad NURBS nets) at the place
//! in the file that caused them.

use glam::DVec3;

use crate::camera::{Camera, Lens};
use crate::error::InputError;
use crate::geometry::{load_obj, MeshShape, NurbsPatch, Shape, Sphere, Surface};
use crate::groom::{Groom, GroomParams};
use crate::scene::{Hiding, Projection, SceneFile};
use crate::shade::{KajiyaKay, Light, Lighting};

/// The most hairs one render takes: hairs are numbered with u32.
pub const MAX_HAIRS: u64 = u32::MAX as u64;

/// Settings of the render itself.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub hiding: Hiding,
    pub renormalization_factor: f64,
    /// Premultiplied RGBA background.
    pub background: [f32; 4],
    pub samples: u32,
    pub max_segment_length: f64,
    pub tile_size: u32,
}

/// Everything a render needs.
#[derive(Clone, Debug)]
pub struct World {
    pub camera: Camera,
    pub lighting: Lighting,
    pub surfaces: Vec<Surface>,
    pub grooms: Vec<Groom>,
    pub settings: RenderSettings,
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

impl World {
    pub fn build(file: &SceneFile) -> Result<World, InputError> {
        let d = &file.desc;
        let cam = d.camera.get_ref();
        let cam_span = d.camera.span();
        let lens = match cam.projection {
            Projection::Perspective => Lens::Perspective {
                fov_y: cam.fov.get().to_radians(),
            },
            Projection::Orthographic => Lens::Orthographic {
                width: cam
                    .width
                    .ok_or_else(|| {
                        file.error(cam_span.clone(), "camera.width", "an orthographic camera needs `width`")
                    })?
                    .get(),
            },
        };
        let [rw, rh] = cam.resolution.map(|r| r.get());
        if (rw as u64) * (rh as u64) > 1 << 28 {
            return Err(file.error(cam_span, "camera.resolution", "more than 2^28 pixels"));
        }
        let camera = Camera::look_at(v3(cam.position.0), v3(cam.look_at.0), v3(cam.up.0), lens, rw, rh)
            .map_err(|m| file.error(cam_span.clone(), "camera", m))?;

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
        };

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
            .map_err(|m| file.error(n.span(), key, m))?;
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

        let mut grooms = Vec::new();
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
                shading: KajiyaKay {
                    diffuse: g.diffuse.get(),
                    specular: g.specular.get(),
                    exponent: g.specular_exponent.get(),
                    specular_color: v3(g.specular_color.0),
                },
            };
            grooms.push(Groom {
                name: g.name.clone().unwrap_or_else(|| format!("groom{i}")),
                surface,
                params,
            });
        }
        if total > MAX_HAIRS {
            return Err(InputError::file(
                &file.path,
                format!("{total} hairs in all: at most {MAX_HAIRS} are supported"),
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
            background: [bg[0] as f32, bg[1] as f32, bg[2] as f32, bg_alpha as f32],
            samples: r.samples.get().min(16),
            max_segment_length: r.max_segment_length.get(),
            tile_size: r.tile_size.get().min(1024),
        };
        Ok(World {
            camera,
            lighting,
            surfaces,
            grooms,
            settings,
        })
    }

    /// Total hairs at density 1.
    pub fn hair_count(&self) -> u64 {
        self.grooms.iter().map(|g| g.params.count).sum()
    }
}
