//! The structure of the binary glTF files `write_glb` produces.

use std::path::Path;

use burgeon_mesh::io::write_glb;
use glam::DVec3;
use gltf_json::validation::Validate;
use serde_json::Value;

/// A parsed GLB: its JSON document and its binary chunk.
struct Glb {
    json: Value,
    bin: Vec<u8>,
}

fn u32_at(bytes: &[u8], offset: usize) -> u32 {
    u32::from_le_bytes(bytes[offset..offset + 4].try_into().expect("4 bytes"))
}

/// Parses a GLB file, asserting the container layout on the way.
fn parse_glb(path: &Path) -> Glb {
    let bytes = std::fs::read(path).expect("read glb");
    assert_eq!(&bytes[0..4], b"glTF", "magic");
    assert_eq!(u32_at(&bytes, 4), 2, "version");
    assert_eq!(u32_at(&bytes, 8) as usize, bytes.len(), "total length");
    assert_eq!(bytes.len() % 4, 0);

    let json_len = u32_at(&bytes, 12) as usize;
    assert_eq!(&bytes[16..20], b"JSON");
    assert_eq!(json_len % 4, 0, "JSON chunk padded to 4 bytes");
    let json_bytes = &bytes[20..20 + json_len];
    let text = std::str::from_utf8(json_bytes).expect("UTF-8 JSON");
    let trimmed = text.trim_end_matches(' ');
    assert!(json_len - trimmed.len() < 4, "JSON padded with at most 3 spaces");
    let json: Value = serde_json::from_str(trimmed).expect("JSON parses");

    let bin_header = 20 + json_len;
    let bin_len = u32_at(&bytes, bin_header) as usize;
    assert_eq!(&bytes[bin_header + 4..bin_header + 8], b"BIN\0");
    assert_eq!(bin_len % 4, 0, "BIN chunk padded to 4 bytes");
    assert_eq!(bin_header + 8 + bin_len, bytes.len(), "no bytes after the BIN chunk");
    let bin = bytes[bin_header + 8..].to_vec();
    Glb { json, bin }
}

fn octahedron(scale: f64, offset: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>, Vec<DVec3>) {
    let dirs = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
    let positions = dirs.iter().map(|d| *d * scale + offset).collect();
    let triangles = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
    (positions, triangles, dirs.to_vec())
}

fn floats(bin: &[u8], offset: usize, count: usize) -> Vec<f32> {
    (0..count).map(|i| f32::from_le_bytes(bin[offset + 4 * i..offset + 4 * i + 4].try_into().expect("4"))).collect()
}

fn as_usize(v: &Value) -> usize {
    v.as_u64().expect("unsigned integer") as usize
}

#[test]
fn glb_container_json_and_accessors_are_consistent() {
    let (positions, triangles, normals) = octahedron(0.3, DVec3::new(0.1, 2.0, -0.7));
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("octa.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write");
    let glb = parse_glb(&path);
    let json = &glb.json;

    assert_eq!(json["asset"]["version"], "2.0");
    assert_eq!(json["asset"]["generator"], format!("Burgeon {}", env!("CARGO_PKG_VERSION")));
    assert_eq!(json["scene"], 0);
    assert_eq!(json["scenes"].as_array().expect("scenes").len(), 1);
    assert_eq!(json["scenes"][0]["nodes"], serde_json::json!([0]));
    assert_eq!(json["nodes"].as_array().expect("nodes").len(), 1);
    assert_eq!(json["nodes"][0]["mesh"], 0);
    let primitives = json["meshes"][0]["primitives"].as_array().expect("primitives");
    assert_eq!(primitives.len(), 1);
    let primitive = &primitives[0];
    assert_eq!(json["materials"][0]["doubleSided"], true);
    assert!(json["materials"][0]["pbrMetallicRoughness"].is_object());

    let buffer_len = as_usize(&json["buffers"][0]["byteLength"]);
    assert_eq!(buffer_len, glb.bin.len());
    assert!(json["buffers"][0].get("uri").is_none(), "GLB buffer has no uri");

    // Accessor → (buffer view offset, count, component type).
    let accessor = |index: &Value| {
        let a = &json["accessors"][as_usize(index)];
        let view = &json["bufferViews"][as_usize(&a["bufferView"])];
        assert_eq!(view["buffer"], 0);
        assert!(view.get("byteStride").is_none(), "tightly packed views");
        let offset = as_usize(&view["byteOffset"]) + a.get("byteOffset").map_or(0, as_usize);
        let length = as_usize(&view["byteLength"]);
        assert_eq!(offset % 4, 0, "aligned");
        assert!(as_usize(&view["byteOffset"]) + length <= buffer_len);
        (a, offset, length)
    };

    let (pos, pos_offset, pos_len) = accessor(&primitive["attributes"]["POSITION"]);
    assert_eq!(pos["componentType"], 5126);
    assert_eq!(pos["type"], "VEC3");
    assert_eq!(as_usize(&pos["count"]), positions.len());
    assert_eq!(pos_len, positions.len() * 12);
    let data = floats(&glb.bin, pos_offset, positions.len() * 3);
    for (k, p) in positions.iter().enumerate() {
        assert_eq!(&data[3 * k..3 * k + 3], &p.as_vec3().to_array());
    }
    // min/max are exactly the extremes of the stored f32 values.
    for c in 0..3 {
        let column: Vec<f32> = data.iter().skip(c).step_by(3).copied().collect();
        let min = column.iter().copied().fold(f32::INFINITY, f32::min);
        let max = column.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(pos["min"][c].as_f64().expect("min") as f32, min);
        assert_eq!(pos["max"][c].as_f64().expect("max") as f32, max);
        assert_eq!(pos["min"][c].as_f64().expect("min"), f64::from(min));
    }

    let (nor, nor_offset, _) = accessor(&primitive["attributes"]["NORMAL"]);
    assert_eq!(nor["componentType"], 5126);
    assert_eq!(nor["type"], "VEC3");
    let data = floats(&glb.bin, nor_offset, positions.len() * 3);
    for (k, n) in normals.iter().enumerate() {
        assert_eq!(&data[3 * k..3 * k + 3], &n.as_vec3().to_array());
    }

    let (idx, idx_offset, idx_len) = accessor(&primitive["indices"]);
    assert_eq!(idx["componentType"], 5123, "u16 indices for a small mesh");
    assert_eq!(idx["type"], "SCALAR");
    assert_eq!(as_usize(&idx["count"]), triangles.len() * 3);
    assert_eq!(idx_len, triangles.len() * 6);
    let indices: Vec<u32> = (0..triangles.len() * 3)
        .map(|i| u32::from(u16::from_le_bytes([glb.bin[idx_offset + 2 * i], glb.bin[idx_offset + 2 * i + 1]])))
        .collect();
    assert_eq!(indices, triangles.concat());

    // gltf-json's own validation of the document.
    let root =
        gltf_json::Root::from_slice(&serde_json::to_vec(json).expect("json")).expect("gltf-json parses the document");
    let mut problems = Vec::new();
    root.validate(&root, gltf_json::Path::new, &mut |path, error| {
        problems.push(format!("{}: {error:?}", path()));
    });
    assert!(problems.is_empty(), "{problems:?}");
}

#[test]
fn glb_normals_are_unit_and_zero_normals_repaired() {
    let (positions, triangles, mut normals) = octahedron(1.0, DVec3::ZERO);
    normals[0] = DVec3::ZERO;
    normals[2] = DVec3::new(0.0, 7.0, 0.0);
    normals[4] = DVec3::new(f64::NAN, 1.0, 0.0);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("repaired.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write");
    let glb = parse_glb(&path);
    let accessor = &glb.json["accessors"][as_usize(&glb.json["meshes"][0]["primitives"][0]["attributes"]["NORMAL"])];
    let view = &glb.json["bufferViews"][as_usize(&accessor["bufferView"])];
    let data = floats(&glb.bin, as_usize(&view["byteOffset"]), positions.len() * 3);
    for k in 0..positions.len() {
        let n = glam::Vec3::from_slice(&data[3 * k..3 * k + 3]);
        assert!((n.length() - 1.0).abs() < 1e-6, "normal {k} = {n}");
        // On an octahedron centred at the origin the repaired normals point outward.
        assert!(n.dot(positions[k].as_vec3()) > 0.5, "normal {k} = {n}");
    }
}

#[test]
fn large_meshes_use_u32_indices() {
    // A strip of 70 000 vertices: too many for u16 indices.
    let n = 35_000u32;
    let positions: Vec<DVec3> =
        (0..n).flat_map(|i| [DVec3::new(f64::from(i), 0.0, 0.0), DVec3::new(f64::from(i), 1.0, 0.0)]).collect();
    let triangles: Vec<[u32; 3]> =
        (0..n - 1).flat_map(|i| [[2 * i, 2 * i + 2, 2 * i + 1], [2 * i + 1, 2 * i + 2, 2 * i + 3]]).collect();
    let normals = vec![DVec3::Z; positions.len()];
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("strip.glb");
    write_glb(&path, &positions, &triangles, &normals).expect("write");
    let glb = parse_glb(&path);
    let indices = &glb.json["accessors"][as_usize(&glb.json["meshes"][0]["primitives"][0]["indices"])];
    assert_eq!(indices["componentType"], 5125);
    assert_eq!(as_usize(&indices["count"]), triangles.len() * 3);
}
