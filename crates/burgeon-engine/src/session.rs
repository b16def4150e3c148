//! Modelling sessions: the GUI-free command layer of the studio (the paper's "semi-interactive" modelling
//! session, abstract and §4: place hot spots, draw hot curves and paint growth on a surface while it grows).
//!
//! A [`Session`] holds the [`Scene`] being edited — the source of truth for saving — and the live
//! [`Simulation`] grown from it. Every gesture is a [`Command`] applied through [`Session::apply`], which
//! updates both, so a saved session replays exactly (`burgeon run` on the file gives the same mesh bits):
//!
//! * **At the start time** (before any growth, "paint first, grow later") an edit changes the scene's lists
//!   (`[[spot]]`, `[[curve]]`, `[[paint]]`, `[[interpolate]]`, `[[attach]]`, `[[obstacle]]`) and the simulation
//!   is rebuilt from the scene by [`run::prepare`], the function a batch run starts with; the session's state
//!   is then the batch run's by construction (so, as in a batch run, interpolations apply after all strokes).
//! * **While growing** (`t` after the start) an edit is recorded as a scene [`EventSpec`] at the current time
//!   and applied to the live simulation through [`run::apply_event`], the function a batch run applies it with
//!   after the step that reaches that time. Attachments, obstacles and the time step can only change at the
//!   start (the start shape defines them); [`SessionError::StartOnly`] says so otherwise.
//!
//! The clock advances by the batch run's own [`Schedule`] (steps of `time.dt` landing on frame times), so the
//! session passes through the very states of a batch run. Continuous growth belongs to the caller
//! (the studio's worker thread calls [`Command::Step`] until [`Session::at_end`]); a session may grow past the
//! scene's end on request, and [`Session::scene_to_save`] writes `time.end` = the session's clock once it has
//! grown, so the saved file stops where the session is.
//!
//! **Undo and redo** restore whole states (scene, simulation, schedule, insight samples): a [`Simulation`]
//! clone continues bit for bit as the original, so an undone edit leaves no trace. History is bounded
//! ([`SessionOptions::history`]). Undo goes back to the state just before the last edit, clock included: growth
//! after an edit is undone with it (and comes back with redo).
//!
//! **Timeline**: a checkpoint (a whole state) is kept at the start, after every edit, and after every step that
//! completes a frame; [`Command::Restore`] goes back to one, and editing or growing from there drops the
//! checkpoints of the abandoned future. When there are more than [`SessionOptions::checkpoints`], every other
//! one (never the first) is dropped.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burgeon_mesh::io;

use crate::attachments::AttachmentSpec;
use crate::contact::ObstacleShape;
use crate::growth::Region;
use crate::paint::Stroke;
use crate::run::{self, RunError, Schedule};
use crate::scene::{EventAction, EventSpec, InterpolateSpec, Scene, SceneError, ShapeKind};
use crate::sim::{EngineError, Simulation};
use crate::tools::{CurveId, CurveSpec, SpotId, SpotSpec};

/// Errors of a session command; the session is unchanged after any of them.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The scene file could not be read or is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The scene could not be turned into a simulation (mesh file, start-shape strokes, obstacles…).
    #[error(transparent)]
    Run(#[from] RunError),
    /// The simulation refused the edit or the step.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// The edit is only possible before growth starts.
    #[error("{0} can only change at the start time (t = {1}); reset to the start first")]
    StartOnly(&'static str, f64),
    /// No tool has this handle.
    #[error("no {0} with handle {1}")]
    UnknownTool(&'static str, u32),
    /// Nothing to undo or redo, or no such checkpoint.
    #[error("{0}")]
    Nothing(&'static str),
    /// A parameter is out of range.
    #[error("{0}")]
    Invalid(String),
    /// Writing a file failed.
    #[error("{path}: {message}")]
    Write {
        /// Which file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// One edit or clock operation of a modelling session.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Places a hot spot at the surface point closest to `position` (§4.1).
    AddSpot(SpotSpec),
    /// Moves a hot spot to the surface point closest to `position`.
    MoveSpot {
        /// Handle.
        id: SpotId,
        /// Where to.
        position: [f64; 3],
    },
    /// Changes a hot spot's parameters (`D1`, `D2`, `θ`, radius, kernel, activation, twist); its place is kept.
    EditSpot {
        /// Handle.
        id: SpotId,
        /// New parameters (`position` is ignored: use [`Command::MoveSpot`]).
        spec: SpotSpec,
    },
    /// Removes a hot spot.
    DeleteSpot(SpotId),
    /// Places a hot curve through the surface points closest to its control points (§4.2).
    AddCurve(CurveSpec),
    /// Replaces a hot curve (control points moved and parameters changed), keeping its handle.
    EditCurve {
        /// Handle.
        id: CurveId,
        /// The new curve.
        spec: CurveSpec,
    },
    /// Removes a hot curve.
    DeleteCurve(CurveId),
    /// A brush stroke (§4.3): growth paint, rigidity paint, or the eraser.
    Stroke(Stroke),
    /// Holds the vertices an attachment selects (start time only).
    Attach(AttachmentSpec),
    /// Laplace-interpolates the painted values over the unpainted vertices of a region (§4.3).
    Interpolate(Option<Region>),
    /// Adds a static obstacle (start time only).
    AddObstacle(ObstacleShape),
    /// Sets the end time that [`Session::at_end`] stops at (must be after the start).
    SetEnd(f64),
    /// Sets the step `Δt` and the frame interval (start time only; `None` keeps the interval equal to the step).
    SetStep {
        /// Step.
        dt: f64,
        /// Frame (and checkpoint) interval.
        frame_interval: Option<f64>,
    },
    /// Grows one step of the schedule.
    Step,
    /// Back to the start time, keeping the edits made there (the edits made while growing are dropped).
    Reset,
    /// Goes back to a checkpoint of the timeline (index into [`Session::checkpoints`]).
    Restore(usize),
    /// Undoes the last edit.
    Undo,
    /// Redoes the last undone edit.
    Redo,
}

impl Command {
    /// Whether the command is an edit (recorded in the undo history): everything but the clock and the history
    /// operations.
    pub fn is_edit(&self) -> bool {
        !matches!(self, Self::Step | Self::Restore(_) | Self::Undo | Self::Redo)
    }
}

/// What a command did.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Done; nothing to report.
    Done,
    /// The handle of the spot placed.
    Spot(SpotId),
    /// The handle of the curve placed.
    Curve(CurveId),
    /// The vertices a stroke or an interpolation changed.
    Vertices(Vec<usize>),
    /// A step was grown to this time.
    Stepped(f64),
}

/// Limits of a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SessionOptions {
    /// Undo levels kept (each a whole state).
    pub history: usize,
    /// Checkpoints kept on the timeline.
    pub checkpoints: usize,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self { history: 32, checkpoints: 24 }
    }
}

/// One point of the insight plot: the state after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Simulation time.
    pub time: f64,
    /// Total energy.
    pub energy: f64,
    /// Solver iterations of the step (all its sub-steps).
    pub iterations: usize,
    /// Sub-steps (solves) of the step.
    pub substeps: usize,
    /// Vertex count.
    pub vertices: usize,
    /// Wall-clock seconds of the step.
    pub step_s: f64,
}

/// Everything an undo or a checkpoint restores.
#[derive(Clone)]
struct State {
    scene: Scene,
    sim: Simulation,
    schedule: Schedule,
    samples: Vec<Sample>,
}

/// A checkpoint of the timeline.
#[derive(Clone)]
pub struct Checkpoint {
    state: State,
}

impl Checkpoint {
    /// Simulation time of the checkpoint.
    pub fn time(&self) -> f64 {
        self.state.sim.time()
    }
}

/// A modelling session: the scene being edited, the live simulation, undo history and timeline.
pub struct Session {
    state: State,
    scene_file: PathBuf,
    options: SessionOptions,
    undo: Vec<State>,
    redo: Vec<State>,
    checkpoints: Vec<Checkpoint>,
}

/// The session's schedule: the scene's, never finished (a session may grow past the end on request; the frame
/// and step times are those of a batch run ending at any later step).
fn schedule_of(scene: &Scene) -> Schedule {
    let mut s = Schedule::new(scene);
    s.end = f64::INFINITY;
    s
}

impl Session {
    /// Opens a scene file.
    pub fn open(path: &Path) -> Result<Self, SessionError> {
        let scene = Scene::load(path)?;
        Self::new(scene, path, SessionOptions::default())
    }

    /// A session on a mesh file (OBJ/PLY): the scene of [`Session::scene_for_mesh`] written as if it were in
    /// the mesh's folder.
    pub fn open_mesh(path: &Path) -> Result<Self, SessionError> {
        let scene = Self::scene_for_mesh(path)?;
        let file = path.with_extension("toml");
        Self::new(scene, &file, SessionOptions::default())
    }

    /// A default scene growing the mesh at `path`: default material, remeshing on, `time.end = 2`,
    /// `dt = 0.1`; no tools (the user places them).
    pub fn scene_for_mesh(path: &Path) -> Result<Scene, SessionError> {
        let name = path
            .file_name()
            .map(PathBuf::from)
            .ok_or_else(|| SessionError::Invalid(format!("{}: not a file name", path.display())))?;
        let text = format!(
            "[shape]\nkind = \"file\"\npath = {}\n\n[time]\nend = 2.0\ndt = 0.1\n",
            toml::Value::String(name.display().to_string())
        );
        let file = path.with_extension("toml");
        let scene = Scene::parse(&text, &file)?;
        scene.check(&text, &file)?;
        Ok(scene)
    }

    /// A session on a checked scene; `scene_file` is where its relative paths are resolved from.
    pub fn new(scene: Scene, scene_file: &Path, options: SessionOptions) -> Result<Self, SessionError> {
        // A session opens at the start; the events of a saved session replay as it grows (see `step`).
        let sim = run::prepare(&scene, scene_file)?;
        let schedule = schedule_of(&scene);
        let state = State { scene, sim, schedule, samples: Vec::new() };
        let mut s = Self {
            state,
            scene_file: scene_file.to_path_buf(),
            options,
            undo: Vec::new(),
            redo: Vec::new(),
            checkpoints: Vec::new(),
        };
        s.checkpoint();
        Ok(s)
    }

    /// The scene as edited so far (its `[[event]]` list holds the edits made while growing).
    pub fn scene(&self) -> &Scene {
        &self.state.scene
    }

    /// The file the scene's relative paths are resolved from.
    pub fn scene_file(&self) -> &Path {
        &self.scene_file
    }

    /// The live simulation.
    pub fn sim(&self) -> &Simulation {
        &self.state.sim
    }

    /// The live simulation, mutable (for queries that sync caches, such as energies and vertex properties; edits
    /// must go through [`Session::apply`] or they are not saved).
    pub fn sim_mut(&mut self) -> &mut Simulation {
        &mut self.state.sim
    }

    /// The simulation clock.
    pub fn time(&self) -> f64 {
        self.state.sim.time()
    }

    /// Whether the clock is at the start time (edits go into the scene's lists, not its events).
    pub fn at_start(&self) -> bool {
        self.time() <= self.state.scene.time.start
    }

    /// Whether the next step would pass the scene's end time (a play stops here).
    pub fn at_end(&self) -> bool {
        let s = &self.state.schedule;
        s.target_unbounded(self.time()) > self.state.scene.time.end + s.eps
    }

    /// The insight samples (one per step since the start).
    pub fn samples(&self) -> &[Sample] {
        &self.state.samples
    }

    /// The timeline's checkpoints, in time order.
    pub fn checkpoints(&self) -> &[Checkpoint] {
        &self.checkpoints
    }

    /// Whether there is an edit to undo.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    /// Whether there is an undone edit to redo.
    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Applies a command; on error the session is unchanged.
    pub fn apply(&mut self, cmd: Command) -> Result<Outcome, SessionError> {
        match cmd {
            Command::Step => self.step(),
            Command::Undo => {
                let prev = self.undo.pop().ok_or(SessionError::Nothing("nothing to undo"))?;
                self.redo.push(std::mem::replace(&mut self.state, prev));
                Ok(Outcome::Done)
            }
            Command::Redo => {
                let next = self.redo.pop().ok_or(SessionError::Nothing("nothing to redo"))?;
                self.undo.push(std::mem::replace(&mut self.state, next));
                Ok(Outcome::Done)
            }
            Command::Restore(i) => {
                let cp = self.checkpoints.get(i).ok_or(SessionError::Nothing("no such checkpoint"))?;
                let state = cp.state.clone();
                let prev = std::mem::replace(&mut self.state, state);
                self.push_undo(prev);
                Ok(Outcome::Done)
            }
            edit => {
                let mut next = self.state.clone();
                let out = Self::edit(&mut next, &self.scene_file, edit)?;
                let prev = std::mem::replace(&mut self.state, next);
                self.push_undo(prev);
                self.drop_future();
                self.checkpoint();
                Ok(out)
            }
        }
    }

    fn push_undo(&mut self, prev: State) {
        self.undo.push(prev);
        if self.undo.len() > self.options.history {
            self.undo.remove(0);
        }
        self.redo.clear();
    }

    /// Drops the checkpoints at or after the current time (an abandoned future, or a stale copy of now).
    fn drop_future(&mut self) {
        let t = self.time();
        self.checkpoints.retain(|c| c.time() < t);
    }

    fn checkpoint(&mut self) {
        self.checkpoints.push(Checkpoint { state: self.state.clone() });
        if self.checkpoints.len() > self.options.checkpoints.max(2) {
            // Thin out: keep the first, then every other one, and the newest.
            let last = self.checkpoints.len() - 1;
            let mut k = 0;
            self.checkpoints.retain(|_| {
                let keep = k == 0 || k == last || k % 2 == 0;
                k += 1;
                keep
            });
        }
    }

    fn step(&mut self) -> Result<Outcome, SessionError> {
        let started = Instant::now();
        let st = &mut self.state;
        let target = st.schedule.target_unbounded(st.sim.time());
        let before = *st.sim.stats();
        // Step a copy so that a failed solve leaves the session as it was.
        let mut sim = st.sim.clone();
        sim.step_to(target)?;
        let t = sim.time();
        // A loaded session replays its scene's events as it reaches their times (as a batch run does). The clock
        // never goes below the start, so the events at the start, applied by `run::prepare`, are not met again.
        run::apply_events_reached(&mut sim, &st.scene, st.sim.time(), st.schedule.eps).map_err(|e| match e {
            e @ RunError::Input { .. } => SessionError::Invalid(e.to_string()),
            other => SessionError::Run(other),
        })?;
        let frame = st.schedule.frame_due(t);
        let after = *sim.stats();
        let energy = sim.energy().total();
        st.sim = sim;
        st.samples.push(Sample {
            time: t,
            energy,
            iterations: after.iterations_total - before.iterations_total,
            substeps: after.substeps - before.substeps,
            vertices: st.sim.mesh().vertex_count(),
            step_s: started.elapsed().as_secs_f64(),
        });
        // Growing from a restored checkpoint abandons the checkpoints after it.
        self.checkpoints.retain(|c| c.time() < t);
        if frame {
            self.checkpoint();
        }
        Ok(Outcome::Stepped(t))
    }

    /// Applies an edit to `st` (a copy of the state).
    fn edit(st: &mut State, scene_file: &Path, cmd: Command) -> Result<Outcome, SessionError> {
        let start = st.scene.time.start;
        let at_start = st.sim.time() <= start;
        let start_only = |what: &'static str| {
            if at_start { Ok(()) } else { Err(SessionError::StartOnly(what, start)) }
        };
        // While growing: record an event and apply it to the live simulation as a batch run will.
        let event = |st: &mut State, action: EventAction| -> Result<(), SessionError> {
            action.check().map_err(|(k, m)| SessionError::Invalid(format!("{k}: {m}")))?;
            run::apply_event(&mut st.sim, &action)?;
            let at = st.sim.time();
            if at > st.scene.time.end {
                st.scene.time.end = at;
            }
            // After the events already at or before now (a loaded session's later ones stay after it).
            let k = st.scene.event.partition_point(|e| e.at <= at);
            st.scene.event.insert(k, EventSpec { at, action });
            Ok(())
        };
        match cmd {
            Command::AddSpot(spec) => {
                if at_start {
                    spec.check().map_err(|(k, m)| SessionError::Invalid(format!("spot: {k}: {m}")))?;
                    st.scene.spot.push(spec);
                    rebuild(st, scene_file)?;
                    let id = st.sim.spots().nth(st.scene.spot.len() - 1).map(|(id, _)| id);
                    id.map(Outcome::Spot).ok_or(SessionError::Nothing("the spot was not placed"))
                } else {
                    let before: Vec<SpotId> = st.sim.spots().map(|(id, _)| id).collect();
                    event(st, EventAction::AddSpot { spot: spec })?;
                    let id = st.sim.spots().map(|(id, _)| id).find(|id| !before.contains(id));
                    id.map(Outcome::Spot).ok_or(SessionError::Nothing("the spot was not placed"))
                }
            }
            Command::MoveSpot { id, position } => {
                if at_start {
                    let k = start_spot_index(st, id)?;
                    st.scene.spot[k].position = position;
                    rebuild(st, scene_file)?;
                } else {
                    known_spot(st, id)?;
                    event(st, EventAction::MoveSpot { id: id.0, position })?;
                }
                Ok(Outcome::Done)
            }
            Command::EditSpot { id, spec } => {
                if at_start {
                    let k = start_spot_index(st, id)?;
                    let position = st.scene.spot[k].position;
                    spec.check().map_err(|(k, m)| SessionError::Invalid(format!("spot: {k}: {m}")))?;
                    st.scene.spot[k] = SpotSpec { position, ..spec };
                    rebuild(st, scene_file)?;
                } else {
                    known_spot(st, id)?;
                    event(st, EventAction::EditSpot { id: id.0, spot: spec })?;
                }
                Ok(Outcome::Done)
            }
            Command::DeleteSpot(id) => {
                if at_start {
                    let k = start_spot_index(st, id)?;
                    st.scene.spot.remove(k);
                    rebuild(st, scene_file)?;
                } else {
                    known_spot(st, id)?;
                    event(st, EventAction::RemoveSpot { id: id.0 })?;
                }
                Ok(Outcome::Done)
            }
            Command::AddCurve(spec) => {
                if at_start {
                    spec.check().map_err(|(k, m)| SessionError::Invalid(format!("curve: {k}: {m}")))?;
                    st.scene.curve.push(spec);
                    rebuild(st, scene_file)?;
                    let id = st.sim.curves().nth(st.scene.curve.len() - 1).map(|(id, _)| id);
                    id.map(Outcome::Curve).ok_or(SessionError::Nothing("the curve was not placed"))
                } else {
                    let before: Vec<CurveId> = st.sim.curves().map(|(id, _)| id).collect();
                    event(st, EventAction::AddCurve { curve: spec })?;
                    let id = st.sim.curves().map(|(id, _)| id).find(|id| !before.contains(id));
                    id.map(Outcome::Curve).ok_or(SessionError::Nothing("the curve was not placed"))
                }
            }
            Command::EditCurve { id, spec } => {
                if at_start {
                    let k = start_curve_index(st, id)?;
                    spec.check().map_err(|(k, m)| SessionError::Invalid(format!("curve: {k}: {m}")))?;
                    st.scene.curve[k] = spec;
                    rebuild(st, scene_file)?;
                } else {
                    known_curve(st, id)?;
                    event(st, EventAction::EditCurve { id: id.0, curve: spec })?;
                }
                Ok(Outcome::Done)
            }
            Command::DeleteCurve(id) => {
                if at_start {
                    let k = start_curve_index(st, id)?;
                    st.scene.curve.remove(k);
                    rebuild(st, scene_file)?;
                } else {
                    known_curve(st, id)?;
                    event(st, EventAction::RemoveCurve { id: id.0 })?;
                }
                Ok(Outcome::Done)
            }
            Command::Stroke(stroke) => {
                stroke.check().map_err(|m| SessionError::Invalid(format!("stroke: {m}")))?;
                let before = st.sim.paint_layer();
                if at_start {
                    st.scene.paint.push(stroke);
                    rebuild(st, scene_file)?;
                } else {
                    event(st, EventAction::Paint { stroke })?;
                }
                Ok(Outcome::Vertices(changed_vertices(&before, &st.sim.paint_layer())))
            }
            Command::Interpolate(region) => {
                let before = st.sim.paint_layer();
                if at_start {
                    st.scene.interpolate.push(InterpolateSpec { region });
                    rebuild(st, scene_file)?;
                } else {
                    event(st, EventAction::Interpolate { region })?;
                }
                Ok(Outcome::Vertices(changed_vertices(&before, &st.sim.paint_layer())))
            }
            Command::Attach(spec) => {
                start_only("attachments")?;
                spec.check(Some(st.sim.mesh().vertex_count()))
                    .map_err(|(k, m)| SessionError::Invalid(format!("attachment: {k}: {m}")))?;
                st.scene.attach.push(spec);
                rebuild(st, scene_file)?;
                Ok(Outcome::Done)
            }
            Command::AddObstacle(shape) => {
                start_only("obstacles")?;
                st.scene.obstacle.push(shape);
                rebuild(st, scene_file)?;
                Ok(Outcome::Done)
            }
            Command::SetEnd(end) => {
                if !(end.is_finite() && end > start) {
                    return Err(SessionError::Invalid(format!(
                        "end time must be after the start ({start}), got {end}"
                    )));
                }
                if let Some(last) = st.scene.event.last()
                    && end < last.at
                {
                    return Err(SessionError::Invalid(format!(
                        "end time {end} would cut off the edit made at t = {}",
                        last.at
                    )));
                }
                st.scene.time.end = end;
                Ok(Outcome::Done)
            }
            Command::SetStep { dt, frame_interval } => {
                start_only("the time step")?;
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(SessionError::Invalid(format!("time step must be > 0, got {dt}")));
                }
                if let Some(f) = frame_interval
                    && !(f.is_finite() && f > 0.0)
                {
                    return Err(SessionError::Invalid(format!("frame interval must be > 0, got {f}")));
                }
                st.scene.time.dt = Some(dt);
                st.scene.time.frame_interval = frame_interval;
                st.schedule = schedule_of(&st.scene);
                Ok(Outcome::Done)
            }
            Command::Reset => {
                st.scene.event.clear();
                st.samples.clear();
                rebuild(st, scene_file)?;
                Ok(Outcome::Done)
            }
            Command::Step | Command::Restore(_) | Command::Undo | Command::Redo => {
                Err(SessionError::Invalid("not an edit".into()))
            }
        }
    }

    /// The scene to save: the edited scene, with `time.end` set to the clock once the session has grown (so
    /// `burgeon run` on it stops where the session is and writes its mesh), and with relative paths rewritten
    /// for a file at `target` (absolute when `target` is in another folder than the scene it came from).
    pub fn scene_to_save(&self, target: &Path) -> Scene {
        let mut scene = self.state.scene.clone();
        if !self.at_start() {
            scene.time.end = self.time();
        }
        let same_dir = target.parent().map(dir_of) == self.scene_file.parent().map(dir_of);
        if !same_dir {
            let abs = |p: &Path| -> PathBuf {
                let full = crate::scene::resolve(&self.scene_file, p);
                std::path::absolute(&full).unwrap_or(full)
            };
            if scene.shape.kind == Some(ShapeKind::File)
                && let Some(p) = &scene.shape.path
            {
                scene.shape.path = Some(abs(p));
            }
            for t in &mut scene.texture {
                t.path = abs(&t.path);
            }
            for o in &mut scene.obstacle {
                if let ObstacleShape::Mesh { path, .. } = o {
                    *path = abs(path);
                }
            }
        }
        scene
    }

    /// The scene to save as TOML text (see [`Session::scene_to_save`]).
    pub fn scene_text(&self, target: &Path) -> Result<String, SessionError> {
        toml::to_string(&self.scene_to_save(target))
            .map_err(|e| SessionError::Write { path: target.to_path_buf(), message: format!("TOML: {e}") })
    }

    /// Saves the session as a scene file (written atomically) that `burgeon run` reproduces exactly.
    pub fn save(&self, path: &Path) -> Result<(), SessionError> {
        let text = self.scene_text(path)?;
        io::write_atomic(path, |w| w.write_all(text.as_bytes()))
            .map_err(|e| SessionError::Write { path: path.to_path_buf(), message: e.to_string() })
    }

    /// Writes the current mesh by extension: `.obj` (with normals), `.glb` (glTF binary) or `.ply` (binary, with
    /// the per-vertex output properties of a batch run's frames).
    pub fn export(&mut self, path: &Path) -> Result<(), SessionError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
        let fail = |message: String| SessionError::Write { path: path.to_path_buf(), message };
        let sim = &mut self.state.sim;
        match ext.as_str() {
            "ply" => run::write_frame(sim, path).map_err(|e| fail(e.to_string())),
            "obj" | "glb" => {
                let mesh = sim.mesh();
                let n = mesh.vertex_count();
                let normals: Vec<_> = mesh.vertices().map(|v| burgeon_mesh::geometry::vertex_normal(mesh, v)).collect();
                let tris = mesh.triangles();
                if ext == "obj" {
                    io::write_obj(path, &mesh.positions()[..n], &tris, Some(&normals))
                } else {
                    io::write_glb(path, &mesh.positions()[..n], &tris, &normals)
                }
                .map_err(|e| fail(e.to_string()))
            }
            _ => Err(fail(format!("unknown mesh format `.{ext}`: use .obj, .ply or .glb"))),
        }
    }
}

fn dir_of(p: &Path) -> PathBuf {
    let p = if p.as_os_str().is_empty() { Path::new(".") } else { p };
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Rebuilds the simulation from the scene (edits at the start time), as a batch run starts.
fn rebuild(st: &mut State, scene_file: &Path) -> Result<(), SessionError> {
    st.sim = run::prepare(&st.scene, scene_file)?;
    st.schedule = schedule_of(&st.scene);
    Ok(())
}

/// The index in the scene's `[[spot]]` list of a spot at the start time: the `k`-th spot in handle order.
fn start_spot_index(st: &State, id: SpotId) -> Result<usize, SessionError> {
    st.sim
        .spots()
        .position(|(s, _)| s == id)
        .filter(|&k| k < st.scene.spot.len())
        .ok_or(SessionError::UnknownTool("hot spot", id.0))
}

fn start_curve_index(st: &State, id: CurveId) -> Result<usize, SessionError> {
    st.sim
        .curves()
        .position(|(c, _)| c == id)
        .filter(|&k| k < st.scene.curve.len())
        .ok_or(SessionError::UnknownTool("hot curve", id.0))
}

fn known_spot(st: &State, id: SpotId) -> Result<(), SessionError> {
    if st.sim.spots().any(|(s, _)| s == id) { Ok(()) } else { Err(SessionError::UnknownTool("hot spot", id.0)) }
}

fn known_curve(st: &State, id: CurveId) -> Result<(), SessionError> {
    if st.sim.curves().any(|(c, _)| c == id) { Ok(()) } else { Err(SessionError::UnknownTool("hot curve", id.0)) }
}

/// Vertices whose painted values differ between two layers of the same mesh.
fn changed_vertices(a: &crate::paint::PaintLayer, b: &crate::paint::PaintLayer) -> Vec<usize> {
    if a.len() != b.len() {
        return (0..b.len()).collect();
    }
    (0..a.len())
        .filter(|&v| {
            a.log_d1[v] != b.log_d1[v]
                || a.log_d2[v] != b.log_d2[v]
                || a.dir[v] != b.dir[v]
                || a.t0[v] != b.t0[v]
                || a.pace[v] != b.pace[v]
                || a.rigidity[v] != b.rigidity[v]
        })
        .collect()
}
