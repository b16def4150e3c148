//! Contact benchmarks: the share of a growth step spent in self-contact on the crumpling disk at about 10k
//! vertices (printed, measured on a real step), and criterion timings of the pieces at that state: energy +
//! gradient with and without self-contact, and the continuous collision check of one line search.
//!
//! `cargo bench -p burgeon-engine --bench contact`

use std::hint::black_box;

use burgeon_engine::contact::{self, ContactOptions};
use burgeon_engine::energy::Scratch;
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::{SimConfig, Simulation};
use criterion::{Criterion, criterion_group, criterion_main};

/// The crumpling test's disk (rim log-rate `ln 3`, middle cancelled), `rings` rings.
fn crumpling(rings: u32) -> Simulation {
    let mesh = burgeon_mesh::shapes::disk(1.0, rings).expect("disk");
    let config = SimConfig {
        material: Material { thickness: 0.01, ..Material::default() },
        sources: vec![
            GrowthSource {
                region: Region::Everywhere,
                tensor: Tensor::isotropic(3.0),
                activation: Activation::default(),
            },
            GrowthSource {
                region: Region::Sphere { center: [0.0, 0.0, 0.0], radius: 0.5, falloff: 0.4 },
                tensor: Tensor::isotropic(1.0 / 3.0),
                activation: Activation::default(),
            },
        ],
        solver: SolverSpec { method: SolverName::Lbfgs, ..SolverSpec::default() },
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn options() -> ContactOptions {
    ContactOptions { self_contact: true, thickness: 0.002, band: 0.002, ..ContactOptions::default() }
}

fn self_contact(c: &mut Criterion) {
    // 58 rings: 10,267 vertices. Buckle without contact first (the rim waves before they touch), then grow one
    // more step with self-contact on and report the share of its solve time spent in contact.
    let mut sim = crumpling(58);
    let n = sim.mesh().vertex_count();
    for k in 1..=3 {
        sim.step_to(0.1 * k as f64).expect("step");
    }
    sim.set_contact(options()).expect("the buckled disk does not touch itself yet");
    let before = *sim.stats();
    sim.step_to(0.4).expect("step with self-contact");
    let after = *sim.stats();
    let solve = after.solve_s - before.solve_s;
    let contact_s = after.contact_s - before.contact_s;
    println!(
        "crumpling disk, {n} vertices, one step with self-contact: solve {solve:.2} s, in contact {contact_s:.2} s \
         ({:.0} %), {} iterations over {} sub-steps",
        100.0 * contact_s / solve,
        after.iterations_total - before.iterations_total,
        after.substeps - before.substeps,
    );

    let x = sim.pose();
    let with = sim.model().clone();
    let mut without = with.clone();
    without.contact = None;
    let mut g = vec![0.0; x.len()];
    let mut group = c.benchmark_group("contact-10k");
    group.sample_size(20);
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_elastic", |b| {
        b.iter(|| black_box(without.evaluate(black_box(&x), Some(&mut g), &mut scratch).total()))
    });
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_with_self_contact", |b| {
        b.iter(|| black_box(with.evaluate(black_box(&x), Some(&mut g), &mut scratch).total()))
    });
    let e = with.evaluate(&x, Some(&mut g), &mut Scratch::default());
    assert!(e.total().is_finite());
    let d: Vec<f64> = g.iter().map(|v| -v).collect();
    let m = with.contact.as_ref().expect("contact on");
    let t = &with.topology;
    group.bench_function("continuous_collision_check", |b| {
        b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&x), &d, 1.0)))
    });
    group.finish();
}

criterion_group!(benches, self_contact);
criterion_main!(benches);
