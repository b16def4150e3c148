//! Batch runs of a scene: build the start state, step the clock, write frames, the final meshes and a summary.
//!
//! Everything that can be checked is checked before the first file is written ([`prepare`] loads and validates
//! the mesh), and every file is written atomically (temporary name, then rename), so a failed run never leaves a
//! half-written output behind.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burgeon_mesh::{DVec3, Mesh, MeshError, io, shapes};
use serde::Serialize;

use crate::energy::EnergyParts;
use crate::remesh::RemeshOptions;
use crate::scene::{EventAction, Scene, ShapeKind, resolve};
use crate::sim::{EngineError, SimConfig, Simulation};
use crate::tools::{CurveId, SpotId};

/// Errors of a batch run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The input mesh could not be read.
    #[error(transparent)]
    Io(#[from] io::IoError),
    /// The input mesh is not a valid manifold triangle mesh.
    #[error("{path}: {source}")]
    Mesh {
        /// Which file (or built-in shape).
        path: String,
        /// What is wrong.
        #[source]
        source: MeshError,
    },
    /// The simulation failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// An item of the scene (a texture, stroke, interpolation, event or attachment) could not be applied to the
    /// start shape: its scene key (`texture[0]`, `attach[1].select`), with which a caller holding the scene's text
    /// finds its line ([`crate::scene::locate_key`]), and what is wrong.
    #[error("{key}: {message}")]
    Input {
        /// The item's key in the scene.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// Extra per-vertex scalar properties of an input mesh, by name.
pub type VertexProperties = Vec<(String, Vec<f64>)>;

/// Builds the start mesh of a scene and its extra vertex properties.
pub fn build_mesh(scene: &Scene, scene_file: &Path) -> Result<(Mesh, VertexProperties), RunError> {
    let named = |name: &str, r: Result<Mesh, MeshError>| {
        r.map(|m| (m, Vec::new())).map_err(|source| RunError::Mesh { path: format!("shape `{name}`"), source })
    };
    let sh = &scene.shape;
    let num = |v: Option<f64>| v.unwrap_or(1.0);
    let int = |v: Option<u32>| v.unwrap_or(1);
    let kind = sh.kind.unwrap_or(ShapeKind::Icosphere);
    match kind {
        ShapeKind::Icosphere => named("icosphere", shapes::icosphere(num(sh.radius), sh.subdivisions.unwrap_or(0))),
        ShapeKind::Disk => named("disk", shapes::disk(num(sh.radius), int(sh.rings))),
        ShapeKind::Sheet => named("sheet", shapes::sheet(num(sh.width), num(sh.depth), int(sh.nx), int(sh.nz))),
        ShapeKind::Triangle => named("triangle", shapes::triangle(num(sh.side), int(sh.subdivisions))),
        ShapeKind::Cylinder => {
            named("cylinder", shapes::cylinder(num(sh.radius), num(sh.height), sh.around.unwrap_or(3), int(sh.along)))
        }
        ShapeKind::File => {
            let full = resolve(scene_file, sh.path.as_deref().unwrap_or(Path::new("")));
            let scale = num(sh.scale);
            let soup = io::read_mesh_file(&full)?;
            let positions: Vec<DVec3> = soup.positions.iter().map(|p| *p * scale).collect();
            let mesh = Mesh::from_triangles(positions, &soup.triangles)
                .map_err(|source| RunError::Mesh { path: full.display().to_string(), source })?;
            Ok((mesh, soup.vertex_properties))
        }
    }
}

/// Deterministic pseudo-random numbers (64-bit LCG) for seeded perturbations.
pub(crate) struct Lcg(u64);

impl Lcg {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// Uniform in `[-1, 1)`.
    pub(crate) fn sym(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        2.0 * ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

/// Displaces every interior vertex along its normal by `amplitude · l_mean · U(−1, 1)` (seeded), so a symmetric
/// start can buckle. Boundary vertices move too (they are free), except on flat shapes where the normal is the
/// plane's.
pub fn perturb(mesh: &mut Mesh, amplitude: f64, seed: u64) {
    if amplitude <= 0.0 {
        return;
    }
    let l = burgeon_mesh::geometry::mean_edge_length(mesh);
    let mut rng = Lcg::new(seed);
    let verts: Vec<_> = mesh.vertices().collect();
    let normals: Vec<DVec3> = verts.iter().map(|&v| burgeon_mesh::geometry::vertex_normal(mesh, v)).collect();
    for (v, n) in verts.into_iter().zip(normals) {
        let p = mesh.position(v) + n * (amplitude * l * rng.sym());
        mesh.set_position(v, p);
    }
}

/// A [`RunError::Input`] of the scene item `key`.
fn input(key: String, message: impl std::fmt::Display) -> RunError {
    RunError::Input { key, message: message.to_string() }
}

/// Turns a checked scene into a ready simulation (mesh built, perturbed, reference state initialised).
pub fn prepare(scene: &Scene, scene_file: &Path) -> Result<Simulation, RunError> {
    let (mut mesh, props) = build_mesh(scene, scene_file)?;
    perturb(&mut mesh, scene.initial.perturb, scene.initial.seed);
    let l_mean = burgeon_mesh::geometry::mean_edge_length(&mesh);
    let remesh = scene.remesh.enabled.then(|| {
        let l = scene.remesh.edge_length.unwrap_or(l_mean);
        RemeshOptions {
            l_min: scene.remesh.min_ratio * l,
            l_max: scene.remesh.max_ratio * l,
            flips: scene.remesh.flips,
        }
    });
    let config = SimConfig {
        material: scene.material.clone(),
        sources: scene.sources(),
        spots: scene.spot.clone(),
        curves: scene.curve.clone(),
        attachments: scene.attach.clone(),
        pressure: scene.pressure.clone(),
        plasticity: scene.plasticity.clone(),
        solver: scene.solver.clone(),
        remesh,
        max_growth_per_substep: scene.time.max_growth_per_substep,
        frame_axis: scene.initial.frame_axis,
        seed: scene.initial.seed,
        gravity: scene
            .gravity
            .map(|g| crate::energy::Gravity { acceleration: g.acceleration, areal_density: g.areal_density }),
        obstacles: scene
            .obstacle
            .iter()
            .map(|o| match o {
                crate::contact::ObstacleShape::Mesh { path, scale, offset } => crate::contact::ObstacleShape::Mesh {
                    path: crate::scene::resolve(scene_file, path),
                    scale: *scale,
                    offset: *offset,
                },
                other => other.clone(),
            })
            .collect(),
        contact: scene.contact.clone(),
    };
    let mut sim = Simulation::new(mesh, props, config).map_err(|e| match e {
        EngineError::Attachment { index, key, message } => input(format!("attach[{index}].{key}"), message),
        other => RunError::Engine(other),
    })?;
    sim.set_time(scene.time.start);
    for (i, t) in scene.texture.iter().enumerate() {
        let path = crate::scene::resolve(scene_file, &t.path);
        let tex = crate::texture::Texture::load(&path).map_err(|e| input(format!("texture[{i}]"), e))?;
        sim.apply_texture(&tex, &t.projection, &t.maps, t.region.as_ref())
            .map_err(|e| input(format!("texture[{i}]"), e))?;
    }
    for (i, stroke) in scene.paint.iter().enumerate() {
        sim.apply_stroke(stroke).map_err(|e| input(format!("paint[{i}]"), e))?;
    }
    for (i, it) in scene.interpolate.iter().enumerate() {
        sim.interpolate_region(it.region.as_ref()).map_err(|e| input(format!("interpolate[{i}]"), e))?;
    }
    // Events at the start time itself (a scene written by hand; the studio writes those edits into the lists).
    let eps = Schedule::new(scene).eps;
    for (i, ev) in scene.event.iter().enumerate().filter(|(_, e)| e.at <= scene.time.start + eps) {
        apply_event(&mut sim, &ev.action).map_err(|e| input(format!("event[{i}]"), e))?;
    }
    Ok(sim)
}

/// Applies one edit of a scene's `[[event]]` list to a simulation at its current time; the studio's session and
/// batch runs both go through here, so an edit gives the same bits in either.
pub fn apply_event(sim: &mut Simulation, action: &EventAction) -> Result<(), EngineError> {
    match action {
        EventAction::AddSpot { spot } => sim.add_spot(spot).map(|_| ()),
        EventAction::MoveSpot { id, position } => sim.move_spot(SpotId(*id), *position),
        EventAction::EditSpot { id, spot } => {
            spot.check().map_err(|(k, m)| EngineError::Tool { what: format!("spot {id}: {k}"), message: m })?;
            let s = sim.spot_mut(SpotId(*id))?;
            s.tensor = spot.tensor();
            s.radius = spot.radius;
            s.kernel = spot.kernel;
            s.activation = spot.activation.clone();
            s.twist_rate = spot.twist_deg.to_radians();
            s.split = spot.split.clone();
            s.leaf = spot.leaf.clone();
            Ok(())
        }
        EventAction::RemoveSpot { id } => sim.remove_spot(SpotId(*id)).map(|_| ()),
        EventAction::AddCurve { curve } => sim.add_curve(curve).map(|_| ()),
        EventAction::EditCurve { id, curve } => sim.replace_curve(CurveId(*id), curve),
        EventAction::RemoveCurve { id } => sim.remove_curve(CurveId(*id)).map(|_| ()),
        EventAction::Paint { stroke } => sim.apply_stroke(stroke).map(|_| ()),
        EventAction::Interpolate { region } => sim.interpolate_region(region.as_ref()).map(|_| ()),
    }
}

/// The step schedule of a batch run: steps of `time.dt` that land exactly on every frame time
/// (`time.frame_interval`) and on `time.end`. The studio's session steps by the same schedule, so its states are
/// the states of a batch run at the same times.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// Step `Δt`.
    pub dt: f64,
    /// Time between frames.
    pub interval: f64,
    /// End time.
    pub end: f64,
    /// Tolerance on time comparisons, `1e-9 · max(1, end − start)`.
    pub eps: f64,
    /// Time of the next frame.
    pub next_frame: f64,
}

impl Schedule {
    /// The schedule of a scene from its start.
    pub fn new(scene: &Scene) -> Self {
        let (t0, end) = (scene.time.start, scene.time.end);
        let interval = scene.frame_interval();
        Self { dt: scene.dt(), interval, end, eps: 1e-9 * (end - t0).abs().max(1.0), next_frame: t0 + interval }
    }

    /// Whether time `t` has reached the end.
    pub fn finished(&self, t: f64) -> bool {
        t >= self.end - self.eps
    }

    /// The next step's target from time `t`: `t + Δt`, cut at the next frame time and at the end (snapped to the
    /// end when within the tolerance).
    pub fn target(&self, t: f64) -> f64 {
        let target = (t + self.dt).min(self.end).min(self.next_frame);
        if (self.end - target).abs() < self.eps { self.end } else { target }
    }

    /// The next step's target from `t` ignoring the end (the studio grows past a scene's end on request; a step
    /// that lands on a frame time or on `t + Δt` is one a batch run ending later makes too).
    pub fn target_unbounded(&self, t: f64) -> f64 {
        (t + self.dt).min(self.next_frame)
    }

    /// After a step that reached `t`: whether a frame is due; advances the frame time when it is.
    pub fn frame_due(&mut self, t: f64) -> bool {
        if t >= self.next_frame - self.eps || self.finished(t) {
            self.next_frame += self.interval;
            true
        } else {
            false
        }
    }
}

/// Progress of a run, reported after every step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Simulation time.
    pub time: f64,
    /// Start and end of the time span.
    pub span: (f64, f64),
    /// Frames written so far.
    pub frames: usize,
    /// Vertex count.
    pub vertices: usize,
    /// Total energy after the step.
    pub energy: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Burgeon version.
    pub version: &'static str,
    /// Scene file.
    pub scene: String,
    /// Steps taken.
    pub steps: usize,
    /// Sub-steps (one solve each).
    pub substeps: usize,
    /// Frames written.
    pub frames: usize,
    /// Final time.
    pub time: f64,
    /// Final state.
    #[serde(rename = "final")]
    pub final_state: FinalState,
    /// Solver totals.
    pub solver: SolverSummary,
    /// Remeshing totals.
    pub remesh: RemeshSummary,
    /// Wall-clock split.
    pub timing: Timing,
    /// Where the contact's seconds (`timing.contact_s`) went, and how often the self-contact candidate list was
    /// rebuilt: all zero without obstacles and self-contact.
    pub contact: ContactSummary,
}

/// The contact's share of the solves, part by part (the parts sum to `timing.contact_s`), and the self-contact
/// candidate list's rebuilds.
#[derive(Clone, Debug, Serialize)]
pub struct ContactSummary {
    /// Candidate-list rebuilds (each a broad phase, or a fill from the outer list on large meshes).
    pub list_rebuilds: usize,
    /// Of those, the searches of the whole surface for a new outer list (meshes of 8,000 vertices and more with
    /// `plbfgs` and `newton`; 0 elsewhere).
    pub outer_rebuilds: usize,
    /// The rebuilds by cause (`mesh`: another mesh, after a remesh or at the start; `moved`: the surface moved
    /// beyond what the list vouches for; `room`: room for a line search's first trial; `asked`), summing to
    /// `list_rebuilds`.
    pub rebuilds_by_cause: crate::contact::RebuildCauses,
    /// The seconds of each part (`rebuild_s`, `energy_s`, `validity_s`, `ccd_s`, `hessian_s`), at this level
    /// of the JSON.
    #[serde(flatten)]
    pub times: crate::contact::ContactTimes,
}

/// Final mesh figures.
#[derive(Clone, Debug, Serialize)]
pub struct FinalState {
    /// Vertex count.
    pub vertices: usize,
    /// Face count.
    pub faces: usize,
    /// Energy parts and total.
    pub energy: EnergySummary,
    /// Bounding box.
    pub bbox: BBox,
}

/// Energy parts.
#[derive(Clone, Debug, Serialize)]
pub struct EnergySummary {
    /// `E_membrane`.
    pub membrane: f64,
    /// `E_bending`.
    pub bending: f64,
    /// `E_pressure`.
    pub pressure: f64,
    /// Sum.
    pub total: f64,
}

impl From<EnergyParts> for EnergySummary {
    fn from(e: EnergyParts) -> Self {
        Self { membrane: e.membrane, bending: e.bending, pressure: e.pressure, total: e.total() }
    }
}

/// Axis-aligned bounding box.
#[derive(Clone, Debug, Serialize)]
pub struct BBox {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// Solver totals.
#[derive(Clone, Debug, Serialize)]
pub struct SolverSummary {
    /// `ncg` or `lbfgs`.
    pub name: &'static str,
    /// Iterations over all solves.
    pub iterations_total: usize,
    /// Energy+gradient evaluations over all solves.
    pub evaluations_total: usize,
    /// Solves stopped by the iteration cap or a failed line search.
    pub unconverged_solves: usize,
    /// How the solves stopped.
    pub stop_reasons: StopReasons,
}

/// Number of solves that ended for each reason (§3.3: energy change or maximum stress below a threshold).
#[derive(Clone, Debug, Serialize)]
pub struct StopReasons {
    /// Relative energy change below `rel_energy_change`.
    pub energy_change: usize,
    /// Largest vertex force below `max_stress · Y · l̄`.
    pub max_stress: usize,
    /// Gradient norm below its tolerance.
    pub gradient_norm: usize,
    /// `max_iterations` reached.
    pub iteration_cap: usize,
    /// No decrease found along the search direction.
    pub line_search_failed: usize,
    /// The start already met the tolerance.
    pub already_converged: usize,
}

/// Remeshing totals.
#[derive(Clone, Debug, Serialize)]
pub struct RemeshSummary {
    /// Splits.
    pub splits: usize,
    /// Collapses.
    pub collapses: usize,
    /// Flips.
    pub flips: usize,
}

/// Seconds spent.
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    /// Whole run.
    pub wall_s: f64,
    /// In the solver.
    pub solve_s: f64,
    /// The part of `solve_s` spent in contact (barrier energies, collision checks, candidate lists; 0 without
    /// obstacles and self-contact).
    pub contact_s: f64,
    /// Remeshing.
    pub remesh_s: f64,
    /// Growth and plasticity.
    pub growth_s: f64,
    /// Writing files.
    pub output_s: f64,
    /// Worker threads of the pool the run ran on (rayon's current pool: `burgeon run --threads`, else
    /// `RAYON_NUM_THREADS`, else one per core): what the seconds above were measured with. Nothing else in the
    /// output depends on it.
    pub threads: usize,
}

/// Writes the current state as a binary PLY frame with the per-vertex properties.
pub fn write_frame(sim: &mut Simulation, path: &Path) -> Result<(), io::IoError> {
    let props = sim.vertex_properties();
    let mesh = sim.mesh();
    let n = mesh.vertex_count();
    let refs: Vec<(&str, &[f64])> = props.iter().map(|(k, v)| (*k, v.as_slice())).collect();
    io::write_ply(path, &mesh.positions()[..n], &mesh.triangles(), &refs)
}

fn normals(mesh: &Mesh) -> Vec<DVec3> {
    mesh.vertices().map(|v| burgeon_mesh::geometry::vertex_normal(mesh, v)).collect()
}

/// Writes `final.obj` / `final.glb` as the scene asks.
pub fn write_final(sim: &Simulation, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, io::IoError> {
    let mesh = sim.mesh();
    let n = mesh.vertex_count();
    let nrm = normals(mesh);
    let tris = mesh.triangles();
    let mut out = Vec::new();
    if scene.output.obj {
        let p = dir.join("final.obj");
        io::write_obj(&p, &mesh.positions()[..n], &tris, Some(&nrm))?;
        out.push(p);
    }
    if scene.output.glb {
        let p = dir.join("final.glb");
        io::write_glb(&p, &mesh.positions()[..n], &tris, &nrm)?;
        out.push(p);
    }
    Ok(out)
}

/// One step of a batch run: steps `sim` to `schedule`'s next target ([`Schedule::target`]: `t + Δt`, cut at the
/// next frame time and at the end), then applies the scene's `[[event]]` edits whose time the step reached (those
/// in `(t, t_reached]`, within the schedule's tolerance, in their order); returns whether a frame is due
/// ([`Schedule::frame_due`]). [`run`] is a loop over this until [`Schedule::finished`], so a caller that loops
/// the same way from [`prepare`]'s simulation grows exactly the states `burgeon run` writes (the gallery tests
/// do), events included.
///
/// # Errors
/// The step's [`EngineError`], or [`RunError::Input`] naming the event that could not be applied.
pub fn advance(sim: &mut Simulation, scene: &Scene, schedule: &mut Schedule) -> Result<bool, RunError> {
    let before = sim.time();
    sim.step_to(schedule.target(before))?;
    apply_events_reached(sim, scene, before, schedule.eps)?;
    Ok(schedule.frame_due(sim.time()))
}

/// Applies, in their order, the scene's `[[event]]` edits that a step from time `before` to `sim`'s time reached:
/// those at `at` with `before + eps < at ≤ t + eps` (`eps` the schedule's tolerance). [`advance`] and the studio's
/// session call it after each step, so both replay a scene's events at the same states.
///
/// # Errors
/// [`RunError::Input`] naming the event that could not be applied.
pub fn apply_events_reached(sim: &mut Simulation, scene: &Scene, before: f64, eps: f64) -> Result<(), RunError> {
    let reached = sim.time() + eps;
    for (i, ev) in scene.event.iter().enumerate().filter(|(_, e)| e.at > before + eps && e.at <= reached) {
        apply_event(sim, &ev.action).map_err(|e| input(format!("event[{i}]"), format!("at t = {}: {e}", ev.at)))?;
    }
    Ok(())
}

/// Runs a prepared simulation to the scene's end time ([`advance`] until the schedule is finished), writing
/// frames into `dir` (which must exist), the final meshes and `summary.json`. `on_progress` is called after every
/// step.
pub fn run(
    sim: &mut Simulation,
    scene: &Scene,
    scene_file: &Path,
    dir: &Path,
    mut on_progress: impl FnMut(&Progress),
) -> Result<Summary, RunError> {
    let wall = Instant::now();
    let mut output_s = 0.0;
    let (t0, t_end) = (scene.time.start, scene.time.end);
    let mut schedule = Schedule::new(scene);
    let mut frames = 0usize;
    let write = |sim: &mut Simulation, frames: &mut usize, output_s: &mut f64| -> Result<(), RunError> {
        if scene.output.frames {
            let started = Instant::now();
            write_frame(sim, &dir.join(format!("frame_{:04}.ply", *frames)))?;
            *output_s += started.elapsed().as_secs_f64();
        }
        *frames += 1;
        Ok(())
    };
    write(sim, &mut frames, &mut output_s)?;
    while !schedule.finished(sim.time()) {
        if advance(sim, scene, &mut schedule)? {
            write(sim, &mut frames, &mut output_s)?;
        }
        let energy = sim.energy().total();
        on_progress(&Progress {
            time: sim.time(),
            span: (t0, t_end),
            frames,
            vertices: sim.mesh().vertex_count(),
            energy,
        });
    }
    let started = Instant::now();
    write_final(sim, scene, dir)?;
    output_s += started.elapsed().as_secs_f64();
    let energy = sim.energy();
    let (lo, hi) = sim.mesh().bbox();
    let st = *sim.stats();
    let summary = Summary {
        version: env!("CARGO_PKG_VERSION"),
        scene: scene_file.display().to_string(),
        steps: st.steps,
        substeps: st.substeps,
        frames,
        time: sim.time(),
        final_state: FinalState {
            vertices: sim.mesh().vertex_count(),
            faces: sim.mesh().face_count(),
            energy: energy.into(),
            bbox: BBox { min: lo.to_array(), max: hi.to_array() },
        },
        solver: SolverSummary {
            name: scene.solver.method.as_str(),
            iterations_total: st.iterations_total,
            evaluations_total: st.evaluations_total,
            unconverged_solves: st.unconverged_solves,
            stop_reasons: StopReasons {
                energy_change: st.stop_reasons[0],
                max_stress: st.stop_reasons[1],
                gradient_norm: st.stop_reasons[2],
                iteration_cap: st.stop_reasons[3],
                line_search_failed: st.stop_reasons[4],
                already_converged: st.stop_reasons[5],
            },
        },
        remesh: RemeshSummary { splits: st.splits, collapses: st.collapses, flips: st.flips },
        timing: Timing {
            wall_s: wall.elapsed().as_secs_f64(),
            solve_s: st.solve_s,
            contact_s: st.contact_s,
            remesh_s: st.remesh_s,
            growth_s: st.growth_s,
            output_s,
            threads: rayon::current_num_threads(),
        },
        contact: ContactSummary {
            list_rebuilds: sim.contact_rebuilds(),
            outer_rebuilds: sim.contact_outer_rebuilds(),
            rebuilds_by_cause: sim.contact_rebuild_causes(),
            times: st.contact,
        },
    };
    let json = serde_json::to_vec_pretty(&summary).unwrap_or_default();
    io::write_atomic(&dir.join("summary.json"), |w| w.write_all(&json))?;
    Ok(summary)
}
