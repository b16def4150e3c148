//! Every stop reason, produced by a problem designed for it, and the
//! energy-change criterion checked against its definition.

use crate::common::{METHODS, rosenbrock, rosenbrock_start};
use burgeon_solver::{Method, Options, StopReason, Workspace, minimize};

/// Ten "nodes" in 3-D pulled to targets with very different stiffnesses:
/// E = Σ_i k_i |p_i − c_i|².
fn nodes(x: &[f64], g: &mut [f64]) -> f64 {
    let mut e = 0.0;
    for (i, (p, gp)) in x.chunks(3).zip(g.chunks_mut(3)).enumerate() {
        let k = 10f64.powi(i as i32 % 4);
        for (j, (pj, gj)) in p.iter().zip(gp.iter_mut()).enumerate() {
            let c = (i + j) as f64 * 0.1;
            e += k * (pj - c).powi(2);
            *gj = 2.0 * k * (pj - c);
        }
    }
    e
}

fn block_norms(g: &[f64]) -> Vec<f64> {
    g.chunks(3).map(|b| b.iter().map(|v| v * v).sum::<f64>().sqrt()).collect()
}

#[test]
fn iteration_cap() {
    for method in METHODS {
        let mut options = Options::with_method(method);
        options.stop.max_iterations = 3;
        let mut x = rosenbrock_start(10);
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::IterationCap);
        assert_eq!(report.iterations, 3);
        assert!(!report.reason.is_converged());
        assert!(report.energy < report.initial_energy);
    }
}

#[test]
fn zero_iteration_cap_only_evaluates_the_start() {
    let mut options = Options::default();
    options.stop.max_iterations = 0;
    let mut x = rosenbrock_start(4);
    let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
    assert_eq!((report.reason, report.iterations, report.evaluations), (StopReason::IterationCap, 0, 1));
    assert_eq!(x, rosenbrock_start(4));
    assert_eq!(report.energy, report.initial_energy);
}

#[test]
fn max_force_uses_per_node_blocks() {
    for method in METHODS {
        let mut options = Options::with_method(method);
        options.stop.max_force = 1e-6;
        options.stop.block_size = 3;
        options.stop.rel_energy_change = 0.0;
        let mut x = vec![5.0; 30];
        let report = minimize(&mut x, nodes, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::MaxForce, "{method:?}: {report:?}");
        let mut g = vec![0.0; 30];
        nodes(&x, &mut g);
        let norms = block_norms(&g);
        let largest = norms.iter().copied().fold(0.0_f64, f64::max);
        assert!(largest <= 1e-6);
        assert_eq!(report.max_force, largest);
        assert!(report.max_force <= report.gradient_norm);
    }
}

#[test]
fn max_force_is_a_block_norm_not_a_component_or_total_norm() {
    // One node with force (3e-7, 4e-7, 0): block norm 5e-7.
    let f = |_x: &[f64], g: &mut [f64]| {
        g.copy_from_slice(&[3e-7, 4e-7, 0.0, 0.0, 0.0, 0.0]);
        1.0
    };
    let mut options = Options::default();
    options.stop.max_force = 4.5e-7; // above every component, below the block norm
    let mut x = vec![0.0; 6];
    let report = minimize(&mut x, f, &options, &mut Workspace::new()).expect("solve failed");
    assert_ne!(report.reason, StopReason::AlreadyConverged);
    options.stop.max_force = 5.0e-7 * (1.0 + 1e-12);
    let report = minimize(&mut x, f, &options, &mut Workspace::new()).expect("solve failed");
    assert_eq!(report.reason, StopReason::AlreadyConverged);
    approx::assert_relative_eq!(report.max_force, 5e-7, max_relative = 1e-12);
    // With block size 1 the "force" is the largest component, 4e-7.
    options.stop.block_size = 1;
    options.stop.max_force = 4.5e-7;
    let report = minimize(&mut x, f, &options, &mut Workspace::new()).expect("solve failed");
    assert_eq!(report.reason, StopReason::AlreadyConverged);
}

#[test]
fn gradient_norm() {
    for method in METHODS {
        let mut options = Options::with_method(method);
        options.stop.gradient_norm = 1e-8;
        options.stop.rel_energy_change = 0.0;
        let mut x = vec![5.0; 30];
        let report = minimize(&mut x, nodes, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::GradientNorm);
        assert!(report.gradient_norm <= 1e-8);
    }
}

#[test]
fn energy_change_matches_its_definition() {
    // A loose tolerance stops early; rerunning with one iteration less
    // reproduces E_{k−1}, which must fail the test while E_k passes it.
    for method in METHODS {
        for rel in [1e-3, 1e-6] {
            let mut options = Options::with_method(method);
            options.stop.rel_energy_change = rel;
            let mut x = rosenbrock_start(10);
            let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
            assert_eq!(report.reason, StopReason::EnergyChange, "{method:?} {rel}");
            let k = report.iterations;
            assert!(k >= 2);
            let energy_after = |iterations: usize| {
                let mut o = options.clone();
                o.stop.max_iterations = iterations;
                let mut x = rosenbrock_start(10);
                minimize(&mut x, rosenbrock, &o, &mut Workspace::new()).expect("solve failed")
            };
            let before = energy_after(k - 1);
            assert_eq!(before.reason, StopReason::IterationCap);
            let passes = |e: f64, e_prev: f64| (e - e_prev).abs() <= rel * e.abs().max(options.stop.energy_scale);
            assert!(passes(report.energy, before.energy));
            let before2 = energy_after(k - 2);
            assert!(!passes(before.energy, before2.energy));
        }
    }
}

#[test]
fn energy_scale_lets_zero_energy_problems_converge() {
    // E = Σ x², minimum 0: with energy_scale 0 the relative test needs an
    // exactly repeated energy; the default floor stops near 0.
    for method in METHODS {
        let f = |x: &[f64], g: &mut [f64]| {
            for (gi, xi) in g.iter_mut().zip(x) {
                *gi = 2.0 * xi;
            }
            x.iter().map(|v| v * v).sum()
        };
        let mut x = vec![1.0, -2.0, 0.5];
        let report = minimize(&mut x, f, &Options::with_method(method), &mut Workspace::new()).expect("solve failed");
        assert!(report.reason.is_converged(), "{report:?}");
        assert!(report.energy < 1e-12);
    }
}

#[test]
fn already_converged_at_the_minimiser() {
    for method in METHODS {
        let mut options = Options::with_method(method);
        options.stop.gradient_norm = 1e-8;
        let mut x = vec![1.0; 10];
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::AlreadyConverged);
        assert_eq!((report.iterations, report.evaluations), (0, 1));
        assert_eq!(x, vec![1.0; 10]);

        let mut options = Options::with_method(method);
        options.stop.max_force = 1e-3;
        let mut x = vec![1.0 + 1e-9; 9];
        let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::AlreadyConverged);
        assert!(report.reason.is_converged());
    }
}

#[test]
fn exactly_zero_gradient_is_already_converged_even_with_tests_disabled() {
    let mut options = Options::default();
    options.stop.rel_energy_change = 0.0;
    let mut x = vec![1.0; 4];
    let report = minimize(&mut x, rosenbrock, &options, &mut Workspace::new()).expect("solve failed");
    assert_eq!(report.reason, StopReason::AlreadyConverged);
    // Empty problem.
    let mut empty: Vec<f64> = Vec::new();
    let report = minimize(&mut empty, |_, _| 3.0, &options, &mut Workspace::new()).expect("solve failed");
    assert_eq!((report.reason, report.energy), (StopReason::AlreadyConverged, 3.0));
}

#[test]
fn line_search_failed_on_a_sign_flipped_gradient() {
    // E = Σ x² but the closure reports −∇E: the "descent" direction climbs.
    for method in METHODS {
        let f = |x: &[f64], g: &mut [f64]| {
            for (gi, xi) in g.iter_mut().zip(x) {
                *gi = -2.0 * xi;
            }
            x.iter().map(|v| v * v).sum()
        };
        let start = vec![1.0, 2.0, 3.0];
        let mut x = start.clone();
        let options = Options::with_method(method);
        let report = minimize(&mut x, f, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::LineSearchFailed);
        assert!(!report.reason.is_converged());
        assert_eq!(report.iterations, 0);
        assert_eq!(x, start, "x must stay at the best point found");
        assert_eq!(report.energy, report.initial_energy);
        assert!(report.evaluations > 1);
        assert!(report.evaluations <= 1 + options.line_search.max_evaluations);
    }
}

#[test]
fn non_finite_region_is_avoided_not_fatal() {
    // E = Σ (x−2)² − ln(1−x), NaN for x ≥ 1; minimiser (3 − √3)/2.
    let f = |x: &[f64], g: &mut [f64]| {
        let mut e = 0.0;
        for (gi, xi) in g.iter_mut().zip(x) {
            e += (xi - 2.0).powi(2) - (1.0 - xi).ln();
            *gi = 2.0 * (xi - 2.0) + 1.0 / (1.0 - xi);
        }
        e
    };
    let target = (3.0 - 3f64.sqrt()) / 2.0;
    for method in [Method::Ncg, Method::Lbfgs] {
        let mut options = Options::with_method(method);
        options.line_search.initial_step = 10.0; // first trial lands at x ≈ 10
        options.stop.gradient_norm = 1e-10;
        options.stop.rel_energy_change = 0.0;
        let mut x = vec![0.0, -1.0, 0.5];
        let report = minimize(&mut x, f, &options, &mut Workspace::new()).expect("solve failed");
        assert_eq!(report.reason, StopReason::GradientNorm, "{method:?}: {report:?}");
        for v in &x {
            assert!((v - target).abs() < 1e-8, "{method:?}: {x:?}");
        }
    }
}
