//! Projected / regularised Newton's method on a sparse Cholesky factorization
//! (faer's supernodal or simplicial `L Lᵀ`, chosen by faer from the pattern).
//!
//! Each iteration solves `(H + τ I) d = −g` with the Hessian `H` supplied by a
//! [`SecondOrderObjective`] on a fixed [`SparsePattern`], then runs the
//! crate's strong-Wolfe line search from the unit step. Near a minimiser with
//! a positive-definite Hessian the unit step is accepted and convergence is
//! quadratic: a handful of iterations where L-BFGS needs hundreds on stiff
//! mesh energies, each one costing a sparse factorization instead of `O(m n)`
//! vector work.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::SparseColMatRef;
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky};
use faer::{Conj, MatMut, Par, Side};

use crate::common::{
    History, SecondOrderCounts, check_pattern, check_start, initial_stop, is_descent, progress_stop, refresh_factor,
    second_order_search, steepest_descent,
};
use crate::trisolve::SupernodalSolve;
use crate::vector::{dot, norm2};
use crate::{LineSearchOptions, Method, Options, SolverError, SparsePattern, StopCriteria, StopReason};

/// A twice-differentiable objective for [`minimize_newton`]: the
/// energy+gradient of [`minimize`](fn@crate::minimize) plus Hessian values on a
/// fixed [`SparsePattern`].
///
/// Also implemented for a pair of closures `(energy_gradient, hessian)` with
/// the signatures of the two methods.
pub trait SecondOrderObjective {
    /// Returns `E(x)` and writes `∇E(x)` into `grad` (same length as `x`),
    /// exactly as the closure of [`minimize`](fn@crate::minimize). Non-finite
    /// values at trial points only shorten the line-search step.
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64;

    /// Overwrites `values` (length `pattern.nnz()`, in the pattern's CSC
    /// order, see [`SparsePattern::index_of`]) with the lower triangle of the
    /// Hessian `∇²E(x)` — or of a positive-semidefinite approximation, e.g.
    /// per-element eigenvalue-clamped ("projected") blocks, which spares the
    /// solver regularisation retries. Called only at accepted iterates.
    fn hessian(&mut self, x: &[f64], values: &mut [f64]);

    /// The largest step `α ≤ alpha_max` along `d` from `x` that keeps the
    /// point feasible: the line search never evaluates `x + α d` beyond it.
    /// Contact barriers use it as their continuous collision check, so that
    /// a step can never jump over a barrier (a surface passing through an
    /// obstacle or itself between two trial points). The default, `alpha_max`,
    /// means no constraint; a result `≤ 0` or non-finite means "no step".
    ///
    /// `alpha_first ≤ alpha_max` (positive) is the line search's first trial
    /// (`1` for a second-order direction), which it usually accepts;
    /// `alpha_max` is often `+∞`. A bound may stop short of the largest
    /// feasible step (a conservative collision check does, and so may a
    /// bound that costs more the further it must vouch): a cap below
    /// `alpha_first` shortens the step, one beyond it only limits how far
    /// the search may extrapolate. So a bound that can be widened at a cost
    /// (a contact candidate list rebuilt) need only be widened when it falls
    /// short of `alpha_first`.
    fn max_step(&mut self, x: &[f64], d: &[f64], alpha_first: f64, alpha_max: f64) -> f64 {
        let _ = (x, d, alpha_first);
        alpha_max
    }
}

impl<F, H> SecondOrderObjective for (F, H)
where
    F: FnMut(&[f64], &mut [f64]) -> f64,
    H: FnMut(&[f64], &mut [f64]),
{
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        (self.0)(x, grad)
    }

    fn hessian(&mut self, x: &[f64], values: &mut [f64]) {
        (self.1)(x, values)
    }
}

/// Configuration of [`minimize_newton`].
///
/// Regularisation: the factorized matrix is `H + τ s I` with
/// `s = mean_j |H_jj|` (`1` if that is zero or non-finite), so `τ` is
/// relative and the defaults do not depend on the energy's units. The first
/// attempt uses `τ = regularization_floor`; while Cholesky fails (`H + τ s I`
/// not numerically positive definite) attempt `k = 1, 2, …` uses
/// `τ = max(regularization_floor, regularization · 10^(k−1))`, up to
/// `max_regularization_attempts` retries, after which the iteration takes a
/// steepest-descent step instead.
#[derive(Clone, Debug, PartialEq)]
pub struct NewtonOptions {
    /// Stopping rules, the same as for [`minimize`](fn@crate::minimize)
    /// (iterations count Newton steps). Default [`StopCriteria::default`].
    pub stop: StopCriteria,
    /// Strong-Wolfe line-search parameters. Newton directions start from
    /// `α = 1` (capped by `max_step`); steepest-descent fallback steps start
    /// from `α = initial_step / ‖g‖∞` as in [`minimize`](fn@crate::minimize).
    /// Default [`LineSearchOptions::for_method`]`(Method::Lbfgs)` (`c2 = 0.9`):
    /// the Newton step is a good step length already, so the loose curvature
    /// test usually accepts it with one evaluation.
    pub line_search: LineSearchOptions,
    /// Relative shift added on every factorization, `τ0`, finite and `≥ 0`.
    /// Default `1e-12`. Free surfaces have a rigid-motion null space (six
    /// zero eigenvalues for a mesh in 3-D), and for an exactly singular
    /// positive-semidefinite `H` an unshifted Cholesky succeeds or fails on
    /// rounding noise; the floor makes `H + τ0 s I` positive definite without
    /// visibly changing the step (the gradient is orthogonal to the null
    /// space, so the step there is only rounding noise `/ τ0`). The price:
    /// an eigen-mode with eigenvalue `λ` converges by only a factor
    /// `τ0 s / (λ + τ0 s)` per iteration instead of exactly, which matters
    /// only for condition numbers near `1 / τ0` (with `τ0 = 1e-10` a
    /// condition-1e6 quadratic needs three steps to reach 1e-10 relative
    /// accuracy, with `1e-12` two). If the floor is too small for rounding,
    /// the retries below take over.
    pub regularization_floor: f64,
    /// Relative shift of the first retry after a failed factorization,
    /// multiplied by 10 on each further retry. Finite and `> 0`.
    /// Default `1e-8`.
    pub regularization: f64,
    /// Retries with a larger shift before giving up on the Newton direction
    /// for this iteration (then `d = −g`). `0` never retries. Default `20`
    /// (the last retry shifts by `1e11 s` with the default `regularization`,
    /// more than any Gershgorin bound of a sanely scaled Hessian).
    pub max_regularization_attempts: usize,
    /// Refactor (and re-evaluate the Hessian) only every this many
    /// iterations, `≥ 1`; in between the last factorization is reused (a
    /// "chord" / modified Newton step: linear instead of quadratic
    /// convergence, but each iteration costs only two triangular solves).
    /// A reused factor whose step fails the line search is refreshed at
    /// once. Default `1` (refactor every iteration).
    pub reuse_factorization_every: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            stop: StopCriteria::default(),
            line_search: LineSearchOptions::for_method(Method::Lbfgs),
            regularization_floor: 1e-12,
            regularization: 1e-8,
            max_regularization_attempts: 20,
            reuse_factorization_every: 1,
        }
    }
}

impl NewtonOptions {
    /// Checks every parameter for a problem of dimension `dimension`;
    /// [`minimize_newton`] calls this first. The stop and line-search rules
    /// are those of [`Options::validate`].
    ///
    /// # Errors
    /// [`SolverError::InvalidOptions`] naming the first offending field.
    pub fn validate(&self, dimension: usize) -> Result<(), SolverError> {
        let shared = Options { stop: self.stop.clone(), line_search: self.line_search.clone(), ..Options::default() };
        shared.validate(dimension)?;
        let invalid = |msg: String| Err(SolverError::InvalidOptions(msg));
        if !(self.regularization_floor.is_finite() && self.regularization_floor >= 0.0) {
            return invalid(format!(
                "regularization_floor must be finite and >= 0 (got {})",
                self.regularization_floor
            ));
        }
        if !(self.regularization.is_finite() && self.regularization > 0.0) {
            return invalid(format!("regularization must be finite and > 0 (got {})", self.regularization));
        }
        if self.reuse_factorization_every == 0 {
            return invalid("reuse_factorization_every must be at least 1".into());
        }
        Ok(())
    }

    /// Relative shift of factorization attempt `attempt` (0 = first).
    fn shift(&self, attempt: usize) -> f64 {
        if attempt == 0 {
            return self.regularization_floor;
        }
        let exponent = i32::try_from(attempt - 1).unwrap_or(i32::MAX);
        (self.regularization * 10f64.powi(exponent)).max(self.regularization_floor)
    }
}

/// Outcome of [`minimize_newton`]; `x` holds the final point.
///
/// The fields mirror [`Report`](crate::Report) (which names a [`Method`],
/// and Newton is not one of [`minimize`](fn@crate::minimize)'s methods) plus the
/// second-order work counts.
#[derive(Clone, Debug, PartialEq)]
pub struct NewtonReport {
    /// Why it stopped (same rules as [`minimize`](fn@crate::minimize)).
    pub reason: StopReason,
    /// Accepted iterations (line searches that moved `x`).
    pub iterations: usize,
    /// Energy+gradient evaluations, the initial one included.
    pub evaluations: usize,
    /// Hessian evaluations ([`SecondOrderObjective::hessian`] calls).
    pub hessian_evaluations: usize,
    /// Numeric Cholesky factorizations attempted, failed ones included.
    pub factorizations: usize,
    /// Iterations whose direction was `−g` because no factorization
    /// succeeded, the Hessian was not finite, or the Newton step failed the
    /// line search.
    pub steepest_descent_steps: usize,
    /// Largest relative shift `τ` of a factorization that was used.
    pub max_regularization: f64,
    /// Energy at the starting point.
    pub initial_energy: f64,
    /// Energy at the final point.
    pub energy: f64,
    /// Largest gradient-block norm at the final point.
    pub max_force: f64,
    /// Euclidean norm of the gradient at the final point.
    pub gradient_norm: f64,
}

/// The numeric side of the workspace: symbolic + numeric factor, scratch.
pub(crate) struct Factor {
    /// The pattern `symbolic` was computed for.
    pub(crate) pattern: SparsePattern,
    symbolic: SymbolicCholesky<usize>,
    /// Numeric `L` values, `symbolic.len_val()` entries.
    l_values: Vec<f64>,
    /// Burgeon's own triangular solves when faer chose a supernodal factorization (see [`crate::trisolve`]).
    pub(crate) supernodal: Option<SupernodalSolve>,
    /// The factor the solves read (`l_values`, or `l32` when `single`) is a successful factorization.
    pub(crate) valid: bool,
    /// The factor in `f32`, which the solves then read instead, when `single` is set and the factor is
    /// supernodal and valid (empty otherwise): faer's `f32` factorization of the shifted matrix, or `l_values`
    /// rounded where that failed ([`factorize`]).
    pub(crate) l32: Vec<f32>,
    /// `l32` is the `f32` factorization's own, and `l_values` is stale.
    pub(crate) l32_only: bool,
    /// The shifted matrix rounded to `f32`, for the `f32` factorization.
    shifted32: Vec<f32>,
    /// Factorize in `f32` and solve through the `f32` factor (see [`Factor::set_single`]).
    single: bool,
}

/// Reusable state of [`minimize_newton`]: the symbolic Cholesky
/// factorization (fill-reducing ordering: AMD or nested dissection, whichever fills less, elimination tree, supernodes),
/// the numeric factor, faer's scratch memory and the vectors of the
/// iteration.
///
/// The symbolic factorization depends only on the pattern, so it is computed
/// on the first solve and kept while later solves pass an equal
/// [`SparsePattern`] (compared by value, `O(nnz)`); a different pattern
/// (after remeshing) recomputes it. Buffers only grow: solves on an
/// unchanged pattern allocate nothing.
#[derive(Default)]
pub struct NewtonWorkspace {
    pub(crate) factor: Option<Factor>,
    /// faer scratch and the requirement it was allocated for.
    pub(crate) stack: Option<(MemBuffer, StackReq)>,
    /// Hessian values and the shifted copy handed to faer.
    pub(crate) hessian: Vec<f64>,
    pub(crate) shifted: Vec<f64>,
    pub(crate) g: Vec<f64>,
    pub(crate) d: Vec<f64>,
    pub(crate) trial_x: Vec<f64>,
    pub(crate) trial_g: Vec<f64>,
    pub(crate) best_x: Vec<f64>,
    pub(crate) best_g: Vec<f64>,
    /// L-BFGS pairs (rows of `n`), `1 / s·y` and two-loop coefficients, for
    /// [`minimize_lbfgs_preconditioned`](crate::minimize_lbfgs_preconditioned) only.
    pub(crate) s: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) rho: Vec<f64>,
    pub(crate) coef: Vec<f64>,
    /// Iterations since the factor was computed, across solves (for
    /// [`PreconditionedLbfgsOptions::keep_factor`](crate::PreconditionedLbfgsOptions::keep_factor)).
    pub(crate) factor_age: usize,
    /// The L-BFGS history of the last preconditioned solve and the memory it was kept with, for
    /// [`PreconditionedLbfgsOptions::keep_history`](crate::PreconditionedLbfgsOptions::keep_history) (its pairs
    /// are `s`, `y` and `rho`).
    pub(crate) history: Option<(History, usize)>,
    symbolic_factorizations: usize,
}

impl Factor {
    /// Whether a supernodal factor is computed and read in `f32` (every sum of a solve is still done in `f64`):
    /// for a preconditioner, which only needs to approximate the Hessian's inverse, a factorization in about
    /// 60 % of the time and solves streaming half the memory. Switched on, the current factor is rounded; switched
    /// off, a factor that exists only in `f32` is dropped (the next solve refactors).
    pub(crate) fn set_single(&mut self, single: bool) {
        if single != self.single {
            self.single = single;
            if self.l32_only {
                self.valid = false;
                self.l32_only = false;
            }
            self.round();
        }
    }

    /// Refreshes `l32` from `l_values` (or empties it) after a change of the factor or of `single`.
    fn round(&mut self) {
        self.l32.clear();
        if self.single && self.valid && self.supernodal.is_some() {
            self.l32.extend(self.l_values.iter().map(|&v| v as f32));
        }
    }

    /// A copy: the symbolic factorization is recomputed from the pattern (the orderings and the elimination tree are
    /// deterministic, so it is the same structure) and the numeric values are copied, so a solve through the copy
    /// gives the same bits as through the original. `None` if the symbolic step fails (it succeeded on this
    /// pattern before, so it does not).
    fn try_clone(&self) -> Option<Self> {
        let symbolic =
            crate::ordering::symbolic_cholesky(&self.pattern).ok().filter(|s| s.len_val() == self.l_values.len())?;
        Some(Self {
            pattern: self.pattern.clone(),
            supernodal: SupernodalSolve::new(&symbolic),
            symbolic,
            l_values: self.l_values.clone(),
            valid: self.valid,
            l32: self.l32.clone(),
            l32_only: self.l32_only,
            shifted32: Vec::new(),
            single: self.single,
        })
    }
}

/// A copy that continues exactly as the original would: the factor (kept across solves by
/// [`PreconditionedLbfgsOptions::keep_factor`](crate::PreconditionedLbfgsOptions::keep_factor)), the L-BFGS
/// pairs and the counters are copied; faer's scratch memory is allocated afresh on the next solve.
impl Clone for NewtonWorkspace {
    fn clone(&self) -> Self {
        Self {
            factor: self.factor.as_ref().and_then(Factor::try_clone),
            stack: None,
            hessian: self.hessian.clone(),
            shifted: self.shifted.clone(),
            g: self.g.clone(),
            d: self.d.clone(),
            trial_x: self.trial_x.clone(),
            trial_g: self.trial_g.clone(),
            best_x: self.best_x.clone(),
            best_g: self.best_g.clone(),
            s: self.s.clone(),
            y: self.y.clone(),
            rho: self.rho.clone(),
            coef: self.coef.clone(),
            factor_age: self.factor_age,
            history: self.history,
            symbolic_factorizations: self.symbolic_factorizations,
        }
    }
}

impl std::fmt::Debug for NewtonWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NewtonWorkspace")
            .field("dimension", &self.g.len())
            .field("nnz", &self.hessian.len())
            .field("symbolic_factorizations", &self.symbolic_factorizations)
            .finish_non_exhaustive()
    }
}

impl NewtonWorkspace {
    /// An empty workspace; the first solve computes the symbolic
    /// factorization and sizes the buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// How many symbolic factorizations this workspace has computed over its
    /// life: `1` after any number of solves on one pattern, `+1` each time
    /// the pattern changes.
    pub fn symbolic_factorizations(&self) -> usize {
        self.symbolic_factorizations
    }

    /// Computes the symbolic factorization unless it is already that of
    /// `pattern`, and sizes every buffer.
    pub(crate) fn prepare(&mut self, pattern: &SparsePattern, par: Par) -> Result<(), SolverError> {
        let n = pattern.dim();
        let factor = match self.factor.take() {
            Some(factor) if factor.pattern == *pattern => factor,
            _ => {
                let symbolic = crate::ordering::symbolic_cholesky(pattern)?;
                self.symbolic_factorizations += 1;
                let l_values = vec![0.0; symbolic.len_val()];
                let supernodal = SupernodalSolve::new(&symbolic);
                Factor {
                    pattern: pattern.clone(),
                    symbolic,
                    l_values,
                    supernodal,
                    valid: false,
                    l32: Vec::new(),
                    l32_only: false,
                    shifted32: Vec::new(),
                    single: false,
                }
            }
        };
        let factor = self.factor.insert(factor);
        factor.valid = false;
        let req = factor
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(par, Default::default())
            .or(factor.symbolic.factorize_numeric_llt_scratch::<f32>(par, Default::default()))
            .or(factor.symbolic.solve_in_place_scratch::<f64>(1, par));
        match &self.stack {
            Some((_, have)) if have.or(req) == *have => {}
            _ => {
                let req = self.stack.as_ref().map_or(req, |(_, have)| have.or(req));
                self.stack = Some((MemBuffer::new(req), req));
            }
        }
        for v in [&mut self.g, &mut self.d, &mut self.trial_x, &mut self.trial_g, &mut self.best_x, &mut self.best_g] {
            v.resize(n, 0.0);
        }
        self.hessian.resize(pattern.nnz(), 0.0);
        self.shifted.resize(pattern.nnz(), 0.0);
        Ok(())
    }
}

/// Result of one attempt sequence of [`factorize`].
pub(crate) struct Factorized {
    /// Relative shift of the successful attempt, `None` if all failed.
    pub(crate) shift: Option<f64>,
    pub(crate) attempts: usize,
}

/// Factorizes `H + τ s I` for the shifts of [`NewtonOptions::shift`] until
/// one is positive definite (see [`NewtonOptions`]). With the factor's
/// single precision on (and a supernodal factor), each shift is factorized in
/// `f32` first (faer's supernodal Cholesky in single precision: 39–41 ms
/// against 64–67 ms on the 10k benchmark's preconditioner), and in `f64`
/// (then rounded) only where that finds the rounded matrix not positive
/// definite; both count as attempts.
pub(crate) fn factorize(
    factor: &mut Factor,
    hessian: &[f64],
    shifted: &mut [f64],
    stack: &mut MemStack,
    par: Par,
    options: &NewtonOptions,
) -> Factorized {
    factor.valid = false;
    let pattern = &factor.pattern;
    let n = pattern.dim();
    let mean_diag = (0..n).map(|j| hessian[pattern.diagonal_index(j)].abs()).sum::<f64>() / n.max(1) as f64;
    let scale = if mean_diag.is_finite() && mean_diag > 0.0 { mean_diag } else { 1.0 };
    let mut attempts = 0;
    for attempt in 0..=options.max_regularization_attempts {
        let tau = options.shift(attempt);
        shifted.copy_from_slice(hessian);
        for j in 0..n {
            shifted[pattern.diagonal_index(j)] += tau * scale;
        }
        attempts += 1;
        if factor.single && factor.supernodal.is_some() {
            factor.shifted32.clear();
            factor.shifted32.extend(shifted.iter().map(|&v| v as f32));
            factor.l32.resize(factor.l_values.len(), 0.0);
            let ok = llt(&factor.symbolic, pattern, &factor.shifted32, &mut factor.l32, par, stack);
            if ok && factor.l32.iter().all(|v| v.is_finite()) {
                factor.valid = true;
                factor.l32_only = true;
                return Factorized { shift: Some(tau), attempts };
            }
            // Not positive definite in `f32` (or out of its range): the `f64` factorization at the same shift,
            // rounded, decides.
            attempts += 1;
        }
        if llt(&factor.symbolic, pattern, shifted, &mut factor.l_values, par, stack) {
            factor.valid = true;
            factor.l32_only = false;
            factor.round();
            return Factorized { shift: Some(tau), attempts };
        }
    }
    Factorized { shift: None, attempts }
}

/// faer's numeric Cholesky factorization of `values` (on `pattern`, lower triangle) into `l`, in `f64` or `f32`;
/// `false` where the matrix is not positive definite in that precision.
fn llt<T: faer::traits::ComplexField>(
    symbolic: &SymbolicCholesky<usize>,
    pattern: &SparsePattern,
    values: &[T],
    l: &mut [T],
    par: Par,
    stack: &mut MemStack,
) -> bool {
    let matrix = SparseColMatRef::new(pattern.as_faer(), values);
    symbolic
        .factorize_numeric_llt::<T>(
            l,
            matrix,
            Side::Lower,
            LltRegularization::default(),
            par,
            stack,
            Default::default(),
        )
        .is_ok()
}

/// `d ← −(H + τ s I)⁻¹ g` with the factor in `factor` (which must be valid).
fn newton_direction(factor: &mut Factor, g: &[f64], d: &mut [f64], stack: &mut MemStack, par: Par) {
    for (di, gi) in d.iter_mut().zip(g) {
        *di = -gi;
    }
    solve_in_place(factor, d, stack, par);
}

/// `v ← (H + τ s I)⁻¹ v` with the factor in `factor` (which must be valid): Burgeon's supernodal sweeps
/// ([`crate::trisolve`]) when faer chose a supernodal factor (through its `f32` copy when the factor keeps one,
/// see [`Factor::set_single`]), faer's simplicial solve otherwise.
pub(crate) fn solve_in_place(factor: &mut Factor, v: &mut [f64], stack: &mut MemStack, par: Par) {
    if let Some(supernodal) = &mut factor.supernodal {
        if factor.l32.is_empty() {
            supernodal.solve_in_place(&factor.l_values, v);
        } else {
            supernodal.solve_in_place(&factor.l32, v);
        }
        return;
    }
    let n = v.len();
    let rhs = MatMut::from_column_major_slice_mut(v, n, 1);
    LltRef::new(&factor.symbolic, &factor.l_values).solve_in_place_with_conj(Conj::No, rhs, par, stack);
}

/// Minimises `objective` over `x`, in place, by regularised Newton steps on
/// the Hessian sparsity `pattern`.
///
/// Iteration `k`, at `x` with gradient `g`:
/// 1. evaluate `H = ∇²E(x)` ([`SecondOrderObjective::hessian`]) and factorize
///    `H + τ s I = L Lᵀ` with the symbolic factorization cached in
///    `workspace`, raising the relative shift `τ` ×10 while Cholesky fails
///    (see [`NewtonOptions`]; `τ = regularization_floor` when it succeeds at
///    once). With `reuse_factorization_every = k > 1` steps 1 is done only
///    every `k` iterations.
/// 2. solve `L Lᵀ d = −g`; if `g·d ≥ 0` or `d` is not finite (or no
///    factorization succeeded, or `H` was not finite) use `d = −g`.
/// 3. strong-Wolfe line search ([`strong_wolfe`](crate::strong_wolfe)) from
///    `α = 1` (capped at `line_search.max_step / ‖d‖∞`). A Newton step that
///    finds no decrease is retried once along `−g` (after refactoring, if
///    the factor was a reused one); a steepest-descent step that finds none
///    ends the solve with [`StopReason::LineSearchFailed`].
/// 4. the stopping tests of [`StopCriteria`], in the same order as
///    [`minimize`](fn@crate::minimize).
///
/// faer runs sequentially (`Par::Seq`), so results do not depend on the thread count.
///
/// ```
/// use burgeon_solver::{NewtonOptions, NewtonWorkspace, SparsePattern, minimize_newton};
///
/// // E(x) = Σ (x_{i+1} − x_i − 1)² + x_0²: a chain, tridiagonal Hessian.
/// let n = 5;
/// let pattern = SparsePattern::from_entries(n, (0..n - 1).map(|i| (i + 1, i)))?;
/// let energy = |x: &[f64], g: &mut [f64]| {
///     g.fill(0.0);
///     g[0] = 2.0 * x[0];
///     let mut e = x[0] * x[0];
///     for i in 0..x.len() - 1 {
///         let d = x[i + 1] - x[i] - 1.0;
///         e += d * d;
///         g[i + 1] += 2.0 * d;
///         g[i] -= 2.0 * d;
///     }
///     e
/// };
/// let hessian_pattern = pattern.clone();
/// let hessian = move |_: &[f64], h: &mut [f64]| {
///     h.fill(0.0);
///     h[0] = 2.0;
///     for i in 0..n - 1 {
///         for (r, c, v) in [(i, i, 2.0), (i + 1, i + 1, 2.0), (i + 1, i, -2.0)] {
///             if let Some(k) = hessian_pattern.index_of(r, c) {
///                 h[k] += v;
///             }
///         }
///     }
/// };
/// let mut x = vec![0.0; n];
/// let mut options = NewtonOptions::default();
/// options.stop.gradient_norm = 1e-12;
/// let report = minimize_newton(&mut x, &mut (energy, hessian), &pattern, &options, &mut NewtonWorkspace::new())?;
/// assert!(report.reason.is_converged() && report.iterations <= 2);
/// assert!(x.iter().enumerate().all(|(i, v)| (v - i as f64).abs() < 1e-12));
/// # Ok::<(), burgeon_solver::SolverError>(())
/// ```
///
/// # Errors
/// * [`SolverError::InvalidOptions`] when [`NewtonOptions::validate`]
///   rejects `options`, when `pattern.dim() != x.len()`, or if faer's
///   symbolic factorization fails (index overflow / out of memory);
/// * [`SolverError::NonFinite`] when the energy or gradient at the starting
///   point — or the first Hessian (`what = "hessian"`, `evaluation = 1`) —
///   is NaN or infinite. A non-finite Hessian at a later iterate only
///   makes that iteration a steepest-descent step.
pub fn minimize_newton<O: SecondOrderObjective + ?Sized>(
    x: &mut [f64],
    objective: &mut O,
    pattern: &SparsePattern,
    options: &NewtonOptions,
    workspace: &mut NewtonWorkspace,
) -> Result<NewtonReport, SolverError> {
    let n = x.len();
    options.validate(n)?;
    check_pattern(pattern, n)?;
    // Sequential factorization: a parallel supernodal Cholesky may sum in a thread-dependent order, and Burgeon
    // promises the same bits whatever the thread count.
    let par = Par::Seq;
    workspace.prepare(pattern, par)?;
    let NewtonWorkspace { factor, stack, hessian, shifted, g, d, trial_x, trial_g, best_x, best_g, .. } = workspace;
    let (Some(factor), Some((buffer, _))) = (factor.as_mut(), stack.as_mut()) else {
        unreachable!("prepare sets the factor and the stack");
    };
    // Newton's step is the solve itself: in full precision.
    factor.set_single(false);
    let stack = MemStack::new(buffer);
    let stop = &options.stop;
    let ls = &options.line_search;

    let mut energy = objective.energy_gradient(x, g);
    let mut counts = SecondOrderCounts { evaluations: 1, ..SecondOrderCounts::default() };
    check_start(energy, g)?;
    let initial_energy = energy;
    let mut gnorm = norm2(g);

    let reason = 'solve: {
        if let Some(reason) = initial_stop(stop, g, gnorm) {
            break 'solve reason;
        }
        // Iterations since the factor was computed; forces a refactor when
        // it reaches `reuse_factorization_every`.
        let mut factor_age = usize::MAX;
        let mut force_steepest = false;
        loop {
            let mut fresh = false;
            let mut steepest = force_steepest;
            if !steepest && (factor_age >= options.reuse_factorization_every || !factor.valid) {
                fresh = true;
                factor_age = 0;
                steepest = !refresh_factor(objective, x, hessian, shifted, factor, stack, par, options, &mut counts)?;
            }
            let mut slope = f64::NAN;
            if !steepest {
                newton_direction(factor, g, d, stack, par);
                slope = dot(g, d);
                steepest = !is_descent(slope, d);
            }
            if steepest {
                slope = steepest_descent(d, g, gnorm);
            }
            let (result, from_best) =
                second_order_search(objective, x, d, trial_x, trial_g, best_x, best_g, energy, slope, steepest, ls);
            counts.evaluations += result.evaluations;

            let Some(from_best) = from_best else {
                if steepest {
                    break 'solve StopReason::LineSearchFailed;
                }
                if fresh {
                    force_steepest = true;
                } else {
                    // A stale factor: refresh it before giving up on Newton.
                    factor_age = usize::MAX;
                }
                continue;
            };
            if steepest {
                counts.steepest_descent_steps += 1;
            }
            force_steepest = false;
            factor_age = factor_age.saturating_add(1);
            let (new_x, new_g): (&[f64], &[f64]) = if from_best { (best_x, best_g) } else { (trial_x, trial_g) };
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifts_start_at_the_floor_and_grow_tenfold() {
        let o = NewtonOptions::default();
        assert_eq!(o.shift(0), 1e-12);
        assert_eq!(o.shift(1), 1e-8);
        assert!((o.shift(3) - 1e-6).abs() < 1e-20);
        let o = NewtonOptions { regularization_floor: 1e-3, ..NewtonOptions::default() };
        assert_eq!(o.shift(2), 1e-3);
    }
}
