//! Scene files (TOML): what to grow, how, for how long, and what to write.
//!
//! Parsing is strict: unknown keys are rejected, and every error names the key and the line. A parsed
//! [`Scene`] is checked by [`Scene::check`] (ranges, files) before any work starts, so a bad scene exits before
//! a single output file is created.
//!
//! ```toml
//! [shape]                      # built-in (icosphere, disk, sheet, triangle, cylinder) or kind = "file"
//! kind = "icosphere"
//! radius = 1.0
//! subdivisions = 4
//!
//! [material]                   # E, ν, thickness h (sets the bending/membrane ratio)
//! young = 1000.0
//! poisson = 0.3
//! thickness = 0.01
//!
//! [[growth]]                   # any number of growth sources; they compose by adding log-rates
//! region = { kind = "sphere", center = [0.0, 1.0, 0.0], radius = 0.4 }
//! d1 = 1.2                     # length stretch per unit time along the first direction
//! d2 = 1.2
//! angle_deg = 0.0              # θ, from the tangent frame axis
//! activation = { kind = "constant", start = 0.0, duration = 2.0 }
//!
//! [[spot]]                     # hot spots (§4.1), anchored at the surface point closest to `position`
//! position = [0.0, 1.0, 0.0]
//! radius = 0.3
//! rate = 1.2                   # or d1, d2, angle_deg (from the spot's frame), twist_deg per time unit
//! kernel = "smoothstep"        # constant, smoothstep, gaussian
//! split = { time = 1.5, count = 3 }
//!
//! [[curve]]                    # hot curves (§4.2) through surface-anchored control points
//! points = [[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]
//! radius = 0.1
//! d_t = 1.0                    # tangential, one value or one per point
//! d_n = 1.3                    # across the curve
//! normalize = 1.0              # §4.2's D_T = 1 + λ (D_N − 1) r_e γ (absent: off)
//!
//! [[attach]]                   # attachments (§2): hold vertices to a point, line or plane
//! select = { kind = "boundary" }   # or { kind = "region", region = {...} } | { kind = "vertices", indices = [...] }
//! hold = { kind = "plane", normal = [0.0, 1.0, 0.0] }   # or "point" (default) | { kind = "line", direction }
//! stiffness = 100.0            # absent: hard (exact)
//! motion = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.2, 0.0]]   # [t, dx, dy, dz] keyframes of the targets
//!
//! [[paint]]                    # brush strokes (§4.3): samples on the start shape, radius, values
//! samples = [[-0.5, 1.0, 0.0], [0.5, 1.0, 0.0]]
//! radius = 0.2
//! values = { d1 = 1.3, d2 = 1.1 }
//! orient = true                # d1 along the stroke's motion
//!
//! [[texture]]                  # expansion textures (§4.3), projected on the start shape
//! path = "leaf.png"
//! projection = { kind = "planar", origin = [-1.0, 0.0, -1.0], u_axis = [2.0, 0.0, 0.0], v_axis = [0.0, 0.0, 2.0] }
//! maps = [{ channel = "r", target = "d1", min = 1.0, max = 1.5 }]
//!
//! [[interpolate]]              # Laplace-interpolate the painted values over a region's unpainted vertices
//! region = { kind = "sphere", center = [0.0, 0.0, 0.0], radius = 0.8 }
//!
//! [gravity]                    # a load ∝ rest area: acceleration (default [0, -9.81, 0]) and areal_density
//! acceleration = [0.0, -9.81, 0.0]
//!
//! [[obstacle]]                 # static solids: plane (point, normal), sphere, box (center, half_extents,
//! kind = "box"                 # rotation_deg), capsule (a, b, radius), mesh (path, scale, offset)
//! center = [0.0, -0.5, 0.0]
//! half_extents = [0.5, 0.5, 0.5]
//!
//! [contact]                    # thickness ξ, barrier band ŝ, stiffness multiplier, self-contact on/off
//! thickness = 0.005
//! self = true
//!
//! [time]
//! end = 2.0
//! dt = 0.1
//! frame_interval = 0.5
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::energy::pressure::Side;
use crate::growth::{Activation, GrowthSource, Region, Tensor};
use crate::material::Material;
use crate::paint::Stroke;
use crate::texture::{ChannelMap, Projection};
use crate::tools::{CurveSpec, SpotSpec};

/// A whole scene file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The starting surface.
    pub shape: ShapeSpec,
    /// Set-up of the start state (perturbation, tangent frames).
    #[serde(default)]
    pub initial: InitialSpec,
    /// Elastic constants.
    #[serde(default)]
    pub material: Material,
    /// Growth sources.
    #[serde(default)]
    pub growth: Vec<GrowthSpec>,
    /// Hot spots (§4.1), `[[spot]]` tables.
    #[serde(default)]
    pub spot: Vec<SpotSpec>,
    /// Hot curves (§4.2), `[[curve]]` tables.
    #[serde(default)]
    pub curve: Vec<CurveSpec>,
    /// Attachments (§2), `[[attach]]` tables: held vertices.
    #[serde(default)]
    pub attach: Vec<crate::attachments::AttachmentSpec>,
    /// Expansion textures projected onto the start shape (§4.3), `[[texture]]` tables; applied first.
    #[serde(default)]
    pub texture: Vec<TextureSpec>,
    /// Brush strokes on the start shape (§4.3), `[[paint]]` tables; applied after the textures, in order.
    #[serde(default)]
    pub paint: Vec<Stroke>,
    /// Laplace interpolations of the painted values (§4.3), `[[interpolate]]` tables; applied last, in order.
    #[serde(default)]
    pub interpolate: Vec<InterpolateSpec>,
    /// Edits made while the surface grows (the studio's, §4's "grow while you paint"), `[[event]]` tables: each
    /// is applied by a batch run after the first step that reaches its time, in file order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub event: Vec<EventSpec>,
    /// Gravity, `[gravity]`: absent, off.
    #[serde(default)]
    pub gravity: Option<GravitySpec>,
    /// Static obstacles (§2 "static collisions"), `[[obstacle]]` tables.
    #[serde(default)]
    pub obstacle: Vec<crate::contact::ObstacleShape>,
    /// Contact thickness, barrier and self-contact, `[contact]`.
    #[serde(default)]
    pub contact: crate::contact::ContactOptions,
    /// The pressure (normal-stress) term.
    #[serde(default)]
    pub pressure: PressureSpec,
    /// Plasticity (§3.1).
    #[serde(default)]
    pub plasticity: PlasticitySpec,
    /// Solver choice and stopping rules (§3.3).
    #[serde(default)]
    pub solver: SolverSpec,
    /// Remeshing bounds.
    #[serde(default)]
    pub remesh: RemeshSpec,
    /// Time span and stepping.
    pub time: TimeSpec,
    /// What to write.
    #[serde(default)]
    pub output: OutputSpec,
    /// Images drawn by `burgeon run --render`, `[render]` (plain data: the engine draws nothing).
    #[serde(default)]
    pub render: RenderSpec,
}

/// Gravity, `[gravity]` (see [`crate::energy::Gravity`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravitySpec {
    /// Acceleration vector. Default `[0, −9.81, 0]`.
    #[serde(default = "GravitySpec::default_acceleration")]
    pub acceleration: [f64; 3],
    /// Mass per unit rest area. Default `1`.
    #[serde(default = "GravitySpec::default_density")]
    pub areal_density: f64,
}

impl GravitySpec {
    fn default_acceleration() -> [f64; 3] {
        [0.0, -9.81, 0.0]
    }

    fn default_density() -> f64 {
        1.0
    }
}

/// Kind of starting surface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// Icosahedron subdivided `subdivisions` times (10·4^s + 2 vertices), projected to a sphere of `radius`.
    Icosphere,
    /// Flat disk of `radius` in the XZ plane with `rings` concentric rings.
    Disk,
    /// Rectangular sheet `width × depth` in the XZ plane with `nx × nz` cells.
    Sheet,
    /// Equilateral triangle of `side` in the XZ plane, `subdivisions` per side.
    Triangle,
    /// Open cylinder of `radius` and `height` along +Y, `around` vertices per row, `along` rows.
    Cylinder,
    /// A mesh file (`path`, OBJ or PLY, relative to the scene file), scaled by `scale`.
    File,
}

impl ShapeKind {
    fn name(self) -> &'static str {
        match self {
            ShapeKind::Icosphere => "icosphere",
            ShapeKind::Disk => "disk",
            ShapeKind::Sheet => "sheet",
            ShapeKind::Triangle => "triangle",
            ShapeKind::Cylinder => "cylinder",
            ShapeKind::File => "file",
        }
    }

    /// The keys this kind needs (all of them) and accepts.
    fn keys(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            ShapeKind::Icosphere => (&["radius", "subdivisions"], &[]),
            ShapeKind::Disk => (&["radius", "rings"], &[]),
            ShapeKind::Sheet => (&["width", "depth", "nx", "nz"], &[]),
            ShapeKind::Triangle => (&["side", "subdivisions"], &[]),
            ShapeKind::Cylinder => (&["radius", "height", "around", "along"], &[]),
            ShapeKind::File => (&["path"], &["scale"]),
        }
    }
}

/// The starting surface: `kind` and the parameters that kind takes (a flat table, so every error points at the
/// exact key; keys that do not apply to the kind are rejected by [`Scene::check`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// Which surface.
    pub kind: Option<ShapeKind>,
    /// Radius (icosphere, disk, cylinder).
    pub radius: Option<f64>,
    /// Subdivision level (icosphere: 0–8; triangle: per side).
    pub subdivisions: Option<u32>,
    /// Rings (disk).
    pub rings: Option<u32>,
    /// Size along X (sheet).
    pub width: Option<f64>,
    /// Size along Z (sheet).
    pub depth: Option<f64>,
    /// Cells along X (sheet).
    pub nx: Option<u32>,
    /// Cells along Z (sheet).
    pub nz: Option<u32>,
    /// Side length (triangle).
    pub side: Option<f64>,
    /// Height (cylinder).
    pub height: Option<f64>,
    /// Vertices around (cylinder).
    pub around: Option<u32>,
    /// Rows along the axis (cylinder).
    pub along: Option<u32>,
    /// Mesh file (file).
    pub path: Option<PathBuf>,
    /// Uniform scale on load (file), default 1.
    pub scale: Option<f64>,
}

impl ShapeSpec {
    fn present(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let opts: [(&'static str, bool); 13] = [
            ("radius", self.radius.is_some()),
            ("subdivisions", self.subdivisions.is_some()),
            ("rings", self.rings.is_some()),
            ("width", self.width.is_some()),
            ("depth", self.depth.is_some()),
            ("nx", self.nx.is_some()),
            ("nz", self.nz.is_some()),
            ("side", self.side.is_some()),
            ("height", self.height.is_some()),
            ("around", self.around.is_some()),
            ("along", self.along.is_some()),
            ("path", self.path.is_some()),
            ("scale", self.scale.is_some()),
        ];
        for (k, p) in opts {
            if p {
                v.push(k);
            }
        }
        v
    }
}

/// Start-state options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSpec {
    /// Amplitude of a seeded random displacement along the normals, in units of the mean edge length (default
    /// 0). A perfectly symmetric start stays on an unstable equilibrium; a tiny perturbation lets it buckle.
    pub perturb: f64,
    /// Seed of every random choice in the scene (default 1).
    pub seed: u64,
    /// Axis projected on the tangent planes to make the initial frames `t1` (default `[1, 0, 0]`).
    pub frame_axis: [f64; 3],
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self { perturb: 0.0, seed: 1, frame_axis: [1.0, 0.0, 0.0] }
    }
}

/// One growth source of the scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrowthSpec {
    /// Where it acts (default everywhere).
    #[serde(default = "everywhere")]
    pub region: Region,
    /// Isotropic shortcut: `d1 = d2 = rate`.
    #[serde(default)]
    pub rate: Option<f64>,
    /// Stretch per unit time along the first principal direction.
    #[serde(default)]
    pub d1: Option<f64>,
    /// Stretch per unit time along the second principal direction (default `d1`).
    #[serde(default)]
    pub d2: Option<f64>,
    /// Angle θ of the first principal direction from the frame axis, degrees (default 0).
    #[serde(default)]
    pub angle_deg: f64,
    /// When it acts (default: constant 1 forever).
    #[serde(default)]
    pub activation: Activation,
}

/// An expansion texture (§4.3): a PNG file projected onto the start shape through a temporary
/// parameterisation, its channels mapped to painted parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextureSpec {
    /// PNG file, relative to the scene file.
    pub path: PathBuf,
    /// How material points map to image coordinates.
    pub projection: Projection,
    /// Channel → parameter maps (at least one).
    pub maps: Vec<ChannelMap>,
    /// Only the vertices in this region (material coordinates; default everywhere).
    #[serde(default)]
    pub region: Option<Region>,
}

/// An edit made at a time after the start (`[[event]]`): what the studio records when the user edits a tool
/// while the surface grows, so that a batch run replays it at the same moment.
///
/// ```toml
/// [[event]]
/// at = 0.5                     # applied after the first step that reaches t = 0.5
/// action = { kind = "add_spot", spot = { position = [0.0, 1.0, 0.0], radius = 0.3, rate = 1.2 } }
/// ```
///
/// Tools are named by their handle `id`: tools are numbered from 0 in the order they are created — the
/// `[[spot]]` tables, then the `[[curve]]` tables, then split children, leaf curves and the tools added by events,
/// as they appear while growing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// Simulation time of the edit (after `time.start`, not after `time.end`; non-decreasing in file order).
    pub at: f64,
    /// The edit.
    pub action: EventAction,
}

/// What an [`EventSpec`] does (`kind = …`), applied by [`crate::run::apply_event`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EventAction {
    /// Places a hot spot at the surface point closest to `spot.position` on the shape of that moment.
    AddSpot {
        /// The spot.
        spot: SpotSpec,
    },
    /// Moves a hot spot's anchor to the surface point closest to `position` (parameters, frame and age kept).
    MoveSpot {
        /// Handle.
        id: u32,
        /// New position.
        position: [f64; 3],
    },
    /// Replaces a hot spot's parameters (tensor, radius, kernel, activation, twist, rules); its anchor and frame
    /// stay (`spot.position` and `spot.frame_axis` are ignored).
    EditSpot {
        /// Handle.
        id: u32,
        /// New parameters.
        spot: SpotSpec,
    },
    /// Removes a hot spot.
    RemoveSpot {
        /// Handle.
        id: u32,
    },
    /// Places a hot curve through the surface points closest to `curve.points`.
    AddCurve {
        /// The curve.
        curve: CurveSpec,
    },
    /// Replaces a hot curve (control points re-anchored, same handle).
    EditCurve {
        /// Handle.
        id: u32,
        /// The new curve.
        curve: CurveSpec,
    },
    /// Removes a hot curve.
    RemoveCurve {
        /// Handle.
        id: u32,
    },
    /// A brush stroke (§4.3) on the shape of that moment: growth, rigidity or eraser.
    Paint {
        /// The stroke.
        stroke: Stroke,
    },
    /// Laplace-interpolates the painted values over a region's unpainted vertices (§4.3).
    Interpolate {
        /// The region (material coordinates; absent: everywhere).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        region: Option<Region>,
    },
}

impl EventAction {
    /// Checks the values; errors are `(key, message)` relative to the event's `action` table.
    pub fn check(&self) -> Result<(), (String, String)> {
        let prefix = |k: &str, (key, m): (String, String)| (format!("{k}.{key}"), m);
        match self {
            Self::AddSpot { spot } | Self::EditSpot { spot, .. } => spot.check().map_err(|e| prefix("spot", e)),
            Self::AddCurve { curve } | Self::EditCurve { curve, .. } => curve.check().map_err(|e| prefix("curve", e)),
            Self::MoveSpot { position, .. } => {
                if position.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(("position".into(), "must be finite".into()))
                }
            }
            Self::Paint { stroke } => stroke.check().map_err(|m| ("stroke".into(), m)),
            Self::RemoveSpot { .. } | Self::RemoveCurve { .. } | Self::Interpolate { .. } => Ok(()),
        }
    }
}

/// A Laplace interpolation of the painted values over the unpainted vertices of a region (§4.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterpolateSpec {
    /// The region (material coordinates; default everywhere).
    #[serde(default)]
    pub region: Option<Region>,
}

fn everywhere() -> Region {
    Region::Everywhere
}

/// Pressure term options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PressureSpec {
    /// Dimensionless strength `p` (default 0: off).
    pub strength: f64,
    /// Preferred side (default outward).
    pub side: Side,
    /// How the strength varies in time: the load of a sub-step ending at `t` uses `p · I(t)`, with `I` the same
    /// activation curves as the growth tools (constant with start and duration, decay, keyframes; default 1 for
    /// ever). For example a stem grown under pressure and a blade grown without it:
    /// `activation = { kind = "constant", start = 0.0, duration = 1.5 }`. `I(t)` must stay ≥ 0.
    pub activation: Activation,
    /// Saturating travel length `L` (scene units, > 0; default none: the paper's linear load): within a sub-step
    /// a vertex's push fades once it has moved about `L` along it, so one sub-step cannot fold a free sheet over
    /// itself ([`crate::energy::pressure`] gives the formula). For example `travel = 0.01`, about a fifth of an
    /// edge of a 40 × 40 sheet of width 2.
    pub travel: Option<f64>,
}

impl Default for PressureSpec {
    fn default() -> Self {
        Self { strength: 0.0, side: Side::Outward, activation: Activation::default(), travel: None }
    }
}

impl PressureSpec {
    /// The strength `p · I(t)` at time `t`.
    pub fn strength_at(&self, t: f64) -> f64 {
        self.strength * self.activation.intensity(t)
    }
}

/// Plasticity options (§3.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlasticitySpec {
    /// Threshold `α_plast` on `|l̄_e / l_e − 1|` (default 0.05).
    pub alpha: f64,
    /// Relaxation rate `k_plast` in `[0, 1]` per sub-step (default 0: off).
    pub k: f64,
}

impl Default for PlasticitySpec {
    fn default() -> Self {
        Self { alpha: 0.05, k: 0.0 }
    }
}

/// Which minimiser.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverName {
    /// Nonlinear conjugate gradient (the paper's, §3.3).
    Ncg,
    /// Limited-memory BFGS.
    Lbfgs,
    /// Projected Newton: per-element Hessians clamped to positive semi-definite, sparse Cholesky (faer).
    Newton,
    /// L-BFGS whose initial inverse Hessian is a sparse Cholesky factorization of the PSD Hessian
    /// (`newton_hessian`), kept across sub-steps while the topology is unchanged and refreshed only when it has
    /// served many iterations or a step along it fails; each sub-step starts from the previous equilibrium moved
    /// by the previous sub-step's displacement.
    Plbfgs,
}

impl SolverName {
    /// The name used in scene files, on the command line and in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            SolverName::Ncg => "ncg",
            SolverName::Lbfgs => "lbfgs",
            SolverName::Newton => "newton",
            SolverName::Plbfgs => "plbfgs",
        }
    }
}

/// Solver options and stopping rules.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Minimiser (default `plbfgs`, which measured fastest at equal final energy on the benchmark scene).
    pub method: SolverName,
    /// Iteration cap per sub-step (default 5000).
    pub max_iterations: usize,
    /// Stop when the energy changes by less than this fraction between iterations (default 1e-10).
    pub rel_energy_change: f64,
    /// Stop when the largest vertex force is below `max_stress · Y · l̄_mean` (the paper's "maximum stress",
    /// dimensionless: a residual strain; default 1e-6).
    pub max_stress: f64,
    /// Which positive semi-definite Hessian the Newton method factorizes (default `gauss_newton`, which measured
    /// fastest at equal final energy).
    pub newton_hessian: NewtonHessian,
    /// `plbfgs` only: factorize the preconditioner and solve through it in `f32` (every sum of a solve stays
    /// `f64`, and a matrix that `f32` cannot factorize is factorized in `f64` and rounded; see
    /// `PreconditionedLbfgsOptions::single_precision_solves`). Default `true`: on
    /// `examples/bench/hotspot-10k.toml` the factorizations take 60 % of the `f64` time and the solves stream half
    /// the memory, in 495 iterations against 510 in `f64`, to the same final energy (2.5 × 10⁻¹⁰ relative). It
    /// changes the rounding of the path to an equilibrium, so a scene whose shape hangs on a bifurcation (the
    /// gallery's twisted branch, a3) can settle differently with it on or off.
    pub single_precision: bool,
    /// `plbfgs` only: start each solve from the previous one's L-BFGS correction pairs while the topology is
    /// unchanged (`PreconditionedLbfgsOptions::keep_history`), so that the sub-steps of a growth share what they
    /// learnt of the curvature that the kept factorization misses. Default `true`: on the hot-region benchmark
    /// (`converged_growth_step`) 8.4 iterations a step against 10.6 at 10k vertices and 12.9 against 18.6 at 40k.
    /// It changes the path to each equilibrium, so a scene whose shape hangs on a bifurcation (the gallery's leaf,
    /// b3) can settle differently with it on or off.
    pub keep_pairs: bool,
}

/// The PSD Hessian used by [`SolverName::Newton`] and [`SolverName::Plbfgs`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonHessian {
    /// Membrane with its compressive stress term clamped, bending reduced to `2 k_b Ā_v ∇H ∇Hᵀ`: no eigensolves.
    #[default]
    GaussNewton,
    /// The exact per-element Hessians, each projected onto the PSD cone (eigenvalues clamped at 0).
    Projected,
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            method: SolverName::Plbfgs,
            max_iterations: 5000,
            rel_energy_change: 1e-10,
            max_stress: 1e-6,
            newton_hessian: NewtonHessian::GaussNewton,
            single_precision: true,
            keep_pairs: true,
        }
    }
}

/// Remeshing options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemeshSpec {
    /// On by default.
    pub enabled: bool,
    /// Target edge length `L` (default: the input's mean edge length).
    pub edge_length: Option<f64>,
    /// `l_min = min_ratio · L` (default 0.6).
    pub min_ratio: f64,
    /// `l_max = max_ratio · L` (default 1.5).
    pub max_ratio: f64,
    /// Flip edges for triangle quality around the modified regions (default true).
    pub flips: bool,
}

impl Default for RemeshSpec {
    fn default() -> Self {
        Self { enabled: true, edge_length: None, min_ratio: 0.6, max_ratio: 1.5, flips: true }
    }
}

/// Time span and stepping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Start time (default 0).
    #[serde(default)]
    pub start: f64,
    /// End time.
    pub end: f64,
    /// Step `Δt` (default `(end − start)/20`).
    #[serde(default)]
    pub dt: Option<f64>,
    /// Time between written frames (default: every step).
    #[serde(default)]
    pub frame_interval: Option<f64>,
    /// Largest relative change of any rest length within one sub-step (default 0.02): steps are subdivided
    /// automatically so that huge growth stays stable (§4.3).
    #[serde(default = "default_max_growth")]
    pub max_growth_per_substep: f64,
}

fn default_max_growth() -> f64 {
    0.02
}

/// Output options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Write `frame_NNNN.ply` frames (default true).
    pub frames: bool,
    /// Write `final.obj` (default true).
    pub obj: bool,
    /// Write `final.glb` (default true).
    pub glb: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { frames: true, obj: true, glb: true }
    }
}

/// Images of the frames drawn by `burgeon run --render`: the `[render]` table. Plain data; the command line
/// draws them with `burgeon-render`. The camera is the same for every frame: `camera` if given, else framed on
/// the union of all frames' bounds from `view` (default: azimuth 35°, elevation 30°, a three-quarter view from
/// above).
///
/// ```toml
/// [render]
/// width = 800
/// height = 600
/// property = "growth_rate"     # colour map of a per-vertex property of the frames (absent: plain shading)
/// range = [0.0, 0.5]           # colour map range (absent: from the data of all frames)
/// palette = "viridis"          # or "coolwarm" (diverging)
/// view = [35.0, 30.0]          # azimuth, elevation in degrees (automatic framing)
/// camera = { eye = [0.0, 1.0, 5.0], target = [0.0, 0.0, 0.0], up = [0.0, 1.0, 0.0], fov_deg = 30.0 }
/// columns = 4                  # contact sheet columns
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSpec {
    /// Image width in pixels (default 800).
    pub width: u32,
    /// Image height in pixels (default 600).
    pub height: u32,
    /// Per-vertex property to colour by, one of the frame properties (default none: plain shading).
    pub property: Option<String>,
    /// Colour-map range `[min, max]` (default: the data's, over all frames).
    pub range: Option<[f64; 2]>,
    /// Palette name: `viridis` (default) or `coolwarm`.
    pub palette: Option<String>,
    /// Draw the colour-map legend (default true).
    pub legend: bool,
    /// Azimuth and elevation in degrees of the automatically framed view (default none: 35°, 30°).
    pub view: Option<[f64; 2]>,
    /// An explicit camera (default none: framed automatically); excludes `view`.
    pub camera: Option<CameraSpec>,
    /// Columns of `contact_sheet.png` (default none: about the square root of the frame count).
    pub columns: Option<u32>,
}

impl Default for RenderSpec {
    fn default() -> Self {
        Self {
            width: 800,
            height: 600,
            property: None,
            range: None,
            palette: None,
            legend: true,
            view: None,
            camera: None,
            columns: None,
        }
    }
}

/// An explicit look-at camera of `[render]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Eye position.
    pub eye: [f64; 3],
    /// The point looked at (default the origin).
    #[serde(default)]
    pub target: [f64; 3],
    /// Up direction (default +Y).
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    /// Vertical field of view in degrees (default 30).
    #[serde(default = "default_fov")]
    pub fov_deg: f64,
}

fn default_up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

fn default_fov() -> f64 {
    30.0
}

impl RenderSpec {
    /// Palette names `[render].palette` accepts.
    pub const PALETTES: [&'static str; 2] = ["viridis", "coolwarm"];

    /// Checks sizes (1..=8192), range (finite, min < max), palette name, view and camera; errors are
    /// `(key under render, message)`.
    pub fn check(&self) -> Result<(), (String, String)> {
        let fail = |k: &str, m: String| Err((k.to_string(), m));
        for (k, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=8192).contains(&v) {
                return fail(k, format!("must be in 1..=8192, got {v}"));
            }
        }
        if let Some([lo, hi]) = self.range
            && !(lo.is_finite() && hi.is_finite() && lo < hi)
        {
            return fail("range", format!("must be [min, max] with min < max, got [{lo}, {hi}]"));
        }
        if let Some(p) = &self.palette
            && !Self::PALETTES.contains(&p.as_str())
        {
            return fail("palette", format!("unknown palette `{p}`: one of {}", Self::PALETTES.join(", ")));
        }
        if self.range.is_some() && self.property.is_none() {
            return fail("range", "needs a property to colour by".into());
        }
        if let Some(v) = self.view {
            if !v.iter().all(|a| a.is_finite()) {
                return fail("view", "azimuth and elevation must be finite".into());
            }
            if self.camera.is_some() {
                return fail("view", "give either view or camera, not both".into());
            }
        }
        if let Some(c) = &self.camera {
            let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
            if !(finite(&c.eye) && finite(&c.target) && finite(&c.up)) {
                return fail("camera", "eye, target and up must be finite".into());
            }
            let d = [c.eye[0] - c.target[0], c.eye[1] - c.target[1], c.eye[2] - c.target[2]];
            if d.iter().all(|x| *x == 0.0) {
                return fail("camera.eye", "must differ from target".into());
            }
            if c.up.iter().all(|x| *x == 0.0) {
                return fail("camera.up", "must not be zero".into());
            }
            if !(c.fov_deg > 0.0 && c.fov_deg < 180.0) {
                return fail("camera.fov_deg", format!("must be in (0, 180), got {}", c.fov_deg));
            }
        }
        if self.columns == Some(0) {
            return fail("columns", "must be at least 1".into());
        }
        Ok(())
    }
}

/// A scene error: what is wrong, at which key, on which line.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("{}{}: {message}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct SceneError {
    /// The scene file.
    pub file: PathBuf,
    /// 1-based line of the offending key, when known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `material.thickness` (empty for syntax errors).
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl Scene {
    /// Parses scene text (`file` is only used in messages).
    pub fn parse(text: &str, file: &Path) -> Result<Scene, SceneError> {
        toml::from_str::<Scene>(text).map_err(|e| {
            let mut message = e.message().trim().to_string();
            let inner = e.span().and_then(|s| key_inside(text, s, &message));
            let start = inner.as_ref().map(|(at, _)| *at).or_else(|| e.span().map(|s| s.start));
            let line = start.map(|s| line_of(text, s));
            let key = match inner {
                Some((_, key)) => key,
                None => start.and_then(|s| key_at(text, s)).or_else(|| key_in_message(&message)).unwrap_or_default(),
            };
            if !key.is_empty() && !message.contains(&format!("`{key}`")) {
                message = format!("{key}: {message}");
            }
            if let Some(l) = line
                && let Some(src) = text.lines().nth(l - 1)
            {
                message = format!("{message}\n    {l} | {}", src.trim_end());
            }
            SceneError { file: file.to_path_buf(), line, key, message }
        })
    }

    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: path.to_path_buf(),
            line: None,
            key: String::new(),
            message: format!("cannot read scene file: {e}"),
        })?;
        let scene = Scene::parse(&text, path)?;
        scene.check(&text, path)?;
        Ok(scene)
    }

    /// Checks values and referenced files; errors name the key and, when it can be found, its line.
    pub fn check(&self, text: &str, file: &Path) -> Result<(), SceneError> {
        let fail = |key: &str, message: String| SceneError {
            file: file.to_path_buf(),
            line: locate_key(text, key),
            key: key.to_string(),
            message: format!("{key}: {message}"),
        };
        let pos = |key: &str, v: f64| -> Result<(), SceneError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(fail(key, format!("must be a positive number, got {v}")))
            }
        };
        // A region's values, and a property region only where the shape has properties (one read from a file).
        let region = |key: &str, r: &Region| -> Result<(), SceneError> {
            r.check().map_err(|(k, m)| fail(&format!("{key}.{k}"), m))?;
            if let Region::Property { name, .. } = r
                && self.shape.kind != Some(ShapeKind::File)
            {
                return Err(fail(&format!("{key}.name"), format!("property `{name}` needs a shape read from a file")));
            }
            Ok(())
        };
        let sh = &self.shape;
        let Some(kind) = sh.kind else {
            return Err(fail("shape.kind", "missing: one of icosphere, disk, sheet, triangle, cylinder, file".into()));
        };
        let (needed, optional) = kind.keys();
        for k in sh.present() {
            if !needed.contains(&k) && !optional.contains(&k) {
                return Err(fail(&format!("shape.{k}"), format!("does not apply to kind \"{}\"", kind.name())));
            }
        }
        for k in needed {
            if !sh.present().contains(k) {
                return Err(fail(&format!("shape.{k}"), format!("missing: kind \"{}\" needs it", kind.name())));
            }
        }
        let count = |key: &str, v: Option<u32>, lo: u32, hi: u32| -> Result<(), SceneError> {
            match v {
                Some(n) if n < lo || n > hi => Err(fail(key, format!("must be in {lo}..={hi}, got {n}"))),
                _ => Ok(()),
            }
        };
        for (k, v) in [
            ("shape.radius", sh.radius),
            ("shape.width", sh.width),
            ("shape.depth", sh.depth),
            ("shape.side", sh.side),
            ("shape.height", sh.height),
            ("shape.scale", sh.scale),
        ] {
            if let Some(v) = v {
                pos(k, v)?;
            }
        }
        let max_sub = if kind == ShapeKind::Icosphere { 8 } else { 4000 };
        let min_sub = if kind == ShapeKind::Icosphere { 0 } else { 1 };
        count("shape.subdivisions", sh.subdivisions, min_sub, max_sub)?;
        count("shape.rings", sh.rings, 1, 2000)?;
        count("shape.nx", sh.nx, 1, 4000)?;
        count("shape.nz", sh.nz, 1, 4000)?;
        count("shape.around", sh.around, 3, 100_000)?;
        count("shape.along", sh.along, 1, 100_000)?;
        if let Some(path) = &sh.path {
            let full = resolve(file, path);
            if !full.is_file() {
                return Err(fail("shape.path", not_a_file("mesh", &full)));
            }
        }
        if !(self.initial.perturb.is_finite() && self.initial.perturb >= 0.0) {
            return Err(fail("initial.perturb", "must be ≥ 0".into()));
        }
        if self.initial.frame_axis.iter().all(|v| *v == 0.0) || self.initial.frame_axis.iter().any(|v| !v.is_finite()) {
            return Err(fail("initial.frame_axis", "must be a non-zero finite vector".into()));
        }
        self.material.check().map_err(|m| {
            let field = m.split_whitespace().next().unwrap_or("");
            fail(&format!("material.{field}"), m.clone())
        })?;
        for (i, g) in self.growth.iter().enumerate() {
            let key = |k: &str| format!("growth[{i}].{k}");
            Tensor::check_keys(g.rate, g.d1, g.d2, g.angle_deg).map_err(|(k, m)| fail(&key(&k), m))?;
            g.activation.check().map_err(|m| fail(&key("activation"), m))?;
            region(&key("region"), &g.region)?;
        }
        for (i, sp) in self.spot.iter().enumerate() {
            sp.check().map_err(|(k, m)| fail(&format!("spot[{i}].{k}"), m))?;
        }
        for (i, c) in self.curve.iter().enumerate() {
            c.check().map_err(|(k, m)| fail(&format!("curve[{i}].{k}"), m))?;
        }
        for (i, a) in self.attach.iter().enumerate() {
            a.check(None).map_err(|(k, m)| fail(&format!("attach[{i}].{k}"), m))?;
            if let crate::attachments::Selection::Region { region: r } = &a.select {
                region(&format!("attach[{i}].select.region"), r)?;
            }
        }
        for (i, t) in self.texture.iter().enumerate() {
            let key = |k: &str| format!("texture[{i}].{k}");
            let full = resolve(file, &t.path);
            if !full.is_file() {
                return Err(fail(&key("path"), not_a_file("texture", &full)));
            }
            t.projection.check().map_err(|m| fail(&key("projection"), m))?;
            if let Some(r) = &t.region {
                region(&key("region"), r)?;
            }
            if t.maps.is_empty() {
                return Err(fail(&key("maps"), "give at least one channel map".into()));
            }
            for m in &t.maps {
                m.check().map_err(|msg| fail(&key("maps"), msg))?;
            }
        }
        for (i, p) in self.paint.iter().enumerate() {
            p.check().map_err(|m| fail(&format!("paint[{i}].samples"), m))?;
        }
        for (i, p) in self.interpolate.iter().enumerate() {
            if let Some(r) = &p.region {
                region(&format!("interpolate[{i}].region"), r)?;
            }
        }
        let mut last_event = self.time.start;
        for (i, ev) in self.event.iter().enumerate() {
            let key = format!("event[{i}].at");
            if !(ev.at.is_finite() && ev.at > self.time.start && ev.at <= self.time.end) {
                return Err(fail(
                    &key,
                    format!(
                        "must be after time.start ({}) and not after time.end ({}), got {}",
                        self.time.start, self.time.end, ev.at
                    ),
                ));
            }
            if ev.at < last_event {
                return Err(fail(&key, format!("events must be in time order: {} comes after {last_event}", ev.at)));
            }
            last_event = ev.at;
            ev.action.check().map_err(|(k, m)| fail(&format!("event[{i}].action.{k}"), m))?;
            if let EventAction::Interpolate { region: Some(r) } = &ev.action {
                region(&format!("event[{i}].action.region"), r)?;
            }
        }
        self.contact.check().map_err(|m| fail(&format!("contact.{}", m.split(' ').next().unwrap_or("")), m))?;
        if let Some(g) = &self.gravity {
            if g.acceleration.iter().any(|a| !a.is_finite()) {
                return Err(fail("gravity.acceleration", "must be finite".into()));
            }
            if !(g.areal_density.is_finite() && g.areal_density >= 0.0) {
                return Err(fail("gravity.areal_density", format!("must be ≥ 0, got {}", g.areal_density)));
            }
        }
        for (i, o) in self.obstacle.iter().enumerate() {
            let o = match o {
                crate::contact::ObstacleShape::Mesh { path, scale, offset } => {
                    let full = resolve(file, path);
                    if !full.is_file() {
                        return Err(fail(&format!("obstacle[{i}].path"), not_a_file("mesh", &full)));
                    }
                    crate::contact::ObstacleShape::Mesh { path: full, scale: *scale, offset: *offset }
                }
                other => other.clone(),
            };
            crate::contact::Obstacle::new(&o).map_err(|e| {
                // A parameter at its key (a component `half_extents[1]` at its array's); a mesh at its file.
                let (field, message) = match &e {
                    crate::contact::ObstacleError::Parameter { name, message } => {
                        let field = name.split('[').next().unwrap_or(name).to_string();
                        let message = if field == *name { message.clone() } else { format!("{name} {message}") };
                        (field, message)
                    }
                    _ => ("path".to_string(), e.to_string()),
                };
                fail(&format!("obstacle[{i}].{field}"), message)
            })?;
        }
        if !(self.pressure.strength.is_finite() && self.pressure.strength >= 0.0) {
            return Err(fail("pressure.strength", "must be ≥ 0".into()));
        }
        if let Some(l) = self.pressure.travel
            && !(l.is_finite() && l > 0.0)
        {
            return Err(fail("pressure.travel", format!("must be a length > 0 (got {l})")));
        }
        self.pressure.activation.check().map_err(|m| fail("pressure.activation", m))?;
        if self.pressure.activation.has_negative_level() {
            return Err(fail(
                "pressure.activation",
                "the level I(t) must stay ≥ 0 (set `side` to push the other way)".into(),
            ));
        }
        if !(self.plasticity.alpha >= 0.0 && self.plasticity.alpha < 1.0) {
            return Err(fail("plasticity.alpha", "must be in [0, 1)".into()));
        }
        if !(0.0..=1.0).contains(&self.plasticity.k) {
            return Err(fail("plasticity.k", "must be in [0, 1]".into()));
        }
        if self.solver.max_iterations == 0 {
            return Err(fail("solver.max_iterations", "must be at least 1".into()));
        }
        for (k, v) in
            [("solver.rel_energy_change", self.solver.rel_energy_change), ("solver.max_stress", self.solver.max_stress)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(fail(k, format!("must be ≥ 0, got {v}")));
            }
        }
        if let Some(l) = self.remesh.edge_length {
            pos("remesh.edge_length", l)?;
        }
        pos("remesh.min_ratio", self.remesh.min_ratio)?;
        if !(self.remesh.max_ratio > 2.0 * self.remesh.min_ratio) {
            return Err(fail(
                "remesh.max_ratio",
                "must exceed twice min_ratio, or splits and collapses would undo each other".into(),
            ));
        }
        let t = &self.time;
        if !(t.start.is_finite() && t.end.is_finite() && t.end > t.start) {
            return Err(fail("time.end", format!("must be after time.start ({})", t.start)));
        }
        if let Some(dt) = t.dt {
            pos("time.dt", dt)?;
        }
        if let Some(f) = t.frame_interval {
            pos("time.frame_interval", f)?;
        }
        if !(t.max_growth_per_substep > 0.0 && t.max_growth_per_substep < 1.0) {
            return Err(fail("time.max_growth_per_substep", "must be in (0, 1)".into()));
        }
        self.render.check().map_err(|(k, m)| fail(&format!("render.{k}"), m))?;
        Ok(())
    }

    /// The growth sources, with tensors in radians and isotropic shortcuts expanded.
    pub fn sources(&self) -> Vec<GrowthSource> {
        self.growth
            .iter()
            .map(|g| GrowthSource {
                region: g.region.clone(),
                tensor: Tensor::from_keys(g.rate, g.d1, g.d2, g.angle_deg),
                activation: g.activation.clone(),
            })
            .collect()
    }

    /// Reduces the scene for a quick preview (and for tests of the bundled examples): built-in shapes at about
    /// half the resolution (one icosphere level less, half the rings, cells, side subdivisions and rows, never
    /// below the minimum), an explicit remeshing edge length doubled, and the first quarter of the time span with
    /// the same step. Mesh files are kept as they are.
    pub fn preview(&mut self) {
        let half = |v: &mut Option<u32>, min: u32| {
            if let Some(n) = v {
                *n = (*n / 2).max(min);
            }
        };
        let sh = &mut self.shape;
        match sh.kind {
            Some(ShapeKind::Icosphere) => {
                if let Some(s) = &mut sh.subdivisions {
                    *s = s.saturating_sub(1).max(1);
                }
            }
            Some(ShapeKind::Triangle) => half(&mut sh.subdivisions, 2),
            Some(ShapeKind::Disk) => half(&mut sh.rings, 2),
            Some(ShapeKind::Sheet) => {
                half(&mut sh.nx, 2);
                half(&mut sh.nz, 2);
            }
            Some(ShapeKind::Cylinder) => {
                half(&mut sh.around, 3);
                half(&mut sh.along, 1);
            }
            Some(ShapeKind::File) | None => {}
        }
        if let Some(l) = &mut self.remesh.edge_length {
            *l *= 2.0;
        }
        let dt = self.dt();
        let t = &mut self.time;
        t.end = t.start + (t.end - t.start) / 4.0;
        t.dt = Some(dt.min(t.end - t.start));
        t.frame_interval = None;
    }

    /// Step `Δt`.
    pub fn dt(&self) -> f64 {
        self.time.dt.unwrap_or((self.time.end - self.time.start) / 20.0)
    }

    /// Frame interval.
    pub fn frame_interval(&self) -> f64 {
        self.time.frame_interval.unwrap_or_else(|| self.dt())
    }
}

/// Resolves a path written in a scene file relative to the scene file's folder.
pub fn resolve(scene_file: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() { p.to_path_buf() } else { scene_file.parent().unwrap_or(Path::new(".")).join(p) }
}

/// Why `full`, which a scene names as a `what` file ("mesh", "texture"), is not one it can read: missing, a
/// folder, or something else that is not a regular file.
fn not_a_file(what: &str, full: &Path) -> String {
    if full.is_dir() {
        format!("{} is a folder, not a {what} file", full.display())
    } else if full.exists() {
        format!("{} is not a regular file, so not a {what} file", full.display())
    } else {
        format!("{what} file {} does not exist", full.display())
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The dotted key written on the line containing byte `offset` (`table.key`, `growth[1].key` in the second
/// `[[growth]]`), if that line is `key = …`.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next()?.trim();
    let (k, _) = line.split_once('=')?;
    let k = k.trim();
    if k.starts_with('[') {
        return None;
    }
    let before = &text[..line_start];
    let table = before.lines().rev().find_map(header).map(|(name, array)| {
        if array {
            // The n-th table of an array of tables, written `name[n]` as the value checks write it.
            let n = before.lines().filter_map(header).filter(|&(h, a)| a && h == name).count();
            format!("{name}[{}]", n.saturating_sub(1))
        } else {
            name.to_string()
        }
    });
    Some(match table {
        Some(t) => format!("{t}.{k}"),
        None => k.to_string(),
    })
}

/// The table a header line opens, `(name, whether it is an array of tables)`: `[[obstacle]]  # the bed` →
/// `("obstacle", true)`; `None` for any other line.
fn header(line: &str) -> Option<(&str, bool)> {
    let line = line.trim();
    let (name, array) = match line.strip_prefix("[[") {
        Some(rest) => (rest.split("]]").next()?, true),
        None => (line.strip_prefix('[')?.split(']').next()?, false),
    };
    // A table name (dotted bare or quoted keys), not a line of a multi-line array (`[1.0, 0.0],`).
    let name = name.trim();
    let key_like = |c: char| c.is_alphanumeric() || "_-.\"' ".contains(c);
    (!name.is_empty() && name.chars().all(key_like)).then_some((name, array))
}

/// The one key inside the table an error is reported at (the table whose span starts where `span` does) that a
/// deserialisation `message` is about, with where it is written:
/// `(byte offset, dotted path such as obstacle[0].half_extents)`. A table chosen by `kind = …` is read whole before
/// its fields (serde buffers internally tagged enums), so an error in one of its values is reported at the whole
/// table; the message still describes the value ("invalid length 2", "invalid type: string \"wide\"", "unknown
/// variant `cone`") or names the key ("unknown field `radiu`"). `None` unless exactly one key of that table (or of
/// tables inside it) fits, so there is no guessing between two, and when the message is of another kind ("missing
/// field" belongs at the table).
fn key_inside(text: &str, span: std::ops::Range<usize>, message: &str) -> Option<(usize, String)> {
    use toml::de::{DeTable, DeValue};
    let fits = Fit::of(message)?;
    let doc = DeTable::parse(text).ok()?;
    /// Calls `f(key offset, path, key, value)` for every key under `v` (through tables and arrays of tables) and
    /// stops where `f` returns true.
    fn walk<'a>(
        v: &'a toml::Spanned<DeValue<'a>>,
        path: &str,
        f: &mut impl FnMut(usize, &str, &str, &'a toml::Spanned<DeValue<'a>>) -> bool,
    ) {
        match v.get_ref() {
            DeValue::Table(t) => {
                for (k, v) in t.iter() {
                    let name: &str = k.get_ref();
                    let sub = if path.is_empty() { name.to_string() } else { format!("{path}.{name}") };
                    if !f(k.span().start, &sub, name, v) {
                        walk(v, &sub, f);
                    }
                }
            }
            // Arrays of tables (`[[obstacle]]`) are indexed as the other errors write them; plain arrays are
            // values, not keys.
            DeValue::Array(a) if a.iter().all(|e| e.get_ref().is_table()) => {
                for (i, e) in a.iter().enumerate() {
                    let sub = format!("{path}[{i}]");
                    if !f(e.span().start, &sub, "", e) {
                        walk(e, &sub, f);
                    }
                }
            }
            _ => {}
        }
    }
    let whole = doc.span();
    let doc = toml::Spanned::new(whole, DeValue::Table(doc.into_inner()));
    // The table the error is reported at: its value's span starts where the error's does (a `[[obstacle]]`
    // element's span is its header, an inline table's its braces).
    let mut table = None;
    walk(&doc, "", &mut |_, path, _, v| {
        let hit = table.is_none() && v.get_ref().is_table() && v.span().start == span.start;
        if hit {
            table = Some((path.to_string(), v));
        }
        hit || table.is_some()
    });
    let (path, table) = table?;
    let mut found: Vec<(usize, String)> = Vec::new();
    walk(table, &path, &mut |at, sub, name, v| {
        if !name.is_empty() && fits.matches(name, v.get_ref()) {
            found.push((at, sub.to_string()));
        }
        false
    });
    match found.as_slice() {
        [one] => Some(one.clone()),
        _ => None,
    }
}

/// What a serde message says about the value (or key) it refuses.
enum Fit {
    /// `unknown field `k``: the key named `k`.
    Key(String),
    /// An array of this length.
    Length(usize),
    /// A string with this text (a wrong type, or an unknown variant of a `kind`).
    Str(String),
    /// A number written so (compared as numbers).
    Number(f64),
    /// A boolean.
    Bool(bool),
    /// Any array.
    Array,
    /// Any table.
    Table,
}

impl Fit {
    fn of(message: &str) -> Option<Fit> {
        if let Some(rest) = message.strip_prefix("unknown field ") {
            return key_in_message(rest).map(Fit::Key);
        }
        if let Some(rest) = message.strip_prefix("unknown variant ") {
            return key_in_message(rest).map(Fit::Str);
        }
        if let Some(rest) = message.strip_prefix("invalid length ") {
            return rest.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok().map(Fit::Length);
        }
        let what = message.strip_prefix("invalid type: ").or_else(|| message.strip_prefix("invalid value: "))?;
        let what = &what[..what.find(", expected")?];
        if let Some(s) = what.strip_prefix("string \"") {
            return Some(Fit::Str(s.strip_suffix('"')?.to_string()));
        }
        for number in ["integer ", "floating point "] {
            if let Some(n) = what.strip_prefix(number) {
                return key_in_message(n)?.parse().ok().map(Fit::Number);
            }
        }
        match what {
            "boolean `true`" => Some(Fit::Bool(true)),
            "boolean `false`" => Some(Fit::Bool(false)),
            "sequence" => Some(Fit::Array),
            "map" => Some(Fit::Table),
            _ => None,
        }
    }

    fn matches(&self, key: &str, v: &toml::de::DeValue<'_>) -> bool {
        use toml::de::DeValue;
        match (self, v) {
            (Fit::Key(k), _) => k == key,
            (Fit::Length(n), DeValue::Array(a)) => a.len() == *n,
            (Fit::Str(s), DeValue::String(t)) => s == t.as_ref(),
            (Fit::Number(x), DeValue::Integer(i)) => {
                i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()).is_ok_and(|i| i as f64 == *x)
            }
            (Fit::Number(x), DeValue::Float(f)) => f.as_str().replace('_', "").parse::<f64>().is_ok_and(|f| f == *x),
            (Fit::Bool(b), DeValue::Boolean(c)) => b == c,
            (Fit::Array, DeValue::Array(_)) => true,
            (Fit::Table, DeValue::Table(_)) => true,
            _ => false,
        }
    }
}

fn key_in_message(msg: &str) -> Option<String> {
    let start = msg.find('`')? + 1;
    let end = start + msg[start..].find('`')?;
    Some(msg[start..end].to_string())
}

/// Finds the line of a dotted key such as `material.thickness` or `growth[1].d1` (or of the header of the table
/// `texture[0]`) by scanning table headers;
/// `None` when the key is not written explicitly (a default) or sits in an inline table.
pub fn locate_key(text: &str, key: &str) -> Option<usize> {
    let (table, leaf) = match key.rsplit_once('.') {
        Some((t, l)) => (t.to_string(), l.to_string()),
        // `texture[0]`: the header of that table.
        None if key.ends_with(']') => (key.to_string(), String::new()),
        None => (String::new(), key.to_string()),
    };
    // growth[1].region.radius → table "growth", index 1, leaf "region" (inline table line).
    let mut parts = table.split('.');
    let head = parts.next().unwrap_or("");
    let (head_name, index) = match head.split_once('[') {
        Some((n, rest)) => (n.to_string(), rest.trim_end_matches(']').parse::<usize>().ok()),
        None => (head.to_string(), None),
    };
    let leaf = parts.next().map(str::to_string).unwrap_or(leaf);
    let mut current = String::new();
    let mut counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut current_index = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some((name, array)) = header(line) {
            current = name.to_string();
            current_index = None;
            if array {
                let c = counts.entry(current.clone()).or_insert(0);
                current_index = Some(*c);
                *c += 1;
                if current == head_name && current_index == index && leaf.is_empty() {
                    return Some(i + 1);
                }
            }
            continue;
        }
        if current == head_name
            && current_index == index
            && let Some((k, _)) = line.split_once('=')
            && k.trim() == leaf
        {
            return Some(i + 1);
        }
    }
    None
}
