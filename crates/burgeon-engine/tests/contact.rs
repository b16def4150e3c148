//! Contact (obstacles and self-contact): exact barrier gradients, signed distances of every obstacle kind, a
//! growing sheet dropped onto a box that ends outside it and resting on it, and a crumpling disk that never passes
//! through itself with self-contact on (and does with it off, so the check can fail).

use std::sync::Arc;

use crate::common::crumple;
use approx::assert_relative_eq;
use burgeon_engine::attachments::{AttachmentSpec, Hold, Selection};
use burgeon_engine::contact::{self, Cache, ContactModel, ContactOptions, Obstacle, ObstacleShape, RebuildCauses};
use burgeon_engine::energy::Gravity;
use burgeon_engine::growth::{Activation, GrowthSource, Region, Tensor};
use burgeon_engine::material::Material;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::{SimConfig, Simulation};
use glam::DVec3;

/// The crumpling disk ([`crumple::crumpling_disk`], L-BFGS, thickness and band 0.004) grown in steps of 0.1 to
/// `end`.
fn crumpling_disk(rings: u32, self_contact: bool, end: f64) -> Simulation {
    let contact = ContactOptions { self_contact, thickness: 0.004, band: 0.004, ..ContactOptions::default() };
    let mut sim = crumple::crumpling_disk(rings, SolverName::Lbfgs, contact);
    let mut t = 0.0;
    while t < end - 1e-9 {
        t += 0.1;
        sim.step_to(t).expect("step");
    }
    sim
}

#[test]
fn crumpling_disk_never_passes_through_itself_with_self_contact() {
    let started = std::time::Instant::now();
    let off = crumpling_disk(7, false, 1.2);
    eprintln!("off: {:.1} s, {} vertices", started.elapsed().as_secs_f64(), off.mesh().vertex_count());
    let started = std::time::Instant::now();
    let x = off.pose();
    let hits_off = contact::intersecting_triangle_pairs(&off.model().topology.faces, &x).len();
    eprintln!("self-contact off: {hits_off} intersecting pairs");
    let on = crumpling_disk(7, true, 1.2);
    eprintln!("on: {:.1} s, stats {:?}", started.elapsed().as_secs_f64(), on.stats());
    let x = on.pose();
    let hits_on = contact::intersecting_triangle_pairs(&on.model().topology.faces, &x).len();
    eprintln!("self-contact on: {hits_on} intersecting pairs");
    assert!(hits_off > 0, "the test must be able to fail: without self-contact the disk should intersect itself");
    assert_eq!(hits_on, 0);
    // It crumples in space: a disk left flat buckles and overlaps within its plane, a contact no sheet meets.
    for (name, sim) in [("off", &off), ("on", &on)] {
        let height = sim.pose().chunks(3).map(|p| p[1].abs()).fold(0.0, f64::max);
        assert!(height > 0.3, "self-contact {name}: the disk rose only {height} out of its plane");
    }
    // The contact's time is accounted for, part by part (L-BFGS assembles no Hessian), and none without it.
    let (st, parts) = (on.stats(), on.stats().contact);
    assert!(st.contact_s > 0.0 && st.contact_s < st.solve_s, "{st:?}");
    assert!((parts.total() - st.contact_s).abs() <= 1e-6 * st.contact_s + 1e-6, "{parts:?} against {}", st.contact_s);
    assert!(parts.rebuild_s > 0.0 && parts.energy_s > 0.0 && parts.validity_s > 0.0 && parts.ccd_s > 0.0, "{parts:?}");
    assert_eq!(parts.hessian_s, 0.0);
    assert_eq!(off.stats().contact.total(), 0.0);
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// Central differences of `contact::energy` against its analytic gradient, every coordinate.
fn check_gradient(model: &ContactModel, faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64]) -> f64 {
    let mut cache = Cache::default();
    let mut g = vec![0.0; x.len()];
    let e0 = contact::energy(model, faces, edges, x, Some(&mut g), &mut cache);
    assert!(e0.is_finite() && e0 > 0.0, "the configuration must be inside the band (energy {e0})");
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    let scale = g.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for i in 0..x.len() {
        let mut xp = x.to_vec();
        xp[i] += h;
        let ep = contact::energy(model, faces, edges, &xp, None, &mut Cache::default());
        xp[i] -= 2.0 * h;
        let em = contact::energy(model, faces, edges, &xp, None, &mut Cache::default());
        let fd = (ep - em) / (2.0 * h);
        worst = worst.max((fd - g[i]).abs() / scale);
    }
    worst
}

fn model(obstacles: Vec<ObstacleShape>, self_contact: bool) -> ContactModel {
    ContactModel {
        obstacles: Arc::new(obstacles.iter().map(|o| Obstacle::new(o).expect("obstacle")).collect()),
        thickness: 0.01,
        band: 0.05,
        kappa: 3.0,
        self_contact,
        max_step_length: 1.0,
        affine_validity: true,
    }
}

#[test]
fn obstacle_barrier_gradient_matches_finite_differences() {
    let shapes = vec![
        ObstacleShape::Plane { point: [0.0, -0.03, 0.0], normal: [0.1, 1.0, 0.0] },
        ObstacleShape::Sphere { center: [0.0, -1.03, 0.0], radius: 1.0 },
        ObstacleShape::Box {
            center: [0.0, -0.53, 0.0],
            half_extents: [2.0, 0.5, 2.0],
            rotation_deg: Some([0.0, 0.0, 3.0]),
        },
        ObstacleShape::Capsule { a: [-1.0, -0.53, 0.0], b: [1.0, -0.53, 0.2], radius: 0.5 },
    ];
    for shape in shapes {
        let m = model(vec![shape.clone()], false);
        let mut seed = 7;
        // Points scattered just above y = 0, a few inside each barrier's band.
        let x: Vec<f64> =
            (0..12).flat_map(|_| [0.3 * lcg(&mut seed), 0.02 * lcg(&mut seed).abs(), 0.3 * lcg(&mut seed)]).collect();
        let err = check_gradient(&m, &[], &[], &x);
        assert!(err < 1e-6, "{shape:?}: relative gradient error {err:e}");
    }
}

#[test]
fn self_contact_gradient_matches_finite_differences() {
    // Two separate triangles facing each other at a distance inside the band: point–triangle pairs both ways and
    // crossing edge–edge pairs.
    let faces = [[0, 1, 2], [3, 4, 5]];
    let edges = [[0, 1], [1, 2], [2, 0], [3, 4], [4, 5], [5, 3]];
    let x = vec![
        0.0, 0.0, 0.0, 1.0, 0.0, 0.05, 0.1, 1.0, -0.02, //
        0.3, 0.03, -0.5, 0.35, 0.04, 0.8, -0.4, 0.035, 0.3,
    ];
    let m = model(Vec::new(), true);
    let err = check_gradient(&m, &faces, &edges, &x);
    assert!(err < 1e-6, "relative gradient error {err:e}");
}

#[test]
fn barrier_is_zero_beyond_the_band_and_infinite_at_the_thickness() {
    let b = |s: f64| contact::barrier(s, 0.1);
    assert_eq!(b(0.1), Some((0.0, 0.0, 0.0)));
    assert_eq!(b(0.5), Some((0.0, 0.0, 0.0)));
    assert_eq!(b(0.0), None);
    assert_eq!(b(-0.01), None);
    let (e, d, h) = b(0.05).expect("inside the band");
    assert!(e > 0.0 && d < 0.0 && h > 0.0);
    // C¹ at the band edge: value and slope go to 0.
    let (e, d, _) = b(0.1 - 1e-6).expect("inside the band");
    assert!(e < 1e-11 && d.abs() < 1e-5);
}

#[test]
fn obstacle_signed_distances() {
    let p = DVec3::new(0.3, 0.7, -0.2);
    let cases: Vec<(ObstacleShape, f64)> = vec![
        (ObstacleShape::Plane { point: [0.0, 0.5, 0.0], normal: [0.0, 2.0, 0.0] }, 0.2),
        (ObstacleShape::Sphere { center: [0.0, 0.0, 0.0], radius: 0.5 }, (0.09f64 + 0.49 + 0.04).sqrt() - 0.5),
        (ObstacleShape::Box { center: [0.0, 0.0, 0.0], half_extents: [1.0, 0.5, 1.0], rotation_deg: None }, 0.2),
        (ObstacleShape::Box { center: [0.0, 0.0, 0.0], half_extents: [1.0, 1.0, 1.0], rotation_deg: None }, -0.3),
        (ObstacleShape::Capsule { a: [0.0, 0.0, -0.2], b: [1.0, 0.0, -0.2], radius: 0.25 }, 0.45),
    ];
    for (shape, expected) in cases {
        let o = Obstacle::new(&shape).expect("obstacle");
        let (d, n) = o.signed_distance(p);
        assert!((d - expected).abs() < 1e-12, "{shape:?}: {d} vs {expected}");
        // The gradient: stepping along it changes the distance at unit rate.
        let (d2, _) = o.signed_distance(p + 1e-6 * n);
        assert!(((d2 - d) / 1e-6 - 1.0).abs() < 1e-5, "{shape:?}");
        assert!(o.distance_lower_bound(p) <= d.max(0.0) + 1e-12);
    }
}

#[test]
fn closed_mesh_obstacle_knows_inside_from_outside() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/assets/cube.obj");
    let o =
        Obstacle::new(&ObstacleShape::Mesh { path, scale: Some(2.0), offset: Some([0.0, 1.0, 0.0]) }).expect("cube");
    // The cube spans [-1, 1] × [0, 2] × [-1, 1].
    let (d, n) = o.signed_distance(DVec3::new(0.0, 2.5, 0.2));
    assert!((d - 0.5).abs() < 1e-12 && (n - DVec3::Y).length() < 1e-12, "{d} {n}");
    let (d, _) = o.signed_distance(DVec3::new(0.2, 1.7, 0.1));
    assert!((d + 0.3).abs() < 1e-12, "inside: {d}");
    assert!(Obstacle::new(&ObstacleShape::Mesh { path: "missing.obj".into(), scale: None, offset: None }).is_err());
}

/// `text` written to a fresh OBJ file of this test process (removed by the caller).
fn obj_file(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("burgeon-contact-{}-{name}.obj", std::process::id()));
    std::fs::write(&path, text).expect("write obj");
    path
}

/// The unit cube of `tests/assets/cube.obj`, with its faces rewritten by `f` (each line `f a b c`, 1-based).
fn cube_with(f: impl Fn(&[u32; 3]) -> Vec<[u32; 3]>) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/assets/cube.obj");
    let text = std::fs::read_to_string(path).expect("cube.obj");
    let mut out = String::new();
    for line in text.lines() {
        match line.strip_prefix("f ") {
            Some(rest) => {
                let v: Vec<u32> = rest.split_whitespace().map(|t| t.parse().expect("index")).collect();
                for t in f(&[v[0], v[1], v[2]]) {
                    out.push_str(&format!("f {} {} {}\n", t[0], t[1], t[2]));
                }
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out
}

fn mesh_obstacle(path: &std::path::Path) -> Result<Obstacle, burgeon_engine::contact::ObstacleError> {
    Obstacle::new(&ObstacleShape::Mesh { path: path.to_path_buf(), scale: None, offset: None })
}

#[test]
fn mesh_obstacles_that_enclose_no_solid_are_refused_saying_what_is_wrong() {
    let flipped = std::sync::atomic::AtomicBool::new(false);
    let cases = [
        ("open", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_string(), "not closed"),
        ("holed", cube_with(|t| if *t == [2, 7, 6] { vec![] } else { vec![*t] }), "not closed"),
        (
            "flipped",
            cube_with(|t| {
                if *t == [2, 7, 6] && !flipped.swap(true, std::sync::atomic::Ordering::Relaxed) {
                    vec![[2, 6, 7]]
                } else {
                    vec![*t]
                }
            }),
            "not wound consistently",
        ),
        ("fin", cube_with(|t| if *t == [2, 7, 6] { vec![*t, [2, 7, 6], [2, 6, 7]] } else { vec![*t] }), "manifold"),
        ("flat", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n".to_string(), "no volume"),
        ("pinched", "v 0 0 0\nv 1 0 0\nv 1 0 0\nf 1 2 3\n".to_string(), "same point"),
    ];
    for (name, text, expected) in cases {
        let path = obj_file(name, &text);
        let result = mesh_obstacle(&path);
        std::fs::remove_file(&path).ok();
        let e = result.expect_err(name).to_string();
        assert!(e.contains(expected) && e.contains(&path.display().to_string()), "{name}: {e}");
    }
}

#[test]
fn an_inward_wound_or_seam_split_mesh_obstacle_knows_inside_from_outside() {
    let cube = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/assets/cube.obj");
    let reference = mesh_obstacle(&cube).expect("cube");
    // Every triangle wound the other way (normals inward): rewound.
    let inverted = obj_file("inverted", &cube_with(|t| vec![[t[0], t[2], t[1]]]));
    // Every triangle with corners of its own (as an exporter splitting vertices along seams writes them): welded.
    let text = std::fs::read_to_string(&cube).expect("cube.obj");
    let corners: Vec<&str> = text.lines().filter(|l| l.starts_with("v ")).collect();
    let mut split = String::new();
    let mut k = 0;
    for line in text.lines().filter(|l| l.starts_with("f ")) {
        for i in line[2..].split_whitespace() {
            split.push_str(corners[i.parse::<usize>().expect("index") - 1]);
            split.push('\n');
        }
        split.push_str(&format!("f {} {} {}\n", k + 1, k + 2, k + 3));
        k += 3;
    }
    let split = obj_file("split", &split);
    for path in [inverted, split] {
        let o = mesh_obstacle(&path);
        std::fs::remove_file(&path).ok();
        let o = o.expect("a closed cube");
        for p in [DVec3::new(0.0, 0.9, 0.1), DVec3::new(0.1, 0.2, -0.3), DVec3::new(-0.7, 0.0, 0.6)] {
            let ((d, n), (d0, n0)) = (o.signed_distance(p), reference.signed_distance(p));
            assert!((d - d0).abs() < 1e-12 && (n - n0).length() < 1e-12, "{}: {d} {n} vs {d0} {n0}", path.display());
        }
    }
}

#[test]
fn bad_obstacle_parameters_are_refused_by_name() {
    let e = Obstacle::new(&ObstacleShape::Sphere { center: [0.0; 3], radius: -1.0 }).expect_err("negative radius");
    assert!(e.to_string().contains("radius"), "{e}");
    let e = Obstacle::new(&ObstacleShape::Box { center: [0.0; 3], half_extents: [1.0, 0.0, 1.0], rotation_deg: None })
        .expect_err("flat box");
    assert!(e.to_string().contains("half_extents[1]"), "{e}");
    let e = Obstacle::new(&ObstacleShape::Plane { point: [0.0; 3], normal: [0.0; 3] }).expect_err("no normal");
    assert!(e.to_string().contains("normal"), "{e}");
}

/// A sheet of side 1.6 at height 0.1 above a box whose top is at y = 0 (side 1), falling under gravity while it
/// grows by 20 %.
fn dropped_sheet(method: SolverName) -> Simulation {
    let mut mesh = burgeon_mesh::shapes::sheet(1.6, 1.6, 16, 16).expect("sheet");
    for v in mesh.vertices().collect::<Vec<_>>() {
        let p = mesh.position(v);
        mesh.set_position(v, p + DVec3::new(0.0, 0.1, 0.0));
    }
    let config = SimConfig {
        material: Material { thickness: 0.01, ..Material::default() },
        sources: vec![GrowthSource {
            region: Region::Everywhere,
            tensor: Tensor::isotropic(1.2),
            activation: Activation::default(),
        }],
        gravity: Some(Gravity { acceleration: [0.0, -9.81, 0.0], areal_density: 0.05 }),
        obstacles: vec![ObstacleShape::Box {
            center: [0.0, -0.5, 0.0],
            half_extents: [0.5, 0.5, 0.5],
            rotation_deg: None,
        }],
        contact: ContactOptions { thickness: 0.005, band: 0.01, ..ContactOptions::default() },
        // A pin through the middle: nothing else keeps a frictionless sheet from sliding off the box.
        attachments: vec![AttachmentSpec {
            select: Selection::Region {
                region: Region::Sphere { center: [0.0, 0.1, 0.0], radius: 0.01, falloff: 0.0 },
            },
            hold: Hold::Line { direction: [0.0, 1.0, 0.0] },
            stiffness: None,
            motion: None,
        }],
        solver: SolverSpec { method, ..SolverSpec::default() },
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(mesh, Vec::new(), config).expect("simulation");
    for k in 1..=5 {
        sim.step_to(0.2 * k as f64).expect("step");
    }
    sim
}

#[test]
fn growing_sheet_dropped_onto_a_box_rests_on_it_and_never_enters_it() {
    for method in [SolverName::Plbfgs, SolverName::Newton] {
        let sim = dropped_sheet(method);
        let o = Obstacle::new(&ObstacleShape::Box {
            center: [0.0, -0.5, 0.0],
            half_extents: [0.5, 0.5, 0.5],
            rotation_deg: None,
        })
        .expect("box");
        let x = sim.pose();
        let mut closest = f64::INFINITY;
        let mut lowest = f64::INFINITY;
        for p in x.chunks(3) {
            let (d, _) = o.signed_distance(DVec3::new(p[0], p[1], p[2]));
            closest = closest.min(d);
            lowest = lowest.min(p[1]);
        }
        eprintln!("{method:?}: closest {closest}, lowest {lowest}");
        assert!(closest >= 0.005 - 1e-6, "{method:?}: a vertex is {closest} from the box");
        // Resting: the sheet touches the box (inside the barrier band) and its overhang hangs below the top.
        assert!(closest < 0.005 + 0.01, "{method:?}: the sheet floats {closest} above the box");
        assert!(lowest < -0.1, "{method:?}: the overhang does not drape (lowest y {lowest})");
    }
}

#[test]
fn a_start_inside_an_obstacle_is_refused() {
    let mesh = burgeon_mesh::shapes::sheet(1.0, 1.0, 4, 4).expect("sheet");
    let config = SimConfig {
        obstacles: vec![ObstacleShape::Sphere { center: [0.0, 0.0, 0.0], radius: 0.2 }],
        ..SimConfig::default()
    };
    let e = Simulation::new(mesh, Vec::new(), config).err().expect("refused");
    assert!(e.to_string().contains("obstacle 0") && e.to_string().contains("inside"), "{e}");
}

#[test]
fn a_self_contact_reach_near_the_edge_length_is_refused() {
    // Edges of 0.25 and 0.35 (mean about 0.28): a reach of 0.13 is accepted, 0.15 is not.
    let sheet = || burgeon_mesh::shapes::sheet(1.0, 1.0, 4, 4).expect("sheet");
    let with = |thickness: f64, band: f64| SimConfig {
        contact: ContactOptions { self_contact: true, thickness, band, ..ContactOptions::default() },
        ..SimConfig::default()
    };
    Simulation::new(sheet(), Vec::new(), with(0.03, 0.1)).expect("a reach under half the mean edge");
    let e = Simulation::new(sheet(), Vec::new(), with(0.05, 0.1)).err().expect("refused");
    assert!(e.to_string().contains("thickness + band (0.15") && e.to_string().contains("mean edge length"), "{e}");
    // Without self-contact the reach concerns obstacles only, not the mesh's own triangles.
    let off =
        SimConfig { contact: ContactOptions { self_contact: false, ..with(0.05, 0.1).contact }, ..with(0.0, 0.0) };
    Simulation::new(sheet(), Vec::new(), off).expect("no self-contact");
}

const CONTACT_SCENE: &str = r#"
[shape]
kind = "sheet"
width = 1.0
depth = 1.0
nx = 4
nz = 4

[gravity]
areal_density = 0.1

[[obstacle]]
kind = "sphere"
center = [0.0, -1.0, 0.0]
radius = 0.5

[contact]
thickness = 0.01
self = true

[[attach]]
select = { kind = "painted", strokes = [{ samples = [[-0.5, 0.0, -0.5], [0.5, 0.0, -0.5]], radius = 0.2 }] }

[time]
end = 0.1
"#;

#[test]
fn scene_tables_for_contact_parse_and_check() {
    use burgeon_engine::scene::Scene;
    let file = std::path::Path::new("scene.toml");
    let scene = Scene::parse(CONTACT_SCENE, file).expect("parses");
    scene.check(CONTACT_SCENE, file).expect("checks");
    assert_eq!(scene.obstacle, vec![ObstacleShape::Sphere { center: [0.0, -1.0, 0.0], radius: 0.5 }]);
    assert!(scene.contact.self_contact && scene.contact.thickness == 0.01);
    let g = scene.gravity.expect("gravity");
    assert_eq!((g.acceleration, g.areal_density), ([0.0, -9.81, 0.0], 0.1));
    // A bad obstacle is refused by key, before anything runs.
    let bad = CONTACT_SCENE.replace("radius = 0.5", "radius = -0.5");
    let scene = Scene::parse(&bad, file).expect("parses");
    let e = scene.check(&bad, file).expect_err("negative radius");
    assert!(e.to_string().contains("obstacle[0]") && e.to_string().contains("radius"), "{e}");
    let bad = CONTACT_SCENE.replace("kind = \"sphere\"", "kind = \"cone\"");
    assert!(Scene::parse(&bad, file).is_err());
    let bad = CONTACT_SCENE.replace("thickness = 0.01", "thickness = 0.0");
    let scene = Scene::parse(&bad, file).expect("parses");
    let e = scene.check(&bad, file).expect_err("zero thickness");
    assert!(e.to_string().contains("contact.thickness"), "{e}");
}

/// Two wavy sheets of `n × n` vertices in the xz-plane, one at `y = 0` and one at `y = gap`, jittered: faces,
/// edges (each once, smaller index first) and positions.
fn two_sheets(n: u32, gap: f64, seed: u64) -> (Vec<[u32; 3]>, Vec<[u32; 2]>, Vec<f64>) {
    let mut s = seed;
    let mut x = Vec::new();
    let mut faces = Vec::new();
    for layer in 0..2u32 {
        let base = layer * n * n;
        for i in 0..n {
            for j in 0..n {
                let (u, v) = (i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64);
                let wave = 0.03 * (7.0 * u).sin() * (5.0 * v).cos();
                let h = 0.3 / n as f64;
                x.extend([u + h * lcg(&mut s), layer as f64 * gap + wave + 0.2 * h * lcg(&mut s), v + h * lcg(&mut s)]);
                if i + 1 < n && j + 1 < n {
                    let (a, b, c, d) =
                        (base + i * n + j, base + (i + 1) * n + j, base + (i + 1) * n + j + 1, base + i * n + j + 1);
                    faces.push([a, b, c]);
                    faces.push([a, c, d]);
                }
            }
        }
    }
    let mut edges: Vec<[u32; 2]> = faces
        .iter()
        .flat_map(|f| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]])
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    (faces, edges, x)
}

fn at(x: &[f64], v: u32) -> DVec3 {
    let i = 3 * v as usize;
    DVec3::new(x[i], x[i + 1], x[i + 2])
}

/// Every non-incident vertex–triangle pair and every edge–edge pair sharing no vertex closer than `limit`, by
/// brute force, with the smallest distance over all of them.
fn close_pairs(faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64], limit: f64) -> (Vec<[u32; 2]>, Vec<[u32; 2]>, f64) {
    let n = (x.len() / 3) as u32;
    let (mut pt, mut ee, mut closest) = (Vec::new(), Vec::new(), f64::INFINITY);
    for (fi, f) in faces.iter().enumerate() {
        for v in (0..n).filter(|v| !f.contains(v)) {
            let d = contact::geometry::point_triangle_distance(at(x, v), at(x, f[0]), at(x, f[1]), at(x, f[2]));
            closest = closest.min(d);
            if d < limit {
                pt.push([v, fi as u32]);
            }
        }
    }
    for (a, ea) in edges.iter().enumerate() {
        for (b, eb) in edges.iter().enumerate().skip(a + 1) {
            if ea.iter().any(|v| eb.contains(v)) {
                continue;
            }
            let d = contact::geometry::segment_segment_distance(at(x, ea[0]), at(x, ea[1]), at(x, eb[0]), at(x, eb[1]));
            closest = closest.min(d);
            if d < limit {
                ee.push([a as u32, b as u32]);
            }
        }
    }
    (pt, ee, closest)
}

fn sheet_model(max_step_length: f64) -> ContactModel {
    ContactModel {
        obstacles: Arc::new(Vec::new()),
        thickness: 0.01,
        band: 0.02,
        kappa: 1.0,
        self_contact: true,
        max_step_length,
        affine_validity: true,
    }
}

/// [`sheet_model`] with the list's validity by the plain Verlet rule only (as for the first-order solvers).
fn plain_sheet_model(max_step_length: f64) -> ContactModel {
    ContactModel { affine_validity: false, ..sheet_model(max_step_length) }
}

#[test]
fn candidate_list_holds_exactly_the_pairs_within_its_limit() {
    // The list's limit is ξ + ŝ + m with m = 2 · max_step_length = 0.06: 0.09, which the sheets' waves and
    // jitter straddle (the sheets are 0.07 apart, the edges about 0.07 long).
    let (faces, edges, x) = two_sheets(15, 0.07, 11);
    let model = sheet_model(0.03);
    let mut cache = Cache::default();
    cache.rebuild(&model, &faces, &edges, &x);
    let (pt, ee, _) = close_pairs(&faces, &edges, &x, 0.09);
    let (mut got_pt, mut got_ee) = (cache.pairs().0.to_vec(), cache.pairs().1.to_vec());
    got_pt.sort_unstable();
    got_ee.sort_unstable();
    let mut want_pt = pt.clone();
    want_pt.sort_unstable();
    println!("{} vertex–triangle and {} edge–edge pairs", want_pt.len(), ee.len());
    assert!(!want_pt.is_empty() && !ee.is_empty(), "the configuration must have pairs on both sides of the limit");
    let (all_pt, all_ee, _) = close_pairs(&faces, &edges, &x, f64::INFINITY);
    assert!(all_pt.len() > 4 * want_pt.len() && all_ee.len() > 4 * ee.len(), "and many beyond it");
    assert_eq!(got_pt, want_pt);
    assert_eq!(got_ee, ee);
    // The same list, in the same order, from a second build (the broad phase is parallel).
    let mut again = Cache::default();
    again.rebuild(&model, &faces, &edges, &x);
    assert_eq!(again.pairs(), cache.pairs());
}

#[test]
fn bounded_line_searches_never_close_a_gap_even_for_pairs_the_list_did_not_hold() {
    // With the patch bound and with the plain rule alike.
    for model in [sheet_model(0.02), plain_sheet_model(0.02)] {
        line_searches_through_a_sheet(&model);
    }
}

fn line_searches_through_a_sheet(model: &ContactModel) {
    // The top sheet starts 0.5 above the bottom one (far outside the list, which is empty) and is pushed through
    // it: a direction that, taken whole, would carry it 1.0 down. Every step the bound allows keeps every pair of
    // the surface beyond the thickness, and the sheets still end up touching.
    let (faces, edges, mut x) = two_sheets(8, 0.5, 5);
    let half = x.len() / 2;
    let d: Vec<f64> = (0..x.len()).map(|i| if i >= half && i % 3 == 1 { -1.0 } else { 0.0 }).collect();
    let mut cache = Cache::default();
    let mut closest = f64::INFINITY;
    // Each bounded step closes at most 90 % of the smallest gap, so the gap shrinks tenfold per step once the
    // sheets meet: stop 5 steps after they enter the band, long before it reaches rounding level.
    let mut left = 5;
    for _ in 0..400 {
        let alpha = contact::max_step(model, &faces, &edges, &x, &d, 1.0, 1.0, &mut cache);
        assert!((0.0..=1.0).contains(&alpha));
        for (xi, di) in x.iter_mut().zip(&d) {
            *xi += alpha * di;
        }
        closest = close_pairs(&faces, &edges, &x, 0.0).2;
        assert!(closest > model.thickness, "a gap closed: distance {closest}");
        if closest < model.thickness + model.band {
            left -= 1;
            if left == 0 {
                break;
            }
        }
    }
    println!("closest pair {closest}, {} list rebuilds", cache.rebuilds());
    assert!(closest < model.thickness + model.band, "the sheets should have come into the band: {closest}");
    assert!(cache.rebuilds() > 1, "the list must have been rebuilt on the way down");
}

#[test]
fn a_list_is_rebuilt_only_when_it_caps_the_step_short_of_the_first_trial() {
    // The plain rule with m = 0.04: the list vouches for motion up to 0.02 from where it was built. The top sheet
    // (far from the bottom one: the list is empty) has come down 0.015, so it has used more than half its room, and
    // the list lets it go 0.005 further. A line search whose first trial is shorter than that needs no rebuild,
    // however far it might extrapolate (`alpha_max = ∞`: the bound vouches for up to four times the first trial);
    // one whose first trial is longer gets a rebuilt list.
    let model = plain_sheet_model(0.02);
    let (faces, edges, x) = two_sheets(8, 0.5, 5);
    let half = x.len() / 2;
    let d: Vec<f64> = (0..x.len()).map(|i| if i >= half && i % 3 == 1 { -1.0 } else { 0.0 }).collect();
    let mut cache = Cache::default();
    cache.rebuild(&model, &faces, &edges, &x);
    let x1: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + 0.015 * b).collect();
    let alpha = contact::max_step(&model, &faces, &edges, &x1, &d, 0.002, f64::INFINITY, &mut cache);
    assert_eq!(cache.rebuilds(), 1, "the cap reaches the first trial: no rebuild");
    assert_relative_eq!(alpha, 0.005, max_relative = 1e-9);
    let alpha = contact::max_step(&model, &faces, &edges, &x1, &d, 0.001, f64::INFINITY, &mut cache);
    assert_eq!(cache.rebuilds(), 1);
    assert_relative_eq!(alpha, 0.004, max_relative = 1e-9);
    let alpha = contact::max_step(&model, &faces, &edges, &x1, &d, 0.1, f64::INFINITY, &mut cache);
    assert_eq!(cache.rebuilds(), 2, "the cap falls short of the first trial: rebuilt at x1");
    assert_relative_eq!(alpha, 0.02, max_relative = 1e-9);
    assert_eq!(cache.causes, RebuildCauses { asked: 1, room: 1, ..RebuildCauses::default() });
}

#[test]
fn rebuilds_are_counted_by_cause() {
    // The plain rule with m = 0.04 (the list vouches for motion up to 0.02 from its pose), the top sheet far from
    // the bottom one.
    let model = plain_sheet_model(0.02);
    let (faces, edges, x) = two_sheets(8, 0.5, 5);
    let half = x.len() / 2;
    let down = |by: f64| -> Vec<f64> {
        x.iter().enumerate().map(|(i, a)| if i >= half && i % 3 == 1 { a - by } else { *a }).collect()
    };
    let mut cache = Cache::default();
    let count = |cache: &Cache| (cache.causes, cache.rebuilds());
    // The first evaluation builds a list for the mesh; one within the room keeps it.
    contact::energy(&model, &faces, &edges, &x, None, &mut cache);
    contact::energy(&model, &faces, &edges, &down(0.015), None, &mut cache);
    assert_eq!(count(&cache), (RebuildCauses { mesh: 1, ..RebuildCauses::default() }, 1));
    // Beyond the room, off any line search's ray: the surface moved.
    contact::energy(&model, &faces, &edges, &down(0.03), None, &mut cache);
    assert_eq!(count(&cache), (RebuildCauses { mesh: 1, moved: 1, ..RebuildCauses::default() }, 2));
    // Asked for, then another mesh (a face fewer).
    cache.rebuild(&model, &faces, &edges, &down(0.03));
    contact::energy(&model, &faces[1..], &edges, &down(0.03), None, &mut cache);
    assert_eq!(count(&cache), (RebuildCauses { mesh: 2, moved: 1, asked: 1, room: 0 }, 4));
}

/// A direction for the positions `x` of [`two_sheets`] that presses the top sheet down onto the bottom one while
/// shifting it a little sideways.
fn pressing_down(x: &[f64]) -> Vec<f64> {
    let half = x.len() / 2;
    (0..x.len()).map(|i| if i >= half && i % 3 == 1 { -1.0 } else { 0.01 * (i % 7) as f64 }).collect()
}

#[test]
fn energy_along_a_checked_line_search_equals_the_energy_from_scratch() {
    // Trial points of a line search reuse what `max_step` learnt about its ray (pairs that cannot have come
    // within reach are skipped), and a line search starts from the distance bounds of the last evaluation at its
    // start: the energy and gradient there must be those of a fresh evaluation, for either validity rule. (The
    // list's margin leaves the first search room for the second.)
    for model in [sheet_model(0.04), plain_sheet_model(0.04)] {
        let (faces, edges, x) = two_sheets(12, 0.035, 3);
        let (d, half) = (pressing_down(&x), x.len() / 2);
        let mut cache = Cache::default();
        let (x1, active) = checked_line_search(&model, &faces, &edges, &x, &d, &mut cache);
        assert!(active > 0);
        // The second search starts where the first ended (its last evaluation): the top sheet slides sideways
        // and a little down.
        let d2: Vec<f64> = (0..x.len())
            .map(|i| if i < half { 0.0 } else { [0.3, -0.2, 0.1][i % 3] * (1.0 + 0.1 * (i % 5) as f64) })
            .collect();
        let rebuilds = cache.rebuilds();
        let (_, active) = checked_line_search(&model, &faces, &edges, &x1, &d2, &mut cache);
        assert_eq!(
            cache.rebuilds(),
            rebuilds,
            "the second search should reuse the list (and its distance bounds); affine rule: {}",
            model.affine_validity
        );
        assert!(active > 0);
    }
}

/// A line search along `d` from `x` bounded by [`contact::max_step`], with the energy and gradient at five trial
/// points up to the bound asserted equal to a fresh evaluation's; returns the last point and how many gradient
/// entries were non-zero.
fn checked_line_search(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    d: &[f64],
    cache: &mut Cache,
) -> (Vec<f64>, usize) {
    let alpha = contact::max_step(model, faces, edges, x, d, 1.0, 1.0, cache);
    assert!(alpha > 0.0 && alpha < 0.05, "the step is bounded by the sheets meeting: {alpha}");
    let (mut active, mut last) = (0, Vec::new());
    for k in 0..=4 {
        let a = alpha * k as f64 / 4.0;
        let at: Vec<f64> = x.iter().zip(d).map(|(xi, di)| xi + a * di).collect();
        let (mut g_ray, mut g_fresh) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        let e_ray = contact::energy(model, faces, edges, &at, Some(&mut g_ray), cache);
        let e_fresh = contact::energy(model, faces, edges, &at, Some(&mut g_fresh), &mut Cache::default());
        assert!(e_fresh.is_finite() && e_fresh > 0.0, "pairs inside the band at α = {a}");
        assert_relative_eq!(e_ray, e_fresh, max_relative = 1e-12);
        for (p, q) in g_ray.iter().zip(&g_fresh) {
            assert_relative_eq!(*p, *q, epsilon = 1e-12 * e_fresh.max(1.0), max_relative = 1e-10);
        }
        active += g_fresh.iter().filter(|v| **v != 0.0).count();
        last = at;
    }
    (last, active)
}

/// The two block lists agree entry by entry to 1e-12 of their largest entry (they sum the same pairs in other
/// orders).
fn assert_same_blocks(cached: &[[f64; 6]], fresh: &[[f64; 6]]) {
    assert_eq!(cached.len(), fresh.len());
    let largest = fresh.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for (p, q) in cached.iter().flatten().zip(fresh.iter().flatten()) {
        assert_relative_eq!(*p, *q, epsilon = 1e-12 * largest, max_relative = 1e-10);
    }
}

#[test]
fn hessian_blocks_from_the_candidate_list_equal_those_from_a_broad_phase() {
    // The solvers' Hessian takes the self-contact pairs from the list the energy evaluations share: along a line
    // search's ray (the list not rebuilt) and after a rebuild alike, the Gauss–Newton blocks must be those of a
    // broad phase over the whole surface, and their time must count as contact time.
    for model in [sheet_model(0.04), plain_sheet_model(0.04)] {
        let (faces, edges, x) = two_sheets(12, 0.035, 3);
        let (d, half) = (pressing_down(&x), x.len() / 2);
        let mut cache = Cache::default();
        let alpha = contact::max_step(&model, &faces, &edges, &x, &d, 1.0, 1.0, &mut cache);
        assert!(alpha > 0.0);
        let mut nonzero = 0;
        for k in 0..=4 {
            let a = alpha * k as f64 / 4.0;
            let at: Vec<f64> = x.iter().zip(&d).map(|(xi, di)| xi + a * di).collect();
            let seconds = cache.seconds();
            let cached = contact::diagonal_blocks_cached(&model, &faces, &edges, &at, &mut cache);
            assert!(cache.seconds() > seconds, "the cached blocks' time is contact time");
            let fresh = contact::diagonal_blocks(&model, &faces, &edges, &at);
            assert_same_blocks(&cached, &fresh);
            nonzero += fresh.iter().filter(|b| b.iter().any(|v| *v != 0.0)).count();
        }
        assert!(nonzero > 0, "the sheets must be inside the band");
        // Far off the ray, beyond the list's room: the list is rebuilt there first.
        let moved: Vec<f64> =
            x.iter().enumerate().map(|(i, v)| if i >= half { v + [0.1, -0.01, 0.0][i % 3] } else { *v }).collect();
        let rebuilds = cache.rebuilds();
        let cached = contact::diagonal_blocks_cached(&model, &faces, &edges, &moved, &mut cache);
        let fresh = contact::diagonal_blocks(&model, &faces, &edges, &moved);
        assert!(fresh.iter().flatten().any(|v| *v != 0.0), "the moved sheets must still be inside the band");
        assert_same_blocks(&cached, &fresh);
        assert!(cache.rebuilds() > rebuilds, "a pose the list cannot vouch for rebuilds it");
    }
}

/// One contact pair alone: faces, edges, the pose of its four vertices, and its coefficients `c` (module docs of
/// `contact`).
type PairCase = (Vec<[u32; 3]>, Vec<[u32; 2]>, Vec<f64>, [f64; 4]);

/// The 12 × 12 matrix (vertex-major, xyz inner) of the lumped blocks of four vertices.
fn lumped_matrix(blocks: &[[f64; 6]]) -> [[f64; 12]; 12] {
    let mut m = [[0.0; 12]; 12];
    for (v, b) in blocks.iter().enumerate().take(4) {
        let full = [[b[0], b[1], b[2]], [b[1], b[3], b[4]], [b[2], b[4], b[5]]];
        for r in 0..3 {
            for c in 0..3 {
                m[3 * v + r][3 * v + c] = full[r][c];
            }
        }
    }
    m
}

fn quadratic(m: &[[f64; 12]; 12], u: &[f64; 12]) -> f64 {
    (0..12).map(|r| u[r] * (0..12).map(|c| m[r][c] * u[c]).sum::<f64>()).sum()
}

#[test]
fn lumped_contact_blocks_bound_the_pair_hessian_and_are_exact_along_its_mode() {
    // One vertex–triangle pair and one edge–edge pair, each alone inside the band: the Hessian's contact blocks
    // must bound the pair's Gauss–Newton term `h (c cᵀ) ⊗ n nᵀ` from above (the preconditioner never makes a
    // pressed pair softer than it is), and a preconditioned step along the pair's own mode `c ⊗ n` must land on
    // the minimum of that quadratic (step length 1). The diagonal of the term alone gave 1/4 here.
    let model = ContactModel { band: 0.05, ..sheet_model(0.01) };
    let gap = 0.02;
    let h = model.kappa * contact::barrier(gap, model.band).expect("inside the band").2;
    let third = 1.0 / 3.0;
    let cases: [PairCase; 2] = [
        // A vertex over the centre of a triangle in the plane y = 0.
        (
            vec![[1, 2, 3]],
            vec![[1, 2], [2, 3], [3, 1]],
            vec![0.0, 0.01 + gap, 0.0, -0.5, 0.0, -0.3, 0.5, 0.0, -0.3, 0.0, 0.0, 0.6],
            [1.0, -third, -third, -third],
        ),
        // Two crossing edges, each closest point a quarter along its edge.
        (
            Vec::new(),
            vec![[0, 1], [2, 3]],
            vec![-0.5, 0.01 + gap, 0.0, 0.5, 0.01 + gap, 0.0, -0.25, 0.0, -0.5, -0.25, 0.0, 1.5],
            [0.75, 0.25, -0.75, -0.25],
        ),
    ];
    for (faces, edges, x, c) in cases {
        let blocks = contact::diagonal_blocks(&model, &faces, &edges, &x);
        let lumped = lumped_matrix(&blocks);
        let n = [0.0, 1.0, 0.0];
        let mut exact = [[0.0; 12]; 12];
        for (i, r) in (0..4).flat_map(|v| (0..3).map(move |a| (v, a))).enumerate() {
            for (j, s) in (0..4).flat_map(|v| (0..3).map(move |a| (v, a))).enumerate() {
                exact[i][j] = h * c[r.0] * c[s.0] * n[r.1] * n[s.1];
            }
        }
        // The blocks are those of the pair's normal direction, `h |c_i| Σ|c|` on each vertex.
        let sum: f64 = c.iter().map(|v| v.abs()).sum();
        for v in 0..4 {
            assert_relative_eq!(lumped[3 * v + 1][3 * v + 1], h * c[v].abs() * sum, max_relative = 1e-9);
        }
        // An upper bound: `uᵀ (D − H) u ≥ 0` on random directions.
        let mut seed = 7u64;
        for _ in 0..200 {
            let u: [f64; 12] = std::array::from_fn(|_| lcg(&mut seed) - 0.5);
            let (d, e) = (quadratic(&lumped, &u), quadratic(&exact, &u));
            assert!(d >= e - 1e-12 * d.abs(), "the lumped blocks are softer than the pair: {d} < {e}");
        }
        // Along the mode: the gradient `g = c ⊗ n`, the preconditioned step `p = D⁻¹ g` on the normal components,
        // and the largest decrease of the pair's quadratic along `−p`, `α gᵀp − ½ α² pᵀ H p`, at `α = 1`.
        let g: [f64; 12] = std::array::from_fn(|i| c[i / 3] * n[i % 3]);
        let p: [f64; 12] = std::array::from_fn(|i| if i % 3 == 1 { g[i] / lumped[i][i] } else { 0.0 });
        let slope: f64 = g.iter().zip(&p).map(|(a, b)| a * b).sum();
        assert_relative_eq!(slope / quadratic(&exact, &p), 1.0, max_relative = 1e-9);
    }
}
