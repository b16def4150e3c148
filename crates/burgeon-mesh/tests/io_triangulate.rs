//! Ear-clipping triangulation of polygons.

use std::f64::consts::TAU;

use burgeon_mesh::io::triangulate_polygon;
use glam::{DQuat, DVec3};
use proptest::prelude::*;

/// Twice the vector area of the polygon (its Newell normal).
fn polygon_normal(points: &[DVec3]) -> DVec3 {
    let c = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    (0..points.len()).map(|i| (points[i] - c).cross(points[(i + 1) % points.len()] - c)).sum()
}

/// Checks that `triangles` is a valid triangulation of the simple polygon
/// `0..n` over `positions`: n - 2 triangles of polygon vertices, each facing
/// the polygon's way, with (projected) areas summing to the polygon's area:
/// positive pieces that add up to the whole cannot overlap.
fn check_triangulation(positions: &[DVec3], triangles: &[[u32; 3]]) {
    let n = positions.len();
    assert_eq!(triangles.len(), n - 2);
    let normal = polygon_normal(positions);
    let unit = normal.normalize();
    let mut area = 0.0;
    for t in triangles {
        assert!(t.iter().all(|&v| (v as usize) < n));
        assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{t:?}");
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let tn = (b - a).cross(c - a);
        assert!(tn.dot(unit) > 0.0, "triangle {t:?} does not face the polygon's way: {tn} vs {normal}");
        // Vector areas add up over any triangulation of the boundary, also
        // for a slightly non-planar polygon.
        area += tn.dot(unit);
    }
    let expected = normal.length();
    assert!((area - expected).abs() <= 1e-9 * expected, "triangles cover {area}, polygon {expected}");
}

fn concave_pentagon() -> Vec<DVec3> {
    vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(2.0, 2.0, 0.0),
        DVec3::new(1.0, 0.5, 0.0),
        DVec3::new(0.0, 2.0, 0.0),
    ]
}

#[test]
fn triangle_is_passed_through() {
    let positions = [DVec3::ZERO, DVec3::X, DVec3::Y];
    let mut out = Vec::new();
    triangulate_polygon(&positions, &[2, 0, 1], &mut out).expect("triangle");
    assert_eq!(out, vec![[2, 0, 1]]);
}

#[test]
fn concave_pentagon_starting_anywhere() {
    let positions = concave_pentagon();
    for start in 0..5u32 {
        let polygon: Vec<u32> = (0..5).map(|k| (start + k) % 5).collect();
        let mut out = Vec::new();
        triangulate_polygon(&positions, &polygon, &mut out).expect("pentagon");
        check_triangulation(&positions, &out);
    }
}

#[test]
fn convex_quad_is_split_along_its_better_diagonal() {
    // A long thin rhombus: the short diagonal gives far better triangles.
    let positions = [
        DVec3::new(-10.0, 0.0, 0.0),
        DVec3::new(0.0, -1.0, 0.0),
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ];
    let mut out = Vec::new();
    triangulate_polygon(&positions, &[0, 1, 2, 3], &mut out).expect("quad");
    check_triangulation(&positions, &out);
    assert!(out.iter().all(|t| t.contains(&1) && t.contains(&3)), "{out:?}");
}

#[test]
fn collinear_vertices_on_an_edge_give_no_flat_triangles() {
    // A square with an extra vertex in the middle of each of two edges.
    let positions = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(2.0, 2.0, 0.0),
        DVec3::new(1.0, 2.0, 0.0),
        DVec3::new(0.0, 2.0, 0.0),
    ];
    let mut out = Vec::new();
    triangulate_polygon(&positions, &[0, 1, 2, 3, 4, 5], &mut out).expect("hexagon");
    check_triangulation(&positions, &out);
}

#[test]
fn errors() {
    let positions = concave_pentagon();
    let mut out = Vec::new();
    assert!(triangulate_polygon(&positions, &[0, 1], &mut out).is_err());
    assert!(triangulate_polygon(&positions, &[0, 1, 1], &mut out).is_err());
    assert!(triangulate_polygon(&positions, &[0, 1, 2, 0, 3, 4], &mut out).is_err());
    let err = triangulate_polygon(&positions, &[0, 1, 9], &mut out).expect_err("out of range");
    assert!(err.contains('9'), "{err}");
    let mut nan = positions.clone();
    nan[2].z = f64::NAN;
    assert!(triangulate_polygon(&nan, &[0, 1, 2, 3], &mut out).is_err());
    assert!(out.is_empty(), "nothing appended on error");
}

#[test]
fn zero_area_polygon_is_fanned() {
    let positions = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0, DVec3::X * 3.0];
    let mut out = Vec::new();
    triangulate_polygon(&positions, &[0, 1, 2, 3], &mut out).expect("flat polygon");
    assert_eq!(out.len(), 2);
}

#[test]
fn self_intersecting_polygon_still_gives_n_minus_2_triangles() {
    // A bow-tie quad.
    let positions =
        [DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 1.0, 0.0)];
    let mut out = Vec::new();
    triangulate_polygon(&positions, &[0, 1, 2, 3], &mut out).expect("bow-tie");
    assert_eq!(out.len(), 2);
}

proptest! {
    /// Random star-shaped (hence simple) polygons, possibly very concave, in
    /// random orientations and places, slightly non-planar.
    #[test]
    fn star_shaped_polygons(
        radii in prop::collection::vec(0.2f64..1.0, 4..24),
        jitter in prop::collection::vec(-0.3f64..0.3, 24),
        bumps in prop::collection::vec(-1e-3f64..1e-3, 24),
        axis in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        angle in 0.0f64..TAU,
        offset in (-100.0f64..100.0, -100.0f64..100.0, -100.0f64..100.0),
    ) {
        let n = radii.len();
        let axis = DVec3::new(axis.0, axis.1, axis.2).try_normalize().unwrap_or(DVec3::Z);
        let rotation = DQuat::from_axis_angle(axis, angle);
        let offset = DVec3::new(offset.0, offset.1, offset.2);
        let positions: Vec<DVec3> = (0..n)
            .map(|i| {
                let a = (i as f64 + 0.5 + jitter[i]) * TAU / n as f64;
                let local = DVec3::new(radii[i] * a.cos(), radii[i] * a.sin(), bumps[i]);
                rotation * local + offset
            })
            .collect();
        let polygon: Vec<u32> = (0..n as u32).collect();
        let mut out = Vec::new();
        triangulate_polygon(&positions, &polygon, &mut out).expect("simple polygon");
        check_triangulation(&positions, &out);
    }
}
