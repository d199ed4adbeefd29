//! The opaque layer: surfaces rasterized into an antialiased z-buffer.
//!
//! Every pixel holds `samples × samples` sub-samples on a regular grid. Each
//! sub-sample keeps the nearest opaque depth and its Lambert colour; the
//! pixel's surface colour and alpha are their box-filtered average. The
//! depths stay: hair hiding asks, per pixel, for the fraction of sub-samples
//! that lie behind a hair fragment ([`ZBuffer::visible_fraction`]), which is
//! what makes hair count only partly at a surface silhouette.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::camera::Camera;
use crate::geometry::Surface;
use crate::shade::Lighting;

/// Relative depth tolerance in favour of hair. Roots lie on the exact
/// surface while the z-buffer holds its tessellation; without a margin the
/// root pixels of every hair would flicker in and out.
pub const DEPTH_BIAS: f64 = 1e-4;

/// Whether something at `depth` is in front of a sub-sample of opaque
/// depth `z` (by [`DEPTH_BIAS`] in its favour).
#[inline]
fn in_front_of(depth: f64, z: f32) -> bool {
    depth <= z as f64 * (1.0 + DEPTH_BIAS)
}

/// Sub-sample depths of the opaque surfaces, +inf where there is none.
#[derive(Clone, Debug)]
pub struct ZBuffer {
    /// Raster width, pixels.
    pub width: u32,
    /// Raster height, pixels.
    pub height: u32,
    /// Sub-samples per pixel along each axis.
    pub samples: u32,
    depth: Vec<f32>,
    /// Each pixel's nearest sub-sample depth (NaN if one is NaN or −inf), taken as
    /// the surfaces are rasterized: what is in front of it is in front of
    /// all of them, with no sub-sample read.
    nearest: Vec<f32>,
}

/// Which of a pixel's opaque sub-samples something at a given depth is in
/// front of: bit `sy·samples + sx` for the sub-sample at ((sx + ½)/samples,
/// (sy + ½)/samples) of the pixel. Exact hiding measures a hair's overlap
/// only where it is seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InFront {
    /// Sub-samples per pixel along each axis; 0 for [`InFront::ALL`].
    pub samples: u32,
    /// One bit a sub-sample (at most 16 × 16).
    pub bits: [u64; 4],
}

impl InFront {
    /// In front of the whole pixel.
    pub const ALL: InFront = InFront {
        samples: 0,
        bits: [u64::MAX; 4],
    };

    /// The share of the sub-samples it is in front of.
    pub fn fraction(&self) -> f64 {
        if self.samples == 0 {
            return 1.0;
        }
        let n = self.bits.iter().map(|b| b.count_ones()).sum::<u32>();
        n as f64 / (self.samples * self.samples) as f64
    }

    /// The same reflected in the pixel's diagonal: sub-sample (sx, sy)'s
    /// bit at (sy, sx).
    pub fn transposed(&self) -> InFront {
        if self.samples == 0 {
            return *self;
        }
        let s = self.samples;
        let mut t = InFront {
            samples: s,
            bits: [0; 4],
        };
        for sy in 0..s {
            for sx in 0..s {
                if self.at(sx, sy) {
                    t.set((sx * s + sy) as usize);
                }
            }
        }
        t
    }

    /// Marks sub-sample `i` (`sy·samples + sx`) as one it is in front of.
    fn set(&mut self, i: usize) {
        self.bits[i / 64] |= 1 << (i % 64);
    }

    /// Whether sub-sample (sx, sy) is behind nothing opaque.
    pub fn at(&self, sx: u32, sy: u32) -> bool {
        if self.samples == 0 {
            return true;
        }
        let i = (sy * self.samples + sx) as usize;
        self.bits[i / 64] >> (i % 64) & 1 == 1
    }
}

impl ZBuffer {
    /// The sub-samples of pixel (x, y) that something at `depth` is in
    /// front of, by the same test as [`ZBuffer::visible_fraction`]; `ALL`
    /// when it is in front of every one.
    pub fn in_front(&self, x: u32, y: u32, depth: f64) -> InFront {
        if self.in_front_of_all(x, y, depth) {
            return InFront::ALL;
        }
        let mut mask = InFront {
            samples: self.samples,
            bits: [0; 4],
        };
        let mut all = true;
        for (i, &z) in self.pixel_samples(x, y).iter().enumerate() {
            if in_front_of(depth, z) {
                mask.set(i);
            } else {
                all = false;
            }
        }
        if all {
            InFront::ALL
        } else {
            mask
        }
    }

    /// Whether no opaque surface was drawn in any pixel of `rect`: there,
    /// what is at a depth is in front of the whole pixel or, at a NaN
    /// depth, of none of it, with no pixel read
    /// ([`ZBuffer::clear_visible`]). False for a rectangle not inside the
    /// raster.
    pub fn clear_in(&self, rect: crate::coverage::PixelRect) -> bool {
        let inside =
            rect.x0 >= 0 && rect.y0 >= 0 && rect.x1 as i64 <= self.width as i64 && rect.y1 as i64 <= self.height as i64;
        let w = self.width as usize;
        inside
            && (rect.y0..rect.y1).all(|y| {
                let row = y as usize * w;
                self.nearest
                    .get(row + rect.x0 as usize..row + rect.x1 as usize)
                    .is_some_and(|r| r.iter().all(|&z| z == f32::INFINITY))
            })
    }

    /// [`ZBuffer::visible_fraction`] at `depth` in a pixel where no surface
    /// was drawn (`clear_in` its rectangle): 1, or 0 at a NaN depth.
    #[inline]
    pub fn clear_visible(depth: f64) -> f64 {
        if in_front_of(depth, f32::INFINITY) {
            1.0
        } else {
            0.0
        }
    }

    /// Whether something at `depth` is in front of every sub-sample of
    /// pixel (x, y): of the nearest, the test being monotone in depth.
    #[inline]
    fn in_front_of_all(&self, x: u32, y: u32, depth: f64) -> bool {
        let i = y as usize * self.width as usize + x as usize;
        self.nearest.get(i).is_some_and(|&z| in_front_of(depth, z))
    }

    fn pixel_samples(&self, x: u32, y: u32) -> &[f32] {
        let s2 = (self.samples * self.samples) as usize;
        if self.depth.is_empty() {
            return &NO_SURFACE[..s2];
        }
        let i = (y as usize * self.width as usize + x as usize) * s2;
        &self.depth[i..i + s2]
    }

    /// The fraction of pixel (x, y) where something at `depth` is in front
    /// of every opaque surface.
    pub fn visible_fraction(&self, x: u32, y: u32, depth: f64) -> f64 {
        if self.in_front_of_all(x, y, depth) {
            return 1.0;
        }
        let s = self.pixel_samples(x, y);
        let visible = s.iter().filter(|&&z| in_front_of(depth, z)).count();
        visible as f64 / s.len() as f64
    }
}

/// A pixel's sub-samples where no surface was drawn at all: a render of
/// hair alone keeps no depths (64 MB at 1024² and 4 × 4 sub-samples).
static NO_SURFACE: [f32; 256] = [f32::INFINITY; 256];

/// The rasterized opaque surfaces.
#[derive(Clone, Debug)]
pub struct OpaqueLayer {
    /// Sub-sample depths, for hiding hair.
    pub zbuffer: ZBuffer,
    /// Premultiplied RGBA per pixel: alpha is the covered fraction.
    pub rgba: Vec<[f32; 4]>,
    /// Nearest depth per pixel, +inf where no surface is seen.
    pub z: Vec<f32>,
}

struct ScreenTriangle {
    p: [DVec2; 3],
    depth: [f64; 3],
    world: [DVec3; 3],
    normal: [DVec3; 3],
    albedo: DVec3,
    lo: DVec2,
    hi: DVec2,
}

/// Rasterizes all surfaces, in parallel over bands of `band` rows.
pub fn rasterize(surfaces: &[Surface], camera: &Camera, lighting: &Lighting, samples: u32, band: u32) -> OpaqueLayer {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let s = samples as usize;
    let s2 = s * s;
    let triangles = project_triangles(surfaces, camera);
    let band = band.max(1) as usize;

    let mut rgba = vec![[0.0f32; 4]; w * h];
    let mut z = vec![f32::INFINITY; w * h];
    let mut nearest = vec![f32::INFINITY; w * h];
    // Nothing opaque: every sub-sample would be +inf, which
    // `pixel_samples` answers without storing them (and no band is drawn).
    let mut depth = if triangles.is_empty() {
        Vec::new()
    } else {
        vec![f32::INFINITY; w * h * s2]
    };

    depth
        .par_chunks_mut(w * band * s2)
        .zip(rgba.par_chunks_mut(w * band))
        .zip(z.par_chunks_mut(w * band))
        .zip(nearest.par_chunks_mut(w * band))
        .enumerate()
        .for_each(|(b, (((depth, rgba), z), nearest))| {
            let y0 = b * band;
            let rows = rgba.len() / w;
            let ylo = y0 as f64;
            let yhi = (y0 + rows) as f64;
            let mut touching = triangles.iter().filter(|t| t.hi.y >= ylo && t.lo.y < yhi).peekable();
            if touching.peek().is_none() {
                return; // the band keeps its +inf depths and empty pixels
            }
            let mut color = vec![DVec3::ZERO; w * rows * s2];
            for t in touching {
                draw(t, camera, lighting, s, w, y0, rows, depth, &mut color);
            }
            for (i, px) in rgba.iter_mut().enumerate() {
                let (mut c, mut covered, mut zmin, mut odd) = (DVec3::ZERO, 0usize, f32::INFINITY, false);
                for k in i * s2..(i + 1) * s2 {
                    if depth[k].is_finite() {
                        c += color[k];
                        covered += 1;
                        zmin = zmin.min(depth[k]);
                    }
                    odd |= depth[k].is_nan() || depth[k] == f32::NEG_INFINITY;
                }
                let c = c / s2 as f64;
                *px = [c.x as f32, c.y as f32, c.z as f32, covered as f32 / s2 as f32];
                z[i] = zmin;
                // The nearest of every sub-sample (+inf where none is
                // finite), or NaN where one is NaN or −inf, so that no
                // test is answered from it.
                nearest[i] = if odd { f32::NAN } else { zmin };
            }
        });

    OpaqueLayer {
        zbuffer: ZBuffer {
            width: camera.width,
            height: camera.height,
            samples,
            depth,
            nearest,
        },
        rgba,
        z,
    }
}

fn project_triangles(surfaces: &[Surface], camera: &Camera) -> Vec<ScreenTriangle> {
    let mut out = Vec::new();
    for surface in surfaces {
        let mesh = &surface.tessellation;
        let albedo = DVec3::from_array(surface.color);
        for tri in &mesh.triangles {
            let idx = tri.map(|i| i as usize);
            let world = idx.map(|i| mesh.positions[i]);
            let (Some(a), Some(b), Some(c)) = (
                camera.project(world[0]),
                camera.project(world[1]),
                camera.project(world[2]),
            ) else {
                continue; // crosses the near plane
            };
            let p = [a.xy, b.xy, c.xy];
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            if hi.x < 0.0 || hi.y < 0.0 || lo.x > camera.width as f64 || lo.y > camera.height as f64 {
                continue;
            }
            out.push(ScreenTriangle {
                p,
                depth: [a.depth, b.depth, c.depth],
                world,
                normal: idx.map(|i| mesh.normals[i]),
                albedo,
                lo,
                hi,
            });
        }
    }
    out
}

#[inline]
fn edge(a: DVec2, b: DVec2, p: DVec2) -> f64 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

#[allow(clippy::too_many_arguments)]
fn draw(
    t: &ScreenTriangle,
    camera: &Camera,
    lighting: &Lighting,
    s: usize,
    w: usize,
    y0: usize,
    rows: usize,
    depth: &mut [f32],
    color: &mut [DVec3],
) {
    let area = edge(t.p[0], t.p[1], t.p[2]);
    if area.abs() < 1e-18 {
        return;
    }
    let sf = s as f64;
    // Sample j along an axis sits at (j + 0.5) / s pixels.
    let range = |lo: f64, hi: f64, n: usize| -> (usize, usize) {
        let a = (lo * sf - 0.5).ceil().max(0.0) as usize;
        let b = ((hi * sf - 0.5).floor() + 1.0).clamp(0.0, n as f64) as usize;
        (a, b)
    };
    let (jx0, jx1) = range(t.lo.x, t.hi.x, w * s);
    let (jy0, jy1) = range(t.lo.y.max(y0 as f64), t.hi.y.min((y0 + rows) as f64), (y0 + rows) * s);
    let jy0 = jy0.max(y0 * s);
    let perspective = camera.is_perspective();
    for jy in jy0..jy1 {
        let py = (jy as f64 + 0.5) / sf;
        let (y, sy) = (jy / s - y0, jy % s);
        for jx in jx0..jx1 {
            let p = DVec2::new((jx as f64 + 0.5) / sf, py);
            let b = [
                edge(t.p[1], t.p[2], p) / area,
                edge(t.p[2], t.p[0], p) / area,
                edge(t.p[0], t.p[1], p) / area,
            ];
            if b[0] < 0.0 || b[1] < 0.0 || b[2] < 0.0 {
                continue;
            }
            let (z, wts) = if perspective {
                let inv = b[0] / t.depth[0] + b[1] / t.depth[1] + b[2] / t.depth[2];
                let z = 1.0 / inv;
                (z, [b[0] * z / t.depth[0], b[1] * z / t.depth[1], b[2] * z / t.depth[2]])
            } else {
                (b[0] * t.depth[0] + b[1] * t.depth[1] + b[2] * t.depth[2], b)
            };
            let k = ((y * w + jx / s) * s + sy) * s + jx % s;
            if (z as f32) < depth[k] {
                depth[k] = z as f32;
                let pos = t.world[0] * wts[0] + t.world[1] * wts[1] + t.world[2] * wts[2];
                let n = (t.normal[0] * wts[0] + t.normal[1] * wts[1] + t.normal[2] * wts[2]).normalize_or_zero();
                color[k] = lighting.lambert(pos, n, camera.to_eye(pos), t.albedo);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Lens;
    use crate::coverage::PixelRect;
    use crate::geometry::{Shape, Sphere};
    use crate::shade::Light;

    /// A unit sphere at the origin under an orthographic camera at z = 10
    /// whose view is 4 units wide.
    fn sphere_view(pixels: u32, tessellation: u32) -> (Camera, Surface) {
        let cam = Camera::look_at(
            DVec3::new(0.0, 0.0, 10.0),
            DVec3::ZERO,
            DVec3::Y,
            Lens::Orthographic { width: 4.0 },
            pixels,
            pixels,
        )
        .unwrap();
        let shape = Shape::Sphere(Sphere {
            center: DVec3::ZERO,
            radius: 1.0,
            tessellation,
        });
        (cam, Surface::new("s".into(), [1.0; 3], shape))
    }

    /// Unit ambient light and no lights: colour is albedo.
    fn ambient_only() -> Lighting {
        Lighting {
            ambient: DVec3::ONE,
            lights: vec![],
            shadows: Vec::new(),
        }
    }

    #[test]
    fn sphere_coverage_matches_its_disc() {
        // Orthographic view of a unit sphere: the covered area is π r² in pixels.
        let (cam, s) = sphere_view(80, 256);
        let light = ambient_only();
        let layer = rasterize(&[s], &cam, &light, 4, 16);
        let covered: f64 = layer.rgba.iter().map(|p| p[3] as f64).sum();
        let disc = std::f64::consts::PI * 20.0 * 20.0;
        assert!((covered - disc).abs() / disc < 2e-3, "{covered} vs {disc}");
        // Centre pixel: depth 9 (the front of the sphere), fully covered, colour = albedo.
        let c = 40 * 80 + 40;
        assert_eq!(layer.rgba[c][3], 1.0);
        assert!((layer.z[c] - 9.0).abs() < 1e-3);
        assert!((layer.rgba[c][0] - 1.0).abs() < 1e-6);
        // Something at depth 8.5 is in front there; at 9.5 it is hidden.
        assert_eq!(layer.zbuffer.visible_fraction(40, 40, 8.5), 1.0);
        assert_eq!(layer.zbuffer.visible_fraction(40, 40, 9.5), 0.0);
        assert_eq!(layer.zbuffer.visible_fraction(0, 0, 100.0), 1.0);
    }

    #[test]
    fn a_rectangle_clear_of_surfaces_answers_as_its_pixels_do() {
        // The sphere's disc spans rows and columns 20..60 of 80.
        let (cam, s) = sphere_view(80, 64);
        let layer = rasterize(&[s], &cam, &ambient_only(), 4, 8);
        let z = &layer.zbuffer;
        let rect = |x0, y0, x1, y1| PixelRect { x0, y0, x1, y1 };
        let clear = rect(0, 0, 80, 16);
        assert!(z.clear_in(clear));
        assert!(!z.clear_in(rect(0, 0, 80, 24)), "the disc's top rows");
        assert!(!z.clear_in(rect(38, 38, 42, 42)), "the disc's centre");
        assert!(!z.clear_in(rect(0, 70, 80, 90)), "past the raster");
        assert!(!z.clear_in(rect(-4, 0, 16, 16)), "left of it");
        assert!(!z.clear_in(rect(70, 0, 84, 16)), "right of it");
        for y in clear.y0..clear.y1 {
            for x in clear.x0..clear.x1 {
                for d in [0.5, 9.5, 1e30, f64::INFINITY, f64::NAN] {
                    let expect = z.visible_fraction(x as u32, y as u32, d);
                    assert_eq!(
                        ZBuffer::clear_visible(d).to_bits(),
                        expect.to_bits(),
                        "({x}, {y}) at {d}"
                    );
                }
            }
        }
        let empty = rasterize(&[], &cam, &ambient_only(), 4, 8);
        assert!(empty.zbuffer.clear_in(rect(0, 0, 80, 80)));
    }

    #[test]
    fn no_surfaces_answer_as_empty_sub_samples_do() {
        // Hair alone keeps no sub-sample depths; its answers must be those
        // of sub-samples that are all +inf, as the rows a sphere leaves
        // empty hold them (its top rows: the disc spans rows 20..60 of 80).
        let (cam, s) = sphere_view(80, 64);
        let light = ambient_only();
        let drawn = rasterize(&[s], &cam, &light, 4, 8);
        let empty = rasterize(&[], &cam, &light, 4, 8);
        assert!(empty.zbuffer.depth.is_empty());
        assert!(empty.rgba.iter().all(|p| *p == [0.0; 4]) && empty.z.iter().all(|z| *z == f32::INFINITY));
        for (x, y) in [(0, 0), (79, 3), (40, 10), (5, 40)] {
            let i = y as usize * 80 + x as usize;
            assert_eq!(drawn.rgba[i], [0.0; 4], "({x}, {y}) is off the disc");
            for d in [0.5, 9.5, 1e30, f64::INFINITY, f64::NAN] {
                let (a, b) = (&drawn.zbuffer, &empty.zbuffer);
                assert_eq!(
                    a.visible_fraction(x, y, d),
                    b.visible_fraction(x, y, d),
                    "({x}, {y}) at {d}"
                );
                assert_eq!(a.in_front(x, y, d), b.in_front(x, y, d), "({x}, {y}) at {d}");
            }
        }
        // NaN is in front of nothing: no sub-sample, not the whole pixel.
        assert_eq!(empty.zbuffer.visible_fraction(3, 3, f64::NAN), 0.0);
        assert_eq!(empty.zbuffer.in_front(3, 3, f64::NAN).fraction(), 0.0);
        assert_eq!(empty.zbuffer.in_front(3, 3, 2.0), InFront::ALL);
    }

    #[test]
    fn lambert_shading_follows_the_light() {
        let (cam, s) = sphere_view(40, 128);
        let light = Lighting {
            ambient: DVec3::ZERO,
            lights: vec![Light::Distant {
                direction: -DVec3::Z,
                radiance: DVec3::ONE,
            }],
            shadows: Vec::new(),
        };
        let layer = rasterize(&[s], &cam, &light, 2, 8);
        let centre = layer.rgba[20 * 40 + 20][0];
        // Facing the light at the centre; at pixel x = 27 (centre 27.5, i.e.
        // x = 0.75 in world units) the normal's z is √(1 − 0.75²).
        assert!(centre > 0.99);
        let off = layer.rgba[20 * 40 + 27][0] as f64;
        let x = (7.5 / 10.0_f64).min(1.0);
        let expect = (1.0 - x * x).sqrt();
        assert!((off - expect).abs() < 0.02, "{off} vs {expect}");
    }
}
