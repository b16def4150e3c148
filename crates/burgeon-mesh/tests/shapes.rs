//! Built-in shapes: validity, counts, Euler characteristic, orientation, edge-length spread, parameter checks.

use crate::common::{edge_length_range, min_angle};
use burgeon_mesh::{DVec3, Mesh, MeshError, geometry, shapes};

fn check_counts(mesh: &Mesh, v: usize, f: usize, chi: i64) {
    mesh.validate().expect("shape must validate");
    assert_eq!(mesh.vertex_count(), v, "vertex count");
    assert_eq!(mesh.face_count(), f, "face count");
    assert_eq!(mesh.euler_characteristic(), chi, "Euler characteristic");
    assert_eq!(mesh.vertex_count() as i64 - mesh.edge_count() as i64 + mesh.face_count() as i64, chi);
}

fn assert_normals(mesh: &Mesh, outward: impl Fn(DVec3) -> DVec3) {
    for f in mesh.faces() {
        let n = geometry::face_unit_normal(mesh, f);
        let c = geometry::face_centroid(mesh, f);
        assert!(n.dot(outward(c)) > 0.5, "face {f} normal {n} does not point along {}", outward(c));
    }
}

fn assert_spread(mesh: &Mesh, max_ratio: f64) {
    let (lo, hi) = edge_length_range(mesh);
    assert!(lo > 0.0 && hi / lo < max_ratio, "edge lengths {lo}..{hi}");
}

#[test]
fn icosphere_counts_orientation_and_spread() {
    for s in 0..=4u32 {
        let m = shapes::icosphere(2.0, s).expect("icosphere");
        let p = 4usize.pow(s);
        check_counts(&m, 10 * p + 2, 20 * p, 2);
        assert_eq!(m.edge_count(), 30 * p);
        assert!(m.boundary_loops().is_empty());
        assert_normals(&m, |c| c.normalize());
        for v in m.vertices() {
            assert!((m.position(v).length() - 2.0).abs() < 1e-12);
        }
        assert_spread(&m, 1.3);
        assert!(min_angle(&m) > 50f64.to_radians());
    }
}

#[test]
fn disk_counts_orientation_and_spread() {
    for n in 1..=8u32 {
        let m = shapes::disk(1.5, n).expect("disk");
        let n = n as usize;
        check_counts(&m, 1 + 3 * n * (n + 1), 6 * n * n, 1);
        assert_normals(&m, |_| DVec3::Y);
        for v in m.vertices() {
            assert_eq!(m.position(v).y, 0.0);
        }
        let loops = m.boundary_loops();
        assert_eq!(loops.len(), 1);
        assert_eq!(loops[0].len(), 6 * n, "boundary = outer ring");
        for &v in &loops[0] {
            assert!((m.position(v).length() - 1.5).abs() < 1e-12);
        }
        assert_spread(&m, 1.6);
        assert!(min_angle(&m) > 40f64.to_radians(), "ring {n}");
    }
}

#[test]
fn sheet_counts_orientation_and_spread() {
    let m = shapes::sheet(3.0, 2.0, 6, 4).expect("sheet");
    check_counts(&m, 7 * 5, 2 * 6 * 4, 1);
    assert_normals(&m, |_| DVec3::Y);
    let (lo, hi) = m.bbox();
    assert!((lo - DVec3::new(-1.5, 0.0, -1.0)).length() < 1e-12);
    assert!((hi - DVec3::new(1.5, 0.0, 1.0)).length() < 1e-12);
    assert_eq!(m.boundary_loops()[0].len(), 2 * (6 + 4));
    assert_spread(&m, 1.5);
    // Alternating diagonals: both diagonal directions occur.
    let mut dirs = [0usize; 2];
    for e in m.edges() {
        let [a, b] = m.edge_vertices(e).map(|v| m.position(v));
        let d = b - a;
        if d.x != 0.0 && d.z != 0.0 {
            dirs[usize::from(d.x * d.z > 0.0)] += 1;
        }
    }
    assert_eq!(dirs[0], 12);
    assert_eq!(dirs[1], 12);
}

#[test]
fn triangle_counts_orientation_and_spread() {
    for s in 1..=6u32 {
        let m = shapes::triangle(2.0, s).expect("triangle");
        let su = s as usize;
        check_counts(&m, (su + 1) * (su + 2) / 2, su * su, 1);
        assert_normals(&m, |_| DVec3::Y);
        let centroid: DVec3 = m.vertices().map(|v| m.position(v)).sum::<DVec3>();
        assert!(centroid.length() < 1e-12 * m.vertex_count() as f64);
        let (lo, hi) = edge_length_range(&m);
        assert!((lo - 2.0 / s as f64).abs() < 1e-12 && (hi - 2.0 / s as f64).abs() < 1e-12);
        assert_eq!(m.boundary_loops()[0].len(), 3 * su);
    }
}

#[test]
fn cylinder_counts_orientation_and_spread() {
    let around = 24u32;
    let radius = 1.0;
    let step = std::f64::consts::TAU * radius / around as f64;
    let along = 10u32;
    let height = along as f64 * step * 3f64.sqrt() / 2.0;
    let m = shapes::cylinder(radius, height, around, along).expect("cylinder");
    check_counts(&m, 24 * 11, 2 * 24 * 10, 0);
    assert_normals(&m, |c| DVec3::new(c.x, 0.0, c.z).normalize());
    let loops = m.boundary_loops();
    assert_eq!(loops.len(), 2);
    assert!(loops.iter().all(|l| l.len() == 24));
    assert_spread(&m, 1.05);
    let (lo, hi) = m.bbox();
    assert!(lo.y.abs() < 1e-15 && (hi.y - height).abs() < 1e-12);
    // Odd "along" also works (staggering wraps consistently).
    let odd = shapes::cylinder(1.0, 1.0, 3, 3).expect("small cylinder");
    check_counts(&odd, 12, 18, 0);
    assert_normals(&odd, |c| DVec3::new(c.x, 0.0, c.z).normalize());
}

#[test]
fn invalid_parameters_are_refused() {
    let cases: Vec<(Result<Mesh, MeshError>, &str)> = vec![
        (shapes::icosphere(0.0, 1), "radius"),
        (shapes::icosphere(f64::NAN, 1), "radius"),
        (shapes::icosphere(1.0, 11), "subdivisions"),
        (shapes::disk(-1.0, 3), "radius"),
        (shapes::disk(1.0, 0), "rings"),
        (shapes::sheet(0.0, 1.0, 2, 2), "width"),
        (shapes::sheet(1.0, f64::INFINITY, 2, 2), "depth"),
        (shapes::sheet(1.0, 1.0, 0, 2), "nx"),
        (shapes::sheet(1.0, 1.0, 2, 0), "nz"),
        (shapes::sheet(1.0, 1.0, 100_000, 100_000), "vertices"),
        (shapes::triangle(1.0, 0), "subdivisions"),
        (shapes::triangle(-2.0, 3), "side"),
        (shapes::cylinder(1.0, 1.0, 2, 3), "around"),
        (shapes::cylinder(1.0, 1.0, 8, 0), "along"),
        (shapes::cylinder(1.0, 0.0, 8, 2), "height"),
    ];
    for (r, word) in cases {
        match r {
            Err(MeshError::Invalid(msg)) => {
                assert!(msg.contains(word), "{msg:?} should mention {word}")
            }
            other => panic!("expected Invalid mentioning {word}, got {other:?}"),
        }
    }
}
