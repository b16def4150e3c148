//! Reading PLY files, ASCII and binary.

use std::path::{Path, PathBuf};

use approx::assert_relative_eq;
use burgeon_mesh::io::{IoError, TriangleSoup, read_ply};
use glam::DVec3;

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/assets").join(name)
}

/// Reads PLY bytes written into a temporary directory.
fn read_bytes(bytes: &[u8]) -> Result<TriangleSoup, IoError> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("mesh.ply");
    std::fs::write(&path, bytes).expect("write");
    read_ply(&path)
}

fn normal(soup: &TriangleSoup, t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|v| soup.positions[v as usize]);
    (b - a).cross(c - a)
}

#[test]
fn ascii_float_with_growth_property() {
    let soup = read_ply(&asset("growth_disk.ply")).expect("valid PLY");
    assert_eq!(soup.positions.len(), 7);
    assert_eq!(soup.triangles.len(), 6);
    assert_eq!(soup.triangles[0], [0, 1, 2]);
    assert_relative_eq!(soup.positions[2].y, 0.866_025_4, epsilon = 1e-6);
    let growth = soup.property("growth").expect("growth property");
    assert_eq!(growth, &[1.0, 0.5, 0.25, 0.5, 0.25, 0.5, 0.25]);
    assert_eq!(soup.vertex_properties.len(), 1);
    assert_eq!(soup.vertex_properties[0].0, "growth");
    for &t in &soup.triangles {
        assert!(normal(&soup, t).z > 0.0);
    }
}

#[test]
fn binary_double_with_int_properties_and_a_quad() {
    let soup = read_ply(&asset("binary.ply")).expect("valid PLY");
    assert_eq!(soup.positions.len(), 5);
    assert_eq!(soup.positions[4], DVec3::new(0.5, 1.5, 0.25));
    // The quad 0 1 2 3 gives two triangles, then the triangle 3 2 4.
    assert_eq!(soup.triangles.len(), 3);
    assert_eq!(soup.triangles[2], [3, 2, 4]);
    for &t in &soup.triangles[..2] {
        assert!(t.iter().all(|v| *v < 4));
        assert!(normal(&soup, t).z > 0.0, "quad triangle {t:?} inverted");
    }
    let names: Vec<&str> = soup.vertex_properties.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["label", "red"]);
    assert_eq!(soup.property("label"), Some(&[1.0, 2.0, 3.0, 4.0, 5.0][..]));
    assert_eq!(soup.property("red"), Some(&[10.0, 20.0, 30.0, 40.0, 50.0][..]));
}

/// A big-endian PLY with float coordinates, an extra double property placed
/// between the coordinates, `vertex_index` as the list name and short indices.
fn big_endian_ply() -> Vec<u8> {
    let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\n\
        property float x\nproperty double thickness\nproperty float y\nproperty float z\n\
        element face 1\nproperty list uchar short vertex_index\nend_header\n"
        .to_vec();
    let vertices = [(0.0f32, 0.5f64, 0.0f32), (1.0, 0.25, 0.0), (1.0, 0.125, 1.0), (0.0, 1.0, 1.0)];
    for (x, t, y) in vertices {
        b.extend_from_slice(&x.to_be_bytes());
        b.extend_from_slice(&t.to_be_bytes());
        b.extend_from_slice(&y.to_be_bytes());
        b.extend_from_slice(&2.0f32.to_be_bytes());
    }
    b.push(4);
    for i in [0i16, 1, 2, 3] {
        b.extend_from_slice(&i.to_be_bytes());
    }
    b
}

#[test]
fn binary_big_endian() {
    let soup = read_bytes(&big_endian_ply()).expect("valid PLY");
    assert_eq!(soup.positions[2], DVec3::new(1.0, 1.0, 2.0));
    assert_eq!(soup.property("thickness"), Some(&[0.5, 0.25, 0.125, 1.0][..]));
    assert_eq!(soup.triangles.len(), 2);
}

#[test]
fn malformed_header_is_a_parse_error_with_the_line() {
    let err = read_ply(&asset("bad_header.ply")).expect_err("bad header");
    match err {
        IoError::Parse { line, message, .. } => {
            assert_eq!(line, Some(4), "{message}");
            assert!(!message.contains('\n'), "{message}");
            // The grammar's complaint in words, not the parser's Debug dump.
            assert!(message.contains("the line reads 'property flaot x'"), "{message}");
            assert!(message.contains("at column 10, expected one of: char, double, float,"), "{message}");
            assert!(!message.contains("ParseError") && !message.contains("LineCol"), "{message}");
        }
        other => panic!("expected IoError::Parse, got {other:?}"),
    }
    for bytes in [&b"not a ply file\n"[..], b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", b""] {
        let err = read_bytes(bytes).expect_err("bad header");
        assert!(matches!(err, IoError::Parse { .. }), "{err:?}");
        assert!(!err.to_string().contains("ParseError"), "{err}");
    }
    let err = read_bytes(b"not a ply file\n").expect_err("not a PLY file");
    assert!(err.to_string().contains("Expected magic number 'ply'"), "{err}");
    assert!(err.to_string().contains("the line reads 'not a ply file'"), "{err}");
}

#[test]
fn out_of_range_face_index_is_a_parse_error_naming_the_face() {
    let err = read_ply(&asset("bad_index.ply")).expect_err("bad index");
    match err {
        IoError::Parse { line, message, .. } => {
            assert_eq!(line, Some(14));
            assert_eq!(message, "face 1 refers to vertex 7 but only 3 vertices are defined");
        }
        other => panic!("expected IoError::Parse, got {other:?}"),
    }
    // Negative indices too, in a binary file (no line numbers there).
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
        property float x\nproperty float y\nproperty float z\n\
        element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        .to_vec();
    for _ in 0..9 {
        b.extend_from_slice(&0.5f32.to_le_bytes());
    }
    b.push(3);
    for i in [0i32, 1, -1] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    let err = read_bytes(&b).expect_err("negative index");
    match err {
        IoError::Parse { line, message, .. } => {
            assert_eq!(line, None);
            assert!(message.contains("face 0 refers to vertex -1"), "{message}");
        }
        other => panic!("expected IoError::Parse, got {other:?}"),
    }
}

#[test]
fn truncated_payload_is_a_parse_error() {
    let bytes = std::fs::read(asset("binary.ply")).expect("asset");
    let err = read_bytes(&bytes[..bytes.len() - 10]).expect_err("truncated");
    assert!(matches!(err, IoError::Parse { .. }), "{err:?}");
}

#[test]
fn missing_coordinate_or_face_list_is_a_parse_error() {
    let err = read_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
          element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0\n",
    )
    .expect_err("no z");
    assert!(matches!(&err, IoError::Parse { message, .. } if message.contains("'z'")), "{err:?}");
    let err = read_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
          property float z\nelement face 1\nproperty list uchar int corners\nend_header\n\
          0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
    )
    .expect_err("no vertex_indices");
    assert!(matches!(err, IoError::Parse { .. }), "{err:?}");
}

#[test]
fn point_cloud_is_degenerate_no_faces() {
    let err = read_bytes(
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
          property float z\nend_header\n0 0 0\n",
    )
    .expect_err("no faces");
    assert!(matches!(&err, IoError::Degenerate { message, .. } if message.contains("no faces")), "{err:?}");
}

#[test]
fn nan_coordinate_and_repeated_vertex_are_rejected() {
    let header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                  property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                  end_header\n";
    // ASCII PLY has no spelling for NaN: the number does not parse.
    let err = read_bytes(format!("{header}0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n").as_bytes()).expect_err("NaN");
    match err {
        IoError::Parse { line, message, .. } => {
            assert_eq!(line, Some(11));
            assert!(message.contains("'1 nan 0'"), "{message}");
            assert!(!message.contains('\n'), "{message}");
        }
        other => panic!("expected IoError::Parse, got {other:?}"),
    }
    // In binary it does exist, and is degenerate.
    let mut b = header.replace("ascii", "binary_little_endian").into_bytes();
    for c in [0.0f32, 0.0, 0.0, 1.0, f32::NAN, 0.0, 0.0, 1.0, 0.0] {
        b.extend_from_slice(&c.to_le_bytes());
    }
    b.push(3);
    for i in [0i32, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    let err = read_bytes(&b).expect_err("NaN");
    assert!(
        matches!(&err, IoError::Degenerate { message, .. } if message.contains("vertex 1 has a non-finite")),
        "{err:?}"
    );
    let err = read_bytes(format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n").as_bytes()).expect_err("repeated vertex");
    assert!(
        matches!(&err, IoError::Degenerate { line: Some(13), message, .. } if message.starts_with("face 0")),
        "{err:?}"
    );
    assert!(err.to_string().contains(".ply:13: face 0 has fewer than 3 distinct vertices"), "{err}");
}

#[test]
fn missing_file_is_an_io_error() {
    let err = read_ply(&asset("missing.ply")).expect_err("missing");
    assert!(matches!(err, IoError::Io { .. }), "{err:?}");
}
