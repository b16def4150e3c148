//! `Mesh::from_triangles` accepts valid input and refuses each kind of bad input with the right variant, the
//! offending element named in the message.

use burgeon_mesh::{DVec3, Mesh, MeshError, VertexId};

fn quad_positions() -> Vec<DVec3> {
    vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 1.0),
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 1.0),
    ]
}

fn err(positions: Vec<DVec3>, tris: &[[u32; 3]]) -> MeshError {
    match Mesh::from_triangles(positions, tris) {
        Ok(_) => panic!("expected an error for {tris:?}"),
        Err(e) => e,
    }
}

fn tetra() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    (
        vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

#[test]
fn valid_inputs_build() {
    let m = Mesh::from_triangles(quad_positions()[..4].to_vec(), &[[0, 2, 1], [0, 3, 2]]).expect("quad");
    m.validate().expect("valid");
    assert_eq!((m.vertex_count(), m.edge_count(), m.face_count()), (4, 5, 2));
    assert_eq!(m.face_vertices(burgeon_mesh::FaceId::new(1)), [0, 3, 2].map(VertexId::new));
    assert_eq!(m.triangles(), vec![[0, 2, 1], [0, 3, 2]]);
    assert!(m.vertices().all(|v| m.is_boundary_vertex(v)));
    let (p, t) = tetra();
    let m = Mesh::from_triangles(p, &t).expect("tetra");
    m.validate().expect("valid");
    assert_eq!(m.euler_characteristic(), 2);
    assert!(m.edges().all(|e| !m.is_boundary_edge(e)));
}

#[test]
fn empty() {
    let e = err(quad_positions(), &[]);
    assert_eq!(e, MeshError::Empty);
    assert!(e.to_string().contains("no faces"));
}

#[test]
fn index_out_of_range() {
    let e = err(quad_positions()[..3].to_vec(), &[[0, 1, 2], [0, 2, 7]]);
    assert_eq!(e, MeshError::IndexOutOfRange { face: 1, index: 7, vertex_count: 3 });
    let s = e.to_string();
    assert!(s.contains("face 1") && s.contains("vertex 7") && s.contains('3'), "{s}");
}

#[test]
fn repeated_vertex() {
    let e = err(quad_positions(), &[[0, 2, 1], [3, 3, 2]]);
    assert!(matches!(e, MeshError::DegenerateFace { face: 1, .. }), "{e:?}");
    let s = e.to_string();
    assert!(s.contains("face 1") && s.contains("vertex 3"), "{s}");
}

#[test]
fn zero_area_face() {
    let mut p = quad_positions();
    p.push(DVec3::new(0.5, 0.0, 0.0)); // 6: on the segment 0-1
    let e = err(p, &[[0, 2, 1], [0, 6, 1]]);
    assert!(matches!(e, MeshError::DegenerateFace { face: 1, .. }), "{e:?}");
    let s = e.to_string();
    assert!(s.contains("face 1") && s.contains("zero area") && s.contains("(0, 6, 1)"), "{s}");
}

#[test]
fn edge_in_three_faces() {
    let mut p = quad_positions();
    p.push(DVec3::new(0.5, 1.0, 0.0));
    // Edge (0, 1) is used by faces 0, 1 and 2.
    let e = err(p, &[[0, 2, 1], [1, 0, 3], [0, 1, 6]]);
    assert_eq!(e, MeshError::NonManifoldEdge { a: 0, b: 1, faces: 3 });
    assert_eq!(e.to_string(), "edge (0, 1) is shared by 3 faces (non-manifold)");
}

#[test]
fn flipped_face() {
    // Face 0 = (0, 2, 1) and face 1 = (0, 2, 3) both traverse 0 -> 2.
    let e = err(quad_positions(), &[[0, 2, 1], [0, 2, 3]]);
    assert_eq!(e, MeshError::InconsistentOrientation { face: 1, a: 0, b: 2 });
    let s = e.to_string();
    assert!(s.contains("face 1") && s.contains("0 -> 2"), "{s}");
}

#[test]
fn bow_tie_vertex() {
    // Two triangles touching only at vertex 1.
    let e = err(quad_positions(), &[[0, 2, 1], [1, 5, 4]]);
    assert_eq!(e, MeshError::NonManifoldVertex { vertex: 1 });
    assert!(e.to_string().contains("vertex 1"));
    // Two closed tetrahedra sharing vertex 0 (one closed fan plus another).
    let (mut p, mut t) = tetra();
    p.extend([DVec3::new(-1.0, 0.0, 0.0), DVec3::new(0.0, -1.0, 0.0), DVec3::new(0.0, 0.0, -1.0)]);
    t.extend([[0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]]);
    let e = err(p, &t);
    assert_eq!(e, MeshError::NonManifoldVertex { vertex: 0 });
}

#[test]
fn isolated_vertex() {
    let e = err(quad_positions(), &[[0, 2, 1], [0, 3, 2]]);
    assert_eq!(e, MeshError::IsolatedVertex { vertex: 4 });
    assert!(e.to_string().contains("vertex 4"));
}

#[test]
fn nan_position() {
    let mut p = quad_positions()[..4].to_vec();
    p[3] = DVec3::new(f64::NAN, 0.0, 1.0);
    let e = err(p, &[[0, 2, 1], [0, 3, 2]]);
    assert_eq!(e, MeshError::NonFinitePosition { vertex: 3 });
    assert!(e.to_string().contains("vertex 3"));
    let mut p = quad_positions()[..4].to_vec();
    p[0] = DVec3::new(0.0, f64::INFINITY, 0.0);
    assert_eq!(err(p, &[[0, 2, 1], [0, 3, 2]]), MeshError::NonFinitePosition { vertex: 0 });
}

#[test]
fn precedence_follows_the_documented_order() {
    // Out-of-range index beats a repeated vertex in an earlier face.
    let e = err(quad_positions(), &[[0, 0, 1], [0, 1, 9]]);
    assert!(matches!(e, MeshError::IndexOutOfRange { face: 1, index: 9, .. }));
    // Non-manifold edge beats the inconsistent orientation it also implies.
    let mut p = quad_positions();
    p.push(DVec3::new(0.5, 1.0, 0.0));
    let e = err(p, &[[0, 1, 2], [0, 1, 6], [1, 0, 3]]);
    assert!(matches!(e, MeshError::NonManifoldEdge { .. }));
}
