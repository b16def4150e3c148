//! What a solve returns: the outcome [`Report`] or a [`SolverError`].

use crate::Method;

/// Why [`minimize`](fn@crate::minimize) stopped. Only genuine misuse is an
/// error ([`SolverError`]); every way an iteration can end is a reason.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// `|E_k − E_{k−1}| ≤ rel_energy_change · max(|E_k|, energy_scale)`.
    EnergyChange,
    /// The largest gradient-block norm fell to `max_force` or below.
    MaxForce,
    /// `‖g‖₂ ≤ gradient_norm`, or the gradient became exactly zero.
    GradientNorm,
    /// `max_iterations` accepted iterations were done without converging.
    IterationCap,
    /// No trial point along a steepest-descent direction lowered the energy
    /// (typically an inconsistent gradient, or a point already at the limit
    /// of floating-point resolution). `x` holds the best point found.
    LineSearchFailed,
    /// The starting point already met the force or gradient tolerance (or
    /// had an exactly zero gradient); `x` is untouched, 0 iterations.
    AlreadyConverged,
}

impl StopReason {
    /// `true` for the reasons that mean a tolerance was met
    /// (everything except [`IterationCap`](Self::IterationCap) and
    /// [`LineSearchFailed`](Self::LineSearchFailed)).
    pub fn is_converged(self) -> bool {
        !matches!(self, Self::IterationCap | Self::LineSearchFailed)
    }
}

/// Outcome of a solve; `x` has been overwritten with the final point, whose
/// energy and gradient statistics are recorded here.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The method that ran.
    pub method: Method,
    /// Why it stopped.
    pub reason: StopReason,
    /// Accepted iterations (line searches that moved `x`).
    pub iterations: usize,
    /// Calls of the energy closure, the initial one included; each call is
    /// one energy+gradient evaluation.
    pub evaluations: usize,
    /// Energy at the starting point.
    pub initial_energy: f64,
    /// Energy at the final point.
    pub energy: f64,
    /// Largest gradient-block norm (`block_size` entries per block; a
    /// trailing partial block counts) at the final point.
    pub max_force: f64,
    /// Euclidean norm of the gradient at the final point.
    pub gradient_norm: f64,
}

/// Misuse that prevents a solve from starting.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// A vector's length is not a whole number of blocks
    /// (returned by [`max_block_norm`](crate::max_block_norm)).
    #[error("length {len} is not a multiple of the block size {block_size}")]
    DimensionMismatch {
        /// Length of the vector.
        len: usize,
        /// Requested block size.
        block_size: usize,
    },
    /// The energy or gradient at the starting point is NaN or infinite.
    /// (Non-finite values at trial points inside a line search are not
    /// errors: they shorten the step.)
    #[error("non-finite {what} at evaluation {evaluation}")]
    NonFinite {
        /// 1-based index of the offending closure call.
        evaluation: usize,
        /// `"energy"` or `"gradient"`.
        what: &'static str,
    },
    /// An option is out of range; the message names it.
    #[error("invalid solver options: {0}")]
    InvalidOptions(String),
}
