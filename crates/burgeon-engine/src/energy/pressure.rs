//! Pressure energy (§3.2), the paper's adaptation of the normal stress `F_N` of Combaz & Neyret 2002:
//! `E_pressure = Σ_v Ā_v E^v_pressure` with `E^v_pressure = −(1/Ā_v)(v − ṽ)·F_N^v`, i.e.
//! `E_pressure = −Σ_v (x_v − x̃_v)·F_N^v`.
//!
//! **Our reading.** `x̃_v` is the vertex position at the start of the current solver sub-step, and `F_N^v` is
//! frozen for that sub-step (refreshed at the start of each one): the term is linear in `x`, so its gradient is
//! the constant `−F_N^v`. The force turns in-plane *compression* into a push along the normal, which makes a
//! compressed region buckle to a preferred side and sets how readily folds form:
//!
//! `F_N^v = p · s · n̂_v · Σ_{t∋v} (√Ā_t / 3) · max(0, −tr S_t)`
//!
//! where `p ≥ 0` is the dimensionless strength, `s = ±1` the preferred side (`+1` along the outward normal),
//! `n̂_v` the area-weighted vertex normal at `x̃`, and `tr S_t = 2(λ + μ) tr ε_t` the trace of the membrane stress
//! (force per length, negative in compression) of triangle `t`, so `F_N` is a force. With `p = 0` (the default)
//! the term vanishes. The mean of `F_N` over the vertices is subtracted, so the load has zero resultant: otherwise a
//! free surface would slide along the net force at no elastic cost and the sub-step's energy would be unbounded
//! below; compressed regions are pushed to the preferred side *relative to* the rest. It is not a conservative
//! elastic energy: it is not invariant under rigid motions and it
//! does not vanish at rest unless the surface is free of compression.
//!
//! **Saturating travel (optional, Burgeon's addition).** Linear in `x`, the load keeps doing work however far a
//! vertex travels along it within the sub-step. A free thin sheet bends almost isometrically, so nothing stops the
//! push: the first sub-step can fold a compressed sheet right over itself, and the minimiser's line searches fail
//! on an energy that falls without bound along the fold. With a travel length `L` (`[pressure] travel`) each
//! vertex's term becomes
//!
//! `E^v = −m_v φ(d_v)`,  `d_v = (x_v − x̃_v)·û_v`,  `φ(d) = d` for `d ≤ 0`,  `φ(d) = L tanh(d / L)` for `d > 0`,
//!
//! with `m_v = |F_N^v|` and `û_v = F_N^v / m_v`. For small travel it is the linear term (`φ(d) = d + O(d³)`: the
//! same value, force and zero curvature at the anchor, so `φ` is C²); the push `m_v sech²(d_v / L)` fades once the
//! vertex has moved about `L` along it, so one sub-step can gain at most `m_v L` from it. `φ` is concave, so
//! `E^v` is convex with the PSD Hessian `−m_v φ''(d_v) û_v û_vᵀ`: it bounds the energy below and keeps the
//! Newton matrix positive semi-definite. The next sub-step re-anchors the load, so a buckle still grows to its
//! side, at most about `L` per sub-step.

use super::{EnergyModel, dot, load};

/// Which side compressed regions are pushed to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Along the outward (face-orientation) normal.
    Outward,
    /// Against it.
    Inward,
}

/// The frozen load of one sub-step: anchor positions `x̃` and normal forces `F_N`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PressureLoad {
    /// `x̃`, the pose at the start of the sub-step (`3N`).
    pub anchor: Vec<f64>,
    /// `F_N` per vertex (`3N`).
    pub force: Vec<f64>,
    /// The travel length `L` after which a vertex's push fades (module docs); `None`: the linear term.
    pub travel: Option<f64>,
}

impl PressureLoad {
    /// Computes the load at pose `x` for strength `p` and side (formula in the module docs).
    pub fn compute(model: &EnergyModel, x: &[f64], strength: f64, side: Side) -> Self {
        let n = model.topology.vertex_count;
        let (lambda, mu) = (model.stiffness.lambda, model.stiffness.mu);
        let mut mag = vec![0.0; n];
        let mut normal = vec![[0.0; 3]; n];
        for (f, rest) in model.topology.faces.iter().zip(&model.rest_faces) {
            let (x0, x1, x2) = (load(x, f[0]), load(x, f[1]), load(x, f[2]));
            let s = super::membrane::triangle_strain(rest, lambda, mu, x0, x1, x2);
            let c = (-s.stress_trace).max(0.0) * rest.area.sqrt() / 3.0;
            let nf = super::cross(super::sub(x1, x0), super::sub(x2, x0));
            for &v in f {
                mag[v as usize] += c;
                super::axpy(&mut normal[v as usize], 1.0, nf);
            }
        }
        let sign = match side {
            Side::Outward => 1.0,
            Side::Inward => -1.0,
        };
        let mut force = vec![0.0; 3 * n];
        for v in 0..n {
            let len = dot(normal[v], normal[v]).sqrt();
            if len > 0.0 {
                let s = strength * sign * mag[v] / len;
                for k in 0..3 {
                    force[3 * v + k] = s * normal[v][k];
                }
            }
        }
        // A free surface could otherwise slide off along the net force with no elastic cost (the linear term
        // would be unbounded below): remove the mean so the load has zero resultant.
        if n > 0 {
            let mut mean = [0.0; 3];
            for f in force.chunks(3) {
                for k in 0..3 {
                    mean[k] += f[k] / n as f64;
                }
            }
            for f in force.chunks_mut(3) {
                for k in 0..3 {
                    f[k] -= mean[k];
                }
            }
        }
        Self { anchor: x.to_vec(), force, travel: None }
    }

    /// The same load with the saturating travel length `L > 0` (module docs); `None` keeps it linear.
    pub fn with_travel(mut self, travel: Option<f64>) -> Self {
        self.travel = travel;
        self
    }

    /// `E_pressure = −Σ_v m_v φ(d_v)` (module docs; `−Σ (x − x̃)·F_N` when linear); adds its gradient
    /// `−Σ_v m_v φ'(d_v) û_v` into `grad` when given (`−F_N` when linear).
    pub fn energy(&self, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let Some(l) = self.travel else {
            let mut e = 0.0;
            for ((xi, ai), fi) in x.iter().zip(&self.anchor).zip(&self.force) {
                e -= (xi - ai) * fi;
            }
            if let Some(g) = grad {
                for (gi, fi) in g.iter_mut().zip(&self.force) {
                    *gi -= fi;
                }
            }
            return e;
        };
        let mut e = 0.0;
        let mut grad = grad;
        for (v, f) in self.force.chunks_exact(3).enumerate() {
            let i = 3 * v;
            // With û = F/m: m φ(d) = m d = F·(x − x̃) while d ≤ 0, so only d > 0 needs m and û apart.
            let fd = (0..3).map(|k| (x[i + k] - self.anchor[i + k]) * f[k]).sum::<f64>();
            if fd <= 0.0 {
                e -= fd;
                if let Some(g) = grad.as_deref_mut() {
                    for k in 0..3 {
                        g[i + k] -= f[k];
                    }
                }
                continue;
            }
            let m = dot3(f, f).sqrt();
            let t = (fd / (m * l)).tanh();
            e -= m * l * t;
            if let Some(g) = grad.as_deref_mut() {
                // φ'(d) = sech²(d / L) = 1 − tanh²; the gradient is −m φ' û = −φ' F.
                let s = 1.0 - t * t;
                for k in 0..3 {
                    g[i + k] -= s * f[k];
                }
            }
        }
        e
    }

    /// The 3×3 Hessian block of vertex `v`'s term at pose `x`, packed symmetric `[xx, xy, xz, yy, yz, zz]` (as
    /// [`super::attach::c_entry`] reads it): `−m φ''(d) û ûᵀ`, positive semi-definite; zero for the linear load or
    /// while `d ≤ 0`. The term couples no two vertices.
    pub fn vertex_hessian(&self, x: &[f64], v: usize) -> [f64; 6] {
        let Some(l) = self.travel else { return [0.0; 6] };
        let i = 3 * v;
        let f = &self.force[i..i + 3];
        let fd = (0..3).map(|k| (x[i + k] - self.anchor[i + k]) * f[k]).sum::<f64>();
        if fd <= 0.0 {
            return [0.0; 6];
        }
        let m = dot3(f, f).sqrt();
        let t = (fd / (m * l)).tanh();
        // −m φ'' û ûᵀ with φ''(d) = −(2 / L) tanh sech², and û ûᵀ = F Fᵀ / m².
        let c = 2.0 * t * (1.0 - t * t) / (l * m);
        [c * f[0] * f[0], c * f[0] * f[1], c * f[0] * f[2], c * f[1] * f[1], c * f[1] * f[2], c * f[2] * f[2]]
    }
}

fn dot3(a: &[f64], b: &[f64]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
