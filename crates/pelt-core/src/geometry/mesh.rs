//! Triangle meshes, and reading them from OBJ files.

use std::path::Path;

use glam::DVec3;

use super::{GeometryError, SurfacePoint};

/// Triangles with per-vertex normals.
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    /// Vertex positions, world space.
    pub positions: Vec<DVec3>,
    /// Unit per-vertex normals, one per position.
    pub normals: Vec<DVec3>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The corners of triangle `t`.
    pub fn vertices(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }

    /// Area of triangle `t`.
    pub fn area(&self, t: usize) -> f64 {
        let [a, b, c] = self.vertices(t);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Axis-aligned bounds of the vertices.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        super::point_bounds(&self.positions)
    }

    /// A point uniform on triangle `t`.
    pub fn sample_triangle(&self, t: usize, u: [f64; 3]) -> SurfacePoint {
        let (mut b1, mut b2) = (u[0], u[1]);
        if b1 + b2 > 1.0 {
            b1 = 1.0 - b1;
            b2 = 1.0 - b2;
        }
        let b0 = 1.0 - b1 - b2;
        let idx = self.triangles[t].map(|i| i as usize);
        let [a, b, c] = idx.map(|i| self.positions[i]);
        let position = a * b0 + b * b1 + c * b2;
        let face = (b - a).cross(c - a).normalize_or_zero();
        let n = self.normals[idx[0]] * b0 + self.normals[idx[1]] * b1 + self.normals[idx[2]] * b2;
        let normal = n.try_normalize().unwrap_or(face);
        let tangent = (b - a - normal * normal.dot(b - a))
            .try_normalize()
            .unwrap_or_else(|| super::any_perpendicular(normal));
        SurfacePoint {
            position,
            normal,
            tangent,
        }
    }

    /// Fills `normals` with area-weighted vertex normals.
    pub fn compute_normals(&mut self) {
        let mut normals = vec![DVec3::ZERO; self.positions.len()];
        for tri in &self.triangles {
            let [a, b, c] = tri.map(|i| self.positions[i as usize]);
            let n = (b - a).cross(c - a);
            for &i in tri {
                normals[i as usize] += n;
            }
        }
        self.normals = normals
            .into_iter()
            .map(|n| n.try_normalize().unwrap_or(DVec3::Z))
            .collect();
    }
}

/// Reads the triangles of an OBJ file (all its objects, faces triangulated),
/// scaled then translated. Normals are computed when the file has none.
pub fn load_obj(path: &Path, scale: f64, translate: DVec3) -> Result<TriMesh, GeometryError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_lines: true,
        ignore_points: true,
    };
    let bytes = pelt_strands::files::read_regular(path, pelt_strands::files::MAX_FILE_BYTES)
        .map_err(|e| GeometryError::Obj(e.to_string()))?;
    // Materials are not used: a mesh is an opaque surface of one colour.
    let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| GeometryError::Obj(format!("cannot read OBJ: {e}")))?;
    let mut mesh = TriMesh::default();
    let mut have_normals = true;
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        for p in m.positions.chunks_exact(3) {
            let v = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            if !v.is_finite() {
                return Err(GeometryError::NonFiniteVertex {
                    object: model.name.clone(),
                });
            }
            mesh.positions.push(v * scale + translate);
        }
        if m.normals.len() == m.positions.len() {
            for n in m.normals.chunks_exact(3) {
                let v = DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64);
                mesh.normals.push(v.try_normalize().unwrap_or(DVec3::Z));
            }
        } else {
            have_normals = false;
        }
        for t in m.indices.chunks_exact(3) {
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if mesh.triangles.is_empty() {
        return Err(GeometryError::NoFaces);
    }
    if !have_normals {
        mesh.compute_normals();
    }
    Ok(mesh)
}
