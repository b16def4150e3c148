//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong when building, checking or editing a [`Mesh`](crate::Mesh).
///
/// Construction errors ([`Mesh::from_triangles`](crate::Mesh::from_triangles)) carry the indices of the
/// offending input element (face index in the input slice, raw vertex indices), so that a user can find the
/// problem in the file they imported. The `Display` text always names the element.
#[derive(Error, Debug, Clone, PartialEq)]
pub enum MeshError {
    /// The input has no triangles.
    #[error("mesh has no faces")]
    Empty,
    /// A triangle refers to a vertex index that does not exist.
    #[error("face {face} refers to vertex {index}, but there are only {vertex_count} vertices (index out of range)")]
    IndexOutOfRange {
        /// Index of the triangle in the input slice.
        face: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertex positions supplied.
        vertex_count: usize,
    },
    /// A triangle repeats a vertex or has (numerically) zero area: `area <= 1e-14 * bbox_diagonal²`.
    #[error("face {face} is degenerate: {reason}")]
    DegenerateFace {
        /// Index of the triangle in the input slice.
        face: usize,
        /// Human-readable cause, naming the vertices involved.
        reason: String,
    },
    /// An edge is used by more than two triangles.
    #[error("edge ({a}, {b}) is shared by {faces} faces (non-manifold)")]
    NonManifoldEdge {
        /// Smaller vertex index of the edge.
        a: u32,
        /// Larger vertex index of the edge.
        b: u32,
        /// Number of triangles using the edge.
        faces: usize,
    },
    /// Two triangles traverse the same edge in the same direction (their orientations disagree).
    #[error(
        "face {face} traverses edge ({a} -> {b}) in the same direction as an earlier face (inconsistent orientation)"
    )]
    InconsistentOrientation {
        /// Index of the (second) triangle in the input slice.
        face: usize,
        /// Start vertex of the doubly-traversed directed edge.
        a: u32,
        /// End vertex of the doubly-traversed directed edge.
        b: u32,
    },
    /// The faces around a vertex form more than one fan (a "bow-tie").
    #[error("vertex {vertex} is non-manifold: its faces form more than one fan (bow-tie)")]
    NonManifoldVertex {
        /// The offending vertex index.
        vertex: u32,
    },
    /// A vertex is used by no triangle.
    #[error("vertex {vertex} is isolated: it is used by no face")]
    IsolatedVertex {
        /// The offending vertex index.
        vertex: u32,
    },
    /// A vertex position has a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite position")]
    NonFinitePosition {
        /// The offending vertex index.
        vertex: u32,
    },
    /// A [`validate`](crate::Mesh::validate) failure or an invalid parameter; the text names the element.
    #[error("invalid: {0}")]
    Invalid(String),
    /// A topology operation was refused because it would break manifoldness, the boundary, or the geometry;
    /// the mesh was left untouched.
    #[error("operation refused: {0}")]
    OperationRefused(String),
}
