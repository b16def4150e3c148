//! Growing tools anchored on the surface (§4): hot spots (0D, §4.1) and hot curves (1D, §4.2).
//!
//! ## Anchors
//! "Spots and curves control points are located precisely on the mesh by relying on their barycentric
//! coordinates within faces (and updating this data during remeshings)" (§4). An [`Anchor`] is a
//! [`SurfacePoint`] (face + barycentric coordinates) plus the **material point** it marks, i.e. its position in
//! the input shape. Between remeshings the barycentric coordinates are fixed, so the anchor is carried by the
//! deforming surface; after a remeshing it is re-found as the closest point to its material point in the mesh's
//! material embedding (the material-coordinate column, interpolated through every split and collapse), so it
//! stays on the same matter without drifting.
//!
//! ## Tool contributions
//! Each tool adds `J w (ln D1 d1 d1ᵀ + ln D2 d2 d2ᵀ)` to the sub-step's [`LogGrowth`] field at the vertices within
//! its radius `r`, with `w = kernel(d / r)` ([`Kernel`]), `d` the current Euclidean distance from the vertex to
//! the tool, and `J = ∫ I(t) dt` over the sub-step. Tools compose by adding log-rates ([`crate::growth`]).
//! * **Hot spot** (§4.1): the spot's tensor is built in its own frame, `ln D1 d1 d1ᵀ + ln D2 d2 d2ᵀ + ½ (ln D1 +
//!   ln D2) n nᵀ` with `d1` the spot's frame rotated by `θ(t) = θ + twist_rate · t` about the anchor's normal `n`
//!   and `d2 = n × d1`, and each vertex takes its restriction to its own tangent plane (so the sides of a grown
//!   branch, whose tangent planes contain `n`, keep growing along the branch). A spot can split once into `k` children placed at
//!   `spread · r` around it (branching).
//! * **Hot curve** (§4.2): a polyline or Catmull-Rom spline through anchored control points, with `T` the curve's
//!   tangent `T` at the closest point: the tensor `ln D_T T Tᵀ + ln D_N (I − T Tᵀ)` restricted to each vertex's
//!   tangent plane (`D_T` along the curve, `D_N` across it). Values are
//!   given per control point and interpolated along the curve; `I(u)` along the normalised arc length `u`
//!   modulates the weight; the activation runs in local time `τ = (t − t0(u)) · pace(u)` over the normalised
//!   range `[0, 1)` when a pace is given (else in absolute time shifted by `t0(u)`). With the normalisation on,
//!   `D_T = 1 + λ (D_N − 1) r_e γ` with `γ` the curve's curvature and `r_e = ∫₀^r w(x/r) dx = r ∫₀¹ w` the effective
//!   radius. (The paper prints `r_e = r / ∫₀^r w(x)`; that has no unit of length, while `r_e γ` must be
//!   dimensionless. The form used here follows from the flat annulus: radial growth of a band of kernel `w`
//!   displaces its centre line by `(D_N − 1) ∫₀^r w`, and staying planar needs a tangential stretch of that
//!   displacement times `γ`.)

use serde::{Deserialize, Serialize};

use crate::energy::{cross, dot, load, scale, sub};
use crate::growth::{Activation, GrowthGeometry, LogGrowth, Tensor};
use crate::kernel::Kernel;

/// A point on a triangle of the (compact) mesh: face index and barycentric coordinates of its three corners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Face index.
    pub face: usize,
    /// Barycentric coordinates (non-negative, summing to 1) of the face's corners in order.
    pub bary: [f64; 3],
}

impl SurfacePoint {
    /// The point for per-vertex coordinates `coords` (flat `3N`).
    pub fn eval(&self, coords: &[f64], faces: &[[u32; 3]]) -> [f64; 3] {
        let f = faces[self.face];
        let mut p = [0.0; 3];
        for (c, &b) in f.iter().zip(&self.bary) {
            let k = 3 * *c as usize;
            for i in 0..3 {
                p[i] += b * coords[k + i];
            }
        }
        p
    }
}

/// A surface anchor: where a tool sits now and the material point it marks (conventions in the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    /// Current face and barycentric coordinates.
    pub point: SurfacePoint,
    /// Position in the input shape (material coordinates), fixed for the anchor's life.
    pub material: [f64; 3],
}

impl Anchor {
    /// Anchors at the surface point closest to `p` (current positions `positions`), recording the material
    /// point there. `None` for a mesh without faces.
    pub fn closest(positions: &[f64], material: &[f64], faces: &[[u32; 3]], p: [f64; 3]) -> Option<Anchor> {
        let (point, _) = closest_point(positions, faces, p)?;
        Some(Anchor { point, material: point.eval(material, faces) })
    }

    /// Current position.
    pub fn position(&self, positions: &[f64], faces: &[[u32; 3]]) -> [f64; 3] {
        self.point.eval(positions, faces)
    }

    /// Unit normal of the anchor's face at the current positions (`[0, 0, 0]` for a degenerate face).
    pub fn normal(&self, positions: &[f64], faces: &[[u32; 3]]) -> [f64; 3] {
        face_normal(positions, faces[self.point.face])
    }

    /// Re-finds the anchor after a topology change: the closest point to its material point in the material
    /// embedding `material` (flat `3N`) of the new mesh.
    pub fn relocate(&mut self, material: &[f64], faces: &[[u32; 3]]) {
        if let Some((point, _)) = closest_point(material, faces, self.material) {
            self.point = point;
        }
    }
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn normalized(a: [f64; 3]) -> [f64; 3] {
    let l = norm(a);
    if l > 0.0 { scale(a, 1.0 / l) } else { [0.0; 3] }
}

fn face_normal(x: &[f64], f: [u32; 3]) -> [f64; 3] {
    let (a, b, c) = (load(x, f[0]), load(x, f[1]), load(x, f[2]));
    normalized(cross(sub(b, a), sub(c, a)))
}

/// Closest point to `p` on triangle `(a, b, c)` and its barycentric coordinates (Ericson, *Real-Time Collision
/// Detection*, §5.1.5, by Voronoi regions).
pub fn closest_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(ab, v)), [1.0 - v, v, 0.0]);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(ac, w)), [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), w)), [0.0, 1.0 - w, w]);
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        return (a, [1.0, 0.0, 0.0]);
    }
    let v = vb / denom;
    let w = vc / denom;
    (add(a, add(scale(ab, v), scale(ac, w))), [1.0 - v - w, v, w])
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The closest point to `p` on the triangles `faces` over coordinates `coords` (flat `3N`), with its squared
/// distance; ties go to the lowest face index (deterministic). `None` when there are no faces.
pub fn closest_point(coords: &[f64], faces: &[[u32; 3]], p: [f64; 3]) -> Option<(SurfacePoint, f64)> {
    let mut best: Option<(SurfacePoint, f64)> = None;
    for (i, f) in faces.iter().enumerate() {
        let (a, b, c) = (load(coords, f[0]), load(coords, f[1]), load(coords, f[2]));
        // Cheap reject: distance to the triangle's bounding sphere.
        if let Some((_, d2)) = best {
            let centre = scale(add(add(a, b), c), 1.0 / 3.0);
            let rad = norm(sub(a, centre)).max(norm(sub(b, centre))).max(norm(sub(c, centre)));
            let dc = norm(sub(p, centre)) - rad;
            if dc > 0.0 && dc * dc >= d2 {
                continue;
            }
        }
        let (q, bary) = closest_on_triangle(p, a, b, c);
        let d = sub(p, q);
        let d2 = dot(d, d);
        if best.is_none_or(|(_, bd)| d2 < bd) {
            best = Some((SurfacePoint { face: i, bary }, d2));
        }
    }
    best
}

/// The split of a hot spot into `count` children (§4.1 "splitting a spot into several spots within the radius
/// of influence"), which then grow on their own; with `rate` and `generations` it is the procedural rule of §4.1
/// and §5(g) ("apexes split at random"), L-system-like:
///
/// * a spot of generation `g < generations` may split once its window opens: at `time` for the spots placed at
///   the start (generation 0), `interval` after their birth for children;
/// * without `rate` it splits exactly then (at the first sub-step that starts at or after that time); with
///   `rate = λ` it splits at random afterwards, with probability `1 − e^{−λ Δt}` per sub-step of length `Δt`,
///   drawn from the simulation's seeded generator in handle order, so one seed gives one shape;
/// * children inherit the rule (and the leaf rule) with their generation `g + 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitRule {
    /// When the first split may happen (absolute time).
    pub time: f64,
    /// Random splitting rate per unit time once the window is open (absent: split exactly at the window).
    #[serde(default)]
    pub rate: Option<f64>,
    /// Number of generations that split (default 1: the spot splits, its children do not).
    #[serde(default = "one_gen")]
    pub generations: u32,
    /// For children: time from birth to their own window (default: `time`).
    #[serde(default)]
    pub interval: Option<f64>,
    /// Number of children `k` (≥ 2).
    pub count: u32,
    /// Distance of the children from the parent, as a fraction of its radius (default 0.5).
    #[serde(default = "half")]
    pub spread: f64,
    /// Children's radius as a fraction of the parent's (default 0.5).
    #[serde(default = "half")]
    pub child_radius: f64,
}

fn half() -> f64 {
    0.5
}

fn one_gen() -> u32 {
    1
}

/// A hot curve created automatically across a spot's apex (§4.2: "it is easy to create automatically such a small
/// curve from geometric parameters (e.g., the apex normal, or the vertical), so a procedural tool can generate and
/// trigger hot curves"): at `age` after the spot's birth, a straight curve of length `size` through the apex,
/// across the plane of the apex normal `n` and the `vertical` (direction `n × vertical`, or the spot's frame when
/// they are parallel), activated `delay` later for `duration`, sprouts a leaf.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeafRule {
    /// Spot age at which the curve is created.
    pub age: f64,
    /// Only spots of at least this generation sprout (default 0).
    #[serde(default)]
    pub min_generation: u32,
    /// Curve length.
    pub size: f64,
    /// The curve's radius of influence.
    pub radius: f64,
    /// `D_N` across the curve.
    pub d_n: f64,
    /// `D_T` along it (default 1).
    #[serde(default = "unit")]
    pub d_t: f64,
    /// Time from creation to activation (default 0).
    #[serde(default)]
    pub delay: f64,
    /// Activation duration (absent: no end).
    #[serde(default)]
    pub duration: Option<f64>,
    /// The reference vertical (default `[0, 1, 0]`).
    #[serde(default = "up")]
    pub vertical: [f64; 3],
}

fn unit() -> f64 {
    1.0
}

fn up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

impl LeafRule {
    /// The curve for a spot with apex `p`, normal `n` and frame `f`, created at time `t`.
    pub fn curve(&self, p: [f64; 3], n: [f64; 3], f: [f64; 3], t: f64) -> CurveSpec {
        let mut d = cross(n, self.vertical);
        if norm(d) < 1e-6 * norm(self.vertical).max(1e-300) {
            d = f;
        }
        let d = normalized(d);
        let h = 0.5 * self.size;
        CurveSpec {
            points: vec![add(p, scale(d, -h)), p, add(p, scale(d, h))],
            closed: false,
            smooth: true,
            radius: self.radius,
            kernel: Kernel::Smoothstep,
            d_t: PointValues::Uniform(self.d_t),
            d_n: PointValues::Uniform(self.d_n),
            intensity_along: None,
            activation: Activation::Constant { start: t + self.delay, duration: self.duration, intensity: 1.0 },
            time_offset: PointValues::Uniform(0.0),
            pace: None,
            normalize: None,
        }
    }

    /// Checks the values (`(key, message)`).
    pub fn check(&self) -> Result<(), (String, String)> {
        for (k, v) in
            [("age", self.age), ("size", self.size), ("radius", self.radius), ("d_n", self.d_n), ("d_t", self.d_t)]
        {
            if !(v.is_finite() && (v > 0.0 || (k == "age" && v >= 0.0))) {
                return Err((k.into(), format!("must be a positive number, got {v}")));
            }
        }
        if !(self.delay.is_finite() && self.delay >= 0.0) {
            return Err(("delay".into(), "must be ≥ 0".into()));
        }
        if self.vertical.iter().any(|v| !v.is_finite()) {
            return Err(("vertical".into(), "must be finite".into()));
        }
        Ok(())
    }
}

/// A hot spot (§4.1): growth parameters, radius of influence, kernel and activation, at a surface anchor.
#[derive(Clone, Debug, PartialEq)]
pub struct HotSpot {
    /// Where it sits.
    pub anchor: Anchor,
    /// `(D1, D2, θ)`, with `θ` measured from [`HotSpot::frame`].
    pub tensor: Tensor,
    /// Radius of influence `r` (current-space distance).
    pub radius: f64,
    /// Kernel `w(d / r)`.
    pub kernel: Kernel,
    /// `I(t)`, absolute time.
    pub activation: Activation,
    /// The spot's first axis: a unit tangent vector at the anchor, carried with the surface.
    pub frame: [f64; 3],
    /// Rotation rate of the frame about the anchor's normal, radians per unit time (§4.1 "rotating the frame
    /// over time"): the tensor's angle is `θ + twist_rate · t`.
    pub twist_rate: f64,
    /// Optional split into children.
    pub split: Option<SplitRule>,
    /// Optional leaf rule (an automatic hot curve across the apex).
    pub leaf: Option<LeafRule>,
    /// 0 for a spot placed by the user, parent's + 1 for a child.
    pub generation: u32,
    /// Birth time (the start for the spots placed at the start).
    pub born: f64,
    /// Whether the leaf rule has fired.
    pub leafed: bool,
}

impl HotSpot {
    /// The first principal direction at time `t` (world space, tangent at the anchor).
    pub fn direction(&self, positions: &[f64], faces: &[[u32; 3]], t: f64) -> [f64; 3] {
        let n = self.anchor.normal(positions, faces);
        let theta = self.tensor.theta + self.twist_rate * t;
        let (s, c) = theta.sin_cos();
        add(scale(self.frame, c), scale(cross(n, self.frame), s))
    }

    /// Adds the spot's growth over `[t1, t2]` to `field`.
    pub fn contribute(&self, geo: &GrowthGeometry<'_>, faces: &[[u32; 3]], t1: f64, t2: f64, field: &mut LogGrowth) {
        let j = self.activation.integral(t1, t2);
        if j == 0.0 {
            return;
        }
        let p = self.anchor.position(geo.positions, faces);
        let n = self.anchor.normal(geo.positions, faces);
        let d1 = self.direction(geo.positions, faces, 0.5 * (t1 + t2));
        let d2 = cross(n, d1);
        let (l1, l2) = (self.tensor.d1.ln(), self.tensor.d2.ln());
        // The spot's tensor in its own frame, with the mean rate along its normal so an isotropic spot is
        // isotropic in 3-D; each vertex takes its restriction to its tangent plane.
        let t = crate::growth::tensor3(&[(l1, d1), (l2, d2), (0.5 * (l1 + l2), n)]);
        for v in 0..geo.vertex_count() {
            let dist = norm(sub(geo.position(v), p));
            if dist >= self.radius {
                continue;
            }
            let w = j * self.kernel.weight(dist / self.radius);
            if w != 0.0 {
                field.add_tensor3(v, t.map(|c| w * c), geo.normal(v), geo.frame(v));
            }
        }
    }

    /// Re-projects the frame onto the anchor's current tangent plane (a discrete parallel transport).
    pub fn transport(&mut self, positions: &[f64], faces: &[[u32; 3]]) {
        let n = self.anchor.normal(positions, faces);
        self.frame = crate::growth::transport_frame(self.frame, n);
    }

    /// When this spot's split window opens (`None`: it does not split).
    pub fn split_window(&self) -> Option<f64> {
        let rule = self.split.as_ref()?;
        if self.generation >= rule.generations {
            return None;
        }
        Some(if self.generation == 0 { rule.time } else { self.born + rule.interval.unwrap_or(rule.time) })
    }

    /// The `k` children of a split at the current state: the parent's parameters with the radius scaled, placed
    /// at `spread · r` around the parent in its tangent plane (starting along the current direction) and
    /// projected onto the surface; they inherit the split and leaf rules one generation on, born at `t`.
    pub fn children(&self, positions: &[f64], material: &[f64], faces: &[[u32; 3]], t: f64) -> Vec<HotSpot> {
        let Some(rule) = &self.split else { return Vec::new() };
        let p = self.anchor.position(positions, faces);
        let n = self.anchor.normal(positions, faces);
        let d1 = self.direction(positions, faces, t);
        let d2 = cross(n, d1);
        let k = rule.count.max(1);
        (0..k)
            .filter_map(|i| {
                let a = std::f64::consts::TAU * i as f64 / k as f64;
                let off = add(scale(d1, a.cos()), scale(d2, a.sin()));
                let q = add(p, scale(off, rule.spread * self.radius));
                let anchor = Anchor::closest(positions, material, faces, q)?;
                let mut child = HotSpot {
                    anchor,
                    radius: self.radius * rule.child_radius,
                    generation: self.generation + 1,
                    born: t,
                    leafed: false,
                    ..self.clone()
                };
                child.transport(positions, faces);
                Some(child)
            })
            .collect()
    }
}

/// Per-control-point values of a hot curve, interpolated linearly along the curve; one value means uniform.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PointValues {
    /// The same value at every control point.
    Uniform(f64),
    /// One value per control point.
    PerPoint(Vec<f64>),
}

impl PointValues {
    /// Value at curve parameter `s` (control point index plus fraction; wraps for closed curves).
    pub fn at(&self, s: f64, closed: bool) -> f64 {
        match self {
            PointValues::Uniform(v) => *v,
            PointValues::PerPoint(v) => {
                let n = v.len();
                if n == 0 {
                    return 0.0;
                }
                let i = s.floor().max(0.0) as usize;
                let f = s - i as f64;
                let (a, b) = if closed { (v[i % n], v[(i + 1) % n]) } else { (v[i.min(n - 1)], v[(i + 1).min(n - 1)]) };
                a + f * (b - a)
            }
        }
    }

    /// Every value (for checks).
    pub fn values(&self) -> Vec<f64> {
        match self {
            PointValues::Uniform(v) => vec![*v],
            PointValues::PerPoint(v) => v.clone(),
        }
    }

    /// Length when per point.
    pub fn per_point_len(&self) -> Option<usize> {
        match self {
            PointValues::Uniform(_) => None,
            PointValues::PerPoint(v) => Some(v.len()),
        }
    }
}

/// A hot curve (§4.2): anchored control points, tangential and normal expansion, kernel, activation.
#[derive(Clone, Debug, PartialEq)]
pub struct HotCurve {
    /// Control points, in order.
    pub points: Vec<Anchor>,
    /// Whether the last point joins the first.
    pub closed: bool,
    /// Catmull-Rom spline through the points (else the polyline).
    pub smooth: bool,
    /// Radius of influence `r`.
    pub radius: f64,
    /// Kernel `w(d / r)`.
    pub kernel: Kernel,
    /// `D_T`, tangential stretch per unit time.
    pub d_t: PointValues,
    /// `D_N`, stretch per unit time across the curve, in the surface.
    pub d_n: PointValues,
    /// `I(u)`: piecewise-linear weight along the normalised arc length `u ∈ [0, 1]`, as `[u, I]` points.
    pub intensity_along: Option<Vec<[f64; 2]>>,
    /// Activation: over absolute time shifted by the time offset, or over the normalised local time when `pace`
    /// is given.
    pub activation: Activation,
    /// Local time offset `t0` per control point.
    pub time_offset: PointValues,
    /// Local time pace per control point (`None`: activation in absolute time).
    pub pace: Option<PointValues>,
    /// The normalisation's control factor `λ` (`None`: off; 1 makes a plane).
    pub normalize: Option<f64>,
}

/// A sampled hot curve: dense polyline with the per-sample curve parameter, normalised arc length and curvature.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CurveSamples {
    /// Sample positions.
    pub points: Vec<[f64; 3]>,
    /// Control-point parameter of each sample.
    pub param: Vec<f64>,
    /// Normalised arc length of each sample.
    pub u: Vec<f64>,
    /// Curvature `γ` at each sample (Menger curvature of the control polygon, interpolated).
    pub curvature: Vec<f64>,
}

const SAMPLES_PER_SEGMENT: usize = 8;

impl HotCurve {
    /// Current control point positions.
    pub fn control_positions(&self, positions: &[f64], faces: &[[u32; 3]]) -> Vec<[f64; 3]> {
        self.points.iter().map(|a| a.position(positions, faces)).collect()
    }

    /// Samples the curve through control points `cp`.
    pub fn sample(&self, cp: &[[f64; 3]]) -> CurveSamples {
        let n = cp.len();
        if n == 0 {
            return CurveSamples::default();
        }
        let segs = if self.closed { n } else { n - 1 };
        let get = |i: isize| -> [f64; 3] {
            if self.closed { cp[i.rem_euclid(n as isize) as usize] } else { cp[i.clamp(0, n as isize - 1) as usize] }
        };
        let per = if self.smooth { SAMPLES_PER_SEGMENT } else { 1 };
        let mut out = CurveSamples::default();
        for i in 0..segs {
            let (p0, p1, p2, p3) = (get(i as isize - 1), get(i as isize), get(i as isize + 1), get(i as isize + 2));
            for k in 0..per {
                let f = k as f64 / per as f64;
                let q = if self.smooth { catmull_rom(p0, p1, p2, p3, f) } else { add(p1, scale(sub(p2, p1), f)) };
                out.points.push(q);
                out.param.push(i as f64 + f);
            }
        }
        // End point (the first again for a closed curve, so the polyline closes).
        out.points.push(if self.closed { cp[0] } else { cp[n - 1] });
        out.param.push(segs as f64);
        let mut s = vec![0.0];
        for w in out.points.windows(2) {
            s.push(s[s.len() - 1] + norm(sub(w[1], w[0])));
        }
        let total = s[s.len() - 1];
        out.u = s.iter().map(|x| if total > 0.0 { x / total } else { 0.0 }).collect();
        // Menger curvature 4·area/(|a||b||c|) at the control points, interpolated along the parameter.
        let menger: Vec<f64> = (0..n)
            .map(|i| {
                if !self.closed && (i == 0 || i == n - 1) {
                    return f64::NAN;
                }
                let (a, b, c) = (get(i as isize - 1), get(i as isize), get(i as isize + 1));
                let cr = norm(cross(sub(b, a), sub(c, a)));
                let den = norm(sub(b, a)) * norm(sub(c, b)) * norm(sub(c, a));
                if den > 0.0 { 2.0 * cr / den } else { 0.0 }
            })
            .collect();
        let menger: Vec<f64> = (0..n)
            .map(|i| {
                if menger[i].is_nan() {
                    // Open ends take the nearest interior value (0 for a two-point segment).
                    let j = if i == 0 { 1 } else { n.saturating_sub(2) };
                    if n > 2 { menger[j] } else { 0.0 }
                } else {
                    menger[i]
                }
            })
            .collect();
        let gamma = PointValues::PerPoint(menger);
        out.curvature = out.param.iter().map(|&p| gamma.at(p, self.closed)).collect();
        out
    }

    /// Adds the curve's growth over `[t1, t2]` to `field`.
    pub fn contribute(&self, geo: &GrowthGeometry<'_>, faces: &[[u32; 3]], t1: f64, t2: f64, field: &mut LogGrowth) {
        let cp = self.control_positions(geo.positions, faces);
        let smp = self.sample(&cp);
        if smp.points.len() < 2 {
            return;
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &smp.points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] - self.radius);
                hi[k] = hi[k].max(p[k] + self.radius);
            }
        }
        let along = self.intensity_along.as_ref().map(|p| Activation::Keyframes { points: p.clone() });
        let r_e = self.radius * self.kernel.integral();
        for v in 0..geo.vertex_count() {
            let x = geo.position(v);
            if (0..3).any(|k| x[k] < lo[k] || x[k] > hi[k]) {
                continue;
            }
            // Closest point on the sampled polyline.
            let mut best = (f64::INFINITY, 0usize, 0.0);
            for (i, w) in smp.points.windows(2).enumerate() {
                let e = sub(w[1], w[0]);
                let ee = dot(e, e);
                let f = if ee > 0.0 { (dot(sub(x, w[0]), e) / ee).clamp(0.0, 1.0) } else { 0.0 };
                let q = add(w[0], scale(e, f));
                let d = norm(sub(x, q));
                if d < best.0 {
                    best = (d, i, f);
                }
            }
            let (dist, i, f) = best;
            if dist >= self.radius {
                continue;
            }
            let lerp = |a: &[f64]| a[i] + f * (a[i + 1] - a[i]);
            let s = lerp(&smp.param);
            let u = lerp(&smp.u);
            let mut w = self.kernel.weight(dist / self.radius);
            if let Some(a) = &along {
                w *= a.intensity(u);
            }
            if w == 0.0 {
                continue;
            }
            let t0 = self.time_offset.at(s, self.closed);
            let j = match &self.pace {
                None => self.activation.integral(t1 - t0, t2 - t0),
                Some(pace) => {
                    let p = pace.at(s, self.closed);
                    if p > 0.0 {
                        let tau1 = ((t1 - t0) * p).clamp(0.0, 1.0);
                        let tau2 = ((t2 - t0) * p).clamp(0.0, 1.0);
                        self.activation.integral(tau1, tau2) / p
                    } else {
                        0.0
                    }
                }
            };
            if j == 0.0 {
                continue;
            }
            let d_n = self.d_n.at(s, self.closed);
            let mut d_t = self.d_t.at(s, self.closed);
            if let Some(lambda) = self.normalize {
                let gamma = lerp(&smp.curvature);
                d_t = (1.0 + lambda * (d_n - 1.0) * r_e * gamma).max(1e-3);
            }
            // `D_T` along the tangent, `D_N` across it (in every direction normal to the curve), restricted to the
            // vertex's tangent plane.
            let tangent = normalized(sub(smp.points[i + 1], smp.points[i]));
            let (lt, ln) = (j * w * d_t.ln(), j * w * d_n.ln());
            let mut t = crate::growth::tensor3(&[(lt - ln, tangent)]);
            t[0] += ln;
            t[3] += ln;
            t[5] += ln;
            field.add_tensor3(v, t, geo.normal(v), geo.frame(v));
        }
    }
}

fn catmull_rom(p0: [f64; 3], p1: [f64; 3], p2: [f64; 3], p3: [f64; 3], t: f64) -> [f64; 3] {
    let t2 = t * t;
    let t3 = t2 * t;
    let mut q = [0.0; 3];
    for k in 0..3 {
        q[k] = 0.5
            * (2.0 * p1[k]
                + (p2[k] - p0[k]) * t
                + (2.0 * p0[k] - 5.0 * p1[k] + 4.0 * p2[k] - p3[k]) * t2
                + (3.0 * p1[k] - p0[k] - 3.0 * p2[k] + p3[k]) * t3);
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_on_triangle_regions() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let (q, w) = closest_on_triangle([0.25, 0.25, 1.0], a, b, c);
        assert!((q[0] - 0.25).abs() < 1e-15 && (q[1] - 0.25).abs() < 1e-15 && q[2] == 0.0);
        assert!((w[0] - 0.5).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
        let (q, w) = closest_on_triangle([-1.0, -1.0, 0.0], a, b, c);
        assert_eq!((q, w), (a, [1.0, 0.0, 0.0]));
        let (q, _) = closest_on_triangle([1.0, 1.0, 0.0], a, b, c);
        assert!((q[0] - 0.5).abs() < 1e-15 && (q[1] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn point_values_interpolate_and_wrap() {
        let v = PointValues::PerPoint(vec![1.0, 2.0, 4.0]);
        assert_eq!(v.at(0.5, false), 1.5);
        assert_eq!(v.at(1.5, false), 3.0);
        assert_eq!(v.at(2.0, false), 4.0);
        assert_eq!(v.at(2.5, true), 2.5);
        assert_eq!(PointValues::Uniform(3.0).at(7.3, true), 3.0);
    }

    #[test]
    fn sampled_circle_has_curvature_one_over_radius_and_unit_arc_length() {
        let r = 0.5;
        let cp: Vec<[f64; 3]> = (0..16)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 16.0;
                [r * a.cos(), 0.0, r * a.sin()]
            })
            .collect();
        let curve = HotCurve {
            points: Vec::new(),
            closed: true,
            smooth: true,
            radius: 0.1,
            kernel: Kernel::Smoothstep,
            d_t: PointValues::Uniform(1.0),
            d_n: PointValues::Uniform(1.0),
            intensity_along: None,
            activation: Activation::default(),
            time_offset: PointValues::Uniform(0.0),
            pace: None,
            normalize: None,
        };
        let s = curve.sample(&cp);
        assert_eq!(s.points.len(), 16 * SAMPLES_PER_SEGMENT + 1);
        assert_eq!(*s.u.last().unwrap(), 1.0);
        for (p, g) in s.points.iter().zip(&s.curvature) {
            assert!((norm(*p) - r).abs() < 2e-3 * r, "spline off the circle: {}", norm(*p));
            assert!((g - 1.0 / r).abs() < 0.01 / r, "curvature {g}");
        }
    }
}

/// Stable handle of a hot spot in a [`crate::Simulation`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SpotId(pub u32);

/// Stable handle of a hot curve in a [`crate::Simulation`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CurveId(pub u32);

fn one_values() -> PointValues {
    PointValues::Uniform(1.0)
}

fn zero_values() -> PointValues {
    PointValues::Uniform(0.0)
}

fn yes() -> bool {
    true
}

/// A hot spot as placed by a scene file or the API: a world position (projected onto the surface) and the
/// spot's parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotSpec {
    /// Where: the closest surface point to this position becomes the anchor.
    pub position: [f64; 3],
    /// Radius of influence `r` (> 0).
    pub radius: f64,
    /// Kernel (default smoothstep).
    #[serde(default)]
    pub kernel: Kernel,
    /// Isotropic shortcut `d1 = d2 = rate`.
    #[serde(default)]
    pub rate: Option<f64>,
    /// `D1`, stretch per unit time along the first direction.
    #[serde(default)]
    pub d1: Option<f64>,
    /// `D2` (default `d1`).
    #[serde(default)]
    pub d2: Option<f64>,
    /// `θ` from the spot's frame axis, degrees (default 0).
    #[serde(default)]
    pub angle_deg: f64,
    /// Axis projected on the anchor's tangent plane to make the spot's frame (default: the scene's frame axis).
    #[serde(default)]
    pub frame_axis: Option<[f64; 3]>,
    /// Frame rotation about the normal, degrees per unit time (default 0).
    #[serde(default)]
    pub twist_deg: f64,
    /// `I(t)` (default constant 1).
    #[serde(default)]
    pub activation: Activation,
    /// Optional split into children (and the procedural splitting rule).
    #[serde(default)]
    pub split: Option<SplitRule>,
    /// Optional automatic leaf curve.
    #[serde(default)]
    pub leaf: Option<LeafRule>,
}

impl SpotSpec {
    /// An isotropic spot of `rate` at `position` with radius `radius`, constant activation.
    pub fn isotropic(position: [f64; 3], radius: f64, rate: f64) -> Self {
        Self {
            position,
            radius,
            kernel: Kernel::default(),
            rate: Some(rate),
            d1: None,
            d2: None,
            angle_deg: 0.0,
            frame_axis: None,
            twist_deg: 0.0,
            activation: Activation::default(),
            split: None,
            leaf: None,
        }
    }

    /// Checks the values; errors are `(key, message)` with the key relative to the spot's table.
    pub fn check(&self) -> Result<(), (String, String)> {
        let e = |k: &str, m: String| Err((k.to_string(), m));
        if self.position.iter().any(|v| !v.is_finite()) {
            return e("position", "must be finite".into());
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return e("radius", format!("must be a positive number, got {}", self.radius));
        }
        Tensor::check_keys(self.rate, self.d1, self.d2, self.angle_deg)?;
        for (k, v) in [("angle_deg", self.angle_deg), ("twist_deg", self.twist_deg)] {
            if !v.is_finite() {
                return e(k, "must be finite".into());
            }
        }
        if let Some(a) = self.frame_axis
            && (a.iter().any(|v| !v.is_finite()) || a.iter().all(|v| *v == 0.0))
        {
            return e("frame_axis", "must be a non-zero finite vector".into());
        }
        self.activation.check().map_err(|m| ("activation".to_string(), m))?;
        if let Some(s) = &self.split {
            if !s.time.is_finite() {
                return e("split.time", "must be finite".into());
            }
            if s.count < 2 {
                return e("split.count", format!("must be at least 2, got {}", s.count));
            }
            if !(s.spread > 0.0 && s.spread <= 1.0) {
                return e("split.spread", format!("must be in (0, 1], got {}", s.spread));
            }
            if !(s.child_radius > 0.0 && s.child_radius <= 1.0) {
                return e("split.child_radius", format!("must be in (0, 1], got {}", s.child_radius));
            }
            if let Some(r) = s.rate
                && !(r.is_finite() && r > 0.0)
            {
                return e("split.rate", format!("must be a positive number, got {r}"));
            }
            if let Some(i) = s.interval
                && !(i.is_finite() && i >= 0.0)
            {
                return e("split.interval", format!("must be ≥ 0, got {i}"));
            }
            if s.generations > 12 {
                return e("split.generations", format!("at most 12 (k^g spots), got {}", s.generations));
            }
        }
        if let Some(l) = &self.leaf {
            l.check().map_err(|(k, m)| (format!("leaf.{k}"), m))?;
        }
        Ok(())
    }

    /// The tensor `(D1, D2, θ)`.
    pub fn tensor(&self) -> Tensor {
        Tensor::from_keys(self.rate, self.d1, self.d2, self.angle_deg)
    }
}

/// A hot curve as given by a scene file or the API: world positions of the control points (each projected onto
/// the surface) and the curve's parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// Control points (at least 2).
    pub points: Vec<[f64; 3]>,
    /// Closed loop (default false).
    #[serde(default)]
    pub closed: bool,
    /// Catmull-Rom spline through the points (default true) or the polyline.
    #[serde(default = "yes")]
    pub smooth: bool,
    /// Radius of influence `r` (> 0).
    pub radius: f64,
    /// Kernel (default smoothstep).
    #[serde(default)]
    pub kernel: Kernel,
    /// `D_T`: one value or one per control point (default 1).
    #[serde(default = "one_values")]
    pub d_t: PointValues,
    /// `D_N`: one value or one per control point.
    pub d_n: PointValues,
    /// `I(u)` along the normalised arc length, `[u, I]` points (default 1 everywhere).
    #[serde(default)]
    pub intensity_along: Option<Vec<[f64; 2]>>,
    /// Activation (default constant 1).
    #[serde(default)]
    pub activation: Activation,
    /// Local time offset: one value or one per control point (default 0).
    #[serde(default = "zero_values")]
    pub time_offset: PointValues,
    /// Local pace: one value or one per control point; when given the activation runs over the normalised time
    /// `τ = (t − t0) · pace ∈ [0, 1)`.
    #[serde(default)]
    pub pace: Option<PointValues>,
    /// Normalisation factor `λ` of §4.2 (absent: off; 1 keeps a plane).
    #[serde(default)]
    pub normalize: Option<f64>,
}

impl CurveSpec {
    /// Checks the values; errors are `(key, message)` with the key relative to the curve's table.
    pub fn check(&self) -> Result<(), (String, String)> {
        let e = |k: &str, m: String| Err((k.to_string(), m));
        let n = self.points.len();
        if n < 2 {
            return e("points", format!("a curve needs at least 2 control points, got {n}"));
        }
        if let Some(i) = self.points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return e("points", format!("point {i} is not finite"));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return e("radius", format!("must be a positive number, got {}", self.radius));
        }
        let mut lists =
            vec![("d_t", &self.d_t, true), ("d_n", &self.d_n, true), ("time_offset", &self.time_offset, false)];
        if let Some(p) = &self.pace {
            lists.push(("pace", p, false));
        }
        for (k, v, positive) in lists {
            if let Some(len) = v.per_point_len()
                && len != n
            {
                return e(k, format!("has {len} values for {n} control points"));
            }
            for x in v.values() {
                let ok = if positive { x.is_finite() && x > 0.0 } else { x.is_finite() && (k != "pace" || x >= 0.0) };
                if !ok {
                    return e(k, format!("value {x} is out of range"));
                }
            }
        }
        if let Some(pts) = &self.intensity_along {
            Activation::Keyframes { points: pts.clone() }.check().map_err(|m| ("intensity_along".to_string(), m))?;
        }
        if let Some(l) = self.normalize
            && !l.is_finite()
        {
            return e("normalize", "must be finite".into());
        }
        self.activation.check().map_err(|m| ("activation".to_string(), m))
    }
}
