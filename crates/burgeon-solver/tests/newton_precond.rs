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

/// `E = ½ xᵀ A x + ½ Σ_r (u_rᵀ x)² − bᵀ x`: `A` the stiff chain's Laplacian plus `10⁻² I`, and four smooth
/// dense modes `u_r` that [`SecondOrderObjective::hessian`] leaves out, so the factor is the Hessian's `A` only:
/// a preconditioner that misses the same rank-four stiffening in every solve, as the factor of a growing surface,
/// computed sub-steps before, misses the change of its bending since.
struct MissingModes {
    chain: StiffChain,
    modes: Vec<Vec<f64>>,
}

impl MissingModes {
    fn new(n: usize) -> Self {
        let modes = (1..=4)
            .map(|r| {
                (0..n).map(|i| 3.0 * (std::f64::consts::PI * r as f64 * (i as f64 + 0.5) / n as f64).sin()).collect()
            })
            .collect();
        Self { chain: StiffChain::new(n), modes }
    }
}

impl SecondOrderObjective for MissingModes {
    fn energy_gradient(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut e = 0.0;
        for i in 0..x.len() {
            e += 0.5e-2 * x[i] * x[i] - self.chain.b[i] * x[i];
            g[i] = 1e-2 * x[i] - self.chain.b[i];
        }
        for (i, k) in self.chain.k.iter().enumerate() {
            let d = x[i] - x[i + 1];
            e += 0.5 * k * d * d;
            g[i] += k * d;
            g[i + 1] -= k * d;
        }
        for u in &self.modes {
            let ux: f64 = u.iter().zip(x).map(|(a, b)| a * b).sum();
            e += 0.5 * ux * ux;
            for (gi, ui) in g.iter_mut().zip(u) {
                *gi += ux * ui;
            }
        }
        e
    }

    fn hessian(&mut self, x: &[f64], h: &mut [f64]) {
        // The chain's Hessian at 0 is `A` (its quartic term's `3 x_i²` vanishes there).
        self.chain.hessian(&vec![0.0; x.len()], h);
    }
}

#[test]
fn keep_history_carries_the_correction_pairs_into_the_next_solve() {
    // A drifting sequence of problems (the load grows 2 % a solve) on the factor of the first solve, solved with
    // and without the previous solve's pairs.
    let n = 300;
    let mut problem = MissingModes::new(n);
    let pattern = problem.chain.pattern.clone();
    let mut options = PreconditionedLbfgsOptions { keep_factor: true, lbfgs_memory: 16, ..Default::default() };
    options.newton.stop.gradient_norm = 1e-8;
    options.newton.stop.rel_energy_change = 0.0;
    options.newton.reuse_factorization_every = 1000;
    let b0 = problem.chain.b.clone();
    let solve_all = |opts: &PreconditionedLbfgsOptions, problem: &mut MissingModes, ws: &mut NewtonWorkspace| {
        let mut x = vec![0.0; n];
        let mut out = Vec::new();
        for step in 0..6 {
            for (b, b0) in problem.chain.b.iter_mut().zip(&b0) {
                *b = b0 * (1.0 + 0.02 * step as f64);
            }
            let r = minimize_lbfgs_preconditioned(&mut x, problem, &pattern, opts, ws).expect("solve");
            assert_eq!(r.reason, StopReason::GradientNorm, "step {step}: {r:?}");
            out.push((r.iterations, r.factorizations, x.clone()));
        }
        out
    };
    let fresh = solve_all(&options, &mut problem, &mut NewtonWorkspace::new());
    let carry = PreconditionedLbfgsOptions { keep_history: true, ..options.clone() };
    let carried = solve_all(&carry, &mut problem, &mut NewtonWorkspace::new());
    let iterations = |runs: &[(usize, usize, Vec<f64>)]| runs.iter().map(|r| r.0).collect::<Vec<_>>();
    // The first solve has nothing to carry: the same iterations, the same bits.
    assert_eq!(fresh[0].0, carried[0].0);
    assert_eq!(fresh[0].2, carried[0].2);
    // Each later one starts with pairs that know the missing modes and needs fewer iterations, on the one factor
    // of the first, and ends at the same point (to the tolerance).
    for (step, (f, c)) in fresh.iter().zip(&carried).enumerate().skip(1) {
        assert!(
            c.0 < f.0,
            "step {step}: carried {:?} against fresh {:?} iterations",
            iterations(&carried),
            iterations(&fresh)
        );
        assert_eq!(c.1, 0, "step {step}: the kept factor was not reused");
        let d = f.2.iter().zip(&c.2).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(d < 1e-6, "step {step}: carried and fresh solves differ by {d:e}");
    }
    problem.chain.b = b0.iter().map(|b| 1.05 * b).collect();
    // Pairs of another ring size, or without a kept factor, are not carried: those solves are the fresh ones.
    for other in [
        PreconditionedLbfgsOptions { lbfgs_memory: 12, ..carry.clone() },
        PreconditionedLbfgsOptions { keep_factor: false, ..carry.clone() },
    ] {
        let mut ws = NewtonWorkspace::new();
        let mut x = vec![0.0; n];
        minimize_lbfgs_preconditioned(&mut x, &mut problem, &pattern, &carry, &mut ws).expect("first solve");
        let (mut y, mut z) = (x.clone(), x.clone());
        let mut ws2 = ws.clone();
        let alone = PreconditionedLbfgsOptions { keep_history: false, ..other.clone() };
        let a = minimize_lbfgs_preconditioned(&mut y, &mut problem, &pattern, &other, &mut ws).expect("carry");
        let b = minimize_lbfgs_preconditioned(&mut z, &mut problem, &pattern, &alone, &mut ws2).expect("no carry");
        assert_eq!((a.iterations, &y), (b.iterations, &z), "{other:?}");
    }
    // A copy of the workspace carries the same pairs: the next solve gives the same bits as the original's.
    let mut ws = NewtonWorkspace::new();
    let mut x = vec![0.0; n];
    minimize_lbfgs_preconditioned(&mut x, &mut problem, &pattern, &carry, &mut ws).expect("first solve");
    problem.chain.b = b0.iter().map(|b| 1.1 * b).collect();
    let mut copy = ws.clone();
    let (mut y, mut z) = (x.clone(), x.clone());
    let a = minimize_lbfgs_preconditioned(&mut y, &mut problem, &pattern, &carry, &mut ws).expect("original");
    let b = minimize_lbfgs_preconditioned(&mut z, &mut problem, &pattern, &carry, &mut copy).expect("copy");
    assert_eq!((a.iterations, &y), (b.iterations, &z));
}
