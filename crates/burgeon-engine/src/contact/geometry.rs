//! Exact proximity primitives for contact: point–triangle and segment–segment closest points (with the
//! parameters the barrier gradients need), the additive continuous collision check (ACCD) that bounds a step, and
//! an exact-arithmetic-free but degeneracy-aware triangle–triangle intersection test used to *verify* that a
//! surface does not pass through itself.

use glam::DVec3;

/// Closest point of triangle `(a, b, c)` to `p`, as barycentric weights `(wa, wb, wc)` (summing to 1, each in
/// `[0, 1]`). Ericson, *Real-Time Collision Detection* §5.1.5 (Voronoi regions of the vertices, edges and face).
pub fn point_triangle_weights(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        // Degenerate (zero-area) triangle: fall back to its longest edge.
        return degenerate_triangle_weights(p, a, b, c);
    }
    let v = vb / denom;
    let w = vc / denom;
    [1.0 - v - w, v, w]
}

fn degenerate_triangle_weights(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let seg = |u: DVec3, v: DVec3| -> (f64, f64) {
        let e = v - u;
        let l2 = e.length_squared();
        let t = if l2 > 0.0 { ((p - u).dot(e) / l2).clamp(0.0, 1.0) } else { 0.0 };
        ((u + t * e - p).length_squared(), t)
    };
    let (dab, tab) = seg(a, b);
    let (dbc, tbc) = seg(b, c);
    let (dca, tca) = seg(c, a);
    if dab <= dbc && dab <= dca {
        [1.0 - tab, tab, 0.0]
    } else if dbc <= dca {
        [0.0, 1.0 - tbc, tbc]
    } else {
        [tca, 0.0, 1.0 - tca]
    }
}

/// Distance from `p` to triangle `(a, b, c)`.
pub fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let w = point_triangle_weights(p, a, b, c);
    (p - (w[0] * a + w[1] * b + w[2] * c)).length()
}

/// Closest points of segments `p0p1` and `q0q1` as parameters `(s, t) ∈ [0, 1]²`: the points are
/// `p0 + s (p1 − p0)` and `q0 + t (q1 − q0)`. Ericson §5.1.9, with the parallel case resolved deterministically.
pub fn segment_segment_params(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (f64, f64) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.length_squared();
    let e = d2.length_squared();
    let f = d2.dot(r);
    let eps = 1e-30;
    if a <= eps && e <= eps {
        return (0.0, 0.0);
    }
    if a <= eps {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= eps {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    let mut s = if denom > 1e-14 * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// Distance between segments `p0p1` and `q0q1`.
pub fn segment_segment_distance(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> f64 {
    let (s, t) = segment_segment_params(p0, p1, q0, q1);
    ((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))).length()
}

/// Additive continuous collision detection (Li, Kaufman & Jiang, *Codimensional Incremental Potential Contact*,
/// 2021, Algorithm 1) for a primitive pair moving linearly: the four points `x[i] + t·dx[i]`, with `distance`
/// the pair's distance function (point–triangle: point first; edge–edge: first edge's two points first).
///
/// Returns a step `t ∈ (0, t_max]` along which the distance stays above `thickness` — more precisely, conservative
/// advancement stops once the gap `distance − thickness` has shrunk to `scale` times its starting value — or
/// `t_max` when the pair cannot come that close within `t_max`. `split` is how many of the four points belong to
/// the first primitive (1 for point–triangle, 2 for edge–edge); it sets the relative-motion bound `l_p`.
pub fn accd(
    x: [DVec3; 4],
    dx: [DVec3; 4],
    split: usize,
    thickness: f64,
    scale: f64,
    t_max: f64,
    distance: impl Fn(&[DVec3; 4]) -> f64,
) -> f64 {
    let mean = (dx[0] + dx[1] + dx[2] + dx[3]) / 4.0;
    let p = dx.map(|d| d - mean);
    let lp = p[..split].iter().map(|v| v.length()).fold(0.0, f64::max)
        + p[split..].iter().map(|v| v.length()).fold(0.0, f64::max);
    if !(lp > 0.0) {
        return t_max;
    }
    let mut xs = x;
    let d0 = distance(&xs);
    let gap0 = d0 - thickness;
    if !(gap0 > 0.0) {
        return 0.0;
    }
    let target = scale * gap0;
    let mut t = 0.0;
    let mut t_l = (1.0 - scale) * gap0 / lp;
    // Each iteration advances by a step the distance provably cannot close; the loop ends when the next step
    // would pass `t_max` or the gap reached `scale · gap0`. The iteration cap only guards against rounding.
    // The first advance is safe by construction (the gap shrinks at most at rate `l_p`), so it is taken even if
    // rounding puts the gap a hair under the target.
    for _ in 0..10_000 {
        let next = t + t_l;
        if next >= t_max {
            return t_max;
        }
        for i in 0..4 {
            xs[i] = x[i] + next * dx[i];
        }
        let gap = distance(&xs) - thickness;
        if t > 0.0 && gap < target {
            return t;
        }
        t = next;
        t_l = 0.9 * gap.max(0.0) / lp;
        if !(t_l > 0.0) {
            return t;
        }
    }
    t
}

/// Continuous collision check of a point moving linearly, `p + t·v`, against a convex solid (a half-space, ball,
/// box or capsule): the largest `t ≤ t_max` found up to which the gap `f(t) − thickness` stays at least `scale`
/// times its value at `t = 0`, as [`accd`] promises, `0` when the point starts within `thickness`. `distance`
/// gives the signed distance to the solid and its outward unit gradient.
///
/// Outside a convex set the distance `f(t)` along a line is a convex function of `t`, so it lies above each of its
/// tangents: from a `t` with gap `g` and slope `f'(t) = n · v`, the gap stays at least `target` up to
/// `t + (g − target) / (−f'(t))`, and for ever when `f'(t) ≥ 0`. Each step goes nearly that far, aiming half a
/// thousandth of the starting gap above `target` so that rounding never lands below it (Newton's method from the
/// left, which converges to the first time the gap reaches the aim), until the gap is within a thousandth of the
/// starting gap above `target`. Where [`accd`] advances by `0.9 g / |v|`, bounding the closing speed by the whole
/// speed, a point sliding along the solid (a cloth lying on a table) took dozens of steps per check; here it
/// takes one.
pub fn convex_point_ccd(
    p: DVec3,
    v: DVec3,
    thickness: f64,
    scale: f64,
    t_max: f64,
    distance: impl Fn(DVec3) -> (f64, DVec3),
) -> f64 {
    let (d0, n0) = distance(p);
    let gap0 = d0 - thickness;
    if !(gap0 > 0.0) {
        return 0.0;
    }
    let target = scale * gap0;
    let close_enough = 1e-3 * gap0;
    let aim = target + 0.5 * close_enough;
    let (mut t, mut gap, mut n) = (0.0, gap0, n0);
    // The iteration cap only guards against rounding: Newton's method on a convex function converges fast.
    for _ in 0..64 {
        let slope = n.dot(v);
        if !(slope < 0.0) {
            return t_max;
        }
        if gap - target <= close_enough {
            return t;
        }
        let next = t + (gap - aim) / -slope;
        if !(next < t_max) {
            return t_max;
        }
        let (d, m) = distance(p + next * v);
        // Below the target only by rounding (convexity forbids it): stay at the last point checked.
        if !(d - thickness >= target) {
            return t;
        }
        (t, gap, n) = (next, d - thickness, m);
    }
    t
}

/// Whether triangles `(a0, a1, a2)` and `(b0, b1, b2)` intersect (touching counts), by the separating-axis theorem
/// on the 11 candidate axes (the two normals and the nine edge–edge cross products) — exact up to floating-point
/// rounding of the projections, with no tolerance. Coplanar pairs are handled by the in-plane edge normals.
pub fn triangles_intersect(a: [DVec3; 3], b: [DVec3; 3]) -> bool {
    let ea = [a[1] - a[0], a[2] - a[1], a[0] - a[2]];
    let eb = [b[1] - b[0], b[2] - b[1], b[0] - b[2]];
    let na = ea[0].cross(ea[1]);
    let nb = eb[0].cross(eb[1]);
    let separated = |axis: DVec3| -> bool {
        if axis.length_squared() < 1e-300 {
            return false;
        }
        let (amin, amax) = project(&a, axis);
        let (bmin, bmax) = project(&b, axis);
        amax < bmin || bmax < amin
    };
    if separated(na) || separated(nb) {
        return false;
    }
    let mut parallel_edges = true;
    for u in &ea {
        for v in &eb {
            let axis = u.cross(*v);
            if axis.length_squared() > 1e-24 * u.length_squared() * v.length_squared() {
                parallel_edges = false;
            }
            if separated(axis) {
                return false;
            }
        }
    }
    let coplanar = na.cross(nb).length_squared() <= 1e-24 * na.length_squared() * nb.length_squared();
    if coplanar || parallel_edges {
        // Coplanar: the in-plane edge normals complete the set of separating axes.
        for e in ea.iter() {
            if separated(na.cross(*e)) {
                return false;
            }
        }
        for e in eb.iter() {
            if separated(nb.cross(*e)) {
                return false;
            }
        }
    }
    true
}

fn project(t: &[DVec3; 3], axis: DVec3) -> (f64, f64) {
    let p = [t[0].dot(axis), t[1].dot(axis), t[2].dot(axis)];
    (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    #[test]
    fn point_triangle_regions() {
        let (a, b, c) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        assert!((point_triangle_distance(v(0.2, 0.2, 0.5), a, b, c) - 0.5).abs() < 1e-15);
        assert!((point_triangle_distance(v(-1.0, -1.0, 0.0), a, b, c) - 2f64.sqrt()).abs() < 1e-15);
        assert!((point_triangle_distance(v(0.5, -2.0, 0.0), a, b, c) - 2.0).abs() < 1e-15);
        assert!((point_triangle_distance(v(1.0, 1.0, 0.0), a, b, c) - 0.5f64.sqrt()).abs() < 1e-15);
        // Brute force over a fine barycentric grid agrees.
        for p in [v(0.3, 0.9, -0.2), v(2.0, 0.3, 0.1), v(-0.3, 0.4, 0.7)] {
            let mut best = f64::INFINITY;
            for i in 0..=200 {
                for j in 0..=(200 - i) {
                    let (s, t) = (i as f64 / 200.0, j as f64 / 200.0);
                    best = best.min((p - (a + s * (b - a) + t * (c - a))).length());
                }
            }
            let d = point_triangle_distance(p, a, b, c);
            assert!(d <= best + 1e-12 && best - d < 1e-2, "{d} vs {best}");
        }
    }

    #[test]
    fn segment_distances() {
        let d = segment_segment_distance(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.5, -1.0, 0.3), v(0.5, 1.0, 0.3));
        assert!((d - 0.3).abs() < 1e-15);
        // Parallel, overlapping.
        let d = segment_segment_distance(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.5, 0.2, 0.0), v(2.0, 0.2, 0.0));
        assert!((d - 0.2).abs() < 1e-15);
        // Parallel, disjoint along the line.
        let d = segment_segment_distance(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(3.0, 0.0, 0.0));
        assert!((d - 1.0).abs() < 1e-15);
    }

    #[test]
    fn convex_point_ccd_stops_at_the_target_gap_and_frees_sliding_points() {
        // A floor `y ≤ 0`: the point falls from y = 1 with a step to y = −1; the gap 0.9 may shrink to 0.09.
        let floor = |q: DVec3| (q.y, DVec3::Y);
        let (p, down) = (v(0.3, 1.0, 0.2), v(0.5, -2.0, 0.0));
        let t = convex_point_ccd(p, down, 0.1, 0.1, 1.0, floor);
        let y = 1.0 - 2.0 * t;
        assert!(y > 0.19 && y < 0.19 + 1e-3, "stopped at y = {y}");
        // Sliding along the floor or leaving it: the whole step, where `accd` needs dozens of advances.
        let slide = v(3.0, 0.0, -2.0);
        assert_eq!(convex_point_ccd(v(0.0, 0.11, 0.0), slide, 0.1, 0.1, 1.0, floor), 1.0);
        assert_eq!(convex_point_ccd(p, v(0.0, 1.0, 0.0), 0.1, 0.1, 1.0, floor), 1.0);
        // Starting within the thickness: no step.
        assert_eq!(convex_point_ccd(v(0.0, 0.05, 0.0), down, 0.1, 0.1, 1.0, floor), 0.0);
        // A unit ball, a point passing it by and one aimed at it: never below the target gap, and nearly at it.
        let ball = |q: DVec3| {
            let l = q.length();
            (l - 1.0, q / l)
        };
        let (p, by) = (v(-3.0, 1.6, 0.0), v(6.0, 0.0, 0.0));
        assert_eq!(convex_point_ccd(p, by, 0.1, 0.1, 1.0, ball), 1.0);
        let (p, at) = (v(-3.0, 1.2, 0.0), v(6.0, -1.2, 0.0));
        let t = convex_point_ccd(p, at, 0.1, 0.1, 1.0, ball);
        let gap0 = p.length() - 1.1;
        let gap = (p + t * at).length() - 1.1;
        assert!(gap >= 0.1 * gap0 && gap < 0.1 * gap0 + 1e-3 * gap0 + 1e-12, "gap {gap} of {gap0}");
        // At least as far as `accd`'s cruder advancement goes on the same path.
        let pts = |q: &[DVec3; 4]| ball(q[0]).0;
        let z = DVec3::ZERO;
        let a = accd([p, z, z, z], [at, z, z, z], 1, 0.1, 0.1, 1.0, pts);
        assert!(t >= a, "convex {t} against accd {a}");
    }

    #[test]
    fn accd_never_passes_below_the_thickness() {
        // A point falling onto a triangle from z = 1 with a step that would take it to z = −1.
        let x = [v(0.2, 0.2, 1.0), v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        let dx = [v(0.0, 0.0, -2.0), DVec3::ZERO, DVec3::ZERO, DVec3::ZERO];
        let pt = |p: &[DVec3; 4]| point_triangle_distance(p[0], p[1], p[2], p[3]);
        let t = accd(x, dx, 1, 0.1, 0.1, 1.0, pt);
        let z = 1.0 - 2.0 * t;
        assert!(z > 0.1 && z < 0.2, "stopped at z = {z}");
        // Moving away: the full step is free.
        let away = [v(0.0, 0.0, 2.0), DVec3::ZERO, DVec3::ZERO, DVec3::ZERO];
        assert_eq!(accd(x, away, 1, 0.1, 0.1, 1.0, pt), 1.0);
        // Two edges crossing each other.
        let x = [v(-1.0, 0.0, 0.5), v(1.0, 0.0, 0.5), v(0.0, -1.0, 0.0), v(0.0, 1.0, 0.0)];
        let dx = [v(0.0, 0.0, -1.0), v(0.0, 0.0, -1.0), DVec3::ZERO, DVec3::ZERO];
        let ee = |p: &[DVec3; 4]| segment_segment_distance(p[0], p[1], p[2], p[3]);
        let t = accd(x, dx, 2, 0.01, 0.1, 1.0, ee);
        assert!(0.5 - t > 0.01 && t > 0.4, "t = {t}");
    }

    #[test]
    fn triangle_pairs() {
        let a = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        let pierce = [v(0.2, 0.2, -0.5), v(0.3, 0.2, 0.5), v(0.2, 0.3, 0.5)];
        let above = [v(0.2, 0.2, 0.1), v(0.3, 0.2, 0.5), v(0.2, 0.3, 0.5)];
        let coplanar_overlap = [v(0.2, 0.2, 0.0), v(1.2, 0.2, 0.0), v(0.2, 1.2, 0.0)];
        let coplanar_apart = [v(2.0, 2.0, 0.0), v(3.0, 2.0, 0.0), v(2.0, 3.0, 0.0)];
        let edge_through = [v(0.25, -0.5, 0.25), v(0.25, 0.5, -0.25), v(0.25, 0.5, 0.5)];
        assert!(triangles_intersect(a, pierce));
        assert!(!triangles_intersect(a, above));
        assert!(triangles_intersect(a, coplanar_overlap));
        assert!(!triangles_intersect(a, coplanar_apart));
        assert!(triangles_intersect(a, edge_through));
        assert!(triangles_intersect(edge_through, a));
    }
}
