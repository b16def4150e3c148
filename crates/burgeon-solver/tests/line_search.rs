//! The strong-Wolfe line search, driven directly on 1-D functions and
//! through `minimize`.

use std::cell::Cell;

use crate::common::{METHODS, Quadratic, rosenbrock, rosenbrock_start};
use burgeon_solver::{
    LineFunction, LineSearchOptions, LineSearchResult, LineSearchStatus, Options, StopReason, Workspace, minimize,
    strong_wolfe,
};

fn assert_strong_wolfe(r: &LineSearchResult, phi0: f64, dphi0: f64, o: &LineSearchOptions) {
    assert_eq!(r.status, LineSearchStatus::StrongWolfe, "{r:?}");
    assert!(r.alpha > 0.0);
    assert!(r.value <= phi0 + o.c1 * r.alpha * dphi0, "sufficient decrease violated: {r:?}");
    assert!(r.derivative.abs() <= o.c2 * dphi0.abs(), "curvature violated: {r:?}");
}

/// Runs the search on `phi`, checking that the reported evaluation count is
/// the number of calls and that the returned value/derivative are those of
/// the returned step.
fn search(phi: impl Fn(f64) -> (f64, f64), initial_step: f64, options: &LineSearchOptions) -> LineSearchResult {
    let calls = Cell::new(0_usize);
    let (phi0, dphi0) = phi(0.0);
    let mut counted = |a: f64| {
        calls.set(calls.get() + 1);
        phi(a)
    };
    let r = strong_wolfe(&mut counted, phi0, dphi0, initial_step, f64::INFINITY, options);
    assert_eq!(r.evaluations, calls.get());
    assert!(r.evaluations <= options.max_evaluations);
    if r.status != LineSearchStatus::NoDecrease {
        assert_eq!((r.value, r.derivative), phi(r.alpha));
    }
    r
}

/// Moré & Thuente (1994) test functions 1–3 and a parabola.
/// A 1-D test function returning `(φ(α), φ'(α))`.
type Phi = Box<dyn Fn(f64) -> (f64, f64)>;

/// An n-D energy closure.
type Energy = Box<dyn Fn(&[f64], &mut [f64]) -> f64>;

fn test_functions() -> Vec<(&'static str, Phi)> {
    vec![
        (
            "-a/(a^2+2)",
            Box::new(|a: f64| {
                let b = 2.0;
                let den = a * a + b;
                (-a / den, (a * a - b) / (den * den))
            }),
        ),
        (
            "(a+0.004)^5 - 2(a+0.004)^4",
            Box::new(|a: f64| {
                let t = a + 0.004;
                (t.powi(5) - 2.0 * t.powi(4), 5.0 * t.powi(4) - 8.0 * t.powi(3))
            }),
        ),
        (
            "wiggly phi0",
            Box::new(|a: f64| {
                // φ(α) = φ0(α) + 2(1 − β)/(lπ) sin(lπα/2), β = 0.01, l = 39.
                let (b, l) = (0.01, 39.0);
                let pi = std::f64::consts::PI;
                let (p0, dp0) = if a <= 1.0 - b {
                    (1.0 - a, -1.0)
                } else if a >= 1.0 + b {
                    (a - 1.0, 1.0)
                } else {
                    ((a - 1.0).powi(2) / (2.0 * b) + b / 2.0, (a - 1.0) / b)
                };
                let w = l * pi / 2.0;
                (p0 + 2.0 * (1.0 - b) / (l * pi) * (w * a).sin(), dp0 + (1.0 - b) * (w * a).cos())
            }),
        ),
        ("(a-2)^2", Box::new(|a: f64| ((a - 2.0).powi(2), 2.0 * (a - 2.0)))),
    ]
}

#[test]
fn strong_wolfe_holds_on_more_thuente_functions_from_many_starts() {
    for c2 in [0.1, 0.9] {
        let options = LineSearchOptions { c2, ..LineSearchOptions::default() };
        for (name, phi) in test_functions() {
            let (phi0, dphi0) = phi(0.0);
            for initial_step in [1e-3, 1e-1, 1.0, 10.0, 1e3] {
                let r = search(&phi, initial_step, &options);
                assert_strong_wolfe(&r, phi0, dphi0, &options);
                // Function 2 has |φ'(0)| ≈ 5e-7, so c2 = 0.1 pins α to ~1e-9
                // and costs the most evaluations (16 from α0 = 1e-3).
                assert!(r.evaluations <= 16, "{name} from {initial_step}: {} evaluations", r.evaluations);
            }
        }
    }
}

#[test]
fn cubic_interpolation_is_exact_on_a_parabola() {
    // Overshooting trial at 10: φ(10) > φ(0), so zoom interpolates between
    // 0 and 10, and the cubic through a parabola's data is the parabola.
    let options = LineSearchOptions { c2: 1e-3, ..LineSearchOptions::default() };
    let r = search(|a| ((a - 2.0).powi(2), 2.0 * (a - 2.0)), 10.0, &options);
    assert_eq!(r.status, LineSearchStatus::StrongWolfe);
    assert_eq!(r.evaluations, 2);
    approx::assert_relative_eq!(r.alpha, 2.0, max_relative = 1e-12);
}

#[test]
fn first_trial_is_accepted_when_it_already_satisfies_wolfe() {
    let r = search(|a| ((a - 2.0).powi(2), 2.0 * (a - 2.0)), 2.1, &LineSearchOptions::default());
    assert_eq!((r.status, r.evaluations, r.alpha), (LineSearchStatus::StrongWolfe, 1, 2.1));
}

#[test]
fn short_first_trial_extrapolates() {
    let options = LineSearchOptions::default();
    let phi = |a: f64| ((a - 100.0).powi(2), 2.0 * (a - 100.0));
    let r = search(phi, 1e-3, &options);
    let (phi0, dphi0) = phi(0.0);
    assert_strong_wolfe(&r, phi0, dphi0, &options);
    assert!(r.alpha > 50.0);
}

#[test]
fn max_step_caps_the_step() {
    let phi = |a: f64| ((a - 100.0).powi(2), 2.0 * (a - 100.0));
    let mut f = phi;
    let r = strong_wolfe(&mut f, 1e4, -200.0, 1.0, 5.0, &LineSearchOptions::default());
    // The cap stops extrapolation before curvature can be met: the best
    // decrease found is returned, at the cap.
    assert_eq!(r.status, LineSearchStatus::Decrease);
    assert_eq!(r.alpha, 5.0);
}

#[test]
fn non_finite_trials_shorten_the_step() {
    // φ(α) = (α − 2)² − ln(3 − α): undefined (NaN) beyond α = 3.
    let phi = |a: f64| ((a - 2.0).powi(2) - (3.0 - a).ln(), 2.0 * (a - 2.0) + 1.0 / (3.0 - a));
    let options = LineSearchOptions::default();
    let (phi0, dphi0) = phi(0.0);
    for initial_step in [5.0, 1e6] {
        let r = search(phi, initial_step, &options);
        assert_strong_wolfe(&r, phi0, dphi0, &options);
        assert!(r.alpha < 3.0);
    }
    // Infinite instead of NaN.
    let r = search(
        |a| {
            if a > 1.0 { (f64::INFINITY, 0.0) } else { (-a, -1.0 + a) }
        },
        4.0,
        &options,
    );
    assert!(matches!(r.status, LineSearchStatus::StrongWolfe | LineSearchStatus::Decrease));
    assert!(r.value < 0.0 && r.alpha <= 1.0);
}

#[test]
fn ascent_direction_returns_no_decrease_without_evaluating() {
    let mut calls = 0;
    let mut phi = |a: f64| {
        calls += 1;
        (a, 1.0)
    };
    let r = strong_wolfe(&mut phi, 0.0, 1.0, 1.0, f64::INFINITY, &LineSearchOptions::default());
    assert_eq!((r.status, r.evaluations, r.alpha), (LineSearchStatus::NoDecrease, 0, 0.0));
    assert_eq!(calls, 0);
}

#[test]
fn inconsistent_slope_gives_no_decrease_within_budget() {
    // The function increases, but its reported slope says it decreases.
    let options = LineSearchOptions::default();
    let r = search(|a| (a * a, -1.0), 1.0, &options);
    assert_eq!(r.status, LineSearchStatus::NoDecrease);
    assert_eq!((r.alpha, r.value), (0.0, 0.0));
    assert!(r.evaluations <= options.max_evaluations);
}

/// Records the point passed to `record_best`.
struct Recorder {
    last: f64,
    best: Option<f64>,
}

impl LineFunction for Recorder {
    fn evaluate(&mut self, alpha: f64) -> (f64, f64) {
        self.last = alpha;
        // Steep descent then a wall: no trial satisfies curvature cheaply.
        ((alpha - 1.0).powi(2) * if alpha > 1.2 { 1e6 } else { 1.0 }, 2.0 * (alpha - 1.0))
    }

    fn record_best(&mut self) {
        self.best = Some(self.last);
    }
}

#[test]
fn exhausted_budget_returns_recorded_best_decrease() {
    let options = LineSearchOptions { max_evaluations: 1, ..LineSearchOptions::default() };
    let mut rec = Recorder { last: f64::NAN, best: None };
    let r = strong_wolfe(&mut rec, 1.0, -2.0, 0.25, f64::INFINITY, &options);
    assert_eq!(r.status, LineSearchStatus::Decrease);
    assert_eq!(r.evaluations, 1);
    assert_eq!(Some(r.alpha), rec.best);
    assert_eq!(r.alpha, 0.25);
}

/// Every accepted step of `minimize` satisfies the strong Wolfe conditions.
///
/// The run is deterministic, so the iterate after `k` iterations is obtained
/// by stopping at `max_iterations = k`. With `s = x_{k+1} − x_k = α d` the
/// conditions read `E_{k+1} ≤ E_k + c1 g_k·s` and `|g_{k+1}·s| ≤ c2 |g_k·s|`,
/// independent of the (unobservable) scaling of `d`.
#[test]
fn strong_wolfe_holds_at_every_accepted_step_of_minimize() {
    let q = Quadratic::rotated(12, 1e3, 5);
    let problems: Vec<(&str, Vec<f64>, Energy)> = vec![
        ("rosenbrock", rosenbrock_start(6), Box::new(rosenbrock)),
        ("quadratic", vec![0.0; 12], Box::new(move |x: &[f64], g: &mut [f64]| q.eval(x, g))),
    ];
    for (name, start, f) in &problems {
        for method in METHODS {
            let mut options = Options::with_method(method);
            let ls = options.line_search.clone();
            let iterate = |k: usize, options: &mut Options| {
                options.stop.max_iterations = k;
                let mut x = start.clone();
                let report = minimize(&mut x, f, options, &mut Workspace::new()).expect("solve failed");
                let mut g = vec![0.0; x.len()];
                let e = f(&x, &mut g);
                (report, x, e, g)
            };
            let (mut prev_report, mut xk, mut ek, mut gk) = iterate(0, &mut options);
            for k in 1..=25 {
                let (report, x1, e1, g1) = iterate(k, &mut options);
                if report.iterations < k {
                    break; // converged
                }
                let s: Vec<f64> = x1.iter().zip(&xk).map(|(a, b)| a - b).collect();
                let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
                let slope0 = dot(&gk, &s);
                assert!(slope0 < 0.0, "{name} {method:?} step {k}: not a descent step");
                assert!(e1 <= ek + ls.c1 * slope0, "{name} {method:?} step {k}: sufficient decrease violated");
                assert!(
                    dot(&g1, &s).abs() <= ls.c2 * slope0.abs() * (1.0 + 1e-9),
                    "{name} {method:?} step {k}: curvature violated"
                );
                assert!(report.evaluations > prev_report.evaluations);
                if report.reason != StopReason::IterationCap {
                    break; // converged on this very step
                }
                (prev_report, xk, ek, gk) = (report, x1, e1, g1);
            }
        }
    }
}
