//! Laplace interpolation and diffusion of painted values, and tensor interpolation (§4.3).
//!
//! "We rely on adapted Laplace interpolation: the user paints values (spots or curves) which are spread by
//! solving a diffusion equation (we used an implicit solver for efficiency). Interpolating tensors is not as
//! simple as for scalars. Similarly to what [Zhang et al.] does for vectors, we first interpolate the tensor
//! coefficients. Then we rebuild an orthonormal frame and we reconstruct the interpolated tensor by scaling it
//! with the separately interpolated eigenvalues" (§4.3; the table cloth of figure 2(e)).
//!
//! ## Operators
//! * **Cotangent Laplacian** ([`cotan_laplacian`]), the stiffness form (positive semi-definite):
//!   `L_ij = −½ (cot α_ij + cot β_ij)` for an edge `ij` with opposite angles `α_ij`, `β_ij`, `L_ii = −Σ_j L_ij`.
//!   Zero-area faces (area ≤ 1e-14 × their largest squared edge) are skipped. It is the linear finite-element
//!   Dirichlet energy, `uᵀ L u = ∫ |∇u|²`, so it is PSD on any mesh and `L u = 0` at every interior vertex of a
//!   flat mesh for a linear `u` (linear precision), obtuse triangles included.
//! * **Lumped mass** ([`lumped_mass`]): the mixed Voronoi area of each vertex (Meyer et al. 2003, as the bending
//!   energy uses).
//!
//! ## Solves
//! All systems are symmetric positive definite and solved with faer's sparse Cholesky (`L Lᵀ`, AMD ordering,
//! sequential, so results do not depend on the thread count). Values are `n × dim` row-major: vertex `v`'s
//! components are `values[v·dim .. (v+1)·dim]`, all components solved with one factorization.
//! * [`laplace_interpolate`]: the harmonic extension, `(L u)_v = 0` on free vertices with the fixed values as
//!   Dirichlet data, i.e. `L_FF u_F = −L_FC u_C`.
//! * [`diffuse`]: one backward-Euler step of `M u̇ = −L u`, `(M + τ L) u' = M u`; it conserves `Σ_v M_v u_v`
//!   exactly (the columns of `L` sum to zero).
//!
//! ## Tensors ([`interpolate_tensors`])
//! The interpolated coefficients are those of the **anisotropy-weighted direction tensor**
//! `T = |ln D1 − ln D2| d1 d1ᵀ` (3 × 3, world space, six coefficients). It is sign-free, so `d1` and `−d1` (the
//! same axis) agree, and weighted by the anisotropy, so vertices whose growth is isotropic (or unpainted:
//! `ln D1 = ln D2 = 0`), whose direction means nothing, impose no orientation. On a flat region it differs from
//! the deviatoric part `½(ln D1 − ln D2)(d1 d1ᵀ − d2 d2ᵀ)` of the full log tensor `ln D1 d1 d1ᵀ + ln D2 d2 d2ᵀ`
//! only by an isotropic term (for `ln D1 ≥ ln D2`), so both give the same eigenvectors; the `n̂ n̂ᵀ` part hidden
//! in `d2 d2ᵀ = I − n̂ n̂ᵀ − d1 d1ᵀ` is left out because on a curved surface it would bias the directions toward
//! the tilt of the neighbours' normals.
//!
//! At a free vertex the interpolated `T` is projected on the tangent plane (`n̂` from `normals`): in a tangent
//! basis `(e1, e2)`, `a = e1ᵀ T e1`, `b = e1ᵀ T e2`, `c = e2ᵀ T e2`, and the new `d1` is the principal
//! eigenvector, `d1 = cos θ e1 + sin θ e2`, `θ = ½ atan2(2b, a − c)` (signed to agree with the old `d1`);
//! `d2 = n̂ × d1` completes the orthonormal frame. The eigenvalues `ln D1`, `ln D2` are Laplace-interpolated separately as
//! scalars. When the projected tensor is isotropic (`(a − c)² + 4b² ≤ 1e-24 (a + c)²`: no anisotropic fixed
//! vertex, or a singularity between crossing directions) the old direction is kept, re-projected.
//!
//! With obtuse triangles the cotangent weights can be negative, so the discrete maximum principle (interpolated
//! values within the range of the fixed ones) is guaranteed only on meshes without obtuse angles (Delaunay-like
//! meshes keep it approximately). Interpolated values are not clamped.

use burgeon_solver::SparsePattern;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, LltRef, SymmetricOrdering, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use crate::energy::{cross, dot, mixed_areas_from, scale, sub};
use crate::growth::{initial_frame, transport_frame};
use crate::paint::PaintLayer;

/// Why an interpolation or diffusion could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum InterpolateError {
    /// Inconsistent sizes, out-of-range face indices or bad parameters; the message says which.
    #[error("invalid input: {0}")]
    Input(String),
    /// A connected set of free vertices has no fixed neighbour, so its values are undetermined.
    #[error(
        "a free component of {size} vertices (containing vertex {vertex}) touches no fixed vertex: its values are \
         undetermined; fix at least one vertex in it"
    )]
    Unanchored {
        /// The lowest vertex index in the component.
        vertex: usize,
        /// Number of vertices in the component.
        size: usize,
    },
    /// The sparse Cholesky factorization failed (the system is not numerically positive definite).
    #[error("sparse Cholesky factorization failed: {0}")]
    Factorization(String),
}

/// A symmetric sparse matrix over the vertices: lower triangle in CSC form (the layout of
/// [`burgeon_solver::SparsePattern`]) with one value per stored entry, in pattern order.
#[derive(Clone, Debug, PartialEq)]
pub struct Laplacian {
    /// Stored entries (every diagonal included).
    pub pattern: SparsePattern,
    /// Value of each stored entry.
    pub values: Vec<f64>,
}

impl Laplacian {
    /// Number of vertices.
    pub fn dim(&self) -> usize {
        self.pattern.dim()
    }

    /// Entry `L_ij` (symmetric; 0 when not stored).
    pub fn entry(&self, i: usize, j: usize) -> f64 {
        self.pattern.index_of(i, j).map_or(0.0, |k| self.values[k])
    }

    /// `L u` for `u` of `dim() × dim` values, row-major.
    pub fn mul(&self, u: &[f64], dim: usize) -> Vec<f64> {
        let mut out = vec![0.0; u.len()];
        let (cp, ri) = (self.pattern.col_ptr(), self.pattern.row_idx());
        for c in 0..self.dim() {
            for k in cp[c]..cp[c + 1] {
                let (r, l) = (ri[k], self.values[k]);
                for d in 0..dim {
                    out[r * dim + d] += l * u[c * dim + d];
                    if r != c {
                        out[c * dim + d] += l * u[r * dim + d];
                    }
                }
            }
        }
        out
    }
}

fn check_faces(n: usize, faces: &[[u32; 3]]) -> Result<(), InterpolateError> {
    for (f, t) in faces.iter().enumerate() {
        if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
            return Err(InterpolateError::Input(format!("faces[{f}] has vertex {v}, but there are {n} vertices")));
        }
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return Err(InterpolateError::Input(format!("faces[{f}] repeats a vertex: {t:?}")));
        }
    }
    Ok(())
}

/// Per-face geometry: corner cotangents, squared lengths of the edges opposite each corner and the area; `None`
/// for a zero-area face.
fn face_geometry(positions: &[[f64; 3]], t: [u32; 3]) -> Option<([f64; 3], [f64; 3], f64)> {
    let p = t.map(|v| positions[v as usize]);
    let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    let a2 = dot(n, n).sqrt();
    let mut cot = [0.0; 3];
    let mut sq = [0.0; 3];
    for i in 0..3 {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        cot[i] = dot(sub(p[j], p[i]), sub(p[k], p[i])) / a2;
        let e = sub(p[k], p[j]);
        sq[i] = dot(e, e);
    }
    let longest = sq[0].max(sq[1]).max(sq[2]);
    if !(a2 > 1e-14 * longest) || !a2.is_finite() {
        return None;
    }
    Some((cot, sq, 0.5 * a2))
}

/// The cotangent Laplacian in stiffness form (PSD), `L_ij = −½ (cot α_ij + cot β_ij)`, `L_ii = −Σ_j L_ij`
/// (module docs). The pattern holds every mesh edge and every diagonal.
///
/// # Errors
/// [`InterpolateError::Input`] for a face with an out-of-range or repeated vertex.
pub fn cotan_laplacian(positions: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<Laplacian, InterpolateError> {
    let n = positions.len();
    check_faces(n, faces)?;
    let entries = faces.iter().flat_map(|t| (0..3).map(move |i| (t[i] as usize, t[(i + 1) % 3] as usize)));
    let pattern = SparsePattern::from_entries(n, entries).map_err(|e| InterpolateError::Input(e.to_string()))?;
    let mut values = vec![0.0; pattern.nnz()];
    let mut add = |i: usize, j: usize, x: f64| {
        if let Some(k) = pattern.index_of(i, j) {
            values[k] += x;
        }
    };
    for &t in faces {
        let Some((cot, _, _)) = face_geometry(positions, t) else { continue };
        for i in 0..3 {
            let (j, k) = (t[(i + 1) % 3] as usize, t[(i + 2) % 3] as usize);
            let w = 0.5 * cot[i];
            add(j, k, -w);
            add(j, j, w);
            add(k, k, w);
        }
    }
    Ok(Laplacian { pattern, values })
}

/// Lumped mass: the mixed Voronoi area of each vertex (0 for a vertex in no face of non-zero area).
///
/// # Errors
/// [`InterpolateError::Input`] for a face with an out-of-range or repeated vertex.
pub fn lumped_mass(positions: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<Vec<f64>, InterpolateError> {
    check_faces(positions.len(), faces)?;
    let mut m = vec![0.0; positions.len()];
    for &t in faces {
        let Some((cot, sq, area)) = face_geometry(positions, t) else { continue };
        let a = mixed_areas_from(cot, sq, area);
        for i in 0..3 {
            m[t[i] as usize] += a[i];
        }
    }
    Ok(m)
}

/// The lower-triangular pattern of the Laplacian restricted to the vertices that `index` numbers (`index[v]` is
/// the row of vertex `v` in the reduced system of size `size`, `None` when `v` is left out).
fn restricted_pattern(
    lap: &Laplacian,
    index: &[Option<usize>],
    size: usize,
) -> Result<SparsePattern, InterpolateError> {
    let (cp, ri) = (lap.pattern.col_ptr(), lap.pattern.row_idx());
    let mut entries = Vec::new();
    for c in 0..index.len() {
        for k in cp[c]..cp[c + 1] {
            if let (Some(a), Some(b)) = (index[ri[k]], index[c]) {
                entries.push((a, b));
            }
        }
    }
    SparsePattern::from_entries(size, entries).map_err(|e| InterpolateError::Input(e.to_string()))
}

fn check_values(n: usize, values: &[f64], dim: usize) -> Result<(), InterpolateError> {
    if dim == 0 {
        return Err(InterpolateError::Input("dim must be at least 1".into()));
    }
    if values.len() != n * dim {
        return Err(InterpolateError::Input(format!(
            "values has {} entries, expected {n} vertices × {dim} = {}",
            values.len(),
            n * dim
        )));
    }
    Ok(())
}

/// Solves `A x = b` for the SPD matrix `A` (lower CSC `pattern`, `values`) and the `dim` right-hand sides in
/// `rhs` (`n × dim` row-major), in place.
fn solve_spd(pattern: &SparsePattern, values: &[f64], rhs: &mut [f64], dim: usize) -> Result<(), InterpolateError> {
    let n = pattern.dim();
    if n == 0 {
        return Ok(());
    }
    let fail = |what: &str, e: &dyn std::fmt::Debug| InterpolateError::Factorization(format!("{what}: {e:?}"));
    let sym = SymbolicSparseColMatRef::new_checked(n, n, pattern.col_ptr(), None, pattern.row_idx());
    let symbolic =
        factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Amd, CholeskySymbolicParams::default())
            .map_err(|e| fail("symbolic", &e))?;
    let par = Par::Seq;
    let req = symbolic
        .factorize_numeric_llt_scratch::<f64>(par, Default::default())
        .or(symbolic.solve_in_place_scratch::<f64>(dim, par));
    let mut buf = MemBuffer::try_new(req).map_err(|e| fail("scratch", &e))?;
    let stack = MemStack::new(&mut buf);
    let mut l = vec![0.0; symbolic.len_val()];
    symbolic
        .factorize_numeric_llt::<f64>(
            &mut l,
            SparseColMatRef::new(sym, values),
            Side::Lower,
            LltRegularization::default(),
            par,
            stack,
            Default::default(),
        )
        .map_err(|e| fail("numeric (matrix not positive definite)", &e))?;
    // faer wants the right-hand sides column-major.
    let mut cm = vec![0.0; n * dim];
    for i in 0..n {
        for d in 0..dim {
            cm[d * n + i] = rhs[i * dim + d];
        }
    }
    LltRef::new(&symbolic, &l).solve_in_place_with_conj(
        Conj::No,
        MatMut::from_column_major_slice_mut(&mut cm, n, dim),
        par,
        stack,
    );
    if cm.iter().any(|x| !x.is_finite()) {
        return Err(InterpolateError::Factorization("the solution is not finite".into()));
    }
    for i in 0..n {
        for d in 0..dim {
            rhs[i * dim + d] = cm[d * n + i];
        }
    }
    Ok(())
}

fn find(parent: &mut [usize], mut v: usize) -> usize {
    while parent[v] != v {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    v
}

/// Checks that every connected component of free vertices (connected through face edges) has a fixed
/// neighbour.
fn check_anchored(n: usize, faces: &[[u32; 3]], free: &[bool]) -> Result<(), InterpolateError> {
    let mut parent: Vec<usize> = (0..n).collect();
    for t in faces {
        for i in 0..3 {
            let (a, b) = (t[i] as usize, t[(i + 1) % 3] as usize);
            if free[a] && free[b] {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut anchored = vec![false; n];
    for t in faces {
        for i in 0..3 {
            let (a, b) = (t[i] as usize, t[(i + 1) % 3] as usize);
            for (f, c) in [(a, b), (b, a)] {
                if free[f] && !free[c] {
                    let r = find(&mut parent, f);
                    anchored[r] = true;
                }
            }
        }
    }
    for v in 0..n {
        if free[v] {
            let r = find(&mut parent, v);
            if !anchored[r] {
                let size = (0..n).filter(|&u| free[u] && find(&mut parent, u) == r).count();
                return Err(InterpolateError::Unanchored { vertex: v, size });
            }
        }
    }
    Ok(())
}

/// Laplace interpolation (§4.3): vertices with `free[v]` get the harmonic extension of the fixed values,
/// `(L u)_v = 0` on free rows, i.e. `L_FF u_F = −L_FC u_C` (module docs); fixed vertices keep their values.
/// `values` is `n × dim` row-major (`dim = 1` for a scalar, 6 for a symmetric tensor, …).
///
/// Reproduces any linear field exactly on a flat mesh (linear precision of the cotangent Laplacian).
///
/// # Errors
/// [`InterpolateError::Input`] for inconsistent sizes or bad faces; [`InterpolateError::Unanchored`] if a
/// connected free component touches no fixed vertex (an isolated free vertex included);
/// [`InterpolateError::Factorization`] if the Cholesky factorization fails.
pub fn laplace_interpolate(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    free: &[bool],
    values: &mut [f64],
    dim: usize,
) -> Result<(), InterpolateError> {
    let n = positions.len();
    check_values(n, values, dim)?;
    if free.len() != n {
        return Err(InterpolateError::Input(format!("free has {} entries for {n} vertices", free.len())));
    }
    check_faces(n, faces)?;
    let index: Vec<Option<usize>> = {
        let mut next = 0;
        free.iter()
            .map(|&f| {
                f.then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect()
    };
    let nf = free.iter().filter(|&&f| f).count();
    if nf == 0 {
        return Ok(());
    }
    check_anchored(n, faces, free)?;
    let lap = cotan_laplacian(positions, faces)?;
    let (cp, ri) = (lap.pattern.col_ptr(), lap.pattern.row_idx());
    let pattern = restricted_pattern(&lap, &index, nf)?;
    let mut a = vec![0.0; pattern.nnz()];
    let mut rhs = vec![0.0; nf * dim];
    for c in 0..n {
        for k in cp[c]..cp[c + 1] {
            let (r, l) = (ri[k], lap.values[k]);
            match (index[r], index[c]) {
                (Some(i), Some(j)) => {
                    if let Some(p) = pattern.index_of(i, j) {
                        a[p] += l;
                    }
                }
                (Some(i), None) => {
                    for d in 0..dim {
                        rhs[i * dim + d] -= l * values[c * dim + d];
                    }
                }
                (None, Some(j)) => {
                    for d in 0..dim {
                        rhs[j * dim + d] -= l * values[r * dim + d];
                    }
                }
                (None, None) => {}
            }
        }
    }
    solve_spd(&pattern, &a, &mut rhs, dim)?;
    for v in 0..n {
        if let Some(i) = index[v] {
            values[v * dim..(v + 1) * dim].copy_from_slice(&rhs[i * dim..(i + 1) * dim]);
        }
    }
    Ok(())
}

/// One implicit (backward-Euler) diffusion step `(M + τ L) u' = M u` with the lumped mixed-Voronoi mass `M`:
/// spreads painted values (§4.3 "spread by solving a diffusion equation (we used an implicit solver)"). `τ` has
/// units of area (the squared diffusion length); `τ = 0` leaves `values` unchanged. Conserves `Σ_v M_v u_v`.
/// Vertices in no face of non-zero area (zero mass) are left unchanged. `values` is `n × dim` row-major.
///
/// # Errors
/// [`InterpolateError::Input`] for inconsistent sizes, bad faces or `τ` not finite and `≥ 0`;
/// [`InterpolateError::Factorization`] if the factorization fails.
pub fn diffuse(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    tau: f64,
    values: &mut [f64],
    dim: usize,
) -> Result<(), InterpolateError> {
    let n = positions.len();
    check_values(n, values, dim)?;
    if !(tau >= 0.0 && tau.is_finite()) {
        return Err(InterpolateError::Input(format!("tau must be finite and >= 0, got {tau}")));
    }
    let mass = lumped_mass(positions, faces)?;
    if tau == 0.0 {
        return Ok(());
    }
    let lap = cotan_laplacian(positions, faces)?;
    let mut index = vec![None; n];
    let mut active = Vec::new();
    for v in 0..n {
        if mass[v] > 0.0 {
            index[v] = Some(active.len());
            active.push(v);
        }
    }
    let (cp, ri) = (lap.pattern.col_ptr(), lap.pattern.row_idx());
    let na = active.len();
    let pattern = restricted_pattern(&lap, &index, na)?;
    let mut a = vec![0.0; pattern.nnz()];
    for c in 0..n {
        for k in cp[c]..cp[c + 1] {
            if let (Some(i), Some(j)) = (index[ri[k]], index[c])
                && let Some(p) = pattern.index_of(i, j)
            {
                a[p] += tau * lap.values[k];
            }
        }
    }
    let mut rhs = vec![0.0; na * dim];
    for (i, &v) in active.iter().enumerate() {
        if let Some(p) = pattern.index_of(i, i) {
            a[p] += mass[v];
        }
        for d in 0..dim {
            rhs[i * dim + d] = mass[v] * values[v * dim + d];
        }
    }
    solve_spd(&pattern, &a, &mut rhs, dim)?;
    for (i, &v) in active.iter().enumerate() {
        values[v * dim..(v + 1) * dim].copy_from_slice(&rhs[i * dim..(i + 1) * dim]);
    }
    Ok(())
}

/// Number of interpolated components per vertex: 6 tensor coefficients, `ln D1`, `ln D2`, then (for regions)
/// `t0`, `pace`, `ln rigidity`.
const TENSOR_DIM: usize = 8;
const REGION_DIM: usize = 11;

fn check_layer(layer: &PaintLayer, positions: &[[f64; 3]], normals: &[[f64; 3]]) -> Result<(), InterpolateError> {
    let n = layer.len();
    if positions.len() != n || normals.len() != n {
        return Err(InterpolateError::Input(format!(
            "{} positions and {} normals for a layer of {n} vertices",
            positions.len(),
            normals.len()
        )));
    }
    Ok(())
}

/// The principal axis of the tangent projection of the symmetric tensor `t` (`[xx, xy, xz, yy, yz, zz]`) at a
/// vertex of unit normal `n`, signed to agree with `old`; `old` re-projected when the projection is isotropic.
fn principal_tangent_axis(t: &[f64], n: [f64; 3], old: [f64; 3]) -> [f64; 3] {
    let e1 = initial_frame(n, old);
    let e2 = cross(n, e1);
    let tm = [[t[0], t[1], t[2]], [t[1], t[3], t[4]], [t[2], t[4], t[5]]];
    let apply = |x: [f64; 3]| [dot(tm[0], x), dot(tm[1], x), dot(tm[2], x)];
    let (t1, t2) = (apply(e1), apply(e2));
    let (a, b, c) = (dot(e1, t1), dot(e1, t2), dot(e2, t2));
    let aniso2 = (a - c) * (a - c) + 4.0 * b * b;
    if !(aniso2 > 1e-24 * (a + c) * (a + c)) || !aniso2.is_finite() {
        return transport_frame(old, n);
    }
    let theta = 0.5 * (2.0 * b).atan2(a - c);
    let (s, co) = theta.sin_cos();
    let d = [co * e1[0] + s * e2[0], co * e1[1] + s * e2[1], co * e1[2] + s * e2[2]];
    if dot(d, old) < 0.0 { scale(d, -1.0) } else { d }
}

/// Interpolates the layer's tensors (and, with `scalars`, `t0`, `pace`, `ln rigidity`) onto the free vertices
/// with one factorization.
fn interpolate_layer(
    layer: &mut PaintLayer,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    faces: &[[u32; 3]],
    free: &[bool],
    scalars: bool,
) -> Result<(), InterpolateError> {
    check_layer(layer, positions, normals)?;
    let n = layer.len();
    let dim = if scalars { REGION_DIM } else { TENSOR_DIM };
    let mut u = vec![0.0; n * dim];
    for v in 0..n {
        let d = layer.dir[v];
        let w = (layer.log_d1[v] - layer.log_d2[v]).abs();
        let row = &mut u[v * dim..(v + 1) * dim];
        row[..TENSOR_DIM].copy_from_slice(&[
            w * d[0] * d[0],
            w * d[0] * d[1],
            w * d[0] * d[2],
            w * d[1] * d[1],
            w * d[1] * d[2],
            w * d[2] * d[2],
            layer.log_d1[v],
            layer.log_d2[v],
        ]);
        if scalars {
            row[TENSOR_DIM..].copy_from_slice(&[layer.t0[v], layer.pace[v], layer.rigidity[v].ln()]);
        }
    }
    laplace_interpolate(positions, faces, free, &mut u, dim)?;
    for v in 0..n {
        if !free[v] {
            continue;
        }
        let row = &u[v * dim..(v + 1) * dim];
        layer.dir[v] = principal_tangent_axis(&row[..6], normals[v], layer.dir[v]);
        layer.log_d1[v] = row[6];
        layer.log_d2[v] = row[7];
        if scalars {
            layer.t0[v] = row[8];
            layer.pace[v] = row[9];
            layer.rigidity[v] = row[10].exp();
        }
    }
    Ok(())
}

/// Tensor interpolation (§4.3, after Zhang et al. for vectors): Laplace-interpolates the coefficients of the
/// anisotropy-weighted direction tensor `|ln D1 − ln D2| d1 d1ᵀ` of the fixed vertices, rebuilds an orthonormal
/// tangent frame at each free vertex from the principal eigenvector of the interpolated tensor projected on its tangent plane (`normals`: unit vertex
/// normals), and interpolates the eigenvalues `ln D1`, `ln D2` separately as scalars (module docs). Writes
/// `log_d1`, `log_d2` and `dir` of the free vertices.
///
/// # Errors
/// As [`laplace_interpolate`]; also [`InterpolateError::Input`] when `positions` or `normals` does not match the
/// layer.
pub fn interpolate_tensors(
    layer: &mut PaintLayer,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    faces: &[[u32; 3]],
    free: &[bool],
) -> Result<(), InterpolateError> {
    interpolate_layer(layer, positions, normals, faces, free, false)
}

/// "Laplace-interpolate a painted region" (§4.3, the table cloth): the free vertices are those of `region_mask`
/// that are not painted ([`PaintLayer::is_painted`]: `ln D1 ≠ 0` or `ln D2 ≠ 0`); every other vertex (painted, or
/// outside the region) is fixed and acts as boundary data, so to pin a zero-growth area leave it out of the
/// region. Tensors are interpolated as by [`interpolate_tensors`], and `t0`, `pace` (linearly) and rigidity (in
/// log space) as scalars, all with one factorization. Returns the free vertices, sorted.
///
/// # Errors
/// As [`interpolate_tensors`]; [`InterpolateError::Input`] when `region_mask` does not have one entry per vertex.
pub fn interpolate_region(
    layer: &mut PaintLayer,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    faces: &[[u32; 3]],
    region_mask: &[bool],
) -> Result<Vec<usize>, InterpolateError> {
    let n = layer.len();
    if region_mask.len() != n {
        return Err(InterpolateError::Input(format!("region_mask has {} entries for {n} vertices", region_mask.len())));
    }
    let free: Vec<bool> = (0..n).map(|v| region_mask[v] && !layer.is_painted(v)).collect();
    interpolate_layer(layer, positions, normals, faces, &free, true)?;
    Ok((0..n).filter(|&v| free[v]).collect())
}
