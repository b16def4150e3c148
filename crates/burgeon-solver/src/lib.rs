//! Mesh-agnostic unconstrained minimisers for Burgeon's relaxation step.
//!
//! Combaz & Neyret 2006, *Semi-interactive morphogenesis*, §3.3: after each
//! growth step the surface is relaxed by minimising its elastic energy —
//! "we solve the energy minimization using a classical Conjugate Gradient
//! Optimization ... We stop the optimization when the difference between
//! the energies in two consecutive steps or the maximum stress along the
//! surface are below a small threshold."
//!
//! # Design
//!
//! The optimiser knows nothing about meshes. A problem is a point
//! `x: &mut [f64]` (for a mesh: vertex positions, xyz interleaved) and a
//! closure `f(x, grad) -> energy` that returns the energy and writes its
//! gradient, both computed in one call because they share almost all of
//! their work. [`minimize`](fn@minimize) updates `x` in place.
//!
//! * Methods ([`Method`]): nonlinear conjugate gradient (Polak–Ribière+, the
//!   paper's choice) and L-BFGS (the default), both driven by a strong-Wolfe
//!   line search ([`strong_wolfe`], Nocedal & Wright Algorithms 3.5/3.6).
//! * Stopping ([`StopCriteria`]): the paper's two tests — relative change of
//!   energy between consecutive iterations, and the largest per-node force
//!   (gradient block norm, `block_size = 3` for xyz) — plus a gradient-norm
//!   test and an iteration cap. [`Report::reason`] says which one fired.
//! * No allocation per iteration: every vector lives in a reusable
//!   [`Workspace`].
//! * Robustness: a non-finite energy or gradient at a trial point only
//!   shortens the step; a line search that cannot meet the Wolfe conditions
//!   still accepts any decrease it found; only misuse (bad options, a
//!   non-finite starting point) is an error ([`SolverError`]).
//!
//! ```
//! use burgeon_solver::{Method, Options, StopReason, Workspace, minimize};
//!
//! // E(x) = Σ (i+1) (x_i − 1)²
//! let mut x = vec![0.0; 6];
//! let mut options = Options::with_method(Method::Ncg);
//! options.stop.gradient_norm = 1e-10;
//! let report = minimize(
//!     &mut x,
//!     |x, g| {
//!         let mut e = 0.0;
//!         for (i, (xi, gi)) in x.iter().zip(g.iter_mut()).enumerate() {
//!             let w = (i + 1) as f64;
//!             e += w * (xi - 1.0) * (xi - 1.0);
//!             *gi = 2.0 * w * (xi - 1.0);
//!         }
//!         e
//!     },
//!     &options,
//!     &mut Workspace::new(),
//! )?;
//! assert!(report.reason.is_converged());
//! assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-9));
//! # Ok::<(), burgeon_solver::SolverError>(())
//! ```

mod common;
mod line_search;
mod minimize;
mod newton;
mod options;
mod ordering;
mod precond;
mod report;
mod sparse;
mod trisolve;
mod vector;
mod workspace;

pub use line_search::{LineFunction, LineSearchResult, LineSearchStatus, strong_wolfe};
pub use minimize::{minimize, minimize_bounded};
pub use newton::{NewtonOptions, NewtonReport, NewtonWorkspace, SecondOrderObjective, minimize_newton};
pub use options::{LineSearchOptions, Method, Options, StopCriteria};
pub use precond::{PreconditionedLbfgsOptions, minimize_lbfgs_preconditioned};
pub use report::{Report, SolverError, StopReason};
pub use sparse::SparsePattern;
pub use workspace::Workspace;

/// Largest Euclidean norm over consecutive blocks of `block_size` entries —
/// the per-node force used by [`StopCriteria::max_force`] when applied to a
/// gradient. `0` for an empty slice.
///
/// # Errors
/// [`SolverError::DimensionMismatch`] if `block_size` is `0` or does not
/// divide `values.len()`.
pub fn max_block_norm(values: &[f64], block_size: usize) -> Result<f64, SolverError> {
    if block_size == 0 || !values.len().is_multiple_of(block_size) {
        return Err(SolverError::DimensionMismatch { len: values.len(), block_size });
    }
    Ok(vector::max_block_norm_unchecked(values, block_size))
}
