//! Binary glTF 2.0 (`.glb`) writing.
//!
//! The JSON is built with `serde_json` rather than `gltf-json`'s structs: those
//! gain or lose fields with that crate's features (`names`, `extras`), which
//! any other crate in a build can switch on (the `gltf` crate enables `names`
//! by default), and struct literals would then stop compiling.

use std::path::Path;

use glam::DVec3;
use serde_json::{Value, json};

use super::{IoError, check_mesh, generator, unit_normals, write_atomic};

/// GLB header magic, `glTF` in ASCII.
const GLB_MAGIC: u32 = 0x4654_6C67;
/// GLB container version.
const GLB_VERSION: u32 = 2;
/// Chunk type of the JSON chunk, `JSON` in ASCII.
const CHUNK_JSON: u32 = 0x4E4F_534A;
/// Chunk type of the binary chunk, `BIN\0` in ASCII.
const CHUNK_BIN: u32 = 0x004E_4942;

/// glTF `componentType` values.
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
/// glTF `bufferView.target` values.
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// Binary glTF 2.0 (`.glb`), Y-up, metres: one mesh, one primitive, `POSITION`
/// (`f32`, with accessor min/max as required), `NORMAL` (`f32`, unit length —
/// normalised, zero normals repaired), indices (`u32` or `u16`), one default
/// PBR material (double-sided), `asset.generator` = `"Burgeon <version>"`, a
/// single scene with one node; buffer padded to 4 bytes. The output passes
/// the Khronos glTF validator with no errors, warnings, infos or hints
/// (checked by the `io_gltf_validator` test).
///
/// Positions are written as given: glTF defines +Y as up and the metre as
/// unit, so data in another convention must be converted first. A zero or
/// non-finite normal is replaced by the area-weighted normal of the triangles
/// around its vertex (or +Y if that is zero too). Indices are `u16` when
/// there are at most 65 535 vertices (65 535 itself is the primitive-restart
/// value, which glTF forbids), `u32` otherwise. The material is a matte
/// light grey (metallic 0, roughness 0.5). Attributes and indices live in
/// three tightly packed buffer views, each 4-byte aligned. The file is
/// written atomically ([`write_atomic`]).
///
/// # Errors
/// * [`IoError::Degenerate`] if there are no triangles, an index is out of
///   range, a triangle repeats a vertex, a coordinate is not finite as `f32`,
///   or `normals` does not have one entry per vertex.
/// * [`IoError::Unsupported`] if the file would exceed the 4 GiB GLB limit.
/// * [`IoError::Io`] if writing fails.
pub fn write_glb(path: &Path, positions: &[DVec3], triangles: &[[u32; 3]], normals: &[DVec3]) -> Result<(), IoError> {
    let bytes = glb_bytes(path, positions, triangles, normals)?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// The whole `.glb` file in memory.
fn glb_bytes(path: &Path, positions: &[DVec3], triangles: &[[u32; 3]], normals: &[DVec3]) -> Result<Vec<u8>, IoError> {
    check_mesh(path, positions, triangles, true)?;
    let normals = unit_normals(path, positions, triangles, normals)?;
    let too_large = || IoError::unsupported(path, "mesh is too large for a GLB file (4 GiB)");

    let vertex_count = positions.len();
    let index_count = triangles.len() * 3;
    let short_indices = vertex_count <= usize::from(u16::MAX);
    let index_size = if short_indices { 2 } else { 4 };
    let attribute_len = vertex_count * 12;
    let index_len = index_count * index_size;
    let bin_len = pad4(2 * attribute_len + index_len);

    let mut bin: Vec<u8> = Vec::new();
    bin.try_reserve_exact(bin_len).map_err(|_| too_large())?;
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in positions {
        for (k, c) in p.as_vec3().to_array().into_iter().enumerate() {
            min[k] = min[k].min(c);
            max[k] = max[k].max(c);
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for n in &normals {
        for c in n.as_vec3().to_array() {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for &v in triangles.iter().flatten() {
        if short_indices {
            // Fits: every index is below the vertex count, at most 65 535.
            bin.extend_from_slice(&(v as u16).to_le_bytes());
        } else {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    bin.resize(bin_len, 0);

    // min/max as the exact values of the f32 data (widened to f64 so that the
    // decimal text parses back to the same number), as the validator checks.
    let bounds = |b: [f32; 3]| -> Value { json!(b.map(f64::from)) };
    let document = json!({
        "asset": { "version": "2.0", "generator": generator() },
        "scene": 0,
        "scenes": [{ "name": "Burgeon", "nodes": [0] }],
        "nodes": [{ "name": "burgeon", "mesh": 0 }],
        "meshes": [{
            "name": "burgeon",
            "primitives": [{
                "attributes": { "POSITION": 0, "NORMAL": 1 },
                "indices": 2,
                "material": 0,
            }],
        }],
        "materials": [{
            "name": "Burgeon default",
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.5,
            },
            "doubleSided": true,
        }],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": FLOAT,
                "count": vertex_count,
                "type": "VEC3",
                "min": bounds(min),
                "max": bounds(max),
            },
            {
                "bufferView": 1,
                "componentType": FLOAT,
                "count": vertex_count,
                "type": "VEC3",
            },
            {
                "bufferView": 2,
                "componentType": if short_indices { UNSIGNED_SHORT } else { UNSIGNED_INT },
                "count": index_count,
                "type": "SCALAR",
            },
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": attribute_len, "target": ARRAY_BUFFER },
            {
                "buffer": 0,
                "byteOffset": attribute_len,
                "byteLength": attribute_len,
                "target": ARRAY_BUFFER,
            },
            {
                "buffer": 0,
                "byteOffset": 2 * attribute_len,
                "byteLength": index_len,
                "target": ELEMENT_ARRAY_BUFFER,
            },
        ],
        "buffers": [{ "byteLength": bin_len }],
    });
    let mut json_bytes = serde_json::to_vec(&document)
        .map_err(|e| IoError::unsupported(path, format!("cannot encode glTF JSON: {e}")))?;
    json_bytes.resize(pad4(json_bytes.len()), b' ');

    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let total_u32 = u32::try_from(total).map_err(|_| too_large())?;
    let json_len = u32::try_from(json_bytes.len()).map_err(|_| too_large())?;
    let bin_len = u32::try_from(bin.len()).map_err(|_| too_large())?;

    let mut out = Vec::new();
    out.try_reserve_exact(total).map_err(|_| too_large())?;
    for word in [GLB_MAGIC, GLB_VERSION, total_u32, json_len, CHUNK_JSON] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&json_bytes);
    for word in [bin_len, CHUNK_BIN] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&bin);
    Ok(out)
}

/// `n` rounded up to a multiple of 4.
fn pad4(n: usize) -> usize {
    n.div_ceil(4) * 4
}
