//! Opaque surfaces: what hair grows on and what hides it.
//!
//! Each surface can do two things: give a [`TriMesh`] for the z-buffer, and
//! map three uniform numbers to a point distributed uniformly by area, for
//! hair roots ([`Surface::sample`]).

mod cdf;
mod mesh;
mod nurbs;
mod sphere;

pub use cdf::Cdf;
pub use mesh::{load_obj, TriMesh};
pub use nurbs::NurbsPatch;
pub use sphere::Sphere;

use glam::DVec3;

/// A point on a surface with its frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    pub position: DVec3,
    /// Unit normal.
    pub normal: DVec3,
    /// A unit tangent (the first parametric direction where there is one).
    pub tangent: DVec3,
}

/// The shape of an opaque surface.
#[derive(Clone, Debug)]
pub enum Shape {
    Nurbs(NurbsPatch),
    Sphere(Sphere),
    Mesh(MeshShape),
}

/// A triangle mesh prepared for area sampling.
#[derive(Clone, Debug)]
pub struct MeshShape {
    pub mesh: TriMesh,
    cdf: Cdf,
}

impl MeshShape {
    pub fn new(mesh: TriMesh) -> Self {
        let cdf = Cdf::new((0..mesh.triangles.len()).map(|t| mesh.area(t)));
        MeshShape { mesh, cdf }
    }
}

/// A named opaque surface with a diffuse colour.
#[derive(Clone, Debug)]
pub struct Surface {
    pub name: String,
    /// Linear diffuse albedo (Lambert).
    pub color: [f64; 3],
    pub shape: Shape,
    /// The triangles the z-buffer rasterizes.
    pub tessellation: TriMesh,
}

impl Surface {
    pub fn new(name: String, color: [f64; 3], shape: Shape) -> Self {
        let tessellation = match &shape {
            Shape::Nurbs(p) => p.tessellation().clone(),
            Shape::Sphere(s) => s.tessellate(),
            Shape::Mesh(m) => m.mesh.clone(),
        };
        Surface {
            name,
            color,
            shape,
            tessellation,
        }
    }

    /// A point distributed uniformly by area, from three uniform numbers.
    pub fn sample(&self, u: [f64; 3]) -> SurfacePoint {
        match &self.shape {
            Shape::Nurbs(p) => p.sample(u),
            Shape::Sphere(s) => s.sample(u),
            Shape::Mesh(m) => {
                let (t, u0) = m.cdf.sample(u[0]);
                m.mesh.sample_triangle(t, [u0, u[1], u[2]])
            }
        }
    }

    /// Total area.
    pub fn area(&self) -> f64 {
        match &self.shape {
            Shape::Nurbs(p) => p.area(),
            Shape::Sphere(s) => 4.0 * std::f64::consts::PI * s.radius * s.radius,
            Shape::Mesh(m) => m.cdf.total(),
        }
    }

    /// Axis-aligned bounds of the tessellation.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.tessellation.bounds()
    }
}

/// Axis-aligned bounds of boxes: `(+inf, -inf)` when there are none.
pub fn union_bounds(boxes: impl IntoIterator<Item = (DVec3, DVec3)>) -> (DVec3, DVec3) {
    boxes.into_iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), (l, h)| (lo.min(l), hi.max(h)),
    )
}

/// Axis-aligned bounds of points: `(+inf, -inf)` when there are none.
pub fn point_bounds<'a>(points: impl IntoIterator<Item = &'a DVec3>) -> (DVec3, DVec3) {
    union_bounds(points.into_iter().map(|&p| (p, p)))
}

/// A unit vector perpendicular to `n`.
pub fn any_perpendicular(n: DVec3) -> DVec3 {
    let a = if n.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    n.cross(a).normalize()
}
