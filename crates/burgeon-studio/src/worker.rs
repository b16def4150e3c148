//! The simulation thread: it owns the [`Session`], applies the UI's requests in order, grows while playing,
//! and sends back a [`View`] — a plain snapshot of the newest converged state — after every request batch and
//! every step. The UI never waits on the solver: it draws the newest view it has.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use burgeon_engine::paint::PaintLayer;
use burgeon_engine::session::{Command, Outcome, Sample, Session};
use burgeon_engine::tools::{CurveId, CurveSpec, HotCurve, HotSpot, SpotId, SpotSpec};

/// What the UI asks of the simulation thread.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant, reason = "a handful of requests per frame at most: boxing would buy nothing")]
pub enum Request {
    /// A session command (edit, step, undo…).
    Command(Command),
    /// Grow continuously until the scene's end (true) or stop (false).
    Play(bool),
    /// The per-vertex property the view colours by (`None`: no colour map).
    Property(Option<String>),
    /// Save the session as a scene file.
    Save(PathBuf),
    /// Export the current mesh (`.obj`, `.ply`, `.glb`).
    Export(PathBuf),
    /// Replace the session by one on a scene file (`.toml`) or a mesh file (`.obj`, `.ply`).
    Open(PathBuf),
    /// Write the session to this file after every edit and step, at most every `interval` (crash recovery);
    /// `None` stops.
    Autosave(Option<(PathBuf, Duration)>),
}

/// A hot spot as the UI sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct SpotView {
    /// Handle.
    pub id: SpotId,
    /// Where the anchor is now.
    pub position: [f64; 3],
    /// Surface normal at the anchor.
    pub normal: [f64; 3],
    /// Its parameters (what the side panel edits).
    pub spec: SpotSpec,
}

/// A hot curve as the UI sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveView {
    /// Handle.
    pub id: CurveId,
    /// Control points now.
    pub points: Vec<[f64; 3]>,
    /// Its parameters (control points as now).
    pub spec: CurveSpec,
}

/// A snapshot of the session for the UI.
#[derive(Clone, Debug)]
pub struct View {
    /// Number of requests handled so far (the UI compares it with the number it sent).
    pub handled: u64,
    /// Changes whenever the mesh or its colours change.
    pub version: u64,
    /// Simulation time.
    pub time: f64,
    /// Start and end time of the scene.
    pub span: (f64, f64),
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Material coordinates (start-shape positions) per vertex.
    pub material: Vec<[f64; 3]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// The colour-mapped property and its values, when one was asked for.
    pub property: Option<(String, Vec<f64>)>,
    /// The painted layer.
    pub paint: PaintLayer,
    /// Hot spots.
    pub spots: Vec<SpotView>,
    /// Hot curves.
    pub curves: Vec<CurveView>,
    /// Sphere obstacles `(centre, radius)`, for drawing.
    pub spheres: Vec<([f64; 3], f64)>,
    /// Growing continuously.
    pub playing: bool,
    /// At the start time (attachments and obstacles can be added).
    pub at_start: bool,
    /// The next step passes the end time.
    pub at_end: bool,
    /// Undo and redo available.
    pub can_undo: bool,
    /// Redo available.
    pub can_redo: bool,
    /// Times of the timeline's checkpoints.
    pub checkpoints: Vec<f64>,
    /// Insight samples since the start.
    pub samples: Vec<Sample>,
    /// Step `Δt` of the scene.
    pub dt: f64,
    /// The scene file the session came from.
    pub scene_file: PathBuf,
}

/// What the simulation thread sends back.
#[derive(Clone, Debug)]
pub enum Update {
    /// A new snapshot.
    View(Arc<View>),
    /// Something went wrong (the session is unchanged).
    Error(String),
    /// A message for the status bar.
    Info(String),
    /// The outcome of a command (e.g. the handle of a new spot).
    Outcome(Outcome),
}

/// The UI side of the simulation thread.
pub struct Worker {
    tx: Option<Sender<Request>>,
    rx: Receiver<Update>,
    thread: Option<JoinHandle<()>>,
    sent: u64,
}

/// Spot parameters as a spec (for the side panel), from a placed spot.
pub fn spot_spec(s: &HotSpot, position: [f64; 3]) -> SpotSpec {
    SpotSpec {
        position,
        radius: s.radius,
        kernel: s.kernel,
        rate: None,
        d1: Some(s.tensor.d1),
        d2: Some(s.tensor.d2),
        angle_deg: s.tensor.theta.to_degrees(),
        frame_axis: None,
        twist_deg: s.twist_rate.to_degrees(),
        activation: s.activation.clone(),
        split: s.split.clone(),
        leaf: s.leaf.clone(),
    }
}

/// Curve parameters as a spec, from a placed curve and its control points now.
pub fn curve_spec(c: &HotCurve, points: Vec<[f64; 3]>) -> CurveSpec {
    CurveSpec {
        points,
        closed: c.closed,
        smooth: c.smooth,
        radius: c.radius,
        kernel: c.kernel,
        d_t: c.d_t.clone(),
        d_n: c.d_n.clone(),
        intensity_along: c.intensity_along.clone(),
        activation: c.activation.clone(),
        time_offset: c.time_offset.clone(),
        pace: c.pace.clone(),
        normalize: c.normalize,
    }
}

fn property_values(session: &mut Session, name: &str) -> Option<Vec<f64>> {
    let paint = session.sim().paint_layer();
    match name {
        "paint_d1" => return Some(paint.log_d1.iter().map(|v| v.exp()).collect()),
        "paint_d2" => return Some(paint.log_d2.iter().map(|v| v.exp()).collect()),
        "rigidity" => return Some(paint.rigidity),
        _ => {}
    }
    session.sim_mut().vertex_properties().into_iter().find(|(n, _)| *n == name).map(|(_, v)| v)
}

/// The properties a view can colour by: the batch run's frame properties and the painted channels.
pub const PROPERTIES: &[&str] = &[
    "growth_rate",
    "mean_curvature",
    "membrane_stress",
    "rest_curvature",
    "voronoi_area",
    "paint_d1",
    "paint_d2",
    "rigidity",
];

fn snapshot(session: &mut Session, handled: u64, version: u64, playing: bool, property: &Option<String>) -> View {
    let property = property.as_ref().and_then(|p| property_values(session, p).map(|v| (p.clone(), v)));
    let sim = session.sim();
    let mesh = sim.mesh();
    let n = mesh.vertex_count();
    let positions: Vec<[f64; 3]> = mesh.positions()[..n].iter().map(|p| p.to_array()).collect();
    let material = sim.material_coords().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let faces = &sim.model().topology.faces;
    let flat = sim.pose();
    let spots = sim
        .spots()
        .map(|(id, s)| {
            let position = s.anchor.position(&flat, faces);
            SpotView { id, position, normal: s.anchor.normal(&flat, faces), spec: spot_spec(s, position) }
        })
        .collect();
    let curves = sim
        .curves()
        .map(|(id, c)| {
            let points = c.control_positions(&flat, faces);
            CurveView { id, points: points.clone(), spec: curve_spec(c, points) }
        })
        .collect();
    let spheres = session
        .scene()
        .obstacle
        .iter()
        .filter_map(|o| match o {
            burgeon_engine::contact::ObstacleShape::Sphere { center, radius } => Some((*center, *radius)),
            _ => None,
        })
        .collect();
    View {
        handled,
        version,
        time: session.time(),
        span: (session.scene().time.start, session.scene().time.end),
        positions,
        material,
        triangles: mesh.triangles(),
        property,
        paint: sim.paint_layer(),
        spots,
        curves,
        spheres,
        playing,
        at_start: session.at_start(),
        at_end: session.at_end(),
        can_undo: session.can_undo(),
        can_redo: session.can_redo(),
        checkpoints: session.checkpoints().iter().map(|c| c.time()).collect(),
        samples: session.samples().to_vec(),
        dt: session.scene().dt(),
        scene_file: session.scene_file().to_path_buf(),
    }
}

fn open(path: &std::path::Path) -> Result<Session, String> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    let r = match ext.as_str() {
        "obj" | "ply" => Session::open_mesh(path),
        _ => Session::open(path),
    };
    r.map_err(|e| format!("{}: {}", path.display(), burgeon_engine::error_text(&e)))
}

impl Worker {
    /// Starts the simulation thread on `session`; `wake` is called after every update is sent (the UI's
    /// repaint request).
    pub fn spawn(session: Session, wake: impl Fn() + Send + 'static) -> Self {
        let (tx, requests) = channel::<Request>();
        let (updates, rx) = channel::<Update>();
        let thread = std::thread::Builder::new()
            .name("burgeon-sim".into())
            .spawn(move || {
                // Leave a core to the UI: the solver's pool gets one thread less than the machine has (results do
                // not depend on the thread count, see ARCHITECTURE.md).
                let threads = std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1));
                match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(pool) => pool.install(|| run(session, requests, updates, wake)),
                    Err(_) => run(session, requests, updates, wake),
                }
            })
            .ok();
        Self { tx: Some(tx), rx, thread, sent: 0 }
    }

    /// Sends a request; returns false when the thread is gone.
    pub fn send(&mut self, r: Request) -> bool {
        let ok = self.tx.as_ref().is_some_and(|tx| tx.send(r).is_ok());
        if ok {
            self.sent += 1;
        }
        ok
    }

    /// Requests sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// The updates that arrived since the last call.
    pub fn poll(&self) -> Vec<Update> {
        self.rx.try_iter().collect()
    }

    /// Waits up to `timeout` for the next update.
    pub fn wait(&self, timeout: Duration) -> Option<Update> {
        self.rx.recv_timeout(timeout).ok()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Closing the channel ends the thread after the step it is in.
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(mut session: Session, requests: Receiver<Request>, updates: Sender<Update>, wake: impl Fn()) {
    let mut handled = 0u64;
    let mut version = 0u64;
    let mut playing = false;
    let mut property: Option<String> = None;
    let mut autosave: Option<(PathBuf, Duration)> = None;
    let mut last_save: Option<Instant> = None;
    let mut dirty = false;
    let send = |u: Update| {
        let ok = updates.send(u).is_ok();
        wake();
        ok
    };
    if !send(Update::View(Arc::new(snapshot(&mut session, handled, version, playing, &property)))) {
        return;
    }
    loop {
        let mut changed = false;
        // Block for requests when idle; only peek while growing.
        let first = if playing && !session.at_end() {
            match requests.try_recv() {
                Ok(r) => Some(r),
                Err(std::sync::mpsc::TryRecvError::Empty) => None,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => return,
            }
        } else {
            if playing {
                playing = false;
                changed = true;
                send(Update::Info(format!("reached the end time t = {}", session.scene().time.end)));
            }
            match requests.recv_timeout(Duration::from_millis(500)) {
                Ok(r) => Some(r),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => return,
            }
        };
        let mut batch: Vec<Request> = first.into_iter().collect();
        batch.extend(requests.try_iter());
        for r in batch {
            handled += 1;
            changed = true;
            match r {
                Request::Command(c) => {
                    let edit = c.is_edit();
                    match session.apply(c) {
                        Ok(o) => {
                            dirty |= edit;
                            send(Update::Outcome(o));
                        }
                        Err(e) => {
                            send(Update::Error(burgeon_engine::error_text(&e)));
                        }
                    }
                }
                Request::Play(p) => {
                    playing = p && !session.at_end();
                    if p && session.at_end() {
                        send(Update::Info("at the end time: raise it to grow further".into()));
                    }
                }
                Request::Property(p) => property = p,
                Request::Save(path) => match session.save(&path) {
                    Ok(()) => {
                        send(Update::Info(format!("saved {}", path.display())));
                    }
                    Err(e) => {
                        send(Update::Error(burgeon_engine::error_text(&e)));
                    }
                },
                Request::Export(path) => match session.export(&path) {
                    Ok(()) => {
                        send(Update::Info(format!("exported {}", path.display())));
                    }
                    Err(e) => {
                        send(Update::Error(burgeon_engine::error_text(&e)));
                    }
                },
                Request::Open(path) => match open(&path) {
                    Ok(s) => {
                        session = s;
                        playing = false;
                        send(Update::Info(format!("opened {}", path.display())));
                    }
                    Err(e) => {
                        send(Update::Error(e));
                    }
                },
                Request::Autosave(a) => autosave = a,
            }
        }
        if playing && !session.at_end() {
            match session.apply(Command::Step) {
                Ok(_) => {
                    changed = true;
                    dirty = true;
                }
                Err(e) => {
                    playing = false;
                    send(Update::Error(format!("growth stopped: {}", burgeon_engine::error_text(&e))));
                }
            }
        }
        if let Some((path, every)) = &autosave
            && dirty
            && last_save.is_none_or(|t| t.elapsed() >= *every)
        {
            if let Err(e) = session.save(path) {
                send(Update::Error(format!("autosave: {}", burgeon_engine::error_text(&e))));
            }
            last_save = Some(Instant::now());
            dirty = false;
        }
        if changed {
            version += 1;
            if !send(Update::View(Arc::new(snapshot(&mut session, handled, version, playing, &property)))) {
                return;
            }
        }
    }
}
