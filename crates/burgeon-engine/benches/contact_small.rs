//! Self-contact pieces on a small folded mesh, where the candidate list is rebuilt by the grid search itself
//! (below the outer list's size) and rebuilt most often: the crumpling disk of the contact benchmark with 34 rings
//! (3,571 vertices, the size of the gallery's ruffled mushroom), grown with `plbfgs` until its folds press together
//! (t = 0.7). Criterion times the pieces the 10k benchmark times (`common/pieces.rs`: the energy + gradient with
//! and without self-contact, a line search's collision check and validity bound, a rebuild of the list), in about 80 s (the growth included) instead
//! of the 10k disk's eight minutes, so that work on the rebuilds (on the folding examples nearly all of them give a
//! line search room for its first trial: `summary.json`'s `contact.rebuilds_by_cause`) can be measured quickly.
//!
//! `cargo bench -p burgeon-engine --bench contact_small`

use burgeon_engine::contact::{self, ContactOptions};
use burgeon_engine::scene::SolverName;
use criterion::{Criterion, criterion_group, criterion_main};

#[path = "../tests/common/crumple.rs"]
mod crumple;
#[path = "common/pieces.rs"]
mod pieces;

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
    let model = sim.model();
    let (m, t) = (model.contact.as_ref().expect("contact on"), &model.topology);
    let mut cache = contact::Cache::default();
    cache.rebuild(m, &t.faces, &t.edges, &sim.pose());
    assert_eq!(cache.outer_rebuilds, 0, "a mesh this small is searched by the grid at every rebuild");

    let mut group = c.benchmark_group("contact-3k-folded");
    group.sample_size(30);
    pieces::time_pieces(&mut group, &sim);
    group.finish();
}

criterion_group!(benches, small_disk);
criterion_main!(benches);
