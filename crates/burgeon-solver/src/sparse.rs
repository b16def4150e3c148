//! Sparsity pattern of a symmetric matrix (the Hessian of a
//! [`SecondOrderObjective`](crate::SecondOrderObjective)), stored as the lower
//! triangle in compressed sparse column (CSC) form.

use faer::sparse::SymbolicSparseColMatRef;

use crate::SolverError;

/// Lower-triangular CSC sparsity pattern of a symmetric `n × n` matrix.
///
/// Built once per topology (for a mesh: once per remeshing, from the vertex
/// pairs that share an energy term) and reused by every Newton solve on it;
/// [`NewtonWorkspace`](crate::NewtonWorkspace) keeps the symbolic Cholesky
/// factorization (fill-reducing ordering and elimination tree) for as long as
/// it is handed an equal pattern.
///
/// Layout: column `j` holds the rows `row_idx[col_ptr[j]..col_ptr[j + 1]]`,
/// strictly increasing and all `≥ j`; the first one is always `j` itself
/// (every diagonal entry is present, so the shift `H + τ I` of the
/// regularised Newton method never changes the pattern). The Hessian values
/// of [`SecondOrderObjective::hessian`](crate::SecondOrderObjective::hessian)
/// follow the same order; [`index_of`](Self::index_of) maps an entry to its
/// position, for precomputed scatter tables.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SparsePattern {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl Default for SparsePattern {
    /// The empty `0 × 0` pattern (`col_ptr = [0]`, no entries).
    fn default() -> Self {
        Self { n: 0, col_ptr: vec![0], row_idx: Vec::new() }
    }
}

impl SparsePattern {
    /// Pattern of the symmetric matrix with nonzeros at `entries`.
    ///
    /// Each `(row, col)` pair may come in any order and from either triangle
    /// (`(i, j)` and `(j, i)` denote the same entry, stored once as
    /// `(max, min)`); duplicates are merged; every diagonal entry `(i, i)` is
    /// added whether listed or not. Cost `O(n + m log m)` for `m` entries.
    ///
    /// # Errors
    /// [`SolverError::InvalidOptions`] if an index is `≥ n`.
    pub fn from_entries(n: usize, entries: impl IntoIterator<Item = (usize, usize)>) -> Result<Self, SolverError> {
        // Bucket strictly-lower entries by column, then sort and dedup each.
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for (i, j) in entries {
            if i >= n || j >= n {
                return Err(SolverError::InvalidOptions(format!(
                    "sparsity pattern entry ({i}, {j}) is out of range for dimension {n}"
                )));
            }
            if i != j {
                // (column, row) with row > column: lower triangle.
                pairs.push((i.min(j), i.max(j)));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(n + pairs.len());
        col_ptr.push(0);
        let mut next = pairs.iter().peekable();
        for j in 0..n {
            row_idx.push(j);
            while let Some(&&(col, row)) = next.peek() {
                if col != j {
                    break;
                }
                row_idx.push(row);
                next.next();
            }
            col_ptr.push(row_idx.len());
        }
        Ok(Self { n, col_ptr, row_idx })
    }

    /// Pattern with the given lower-triangular CSC layout, checked: `col_ptr`
    /// has `n + 1` entries, starts at `0`, is non-decreasing and ends at
    /// `row_idx.len()`; in every column `j` the rows are strictly increasing,
    /// all `< n`, and the first one is `j` itself (so every column is
    /// non-empty and all rows are `≥ j`). For callers that build the layout
    /// themselves (e.g. with scatter tables into it); cost `O(n + nnz)`.
    ///
    /// # Errors
    /// [`SolverError::InvalidOptions`] describing the first violation.
    pub fn from_csc(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>) -> Result<Self, SolverError> {
        let invalid = |msg: String| Err(SolverError::InvalidOptions(format!("CSC sparsity pattern: {msg}")));
        if col_ptr.len() != n + 1 {
            return invalid(format!("col_ptr has {} entries, expected n + 1 = {}", col_ptr.len(), n + 1));
        }
        if col_ptr[0] != 0 {
            return invalid(format!("col_ptr[0] is {}, expected 0", col_ptr[0]));
        }
        if col_ptr[n] != row_idx.len() {
            return invalid(format!("col_ptr[n] is {}, expected row_idx.len() = {}", col_ptr[n], row_idx.len()));
        }
        for j in 0..n {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            if start > end || end > row_idx.len() {
                return invalid(format!("col_ptr is not non-decreasing at column {j}"));
            }
            let rows = &row_idx[start..end];
            if rows.first() != Some(&j) {
                return invalid(format!("column {j} does not start with its diagonal entry"));
            }
            if let Some(w) = rows.windows(2).find(|w| w[0] >= w[1]) {
                return invalid(format!("rows of column {j} are not strictly increasing ({} then {})", w[0], w[1]));
            }
            if let Some(&last) = rows.last()
                && last >= n
            {
                return invalid(format!("row {last} in column {j} is out of range for dimension {n}"));
            }
        }
        Ok(Self { n, col_ptr, row_idx })
    }

    /// Dimension `n` of the (square) matrix.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of stored entries (lower triangle, diagonal included): the
    /// length of the Hessian values array.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Column pointers, `n + 1` entries: column `j` occupies positions
    /// `col_ptr[j]..col_ptr[j + 1]` of the values array, and `col_ptr[j]` is
    /// its diagonal entry.
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }

    /// Row index of every stored entry, increasing within each column.
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// Position of entry `(i, j)` — given in either order — in the values
    /// array, or `None` when it is not stored (or out of range). Binary
    /// search in column `min(i, j)`: `O(log d)` for `d` entries in it.
    pub fn index_of(&self, i: usize, j: usize) -> Option<usize> {
        let (row, col) = (i.max(j), i.min(j));
        if row >= self.n {
            return None;
        }
        let start = self.col_ptr[col];
        self.row_idx[start..self.col_ptr[col + 1]].binary_search(&row).ok().map(|k| start + k)
    }

    /// Position of the diagonal entry `(j, j)`, for `j < n`.
    pub(crate) fn diagonal_index(&self, j: usize) -> usize {
        self.col_ptr[j]
    }

    /// The pattern as faer's symbolic matrix (lower triangle only).
    pub(crate) fn as_faer(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_sorted_lower_csc_with_diagonals_first() -> Result<(), SolverError> {
        let p = SparsePattern::from_entries(4, [(0, 3), (3, 0), (2, 1), (1, 1), (3, 1)])?;
        assert_eq!(p.col_ptr(), &[0, 2, 5, 6, 7]);
        assert_eq!(p.row_idx(), &[0, 3, 1, 2, 3, 2, 3]);
        for j in 0..4 {
            assert_eq!(p.row_idx()[p.diagonal_index(j)], j);
        }
        assert_eq!(p.as_faer().compute_nnz(), 7);
        Ok(())
    }

    #[test]
    fn from_csc_accepts_a_valid_layout_and_rejects_broken_ones() -> Result<(), SolverError> {
        let p = SparsePattern::from_entries(4, [(0, 3), (3, 0), (2, 1), (1, 1), (3, 1)])?;
        let q = SparsePattern::from_csc(4, p.col_ptr().to_vec(), p.row_idx().to_vec())?;
        assert_eq!(p, q);
        assert_eq!(SparsePattern::from_csc(0, vec![0], vec![])?.nnz(), 0);
        let bad: [(usize, Vec<usize>, Vec<usize>); 7] = [
            (2, vec![0, 1], vec![0]),                   // col_ptr too short
            (1, vec![1, 1], vec![0]),                   // col_ptr[0] != 0
            (2, vec![0, 1, 3], vec![0, 1]),             // col_ptr[n] != nnz
            (2, vec![0, 2, 1], vec![0, 1]),             // decreasing col_ptr
            (2, vec![0, 1, 2], vec![1, 1]),             // column 0 without diagonal
            (3, vec![0, 3, 4, 5], vec![0, 2, 1, 1, 2]), // unsorted rows
            (2, vec![0, 2, 3], vec![0, 2, 1]),          // row out of range
        ];
        for (n, col_ptr, row_idx) in bad {
            assert!(SparsePattern::from_csc(n, col_ptr, row_idx).is_err());
        }
        Ok(())
    }
}
