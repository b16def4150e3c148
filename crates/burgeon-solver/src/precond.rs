//! L-BFGS preconditioned by a sparse Cholesky factorization of the
//! (regularised) Hessian: the two-loop recursion's initial inverse Hessian is
//! `H0 = (H(x_j) + τ s I)⁻¹`, refactored every few iterations.

use faer::dyn_stack::MemStack;

use crate::common::{
    History, SecondOrderCounts, check_pattern, check_start, initial_stop, is_descent, progress_stop, refresh_factor,
    second_order_search, steepest_descent, two_loop,
};
use crate::newton::solve_in_place;
use crate::vector::{dot, norm2};
use crate::{
    NewtonOptions, NewtonReport, NewtonWorkspace, SecondOrderObjective, SolverError, SparsePattern, StopReason,
};

/// Configuration of [`minimize_lbfgs_preconditioned`].
#[derive(Clone, Debug, PartialEq)]
pub struct PreconditionedLbfgsOptions {
    /// Stopping rules, line search and regularisation of the factorized
    /// preconditioner, as for [`minimize_newton`](crate::minimize_newton);
    /// `reuse_factorization_every` is how often (in iterations) the
    /// preconditioner is refreshed at the current point. Default
    /// [`NewtonOptions::default`] with `reuse_factorization_every = 10`.
    pub newton: NewtonOptions,
    /// Number of `(s, y)` correction pairs, `≥ 1`. Default `8`.
    pub lbfgs_memory: usize,
    /// Start from the factorization the previous solve left in the workspace, when it was computed for an equal
    /// pattern, instead of refactoring at the first iteration. For a sequence of nearby problems (the growth
    /// sub-steps of a simulation, whose Hessian changes slowly): the factor's age then counts the iterations of
    /// every solve since it was computed, and it is refreshed when that age reaches `reuse_factorization_every`
    /// or when a step along its direction finds no decrease. Default `false`.
    pub keep_factor: bool,
    /// Start from the L-BFGS correction pairs the previous solve left in the workspace, when it kept its factor
    /// ([`keep_factor`](Self::keep_factor) with an equal pattern) and used the same
    /// [`lbfgs_memory`](Self::lbfgs_memory), instead of an empty history. The pairs `(s, y)` of nearby problems
    /// describe nearly the same curvature, which the factor, computed some iterations before, no longer does; a
    /// new solve that begins with them takes fewer iterations (Burgeon's hot-region benchmark, 2 % growth per
    /// sub-step: 10.6 → 8.4 iterations a step at 10k vertices, 18.6 → 12.9 at 40k, with 24 pairs). Every kept
    /// pair passed the curvature test when it was stored, so the two-loop recursion's operator stays positive
    /// definite; a line search that fails with them drops them as it drops any history. Default `false`.
    pub keep_history: bool,
    /// Factorize and solve in `f32`: faer's supernodal Cholesky factorizes the shifted Hessian rounded to `f32`
    /// (39–41 ms against 64–67 ms in `f64` for the preconditioner of Burgeon's 10k benchmark scene), and the
    /// solves stream that factor, half the memory of the `f64` one (4.2 million values, 34 MB in `f64`, more than
    /// the 32 MB last-level cache of the machine Burgeon is measured on); every sum of a solve is still done in
    /// `f64`. Where the rounded matrix is not positive definite in `f32` (a condition number near `2²⁴`), the
    /// `f64` factorization at the same shift is computed and rounded instead. The factor is then `L + δL` with
    /// `δL` of the order of `f32`'s precision times the matrix's condition: the iterate still converges to the
    /// minimum (the line search and the stopping tests see the exact energy and gradient), and the
    /// preconditioner is about as good (on the benchmark scene, to the same stopping rules: 495 iterations,
    /// against 510 with this off and 519 with the `f64` factor rounded for the solves, the previous default).
    /// Applies to supernodal factors (faer's simplicial ones, for small problems, stay `f64`).
    /// Default `true`.
    pub single_precision_solves: bool,
}

impl Default for PreconditionedLbfgsOptions {
    fn default() -> Self {
        Self {
            newton: NewtonOptions { reuse_factorization_every: 10, ..NewtonOptions::default() },
            lbfgs_memory: 8,
            keep_factor: false,
            keep_history: false,
            single_precision_solves: true,
        }
    }
}

impl PreconditionedLbfgsOptions {
    /// Checks every parameter ([`NewtonOptions::validate`] plus the memory).
    ///
    /// # Errors
    /// [`SolverError::InvalidOptions`] naming the first offending field.
    pub fn validate(&self, dimension: usize) -> Result<(), SolverError> {
        self.newton.validate(dimension)?;
        if self.lbfgs_memory == 0 {
            return Err(SolverError::InvalidOptions("lbfgs_memory must be at least 1".into()));
        }
        Ok(())
    }
}

/// Minimises `objective` over `x`, in place, by L-BFGS whose initial inverse
/// Hessian is the factorized, regularised Hessian `M = H(x_j) + τ s I` of the
/// last refresh point `x_j` (Nocedal & Wright Algorithm 7.4 with
/// `H0 = M⁻¹` instead of `γ I`).
///
/// Where Newton refactors every iteration, this refactors every
/// `options.newton.reuse_factorization_every` iterations and lets the
/// correction pairs track the Hessian's change in between; each iteration
/// costs one pair of triangular solves plus `O(m n)` vector work. Between
/// refreshes, and when no factorization succeeds (then `H0 = γ I` with
/// `γ = s·y / y·y` of the newest pair, plain L-BFGS), the history is kept.
/// A direction with `g·d ≥ 0` is replaced by `−g` (history reset); one whose
/// line search finds no decrease is retried after refreshing a stale factor
/// (history reset), then along `−g`; a steepest-descent step that finds no
/// decrease ends with [`StopReason::LineSearchFailed`]. The trial step is
/// `α = 1`, capped by `line_search.max_step`. With
/// [`keep_factor`](PreconditionedLbfgsOptions::keep_factor) the first
/// iterations reuse the previous solve's factor, and with
/// [`keep_history`](PreconditionedLbfgsOptions::keep_history) also its
/// correction pairs.
///
/// # Errors
/// As [`minimize_newton`](crate::minimize_newton), plus
/// [`SolverError::InvalidOptions`] for `lbfgs_memory = 0`.
pub fn minimize_lbfgs_preconditioned<O: SecondOrderObjective + ?Sized>(
    x: &mut [f64],
    objective: &mut O,
    pattern: &SparsePattern,
    options: &PreconditionedLbfgsOptions,
    workspace: &mut NewtonWorkspace,
) -> Result<NewtonReport, SolverError> {
    let n = x.len();
    options.validate(n)?;
    check_pattern(pattern, n)?;
    let memory = options.lbfgs_memory;
    // Sequential factorization: a parallel supernodal Cholesky may sum in a thread-dependent order, and Burgeon
    // promises the same bits whatever the thread count.
    let par = faer::Par::Seq;
    let kept = options.keep_factor && workspace.factor.as_ref().is_some_and(|f| f.valid && f.pattern == *pattern);
    workspace.prepare(pattern, par)?;
    if kept && let Some(f) = workspace.factor.as_mut() {
        f.valid = true;
    }
    let pairs = n.saturating_mul(memory);
    workspace.s.resize(pairs, 0.0);
    workspace.y.resize(pairs, 0.0);
    workspace.rho.resize(memory, 0.0);
    workspace.coef.resize(memory, 0.0);
    let NewtonWorkspace {
        factor,
        stack,
        hessian,
        shifted,
        g,
        d,
        trial_x,
        trial_g,
        best_x,
        best_g,
        s,
        y,
        rho,
        coef,
        factor_age: kept_age,
        history: kept_history,
        ..
    } = workspace;
    // The previous solve's pairs, where they belong to this pattern (the factor was kept) and ring size.
    let carried = kept_history.take().filter(|&(_, m)| kept && options.keep_history && m == memory);
    let (Some(factor), Some((buffer, _))) = (factor.as_mut(), stack.as_mut()) else {
        unreachable!("prepare sets the factor and the stack");
    };
    factor.set_single(options.single_precision_solves);
    let stack = MemStack::new(buffer);
    let newton = &options.newton;
    let stop = &newton.stop;
    let ls = &newton.line_search;

    let mut energy = objective.energy_gradient(x, g);
    let mut counts = SecondOrderCounts { evaluations: 1, ..SecondOrderCounts::default() };
    check_start(energy, g)?;
    let initial_energy = energy;
    let mut gnorm = norm2(g);

    let mut history = carried.map_or_else(History::new, |(h, _)| h);
    let reason = 'solve: {
        if let Some(reason) = initial_stop(stop, g, gnorm) {
            break 'solve reason;
        }
        let mut factor_age = if kept { *kept_age } else { usize::MAX };
        let mut force_steepest = false;
        loop {
            if !force_steepest && factor_age >= newton.reuse_factorization_every {
                factor_age = 0;
                *kept_age = 0;
                refresh_factor(objective, x, hessian, shifted, factor, stack, par, newton, &mut counts)?;
            }
            let mut steepest = force_steepest;
            let mut slope = f64::NAN;
            if !steepest {
                // Two-loop recursion with H0 = M⁻¹ (or γ I without a factor).
                two_loop(&history, memory, g, d, s, y, rho, coef, |d| {
                    if factor.valid {
                        solve_in_place(factor, d, stack, par);
                    } else {
                        history.scale_by_gamma()(d);
                    }
                });
                slope = dot(g, d);
                steepest = !is_descent(slope, d);
            }
            if steepest {
                slope = steepest_descent(d, g, gnorm);
                history.len = 0;
            }
            let (result, from_best) =
                second_order_search(objective, x, d, trial_x, trial_g, best_x, best_g, energy, slope, steepest, ls);
            counts.evaluations += result.evaluations;
            let Some(from_best) = from_best else {
                if steepest {
                    break 'solve StopReason::LineSearchFailed;
                }
                if factor_age > 0 && factor_age != usize::MAX {
                    // A stale factor: refresh it (and drop the history) before giving up on the preconditioner.
                    factor_age = usize::MAX;
                    history.len = 0;
                } else {
                    force_steepest = true;
                }
                continue;
            };
            if steepest {
                counts.steepest_descent_steps += 1;
            }
            force_steepest = false;
            factor_age = factor_age.saturating_add(1);
            *kept_age = factor_age;
            let (new_x, new_g): (&[f64], &[f64]) = if from_best { (best_x, best_g) } else { (trial_x, trial_g) };
            history.push(memory, s, y, rho, x, new_x, g, new_g);
            x.copy_from_slice(new_x);
            g.copy_from_slice(new_g);
            let previous_energy = energy;
            energy = result.value;
            gnorm = norm2(g);
            counts.iterations += 1;

            if let Some(reason) = progress_stop(stop, g, gnorm, energy, previous_energy, counts.iterations) {
                break 'solve reason;
            }
        }
    };
    *kept_history = Some((history, memory));

    Ok(counts.report(reason, initial_energy, energy, g, gnorm, stop))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `E = ½ xᵀ A x + ¼ Σ x_i⁴ − bᵀ x` over three unknowns per node of a `k × k` grid, `A` the 9-point Laplacian
    /// (plus `10⁻³ I`) acting on each of the three alike, on the pattern of a mesh Hessian (a full 3 × 3 block
    /// per pair of neighbours, zero off the block diagonals): strictly convex, ill-conditioned enough to need the
    /// preconditioner, and with the dense blocks that make faer choose its supernodal factorization (the one
    /// whose solves may read an `f32` copy).
    struct Grid {
        k: usize,
        b: Vec<f64>,
        pattern: SparsePattern,
    }

    impl Grid {
        fn new(k: usize) -> Self {
            let n = 3 * k * k;
            let mut grid = Self { k, b: Vec::new(), pattern: SparsePattern::default() };
            let mut entries = Vec::new();
            for v in 0..k * k {
                for u in grid.neighbours(v).chain([v]) {
                    for (p, q) in (0..3).flat_map(|p| (0..3).map(move |q| (p, q))) {
                        entries.push((3 * u + p, 3 * v + q));
                    }
                }
            }
            grid.b = (0..n).map(|i| ((i * 7919 % 13) as f64 - 6.0) / 6.0).collect();
            grid.pattern = SparsePattern::from_entries(n, entries).expect("grid pattern");
            grid
        }

        fn neighbours(&self, v: usize) -> impl Iterator<Item = usize> + use<> {
            let (k, i, j) = (self.k as i64, (v / self.k) as i64, (v % self.k) as i64);
            [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)].into_iter().filter_map(
                move |(di, dj)| {
                    let (a, b) = (i + di, j + dj);
                    (a >= 0 && b >= 0 && a < k && b < k).then_some((a * k + b) as usize)
                },
            )
        }
    }

    impl SecondOrderObjective for Grid {
        fn energy_gradient(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            let mut e = 0.0;
            for i in 0..x.len() {
                let (v, c) = (i / 3, i % 3);
                let mut ax = 1e-3 * x[i];
                for u in self.neighbours(v) {
                    ax += x[i] - x[3 * u + c];
                }
                g[i] = ax + x[i].powi(3) - self.b[i];
                e += 0.5 * x[i] * ax + 0.25 * x[i].powi(4) - self.b[i] * x[i];
            }
            e
        }

        fn hessian(&mut self, x: &[f64], values: &mut [f64]) {
            values.fill(0.0);
            for i in 0..x.len() {
                let (v, c) = (i / 3, i % 3);
                let mut diag = 1e-3 + 3.0 * x[i] * x[i];
                for u in self.neighbours(v) {
                    diag += 1.0;
                    if u > v {
                        values[self.pattern.index_of(3 * u + c, i).expect("neighbour entry")] = -1.0;
                    }
                }
                values[self.pattern.diagonal_index(i)] = diag;
            }
        }
    }

    #[test]
    fn solves_through_an_f32_factor_reach_the_f64_minimum() {
        let mut grid = Grid::new(40);
        let pattern = grid.pattern.clone();
        let mut options = PreconditionedLbfgsOptions::default();
        options.newton.stop.gradient_norm = 1e-7;
        options.newton.stop.rel_energy_change = 0.0;
        options.newton.stop.max_force = 0.0;
        let mut run = |single: bool| {
            let opts = PreconditionedLbfgsOptions { single_precision_solves: single, ..options.clone() };
            let mut ws = NewtonWorkspace::new();
            let mut x = vec![0.0; pattern.dim()];
            let r = minimize_lbfgs_preconditioned(&mut x, &mut grid, &pattern, &opts, &mut ws).expect("solve");
            let factor = ws.factor.as_ref().expect("a factor");
            assert!(factor.supernodal.is_some(), "the test problem must get a supernodal factor");
            assert_eq!(factor.l32.is_empty(), !single, "the f32 copy is kept exactly when asked for");
            assert_eq!(factor.l32_only, single, "a well-conditioned matrix is factorized in f32 when asked for");
            (r, x)
        };
        let (r64, x64) = run(false);
        let (r32, x32) = run(true);
        assert_eq!(r64.reason, StopReason::GradientNorm, "{r64:?}");
        assert_eq!(r32.reason, StopReason::GradientNorm, "{r32:?}");
        let far = x64.iter().zip(&x32).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        // Both stop at ‖g‖ ≤ 10⁻⁷, so each is within about that of the minimum (measured: 7e-9 apart).
        assert!(far < 1e-7, "the f32 solves ended {far} away from the f64 ones");
        assert!((r32.energy - r64.energy).abs() <= 1e-12 * r64.energy.abs(), "{} vs {}", r32.energy, r64.energy);
        // The preconditioner is as good: no more than a couple of extra iterations.
        assert!(r32.iterations <= r64.iterations + 2, "{} against {} iterations", r32.iterations, r64.iterations);
    }

    /// A matrix positive definite in `f64` whose rounding to `f32` is not (one unknown, coupled to nothing, has
    /// the diagonal 10⁻⁵⁰, which `f32` flushes to zero): the `f32` factorization fails, the `f64` one at the same
    /// shift decides and is rounded, and the solve through it is the `f64` solve to single precision. Switching
    /// single precision off drops a factor that exists only in `f32`.
    #[test]
    fn a_matrix_singular_in_f32_is_factorized_in_f64_and_rounded() {
        use crate::newton::{factorize, solve_in_place};
        let grid = Grid::new(40);
        let pattern = grid.pattern.clone();
        let n = pattern.dim();
        let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
        let values = |tiny: bool| -> Vec<f64> {
            let mut h = vec![0.0; pattern.nnz()];
            for j in 0..n {
                for k in col_ptr[j]..col_ptr[j + 1] {
                    let i = row_idx[k];
                    h[k] = if i == j {
                        if tiny && j == 7 { 1e-50 } else { 9.0 }
                    } else if tiny && (i == 7 || j == 7) {
                        0.0
                    } else {
                        -0.1
                    };
                }
            }
            h
        };
        let options = NewtonOptions { regularization_floor: 0.0, ..NewtonOptions::default() };
        let mut ws = NewtonWorkspace::new();
        ws.prepare(&pattern, faer::Par::Seq).expect("prepare");
        let NewtonWorkspace { factor, stack, shifted, .. } = &mut ws;
        let (Some(factor), Some((buffer, _))) = (factor.as_mut(), stack.as_mut()) else {
            panic!("prepare sets the factor and the stack");
        };
        let stack = MemStack::new(buffer);
        assert!(factor.supernodal.is_some(), "the test matrix must get a supernodal factor");
        factor.set_single(true);
        let b: Vec<f64> = (0..n).map(|i| ((i * 31 % 17) as f64 - 8.0) / 5.0).collect();
        let solve = |factor: &mut crate::newton::Factor, stack: &mut MemStack| {
            let mut v = b.clone();
            solve_in_place(factor, &mut v, stack, faer::Par::Seq);
            v
        };
        for tiny in [false, true] {
            let h = values(tiny);
            let r = factorize(factor, &h, shifted, stack, faer::Par::Seq, &options);
            assert_eq!(r.shift, Some(0.0), "tiny = {tiny}: no shift is needed");
            assert!(factor.valid && !factor.l32.is_empty());
            assert_eq!(factor.l32_only, !tiny, "tiny = {tiny}: factorized in f32 only where f32 can");
            assert_eq!(r.attempts, if tiny { 2 } else { 1 }, "tiny = {tiny}: the f32 try counts");
            let v32 = solve(factor, stack);
            factor.set_single(false);
            assert!(factor.valid == tiny, "tiny = {tiny}: a factor only in f32 is dropped when f64 is asked for");
            if tiny {
                let v64 = solve(factor, stack);
                let rel = (v64[7] / (b[7] * 1e50) - 1.0).abs();
                assert!(rel < 1e-15, "the decoupled unknown is solved in f64 ({rel})");
                let far = (0..n).filter(|&i| i != 7).fold(0.0f64, |m, i| m.max((v32[i] - v64[i]).abs()));
                assert!(far > 0.0 && far < 1e-6, "the rounded factor solves to single precision ({far})");
            }
            factor.set_single(true);
        }
    }
}
