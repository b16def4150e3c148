//! [`RenderMesh`]: what the GPU draws, built from a Burgeon mesh or a triangle soup.

use burgeon_mesh::{DVec3, Mesh};
use glam::Vec3;

use crate::camera::Bounds;
use crate::error::RenderError;

/// A triangle mesh ready to draw: `f32` positions and unit normals, triangle indices, and optionally one scalar
/// per vertex for a colour map (growth rate, curvature, stress …).
///
/// Normals are area-weighted: `n_v = normalize(Σ_f (b − a) × (c − a))` over the triangles `f = (a, b, c)`
/// around `v` (the cross product's length is twice the area), computed in `f64`; a vertex whose sum vanishes
/// gets +Y.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from the side the normals point to.
    pub indices: Vec<[u32; 3]>,
    /// One scalar per vertex for the colour map, if any.
    pub scalar: Option<Vec<f64>>,
    /// Bounds of the positions, in `f64`.
    pub bounds: Bounds,
}

impl RenderMesh {
    /// Builds a render mesh from positions, triangles and an optional per-vertex scalar (one value per
    /// position). Vertices no triangle uses are kept (they are not drawn) but do not count in the bounds.
    ///
    /// # Errors
    /// [`RenderError::Mesh`] for no triangles, an index out of range, a non-finite coordinate (or one too large
    /// for `f32`), or a scalar slice whose length differs from the vertex count.
    pub fn from_triangles(
        positions: &[DVec3],
        triangles: &[[u32; 3]],
        scalar: Option<&[f64]>,
    ) -> Result<Self, RenderError> {
        if triangles.is_empty() {
            return Err(RenderError::Mesh("the mesh has no triangles".into()));
        }
        if let Some(s) = scalar
            && s.len() != positions.len()
        {
            return Err(RenderError::Mesh(format!(
                "{} property values given for {} vertices",
                s.len(),
                positions.len()
            )));
        }
        for (i, p) in positions.iter().enumerate() {
            if !p.as_vec3().is_finite() {
                return Err(RenderError::Mesh(format!("vertex {i} has a non-finite coordinate: {p}")));
            }
        }
        let mut acc = vec![DVec3::ZERO; positions.len()];
        let mut used = vec![false; positions.len()];
        for (i, t) in triangles.iter().enumerate() {
            if let Some(&v) = t.iter().find(|&&v| v as usize >= positions.len()) {
                return Err(RenderError::Mesh(format!(
                    "triangle {i} refers to vertex {v} but there are only {} vertices",
                    positions.len()
                )));
            }
            let [a, b, c] = t.map(|v| positions[v as usize]);
            let n = (b - a).cross(c - a);
            for &v in t {
                acc[v as usize] += n;
                used[v as usize] = true;
            }
        }
        let normals = acc.iter().map(|n| n.try_normalize().unwrap_or(DVec3::Y).as_vec3()).collect();
        let bounds = Bounds::from_points(positions.iter().zip(&used).filter(|(_, u)| **u).map(|(p, _)| *p));
        Ok(Self {
            positions: positions.iter().map(|p| p.as_vec3()).collect(),
            normals,
            indices: triangles.to_vec(),
            scalar: scalar.map(<[f64]>::to_vec),
            bounds,
        })
    }

    /// Builds a render mesh from a half-edge [`Mesh`] and an optional per-vertex scalar with one value per live
    /// vertex, in the order of [`Mesh::vertices`]. Live vertices are renumbered densely, so the mesh need not be
    /// compacted.
    ///
    /// # Errors
    /// As [`RenderMesh::from_triangles`].
    pub fn from_mesh(mesh: &Mesh, scalar: Option<&[f64]>) -> Result<Self, RenderError> {
        let mut dense = vec![u32::MAX; mesh.vertex_capacity()];
        let mut positions = Vec::with_capacity(mesh.vertex_count());
        for v in mesh.vertices() {
            dense[v.index()] = positions.len() as u32;
            positions.push(mesh.position(v));
        }
        let triangles: Vec<[u32; 3]> = mesh.faces().map(|f| mesh.face_vertices(f).map(|v| dense[v.index()])).collect();
        Self::from_triangles(&positions, &triangles, scalar)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// Smallest and largest finite scalar value, if there is a scalar with at least one finite value.
    pub fn scalar_range(&self) -> Option<(f64, f64)> {
        let s = self.scalar.as_ref()?;
        let mut it = s.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}
