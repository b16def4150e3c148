//! `L Lᵀ x = b` through faer's supernodal Cholesky factor, with loops written for the small supernodes of mesh
//! Hessians.
//!
//! faer's own solve walks the supernodes with a dense triangular solve and a dense product per supernode. A mesh
//! Hessian's supernodes are narrow (a vertex's three coordinates share one pattern, and relaxation merges a few
//! vertices), so that per-supernode dispatch dominated: a profile of the gallery's mushroom (b1) put 37 % of its
//! samples in these solves, at about 2.7 GB/s through a factor that fits in the last-level cache. This module reads
//! faer's symbolic structure once per factorization ([`SupernodalSolve::new`]) and then solves with two plain
//! sweeps over the values, in the same fixed order every time, so the result does not depend on the thread count.
//! A large factor's elimination tree is split into a top and two independent halves, swept on two threads (a
//! solve at 10k vertices: 2.8 ms instead of 5.2 ms); the split is fixed by the structure, not by the pool. The
//! inner products run on explicit AVX2 vectors where the processor has them ([`Kernels`]): LLVM vectorised the
//! plain loops across the four columns instead of along them, with shuffles and half-width registers (the 10k
//! benchmark's factor, best of 200 solves: 1.25–1.30 ms against 1.64–2.13 ms).
//!
//! Layout (faer's): supernode `s` holds columns `start..start + w` of `L`; its values are a column-major
//! `(w + m) × w` block, the dense lower triangle of the diagonal block on top and the `m` rows of its off-diagonal
//! pattern `p_0 … p_{m−1}` below. The rows and columns are those of the fill-reducing permutation `P`:
//! `A = Pᵀ L Lᵀ P`, with `(P b)_i = b[fwd[i]]`.

use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};

/// A stored value of `L`: `f64`, or `f32` for a preconditioner's factor (half the memory traffic of a solve).
pub(crate) trait Value: Copy {
    /// The value widened to `f64` (every sum is done in `f64`).
    fn f64(self) -> f64;

    /// Four values widened to `f64`, in one AVX register.
    #[cfg(target_arch = "x86_64")]
    fn f64x4(v: &[Self; 4], simd: pulp::x86::V3) -> pulp::f64x4;
}

impl Value for f64 {
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn f64x4(v: &[Self; 4], _simd: pulp::x86::V3) -> pulp::f64x4 {
        pulp::cast(*v)
    }
}

impl Value for f32 {
    #[inline(always)]
    fn f64(self) -> f64 {
        f64::from(self)
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn f64x4(v: &[Self; 4], simd: pulp::x86::V3) -> pulp::f64x4 {
        simd.convert_f32x4_to_f64x4(pulp::cast(*v))
    }
}

/// One supernode: its first column, width `w`, off-diagonal rows `pattern[rows]` and the offset of its values.
#[derive(Clone, Debug)]
struct Node {
    start: usize,
    width: usize,
    rows: std::ops::Range<usize>,
    values: usize,
}

impl Node {
    /// The supernode's width `w`, its rows below the diagonal block (`m` of them), and its values: `w` columns of
    /// `w + m` values each, a column's `w` in the diagonal block first, then its `m` below.
    #[inline(always)]
    fn block<'a, T>(&self, pattern: &'a [u32], l: &'a [T]) -> (usize, &'a [u32], &'a [T]) {
        let rows = &pattern[self.rows.clone()];
        let w = self.width;
        (w, rows, &l[self.values..self.values + (w + rows.len()) * w])
    }
}

/// Marks a row of no top supernode in [`SupernodalSolve::top_idx`].
const NOT_TOP: u32 = u32::MAX;

/// How many subtrees of the elimination tree the sweeps run side by side ([`SupernodalSolve::new`]). Fixed, not
/// the thread count, so that the sums (and the bits) are the same whatever the thread count.
const GROUPS: usize = 2;

/// Below this many factor values (2²¹, 8 MB in `f32`) the sweeps are not split: waking rayon's sleeping threads
/// for every solve then costs more than the second core saves. Measured on the hot-region benchmark
/// (`converged_growth_step/plbfgs`): at 2.5k vertices (0.87 million values) a split solve made the step 40 → 54 ms,
/// since the energy below `PARALLEL_MIN_FACES` runs on one thread and leaves the pool asleep; at 10k (4.2 million)
/// it took a solve from 5.2 to 2.8 ms.
const SPLIT_MIN_VALUES: usize = 1 << 21;

/// A set of subtrees of the elimination tree swept by one task, with its own copy of the unknowns (the task
/// writes only its own columns, and the top's rows through `acc`) and its scratch.
#[derive(Clone, Debug)]
struct Group {
    /// Its supernodes, in the factor's order (every child before its parent).
    nodes: Vec<u32>,
    x: Vec<f64>,
    tmp: Vec<f64>,
    /// The updates its supernodes make to the top's rows in the forward sweep, summed (indexed as `top_idx`).
    acc: Vec<f64>,
}

/// The supernodal structure of one symbolic factorization, copied out of faer, plus the scratch of a solve.
///
/// The elimination tree is split once, here, into a *top* (the supernodes nearest the root: the last separators
/// of a nested dissection) and [`GROUPS`] sets of the subtrees below it, of about equal numbers of values: no
/// supernode of one group has a row in another group, so the groups' sweeps run in parallel. The forward sweep
/// runs the groups (each summing its updates of the top's rows on its own), then adds those sums in group order
/// and runs the top; the backward sweep runs the top, then the groups. The split depends only on the structure.
#[derive(Clone, Debug)]
pub(crate) struct SupernodalSolve {
    nodes: Vec<Node>,
    /// Off-diagonal row indices of every supernode, concatenated (`u32`: half the index traffic of `usize`).
    pattern: Vec<u32>,
    /// `fwd[i]`: the original index of permuted row `i` (the identity when faer used no permutation).
    fwd: Vec<usize>,
    /// Length of the values array the structure describes (`symbolic.len_val()`).
    len_val: usize,
    /// The permuted right-hand side.
    x: Vec<f64>,
    /// A supernode's off-diagonal rows, gathered (back substitution) or accumulated (forward substitution).
    tmp: Vec<f64>,
    /// The top's supernodes, in order.
    top: Vec<u32>,
    /// For each row of a top supernode, its index in the groups' `acc`; [`NOT_TOP`] for the others.
    top_idx: Vec<u32>,
    /// The rows of the top, in `acc` order.
    top_rows: Vec<u32>,
    groups: Vec<Group>,
}

impl SupernodalSolve {
    /// The structure of `symbolic`, or `None` when faer chose its simplicial factorization (small or very sparse
    /// problems, where faer's own solve has no per-supernode overhead) or the dimension does not fit `u32`.
    pub(crate) fn new(symbolic: &SymbolicCholesky<usize>) -> Option<Self> {
        Self::with_split_above(symbolic, SPLIT_MIN_VALUES)
    }

    /// [`Self::new`], splitting the tree when the factor has at least `split_min` values.
    fn with_split_above(symbolic: &SymbolicCholesky<usize>, split_min: usize) -> Option<Self> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return None;
        };
        let n = sn.nrows();
        u32::try_from(n).ok()?;
        let begin = sn.supernode_begin();
        let end = sn.supernode_end();
        let vals = sn.col_ptr_for_val();
        let mut nodes = Vec::with_capacity(sn.n_supernodes());
        let mut pattern = Vec::new();
        let mut widest = 0;
        for s in 0..sn.n_supernodes() {
            let rows = sn.supernode(s).pattern();
            let first = pattern.len();
            pattern.extend(rows.iter().map(|&r| r as u32));
            widest = widest.max(rows.len());
            nodes.push(Node { start: begin[s], width: end[s] - begin[s], rows: first..pattern.len(), values: vals[s] });
        }
        let fwd = symbolic.perm().map_or_else(|| (0..n).collect(), |p| p.arrays().0.to_vec());
        let (top, in_group) = split_tree(&nodes, &pattern, n, sn.len_val() >= split_min);
        let mut top_idx = vec![NOT_TOP; n];
        let mut top_rows = Vec::new();
        for &t in &top {
            let node = &nodes[t as usize];
            for c in node.start..node.start + node.width {
                top_idx[c] = top_rows.len() as u32;
                top_rows.push(c as u32);
            }
        }
        let groups = (0..in_group.iter().filter(|&&g| g != NOT_TOP).map(|&g| g as usize + 1).max().unwrap_or(0))
            .map(|g| Group {
                nodes: (0..nodes.len() as u32).filter(|&s| in_group[s as usize] == g as u32).collect(),
                x: vec![0.0; n],
                tmp: vec![0.0; widest],
                acc: vec![0.0; top_rows.len()],
            })
            .collect();
        Some(Self {
            nodes,
            pattern,
            fwd,
            len_val: sn.len_val(),
            x: vec![0.0; n],
            tmp: vec![0.0; widest],
            top,
            top_idx,
            top_rows,
            groups,
        })
    }

    /// `v ← A⁻¹ v` for `A = Pᵀ L Lᵀ P`, `l` being the numeric values of `L` in faer's supernodal layout.
    ///
    /// # Panics
    /// If `v` or `l` do not have the sizes of the structure (a caller's bug, not an input error).
    pub(crate) fn solve_in_place<T: Value + Sync>(&mut self, l: &[T], v: &mut [f64]) {
        // On x86-64 with AVX2 (checked at run time) the inner loops run on explicit four-lane vectors, elsewhere
        // as plain loops compiled for the widest vector unit found. Rust never fuses a multiply and an add, and
        // the loops fix every sum's order, so each version gives the same bits.
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = pulp::x86::V3::try_new() {
            return self.solve_with(l, v, |sweep| pulp::Simd::vectorize(simd, SweepV3 { simd, sweep }));
        }
        self.solve_with(l, v, |op| pulp::Arch::new().dispatch(op));
    }

    /// [`Self::solve_in_place`] with every sweep run by `run` (pulp's dispatch, or a fixed instruction set in
    /// the tests).
    fn solve_with<T: Value + Sync>(&mut self, l: &[T], v: &mut [f64], run: impl Fn(Sweep<'_, T>) + Sync) {
        assert!(v.len() == self.x.len() && l.len() == self.len_val, "solve sizes do not match the factor");
        let Self { nodes, pattern, fwd, x, tmp, top, top_idx, top_rows, groups, .. } = self;
        let (nodes, pattern, top_idx) = (&nodes[..], &pattern[..], &top_idx[..]);
        for (xi, &f) in x.iter_mut().zip(fwd.iter()) {
            *xi = v[f];
        }
        // Forward: the groups, each on its copy of its own rows, then their sums into the top's rows, then the top.
        {
            let x = &*x;
            let sweep = |g: &mut Group| {
                for node in own(nodes, &g.nodes) {
                    g.x[node.start..node.start + node.width].copy_from_slice(&x[node.start..node.start + node.width]);
                }
                g.acc.fill(0.0);
                let Group { nodes: list, x, tmp, acc } = g;
                run(Sweep { nodes, order: list, pattern, l, x, tmp, backward: false, top: Some((top_idx, acc)) });
            };
            for_each_group(groups, sweep);
        }
        for g in groups.iter() {
            for node in own(nodes, &g.nodes) {
                x[node.start..node.start + node.width].copy_from_slice(&g.x[node.start..node.start + node.width]);
            }
        }
        for (k, &r) in top_rows.iter().enumerate() {
            let mut sum = 0.0;
            for g in groups.iter() {
                sum += g.acc[k];
            }
            x[r as usize] -= sum;
        }
        run(Sweep { nodes, order: top, pattern, l, x, tmp, backward: false, top: None });
        // Backward: the top, then the groups, each reading the top's rows and writing its own.
        run(Sweep { nodes, order: top, pattern, l, x, tmp, backward: true, top: None });
        {
            let x = &*x;
            let sweep = |g: &mut Group| {
                for node in own(nodes, &g.nodes) {
                    g.x[node.start..node.start + node.width].copy_from_slice(&x[node.start..node.start + node.width]);
                }
                for &r in top_rows.iter() {
                    g.x[r as usize] = x[r as usize];
                }
                let Group { nodes: list, x, tmp, .. } = g;
                run(Sweep { nodes, order: list, pattern, l, x, tmp, backward: true, top: None });
            };
            for_each_group(groups, sweep);
        }
        for g in groups.iter() {
            for node in own(nodes, &g.nodes) {
                x[node.start..node.start + node.width].copy_from_slice(&g.x[node.start..node.start + node.width]);
            }
        }
        for (xi, &f) in x.iter().zip(fwd.iter()) {
            v[f] = *xi;
        }
    }
}

/// The supernodes `list` of `nodes`.
fn own<'a>(nodes: &'a [Node], list: &'a [u32]) -> impl Iterator<Item = &'a Node> {
    list.iter().map(|&s| &nodes[s as usize])
}

/// Runs `f` on every group, in parallel (each group's work is the same whatever the thread count).
fn for_each_group(groups: &mut [Group], f: impl Fn(&mut Group) + Sync + Send) {
    use rayon::iter::{IntoParallelRefMutIterator, ParallelIterator};
    groups.par_iter_mut().for_each(f);
}

/// The split of the elimination tree behind [`SupernodalSolve`]: the top's supernodes, and the group of every
/// supernode ([`NOT_TOP`] for the top's). Starting from the roots, the subtree with the most values is moved into
/// the top (its root, and its children become subtrees) until the subtrees can be dealt into [`GROUPS`] groups
/// (largest first, to the group with the fewest values) none more than 5 % above an equal share, or a leaf
/// would have to be moved, or 64 supernodes have been. Without `split`, every supernode is in one group.
fn split_tree(nodes: &[Node], pattern: &[u32], n: usize, split: bool) -> (Vec<u32>, Vec<u32>) {
    let count = nodes.len();
    if !split {
        return (Vec::new(), vec![0; count]);
    }
    let mut node_of_col = vec![0u32; n];
    for (s, node) in nodes.iter().enumerate() {
        node_of_col[node.start..node.start + node.width].fill(s as u32);
    }
    // The parent of a supernode holds its first off-diagonal row; children come before their parents.
    let parent: Vec<u32> = nodes
        .iter()
        .map(|node| {
            pattern.get(node.rows.start).filter(|_| !node.rows.is_empty()).map_or(NOT_TOP, |&r| node_of_col[r as usize])
        })
        .collect();
    let mut work: Vec<usize> = nodes.iter().map(|node| node.width * (node.width + node.rows.len())).collect();
    let mut children: Vec<Vec<u32>> = vec![Vec::new(); count];
    for s in 0..count {
        let p = parent[s];
        if p != NOT_TOP {
            work[p as usize] += work[s];
            children[p as usize].push(s as u32);
        }
    }
    let mut frontier: Vec<u32> = (0..count as u32).filter(|&s| parent[s as usize] == NOT_TOP).collect();
    let mut top = Vec::new();
    let deal = |frontier: &[u32]| {
        let mut sorted = frontier.to_vec();
        sorted.sort_by_key(|&s| (std::cmp::Reverse(work[s as usize]), s));
        let mut load = [0usize; GROUPS];
        let mut bin = Vec::with_capacity(sorted.len());
        for s in sorted {
            let g = (0..GROUPS).min_by_key(|&g| (load[g], g)).unwrap_or(0);
            load[g] += work[s as usize];
            bin.push((s, g as u32));
        }
        let total: usize = load.iter().sum();
        let worst = load.iter().copied().max().unwrap_or(0);
        (bin, worst as f64 <= 1.05 * total as f64 / GROUPS as f64)
    };
    for _ in 0..64 {
        if deal(&frontier).1 {
            break;
        }
        let Some((i, &heaviest)) =
            frontier.iter().enumerate().max_by_key(|&(i, &s)| (work[s as usize], std::cmp::Reverse(i)))
        else {
            break;
        };
        if children[heaviest as usize].is_empty() {
            break;
        }
        frontier.remove(i);
        top.push(heaviest);
        frontier.extend(&children[heaviest as usize]);
    }
    let mut group = vec![NOT_TOP; count];
    for (s, g) in deal(&frontier).0 {
        group[s as usize] = g;
    }
    // Every supernode below a frontier subtree's root joins its group (parents come after children, so walk
    // from the roots down: in reverse order).
    for s in (0..count).rev() {
        let p = parent[s];
        if group[s] == NOT_TOP && p != NOT_TOP && !top.contains(&(s as u32)) {
            group[s] = group[p as usize];
        }
    }
    top.sort_unstable();
    (top, group)
}

/// One sweep over the supernodes `order` (forward in order, backward in reverse), as one operation for
/// [`pulp`]'s dispatch (which compiles `with_simd` and everything it inlines once per instruction set). With
/// `top`, the forward sweep adds its updates of the rows marked in `top.0` into `top.1` instead of subtracting
/// them from `x`.
struct Sweep<'a, T> {
    nodes: &'a [Node],
    order: &'a [u32],
    pattern: &'a [u32],
    l: &'a [T],
    x: &'a mut [f64],
    tmp: &'a mut [f64],
    backward: bool,
    top: Option<(&'a [u32], &'a mut [f64])>,
}

impl<T: Value> pulp::WithSimd for Sweep<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.run(Plain);
    }
}

impl<T: Value> Sweep<'_, T> {
    /// The sweep, its inner products computed by `k`.
    #[inline(always)]
    fn run(self, k: impl Kernels) {
        let Self { nodes, order, pattern, l, x, tmp, backward, top } = self;
        if backward {
            backward_sweep(k, order.iter().rev().map(|&s| &nodes[s as usize]), pattern, l, x, tmp);
        } else {
            forward_sweep(k, order.iter().map(|&s| &nodes[s as usize]), pattern, l, x, tmp, top);
        }
    }
}

/// A [`Sweep`] whose inner products run on explicit AVX2 vectors ([`Kernels`] for [`pulp::x86::V3`]), under the
/// target features that `Simd::vectorize` enables for `V3`. Left to itself, LLVM vectorises the four columns of
/// [`Plain::dot4x4`] *across* the columns, with lane shuffles and 128-bit halves, at a third of the speed.
#[cfg(target_arch = "x86_64")]
struct SweepV3<'a, T> {
    simd: pulp::x86::V3,
    sweep: Sweep<'a, T>,
}

#[cfg(target_arch = "x86_64")]
impl<T: Value> pulp::WithSimd for SweepV3<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.sweep.run(self.simd);
    }
}

/// `x ← L⁻¹ x` over `nodes`, supernode by supernode: the diagonal block by columns, then the rows below as one
/// product `t = B x_s` of the off-diagonal block `B` with the supernode's solved unknowns, four columns at a time
/// (one pass over `t` per four columns, contiguous, so it vectorises), and `t` scattered once (into `top.1` for
/// the rows `top.0` marks).
#[inline(always)]
fn forward_sweep<'n, T: Value>(
    k: impl Kernels,
    nodes: impl Iterator<Item = &'n Node>,
    pattern: &[u32],
    l: &[T],
    x: &mut [f64],
    tmp: &mut [f64],
    mut top: Option<(&[u32], &mut [f64])>,
) {
    for node in nodes {
        let (w, rows, block) = node.block(pattern, l);
        let (m, ld) = (rows.len(), w + rows.len());
        let tmp = &mut tmp[..m];
        let xs = &mut x[node.start..node.start + w];
        for (j, col) in block.chunks_exact(ld).enumerate() {
            let xj = xs[j] / col[j].f64();
            xs[j] = xj;
            for (xi, c) in xs[j + 1..].iter_mut().zip(&col[j + 1..w]) {
                *xi -= c.f64() * xj;
            }
        }
        tmp.fill(0.0);
        let mut j = 0;
        while j + 4 <= w {
            let c = |k: usize| &block[(j + k) * ld + w..(j + k + 1) * ld];
            k.update4(tmp, [c(0), c(1), c(2), c(3)], [xs[j], xs[j + 1], xs[j + 2], xs[j + 3]]);
            j += 4;
        }
        for (j, &xj) in xs.iter().enumerate().skip(j) {
            for (t, c) in tmp.iter_mut().zip(&block[j * ld + w..(j + 1) * ld]) {
                *t += c.f64() * xj;
            }
        }
        match &mut top {
            None => {
                for (&r, t) in rows.iter().zip(tmp.iter()) {
                    x[r as usize] -= t;
                }
            }
            Some((idx, acc)) => {
                for (&r, t) in rows.iter().zip(tmp.iter()) {
                    match idx[r as usize] {
                        NOT_TOP => x[r as usize] -= t,
                        k => acc[k as usize] += t,
                    }
                }
            }
        }
    }
}

/// `x ← L⁻ᵀ x` over `nodes` (given in reverse order), supernode by supernode: the rows below gathered into `tmp`
/// once, their products `Bᵀ t` with the off-diagonal block four columns at a time (one pass over `t` per four
/// dot products), then the diagonal block's back substitution.
#[inline(always)]
fn backward_sweep<'n, T: Value>(
    k: impl Kernels,
    nodes: impl Iterator<Item = &'n Node>,
    pattern: &[u32],
    l: &[T],
    x: &mut [f64],
    tmp: &mut [f64],
) {
    for node in nodes {
        let (w, rows, block) = node.block(pattern, l);
        let (m, ld) = (rows.len(), w + rows.len());
        let tmp = &mut tmp[..m];
        for (t, &r) in tmp.iter_mut().zip(rows) {
            *t = x[r as usize];
        }
        let xs = &mut x[node.start..node.start + w];
        let mut j = 0;
        while j + 4 <= w {
            let c = |k: usize| &block[(j + k) * ld + w..(j + k + 1) * ld];
            let d = k.dot4x4([c(0), c(1), c(2), c(3)], tmp);
            for k in 0..4 {
                xs[j + k] -= d[k];
            }
            j += 4;
        }
        for j in j..w {
            xs[j] -= k.dot4(&block[j * ld + w..(j + 1) * ld], tmp);
        }
        for (j, col) in block.chunks_exact(ld).enumerate().rev() {
            xs[j] = (xs[j] - k.dot4(&col[j + 1..w], &xs[j + 1..])) / col[j].f64();
        }
    }
}

/// The inner loops of the sweeps. Every implementation computes each sum from the same products in the same
/// order (Rust never fuses a multiply and an add), so all give the same bits: [`Plain`] in scalar code that the
/// compiler may vectorise, [`pulp::x86::V3`] on explicit four-lane `f64` vectors.
trait Kernels: Copy {
    /// Four dot products `c_k · b` at once (one load of `b` for four columns), each summed in four partial sums
    /// `s_l = Σ_i c_k[4i + l] b[4i + l]`, then `(s_0 + s_2) + (s_1 + s_3) + tail`, as [`Kernels::dot4`].
    fn dot4x4<T: Value>(self, c: [&[T]; 4], b: &[f64]) -> [f64; 4];

    /// `a · b` (of equal lengths) with four partial sums in a fixed order, as [`Kernels::dot4x4`] sums.
    fn dot4<T: Value>(self, a: &[T], b: &[f64]) -> f64;

    /// `t_i += (c_0[i] x_0 + c_1[i] x_1) + (c_2[i] x_2 + c_3[i] x_3)` for every `i` of `t` (each `c_k` at least
    /// as long as `t`).
    fn update4<T: Value>(self, t: &mut [f64], c: [&[T]; 4], x: [f64; 4]);
}

/// [`Kernels`] in plain scalar code (any target, and the reference of the bit-equality test).
#[derive(Clone, Copy)]
struct Plain;

impl Kernels for Plain {
    #[inline(always)]
    fn dot4x4<T: Value>(self, c: [&[T]; 4], b: &[f64]) -> [f64; 4] {
        let m = b.len();
        let mut s = [[0.0; 4]; 4];
        let body = m - m % 4;
        let mut i = 0;
        while i < body {
            for k in 0..4 {
                for l in 0..4 {
                    s[k][l] += c[k][i + l].f64() * b[i + l];
                }
            }
            i += 4;
        }
        let mut out = [0.0; 4];
        for k in 0..4 {
            let mut tail = 0.0;
            for i in body..m {
                tail += c[k][i].f64() * b[i];
            }
            out[k] = (s[k][0] + s[k][2]) + (s[k][1] + s[k][3]) + tail;
        }
        out
    }

    #[inline(always)]
    fn dot4<T: Value>(self, a: &[T], b: &[f64]) -> f64 {
        let mut s = [0.0; 4];
        let (a4, ar) = a.as_chunks::<4>();
        let (b4, br) = b.as_chunks::<4>();
        for (a, b) in a4.iter().zip(b4) {
            for k in 0..4 {
                s[k] += a[k].f64() * b[k];
            }
        }
        let mut tail = 0.0;
        for (a, b) in ar.iter().zip(br) {
            tail += a.f64() * b;
        }
        (s[0] + s[2]) + (s[1] + s[3]) + tail
    }

    #[inline(always)]
    fn update4<T: Value>(self, t: &mut [f64], c: [&[T]; 4], [x0, x1, x2, x3]: [f64; 4]) {
        for ((((t, a), b), c), d) in t.iter_mut().zip(c[0]).zip(c[1]).zip(c[2]).zip(c[3]) {
            *t += (a.f64() * x0 + b.f64() * x1) + (c.f64() * x2 + d.f64() * x3);
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl Kernels for pulp::x86::V3 {
    #[inline(always)]
    fn dot4x4<T: Value>(self, c: [&[T]; 4], b: &[f64]) -> [f64; 4] {
        use pulp::Simd;
        let m = b.len();
        let (b4, br) = b.as_chunks::<4>();
        let body = m - br.len();
        let [c0, c1, c2, c3] = c.map(|c| c[..body].as_chunks::<4>().0);
        let zero = self.splat_f64s(0.0);
        let mut s = [zero; 4];
        for ((((b, a0), a1), a2), a3) in b4.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
            let b: pulp::f64x4 = pulp::cast(*b);
            s[0] = self.add_f64s(s[0], self.mul_f64s(T::f64x4(a0, self), b));
            s[1] = self.add_f64s(s[1], self.mul_f64s(T::f64x4(a1, self), b));
            s[2] = self.add_f64s(s[2], self.mul_f64s(T::f64x4(a2, self), b));
            s[3] = self.add_f64s(s[3], self.mul_f64s(T::f64x4(a3, self), b));
        }
        let mut out = [0.0; 4];
        for k in 0..4 {
            let mut tail = 0.0;
            for (a, b) in c[k][body..m].iter().zip(br) {
                tail += a.f64() * b;
            }
            let p: [f64; 4] = pulp::cast(s[k]);
            out[k] = (p[0] + p[2]) + (p[1] + p[3]) + tail;
        }
        out
    }

    #[inline(always)]
    fn dot4<T: Value>(self, a: &[T], b: &[f64]) -> f64 {
        use pulp::Simd;
        let (a4, ar) = a.as_chunks::<4>();
        let (b4, br) = b.as_chunks::<4>();
        let mut s = self.splat_f64s(0.0);
        for (a, b) in a4.iter().zip(b4) {
            s = self.add_f64s(s, self.mul_f64s(T::f64x4(a, self), pulp::cast(*b)));
        }
        let mut tail = 0.0;
        for (a, b) in ar.iter().zip(br) {
            tail += a.f64() * b;
        }
        let p: [f64; 4] = pulp::cast(s);
        (p[0] + p[2]) + (p[1] + p[3]) + tail
    }

    #[inline(always)]
    fn update4<T: Value>(self, t: &mut [f64], c: [&[T]; 4], x: [f64; 4]) {
        use pulp::Simd;
        let m = t.len();
        let (t4, tr) = t.as_chunks_mut::<4>();
        let body = 4 * t4.len();
        let [c0, c1, c2, c3] = c.map(|c| c[..body].as_chunks::<4>().0);
        let [x0, x1, x2, x3] = x.map(|v| self.splat_f64s(v));
        for ((((t, a), b), c), d) in t4.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            let ab = self.add_f64s(self.mul_f64s(T::f64x4(a, self), x0), self.mul_f64s(T::f64x4(b, self), x1));
            let cd = self.add_f64s(self.mul_f64s(T::f64x4(c, self), x2), self.mul_f64s(T::f64x4(d, self), x3));
            *t = pulp::cast(self.add_f64s(pulp::cast(*t), self.add_f64s(ab, cd)));
        }
        let rest = c.map(|c| &c[body..m]);
        Plain.update4(tr, rest, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor::LltRegularization;
    use faer::sparse::linalg::SupernodalThreshold;
    use faer::sparse::linalg::cholesky::{
        CholeskySymbolicParams, LltRef, SymmetricOrdering, factorize_symbolic_cholesky,
    };
    use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
    use faer::{Conj, MatMut, Par, Side};

    /// Lower triangle (CSC) of an SPD matrix on a `k × k` grid with 3 unknowns per node and a 9-point stencil:
    /// the block structure of a mesh Hessian, diagonally dominant.
    fn grid_matrix(k: usize) -> (usize, Vec<usize>, Vec<usize>, Vec<f64>) {
        let n = 3 * k * k;
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        let node = |a: usize, b: usize| a * k + b;
        for a in 0..k {
            for b in 0..k {
                let u = node(a, b);
                for (da, db) in [(0, 0), (0, 1), (1, -1), (1, 0), (1, 1)] {
                    let (a2, b2) = (a as i64 + da, b as i64 + db);
                    if a2 < 0 || b2 < 0 || a2 >= k as i64 || b2 >= k as i64 {
                        continue;
                    }
                    let v = node(a2 as usize, b2 as usize);
                    for p in 0..3 {
                        for q in 0..3 {
                            let (i, j) = (3 * v + q, 3 * u + p);
                            if i < j {
                                continue;
                            }
                            let value = if i == j {
                                30.0 + (i % 7) as f64
                            } else {
                                -0.5 - 0.1 * ((i * 31 + j * 17) % 5) as f64
                            };
                            cols[j].push((i, value));
                        }
                    }
                }
            }
        }
        let mut col_ptr = vec![0];
        let (mut row_idx, mut values) = (Vec::new(), Vec::new());
        for mut c in cols {
            c.sort_by_key(|e| e.0);
            for (i, v) in c {
                row_idx.push(i);
                values.push(v);
            }
            col_ptr.push(row_idx.len());
        }
        (n, col_ptr, row_idx, values)
    }

    /// [`grid_matrix`]`(k)` factorized by faer as a supernodal `L Lᵀ`: the dimension, the symbolic structure and
    /// the values of `L`.
    fn factored_grid(k: usize) -> (usize, SymbolicCholesky<usize>, Vec<f64>) {
        let (n, col_ptr, row_idx, values) = grid_matrix(k);
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params).unwrap();
        let mut l = vec![0.0; symbolic.len_val()];
        let mut buffer = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        symbolic
            .factorize_numeric_llt::<f64>(
                &mut l,
                SparseColMatRef::new(pattern, &values),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .unwrap();
        (n, symbolic, l)
    }

    #[test]
    fn supernodal_solve_matches_faer_and_solves_the_system() {
        for (k, threshold) in [(6, SupernodalThreshold::FORCE_SUPERNODAL), (24, SupernodalThreshold::FORCE_SUPERNODAL)]
        {
            let (n, col_ptr, row_idx, values) = grid_matrix(k);
            let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
            let params = CholeskySymbolicParams { supernodal_flop_ratio_threshold: threshold, ..Default::default() };
            let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params).unwrap();
            let mut l = vec![0.0; symbolic.len_val()];
            let req = symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
                .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
            let mut buffer = MemBuffer::new(req);
            let stack = MemStack::new(&mut buffer);
            let matrix = SparseColMatRef::new(pattern, &values);
            symbolic
                .factorize_numeric_llt::<f64>(
                    &mut l,
                    matrix,
                    Side::Lower,
                    LltRegularization::default(),
                    Par::Seq,
                    stack,
                    Default::default(),
                )
                .unwrap();
            let mut ours = SupernodalSolve::new(&symbolic).expect("a supernodal factorization");
            assert!(ours.nodes.iter().any(|node| node.width > 1), "no wide supernode to exercise");
            let b: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) / 3.0).collect();
            let mut x = b.clone();
            ours.solve_in_place(&l, &mut x);
            let mut theirs = b.clone();
            LltRef::new(&symbolic, &l).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut theirs, n, 1),
                Par::Seq,
                stack,
            );
            let scale = theirs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, t) in x.iter().zip(&theirs) {
                assert!((a - t).abs() <= 1e-12 * scale, "{a} vs faer's {t}");
            }
            // A x = b, with A applied from its lower triangle.
            let mut ax = vec![0.0; n];
            for j in 0..n {
                for p in col_ptr[j]..col_ptr[j + 1] {
                    let i = row_idx[p];
                    ax[i] += values[p] * x[j];
                    if i != j {
                        ax[j] += values[p] * x[i];
                    }
                }
            }
            for (r, bi) in ax.iter().zip(&b) {
                assert!((r - bi).abs() < 1e-12 * 40.0 * scale, "residual {r} vs {bi}");
            }
            // Solving again from the same input gives the same bits (no state carried between solves).
            let mut again = b.clone();
            ours.solve_in_place(&l, &mut again);
            assert_eq!(x, again);
        }
    }

    #[test]
    fn a_factor_rounded_to_f32_solves_to_single_precision() {
        let (n, symbolic, l) = factored_grid(24);
        let l32: Vec<f32> = l.iter().map(|&v| v as f32).collect();
        let mut ours = SupernodalSolve::new(&symbolic).expect("a supernodal factorization");
        let b: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) / 3.0).collect();
        let (mut x64, mut x32) = (b.clone(), b.clone());
        ours.solve_in_place(&l, &mut x64);
        ours.solve_in_place(&l32, &mut x32);
        let scale = x64.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = x64.iter().zip(&x32).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        // The rounded factor is `L + δL` with |δL| ≤ 2⁻²⁴ |L|: on this well-conditioned matrix the solution moves
        // by a few units of f32's precision, not more, and it does move (the f32 values were read).
        assert!(diff <= 1e-6 * scale, "f32 solve off by {diff} (scale {scale})");
        assert!(diff > 0.0, "the f32 solve gave the f64 bits: were the rounded values read?");
    }

    #[test]
    fn every_instruction_sets_sweeps_give_the_same_bits() {
        use pulp::WithSimd;
        let (n, symbolic, l) = factored_grid(24);
        let l32: Vec<f32> = l.iter().map(|&v| v as f32).collect();
        let mut ours = SupernodalSolve::new(&symbolic).expect("a supernodal factorization");
        let b: Vec<f64> = (0..n).map(|i| ((i * 53 % 17) as f64 - 8.0) / 7.0).collect();
        fn baseline<T: Value + Sync>(s: &mut SupernodalSolve, l: &[T], b: &[f64]) -> Vec<u64> {
            // The same sweeps as `solve_in_place`, run through pulp's portable (no SIMD extension) version
            // instead of the dispatched one.
            let mut v = b.to_vec();
            s.solve_with(l, &mut v, |op| op.with_simd(pulp::Scalar::new()));
            v.iter().map(|v| v.to_bits()).collect()
        }
        let (mut x64, mut x32) = (b.clone(), b.clone());
        ours.solve_in_place(&l, &mut x64);
        ours.solve_in_place(&l32, &mut x32);
        assert_eq!(x64.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), baseline(&mut ours, &l, &b));
        assert_eq!(x32.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), baseline(&mut ours, &l32, &b));
    }

    #[test]
    fn the_split_sweeps_solve_like_faer_and_give_the_same_bits_on_any_thread_count() {
        let (n, symbolic, l) = factored_grid(40);
        let small = SupernodalSolve::new(&symbolic).expect("a supernodal factorization");
        assert!(symbolic.len_val() < SPLIT_MIN_VALUES, "the test factor is not a small one");
        assert!(small.top.is_empty() && small.groups.len() == 1, "a small factor is split");
        let mut ours = SupernodalSolve::with_split_above(&symbolic, 0).expect("a supernodal factorization");
        assert_eq!(ours.groups.len(), GROUPS);
        assert!(!ours.top.is_empty());
        // Every supernode is in the top or in exactly one group, and a group's supernodes have rows only in their
        // own group or in the top: the groups' sweeps touch disjoint unknowns.
        let mut owner = vec![usize::MAX; ours.nodes.len()];
        for &t in &ours.top {
            owner[t as usize] = GROUPS;
        }
        for (g, group) in ours.groups.iter().enumerate() {
            for &s in &group.nodes {
                assert_eq!(owner[s as usize], usize::MAX, "supernode {s} in two parts");
                owner[s as usize] = g;
            }
        }
        assert!(owner.iter().all(|&o| o != usize::MAX), "a supernode in no part");
        let mut col_owner = vec![0; n];
        for (s, node) in ours.nodes.iter().enumerate() {
            col_owner[node.start..node.start + node.width].fill(owner[s]);
        }
        for (s, node) in ours.nodes.iter().enumerate() {
            for &r in &ours.pattern[node.rows.clone()] {
                let o = col_owner[r as usize];
                assert!(o == owner[s] || o == GROUPS, "supernode {s} (part {}) has a row in part {o}", owner[s]);
            }
        }
        // Both groups carry a fair share of the values.
        let values = |list: &[u32]| {
            list.iter()
                .map(|&s| {
                    ours.nodes[s as usize].width * (ours.nodes[s as usize].width + ours.nodes[s as usize].rows.len())
                })
                .sum::<usize>()
        };
        let loads: Vec<usize> = ours.groups.iter().map(|g| values(&g.nodes)).collect();
        assert!(loads.iter().all(|&w| w * 4 >= symbolic.len_val() / GROUPS), "unbalanced groups {loads:?}");

        let b: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) / 3.0).collect();
        let solve = |threads: usize, ours: &mut SupernodalSolve| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
            let mut x = b.clone();
            pool.install(|| ours.solve_in_place(&l, &mut x));
            x
        };
        let one = solve(1, &mut ours);
        let two = solve(2, &mut ours);
        assert_eq!(
            one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            two.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        let mut theirs = b.clone();
        let mut buffer = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        LltRef::new(&symbolic, &l).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut theirs, n, 1),
            Par::Seq,
            MemStack::new(&mut buffer),
        );
        let scale = theirs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, t) in one.iter().zip(&theirs) {
            assert!((a - t).abs() <= 1e-12 * scale, "{a} vs faer's {t}");
        }
    }

    #[test]
    fn simplicial_factorizations_are_left_to_faer() {
        let (n, col_ptr, row_idx, _) = grid_matrix(3);
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params).unwrap();
        assert!(SupernodalSolve::new(&symbolic).is_none());
    }

    #[test]
    fn dot4_sums_every_entry() {
        let a: Vec<f64> = (0..11).map(f64::from).collect();
        let b = vec![2.0; 11];
        assert_eq!(Plain.dot4(&a, &b), 110.0);
        assert_eq!(Plain.dot4::<f64>(&[], &[]), 0.0);
    }

    /// The explicit AVX2 kernels against the plain ones, on every length around the four-lane body and its tail,
    /// in `f64` and `f32`, with values whose sums round (so a changed order would show): the same bits.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_kernels_give_the_plain_kernels_bits() {
        let Some(simd) = pulp::x86::V3::try_new() else {
            return;
        };
        fn check<T: Value>(simd: pulp::x86::V3, value: impl Fn(usize) -> T) {
            for m in 0..23 {
                let c: Vec<Vec<T>> = (0..4).map(|k| (0..m).map(|i| value(31 * k + i)).collect()).collect();
                let b: Vec<f64> = (0..m).map(|i| 1.0 / (i as f64 + 0.7)).collect();
                let cs = [&c[0][..], &c[1][..], &c[2][..], &c[3][..]];
                let x = [0.3, -1.7, 2.9, 1e-3];
                let (plain, avx) = (Plain.dot4x4(cs, &b), simd.vectorize(|| simd.dot4x4(cs, &b)));
                assert_eq!(plain.map(f64::to_bits), avx.map(f64::to_bits), "dot4x4, m = {m}");
                let (plain, avx) = (Plain.dot4(cs[1], &b), simd.vectorize(|| simd.dot4(cs[1], &b)));
                assert_eq!(plain.to_bits(), avx.to_bits(), "dot4, m = {m}");
                let (mut tp, mut ta) = (b.clone(), b.clone());
                Plain.update4(&mut tp, cs, x);
                simd.vectorize(|| simd.update4(&mut ta, cs, x));
                let bits = |t: &[f64]| t.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&tp), bits(&ta), "update4, m = {m}");
                assert!(m == 0 || tp != b, "update4 changed nothing");
            }
        }
        check(simd, |i| ((i * 7919 % 101) as f64 - 50.0) / 3.0);
        check(simd, |i| (((i * 7919 % 101) as f64 - 50.0) / 3.0) as f32);
    }
}
