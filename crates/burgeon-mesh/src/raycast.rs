//! Ray casts against a triangle soup: which face a ray meets first, where, and at which barycentric
//! coordinates. Plain data in, plain data out (positions and index triples), so the studio casts against the
//! live mesh it draws without any GUI type.
//!
//! Triangles are hit from both sides (surfaces are open and two-sided). The test is Möller–Trumbore's; a hit
//! must lie in front of the origin (`t > 0`) and inside the triangle up to a relative tolerance of `1e-12` on the
//! barycentric coordinates, so a ray through a shared edge hits one of its two faces, not neither.

/// The first intersection of a ray with a mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index of the face (into the triangle list).
    pub face: usize,
    /// Barycentric coordinates of the hit on the face's corners, in the triangle's vertex order; they sum to 1.
    pub bary: [f64; 3],
    /// The hit point, `origin + t · direction`.
    pub point: [f64; 3],
    /// Ray parameter (distance along the ray in units of `|direction|`).
    pub t: f64,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Intersects the ray `origin + t · direction` with triangle `(a, b, c)`: `Some((t, [wa, wb, wc]))` for a hit
/// with `t > 0`, `None` when the ray misses it or runs parallel to its plane (or the triangle is degenerate).
pub fn ray_triangle(
    origin: [f64; 3],
    direction: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
) -> Option<(f64, [f64; 3])> {
    const TOL: f64 = 1e-12;
    let e1 = sub(b, a);
    let e2 = sub(c, a);
    let p = cross(direction, e2);
    let det = dot(e1, p);
    let scale = dot(e1, e1).sqrt() * dot(e2, e2).sqrt() * dot(direction, direction).sqrt();
    if !(det.abs() > 1e-14 * scale) {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(origin, a);
    let u = dot(s, p) * inv;
    if !(-TOL..=1.0 + TOL).contains(&u) {
        return None;
    }
    let q = cross(s, e1);
    let v = dot(direction, q) * inv;
    if v < -TOL || u + v > 1.0 + TOL {
        return None;
    }
    let t = dot(e2, q) * inv;
    (t > 0.0 && t.is_finite()).then_some((t, [1.0 - u - v, u, v]))
}

/// The first face the ray `origin + t · direction` (`t > 0`) meets, by testing every triangle; `None` when it
/// meets none (or `direction` is zero or not finite). Ties between faces at the same `t` go to the lowest face
/// index. Indices out of range of `positions` are skipped.
pub fn cast(origin: [f64; 3], direction: [f64; 3], positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Option<Hit> {
    if !direction.iter().chain(&origin).all(|v| v.is_finite()) || dot(direction, direction) == 0.0 {
        return None;
    }
    let mut best: Option<Hit> = None;
    for (face, tri) in triangles.iter().enumerate() {
        let (Some(a), Some(b), Some(c)) =
            (positions.get(tri[0] as usize), positions.get(tri[1] as usize), positions.get(tri[2] as usize))
        else {
            continue;
        };
        if let Some((t, bary)) = ray_triangle(origin, direction, *a, *b, *c)
            && best.is_none_or(|h| t < h.t)
        {
            let point = std::array::from_fn(|k| origin[k] + t * direction[k]);
            best = Some(Hit { face, bary, point, t });
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_a_triangle_at_the_expected_point_and_barycentrics() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let (t, w) = ray_triangle([0.25, 0.5, 2.0], [0.0, 0.0, -1.0], a, b, c).expect("hit");
        assert!((t - 2.0).abs() < 1e-15);
        assert!((w[0] - 0.25).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15 && (w[2] - 0.5).abs() < 1e-15, "{w:?}");
        // From behind (two-sided), and misses.
        assert!(ray_triangle([0.25, 0.5, -2.0], [0.0, 0.0, 1.0], a, b, c).is_some());
        assert!(ray_triangle([0.8, 0.8, 2.0], [0.0, 0.0, -1.0], a, b, c).is_none());
        assert!(ray_triangle([0.25, 0.5, 2.0], [0.0, 0.0, 1.0], a, b, c).is_none(), "behind the origin");
        assert!(ray_triangle([0.25, 0.5, 2.0], [1.0, 0.0, 0.0], a, b, c).is_none(), "parallel");
    }

    #[test]
    fn cast_returns_the_nearest_face() {
        // Two parallel squares (two triangles each) at z = 0 and z = 1; a ray from z = 5 down hits z = 1 first.
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let tris = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let h = cast([0.7, 0.2, 5.0], [0.0, 0.0, -1.0], &p, &tris).expect("hit");
        assert_eq!(h.face, 2);
        assert!((h.point[2] - 1.0).abs() < 1e-14 && (h.t - 4.0).abs() < 1e-14);
        let q: [f64; 3] = std::array::from_fn(|k| (0..3).map(|i| h.bary[i] * p[tris[2][i] as usize][k]).sum());
        for k in 0..3 {
            assert!((q[k] - h.point[k]).abs() < 1e-14, "barycentrics reproduce the point");
        }
        assert!(cast([3.0, 3.0, 5.0], [0.0, 0.0, -1.0], &p, &tris).is_none());
        assert!(cast([0.5, 0.5, 5.0], [0.0, 0.0, 0.0], &p, &tris).is_none(), "zero direction");
    }

    #[test]
    fn a_ray_through_a_shared_edge_hits_one_face() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let h = cast([0.5, 0.5, 1.0], [0.0, 0.0, -1.0], &p, &tris).expect("the diagonal is covered");
        assert_eq!(h.face, 0, "ties go to the lower face index");
    }

    #[test]
    fn hits_an_icosphere_where_the_sphere_is() {
        let m = crate::shapes::icosphere(1.0, 3).expect("icosphere");
        let n = m.vertex_count();
        let pos: Vec<[f64; 3]> = m.positions()[..n].iter().map(|v| v.to_array()).collect();
        let h = cast([0.1, 0.2, 3.0], [0.0, 0.0, -1.0], &pos, &m.triangles()).expect("hit");
        let r = h.point.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(r > 0.98 && r <= 1.0 + 1e-12, "on the inscribed polyhedron: {r}");
        assert!(h.point[2] > 0.9, "the near side: {:?}", h.point);
    }
}
