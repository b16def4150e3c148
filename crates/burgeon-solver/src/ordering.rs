//! Fill-reducing orderings for the sparse Cholesky factorization: faer's approximate minimum degree (AMD), and a
//! nested dissection written here for the graphs of surface meshes, the better of the two kept per pattern.
//!
//! A mesh Hessian's graph is that of a 2-manifold (a vertex's three coordinates, coupled to its one ring). For such
//! graphs nested dissection (George 1973) — order two halves first, recursively, and the small separator between
//! them last — fills less than minimum degree, and its elimination tree splits near the root into two subtrees of
//! about equal work, which the triangular solves of [`crate::trisolve`] run in parallel. Measured on icospheres'
//! one-ring patterns: 4.19 million factor values against AMD's 5.30 million at 10k vertices (−21 %), 20.0 against
//! 26.1 million at 40k (−23 %). On graphs it suits badly the AMD ordering is kept, so the choice never fills more
//! than faer's default.
//!
//! Everything here is sequential and order-fixed: one pattern always gives one permutation.

use faer::Side;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};

use crate::{SolverError, SparsePattern};

/// A part of the graph no larger than this (in unknowns) is not split further: its unknowns are ordered as the
/// breadth-first search met them. Measured on the 10k (40k) icosphere's one-ring pattern: leaves of 3 unknowns
/// (one vertex) give 4.14 (19.8) million factor values, of 12 unknowns 4.19 (20.0), of 48 unknowns 4.34 (20.6).
/// 3 would save another 1 %; it was measured after the scenes and snapshots had been checked with 12.
const LEAF: usize = 12;

/// A separator is taken at a breadth-first level with at least this share of the part's unknowns on each side;
/// among those levels, the smallest one.
const MIN_BALANCE: f64 = 0.3;

/// The symbolic Cholesky factorization of `pattern` under the ordering of the two (AMD, nested dissection) whose
/// factor holds fewer values; AMD on a tie. Deterministic.
///
/// # Errors
/// [`SolverError::InvalidOptions`] if faer's symbolic factorization fails.
pub(crate) fn symbolic_cholesky(pattern: &SparsePattern) -> Result<SymbolicCholesky<usize>, SolverError> {
    let failed = |e| SolverError::InvalidOptions(format!("symbolic Cholesky factorization failed: {e:?}"));
    let params = CholeskySymbolicParams::default();
    let amd =
        factorize_symbolic_cholesky(pattern.as_faer(), Side::Lower, SymmetricOrdering::Amd, params).map_err(failed)?;
    let fwd = nested_dissection(pattern);
    let mut inv = vec![0; fwd.len()];
    for (i, &f) in fwd.iter().enumerate() {
        inv[f] = i;
    }
    let perm = PermRef::new_checked(&fwd, &inv, fwd.len());
    let nd = factorize_symbolic_cholesky(pattern.as_faer(), Side::Lower, SymmetricOrdering::Custom(perm), params)
        .map_err(failed)?;
    Ok(if nd.len_val() < amd.len_val() { nd } else { amd })
}

/// A nested-dissection ordering of `pattern`'s graph: `fwd[i]` is the original index of the `i`-th unknown
/// eliminated.
///
/// Unknowns with the same closed neighbourhood that are numbered consecutively (a vertex's coordinates) are
/// merged first and stay together. Each part is split at a level of a breadth-first search from a
/// pseudo-peripheral node (the far end of two searches): the level with the fewest unknowns among those leaving
/// at least [`MIN_BALANCE`] on each side, thinned to its nodes that touch the next level. The parts are ordered
/// first, the separator after them; disconnected parts are ordered one after another; a part of at most [`LEAF`]
/// unknowns, or of fewer than three levels, is not split. `O(nnz log n)`, with an explicit stack.
pub(crate) fn nested_dissection(pattern: &SparsePattern) -> Vec<usize> {
    let n = pattern.dim();
    if n == 0 {
        return Vec::new();
    }
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    // Symmetric adjacency (CSR, no self-loops) of the scalar graph.
    let mut degree = vec![0usize; n];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                degree[i] += 1;
                degree[j] += 1;
            }
        }
    }
    let mut xadj = Vec::with_capacity(n + 1);
    xadj.push(0);
    for d in &degree {
        xadj.push(xadj[xadj.len() - 1] + d);
    }
    let mut fill = xadj[..n].to_vec();
    let mut adj = vec![0usize; xadj[n]];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                adj[fill[i]] = j;
                fill[i] += 1;
                adj[fill[j]] = i;
                fill[j] += 1;
            }
        }
    }
    for v in 0..n {
        adj[xadj[v]..xadj[v + 1]].sort_unstable();
    }
    // Supervariables: runs of consecutive unknowns whose closed neighbourhoods are equal.
    let closed_equal = |a: usize, b: usize| {
        let (na, nb) = (&adj[xadj[a]..xadj[a + 1]], &adj[xadj[b]..xadj[b + 1]]);
        // N[a] = N(a) ∪ {a}; with a, b adjacent, N[a] = N[b] ⇔ N(a) \ {b} = N(b) \ {a}.
        na.len() == nb.len()
            && na.binary_search(&b).is_ok()
            && na.iter().filter(|&&u| u != b).eq(nb.iter().filter(|&&u| u != a))
    };
    let mut first = vec![0usize]; // first unknown of each supernode; sentinel n pushed below
    let mut node_of = vec![0usize; n];
    for v in 1..n {
        if !closed_equal(v - 1, v) {
            first.push(v);
        }
        node_of[v] = first.len() - 1;
    }
    let cn = first.len();
    first.push(n);
    let weight: Vec<usize> = (0..cn).map(|s| first[s + 1] - first[s]).collect();
    // Quotient graph adjacency.
    let mut cxadj = vec![0usize];
    let mut cadj = Vec::new();
    for s in 0..cn {
        let start = cadj.len();
        for v in first[s]..first[s + 1] {
            cadj.extend(adj[xadj[v]..xadj[v + 1]].iter().map(|&u| node_of[u]).filter(|&t| t != s));
        }
        cadj[start..].sort_unstable();
        let mut w = start;
        for r in start..cadj.len() {
            if r == start || cadj[r] != cadj[w - 1] {
                cadj[w] = cadj[r];
                w += 1;
            }
        }
        cadj.truncate(w);
        cxadj.push(cadj.len());
    }
    let neighbours = |s: usize| &cadj[cxadj[s]..cxadj[s + 1]];

    enum Task {
        Split(Vec<usize>),
        Emit(Vec<usize>),
    }
    // `stamp[s] == part` marks the nodes of the part being processed; `level[s]` its search levels.
    let mut stamp = vec![usize::MAX; cn];
    let mut level = vec![usize::MAX; cn];
    let mut order: Vec<usize> = Vec::with_capacity(cn);
    let mut queue: Vec<usize> = Vec::new();
    let mut stack = vec![Task::Split((0..cn).collect())];
    let mut part = 0usize;
    // Breadth-first search over the marked part from `start`; the nodes in the order met (`queue`).
    let bfs = |start: usize, part: usize, stamp: &[usize], level: &mut [usize], queue: &mut Vec<usize>| {
        queue.clear();
        level[start] = 0;
        queue.push(start);
        let mut head = 0;
        while head < queue.len() {
            let s = queue[head];
            head += 1;
            for &t in neighbours(s) {
                if stamp[t] == part && level[t] == usize::MAX {
                    level[t] = level[s] + 1;
                    queue.push(t);
                }
            }
        }
    };
    while let Some(task) = stack.pop() {
        let set = match task {
            Task::Emit(set) => {
                order.extend(set);
                continue;
            }
            Task::Split(set) => set,
        };
        let total: usize = set.iter().map(|&s| weight[s]).sum();
        if total <= LEAF || set.len() < 3 {
            order.extend(set);
            continue;
        }
        part += 1;
        for &s in &set {
            stamp[s] = part;
            level[s] = usize::MAX;
        }
        bfs(set[0], part, &stamp, &mut level, &mut queue);
        if queue.len() < set.len() {
            // Disconnected: its components one after another (the first one found first).
            let mut components = vec![queue.clone()];
            for &s in &set {
                if level[s] == usize::MAX {
                    bfs(s, part, &stamp, &mut level, &mut queue);
                    components.push(queue.clone());
                }
            }
            stack.extend(components.into_iter().rev().map(Task::Split));
            continue;
        }
        // Pseudo-peripheral start: the last node met, twice.
        for _ in 0..2 {
            let far = queue[queue.len() - 1];
            for &s in &set {
                level[s] = usize::MAX;
            }
            bfs(far, part, &stamp, &mut level, &mut queue);
        }
        let depth = level[queue[queue.len() - 1]];
        if depth < 2 {
            order.extend(set);
            continue;
        }
        let mut per_level = vec![0usize; depth + 1];
        for &s in &queue {
            per_level[level[s]] += weight[s];
        }
        let mut best: Option<(usize, usize)> = None; // (level, weight)
        let mut below = per_level[0];
        let mut fallback = (1, usize::MAX); // (level, distance from the middle): the most balanced level
        for (l, &w) in per_level.iter().enumerate().take(depth).skip(1) {
            let above = total - below - w;
            if below.min(above) as f64 >= MIN_BALANCE * total as f64 && best.is_none_or(|(_, bw)| w < bw) {
                best = Some((l, w));
            }
            let off = below.abs_diff(above);
            if off < fallback.1 {
                fallback = (l, off);
            }
            below += w;
        }
        let cut = best.map_or(fallback.0, |(l, _)| l);
        let (mut a, mut b, mut sep) = (Vec::new(), Vec::new(), Vec::new());
        for &s in &queue {
            let l = level[s];
            if l < cut {
                a.push(s);
            } else if l > cut {
                b.push(s);
            } else if neighbours(s).iter().any(|&t| stamp[t] == part && level[t] == cut + 1) {
                sep.push(s);
            } else {
                a.push(s);
            }
        }
        stack.push(Task::Emit(sep));
        stack.push(Task::Split(b));
        stack.push(Task::Split(a));
    }
    debug_assert_eq!(order.len(), cn);
    order.into_iter().flat_map(|s| first[s]..first[s + 1]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pattern of a `k × k` grid's 3-vector field (3 × 3 blocks between 4-neighbours), numbered row by row.
    fn grid(k: usize) -> SparsePattern {
        let mut entries = Vec::new();
        for i in 0..k {
            for j in 0..k {
                let v = i * k + j;
                let mut near = vec![v];
                if i + 1 < k {
                    near.push(v + k);
                }
                if j + 1 < k {
                    near.push(v + 1);
                }
                for u in near {
                    for (p, q) in (0..3).flat_map(|p| (0..3).map(move |q| (p, q))) {
                        entries.push((3 * u + p, 3 * v + q));
                    }
                }
            }
        }
        SparsePattern::from_entries(3 * k * k, entries).expect("grid pattern")
    }

    fn is_permutation(fwd: &[usize]) -> bool {
        let mut seen = vec![false; fwd.len()];
        fwd.iter().all(|&f| f < seen.len() && !std::mem::replace(&mut seen[f], true))
    }

    #[test]
    fn nested_dissection_is_a_permutation_that_keeps_a_vertexs_coordinates_together() {
        for k in [1, 2, 5, 30] {
            let fwd = nested_dissection(&grid(k));
            assert!(is_permutation(&fwd), "k = {k}");
            for c in fwd.chunks(3) {
                assert!(c[0].is_multiple_of(3) && c[1] == c[0] + 1 && c[2] == c[0] + 2, "k = {k}: {c:?}");
            }
        }
        assert!(nested_dissection(&SparsePattern::default()).is_empty());
    }

    #[test]
    fn nested_dissection_orders_disconnected_and_degenerate_graphs() -> Result<(), SolverError> {
        // Two separate grids, a star (a hub joined to every other node), a path and isolated nodes: every one a
        // permutation, with no stack overflow on the long path.
        let star = SparsePattern::from_entries(2000, (1..2000).map(|i| (i, 0)))?;
        let path = SparsePattern::from_entries(200_000, (1..200_000).map(|i| (i, i - 1)))?;
        let isolated = SparsePattern::from_entries(50, [])?;
        let g = grid(10);
        let m = g.dim();
        let entries = (0..m).flat_map(|j| g.row_idx()[g.col_ptr()[j]..g.col_ptr()[j + 1]].iter().map(move |&i| (i, j)));
        let two = SparsePattern::from_entries(2 * m, entries.flat_map(|(i, j)| [(i, j), (i + m, j + m)]))?;
        for p in [&star, &path, &isolated, &two] {
            assert!(is_permutation(&nested_dissection(p)), "dimension {}", p.dim());
        }
        Ok(())
    }

    #[test]
    fn on_a_grid_nested_dissection_fills_less_than_amd_and_is_chosen() -> Result<(), SolverError> {
        let p = grid(60);
        let amd = factorize_symbolic_cholesky(
            p.as_faer(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| SolverError::InvalidOptions(format!("{e:?}")))?;
        let chosen = symbolic_cholesky(&p)?;
        assert!(chosen.len_val() < amd.len_val(), "{} against AMD's {}", chosen.len_val(), amd.len_val());
        // The same pattern gives the same ordering every time.
        assert_eq!(nested_dissection(&p), nested_dissection(&p.clone()));
        Ok(())
    }
}
