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
//! * **Edge growth** (§3.1): with `u_i` the edge direction projected on the tangent plane at tip `P_i`, the edge's
//!   log-rate is the mean of the tips' log-rates, `ln 𝒢(e) = ½ (ln 𝒢_{𝒟_{P1}}(u_1) + ln 𝒢_{𝒟_{P2}}(u_2))`, the
//!   sub-step limit of the paper's `½ (𝒢_{P1} + 𝒢_{P2})` (see [`LogGrowth`]). Over a step
//!   `l̄_e ← l̄_e · exp(Σ_tools ½ (J_a ln 𝒢_a + J_b ln 𝒢_b))`, linear in the activation integrals `J`, so it composes
//!   multiplicatively in time: one step of `Δt = 1` equals ten of `0.1` as long as the geometry is held.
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

impl Tensor {
    /// The tensor a scene table gives: `rate` (isotropic, `d1 = d2 = rate`) or `d1` with `d2` (default `d1`), and
    /// `θ` in degrees. Check the keys first with [`Tensor::check_keys`].
    pub fn from_keys(rate: Option<f64>, d1: Option<f64>, d2: Option<f64>, angle_deg: f64) -> Self {
        let d1 = rate.or(d1).unwrap_or(1.0);
        let d2 = rate.or(d2).unwrap_or(d1);
        Tensor { d1, d2, theta: angle_deg.to_radians() }
    }

    /// Checks a scene table's tensor keys: `rate` or `d1`/`d2`, not both; at least one; all positive and finite.
    /// Errors are `(key, message)`.
    pub fn check_keys(
        rate: Option<f64>,
        d1: Option<f64>,
        d2: Option<f64>,
        angle_deg: f64,
    ) -> Result<(), (String, String)> {
        if rate.is_some() && (d1.is_some() || d2.is_some()) {
            return Err(("rate".into(), "give either `rate` or `d1`/`d2`, not both".into()));
        }
        if rate.is_none() && d1.is_none() {
            return Err(("d1".into(), "needs `rate` or `d1`".into()));
        }
        for (k, v) in [("rate", rate), ("d1", d1), ("d2", d2)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err((k.into(), format!("must be a positive number, got {v}")));
            }
        }
        if !angle_deg.is_finite() {
            return Err(("angle_deg".into(), "must be finite".into()));
        }
        Ok(())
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
    /// Exponential decay from `start`: `I(t) = intensity · e^{−rate (t − start)}` for `t ≥ start`, 0 before
    /// (a spot that fades out, §4.1).
    Decay {
        /// Start time, default 0.
        #[serde(default)]
        start: f64,
        /// Decay rate per unit time (≥ 0; the intensity halves every `ln 2 / rate`).
        rate: f64,
        /// Level at `start`, default 1.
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
            Activation::Decay { start, rate, intensity } => {
                if !start.is_finite() || !intensity.is_finite() {
                    return Err("start and intensity must be finite".into());
                }
                if !(rate.is_finite() && *rate >= 0.0) {
                    return Err(format!("decay rate must be ≥ 0, got {rate}"));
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

    /// Whether `I(t) < 0` somewhere: a negative level, decay intensity or keyframe value.
    pub fn has_negative_level(&self) -> bool {
        match self {
            Activation::Constant { intensity, .. } | Activation::Decay { intensity, .. } => *intensity < 0.0,
            Activation::Keyframes { points } => points.iter().any(|p| p[1] < 0.0),
        }
    }

    /// `I(t)`.
    pub fn intensity(&self, t: f64) -> f64 {
        match self {
            Activation::Constant { start, duration, intensity } => {
                let end = duration.map_or(f64::INFINITY, |d| start + d);
                if t >= *start && t < end { *intensity } else { 0.0 }
            }
            Activation::Decay { start, rate, intensity } => {
                if t >= *start {
                    intensity * (-rate * (t - start)).exp()
                } else {
                    0.0
                }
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
            Activation::Decay { start, rate, intensity } => {
                let a = t1.max(*start);
                if t2 <= a {
                    return 0.0;
                }
                let (ua, ub) = (a - start, t2 - start);
                if *rate == 0.0 {
                    intensity * (ub - ua)
                } else {
                    // ∫ e^{−k u} du = (e^{−k ua} − e^{−k ub}) / k, written with exp_m1 for small k·Δu.
                    intensity * (-rate * ua).exp() * -(-rate * (ub - ua)).exp_m1() / rate
                }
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
    /// Checks the values; errors are `(key, message)` relative to the region's table: a sphere's centre finite and
    /// radius positive, a box's corners finite with `min ≤ max`, a falloff `≥ 0`, a property's scale finite. (A
    /// region that selects nothing is not an error here: that depends on the shape.)
    pub fn check(&self) -> Result<(), (String, String)> {
        let e = |k: &str, m: String| Err((k.to_string(), m));
        let finite = |v: &[f64; 3]| v.iter().all(|c| c.is_finite());
        let falloff_ok = |f: f64| f.is_finite() && f >= 0.0;
        match self {
            Region::Everywhere => Ok(()),
            Region::Sphere { center, radius, falloff } => {
                if !finite(center) {
                    return e("center", format!("must be finite, got {center:?}"));
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return e("radius", format!("must be a positive number, got {radius}"));
                }
                if !falloff_ok(*falloff) {
                    return e("falloff", format!("must be ≥ 0, got {falloff}"));
                }
                Ok(())
            }
            Region::Box { min, max, falloff } => {
                if !finite(min) {
                    return e("min", format!("must be finite, got {min:?}"));
                }
                if !finite(max) {
                    return e("max", format!("must be finite, got {max:?}"));
                }
                if (0..3).any(|k| min[k] > max[k]) {
                    return e("min", "min must be ≤ max on every axis".into());
                }
                if !falloff_ok(*falloff) {
                    return e("falloff", format!("must be ≥ 0, got {falloff}"));
                }
                Ok(())
            }
            Region::Property { scale, .. } => {
                if scale.is_finite() {
                    Ok(())
                } else {
                    e("scale", format!("must be finite, got {scale}"))
                }
            }
        }
    }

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

/// Per-vertex integrated log-growth tensors over one sub-step `[t1, t2]`, each expressed in its vertex's tangent
/// frame `(t1, t2 = n̂ × t1)` as `[Lxx, Lxy, Lyy]`:
/// `L_v = Σ_tools J_v w_v (ln D1 d1 d1ᵀ + ln D2 d2 d2ᵀ)`, with `J_v = ∫ I dt` the tool's activation integral at the
/// vertex and `w_v` its kernel weight. Tools compose by adding log-rates, so the field is a plain sum.
///
/// The log-stretch of a unit tangent direction `u` at the vertex is `uᵀ L_v u`; edge `e = (a, b)` then changes
/// by `Δ ln l̄_e = ½ (u_aᵀ L_a u_a + u_bᵀ L_b u_b)` ([`edge_log_change`]): the geometric mean of the two tips'
/// stretches. This is the sub-step limit of the paper's arithmetic mean `𝒢(e) = ½(𝒢_{P1} + 𝒢_{P2})` (§3.1):
/// `ln ½(e^{Δt a} + e^{Δt b}) = Δt (a + b)/2 + O(Δt²)`, and being linear in `J` it integrates exactly in time
/// even when every vertex has its own activation (time offsets and paces, §4.2, §4.3).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogGrowth {
    /// `[Lxx, Lxy, Lyy]` per vertex in the vertex's `(t1, t2)` basis.
    pub l: Vec<[f64; 3]>,
}

impl LogGrowth {
    /// A zero field on `n` vertices.
    pub fn zeros(n: usize) -> Self {
        Self { l: vec![[0.0; 3]; n] }
    }

    /// Adds `l1 d1 d1ᵀ + l2 d2 d2ᵀ` at vertex `v` with the first principal direction at angle `phi` from `t1`
    /// (`l1`, `l2` already include `J · w`).
    #[inline]
    pub fn add_angle(&mut self, v: usize, l1: f64, l2: f64, phi: f64) {
        let (s, c) = phi.sin_cos();
        self.add_cs(v, l1, l2, c, s);
    }

    #[inline]
    fn add_cs(&mut self, v: usize, l1: f64, l2: f64, c: f64, s: f64) {
        let m = &mut self.l[v];
        m[0] += l1 * c * c + l2 * s * s;
        m[1] += (l1 - l2) * c * s;
        m[2] += l1 * s * s + l2 * c * c;
    }

    /// Adds `l1 d1 d1ᵀ + l2 d2 d2ᵀ` at vertex `v` with the first principal direction along world vector `d`
    /// projected onto the tangent plane of unit normal `n` with frame `t1`. A `d` along the normal gives an
    /// isotropic contribution `(l1 + l2)/2`.
    #[inline]
    pub fn add_dir(&mut self, v: usize, l1: f64, l2: f64, d: [f64; 3], n: [f64; 3], t1: [f64; 3]) {
        let t2 = cross(n, t1);
        let (c, s) = (dot(d, t1), dot(d, t2));
        let len = (c * c + s * s).sqrt();
        if len > 1e-12 * dot(d, d).sqrt() && len > 0.0 {
            self.add_cs(v, l1, l2, c / len, s / len);
        } else {
            let m = 0.5 * (l1 + l2);
            self.add_cs(v, m, m, 1.0, 0.0);
        }
    }

    /// Adds the restriction of a world-space symmetric tensor `t = [txx, txy, txz, tyy, tyz, tzz]` (already
    /// including `J · w`) to the tangent plane of vertex `v` (unit normal `n`, frame `t1`):
    /// `L += [t1ᵀ T t1, t1ᵀ T t2, t2ᵀ T t2]`. This is how a tool's own frame acts on a curved surface: a direction
    /// nearly normal to the vertex contributes little, smoothly, instead of a noisy projected direction.
    #[inline]
    pub fn add_tensor3(&mut self, v: usize, t: [f64; 6], n: [f64; 3], t1: [f64; 3]) {
        let t2 = cross(n, t1);
        let apply = |u: [f64; 3]| {
            [
                t[0] * u[0] + t[1] * u[1] + t[2] * u[2],
                t[1] * u[0] + t[3] * u[1] + t[4] * u[2],
                t[2] * u[0] + t[4] * u[1] + t[5] * u[2],
            ]
        };
        let (a1, a2) = (apply(t1), apply(t2));
        let m = &mut self.l[v];
        m[0] += dot(t1, a1);
        m[1] += dot(t1, a2);
        m[2] += dot(t2, a2);
    }

    /// `uᵀ L_v u` for the tangent components `(c, s)` of a unit direction.
    #[inline]
    pub fn log_stretch(&self, v: usize, c: f64, s: f64) -> f64 {
        let m = self.l[v];
        m[0] * c * c + 2.0 * m[1] * c * s + m[2] * s * s
    }

    /// Isotropic part `½ tr L_v` (the log of the local area growth's square root).
    #[inline]
    pub fn log_isotropic(&self, v: usize) -> f64 {
        0.5 * (self.l[v][0] + self.l[v][2])
    }
}

/// `Σ_i l_i d_i d_iᵀ` as `[xx, xy, xz, yy, yz, zz]` for unit vectors `d_i`.
pub fn tensor3(terms: &[(f64, [f64; 3])]) -> [f64; 6] {
    let mut t = [0.0; 6];
    for &(l, d) in terms {
        t[0] += l * d[0] * d[0];
        t[1] += l * d[0] * d[1];
        t[2] += l * d[0] * d[2];
        t[3] += l * d[1] * d[1];
        t[4] += l * d[1] * d[2];
        t[5] += l * d[2] * d[2];
    }
    t
}

/// Current geometry the growth of a sub-step is measured on (compact arrays).
pub struct GrowthGeometry<'a> {
    /// Current positions, `3N`.
    pub positions: &'a [f64],
    /// Unit vertex normals, `3N`.
    pub normals: &'a [f64],
    /// Tangent frame vectors `t1`, `3N`.
    pub frames: &'a [f64],
    /// Edge end points.
    pub edges: &'a [[u32; 2]],
}

#[inline]
fn v3(a: &[f64], i: usize) -> [f64; 3] {
    [a[3 * i], a[3 * i + 1], a[3 * i + 2]]
}

impl GrowthGeometry<'_> {
    /// Position of vertex `v`.
    #[inline]
    pub fn position(&self, v: usize) -> [f64; 3] {
        v3(self.positions, v)
    }
    /// Unit normal of vertex `v`.
    #[inline]
    pub fn normal(&self, v: usize) -> [f64; 3] {
        v3(self.normals, v)
    }
    /// Tangent frame `t1` of vertex `v`.
    #[inline]
    pub fn frame(&self, v: usize) -> [f64; 3] {
        v3(self.frames, v)
    }
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len() / 3
    }
}

/// `uᵀ L u` at vertex `v` for edge direction `d` projected on its tangent plane (isotropic part when `d` is normal).
#[inline]
fn tip_log_stretch(geo: &GrowthGeometry<'_>, field: &LogGrowth, v: usize, d: [f64; 3]) -> f64 {
    let n = geo.normal(v);
    let t1 = geo.frame(v);
    let t2 = cross(n, t1);
    let (c, s) = (dot(d, t1), dot(d, t2));
    let len = (c * c + s * s).sqrt();
    if len > 0.0 { field.log_stretch(v, c / len, s / len) } else { field.log_isotropic(v) }
}

/// `Δ ln l̄_e = ½ (u_aᵀ L_a u_a + u_bᵀ L_b u_b)` for every edge (conventions in [`LogGrowth`]).
pub fn edge_log_change(geo: &GrowthGeometry<'_>, field: &LogGrowth) -> Vec<f64> {
    geo.edges
        .iter()
        .map(|&[a, b]| {
            let (a, b) = (a as usize, b as usize);
            if field.l[a] == [0.0; 3] && field.l[b] == [0.0; 3] {
                return 0.0;
            }
            let d = sub(geo.position(b), geo.position(a));
            0.5 * (tip_log_stretch(geo, field, a, d) + tip_log_stretch(geo, field, b, d))
        })
        .collect()
}

/// Applies a sub-step's growth: `l̄_e ← l̄_e exp(Δ ln l̄_e)` and `κ̄_v ← κ̄_v exp(−½ tr L_v)` (rest curvature follows
/// the local isotropic growth, so uniform growth by `g` scales `κ̄` by `1/g`). Returns the largest `|Δ ln l̄_e|`.
pub fn apply_field(geo: &GrowthGeometry<'_>, field: &LogGrowth, rest_len: &mut [f64], rest_curv: &mut [f64]) -> f64 {
    let change = edge_log_change(geo, field);
    let mut max_change: f64 = 0.0;
    for (l, d) in rest_len.iter_mut().zip(&change) {
        *l *= d.exp();
        max_change = max_change.max(d.abs());
    }
    for (v, k) in rest_curv.iter_mut().enumerate() {
        *k *= (-field.log_isotropic(v)).exp();
    }
    max_change
}

/// Adds the contribution of region sources over `[t1, t2]` (weights `weights[r][v]` from the material
/// coordinates): `J_r w_r(v) ln 𝒰_r` with the tensor's `θ` measured from the vertex frame.
pub fn add_sources(field: &mut LogGrowth, sources: &[GrowthSource], weights: &[Vec<f64>], t1: f64, t2: f64) {
    for (src, w) in sources.iter().zip(weights) {
        let j = src.activation.integral(t1, t2);
        if j == 0.0 {
            continue;
        }
        let (l1, l2) = (src.tensor.d1.ln(), src.tensor.d2.ln());
        for (v, &wv) in w.iter().enumerate() {
            if wv != 0.0 {
                field.add_angle(v, j * wv * l1, j * wv * l2, src.tensor.theta);
            }
        }
    }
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
    fn decay_activation_integral_is_exact_and_additive() {
        let a = Activation::Decay { start: 1.0, rate: 0.7, intensity: 2.0 };
        assert_eq!(a.intensity(0.5), 0.0);
        assert!((a.intensity(2.0) - 2.0 * (-0.7f64).exp()).abs() < 1e-15);
        // ∫_1^∞ 2 e^{−0.7 (t−1)} dt = 2 / 0.7.
        assert!((a.integral(0.0, 200.0) - 2.0 / 0.7).abs() < 1e-12);
        let parts: f64 = (0..40).map(|i| a.integral(i as f64 * 0.1, (i + 1) as f64 * 0.1)).sum();
        assert!((parts - a.integral(0.0, 4.0)).abs() < 1e-14);
        let flat = Activation::Decay { start: 0.0, rate: 0.0, intensity: 1.5 };
        assert!((flat.integral(1.0, 3.0) - 3.0).abs() < 1e-15);
        assert!(Activation::Decay { start: 0.0, rate: -1.0, intensity: 1.0 }.check().is_err());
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
