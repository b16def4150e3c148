//! Convergence of both methods on standard test problems.

use crate::common::{METHODS, Quadratic, gradient_options, rosenbrock, rosenbrock_start};
use burgeon_solver::{LineSearchOptions, Method, Options, Report, StopReason, Workspace, minimize};

fn max_error_from_one(x: &[f64]) -> f64 {
    x.iter().fold(0.0_f64, |m, v| m.max((v - 1.0).abs()))
}

/// The report must describe the returned `x` exactly: re-evaluating gives
/// bit-identical energy and gradient norm (checks that the accepted trial's
/// cached gradient is the one reported).
fn assert_report_matches_x(report: &Report, x: &[f64], f: impl Fn(&[f64], &mut [f64]) -> f64) {
    let mut g = vec![0.0; x.len()];
    let e = f(x, &mut g);
    assert_eq!(report.energy, e, "reported energy is not E(x)");
    let gnorm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    approx::assert_relative_eq!(report.gradient_norm, gnorm, max_relative = 1e-12);
}

fn assert_tolerance_reason(report: &Report) {
    assert!(
        matches!(report.reason, StopReason::EnergyChange | StopReason::GradientNorm | StopReason::MaxForce),
        "unexpected stop: {report:?}"
    );
}

#[test]
fn rosenbrock_2d_from_standard_start() {
    for method in METHODS {
        let mut x = vec![-1.2, 1.0];
        let mut options = Options::with_method(method);
        options.stop.gradient_norm = 1e-9;
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert_tolerance_reason(&report);
        assert!(max_error_from_one(&x) < 1e-6, "{method:?}: x = {x:?}");
        assert!(report.iterations < 200, "{method:?}: {report:?}");
        approx::assert_relative_eq!(report.initial_energy, 24.2, max_relative = 1e-12);
        assert_report_matches_x(&report, &x, rosenbrock);
    }
}

#[test]
fn rosenbrock_10d_with_default_stopping() {
    for method in METHODS {
        let mut x = rosenbrock_start(10);
        let report =
            minimize(&mut x, rosenbrock, &Options::with_method(method), &mut Workspace::new()).expect("solve failed");
        assert_tolerance_reason(&report);
        assert!(max_error_from_one(&x) < 1e-6, "{method:?}: x = {x:?}");
        assert!(report.energy < 1e-12);
        assert_report_matches_x(&report, &x, rosenbrock);
    }
}

#[test]
fn rosenbrock_10d_with_gradient_stopping_and_tuned_line_search() {
    for method in METHODS {
        let mut x = rosenbrock_start(10);
        let mut options = Options::with_method(method);
        options.line_search = LineSearchOptions::for_method(method);
        options.stop.gradient_norm = 1e-9;
        options.stop.rel_energy_change = 0.0;
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::GradientNorm, "{report:?}");
        assert!(report.gradient_norm <= 1e-9);
        assert!(max_error_from_one(&x) < 1e-6, "{method:?}: x = {x:?}");
        assert_report_matches_x(&report, &x, rosenbrock);
    }
}

#[test]
fn lbfgs_with_loose_curvature_needs_fewer_evaluations() {
    let run = |line_search: LineSearchOptions| {
        let mut x = rosenbrock_start(10);
        let mut options = Options::with_method(Method::Lbfgs);
        options.line_search = line_search;
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert!(max_error_from_one(&x) < 1e-6);
        report.evaluations
    };
    let tight = run(LineSearchOptions::default());
    let loose = run(LineSearchOptions::for_method(Method::Lbfgs));
    assert!(loose < tight, "c2 = 0.9: {loose} evaluations, c2 = 0.1: {tight}");
}

fn solve_quadratic(q: &Quadratic, options: &Options) -> (Report, Vec<f64>) {
    let mut x = vec![0.0; q.n];
    let report = minimize(&mut x, |x, g| q.eval(x, g), options, &mut Workspace::new()).expect("solve failed");
    (report, x)
}

#[test]
fn diagonal_quadratic_condition_1e4() {
    let q = Quadratic::diagonal(100, 1e4, 11);
    for method in METHODS {
        let options = gradient_options(method, 1e-7);
        let (report, x) = solve_quadratic(&q, &options);
        assert_eq!(report.reason, StopReason::GradientNorm, "{method:?}: {report:?}");
        assert!(q.relative_error(&x) < 1e-6, "{method:?}: {}", q.relative_error(&x));
        assert_report_matches_x(&report, &x, |x, g| q.eval(x, g));
    }
}

#[test]
fn diagonal_quadratic_condition_1e6() {
    let q = Quadratic::diagonal(100, 1e6, 12);
    for method in METHODS {
        let mut options = gradient_options(method, 1e-7);
        options.stop.max_iterations = 100_000;
        // Restarting every 50 iterations throws away the Krylov information
        // this conditioning needs; restart only on loss of descent.
        options.ncg_restart_every = usize::MAX;
        let (report, x) = solve_quadratic(&q, &options);
        assert_eq!(report.reason, StopReason::GradientNorm, "{method:?}: {report:?}");
        assert!(q.relative_error(&x) < 1e-6, "{method:?}: {}", q.relative_error(&x));
    }
}

#[test]
fn rotated_dense_quadratic_condition_1e4() {
    let q = Quadratic::rotated(100, 1e4, 13);
    // The rotation really mixes coordinates.
    let off_diagonal = (0..q.n)
        .flat_map(|i| (0..q.n).filter(move |&j| j != i).map(move |j| (i, j)))
        .map(|(i, j)| q.a[i * q.n + j].abs())
        .fold(0.0_f64, f64::max);
    assert!(off_diagonal > 10.0);
    for method in METHODS {
        let options = gradient_options(method, 1e-7);
        let (report, x) = solve_quadratic(&q, &options);
        assert_eq!(report.reason, StopReason::GradientNorm, "{method:?}: {report:?}");
        assert!(q.relative_error(&x) < 1e-6, "{method:?}: {}", q.relative_error(&x));
        assert_report_matches_x(&report, &x, |x, g| q.eval(x, g));
    }
}

#[test]
fn ncg_on_a_quadratic_converges_in_order_n_iterations() {
    for (seed, q) in [
        (21, Quadratic::diagonal(100, 100.0, 21)),
        (22, Quadratic::rotated(100, 100.0, 22)),
        (23, Quadratic::rotated(50, 100.0, 23)),
    ] {
        let mut options = gradient_options(Method::Ncg, 1e-8);
        options.ncg_restart_every = 0; // every n
        let (report, x) = solve_quadratic(&q, &options);
        assert_eq!(report.reason, StopReason::GradientNorm, "seed {seed}: {report:?}");
        assert!(report.iterations <= 3 * q.n, "seed {seed}: {} iterations for n = {}", report.iterations, q.n);
        assert!(q.relative_error(&x) < 1e-6);
    }
}

#[test]
fn small_evaluation_budget_still_decreases_and_reports_consistently() {
    // With 4 evaluations per line search many searches end on the
    // "lower energy but not Wolfe" fallback.
    for method in METHODS {
        let mut x = rosenbrock_start(10);
        let mut options = Options::with_method(method);
        options.line_search.max_evaluations = 4;
        options.stop.max_iterations = 5_000;
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert!(report.energy < report.initial_energy * 1e-6, "{method:?}: {report:?}");
        assert_report_matches_x(&report, &x, rosenbrock);
    }
}
