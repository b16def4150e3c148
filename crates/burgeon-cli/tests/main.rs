//! The integration tests of `burgeon-cli`, one test binary for the crate (one link instead of one per file; the
//! tests of every file share the harness's threads). Each file is a module named after it: run one file's tests
//! with `cargo test -p burgeon-cli --test cli <file>::`.

mod cli;
mod render;
