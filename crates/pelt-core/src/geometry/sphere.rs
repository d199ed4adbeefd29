//! Spheres.

use std::f64::consts::PI;

use glam::DVec3;

use super::{SurfacePoint, TriMesh};

#[derive(Clone, Debug)]
/// A sphere, tessellated by latitude and longitude.
pub struct Sphere {
    /// Centre, world space.
    pub center: DVec3,
    /// Radius, world units.
    pub radius: f64,
    /// Longitude quads of the tessellation; latitude gets half as many.
    pub tessellation: u32,
}

impl Sphere {
    fn frame(&self, theta: f64, phi: f64) -> SurfacePoint {
        let normal = DVec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
        let tangent = DVec3::new(-phi.sin(), 0.0, phi.cos());
        SurfacePoint {
            position: self.center + normal * self.radius,
            normal,
            tangent,
        }
    }

    /// Uniform by area: cos θ uniform in [-1, 1], φ uniform.
    pub fn sample(&self, u: [f64; 3]) -> SurfacePoint {
        let cos_theta = 1.0 - 2.0 * u[0];
        self.frame(cos_theta.clamp(-1.0, 1.0).acos(), 2.0 * PI * u[1])
    }

    /// Its triangles: `tessellation` bands of latitude and twice as many of longitude.
    pub fn tessellate(&self) -> TriMesh {
        let nu = self.tessellation.max(8) as usize;
        let nv = (nu / 2).max(4);
        let mut mesh = TriMesh::default();
        for j in 0..=nv {
            let theta = PI * j as f64 / nv as f64;
            for i in 0..=nu {
                let p = self.frame(theta, 2.0 * PI * i as f64 / nu as f64);
                mesh.positions.push(p.position);
                mesh.normals.push(p.normal);
            }
        }
        let row = nu as u32 + 1;
        for j in 0..nv as u32 {
            for i in 0..nu as u32 {
                let a = j * row + i;
                let (b, c, d) = (a + 1, a + row, a + row + 1);
                mesh.triangles.push([a, c, b]);
                mesh.triangles.push([b, c, d]);
            }
        }
        mesh
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_lie_on_the_sphere_and_are_uniform() {
        let s = Sphere {
            center: DVec3::new(1.0, 2.0, 3.0),
            radius: 2.0,
            tessellation: 32,
        };
        let mut mean = DVec3::ZERO;
        let n = 10_000;
        let mut rng = crate::rng::Rng::keyed(1, 1);
        for _ in 0..n {
            let p = s.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
            assert!(((p.position - s.center).length() - 2.0).abs() < 1e-12);
            assert!((p.normal.length() - 1.0).abs() < 1e-12);
            mean += p.normal;
        }
        // The mean normal of a uniform sample has sd 1/sqrt(3n) per axis.
        assert!((mean / n as f64).length() < 4.0 * (1.0 / (3.0 * n as f64)).sqrt() * 1.8);
    }
}
