//! Physics on free surfaces, through the scene format and the full loop (growth → remesh → solve).

use std::path::Path;

use burgeon_engine::Scene;
use burgeon_engine::run::prepare;

fn sim_of(text: &str) -> burgeon_engine::Simulation {
    let path = Path::new("inline.toml");
    let scene = Scene::parse(text, path).expect("scene parses");
    scene.check(text, path).expect("scene is valid");
    prepare(&scene, path).expect("scene prepares")
}

fn run_to_end(sim: &mut burgeon_engine::Simulation, end: f64, dt: f64) {
    let mut t = sim.time();
    while t < end - 1e-12 {
        t = (t + dt).min(end);
        sim.step_to(t).expect("step");
    }
}

#[test]
fn isotropic_growth_of_a_sphere_doubles_its_radius() {
    let mut sim = sim_of(
        r#"
        [shape]
        kind = "icosphere"
        radius = 1.0
        subdivisions = 4
        [material]
        thickness = 0.02
        [[growth]]
        rate = 2.0
        activation = { kind = "constant", duration = 1.0 }
        [time]
        end = 1.0
        "#,
    );
    assert!(sim.mesh().vertex_count() >= 2500);
    let l0 = burgeon_mesh::geometry::mean_edge_length(sim.mesh());
    run_to_end(&mut sim, 1.0, 0.25);
    let mesh = sim.mesh();
    let (lo, hi) = mesh.bbox();
    let c = 0.5 * (lo + hi);
    let r: Vec<f64> = mesh.vertices().map(|v| mesh.position(v).distance(c)).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let (rmin, rmax) = r.iter().fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    println!("vertices {} radius {mean} spread {}", mesh.vertex_count(), (rmax - rmin) / mean);
    assert!((mean - 2.0).abs() < 0.005 * 2.0, "radius {mean}");
    assert!((rmax - rmin) / mean < 0.005, "radial spread {}", (rmax - rmin) / mean);
    let e = sim.energy();
    let scale = 1000.0 * 0.02 * 4.0 * std::f64::consts::PI * 4.0; // Y · area
    println!("energy {e:?} relative {}", e.total() / scale);
    assert!(e.total() / scale < 1e-8, "energy {e:?}");
    let opts = sim.config().remesh.expect("remeshing on");
    let mesh = sim.mesh();
    for ed in mesh.edges() {
        let l = burgeon_mesh::geometry::edge_length(mesh, ed);
        assert!(l >= opts.l_min && l <= opts.l_max, "edge {l} outside [{}, {}] (l0 {l0})", opts.l_min, opts.l_max);
    }
}
