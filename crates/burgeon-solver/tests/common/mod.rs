//! Test problems shared by the integration tests.
#![allow(dead_code)]

use burgeon_solver::{Method, Options};

/// Both methods, for table-driven tests.
pub const METHODS: [Method; 2] = [Method::Ncg, Method::Lbfgs];

/// Tiny deterministic linear congruential generator (Knuth's MMIX constants).
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
}

/// Extended Rosenbrock: Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)², minimum 0 at 1.
pub fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
    g.fill(0.0);
    let mut e = 0.0;
    for i in 0..x.len() - 1 {
        let a = x[i + 1] - x[i] * x[i];
        let b = 1.0 - x[i];
        e += 100.0 * a * a + b * b;
        g[i] += -400.0 * a * x[i] - 2.0 * b;
        g[i + 1] += 200.0 * a;
    }
    e
}

/// Standard Rosenbrock start generalised to n dimensions: (−1.2, 1, −1.2, 1, …).
pub fn rosenbrock_start(n: usize) -> Vec<f64> {
    (0..n).map(|i| if i % 2 == 0 { -1.2 } else { 1.0 }).collect()
}

/// Quadratic ½ (x − c)ᵀ A (x − c) given by a dense row-major SPD matrix.
pub struct Quadratic {
    pub n: usize,
    pub a: Vec<f64>,
    pub c: Vec<f64>,
}

impl Quadratic {
    /// Diagonal with eigenvalues log-spaced in [1, condition].
    pub fn diagonal(n: usize, condition: f64, seed: u64) -> Self {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = eigenvalue(i, n, condition);
        }
        Self::with_matrix(n, a, seed)
    }

    /// Q Λ Qᵀ with Λ log-spaced in [1, condition] and Q a random orthogonal
    /// matrix (Gram–Schmidt of an LCG matrix).
    pub fn rotated(n: usize, condition: f64, seed: u64) -> Self {
        let mut rng = Lcg(seed ^ 0x9e37_79b9_7f4a_7c15);
        let mut q = vec![0.0; n * n]; // columns stored as rows: q[k*n..] is column k
        for k in 0..n {
            let mut v: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
            for _pass in 0..2 {
                for j in 0..k {
                    let qj = &q[j * n..(j + 1) * n];
                    let p: f64 = v.iter().zip(qj).map(|(a, b)| a * b).sum();
                    for (vi, qi) in v.iter_mut().zip(qj) {
                        *vi -= p * qi;
                    }
                }
            }
            let norm = v.iter().map(|t| t * t).sum::<f64>().sqrt();
            for (i, vi) in v.iter().enumerate() {
                q[k * n + i] = vi / norm;
            }
        }
        let mut a = vec![0.0; n * n];
        for k in 0..n {
            let lambda = eigenvalue(k, n, condition);
            let qk = &q[k * n..(k + 1) * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] += lambda * qk[i] * qk[j];
                }
            }
        }
        Self::with_matrix(n, a, seed)
    }

    fn with_matrix(n: usize, a: Vec<f64>, seed: u64) -> Self {
        let mut rng = Lcg(seed);
        let c = (0..n).map(|_| 1.0 + rng.symmetric()).collect();
        Self { n, a, c }
    }

    /// Energy and gradient A (x − c).
    pub fn eval(&self, x: &[f64], g: &mut [f64]) -> f64 {
        let n = self.n;
        let mut e = 0.0;
        for i in 0..n {
            let row = &self.a[i * n..(i + 1) * n];
            let mut gi = 0.0;
            for j in 0..n {
                gi += row[j] * (x[j] - self.c[j]);
            }
            g[i] = gi;
            e += 0.5 * gi * (x[i] - self.c[i]);
        }
        e
    }

    /// max_i |x_i − c_i| / max_i |c_i|.
    pub fn relative_error(&self, x: &[f64]) -> f64 {
        let err = x.iter().zip(&self.c).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        let scale = self.c.iter().fold(0.0_f64, |m, b| m.max(b.abs()));
        err / scale
    }
}

fn eigenvalue(i: usize, n: usize, condition: f64) -> f64 {
    if n == 1 { 1.0 } else { condition.powf(i as f64 / (n - 1) as f64) }
}

/// Defaults for `method` with a gradient-norm tolerance and the energy test
/// switched off, so the reported reason is the gradient test.
pub fn gradient_options(method: Method, tolerance: f64) -> Options {
    let mut o = Options::with_method(method);
    o.stop.gradient_norm = tolerance;
    o.stop.rel_energy_change = 0.0;
    o
}
