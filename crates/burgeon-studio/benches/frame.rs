//! UI frame time of the studio on the 10k-vertex benchmark scene (`examples/bench/hotspot-10k.toml`), headless
//! through egui_kittest on wgpu (llvmpipe where there is no GPU): one frame is the UI pass (`step`) plus rendering
//! it, the 3D view's paint callback included, and reading the image back (which a window does not do, so this is
//! an upper bound of a window's frame). `idle`: the grown surface, nothing changing; `growing`: while the
//! simulation thread grows the scene and sends a new state after every step (a fresh session is opened, untimed,
//! when the growth has ended).
//!
//! `studio_view_image_10k`: the glow window's 3D view ([`ImageViewport`]): one image of a 10,242-vertex sphere
//! at the viewport's size in a 1280 × 800 window (990 × 636 pixels), from the request to the texture, drawn by the
//! render thread on its own headless device: `new_state` a new mesh version under a still camera (full
//! resolution), `orbiting` a camera that moves every image (half resolution).
//!
//! `cargo bench -p burgeon-studio --bench frame`. The window's own figure comes from
//! `burgeon-studio --scene examples/bench/hotspot-10k.toml --play --continuous --quit-after 45`.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use std::sync::Arc;

use burgeon_render::{Camera, OffscreenRenderer, RenderMesh, RenderOptions};
use burgeon_studio::image_view::ImageViewport;
use burgeon_studio::worker::Request;
use burgeon_studio::{Options, StudioApp};
use criterion::{Criterion, criterion_group, criterion_main};
use egui::Vec2;
use egui_kittest::Harness;

#[path = "../tests/support/mod.rs"]
mod support;

fn scene_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/bench/hotspot-10k.toml")
}

fn harness() -> Harness<'static, StudioApp> {
    let file = scene_file();
    let text = std::fs::read_to_string(&file).expect("the benchmark scene");
    support::harness_on(&text, &file, Vec2::new(1280.0, 800.0), Options::default())
}

fn frame(h: &mut Harness<'static, StudioApp>) {
    h.step();
    black_box(h.render().expect("render"));
}

fn playing(h: &Harness<'static, StudioApp>) -> bool {
    h.state().view.as_ref().is_some_and(|v| v.playing)
}

fn studio_frame(c: &mut Criterion) {
    let mut g = c.benchmark_group("studio_frame_10k");
    g.sample_size(20);
    let mut h = harness();
    g.bench_function("idle", |b| b.iter(|| frame(&mut h)));
    g.bench_function("growing", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if !playing(&h) {
                    // Grown to the end (or not started): a fresh session, then play (untimed).
                    h.state_mut().send(Request::Open(scene_file()));
                    support::settle(&mut h);
                    h.state_mut().send(Request::Play(true));
                    let end = Instant::now() + Duration::from_secs(60);
                    while !playing(&h) {
                        h.step();
                        std::thread::sleep(Duration::from_millis(5));
                        assert!(Instant::now() < end, "play did not start");
                    }
                }
                let started = Instant::now();
                frame(&mut h);
                total += started.elapsed();
            }
            total
        })
    });
    g.finish();
}

/// Requests `key` and waits for its image.
fn image(iv: &mut ImageViewport, ctx: &egui::Context, key: (u64, RenderOptions), mesh: &Arc<RenderMesh>) {
    iv.request(ctx, key, mesh);
    while iv.busy() {
        std::thread::sleep(Duration::from_micros(200));
        iv.poll(ctx);
    }
    assert!(iv.error.is_none(), "{:?}", iv.error);
}

fn view_image(c: &mut Criterion) {
    let ctx = egui::Context::default();
    let mut iv = ImageViewport::spawn(|| OffscreenRenderer::with_msaa(false), || {}).expect("a graphics adapter");
    let sphere = burgeon_mesh::shapes::icosphere(1.0, 5).expect("icosphere");
    let positions: Vec<glam::DVec3> = sphere.vertices().map(|v| sphere.position(v)).collect();
    let mesh = Arc::new(RenderMesh::from_triangles(&positions, &sphere.triangles(), None).expect("render mesh"));
    let camera = |az: f64| Camera {
        eye: 4.0 * burgeon_render::view_direction(az, 20.0),
        target: glam::DVec3::ZERO,
        up: glam::DVec3::Y,
        fov_y_deg: 40.0,
    };
    let opts = |az: f64| RenderOptions {
        width: 990,
        height: 636,
        camera: Some(camera(az)),
        background: [240, 240, 238, 255],
        ..RenderOptions::default()
    };
    let mut g = c.benchmark_group("studio_view_image_10k");
    g.sample_size(20);
    let mut version = 0;
    g.bench_function("new_state", |b| {
        b.iter(|| {
            version += 1;
            image(&mut iv, &ctx, (version, opts(30.0)), &mesh);
        })
    });
    let mut az = 0.0;
    g.bench_function("orbiting", |b| {
        b.iter(|| {
            az += 1.0;
            image(&mut iv, &ctx, (version, opts(az)), &mesh);
        })
    });
    g.finish();
}

criterion_group!(benches, studio_frame, view_image);
criterion_main!(benches);
