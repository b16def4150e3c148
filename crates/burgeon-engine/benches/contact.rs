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
use burgeon_engine::energy::Scratch;
use burgeon_engine::scene::SolverName;
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/crumple.rs"]
mod crumple;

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

    let x = sim.pose();
    let with = sim.model().clone();
    let mut without = with.clone();
    without.contact = None;
    let m = with.contact.as_ref().expect("contact on");
    let t = &with.topology;
    let mut cache = contact::Cache::default();
    cache.rebuild(m, &t.faces, &t.edges, &x);
    let (pt, ee) = cache.len();
    println!("  candidate list when touching: {pt} vertex–triangle and {ee} edge–edge pairs");

    let mut g = vec![0.0; x.len()];
    let mut group = c.benchmark_group("contact-10k-touching");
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
    // A line search along the steepest descent, scaled so that its longest move is the list's whole room.
    let longest = g.chunks(3).map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
    let d: Vec<f64> = g.iter().map(|v| -m.max_step_length * v / longest).collect();
    group.bench_function("continuous_collision_check", |b| {
        b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&x), &d, 1.0, 1.0, &mut cache)))
    });
    // The same line search from a pose the list was not built at: the whole disk scaled by 0.3 % about its
    // centre, an affine motion beyond the plain rule's room, so that the patch bound decides (and keeps the
    // list: the bench would time a rebuild otherwise). Before the folds touch, that bound is most of the
    // contact's time.
    let scaled: Vec<f64> = x.iter().map(|v| 1.003 * v).collect();
    let mut off = contact::Cache::default();
    off.rebuild(m, &t.faces, &t.edges, &x);
    let kept = off.rebuilds;
    group.bench_function("validity_bound_off_the_list_pose", |b| {
        b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&scaled), &d, 1.0, 1.0, &mut off)))
    });
    assert_eq!(off.rebuilds, kept, "the scaled pose's line search rebuilt the list");
    // A rebuild fills the list from the outer list (`contact::outer`); a fresh cache searches for an outer list first.
    group.bench_function("candidate_list_rebuild", |b| b.iter(|| cache.rebuild(m, &t.faces, &t.edges, black_box(&x))));
    group.bench_function("outer_list_rebuild", |b| {
        b.iter(|| contact::Cache::default().rebuild(m, &t.faces, &t.edges, black_box(&x)))
    });
    group.finish();
}

criterion_group!(benches, self_contact);
criterion_main!(benches);
