//! L-BFGS preconditioned by a sparse Cholesky factorization of the
//! (regularised) Hessian: the two-loop recursion's initial inverse Hessian is
//! `H0 = (H(x_j) + τ s I)⁻¹`, refactored every few iterations.

use faer::dyn_stack::MemStack;

use crate::line_search::{LineSearchStatus, strong_wolfe};
use crate::newton::{Ray, factorize, solve_in_place, tolerance_met};
use crate::vector::{all_finite, axpy, dot, max_block_norm_unchecked, norm_inf, norm2};
use crate::{
    NewtonOptions, NewtonReport, NewtonWorkspace, SecondOrderObjective, SolverError, SparsePattern, StopReason,
};

/// L-BFGS pairs are skipped unless `s·y > CURVATURE_EPS ‖s‖ ‖y‖` (as in
/// [`minimize`](crate::minimize)), keeping the inverse approximation PD.
const CURVATURE_EPS: f64 = 1e-10;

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
}

impl Default for PreconditionedLbfgsOptions {
    fn default() -> Self {
        Self { newton: NewtonOptions { reuse_factorization_every: 10, ..NewtonOptions::default() }, lbfgs_memory: 8 }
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
/// A direction with `g·d ≥ 0`, or whose line search finds no decrease, is
/// replaced by `−g` (history reset); a steepest-descent step that finds no
/// decrease ends with [`StopReason::LineSearchFailed`]. The trial step is
/// `α = 1`, capped by `line_search.max_step`.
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
    if pattern.dim() != n {
        return Err(SolverError::InvalidOptions(format!(
            "sparsity pattern dimension {} does not match x.len() = {n}",
            pattern.dim()
        )));
    }
    let memory = options.lbfgs_memory;
    // Sequential factorization: a parallel supernodal Cholesky may sum in a thread-dependent order, and Burgeon
    // promises the same bits whatever the thread count.
    let par = faer::Par::Seq;
    workspace.prepare(pattern, par)?;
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
    let mut evaluations = 1;
    if !energy.is_finite() {
        return Err(SolverError::NonFinite { evaluation: 1, what: "energy" });
    }
    if !all_finite(g) {
        return Err(SolverError::NonFinite { evaluation: 1, what: "gradient" });
    }
    let initial_energy = energy;
    let mut gnorm = norm2(g);
    let mut iterations = 0;
    let mut hessian_evaluations = 0;
    let mut factorizations = 0;
    let mut steepest_descent_steps = 0;
    let mut max_regularization = 0.0_f64;

    let reason = 'solve: {
        if gnorm == 0.0 || tolerance_met(stop, g, gnorm).is_some() {
            break 'solve StopReason::AlreadyConverged;
        }
        if stop.max_iterations == 0 {
            break 'solve StopReason::IterationCap;
        }
        let mut history = History { head: 0, len: 0, gamma: 1.0 };
        let mut factor_age = usize::MAX;
        let mut force_steepest = false;
        loop {
            if !force_steepest && factor_age >= newton.reuse_factorization_every {
                objective.hessian(x, hessian);
                hessian_evaluations += 1;
                factor_age = 0;
                if all_finite(hessian) {
                    let result = factorize(factor, hessian, shifted, stack, par, newton);
                    factorizations += result.attempts;
                    if let Some(tau) = result.shift {
                        max_regularization = max_regularization.max(tau);
                    }
                } else if hessian_evaluations == 1 {
                    return Err(SolverError::NonFinite { evaluation: 1, what: "hessian" });
                } else {
                    factor.valid = false;
                }
            }
            let mut steepest = force_steepest;
            let mut slope = f64::NAN;
            if !steepest {
                // Two-loop recursion with H0 = M⁻¹ (or γ I without a factor).
                let slot = |k: usize| (history.head + k) % memory;
                d.copy_from_slice(g);
                for k in (0..history.len).rev() {
                    let i = slot(k);
                    coef[i] = rho[i] * dot(&s[i * n..(i + 1) * n], d);
                    axpy(-coef[i], &y[i * n..(i + 1) * n], d);
                }
                if factor.valid {
                    solve_in_place(factor, d, stack, par);
                } else {
                    d.iter_mut().for_each(|v| *v *= history.gamma);
                }
                for k in 0..history.len {
                    let i = slot(k);
                    let beta = rho[i] * dot(&y[i * n..(i + 1) * n], d);
                    axpy(coef[i] - beta, &s[i * n..(i + 1) * n], d);
                }
                d.iter_mut().for_each(|v| *v = -*v);
                slope = dot(g, d);
                steepest = !(slope < 0.0 && slope.is_finite() && all_finite(d));
            }
            if steepest {
                for (di, gi) in d.iter_mut().zip(g.iter()) {
                    *di = -gi;
                }
                slope = -gnorm * gnorm;
                history.len = 0;
            }
            let d_inf = norm_inf(d);
            let alpha_max = ls.max_step / d_inf;
            let alpha0 = if steepest { ls.initial_step / d_inf } else { 1.0 }.min(alpha_max);
            let mut ray = Ray {
                objective: &mut *objective,
                x0: x,
                d,
                trial_x: &mut *trial_x,
                trial_g: &mut *trial_g,
                best_x: &mut *best_x,
                best_g: &mut *best_g,
                last_in_best: false,
            };
            let result = strong_wolfe(&mut ray, energy, slope, alpha0, alpha_max, ls);
            let last_in_best = ray.last_in_best;
            evaluations += result.evaluations;
            let from_best = match result.status {
                LineSearchStatus::NoDecrease => {
                    if steepest {
                        break 'solve StopReason::LineSearchFailed;
                    }
                    force_steepest = true;
                    continue;
                }
                LineSearchStatus::StrongWolfe => last_in_best,
                LineSearchStatus::Decrease => true,
            };
            if steepest {
                steepest_descent_steps += 1;
            }
            force_steepest = false;
            factor_age = factor_age.saturating_add(1);
            let (new_x, new_g): (&[f64], &[f64]) = if from_best { (best_x, best_g) } else { (trial_x, trial_g) };
            history.push(memory, s, y, rho, x, new_x, g, new_g);
            x.copy_from_slice(new_x);
            g.copy_from_slice(new_g);
            let previous_energy = energy;
            energy = result.value;
            gnorm = norm2(g);
            iterations += 1;

            if let Some(reason) = tolerance_met(stop, g, gnorm) {
                break 'solve reason;
            }
            if gnorm == 0.0 {
                break 'solve StopReason::GradientNorm;
            }
            let scale = energy.abs().max(stop.energy_scale);
            if (energy - previous_energy).abs() <= stop.rel_energy_change * scale {
                break 'solve StopReason::EnergyChange;
            }
            if iterations >= stop.max_iterations {
                break 'solve StopReason::IterationCap;
            }
        }
    };

    Ok(NewtonReport {
        reason,
        iterations,
        evaluations,
        hessian_evaluations,
        factorizations,
        steepest_descent_steps,
        max_regularization,
        initial_energy,
        energy,
        max_force: max_block_norm_unchecked(g, stop.block_size),
        gradient_norm: gnorm,
    })
}

/// Ring buffer of correction pairs in the workspace (as in `minimize`).
struct History {
    /// Slot of the oldest pair.
    head: usize,
    len: usize,
    /// `s·y / y·y` of the newest pair: `H0 = γ I` when no factor is valid.
    gamma: f64,
}

impl History {
    /// Stores `s = new_x − x`, `y = new_g − g` if `s·y > ε ‖s‖ ‖y‖`,
    /// overwriting the oldest pair when full.
    fn push(
        &mut self,
        memory: usize,
        s: &mut [f64],
        y: &mut [f64],
        rho: &mut [f64],
        x: &[f64],
        new_x: &[f64],
        g: &[f64],
        new_g: &[f64],
    ) {
        let n = x.len();
        let (mut sy, mut ss, mut yy) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let si = new_x[i] - x[i];
            let yi = new_g[i] - g[i];
            sy += si * yi;
            ss += si * si;
            yy += yi * yi;
        }
        if sy.is_nan() || sy <= CURVATURE_EPS * (ss * yy).sqrt() {
            return;
        }
        let slot = if self.len < memory {
            self.len += 1;
            (self.head + self.len - 1) % memory
        } else {
            let oldest = self.head;
            self.head = (self.head + 1) % memory;
            oldest
        };
        for i in 0..n {
            s[slot * n + i] = new_x[i] - x[i];
            y[slot * n + i] = new_g[i] - g[i];
        }
        rho[slot] = 1.0 / sy;
        self.gamma = sy / yy;
    }
}
