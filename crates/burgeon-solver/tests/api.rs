//! Options validation, errors, evaluation counting and workspace reuse.

use std::cell::Cell;

use crate::common::{METHODS, Quadratic, rosenbrock, rosenbrock_start};
use burgeon_solver::{
    LineSearchOptions, Method, Options, Report, SolverError, StopCriteria, StopReason, Workspace, max_block_norm,
    minimize,
};

#[test]
fn documented_defaults() {
    let o = Options::default();
    assert_eq!(o.method, Method::Lbfgs);
    assert_eq!(Method::default(), Method::Lbfgs);
    assert_eq!((o.lbfgs_memory, o.ncg_restart_every), (8, 50));
    let s = StopCriteria::default();
    assert_eq!(s.max_iterations, 10_000);
    assert_eq!((s.rel_energy_change, s.energy_scale), (1e-10, 1e-12));
    assert_eq!((s.max_force, s.block_size, s.gradient_norm), (0.0, 3, 0.0));
    let l = LineSearchOptions::default();
    assert_eq!((l.c1, l.c2, l.max_evaluations, l.initial_step), (1e-4, 0.1, 20, 1.0));
    assert_eq!(l.max_step, f64::INFINITY);
    assert_eq!(LineSearchOptions::for_method(Method::Ncg), l);
    assert_eq!(LineSearchOptions::for_method(Method::Lbfgs).c2, 0.9);
    assert_eq!(Options::with_method(Method::Ncg).method, Method::Ncg);
    assert!(o.validate(10).is_ok(), "default block size need not divide n when max_force is off");
}

#[test]
fn invalid_options_are_rejected_with_a_named_field() {
    type Edit = fn(&mut Options);
    let cases: Vec<(&str, Edit)> = vec![
        ("c1", |o| o.line_search.c1 = 0.0),
        ("c1", |o| o.line_search.c1 = 0.2), // > c2 = 0.1
        ("c2", |o| o.line_search.c2 = 1.0),
        ("c1", |o| o.line_search.c1 = f64::NAN),
        ("max_evaluations", |o| o.line_search.max_evaluations = 0),
        ("initial_step", |o| o.line_search.initial_step = 0.0),
        ("initial_step", |o| o.line_search.initial_step = f64::INFINITY),
        ("max_step", |o| o.line_search.max_step = 0.5),
        ("max_step", |o| o.line_search.max_step = f64::NAN),
        ("rel_energy_change", |o| o.stop.rel_energy_change = -1.0),
        ("energy_scale", |o| o.stop.energy_scale = f64::NAN),
        ("max_force", |o| o.stop.max_force = -1e-3),
        ("gradient_norm", |o| o.stop.gradient_norm = f64::INFINITY),
        ("block_size", |o| o.stop.block_size = 0),
        ("block_size", |o| {
            o.stop.max_force = 1e-3;
            o.stop.block_size = 4; // does not divide 6
        }),
        ("lbfgs_memory", |o| o.lbfgs_memory = 0),
    ];
    for (field, edit) in cases {
        let mut options = Options::default();
        edit(&mut options);
        let calls = Cell::new(0);
        let mut x = vec![0.0; 6];
        let err = minimize(
            &mut x,
            |x, g| {
                calls.set(calls.get() + 1);
                rosenbrock(x, g)
            },
            &options,
            &mut Workspace::new(),
        )
        .expect_err("expected an error");
        match &err {
            SolverError::InvalidOptions(msg) => {
                assert!(msg.contains(field), "message {msg:?} does not name {field}");
            }
            other => panic!("expected InvalidOptions for {field}, got {other:?}"),
        }
        assert_eq!(calls.get(), 0, "f must not be called with invalid options");
        assert!(err.to_string().starts_with("invalid solver options"));
    }
}

#[test]
fn non_finite_start_is_an_error() {
    let mut x = vec![f64::NAN, 1.0];
    let err = minimize(&mut x, rosenbrock, &Options::default(), &mut Workspace::new()).expect_err("expected an error");
    assert_eq!(err, SolverError::NonFinite { evaluation: 1, what: "energy" });

    let mut x = vec![0.0, 1.0];
    let err = minimize(
        &mut x,
        |_x, g| {
            g[0] = f64::INFINITY;
            g[1] = 0.0;
            1.0
        },
        &Options::default(),
        &mut Workspace::new(),
    )
    .expect_err("expected an error");
    assert_eq!(err, SolverError::NonFinite { evaluation: 1, what: "gradient" });
    assert_eq!(err.to_string(), "non-finite gradient at evaluation 1");
}

#[test]
fn evaluations_equal_closure_calls() {
    let q = Quadratic::rotated(20, 1e3, 9);
    for method in METHODS {
        for max_evaluations in [1, 3, 20] {
            let calls = Cell::new(0_usize);
            let mut options = Options::with_method(method);
            options.line_search.max_evaluations = max_evaluations;
            options.stop.max_iterations = 500;
            let mut x = rosenbrock_start(8);
            let report = minimize(
                &mut x,
                |x, g| {
                    calls.set(calls.get() + 1);
                    rosenbrock(x, g)
                },
                &options,
                &mut Workspace::new(),
            )
            .expect("solve failed");
            assert_eq!(report.evaluations, calls.get(), "{method:?} {max_evaluations}");
            assert!(report.evaluations > report.iterations);

            calls.set(0);
            let mut x = vec![0.0; 20];
            let report = minimize(
                &mut x,
                |x, g| {
                    calls.set(calls.get() + 1);
                    q.eval(x, g)
                },
                &options,
                &mut Workspace::new(),
            )
            .expect("solve failed");
            assert_eq!(report.evaluations, calls.get());
        }
    }
}

#[test]
fn closure_always_sees_full_length_slices() {
    let mut x = rosenbrock_start(7);
    minimize(
        &mut x,
        |x, g| {
            assert_eq!((x.len(), g.len()), (7, 7));
            rosenbrock(x, g)
        },
        &Options::default(),
        &mut Workspace::new(),
    )
    .expect("solve failed");
}

fn solve(n: usize, method: Method, memory: usize, workspace: &mut Workspace) -> (Report, Vec<f64>) {
    let mut options = Options::with_method(method);
    options.lbfgs_memory = memory;
    let mut x = rosenbrock_start(n);
    let report = minimize(&mut x, rosenbrock, &options, workspace).expect("solve failed");
    (report, x)
}

#[test]
fn one_workspace_serves_solves_of_different_dimensions() {
    let mut shared = Workspace::new();
    assert_eq!(shared.dimension(), 0);
    let sequence = [
        (10, Method::Lbfgs, 8),
        (3, Method::Ncg, 8),
        (50, Method::Lbfgs, 3),
        (4, Method::Lbfgs, 12),
        (10, Method::Lbfgs, 8),
    ];
    for (n, method, memory) in sequence {
        let reused = solve(n, method, memory, &mut shared);
        assert_eq!(shared.dimension(), n);
        let fresh = solve(n, method, memory, &mut Workspace::new());
        assert_eq!(reused, fresh, "n = {n}, {method:?}, m = {memory}");
        assert!(reused.1.iter().all(|v| (v - 1.0).abs() < 1e-6));
    }
    let presized = solve(50, Method::Lbfgs, 8, &mut Workspace::with_capacity(50, 8));
    assert_eq!(presized, solve(50, Method::Lbfgs, 8, &mut Workspace::new()));
}

#[test]
fn max_block_norm_helper() {
    assert_eq!(max_block_norm(&[3.0, 4.0, 0.0, 1.0, 1.0, 1.0], 3), Ok(5.0));
    assert_eq!(max_block_norm(&[], 3), Ok(0.0));
    assert_eq!(max_block_norm(&[-7.0, 2.0], 1), Ok(7.0));
    let err = max_block_norm(&[1.0; 5], 3).expect_err("expected an error");
    assert_eq!(err, SolverError::DimensionMismatch { len: 5, block_size: 3 });
    assert_eq!(err.to_string(), "length 5 is not a multiple of the block size 3");
    assert!(max_block_norm(&[1.0], 0).is_err());
}

#[test]
fn stop_reason_classification() {
    use StopReason::*;
    for r in [EnergyChange, MaxForce, GradientNorm, AlreadyConverged] {
        assert!(r.is_converged());
    }
    for r in [IterationCap, LineSearchFailed] {
        assert!(!r.is_converged());
    }
}
