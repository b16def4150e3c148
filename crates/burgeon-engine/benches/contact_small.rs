//! Self-contact pieces on a small folded mesh, where the candidate list is rebuilt by the grid search itself
//! (below the outer list's size) and rebuilt most often: the crumpling disk of the contact benchmark with 34 rings
//! (3,571 vertices, the size of the gallery's ruffled mushroom), grown with `plbfgs` until its folds press together
//! (t = 0.7). Criterion times a rebuild of the list, one line search's validity bound from a pose other than the
//! list's, and the energy + gradient with and without self-contact, in about 80 s (the growth included) instead
//! of the 10k disk's eight minutes, so that work on the rebuilds (on the folding examples nearly all of them give a
//! line search room for its first trial: `summary.json`'s `contact.rebuilds_by_cause`) can be measured quickly.
//!
//! `cargo bench -p burgeon-engine --bench contact_small`

use std::hint::black_box;

use burgeon_engine::contact::{self, ContactOptions};
use burgeon_engine::energy::Scratch;
use burgeon_engine::scene::SolverName;
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/crumple.rs"]
mod crumple;

fn small_disk(c: &mut Criterion) {
    let options = ContactOptions { self_contact: true, thickness: 0.002, band: 0.002, ..ContactOptions::default() };
    let mut sim = crumple::crumpling_disk(34, SolverName::Plbfgs, options);
    for k in 1..=7 {
        sim.step_to(0.1 * k as f64).expect("step");
    }
    let s = *sim.stats();
    println!(
        "crumpling disk, {} vertices, plbfgs to t = 0.7: solve {:.2} s, in contact {:.2} s ({:.0} %), {} iterations, \
         {} list rebuilds (by cause {:?})",
        sim.mesh().vertex_count(),
        s.solve_s,
        s.contact_s,
        100.0 * s.contact_s / s.solve_s,
        s.iterations_total,
        sim.contact_rebuilds(),
        sim.contact_rebuild_causes(),
    );
    let x = sim.pose();
    let with = sim.model().clone();
    let mut without = with.clone();
    without.contact = None;
    let m = with.contact.as_ref().expect("contact on");
    let t = &with.topology;
    let mut cache = contact::Cache::default();
    cache.rebuild(m, &t.faces, &t.edges, &x);
    let (pt, ee) = cache.len();
    println!("  candidate list: {pt} vertex–triangle and {ee} edge–edge pairs");
    assert_eq!(cache.outer_rebuilds, 0, "a mesh this small is searched by the grid at every rebuild");

    let mut group = c.benchmark_group("contact-3k-folded");
    group.sample_size(30);
    group.bench_function("candidate_list_rebuild", |b| b.iter(|| cache.rebuild(m, &t.faces, &t.edges, black_box(&x))));
    let mut g = vec![0.0; x.len()];
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_elastic", |b| {
        b.iter(|| black_box(without.evaluate(black_box(&x), Some(&mut g), &mut scratch).total()))
    });
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_with_self_contact", |b| {
        b.iter(|| black_box(with.evaluate(black_box(&x), Some(&mut g), &mut scratch).total()))
    });
    // A line search along the steepest descent, scaled so that its longest move is the list's whole room, from the
    // disk scaled by 0.3 % about its centre: an affine motion beyond the plain rule's room, which the patch bound
    // covers (the bench would time a rebuild otherwise).
    let e = with.evaluate(&x, Some(&mut g), &mut Scratch::default());
    assert!(e.total().is_finite());
    let longest = g.chunks(3).map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
    let d: Vec<f64> = g.iter().map(|v| -m.max_step_length * v / longest).collect();
    let scaled: Vec<f64> = x.iter().map(|v| 1.003 * v).collect();
    let mut off = contact::Cache::default();
    off.rebuild(m, &t.faces, &t.edges, &x);
    let kept = off.rebuilds;
    group.bench_function("validity_bound_off_the_list_pose", |b| {
        b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&scaled), &d, 1.0, 1.0, &mut off)))
    });
    assert_eq!(off.rebuilds, kept, "the scaled pose's line search rebuilt the list");
    group.finish();
}

criterion_group!(benches, small_disk);
criterion_main!(benches);
