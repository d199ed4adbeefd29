//! Shading: Kajiya-Kay for strands, Lambert for opaque surfaces.
//!
//! All colour here is linear RGB. There are no shadows: each light reaches
//! every point, as in the paper's renderer.

use glam::DVec3;

use crate::camera::Camera;
use crate::strand::{ShadedVertex, Shading, Strand};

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

/// The scene's lighting.
#[derive(Clone, Debug, Default)]
pub struct Lighting {
    /// Ambient irradiance, from everywhere.
    pub ambient: DVec3,
    /// The lights.
    pub lights: Vec<Light>,
}

impl Lighting {
    /// Kajiya-Kay radiance of a strand with unit tangent `t` and colour
    /// `albedo`, seen along `to_eye`.
    ///
    /// Diffuse is `kd·sin(t, l)`. Specular is `ks·cos^p` of the angle between
    /// the eye and the cone of mirror directions around the tangent, which
    /// is `sin(t,l)·sin(t,e) − (t·l)(t·e)` with both vectors pointing away.
    pub fn kajiya_kay(&self, p: DVec3, t: DVec3, to_eye: DVec3, albedo: DVec3, k: &Shading) -> DVec3 {
        let te = t.dot(to_eye);
        let sin_e = (1.0 - te * te).max(0.0).sqrt();
        let mut c = self.ambient * albedo;
        for light in &self.lights {
            let (l, e) = light.incident(p);
            let tl = t.dot(l);
            let sin_l = (1.0 - tl * tl).max(0.0).sqrt();
            let cone = (sin_l * sin_e - tl * te).max(0.0);
            c += e * (albedo * (k.diffuse * sin_l) + k.specular_color * (k.specular * cone.powf(k.exponent)));
        }
        c
    }

    /// Lambert radiance of an opaque point, lit on the side facing the eye.
    pub fn lambert(&self, p: DVec3, n: DVec3, to_eye: DVec3, albedo: DVec3) -> DVec3 {
        let n = if n.dot(to_eye) < 0.0 { -n } else { n };
        let mut c = self.ambient;
        for light in &self.lights {
            let (l, e) = light.incident(p);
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
        }
    }

    const KK: Shading = Shading {
        diffuse: 1.0,
        specular: 0.0,
        exponent: 10.0,
        specular_color: DVec3::ONE,
    };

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

/// Shades each vertex of `strand` (Kajiya-Kay) and projects it. The strand
/// stops at its first vertex behind the camera's near plane.
pub fn shade_strand(
    strand: &Strand,
    camera: &Camera,
    lighting: &Lighting,
    shading: &Shading,
    out: &mut Vec<ShadedVertex>,
) {
    place_strand(strand, camera, out, |i, p| {
        lighting.kajiya_kay(p, strand.tangent(i), camera.to_eye(p), strand.colors[i], shading)
    });
}

/// Projects a strand without shading it: enough to bound it on screen.
pub fn project_strand(strand: &Strand, camera: &Camera, out: &mut Vec<ShadedVertex>) {
    place_strand(strand, camera, out, |_, _| DVec3::ZERO);
}

/// Projects each vertex, up to the first behind the near plane, with the
/// radiance `color(i, p)` gives it.
fn place_strand(strand: &Strand, camera: &Camera, out: &mut Vec<ShadedVertex>, color: impl Fn(usize, DVec3) -> DVec3) {
    out.clear();
    for (i, &p) in strand.points.iter().enumerate() {
        let Some(r) = camera.project(p) else { break };
        out.push(ShadedVertex {
            xy: r.xy,
            depth: r.depth,
            width: strand.widths[i] * camera.pixels_per_unit(r.depth),
            opacity: 1.0,
            color: color(i, p),
        });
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
