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

/// Why a surface cannot be built.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum GeometryError {
    /// A NURBS net that is empty or has rows of different lengths.
    NetNotRectangular,
    /// A NURBS degree above the supported one.
    DegreeTooHigh {
        /// `u` or `v`.
        direction: &'static str,
        /// The degree given.
        degree: usize,
        /// The highest supported.
        max: usize,
    },
    /// Fewer control points than the degree needs.
    TooFewControlPoints {
        /// `u` or `v`.
        direction: &'static str,
        /// The degree given.
        degree: usize,
        /// Control points along that direction.
        found: usize,
    },
    /// NURBS weights whose shape is not the net's.
    WeightsShape {
        /// Rows of the net.
        rows: usize,
        /// Columns of the net.
        columns: usize,
    },
    /// A knot vector of the wrong length.
    KnotCount {
        /// `knots_u` or `knots_v`.
        key: &'static str,
        /// Knots given.
        found: usize,
        /// Control points along that direction.
        points: usize,
        /// The degree along it.
        degree: usize,
    },
    /// A knot vector that decreases somewhere.
    KnotsDecrease {
        /// `knots_u` or `knots_v`.
        key: &'static str,
    },
    /// Knots that leave no parameter domain.
    EmptyDomain {
        /// `knots_u` or `knots_v`.
        key: &'static str,
    },
    /// An OBJ file that cannot be read, with the reader's reason.
    Obj(String),
    /// An OBJ vertex that is NaN or infinite.
    NonFiniteVertex {
        /// The OBJ object holding it.
        object: String,
    },
    /// An OBJ file without faces.
    NoFaces,
}

impl std::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use GeometryError::*;
        match self {
            NetNotRectangular => {
                write!(
                    f,
                    "control_points must be a non-empty rectangular net (every row the same length)"
                )
            }
            DegreeTooHigh { direction, degree, max } => {
                write!(f, "degree_{direction} = {degree} is above the supported {max}")
            }
            TooFewControlPoints {
                direction,
                degree,
                found,
            } => write!(
                f,
                "degree_{direction} = {degree} needs at least {} control points along {direction}, found {found}",
                degree + 1
            ),
            WeightsShape { rows, columns } => {
                write!(f, "weights must have the control net's shape, {rows} x {columns}")
            }
            KnotCount {
                key,
                found,
                points,
                degree,
            } => write!(
                f,
                "{key} has {found} knots; {points} control points of degree {degree} need {}",
                points + degree + 1
            ),
            KnotsDecrease { key } => write!(f, "{key} must be non-decreasing"),
            EmptyDomain { key } => write!(f, "{key} gives an empty parameter domain"),
            Obj(m) => write!(f, "{m}"),
            NonFiniteVertex { object } => write!(f, "object '{object}' has a vertex that is not finite"),
            NoFaces => write!(f, "the OBJ file has no faces"),
        }
    }
}

impl std::error::Error for GeometryError {}

/// A point on a surface with its frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The point, world space.
    pub position: DVec3,
    /// Unit normal.
    pub normal: DVec3,
    /// A unit tangent (the first parametric direction where there is one).
    pub tangent: DVec3,
}

/// The shape of an opaque surface.
#[derive(Clone, Debug)]
pub enum Shape {
    /// A rational B-spline patch.
    Nurbs(NurbsPatch),
    /// A sphere.
    Sphere(Sphere),
    /// A triangle mesh read from OBJ.
    Mesh(MeshShape),
}

/// A triangle mesh prepared for area sampling.
#[derive(Clone, Debug)]
pub struct MeshShape {
    /// The triangles.
    pub mesh: TriMesh,
    cdf: Cdf,
}

impl MeshShape {
    /// Prepares `mesh` for area-uniform sampling.
    pub fn new(mesh: TriMesh) -> Self {
        let cdf = Cdf::new((0..mesh.triangles.len()).map(|t| mesh.area(t)));
        MeshShape { mesh, cdf }
    }
}

/// A named opaque surface with a diffuse colour.
#[derive(Clone, Debug)]
pub struct Surface {
    /// The name grooms refer to it by.
    pub name: String,
    /// Linear diffuse albedo (Lambert).
    pub color: [f64; 3],
    /// Its shape.
    pub shape: Shape,
    /// The triangles the z-buffer rasterizes.
    pub tessellation: TriMesh,
}

impl Surface {
    /// A surface of `shape`, tessellated once for the z-buffer.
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
