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
}

impl Default for PreconditionedLbfgsOptions {
    fn default() -> Self {
        Self {
            newton: NewtonOptions { reuse_factorization_every: 10, ..NewtonOptions::default() },
            lbfgs_memory: 8,
            keep_factor: false,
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
/// iterations reuse the previous solve's factor.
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
        ..
    } = workspace;
    let (Some(factor), Some((buffer, _))) = (factor.as_mut(), stack.as_mut()) else {
        unreachable!("prepare sets the factor and the stack");
    };
    let stack = MemStack::new(buffer);
    let newton = &options.newton;
    let stop = &newton.stop;
    let ls = &newton.line_search;

    let mut energy = objective.energy_gradient(x, g);
    let mut counts = SecondOrderCounts { evaluations: 1, ..SecondOrderCounts::default() };
    check_start(energy, g)?;
    let initial_energy = energy;
    let mut gnorm = norm2(g);

    let reason = 'solve: {
        if let Some(reason) = initial_stop(stop, g, gnorm) {
            break 'solve reason;
        }
        let mut history = History::new();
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

    Ok(counts.report(reason, initial_energy, energy, g, gnorm, stop))
}
