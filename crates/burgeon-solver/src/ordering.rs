//! Fill-reducing orderings for the sparse Cholesky factorization: faer's approximate minimum degree (AMD), and a
//! nested dissection written here for the graphs of surface meshes, the better of the two kept per pattern.
//!
//! A mesh Hessian's graph is that of a 2-manifold (a vertex's three coordinates, coupled to its one ring). For such
//! graphs nested dissection (George 1973) — order two halves first, recursively, and the small separator between
//! them last — fills less than minimum degree, and its elimination tree splits near the root into two subtrees of
//! about equal work, which the triangular solves of [`crate::trisolve`] run in parallel. Measured on icospheres'
//! one-ring patterns: 4.19 million factor values against AMD's 5.30 million at 10k vertices (−21 %), 20.0 against
//! 26.1 million at 40k (−23 %). Its breadth-first level separators suit closed surfaces; on open sheets AMD
//! usually fills less (triangulated squares of 25 × 25 to 70 × 70 vertices: 6–10 % less than this nested
//! dissection, 1 % at 100 × 100; a 40 × 150 sheet 9 %; strips far less; the share of each side a separator must
//! leave, [`MIN_BALANCE`], changed none of that by more than 3 % between 0.2 and 0.45). On graphs it suits badly
//! the AMD ordering is kept, so the choice never fills more than faer's default. [`symbolic_cholesky`] makes that
//! choice, on a large pattern first on the vertex graph.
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
/// Each ordering's symbolic factorization of the full pattern costs 15–35 ms at 10k vertices (AMD's 35 ms, the
/// nested dissection's 15 ms once ordered), and a remeshing simulation pays both at every change of topology. So
/// on a large pattern ([`QUOTIENT_MIN_NODES`] vertices or more) whose vertices all have the same number of
/// unknowns, the choice is first made on the quotient graph (a node per vertex, nine times fewer entries): the
/// unrelaxed factors of the node graph under AMD and under the nested dissection give both orderings' fill up to
/// that number ([`quotient_choice`]), and where one fills at most [`DECISIVE`] of the other's, only the winner
/// is factorized on the full pattern (the check costs 12 ms at 10k vertices). Anywhere closer, on smaller
/// patterns and on mixed ones, both full factorizations are computed and compared. On large meshes the
/// quotient's ratio follows the full one closely (measured on the examples and the engine's tests, 3k to 40k
/// vertices: within 5 %; on meshes of a few hundred vertices it can be 60 % off, hence the size), so the
/// shortcut keeps the full comparison's choice: the engine's tests, run with both, met no pattern where the two
/// chose differently.
///
/// # Errors
/// [`SolverError::InvalidOptions`] if faer's symbolic factorization fails.
pub(crate) fn symbolic_cholesky(pattern: &SparsePattern) -> Result<SymbolicCholesky<usize>, SolverError> {
    let params = CholeskySymbolicParams::default();
    let q = Quotient::new(pattern);
    let nodes = nested_dissection_nodes(&q);
    let choice = quotient_choice(&q, &nodes)?;
    let nd = match choice {
        Some(Ordering::Amd) => None,
        _ => {
            let nd = symbolic_with(pattern, &q.expand(&nodes), params)?;
            if choice == Some(Ordering::NestedDissection) {
                return Ok(nd);
            }
            Some(nd)
        }
    };
    let amd = factorize_symbolic_cholesky(pattern.as_faer(), Side::Lower, SymmetricOrdering::Amd, params)
        .map_err(symbolic_failed)?;
    Ok(match nd {
        Some(nd) if nd.len_val() < amd.len_val() => nd,
        _ => amd,
    })
}

/// The fill ratio (the smaller ordering's to the larger's, on the quotient graph) at or under which
/// [`symbolic_cholesky`] factorizes only the smaller one on the full pattern.
const DECISIVE: f64 = 0.9;

/// The fewest nodes of a quotient graph on which [`symbolic_cholesky`] decides by the quotient.
const QUOTIENT_MIN_NODES: usize = 4096;

/// The two fill-reducing orderings [`symbolic_cholesky`] chooses from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ordering {
    Amd,
    NestedDissection,
}

fn symbolic_failed(e: faer::sparse::FaerError) -> SolverError {
    SolverError::InvalidOptions(format!("symbolic Cholesky factorization failed: {e:?}"))
}

/// faer's symbolic factorization of `pattern` under the ordering `fwd` (`fwd[i]` eliminated `i`-th).
fn symbolic_with(
    pattern: &SparsePattern,
    fwd: &[usize],
    params: CholeskySymbolicParams,
) -> Result<SymbolicCholesky<usize>, SolverError> {
    let mut inv = vec![0; fwd.len()];
    for (i, &f) in fwd.iter().enumerate() {
        inv[f] = i;
    }
    let perm = PermRef::new_checked(fwd, &inv, fwd.len());
    factorize_symbolic_cholesky(pattern.as_faer(), Side::Lower, SymmetricOrdering::Custom(perm), params)
        .map_err(symbolic_failed)
}

/// The ordering that fills at most [`DECISIVE`] of the other's, the nested dissection `nodes` of `q` or AMD,
/// both measured on the node graph's unrelaxed (simplicial) factor; `None` when neither does, and without
/// measuring on a graph of fewer than [`QUOTIENT_MIN_NODES`] nodes or when the nodes' weights differ (a node's
/// fill in unknowns then depends on more than the count).
fn quotient_choice(q: &Quotient, nodes: &[usize]) -> Result<Option<Ordering>, SolverError> {
    if q.len() < QUOTIENT_MIN_NODES || (0..q.len()).any(|s| q.weight(s) != q.weight(0)) {
        return Ok(None);
    }
    let p = q.pattern()?;
    let params = CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: faer::sparse::linalg::SupernodalThreshold::FORCE_SIMPLICIAL,
        ..CholeskySymbolicParams::default()
    };
    let amd = factorize_symbolic_cholesky(p.as_faer(), Side::Lower, SymmetricOrdering::Amd, params)
        .map_err(symbolic_failed)?
        .len_val() as f64;
    let nd = symbolic_with(&p, nodes, params)?.len_val() as f64;
    Ok(if nd <= DECISIVE * amd {
        Some(Ordering::NestedDissection)
    } else if amd <= DECISIVE * nd {
        Some(Ordering::Amd)
    } else {
        None
    })
}

/// The graph of a pattern with its *supervariables* merged: runs of consecutive unknowns whose closed
/// neighbourhoods are equal (a vertex's coordinates) become one node, weighted by their number.
struct Quotient {
    /// Node `s` holds the unknowns `first[s]..first[s + 1]` (`first` ends with the dimension).
    first: Vec<usize>,
    /// Node `s`'s neighbours are `cadj[cxadj[s]..cxadj[s + 1]]`, sorted, without `s`.
    cxadj: Vec<usize>,
    cadj: Vec<usize>,
}

impl Quotient {
    /// The quotient graph of `pattern`'s symmetric adjacency. `O(nnz log n)`.
    fn new(pattern: &SparsePattern) -> Self {
        let n = pattern.dim();
        if n == 0 {
            return Self { first: vec![0], cxadj: vec![0], cadj: Vec::new() };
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
        // Quotient graph adjacency: a node's unknowns share their closed neighbourhood, so its first unknown's
        // (sorted) neighbours, mapped to their nodes (`node_of` never decreases), give its neighbours in order.
        let mut cxadj = Vec::with_capacity(cn + 1);
        cxadj.push(0);
        let mut cadj = Vec::new();
        for s in 0..cn {
            let v = first[s];
            for &u in &adj[xadj[v]..xadj[v + 1]] {
                let t = node_of[u];
                if t != s && cadj[cxadj[s]..].last() != Some(&t) {
                    cadj.push(t);
                }
            }
            cxadj.push(cadj.len());
        }
        Self { first, cxadj, cadj }
    }

    /// Number of nodes.
    fn len(&self) -> usize {
        self.first.len() - 1
    }

    /// Number of unknowns of node `s`.
    fn weight(&self, s: usize) -> usize {
        self.first[s + 1] - self.first[s]
    }

    fn neighbours(&self, s: usize) -> &[usize] {
        &self.cadj[self.cxadj[s]..self.cxadj[s + 1]]
    }

    /// The unknowns of the nodes `order`, node by node.
    fn expand(&self, order: &[usize]) -> Vec<usize> {
        order.iter().flat_map(|&s| self.first[s]..self.first[s + 1]).collect()
    }

    /// The lower-triangular pattern of the node graph.
    fn pattern(&self) -> Result<SparsePattern, SolverError> {
        let mut col_ptr = Vec::with_capacity(self.len() + 1);
        let mut row_idx = Vec::with_capacity(self.len() + self.cadj.len() / 2);
        col_ptr.push(0);
        for s in 0..self.len() {
            row_idx.push(s);
            row_idx.extend(self.neighbours(s).iter().filter(|&&t| t > s));
            col_ptr.push(row_idx.len());
        }
        SparsePattern::from_csc(self.len(), col_ptr, row_idx)
    }
}

/// The nested-dissection ordering of `pattern`'s graph ([`nested_dissection_nodes`]) over its unknowns: `fwd[i]`
/// is the original index of the `i`-th unknown eliminated.
#[cfg(test)]
pub(crate) fn nested_dissection(pattern: &SparsePattern) -> Vec<usize> {
    let q = Quotient::new(pattern);
    q.expand(&nested_dissection_nodes(&q))
}

/// A nested-dissection ordering of the quotient graph `q` of a pattern: the order in which its nodes are
/// eliminated.
///
/// Unknowns with the same closed neighbourhood that are numbered consecutively (a vertex's coordinates) were
/// merged into its nodes ([`Quotient`]), so they stay together. Each part is split at a level of a breadth-first
/// search from a pseudo-peripheral node (the far end of two searches): the level with the fewest unknowns among
/// those leaving at least [`MIN_BALANCE`] on each side, thinned to its nodes that touch the next level. The
/// parts are ordered first, the separator after them; disconnected parts are ordered one after another; a part of
/// at most [`LEAF`] unknowns, or of fewer than three levels, is not split. `O(nnz log n)`, with an explicit stack.
fn nested_dissection_nodes(q: &Quotient) -> Vec<usize> {
    let cn = q.len();
    if cn == 0 {
        return Vec::new();
    }
    let weight: Vec<usize> = (0..cn).map(|s| q.weight(s)).collect();
    let neighbours = |s: usize| q.neighbours(s);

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
    order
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

    /// The pattern of an `a × b` triangulated grid's 3-vector field (each quad cut along one diagonal, so an inner
    /// vertex has six neighbours, as on a mesh), with `torus` closed in both directions (a closed surface), and
    /// with `two_ring` the pattern of its two rings (bending's).
    fn mesh_grid(a: usize, b: usize, two_ring: bool, torus: bool) -> SparsePattern {
        let id = |i: usize, j: usize| (i % a) * b + j % b;
        let mut ring: Vec<Vec<usize>> = vec![Vec::new(); a * b];
        for i in 0..a {
            for j in 0..b {
                for (di, dj) in [(0, 1), (1, 0), (1, 1)] {
                    if (torus || (i + di < a && j + dj < b)) && id(i, j) != id(i + di, j + dj) {
                        ring[id(i, j)].push(id(i + di, j + dj));
                        ring[id(i + di, j + dj)].push(id(i, j));
                    }
                }
            }
        }
        let mut entries = Vec::new();
        for v in 0..a * b {
            let mut near: Vec<usize> = ring[v].clone();
            if two_ring {
                near.extend(ring[v].iter().flat_map(|&u| ring[u].iter().copied()));
            }
            for u in near.into_iter().chain([v]) {
                for (p, q) in (0..3).flat_map(|p| (0..3).map(move |q| (p, q))) {
                    entries.push((3 * u + p, 3 * v + q));
                }
            }
        }
        SparsePattern::from_entries(3 * a * b, entries).expect("mesh grid pattern")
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

    /// The choice made on the quotient graph is the one the full comparison makes: on mesh-like patterns from a
    /// few vertices to a few thousand, one- and two-ring, square and long, closed and open, `symbolic_cholesky`
    /// gives the ordering that factorizing under both AMD and the nested dissection and keeping the smaller gives,
    /// and the quotient does decide on the large ones (AMD on the open grids, the nested dissection on the tori).
    #[test]
    fn the_quotient_graphs_choice_is_the_full_comparisons() -> Result<(), SolverError> {
        let params = CholeskySymbolicParams::default();
        let mut decided = Vec::new();
        let sizes =
            [(2, 2), (3, 4), (6, 6), (10, 10), (4, 60), (2, 200), (25, 25), (40, 40), (70, 70), (40, 150), (10, 500)];
        for ((a, b), torus) in sizes.into_iter().flat_map(|s| [(s, false), (s, true)]) {
            for two_ring in [false, true] {
                let p = mesh_grid(a, b, two_ring, torus);
                let amd = factorize_symbolic_cholesky(p.as_faer(), Side::Lower, SymmetricOrdering::Amd, params)
                    .map_err(symbolic_failed)?;
                let q = Quotient::new(&p);
                let nodes = nested_dissection_nodes(&q);
                let nd = symbolic_with(&p, &q.expand(&nodes), params)?;
                let full = if nd.len_val() < amd.len_val() { nd } else { amd };
                let chosen = symbolic_cholesky(&p)?;
                let what = format!("{a} × {b}, torus {torus}, two ring {two_ring}");
                assert_eq!(chosen.len_val(), full.len_val(), "{what}");
                let perm = |s: &SymbolicCholesky<usize>| s.perm().map(|p| p.arrays().0.to_vec());
                assert_eq!(perm(&chosen), perm(&full), "{what}");
                if let Some(o) = quotient_choice(&q, &nodes)? {
                    decided.push((torus, o));
                }
            }
        }
        assert!(decided.contains(&(false, Ordering::Amd)), "{decided:?}");
        assert!(decided.contains(&(true, Ordering::NestedDissection)), "{decided:?}");
        // Mixed weights (a node of two unknowns among nodes of one) always take the full comparison.
        let m = 2 * QUOTIENT_MIN_NODES;
        let mut entries: Vec<(usize, usize)> = (1..m).map(|i| (i, i - 1)).collect();
        entries.push((m + 1, m));
        let p = SparsePattern::from_entries(m + 2, entries)?;
        let q = Quotient::new(&p);
        assert_eq!(quotient_choice(&q, &nested_dissection_nodes(&q))?, None);
        Ok(())
    }

    /// The quotient graph of mesh-like patterns (and of a pattern with unknowns of one, two and three per node)
    /// is the set-wise one: every node's neighbours are the nodes of its unknowns' neighbours, sorted, without
    /// itself, and its unknowns are a maximal run with equal closed neighbourhoods.
    #[test]
    fn the_quotient_graph_merges_the_runs_of_equal_neighbourhoods() -> Result<(), SolverError> {
        use std::collections::BTreeSet;
        let mut mixed: Vec<(usize, usize)> = vec![(1, 0), (2, 0), (2, 1), (3, 2), (4, 3), (5, 3), (5, 4), (6, 5)];
        mixed.extend([(7, 6), (8, 7)]);
        let patterns =
            [mesh_grid(7, 9, false, false), mesh_grid(6, 6, true, true), SparsePattern::from_entries(9, mixed)?];
        for p in &patterns {
            let n = p.dim();
            let mut near: Vec<BTreeSet<usize>> = (0..n).map(|i| BTreeSet::from([i])).collect();
            for j in 0..n {
                for &i in &p.row_idx()[p.col_ptr()[j]..p.col_ptr()[j + 1]] {
                    near[i].insert(j);
                    near[j].insert(i);
                }
            }
            let q = Quotient::new(p);
            assert_eq!(q.first[q.len()], n);
            for s in 0..q.len() {
                let unknowns = q.first[s]..q.first[s + 1];
                assert!(unknowns.clone().all(|v| near[v] == near[q.first[s]]), "node {s}: unequal neighbourhoods");
                if s > 0 {
                    assert_ne!(near[q.first[s] - 1], near[q.first[s]], "node {s} should extend node {}", s - 1);
                }
                let node_of = |u: usize| q.first.partition_point(|&f| f <= u) - 1;
                let expected: BTreeSet<usize> =
                    unknowns.flat_map(|v| near[v].iter().map(|&u| node_of(u))).filter(|&t| t != s).collect();
                assert_eq!(q.neighbours(s), expected.into_iter().collect::<Vec<_>>().as_slice(), "node {s}");
            }
        }
        Ok(())
    }
}
