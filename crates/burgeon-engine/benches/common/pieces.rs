//! The contact's pieces timed at a simulation's pose, shared by the contact benchmarks (`contact.rs`,
//! `contact_small.rs`, which include this file by path).

use std::hint::black_box;

use burgeon_engine::Simulation;
use burgeon_engine::contact;
use burgeon_engine::energy::Scratch;
use burgeon_engine::sim::on_worker;
use criterion::BenchmarkGroup;
use criterion::measurement::WallTime;

/// Times, in `group`, at `sim`'s pose (self-contact on): the energy + gradient without and with contact, one line
/// search's collision check and its validity bound from a pose the list was not built at, and a rebuild of the
/// candidate list (a fill from the outer list on meshes of 8,000 vertices and more, a grid search below). Prints
/// the list's length. Each piece runs on a worker of rayon's pool, as a simulation step runs it ([`on_worker`]).
pub fn time_pieces(group: &mut BenchmarkGroup<'_, WallTime>, sim: &Simulation) {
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

    let mut g = vec![0.0; x.len()];
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_elastic", |b| {
        on_worker(|| b.iter(|| black_box(without.evaluate(black_box(&x), Some(&mut g), &mut scratch).total())))
    });
    let mut scratch = Scratch::default();
    group.bench_function("energy_gradient_with_self_contact", |b| {
        on_worker(|| b.iter(|| black_box(with.evaluate(black_box(&x), Some(&mut g), &mut scratch).total())))
    });
    let e = with.evaluate(&x, Some(&mut g), &mut Scratch::default());
    assert!(e.total().is_finite());
    // A line search along the steepest descent, scaled so that its longest move is the list's whole room.
    let longest = g.chunks(3).map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
    let d: Vec<f64> = g.iter().map(|v| -m.max_step_length * v / longest).collect();
    group.bench_function("continuous_collision_check", |b| {
        on_worker(|| {
            b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&x), &d, 1.0, 1.0, &mut cache)))
        })
    });
    // The same line search from a pose the list was not built at: the whole surface scaled by 0.3 % about the
    // origin, an affine motion beyond the plain rule's room, so that the patch bound decides (and keeps the list:
    // the bench would time a rebuild otherwise). Before folds touch, that bound is most of the contact's time.
    let scaled: Vec<f64> = x.iter().map(|v| 1.003 * v).collect();
    let mut off = contact::Cache::default();
    off.rebuild(m, &t.faces, &t.edges, &x);
    let kept = off.rebuilds();
    group.bench_function("validity_bound_off_the_list_pose", |b| {
        on_worker(|| {
            b.iter(|| black_box(contact::max_step(m, &t.faces, &t.edges, black_box(&scaled), &d, 1.0, 1.0, &mut off)))
        })
    });
    assert_eq!(off.rebuilds(), kept, "the scaled pose's line search rebuilt the list");
    group.bench_function("candidate_list_rebuild", |b| {
        on_worker(|| b.iter(|| cache.rebuild(m, &t.faces, &t.edges, black_box(&x))))
    });
}
