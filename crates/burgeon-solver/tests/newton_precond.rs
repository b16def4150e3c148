//! L-BFGS preconditioned by the factorized Hessian
//! ([`minimize_lbfgs_preconditioned`]).

use crate::common::{Lcg, rosenbrock};
use burgeon_solver::{
    LineSearchOptions, Method, NewtonWorkspace, Options, PreconditionedLbfgsOptions, SecondOrderObjective, SolverError,
    SparsePattern, StopReason, Workspace, minimize, minimize_lbfgs_preconditioned,
};

/// `E = Σ_edges ½ k_e (x_i − x_j)² + Σ_i (½ μ x_i² + ¼ x_i⁴ − b_i x_i)` on a
/// 1-D chain with stiffness spread over [1, 1e4]: ill-conditioned, SPD.
struct StiffChain {
    k: Vec<f64>,
    b: Vec<f64>,
    pattern: SparsePattern,
}

impl StiffChain {
    fn new(n: usize) -> Self {
        let mut rng = Lcg(8);
        let k = (0..n - 1).map(|_| 10f64.powf(4.0 * rng.next_f64())).collect();
        let b = (0..n).map(|_| rng.symmetric()).collect();
        let pattern = SparsePattern::from_entries(n, (0..n - 1).map(|i| (i, i + 1))).expect("valid pattern");
        Self { k, b, pattern }
    }
}

impl SecondOrderObjective for StiffChain {
    fn energy_gradient(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut e = 0.0;
        for i in 0..x.len() {
            e += 0.5e-2 * x[i] * x[i] + 0.25 * x[i].powi(4) - self.b[i] * x[i];
            g[i] = 1e-2 * x[i] + x[i].powi(3) - self.b[i];
        }
        for (i, k) in self.k.iter().enumerate() {
            let d = x[i] - x[i + 1];
            e += 0.5 * k * d * d;
            g[i] += k * d;
            g[i + 1] -= k * d;
        }
        e
    }

    fn hessian(&mut self, x: &[f64], h: &mut [f64]) {
        h.fill(0.0);
        let p = &self.pattern;
        for i in 0..x.len() {
            h[p.index_of(i, i).expect("diagonal")] += 1e-2 + 3.0 * x[i] * x[i];
        }
        for (i, k) in self.k.iter().enumerate() {
            for (r, c, v) in [(i, i, *k), (i + 1, i + 1, *k), (i + 1, i, -k)] {
                h[p.index_of(r, c).expect("chain entry")] += v;
            }
        }
    }
}

#[test]
fn preconditioning_beats_plain_lbfgs_on_a_stiff_chain() {
    let n = 1000;
    let mut problem = StiffChain::new(n);
    let pattern = problem.pattern.clone();
    let mut options = PreconditionedLbfgsOptions::default();
    options.newton.stop.gradient_norm = 1e-9;
    options.newton.stop.rel_energy_change = 0.0;
    let mut ws = NewtonWorkspace::new();
    let mut x = vec![0.0; n];
    let report = minimize_lbfgs_preconditioned(&mut x, &mut problem, &pattern, &options, &mut ws).expect("solve");
    assert_eq!(report.reason, StopReason::GradientNorm, "{report:?}");
    // Refreshed at most every 10 iterations.
    assert!(report.hessian_evaluations <= report.iterations / 10 + 1, "{report:?}");

    let mut y = vec![0.0; n];
    let mut o = Options::with_method(Method::Lbfgs);
    o.line_search = LineSearchOptions::for_method(Method::Lbfgs);
    o.stop.gradient_norm = 1e-9;
    o.stop.rel_energy_change = 0.0;
    o.stop.max_iterations = 1_000_000;
    let plain = minimize(&mut y, |x, g| problem.energy_gradient(x, g), &o, &mut Workspace::new()).expect("solve");
    // Plain L-BFGS stalls (line search at rounding level) before 1e-9 on
    // this stiffness spread; the preconditioned run gets there, lower.
    assert!(plain.gradient_norm > report.gradient_norm, "preconditioned {report:?} vs plain {plain:?}");
    assert!(5 * report.iterations < plain.iterations, "preconditioned {report:?} vs plain {plain:?}");
    assert!(report.energy <= plain.energy + 1e-12 * plain.energy.abs(), "{report:?} vs {plain:?}");
}

#[test]
fn preconditioned_lbfgs_handles_indefinite_hessians() {
    // Rosenbrock n = 2 from (0, 1), where H = diag(−398, 200).
    let pattern = SparsePattern::from_entries(2, [(1, 0)]).expect("valid pattern");
    let mut objective = (rosenbrock, |x: &[f64], h: &mut [f64]| {
        h.copy_from_slice(&[1200.0 * x[0] * x[0] - 400.0 * x[1] + 2.0, -400.0 * x[0], 200.0]);
    });
    let mut options = PreconditionedLbfgsOptions::default();
    options.newton.stop.gradient_norm = 1e-10;
    options.newton.stop.rel_energy_change = 0.0;
    options.newton.reuse_factorization_every = 3;
    let mut x = vec![0.0, 1.0];
    let report = minimize_lbfgs_preconditioned(&mut x, &mut objective, &pattern, &options, &mut NewtonWorkspace::new())
        .expect("solve");
    assert_eq!(report.reason, StopReason::GradientNorm, "{report:?}");
    assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-8), "x = {x:?}");
    assert!(report.max_regularization > 1e-3, "{report:?}");
}

#[test]
fn preconditioned_lbfgs_rejects_misuse() {
    let pattern = SparsePattern::from_entries(2, [(1, 0)]).expect("valid pattern");
    let mut objective = (rosenbrock, |_: &[f64], h: &mut [f64]| h.fill(1.0));
    let mut x = vec![0.0, 1.0];
    let options = PreconditionedLbfgsOptions { lbfgs_memory: 0, ..Default::default() };
    let r = minimize_lbfgs_preconditioned(&mut x, &mut objective, &pattern, &options, &mut NewtonWorkspace::new());
    assert!(matches!(r, Err(SolverError::InvalidOptions(_))), "{r:?}");
    let mut x = vec![f64::NAN, 1.0];
    let r = minimize_lbfgs_preconditioned(
        &mut x,
        &mut objective,
        &pattern,
        &PreconditionedLbfgsOptions::default(),
        &mut NewtonWorkspace::new(),
    );
    assert_eq!(r, Err(SolverError::NonFinite { evaluation: 1, what: "energy" }));
}

#[test]
fn keep_factor_reuses_the_previous_solves_factorization() {
    // A sequence of nearby problems (the load b drifts a little), as the growth sub-steps of a simulation.
    let n = 300;
    let mut chain = StiffChain::new(n);
    let mut options = PreconditionedLbfgsOptions::default();
    options.newton.stop.gradient_norm = 1e-6;
    options.newton.stop.rel_energy_change = 0.0;
    options.newton.reuse_factorization_every = 1000;
    let solve_all = |keep: bool, chain: &mut StiffChain| {
        let opts = PreconditionedLbfgsOptions { keep_factor: keep, ..options.clone() };
        let mut ws = NewtonWorkspace::new();
        let mut x = vec![0.0; n];
        let mut reports = Vec::new();
        let b0 = chain.b.clone();
        for step in 0..4 {
            for (b, b0) in chain.b.iter_mut().zip(&b0) {
                *b = b0 * (1.0 + 0.01 * step as f64);
            }
            let r =
                minimize_lbfgs_preconditioned(&mut x, chain, &chain.pattern.clone(), &opts, &mut ws).expect("solve");
            assert_eq!(r.reason, StopReason::GradientNorm, "keep {keep}, step {step}: {r:?}");
            reports.push((r, x.clone()));
        }
        chain.b = b0;
        reports
    };
    let fresh = solve_all(false, &mut chain);
    let kept = solve_all(true, &mut chain);
    // Without keep_factor every solve factorizes; with it only the first does, and the later ones still converge
    // to the same points.
    assert!(fresh.iter().all(|(r, _)| r.factorizations >= 1));
    assert!(kept[0].0.factorizations >= 1);
    for (step, ((rf, xf), (rk, xk))) in fresh.iter().zip(&kept).enumerate().skip(1) {
        assert_eq!(rk.factorizations, 0, "step {step}: the kept factor was not reused ({rk:?})");
        assert!(rf.factorizations >= 1);
        let d = xf.iter().zip(xk).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(d < 1e-5, "step {step}: kept and fresh solves differ by {d:e}");
    }
}
