//! The feasible-step bound (`max_step`): every solver keeps every trial point inside the feasible set the bound
//! describes, so a barrier can never be jumped over between two trial points.

use std::cell::RefCell;

use burgeon_solver::{
    Method, NewtonOptions, NewtonWorkspace, Options, PreconditionedLbfgsOptions, SecondOrderObjective, SparsePattern,
    Workspace, minimize_bounded, minimize_lbfgs_preconditioned, minimize_newton,
};

/// `E = Σ (i+1)(x_i − 2)²`, unconstrained minimum at 2; the feasible set is `x_i ≤ 1`, so every unbounded solver
/// would step outside it.
fn energy(x: &[f64], g: &mut [f64]) -> f64 {
    let mut e = 0.0;
    for (i, (xi, gi)) in x.iter().zip(g.iter_mut()).enumerate() {
        let w = (i + 1) as f64;
        e += w * (xi - 2.0) * (xi - 2.0);
        *gi = 2.0 * w * (xi - 2.0);
    }
    e
}

/// Largest `α ≤ alpha_max` with `x + α d ≤ 1` componentwise.
fn bound(x: &[f64], d: &[f64], alpha_max: f64) -> f64 {
    x.iter().zip(d).filter(|(_, di)| **di > 0.0).map(|(xi, di)| (1.0 - xi) / di).fold(alpha_max, f64::min)
}

const N: usize = 6;

fn start() -> Vec<f64> {
    (0..N).map(|i| -1.0 + 0.1 * i as f64).collect()
}

struct Bounded<'a> {
    worst: &'a RefCell<f64>,
}

impl SecondOrderObjective for Bounded<'_> {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        let worst = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut w = self.worst.borrow_mut();
        *w = w.max(worst);
        energy(x, grad)
    }

    fn hessian(&mut self, _x: &[f64], values: &mut [f64]) {
        for (i, v) in values.iter_mut().enumerate() {
            *v = 2.0 * (i + 1) as f64;
        }
    }

    fn max_step(&mut self, x: &[f64], d: &[f64], _alpha_first: f64, alpha_max: f64) -> f64 {
        bound(x, d, alpha_max)
    }
}

#[test]
fn first_order_solvers_never_evaluate_beyond_the_bound() {
    for method in [Method::Ncg, Method::Lbfgs] {
        let worst = RefCell::new(f64::NEG_INFINITY);
        let mut x = start();
        let options = Options::with_method(method);
        let e0 = energy(&x, &mut [0.0; N]);
        let report = minimize_bounded(
            &mut x,
            |x, g| {
                let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let mut w = worst.borrow_mut();
                *w = w.max(m);
                energy(x, g)
            },
            |x: &[f64], d: &[f64], _: f64, alpha_max: f64| bound(x, d, alpha_max),
            &options,
            &mut Workspace::new(),
        )
        .expect("valid problem");
        assert!(*worst.borrow() <= 1.0 + 1e-12, "{method:?} evaluated x = {}", worst.borrow());
        assert!(report.energy < e0, "{method:?} made no progress");
        // The walls are reached: the largest coordinate sits on x = 1.
        assert!(x.iter().copied().fold(f64::NEG_INFINITY, f64::max) > 0.999, "{method:?}: {x:?}");
    }
}

#[test]
fn second_order_solvers_never_evaluate_beyond_the_bound() {
    let pattern = SparsePattern::from_entries(N, (0..N).map(|i| (i, i))).expect("diagonal pattern");
    for preconditioned in [false, true] {
        let worst = RefCell::new(f64::NEG_INFINITY);
        let mut x = start();
        let e0 = energy(&x, &mut [0.0; N]);
        let mut objective = Bounded { worst: &worst };
        let report = if preconditioned {
            let o = PreconditionedLbfgsOptions::default();
            minimize_lbfgs_preconditioned(&mut x, &mut objective, &pattern, &o, &mut NewtonWorkspace::new())
        } else {
            minimize_newton(&mut x, &mut objective, &pattern, &NewtonOptions::default(), &mut NewtonWorkspace::new())
        }
        .expect("valid problem");
        assert!(*worst.borrow() <= 1.0 + 1e-12, "preconditioned {preconditioned}: evaluated x = {}", worst.borrow());
        assert!(report.energy < e0);
        assert!(x.iter().copied().fold(f64::NEG_INFINITY, f64::max) > 0.999, "{x:?}");
    }
}

#[test]
fn a_zero_bound_stops_without_moving() {
    let mut x = start();
    let before = x.clone();
    let report = minimize_bounded(
        &mut x,
        energy,
        |_: &[f64], _: &[f64], _: f64, _: f64| 0.0,
        &Options::default(),
        &mut Workspace::new(),
    )
    .expect("valid problem");
    assert_eq!(x, before);
    assert!(!report.reason.is_converged());
}

/// Records, for a bounded solve, every bound request `(x, d, alpha_first)` and checks that the line search's
/// first trial after it is `x + min(alpha_first, bound) d`. The bound is a wall at `x_i ≤ 3`, beyond the minimum
/// at 2, so that the solve takes many line searches and some are capped.
#[derive(Default)]
struct FirstTrial {
    pending: Option<(Vec<f64>, Vec<f64>, f64)>,
    checked: usize,
}

impl FirstTrial {
    fn request(&mut self, x: &[f64], d: &[f64], alpha_first: f64, alpha_max: f64) -> f64 {
        assert!(alpha_first > 0.0 && alpha_first <= alpha_max, "alpha_first {alpha_first}, alpha_max {alpha_max}");
        let b = x.iter().zip(d).filter(|(_, di)| **di > 0.0).map(|(xi, di)| (3.0 - xi) / di).fold(alpha_max, f64::min);
        self.pending = Some((x.to_vec(), d.to_vec(), alpha_first.min(b)));
        b
    }

    fn evaluate(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        if let Some((x0, d, alpha)) = self.pending.take() {
            for ((xi, ai), di) in x.iter().zip(&x0).zip(&d) {
                assert!((xi - (ai + alpha * di)).abs() <= 1e-12 * (1.0 + ai.abs()), "first trial off x + α d");
            }
            self.checked += 1;
        }
        energy(x, g)
    }
}

impl SecondOrderObjective for FirstTrial {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.evaluate(x, grad)
    }

    fn hessian(&mut self, _x: &[f64], values: &mut [f64]) {
        for (i, v) in values.iter_mut().enumerate() {
            *v = 2.0 * (i + 1) as f64;
        }
    }

    fn max_step(&mut self, x: &[f64], d: &[f64], alpha_first: f64, alpha_max: f64) -> f64 {
        self.request(x, d, alpha_first, alpha_max)
    }
}

#[test]
fn the_bound_is_told_the_line_searchs_first_trial() {
    // A bound that can be widened at a cost (a contact list rebuilt) only needs to reach the first trial, so
    // every solver must pass the step it then tries first.
    for method in [Method::Ncg, Method::Lbfgs] {
        let probe = RefCell::new(FirstTrial::default());
        let mut x = start();
        minimize_bounded(
            &mut x,
            |x, g| probe.borrow_mut().evaluate(x, g),
            |x: &[f64], d: &[f64], first: f64, alpha_max: f64| probe.borrow_mut().request(x, d, first, alpha_max),
            &Options::with_method(method),
            &mut Workspace::new(),
        )
        .expect("valid problem");
        assert!(probe.borrow().checked > 2, "{method:?}: {} line searches checked", probe.borrow().checked);
    }
    let pattern = SparsePattern::from_entries(N, (0..N).map(|i| (i, i))).expect("diagonal pattern");
    for preconditioned in [false, true] {
        let mut probe = FirstTrial::default();
        let mut x = start();
        if preconditioned {
            let o = PreconditionedLbfgsOptions::default();
            minimize_lbfgs_preconditioned(&mut x, &mut probe, &pattern, &o, &mut NewtonWorkspace::new())
        } else {
            minimize_newton(&mut x, &mut probe, &pattern, &NewtonOptions::default(), &mut NewtonWorkspace::new())
        }
        .expect("valid problem");
        assert!(probe.checked > 0, "preconditioned {preconditioned}: no line search checked");
    }
}
