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
        Self { anchor: x.to_vec(), force }
    }

    /// `E_pressure = −Σ (x − x̃)·F_N`; adds the gradient `−F_N` into `grad` when given.
    pub fn energy(&self, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let mut e = 0.0;
        for ((xi, ai), fi) in x.iter().zip(&self.anchor).zip(&self.force) {
            e -= (xi - ai) * fi;
        }
        if let Some(g) = grad {
            for (gi, fi) in g.iter_mut().zip(&self.force) {
                *gi -= fi;
            }
        }
        e
    }
}
