//! Attribute transfer rules checked against hand-computed values, plus the attribute-column API.

use burgeon_mesh::{
    DVec3, EdgeId, EdgeTransfer, FaceTransfer, Mesh, MeshError, VertexId, VertexTransfer, geometry, shapes,
};

fn v(i: usize) -> VertexId {
    VertexId::new(i)
}

fn edge(m: &Mesh, a: usize, b: usize) -> EdgeId {
    m.find_edge(v(a), v(b)).expect("edge exists")
}

/// Unit square 0 (0,0,0), 1 (1,0,0), 2 (1,0,1), 3 (0,0,1) in XZ with diagonal (0, 2); normals +Y.
fn square() -> Mesh {
    let p = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 1.0),
        DVec3::new(0.0, 0.0, 1.0),
    ];
    Mesh::from_triangles(p, &[[0, 2, 1], [0, 3, 2]]).expect("square")
}

/// Flat layout of triangles (a, b, c) and (b, a, d) from lengths, by the law of cosines (independent of the
/// library's formulas); returns |c − d|.
fn diagonal_by_angles(l_ab: f64, l_bc: f64, l_ca: f64, l_ad: f64, l_db: f64) -> f64 {
    let angle_at_a = |opp: f64, adj: f64| ((l_ab * l_ab + adj * adj - opp * opp) / (2.0 * l_ab * adj)).acos();
    let ac = angle_at_a(l_bc, l_ca);
    let ad = angle_at_a(l_db, l_ad);
    let c = (l_ca * ac.cos(), l_ca * ac.sin());
    let d = (l_ad * ad.cos(), -l_ad * ad.sin());
    ((c.0 - d.0).powi(2) + (c.1 - d.1).powi(2)).sqrt()
}

#[test]
fn split_transfers() {
    let mut m = square();
    let x = m.add_vertex_attr("x", 1, VertexTransfer::Interpolate, &[]);
    let keep = m.add_vertex_attr("keep", 1, VertexTransfer::Keep, &[]);
    let dir = m.add_vertex_attr("dir", 2, VertexTransfer::UnitVector, &[]);
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let tag = m.add_edge_attr("tag", 1, EdgeTransfer::Copy, &[]);
    let fcopy = m.add_face_attr("fcopy", 1, FaceTransfer::Copy, &[]);
    let mass = m.add_face_attr("mass", 1, FaceTransfer::Extensive, &[]);
    for i in 0..4 {
        m.vertex_value_mut(x, v(i))[0] = 10.0 * i as f64;
        m.vertex_value_mut(keep, v(i))[0] = 100.0 + i as f64;
    }
    m.vertex_value_mut(dir, v(0)).copy_from_slice(&[1.0, 0.0]);
    m.vertex_value_mut(dir, v(2)).copy_from_slice(&[0.0, -1.0]);
    for e in m.edges().collect::<Vec<_>>() {
        m.edge_value_mut(rest, e)[0] = 1.0;
        m.edge_value_mut(tag, e)[0] = e.index() as f64;
    }
    let diag = edge(&m, 0, 2);
    m.edge_value_mut(rest, diag)[0] = 1.5;
    for f in m.faces().collect::<Vec<_>>() {
        m.face_value_mut(fcopy, f)[0] = 7.0 + f.index() as f64;
        m.face_value_mut(mass, f)[0] = 4.0 + f.index() as f64;
    }
    assert_eq!(m.edge_vertices(diag), [v(0), v(2)]);
    let mid = m.split_edge(diag).expect("split");
    m.validate().expect("valid");
    assert_eq!(m.position(mid), DVec3::new(0.5, 0.0, 0.5));
    assert_eq!(m.vertex_value(x, mid), &[10.0]);
    assert_eq!(m.vertex_value(keep, mid), &[100.0], "Keep copies edge_vertices[0]");
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let d = m.vertex_value(dir, mid);
    assert!((d[0] - s).abs() < 1e-15 && (d[1] + s).abs() < 1e-15);
    // Halves and medians: L_01 = L_12 = 1, L_02 = 1.5 → median sqrt((2 + 2 − 2.25) / 4).
    let median = (1.75f64 / 4.0).sqrt();
    assert_eq!(m.edge_value(rest, edge(&m, 0, 4)), &[0.75]);
    assert_eq!(m.edge_value(rest, edge(&m, 4, 2)), &[0.75]);
    assert!((m.edge_value(rest, edge(&m, 4, 1))[0] - median).abs() < 1e-15);
    assert!((m.edge_value(rest, edge(&m, 4, 3))[0] - median).abs() < 1e-15);
    for (a, b) in [(0, 4), (4, 2), (4, 1), (4, 3)] {
        assert_eq!(m.edge_value(tag, edge(&m, a, b)), &[diag.index() as f64]);
    }
    // Faces: children copy / halve.
    let mut copies: Vec<f64> = m.faces().map(|f| m.face_value(fcopy, f)[0]).collect();
    copies.sort_by(f64::total_cmp);
    assert_eq!(copies, vec![7.0, 7.0, 8.0, 8.0]);
    let mut masses: Vec<f64> = m.faces().map(|f| m.face_value(mass, f)[0]).collect();
    masses.sort_by(f64::total_cmp);
    assert_eq!(masses, vec![2.0, 2.0, 2.5, 2.5]);
    // Boundary split: one new face, one new cross edge.
    let e01 = edge(&m, 0, 1);
    let (ne, nf) = (m.edge_count(), m.face_count());
    let b = m.split_edge(e01).expect("boundary split");
    m.validate().expect("valid");
    assert!(m.is_boundary_vertex(b));
    assert_eq!((m.edge_count(), m.face_count()), (ne + 2, nf + 1));
}

#[test]
fn flip_transfers() {
    // Unstressed: the flipped edge gets exactly its current length.
    let mut m = square();
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let tag = m.add_edge_attr("tag", 1, EdgeTransfer::Copy, &[]);
    let mass = m.add_face_attr("mass", 1, FaceTransfer::Extensive, &[]);
    let fcopy = m.add_face_attr("fcopy", 1, FaceTransfer::Copy, &[]);
    for e in m.edges().collect::<Vec<_>>() {
        m.edge_value_mut(rest, e)[0] = geometry::edge_length(&m, e);
        m.edge_value_mut(tag, e)[0] = 42.0 + e.index() as f64;
    }
    let faces: Vec<_> = m.faces().collect();
    m.face_value_mut(mass, faces[0])[0] = 1.0;
    m.face_value_mut(mass, faces[1])[0] = 3.0;
    m.face_value_mut(fcopy, faces[0])[0] = 5.0;
    m.face_value_mut(fcopy, faces[1])[0] = 6.0;
    let diag = edge(&m, 0, 2);
    let tag_before = m.edge_value(tag, diag)[0];
    // The corners of the square are boundary vertices, so valence 2 is fine for them.
    let same = m.flip_edge(diag).expect("flip");
    m.validate().expect("valid");
    assert_eq!(same, diag);
    let mut ends = m.edge_vertices(diag);
    ends.sort();
    assert_eq!(ends, [v(1), v(3)]);
    assert!((m.edge_value(rest, diag)[0] - 2f64.sqrt()).abs() < 1e-15);
    assert_eq!(m.edge_value(tag, diag)[0], tag_before);
    assert_eq!(m.face_value(mass, faces[0])[0], 2.0);
    assert_eq!(m.face_value(mass, faces[1])[0], 2.0);
    assert_eq!(m.face_value(fcopy, faces[0])[0], 5.0);
    assert_eq!(m.face_value(fcopy, faces[1])[0], 6.0);
    // Orientation preserved: normals still +Y.
    assert!(m.faces().all(|f| geometry::face_normal(&m, f).y > 0.0));

    // Stressed: new L = |x_c − x_d| · R / C with R from the rest layout and C from the current one.
    let mut m = square();
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let l = [(0, 1, 1.1), (1, 2, 0.9), (2, 3, 1.2), (3, 0, 1.0), (0, 2, 1.5)];
    for (a, b, x) in l {
        let e = edge(&m, a, b);
        m.edge_value_mut(rest, e)[0] = x;
    }
    let diag = edge(&m, 0, 2);
    m.flip_edge(diag).expect("flip");
    // Triangles (0, 2, 1) and (2, 0, 3): ab = 02, c = 1, d = 3.
    let r = diagonal_by_angles(1.5, 0.9, 1.1, 1.0, 1.2);
    let s2 = 2f64.sqrt();
    let c = diagonal_by_angles(s2, 1.0, 1.0, 1.0, 1.0);
    assert!((c - s2).abs() < 1e-14);
    let expected = s2 * r / c;
    assert!((m.edge_value(rest, diag)[0] - expected).abs() < 1e-13);
}

/// Centre 0 with a ring of 6 boundary vertices 1..=6 in the XY plane.
fn hexagon_fan() -> Mesh {
    let mut p = vec![DVec3::ZERO];
    for i in 0..6 {
        let t = std::f64::consts::TAU * i as f64 / 6.0;
        p.push(DVec3::new(t.cos(), t.sin(), 0.0));
    }
    let tris: Vec<[u32; 3]> = (0..6u32).map(|i| [0, 1 + i, 1 + (i + 1) % 6]).collect();
    Mesh::from_triangles(p, &tris).expect("fan")
}

#[test]
fn collapse_into_a_boundary_vertex_transfers() {
    let mut m = hexagon_fan();
    let x = m.add_vertex_attr("x", 1, VertexTransfer::Interpolate, &[]);
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    let tag = m.add_edge_attr("tag", 1, EdgeTransfer::Copy, &[]);
    let mass = m.add_face_attr("mass", 1, FaceTransfer::Extensive, &[]);
    for i in 0..7 {
        m.vertex_value_mut(x, v(i))[0] = i as f64;
    }
    for e in m.edges().collect::<Vec<_>>() {
        // Stressed: spokes at 1.2, rim at 0.9.
        let [a, b] = m.edge_vertices(e);
        let spoke = a.index() == 0 || b.index() == 0;
        m.edge_value_mut(rest, e)[0] = if spoke { 1.2 } else { 0.9 };
        m.edge_value_mut(tag, e)[0] = e.index() as f64;
    }
    for f in m.faces().collect::<Vec<_>>() {
        m.face_value_mut(mass, f)[0] = 1.0 + f.index() as f64;
    }
    let total_mass: f64 = m.faces().map(|f| m.face_value(mass, f)[0]).sum();
    let tag12 = m.edge_value(tag, edge(&m, 1, 2))[0];
    let tag16 = m.edge_value(tag, edge(&m, 1, 6))[0];
    let e = edge(&m, 0, 1);
    let s = m.collapse_edge(e).expect("collapse");
    m.validate().expect("valid");
    assert_eq!(s, v(1), "the boundary endpoint survives");
    assert_eq!(m.position(s), DVec3::new(1.0, 0.0, 0.0));
    assert_eq!(m.vertex_value(x, s), &[1.0], "weights 1, 0 towards the kept endpoint");
    assert!(!m.is_vertex_live(v(0)));
    // Merged edges (2, s), (6, s): survivor at the endpoint → M_L / M_C = L_12 / |x_1 − x_2| → keeps 0.9.
    for c in [2, 6] {
        let l = m.edge_value(rest, edge(&m, 1, c))[0];
        assert!((l - 0.9).abs() < 1e-15, "merged edge (1, {c}): {l}");
    }
    assert_eq!(m.edge_value(tag, edge(&m, 1, 2))[0], tag12);
    assert_eq!(m.edge_value(tag, edge(&m, 1, 6))[0], tag16);
    // Other spokes (x, 0) → (x, 1): L · |x_x − x_1| / |x_x − x_0|, i.e. 1.2 · |x_x − x_1|.
    for (xv, dist) in [(3, 3f64.sqrt()), (4, 2.0), (5, 3f64.sqrt())] {
        let l = m.edge_value(rest, edge(&m, 1, xv))[0];
        assert!((l - 1.2 * dist).abs() < 1e-14, "edge (1, {xv}): {l}");
    }
    // Extensive: the removed faces' values went to their surviving neighbours; the sum is conserved.
    let after: f64 = m.faces().map(|f| m.face_value(mass, f)[0]).sum();
    assert!((after - total_mass).abs() < 1e-14);
}

#[test]
fn midpoint_collapse_transfers() {
    let mut m = shapes::disk(1.0, 3).expect("disk");
    let x = m.add_vertex_attr("x", 1, VertexTransfer::Interpolate, &[]);
    let keep = m.add_vertex_attr("keep", 1, VertexTransfer::Keep, &[]);
    let rest = m.add_edge_attr("rest", 1, EdgeTransfer::Metric, &[]);
    for w in m.vertices().collect::<Vec<_>>() {
        m.vertex_value_mut(x, w)[0] = m.position(w).x;
        m.vertex_value_mut(keep, w)[0] = w.index() as f64;
    }
    for e in m.edges().collect::<Vec<_>>() {
        m.edge_value_mut(rest, e)[0] = 2.0 * geometry::edge_length(&m, e);
    }
    // An interior edge between two interior vertices.
    let e = m
        .edges()
        .find(|&e| {
            let [a, b] = m.edge_vertices(e);
            !m.is_boundary_vertex(a) && !m.is_boundary_vertex(b)
        })
        .expect("interior edge");
    let [a, b] = m.edge_vertices(e);
    let (pa, pb) = (m.position(a), m.position(b));
    let s = m.collapse_edge(e).expect("collapse");
    m.validate().expect("valid");
    assert_eq!(s, a, "midpoint collapse keeps edge_vertices[0]");
    assert_eq!(m.position(s), (pa + pb) * 0.5);
    assert_eq!(m.vertex_value(x, s)[0], m.position(s).x);
    assert_eq!(m.vertex_value(keep, s)[0], a.index() as f64);
    // Uniform strain 2 is preserved on every edge.
    for e in m.edges() {
        let r = m.edge_value(rest, e)[0] / geometry::edge_length(&m, e);
        assert!((r - 2.0).abs() < 1e-13, "edge {e}: strain {r}");
    }
    let _ = b;
}

#[test]
fn boundary_edge_collapse_goes_to_the_midpoint() {
    let mut m = shapes::disk(1.0, 3).expect("disk");
    let e = m.edges().find(|&e| m.is_boundary_edge(e)).expect("boundary edge");
    let [a, b] = m.edge_vertices(e);
    let mid = (m.position(a) + m.position(b)) * 0.5;
    let nb = m.boundary_loops()[0].len();
    let s = m.collapse_edge(e).expect("collapse");
    m.validate().expect("valid");
    assert_eq!(m.position(s), mid);
    assert!(m.is_boundary_vertex(s));
    assert_eq!(m.boundary_loops()[0].len(), nb - 1);
}

#[test]
fn attribute_column_api() {
    let mut m = square();
    let a = m.add_vertex_attr("temp", 2, VertexTransfer::Interpolate, &[1.0, 2.0]);
    assert_eq!(m.vertex_attr(a), &[1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0, 2.0]);
    assert_eq!(m.vertex_attr_dim(a), 2);
    assert_eq!(m.vertex_attr_name(a), "temp");
    assert_eq!(m.vertex_attr_transfer(a), VertexTransfer::Interpolate);
    assert_eq!(m.vertex_attr_by_name("temp"), Some(a));
    assert_eq!(m.vertex_attr_by_name("nope"), None);
    m.vertex_attr_mut(a)[0] = 5.0;
    assert_eq!(m.vertex_value(a, v(0)), &[5.0, 2.0]);
    // Re-adding the same name resets the column and returns the same handle.
    let again = m.add_vertex_attr("temp", 1, VertexTransfer::Keep, &[]);
    assert_eq!(again, a);
    assert_eq!(m.vertex_attr(a), &[0.0; 4]);
    assert_eq!(m.vertex_attrs().count(), 1);
    let e = m.add_edge_attr("len", 1, EdgeTransfer::Metric, &[3.0]);
    assert_eq!(m.edge_attr(e).len(), m.edge_capacity());
    assert_eq!(m.edge_attr_by_name("len"), Some(e));
    let f = m.add_face_attr("area", 1, FaceTransfer::Extensive, &[]);
    assert_eq!(m.face_attr(f).len(), m.face_capacity());
    assert_eq!(m.face_attr_transfer(f), FaceTransfer::Extensive);
    // Columns grow with the mesh.
    let diag = edge(&m, 0, 2);
    m.split_edge(diag).expect("split");
    assert_eq!(m.vertex_attr(a).len(), m.vertex_capacity());
    assert_eq!(m.edge_attr(e).len(), m.edge_capacity());
    assert_eq!(m.face_attr(f).len(), m.face_capacity());
    m.validate().expect("valid");
}

#[test]
fn validate_names_the_bad_vertex() {
    let mut m = square();
    m.positions_mut()[3] = DVec3::new(f64::NAN, 0.0, 0.0);
    match m.validate() {
        Err(MeshError::Invalid(msg)) => assert!(msg.contains("vertex 3"), "{msg}"),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn connectivity_queries_are_consistent() {
    for m in [
        shapes::disk(1.0, 3).expect("disk"),
        shapes::icosphere(1.0, 2).expect("sphere"),
        shapes::cylinder(1.0, 1.0, 8, 3).expect("tube"),
    ] {
        for f in m.faces() {
            let vs = m.face_vertices(f);
            let es = m.face_edges(f);
            let hs = m.face_halfedges(f);
            for i in 0..3 {
                let ev = m.edge_vertices(es[i]);
                assert!(!ev.contains(&vs[i]), "edge {i} must be opposite vertex {i}");
                assert!(ev.contains(&vs[(i + 1) % 3]) && ev.contains(&vs[(i + 2) % 3]));
                assert_eq!(m.origin(hs[i]), vs[i]);
                assert_eq!(m.tip(hs[i]), vs[(i + 1) % 3]);
                assert_eq!(m.next(hs[i]), hs[(i + 1) % 3]);
                assert_eq!(m.prev(hs[i]), hs[(i + 2) % 3]);
                assert_eq!(m.halfedge_face(hs[i]), Some(f));
                assert!(m.edge_faces(es[i]).contains(&Some(f)));
            }
            assert_eq!(m.face_halfedge(f), hs[0]);
        }
        for e in m.edges() {
            let h = m.edge_halfedge(e);
            assert_eq!(m.twin(m.twin(h)), h);
            assert_eq!(m.halfedge_edge(h), e);
            assert_eq!(m.origin(m.twin(h)), m.tip(h));
            let faces = m.edge_faces(e);
            let opp = m.edge_opposite_vertices(e);
            assert_eq!(faces.iter().filter(|f| f.is_none()).count(), usize::from(m.is_boundary_edge(e)));
            for (f, o) in faces.iter().zip(opp) {
                assert_eq!(f.is_some(), o.is_some());
                if let (Some(f), Some(o)) = (f, o) {
                    assert!(m.face_vertices(*f).contains(&o));
                }
            }
            let [a, b] = m.edge_vertices(e);
            assert_eq!(m.find_edge(a, b), Some(e));
            assert_eq!(m.find_edge(b, a), Some(e));
        }
        for h in m.halfedges() {
            assert_eq!(m.prev(m.next(h)), h);
            assert_eq!(m.next(m.prev(h)), h);
            assert_eq!(m.origin(m.next(h)), m.tip(h));
        }
        for w in m.vertices() {
            let nb = m.vertex_neighbors(w);
            let fs = m.vertex_faces(w);
            let es = m.vertex_edges(w);
            assert_eq!(nb.len(), m.valence(w));
            assert_eq!(es.len(), nb.len());
            let boundary = m.is_boundary_vertex(w);
            assert_eq!(fs.len(), nb.len() - usize::from(boundary));
            assert_eq!(m.origin(m.vertex_halfedge(w)), w);
            assert_eq!(m.is_boundary_halfedge(m.vertex_halfedge(w)), boundary);
            // Counter-clockwise: face i is (w, nb[i], nb[i+1]) in face order.
            for (i, &f) in fs.iter().enumerate() {
                let vs = m.face_vertices(f);
                let k = vs.iter().position(|&u| u == w).expect("w in its face");
                assert_eq!(vs[(k + 1) % 3], nb[i]);
                assert_eq!(vs[(k + 2) % 3], nb[(i + 1) % nb.len()]);
            }
            for (e, &n) in es.iter().zip(&nb) {
                assert!(m.edge_vertices(*e).contains(&n));
            }
        }
        // Boundary half-edges chain around the loops.
        let loops = m.boundary_loops();
        for lp in &loops {
            for (i, &w) in lp.iter().enumerate() {
                let h = m.vertex_halfedge(w);
                assert_eq!(m.tip(h), lp[(i + 1) % lp.len()]);
                assert!(m.is_boundary_halfedge(m.next(h)));
            }
        }
    }
}
