//! Shading: Kajiya-Kay for strands, Lambert for opaque surfaces, a
//! diffuse sphere's phase law for particles.
//!
//! All colour here is linear RGB. A light reaches every point, as in the
//! paper's renderer, unless the render made it a deep opacity map
//! ([`crate::shadow`]), which [`Lighting::incident_on`] reads.

use glam::{DVec2, DVec3};

use crate::camera::{Camera, NEAR};
use crate::coverage::PixelRect;
use crate::particle::Particle;
use crate::strand::{Profile, ShadedVertex, Shading, StrandView};

/// A light as seen from a shading point.
#[derive(Clone, Debug)]
pub enum Light {
    /// Parallel light travelling along `direction` (unit).
    Distant {
        /// Unit direction of travel.
        direction: DVec3,
        /// Radiance it brings.
        radiance: DVec3,
    },
    /// Falls off as 1/d².
    Point {
        /// Where it is.
        position: DVec3,
        /// Radiant intensity.
        intensity: DVec3,
    },
}

impl Light {
    /// Unit vector toward the light, and the irradiance it brings at `p`.
    #[inline]
    pub fn incident(&self, p: DVec3) -> (DVec3, DVec3) {
        match self {
            Light::Distant { direction, radiance } => (-*direction, *radiance),
            Light::Point { position, intensity } => {
                let d = *position - p;
                let d2 = d.length_squared().max(1e-12);
                (d / d2.sqrt(), *intensity / d2)
            }
        }
    }
}

/// How the camera sees a point of an unresolved object: the unit vector
/// from it toward the eye, and how wide a pixel is there (world units; 0
/// when not known, as for a vector alone); and, where known, which object
/// it is on and the piece of that object it stands for, which a deep
/// shadow map uses ([`crate::shadow::ShadowDepth::Fragments`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seen {
    /// Unit vector toward the eye.
    pub to_eye: DVec3,
    /// A pixel's width at the point, world units.
    pub pixel: f64,
    /// The hair (or particle) the point is on, by its global number: its
    /// own fragments do not shadow it.
    pub object: Option<u32>,
    /// The piece of the hair the point stands for as a shading vertex:
    /// from halfway back to the previous vertex to halfway on to the next
    /// (the point itself where there is none).
    pub span: Option<[DVec3; 2]>,
}

impl Seen {
    /// How `camera` sees `p`.
    pub fn by(camera: &Camera, p: DVec3) -> Seen {
        let per_unit = camera.pixels_per_unit(camera.depth(p));
        Seen {
            to_eye: camera.to_eye(p),
            pixel: if per_unit.is_finite() && per_unit > 0.0 {
                1.0 / per_unit
            } else {
                0.0
            },
            object: None,
            span: None,
        }
    }

    /// The same, on object `object`, standing for `span` of it.
    pub fn on(self, object: u32, span: Option<[DVec3; 2]>) -> Seen {
        Seen {
            object: Some(object),
            span,
            ..self
        }
    }
}

impl From<DVec3> for Seen {
    /// Seen along `to_eye` by a camera whose pixel there is not known.
    fn from(to_eye: DVec3) -> Seen {
        Seen {
            to_eye,
            pixel: 0.0,
            object: None,
            span: None,
        }
    }
}

/// The scene's lighting.
#[derive(Clone, Debug, Default)]
pub struct Lighting {
    /// Ambient irradiance, from everywhere.
    pub ambient: DVec3,
    /// The lights.
    pub lights: Vec<Light>,
    /// Light `i`'s deep opacity map, when it casts shadows and the render
    /// made one ([`crate::shadow`]); empty: no shadows.
    pub shadows: crate::shadow::Maps,
}

impl Lighting {
    /// Each light's unit vector toward it and the irradiance it brings to
    /// `p`, shadowed by its deep opacity map when it has one.
    #[inline]
    pub fn incident(&self, p: DVec3) -> impl Iterator<Item = (DVec3, DVec3)> + '_ {
        self.incident_on(p, None)
    }

    /// As [`Lighting::incident`]; at a point of an unresolved object (a hair
    /// or a particle, which the maps hold) when `object` says how the camera
    /// sees it, so that neither its own coverage nor what already hides it
    /// from the camera shadows it
    /// ([`crate::shadow::DeepOpacityMap::seen_transmittance`]).
    #[inline]
    pub fn incident_on(&self, p: DVec3, object: Option<Seen>) -> impl Iterator<Item = (DVec3, DVec3)> + '_ {
        self.unshadowed(p)
            .map(move |(l, e, map)| (l, e * Self::transmittance(map, p, l, object)))
    }

    /// Each light's unit vector toward it, the irradiance it brings to `p`
    /// unshadowed, and its map, if it has one.
    #[inline]
    pub fn unshadowed(
        &self,
        p: DVec3,
    ) -> impl Iterator<Item = (DVec3, DVec3, Option<&crate::shadow::DeepOpacityMap>)> + '_ {
        self.lights.iter().enumerate().map(move |(i, light)| {
            let (l, e) = light.incident(p);
            (l, e, self.shadows.get(i).and_then(|m| m.as_deref()))
        })
    }

    /// The transmittance toward a light along `l` that its map (1 without
    /// one) gives `p`, seen as `object` ([`Lighting::incident_on`]).
    #[inline]
    fn transmittance(map: Option<&crate::shadow::DeepOpacityMap>, p: DVec3, l: DVec3, object: Option<Seen>) -> f64 {
        match (map, object) {
            (Some(map), Some(seen)) => map.seen_transmittance(p, l, seen),
            (Some(map), None) => map.transmittance(p),
            (None, _) => 1.0,
        }
    }

    /// Kajiya-Kay radiance of a strand with unit tangent `t` and colour
    /// `albedo`, seen along `to_eye`.
    ///
    /// Diffuse is `kd·sin(t, l)`. Specular is `ks·cos^p` of the angle between
    /// the eye and the cone of mirror directions around the tangent, which
    /// is `sin(t,l)·sin(t,e) − (t·l)(t·e)` with both vectors pointing away.
    pub fn kajiya_kay(&self, p: DVec3, t: DVec3, seen: impl Into<Seen>, albedo: DVec3, k: &Shading) -> DVec3 {
        let seen = seen.into();
        let te = t.dot(seen.to_eye);
        let sin_e = (1.0 - te * te).max(0.0).sqrt();
        let mut c = self.ambient * albedo;
        for (l, e) in self.incident_on(p, Some(seen)) {
            let tl = t.dot(l);
            let sin_l = (1.0 - tl * tl).max(0.0).sqrt();
            let cone = (sin_l * sin_e - tl * te).max(0.0);
            c +=
                e * (albedo * (k.diffuse * sin_l) + k.specular_color * (k.specular * specular_power(cone, k.exponent)));
        }
        c
    }

    /// Radiance of an unresolved hair fibre at `p` with tangent `t`, seen
    /// along `to_eye`: ambient times the fibre's colour, plus each light
    /// through the fibre's scattering averaged across its width
    /// ([`crate::hair_bsdf`]). Its absorption is the fibre's melanin, or
    /// else comes from `albedo` taken as its reflectance.
    pub fn fiber(&self, p: DVec3, t: DVec3, seen: impl Into<Seen>, albedo: DVec3, f: &crate::strand::Fiber) -> DVec3 {
        let seen = seen.into();
        let to_eye = seen.to_eye;
        use crate::hair_bsdf::{reflectance_from_sigma_a, sigma_a_from_reflectance};
        let beta_n = f.params.beta_n;
        let (sigma_a, colour) = match f.sigma_a {
            Some(s) => (s, reflectance_from_sigma_a(s, beta_n)),
            None => (sigma_a_from_reflectance(albedo, beta_n), albedo),
        };
        // The fibre's frame: x along it, y toward the eye across it.
        let y = (to_eye - t * t.dot(to_eye))
            .try_normalize()
            .unwrap_or_else(|| t.any_orthonormal_vector());
        let z = t.cross(y);
        let local = |w: DVec3| DVec3::new(w.dot(t), w.dot(y), w.dot(z));
        let wo = local(to_eye);
        let lobes = f.bsdf.seen_from(wo, sigma_a);
        let mut c = self.ambient * colour;
        for (l, e, map) in self.unshadowed(p) {
            let wi = local(l);
            let single = lobes.eval(wi);
            match &f.dual {
                None => c += e * Self::transmittance(map, p, l, Some(seen)) * single,
                Some(dual) => {
                    // The light that reached the fibre unscattered and after
                    // forward scattering through other hairs. The scattered
                    // light is taken to arrive still along the light (its
                    // spread is not modelled), so the fibre and its
                    // neighbourhood's backscatter shade both alike.
                    let near = dual.local(wi.x.clamp(-1.0, 1.0).asin(), sigma_a);
                    // Backscatter comes from the hair beyond this one, as the
                    // light's map sees it (without a map, the paper's dense
                    // neighbourhood): a lone hair sends itself none.
                    let behind = map.map_or(1.0, |m| m.behind(p, seen.object));
                    let response = single + near.back(wo, wi) * (crate::dual_scattering::DENSITY * behind);
                    // A deep map gives the transmittance and the forward
                    // light's in one pass over its fragments.
                    let loss = DVec3::ONE - near.a_f.min(DVec3::ONE);
                    let (t, through) = match map.and_then(|m| m.seen_forward(p, l, seen, loss)) {
                        Some((t, through)) => (t, Some(through)),
                        None => (Self::transmittance(map, p, l, Some(seen)), None),
                    };
                    c += (e * t + near.forward_through(e, t, through)) * response;
                }
            }
        }
        c
    }

    /// Mean radiance of a small diffuse sphere of albedo `albedo` at `p`,
    /// over its disc seen along `to_eye`: ambient, plus each light through
    /// the sphere's phase law ([`crate::particle::lambert_sphere_phase`]).
    pub fn lambert_sphere(&self, p: DVec3, seen: impl Into<Seen>, albedo: DVec3) -> DVec3 {
        let seen = seen.into();
        let mut c = self.ambient;
        for (l, e) in self.incident_on(p, Some(seen)) {
            c += e * crate::particle::lambert_sphere_phase(l.dot(seen.to_eye));
        }
        c * albedo
    }

    /// Lambert radiance of an opaque point, lit on the side facing the eye.
    pub fn lambert(&self, p: DVec3, n: DVec3, to_eye: DVec3, albedo: DVec3) -> DVec3 {
        let n = if n.dot(to_eye) < 0.0 { -n } else { n };
        let mut c = self.ambient;
        for (l, e) in self.incident(p) {
            c += e * n.dot(l).max(0.0);
        }
        c * albedo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sun(direction: DVec3) -> Lighting {
        Lighting {
            ambient: DVec3::ZERO,
            lights: vec![Light::Distant {
                direction,
                radiance: DVec3::ONE,
            }],
            shadows: Vec::new(),
        }
    }

    const KK: Shading = Shading {
        diffuse: 1.0,
        specular: 0.0,
        exponent: 10.0,
        specular_color: DVec3::ONE,
        fiber: None,
    };

    #[test]
    fn powi_by_squaring_is_the_runtimes_powi_to_the_bit() {
        let mut rng = crate::rng::Rng::keyed(11, 0);
        for i in 0..20_000u32 {
            let x = if i % 2 == 0 {
                rng.uniform()
            } else {
                1.0 + 1e-3 * rng.symmetric()
            };
            let n = (rng.next_u64() % 1025) as u32;
            assert_eq!(powi(x, n).to_bits(), x.powi(n as i32).to_bits(), "{x}^{n}");
        }
        assert_eq!(powi(0.5, 0), 1.0);
        assert_eq!(powi(0.5, 3), 0.125);
    }

    #[test]
    fn a_segment_that_reaches_a_tile_may_reach_it() {
        // The shading's cheap test must hold wherever the rasterizer's
        // does, or a drawn vertex would go unshaded: segments about the
        // tile, short as a hair's or long across it, some wide, some
        // moving.
        let rect = PixelRect {
            x0: 64,
            y0: 128,
            x1: 128,
            y1: 192,
        };
        let mut rng = crate::rng::Rng::keyed(12, 0);
        let (mut reached, mut extra) = (0, 0);
        for i in 0..60_000 {
            let short = i % 2 == 0;
            let vertex = |xy: DVec2, rng: &mut crate::rng::Rng| ShadedVertex {
                xy,
                depth: 1.0,
                width: rng.uniform() * if i % 5 == 0 { 20.0 } else { 0.5 },
                opacity: 1.0,
                color: DVec3::ZERO,
                motion: if i % 7 == 0 {
                    DVec2::new(rng.symmetric(), rng.symmetric()) * 6.0
                } else {
                    DVec2::ZERO
                },
            };
            let centre = DVec2::new(96.0, 160.0);
            let a = centre + DVec2::new(rng.symmetric(), rng.symmetric()) * if short { 45.0 } else { 400.0 };
            let b = if short {
                a + DVec2::new(rng.symmetric(), rng.symmetric()) * 6.0
            } else {
                centre + DVec2::new(rng.symmetric(), rng.symmetric()) * 400.0
            };
            let (a, b) = (vertex(a, &mut rng), vertex(b, &mut rng));
            let exact = reaches(&a, &b, Some(rect));
            let cheap = may_reach(&a, &b, Some(rect));
            assert!(!exact || cheap, "{a:?} {b:?}");
            if short {
                reached += exact as u32;
                extra += (cheap && !exact) as u32;
            }
        }
        // Both outcomes are exercised, and for a hair's short segments the
        // cheap test seldom says yes where the other says no.
        assert!(reached > 5_000, "{reached}");
        assert!(extra < reached / 10, "{extra} of {reached}");
        assert!(!may_reach(&RUN_BREAK, &RUN_BREAK, Some(rect)));
    }

    #[test]
    fn kajiya_kay_diffuse_is_the_sine() {
        let l = sun(DVec3::new(0.0, -1.0, 0.0));
        let c = l.kajiya_kay(DVec3::ZERO, DVec3::X, DVec3::Z, DVec3::ONE, &KK);
        assert!((c.x - 1.0).abs() < 1e-12);
        let t = DVec3::new(1.0, 1.0, 0.0).normalize();
        let c = l.kajiya_kay(DVec3::ZERO, t, DVec3::Z, DVec3::ONE, &KK);
        assert!((c.x - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn kajiya_kay_specular_peaks_on_the_mirror_cone() {
        let k = Shading {
            diffuse: 0.0,
            specular: 1.0,
            ..KK
        };
        // Light from +y+x at 45°, tangent x: the mirror cone holds +y−x... and
        // any direction making 135° with x; the eye at (-1, 1)/√2 is on it.
        let l = sun(DVec3::new(-1.0, -1.0, 0.0).normalize());
        let on = l.kajiya_kay(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(-1.0, 1.0, 0.0).normalize(),
            DVec3::ONE,
            &k,
        );
        assert!((on.x - 1.0).abs() < 1e-12);
        let off = l.kajiya_kay(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(1.0, 1.0, 0.0).normalize(),
            DVec3::ONE,
            &k,
        );
        assert!(off.x < 1e-9);
    }

    #[test]
    fn lambert_is_cosine_and_two_sided() {
        let l = sun(DVec3::new(0.0, 0.0, -1.0));
        let c = l.lambert(DVec3::ZERO, -DVec3::Z, DVec3::Z, DVec3::splat(0.5));
        assert!((c.x - 0.5).abs() < 1e-12);
    }
}

/// Radiance that a caller keeps for some points of a strand, computed
/// once for every tile that draws them: `memo(key, shade)` is the radiance
/// of the point `key` names ([`place_unshaded`]), `shade()` where the
/// caller holds none for it.
pub type Memo<'m> = &'m dyn Fn(u64, &dyn Fn() -> DVec3) -> DVec3;

/// Shades each vertex of `strand` (Kajiya-Kay, or its fibre) and projects it, clipped
/// against the camera's near plane ([`place_strand`]); a point's radiance
/// is taken from `memo`, by its key, where that holds one.
/// Returns whether the strand's tip is in front of the near plane (so
/// that a round profile caps it).
#[allow(clippy::too_many_arguments)]
pub fn shade_strand<'a>(
    strand: impl Into<StrandView<'a>>,
    hair: u32,
    camera: &Camera,
    lighting: &Lighting,
    shading: &Shading,
    profile: Profile,
    rate: f64,
    reach: Option<Reach>,
    out: &mut Vec<ShadedVertex>,
    memo: Option<Memo>,
) -> bool {
    let strand = strand.into();
    let between = between_points(lighting, &strand);
    place_strand(
        strand,
        camera,
        profile,
        (rate, between),
        reach,
        out,
        |_, key, p, tangent, albedo, span| {
            let shade = || {
                let seen = Seen::by(camera, p).on(hair, Some(span));
                match &shading.fiber {
                    Some(f) => lighting.fiber(p, tangent, seen, albedo, f),
                    None => lighting.kajiya_kay(p, tangent, seen, albedo, shading),
                }
            };
            match memo {
                Some(m) => m(key, &shade),
                None => shade(),
            }
        },
    )
}

/// The vertices [`shade_strand`] places in view of `raster`, without their
/// radiance (each zero), and in `keys` the name of each: which point of the
/// strand it is, the same in every tile that places it (`u64::MAX` for a
/// run break or a point off the raster).
#[allow(clippy::too_many_arguments)]
pub fn place_unshaded<'a>(
    strand: impl Into<StrandView<'a>>,
    camera: &Camera,
    lighting: &Lighting,
    profile: Profile,
    rate: f64,
    raster: PixelRect,
    out: &mut Vec<ShadedVertex>,
    keys: &mut Vec<u64>,
) -> bool {
    let strand = strand.into();
    let between = between_points(lighting, &strand);
    let reach = Reach { raster, tile: raster };
    let named = std::cell::RefCell::new(std::mem::take(keys));
    named.borrow_mut().clear();
    let tip = place_strand(
        strand,
        camera,
        profile,
        (rate, between),
        Some(reach),
        out,
        |i, key, _, _, _, _| {
            let mut k = named.borrow_mut();
            if k.len() <= i {
                k.resize(i + 1, u64::MAX);
            }
            k[i] = key;
            DVec3::ZERO
        },
    );
    *keys = named.into_inner();
    keys.resize(out.len(), u64::MAX);
    tip
}

/// Which segments of `strand` get points between their vertices. They are
/// there for radiance that varies along a segment in other ways than
/// coverage interpolates it: the lights' lobes and shadows, and an albedo
/// that changes along it (linear in the world, not on screen). With
/// ambient light alone, a still hair's segment of one albedo has one
/// radiance, and needs none.
fn between_points(lighting: &Lighting, strand: &StrandView) -> Between {
    if lighting.lights.is_empty() && strand.velocity == DVec3::ZERO {
        Between::WhereAlbedoVaries
    } else {
        Between::Always
    }
}

/// Projects a strand without shading it: enough to bound it on screen, or
/// to rasterize coverage alone. Returns whether its tip is in front.
pub fn project_strand<'a>(
    strand: impl Into<StrandView<'a>>,
    camera: &Camera,
    profile: Profile,
    out: &mut Vec<ShadedVertex>,
) -> bool {
    place_strand(
        strand,
        camera,
        profile,
        (f64::INFINITY, Between::Always),
        None,
        out,
        |_, _, _, _, _, _| DVec3::ZERO,
    )
}

/// How much wider than `width · f / z` a round hair at `p` with unit
/// tangent `t` looks: 1 / √(1 − n_z²), n the unit normal of the plane
/// through the eye and the hair. 1 under orthographic projection (every
/// view ray is along the axis, so n ⟂ the axis), and capped where the hair
/// points at the eye and the plane is undefined.
pub fn round_widening(camera: &Camera, p: DVec3, t: DVec3) -> f64 {
    if !camera.is_perspective() {
        return 1.0;
    }
    // With m = (p − eye) × t unnormalized, 1 − n_z² = (m·m − (m·f)²)/m·m:
    // one division and one root.
    let m = (p - camera.position).cross(t);
    let mm = m.length_squared();
    if !(mm.is_finite() && mm > 0.0) {
        return 1.0;
    }
    let mf = m.dot(camera.forward);
    let s2 = mm - mf * mf;
    if s2 <= 1e-6 * mm {
        1e3
    } else {
        (mm / s2).sqrt()
    }
}

/// `cone^exponent`: by repeated multiplication for the whole exponents
/// scenes use (a fraction of `powf`'s cost, within a few ulps of it), by
/// `powf` otherwise.
#[inline]
fn specular_power(cone: f64, exponent: f64) -> f64 {
    if cone <= 0.0 {
        return if exponent == 0.0 { 1.0 } else { 0.0 };
    }
    if exponent.fract() == 0.0 && (0.0..=1024.0).contains(&exponent) {
        powi(cone, exponent as u32)
    } else {
        cone.powf(exponent)
    }
}

/// `x^n` by squaring: the products of `f64::powi` (the runtime's
/// `__powidf2`) in its order, so the same bits, without the call.
#[inline]
fn powi(mut x: f64, mut n: u32) -> f64 {
    let mut p = 1.0;
    loop {
        if n & 1 != 0 {
            p *= x;
        }
        n >>= 1;
        if n == 0 {
            return p;
        }
        x *= x;
    }
}

/// Whether the segment a→b is drawn in `rect` (always, without one): the
/// rasterizer's own test, [`crate::coverage::clip_to_reach`], with the
/// reach it gives a moving ribbon.
fn reaches(a: &ShadedVertex, b: &ShadedVertex, rect: Option<PixelRect>) -> bool {
    let Some(r) = rect else { return true };
    let (ra, rb) = (a.reach(), b.reach());
    crate::coverage::clip_to_reach(a.xy, b.xy, ra, rb, r).is_some()
}

/// Whether the segment a→b may be drawn in `rect` (always, without one):
/// its bounds, widened by its wider end's reach and two pixels, overlap
/// the rectangle. It holds wherever [`reaches`] does (that test's range
/// of the segment lies within these bounds, padded by one pixel), and
/// costs a fraction of it: the vertices it picks to shade are the ones
/// drawn, and now and then one more, which nothing reads.
#[inline]
fn may_reach(a: &ShadedVertex, b: &ShadedVertex, rect: Option<PixelRect>) -> bool {
    let Some(r) = rect else { return true };
    let Some((lo, hi)) = may_reach_bounds(a, b) else {
        return false;
    };
    lo.x <= r.x1 as f64 && hi.x >= r.x0 as f64 && lo.y <= r.y1 as f64 && hi.y >= r.y0 as f64
}

/// The bounds [`may_reach`] tests: the segment's, widened by its wider
/// end's reach and two pixels; `None` for a run break.
#[inline]
pub(crate) fn may_reach_bounds(a: &ShadedVertex, b: &ShadedVertex) -> Option<(glam::DVec2, glam::DVec2)> {
    if !(a.xy.is_finite() && b.xy.is_finite()) {
        return None; // a run break
    }
    let pad = 0.5 * a.reach().max(b.reach()) + 2.0;
    Some((a.xy.min(b.xy) - pad, a.xy.max(b.xy) + pad))
}

/// A point of a strand to place: where it is and what it carries.
#[derive(Clone, Copy)]
struct Placed {
    p: DVec3,
    width: f64,
    albedo: DVec3,
    tangent: DVec3,
    /// Which point of the strand this is, the same in every tile: its
    /// segment's end vertex i and its step j along it, `i << 16 | j` (j = 0
    /// the vertex itself, [`CUT`] where the near plane cuts the segment).
    key: u64,
}

/// A point before (`side` 0) or after (1) placed vertex `index` that its
/// view places but this tile does not (the first and last between on a
/// segment in view but not in the tile), placed and projected: the
/// vertex's piece of hair reaches halfway to it, and whether the vertex
/// is shaded here is told by the piece to it, as in a tile that draws the
/// segment. Rare, so kept beside [`Placed`] (which is copied for every
/// point placed) rather than in it.
struct Beside {
    index: usize,
    side: usize,
    p: DVec3,
    vertex: ShadedVertex,
}

impl Placed {
    /// The point a fraction `t` of the way to `b`; the tangent is
    /// interpolated and renormalized.
    fn lerp(&self, b: &Placed, t: f64) -> Placed {
        Placed {
            p: self.p.lerp(b.p, t),
            width: self.width + (b.width - self.width) * t,
            albedo: self.albedo.lerp(b.albedo, t),
            tangent: self.tangent.lerp(b.tangent, t).try_normalize().unwrap_or(b.tangent),
            key: b.key,
        }
    }
}

/// The step of [`Placed::key`] where the near plane cuts a segment.
const CUT: u64 = 0xffff;

/// The most shading vertices added within one segment: a bound on the work
/// of a hostile hair that spans the screen.
pub const MAX_SHADING_STEPS: usize = 256;

/// A vertex that separates two runs of a strand: where the strand goes
/// behind the near plane and comes back, its visible parts are separate
/// polylines. Its position is not finite, so no segment touches it.
pub const RUN_BREAK: ShadedVertex = ShadedVertex {
    xy: glam::DVec2::new(f64::NAN, f64::NAN),
    depth: f64::NAN,
    width: 0.0,
    opacity: 0.0,
    color: DVec3::ZERO,
    motion: glam::DVec2::ZERO,
};

/// Projects the strand clipped in camera space against the near plane, and
/// gives vertex i the radiance `shade(i, p, tangent, albedo, span)`,
/// `span` the piece of the strand it stands for: from halfway back to the
/// previous vertex of its run to halfway on to the next (`p` itself at an
/// end).
///
/// A segment that crosses the plane is cut where it meets it; the cut
/// point's width and albedo are interpolated and its tangent is the
/// segment's. Parts behind the plane are dropped, so a strand whose root is
/// behind the camera still draws what is in front, and one that dips
/// behind and returns becomes two runs separated by [`RUN_BREAK`].
///
/// A moving strand is placed where it is at the middle of the shutter,
/// and each vertex carries its raster motion over the shutter.
///
/// Where two placed vertices of a run are more than `rate` pixels apart on
/// screen, vertices are added between them on the segment (position,
/// width, colour and tangent interpolated) and shaded too: coverage
/// interpolates radiance linearly between vertices, and a fibre's lobes
/// change faster than that along a long segment. The shape is unchanged.
/// With `reach`, only segments whose ribbon can touch its tile get them
/// (the others are not drawn there), and only the vertices of segments
/// that may touch it are shaded ([`Reach`]); [`Between`] may leave out
/// segments that need none. Each point carries a key, `i << 16 | j` for
/// step j along the segment that ends at vertex i, the same in every tile.
pub fn place_strand<'a>(
    strand: impl Into<StrandView<'a>>,
    camera: &Camera,
    profile: Profile,
    (rate, between): (f64, Between),
    reach: Option<Reach>,
    out: &mut Vec<ShadedVertex>,
    shade: impl Fn(usize, u64, DVec3, DVec3, DVec3, [DVec3; 2]) -> DVec3,
) -> bool {
    let strand = strand.into();
    out.clear();
    let shift = strand.velocity * camera.mid_shutter();
    let vertex = |p: DVec3, depth: f64, width: f64, tangent: DVec3| {
        let r = camera.project_at(p, depth);
        let widen = match profile {
            Profile::Ribbon => 1.0,
            Profile::Round => round_widening(camera, p, tangent),
        };
        ShadedVertex {
            xy: r.xy,
            depth: r.depth,
            width: width * camera.pixels_per_unit(r.depth) * widen,
            opacity: 1.0,
            color: DVec3::ZERO,
            motion: camera.motion(p, strand.velocity),
        }
    };
    PLACED.with_borrow_mut(|(placed, besides)| {
        placed.clear();
        besides.clear();
        let tip = place_run(
            strand,
            camera,
            (rate, between),
            reach,
            shift,
            out,
            (placed, besides),
            vertex,
        );
        // Shade the vertices that a segment drawn here ends at: the others
        // are not drawn in this tile.
        let tile = reach.map(|r| r.tile);
        let mut before = false;
        // `besides` is in the order of the vertices.
        let mut besides = besides.iter().peekable();
        for i in 0..out.len() {
            let at = &placed[i];
            let mut beside = [None; 2];
            while let Some(b) = besides.next_if(|b| b.index == i) {
                beside[b.side] = Some((b.p, b.vertex));
            }
            let after = match beside[1] {
                Some((_, b)) => may_reach(&out[i], &b, tile),
                None => i + 1 < out.len() && may_reach(&out[i], &out[i + 1], tile),
            };
            if let Some((_, b)) = beside[0] {
                before = may_reach(&b, &out[i], tile);
            }
            let drawn = before || after;
            before = after;
            if drawn && out[i].xy.is_finite() {
                let halfway = |side: usize, j: Option<usize>| match (beside[side], j) {
                    (Some((q, _)), _) => at.p.lerp(q, 0.5),
                    (None, Some(j)) if j < out.len() && out[j].xy.is_finite() => at.p.lerp(placed[j].p, 0.5),
                    _ => at.p,
                };
                let span = [halfway(0, i.checked_sub(1)), halfway(1, Some(i + 1))];
                out[i].color = shade(i, at.key, at.p, at.tangent, at.albedo, span);
            }
        }
        tip
    })
}

/// Where [`place_strand`] places a strand for: the tile being rasterized,
/// whose segments get the points between and whose vertices alone are
/// shaded, in view of a raster (the view's, or the tile itself): a vertex
/// beside a segment in view that the tile does not draw stands for the
/// piece of hair halfway to the first point between on it, as it does in
/// the tiles that draw it, so that its radiance is the same in each (a
/// deep shadow map averages over that piece; it changed with the tiles
/// when the tile was the raster).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Reach {
    /// The whole raster of the view.
    pub raster: PixelRect,
    /// The part of it drawn now.
    pub tile: PixelRect,
}

/// Which segments [`place_strand`] adds shaded points along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Between {
    /// Every segment longer than the rate.
    Always,
    /// Only those whose two ends differ in albedo: where radiance is the
    /// albedo times a constant (ambient light alone), it is constant along
    /// the others, and a point between would add nothing.
    WhereAlbedoVaries,
}

thread_local! {
    /// What each placed vertex of the strand being placed carries, beside
    /// `out`, until it is shaded.
    static PLACED: std::cell::RefCell<(Vec<Placed>, Vec<Beside>)> =
        const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// [`place_strand`]'s geometry: the vertices of each run, without colour,
/// and beside them in `placed` what each is shaded from (and in
/// `besides` the points beside some, in their order).
#[allow(clippy::too_many_arguments)]
fn place_run(
    strand: StrandView,
    camera: &Camera,
    (rate, between): (f64, Between),
    reach: Option<Reach>,
    shift: DVec3,
    out: &mut Vec<ShadedVertex>,
    (placed, besides): (&mut Vec<Placed>, &mut Vec<Beside>),
    vertex: impl Fn(DVec3, f64, f64, DVec3) -> ShadedVertex,
) -> bool {
    // Where in `out` and `placed` the last vertex placed in the current
    // run is, to shade between it and the next where they are more than
    // `rate` pixels apart (an index: the two are read there, not copied).
    let mut last: Option<usize> = None;
    let (raster, tile) = (reach.map(|r| r.raster), reach.map(|r| r.tile));
    let place = |out: &mut Vec<ShadedVertex>,
                 placed: &mut Vec<Placed>,
                 besides: &mut Vec<Beside>,
                 at: Placed,
                 depth: f64,
                 last: &mut Option<usize>| {
        let v = vertex(at.p, depth, at.width, at.tangent);
        let wanted = |prev: &Placed| between == Between::Always || prev.albedo != at.albedo;
        let in_view = last.filter(|&k| wanted(&placed[k]) && reaches(&out[k], &v, raster));
        if let Some(k) = in_view {
            let (prev, pv) = (placed[k], out[k]);
            let steps = ((v.xy - pv.xy).length() / rate).ceil();
            let steps = if steps.is_finite() {
                (steps as usize).min(MAX_SHADING_STEPS)
            } else {
                1
            };
            // Evenly spaced on screen: under perspective the world
            // parameter follows 1/depth.
            let point = |j: usize| {
                let s = j as f64 / steps as f64;
                let t = if camera.is_perspective() {
                    (s / v.depth) / ((1.0 - s) / pv.depth + s / v.depth)
                } else {
                    s
                };
                Placed {
                    key: at.key & !CUT | j as u64,
                    ..prev.lerp(&at, t)
                }
            };
            if tile == raster || reaches(&pv, &v, tile) {
                for j in 1..steps {
                    let q = point(j);
                    out.push(vertex(q.p, camera.depth(q.p), q.width, q.tangent));
                    placed.push(q);
                }
            } else if steps > 1 {
                // Not drawn here: only the two points beside its ends
                // are wanted, for the pieces of hair the ends stand for.
                let mut seen = |index: usize, side: usize, q: Placed| {
                    let vertex = vertex(q.p, camera.depth(q.p), q.width, q.tangent);
                    if vertex.xy.is_finite() {
                        besides.push(Beside {
                            index,
                            side,
                            p: q.p,
                            vertex,
                        });
                    }
                };
                seen(k, 1, point(1));
                seen(out.len(), 0, point(steps - 1));
            }
        }
        out.push(v);
        placed.push(at);
        *last = Some(out.len() - 1);
    };
    let mut prev_depth = f64::NAN;
    for (i, &p) in strand.points.iter().enumerate() {
        let p = p + shift;
        let depth = camera.depth(p);
        let inside = depth >= NEAR;
        if i > 0 && (prev_depth >= NEAR) != inside && depth.is_finite() && prev_depth.is_finite() {
            // The segment from i − 1 crosses the near plane: cut it there.
            let t = (NEAR - prev_depth) / (depth - prev_depth);
            let (a, b) = (strand.points[i - 1] + shift, p);
            let cut = Placed {
                p: a.lerp(b, t),
                width: strand.widths[i - 1] + (strand.widths[i] - strand.widths[i - 1]) * t,
                albedo: strand.colors[i - 1].lerp(strand.colors[i], t),
                tangent: (b - a).try_normalize().unwrap_or(DVec3::Y),
                key: (i as u64) << 16 | CUT,
            };
            place(out, placed, besides, cut, NEAR, &mut last);
            if !inside {
                out.push(RUN_BREAK);
                placed.push(cut);
                last = None;
            }
        }
        if inside && depth.is_finite() {
            let at = Placed {
                p,
                width: strand.widths[i],
                albedo: strand.colors[i],
                tangent: strand.tangent(i),
                key: (i as u64) << 16,
            };
            place(out, placed, besides, at, depth, &mut last);
        } else if !inside {
            last = None;
        }
        prev_depth = depth;
    }
    let tip_in_front = prev_depth >= NEAR && prev_depth.is_finite();
    // Trailing break, or one before the first vertex, carry nothing.
    while out.last().is_some_and(|v| !v.xy.is_finite()) {
        out.pop();
        placed.pop();
    }
    tip_in_front && out.len() >= 2
}

#[cfg(test)]
mod near_plane_tests {
    use super::*;
    use crate::camera::Lens;
    use crate::strand::Strand;

    fn camera() -> Camera {
        Camera::look_at(
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::Y,
            Lens::Perspective { fov_y: 1.0 },
            100,
            100,
        )
        .unwrap()
    }

    fn strand(points: &[[f64; 3]]) -> Strand {
        Strand {
            points: points.iter().map(|&p| DVec3::from_array(p)).collect(),
            widths: vec![0.01; points.len()],
            colors: (0..points.len()).map(|i| DVec3::splat(i as f64)).collect(),
            velocity: DVec3::ZERO,
        }
    }

    /// [`place_strand`] of a ribbon seen by [`camera`], with points every
    /// `rate` pixels along every segment.
    fn place_every(
        rate: f64,
        s: &Strand,
        out: &mut Vec<ShadedVertex>,
        shade: impl Fn(DVec3, DVec3, DVec3, [DVec3; 2]) -> DVec3,
    ) -> bool {
        place_strand(
            s,
            &camera(),
            Profile::Ribbon,
            (rate, Between::Always),
            None,
            out,
            |_, _, p, t, a, span| shade(p, t, a, span),
        )
    }

    #[test]
    fn a_root_behind_the_camera_is_clipped_not_dropped() {
        // Root 1 behind the eye, tip 1 in front: the half in front draws.
        let s = strand(&[[0.1, 0.0, 1.0], [0.1, 0.0, -1.0]]);
        let mut out = Vec::new();
        project_strand(&s, &camera(), Profile::Ribbon, &mut out);
        assert_eq!(out.len(), 2);
        assert!((out[0].depth - NEAR).abs() < 1e-18, "{}", out[0].depth);
        assert_eq!(out[1].depth, 1.0);
        // The cut point sits halfway, where albedo is interpolated.
        let mut lit = Vec::new();
        place_every(f64::INFINITY, &s, &mut lit, |_, _, albedo, _| albedo);
        assert!((lit[0].color.x - 0.5).abs() < 1e-6, "{}", lit[0].color.x);
    }

    #[test]
    fn ambient_light_alone_shades_a_still_hair_of_one_albedo_at_its_vertices() {
        // A segment some 40 px long: with a light it gets points every 2 px;
        // with ambient light alone and one albedo its radiance is one
        // colour, and its vertices alone give every pixel the same coverage
        // and colour as the points between would.
        let s = Strand {
            colors: vec![DVec3::new(0.8, 0.6, 0.4); 2],
            ..strand(&[[-0.2, 0.1, -1.0], [0.3, -0.1, -1.5]])
        };
        let cam = camera();
        let ambient = Lighting {
            ambient: DVec3::new(0.5, 0.25, 1.0),
            lights: Vec::new(),
            shadows: Vec::new(),
        };
        let lit = Lighting {
            lights: vec![Light::Distant {
                direction: DVec3::NEG_Y,
                radiance: DVec3::ONE,
            }],
            ..ambient.clone()
        };
        let kajiya_kay = Shading {
            diffuse: 1.0,
            specular: 0.5,
            exponent: 10.0,
            specular_color: DVec3::ONE,
            fiber: None,
        };
        let shade = |lighting: &Lighting, s: &Strand, out: &mut Vec<ShadedVertex>| {
            shade_strand(s, 0, &cam, lighting, &kajiya_kay, Profile::Ribbon, 2.0, None, out, None);
        };
        let (mut plain, mut fine) = (Vec::new(), Vec::new());
        shade(&ambient, &s, &mut plain);
        shade(&lit, &s, &mut fine);
        assert_eq!(plain.len(), 2);
        assert!(fine.len() > 15, "{} points", fine.len());
        let mut between = Vec::new();
        place_every(2.0, &s, &mut between, |_, _, albedo, _| ambient.ambient * albedo);
        assert_eq!(between.len(), fine.len());
        let rect = PixelRect {
            x0: 0,
            y0: 0,
            x1: 100,
            y1: 100,
        };
        let raster = |verts: &[ShadedVertex]| {
            let mut out = Vec::new();
            crate::coverage::StrandRasterizer::default().rasterize(verts, 0.5, rect, true, &mut out);
            out.sort_by_key(|f| f.pixel);
            out
        };
        let (a, b) = (raster(&plain), raster(&between));
        assert_eq!(a.len(), b.len());
        for (f, g) in a.iter().zip(&b) {
            assert_eq!(f.pixel, g.pixel);
            assert!((f.dalpha - g.dalpha).abs() < 1e-12, "{} against {}", f.dalpha, g.dalpha);
            assert!(
                (f.color - g.color).abs().max_element() < 1e-12,
                "{} against {}",
                f.color,
                g.color
            );
        }
        // An albedo that changes along the segment is linear in the world,
        // not on screen, and a moving hair's projected motion neither:
        // both keep their points.
        let graded = strand(&[[-0.2, 0.1, -1.0], [0.3, -0.1, -1.5]]);
        shade(&ambient, &graded, &mut plain);
        assert_eq!(plain.len(), fine.len());
        let moving = Strand {
            velocity: DVec3::new(0.1, 0.0, 0.0),
            ..s.clone()
        };
        shade(&ambient, &moving, &mut plain);
        assert_eq!(plain.len(), fine.len());
    }

    #[test]
    fn long_segments_are_shaded_every_shading_rate_pixels_without_changing_shape() {
        // One segment some 40 px long on screen, shaded with its position.
        let s = strand(&[[-0.2, 0.1, -1.0], [0.3, -0.1, -1.5]]);
        let cam = camera();
        let (mut plain, mut fine) = (Vec::new(), Vec::new());
        place_every(f64::INFINITY, &s, &mut plain, |p, _, _, _| p);
        place_every(2.0, &s, &mut fine, |p, _, _, _| p);
        // Each vertex stands for the piece from halfway back to halfway on:
        // the pieces tile the strand, the ends standing for half a piece.
        let spans = std::cell::RefCell::new(Vec::new());
        let mut again = Vec::new();
        place_every(2.0, &s, &mut again, |p, _, _, span| {
            spans.borrow_mut().push((p, span));
            p
        });
        let spans = spans.into_inner();
        assert_eq!(spans.len(), fine.len());
        assert_eq!(spans[0].1[0], spans[0].0, "the root stands for the piece ahead only");
        assert_eq!(
            spans.last().unwrap().1[1],
            spans.last().unwrap().0,
            "and the tip behind"
        );
        for w in spans.windows(2) {
            let ((a, sa), (b, sb)) = (w[0], w[1]);
            assert!(
                (sa[1] - 0.5 * (a + b)).length() < 1e-12 && (sa[1] - sb[0]).length() < 1e-12,
                "{sa:?} {sb:?}"
            );
        }
        assert_eq!(plain.len(), 2);
        let length = (plain[1].xy - plain[0].xy).length();
        assert!(length > 30.0, "{length}");
        assert_eq!(fine.len(), (length / 2.0).ceil() as usize + 1);
        assert_eq!((fine[0], *fine.last().unwrap()), (plain[0], plain[1]));
        let dir = (plain[1].xy - plain[0].xy) / length;
        for w in fine.windows(2) {
            assert!((w[1].xy - w[0].xy).length() <= 2.0 + 1e-9);
        }
        for v in &fine {
            // On the segment's image, and shaded where it is.
            let off = v.xy - plain[0].xy;
            assert!((off.x * dir.y - off.y * dir.x).abs() < 1e-9, "off the line by {off}");
            let r = cam.project(v.color).unwrap();
            assert!((r.xy - v.xy).length() < 1e-9 && (r.depth - v.depth).abs() < 1e-12);
        }
    }

    #[test]
    fn a_vertex_exactly_on_the_plane_keeps_the_strand() {
        let s = strand(&[[0.0, 0.0, -NEAR], [0.0, 0.1, -1.0], [0.0, 0.2, -2.0]]);
        let mut out = Vec::new();
        project_strand(&s, &camera(), Profile::Ribbon, &mut out);
        assert_eq!(out.len(), 3);
    }

    #[test]
    fn a_strand_that_dips_behind_the_eye_becomes_two_runs() {
        let s = strand(&[[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.1, -1.0]]);
        let mut out = Vec::new();
        project_strand(&s, &camera(), Profile::Ribbon, &mut out);
        // in, cut, break, cut, in
        assert_eq!(out.len(), 5);
        assert!(!out[2].xy.is_finite());
        assert!(out.iter().filter(|v| v.xy.is_finite()).all(|v| v.depth >= NEAR));
    }

    #[test]
    fn an_off_axis_round_hair_is_as_wide_as_its_silhouette() {
        // A camera with a wide view, a thin hair well off its axis.
        let cam = Camera::look_at(
            DVec3::ZERO,
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::Y,
            Lens::Perspective { fov_y: 1.6 },
            400,
            400,
        )
        .unwrap();
        let (p, t, r) = (DVec3::new(0.9, 0.6, -1.5), DVec3::new(0.3, 1.0, 0.2).normalize(), 1e-5);
        let s = Strand {
            points: vec![p - t * 1e-3, p, p + t * 1e-3],
            widths: vec![2.0 * r; 3],
            colors: vec![DVec3::ONE; 3],
            velocity: DVec3::ZERO,
        };
        let (mut round, mut ribbon) = (Vec::new(), Vec::new());
        project_strand(&s, &cam, Profile::Round, &mut round);
        project_strand(&s, &cam, Profile::Ribbon, &mut ribbon);
        // The silhouette, independently: the two lines where view rays
        // graze the cylinder, projected; their distance on screen, across
        // the projected axis.
        let to_eye = cam.position - p;
        let perp = to_eye - t * to_eye.dot(t);
        let (dist, e) = (perp.length(), perp.normalize());
        let m = t.cross(e);
        let c = r / dist;
        let graze = |side: f64| p + (e * c + m * (side * (1.0 - c * c).sqrt())) * r;
        let screen = |q: DVec3| cam.project(q).unwrap().xy;
        let (a, b) = (screen(graze(1.0)), screen(graze(-1.0)));
        let along = (screen(graze(1.0) + t * 1e-4) - a).normalize();
        let across = glam::DVec2::new(-along.y, along.x);
        let silhouette = (b - a).dot(across).abs();
        let w = round[1].width;
        assert!((w - silhouette).abs() < 1e-4 * silhouette, "{w} vs {silhouette}");
        // Wider than the ribbon's w·f/z, by 1/√(1 − n_z²).
        let n = (p - cam.position).cross(t).normalize();
        let factor = 1.0 / (1.0 - n.z * n.z).sqrt();
        assert!(factor > 1.05, "off axis: {factor}");
        assert!((w / ribbon[1].width - factor).abs() < 1e-9);
    }

    #[test]
    fn round_widening_is_one_on_the_axis_and_for_orthographic_views() {
        let cam = camera();
        let w = round_widening(&cam, DVec3::new(0.0, 0.0, -2.0), DVec3::Y);
        assert!((w - 1.0).abs() < 1e-12);
        let ortho = Camera::look_at(
            DVec3::ZERO,
            DVec3::NEG_Z,
            DVec3::Y,
            Lens::Orthographic { width: 2.0 },
            10,
            10,
        )
        .unwrap();
        assert_eq!(
            round_widening(
                &ortho,
                DVec3::new(5.0, 3.0, -2.0),
                DVec3::new(0.3, 0.4, 0.5).normalize()
            ),
            1.0
        );
    }

    #[test]
    fn wholly_behind_is_empty() {
        let s = strand(&[[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]);
        let mut out = Vec::new();
        project_strand(&s, &camera(), Profile::Ribbon, &mut out);
        assert!(out.is_empty());
    }
}

/// How a geometric compensation changes each shaded vertex of a hair
/// source ([`crate::compensation`] plans it; the tile pass applies it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adjust {
    /// Multiplies every ribbon width.
    pub width_scale: f64,
    /// Ribbons narrower than this (pixels) are widened to it and made
    /// transparent in proportion; 0 for none.
    pub min_width: f64,
    /// (mean radiance, factor): colour = mean + (colour − mean)·factor.
    pub contrast: Option<(DVec3, f64)>,
}

impl Adjust {
    /// Leaves vertices as they are.
    pub const NONE: Adjust = Adjust {
        width_scale: 1.0,
        min_width: 0.0,
        contrast: None,
    };

    /// Applies the adjustment to a shaded strand.
    pub fn apply(&self, verts: &mut [ShadedVertex]) {
        if *self == Adjust::NONE {
            return;
        }
        for v in verts {
            let w = v.width * self.width_scale;
            if w > 0.0 && w < self.min_width {
                v.opacity *= w / self.min_width;
                v.width = self.min_width;
            } else {
                v.width = w;
            }
            if let Some((mean, k)) = self.contrast {
                v.color = mean + (v.color - mean) * k;
            }
        }
    }
}

/// A particle after shading and projection: what its coverage consumes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadedParticle {
    /// Raster centre when the shutter opens.
    pub open: DVec2,
    /// Raster displacement over the shutter (zero at rest).
    pub motion: DVec2,
    /// Raster radius, pixels (at the middle of the shutter).
    pub radius: f64,
    /// Depth when the shutter opens and when it closes.
    pub depth: [f64; 2],
    /// Fraction of light it stops.
    pub opacity: f64,
    /// Linear radiance δi.
    pub color: DVec3,
}

/// Shades and projects particle `p` (with `lit`, the lighting and its
/// global object number: ambient and each light through the diffuse
/// sphere's phase law, plus `emission`, its own fragments in a deep shadow
/// map not shadowing it; black without), at the middle of the shutter; `None` when it is behind the near plane then. Its raster path
/// is the line between where it projects at open and at close: exact
/// under orthographic projection, and under perspective while its depth
/// changes little over the shutter.
pub fn shade_particle(
    p: &Particle,
    camera: &Camera,
    lit: Option<(&Lighting, u32)>,
    emission: DVec3,
) -> Option<ShadedParticle> {
    let mid = p.center + p.velocity * camera.mid_shutter();
    let m = camera.project(mid)?;
    let radius = p.radius * camera.pixels_per_unit(m.depth);
    let color = lit.map_or(DVec3::ZERO, |(l, object)| {
        l.lambert_sphere(mid, Seen::by(camera, mid).on(object, None), p.albedo) + emission
    });
    let (open, motion, depth) = match camera.shutter_ends(mid, p.velocity) {
        Some((a, b)) => (a.xy, b.xy - a.xy, [a.depth, b.depth]),
        None => (m.xy, DVec2::ZERO, [m.depth; 2]),
    };
    (radius.is_finite() && open.is_finite() && motion.is_finite()).then_some(ShadedParticle {
        open,
        motion,
        radius,
        depth,
        opacity: p.opacity,
        color,
    })
}
