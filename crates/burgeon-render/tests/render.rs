//! Renderer tests: they need a graphics adapter (Mesa's llvmpipe through GL/EGL is enough) and fail with a
//! clear message when there is none.

use burgeon_mesh::DVec3;
use burgeon_render::legend::{self, format_value};
use burgeon_render::sheet::sheet_layout;
use burgeon_render::{
    Bounds, Camera, ColorMap, OffscreenRenderer, Palette, RenderError, RenderMesh, RenderOptions, contact_sheet,
    write_png,
};
use image::{Rgba, RgbaImage};

fn renderer() -> OffscreenRenderer {
    match OffscreenRenderer::new() {
        Ok(r) => r,
        Err(e) => panic!(
            "the renderer tests need a graphics adapter (Vulkan or GL/EGL, e.g. Mesa llvmpipe) and found none: {e}"
        ),
    }
}

const BG: [u8; 4] = [245, 245, 245, 255];

/// Bounding box `(x0, y0, x1, y1)` (inclusive) of pixels that differ from `bg` by more than 24 in some channel.
fn object_bbox(img: &RgbaImage, bg: [u8; 4]) -> Option<(u32, u32, u32, u32)> {
    let mut b: Option<(u32, u32, u32, u32)> = None;
    for (x, y, p) in img.enumerate_pixels() {
        let differs = (0..3).any(|c| (i32::from(p[c]) - i32::from(bg[c])).abs() > 24);
        if differs {
            b = Some(match b {
                None => (x, y, x, y),
                Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
            });
        }
    }
    b
}

fn icosphere(radius: f64, center: DVec3) -> RenderMesh {
    let mesh = burgeon_mesh::shapes::icosphere(radius, 3).expect("icosphere");
    let positions: Vec<DVec3> = mesh.vertices().map(|v| mesh.position(v) + center).collect();
    RenderMesh::from_triangles(&positions, &mesh.triangles(), None).expect("render mesh")
}

/// A flat sheet `[-1, 1] × [-0.5, 0.5]` in the XY plane facing +Z, `n × n/2` cells, property = x.
fn sheet_x(n: u32) -> RenderMesh {
    let (nx, ny) = (n, n / 2);
    let mut p = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            p.push(DVec3::new(-1.0 + 2.0 * f64::from(i) / f64::from(nx), -0.5 + f64::from(j) / f64::from(ny), 0.0));
        }
    }
    let mut t = Vec::new();
    let at = |i: u32, j: u32| j * (nx + 1) + i;
    for j in 0..ny {
        for i in 0..nx {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let x: Vec<f64> = p.iter().map(|q| q.x).collect();
    RenderMesh::from_triangles(&p, &t, Some(&x)).expect("sheet")
}

fn front_camera(z: f64) -> Camera {
    Camera { eye: DVec3::new(0.0, 0.0, z), target: DVec3::ZERO, up: DVec3::Y, fov_y_deg: 40.0 }
}

#[test]
fn icosphere_at_origin_lands_where_the_projection_predicts() {
    let mut r = renderer();
    let mesh = icosphere(1.0, DVec3::ZERO);
    let camera = front_camera(4.0);
    let opts = RenderOptions { width: 400, height: 300, camera: Some(camera), background: BG, ..Default::default() };
    let img = r.render(&mesh, &opts).expect("render");
    assert_eq!(img.dimensions(), (400, 300));
    let (x0, y0, x1, y1) = object_bbox(&img, BG).expect("the sphere is visible");
    // A sphere of radius r at distance d subtends asin(r/d); its silhouette is a centred circle of radius
    // tan(asin(r/d)) / tan(fov/2) · H/2 pixels.
    let alpha = (1.0f64 / 4.0).asin();
    let radius_px = alpha.tan() / 20f64.to_radians().tan() * 150.0;
    let (cx, cy) = (f64::from(x0 + x1 + 1) / 2.0, f64::from(y0 + y1 + 1) / 2.0);
    let (w, h) = (f64::from(x1 - x0 + 1), f64::from(y1 - y0 + 1));
    assert!((cx - 200.0).abs() <= 2.0 && (cy - 150.0).abs() <= 2.0, "centre ({cx}, {cy}), expected (200, 150)");
    assert!((w - 2.0 * radius_px).abs() <= 4.0, "width {w}, expected {}", 2.0 * radius_px);
    assert!((h - 2.0 * radius_px).abs() <= 4.0, "height {h}, expected {}", 2.0 * radius_px);
    // The middle is shaded, not black and not background.
    let p = img.get_pixel(200, 150);
    assert!(p[1] > 60 && (0..3).any(|c| p[c].abs_diff(BG[c]) > 24), "centre pixel {p:?}");
}

#[test]
fn without_msaa_one_sample_draws_the_same_silhouette() {
    let mut plain = OffscreenRenderer::with_msaa(false).expect("a graphics adapter (e.g. Mesa llvmpipe)");
    assert_eq!(plain.sample_count(), 1);
    let mut msaa = renderer();
    let mesh = icosphere(1.0, DVec3::ZERO);
    let opts = RenderOptions {
        width: 200,
        height: 150,
        camera: Some(front_camera(4.0)),
        background: BG,
        ..Default::default()
    };
    let a = object_bbox(&plain.render(&mesh, &opts).expect("render"), BG).expect("visible");
    let b = object_bbox(&msaa.render(&mesh, &opts).expect("render"), BG).expect("visible");
    let d = [a.0.abs_diff(b.0), a.1.abs_diff(b.1), a.2.abs_diff(b.2), a.3.abs_diff(b.3)];
    assert!(d.iter().all(|&x| x <= 1), "silhouettes {a:?} (1 sample) and {b:?} ({} samples)", msaa.sample_count());
}

#[test]
fn offset_sphere_matches_the_projected_vertices_bounding_box() {
    let mut r = renderer();
    let center = DVec3::new(0.8, 0.4, -0.5);
    let mesh = icosphere(0.4, center);
    let camera = Camera { eye: DVec3::new(0.5, 1.5, 4.0), target: DVec3::ZERO, up: DVec3::Y, fov_y_deg: 35.0 };
    let (w, h) = (320, 240);
    let opts = RenderOptions { width: w, height: h, camera: Some(camera), background: BG, ..Default::default() };
    let img = r.render(&mesh, &opts).expect("render");
    let radius = r.last_draw().map(|_| mesh.bounds.radius() + mesh.bounds.center().length()).unwrap_or(2.0);
    let mut pred = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &mesh.positions {
        let (x, y) = camera.project(p.as_dvec3(), w, h, radius).expect("in front");
        pred = (pred.0.min(x), pred.1.min(y), pred.2.max(x), pred.3.max(y));
    }
    let (x0, y0, x1, y1) = object_bbox(&img, BG).expect("visible");
    let got = (f64::from(x0), f64::from(y0), f64::from(x1 + 1), f64::from(y1 + 1));
    for (g, p) in [got.0, got.1, got.2, got.3].iter().zip([pred.0, pred.1, pred.2, pred.3]) {
        assert!((g - p).abs() <= 2.5, "bbox {got:?}, projected vertices {pred:?}");
    }
    // Right of and above the image centre, as x is right and +Y up.
    assert!(got.0 > f64::from(w) / 2.0 && got.3 < f64::from(h) / 2.0 + 10.0, "bbox {got:?}");
}

#[test]
fn single_triangle_seen_from_behind_is_shaded_with_the_back_tint() {
    let mut r = renderer();
    let p = [DVec3::new(-1.0, -1.0, 0.0), DVec3::new(1.0, -1.0, 0.0), DVec3::new(0.0, 1.0, 0.0)];
    let mesh = RenderMesh::from_triangles(&p, &[[0, 1, 2]], None).expect("mesh");
    assert!((mesh.normals[0].z - 1.0).abs() < 1e-6, "counter-clockwise from +Z: normal +Z");
    let render = |r: &mut OffscreenRenderer, z: f64| {
        let opts = RenderOptions {
            width: 200,
            height: 200,
            camera: Some(front_camera(z)),
            background: BG,
            ..Default::default()
        };
        *r.render(&mesh, &opts).expect("render").get_pixel(100, 110)
    };
    let front = render(&mut r, 4.0);
    let back = render(&mut r, -4.0);
    for (side, px) in [("front", front), ("back", back)] {
        assert!((0..3).any(|c| px[c].abs_diff(BG[c]) > 24), "{side} pixel {px:?} is background");
        let luma = 0.2126 * f64::from(px[0]) + 0.7152 * f64::from(px[1]) + 0.0722 * f64::from(px[2]);
        assert!(luma > 60.0, "{side} pixel {px:?} is too dark");
    }
    // Front is the sage (green above red), back the clay (red above green).
    assert!(front[1] > front[0], "front {front:?}");
    assert!(back[0] > back[1], "back {back:?}");
}

/// The palette parameter whose colour has the direction of `rgb` (shading scales colours uniformly on a flat
/// sheet lit by directional lights).
fn palette_parameter(palette: Palette, rgb: [u8; 3]) -> f64 {
    let v = rgb.map(burgeon_render::pipeline::srgb_to_linear);
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let (mut best, mut best_t) = (f64::MIN, 0.0);
    for k in 0..=2000 {
        let t = f64::from(k) / 2000.0;
        let c = palette.sample_u8(t).map(burgeon_render::pipeline::srgb_to_linear);
        let cos = (v[0] * c[0] + v[1] * c[1] + v[2] * c[2]) / (norm(v) * norm(c)).max(1e-12);
        if cos > best {
            best = cos;
            best_t = t;
        }
    }
    best_t
}

#[test]
fn color_map_is_monotone_in_the_property() {
    let mut r = renderer();
    let mesh = sheet_x(40);
    for palette in [Palette::Viridis, Palette::CoolWarm] {
        let opts = RenderOptions {
            width: 400,
            height: 200,
            camera: Some(front_camera(3.0)),
            background: BG,
            color_map: Some(ColorMap { palette, range: Some((-1.0, 1.0)), legend: false, label: None }),
            ..Default::default()
        };
        let img = r.render(&mesh, &opts).expect("render");
        let (x0, _, x1, _) = object_bbox(&img, BG).expect("sheet visible");
        let y = 100;
        let (a, b) = (x0 + 3, x1 - 3);
        let samples = 24;
        let mut last = -1.0;
        for k in 0..=samples {
            let x = a + (b - a) * k / samples;
            let p = img.get_pixel(x, y);
            let t = palette_parameter(palette, [p[0], p[1], p[2]]);
            // The sheet is parallel to the image plane, so x on screen is affine in x on the sheet.
            let expected = (f64::from(x) + 0.5 - f64::from(x0)) / f64::from(x1 + 1 - x0);
            assert!(t > last, "{palette:?}: t = {t} at x = {x} is not above {last} (pixel {p:?})");
            assert!((t - expected).abs() < 0.05, "{palette:?}: t = {t} at x = {x}, expected {expected}");
            last = t;
        }
    }
}

#[test]
fn viridis_luminance_increases_strictly() {
    let luma = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let mut last = -1.0;
    for k in 0..=255 {
        let l = luma(Palette::Viridis.sample(f64::from(k) / 255.0));
        assert!(l > last, "luminance not increasing at {k}: {l} after {last}");
        last = l;
    }
}

#[test]
fn color_map_range_defaults_to_the_data_and_is_symmetric_when_diverging() {
    let mesh = sheet_x(8);
    let map = ColorMap::default();
    assert_eq!(map.resolve_range(mesh.scalar_range()).expect("range"), (-1.0, 1.0));
    let diverging = ColorMap { palette: Palette::CoolWarm, ..Default::default() };
    assert_eq!(diverging.resolve_range(Some((-0.2, 0.5))).expect("range"), (-0.5, 0.5));
    let (lo, hi) = map.resolve_range(Some((3.0, 3.0))).expect("flat data");
    assert!(lo < 3.0 && hi > 3.0);
    let bad = ColorMap { range: Some((1.0, 1.0)), ..Default::default() };
    assert!(matches!(bad.resolve_range(None), Err(RenderError::ColorMap(_))));
}

#[test]
fn legend_is_drawn_when_asked_with_the_palette_from_max_to_min() {
    let mut r = renderer();
    let mesh = sheet_x(20);
    let mut opts = RenderOptions {
        width: 600,
        height: 300,
        camera: Some(front_camera(6.0)),
        background: BG,
        color_map: Some(ColorMap { legend: false, label: Some("growth_rate".into()), ..Default::default() }),
        ..Default::default()
    };
    let plain = r.render(&mesh, &opts).expect("render");
    if let Some(m) = &mut opts.color_map {
        m.legend = true;
    }
    let with = r.render(&mesh, &opts).expect("render");
    let labels = ["1".to_string(), "0".to_string(), "-1".to_string()];
    let l = legend::layout(600, 300, &labels, Some("growth_rate"));
    let (bx, by, bw, bh) = l.bar;
    let top = with.get_pixel(bx + bw / 2, by + 2);
    let bottom = with.get_pixel(bx + bw / 2, by + bh - 3);
    let want_top = Palette::Viridis.sample_u8(1.0);
    let want_bottom = Palette::Viridis.sample_u8(0.0);
    for c in 0..3 {
        assert!(top[c].abs_diff(want_top[c]) <= 12, "bar top {top:?}, want {want_top:?}");
        assert!(bottom[c].abs_diff(want_bottom[c]) <= 12, "bar bottom {bottom:?}, want {want_bottom:?}");
    }
    // Labels: dark text pixels right of the bar, absent without the legend.
    let dark = |img: &RgbaImage| {
        let (px, py, pw, ph) = l.panel;
        img.enumerate_pixels()
            .filter(|(x, y, p)| {
                *x > bx + bw && *x < px + pw && *y >= py && *y < py + ph && p[0] < 80 && p[1] < 80 && p[2] < 80
            })
            .count()
    };
    assert!(dark(&with) > 30, "legend labels missing");
    assert_eq!(dark(&plain), 0, "no legend was asked for");
    assert_eq!(format_value(0.5), "0.5");
    assert_eq!(format_value(-1.0), "-1");
    assert_eq!(format_value(0.000012345), "1.23e-5");
    assert_eq!(format_value(123.456), "123");
}

#[test]
fn automatic_framing_keeps_the_mesh_inside_and_large() {
    let mut r = renderer();
    let mesh = icosphere(2.5, DVec3::new(10.0, -3.0, 4.0));
    let opts = RenderOptions { width: 320, height: 240, background: BG, ..Default::default() };
    let img = r.render(&mesh, &opts).expect("render");
    let (x0, y0, x1, y1) = object_bbox(&img, BG).expect("visible");
    assert!(x0 > 0 && y0 > 0 && x1 < 319 && y1 < 239, "touches the border: {:?}", (x0, y0, x1, y1));
    assert!(y1 - y0 > 120, "too small: {:?}", (x0, y0, x1, y1));
    let cam = r.last_draw().expect("drawn").camera;
    assert!((cam.target - DVec3::new(10.0, -3.0, 4.0)).length() < 1e-9);
    assert!(cam.eye.y > cam.target.y, "framed from above");
    // Portrait images frame by the horizontal field of view.
    let tall = RenderOptions { width: 150, height: 300, background: BG, ..Default::default() };
    let img = r.render(&mesh, &tall).expect("render");
    let (x0, _, x1, _) = object_bbox(&img, BG).expect("visible");
    assert!(x0 > 0 && x1 < 149, "portrait touches the sides: {x0}..{x1}");
}

#[test]
fn bad_sizes_and_missing_scalars_are_typed_errors() {
    let mut r = renderer();
    let mesh = icosphere(1.0, DVec3::ZERO);
    let zero = RenderOptions { width: 0, ..Default::default() };
    assert!(matches!(r.render(&mesh, &zero), Err(RenderError::Size { .. })));
    let map = RenderOptions { color_map: Some(ColorMap::default()), ..Default::default() };
    assert!(matches!(r.render(&mesh, &map), Err(RenderError::ColorMap(_))));
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y];
    assert!(matches!(RenderMesh::from_triangles(&p, &[[0, 1, 2]], Some(&[1.0])), Err(RenderError::Mesh(_))));
    assert!(matches!(RenderMesh::from_triangles(&p, &[[0, 1, 3]], None), Err(RenderError::Mesh(_))));
    assert!(matches!(RenderMesh::from_triangles(&p, &[], None), Err(RenderError::Mesh(_))));
}

#[test]
fn render_mesh_normals_are_area_weighted() {
    // Two triangles at a vertex: a large one facing +Z and a small one facing −X.
    let p = [
        DVec3::ZERO,
        DVec3::new(2.0, 0.0, 0.0),
        DVec3::new(0.0, 2.0, 0.0),
        DVec3::new(0.0, 0.0, -0.5),
        DVec3::new(0.0, 0.5, 0.0),
    ];
    let m = RenderMesh::from_triangles(&p, &[[0, 1, 2], [0, 4, 3]], None).expect("mesh");
    // Cross products (0, 0, 4) and (−0.25, 0, 0): areas 2 and 0.125, n ∝ (−0.25, 0, 4).
    let n = m.normals[0];
    let want = glam::Vec3::new(-0.25, 0.0, 4.0).normalize();
    assert!((n - want).length() < 1e-5, "{n:?} vs {want:?}");
    let mesh = burgeon_mesh::shapes::icosphere(1.0, 2).expect("ico");
    let rm = RenderMesh::from_mesh(&mesh, None).expect("from mesh");
    assert_eq!(rm.vertex_count(), mesh.vertex_count());
    for (p, n) in rm.positions.iter().zip(&rm.normals) {
        assert!(p.normalize().dot(*n) > 0.98, "outward normal");
    }
    let b = Bounds::from_points([DVec3::ZERO, DVec3::ONE]);
    assert!((b.radius() - 3f64.sqrt() / 2.0).abs() < 1e-12);
}

#[test]
fn contact_sheet_lays_frames_out_in_rows_with_labels() {
    let colors = [[200, 30, 30, 255], [30, 200, 30, 255], [30, 30, 200, 255], [200, 200, 30, 255], [30, 200, 200, 255]];
    let frames: Vec<(RgbaImage, String)> = colors
        .iter()
        .enumerate()
        .map(|(i, c)| (RgbaImage::from_pixel(80, 60, Rgba(*c)), format!("t = {}", i as f64 * 0.5)))
        .collect();
    let sheet = contact_sheet(&frames, 3);
    let layout = sheet_layout(5, 3, 80, 60);
    assert_eq!(sheet.dimensions(), layout.size);
    // Two rows of three columns: widths and heights add up.
    let gap = burgeon_render::sheet::SHEET_GAP;
    assert_eq!(layout.size.0, gap + 3 * (80 + 2 + gap));
    assert_eq!(layout.size.1, gap + 2 * (60 + 2 + layout.label_height));
    assert_eq!(layout.origins[3].1, layout.origins[0].1 + 60 + 2 + layout.label_height);
    assert_eq!(layout.origins[3].0, layout.origins[0].0);
    assert!(layout.origins[1].0 > layout.origins[0].0 + 80);
    for ((x, y), c) in layout.origins.iter().zip(colors) {
        assert_eq!(sheet.get_pixel(x + 40, y + 30).0, c);
        assert_eq!(sheet.get_pixel(x - 1, y + 30).0, burgeon_render::sheet::SHEET_BORDER);
        // A label under the frame: dark pixels in the strip.
        let ink = (0..80)
            .flat_map(|dx| (0..layout.label_height).map(move |dy| (x + dx, y + 61 + dy)))
            .filter(|&(px, py)| sheet.get_pixel(px, py)[0] < 100)
            .count();
        assert!(ink > 20, "label missing under the frame at ({x}, {y})");
    }
    // The unused sixth cell stays white.
    let (x, y) = (layout.origins[2].0, layout.origins[3].1);
    assert_eq!(sheet.get_pixel(x + 40, y + 30).0, burgeon_render::sheet::SHEET_BACKGROUND);
    assert_eq!(contact_sheet(&[], 4).dimensions(), (1, 1));
}

#[test]
fn png_is_written_atomically_and_reads_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("image.png");
    let img = RgbaImage::from_fn(17, 9, |x, y| Rgba([x as u8 * 10, y as u8 * 20, 7, 255]));
    write_png(&path, &img).expect("write");
    let back = image::open(&path).expect("open").to_rgba8();
    assert_eq!(back, img);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").filter_map(Result::ok).collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left behind");
    let missing = dir.path().join("no/such/dir/image.png");
    let err = write_png(&missing, &img).expect_err("missing folder");
    assert!(err.to_string().contains("no/such/dir/image.png"), "{err}");
}
