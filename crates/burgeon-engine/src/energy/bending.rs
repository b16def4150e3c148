//! Bending energy (§3.2): `E_bending = k_b Σ_v r_v Ā_v (κ_v − κ̄_v)²`, with the per-vertex rigidity `r_v`
//! ([`EnergyModel::rigidity`], 1 when empty).
//!
//! * `κ_v` is the signed discrete mean curvature `H = (κ1 + κ2)/2` in the "projected" convention
//!   `H_v = S_v · n̂_v / (4 A_v)`, with the cotangent vector `S_v = Σ_j (cot α_vj + cot β_vj)(x_v − x_j)`, the
//!   normalised area-weighted vertex normal `n̂_v`, and the **current** mixed Voronoi area `A_v` (Meyer et al. 2003).
//!   It is positive on a sphere whose faces point outward, and `H(s x) = H(x)/s`.
//! * `Ā_v` is the **rest** mixed Voronoi area, from the rest triangles laid out from rest lengths; it is part of
//!   the reference state, so it scales by `g²` under isotropic growth `g` and is not differentiated.
//! * **Boundary vertices are excluded from the sum.** There the cotangent vector has an in-plane
//!   (geodesic-curvature) part, so `S_v·n̂_v/(4A_v)` is not a mean curvature; the ring of interior vertices next to
//!   the boundary still involves the boundary positions, so a free edge is not free to crumple.
//!
//! The gradient is computed in reverse mode: a first pass over faces accumulates `S_v`, `N_v` (unnormalised
//! normal) and `A_v`; a pass over vertices forms `H_v`, the energy and the adjoints `∂E/∂S_v`, `∂E/∂N_v`,
//! `∂E/∂A_v` (in place of the sums); a second pass over faces pulls the adjoints back through each face's
//! cotangents, normal and area. The per-element kernels here are shared with the fused
//! [`EnergyModel::evaluate`], which runs the membrane term inside the same face passes.

use rayon::prelude::*;

use super::lanes::{F4, LANES, Real};
use super::{EdgeGrad, EnergyModel, FaceBuffers, FaceEdges, VERTEX_CHUNK, VertexData, axpy, cross, dot, scale, sub};

/// Per-vertex sums and adjoints (one interleaved record per vertex), kept between evaluations to avoid allocation.
#[derive(Clone, Debug, Default)]
pub struct Accumulators {
    v: Vec<VertexData>,
}

impl Accumulators {
    /// Zeroes `n` records for a forward pass.
    pub(crate) fn reset(&mut self, n: usize) {
        self.v.clear();
        self.v.resize(n, VertexData::default());
    }

    /// `n` records, zeroed when `zero` (else left as they are, for a vertex pass that overwrites them all).
    pub(crate) fn prepare(&mut self, n: usize, zero: bool) {
        if zero || self.v.len() != n {
            self.reset(n);
        }
    }

    pub(crate) fn vertices(&self) -> &[VertexData] {
        &self.v
    }

    pub(crate) fn vertices_mut(&mut self) -> &mut [VertexData] {
        &mut self.v
    }
}

/// Bending geometry of one non-degenerate face (or four, in lanes).
#[derive(Clone, Copy, Debug)]
pub(crate) struct FaceBend<T = f64> {
    /// Unnormalised normal `N_f = (x1 − x0) × (x2 − x0) = E_1 × E_2`, `|N_f| = 2 A_f`.
    nf: [T; 3],
    /// `|N_f|` and its inverse.
    nlen: T,
    inv: T,
    /// Corner cotangents `d_i / |N_f|`.
    cot: [T; 3],
}

/// The face's normal and cotangents, or `None` for a degenerate face (skipped by the bending term).
#[inline(always)]
pub(crate) fn face_bend(fe: &FaceEdges) -> Option<FaceBend> {
    let (ok, fb) = face_bend_lanes(fe);
    ok.then_some(fb)
}

/// [`face_bend`] without the check: the geometry, and whether it is non-degenerate (`|N_f| > 0`, per lane). A
/// degenerate lane's numbers are not used.
#[inline(always)]
pub(crate) fn face_bend_lanes<T: Real>(fe: &FaceEdges<T>) -> (T::Mask, FaceBend<T>) {
    let nf = cross(fe.e[1], fe.e[2]);
    let nlen = dot(nf, nf).sqrt();
    let inv = T::splat(1.0) / nlen;
    (T::splat(0.0).lt(nlen), FaceBend { nf, nlen, inv, cot: [fe.d[0] * inv, fe.d[1] * inv, fe.d[2] * inv] })
}

/// Forward kernel: the face's contributions to `S_v`, `N_v` and `A_v` of its three corners. Corner `i` puts
/// `t_i = cot_i E_i` into `S_{i+1}` and `−t_i` into `S_{i+2}`.
#[inline(always)]
pub(crate) fn face_sums<T: Real>(fe: &FaceEdges<T>, fb: &FaceBend<T>) -> [VertexData<T>; 3] {
    let t = [scale(fe.e[0], fb.cot[0]), scale(fe.e[1], fb.cot[1]), scale(fe.e[2], fb.cot[2])];
    let area = super::mixed_areas(fb.cot, fe.sq, T::splat(0.5) * fb.nlen);
    [
        VertexData { s: sub(t[2], t[1]), n: fb.nf, a: area[0] },
        VertexData { s: sub(t[0], t[2]), n: fb.nf, a: area[1] },
        VertexData { s: sub(t[1], t[0]), n: fb.nf, a: area[2] },
    ]
}

/// Vertex kernel: the energy `k_b Ā_v (H_v − H̄_v)²` of one vertex (or four, in lanes) from its sums, and the
/// adjoints of the sums; both are zero where `keep` is not set (excluded vertices) or the vertex has no area or no
/// normal. Such a lane's numbers are computed and dropped.
#[inline(always)]
fn vertex_term<T: Real>(sum: &VertexData<T>, keep: T::Mask, rest_curv: T, rest_area: T, kb: T) -> (T, VertexData<T>) {
    let c_ = T::splat;
    let zero = c_(0.0);
    let nn = dot(sum.n, sum.n).sqrt();
    let a = sum.a;
    let valid = T::and(T::and(keep, zero.lt(a)), zero.lt(nn));
    let inv_n = c_(1.0) / nn;
    let q = c_(0.25) / a;
    let nhat = scale(sum.n, inv_n);
    let s = dot(sum.s, nhat);
    let h = s * q;
    let diff = h - rest_curv;
    let c = c_(2.0) * kb * rest_area * diff;
    let cq = c * q;
    let tangential = sub(sum.s, scale(nhat, s));
    let pick = |v: T| T::select(valid, v, zero);
    let adj = VertexData {
        s: scale(nhat, cq).map(pick),
        n: scale(tangential, cq * inv_n).map(pick),
        a: pick(c_(-4.0) * cq * h),
    };
    (pick(kb * rest_area * diff * diff), adj)
}

/// Vertex pass over the sums of a forward pass: returns `E_bending`; with `ADJ` every record of `acc` is
/// overwritten with its adjoints. The sums are read from `acc`, or, given `slots` (a chunked forward pass of
/// [`EnergyModel::evaluate`]), gathered from the chunk slots in chunk order.
///
/// The energy is summed per chunk of [`VERTEX_CHUNK`] vertices, then over the chunks in order; on a model large
/// enough for the parallel path ([`EnergyModel::parallel`]) the chunks run on rayon's pool. Same bits either way.
/// Within a chunk the vertices run four at a time in lanes ([`super::lanes`]), the same bits as one at a time.
#[inline(always)]
pub(crate) fn vertex_pass<const ADJ: bool>(
    model: &EnergyModel,
    acc: &mut [VertexData],
    slots: Option<&FaceBuffers>,
) -> f64 {
    let rigidity = model.check_rigidity();
    let n = acc.len();
    let chunk = |ci: usize, vs: &mut [VertexData]| -> f64 {
        pulp::Arch::new().dispatch(VertexChunk::<ADJ> { model, rigidity, slots, i0: ci * VERTEX_CHUNK, n, vs })
    };
    if model.parallel() {
        let parts: Vec<f64> = acc.par_chunks_mut(VERTEX_CHUNK).enumerate().map(|(ci, vs)| chunk(ci, vs)).collect();
        parts.iter().fold(0.0, |t, p| t + p)
    } else {
        acc.chunks_mut(VERTEX_CHUNK).enumerate().fold(0.0, |t, (ci, vs)| t + chunk(ci, vs))
    }
}

/// One chunk of [`vertex_pass`] (vertices `i0..i0 + vs.len()` of `n`), as one operation for [`pulp`]'s dispatch.
struct VertexChunk<'a, const ADJ: bool> {
    model: &'a EnergyModel,
    rigidity: &'a [f64],
    slots: Option<&'a FaceBuffers>,
    i0: usize,
    n: usize,
    vs: &'a mut [VertexData],
}

impl<const ADJ: bool> pulp::WithSimd for VertexChunk<'_, ADJ> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        let Self { model, rigidity, slots, i0, n, vs } = self;
        let kb = model.stiffness.k_bend;
        let boundary = &model.topology.boundary[..n];
        let rest_curv = &model.rest_curv[..n];
        let rest_area = &model.rest_vertex_area[..n];
        let chunks = &model.topology.chunks;
        let sum_of = |i: usize, v: &VertexData| match slots {
            Some(b) => {
                let mut s = VertexData::default();
                for &sl in chunks.slots_of(i) {
                    s.add(&b.sums[sl as usize]);
                }
                s
            }
            None => *v,
        };
        // Vertex i's stiffness is k_b r_i.
        let k = |i: usize| if rigidity.is_empty() { kb } else { kb * rigidity[i] };
        let mut total = 0.0;
        let lanes = vs.len() / LANES * LANES;
        for (j, group) in vs[..lanes].chunks_exact_mut(LANES).enumerate() {
            let i = i0 + LANES * j;
            let sums: [VertexData; LANES] = std::array::from_fn(|l| sum_of(i + l, &group[l]));
            let sum = VertexData::<F4>::gather(|l| &sums[l]);
            let keep = std::array::from_fn(|l| !boundary[i + l]);
            let lane = |a: &[f64]| F4::from_fn(|l| a[i + l]);
            let (e, adj) = vertex_term(&sum, keep, lane(rest_curv), lane(rest_area), F4::from_fn(|l| k(i + l)));
            for (l, v) in group.iter_mut().enumerate() {
                total += e.0[l];
                if ADJ {
                    *v = adj.lane(l);
                }
            }
        }
        for (j, v) in vs.iter_mut().enumerate().skip(lanes) {
            let i = i0 + j;
            let (e, adj) = vertex_term(&sum_of(i, v), !boundary[i], rest_curv[i], rest_area[i], k(i));
            total += e;
            if ADJ {
                *v = adj;
            }
        }
        total
    }
}

/// Backward kernel: pulls the corner adjoints `adj` back through the face's cotangent vectors, mixed areas and
/// normal, adding the result into `eg` (gradient with respect to `E_1`, `E_2`).
///
/// Corner `i`'s cotangent-vector term gives `∂E/∂E_i += cot_i (gS_{i+1} − gS_{i+2})` and
/// `∂E/∂cot_i += (gS_{i+1} − gS_{i+2})·E_i`. In a non-obtuse face edge `E_i` adds `sq_i cot_i / 8` to both of
/// its end points' areas, so with `w_i = (gA_{i+1} + gA_{i+2})/8`: `∂E/∂sq_i += w_i cot_i`,
/// `∂E/∂cot_i += w_i sq_i`; in an obtuse one the areas are fixed fractions of `|N_f|/2`. Then
/// `cot_i = d_i / |N_f|`, and `N_f = E_1 × E_2` gives `∂E/∂E_1 += E_2 × ∂E/∂N_f`, `∂E/∂E_2 += ∂E/∂N_f × E_1`,
/// where the part of `∂E/∂N_f` along `N_f` reduces by `E_2 × N_f = sq_2 E_1 + d_0 E_2`,
/// `N_f × E_1 = d_0 E_1 + sq_1 E_2` to scalar coefficients.
#[inline(always)]
pub(crate) fn face_backprop<T: Real>(
    fe: &FaceEdges<T>,
    fb: &FaceBend<T>,
    adj: [VertexData<T>; 3],
    eg: &mut EdgeGrad<T>,
) {
    let c_ = T::splat;
    let mut gn = adj[0].n;
    axpy(&mut gn, c_(1.0), adj[1].n);
    axpy(&mut gn, c_(1.0), adj[2].n);
    let ds = [sub(adj[1].s, adj[2].s), sub(adj[2].s, adj[0].s), sub(adj[0].s, adj[1].s)];
    let mut gcot = [dot(ds[0], fe.e[0]), dot(ds[1], fe.e[1]), dot(ds[2], fe.e[2])];
    // ∂E/∂E_0 = cot_0 ds_0 enters both ∂E/∂E_1 and ∂E/∂E_2 with a minus sign (E_0 = −E_1 − E_2).
    let u0 = scale(ds[0], fb.cot[0]);
    let mut v1 = cross(fe.e[2], gn);
    axpy(&mut v1, fb.cot[1], ds[1]);
    let mut v2 = cross(gn, fe.e[1]);
    axpy(&mut v2, fb.cot[2], ds[2]);
    for k in 0..3 {
        eg.v[0][k] += v1[k] - u0[k];
        eg.v[1][k] += v2[k] - u0[k];
    }
    // Coefficient of N_f in ∂E/∂N_f (apart from the normals' adjoints), times |N_f|²: the obtuse area
    // `A = |N_f|/2` gives `|N_f| gA/2`, and `cot_i = d_i/|N_f|` gives `−gcot_i cot_i`. Both cases are computed
    // (as one face would compute its own) and the face's selected, lane by lane.
    let zero = c_(0.0);
    let obtuse = [fb.cot[0].lt(zero), fb.cot[1].lt(zero), fb.cot[2].lt(zero)];
    let any = T::or(T::or(obtuse[0], obtuse[1]), obtuse[2]);
    let mut gaf = zero;
    for i in 0..3 {
        gaf += T::select(obtuse[i], c_(0.5), c_(0.25)) * adj[i].a;
    }
    let mut c = T::select(any, c_(0.5) * gaf * fb.nlen, zero);
    let mut g_sq = [zero; 3];
    for i in 0..3 {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let w = c_(0.125) * (adj[j].a + adj[k].a);
        gcot[i] = T::select(any, gcot[i], gcot[i] + w * fe.sq[i]);
        g_sq[i] = T::select(any, zero, w * fb.cot[i]);
    }
    let mut g_d = [zero; 3];
    for i in 0..3 {
        c -= gcot[i] * fb.cot[i];
        g_d[i] = gcot[i] * fb.inv;
    }
    eg.add_forms(g_sq, g_d);
    let kn = c * fb.inv * fb.inv;
    eg.a[0] += kn * fe.sq[2];
    eg.a[1] += kn * fe.d[0];
    eg.a[2] += kn * fe.sq[1];
}

/// Current mean curvature `H_v` (0 at boundary vertices) and mixed Voronoi area `A_v` of every vertex.
pub fn curvature_and_area(model: &EnergyModel, x: &[f64], acc: &mut Accumulators) -> (Vec<f64>, Vec<f64>) {
    let n = model.topology.vertex_count;
    acc.reset(n);
    model.forward::<false, true>(x, &mut acc.v, None);
    let h = acc
        .v
        .iter()
        .zip(&model.topology.boundary[..n])
        .map(|(v, &b)| {
            let nn = dot(v.n, v.n).sqrt();
            if b || !(v.a > 0.0) || !(nn > 0.0) { 0.0 } else { dot(v.s, v.n) / (nn * 4.0 * v.a) }
        })
        .collect();
    (h, acc.v.iter().map(|v| v.a).collect())
}

/// `E_bending` at pose `x`; adds `∂E/∂x` into `grad` when given.
pub fn energy(model: &EnergyModel, x: &[f64], grad: Option<&mut [f64]>, acc: &mut Accumulators) -> f64 {
    if model.stiffness.k_bend == 0.0 {
        return 0.0;
    }
    acc.reset(model.topology.vertex_count);
    model.forward::<false, true>(x, &mut acc.v, None);
    match grad {
        None => vertex_pass::<false>(model, &mut acc.v, None),
        Some(g) => {
            let total = vertex_pass::<true>(model, &mut acc.v, None);
            model.backward::<false, true>(x, &acc.v, g, None);
            total
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertex_lanes_give_the_bits_of_one_vertex_at_a_time() {
        let r = |i: usize, k: usize| ((i * 7 + k * 13) % 19) as f64 / 9.5 - 1.0;
        let mut records: Vec<(VertexData, bool, f64, f64, f64)> = (0..24)
            .map(|i| {
                let v = VertexData {
                    s: [r(i, 0), r(i, 1), r(i, 2)],
                    n: [r(i, 3), r(i, 4), r(i, 5)],
                    a: 0.1 + r(i, 6).abs(),
                };
                (v, i % 5 != 3, r(i, 7), 0.2 + r(i, 8).abs(), 0.5 + r(i, 9).abs())
            })
            .collect();
        // A vertex without area, one without a normal and one with a NaN area, beside ordinary ones.
        records[1].0.a = 0.0;
        records[6].0.n = [0.0; 3];
        records[10].0.a = f64::NAN;
        for group in records.chunks_exact(LANES) {
            let sum = VertexData::<F4>::gather(|l| &group[l].0);
            let lane = |f: fn(&(VertexData, bool, f64, f64, f64)) -> f64| F4::from_fn(|l| f(&group[l]));
            let keep = std::array::from_fn(|l| group[l].1);
            let (e4, adj4) = vertex_term(&sum, keep, lane(|g| g.2), lane(|g| g.3), lane(|g| g.4));
            for (l, (v, keep, curv, area, kb)) in group.iter().enumerate() {
                let (e, adj) = vertex_term(v, *keep, *curv, *area, *kb);
                assert_eq!(e4.0[l].to_bits(), e.to_bits());
                let bits =
                    |v: &VertexData| [v.s, v.n, [v.a; 3]].concat().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&adj4.lane(l)), bits(&adj));
            }
        }
        // The excluded and degenerate vertices give exactly nothing; the others do give something.
        for (i, (v, keep, curv, area, kb)) in records.iter().enumerate() {
            let (e, adj) = vertex_term(v, *keep, *curv, *area, *kb);
            let empty = e == 0.0 && adj == VertexData::default();
            assert_eq!(empty, !keep || [1, 6, 10].contains(&i), "vertex {i}");
        }
    }
}
