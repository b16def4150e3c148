//! Engine benchmarks: energy+gradient per vertex, one converged growth step, one remesh pass.
//!
//! Run with `cargo bench -p burgeon-engine --bench engine`. Figures are reported per vertex where that is the
//! natural unit (criterion's throughput in elements = vertices).

use std::hint::black_box;

use burgeon_engine::energy::{EnergyModel, RestState, Scratch, Topology};
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::remesh::RemeshOptions;
use burgeon_engine::{SimConfig, Simulation};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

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
    let mesh = burgeon_mesh::shapes::icosphere(1.0, subdivisions).expect("icosphere");
    let config = SimConfig {
        sources: vec![GrowthSource {
            region: Region::Sphere { center: [0.0, 1.0, 0.0], radius: 0.4, falloff: 0.2 },
            tensor: Tensor::isotropic(1.02),
            activation: Activation::default(),
        }],
        material: Material { thickness: 0.02, ..Material::default() },
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn growth_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("converged_growth_step");
    g.sample_size(10);
    for s in [4u32, 5] {
        let base = hot_region_sim(s);
        let n = base.mesh().vertex_count();
        // Report the iteration count once.
        {
            let mut sim = hot_region_sim(s);
            sim.step_to(1.0).expect("step");
            eprintln!("converged step at {n} vertices: {} iterations", sim.stats().iterations_total);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_batched(
                || hot_region_sim(s),
                |mut sim| {
                    sim.step_to(1.0).expect("step");
                    black_box(sim.stats().iterations_total)
                },
                criterion::BatchSize::LargeInput,
            )
        });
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
    g.bench_function(BenchmarkId::new("split_all", n), |b| {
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
            g.bench_function(BenchmarkId::new(format!("{part}/{name}"), n), |b| {
                b.iter(|| black_box(assemble_mode(&m, &x, mode, &pattern, &mut values)))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, energy_gradient, growth_step, remesh_pass, hessian_assembly);
criterion_main!(benches);
