//! The half-edge triangle mesh: storage, construction, queries, attribute columns and compaction.
//!
//! # Representation
//! Index-based half-edge structure. Edge `e` owns half-edges `2e` and `2e + 1` (twins of each other), so
//! `twin(h) = h ^ 1` and `edge(h) = h / 2`. Per half-edge we store its origin vertex, its face (or none for a
//! boundary half-edge) and, for interior half-edges, the next half-edge of its face. Each live face stores one
//! of its half-edges; each live vertex stores one outgoing half-edge, which for a boundary vertex is *the*
//! boundary one (a manifold vertex has at most one). The `next` of a boundary half-edge `v → w` is therefore
//! not stored but derived: it is the outgoing half-edge of `w`.
//!
//! Deleted elements leave dead slots (marked by a sentinel) until [`Mesh::compact`]; new elements are always
//! appended, so ids never get reused before compaction. Per-element attribute columns
//! ([`attributes`](crate::attributes)) are sized to the slot capacity and follow every operation.

use std::collections::{HashMap, HashSet};

use glam::DVec3;

use crate::attributes::{Column, EdgeAttr, EdgeTransfer, FaceAttr, FaceTransfer, VertexAttr, VertexTransfer};
use crate::error::MeshError;
use crate::ids::{EdgeId, FaceId, HalfedgeId, NONE, VertexId};

/// Relative threshold below which an input face counts as zero-area: `area <= DEGENERATE_AREA * bbox_diag²`.
pub const DEGENERATE_AREA: f64 = 1e-14;

/// A manifold triangle mesh (boundaries allowed) with per-element attribute columns.
///
/// Invariants (checked by [`validate`](Self::validate)): every live edge has one or two faces, every face is a
/// triangle, every vertex has exactly one fan of faces, faces are consistently oriented, and all columns have
/// `dim` values per slot. Elements are addressed by typed ids; ids of live elements are stable through the
/// topology operations and renumbered only by [`compact`](Self::compact).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    pub(crate) positions: Vec<DVec3>,
    /// Outgoing half-edge per vertex slot; `NONE` marks a dead vertex.
    pub(crate) v_he: Vec<u32>,
    /// Next half-edge in the face; `NONE` for boundary half-edges (derived instead).
    pub(crate) he_next: Vec<u32>,
    /// Origin vertex; `NONE` marks a dead edge (both sides).
    pub(crate) he_origin: Vec<u32>,
    /// Face; `NONE` for boundary half-edges.
    pub(crate) he_face: Vec<u32>,
    /// One half-edge per face slot; `NONE` marks a dead face.
    pub(crate) f_he: Vec<u32>,
    pub(crate) n_vertices: usize,
    pub(crate) n_edges: usize,
    pub(crate) n_faces: usize,
    /// `V − E + F` at construction; every operation preserves it.
    pub(crate) euler: i64,
    pub(crate) vertex_cols: Vec<Column<VertexTransfer>>,
    pub(crate) edge_cols: Vec<Column<EdgeTransfer>>,
    pub(crate) face_cols: Vec<Column<FaceTransfer>>,
}

/// How [`Mesh::compact`] renumbered the elements: `old index → new id`, `None` for dead slots.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Remap {
    /// Old vertex slot → new vertex id.
    pub vertices: Vec<Option<VertexId>>,
    /// Old edge slot → new edge id (half-edge `2e + s` maps to `2 e' + s`).
    pub edges: Vec<Option<EdgeId>>,
    /// Old face slot → new face id.
    pub faces: Vec<Option<FaceId>>,
}

impl Remap {
    /// New id of old vertex `v`, if it was live.
    pub fn vertex(&self, v: VertexId) -> Option<VertexId> {
        self.vertices.get(v.index()).copied().flatten()
    }
    /// New id of old edge `e`, if it was live.
    pub fn edge(&self, e: EdgeId) -> Option<EdgeId> {
        self.edges.get(e.index()).copied().flatten()
    }
    /// New id of old face `f`, if it was live.
    pub fn face(&self, f: FaceId) -> Option<FaceId> {
        self.faces.get(f.index()).copied().flatten()
    }
}

/// Iterator over the outgoing half-edges of a vertex, clockwise (opposite to the face orientation), starting
/// at the vertex's stored half-edge (the boundary one for a boundary vertex). Guarded against corrupt data.
pub(crate) struct OutHalfedges<'a> {
    mesh: &'a Mesh,
    start: u32,
    cur: u32,
    done: bool,
    guard: usize,
}

impl Iterator for OutHalfedges<'_> {
    type Item = u32;
    fn next(&mut self) -> Option<u32> {
        if self.done {
            return None;
        }
        let h = self.cur;
        self.guard += 1;
        let t = h ^ 1;
        if self.guard > self.mesh.he_origin.len() || self.mesh.he_face[t as usize] == NONE {
            self.done = true;
        } else {
            let n = self.mesh.he_next[t as usize];
            if n == self.start || n == NONE {
                self.done = true;
            } else {
                self.cur = n;
            }
        }
        Some(h)
    }
}

fn to_u32(i: usize) -> u32 {
    debug_assert!(i < NONE as usize);
    i as u32
}

impl Mesh {
    // ------------------------------------------------------------------------------------------------------
    // Construction
    // ------------------------------------------------------------------------------------------------------

    /// Builds a mesh from vertex positions and counter-clockwise triangles, checking that the input is a
    /// consistently oriented manifold triangle mesh (boundaries allowed).
    ///
    /// Checks, in this order of precedence (the first failing check is reported, for the lowest face or
    /// vertex index within that check): [`Empty`](MeshError::Empty),
    /// [`IndexOutOfRange`](MeshError::IndexOutOfRange), [`DegenerateFace`](MeshError::DegenerateFace) (repeated
    /// vertex, or `area <= 1e-14 · bbox_diag²` with the bounding box of the finite positions),
    /// [`NonManifoldEdge`](MeshError::NonManifoldEdge), [`InconsistentOrientation`](MeshError::InconsistentOrientation)
    /// (faces are never silently flipped), [`NonManifoldVertex`](MeshError::NonManifoldVertex),
    /// [`IsolatedVertex`](MeshError::IsolatedVertex), [`NonFinitePosition`](MeshError::NonFinitePosition).
    ///
    /// Vertex `i` of the result is `positions[i]`, face `j` is `triangles[j]` with the same first vertex
    /// (`face_vertices` returns the triangle unchanged). Edge ids follow the first appearance of each edge.
    pub fn from_triangles(positions: Vec<DVec3>, triangles: &[[u32; 3]]) -> Result<Mesh, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        let nv = positions.len();
        if nv >= NONE as usize || triangles.len() >= (NONE as usize) / 4 {
            return Err(MeshError::Invalid(format!(
                "too many elements ({nv} vertices, {} faces) for 32-bit ids",
                triangles.len()
            )));
        }
        for (face, t) in triangles.iter().enumerate() {
            for &index in t {
                if index as usize >= nv {
                    return Err(MeshError::IndexOutOfRange { face, index, vertex_count: nv });
                }
            }
        }
        // Degenerate faces.
        let (lo, hi) = finite_bbox(&positions);
        let diag2 = (hi - lo).length_squared();
        for (face, t) in triangles.iter().enumerate() {
            let [a, b, c] = *t;
            if a == b || b == c || a == c {
                let v = if a == b || a == c { a } else { b };
                return Err(MeshError::DegenerateFace {
                    face,
                    reason: format!("vertex {v} appears twice in ({a}, {b}, {c})"),
                });
            }
            let [pa, pb, pc] = [a, b, c].map(|i| positions[i as usize]);
            let area = 0.5 * (pb - pa).cross(pc - pa).length();
            if area <= DEGENERATE_AREA * diag2 {
                return Err(MeshError::DegenerateFace {
                    face,
                    reason: format!("zero area ({area:e}) of triangle ({a}, {b}, {c})"),
                });
            }
        }
        // Non-manifold edges.
        let mut undirected: HashMap<(u32, u32), usize> = HashMap::with_capacity(triangles.len() * 2);
        for t in triangles {
            for i in 0..3 {
                *undirected.entry(sorted(t[i], t[(i + 1) % 3])).or_insert(0) += 1;
            }
        }
        for t in triangles {
            for i in 0..3 {
                let key = sorted(t[i], t[(i + 1) % 3]);
                let faces = undirected.get(&key).copied().unwrap_or(0);
                if faces > 2 {
                    return Err(MeshError::NonManifoldEdge { a: key.0, b: key.1, faces });
                }
            }
        }
        // Orientation.
        let mut directed: HashSet<(u32, u32)> = HashSet::with_capacity(triangles.len() * 3);
        for (face, t) in triangles.iter().enumerate() {
            for i in 0..3 {
                let (a, b) = (t[i], t[(i + 1) % 3]);
                if !directed.insert((a, b)) {
                    return Err(MeshError::InconsistentOrientation { face, a, b });
                }
            }
        }
        // Build the half-edge structure.
        let ne = undirected.len();
        let nf = triangles.len();
        let mut mesh = Mesh {
            positions,
            v_he: vec![NONE; nv],
            he_next: vec![NONE; 2 * ne],
            he_origin: vec![NONE; 2 * ne],
            he_face: vec![NONE; 2 * ne],
            f_he: vec![NONE; nf],
            n_vertices: 0,
            n_edges: ne,
            n_faces: nf,
            euler: 0,
            vertex_cols: Vec::new(),
            edge_cols: Vec::new(),
            face_cols: Vec::new(),
        };
        let mut edge_of: HashMap<(u32, u32), u32> = HashMap::with_capacity(ne);
        let mut next_edge = 0u32;
        for (f, t) in triangles.iter().enumerate() {
            let mut hs = [0u32; 3];
            for i in 0..3 {
                let (a, b) = (t[i], t[(i + 1) % 3]);
                let e = *edge_of.entry(sorted(a, b)).or_insert_with(|| {
                    let e = next_edge;
                    next_edge += 1;
                    mesh.he_origin[2 * e as usize] = a;
                    mesh.he_origin[2 * e as usize + 1] = b;
                    e
                });
                let h = if mesh.he_origin[2 * e as usize] == a { 2 * e } else { 2 * e + 1 };
                mesh.he_face[h as usize] = to_u32(f);
                hs[i] = h;
            }
            for i in 0..3 {
                mesh.he_next[hs[i] as usize] = hs[(i + 1) % 3];
            }
            mesh.f_he[f] = hs[0];
        }
        // Outgoing half-edges, preferring the boundary one; count boundary out-half-edges per vertex.
        let mut boundary_out = vec![0u32; nv];
        for h in 0..2 * ne {
            let v = mesh.he_origin[h] as usize;
            if mesh.he_face[h] == NONE {
                boundary_out[v] += 1;
                mesh.v_he[v] = to_u32(h);
            } else if mesh.v_he[v] == NONE {
                mesh.v_he[v] = to_u32(h);
            }
        }
        let mut incident = vec![0usize; nv];
        for t in triangles {
            for &v in t {
                incident[v as usize] += 1;
            }
        }
        for v in 0..nv {
            if incident[v] == 0 {
                continue;
            }
            let fan = mesh.out_halfedges(to_u32(v)).filter(|&h| mesh.he_face[h as usize] != NONE).count();
            if boundary_out[v] > 1 || fan != incident[v] {
                return Err(MeshError::NonManifoldVertex { vertex: to_u32(v) });
            }
        }
        if let Some(v) = incident.iter().position(|&n| n == 0) {
            return Err(MeshError::IsolatedVertex { vertex: to_u32(v) });
        }
        if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinitePosition { vertex: to_u32(v) });
        }
        mesh.n_vertices = nv;
        mesh.euler = nv as i64 - ne as i64 + nf as i64;
        Ok(mesh)
    }

    // ------------------------------------------------------------------------------------------------------
    // Counts, iteration, liveness
    // ------------------------------------------------------------------------------------------------------

    /// Number of live vertices.
    pub fn vertex_count(&self) -> usize {
        self.n_vertices
    }
    /// Number of live edges.
    pub fn edge_count(&self) -> usize {
        self.n_edges
    }
    /// Number of live faces.
    pub fn face_count(&self) -> usize {
        self.n_faces
    }
    /// Number of vertex slots (live or dead): the length of [`positions`](Self::positions) and the row count of
    /// every vertex column.
    pub fn vertex_capacity(&self) -> usize {
        self.v_he.len()
    }
    /// Number of edge slots (live or dead): the row count of every edge column.
    pub fn edge_capacity(&self) -> usize {
        self.he_origin.len() / 2
    }
    /// Number of face slots (live or dead): the row count of every face column.
    pub fn face_capacity(&self) -> usize {
        self.f_he.len()
    }
    /// Euler characteristic `V − E + F` of the live elements (2 for a sphere, 1 for a disk, 0 for a tube);
    /// invariant under every topology operation.
    pub fn euler_characteristic(&self) -> i64 {
        self.n_vertices as i64 - self.n_edges as i64 + self.n_faces as i64
    }

    /// Whether `v` is a live vertex of this mesh (false for dead or out-of-range slots).
    pub fn is_vertex_live(&self, v: VertexId) -> bool {
        self.v_he.get(v.index()).is_some_and(|&h| h != NONE)
    }
    /// Whether `e` is a live edge of this mesh (false for dead or out-of-range slots).
    pub fn is_edge_live(&self, e: EdgeId) -> bool {
        self.he_origin.get(2 * e.index()).is_some_and(|&v| v != NONE)
    }
    /// Whether `f` is a live face of this mesh (false for dead or out-of-range slots).
    pub fn is_face_live(&self, f: FaceId) -> bool {
        self.f_he.get(f.index()).is_some_and(|&h| h != NONE)
    }

    /// Live vertices in ascending id order.
    pub fn vertices(&self) -> impl Iterator<Item = VertexId> + '_ {
        self.v_he.iter().enumerate().filter(|(_, h)| **h != NONE).map(|(i, _)| VertexId::new(i))
    }
    /// Live edges in ascending id order.
    pub fn edges(&self) -> impl Iterator<Item = EdgeId> + '_ {
        self.he_origin.iter().step_by(2).enumerate().filter(|(_, v)| **v != NONE).map(|(i, _)| EdgeId::new(i))
    }
    /// Live faces in ascending id order.
    pub fn faces(&self) -> impl Iterator<Item = FaceId> + '_ {
        self.f_he.iter().enumerate().filter(|(_, h)| **h != NONE).map(|(i, _)| FaceId::new(i))
    }
    /// Live half-edges in ascending id order (both sides of every live edge).
    pub fn halfedges(&self) -> impl Iterator<Item = HalfedgeId> + '_ {
        self.he_origin.iter().enumerate().filter(|(_, v)| **v != NONE).map(|(i, _)| HalfedgeId::new(i))
    }

    // ------------------------------------------------------------------------------------------------------
    // Positions
    // ------------------------------------------------------------------------------------------------------

    /// Position of vertex `v`. Panics if `v` is out of range (dead slots return junk).
    pub fn position(&self, v: VertexId) -> DVec3 {
        self.positions[v.index()]
    }
    /// Moves vertex `v` to `p`. No topology changes; callers keep positions finite.
    pub fn set_position(&mut self, v: VertexId, p: DVec3) {
        self.positions[v.index()] = p;
    }
    /// All positions, indexed by [`VertexId::index`]; dead slots may hold junk.
    pub fn positions(&self) -> &[DVec3] {
        &self.positions
    }
    /// All positions, mutable (for solvers updating every vertex at once); dead slots may hold junk.
    pub fn positions_mut(&mut self) -> &mut [DVec3] {
        &mut self.positions
    }
    /// Axis-aligned bounding box `(min, max)` of the live vertices (`(0, 0)` if there are none).
    pub fn bbox(&self) -> (DVec3, DVec3) {
        let mut it = self.vertices().map(|v| self.position(v));
        let Some(first) = it.next() else {
            return (DVec3::ZERO, DVec3::ZERO);
        };
        it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)))
    }

    // ------------------------------------------------------------------------------------------------------
    // Element queries
    // ------------------------------------------------------------------------------------------------------

    /// The three vertices of face `f`, counter-clockwise (the orientation of the input triangle, preserved
    /// through every operation). `f` must be live.
    pub fn face_vertices(&self, f: FaceId) -> [VertexId; 3] {
        let h0 = self.f_he[f.index()];
        let h1 = self.he_next[h0 as usize];
        let h2 = self.he_next[h1 as usize];
        [h0, h1, h2].map(|h| VertexId(self.he_origin[h as usize]))
    }

    /// The three edges of face `f`: edge `i` is opposite vertex `i` of [`face_vertices`](Self::face_vertices),
    /// i.e. it joins `v[(i + 1) % 3]` and `v[(i + 2) % 3]`. `f` must be live.
    pub fn face_edges(&self, f: FaceId) -> [EdgeId; 3] {
        let h0 = self.f_he[f.index()];
        let h1 = self.he_next[h0 as usize];
        let h2 = self.he_next[h1 as usize];
        [h1, h2, h0].map(|h| EdgeId(h >> 1))
    }

    /// The three half-edges of face `f`; half-edge `i` goes from `v[i]` to `v[(i + 1) % 3]`.
    pub fn face_halfedges(&self, f: FaceId) -> [HalfedgeId; 3] {
        let h0 = self.f_he[f.index()];
        let h1 = self.he_next[h0 as usize];
        let h2 = self.he_next[h1 as usize];
        [h0, h1, h2].map(HalfedgeId)
    }

    /// The two endpoints of edge `e`: `[origin(2e), origin(2e + 1)]`. `e` must be live.
    pub fn edge_vertices(&self, e: EdgeId) -> [VertexId; 2] {
        let h = 2 * e.index();
        [VertexId(self.he_origin[h]), VertexId(self.he_origin[h + 1])]
    }

    /// The faces on the two sides of edge `e`, in half-edge order: entry 0 is the face of half-edge `2e`
    /// (traversing `edge_vertices[0] → edge_vertices[1]`), entry 1 that of `2e + 1`. A boundary edge has exactly
    /// one `None` (either entry).
    pub fn edge_faces(&self, e: EdgeId) -> [Option<FaceId>; 2] {
        let h = 2 * e.index();
        [self.he_face[h], self.he_face[h + 1]].map(|f| (f != NONE).then_some(FaceId(f)))
    }

    /// The vertex opposite edge `e` in each of its faces, in the order of [`edge_faces`](Self::edge_faces).
    pub fn edge_opposite_vertices(&self, e: EdgeId) -> [Option<VertexId>; 2] {
        let h = 2 * e.index();
        [h, h + 1].map(|h| {
            (self.he_face[h] != NONE).then(|| {
                let n = self.he_next[h] as usize;
                VertexId(self.he_origin[self.he_next[n] as usize])
            })
        })
    }

    /// Whether edge `e` has only one face.
    pub fn is_boundary_edge(&self, e: EdgeId) -> bool {
        let h = 2 * e.index();
        self.he_face[h] == NONE || self.he_face[h + 1] == NONE
    }

    /// Whether vertex `v` lies on a boundary loop (O(1): its stored half-edge is the boundary one). False for
    /// dead or out-of-range vertices.
    pub fn is_boundary_vertex(&self, v: VertexId) -> bool {
        self.v_he.get(v.index()).and_then(|&h| self.he_face.get(h as usize)).is_some_and(|&f| f == NONE)
    }

    /// Outgoing half-edges of `v` in counter-clockwise order (the orientation of the faces). For a boundary
    /// vertex the list starts with the interior half-edge whose twin is on the boundary and ends with the
    /// vertex's boundary half-edge, so consecutive entries always share a face.
    pub fn outgoing_halfedges(&self, v: VertexId) -> Vec<HalfedgeId> {
        let mut hs: Vec<HalfedgeId> = self.out_halfedges(v.raw()).map(HalfedgeId).collect();
        hs.reverse();
        hs
    }

    /// Neighbours of `v`, counter-clockwise (same order as [`outgoing_halfedges`](Self::outgoing_halfedges)).
    pub fn vertex_neighbors(&self, v: VertexId) -> Vec<VertexId> {
        self.outgoing_halfedges(v).into_iter().map(|h| self.tip(h)).collect()
    }

    /// Edges around `v`, counter-clockwise (same order as [`vertex_neighbors`](Self::vertex_neighbors)).
    pub fn vertex_edges(&self, v: VertexId) -> Vec<EdgeId> {
        self.outgoing_halfedges(v).into_iter().map(|h| EdgeId(h.raw() >> 1)).collect()
    }

    /// Faces around `v`, counter-clockwise; face `i` lies between neighbours `i` and `i + 1`.
    pub fn vertex_faces(&self, v: VertexId) -> Vec<FaceId> {
        self.outgoing_halfedges(v).into_iter().filter_map(|h| self.halfedge_face(h)).collect()
    }

    /// Number of edges incident to `v`.
    pub fn valence(&self, v: VertexId) -> usize {
        self.out_halfedges(v.raw()).count()
    }

    /// The edge joining `a` and `b`, if any (O(valence of `a`)).
    pub fn find_edge(&self, a: VertexId, b: VertexId) -> Option<EdgeId> {
        if !self.is_vertex_live(a) {
            return None;
        }
        self.out_halfedges(a.raw()).find(|&h| self.he_origin[(h ^ 1) as usize] == b.raw()).map(|h| EdgeId(h >> 1))
    }

    /// The boundary loops, each as its vertices in the order of the boundary half-edges (which run opposite to
    /// the faces' orientation, i.e. clockwise around the hole seen from the normal side). Loops are listed by
    /// their lowest vertex id.
    pub fn boundary_loops(&self) -> Vec<Vec<VertexId>> {
        let mut seen = vec![false; self.vertex_capacity()];
        let mut loops = Vec::new();
        for v in self.vertices() {
            if seen[v.index()] || !self.is_boundary_vertex(v) {
                continue;
            }
            let mut lp = Vec::new();
            let mut w = v;
            while !seen[w.index()] && lp.len() <= self.n_vertices {
                seen[w.index()] = true;
                lp.push(w);
                w = self.tip(self.vertex_halfedge(w));
            }
            loops.push(lp);
        }
        loops
    }

    /// Live triangles as raw vertex indices (live faces in ascending id order). Dense, renderable indices after
    /// [`compact`](Self::compact).
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        self.faces().map(|f| self.face_vertices(f).map(VertexId::raw)).collect()
    }

    // ------------------------------------------------------------------------------------------------------
    // Half-edge API (secondary)
    // ------------------------------------------------------------------------------------------------------

    /// Half-edge `2e` of edge `e`, going `edge_vertices(e)[0] → edge_vertices(e)[1]`.
    pub fn edge_halfedge(&self, e: EdgeId) -> HalfedgeId {
        HalfedgeId(2 * e.raw())
    }
    /// The opposite half-edge (`h ^ 1`).
    pub fn twin(&self, h: HalfedgeId) -> HalfedgeId {
        HalfedgeId(h.raw() ^ 1)
    }
    /// The edge of half-edge `h` (`h / 2`).
    pub fn halfedge_edge(&self, h: HalfedgeId) -> EdgeId {
        EdgeId(h.raw() >> 1)
    }
    /// The vertex `h` starts from.
    pub fn origin(&self, h: HalfedgeId) -> VertexId {
        VertexId(self.he_origin[h.index()])
    }
    /// The vertex `h` points to (`origin(twin(h))`).
    pub fn tip(&self, h: HalfedgeId) -> VertexId {
        VertexId(self.he_origin[h.index() ^ 1])
    }
    /// The face of `h`, `None` for a boundary half-edge.
    pub fn halfedge_face(&self, h: HalfedgeId) -> Option<FaceId> {
        let f = self.he_face[h.index()];
        (f != NONE).then_some(FaceId(f))
    }
    /// Whether `h` has no face (it runs along a boundary loop).
    pub fn is_boundary_halfedge(&self, h: HalfedgeId) -> bool {
        self.he_face[h.index()] == NONE
    }
    /// Next half-edge: within the face for an interior half-edge; for a boundary half-edge `v → w`, the next
    /// boundary half-edge of the loop (the one leaving `w`).
    pub fn next(&self, h: HalfedgeId) -> HalfedgeId {
        if self.he_face[h.index()] != NONE {
            HalfedgeId(self.he_next[h.index()])
        } else {
            HalfedgeId(self.v_he[self.he_origin[h.index() ^ 1] as usize])
        }
    }
    /// Previous half-edge (inverse of [`next`](Self::next)).
    pub fn prev(&self, h: HalfedgeId) -> HalfedgeId {
        if self.he_face[h.index()] != NONE {
            HalfedgeId(self.he_next[self.he_next[h.index()] as usize])
        } else {
            // The boundary half-edge entering origin(h) is the twin of the last clockwise out-half-edge.
            let last = self.out_halfedges(self.he_origin[h.index()]).last().unwrap_or(h.raw());
            HalfedgeId(last ^ 1)
        }
    }
    /// Outgoing half-edge stored for vertex `v` (the boundary one if `v` is on the boundary).
    pub fn vertex_halfedge(&self, v: VertexId) -> HalfedgeId {
        HalfedgeId(self.v_he[v.index()])
    }
    /// The half-edge stored for face `f`: the one leaving `face_vertices(f)[0]`.
    pub fn face_halfedge(&self, f: FaceId) -> HalfedgeId {
        HalfedgeId(self.f_he[f.index()])
    }

    pub(crate) fn out_halfedges(&self, v: u32) -> OutHalfedges<'_> {
        let start = self.v_he[v as usize];
        OutHalfedges { mesh: self, start, cur: start, done: start == NONE, guard: 0 }
    }

    // ------------------------------------------------------------------------------------------------------
    // Compaction
    // ------------------------------------------------------------------------------------------------------

    /// Renumbers the live elements densely in ascending order of their old ids and moves positions and every
    /// attribute column accordingly. Returns the old → new maps. Face orientation and the starting vertex of
    /// each face are preserved, so `triangles()` after equals `triangles()` before with indices remapped.
    pub fn compact(&mut self) -> Remap {
        let vmap = dense_map(&self.v_he, |h| h != NONE);
        let emap: Vec<u32> = {
            let live: Vec<u32> = self.he_origin.iter().step_by(2).copied().collect();
            dense_map(&live, |v| v != NONE)
        };
        let fmap = dense_map(&self.f_he, |h| h != NONE);
        let map_he = |h: u32| {
            if h == NONE { NONE } else { 2 * emap[(h >> 1) as usize] + (h & 1) }
        };
        let map_opt = |m: &[u32], i: u32| if i == NONE { NONE } else { m[i as usize] };

        let vorder: Vec<usize> = self.vertices().map(VertexId::index).collect();
        let eorder: Vec<usize> = self.edges().map(EdgeId::index).collect();
        let forder: Vec<usize> = self.faces().map(FaceId::index).collect();

        let positions = vorder.iter().map(|&v| self.positions[v]).collect();
        let v_he = vorder.iter().map(|&v| map_he(self.v_he[v])).collect();
        let mut he_next = Vec::with_capacity(2 * eorder.len());
        let mut he_origin = Vec::with_capacity(2 * eorder.len());
        let mut he_face = Vec::with_capacity(2 * eorder.len());
        for &e in &eorder {
            for h in [2 * e, 2 * e + 1] {
                he_next.push(map_he(self.he_next[h]));
                he_origin.push(map_opt(&vmap, self.he_origin[h]));
                he_face.push(map_opt(&fmap, self.he_face[h]));
            }
        }
        let f_he = forder.iter().map(|&f| map_he(self.f_he[f])).collect();
        self.positions = positions;
        self.v_he = v_he;
        self.he_next = he_next;
        self.he_origin = he_origin;
        self.he_face = he_face;
        self.f_he = f_he;
        for c in &mut self.vertex_cols {
            c.compact(&vorder);
        }
        for c in &mut self.edge_cols {
            c.compact(&eorder);
        }
        for c in &mut self.face_cols {
            c.compact(&forder);
        }
        let opt = |m: &[u32]| -> Vec<Option<u32>> { m.iter().map(|&i| (i != NONE).then_some(i)).collect() };
        Remap {
            vertices: opt(&vmap).into_iter().map(|i| i.map(VertexId)).collect(),
            edges: opt(&emap).into_iter().map(|i| i.map(EdgeId)).collect(),
            faces: opt(&fmap).into_iter().map(|i| i.map(FaceId)).collect(),
        }
    }

    // ------------------------------------------------------------------------------------------------------
    // Allocation helpers for the topology operations
    // ------------------------------------------------------------------------------------------------------

    /// Appends a vertex slot at `p` (out-half-edge to be set by the caller) with default column values.
    pub(crate) fn alloc_vertex(&mut self, p: DVec3) -> u32 {
        let v = to_u32(self.v_he.len());
        self.positions.push(p);
        self.v_he.push(NONE);
        for c in &mut self.vertex_cols {
            c.push_default();
        }
        self.n_vertices += 1;
        v
    }

    /// Appends an edge slot (two half-edges with the given origins, no faces) with default column values.
    pub(crate) fn alloc_edge(&mut self, from: u32, to: u32) -> u32 {
        let e = to_u32(self.he_origin.len() / 2);
        self.he_origin.extend([from, to]);
        self.he_next.extend([NONE, NONE]);
        self.he_face.extend([NONE, NONE]);
        for c in &mut self.edge_cols {
            c.push_default();
        }
        self.n_edges += 1;
        e
    }

    /// Appends a face slot (half-edge to be set by the caller) with default column values.
    pub(crate) fn alloc_face(&mut self) -> u32 {
        let f = to_u32(self.f_he.len());
        self.f_he.push(NONE);
        for c in &mut self.face_cols {
            c.push_default();
        }
        self.n_faces += 1;
        f
    }

    pub(crate) fn kill_vertex(&mut self, v: u32) {
        self.v_he[v as usize] = NONE;
        self.n_vertices -= 1;
    }

    pub(crate) fn kill_edge(&mut self, e: u32) {
        for h in [2 * e as usize, 2 * e as usize + 1] {
            self.he_origin[h] = NONE;
            self.he_next[h] = NONE;
            self.he_face[h] = NONE;
        }
        self.n_edges -= 1;
    }

    pub(crate) fn kill_face(&mut self, f: u32) {
        self.f_he[f as usize] = NONE;
        self.n_faces -= 1;
    }
}

// ----------------------------------------------------------------------------------------------------------
// Attribute columns
// ----------------------------------------------------------------------------------------------------------

macro_rules! attr_api {
    (
        $kind:literal, $Handle:ident, $Transfer:ident, $cols:ident, $cap:ident,
        $add:ident, $get:ident, $get_mut:ident, $by_name:ident, $list:ident, $name:ident, $dim:ident,
        $transfer:ident, $value:ident, $value_mut:ident, $Id:ident
    ) => {
        impl Mesh {
            #[doc = concat!("Adds a per-", $kind, " column of `dim` f64 values per slot, transferred by `transfer`")]
            #[doc = concat!(" through topology operations, every slot (and every future ", $kind, ") starting at")]
            /// `default` (an empty `default` means zeros).
            ///
            /// If a column of that name already exists it is replaced (re-initialised with the new `dim`,
            /// `transfer` and `default`) and its handle is returned, so that "add" is idempotent.
            ///
            /// # Panics
            /// Panics if `default` is neither empty nor of length `dim` (a programming error, not input data).
            pub fn $add(&mut self, name: &str, dim: usize, transfer: $Transfer, default: &[f64]) -> $Handle {
                let col = Column::new(name, dim, transfer, default, self.$cap());
                if let Some(i) = self.$cols.iter().position(|c| c.name == name) {
                    self.$cols[i] = col;
                    $Handle(i)
                } else {
                    self.$cols.push(col);
                    $Handle(self.$cols.len() - 1)
                }
            }

            #[doc = concat!("The flat values of a per-", $kind, " column: `dim` values per slot,")]
            #[doc = concat!(" `len = dim × ", stringify!($cap), "()`, slot `i` at `[i·dim, (i+1)·dim)`; dead slots hold junk.")]
            ///
            /// # Panics
            /// Panics if the handle was not issued by this mesh.
            pub fn $get(&self, a: $Handle) -> &[f64] {
                &self.$cols[a.0].data
            }

            #[doc = concat!("Mutable flat values of a per-", $kind, " column (same layout as the shared accessor).")]
            pub fn $get_mut(&mut self, a: $Handle) -> &mut [f64] {
                &mut self.$cols[a.0].data
            }

            #[doc = concat!("The handle of the per-", $kind, " column called `name`, if any.")]
            pub fn $by_name(&self, name: &str) -> Option<$Handle> {
                self.$cols.iter().position(|c| c.name == name).map($Handle)
            }

            #[doc = concat!("Handles of all per-", $kind, " columns, in creation order.")]
            pub fn $list(&self) -> impl Iterator<Item = $Handle> + '_ {
                (0..self.$cols.len()).map($Handle)
            }

            #[doc = concat!("Name of a per-", $kind, " column.")]
            pub fn $name(&self, a: $Handle) -> &str {
                &self.$cols[a.0].name
            }

            #[doc = concat!("Number of values per ", $kind, " of a column.")]
            pub fn $dim(&self, a: $Handle) -> usize {
                self.$cols[a.0].dim
            }

            #[doc = concat!("Transfer rule of a per-", $kind, " column.")]
            pub fn $transfer(&self, a: $Handle) -> $Transfer {
                self.$cols[a.0].transfer
            }

            #[doc = concat!("The `dim` values of one ", $kind, " in a column.")]
            pub fn $value(&self, a: $Handle, id: $Id) -> &[f64] {
                self.$cols[a.0].value(id.index())
            }

            #[doc = concat!("The `dim` values of one ", $kind, " in a column, mutable.")]
            pub fn $value_mut(&mut self, a: $Handle, id: $Id) -> &mut [f64] {
                let c = &mut self.$cols[a.0];
                let d = c.dim;
                &mut c.data[id.index() * d..(id.index() + 1) * d]
            }
        }
    };
}

attr_api!(
    "vertex",
    VertexAttr,
    VertexTransfer,
    vertex_cols,
    vertex_capacity,
    add_vertex_attr,
    vertex_attr,
    vertex_attr_mut,
    vertex_attr_by_name,
    vertex_attrs,
    vertex_attr_name,
    vertex_attr_dim,
    vertex_attr_transfer,
    vertex_value,
    vertex_value_mut,
    VertexId
);
attr_api!(
    "edge",
    EdgeAttr,
    EdgeTransfer,
    edge_cols,
    edge_capacity,
    add_edge_attr,
    edge_attr,
    edge_attr_mut,
    edge_attr_by_name,
    edge_attrs,
    edge_attr_name,
    edge_attr_dim,
    edge_attr_transfer,
    edge_value,
    edge_value_mut,
    EdgeId
);
attr_api!(
    "face",
    FaceAttr,
    FaceTransfer,
    face_cols,
    face_capacity,
    add_face_attr,
    face_attr,
    face_attr_mut,
    face_attr_by_name,
    face_attrs,
    face_attr_name,
    face_attr_dim,
    face_attr_transfer,
    face_value,
    face_value_mut,
    FaceId
);

fn sorted(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

/// Bounding box of the finite positions (zero box if none).
fn finite_bbox(positions: &[DVec3]) -> (DVec3, DVec3) {
    let mut it = positions.iter().copied().filter(|p| p.is_finite());
    let Some(first) = it.next() else {
        return (DVec3::ZERO, DVec3::ZERO);
    };
    it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)))
}

/// Dense renumbering: live slot `i` → its rank among live slots, dead → `NONE`.
fn dense_map(slots: &[u32], live: impl Fn(u32) -> bool) -> Vec<u32> {
    let mut next = 0u32;
    slots
        .iter()
        .map(|&s| {
            if live(s) {
                next += 1;
                next - 1
            } else {
                NONE
            }
        })
        .collect()
}
