//! Regularised Newton's method on faer's sparse Cholesky: convergence on
//! sparse quadratics, Rosenbrock (indefinite Hessians), singular PSD
//! problems, symbolic-factorization reuse, pattern construction and misuse.

use crate::common::{Lcg, rosenbrock, rosenbrock_start};
use burgeon_solver::{
    LineSearchOptions, Method, NewtonOptions, NewtonWorkspace, Options, SecondOrderObjective, SolverError,
    SparsePattern, StopReason, Workspace, minimize, minimize_newton,
};

/// Symmetric sparse matrix given by its lower triangle on a pattern.
struct Symmetric {
    pattern: SparsePattern,
    values: Vec<f64>,
}

impl Symmetric {
    /// Assembles `Σ value` at `(i, j)` triplets (either triangle).
    fn from_triplets(n: usize, triplets: &[(usize, usize, f64)]) -> Self {
        let pattern = SparsePattern::from_entries(n, triplets.iter().map(|&(i, j, _)| (i, j))).expect("valid pattern");
        let mut values = vec![0.0; pattern.nnz()];
        for &(i, j, v) in triplets {
            values[pattern.index_of(i, j).expect("entry in pattern")] += v;
        }
        Self { pattern, values }
    }

    /// `out = A v`.
    fn mul(&self, v: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let (cp, ri) = (self.pattern.col_ptr(), self.pattern.row_idx());
        for j in 0..self.pattern.dim() {
            for k in cp[j]..cp[j + 1] {
                let i = ri[k];
                out[i] += self.values[k] * v[j];
                if i != j {
                    out[j] += self.values[k] * v[i];
                }
            }
        }
    }
}

/// `E = ½ (x − c)ᵀ A (x − c)`, Hessian `A`.
struct SparseQuadratic {
    a: Symmetric,
    c: Vec<f64>,
    r: Vec<f64>,
}

impl SparseQuadratic {
    fn new(a: Symmetric, seed: u64) -> Self {
        let mut rng = Lcg(seed);
        let n = a.pattern.dim();
        let c = (0..n).map(|_| 1.0 + rng.symmetric()).collect();
        Self { a, c, r: vec![0.0; n] }
    }

    fn relative_error(&self, x: &[f64]) -> f64 {
        let err = x.iter().zip(&self.c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        err / self.c.iter().map(|b| b * b).sum::<f64>().sqrt()
    }
}

impl SecondOrderObjective for SparseQuadratic {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        for ((r, xi), ci) in self.r.iter_mut().zip(x).zip(&self.c) {
            *r = xi - ci;
        }
        self.a.mul(&self.r, grad);
        0.5 * grad.iter().zip(&self.r).map(|(g, r)| g * r).sum::<f64>()
    }

    fn hessian(&mut self, _x: &[f64], values: &mut [f64]) {
        values.copy_from_slice(&self.a.values);
    }
}

/// 1-D Dirichlet Laplacian `tridiag(−1, 2, −1)` plus a tiny random diagonal:
/// condition `≈ 4 n² / π²` (1.6e6 for n = 2000).
fn laplacian_1d(n: usize) -> Symmetric {
    let mut rng = Lcg(11);
    let mut t = Vec::new();
    for i in 0..n {
        t.push((i, i, 2.0 + 1e-7 * rng.next_f64()));
        if i + 1 < n {
            t.push((i + 1, i, -1.0));
        }
    }
    Symmetric::from_triplets(n, &t)
}

/// 2-D 5-point Laplacian on an `m × m` grid with node weights `w ∈ [1, 30]`
/// scaled symmetrically (`W L W`) plus `1e-3 I`.
fn laplacian_2d(m: usize) -> Symmetric {
    let mut rng = Lcg(5);
    let n = m * m;
    let w: Vec<f64> = (0..n).map(|_| 1.0 + 29.0 * rng.next_f64()).collect();
    let mut t = Vec::new();
    for r in 0..m {
        for c in 0..m {
            let i = r * m + c;
            t.push((i, i, 4.0 * w[i] * w[i] + 1e-3));
            if c + 1 < m {
                t.push((i, i + 1, -w[i] * w[i + 1]));
            }
            if r + 1 < m {
                t.push((i + m, i, -w[i] * w[i + m]));
            }
        }
    }
    Symmetric::from_triplets(n, &t)
}

fn gradient_stop(tolerance: f64) -> NewtonOptions {
    let mut o = NewtonOptions::default();
    o.stop.gradient_norm = tolerance;
    o.stop.rel_energy_change = 0.0;
    o
}

#[test]
fn sparse_spd_quadratics_converge_in_at_most_two_steps() {
    for a in [laplacian_1d(2000), laplacian_2d(45)] {
        let mut q = SparseQuadratic::new(a, 3);
        let pattern = q.a.pattern.clone();
        let n = pattern.dim();
        let mut x = vec![0.0; n];
        // No tolerance: run the two steps (the gradient test would stop
        // early, as ‖g‖ underestimates the error of the smallest mode by
        // the condition number).
        let mut options = gradient_stop(0.0);
        options.stop.max_iterations = 2;
        let report = minimize_newton(&mut x, &mut q, &pattern, &options, &mut NewtonWorkspace::new()).expect("solve");
        assert!(report.iterations <= 2, "{report:?}");
        assert!(q.relative_error(&x) < 1e-10, "relative error {:e}", q.relative_error(&x));
        assert_eq!(report.steepest_descent_steps, 0);
        assert_eq!(report.hessian_evaluations, report.iterations);
        // The unit step is exact on a quadratic: one evaluation per iteration.
        assert_eq!(report.evaluations, report.iterations + 1);
    }
}

/// Exact Hessian of the extended Rosenbrock function, tridiagonal.
struct Rosenbrock {
    pattern: SparsePattern,
}

impl Rosenbrock {
    fn new(n: usize) -> Self {
        let entries = (0..n - 1).map(|i| (i + 1, i));
        Self { pattern: SparsePattern::from_entries(n, entries).expect("valid pattern") }
    }
}

impl SecondOrderObjective for Rosenbrock {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        rosenbrock(x, grad)
    }

    fn hessian(&mut self, x: &[f64], values: &mut [f64]) {
        values.fill(0.0);
        let p = &self.pattern;
        let at = |i: usize, j: usize| p.index_of(i, j).expect("tridiagonal entry");
        for i in 0..x.len() - 1 {
            values[at(i, i)] += 1200.0 * x[i] * x[i] - 400.0 * x[i + 1] + 2.0;
            values[at(i + 1, i + 1)] += 200.0;
            values[at(i + 1, i)] += -400.0 * x[i];
        }
    }
}

fn max_error_from_one(x: &[f64]) -> f64 {
    x.iter().fold(0.0_f64, |m, v| m.max((v - 1.0).abs()))
}

/// Starting points: the classic (−1.2, 1) for n = 2; for the chained
/// n = 100 function `x = 0.5` (from (−1.2, 1, −1.2, …) Newton, unlike L-BFGS,
/// ends in the local minimum near x_0 = −1 that exists for n ≥ 4, and from
/// 0 it needs ~1.5 n steps to walk the valley one coordinate at a time).
fn rosenbrock_test_start(n: usize) -> Vec<f64> {
    if n == 2 { rosenbrock_start(2) } else { vec![0.5; n] }
}

#[test]
fn rosenbrock_needs_fewer_iterations_than_lbfgs() {
    for (n, ratio) in [(2, 1), (100, 4)] {
        let mut objective = Rosenbrock::new(n);
        let pattern = objective.pattern.clone();
        let mut x = rosenbrock_test_start(n);
        let report =
            minimize_newton(&mut x, &mut objective, &pattern, &gradient_stop(1e-10), &mut NewtonWorkspace::new())
                .expect("solve");
        assert_eq!(report.reason, StopReason::GradientNorm, "n = {n}: {report:?}");
        assert!(max_error_from_one(&x) < 1e-8, "n = {n}: x = {x:?}");
        assert!(report.iterations <= 100, "n = {n}: {report:?}");

        let mut y = rosenbrock_test_start(n);
        let mut o = Options::with_method(Method::Lbfgs);
        o.line_search = LineSearchOptions::for_method(Method::Lbfgs);
        o.stop.gradient_norm = 1e-10;
        o.stop.rel_energy_change = 0.0;
        let lbfgs = minimize(&mut y, rosenbrock, &o, &mut Workspace::new()).expect("solve");
        assert!(
            ratio * report.iterations < lbfgs.iterations,
            "n = {n}: Newton {} vs L-BFGS {} iterations",
            report.iterations,
            lbfgs.iterations
        );
    }
}

#[test]
fn indefinite_hessians_are_regularised() {
    // At (0, 1) the Hessian is diag(−398, 200): Cholesky must fail first.
    let mut objective = Rosenbrock::new(2);
    let pattern = objective.pattern.clone();
    let mut x = vec![0.0, 1.0];
    let report = minimize_newton(&mut x, &mut objective, &pattern, &gradient_stop(1e-10), &mut NewtonWorkspace::new())
        .expect("solve");
    assert_eq!(report.reason, StopReason::GradientNorm);
    assert!(max_error_from_one(&x) < 1e-8, "x = {x:?}");
    assert!(report.max_regularization > 1e-3, "{report:?}");
    assert!(report.factorizations > report.hessian_evaluations, "{report:?}");
}

#[test]
fn reused_factorizations_still_converge_with_fewer_hessians() {
    let mut objective = Rosenbrock::new(100);
    let pattern = objective.pattern.clone();
    let mut fresh_ws = NewtonWorkspace::new();
    let mut x = vec![0.5; 100];
    let fresh = minimize_newton(&mut x, &mut objective, &pattern, &gradient_stop(1e-10), &mut fresh_ws).expect("solve");
    let mut x = vec![0.5; 100];
    let options = NewtonOptions { reuse_factorization_every: 3, ..gradient_stop(1e-10) };
    let reused = minimize_newton(&mut x, &mut objective, &pattern, &options, &mut fresh_ws).expect("solve");
    assert_eq!(reused.reason, StopReason::GradientNorm, "{reused:?}");
    assert!(max_error_from_one(&x) < 1e-8);
    assert!(reused.hessian_evaluations < reused.iterations, "{reused:?}");
    assert!(fresh.hessian_evaluations == fresh.iterations, "{fresh:?}");
}

/// Free 3-D chain of linear springs `½ k_i |p_{i+1} − p_i − r_i|²`: every
/// translation is a zero mode (3 zero eigenvalues), so `H` is singular PSD.
struct FreeChain {
    nodes: usize,
    k: Vec<f64>,
    r: Vec<[f64; 3]>,
    pattern: SparsePattern,
}

impl FreeChain {
    fn new(nodes: usize) -> Self {
        let mut rng = Lcg(99);
        let k = (0..nodes - 1).map(|_| 1.0 + 99.0 * rng.next_f64()).collect();
        let r = (0..nodes - 1).map(|_| [rng.symmetric(), rng.symmetric(), rng.symmetric()]).collect();
        let entries = (0..nodes - 1).flat_map(|e| (0..3).map(move |c| (3 * (e + 1) + c, 3 * e + c)));
        let pattern = SparsePattern::from_entries(3 * nodes, entries).expect("valid pattern");
        Self { nodes, k, r, pattern }
    }
}

impl SecondOrderObjective for FreeChain {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        grad.fill(0.0);
        let mut e = 0.0;
        for s in 0..self.nodes - 1 {
            for c in 0..3 {
                let d = x[3 * (s + 1) + c] - x[3 * s + c] - self.r[s][c];
                e += 0.5 * self.k[s] * d * d;
                grad[3 * (s + 1) + c] += self.k[s] * d;
                grad[3 * s + c] -= self.k[s] * d;
            }
        }
        e
    }

    fn hessian(&mut self, _x: &[f64], values: &mut [f64]) {
        values.fill(0.0);
        let p = &self.pattern;
        for s in 0..self.nodes - 1 {
            for c in 0..3 {
                let (a, b) = (3 * s + c, 3 * (s + 1) + c);
                for (i, j, v) in [(a, a, 1.0), (b, b, 1.0), (b, a, -1.0)] {
                    values[p.index_of(i, j).expect("chain entry")] += v * self.k[s];
                }
            }
        }
    }
}

#[test]
fn singular_psd_problems_converge_without_error() {
    for floor in [1e-10, 1e-12, 0.0] {
        let mut chain = FreeChain::new(500);
        let pattern = chain.pattern.clone();
        let mut rng = Lcg(1);
        let mut x: Vec<f64> = (0..pattern.dim()).map(|_| rng.symmetric()).collect();
        let mut options = gradient_stop(1e-8);
        options.regularization_floor = floor;
        options.stop.max_force = 1e-9;
        let report = minimize_newton(&mut x, &mut chain, &pattern, &options, &mut NewtonWorkspace::new())
            .expect("singular PSD Hessian must not be an error");
        assert!(report.reason.is_converged(), "floor {floor}: {report:?}");
        assert!(report.energy < 1e-12, "floor {floor}: {report:?}");
        assert!(report.iterations <= 3, "floor {floor}: {report:?}");
        assert_eq!(report.steepest_descent_steps, 0, "floor {floor}: {report:?}");
    }
}

#[test]
fn symbolic_factorization_is_reused_until_the_pattern_changes() {
    let mut ws = NewtonWorkspace::new();
    assert_eq!(ws.symbolic_factorizations(), 0);
    let options = gradient_stop(1e-10);
    let mut objective = Rosenbrock::new(50);
    let pattern = objective.pattern.clone();
    for _ in 0..2 {
        let mut x = vec![0.5; 50];
        minimize_newton(&mut x, &mut objective, &pattern, &options, &mut ws).expect("solve");
    }
    assert_eq!(ws.symbolic_factorizations(), 1);
    // An equal pattern built independently is recognised as the same.
    let rebuilt = SparsePattern::from_entries(50, (0..49).map(|i| (i, i + 1))).expect("valid pattern");
    let mut x = vec![0.5; 50];
    minimize_newton(&mut x, &mut objective, &rebuilt, &options, &mut ws).expect("solve");
    assert_eq!(ws.symbolic_factorizations(), 1);

    let mut other = Rosenbrock::new(40);
    let other_pattern = other.pattern.clone();
    let mut x = vec![0.5; 40];
    let report = minimize_newton(&mut x, &mut other, &other_pattern, &options, &mut ws).expect("solve");
    assert!(report.reason.is_converged());
    assert_eq!(ws.symbolic_factorizations(), 2);
    // Back to the first pattern: recomputed again (one cached pattern).
    let mut x = vec![0.5; 50];
    minimize_newton(&mut x, &mut objective, &pattern, &options, &mut ws).expect("solve");
    assert_eq!(ws.symbolic_factorizations(), 3);
    assert!(max_error_from_one(&x) < 1e-8);
}

#[test]
fn pattern_merges_duplicates_and_triangles_and_adds_diagonals() {
    let p = SparsePattern::from_entries(5, [(1, 0), (0, 1), (1, 0), (4, 2), (2, 4), (3, 3)]).expect("valid pattern");
    assert_eq!(p.dim(), 5);
    assert_eq!(p.nnz(), 5 + 2);
    assert_eq!(p.col_ptr(), &[0, 2, 3, 5, 6, 7]);
    assert_eq!(p.row_idx(), &[0, 1, 1, 2, 4, 3, 4]);
    // index_of: either order, diagonal first in each column, None elsewhere.
    let mut seen = vec![false; p.nnz()];
    for (i, j) in [(0, 0), (1, 0), (1, 1), (2, 2), (4, 2), (3, 3), (4, 4)] {
        let k = p.index_of(i, j).expect("stored entry");
        assert_eq!(p.index_of(j, i), Some(k));
        assert_eq!(p.row_idx()[k], i.max(j));
        assert!(p.col_ptr()[i.min(j)] <= k && k < p.col_ptr()[i.min(j) + 1]);
        seen[k] = true;
    }
    assert!(seen.iter().all(|s| *s));
    assert_eq!(p.index_of(2, 0), None);
    assert_eq!(p.index_of(4, 3), None);
    assert_eq!(p.index_of(5, 0), None);
    assert_eq!(p.index_of(0, 7), None);

    let empty = SparsePattern::from_entries(3, []).expect("diagonal only");
    assert_eq!((empty.nnz(), empty.index_of(2, 2)), (3, Some(2)));
    let zero = SparsePattern::from_entries(0, []).expect("empty");
    assert_eq!((zero.dim(), zero.nnz()), (0, 0));
}

#[test]
fn out_of_range_pattern_entries_are_rejected() {
    for entries in [vec![(0, 3)], vec![(3, 0)], vec![(1, 1), (7, 7)]] {
        let result = SparsePattern::from_entries(3, entries);
        assert!(matches!(result, Err(SolverError::InvalidOptions(_))), "{result:?}");
    }
}

fn solve_rosenbrock(options: &NewtonOptions, pattern_dim: usize) -> Result<(), SolverError> {
    let mut objective = Rosenbrock::new(4);
    let pattern = Rosenbrock::new(pattern_dim).pattern;
    let mut x = rosenbrock_start(4);
    minimize_newton(&mut x, &mut objective, &pattern, options, &mut NewtonWorkspace::new()).map(|_| ())
}

#[test]
fn invalid_options_are_rejected() {
    let base = NewtonOptions::default();
    let cases = [
        NewtonOptions { regularization_floor: f64::NAN, ..base.clone() },
        NewtonOptions { regularization_floor: -1.0, ..base.clone() },
        NewtonOptions { regularization: 0.0, ..base.clone() },
        NewtonOptions { regularization: f64::INFINITY, ..base.clone() },
        NewtonOptions { reuse_factorization_every: 0, ..base.clone() },
        NewtonOptions { line_search: LineSearchOptions { c1: 0.95, ..LineSearchOptions::default() }, ..base.clone() },
        NewtonOptions { stop: burgeon_solver::StopCriteria { block_size: 0, ..Default::default() }, ..base.clone() },
    ];
    for options in &cases {
        let result = solve_rosenbrock(options, 4);
        assert!(matches!(result, Err(SolverError::InvalidOptions(_))), "{options:?}: {result:?}");
    }
    // Pattern of the wrong dimension.
    assert!(matches!(solve_rosenbrock(&base, 5), Err(SolverError::InvalidOptions(_))));
    assert_eq!(solve_rosenbrock(&base, 4), Ok(()));
}

#[test]
fn non_finite_start_is_an_error() {
    let pattern = SparsePattern::from_entries(2, [(0, 1)]).expect("valid pattern");
    let options = NewtonOptions::default();
    let finite_hessian = |_: &[f64], h: &mut [f64]| h.copy_from_slice(&[2.0, 0.0, 2.0]);
    let quadratic = |x: &[f64], g: &mut [f64]| {
        g[0] = 2.0 * x[0];
        g[1] = 2.0 * x[1];
        x[0] * x[0] + x[1] * x[1]
    };

    let mut x = [f64::NAN, 0.0];
    let r = minimize_newton(&mut x, &mut (quadratic, finite_hessian), &pattern, &options, &mut NewtonWorkspace::new());
    assert_eq!(r, Err(SolverError::NonFinite { evaluation: 1, what: "energy" }));

    let nan_gradient = |_: &[f64], g: &mut [f64]| {
        g.copy_from_slice(&[f64::NAN, 1.0]);
        1.0
    };
    let mut x = [1.0, 1.0];
    let r =
        minimize_newton(&mut x, &mut (nan_gradient, finite_hessian), &pattern, &options, &mut NewtonWorkspace::new());
    assert_eq!(r, Err(SolverError::NonFinite { evaluation: 1, what: "gradient" }));

    let nan_hessian = |_: &[f64], h: &mut [f64]| h.copy_from_slice(&[f64::NAN, 0.0, 2.0]);
    let mut x = [1.0, 1.0];
    let r = minimize_newton(&mut x, &mut (quadratic, nan_hessian), &pattern, &options, &mut NewtonWorkspace::new());
    assert_eq!(r, Err(SolverError::NonFinite { evaluation: 1, what: "hessian" }));
}

#[test]
fn a_later_non_finite_hessian_falls_back_to_steepest_descent() {
    let mut objective = Rosenbrock::new(2);
    let pattern = objective.pattern.clone();
    let mut calls = 0;
    let mut flaky = (
        |x: &[f64], g: &mut [f64]| rosenbrock(x, g),
        |x: &[f64], h: &mut [f64]| {
            calls += 1;
            objective.hessian(x, h);
            if calls == 2 {
                h[0] = f64::INFINITY;
            }
        },
    );
    let mut x = rosenbrock_start(2);
    let report = minimize_newton(&mut x, &mut flaky, &pattern, &gradient_stop(1e-10), &mut NewtonWorkspace::new())
        .expect("solve");
    assert_eq!(report.reason, StopReason::GradientNorm);
    assert!(report.steepest_descent_steps >= 1, "{report:?}");
    assert!(max_error_from_one(&x) < 1e-8);
}

#[test]
fn already_converged_and_zero_iterations() {
    let mut objective = Rosenbrock::new(3);
    let pattern = objective.pattern.clone();
    let mut x = vec![1.0; 3];
    let report =
        minimize_newton(&mut x, &mut objective, &pattern, &NewtonOptions::default(), &mut NewtonWorkspace::new())
            .expect("solve");
    assert_eq!((report.reason, report.iterations, report.evaluations), (StopReason::AlreadyConverged, 0, 1));
    let mut x = rosenbrock_start(3);
    let mut options = NewtonOptions::default();
    options.stop.max_iterations = 0;
    let report =
        minimize_newton(&mut x, &mut objective, &pattern, &options, &mut NewtonWorkspace::new()).expect("solve");
    assert_eq!((report.reason, report.hessian_evaluations), (StopReason::IterationCap, 0));
    assert_eq!(x, rosenbrock_start(3));
}

#[test]
fn empty_problems_are_already_converged() {
    let pattern = SparsePattern::from_entries(0, []).expect("empty pattern");
    let mut objective = (|_: &[f64], _: &mut [f64]| 0.0, |_: &[f64], _: &mut [f64]| {});
    let mut x: [f64; 0] = [];
    let report =
        minimize_newton(&mut x, &mut objective, &pattern, &NewtonOptions::default(), &mut NewtonWorkspace::new())
            .expect("solve");
    assert_eq!((report.reason, report.iterations), (StopReason::AlreadyConverged, 0));
}
