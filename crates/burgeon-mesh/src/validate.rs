//! Exhaustive consistency check of the half-edge structure ([`Mesh::validate`]).

use std::collections::HashSet;

use crate::error::MeshError;
use crate::ids::NONE;
use crate::mesh::Mesh;

fn invalid(msg: String) -> Result<(), MeshError> {
    Err(MeshError::Invalid(msg))
}

impl Mesh {
    /// Checks every invariant of the mesh and reports the first violation as [`MeshError::Invalid`], naming
    /// the element. O(V + E + F); meant for tests and debug checks after topology operations.
    ///
    /// Checked: array and column lengths (`column.len() >= dim × capacity`); live counts; for every live
    /// half-edge: live origin, no loop edge, at least one face per edge, for interior half-edges a live face,
    /// `next` in the same face starting where `h` ends, `next³ = h`; twins are `h ^ 1` with swapped
    /// endpoints by construction; every live face points at a half-edge of its own with three distinct
    /// vertices; every live vertex points at a half-edge leaving it, has at most one boundary out-half-edge and
    /// then points at it, and has a single fan covering all its out-half-edges (manifold, not isolated); no two
    /// edges join the same vertices; finite positions; `V − E + F` equals its value at construction, and is
    /// consistent with the number of components `c` and boundary loops `b` (`χ + b` even, `χ <= 2c − b`).
    pub fn validate(&self) -> Result<(), MeshError> {
        let nv = self.v_he.len();
        let nh = self.he_origin.len();
        let nf = self.f_he.len();
        if self.positions.len() != nv {
            return invalid(format!("{} positions for {nv} vertex slots", self.positions.len()));
        }
        if !nh.is_multiple_of(2) || self.he_next.len() != nh || self.he_face.len() != nh {
            return invalid(format!(
                "half-edge arrays have lengths {} / {} / {}",
                nh,
                self.he_next.len(),
                self.he_face.len()
            ));
        }
        let ne = nh / 2;
        for c in &self.vertex_cols {
            if c.data.len() < c.dim * nv {
                return invalid(format!(
                    "vertex column {:?} has {} values, needs {} ({} × {nv})",
                    c.name,
                    c.data.len(),
                    c.dim * nv,
                    c.dim
                ));
            }
        }
        for c in &self.edge_cols {
            if c.data.len() < c.dim * ne {
                return invalid(format!(
                    "edge column {:?} has {} values, needs {} ({} × {ne})",
                    c.name,
                    c.data.len(),
                    c.dim * ne,
                    c.dim
                ));
            }
        }
        for c in &self.face_cols {
            if c.data.len() < c.dim * nf {
                return invalid(format!(
                    "face column {:?} has {} values, needs {} ({} × {nf})",
                    c.name,
                    c.data.len(),
                    c.dim * nf,
                    c.dim
                ));
            }
        }
        let live_v = self.v_he.iter().filter(|&&h| h != NONE).count();
        let live_e = self.he_origin.iter().step_by(2).filter(|&&v| v != NONE).count();
        let live_f = self.f_he.iter().filter(|&&h| h != NONE).count();
        if (live_v, live_e, live_f) != (self.n_vertices, self.n_edges, self.n_faces) {
            return invalid(format!(
                "live counts (V {live_v}, E {live_e}, F {live_f}) differ from stored counts (V {}, E {}, F {})",
                self.n_vertices, self.n_edges, self.n_faces
            ));
        }
        if live_f == 0 {
            return invalid("mesh has no faces".into());
        }

        // Half-edges.
        let mut out_count = vec![0usize; nv];
        let mut boundary_out = vec![0usize; nv];
        for h in 0..nh {
            let e = h / 2;
            let o = self.he_origin[h];
            let to = self.he_origin[h ^ 1];
            if o == NONE || to == NONE {
                if o != to {
                    return invalid(format!("edge {e} is half dead (half-edge {h} origin {o}, twin origin {to})"));
                }
                continue;
            }
            if o as usize >= nv || self.v_he[o as usize] == NONE {
                return invalid(format!("half-edge {h} (edge {e}) starts at dead or missing vertex {o}"));
            }
            if o == to {
                return invalid(format!("edge {e} is a loop at vertex {o}"));
            }
            out_count[o as usize] += 1;
            let f = self.he_face[h];
            if f == NONE {
                boundary_out[o as usize] += 1;
                if self.he_face[h ^ 1] == NONE {
                    return invalid(format!("edge {e} ({o}, {to}) has no face"));
                }
                continue;
            }
            if f as usize >= nf || self.f_he[f as usize] == NONE {
                return invalid(format!("half-edge {h} (edge {e}) belongs to dead or missing face {f}"));
            }
            let n = self.he_next[h];
            if n == NONE || n as usize >= nh || self.he_origin[n as usize] == NONE {
                return invalid(format!("half-edge {h} (edge {e}) in face {f} has an invalid next {n}"));
            }
            if self.he_face[n as usize] != f {
                return invalid(format!(
                    "next of half-edge {h} is half-edge {n}, which lies in face {} instead of face {f}",
                    self.he_face[n as usize]
                ));
            }
            if self.he_origin[n as usize] != to {
                return invalid(format!(
                    "next of half-edge {h} ({o} → {to}) starts at vertex {} instead of {to}",
                    self.he_origin[n as usize]
                ));
            }
            let n2 = self.he_next[n as usize];
            if n2 == NONE || n2 as usize >= nh || self.he_next[n2 as usize] != h as u32 {
                return invalid(format!("face {f} is not a triangle: next³ of half-edge {h} is not itself"));
            }
        }

        // Faces.
        for f in 0..nf {
            let h = self.f_he[f];
            if h == NONE {
                continue;
            }
            if h as usize >= nh || self.he_origin[h as usize] == NONE {
                return invalid(format!("face {f} points at dead or missing half-edge {h}"));
            }
            if self.he_face[h as usize] != f as u32 {
                return invalid(format!(
                    "face {f} points at half-edge {h}, which belongs to face {}",
                    self.he_face[h as usize]
                ));
            }
            let [a, b, c] = self.face_vertices(crate::FaceId::new(f)).map(|v| v.raw());
            if a == b || b == c || a == c {
                return invalid(format!("face {f} repeats a vertex: ({a}, {b}, {c})"));
            }
        }

        // Vertices.
        for v in 0..nv {
            let h = self.v_he[v];
            if h == NONE {
                continue;
            }
            if h as usize >= nh || self.he_origin[h as usize] != v as u32 {
                return invalid(format!("vertex {v} points at half-edge {h}, which does not leave it"));
            }
            if !self.positions[v].is_finite() {
                return invalid(format!("vertex {v} has a non-finite position"));
            }
            if boundary_out[v] > 1 {
                return invalid(format!("vertex {v} has {} boundary half-edges (non-manifold)", boundary_out[v]));
            }
            if boundary_out[v] == 1 && self.he_face[h as usize] != NONE {
                return invalid(format!(
                    "boundary vertex {v} points at interior half-edge {h} instead of its boundary half-edge"
                ));
            }
            let fan = self.out_halfedges(v as u32).count();
            if fan != out_count[v] {
                return invalid(format!(
                    "vertex {v} is non-manifold: its fan reaches {fan} of its {} edges",
                    out_count[v]
                ));
            }
            if fan < 2 {
                return invalid(format!("vertex {v} has only {fan} edge(s)"));
            }
        }

        // Duplicate edges.
        let mut seen = HashSet::with_capacity(live_e);
        for e in 0..ne {
            let (a, b) = (self.he_origin[2 * e], self.he_origin[2 * e + 1]);
            if a == NONE {
                continue;
            }
            if !seen.insert((a.min(b), a.max(b))) {
                return invalid(format!("edge {e} duplicates another edge between vertices {a} and {b}"));
            }
        }

        // Euler characteristic.
        let chi = live_v as i64 - live_e as i64 + live_f as i64;
        if chi != self.euler {
            return invalid(format!(
                "Euler characteristic V − E + F = {chi} changed (was {} at construction)",
                self.euler
            ));
        }
        let components = self.component_count();
        let loops = self.boundary_loop_count()?;
        if (chi + loops as i64) % 2 != 0 || chi > 2 * components as i64 - loops as i64 {
            return invalid(format!(
                "Euler characteristic {chi} is impossible for {components} component(s) with {loops} boundary loop(s)"
            ));
        }
        Ok(())
    }

    /// Number of connected components (through edges) of the live mesh.
    fn component_count(&self) -> usize {
        let nv = self.v_he.len();
        let mut parent: Vec<usize> = (0..nv).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        for e in 0..self.he_origin.len() / 2 {
            let (a, b) = (self.he_origin[2 * e], self.he_origin[2 * e + 1]);
            if a == NONE {
                continue;
            }
            let (ra, rb) = (find(&mut parent, a as usize), find(&mut parent, b as usize));
            if ra != rb {
                parent[ra] = rb;
            }
        }
        (0..nv).filter(|&v| self.v_he[v] != NONE && find(&mut parent, v) == v).count()
    }

    /// Number of boundary loops, walking boundary half-edges `v → w` to the boundary half-edge leaving `w`.
    fn boundary_loop_count(&self) -> Result<usize, MeshError> {
        let nh = self.he_origin.len();
        let mut visited = vec![false; nh];
        let mut loops = 0;
        for h in 0..nh {
            if self.he_origin[h] == NONE || self.he_face[h] != NONE || visited[h] {
                continue;
            }
            loops += 1;
            let mut cur = h;
            let mut steps = 0;
            while !visited[cur] {
                visited[cur] = true;
                let w = self.he_origin[cur ^ 1] as usize;
                cur = self.v_he[w] as usize;
                steps += 1;
                if cur >= nh || self.he_face[cur] != NONE || steps > nh {
                    return Err(MeshError::Invalid(format!(
                        "boundary loop through half-edge {h} is broken at vertex {w}"
                    )));
                }
            }
            if cur != h {
                return Err(MeshError::Invalid(format!("boundary loop through half-edge {h} does not close")));
            }
        }
        Ok(loops)
    }
}
