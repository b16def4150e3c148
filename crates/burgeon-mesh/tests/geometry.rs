//! Geometry helpers: areas, normals, cotangents, mixed Voronoi areas, curvature normal.

use crate::common::Lcg;
use burgeon_mesh::{DVec3, Mesh, geometry, shapes};

fn assert_voronoi_sums_to_area(m: &Mesh) {
    let total = geometry::total_area(m);
    let areas = geometry::mixed_voronoi_areas(m);
    let sum: f64 = areas.iter().sum();
    assert!((sum - total).abs() <= 1e-12 * total, "{sum} vs {total}");
    for v in m.vertices() {
        let a = geometry::mixed_voronoi_area(m, v);
        assert!((a - areas[v.index()]).abs() <= 1e-14 * total);
        assert!(a > 0.0);
    }
}

#[test]
fn mixed_voronoi_areas_sum_to_total_area() {
    assert_voronoi_sums_to_area(&shapes::icosphere(1.3, 3).expect("sphere"));
    assert_voronoi_sums_to_area(&shapes::disk(1.0, 5).expect("disk"));
    assert_voronoi_sums_to_area(&shapes::sheet(2.0, 1.0, 5, 3).expect("sheet")); // right angles
    assert_voronoi_sums_to_area(&shapes::cylinder(1.0, 3.0, 10, 4).expect("tube"));
    // A jittered sheet has many obtuse triangles.
    let mut m = shapes::sheet(1.0, 1.0, 8, 8).expect("sheet");
    let mut rng = Lcg(7);
    let mut obtuse = 0;
    for v in m.vertices().collect::<Vec<_>>() {
        let p = m.position(v);
        m.set_position(v, p + DVec3::new(rng.unit() - 0.5, 0.3 * (rng.unit() - 0.5), rng.unit() - 0.5) * 0.06);
    }
    for f in m.faces() {
        if (0..3).any(|i| geometry::corner_cotangent(&m, f, i) < 0.0) {
            obtuse += 1;
        }
    }
    assert!(obtuse > 10, "only {obtuse} obtuse triangles");
    assert_voronoi_sums_to_area(&m);
}

#[test]
fn obtuse_rule_gives_half_and_quarters() {
    let p = vec![DVec3::new(0.0, 0.0, 0.0), DVec3::new(4.0, 0.0, 0.0), DVec3::new(2.0, 0.0, -0.5)];
    let m = Mesh::from_triangles(p, &[[0, 1, 2]]).expect("tri");
    let f = m.faces().next().expect("face");
    let area = geometry::face_area(&m, f);
    assert!((area - 1.0).abs() < 1e-15);
    assert_eq!(geometry::face_mixed_voronoi_areas(&m, f), [0.25, 0.25, 0.5]);
}

#[test]
fn cotangent_formulas_are_consistent_on_an_icosphere() {
    let r = 2.0;
    let m = shapes::icosphere(r, 3).expect("sphere");
    for f in m.faces() {
        let p = m.face_vertices(f).map(|v| m.position(v));
        let area = geometry::face_area(&m, f);
        // Σ |e_i|² cot θ_i = 4 A, and cot θ = cos θ / sin θ.
        let mut s = 0.0;
        for i in 0..3 {
            let cot = geometry::corner_cotangent(&m, f, i);
            let theta = (p[(i + 1) % 3] - p[i]).angle_between(p[(i + 2) % 3] - p[i]);
            assert!((cot - theta.cos() / theta.sin()).abs() < 1e-10);
            s += p[(i + 1) % 3].distance_squared(p[(i + 2) % 3]) * cot;
        }
        assert!((s - 4.0 * area).abs() < 1e-12 * area.max(1e-30) * 1e3);
        // Normal is outward and has length 2A.
        let n = geometry::face_normal(&m, f);
        assert!((n.length() - 2.0 * area).abs() < 1e-14);
        assert!(n.dot(geometry::face_centroid(&m, f)) > 0.0);
    }
    // Cotangent Laplacian of the position gives the mean-curvature normal 2H n = (2/r) n.
    for v in m.vertices() {
        let k = geometry::mean_curvature_normal(&m, v);
        let n = m.position(v) / r;
        assert!((k.length() - 2.0 / r).abs() < 0.02 * 2.0 / r, "|K| = {}", k.length());
        assert!(k.normalize().dot(n) > 0.999);
        assert!(geometry::vertex_normal(&m, v).dot(n) > 0.999);
    }
    // Edge weights of the cotan Laplacian are positive on this acute mesh.
    assert!(m.edges().all(|e| geometry::edge_cotan_weight(&m, e) > 0.0));
    // Flat mesh: the mean-curvature normal vanishes at interior vertices.
    let d = shapes::disk(1.0, 4).expect("disk");
    for v in d.vertices().filter(|&v| !d.is_boundary_vertex(v)) {
        assert!(geometry::mean_curvature_normal(&d, v).length() < 1e-12);
    }
}

#[test]
fn areas_and_lengths() {
    let m = shapes::sheet(2.0, 3.0, 4, 6).expect("sheet");
    assert!((geometry::total_area(&m) - 6.0).abs() < 1e-12);
    let e = m.edges().next().expect("edge");
    assert!(geometry::edge_length(&m, e) > 0.0);
    let s = shapes::icosphere(1.0, 4).expect("sphere");
    let a = geometry::total_area(&s);
    assert!(a < 4.0 * std::f64::consts::PI && a > 0.99 * 4.0 * std::f64::consts::PI);
    let t = shapes::triangle(1.0, 4).expect("triangle");
    assert!((geometry::mean_edge_length(&t) - 0.25).abs() < 1e-14);
    assert!((geometry::total_area(&t) - 3f64.sqrt() / 4.0).abs() < 1e-14);
}
