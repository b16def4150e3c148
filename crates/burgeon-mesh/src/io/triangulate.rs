//! Polygon triangulation by ear clipping in the polygon's best-fit plane.

use std::fmt;

use glam::{DVec2, DVec3};

/// Why a polygon could not be triangulated.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PolygonError {
    /// An index past the end of the positions.
    OutOfRange { index: u32, count: usize },
    /// Fewer than 3 distinct vertices once consecutive repeats are dropped.
    TooFewVertices { distinct: usize },
    /// A vertex that appears twice, not next to itself (a pinched polygon).
    RepeatedVertex(u32),
    /// A vertex with a NaN or infinite coordinate.
    NonFinite(u32),
}

impl fmt::Display for PolygonError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PolygonError::OutOfRange { index, count } => {
                write!(f, "polygon refers to vertex {index} but only {count} vertices are defined")
            }
            PolygonError::TooFewVertices { distinct } => {
                write!(f, "polygon has fewer than 3 distinct vertices ({distinct})")
            }
            PolygonError::RepeatedVertex(v) => {
                write!(f, "polygon visits vertex {v} more than once")
            }
            PolygonError::NonFinite(v) => {
                write!(f, "polygon vertex {v} has a non-finite coordinate")
            }
        }
    }
}

/// Triangulate one polygon (indices into positions): ear clipping in the
/// polygon's best-fit plane (Newell normal), so concave quads/ngons work; fans
/// are wrong for concave ones.
///
/// Appends `polygon.len() - 2` triangles to `out` (fewer if the polygon
/// repeats a vertex consecutively, as in `[0, 1, 1, 2]`, which counts as the
/// triangle `[0, 1, 2]`). Every triangle keeps the polygon's winding: its
/// normal points the same way as the polygon's Newell normal. Among the
/// possible ears the best-shaped one is cut first, so a convex quad is split
/// along its better diagonal. A self-intersecting polygon still gives
/// `n - 2` triangles covering it, some of them possibly overlapping; a polygon
/// of zero area (no plane) is fanned from its first vertex. On error nothing
/// is appended.
///
/// # Errors
/// A message when an index is out of range, the polygon has fewer than 3
/// distinct vertices, it visits a vertex twice, or a position is not finite.
pub fn triangulate_polygon(positions: &[DVec3], polygon: &[u32], out: &mut Vec<[u32; 3]>) -> Result<(), String> {
    triangulate(positions, polygon, out).map_err(|e| e.to_string())
}

/// [`triangulate_polygon`] with a typed error, for the readers.
pub(crate) fn triangulate(positions: &[DVec3], polygon: &[u32], out: &mut Vec<[u32; 3]>) -> Result<(), PolygonError> {
    if let Some(&index) = polygon.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(PolygonError::OutOfRange { index, count: positions.len() });
    }
    // Drop consecutive repeats, cyclically: `1 2 2 3` and `1 2 3 1` are triangles.
    let mut poly: Vec<u32> = Vec::with_capacity(polygon.len());
    for &i in polygon {
        if poly.last() != Some(&i) {
            poly.push(i);
        }
    }
    while poly.len() > 1 && poly.first() == poly.last() {
        poly.pop();
    }
    let mut sorted = poly.clone();
    sorted.sort_unstable();
    let repeated = sorted.windows(2).find(|w| w[0] == w[1]).map(|w| w[0]);
    sorted.dedup();
    if sorted.len() < 3 {
        return Err(PolygonError::TooFewVertices { distinct: sorted.len() });
    }
    if let Some(v) = repeated {
        return Err(PolygonError::RepeatedVertex(v));
    }
    if let Some(&v) = poly.iter().find(|&&v| !positions[v as usize].is_finite()) {
        return Err(PolygonError::NonFinite(v));
    }
    if poly.len() == 3 {
        out.push([poly[0], poly[1], poly[2]]);
        return Ok(());
    }

    let points: Vec<DVec3> = poly.iter().map(|&v| positions[v as usize]).collect();
    let centre = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let Some(normal) = newell_normal(&points, centre).try_normalize() else {
        // No plane to work in: any triangulation is as (in)valid as another.
        fan(&poly, out);
        return Ok(());
    };
    // Project into the plane; (u, v, normal) is right-handed, so the polygon
    // winds counter-clockwise in 2D (the Newell normal follows its winding).
    let u = normal.any_orthonormal_vector();
    let v = normal.cross(u);
    let flat: Vec<DVec2> = points
        .iter()
        .map(|&p| {
            let d = p - centre;
            DVec2::new(d.dot(u), d.dot(v))
        })
        .collect();
    ear_clip(&poly, &flat, out);
    Ok(())
}

/// The Newell normal of a polygon: twice its vector area, pointing along the
/// right-hand rule of the vertex order; well defined for non-planar polygons.
/// Summed relative to `centre` to limit cancellation far from the origin.
fn newell_normal(points: &[DVec3], centre: DVec3) -> DVec3 {
    let mut n = DVec3::ZERO;
    for (i, &a) in points.iter().enumerate() {
        let b = points[(i + 1) % points.len()];
        n += (a - centre).cross(b - centre);
    }
    n
}

fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len() - 1 {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

/// z component of the 2D cross product.
fn cross2(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Shape quality in `[0, 1]` (1 for equilateral) of the triangle `a b c`,
/// negative for clockwise triangles.
fn quality(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let twice_area = cross2(b - a, c - b);
    let sum_sq = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
    if sum_sq > 0.0 {
        // 4·sqrt(3)·area / Σ edge² with area = twice_area / 2.
        2.0 * 3f64.sqrt() * twice_area / sum_sq
    } else {
        0.0
    }
}

/// Whether `p` lies inside or on the counter-clockwise triangle `a b c`.
fn in_triangle(p: DVec2, a: DVec2, b: DVec2, c: DVec2) -> bool {
    cross2(b - a, p - a) >= 0.0 && cross2(c - b, p - b) >= 0.0 && cross2(a - c, p - c) >= 0.0
}

/// Ear clipping of a counter-clockwise 2D polygon (`flat[k]` is the position
/// of `poly[k]`), cutting the best-shaped valid ear each step.
fn ear_clip(poly: &[u32], flat: &[DVec2], out: &mut Vec<[u32; 3]>) {
    // Positions in `poly`/`flat` of the vertices still in the polygon.
    let mut ring: Vec<usize> = (0..poly.len()).collect();
    while ring.len() > 3 {
        let n = ring.len();
        let corner = |k: usize| (flat[ring[(k + n - 1) % n]], flat[ring[k]], flat[ring[(k + 1) % n]]);
        // A vertex is convex when it turns left by more than rounding noise.
        let convex: Vec<bool> = (0..n)
            .map(|k| {
                let (a, b, c) = corner(k);
                let (e1, e2) = (b - a, c - b);
                cross2(e1, e2) > 1e-12 * e1.length() * e2.length()
            })
            .collect();
        let mut best_ear: Option<(usize, f64)> = None;
        let mut best_convex: Option<(usize, f64)> = None;
        let mut best_any: Option<(usize, f64)> = None;
        for k in 0..n {
            let (a, b, c) = corner(k);
            let q = quality(a, b, c);
            if best_any.is_none_or(|(_, bq)| q > bq) {
                best_any = Some((k, q));
            }
            if !convex[k] {
                continue;
            }
            if best_convex.is_none_or(|(_, bq)| q > bq) {
                best_convex = Some((k, q));
            }
            // Only a non-convex vertex can lie inside an ear of a simple polygon.
            let blocked = (0..n).any(|j| {
                !convex[j] && j != k && j != (k + n - 1) % n && j != (k + 1) % n && in_triangle(flat[ring[j]], a, b, c)
            });
            if !blocked && best_ear.is_none_or(|(_, bq)| q > bq) {
                best_ear = Some((k, q));
            }
        }
        // Without a valid ear (self-intersecting or numerically flat input)
        // cut the best convex corner, or failing that the least bad one.
        let Some((k, _)) = best_ear.or(best_convex).or(best_any) else {
            break;
        };
        out.push([poly[ring[(k + n - 1) % n]], poly[ring[k]], poly[ring[(k + 1) % n]]]);
        ring.remove(k);
    }
    if let [a, b, c] = ring[..] {
        out.push([poly[a], poly[b], poly[c]]);
    }
}
