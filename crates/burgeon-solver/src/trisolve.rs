//! `L Lᵀ x = b` through faer's supernodal Cholesky factor, with loops written for the small supernodes of mesh
//! Hessians.
//!
//! faer's own solve walks the supernodes with a dense triangular solve and a dense product per supernode. A mesh
//! Hessian's supernodes are narrow (a vertex's three coordinates share one pattern, and relaxation merges a few
//! vertices), so that per-supernode dispatch dominated: a profile of the gallery's mushroom (b1) put 37 % of its
//! samples in these solves, at about 2.7 GB/s through a factor that fits in the last-level cache. This module reads
//! faer's symbolic structure once per factorization ([`SupernodalSolve::new`]) and then solves with two plain
//! sweeps over the values, in the same fixed order every time, so the result does not depend on the thread count.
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
}

impl Value for f64 {
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

impl Value for f32 {
    #[inline(always)]
    fn f64(self) -> f64 {
        f64::from(self)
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

/// The supernodal structure of one symbolic factorization, copied out of faer, plus the scratch of a solve.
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
}

impl SupernodalSolve {
    /// The structure of `symbolic`, or `None` when faer chose its simplicial factorization (small or very sparse
    /// problems, where faer's own solve has no per-supernode overhead) or the dimension does not fit `u32`.
    pub(crate) fn new(symbolic: &SymbolicCholesky<usize>) -> Option<Self> {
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
        Some(Self { nodes, pattern, fwd, len_val: sn.len_val(), x: vec![0.0; n], tmp: vec![0.0; widest] })
    }

    /// `v ← A⁻¹ v` for `A = Pᵀ L Lᵀ P`, `l` being the numeric values of `L` in faer's supernodal layout.
    ///
    /// # Panics
    /// If `v` or `l` do not have the sizes of the structure (a caller's bug, not an input error).
    pub(crate) fn solve_in_place<T: Value>(&mut self, l: &[T], v: &mut [f64]) {
        assert!(v.len() == self.x.len() && l.len() == self.len_val, "solve sizes do not match the factor");
        let x = &mut self.x;
        for (xi, &f) in x.iter_mut().zip(&self.fwd) {
            *xi = v[f];
        }
        // Compiled for the widest vector unit found at run time (AVX2 and wider on x86-64). Rust never fuses a
        // multiply and an add, and the loops fix every sum's order, so each version gives the same bits.
        pulp::Arch::new().dispatch(Sweeps { nodes: &self.nodes, pattern: &self.pattern, l, x, tmp: &mut self.tmp });
        for (xi, &f) in x.iter().zip(&self.fwd) {
            v[f] = *xi;
        }
    }
}

/// Both sweeps, as one operation for [`pulp`]'s dispatch (which compiles `with_simd` and everything it inlines
/// once per instruction set).
struct Sweeps<'a, T> {
    nodes: &'a [Node],
    pattern: &'a [u32],
    l: &'a [T],
    x: &'a mut [f64],
    tmp: &'a mut [f64],
}

impl<T: Value> pulp::WithSimd for Sweeps<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        forward(self.nodes, self.pattern, self.l, self.x, self.tmp);
        backward(self.nodes, self.pattern, self.l, self.x, self.tmp);
    }
}

/// `x ← L⁻¹ x`, supernode by supernode in order: the diagonal block by columns, then the rows below as one
/// product `t = B x_s` of the off-diagonal block `B` with the supernode's solved unknowns, four columns at a time
/// (one pass over `t` per four columns, contiguous, so it vectorises), and `t` scattered once.
#[inline(always)]
fn forward<T: Value>(nodes: &[Node], pattern: &[u32], l: &[T], x: &mut [f64], tmp: &mut [f64]) {
    for node in nodes {
        let (w, rows) = (node.width, &pattern[node.rows.clone()]);
        let m = rows.len();
        let ld = w + m;
        let block = &l[node.values..node.values + ld * w];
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
            let (c0, c1, c2, c3) = (c(0), c(1), c(2), c(3));
            let (x0, x1, x2, x3) = (xs[j], xs[j + 1], xs[j + 2], xs[j + 3]);
            for i in 0..m {
                tmp[i] += (c0[i].f64() * x0 + c1[i].f64() * x1) + (c2[i].f64() * x2 + c3[i].f64() * x3);
            }
            j += 4;
        }
        for (j, &xj) in xs.iter().enumerate().skip(j) {
            for (t, c) in tmp.iter_mut().zip(&block[j * ld + w..(j + 1) * ld]) {
                *t += c.f64() * xj;
            }
        }
        for (&r, t) in rows.iter().zip(tmp.iter()) {
            x[r as usize] -= t;
        }
    }
}

/// `x ← L⁻ᵀ x`, supernode by supernode in reverse: the rows below gathered into `tmp` once, their products
/// `Bᵀ t` with the off-diagonal block four columns at a time (one pass over `t` per four dot products), then the
/// diagonal block's back substitution.
#[inline(always)]
fn backward<T: Value>(nodes: &[Node], pattern: &[u32], l: &[T], x: &mut [f64], tmp: &mut [f64]) {
    for node in nodes.iter().rev() {
        let (w, rows) = (node.width, &pattern[node.rows.clone()]);
        let m = rows.len();
        let ld = w + m;
        let block = &l[node.values..node.values + ld * w];
        let tmp = &mut tmp[..m];
        for (t, &r) in tmp.iter_mut().zip(rows) {
            *t = x[r as usize];
        }
        let xs = &mut x[node.start..node.start + w];
        let mut j = 0;
        while j + 4 <= w {
            let c = |k: usize| &block[(j + k) * ld + w..(j + k + 1) * ld];
            let d = dot4x4([c(0), c(1), c(2), c(3)], tmp);
            for k in 0..4 {
                xs[j + k] -= d[k];
            }
            j += 4;
        }
        for j in j..w {
            xs[j] -= dot4(&block[j * ld + w..(j + 1) * ld], tmp);
        }
        for (j, col) in block.chunks_exact(ld).enumerate().rev() {
            xs[j] = (xs[j] - dot4(&col[j + 1..w], &xs[j + 1..])) / col[j].f64();
        }
    }
}

/// Four dot products `c_k · b` at once (one load of `b` for four columns), each summed as [`dot4`] sums.
#[inline(always)]
fn dot4x4<T: Value>(c: [&[T]; 4], b: &[f64]) -> [f64; 4] {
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

/// `a · b` with four partial sums in a fixed order (the same bits on every run), so the loop vectorises.
#[inline(always)]
fn dot4<T: Value>(a: &[T], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (a4.remainder(), b4.remainder());
    for (a, b) in a4.zip(b4) {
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
        fn baseline<T: Value>(s: &mut SupernodalSolve, l: &[T], b: &[f64]) -> Vec<u64> {
            // The same permutation and sweeps as `solve_in_place`, run through pulp's portable (no SIMD
            // extension) version instead of the dispatched one.
            let mut x: Vec<f64> = s.fwd.iter().map(|&f| b[f]).collect();
            Sweeps { nodes: &s.nodes, pattern: &s.pattern, l, x: &mut x, tmp: &mut s.tmp }
                .with_simd(pulp::Scalar::new());
            let mut v = vec![0.0; b.len()];
            for (xi, &f) in x.iter().zip(&s.fwd) {
                v[f] = *xi;
            }
            v.iter().map(|v| v.to_bits()).collect()
        }
        let (mut x64, mut x32) = (b.clone(), b.clone());
        ours.solve_in_place(&l, &mut x64);
        ours.solve_in_place(&l32, &mut x32);
        assert_eq!(x64.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), baseline(&mut ours, &l, &b));
        assert_eq!(x32.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), baseline(&mut ours, &l32, &b));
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
        assert_eq!(dot4(&a, &b), 110.0);
        assert_eq!(dot4::<f64>(&[], &[]), 0.0);
    }
}
