//! UI frame time of the studio on the 10k-vertex benchmark scene (`examples/bench/hotspot-10k.toml`), headless
//! through egui_kittest on wgpu (llvmpipe where there is no GPU): one frame is the UI pass (`step`) plus rendering
//! it, the 3D view's paint callback included, and reading the image back (which a window does not do, so this is
//! an upper bound of a window's frame). `idle`: the grown surface, nothing changing; `growing`: while the
//! simulation thread grows the scene and sends a new state after every step (a fresh session is opened, untimed,
//! when the growth has ended).
//!
//! `cargo bench -p burgeon-studio --bench frame`. The window's own figure comes from
//! `burgeon-studio --scene examples/bench/hotspot-10k.toml --play --continuous --quit-after 45`.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

criterion_group!(benches, studio_frame);
criterion_main!(benches);
