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

/// Writes a disk of radius 1 with a per-vertex property `w(ρ)` to a PLY file and returns a scene that grows it
/// by `exp(w)` in length (d = e, weight w) over one time unit, in steps of 0.2.
fn disk_scene(dir: &Path, rings: u32, w: impl Fn(f64) -> f64, extra: &str) -> String {
    let mesh = burgeon_mesh::shapes::disk(1.0, rings).expect("disk");
    let n = mesh.vertex_count();
    let pos = &mesh.positions()[..n];
    let prop: Vec<f64> = pos.iter().map(|p| w((p.x * p.x + p.z * p.z).sqrt())).collect();
    let file = dir.join("disk.ply");
    burgeon_mesh::io::write_ply(&file, pos, &mesh.triangles(), &[("w", &prop)]).expect("write ply");
    format!(
        r#"
        [shape]
        kind = "file"
        path = "{}"
        [initial]
        perturb = 0.001
        seed = 3
        [material]
        thickness = 0.02
        [[growth]]
        region = {{ kind = "property", name = "w" }}
        rate = 2.718281828459045
        activation = {{ kind = "constant", duration = 1.0 }}
        [time]
        end = 1.0
        dt = 0.2
        {extra}
        "#,
        file.display()
    )
}

/// Unit normal of the best plane through points (Newell's method on the ordered loop).
fn loop_normal(pts: &[burgeon_mesh::DVec3]) -> burgeon_mesh::DVec3 {
    let mut n = burgeon_mesh::DVec3::ZERO;
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        n += burgeon_mesh::DVec3::new((a.y - b.y) * (a.z + b.z), (a.z - b.z) * (a.x + b.x), (a.x - b.x) * (a.y + b.y));
    }
    n.normalize()
}

fn rim(sim: &burgeon_engine::Simulation) -> Vec<burgeon_mesh::DVec3> {
    let mesh = sim.mesh();
    let loops = mesh.boundary_loops();
    assert_eq!(loops.len(), 1);
    loops[0].iter().map(|&v| mesh.position(v)).collect()
}

/// Height of the surface above the plane of its rim.
fn cap_height(sim: &burgeon_engine::Simulation) -> f64 {
    let r = rim(sim);
    let c = r.iter().copied().sum::<burgeon_mesh::DVec3>() / r.len() as f64;
    let n = loop_normal(&r);
    let mesh = sim.mesh();
    mesh.vertices().map(|v| (mesh.position(v) - c).dot(n).abs()).fold(0.0, f64::max)
}

#[test]
fn flat_disk_under_uniform_growth_stays_flat_and_scales() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = disk_scene(dir.path(), 10, |_| 1.5f64.ln(), "");
    let mut sim = sim_of(&text);
    run_to_end(&mut sim, 1.0, 0.2);
    let r = rim(&sim);
    let c = r.iter().copied().sum::<burgeon_mesh::DVec3>() / r.len() as f64;
    let radius = r.iter().map(|p| (*p - c).length()).sum::<f64>() / r.len() as f64;
    let h = cap_height(&sim);
    println!("radius {radius} height {h}");
    assert!((radius - 1.5).abs() < 0.005 * 1.5, "rim radius {radius}");
    assert!(h < 0.01, "height {h}");
}

fn conformal_cap(c: f64) -> (f64, f64) {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = disk_scene(dir.path(), 14, move |rho| (c / (1.0 + (c - 1.0) * rho * rho)).ln(), "");
    let mut sim = sim_of(&text);
    run_to_end(&mut sim, 1.0, 0.2);
    (cap_height(&sim), (c - 1.0).sqrt())
}

#[test]
fn conformal_growth_of_a_disk_makes_a_spherical_cap_c125() {
    let (h, expected) = conformal_cap(1.25);
    println!("height {h} expected {expected}");
    assert!((h - expected).abs() < 0.03 * expected, "cap height {h}, expected {expected}");
}

#[test]
fn conformal_growth_of_a_disk_makes_a_spherical_cap_c150() {
    let (h, expected) = conformal_cap(1.5);
    println!("height {h} expected {expected}");
    assert!((h - expected).abs() < 0.03 * expected, "cap height {h}, expected {expected}");
}

/// Sign changes of the rim's height (relative to its mean plane's centre-line) going around the rim.
fn rim_sign_changes(sim: &burgeon_engine::Simulation) -> usize {
    let mesh = sim.mesh();
    // The plane of the inner part of the disk.
    let mat = mesh.vertex_attr_by_name("material").expect("material column");
    let m = mesh.vertex_attr(mat);
    let inner: Vec<_> = mesh
        .vertices()
        .filter(|v| {
            let i = v.index();
            m[3 * i] * m[3 * i] + m[3 * i + 2] * m[3 * i + 2] < 0.25
        })
        .collect();
    let c = inner.iter().map(|&v| mesh.position(v)).sum::<burgeon_mesh::DVec3>() / inner.len() as f64;
    let n =
        inner.iter().map(|&v| burgeon_mesh::geometry::vertex_normal(mesh, v)).sum::<burgeon_mesh::DVec3>().normalize();
    let loops = mesh.boundary_loops();
    let mut rim: Vec<(f64, f64)> = loops[0]
        .iter()
        .map(|&v| {
            let i = v.index();
            (m[3 * i + 2].atan2(m[3 * i]), (mesh.position(v) - c).dot(n))
        })
        .collect();
    rim.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mean = rim.iter().map(|r| r.1).sum::<f64>() / rim.len() as f64;
    let amp = rim.iter().map(|r| (r.1 - mean).abs()).fold(0.0, f64::max);
    let s: Vec<f64> = rim.iter().map(|r| r.1 - mean).filter(|h| h.abs() > 0.05 * amp).collect();
    (0..s.len()).filter(|&i| s[i] * s[(i + 1) % s.len()] < 0.0).count()
}

fn rim_growth(eps: f64) -> usize {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = disk_scene(dir.path(), 14, move |rho| (1.0 + eps * rho.powi(4)).ln(), "");
    let mut sim = sim_of(&text);
    run_to_end(&mut sim, 1.0, 0.2);
    let k = rim_sign_changes(&sim);
    println!("eps {eps}: {k} sign changes, height {}", cap_height(&sim));
    k
}

#[test]
fn rim_growth_makes_the_rim_wave() {
    let small = rim_growth(0.3);
    let large = rim_growth(0.6);
    assert!(small >= 4, "rim growth 0.3: {small} sign changes");
    assert!(large >= small, "more rim growth must not give fewer waves: {large} < {small}");
}

#[test]
fn sphere_with_grown_lengths_but_kept_rest_curvature_matches_the_one_dimensional_minimum() {
    // Rest lengths ×g, κ̄ kept: by symmetry the equilibrium is a sphere of radius r minimising
    // E(r) = g² [A0·2(λ+μ)e² + k_b Σ_v A_v⁰ (H_v⁰)² (1/r − 1)²], e = ((r/g)² − 1)/2 (unit initial radius).
    use burgeon_engine::material::Material;
    use burgeon_engine::{SimConfig, Simulation};
    let g = 1.2;
    let material = Material { young: 1.0, poisson: 0.3, thickness: 0.6, bending_scale: 1.0 };
    let st = material.stiffness();
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere");
    let config = SimConfig { material, ..SimConfig::default() };
    let mut sim = Simulation::new(mesh, Vec::new(), config).expect("simulation");
    let a0: f64 = sim.model().rest_faces.iter().map(|r| r.area).sum();
    let rest = sim.rest_state();
    let bend0: f64 =
        sim.model().rest_vertex_area.iter().zip(&rest.rest_curv).map(|(a, h)| a * h * h).sum::<f64>() * st.k_bend;
    let ne = sim.mesh().edge_count();
    for l in &mut sim.rest_len_mut()[..ne] {
        *l *= g;
    }
    let energy = |r: f64| {
        let e = ((r / g) * (r / g) - 1.0) / 2.0;
        g * g * (a0 * 2.0 * (st.lambda + st.mu) * e * e + bend0 * (1.0 / r - 1.0).powi(2))
    };
    // Golden-section search for the 1-D minimum.
    let (mut lo, mut hi) = (1.0, 1.5);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let (m1, m2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
        if energy(m1) < energy(m2) { hi = m2 } else { lo = m1 }
    }
    let r_star = 0.5 * (lo + hi);
    sim.solve().expect("solve");
    let mesh = sim.mesh();
    let (blo, bhi) = mesh.bbox();
    let c = 0.5 * (blo + bhi);
    let radii: Vec<f64> = mesh.vertices().map(|v| mesh.position(v).distance(c)).collect();
    let mean = radii.iter().sum::<f64>() / radii.len() as f64;
    println!("r* = {r_star}, mean radius {mean}, E(r*) = {}, E = {:?}", energy(r_star), sim.energy());
    assert!(r_star > 1.05 && r_star < g - 0.005, "bending must hold the radius below g: {r_star}");
    assert!((mean - r_star).abs() < 1e-5 * r_star, "radius {mean} vs r* {r_star}");
    let e = sim.energy().total();
    assert!((e - energy(r_star)).abs() < 1e-5 * energy(r_star), "energy {e} vs {}", energy(r_star));
}

#[test]
fn every_solver_reaches_the_same_equilibrium() {
    use burgeon_engine::material::Material;
    use burgeon_engine::scene::{SolverName, SolverSpec};
    use burgeon_engine::{SimConfig, Simulation};
    // Two analytic cases: a sphere with rest lengths ×1.2 and rest curvature kept (closed form above), and a
    // hot region on a sphere (a bulge, no symmetry to help).
    let mut results = Vec::new();
    use burgeon_engine::scene::NewtonHessian;
    let solvers = [
        (SolverName::Ncg, NewtonHessian::GaussNewton),
        (SolverName::Lbfgs, NewtonHessian::GaussNewton),
        (SolverName::Newton, NewtonHessian::Projected),
        (SolverName::Newton, NewtonHessian::GaussNewton),
        (SolverName::Plbfgs, NewtonHessian::GaussNewton),
        (SolverName::Plbfgs, NewtonHessian::Projected),
    ];
    for (method, newton_hessian) in solvers {
        let mut energies = Vec::new();
        for case in 0..2 {
            let mesh = burgeon_mesh::shapes::icosphere(1.0, 2).expect("icosphere");
            let solver = SolverSpec {
                method,
                max_iterations: 200_000,
                rel_energy_change: 0.0,
                max_stress: 1e-10,
                newton_hessian,
                ..SolverSpec::default()
            };
            let material = Material { young: 1.0, poisson: 0.3, thickness: 0.3, bending_scale: 1.0 };
            let mut sim = Simulation::new(mesh, Vec::new(), SimConfig { material, solver, ..SimConfig::default() })
                .expect("simulation");
            let ne = sim.mesh().edge_count();
            let pos: Vec<_> = sim.mesh().positions()[..sim.mesh().vertex_count()].to_vec();
            let edges: Vec<_> = sim.mesh().edges().map(|e| sim.mesh().edge_vertices(e)).collect();
            for (e, l) in sim.rest_len_mut()[..ne].iter_mut().enumerate() {
                let mid = 0.5 * (pos[edges[e][0].index()] + pos[edges[e][1].index()]);
                *l *= if case == 0 {
                    1.2
                } else {
                    1.0 + 0.3 * (-4.0 * (mid - burgeon_mesh::DVec3::Y).length_squared()).exp()
                };
            }
            let report = sim.solve().expect("solve");
            // Near round-off a line search may find no further decrease; that is as converged as it gets.
            assert!(
                report.reason.is_converged() || report.reason == burgeon_solver::StopReason::LineSearchFailed,
                "{method:?} case {case}: {report:?}"
            );
            energies.push(sim.energy().total());
        }
        results.push(((method, newton_hessian), energies));
    }
    for case in 0..2 {
        let reference = results[2].1[case];
        for (method, e) in &results {
            let rel = (e[case] - reference).abs() / reference;
            println!("{method:?} case {case}: energy {} (relative difference to Newton {rel:e})", e[case]);
            assert!(rel < 1e-8, "{method:?} case {case}: {} vs {reference} ({rel:e})", e[case]);
        }
    }
}

#[test]
fn pressure_switched_off_by_its_activation_stops_loading_the_surface() {
    // A growing hot region on a sphere (compressed, so the pressure term pushes it), once with the pressure on
    // for ever and once with `activation` ending it at t = 0.5: the two runs are the same bits before the switch,
    // and after it the second has no load (no pressure energy) and a different shape.
    use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
    use burgeon_engine::material::Material;
    use burgeon_engine::scene::PressureSpec;
    use burgeon_engine::{SimConfig, Simulation};
    let run = |activation: Activation| {
        let mesh = burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere");
        let config = SimConfig {
            material: Material { thickness: 0.02, ..Material::default() },
            sources: vec![GrowthSource {
                region: Region::Sphere { center: [0.0, 1.0, 0.0], radius: 0.5, falloff: 0.2 },
                tensor: Tensor::isotropic(1.5),
                activation: Activation::default(),
            }],
            pressure: PressureSpec { strength: 0.5, activation, ..PressureSpec::default() },
            ..SimConfig::default()
        };
        Simulation::new(mesh, Vec::new(), config).expect("simulation")
    };
    let mut always = run(Activation::default());
    let mut until = run(Activation::Constant { start: 0.0, duration: Some(0.5), intensity: 1.0 });
    for t in [0.2, 0.4] {
        always.step_to(t).expect("step");
        until.step_to(t).expect("step");
    }
    assert!(until.model().pressure.is_some(), "the load is on before t = 0.5");
    assert_eq!(always.pose(), until.pose(), "the same run before the switch");
    assert!(until.energy().pressure != 0.0, "the pressure term acts on the compressed region");
    for t in [0.6, 0.8] {
        always.step_to(t).expect("step");
        until.step_to(t).expect("step");
    }
    assert!(until.model().pressure.is_none(), "the load is off after t = 0.5");
    assert_eq!(until.energy().pressure, 0.0);
    assert!(always.model().pressure.is_some());
    let moved = always.pose().iter().zip(until.pose()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved > 1e-6, "switching the pressure off changes the shape: {moved:e}");
}

#[test]
fn a_non_finite_reference_state_is_a_divergence_error_naming_the_edge() {
    // A blown-up state used to reach the solver and fail on its options ("stop.energy_scale must be finite");
    // it is now refused before the solve, saying what is not finite, where and when.
    use burgeon_engine::{EngineError, SimConfig, Simulation};
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 1).expect("icosphere");
    let mut sim = Simulation::new(mesh, Vec::new(), SimConfig::default()).expect("simulation");
    sim.step_to(0.1).expect("a finite state solves");
    sim.rest_len_mut()[7] = f64::INFINITY;
    match sim.step_to(0.2) {
        Err(e @ EngineError::Diverged { .. }) => {
            let text = e.to_string();
            assert!(text.contains("diverged at t = 0.2") && text.contains("rest length of edge 7"), "{text}");
        }
        other => panic!("expected a divergence error, got {other:?}"),
    }
}

#[test]
fn a_free_surface_grown_by_the_default_solver_does_not_drift() {
    // A slightly rough sphere grown isotropically, free in space: the energy does not see rigid motions, so the
    // preconditioner's factor is (nearly) singular along them, and in `f32` its rounding must not turn into a
    // rigid motion of the surface (the one-ring lumping onto differences once let the pumpkin wander off its axis).
    let mut sim = sim_of(
        r#"
        [shape]
        kind = "icosphere"
        radius = 1.0
        subdivisions = 4
        [initial]
        perturb = 0.01
        [material]
        thickness = 0.05
        [[growth]]
        rate = 1.25
        [time]
        end = 1.0
        "#,
    );
    let centroid = |sim: &burgeon_engine::Simulation| {
        let mesh = sim.mesh();
        let sum = mesh.vertices().fold(burgeon_mesh::DVec3::ZERO, |s, v| s + mesh.position(v));
        sum / mesh.vertex_count() as f64
    };
    let c0 = centroid(&sim);
    run_to_end(&mut sim, 1.0, 0.1);
    let c = centroid(&sim);
    let (lo, hi) = sim.mesh().bbox();
    let radius = 0.25 * ((hi - lo).x + (hi - lo).y);
    println!("centroid moved {:e} (radius {radius})", (c - c0).length());
    assert!(radius > 1.2, "the sphere did not grow: radius {radius}");
    assert!((c - c0).length() < 1e-4 * radius, "the centroid moved {:e}", (c - c0).length());
}

#[test]
fn plbfgs_keeping_its_pairs_between_sub_steps_takes_fewer_iterations_to_the_same_shape() {
    use burgeon_engine::scene::SolverSpec;
    // The hot-region benchmark on a 2.5k-vertex sphere (2 % growth a step, no remeshing), six steps after the
    // first, one at a time as the benchmark times them, with and without `[solver] keep_pairs`.
    let grow = |keep_pairs: bool| {
        let mut sim =
            crate::common::hot_region::hot_region_sphere(4, SolverSpec { keep_pairs, ..SolverSpec::default() });
        sim.step_to(1.0).expect("first step");
        let before = sim.stats().iterations_total;
        for t in 2..=7 {
            sim.step_to(f64::from(t)).expect("step");
        }
        let top = sim.mesh().positions().iter().map(|p| p.y).fold(f64::MIN, f64::max);
        (sim.stats().iterations_total - before, top, sim.stats().unconverged_solves)
    };
    let (kept, kept_top, kept_unconverged) = grow(true);
    let (fresh, fresh_top, fresh_unconverged) = grow(false);
    assert_eq!((kept_unconverged, fresh_unconverged), (0, 0));
    // Measured: 55 iterations against 64 (the tops 2 × 10⁻⁶ apart). Not every schedule gains: stepping to t = 7 in one
    // call, in eight sub-steps of 1.5 % each from extrapolated starts, both took 65.
    assert!(kept < fresh, "{kept} iterations with the pairs kept against {fresh} without");
    // The same bulge, to the solver's tolerance.
    assert!((kept_top - fresh_top).abs() < 1e-4, "tops {kept_top} and {fresh_top}");
    assert!(kept_top > 1.05, "the bulge did not grow ({kept_top})");
}
