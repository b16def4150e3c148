//! Typed element handles.
//!
//! Every element kind of the mesh (vertex, edge, face, half-edge) gets its own newtype over `u32`, so that a
//! vertex index can never be passed where a face index is expected. An id is a plain slot index into the
//! mesh's element arrays and into every attribute column of that kind (`column[id.index() * dim ..]`).
//!
//! Ids stay valid through [`split_edge`](crate::Mesh::split_edge), [`flip_edge`](crate::Mesh::flip_edge) and
//! [`collapse_edge`](crate::Mesh::collapse_edge) (except the elements those operations delete); only
//! [`compact`](crate::Mesh::compact) renumbers them, and it returns a [`Remap`](crate::Remap) describing how.
//! Half-edge ids are the exception: half-edge `2e` and `2e + 1` are the two sides of edge `e`, and an
//! operation may reassign which side carries which data.

use std::fmt;

/// Sentinel stored in the internal arrays for "no element" (boundary half-edge face, dead slot, ...).
pub(crate) const NONE: u32 = u32::MAX;

macro_rules! id_type {
    ($(#[$meta:meta])* $name:ident, $what:literal) => {
        $(#[$meta])*
        #[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub(crate) u32);

        impl $name {
            #[doc = concat!("Wraps a raw ", $what, " slot index.")]
            ///
            /// # Panics
            /// Panics if `index` does not fit in a `u32` below `u32::MAX` (that value is reserved internally as
            /// the "no element" sentinel).
            pub const fn new(index: usize) -> Self {
                assert!(index < u32::MAX as usize, "element index does not fit in u32");
                Self(index as u32)
            }

            #[doc = concat!("The slot index of this ", $what, ", usable to index arrays and attribute columns.")]
            pub const fn index(self) -> usize {
                self.0 as usize
            }

            /// The raw `u32` value (the same number as [`index`](Self::index)).
            pub const fn raw(self) -> u32 {
                self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}", self.0)
            }
        }

        impl From<$name> for usize {
            fn from(id: $name) -> usize {
                id.index()
            }
        }
    };
}

id_type!(
    /// Handle of a vertex of a [`Mesh`](crate::Mesh).
    VertexId,
    "vertex"
);
id_type!(
    /// Handle of an (undirected) edge of a [`Mesh`](crate::Mesh).
    EdgeId,
    "edge"
);
id_type!(
    /// Handle of a triangle face of a [`Mesh`](crate::Mesh).
    FaceId,
    "face"
);
id_type!(
    /// Handle of a half-edge (a directed side of an edge) of a [`Mesh`](crate::Mesh).
    ///
    /// Half-edges `2e` and `2e + 1` are the two sides of edge `e`; they are twins of each other.
    HalfedgeId,
    "half-edge"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let v = VertexId::new(42);
        assert_eq!(v.index(), 42);
        assert_eq!(v.raw(), 42);
        assert_eq!(v.to_string(), "42");
        assert!(EdgeId::new(1) < EdgeId::new(2));
    }
}
