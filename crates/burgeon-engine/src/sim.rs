//! The simulation loop: clock, sub-stepping, growth → plasticity → remesh → solve, warm-started.
//!
//! The mesh is the owner of all per-element data; the reference state lives in its columns (`rest_len` as a
//! `Metric` edge column, `rest_curv`, material coordinates and tangent frames as vertex columns), so it survives
//! every split, flip and collapse. Before each solve the columns are read into a plain [`EnergyModel`].
//!
//! **Sub-stepping** (§4.3 asks that huge growth stay stable): a step `[t1, t2]` is cut into `n` equal sub-steps
//! with `n = ⌈max_e |Δ ln l̄_e| / ln(1 + max_growth_per_substep)⌉`, so no rest length changes by more than the
//! set fraction between two equilibria; each sub-step is warm-started from the previous equilibrium.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use burgeon_mesh::{DVec3, EdgeAttr, EdgeTransfer, Mesh, VertexAttr, VertexTransfer};
use burgeon_solver::{
    Method, NewtonOptions, NewtonWorkspace, Options, PreconditionedLbfgsOptions, Report, SecondOrderObjective,
    StopReason, Workspace, minimize_bounded, minimize_lbfgs_preconditioned, minimize_newton,
};

use crate::contact::{ContactModel, ContactOptions, ContactTimes, Obstacle, ObstacleShape};
use crate::energy::hessian::{self, HessianPattern};

use crate::attachments::{AttachmentSpec, Selection};
use crate::energy::attach::Held;
use crate::energy::pressure::PressureLoad;
use crate::energy::{EnergyModel, EnergyParts, RestState, Scratch, Topology, bending, membrane};
use crate::growth::{self, GrowthGeometry, GrowthSource, LogGrowth};
use crate::material::Material;
use crate::paint::{PaintLayer, Stroke};
use crate::remesh::{RemeshOptions, RemeshReport, remesh};
use crate::scene::{NewtonHessian, PlasticitySpec, PressureSpec, SolverName, SolverSpec};
use crate::texture::{ChannelMap, Projection, Texture};
use crate::tools::{Anchor, CurveId, CurveSpec, HotCurve, HotSpot, SpotId, SpotSpec};

/// Engine errors.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The solver refused its input (non-finite energy: the state blew up).
    #[error("solver failed at t = {time}: {source}")]
    Solver {
        /// Simulation time.
        time: f64,
        /// Cause.
        #[source]
        source: burgeon_solver::SolverError,
    },
    /// Invalid configuration.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A tool could not be placed (bad parameters, or a mesh without faces).
    #[error("{what}: {message}")]
    Tool {
        /// Which tool and key, e.g. `spot 2: radius`.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// An attachment cannot be set up on this mesh (a vertex index out of range, a selection of no vertex).
    #[error("attachment {index}: {key}: {message}")]
    Attachment {
        /// Its index in [`SimConfig::attachments`].
        index: usize,
        /// The key of its spec at fault, e.g. `select`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A brush stroke was refused.
    #[error("paint stroke: {0}")]
    Stroke(String),
    /// Laplace interpolation failed.
    #[error(transparent)]
    Interpolate(#[from] crate::interpolate::InterpolateError),
    /// No tool has this handle.
    #[error("no {0} with this handle")]
    UnknownTool(&'static str),
    /// A per-vertex property named by a growth region is missing.
    #[error("growth region uses vertex property `{0}`, which the input mesh does not have")]
    MissingProperty(String),
    /// The state stopped being finite (a position, a rest length or a rest curvature is NaN or infinite): the
    /// simulation blew up, typically under growth or holds too strong for the step.
    #[error(
        "the simulation diverged at t = {time}: {what} is not finite (try a smaller time.dt or \
         max_growth_per_substep, slower growth, or softer holds)"
    )]
    Diverged {
        /// Simulation time.
        time: f64,
        /// The first non-finite value, e.g. `the position of vertex 12`.
        what: String,
    },
}

/// Everything that drives a simulation apart from the mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Elastic constants.
    pub material: Material,
    /// Growth sources (regions on material coordinates).
    pub sources: Vec<GrowthSource>,
    /// Hot spots placed at the start (§4.1).
    pub spots: Vec<SpotSpec>,
    /// Hot curves placed at the start (§4.2).
    pub curves: Vec<CurveSpec>,
    /// Attachments (§2): held vertices.
    pub attachments: Vec<AttachmentSpec>,
    /// Pressure term.
    pub pressure: PressureSpec,
    /// Plasticity.
    pub plasticity: PlasticitySpec,
    /// Solver.
    pub solver: SolverSpec,
    /// Remeshing bounds, or `None` to keep the mesh.
    pub remesh: Option<RemeshOptions>,
    /// Largest relative rest-length change per sub-step.
    pub max_growth_per_substep: f64,
    /// Axis projected to make the initial tangent frames.
    pub frame_axis: [f64; 3],
    /// Seed of the procedural rules' random draws (random spot splits).
    pub seed: u64,
    /// Gravity, or `None`.
    pub gravity: Option<crate::energy::Gravity>,
    /// Static obstacles (§2 "static collisions").
    pub obstacles: Vec<ObstacleShape>,
    /// Contact thickness, barrier and self-contact settings (used when there are obstacles or self-contact).
    pub contact: ContactOptions,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            material: Material::default(),
            sources: Vec::new(),
            spots: Vec::new(),
            curves: Vec::new(),
            attachments: Vec::new(),
            pressure: PressureSpec::default(),
            plasticity: PlasticitySpec::default(),
            solver: SolverSpec::default(),
            remesh: None,
            max_growth_per_substep: 0.02,
            frame_axis: [1.0, 0.0, 0.0],
            seed: 1,
            gravity: None,
            obstacles: Vec::new(),
            contact: ContactOptions::default(),
        }
    }
}

/// Running totals.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Steps taken.
    pub steps: usize,
    /// Sub-steps (solves) taken.
    pub substeps: usize,
    /// Solver iterations over all solves.
    pub iterations_total: usize,
    /// Energy evaluations over all solves.
    pub evaluations_total: usize,
    /// Solves that stopped on the iteration cap or a failed line search.
    pub unconverged_solves: usize,
    /// How the solves stopped: energy change, max force, gradient norm, iteration cap, failed line search,
    /// already converged (counts, in that order).
    pub stop_reasons: [usize; 6],
    /// Remeshing totals.
    pub splits: usize,
    /// Collapses.
    pub collapses: usize,
    /// Flips.
    pub flips: usize,
    /// Seconds of the solves spent in contact (barrier energies, the continuous collision checks, and the
    /// contact blocks of the second-order solvers' Hessian), part of `solve_s`.
    pub contact_s: f64,
    /// Where `contact_s` went: rebuilding the candidate list, the barrier energies, the list's validity along
    /// line searches, the collision checks and the Hessian's blocks.
    pub contact: ContactTimes,
    /// Remeshing passes undone because they would have closed a contact gap or made the surface intersect itself.
    pub remesh_rejected: usize,
    /// Seconds in the solver.
    pub solve_s: f64,
    /// Seconds remeshing.
    pub remesh_s: f64,
    /// Seconds applying growth and plasticity.
    pub growth_s: f64,
    /// Hot spots split into children.
    pub spot_splits: usize,
    /// Hot curves created by leaf rules.
    pub leaves: usize,
}

/// Handles of the mesh columns that hold the reference state and growth data.
#[derive(Clone, Debug)]
struct Columns {
    rest_len: EdgeAttr,
    rest_curv: VertexAttr,
    material: VertexAttr,
    frame: VertexAttr,
    displacement: VertexAttr,
    displacement_prev: VertexAttr,
    props: Vec<(String, VertexAttr)>,
    paint: PaintColumns,
    /// Per attachment: the selection (1 held, interpolated through remeshing) and the target (3).
    attach: Vec<(VertexAttr, VertexAttr)>,
}

/// The hot-surface layer (§4.3) as vertex columns: values interpolate through remeshing, the direction as a unit
/// vector.
#[derive(Clone, Copy, Debug)]
struct PaintColumns {
    log_d1: VertexAttr,
    log_d2: VertexAttr,
    dir: VertexAttr,
    t0: VertexAttr,
    pace: VertexAttr,
    rigidity: VertexAttr,
}

/// A growing surface.
///
/// A clone continues exactly as the original would (same bits): every cache is copied, the solver's kept
/// factorization included (see `NewtonWorkspace`'s `Clone`); the studio's undo history and timeline are clones.
#[derive(Clone)]
pub struct Simulation {
    mesh: Mesh,
    cols: Columns,
    config: SimConfig,
    time: f64,
    model: EnergyModel,
    topology_dirty: bool,
    scratch: Scratch,
    workspace: Workspace,
    /// Hessian pattern of the current topology and the solver's copy of it (built on first Newton solve).
    newton_pattern: Option<HessianPattern>,
    newton_workspace: NewtonWorkspace,
    /// How many of the last `plbfgs` solves' displacements are held: 0, 1 ([`DISPLACEMENT`]) or 2 (and
    /// [`DISPLACEMENT_PREV`]).
    displacements: u8,
    stats: Stats,
    last_report: Option<Report>,
    /// Mean edge length of the start, the force scale's length.
    length_scale: f64,
    /// Hot spots by handle (ordered, so iteration is deterministic).
    spots: BTreeMap<SpotId, HotSpot>,
    /// Hot curves by handle.
    curves: BTreeMap<CurveId, HotCurve>,
    next_tool: u32,
    /// State of the procedural rules' generator (SplitMix64), seeded from [`SimConfig::seed`].
    rng: u64,
    /// The static obstacles, built once from [`SimConfig::obstacles`].
    obstacles: Arc<Vec<Obstacle>>,
}

/// Runs `f` on a worker thread of rayon's pool: the current thread when it is one (the studio's worker, a test's
/// `ThreadPool::install`), else one of the global pool's (sized by `burgeon run --threads`), the caller waiting.
///
/// A step runs hundreds of parallel loops per second, most of them short (a line search's collision check over a
/// few hundred pairs, the vector passes of a small mesh). Started from a thread outside the pool, each one is sent
/// to the pool and waited for, a round trip through the kernel's scheduler every time; started from a worker, it
/// runs on that thread and the others steal from it. Same results (nothing in the engine depends on which thread
/// computes what). On the 3.5k crumpling disk of `cargo bench --bench contact_small` (2 cores, alternated), the
/// growth's solve took 17.6–17.8 s instead of 20.9–24.0 s, its self-contact 5.5–5.7 s instead of 7.6–8.1 s; a
/// converged step of `cargo bench --bench engine`'s hot-region sphere with `plbfgs`, 101 ms instead of 147 ms at
/// 10k vertices (the same 17.4 iterations).
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

/// Iterations a `plbfgs` factorization serves (over all the sub-steps that reuse it) before it is refreshed at
/// the current pose.
/// (Measured on `examples/bench/hotspot-10k.toml`: 40 beat 80 and 200, where the stale factor made the line
/// searches backtrack.)
pub const PLBFGS_REFRESH_EVERY: usize = 40;

/// Relative shift `τ0` of every `plbfgs` factorization on a surface that nothing holds
/// (`NewtonOptions::regularization_floor`; `1e-12`, its default, with attachments and for `newton`). A free
/// surface's energy does not see translations, and the one-ring preconditioner lumps its two-ring couplings onto
/// differences of positions ([`HessianPattern::one_ring`]), so it does not see them either: its matrix is
/// singular along them. Rounded to `f32`, its entries carry errors of about `10⁻⁷ s`; a shift of `10⁻¹² s` leaves
/// the factor's pivots along the translations to that noise, and the solves then turn rounding into rigid motion
/// (the pumpkin of gallery c1 wandered off its axis, ribless by the measure around it). `10⁻⁵ s` dominates the
/// noise: a rough sphere grown freely for ten steps moves its centroid by `3.6 × 10⁻⁶` of its radius against
/// `4.9 × 10⁻³` with `10⁻¹²`, and the iterations of the benchmark spheres are unchanged (the smallest elastic
/// eigenvalues of a curved closed surface, relative to the mean diagonal `s`, are far larger). Where vertices are
/// held the matrix is not singular, and so large a shift would slow the soft bending modes of a held sheet: the
/// stem of gallery b3 (a drum skin held at its rim) then settles lower and its blade is no longer longer than
/// wide (elongation 1.09 against 1.13 with the default).
pub const PLBFGS_FREE_REGULARIZATION_FLOOR: f64 = 1e-5;

/// L-BFGS correction pairs of `plbfgs`, kept from one sub-step's solve to the next while the topology is unchanged
/// (`PreconditionedLbfgsOptions::keep_history`). Measured on the hot-region benchmark (`converged_growth_step`, the
/// ten steps after the first, iterations a step at 2.5k / 10k / 40k vertices): 16 pairs 8.3 / 7.9 / 16.0, 24 pairs
/// 8.9 / 8.4 / 12.9, 32 pairs 9.3 / 8.1 / 11.3 (without the kept pairs 10.4 / 10.6 / 18.6, where 16 had measured a
/// little faster than 4, 8 and 30). Each pair adds four passes over the unknowns to an iteration; the fastest steps
/// (alternated, best of five at 2.5k and 10k, of three at 40k) were 16's at 2.5k and 10k (14.2 and 70.5 ms against
/// 15.1 and 81.6 ms with 24) and 24's at 40k (0.51 s against 0.67 s with 16 and 0.53 s with 32). 24 loses a little
/// on the small meshes and gains a quarter on the large ones.
pub const PLBFGS_MEMORY: usize = 24;

/// Name of the rest-length edge column (`l̄_e`).
pub const REST_LEN: &str = "rest_len";
/// Name of the rest-curvature vertex column (`κ̄_v`).
pub const REST_CURV: &str = "rest_curv";
/// Name of the material-coordinates vertex column.
pub const MATERIAL: &str = "material";
/// Name of the tangent-frame vertex column (`t1`).
pub const FRAME: &str = "frame";
/// Name of the vertex column holding the last `plbfgs` solve's displacement (interpolated through remeshing), the
/// next solve's extrapolation.
pub const DISPLACEMENT: &str = "displacement";
/// Name of the vertex column holding the displacement of the `plbfgs` solve before the last (interpolated through
/// remeshing), for the next solve's quadratic extrapolation.
pub const DISPLACEMENT_PREV: &str = "displacement_prev";

fn flat(p: &[DVec3]) -> Vec<f64> {
    p.iter().flat_map(|v| [v.x, v.y, v.z]).collect()
}

impl Simulation {
    /// Starts a simulation on `mesh` (which must be compact, as `Mesh::from_triangles` returns it) with extra
    /// per-vertex properties (e.g. read from a PLY file). The reference state is initialised from the input so
    /// the start is stress-free: `l̄_e` = current lengths, `κ̄_v` = current mean curvature.
    pub fn new(mut mesh: Mesh, properties: Vec<(String, Vec<f64>)>, config: SimConfig) -> Result<Self, EngineError> {
        let config_seed = config.seed;
        config.material.check().map_err(EngineError::Config)?;
        mesh.compact();
        let n = mesh.vertex_count();
        for src in &config.sources {
            if let growth::Region::Property { name, .. } = &src.region
                && !properties.iter().any(|(p, _)| p == name)
            {
                return Err(EngineError::MissingProperty(name.clone()));
            }
        }
        let rest_len = mesh.add_edge_attr(REST_LEN, 1, EdgeTransfer::Metric, &[0.0]);
        let rest_curv = mesh.add_vertex_attr(REST_CURV, 1, VertexTransfer::Interpolate, &[0.0]);
        let material = mesh.add_vertex_attr(MATERIAL, 3, VertexTransfer::Interpolate, &[0.0; 3]);
        let frame = mesh.add_vertex_attr(FRAME, 3, VertexTransfer::UnitVector, &[1.0, 0.0, 0.0]);
        let paint = PaintColumns {
            log_d1: mesh.add_vertex_attr("paint:log_d1", 1, VertexTransfer::Interpolate, &[0.0]),
            log_d2: mesh.add_vertex_attr("paint:log_d2", 1, VertexTransfer::Interpolate, &[0.0]),
            dir: mesh.add_vertex_attr("paint:dir", 3, VertexTransfer::UnitVector, &[1.0, 0.0, 0.0]),
            t0: mesh.add_vertex_attr("paint:t0", 1, VertexTransfer::Interpolate, &[0.0]),
            pace: mesh.add_vertex_attr("paint:pace", 1, VertexTransfer::Interpolate, &[0.0]),
            rigidity: mesh.add_vertex_attr("paint:rigidity", 1, VertexTransfer::Interpolate, &[1.0]),
        };
        let displacement = mesh.add_vertex_attr(DISPLACEMENT, 3, VertexTransfer::Interpolate, &[0.0; 3]);
        let displacement_prev = mesh.add_vertex_attr(DISPLACEMENT_PREV, 3, VertexTransfer::Interpolate, &[0.0; 3]);
        let mut props = Vec::new();
        for (name, values) in properties {
            if values.len() != n {
                return Err(EngineError::Config(format!(
                    "vertex property `{name}` has {} values for {n} vertices",
                    values.len()
                )));
            }
            let a = mesh.add_vertex_attr(&format!("prop:{name}"), 1, VertexTransfer::Interpolate, &[0.0]);
            mesh.vertex_attr_mut(a)[..n].copy_from_slice(&values);
            props.push((name, a));
        }
        config.contact.check().map_err(|m| EngineError::Config(format!("contact: {m}")))?;
        let obstacles = config
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| Obstacle::new(o).map_err(|e| EngineError::Config(format!("obstacle {i}: {e}"))))
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(g) = &config.gravity
            && !(g.acceleration.iter().all(|a| a.is_finite()) && g.areal_density.is_finite() && g.areal_density >= 0.0)
        {
            return Err(EngineError::Config(format!(
                "gravity: acceleration must be finite and areal_density ≥ 0, got {:?} and {}",
                g.acceleration, g.areal_density
            )));
        }
        let x = flat(&mesh.positions()[..n]);
        for (i, o) in obstacles.iter().enumerate() {
            for (v, p) in x.chunks_exact(3).enumerate() {
                let (d, _) = o.signed_distance(DVec3::new(p[0], p[1], p[2]));
                if d <= config.contact.thickness {
                    return Err(EngineError::Config(format!(
                        "obstacle {i}: vertex {v} of the start shape is {} of it (distance {d:.6}, contact thickness {})",
                        if d < 0.0 { "inside" } else { "within the contact thickness" },
                        config.contact.thickness
                    )));
                }
            }
        }
        let topology = Topology::from_mesh(&mesh);
        let lengths = topology.edge_lengths(&x);
        let length_scale = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
        mesh.edge_attr_mut(rest_len)[..lengths.len()].copy_from_slice(&lengths);
        let mut sim = Self {
            cols: Columns {
                rest_len,
                rest_curv,
                material,
                frame,
                displacement,
                displacement_prev,
                props,
                paint,
                attach: Vec::new(),
            },
            model: EnergyModel::new(
                topology,
                &RestState { rest_len: lengths, rest_curv: vec![0.0; n] },
                config.material.stiffness(),
            ),
            config,
            time: 0.0,
            topology_dirty: false,
            scratch: Scratch::default(),
            workspace: Workspace::new(),
            newton_pattern: None,
            newton_workspace: NewtonWorkspace::new(),
            displacements: 0,
            stats: Stats::default(),
            last_report: None,
            length_scale,
            mesh,
            spots: BTreeMap::new(),
            curves: BTreeMap::new(),
            next_tool: 0,
            rng: config_seed,
            obstacles: Arc::new(obstacles),
        };
        let (h, _) = bending::curvature_and_area(&sim.model, &x, &mut sim.scratch.bending);
        sim.mesh.vertex_attr_mut(rest_curv)[..n].copy_from_slice(&h);
        let normals = sim.vertex_normals();
        let axis = sim.config.frame_axis;
        for v in 0..n {
            let p = sim.mesh.positions()[v];
            sim.mesh.vertex_attr_mut(material)[3 * v..3 * v + 3].copy_from_slice(&[p.x, p.y, p.z]);
            let t = growth::initial_frame(normals[v], axis);
            sim.mesh.vertex_attr_mut(frame)[3 * v..3 * v + 3].copy_from_slice(&t);
            sim.mesh.vertex_attr_mut(paint.dir)[3 * v..3 * v + 3].copy_from_slice(&t);
        }
        sim.sync_model();
        if sim.config.contact.self_contact {
            let mut cache = crate::contact::Cache::default();
            let t = &sim.model.topology;
            // Within the barrier's reach of each other, a flat patch's neighbouring triangles would push apart
            // (on a regular mesh the nearest primitives that share no vertex are about 0.6 mean edges apart).
            let (reach, edge) = (
                sim.config.contact.thickness + sim.config.contact.band,
                crate::contact::mean_edge_length(&t.edges, &x),
            );
            if edge > 0.0 && reach >= 0.5 * edge {
                return Err(EngineError::Config(format!(
                    "contact: with self-contact on, thickness + band ({reach}) must be under half the start shape's \
                     mean edge length ({edge:.6}), or neighbouring triangles of a flat patch push each other \
                     apart; lower `band` or `thickness`, or start from a coarser mesh"
                )));
            }
            if let Some(c) = &sim.model.contact
                && !crate::contact::energy(c, &t.faces, &t.edges, &x, None, &mut cache).is_finite()
            {
                return Err(EngineError::Config(format!(
                    "contact: parts of the start shape are closer to each other than the contact thickness {}",
                    sim.config.contact.thickness
                )));
            }
        }
        for (i, spec) in sim.config.attachments.clone().iter().enumerate() {
            spec.check(Some(n)).map_err(|(key, message)| EngineError::Attachment { index: i, key, message })?;
            let sel = sim.mesh.add_vertex_attr(&format!("attach:{i}"), 1, VertexTransfer::Interpolate, &[0.0]);
            let tgt =
                sim.mesh.add_vertex_attr(&format!("attach:{i}:target"), 3, VertexTransfer::Interpolate, &[0.0; 3]);
            let chosen: Vec<bool> = match &spec.select {
                Selection::Boundary => sim.model.topology.boundary.clone(),
                Selection::Region { region } => sim.region_mask(Some(region)),
                Selection::Painted { strokes } => {
                    let p: Vec<[f64; 3]> = sim.mesh.positions()[..n].iter().map(|q| q.to_array()).collect();
                    let mut c = vec![false; n];
                    for st in strokes {
                        for (ci, a) in c.iter_mut().zip(crate::paint::stroke_coverage(&p, st)) {
                            *ci |= a >= 0.5;
                        }
                    }
                    c
                }
                Selection::Vertices { indices } => {
                    let mut c = vec![false; n];
                    for &v in indices {
                        c[v as usize] = true;
                    }
                    c
                }
            };
            if !chosen.iter().any(|&c| c) {
                return Err(EngineError::Attachment {
                    index: i,
                    key: "select".into(),
                    message: "selects no vertex".into(),
                });
            }
            for v in 0..n {
                if chosen[v] {
                    sim.mesh.vertex_attr_mut(sel)[v] = 1.0;
                    let p = sim.mesh.positions()[v];
                    sim.mesh.vertex_attr_mut(tgt)[3 * v..3 * v + 3].copy_from_slice(&[p.x, p.y, p.z]);
                }
            }
            sim.cols.attach.push((sel, tgt));
        }
        for (i, spec) in sim.config.spots.clone().iter().enumerate() {
            sim.add_spot(spec).map_err(|e| name_tool(e, &format!("spot {i}")))?;
        }
        for (i, spec) in sim.config.curves.clone().iter().enumerate() {
            sim.add_curve(spec).map_err(|e| name_tool(e, &format!("curve {i}")))?;
        }
        Ok(sim)
    }

    /// The hot-surface layer (§4.3) as plain data, one entry per vertex.
    pub fn paint_layer(&self) -> PaintLayer {
        let n = self.mesh.vertex_count();
        let c = &self.cols.paint;
        let col = |a: VertexAttr| self.mesh.vertex_attr(a)[..n].to_vec();
        let d = self.mesh.vertex_attr(c.dir);
        PaintLayer {
            log_d1: col(c.log_d1),
            log_d2: col(c.log_d2),
            dir: (0..n).map(|v| [d[3 * v], d[3 * v + 1], d[3 * v + 2]]).collect(),
            t0: col(c.t0),
            pace: col(c.pace),
            rigidity: col(c.rigidity),
        }
    }

    /// Replaces the hot-surface layer; it must have one entry per vertex.
    pub fn set_paint_layer(&mut self, layer: &PaintLayer) -> Result<(), EngineError> {
        let n = self.mesh.vertex_count();
        let lens = [
            layer.log_d1.len(),
            layer.log_d2.len(),
            layer.dir.len(),
            layer.t0.len(),
            layer.pace.len(),
            layer.rigidity.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(EngineError::Config(format!("paint layer sizes {lens:?} do not match {n} vertices")));
        }
        let c = self.cols.paint;
        for (a, vals) in [
            (c.log_d1, &layer.log_d1),
            (c.log_d2, &layer.log_d2),
            (c.t0, &layer.t0),
            (c.pace, &layer.pace),
            (c.rigidity, &layer.rigidity),
        ] {
            self.mesh.vertex_attr_mut(a)[..n].copy_from_slice(vals);
        }
        let d = self.mesh.vertex_attr_mut(c.dir);
        for (v, dv) in layer.dir.iter().enumerate() {
            d[3 * v..3 * v + 3].copy_from_slice(dv);
        }
        Ok(())
    }

    fn points(x: &[f64]) -> Vec<[f64; 3]> {
        x.chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
    }

    /// Applies a brush stroke (§4.3) on the current surface; returns the vertices it changed. The stroke's
    /// samples are world positions on the current shape, as a user paints them.
    pub fn apply_stroke(&mut self, stroke: &Stroke) -> Result<Vec<usize>, EngineError> {
        stroke.check().map_err(EngineError::Stroke)?;
        self.sync_model();
        let mut layer = self.paint_layer();
        let x = Self::points(&self.pose());
        let changed = crate::paint::apply_stroke(&mut layer, &x, &self.vertex_normals(), stroke);
        self.set_paint_layer(&layer)?;
        Ok(changed)
    }

    /// Vertices whose material point lies in `region` (weight > 0), all vertices for `None`.
    pub fn region_mask(&self, region: Option<&growth::Region>) -> Vec<bool> {
        let n = self.mesh.vertex_count();
        let mat = self.material_coords();
        (0..n)
            .map(|v| region.is_none_or(|r| r.weight([mat[3 * v], mat[3 * v + 1], mat[3 * v + 2]], None) > 0.0))
            .collect()
    }

    /// Projects an expansion texture onto the vertices (in `region`, all for `None`) through `projection`,
    /// evaluated on the **material** coordinates (the input shape: a temporary parameterisation, §4.3), and
    /// writes the mapped channels into the hot-surface layer. Returns the vertices written.
    pub fn apply_texture(
        &mut self,
        texture: &Texture,
        projection: &Projection,
        maps: &[ChannelMap],
        region: Option<&growth::Region>,
    ) -> Result<Vec<usize>, EngineError> {
        projection.check().map_err(EngineError::Config)?;
        for m in maps {
            m.check().map_err(EngineError::Config)?;
        }
        let mask = self.region_mask(region);
        let mut layer = self.paint_layer();
        let mat = Self::points(self.material_coords());
        let written = crate::texture::apply_texture(&mut layer, &mat, Some(&mask), texture, projection, maps);
        self.set_paint_layer(&layer)?;
        Ok(written)
    }

    /// Laplace-interpolates the painted values over the unpainted vertices of `region` (§4.3, cotangent
    /// Laplacian of the current surface, sparse Cholesky); tensors by coefficients with eigenvalues interpolated
    /// separately. Returns the vertices that received interpolated values.
    pub fn interpolate_region(&mut self, region: Option<&growth::Region>) -> Result<Vec<usize>, EngineError> {
        self.sync_model();
        let mask = self.region_mask(region);
        let mut layer = self.paint_layer();
        let x = Self::points(&self.pose());
        let free = crate::interpolate::interpolate_region(
            &mut layer,
            &x,
            &self.vertex_normals(),
            &self.model.topology.faces,
            &mask,
        )?;
        self.set_paint_layer(&layer)?;
        Ok(free)
    }

    /// The material coordinates (the start-shape position each vertex carries; where growth regions and
    /// interpolation regions are evaluated), flat `[x0, y0, z0, …]`.
    pub fn material_coords(&self) -> &[f64] {
        &self.mesh.vertex_attr(self.cols.material)[..3 * self.mesh.vertex_count()]
    }

    fn anchor_at(&self, p: [f64; 3]) -> Result<Anchor, EngineError> {
        let x = self.pose();
        Anchor::closest(&x, self.material_coords(), &self.model.topology.faces, p)
            .ok_or_else(|| EngineError::Tool { what: "anchor".into(), message: "the mesh has no faces".into() })
    }

    fn new_id(&mut self) -> u32 {
        self.next_tool += 1;
        self.next_tool - 1
    }

    /// Places a hot spot at the surface point closest to `spec.position` (§4.1); its frame is the spec's (or the
    /// scene's) frame axis projected on the tangent plane there.
    pub fn add_spot(&mut self, spec: &SpotSpec) -> Result<SpotId, EngineError> {
        spec.check().map_err(|(k, m)| EngineError::Tool { what: k, message: m })?;
        self.sync_model();
        let anchor = self.anchor_at(spec.position)?;
        let x = self.pose();
        let n = anchor.normal(&x, &self.model.topology.faces);
        let frame = growth::initial_frame(n, spec.frame_axis.unwrap_or(self.config.frame_axis));
        let spot = HotSpot {
            anchor,
            tensor: spec.tensor(),
            radius: spec.radius,
            kernel: spec.kernel,
            activation: spec.activation.clone(),
            frame,
            twist_rate: spec.twist_deg.to_radians(),
            split: spec.split.clone(),
            leaf: spec.leaf.clone(),
            generation: 0,
            born: self.time,
            leafed: false,
        };
        let id = SpotId(self.new_id());
        self.spots.insert(id, spot);
        Ok(id)
    }

    /// Places a hot curve whose control points are the surface points closest to `spec.points` (§4.2).
    pub fn add_curve(&mut self, spec: &CurveSpec) -> Result<CurveId, EngineError> {
        let curve = self.make_curve(spec)?;
        let id = CurveId(self.new_id());
        self.curves.insert(id, curve);
        Ok(id)
    }

    /// Replaces a hot curve by `spec` (control points re-anchored at the surface points closest to
    /// `spec.points`), keeping its handle and so its place in the order of the tools.
    pub fn replace_curve(&mut self, id: CurveId, spec: &CurveSpec) -> Result<(), EngineError> {
        if !self.curves.contains_key(&id) {
            return Err(EngineError::UnknownTool("hot curve"));
        }
        let curve = self.make_curve(spec)?;
        self.curves.insert(id, curve);
        Ok(())
    }

    fn make_curve(&mut self, spec: &CurveSpec) -> Result<HotCurve, EngineError> {
        spec.check().map_err(|(k, m)| EngineError::Tool { what: k, message: m })?;
        self.sync_model();
        let points = spec.points.iter().map(|p| self.anchor_at(*p)).collect::<Result<Vec<_>, _>>()?;
        let curve = HotCurve {
            points,
            closed: spec.closed,
            smooth: spec.smooth,
            radius: spec.radius,
            kernel: spec.kernel,
            d_t: spec.d_t.clone(),
            d_n: spec.d_n.clone(),
            intensity_along: spec.intensity_along.clone(),
            activation: spec.activation.clone(),
            time_offset: spec.time_offset.clone(),
            pace: spec.pace.clone(),
            normalize: spec.normalize,
        };
        Ok(curve)
    }

    /// The hot spots, in handle order.
    pub fn spots(&self) -> impl Iterator<Item = (SpotId, &HotSpot)> {
        self.spots.iter().map(|(k, v)| (*k, v))
    }

    /// A hot spot, for editing its parameters.
    pub fn spot_mut(&mut self, id: SpotId) -> Result<&mut HotSpot, EngineError> {
        self.spots.get_mut(&id).ok_or(EngineError::UnknownTool("hot spot"))
    }

    /// Moves a hot spot's anchor to the surface point closest to `position` (on the current shape), keeping its
    /// parameters, frame and age.
    pub fn move_spot(&mut self, id: SpotId, position: [f64; 3]) -> Result<(), EngineError> {
        if !position.iter().all(|v| v.is_finite()) {
            return Err(EngineError::Tool { what: "spot: position".into(), message: "must be finite".into() });
        }
        if !self.spots.contains_key(&id) {
            return Err(EngineError::UnknownTool("hot spot"));
        }
        self.sync_model();
        let anchor = self.anchor_at(position)?;
        let x = self.pose();
        let n = anchor.normal(&x, &self.model.topology.faces);
        let s = self.spot_mut(id)?;
        s.anchor = anchor;
        s.frame = growth::transport_frame(s.frame, n);
        Ok(())
    }

    /// Removes a hot spot.
    pub fn remove_spot(&mut self, id: SpotId) -> Result<HotSpot, EngineError> {
        self.spots.remove(&id).ok_or(EngineError::UnknownTool("hot spot"))
    }

    /// The hot curves, in handle order.
    pub fn curves(&self) -> impl Iterator<Item = (CurveId, &HotCurve)> {
        self.curves.iter().map(|(k, v)| (*k, v))
    }

    /// A hot curve, for editing its parameters.
    pub fn curve_mut(&mut self, id: CurveId) -> Result<&mut HotCurve, EngineError> {
        self.curves.get_mut(&id).ok_or(EngineError::UnknownTool("hot curve"))
    }

    /// Removes a hot curve.
    pub fn remove_curve(&mut self, id: CurveId) -> Result<HotCurve, EngineError> {
        self.curves.remove(&id).ok_or(EngineError::UnknownTool("hot curve"))
    }

    /// Current position of a hot spot's anchor.
    pub fn spot_position(&self, id: SpotId) -> Result<[f64; 3], EngineError> {
        let s = self.spots.get(&id).ok_or(EngineError::UnknownTool("hot spot"))?;
        Ok(s.anchor.position(&self.pose(), &self.model.topology.faces))
    }

    /// Current positions of a hot curve's control points.
    pub fn curve_positions(&self, id: CurveId) -> Result<Vec<[f64; 3]>, EngineError> {
        let c = self.curves.get(&id).ok_or(EngineError::UnknownTool("hot curve"))?;
        Ok(c.control_positions(&self.pose(), &self.model.topology.faces))
    }

    /// The current mesh (compact between steps).
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The simulation clock `t`.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the clock (e.g. to a scene's start time) without growing.
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// How many times the self-contact candidate list was rebuilt so far (for the benchmarks: each rebuild is a
    /// broad phase over the whole mesh).
    pub fn contact_rebuilds(&self) -> usize {
        self.scratch.contact.rebuilds()
    }

    /// Why those rebuilds happened, counted by cause (they sum to [`Simulation::contact_rebuilds`]).
    pub fn contact_rebuild_causes(&self) -> crate::contact::RebuildCauses {
        self.scratch.contact.causes
    }

    /// How many of those rebuilds searched the whole surface (rebuilding the outer list of the contact cache);
    /// the others filled the list from it.
    pub fn contact_outer_rebuilds(&self) -> usize {
        self.scratch.contact.outer_rebuilds
    }

    /// Running totals.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The report of the last solve.
    pub fn last_report(&self) -> Option<&Report> {
        self.last_report.as_ref()
    }

    /// The reference state as plain data (rest lengths by edge, rest curvatures by vertex).
    pub fn rest_state(&self) -> RestState {
        RestState {
            rest_len: self.mesh.edge_attr(self.cols.rest_len)[..self.mesh.edge_count()].to_vec(),
            rest_curv: self.mesh.vertex_attr(self.cols.rest_curv)[..self.mesh.vertex_count()].to_vec(),
        }
    }

    /// Mutable access to the rest lengths (indexed by edge index), for tools and tests.
    pub fn rest_len_mut(&mut self) -> &mut [f64] {
        self.mesh.edge_attr_mut(self.cols.rest_len)
    }

    /// The energy model as of the last sync (connectivity, rest triangles and areas).
    pub fn model(&self) -> &EnergyModel {
        &self.model
    }

    /// The pose as a flat `[x0, y0, z0, …]` vector.
    pub fn pose(&self) -> Vec<f64> {
        flat(&self.mesh.positions()[..self.mesh.vertex_count()])
    }

    /// Energy parts at the current pose (pressure as frozen for the last sub-step).
    pub fn energy(&mut self) -> EnergyParts {
        self.sync_model();
        let x = self.pose();
        self.model.evaluate(&x, None, &mut self.scratch)
    }

    fn vertex_normals(&self) -> Vec<[f64; 3]> {
        let n = self.mesh.vertex_count();
        let mut out = vec![DVec3::ZERO; n];
        let pos = self.mesh.positions();
        for f in &self.model.topology.faces {
            let (a, b, c) = (pos[f[0] as usize], pos[f[1] as usize], pos[f[2] as usize]);
            let nf = (b - a).cross(c - a);
            for &v in f {
                out[v as usize] += nf;
            }
        }
        out.into_iter().map(|v| v.normalize_or_zero().to_array()).collect()
    }

    /// Re-reads connectivity (after remeshing) and the rest state from the mesh columns into the model.
    fn sync_model(&mut self) {
        if self.topology_dirty {
            self.mesh.compact();
            self.model.topology = Topology::from_mesh(&self.mesh);
            self.scratch.contact.clear();
            self.topology_dirty = false;
            self.newton_pattern = None;
            let n = self.mesh.vertex_count();
            let mat = &self.mesh.vertex_attr(self.cols.material)[..3 * n];
            let faces = &self.model.topology.faces;
            for s in self.spots.values_mut() {
                s.anchor.relocate(mat, faces);
            }
            for c in self.curves.values_mut() {
                for a in &mut c.points {
                    a.relocate(mat, faces);
                }
            }
        }
        let rest = self.rest_state();
        self.model.stiffness = self.config.material.stiffness();
        self.model.update_rest(&rest);
        self.model.gravity = self.config.gravity;
        let c = &self.config.contact;
        self.model.contact = (!self.obstacles.is_empty() || c.self_contact).then(|| {
            let l = if rest.rest_len.is_empty() {
                0.0
            } else {
                rest.rest_len.iter().sum::<f64>() / rest.rest_len.len() as f64
            };
            let st = &self.model.stiffness;
            ContactModel {
                obstacles: self.obstacles.clone(),
                thickness: c.thickness,
                band: c.band,
                kappa: ContactModel::kappa_for(c, st.lambda, st.mu, l),
                self_contact: c.self_contact,
                max_step_length: c.max_step_edges * l,
                affine_validity: matches!(self.config.solver.method, SolverName::Newton | SolverName::Plbfgs),
            }
        });
        // Painted rigidity (§4.3, the pumpkin's rigid lines) multiplies the stiffnesses; empty when all 1.
        let n = self.mesh.vertex_count();
        let r = &self.mesh.vertex_attr(self.cols.paint.rigidity)[..n];
        self.model.rigidity = if r.iter().all(|&k| k == 1.0) { Vec::new() } else { r.to_vec() };
    }

    fn source_weights(&self) -> Vec<Vec<f64>> {
        let n = self.mesh.vertex_count();
        let mat = self.mesh.vertex_attr(self.cols.material);
        self.config
            .sources
            .iter()
            .map(|s| {
                let prop = match &s.region {
                    growth::Region::Property { name, .. } => {
                        self.cols.props.iter().find(|(p, _)| p == name).map(|(_, a)| self.mesh.vertex_attr(*a))
                    }
                    _ => None,
                };
                (0..n)
                    .map(|v| s.region.weight([mat[3 * v], mat[3 * v + 1], mat[3 * v + 2]], prop.map(|p| p[v])))
                    .collect()
            })
            .collect()
    }

    /// The integrated log-growth field of every tool over `[t1, t2]` at the current geometry (model synced).
    fn growth_field(&self, t1: f64, t2: f64, x: &[f64], normals: &[f64]) -> LogGrowth {
        let n = self.mesh.vertex_count();
        let mut field = LogGrowth::zeros(n);
        let weights = self.source_weights();
        growth::add_sources(&mut field, &self.config.sources, &weights, t1, t2);
        let geo = self.geometry(x, normals);
        let faces = &self.model.topology.faces;
        for s in self.spots.values() {
            s.contribute(&geo, faces, t1, t2, &mut field);
        }
        for c in self.curves.values() {
            c.contribute(&geo, faces, t1, t2, &mut field);
        }
        // The hot surface: each painted vertex grows by its own tensor while (t − t0)·pace < 1 (§4.3).
        let c = &self.cols.paint;
        let (l1, l2, dir) =
            (self.mesh.vertex_attr(c.log_d1), self.mesh.vertex_attr(c.log_d2), self.mesh.vertex_attr(c.dir));
        let (t0, pace) = (self.mesh.vertex_attr(c.t0), self.mesh.vertex_attr(c.pace));
        for v in 0..n {
            if l1[v] == 0.0 && l2[v] == 0.0 {
                continue;
            }
            let j = crate::paint::active_time(t0[v], pace[v], t1, t2);
            if j > 0.0 {
                let d = [dir[3 * v], dir[3 * v + 1], dir[3 * v + 2]];
                field.add_dir(v, j * l1[v], j * l2[v], d, geo.normal(v), geo.frame(v));
            }
        }
        field
    }

    fn geometry<'a>(&'a self, x: &'a [f64], normals: &'a [f64]) -> GrowthGeometry<'a> {
        GrowthGeometry {
            positions: x,
            normals,
            frames: self.mesh.vertex_attr(self.cols.frame),
            edges: &self.model.topology.edges,
        }
    }

    fn flat_normals(&self) -> Vec<f64> {
        self.vertex_normals().into_iter().flatten().collect()
    }

    /// Grows the reference state over `[t1, t2]` with the current geometry and frames, without solving.
    /// Returns the largest `|Δ ln l̄_e|`.
    pub fn grow_rest_state(&mut self, t1: f64, t2: f64) -> f64 {
        self.sync_model();
        let x = self.pose();
        let normals = self.flat_normals();
        let field = self.growth_field(t1, t2, &x, &normals);
        let ne = self.mesh.edge_count();
        let nv = self.mesh.vertex_count();
        let mut rest = self.rest_state();
        let change = growth::apply_field(&self.geometry(&x, &normals), &field, &mut rest.rest_len, &mut rest.rest_curv);
        self.mesh.edge_attr_mut(self.cols.rest_len)[..ne].copy_from_slice(&rest.rest_len);
        self.mesh.vertex_attr_mut(self.cols.rest_curv)[..nv].copy_from_slice(&rest.rest_curv);
        change
    }

    /// A uniform draw in `[0, 1)` from the simulation's seeded generator (SplitMix64).
    fn draw(&mut self) -> f64 {
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The procedural rules at the start of sub-step `[a, b]`: spots whose split window is open split (exactly,
    /// or at random with their rate), each replaced by its children; spots whose leaf rule is due sprout their
    /// hot curve. Spots are visited in handle order, so the draws and the result depend on the seed only.
    fn apply_rules(&mut self, a: f64, b: f64) -> Result<(), EngineError> {
        let ids: Vec<SpotId> = self.spots.keys().copied().collect();
        let mut due = Vec::new();
        for id in ids {
            let (window, rate) = {
                let s = &self.spots[&id];
                (s.split_window(), s.split.as_ref().and_then(|r| r.rate))
            };
            let Some(w) = window else { continue };
            if w > a {
                continue;
            }
            let split = match rate {
                None => true,
                Some(r) => self.draw() < -(-r * (b - a)).exp_m1(),
            };
            if split {
                due.push(id);
            }
        }
        let x = self.pose();
        for id in due {
            let Some(parent) = self.spots.remove(&id) else { continue };
            let children = parent.children(&x, self.material_coords(), &self.model.topology.faces, a);
            for c in children {
                let cid = SpotId(self.new_id());
                self.spots.insert(cid, c);
            }
            self.stats.spot_splits += 1;
        }
        let faces = &self.model.topology.faces;
        let mut leaves = Vec::new();
        for s in self.spots.values_mut() {
            if let Some(rule) = &s.leaf
                && !s.leafed
                && s.generation >= rule.min_generation
                && a >= s.born + rule.age
            {
                let p = s.anchor.position(&x, faces);
                let n = s.anchor.normal(&x, faces);
                leaves.push(rule.curve(p, n, s.frame, a));
                s.leafed = true;
            }
        }
        for spec in leaves {
            self.add_curve(&spec)?;
            self.stats.leaves += 1;
        }
        Ok(())
    }

    /// Advances the clock by one step to `t2`: sub-steps of growth → plasticity → remesh → solve. Runs on a
    /// thread of rayon's pool ([`on_worker`]).
    pub fn step_to(&mut self, t2: f64) -> Result<(), EngineError> {
        on_worker(|| self.step_to_here(t2))
    }

    fn step_to_here(&mut self, t2: f64) -> Result<(), EngineError> {
        let t1 = self.time;
        if t2 <= t1 {
            return Ok(());
        }
        self.sync_model();
        let x = self.pose();
        let normals = self.flat_normals();
        let field = self.growth_field(t1, t2, &x, &normals);
        let max =
            growth::edge_log_change(&self.geometry(&x, &normals), &field).iter().fold(0.0, |m: f64, d| m.max(d.abs()));
        let per = (1.0 + self.config.max_growth_per_substep).ln();
        let n = ((max / per).ceil() as usize).clamp(1, 100_000);
        for k in 0..n {
            let a = t1 + (t2 - t1) * k as f64 / n as f64;
            let b = if k + 1 == n { t2 } else { t1 + (t2 - t1) * (k + 1) as f64 / n as f64 };
            self.substep(a, b)?;
        }
        self.time = t2;
        self.stats.steps += 1;
        Ok(())
    }

    fn substep(&mut self, a: f64, b: f64) -> Result<(), EngineError> {
        let started = Instant::now();
        self.apply_rules(a, b)?;
        self.grow_rest_state(a, b);
        if self.config.plasticity.k > 0.0 {
            let x = self.pose();
            let lengths = self.model.topology.edge_lengths(&x);
            let ne = lengths.len();
            let rest = &mut self.mesh.edge_attr_mut(self.cols.rest_len)[..ne];
            growth::plasticity(self.config.plasticity.alpha, self.config.plasticity.k, &lengths, rest);
        }
        self.stats.growth_s += started.elapsed().as_secs_f64();
        if let Some(opts) = self.config.remesh {
            let started = Instant::now();
            let guarded = self.model.contact.as_ref().is_some_and(|c| c.is_active());
            let before = guarded.then(|| self.mesh.clone());
            let r = remesh(&mut self.mesh, self.cols.rest_len, self.cols.rest_curv, &opts);
            self.record_remesh(r);
            if let Some(before) = before
                && r.changed()
                && !self.contact_intact()
            {
                // Splits lift vertices and flips and collapses move the surface: keep the old mesh rather than a
                // state the solver could not start from (a closed gap) or that passes through itself.
                self.mesh = before;
                self.topology_dirty = true;
                self.stats.remesh_rejected += 1;
            }
            self.stats.remesh_s += started.elapsed().as_secs_f64();
        }
        self.time = b;
        self.solve()?;
        self.transport_frames();
        self.stats.substeps += 1;
        Ok(())
    }

    /// Changes the contact settings from now on (e.g. turns self-contact on mid-run, as the studio's toggle
    /// does).
    ///
    /// # Errors
    /// [`EngineError::Config`] when the options are out of range or the current surface is already closer to an
    /// obstacle or to itself than the new thickness, or passes through itself; the old settings are kept then.
    pub fn set_contact(&mut self, options: ContactOptions) -> Result<(), EngineError> {
        options.check().map_err(|m| EngineError::Config(format!("contact: {m}")))?;
        let old = std::mem::replace(&mut self.config.contact, options);
        self.scratch.contact.clear();
        if !self.contact_intact() {
            self.config.contact = old;
            self.sync_model();
            return Err(EngineError::Config(
                "contact: the surface is already closer to an obstacle or to itself than the contact thickness, or \
                 passes through itself"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Whether the current mesh keeps every contact gap open and (with self-contact) has no intersecting pair of
    /// triangles sharing no vertex.
    fn contact_intact(&mut self) -> bool {
        self.sync_model();
        let x = self.pose();
        let Some(c) = &self.model.contact else { return true };
        let t = &self.model.topology;
        let mut cache = crate::contact::Cache::default();
        if !crate::contact::energy(c, &t.faces, &t.edges, &x, None, &mut cache).is_finite() {
            return false;
        }
        !c.self_contact || crate::contact::intersecting_triangle_pairs(&t.faces, &x).is_empty()
    }

    fn record_remesh(&mut self, r: RemeshReport) {
        if r.changed() {
            self.topology_dirty = true;
        }
        self.stats.splits += r.splits;
        self.stats.collapses += r.collapses;
        self.stats.flips += r.flips;
    }

    /// Runs one remeshing pass now (outside the loop), returning what it did.
    pub fn remesh_now(&mut self, opts: &RemeshOptions) -> RemeshReport {
        let r = remesh(&mut self.mesh, self.cols.rest_len, self.cols.rest_curv, opts);
        self.record_remesh(r);
        self.sync_model();
        r
    }

    /// Solver options for the current model (the force tolerance scales with `Y · l̄_mean`).
    fn solver_options(&self) -> Options {
        let spec = &self.config.solver;
        let y = self.config.material.young * self.config.material.thickness;
        let area: f64 = self.model.rest_faces.iter().map(|r| r.area).sum();
        let method = match spec.method {
            SolverName::Ncg => Method::Ncg,
            SolverName::Lbfgs | SolverName::Newton | SolverName::Plbfgs => Method::Lbfgs,
        };
        let mut o = Options::with_method(method);
        o.line_search = burgeon_solver::LineSearchOptions::for_method(method);
        o.stop.max_iterations = spec.max_iterations;
        o.stop.rel_energy_change = spec.rel_energy_change;
        o.stop.energy_scale = 1e-18 * y * area;
        o.stop.max_force = spec.max_stress * y * self.length_scale;
        o.stop.block_size = 3;
        o.line_search.initial_step = 0.1 * self.length_scale;
        o
    }

    /// The held vertices at time `t`: every vertex whose selection value is ≥ 0.999 (an input vertex, or one
    /// created between two held ones), with its target moved by the attachment's keyframes.
    pub fn held(&self, t: f64) -> Vec<Held> {
        let n = self.mesh.vertex_count();
        let mut out = Vec::new();
        for (spec, (sel, tgt)) in self.config.attachments.iter().zip(&self.cols.attach) {
            let (s, tg) = (self.mesh.vertex_attr(*sel), self.mesh.vertex_attr(*tgt));
            let off = spec.offset(t);
            let c = spec.hold.projector();
            for v in 0..n {
                if s[v] >= 0.999 {
                    let target = [tg[3 * v] + off[0], tg[3 * v + 1] + off[1], tg[3 * v + 2] + off[2]];
                    out.push(Held { vertex: v as u32, c, target, stiffness: spec.stiffness });
                }
            }
        }
        out
    }

    /// Minimises the energy from the current pose (warm start) and stores the result. Runs on a thread of rayon's
    /// pool ([`on_worker`]).
    pub fn solve(&mut self) -> Result<Report, EngineError> {
        on_worker(|| self.solve_here())
    }

    fn solve_here(&mut self) -> Result<Report, EngineError> {
        let started = Instant::now();
        self.sync_model();
        let mut x = self.pose();
        self.check_finite(&x)?;
        // Attachments at the time being solved for; hard holds start on their constraint and never leave it.
        self.model.held = self.held(self.time);
        for h in self.model.held.iter().filter(|h| h.stiffness.is_none()) {
            let i = 3 * h.vertex as usize;
            let p = h.project([x[i], x[i + 1], x[i + 2]]);
            x[i..i + 3].copy_from_slice(&p);
            // The extrapolated start (plbfgs) must not move a held coordinate either.
            for col in [self.cols.displacement, self.cols.displacement_prev] {
                let d = self.mesh.vertex_attr_mut(col);
                let cd = crate::energy::attach::apply_c(&h.c, [d[i], d[i + 1], d[i + 2]]);
                for a in 0..3 {
                    d[i + a] -= cd[a];
                }
            }
        }
        // The strength at the end of the sub-step being solved (`[pressure] activation`).
        let p = self.config.pressure.strength_at(self.time);
        let spec = &self.config.pressure;
        self.model.pressure =
            (p > 0.0).then(|| PressureLoad::compute(&self.model, &x, p, spec.side).with_travel(spec.travel));
        let options = self.solver_options();
        let report = if matches!(self.config.solver.method, SolverName::Newton | SolverName::Plbfgs) {
            self.solve_newton(&mut x, &options)?
        } else {
            let model = &self.model;
            // The energy and the step bound share the contact candidate list.
            let scratch = std::cell::RefCell::new(&mut self.scratch);
            let bound = |x: &[f64], d: &[f64], alpha_first: f64, alpha_max: f64| {
                model_max_step(model, x, d, alpha_first, alpha_max, &mut scratch.borrow_mut().contact)
            };
            minimize_bounded(
                &mut x,
                |x, g| model.evaluate(x, Some(g), &mut scratch.borrow_mut()).total(),
                bound,
                &options,
                &mut self.workspace,
            )
            .map_err(|source| EngineError::Solver { time: self.time, source })?
        };
        let contact = std::mem::take(&mut self.scratch.contact.times);
        self.stats.contact_s += contact.total();
        self.stats.contact.add(&contact);
        self.check_finite(&x)?;
        for (p, c) in self.mesh.positions_mut().iter_mut().zip(x.chunks(3)) {
            *p = DVec3::new(c[0], c[1], c[2]);
        }
        self.stats.iterations_total += report.iterations;
        self.stats.evaluations_total += report.evaluations;
        if !report.reason.is_converged() {
            self.stats.unconverged_solves += 1;
        }
        let slot = match report.reason {
            StopReason::EnergyChange => 0,
            StopReason::MaxForce => 1,
            StopReason::GradientNorm => 2,
            StopReason::IterationCap => 3,
            StopReason::LineSearchFailed => 4,
            StopReason::AlreadyConverged => 5,
        };
        self.stats.stop_reasons[slot] += 1;
        self.stats.solve_s += started.elapsed().as_secs_f64();
        self.last_report = Some(report.clone());
        Ok(report)
    }

    /// [`EngineError::Diverged`] naming the first non-finite position of `x`, rest length or rest curvature.
    fn check_finite(&self, x: &[f64]) -> Result<(), EngineError> {
        let diverged = |what: String| Err(EngineError::Diverged { time: self.time, what });
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return diverged(format!("the position of vertex {}", i / 3));
        }
        let ne = self.mesh.edge_count();
        if let Some(e) = self.mesh.edge_attr(self.cols.rest_len)[..ne].iter().position(|v| !v.is_finite()) {
            return diverged(format!("the rest length of edge {e}"));
        }
        let nv = self.mesh.vertex_count();
        if let Some(v) = self.mesh.vertex_attr(self.cols.rest_curv)[..nv].iter().position(|v| !v.is_finite()) {
            return diverged(format!("the rest curvature of vertex {v}"));
        }
        Ok(())
    }

    /// Moves the start `x` of a `plbfgs` solve to where the equilibrium is expected: growth goes on at a similar
    /// pace, so the equilibrium moves on by about the last solve's displacement `d` (linear extrapolation,
    /// `x + d`) or, with the one before, `d_prev`, as the last three equilibria's parabola would
    /// (`x + 2d − d_prev`: on growth that speeds up, as the compounding of the benchmark sphere's hot region,
    /// 178 iterations over its 20 steps at 10k vertices against 255 for the linear guess alone). Of `x` and the
    /// guesses, the lowest in energy is kept (one evaluation each). With contact a guess is a step like any other,
    /// checked by the continuous collision check: one that would close a gap (or pass through something) is not
    /// taken; a partial one would start the solve pressed into the contact.
    fn extrapolate(&mut self, x: &mut [f64]) {
        let n = x.len();
        let d = &self.mesh.vertex_attr(self.cols.displacement)[..n];
        let mut steps = Vec::with_capacity(2);
        if self.displacements >= 2 {
            let p = &self.mesh.vertex_attr(self.cols.displacement_prev)[..n];
            steps.push(d.iter().zip(p).map(|(d, p)| 2.0 * d - p).collect::<Vec<f64>>());
        }
        steps.push(d.to_vec());
        let mut best = (self.model.evaluate(x, None, &mut self.scratch).total(), None);
        for step in steps {
            if model_max_step(&self.model, x, &step, 1.0, 1.0, &mut self.scratch.contact) < 1.0 {
                continue;
            }
            let guess: Vec<f64> = x.iter().zip(&step).map(|(a, b)| a + b).collect();
            let e = self.model.evaluate(&guess, None, &mut self.scratch).total();
            if e.is_finite() && e < best.0 {
                best = (e, Some(guess));
            }
        }
        if let (_, Some(guess)) = best {
            x.copy_from_slice(&guess);
        }
    }

    /// The second-order solves on the sparse PSD Hessian (`newton_hessian` mode; pattern built once per topology,
    /// symbolic factorization reused while it is unchanged), with the same stopping rules as the first-order
    /// methods:
    ///
    /// * `newton`: projected Newton, a factorization per iteration;
    /// * `plbfgs`: L-BFGS with the factorization as initial inverse Hessian, kept across sub-steps (refreshed after
    ///   [`PLBFGS_REFRESH_EVERY`] iterations or when a step along it fails) with its [`PLBFGS_MEMORY`] correction
    ///   pairs (both dropped when the topology changes), started from the previous
    ///   equilibrium extrapolated by the previous sub-steps' displacements when that lowers the energy
    ///   ([`Simulation::extrapolate`]).
    fn solve_newton(&mut self, x: &mut [f64], options: &Options) -> Result<Report, EngineError> {
        let time = self.time;
        let err = |source| EngineError::Solver { time, source };
        let plbfgs = self.config.solver.method == SolverName::Plbfgs;
        let start = plbfgs.then(|| x.to_vec());
        let (dcol, pcol) = (self.cols.displacement, self.cols.displacement_prev);
        if plbfgs && self.displacements > 0 {
            self.extrapolate(x);
        }
        // The preconditioner needs no exact Hessian: the one-ring pattern (lumped two-ring couplings) factors with
        // far less fill.
        let topology = &self.model.topology;
        let hp = self.newton_pattern.get_or_insert_with(|| {
            if plbfgs { HessianPattern::one_ring(topology) } else { HessianPattern::new(topology) }
        });
        let newton = NewtonOptions { stop: options.stop.clone(), ..NewtonOptions::default() };
        let mode = match self.config.solver.newton_hessian {
            NewtonHessian::GaussNewton => hessian::HessianMode::GaussNewton,
            NewtonHessian::Projected => hessian::HessianMode::Projected,
        };
        let mut objective = NewtonObjective { model: &self.model, scratch: &mut self.scratch, pattern: hp, mode };
        let r = if plbfgs {
            let o = PreconditionedLbfgsOptions {
                newton: NewtonOptions {
                    reuse_factorization_every: PLBFGS_REFRESH_EVERY,
                    regularization_floor: if self.model.held.is_empty() {
                        PLBFGS_FREE_REGULARIZATION_FLOOR
                    } else {
                        newton.regularization_floor
                    },
                    ..newton
                },
                lbfgs_memory: PLBFGS_MEMORY,
                keep_factor: true,
                keep_history: self.config.solver.keep_pairs,
                single_precision_solves: self.config.solver.single_precision,
            };
            minimize_lbfgs_preconditioned(x, &mut objective, hp.sparse(), &o, &mut self.newton_workspace)
        } else {
            minimize_newton(x, &mut objective, hp.sparse(), &newton, &mut self.newton_workspace)
        }
        .map_err(err)?;
        if let Some(start) = start {
            let mut d: Vec<f64> = x.iter().zip(&start).map(|(a, b)| a - b).collect();
            remove_rigid_motion(x, &mut d);
            let last = self.mesh.vertex_attr(dcol)[..d.len()].to_vec();
            self.mesh.vertex_attr_mut(pcol)[..d.len()].copy_from_slice(&last);
            self.mesh.vertex_attr_mut(dcol)[..d.len()].copy_from_slice(&d);
            self.displacements = (self.displacements + 1).min(2);
        }
        // `Report::method` names first-order methods only; the summary takes the solver's name from the scene.
        Ok(Report {
            method: Method::Lbfgs,
            reason: r.reason,
            iterations: r.iterations,
            evaluations: r.evaluations,
            initial_energy: r.initial_energy,
            energy: r.energy,
            max_force: r.max_force,
            gradient_norm: r.gradient_norm,
        })
    }

    fn transport_frames(&mut self) {
        let normals = self.vertex_normals();
        let fr = self.mesh.vertex_attr_mut(self.cols.frame);
        for (v, n) in normals.iter().enumerate() {
            let t = growth::transport_frame([fr[3 * v], fr[3 * v + 1], fr[3 * v + 2]], *n);
            fr[3 * v..3 * v + 3].copy_from_slice(&t);
        }
        let pd = self.mesh.vertex_attr_mut(self.cols.paint.dir);
        for (v, n) in normals.iter().enumerate() {
            let t = growth::transport_frame([pd[3 * v], pd[3 * v + 1], pd[3 * v + 2]], *n);
            pd[3 * v..3 * v + 3].copy_from_slice(&t);
        }
        let x = self.pose();
        for s in self.spots.values_mut() {
            s.transport(&x, &self.model.topology.faces);
        }
    }

    /// Per-vertex output properties at the current state: `growth_rate` (isotropic log rate per unit time just
    /// after `t`, every tool included), `mean_curvature` (H, 0 on the boundary), `voronoi_area` (current mixed area), `membrane_stress`
    /// (rest-area-weighted mean of the faces' `|S|`), `rest_curvature` (κ̄).
    pub fn vertex_properties(&mut self) -> Vec<(&'static str, Vec<f64>)> {
        self.sync_model();
        let x = self.pose();
        let n = self.mesh.vertex_count();
        // Isotropic log rate per unit time just after `t`, from the field over a short window.
        let h = 1e-6 * self.time.abs().max(1.0);
        let normals = self.flat_normals();
        let field = self.growth_field(self.time, self.time + h, &x, &normals);
        let rate: Vec<f64> = (0..n).map(|v| field.log_isotropic(v) / h).collect();
        let (h, area) = bending::curvature_and_area(&self.model, &x, &mut self.scratch.bending);
        let mut stress = vec![0.0; n];
        let mut wsum = vec![0.0; n];
        let (lambda, mu) = (self.model.stiffness.lambda, self.model.stiffness.mu);
        for (f, rest) in self.model.topology.faces.iter().zip(&self.model.rest_faces) {
            let p = |i: usize| {
                let k = 3 * f[i] as usize;
                [x[k], x[k + 1], x[k + 2]]
            };
            let s = membrane::triangle_strain(rest, lambda, mu, p(0), p(1), p(2));
            for &v in f {
                stress[v as usize] += rest.area * s.stress_norm;
                wsum[v as usize] += rest.area;
            }
        }
        for (s, w) in stress.iter_mut().zip(&wsum) {
            if *w > 0.0 {
                *s /= w;
            }
        }
        let rest_curv = self.mesh.vertex_attr(self.cols.rest_curv)[..n].to_vec();
        vec![
            ("growth_rate", rate),
            ("mean_curvature", h),
            ("voronoi_area", area),
            ("membrane_stress", stress),
            ("rest_curvature", rest_curv),
        ]
    }
}

/// Removes from the displacement field `d` (3N) its least-squares rigid part `t + ω × (x_v − c)` about the
/// centroid `c` of the pose `x`: `t` = mean of `d`, `ω` solving `Σ (|r|² I − r rᵀ) ω = Σ r × d` with `r = x_v − c`.
/// A free surface's energy does not see rigid motions, so a solver may leave a tiny one in its step (rounding
/// amplified by the near-null modes of a preconditioner); extrapolated from sub-step to sub-step it would turn the
/// whole surface a little more each time.
fn remove_rigid_motion(x: &[f64], d: &mut [f64]) {
    let n = x.len() / 3;
    if n == 0 {
        return;
    }
    let mut c = [0.0; 3];
    let mut t = [0.0; 3];
    for (p, q) in x.chunks(3).zip(d.chunks(3)) {
        for k in 0..3 {
            c[k] += p[k] / n as f64;
            t[k] += q[k] / n as f64;
        }
    }
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for (p, q) in x.chunks(3).zip(d.chunks(3)) {
        let r = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += if i == j { rr } else { 0.0 } - r[i] * r[j];
            }
        }
        let cr = [r[1] * q[2] - r[2] * q[1], r[2] * q[0] - r[0] * q[2], r[0] * q[1] - r[1] * q[0]];
        for k in 0..3 {
            b[k] += cr[k];
        }
    }
    // ω = A⁻¹ b by Cramer's rule; a degenerate A (all vertices on a line) leaves the rotation in.
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let da = det(&a);
    let scale = a[0][0] + a[1][1] + a[2][2];
    let omega = if da.abs() > 1e-12 * scale * scale * scale {
        std::array::from_fn(|k| {
            let mut m = a;
            for i in 0..3 {
                m[i][k] = b[i];
            }
            det(&m) / da
        })
    } else {
        [0.0; 3]
    };
    for (p, q) in x.chunks(3).zip(d.chunks_mut(3)) {
        let r = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        let w =
            [omega[1] * r[2] - omega[2] * r[1], omega[2] * r[0] - omega[0] * r[2], omega[0] * r[1] - omega[1] * r[0]];
        for k in 0..3 {
            q[k] -= t[k] + w[k];
        }
    }
}

impl Topology {
    /// Reads the connectivity of `mesh`, which must be compact (dense ids, as after `Mesh::compact`).
    pub fn from_mesh(mesh: &Mesh) -> Self {
        let faces: Vec<[u32; 3]> = mesh.faces().map(|f| mesh.face_vertices(f).map(|v| v.index() as u32)).collect();
        let face_edges = mesh
            .faces()
            .map(|f| {
                let fv = mesh.face_vertices(f);
                // Edge opposite corner i joins corners i+1 and i+2.
                [0, 1, 2]
                    .map(|i| mesh.find_edge(fv[(i + 1) % 3], fv[(i + 2) % 3]).map_or(u32::MAX, |e| e.index() as u32))
            })
            .collect();
        let edges = mesh.edges().map(|e| mesh.edge_vertices(e).map(|v| v.index() as u32)).collect();
        let boundary = mesh.vertices().map(|v| mesh.is_boundary_vertex(v)).collect();
        let mut t = Self {
            vertex_count: mesh.vertex_count(),
            edge_count: mesh.edge_count(),
            faces,
            face_edges,
            edges,
            boundary,
            ..Self::default()
        };
        t.rebuild_incidence();
        t
    }
}

/// The energy model as a second-order objective for the Newton solver.
struct NewtonObjective<'a> {
    model: &'a EnergyModel,
    scratch: &'a mut Scratch,
    pattern: &'a HessianPattern,
    mode: hessian::HessianMode,
}

impl SecondOrderObjective for NewtonObjective<'_> {
    fn energy_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        self.model.evaluate(x, Some(grad), self.scratch).total()
    }

    fn hessian(&mut self, x: &[f64], values: &mut [f64]) {
        hessian::assemble_mode_cached(self.model, x, self.mode, self.pattern, values, &mut self.scratch.contact);
    }

    fn max_step(&mut self, x: &[f64], d: &[f64], alpha_first: f64, alpha_max: f64) -> f64 {
        model_max_step(self.model, x, d, alpha_first, alpha_max, &mut self.scratch.contact)
    }
}

/// The contact's continuous collision check ([`crate::contact::max_step`], on the candidate list the energy
/// evaluations share), `alpha_max` without contact; `alpha_first` is the line search's first trial.
fn model_max_step(
    model: &EnergyModel,
    x: &[f64],
    d: &[f64],
    alpha_first: f64,
    alpha_max: f64,
    cache: &mut crate::contact::Cache,
) -> f64 {
    let (faces, edges) = (&model.topology.faces, &model.topology.edges);
    match model.contact.as_ref().filter(|c| c.is_active()) {
        Some(c) => crate::contact::max_step(c, faces, edges, x, d, alpha_first, alpha_max, cache),
        None => alpha_max,
    }
}

fn name_tool(e: EngineError, who: &str) -> EngineError {
    match e {
        EngineError::Tool { what, message } => EngineError::Tool { what: format!("{who}: {what}"), message },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::{on_worker, remove_rigid_motion};

    #[test]
    fn on_worker_moves_to_a_pool_thread_and_stays_on_a_callers_worker() {
        // The test harness's thread is no worker: the work moves to one of the global pool's.
        assert_eq!(rayon::current_thread_index(), None);
        assert!(on_worker(rayon::current_thread_index).is_some());
        // Already on a worker (the studio's pool, a test's `install`): the same thread, in that pool.
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
        let (outer, inner) = pool.install(|| (std::thread::current().id(), on_worker(|| std::thread::current().id())));
        assert_eq!(outer, inner);
        // A panic inside reaches the caller.
        let caught = std::panic::catch_unwind(|| on_worker(|| panic!("inside")));
        assert!(caught.is_err());
    }

    #[test]
    fn rigid_part_of_a_displacement_is_removed() {
        let x: Vec<f64> = (0..30).map(|i| ((i * 37 % 11) as f64 * 0.3).sin() + (i / 3) as f64 * 0.1).collect();
        // A rigid motion (translation + infinitesimal rotation about an arbitrary point) plus a deformation.
        let (t, w, c) = ([0.3, -0.2, 0.5], [0.02, -0.05, 0.07], [0.4, 0.1, -0.3]);
        let deform: Vec<f64> = x.iter().enumerate().map(|(i, v)| 0.01 * v * v * (1.0 + (i % 3) as f64)).collect();
        let mut rigid_only = Vec::new();
        for p in x.chunks(3) {
            let r = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
            rigid_only.extend([
                t[0] + w[1] * r[2] - w[2] * r[1],
                t[1] + w[2] * r[0] - w[0] * r[2],
                t[2] + w[0] * r[1] - w[1] * r[0],
            ]);
        }
        let mut d = rigid_only.clone();
        remove_rigid_motion(&x, &mut d);
        assert!(d.iter().all(|v| v.abs() < 1e-14), "a rigid motion must vanish: {d:?}");
        let mut d: Vec<f64> = rigid_only.iter().zip(&deform).map(|(a, b)| a + b).collect();
        let mut d0 = deform.clone();
        remove_rigid_motion(&x, &mut d);
        remove_rigid_motion(&x, &mut d0);
        for (a, b) in d.iter().zip(&d0) {
            assert!((a - b).abs() < 1e-14, "the deformation must be kept: {a} vs {b}");
        }
        assert!(d0.iter().any(|v| v.abs() > 1e-4), "the deformation is not rigid");
    }
}
