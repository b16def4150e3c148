//! The simulation loop: clock, sub-stepping, growth → plasticity → remesh → solve, warm-started.
//!
//! The mesh is the owner of all per-element data; the reference state lives in its columns (`rest_len` as a
//! `Metric` edge column, `rest_curv`, material coordinates and tangent frames as vertex columns), so it survives
//! every split, flip and collapse. Before each solve the columns are read into a plain [`EnergyModel`].
//!
//! **Sub-stepping** (§4.3 asks that huge growth stay stable): a step `[t1, t2]` is cut into `n` equal sub-steps
//! with `n = ⌈max_e |Δ ln l̄_e| / ln(1 + max_growth_per_substep)⌉`, so no rest length changes by more than the
//! set fraction between two equilibria; each sub-step is warm-started from the previous equilibrium.

use std::time::Instant;

use burgeon_mesh::{DVec3, EdgeAttr, EdgeTransfer, Mesh, VertexAttr, VertexTransfer};
use burgeon_solver::{
    Method, NewtonOptions, NewtonWorkspace, Options, PreconditionedLbfgsOptions, Report, SecondOrderObjective,
    StopReason, Workspace, minimize, minimize_lbfgs_preconditioned, minimize_newton,
};

use crate::energy::hessian::{self, HessianPattern};

use crate::energy::pressure::PressureLoad;
use crate::energy::{EnergyModel, EnergyParts, RestState, Scratch, Topology, bending, membrane};
use crate::growth::{self, GrowthInputs, GrowthSource};
use crate::material::Material;
use crate::remesh::{RemeshOptions, RemeshReport, remesh};
use crate::scene::{NewtonHessian, PlasticitySpec, PressureSpec, SolverName, SolverSpec};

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
    /// A per-vertex property named by a growth region is missing.
    #[error("growth region uses vertex property `{0}`, which the input mesh does not have")]
    MissingProperty(String),
}

/// Everything that drives a simulation apart from the mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Elastic constants.
    pub material: Material,
    /// Growth sources.
    pub sources: Vec<GrowthSource>,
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
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            material: Material::default(),
            sources: Vec::new(),
            pressure: PressureSpec::default(),
            plasticity: PlasticitySpec::default(),
            solver: SolverSpec::default(),
            remesh: None,
            max_growth_per_substep: 0.02,
            frame_axis: [1.0, 0.0, 0.0],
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
    /// Seconds in the solver.
    pub solve_s: f64,
    /// Seconds remeshing.
    pub remesh_s: f64,
    /// Seconds applying growth and plasticity.
    pub growth_s: f64,
}

/// Handles of the mesh columns that hold the reference state and growth data.
#[derive(Clone, Debug)]
struct Columns {
    rest_len: EdgeAttr,
    rest_curv: VertexAttr,
    material: VertexAttr,
    frame: VertexAttr,
    displacement: VertexAttr,
    props: Vec<(String, VertexAttr)>,
}

/// A growing surface.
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
    /// Whether [`DISPLACEMENT`] holds the displacement of a `plbfgs` solve.
    has_displacement: bool,
    stats: Stats,
    last_report: Option<Report>,
    /// Mean edge length of the start, the force scale's length.
    length_scale: f64,
}

/// Iterations a `plbfgs` factorization serves (over all the sub-steps that reuse it) before it is refreshed at
/// the current pose.
/// (Measured on `examples/bench/hotspot-10k.toml`: 40 beat 80 and 200, where the stale factor made the line
/// searches backtrack.)
pub const PLBFGS_REFRESH_EVERY: usize = 40;

/// L-BFGS correction pairs of `plbfgs` (16 measured a little faster than 4, 8 and 30 on the benchmark scene).
pub const PLBFGS_MEMORY: usize = 16;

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

fn flat(p: &[DVec3]) -> Vec<f64> {
    p.iter().flat_map(|v| [v.x, v.y, v.z]).collect()
}

impl Simulation {
    /// Starts a simulation on `mesh` (which must be compact, as `Mesh::from_triangles` returns it) with extra
    /// per-vertex properties (e.g. read from a PLY file). The reference state is initialised from the input so
    /// the start is stress-free: `l̄_e` = current lengths, `κ̄_v` = current mean curvature.
    pub fn new(mut mesh: Mesh, properties: Vec<(String, Vec<f64>)>, config: SimConfig) -> Result<Self, EngineError> {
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
        let displacement = mesh.add_vertex_attr(DISPLACEMENT, 3, VertexTransfer::Interpolate, &[0.0; 3]);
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
        let x = flat(&mesh.positions()[..n]);
        let topology = Topology::from_mesh(&mesh);
        let lengths = topology.edge_lengths(&x);
        let length_scale = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
        mesh.edge_attr_mut(rest_len)[..lengths.len()].copy_from_slice(&lengths);
        let mut sim = Self {
            cols: Columns { rest_len, rest_curv, material, frame, displacement, props },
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
            has_displacement: false,
            stats: Stats::default(),
            last_report: None,
            length_scale,
            mesh,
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
        }
        sim.sync_model();
        Ok(sim)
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
            self.topology_dirty = false;
            self.newton_pattern = None;
        }
        let rest = self.rest_state();
        self.model.stiffness = self.config.material.stiffness();
        self.model.update_rest(&rest);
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

    fn edge_rates(&self, weights: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let x = self.pose();
        let normals: Vec<f64> = self.vertex_normals().into_iter().flatten().collect();
        let inputs = GrowthInputs {
            positions: &x,
            normals: &normals,
            frames: self.mesh.vertex_attr(self.cols.frame),
            edges: &self.model.topology.edges,
            weights,
        };
        growth::edge_log_rates(&inputs, &self.config.sources)
    }

    /// Grows the reference state over `[t1, t2]` with the current geometry and frames, without solving.
    /// Returns the largest `|Δ ln l̄_e|`.
    pub fn grow_rest_state(&mut self, t1: f64, t2: f64) -> f64 {
        self.sync_model();
        let weights = self.source_weights();
        let rates = self.edge_rates(&weights);
        let ne = self.mesh.edge_count();
        let nv = self.mesh.vertex_count();
        let mut rest = self.rest_state();
        let change =
            growth::apply(&rates, &self.config.sources, &weights, t1, t2, &mut rest.rest_len, &mut rest.rest_curv);
        self.mesh.edge_attr_mut(self.cols.rest_len)[..ne].copy_from_slice(&rest.rest_len);
        self.mesh.vertex_attr_mut(self.cols.rest_curv)[..nv].copy_from_slice(&rest.rest_curv);
        change
    }

    /// Advances the clock by one step to `t2`: sub-steps of growth → plasticity → remesh → solve.
    pub fn step_to(&mut self, t2: f64) -> Result<(), EngineError> {
        let t1 = self.time;
        if t2 <= t1 {
            return Ok(());
        }
        self.sync_model();
        let weights = self.source_weights();
        let rates = self.edge_rates(&weights);
        let max = growth::max_log_change(&rates, &self.config.sources, t1, t2);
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
            let r = remesh(&mut self.mesh, self.cols.rest_len, self.cols.rest_curv, &opts);
            self.record_remesh(r);
            self.stats.remesh_s += started.elapsed().as_secs_f64();
        }
        self.solve()?;
        self.transport_frames();
        self.time = b;
        self.stats.substeps += 1;
        Ok(())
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

    /// Minimises the energy from the current pose (warm start) and stores the result.
    pub fn solve(&mut self) -> Result<Report, EngineError> {
        let started = Instant::now();
        self.sync_model();
        let mut x = self.pose();
        self.model.pressure = (self.config.pressure.strength > 0.0)
            .then(|| PressureLoad::compute(&self.model, &x, self.config.pressure.strength, self.config.pressure.side));
        let options = self.solver_options();
        let report = if matches!(self.config.solver.method, SolverName::Newton | SolverName::Plbfgs) {
            self.solve_newton(&mut x, &options)?
        } else {
            let model = &self.model;
            let scratch = &mut self.scratch;
            minimize(&mut x, |x, g| model.evaluate(x, Some(g), scratch).total(), &options, &mut self.workspace)
                .map_err(|source| EngineError::Solver { time: self.time, source })?
        };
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

    /// The second-order solves on the sparse PSD Hessian (`newton_hessian` mode; pattern built once per topology,
    /// symbolic factorization reused while it is unchanged), with the same stopping rules as the first-order
    /// methods:
    ///
    /// * `newton`: projected Newton, a factorization per iteration;
    /// * `plbfgs`: L-BFGS with the factorization as initial inverse Hessian, kept across sub-steps (refreshed after
    ///   [`PLBFGS_REFRESH_EVERY`] iterations or when a step along it fails), started from the previous
    ///   equilibrium extrapolated by the previous sub-step's displacement when that lowers the energy.
    fn solve_newton(&mut self, x: &mut [f64], options: &Options) -> Result<Report, EngineError> {
        let time = self.time;
        let err = |source| EngineError::Solver { time, source };
        let plbfgs = self.config.solver.method == SolverName::Plbfgs;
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
        let start = plbfgs.then(|| x.to_vec());
        let dcol = self.cols.displacement;
        let d_prev = (plbfgs && self.has_displacement).then(|| self.mesh.vertex_attr(dcol)[..x.len()].to_vec());
        if let Some(d) = d_prev {
            // Growth goes on at a similar rate, so the equilibrium moves on by about the same displacement; keep
            // the guess only if it is lower in energy (one evaluation).
            let mut g = vec![0.0; x.len()];
            let guess: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + b).collect();
            let e0 = self.model.evaluate(x, Some(&mut g), &mut self.scratch).total();
            let e1 = self.model.evaluate(&guess, Some(&mut g), &mut self.scratch).total();
            if e1.is_finite() && e1 < e0 {
                x.copy_from_slice(&guess);
            }
        }
        let mut objective = NewtonObjective { model: &self.model, scratch: &mut self.scratch, pattern: hp, mode };
        let r = if plbfgs {
            let o = PreconditionedLbfgsOptions {
                newton: NewtonOptions { reuse_factorization_every: PLBFGS_REFRESH_EVERY, ..newton },
                lbfgs_memory: PLBFGS_MEMORY,
                keep_factor: true,
            };
            minimize_lbfgs_preconditioned(x, &mut objective, hp.sparse(), &o, &mut self.newton_workspace)
        } else {
            minimize_newton(x, &mut objective, hp.sparse(), &newton, &mut self.newton_workspace)
        }
        .map_err(err)?;
        if let Some(start) = start {
            let mut d: Vec<f64> = x.iter().zip(&start).map(|(a, b)| a - b).collect();
            remove_rigid_motion(x, &mut d);
            self.mesh.vertex_attr_mut(dcol)[..d.len()].copy_from_slice(&d);
            self.has_displacement = true;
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
    }

    /// Per-vertex output properties at the current state: `growth_rate` (isotropic log rate per unit time at
    /// `t`), `mean_curvature` (H, 0 on the boundary), `voronoi_area` (current mixed area), `membrane_stress`
    /// (rest-area-weighted mean of the faces' `|S|`), `rest_curvature` (κ̄).
    pub fn vertex_properties(&mut self) -> Vec<(&'static str, Vec<f64>)> {
        self.sync_model();
        let x = self.pose();
        let n = self.mesh.vertex_count();
        let weights = self.source_weights();
        let rate = growth::vertex_growth_rate(&self.config.sources, &weights, self.time, n);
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
        hessian::assemble_mode(self.model, x, self.mode, self.pattern, values);
    }
}

#[cfg(test)]
mod tests {
    use super::remove_rigid_motion;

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
