//! Analytic Hessians of the elastic energy of §3.2, for a second-order (Newton) solve.
//!
//! `∇²E = ∇²E_membrane + ∇²E_bending`, with the per-vertex rigidity of [`EnergyModel::rigidity`] applied as in the
//! energy (face weight `k_t Ā_t` with `k_t` including the corners' mean rigidity, vertex stiffness `k_b r_v`); the
//! pressure term `−Σ_v (x_v − x̃_v)·F_N^v` is linear in `x` within a solver sub-step (its load is frozen, see
//! [`pressure`](super::pressure)), so its Hessian is zero and it does not appear, except with a saturating travel,
//! whose convex per-vertex blocks [`assemble_mode`] adds to the diagonal.
//!
//! * **Membrane** (one dense 9×9 block per face, exact). With the current metric `a = [a11, a12, a22] =
//!   [e1·e1, e1·e2, e2·e2]`, `e1 = x1 − x0`, `e2 = x2 − x0`, `B = ā⁻¹a`, `tr ε = ½(tr B − 2)`,
//!   `tr ε² = ¼(tr B² − 2 tr B + 2)`, `W = λ/2 (tr ε)² + μ tr ε²`. In the basis `E_11, E_12 = E_21, E_22` of
//!   symmetric 2×2 matrices, `tr B = gᵀa` with `g_p = tr(ā⁻¹E_p) = [ā⁻¹11, 2ā⁻¹12, ā⁻¹22]` and `tr B² = aᵀTa` with
//!   `T_pq = tr(ā⁻¹E_p ā⁻¹E_q)`, so `∂W/∂a = (λ tr ε/2) g + (μ/2)(Ta − g)` and `∂²W/∂a² = (λ/4) g gᵀ + (μ/2) T`.
//!   Then `∂²E_t/∂x² = k_t Ā_t [J_aᵀ (∂²W/∂a²) J_a + Σ_p (∂W/∂a_p) ∂²a_p/∂x²]`, where
//!   `∂²a11/∂e1² = 2I`, `∂²a12/∂e1∂e2 = I`, `∂²a22/∂e2² = 2I`.
//! * **Bending** (exact). `E_v = k_b Ā_v (H_v − H̄_v)²` is a function of the seven numbers `u = (S_v, N_v, A_v)`,
//!   each a sum over the ring faces of a per-face function `φ_{f,v}` of that face's three corners (cotangent
//!   terms, face normal, mixed Voronoi area). Both are differentiated to second order in forward mode with a small
//!   "jet" number (value, gradient, dense Hessian): `E(u)` with 7 variables, and, **once per face for its three
//!   corners**, the `φ_{f,c}` with 9. The chain rule gives
//!   `∇²E_v = J_vᵀ (∂²E_v/∂u²) J_v + Σ_{f∋v} Σ_p (∂E_v/∂u_p) ∇²φ_{f,v,p}`, `J_v = Σ_f ∇φ_{f,v}`. The first term
//!   is one dense `3m × 3m` block per interior vertex `v` (`m` = 1 + valence); in [`HessianMode::Exact`] the
//!   second is summed over the corners of each face into one 9×9 block per face, `∇²ψ_f`,
//!   `ψ_f = Σ_{c} (∂E_{v_c}/∂u)·φ_{f,c}` (the coefficients come from a first pass over faces for the `u_v`).
//!   The mixed area's branch (obtuse or not) is taken from the current values, as the energy does; the Hessian is
//!   that of the branch. Boundary vertices, and vertices with a degenerate ring (`A_v ≤ 0` or `N_v = 0`),
//!   contribute nothing; degenerate faces are skipped, as in the energy.
//!
//! Modes ([`HessianMode`], [`assemble_mode`]):
//!
//! * **Exact**: the above, indefinite in general.
//! * **Projected** (exact per-element PSD projection): every element block — the membrane 9×9 face block and the
//!   full bending vertex block `J_vᵀ E_uu J_v + Σ_f Σ_p e_p ∇²φ_{f,v,p}` — is eigendecomposed (Householder tridiagonalisation
//!   and implicit QL, cyclic Jacobi [`symmetric_eigen`] as a fallback) and, if it has an eigenvalue below `−PSD_TOL · max|λ|`, rebuilt as `V max(Λ, 0) Vᵀ`; a
//!   block with no such eigenvalue is left untouched, so the projected Hessian equals the exact one when every
//!   element block is already PSD. The sum is PSD (up to the eigensolver's rounding). Membrane shortcuts: in edge
//!   coordinates `y = (e1, e2)` the block is `w D (J_aᵀ W_aa J_a + S ⊗ I₃) Dᵀ` with `W_aa = (λ/4) g gᵀ + (μ/2) T`
//!   PSD (`aᵀTa = |ā^{-½} a ā^{-½}|²`), the stress matrix `S = [[2P11, P12], [P12, 2P22]]`, `P = ∂W/∂a`, and
//!   `D` (corners × edges) of full column rank, so the block is PSD whenever `S` is (no eigensolve then); else
//!   `D = Q R` (`Q` 3×2 orthonormal) reduces the eigenproblem to the 6×6 `(R ⊗ I₃)(…)(R ⊗ I₃)ᵀ` (the other three
//!   eigenvalues are the translations' zeros), whose projection mapped back by `Q ⊗ I₃` is the 9×9 projection.
//! * **GaussNewton** (PSD approximation, no eigensolver): membrane blocks `w D (J_aᵀ W_aa J_a + S₊ ⊗ I₃) Dᵀ`,
//!   `S₊` = `S` with its negative eigenvalues clamped to 0 (closed form `λ₊/(λ₊ − λ₋) (S − λ₋ I)`) — this drops
//!   only the negative part of the stress term, and is exact in tension; bending blocks the Gauss–Newton part
//!   `2 k_b Ā_v ∇H_v ∇H_vᵀ` (rank one, from first-order jets), dropping the curvature term
//!   `2 k_b Ā_v (H_v − H̄_v) ∇²H_v` — exact where `H_v = H̄_v`. Not an eigen-projection of the exact Hessian: it
//!   also drops the curvature term's positive part.
//!
//! Sparse storage: [`HessianPattern`] is built once per topology and holds the lower-triangular CSC layout of
//! `∇²E` (diagonal always present) and, for every element, the table that scatters its block into the CSC values;
//! [`assemble`] fills the values for one pose. [`dense_hessian`] is a dense reference for tests on small meshes.

use std::ops::{Add, Mul, Sub};

use burgeon_solver::SparsePattern;
use rayon::prelude::*;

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
/// of vertex `i`, as in the pose. The layout is a [`SparsePattern`] ([`sparse`](Self::sparse)), ready for the
/// Newton solver. Rebuild it whenever the connectivity (or the boundary flags) change.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HessianPattern {
    faces: Vec<[u32; 3]>,
    /// The lower-triangular CSC layout, `3N × 3N`.
    sparse: SparsePattern,
    /// Slots of face `f` are `face_slots[face_slot_ptr[f]..face_slot_ptr[f + 1]]`.
    face_slot_ptr: Vec<usize>,
    face_slots: Vec<Slot>,
    vertices: Vec<VertexElement>,
    stencil: Vec<u32>,
    ring: Vec<RingFace>,
    vertex_slots: Vec<Slot>,
    /// Per face and corner `c`: the index into `ring` of the face in the ring of its corner `c`'s bending element,
    /// or [`NO_RING`] when that corner has no element (boundary vertex).
    corner_ring: Vec<[u32; 3]>,
    /// Per `ring` entry: the index of its bending element in `vertices`.
    ring_elem: Vec<u32>,
    /// One-ring pattern only: the lumped pairs of bending element `i` are
    /// `lumped[vertex_lumped[i]..vertex_lumped[i + 1]]` (empty in the full pattern).
    lumped: Vec<Lumped>,
    vertex_lumped: Vec<usize>,
}

/// A pair `(li, lj)` of a bending stencil outside the one-ring pattern, lumped onto the differences to the
/// stencil's centre `c` (local index 0, adjacent to both): the positions of the diagonal blocks of `i = v_li`,
/// `j = v_lj` and `c` (`di[b]`: the entry `(3i + b, 3i + b)`, the block's column `b` following it), and of the
/// blocks coupling `i` and `j` to `c` ([`OffBlock`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Lumped {
    li: u32,
    lj: u32,
    di: [usize; 3],
    dj: [usize; 3],
    dc: [usize; 3],
    ic: OffBlock,
    jc: OffBlock,
}

/// Where the 3×3 block `(p, q)` (`p ≠ q`) lies in the lower-triangular storage: entry `(3p + a, 3q + b)` at
/// `pos[b] + a` when `p > q`, else (`transposed`, the block `(q, p)` stored) at `pos[a] + b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct OffBlock {
    pos: [usize; 3],
    transposed: bool,
}

impl OffBlock {
    /// Adds `m` to the block `(p, q)` (and so `mᵀ` to `(q, p)`).
    #[inline]
    fn add(&self, values: &mut [f64], m: &[[f64; 3]; 3]) {
        for (a, row) in m.iter().enumerate() {
            for (b, &v) in row.iter().enumerate() {
                let at = if self.transposed { self.pos[a] + b } else { self.pos[b] + a };
                values[at] += v;
            }
        }
    }
}

/// Adds the symmetric part of `m` to the diagonal block whose column `b` starts at `d[b]`.
#[inline]
fn add_diagonal(values: &mut [f64], d: &[usize; 3], m: &[[f64; 3]; 3]) {
    for b in 0..3 {
        for a in b..3 {
            values[d[b] + a - b] += 0.5 * (m[a][b] + m[b][a]);
        }
    }
}

/// Marks a face corner without a bending element in [`HessianPattern::corner_ring`].
const NO_RING: u32 = u32::MAX;

impl HessianPattern {
    /// Builds the pattern of `topology`: the union of the membrane face stencils and of the bending vertex
    /// stencils (every non-boundary vertex with at least one face), whatever the stiffnesses.
    pub fn new(topology: &Topology) -> Self {
        Self::build(topology, false)
    }

    /// The *one-ring* pattern of `topology`, for preconditioning: the membrane face stencils only (vertex pairs
    /// that share an edge), so the sparse Cholesky factor has far less fill than that of [`new`](Self::new)'s
    /// two-ring pattern. The bending blocks' couplings between two vertices `i`, `j` of a stencil that share no
    /// edge are *lumped* by [`assemble_mode`] onto the differences `δ_i = u_i − u_c`, `δ_j = u_j − u_c` to the
    /// stencil's centre `c`, which shares an edge with both: with `B` the element's block `(i, j)`, what is added
    /// is `Tᵀ [[P, −B], [−Bᵀ, Q]] T` (`T` taking `u` to `(δ_i, δ_j)`), which cancels `B` and lands on the blocks
    /// `(i, i)`, `(j, j)`, `(c, c)`, `(i, c)` and `(j, c)`, all in the pattern. `P, Q` are `(B Bᵀ)^½` and
    /// `(Bᵀ B)^½` (closed form for the rank-one Gauss–Newton blocks), or `‖B‖_F I` to both in the other modes, so
    /// that `[[P, −B], [−Bᵀ, Q]]` is PSD (`[[(BBᵀ)^½, −B], [−Bᵀ, (BᵀB)^½]] = [U; −V] Σ [U; −V]ᵀ` with
    /// `B = U Σ Vᵀ`; `‖B‖₂ ≤ ‖B‖_F`): the assembled matrix is the element-wise one plus a PSD matrix, PSD in the
    /// PSD modes and bounding them from above. On differences the lumping adds nothing along a translation, as
    /// the elements do not, so smooth displacements are not stiffened as they were by a lumping onto the diagonal
    /// blocks (`P` to `(i, i)`, `Q` to `(j, j)`, which grows relative to the elastic stiffness as the mesh is
    /// refined): on the benchmark sphere without remeshing, 178 `plbfgs` iterations over 20 steps at 10k vertices
    /// against 197, 123 over 6 steps at 40k against 151, and on `examples/bench/hotspot-10k.toml` 281 against
    /// 429 (with the quadratic start of the simulation in both). The price: a free surface's matrix is singular
    /// along translations (see `sim::PLBFGS_FREE_REGULARIZATION_FLOOR`).
    pub fn one_ring(topology: &Topology) -> Self {
        Self::build(topology, true)
    }

    fn build(topology: &Topology, one_ring: bool) -> Self {
        let n = topology.vertex_count;
        let faces = &topology.faces;
        // The faces around each vertex, in face order (CSR: vertex `v`'s are `vf[vf_ptr[v]..vf_ptr[v + 1]]`).
        let mut vf_ptr = vec![0usize; n + 1];
        for f in faces {
            for &c in f {
                vf_ptr[c as usize + 1] += 1;
            }
        }
        for v in 0..n {
            vf_ptr[v + 1] += vf_ptr[v];
        }
        let mut vf = vec![0u32; vf_ptr[n]];
        let mut next = vf_ptr.clone();
        for (fi, f) in faces.iter().enumerate() {
            for &c in f {
                vf[next[c as usize]] = fi as u32;
                next[c as usize] += 1;
            }
        }
        let vertex_faces = |v: usize| &vf[vf_ptr[v]..vf_ptr[v + 1]];
        // Bending stencils and their ring faces.
        let mut vertices = Vec::with_capacity(n);
        let mut stencil: Vec<u32> = Vec::with_capacity(8 * n);
        let mut ring = Vec::with_capacity(vf.len());
        let mut corner_ring = vec![[NO_RING; 3]; faces.len()];
        let mut ring_elem = Vec::with_capacity(vf.len());
        let mut nb: Vec<u32> = Vec::new();
        for v in 0..n {
            if topology.boundary.get(v).copied().unwrap_or(true) || vertex_faces(v).is_empty() {
                continue;
            }
            let start = stencil.len();
            nb.clear();
            nb.extend(vertex_faces(v).iter().flat_map(|&f| faces[f as usize]).filter(|&w| w as usize != v));
            nb.sort_unstable();
            nb.dedup();
            stencil.push(v as u32);
            stencil.extend(&nb);
            let local =
                |w: u32| -> u32 { if w as usize == v { 0 } else { 1 + nb.binary_search(&w).map_or(0, |i| i) as u32 } };
            let ring_start = ring.len();
            for &f in vertex_faces(v) {
                let fv = faces[f as usize];
                if let Some(c) = fv.iter().position(|&w| w as usize == v) {
                    corner_ring[f as usize][c] = ring.len() as u32;
                }
                ring_elem.push(vertices.len() as u32);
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
        if !one_ring {
            for e in &vertices {
                add_stencil(&stencil[e.stencil.clone()]);
            }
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
        // Where column `3J + b` holds the rows `3I..3I + 3` of `cols[J][t]`, `I > J`.
        let off_pos = |j: usize, b: usize, t: usize| col_ptr[3 * j + b] + (3 - b) + 3 * (t - 1);
        let mut lumped = Vec::new();
        let slots_of = |st: &[u32], out: &mut Vec<Slot>, lumped: &mut Vec<Lumped>| {
            for (li, &vi) in st.iter().enumerate() {
                for (lj, &vj) in st.iter().enumerate() {
                    if vi < vj || (vi == vj && li != lj) {
                        continue;
                    }
                    let (i, j) = (vi as usize, vj as usize);
                    let Ok(t) = cols[j].binary_search(&vi) else {
                        // Only in the one-ring pattern: a pair outside it, lumped onto the differences to the
                        // stencil's centre, which shares an edge with both.
                        let diag = |v: usize| [0, 1, 2].map(|a| col_ptr[3 * v + a]);
                        let c = st[0] as usize;
                        let off = |p: usize| {
                            let (hi, lo) = (p.max(c), p.min(c));
                            let Ok(t) = cols[lo].binary_search(&(hi as u32)) else {
                                unreachable!("a bending stencil's centre shares an edge with its every vertex")
                            };
                            OffBlock { pos: [0, 1, 2].map(|b| off_pos(lo, b, t)), transposed: p < c }
                        };
                        lumped.push(Lumped {
                            li: li as u32,
                            lj: lj as u32,
                            di: diag(i),
                            dj: diag(j),
                            dc: diag(c),
                            ic: off(i),
                            jc: off(j),
                        });
                        continue;
                    };
                    let pos = [0, 1, 2].map(|b| if i == j { col_ptr[3 * j + b] } else { off_pos(j, b, t) });
                    out.push(Slot { li: li as u32, lj: lj as u32, pos });
                }
            }
        };
        let mut face_slot_ptr = Vec::with_capacity(faces.len() + 1);
        face_slot_ptr.push(0);
        let mut face_slots = Vec::with_capacity(6 * faces.len());
        for f in faces {
            slots_of(f, &mut face_slots, &mut lumped);
            face_slot_ptr.push(face_slots.len());
        }
        let mut vertex_slots = Vec::new();
        let mut vertex_lumped = Vec::with_capacity(vertices.len() + 1);
        vertex_lumped.push(0);
        for e in &mut vertices {
            let start = vertex_slots.len();
            slots_of(&stencil[e.stencil.clone()], &mut vertex_slots, &mut lumped);
            e.slots = start..vertex_slots.len();
            vertex_lumped.push(lumped.len());
        }
        let Ok(sparse) = SparsePattern::from_csc(dim, col_ptr, row_idx) else {
            unreachable!("the scalar CSC layout is built sorted, lower-triangular and diagonal-first");
        };
        Self {
            faces: faces.clone(),
            sparse,
            face_slot_ptr,
            face_slots,
            vertices,
            stencil,
            ring,
            vertex_slots,
            corner_ring,
            ring_elem,
            lumped,
            vertex_lumped,
        }
    }

    /// Matrix size, `3N`.
    pub fn dim(&self) -> usize {
        self.sparse.dim()
    }

    /// Number of stored (lower-triangular) entries, the length of the values array.
    pub fn nnz(&self) -> usize {
        self.sparse.nnz()
    }

    /// CSC column pointers (`dim + 1` entries).
    pub fn col_ptr(&self) -> &[usize] {
        self.sparse.col_ptr()
    }

    /// CSC row indices, sorted within each column, diagonal first.
    pub fn row_idx(&self) -> &[usize] {
        self.sparse.row_idx()
    }

    /// The CSC layout as the solver's [`SparsePattern`], in the same values order (pass it to
    /// [`minimize_newton`](burgeon_solver::minimize_newton) with the values of [`assemble`]).
    pub fn sparse(&self) -> &SparsePattern {
        &self.sparse
    }

    /// The stored `(row, col)` pairs (`row ≥ col`) in values order.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let (col_ptr, row_idx) = (self.col_ptr(), self.row_idx());
        (0..self.dim()).flat_map(move |c| row_idx[col_ptr[c]..col_ptr[c + 1]].iter().map(move |&r| (r, c)))
    }

    /// Largest bending stencil, in vertices.
    fn max_stencil(&self) -> usize {
        self.vertices.iter().map(|e| e.stencil.len()).max().unwrap_or(0).max(3)
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Assembly
// ---------------------------------------------------------------------------------------------------------------

/// Which Hessian [`assemble_mode`] builds (module docs for the formulas).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum HessianMode {
    /// The exact Hessian `∇²(E_membrane + E_bending)`, indefinite in general.
    #[default]
    Exact,
    /// The exact Hessian with every element block (9×9 membrane face, `3m × 3m` bending vertex) projected onto the
    /// PSD cone by its eigendecomposition; a block that is already PSD is left untouched.
    Projected,
    /// A cheap PSD approximation: membrane blocks with the stress term `S ⊗ I₃` replaced by `S₊ ⊗ I₃` (negative
    /// eigenvalues of the 2×2 stress matrix clamped), bending blocks reduced to their Gauss–Newton part
    /// `2 k_b Ā_v ∇H_v ∇H_vᵀ`. Equal to [`Exact`](Self::Exact) where the membrane is in tension and `H_v = H̄_v`.
    GaussNewton,
}

/// Fills `values` (the CSC values of `pattern`, length [`HessianPattern::nnz`]) with the lower triangle of
/// `∇²(E_membrane + E_bending)` at pose `x` (the linear pressure term's Hessian is zero); with `project_psd` each element
/// block is first projected onto the positive semi-definite cone (module docs). Returns the number of negative
/// eigenvalues clamped (0 without projection). Same as [`assemble_mode`] with [`HessianMode::Projected`] or
/// [`HessianMode::Exact`].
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
    let mode = if project_psd { HessianMode::Projected } else { HessianMode::Exact };
    assemble_mode(model, x, mode, pattern, values)
}

/// Fills `values` (the CSC values of `pattern`, length [`HessianPattern::nnz`]) with the lower triangle of the
/// Hessian of `E_membrane + E_bending` at pose `x` in the given `mode` (module docs). Returns the number of
/// negative eigenvalues clamped: of the element blocks with [`HessianMode::Projected`], of the membrane stress
/// terms (three per clamped eigenvalue of a face's 2×2 stress matrix) with [`HessianMode::GaussNewton`], 0 with
/// [`HessianMode::Exact`].
///
/// # Panics
/// As [`assemble`].
pub fn assemble_mode(
    model: &EnergyModel,
    x: &[f64],
    mode: HessianMode,
    pattern: &HessianPattern,
    values: &mut [f64],
) -> usize {
    assemble_with(model, x, mode, pattern, values, None)
}

/// [`assemble_mode`] with the self-contact pairs taken from the candidate list `cache` that the energy
/// evaluations share ([`crate::contact::diagonal_blocks_cached`]) instead of a broad phase of its own; the
/// contact part's time goes to `cache.times`. The solvers call this.
///
/// # Panics
/// As [`assemble`].
pub fn assemble_mode_cached(
    model: &EnergyModel,
    x: &[f64],
    mode: HessianMode,
    pattern: &HessianPattern,
    values: &mut [f64],
    cache: &mut crate::contact::Cache,
) -> usize {
    assemble_with(model, x, mode, pattern, values, Some(cache))
}

fn assemble_with(
    model: &EnergyModel,
    x: &[f64],
    mode: HessianMode,
    pattern: &HessianPattern,
    values: &mut [f64],
    cache: Option<&mut crate::contact::Cache>,
) -> usize {
    assert_eq!(values.len(), pattern.nnz(), "hessian::assemble: values length differs from the pattern's nnz");
    values.fill(0.0);
    let clamped = assemble_elements(model, x, mode, pattern, values);
    if let Some(c) = model.contact.as_ref().filter(|c| c.is_active()) {
        let t = &model.topology;
        let blocks = match cache {
            Some(cache) => crate::contact::diagonal_blocks_cached(c, &t.faces, &t.edges, x, cache),
            None => crate::contact::diagonal_blocks(c, &t.faces, &t.edges, x),
        };
        for (v, b) in blocks.iter().enumerate() {
            add_diagonal_block(pattern, values, v, b);
        }
    }
    if let Some(p) = model.pressure.as_ref().filter(|p| p.travel.is_some()) {
        for v in 0..model.topology.vertex_count {
            add_diagonal_block(pattern, values, v, &p.vertex_hessian(x, v));
        }
    }
    if !model.held.is_empty() {
        apply_held(&model.held, pattern, values);
    }
    clamped
}

/// Adds the symmetric 3×3 block `b` (packed `[xx, xy, xz, yy, yz, zz]`) to vertex `v`'s diagonal block of the lower-triangle CSC values.
fn add_diagonal_block(pattern: &HessianPattern, values: &mut [f64], v: usize, b: &[f64; 6]) {
    if b.iter().all(|e| *e == 0.0) {
        return;
    }
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    for cb in 0..3 {
        for ra in cb..3 {
            let (r, col) = (3 * v + ra, 3 * v + cb);
            let rows = &row_idx[col_ptr[col]..col_ptr[col + 1]];
            if let Ok(i) = rows.binary_search(&r) {
                values[col_ptr[col] + i] += super::attach::c_entry(b, ra, cb);
            }
        }
    }
}

/// Attachments in the Hessian ([`super::attach`]): soft springs add `k C` to their vertex's diagonal block; hard
/// holds replace every block `B_uv` touching a held vertex by `P_u B_uv P_v` (`P = I − C`, `I` for a free
/// vertex) and add `s C` to the held vertex's diagonal block, `s` its mean diagonal, so the matrix stays PSD and
/// well scaled and Newton steps have no held components. A vertex's first hard hold is the one used.
fn apply_held(held: &[super::attach::Held], pattern: &HessianPattern, values: &mut [f64]) {
    use super::attach::c_entry;
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    let find = |r: usize, c: usize| -> Option<usize> {
        let rows = &row_idx[col_ptr[c]..col_ptr[c + 1]];
        rows.binary_search(&r).ok().map(|i| col_ptr[c] + i)
    };
    for h in held {
        let Some(k) = h.stiffness else { continue };
        let v = 3 * h.vertex as usize;
        for b in 0..3 {
            for a in b..3 {
                if let Some(i) = find(v + a, v + b) {
                    values[i] += k * c_entry(&h.c, a, b);
                }
            }
        }
    }
    let n = pattern.dim() / 3;
    let mut hard: Vec<Option<[f64; 6]>> = vec![None; n];
    for h in held.iter().filter(|h| h.stiffness.is_none()) {
        let slot = &mut hard[h.vertex as usize];
        if slot.is_none() {
            *slot = Some(h.c);
        }
    }
    if hard.iter().all(Option::is_none) {
        return;
    }
    let p_of = |v: usize| -> [[f64; 3]; 3] {
        let mut p = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                let c = hard[v].map_or(0.0, |c| c_entry(&c, a, b));
                p[a][b] = if a == b { 1.0 } else { 0.0 } - c;
            }
        }
        p
    };
    // Blocks (u, v), u ≥ v, that touch a held vertex: gather the stored entries, transform, scatter back.
    let mut blocks: std::collections::BTreeMap<(usize, usize), [[Option<usize>; 3]; 3]> = Default::default();
    for c in 0..pattern.dim() {
        let cv = c / 3;
        for (off, &r) in row_idx[col_ptr[c]..col_ptr[c + 1]].iter().enumerate() {
            let ru = r / 3;
            if hard[ru].is_some() || hard[cv].is_some() {
                blocks.entry((ru, cv)).or_insert([[None; 3]; 3])[r % 3][c % 3] = Some(col_ptr[c] + off);
            }
        }
    }
    for ((u, v), pos) in blocks {
        let mut b = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                b[i][j] = match (pos[i][j], pos[j][i]) {
                    (Some(p), _) => values[p],
                    (None, Some(p)) if u == v => values[p],
                    _ => 0.0,
                };
            }
        }
        let (pu, pv) = (p_of(u), p_of(v));
        let mut out = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let mut sum = 0.0;
                for a in 0..3 {
                    for c in 0..3 {
                        sum += pu[i][a] * b[a][c] * pv[c][j];
                    }
                }
                out[i][j] = sum;
            }
        }
        if u == v
            && let Some(c) = hard[u]
        {
            let s = ((b[0][0] + b[1][1] + b[2][2]) / 3.0).max(f64::MIN_POSITIVE);
            for i in 0..3 {
                for j in 0..3 {
                    out[i][j] += s * c_entry(&c, i, j);
                }
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                if let Some(p) = pos[i][j] {
                    values[p] = out[i][j];
                }
            }
        }
    }
}

fn assemble_elements(
    model: &EnergyModel,
    x: &[f64],
    mode: HessianMode,
    pattern: &HessianPattern,
    values: &mut [f64],
) -> usize {
    for_each_block(model, x, mode, pattern, |slots, lumped, k, block| {
        for s in slots {
            let (li, lj) = (3 * s.li as usize, 3 * s.lj as usize);
            if s.li == s.lj {
                for b in 0..3 {
                    for a in b..3 {
                        values[s.pos[b] + a - b] += block[(li + a) * k + lj + b];
                    }
                }
            } else {
                for b in 0..3 {
                    for a in 0..3 {
                        values[s.pos[b] + a] += block[(li + a) * k + lj + b];
                    }
                }
            }
        }
        for l in lumped {
            let (li, lj) = (3 * l.li as usize, 3 * l.lj as usize);
            let at = |r: usize, c: usize| -> [[f64; 3]; 3] {
                std::array::from_fn(|a| std::array::from_fn(|b| block[(r + a) * k + c + b]))
            };
            let b = at(li, lj);
            // The PSD complement `[[P, −B], [−Bᵀ, Q]]` of the dropped block `B`, on `(δ_i, δ_j)`.
            let (p, q) = if mode == HessianMode::GaussNewton {
                // Rank-one element block s w wᵀ: B = s w_i w_jᵀ, and with D_ii = s w_i w_iᵀ the complement is
                // (B Bᵀ)^½ = (|w_j|/|w_i|) D_ii, (Bᵀ B)^½ = (|w_i|/|w_j|) D_jj, |w_j|/|w_i| = √(tr D_jj / tr D_ii).
                let (dii, djj) = (at(li, li), at(lj, lj));
                let (ti, tj) = ((0..3).map(|a| dii[a][a]).sum::<f64>(), (0..3).map(|a| djj[a][a]).sum::<f64>());
                if !(ti > 0.0 && tj > 0.0) {
                    continue;
                }
                let ci = (tj / ti).sqrt();
                (dii.map(|r| r.map(|v| ci * v)), djj.map(|r| r.map(|v| v / ci)))
            } else {
                let f = b.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
                let fi: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|c| if a == c { f } else { 0.0 }));
                (fi, fi)
            };
            // With δ_i = u_i − u_c, δ_j = u_j − u_c: the (i, j) block gets −B (cancelling the element's B, which
            // has no slot), (i, c) gets B − P, (j, c) Bᵀ − Q, (c, c) P + Q − B − Bᵀ, (i, i) P and (j, j) Q.
            let sub = |m: &[[f64; 3]; 3], n: &[[f64; 3]; 3]| -> [[f64; 3]; 3] {
                std::array::from_fn(|a| std::array::from_fn(|c| m[a][c] - n[a][c]))
            };
            let bt: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|c| b[c][a]));
            add_diagonal(values, &l.di, &p);
            add_diagonal(values, &l.dj, &q);
            l.ic.add(values, &sub(&b, &p));
            l.jc.add(values, &sub(&bt, &q));
            let cc: [[f64; 3]; 3] = std::array::from_fn(|a| std::array::from_fn(|c| p[a][c] + q[a][c] - 2.0 * b[a][c]));
            add_diagonal(values, &l.dc, &cc);
        }
    })
}

/// Dense `3N × 3N` Hessian (row-major, both triangles) of `E_membrane + E_bending` at pose `x`, element blocks
/// projected when `project_psd`; a reference for tests on small meshes.
///
/// # Panics
/// If `x` has the wrong length or the model's rest data is out of date with its topology.
pub fn dense_hessian(model: &EnergyModel, x: &[f64], project_psd: bool) -> Vec<f64> {
    dense_hessian_mode(model, x, if project_psd { HessianMode::Projected } else { HessianMode::Exact })
}

/// [`dense_hessian`] in the given `mode`.
///
/// # Panics
/// As [`dense_hessian`].
pub fn dense_hessian_mode(model: &EnergyModel, x: &[f64], mode: HessianMode) -> Vec<f64> {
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
    for_each_element(model, x, mode, &pattern, |e, k, block| match e {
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
    mode: HessianMode,
    pattern: &HessianPattern,
    mut sink: impl FnMut(&[Slot], &[Lumped], usize, &[f64]),
) -> usize {
    for_each_element(model, x, mode, pattern, |e, k, block| match e {
        Element::Face(f) => {
            sink(&pattern.face_slots[pattern.face_slot_ptr[f]..pattern.face_slot_ptr[f + 1]], &[], k, block)
        }
        Element::Vertex(i) => sink(
            &pattern.vertex_slots[pattern.vertices[i].slots.clone()],
            &pattern.lumped[pattern.vertex_lumped[i]..pattern.vertex_lumped[i + 1]],
            k,
            block,
        ),
    })
}

/// Per bending element: whether it contributes, and the first and second derivatives of `E_v` with respect to
/// `u = (S_v, N_v, A_v)` (exact and projected modes), or `∇_u H_v` and `2 k_b Ā_v` (Gauss–Newton mode, in `g`
/// and `h[0][0]`).
#[derive(Clone, Copy)]
struct VertexCoef {
    ok: bool,
    g: [f64; 7],
    h: [[f64; 7]; 7],
}

/// Index of `(r, c)`, `c ≤ r`, in a packed lower triangle.
#[inline(always)]
fn tri(r: usize, c: usize) -> usize {
    r * (r + 1) / 2 + c
}

fn for_each_element(
    model: &EnergyModel,
    x: &[f64],
    mode: HessianMode,
    pattern: &HessianPattern,
    mut sink: impl FnMut(Element, usize, &[f64]),
) -> usize {
    let t = &model.topology;
    let nf = t.faces.len();
    assert!(
        pattern.dim() == model.dim() && pattern.faces.len() == nf,
        "hessian: pattern built for another topology (rebuild it after remeshing)"
    );
    assert_eq!(x.len(), model.dim(), "hessian: pose length differs from 3 × vertex count");
    let (xs, _) = x.as_chunks::<3>();
    let (lambda, mu, kb) = (model.stiffness.lambda, model.stiffness.mu, model.stiffness.k_bend);
    let membrane = lambda != 0.0 || mu != 0.0;
    let bend = kb != 0.0;
    let gn = mode == HessianMode::GaussNewton;
    let par = model.parallel();
    let mut clamped = 0;
    if membrane {
        assert!(
            model.rest_faces.len() >= nf && model.face_stiffness.len() >= nf,
            "hessian: rest data out of date with the topology (call update_rest)"
        );
    }
    let rigidity = model.check_rigidity();
    let corners = |f: &[u32; 3]| f.map(|c| xs[c as usize]);
    // Bending, first pass: the sums u_v of every element, then the vertex coefficients.
    let ne = pattern.vertices.len();
    let mut coef = Vec::new();
    if bend {
        let n = t.vertex_count;
        assert!(
            model.rest_curv.len() >= n && model.rest_vertex_area.len() >= n,
            "hessian: rest data out of date with the topology (call update_rest)"
        );
        // Each face's values φ_{f,c} (in parallel batches), then every element sums its ring faces' in ring
        // order, which is increasing face order: the additions of a serial scatter over the faces, in its order.
        let nf = t.faces.len();
        let mut phis: Vec<Option<[[f64; 7]; 3]>> = vec![None; nf];
        run_batch(
            par,
            &mut phis,
            || (),
            |_, fi, out| {
                let cr = &pattern.corner_ring[fi];
                if cr.iter().all(|&r| r == NO_RING) {
                    return;
                }
                *out = face_phi::<0, 0>(corners(&t.faces[fi]))
                    .map(|phi| std::array::from_fn(|c| std::array::from_fn(|p| phi.get(c, p).v)));
            },
        );
        let mut u = vec![[0.0; 7]; ne];
        run_batch(
            par,
            &mut u,
            || (),
            |_, ei, ue| {
                let e = &pattern.vertices[ei];
                for ri in e.ring.clone() {
                    let face = pattern.ring[ri].face as usize;
                    let Some(phi) = &phis[face] else { continue };
                    let Some(c) = t.faces[face].iter().position(|&w| w == e.v) else { continue };
                    for (p, up) in ue.iter_mut().enumerate() {
                        *up += phi[c][p];
                    }
                }
            },
        );
        coef = vec![VertexCoef { ok: false, g: [0.0; 7], h: [[0.0; 7]; 7] }; ne];
        run_batch(
            par,
            &mut coef,
            || (),
            |_, ei, out| {
                let v = pattern.vertices[ei].v as usize;
                let u = u[ei];
                let (hb, ab) = (model.rest_curv[v], model.rest_vertex_area[v]);
                // Vertex v's bending stiffness k_b r_v.
                let kb = if rigidity.is_empty() { kb } else { kb * rigidity[v] };
                if gn {
                    if let Some(h) = vertex_curvature_jet::<0>(u) {
                        *out = VertexCoef { ok: true, g: h.g, h: out.h };
                        out.h[0][0] = 2.0 * kb * ab;
                    }
                } else if let Some(h) = vertex_curvature_jet::<7>(u) {
                    let diff = h + Jet::cst(-hb);
                    let en = diff * diff * (kb * ab);
                    *out = VertexCoef {
                        ok: true,
                        g: en.g,
                        h: std::array::from_fn(|p| std::array::from_fn(|q| en.hess(p, q))),
                    };
                }
            },
        );
    }
    // Bending per-element accumulators: J_u (7 × k row-major) or, Gauss–Newton, J_uᵀ ∇_u H (k); with projection,
    // the contracted curvature term of every ring face (packed lower 9×9 triangles).
    let st_total = pattern.stencil.len();
    let mut jac = vec![
        0.0;
        if !bend {
            0
        } else if gn {
            3 * st_total
        } else {
            21 * st_total
        }
    ];
    let mut locals = vec![0.0; if bend && mode == HessianMode::Projected { 45 * pattern.ring.len() } else { 0 }];
    // Face pass: membrane blocks and the bending face derivatives, each face once: computed in batches of
    // `FACE_BATCH` faces (in parallel when `par`), then applied in face order.
    let mode_ctx = FaceCtx { model, pattern, mode, coef: &coef, membrane, bend, lambda, mu, rigidity, xs };
    let mut outs: Vec<FaceOut> = vec![FaceOut::zero(); FACE_BATCH.min(nf)];
    for start in (0..nf).step_by(FACE_BATCH) {
        let outs = &mut outs[..FACE_BATCH.min(nf - start)];
        run_batch(par, outs, EigenWork::default, |eig, j, out| mode_ctx.face(start + j, out, eig));
        for (j, out) in outs.iter().enumerate() {
            let fi = start + j;
            if out.phi {
                let cr = pattern.corner_ring[fi];
                for c in (0..3).filter(|&c| out.active[c]) {
                    let r = cr[c] as usize;
                    let el = &pattern.vertices[pattern.ring_elem[r] as usize];
                    let loc = pattern.ring[r].loc;
                    if gn {
                        let w = &mut jac[3 * el.stencil.start..3 * el.stencil.end];
                        for cc in 0..3 {
                            for q in 0..3 {
                                w[3 * loc[cc] as usize + q] += out.gsum[c][3 * cc + q];
                            }
                        }
                    } else {
                        let k = 3 * el.stencil.len();
                        let jr = &mut jac[21 * el.stencil.start..21 * el.stencil.end];
                        for pi in 0..7 {
                            for cc in 0..3 {
                                let col = pi * k + 3 * loc[cc] as usize;
                                for q in 0..3 {
                                    jr[col + q] += out.jg[c][9 * pi + 3 * cc + q];
                                }
                            }
                        }
                        if mode == HessianMode::Projected {
                            locals[45 * r..45 * r + 45].copy_from_slice(&out.local[c]);
                        }
                    }
                }
            }
            clamped += out.clamped;
            if out.any {
                sink(Element::Face(fi), 9, &out.block);
            }
        }
    }
    // Vertex pass: the bending element blocks, computed in batches of `VERTEX_BATCH` elements (in parallel when
    // `par`), then handed to `sink` in element order.
    if bend {
        let kmax = 3 * pattern.max_stencil();
        let ctx = VertexCtx { pattern, mode, coef: &coef, jac: &jac, locals: &locals };
        let mut outs: Vec<(Vec<f64>, usize, Option<usize>)> =
            vec![(vec![0.0; kmax * kmax], 0, None); VERTEX_BATCH.min(ne)];
        for start in (0..ne).step_by(VERTEX_BATCH) {
            let outs = &mut outs[..VERTEX_BATCH.min(ne - start)];
            run_batch(
                par,
                outs,
                || (vec![0.0; 7 * kmax], EigenWork::default()),
                |(tmp, eig), j, (block, cl, k)| {
                    *k = ctx.block(start + j, block, tmp, eig, cl);
                },
            );
            for (j, (block, cl, k)) in outs.iter().enumerate() {
                if let Some(k) = *k {
                    clamped += *cl;
                    sink(Element::Vertex(start + j), k, &block[..k * k]);
                }
            }
        }
    }
    clamped
}

/// Faces per batch of the Hessian's face pass (computed together, possibly in parallel, then applied in order).
const FACE_BATCH: usize = 512;
/// Bending elements per batch of the Hessian's vertex pass.
const VERTEX_BATCH: usize = 64;

/// Runs `f(work, i, &mut items[i])` for every item, on rayon's pool when `par` (one `init()` work buffer per
/// rayon job) or in order otherwise. `f` must depend only on `i` and the item, so both give the same results.
fn run_batch<T: Send, W>(
    par: bool,
    items: &mut [T],
    init: impl Fn() -> W + Sync + Send,
    f: impl Fn(&mut W, usize, &mut T) + Sync + Send,
) {
    if par {
        items.par_iter_mut().enumerate().for_each_init(&init, |w, (i, it)| f(w, i, it));
    } else {
        let mut w = init();
        for (i, it) in items.iter_mut().enumerate() {
            f(&mut w, i, it);
        }
    }
}

/// What one face contributes in the face pass, computed independently of the other faces: its 9×9 block (the
/// membrane block, plus the bending curvature term ψ_f in exact mode), and per corner with a bending element
/// the face's part of that element's Jacobian (`jg`, row `p` = `∇φ_{f,c,p}`; `gsum` = `J_uᵀ ∇_u H` in
/// Gauss–Newton mode) and, projected, its contracted curvature term (`local`, packed lower triangle).
#[derive(Clone)]
struct FaceOut {
    block: [f64; 81],
    any: bool,
    clamped: usize,
    phi: bool,
    active: [bool; 3],
    jg: [[f64; 63]; 3],
    gsum: [[f64; 9]; 3],
    local: [[f64; 45]; 3],
}

impl FaceOut {
    fn zero() -> Self {
        Self {
            block: [0.0; 81],
            any: false,
            clamped: 0,
            phi: false,
            active: [false; 3],
            jg: [[0.0; 63]; 3],
            gsum: [[0.0; 9]; 3],
            local: [[0.0; 45]; 3],
        }
    }
}

/// Read-only inputs of the face pass.
struct FaceCtx<'a> {
    model: &'a EnergyModel,
    pattern: &'a HessianPattern,
    mode: HessianMode,
    coef: &'a [VertexCoef],
    membrane: bool,
    bend: bool,
    lambda: f64,
    mu: f64,
    rigidity: &'a [f64],
    xs: &'a [[f64; 3]],
}

impl FaceCtx<'_> {
    /// Face `fi`'s [`FaceOut`].
    fn face(&self, fi: usize, out: &mut FaceOut, eig: &mut EigenWork) {
        let (model, pattern, mode) = (self.model, self.pattern, self.mode);
        let f = &model.topology.faces[fi];
        let p = f.map(|c| self.xs[c as usize]);
        out.any = false;
        out.clamped = 0;
        out.phi = false;
        out.active = [false; 3];
        if self.membrane {
            let w = model.rest_faces[fi].area * EnergyModel::face_weight(model.face_stiffness[fi], self.rigidity, f);
            out.clamped = membrane_block(&model.rest_faces[fi], w, self.lambda, self.mu, p, mode, &mut out.block, eig);
            out.any = true;
        } else {
            out.block.fill(0.0);
        }
        if !self.bend {
            return;
        }
        let cr = pattern.corner_ring[fi];
        let active = cr.map(|r| r != NO_RING && self.coef[pattern.ring_elem[r as usize] as usize].ok);
        if !active.iter().any(|&a| a) {
            return;
        }
        out.active = active;
        if mode == HessianMode::GaussNewton {
            let Some(phi) = face_phi::<9, 0>(p) else { return };
            out.phi = true;
            for c in (0..3).filter(|&c| active[c]) {
                let cg = &self.coef[pattern.ring_elem[cr[c] as usize] as usize].g;
                let gsum = &mut out.gsum[c];
                gsum.fill(0.0);
                for (pi, &cp) in cg.iter().enumerate() {
                    let jet = phi.get(c, pi);
                    for (gs, jg) in gsum.iter_mut().zip(&jet.g) {
                        *gs += cp * jg;
                    }
                }
            }
            return;
        }
        let Some(phi) = face_phi::<9, 9>(p) else { return };
        out.phi = true;
        let mut psi = [0.0; 45];
        for c in (0..3).filter(|&c| active[c]) {
            let ei = pattern.ring_elem[cr[c] as usize] as usize;
            for pi in 0..7 {
                out.jg[c][9 * pi..9 * pi + 9].copy_from_slice(&phi.get(c, pi).g);
            }
            let local: &mut [f64] = if mode == HessianMode::Projected {
                out.local[c].fill(0.0);
                &mut out.local[c]
            } else {
                &mut psi
            };
            for (pi, &ep) in self.coef[ei].g.iter().enumerate() {
                let jet = phi.get(c, pi);
                for rr in 0..9 {
                    let row = &jet.h[rr][..=rr];
                    let dst = &mut local[tri(rr, 0)..tri(rr, 0) + rr + 1];
                    for (d, h) in dst.iter_mut().zip(row) {
                        *d += ep * h;
                    }
                }
            }
        }
        if mode == HessianMode::Exact {
            let block = &mut out.block;
            for rr in 0..9 {
                for cc in 0..rr {
                    block[rr * 9 + cc] += psi[tri(rr, cc)];
                    block[cc * 9 + rr] += psi[tri(rr, cc)];
                }
                block[rr * 10] += psi[tri(rr, rr)];
            }
            out.any = true;
        }
    }
}

/// Read-only inputs of the vertex pass.
struct VertexCtx<'a> {
    pattern: &'a HessianPattern,
    mode: HessianMode,
    coef: &'a [VertexCoef],
    jac: &'a [f64],
    locals: &'a [f64],
}

impl VertexCtx<'_> {
    /// Bending element `i`'s block into `blk` (row-major `k × k`), returning `k`, or `None` when the element does
    /// not contribute; `clamped` receives the number of eigenvalues clamped.
    fn block(
        &self,
        i: usize,
        blk: &mut [f64],
        tmp: &mut [f64],
        eig: &mut EigenWork,
        clamped: &mut usize,
    ) -> Option<usize> {
        let (pattern, mode) = (self.pattern, self.mode);
        let e = &pattern.vertices[i];
        let cf = &self.coef[i];
        *clamped = 0;
        if !cf.ok {
            return None;
        }
        let k = 3 * e.stencil.len();
        let block = &mut blk[..k * k];
        if mode == HessianMode::GaussNewton {
            let w = &self.jac[3 * e.stencil.start..3 * e.stencil.end];
            let s = cf.h[0][0];
            for r in 0..k {
                let sw = s * w[r];
                for (b, wc) in block[r * k..r * k + k].iter_mut().zip(w) {
                    *b = sw * wc;
                }
            }
            return Some(k);
        }
        let jr = &self.jac[21 * e.stencil.start..21 * e.stencil.end];
        let tmp = &mut tmp[..7 * k];
        for p in 0..7 {
            let row = &mut tmp[p * k..p * k + k];
            row.fill(0.0);
            for q in 0..7 {
                let hpq = cf.h[p][q];
                for (t, j) in row.iter_mut().zip(&jr[q * k..q * k + k]) {
                    *t += hpq * j;
                }
            }
        }
        for r in 0..k {
            for col in 0..=r {
                let mut s = 0.0;
                for p in 0..7 {
                    s += jr[p * k + r] * tmp[p * k + col];
                }
                block[r * k + col] = s;
                block[col * k + r] = s;
            }
        }
        if mode == HessianMode::Projected {
            for ri in e.ring.clone() {
                let loc = pattern.ring[ri].loc;
                let local = &self.locals[45 * ri..45 * ri + 45];
                for rr in 0..9 {
                    for cc in 0..=rr {
                        let v = local[tri(rr, cc)];
                        let gr = 3 * loc[rr / 3] as usize + rr % 3;
                        let gc = 3 * loc[cc / 3] as usize + cc % 3;
                        block[gr * k + gc] += v;
                        if gr != gc {
                            block[gc * k + gr] += v;
                        }
                    }
                }
            }
            *clamped = project_block(block, k, eig);
        }
        Some(k)
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Membrane
// ---------------------------------------------------------------------------------------------------------------

/// 9×9 Hessian block (row-major, corner-major dofs `3c + k`) of `w W(a)` for one triangle with corners `p`, `w =
/// k_t Ā_t`, in `mode` (module docs for the formulas); returns the number of eigenvalues clamped.
#[allow(clippy::too_many_arguments)]
fn membrane_block(
    rest: &RestTriangle,
    w: f64,
    lambda: f64,
    mu: f64,
    p: [[f64; 3]; 3],
    mode: HessianMode,
    out: &mut [f64; 81],
    eig: &mut EigenWork,
) -> usize {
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
    // The stress term S ⊗ I₃ in edge coordinates, S = [[2 ∂W/∂a11, ∂W/∂a12], [∂W/∂a12, 2 ∂W/∂a22]], and whether S
    // has an eigenvalue below −PSD_TOL times the block's magnitude (then the block may be indefinite).
    let mut st = [[2.0 * wa[0], wa[1]], [wa[1], 2.0 * wa[2]]];
    let (mid, rad) = (0.5 * (st[0][0] + st[1][1]), (0.25 * (st[0][0] - st[1][1]).powi(2) + st[0][1].powi(2)).sqrt());
    let (lo, hi) = (mid - rad, mid + rad);
    let scale = hi.abs().max(lo.abs()) + (0..6).map(|i| hy[i][i]).sum::<f64>();
    let indefinite = lo < -PSD_TOL * scale;
    let mut clamped = 0;
    if mode == HessianMode::GaussNewton && indefinite {
        // S₊ = λ₊/(λ₊ − λ₋) (S − λ₋ I) when λ₋ < 0 < λ₊, 0 when both are negative.
        if hi > 0.0 {
            let f = hi / (hi - lo);
            st = [[f * (st[0][0] - lo), f * st[0][1]], [f * st[1][0], f * (st[1][1] - lo)]];
            clamped = 3;
        } else {
            st = [[0.0; 2]; 2];
            clamped = if hi < -PSD_TOL * scale { 6 } else { 3 };
        }
    }
    for k in 0..3 {
        hy[k][k] += st[0][0];
        hy[k][3 + k] += st[0][1];
        hy[3 + k][k] += st[1][0];
        hy[3 + k][3 + k] += st[1][1];
    }
    if mode == HessianMode::Projected && indefinite {
        // D = Q R with Q (3×2) orthonormal: the block is w (Q ⊗ I₃) M (Q ⊗ I₃)ᵀ, M = (R ⊗ I₃) hy (R ⊗ I₃)ᵀ, whose
        // eigenvalues are those of the block apart from the three translations' zeros: project the 6×6 M instead.
        let (r00, r01, r11) = (std::f64::consts::SQRT_2, std::f64::consts::FRAC_1_SQRT_2, 1.5f64.sqrt());
        let mut ry = [[0.0; 6]; 6];
        for c in 0..6 {
            for a in 0..3 {
                ry[a][c] = r00 * hy[a][c] + r01 * hy[3 + a][c];
                ry[3 + a][c] = r11 * hy[3 + a][c];
            }
        }
        let mut m = [0.0; 36];
        for r in 0..6 {
            for a in 0..3 {
                m[r * 6 + a] = w * (r00 * ry[r][a] + r01 * ry[r][3 + a]);
                m[r * 6 + 3 + a] = w * r11 * ry[r][3 + a];
            }
        }
        let n = project_block(&mut m, 6, eig);
        if n > 0 {
            let (s2, s6) = (std::f64::consts::FRAC_1_SQRT_2, 1.0 / 6f64.sqrt());
            let q = [[-s2, -s6], [s2, -s6], [0.0, 2.0 * s6]];
            corner_congruence(&q, |i, j| m[i * 6 + j], 1.0, out);
            return n;
        }
    }
    // y = D x with e1 = x1 − x0, e2 = x2 − x0: d[c][α] is the coefficient of corner c in edge α.
    let d = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
    corner_congruence(&d, |i, j| hy[i][j], w, out);
    clamped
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

/// `H_v = S·N/(4 A |N|)` as a jet of `u = (S_v, N_v, A_v)` (Hessian computed when `L = 7`), or `None` where the
/// energy skips the vertex (`A ≤ 0` or `N = 0`).
fn vertex_curvature_jet<const L: usize>(u: [f64; 7]) -> Option<Jet<7, L>> {
    let nn2 = u[3] * u[3] + u[4] * u[4] + u[5] * u[5];
    if !(u[6] > 0.0) || !(nn2.sqrt() > 0.0) {
        return None;
    }
    let j: [Jet<7, L>; 7] = std::array::from_fn(|i| Jet::var(u[i], i));
    let s = [j[0], j[1], j[2]];
    let n = [j[3], j[4], j[5]];
    let nn = dot(n, n).sqrt();
    Some(dot(s, n) * (nn * j[6]).recip() * 0.25)
}

/// One face's contributions to the sums of its three corners, as jets of its 9 corner coordinates (variable
/// `3c + k` is coordinate `k` of corner `c`): `s[c]` to `S_c`, `n` to every `N_c`, `a[c]` to `A_c`.
struct FacePhi<const K: usize, const L: usize> {
    s: [[Jet<K, L>; 3]; 3],
    n: [Jet<K, L>; 3],
    a: [Jet<K, L>; 3],
}

impl<const K: usize, const L: usize> FacePhi<K, L> {
    /// Component `p` of corner `c`'s contribution `(S_c, N_f, A_c)`.
    #[inline(always)]
    fn get(&self, c: usize, p: usize) -> &Jet<K, L> {
        match p {
            0..=2 => &self.s[c][p],
            3..=5 => &self.n[p - 3],
            _ => &self.a[c],
        }
    }
}

/// Contributions of one face with corners `p` to the sums of its corners, all three at once; `None` for a
/// degenerate face. Same formulas and branches as the energy's face kernel: `E_i = p_{i+1} − p_{i+2}`,
/// `d_i = −E_{i+1}·E_{i+2}`, `N_f = E_1 × E_2`, `cot_i = d_i/|N_f|`, `S_c = cot_{c+2} E_{c+2} − cot_{c+1} E_{c+1}`,
/// and the mixed area `(|E_{c+1}|² cot_{c+1} + |E_{c+2}|² cot_{c+2})/8` or a fraction (½ obtuse corner, ¼
/// others) of `|N_f|/2`.
fn face_phi<const K: usize, const L: usize>(p: [[f64; 3]; 3]) -> Option<FacePhi<K, L>> {
    let pj: [[Jet<K, L>; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|k| Jet::var(p[i][k], 3 * i + k)));
    let e = [vsub(pj[1], pj[2]), vsub(pj[2], pj[0]), vsub(pj[0], pj[1])];
    let nf = cross(e[1], e[2]);
    let nlen2 = dot(nf, nf);
    if !(nlen2.v.sqrt() > 0.0) {
        return None;
    }
    let nlen = nlen2.sqrt();
    let inv = nlen.recip();
    let cot: [Jet<K, L>; 3] = std::array::from_fn(|i| Jet::cst(0.0) - dot(e[(i + 1) % 3], e[(i + 2) % 3]) * inv);
    let t: [[Jet<K, L>; 3]; 3] = std::array::from_fn(|i| vscale(e[i], cot[i]));
    let s = std::array::from_fn(|c| vsub(t[(c + 2) % 3], t[(c + 1) % 3]));
    let a = if cot.iter().any(|ct| ct.v < 0.0) {
        std::array::from_fn(|c| nlen * (if cot[c].v < 0.0 { 0.25 } else { 0.125 }))
    } else {
        let q: [Jet<K, L>; 3] = std::array::from_fn(|i| dot(e[i], e[i]) * cot[i]);
        std::array::from_fn(|c| (q[(c + 1) % 3] + q[(c + 2) % 3]) * 0.125)
    };
    Some(FacePhi { s, n: nf, a })
}

// ---------------------------------------------------------------------------------------------------------------
// Second-order forward-mode numbers
// ---------------------------------------------------------------------------------------------------------------

/// A forward-mode jet in `K` variables: value, gradient and, for the first `L` variables (`L = K` for a
/// second-order jet, 0 for a first-order one), the symmetric Hessian, of which only the lower triangle
/// `h[i][j]`, `j ≤ i`, is computed (read it through [`Jet::hess`]).
#[derive(Clone, Copy, Debug)]
struct Jet<const K: usize, const L: usize> {
    v: f64,
    g: [f64; K],
    h: [[f64; L]; L],
}

impl<const K: usize, const L: usize> Jet<K, L> {
    fn cst(v: f64) -> Self {
        Self { v, g: [0.0; K], h: [[0.0; L]; L] }
    }

    /// Hessian entry `(i, j)`, from the stored lower triangle.
    fn hess(&self, i: usize, j: usize) -> f64 {
        if j <= i { self.h[i][j] } else { self.h[j][i] }
    }

    fn var(v: f64, i: usize) -> Self {
        let mut j = Self::cst(v);
        if i < K {
            j.g[i] = 1.0;
        }
        j
    }

    /// `f(self)` from `f`, `f'` and `f''` at the value.
    #[inline(always)]
    fn chain(&self, f: f64, d1: f64, d2: f64) -> Self {
        let mut r = Self::cst(f);
        for i in 0..K {
            r.g[i] = d1 * self.g[i];
        }
        for i in 0..L {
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

impl<const K: usize, const L: usize> Add for Jet<K, L> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for i in 0..K {
            self.g[i] += o.g[i];
        }
        for i in 0..L {
            for j in 0..=i {
                self.h[i][j] += o.h[i][j];
            }
        }
        self
    }
}

impl<const K: usize, const L: usize> Sub for Jet<K, L> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for i in 0..K {
            self.g[i] -= o.g[i];
        }
        for i in 0..L {
            for j in 0..=i {
                self.h[i][j] -= o.h[i][j];
            }
        }
        self
    }
}

impl<const K: usize, const L: usize> Mul for Jet<K, L> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut r = Self::cst(self.v * o.v);
        for i in 0..K {
            r.g[i] = self.v * o.g[i] + o.v * self.g[i];
        }
        for i in 0..L {
            for j in 0..=i {
                r.h[i][j] = self.v * o.h[i][j] + o.v * self.h[i][j] + self.g[i] * o.g[j] + o.g[i] * self.g[j];
            }
        }
        r
    }
}

impl<const K: usize, const L: usize> Mul<f64> for Jet<K, L> {
    type Output = Self;
    #[inline(always)]
    fn mul(mut self, s: f64) -> Self {
        self.v *= s;
        for i in 0..K {
            self.g[i] *= s;
        }
        for i in 0..L {
            for j in 0..=i {
                self.h[i][j] *= s;
            }
        }
        self
    }
}

fn vsub<const K: usize, const L: usize>(a: [Jet<K, L>; 3], b: [Jet<K, L>; 3]) -> [Jet<K, L>; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot<const K: usize, const L: usize>(a: [Jet<K, L>; 3], b: [Jet<K, L>; 3]) -> Jet<K, L> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross<const K: usize, const L: usize>(a: [Jet<K, L>; 3], b: [Jet<K, L>; 3]) -> [Jet<K, L>; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn vscale<const K: usize, const L: usize>(a: [Jet<K, L>; 3], s: Jet<K, L>) -> [Jet<K, L>; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

// ---------------------------------------------------------------------------------------------------------------
// Symmetric eigensolver and PSD projection
// ---------------------------------------------------------------------------------------------------------------

#[derive(Default)]
struct EigenWork {
    a: Vec<f64>,
    v: Vec<f64>,
    lam: Vec<f64>,
    e: Vec<f64>,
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

/// Eigendecomposition of the symmetric `n × n` row-major matrix `a` by Householder tridiagonalisation and the
/// implicit QL algorithm (Numerical Recipes' `tred2`/`tqli`), about five times cheaper than [`symmetric_eigen`] on
/// the bending blocks: on return `vecs` (row-major, overwritten) holds the unit eigenvectors in its columns and
/// `lam` the eigenvalues; `a` is clobbered. Returns `false` (outputs unspecified) if QL failed to converge.
fn tridiagonal_eigen(a: &mut [f64], n: usize, lam: &mut Vec<f64>, e: &mut Vec<f64>) -> bool {
    // 1-based indexing as in the reference, into the row-major `a` (which becomes the eigenvector matrix).
    let ix = |i: usize, j: usize| (i - 1) * n + (j - 1);
    lam.clear();
    lam.resize(n + 1, 0.0);
    e.clear();
    e.resize(n + 1, 0.0);
    let d = lam;
    for i in (2..=n).rev() {
        let l = i - 1;
        let mut h = 0.0;
        if l > 1 {
            let scale: f64 = (1..=l).map(|k| a[ix(i, k)].abs()).sum();
            if scale == 0.0 {
                e[i] = a[ix(i, l)];
            } else {
                for k in 1..=l {
                    a[ix(i, k)] /= scale;
                    h += a[ix(i, k)] * a[ix(i, k)];
                }
                let f = a[ix(i, l)];
                let g = if f >= 0.0 { -h.sqrt() } else { h.sqrt() };
                e[i] = scale * g;
                h -= f * g;
                a[ix(i, l)] = f - g;
                let mut f = 0.0;
                for j in 1..=l {
                    a[ix(j, i)] = a[ix(i, j)] / h;
                    let mut g = 0.0;
                    for k in 1..=j {
                        g += a[ix(j, k)] * a[ix(i, k)];
                    }
                    for k in j + 1..=l {
                        g += a[ix(k, j)] * a[ix(i, k)];
                    }
                    e[j] = g / h;
                    f += e[j] * a[ix(i, j)];
                }
                let hh = f / (h + h);
                for j in 1..=l {
                    let f = a[ix(i, j)];
                    let g = e[j] - hh * f;
                    e[j] = g;
                    for k in 1..=j {
                        a[ix(j, k)] -= f * e[k] + g * a[ix(i, k)];
                    }
                }
            }
        } else {
            e[i] = a[ix(i, l)];
        }
        d[i] = h;
    }
    d[1] = 0.0;
    e[1] = 0.0;
    for i in 1..=n {
        let l = i - 1;
        if d[i] != 0.0 {
            for j in 1..=l {
                let mut g = 0.0;
                for k in 1..=l {
                    g += a[ix(i, k)] * a[ix(k, j)];
                }
                for k in 1..=l {
                    a[ix(k, j)] -= g * a[ix(k, i)];
                }
            }
        }
        d[i] = a[ix(i, i)];
        a[ix(i, i)] = 1.0;
        for j in 1..=l {
            a[ix(j, i)] = 0.0;
            a[ix(i, j)] = 0.0;
        }
    }
    // Implicit QL on the tridiagonal (d, e), accumulating the rotations into the columns of a.
    for i in 2..=n {
        e[i - 1] = e[i];
    }
    e[n] = 0.0;
    for l in 1..=n {
        let mut iter = 0;
        loop {
            let mut m = l;
            while m < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() + dd == dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iter += 1;
            if iter > 60 {
                return false;
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut i = m - 1;
            let mut early = false;
            loop {
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    early = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                for k in 1..=n {
                    let f = a[ix(k, i + 1)];
                    a[ix(k, i + 1)] = s * a[ix(k, i)] + c * f;
                    a[ix(k, i)] = c * a[ix(k, i)] - s * f;
                }
                if i == l {
                    break;
                }
                i -= 1;
            }
            if early {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    d.remove(0);
    d.iter().all(|v| v.is_finite())
}

/// Projects the symmetric `k × k` block onto the PSD cone when it has an eigenvalue below `−PSD_TOL · max|λ|`
/// (module docs); returns how many such eigenvalues were clamped.
fn project_block(block: &mut [f64], k: usize, work: &mut EigenWork) -> usize {
    work.v.clear();
    work.v.extend_from_slice(&block[..k * k]);
    if k < 4 || !tridiagonal_eigen(&mut work.v, k, &mut work.lam, &mut work.e) {
        work.a.clear();
        work.a.extend_from_slice(&block[..k * k]);
        work.v.resize(k * k, 0.0);
        symmetric_eigen(&mut work.a, k, &mut work.v);
        work.lam.clear();
        work.lam.extend((0..k).map(|i| work.a[i * k + i]));
    }
    let lam = &work.lam;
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

/// Maps a 6×6 block over two edge (or reduced) coordinates `(α, a)` to the 9×9 corner block:
/// `out[(3c + a), (3c' + b)] = scale · Σ_{α,β} coef[c][α] coef[c'][β] block(3α + a, 3β + b)`, i.e. the congruence
/// `(C ⊗ I₃) B (C ⊗ I₃)ᵀ` with the 3×2 matrix `C = coef`.
fn corner_congruence(coef: &[[f64; 2]; 3], block: impl Fn(usize, usize) -> f64, scale: f64, out: &mut [f64]) {
    for ci in 0..3 {
        for cj in 0..3 {
            for a in 0..3 {
                for b in 0..3 {
                    let mut s = 0.0;
                    for al in 0..2 {
                        for be in 0..2 {
                            s += coef[ci][al] * coef[cj][be] * block(3 * al + a, 3 * be + b);
                        }
                    }
                    out[(3 * ci + a) * 9 + 3 * cj + b] = scale * s;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `A V = V Λ` and `Vᵀ V = I` for [`tridiagonal_eigen`] on random, rank-deficient and diagonal matrices.
    #[test]
    fn tridiagonal_eigen_diagonalises() {
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in [1, 2, 3, 10, 17, 24] {
            for kind in 0..3 {
                let mut a = vec![0.0; n * n];
                match kind {
                    0 => {
                        for i in 0..n {
                            for j in 0..=i {
                                let v = rnd();
                                a[i * n + j] = v;
                                a[j * n + i] = v;
                            }
                        }
                    }
                    1 => {
                        // Rank two (repeated zero eigenvalues), like the rank-deficient bending blocks.
                        let (u, w): (Vec<f64>, Vec<f64>) = (0..n).map(|_| (rnd(), rnd())).unzip();
                        for i in 0..n {
                            for j in 0..n {
                                a[i * n + j] = u[i] * u[j] - 2.0 * w[i] * w[j];
                            }
                        }
                    }
                    _ => {
                        for i in 0..n {
                            a[i * n + i] = (i % 3) as f64 - 1.0;
                        }
                    }
                }
                let mut v = a.clone();
                let (mut lam, mut e) = (Vec::new(), Vec::new());
                assert!(tridiagonal_eigen(&mut v, n, &mut lam, &mut e), "n = {n}, kind {kind}: no convergence");
                assert_eq!(lam.len(), n);
                for i in 0..n {
                    for k in 0..n {
                        let av: f64 = (0..n).map(|j| a[i * n + j] * v[j * n + k]).sum();
                        assert!((av - v[i * n + k] * lam[k]).abs() < 1e-12, "n = {n}, kind {kind}: A V ≠ V Λ");
                        let vv: f64 = (0..n).map(|j| v[j * n + i] * v[j * n + k]).sum();
                        assert!((vv - if i == k { 1.0 } else { 0.0 }).abs() < 1e-12, "n = {n}, kind {kind}: Vᵀ V ≠ I");
                    }
                }
            }
        }
    }
}
