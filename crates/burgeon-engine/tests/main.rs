//! The integration tests of `burgeon-engine`, one test binary for the crate (one link instead of one per file; the
//! tests of every file share the harness's threads). Each file is a module named after it: run one file's tests
//! with `cargo test -p burgeon-engine --test engine <file>::`.

mod attach;
mod common;
mod contact;
mod determinism;
mod energy;
mod gallery;
mod growth_remesh;
mod hessian;
mod hot_surface;
mod paint;
mod physics;
mod procedural;
mod render_spec;
mod scene;
mod session;
mod tools;
