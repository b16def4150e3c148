//! Growth arithmetic through the simulation (time composition, rest curvature) and remeshing of unstressed
//! meshes.

use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::remesh::RemeshOptions;
use burgeon_engine::{SimConfig, Simulation};

fn anisotropic_source(activation: Activation) -> Vec<GrowthSource> {
    vec![
        GrowthSource {
            region: Region::Sphere { center: [0.0, 1.0, 0.0], radius: 0.6, falloff: 0.3 },
            tensor: Tensor { d1: 1.7, d2: 1.1, theta: 0.4 },
            activation,
        },
        GrowthSource {
            region: Region::Everywhere,
            tensor: Tensor::isotropic(0.9),
            activation: Activation::Keyframes { points: vec![[0.0, 0.0], [0.35, 1.0], [1.0, 0.2]] },
        },
    ]
}

fn sim(sources: Vec<GrowthSource>) -> Simulation {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 2).expect("icosphere");
    let config = SimConfig { sources, ..SimConfig::default() };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

#[test]
fn growth_composes_in_time_one_step_equals_ten() {
    let act = Activation::Constant { start: 0.0, duration: None, intensity: 0.8 };
    let mut one = sim(anisotropic_source(act.clone()));
    let mut ten = sim(anisotropic_source(act));
    one.grow_rest_state(0.0, 1.0);
    for k in 0..10 {
        ten.grow_rest_state(k as f64 * 0.1, (k + 1) as f64 * 0.1);
    }
    let (a, b) = (one.rest_state(), ten.rest_state());
    let initial = sim(Vec::new()).rest_state();
    let mut changed = 0;
    for e in 0..a.rest_len.len() {
        let rel = (a.rest_len[e] - b.rest_len[e]).abs() / a.rest_len[e];
        assert!(rel < 1e-12, "edge {e}: {} vs {} ({rel:e})", a.rest_len[e], b.rest_len[e]);
        if (a.rest_len[e] / initial.rest_len[e] - 1.0).abs() > 1e-3 {
            changed += 1;
        }
    }
    assert!(changed > a.rest_len.len() / 4, "growth must change many edges ({changed})");
    for v in 0..a.rest_curv.len() {
        assert!((a.rest_curv[v] - b.rest_curv[v]).abs() < 1e-12 * a.rest_curv[v].abs().max(1.0));
    }
}

#[test]
fn isotropic_growth_scales_rest_lengths_by_g_and_rest_curvature_by_one_over_g() {
    let g = 1.37;
    let mut s = sim(vec![GrowthSource {
        region: Region::Everywhere,
        tensor: Tensor::isotropic(g),
        activation: Activation::default(),
    }]);
    let before = s.rest_state();
    s.grow_rest_state(0.0, 1.0);
    let after = s.rest_state();
    for (a, b) in before.rest_len.iter().zip(&after.rest_len) {
        assert!((b / a - g).abs() < 1e-13);
    }
    for (a, b) in before.rest_curv.iter().zip(&after.rest_curv) {
        assert!((b * g - a).abs() < 1e-13 * a.abs().max(1.0));
    }
}

/// Uniform anisotropic growth of a flat sheet (D1 = 1.3 along x, D2 = 1) with `max_growth` per sub-step;
/// returns the final size and the energy relative to `Y · area`.
fn anisotropic_sheet(max_growth: f64) -> (burgeon_mesh::DVec3, f64) {
    let mesh = burgeon_mesh::shapes::sheet(1.0, 1.0, 8, 8).expect("sheet");
    let config = SimConfig {
        sources: vec![GrowthSource {
            region: Region::Everywhere,
            tensor: Tensor { d1: 1.3, d2: 1.0, theta: 0.0 },
            activation: Activation::Constant { start: 0.0, duration: Some(1.0), intensity: 1.0 },
        }],
        material: Material { thickness: 0.02, ..Material::default() },
        max_growth_per_substep: max_growth,
        ..SimConfig::default()
    };
    let mut s = Simulation::new(mesh, Vec::new(), config).expect("simulation");
    s.step_to(1.0).expect("step");
    let (lo, hi) = s.mesh().bbox();
    (hi - lo, relative_energy(&mut s))
}

#[test]
fn uniform_anisotropic_growth_of_a_sheet_converges_to_the_stretched_shape() {
    // The zero-energy state of uniform growth 𝒰 = diag(1.3, 1) is x ↦ (1.3 x, z). Edge directions rotate while
    // the sheet stretches, and growth reads them once per sub-step (first order in time), so the residual strain
    // is O(sub-step): the shape is right and the energy falls ~4× when the sub-step halves.
    let (size, e_coarse) = anisotropic_sheet(0.02);
    assert!((size.x - 1.3).abs() < 2.6e-3, "width {}", size.x);
    assert!((size.z - 1.0).abs() < 2e-3, "depth {}", size.z);
    assert!(size.y < 1e-9, "stays flat: {}", size.y);
    assert!(e_coarse < 1e-5, "energy {e_coarse:e}");
    let (_, e_fine) = anisotropic_sheet(0.005);
    println!("relative energy {e_coarse:e} (2 % sub-steps) → {e_fine:e} (0.5 %)");
    assert!(e_fine < 0.2 * e_coarse, "first-order convergence: {e_coarse:e} → {e_fine:e}");
}

fn relative_energy(s: &mut Simulation) -> f64 {
    let y = s.config().material.young * s.config().material.thickness;
    let area: f64 = s.model().rest_faces.iter().map(|r| r.area).sum();
    s.energy().total() / (y * area)
}

#[test]
fn remeshing_an_unstressed_flat_mesh_creates_no_stress() {
    let mesh = burgeon_mesh::shapes::disk(1.0, 8).expect("disk");
    let mut s = Simulation::new(mesh, Vec::new(), SimConfig::default()).expect("simulation");
    let l = burgeon_mesh::geometry::mean_edge_length(s.mesh());
    // Bounds that force splits everywhere, then collapses. "Zero" is rounding: a 0.1 % stretch has 2e-6.
    let r = s.remesh_now(&RemeshOptions { l_min: 0.3 * l, l_max: 0.9 * l, flips: true });
    assert!(r.splits > 50, "{r:?}");
    s.mesh().validate().expect("valid after splits");
    assert!(relative_energy(&mut s) < 1e-15, "after splits: {}", relative_energy(&mut s));
    let r = s.remesh_now(&RemeshOptions { l_min: 0.7 * l, l_max: 2.0 * l, flips: true });
    assert!(r.collapses > 20, "{r:?}");
    s.mesh().validate().expect("valid after collapses");
    assert!(relative_energy(&mut s) < 1e-15, "after collapses: {}", relative_energy(&mut s));
}

#[test]
fn remeshing_an_unstressed_sphere_leaves_the_energy_near_zero() {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere");
    let mut s = Simulation::new(mesh, Vec::new(), SimConfig::default()).expect("simulation");
    let l = burgeon_mesh::geometry::mean_edge_length(s.mesh());
    let r = s.remesh_now(&RemeshOptions { l_min: 0.3 * l, l_max: 0.9 * l, flips: true });
    assert!(r.splits > 100, "{r:?}");
    s.mesh().validate().expect("valid");
    let e_after = relative_energy(&mut s);
    // For scale: a 0.1 % uniform stretch.
    let stretch = 0.5 * 1000.0 * 0.01 * (0.001f64 * 2.0).powi(2) / (1000.0 * 0.01);
    println!("energy after remesh {e_after:e} (0.1 % stretch: {stretch:e})");
    assert!(e_after < 1e-3 * stretch, "remesh created stress: {e_after:e}");
    s.solve().expect("solve");
    let e_solved = relative_energy(&mut s);
    assert!(e_solved <= e_after, "the remeshed rest state stays compatible: {e_solved:e}");
}

#[test]
fn huge_growth_in_one_step_is_subdivided_and_stays_stable() {
    // Lengths ×3 in a single step of Δt = 1: the step is cut into ⌈ln 3 / ln 1.02⌉ = 56 sub-steps.
    let mut s = sim(vec![GrowthSource {
        region: Region::Everywhere,
        tensor: Tensor::isotropic(3.0),
        activation: Activation::Constant { start: 0.0, duration: Some(1.0), intensity: 1.0 },
    }]);
    s.step_to(1.0).expect("step");
    assert_eq!(s.stats().steps, 1);
    assert_eq!(s.stats().substeps, (3f64.ln() / 1.02f64.ln()).ceil() as usize);
    let mesh = s.mesh();
    for v in mesh.vertices() {
        let r = mesh.position(v).length();
        assert!((r - 3.0).abs() < 0.01, "vertex {v:?} at radius {r}");
    }
}
