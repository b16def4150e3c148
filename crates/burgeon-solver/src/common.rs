//! Pieces shared by the three drivers — [`minimize`](fn@crate::minimize),
//! [`minimize_newton`](crate::minimize_newton) and
//! [`minimize_lbfgs_preconditioned`](crate::minimize_lbfgs_preconditioned):
//! the start and stopping tests of [`StopCriteria`], the steepest-descent
//! fallback, the line-search ray over the workspace buffers, the L-BFGS
//! correction history and, for the two second-order drivers, the Hessian
//! refresh and the [`NewtonReport`].

use faer::Par;
use faer::dyn_stack::MemStack;

use crate::line_search::{LineFunction, LineSearchResult, LineSearchStatus, strong_wolfe};
use crate::newton::{Factor, factorize};
use crate::vector::{all_finite, axpy, dot, max_block_norm_unchecked, norm_inf};
use crate::{
    LineSearchOptions, NewtonOptions, NewtonReport, SecondOrderObjective, SolverError, SparsePattern, StopCriteria,
    StopReason,
};

/// L-BFGS pairs are skipped unless `s·y > CURVATURE_EPS ‖s‖ ‖y‖`, which keeps
/// the implicit inverse-Hessian approximation positive definite.
const CURVATURE_EPS: f64 = 1e-10;

/// Rejects a non-finite energy or gradient at the starting point (the first
/// evaluation).
pub(crate) fn check_start(energy: f64, g: &[f64]) -> Result<(), SolverError> {
    if !energy.is_finite() {
        return Err(SolverError::NonFinite { evaluation: 1, what: "energy" });
    }
    if !all_finite(g) {
        return Err(SolverError::NonFinite { evaluation: 1, what: "gradient" });
    }
    Ok(())
}

/// Rejects a sparsity pattern whose dimension is not `n = x.len()`.
pub(crate) fn check_pattern(pattern: &SparsePattern, n: usize) -> Result<(), SolverError> {
    if pattern.dim() != n {
        return Err(SolverError::InvalidOptions(format!(
            "sparsity pattern dimension {} does not match x.len() = {n}",
            pattern.dim()
        )));
    }
    Ok(())
}

/// The force / gradient-norm tests (the enabled ones), in that order.
pub(crate) fn tolerance_met(stop: &StopCriteria, g: &[f64], gnorm: f64) -> Option<StopReason> {
    if stop.max_force > 0.0 && max_block_norm_unchecked(g, stop.block_size) <= stop.max_force {
        return Some(StopReason::MaxForce);
    }
    if stop.gradient_norm > 0.0 && gnorm <= stop.gradient_norm {
        return Some(StopReason::GradientNorm);
    }
    None
}

/// The tests before the first iteration: a zero gradient or a met tolerance
/// ([`StopReason::AlreadyConverged`]), then a zero iteration cap.
pub(crate) fn initial_stop(stop: &StopCriteria, g: &[f64], gnorm: f64) -> Option<StopReason> {
    if gnorm == 0.0 || tolerance_met(stop, g, gnorm).is_some() {
        return Some(StopReason::AlreadyConverged);
    }
    if stop.max_iterations == 0 {
        return Some(StopReason::IterationCap);
    }
    None
}

/// The tests after an accepted iteration, in order: tolerances, an exactly
/// zero gradient, the relative energy change since `previous_energy`, the
/// iteration cap.
pub(crate) fn progress_stop(
    stop: &StopCriteria,
    g: &[f64],
    gnorm: f64,
    energy: f64,
    previous_energy: f64,
    iterations: usize,
) -> Option<StopReason> {
    if let Some(reason) = tolerance_met(stop, g, gnorm) {
        return Some(reason);
    }
    if gnorm == 0.0 {
        return Some(StopReason::GradientNorm);
    }
    let scale = energy.abs().max(stop.energy_scale);
    if (energy - previous_energy).abs() <= stop.rel_energy_change * scale {
        return Some(StopReason::EnergyChange);
    }
    if iterations >= stop.max_iterations {
        return Some(StopReason::IterationCap);
    }
    None
}

/// The steepest-descent fallback: `d ← −g`; returns its slope `g·d = −‖g‖²`.
pub(crate) fn steepest_descent(d: &mut [f64], g: &[f64], gnorm: f64) -> f64 {
    for (di, gi) in d.iter_mut().zip(g.iter()) {
        *di = -gi;
    }
    -gnorm * gnorm
}

/// Step bounds along `d`: the first-trial rule `initial_step / ‖d‖∞` and the
/// cap `max_step / ‖d‖∞`, in that order.
pub(crate) fn step_bounds(ls: &LineSearchOptions, d: &[f64]) -> (f64, f64) {
    let d_inf = norm_inf(d);
    (ls.initial_step / d_inf, ls.max_step / d_inf)
}

/// The line search's cap: the objective's feasible step when it is a usable
/// number below `alpha_max`, `0` (no step) when it is not positive or NaN.
pub(crate) fn feasible_step(bound: f64, alpha_max: f64) -> f64 {
    if bound.is_nan() || bound <= 0.0 { 0.0 } else { bound.min(alpha_max) }
}

/// A second-order direction is kept only if it is finite and downhill:
/// `slope = g·d < 0`, finite, and every entry of `d` finite.
pub(crate) fn is_descent(slope: f64, d: &[f64]) -> bool {
    slope < 0.0 && slope.is_finite() && all_finite(d)
}

/// The line search of the second-order drivers along `d` from `x0`: the first
/// trial is `α = 1` for a second-order direction and `initial_step / ‖d‖∞`
/// for a `steepest` one, both capped at `max_step / ‖d‖∞`. Returns as
/// [`Ray::search`].
pub(crate) fn second_order_search<O: SecondOrderObjective + ?Sized>(
    objective: &mut O,
    x0: &[f64],
    d: &[f64],
    trial_x: &mut Vec<f64>,
    trial_g: &mut Vec<f64>,
    best_x: &mut Vec<f64>,
    best_g: &mut Vec<f64>,
    energy: f64,
    slope: f64,
    steepest: bool,
    ls: &LineSearchOptions,
) -> (LineSearchResult, Option<bool>) {
    let (first_rule, alpha_max) = step_bounds(ls, d);
    let first = if steepest { first_rule } else { 1.0 }.min(alpha_max);
    let alpha_max = feasible_step(objective.max_step(x0, d, first, alpha_max), alpha_max);
    let alpha0 = first.min(alpha_max);
    let ray = Ray {
        f: |x: &[f64], g: &mut [f64]| objective.energy_gradient(x, g),
        x0,
        d,
        trial_x,
        trial_g,
        best_x,
        best_g,
        last_in_best: false,
    };
    ray.search(energy, slope, alpha0, alpha_max, ls)
}

/// `φ(α) = f(x0 + α d)` over the workspace buffers. The last trial lives in
/// `trial_*`; the lowest one is swapped into `best_*` by
/// [`LineFunction::record_best`], so whichever point the search returns is
/// available without re-evaluation.
pub(crate) struct Ray<'a, F> {
    /// Energy and gradient, as the closure of [`minimize`](fn@crate::minimize).
    pub(crate) f: F,
    pub(crate) x0: &'a [f64],
    pub(crate) d: &'a [f64],
    pub(crate) trial_x: &'a mut Vec<f64>,
    pub(crate) trial_g: &'a mut Vec<f64>,
    pub(crate) best_x: &'a mut Vec<f64>,
    pub(crate) best_g: &'a mut Vec<f64>,
    /// The last evaluated point was swapped into `best_*`.
    pub(crate) last_in_best: bool,
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Ray<'_, F> {
    /// Runs the strong-Wolfe search from `energy` with slope `slope`. Returns
    /// the result and where its point lies: `Some(true)` in `best_*`,
    /// `Some(false)` in `trial_*`, `None` when no decrease was found.
    pub(crate) fn search(
        mut self,
        energy: f64,
        slope: f64,
        alpha0: f64,
        alpha_max: f64,
        ls: &LineSearchOptions,
    ) -> (LineSearchResult, Option<bool>) {
        let result = strong_wolfe(&mut self, energy, slope, alpha0, alpha_max, ls);
        let from_best = match result.status {
            LineSearchStatus::NoDecrease => None,
            LineSearchStatus::StrongWolfe => Some(self.last_in_best),
            LineSearchStatus::Decrease => Some(true),
        };
        (result, from_best)
    }
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> LineFunction for Ray<'_, F> {
    fn evaluate(&mut self, alpha: f64) -> (f64, f64) {
        for ((t, x0), d) in self.trial_x.iter_mut().zip(self.x0).zip(self.d) {
            *t = x0 + alpha * d;
        }
        let value = (self.f)(self.trial_x, self.trial_g);
        self.last_in_best = false;
        // A non-finite gradient entry makes the slope non-finite (0·∞ = NaN),
        // which the line search treats as "step too long".
        (value, dot(self.trial_g, self.d))
    }

    fn record_best(&mut self) {
        std::mem::swap(self.trial_x, self.best_x);
        std::mem::swap(self.trial_g, self.best_g);
        self.last_in_best = true;
    }
}

/// L-BFGS correction pairs stored as a ring buffer in the workspace
/// (`memory` rows of `n` in `s` and `y`, `1 / s·y` in `rho`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct History {
    /// Slot of the oldest pair.
    pub(crate) head: usize,
    pub(crate) len: usize,
    /// `s·y / y·y` of the newest pair: the initial inverse Hessian `γ I`.
    pub(crate) gamma: f64,
}

impl History {
    /// An empty history.
    pub(crate) fn new() -> Self {
        Self { head: 0, len: 0, gamma: 1.0 }
    }

    /// `H0 = γ I` (`γ` of the newest pair), applied in place: the `h0` of
    /// plain L-BFGS in [`two_loop`].
    pub(crate) fn scale_by_gamma(&self) -> impl FnOnce(&mut [f64]) + use<> {
        let gamma = self.gamma;
        move |d| {
            for di in d.iter_mut() {
                *di *= gamma;
            }
        }
    }

    /// Stores `s = new_x − x`, `y = new_g − g` if the curvature condition
    /// holds, overwriting the oldest pair when full.
    pub(crate) fn push(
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
        let range = slot * n..(slot + 1) * n;
        let (s_row, y_row) = (&mut s[range.clone()], &mut y[range]);
        for i in 0..n {
            s_row[i] = new_x[i] - x[i];
            y_row[i] = new_g[i] - g[i];
        }
        rho[slot] = 1.0 / sy;
        self.gamma = sy / yy;
    }
}

/// Two-loop recursion (Nocedal & Wright Algorithm 7.4): `d = −H g`, with the
/// initial inverse Hessian `H0` applied in place by `h0` between the two
/// loops (plain L-BFGS: [`History::scale_by_gamma`]).
pub(crate) fn two_loop(
    history: &History,
    memory: usize,
    g: &[f64],
    d: &mut [f64],
    s: &[f64],
    y: &[f64],
    rho: &[f64],
    coef: &mut [f64],
    h0: impl FnOnce(&mut [f64]),
) {
    let n = g.len();
    let slot = |k: usize| (history.head + k) % memory;
    d.copy_from_slice(g);
    for k in (0..history.len).rev() {
        let i = slot(k);
        let (si, yi) = (&s[i * n..(i + 1) * n], &y[i * n..(i + 1) * n]);
        coef[i] = rho[i] * dot(si, d);
        axpy(-coef[i], yi, d);
    }
    h0(d);
    for k in 0..history.len {
        let i = slot(k);
        let (si, yi) = (&s[i * n..(i + 1) * n], &y[i * n..(i + 1) * n]);
        let beta = rho[i] * dot(yi, d);
        axpy(coef[i] - beta, si, d);
    }
    for di in d.iter_mut() {
        *di = -*di;
    }
}

/// Work counts of a second-order solve, the non-energy fields of its
/// [`NewtonReport`].
#[derive(Default)]
pub(crate) struct SecondOrderCounts {
    pub(crate) iterations: usize,
    pub(crate) evaluations: usize,
    pub(crate) hessian_evaluations: usize,
    pub(crate) factorizations: usize,
    pub(crate) steepest_descent_steps: usize,
    pub(crate) max_regularization: f64,
}

impl SecondOrderCounts {
    /// The report of a solve that stopped for `reason` at gradient `g`.
    pub(crate) fn report(
        self,
        reason: StopReason,
        initial_energy: f64,
        energy: f64,
        g: &[f64],
        gnorm: f64,
        stop: &StopCriteria,
    ) -> NewtonReport {
        NewtonReport {
            reason,
            iterations: self.iterations,
            evaluations: self.evaluations,
            hessian_evaluations: self.hessian_evaluations,
            factorizations: self.factorizations,
            steepest_descent_steps: self.steepest_descent_steps,
            max_regularization: self.max_regularization,
            initial_energy,
            energy,
            max_force: max_block_norm_unchecked(g, stop.block_size),
            gradient_norm: gnorm,
        }
    }
}

/// Evaluates the Hessian at `x` and factorizes it (see [`factorize`]),
/// counting both in `counts`. Returns whether `factor` now holds a valid
/// factorization.
///
/// # Errors
/// [`SolverError::NonFinite`] (`what = "hessian"`) when the first Hessian of
/// the solve is not finite; a later non-finite one only invalidates the factor.
pub(crate) fn refresh_factor<O: SecondOrderObjective + ?Sized>(
    objective: &mut O,
    x: &[f64],
    hessian: &mut [f64],
    shifted: &mut [f64],
    factor: &mut Factor,
    stack: &mut MemStack,
    par: Par,
    options: &NewtonOptions,
    counts: &mut SecondOrderCounts,
) -> Result<bool, SolverError> {
    objective.hessian(x, hessian);
    counts.hessian_evaluations += 1;
    if all_finite(hessian) {
        let result = factorize(factor, hessian, shifted, stack, par, options);
        counts.factorizations += result.attempts;
        if let Some(tau) = result.shift {
            counts.max_regularization = counts.max_regularization.max(tau);
        }
    } else if counts.hessian_evaluations == 1 {
        return Err(SolverError::NonFinite { evaluation: 1, what: "hessian" });
    } else {
        factor.valid = false;
    }
    Ok(factor.valid)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quadratic(x: &[f64], g: &mut [f64]) -> f64 {
        // E = Σ (i+1) (x_i − 1)²
        let mut e = 0.0;
        for (i, (xi, gi)) in x.iter().zip(g.iter_mut()).enumerate() {
            let w = (i + 1) as f64;
            e += w * (xi - 1.0).powi(2);
            *gi = 2.0 * w * (xi - 1.0);
        }
        e
    }

    #[test]
    fn ray_keeps_the_last_and_the_best_trial() {
        let x0 = [0.0, 0.0];
        let d = [1.0, 1.0];
        let (mut tx, mut tg, mut bx, mut bg) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
        let mut f = quadratic;
        let mut ray = Ray {
            f: &mut f,
            x0: &x0,
            d: &d,
            trial_x: &mut tx,
            trial_g: &mut tg,
            best_x: &mut bx,
            best_g: &mut bg,
            last_in_best: false,
        };
        let (e, slope) = ray.evaluate(0.5);
        assert_eq!((e, slope), (0.75, -3.0));
        ray.record_best();
        assert!(ray.last_in_best);
        ray.evaluate(3.0);
        assert!(!ray.last_in_best);
        assert_eq!((&ray.best_x[..], &ray.best_g[..]), (&[0.5, 0.5][..], &[-1.0, -2.0][..]));
        assert_eq!((&ray.trial_x[..], &ray.trial_g[..]), (&[3.0, 3.0][..], &[4.0, 8.0][..]));
    }

    /// Returns (s, y, rho) buffers and a history after pushing `pairs`
    /// steps of a quadratic with Hessian diag(2, 4, 6).
    fn history_from_steps(memory: usize, steps: &[[f64; 3]]) -> (History, Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut s, mut y, mut rho) = (vec![0.0; 3 * memory], vec![0.0; 3 * memory], vec![0.0; memory]);
        let mut h = History { head: 0, len: 0, gamma: 1.0 };
        let mut x = [0.0; 3];
        let mut g = [0.0; 3];
        quadratic(&x, &mut g);
        for step in steps {
            let new_x: Vec<f64> = x.iter().zip(step).map(|(a, b)| a + b).collect();
            let mut new_g = vec![0.0; 3];
            quadratic(&new_x, &mut new_g);
            h.push(memory, &mut s, &mut y, &mut rho, &x, &new_x, &g, &new_g);
            x.copy_from_slice(&new_x);
            g.copy_from_slice(&new_g);
        }
        (h, s, y, rho)
    }

    #[test]
    fn two_loop_satisfies_the_secant_equation_across_ring_wraparound() {
        let steps = [[1.0, 0.0, 0.5], [0.2, -1.0, 0.1], [0.3, 0.4, -0.8], [-0.5, 0.2, 0.3], [0.1, 0.1, 0.9]];
        let memory = 3;
        let (h, s, y, rho) = history_from_steps(memory, &steps);
        assert_eq!((h.len, h.head), (3, 2));
        // Newest pair: s = steps[4], y = A s with A = diag(2, 4, 6).
        let s_new = steps[4];
        let y_new: Vec<f64> = s_new.iter().enumerate().map(|(i, v)| 2.0 * (i + 1) as f64 * v).collect();
        let mut d = vec![0.0; 3];
        let mut coef = vec![0.0; memory];
        two_loop(&h, memory, &y_new, &mut d, &s, &y, &rho, &mut coef, h.scale_by_gamma());
        for (di, si) in d.iter().zip(s_new) {
            assert!((di + si).abs() < 1e-12, "H y != s: {d:?}");
        }
        let yy: f64 = y_new.iter().map(|v| v * v).sum();
        let sy: f64 = s_new.iter().zip(&y_new).map(|(a, b)| a * b).sum();
        assert!((h.gamma - sy / yy).abs() < 1e-15);
    }

    #[test]
    fn pairs_without_positive_curvature_are_skipped() {
        let memory = 2;
        let (mut s, mut y, mut rho) = (vec![0.0; 2 * memory], vec![0.0; 2 * memory], vec![0.0; memory]);
        let mut h = History { head: 0, len: 0, gamma: 1.0 };
        // s·y < 0
        h.push(memory, &mut s, &mut y, &mut rho, &[0.0, 0.0], &[1.0, 0.0], &[0.0, 0.0], &[-1.0, 0.0]);
        assert_eq!(h.len, 0);
        // s·y = 0 (orthogonal)
        h.push(memory, &mut s, &mut y, &mut rho, &[0.0, 0.0], &[1.0, 0.0], &[0.0, 0.0], &[0.0, 1.0]);
        assert_eq!(h.len, 0);
        h.push(memory, &mut s, &mut y, &mut rho, &[0.0, 0.0], &[1.0, 0.0], &[0.0, 0.0], &[2.0, 0.0]);
        assert_eq!((h.len, rho[0], h.gamma), (1, 0.5, 0.5));
    }
}
