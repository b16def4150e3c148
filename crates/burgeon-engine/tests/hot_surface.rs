//! Hot surfaces (§4.3) through the simulation and scene files: strokes from a scene and from the API agree,
//! the eraser restores, painted growth follows its time offset and pace, textures and interpolation reach the
//! layer.

use std::path::Path;

use burgeon_engine::Scene;
use burgeon_engine::kernel::Kernel;
use burgeon_engine::paint::{PaintValues, Stroke};
use burgeon_engine::run;

const SCENE: &str = r#"
[shape]
kind = "sheet"
width = 2.0
depth = 2.0
nx = 20
nz = 20

[[paint]]
samples = [[-0.6, 0.0, -0.1], [0.0, 0.0, 0.1], [0.6, 0.0, 0.0]]
radius = 0.3
falloff = "smoothstep"
strength = 0.8
values = { d1 = 1.5, d2 = 1.1, t0 = 0.5, pace = 2.0, rigidity = 3.0 }
orient = true

[time]
end = 1.0
"#;

fn stroke() -> Stroke {
    Stroke {
        samples: vec![[-0.6, 0.0, -0.1], [0.0, 0.0, 0.1], [0.6, 0.0, 0.0]],
        radius: 0.3,
        falloff: Kernel::Smoothstep,
        strength: 0.8,
        erase: false,
        values: PaintValues { d1: Some(1.5), d2: Some(1.1), t0: Some(0.5), pace: Some(2.0), rigidity: Some(3.0) },
        orient: true,
    }
}

fn scene(text: &str) -> Scene {
    let scene = Scene::parse(text, Path::new("test.toml")).expect("parse");
    scene.check(text, Path::new("test.toml")).expect("check");
    scene
}

#[test]
fn a_stroke_from_a_scene_and_the_same_stroke_through_the_api_paint_the_same_values() {
    let from_scene = run::prepare(&scene(SCENE), Path::new("test.toml")).expect("prepare");
    let bare = SCENE.split("[[paint]]").next().expect("head").to_string() + "[time]\nend = 1.0\n";
    let mut from_api = run::prepare(&scene(&bare), Path::new("test.toml")).expect("prepare");
    let before = from_api.paint_layer();
    let changed = from_api.apply_stroke(&stroke()).expect("stroke");
    assert!(changed.len() > 20, "the stroke should cover many vertices, got {}", changed.len());
    let (a, b) = (from_scene.paint_layer(), from_api.paint_layer());
    assert_eq!(a, b, "scene and API strokes differ");
    for v in 0..a.len() {
        let touched = changed.binary_search(&v).is_ok();
        assert_eq!(a.log_d1[v] != before.log_d1[v], touched, "vertex {v}");
    }
    // The eraser (constant falloff, full strength, wider) restores every painted value.
    let eraser = Stroke { radius: 0.35, falloff: Kernel::Constant, strength: 1.0, erase: true, ..stroke() };
    from_api.apply_stroke(&eraser).expect("erase");
    let after = from_api.paint_layer();
    assert_eq!(after.log_d1, before.log_d1);
    assert_eq!(after.log_d2, before.log_d2);
    assert_eq!(after.t0, before.t0);
    assert_eq!(after.pace, before.pace);
    for (x, y) in after.rigidity.iter().zip(&before.rigidity) {
        assert!((x - y).abs() < 1e-15);
    }
}

#[test]
fn painted_growth_acts_only_on_painted_vertices_and_only_while_t_minus_t0_times_pace_is_below_one() {
    let bare = SCENE.split("[[paint]]").next().expect("head").to_string() + "[time]\nend = 1.0\n";
    let mut sim = run::prepare(&scene(&bare), Path::new("test.toml")).expect("prepare");
    let mut layer = sim.paint_layer();
    let x = sim.pose();
    // Paint the half x < 0: D1 = 1.5, D2 = 1.2, active on [0.5, 1.0) (t0 = 0.5, pace = 2).
    for v in 0..layer.len() {
        if x[3 * v] < 0.0 {
            layer.log_d1[v] = 1.5f64.ln();
            layer.log_d2[v] = 1.2f64.ln();
            layer.t0[v] = 0.5;
            layer.pace[v] = 2.0;
        }
    }
    sim.set_paint_layer(&layer).expect("layer");
    let r0 = sim.rest_state();
    sim.grow_rest_state(0.0, 0.5);
    assert!(sim.rest_state().rest_len == r0.rest_len, "growth before the time offset");
    sim.grow_rest_state(0.5, 0.75);
    let r1 = sim.rest_state();
    let edges = sim.model().topology.edges.clone();
    let mut grown = 0;
    for (e, &[a, b]) in edges.iter().enumerate() {
        let painted = layer.is_painted(a as usize) || layer.is_painted(b as usize);
        if !painted {
            assert!(r1.rest_len[e] == r0.rest_len[e], "unpainted edge {e} grew");
        } else {
            assert!(r1.rest_len[e] > r0.rest_len[e], "painted edge {e} did not grow");
            grown += 1;
        }
    }
    assert!(grown > 100, "only {grown} painted edges");
    // An edge with both ends painted, along x (D1 along the frame axis x): ×1.5^0.25 over [0.5, 0.75].
    let (e, _) = edges
        .iter()
        .enumerate()
        .find(|(_, ab)| {
            let (a, b) = (ab[0] as usize, ab[1] as usize);
            layer.is_painted(a) && layer.is_painted(b) && (x[3 * a + 2] - x[3 * b + 2]).abs() < 1e-12
        })
        .expect("an x edge");
    assert!((r1.rest_len[e] / r0.rest_len[e] - 1.5f64.powf(0.25)).abs() < 1e-12);
    // Past t0 + 1/pace = 1.0 nothing grows any more.
    sim.grow_rest_state(0.75, 1.0);
    let r2 = sim.rest_state();
    sim.grow_rest_state(1.0, 2.0);
    assert!(sim.rest_state().rest_len == r2.rest_len, "growth after the pace ran out");
}

#[test]
fn texture_and_interpolation_in_a_scene_reach_the_paint_layer() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 8×1 image: columns 0–3 and 7 red 255, 4–6 red 0 (u wraps, so column 7 borders column 0).
    let red = [255u8, 255, 255, 255, 0, 0, 0, 255];
    let img = image::RgbaImage::from_raw(8, 1, red.iter().flat_map(|&r| [r, 0, 0, 255]).collect()).expect("image");
    img.save(dir.path().join("t.png")).expect("png");
    let text = r#"
[shape]
kind = "sheet"
width = 2.0
depth = 2.0
nx = 16
nz = 16

[[texture]]
path = "t.png"
projection = { kind = "planar", origin = [-1.0, 0.0, -1.0], u_axis = [2.0, 0.0, 0.0], v_axis = [0.0, 0.0, 2.0] }
maps = [{ channel = "r", target = "d1", min = 1.0, max = 2.0 }, { channel = "r", target = "d2", min = 1.0, max = 2.0 }]
region = { kind = "box", min = [-1.0, -1.0, -1.0], max = [-0.6, 1.0, 1.0] }

[[interpolate]]
region = { kind = "box", min = [-0.55, -1.0, -1.0], max = [0.55, 1.0, 1.0] }

[time]
end = 1.0
"#;
    let file = dir.path().join("scene.toml");
    std::fs::write(&file, text).expect("write");
    let scene = Scene::load(&file).expect("load");
    let sim = run::prepare(&scene, &file).expect("prepare");
    let layer = sim.paint_layer();
    let x = sim.pose();
    let mut inside = Vec::new();
    for v in 0..layer.len() {
        let px = x[3 * v];
        if px < -0.6 {
            // Red 1 over u < 0.5 (x < 0): ln D1 = ln 2.
            assert!((layer.log_d1[v] - 2f64.ln()).abs() < 1e-9, "vertex {v} at x = {px}: {}", layer.log_d1[v]);
        } else if px > 0.6 {
            assert_eq!(layer.log_d1[v], 0.0, "outside the texture region");
        } else if px > -0.55 && px < 0.55 {
            inside.push((px, layer.log_d1[v]));
        }
    }
    // Harmonic between ln 2 (left) and 0 (right): strictly between, decreasing with x.
    assert!(!inside.is_empty());
    for (px, l) in &inside {
        assert!(*l > 0.0 && *l < 2f64.ln(), "interpolated value {l} at x = {px} out of range");
    }
    inside.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(inside.first().expect("first").1 > inside.last().expect("last").1);
}

#[test]
fn painted_rigidity_stiffens_the_energy_model() {
    let bare = SCENE.split("[[paint]]").next().expect("head").to_string() + "[time]\nend = 1.0\n";
    let mut sim = run::prepare(&scene(&bare), Path::new("test.toml")).expect("prepare");
    // Stretch the rest state a little so there is energy, then paint rigidity ×2 everywhere: energy doubles.
    for l in sim.rest_len_mut() {
        *l *= 1.01;
    }
    let e1 = sim.energy().total();
    let everywhere = Stroke {
        samples: vec![[0.0, 0.0, 0.0]],
        radius: 10.0,
        falloff: Kernel::Constant,
        strength: 1.0,
        erase: false,
        values: PaintValues { rigidity: Some(2.0), ..PaintValues::default() },
        orient: false,
    };
    sim.apply_stroke(&everywhere).expect("stroke");
    let e2 = sim.energy().total();
    assert!(e1 > 0.0 && (e2 / e1 - 2.0).abs() < 1e-9, "energy {e1} → {e2}");
    assert_eq!(sim.model().rigidity.len(), sim.mesh().vertex_count());
}
