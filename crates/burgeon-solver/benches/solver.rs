//! Timing of both methods on a 1000-dimensional ill-conditioned quadratic
//! and on the 100-dimensional extended Rosenbrock function.

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use burgeon_solver::{LineSearchOptions, Method, Options, Workspace, minimize};
use common::{Lcg, METHODS, rosenbrock, rosenbrock_start};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

/// Diagonal quadratic, n = 1000, eigenvalues log-spaced in [1, 1e4].
/// Stored diagonally (the dense helper would be 8 MB and O(n²) per call).
struct Diagonal {
    lambda: Vec<f64>,
    c: Vec<f64>,
}

impl Diagonal {
    fn new(n: usize, condition: f64) -> Self {
        let mut rng = Lcg(7);
        let lambda = (0..n).map(|i| condition.powf(i as f64 / (n - 1) as f64)).collect();
        let c = (0..n).map(|_| 1.0 + rng.symmetric()).collect();
        Self { lambda, c }
    }

    fn eval(&self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut e = 0.0;
        for i in 0..x.len() {
            let r = x[i] - self.c[i];
            g[i] = self.lambda[i] * r;
            e += 0.5 * g[i] * r;
        }
        e
    }
}

fn options(method: Method, gradient_norm: f64) -> Options {
    let mut o = Options::with_method(method);
    o.line_search = LineSearchOptions::for_method(method);
    o.stop.gradient_norm = gradient_norm;
    o.stop.rel_energy_change = 0.0;
    o.stop.max_iterations = 100_000;
    o
}

fn bench_quadratic(c: &mut Criterion) {
    let q = Diagonal::new(1000, 1e4);
    let mut group = c.benchmark_group("quadratic_n1000_cond1e4");
    group.sample_size(10);
    for method in METHODS {
        let o = options(method, 1e-6);
        let mut ws = Workspace::new();
        let mut x = vec![0.0; 1000];
        group.bench_function(BenchmarkId::from_parameter(format!("{method:?}")), |b| {
            b.iter(|| {
                x.fill(0.0);
                let r = minimize(&mut x, |x, g| q.eval(x, g), &o, &mut ws);
                black_box(r.map(|r| r.iterations).unwrap_or(0))
            })
        });
    }
    group.finish();
}

fn bench_rosenbrock(c: &mut Criterion) {
    let mut group = c.benchmark_group("rosenbrock_n100");
    group.sample_size(10);
    for method in METHODS {
        let o = options(method, 1e-8);
        let mut ws = Workspace::new();
        let mut x = rosenbrock_start(100);
        group.bench_function(BenchmarkId::from_parameter(format!("{method:?}")), |b| {
            b.iter(|| {
                x.copy_from_slice(&rosenbrock_start(100));
                let r = minimize(&mut x, rosenbrock, &o, &mut ws);
                black_box(r.map(|r| r.iterations).unwrap_or(0))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_quadratic, bench_rosenbrock);
criterion_main!(benches);
