//! Engine benchmarks: energy+gradient per vertex, one converged growth step, one remesh pass, the Hessian (its
//! pattern and its assembly).
//!
//! Run with `cargo bench -p burgeon-engine --bench engine`. Figures are reported per vertex where that is the
//! natural unit (criterion's throughput in elements = vertices). `converged_growth_step` skips its configurations
//! estimated at more than about five minutes (every solver at 160k vertices) unless `BURGEON_BENCH_FULL=1` is set.

use std::hint::black_box;
use std::time::{Duration, Instant};

use burgeon_engine::Simulation;
use burgeon_engine::energy::{EnergyModel, RestState, Scratch, Topology};
use burgeon_engine::material::Material;
use burgeon_engine::remesh::RemeshOptions;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::sim::on_worker;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

#[path = "../tests/common/hot_region.rs"]
mod hot_region;

fn sphere_model(subdivisions: u32) -> (EnergyModel, Vec<f64>) {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, subdivisions).expect("icosphere");
    let topo = Topology::from_mesh(&mesh);
    let x: Vec<f64> = mesh.positions()[..mesh.vertex_count()].iter().flat_map(|p| p.to_array()).collect();
    // A stressed rest state (lengths grown 5 %, rest curvature 0) so every kernel does its full work.
    let rest = RestState {
        rest_len: topo.edge_lengths(&x).into_iter().map(|l| 1.05 * l).collect(),
        rest_curv: vec![0.0; topo.vertex_count],
    };
    (EnergyModel::new(topo, &rest, Material::default().stiffness()), x)
}

/// Energy+gradient per vertex at 10k and 160k vertices, on rayon pools of 1 and 2 threads (`threads/vertices`).
fn energy_gradient(c: &mut Criterion) {
    let mut g = c.benchmark_group("energy_gradient");
    for s in [5u32, 7] {
        let (model, x) = sphere_model(s);
        let n = model.topology.vertex_count;
        let mut grad = vec![0.0; x.len()];
        let mut scratch = Scratch::default();
        g.throughput(Throughput::Elements(n as u64));
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
            g.bench_with_input(BenchmarkId::new(format!("{threads}t"), n), &n, |b, _| {
                pool.install(|| b.iter(|| black_box(model.evaluate(black_box(&x), Some(&mut grad), &mut scratch))))
            });
        }
    }
    g.finish();
}

fn hot_region_sim(subdivisions: u32) -> Simulation {
    hot_region_sim_with(subdivisions, SolverName::Lbfgs)
}

fn hot_region_sim_with(subdivisions: u32, method: SolverName) -> Simulation {
    hot_region::hot_region_sphere(subdivisions, SolverSpec { method, ..SolverSpec::default() })
}

/// Whether a configuration of [`growth_step`] runs: the ones estimated at more than about five minutes on two
/// cores — every solver at 160k vertices (NCG and L-BFGS: thousands of iterations of ~25 ms per step; Newton:
/// two-ring factorizations of 490k unknowns; `plbfgs`: about 90 s per step, criterion's estimate 15 min) — only
/// with `BURGEON_BENCH_FULL=1`.
fn growth_step_enabled(_method: SolverName, subdivisions: u32) -> bool {
    subdivisions < 7 || std::env::var("BURGEON_BENCH_FULL").is_ok_and(|v| v == "1")
}

/// One converged growth step of the hot-region scene (2 % length growth per step in a ball around the north pole,
/// no remeshing) on icospheres of 2.5k, 10k, 40k and 160k vertices, for each solver: a simulation is warmed up by
/// one step from rest (the first factorization of the second-order methods, untimed), then the next ten steps of
/// that growing surface are timed one by one before a fresh one is started. Prints the iterations per step to stderr. `SKIP` lines name the
/// configurations left out without `BURGEON_BENCH_FULL=1` (see [`growth_step_enabled`]).
fn growth_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("converged_growth_step");
    g.sample_size(10);
    g.sampling_mode(criterion::SamplingMode::Flat);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(5));
    for s in [4u32, 5, 6, 7] {
        for method in [SolverName::Plbfgs, SolverName::Lbfgs, SolverName::Newton, SolverName::Ncg] {
            let n = burgeon_mesh::shapes::icosphere(1.0, s).expect("icosphere").vertex_count();
            let id = BenchmarkId::new(method.as_str(), n);
            if !growth_step_enabled(method, s) {
                eprintln!("SKIP converged_growth_step/{}/{n} (set BURGEON_BENCH_FULL=1)", method.as_str());
                continue;
            }
            let fresh = || {
                let mut sim = hot_region_sim_with(s, method);
                sim.step_to(1.0).expect("warm-up step");
                sim
            };
            let mut sim: Option<Simulation> = None;
            let mut steps = 0usize;
            let mut iterations = 0usize;
            let mut time = 0.0;
            g.bench_function(id, |b| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        // At most 10 timed steps per surface (≤ 22 % growth), then a fresh one (untimed).
                        if sim.as_ref().is_none_or(|sim| sim.time() >= 11.0) {
                            sim = Some(fresh());
                        }
                        let Some(sim) = sim.as_mut() else { unreachable!("just set") };
                        let before = sim.stats().iterations_total;
                        let t = sim.time() + 1.0;
                        let started = Instant::now();
                        sim.step_to(t).expect("step");
                        let dt = started.elapsed();
                        total += dt;
                        steps += 1;
                        iterations += sim.stats().iterations_total - before;
                        time += dt.as_secs_f64();
                    }
                    black_box(total)
                })
            });
            if steps > 0 {
                eprintln!(
                    "converged_growth_step/{}/{n}: {:.1} iterations and {:.1} ms per step (mean of {steps} steps)",
                    method.as_str(),
                    iterations as f64 / steps as f64,
                    1e3 * time / steps as f64
                );
            }
        }
    }
    g.finish();
}

fn remesh_pass(c: &mut Criterion) {
    let mut g = c.benchmark_group("remesh_pass");
    g.sample_size(10);
    let s = 5u32;
    let n = hot_region_sim(s).mesh().vertex_count();
    // Rest lengths grown by 60 % everywhere: every edge is split once.
    let l = burgeon_mesh::geometry::mean_edge_length(hot_region_sim(s).mesh());
    let opts = RemeshOptions { l_min: 0.6 * l, l_max: 1.5 * l, flips: true };
    g.throughput(Throughput::Elements(n as u64));
    // On a worker of rayon's pool, as a simulation step remeshes (`sim::on_worker`).
    g.bench_function(BenchmarkId::new("split_all", n), |b| {
        on_worker(|| {
            b.iter_batched(
                || {
                    let mut sim = hot_region_sim(s);
                    for v in sim.rest_len_mut() {
                        *v *= 1.6;
                    }
                    sim
                },
                |mut sim| black_box(sim.remesh_now(&opts)),
                criterion::BatchSize::LargeInput,
            )
        })
    });
    g.finish();
}

fn hessian_assembly(c: &mut Criterion) {
    use burgeon_engine::energy::hessian::{HessianMode, HessianPattern, assemble_mode};
    let mut g = c.benchmark_group("hessian_assembly");
    g.sample_size(10);
    // Subdivision 5: 10,242 vertices, compressed membrane (every stress matrix negative definite) and H ≠ H̄.
    let (model, x) = sphere_model(5);
    let n = model.topology.vertex_count;
    let pattern = HessianPattern::new(&model.topology);
    let mut values = vec![0.0; pattern.nnz()];
    g.throughput(Throughput::Elements(n as u64));
    // The pattern `plbfgs` builds at every change of topology.
    g.bench_function(BenchmarkId::new("pattern/one_ring", n), |b| {
        b.iter(|| black_box(HessianPattern::one_ring(black_box(&model.topology))))
    });
    let stiff = model.stiffness;
    for (part, stiffness) in [
        ("total", stiff),
        ("membrane", burgeon_engine::material::Stiffness { k_bend: 0.0, ..stiff }),
        ("bending", burgeon_engine::material::Stiffness { lambda: 0.0, mu: 0.0, ..stiff }),
    ] {
        let mut m = model.clone();
        m.stiffness = stiffness;
        for (name, mode) in [
            ("exact", HessianMode::Exact),
            ("projected", HessianMode::Projected),
            ("gauss_newton", HessianMode::GaussNewton),
        ] {
            // On a worker of rayon's pool, as a simulation step assembles it (`sim::on_worker`).
            g.bench_function(BenchmarkId::new(format!("{part}/{name}"), n), |b| {
                on_worker(|| b.iter(|| black_box(assemble_mode(&m, &x, mode, &pattern, &mut values))))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, energy_gradient, growth_step, remesh_pass, hessian_assembly);
criterion_main!(benches);
