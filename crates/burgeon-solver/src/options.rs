//! Solver configuration: method choice, stopping rules and line-search
//! parameters, plus their validation.

use crate::SolverError;

/// Which minimiser [`minimize`](fn@crate::minimize) runs.
///
/// Both methods need only energies and gradients, use `O(n)` memory
/// (`O(m n)` for L-BFGS) and share the same strong-Wolfe line search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Nonlinear conjugate gradient, Polak–Ribière+ variant:
    /// `β = max(0, g_{k+1}·(g_{k+1} − g_k) / g_k·g_k)`, with periodic restarts
    /// to steepest descent. This is the "classical Conjugate Gradient
    /// Optimization" of Combaz & Neyret 2006, §3.3.
    Ncg,
    /// Limited-memory BFGS (two-loop recursion, initial Hessian scaling
    /// `γ = s·y / y·y`). Usually needs fewer evaluations than [`Method::Ncg`]
    /// on stiff problems; the default.
    #[default]
    Lbfgs,
}

/// Parameters of the strong-Wolfe line search
/// ([`strong_wolfe`](crate::strong_wolfe)).
///
/// A trial step length `α` along the direction `d` is accepted when, with
/// `φ(α) = E(x + α d)`,
///
/// * sufficient decrease: `φ(α) ≤ φ(0) + c1 α φ'(0)`, and
/// * strong curvature: `|φ'(α)| ≤ c2 |φ'(0)|`.
#[derive(Clone, Debug, PartialEq)]
pub struct LineSearchOptions {
    /// Sufficient-decrease (Armijo) constant, `0 < c1 < c2`. Default `1e-4`.
    pub c1: f64,
    /// Curvature constant, `c1 < c2 < 1`. Default `0.1`: a fairly exact line
    /// search, which nonlinear CG needs (Polak–Ribière+ is only guaranteed
    /// to produce descent directions for `c2 < 1/2`). L-BFGS needs about
    /// half the evaluations with the looser `0.9`
    /// ([`LineSearchOptions::for_method`]).
    pub c2: f64,
    /// Maximum number of energy+gradient evaluations per line search,
    /// `≥ 1`. Default `20`. When exhausted, the lowest-energy trial point is
    /// accepted if it decreased the energy (see
    /// [`LineSearchStatus::Decrease`](crate::LineSearchStatus::Decrease)).
    pub max_evaluations: usize,
    /// Length of the very first trial step, in `x` units: on the first
    /// iteration (and after an L-BFGS memory reset) the trial step moves
    /// the component that moves most by exactly `initial_step`, i.e.
    /// `α0 = initial_step / ‖d‖∞`. Must be finite and `> 0`. Default `1.0`.
    pub initial_step: f64,
    /// Largest step the line search may take, in `x` units (largest change
    /// of any single component, `α ‖d‖∞ ≤ max_step`). Must be `> 0` and
    /// `≥ initial_step`; may be `f64::INFINITY`. Default `f64::INFINITY`
    /// (no cap; overflowing trial points are treated as "too long").
    pub max_step: f64,
}

impl LineSearchOptions {
    /// The defaults, with `c2` suited to `method`: `0.1` for
    /// [`Method::Ncg`] (as [`Default`]) and `0.9` for [`Method::Lbfgs`],
    /// whose unit trial step then is usually accepted at once — about half
    /// the evaluations of `c2 = 0.1` on the problems in this crate's tests.
    pub fn for_method(method: Method) -> Self {
        match method {
            Method::Ncg => Self::default(),
            Method::Lbfgs => Self { c2: 0.9, ..Self::default() },
        }
    }
}

impl Default for LineSearchOptions {
    fn default() -> Self {
        Self { c1: 1e-4, c2: 0.1, max_evaluations: 20, initial_step: 1.0, max_step: f64::INFINITY }
    }
}

/// When to stop iterating. Every test is evaluated after each accepted
/// iteration; the force and gradient tests also at the starting point
/// (giving [`StopReason::AlreadyConverged`](crate::StopReason::AlreadyConverged)).
///
/// Tests are checked in the order max force, gradient norm, energy change,
/// iteration cap; the first one met is reported.
#[derive(Clone, Debug, PartialEq)]
pub struct StopCriteria {
    /// Maximum number of accepted iterations (line searches that moved `x`).
    /// `0` returns right after the initial evaluation. Default `10_000`.
    pub max_iterations: usize,
    /// Relative energy-change tolerance, the paper's "difference between the
    /// energies in two consecutive steps": stop when
    /// `|E_k − E_{k−1}| ≤ rel_energy_change · max(|E_k|, energy_scale)`.
    /// Must be finite and `≥ 0`; `0` only stops on an exactly repeated
    /// energy. Default `1e-10`.
    pub rel_energy_change: f64,
    /// Absolute floor of the relative energy test, so that problems whose
    /// minimum energy is `≈ 0` can still converge on it. Must be finite and
    /// `≥ 0`. Default `1e-12`.
    pub energy_scale: f64,
    /// Force tolerance, the paper's "maximum stress along the surface": stop
    /// when `max_b ‖g_b‖₂ ≤ max_force`, the largest Euclidean norm of a
    /// gradient block of [`block_size`](Self::block_size) entries (the force
    /// on one node). Must be finite and `≥ 0`; `0` disables. Default `0`.
    pub max_force: f64,
    /// Number of consecutive gradient entries forming one block for
    /// [`max_force`](Self::max_force) (3 for xyz per vertex). Must be `≥ 1`,
    /// and divide the dimension when `max_force > 0`. Default `3`.
    pub block_size: usize,
    /// Gradient-norm tolerance: stop when `‖g‖₂ ≤ gradient_norm`. Must be
    /// finite and `≥ 0`; `0` disables. Default `0`.
    pub gradient_norm: f64,
}

impl Default for StopCriteria {
    fn default() -> Self {
        Self {
            max_iterations: 10_000,
            rel_energy_change: 1e-10,
            energy_scale: 1e-12,
            max_force: 0.0,
            block_size: 3,
            gradient_norm: 0.0,
        }
    }
}

/// Everything [`minimize`](fn@crate::minimize) needs to know besides the
/// problem itself.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Which minimiser. Default [`Method::Lbfgs`].
    pub method: Method,
    /// Stopping rules. Default [`StopCriteria::default`].
    pub stop: StopCriteria,
    /// Line-search parameters. Default [`LineSearchOptions::default`].
    pub line_search: LineSearchOptions,
    /// Number of `(s, y)` correction pairs L-BFGS keeps, `≥ 1`. Default `8`
    /// (see [`Options::default`]).
    pub lbfgs_memory: usize,
    /// Nonlinear CG restarts to steepest descent every this many iterations
    /// (`0` means every `n` iterations, `n` the dimension), in addition to
    /// restarting whenever the CG direction is not a descent direction.
    /// Default `50`.
    pub ncg_restart_every: usize,
}

impl Options {
    /// Defaults with the given method.
    pub fn with_method(method: Method) -> Self {
        Self { method, ..Self::default() }
    }

    /// Checks every parameter for a problem of dimension `dimension`;
    /// [`minimize`](fn@crate::minimize) calls this first.
    ///
    /// # Errors
    /// [`SolverError::InvalidOptions`] naming the first offending field.
    pub fn validate(&self, dimension: usize) -> Result<(), SolverError> {
        let ls = &self.line_search;
        let st = &self.stop;
        let invalid = |msg: String| Err(SolverError::InvalidOptions(msg));
        if !(ls.c1 > 0.0 && ls.c1 < ls.c2 && ls.c2 < 1.0) {
            return invalid(format!(
                "line search constants must satisfy 0 < c1 < c2 < 1 (got c1 = {}, c2 = {})",
                ls.c1, ls.c2
            ));
        }
        if ls.max_evaluations == 0 {
            return invalid("line_search.max_evaluations must be at least 1".into());
        }
        if !(ls.initial_step.is_finite() && ls.initial_step > 0.0) {
            return invalid(format!("line_search.initial_step must be finite and > 0 (got {})", ls.initial_step));
        }
        if ls.max_step.is_nan() || ls.max_step < ls.initial_step {
            return invalid(format!(
                "line_search.max_step must be >= initial_step (got max_step = {}, initial_step = {})",
                ls.max_step, ls.initial_step
            ));
        }
        for (name, value) in [
            ("stop.rel_energy_change", st.rel_energy_change),
            ("stop.energy_scale", st.energy_scale),
            ("stop.max_force", st.max_force),
            ("stop.gradient_norm", st.gradient_norm),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return invalid(format!("{name} must be finite and >= 0 (got {value})"));
            }
        }
        if st.block_size == 0 {
            return invalid("stop.block_size must be at least 1".into());
        }
        if st.max_force > 0.0 && !dimension.is_multiple_of(st.block_size) {
            return invalid(format!(
                "stop.block_size = {} does not divide the dimension {dimension} (needed by stop.max_force)",
                st.block_size
            ));
        }
        if self.lbfgs_memory == 0 {
            return invalid("lbfgs_memory must be at least 1".into());
        }
        Ok(())
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            method: Method::default(),
            stop: StopCriteria::default(),
            line_search: LineSearchOptions::default(),
            lbfgs_memory: 8,
            ncg_restart_every: 50,
        }
    }
}
