//! Attachments (§2): hard holds never move their held coordinates, soft ones deviate as 1/stiffness, the spring
//! energy has an exact gradient and Hessian, and every solver honours them.

use burgeon_engine::attachments::{AttachmentSpec, Hold, Selection};
use burgeon_engine::energy::attach::Held;
use burgeon_engine::energy::hessian::{self, HessianMode, HessianPattern};
use burgeon_engine::energy::{EnergyModel, RestState, Scratch, Topology};
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::{SimConfig, Simulation};

fn sheet_sim(attachments: Vec<AttachmentSpec>, growth: f64, method: SolverName) -> Simulation {
    let mesh = burgeon_mesh::shapes::sheet(2.0, 2.0, 12, 12).expect("sheet");
    let config = SimConfig {
        material: Material { thickness: 0.02, ..Material::default() },
        sources: vec![GrowthSource {
            region: Region::Sphere { center: [0.0, 0.0, 0.0], radius: 0.6, falloff: 0.3 },
            tensor: Tensor::isotropic(growth),
            activation: Activation::default(),
        }],
        attachments,
        solver: SolverSpec { method, ..SolverSpec::default() },
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn pose(sim: &Simulation) -> Vec<[f64; 3]> {
    sim.pose().chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn boundary(sim: &Simulation) -> Vec<usize> {
    (0..sim.mesh().vertex_count()).filter(|&v| sim.model().topology.boundary[v]).collect()
}

fn spec(select: Selection, hold: Hold, stiffness: Option<f64>) -> AttachmentSpec {
    AttachmentSpec { select, hold, stiffness, motion: None }
}

#[test]
fn hard_pinned_vertices_never_move_with_any_solver() {
    for method in [SolverName::Ncg, SolverName::Lbfgs, SolverName::Newton, SolverName::Plbfgs] {
        let mut sim = sheet_sim(vec![spec(Selection::Boundary, Hold::Point, None)], 1.3, method);
        let start = pose(&sim);
        let b = boundary(&sim);
        for k in 1..=4 {
            sim.step_to(0.25 * k as f64).expect("step");
        }
        let end = pose(&sim);
        let moved =
            b.iter().map(|&v| (0..3).map(|a| (end[v][a] - start[v][a]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
        let inner = (0..end.len())
            .map(|v| (0..3).map(|a| (end[v][a] - start[v][a]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        println!("{method:?}: boundary moved {moved:e}, interior up to {inner:.3}");
        assert!(moved <= 1e-12, "{method:?}: a pinned vertex moved {moved}");
        assert!(inner > 0.05, "{method:?}: nothing grew");
    }
}

#[test]
fn plane_and_line_holds_keep_their_held_coordinates() {
    // The boundary held to the plane y = 0 (1-D), one corner held to the x axis (2-D): growth everywhere.
    let mut sim = sheet_sim(
        vec![
            spec(Selection::Boundary, Hold::Plane { normal: [0.0, 1.0, 0.0] }, None),
            spec(Selection::Vertices { indices: vec![0] }, Hold::Line { direction: [1.0, 0.0, 0.0] }, None),
        ],
        1.3,
        SolverName::Lbfgs,
    );
    let start = pose(&sim);
    let b = boundary(&sim);
    for k in 1..=4 {
        sim.step_to(0.25 * k as f64).expect("step");
    }
    let end = pose(&sim);
    let mut slid: f64 = 0.0;
    for &v in &b {
        assert!((end[v][1] - start[v][1]).abs() <= 1e-12, "vertex {v} left the plane by {}", end[v][1]);
        slid = slid.max((end[v][0] - start[v][0]).abs().max((end[v][2] - start[v][2]).abs()));
    }
    assert!(
        (end[0][1] - start[0][1]).abs() <= 1e-12 && (end[0][2] - start[0][2]).abs() <= 1e-12,
        "corner left its line"
    );
    assert!(slid > 1e-4, "held vertices should slide in their plane (slid {slid})");
}

#[test]
fn soft_attachments_deviate_in_proportion_to_one_over_stiffness() {
    let mut dev = Vec::new();
    for k in [2000.0, 20000.0] {
        let mut sim = sheet_sim(vec![spec(Selection::Boundary, Hold::Point, Some(k))], 1.3, SolverName::Lbfgs);
        let start = pose(&sim);
        let b = boundary(&sim);
        sim.step_to(0.5).expect("step");
        let end = pose(&sim);
        let d = b
            .iter()
            .map(|&v| (0..3).map(|a| (end[v][a] - start[v][a]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        println!("stiffness {k}: largest deviation {d:e}");
        dev.push(d);
    }
    let ratio = dev[0] / dev[1];
    assert!((ratio - 10.0).abs() < 1.0, "deviation ratio {ratio} for a tenfold stiffness");
}

#[test]
fn moving_targets_carry_hard_held_vertices() {
    let mut a = spec(Selection::Boundary, Hold::Point, None);
    a.motion = Some(vec![[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.3, 0.0]]);
    let mut sim = sheet_sim(vec![a], 1.0001, SolverName::Lbfgs);
    let start = pose(&sim);
    sim.step_to(0.5).expect("step");
    let end = pose(&sim);
    for v in boundary(&sim) {
        assert!((end[v][1] - start[v][1] - 0.15).abs() < 1e-12, "vertex {v} at {:?}", end[v]);
    }
}

fn small_model() -> (EnergyModel, Vec<f64>) {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 1).expect("icosphere");
    let topo = Topology::from_mesh(&mesh);
    let x: Vec<f64> = mesh.positions()[..mesh.vertex_count()].iter().flat_map(|p| p.to_array()).collect();
    let rest = RestState {
        rest_len: topo.edge_lengths(&x).into_iter().map(|l| 1.03 * l).collect(),
        rest_curv: vec![0.5; topo.vertex_count],
    };
    let mut m = EnergyModel::new(topo, &rest, Material::default().stiffness());
    let s = 0.5f64.sqrt();
    m.held = vec![
        Held { vertex: 0, c: Held::POINT, target: [0.1, 1.0, 0.0], stiffness: Some(30.0) },
        Held { vertex: 3, c: Held::plane([s, s, 0.0]), target: [0.0, 0.2, 0.1], stiffness: Some(50.0) },
        Held { vertex: 5, c: Held::line([0.0, 0.0, 1.0]), target: [0.3, 0.0, 0.0], stiffness: Some(20.0) },
    ];
    (m, x)
}

#[test]
fn soft_attachment_gradient_and_hessian_match_finite_differences() {
    let (model, x) = small_model();
    let mut scratch = Scratch::default();
    let mut g = vec![0.0; x.len()];
    model.evaluate(&x, Some(&mut g), &mut scratch);
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..x.len() {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[i] += h;
        xm[i] -= h;
        let fd = (model.evaluate(&xp, None, &mut scratch).total() - model.evaluate(&xm, None, &mut scratch).total())
            / (2.0 * h);
        worst = worst.max((fd - g[i]).abs() / g.iter().map(|v| v.abs()).fold(0.0, f64::max));
    }
    assert!(worst < 1e-6, "gradient relative error {worst}");
    assert!(model.evaluate(&x, None, &mut scratch).attachment > 0.0);
    // Exact Hessian (sparse, with the springs) against differences of the gradient.
    let pattern = HessianPattern::new(&model.topology);
    let mut values = vec![0.0; pattern.nnz()];
    hessian::assemble_mode(&model, &x, HessianMode::Exact, &pattern, &mut values);
    let n = x.len();
    let mut dense = vec![0.0; n * n];
    for ((r, c), v) in pattern.entries().zip(&values) {
        dense[r * n + c] = *v;
        dense[c * n + r] = *v;
    }
    let mut worst: f64 = 0.0;
    let scale = dense.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for j in 0..n {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
        model.evaluate(&xp, Some(&mut gp), &mut scratch);
        model.evaluate(&xm, Some(&mut gm), &mut scratch);
        for i in 0..n {
            worst = worst.max(((gp[i] - gm[i]) / (2.0 * h) - dense[i * n + j]).abs() / scale);
        }
    }
    assert!(worst < 1e-6, "Hessian relative error {worst}");
}

#[test]
fn hard_holds_project_the_gradient_and_hessian() {
    let (mut model, x) = small_model();
    let s = 0.5f64.sqrt();
    let n_plane = [s, s, 0.0];
    model.held = vec![
        Held { vertex: 2, c: Held::POINT, target: [0.0; 3], stiffness: None },
        Held { vertex: 4, c: Held::plane(n_plane), target: [0.0; 3], stiffness: None },
    ];
    let mut scratch = Scratch::default();
    let mut g = vec![0.0; x.len()];
    model.evaluate(&x, Some(&mut g), &mut scratch);
    assert_eq!(&g[6..9], &[0.0; 3]);
    let gn = g[12] * n_plane[0] + g[13] * n_plane[1] + g[14] * n_plane[2];
    assert!(gn.abs() < 1e-14, "normal gradient {gn}");
    let pattern = HessianPattern::new(&model.topology);
    let mut values = vec![0.0; pattern.nnz()];
    hessian::assemble_mode(&model, &x, HessianMode::GaussNewton, &pattern, &mut values);
    // Vertex 2's rows couple to nothing but itself; its diagonal block is a positive multiple of I.
    for ((r, c), v) in pattern.entries().zip(&values) {
        let (ru, cv) = (r / 3, c / 3);
        if (ru == 2) != (cv == 2) {
            assert!(v.abs() < 1e-12, "held vertex couples: ({r}, {c}) = {v}");
        }
        if ru == 2 && cv == 2 && r != c {
            assert!(v.abs() < 1e-12);
        }
        if ru == 2 && r == c {
            assert!(*v > 0.0);
        }
    }
}

#[test]
fn painted_attachment_holds_the_vertices_a_stroke_covers() {
    use burgeon_engine::paint::Stroke;
    let stroke: Stroke =
        toml::from_str("samples = [[-1.0, 0.0, -1.0], [1.0, 0.0, -1.0]]\nradius = 0.2\n").expect("stroke");
    let sel = Selection::Painted { strokes: vec![stroke] };
    let mut sim = sheet_sim(vec![spec(sel, Hold::Point, None)], 1.3, SolverName::Lbfgs);
    let before = pose(&sim);
    let held: Vec<usize> = sim.held(0.0).iter().map(|h| h.vertex as usize).collect();
    // The stroke runs along the edge z = −1: exactly the vertices within 0.1 of it (coverage ≥ ½ of a smoothstep
    // of radius 0.2) are held — the first row of the 12 × 12 grid (spacing 1/6).
    let expected: Vec<usize> = (0..before.len()).filter(|&v| before[v][2] < -1.0 + 0.1).collect();
    assert_eq!(held, expected);
    assert_eq!(held.len(), 13);
    sim.step_to(0.5).expect("step");
    let after = pose(&sim);
    for &v in &held {
        assert_eq!(after[v], before[v], "held vertex {v} moved");
    }
    let moved = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
    assert!(after.iter().zip(&before).any(|(a, b)| moved(a, b) > 1e-3), "the rest of the sheet grows");
}
