//! Procedural growth (§4.1, §4.2, §5(g)): generations of splitting apexes, random splits from a seed, leaves
//! sprouted by automatic hot curves.

use burgeon_engine::growth::Activation;
use burgeon_engine::material::Material;
use burgeon_engine::remesh::RemeshOptions;
use burgeon_engine::tools::{LeafRule, SplitRule, SpotSpec};
use burgeon_engine::{SimConfig, Simulation};

fn plant(split: SplitRule, leaf: Option<LeafRule>, seed: u64) -> Simulation {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere");
    let l = burgeon_mesh::geometry::mean_edge_length(&mesh);
    let spot = SpotSpec {
        radius: 0.45,
        activation: Activation::default(),
        split: Some(split),
        leaf,
        ..SpotSpec::isotropic([0.0, 1.0, 0.0], 0.45, 2.5)
    };
    let config = SimConfig {
        material: Material { thickness: 0.02, ..Material::default() },
        spots: vec![spot],
        remesh: Some(RemeshOptions { l_min: 0.6 * l, l_max: 1.5 * l, flips: true }),
        max_growth_per_substep: 0.05,
        seed,
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn rule(time: f64, rate: Option<f64>, generations: u32) -> SplitRule {
    SplitRule { time, rate, generations, interval: Some(0.4), count: 2, spread: 0.8, child_radius: 0.7 }
}

fn run(sim: &mut Simulation, end: f64) {
    let mut t = 0.0;
    while t < end - 1e-9 {
        t += 0.1;
        sim.step_to(t).expect("step");
    }
}

#[test]
fn a_generation_cap_gives_k_to_the_generations_apexes() {
    // Exact splits (no rate): generation 0 at t = 0.4, its children 0.4 later, and no further (cap 2).
    let mut sim = plant(rule(0.4, None, 2), None, 1);
    run(&mut sim, 1.5);
    assert_eq!(sim.spots().count(), 4, "2^2 apexes");
    assert_eq!(sim.stats().spot_splits, 3);
    assert!(sim.spots().all(|(_, s)| s.generation == 2));
    // With a random rate so high every window closes at once, the cap still rules: 2^3.
    let mut fast = plant(rule(0.3, Some(1e6), 3), None, 7);
    run(&mut fast, 1.6);
    assert_eq!(fast.spots().count(), 8, "2^3 apexes");
}

#[test]
fn one_seed_gives_one_shape_and_another_seed_another() {
    let go = |seed: u64| {
        let mut sim = plant(rule(0.3, Some(1.5), 3), None, seed);
        run(&mut sim, 1.5);
        let births: Vec<f64> = sim.spots().map(|(_, s)| s.born).collect();
        (sim.pose(), births, sim.stats().spot_splits)
    };
    let (a, births_a, splits_a) = go(11);
    let (b, births_b, splits_b) = go(11);
    assert!(a == b && births_a == births_b && splits_a == splits_b, "same seed, different result");
    let others: Vec<_> = [12u64, 13, 14].iter().map(|&s| go(s)).collect();
    println!("seed 11: {splits_a} splits, births {births_a:?}");
    for (x, births, splits) in &others {
        println!("other seed: {splits} splits, births {births:?}");
        assert!(x.len() != a.len() || *x != a, "another seed gave the same shape");
    }
    assert!(others.iter().any(|o| o.1 != births_a), "the split times should depend on the seed");
}

#[test]
fn a_leaf_rule_sprouts_a_hot_curve_across_the_apex_after_its_age() {
    let leaf = LeafRule {
        age: 0.3,
        min_generation: 1,
        size: 0.3,
        radius: 0.12,
        d_n: 1.8,
        d_t: 1.0,
        delay: 0.1,
        duration: None,
        vertical: [0.0, 1.0, 0.0],
    };
    let mut sim = plant(rule(0.3, None, 1), Some(leaf), 1);
    run(&mut sim, 0.5);
    assert_eq!(sim.curves().count(), 0, "children are born at 0.3; their leaves come at age 0.3");
    run(&mut sim, 1.0);
    assert_eq!(sim.stats().leaves, 2, "one leaf per child of generation 1");
    let spot_pos: Vec<[f64; 3]> = sim.spots().map(|(id, _)| sim.spot_position(id).expect("spot")).collect();
    for (id, c) in sim.curves() {
        let p = sim.curve_positions(id).expect("curve");
        assert_eq!(p.len(), 3);
        assert!(
            matches!(c.activation, Activation::Constant { start, .. } if (start - 0.7).abs() < 1e-9 || start > 0.6)
        );
        // The curve's middle point sits on (what became) an apex.
        let near = spot_pos
            .iter()
            .map(|s| (0..3).map(|i| (s[i] - p[1][i]).powi(2)).sum::<f64>().sqrt())
            .fold(f64::MAX, f64::min);
        assert!(near < 0.3, "leaf curve {id:?} is {near} from every apex");
    }
}
