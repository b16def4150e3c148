//! Growing tools (§4): hot spots and hot curves through the simulation, measured on the output mesh.

use crate::common::measure::{bulge, cross_section_rotation, dist, extents, positions, tips};
use burgeon_engine::growth::Activation;
use burgeon_engine::kernel::Kernel;
use burgeon_engine::material::Material;
use burgeon_engine::remesh::RemeshOptions;
use burgeon_engine::scene::{SolverName, SolverSpec};
use burgeon_engine::tools::{CurveSpec, PointValues, SplitRule, SpotSpec};
use burgeon_engine::{SimConfig, Simulation};
use burgeon_mesh::Mesh;

/// The solver of these shape tests: L-BFGS. They compare shapes (with and without a twist, a normalisation, …)
/// in buckling problems, and this bending model has no Gaussian-curvature term, so the saddle (anticlastic)
/// modes of a free sheet cost almost nothing: how far a minimiser descends along them depends on the method.
/// L-BFGS stops at the force tolerance near the unbuckled branch; `plbfgs` (the default) follows those modes much
/// further and curls a free blade (band height/size 0.88 against 0.016, at an energy 0.4 % lower), which also
/// blurs the cap and twist comparisons. Until the bending energy stiffens those modes, these tests pin L-BFGS.
fn solver() -> SolverSpec {
    SolverSpec { method: SolverName::Lbfgs, ..SolverSpec::default() }
}

fn material() -> Material {
    Material { young: 1000.0, poisson: 0.3, thickness: 0.02, ..Material::default() }
}

fn remesh_for(mesh: &Mesh) -> RemeshOptions {
    let l = burgeon_mesh::geometry::mean_edge_length(mesh);
    RemeshOptions { l_min: 0.6 * l, l_max: 1.5 * l, flips: true }
}

fn sphere_sim(subdivisions: u32, spots: Vec<SpotSpec>, remesh: bool) -> Simulation {
    let mesh = burgeon_mesh::shapes::icosphere(1.0, subdivisions).expect("icosphere");
    let remesh = remesh.then(|| remesh_for(&mesh));
    let config = SimConfig { material: material(), spots, remesh, solver: solver(), ..SimConfig::default() };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn run(sim: &mut Simulation, end: f64, dt: f64) {
    let mut t = sim.time();
    while t < end - 1e-12 {
        t = (t + dt).min(end);
        sim.step_to(t).expect("step");
    }
}

fn north_spot(rate: f64, duration: f64) -> SpotSpec {
    SpotSpec {
        activation: Activation::Constant { start: 0.0, duration: Some(duration), intensity: 1.0 },
        ..SpotSpec::isotropic([0.0, 1.0, 0.0], 0.5, rate)
    }
}

#[test]
fn isotropic_hot_spot_bulge_rises_with_duration_and_keeps_its_base() {
    let mut heights = Vec::new();
    for duration in [0.5, 1.0, 1.5] {
        let mut sim = sphere_sim(3, vec![north_spot(1.3, duration)], false);
        run(&mut sim, 1.5, 0.25);
        let (h, base) = bulge(&positions(&sim));
        println!("duration {duration}: height {h:.4}, base radius {base:.4}");
        heights.push((h, base));
    }
    assert!(heights.windows(2).all(|w| w[1].0 > w[0].0 + 1e-3), "heights not rising: {heights:?}");
    for (_, base) in &heights {
        assert!((base - 0.5).abs() < 0.3 * 0.5, "base radius {base} not within 30 % of r = 0.5");
    }
}

/// Deterministic jitter along y of amplitude `a` (breaks the symmetry of a flat start).
fn jitter_y(mesh: &mut Mesh, a: f64) {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    for v in mesh.vertices().collect::<Vec<_>>() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let r = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let mut p = mesh.position(v);
        p.y += a * r;
        mesh.set_position(v, p);
    }
}

#[test]
fn anisotropic_hot_spot_bulge_is_elongated_along_d1() {
    let spot = SpotSpec {
        rate: None,
        d1: Some(2.0),
        d2: Some(1.0),
        frame_axis: Some([1.0, 0.0, 0.0]),
        ..north_spot(1.0, 0.6)
    };
    let mut sim = sphere_sim(4, vec![spot], true);
    run(&mut sim, 0.6, 0.1);
    let p = positions(&sim);
    let (h, _) = bulge(&p);
    let raised: Vec<[f64; 3]> =
        p.iter().copied().filter(|q| (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - 1.0 > 0.2 * h).collect();
    let (ex, ez) = extents(&raised);
    println!("anisotropic bulge: height {h:.4}, extent along d1 {ex:.4}, along d2 {ez:.4}, ratio {:.3}", ex / ez);
    assert!(ex / ez > 1.5, "aspect ratio {} ≤ 1.5", ex / ez);
}

#[test]
fn twisting_spot_frame_turns_at_the_twist_rate() {
    let spot = SpotSpec { twist_deg: 30.0, angle_deg: 10.0, frame_axis: Some([1.0, 0.0, 0.0]), ..north_spot(1.2, 1.0) };
    let sim = sphere_sim(3, vec![spot], false);
    let (_, s) = sim.spots().next().expect("spot");
    let faces = &sim.model().topology.faces;
    let x = sim.pose();
    let d0 = s.direction(&x, faces, 0.0);
    let d2 = s.direction(&x, faces, 2.0);
    let angle = (d0[0] * d2[0] + d0[1] * d2[1] + d0[2] * d2[2]).clamp(-1.0, 1.0).acos().to_degrees();
    assert!((angle - 60.0).abs() < 1e-9, "turned {angle}°");
    // θ = 10° from the spot's frame at t = 0.
    let f = s.frame;
    let a0 = (d0[0] * f[0] + d0[1] * f[1] + d0[2] * f[2]).clamp(-1.0, 1.0).acos().to_degrees();
    assert!((a0 - 10.0).abs() < 1e-6, "θ(0) = {a0}°");
}

#[test]
fn split_hot_spot_grows_exactly_k_tips() {
    for k in [2u32, 3] {
        let spot = SpotSpec {
            radius: 0.45,
            split: Some(SplitRule {
                time: 1.2,
                rate: None,
                generations: 1,
                interval: None,
                count: k,
                spread: 0.8,
                child_radius: 0.5,
            }),
            ..north_spot(3.0, 3.0)
        };
        let mut sim = sphere_sim(3, vec![spot], true);
        run(&mut sim, 3.0, 0.1);
        assert_eq!(sim.spots().count(), k as usize);
        assert_eq!(sim.stats().spot_splits, 1);
        let top = positions(&sim).iter().map(|q| q[1]).fold(f64::MIN, f64::max);
        let found = tips(&sim, 0.3 * (top - 1.0));
        let spots: Vec<_> = sim.spots().map(|(id, _)| sim.spot_position(id).unwrap()).collect();
        println!("k = {k}: tips at {found:?}, spots at {spots:?}");
        assert_eq!(found.len(), k as usize, "k = {k}: found {} tips", found.len());
        for s in &spots {
            let near = found.iter().any(|t| (0..3).map(|i| (t[i] - s[i]).powi(2)).sum::<f64>().sqrt() < 0.45 * 0.5);
            assert!(near, "no tip within the child radius of the spot at {s:?}");
        }
    }
}

#[test]
fn anchors_stay_on_their_material_point_through_heavy_remeshing() {
    // The same growth with and without remeshing (tight bounds: many splits, collapses and flips): the spot and
    // every curve control point must end where the surface carried them, within one edge length.
    let spot = SpotSpec { position: [0.3, 0.9, 0.2], ..north_spot(1.6, 1.0) };
    let curve = CurveSpec {
        points: vec![[-0.6, 0.8, 0.0], [0.0, 0.8, 0.6], [0.6, 0.8, 0.0]],
        closed: false,
        smooth: true,
        radius: 0.2,
        kernel: Kernel::Smoothstep,
        d_t: PointValues::Uniform(1.3),
        d_n: PointValues::Uniform(1.3),
        intensity_along: None,
        activation: Activation::default(),
        time_offset: PointValues::Uniform(0.0),
        pace: None,
        normalize: None,
    };
    let make = |remesh: Option<RemeshOptions>| {
        let mesh = burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere");
        let config = SimConfig {
            material: material(),
            spots: vec![spot.clone()],
            curves: vec![curve.clone()],
            remesh,
            solver: solver(),
            ..SimConfig::default()
        };
        Simulation::new(mesh, Vec::new(), config).expect("simulation")
    };
    let l = burgeon_mesh::geometry::mean_edge_length(&burgeon_mesh::shapes::icosphere(1.0, 3).expect("icosphere"));
    let mut fixed = make(None);
    let mut remeshed = make(Some(RemeshOptions { l_min: 0.45 * l, l_max: 0.95 * l, flips: true }));
    run(&mut fixed, 1.0, 0.1);
    run(&mut remeshed, 1.0, 0.1);
    let st = remeshed.stats();
    println!("remeshing: {} splits, {} collapses, {} flips", st.splits, st.collapses, st.flips);
    assert!(st.splits > 500 && st.flips > 100, "not heavy remeshing: {st:?}");
    let edge = burgeon_mesh::geometry::mean_edge_length(remeshed.mesh());
    let (a, _) = fixed.spots().next().expect("spot");
    let (b, _) = remeshed.spots().next().expect("spot");
    let (pa, pb) = (fixed.spot_position(a).expect("spot"), remeshed.spot_position(b).expect("spot"));
    println!("spot: {pa:?} vs {pb:?}, {:.4} (edge {edge:.4})", dist(pa, pb));
    assert!(dist(pa, pb) < edge, "spot moved {} > one edge {edge}", dist(pa, pb));
    let (ca, _) = fixed.curves().next().expect("curve");
    let (cb, _) = remeshed.curves().next().expect("curve");
    let (qa, qb) = (fixed.curve_positions(ca).expect("curve"), remeshed.curve_positions(cb).expect("curve"));
    for (i, (x, y)) in qa.iter().zip(&qb).enumerate() {
        println!("control point {i}: {:.4}", dist(*x, *y));
        assert!(dist(*x, *y) < edge, "control point {i} moved {} > one edge {edge}", dist(*x, *y));
    }
    // The anchors moved with the surface: they are not where they started.
    let start = remeshed.curves().next().expect("curve").1.points[0].material;
    assert!(dist(start, qb[0]) > 0.05, "the surface did not carry the control point");
}

#[test]
fn tools_compose_by_adding_log_rates_and_zero_weight_means_no_growth() {
    let a = SpotSpec { d1: Some(1.4), d2: Some(1.1), rate: None, ..north_spot(1.0, 1.0) };
    let b = SpotSpec { position: [0.4, 0.9, 0.0], ..north_spot(1.25, 1.0) };
    let rest = |spots: Vec<SpotSpec>| {
        let mut sim = sphere_sim(3, spots, false);
        sim.grow_rest_state(0.0, 0.7);
        sim.rest_state()
    };
    let r0 = rest(Vec::new());
    let (ra, rb, rab) = (rest(vec![a.clone()]), rest(vec![b.clone()]), rest(vec![a, b]));
    let mut untouched = 0;
    for e in 0..r0.rest_len.len() {
        let la = (ra.rest_len[e] / r0.rest_len[e]).ln();
        let lb = (rb.rest_len[e] / r0.rest_len[e]).ln();
        let lab = (rab.rest_len[e] / r0.rest_len[e]).ln();
        assert!((lab - la - lb).abs() < 1e-12, "edge {e}: {lab} ≠ {la} + {lb}");
        if la == 0.0 && lb == 0.0 {
            untouched += 1;
            assert_eq!(rab.rest_len[e], r0.rest_len[e]);
        }
    }
    assert!(untouched > r0.rest_len.len() / 2, "the spots' radius should leave most edges alone");
    for v in 0..r0.rest_curv.len() {
        let (ka, kb, kab) =
            (ra.rest_curv[v] / r0.rest_curv[v], rb.rest_curv[v] / r0.rest_curv[v], rab.rest_curv[v] / r0.rest_curv[v]);
        assert!((kab.ln() - ka.ln() - kb.ln()).abs() < 1e-12);
    }
}

fn triangle_sim(curves: Vec<CurveSpec>, jitter: f64) -> Simulation {
    let mut mesh = burgeon_mesh::shapes::triangle(2.0, 24).expect("triangle");
    let l = burgeon_mesh::geometry::mean_edge_length(&mesh);
    jitter_y(&mut mesh, jitter * l);
    let config = SimConfig {
        material: Material { thickness: 0.01, ..material() },
        curves,
        remesh: Some(remesh_for(&mesh)),
        solver: solver(),
        ..SimConfig::default()
    };
    Simulation::new(mesh, Vec::new(), config).expect("simulation")
}

fn straight_curve(d_t: f64, d_n: f64) -> CurveSpec {
    CurveSpec {
        points: vec![[-0.665, 0.0, 0.0], [0.665, 0.0, 0.0]],
        closed: false,
        smooth: false,
        radius: 0.25,
        kernel: Kernel::Smoothstep,
        d_t: PointValues::Uniform(d_t),
        d_n: PointValues::Uniform(d_n),
        intensity_along: None,
        activation: Activation::Constant { start: 0.0, duration: Some(1.0), intensity: 1.0 },
        time_offset: PointValues::Uniform(0.0),
        pace: None,
        normalize: None,
    }
}

/// Out-of-plane size of the blade, the matter that grew (material points within 1.5 r of the curve, r = 0.25):
/// its largest |y| over its bounding-box diagonal. The corners of the triangle far from the curve are left out:
/// in this bending model (no Gaussian-curvature term) a free corner has almost no stiffness against curling, so
/// its tilt reflects the solver's path, not the tool.
fn flatness(sim: &Simulation) -> f64 {
    let p = positions(sim);
    let n = p.len();
    let mat = sim.mesh().vertex_attr(sim.mesh().vertex_attr_by_name("material").expect("material column"));
    let blade: Vec<[f64; 3]> = (0..n).filter(|&v| mat[3 * v + 2].abs() < 1.5 * 0.25).map(|v| p[v]).collect();
    let (ex, ez) = extents(&blade);
    let h = blade.iter().map(|q| q[1].abs()).fold(0.0, f64::max);
    h / (ex * ex + ez * ez).sqrt()
}

#[test]
fn straight_hot_curve_with_normal_growth_only_grows_a_flat_blade() {
    let mut blade = triangle_sim(vec![straight_curve(1.0, 1.6)], 1e-3);
    let before = extents(&positions(&blade));
    run(&mut blade, 1.0, 0.1);
    let after = extents(&positions(&blade));
    let f = flatness(&blade);
    println!("blade: z extent {:.3} → {:.3}, height/size {f:.4}", before.1, after.1);
    // The kernel acts on current distances, so the band keeps its width 2r while matter flows out of it: the
    // widening rate is ∫_{−r}^{r} ln D_N w(|y|/r) dy = 2 r ln D_N ∫₀¹ w per unit time, here over one time unit.
    let r = 0.25;
    let expected = 2.0 * r * 1.6f64.ln() * Kernel::Smoothstep.integral();
    let widening = after.1 - before.1;
    println!("widening {widening:.4}, expected {expected:.4}");
    assert!((widening - expected).abs() < 0.05 * expected, "the blade widened by {widening}, expected {expected}");
    assert!((after.0 - before.0).abs() < 0.02 * before.0, "no growth along the curve was asked for");
    assert!(f < 0.02, "blade not flat: height {f} of its size");
    // The same curve with tangential growth folds out of the plane (the test can fail).
    let mut folded = triangle_sim(vec![straight_curve(1.4, 1.6)], 1e-3);
    run(&mut folded, 1.0, 0.1);
    println!("with D_T = 1.4: height/size {:.4}", flatness(&folded));
    assert!(flatness(&folded) > 0.02, "tangential growth should fold the blade");
}

fn ring_curve(normalize: Option<f64>) -> CurveSpec {
    let alpha: f64 = 0.55;
    let points = (0..12)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 12.0;
            [alpha.sin() * a.cos(), alpha.cos(), alpha.sin() * a.sin()]
        })
        .collect();
    CurveSpec {
        points,
        closed: true,
        smooth: true,
        radius: 0.15,
        kernel: Kernel::Smoothstep,
        d_t: PointValues::Uniform(1.0),
        d_n: PointValues::Uniform(2.2),
        intensity_along: None,
        activation: Activation::Constant { start: 0.0, duration: Some(1.0), intensity: 1.0 },
        time_offset: PointValues::Uniform(0.0),
        pace: None,
        normalize,
    }
}

/// Out-of-axisymmetry waviness of the cap, over the sphere radius: vertices near the ring binned by material
/// colatitude; in each bin the current height `y` and axial distance `ρ` are fitted by straight lines in the
/// colatitude (what an axisymmetric shape would give), and the rms residual is averaged over the bins.
fn waviness(sim: &Simulation) -> f64 {
    let p = positions(sim);
    let n = p.len();
    let mat =
        sim.mesh().vertex_attr(sim.mesh().vertex_attr_by_name("material").expect("material column"))[..3 * n].to_vec();
    let bins = 8;
    let (lo, hi) = (0.55 - 0.2, 0.55 + 0.2);
    let mut members: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); bins];
    for v in 0..n {
        let m = [mat[3 * v], mat[3 * v + 1], mat[3 * v + 2]];
        let colat = (m[1] / (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt()).clamp(-1.0, 1.0).acos();
        if colat < lo || colat >= hi {
            continue;
        }
        let b = ((((colat - lo) / (hi - lo)) * bins as f64) as usize).min(bins - 1);
        members[b].push((colat, p[v][1], (p[v][0] * p[v][0] + p[v][2] * p[v][2]).sqrt()));
    }
    let residual = |pts: &[(f64, f64)]| {
        let k = pts.len() as f64;
        let (mx, my) = (pts.iter().map(|q| q.0).sum::<f64>() / k, pts.iter().map(|q| q.1).sum::<f64>() / k);
        let sxx: f64 = pts.iter().map(|q| (q.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        pts.iter().map(|q| (q.1 - my - slope * (q.0 - mx)).powi(2)).sum::<f64>() / k
    };
    let mut w = 0.0;
    for m in &members {
        let ys: Vec<(f64, f64)> = m.iter().map(|q| (q.0, q.1)).collect();
        let rs: Vec<(f64, f64)> = m.iter().map(|q| (q.0, q.2)).collect();
        w += (residual(&ys) + residual(&rs)).sqrt() / bins as f64;
    }
    w
}

/// How far the grown brim stands out of the unit sphere.
fn brim(sim: &Simulation) -> f64 {
    positions(sim).iter().map(|q| (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - 1.0).fold(0.0, f64::max)
}

#[test]
fn circular_hot_curve_grows_a_cap_flatter_with_the_normalisation() {
    let mut results = Vec::new();
    for normalize in [None, Some(1.0)] {
        let mut sim = sphere_sim(4, Vec::new(), true);
        sim.add_curve(&ring_curve(normalize)).expect("curve");
        run(&mut sim, 1.0, 0.1);
        let w = waviness(&sim);
        let out = brim(&sim);
        println!("normalize {normalize:?}: waviness {w:.4}, brim out of the sphere by {out:.3}");
        results.push((w, out));
    }
    assert!(results[0].1 > 0.1 && results[1].1 > 0.1, "no cap grew out of the ring: {results:?}");
    assert!(results[1].0 < 0.85 * results[0].0, "normalised cap not flatter: {results:?}");
}

#[test]
fn twisting_hot_spot_frame_twists_the_grown_branch() {
    // A long branch (length several times the spot's radius, so the matter it leaves behind keeps the
    // orientation it grew with), anisotropic D1/D2 = 2, the frame turning 50° per time unit one way, and the
    // other: the branch's cross-sections must turn the frame's way each time (the gallery's a3 test has the
    // untwisted control). A 0.05 shell, as in a3: at 0.02 the branch twisted by itself either way (the a3
    // scene's header has the measurements). The two runs (this file's longest) grow side by side, each on its own
    // thread (each is deterministic whatever the thread count).
    let grow = |twist_deg: f64| {
        let spot = SpotSpec {
            rate: None,
            d1: Some(4.0),
            d2: Some(2.0),
            radius: 0.45,
            frame_axis: Some([1.0, 0.0, 0.0]),
            twist_deg,
            ..north_spot(1.0, 7.0)
        };
        let mesh = burgeon_mesh::shapes::icosphere(1.0, 4).expect("icosphere");
        let config = SimConfig {
            material: Material { thickness: 0.05, ..material() },
            spots: vec![spot],
            remesh: Some(remesh_for(&mesh)),
            max_growth_per_substep: 0.05,
            // The scenes' default solver (plbfgs), not this file's plain L-BFGS: with that this was the suite's
            // longest test. In full precision, as the a3 scene (whose header says why).
            solver: SolverSpec { single_precision: false, ..SolverSpec::default() },
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(mesh, Vec::new(), config).expect("simulation");
        run(&mut sim, 7.0, 0.25);
        let p = positions(&sim);
        let top = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
        let (r, used) = cross_section_rotation(&p, 9, 0.3);
        // Positive: the frame's way.
        let r = twist_deg.signum() * r;
        println!(
            "twist {twist_deg}°/t: branch height {:.3}, {} vertices, rotation {r:.1}° over {used} slabs",
            top - 1.0,
            p.len()
        );
        assert!(top - 1.0 > 1.2, "the branch is too short to measure ({})", top - 1.0);
        assert!(used >= 4, "only {used} elongated cross-sections");
        r
    };
    let rotation = crate::common::side_by_side([50.0, -50.0], grow);
    // Measured: 133° and 110°, each the frame's way (on the 0.05 shell of the a3 scene, whose header says why).
    for (rate, r) in [50.0, -50.0].iter().zip(rotation) {
        assert!(r > 90.0, "with the frame turning {rate}°/t the branch turned {r:.1}° its way");
    }
}
