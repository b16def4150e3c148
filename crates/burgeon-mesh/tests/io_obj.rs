//! Reading Wavefront OBJ files.

use std::path::{Path, PathBuf};

use approx::assert_relative_eq;
use burgeon_mesh::io::{IoError, TriangleSoup, read_mesh_file, read_obj};
use glam::DVec3;

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/assets").join(name)
}

fn read(name: &str) -> TriangleSoup {
    match read_obj(&asset(name)) {
        Ok(soup) => soup,
        Err(e) => panic!("reading {name} failed: {e}"),
    }
}

/// Reads an OBJ written into a temporary directory.
fn read_text(text: &str) -> Result<TriangleSoup, IoError> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("mesh.obj");
    std::fs::write(&path, text).expect("write");
    read_obj(&path)
}

fn normal(soup: &TriangleSoup, t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|v| soup.positions[v as usize]);
    (b - a).cross(c - a)
}

fn total_area(soup: &TriangleSoup) -> f64 {
    soup.triangles.iter().map(|&t| normal(soup, t).length() / 2.0).sum()
}

/// Every triangle of `soup` as the set of its vertex indices, sorted.
fn triangle_sets(soup: &TriangleSoup) -> Vec<[u32; 3]> {
    let mut sets: Vec<[u32; 3]> = soup
        .triangles
        .iter()
        .map(|t| {
            let mut s = *t;
            s.sort_unstable();
            s
        })
        .collect();
    sets.sort_unstable();
    sets
}

#[test]
fn triangles_are_read_as_is() {
    let soup = read("nonmanifold.obj");
    assert_eq!(soup.positions.len(), 5);
    assert_eq!(soup.triangles, vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
    assert_eq!(soup.positions[2], DVec3::new(0.5, 1.0, 0.0));
    assert!(soup.vertex_properties.is_empty());
}

#[test]
fn bowtie_keeps_its_shared_vertex() {
    let soup = read("bowtie.obj");
    assert_eq!(soup.positions.len(), 5);
    assert_eq!(soup.triangles, vec![[0, 1, 2], [2, 4, 3]]);
}

#[test]
fn quads_become_two_triangles_each_with_the_same_winding() {
    let soup = read("quad.obj");
    assert_eq!(soup.positions.len(), 6);
    assert_eq!(soup.triangles.len(), 4);
    for &t in &soup.triangles {
        let n = normal(&soup, t);
        assert!(n.z > 0.0, "triangle {t:?} faces {n}");
    }
    assert_relative_eq!(total_area(&soup), 2.0, epsilon = 1e-12);
    // Each quad's triangles use exactly the quad's vertices.
    for quad in [[0u32, 1, 4, 3], [1, 2, 5, 4]] {
        let covering: Vec<_> = soup.triangles.iter().filter(|t| t.iter().all(|v| quad.contains(v))).collect();
        assert_eq!(covering.len(), 2, "quad {quad:?}");
    }
}

#[test]
fn concave_pentagon_gives_three_triangles_none_inverted() {
    let soup = read("concave.obj");
    assert_eq!(soup.triangles.len(), 3);
    // The polygon winds counter-clockwise seen from +Z: its normal is +Z.
    for &t in &soup.triangles {
        let n = normal(&soup, t);
        assert!(n.dot(DVec3::Z) > 1e-9, "triangle {t:?} is inverted or flat: normal {n}");
    }
    // Positive triangles adding up to the polygon's area cover it without overlap.
    assert_relative_eq!(total_area(&soup), 2.5, epsilon = 1e-12);
    // The fan from vertex 1 would use the inverted triangle 1 3 4.
    assert!(!triangle_sets(&soup).contains(&[0, 2, 3]));
}

#[test]
fn objects_are_merged_into_one_soup() {
    let soup = read("multi_object.obj");
    assert_eq!(soup.positions.len(), 6);
    assert_eq!(soup.triangles, vec![[0, 1, 2], [3, 4, 5]]);
    assert_eq!(soup.positions[3], DVec3::new(0.0, 0.0, 1.0));
}

#[test]
fn groups_sharing_vertices_stay_connected() {
    let soup = read("shared_groups.obj");
    assert_eq!(soup.positions.len(), 4);
    assert_eq!(soup.triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn negative_indices_are_relative_to_the_last_vertex() {
    let soup = read("relative.obj");
    assert_eq!(soup.triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn normals_uvs_comments_and_unknown_statements_are_ignored() {
    let soup = read_text(
        "# header\nmtllib x.mtl\nv 0 0 0 1\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
         l 1 2\np 3\nf 1/1/1 2/1/1 3/1/1 # inline comment\ncstype bspline\n",
    )
    .expect("valid OBJ");
    assert_eq!(soup.positions.len(), 3);
    // The w coordinate and vertex colours are ignored.
    assert_eq!(soup.positions[0], DVec3::ZERO);
    assert_eq!(soup.positions[1], DVec3::X);
    assert_eq!(soup.triangles, vec![[0, 1, 2]]);
}

#[test]
fn faces_may_refer_to_vertices_defined_later() {
    let soup = read_text("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").expect("valid OBJ");
    assert_eq!(soup.triangles, vec![[0, 1, 2]]);
}

#[test]
fn consecutive_repeats_are_dropped() {
    let soup = read_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2 3 1\n").expect("valid OBJ");
    assert_eq!(soup.triangles, vec![[0, 1, 2]]);
}

#[test]
fn coordinates_keep_full_f64_precision() {
    let soup = read_text("v 0.1 1e-300 123456789.12345679\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("valid OBJ");
    assert_eq!(soup.positions[0], DVec3::new(0.1, 1e-300, 123_456_789.123_456_79));
}

#[test]
fn missing_file_is_an_io_error_with_the_path() {
    let path = asset("does_not_exist.obj");
    match read_obj(&path) {
        Err(IoError::Io { path: p, source }) => {
            assert_eq!(p, path);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected IoError::Io, got {other:?}"),
    }
}

#[test]
fn out_of_range_index_is_a_parse_error_with_the_line() {
    let err = read_obj(&asset("bad_index.obj")).expect_err("bad index");
    match &err {
        IoError::Parse { path, line, message } => {
            assert!(path.ends_with("bad_index.obj"));
            assert_eq!(*line, Some(7));
            assert_eq!(message, "face refers to vertex 40 but only 4 vertices are defined");
        }
        other => panic!("expected IoError::Parse, got {other:?}"),
    }
    let text = err.to_string();
    assert!(text.ends_with("bad_index.obj:7: face refers to vertex 40 but only 4 vertices are defined"), "{text}");
}

#[test]
fn relative_index_before_the_first_vertex_is_a_parse_error() {
    let err = read_text("v 0 0 0\nv 1 0 0\nf 1 2 -3\n").expect_err("bad relative index");
    assert!(matches!(&err, IoError::Parse { line: Some(3), message, .. } if message.contains("-3")), "{err:?}");
}

#[test]
fn index_zero_and_garbage_are_parse_errors() {
    let err = read_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").expect_err("index 0");
    assert!(matches!(err, IoError::Parse { line: Some(4), .. }), "{err:?}");
    let err = read_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 two 3\n").expect_err("garbage");
    assert!(matches!(err, IoError::Parse { line: Some(4), .. }), "{err:?}");
    let err = read_text("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect_err("short vertex");
    assert!(matches!(err, IoError::Parse { line: Some(1), .. }), "{err:?}");
    let err = read_text("v 0 0 zero\n").expect_err("bad number");
    assert!(matches!(err, IoError::Parse { line: Some(1), .. }), "{err:?}");
}

#[test]
fn empty_file_is_degenerate_no_faces() {
    let err = read_obj(&asset("empty.obj")).expect_err("empty");
    match err {
        IoError::Degenerate { message, .. } => assert!(message.contains("no faces"), "{message}"),
        other => panic!("expected IoError::Degenerate, got {other:?}"),
    }
    let err = read_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n").expect_err("vertices only");
    assert!(matches!(err, IoError::Degenerate { .. }), "{err:?}");
}

#[test]
fn nan_coordinate_is_degenerate() {
    let err = read_obj(&asset("nan.obj")).expect_err("NaN");
    match err {
        IoError::Degenerate { line, message, .. } => {
            assert_eq!(line, Some(4), "{message}");
            assert!(message.contains("non-finite"), "{message}");
        }
        other => panic!("expected IoError::Degenerate, got {other:?}"),
    }
    let err = read_text("v 0 0 0\nv 1 0 0\nv 0 1e999 0\nf 1 2 3\n").expect_err("infinity");
    assert!(matches!(err, IoError::Degenerate { .. }), "{err:?}");
}

#[test]
fn face_with_repeated_vertex_is_degenerate() {
    let err = read_obj(&asset("degenerate.obj")).expect_err("repeated vertex");
    match err {
        IoError::Degenerate { line, message, .. } => {
            assert_eq!(line, Some(7), "{message}");
            assert!(message.contains("fewer than 3 distinct"), "{message}");
        }
        other => panic!("expected IoError::Degenerate, got {other:?}"),
    }
    let err = read_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 1 3\n").expect_err("pinched");
    assert!(matches!(err, IoError::Degenerate { .. }), "{err:?}");
    let err = read_text("v 0 0 0\nv 1 0 0\nf 1 2\n").expect_err("two-vertex face");
    assert!(matches!(err, IoError::Degenerate { .. }), "{err:?}");
}

#[test]
fn read_mesh_file_dispatches_on_extension_case_insensitively() {
    let dir = tempfile::tempdir().expect("tempdir");
    let upper = dir.path().join("QUAD.OBJ");
    std::fs::copy(asset("quad.obj"), &upper).expect("copy");
    let soup = read_mesh_file(&upper).expect("read .OBJ");
    assert_eq!(soup.triangles.len(), 4);
    let soup = read_mesh_file(&asset("growth_disk.ply")).expect("read .ply");
    assert_eq!(soup.triangles.len(), 6);
    for name in ["mesh.stl", "mesh"] {
        let err = read_mesh_file(&dir.path().join(name)).expect_err("unsupported");
        assert!(matches!(err, IoError::Unsupported { .. }), "{err:?}");
    }
}

#[test]
fn unreferenced_vertices_can_be_removed() {
    let mut soup = read_text("v 9 9 9\nv 0 0 0\nv 1 0 0\nv 8 8 8\nv 0 1 0\nf 2 3 5\n").expect("valid OBJ");
    assert_eq!(soup.positions.len(), 5);
    assert_eq!(soup.remove_unreferenced_vertices(), 2);
    assert_eq!(soup.positions, vec![DVec3::ZERO, DVec3::X, DVec3::Y]);
    assert_eq!(soup.triangles, vec![[0, 1, 2]]);
}
