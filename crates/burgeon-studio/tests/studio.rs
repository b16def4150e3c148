//! The studio headless (egui_kittest, wgpu on llvmpipe, no display): clicks and drags on the viewport, play,
//! undo/redo, saving, and snapshots of the main views.

mod support;

use std::path::Path;
use std::time::{Duration, Instant};

use burgeon_engine::Scene;
use burgeon_engine::session::Command;
use burgeon_engine::tools::SpotSpec;
use burgeon_mesh::raycast;
use burgeon_studio::{Options, StudioApp, Tool, View};
use egui::{Event, PointerButton, Pos2, Vec2};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::DVec3;
use support::settle;

/// A 642-vertex icosphere (fast on two cores), steps of 0.1.
const SCENE: &str = r#"
[shape]
kind = "icosphere"
radius = 1.0
subdivisions = 3

[material]
thickness = 0.05

[remesh]
enabled = true

[time]
end = 2.0
dt = 0.1
frame_interval = 0.2
max_growth_per_substep = 0.05
"#;

fn harness() -> Harness<'static, StudioApp> {
    harness_with(Options::default())
}

fn harness_with(options: Options) -> Harness<'static, StudioApp> {
    support::harness_on(SCENE, Path::new("studio-test.toml"), Vec2::new(960.0, 640.0), options)
}

fn view(h: &Harness<'static, StudioApp>) -> std::sync::Arc<View> {
    h.state().view.clone().expect("a view")
}

/// The ray cast, computed here from the camera and the view's mesh, at a window position.
fn cast_at(h: &Harness<'static, StudioApp>, p: Pos2) -> raycast::Hit {
    let app = h.state();
    let r = app.viewport_rect();
    let (o, d) =
        app.camera.ray(f64::from(p.x - r.min.x), f64::from(p.y - r.min.y), f64::from(r.width()), f64::from(r.height()));
    let v = view(h);
    raycast::cast(o.to_array(), d.to_array(), &v.positions, &v.triangles).expect("the point is on the surface")
}

fn press(h: &Harness<'static, StudioApp>, pos: Pos2, pressed: bool) {
    h.event(Event::PointerButton { pos, button: PointerButton::Primary, pressed, modifiers: Default::default() });
}

fn click_viewport(h: &mut Harness<'static, StudioApp>, pos: Pos2) {
    h.hover_at(pos);
    h.step();
    press(h, pos, true);
    press(h, pos, false);
    h.step();
    settle(h);
}

fn drag_viewport(h: &mut Harness<'static, StudioApp>, from: Pos2, to: Pos2, steps: usize) {
    h.hover_at(from);
    h.step();
    press(h, from, true);
    h.step();
    for k in 1..=steps {
        h.hover_at(from + (to - from) * (k as f32 / steps as f32));
        h.step();
    }
    press(h, to, false);
    h.step();
    settle(h);
}

fn bits(v: &View) -> Vec<u64> {
    v.positions.iter().flatten().map(|x| x.to_bits()).collect()
}

#[test]
fn a_click_on_the_viewport_places_a_spot_at_the_ray_cast_hit() {
    let mut h = harness();
    assert_eq!(h.state().tool, Tool::Spot);
    let c = h.state().viewport_rect().center() + Vec2::new(25.0, -40.0);
    let hit = cast_at(&h, c);
    click_viewport(&mut h, c);
    let v = view(&h);
    assert_eq!(v.spots.len(), 1, "one spot placed: {}", h.state().status);
    let p = DVec3::from_array(v.spots[0].position);
    assert!(p.distance(DVec3::from_array(hit.point)) < 1e-9, "spot at {p} but the ray hit {:?}", hit.point);
    // The scene records it (at the start: a [[spot]] table).
    assert!(!v.can_redo && v.can_undo);
    // A click that misses the surface places nothing.
    let corner = h.state().viewport_rect().min + Vec2::new(5.0, 5.0);
    click_viewport(&mut h, corner);
    assert_eq!(view(&h).spots.len(), 1);
}

fn drag_paints_along(dir: Vec2) {
    let mut h = harness();
    h.get_by_label("Paint growth").click();
    h.step();
    assert_eq!(h.state().tool, Tool::Paint);
    h.state_mut().brush.radius = 0.2;
    let c = h.state().viewport_rect().center();
    let (a, b) = (c - dir * 80.0, c + dir * 80.0);
    let (ha, hb) = (cast_at(&h, a), cast_at(&h, b));
    // The surface points under the pointer along the drag.
    let path: Vec<DVec3> =
        (0..=8).map(|k| DVec3::from_array(cast_at(&h, a + (b - a) * (k as f32 / 8.0)).point)).collect();
    drag_viewport(&mut h, a, b, 8);
    let v = view(&h);
    let painted: Vec<usize> = (0..v.positions.len()).filter(|&i| v.paint.is_painted(i)).collect();
    assert!(painted.len() > 5, "the drag painted {} vertices: {}", painted.len(), h.state().status);
    let (pa, pb) = (DVec3::from_array(ha.point), DVec3::from_array(hb.point));
    let seg_dist = |p: DVec3| {
        path.windows(2)
            .map(|w| {
                let t = ((p - w[0]).dot(w[1] - w[0]) / (w[1] - w[0]).length_squared()).clamp(0.0, 1.0);
                p.distance(w[0] + t * (w[1] - w[0]))
            })
            .fold(f64::INFINITY, f64::min)
    };
    let motion = (pb - pa).normalize();
    for i in 0..v.positions.len() {
        let p = DVec3::from_array(v.positions[i]);
        let d = seg_dist(p);
        // Within the brush radius of the drag's path on the surface (the stroke's samples are a subset of it, at
        // least a fifth of the radius apart), and everything near its middle painted.
        if v.paint.is_painted(i) {
            assert!(d < 0.2 + 1e-9, "vertex {i} painted {d} from the drag");
        } else {
            assert!(d > 0.2 * 0.5, "vertex {i} unpainted {d} from the drag");
        }
    }
    // Orientation: d1 along the drag's motion, projected on the tangent plane, where the brush is opaque (within
    // 0.3 radius: opacity ≥ 0.78; further out the old direction is blended in, as it should be).
    let core: Vec<usize> =
        painted.iter().copied().filter(|&i| seg_dist(DVec3::from_array(v.positions[i])) < 0.3 * 0.2).collect();
    assert!(core.len() >= 3, "{} vertices at the core of the stroke", core.len());
    let mut aligned = 0;
    for &i in &core {
        let n = DVec3::from_array(v.positions[i]).normalize();
        let m = (motion - motion.dot(n) * n).normalize();
        let d = DVec3::from_array(v.paint.dir[i]);
        if d.dot(m).abs() > 0.9 {
            aligned += 1;
        }
    }
    assert_eq!(aligned, core.len(), "painted directions along the drag at the core");
    let max = v.paint.log_d1.iter().copied().fold(0.0, f64::max);
    assert!((max - 1.4_f64.ln()).abs() < 0.05, "the brush's D1 at the core: ln D1 = {max}");
}

#[test]
fn a_drag_paints_the_vertices_along_it_with_its_orientation() {
    drag_paints_along(Vec2::new(1.0, 0.0));
    drag_paints_along(Vec2::new(0.0, 1.0));
}

#[test]
fn play_advances_the_clock_and_changes_the_mesh() {
    let mut h = harness();
    h.state_mut().command(Command::AddSpot(SpotSpec::isotropic([0.0, 1.0, 0.0], 0.5, 1.6)));
    settle(&mut h);
    let before = view(&h);
    assert_eq!(before.time, 0.0);
    h.get_by_label("Play").click();
    let end = Instant::now() + Duration::from_secs(120);
    while view(&h).time < 0.25 {
        h.step();
        std::thread::sleep(Duration::from_millis(20));
        assert!(Instant::now() < end, "the clock did not advance: {}", h.state().status);
    }
    assert!(view(&h).playing);
    h.get_by_label("Pause").click();
    settle(&mut h);
    let after = view(&h);
    assert!(!after.playing && after.time >= 0.25);
    assert!(after.samples.len() >= 3 && after.samples.iter().all(|s| s.iterations > 0));
    let moved = before
        .positions
        .iter()
        .zip(&after.positions)
        .map(|(a, b)| DVec3::from_array(*a).distance(DVec3::from_array(*b)))
        .fold(0.0, f64::max);
    assert!(moved > 1e-3 || before.positions.len() != after.positions.len(), "the mesh changed: {moved}");
}

#[test]
fn the_ui_redraws_on_its_own_only_when_asked_to_be_continuous() {
    // Reactive by default: with nothing changing, a frame asks for no next one (the solver keeps the CPU).
    let mut h = harness();
    h.step();
    assert!(!h.ctx.has_requested_repaint(), "an idle default UI keeps redrawing");
    let mut h = harness_with(Options { continuous: true, ..Options::default() });
    h.step();
    assert!(h.ctx.has_requested_repaint(), "--continuous redraws every frame");
}

#[test]
fn undo_and_redo_restore_states_exactly() {
    let mut h = harness();
    let c = h.state().viewport_rect().center();
    click_viewport(&mut h, c);
    h.get_by_label("Step").click();
    settle(&mut h);
    h.get_by_label("Step").click();
    settle(&mut h);
    let before = view(&h);
    assert!(before.time > 0.0 && before.spots.len() == 1);
    // An edit while growing, then one more step.
    h.state_mut().tool = Tool::Paint;
    drag_viewport(&mut h, c - Vec2::new(60.0, 0.0), c + Vec2::new(60.0, 0.0), 6);
    h.get_by_label("Step").click();
    settle(&mut h);
    let after = view(&h);
    assert_ne!(bits(&before), bits(&after));
    h.get_by_label("Undo").click();
    settle(&mut h);
    let undone = view(&h);
    assert_eq!(undone.time, before.time);
    assert_eq!(bits(&undone), bits(&before), "undo restores the positions bit for bit");
    assert_eq!(undone.paint, before.paint);
    assert_eq!(undone.spots, before.spots);
    h.get_by_label("Redo").click();
    settle(&mut h);
    let redone = view(&h);
    assert_eq!((redone.time, bits(&redone)), (after.time, bits(&after)));
    assert_eq!(redone.paint, after.paint);
}

#[test]
fn a_saved_session_run_by_burgeon_run_gives_the_apps_mesh() {
    let mut h = harness();
    let c = h.state().viewport_rect().center();
    click_viewport(&mut h, c + Vec2::new(0.0, -60.0));
    for _ in 0..2 {
        h.get_by_label("Step").click();
        settle(&mut h);
    }
    h.state_mut().tool = Tool::Paint;
    drag_viewport(&mut h, c - Vec2::new(50.0, -30.0), c + Vec2::new(50.0, 30.0), 5);
    h.get_by_label("Step").click();
    settle(&mut h);
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("session.toml");
    h.state_mut().path = file.display().to_string();
    h.get_by_label("Save").click();
    settle(&mut h);
    assert!(file.is_file(), "saved: {}", h.state().status);
    let app = view(&h);
    // What `burgeon run session.toml` does.
    let scene = Scene::load(&file).expect("the saved scene loads");
    assert_eq!(scene.event.len(), 1, "the stroke made while growing is an event");
    let mut sim = burgeon_engine::run::prepare(&scene, &file).expect("prepare");
    burgeon_engine::run::run(&mut sim, &scene, &file, dir.path(), |_| {}).expect("run");
    let replay: Vec<u64> = sim.pose().iter().map(|x| x.to_bits()).collect();
    assert_eq!(sim.time(), app.time);
    assert_eq!(replay, bits(&app), "the batch run gives the app's mesh bit for bit");
}

fn snapshot_viewport(h: &mut Harness<'static, StudioApp>, name: &str) {
    let image = h.render().expect("render");
    let r = h.state().viewport_rect();
    let ppp = h.ctx.pixels_per_point();
    let (x, y) = ((r.min.x * ppp) as u32, (r.min.y * ppp) as u32);
    let (w, hh) = ((r.width() * ppp) as u32, (r.height() * ppp) as u32);
    let crop = image::imageops::crop_imm(&image, x, y, w.min(image.width() - x), hh.min(image.height() - y)).to_image();
    let opts = egui_kittest::SnapshotOptions::new().threshold(2.0).max_failed_pixels(400);
    egui_kittest::try_image_snapshot_options(&crop, name, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
}

#[test]
fn snapshots_of_the_main_views() {
    let mut h = harness();
    h.state_mut().command(Command::AddSpot(SpotSpec::isotropic([0.0, 1.0, 0.0], 0.6, 2.0)));
    settle(&mut h);
    for _ in 0..3 {
        h.state_mut().command(Command::Step);
    }
    settle(&mut h);
    h.state_mut().tool = Tool::Navigate;
    h.hover_at(Pos2::new(1.0, 1.0));
    h.step();
    snapshot_viewport(&mut h, "shaded");
    h.state_mut().display.wireframe = true;
    h.step();
    snapshot_viewport(&mut h, "wireframe");
    h.state_mut().display.wireframe = false;
    h.state_mut().display.property = Some("growth_rate".into());
    h.state_mut().send(burgeon_studio::Request::Property(Some("growth_rate".into())));
    settle(&mut h);
    snapshot_viewport(&mut h, "growth_rate");
}

/// The image 3D view (the glow window's): polls `iv` until nothing is drawn or waiting (30 s at most).
fn wait_for_images(iv: &mut burgeon_studio::image_view::ImageViewport, ctx: &egui::Context) {
    let end = Instant::now() + Duration::from_secs(30);
    iv.poll(ctx);
    while iv.busy() {
        assert!(Instant::now() < end, "the render thread drew nothing for 30 s");
        std::thread::sleep(Duration::from_millis(5));
        iv.poll(ctx);
    }
}

/// An image view on a headless renderer without MSAA, and a unit icosphere with `subdivisions`.
fn image_view_and_sphere(
    subdivisions: u32,
) -> (burgeon_studio::image_view::ImageViewport, std::sync::Arc<burgeon_render::RenderMesh>) {
    let iv =
        burgeon_studio::image_view::ImageViewport::spawn(|| burgeon_render::OffscreenRenderer::with_msaa(false), || {})
            .unwrap_or_else(|e| panic!("the image view needs a graphics adapter (Mesa llvmpipe is enough): {e}"));
    let sphere = burgeon_mesh::shapes::icosphere(1.0, subdivisions).expect("icosphere");
    let positions: Vec<DVec3> = sphere.vertices().map(|v| sphere.position(v)).collect();
    let mesh = burgeon_render::RenderMesh::from_triangles(&positions, &sphere.triangles(), None).expect("render mesh");
    (iv, std::sync::Arc::new(mesh))
}

#[test]
fn image_view_draws_the_newest_request_and_never_a_stale_one() {
    use burgeon_render::RenderOptions;

    let ctx = egui::Context::default();
    let (mut iv, mesh) = image_view_and_sphere(2);
    let bg = [240, 240, 238, 255];
    let opts = |w: u32| RenderOptions { width: w, height: 48, background: bg, ..RenderOptions::default() };

    // The first request is drawn at once; of the two made while it is drawn, only the newer one is.
    iv.request(&ctx, (1, opts(64)), &mesh);
    iv.request(&ctx, (1, opts(80)), &mesh);
    iv.request(&ctx, (1, opts(96)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(iv.error, None);
    assert_eq!(iv.drawn, 2, "the 80-pixel request was superseded before it was drawn");
    assert_eq!(iv.shown().map(|k| k.1.width), Some(96));
    assert_eq!(iv.texture().map(|t| t.size()), Some([96, 48]));

    // The image is the sphere, framed in the middle, on the background.
    let img = iv.image().expect("image").clone();
    let center = img.pixels[24 * 96 + 48];
    let corner = img.pixels[0];
    assert_eq!(corner, egui::Color32::from_rgba_unmultiplied(bg[0], bg[1], bg[2], bg[3]));
    assert_ne!(center, corner, "the sphere covers the middle of the view");

    // The image shown is not drawn again; a new mesh version is.
    iv.request(&ctx, (1, opts(96)), &mesh);
    assert!(!iv.busy());
    iv.request(&ctx, (2, opts(96)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(iv.drawn, 3);
    assert_eq!(iv.shown().map(|k| k.0), Some(2));
}

#[test]
fn image_view_draws_at_half_size_while_the_camera_moves_and_full_size_once_still() {
    use burgeon_render::{Camera, RenderOptions};
    use burgeon_studio::image_view::ImageViewport;

    let ctx = egui::Context::default();
    let (mut iv, mesh) = image_view_and_sphere(1);
    let opts = |z: f64| RenderOptions {
        width: 64,
        height: 48,
        camera: Some(Camera { eye: DVec3::new(0.0, 0.0, z), target: DVec3::ZERO, up: DVec3::Y, fov_y_deg: 40.0 }),
        ..RenderOptions::default()
    };
    let size = |iv: &ImageViewport| iv.texture().map(|t| t.size());
    // The first view, and a new mesh under the same camera, are drawn at full size.
    iv.request(&ctx, (1, opts(4.0)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(size(&iv), Some([64, 48]));
    iv.request(&ctx, (2, opts(4.0)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(size(&iv), Some([64, 48]));
    // The camera moves: half size, until it has been still for SETTLE.
    iv.request(&ctx, (2, opts(5.0)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(size(&iv), Some([32, 24]));
    std::thread::sleep(ImageViewport::SETTLE + Duration::from_millis(20));
    iv.request(&ctx, (2, opts(5.0)), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(size(&iv), Some([64, 48]));
    assert_eq!(iv.drawn, 4);
}

#[test]
fn overlay_is_drawn_with_the_camera_of_the_image_on_screen() {
    use burgeon_render::RenderOptions;
    use burgeon_studio::app::View3d;
    use burgeon_studio::camera::OrbitCamera;

    let ctx = egui::Context::default();
    let (mut iv, mesh) = image_view_and_sphere(1);
    let drawn = OrbitCamera { azimuth: 30.0, elevation: 15.0, ..OrbitCamera::default() };
    let opts = RenderOptions { width: 64, height: 48, camera: Some(drawn.camera()), ..RenderOptions::default() };
    iv.request(&ctx, (1, opts), &mesh);
    wait_for_images(&mut iv, &ctx);
    assert_eq!(iv.error, None);
    // The camera has orbited on since; the image on screen is still the one drawn with `drawn`.
    let current = OrbitCamera { azimuth: 50.0, ..drawn };
    let view = View3d::Image(Box::new(iv));
    let cam = view.overlay_camera(current);
    assert!((cam.azimuth - drawn.azimuth).abs() < 1e-9 && (cam.elevation - drawn.elevation).abs() < 1e-9, "{cam:?}");
    assert!((cam.eye() - drawn.eye()).length() < 1e-12, "{cam:?}");
    // The paint callback draws with the current camera.
    assert_eq!(View3d::Callback("test".into()).overlay_camera(current), current);
}

#[test]
fn a_click_picks_through_the_camera_of_the_image_on_screen() {
    // The glow window's image view: its picture lags a turning camera by the frames the render thread needs. A
    // click aims at the surface under the pointer in that picture, not at what the newer camera would show.
    use burgeon_engine::session::Session;
    use burgeon_studio::{View3d, Worker};

    let file = Path::new("studio-test.toml");
    let session = Session::new(Scene::parse(SCENE, file).expect("parse"), file, Default::default()).expect("session");
    let mut h = Harness::builder().with_size(Vec2::new(960.0, 640.0)).wgpu().build_eframe(|cc| {
        let ctx = cc.egui_ctx.clone();
        let worker = Worker::spawn(session, move || ctx.request_repaint());
        let iv = burgeon_studio::image_view::ImageViewport::spawn(
            || burgeon_render::OffscreenRenderer::with_msaa(false),
            || {},
        )
        .unwrap_or_else(|e| panic!("the image view needs a graphics adapter (Mesa llvmpipe is enough): {e}"));
        StudioApp::new(worker, View3d::Image(Box::new(iv)), Options::default())
    });
    settle(&mut h);
    assert!(matches!(h.state().view3d(), View3d::Image(_)));
    // Until an image of the current camera is on screen (before the first one, the overlay camera is the current
    // one too).
    let shows_current = |h: &Harness<'static, StudioApp>| match h.state().view3d() {
        View3d::Image(iv) => iv.shown().and_then(|(_, o)| o.camera).is_some_and(|c| {
            (burgeon_studio::OrbitCamera::from_camera(&c).eye() - h.state().camera.eye()).length() < 1e-9
        }),
        _ => false,
    };
    let end = Instant::now() + Duration::from_secs(60);
    while !shows_current(&h) {
        assert!(Instant::now() < end, "the image of the current camera was never shown");
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    let shown = h.state().camera;
    // The camera turns on; no frame has run since, so the picture on screen is still the one drawn with `shown`.
    h.state_mut().camera.azimuth += 25.0;
    let app = h.state();
    assert!((app.shown_camera().eye() - shown.eye()).length() < 1e-9);
    let r = app.viewport_rect();
    let c = r.center() + Vec2::new(25.0, -40.0);
    let cast = |cam: &burgeon_studio::OrbitCamera| {
        let (o, d) =
            cam.ray(f64::from(c.x - r.min.x), f64::from(c.y - r.min.y), f64::from(r.width()), f64::from(r.height()));
        let v = view(&h);
        DVec3::from_array(
            raycast::cast(o.to_array(), d.to_array(), &v.positions, &v.triangles).expect("on the surface").point,
        )
    };
    let picked = DVec3::from_array(app.pick(c).expect("the click is on the surface").point);
    assert!(picked.distance(cast(&shown)) < 1e-9, "picked {picked}, under the pointer on screen {}", cast(&shown));
    assert!(cast(&app.camera).distance(cast(&shown)) > 0.05, "the two cameras must aim at different points");
}
