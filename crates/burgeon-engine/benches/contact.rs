//! Contact benchmarks: the share of growth-step time spent in self-contact on the crumpling disk at about 10k
//! vertices (printed, measured on real steps: before the folds touch, and the first step in which they do), and
//! criterion timings of the pieces at the touching state: energy + gradient with and without self-contact, the
//! continuous collision check of one line search (and its validity bound, from a pose the list was not built at),
//! and a rebuild of the candidate list.
//!
//! `cargo bench -p burgeon-engine --bench contact` (about eight minutes on two cores, five of them L-BFGS's).

use std::hint::black_box;

use burgeon_engine::Simulation;
use burgeon_engine::contact::{self, ContactOptions};
use burgeon_engine::scene::SolverName;
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/crumple.rs"]
mod crumple;
#[path = "common/pieces.rs"]
mod pieces;

/// The crumpling test's disk ([`crumple::crumpling_disk`]) with `rings` rings, self-contact on.
fn crumpling(rings: u32, method: SolverName) -> Simulation {
    crumple::crumpling_disk(rings, method, options())
}

fn options() -> ContactOptions {
    ContactOptions { self_contact: true, thickness: 0.002, band: 0.002, ..ContactOptions::default() }
}

/// Grows `sim` through the steps to `0.1 k`, `k ∈ ks`, and prints their solve time, the part of it in contact and
/// the iterations.
fn steps(sim: &mut Simulation, ks: std::ops::RangeInclusive<u32>, label: &str) {
    let before = *sim.stats();
    let t = 0.1 * *ks.end() as f64;
    for k in ks {
        sim.step_to(0.1 * k as f64).expect("step");
    }
    let after = *sim.stats();
    let solve = after.solve_s - before.solve_s;
    let contact_s = after.contact_s - before.contact_s;
    println!(
        "  {label}, to t = {t:.1}: solve {solve:.2} s, in contact {contact_s:.2} s ({:.0} %), {} iterations, {} \
         list rebuilds so far ({} of them of the outer list; by cause {:?})",
        100.0 * contact_s / solve,
        after.iterations_total - before.iterations_total,
        sim.contact_rebuilds(),
        sim.contact_outer_rebuilds(),
        sim.contact_rebuild_causes(),
    );
    let (a, b) = (after.contact, before.contact);
    println!(
        "    contact time: list rebuilds {:.2} s, barrier energies {:.2} s, list validity and line-search rays {:.2} \
         s, collision checks {:.2} s, Hessian blocks {:.2} s",
        a.rebuild_s - b.rebuild_s,
        a.energy_s - b.energy_s,
        a.validity_s - b.validity_s,
        a.ccd_s - b.ccd_s,
        a.hessian_s - b.hessian_s,
    );
}

fn self_contact(c: &mut Criterion) {
    // 58 rings: 10,267 vertices, self-contact on from the start. The rim buckles out of the plane without touching
    // until t = 0.5 with `plbfgs` (the cost is then the candidate list's upkeep), and the folds meet during the
    // step to t = 0.6. (Where they first meet depends on the path: before the validity bound forgave patches'
    // turns, `plbfgs` took another and they met in the step to 0.5.) `lbfgs` is timed over the first four steps.
    let mut lbfgs = crumpling(58, SolverName::Lbfgs);
    println!("crumpling disk, {} vertices, lbfgs", lbfgs.mesh().vertex_count());
    steps(&mut lbfgs, 1..=4, "before touching");
    let mut sim = crumpling(58, SolverName::Plbfgs);
    println!("crumpling disk, {} vertices, plbfgs (the default solver)", sim.mesh().vertex_count());
    steps(&mut sim, 1..=5, "before touching");
    steps(&mut sim, 6..=6, "touching");

    let mut group = c.benchmark_group("contact-10k-touching");
    group.sample_size(20);
    pieces::time_pieces(&mut group, &sim);
    // `candidate_list_rebuild` filled the list from the outer list (`contact::outer`); a fresh cache searches for
    // an outer list first.
    let (x, model) = (sim.pose(), sim.model());
    let (m, t) = (model.contact.as_ref().expect("contact on"), &model.topology);
    group.bench_function("outer_list_rebuild", |b| {
        b.iter(|| contact::Cache::default().rebuild(m, &t.faces, &t.edges, black_box(&x)))
    });
    group.finish();
}

criterion_group!(benches, self_contact);
criterion_main!(benches);
