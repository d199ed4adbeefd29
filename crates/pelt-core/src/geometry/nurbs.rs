//! Rational B-spline (NURBS) patches: the paper's surface.
//!
//! Evaluation follows The NURBS Book (Piegl & Tiller): find the knot span,
//! compute the non-vanishing basis functions by Cox–de Boor, and take the
//! weighted, homogeneous sum. Tangents come from the basis functions'
//! derivatives (A2.3) through the quotient rule of the rational sum, in
//! the same pass as the point.

use glam::{DVec3, DVec4};

use super::{Cdf, GeometryError, SurfacePoint, TriMesh};

/// A validated NURBS patch.
#[derive(Clone, Debug)]
pub struct NurbsPatch {
    degree: [usize; 2],
    count: [usize; 2],
    /// Homogeneous control points `(w·P, w)`, row-major: `i * count_v + j`.
    control: Vec<DVec4>,
    knots: [Vec<f64>; 2],
    /// `(tessellation + 1)²` parameter grid and its triangles.
    grid: usize,
    tessellation: TriMesh,
    cell_cdf: Cdf,
}

impl NurbsPatch {
    /// Checks the net's shape and the knot vectors, then tessellates.
    /// `knots` of `None` become clamped uniform vectors.
    pub fn new(
        degree: [usize; 2],
        points: Vec<Vec<DVec3>>,
        weights: Option<Vec<Vec<f64>>>,
        knots: [Option<Vec<f64>>; 2],
        tessellation: usize,
    ) -> Result<Self, GeometryError> {
        let nu = points.len();
        let nv = points.first().map_or(0, |r| r.len());
        if nu == 0 || nv == 0 || points.iter().any(|r| r.len() != nv) {
            return Err(GeometryError::NetNotRectangular);
        }
        for (dir, (&n, &p)) in ["u", "v"].iter().zip([nu, nv].iter().zip(degree.iter())) {
            if p > MAX_DEGREE {
                return Err(GeometryError::DegreeTooHigh {
                    direction: dir,
                    degree: p,
                    max: MAX_DEGREE,
                });
            }
            if n <= p {
                return Err(GeometryError::TooFewControlPoints {
                    direction: dir,
                    degree: p,
                    found: n,
                });
            }
        }
        let w = match weights {
            Some(w) => {
                if w.len() != nu || w.iter().any(|r| r.len() != nv) {
                    return Err(GeometryError::WeightsShape { rows: nu, columns: nv });
                }
                w
            }
            None => vec![vec![1.0; nv]; nu],
        };
        let mut control = Vec::with_capacity(nu * nv);
        for i in 0..nu {
            for j in 0..nv {
                let wij = w[i][j];
                control.push((points[i][j] * wij).extend(wij));
            }
        }
        let [ku, kv] = knots;
        let knots = [
            check_knots("knots_u", ku, nu, degree[0])?,
            check_knots("knots_v", kv, nv, degree[1])?,
        ];
        let mut patch = NurbsPatch {
            degree,
            count: [nu, nv],
            control,
            knots,
            grid: tessellation.max(1),
            tessellation: TriMesh::default(),
            cell_cdf: Cdf::new([]),
        };
        patch.build_tessellation();
        Ok(patch)
    }

    /// The parameter domain `[lo, hi]` along u (0) or v (1).
    pub fn domain(&self, dir: usize) -> (f64, f64) {
        let k = &self.knots[dir];
        (k[self.degree[dir]], k[self.count[dir]])
    }

    /// The surface point at parameters (u, v).
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        let (su, bu) = basis(&self.knots[0], self.degree[0], self.count[0], u);
        let (sv, bv) = basis(&self.knots[1], self.degree[1], self.count[1], v);
        let mut h = DVec4::ZERO;
        for (a, &nu) in bu.iter().enumerate() {
            let i = su - self.degree[0] + a;
            for (b, &nv) in bv.iter().enumerate() {
                let j = sv - self.degree[1] + b;
                h += self.control[i * self.count[1] + j] * (nu * nv);
            }
        }
        h.truncate() / h.w
    }

    /// Point and frame at (u, v): the point, and its partial derivatives
    /// from the same basis functions, `S_u = (A_u − S·w_u) / w` for the
    /// homogeneous sum `A = (w·S, w)`.
    pub fn frame(&self, u: f64, v: f64) -> SurfacePoint {
        let (su, bu, du) = basis_and_derivative(&self.knots[0], self.degree[0], self.count[0], u);
        let (sv, bv, dv) = basis_and_derivative(&self.knots[1], self.degree[1], self.count[1], v);
        let (mut h, mut hu, mut hv) = (DVec4::ZERO, DVec4::ZERO, DVec4::ZERO);
        for a in 0..bu.len() {
            let i = su - self.degree[0] + a;
            for b in 0..bv.len() {
                let j = sv - self.degree[1] + b;
                let c = self.control[i * self.count[1] + j];
                h += c * (bu[a] * bv[b]);
                hu += c * (du[a] * bv[b]);
                hv += c * (bu[a] * dv[b]);
            }
        }
        let position = h.truncate() / h.w;
        let partial = |d: DVec4| (d.truncate() - position * d.w) / h.w;
        let (du, dv) = (partial(hu), partial(hv));
        let normal = du.cross(dv).try_normalize().unwrap_or(DVec3::Z);
        let tangent = du.try_normalize().unwrap_or_else(|| super::any_perpendicular(normal));
        SurfacePoint {
            position,
            normal,
            tangent,
        }
    }

    fn param(&self, i: usize, j: usize) -> (f64, f64) {
        let (u0, u1) = self.domain(0);
        let (v0, v1) = self.domain(1);
        let g = self.grid as f64;
        (u0 + (u1 - u0) * i as f64 / g, v0 + (v1 - v0) * j as f64 / g)
    }

    fn build_tessellation(&mut self) {
        let g = self.grid;
        let mut mesh = TriMesh::default();
        for i in 0..=g {
            for j in 0..=g {
                let (u, v) = self.param(i, j);
                let f = self.frame(u, v);
                mesh.positions.push(f.position);
                mesh.normals.push(f.normal);
            }
        }
        let row = g as u32 + 1;
        for i in 0..g as u32 {
            for j in 0..g as u32 {
                let a = i * row + j;
                let (b, c, d) = (a + 1, a + row, a + row + 1);
                mesh.triangles.push([a, c, b]);
                mesh.triangles.push([b, c, d]);
            }
        }
        // Cell areas from the two triangles of each cell, for root sampling.
        self.cell_cdf = Cdf::new((0..g * g).map(|c| mesh.area(2 * c) + mesh.area(2 * c + 1)));
        self.tessellation = mesh;
    }

    /// The patch's triangles, for the z-buffer.
    pub fn tessellation(&self) -> &TriMesh {
        &self.tessellation
    }

    /// Approximate area, from the tessellation.
    pub fn area(&self) -> f64 {
        self.cell_cdf.total()
    }

    /// A point uniform by area: a cell by its area, then uniform parameters
    /// inside it, evaluated on the exact surface.
    pub fn sample(&self, u: [f64; 3]) -> SurfacePoint {
        let (cell, _) = self.cell_cdf.sample(u[0]);
        let (i, j) = (cell / self.grid, cell % self.grid);
        let (ua, va) = self.param(i, j);
        let (ub, vb) = self.param(i + 1, j + 1);
        self.frame(ua + (ub - ua) * u[1], va + (vb - va) * u[2])
    }
}

fn check_knots(key: &'static str, knots: Option<Vec<f64>>, n: usize, p: usize) -> Result<Vec<f64>, GeometryError> {
    let want = n + p + 1;
    let k = match knots {
        None => {
            // Clamped uniform: p+1 zeros, interior steps, p+1 ones.
            let interior = n - p;
            (0..want)
                .map(|i| (i.saturating_sub(p).min(interior)) as f64 / interior as f64)
                .collect()
        }
        Some(k) => k,
    };
    if k.len() != want {
        return Err(GeometryError::KnotCount {
            key,
            found: k.len(),
            points: n,
            degree: p,
        });
    }
    if k.windows(2).any(|w| w[1] < w[0]) {
        return Err(GeometryError::KnotsDecrease { key });
    }
    if k[n] <= k[p] {
        return Err(GeometryError::EmptyDomain { key });
    }
    Ok(k)
}

/// The knot span holding `t`, and the p+1 basis functions non-zero there
/// (The NURBS Book, A2.1 and A2.2).
fn basis(knots: &[f64], p: usize, n: usize, t: f64) -> (usize, Basis) {
    let (span, values, _) = cox_de_boor(knots, p, n, t);
    (span, values)
}

/// [`basis`], and the first derivatives of the same functions (The NURBS
/// Book, A2.3 for one derivative): N'ⱼ,ₚ = p·(Nⱼ,ₚ₋₁ / (uⱼ₊ₚ − uⱼ) −
/// Nⱼ₊₁,ₚ₋₁ / (uⱼ₊ₚ₊₁ − uⱼ₊₁)), from the degree p − 1 functions the same
/// recurrence passes through.
fn basis_and_derivative(knots: &[f64], p: usize, n: usize, t: f64) -> (usize, Basis, Basis) {
    let (span, values, lower) = cox_de_boor(knots, p, n, t);
    let mut d = [0.0; MAX_DEGREE + 1];
    if p > 0 {
        let ratio = |value: f64, a: f64, b: f64| if b > a { value / (b - a) } else { 0.0 };
        for (r, dr) in d.iter_mut().enumerate().take(p + 1) {
            let j = span + r - p;
            let left = if r >= 1 {
                ratio(lower[r - 1], knots[j], knots[j + p])
            } else {
                0.0
            };
            let right = if r < p {
                ratio(lower[r], knots[j + 1], knots[j + p + 1])
            } else {
                0.0
            };
            *dr = p as f64 * (left - right);
        }
    }
    (span, values, Basis { values: d, len: p + 1 })
}

/// The knot span of t, its p + 1 non-zero basis functions of degree p,
/// and those of degree p − 1 on the same span (Cox–de Boor, A2.2).
fn cox_de_boor(knots: &[f64], p: usize, n: usize, t: f64) -> (usize, Basis, [f64; MAX_DEGREE + 1]) {
    let t = t.clamp(knots[p], knots[n]);
    let span = if t >= knots[n] {
        // The last non-empty span.
        (p..n).rev().find(|&s| knots[s] < knots[s + 1]).unwrap_or(n - 1)
    } else {
        p + knots[p..=n].partition_point(|&k| k <= t) - 1
    };
    // Fixed arrays: this runs several times per hair root.
    let mut out = [0.0; MAX_DEGREE + 1];
    let mut left = [0.0; MAX_DEGREE + 1];
    let mut right = [0.0; MAX_DEGREE + 1];
    let mut lower = [0.0; MAX_DEGREE + 1];
    out[0] = 1.0;
    for j in 1..=p {
        if j == p {
            lower = out;
        }
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            let denom = right[r + 1] + left[j - r];
            let temp = if denom != 0.0 { out[r] / denom } else { 0.0 };
            out[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        out[j] = saved;
    }
    (
        span,
        Basis {
            values: out,
            len: p + 1,
        },
        lower,
    )
}

/// The highest degree a patch may have.
pub const MAX_DEGREE: usize = 15;

/// The p+1 non-zero basis functions at a parameter.
struct Basis {
    values: [f64; MAX_DEGREE + 1],
    len: usize,
}

impl std::ops::Deref for Basis {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(nu: usize, nv: usize) -> Vec<Vec<DVec3>> {
        (0..nu)
            .map(|i| (0..nv).map(|j| DVec3::new(i as f64, j as f64, 0.0)).collect())
            .collect()
    }

    #[test]
    fn basis_is_a_partition_of_unity() {
        let knots = [0.0, 0.0, 0.0, 0.0, 0.3, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0];
        for k in 0..=50 {
            let (_, b) = basis(&knots, 3, 7, k as f64 / 50.0);
            assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn frames_match_central_differences_of_the_surface() {
        // A rational, bumpy degree-(3, 2) patch with two interior knots: the
        // analytic partials against central differences of `point`, away
        // from the knots, where both are smooth.
        let points: Vec<Vec<DVec3>> = (0..6)
            .map(|i| {
                (0..4)
                    .map(|j| DVec3::new(i as f64, j as f64, ((i * 7 + j * 3) % 5) as f64 * 0.3))
                    .collect()
            })
            .collect();
        let weights = Some(
            (0..6)
                .map(|i| (0..4).map(|j| 1.0 + 0.1 * ((i + 2 * j) % 3) as f64).collect())
                .collect(),
        );
        let knots_u = Some(vec![0.0, 0.0, 0.0, 0.0, 0.3, 0.5, 1.0, 1.0, 1.0, 1.0]);
        let p = NurbsPatch::new([3, 2], points, weights, [knots_u, None], 4).unwrap();
        let h = 1e-6;
        for (u, v) in [(0.1, 0.2), (0.4, 0.7), (0.77, 0.45), (0.9, 0.9)] {
            let f = p.frame(u, v);
            assert!((f.position - p.point(u, v)).length() < 1e-12);
            let du = (p.point(u + h, v) - p.point(u - h, v)) / (2.0 * h);
            let dv = (p.point(u, v + h) - p.point(u, v - h)) / (2.0 * h);
            let normal = du.cross(dv).normalize();
            assert!(
                (f.normal - normal).length() < 1e-7,
                "({u}, {v}): {} against {normal}",
                f.normal
            );
            assert!((f.tangent - du.normalize()).length() < 1e-7);
        }
    }

    #[test]
    fn bilinear_patch_reproduces_its_plane() {
        // A degree-(1,1) patch on a regular net is the identity map, scaled.
        let p = NurbsPatch::new([1, 1], flat(3, 3), None, [None, None], 4).unwrap();
        let q = p.point(0.25, 0.75);
        assert!((q - DVec3::new(0.5, 1.5, 0.0)).length() < 1e-12);
        assert!((p.area() - 4.0).abs() < 1e-9);
        let f = p.frame(0.5, 0.5);
        assert!((f.normal - DVec3::Z).length() < 1e-6);
    }

    #[test]
    fn rational_quarter_circle_is_exact() {
        // The classic degree-2 rational arc, extruded along v.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let arc = [
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let points: Vec<Vec<DVec3>> = arc.iter().map(|&a| vec![a, a + DVec3::Z]).collect();
        let weights = Some(vec![vec![1.0, 1.0], vec![s, s], vec![1.0, 1.0]]);
        let p = NurbsPatch::new([2, 1], points, weights, [None, None], 32).unwrap();
        for k in 0..=10 {
            let q = p.point(k as f64 / 10.0, 0.3);
            assert!(((q.x * q.x + q.y * q.y).sqrt() - 1.0).abs() < 1e-12, "{q}");
        }
        // Quarter cylinder of radius 1 and height 1.
        assert!((p.area() - std::f64::consts::FRAC_PI_2).abs() < 1e-3);
    }

    #[test]
    fn bad_nets_are_refused() {
        assert_eq!(
            NurbsPatch::new([3, 1], flat(3, 3), None, [None, None], 4).unwrap_err(),
            GeometryError::TooFewControlPoints {
                direction: "u",
                degree: 3,
                found: 3
            }
        );
        let bad_knots = Some(vec![0.0, 0.0, 1.0]);
        let e = NurbsPatch::new([1, 1], flat(3, 3), None, [bad_knots, None], 4).unwrap_err();
        assert!(e.to_string().contains("knots_u has 3 knots"), "{e}");
    }
}
