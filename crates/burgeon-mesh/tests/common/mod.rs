//! Shared helpers for the integration tests.
#![allow(dead_code)]

use burgeon_mesh::{EdgeId, Mesh, geometry};

/// Tiny deterministic 64-bit LCG (Knuth's MMIX constants); the high bits are used.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 11
    }
    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 42) as f64
    }
    /// A random live edge.
    pub fn edge(&mut self, mesh: &Mesh) -> EdgeId {
        loop {
            let e = EdgeId::new(self.below(mesh.edge_capacity()));
            if mesh.is_edge_live(e) {
                return e;
            }
        }
    }
}

/// Number of boundary vertices.
pub fn boundary_vertex_count(mesh: &Mesh) -> usize {
    mesh.vertices().filter(|&v| mesh.is_boundary_vertex(v)).count()
}

/// Minimum and maximum edge length.
pub fn edge_length_range(mesh: &Mesh) -> (f64, f64) {
    mesh.edges()
        .map(|e| geometry::edge_length(mesh, e))
        .fold((f64::INFINITY, 0.0), |(lo, hi), l| (lo.min(l), hi.max(l)))
}

/// Smallest interior angle (radians) over all faces.
pub fn min_angle(mesh: &Mesh) -> f64 {
    let mut m = f64::INFINITY;
    for f in mesh.faces() {
        let p = mesh.face_vertices(f).map(|v| mesh.position(v));
        for i in 0..3 {
            let u = p[(i + 1) % 3] - p[i];
            let w = p[(i + 2) % 3] - p[i];
            m = m.min(u.angle_between(w));
        }
    }
    m
}
