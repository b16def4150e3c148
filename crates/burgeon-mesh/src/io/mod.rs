//! Reading and writing mesh files.
//!
//! Everything here works on plain arrays — vertex positions plus triangles as
//! index triples — so that it does not depend on the half-edge mesh type: a
//! mesh is built from a [`TriangleSoup`] by the caller, and written by handing
//! its arrays to a writer.
//!
//! * Reading: [`read_obj`], [`read_ply`] (ASCII and binary) and
//!   [`read_mesh_file`], which picks one by extension. Polygons are
//!   triangulated with [`triangulate_polygon`] (ear clipping, correct for
//!   concave polygons).
//! * Writing: [`write_ply`] (binary little-endian, `f32` coordinates plus
//!   per-vertex scalar properties), [`write_obj`] and [`write_glb`] (binary
//!   glTF 2.0 that passes the Khronos validator). All writers go through
//!   [`write_atomic`], so a failed or interrupted write never leaves a
//!   half-written file in place of a good one.
//!
//! Writers refuse data that the matching reader (or the target tools) would
//! reject: no triangles, an index out of range, a triangle that repeats a
//! vertex, or a non-finite coordinate.

mod atomic;
mod gltf;
mod obj;
mod ply;
mod triangulate;

use std::fmt;
use std::path::{Path, PathBuf};

use glam::DVec3;

pub use atomic::write_atomic;
pub use gltf::write_glb;
pub use obj::{read_obj, write_obj};
pub use ply::{read_ply, write_ply};
pub use triangulate::triangulate_polygon;

/// An error while reading or writing a mesh file. Every variant names the file.
#[derive(thiserror::Error, Debug)]
pub enum IoError {
    /// The operating system could not open, read, write or rename the file;
    /// the cause is in `source` (also returned by [`std::error::Error::source`]).
    #[error("I/O error on {}", .path.display())]
    Io {
        /// The file being read or written.
        path: PathBuf,
        /// What the operating system reported.
        source: std::io::Error,
    },
    /// The file is not valid for its format: bad syntax, a malformed header,
    /// or a face referring to a vertex that does not exist.
    #[error("{}{}: {message}", .path.display(), LineSuffix(*.line))]
    Parse {
        /// The file being read.
        path: PathBuf,
        /// The 1-based line of the problem, where the format and the reader
        /// can tell it (OBJ, ASCII PLY).
        line: Option<usize>,
        /// What is wrong, e.g. `face refers to vertex 40 but only 38 vertices are defined`.
        message: String,
    },
    /// The file or the data cannot be handled by this module: an unknown file
    /// extension, a PLY property name that is not a valid identifier, or a
    /// mesh too large for the format.
    #[error("{}: {message}", .path.display())]
    Unsupported {
        /// The file being read or written.
        path: PathBuf,
        /// What is not supported.
        message: String,
    },
    /// The data is well-formed but does not describe a usable triangle mesh:
    /// a polygon with fewer than 3 distinct vertices, a non-finite (NaN or
    /// infinite) coordinate, a file without faces; when writing, also arrays
    /// that do not fit together (an index out of range, a per-vertex array of
    /// the wrong length).
    #[error("{}{}: {message}", .path.display(), LineSuffix(*.line))]
    Degenerate {
        /// The file being read or written.
        path: PathBuf,
        /// 1-based line of a text file where the offending vertex or face is written, when known (as for
        /// [`IoError::Parse`], shown as `file:line:`).
        line: Option<usize>,
        /// What is wrong, with the vertex or face it was found at where known.
        message: String,
    },
}

/// Formats an optional line number as `:12`, or nothing.
struct LineSuffix(Option<usize>);

impl fmt::Display for LineSuffix {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, ":{line}"),
            None => Ok(()),
        }
    }
}

impl IoError {
    /// The file this error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Io { path, .. }
            | IoError::Parse { path, .. }
            | IoError::Unsupported { path, .. }
            | IoError::Degenerate { path, .. } => path,
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io { path: path.to_path_buf(), source }
    }

    pub(crate) fn parse(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        IoError::Parse { path: path.to_path_buf(), line, message: message.into() }
    }

    pub(crate) fn unsupported(path: &Path, message: impl Into<String>) -> Self {
        IoError::Unsupported { path: path.to_path_buf(), message: message.into() }
    }

    pub(crate) fn degenerate(path: &Path, message: impl Into<String>) -> Self {
        Self::degenerate_at(path, None, message)
    }

    pub(crate) fn degenerate_at(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        IoError::Degenerate { path: path.to_path_buf(), line, message: message.into() }
    }
}

/// A polygon soup read from a file, with triangulated faces and any extra
/// per-vertex scalar properties (PLY).
///
/// Vertices keep the order of the file, including vertices no face uses (see
/// [`TriangleSoup::remove_unreferenced_vertices`]). Every triangle has three
/// distinct in-range indices, and every coordinate is finite.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleSoup {
    /// Vertex positions, in file order.
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`, wound as the file's polygons.
    pub triangles: Vec<[u32; 3]>,
    /// Extra per-vertex scalar properties by name, in file order; each has one
    /// value per vertex. Only PLY files have them (e.g. `growth`, `red`, `nx`).
    pub vertex_properties: Vec<(String, Vec<f64>)>,
}

impl TriangleSoup {
    /// The values of the per-vertex property called `name`, if the file had one.
    pub fn property(&self, name: &str) -> Option<&[f64]> {
        self.vertex_properties.iter().find(|(n, _)| n == name).map(|(_, values)| values.as_slice())
    }

    /// Drops vertices that no triangle uses, renumbering the triangles and
    /// compacting the per-vertex properties to match. Returns how many
    /// vertices were dropped.
    ///
    /// # Panics
    /// If a triangle refers to a vertex past the end of `positions` (never the
    /// case for a soup returned by a reader).
    pub fn remove_unreferenced_vertices(&mut self) -> usize {
        let mut new_index = vec![u32::MAX; self.positions.len()];
        for t in &self.triangles {
            for &v in t {
                new_index[v as usize] = 0;
            }
        }
        let mut next = 0u32;
        for slot in &mut new_index {
            if *slot == 0 {
                *slot = next;
                next += 1;
            }
        }
        let kept = next as usize;
        let dropped = self.positions.len() - kept;
        if dropped == 0 {
            return 0;
        }
        retain_marked(&mut self.positions, &new_index);
        for (_, values) in &mut self.vertex_properties {
            retain_marked(values, &new_index);
        }
        for t in &mut self.triangles {
            for v in t {
                *v = new_index[*v as usize];
            }
        }
        dropped
    }
}

/// Keeps the entries of `values` whose slot in `new_index` is not `u32::MAX`.
fn retain_marked<T>(values: &mut Vec<T>, new_index: &[u32]) {
    let mut i = 0;
    values.retain(|_| {
        let keep = new_index.get(i).is_some_and(|&n| n != u32::MAX);
        i += 1;
        keep
    });
}

/// Reads a mesh file, choosing the reader by extension: `.obj` ([`read_obj`])
/// or `.ply` ([`read_ply`]), in any letter case.
///
/// # Errors
/// [`IoError::Unsupported`] for any other extension (or none); otherwise
/// whatever the chosen reader returns.
pub fn read_mesh_file(path: &Path) -> Result<TriangleSoup, IoError> {
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("obj") => read_obj(path),
        Some("ply") => read_ply(path),
        Some(other) => Err(IoError::unsupported(
            path,
            format!("unsupported mesh file extension '.{other}' (expected .obj or .ply)"),
        )),
        None => Err(IoError::unsupported(path, "mesh file has no extension (expected .obj or .ply)")),
    }
}

/// The generator string written into files: `Burgeon <version>`.
pub(crate) fn generator() -> String {
    format!("Burgeon {}", env!("CARGO_PKG_VERSION"))
}

/// Checks what every writer needs: at least one triangle, indices in range,
/// three distinct vertices per triangle, finite coordinates (and, when
/// `as_f32`, coordinates that stay finite as `f32`).
pub(crate) fn check_mesh(
    path: &Path,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    as_f32: bool,
) -> Result<(), IoError> {
    if triangles.is_empty() {
        return Err(IoError::degenerate(path, "mesh has no triangles"));
    }
    if u32::try_from(positions.len()).is_err() {
        return Err(IoError::unsupported(
            path,
            format!("{} vertices are more than 32-bit indices can address", positions.len()),
        ));
    }
    for (i, p) in positions.iter().enumerate() {
        let fits = if as_f32 { p.as_vec3().is_finite() } else { p.is_finite() };
        if !fits {
            let what =
                if p.is_finite() { "a coordinate too large for 32-bit floats" } else { "a non-finite coordinate" };
            return Err(IoError::degenerate(path, format!("vertex {i} has {what}: {p}")));
        }
    }
    for (i, t) in triangles.iter().enumerate() {
        if let Some(&v) = t.iter().find(|&&v| v as usize >= positions.len()) {
            return Err(IoError::degenerate(
                path,
                format!("triangle {i} refers to vertex {v} but only {} vertices were given", positions.len()),
            ));
        }
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return Err(IoError::degenerate(path, format!("triangle {i} repeats a vertex: {t:?}")));
        }
    }
    Ok(())
}

/// Unit-length per-vertex normals for writing: each given normal normalised;
/// a zero or non-finite one replaced by the area-weighted normal of the
/// triangles around the vertex, or by +Y where that is zero too.
pub(crate) fn unit_normals(
    path: &Path,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    normals: &[DVec3],
) -> Result<Vec<DVec3>, IoError> {
    if normals.len() != positions.len() {
        return Err(IoError::degenerate(
            path,
            format!("{} normals given for {} vertices", normals.len(), positions.len()),
        ));
    }
    let mut repaired: Option<Vec<DVec3>> = None;
    let mut out = Vec::with_capacity(normals.len());
    for (i, n) in normals.iter().enumerate() {
        // Normalising in f64 and checking the f32 result keeps the unit length
        // within what validators accept after the cast.
        if let Some(unit) = n.try_normalize().filter(|u| u.as_vec3().is_finite()) {
            out.push(unit);
        } else {
            let face_normals = repaired.get_or_insert_with(|| {
                let mut acc = vec![DVec3::ZERO; positions.len()];
                for t in triangles {
                    let [a, b, c] = t.map(|v| positions[v as usize]);
                    let n = (b - a).cross(c - a);
                    for &v in t {
                        acc[v as usize] += n;
                    }
                }
                acc
            });
            out.push(face_normals[i].try_normalize().unwrap_or(DVec3::Y));
        }
    }
    Ok(out)
}
