//! Stanford PLY reading (ASCII and binary) and binary writing.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::Path;

use glam::DVec3;
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType};

use super::triangulate::{PolygonError, triangulate};
use super::{IoError, TriangleSoup, check_mesh, generator, write_atomic};

/// Names a face element may give its list of vertex indices.
const FACE_LIST_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

/// Reads a PLY file (ASCII, binary little-endian or binary big-endian) as a
/// triangle soup.
///
/// The `vertex` element must have scalar `x`, `y` and `z` properties of any
/// numeric type; every other scalar vertex property (`float`, `double` or any
/// integer type, e.g. `growth`, `nx`, `red`) is kept in
/// [`TriangleSoup::vertex_properties`] by name, as `f64`, in header order.
/// The `face` element's `vertex_indices` (or `vertex_index`) list, of any
/// integer types, gives the polygons, which are triangulated with
/// [`triangulate_polygon`](super::triangulate_polygon). Other elements
/// (edges, materials, ...) and list properties on vertices are skipped.
///
/// # Errors
/// * [`IoError::Io`] if the file cannot be opened.
/// * [`IoError::Parse`] for a malformed header or payload, missing `x`/`y`/`z`
///   or face index list, or a face that refers to a vertex that does not
///   exist (the message names the face; for ASCII files `line` is set).
/// * [`IoError::Degenerate`] for a NaN or infinite coordinate, a face with
///   fewer than 3 distinct vertices (or one that visits a vertex twice), or a
///   file without faces (a point cloud).
pub fn read_ply(path: &Path) -> Result<TriangleSoup, IoError> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    let mut reader = Reader::new(BufReader::new(file));
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| ply_error(path, &e, true))?;
    let ascii = header.encoding == Encoding::Ascii;
    // Where the payload starts: in ASCII each element instance is one line.
    let first_payload_line = reader.line();

    let vertex_def = header
        .elements
        .get("vertex")
        .ok_or_else(|| IoError::parse(path, None, "PLY header has no 'vertex' element"))?;
    for axis in ["x", "y", "z"] {
        match vertex_def.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(IoError::parse(
                    path,
                    None,
                    format!("vertex property '{axis}' is a list, expected a number"),
                ));
            }
            None => {
                return Err(IoError::parse(path, None, format!("vertex element has no '{axis}' property")));
            }
        }
    }
    let extra_names: Vec<String> = vertex_def
        .properties
        .values()
        .filter(|p| matches!(p.data_type, PropertyType::Scalar(_)) && !is_axis(&p.name))
        .map(|p| p.name.clone())
        .collect();

    let Some(face_def) = header.elements.get("face").filter(|d| d.count > 0) else {
        return Err(IoError::degenerate(path, "file has no faces"));
    };
    check_face_list(path, face_def)?;

    let mut vertices: Vec<VertexRecord> = Vec::new();
    let mut faces: Vec<FaceRecord> = Vec::new();
    let mut vertex_line = 0;
    let mut face_line = 0;
    let mut line = first_payload_line;
    for (name, def) in &header.elements {
        let result = match name.as_str() {
            "vertex" => {
                vertex_line = line;
                read_element(&mut reader, def, &header).map(|v| vertices = v)
            }
            "face" => {
                face_line = line;
                read_element(&mut reader, def, &header).map(|f| faces = f)
            }
            _ => read_element::<Skip>(&mut reader, def, &header).map(drop),
        };
        result.map_err(|e| ply_error(path, &e, ascii))?;
        line = line.saturating_add(def.count);
    }
    let line_of = |first: usize, i: usize| ascii.then(|| first.saturating_add(i));

    let mut positions = Vec::with_capacity(vertices.len());
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(vertices.len()); extra_names.len()];
    for (i, v) in vertices.into_iter().enumerate() {
        let p = DVec3::from_array(v.xyz);
        if !p.is_finite() {
            return Err(IoError::degenerate_at(
                path,
                line_of(vertex_line, i),
                format!("vertex {i} has a non-finite coordinate ({p})"),
            ));
        }
        positions.push(p);
        for (column, value) in columns.iter_mut().zip(v.extra) {
            column.push(value);
        }
    }

    let count = positions.len();
    let mut triangles = Vec::with_capacity(faces.len());
    let mut polygon: Vec<u32> = Vec::new();
    for (f, face) in faces.iter().enumerate() {
        polygon.clear();
        for &v in &face.indices {
            match u32::try_from(v) {
                Ok(v) if (v as usize) < count => polygon.push(v),
                _ => {
                    return Err(IoError::parse(
                        path,
                        line_of(face_line, f),
                        format!("face {f} refers to vertex {v} but only {count} vertices are defined"),
                    ));
                }
            }
        }
        triangulate(&positions, &polygon, &mut triangles).map_err(|e| {
            let message = match e {
                PolygonError::TooFewVertices { .. } => "has fewer than 3 distinct vertices".to_string(),
                PolygonError::RepeatedVertex(v) => format!("visits vertex {v} more than once"),
                other => other.to_string(),
            };
            IoError::degenerate_at(path, line_of(face_line, f), format!("face {f} {message}"))
        })?;
    }

    Ok(TriangleSoup { positions, triangles, vertex_properties: extra_names.into_iter().zip(columns).collect() })
}

fn is_axis(name: &str) -> bool {
    matches!(name, "x" | "y" | "z")
}

/// Checks that the face element has an integer `vertex_indices` list.
fn check_face_list(path: &Path, face_def: &ElementDef) -> Result<(), IoError> {
    let list = FACE_LIST_NAMES.iter().find_map(|name| face_def.properties.get(*name));
    match list.map(|p| &p.data_type) {
        Some(PropertyType::List(_, item)) if !matches!(item, ScalarType::Float | ScalarType::Double) => Ok(()),
        Some(_) => Err(IoError::parse(path, None, "face property 'vertex_indices' must be a list of integers")),
        None => Err(IoError::parse(path, None, "face element has no 'vertex_indices' (or 'vertex_index') list")),
    }
}

fn read_element<E: PropertyAccess>(
    reader: &mut Reader<BufReader<File>>,
    def: &ElementDef,
    header: &Header,
) -> Result<Vec<E>, ParseError> {
    Parser::<E>::new().read_payload_for_element(reader, def, header)
}

/// Converts a ply-rs error, keeping its line number only where lines mean
/// something (the header, ASCII payloads).
fn ply_error(path: &Path, e: &ParseError, lines_meaningful: bool) -> IoError {
    let text = e.to_string();
    // Display is "Line N: message" when there is a line; keep only the message,
    // flattened onto one line.
    let message = match e.line() {
        Some(n) => text.strip_prefix(&format!("Line {n}: ")).unwrap_or(&text).to_string(),
        None => text,
    };
    let message = message.replace("\n'", "'");
    let mut parts: Vec<String> = Vec::new();
    for part in message.split(['\n', '\t']).map(str::trim) {
        let part = match part.strip_prefix("String: ") {
            Some(line) => format!("the line reads {line}"),
            None => reword_grammar_error(part).unwrap_or_else(|| part.to_string()),
        };
        // Nested ply-rs errors repeat the offending line.
        if !part.is_empty() && !parts.contains(&part) {
            parts.push(part);
        }
    }
    let message = parts.join("; ");
    IoError::parse(path, e.line().filter(|_| lines_meaningful), message)
}

/// ply-rs's header grammar errors end in the `Debug` form of its parser's error, `Error: ParseError { location:
/// LineCol { line: 1, column: 10, offset: 9 }, expected: ExpectedSet { expected: {"\"char\"", …} } }`; reworded
/// as `at column 10, expected one of: char, …` (`None` for any other text).
fn reword_grammar_error(part: &str) -> Option<String> {
    let rest = part.strip_prefix("Error: ParseError {")?;
    let column = rest.split("column: ").nth(1).and_then(|c| c.split(|ch: char| !ch.is_ascii_digit()).next());
    let set = rest.split("expected: {").nth(1).unwrap_or("");
    // The set's tokens are quoted twice: `"\"float\""`.
    let mut expected: Vec<&str> = set.split("\\\"").skip(1).step_by(2).collect();
    if set.contains("' '") {
        expected.push("a space");
    }
    let at = column.map(|c| format!("at column {c}, ")).unwrap_or_default();
    Some(if expected.is_empty() {
        format!("{at}the header line does not follow the PLY grammar")
    } else {
        format!("{at}expected one of: {}", expected.join(", "))
    })
}

/// A vertex as read: its position and its other scalar properties, in header
/// order (ply-rs sets properties in the order the header declares them).
#[derive(Default)]
struct VertexRecord {
    xyz: [f64; 3],
    extra: Vec<f64>,
}

impl VertexRecord {
    fn set(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        match name {
            "x" => self.xyz[0] = value,
            "y" => self.xyz[1] = value,
            "z" => self.xyz[2] = value,
            _ => self.extra.push(value),
        }
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for VertexRecord {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, name: &str, value: i8) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_uchar(&mut self, name: &str, value: u8) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_short(&mut self, name: &str, value: i16) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_ushort(&mut self, name: &str, value: u16) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_int(&mut self, name: &str, value: i32) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_uint(&mut self, name: &str, value: u32) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set(name, value)
    }
}

/// A face as read: its vertex indices, widened to `i64`.
#[derive(Default)]
struct FaceRecord {
    indices: Vec<i64>,
}

impl FaceRecord {
    fn set<T: Into<i64>>(&mut self, name: &str, values: Vec<T>) -> PropertyAccessResult {
        if FACE_LIST_NAMES.contains(&name) {
            self.indices = values.into_iter().map(Into::into).collect();
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
}

impl PropertyAccess for FaceRecord {
    fn new() -> Self {
        Self::default()
    }
    fn set_list_char(&mut self, name: &str, value: Vec<i8>) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn set_list_uchar(&mut self, name: &str, value: Vec<u8>) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn set_list_short(&mut self, name: &str, value: Vec<i16>) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn set_list_ushort(&mut self, name: &str, value: Vec<u16>) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn set_list_int(&mut self, name: &str, value: Vec<i32>) -> PropertyAccessResult {
        self.set(name, value)
    }
    fn set_list_uint(&mut self, name: &str, value: Vec<u32>) -> PropertyAccessResult {
        self.set(name, value)
    }
}

/// An element whose values are not needed (ply-rs ignores every property).
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// Whether `name` is a valid PLY property identifier: `[A-Za-z_][A-Za-z0-9_]*`.
fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Binary little-endian PLY: vertex `x y z` as `float` (`f32` — what
/// ParaView/Blender/libigl expect) plus each extra property as a `float` named
/// as given, face list `uchar`/`int` `vertex_indices`. Property names must be
/// valid PLY identifiers (`[A-Za-z_][A-Za-z0-9_]*`, else
/// [`IoError::Unsupported`]).
///
/// Each property must have one value per vertex; values are narrowed to
/// `f32` (NaN stays NaN). The header carries a `comment Burgeon <version>`
/// line. The file is written atomically ([`write_atomic`]).
///
/// # Errors
/// * [`IoError::Unsupported`] for a property name that is not an identifier,
///   is `x`, `y` or `z`, or is given twice; or more vertices than a PLY `int`
///   index can address.
/// * [`IoError::Degenerate`] if there are no triangles, an index is out of
///   range, a triangle repeats a vertex, a coordinate is not finite as `f32`,
///   or a property does not have one value per vertex.
/// * [`IoError::Io`] if writing fails.
pub fn write_ply(
    path: &Path,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    vertex_properties: &[(&str, &[f64])],
) -> Result<(), IoError> {
    check_mesh(path, positions, triangles, true)?;
    if i32::try_from(positions.len()).is_err() {
        return Err(IoError::unsupported(
            path,
            format!("{} vertices are more than PLY 'int' indices can address", positions.len()),
        ));
    }
    for (k, (name, values)) in vertex_properties.iter().enumerate() {
        if !is_identifier(name) {
            return Err(IoError::unsupported(
                path,
                format!("'{name}' is not a valid PLY property name (expected [A-Za-z_][A-Za-z0-9_]*)"),
            ));
        }
        if is_axis(name) || vertex_properties[..k].iter().any(|(n, _)| n == name) {
            return Err(IoError::unsupported(
                path,
                format!("vertex property '{name}' is given twice (x, y and z are the position)"),
            ));
        }
        if values.len() != positions.len() {
            return Err(IoError::degenerate(
                path,
                format!("vertex property '{name}' has {} values for {} vertices", values.len(), positions.len()),
            ));
        }
    }

    write_atomic(path, |w| {
        let mut header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment {}\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\n",
            generator(),
            positions.len()
        );
        for (name, _) in vertex_properties {
            header.push_str(&format!("property float {name}\n"));
        }
        header.push_str(&format!(
            "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
            triangles.len()
        ));
        w.write_all(header.as_bytes())?;

        let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
        for (i, p) in positions.iter().enumerate() {
            for c in p.as_vec3().to_array() {
                buf.extend_from_slice(&c.to_le_bytes());
            }
            for (_, values) in vertex_properties {
                buf.extend_from_slice(&(values[i] as f32).to_le_bytes());
            }
            flush_if_full(w, &mut buf)?;
        }
        for t in triangles {
            buf.push(3);
            for &v in t {
                // In range for i32: checked above against the vertex count.
                buf.extend_from_slice(&(v as i32).to_le_bytes());
            }
            flush_if_full(w, &mut buf)?;
        }
        w.write_all(&buf)
    })
}

fn flush_if_full(w: &mut dyn Write, buf: &mut Vec<u8>) -> std::io::Result<()> {
    if buf.len() >= (1 << 16) - 256 {
        w.write_all(buf)?;
        buf.clear();
    }
    Ok(())
}
