//! Small geometric helpers on a [`Mesh`]: normals, areas, lengths, cotangents, mixed Voronoi areas, and the
//! flat "layout" formulas used to transfer length metrics.
//!
//! Conventions: faces are counter-clockwise seen from the side their normal points to; a face normal is
//! `(x₁ − x₀) × (x₂ − x₀)`, whose length is twice the face area.

use glam::DVec3;

use crate::{EdgeId, FaceId, Mesh, VertexId};

/// Unnormalised normal of face `f`: `(x₁ − x₀) × (x₂ − x₀) = 2·area·n̂`.
///
/// Why unnormalised: summing these gives area-weighted vertex normals directly, and the length carries the
/// area. Orientation follows [`Mesh::face_vertices`] (counter-clockwise).
pub fn face_normal(mesh: &Mesh, f: FaceId) -> DVec3 {
    let [a, b, c] = mesh.face_vertices(f).map(|v| mesh.position(v));
    (b - a).cross(c - a)
}

/// Unit normal of face `f`, or zero for a degenerate face.
pub fn face_unit_normal(mesh: &Mesh, f: FaceId) -> DVec3 {
    face_normal(mesh, f).normalize_or_zero()
}

/// Area of face `f`: `½ |(x₁ − x₀) × (x₂ − x₀)|`.
pub fn face_area(mesh: &Mesh, f: FaceId) -> f64 {
    0.5 * face_normal(mesh, f).length()
}

/// Centroid `(x₀ + x₁ + x₂) / 3` of face `f`.
pub fn face_centroid(mesh: &Mesh, f: FaceId) -> DVec3 {
    let [a, b, c] = mesh.face_vertices(f).map(|v| mesh.position(v));
    (a + b + c) / 3.0
}

/// Area-weighted vertex normal: `normalise(Σ_f∋v face_normal(f))`; zero if the sum vanishes.
pub fn vertex_normal(mesh: &Mesh, v: VertexId) -> DVec3 {
    mesh.vertex_faces(v).into_iter().map(|f| face_normal(mesh, f)).sum::<DVec3>().normalize_or_zero()
}

/// Current 3-D length `|x_a − x_b|` of edge `e`.
pub fn edge_length(mesh: &Mesh, e: EdgeId) -> f64 {
    let [a, b] = mesh.edge_vertices(e);
    mesh.position(a).distance(mesh.position(b))
}

/// Mean current edge length over live edges (0 for a mesh without edges).
pub fn mean_edge_length(mesh: &Mesh) -> f64 {
    let n = mesh.edge_count();
    if n == 0 {
        return 0.0;
    }
    mesh.edges().map(|e| edge_length(mesh, e)).sum::<f64>() / n as f64
}

/// Total area `Σ_f face_area(f)` over live faces.
pub fn total_area(mesh: &Mesh) -> f64 {
    mesh.faces().map(|f| face_area(mesh, f)).sum()
}

/// Cotangent of the angle at `apex` between the rays to `p` and `q`: `((p − apex)·(q − apex)) / |(p − apex) × (q − apex)|`.
///
/// Contract: infinite or NaN for a degenerate (zero-area) corner; callers decide how to clamp.
pub fn cotangent(apex: DVec3, p: DVec3, q: DVec3) -> f64 {
    let u = p - apex;
    let w = q - apex;
    u.dot(w) / u.cross(w).length()
}

/// Cotangent of corner `corner` (0, 1 or 2, as in [`Mesh::face_vertices`]) of face `f`.
///
/// # Panics
/// Panics if `corner > 2`.
pub fn corner_cotangent(mesh: &Mesh, f: FaceId, corner: usize) -> f64 {
    let p = mesh.face_vertices(f).map(|v| mesh.position(v));
    cotangent(p[corner], p[(corner + 1) % 3], p[(corner + 2) % 3])
}

/// Cotangent weight of edge `e`: `½ (cot α + cot β)`, with α, β the angles opposite `e` in its (one or two)
/// faces. This is the weight of the standard cotangent Laplacian (Pinkall & Polthier 1993, Meyer et al. 2003).
pub fn edge_cotan_weight(mesh: &Mesh, e: EdgeId) -> f64 {
    let [a, b] = mesh.edge_vertices(e).map(|v| mesh.position(v));
    mesh.edge_opposite_vertices(e).into_iter().flatten().map(|c| 0.5 * cotangent(mesh.position(c), a, b)).sum()
}

/// Mixed Voronoi area of each corner of face `f`, in [`Mesh::face_vertices`] order (Meyer et al. 2003, §3.3).
///
/// For a non-obtuse triangle `PQR` the corner `P` gets its circumcentric Voronoi share
/// `⅛ (|PR|² cot Q + |PQ|² cot R)`; for an obtuse triangle the obtuse corner gets half the area and the two
/// others a quarter each. The three shares always sum to the face area.
pub fn face_mixed_voronoi_areas(mesh: &Mesh, f: FaceId) -> [f64; 3] {
    let p = mesh.face_vertices(f).map(|v| mesh.position(v));
    let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
    let dots: [f64; 3] = std::array::from_fn(|i| (p[(i + 1) % 3] - p[i]).dot(p[(i + 2) % 3] - p[i]));
    if let Some(obtuse) = dots.iter().position(|&d| d < 0.0) {
        let mut out = [0.25 * area; 3];
        out[obtuse] = 0.5 * area;
        return out;
    }
    if area <= 0.0 {
        return [0.0; 3];
    }
    // cot of corner i = dot_i / (2·area).
    let cot: [f64; 3] = dots.map(|d| d / (2.0 * area));
    std::array::from_fn(|i| {
        let j = (i + 1) % 3;
        let k = (i + 2) % 3;
        let l_ij = p[i].distance_squared(p[j]);
        let l_ik = p[i].distance_squared(p[k]);
        0.125 * (l_ik * cot[j] + l_ij * cot[k])
    })
}

/// Mixed Voronoi area of vertex `v`: the sum of its corner shares (see [`face_mixed_voronoi_areas`]).
pub fn mixed_voronoi_area(mesh: &Mesh, v: VertexId) -> f64 {
    mesh.vertex_faces(v)
        .into_iter()
        .map(|f| {
            let corner = mesh.face_vertices(f).iter().position(|&w| w == v).unwrap_or(0);
            face_mixed_voronoi_areas(mesh, f)[corner]
        })
        .sum()
}

/// Mixed Voronoi areas of all vertices, indexed by [`VertexId::index`] (dead slots hold 0). Their sum equals
/// [`total_area`] up to rounding.
pub fn mixed_voronoi_areas(mesh: &Mesh) -> Vec<f64> {
    let mut out = vec![0.0; mesh.vertex_capacity()];
    for f in mesh.faces() {
        let shares = face_mixed_voronoi_areas(mesh, f);
        for (v, s) in mesh.face_vertices(f).into_iter().zip(shares) {
            out[v.index()] += s;
        }
    }
    out
}

/// Discrete mean-curvature normal of vertex `v` (Meyer et al. 2003, eq. 8):
/// `K(x_i) = 1 / (2 A_i) · Σ_j (cot α_ij + cot β_ij) (x_i − x_j) ≈ 2 H n̂`,
/// with `A_i` the mixed Voronoi area and `n̂` the outward normal (on a sphere of radius `r`, `|K| ≈ 2 / r` and
/// `K` points outward). Meaningful for interior vertices only; zero if the area vanishes.
pub fn mean_curvature_normal(mesh: &Mesh, v: VertexId) -> DVec3 {
    let area = mixed_voronoi_area(mesh, v);
    if area <= 0.0 {
        return DVec3::ZERO;
    }
    let xi = mesh.position(v);
    let sum: DVec3 = mesh
        .vertex_edges(v)
        .into_iter()
        .map(|e| {
            let [a, b] = mesh.edge_vertices(e);
            let other = if a == v { b } else { a };
            2.0 * edge_cotan_weight(mesh, e) * (xi - mesh.position(other))
        })
        .sum();
    sum / (2.0 * area)
}

/// Area of a triangle from its three side lengths, by Kahan's numerically stable form of Heron's formula:
/// with `a ≥ b ≥ c`, `A = ¼ √((a + (b + c)) (c − (a − b)) (c + (a − b)) (a + (b − c)))`.
///
/// Contract: returns 0 when the lengths violate the triangle inequality (or any is NaN).
pub fn triangle_area_from_lengths(l0: f64, l1: f64, l2: f64) -> f64 {
    let mut s = [l0, l1, l2];
    s.sort_by(|x, y| y.total_cmp(x));
    let [a, b, c] = s;
    let prod = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    if prod > 0.0 { 0.25 * prod.sqrt() } else { 0.0 }
}

/// Lays triangle `(a, b, c)` out flat from its side lengths with `a = (0, 0)`, `b = (l_ab, 0)` and `c` above
/// the x-axis: `c = ((l_ac² − l_bc² + l_ab²) / (2 l_ab), 2·area / l_ab)`.
///
/// Returns `None` if `l_ab` is not positive.
pub fn layout_apex(l_ab: f64, l_ac: f64, l_bc: f64) -> Option<[f64; 2]> {
    if l_ab.is_nan() || l_ab <= 0.0 {
        return None;
    }
    let x = (l_ac * l_ac - l_bc * l_bc + l_ab * l_ab) / (2.0 * l_ab);
    let y = 2.0 * triangle_area_from_lengths(l_ab, l_ac, l_bc) / l_ab;
    Some([x, y])
}

/// Distance from apex `c` of the laid-out triangle `(a, b, c)` to the point of `ab` at parameter `t`
/// (`0` → `a`, `1` → `b`): in the layout of [`layout_apex`],
/// `√((x_c − t·l_ab)² + y_c²)` with `x_c − t·l_ab = (l_ac − l_bc)(l_ac + l_bc) / (2 l_ab) + (½ − t) l_ab` and
/// `y_c = 2·area / l_ab`. This equals Stewart's `√((1 − t) l_ac² + t l_bc² − t (1 − t) l_ab²)` (for `t = ½` the
/// median `√((2 l_ac² + 2 l_bc² − l_ab²) / 4)`), but in a form that avoids the cancellation of the textbook
/// formula for flat triangles.
///
/// `t = 0` and `t = 1` return `l_ac` and `l_bc` exactly. Lengths violating the triangle inequality are laid
/// out flat (`y_c = 0`), and the result is capped at `(1 − t) l_ac + t l_bc`, the bound the triangle inequality
/// gives in any real triangle (so never active for consistent lengths): without it a short `l_ab` between two
/// unequal sides put the apex far off, and a split handed its new edge a rest length hundreds of times the
/// triangle's (test `an_inconsistent_triangle_has_a_bounded_cevian_and_flip_diagonal`). A non-positive `l_ab`
/// falls back to Stewart's formula clamped at 0.
pub fn cevian_length(l_ab: f64, l_ac: f64, l_bc: f64, t: f64) -> f64 {
    if t == 0.0 {
        return l_ac;
    }
    if t == 1.0 {
        return l_bc;
    }
    if l_ab > 0.0 && l_ab.is_finite() {
        let dx = (l_ac - l_bc) * (l_ac + l_bc) / (2.0 * l_ab) + (0.5 - t) * l_ab;
        let y = 2.0 * triangle_area_from_lengths(l_ab, l_ac, l_bc) / l_ab;
        return dx.hypot(y).min((1.0 - t) * l_ac + t * l_bc);
    }
    let r = (1.0 - t) * l_ac * l_ac + t * l_bc * l_bc - t * (1.0 - t) * l_ab * l_ab;
    r.max(0.0).sqrt()
}

/// Length of the other diagonal `cd` of the flat quad made of triangles `(a, b, c)` and `(b, a, d)` laid out
/// on either side of their shared edge `ab`, from the five side lengths.
///
/// Capped at `min(l_ca + l_ad, l_bc + l_db)`, the triangle inequality's bound in any real quad (so never active
/// for consistent lengths): lengths that violate it lay an apex out far off the edge, and a flip would hand the new
/// edge a rest length many times the quad's.
///
/// Returns `None` if `l_ab` is not positive.
pub fn flip_diagonal_from_lengths(l_ab: f64, l_bc: f64, l_ca: f64, l_ad: f64, l_db: f64) -> Option<f64> {
    let [xc, yc] = layout_apex(l_ab, l_ca, l_bc)?;
    let [xd, yd] = layout_apex(l_ab, l_ad, l_db)?;
    // d lies below the axis: (xd, -yd).
    Some(((xc - xd).powi(2) + (yc + yd).powi(2)).sqrt().min(l_ca + l_ad).min(l_bc + l_db))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heron_kahan_matches_right_triangle() {
        assert!((triangle_area_from_lengths(3.0, 4.0, 5.0) - 6.0).abs() < 1e-14);
        assert_eq!(triangle_area_from_lengths(1.0, 1.0, 3.0), 0.0);
    }

    #[test]
    fn an_inconsistent_triangle_has_a_bounded_cevian_and_flip_diagonal() {
        // |l_ac − l_bc| > l_ab: the split edge is far shorter than the other two differ.
        for (l_ab, l_ac, l_bc) in [(1e-4, 0.17, 0.04), (0.1, 3.0, 1.0), (1.0, 1.0, 5.0)] {
            for t in [0.25, 0.5, 0.75] {
                let c = cevian_length(l_ab, l_ac, l_bc, t);
                assert!(c.is_finite() && c <= (1.0 - t) * l_ac + t * l_bc, "{l_ab} {l_ac} {l_bc} at {t}: {c}");
            }
        }
        // The flipped diagonal likewise: |cd| ≤ |ca| + |ad| and ≤ |cb| + |bd|.
        let d = flip_diagonal_from_lengths(1e-4, 0.04, 0.17, 0.04, 0.17).unwrap_or(f64::NAN);
        assert!(d.is_finite() && d <= 0.17 + 0.04, "flip diagonal {d}");
        // Consistent lengths keep the exact cevian: the 3-4-5 triangle's median, a flat triple's midpoint.
        assert!((cevian_length(4.0, 3.0, 5.0, 0.5) - 13f64.sqrt()).abs() < 1e-14);
        assert!((cevian_length(2.0, 1.0, 1.0, 0.5)).abs() < 1e-14);
        assert!((cevian_length(1.0, 1.0, 2.0, 0.5) - 1.5).abs() < 1e-14);
    }

    #[test]
    fn layout_and_cevians() {
        let [x, y] = layout_apex(4.0, 3.0, 5.0).unwrap_or([0.0, 0.0]);
        // a=(0,0), b=(4,0), |ac|=3, |bc|=5 → c=(0,3)
        assert!(x.abs() < 1e-14 && (y - 3.0).abs() < 1e-14);
        assert_eq!(cevian_length(4.0, 3.0, 5.0, 0.0), 3.0);
        assert_eq!(cevian_length(4.0, 3.0, 5.0, 1.0), 5.0);
        // midpoint (2,0) to (0,3): sqrt(13)
        assert!((cevian_length(4.0, 3.0, 5.0, 0.5) - 13f64.sqrt()).abs() < 1e-14);
        // unit square split along a diagonal: the other diagonal is sqrt 2
        let s = 2f64.sqrt();
        let d = flip_diagonal_from_lengths(s, 1.0, 1.0, 1.0, 1.0).unwrap_or(0.0);
        assert!((d - s).abs() < 1e-14);
    }
}
