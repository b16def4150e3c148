//! The paper's gallery (Figure 2 of Combaz & Neyret 2006), one test per scene of `examples/gallery/`: each test
//! loads the shipped scene file, lowers its resolution with [`reduced`] (the time span is kept, so the growth is
//! the scene's own), grows it through the library API and measures on the output mesh what the panel shows.
//! Every test prints its measured values; the comment above each assertion gives the value measured when the
//! threshold was set.

use std::path::{Path, PathBuf};

use crate::common::measure::*;
use burgeon_engine::Simulation;
use burgeon_engine::run;
use burgeon_engine::scene::Scene;

fn scene_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/gallery").join(format!("{name}.toml"))
}

/// The shipped scene `examples/gallery/<name>.toml`, at reduced resolution: [`Scene::preview`]'s halving of the
/// built-in shape (one icosphere level less, half the rings, cells, side subdivisions and rows) with the scene's
/// full time span and step restored, so what grows is what the scene grows.
fn reduced(name: &str) -> (Scene, PathBuf) {
    let file = scene_file(name);
    let mut scene = Scene::load(&file).unwrap_or_else(|e| panic!("{e}"));
    let time = scene.time.clone();
    scene.preview();
    scene.time = time;
    (scene, file)
}

/// The shipped scene at full resolution, for the panels whose thin branches the reduced mesh cannot resolve.
fn full(name: &str) -> (Scene, PathBuf) {
    let file = scene_file(name);
    (Scene::load(&file).unwrap_or_else(|e| panic!("{e}")), file)
}

/// Grows a scene to its end time by the steps of [`run::run`] (`run::advance`: `Δt` cut at every frame time, the
/// scene's events applied), so the state measured is the one `burgeon run` writes as `final.obj`; no files written.
fn grow(scene: &Scene, file: &Path) -> Simulation {
    let mut sim = run::prepare(scene, file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut schedule = run::Schedule::new(scene);
    while !schedule.finished(sim.time()) {
        run::advance(&mut sim, scene, &mut schedule).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    }
    println!(
        "{}: {} vertices, {} unconverged solves",
        file.file_name().and_then(|f| f.to_str()).unwrap_or(""),
        sim.mesh().vertex_count(),
        sim.stats().unconverged_solves
    );
    sim
}

fn grow_reduced(name: &str) -> Simulation {
    let (scene, file) = reduced(name);
    grow(&scene, &file)
}

/// How many pairs of triangles (sharing no vertex) of the grown surface pass through each other.
fn crossings(sim: &Simulation) -> usize {
    let x: Vec<f64> = positions(sim).into_iter().flatten().collect();
    burgeon_engine::contact::intersecting_triangle_pairs(&sim.model().topology.faces, &x).len()
}

/// The boundary loop of a flat start shape (the longest loop) as `(material angle about the y axis, height over
/// the plane of the inner part)` pairs: the inner part is the vertices within `inner` of the material centre, its
/// plane through their centroid with their mean normal.
fn rim_heights(sim: &Simulation, inner: f64) -> Vec<(f64, f64)> {
    let mesh = sim.mesh();
    let m = material(sim);
    let p = positions(sim);
    let inside: Vec<_> = mesh.vertices().filter(|v| norm(m[v.index()]) < inner).collect();
    let c = inside.iter().map(|&v| mesh.position(v)).sum::<burgeon_mesh::DVec3>() / inside.len() as f64;
    let n =
        inside.iter().map(|&v| burgeon_mesh::geometry::vertex_normal(mesh, v)).sum::<burgeon_mesh::DVec3>().normalize();
    let loops = mesh.boundary_loops();
    let rim = loops.iter().max_by_key(|l| l.len()).expect("a boundary");
    rim.iter()
        .map(|&v| {
            let i = v.index();
            let q = burgeon_mesh::DVec3::from_array(p[i]);
            (m[i][2].atan2(m[i][0]), (q - c).dot(n))
        })
        .collect()
}

/// Rim waves: the number of maxima of the rim's height over the inner plane, around the rim (a maximum must
/// stand out by 10 % of the rim's height range), and that range over the start radius.
fn rim_waves(sim: &Simulation, inner: f64, radius: f64) -> (usize, f64) {
    let rim = rim_heights(sim, inner);
    let (lo, hi) = rim.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(r.1), hi.max(r.1)));
    (periodic_maxima(rim, 1, 0.1 * (hi - lo)), (hi - lo) / radius)
}

/// Radius about the y axis of the vertices selected by `keep` (on material coordinates), against their angle about
/// the y axis.
fn radius_around(sim: &Simulation, keep: impl Fn([f64; 3]) -> bool) -> Vec<(f64, f64)> {
    let (p, m) = (positions(sim), material(sim));
    (0..p.len()).filter(|&v| keep(m[v])).map(|v| (p[v][2].atan2(p[v][0]), p[v][0].hypot(p[v][2]))).collect()
}

// ---------------------------------------------------------------------------------------------------------------
// (a) hot spots on a sphere

#[test]
fn a1_isotropic_spot_raises_a_round_bulge_on_the_spot_radius() {
    let sim = grow_reduced("a1-isotropic");
    let p = positions(&sim);
    let (h, base) = bulge(&p);
    let raised: Vec<[f64; 3]> = p.iter().copied().filter(|q| norm(*q) - 1.0 > 0.2 * h).collect();
    let (ex, ez) = extents(&raised);
    println!("a1: bulge height {h:.4}, base radius {base:.4} (spot radius 0.5), aspect {:.3}", ex / ez);
    // Measured (icosphere level 4): height 0.238, base 0.420, aspect 1.109 (the icosphere's facets; the
    // anisotropic spot of a2 gives AAA).
    assert!(h > 0.15, "bulge height {h} ≤ 0.15");
    assert!((base - 0.5).abs() < 0.3 * 0.5, "base radius {base} not within 30 % of the spot radius 0.5");
    assert!((ex / ez - 1.0).abs() < 0.2, "isotropic growth should give a round bulge: aspect {}", ex / ez);
    assert_eq!(crossings(&sim), 0, "the bulge passes through itself");
}

#[test]
fn a2_anisotropic_spot_bulge_is_elongated_and_folds_along_the_expanded_direction() {
    let sim = grow_reduced("a2-anisotropic");
    let p = positions(&sim);
    let (h, _) = bulge(&p);
    let raised: Vec<[f64; 3]> = p.iter().copied().filter(|q| norm(*q) - 1.0 > 0.2 * h).collect();
    let (ex, ez) = extents(&raised);
    // Folds: the height over the unit sphere on a line through the pole, across the expanded direction (along
    // z, |x| < 0.1) and along it (along x, |z| < 0.1), binned by 0.04 (the largest height in each bin): the number
    // of ridges crossed, maxima standing out by 10 % of the bulge height.
    let ridges = |across: bool| {
        let (a, b) = if across { (0, 2) } else { (2, 0) };
        let bins = 60;
        let mut prof = vec![0.0f64; bins + 2];
        for q in p.iter().filter(|q| q[1] > 0.0 && q[a].abs() < 0.1) {
            let k = ((q[b] + 1.2) / 2.4 * bins as f64).floor();
            if (0.0..bins as f64).contains(&k) {
                let k = k as usize + 1;
                prof[k] = prof[k].max(norm(*q) - 1.0);
            }
        }
        // Zero-padded at both ends, so the periodic count sees an open profile.
        periodic_maxima(prof.iter().enumerate().map(|(i, &h)| (i as f64, h)).collect(), 0, 0.1 * h)
    };
    let (fz, fx) = (ridges(true), ridges(false));
    println!(
        "a2: height {h:.4}, extent along D1 {ex:.4}, across {ez:.4}, aspect {:.3}; ridges crossed across D1 {fz}, along \
         it {fx}",
        ex / ez
    );
    // The extra length along D1 buckles the crest up and down along D1 (folds across the expanded direction),
    // while across D1 it is one arch. Measured (icosphere level 4): aspect 2.515, 4 crests along D1, 1 across.
    assert!(ex / ez > 1.5, "aspect ratio {} ≤ 1.5", ex / ez);
    assert!(fx >= 3, "no folds along the expanded direction: {fx} crest(s) along D1");
    assert!(fz < fx, "as many crests across D1 ({fz}) as along it ({fx})");
}

#[test]
fn a3_twisted_frame_turns_the_branch_cross_section() {
    // The scene, and the same scene without the twist as the control, at full resolution (2,562 vertices at the
    // start): at half resolution a cross-section of the branch has 2 to 10 vertices, too few for its long axis.
    // The two runs grow side by side, each on its own thread.
    let grow_one = |twist: bool| {
        let (mut scene, file) = full("a3-twisted");
        let rate = scene.spot[0].twist_deg;
        if !twist {
            scene.spot[0].twist_deg = 0.0;
        }
        let sim = grow(&scene, &file);
        let p = positions(&sim);
        let top = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
        let (r, used) = cross_section_rotation(&p, 9, 0.3);
        println!("a3 (twist {twist}): branch height {:.3}, rotation {r:.1}° over {used} slabs", top - 1.0);
        assert!(top - 1.0 > 1.2, "the branch is too short to measure ({})", top - 1.0);
        assert!(used >= 4, "only {used} elongated cross-sections");
        // The shipped scene's branch does not pass through itself (the untwisted control's does).
        if twist {
            assert_eq!(crossings(&sim), 0, "the twisted branch passes through itself");
        }
        // Positive: turned the way the frame turns.
        rate.signum() * r
    };
    let rotation = crate::common::side_by_side([true, false], grow_one);
    // Measured: 110° the frame's way with the twist, 60° (the same way) without; the scene's header says why
    // the shell is 0.05 thick (with 0.02 the control's turn changed from 29° to 129° under a 1e-6 change of E,
    // and the turn is a bifurcation whose outcome the solver's path picks).
    assert!(rotation[0] > 90.0, "the twisted branch turned only {:.1}° the frame's way", rotation[0]);
    assert!(rotation[1].abs() < 0.6 * rotation[0], "without twist the cross-sections turn {:.1}° too", rotation[1]);
}

#[test]
fn a4_split_spot_grows_three_tips() {
    let (scene, file) = reduced("a4-branching");
    let k = scene.spot[0].split.as_ref().expect("the scene splits its spot").count as usize;
    let sim = grow(&scene, &file);
    let top = positions(&sim).iter().map(|q| q[1]).fold(f64::MIN, f64::max);
    let found = tips(&sim, 0.3 * (top - 1.0));
    println!("a4: {} spots, {} tips at {found:?}, branch top {:.3}", sim.spots().count(), found.len(), top - 1.0);
    assert_eq!(sim.spots().count(), k);
    assert_eq!(found.len(), k, "{k} spots but {} tips", found.len());
    assert_eq!(crossings(&sim), 0, "the branches pass through each other");
    for (id, _) in sim.spots() {
        let s = sim.spot_position(id).expect("spot");
        assert!(found.iter().any(|t| dist(*t, s) < 0.25), "no tip near the spot at {s:?}");
    }
}

// ---------------------------------------------------------------------------------------------------------------
// (b) hot curves on a triangle

/// Least-squares fit of `a + b cos φ + c sin φ` to `(φ, value)` pairs: the rms residual (what is not a constant
/// or a tilt).
fn rms_beyond_tilt(s: &[(f64, f64)]) -> f64 {
    // Normal equations of the 3-parameter fit, solved by Cramer's rule.
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for &(phi, v) in s {
        let f = [1.0, phi.cos(), phi.sin()];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += f[i] * f[j];
            }
            b[i] += f[i] * v;
        }
    }
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let coef: Vec<f64> = (0..3)
        .map(|k| {
            let mut m = a;
            for i in 0..3 {
                m[i][k] = b[i];
            }
            det(m) / d
        })
        .collect();
    let r2: f64 =
        s.iter().map(|&(phi, v)| (v - coef[0] - coef[1] * phi.cos() - coef[2] * phi.sin()).powi(2)).sum::<f64>();
    (r2 / s.len() as f64).sqrt()
}

/// Waviness of a cap grown around the material point `centre` of a flat start (material radius `lo..hi`): the
/// ring is cut into `bins` annuli by material radius; in each, the current height `y` and distance `ρ` from the
/// annulus' own centroid axis are functions of the material angle φ, constant (up to a tilt: the first harmonic)
/// on an axisymmetric cap; the rms of what is left, averaged over the annuli, over the cap's current size.
fn cap_waviness(sim: &Simulation, centre: [f64; 3], lo: f64, hi: f64, bins: usize) -> (f64, f64) {
    let (p, m) = (positions(sim), material(sim));
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); bins];
    for v in 0..p.len() {
        let d = dist(m[v], centre);
        if d >= lo && d < hi {
            members[(((d - lo) / (hi - lo) * bins as f64) as usize).min(bins - 1)].push(v);
        }
    }
    let all: Vec<[f64; 3]> = members.iter().flatten().map(|&v| p[v]).collect();
    let (ex, ez) = extents(&all);
    let size = ex.max(ez);
    let mut w = 0.0;
    for vs in &members {
        let k = vs.len() as f64;
        let (cx, cz) = (vs.iter().map(|&v| p[v][0]).sum::<f64>() / k, vs.iter().map(|&v| p[v][2]).sum::<f64>() / k);
        let phi = |v: usize| (m[v][2] - centre[2]).atan2(m[v][0] - centre[0]);
        let ys: Vec<(f64, f64)> = vs.iter().map(|&v| (phi(v), p[v][1])).collect();
        let rs: Vec<(f64, f64)> = vs.iter().map(|&v| (phi(v), (p[v][0] - cx).hypot(p[v][2] - cz))).collect();
        w += (rms_beyond_tilt(&ys).powi(2) + rms_beyond_tilt(&rs).powi(2)).sqrt() / bins as f64;
    }
    (w / size, size)
}

#[test]
fn b1_b2_mushroom_cap_is_smoother_with_the_normalisation() {
    // At full resolution: the cap grows from the matter within 0.05 (material) of the apex, a few edges of the
    // reduced mesh (0.1). The two scenes are the gallery's longest runs: they grow side by side, each on its own
    // thread, so neither waits for the other (each run is deterministic whatever the thread count).
    let cap = |name: &str| {
        let (scene, file) = full(name);
        let sim = grow(&scene, &file);
        let (p, m) = (positions(&sim), material(&sim));
        let top = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
        // The brim: the matter within 0.02 of the hot curve's circle (material radius 0.05), where the cap folds
        // over into its rim; the cap's size is that of its rim.
        let (w, size) = cap_waviness(&sim, [0.0, 0.0, 0.0], 0.03, 0.07, 4);
        // The stem under the cap: the matter at material radius 0.12..0.2, carried up the stem below the band.
        let stem: Vec<[f64; 3]> = (0..p.len()).filter(|&v| (0.12..0.2).contains(&norm(m[v]))).map(|v| p[v]).collect();
        let (sx, sz) = extents(&stem);
        let stem_width = sx.max(sz);
        // The dome's top: the matter within 0.03 (material) of the apex, which must stay high above the stem's
        // foot. A mushroom whose stem buckled under its growing brim tips over (b1 did, on one path of its
        // snap-through, before its scene ended at t = 4) or sinks: with the pressure on to the end, on the path of
        // a tighter validity bound, b1's stem gave way in the last quarter and its cap sank onto the triangle, the
        // whole surface below 0.63, which a floor of 0.5 let pass (b1's header says why the pressure now stops at
        // t = 3.5). Measured: dome at 1.100 leaning 0.029 (b1), 1.280 leaning 0.001 (b2).
        let dome: Vec<[f64; 3]> = (0..p.len()).filter(|&v| norm(m[v]) < 0.03).map(|v| p[v]).collect();
        let k = dome.len() as f64;
        let (dx, dy, dz) = (
            dome.iter().map(|q| q[0]).sum::<f64>() / k,
            dome.iter().map(|q| q[1]).sum::<f64>() / k,
            dome.iter().map(|q| q[2]).sum::<f64>() / k,
        );
        let lean = (dx * dx + dz * dz).sqrt() / dy;
        println!(
            "{name}: stem top {top:.3}, stem width {stem_width:.3}, cap size {size:.3}, waviness {w:.4}, dome at \
             height {dy:.3} leaning {lean:.3}"
        );
        assert!(top > 0.5, "{name}: no stem grew ({top})");
        assert!(dy > 0.8 && lean < 0.25, "{name}: the mushroom tipped over or sank (dome at height {dy}, lean {lean})");
        // A cap that overhangs its stem. Measured: 1.245 over 0.737 (1.69×) without, 1.088 over 0.681 (1.60×)
        // with the normalisation (a trial run of the CLI with D_T = 1 and no normalisation, not repeated here, grew
        // no cap: the band only lengthened the stem).
        assert!(size > 1.4 * stem_width, "{name}: the cap ({size}) does not overhang the stem ({stem_width})");
        // b1's ruffles fold onto themselves: its self-contact keeps them from passing through (308 crossing
        // triangle pairs without it, measured with the CLI); b2's smooth cap does not need it.
        let crossed = crossings(&sim);
        println!("{name}: {crossed} crossing triangle pairs");
        assert_eq!(crossed, 0, "{name}: the grown surface passes through itself");
        w
    };
    let results = crate::common::side_by_side(["b1-mushroom", "b2-mushroom-normalized"], cap);
    // Measured: waviness 0.0736 with b1's fixed D_T = 1.8 (the brim ruffles), 0.0388 with the normalisation
    // (0.53×): the normalised brim is the smoother. (At t = 4.5, where the scenes used to end, with the pressure
    // on to the end: 0.0599 and 0.0405, but b1's stem buckled under its brim by then.)
    assert!(results[1] < 0.85 * results[0], "normalised cap not smoother: {results:?}");
}

/// What a leaf on a stem shows, from horizontal cross-sections every 0.05 of height (each a [`Slab`] 0.05 thick,
/// measured where it has at least six points).
#[derive(Debug)]
struct LeafShape {
    /// Height of the top.
    top: f64,
    /// The blade's greatest width (the widest section above 0.4 of the height), and its height.
    blade: (f64, f64),
    /// The neck: the narrowest section from a quarter of the height up to the blade's widest, `(height, widest,
    /// thinnest)`.
    neck: (f64, f64, f64),
    /// The greatest width-to-thickness ratio of the sections above the neck.
    flatness: f64,
    /// The width a tenth of the blade's length below the top, over the blade's greatest width.
    tip: f64,
    /// The blade's length (from the neck to the top) over its greatest width.
    elongation: f64,
}

fn leaf_shape(p: &[[f64; 3]]) -> LeafShape {
    let top = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
    let sections: Vec<(f64, f64, f64)> = (1..)
        .map(|i| 0.05 * f64::from(i))
        .take_while(|&y| y < top)
        .map(|y| (y, Slab::at(p, y, 0.025)))
        .filter(|(_, s)| s.points.len() >= 6)
        .map(|(y, s)| {
            let (w, t) = s.extents();
            (y, w, t)
        })
        .collect();
    let widest = |s: &&(f64, f64, f64), o: &&(f64, f64, f64)| s.1.total_cmp(&o.1);
    let &(y_blade, blade, _) = sections.iter().filter(|s| s.0 > 0.4 * top).max_by(widest).expect("a blade");
    let &neck = sections.iter().filter(|s| s.0 >= 0.25 * top && s.0 <= y_blade).min_by(widest).expect("a neck");
    let flatness = sections.iter().filter(|s| s.0 > neck.0).map(|s| s.1 / s.2).fold(0.0, f64::max);
    let length = top - neck.0;
    let near_tip = top - 0.1 * length;
    let tip = sections.iter().min_by(|a, b| (a.0 - near_tip).abs().total_cmp(&(b.0 - near_tip).abs())).expect("a tip");
    LeafShape { top, blade: (blade, y_blade), neck, flatness, tip: tip.1 / blade, elongation: length / blade }
}

#[test]
fn b3_leaf_grows_an_ovate_blade_on_a_round_stalk() {
    // At full resolution, like the mushrooms; the same scene without its hot curve (the apex spot alone) is the
    // control. The two runs grow side by side, each on its own thread.
    let shape = |leaf: bool| {
        let (mut scene, file) = full("b3-leaf");
        if !leaf {
            scene.curve.clear();
        }
        let sim = grow(&scene, &file);
        let s = leaf_shape(&positions(&sim));
        println!("b3 (leaf curve {leaf}): {s:?}");
        assert!(s.top > 1.0, "no stem grew ({})", s.top);
        assert_eq!(crossings(&sim), 0, "the stem or its blade passes through itself (leaf curve {leaf})");
        s
    };
    let shapes = crate::common::side_by_side([true, false], shape);
    let (leaf, paddle) = (&shapes[0], &shapes[1]);
    // Measured (2026-12-25, the scene's solver keeping no pairs between sub-steps, 24 of them within one): the blade
    // 0.90 wide at 0.85 over a neck of 0.68 x 0.62 at 0.55, up to 2.8 times wider than thick, 1.13 times longer than
    // wide, 0.41 of its width a tenth of its length below the tip (top 1.57). Without the curve: a paddle 0.99 wide,
    // 0.94 times as long as wide, still 0.78 of its width near its rounded top (1.29).
    assert!(leaf.flatness > 2.0, "the blade is not flat: {leaf:?}");
    assert!(leaf.neck.1 < 1.25 * leaf.neck.2, "the stalk under the blade is not round: {leaf:?}");
    assert!(leaf.blade.0 > 1.15 * leaf.neck.1, "the blade is not wider than its stalk: {leaf:?}");
    assert!(leaf.elongation > 1.1, "the blade is not longer than wide: {leaf:?}");
    assert!(leaf.tip < 0.6, "the blade does not narrow to a point: {leaf:?}");
    assert!(
        paddle.tip > 0.6 && paddle.elongation < 1.0,
        "without the hot curve the top should be a rounded paddle, wider than long: {paddle:?}"
    );
}

// ---------------------------------------------------------------------------------------------------------------
// (c) hot surfaces

#[test]
fn c1_pumpkin_has_as_many_ribs_as_painted_rigid_lines() {
    // The scene (eight rigid lines), and as the control the same scene with every other line left out (four).
    let mut found = Vec::new();
    for keep_every in [1, 2] {
        let (mut scene, file) = reduced("c1-pumpkin");
        let mut k = 0;
        scene.paint.retain(|s| {
            let line = s.values.rigidity.is_some();
            k += usize::from(line);
            !line || (k - 1) % keep_every == 0
        });
        let lines = scene.paint.iter().filter(|s| s.values.rigidity.is_some()).count();
        let sim = grow(&scene, &file);
        // Around the equator (material |y| < 0.15): radius about the axis against the angle.
        let eq = radius_around(&sim, |m| m[1].abs() < 0.15);
        let (lo, hi) = eq.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(r.1), hi.max(r.1)));
        let ribs = periodic_maxima(eq, 2, 0.25 * (hi - lo));
        println!("c1: {lines} rigid lines, {ribs} ribs around the equator, radius {lo:.3}..{hi:.3}");
        assert!((hi - lo) / hi > 0.05, "ribs too shallow: radius range {lo}..{hi}");
        assert_eq!(crossings(&sim), 0, "the pumpkin passes through itself ({lines} lines)");
        found.push((lines, ribs));
    }
    // Measured: 8 ribs for 8 lines (radius 1.069..1.219), 4 for 4 (1.100..1.244).
    for (lines, ribs) in &found {
        assert_eq!(ribs, lines, "{lines} rigid lines but {ribs} ribs");
    }
    assert_eq!(found[0].0, 8);
}

#[test]
fn c2_c3_leaf_rims_wave_and_more_with_the_high_frequency_tuning() {
    let mut waves = Vec::new();
    for name in ["c2-leaves-low", "c3-leaves-high"] {
        let sim = grow_reduced(name);
        let (n, amp) = rim_waves(&sim, 0.4, 1.0);
        println!("{name}: {n} rim waves, rim height range {amp:.3} of the radius");
        assert!(amp > 0.1, "{name}: rim barely leaves the plane ({amp})");
        assert_eq!(crossings(&sim), 0, "{name}: the rim's waves pass through each other");
        waves.push(n);
    }
    // Measured (15 rings): 3 waves (low, newton; rim height range 0.79 of the radius; 0.78 with lbfgs), 6 (high;
    // 0.61).
    assert!(waves[0] >= 2, "the low tuning's rim does not wave: {}", waves[0]);
    assert!(waves[1] > waves[0], "high-frequency tuning gave {} waves, low {}", waves[1], waves[0]);
}

#[test]
fn c4_flower_corners_lift_into_petals() {
    let sim = grow_reduced("c4-flower");
    let (p, m) = (positions(&sim), material(&sim));
    // Height of each corner's tip over the centre, along the centre's normal side (+Y on the start sheet).
    let centre: Vec<usize> = (0..p.len()).filter(|&v| m[v][0].hypot(m[v][2]) < 0.2).collect();
    let cy = centre.iter().map(|&v| p[v][1]).sum::<f64>() / centre.len() as f64;
    let mut lifts = Vec::new();
    for (sx, sz) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let corner = (0..p.len())
            .min_by(|&a, &b| dist(m[a], [sx, 0.0, sz]).total_cmp(&dist(m[b], [sx, 0.0, sz])))
            .expect("vertices");
        lifts.push(p[corner][1] - cy);
    }
    println!("c4: corner lifts over the centre {lifts:?}");
    // The petals rise to one side together (a cup of petals), each corner well out of the centre's plane.
    // Measured with the saturating pressure (`travel = 0.002`): 0.84, 0.84, 0.84, 0.84, up as at full resolution
    // (the start square's half-side is 1; with the linear load: −0.54, −0.82, −0.65, −0.52, and the centre folded
    // through itself).
    let side = lifts[0].signum();
    for l in &lifts {
        assert!(l * side > 0.2, "a corner did not lift into a petal: {lifts:?}");
    }
    // The saturating pressure (`travel`) keeps the free sheet from folding over its centre in one sub-step.
    assert_eq!(crossings(&sim), 0, "the petals or the centre pass through each other");
}

// ---------------------------------------------------------------------------------------------------------------
// (d) the unmade bed

/// Distance from `p` to an axis-aligned box (negative inside).
fn box_distance(p: [f64; 3], center: [f64; 3], half: [f64; 3]) -> f64 {
    let q = [0, 1, 2].map(|i| (p[i] - center[i]).abs() - half[i]);
    let out = norm(q.map(|c| c.max(0.0)));
    out + q[0].max(q[1]).max(q[2]).min(0.0)
}

/// Dominant wave direction of the folds among the vertices `keep`: the principal axis of the covariance of the
/// horizontal components `(n_x, n_z)` of their unit normals (the height field's slopes: they vary most across the
/// crests, i.e. along the direction of largest curvature). Returns the axis angle in the XZ plane (radians, from
/// +x toward +z, modulo π), the ratio of the two eigenvalues (1 = no preferred direction) and the rms slope
/// component along the axis.
fn wave_direction(sim: &Simulation, keep: &[bool]) -> (f64, f64, f64) {
    let mesh = sim.mesh();
    let normals: Vec<[f64; 2]> = mesh
        .vertices()
        .filter(|v| keep[v.index()])
        .map(|v| {
            let n = burgeon_mesh::geometry::vertex_normal(mesh, v);
            [n.x, n.z]
        })
        .collect();
    let k = normals.len() as f64;
    let (mx, mz) = (normals.iter().map(|n| n[0]).sum::<f64>() / k, normals.iter().map(|n| n[1]).sum::<f64>() / k);
    let (mut cxx, mut cxz, mut czz) = (0.0, 0.0, 0.0);
    for n in &normals {
        let (dx, dz) = (n[0] - mx, n[1] - mz);
        cxx += dx * dx / k;
        cxz += dx * dz / k;
        czz += dz * dz / k;
    }
    let disc = (0.25 * (cxx - czz) * (cxx - czz) + cxz * cxz).sqrt();
    let (l1, l2) = (0.5 * (cxx + czz) + disc, 0.5 * (cxx + czz) - disc);
    (0.5 * (2.0 * cxz).atan2(cxx - czz), l1 / l2.max(1e-30), l1.sqrt())
}

/// Angle between two axes (directions modulo π), in degrees, in [0, 90].
fn axis_angle_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d).to_degrees()
}

#[test]
fn d1_unmade_bed_folds_follow_the_strokes() {
    // The scene at 48 × 36 (a quarter fewer cells each way than the shipped 64 × 48; half resolution would leave
    // the folds, about 0.15 long, two edges per wave), and as the control the same scene with each stroke turned
    // 90° about its middle: the folds must turn with it.
    let mut found = Vec::new();
    for turn in [false, true] {
        let (mut scene, file) = full("d1-unmade-bed");
        scene.shape.nx = Some(48);
        scene.shape.nz = Some(36);
        if turn {
            for s in &mut scene.paint {
                let c = s.samples[s.samples.len() / 2];
                for q in &mut s.samples {
                    let (dx, dz) = (q[0] - c[0], q[2] - c[2]);
                    *q = [c[0] - dz, q[1], c[2] + dx];
                }
            }
        }
        // The strokes' direction (all parallel), from their first to last sample.
        let st = &scene.paint[0].samples;
        let stroke = (st[st.len() - 1][2] - st[0][2]).atan2(st[st.len() - 1][0] - st[0][0]);
        let burgeon_engine::contact::ObstacleShape::Box { center, half_extents: half, .. } = scene.obstacle[0].clone()
        else {
            panic!("the bed is a box");
        };
        let xi = scene.contact.thickness;
        let top = center[1] + half[1];
        let strokes = scene.paint.clone();
        let sim = grow(&scene, &file);
        let (p, m) = (positions(&sim), material(&sim));

        // Never inside the bed, and resting on it: the matter over the mattress away from the bands lies within
        // the barrier's band of its top, and the overhang hangs down the sides.
        let gap = p.iter().map(|&q| box_distance(q, center, half) - xi).fold(f64::MAX, f64::min);
        let painted = |v: usize, r: f64| {
            strokes.iter().any(|s| {
                s.samples.windows(2).any(|w| {
                    let (a, b) = (w[0], w[1]);
                    let ab = [b[0] - a[0], b[2] - a[2]];
                    let t = (((m[v][0] - a[0]) * ab[0] + (m[v][2] - a[2]) * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1]))
                        .clamp(0.0, 1.0);
                    (m[v][0] - a[0] - t * ab[0]).hypot(m[v][2] - a[2] - t * ab[1]) < r
                })
            })
        };
        let on_top = |q: [f64; 3]| q[0].abs() < half[0] - 0.1 && q[2].abs() < half[2] - 0.1;
        let flat: Vec<usize> = (0..p.len()).filter(|&v| on_top(p[v]) && !painted(v, 0.3)).collect();
        let resting =
            flat.iter().filter(|&&v| p[v][1] - top < xi + scene.contact.band + 0.01).count() as f64 / flat.len() as f64;
        let corners: Vec<f64> =
            (0..p.len()).filter(|&v| m[v][0].abs() > 1.15 && m[v][2].abs() > 0.85).map(|v| p[v][1]).collect();
        let corner_y = corners.iter().sum::<f64>() / corners.len() as f64;

        // The folds: the painted matter (within 0.15 of a stroke, the brush's core) now over the mattress.
        let keep: Vec<bool> = (0..p.len()).map(|v| painted(v, 0.15) && on_top(p[v]) && p[v][1] > top).collect();
        let (wave, ratio, slope) = wave_direction(&sim, &keep);
        let height = (0..p.len()).filter(|&v| keep[v]).map(|v| p[v][1] - top).fold(0.0, f64::max);
        let off = axis_angle_deg(wave, stroke);
        println!(
            "d1 (turned {turn}): min gap to the bed {gap:.2e}; {:.0} % of the flat cover within the band of the top; \
             corners at y = {corner_y:.3} (top {top}); {} painted vertices on top, folds up to {height:.3}; wave \
             direction {:.1}°, strokes {:.1}°: {off:.1}° apart; eigenvalue ratio {ratio:.2}, rms slope {slope:.3}",
            100.0 * resting,
            keep.iter().filter(|&&k| k).count(),
            wave.to_degrees(),
            stroke.to_degrees(),
        );
        // Extra length along the strokes buckles the bands with crests across them: the wave (the direction of
        // largest curvature) is along the strokes, the crests (least curvature) across. Measured (48 × 36): gap to
        // the thickness 2.9e-3, 100 % of the flat cover resting, corners at −0.53 (top −0.05), folds up to 0.099;
        // wave 53.2° against strokes at 60.0° (6.8° apart), eigenvalue ratio 9.8; turned: −27.3° against 150.0°
        // (2.7° apart), ratio 8.1.
        assert!(gap >= -1e-6, "a vertex is within the contact thickness of the bed: gap {gap}");
        assert!(resting > 0.8, "the cover does not rest on the bed: {:.0} % on its top", 100.0 * resting);
        assert!(corner_y < top - 0.2, "the cover does not hang over the sides: corners at {corner_y}");
        assert!(height > 0.03, "no folds in the painted bands (highest {height})");
        assert!(ratio > 2.0, "the folds have no clear direction: eigenvalue ratio {ratio}");
        assert!(off < 30.0, "the folds' wave is {off:.1}° from the strokes");
        // The cover folds without passing through itself (no self-contact needed: the folds stand apart).
        assert_eq!(crossings(&sim), 0, "the cover passes through itself");
        found.push(wave);
    }
    assert!(axis_angle_deg(found[0], found[1]) > 60.0, "turning the strokes did not turn the folds: {found:?}");
}

// ---------------------------------------------------------------------------------------------------------------
// (e) the table cloth, (f) the cabbage leaf, (g) procedural growth

#[test]
fn e1_tablecloth_hem_falls_into_radial_folds() {
    let sim = grow_reduced("e1-tablecloth");
    // The hem: the bottom ring of the cylinder (material y ≈ 0); its radius about the axis against the angle.
    let hem = radius_around(&sim, |m| m[1] < 0.02);
    let (lo, hi) = hem.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(r.1), hi.max(r.1)));
    let folds = periodic_maxima(hem, 1, 0.2 * (hi - lo));
    let top = radius_around(&sim, |m| m[1] > 0.99);
    let top_r = top.iter().map(|r| r.1).sum::<f64>() / top.len() as f64;
    println!("e1: {folds} folds at the hem, hem radius {lo:.3}..{hi:.3}, top circle radius {top_r:.4}");
    // Measured (48 around, 9 rows): 7 folds, hem radius 0.611..1.252, top circle radius 0.9998.
    assert!(folds >= 6, "only {folds} folds at the hem");
    assert!((top_r - 1.0).abs() < 0.02, "the top circle should keep zero expansion: radius {top_r}");
    assert!(hi > 1.2, "the hem did not flare out: largest radius {hi}");
    assert_eq!(crossings(&sim), 0, "the folds of the hem pass through each other");
}

#[test]
fn f1_cabbage_leaf_ruffles_and_blisters_between_its_veins() {
    // The reduced resolution is the coarse blade the scene's generator writes beside the full one (15 rings, 721
    // vertices, against 30 and 2,791): `Scene::preview` keeps mesh files as they are.
    let (mut scene, file) = full("f1-cabbage");
    scene.shape.path = Some(PathBuf::from("cabbage-leaf-coarse.obj"));
    let mut sim = grow(&scene, &file);
    let (n, amp) = rim_waves(&sim, 0.3, 1.0);
    // Blisters: the curvature of the areoles (painted rigidity under 5, of the texture's 1 to 400, away from the
    // margin) against that of the veins' axes (over 200), which stay smooth grooves between them.
    let rigidity = sim.paint_layer().rigidity;
    let m = material(&sim);
    let props = sim.vertex_properties();
    let h = &props.iter().find(|(name, _)| *name == "mean_curvature").expect("mean curvature").1;
    let mean_abs = |keep: &dyn Fn(usize) -> bool| {
        let v: Vec<f64> = (0..h.len()).filter(|&i| keep(i)).map(|i| h[i].abs()).collect();
        (v.iter().sum::<f64>() / v.len().max(1) as f64, v.len())
    };
    let inner = |i: usize| norm([m[i][0], 0.0, m[i][2] + 0.05]) < 0.6;
    let (areoles, na) = mean_abs(&|i| inner(i) && rigidity[i] < 5.0);
    let (veins, nv) = mean_abs(&|i| inner(i) && rigidity[i] > 200.0);
    println!(
        "f1: {n} rim waves, rim height range {amp:.3} of the radius; mean |H| {areoles:.3} on {na} areole vertices, \
         {veins:.3} on {nv} vein vertices"
    );
    // Measured (the coarse blade, 1,202 vertices at the end): 4 rim waves, range 0.669; mean |H| 4.16 on 159 areole
    // vertices, 0.64 on 105 vein vertices.
    assert!(n >= 4, "only {n} rim waves: not ruffled");
    assert!(amp > 0.5, "rim height range {amp} of the radius: not ruffled");
    assert!(na >= 50 && nv >= 50, "too few areole ({na}) or vein ({nv}) vertices to compare");
    assert!(areoles > 2.0 * veins, "the areoles (mean |H| {areoles}) are not blistered against the veins ({veins})");
    assert_eq!(crossings(&sim), 0, "the leaf passes through itself");
}

#[test]
fn g1_procedural_plant_has_one_tip_per_apex_for_each_seed() {
    // At full resolution (2,562 vertices at the start): the thin branches of the second generation need it. The
    // scene's seed and another one: the apexes split at different random times, and each apex grows its own tip.
    // Tips are counted on the output mesh as the farthest points along the surface from the sphere's lower half
    // ([`branch_tips`]): a branch that droops below its fork still ends in one (where the height over the sphere
    // peaks at its elbow), and maxima within 0.25 of a farther one (the two corners a leaf can end in) count once;
    // the tips of different branches stood 0.69 apart or more.
    // The two seeds grow side by side, each on its own thread (each run is deterministic whatever the thread
    // count).
    let run = |seed: Option<u64>| {
        let (mut scene, file) = full("g1-procedural");
        if let Some(s) = seed {
            scene.initial.seed = s;
        }
        let sim = grow(&scene, &file);
        let reach = branch_tips(&sim, 0.0, 0.0).iter().map(|t| t.1).fold(0.0, f64::max);
        let found = branch_tips(&sim, 0.25 * reach, 0.25);
        let births: Vec<f64> = sim.spots().map(|(_, s)| s.born).collect();
        let spots: Vec<[f64; 3]> = sim.spots().map(|(id, _)| sim.spot_position(id).expect("spot")).collect();
        println!(
            "g1 (seed {}): {} splits, {} apexes born at {births:?}, {} tips (reach beyond the sphere's top) {found:?}",
            scene.initial.seed,
            sim.stats().spot_splits,
            births.len(),
            found.len()
        );
        assert!(births.len() >= 3, "seed {}: only {} apexes", scene.initial.seed, births.len());
        assert_eq!(
            found.len(),
            births.len(),
            "seed {}: {} apexes but {} tips",
            scene.initial.seed,
            births.len(),
            found.len()
        );
        for s in &spots {
            assert!(
                found.iter().any(|t| dist(t.0, *s) < 0.4),
                "seed {}: no tip near the apex at {s:?}",
                scene.initial.seed
            );
        }
        assert_eq!(crossings(&sim), 0, "seed {}: the branches pass through each other", scene.initial.seed);
        births
    };
    let runs = crate::common::side_by_side([None, Some(5)], run);
    // Measured (with self-contact): seed 3, 4 apexes (born at 5.12, 5.12, 5.23, 5.23) and 4 tips, reaching
    // 1.35–1.55 beyond the sphere's top; seed 5, 4 apexes (4.85, 4.85, 5.05, 5.05) and 4 tips (1.27–1.60); no
    // crossing triangle pairs. Every maximum was a branch's tip (none merged). The earlier splits (time 1.0, interval 0.8, end 4.5)
    // grew branches tangled over the sphere, also 4 tips (0.56–0.97 beyond the top).
    assert_ne!(runs[0], runs[1], "two seeds split at the same times");
}
