//! Seeded random sequences of hundreds of splits, flips and collapses; `validate()` after every operation,
//! attribute columns checked after every operation, `compact()` checked periodically.

use crate::common::{Lcg, boundary_vertex_count};
use burgeon_mesh::{
    EdgeAttr, EdgeTransfer, FaceAttr, FaceTransfer, Mesh, MeshError, VertexAttr, VertexTransfer, geometry, shapes,
};

const STRAIN: f64 = 1.1;

struct Cols {
    x: VertexAttr,
    normal: VertexAttr,
    label: VertexAttr,
    rest: EdgeAttr,
    strained: EdgeAttr,
    edge_label: EdgeAttr,
    face_label: FaceAttr,
    mass: FaceAttr,
}

fn setup(m: &mut Mesh) -> Cols {
    let x = m.add_vertex_attr("x", 1, VertexTransfer::Interpolate, &[]);
    let normal = m.add_vertex_attr("normal", 3, VertexTransfer::UnitVector, &[0.0, 1.0, 0.0]);
    let label = m.add_vertex_attr("label", 1, VertexTransfer::Keep, &[-1.0]);
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let strained = m.add_edge_attr("strained", 1, EdgeTransfer::Metric, &[]);
    let edge_label = m.add_edge_attr("edge_label", 2, EdgeTransfer::Copy, &[]);
    let face_label = m.add_face_attr("face_label", 1, FaceTransfer::Copy, &[]);
    let mass = m.add_face_attr("mass", 1, FaceTransfer::Extensive, &[]);
    for v in m.vertices().collect::<Vec<_>>() {
        let p = m.position(v);
        m.vertex_value_mut(x, v)[0] = p.x;
        let n = geometry::vertex_normal(m, v);
        m.vertex_value_mut(normal, v).copy_from_slice(&n.to_array());
        m.vertex_value_mut(label, v)[0] = v.index() as f64;
    }
    for e in m.edges().collect::<Vec<_>>() {
        let l = geometry::edge_length(m, e);
        m.edge_value_mut(rest, e)[0] = l;
        m.edge_value_mut(strained, e)[0] = STRAIN * l;
        m.edge_value_mut(edge_label, e).copy_from_slice(&[e.index() as f64, 7.0]);
    }
    for f in m.faces().collect::<Vec<_>>() {
        m.face_value_mut(face_label, f)[0] = f.index() as f64;
        m.face_value_mut(mass, f)[0] = geometry::face_area(m, f);
    }
    Cols { x, normal, label, rest, strained, edge_label, face_label, mass }
}

/// Largest relative deviation of a metric column from `scale ×` the current lengths.
fn metric_error(m: &Mesh, a: EdgeAttr, scale: f64) -> f64 {
    m.edges()
        .map(|e| {
            let l = geometry::edge_length(m, e);
            (m.edge_value(a, e)[0] - scale * l).abs() / (scale * l)
        })
        .fold(0.0, f64::max)
}

fn worst_edge(m: &Mesh, a: EdgeAttr, scale: f64) -> String {
    let mut worst = (0.0, None);
    for e in m.edges() {
        let l = geometry::edge_length(m, e);
        let r = (m.edge_value(a, e)[0] - scale * l).abs() / (scale * l);
        if r > worst.0 || r.is_nan() {
            worst = (r, Some(e));
        }
    }
    match worst.1 {
        Some(e) => format!(
            "edge {e} {:?} value {} length {} boundary {}",
            m.edge_vertices(e),
            m.edge_value(a, e)[0],
            geometry::edge_length(m, e),
            m.is_boundary_edge(e)
        ),
        None => String::new(),
    }
}

struct Limits {
    initial_vertices: usize,
    initial_edges: usize,
    initial_faces: usize,
    mass: f64,
}

fn check_columns(m: &Mesh, c: &Cols, lim: &Limits, metric_tol: f64) {
    for v in m.vertices() {
        assert_eq!(m.vertex_value(c.x, v)[0], m.position(v).x, "interpolated x column drifted at vertex {v}");
        let n = m.vertex_value(c.normal, v);
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-12, "normal column not unit at {v}");
        let l = m.vertex_value(c.label, v)[0];
        assert!(l >= 0.0 && l < lim.initial_vertices as f64 && l.fract() == 0.0);
    }
    for e in m.edges() {
        let l = m.edge_value(c.edge_label, e);
        assert!(l[0] >= 0.0 && l[0] < lim.initial_edges as f64 && l[1] == 7.0);
    }
    for f in m.faces() {
        let l = m.face_value(c.face_label, f)[0];
        assert!(l >= 0.0 && l < lim.initial_faces as f64 && l.fract() == 0.0);
    }
    let err = metric_error(m, c.rest, 1.0);
    assert!(err <= metric_tol, "unstressed metric drifted: {err:e} ({})", worst_edge(m, c.rest, 1.0));
    let err = metric_error(m, c.strained, STRAIN);
    assert!(err <= metric_tol, "strained metric lost its strain: {err:e}");
    let mass: f64 = m.faces().map(|f| m.face_value(c.mass, f)[0]).sum();
    assert!((mass - lim.mass).abs() <= 1e-12 * lim.mass, "extensive column not conserved: {mass} vs {}", lim.mass);
}

/// What a remesher would check before flipping: both new faces oriented like the old pair (a convex quad
/// on a flat mesh) and not slivers (every angle of the new faces at least 3°).
fn geometric_flip_ok(m: &Mesh, e: burgeon_mesh::EdgeId) -> bool {
    let [Some(c), Some(d)] = m.edge_opposite_vertices(e) else {
        return false;
    };
    let [a, b] = m.edge_vertices(e).map(|v| m.position(v));
    let (c, d) = (m.position(c), m.position(d));
    let old = (b - a).cross(c - a) + (a - b).cross(d - b);
    let n1 = (b - d).cross(c - d); // (d, b, c)
    let n2 = (a - c).cross(d - c); // (c, a, d)
    let min_angle = |p: [burgeon_mesh::DVec3; 3]| {
        (0..3).map(|i| (p[(i + 1) % 3] - p[i]).angle_between(p[(i + 2) % 3] - p[i])).fold(f64::INFINITY, f64::min)
    };
    let ok_angle = 3f64.to_radians();
    n1.dot(old) > 0.0 && n2.dot(old) > 0.0 && min_angle([d, b, c]) > ok_angle && min_angle([c, a, d]) > ok_angle
}

fn check_compact(m: &mut Mesh, c: &Cols) {
    let old = m.clone();
    let remap = m.compact();
    m.validate().expect("valid after compact");
    assert_eq!(remap.vertices.len(), old.vertex_capacity());
    assert_eq!(remap.edges.len(), old.edge_capacity());
    assert_eq!(remap.faces.len(), old.face_capacity());
    assert_eq!(m.vertex_capacity(), old.vertex_count());
    assert_eq!(m.edge_capacity(), old.edge_count());
    assert_eq!(m.face_capacity(), old.face_count());
    let dense: Vec<usize> = remap.vertices.iter().flatten().map(|v| v.index()).collect();
    assert_eq!(dense, (0..old.vertex_count()).collect::<Vec<_>>());
    for (i, n) in remap.vertices.iter().enumerate() {
        let v = burgeon_mesh::VertexId::new(i);
        assert_eq!(n.is_some(), old.is_vertex_live(v));
        if let Some(n) = *n {
            assert_eq!(m.position(n), old.position(v));
            assert_eq!(m.vertex_value(c.normal, n), old.vertex_value(c.normal, v));
            assert_eq!(m.is_boundary_vertex(n), old.is_boundary_vertex(v));
        }
    }
    for (i, n) in remap.edges.iter().enumerate() {
        let e = burgeon_mesh::EdgeId::new(i);
        assert_eq!(n.is_some(), old.is_edge_live(e));
        if let Some(n) = *n {
            let ov = old.edge_vertices(e).map(|v| remap.vertex(v));
            assert_eq!(ov, m.edge_vertices(n).map(Some));
            assert_eq!(m.edge_value(c.rest, n), old.edge_value(c.rest, e));
        }
    }
    for (i, n) in remap.faces.iter().enumerate() {
        let f = burgeon_mesh::FaceId::new(i);
        assert_eq!(n.is_some(), old.is_face_live(f));
        if let Some(n) = *n {
            assert_eq!(old.face_edges(f).map(|e| remap.edge(e)), m.face_edges(n).map(Some));
            assert_eq!(m.face_value(c.mass, n), old.face_value(c.mass, f));
        }
    }
    let mapped: Vec<[u32; 3]> = old
        .triangles()
        .into_iter()
        .map(|t| t.map(|v| remap.vertices[v as usize].map_or(u32::MAX, |n| n.raw())))
        .collect();
    assert_eq!(mapped, m.triangles());
    assert!(m.triangles().iter().flatten().all(|&v| (v as usize) < m.vertex_count()));
}

#[derive(Default, Debug)]
struct Stats {
    splits: usize,
    flips: usize,
    collapses: usize,
    refused: usize,
    undone: usize,
    boundary_splits: usize,
    boundary_collapses: usize,
}

fn run(mut m: Mesh, seed: u64, steps: usize, metric_tol: f64) -> Stats {
    let cols = setup(&mut m);
    let lim = Limits {
        initial_vertices: m.vertex_count(),
        initial_edges: m.edge_count(),
        initial_faces: m.face_count(),
        mass: geometry::total_area(&m),
    };
    check_columns(&m, &cols, &lim, metric_tol);
    let chi = m.euler_characteristic();
    let mut rng = Lcg(seed);
    let mut st = Stats::default();
    for step in 0..steps {
        let e = rng.edge(&m);
        let on_boundary = m.is_boundary_edge(e);
        let nb = boundary_vertex_count(&m);
        let before = m.clone();
        let roll = rng.below(100);
        // Keep the mesh from growing without bound: split less when it got large.
        let split_share = if m.face_count() > 3 * lim.initial_faces { 20 } else { 40 };
        let (kind, result) = if roll < split_share {
            ("split", m.split_edge(e).map(|_| ()))
        } else if roll < 70 {
            if !geometric_flip_ok(&m, e) {
                continue;
            }
            ("flip", m.flip_edge(e).map(|_| ()))
        } else {
            ("collapse", m.collapse_edge(e).map(|_| ()))
        };
        // Quality policy of a remesher: undo any operation that leaves a sliver (an angle below 8°). Slivers
        // make the lengths of a triangle an ill-conditioned description of its shape, so no metric rule can
        // stay exact to 1e-12 on them.
        let result = match result {
            Ok(()) if crate::common::min_angle(&m) < 8f64.to_radians() => {
                m.validate().expect("valid before undo");
                m = before.clone();
                st.undone += 1;
                continue;
            }
            r => r,
        };
        match result {
            Ok(()) => {
                if let Err(err) = m.validate() {
                    panic!("step {step}: {kind} of edge {e} broke the mesh: {err}");
                }
                let delta = boundary_vertex_count(&m) as i64 - nb as i64;
                let expected = match (kind, on_boundary) {
                    ("split", true) => 1,
                    ("collapse", true) => -1,
                    _ => 0,
                };
                assert_eq!(delta, expected, "step {step}: {kind} changed the boundary by {delta}");
                assert_eq!(m.euler_characteristic(), chi);
                check_columns(&m, &cols, &lim, metric_tol);
                match kind {
                    "split" => {
                        st.splits += 1;
                        st.boundary_splits += usize::from(on_boundary);
                    }
                    "flip" => st.flips += 1,
                    _ => {
                        st.collapses += 1;
                        st.boundary_collapses += usize::from(on_boundary);
                    }
                }
            }
            Err(MeshError::OperationRefused(_)) => {
                st.refused += 1;
                assert!(m == before, "step {step}: refused {kind} modified the mesh");
                assert_eq!(m.triangles(), before.triangles());
            }
            Err(other) => panic!("step {step}: {kind} failed with {other}"),
        }
        if step % 97 == 96 {
            check_compact(&mut m, &cols);
            check_columns(&m, &cols, &lim, metric_tol);
        }
    }
    check_compact(&mut m, &cols);
    st
}

fn assert_busy(st: &Stats, boundary: bool) {
    eprintln!("{st:?}");
    assert!(st.splits >= 60, "{st:?}");
    assert!(st.flips >= 30, "{st:?}");
    assert!(st.collapses >= 30, "{st:?}");
    if boundary {
        assert!(st.boundary_splits >= 3 && st.boundary_collapses >= 1, "{st:?}");
    }
}

#[test]
fn random_ops_on_a_flat_sheet() {
    for seed in [1, 2, 3] {
        let st = run(shapes::sheet(2.0, 1.5, 8, 6).expect("sheet"), seed, 1000, 1e-12);
        assert_busy(&st, true);
    }
}

#[test]
fn random_ops_on_a_disk() {
    for seed in [11, 12] {
        let st = run(shapes::disk(1.0, 5).expect("disk"), seed, 1000, 1e-12);
        assert_busy(&st, true);
    }
}

#[test]
fn random_ops_on_an_icosphere() {
    // Every triangle is planar, so the layout rules are exact on curved meshes too.
    for seed in [21, 22] {
        let st = run(shapes::icosphere(1.0, 2).expect("sphere"), seed, 1000, 1e-12);
        assert_busy(&st, false);
    }
}

#[test]
fn random_ops_on_a_cylinder() {
    let st = run(shapes::cylinder(1.0, 2.0, 12, 6).expect("tube"), 31, 500, 1e-12);
    assert_busy(&st, true);
}

/// Purely topological stress: flips without any geometric guard (folds allowed), on a small closed mesh and a
/// small disk, where many operations hit the legality limits.
#[test]
fn unguarded_random_ops_stay_valid() {
    for (mesh, seed) in [
        (shapes::icosphere(1.0, 0).expect("ico"), 5u64),
        (shapes::disk(1.0, 2).expect("disk"), 6),
        (shapes::triangle(1.0, 3).expect("tri"), 7),
    ] {
        let mut m = mesh;
        let mut rng = Lcg(seed);
        let (mut ok, mut refused) = (0, 0);
        for step in 0..800 {
            let e = rng.edge(&m);
            let before = m.clone();
            let r = match rng.below(3) {
                0 if m.face_count() < 200 => m.split_edge(e).map(|_| ()),
                1 => m.flip_edge(e).map(|_| ()),
                _ => m.collapse_edge(e).map(|_| ()),
            };
            match r {
                Ok(()) => {
                    ok += 1;
                    if let Err(err) = m.validate() {
                        panic!("step {step}: edge {e}: {err}");
                    }
                }
                Err(MeshError::OperationRefused(_)) => {
                    refused += 1;
                    assert!(m == before);
                }
                Err(other) => panic!("unexpected error {other}"),
            }
        }
        assert!(ok > 200 && refused > 20, "ok {ok}, refused {refused}");
        m.compact();
        m.validate().expect("valid after compact");
    }
}
