//! Hot surfaces (§4.3): brush strokes, the eraser, texture projection, Laplace interpolation, diffusion and
//! tensor interpolation, each checked against an independent computation.

use std::f64::consts::PI;

use burgeon_engine::interpolate::{
    InterpolateError, cotan_laplacian, diffuse, interpolate_region, interpolate_tensors, laplace_interpolate,
    lumped_mass,
};
use burgeon_engine::kernel::Kernel;
use burgeon_engine::paint::{PaintLayer, PaintValues, Stroke, apply_stroke};
use burgeon_engine::texture::{Channel, ChannelMap, Projection, Target, Texture, TextureError, apply_texture};

/// Deterministic pseudo-random numbers in [0, 1) (64-bit LCG, top bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// A flat `w × h` grid in the XY plane (normals +Z) of `nx × ny` cells split alternately; interior vertices are
/// jittered by `jitter` cells (which makes triangles obtuse). Vertex `(i, j)` has index `j (nx + 1) + i`.
fn grid(nx: usize, ny: usize, w: f64, h: f64, jitter: f64, seed: u64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut rng = Lcg(seed);
    let mut x = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let inner = i > 0 && i < nx && j > 0 && j < ny;
            let (dx, dy) = if inner { (jitter * rng.sym(), jitter * rng.sym()) } else { (0.0, 0.0) };
            x.push([(i as f64 + dx) * w / nx as f64, (j as f64 + dy) * h / ny as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                f.extend([[a, b, c], [a, c, d]]);
            } else {
                f.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    for t in &f {
        let p = t.map(|v| x[v as usize]);
        let area = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
        assert!(area > 0.0, "jitter {jitter} folded a triangle");
    }
    (x, f)
}

fn is_boundary(i: usize, j: usize, nx: usize, ny: usize) -> bool {
    i == 0 || j == 0 || i == nx || j == ny
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Brute-force distance from `x` to a polyline: the closest of `per_segment` evenly spaced points on each segment
/// (error at most half the spacing).
fn dense_distance(x: [f64; 3], samples: &[[f64; 3]], per_segment: usize) -> f64 {
    let mut best = f64::INFINITY;
    if samples.len() == 1 {
        return norm(sub(x, samples[0]));
    }
    for w in samples.windows(2) {
        for k in 0..=per_segment {
            let t = k as f64 / per_segment as f64;
            let p = [0, 1, 2].map(|c| w[0][c] + t * (w[1][c] - w[0][c]));
            best = best.min(norm(sub(x, p)));
        }
    }
    best
}

fn layer_bits(l: &PaintLayer) -> Vec<u64> {
    let mut out = Vec::new();
    for v in 0..l.len() {
        out.extend([l.log_d1[v], l.log_d2[v], l.t0[v], l.pace[v], l.rigidity[v]].map(f64::to_bits));
        out.extend(l.dir[v].map(f64::to_bits));
    }
    out
}

fn painted_stroke() -> Stroke {
    Stroke {
        // Samples 0.3 apart with radius 0.08: a gap-free stroke needs the segments, not only the samples.
        samples: vec![[0.1, 0.2, 0.0], [0.4, 0.25, 0.0], [0.7, 0.5, 0.01], [0.75, 0.8, 0.0]],
        radius: 0.08,
        falloff: Kernel::Smoothstep,
        strength: 0.7,
        erase: false,
        values: PaintValues { d1: Some(2.0), d2: Some(1.5), t0: Some(0.5), pace: Some(0.25), rigidity: Some(3.0) },
        orient: true,
    }
}

#[test]
fn stroke_changes_exactly_the_vertices_within_radius_of_its_polyline_with_the_blend_formula() {
    let (x, _) = grid(50, 50, 1.0, 1.0, 0.3, 7);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let mut layer = PaintLayer::new(x.len(), vec![[0.0, 1.0, 0.0]; x.len()]);
    // Start from non-default values so the blend is visible.
    let mut rng = Lcg(3);
    for v in 0..x.len() {
        layer.log_d1[v] = 0.3 * rng.sym();
        layer.log_d2[v] = 0.3 * rng.sym();
        layer.t0[v] = rng.next();
        layer.pace[v] = rng.next();
        layer.rigidity[v] = 0.5 + rng.next();
    }
    let before = layer.clone();
    let stroke = painted_stroke();
    stroke.check().expect("a valid stroke");
    let changed = apply_stroke(&mut layer, &x, &normals, &stroke);
    assert!(changed.windows(2).all(|w| w[0] < w[1]), "indices sorted and unique");

    let r = stroke.radius;
    let mut in_gap = 0;
    for v in 0..x.len() {
        let d = dense_distance(x[v], &stroke.samples, 20_000);
        let inside = changed.binary_search(&v).is_ok();
        if (d - r).abs() > 1e-4 {
            assert_eq!(inside, d < r, "vertex {v} at distance {d} (radius {r})");
        }
        if !inside {
            assert_eq!(layer.log_d1[v].to_bits(), before.log_d1[v].to_bits());
            assert_eq!(layer.rigidity[v].to_bits(), before.rigidity[v].to_bits());
            assert_eq!(layer.dir[v], before.dir[v]);
            continue;
        }
        if stroke.samples.iter().all(|c| norm(sub(x[v], *c)) >= r) {
            in_gap += 1;
        }
        // α = s · w(d / r) (the dense distance is within 2e-5 of the exact one; w' ≤ 1.5 / r).
        let a = stroke.strength * stroke.falloff.weight(d / r);
        let tol = 1e-3;
        let lerp = |old: f64, t: f64| (1.0 - a) * old + a * t;
        assert!((layer.log_d1[v] - lerp(before.log_d1[v], 2f64.ln())).abs() < tol, "ln D1 at {v}");
        assert!((layer.log_d2[v] - lerp(before.log_d2[v], 1.5f64.ln())).abs() < tol, "ln D2 at {v}");
        assert!((layer.t0[v] - lerp(before.t0[v], 0.5)).abs() < tol, "t0 at {v}");
        assert!((layer.pace[v] - lerp(before.pace[v], 0.25)).abs() < tol, "pace at {v}");
        let k = lerp(before.rigidity[v].ln(), 3f64.ln()).exp();
        assert!((layer.rigidity[v] - k).abs() < tol, "rigidity at {v}: {} vs {k}", layer.rigidity[v]);
        // The direction stays a unit tangent vector.
        assert!((norm(layer.dir[v]) - 1.0).abs() < 1e-12 && layer.dir[v][2].abs() < 1e-12);
    }
    assert!(changed.len() > 100, "the stroke painted {} vertices", changed.len());
    assert!(in_gap > 20, "only {in_gap} vertices between samples were painted");
}

#[test]
fn single_sample_is_a_dab_with_exact_kernel_weights() {
    let (x, _) = grid(20, 20, 1.0, 1.0, 0.0, 1);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let mut layer = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
    let stroke = Stroke {
        samples: vec![[0.5, 0.5, 0.0]],
        radius: 0.2,
        falloff: Kernel::Gaussian,
        strength: 1.0,
        erase: false,
        values: PaintValues { d1: Some(3.0), ..Default::default() },
        orient: true,
    };
    let changed = apply_stroke(&mut layer, &x, &normals, &stroke);
    let expected: Vec<usize> = (0..x.len()).filter(|&v| norm(sub(x[v], [0.5, 0.5, 0.0])) < 0.2).collect();
    assert_eq!(changed, expected);
    for &v in &changed {
        let w = Kernel::Gaussian.weight(norm(sub(x[v], [0.5, 0.5, 0.0])) / 0.2);
        assert!((layer.log_d1[v] - w * 3f64.ln()).abs() < 1e-14);
        assert_eq!(layer.log_d2[v], 0.0, "D2 not painted");
        assert_eq!(layer.dir[v], [1.0, 0.0, 0.0], "a dab paints no orientation");
    }
    // The centre vertex (index 10·21 + 10) gets the full target.
    assert!((layer.log_d1[220] - 3f64.ln()).abs() < 1e-15);
}

#[test]
fn oriented_stroke_along_x_paints_dir_along_x() {
    let (x, _) = grid(30, 30, 1.0, 1.0, 0.25, 11);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let mut rng = Lcg(5);
    let dirs: Vec<[f64; 3]> = (0..x.len())
        .map(|_| {
            let a = PI * rng.sym();
            [a.cos(), a.sin(), 0.0]
        })
        .collect();
    for (samples, falloff, strength) in [
        (vec![[0.1, 0.5, 0.0], [0.5, 0.5, 0.0], [0.9, 0.5, 0.0]], Kernel::Constant, 1.0),
        // Backwards and slightly off the plane: the same axis once projected.
        (vec![[0.9, 0.4, 0.2], [0.1, 0.4, -0.1]], Kernel::Constant, 1.0),
    ] {
        let mut layer = PaintLayer::new(x.len(), dirs.clone());
        let stroke = Stroke {
            samples,
            radius: 0.15,
            falloff,
            strength,
            erase: false,
            values: PaintValues { d1: Some(2.0), ..Default::default() },
            orient: true,
        };
        let changed = apply_stroke(&mut layer, &x, &normals, &stroke);
        assert!(changed.len() > 50);
        for v in 0..x.len() {
            if changed.binary_search(&v).is_ok() {
                let d = layer.dir[v];
                assert!((d[0].abs() - 1.0).abs() < 1e-12 && d[1].abs() < 1e-12 && d[2].abs() < 1e-12, "{d:?}");
            } else {
                assert_eq!(layer.dir[v], dirs[v]);
            }
        }
    }
    // A partial stroke turns each direction toward ±x, by less than the full angle, staying a unit tangent.
    let mut layer = PaintLayer::new(x.len(), dirs.clone());
    let stroke = Stroke {
        samples: vec![[0.1, 0.5, 0.0], [0.9, 0.5, 0.0]],
        radius: 0.2,
        falloff: Kernel::Smoothstep,
        strength: 0.5,
        erase: false,
        values: PaintValues::default(),
        orient: true,
    };
    let changed = apply_stroke(&mut layer, &x, &normals, &stroke);
    for &v in &changed {
        let (old, new) = (dirs[v], layer.dir[v]);
        let axis_angle = |d: [f64; 3]| d[0].abs().min(1.0).acos();
        assert!((norm(new) - 1.0).abs() < 1e-12 && new[2] == 0.0);
        assert!(axis_angle(new) <= axis_angle(old) + 1e-12, "vertex {v} turned away from x");
        let near = (x[v][1] - 0.5).abs() < 0.1 && x[v][0] > 0.1 && x[v][0] < 0.9;
        if near && old[0].abs() < 0.9 {
            assert!(axis_angle(new) < axis_angle(old) - 1e-6, "vertex {v} did not turn");
        }
    }
    // Untouched channels: only the orientation was painted.
    assert!(layer.log_d1.iter().all(|&l| l == 0.0));
}

#[test]
fn orientation_is_projected_on_the_tangent_plane() {
    // A plane tilted about x: normal (0, −sin a, cos a). A stroke moving along +y projects to the plane's slope.
    let a: f64 = 0.6;
    let n = [0.0, -a.sin(), a.cos()];
    let x = vec![[0.0, 0.0, 0.0]];
    let mut layer = PaintLayer::new(1, vec![[1.0, 0.0, 0.0]]);
    let stroke = Stroke {
        samples: vec![[0.0, -0.1, 0.0], [0.0, 0.1, 0.0]],
        radius: 0.5,
        falloff: Kernel::Constant,
        strength: 1.0,
        erase: false,
        values: PaintValues::default(),
        orient: true,
    };
    assert_eq!(apply_stroke(&mut layer, &x, &[n], &stroke), vec![0]);
    let d = layer.dir[0];
    let slope = [0.0, a.cos(), a.sin()];
    assert!((dot(d, slope).abs() - 1.0).abs() < 1e-14, "{d:?}");
    assert!(dot(d, n).abs() < 1e-15);
}

#[test]
fn apply_stroke_twice_from_scratch_gives_identical_bits() {
    let (x, _) = grid(40, 40, 1.0, 1.0, 0.3, 2);
    let normals: Vec<[f64; 3]> = x
        .iter()
        .map(|p| {
            let v = [0.1 * p[1], -0.2 * p[0], 1.0];
            let l = norm(v);
            v.map(|c| c / l)
        })
        .collect();
    let run = || {
        let mut layer = PaintLayer::new(x.len(), vec![[0.6, 0.8, 0.0]; x.len()]);
        let mut all = Vec::new();
        all.push(apply_stroke(&mut layer, &x, &normals, &painted_stroke()));
        let mut second = painted_stroke();
        second.samples.reverse();
        second.falloff = Kernel::Gaussian;
        second.values.d1 = Some(0.7);
        all.push(apply_stroke(&mut layer, &x, &normals, &second));
        (layer_bits(&layer), all)
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    assert!(!a.1[0].is_empty());
}

#[test]
fn full_strength_eraser_restores_the_defaults() {
    let (x, _) = grid(40, 40, 1.0, 1.0, 0.3, 9);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let fresh = PaintLayer::new(x.len(), vec![[0.0, 1.0, 0.0]; x.len()]);
    let mut layer = fresh.clone();
    let first = painted_stroke();
    let mut second = painted_stroke();
    second.samples = vec![[0.8, 0.1, 0.0], [0.2, 0.9, 0.0]];
    second.falloff = Kernel::Gaussian;
    second.values = PaintValues { d1: Some(0.5), d2: Some(4.0), t0: Some(-2.0), pace: Some(3.0), rigidity: Some(0.1) };
    let mut painted = apply_stroke(&mut layer, &x, &normals, &first);
    painted.extend(apply_stroke(&mut layer, &x, &normals, &second));
    assert!(painted.len() > 100);
    let dirs_before = layer.dir.clone();

    // A partial eraser moves every channel toward its default.
    let mut partial = layer.clone();
    let mut soft = first.clone();
    soft.erase = true;
    soft.strength = 0.5;
    for v in apply_stroke(&mut partial, &x, &normals, &soft) {
        assert!(partial.log_d1[v].abs() < layer.log_d1[v].abs() || layer.log_d1[v] == 0.0);
        assert!(partial.rigidity[v].ln().abs() < layer.rigidity[v].ln().abs() || layer.rigidity[v] == 1.0);
    }

    for s in [&first, &second] {
        let eraser = Stroke { erase: true, falloff: Kernel::Constant, strength: 1.0, ..s.clone() };
        apply_stroke(&mut layer, &x, &normals, &eraser);
    }
    for v in 0..x.len() {
        assert_eq!(layer.log_d1[v].to_bits(), 0f64.to_bits(), "ln D1 at {v}");
        assert_eq!(layer.log_d2[v].to_bits(), 0f64.to_bits(), "ln D2 at {v}");
        assert!(layer.t0[v].abs() <= 1e-15 && layer.pace[v].abs() <= 1e-15);
        assert!((layer.rigidity[v] - 1.0).abs() <= 1e-15);
        assert!(!layer.is_painted(v));
    }
    assert_eq!(layer.dir, dirs_before, "the eraser leaves directions alone");
    assert_eq!(layer.log_d1, fresh.log_d1);
}

#[test]
fn stroke_check_names_the_bad_field() {
    let ok = painted_stroke();
    assert_eq!(ok.check(), Ok(()));
    let cases: Vec<(Stroke, &str)> = vec![
        (Stroke { samples: vec![], ..ok.clone() }, "samples"),
        (
            Stroke { samples: vec![[0.0; 3], [0.0; 3], [0.0; 3], [0.0, f64::NAN, 0.0]], ..ok.clone() },
            "samples[3] is not finite",
        ),
        (Stroke { radius: -1.0, ..ok.clone() }, "radius must be > 0, got -1"),
        (Stroke { radius: f64::NAN, ..ok.clone() }, "radius"),
        (Stroke { strength: 0.0, ..ok.clone() }, "strength"),
        (Stroke { strength: 1.5, ..ok.clone() }, "strength"),
        (Stroke { values: PaintValues { d1: Some(0.0), ..Default::default() }, ..ok.clone() }, "values.d1 must be > 0"),
        (Stroke { values: PaintValues { d2: Some(-2.0), ..Default::default() }, ..ok.clone() }, "values.d2"),
        (Stroke { values: PaintValues { rigidity: Some(0.0), ..Default::default() }, ..ok.clone() }, "rigidity"),
        (Stroke { values: PaintValues { pace: Some(-0.5), ..Default::default() }, ..ok.clone() }, "values.pace"),
        (Stroke { values: PaintValues { t0: Some(f64::INFINITY), ..Default::default() }, ..ok.clone() }, "t0"),
    ];
    for (s, want) in cases {
        let err = s.check().expect_err(want);
        assert!(err.contains(want), "{err:?} should mention {want:?}");
    }
}

#[test]
fn strokes_deserialize_with_defaults_and_reject_unknown_keys() {
    let s: Stroke = toml::from_str("samples = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\nradius = 0.2\n[values]\nd1 = 1.5\n")
        .expect("valid stroke");
    assert_eq!(s.falloff, Kernel::Smoothstep);
    assert_eq!(s.strength, 1.0);
    assert!(!s.erase && !s.orient);
    assert_eq!(s.values, PaintValues { d1: Some(1.5), ..Default::default() });
    let bad = toml::from_str::<Stroke>("samples = [[0.0, 0.0, 0.0]]\nradius = 0.2\nradius2 = 1\n");
    assert!(bad.is_err_and(|e| e.to_string().contains("radius2")));
    let bad = toml::from_str::<Stroke>("samples = [[0.0, 0.0, 0.0]]\nradius = 0.2\n[values]\ntheta = 1\n");
    assert!(bad.is_err());
}

// ---------------------------------------------------------------------------------------------------------
// Textures

/// A 4 × 3 image whose pixel (i, j) (row j from the top) has R = 20 i + 60 j + 5, G = 200 − 15 i, B = 17 j,
/// A = 255 − 30 i.
fn test_pixel(i: u32, j: u32) -> [u8; 4] {
    [(20 * i + 60 * j + 5) as u8, (200 - 15 * i) as u8, (17 * j) as u8, (255 - 30 * i) as u8]
}

#[test]
fn png_texture_projected_on_a_flat_sheet_gives_each_vertex_its_pixel() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("known.png");
    let img = image::RgbaImage::from_fn(4, 3, |i, j| image::Rgba(test_pixel(i, j)));
    img.save(&path)?;
    let tex = Texture::load(&path)?;
    assert_eq!((tex.width(), tex.height()), (4, 3));
    for j in 0..3 {
        for i in 0..4 {
            assert_eq!(tex.pixel(i, j), Some(test_pixel(i, j).map(|c| f64::from(c) / 255.0)));
        }
    }
    // The sheet [0, 4] × [0, 3] with vertices every 0.5: pixel centres (i + ½, 2.5 − j) are vertices.
    let (x, _) = grid(8, 6, 4.0, 3.0, 0.0, 0);
    let proj = Projection::Planar { origin: [0.0; 3], u_axis: [4.0, 0.0, 0.0], v_axis: [0.0, 3.0, 0.0] };
    proj.check()?;
    let maps = [
        ChannelMap { channel: Channel::R, target: Target::D1, min: 1.0, max: 4.0 },
        ChannelMap { channel: Channel::G, target: Target::T0, min: 0.0, max: 10.0 },
        ChannelMap { channel: Channel::B, target: Target::Rigidity, min: 1.0, max: 3.0 },
        ChannelMap { channel: Channel::A, target: Target::Pace, min: 0.5, max: 0.0 },
        ChannelMap { channel: Channel::Luma, target: Target::D2, min: 0.5, max: 2.0 },
    ];
    for m in &maps {
        m.check()?;
    }
    let mut layer = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
    // Leave out vertex (1, 1) (pixel (0, 2)).
    let skip = 9 + 1;
    let mask: Vec<bool> = (0..x.len()).map(|v| v != skip).collect();
    let written = apply_texture(&mut layer, &x, Some(&mask), &tex, &proj, &maps);
    assert_eq!(written, (0..x.len()).filter(|&v| v != skip).collect::<Vec<_>>());
    let mut checked = 0;
    for j in 0..3u32 {
        for i in 0..4u32 {
            // Vertex at (i + ½, 2.5 − j) is grid vertex (2i + 1, 5 − 2j).
            let v = (5 - 2 * j as usize) * 9 + (2 * i as usize + 1);
            assert!((x[v][0] - (i as f64 + 0.5)).abs() < 1e-15 && (x[v][1] - (2.5 - j as f64)).abs() < 1e-15);
            let p = test_pixel(i, j).map(|c| f64::from(c) / 255.0);
            if v == skip {
                assert_eq!((layer.log_d1[v], layer.t0[v], layer.rigidity[v]), (0.0, 0.0, 1.0), "masked out");
                continue;
            }
            checked += 1;
            assert!((layer.log_d1[v] - 4f64.ln() * p[0]).abs() < 1e-12, "R at pixel ({i}, {j})");
            assert!((layer.t0[v] - 10.0 * p[1]).abs() < 1e-12, "G at pixel ({i}, {j})");
            assert!((layer.rigidity[v] - (1.0 + 2.0 * p[2])).abs() < 1e-12, "B at pixel ({i}, {j})");
            assert!((layer.pace[v] - 0.5 * (1.0 - p[3])).abs() < 1e-12, "A at pixel ({i}, {j})");
            let luma = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
            let ln_d2 = 0.5f64.ln() + (2f64.ln() - 0.5f64.ln()) * luma;
            assert!((layer.log_d2[v] - ln_d2).abs() < 1e-12, "luma at pixel ({i}, {j})");
        }
    }
    assert_eq!(checked, 11);
    // Between two pixel centres of the top row the sample is their mean.
    let mid = tex.sample([0.25, 1.0 - 0.5 / 3.0]);
    let (a, b) = (test_pixel(0, 0), test_pixel(1, 0));
    assert!((mid[0] - 0.5 * f64::from(u32::from(a[0]) + u32::from(b[0])) / 255.0).abs() < 1e-14);
    Ok(())
}

#[test]
fn cylindrical_and_spherical_projections_give_each_vertex_its_pixel() -> Result<(), TextureError> {
    // An 8 × 4 image with a distinct red value per pixel: R = 7 i + 60 j + 3 (row j from the top).
    let (w, h) = (8u32, 4u32);
    let red = |i: u32, j: u32| (7 * i + 60 * j + 3) as u8;
    let mut data = Vec::new();
    for j in 0..h {
        for i in 0..w {
            data.extend([red(i, j), 0, 0, 255]);
        }
    }
    let tex = Texture::from_rgba8(w, h, data)?;
    let maps = [ChannelMap { channel: Channel::R, target: Target::T0, min: 0.0, max: 255.0 }];
    // Vertices at the pixel centres: longitude 2π (i + ½)/8 and v = 1 − (j + ½)/4.
    let centres: Vec<(u32, u32, f64, f64)> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j, 2.0 * PI * (i as f64 + 0.5) / 8.0, 1.0 - (j as f64 + 0.5) / 4.0)))
        .collect();
    let height = 3.0;
    let cylinder: Vec<[f64; 3]> =
        centres.iter().map(|&(_, _, lon, v)| [2.0 * lon.cos() + 1.0, 2.0 * lon.sin(), height * v - 0.5]).collect();
    let cyl =
        Projection::Cylindrical { origin: [1.0, 0.0, -0.5], axis: [0.0, 0.0, 1.0], reference: [1.0, 0.0, 0.0], height };
    let sphere: Vec<[f64; 3]> = centres
        .iter()
        .map(|&(_, _, lon, v)| {
            let colat = PI * (1.0 - v);
            [colat.sin() * lon.cos(), colat.sin() * lon.sin(), colat.cos()]
        })
        .collect();
    let sph = Projection::Spherical { origin: [0.0; 3], axis: [0.0, 0.0, 1.0], reference: [1.0, 0.0, 0.0] };
    for (x, proj) in [(cylinder, cyl), (sphere, sph)] {
        assert_eq!(proj.check(), Ok(()));
        let mut layer = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
        assert_eq!(apply_texture(&mut layer, &x, None, &tex, &proj, &maps).len(), x.len());
        for (v, &(i, j, _, _)) in centres.iter().enumerate() {
            let want = f64::from(red(i, j));
            assert!((layer.t0[v] - want).abs() < 1e-9, "{proj:?} pixel ({i}, {j}): {} vs {want}", layer.t0[v]);
        }
    }
    Ok(())
}

#[test]
fn grey_and_sixteen_bit_pngs_load_as_rgba() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let grey = dir.path().join("grey.png");
    image::GrayImage::from_fn(2, 1, |i, _| image::Luma([if i == 0 { 51 } else { 204 }])).save(&grey)?;
    let t = Texture::load(&grey)?;
    assert_eq!(t.pixel(0, 0), Some([0.2, 0.2, 0.2, 1.0]));
    assert_eq!(t.pixel(1, 0), Some([0.8, 0.8, 0.8, 1.0]));
    let deep = dir.path().join("deep.png");
    image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_fn(1, 1, |_, _| image::Rgb([65535, 1, 32768])).save(&deep)?;
    let t = Texture::load(&deep)?;
    assert_eq!(t.pixel(0, 0), Some([1.0, 1.0 / 65535.0, 32768.0 / 65535.0, 1.0]));
    Ok(())
}

#[test]
fn missing_and_non_png_files_give_errors_naming_the_file() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let missing = dir.path().join("nowhere.png");
    let err = Texture::load(&missing).expect_err("missing file");
    assert!(matches!(err, TextureError::Read { .. }));
    let msg = err.to_string();
    assert!(msg.starts_with("cannot read ") && msg.contains("nowhere.png"), "{msg}");
    let fake = dir.path().join("fake.png");
    std::fs::write(&fake, "this is text, not an image")?;
    let err = Texture::load(&fake).expect_err("not a PNG");
    let msg = err.to_string();
    assert!(matches!(err, TextureError::Decode { .. }));
    assert!(msg.contains("fake.png is not a PNG image: "), "{msg}");
    // A JPEG-like header is not accepted either: the format is PNG.
    let jpeg = dir.path().join("photo.png");
    std::fs::write(&jpeg, [0xFF, 0xD8, 0xFF, 0xE0, 0, 0x10])?;
    assert!(Texture::load(&jpeg).is_err_and(|e| e.to_string().contains("photo.png is not a PNG image")));
    Ok(())
}

#[test]
fn cylindrical_and_spherical_uv_at_known_points() {
    let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14;
    let cyl =
        Projection::Cylindrical { origin: [0.0; 3], axis: [0.0, 0.0, 2.0], reference: [3.0, 0.0, 1.0], height: 2.0 };
    assert_eq!(cyl.check(), Ok(()));
    for (p, uv) in [
        ([1.0, 0.0, 1.0], [0.0, 0.5]),
        ([0.0, 1.0, 0.0], [0.25, 0.0]),
        ([-1.0, 0.0, 0.0], [0.5, 0.0]),
        ([0.0, -1.0, 2.0], [0.75, 1.0]),
        ([1.0, -1.0e-300, -1.0], [0.0, -0.5]),
        ([3.0, 3.0, 0.5], [0.125, 0.25]),
    ] {
        assert!(close(cyl.uv(p), uv), "cylindrical {p:?}: {:?} vs {uv:?}", cyl.uv(p));
    }
    // Shifted, tilted axis: v follows the axis, u the angle from the reference.
    let cyl = Projection::Cylindrical {
        origin: [1.0, 2.0, 3.0],
        axis: [1.0, 1.0, 0.0],
        reference: [0.0, 0.0, 1.0],
        height: 4.0,
    };
    let s = 0.5f64.sqrt();
    assert!(close(cyl.uv([1.0 + 2.0 * s, 2.0 + 2.0 * s, 3.5]), [0.0, 0.5]));
    // â × ê1 = (s, s, 0) × (0, 0, 1) = (s, −s, 0): a quarter turn.
    assert!(close(cyl.uv([1.0 + s, 2.0 - s, 3.0]), [0.25, 0.0]));

    let sph = Projection::Spherical { origin: [0.0, 0.0, 1.0], axis: [0.0, 0.0, 1.0], reference: [1.0, 0.0, 0.0] };
    assert_eq!(sph.check(), Ok(()));
    let h = 0.5f64.sqrt();
    for (p, uv) in [
        ([0.0, 0.0, 3.0], [0.0, 1.0]),
        ([0.0, 0.0, -1.0], [0.0, 0.0]),
        ([2.0, 0.0, 1.0], [0.0, 0.5]),
        ([0.0, 1.0, 1.0], [0.25, 0.5]),
        ([-1.0, 0.0, 1.0], [0.5, 0.5]),
        ([0.0, -1.0, 1.0], [0.75, 0.5]),
        ([h, 0.0, 1.0 + h], [0.0, 0.75]),
        ([0.0, -h, 1.0 - h], [0.75, 0.25]),
    ] {
        assert!(close(sph.uv(p), uv), "spherical {p:?}: {:?} vs {uv:?}", sph.uv(p));
    }
    let bad = [
        (Projection::Planar { origin: [0.0; 3], u_axis: [0.0; 3], v_axis: [0.0, 1.0, 0.0] }, "u_axis"),
        (Projection::Planar { origin: [0.0; 3], u_axis: [1.0, 0.0, 0.0], v_axis: [2.0, 0.0, 0.0] }, "parallel"),
        (
            Projection::Planar { origin: [f64::NAN, 0.0, 0.0], u_axis: [1.0, 0.0, 0.0], v_axis: [0.0, 1.0, 0.0] },
            "origin",
        ),
        (Projection::Cylindrical { origin: [0.0; 3], axis: [0.0; 3], reference: [1.0, 0.0, 0.0], height: 1.0 }, "axis"),
        (
            Projection::Cylindrical {
                origin: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
                reference: [0.0, 0.0, -2.0],
                height: 1.0,
            },
            "reference",
        ),
        (
            Projection::Cylindrical {
                origin: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
                reference: [1.0, 0.0, 0.0],
                height: 0.0,
            },
            "height must be > 0",
        ),
        (Projection::Spherical { origin: [0.0; 3], axis: [0.0, 1.0, 0.0], reference: [0.0, 3.0, 0.0] }, "reference"),
    ];
    for (p, want) in bad {
        let err = p.check().expect_err(want);
        assert!(err.contains(want), "{err:?} should mention {want:?}");
    }
    let p: Projection =
        toml::from_str("kind = \"spherical\"\norigin = [0, 0, 0]\naxis = [0, 0, 1]\nreference = [1, 0, 0]\n")
            .expect("valid projection");
    assert!(matches!(p, Projection::Spherical { .. }));
}

// ---------------------------------------------------------------------------------------------------------
// Laplace interpolation and diffusion

fn has_obtuse(x: &[[f64; 3]], faces: &[[u32; 3]]) -> bool {
    faces.iter().any(|t| {
        (0..3).any(|i| {
            let p = t.map(|v| x[v as usize]);
            dot(sub(p[(i + 1) % 3], p[i]), sub(p[(i + 2) % 3], p[i])) < 0.0
        })
    })
}

#[test]
fn cotan_laplacian_is_symmetric_with_zero_row_sums_and_known_weights() -> Result<(), InterpolateError> {
    // Equilateral triangle: every edge has one opposite angle of 60°, weight ½ cot 60°.
    let s3 = 3f64.sqrt();
    let x = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.5 * s3, 0.0]];
    let l = cotan_laplacian(&x, &[[0, 1, 2]])?;
    assert!((l.entry(0, 1) + 0.5 / s3).abs() < 1e-15 && (l.entry(2, 1) + 0.5 / s3).abs() < 1e-15);
    assert!((l.entry(0, 0) - 1.0 / s3).abs() < 1e-15);
    let (x, f) = grid(12, 9, 1.2, 0.9, 0.3, 4);
    let l = cotan_laplacian(&x, &f)?;
    let ones = vec![1.0; x.len()];
    assert!(l.mul(&ones, 1).iter().all(|r| r.abs() < 1e-12));
    // PSD: uᵀ L u ≥ 0 for random u; and uᵀ L u = Σ_t A_t |∇u|² for a linear u = 2x − y (|∇u|² = 5).
    let mut rng = Lcg(1);
    for _ in 0..5 {
        let u: Vec<f64> = (0..x.len()).map(|_| rng.sym()).collect();
        let lu = l.mul(&u, 1);
        assert!(u.iter().zip(&lu).map(|(a, b)| a * b).sum::<f64>() > 0.0);
    }
    let u: Vec<f64> = x.iter().map(|p| 2.0 * p[0] - p[1]).collect();
    let e: f64 = u.iter().zip(l.mul(&u, 1)).map(|(a, b)| a * b).sum();
    assert!((e - 5.0 * 1.2 * 0.9).abs() < 1e-12, "{e}");
    let m = lumped_mass(&x, &f)?;
    assert!((m.iter().sum::<f64>() - 1.2 * 0.9).abs() < 1e-12);
    assert!(cotan_laplacian(&x, &[[0, 1, 400]]).is_err());
    Ok(())
}

#[test]
fn laplace_interpolation_reproduces_linear_fields_on_flat_meshes() -> Result<(), InterpolateError> {
    let (nx, ny) = (24, 18);
    let (flat, f) = grid(nx, ny, 1.5, 1.0, 0.3, 21);
    assert!(has_obtuse(&flat, &f), "the jittered grid should have obtuse triangles");
    // The same mesh flat in XY and rotated into a tilted plane in 3D.
    let (c, s) = (0.8f64, 0.6f64);
    let tilted: Vec<[f64; 3]> = flat.iter().map(|p| [p[0] + 0.3, c * p[1], s * p[1] - 2.0]).collect();
    for x in [&flat, &tilted] {
        let free: Vec<bool> = (0..x.len()).map(|v| !is_boundary(v % (nx + 1), v / (nx + 1), nx, ny)).collect();
        let field = |p: [f64; 3]| [0.7 * p[0] - 1.3 * p[1] + 0.4 * p[2] + 2.0, -3.0 * p[0] + 0.5 * p[2] - 1.0];
        // Free values start as garbage: only the fixed ones may matter.
        let mut u: Vec<f64> =
            x.iter().zip(&free).flat_map(|(p, &fr)| if fr { [9.0, -9.0] } else { field(*p) }).collect();
        laplace_interpolate(x, &f, &free, &mut u, 2)?;
        let mut worst: f64 = 0.0;
        for (v, p) in x.iter().enumerate() {
            let e = field(*p);
            worst = worst.max((u[2 * v] - e[0]).abs()).max((u[2 * v + 1] - e[1]).abs());
        }
        assert!(worst < 1e-10, "linear field error {worst}");
    }
    // Extra fixed spots inside change nothing. (A free boundary vertex would: there `(L u)_v = 0` is a natural
    // Neumann condition that a linear field does not meet.)
    let mut rng = Lcg(8);
    let free: Vec<bool> =
        (0..flat.len()).map(|v| !is_boundary(v % (nx + 1), v / (nx + 1), nx, ny) && rng.next() > 0.1).collect();
    let mut u: Vec<f64> = flat.iter().zip(&free).map(|(p, &fr)| if fr { 0.0 } else { 2.0 * p[0] + p[1] }).collect();
    laplace_interpolate(&flat, &f, &free, &mut u, 1)?;
    assert!(flat.iter().zip(&u).all(|(p, u)| (u - 2.0 * p[0] - p[1]).abs() < 1e-10));
    Ok(())
}

#[test]
fn a_free_component_without_fixed_vertices_is_an_error() {
    // Two separate sheets; the second has no fixed vertex.
    let (mut x, mut f) = grid(4, 4, 1.0, 1.0, 0.0, 0);
    let (x2, f2) = grid(3, 3, 1.0, 1.0, 0.0, 0);
    let off = x.len() as u32;
    x.extend(x2.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
    f.extend(f2.iter().map(|t| t.map(|v| v + off)));
    let mut free = vec![true; x.len()];
    free[0] = false;
    let mut u = vec![0.0; x.len()];
    let err = laplace_interpolate(&x, &f, &free, &mut u, 1).expect_err("unanchored");
    assert!(matches!(err, InterpolateError::Unanchored { vertex: 25, size: 16 }), "{err:?}");
    assert!(err.to_string().contains("touches no fixed vertex"));
    // Anchoring the second sheet too makes it solvable; an isolated free vertex is unanchored.
    free[30] = false;
    assert!(laplace_interpolate(&x, &f, &free, &mut u, 1).is_ok());
    x.push([9.0, 9.0, 9.0]);
    free.push(true);
    u.push(0.0);
    let err = laplace_interpolate(&x, &f, &free, &mut u, 1).expect_err("isolated vertex");
    assert!(matches!(err, InterpolateError::Unanchored { vertex: 41, size: 1 }), "{err:?}");
    // Size mismatches are input errors.
    assert!(matches!(laplace_interpolate(&x, &f, &free, &mut u, 2), Err(InterpolateError::Input(_))));
}

#[test]
fn diffusion_conserves_the_mass_weighted_total_and_reduces_the_max() -> Result<(), InterpolateError> {
    for (jitter, seed) in [(0.0, 0), (0.3, 6)] {
        let (x, f) = grid(30, 30, 1.0, 1.0, jitter, seed);
        let m = lumped_mass(&x, &f)?;
        // Two painted spots in two channels.
        let mut u: Vec<f64> = x
            .iter()
            .flat_map(|p| {
                let a = if norm(sub(*p, [0.3, 0.3, 0.0])) < 0.1 { 2.0 } else { 0.0 };
                let b = if norm(sub(*p, [0.7, 0.6, 0.0])) < 0.15 { -1.0 } else { 0.5 };
                [a, b]
            })
            .collect();
        let total = |u: &[f64], d: usize| m.iter().enumerate().map(|(v, m)| m * u[2 * v + d]).sum::<f64>();
        let before = [total(&u, 0), total(&u, 1)];
        let max0 = u.iter().step_by(2).fold(f64::MIN, |a, &b| a.max(b));
        let min1 = u.iter().skip(1).step_by(2).fold(f64::MAX, |a, &b| a.min(b));
        diffuse(&x, &f, 0.002, &mut u, 2)?;
        for d in 0..2 {
            let after = total(&u, d);
            assert!(
                (after - before[d]).abs() <= 1e-12 * before[d].abs().max(1.0),
                "channel {d}: {after} vs {}",
                before[d]
            );
        }
        let max0_after = u.iter().step_by(2).fold(f64::MIN, |a, &b| a.max(b));
        let min1_after = u.iter().skip(1).step_by(2).fold(f64::MAX, |a, &b| a.min(b));
        assert!(max0_after < 0.9 * max0, "max {max0} → {max0_after}");
        assert!(min1_after > min1 + 0.05, "min {min1} → {min1_after}");
        if jitter == 0.0 {
            // No obtuse angles: the discrete maximum principle holds.
            assert!(u.iter().step_by(2).all(|&a| a >= -1e-14));
        }
    }
    let (x, f) = grid(3, 3, 1.0, 1.0, 0.0, 0);
    let mut u = vec![1.0; x.len()];
    assert!(matches!(diffuse(&x, &f, -1.0, &mut u, 1), Err(InterpolateError::Input(_))));
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------
// Tensor interpolation

fn axis_angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    (dot(a, b).abs() / (norm(a) * norm(b))).min(1.0).acos()
}

#[test]
fn tensor_interpolation_keeps_eigenvalues_in_range_and_orientation_continuous() -> Result<(), InterpolateError> {
    let (nx, ny) = (60, 30);
    let (x, f) = grid(nx, ny, 2.0, 1.0, 0.0, 0);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let mut layer = PaintLayer::new(x.len(), vec![[0.0, 1.0, 0.0]; x.len()]);
    let right = [(PI / 3.0).cos(), -(PI / 3.0).sin(), 0.0];
    let mut free = vec![false; x.len()];
    for (v, p) in x.iter().enumerate() {
        if p[0] < 0.4 {
            (layer.log_d1[v], layer.log_d2[v], layer.dir[v]) = (2f64.ln(), 1.2f64.ln(), [1.0, 0.0, 0.0]);
        } else if p[0] > 1.6 {
            // Stored with the opposite sign: the same axis.
            (layer.log_d1[v], layer.log_d2[v], layer.dir[v]) = (1.5f64.ln(), 0.8f64.ln(), right.map(|c| -c));
        } else {
            free[v] = true;
            layer.log_d1[v] = 7.0;
        }
    }
    interpolate_tensors(&mut layer, &x, &normals, &f, &free)?;
    let (lo1, hi1) = (1.5f64.ln(), 2f64.ln());
    let (lo2, hi2) = (0.8f64.ln(), 1.2f64.ln());
    for v in (0..x.len()).filter(|&v| free[v]) {
        assert!(layer.log_d1[v] >= lo1 - 1e-12 && layer.log_d1[v] <= hi1 + 1e-12, "ln D1 {} at {v}", layer.log_d1[v]);
        assert!(layer.log_d2[v] >= lo2 - 1e-12 && layer.log_d2[v] <= hi2 + 1e-12, "ln D2 {} at {v}", layer.log_d2[v]);
        let d = layer.dir[v];
        assert!((norm(d) - 1.0).abs() < 1e-12 && d[2].abs() < 1e-12, "dir {d:?} at {v}");
    }
    // Orientation continuous across every mesh edge (free–free and free–fixed).
    let mut worst: f64 = 0.0;
    for t in &f {
        for i in 0..3 {
            let (a, b) = (t[i] as usize, t[(i + 1) % 3] as usize);
            if free[a] || free[b] {
                worst = worst.max(axis_angle(layer.dir[a], layer.dir[b]));
            }
        }
    }
    assert!(worst < 20f64.to_radians(), "largest jump {}°", worst.to_degrees());
    // The frame turns from the left direction to the right one along the sheet's middle row.
    let row = ny / 2;
    let angles: Vec<f64> = (0..=nx).map(|i| axis_angle(layer.dir[row * (nx + 1) + i], [1.0, 0.0, 0.0])).collect();
    assert!(angles[0] < 1e-12 && (angles[nx] - PI / 3.0).abs() < 1e-12);
    assert!(angles.windows(2).all(|w| w[1] >= w[0] - 1e-9), "not monotone: {angles:?}");
    let mid = angles[nx / 2];
    assert!(mid > 0.2 && mid < PI / 3.0 - 0.2, "mid-sheet angle {mid}");
    Ok(())
}

#[test]
fn equal_input_directions_give_the_same_direction_everywhere() -> Result<(), InterpolateError> {
    // Flat, jittered: every free vertex gets the fixed axis, whatever its sign at the fixed vertices.
    let (nx, ny) = (20, 20);
    let (x, f) = grid(nx, ny, 1.0, 1.0, 0.3, 13);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let d = [0.6, 0.8, 0.0];
    let mut rng = Lcg(4);
    let mut layer = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
    let free: Vec<bool> = (0..x.len()).map(|v| !is_boundary(v % (nx + 1), v / (nx + 1), nx, ny)).collect();
    for v in 0..x.len() {
        if free[v] {
            let a = PI * rng.sym();
            layer.dir[v] = [a.cos(), a.sin(), 0.0];
        } else {
            layer.dir[v] = if v % 2 == 0 { d } else { d.map(|c| -c) };
            layer.log_d1[v] = 0.3;
        }
    }
    interpolate_tensors(&mut layer, &x, &normals, &f, &free)?;
    for v in (0..x.len()).filter(|&v| free[v]) {
        assert!(axis_angle(layer.dir[v], d) < 1e-9, "vertex {v}: {:?}", layer.dir[v]);
        assert!((layer.log_d1[v] - 0.3).abs() < 1e-12 && layer.log_d2[v].abs() < 1e-12);
    }

    // Curved: a cylinder about Y with every fixed (rim) direction along the axis.
    let (around, along, r) = (24usize, 16usize, 0.5);
    let mut x = Vec::new();
    let mut normals = Vec::new();
    for j in 0..=along {
        for i in 0..around {
            let a = 2.0 * PI * i as f64 / around as f64;
            x.push([r * a.cos(), j as f64 / along as f64, r * a.sin()]);
            normals.push([a.cos(), 0.0, a.sin()]);
        }
    }
    let id = |i: usize, j: usize| (j * around + i % around) as u32;
    let mut f = Vec::new();
    for j in 0..along {
        for i in 0..around {
            f.extend([[id(i, j), id(i, j + 1), id(i + 1, j + 1)], [id(i, j), id(i + 1, j + 1), id(i + 1, j)]]);
        }
    }
    let mut layer = PaintLayer::new(x.len(), normals.iter().map(|n| [-n[2], 0.0, n[0]]).collect());
    let free: Vec<bool> = (0..x.len()).map(|v| v >= around && v < along * around).collect();
    for v in (0..x.len()).filter(|&v| !free[v]) {
        layer.dir[v] = [0.0, 1.0, 0.0];
        layer.log_d1[v] = 0.2;
    }
    interpolate_tensors(&mut layer, &x, &normals, &f, &free)?;
    for v in (0..x.len()).filter(|&v| free[v]) {
        assert!(axis_angle(layer.dir[v], [0.0, 1.0, 0.0]) < 1e-9, "cylinder vertex {v}: {:?}", layer.dir[v]);
    }
    Ok(())
}

#[test]
fn region_interpolation_spreads_painted_strokes_between_them() -> Result<(), InterpolateError> {
    // The table cloth in miniature: paint two bands with strokes, interpolate the rest of the sheet.
    let (nx, ny) = (40, 20);
    let (x, f) = grid(nx, ny, 2.0, 1.0, 0.0, 0);
    let normals = vec![[0.0, 0.0, 1.0]; x.len()];
    let mut layer = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
    let band = |x0: f64, d1: f64, t0: f64, k: f64| Stroke {
        samples: vec![[x0, -0.2, 0.0], [x0, 1.2, 0.0]],
        radius: 0.15,
        falloff: Kernel::Constant,
        strength: 1.0,
        erase: false,
        values: PaintValues { d1: Some(d1), d2: Some(1.0 / d1), t0: Some(t0), pace: Some(0.5), rigidity: Some(k) },
        orient: true,
    };
    let left = apply_stroke(&mut layer, &x, &normals, &band(0.2, 2.0, 0.0, 1.0));
    let right = apply_stroke(&mut layer, &x, &normals, &band(1.8, 1.5, 1.0, 4.0));
    // Keep the sheet's top row out of the region: it stays unpainted and acts as boundary data.
    let mask: Vec<bool> = (0..x.len()).map(|v| v / (nx + 1) < ny).collect();
    let free = interpolate_region(&mut layer, &x, &normals, &f, &mask)?;
    let expected: Vec<usize> = (0..x.len())
        .filter(|&v| mask[v] && left.binary_search(&v).is_err() && right.binary_search(&v).is_err())
        .collect();
    assert_eq!(free, expected);
    for &v in &free {
        let (t0, k, p) = (layer.t0[v], layer.rigidity[v], layer.pace[v]);
        assert!((-1e-12..=1.0 + 1e-12).contains(&t0), "t0 {t0} at {v}");
        assert!((1.0 - 1e-12..=4.0 + 1e-12).contains(&k), "rigidity {k} at {v}");
        assert!((-1e-12..=0.5 + 1e-12).contains(&p), "pace {p} at {v}");
        assert!(layer.log_d1[v] <= 2f64.ln() + 1e-12 && layer.log_d1[v] >= -1e-12);
        // Painted bands were oriented along the stroke (y): the interpolated axis is y.
        assert!(axis_angle(layer.dir[v], [0.0, 1.0, 0.0]) < 1e-9);
    }
    // Between the bands, in the middle row, t0 rises from left to right.
    let row = ny / 2;
    let mid: Vec<f64> = (8..=32).map(|i| layer.t0[row * (nx + 1) + i]).collect();
    assert!(mid.windows(2).all(|w| w[1] > w[0]), "{mid:?}");
    let top = ny * (nx + 1) + nx / 2;
    assert_eq!((layer.log_d1[top], layer.t0[top]), (0.0, 0.0), "outside the region nothing changes");
    // A region without any fixed vertex is an error, and the layer is left as it was.
    let mut blank = PaintLayer::new(x.len(), vec![[1.0, 0.0, 0.0]; x.len()]);
    let all = vec![true; x.len()];
    assert!(matches!(
        interpolate_region(&mut blank, &x, &normals, &f, &all),
        Err(InterpolateError::Unanchored { vertex: 0, .. })
    ));
    assert!(blank.log_d1.iter().all(|&l| l == 0.0));
    Ok(())
}
