//! The integration tests of `burgeon-mesh`, one test binary for the crate (one link instead of one per file; the
//! tests of every file share the harness's threads). Each file is a module named after it: run one file's tests
//! with `cargo test -p burgeon-mesh --test mesh <file>::`.

mod common;
mod construction;
mod geometry;
mod io_glb;
mod io_gltf_validator;
mod io_obj;
mod io_ply;
mod io_roundtrip;
mod io_triangulate;
mod ops_random;
mod ops_refused;
mod shapes;
mod transfer;
