//! Illegal operations are refused with `OperationRefused` and leave the mesh bit-identical.

use crate::common::Lcg;
use burgeon_mesh::{DVec3, EdgeId, EdgeTransfer, FaceTransfer, Mesh, MeshError, VertexId, VertexTransfer, shapes};

/// Adds a few columns with distinctive values so that "bit-identical" covers them too.
fn decorate(m: &mut Mesh) {
    let x = m.add_vertex_attr("x", 1, VertexTransfer::Interpolate, &[]);
    let l = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let f = m.add_face_attr("mass", 1, FaceTransfer::Extensive, &[]);
    for v in m.vertices().collect::<Vec<_>>() {
        m.vertex_value_mut(x, v)[0] = m.position(v).x;
    }
    for e in m.edges().collect::<Vec<_>>() {
        // A mildly, non-uniformly stressed metric.
        let len = burgeon_mesh::geometry::edge_length(m, e);
        m.edge_value_mut(l, e)[0] = len * (1.0 + 0.01 * (e.index() % 7) as f64);
    }
    for g in m.faces().collect::<Vec<_>>() {
        m.face_value_mut(f, g)[0] = 0.5 + g.index() as f64;
    }
}

/// Runs `op`, expects a refusal whose message contains `needle`, and checks the mesh is unchanged.
fn assert_refused<T: std::fmt::Debug>(m: &mut Mesh, needle: &str, op: impl FnOnce(&mut Mesh) -> Result<T, MeshError>) {
    let before = m.clone();
    let tris = m.triangles();
    let cols: Vec<Vec<f64>> = m
        .vertex_attrs()
        .map(|a| m.vertex_attr(a).to_vec())
        .chain(m.edge_attrs().map(|a| m.edge_attr(a).to_vec()))
        .chain(m.face_attrs().map(|a| m.face_attr(a).to_vec()))
        .collect();
    match op(m) {
        Err(MeshError::OperationRefused(msg)) => {
            assert!(msg.contains(needle), "{msg:?} should contain {needle:?}")
        }
        other => panic!("expected a refusal containing {needle:?}, got {other:?}"),
    }
    assert!(*m == before, "refused operation modified the mesh");
    assert_eq!(m.triangles(), tris);
    let after: Vec<Vec<f64>> = m
        .vertex_attrs()
        .map(|a| m.vertex_attr(a).to_vec())
        .chain(m.edge_attrs().map(|a| m.edge_attr(a).to_vec()))
        .chain(m.face_attrs().map(|a| m.face_attr(a).to_vec()))
        .collect();
    assert_eq!(cols, after);
    m.validate().expect("still valid");
}

fn tetra() -> Mesh {
    let p = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(0.0, 0.0, 1.0),
    ];
    Mesh::from_triangles(p, &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).expect("tetra")
}

/// Centre 0 with a ring of 6 boundary vertices 1..=6 in the XY plane (normals +Z).
fn hexagon_fan() -> Mesh {
    let mut p = vec![DVec3::ZERO];
    for i in 0..6 {
        let t = std::f64::consts::TAU * i as f64 / 6.0;
        p.push(DVec3::new(t.cos(), t.sin(), 0.0));
    }
    let tris: Vec<[u32; 3]> = (0..6u32).map(|i| [0, 1 + i, 1 + (i + 1) % 6]).collect();
    Mesh::from_triangles(p, &tris).expect("fan")
}

fn edge(m: &Mesh, a: u32, b: u32) -> EdgeId {
    m.find_edge(VertexId::new(a as usize), VertexId::new(b as usize)).expect("edge exists")
}

#[test]
fn dead_edges_are_refused() {
    let mut m = shapes::disk(1.0, 3).expect("disk");
    decorate(&mut m);
    let candidates: Vec<EdgeId> = m.edges().filter(|&e| !m.is_boundary_edge(e)).collect();
    let e = candidates.into_iter().find(|&e| m.collapse_edge(e).is_ok()).expect("some collapse succeeds");
    m.validate().expect("valid");
    assert!(!m.is_edge_live(e));
    assert_refused(&mut m, "not a live edge", |m| m.split_edge(e));
    assert_refused(&mut m, "not a live edge", |m| m.flip_edge(e));
    assert_refused(&mut m, "not a live edge", |m| m.collapse_edge(e));
    let far = EdgeId::new(1_000_000);
    assert_refused(&mut m, "not a live edge", |m| m.split_edge(far));
}

#[test]
fn flip_of_a_boundary_edge_is_refused() {
    let mut m = shapes::sheet(1.0, 1.0, 3, 3).expect("sheet");
    decorate(&mut m);
    let boundary: Vec<EdgeId> = m.edges().filter(|&e| m.is_boundary_edge(e)).collect();
    assert_eq!(boundary.len(), 12);
    for e in boundary {
        assert_refused(&mut m, "boundary edge", |m| m.flip_edge(e));
    }
}

#[test]
fn flip_onto_an_existing_edge_is_refused() {
    // On a tetrahedron every flip is illegal (valence and existing edge at once).
    let mut m = tetra();
    decorate(&mut m);
    for e in m.edges().collect::<Vec<_>>() {
        assert_refused(&mut m, "flip: edge", |m| m.flip_edge(e));
    }
    // Random flips on an icosphere run into existing edges between vertices of valence > 3.
    let mut m = shapes::icosphere(1.0, 1).expect("ico");
    decorate(&mut m);
    let mut rng = Lcg(4);
    let mut found = 0;
    for _ in 0..2000 {
        let e = rng.edge(&m);
        let before = m.clone();
        match m.flip_edge(e) {
            Ok(same) => {
                assert_eq!(same, e);
                m.validate().expect("valid");
            }
            Err(MeshError::OperationRefused(msg)) => {
                assert!(m == before, "{msg}");
                if msg.contains("already exists") {
                    found += 1;
                    assert_refused(&mut m, "already exists", |m| m.flip_edge(e));
                }
            }
            Err(other) => panic!("{other}"),
        }
    }
    assert!(found > 0, "no existing-edge refusal was provoked");
}

#[test]
fn flip_below_valence_three_is_refused() {
    // Icosahedron: valence 5 everywhere; random flips drive some vertices down to 3, whose edges then
    // cannot flip (the valence check comes before the existing-edge check, which would also refuse).
    let mut m = shapes::icosphere(1.0, 0).expect("ico");
    decorate(&mut m);
    let mut rng = Lcg(3);
    let mut found = 0;
    for _ in 0..400 {
        let e = rng.edge(&m);
        let before = m.clone();
        match m.flip_edge(e) {
            Ok(_) => m.validate().expect("valid"),
            Err(MeshError::OperationRefused(msg)) => {
                assert!(m == before);
                if msg.contains("valence") {
                    found += 1;
                    let [a, b] = m.edge_vertices(e);
                    assert!(m.valence(a) == 3 || m.valence(b) == 3);
                    assert_refused(&mut m, "valence", |m| m.flip_edge(e));
                }
            }
            Err(other) => panic!("{other}"),
        }
        assert!(m.vertices().all(|v| m.valence(v) >= 3));
    }
    assert!(found > 0, "no valence refusal was provoked");
}

#[test]
fn collapse_refusals() {
    // Fewer than 4 faces would remain.
    let mut t = tetra();
    decorate(&mut t);
    for e in t.edges().collect::<Vec<_>>() {
        assert_refused(&mut t, "fewer than 4 faces", |m| m.collapse_edge(e));
    }

    // Interior edge with both endpoints on the boundary (a sheet one cell deep has only boundary vertices).
    let mut s = shapes::sheet(3.0, 1.0, 3, 1).expect("strip");
    decorate(&mut s);
    let interior: Vec<EdgeId> = s.edges().filter(|&e| !s.is_boundary_edge(e)).collect();
    assert_eq!(interior.len(), 5);
    for e in interior {
        assert_refused(&mut s, "both endpoints are on the boundary", |m| m.collapse_edge(e));
    }

    // Collapsing into the boundary would flip a face: pull ring vertex 2 of the fan towards the centre.
    let mut f = hexagon_fan();
    decorate(&mut f);
    f.set_position(VertexId::new(2), DVec3::new(0.3, 0.1, 0.0));
    f.validate().expect("still a valid fan");
    let e = edge(&f, 0, 1);
    assert_refused(&mut f, "flip or degenerate face", |m| m.collapse_edge(e));
    // The untouched fan collapses fine, keeping the survivor at the boundary vertex.
    let mut g = hexagon_fan();
    decorate(&mut g);
    let e = edge(&g, 0, 1);
    let p1 = g.position(VertexId::new(1));
    let s = g.collapse_edge(e).expect("collapse into the boundary");
    g.validate().expect("valid");
    assert_eq!(s, VertexId::new(1));
    assert_eq!(g.position(s), p1);
    assert_eq!(g.face_count(), 4);
    // Now a triangle fan of 4 around vertex 1: every collapse would leave < 4 faces.
    for e in g.edges().collect::<Vec<_>>() {
        assert_refused(&mut g, "", |m| m.collapse_edge(e));
    }

    // An ear: boundary edge (1, 4) of face (1, 4, 2), vertex 4 of valence 2: the collapse is legal.
    let p = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(2.0, 0.5, 0.0),
        DVec3::new(-1.0, 0.5, 0.0),
        DVec3::new(0.5, -1.0, 0.0),
    ];
    let mut q = Mesh::from_triangles(p, &[[0, 1, 2], [0, 2, 3], [1, 4, 2], [3, 5, 0], [1, 0, 6]])
        .expect("square with three ears");
    decorate(&mut q);
    let e = edge(&q, 1, 4);
    let nb = crate::common::boundary_vertex_count(&q);
    q.collapse_edge(e).expect("ear collapse");
    q.validate().expect("valid");
    assert_eq!(crate::common::boundary_vertex_count(&q), nb - 1);

    // A lone triangle next to a closed tetrahedron: collapsing one of its edges would leave its third
    // vertex on a dangling edge (and its boundary loop with 2 vertices).
    let mut p: Vec<DVec3> = (0..4).map(|i| tetra().position(VertexId::new(i))).collect();
    p.extend([DVec3::new(5.0, 0.0, 0.0), DVec3::new(6.0, 0.0, 0.0), DVec3::new(5.0, 1.0, 0.0)]);
    let mut lone =
        Mesh::from_triangles(p, &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [4, 5, 6]]).expect("tetra + triangle");
    decorate(&mut lone);
    for (a, b) in [(4, 5), (5, 6), (6, 4)] {
        let e = edge(&lone, a, b);
        assert_refused(&mut lone, "dangling", |m| m.collapse_edge(e));
    }
}

#[test]
fn collapse_failing_the_link_condition_is_refused() {
    // Create an interior vertex of valence 3 by flips, then collapse an edge between two of its neighbours:
    // the valence-3 vertex is a common neighbour that is not opposite the edge... unless the edge is one of
    // its own triangle's, so search for the configuration.
    let mut m = shapes::icosphere(1.0, 1).expect("ico");
    decorate(&mut m);
    let mut rng = Lcg(9);
    let mut found = 0;
    for _ in 0..3000 {
        if found >= 3 {
            break;
        }
        let e = rng.edge(&m);
        let _ = m.flip_edge(e);
        m.validate().expect("valid");
        for v in m.vertices().collect::<Vec<_>>() {
            if m.valence(v) != 3 {
                continue;
            }
            let nb = m.vertex_neighbors(v);
            for i in 0..3 {
                let (x, y) = (nb[i], nb[(i + 1) % 3]);
                let Some(exy) = m.find_edge(x, y) else {
                    continue;
                };
                // v is opposite exy on one side; the third neighbour is a common neighbour of x and y.
                let before = m.clone();
                match m.collapse_edge(exy) {
                    Err(MeshError::OperationRefused(msg)) => {
                        assert!(m == before);
                        if msg.contains("link condition") {
                            found += 1;
                        }
                    }
                    other => {
                        panic!("collapse next to a valence-3 vertex must be refused, got {other:?}")
                    }
                }
            }
        }
    }
    assert!(found >= 3, "found only {found} link-condition refusals");
}
