//! Hot surfaces (§4.3): per-vertex painted growth and the brush strokes that paint it.
//!
//! "Growth parameters are defined […] by interactive painting (parameters are sampled at mesh vertices,
//! orientation is given by the mouse direction) […] we store a time offset `t0` and a time pace `dt` at each
//! painted vertex: […] the growth will apply while `(t − t0) dt < 1`" (§4.3). The pumpkin of figure 2(c) also
//! paints *rigid lines*, so a stiffness multiplier is painted too.
//!
//! Everything here is plain data and pure functions over vertex arrays (`positions`, unit `normals`), so the same
//! stroke gives the same bits from a scene file or from the API (the studio app), whatever the mesh structure.
//!
//! ## The layer
//! [`PaintLayer`] holds one entry per vertex: `ln D1`, `ln D2` (length stretch factors per unit time, as in
//! [`crate::growth`]; 0 = no growth), the first principal direction `d1` (a unit world-space tangent vector),
//! `t0`, `pace` and `rigidity`. Defaults: `ln D = 0`, `t0 = 0`, `pace = 0` (no end), `rigidity = 1`.
//! A vertex grows while `t ≥ t0` and `(t − t0)·pace < 1` ([`active_time`]).
//!
//! ## Brush semantics ([`apply_stroke`])
//! A [`Stroke`] is a polyline of brush centres `c_0 … c_{m−1}` with a radius `r`, a falloff kernel `w`
//! ([`crate::kernel::Kernel`]) and an opacity `s` (`strength`). A vertex at `x_v` takes
//!
//! `α_v = s · max_i w(dist(x_v, [c_i, c_{i+1}]) / r) = s · w(d_v / r)`,  `d_v = min_i dist(x_v, [c_i, c_{i+1}])`
//!
//! (the two forms agree because every kernel is non-increasing): the distance is to the polyline's *segments*, not
//! only its samples, so a fast stroke (samples further apart than `r`) leaves no gaps. A single sample is a dab
//! (`d_v = |x_v − c_0|`). The vertices with `α_v > 0` (exactly those with `d_v < r`) are the ones the stroke
//! changes; each painted channel is blended toward its target `T` by `α`:
//! * `ln D1 ← (1 − α) ln D1 + α ln T_D1`, same for `D2` (log space: blending growth factors geometrically);
//! * `rigidity`: in log space too, `ln k ← (1 − α) ln k + α ln T_k` (a multiplier: halfway between 1 and 4 is 2);
//! * `t0 ← (1 − α) t0 + α T_t0`, `pace ← (1 − α) pace + α T_pace` (linear).
//!
//! Channels whose target is `None` in [`PaintValues`] are left as they are.
//!
//! **Orientation** (`orient = true`, "orientation is given by the mouse direction"): the motion of the stroke
//! at the vertex is `m = c_{k+1} − c_k` for the segment `k` nearest to `x_v` (the lowest index on ties;
//! zero-length segments take the motion of the nearest earlier, else later, moving segment). It is projected onto
//! the vertex's tangent plane, `t = normalise(m − (m·n̂) n̂)`, and blended with the old direction `d` *as axes*:
//! `t ← −t` if `t·d < 0`, then `d ← normalise(P((1 − α) d + α t))` with `P = I − n̂ n̂ᵀ`. With `α = 1` the
//! direction is `±t` (to rounding). A dab (one sample) or a stroke that never moves paints no orientation, nor does a
//! motion along the normal.
//!
//! **Eraser** (`erase = true`): every channel is blended toward its default by `α` with the same formulas
//! (`ln D → 0`, `ln k → 0`, `t0 → 0`, `pace → 0`); `values` and `orient` are ignored and the direction is left as
//! is. With `α = 1` (a `constant` falloff at strength 1) the defaults are restored exactly: `(1 − 1)·x + 1·y = y`
//! in floating point.
//!
//! **Determinism**: vertices are visited in index order and nothing depends on hash-map order or threads, so the
//! same layer, positions and stroke give the same bits.

use serde::{Deserialize, Serialize};

use crate::energy::{cross, dot, scale, sub};
use crate::growth::Tensor;
use crate::kernel::Kernel;

/// Per-vertex painted growth of a hot surface (§4.3), plain data, one entry per vertex.
///
/// The integrator stores each field as a mesh vertex column; all vectors have the same length.
#[derive(Clone, Debug, PartialEq)]
pub struct PaintLayer {
    /// `ln D1` per unit time (0 = no growth); `D1` is a length stretch factor per unit time as in
    /// [`crate::growth`].
    pub log_d1: Vec<f64>,
    /// `ln D2` per unit time, along the second principal direction `d2 = n̂ × d1`.
    pub log_d2: Vec<f64>,
    /// First principal direction `d1`: a unit tangent vector in world space.
    pub dir: Vec<[f64; 3]>,
    /// Time offset `t0` (default 0): growth starts at `t = t0`.
    pub t0: Vec<f64>,
    /// Time pace `dt` (default 0 = no end): growth is active while `t ≥ t0` and `(t − t0)·pace < 1`.
    pub pace: Vec<f64>,
    /// Stiffness multiplier (default 1), for the pumpkin's painted rigid lines (figure 2(c)).
    pub rigidity: Vec<f64>,
}

/// Default of `ln D1`, `ln D2`: no growth.
pub const DEFAULT_LOG_D: f64 = 0.0;
/// Default time offset.
pub const DEFAULT_T0: f64 = 0.0;
/// Default pace: no end.
pub const DEFAULT_PACE: f64 = 0.0;
/// Default stiffness multiplier.
pub const DEFAULT_RIGIDITY: f64 = 1.0;

impl PaintLayer {
    /// A layer of `n` unpainted vertices (`ln D = 0`, `t0 = 0`, `pace = 0`, `rigidity = 1`) whose directions are
    /// `dirs` (typically the tangent frames `t1`; they only matter once growth is painted).
    ///
    /// # Panics
    /// If `dirs.len() != n` (a programming error: both come from the same mesh).
    pub fn new(n: usize, dirs: Vec<[f64; 3]>) -> Self {
        assert_eq!(dirs.len(), n, "PaintLayer::new: {} directions for {n} vertices", dirs.len());
        Self {
            log_d1: vec![DEFAULT_LOG_D; n],
            log_d2: vec![DEFAULT_LOG_D; n],
            dir: dirs,
            t0: vec![DEFAULT_T0; n],
            pace: vec![DEFAULT_PACE; n],
            rigidity: vec![DEFAULT_RIGIDITY; n],
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.log_d1.len()
    }

    /// Whether the layer has no vertices.
    pub fn is_empty(&self) -> bool {
        self.log_d1.is_empty()
    }

    /// Whether vertex `v` carries painted growth (`ln D1 ≠ 0` or `ln D2 ≠ 0`); the notion of "painted" that
    /// [`crate::interpolate::interpolate_region`] uses.
    pub fn is_painted(&self, v: usize) -> bool {
        self.log_d1[v] != 0.0 || self.log_d2[v] != 0.0
    }

    /// The expansion tensor of vertex `v` in the form [`crate::growth`] uses: `D1 = e^{ln D1}`, `D2 = e^{ln D2}`
    /// and `θ`, the angle of `d1` from the tangent frame vector `t1`, turning toward `t2 = n̂ × t1`
    /// (`θ = atan2(d1·t2, d1·t1)`).
    pub fn tensor(&self, v: usize, t1: [f64; 3], n: [f64; 3]) -> Tensor {
        let d = self.dir[v];
        let t2 = cross(n, t1);
        Tensor { d1: self.log_d1[v].exp(), d2: self.log_d2[v].exp(), theta: dot(d, t2).atan2(dot(d, t1)) }
    }
}

/// `∫_{t1}^{t2}` of a vertex's activation indicator: the length of `[t1, t2] ∩ [t0, t0 + 1/pace)`, with
/// `pace ≤ 0` meaning `[t0, ∞)` (§4.3: growth applies while `(t − t0)·dt < 1`). Zero when `t2 ≤ t1`.
pub fn active_time(t0: f64, pace: f64, t1: f64, t2: f64) -> f64 {
    let end = if pace > 0.0 { t0 + 1.0 / pace } else { f64::INFINITY };
    let a = t1.max(t0);
    let b = t2.min(end);
    if b > a { b - a } else { 0.0 }
}

fn one() -> f64 {
    1.0
}

/// What a stroke paints: the target of each channel, `None` to leave the channel alone (§4.3).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaintValues {
    /// Target `D1` (length stretch factor per unit time, > 0), blended in log space.
    pub d1: Option<f64>,
    /// Target `D2` (> 0), blended in log space.
    pub d2: Option<f64>,
    /// Target time offset `t0` (finite), blended linearly.
    pub t0: Option<f64>,
    /// Target time pace (≥ 0, 0 = no end), blended linearly.
    pub pace: Option<f64>,
    /// Target stiffness multiplier (> 0), blended in log space.
    pub rigidity: Option<f64>,
}

/// One brush stroke (§4.3 "growth brushes"): data, applied the same way from a scene file or the API with
/// [`apply_stroke`]; semantics in the module docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stroke {
    /// Brush centres along the stroke, in order (world space, on or near the surface). One sample is a dab.
    pub samples: Vec<[f64; 3]>,
    /// Brush radius (> 0).
    pub radius: f64,
    /// Kernel of `d / radius`; default smoothstep.
    #[serde(default)]
    pub falloff: Kernel,
    /// Opacity in `(0, 1]`, default 1.
    #[serde(default = "one")]
    pub strength: f64,
    /// Eraser: blends every channel back toward its default (`values` and `orient` are ignored).
    #[serde(default)]
    pub erase: bool,
    /// What this stroke paints (ignored when `erase`).
    #[serde(default)]
    pub values: PaintValues,
    /// Paint the first principal direction from the stroke's motion ("orientation is given by the mouse
    /// direction").
    #[serde(default)]
    pub orient: bool,
}

impl Stroke {
    /// Checks the stroke; the message names the field and says what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if self.samples.is_empty() {
            return Err("samples must hold at least one brush centre".into());
        }
        if let Some(i) = self.samples.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(format!("samples[{i}] is not finite"));
        }
        if !(self.radius > 0.0 && self.radius.is_finite()) {
            return Err(format!("radius must be > 0, got {}", self.radius));
        }
        if !(self.strength > 0.0 && self.strength <= 1.0) {
            return Err(format!("strength must be in (0, 1], got {}", self.strength));
        }
        let v = &self.values;
        let positive = [("values.d1", v.d1), ("values.d2", v.d2), ("values.rigidity", v.rigidity)];
        for (name, x) in positive {
            if let Some(x) = x
                && !(x > 0.0 && x.is_finite())
            {
                return Err(format!("{name} must be > 0, got {x}"));
            }
        }
        if let Some(p) = v.pace
            && !(p >= 0.0 && p.is_finite())
        {
            return Err(format!("values.pace must be >= 0, got {p}"));
        }
        if let Some(t) = v.t0
            && !t.is_finite()
        {
            return Err(format!("values.t0 must be finite, got {t}"));
        }
        Ok(())
    }
}

/// Distance from `x` to segment `[a, b]` (to `a` when `a = b`).
fn segment_distance(x: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let ax = sub(x, a);
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 { (dot(ax, ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let d = sub(ax, scale(ab, t));
    dot(d, d).sqrt()
}

/// Axis-aligned box of the points `ps` grown by `r`.
fn grown_box(ps: &[[f64; 3]], r: f64) -> [[f64; 3]; 2] {
    let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
    for p in ps {
        for k in 0..3 {
            b[0][k] = b[0][k].min(p[k] - r);
            b[1][k] = b[1][k].max(p[k] + r);
        }
    }
    b
}

fn in_box(x: [f64; 3], b: &[[f64; 3]; 2]) -> bool {
    (0..3).all(|k| x[k] >= b[0][k] && x[k] <= b[1][k])
}

/// Distance from `x` to the stroke polyline and the index of the nearest segment (lowest on ties; 0 for a dab),
/// over the segments whose box grown by the radius (`boxes`) holds `x`: `(∞, 0)` when none does, as then every
/// segment is further than the radius.
fn polyline_distance(x: [f64; 3], samples: &[[f64; 3]], boxes: &[[[f64; 3]; 2]]) -> (f64, usize) {
    if samples.len() == 1 {
        let d = sub(x, samples[0]);
        return (dot(d, d).sqrt(), 0);
    }
    let mut best = (f64::INFINITY, 0);
    for (k, w) in samples.windows(2).enumerate() {
        if !in_box(x, &boxes[k]) {
            continue;
        }
        let d = segment_distance(x, w[0], w[1]);
        if d < best.0 {
            best = (d, k);
        }
    }
    best
}

/// Motion of each segment; zero-length segments take the motion of the nearest earlier moving segment, else the
/// nearest later one. `None` when the stroke never moves (or is a dab).
fn segment_motions(samples: &[[f64; 3]]) -> Option<Vec<[f64; 3]>> {
    if samples.len() < 2 {
        return None;
    }
    let raw: Vec<[f64; 3]> = samples.windows(2).map(|w| sub(w[1], w[0])).collect();
    let moving = |m: &[f64; 3]| dot(*m, *m) > 0.0;
    let first = raw.iter().position(moving)?;
    let mut out = raw.clone();
    let mut last = raw[first];
    for (k, m) in raw.iter().enumerate() {
        if moving(m) {
            last = *m;
        }
        out[k] = if k < first { raw[first] } else { last };
    }
    Some(out)
}

/// Blend of the old direction `d` toward the tangent motion `t` (both unit) as axes, re-projected on the tangent
/// plane of unit normal `n` (module docs). Returns `d` when the result degenerates.
fn blend_axis(d: [f64; 3], t: [f64; 3], n: [f64; 3], alpha: f64) -> [f64; 3] {
    let t = if dot(t, d) < 0.0 { scale(t, -1.0) } else { t };
    let mut b = [0.0; 3];
    for k in 0..3 {
        b[k] = (1.0 - alpha) * d[k] + alpha * t[k];
    }
    let b = sub(b, scale(n, dot(b, n)));
    let len = dot(b, b).sqrt();
    if len > 1e-12 { scale(b, 1.0 / len) } else { t }
}

#[inline]
fn blend(old: f64, target: f64, alpha: f64) -> f64 {
    (1.0 - alpha) * old + alpha * target
}

/// The coverage `α_v = strength · falloff(d_v / radius)` of `stroke` at each position (`d_v` the distance to the
/// stroke's polyline): the blend weight [`apply_stroke`] uses, on its own — for selections made by painting
/// (painted attachments).
pub fn stroke_coverage(positions: &[[f64; 3]], stroke: &Stroke) -> Vec<f64> {
    let mut out = vec![0.0; positions.len()];
    if stroke.samples.is_empty() || !(stroke.radius > 0.0) {
        return out;
    }
    let all = grown_box(&stroke.samples, stroke.radius);
    let boxes: Vec<[[f64; 3]; 2]> = stroke.samples.windows(2).map(|w| grown_box(w, stroke.radius)).collect();
    for (o, x) in out.iter_mut().zip(positions) {
        if in_box(*x, &all) {
            let (d, _) = polyline_distance(*x, &stroke.samples, &boxes);
            *o = stroke.strength * stroke.falloff.weight(d / stroke.radius);
        }
    }
    out
}

/// Applies `stroke` to `layer` (semantics and formulas in the module docs) and returns the indices of the
/// vertices it changed (those within `radius` of the stroke polyline, where `α > 0`), sorted.
///
/// `positions` and `normals` (unit vertex normals) have one entry per layer vertex. Call [`Stroke::check`]
/// first: an unchecked stroke with non-finite samples paints nothing, and one with a non-positive target `D`
/// writes non-finite logs.
///
/// # Panics
/// If `positions` or `normals` is shorter than the layer.
///
/// ```
/// use burgeon_engine::paint::{PaintLayer, Stroke, apply_stroke};
///
/// // Three vertices on the x axis of a flat sheet (normals +z).
/// let positions = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [2.0, 0.0, 0.0]];
/// let normals = [[0.0, 0.0, 1.0]; 3];
/// let mut layer = PaintLayer::new(3, vec![[0.0, 1.0, 0.0]; 3]);
/// // The same stroke a scene file would hold.
/// let stroke: Stroke = toml::from_str(
///     r#"
///     samples = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
///     radius = 0.3
///     falloff = "constant"
///     orient = true
///     values = { d1 = 2.0 }
///     "#,
/// )?;
/// stroke.check()?;
/// assert_eq!(apply_stroke(&mut layer, &positions, &normals, &stroke), vec![0, 1]);
/// assert_eq!(layer.log_d1[1], 2f64.ln());
/// assert_eq!(layer.dir[1], [1.0, 0.0, 0.0]); // along the stroke's motion
/// assert_eq!(layer.log_d1[2], 0.0); // out of reach
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn apply_stroke(
    layer: &mut PaintLayer,
    positions: &[[f64; 3]],
    normals: &[[f64; 3]],
    stroke: &Stroke,
) -> Vec<usize> {
    let n = layer.len();
    assert!(positions.len() >= n && normals.len() >= n, "apply_stroke: positions/normals shorter than the layer");
    if stroke.samples.is_empty() || !(stroke.radius > 0.0) {
        return Vec::new();
    }
    // Boxes grown by the radius, of the whole stroke and of each segment: vertices outside cannot be reached.
    let all = grown_box(&stroke.samples, stroke.radius);
    let boxes: Vec<[[f64; 3]; 2]> = stroke.samples.windows(2).map(|w| grown_box(w, stroke.radius)).collect();
    let motions = if stroke.orient && !stroke.erase { segment_motions(&stroke.samples) } else { None };
    let v = &stroke.values;
    let log_d1 = v.d1.map(f64::ln);
    let log_d2 = v.d2.map(f64::ln);
    let log_k = v.rigidity.map(f64::ln);
    let mut changed = Vec::new();
    for i in 0..n {
        let x = positions[i];
        if !in_box(x, &all) {
            continue;
        }
        let (d, seg) = polyline_distance(x, &stroke.samples, &boxes);
        let alpha = stroke.strength * stroke.falloff.weight(d / stroke.radius);
        if !(alpha > 0.0) {
            continue;
        }
        changed.push(i);
        if stroke.erase {
            layer.log_d1[i] = blend(layer.log_d1[i], DEFAULT_LOG_D, alpha);
            layer.log_d2[i] = blend(layer.log_d2[i], DEFAULT_LOG_D, alpha);
            layer.t0[i] = blend(layer.t0[i], DEFAULT_T0, alpha);
            layer.pace[i] = blend(layer.pace[i], DEFAULT_PACE, alpha);
            layer.rigidity[i] = blend(layer.rigidity[i].ln(), 0.0, alpha).exp();
            continue;
        }
        if let Some(t) = log_d1 {
            layer.log_d1[i] = blend(layer.log_d1[i], t, alpha);
        }
        if let Some(t) = log_d2 {
            layer.log_d2[i] = blend(layer.log_d2[i], t, alpha);
        }
        if let Some(t) = v.t0 {
            layer.t0[i] = blend(layer.t0[i], t, alpha);
        }
        if let Some(t) = v.pace {
            layer.pace[i] = blend(layer.pace[i], t, alpha);
        }
        if let Some(t) = log_k {
            layer.rigidity[i] = blend(layer.rigidity[i].ln(), t, alpha).exp();
        }
        if let Some(m) = motions.as_ref().map(|m| m[seg]) {
            let nv = normals[i];
            let t = sub(m, scale(nv, dot(m, nv)));
            let len = dot(t, t).sqrt();
            if len > 1e-12 * dot(m, m).sqrt() {
                layer.dir[i] = blend_axis(layer.dir[i], scale(t, 1.0 / len), nv, alpha);
            }
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn active_time_is_the_overlap_with_the_active_window() {
        assert_eq!(active_time(0.0, 0.0, 0.0, 2.0), 2.0);
        assert_eq!(active_time(1.0, 0.0, 0.0, 2.0), 1.0);
        // Active on [1, 1.5): pace 2.
        assert_eq!(active_time(1.0, 2.0, 0.0, 10.0), 0.5);
        assert_eq!(active_time(1.0, 2.0, 1.25, 10.0), 0.25);
        assert_eq!(active_time(1.0, 2.0, 2.0, 3.0), 0.0);
        assert_eq!(active_time(0.0, 0.0, 3.0, 2.0), 0.0);
        // Additive over sub-steps.
        let parts: f64 = (0..40).map(|i| active_time(0.3, 0.8, i as f64 * 0.05, (i + 1) as f64 * 0.05)).sum();
        assert!((parts - 1.25).abs() < 1e-12, "{parts}");
    }

    #[test]
    fn segment_distance_clamps_to_the_ends() {
        let (a, b) = ([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]);
        assert_eq!(segment_distance([1.0, 1.0, 0.0], a, b), 1.0);
        assert_eq!(segment_distance([-3.0, 4.0, 0.0], a, b), 5.0);
        assert_eq!(segment_distance([5.0, 4.0, 0.0], a, b), 5.0);
        assert_eq!(segment_distance([0.0, 3.0, 4.0], a, a), 5.0);
    }

    #[test]
    fn still_segments_take_a_neighbouring_motion() {
        let s = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]];
        let m = segment_motions(&s).expect("the stroke moves");
        assert_eq!(m, vec![[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]);
        assert!(segment_motions(&[[0.0; 3], [0.0; 3]]).is_none());
        assert!(segment_motions(&[[0.0; 3]]).is_none());
    }

    #[test]
    fn tensor_angle_is_measured_from_the_frame() {
        let mut layer = PaintLayer::new(1, vec![[0.0, 1.0, 0.0]]);
        layer.log_d1[0] = 2f64.ln();
        let t = layer.tensor(0, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert!((t.d1 - 2.0).abs() < 1e-15 && t.d2 == 1.0);
        assert!((t.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
