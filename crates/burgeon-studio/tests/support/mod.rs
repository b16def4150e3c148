//! The headless studio set-up shared by the UI tests (`tests/studio.rs`) and the frame benchmark
//! (`benches/frame.rs`, which includes this file by path).

use std::path::Path;
use std::time::{Duration, Instant};

use burgeon_engine::Scene;
use burgeon_engine::session::Session;
use burgeon_studio::{Options, StudioApp};
use egui::Vec2;
use egui_kittest::Harness;

/// The studio on scene `text` (read as if from `file`), in a `size` window drawn by wgpu, settled.
pub fn harness_on(text: &str, file: &Path, size: Vec2, options: Options) -> Harness<'static, StudioApp> {
    let scene = Scene::parse(text, file).expect("parse");
    scene.check(text, file).expect("check");
    let session = Session::new(scene, file, Default::default()).expect("session");
    let mut h = Harness::builder().with_size(size).wgpu().build_eframe(|cc| StudioApp::create(cc, session, options));
    settle(&mut h);
    h
}

/// Runs frames until the simulation thread has handled every request and the UI shows its view.
pub fn settle(h: &mut Harness<'static, StudioApp>) {
    let end = Instant::now() + Duration::from_secs(120);
    loop {
        h.step();
        if h.state_mut().wait_idle(Duration::from_millis(20)) {
            h.step();
            h.step();
            return;
        }
        assert!(Instant::now() < end, "the simulation thread did not answer");
    }
}
