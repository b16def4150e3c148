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
