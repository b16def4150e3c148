//! Writing then reading back PLY and OBJ, and atomic writes.

use std::path::Path;

use burgeon_mesh::io::{IoError, read_obj, read_ply, write_atomic, write_glb, write_obj, write_ply};
use glam::DVec3;

/// An octahedron with awkward coordinates (not exact in f32), outward winding.
fn octahedron() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let s = 0.1234567890123;
    let positions = vec![
        DVec3::new(1.0 + s, 0.0, 0.0),
        DVec3::new(-1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0 / 3.0, 0.0),
        DVec3::new(0.0, -1.0, 0.0),
        DVec3::new(0.0, 0.0, 1.0e-7),
        DVec3::new(0.0, 0.0, -12345.678901),
    ];
    let triangles = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
    (positions, triangles)
}

/// Names of the entries of `dir`.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn ply_round_trip_keeps_positions_triangles_and_properties() {
    let (positions, triangles) = octahedron();
    let growth: Vec<f64> = (0..positions.len()).map(|i| i as f64 * 0.1).collect();
    let age: Vec<f64> = (0..positions.len()).map(|i| 100.0 - i as f64).collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("octa.ply");
    write_ply(&path, &positions, &triangles, &[("growth", &growth), ("_age2", &age)]).expect("write");
    let soup = read_ply(&path).expect("read back");
    assert_eq!(soup.triangles, triangles);
    assert_eq!(soup.positions.len(), positions.len());
    for (got, want) in soup.positions.iter().zip(&positions) {
        // Exactly the f32 rounding of the original.
        assert_eq!(got.as_vec3(), want.as_vec3());
        assert_eq!(*got, want.as_vec3().as_dvec3());
    }
    let names: Vec<&str> = soup.vertex_properties.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["growth", "_age2"]);
    for (got, want) in soup.property("growth").expect("growth").iter().zip(&growth) {
        assert_eq!(*got, f64::from(*want as f32));
    }
    assert_eq!(soup.property("_age2").expect("age"), &age[..]);
    // The header is what ParaView, Blender and libigl expect.
    let bytes = std::fs::read(&path).expect("read bytes");
    let header_end = bytes.windows(11).position(|w| w == b"end_header\n").expect("end_header");
    let header = std::str::from_utf8(&bytes[..header_end]).expect("ascii header");
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"), "{header}");
    assert!(header.contains("property float x\nproperty float y\nproperty float z\n"));
    assert!(header.contains("property float growth\n"));
    assert!(header.contains("element face 8\nproperty list uchar int vertex_indices\n"));
    assert_eq!(bytes.len(), header_end + 11 + positions.len() * 5 * 4 + triangles.len() * 13);
}

#[test]
fn ply_rejects_bad_property_names_and_lengths() {
    let (positions, triangles) = octahedron();
    let values = vec![0.0; positions.len()];
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.ply");
    for name in ["", "1abc", "has space", "dash-ed", "x", "é"] {
        let err = write_ply(&path, &positions, &triangles, &[(name, &values)]).expect_err("bad name");
        assert!(matches!(err, IoError::Unsupported { .. }), "{name:?}: {err:?}");
    }
    let err = write_ply(&path, &positions, &triangles, &[("a", &values), ("a", &values)]).expect_err("duplicate");
    assert!(matches!(err, IoError::Unsupported { .. }), "{err:?}");
    let err = write_ply(&path, &positions, &triangles, &[("short", &values[1..])]).expect_err("length");
    assert!(matches!(err, IoError::Degenerate { .. }), "{err:?}");
    assert!(!path.exists());
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn obj_round_trip_is_exact() {
    let (positions, triangles) = octahedron();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("octa.obj");
    write_obj(&path, &positions, &triangles, None).expect("write");
    let soup = read_obj(&path).expect("read back");
    assert_eq!(soup.positions, positions);
    assert_eq!(soup.triangles, triangles);
    let text = std::fs::read_to_string(&path).expect("text");
    assert!(text.contains("\nf 1 3 5\n"), "{text}");
    assert!(!text.contains("vn "));
}

#[test]
fn obj_with_normals_writes_unit_vn_and_double_slash_faces() {
    let (positions, triangles) = octahedron();
    let mut normals: Vec<DVec3> = positions.iter().map(|p| *p * 3.0).collect();
    normals[1] = DVec3::ZERO; // repaired from the faces around vertex 1
    normals[2] = DVec3::new(f64::NAN, 0.0, 0.0);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("octa_n.obj");
    write_obj(&path, &positions, &triangles, Some(&normals)).expect("write");
    let text = std::fs::read_to_string(&path).expect("text");
    assert!(text.contains("\nf 1//1 3//3 5//5\n"), "{text}");
    let vn: Vec<DVec3> = text
        .lines()
        .filter_map(|l| l.strip_prefix("vn "))
        .map(|l| {
            let c: Vec<f64> = l.split(' ').map(|t| t.parse().expect("number")).collect();
            DVec3::new(c[0], c[1], c[2])
        })
        .collect();
    assert_eq!(vn.len(), positions.len());
    for n in &vn {
        assert!((n.length() - 1.0).abs() < 1e-12, "{n}");
    }
    assert!(vn[1].x < -0.9, "repaired normal of the -X vertex: {}", vn[1]);
    assert!(vn[2].y > 0.9, "repaired normal of the +Y vertex: {}", vn[2]);
    let soup = read_obj(&path).expect("read back");
    assert_eq!(soup.positions, positions);
    assert_eq!(soup.triangles, triangles);
}

#[test]
fn writers_reject_meshes_readers_would_reject() {
    let (positions, triangles) = octahedron();
    let dir = tempfile::tempdir().expect("tempdir");
    let obj = dir.path().join("m.obj");
    let ply = dir.path().join("m.ply");
    let glb = dir.path().join("m.glb");
    let normals = positions.clone();
    let check = |r: Result<(), IoError>| {
        assert!(matches!(r, Err(IoError::Degenerate { .. })), "{r:?}");
    };
    check(write_obj(&obj, &positions, &[], None));
    check(write_ply(&ply, &positions, &[[0, 1, 6]], &[]));
    check(write_glb(&glb, &positions, &[[0, 1, 1]], &normals));
    let mut nan = positions.clone();
    nan[3].y = f64::NAN;
    check(write_obj(&obj, &nan, &triangles, None));
    let mut huge = positions.clone();
    huge[0].x = 1e300; // fine for OBJ, not for f32 formats
    check(write_ply(&ply, &huge, &triangles, &[]));
    check(write_glb(&glb, &positions, &triangles, &normals[1..]));
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
}

#[test]
fn write_atomic_replaces_the_file_and_leaves_no_temp_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("out.txt");
    std::fs::write(&path, "old").expect("seed");
    write_atomic(&path, |w| w.write_all(b"new content")).expect("write");
    assert_eq!(std::fs::read_to_string(&path).expect("read"), "new content");
    assert_eq!(entries(dir.path()), ["out.txt"]);
}

#[test]
fn write_atomic_failure_keeps_the_old_file_and_removes_the_temp_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("keep.ply");
    std::fs::write(&path, "precious old content").expect("seed");
    let mut saw_temp = None;
    let err = write_atomic(&path, |w| {
        w.write_all(b"half a file")?;
        w.flush()?;
        // While writing, the data goes to a hidden temporary file beside the target.
        saw_temp = entries(dir.path()).into_iter().find(|n| n != "keep.ply");
        Err(std::io::Error::other("simulated failure"))
    })
    .expect_err("writer failed");
    match err {
        IoError::Io { path: p, source } => {
            assert_eq!(p, path);
            assert_eq!(source.to_string(), "simulated failure");
        }
        other => panic!("expected IoError::Io, got {other:?}"),
    }
    let temp = saw_temp.expect("a temporary file existed during the write");
    assert!(temp.starts_with(".keep.ply.") && temp.ends_with(".tmp"), "{temp}");
    assert_eq!(std::fs::read_to_string(&path).expect("read"), "precious old content");
    assert_eq!(entries(dir.path()), ["keep.ply"]);
}

#[test]
fn write_atomic_cleans_up_after_a_panicking_writer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("p.obj");
    let result = std::panic::catch_unwind(|| {
        let _ = write_atomic(&path, |w| {
            w.write_all(b"partial")?;
            panic!("writer panicked");
        });
    });
    assert!(result.is_err());
    assert!(entries(dir.path()).is_empty(), "{:?}", entries(dir.path()));
}

#[test]
fn write_atomic_into_a_missing_directory_is_an_io_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("no/such/dir/out.obj");
    let err = write_atomic(&path, |w| w.write_all(b"x")).expect_err("missing dir");
    assert!(matches!(&err, IoError::Io { path: p, .. } if *p == path), "{err:?}");
}
