//! The driver: direction choice (nonlinear CG or L-BFGS), initial step
//! guess, line search and stopping tests.

use crate::common::{
    History, Ray, check_start, feasible_step, initial_stop, progress_stop, steepest_descent, step_bounds, two_loop,
};
use crate::line_search::LineSearchStatus;
use crate::vector::{dot, max_block_norm_unchecked, norm2};
use crate::{Method, Options, Report, SolverError, StopReason, Workspace};

/// Minimises `f` over `x`, in place, with the method chosen in `options`.
///
/// `f(x, grad)` must return the energy `E(x)` and write `∇E(x)` into `grad`
/// (same length as `x`). It is called exactly once per evaluation — energy
/// and gradient together — and [`Report::evaluations`] counts those calls.
/// The solver knows nothing about what `x` represents.
///
/// Each iteration picks a descent direction `d` (Polak–Ribière+ CG or the
/// L-BFGS two-loop recursion, falling back to `−g` when `g·d ≥ 0`), then a
/// strong-Wolfe line search ([`strong_wolfe`](crate::strong_wolfe)) along it.
/// The first trial step moves `x` by `line_search.initial_step` in the
/// largest component; later CG trials use `α0 = α_{k−1} (g_{k−1}·d_{k−1}) /
/// (g_k·d_k)` (Nocedal & Wright eq. 3.60), later L-BFGS trials `α0 = 1`;
/// every trial is capped at `line_search.max_step / ‖d‖∞`. The gradient of
/// the accepted trial is reused, so an iteration costs exactly its
/// line-search evaluations.
///
/// If a line search cannot meet the Wolfe conditions but found a lower
/// energy, that point is accepted and the next direction restarts from
/// steepest descent. If it found no decrease along a non-steepest direction,
/// the iteration is retried once along `−g`; if that fails too the solve
/// ends with [`StopReason::LineSearchFailed`] and `x` left at the current
/// (best) point.
///
/// After the first solve of a given size, `workspace` makes this allocation
/// free.
///
/// # Errors
/// * [`SolverError::InvalidOptions`] when [`Options::validate`] rejects
///   `options` for `x.len()`;
/// * [`SolverError::NonFinite`] when the energy or gradient at the starting
///   point is NaN or infinite.
pub fn minimize<F>(x: &mut [f64], f: F, options: &Options, workspace: &mut Workspace) -> Result<Report, SolverError>
where
    F: FnMut(&[f64], &mut [f64]) -> f64,
{
    minimize_bounded(x, f, |_: &[f64], _: &[f64], _: f64, alpha_max: f64| alpha_max, options, workspace)
}

/// [`minimize`] with a feasible-step bound: before each line search along `d`
/// from `x`, `max_step(x, d, alpha_first, alpha_max)` returns the largest
/// step `α ≤ alpha_max` that keeps `x + α d` feasible, and no trial goes
/// beyond it; `alpha_first` is the line search's first trial
/// (see [`SecondOrderObjective::max_step`](crate::SecondOrderObjective::max_step)).
/// A bound `≤ 0` or NaN means "no step along `d`".
///
/// # Errors
/// As [`minimize`].
pub fn minimize_bounded<F, B>(
    x: &mut [f64],
    mut f: F,
    mut max_step: B,
    options: &Options,
    workspace: &mut Workspace,
) -> Result<Report, SolverError>
where
    F: FnMut(&[f64], &mut [f64]) -> f64,
    B: FnMut(&[f64], &[f64], f64, f64) -> f64,
{
    let n = x.len();
    options.validate(n)?;
    let method = options.method;
    let memory = match method {
        Method::Lbfgs => options.lbfgs_memory,
        Method::Ncg => 0,
    };
    workspace.prepare(n, memory);
    let Workspace { g, g_prev, d, trial_x, trial_g, best_x, best_g, s, y, rho, coef, .. } = workspace;
    let stop = &options.stop;
    let ls = &options.line_search;

    let mut energy = f(x, g);
    let mut evaluations = 1;
    check_start(energy, g)?;
    let initial_energy = energy;
    let mut gnorm = norm2(g);
    let mut iterations = 0;

    let reason = 'solve: {
        if let Some(reason) = initial_stop(stop, g, gnorm) {
            break 'solve reason;
        }
        let restart_every = match options.ncg_restart_every {
            0 => n.max(1),
            k => k,
        };
        let mut history = History::new();
        let mut since_restart = 0_usize;
        let mut force_steepest = true;
        // (α_{k−1}, g_{k−1}·d_{k−1}) for the initial-step heuristic.
        let mut prev_step: Option<(f64, f64)> = None;
        let mut gg_prev = 0.0;

        loop {
            let mut steepest = force_steepest
                || match method {
                    Method::Ncg => since_restart >= restart_every,
                    Method::Lbfgs => history.len == 0,
                };
            if !steepest {
                match method {
                    Method::Ncg => {
                        // Polak–Ribière+; gg_prev > 0 because a zero gradient
                        // would have stopped the solve.
                        let beta = ((dot(g, g) - dot(g, g_prev)) / gg_prev).max(0.0);
                        if beta.is_finite() {
                            for (di, gi) in d.iter_mut().zip(g.iter()) {
                                *di = beta * *di - gi;
                            }
                        } else {
                            steepest = true;
                        }
                    }
                    Method::Lbfgs => two_loop(&history, memory, g, d, s, y, rho, coef, history.scale_by_gamma()),
                }
            }
            let mut slope = f64::NAN;
            if !steepest {
                slope = dot(g, d);
                // Not a descent direction (or NaN): restart.
                steepest = slope.is_nan() || slope >= 0.0;
            }
            if steepest {
                slope = steepest_descent(d, g, gnorm);
                since_restart = 0;
                history.len = 0;
            }

            let (first_rule, alpha_max) = step_bounds(ls, d);
            let guess =
                if method == Method::Lbfgs && !steepest { Some(1.0) } else { prev_step.map(|(a, s0)| a * s0 / slope) };
            let first = guess.filter(|a| a.is_finite() && *a > 0.0).unwrap_or(first_rule).min(alpha_max);
            let alpha_max = feasible_step(max_step(x, d, first, alpha_max), alpha_max);
            let alpha0 = first.min(alpha_max);

            let ray = Ray {
                f: &mut f,
                x0: x,
                d,
                trial_x: &mut *trial_x,
                trial_g: &mut *trial_g,
                best_x: &mut *best_x,
                best_g: &mut *best_g,
                last_in_best: false,
            };
            let (result, from_best) = ray.search(energy, slope, alpha0, alpha_max, ls);
            evaluations += result.evaluations;

            let Some(from_best) = from_best else {
                if steepest {
                    break 'solve StopReason::LineSearchFailed;
                }
                force_steepest = true;
                continue;
            };
            force_steepest = result.status == LineSearchStatus::Decrease;
            let (new_x, new_g): (&[f64], &[f64]) = if from_best { (best_x, best_g) } else { (trial_x, trial_g) };
            match method {
                Method::Lbfgs if !force_steepest => {
                    history.push(memory, s, y, rho, x, new_x, g, new_g);
                }
                Method::Lbfgs => {}
                Method::Ncg => {
                    g_prev.copy_from_slice(g);
                    gg_prev = gnorm * gnorm;
                }
            }
            x.copy_from_slice(new_x);
            g.copy_from_slice(new_g);
            prev_step = Some((result.alpha, slope));
            let previous_energy = energy;
            energy = result.value;
            gnorm = norm2(g);
            iterations += 1;
            since_restart += 1;

            if let Some(reason) = progress_stop(stop, g, gnorm, energy, previous_energy, iterations) {
                break 'solve reason;
            }
        }
    };

    Ok(Report {
        method,
        reason,
        iterations,
        evaluations,
        initial_energy,
        energy,
        max_force: max_block_norm_unchecked(g, stop.block_size),
        gradient_norm: gnorm,
    })
}
