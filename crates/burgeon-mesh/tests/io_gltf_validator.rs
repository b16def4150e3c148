//! Runs the Khronos glTF validator on GLB files written by `write_glb`.
//!
//! Needs Node.js and the validator installed with
//! `npm ci --prefix tools/gltf-validate` (from the repository root). Without
//! them this test fails, telling how to install them: it never passes silently.

use std::path::{Path, PathBuf};
use std::process::Command;

use burgeon_mesh::io::write_glb;
use glam::DVec3;

const INSTALL_HINT: &str = "install Node.js (18 or newer) and the glTF validator: \
     run `npm ci --prefix tools/gltf-validate` from the repository root";

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A unit cube around the origin: 8 vertices, 12 outward-facing triangles,
/// normals along the diagonals.
fn cube() -> (Vec<DVec3>, Vec<[u32; 3]>, Vec<DVec3>) {
    let positions: Vec<DVec3> = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { -0.5 } else { 0.5 },
                if i & 2 == 0 { -0.5 } else { 0.5 },
                if i & 4 == 0 { -0.5 } else { 0.5 },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1], // -Z
        [4, 5, 7, 6], // +Z
        [0, 1, 5, 4], // -Y
        [2, 6, 7, 3], // +Y
        [0, 4, 6, 2], // -X
        [1, 3, 7, 5], // +X
    ];
    let triangles = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
    let normals = positions.iter().map(|p| *p * 2.0).collect();
    (positions, triangles, normals)
}

/// Validates `files` with tools/gltf-validate/validate.mjs, panicking with its
/// report unless there is no error, warning or info.
fn validate(files: &[PathBuf]) {
    let root = repo_root();
    let script = root.join("tools/gltf-validate/validate.mjs");
    assert!(script.is_file(), "{} is missing", script.display());
    let module = root.join("tools/gltf-validate/node_modules/gltf-validator");
    assert!(module.is_dir(), "the glTF validator is not installed ({} is missing): {INSTALL_HINT}", module.display());
    let output = match Command::new("node").arg(&script).arg("--fail-on-infos").args(files).current_dir(&root).output()
    {
        Ok(output) => output,
        Err(e) => panic!("cannot run `node` ({e}): {INSTALL_HINT}"),
    };
    let report = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    println!("{report}");
    assert!(output.status.success(), "glTF validator failed ({}):\n{report}", output.status);
    assert_eq!(
        report.matches("numErrors=0 numWarnings=0 numInfos=0").count(),
        files.len(),
        "every file must validate cleanly:\n{report}"
    );
}

#[test]
fn written_glb_files_pass_the_khronos_validator() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut files = Vec::new();

    // A closed cube with u16 indices.
    let (positions, triangles, normals) = cube();
    let path = dir.path().join("cube.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write cube");
    files.push(path);

    // An open fan of 3 triangles (u16 indices needing 2 bytes of padding),
    // with a zero normal that must be repaired.
    let positions = vec![
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, -1.0),
        DVec3::new(0.0, 0.0, -1.5),
        DVec3::new(-1.0, 0.2, -1.0),
    ];
    let triangles = vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]];
    let mut normals = vec![DVec3::Y; positions.len()];
    normals[3] = DVec3::ZERO;
    let path = dir.path().join("fan.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write fan");
    files.push(path);

    // A strip with more vertices than u16 indices allow.
    let n = 33_000u32;
    let positions: Vec<DVec3> = (0..n)
        .flat_map(|i| {
            let x = f64::from(i) * 0.01;
            [DVec3::new(x, 0.0, 0.0), DVec3::new(x, 0.0, -1.0)]
        })
        .collect();
    let triangles: Vec<[u32; 3]> =
        (0..n - 1).flat_map(|i| [[2 * i, 2 * i + 2, 2 * i + 1], [2 * i + 1, 2 * i + 2, 2 * i + 3]]).collect();
    let normals = vec![DVec3::Y; positions.len()];
    let path = dir.path().join("strip.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write strip");
    files.push(path);

    validate(&files);
}
