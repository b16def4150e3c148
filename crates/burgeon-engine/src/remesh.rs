//! Adaptive remeshing as the surface grows or shrinks: split long edges, collapse short ones, flip for quality.
//!
//! An edge is "long" when its current length **or its rest length** exceeds `l_max`, and "short" when both are
//! below `l_min`. Looking at the rest length too makes remeshing predictive: growth has just lengthened `l̄_e`,
//! and the solve that follows will bring `l_e` close to it, so the equilibrium lands inside `[l_min, l_max]`.
//!
//! Only what needs it is touched: splits and collapses act on the offending edges, and flips are tried only on
//! edges around vertices that a split or collapse modified. Attribute transfer is the mesh's (each column declares
//! its rule); rest lengths are a `Metric` column, so new edges take their rest lengths from the reference
//! triangles laid out from rest lengths and an unstressed mesh stays unstressed.
//!
//! A split puts the new vertex at the chord midpoint, then lifts it along the normal by the sag of an arc of the
//! rest curvature, `δ = κ̄ |ab|² / 8` (exact for a sphere), so a curved surface keeps its bending state; the rest
//! lengths of the edges at the new vertex are rescaled by the change of their current length, which keeps their
//! strain (zero stays zero).

use burgeon_mesh::{DVec3, EdgeAttr, EdgeId, Mesh, VertexAttr, VertexId};

/// Remeshing bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemeshOptions {
    /// Edges shorter than this (in both current and rest length) are collapsed.
    pub l_min: f64,
    /// Edges longer than this (in current or rest length) are split.
    pub l_max: f64,
    /// Flip edges around modified vertices when that improves the Delaunay criterion.
    pub flips: bool,
}

/// What one pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RemeshReport {
    /// Edge splits.
    pub splits: usize,
    /// Edge collapses.
    pub collapses: usize,
    /// Edge flips.
    pub flips: usize,
}

impl RemeshReport {
    /// Whether the topology changed.
    pub fn changed(&self) -> bool {
        self.splits + self.collapses + self.flips > 0
    }
}

fn edge_len(mesh: &Mesh, e: EdgeId) -> f64 {
    let [a, b] = mesh.edge_vertices(e);
    mesh.position(a).distance(mesh.position(b))
}

fn vertex_normal(mesh: &Mesh, v: VertexId) -> DVec3 {
    let mut n = DVec3::ZERO;
    for f in mesh.vertex_faces(v) {
        let [a, b, c] = mesh.face_vertices(f);
        let (pa, pb, pc) = (mesh.position(a), mesh.position(b), mesh.position(c));
        n += (pb - pa).cross(pc - pa);
    }
    n.normalize_or_zero()
}

/// One remeshing pass. `rest_len` is the `Metric` edge column of rest lengths, `rest_curv` the vertex column of
/// rest mean curvatures. Leaves dead slots; call `Mesh::compact` afterwards.
pub fn remesh(mesh: &mut Mesh, rest_len: EdgeAttr, rest_curv: VertexAttr, opts: &RemeshOptions) -> RemeshReport {
    let mut report = RemeshReport::default();
    let mut touched: Vec<VertexId> = Vec::new();
    let long = |mesh: &Mesh, e: EdgeId| edge_len(mesh, e).max(mesh.edge_attr(rest_len)[e.index()]);

    // Splits, longest first, repeated while halves are still too long.
    for _pass in 0..8 {
        let mut cand: Vec<(f64, EdgeId)> =
            mesh.edges().map(|e| (long(mesh, e), e)).filter(|(l, _)| *l > opts.l_max).collect();
        if cand.is_empty() {
            break;
        }
        cand.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, e) in cand {
            if long(mesh, e) <= opts.l_max {
                continue;
            }
            let [a, b] = mesh.edge_vertices(e);
            let chord = mesh.position(a).distance(mesh.position(b));
            let Ok(m) = mesh.split_edge(e) else { continue };
            report.splits += 1;
            lift_new_vertex(mesh, m, chord, rest_len, rest_curv);
            touched.push(m);
        }
    }

    // Collapses, shortest first, when the result keeps every neighbouring edge below l_max.
    let mut cand: Vec<(f64, EdgeId)> =
        mesh.edges().map(|e| (long(mesh, e), e)).filter(|(l, _)| *l < opts.l_min).collect();
    cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (_, e) in cand {
        if !mesh.is_edge_live(e) || long(mesh, e) >= opts.l_min {
            continue;
        }
        let [a, b] = mesh.edge_vertices(e);
        let p = collapse_target(mesh, a, b);
        let too_long = [a, b].iter().any(|&v| {
            mesh.vertex_neighbors(v).into_iter().any(|n| n != a && n != b && mesh.position(n).distance(p) > opts.l_max)
        });
        if too_long {
            continue;
        }
        if let Ok(s) = mesh.collapse_edge(e) {
            report.collapses += 1;
            touched.push(s);
        }
    }

    if opts.flips && !touched.is_empty() {
        report.flips = flip_around(mesh, &touched);
    }
    report
}

/// Where `collapse_edge` will put the survivor (it keeps a boundary endpoint in place).
fn collapse_target(mesh: &Mesh, a: VertexId, b: VertexId) -> DVec3 {
    match (mesh.is_boundary_vertex(a), mesh.is_boundary_vertex(b)) {
        (true, false) => mesh.position(a),
        (false, true) => mesh.position(b),
        _ => 0.5 * (mesh.position(a) + mesh.position(b)),
    }
}

/// Lifts a split vertex off the chord by the rest-curvature sag and rescales its edges' rest lengths to keep
/// their strain.
fn lift_new_vertex(mesh: &mut Mesh, m: VertexId, chord: f64, rest_len: EdgeAttr, rest_curv: VertexAttr) {
    if mesh.is_boundary_vertex(m) {
        return;
    }
    let kappa = mesh.vertex_attr(rest_curv)[m.index()];
    let sag = (kappa * chord * chord / 8.0).clamp(-0.25 * chord, 0.25 * chord);
    if sag == 0.0 {
        return;
    }
    let n = vertex_normal(mesh, m);
    let edges = mesh.vertex_edges(m);
    let before: Vec<f64> = edges.iter().map(|&e| edge_len(mesh, e)).collect();
    let p = mesh.position(m) + sag * n;
    mesh.set_position(m, p);
    for (e, l0) in edges.into_iter().zip(before) {
        let l1 = edge_len(mesh, e);
        if l0 > 0.0 {
            mesh.edge_attr_mut(rest_len)[e.index()] *= l1 / l0;
        }
    }
}

/// Flips the edges around `seeds` whose opposite angles sum to more than π (non-Delaunay), when the two faces
/// are nearly coplanar (so the flip does not cut across a fold). Returns the number of flips.
fn flip_around(mesh: &mut Mesh, seeds: &[VertexId]) -> usize {
    let mut edges: Vec<EdgeId> =
        seeds.iter().filter(|v| mesh.is_vertex_live(**v)).flat_map(|&v| mesh.vertex_edges(v)).collect();
    edges.sort();
    edges.dedup();
    let mut flips = 0;
    for _round in 0..3 {
        let mut any = false;
        for &e in &edges {
            if !mesh.is_edge_live(e) || mesh.is_boundary_edge(e) {
                continue;
            }
            if should_flip(mesh, e) && mesh.flip_edge(e).is_ok() {
                flips += 1;
                any = true;
            }
        }
        if !any {
            break;
        }
    }
    flips
}

fn should_flip(mesh: &Mesh, e: EdgeId) -> bool {
    let [a, b] = mesh.edge_vertices(e);
    let faces = mesh.edge_faces(e);
    let (Some(f0), Some(f1)) = (faces[0], faces[1]) else { return false };
    let opp = |f| mesh.face_vertices(f).into_iter().find(|&v| v != a && v != b);
    let (Some(c), Some(d)) = (opp(f0), opp(f1)) else { return false };
    let (pa, pb, pc, pd) = (mesh.position(a), mesh.position(b), mesh.position(c), mesh.position(d));
    // Faces (a, b, c) and (b, a, d) are consistently oriented; near-parallel normals mean a flat hinge.
    let n0 = (pb - pa).cross(pc - pa).normalize_or_zero();
    let n1 = (pa - pb).cross(pd - pb).normalize_or_zero();
    if n0.dot(n1) < 0.95 {
        return false;
    }
    let cot = |apex: DVec3, p: DVec3, q: DVec3| {
        let (u, w) = (p - apex, q - apex);
        u.dot(w) / u.cross(w).length().max(1e-300)
    };
    let before = cot(pc, pa, pb) + cot(pd, pa, pb);
    if before >= -1e-9 {
        return false;
    }
    // The new faces must be well shaped too: the flipped edge must improve the smallest angle.
    let after = cot(pa, pc, pd) + cot(pb, pc, pd);
    after > before
}
