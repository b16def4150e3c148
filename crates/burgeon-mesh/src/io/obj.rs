//! Wavefront OBJ reading and writing.

use std::fs;
use std::path::Path;

use glam::DVec3;

use super::triangulate::{PolygonError, triangulate};
use super::{IoError, TriangleSoup, check_mesh, generator, unit_normals, write_atomic};

/// Reads a Wavefront OBJ file as one triangle soup.
///
/// All objects and groups of the file (`o`, `g`, `usemtl` sections) go into
/// the one soup with the file's global vertex numbering, so faces of
/// different groups that share vertices stay connected. Polygons are
/// triangulated with [`triangulate_polygon`](super::triangulate_polygon)
/// (ear clipping: concave polygons are handled). Face indices may be
/// negative (relative to the last vertex defined), and only the vertex
/// index of `v/vt/vn` is used: normals, texture coordinates, vertex colours,
/// a `w` coordinate, materials, lines (`l`) and points (`p`) are ignored, as
/// is everything after a `#`. Coordinates are read as `f64`, and vertices
/// keep the file's order (unused ones included).
///
/// # Errors
/// * [`IoError::Io`] if the file cannot be read.
/// * [`IoError::Parse`] with the line number for a malformed `v` or `f` line
///   or a face that refers to a vertex the file does not define, e.g.
///   `bad.obj:12: face refers to vertex 40 but only 38 vertices are defined`.
/// * [`IoError::Degenerate`] for a NaN or infinite coordinate, a face with
///   fewer than 3 distinct vertices (or one that visits a vertex twice), or a
///   file with no faces.
pub fn read_obj(path: &Path) -> Result<TriangleSoup, IoError> {
    // Parsed here rather than with `tobj`: tobj renumbers the vertices of each
    // object/group/material section separately (merging its models splits
    // vertices shared between groups, cracking the mesh), keeps only the
    // vertices faces use, in first-use order, reads `f32` unless its `use_f64`
    // feature is on, reports errors without line numbers, turns `l` polylines
    // into faces, and its `triangulate` option fans, wrong for concave polygons.
    let bytes = fs::read(path).map_err(|e| IoError::io(path, e))?;
    // Non-UTF-8 bytes (Latin-1 comments or names) only matter inside numbers,
    // where the replacement character still fails to parse.
    let text = String::from_utf8_lossy(&bytes);
    parse_obj(path, &text)
}

/// One `f` line: its line number and where its indices start in the flat list.
struct FaceRecord {
    line: usize,
    start: usize,
}

fn parse_obj(path: &Path, text: &str) -> Result<TriangleSoup, IoError> {
    let mut positions: Vec<DVec3> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut faces: Vec<FaceRecord> = Vec::new();

    for (line_index, raw) in text.lines().enumerate() {
        let line = line_index + 1;
        let content = raw.split_once('#').map_or(raw, |(before, _)| before);
        let mut tokens = content.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let mut coordinates = [0.0f64; 3];
                for (k, slot) in coordinates.iter_mut().enumerate() {
                    let Some(token) = tokens.next() else {
                        return Err(IoError::parse(
                            path,
                            Some(line),
                            format!("vertex has {k} coordinates, expected 3"),
                        ));
                    };
                    *slot = token.parse().map_err(|_| {
                        IoError::parse(path, Some(line), format!("vertex coordinate '{token}' is not a number"))
                    })?;
                }
                let p = DVec3::from_array(coordinates);
                if !p.is_finite() {
                    return Err(IoError::degenerate_at(
                        path,
                        Some(line),
                        format!("vertex {} has a non-finite coordinate ({p})", positions.len() + 1),
                    ));
                }
                positions.push(p);
            }
            Some("f") => {
                let start = indices.len();
                for token in tokens {
                    let vertex_part = token.split_once('/').map_or(token, |(v, _)| v);
                    let index = parse_face_index(path, line, token, vertex_part, positions.len())?;
                    indices.push(index);
                }
                let count = indices.len() - start;
                if count < 3 {
                    return Err(IoError::degenerate_at(
                        path,
                        Some(line),
                        format!("face has {count} vertices, a polygon needs 3"),
                    ));
                }
                faces.push(FaceRecord { line, start });
            }
            _ => {}
        }
    }

    if faces.is_empty() {
        return Err(IoError::degenerate(path, "file has no faces"));
    }
    let mut triangles = Vec::with_capacity(indices.len().saturating_sub(2 * faces.len()));
    for (k, face) in faces.iter().enumerate() {
        let end = faces.get(k + 1).map_or(indices.len(), |next| next.start);
        let polygon = &indices[face.start..end];
        // Checked here rather than while reading so that a face may refer to
        // a vertex defined further down, as the OBJ numbering allows.
        if let Some(&v) = polygon.iter().find(|&&v| v as usize >= positions.len()) {
            return Err(IoError::parse(
                path,
                Some(face.line),
                format!("face refers to vertex {} but only {} vertices are defined", u64::from(v) + 1, positions.len()),
            ));
        }
        triangulate(&positions, polygon, &mut triangles).map_err(|e| {
            let line = face.line;
            match e {
                PolygonError::TooFewVertices { .. } => {
                    IoError::degenerate_at(path, Some(line), "face has fewer than 3 distinct vertices")
                }
                PolygonError::RepeatedVertex(v) => IoError::degenerate_at(
                    path,
                    Some(line),
                    format!("face visits vertex {} more than once", u64::from(v) + 1),
                ),
                other => IoError::degenerate_at(path, Some(line), format!("face: {other}")),
            }
        })?;
    }
    Ok(TriangleSoup { positions, triangles, vertex_properties: Vec::new() })
}

/// Turns the vertex part of one face token into a 0-based index. Negative
/// indices count back from the last vertex defined so far (`-1` is it).
fn parse_face_index(path: &Path, line: usize, token: &str, vertex_part: &str, defined: usize) -> Result<u32, IoError> {
    let index: i64 = vertex_part.parse().map_err(|_| {
        IoError::parse(path, Some(line), format!("face vertex '{token}' does not start with a vertex index"))
    })?;
    let resolved = match index {
        0 => {
            return Err(IoError::parse(path, Some(line), "face refers to vertex 0, but OBJ vertex numbers start at 1"));
        }
        i if i > 0 => i - 1,
        i => i64::try_from(defined).unwrap_or(i64::MAX).saturating_add(i),
    };
    if resolved < 0 {
        return Err(IoError::parse(
            path,
            Some(line),
            format!("face refers to vertex {index} (relative) but only {defined} vertices are defined before it"),
        ));
    }
    u32::try_from(resolved).map_err(|_| {
        IoError::parse(
            path,
            Some(line),
            format!("face refers to vertex {index}, beyond what 32-bit indices can address"),
        )
    })
}

/// Writes a Wavefront OBJ: `v` lines at full `f64` precision, optional `vn`
/// per-vertex normals (pass `None` to skip), and `f a//a b//b c//c` faces,
/// 1-based.
///
/// Coordinates are written with Rust's shortest round-trip formatting
/// (`{}`), so [`read_obj`] gives back exactly the same `f64` values. Normals are written
/// normalised; a zero or non-finite normal is replaced by the area-weighted
/// normal of the triangles around its vertex. Without normals faces are
/// written `f a b c`. The file is written atomically ([`write_atomic`]).
///
/// # Errors
/// [`IoError::Degenerate`] if there are no triangles, an index is out of
/// range, a triangle repeats a vertex, a coordinate is not finite or the
/// normals are not one per vertex; [`IoError::Io`] if writing fails.
pub fn write_obj(
    path: &Path,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    normals: Option<&[DVec3]>,
) -> Result<(), IoError> {
    check_mesh(path, positions, triangles, false)?;
    let normals = normals.map(|n| unit_normals(path, positions, triangles, n)).transpose()?;
    write_atomic(path, |w| {
        writeln!(w, "# {}", generator())?;
        writeln!(w, "# {} vertices, {} triangles", positions.len(), triangles.len())?;
        for p in positions {
            writeln!(w, "v {} {} {}", p.x, p.y, p.z)?;
        }
        if let Some(normals) = &normals {
            for n in normals {
                writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
            }
        }
        for t in triangles {
            let [a, b, c] = t.map(|v| u64::from(v) + 1);
            if normals.is_some() {
                writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
            } else {
                writeln!(w, "f {a} {b} {c}")?;
            }
        }
        Ok(())
    })
}
