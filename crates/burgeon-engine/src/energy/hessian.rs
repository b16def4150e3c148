//! Analytic Hessians of the elastic energy of §3.2, for a second-order (Newton) solve.
//!
//! `∇²E = ∇²E_membrane + ∇²E_bending`; the pressure term `−Σ_v (x_v − x̃_v)·F_N^v` is linear in `x` within a solver
//! sub-step (its load is frozen, see [`pressure`](super::pressure)), so its Hessian is zero and it does not appear.
//!
//! * **Membrane** (one dense 9×9 block per face, exact). With the current metric `a = [a11, a12, a22] =
//!   [e1·e1, e1·e2, e2·e2]`, `e1 = x1 − x0`, `e2 = x2 − x0`, `B = ā⁻¹a`, `tr ε = ½(tr B − 2)`,
//!   `tr ε² = ¼(tr B² − 2 tr B + 2)`, `W = λ/2 (tr ε)² + μ tr ε²`. In the basis `E_11, E_12 = E_21, E_22` of
//!   symmetric 2×2 matrices, `tr B = gᵀa` with `g_p = tr(ā⁻¹E_p) = [ā⁻¹11, 2ā⁻¹12, ā⁻¹22]` and `tr B² = aᵀTa` with
//!   `T_pq = tr(ā⁻¹E_p ā⁻¹E_q)`, so `∂W/∂a = (λ tr ε/2) g + (μ/2)(Ta − g)` and `∂²W/∂a² = (λ/4) g gᵀ + (μ/2) T`.
//!   Then `∂²E_t/∂x² = k_t Ā_t [J_aᵀ (∂²W/∂a²) J_a + Σ_p (∂W/∂a_p) ∂²a_p/∂x²]`, where
//!   `∂²a11/∂e1² = 2I`, `∂²a12/∂e1∂e2 = I`, `∂²a22/∂e2² = 2I`.
//! * **Bending** (one dense `3m × 3m` block per interior vertex `v`, `m` = 1 + valence, exact, not Gauss–Newton).
//!   `E_v = k_b Ā_v (H_v − H̄_v)²` is a function of the seven numbers `u = (S_v, N_v, A_v)`, each a sum over the
//!   ring faces of a per-face function `φ_f` of that face's three corners (cotangent terms, face normal, mixed
//!   Voronoi area). Both are differentiated to second order in forward mode with a small "jet" number (value,
//!   gradient, dense Hessian): `E(u)` with 7 variables, each `φ_f` with 9. The chain rule then gives
//!   `∇²E_v = J_uᵀ (∂²E/∂u²) J_u + Σ_f Σ_p (∂E/∂u_p) ∇²φ_{f,p}`, with `J_u = Σ_f ∇φ_f`. The mixed area's branch
//!   (obtuse or not) is taken from the current values, as the energy does; the Hessian is that of the branch.
//!   Boundary vertices, and vertices with a degenerate ring (`A_v ≤ 0` or `N_v = 0`), contribute nothing;
//!   degenerate faces are skipped, as in the energy.
//! * **PSD projection** (optional, per element): each dense element block is eigendecomposed (cyclic Jacobi,
//!   [`symmetric_eigen`]) and, if it has an eigenvalue below `−PSD_TOL · max|λ|`, rebuilt as `V max(Λ, 0) Vᵀ`; a
//!   block with no such eigenvalue is left untouched, so the projected Hessian equals the unprojected one when
//!   every element block is already positive semi-definite. The sum of projected blocks is positive
//!   semi-definite (up to the eigensolver's rounding).
//!
//! Sparse storage: [`HessianPattern`] is built once per topology and holds the lower-triangular CSC layout of
//! `∇²E` (diagonal always present) and, for every element, the table that scatters its block into the CSC values;
//! [`assemble`] fills the values for one pose. [`dense_hessian`] is a dense reference for tests on small meshes.

use std::ops::{Add, Mul, Sub};

use super::{EnergyModel, RestTriangle, Topology};

/// Relative threshold under which an element block's eigenvalue counts as negative in the PSD projection:
/// eigenvalues in `[−PSD_TOL · max|λ|, 0)` are rounding noise around exact null modes (rigid motions) and are
/// kept, so that a PSD block is returned unchanged.
pub const PSD_TOL: f64 = 1e-12;

// ---------------------------------------------------------------------------------------------------------------
// Sparsity pattern
// ---------------------------------------------------------------------------------------------------------------

/// Where one 3×3 block `(li, lj)` of an element block (local vertex indices into the element's stencil, with
/// global vertex `v_li ≥ v_lj`) goes in the CSC values: entry `(3v_li + a, 3v_lj + b)` is at `pos[b] + a` for an
/// off-diagonal vertex pair, and at `pos[b] + a − b` (`a ≥ b` only) when `li == lj`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Slot {
    li: u32,
    lj: u32,
    pos: [usize; 3],
}

/// A face in the one ring of a bending stencil: its index and the stencil-local index of each corner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct RingFace {
    face: u32,
    loc: [u32; 3],
}

/// One interior vertex's bending element: its stencil (the vertex first, then its neighbours in increasing
/// order), its ring faces and its scatter slots, as ranges into the pattern's flat arrays.
#[derive(Clone, Debug, PartialEq, Eq)]
struct VertexElement {
    v: u32,
    stencil: std::ops::Range<usize>,
    ring: std::ops::Range<usize>,
    slots: std::ops::Range<usize>,
}

/// Lower-triangular CSC sparsity pattern of the energy Hessian of one topology, with the scatter tables of its
/// elements (one 9×9 membrane block per face, one bending block per interior vertex over the vertex and its
/// neighbours).
///
/// Column `c` holds rows `row_idx[col_ptr[c]..col_ptr[c + 1]]`, sorted increasingly, all `≥ c`, and the first is
/// the diagonal `c` itself (present for every column, also of isolated vertices). Dof `3i + k` is coordinate `k`
/// of vertex `i`, as in the pose. Rebuild it whenever the connectivity (or the boundary flags) change.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HessianPattern {
    dim: usize,
    faces: Vec<[u32; 3]>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Slots of face `f` are `face_slots[face_slot_ptr[f]..face_slot_ptr[f + 1]]`.
    face_slot_ptr: Vec<usize>,
    face_slots: Vec<Slot>,
    vertices: Vec<VertexElement>,
    stencil: Vec<u32>,
    ring: Vec<RingFace>,
    vertex_slots: Vec<Slot>,
}

impl HessianPattern {
    /// Builds the pattern of `topology`: the union of the membrane face stencils and of the bending vertex
    /// stencils (every non-boundary vertex with at least one face), whatever the stiffnesses.
    pub fn new(topology: &Topology) -> Self {
        let n = topology.vertex_count;
        let faces = &topology.faces;
        let mut vertex_faces: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (fi, f) in faces.iter().enumerate() {
            for &c in f {
                vertex_faces[c as usize].push(fi as u32);
            }
        }
        // Bending stencils and their ring faces.
        let mut vertices = Vec::new();
        let mut stencil: Vec<u32> = Vec::new();
        let mut ring = Vec::new();
        for v in 0..n {
            if topology.boundary.get(v).copied().unwrap_or(true) || vertex_faces[v].is_empty() {
                continue;
            }
            let start = stencil.len();
            let mut nb: Vec<u32> =
                vertex_faces[v].iter().flat_map(|&f| faces[f as usize]).filter(|&w| w as usize != v).collect();
            nb.sort_unstable();
            nb.dedup();
            stencil.push(v as u32);
            stencil.extend(&nb);
            let local =
                |w: u32| -> u32 { if w as usize == v { 0 } else { 1 + nb.binary_search(&w).map_or(0, |i| i) as u32 } };
            let ring_start = ring.len();
            for &f in &vertex_faces[v] {
                let fv = faces[f as usize];
                ring.push(RingFace { face: f, loc: fv.map(local) });
            }
            vertices.push(VertexElement {
                v: v as u32,
                stencil: start..stencil.len(),
                ring: ring_start..ring.len(),
                slots: 0..0,
            });
        }
        // Vertex-level lower pattern: for each column vertex J, the sorted row vertices I ≥ J (J first).
        let mut cols: Vec<Vec<u32>> = (0..n as u32).map(|j| vec![j]).collect();
        let mut add_stencil = |st: &[u32]| {
            for &i in st {
                for &j in st {
                    if i > j {
                        cols[j as usize].push(i);
                    }
                }
            }
        };
        for f in faces {
            add_stencil(f);
        }
        for e in &vertices {
            add_stencil(&stencil[e.stencil.clone()]);
        }
        for c in &mut cols {
            c.sort_unstable();
            c.dedup();
        }
        // Scalar CSC: column 3J + b holds rows 3J + b..3J + 3, then 3I..3I + 3 for each I > J.
        let dim = 3 * n;
        let mut col_ptr = Vec::with_capacity(dim + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (j, c) in cols.iter().enumerate() {
            for b in 0..3 {
                for &i in c {
                    let i = i as usize;
                    let first = if i == j { b } else { 0 };
                    row_idx.extend((first..3).map(|a| 3 * i + a));
                }
                col_ptr.push(row_idx.len());
            }
        }
        let slots_of = |st: &[u32]| -> Vec<Slot> {
            let mut out = Vec::new();
            for (li, &vi) in st.iter().enumerate() {
                for (lj, &vj) in st.iter().enumerate() {
                    if vi < vj || (vi == vj && li != lj) {
                        continue;
                    }
                    let (i, j) = (vi as usize, vj as usize);
                    let t = cols[j].binary_search(&vi).map_or(0, |t| t);
                    let pos = [0, 1, 2].map(|b| {
                        let c = col_ptr[3 * j + b];
                        if i == j { c } else { c + (3 - b) + 3 * (t - 1) }
                    });
                    out.push(Slot { li: li as u32, lj: lj as u32, pos });
                }
            }
            out
        };
        let mut face_slot_ptr = vec![0];
        let mut face_slots = Vec::new();
        for f in faces {
            face_slots.extend(slots_of(f));
            face_slot_ptr.push(face_slots.len());
        }
        let mut vertex_slots = Vec::new();
        for e in &mut vertices {
            let s = slots_of(&stencil[e.stencil.clone()]);
            let start = vertex_slots.len();
            vertex_slots.extend(s);
            e.slots = start..vertex_slots.len();
        }
        Self {
            dim,
            faces: faces.clone(),
            col_ptr,
            row_idx,
            face_slot_ptr,
            face_slots,
            vertices,
            stencil,
            ring,
            vertex_slots,
        }
    }

    /// Matrix size, `3N`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of stored (lower-triangular) entries, the length of the values array.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// CSC column pointers (`dim + 1` entries).
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }

    /// CSC row indices, sorted within each column, diagonal first.
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// The stored `(row, col)` pairs (`row ≥ col`) in values order.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.dim).flat_map(move |c| self.row_idx[self.col_ptr[c]..self.col_ptr[c + 1]].iter().map(move |&r| (r, c)))
    }

    /// Largest bending stencil, in vertices.
    fn max_stencil(&self) -> usize {
        self.vertices.iter().map(|e| e.stencil.len()).max().unwrap_or(0).max(3)
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Assembly
// ---------------------------------------------------------------------------------------------------------------

/// Fills `values` (the CSC values of `pattern`, length [`HessianPattern::nnz`]) with the lower triangle of
/// `∇²(E_membrane + E_bending)` at pose `x` (the pressure term's Hessian is zero); with `project_psd` each element
/// block is first projected onto the positive semi-definite cone (module docs). Returns the number of negative
/// eigenvalues clamped (0 without projection).
///
/// # Panics
/// If `pattern` was not built from `model.topology` (dimension or face count differ), if `x` or `values` has the
/// wrong length, or if the model's rest data is out of date with its topology.
pub fn assemble(
    model: &EnergyModel,
    x: &[f64],
    project_psd: bool,
    pattern: &HessianPattern,
    values: &mut [f64],
) -> usize {
    assert_eq!(values.len(), pattern.nnz(), "hessian::assemble: values length differs from the pattern's nnz");
    values.fill(0.0);
    for_each_block(model, x, project_psd, pattern, |slots, k, block| {
        for s in slots {
            let (li, lj) = (3 * s.li as usize, 3 * s.lj as usize);
            let diag = s.li == s.lj;
            for b in 0..3 {
                for a in if diag { b } else { 0 }..3 {
                    let at = if diag { s.pos[b] + a - b } else { s.pos[b] + a };
                    values[at] += block[(li + a) * k + lj + b];
                }
            }
        }
    })
}

/// Dense `3N × 3N` Hessian (row-major, both triangles) of `E_membrane + E_bending` at pose `x`, element blocks
/// projected when `project_psd`; a reference for tests on small meshes.
///
/// # Panics
/// If `x` has the wrong length or the model's rest data is out of date with its topology.
pub fn dense_hessian(model: &EnergyModel, x: &[f64], project_psd: bool) -> Vec<f64> {
    let pattern = HessianPattern::new(&model.topology);
    let n = pattern.dim();
    let mut h = vec![0.0; n * n];
    let mut scatter = |stencil: &[u32], k: usize, block: &[f64]| {
        for (li, &vi) in stencil.iter().enumerate() {
            for (lj, &vj) in stencil.iter().enumerate() {
                for a in 0..3 {
                    for b in 0..3 {
                        h[(3 * vi as usize + a) * n + 3 * vj as usize + b] += block[(3 * li + a) * k + 3 * lj + b];
                    }
                }
            }
        }
    };
    for_each_element(model, x, project_psd, &pattern, |e, k, block| match e {
        Element::Face(f) => scatter(&pattern.faces[f], k, block),
        Element::Vertex(i) => scatter(&pattern.stencil[pattern.vertices[i].stencil.clone()], k, block),
    });
    h
}

/// An element of the pattern: a face (membrane) or the `i`-th bending vertex element.
#[derive(Clone, Copy)]
enum Element {
    Face(usize),
    Vertex(usize),
}

/// Runs `sink(slots, k, block)` on every non-zero element block (row-major `k × k`).
fn for_each_block(
    model: &EnergyModel,
    x: &[f64],
    project_psd: bool,
    pattern: &HessianPattern,
    mut sink: impl FnMut(&[Slot], usize, &[f64]),
) -> usize {
    for_each_element(model, x, project_psd, pattern, |e, k, block| match e {
        Element::Face(f) => sink(&pattern.face_slots[pattern.face_slot_ptr[f]..pattern.face_slot_ptr[f + 1]], k, block),
        Element::Vertex(i) => sink(&pattern.vertex_slots[pattern.vertices[i].slots.clone()], k, block),
    })
}

fn for_each_element(
    model: &EnergyModel,
    x: &[f64],
    project_psd: bool,
    pattern: &HessianPattern,
    mut sink: impl FnMut(Element, usize, &[f64]),
) -> usize {
    let t = &model.topology;
    let nf = t.faces.len();
    assert!(
        pattern.dim == model.dim() && pattern.faces.len() == nf,
        "hessian: pattern built for another topology (rebuild it after remeshing)"
    );
    assert_eq!(x.len(), model.dim(), "hessian: pose length differs from 3 × vertex count");
    let (xs, _) = x.as_chunks::<3>();
    let (lambda, mu, kb) = (model.stiffness.lambda, model.stiffness.mu, model.stiffness.k_bend);
    let mut eig = EigenWork::default();
    let mut clamped = 0;
    if lambda != 0.0 || mu != 0.0 {
        assert!(
            model.rest_faces.len() >= nf && model.face_stiffness.len() >= nf,
            "hessian: rest data out of date with the topology (call update_rest)"
        );
        let mut block = [0.0; 81];
        for (fi, f) in t.faces.iter().enumerate() {
            let p = f.map(|c| xs[c as usize]);
            let w = model.rest_faces[fi].area * model.face_stiffness[fi];
            membrane_block(&model.rest_faces[fi], w, lambda, mu, p, &mut block);
            if project_psd {
                clamped += project_block(&mut block, 9, &mut eig);
            }
            sink(Element::Face(fi), 9, &block);
        }
    }
    if kb != 0.0 {
        let n = t.vertex_count;
        assert!(
            model.rest_curv.len() >= n && model.rest_vertex_area.len() >= n,
            "hessian: rest data out of date with the topology (call update_rest)"
        );
        let mut work = VertexWork::new(3 * pattern.max_stencil());
        for (i, e) in pattern.vertices.iter().enumerate() {
            let v = e.v as usize;
            let k = 3 * e.stencil.len();
            let ring = &pattern.ring[e.ring.clone()];
            if !bending_block(xs, &t.faces, ring, k, model.rest_curv[v], model.rest_vertex_area[v], kb, &mut work) {
                continue;
            }
            let block = &mut work.block[..k * k];
            if project_psd {
                clamped += project_block(block, k, &mut eig);
            }
            sink(Element::Vertex(i), k, block);
        }
    }
    clamped
}

// ---------------------------------------------------------------------------------------------------------------
// Membrane
// ---------------------------------------------------------------------------------------------------------------

/// Exact 9×9 Hessian (row-major, corner-major dofs `3c + k`) of `w W(a)` for one triangle with corners `p` (module
/// docs for the formulas), `w = k_t Ā_t`.
fn membrane_block(rest: &RestTriangle, w: f64, lambda: f64, mu: f64, p: [[f64; 3]; 3], out: &mut [f64; 81]) {
    let [i11, i12, i22] = rest.metric_inv;
    let inv = [[i11, i12], [i12, i22]];
    let basis = [[[1.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]];
    // ā⁻¹ E_p, whose traces give g and whose products give T.
    let ie: [[[f64; 2]; 2]; 3] = basis.map(|e| mat2(inv, e));
    let g = ie.map(|m| m[0][0] + m[1][1]);
    let mut tm = [[0.0; 3]; 3];
    for pi in 0..3 {
        for qi in 0..3 {
            let m = mat2(ie[pi], ie[qi]);
            tm[pi][qi] = m[0][0] + m[1][1];
        }
    }
    let e1 = sub3(p[1], p[0]);
    let e2 = sub3(p[2], p[0]);
    let a = [dot3(e1, e1), dot3(e1, e2), dot3(e2, e2)];
    let tr_b = g[0] * a[0] + g[1] * a[1] + g[2] * a[2];
    let tr_e = 0.5 * (tr_b - 2.0);
    // ∂W/∂a and ∂²W/∂a².
    let mut wa = [0.0; 3];
    let mut waa = [[0.0; 3]; 3];
    for pi in 0..3 {
        let ta: f64 = (0..3).map(|qi| tm[pi][qi] * a[qi]).sum();
        wa[pi] = 0.5 * lambda * tr_e * g[pi] + 0.5 * mu * (ta - g[pi]);
        for qi in 0..3 {
            waa[pi][qi] = 0.25 * lambda * g[pi] * g[qi] + 0.5 * mu * tm[pi][qi];
        }
    }
    // Jacobian of a with respect to y = (e1, e2): rows a11 = [2e1, 0], a12 = [e2, e1], a22 = [0, 2e2].
    let mut ja = [[0.0; 6]; 3];
    for k in 0..3 {
        ja[0][k] = 2.0 * e1[k];
        ja[1][k] = e2[k];
        ja[1][3 + k] = e1[k];
        ja[2][3 + k] = 2.0 * e2[k];
    }
    let mut hy = [[0.0; 6]; 6];
    for r in 0..6 {
        for c in 0..6 {
            let mut s = 0.0;
            for pi in 0..3 {
                for qi in 0..3 {
                    s += ja[pi][r] * waa[pi][qi] * ja[qi][c];
                }
            }
            hy[r][c] = s;
        }
    }
    for k in 0..3 {
        hy[k][k] += 2.0 * wa[0];
        hy[k][3 + k] += wa[1];
        hy[3 + k][k] += wa[1];
        hy[3 + k][3 + k] += 2.0 * wa[2];
    }
    // y = D x with e1 = x1 − x0, e2 = x2 − x0: d[c][α] is the coefficient of corner c in edge α.
    let d = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
    for ci in 0..3 {
        for cj in 0..3 {
            for a in 0..3 {
                for b in 0..3 {
                    let mut s = 0.0;
                    for al in 0..2 {
                        for be in 0..2 {
                            s += d[ci][al] * d[cj][be] * hy[3 * al + a][3 * be + b];
                        }
                    }
                    out[(3 * ci + a) * 9 + 3 * cj + b] = w * s;
                }
            }
        }
    }
}

fn mat2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [a[0][0] * b[0][0] + a[0][1] * b[1][0], a[0][0] * b[0][1] + a[0][1] * b[1][1]],
        [a[1][0] * b[0][0] + a[1][1] * b[1][0], a[1][0] * b[0][1] + a[1][1] * b[1][1]],
    ]
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

// ---------------------------------------------------------------------------------------------------------------
// Bending
// ---------------------------------------------------------------------------------------------------------------

/// Scratch of the bending kernel, sized for the largest stencil.
struct VertexWork {
    /// Per ring face: the 9-variable jets of its contributions `(S, N, A)` to the vertex.
    faces: Vec<[Jet<9>; 7]>,
    /// Stencil-local corner indices of those faces.
    loc: Vec<[u32; 3]>,
    /// `J_u` (7 × k, row-major) and `(∂²E/∂u²) J_u`.
    jac: Vec<f64>,
    tmp: Vec<f64>,
    /// The element block, `k × k` row-major.
    block: Vec<f64>,
}

impl VertexWork {
    fn new(kmax: usize) -> Self {
        Self {
            faces: Vec::new(),
            loc: Vec::new(),
            jac: vec![0.0; 7 * kmax],
            tmp: vec![0.0; 7 * kmax],
            block: vec![0.0; kmax * kmax],
        }
    }
}

/// Exact Hessian of `E_v = k_b Ā_v (H_v − H̄_v)²` over the stencil (k = 3m dofs) into `work.block`; `false` when
/// the vertex contributes nothing (degenerate ring).
fn bending_block(
    xs: &[[f64; 3]],
    faces: &[[u32; 3]],
    ring: &[RingFace],
    k: usize,
    rest_curv: f64,
    rest_area: f64,
    kb: f64,
    work: &mut VertexWork,
) -> bool {
    work.faces.clear();
    work.loc.clear();
    let mut u = [0.0; 7];
    for rf in ring {
        let f = faces[rf.face as usize];
        let Some(c) = rf.loc.iter().position(|&l| l == 0) else { continue };
        let Some(phi) = face_corner_jets(f.map(|i| xs[i as usize]), c) else { continue };
        for (ui, p) in u.iter_mut().zip(&phi) {
            *ui += p.v;
        }
        work.faces.push(phi);
        work.loc.push(rf.loc);
    }
    let Some(e) = vertex_energy_jet(u, rest_curv, rest_area, kb) else { return false };
    let jac = &mut work.jac[..7 * k];
    jac.fill(0.0);
    for (phi, loc) in work.faces.iter().zip(&work.loc) {
        for (p, jet) in phi.iter().enumerate() {
            for c in 0..3 {
                for q in 0..3 {
                    jac[p * k + 3 * loc[c] as usize + q] += jet.g[3 * c + q];
                }
            }
        }
    }
    let tmp = &mut work.tmp[..7 * k];
    for p in 0..7 {
        for col in 0..k {
            tmp[p * k + col] = (0..7).map(|q| e.hess(p, q) * jac[q * k + col]).sum();
        }
    }
    let block = &mut work.block[..k * k];
    for r in 0..k {
        for col in 0..=r {
            let s: f64 = (0..7).map(|p| jac[p * k + r] * tmp[p * k + col]).sum();
            block[r * k + col] = s;
            block[col * k + r] = s;
        }
    }
    for (phi, loc) in work.faces.iter().zip(&work.loc) {
        let mut local = [[0.0; 9]; 9];
        for (p, jet) in phi.iter().enumerate() {
            let ep = e.g[p];
            for r in 0..9 {
                for c in 0..=r {
                    local[r][c] += ep * jet.h[r][c];
                }
            }
        }
        for r in 0..9 {
            for c in r + 1..9 {
                local[r][c] = local[c][r];
            }
        }
        for ci in 0..3 {
            for cj in 0..3 {
                let (r0, c0) = (3 * loc[ci] as usize, 3 * loc[cj] as usize);
                for a in 0..3 {
                    for b in 0..3 {
                        block[(r0 + a) * k + c0 + b] += local[3 * ci + a][3 * cj + b];
                    }
                }
            }
        }
    }
    true
}

/// `E_v` as a jet of `u = (S_v, N_v, A_v)`: `k_b Ā_v (S·N/(4 A |N|) − H̄_v)²`, or `None` where the energy skips
/// the vertex (`A ≤ 0` or `N = 0`).
fn vertex_energy_jet(u: [f64; 7], rest_curv: f64, rest_area: f64, kb: f64) -> Option<Jet<7>> {
    let nn2 = u[3] * u[3] + u[4] * u[4] + u[5] * u[5];
    if !(u[6] > 0.0) || !(nn2.sqrt() > 0.0) {
        return None;
    }
    let j: [Jet<7>; 7] = std::array::from_fn(|i| Jet::var(u[i], i));
    let s = [j[0], j[1], j[2]];
    let n = [j[3], j[4], j[5]];
    let nn = dot(n, n).sqrt();
    let h = dot(s, n) * (nn * j[6]).recip() * 0.25;
    let diff = h + Jet::cst(-rest_curv);
    Some(diff * diff * (kb * rest_area))
}

/// Contributions of one face with corners `p` to the sums of its corner `c` (`S_c` 3, `N_f` 3, `A_c` 1), as jets
/// of the face's 9 corner coordinates; `None` for a degenerate face. Same formulas and branches as the energy's
/// face kernel: `E_i = p_{i+1} − p_{i+2}`, `d_i = −E_{i+1}·E_{i+2}`, `N_f = E_1 × E_2`, `cot_i = d_i/|N_f|`,
/// `S_c = cot_{c+2} E_{c+2} − cot_{c+1} E_{c+1}`, and the mixed area
/// `(|E_{c+1}|² cot_{c+1} + |E_{c+2}|² cot_{c+2})/8` or a fraction (½ obtuse corner, ¼ others) of `|N_f|/2`.
fn face_corner_jets(p: [[f64; 3]; 3], c: usize) -> Option<[Jet<9>; 7]> {
    let pj: [[Jet<9>; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|k| Jet::var(p[i][k], 3 * i + k)));
    let e = [vsub(pj[1], pj[2]), vsub(pj[2], pj[0]), vsub(pj[0], pj[1])];
    let nf = cross(e[1], e[2]);
    let nlen2 = dot(nf, nf);
    if !(nlen2.v.sqrt() > 0.0) {
        return None;
    }
    let nlen = nlen2.sqrt();
    let inv = nlen.recip();
    let cot: [Jet<9>; 3] = std::array::from_fn(|i| Jet::cst(0.0) - dot(e[(i + 1) % 3], e[(i + 2) % 3]) * inv);
    let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
    let t1 = vscale(e[c1], cot[c1]);
    let t2 = vscale(e[c2], cot[c2]);
    let s = vsub(t2, t1);
    let area = if cot.iter().any(|ct| ct.v < 0.0) {
        nlen * (if cot[c].v < 0.0 { 0.25 } else { 0.125 })
    } else {
        (dot(e[c1], e[c1]) * cot[c1] + dot(e[c2], e[c2]) * cot[c2]) * 0.125
    };
    Some([s[0], s[1], s[2], nf[0], nf[1], nf[2], area])
}

// ---------------------------------------------------------------------------------------------------------------
// Second-order forward-mode numbers
// ---------------------------------------------------------------------------------------------------------------

/// A second-order jet in `K` variables: value, gradient and symmetric Hessian, of which only the lower triangle
/// `h[i][j]`, `j ≤ i`, is computed (read it through [`Jet::hess`]).
#[derive(Clone, Copy, Debug)]
struct Jet<const K: usize> {
    v: f64,
    g: [f64; K],
    h: [[f64; K]; K],
}

impl<const K: usize> Jet<K> {
    fn cst(v: f64) -> Self {
        Self { v, g: [0.0; K], h: [[0.0; K]; K] }
    }

    /// Hessian entry `(i, j)`, from the stored lower triangle.
    fn hess(&self, i: usize, j: usize) -> f64 {
        if j <= i { self.h[i][j] } else { self.h[j][i] }
    }

    fn var(v: f64, i: usize) -> Self {
        let mut j = Self::cst(v);
        j.g[i] = 1.0;
        j
    }

    /// `f(self)` from `f`, `f'` and `f''` at the value.
    fn chain(&self, f: f64, d1: f64, d2: f64) -> Self {
        let mut r = Self::cst(f);
        for i in 0..K {
            r.g[i] = d1 * self.g[i];
            for j in 0..=i {
                r.h[i][j] = d1 * self.h[i][j] + d2 * self.g[i] * self.g[j];
            }
        }
        r
    }

    fn sqrt(&self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s, -0.25 / (s * self.v))
    }

    fn recip(&self) -> Self {
        let r = 1.0 / self.v;
        self.chain(r, -r * r, 2.0 * r * r * r)
    }
}

impl<const K: usize> Add for Jet<K> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for i in 0..K {
            self.g[i] += o.g[i];
            for j in 0..=i {
                self.h[i][j] += o.h[i][j];
            }
        }
        self
    }
}

impl<const K: usize> Sub for Jet<K> {
    type Output = Self;
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for i in 0..K {
            self.g[i] -= o.g[i];
            for j in 0..=i {
                self.h[i][j] -= o.h[i][j];
            }
        }
        self
    }
}

impl<const K: usize> Mul for Jet<K> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut r = Self::cst(self.v * o.v);
        for i in 0..K {
            r.g[i] = self.v * o.g[i] + o.v * self.g[i];
            for j in 0..=i {
                r.h[i][j] = self.v * o.h[i][j] + o.v * self.h[i][j] + self.g[i] * o.g[j] + o.g[i] * self.g[j];
            }
        }
        r
    }
}

impl<const K: usize> Mul<f64> for Jet<K> {
    type Output = Self;
    fn mul(mut self, s: f64) -> Self {
        self.v *= s;
        for i in 0..K {
            self.g[i] *= s;
            for j in 0..=i {
                self.h[i][j] *= s;
            }
        }
        self
    }
}

fn vsub<const K: usize>(a: [Jet<K>; 3], b: [Jet<K>; 3]) -> [Jet<K>; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot<const K: usize>(a: [Jet<K>; 3], b: [Jet<K>; 3]) -> Jet<K> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross<const K: usize>(a: [Jet<K>; 3], b: [Jet<K>; 3]) -> [Jet<K>; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn vscale<const K: usize>(a: [Jet<K>; 3], s: Jet<K>) -> [Jet<K>; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

// ---------------------------------------------------------------------------------------------------------------
// Symmetric eigensolver and PSD projection
// ---------------------------------------------------------------------------------------------------------------

#[derive(Default)]
struct EigenWork {
    a: Vec<f64>,
    v: Vec<f64>,
}

/// Eigendecomposition of the symmetric `n × n` row-major matrix `a` by cyclic Jacobi rotations: on return the
/// diagonal of `a` holds the eigenvalues and column `i` of `vecs` (row-major `n × n`, overwritten) the unit
/// eigenvector of eigenvalue `a[i·n + i]`; the off-diagonal part of `a` is left at rounding level. Meant for the
/// small dense blocks of this module (cost `O(n³)` per sweep, typically 6–10 sweeps).
///
/// # Panics
/// If `a` or `vecs` is shorter than `n²`.
pub fn symmetric_eigen(a: &mut [f64], n: usize, vecs: &mut [f64]) {
    assert!(a.len() >= n * n && vecs.len() >= n * n, "symmetric_eigen: buffers shorter than n²");
    vecs[..n * n].fill(0.0);
    for i in 0..n {
        vecs[i * n + i] = 1.0;
    }
    let total: f64 = a[..n * n].iter().map(|x| x * x).sum();
    if !(total > 0.0) || !total.is_finite() {
        return;
    }
    for _sweep in 0..64 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q] * a[p * n + q];
            }
        }
        if off <= 1e-32 * total {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 || apq.abs() <= 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A ← A J, then A ← Jᵀ A, V ← V J, with J the rotation by (c, s) in the (p, q) plane.
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                a[p * n + q] = 0.0;
                a[q * n + p] = 0.0;
                for k in 0..n {
                    let (vkp, vkq) = (vecs[k * n + p], vecs[k * n + q]);
                    vecs[k * n + p] = c * vkp - s * vkq;
                    vecs[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
}

/// Projects the symmetric `k × k` block onto the PSD cone when it has an eigenvalue below `−PSD_TOL · max|λ|`
/// (module docs); returns how many such eigenvalues were clamped.
fn project_block(block: &mut [f64], k: usize, work: &mut EigenWork) -> usize {
    work.a.clear();
    work.a.extend_from_slice(&block[..k * k]);
    work.v.resize(k * k, 0.0);
    symmetric_eigen(&mut work.a, k, &mut work.v);
    let lam: Vec<f64> = (0..k).map(|i| work.a[i * k + i]).collect();
    let scale = lam.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let clamped = lam.iter().filter(|&&l| l < -PSD_TOL * scale).count();
    if clamped == 0 {
        return 0;
    }
    let v = &work.v;
    for r in 0..k {
        for c in 0..=r {
            let s: f64 = (0..k).filter(|&i| lam[i] > 0.0).map(|i| lam[i] * v[r * k + i] * v[c * k + i]).sum();
            block[r * k + c] = s;
            block[c * k + r] = s;
        }
    }
    clamped
}
