//! Per-element attribute columns and the rules by which they follow topology operations.
//!
//! A column is a flat `Vec<f64>` holding `dim` values per element slot (`column[i * dim .. (i + 1) * dim]` is
//! the value of element `i`); dead slots keep whatever junk they held. Every column declares how its values
//! transfer when [`split_edge`](crate::Mesh::split_edge), [`flip_edge`](crate::Mesh::flip_edge) or
//! [`collapse_edge`](crate::Mesh::collapse_edge) create or merge elements, so that data such as the rest
//! state of a growing surface (rest edge lengths `l̄_e`, rest mean curvatures `κ̄_v`) stays meaningful while
//! the mesh is remeshed — the geometry-central "container" idea.

/// How a per-vertex column transfers through topology operations.
///
/// Parents: a split of edge `(a, b)` creates a vertex with parents `a`, `b` and weights `½, ½`. A collapse of
/// `(a, b)` gives the survivor the parents `a, b` with weights `½, ½` when it sits at the midpoint, or `1, 0`
/// (the kept endpoint first) when it sits at an endpoint. Flips never touch vertex columns.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum VertexTransfer {
    /// Linear in the parents' values: `w_a·v_a + w_b·v_b` (split midpoint = average; collapse = average, or the
    /// kept endpoint's value). Right for scalar fields such as rest curvature `κ̄_v` or concentrations.
    Interpolate,
    /// For unit vectors (directions, normals): the second value is sign-aligned to the first
    /// (`dot < 0` → negate, so that axial directions average sensibly), then averaged and normalised. If the
    /// average vanishes the first parent's value is copied. With weights `1, 0` the first value is copied.
    UnitVector,
    /// The new vertex copies its first parent (the kept endpoint of a collapse, or `edge_vertices(e)[0]` of
    /// the split or midpoint-collapsed edge). Right for labels and ids.
    Keep,
}

/// How a per-edge column transfers through topology operations.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum EdgeTransfer {
    /// The column is a length metric `L` (rest lengths `l̄_e`), each component treated independently. The
    /// rules keep an unstressed mesh (`L` = current 3-D length on every edge) exactly unstressed and preserve
    /// the strain `L / length` of a stressed one; "layout" means a triangle laid flat in 2-D from its three
    /// lengths:
    /// * **split** of `(a, b)` at `m`: both halves get `L_ab / 2`; each new edge `(m, c)` to an opposite vertex
    ///   gets the median of the `L`-layout of `(a, b, c)`: `sqrt((2 L_ac² + 2 L_bc² − L_ab²) / 4)`;
    /// * **flip** of `(a, b)` in `(a, b, c), (b, a, d)` to `(c, d)`: lay both triangles out on either side of
    ///   `(a, b)` from their `L` values, giving `R = |c − d|`, and likewise from the current lengths, giving `C`;
    ///   then `L_cd = |x_c − x_d| · R / C`;
    /// * **collapse** of `(a, b)` into `s` at `p`: the merged edge `(c, s)` of each opposite vertex `c` gets
    ///   `|x_c − p| · M_L / M_C`, with `M_L` (`M_C`) the distance from `c` to the point of `ab` at the survivor's
    ///   parameter (0, 1 or ½) in the `L`-layout (current-length layout) of `(a, b, c)`; every other edge
    ///   `(x, s)` that came from `(x, a)` or `(x, b)` gets `L_old · |x_x − p| / |x_x − x_old_endpoint|`.
    Metric,
    /// New edges copy a parent edge's value: split halves and the new cross edges copy the split edge; a flipped
    /// edge keeps its value; a merged edge keeps the value of the merged edge incident to the survivor's id.
    Copy,
}

/// How a per-face column transfers through topology operations.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum FaceTransfer {
    /// Children copy the parent face's value (split); flipped faces keep their own values; collapses just
    /// delete the two removed faces' values.
    Copy,
    /// The value is an extensive quantity (mass, area budget) and its sum is conserved: a split halves the
    /// parent's value between the two children; a flip gives both faces the average of the two; a collapse
    /// hands each removed face's value to its surviving neighbour faces (half each, or all to a single one).
    Extensive,
}

macro_rules! attr_handle {
    ($(#[$meta:meta])* $name:ident) => {
        $(#[$meta])*
        #[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub(crate) usize);

        impl $name {
            /// Position of the column in the mesh's list of columns of this kind (creation order).
            pub const fn index(self) -> usize {
                self.0
            }
        }
    };
}

attr_handle!(
    /// Typed handle of a per-vertex attribute column, returned by
    /// [`Mesh::add_vertex_attr`](crate::Mesh::add_vertex_attr). Only meaningful for the mesh that issued it.
    VertexAttr
);
attr_handle!(
    /// Typed handle of a per-edge attribute column, returned by [`Mesh::add_edge_attr`](crate::Mesh::add_edge_attr).
    /// Only meaningful for the mesh that issued it.
    EdgeAttr
);
attr_handle!(
    /// Typed handle of a per-face attribute column, returned by [`Mesh::add_face_attr`](crate::Mesh::add_face_attr).
    /// Only meaningful for the mesh that issued it.
    FaceAttr
);

/// One attribute column: `dim` f64 values per element slot, plus its transfer rule.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Column<T> {
    pub(crate) name: String,
    pub(crate) dim: usize,
    pub(crate) transfer: T,
    pub(crate) default: Vec<f64>,
    pub(crate) data: Vec<f64>,
}

impl<T> Column<T> {
    /// A column of `capacity` slots filled with `default` (empty `default` means zeros).
    ///
    /// # Panics
    /// Panics if `default` is neither empty nor of length `dim` (a programming error).
    pub(crate) fn new(name: &str, dim: usize, transfer: T, default: &[f64], capacity: usize) -> Self {
        assert!(
            default.is_empty() || default.len() == dim,
            "attribute column {name:?}: default has {} values but dim is {dim}",
            default.len()
        );
        let default = if default.is_empty() { vec![0.0; dim] } else { default.to_vec() };
        let mut data = Vec::with_capacity(capacity * dim);
        for _ in 0..capacity {
            data.extend_from_slice(&default);
        }
        Self { name: name.to_owned(), dim, transfer, default, data }
    }

    /// The value of slot `i`.
    pub(crate) fn value(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Overwrites the value of slot `i`.
    pub(crate) fn set(&mut self, i: usize, v: &[f64]) {
        let d = self.dim;
        self.data[i * d..(i + 1) * d].copy_from_slice(v);
    }

    /// Copies slot `from` into slot `to`.
    pub(crate) fn copy(&mut self, from: usize, to: usize) {
        let d = self.dim;
        self.data.copy_within(from * d..(from + 1) * d, to * d);
    }

    /// Appends one slot holding the default value.
    pub(crate) fn push_default(&mut self) {
        self.data.extend_from_slice(&self.default);
    }

    /// Rebuilds the column with only the slots listed in `order` (old slot indices, in new order).
    pub(crate) fn compact(&mut self, order: &[usize]) {
        let mut data = Vec::with_capacity(order.len() * self.dim);
        for &i in order {
            data.extend_from_slice(self.value(i));
        }
        self.data = data;
    }
}

/// Parent weights of a vertex created or merged by a topology operation.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum Blend {
    /// Weights `½, ½`.
    Half,
    /// Weights `1, 0` (the first parent wins).
    First,
}

/// Combines two parent values according to a vertex transfer rule (see [`VertexTransfer`]).
pub(crate) fn blend_vertex(transfer: VertexTransfer, a: &[f64], b: &[f64], blend: Blend) -> Vec<f64> {
    match (transfer, blend) {
        (VertexTransfer::Keep, _) | (_, Blend::First) => a.to_vec(),
        (VertexTransfer::Interpolate, Blend::Half) => a.iter().zip(b).map(|(x, y)| (x + y) * 0.5).collect(),
        (VertexTransfer::UnitVector, Blend::Half) => {
            let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            let sum: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + sign * y).collect();
            let norm = sum.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() { sum.iter().map(|x| x / norm).collect() } else { a.to_vec() }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_vector_blend_aligns_sign() {
        let v = blend_vertex(VertexTransfer::UnitVector, &[1.0, 0.0, 0.0], &[0.0, -1.0, 0.0], Blend::Half);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((v[0] - s).abs() < 1e-15 && (v[1] + s).abs() < 1e-15);
        let w = blend_vertex(VertexTransfer::UnitVector, &[1.0, 0.0], &[-1.0, 0.0], Blend::Half);
        assert_eq!(w, vec![1.0, 0.0]);
    }

    #[test]
    fn interpolate_and_keep() {
        assert_eq!(blend_vertex(VertexTransfer::Interpolate, &[1.0], &[3.0], Blend::Half), vec![2.0]);
        assert_eq!(blend_vertex(VertexTransfer::Interpolate, &[1.0], &[3.0], Blend::First), vec![1.0]);
        assert_eq!(blend_vertex(VertexTransfer::Keep, &[1.0], &[3.0], Blend::Half), vec![1.0]);
    }

    #[test]
    #[should_panic(expected = "default has 2 values")]
    fn bad_default_panics() {
        let _ = Column::new("x", 3, VertexTransfer::Keep, &[1.0, 2.0], 4);
    }
}
