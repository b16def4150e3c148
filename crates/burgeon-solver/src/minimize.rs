//! The driver: direction choice (nonlinear CG or L-BFGS), initial step
//! guess, line search and stopping tests.

use crate::line_search::{LineFunction, LineSearchStatus, strong_wolfe};
use crate::vector::{all_finite, axpy, dot, max_block_norm_unchecked, norm_inf, norm2};
use crate::{Method, Options, Report, SolverError, StopReason, Workspace};

/// L-BFGS pairs are skipped unless `s·y > CURVATURE_EPS ‖s‖ ‖y‖`, which keeps
/// the implicit inverse-Hessian approximation positive definite.
const CURVATURE_EPS: f64 = 1e-10;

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
pub fn minimize<F>(x: &mut [f64], mut f: F, options: &Options, workspace: &mut Workspace) -> Result<Report, SolverError>
where
    F: FnMut(&[f64], &mut [f64]) -> f64,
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
    if !energy.is_finite() {
        return Err(SolverError::NonFinite { evaluation: 1, what: "energy" });
    }
    if !all_finite(g) {
        return Err(SolverError::NonFinite { evaluation: 1, what: "gradient" });
    }
    let initial_energy = energy;
    let mut gnorm = norm2(g);
    let mut iterations = 0;

    let reason = 'solve: {
        if gnorm == 0.0 || tolerance_met(options, g, gnorm).is_some() {
            break 'solve StopReason::AlreadyConverged;
        }
        if stop.max_iterations == 0 {
            break 'solve StopReason::IterationCap;
        }
        let restart_every = match options.ncg_restart_every {
            0 => n.max(1),
            k => k,
        };
        let mut history = History { head: 0, len: 0, gamma: 1.0 };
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
                    Method::Lbfgs => two_loop(&history, memory, g, d, s, y, rho, coef),
                }
            }
            let mut slope = f64::NAN;
            if !steepest {
                slope = dot(g, d);
                // Not a descent direction (or NaN): restart.
                steepest = slope.is_nan() || slope >= 0.0;
            }
            if steepest {
                for (di, gi) in d.iter_mut().zip(g.iter()) {
                    *di = -gi;
                }
                slope = -gnorm * gnorm;
                since_restart = 0;
                history.len = 0;
            }

            let d_inf = norm_inf(d);
            let alpha_max = ls.max_step / d_inf;
            let first_rule = ls.initial_step / d_inf;
            let guess =
                if method == Method::Lbfgs && !steepest { Some(1.0) } else { prev_step.map(|(a, s0)| a * s0 / slope) };
            let alpha0 = guess.filter(|a| a.is_finite() && *a > 0.0).unwrap_or(first_rule).min(alpha_max);

            let mut ray = Ray {
                f: &mut f,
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

            if let Some(reason) = tolerance_met(options, g, gnorm) {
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

/// The force / gradient-norm tests (the enabled ones), in that order.
fn tolerance_met(options: &Options, g: &[f64], gnorm: f64) -> Option<StopReason> {
    let stop = &options.stop;
    if stop.max_force > 0.0 && max_block_norm_unchecked(g, stop.block_size) <= stop.max_force {
        return Some(StopReason::MaxForce);
    }
    if stop.gradient_norm > 0.0 && gnorm <= stop.gradient_norm {
        return Some(StopReason::GradientNorm);
    }
    None
}

/// `φ(α) = f(x0 + α d)` over the workspace buffers. The last trial lives in
/// `trial_*`; the lowest one is swapped into `best_*` by
/// [`LineFunction::record_best`], so whichever point the search returns is
/// available without re-evaluation.
struct Ray<'a, F> {
    f: &'a mut F,
    x0: &'a [f64],
    d: &'a [f64],
    trial_x: &'a mut Vec<f64>,
    trial_g: &'a mut Vec<f64>,
    best_x: &'a mut Vec<f64>,
    best_g: &'a mut Vec<f64>,
    /// The last evaluated point was swapped into `best_*`.
    last_in_best: bool,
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

/// L-BFGS correction pairs stored as a ring buffer in the workspace.
struct History {
    /// Slot of the oldest pair.
    head: usize,
    len: usize,
    /// `s·y / y·y` of the newest pair: the initial inverse Hessian `γ I`.
    gamma: f64,
}

impl History {
    /// Stores `s = new_x − x`, `y = new_g − g` if the curvature condition
    /// holds, overwriting the oldest pair when full.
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

/// Two-loop recursion (Nocedal & Wright Algorithm 7.4): `d = −H g`.
fn two_loop(
    history: &History,
    memory: usize,
    g: &[f64],
    d: &mut [f64],
    s: &[f64],
    y: &[f64],
    rho: &[f64],
    coef: &mut [f64],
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
    for di in d.iter_mut() {
        *di *= history.gamma;
    }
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
        two_loop(&h, memory, &y_new, &mut d, &s, &y, &rho, &mut coef);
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
