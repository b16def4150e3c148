//! Small mesh generators and helpers shared by the engine's integration tests (no dependency on mesh shapes,
//! so the energy tests pin the kernels on their own).
#![allow(dead_code)]

pub mod crumple;
pub mod hot_region;

use burgeon_engine::energy::{EnergyModel, RestState, Topology};
use burgeon_engine::material::Stiffness;

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, top bits).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// A flat grid in the XZ plane, `n × n` quads split alternately, with in-plane jitter that makes some
/// triangles obtuse.
pub fn grid(n: usize, jitter: f64, seed: u64) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut rng = Lcg(seed);
    let mut x = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let inner = i > 0 && i < n && j > 0 && j < n;
            let (dx, dz) = if inner { (jitter * rng.sym(), jitter * rng.sym()) } else { (0.0, 0.0) };
            x.extend([(i as f64 + dx) / n as f64, 0.0, (j as f64 + dz) / n as f64]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Counter-clockwise seen from +Y in the XZ plane means a → d → c order; keep normals +Y.
            if (i + j) % 2 == 0 {
                f.push([a, d, c]);
                f.push([a, c, b]);
            } else {
                f.push([a, d, b]);
                f.push([b, d, c]);
            }
        }
    }
    (x, f)
}

/// A closed sphere: octahedron subdivided `s` times and projected to radius 1, outward faces.
pub fn octasphere(s: u32) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut pts: Vec<[f64; 3]> =
        vec![[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]];
    let mut faces: Vec<[u32; 3]> =
        vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
    for _ in 0..s {
        let mut mid = std::collections::HashMap::new();
        let mut nf = Vec::new();
        let mut m = |a: u32, b: u32, pts: &mut Vec<[f64; 3]>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (pts[a as usize], pts[b as usize]);
                let c = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0, (p[2] + q[2]) / 2.0];
                let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                pts.push([c[0] / l, c[1] / l, c[2] / l]);
                (pts.len() - 1) as u32
            })
        };
        for f in &faces {
            let ab = m(f[0], f[1], &mut pts);
            let bc = m(f[1], f[2], &mut pts);
            let ca = m(f[2], f[0], &mut pts);
            nf.extend([[f[0], ab, ca], [ab, f[1], bc], [ca, bc, f[2]], [ab, bc, ca]]);
        }
        faces = nf;
    }
    (pts.into_iter().flatten().collect(), faces)
}

/// Adds a random perturbation of amplitude `amp` to every coordinate.
pub fn jitter(x: &mut [f64], amp: f64, seed: u64) {
    let mut rng = Lcg(seed);
    for v in x.iter_mut() {
        *v += amp * rng.sym();
    }
}

/// The hand-built test meshes shared by the energy and Hessian tests: a jittered flat grid (obtuse triangles, a
/// boundary), a curved open patch, a closed sphere and a noisy sphere.
pub fn base_suite() -> Vec<(&'static str, Topology, Vec<f64>)> {
    let mut out = Vec::new();
    let (x, f) = grid(5, 0.35, 7);
    out.push(("jittered grid", Topology::from_faces(x.len() / 3, &f), x));
    let (mut x, f) = grid(4, 0.3, 11);
    jitter(&mut x, 0.05, 3); // lift off the plane: a curved open patch
    out.push(("curved patch", Topology::from_faces(x.len() / 3, &f), x));
    let (x, f) = octasphere(2);
    out.push(("sphere", Topology::from_faces(x.len() / 3, &f), x));
    let (mut x, f) = octasphere(2);
    jitter(&mut x, 0.04, 5);
    out.push(("noisy sphere", Topology::from_faces(x.len() / 3, &f), x));
    out
}

pub fn stiffness() -> Stiffness {
    Stiffness { lambda: 0.8, mu: 1.3, k_bend: 0.07 }
}

/// A model whose rest state equals pose `x` (lengths and curvature), so `x` is stress-free.
pub fn rest_at(topo: &Topology, x: &[f64], stiff: Stiffness) -> EnergyModel {
    let rest_len = topo.edge_lengths(x);
    let probe = EnergyModel::new(
        topo.clone(),
        &RestState { rest_len: rest_len.clone(), rest_curv: vec![0.0; topo.vertex_count] },
        stiff,
    );
    let mut acc = Default::default();
    let (h, _) = burgeon_engine::energy::bending::curvature_and_area(&probe, x, &mut acc);
    EnergyModel::new(topo.clone(), &RestState { rest_len, rest_curv: h }, stiff)
}

/// A model with a perturbed, incompatible rest state (so every term has a non-zero gradient).
pub fn stressed(topo: &Topology, x: &[f64], stiff: Stiffness, seed: u64) -> EnergyModel {
    let mut rng = Lcg(seed);
    let rest_len = topo.edge_lengths(x).into_iter().map(|l| l * (1.0 + 0.15 * rng.sym())).collect();
    let rest_curv = (0..topo.vertex_count).map(|_| 0.5 * rng.sym()).collect();
    EnergyModel::new(topo.clone(), &RestState { rest_len, rest_curv }, stiff)
}

/// `m` with a non-uniform per-vertex rigidity, drawn in [0.3, 2.5) (so every face's mean and every vertex's
/// bending multiplier differ from 1).
pub fn with_rigidity(mut m: EnergyModel, seed: u64) -> EnergyModel {
    let mut rng = Lcg(seed);
    m.rigidity = (0..m.topology.vertex_count).map(|_| 0.3 + 2.2 * rng.next()).collect();
    m
}

pub mod measure;

/// `f` applied to each of `inputs`, each on its own thread, results in input order; a panic in one run is
/// re-raised with its own message. For the long tests whose runs are independent (each run is deterministic
/// whatever the thread count), so they grow side by side instead of one after the other.
pub fn side_by_side<T: Send + Copy, R: Send, const N: usize>(inputs: [T; N], f: impl Fn(T) -> R + Sync) -> Vec<R> {
    std::thread::scope(|s| {
        let f = &f;
        let runs: Vec<_> = inputs.map(|i| s.spawn(move || f(i))).into();
        runs.into_iter().map(|r| r.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}
