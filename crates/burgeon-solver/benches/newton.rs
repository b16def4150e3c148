//! Regularised Newton (faer sparse Cholesky) against L-BFGS on a 2-D
//! Laplacian-plus-quartic problem with 10k and 100k unknowns:
//! `E(x) = ½ Σ_edges (x_i − x_j)² + Σ_i (½ μ x_i² + ¼ x_i⁴ − b_i x_i)`, whose
//! Hessian `L + diag(μ + 3 x_i²)` is sparse (5-point stencil) and SPD.
//! Prints iteration / evaluation / factorization counts once per size, then
//! times both solvers.

#![allow(missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use burgeon_solver::{
    LineSearchOptions, Method, NewtonOptions, NewtonWorkspace, Options, SecondOrderObjective, SparsePattern, Workspace,
    minimize, minimize_newton,
};
use common::Lcg;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

/// Grid problem on `m × m` nodes.
struct GridQuartic {
    m: usize,
    mu: f64,
    b: Vec<f64>,
    pattern: SparsePattern,
    /// Positions of the diagonal and of the (right, down) neighbour entries.
    diag: Vec<usize>,
    right: Vec<Option<usize>>,
    down: Vec<Option<usize>>,
}

impl GridQuartic {
    fn new(m: usize) -> Self {
        let n = m * m;
        let mut rng = Lcg(42);
        let b = (0..n).map(|_| 2.0 * rng.symmetric()).collect();
        let mut entries = Vec::with_capacity(2 * n);
        for i in 0..n {
            if (i % m) + 1 < m {
                entries.push((i + 1, i));
            }
            if i + m < n {
                entries.push((i + m, i));
            }
        }
        let pattern = SparsePattern::from_entries(n, entries).unwrap_or_else(|e| panic!("{e}"));
        let diag = (0..n).map(|i| pattern.index_of(i, i).unwrap_or(usize::MAX)).collect();
        let right = (0..n).map(|i| if (i % m) + 1 < m { pattern.index_of(i + 1, i) } else { None }).collect();
        let down = (0..n).map(|i| if i + m < n { pattern.index_of(i + m, i) } else { None }).collect();
        Self { m, mu: 1e-2, b, pattern, diag, right, down }
    }
}

impl SecondOrderObjective for GridQuartic {
    fn energy_gradient(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let (m, n) = (self.m, x.len());
        let mut e = 0.0;
        for i in 0..n {
            let xi = x[i];
            e += 0.5 * self.mu * xi * xi + 0.25 * xi.powi(4) - self.b[i] * xi;
            g[i] = self.mu * xi + xi * xi * xi - self.b[i];
        }
        for i in 0..n {
            for j in [((i % m) + 1 < m).then_some(i + 1), (i + m < n).then_some(i + m)].into_iter().flatten() {
                let d = x[i] - x[j];
                e += 0.5 * d * d;
                g[i] += d;
                g[j] -= d;
            }
        }
        e
    }

    fn hessian(&mut self, x: &[f64], values: &mut [f64]) {
        values.fill(0.0);
        for i in 0..x.len() {
            values[self.diag[i]] += self.mu + 3.0 * x[i] * x[i];
            for (slot, j) in [(self.right[i], i + 1), (self.down[i], i + self.m)] {
                if let Some(k) = slot {
                    values[k] -= 1.0;
                    values[self.diag[i]] += 1.0;
                    values[self.diag[j]] += 1.0;
                }
            }
        }
    }
}

/// Both solvers stop at `‖g‖ ≤ 1e-8 ‖g0‖` (g0 at x = 0 is −b).
fn tolerance(problem: &GridQuartic) -> f64 {
    1e-8 * problem.b.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn newton_options(problem: &GridQuartic) -> NewtonOptions {
    let mut o = NewtonOptions::default();
    o.stop.gradient_norm = tolerance(problem);
    o.stop.rel_energy_change = 0.0;
    o
}

fn lbfgs_options(problem: &GridQuartic) -> Options {
    let mut o = Options::with_method(Method::Lbfgs);
    o.line_search = LineSearchOptions::for_method(Method::Lbfgs);
    o.stop.gradient_norm = tolerance(problem);
    o.stop.rel_energy_change = 0.0;
    o.stop.max_iterations = 100_000;
    o
}

fn bench_grid(c: &mut Criterion) {
    let mut group = c.benchmark_group("grid_laplacian_quartic");
    group.sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(5));
    for m in [100, 317] {
        let mut problem = GridQuartic::new(m);
        let n = m * m;
        let pattern = problem.pattern.clone();
        let no = newton_options(&problem);
        let lo = lbfgs_options(&problem);
        let mut nws = NewtonWorkspace::new();
        let mut lws = Workspace::new();

        // One reported run of each.
        let mut x = vec![0.0; n];
        let t = Instant::now();
        let r = minimize_newton(&mut x, &mut problem, &pattern, &no, &mut nws);
        let newton_time = t.elapsed();
        match r {
            Ok(r) => println!(
                "n = {n}: Newton {:?}, {} iterations, {} evaluations, {} factorizations, E = {:.12e}, {:.1} ms \
                 (first solve, symbolic factorization included)",
                r.reason,
                r.iterations,
                r.evaluations,
                r.factorizations,
                r.energy,
                newton_time.as_secs_f64() * 1e3
            ),
            Err(e) => println!("n = {n}: Newton failed: {e}"),
        }
        let mut x = vec![0.0; n];
        let t = Instant::now();
        let r = minimize(&mut x, |x, g| problem.energy_gradient(x, g), &lo, &mut lws);
        let lbfgs_time = t.elapsed();
        match r {
            Ok(r) => println!(
                "n = {n}: L-BFGS {:?}, {} iterations, {} evaluations, E = {:.12e}, {:.1} ms",
                r.reason,
                r.iterations,
                r.evaluations,
                r.energy,
                lbfgs_time.as_secs_f64() * 1e3
            ),
            Err(e) => println!("n = {n}: L-BFGS failed: {e}"),
        }

        group.bench_function(BenchmarkId::new("Newton", n), |bench| {
            bench.iter(|| {
                x.fill(0.0);
                let r = minimize_newton(&mut x, &mut problem, &pattern, &no, &mut nws);
                black_box(r.map(|r| r.iterations).unwrap_or(0))
            })
        });
        group.bench_function(BenchmarkId::new("Lbfgs", n), |bench| {
            bench.iter(|| {
                x.fill(0.0);
                let r = minimize(&mut x, |x, g| problem.energy_gradient(x, g), &lo, &mut lws);
                black_box(r.map(|r| r.iterations).unwrap_or(0))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_grid);
criterion_main!(benches);
