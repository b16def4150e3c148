//! Growth of the reference state (§2, §3.1): expansion tensors, activation in time, edge growth, plasticity.
//!
//! ## Conventions
//! * **Expansion tensor.** A growth region carries `(D1, D2, θ)`. `D1` and `D2` are *length stretch factors per
//!   unit time* along the two principal directions: `D1 = 2` doubles lengths along the first direction in one time
//!   unit. `θ` (radians) is the angle of the first principal direction from the vertex's tangent frame vector
//!   `t1`, turning toward `t2 = n̂ × t1`. With the length-stretch tensor `𝒰 = R(θ) diag(D1, D2) R(θ)ᵀ` (the paper's
//!   `𝒟` is `𝒰²`, §2), the expansion per unit time of a unit tangent direction `u` is taken in log-Euclidean form,
//!   `ln 𝒢(u) = uᵀ (ln 𝒰) u = ln D1 cos²φ + ln D2 sin²φ` (φ the angle of `u` from the first principal direction).
//!   It equals the paper's `𝒢_𝒟(u) = √(uᵀ 𝒟 u)` along the principal directions and for isotropic growth; off-axis it
//!   is the *rate* of which `√(uᵀ 𝒟 u)` is the finite stretch: integrated over sub-steps with the edge directions
//!   updated as the surface deforms, it reproduces exactly the uniform stretch `x ↦ 𝒰^t x`, where the literal
//!   formula would over-stretch diagonal edges at every sub-step and leave residual stress.
//! * **Tangent frames** (§3.1) are per-vertex unit vectors `t1` stored on the mesh, initialised by projecting a
//!   scene axis onto the tangent plane, and carried along with the surface: after every solve each `t1` is
//!   re-projected onto the new tangent plane and renormalised (a discrete parallel transport, no global (u, v)).
//! * **Kernel weight and composition.** A region gives each vertex a weight `w ∈ [0, ∞)`; the vertex's tensor is
//!   `𝒟_P = 𝒟^w` (eigenvalues `D^w`), so `w = 0` means no growth. Regions compose by adding log-rates: over a step
//!   `[t1, t2]` region `r` contributes `J_r ln 𝒢_r(e)` to `ln l̄_e`, with `J_r = ∫_{t1}^{t2} I_r(t) dt`.
//! * **Edge growth** (§3.1): `𝒢(e) = ½ (𝒢_{𝒟_{P1}}(u_1) + 𝒢_{𝒟_{P2}}(u_2))` where `u_i` is the edge direction
//!   projected on the tangent plane at tip `P_i`. Over a step the rest length becomes
//!   `l̄_e ← l̄_e · 𝒢(e)^{Δt·I}` (exactly `exp(Σ_r J_r ln 𝒢_r(e))`), which composes multiplicatively in time: one step of
//!   `Δt = 1` equals ten of `0.1` as long as the geometry is held.
//! * **Rest curvature** follows the local isotropic part of growth, `κ̄_v ← κ̄_v · (D1 D2)^{−w J / 2}`, so uniform
//!   isotropic growth by `g` scales `κ̄` by `1/g` and the free equilibrium is the shape scaled by `g`.

use serde::{Deserialize, Serialize};

use crate::energy::{cross, dot, scale, sub};

/// Expansion tensor parameters (conventions in the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tensor {
    /// Length stretch factor per unit time along the first principal direction (> 0).
    pub d1: f64,
    /// Length stretch factor per unit time along the second principal direction (> 0).
    pub d2: f64,
    /// Angle of the first principal direction from the tangent frame's `t1`, radians.
    pub theta: f64,
}

impl Tensor {
    /// Isotropic tensor `D1 = D2 = g`.
    pub fn isotropic(g: f64) -> Self {
        Self { d1: g, d2: g, theta: 0.0 }
    }

    /// `ln 𝒢` per unit time of unit tangent direction `(c, s)` (cosine and sine of its angle from `t1`) under
    /// `𝒰^w`: `w (ln D1 cos²φ + ln D2 sin²φ)`, φ measured from the first principal direction.
    #[inline]
    pub fn log_stretch(&self, c: f64, s: f64, w: f64) -> f64 {
        let (st, ct) = self.theta.sin_cos();
        let c1 = c * ct + s * st;
        let s1 = -c * st + s * ct;
        w * (self.d1.ln() * c1 * c1 + self.d2.ln() * s1 * s1)
    }

    /// Log of the isotropic part per unit time, `(ln D1 + ln D2)/2`.
    pub fn log_isotropic(&self) -> f64 {
        0.5 * (self.d1.ln() + self.d2.ln())
    }
}

/// Growth intensity over time, `I(t)` (§3, §4.1: "a constant and a duration", delayed start, keyframes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Activation {
    /// `I(t) = intensity` on `[start, start + duration)` (forever when `duration` is absent), 0 elsewhere.
    Constant {
        /// Start time (delayed start), default 0.
        #[serde(default)]
        start: f64,
        /// Duration; absent means no end.
        #[serde(default)]
        duration: Option<f64>,
        /// Level, default 1.
        #[serde(default = "one")]
        intensity: f64,
    },
    /// Piecewise-linear `I(t)` through `(t, I)` keyframes with increasing `t`; constant beyond the ends.
    Keyframes {
        /// `[t, I]` pairs.
        points: Vec<[f64; 2]>,
    },
}

fn one() -> f64 {
    1.0
}

impl Default for Activation {
    fn default() -> Self {
        Activation::Constant { start: 0.0, duration: None, intensity: 1.0 }
    }
}

impl Activation {
    /// Checks the parameters; the message says what is wrong.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Activation::Constant { start, duration, intensity } => {
                if !start.is_finite() || !intensity.is_finite() {
                    return Err("start and intensity must be finite".into());
                }
                if let Some(d) = duration
                    && !(d.is_finite() && *d >= 0.0)
                {
                    return Err(format!("duration must be ≥ 0, got {d}"));
                }
            }
            Activation::Keyframes { points } => {
                if points.is_empty() {
                    return Err("keyframes need at least one [t, I] point".into());
                }
                for (i, w) in points.windows(2).enumerate() {
                    if !(w[1][0] > w[0][0]) {
                        return Err(format!("keyframe times must increase (point {} after {})", i + 1, i));
                    }
                }
                if points.iter().flatten().any(|v| !v.is_finite()) {
                    return Err("keyframes must be finite numbers".into());
                }
            }
        }
        Ok(())
    }

    /// `I(t)`.
    pub fn intensity(&self, t: f64) -> f64 {
        match self {
            Activation::Constant { start, duration, intensity } => {
                let end = duration.map_or(f64::INFINITY, |d| start + d);
                if t >= *start && t < end { *intensity } else { 0.0 }
            }
            Activation::Keyframes { points } => {
                let first = points[0];
                let last = points[points.len() - 1];
                if t <= first[0] {
                    return first[1];
                }
                if t >= last[0] {
                    return last[1];
                }
                for w in points.windows(2) {
                    if t <= w[1][0] {
                        let u = (t - w[0][0]) / (w[1][0] - w[0][0]);
                        return w[0][1] + u * (w[1][1] - w[0][1]);
                    }
                }
                last[1]
            }
        }
    }

    /// `J = ∫_{t1}^{t2} I(t) dt`, exactly (the integrand is piecewise linear).
    pub fn integral(&self, t1: f64, t2: f64) -> f64 {
        if t2 <= t1 {
            return 0.0;
        }
        match self {
            Activation::Constant { start, duration, intensity } => {
                let end = duration.map_or(f64::INFINITY, |d| start + d);
                let a = t1.max(*start);
                let b = t2.min(end);
                if b > a { intensity * (b - a) } else { 0.0 }
            }
            Activation::Keyframes { points } => {
                // Breakpoints inside (t1, t2), then trapezoids (exact for a piecewise-linear integrand).
                let mut ts = vec![t1];
                ts.extend(points.iter().map(|p| p[0]).filter(|&t| t > t1 && t < t2));
                ts.push(t2);
                ts.windows(2).map(|w| 0.5 * (w[1] - w[0]) * (self.intensity(w[0]) + self.intensity(w[1]))).sum()
            }
        }
    }
}

/// Where a growth region acts, evaluated on each vertex's **material** coordinates (its position in the input
/// shape, carried through remeshing by interpolation), so a region stays attached to the same matter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Region {
    /// Weight 1 everywhere.
    Everywhere,
    /// Inside a ball; weight 1 inside, fading to 0 over `falloff` outside (smoothstep).
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius (> 0).
        radius: f64,
        /// Width of the smooth fade outside the ball, default 0 (hard edge).
        #[serde(default)]
        falloff: f64,
    },
    /// Inside an axis-aligned box; fade as for `Sphere`.
    Box {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
        /// Width of the smooth fade outside the box, default 0.
        #[serde(default)]
        falloff: f64,
    },
    /// Weight = `scale ×` a per-vertex property of the input mesh (e.g. a PLY vertex property).
    Property {
        /// Property name as in the input file.
        name: String,
        /// Multiplier, default 1.
        #[serde(default = "one")]
        scale: f64,
    },
}

impl Region {
    /// Weight at material point `p` given an outside distance `d` (0 inside) and a falloff width.
    fn fade(d: f64, falloff: f64) -> f64 {
        if d <= 0.0 {
            1.0
        } else if falloff <= 0.0 || d >= falloff {
            0.0
        } else {
            let u = 1.0 - d / falloff;
            u * u * (3.0 - 2.0 * u)
        }
    }

    /// Weight of a vertex with material position `p` and (for `Property`) property value `prop`.
    pub fn weight(&self, p: [f64; 3], prop: Option<f64>) -> f64 {
        match self {
            Region::Everywhere => 1.0,
            Region::Sphere { center, radius, falloff } => {
                let d = sub(p, *center);
                Self::fade(dot(d, d).sqrt() - radius, *falloff)
            }
            Region::Box { min, max, falloff } => {
                let mut q = 0.0;
                for k in 0..3 {
                    let o = (min[k] - p[k]).max(p[k] - max[k]).max(0.0);
                    q += o * o;
                }
                Self::fade(q.sqrt(), *falloff)
            }
            Region::Property { scale, .. } => scale * prop.unwrap_or(0.0),
        }
    }
}

/// One growth source: a region, a tensor and an activation.
#[derive(Clone, Debug, PartialEq)]
pub struct GrowthSource {
    /// Where.
    pub region: Region,
    /// How (per unit time).
    pub tensor: Tensor,
    /// When.
    pub activation: Activation,
}

/// Per-vertex inputs of the growth computation (compact arrays).
pub struct GrowthInputs<'a> {
    /// Current positions, `3N`.
    pub positions: &'a [f64],
    /// Unit vertex normals, `3N`.
    pub normals: &'a [f64],
    /// Tangent frame vectors `t1`, `3N`.
    pub frames: &'a [f64],
    /// Edge end points.
    pub edges: &'a [[u32; 2]],
    /// Weight of each source at each vertex: `weights[r][v]`.
    pub weights: &'a [Vec<f64>],
}

#[inline]
fn v3(a: &[f64], i: usize) -> [f64; 3] {
    [a[3 * i], a[3 * i + 1], a[3 * i + 2]]
}

/// `ln 𝒢` of edge direction `d` at vertex `v` for `tensor^w`.
#[inline]
fn tip_log_stretch(inp: &GrowthInputs<'_>, v: usize, d: [f64; 3], tensor: &Tensor, w: f64) -> f64 {
    if w == 0.0 {
        return 0.0;
    }
    let n = v3(inp.normals, v);
    let t1 = v3(inp.frames, v);
    let t2 = cross(n, t1);
    let (c, s) = (dot(d, t1), dot(d, t2));
    let len = (c * c + s * s).sqrt();
    if len > 0.0 {
        tensor.log_stretch(c / len, s / len, w)
    } else {
        // Edge along the normal: no tangent direction; use the mean of the principal stretches.
        0.5 * w * (tensor.d1.ln() + tensor.d2.ln())
    }
}

/// `ln 𝒢_r(e)` per edge for every source (the unit-time edge growth, before activation).
pub fn edge_log_rates(inp: &GrowthInputs<'_>, sources: &[GrowthSource]) -> Vec<Vec<f64>> {
    sources
        .iter()
        .enumerate()
        .map(|(r, src)| {
            let w = &inp.weights[r];
            inp.edges
                .iter()
                .map(|&[a, b]| {
                    let (a, b) = (a as usize, b as usize);
                    if w[a] == 0.0 && w[b] == 0.0 {
                        return 0.0;
                    }
                    let d = sub(v3(inp.positions, b), v3(inp.positions, a));
                    let ga = tip_log_stretch(inp, a, d, &src.tensor, w[a]).exp();
                    let gb = tip_log_stretch(inp, b, d, &src.tensor, w[b]).exp();
                    (0.5 * (ga + gb)).ln()
                })
                .collect()
        })
        .collect()
}

/// Applies growth over `[t1, t2]`: `l̄_e ← l̄_e exp(Σ_r J_r ln 𝒢_r(e))` and
/// `κ̄_v ← κ̄_v exp(−Σ_r J_r w_r(v) (ln D1 + ln D2)/2)`. Returns the largest `|Δ ln l̄_e|`.
pub fn apply(
    rates: &[Vec<f64>],
    sources: &[GrowthSource],
    weights: &[Vec<f64>],
    t1: f64,
    t2: f64,
    rest_len: &mut [f64],
    rest_curv: &mut [f64],
) -> f64 {
    let js: Vec<f64> = sources.iter().map(|s| s.activation.integral(t1, t2)).collect();
    let mut max_change: f64 = 0.0;
    for (e, l) in rest_len.iter_mut().enumerate() {
        let d: f64 = js.iter().zip(rates).map(|(j, r)| j * r[e]).sum();
        *l *= d.exp();
        max_change = max_change.max(d.abs());
    }
    for (v, k) in rest_curv.iter_mut().enumerate() {
        let d: f64 = js.iter().zip(sources).zip(weights).map(|((j, s), w)| j * w[v] * s.tensor.log_isotropic()).sum();
        *k *= (-d).exp();
    }
    max_change
}

/// The largest `|Δ ln l̄_e|` that growth over `[t1, t2]` would cause (used to choose the number of sub-steps).
pub fn max_log_change(rates: &[Vec<f64>], sources: &[GrowthSource], t1: f64, t2: f64) -> f64 {
    let js: Vec<f64> = sources.iter().map(|s| s.activation.integral(t1, t2)).collect();
    let n = rates.first().map_or(0, Vec::len);
    (0..n).map(|e| js.iter().zip(rates).map(|(j, r)| j * r[e]).sum::<f64>().abs()).fold(0.0, f64::max)
}

/// Isotropic log growth rate per unit time at time `t` of each vertex, `Σ_r I_r(t) w_r(v) (ln D1 + ln D2)/2`
/// (written to frames as the `growth_rate` property).
pub fn vertex_growth_rate(sources: &[GrowthSource], weights: &[Vec<f64>], t: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|v| {
            sources.iter().zip(weights).map(|(s, w)| s.activation.intensity(t) * w[v] * s.tensor.log_isotropic()).sum()
        })
        .collect()
}

/// Plasticity of §3.1 with threshold `α_plast` and rate `k_plast`: when `l̄_e < (1 − α) l_e`,
/// `l̄_e ← (1 − k) l̄_e + k (1 − α) l_e`; when `l̄_e > (1 + α) l_e`, `l̄_e ← (1 − k) l̄_e + k (1 + α) l_e`.
/// Returns the number of edges relaxed.
pub fn plasticity(alpha: f64, k: f64, current_len: &[f64], rest_len: &mut [f64]) -> usize {
    let mut n = 0;
    for (l_bar, &l) in rest_len.iter_mut().zip(current_len) {
        if *l_bar < (1.0 - alpha) * l {
            *l_bar = (1.0 - k) * *l_bar + k * (1.0 - alpha) * l;
            n += 1;
        } else if *l_bar > (1.0 + alpha) * l {
            *l_bar = (1.0 - k) * *l_bar + k * (1.0 + alpha) * l;
            n += 1;
        }
    }
    n
}

/// Initial tangent frame at a vertex with unit normal `n`: `axis` projected onto the tangent plane, or a
/// fallback axis when `axis` is nearly normal.
pub fn initial_frame(n: [f64; 3], axis: [f64; 3]) -> [f64; 3] {
    let fallbacks = [axis, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    for a in fallbacks {
        let t = sub(a, scale(n, dot(a, n)));
        let len = dot(t, t).sqrt();
        if len > 0.3 * dot(a, a).sqrt() {
            return scale(t, 1.0 / len);
        }
    }
    [1.0, 0.0, 0.0]
}

/// Carries a frame vector to a new tangent plane with unit normal `n`: re-projects and renormalises
/// (falls back to [`initial_frame`] if `t1` became normal).
pub fn transport_frame(t1: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    let t = sub(t1, scale(n, dot(t1, n)));
    let len = dot(t, t).sqrt();
    if len > 1e-6 { scale(t, 1.0 / len) } else { initial_frame(n, [1.0, 0.0, 0.0]) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyframe_integral_is_exact_and_additive() {
        let a = Activation::Keyframes { points: vec![[0.0, 0.0], [1.0, 2.0], [3.0, 0.0]] };
        assert!((a.integral(0.0, 3.0) - 3.0).abs() < 1e-14);
        let parts: f64 = (0..30).map(|i| a.integral(i as f64 * 0.1, (i + 1) as f64 * 0.1)).sum();
        assert!((parts - 3.0).abs() < 1e-13);
        // [0.5, 1]: I from 1 to 2 (mean 1.5) over 0.5; [1, 2]: I from 2 to 1 (mean 1.5) over 1.
        assert!((a.integral(0.5, 2.0) - (0.5 * 1.5 + 1.0 * 1.5)).abs() < 1e-14);
    }

    #[test]
    fn constant_activation_with_delay_and_duration() {
        let a = Activation::Constant { start: 1.0, duration: Some(2.0), intensity: 0.5 };
        assert_eq!(a.intensity(0.5), 0.0);
        assert_eq!(a.intensity(1.5), 0.5);
        assert_eq!(a.intensity(3.0), 0.0);
        assert!((a.integral(0.0, 10.0) - 1.0).abs() < 1e-15);
        assert!((a.integral(2.5, 3.5) - 0.25).abs() < 1e-15);
    }

    #[test]
    fn plasticity_rule_arithmetic() {
        let current = [1.0, 1.0, 1.0];
        let mut rest = [0.8, 1.2, 1.05];
        let n = plasticity(0.1, 0.5, &current, &mut rest);
        assert_eq!(n, 2);
        // 0.8 < 0.9: 0.5·0.8 + 0.5·0.9 = 0.85.
        assert!((rest[0] - 0.85).abs() < 1e-15);
        // 1.2 > 1.1: 0.5·1.2 + 0.5·1.1 = 1.15.
        assert!((rest[1] - 1.15).abs() < 1e-15);
        // Within the threshold: untouched.
        assert_eq!(rest[2], 1.05);
        // k = 1 snaps to the threshold.
        let mut rest = [0.5];
        plasticity(0.2, 1.0, &[1.0], &mut rest);
        assert!((rest[0] - 0.8).abs() < 1e-15);
    }

    #[test]
    fn tensor_stretch_along_principal_directions() {
        let t = Tensor { d1: 2.0, d2: 1.5, theta: 0.3 };
        let (s, c) = 0.3f64.sin_cos();
        assert!((t.log_stretch(c, s, 1.0) - 2f64.ln()).abs() < 1e-14);
        let (s2, c2) = (0.3f64 + std::f64::consts::FRAC_PI_2).sin_cos();
        assert!((t.log_stretch(c2, s2, 1.0) - 1.5f64.ln()).abs() < 1e-14);
        // Weight scales log-rates: 𝒟^w along a principal direction gives D^w.
        assert!((t.log_stretch(c, s, 0.25) - 0.25 * 2f64.ln()).abs() < 1e-14);
        assert_eq!(t.log_stretch(c, s, 0.0), 0.0);
    }

    #[test]
    fn smooth_region_fades() {
        let r = Region::Sphere { center: [0.0; 3], radius: 1.0, falloff: 0.5 };
        assert_eq!(r.weight([0.5, 0.0, 0.0], None), 1.0);
        assert_eq!(r.weight([2.0, 0.0, 0.0], None), 0.0);
        let w = r.weight([1.25, 0.0, 0.0], None);
        assert!((w - 0.5).abs() < 1e-12);
    }
}
