//! The integration tests of `burgeon-solver`, one test binary for the crate (one link instead of one per file; the
//! tests of every file share the harness's threads). Each file is a module named after it: run one file's tests
//! with `cargo test -p burgeon-solver --test solver <file>::`.

mod api;
mod common;
mod convergence;
mod line_search;
mod newton;
mod newton_precond;
mod step_bound;
mod stopping;
