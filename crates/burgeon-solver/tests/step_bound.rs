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

    fn max_step(&mut self, x: &[f64], d: &[f64], alpha_max: f64) -> f64 {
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
            bound,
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
        |_: &[f64], _: &[f64], _: f64| 0.0,
        &Options::default(),
        &mut Workspace::new(),
    )
    .expect("valid problem");
    assert_eq!(x, before);
    assert!(!report.reason.is_converged());
}
