//! # burgeon-mesh
//!
//! The surface representation of Burgeon, a growth modeller after Combaz & Neyret, *Semi-interactive
//! morphogenesis* (SMI 2006): an index-based half-edge triangle mesh (manifold, boundaries allowed) whose
//! per-element attribute columns — such as the reference state of rest edge lengths `l̄_e` and rest mean
//! curvatures `κ̄_v` — survive every remeshing operation, each column declaring how it transfers.
//!
//! * [`Mesh`] — construction with full input checking ([`Mesh::from_triangles`]), queries, attribute columns,
//!   [`Mesh::validate`] and [`Mesh::compact`];
//! * [`ops`] — [`Mesh::split_edge`], [`Mesh::flip_edge`], [`Mesh::collapse_edge`];
//! * [`attributes`] — transfer rules [`VertexTransfer`], [`EdgeTransfer`], [`FaceTransfer`];
//! * [`shapes`] — built-in starting shapes; [`geometry`] — normals, areas, cotangents, Voronoi areas;
//! * [`raycast`] — the first face a ray meets (the studio's picking).

pub mod attributes;
pub mod error;
pub mod geometry;
pub mod ids;
pub mod io;
pub mod mesh;
pub mod ops;
pub mod raycast;
pub mod shapes;
pub mod validate;

pub use attributes::{EdgeAttr, EdgeTransfer, FaceAttr, FaceTransfer, VertexAttr, VertexTransfer};
pub use error::MeshError;
pub use glam::DVec3;
pub use ids::{EdgeId, FaceId, HalfedgeId, VertexId};
pub use mesh::{Mesh, Remap};
