//! Membrane energy (§3.2): constant-strain triangles with St Venant–Kirchhoff (Hooke's law on Green strain).
//!
//! For a triangle with corners `x0, x1, x2`, edge vectors `e1 = x1 − x0`, `e2 = x2 − x0` give the current metric
//! `a = [[e1·e1, e1·e2], [e1·e2, e2·e2]]`; the rest metric `ā` comes from the rest lengths
//! ([`super::RestTriangle`]). Green strain `ε = ½(ā⁻¹a − I)`, energy density
//! `W = λ/2 (tr ε)² + μ tr(ε²)`, and `E_membrane = Σ_t k_t Ā_t W_t` (the paper's `Ā_t · ½ σ:ε`), where the
//! multiplier `k_t` is the face stiffness times the mean rigidity of its corners ([`EnergyModel::rigidity`]).
//!
//! Gradient: `P = ∂W/∂a = (λ tr ε / 2) ā⁻¹ + (μ/2)(ā⁻¹ a ā⁻¹ − ā⁻¹)`, then
//! `∂W/∂e1 = 2(P11 e1 + P12 e2)`, `∂W/∂e2 = 2(P12 e1 + P22 e2)` and `∂W/∂x0 = −∂W/∂e1 − ∂W/∂e2`; the kernel
//! returns it with respect to the edges, which the assembler maps to the corners together with the bending term's.

use super::lanes::Real;
use super::{EdgeGrad, EnergyModel, RestTriangle, dot, sub};

/// Strain invariants and energy density of one triangle at the current pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleStrain {
    /// `tr ε`.
    pub trace: f64,
    /// `tr ε²`.
    pub trace_sq: f64,
    /// Energy density `W` per unit rest area.
    pub density: f64,
    /// Frobenius norm of the mixed second Piola–Kirchhoff stress `S = λ tr ε I + 2μ ε`:
    /// `|S| = √(2λ² (tr ε)² + 4λμ (tr ε)² + 4μ² tr ε²)` (force per length).
    pub stress_norm: f64,
    /// `tr S = 2(λ + μ) tr ε` (negative under compression).
    pub stress_trace: f64,
}

#[inline(always)]
fn current_metric(x0: [f64; 3], x1: [f64; 3], x2: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let e1 = sub(x1, x0);
    let e2 = sub(x2, x0);
    (e1, e2, [dot(e1, e1), dot(e1, e2), dot(e2, e2)])
}

/// `(tr ε, tr ε², B = ā⁻¹ a)` for rest inverse metric `inv` and current metric `a` (both `[11, 12, 22]`).
#[inline(always)]
fn invariants<T: Real>(inv: [T; 3], a: [T; 3]) -> (T, T, [T; 4]) {
    let c = T::splat;
    // B = ā⁻¹ a, a general 2×2 matrix [b11, b12, b21, b22].
    let b11 = inv[0] * a[0] + inv[1] * a[1];
    let b12 = inv[0] * a[1] + inv[1] * a[2];
    let b21 = inv[1] * a[0] + inv[2] * a[1];
    let b22 = inv[1] * a[1] + inv[2] * a[2];
    let tr_b = b11 + b22;
    let tr_b2 = b11 * b11 + c(2.0) * b12 * b21 + b22 * b22;
    let tr_e = c(0.5) * (tr_b - c(2.0));
    let tr_e2 = c(0.25) * (tr_b2 - c(2.0) * tr_b + c(2.0));
    (tr_e, tr_e2, [b11, b12, b21, b22])
}

/// Strain measures of one triangle (used for output properties and the pressure load).
pub fn triangle_strain(
    rest: &RestTriangle,
    lambda: f64,
    mu: f64,
    x0: [f64; 3],
    x1: [f64; 3],
    x2: [f64; 3],
) -> TriangleStrain {
    let (_, _, a) = current_metric(x0, x1, x2);
    let (tr, tr2, _) = invariants(rest.metric_inv, a);
    let density = 0.5 * lambda * tr * tr + mu * tr2;
    // tr(S²) = tr((λ tr ε I + 2μ ε)²) = 2λ²(tr ε)² + 4λμ(tr ε)² + 4μ² tr ε².
    let s2 = 2.0 * lambda * lambda * tr * tr + 4.0 * lambda * mu * tr * tr + 4.0 * mu * mu * tr2;
    TriangleStrain {
        trace: tr,
        trace_sq: tr2,
        density,
        stress_norm: s2.max(0.0).sqrt(),
        stress_trace: 2.0 * (lambda + mu) * tr,
    }
}

/// Energy `Ā_t k_t W_t` of one triangle with rest inverse metric `inv`, rest area `area`, stiffness multiplier `k`
/// and current metric `a` (one face, or four in lanes: [`Real`]).
#[inline(always)]
pub(crate) fn face_energy<T: Real>(inv: [T; 3], area: T, k: T, lambda: f64, mu: f64, a: [T; 3]) -> T {
    let (tr, tr2, _) = invariants(inv, a);
    area * k * (T::splat(0.5 * lambda) * tr * tr + T::splat(mu) * tr2)
}

/// [`face_energy`], adding its gradient with respect to the edges `E_1 = e2`, `E_2 = −e1` into `eg`.
#[inline(always)]
pub(crate) fn face_energy_grad<T: Real>(
    inv: [T; 3],
    area: T,
    k: T,
    lambda: f64,
    mu: f64,
    a: [T; 3],
    eg: &mut EdgeGrad<T>,
) -> T {
    let (tr, tr2, b) = invariants(inv, a);
    let w = area * k;
    // ā⁻¹ a ā⁻¹ = B ā⁻¹ (symmetric).
    let q11 = b[0] * inv[0] + b[1] * inv[1];
    let q12 = b[0] * inv[1] + b[1] * inv[2];
    let q22 = b[2] * inv[1] + b[3] * inv[2];
    let c1 = T::splat(0.5 * lambda) * tr;
    let c2 = T::splat(0.5 * mu);
    let p11 = c1 * inv[0] + c2 * (q11 - inv[0]);
    let p12 = c1 * inv[1] + c2 * (q12 - inv[1]);
    let p22 = c1 * inv[2] + c2 * (q22 - inv[2]);
    // ∂E/∂e1 = 2w(P11 e1 + P12 e2), ∂E/∂e2 = 2w(P12 e1 + P22 e2), with e1 = −E_2 and e2 = E_1.
    let s = T::splat(2.0) * w;
    eg.a[0] += s * p22;
    eg.a[1] -= s * p12;
    eg.a[2] += s * p11;
    w * (T::splat(0.5 * lambda) * tr * tr + T::splat(mu) * tr2)
}

/// `E_membrane` at pose `x`; adds `∂E/∂x` into `grad` when given.
pub fn energy(model: &EnergyModel, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
    match grad {
        Some(g) => model.backward::<true, false>(x, &[], g, None),
        None => model.forward::<true, false>(x, &mut [], None),
    }
}
