//! Bending energy (§3.2): `E_bending = k_b Σ_v Ā_v (κ_v − κ̄_v)²`.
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
//! `∂E/∂A_v`; a second pass over faces pulls the adjoints back through each face's cotangents, normal and area.

use super::{EnergyModel, add_to, axpy, cross, dot, load, scale, sub};

/// Per-vertex accumulators and adjoints, kept between evaluations to avoid allocation.
#[derive(Clone, Debug, Default)]
pub struct Accumulators {
    s: Vec<[f64; 3]>,
    n: Vec<[f64; 3]>,
    area: Vec<f64>,
    gs: Vec<[f64; 3]>,
    gn: Vec<[f64; 3]>,
    ga: Vec<f64>,
}

impl Accumulators {
    fn reset(&mut self, n: usize) {
        for v in [&mut self.s, &mut self.n, &mut self.gs, &mut self.gn] {
            v.clear();
            v.resize(n, [0.0; 3]);
        }
        for v in [&mut self.area, &mut self.ga] {
            v.clear();
            v.resize(n, 0.0);
        }
    }
}

/// Geometry of one face needed by both passes.
struct FaceGeom {
    p: [[f64; 3]; 3],
    /// Unnormalised normal `N_f = (x1 − x0) × (x2 − x0)`, `|N_f| = 2 A_f`.
    nf: [f64; 3],
    nlen: f64,
    cot: [f64; 3],
    /// Squared length of the edge opposite each corner.
    sq: [f64; 3],
}

#[inline(always)]
fn face_geom(x: &[f64], f: &[u32; 3]) -> Option<FaceGeom> {
    let p = [load(x, f[0]), load(x, f[1]), load(x, f[2])];
    let nf = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    let nlen = dot(nf, nf).sqrt();
    if !(nlen > 0.0) {
        return None;
    }
    let mut cot = [0.0; 3];
    let mut sq = [0.0; 3];
    for i in 0..3 {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let u = sub(p[j], p[i]);
        let w = sub(p[k], p[i]);
        cot[i] = dot(u, w) / nlen;
        let d = sub(p[j], p[k]);
        sq[i] = dot(d, d);
    }
    Some(FaceGeom { p, nf, nlen, cot, sq })
}

/// First pass: cotangent vectors, normals and mixed areas at every vertex.
fn accumulate(model: &EnergyModel, x: &[f64], acc: &mut Accumulators) {
    acc.reset(model.topology.vertex_count);
    for f in &model.topology.faces {
        let Some(g) = face_geom(x, f) else { continue };
        let areas = super::mixed_areas_from(g.cot, g.sq, 0.5 * g.nlen);
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let t = scale(sub(g.p[j], g.p[k]), g.cot[i]);
            axpy(&mut acc.s[f[j] as usize], 1.0, t);
            axpy(&mut acc.s[f[k] as usize], -1.0, t);
            axpy(&mut acc.n[f[i] as usize], 1.0, g.nf);
            acc.area[f[i] as usize] += areas[i];
        }
    }
}

/// Current mean curvature `H_v` (0 at boundary vertices) and mixed Voronoi area `A_v` of every vertex.
pub fn curvature_and_area(model: &EnergyModel, x: &[f64], acc: &mut Accumulators) -> (Vec<f64>, Vec<f64>) {
    accumulate(model, x, acc);
    let h = (0..model.topology.vertex_count)
        .map(|v| {
            let nn = dot(acc.n[v], acc.n[v]).sqrt();
            if model.topology.boundary[v] || !(acc.area[v] > 0.0) || !(nn > 0.0) {
                0.0
            } else {
                dot(acc.s[v], acc.n[v]) / (nn * 4.0 * acc.area[v])
            }
        })
        .collect();
    (h, acc.area.clone())
}

/// `E_bending` at pose `x`; adds `∂E/∂x` into `grad` when given.
pub fn energy(model: &EnergyModel, x: &[f64], grad: Option<&mut [f64]>, acc: &mut Accumulators) -> f64 {
    let kb = model.stiffness.k_bend;
    if kb == 0.0 {
        return 0.0;
    }
    accumulate(model, x, acc);
    let mut total = 0.0;
    for v in 0..model.topology.vertex_count {
        let nn = dot(acc.n[v], acc.n[v]).sqrt();
        let a = acc.area[v];
        if model.topology.boundary[v] || !(a > 0.0) || !(nn > 0.0) {
            continue;
        }
        let nhat = scale(acc.n[v], 1.0 / nn);
        let s = dot(acc.s[v], nhat);
        let h = s / (4.0 * a);
        let diff = h - model.rest_curv[v];
        let abar = model.rest_vertex_area[v];
        total += kb * abar * diff * diff;
        let c = 2.0 * kb * abar * diff;
        acc.gs[v] = scale(nhat, c / (4.0 * a));
        let tangential = sub(acc.s[v], scale(nhat, s));
        acc.gn[v] = scale(tangential, c / (4.0 * a * nn));
        acc.ga[v] = -c * h / a;
    }
    let Some(grad) = grad else { return total };
    for f in &model.topology.faces {
        let Some(g) = face_geom(x, f) else { continue };
        let idx = [f[0] as usize, f[1] as usize, f[2] as usize];
        let mut gp = [[0.0; 3]; 3];
        let mut gcot = [0.0; 3];
        let mut gnf = [0.0; 3];
        for i in 0..3 {
            axpy(&mut gnf, 1.0, acc.gn[idx[i]]);
        }
        // Cotangent vectors: corner i puts cot_i (p_j − p_k) into S_j and its negative into S_k.
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let d = sub(acc.gs[idx[j]], acc.gs[idx[k]]);
            axpy(&mut gp[j], g.cot[i], d);
            axpy(&mut gp[k], -g.cot[i], d);
            gcot[i] += dot(d, sub(g.p[j], g.p[k]));
        }
        // Mixed areas.
        let ga = [acc.ga[idx[0]], acc.ga[idx[1]], acc.ga[idx[2]]];
        let obtuse = g.cot.iter().any(|&c| c < 0.0);
        let nfhat = scale(g.nf, 1.0 / g.nlen);
        if obtuse {
            let mut gaf = 0.0;
            for i in 0..3 {
                gaf += if g.cot[i] < 0.0 { 0.5 } else { 0.25 } * ga[i];
            }
            axpy(&mut gnf, 0.5 * gaf, nfhat);
        } else {
            for i in 0..3 {
                let (j, k) = ((i + 1) % 3, (i + 2) % 3);
                // A_i = (|p_i − p_j|² cot_k + |p_i − p_k|² cot_j) / 8.
                gcot[k] += ga[i] * g.sq[k] / 8.0;
                gcot[j] += ga[i] * g.sq[j] / 8.0;
                let dij = scale(sub(g.p[i], g.p[j]), ga[i] * g.cot[k] / 4.0);
                let dik = scale(sub(g.p[i], g.p[k]), ga[i] * g.cot[j] / 4.0);
                axpy(&mut gp[i], 1.0, dij);
                axpy(&mut gp[j], -1.0, dij);
                axpy(&mut gp[i], 1.0, dik);
                axpy(&mut gp[k], -1.0, dik);
            }
        }
        // cot_i = (u·w)/|N_f| with u = p_j − p_i, w = p_k − p_i.
        for i in 0..3 {
            if gcot[i] == 0.0 {
                continue;
            }
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let u = sub(g.p[j], g.p[i]);
            let w = sub(g.p[k], g.p[i]);
            let s = gcot[i] / g.nlen;
            axpy(&mut gp[j], s, w);
            axpy(&mut gp[k], s, u);
            axpy(&mut gp[i], -s, [u[0] + w[0], u[1] + w[1], u[2] + w[2]]);
            axpy(&mut gnf, -gcot[i] * g.cot[i] / g.nlen, nfhat);
        }
        // N_f = e1 × e2.
        let e1 = sub(g.p[1], g.p[0]);
        let e2 = sub(g.p[2], g.p[0]);
        let d1 = cross(e2, gnf);
        let d2 = cross(gnf, e1);
        axpy(&mut gp[1], 1.0, d1);
        axpy(&mut gp[2], 1.0, d2);
        axpy(&mut gp[0], -1.0, [d1[0] + d2[0], d1[1] + d2[1], d1[2] + d2[2]]);
        for i in 0..3 {
            add_to(grad, f[i], gp[i]);
        }
    }
    total
}
