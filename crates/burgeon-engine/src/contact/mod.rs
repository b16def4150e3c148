//! Contact (§2 "static collisions", and self-contact, which the paper leaves out): solid obstacles and the
//! surface against itself, as barrier energies with a continuous collision check on every line-search step.
//!
//! # Model
//! Every contact pair has a distance `d(x)`: a vertex to an obstacle (signed: negative inside), a vertex to a
//! non-incident triangle, or an edge to a non-adjacent edge (unsigned). With the contact thickness `ξ` and the
//! band `ŝ`, the gap is `s = d − ξ` and the pair's energy is the barrier of Incremental Potential Contact (Li et
//! al. 2020)
//!
//! ```text
//! b(s) = −κ (s − ŝ)² ln(s / ŝ)   for 0 < s < ŝ,   0 for s ≥ ŝ,   +∞ for s ≤ 0,
//! ```
//!
//! which is C² at `s = ŝ` and grows without bound as the gap closes. The gradient is `b'(s) ∇d`, where `∇d` is
//! exact by the envelope theorem (the closest points are stationary): `n` at a point, `−w_i n` at the triangle's
//! corners (`w` the closest point's barycentric weights), `(1 − s) n, s n, −(1 − t) n, −t n` at the two edges'
//! ends (`s, t` the closest points' parameters), `n` the unit vector between the closest points. `κ` is derived
//! from the material so the barrier balances a typical membrane force inside the band (see
//! [`ContactModel::kappa_for`]).
//!
//! # Never through
//! An infinite energy only stops a line search at trial points that land inside; a long step could jump over a
//! thin sheet. So every solver asks [`max_step`] before each line search (the solver crate's feasible-step
//! bound): additive continuous collision detection ([`geometry::accd`]) over the candidate pairs and against mesh
//! obstacles, and its tangent form against convex ones ([`geometry::convex_point_ccd`]), returns a step along
//! which no gap closes, and no trial goes beyond it. The minimiser therefore never accepts a state in which
//! the surface passed through an obstacle or itself.
//!
//! # Cost
//! Self-contact keeps one candidate list (a Verlet list: the pairs within `ξ + ŝ + m` of each other at a
//! reference pose, found by a grid broad phase and then the exact distance) and bounds every line search so that
//! no pair missing from the list can come within `ξ + ŝ`: so both the collision check and the energy evaluations
//! of the line search run over the list alone. The plain Verlet rule for that (no vertex leaves the ball of radius
//! `m / 2` around its reference position) is far too strict for growth, where the surface travels many edge
//! lengths per step while its neighbourhoods barely deform; the bound used is on the motion *relative to an
//! affine map per patch* of the surface (module `patches`), which allows the plain rule's steps and far more for
//! smooth motion (with [`ContactModel::affine_validity`], set for the solvers that take long steps; the
//! first-order solvers' many short steps do better with the plain rule and a rebuild every few dozen
//! iterations). The list is rebuilt only when the iterate has used up half its room and the list would cut the
//! line search's first trial short (see [`max_step`]); it keeps the margin it was built with while the model's (a
//! fraction of the mean edge length) follows the growing surface. With `m` a few tenths of an edge, a smooth patch
//! contributes (nearly) no pair: the list holds what folding brought close.
//!
//! A rebuild by the grid tests every pair of primitives whose boxes overlap, and nearly all of those are near only
//! because they are near on the surface. With the patch bound on a large mesh, the list is therefore rebuilt from
//! an *outer list* (module `outer`): the pairs within a margin more, kept with their distances and their own
//! patches, whose bound says which patch pairs may hold a pair the outer list lacks. Only those are tested in full;
//! the grid runs again when they get too many. A filled list holds exactly the pairs a grid search finds (sorted).
//!
//! [`max_step`] also records, per list pair, its distance and closing speed along the line search's direction, so
//! the energy evaluations at the line search's trial points skip at once the pairs that cannot have come within
//! reach; its distances start from the lower bounds the last energy evaluation recorded at the line search's start
//! (the solver evaluated the gradient there), and its closing speeds are those of the motion relative to each
//! pair's mean (a fold carried along as a whole closes slowly). The narrow phase runs in parallel over fixed
//! chunks whose sums are added in list order, so results do not depend on the thread count. The Hessian gets each
//! pair's Gauss–Newton term `b''(s) ∇d ∇dᵀ` lumped onto the diagonal vertex blocks (a PSD upper bound of it on the
//! fixed sparsity pattern, [`diagonal_blocks`]), its pairs taken from the same list ([`diagonal_blocks_cached`]),
//! and its time counted with the rest of the contact's.

pub mod broad;
pub mod geometry;
mod outer;
mod patches;

use std::path::PathBuf;
use std::sync::Arc;

use glam::DVec3;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{Ball, Capsule, Cuboid, HalfSpace, SharedShape, TriMesh, TriMeshFlags};
use serde::{Deserialize, Serialize};

use broad::{Aabb, overlapping_pairs_par_in, self_overlapping_pairs_par, self_overlapping_pairs_par_in};
use rayon::prelude::*;

/// The shape of a static obstacle, as written in a scene's `[[obstacle]]` table (`kind = …`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleShape {
    /// The half-space on the side of the plane opposite to `normal` (a floor has `normal = [0, 1, 0]`).
    Plane {
        /// A point on the plane.
        point: [f64; 3],
        /// The plane's normal, pointing out of the obstacle.
        normal: [f64; 3],
    },
    /// A solid ball.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius, `> 0`.
        radius: f64,
    },
    /// A solid box.
    Box {
        /// Centre.
        center: [f64; 3],
        /// Half the side lengths along the box's axes, each `> 0`.
        half_extents: [f64; 3],
        /// Rotation as an axis-angle vector in degrees (its length is the angle); absent: axis-aligned.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rotation_deg: Option<[f64; 3]>,
    },
    /// A solid capsule: the points within `radius` of segment `ab`.
    Capsule {
        /// First end of the axis.
        a: [f64; 3],
        /// Second end of the axis.
        b: [f64; 3],
        /// Radius, `> 0`.
        radius: f64,
    },
    /// A closed, consistently oriented triangle mesh read from an OBJ or PLY file (inside decided by its
    /// pseudo-normals), optionally scaled about the origin and then translated. Coincident vertices are welded
    /// and an inward-wound mesh is rewound; an open, non-manifold or inconsistently wound one is refused, naming
    /// an offending edge.
    Mesh {
        /// File path (relative paths are resolved against the scene file's folder by the scene loader).
        path: PathBuf,
        /// Uniform scale, `> 0`; absent: 1.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        scale: Option<f64>,
        /// Translation applied after scaling; absent: none.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<[f64; 3]>,
    },
}

/// Why an obstacle could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ObstacleError {
    /// A parameter is out of range: its field `name` (as in the scene, `half_extents[1]` for a component) and what
    /// is wrong with it.
    #[error("{name} {message}")]
    Parameter {
        /// The field.
        name: String,
        /// What is wrong ("must be > 0, got -1").
        message: String,
    },
    /// The mesh is not a usable closed surface (the message names the file and what is wrong).
    #[error("{0}")]
    Invalid(String),
    /// The mesh file could not be read.
    #[error(transparent)]
    Io(#[from] burgeon_mesh::io::IoError),
}

/// A static obstacle ready for queries: a parry shape and its pose, and its bounding box (none for a plane).
#[derive(Clone)]
pub struct Obstacle {
    shape: SharedShape,
    pose: Pose,
    bounds: Option<Aabb>,
    spec: ObstacleShape,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle").field("spec", &self.spec).finish_non_exhaustive()
    }
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

fn parameter(name: &str, message: String) -> ObstacleError {
    ObstacleError::Parameter { name: name.to_string(), message }
}

fn positive(name: &str, v: f64) -> Result<(), ObstacleError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(parameter(name, format!("must be > 0, got {v}"))) }
}

fn finite(name: &str, a: &[f64]) -> Result<(), ObstacleError> {
    if a.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(parameter(name, format!("must be finite, got {a:?}"))) }
}

/// A mesh obstacle's surface made ready for inside/outside queries: exactly equal positions welded into one
/// vertex (exporters split vertices along UV seams), then checked to be a *closed, consistently oriented
/// 2-manifold* (every edge shared by exactly two triangles, which run along it in opposite directions) that
/// encloses a volume, and wound so that its normals point outward (a mesh whose signed volume
/// `V = Σ_t p_a · (p_b × p_c) / 6` is negative, all normals inward as some exporters write them, is rewound). An
/// open, non-manifold or inconsistently wound surface has no inside, and a query would silently answer
/// nonsense, so it is refused, naming the first offending edge by its end points.
///
/// # Errors
/// A message saying what is wrong and where.
fn closed_surface(positions: &[DVec3], triangles: &[[u32; 3]]) -> Result<(Vec<DVec3>, Vec<[u32; 3]>), String> {
    use std::collections::HashMap;
    let key = |p: DVec3| (p + DVec3::ZERO).to_array().map(f64::to_bits);
    let mut welded: Vec<DVec3> = Vec::new();
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut remap = Vec::with_capacity(positions.len());
    for (i, &p) in positions.iter().enumerate() {
        if !p.is_finite() {
            return Err(format!("vertex {} is not finite: {p}", i + 1));
        }
        let next = welded.len() as u32;
        let id = *index.entry(key(p)).or_insert(next);
        if id == next {
            welded.push(p);
        }
        remap.push(id);
    }
    let mut tris = Vec::with_capacity(triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        let Some(&[a, b, c]) =
            tri.iter().map(|&v| remap.get(v as usize).copied()).collect::<Option<Vec<_>>>().as_deref()
        else {
            return Err(format!("triangle {} names a vertex the file does not have", t + 1));
        };
        if a == b || b == c || a == c {
            return Err(format!("triangle {} has two corners at the same point {}", t + 1, welded[a as usize]));
        }
        tris.push([a, b, c]);
    }
    // Each undirected edge: how many triangles run along it in each direction (low → high, high → low).
    let mut edges: HashMap<(u32, u32), [u32; 2]> = HashMap::new();
    for tri in &tris {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default()[usize::from(a > b)] += 1;
        }
    }
    let mut kinds = [0usize; 3];
    let mut first: [Option<(u32, u32)>; 3] = [None; 3];
    for (&e, &[up, down]) in &edges {
        let kind = match (up, down) {
            (1, 1) => continue,
            _ if up + down == 1 => 0,
            _ if up + down > 2 => 1,
            _ => 2,
        };
        kinds[kind] += 1;
        // The smallest offending edge, so the message does not depend on hashing.
        if first[kind].is_none_or(|f| e < f) {
            first[kind] = Some(e);
        }
    }
    let at = |e: Option<(u32, u32)>| {
        e.map_or(String::new(), |(a, b)| {
            format!(", e.g. the edge from {} to {}", welded[a as usize], welded[b as usize])
        })
    };
    if kinds[1] > 0 {
        return Err(format!(
            "the surface is not a manifold: {} edge(s) are shared by more than two triangles{}",
            kinds[1],
            at(first[1])
        ));
    }
    if kinds[0] > 0 {
        return Err(format!(
            "the surface is not closed (an obstacle mesh must enclose a solid): {} edge(s) belong to one triangle \
             only{}",
            kinds[0],
            at(first[0])
        ));
    }
    if kinds[2] > 0 {
        return Err(format!(
            "the triangles are not wound consistently: across {} edge(s) two neighbours run the same way{} \
             (flip the odd ones, or recompute the normals outside, in the modelling tool)",
            kinds[2],
            at(first[2])
        ));
    }
    let volume: f64 =
        tris.iter().map(|t| welded[t[0] as usize].dot(welded[t[1] as usize].cross(welded[t[2] as usize])) / 6.0).sum();
    let (lo, hi) = welded
        .iter()
        .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(l, h), p| (l.min(*p), h.max(*p)));
    let span = hi - lo;
    if !(volume.abs() > 1e-12 * span.x.max(span.y).max(span.z).powi(3)) {
        return Err(format!("the surface encloses no volume (signed volume {volume:e})"));
    }
    if volume < 0.0 {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    Ok((welded, tris))
}

impl Obstacle {
    /// Builds the obstacle, checking its parameters (and reading the mesh file for [`ObstacleShape::Mesh`], whose
    /// surface must be closed and consistently wound: `closed_surface`).
    ///
    /// # Errors
    /// [`ObstacleError::Parameter`] naming the bad parameter, [`ObstacleError::Invalid`] saying what is wrong with
    /// the mesh, [`ObstacleError::Io`] for an unreadable mesh.
    pub fn new(spec: &ObstacleShape) -> Result<Self, ObstacleError> {
        let (shape, pose) = match spec {
            ObstacleShape::Plane { point, normal } => {
                finite("point", point)?;
                finite("normal", normal)?;
                let n = v3(*normal);
                if !(n.length() > 0.0) {
                    return Err(parameter("normal", "must not be zero".into()));
                }
                (SharedShape::new(HalfSpace::new(n.normalize())), Pose::from_translation(v3(*point)))
            }
            ObstacleShape::Sphere { center, radius } => {
                finite("center", center)?;
                positive("radius", *radius)?;
                (SharedShape::new(Ball::new(*radius)), Pose::from_translation(v3(*center)))
            }
            ObstacleShape::Box { center, half_extents, rotation_deg } => {
                finite("center", center)?;
                for (i, h) in half_extents.iter().enumerate() {
                    positive(&format!("half_extents[{i}]"), *h)?;
                }
                let r = rotation_deg.unwrap_or([0.0; 3]);
                finite("rotation_deg", &r)?;
                (
                    SharedShape::new(Cuboid::new(v3(*half_extents))),
                    Pose::new(v3(*center), v3(r) * (std::f64::consts::PI / 180.0)),
                )
            }
            ObstacleShape::Capsule { a, b, radius } => {
                finite("a", a)?;
                finite("b", b)?;
                positive("radius", *radius)?;
                (SharedShape::new(Capsule::new(v3(*a), v3(*b), *radius)), Pose::IDENTITY)
            }
            ObstacleShape::Mesh { path, scale, offset } => {
                let s = scale.unwrap_or(1.0);
                positive("scale", s)?;
                let o = v3(offset.unwrap_or([0.0; 3]));
                finite("offset", &o.to_array())?;
                let soup = burgeon_mesh::io::read_mesh_file(path)?;
                if soup.triangles.is_empty() {
                    return Err(ObstacleError::Invalid(format!("{}: the mesh has no triangles", path.display())));
                }
                let (positions, triangles) = closed_surface(&soup.positions, &soup.triangles)
                    .map_err(|e| ObstacleError::Invalid(format!("{}: {e}", path.display())))?;
                let vertices: Vec<DVec3> = positions.iter().map(|p| *p * s + o).collect();
                let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
                let mesh = TriMesh::with_flags(vertices, triangles, flags).map_err(|e| {
                    ObstacleError::Invalid(format!("{}: not a usable closed mesh: {e}", path.display()))
                })?;
                (SharedShape::new(mesh), Pose::IDENTITY)
            }
        };
        let bounds = match spec {
            ObstacleShape::Plane { .. } => None,
            _ => {
                let b = shape.compute_aabb(&pose);
                Some(Aabb { min: b.mins.to_array(), max: b.maxs.to_array() })
            }
        };
        Ok(Self { shape, pose, bounds, spec: spec.clone() })
    }

    /// What the obstacle was built from.
    pub fn spec(&self) -> &ObstacleShape {
        &self.spec
    }

    /// Whether the obstacle is a convex solid (plane, sphere, box, capsule; not a mesh), whose line searches take
    /// the convex collision check ([`geometry::convex_point_ccd`]).
    pub fn is_convex(&self) -> bool {
        !matches!(self.spec, ObstacleShape::Mesh { .. })
    }

    /// A lower bound of the distance from `p` to the obstacle (the distance to its bounding box; `−∞` for a
    /// plane), used to skip far vertices.
    pub fn distance_lower_bound(&self, p: DVec3) -> f64 {
        match &self.bounds {
            None => f64::NEG_INFINITY,
            Some(b) => {
                let mut sq = 0.0;
                for a in 0..3 {
                    let v = p[a];
                    let e = if v < b.min[a] {
                        b.min[a] - v
                    } else if v > b.max[a] {
                        v - b.max[a]
                    } else {
                        0.0
                    };
                    sq += e * e;
                }
                sq.sqrt()
            }
        }
    }

    /// Signed distance from `p` to the obstacle's surface (negative inside) and its gradient, the unit vector
    /// pointing away from the obstacle. A point exactly on the surface has distance 0 (and the outward direction
    /// of the plane, or any unit vector).
    pub fn signed_distance(&self, p: DVec3) -> (f64, DVec3) {
        // Planes, spheres and capsules in closed form (exact, cheaper than the generic query, and defined at a
        // sphere's centre); boxes and meshes through parry's point projection.
        let round = |c: DVec3, r: f64| {
            let delta = p - c;
            let l = delta.length();
            let n = if l > 0.0 { delta / l } else { DVec3::Y };
            (l - r, n)
        };
        match &self.spec {
            ObstacleShape::Plane { .. } => {
                let n = self.shape.as_halfspace().map(|h| self.pose.rotation * h.normal).unwrap_or(DVec3::Y);
                return ((p - self.pose.translation).dot(n), n);
            }
            ObstacleShape::Sphere { center, radius } => return round(v3(*center), *radius),
            ObstacleShape::Capsule { a, b, radius } => {
                let (a, b) = (v3(*a), v3(*b));
                let ab = b - a;
                let l2 = ab.length_squared();
                let t = if l2 > 0.0 { ((p - a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
                return round(a + t * ab, *radius);
            }
            ObstacleShape::Box { .. } | ObstacleShape::Mesh { .. } => {}
        }
        let proj = self.shape.project_point(&self.pose, p, false);
        let delta = p - proj.point;
        let d = delta.length();
        if !(d > 0.0) {
            // On the surface, or a projection that returned the point itself: inside or touching either way.
            return (if proj.is_inside { -f64::MIN_POSITIVE } else { 0.0 }, DVec3::Y);
        }
        if proj.is_inside { (-d, -delta / d) } else { (d, delta / d) }
    }
}

/// Contact settings (scene table `[contact]`). Lengths are absolute, in scene units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactOptions {
    /// Contact thickness `ξ`: the surface keeps at least this distance from obstacles and (with
    /// [`self_contact`](Self::self_contact)) from itself. Default `0.005`.
    pub thickness: f64,
    /// Width `ŝ` of the barrier's band beyond the thickness: pairs farther than `ξ + ŝ` feel nothing. Default
    /// `0.005`. Keep `ξ + ŝ` well below the shortest edge of the mesh, or neighbouring triangles of a flat patch
    /// start repelling each other: with self-contact on, a start shape whose mean edge length is not more than
    /// twice `ξ + ŝ` is refused.
    pub band: f64,
    /// Multiplier of the barrier stiffness `κ` derived from the material (see [`ContactModel::kappa_for`]).
    /// Default `1`.
    pub stiffness: f64,
    /// Keep the surface from passing through itself (vertex–triangle and edge–edge pairs). Default `false`.
    #[serde(rename = "self")]
    pub self_contact: bool,
    /// With self-contact, half the margin `m` of the candidate list, in mean edge lengths (`m / 2` is
    /// [`ContactModel::max_step_length`]). The list holds the pairs within `ξ + ŝ + m` of each other and stays
    /// valid while no vertex is farther than `m / 2` from where it was built; line searches never go beyond that,
    /// so no vertex moves more than `m` in one. Larger values mean longer steps and fewer rebuilds but longer
    /// lists (at `m` about an edge, the list starts holding every pair of a smooth patch's two-ring; on the
    /// benchmark's crumpling disk it is empty before the folds touch at `0.15` and holds 30,000 pairs at `0.25`).
    /// Default `0.15`.
    pub max_step_edges: f64,
}

impl Default for ContactOptions {
    fn default() -> Self {
        Self { thickness: 0.005, band: 0.005, stiffness: 1.0, self_contact: false, max_step_edges: 0.15 }
    }
}

impl ContactOptions {
    /// Checks the ranges; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("thickness", self.thickness),
            ("band", self.band),
            ("stiffness", self.stiffness),
            ("max_step_edges", self.max_step_edges),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be a positive number, got {v}"));
            }
        }
        Ok(())
    }
}

/// The barrier `b(s)` of the module docs with `κ = 1`, and its first two derivatives; `s` the gap, `band` `ŝ`.
/// `None` for `s ≤ 0` (infinite energy).
#[inline]
pub fn barrier(s: f64, band: f64) -> Option<(f64, f64, f64)> {
    if !(s > 0.0) {
        return None;
    }
    if s >= band {
        return Some((0.0, 0.0, 0.0));
    }
    let l = (s / band).ln();
    let u = s - band;
    Some((-u * u * l, -2.0 * u * l - u * u / s, -2.0 * l - 4.0 * u / s + u * u / (s * s)))
}

/// Everything the contact energy needs apart from the pose (a plain-data part of the energy model).
#[derive(Clone, Debug, Default)]
pub struct ContactModel {
    /// Static obstacles.
    pub obstacles: Arc<Vec<Obstacle>>,
    /// Thickness `ξ`.
    pub thickness: f64,
    /// Band `ŝ`.
    pub band: f64,
    /// Barrier stiffness `κ` (energy per squared length).
    pub kappa: f64,
    /// Self-contact on.
    pub self_contact: bool,
    /// Half the candidate list's margin with self-contact on (absolute length; see
    /// [`ContactOptions::max_step_edges`]).
    pub max_step_length: f64,
    /// Let the candidate list stay valid beyond the plain Verlet rule while the motion is locally affine (module
    /// `patches`). The bound costs about one collision check per line search and saves most rebuilds when a
    /// solver takes long steps (`plbfgs`, `newton`: a growing surface travels edge lengths per step); a
    /// first-order solver's many short steps do better with the plain rule and a rebuild every few dozen
    /// iterations. Set from the solver, so a run is deterministic. Default `false` (the plain rule).
    pub affine_validity: bool,
}

impl ContactModel {
    /// `κ = stiffness · 0.05 (λ + 2μ) l̄ / ŝ`: the barrier's force at half the band, `1.19 κ ŝ`, then equals the
    /// membrane force of a 6 % strain over an edge of mean length `l̄`, so contacts settle inside the band without
    /// making the problem stiff. `λ, μ` the membrane's Lamé constants (force per length).
    pub fn kappa_for(options: &ContactOptions, lambda: f64, mu: f64, mean_edge: f64) -> f64 {
        options.stiffness * 0.05 * (lambda + 2.0 * mu) * mean_edge / options.band
    }

    /// Whether there is anything to do.
    pub fn is_active(&self) -> bool {
        !self.obstacles.is_empty() || self.self_contact
    }
}

/// Per list pair, a lower bound of its distance at pose `x` (`valid` while the list is the one they were
/// recorded for).
#[derive(Clone, Debug, Default)]
struct Seen {
    valid: bool,
    x: Vec<f64>,
    pt: Vec<f64>,
    ee: Vec<f64>,
}

/// The candidate list of self-contact pairs reused between energy evaluations (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct Cache {
    x_ref: Vec<f64>,
    margin: f64,
    reach: f64,
    faces_len: usize,
    /// Vertex–triangle candidates `(vertex, face)`.
    pt: Vec<[u32; 2]>,
    /// Edge–edge candidates `(edge, edge)` with the first index smaller.
    ee: Vec<[u32; 2]>,
    /// The reference pose cut into patches, for the list's validity under motion that is locally affine.
    patches: patches::Patches,
    /// The last line search's ray, along which [`max_step`] found the list valid.
    ray: Option<Ray>,
    /// Lower bounds of every list pair's distance at the pose of the last energy evaluation (exact where the
    /// closest points were computed), which the next line search's ray starts from.
    seen: Seen,
    /// The storage of the rebuilds' searches.
    scratch: Scratch,
    /// The wider list the list is rebuilt from (module `outer`), with the patch bound only.
    outer: outer::Outer,
    /// Why the list was rebuilt, each time it was ([`Cache::rebuilds`] is their sum).
    pub causes: RebuildCauses,
    /// How many of those rebuilds searched the whole surface by the grid for an outer list (meshes of at least
    /// `OUTER_MIN_VERTICES` with the patch bound); the others of those meshes filled the list from it.
    pub outer_rebuilds: usize,
    /// The smallest mesh that uses an outer list (`None`: `OUTER_MIN_VERTICES`), for the tests.
    outer_from: Option<usize>,
    /// Seconds spent in [`energy`], [`max_step`], [`diagonal_blocks_cached`] and [`Cache::rebuild`] with this
    /// cache, part by part, for the step-time share ([`Cache::seconds`] is their sum).
    pub times: ContactTimes,
}

/// Where the contact's time goes, in seconds (wall clock), so that a benchmark can say which part of the contact
/// model to make cheaper.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ContactTimes {
    /// Rebuilding the candidate list: the broad phase, the exact distances that keep a pair, and the patches
    /// of its validity bound.
    pub rebuild_s: f64,
    /// The barrier energies and gradients ([`energy`], the narrow phase over the list), rebuilds excluded.
    pub energy_s: f64,
    /// The list's validity bound and the line search's ray in [`max_step`] (how far the list lets a step go, and
    /// every pair's distance and closing speed along it), rebuilds excluded.
    pub validity_s: f64,
    /// The continuous collision checks of [`max_step`] (obstacles and list pairs).
    pub ccd_s: f64,
    /// The Hessian's contact blocks ([`diagonal_blocks_cached`]), rebuilds excluded.
    pub hessian_s: f64,
}

impl ContactTimes {
    /// The sum of the parts.
    pub fn total(&self) -> f64 {
        self.rebuild_s + self.energy_s + self.validity_s + self.ccd_s + self.hessian_s
    }

    /// Adds `other`'s parts to these.
    pub fn add(&mut self, other: &ContactTimes) {
        self.rebuild_s += other.rebuild_s;
        self.energy_s += other.energy_s;
        self.validity_s += other.validity_s;
        self.ccd_s += other.ccd_s;
        self.hessian_s += other.hessian_s;
    }
}

/// Why the self-contact candidate list was rebuilt, counted by cause, so that a run says what drives its
/// rebuilds (each costs about a dozen energy evaluations on a small mesh: a broad phase over the whole surface).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RebuildCauses {
    /// The list was built for another mesh: the first list, a remesh, a new contact reach.
    pub mesh: usize,
    /// The surface moved beyond what the list vouches for: some vertex is more than half the margin from the
    /// list's pose, off the last line search's ray, and the patch bound (module `patches`) does not cover the
    /// motion either.
    pub moved: usize,
    /// Room for a line search's first trial: the list had used more than half its room and would have capped
    /// the step below the trial, so [`max_step`] rebuilt it at the line search's start (see there).
    pub room: usize,
    /// Asked for ([`Cache::rebuild`]).
    pub asked: usize,
}

impl RebuildCauses {
    /// The sum over causes.
    pub fn total(&self) -> usize {
        self.mesh + self.moved + self.room + self.asked
    }
}

/// When [`refresh`] rebuilds the list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rebuild {
    /// Only when it is stale (another mesh, or moved beyond what it vouches for).
    IfStale,
    /// [`Rebuild::IfStale`], the pose being known to be on the last line search's ray (`true`, see [`on_ray`])
    /// or not.
    IfStaleOnRay(bool),
    /// Always: room for a line search's first trial ([`RebuildCauses::room`]).
    Room,
    /// Always: asked for ([`RebuildCauses::asked`]).
    Asked,
}

impl Cache {
    /// How many times the list was rebuilt, whatever the cause (for the benchmarks).
    pub fn rebuilds(&self) -> usize {
        self.causes.total()
    }

    /// The list's length: `(vertex–triangle, edge–edge)` candidates (for the benchmarks).
    pub fn len(&self) -> (usize, usize) {
        (self.pt.len(), self.ee.len())
    }

    /// The candidate pairs: vertex–triangle `(vertex, face)` and edge–edge `(edge, edge)` (first index smaller).
    pub fn pairs(&self) -> (&[[u32; 2]], &[[u32; 2]]) {
        (&self.pt, &self.ee)
    }

    /// Rebuilds the list at pose `x`: every non-incident pair closer than `ξ + ŝ + m` (`m` the margin), in a
    /// deterministic order. The energy and [`max_step`] do this themselves when needed.
    pub fn rebuild(&mut self, model: &ContactModel, faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64]) {
        let (reach, margin, affine) = (model.thickness + model.band, margin_of(model), model.affine_validity);
        timed(
            self,
            |t| &mut t.rebuild_s,
            |cache| refresh(cache, faces, edges, x, reach, margin, affine, Rebuild::Asked),
        );
    }

    /// Seconds spent with this cache (the sum of [`Cache::times`]).
    pub fn seconds(&self) -> f64 {
        self.times.total()
    }

    /// Whether the list holds no pair.
    pub fn is_empty(&self) -> bool {
        self.pt.is_empty() && self.ee.is_empty()
    }

    /// Drops the list (the topology changed).
    pub fn clear(&mut self) {
        self.x_ref.clear();
        self.patches = patches::Patches::default();
        self.outer = outer::Outer::default();
        self.ray = None;
        self.seen.valid = false;
        self.pt.clear();
        self.ee.clear();
    }
}

fn pos(x: &[f64], v: u32) -> DVec3 {
    let i = 3 * v as usize;
    DVec3::new(x[i], x[i + 1], x[i + 2])
}

fn add(g: &mut [f64], v: u32, s: DVec3) {
    let i = 3 * v as usize;
    g[i] += s.x;
    g[i + 1] += s.y;
    g[i + 2] += s.z;
}

/// Mean edge length at `x`.
pub fn mean_edge_length(edges: &[[u32; 2]], x: &[f64]) -> f64 {
    if edges.is_empty() {
        return 0.0;
    }
    edges.iter().map(|e| (pos(x, e[0]) - pos(x, e[1])).length()).sum::<f64>() / edges.len() as f64
}

/// The storage of a candidate search ([`candidates`]), kept by a [`Cache`] between rebuilds so that a rebuild
/// reuses its memory (fresh pages are a good part of a rebuild's cost otherwise). A clone starts empty (it holds
/// no state).
#[derive(Debug, Default)]
struct Scratch {
    vboxes: Vec<Aabb>,
    fboxes: Vec<Aabb>,
    eboxes: Vec<Aabb>,
    vgrid: broad::Buffers,
    egrid: broad::Buffers,
    near: Near,
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Scratch::default()
    }
}

/// Candidate self-contact pairs closer than `limit` at pose `x` (their boxes, widened by half the limit, overlap;
/// then [`Near`]): vertex–triangle pairs `(vertex, face)` with the vertex not on the face, and edge–edge pairs
/// `(a, b)`, `a < b`, sharing no vertex (sorted). Found in parallel, in a deterministic order, in `scratch`'s
/// storage.
fn candidates(
    scratch: &mut Scratch,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    mean_edge: f64,
    limit: f64,
) -> (Vec<[u32; 2]>, Vec<[u32; 2]>) {
    let pad = 0.5 * limit;
    let boxed = |vs: &[u32]| -> Aabb {
        let mut b = Aabb { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };
        for &v in vs {
            let i = 3 * v as usize;
            for a in 0..3 {
                b.min[a] = b.min[a].min(x[i + a] - pad);
                b.max[a] = b.max[a].max(x[i + a] + pad);
            }
        }
        b
    };
    let Scratch { vboxes, fboxes, eboxes, vgrid, egrid, near } = scratch;
    let n = x.len() / 3;
    (0..n as u32).into_par_iter().map(|v| boxed(&[v])).collect_into_vec(vboxes);
    faces.par_iter().map(|f| boxed(f)).collect_into_vec(fboxes);
    edges.par_iter().map(|e| boxed(e)).collect_into_vec(eboxes);
    near.update(faces, edges, x, limit);
    let near = &*near;
    // The grid spacing follows the boxes' mean extent; this only bounds it below for degenerate boxes.
    let cell = if mean_edge > 0.0 { (0.25 * mean_edge).max(pad) } else { 1.0 };
    // The two searches side by side (each parallel inside): one's sequential grid build overlaps the other's
    // queries. Queried by face, binned by vertex: pairs come out as (face, vertex); stored as (vertex, face).
    let (pt, ee) = rayon::join(
        || {
            overlapping_pairs_par_in(vgrid, fboxes, vboxes, cell, |f, v| {
                let v = v as u32;
                !faces[f].contains(&v) && near.pt(x, faces, v, f as u32)
            })
            .into_iter()
            .map(|[f, v]| [v, f])
            .collect()
        },
        || {
            self_overlapping_pairs_par_in(egrid, eboxes, cell, |a, b| {
                let (ea, eb) = (edges[a], edges[b]);
                ea[0] != eb[0]
                    && ea[0] != eb[1]
                    && ea[1] != eb[0]
                    && ea[1] != eb[1]
                    && near.ee(x, edges, a as u32, b as u32)
            })
        },
    );
    (pt, ee)
}

/// Adds the contact energy at `x` (returned; `+∞` when a gap is closed) and its gradient. `cache` keeps the
/// self-contact candidates between calls.
pub fn energy(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    grad: Option<&mut [f64]>,
    cache: &mut Cache,
) -> f64 {
    timed(cache, |t| &mut t.energy_s, |cache| energy_inner(model, faces, edges, x, grad, cache))
}

/// Runs `f` on the cache and adds its wall-clock time to [`Cache::times`] (the contact share of a step): to the
/// part that `part` picks, what `f` did not give to another part itself.
fn timed<T>(cache: &mut Cache, part: fn(&mut ContactTimes) -> &mut f64, f: impl FnOnce(&mut Cache) -> T) -> T {
    let started = std::time::Instant::now();
    let before = cache.times.total();
    let out = f(cache);
    let spent = started.elapsed().as_secs_f64();
    let inner = cache.times.total() - before;
    *part(&mut cache.times) += (spent - inner).max(0.0);
    out
}

fn energy_inner(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    mut grad: Option<&mut [f64]>,
    cache: &mut Cache,
) -> f64 {
    let (xi, band, kappa) = (model.thickness, model.band, model.kappa);
    let reach = xi + band;
    let mut e = 0.0;
    for (v, d, normal) in obstacle_pairs(model, x, reach) {
        let Some((b, db, _)) = barrier(d - xi, band) else { return f64::INFINITY };
        if b != 0.0 || db != 0.0 {
            e += kappa * b;
            if let Some(g) = grad.as_deref_mut() {
                add(g, v, kappa * db * normal);
            }
        }
    }
    if model.self_contact {
        // Whether `x` is a point of the last line search's ray, asked once for the list's validity and the pairs.
        let on = on_ray(cache, x);
        let when = Rebuild::IfStaleOnRay(on.is_some());
        let rebuilt = refresh(cache, faces, edges, x, reach, margin_of(model), model.affine_validity, when);
        let want = grad.is_some();
        // On the line search's ray, a pair that cannot have closed to the reach is skipped at once, and the others
        // go straight to the closest points (the bounding spheres of a pair the ray's bound did not clear nearly
        // always overlap); off the ray, the bounding-sphere test skips most of the list before the closest points.
        // (A rebuild drops the ray.)
        let along = on.filter(|_| !rebuilt).zip(cache.ray.as_ref());
        // `Err(bound)`: the pair is surely beyond the reach, at least `bound` apart.
        let far = |bounds: fn(&Ray) -> &[[f64; 2]], k: usize| {
            along.and_then(|(alpha, ray)| {
                let [d0, v] = bounds(ray)[k];
                // Trial points are `x0 + α d` to rounding: a few ulps of the largest coordinate.
                let tol = 64.0 * f64::EPSILON * (ray.x0_max + alpha * ray.d_max);
                let bound = d0 - alpha * v - tol;
                (bound >= reach).then_some(bound)
            })
        };
        let pt = narrow_phase(
            &cache.pt,
            |k, &[v, f]| {
                if let Some(bound) = far(|r| &r.pt, k) {
                    return Err(bound);
                }
                if along.is_some() {
                    return Ok(pt_pair(x, faces, v, f));
                }
                let bound = pt_distance_lower_bound(x, faces, v, f);
                if bound >= reach { Err(bound) } else { Ok(pt_pair(x, faces, v, f)) }
            },
            model,
            want,
        );
        let ee = narrow_phase(
            &cache.ee,
            |k, &[a, b]| {
                if let Some(bound) = far(|r| &r.ee, k) {
                    return Err(bound);
                }
                if along.is_some() {
                    return Ok(ee_pair(x, edges, a, b));
                }
                let bound = ee_distance_lower_bound(x, edges, a, b);
                if bound >= reach { Err(bound) } else { Ok(ee_pair(x, edges, a, b)) }
            },
            model,
            want,
        );
        if pt.iter().chain(&ee).any(|p| p.closed) {
            return f64::INFINITY;
        }
        let seen = &mut cache.seen;
        seen.x.clear();
        seen.x.extend_from_slice(x);
        seen.pt.clear();
        seen.pt.extend(pt.iter().flat_map(|p| p.bounds.iter().copied()));
        seen.ee.clear();
        seen.ee.extend(ee.iter().flat_map(|p| p.bounds.iter().copied()));
        seen.valid = true;
        // Chunk sums in list order: the same bits whatever the thread count.
        for part in pt.into_iter().chain(ee) {
            e += part.energy;
            if let Some(g) = grad.as_deref_mut() {
                for (pair, scale) in part.active {
                    let f = scale * pair.delta;
                    for (v, c) in pair.ids.iter().zip(pair.coef) {
                        add(g, *v, c * f);
                    }
                }
            }
        }
    }
    e
}

/// One chunk's share of the self-contact energy: its barrier sum, whether a gap is closed, (with gradients) the
/// pairs inside the band with their `κ b'(s) / d` (the force is that times `delta`), and a lower bound of each
/// pair's distance.
#[derive(Default)]
struct Partial {
    energy: f64,
    closed: bool,
    active: Vec<(PairGeometry, f64)>,
    bounds: Vec<f64>,
}

/// The barrier over a candidate list in fixed chunks, in parallel (chunk results come back in list order);
/// `geometry` gives the closest points of the pair at a list index, or `Err(bound)` for a pair surely beyond the
/// band (at least `bound` apart).
fn narrow_phase<T: Sync>(
    list: &[T],
    geometry: impl Fn(usize, &T) -> Result<PairGeometry, f64> + Sync,
    model: &ContactModel,
    want_gradient: bool,
) -> Vec<Partial> {
    const CHUNK: usize = 2048;
    let (xi, band, kappa) = (model.thickness, model.band, model.kappa);
    let reach = xi + band;
    list.par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut part = Partial { bounds: Vec::with_capacity(chunk.len()), ..Partial::default() };
            for (k, item) in chunk.iter().enumerate() {
                let pair = match geometry(c * CHUNK + k, item) {
                    Ok(pair) => pair,
                    Err(bound) => {
                        part.bounds.push(bound);
                        continue;
                    }
                };
                let d = pair.delta.length();
                part.bounds.push(d);
                if d >= reach {
                    continue;
                }
                let Some((b, db, _)) = barrier(d - xi, band) else {
                    part.closed = true;
                    break;
                };
                part.energy += kappa * b;
                if want_gradient {
                    part.active.push((pair, kappa * db / d));
                }
            }
            part
        })
        .collect()
}

/// The vertex–obstacle pairs that may be within `reach` at pose `x` (a bounding-box test skips the far ones), as
/// `(vertex, signed distance, outward unit gradient)`, obstacle by obstacle, vertices in order.
fn obstacle_pairs<'a>(
    model: &'a ContactModel,
    x: &'a [f64],
    reach: f64,
) -> impl Iterator<Item = (u32, f64, DVec3)> + 'a {
    let n = x.len() / 3;
    model.obstacles.iter().flat_map(move |o| {
        (0..n as u32).filter_map(move |v| {
            let p = pos(x, v);
            (o.distance_lower_bound(p) < reach).then(|| {
                let (d, normal) = o.signed_distance(p);
                (v, d, normal)
            })
        })
    })
}

/// A self-contact pair's closest points at a pose: `delta`, the vector from the second primitive's closest point
/// to the first's, and the coefficients `coef[i]` of the four vertices `ids[i]`, so that `∇d = coef[i] · n` at
/// vertex `ids[i]` with `n = delta / |delta|` (module docs).
struct PairGeometry {
    ids: [u32; 4],
    coef: [f64; 4],
    delta: DVec3,
}

/// A lower bound of the distance from vertex `v` to face `f`: to the face's bounding sphere around its centroid
/// (a cheap filter before the exact distance).
fn pt_distance_lower_bound(x: &[f64], faces: &[[u32; 3]], v: u32, f: u32) -> f64 {
    let face = faces[f as usize];
    let (a, b, c) = (pos(x, face[0]), pos(x, face[1]), pos(x, face[2]));
    let m = (a + b + c) / 3.0;
    let r2 = (a - m).length_squared().max((b - m).length_squared()).max((c - m).length_squared());
    (pos(x, v) - m).length() - r2.sqrt()
}

/// A lower bound of the distance between edges `ea` and `eb`: between their bounding spheres around the
/// midpoints.
fn ee_distance_lower_bound(x: &[f64], edges: &[[u32; 2]], ea: u32, eb: u32) -> f64 {
    let (a, b) = (edges[ea as usize], edges[eb as usize]);
    let (p0, p1, q0, q1) = (pos(x, a[0]), pos(x, a[1]), pos(x, b[0]), pos(x, b[1]));
    (0.5 * (p0 + p1 - q0 - q1)).length() - 0.5 * ((p1 - p0).length() + (q1 - q0).length())
}

/// Vertex `v` against face `f`: `coef = (1, −w_a, −w_b, −w_c)` with `w` the closest point's barycentric weights.
fn pt_pair(x: &[f64], faces: &[[u32; 3]], v: u32, f: u32) -> PairGeometry {
    let face = faces[f as usize];
    let (p, a, b, c) = (pos(x, v), pos(x, face[0]), pos(x, face[1]), pos(x, face[2]));
    let w = geometry::point_triangle_weights(p, a, b, c);
    PairGeometry {
        ids: [v, face[0], face[1], face[2]],
        coef: [1.0, -w[0], -w[1], -w[2]],
        delta: p - (w[0] * a + w[1] * b + w[2] * c),
    }
}

/// Edge `ea` against edge `eb`: `coef = (1 − s, s, −(1 − t), −t)` with `s, t` the closest points' parameters.
fn ee_pair(x: &[f64], edges: &[[u32; 2]], ea: u32, eb: u32) -> PairGeometry {
    let (a, b) = (edges[ea as usize], edges[eb as usize]);
    let (p0, p1, q0, q1) = (pos(x, a[0]), pos(x, a[1]), pos(x, b[0]), pos(x, b[1]));
    let (s, t) = geometry::segment_segment_params(p0, p1, q0, q1);
    PairGeometry {
        ids: [a[0], a[1], b[0], b[1]],
        coef: [1.0 - s, s, -(1.0 - t), -t],
        delta: (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0)),
    }
}

/// The exact "closer than `limit`" test of the broad phase's pairs, after cheap lower bounds of the distance from
/// data computed once per primitive; squared lengths throughout.
///
/// First the bounding spheres (a face's centroid `m` and radius, an edge's midpoint and half-length), then
/// separating axes: the distance between two convex sets is at least the gap between their projections on any
/// unit axis `u`. On the axis `w / |w|` between the centres (`w` from the first centre to the second) an edge
/// `(m, e)` spans `u·m ± |u·e| / 2` and a face `max_i u·(v_i − m)` beyond its centroid, so
///
/// ```text
/// d ≥ |w| − (|w·e_a| + |w·e_b|) / (2 |w|)        (edge–edge)
/// d ≥ |w| − max_i w·(v_i − m) / |w|              (vertex–face)
/// ```
///
/// and on the axis normal to both primitives (the face's normal; `e_a × e_b` for two edges) they are points, so
/// the distance is at least `|w·n| / |n|` (less their spread along the computed `n`, which rounding makes
/// non-zero). The first catches the pairs that are near only because they are near on the surface (opposite
/// edges of two triangles, a vertex beside the triangle across an edge: in a smooth region every candidate is
/// one), which the spheres let through; the second, sheets stacked by a fold. On the 10k crumpling disk at rest,
/// 7,477 of the 99,584 edge–edge pairs that pass the spheres are left for the exact distance.
#[derive(Clone, Debug, Default)]
struct Near {
    faces: Vec<NearFace>,
    edges: Vec<(DVec3, DVec3, f64)>,
    limit: f64,
}

/// A face for [`Near`]: centroid, corners relative to it, unit normal (zero when degenerate) and radius.
#[derive(Clone, Debug)]
struct NearFace {
    m: DVec3,
    o: [DVec3; 3],
    n: DVec3,
    r: f64,
}

impl Near {
    #[cfg(test)]
    fn new(faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64], limit: f64) -> Self {
        let mut near = Near::default();
        near.update(faces, edges, x, limit);
        near
    }

    /// The data of pose `x`, in this one's storage.
    fn update(&mut self, faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64], limit: f64) {
        faces
            .par_iter()
            .map(|f| {
                let (a, b, c) = (pos(x, f[0]), pos(x, f[1]), pos(x, f[2]));
                let m = (a + b + c) / 3.0;
                let o = [a - m, b - m, c - m];
                let r = o[0].length_squared().max(o[1].length_squared()).max(o[2].length_squared()).sqrt();
                NearFace { m, o, n: (b - a).cross(c - a).normalize_or_zero(), r }
            })
            .collect_into_vec(&mut self.faces);
        edges
            .par_iter()
            .map(|e| {
                let (a, b) = (pos(x, e[0]), pos(x, e[1]));
                (0.5 * (a + b), b - a, 0.5 * (b - a).length())
            })
            .collect_into_vec(&mut self.edges);
        self.limit = limit;
    }

    /// Whether vertex `v` is closer than the limit to face `f`.
    fn pt(&self, x: &[f64], faces: &[[u32; 3]], v: u32, f: u32) -> bool {
        let t = &self.faces[f as usize];
        let w = pos(x, v) - t.m;
        let (w2, limit) = (w.length_squared(), self.limit);
        let far = limit + t.r;
        if w2 >= far * far {
            return false;
        }
        // The corners' spread along the computed normal (zero but for rounding) keeps the axis test exact.
        let thick = t.o[0].dot(t.n).abs().max(t.o[1].dot(t.n).abs()).max(t.o[2].dot(t.n).abs());
        if w.dot(t.n).abs() - thick > limit {
            return false;
        }
        let spread = t.o[0].dot(w).max(t.o[1].dot(w)).max(t.o[2].dot(w));
        if w2 - spread > limit * w2.sqrt() {
            return false;
        }
        pt_pair(x, faces, v, f).delta.length_squared() < limit * limit
    }

    /// Whether edges `a` and `b` are closer than the limit.
    fn ee(&self, x: &[f64], edges: &[[u32; 2]], a: u32, b: u32) -> bool {
        let ((ma, ea, ra), (mb, eb, rb)) = (self.edges[a as usize], self.edges[b as usize]);
        let w = mb - ma;
        let (w2, limit) = (w.length_squared(), self.limit);
        let far = limit + ra + rb;
        if w2 >= far * far {
            return false;
        }
        // The edges' spread along the computed `n` (zero but for rounding, which nearly parallel edges make
        // large relative to `n`) keeps the axis test exact.
        let n = ea.cross(eb);
        let gap = w.dot(n).abs() - 0.5 * (ea.dot(n).abs() + eb.dot(n).abs());
        if gap > 0.0 && gap * gap > limit * limit * n.length_squared() {
            return false;
        }
        if w2 - 0.5 * (w.dot(ea).abs() + w.dot(eb).abs()) > limit * w2.sqrt() {
            return false;
        }
        ee_pair(x, edges, a, b).delta.length_squared() < limit * limit
    }
}

/// The Verlet margin `m` of the candidate list: twice [`ContactModel::max_step_length`], at least the reach.
fn margin_of(model: &ContactModel) -> f64 {
    let reach = model.thickness + model.band;
    (2.0 * model.max_step_length).max(reach)
}

/// Patch side and horizon of the list's validity bound (module `patches`), in mean edge lengths.
const PATCH_EDGES: f64 = 3.0;
const HORIZON_EDGES: f64 = 6.0;
/// The outer list's horizon, in mean edge lengths: wider than the list's, so that the list can take the outer
/// list's patch pairs while the surface has moved less than `(8 − 6) / 2√3`, about 0.58 edge, since the outer
/// list's pose (module `outer`, `Outer::patches_at`).
const OUTER_HORIZON_EDGES: f64 = 8.0;
/// The smallest mesh whose list is rebuilt from an outer list (module `outer`). Below it a rebuild by the grid is
/// cheap next to what the outer list costs: on the 3.4k-vertex `crumple` example and the procedural plant `g1`
/// (remeshed every sub-step, which drops the outer list), their contact took 13.6 s and 8.5 s with it against 13.4 s
/// and 6.7 s without; on the 10k crumpling disk it saves about a fifth of the contact's time.
const OUTER_MIN_VERTICES: usize = 8000;

/// Rebuilds the Verlet list when it may have lost a pair (or the topology changed), or always (`when`): valid while
/// every vertex is within half the margin of the reference pose, or, beyond that, while the motion relative to
/// nearby surface keeps every missing pair beyond the reach (module `patches`, when `affine`). Counts the rebuild
/// under its cause ([`Cache::causes`]). Returns whether it rebuilt.
#[allow(clippy::too_many_arguments)]
fn refresh(
    cache: &mut Cache,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    reach: f64,
    margin: f64,
    affine: bool,
    when: Rebuild,
) -> bool {
    // The list keeps the margin it was built with (the model's follows the mean edge length as the surface grows;
    // the next rebuild takes it up).
    let mesh = cache.x_ref.len() != x.len() || cache.faces_len != faces.len() || cache.reach != reach;
    let cause = match when {
        Rebuild::Asked => &mut cache.causes.asked,
        Rebuild::Room => &mut cache.causes.room,
        Rebuild::IfStale | Rebuild::IfStaleOnRay(_) if mesh => &mut cache.causes.mesh,
        Rebuild::IfStale | Rebuild::IfStaleOnRay(_) => {
            let lim = 0.25 * cache.margin * cache.margin;
            let moved = x.chunks_exact(3).zip(cache.x_ref.chunks_exact(3)).any(|(a, b)| {
                let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > lim
            });
            let on = moved
                && match when {
                    Rebuild::IfStaleOnRay(on) => on,
                    _ => on_ray(cache, x).is_some(),
                };
            let kept = !moved || on || (affine && cache.patches.bound(&cache.x_ref, x, None, 0.0).slack >= 0.0);
            if kept {
                return false;
            }
            &mut cache.causes.moved
        }
    };
    *cause += 1;
    let started = std::time::Instant::now();
    let limit = reach + margin;
    let edge = mean_edge_length(edges, x);
    let affine = affine && edge > 0.0;
    let horizon = (HORIZON_EDGES * edge).max(limit);
    let wide = affine && x.len() / 3 >= cache.outer_from.unwrap_or(OUTER_MIN_VERTICES);
    let (scratch, outer) = (&mut cache.scratch, &mut cache.outer);
    let mut searched_outer = false;
    let ((pt, ee), patches) = if wide {
        let found = if outer.covers(x, faces, limit) {
            scratch.near.update(faces, edges, x, limit);
            outer.fill(faces, edges, x, &scratch.near)
        } else {
            None
        };
        let found = found.unwrap_or_else(|| {
            searched_outer = true;
            rebuild_outer(scratch, outer, faces, edges, x, edge, limit, margin)
        });
        (found, outer.patches_at(x, horizon, limit, reach))
    } else {
        // Boxes widened by half the limit each overlap when their primitives are within it; the exact distance
        // then keeps only the pairs that are (on a smooth patch with `m` half an edge, nearly none). The patches
        // (mostly sequential) are cut while the pair search runs.
        let ((pt, ee), patches) = rayon::join(
            || candidates(scratch, faces, edges, x, edge, limit),
            || {
                if affine {
                    let partition = Arc::new(patches::Partition::new(faces, edges, x, PATCH_EDGES * edge));
                    patches::Patches::on(partition, x, horizon, limit, reach, None)
                } else {
                    patches::Patches::default()
                }
            },
        );
        ((pt, ee), patches)
    };
    cache.outer_rebuilds += usize::from(searched_outer);
    cache.patches = patches;
    cache.pt = pt;
    cache.ee = ee;
    cache.ray = None;
    cache.seen.valid = false;
    cache.x_ref.clear();
    cache.x_ref.extend_from_slice(x);
    cache.margin = margin;
    cache.reach = reach;
    cache.faces_len = faces.len();
    cache.times.rebuild_s += started.elapsed().as_secs_f64();
    true
}

/// Rebuilds the outer list at `x` (module `outer`: the pairs within `L₂`, by the grid, and its patches) and fills
/// the list of limit `limit` from it.
#[allow(clippy::too_many_arguments)]
fn rebuild_outer(
    scratch: &mut Scratch,
    outer: &mut outer::Outer,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    edge: f64,
    limit: f64,
    margin: f64,
) -> (Vec<[u32; 2]>, Vec<[u32; 2]>) {
    let (target, wide) = outer::Outer::limits_for(limit, margin);
    // The patches (mostly sequential) are cut while the pairs are found.
    let (found, cut) = rayon::join(
        || candidates(scratch, faces, edges, x, edge, wide),
        || {
            let partition = Arc::new(patches::Partition::new(faces, edges, x, PATCH_EDGES * edge));
            patches::Patches::on(partition, x, (OUTER_HORIZON_EDGES * edge).max(wide), wide, target, None)
        },
    );
    *outer = outer::Outer::new(faces, x, found, edges, cut, target);
    // The search left `x`'s data in `near`, for the wider limit.
    scratch.near.limit = limit;
    // At its own pose the outer list always fills (every slack is at least `margin`); the direct search is the
    // fallback for a pose it cannot vouch for (non-finite coordinates).
    outer.fill(faces, edges, x, &scratch.near).unwrap_or_else(|| {
        let (mut pt, ee) = candidates(scratch, faces, edges, x, edge, limit);
        pt.par_sort_unstable();
        (pt, ee)
    })
}

/// The fewest list pairs a parallel job of a line search's ray or collision check takes (a few microseconds of
/// work): a list of a few hundred pairs, as on a small folded mesh, is then done by the thread that asks instead of
/// waking another to share it.
const MIN_PAIRS_PER_JOB: usize = 256;

/// The fewest vertices a parallel job of a ray's vertex speeds takes (a square root each: far less work than a
/// pair's, so sixteen times as many).
const MIN_VERTICES_PER_JOB: usize = 16 * MIN_PAIRS_PER_JOB;

/// The share of its gap a pair keeps under the continuous collision check (conservative advancement stops there).
const CCD_SCALE: f64 = 0.1;

/// With self-contact, [`max_step`] vouches for steps up to this multiple of the line search's first trial, not up
/// to `alpha_max` (often `+∞`): the longer the step it must vouch for, the fewer patch pairs the zero map alone
/// clears and the more often the plain rule falls short, and a strong-Wolfe search that extrapolates at all
/// rarely goes past four times its first trial. On the 10k crumpling disk's touching step the validity bound's
/// time fell from 4.4 s to 2.5 s with the same iterations, and b1's and `crumple`'s outputs stayed byte-identical.
const EXTRAPOLATION: f64 = 4.0;

/// A line search's ray `x0 + α d`, `0 ≤ α ≤ cap`, along which the candidate list stays valid (so its trial
/// points need no validity check), with, per list pair, its distance `d₀` at `x0` and the speed `v` at which it
/// can close ([`closing_speed`]): at `α` the pair is at least `d₀ − α v` apart, so the energy evaluations of the
/// line search skip the pairs that cannot be within reach, and the collision check skips the pairs that cannot
/// lose most of their gap.
#[derive(Clone, Debug)]
struct Ray {
    x0: Vec<f64>,
    d: Vec<f64>,
    cap: f64,
    /// `[d₀, v]` of `Cache::pt` and `Cache::ee`, in list order.
    pt: Vec<[f64; 2]>,
    ee: Vec<[f64; 2]>,
    /// The largest coordinate of `x0` and of `d`, for the rounding allowance of trial points off the exact ray.
    x0_max: f64,
    d_max: f64,
    /// The coordinate that moves most along `d` (the last of equals), from which [`on_ray`] recovers `α`.
    steepest: usize,
}

/// How fast the distance between the primitive of points `ids[..split]` and that of `ids[split..]` can shrink
/// along `dx`: the distance does not change under a common translation, so with `c` the mean of the four
/// motions it shrinks at most at `max_{i<split} |dx_i − c| + max_{j≥split} |dx_j − c|` (the relative-motion bound
/// of additive CCD, Li et al. 2021), and at most at the two primitives' fastest speeds summed; the smaller of
/// the two. Pairs carried along together by a fold (most pairs in contact) close slowly by the first.
fn closing_speed(dx: &[f64], ids: [u32; 4], split: usize) -> f64 {
    let d = ids.map(|i| pos(dx, i));
    let c = 0.25 * (d[0] + d[1] + d[2] + d[3]);
    let largest =
        |r: &[DVec3], shift: DVec3| r.iter().map(|v| (*v - shift).length_squared()).fold(0.0, f64::max).sqrt();
    let relative = largest(&d[..split], c) + largest(&d[split..], c);
    let absolute = largest(&d[..split], DVec3::ZERO) + largest(&d[split..], DVec3::ZERO);
    relative.min(absolute)
}

/// The ray `x + α dx`, `α ≤ cap`, with the distance and closing speed of every list pair (in parallel, in list
/// order). `xi` is the thickness `ξ` and `reach` `ξ + ŝ`; `storage` is a previous ray, whose vectors are reused.
///
/// The speed is the absolute bound (the two primitives' fastest points, from per-vertex speeds computed once)
/// when that already keeps the pair beyond the reach and clear of the collision check along the whole ray, which
/// is all the speed is used for; otherwise the tighter [`closing_speed`]. So the pairs far along the ray (most of
/// the list, when the folds touch) cost four loads, not four square roots.
#[allow(clippy::too_many_arguments)]
fn ray(
    cache: &Cache,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    dx: &[f64],
    cap: f64,
    xi: f64,
    reach: f64,
    storage: Option<Ray>,
) -> Ray {
    // The distances start from the last energy evaluation's bounds when it was at `x` (it usually was: the
    // solver evaluated the gradient there), else from the closest points.
    let seen = &cache.seen;
    let seen = (seen.valid && seen.x == x).then_some(seen);
    let speed: Vec<f64> = dx
        .par_chunks_exact(3)
        .with_min_len(MIN_VERTICES_PER_JOB)
        .map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt())
        .collect();
    let loose_enough = |d0: f64, v: f64| cap * v <= (d0 - reach).min((1.0 - CCD_SCALE) * (d0 - xi));
    let pt = cache
        .pt
        .par_iter()
        .with_min_len(MIN_PAIRS_PER_JOB)
        .enumerate()
        .map(|(k, &[v, f])| {
            let face = faces[f as usize];
            let d0 = seen.map_or_else(|| pt_pair(x, faces, v, f).delta.length(), |s| s.pt[k]);
            let fastest =
                speed[v as usize] + speed[face[0] as usize].max(speed[face[1] as usize]).max(speed[face[2] as usize]);
            if loose_enough(d0, fastest) {
                [d0, fastest]
            } else {
                [d0, closing_speed(dx, [v, face[0], face[1], face[2]], 1)]
            }
        })
        .collect();
    let ee = cache
        .ee
        .par_iter()
        .with_min_len(MIN_PAIRS_PER_JOB)
        .enumerate()
        .map(|(k, &[a, b])| {
            let (ea, eb) = (edges[a as usize], edges[b as usize]);
            let d0 = seen.map_or_else(|| ee_pair(x, edges, a, b).delta.length(), |s| s.ee[k]);
            let fastest =
                speed[ea[0] as usize].max(speed[ea[1] as usize]) + speed[eb[0] as usize].max(speed[eb[1] as usize]);
            if loose_enough(d0, fastest) {
                [d0, fastest]
            } else {
                [d0, closing_speed(dx, [ea[0], ea[1], eb[0], eb[1]], 2)]
            }
        })
        .collect();
    // Maxima are exact in any order: coordinates in parallel.
    let x0_max = x.par_iter().with_min_len(ON_RAY_COORDINATES_PER_JOB).map(|a| a.abs()).reduce(|| 0.0, f64::max);
    // The largest `|d_j|` (NaN ignored) and the last coordinate of the largest in `f64::total_cmp`'s order (the
    // one `Iterator::max_by` picks): of two runs, the later one's unless it is smaller, so the same in any split.
    let later = |a: (usize, f64), b: (usize, f64)| if b.1.total_cmp(&a.1).is_lt() { a } else { b };
    let ((steepest, _), d_max) = dx
        .par_iter()
        .with_min_len(ON_RAY_COORDINATES_PER_JOB)
        .enumerate()
        .map(|(j, a)| ((j, a.abs()), a.abs()))
        .reduce(|| ((0, f64::NEG_INFINITY), 0.0), |(sa, ma), (sb, mb)| (later(sa, sb), ma.max(mb)));
    // The previous ray's storage, when there is one.
    let (mut x0, mut d) = storage.map_or_else(Default::default, |r| (r.x0, r.d));
    x0.clear();
    x0.extend_from_slice(x);
    d.clear();
    d.extend_from_slice(dx);
    Ray { x0, d, cap, pt, ee, x0_max, d_max, steepest }
}

/// The `α` for which `x` is the point `x0 + α d` of the cache's ray (to rounding: the line search computes its
/// trial points that way, and `α` is recovered from the component that moves most), if it is one.
fn on_ray(cache: &Cache, x: &[f64]) -> Option<f64> {
    let ray = cache.ray.as_ref()?;
    let (x0, d) = (&ray.x0, &ray.d);
    if x0.len() != x.len() || x.is_empty() {
        return None;
    }
    let (j, dj) = (ray.steepest, &d[ray.steepest]);
    if *dj == 0.0 {
        return None;
    }
    let alpha = (x[j] - x0[j]) / dj;
    // The recovered `α` carries the rounding of `x[j]` and `x0[j]`.
    let slop = 4.0 * f64::EPSILON * (x[j].abs() + x0[j].abs()) / dj.abs();
    if !(alpha >= -slop && alpha <= ray.cap + slop) {
        return None;
    }
    let alpha = alpha.clamp(0.0, ray.cap);
    let on = |((xi, ai), di): ((&f64, &f64), &f64)| {
        let step = alpha * di;
        (xi - (ai + step)).abs() <= 8.0 * f64::EPSILON * (ai.abs() + step.abs()) + 2.0 * slop * di.abs()
    };
    x.par_iter().with_min_len(ON_RAY_COORDINATES_PER_JOB).zip(x0).zip(d).all(on).then_some(alpha)
}

/// The fewest coordinates a parallel job of [`on_ray`]'s check takes (a few microseconds of work).
const ON_RAY_COORDINATES_PER_JOB: usize = 8192;

/// `max_v |x_v − x_ref,v|`: how far the pose has moved from the list's reference.
fn largest_motion(cache: &Cache, x: &[f64]) -> f64 {
    // A maximum is exact in any order: vertices in parallel.
    let d2 = x
        .par_chunks_exact(3)
        .with_min_len(MIN_VERTICES_PER_JOB)
        .zip(cache.x_ref.par_chunks_exact(3))
        .map(|(a, b)| {
            let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        })
        .reduce(|| 0.0, f64::max);
    d2.sqrt()
}

/// The largest `α` (at most `alpha`) for which every vertex of `x + α dx` stays within `radius` of the list's
/// reference pose (0 when a vertex of `x` is already outside).
fn ball_cap(cache: &Cache, x: &[f64], dx: &[f64], radius: f64, alpha: f64) -> f64 {
    let r2 = radius * radius;
    // Per vertex, the largest step keeping it inside (`None`: a still vertex already outside, which allows no
    // step at all); a minimum is exact in any order, so vertices go in parallel.
    let caps = x
        .par_chunks_exact(3)
        .with_min_len(MIN_VERTICES_PER_JOB)
        .zip(cache.x_ref.par_chunks_exact(3))
        .zip(dx.par_chunks_exact(3))
        .map(|((p, q), d)| {
            let r = DVec3::new(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
            let d = DVec3::new(d[0], d[1], d[2]);
            let dd = d.length_squared();
            if dd == 0.0 {
                return if r.length_squared() > r2 { None } else { Some(f64::INFINITY) };
            }
            // |r + α d|² = r2: the positive root (0 when the vertex starts outside).
            let rd = r.dot(d);
            let disc = (rd * rd - dd * (r.length_squared() - r2)).max(0.0);
            Some(((-rd + disc.sqrt()) / dd).max(0.0))
        })
        .try_reduce(|| f64::INFINITY, |a, b| Some(a.min(b)));
    caps.map_or(0.0, |c| alpha.min(c))
}

/// The Gauss–Newton blocks of every active pair at `x`, lumped onto its vertices, per vertex (`[xx, xy, xz, yy,
/// yz, zz]`), to add to the Hessian's diagonal blocks. Self-contact pairs come from a broad phase over the whole
/// surface; [`diagonal_blocks_cached`] takes them from a candidate list instead.
///
/// A pair's Gauss–Newton term is `h (c cᵀ) ⊗ n nᵀ` with `h = κ b''(s)` and `c` its four coefficients (module
/// docs); it couples vertices the sparsity pattern does not. Vertex `i` gets `h |c_i| (Σ_j |c_j|) n nᵀ`, which
/// bounds the term from above (`diag(|c| Σ|c|) − c cᵀ` is diagonally dominant) and is exact along the pair's own
/// mode: on `∇d = c ⊗ n` a preconditioned step lands on the minimum of the pair's quadratic. The diagonal of the
/// term alone (`h c_i²`) is four times too soft along that mode for a vertex over a triangle's centre, and made
/// every step of a pressed fold overshoot (the first trial cut back by the line search; on the touching step of
/// the benchmark's old, flat crumpling disk, 2,267 iterations and 4,754 evaluations against 1,682 and 2,864
/// lumped). An obstacle pair has one vertex with `c = 1`: its block is exact.
pub fn diagonal_blocks(model: &ContactModel, faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64]) -> Vec<[f64; 6]> {
    let mut blocks = vec![[0.0; 6]; x.len() / 3];
    obstacle_blocks(model, x, &mut blocks);
    if model.self_contact {
        let reach = model.thickness + model.band;
        let (pt, ee) = candidates(&mut Scratch::default(), faces, edges, x, mean_edge_length(edges, x), reach);
        self_blocks(model, faces, edges, x, &pt, &ee, &mut blocks);
    }
    blocks
}

/// [`diagonal_blocks`] with the self-contact pairs taken from `cache`'s candidate list (brought up to date at `x`
/// first, as an energy evaluation would): the same pairs, without a broad phase over the whole surface, summed in
/// list order. `cache.times.hessian_s` gains the time spent (part of the contact's share of a step), but for a
/// rebuild's.
pub fn diagonal_blocks_cached(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    cache: &mut Cache,
) -> Vec<[f64; 6]> {
    timed(
        cache,
        |t| &mut t.hessian_s,
        |cache| {
            let mut blocks = vec![[0.0; 6]; x.len() / 3];
            obstacle_blocks(model, x, &mut blocks);
            if model.self_contact {
                refresh(
                    cache,
                    faces,
                    edges,
                    x,
                    model.thickness + model.band,
                    margin_of(model),
                    model.affine_validity,
                    Rebuild::IfStale,
                );
                self_blocks(model, faces, edges, x, &cache.pt, &cache.ee, &mut blocks);
            }
            blocks
        },
    )
}

/// Adds `k c² n nᵀ` to `blocks[v]` (packed `[xx, xy, xz, yy, yz, zz]`).
fn put_block(blocks: &mut [[f64; 6]], v: u32, k: f64, n: DVec3) {
    let b = &mut blocks[v as usize];
    b[0] += k * n.x * n.x;
    b[1] += k * n.x * n.y;
    b[2] += k * n.x * n.z;
    b[3] += k * n.y * n.y;
    b[4] += k * n.y * n.z;
    b[5] += k * n.z * n.z;
}

/// The obstacles' Gauss–Newton blocks of [`diagonal_blocks`], added to `blocks`.
fn obstacle_blocks(model: &ContactModel, x: &[f64], blocks: &mut [[f64; 6]]) {
    let (xi, band, kappa) = (model.thickness, model.band, model.kappa);
    for (v, d, normal) in obstacle_pairs(model, x, xi + band) {
        if let Some((_, _, h)) = barrier(d - xi, band) {
            put_block(blocks, v, kappa * h, normal);
        }
    }
}

/// The self-contact Gauss–Newton blocks of [`diagonal_blocks`] over the pairs `pt` and `ee` (those within the
/// reach count), added to `blocks`: the pairs' closest points in parallel over fixed chunks, the blocks added in
/// list order (the same bits whatever the thread count).
#[allow(clippy::too_many_arguments)]
fn self_blocks(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    pt: &[[u32; 2]],
    ee: &[[u32; 2]],
    blocks: &mut [[f64; 6]],
) {
    const CHUNK: usize = 2048;
    // Per chunk of a list, its active pairs with `κ b''(s)`; `near` is the pair's geometry unless its bounding
    // spheres are beyond the reach.
    fn active<T: Sync>(
        list: &[T],
        near: impl Fn(&T) -> Option<PairGeometry> + Sync,
        (xi, band, kappa): (f64, f64, f64),
    ) -> Vec<Vec<(PairGeometry, f64)>> {
        list.par_chunks(CHUNK)
            .map(|chunk| {
                chunk
                    .iter()
                    .filter_map(&near)
                    .filter_map(|pair| {
                        let d = pair.delta.length();
                        barrier(d - xi, band).filter(|_| d < xi + band).map(|(_, _, h)| (pair, kappa * h))
                    })
                    .collect()
            })
            .collect()
    }
    let constants = (model.thickness, model.band, model.kappa);
    let reach = model.thickness + model.band;
    let pt_parts = active(
        pt,
        |&[v, f]| (pt_distance_lower_bound(x, faces, v, f) < reach).then(|| pt_pair(x, faces, v, f)),
        constants,
    );
    let ee_parts = active(
        ee,
        |&[a, b]| (ee_distance_lower_bound(x, edges, a, b) < reach).then(|| ee_pair(x, edges, a, b)),
        constants,
    );
    for (pair, h) in pt_parts.into_iter().chain(ee_parts).flatten() {
        let n = pair.delta / pair.delta.length();
        // The lumped diagonal of `h c cᵀ`: `h |c_i| Σ_j |c_j|` (see `diagonal_blocks`).
        let sum: f64 = pair.coef.iter().map(|c| c.abs()).sum();
        for (v, c) in pair.ids.iter().zip(pair.coef) {
            put_block(blocks, *v, h * c.abs() * sum, n);
        }
    }
}

/// The continuous collision check: the largest `α ≤ alpha_max` such that moving along `dx` from `x` by any step
/// up to `α` closes no gap (each pair keeps at least a tenth of its gap); with self-contact, at most
/// four times `alpha_first` (positive: the line search's first trial).
///
/// With self-contact the step also keeps every pair missing from `cache`'s candidate list beyond `ξ + ŝ` along
/// the whole (straight) path: it stays within the plain Verlet rule (every vertex within half the margin `m` of
/// the pose at which the list was built) or, beyond it, within the patch bound of the motion relative to nearby
/// surface (module `patches`). The list is rebuilt at `x` first when it would cap the step short of
/// `alpha_first`, the line search's first trial (which it usually accepts), and `x` has used more than half of
/// its room: a rebuild costs about as much as a dozen energy evaluations, and a cap beyond the first trial only
/// limits how far the search may extrapolate (`alpha_max` is often `+∞`; when it was the yardstick, the 10k
/// crumpling disk rebuilt its list 193 times before its folds touch, against 107). So only the list's pairs need
/// the CCD, and the energy evaluations of the line search that follows reuse the same list, skipping the pairs
/// that cannot have closed to the reach by their trial point. `cache.times` gains the time spent.
#[allow(clippy::too_many_arguments)]
pub fn max_step(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    dx: &[f64],
    alpha_first: f64,
    alpha_max: f64,
    cache: &mut Cache,
) -> f64 {
    timed(
        cache,
        |t| &mut t.validity_s,
        |cache| max_step_inner(model, faces, edges, x, dx, alpha_first, alpha_max, cache),
    )
}

#[allow(clippy::too_many_arguments)]
fn max_step_inner(
    model: &ContactModel,
    faces: &[[u32; 3]],
    edges: &[[u32; 2]],
    x: &[f64],
    dx: &[f64],
    alpha_first: f64,
    alpha_max: f64,
    cache: &mut Cache,
) -> f64 {
    let xi = model.thickness;
    let n = x.len() / 3;
    let mut alpha = alpha_max;
    // Nothing moves (no vertex has a step of positive length).
    if !(0..n as u32).any(|v| pos(dx, v).length_squared() > 0.0) {
        return alpha;
    }
    if model.self_contact {
        alpha = alpha.min(EXTRAPOLATION * alpha_first);
        let (reach, new_margin) = (xi + model.band, margin_of(model));
        let affine = model.affine_validity;
        let rebuilt = refresh(cache, faces, edges, x, reach, new_margin, affine, Rebuild::IfStale);
        let margin = cache.margin;
        // The plain rule first (cheap); beyond it, the patch bound (never smaller, see [`patches`]). The slack is
        // the patch bound's, or the plain rule's `m − 2 max |x − x_ref|` (its slack for far patch pairs).
        let cap = |cache: &Cache| {
            let plain = ball_cap(cache, x, dx, 0.5 * cache.margin, alpha);
            if plain >= alpha {
                return (plain, cache.margin);
            }
            if !affine {
                return (plain, cache.margin - 2.0 * largest_motion(cache, x));
            }
            let b = cache.patches.bound(&cache.x_ref, x, Some(dx), alpha);
            (plain.max(b.cap), b.slack)
        };
        let (mut capped, slack) = cap(cache);
        // Rebuild rather than take a step shorter than the first trial when the list has used up half its room.
        if capped < alpha_first.min(alpha) && !rebuilt && slack < 0.5 * margin {
            refresh(cache, faces, edges, x, reach, new_margin, affine, Rebuild::Room);
            capped = cap(cache).0;
        }
        alpha = capped;
        let storage = cache.ray.take();
        cache.ray = Some(ray(cache, faces, edges, x, dx, alpha, xi, reach, storage));
    }
    let started = std::time::Instant::now();
    for o in model.obstacles.iter() {
        let convex = o.is_convex();
        for v in 0..n as u32 {
            let (p, d) = (pos(x, v), pos(dx, v));
            let speed = d.length();
            if speed == 0.0 || o.distance_lower_bound(p) - alpha * speed > xi {
                continue;
            }
            let t = if convex {
                geometry::convex_point_ccd(p, d, xi, CCD_SCALE, alpha, |q| o.signed_distance(q))
            } else {
                let dist = |q: &[DVec3; 4]| o.signed_distance(q[0]).0;
                let pts = [p, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO];
                let dxs = [d, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO];
                geometry::accd(pts, dxs, 1, xi, CCD_SCALE, alpha, dist)
            };
            alpha = alpha.min(t);
        }
    }
    if let (true, Some(ray)) = (model.self_contact, cache.ray.as_ref()) {
        // The minimum is exact in any order, so the pairs run in parallel with a deterministic result.
        let t_max = alpha;
        // A pair that closes at most at speed `v` keeps `CCD_SCALE` of its gap when `(1 − CCD_SCALE)(d₀ − ξ) ≥
        // t_max v`: no CCD needed.
        let safe = |[d0, v]: [f64; 2]| (1.0 - CCD_SCALE) * (d0 - xi) >= t_max * v;
        let pt = cache
            .pt
            .par_iter()
            .with_min_len(MIN_PAIRS_PER_JOB)
            .zip(&ray.pt)
            .map(|(&[v, f], &bound)| {
                if safe(bound) {
                    return t_max;
                }
                let face = faces[f as usize];
                let ids = [v, face[0], face[1], face[2]];
                let dist = |q: &[DVec3; 4]| geometry::point_triangle_distance(q[0], q[1], q[2], q[3]);
                geometry::accd(ids.map(|i| pos(x, i)), ids.map(|i| pos(dx, i)), 1, xi, CCD_SCALE, t_max, dist)
            })
            .reduce(|| t_max, f64::min);
        let ee = cache
            .ee
            .par_iter()
            .with_min_len(MIN_PAIRS_PER_JOB)
            .zip(&ray.ee)
            .map(|(&[ea, eb], &bound)| {
                if safe(bound) {
                    return t_max;
                }
                let (a, b) = (edges[ea as usize], edges[eb as usize]);
                let ids = [a[0], a[1], b[0], b[1]];
                let dist = |q: &[DVec3; 4]| geometry::segment_segment_distance(q[0], q[1], q[2], q[3]);
                geometry::accd(ids.map(|i| pos(x, i)), ids.map(|i| pos(dx, i)), 2, xi, CCD_SCALE, t_max, dist)
            })
            .reduce(|| t_max, f64::min);
        alpha = pt.min(ee);
    }
    cache.times.ccd_s += started.elapsed().as_secs_f64();
    alpha
}

/// The pairs of triangles sharing no vertex that intersect at pose `x` (exact triangle–triangle test on the
/// candidates of a broad phase), each `(f, g)` with `f < g`. The check behind "the surface never passes through
/// itself".
pub fn intersecting_triangle_pairs(faces: &[[u32; 3]], x: &[f64]) -> Vec<(usize, usize)> {
    let tri = |f: &[u32; 3]| f.map(|v| pos(x, v));
    let boxes: Vec<Aabb> = faces.iter().map(|f| Aabb::around(&tri(f).map(|p| p.to_array()), 0.0)).collect();
    let mut edge_sum = 0.0;
    for f in faces {
        let t = tri(f);
        edge_sum += (t[0] - t[1]).length() + (t[1] - t[2]).length() + (t[2] - t[0]).length();
    }
    let cell = if faces.is_empty() { 1.0 } else { (0.25 * edge_sum / (3.0 * faces.len() as f64)).max(1e-12) };
    self_overlapping_pairs_par(&boxes, cell, |i, j| {
        let (a, b) = (faces[i], faces[j]);
        !a.iter().any(|v| b.contains(v)) && geometry::triangles_intersect(tri(&a), tri(&b))
    })
    .into_iter()
    .map(|[i, j]| (i as usize, j as usize))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_keeps_exactly_the_pairs_closer_than_its_limit() {
        // Random vertex–triangle and edge–edge pairs, a third of them flattened into one plane (where the pairs
        // beside each other on a smooth surface lie), some with parallel edges, a vertex on a centroid or a
        // degenerate triangle: the cheap bounds never reject a pair the exact distance keeps, and the test agrees
        // with the exact distance.
        let mut rng = crate::run::Lcg::new(11);
        let mut rnd = || 0.5 * rng.sym();
        let (faces, edges) = ([[1u32, 2, 3]], [[0u32, 1], [2, 3]]);
        let (mut kept, mut cases) = ([0usize; 2], 0);
        for k in 0..20_000 {
            let mut x: Vec<f64> = (0..12).map(|_| rnd()).collect();
            match k % 6 {
                0 | 1 => (0..4).for_each(|v| x[3 * v + 2] = 0.0),
                2 => {
                    // Parallel edges.
                    let s = 0.5 + rnd();
                    for a in 0..3 {
                        x[9 + a] = x[6 + a] + s * (x[3 + a] - x[a]);
                    }
                }
                3 => {
                    // The vertex at the triangle's centroid, or the triangle collapsed onto a segment.
                    for a in 0..3 {
                        if k % 12 == 3 {
                            x[a] = (x[3 + a] + x[6 + a] + x[9 + a]) / 3.0;
                        } else {
                            x[9 + a] = 0.5 * (x[3 + a] + x[6 + a]);
                        }
                    }
                }
                _ => {}
            }
            let limit = 0.05 + 0.4 * (rnd() + 0.5);
            let near = Near::new(&faces, &edges, &x, limit);
            let d_pt = pt_pair(&x, &faces, 0, 0).delta.length();
            let d_ee = ee_pair(&x, &edges, 0, 1).delta.length();
            assert_eq!(near.pt(&x, &faces, 0, 0), d_pt < limit, "case {k}: vertex–triangle at {d_pt} of {limit}");
            assert_eq!(near.ee(&x, &edges, 0, 1), d_ee < limit, "case {k}: edge–edge at {d_ee} of {limit}");
            kept[0] += usize::from(d_pt < limit);
            kept[1] += usize::from(d_ee < limit);
            cases += 1;
        }
        // Both outcomes occur often for both kinds.
        assert!(kept.iter().all(|&n| n > cases / 10 && n < cases * 9 / 10), "{kept:?} of {cases}");
    }

    #[test]
    fn closing_speed_bounds_how_fast_a_pair_closes() {
        // Random point–triangle and edge–edge pairs under random straight motions with a large common drift
        // (where the relative bound is far below the absolute one): the distance at `α` is never below
        // `d₀ − α v`.
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut tight, mut pairs) = (0, 0);
        for _ in 0..2000 {
            let x: Vec<f64> = (0..12).map(|_| rnd()).collect();
            let drift = [5.0 * rnd(), 5.0 * rnd(), 5.0 * rnd()];
            let dx: Vec<f64> = (0..12).map(|i| drift[i % 3] + rnd()).collect();
            let faces = [[1u32, 2, 3]];
            let edges = [[0u32, 1], [2, 3]];
            for (split, d0) in
                [(1, pt_pair(&x, &faces, 0, 0).delta.length()), (2, ee_pair(&x, &edges, 0, 1).delta.length())]
            {
                let v = closing_speed(&dx, [0, 1, 2, 3], split);
                let absolute = if split == 1 {
                    pos(&dx, 0).length() + (1..4).map(|i| pos(&dx, i).length()).fold(0.0, f64::max)
                } else {
                    pos(&dx, 0).length().max(pos(&dx, 1).length()) + pos(&dx, 2).length().max(pos(&dx, 3).length())
                };
                assert!(v <= absolute + 1e-12);
                tight += usize::from(v < 0.5 * absolute);
                pairs += 1;
                for k in 1..=20 {
                    let a = 0.05 * k as f64;
                    let at: Vec<f64> = x.iter().zip(&dx).map(|(p, d)| p + a * d).collect();
                    let d = if split == 1 {
                        pt_pair(&at, &faces, 0, 0).delta.length()
                    } else {
                        ee_pair(&at, &edges, 0, 1).delta.length()
                    };
                    assert!(d >= d0 - a * v - 1e-12, "closer than the bound: {d} < {d0} − {a} · {v}");
                }
            }
        }
        assert!(tight > pairs / 2, "the relative bound should be the tighter one under drift: {tight} of {pairs}");
    }
}
