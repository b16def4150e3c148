//! Modelling sessions (the studio's command layer): edits at the start and while growing, undo/redo exactness,
//! the timeline, and saved sessions that `run::run` reproduces bit for bit.

use std::path::Path;

use burgeon_engine::Scene;
use burgeon_engine::kernel::Kernel;
use burgeon_engine::paint::{PaintValues, Stroke};
use burgeon_engine::run;
use burgeon_engine::session::{Command, Outcome, Session, SessionError, SessionOptions};
use burgeon_engine::tools::{CurveSpec, PointValues, SpotSpec};

/// A small, fast scene: a 162-vertex icosphere, remeshing on, the default solver (`plbfgs`, whose kept
/// factorization a clone must copy), steps of 0.1 with frames every 0.2.
const SCENE: &str = r#"
[shape]
kind = "icosphere"
radius = 1.0
subdivisions = 2

[material]
thickness = 0.05

[remesh]
enabled = true

[time]
end = 1.0
dt = 0.1
frame_interval = 0.2
max_growth_per_substep = 0.05
"#;

fn session() -> Session {
    let file = Path::new("inline.toml");
    let scene = Scene::parse(SCENE, file).expect("parse");
    scene.check(SCENE, file).expect("check");
    Session::new(scene, file, SessionOptions::default()).expect("session")
}

fn bits(s: &Session) -> Vec<u64> {
    s.sim().pose().iter().map(|v| v.to_bits()).collect()
}

fn spot(p: [f64; 3]) -> SpotSpec {
    SpotSpec::isotropic(p, 0.6, 1.6)
}

fn stroke(samples: Vec<[f64; 3]>) -> Stroke {
    Stroke {
        samples,
        radius: 0.45,
        falloff: Kernel::Smoothstep,
        strength: 1.0,
        erase: false,
        values: PaintValues { d1: Some(1.5), d2: Some(1.1), ..PaintValues::default() },
        orient: true,
    }
}

fn steps(s: &mut Session, n: usize) {
    for _ in 0..n {
        s.apply(Command::Step).expect("step");
    }
}

/// Saves the session, runs the file as `burgeon run` does, and returns the final pose bits.
fn replay(s: &Session) -> (Vec<u64>, Scene) {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("saved.toml");
    s.save(&file).expect("save");
    let scene = Scene::load(&file).expect("the saved file loads and checks");
    let mut sim = run::prepare(&scene, &file).expect("prepare");
    run::run(&mut sim, &scene, &file, dir.path(), |_| {}).expect("run");
    (sim.pose().iter().map(|v| v.to_bits()).collect(), scene)
}

#[test]
fn a_clone_of_a_simulation_grows_the_same_bits() {
    let mut s = session();
    s.apply(Command::AddSpot(spot([0.0, 1.0, 0.0]))).expect("spot");
    steps(&mut s, 2);
    let mut a = s.sim().clone();
    let mut b = s.sim().clone();
    let t = s.time();
    a.step_to(t + 0.1).expect("step a");
    s.sim_mut().step_to(t + 0.1).expect("step original");
    b.step_to(t + 0.1).expect("step b");
    let pa: Vec<u64> = a.pose().iter().map(|v| v.to_bits()).collect();
    let pb: Vec<u64> = b.pose().iter().map(|v| v.to_bits()).collect();
    assert_eq!(pa, bits(&s), "a clone continues as the original");
    assert_eq!(pa, pb);
}

#[test]
fn edits_at_the_start_go_into_the_scene_lists() {
    let mut s = session();
    let Outcome::Spot(id) = s.apply(Command::AddSpot(spot([0.0, 1.2, 0.0]))).expect("spot") else {
        panic!("AddSpot returns the handle")
    };
    assert_eq!(s.scene().spot.len(), 1);
    let p = s.sim().spot_position(id).expect("position");
    assert!((p[1] - 1.0).abs() < 0.05, "anchored on the surface near the pole: {p:?}");
    s.apply(Command::MoveSpot { id, position: [1.0, 0.0, 0.0] }).expect("move");
    assert_eq!(s.scene().spot[0].position, [1.0, 0.0, 0.0]);
    let p = s.sim().spot_position(id).expect("position");
    assert!(p[0] > 0.95, "moved: {p:?}");
    let mut spec = spot([9.0, 9.0, 9.0]);
    spec.radius = 0.3;
    s.apply(Command::EditSpot { id, spec }).expect("edit");
    assert_eq!(s.scene().spot[0].radius, 0.3);
    assert_eq!(s.scene().spot[0].position, [1.0, 0.0, 0.0], "editing keeps the place");
    let Outcome::Vertices(v) = s.apply(Command::Stroke(stroke(vec![[0.0, -1.0, 0.0]]))).expect("stroke") else {
        panic!("a stroke returns the vertices it changed")
    };
    assert!(!v.is_empty());
    assert_eq!(s.scene().paint.len(), 1);
    s.apply(Command::DeleteSpot(id)).expect("delete");
    assert!(s.scene().spot.is_empty() && s.sim().spots().next().is_none());
    assert!(s.scene().event.is_empty(), "nothing is an event at the start");
}

#[test]
fn errors_leave_the_session_unchanged() {
    let mut s = session();
    let before = bits(&s);
    let mut bad = spot([0.0, 1.0, 0.0]);
    bad.radius = -1.0;
    assert!(matches!(s.apply(Command::AddSpot(bad)), Err(SessionError::Invalid(_))));
    assert!(matches!(
        s.apply(Command::DeleteSpot(burgeon_engine::tools::SpotId(7))),
        Err(SessionError::UnknownTool("hot spot", 7))
    ));
    assert!(matches!(s.apply(Command::Undo), Err(SessionError::Nothing(_))));
    assert!(s.scene().spot.is_empty() && !s.can_undo());
    steps(&mut s, 1);
    let err = s
        .apply(Command::AddObstacle(burgeon_engine::contact::ObstacleShape::Sphere {
            center: [0.0, -3.0, 0.0],
            radius: 1.0,
        }))
        .expect_err("obstacles only at the start");
    assert!(err.to_string().contains("start"), "{err}");
    assert_eq!(s.scene().obstacle.len(), 0);
    assert_eq!(before.len(), bits(&s).len());
}

#[test]
fn undo_and_redo_restore_states_exactly() {
    let mut s = session();
    s.apply(Command::AddSpot(spot([0.0, 1.0, 0.0]))).expect("spot");
    steps(&mut s, 2);
    let (t1, p1, scene1) = (s.time(), bits(&s), s.scene().clone());
    s.apply(Command::Stroke(stroke(vec![[-0.5, 0.0, 0.8], [0.5, 0.0, 0.8]]))).expect("stroke mid-growth");
    assert_eq!(s.scene().event.len(), 1, "an edit while growing is an event");
    assert_eq!(s.scene().event[0].at, t1);
    steps(&mut s, 2);
    let (t2, p2, scene2) = (s.time(), bits(&s), s.scene().clone());
    s.apply(Command::Undo).expect("undo");
    assert_eq!((s.time(), bits(&s)), (t1, p1.clone()), "undo goes back to just before the edit");
    assert_eq!(s.scene(), &scene1);
    s.apply(Command::Redo).expect("redo");
    assert_eq!((s.time(), bits(&s)), (t2, p2.clone()));
    assert_eq!(s.scene(), &scene2);
    // Undo, then grow again without the stroke: different; undo + redo of nothing else keeps bits.
    s.apply(Command::Undo).expect("undo");
    steps(&mut s, 2);
    assert_eq!(s.time(), t2);
    assert_ne!(bits(&s), p2, "without the stroke the shape differs");
}

#[test]
fn a_saved_session_replays_bit_for_bit() {
    let mut s = session();
    // Paint first …
    s.apply(Command::Stroke(stroke(vec![[-0.6, 0.8, 0.0], [0.6, 0.8, 0.0]]))).expect("stroke");
    let Outcome::Spot(id) = s.apply(Command::AddSpot(spot([0.0, -1.0, 0.0]))).expect("spot") else { panic!() };
    // … grow, then edit while growing: a spot, a move, an edit, a curve, a stroke, a deletion.
    steps(&mut s, 2);
    let Outcome::Spot(id2) = s.apply(Command::AddSpot(spot([1.0, 0.0, 0.0]))).expect("spot") else { panic!() };
    s.apply(Command::MoveSpot { id, position: [0.0, -0.8, 0.6] }).expect("move");
    steps(&mut s, 1);
    let mut spec = spot([0.0; 3]);
    spec.rate = Some(1.3);
    s.apply(Command::EditSpot { id: id2, spec }).expect("edit");
    let curve = CurveSpec {
        points: vec![[-0.7, 0.0, 0.7], [0.0, 0.0, 1.0], [0.7, 0.0, 0.7]],
        closed: false,
        smooth: true,
        radius: 0.3,
        kernel: Kernel::Smoothstep,
        d_t: PointValues::Uniform(1.0),
        d_n: PointValues::Uniform(1.4),
        intensity_along: None,
        activation: Default::default(),
        time_offset: PointValues::Uniform(0.0),
        pace: None,
        normalize: None,
    };
    s.apply(Command::AddCurve(curve)).expect("curve");
    steps(&mut s, 2);
    s.apply(Command::Stroke(stroke(vec![[0.0, 0.0, -1.0]]))).expect("stroke");
    s.apply(Command::DeleteSpot(id)).expect("delete");
    steps(&mut s, 1);
    assert!(s.scene().event.len() >= 6);
    let (replayed, saved) = replay(&s);
    assert_eq!(saved.time.end, s.time(), "the saved file stops where the session is");
    assert_eq!(replayed, bits(&s), "burgeon run on the saved session gives the session's mesh");
}

#[test]
fn restoring_a_checkpoint_and_growing_again_replays() {
    let mut s = session();
    s.apply(Command::AddSpot(spot([0.0, 1.0, 0.0]))).expect("spot");
    steps(&mut s, 4);
    let times: Vec<f64> = s.checkpoints().iter().map(|c| c.time()).collect();
    assert!(times.len() >= 3, "checkpoints at the start, after the edit and on frames: {times:?}");
    let k = times.iter().position(|&t| (t - 0.2).abs() < 1e-9).expect("a checkpoint at t = 0.2");
    s.apply(Command::Restore(k)).expect("restore");
    assert!((s.time() - 0.2).abs() < 1e-9);
    // Change a tool, and grow again from there.
    s.apply(Command::Stroke(stroke(vec![[0.0, 0.0, 1.0]]))).expect("stroke");
    assert!(s.checkpoints().iter().all(|c| c.time() <= s.time()), "the abandoned future is dropped");
    steps(&mut s, 2);
    let (replayed, _) = replay(&s);
    assert_eq!(replayed, bits(&s));
    // Reset goes back to the start, dropping the edits made while growing.
    s.apply(Command::Reset).expect("reset");
    assert_eq!(s.time(), 0.0);
    assert!(s.scene().event.is_empty());
}

#[test]
fn play_stops_at_the_end_and_exports_write_files() {
    let mut s = session();
    s.apply(Command::SetEnd(0.3)).expect("end");
    s.apply(Command::AddSpot(spot([0.0, 1.0, 0.0]))).expect("spot");
    let mut n = 0;
    while !s.at_end() {
        s.apply(Command::Step).expect("step");
        n += 1;
    }
    assert_eq!(n, 3);
    assert_eq!(s.samples().len(), 3);
    assert!(s.samples().iter().all(|x| x.iterations > 0 && x.energy.is_finite() && x.vertices >= 162));
    assert!(s.samples()[2].energy > 0.0, "growth stores energy");
    let dir = tempfile::tempdir().expect("tempdir");
    for ext in ["obj", "ply", "glb"] {
        let p = dir.path().join(format!("m.{ext}"));
        s.export(&p).expect("export");
        assert!(std::fs::metadata(&p).expect("written").len() > 100);
    }
    assert!(s.export(&dir.path().join("m.xyz")).is_err());
    let (replayed, _) = replay(&s);
    assert_eq!(replayed, bits(&s));
}

#[test]
fn edits_start_only_and_mesh_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let obj = dir.path().join("tri.obj");
    let m = burgeon_mesh::shapes::sheet(1.0, 1.0, 4, 4).expect("sheet");
    let n = m.vertex_count();
    burgeon_mesh::io::write_obj(&obj, &m.positions()[..n], &m.triangles(), None).expect("obj");
    let mut s = Session::open_mesh(&obj).expect("a session on a mesh file");
    assert_eq!(s.sim().mesh().vertex_count(), n);
    s.apply(Command::SetStep { dt: 0.5, frame_interval: None }).expect("dt at the start");
    assert_eq!(s.scene().time.dt, Some(0.5));
    s.apply(Command::Attach(burgeon_engine::attachments::AttachmentSpec {
        select: burgeon_engine::attachments::Selection::Boundary,
        hold: Default::default(),
        stiffness: None,
        motion: None,
    }))
    .expect("attach");
    assert_eq!(s.scene().attach.len(), 1);
    s.apply(Command::Undo).expect("undo");
    assert!(s.scene().attach.is_empty());
    let other = tempfile::tempdir().expect("tempdir");
    let saved = s.scene_to_save(&other.path().join("x.toml"));
    assert!(saved.shape.path.as_ref().is_some_and(|p| p.is_absolute()), "paths rewritten for another folder");
    let here = s.scene_to_save(&dir.path().join("x.toml"));
    assert_eq!(here.shape.path.as_deref(), Some(Path::new("tri.obj")), "kept relative in the same folder");
}

#[test]
fn event_tables_are_checked() {
    let file = Path::new("events.toml");
    let check = |events: &str| {
        let text = format!("{SCENE}\n{events}");
        Scene::parse(&text, file).and_then(|s| s.check(&text, file))
    };
    let ev = |at: f64, action: &str| format!("[[event]]\nat = {at}\naction = {action}\n\n");
    let remove = "{ kind = \"remove_spot\", id = 0 }";
    assert!(check(&(ev(0.3, remove) + &ev(0.5, remove))).is_ok());
    let e = check(&(ev(0.5, remove) + &ev(0.3, remove))).expect_err("out of order");
    assert_eq!(e.key, "event[1].at");
    let e = check(&ev(0.0, remove)).expect_err("at the start");
    assert_eq!(e.key, "event[0].at");
    let e = check(&ev(1.5, remove)).expect_err("after the end");
    assert_eq!(e.key, "event[0].at");
    let e =
        check(&ev(0.5, "{ kind = \"add_spot\", spot = { position = [0.0, 1.0, 0.0], radius = -1.0, rate = 1.1 } }"))
            .expect_err("bad spot");
    assert!(e.key.starts_with("event[0].action.spot."), "{}", e.key);
    assert!(check(&ev(0.5, "{ kind = \"explode\" }")).is_err(), "unknown kinds are rejected");
    // A batch run applies an event whose tool does not exist as an error naming it.
    let text = format!("{SCENE}\n{}", ev(0.2, remove));
    let scene = Scene::parse(&text, file).expect("parse");
    let mut sim = run::prepare(&scene, file).expect("prepare");
    let dir = tempfile::tempdir().expect("tempdir");
    let err = run::run(&mut sim, &scene, file, dir.path(), |_| {}).expect_err("no spot 0");
    assert!(err.to_string().contains("event[0]"), "{err}");
}

#[test]
fn advancing_by_the_schedule_grows_what_run_writes_events_included() {
    // Steps of 0.15 with frames every 0.2: the schedule cuts them (0.15, 0.2, 0.35, 0.4, 0.55, 0.6), and the
    // event at 0.3 is applied after the step that reaches 0.35.
    let text = SCENE.replace("end = 1.0\ndt = 0.1", "end = 0.6\ndt = 0.15")
        + "\n[[event]]\nat = 0.3\naction = { kind = \"add_spot\", spot = { position = [0.0, 1.0, 0.0], radius = 0.6, \
           rate = 1.6 } }\n";
    let file = Path::new("inline.toml");
    let scene = Scene::parse(&text, file).expect("parse");
    scene.check(&text, file).expect("check");
    assert_eq!(scene.event.len(), 1);

    let dir = tempfile::tempdir().expect("tempdir");
    let mut by_run = run::prepare(&scene, file).expect("prepare");
    let summary = run::run(&mut by_run, &scene, file, dir.path(), |_| {}).expect("run");

    let mut sim = run::prepare(&scene, file).expect("prepare");
    let mut schedule = run::Schedule::new(&scene);
    let (mut times, mut frames) = (Vec::new(), 1);
    while !schedule.finished(sim.time()) {
        frames += usize::from(run::advance(&mut sim, &scene, &mut schedule).expect("advance"));
        times.push(sim.time());
        let spots = sim.spots().count();
        assert_eq!(spots, usize::from(sim.time() > 0.3), "the event's spot at t = {}", sim.time());
    }
    let expected = [0.15, 0.2, 0.35, 0.4, 0.55, 0.6];
    assert_eq!(times.len(), expected.len(), "steps at {times:?}");
    for (t, e) in times.iter().zip(expected) {
        assert!((t - e).abs() < 1e-12, "steps at {times:?}");
    }
    assert_eq!(frames, summary.frames, "frames due");
    let pose = |s: &burgeon_engine::Simulation| s.pose().iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
    assert_eq!(pose(&sim), pose(&by_run), "advance grows the states run writes");

    // Plain steps of Δt apply no event and take another path.
    let mut plain = run::prepare(&scene, file).expect("prepare");
    while plain.time() < 0.6 - 1e-9 {
        let t = (plain.time() + 0.15).min(0.6);
        plain.step_to(t).expect("step");
    }
    assert_eq!(plain.spots().count(), 0);
    assert_ne!(pose(&plain), pose(&by_run));
}
