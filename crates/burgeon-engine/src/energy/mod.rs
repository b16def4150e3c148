//! The deformation energy `E = E_membrane + E_bending + E_pressure` of §3.2, with analytic gradients.
//!
//! House style (after libshell): the reference state is plain data ([`RestState`] + [`Topology`]), apart from the
//! current pose `x` (a flat `[x0, y0, z0, x1, …]` slice); each term is a small per-element kernel with an optional
//! gradient output, and [`EnergyModel::evaluate`] is the one assembler the solver calls.
//!
//! * [`membrane`]: constant-strain triangles, Green strain, St Venant–Kirchhoff.
//! * [`bending`]: `k_b Σ_v Ā_v (κ_v − κ̄_v)²` with the signed discrete mean curvature and mixed Voronoi area.
//! * [`pressure`]: the paper's normal-stress term, linear within a solver sub-step.
//!
//! The membrane and bending kernels are written once, generic over the number type (`lanes`): the assembler runs
//! them on four faces (or vertices) at a time, in SIMD lanes where the CPU has them, with the bits of one at a time.

pub mod attach;
pub mod bending;
pub mod hessian;
mod lanes;
pub mod membrane;
pub mod pressure;

use rayon::prelude::*;

use crate::material::Stiffness;
use lanes::{F4, LANES, Real};

/// Connectivity of a compact triangle mesh, as the energies need it.
///
/// Built from a [`burgeon_mesh::Mesh`] after `compact()`, so every index is dense.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Topology {
    /// Number of vertices `N`; poses have `3N` coordinates.
    pub vertex_count: usize,
    /// Number of edges.
    pub edge_count: usize,
    /// Triangles as counter-clockwise vertex triples.
    pub faces: Vec<[u32; 3]>,
    /// For each face, the edge opposite each corner: `face_edges[f][i]` joins corners `i+1` and `i+2`.
    pub face_edges: Vec<[u32; 3]>,
    /// Edge end points.
    pub edges: Vec<[u32; 2]>,
    /// Whether each vertex lies on a boundary loop.
    pub boundary: Vec<bool>,
    /// The chunked scatter layout of the face passes, derived from `faces` by
    /// [`rebuild_incidence`](Self::rebuild_incidence) (the constructors call it); while it is not built the passes
    /// scatter serially.
    pub chunks: FaceChunks,
}

impl Topology {
    /// Builds the connectivity of an oriented manifold triangle list: edges are numbered in order of first
    /// appearance, and a vertex is on the boundary when one of its edges has a single face.
    pub fn from_faces(vertex_count: usize, faces: &[[u32; 3]]) -> Self {
        let mut index: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        let mut edges = Vec::new();
        let mut uses: Vec<u32> = Vec::new();
        let mut face_edges = Vec::with_capacity(faces.len());
        for f in faces {
            let mut fe = [0u32; 3];
            for i in 0..3 {
                let (a, b) = (f[(i + 1) % 3], f[(i + 2) % 3]);
                let key = (a.min(b), a.max(b));
                let id = *index.entry(key).or_insert_with(|| {
                    edges.push([key.0, key.1]);
                    uses.push(0);
                    (edges.len() - 1) as u32
                });
                uses[id as usize] += 1;
                fe[i] = id;
            }
            face_edges.push(fe);
        }
        let mut boundary = vec![false; vertex_count];
        for (e, &u) in edges.iter().zip(&uses) {
            if u == 1 {
                boundary[e[0] as usize] = true;
                boundary[e[1] as usize] = true;
            }
        }
        let mut t = Self {
            vertex_count,
            edge_count: edges.len(),
            faces: faces.to_vec(),
            face_edges,
            edges,
            boundary,
            ..Self::default()
        };
        t.rebuild_incidence();
        t
    }

    /// Recomputes [`chunks`](Self::chunks) from `faces` (`O(V + F)`); call it after changing `faces` by hand.
    ///
    /// # Panics
    /// If a face names a vertex `≥ vertex_count`, or there are `2³²` corners or more.
    pub fn rebuild_incidence(&mut self) {
        self.chunks = FaceChunks::new(self.vertex_count, &self.faces);
    }

    /// Whether [`chunks`](Self::chunks) matches the current face and vertex counts.
    pub fn incidence_is_built(&self) -> bool {
        self.chunks.vertex_ptr.len() == self.vertex_count + 1 && self.chunks.corner_slot.len() == 3 * self.faces.len()
    }

    /// Current length of every edge at pose `x`.
    pub fn edge_lengths(&self, x: &[f64]) -> Vec<f64> {
        self.edges
            .iter()
            .map(|&[a, b]| {
                let d = sub(load(x, b), load(x, a));
                dot(d, d).sqrt()
            })
            .collect()
    }
}

/// The chunked scatter layout of the face passes (§3.3's energy and gradient on several threads, the same bits on
/// any number): faces are cut into chunks of [`FACE_CHUNK`] consecutive faces; each chunk adds its faces'
/// contributions, in face order, into its own *slots*, one per distinct vertex it touches; then every vertex sums
/// its slots in chunk order. The grouping depends on the mesh only, so the sums do too, whether the chunks run
/// in order or concurrently.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FaceChunks {
    /// Chunk `c`'s slots are `slot_ptr[c]..slot_ptr[c + 1]`.
    slot_ptr: Vec<u32>,
    /// The slot of each face corner (`3 f + c`).
    corner_slot: Vec<u32>,
    /// Vertex `v`'s slots, in chunk order, are `vertex_slots[vertex_ptr[v]..vertex_ptr[v + 1]]`.
    vertex_ptr: Vec<u32>,
    vertex_slots: Vec<u32>,
}

impl FaceChunks {
    /// The layout of `faces` over `vertex_count` vertices.
    ///
    /// # Panics
    /// If a face names a vertex `≥ vertex_count`, or there are `2³²` corners or more.
    pub fn new(vertex_count: usize, faces: &[[u32; 3]]) -> Self {
        assert!(3 * faces.len() < u32::MAX as usize, "FaceChunks: too many faces for u32 slots");
        let mut last_chunk = vec![u32::MAX; vertex_count];
        let mut slot_of = vec![0u32; vertex_count];
        let mut slot_vertex: Vec<u32> = Vec::new();
        let mut slot_ptr = vec![0u32];
        let mut corner_slot = Vec::with_capacity(3 * faces.len());
        for (c, fs) in faces.chunks(FACE_CHUNK).enumerate() {
            for f in fs {
                for &v in f {
                    let vi = v as usize;
                    assert!(vi < vertex_count, "FaceChunks: a face names vertex {v} of {vertex_count}");
                    if last_chunk[vi] != c as u32 {
                        last_chunk[vi] = c as u32;
                        slot_of[vi] = slot_vertex.len() as u32;
                        slot_vertex.push(v);
                    }
                    corner_slot.push(slot_of[vi]);
                }
            }
            slot_ptr.push(slot_vertex.len() as u32);
        }
        let mut vertex_ptr = vec![0u32; vertex_count + 1];
        for &v in &slot_vertex {
            vertex_ptr[v as usize + 1] += 1;
        }
        for v in 0..vertex_count {
            vertex_ptr[v + 1] += vertex_ptr[v];
        }
        let mut next = vertex_ptr.clone();
        let mut vertex_slots = vec![0u32; slot_vertex.len()];
        for (slot, &v) in slot_vertex.iter().enumerate() {
            let n = &mut next[v as usize];
            vertex_slots[*n as usize] = slot as u32;
            *n += 1;
        }
        Self { slot_ptr, corner_slot, vertex_ptr, vertex_slots }
    }

    /// Number of slots.
    fn slot_count(&self) -> usize {
        self.slot_ptr.last().map_or(0, |&s| s as usize)
    }

    /// Splits a slot buffer into the chunks' parts.
    fn split<'a, T>(&self, mut slots: &'a mut [T]) -> Vec<&'a mut [T]> {
        let mut out = Vec::with_capacity(self.slot_ptr.len().saturating_sub(1));
        for w in self.slot_ptr.windows(2) {
            let (a, b) = slots.split_at_mut((w[1] - w[0]) as usize);
            out.push(a);
            slots = b;
        }
        out
    }

    /// Vertex `v`'s slots, in chunk order.
    #[inline(always)]
    pub(crate) fn slots_of(&self, v: usize) -> &[u32] {
        &self.vertex_slots[self.vertex_ptr[v] as usize..self.vertex_ptr[v + 1] as usize]
    }
}

/// The reference state of §2: rest edge lengths `l̄_e` and rest mean curvatures `κ̄_v`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RestState {
    /// Rest length `l̄_e` of each edge.
    pub rest_len: Vec<f64>,
    /// Rest mean curvature `κ̄_v = (κ1 + κ2)/2` of each vertex (positive on a sphere with outward faces).
    pub rest_curv: Vec<f64>,
}

/// `φ_min`: the smallest supplement of a rest triangle's largest angle ([`RestTriangle::admissible_lengths`]),
/// 1°. A mesh triangle that flat is a remeshing failure or a growth field too sharp for the mesh, never a shape.
pub const MIN_REST_ANGLE: f64 = std::f64::consts::PI / 180.0;

/// Rest metric of one triangle laid out from its three rest lengths.
///
/// With corners 0, 1, 2 and rest lengths `l̄01, l̄02, l̄12`: `ā11 = l̄01²`, `ā22 = l̄02²`,
/// `ā12 = (l̄01² + l̄02² − l̄12²)/2`, rest area `Ā_t = ½ √det ā`. Stores `ā⁻¹` as `[inv11, inv12, inv22]` and
/// `Ā_t` only (32 bytes: the membrane pass streams one per face); the rest cotangents are [`RestTriangle::cot`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RestTriangle {
    /// `ā⁻¹` as `[inv11, inv12, inv22]`.
    pub metric_inv: [f64; 3],
    /// Rest area `Ā_t`.
    pub area: f64,
}

impl RestTriangle {
    /// Lays out a triangle from rest lengths `l[i]` of the edges opposite corners `i`, after
    /// [`admissible_lengths`](Self::admissible_lengths).
    ///
    /// A triple that is still degenerate (a zero length) is given a tiny positive area rather than a NaN, so the
    /// energy stays finite.
    pub fn from_lengths(l: [f64; 3]) -> Self {
        Self::layout(Self::admissible_lengths(l))
    }

    /// The layout of lengths already [admissible](Self::admissible_lengths).
    fn layout([l12, l02, l01]: [f64; 3]) -> Self {
        let a11 = l01 * l01;
        let a22 = l02 * l02;
        let a12 = 0.5 * (a11 + a22 - l12 * l12);
        let det_raw = a11 * a22 - a12 * a12;
        let floor = 1e-12 * (a11 + a22) * (a11 + a22);
        let det = det_raw.max(floor).max(f64::MIN_POSITIVE);
        Self { metric_inv: [a22 / det, -a12 / det, a11 / det], area: 0.5 * det.sqrt() }
    }

    /// The rest lengths the triangle is laid out from: `l` itself unless its largest angle would exceed
    /// `π − φ_min` ([`MIN_REST_ANGLE`]), or the triple violates the triangle inequality, which strongly
    /// anisotropic growth that varies across a triangle can cause (each edge grows by its own stretch, §3.1).
    /// Then the longest length `L` is shortened to the one giving that angle against the other two `p, q`:
    /// `L² = p² + q² + 2 p q cos φ_min`.
    ///
    /// Without this, a violated triple was laid out with an area floored at `10⁻⁶` of its size, and its membrane
    /// stiffness (∝ `ā⁻¹`) grew by some `10¹²`: one such triangle made the solve fail and could fling a vertex
    /// across the scene (pinned by `an_inconsistent_rest_triangle_has_a_bounded_stiffness`). Every triangle of a
    /// valid metric with angles below `π − φ_min` is laid out exactly as before. Only the layout changes: the
    /// edges keep their rest lengths, so growth goes on accumulating in them.
    pub fn admissible_lengths(l: [f64; 3]) -> [f64; 3] {
        let i = if l[0] >= l[1] && l[0] >= l[2] {
            0
        } else if l[1] >= l[2] {
            1
        } else {
            2
        };
        let (p, q) = (l[(i + 1) % 3], l[(i + 2) % 3]);
        if !(p > 0.0 && q > 0.0) {
            return l;
        }
        let longest = (p * p + q * q + 2.0 * p * q * MIN_REST_ANGLE.cos()).sqrt();
        let mut out = l;
        if !(l[i] <= longest) {
            out[i] = longest;
        }
        out
    }

    /// Rest-state cotangents of the three corners for the rest lengths `l` it was laid out from,
    /// `cot_i = (l̄ij² + l̄ik² − l̄jk²)/(4 Ā_t)`.
    pub fn cot(&self, l: [f64; 3]) -> [f64; 3] {
        let sq = [l[0] * l[0], l[1] * l[1], l[2] * l[2]];
        let a4 = 4.0 * self.area;
        [(sq[1] + sq[2] - sq[0]) / a4, (sq[0] + sq[2] - sq[1]) / a4, (sq[0] + sq[1] - sq[2]) / a4]
    }

    /// Mixed Voronoi areas (Meyer et al. 2003) of the three corners in the rest layout.
    pub fn mixed_areas(&self, l: [f64; 3]) -> [f64; 3] {
        let sq = [l[0] * l[0], l[1] * l[1], l[2] * l[2]];
        mixed_areas_from(self.cot(l), sq, self.area)
    }
}

/// Mixed Voronoi areas of the corners of a triangle from its corner cotangents, the squared lengths of the edges
/// opposite each corner and its area: circumcentric for a non-obtuse triangle
/// (`A_i = (|e_ij|² cot_k + |e_ik|² cot_j)/8`), otherwise half the area to the obtuse corner and a quarter to the
/// others.
pub fn mixed_areas_from(cot: [f64; 3], sq_opp: [f64; 3], area: f64) -> [f64; 3] {
    mixed_areas(cot, sq_opp, area)
}

/// [`mixed_areas_from`] for one face or four in lanes: both cases are computed and the right one selected.
#[inline(always)]
pub(crate) fn mixed_areas<T: Real>(cot: [T; 3], sq_opp: [T; 3], area: T) -> [T; 3] {
    let zero = T::splat(0.0);
    let obtuse = [cot[0].lt(zero), cot[1].lt(zero), cot[2].lt(zero)];
    let any = T::or(T::or(obtuse[0], obtuse[1]), obtuse[2]);
    let (half, quarter) = (T::splat(0.5) * area, T::splat(0.25) * area);
    let eighth = T::splat(8.0);
    // |e_ij|² is the edge opposite k.
    let circ = [
        (sq_opp[2] * cot[2] + sq_opp[1] * cot[1]) / eighth,
        (sq_opp[2] * cot[2] + sq_opp[0] * cot[0]) / eighth,
        (sq_opp[1] * cot[1] + sq_opp[0] * cot[0]) / eighth,
    ];
    std::array::from_fn(|i| T::select(any, T::select(obtuse[i], half, quarter), circ[i]))
}

/// Energy parts, as reported in `summary.json`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyParts {
    /// `E_membrane`.
    pub membrane: f64,
    /// `E_bending`.
    pub bending: f64,
    /// `E_pressure` (negative when the normal forces do work).
    pub pressure: f64,
    /// Energy of the soft attachments' springs.
    pub attachment: f64,
    /// Potential energy of gravity, `−Σ_v ρ_A Ā_v g·x_v` (0 without gravity).
    pub gravity: f64,
    /// Contact barriers ([`crate::contact`]): obstacles and self-contact; `+∞` when a gap is closed.
    pub contact: f64,
}

impl EnergyParts {
    /// `E_membrane + E_bending + E_pressure`.
    pub fn total(&self) -> f64 {
        self.membrane + self.bending + self.pressure + self.attachment + self.gravity + self.contact
    }
}

/// Scratch buffers reused across evaluations (the bending term's per-vertex accumulators and adjoints).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub(crate) bending: bending::Accumulators,
    pub(crate) faces: FaceBuffers,
    /// The self-contact candidate list kept between evaluations.
    pub contact: crate::contact::Cache,
}

/// Gravity, a load on every vertex proportional to its rest area: energy `−Σ_v ρ_A Ā_v g·x_v`, gradient
/// `−ρ_A Ā_v g` (constant), no Hessian. With it a sheet sags, drapes and rests on obstacles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity {
    /// Acceleration `g` (scene units per time²), e.g. `[0, −9.81, 0]`.
    pub acceleration: [f64; 3],
    /// Mass per unit rest area `ρ_A` (`ρ h` of the sheet).
    pub areal_density: f64,
}

/// Everything the energy needs apart from the pose: connectivity, rest triangles, rest vertex areas and rest
/// curvatures, stiffness, and the frozen pressure load of the current sub-step.
#[derive(Clone, Debug, Default)]
pub struct EnergyModel {
    /// Connectivity.
    pub topology: Topology,
    /// Rest layout of each face.
    pub rest_faces: Vec<RestTriangle>,
    /// Rest mixed Voronoi area `Ā_v` of each vertex (sum over its faces' rest layouts).
    pub rest_vertex_area: Vec<f64>,
    /// Rest mean curvature `κ̄_v`.
    pub rest_curv: Vec<f64>,
    /// Per-face multiplier of the membrane stiffness (1 = the material's).
    pub face_stiffness: Vec<f64>,
    /// Per-vertex rigidity `r_v ≥ 0`, a painted stiffness multiplier (§4.2's painted tools applied to the
    /// material instead of the growth); empty means `r_v = 1` everywhere, otherwise one entry per vertex.
    ///
    /// Membrane: face `t` with corners `a, b, c` has its Lamé constants `λ, μ` multiplied by the mean
    /// `(r_a + r_b + r_c)/3` (on top of [`face_stiffness`](Self::face_stiffness)). Bending: vertex `v`'s term
    /// `k_b Ā_v (H_v − H̄_v)²` is multiplied by `r_v`. The pressure load is unchanged. Applied alike by
    /// [`evaluate`](Self::evaluate) and every [`hessian`] mode. Not touched by [`update_rest`](Self::update_rest):
    /// whoever changes the vertex count sets it again.
    pub rigidity: Vec<f64>,
    /// Lamé constants and bending stiffness.
    pub stiffness: Stiffness,
    /// Pressure load frozen for the current sub-step, if the term is on.
    pub pressure: Option<pressure::PressureLoad>,
    /// Held vertices (attachments, [`attach`]): soft springs add energy, hard holds project the gradient and
    /// the Hessian. Empty by default.
    pub held: Vec<attach::Held>,
    /// Gravity, if on.
    pub gravity: Option<Gravity>,
    /// Obstacles and self-contact, if any ([`crate::contact`]).
    pub contact: Option<crate::contact::ContactModel>,
}

impl EnergyModel {
    /// Builds the model from connectivity and reference state (derived rest areas are computed here).
    pub fn new(topology: Topology, rest: &RestState, stiffness: Stiffness) -> Self {
        let mut m = Self { face_stiffness: vec![1.0; topology.faces.len()], topology, stiffness, ..Self::default() };
        m.update_rest(rest);
        m
    }

    /// Recomputes the rest triangles and rest vertex areas after the rest lengths or curvatures changed.
    pub fn update_rest(&mut self, rest: &RestState) {
        let t = &self.topology;
        self.rest_faces.clear();
        self.rest_vertex_area.clear();
        self.rest_vertex_area.resize(t.vertex_count, 0.0);
        for (f, fe) in t.faces.iter().zip(&t.face_edges) {
            // The cotangents of the mixed areas are those of the lengths the triangle is laid out from.
            let l = RestTriangle::admissible_lengths(fe.map(|e| rest.rest_len[e as usize]));
            let rt = RestTriangle::layout(l);
            let a = rt.mixed_areas(l);
            for i in 0..3 {
                self.rest_vertex_area[f[i] as usize] += a[i];
            }
            self.rest_faces.push(rt);
        }
        self.rest_curv.clone_from(&rest.rest_curv);
        self.face_stiffness.resize(t.faces.len(), 1.0);
    }

    /// Number of pose coordinates, `3N`.
    pub fn dim(&self) -> usize {
        3 * self.topology.vertex_count
    }

    /// Evaluates the energy at pose `x`; when `grad` is given it is overwritten with `∂E/∂x`.
    ///
    /// Fused assembly (same kernels as [`membrane::energy`] and [`bending::energy`]): with a gradient, one face
    /// pass accumulates the bending sums, a vertex pass turns them into adjoints in place, and a second face pass
    /// computes the membrane energy and gradient and back-propagates the bending adjoints, scattering each face's
    /// total gradient once. Without a gradient, one face pass does both energies' forward work.
    pub fn evaluate(&self, x: &[f64], mut grad: Option<&mut [f64]>, scratch: &mut Scratch) -> EnergyParts {
        let bend = self.stiffness.k_bend != 0.0;
        let acc = &mut scratch.bending;
        let fb = &mut scratch.faces;
        let n = self.topology.vertex_count;
        // With the chunk layout built, the forward pass leaves the bending sums in the chunk slots and the vertex
        // pass gathers them (so `acc` needs no zeroing); otherwise they are scattered into a zeroed `acc`.
        let chunked = self.topology.incidence_is_built();
        let (membrane, bending) = match grad.as_deref_mut() {
            None if bend => {
                acc.prepare(n, !chunked);
                let m = self.forward::<true, true>(x, acc.vertices_mut(), Some(&mut *fb));
                let slots = chunked.then_some(&*fb);
                (m, bending::vertex_pass::<false>(self, acc.vertices_mut(), slots))
            }
            None => (self.forward::<true, false>(x, &mut [], Some(fb)), 0.0),
            Some(g) => {
                g.fill(0.0);
                if bend {
                    acc.prepare(n, !chunked);
                    self.forward::<false, true>(x, acc.vertices_mut(), Some(&mut *fb));
                    let b = bending::vertex_pass::<true>(self, acc.vertices_mut(), chunked.then_some(&*fb));
                    (self.backward::<true, true>(x, acc.vertices(), g, Some(fb)), b)
                } else {
                    (self.backward::<true, false>(x, &[], g, Some(fb)), 0.0)
                }
            }
        };
        let pressure = match &self.pressure {
            Some(p) => p.energy(x, grad.as_deref_mut()),
            None => 0.0,
        };
        let gravity = match &self.gravity {
            Some(gr) => {
                let mut e = 0.0;
                for (v, a) in self.rest_vertex_area.iter().enumerate() {
                    let m = gr.areal_density * a;
                    for k in 0..3 {
                        e -= m * gr.acceleration[k] * x[3 * v + k];
                    }
                    if let Some(g) = grad.as_deref_mut() {
                        for k in 0..3 {
                            g[3 * v + k] -= m * gr.acceleration[k];
                        }
                    }
                }
                e
            }
            None => 0.0,
        };
        let contact = match &self.contact {
            Some(c) if c.is_active() => {
                let t = &self.topology;
                crate::contact::energy(c, &t.faces, &t.edges, x, grad.as_deref_mut(), &mut scratch.contact)
            }
            _ => 0.0,
        };
        let attachment = if self.held.is_empty() { 0.0 } else { attach::energy(&self.held, x, grad) };
        EnergyParts { membrane, bending, pressure, attachment, gravity, contact }
    }

    /// The per-face membrane data, checked against the face count once so the face loops index it freely.
    #[inline(always)]
    fn membrane_data<const MEM: bool>(&self) -> (&[RestTriangle], &[f64]) {
        if MEM {
            let n = self.topology.faces.len();
            assert!(
                self.rest_faces.len() >= n && self.face_stiffness.len() >= n,
                "EnergyModel: rest data out of date with the topology (call update_rest)"
            );
            self.check_rigidity();
            (&self.rest_faces[..n], &self.face_stiffness[..n])
        } else {
            (&[], &[])
        }
    }

    /// The per-vertex rigidity, empty or checked to have an entry for every vertex.
    ///
    /// # Panics
    /// If [`rigidity`](Self::rigidity) is neither empty nor at least `vertex_count` long.
    #[inline(always)]
    pub(crate) fn check_rigidity(&self) -> &[f64] {
        let n = self.topology.vertex_count;
        assert!(
            self.rigidity.is_empty() || self.rigidity.len() >= n,
            "EnergyModel: rigidity has {} entries for {n} vertices (empty means 1 everywhere)",
            self.rigidity.len()
        );
        if self.rigidity.is_empty() { &[] } else { &self.rigidity[..n] }
    }

    /// Membrane multiplier `k_t` of face `i` with corners `f`: `face_stiffness[i] · (r_a + r_b + r_c)/3`
    /// (`face_stiffness[i]` alone without rigidity); `rigidity` is [`check_rigidity`](Self::check_rigidity)'s.
    #[inline(always)]
    pub(crate) fn face_weight(face_stiffness: f64, rigidity: &[f64], f: &[u32; 3]) -> f64 {
        if rigidity.is_empty() {
            face_stiffness
        } else {
            face_stiffness * ((rigidity[f[0] as usize] + rigidity[f[1] as usize] + rigidity[f[2] as usize]) / 3.0)
        }
    }

    /// Whether the passes run their chunks on rayon's pool: the mesh has at least [`PARALLEL_MIN_FACES`] faces
    /// (a size, independent of the thread count). Either way the chunks compute the same numbers and are
    /// combined in the same fixed order, so this choice never changes a bit.
    #[inline(always)]
    pub(crate) fn parallel(&self) -> bool {
        self.topology.faces.len() >= PARALLEL_MIN_FACES
    }

    /// Forward kernel of face `i` (corners `f`): its membrane energy when `MEM`, and its contributions to the
    /// bending sums of its corners when `BEND` (`None` for a degenerate face).
    #[inline(always)]
    fn face_forward<const MEM: bool, const BEND: bool>(
        &self,
        xs: &[[f64; 3]],
        rest: &[RestTriangle],
        stiff: &[f64],
        rig: &[f64],
        i: usize,
        f: &[u32; 3],
    ) -> (f64, Option<[VertexData; 3]>) {
        let fe = face_edges(xs, f);
        let mut e = 0.0;
        if MEM {
            let k = Self::face_weight(stiff[i], rig, f);
            let (r, st) = (&rest[i], &self.stiffness);
            e = membrane::face_energy(r.metric_inv, r.area, k, st.lambda, st.mu, fe.metric());
        }
        let sums = if BEND { bending::face_bend(&fe).map(|fb| bending::face_sums(&fe, &fb)) } else { None };
        (e, sums)
    }

    /// Backward kernel of face `i` (corners `f`): its membrane energy, and the gradient of its membrane energy
    /// (when `MEM`) plus the back-propagated bending adjoints (when `BEND`) with respect to its three corners.
    #[inline(always)]
    fn face_backward<const MEM: bool, const BEND: bool>(
        &self,
        xs: &[[f64; 3]],
        adj: &[VertexData],
        rest: &[RestTriangle],
        stiff: &[f64],
        rig: &[f64],
        i: usize,
        f: &[u32; 3],
    ) -> (f64, [[f64; 3]; 3]) {
        let fe = face_edges(xs, f);
        let mut eg = EdgeGrad::default();
        let mut e = 0.0;
        if MEM {
            let k = Self::face_weight(stiff[i], rig, f);
            let (r, st) = (&rest[i], &self.stiffness);
            e = membrane::face_energy_grad(r.metric_inv, r.area, k, st.lambda, st.mu, fe.metric(), &mut eg);
        }
        if BEND && let Some(fb) = bending::face_bend(&fe) {
            let a = [adj[f[0] as usize], adj[f[1] as usize], adj[f[2] as usize]];
            bending::face_backprop(&fe, &fb, a, &mut eg);
        }
        (e, eg.corner_grads(&fe))
    }

    /// The rest data of the four faces `i0..i0 + 4` (corners `fs`) in lanes: `ā⁻¹`, `Ā_t` and the multiplier `k_t`.
    #[inline(always)]
    fn rest_f4(rest: &[RestTriangle], stiff: &[f64], rig: &[f64], i0: usize, fs: &[[u32; 3]]) -> ([F4; 3], F4, F4) {
        let r: [&RestTriangle; LANES] = std::array::from_fn(|l| &rest[i0 + l]);
        (
            std::array::from_fn(|k| F4::from_fn(|l| r[l].metric_inv[k])),
            F4::from_fn(|l| r[l].area),
            F4::from_fn(|l| Self::face_weight(stiff[i0 + l], rig, &fs[l])),
        )
    }

    /// [`face_forward`](Self::face_forward) of the four faces `i0..i0 + 4` (corners `fs`), one per lane; `None`
    /// when one of them is degenerate for the bending term (the caller then runs them one at a time).
    #[inline(always)]
    fn face_forward_f4<const MEM: bool, const BEND: bool>(
        &self,
        xs: &[[f64; 3]],
        rest: &[RestTriangle],
        stiff: &[f64],
        rig: &[f64],
        i0: usize,
        fs: &[[u32; 3]],
    ) -> Option<(F4, [VertexData<F4>; 3])> {
        let fe = face_edges_f4(xs, fs);
        let sums = if BEND {
            let (ok, fb) = bending::face_bend_lanes(&fe);
            if !F4::all(ok) {
                return None;
            }
            bending::face_sums(&fe, &fb)
        } else {
            Default::default()
        };
        let mut e = F4::splat(0.0);
        if MEM {
            let (inv, area, k) = Self::rest_f4(rest, stiff, rig, i0, fs);
            e = membrane::face_energy(inv, area, k, self.stiffness.lambda, self.stiffness.mu, fe.metric());
        }
        Some((e, sums))
    }

    /// [`face_backward`](Self::face_backward) of the four faces `i0..i0 + 4` (corners `fs`), one per lane;
    /// `None` when one of them is degenerate for the bending term (the caller then runs them one at a time).
    #[inline(always)]
    fn face_backward_f4<const MEM: bool, const BEND: bool>(
        &self,
        xs: &[[f64; 3]],
        adj: &[VertexData],
        rest: &[RestTriangle],
        stiff: &[f64],
        rig: &[f64],
        i0: usize,
        fs: &[[u32; 3]],
    ) -> Option<(F4, [[F4; 3]; 3])> {
        let fe = face_edges_f4(xs, fs);
        let bend = if BEND {
            let (ok, fb) = bending::face_bend_lanes(&fe);
            if !F4::all(ok) {
                return None;
            }
            Some(fb)
        } else {
            None
        };
        let mut eg = EdgeGrad::<F4>::default();
        let mut e = F4::splat(0.0);
        // The membrane's gradient first, then the bending term's, as one face adds them.
        if MEM {
            let (inv, area, k) = Self::rest_f4(rest, stiff, rig, i0, fs);
            let st = &self.stiffness;
            e = membrane::face_energy_grad(inv, area, k, st.lambda, st.mu, fe.metric(), &mut eg);
        }
        if let Some(fb) = bend {
            let a = std::array::from_fn(|c| VertexData::<F4>::gather(|l| &adj[fs[l][c] as usize]));
            bending::face_backprop(&fe, &fb, a, &mut eg);
        }
        Some((e, eg.corner_grads(&fe)))
    }

    /// Forward face pass: the membrane energy (returned) when `MEM`, and the bending sums added into `acc`
    /// (zeroed by the caller, one entry per vertex) when `BEND`.
    ///
    /// The energy is summed per chunk of [`FACE_CHUNK`] faces, then over the chunks in order. With `par` (and the
    /// topology's [`FaceChunks`] built) the sums go through the chunk slots of [`FaceChunks`], the chunks running
    /// on rayon's pool when [`parallel`](Self::parallel): the same bits whatever the thread count; the bending
    /// sums are then left in the slots (`acc` untouched) for [`bending::vertex_pass`] to gather. Within a chunk the
    /// faces run four at a time in lanes ([`lanes`], [`ForwardChunk`]): the same bits as one at a time. Without
    /// `par` (the single-term reference functions) the faces run one at a time and scatter straight into `acc`.
    #[inline(always)]
    pub(crate) fn forward<const MEM: bool, const BEND: bool>(
        &self,
        x: &[f64],
        acc: &mut [VertexData],
        par: Option<&mut FaceBuffers>,
    ) -> f64 {
        let (xs, _) = x.as_chunks::<3>();
        let (rest, stiff) = self.membrane_data::<MEM>();
        let rig = if MEM { self.check_rigidity() } else { &[] };
        let faces = &self.topology.faces;
        if let Some(buf) = par
            && self.topology.incidence_is_built()
        {
            let ch = &self.topology.chunks;
            let slots = &mut buf.sums;
            // Every slot is overwritten below; resizing only allocates when the mesh grew.
            slots.resize(if BEND { ch.slot_count() } else { 0 }, VertexData::default());
            let parts = if BEND { ch.split(slots) } else { Vec::new() };
            let chunk = |ci: usize, fs: &[[u32; 3]], local: &mut [VertexData]| -> f64 {
                let base = if BEND { ch.slot_ptr[ci] as usize } else { 0 };
                let op = ForwardChunk::<MEM, BEND> {
                    model: self,
                    xs,
                    rest,
                    stiff,
                    rig,
                    i0: ci * FACE_CHUNK,
                    fs,
                    base,
                    local,
                };
                pulp::Arch::new().dispatch(op)
            };
            let parts: Vec<f64> = if !BEND {
                let empty = || -> &mut [VertexData] { &mut [] };
                if self.parallel() {
                    faces.par_chunks(FACE_CHUNK).enumerate().map(|(ci, fs)| chunk(ci, fs, empty())).collect()
                } else {
                    faces.chunks(FACE_CHUNK).enumerate().map(|(ci, fs)| chunk(ci, fs, empty())).collect()
                }
            } else if self.parallel() {
                faces.par_chunks(FACE_CHUNK).zip(parts).enumerate().map(|(ci, (fs, l))| chunk(ci, fs, l)).collect()
            } else {
                faces.chunks(FACE_CHUNK).zip(parts).enumerate().map(|(ci, (fs, l))| chunk(ci, fs, l)).collect()
            };
            // The vertex sums are left in the slots, for `bending::vertex_pass` to gather (`acc` is untouched).
            let _ = acc;
            return parts.iter().fold(0.0, |t, p| t + p);
        }
        let mut total = 0.0;
        for (ci, fs) in faces.chunks(FACE_CHUNK).enumerate() {
            let mut part = 0.0;
            for (j, f) in fs.iter().enumerate() {
                let (e, sums) = self.face_forward::<MEM, BEND>(xs, rest, stiff, rig, ci * FACE_CHUNK + j, f);
                part += e;
                if let Some(c) = sums {
                    for k in 0..3 {
                        acc[f[k] as usize].add(&c[k]);
                    }
                }
            }
            total += part;
        }
        total
    }

    /// Backward face pass: the membrane energy (returned) and gradient when `MEM`, and the back-propagation of
    /// the bending adjoints `adj` (from [`bending::vertex_pass`]) when `BEND`; each face's gradient is added
    /// into `grad` once (with `par`, as in [`forward`](Self::forward), through the chunk slots and four faces at a
    /// time in lanes).
    #[inline(always)]
    pub(crate) fn backward<const MEM: bool, const BEND: bool>(
        &self,
        x: &[f64],
        adj: &[VertexData],
        grad: &mut [f64],
        par: Option<&mut FaceBuffers>,
    ) -> f64 {
        let (xs, _) = x.as_chunks::<3>();
        let (rest, stiff) = self.membrane_data::<MEM>();
        let rig = if MEM { self.check_rigidity() } else { &[] };
        let faces = &self.topology.faces;
        if let Some(buf) = par
            && self.topology.incidence_is_built()
        {
            let ch = &self.topology.chunks;
            let slots = &mut buf.grads;
            slots.resize(ch.slot_count(), [0.0; 3]);
            let parts = ch.split(slots);
            let chunk = |ci: usize, fs: &[[u32; 3]], local: &mut [[f64; 3]]| -> f64 {
                let base = ch.slot_ptr[ci] as usize;
                let op = BackwardChunk::<MEM, BEND> {
                    model: self,
                    xs,
                    adj,
                    rest,
                    stiff,
                    rig,
                    i0: ci * FACE_CHUNK,
                    fs,
                    base,
                    local,
                };
                pulp::Arch::new().dispatch(op)
            };
            let parts: Vec<f64> = if self.parallel() {
                faces.par_chunks(FACE_CHUNK).zip(parts).enumerate().map(|(ci, (fs, l))| chunk(ci, fs, l)).collect()
            } else {
                faces.chunks(FACE_CHUNK).zip(parts).enumerate().map(|(ci, (fs, l))| chunk(ci, fs, l)).collect()
            };
            let slots = &buf.grads;
            let (gs, _) = grad.as_chunks_mut::<3>();
            let merge = |ci: usize, vs: &mut [[f64; 3]]| {
                for (j, g) in vs.iter_mut().enumerate() {
                    for &sl in ch.slots_of(ci * VERTEX_CHUNK + j) {
                        let r = &slots[sl as usize];
                        g[0] += r[0];
                        g[1] += r[1];
                        g[2] += r[2];
                    }
                }
            };
            if self.parallel() {
                gs.par_chunks_mut(VERTEX_CHUNK).enumerate().for_each(|(ci, vs)| merge(ci, vs));
            } else {
                gs.chunks_mut(VERTEX_CHUNK).enumerate().for_each(|(ci, vs)| merge(ci, vs));
            }
            return parts.iter().fold(0.0, |t, p| t + p);
        }
        let (gs, _) = grad.as_chunks_mut::<3>();
        let mut total = 0.0;
        for (ci, fs) in faces.chunks(FACE_CHUNK).enumerate() {
            let mut part = 0.0;
            for (j, f) in fs.iter().enumerate() {
                let (e, gp) = self.face_backward::<MEM, BEND>(xs, adj, rest, stiff, rig, ci * FACE_CHUNK + j, f);
                part += e;
                for k in 0..3 {
                    let g = &mut gs[f[k] as usize];
                    g[0] += gp[k][0];
                    g[1] += gp[k][1];
                    g[2] += gp[k][2];
                }
            }
            total += part;
        }
        total
    }
}

/// One chunk of [`EnergyModel::forward`]'s chunked pass, as one operation for [`pulp`]'s dispatch (which compiles
/// `with_simd` and everything it inlines once per instruction set): the faces four at a time in lanes, a chunk's
/// last faces and any group with a degenerate face one at a time. Returns the chunk's energy, summed in face
/// order; the bending sums go into the chunk's slots `local` (slot `base` first), in face order.
struct ForwardChunk<'a, const MEM: bool, const BEND: bool> {
    model: &'a EnergyModel,
    xs: &'a [[f64; 3]],
    rest: &'a [RestTriangle],
    stiff: &'a [f64],
    rig: &'a [f64],
    /// Index of the chunk's first face.
    i0: usize,
    fs: &'a [[u32; 3]],
    base: usize,
    local: &'a mut [VertexData],
}

impl<const MEM: bool, const BEND: bool> pulp::WithSimd for ForwardChunk<'_, MEM, BEND> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        let Self { model, xs, rest, stiff, rig, i0, fs, base, local } = self;
        let slot = &model.topology.chunks.corner_slot;
        local.fill(VertexData::default());
        let add = |local: &mut [VertexData], i: usize, k: usize, v: &VertexData| {
            local[slot[3 * i + k] as usize - base].add(v);
        };
        let mut state = (0.0, local);
        each_group(
            fs.len(),
            i0,
            &mut state,
            |(part, local), i| {
                let Some((e, sums)) =
                    model.face_forward_f4::<MEM, BEND>(xs, rest, stiff, rig, i, &fs[i - i0..][..LANES])
                else {
                    return false;
                };
                for l in 0..LANES {
                    *part += e.0[l];
                    if BEND {
                        for k in 0..3 {
                            add(local, i + l, k, &sums[k].lane(l));
                        }
                    }
                }
                true
            },
            |(part, local), i| {
                let (e, sums) = model.face_forward::<MEM, BEND>(xs, rest, stiff, rig, i, &fs[i - i0]);
                *part += e;
                if let Some(c) = sums {
                    for k in 0..3 {
                        add(local, i, k, &c[k]);
                    }
                }
            },
        );
        state.0
    }
}

/// One chunk of [`EnergyModel::backward`]'s chunked pass, as [`ForwardChunk`] is of the forward pass: returns the
/// chunk's energy; each face's corner gradients go into the chunk's slots `local`, in face order.
struct BackwardChunk<'a, const MEM: bool, const BEND: bool> {
    model: &'a EnergyModel,
    xs: &'a [[f64; 3]],
    adj: &'a [VertexData],
    rest: &'a [RestTriangle],
    stiff: &'a [f64],
    rig: &'a [f64],
    i0: usize,
    fs: &'a [[u32; 3]],
    base: usize,
    local: &'a mut [[f64; 3]],
}

impl<const MEM: bool, const BEND: bool> pulp::WithSimd for BackwardChunk<'_, MEM, BEND> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> f64 {
        let Self { model, xs, adj, rest, stiff, rig, i0, fs, base, local } = self;
        let slot = &model.topology.chunks.corner_slot;
        local.fill([0.0; 3]);
        let add = |local: &mut [[f64; 3]], i: usize, k: usize, gp: [f64; 3]| {
            let g = &mut local[slot[3 * i + k] as usize - base];
            g[0] += gp[0];
            g[1] += gp[1];
            g[2] += gp[2];
        };
        let mut state = (0.0, local);
        each_group(
            fs.len(),
            i0,
            &mut state,
            |(part, local), i| {
                let group = &fs[i - i0..][..LANES];
                let Some((e, gp)) = model.face_backward_f4::<MEM, BEND>(xs, adj, rest, stiff, rig, i, group) else {
                    return false;
                };
                for l in 0..LANES {
                    *part += e.0[l];
                    for k in 0..3 {
                        add(local, i + l, k, gp[k].map(|v| v.0[l]));
                    }
                }
                true
            },
            |(part, local), i| {
                let (e, gp) = model.face_backward::<MEM, BEND>(xs, adj, rest, stiff, rig, i, &fs[i - i0]);
                *part += e;
                for k in 0..3 {
                    add(local, i, k, gp[k]);
                }
            },
        );
        state.0
    }
}

/// Runs a chunk's faces `i0..i0 + len` in face order: each whole group of four through `lanes` (called with the
/// group's first face; it returns `false` when the group must run one face at a time instead, for a degenerate
/// face), then every face of a refused group and the faces after the last whole group through `one`. `state` is
/// what both add into (the chunk's energy and slots).
#[inline(always)]
fn each_group<T>(
    len: usize,
    i0: usize,
    state: &mut T,
    mut lanes: impl FnMut(&mut T, usize) -> bool,
    mut one: impl FnMut(&mut T, usize),
) {
    let whole = len / LANES * LANES;
    for i in (i0..i0 + whole).step_by(LANES) {
        if !lanes(state, i) {
            (i..i + LANES).for_each(|i| one(state, i));
        }
    }
    (i0 + whole..i0 + len).for_each(|i| one(state, i));
}

/// Faces per chunk of the face passes: the energy is summed per chunk, then over the chunks in order, on the
/// serial and the parallel path alike. Fixed, so the summation order never depends on the thread count.
pub const FACE_CHUNK: usize = 1024;

/// Vertices per chunk of the vertex passes (bending energy partial sums and the parallel gathers); fixed, as
/// [`FACE_CHUNK`].
pub const VERTEX_CHUNK: usize = 2048;

/// Meshes with at least this many faces run the chunks of [`EnergyModel::evaluate`] and of the Hessian
/// assembly on rayon's pool; smaller ones run them in order, where waking the pool costs more than it saves. A
/// size, independent of the thread count; both give the same bits.
///
/// Measured on 2 cores with a step running on a pool worker (`sim::on_worker`), alternated: the 6,936-face
/// crumpling disk of `cargo bench --bench contact_small` grew in 11.2–14.1 s with its passes in parallel against
/// 12.2–14.7 s in order (faster in each of five pairs), while the 5,120-face sphere of `converged_growth_step`
/// took 20.0–28.9 ms a step in parallel against 20.5–21.6 ms in order. (Before steps ran on a worker, every pass
/// was sent to the pool from outside and the threshold was 16,384.)
pub const PARALLEL_MIN_FACES: usize = 6_144;

/// The slot buffers of the chunked face passes ([`FaceChunks`]), kept in [`Scratch`] between evaluations.
#[derive(Clone, Debug, Default)]
pub(crate) struct FaceBuffers {
    /// Forward: each slot's share of its vertex's bending sums.
    pub(crate) sums: Vec<VertexData>,
    /// Backward: each slot's share of its vertex's gradient.
    grads: Vec<[f64; 3]>,
}

/// Per-vertex bending record, one cache line: the forward pass accumulates the cotangent vector `S_v`, the
/// unnormalised normal `N_v` and the mixed area `A_v`; the vertex pass overwrites them in place with the adjoints
/// `∂E/∂S_v`, `∂E/∂N_v`, `∂E/∂A_v`. With `T =` [`F4`], four faces' records side by side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct VertexData<T = f64> {
    pub(crate) s: [T; 3],
    pub(crate) n: [T; 3],
    pub(crate) a: T,
}

impl VertexData {
    #[inline(always)]
    pub(crate) fn add(&mut self, o: &Self) {
        for k in 0..3 {
            self.s[k] += o.s[k];
            self.n[k] += o.n[k];
        }
        self.a += o.a;
    }
}

impl VertexData<F4> {
    /// Lane `l`'s record.
    #[inline(always)]
    pub(crate) fn lane(&self, l: usize) -> VertexData {
        VertexData { s: self.s.map(|v| v.0[l]), n: self.n.map(|v| v.0[l]), a: self.a.0[l] }
    }

    /// The records `r(0), …, r(3)` in lanes.
    #[inline(always)]
    pub(crate) fn gather<'a>(r: impl Fn(usize) -> &'a VertexData) -> Self {
        let rs: [&VertexData; LANES] = std::array::from_fn(r);
        Self {
            s: std::array::from_fn(|k| F4::from_fn(|l| rs[l].s[k])),
            n: std::array::from_fn(|k| F4::from_fn(|l| rs[l].n[k])),
            a: F4::from_fn(|l| rs[l].a),
        }
    }
}

/// Edge vectors of one face and their quadratic forms at the current pose.
///
/// `E_i = p_{i+1} − p_{i+2}` is the edge opposite corner `i`, `sq_i = |E_i|²` and
/// `d_i = −E_{i+1}·E_{i+2} = (p_{i+1} − p_i)·(p_{i+2} − p_i)` (so `cot_i = d_i / |N_f|`). The membrane's
/// `e1 = p1 − p0 = −E_2`, `e2 = p2 − p0 = E_1`, so its metric is `[sq_2, d_0, sq_1]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FaceEdges<T = f64> {
    pub(crate) e: [[T; 3]; 3],
    pub(crate) sq: [T; 3],
    pub(crate) d: [T; 3],
}

impl<T: Real> FaceEdges<T> {
    /// Current metric `[a11, a12, a22]` of the membrane's frame.
    #[inline(always)]
    pub(crate) fn metric(&self) -> [T; 3] {
        [self.sq[2], self.d[0], self.sq[1]]
    }

    /// The edges and forms of the face with corners `p`.
    #[inline(always)]
    fn from_corners(p: [[T; 3]; 3]) -> Self {
        let e = [sub(p[1], p[2]), sub(p[2], p[0]), sub(p[0], p[1])];
        FaceEdges {
            e,
            sq: [dot(e[0], e[0]), dot(e[1], e[1]), dot(e[2], e[2])],
            d: [-dot(e[1], e[2]), -dot(e[2], e[0]), -dot(e[0], e[1])],
        }
    }
}

#[inline(always)]
pub(crate) fn face_edges(xs: &[[f64; 3]], f: &[u32; 3]) -> FaceEdges {
    FaceEdges::from_corners([xs[f[0] as usize], xs[f[1] as usize], xs[f[2] as usize]])
}

/// [`face_edges`] of four faces, one per lane.
#[inline(always)]
fn face_edges_f4(xs: &[[f64; 3]], fs: &[[u32; 3]]) -> FaceEdges<F4> {
    FaceEdges::from_corners(std::array::from_fn(|c| std::array::from_fn(|k| F4::from_fn(|l| xs[fs[l][c] as usize][k]))))
}

/// Gradient of a face's energy with respect to its two independent edges `E_1 = p2 − p0` and `E_2 = p0 − p1`
/// (`E_0 = −E_1 − E_2`): `∂E/∂E_1 = v_1 + a11 E_1 + a12 E_2`, `∂E/∂E_2 = v_2 + a12 E_1 + a22 E_2`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct EdgeGrad<T = f64> {
    pub(crate) v: [[T; 3]; 2],
    /// `[a11, a12, a22]`.
    pub(crate) a: [T; 3],
}

impl<T: Real> EdgeGrad<T> {
    /// Adds the gradient of a function of the quadratic forms of [`FaceEdges`], given `∂/∂sq_i` and `∂/∂d_i`
    /// (with `sq_0 = |E_1 + E_2|²`, `d_1 = E_2·(E_1 + E_2)`, `d_2 = E_1·(E_1 + E_2)`, `d_0 = −E_1·E_2`).
    #[inline(always)]
    pub(crate) fn add_forms(&mut self, g_sq: [T; 3], g_d: [T; 3]) {
        let two = T::splat(2.0);
        self.a[0] += two * (g_sq[0] + g_d[2] + g_sq[1]);
        self.a[1] += two * g_sq[0] + g_d[1] + g_d[2] - g_d[0];
        self.a[2] += two * (g_sq[0] + g_d[1] + g_sq[2]);
    }

    /// `∂E/∂p` of the three corners: `∂E/∂p0 = ∂E/∂E_2 − ∂E/∂E_1`, `∂E/∂p1 = −∂E/∂E_2`, `∂E/∂p2 = ∂E/∂E_1`.
    #[inline(always)]
    pub(crate) fn corner_grads(&self, fe: &FaceEdges<T>) -> [[T; 3]; 3] {
        let mut g1 = self.v[0];
        axpy(&mut g1, self.a[0], fe.e[1]);
        axpy(&mut g1, self.a[1], fe.e[2]);
        let mut g2 = self.v[1];
        axpy(&mut g2, self.a[1], fe.e[1]);
        axpy(&mut g2, self.a[2], fe.e[2]);
        [sub(g2, g1), scale(g2, T::splat(-1.0)), g1]
    }
}

#[inline(always)]
pub(crate) fn load(x: &[f64], i: u32) -> [f64; 3] {
    let i = 3 * i as usize;
    [x[i], x[i + 1], x[i + 2]]
}

#[inline(always)]
pub(crate) fn sub<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn dot<T: Real>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(crate) fn cross<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
pub(crate) fn scale<T: Real>(a: [T; 3], s: T) -> [T; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline(always)]
pub(crate) fn axpy<T: Real>(y: &mut [T; 3], s: T, a: [T; 3]) {
    y[0] += s * a[0];
    y[1] += s * a[1];
    y[2] += s * a[2];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stressed open patch: an `n × n` grid of jittered, lifted vertices (obtuse triangles, a boundary and
    /// curvature), rest lengths off by up to ±15 %, non-zero rest curvatures and varied face stiffness.
    fn stressed_patch(n: u32) -> (EnergyModel, Vec<f64>) {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut x = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (u, v) = (i as f64 + 0.7 * rnd(), j as f64 + 0.7 * rnd());
                x.extend([u, 0.3 * (0.5 * u).sin() * (0.4 * v).cos() + 0.1 * rnd(), v]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut faces = Vec::new();
        for j in 0..n {
            for i in 0..n {
                faces.push([id(i, j), id(i, j + 1), id(i + 1, j)]);
                faces.push([id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]);
            }
        }
        let topo = Topology::from_faces(x.len() / 3, &faces);
        let rest = RestState {
            rest_len: topo.edge_lengths(&x).into_iter().map(|l| l * (1.0 + 0.3 * rnd())).collect(),
            rest_curv: (0..topo.vertex_count).map(|_| rnd()).collect(),
        };
        let stiffness = Stiffness { lambda: 0.8, mu: 1.3, k_bend: 0.07 };
        let mut m = EnergyModel::new(topo, &rest, stiffness);
        for k in &mut m.face_stiffness {
            *k = 1.0 + rnd();
        }
        (m, x)
    }

    #[test]
    fn fused_evaluate_equals_the_sum_of_the_terms() {
        let (m, x) = stressed_patch(6);
        let obtuse = m.topology.faces.iter().any(|f| {
            let fe = face_edges(x.as_chunks::<3>().0, f);
            fe.d.iter().any(|&d| d < 0.0)
        });
        assert!(obtuse && m.topology.boundary.iter().any(|&b| b) && m.topology.boundary.iter().any(|&b| !b));
        let mut scratch = Scratch::default();
        let mut g = vec![f64::NAN; x.len()];
        let e = m.evaluate(&x, Some(&mut g), &mut scratch);
        let e_only = m.evaluate(&x, None, &mut scratch);

        let mut g_sep = vec![0.0; x.len()];
        let mut acc = bending::Accumulators::default();
        let mem = membrane::energy(&m, &x, Some(&mut g_sep));
        let bend = bending::energy(&m, &x, Some(&mut g_sep), &mut acc);
        assert_eq!(membrane::energy(&m, &x, None), mem);
        assert_eq!(bending::energy(&m, &x, None, &mut acc), bend);

        assert!(mem > 0.0 && bend > 0.0 && e.pressure == 0.0);
        for (a, b, what) in [
            (e.membrane, mem, "membrane"),
            (e.bending, bend, "bending"),
            (e_only.membrane, mem, "membrane (no gradient)"),
            (e_only.bending, bend, "bending (no gradient)"),
        ] {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{what}: fused {a} vs terms {b}");
        }
        let scale = g_sep.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(scale > 0.0);
        for (i, (a, b)) in g.iter().zip(&g_sep).enumerate() {
            assert!((a - b).abs() <= 1e-12 * scale, "gradient {i}: fused {a} vs terms {b} (scale {scale})");
        }
    }

    fn record_bits(v: &VertexData) -> [u64; 7] {
        let [s0, s1, s2] = v.s;
        let [n0, n1, n2] = v.n;
        [s0, s1, s2, n0, n1, n2, v.a].map(f64::to_bits)
    }

    /// Runs every group of four faces of `m` at pose `x` through the lane kernels and each face alone through the
    /// scalar ones, for each combination of terms, asserting the same bits; returns how many groups had a
    /// degenerate face (no lane result).
    #[inline(always)]
    fn compare_lanes_with_one_face(m: &EnergyModel, x: &[f64], adj: &[VertexData]) -> usize {
        #[inline(always)]
        fn check<const MEM: bool, const BEND: bool>(m: &EnergyModel, x: &[f64], adj: &[VertexData]) -> usize {
            let xs = x.as_chunks::<3>().0;
            let (rest, stiff) = (&m.rest_faces[..], &m.face_stiffness[..]);
            let rig = m.check_rigidity();
            let faces = &m.topology.faces;
            let mut skipped = 0;
            for i0 in (0..faces.len() / LANES * LANES).step_by(LANES) {
                let fs = &faces[i0..i0 + LANES];
                let fwd = m.face_forward_f4::<MEM, BEND>(xs, rest, stiff, rig, i0, fs);
                let bwd = m.face_backward_f4::<MEM, BEND>(xs, adj, rest, stiff, rig, i0, fs);
                assert_eq!(fwd.is_some(), bwd.is_some());
                let (Some((e4, sums4)), Some((eb4, g4))) = (fwd, bwd) else {
                    // A group is left to the scalar kernels only for a degenerate face.
                    assert!(BEND && fs.iter().any(|f| bending::face_bend(&face_edges(xs, f)).is_none()));
                    skipped += 1;
                    continue;
                };
                for l in 0..LANES {
                    let (i, f) = (i0 + l, &fs[l]);
                    let what = format!("face {i} (MEM {MEM}, BEND {BEND})");
                    let (e, sums) = m.face_forward::<MEM, BEND>(xs, rest, stiff, rig, i, f);
                    assert_eq!(e4.0[l].to_bits(), e.to_bits(), "{what}: forward energy");
                    if BEND {
                        let sums = sums.expect("a non-degenerate face");
                        for k in 0..3 {
                            assert_eq!(record_bits(&sums4[k].lane(l)), record_bits(&sums[k]), "{what}: sums {k}");
                        }
                    }
                    let (eb, g) = m.face_backward::<MEM, BEND>(xs, adj, rest, stiff, rig, i, f);
                    assert_eq!(eb4.0[l].to_bits(), eb.to_bits(), "{what}: backward energy");
                    for k in 0..3 {
                        assert_eq!(g4[k].map(|v| v.0[l].to_bits()), g[k].map(f64::to_bits), "{what}: corner {k}");
                    }
                }
            }
            skipped
        }
        let skipped = check::<true, true>(m, x, adj);
        assert_eq!(check::<true, false>(m, x, adj), 0);
        assert_eq!(check::<false, true>(m, x, adj), skipped);
        skipped
    }

    #[test]
    fn lanes_give_the_bits_of_one_face_at_a_time() {
        let (mut m, mut x) = stressed_patch(7);
        let n = m.topology.vertex_count;
        m.rigidity = (0..n).map(|v| 0.5 + (v * 37 % 11) as f64 / 5.0).collect();
        // Arbitrary adjoints, so the backward kernels do their full work.
        let adj: Vec<VertexData> = (0..n)
            .map(|v| {
                let r = |k: usize| ((v * 7 + k * 13) % 17) as f64 / 8.5 - 1.0;
                VertexData { s: [r(0), r(1), r(2)], n: [r(3), r(4), r(5)], a: r(6) }
            })
            .collect();
        // Groups where the obtuse and the non-obtuse cases meet in the lanes.
        let xs = x.as_chunks::<3>().0;
        let obtuse: Vec<bool> = m.topology.faces.iter().map(|f| face_edges(xs, f).d.iter().any(|&d| d < 0.0)).collect();
        assert!(obtuse.chunks(LANES).any(|g| g.iter().any(|&o| o) && g.iter().any(|&o| !o)));
        assert_eq!(compare_lanes_with_one_face(&m, &x, &adj), 0);
        // And compiled for this CPU's instruction set, as the passes run them.
        struct Dispatched<'a>(&'a EnergyModel, &'a [f64], &'a [VertexData]);
        impl pulp::WithSimd for Dispatched<'_> {
            type Output = usize;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _simd: S) -> usize {
                compare_lanes_with_one_face(self.0, self.1, self.2)
            }
        }
        assert_eq!(pulp::Arch::new().dispatch(Dispatched(&m, &x, &adj)), 0);

        // A degenerate face (two corners at one point) sends its group to the scalar kernels; the faces left
        // over after the last group of four (98 = 24 · 4 + 2) run there too.
        let [a, b, _] = m.topology.faces[9];
        for k in 0..3 {
            x[3 * b as usize + k] = x[3 * a as usize + k];
        }
        assert!(m.topology.faces.len() % LANES != 0);
        assert!(compare_lanes_with_one_face(&m, &x, &adj) > 0);
        let mut scratch = Scratch::default();
        let mut g = vec![0.0; x.len()];
        let e = m.evaluate(&x, Some(&mut g), &mut scratch);
        let mut g_sep = vec![0.0; x.len()];
        let mem = membrane::energy(&m, &x, Some(&mut g_sep));
        let bend = bending::energy(&m, &x, Some(&mut g_sep), &mut bending::Accumulators::default());
        assert!((e.membrane - mem).abs() <= 1e-12 * mem && (e.bending - bend).abs() <= 1e-12 * bend);
        let scale = g_sep.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        assert!(g.iter().zip(&g_sep).all(|(a, b)| (a - b).abs() <= 1e-12 * scale));
    }

    /// The largest angle of the triangle laid out from `l` (law of cosines, clamped).
    fn largest_angle(l: [f64; 3]) -> f64 {
        (0..3)
            .map(|i| {
                let (a, b, c) = (l[i], l[(i + 1) % 3], l[(i + 2) % 3]);
                ((b * b + c * c - a * a) / (2.0 * b * c)).clamp(-1.0, 1.0).acos()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn an_inconsistent_rest_triangle_has_a_bounded_stiffness() {
        // Edge 0 longer than the other two together (each edge grew by its own stretch), in every position.
        for l in [[2.5, 1.0, 1.0], [1.0, 2.5, 1.0], [1.0, 1.0, 2.5], [0.3, 1.0, 0.6], [2.0, 1.0, 1.0]] {
            let fixed = RestTriangle::admissible_lengths(l);
            let angle = largest_angle(fixed);
            assert!((angle - (std::f64::consts::PI - MIN_REST_ANGLE)).abs() < 1e-9, "{l:?} → {fixed:?}: {angle}");
            // Only the longest length changes.
            let i = (0..3).max_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap_or(0);
            assert!((0..3).all(|k| k == i || fixed[k] == l[k]) && fixed[i] < l[i], "{l:?} → {fixed:?}");
            // The stiffness `ā⁻¹` of the layout, in units of the shortest edge, stays within a few `1/sin²(φ_min/2)`
            // (its two small angles share `φ_min`); the floored layout made it some 10¹².
            let rt = RestTriangle::from_lengths(l);
            let shortest = l.iter().fold(f64::INFINITY, |m, &v| m.min(v));
            let stiff = rt.metric_inv.iter().fold(0.0f64, |m, v| m.max(v.abs())) * shortest * shortest;
            let bound = 10.0 / (0.5 * MIN_REST_ANGLE).sin().powi(2);
            assert!(stiff.is_finite() && stiff < bound, "{l:?}: ā⁻¹ scaled {stiff} (bound {bound})");
            assert!(rt.area > 0.0 && rt.cot(fixed).iter().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn a_valid_rest_triangle_is_laid_out_as_before() {
        // Acute, right, obtuse up to 178°, and slivers: the admissible lengths are the lengths, bit for bit.
        let mut l = vec![[3.0, 4.0, 5.0], [1.0, 1.0, 1.0], [1e-3, 1.0, 1.0]];
        for deg in [100.0f64, 150.0, 170.0, 178.0] {
            let g = deg.to_radians();
            l.push([(1.0 + 0.25 - g.cos()).sqrt(), 1.0, 0.5]);
        }
        for l in l {
            assert!(largest_angle(l) < std::f64::consts::PI - MIN_REST_ANGLE);
            assert_eq!(RestTriangle::admissible_lengths(l), l);
        }
        // The 3-4-5 triangle's layout: area 6.
        assert!((RestTriangle::from_lengths([3.0, 4.0, 5.0]).area - 6.0).abs() < 1e-12);
    }
}
