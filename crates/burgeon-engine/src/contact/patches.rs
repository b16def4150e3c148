//! How long a self-contact candidate list stays valid, measured on the motion *relative to nearby surface*.
//!
//! The list (module docs of [`super`]) holds the pairs closer than `L = ξ + ŝ + m` at its reference pose; every
//! other pair was at least `L` apart. The plain Verlet rule keeps it valid while no vertex has moved more than
//! `m / 2`. A growing surface moves far more than that while its neighbourhoods barely deform (the disk's rim
//! expands by edges per step while its triangles change by a few per cent), so that rule rebuilds the list many
//! times per step for nothing. This module bounds pair distances by the motion's departure from an affine map per
//! patch instead.
//!
//! # The bound
//! The reference pose is cut into patches (cubic cells of side `h`); every primitive (vertex, edge, triangle)
//! belongs to the patch of its first vertex, and a patch's *members* are the vertices of its primitives, with
//! their reference bounding box `B_c`. For any affine map `f_c(y) = A_c (y − y_c) + b_c` per patch and the
//! displacement `u = x − x_ref`, let `ρ_c = max |u_i − f_c(x_ref,i)|` over the members. A point `P` of a primitive
//! of patch `c` and a point `Q` of one of patch `c'` (barycentric combinations, so the residuals combine
//! convexly) then satisfy
//!
//! ```text
//! P' − Q' = (I + A_c)(P − Q) + (f_c − f_c')(Q) + r_P − r_Q,
//! |P' − Q'| ≥ (1 − ‖S_c‖_F) |P − Q| − max_{Q ∈ B_c'} |(f_c − f_c')(Q)| − ρ_c − ρ_c',
//! ```
//!
//! with `S_c = (A_c + A_cᵀ)/2`: for any `v`, `|(I + A_c) v| |v| ≥ vᵀ(I + A_c) v = |v|² + vᵀ S_c v ≥ (1 −
//! ‖S_c‖₂) |v|²`, and `‖S_c‖₂ ≤ ‖S_c‖_F`. A patch that turns keeps its distances, and the antisymmetric part
//! of its fit, which a turn is to first order, costs the bound nothing (with `‖A_c‖_F` in place of `‖S_c‖_F`
//! a patch turned by `θ` lost `√2 θ` of every distance; now `O(θ²)`).
//!
//! A pair missing from the list has `|P − Q| ≥ M_cc' = max(L, gap(B_c, B_c'))`, so it stays beyond the reach
//! `ξ + ŝ` while, for every pair of patches, `(1 − ‖S_c‖_F) M_cc' − δ_cc' − ρ_c − ρ_c' ≥ ξ + ŝ` (the *slack* is
//! non-negative). Each patch pair may use either the least-squares affine fit of the motion or the zero map (the
//! plain rule, `ρ_c = max |u_i|`), whichever gives more slack; the plain rule is the special case where every
//! patch uses the zero map, so this never allows less than it. Patch pairs farther apart than a horizon `G` are
//! covered by the zero map with the global largest motion `U`: `G − 2U ≥ ξ + ŝ`.
//!
//! Along a line search `u(α) = u_0 + α d` the fits are linear in `α` (`A = A_0 + α A_d`, so `‖S‖_F ≤ ‖S_0‖_F +
//! α ‖S_d‖_F`; residuals at most `r_0 + α r_d`),
//! so each slack is bounded below by `s_0 − α s_1` and the largest safe step is a closed form per patch pair.

use std::sync::Arc;

use glam::{DMat3, DVec3};

use super::broad::{Aabb, self_overlapping_pairs_par};

fn pos(x: &[f64], v: u32) -> DVec3 {
    let i = 3 * v as usize;
    DVec3::new(x[i], x[i + 1], x[i + 2])
}

/// The patch decomposition of a candidate list's reference pose (plain data, rebuilt with the list).
#[derive(Clone, Debug, Default)]
pub(super) struct Patches {
    /// Which vertices make up each patch.
    partition: Arc<Partition>,
    /// The members' reference positions relative to their patch's centre (in the partition's member order).
    offsets: Vec<DVec3>,
    /// Per patch: members' reference centroid `y_c`, the inverse of their (ridge-regularised) second moment
    /// `Σ (y − y_c)(y − y_c)ᵀ` for the least-squares fit, and their reference bounding box.
    centre: Vec<DVec3>,
    inverse_moment: Vec<DMat3>,
    lo: Vec<DVec3>,
    hi: Vec<DVec3>,
    /// Patch pairs `(c, c')`, `c ≤ c'`, whose boxes are closer than the horizon, with their `M_cc'`.
    near: Vec<[u32; 2]>,
    near_m: Vec<f64>,
    horizon: f64,
    limit: f64,
    reach: f64,
}

/// A mesh's vertices cut into patches (plain data, shared by the lists cut alike).
#[derive(Clone, Debug, Default)]
pub(super) struct Partition {
    /// The patch of each vertex (which owns the primitives whose first vertex it is).
    patch_of: Vec<u32>,
    /// Members of patch `c`: `members[start[c]..start[c + 1]]` (vertex indices): its own vertices and those of
    /// the primitives it owns.
    members: Vec<u32>,
    start: Vec<u32>,
    /// The cells' side.
    side: f64,
}

impl Partition {
    /// Cuts pose `x` into cubic cells of side `side`, patches numbered in the order of their cells.
    pub fn new(faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64], side: f64) -> Self {
        let n = x.len() / 3;
        let inv = 1.0 / side;
        let key = |v: u32| pos(x, v).to_array().map(|c| (c * inv).floor() as i64);
        let mut keyed: Vec<([i64; 3], u32)> = (0..n as u32).map(|v| (key(v), v)).collect();
        keyed.sort_unstable();
        let mut patch_of = vec![0u32; n];
        let mut count = 0u32;
        for (k, w) in keyed.iter().enumerate() {
            if k > 0 && keyed[k - 1].0 != w.0 {
                count += 1;
            }
            patch_of[w.1 as usize] = count;
        }
        let patches = if n == 0 { 0 } else { count as usize + 1 };
        // Members: every vertex in its own patch, plus the vertices of primitives owned by another patch.
        let mut pairs: Vec<(u32, u32)> = (0..n as u32).map(|v| (patch_of[v as usize], v)).collect();
        for f in faces {
            let p = patch_of[f[0] as usize];
            pairs.extend(f[1..].iter().filter(|&&v| patch_of[v as usize] != p).map(|&v| (p, v)));
        }
        for e in edges {
            let p = patch_of[e[0] as usize];
            if patch_of[e[1] as usize] != p {
                pairs.push((p, e[1]));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut start = vec![0u32; patches + 1];
        for &(p, _) in &pairs {
            start[p as usize + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let members = pairs.iter().map(|&(_, v)| v).collect();
        Self { patch_of, members, start, side }
    }

    /// The number of patches.
    pub fn count(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// The patch of vertex `v`.
    pub fn patch_of(&self, v: u32) -> u32 {
        self.patch_of[v as usize]
    }

    fn members(&self, c: usize) -> &[u32] {
        &self.members[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// One patch's fit of a displacement field `w`: the affine map (`a`, `b` at the patch centre), the largest
/// residual of the members, their largest `|w|`, and `‖(a + aᵀ)/2‖_F` (module docs: the part of `a` that can
/// shorten a distance).
#[derive(Clone, Copy, Default)]
struct Fit {
    a: DMat3,
    b: DVec3,
    residual: f64,
    largest: f64,
    norm: f64,
}

/// How a patch pair's primitives moved relative to each other since the reference pose: two of them `D` apart
/// there are at least `max(D − zero, σ D − loss)` apart now, `σ = 1 − ‖S_c‖_F` (the zero map, and patch `c`'s
/// fit; `loss` is `δ_cc' + ρ_c + ρ_c'`, `+∞` when the zero map alone gave the pair its `slack`, which is that
/// bound at `D = M_cc'` less the reach).
#[derive(Clone, Copy, Debug)]
pub(super) struct Motion {
    pub slack: f64,
    sigma: f64,
    loss: f64,
    zero: f64,
}

impl Motion {
    /// A lower bound of the present distance of two of the pair's primitives that were `d` apart.
    pub fn lower(&self, d: f64) -> f64 {
        (d - self.zero).max(self.sigma * d - self.loss)
    }
}

/// The validity of the list at the current pose (`slack` ≥ 0: valid; the smallest slack over patch pairs, in
/// length units) and the largest step along the direction that keeps it valid.
#[derive(Clone, Copy, Debug)]
pub(super) struct Bound {
    pub slack: f64,
    pub cap: f64,
}

impl Patches {
    /// Cuts reference pose `x_ref` into cubic patches of side `side`; pairs of patches closer than `horizon`
    /// are compared one by one. `limit` is `L`, `reach` is `ξ + ŝ`.
    #[cfg(test)]
    pub fn new(
        faces: &[[u32; 3]],
        edges: &[[u32; 2]],
        x_ref: &[f64],
        side: f64,
        horizon: f64,
        limit: f64,
        reach: f64,
    ) -> Self {
        Self::on(Arc::new(Partition::new(faces, edges, x_ref, side)), x_ref, horizon, limit, reach, None)
    }

    /// The patches of `partition` at reference pose `x_ref`; pairs of patches closer than `horizon` are compared
    /// one by one, found among `near` when given (any superset of them, sorted, every `[c, c]` first, as
    /// [`Patches::near`] lists them), by a broad phase otherwise. `limit` is `L`, `reach` is `ξ + ŝ`.
    pub fn on(
        partition: Arc<Partition>,
        x_ref: &[f64],
        horizon: f64,
        limit: f64,
        reach: f64,
        near: Option<&[[u32; 2]]>,
    ) -> Self {
        let patches = partition.count();
        let side = partition.side;
        let mut centre = Vec::with_capacity(patches);
        let mut inverse_moment = Vec::with_capacity(patches);
        let (mut lo, mut hi) = (Vec::with_capacity(patches), Vec::with_capacity(patches));
        let members_of = |c: usize| partition.members(c);
        for c in 0..patches {
            let m = members_of(c);
            let y = m.iter().map(|&v| pos(x_ref, v)).sum::<DVec3>() / m.len() as f64;
            let mut moment = DMat3::ZERO;
            let (mut l, mut h) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for &v in m {
                let p = pos(x_ref, v);
                let d = p - y;
                moment += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
                l = l.min(p);
                h = h.max(p);
            }
            // A ridge keeps flat or tiny patches' fits tame (any affine map is a valid bound; a wild one only
            // loses slack, and the zero map is always there).
            let trace = moment.x_axis.x + moment.y_axis.y + moment.z_axis.z;
            let ridge = 0.01 * trace / 3.0 + 1e-300;
            inverse_moment.push((moment + DMat3::from_diagonal(DVec3::splat(ridge))).inverse());
            centre.push(y);
            lo.push(l);
            hi.push(h);
        }
        let boxes: Vec<Aabb> = (0..patches)
            .map(|c| Aabb { min: (lo[c] - 0.5 * horizon).to_array(), max: (hi[c] + 0.5 * horizon).to_array() })
            .collect();
        let gap = |c: usize, d: usize| {
            let e = (lo[c] - hi[d]).max(lo[d] - hi[c]).max(DVec3::ZERO);
            e.length()
        };
        let (near, near_m): (Vec<[u32; 2]>, Vec<f64>) = match near {
            Some(near) => {
                let (mut kept, mut m) = (Vec::with_capacity(near.len()), Vec::with_capacity(near.len()));
                for &[c, d] in near {
                    let g = gap(c as usize, d as usize);
                    if c == d || g < horizon {
                        kept.push([c, d]);
                        m.push(g.max(limit));
                    }
                }
                (kept, m)
            }
            None => {
                let mut near: Vec<[u32; 2]> = (0..patches as u32).map(|c| [c, c]).collect();
                near.extend(self_overlapping_pairs_par(&boxes, side, |c, d| gap(c, d) < horizon));
                let near_m = near.iter().map(|&[c, d]| gap(c as usize, d as usize).max(limit)).collect();
                (near, near_m)
            }
        };
        let mut offsets = Vec::with_capacity(partition.members.len());
        for c in 0..patches {
            offsets.extend(members_of(c).iter().map(|&v| pos(x_ref, v) - centre[c]));
        }
        Self { partition, offsets, centre, inverse_moment, lo, hi, near, near_m, horizon, limit, reach }
    }

    /// Whether the patches were cut (a default value holds none and guarantees nothing).
    pub fn is_built(&self) -> bool {
        !self.centre.is_empty()
    }

    /// The partition the patches are of.
    pub fn partition(&self) -> &Arc<Partition> {
        &self.partition
    }

    /// The horizon `G`: patch pairs farther apart at the reference pose are not in [`Patches::near`].
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The patch pairs compared one by one (`[c, c]` for every patch first, then `[c, d]`, `c < d`, sorted).
    pub fn near(&self) -> &[[u32; 2]] {
        &self.near
    }

    /// The index in [`Patches::near`] of the pair of patches `c` and `d` (either order), `None` when they are
    /// farther apart than the horizon.
    pub fn near_index(&self, c: u32, d: u32) -> Option<u32> {
        if c == d {
            return Some(c);
        }
        let key = [c.min(d), c.max(d)];
        let rest = &self.near[self.centre.len()..];
        rest.binary_search(&key).ok().map(|k| (k + self.centre.len()) as u32)
    }

    /// The bounding box of each patch's members at pose `x` (every point of a primitive a patch owns lies in it).
    pub fn boxes_at(&self, x: &[f64]) -> Vec<(DVec3, DVec3)> {
        use rayon::prelude::*;
        (0..self.centre.len())
            .into_par_iter()
            .map(|c| {
                self.partition.members(c).iter().fold(
                    (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                    |(l, h), &v| {
                        let p = pos(x, v);
                        (l.min(p), h.max(p))
                    },
                )
            })
            .collect()
    }

    /// Per patch pair of [`Patches::near`], how far its primitives may have come closer at `x` (see
    /// [`Motion`]); `None` when the patch pairs beyond the horizon are not covered (the largest motion is more
    /// than `(G − reach) / 2`) or nothing was cut.
    pub fn motions(&self, x_ref: &[f64], x: &[f64]) -> Option<Vec<Motion>> {
        use rayon::prelude::*;
        if !self.is_built() {
            return None;
        }
        let u: Vec<f64> = x.iter().zip(x_ref).map(|(a, b)| a - b).collect();
        let f0 = self.fits(&u);
        let u0 = f0.iter().map(|f| f.largest).fold(0.0, f64::max);
        if !(self.horizon - self.reach - 2.0 * u0 >= 0.0) {
            return None;
        }
        Some(
            self.near
                .par_iter()
                .zip(&self.near_m)
                .map(|(&[c, d], &m)| {
                    let (c, d) = (c as usize, d as usize);
                    let (c0, d0) = (&f0[c], &f0[d]);
                    let zero = c0.largest + d0.largest;
                    let z0 = m - self.reach - zero;
                    if z0 >= 0.0 {
                        return Motion { slack: z0, sigma: 0.0, loss: f64::INFINITY, zero };
                    }
                    let delta0 = if c == d { 0.0 } else { self.delta(c, d, c0, d0) };
                    let loss = delta0 + c0.residual + d0.residual;
                    let sigma = 1.0 - c0.norm;
                    Motion { slack: z0.max(sigma * m - loss - self.reach), sigma, loss, zero }
                })
                .collect(),
        )
    }

    fn members(&self, c: usize) -> (&[u32], &[DVec3]) {
        let p = &self.partition;
        let r = p.start[c] as usize..p.start[c + 1] as usize;
        (&p.members[r.clone()], &self.offsets[r])
    }

    /// Every patch's fit of the field `w` (per vertex, length `3n`), patches in parallel.
    fn fits(&self, w: &[f64]) -> Vec<Fit> {
        use rayon::prelude::*;
        (0..self.centre.len())
            .into_par_iter()
            .map(|c| {
                let (m, offsets) = self.members(c);
                let b = m.iter().map(|&v| pos(w, v)).sum::<DVec3>() / m.len() as f64;
                let mut cross = DMat3::ZERO;
                for (&v, &d) in m.iter().zip(offsets) {
                    let dw = pos(w, v) - b;
                    cross += DMat3::from_cols(dw * d.x, dw * d.y, dw * d.z);
                }
                let a = cross * self.inverse_moment[c];
                let (mut residual, mut largest) = (0.0f64, 0.0f64);
                for (&v, &d) in m.iter().zip(offsets) {
                    let wv = pos(w, v);
                    residual = residual.max((wv - (a * d + b)).length_squared());
                    largest = largest.max(wv.length_squared());
                }
                // `‖(A + Aᵀ)/2‖_F`: diagonal terms, and each off-diagonal pair's mean twice.
                let (xy, xz, yz) =
                    (0.5 * (a.y_axis.x + a.x_axis.y), 0.5 * (a.z_axis.x + a.x_axis.z), 0.5 * (a.z_axis.y + a.y_axis.z));
                let norm = (a.x_axis.x.powi(2)
                    + a.y_axis.y.powi(2)
                    + a.z_axis.z.powi(2)
                    + 2.0 * (xy * xy + xz * xz + yz * yz))
                    .sqrt();
                Fit { a, b, residual: residual.sqrt(), largest: largest.sqrt(), norm }
            })
            .collect()
    }

    /// `max |(f − g)(q)|` over the corners `q` of patch `d`'s box, for the fits `f` of patch `c` and `g` of `d`
    /// (an affine function's norm is largest at a corner).
    fn delta(&self, c: usize, d: usize, f: &Fit, g: &Fit) -> f64 {
        let m = f.a - g.a;
        let (lo, span) = (self.lo[d], self.hi[d] - self.lo[d]);
        let at_lo = f.a * (lo - self.centre[c]) + f.b - g.a * (lo - self.centre[d]) - g.b;
        let (ex, ey, ez) = (m.x_axis * span.x, m.y_axis * span.y, m.z_axis * span.z);
        let mut worst = 0.0f64;
        for k in 0..8 {
            let mut v = at_lo;
            if k & 1 != 0 {
                v += ex;
            }
            if k & 2 != 0 {
                v += ey;
            }
            if k & 4 != 0 {
                v += ez;
            }
            worst = worst.max(v.length_squared());
        }
        worst.sqrt()
    }

    /// The list's slack at `x` and the largest `α ≤ alpha_max` keeping it valid along `x + α dx` (`dx`
    /// `None`: only the slack; `cap` is then `alpha_max` when valid). `x_ref` is the list's reference pose.
    /// Deterministic: a minimum over patch pairs, in any order.
    pub fn bound(&self, x_ref: &[f64], x: &[f64], dx: Option<&[f64]>, alpha_max: f64) -> Bound {
        use rayon::prelude::*;
        if self.centre.is_empty() {
            // Not built: no guarantee.
            return Bound { slack: f64::NEG_INFINITY, cap: 0.0 };
        }
        let u: Vec<f64> = x.iter().zip(x_ref).map(|(a, b)| a - b).collect();
        let f0 = self.fits(&u);
        let fd = dx.map(|d| self.fits(d));
        // Far patch pairs: the zero map with the largest motion anywhere.
        let u0 = f0.iter().map(|f| f.largest).fold(0.0, f64::max);
        let ud = fd.as_ref().map_or(0.0, |f| f.iter().map(|f| f.largest).fold(0.0, f64::max));
        let far = self.horizon - self.reach - 2.0 * u0;
        let upper = alpha_max.min(step(far, 2.0 * ud));
        let enough = if fd.is_some() { 0.5 * (self.limit - self.reach) } else { 0.0 };
        // Each patch's largest motion and largest step (zero without a step), side by side: most patch pairs need
        // nothing else.
        let largest: Vec<[f64; 2]> = match &fd {
            Some(fd) => f0.iter().zip(fd).map(|(f, g)| [f.largest, g.largest]).collect(),
            None => f0.iter().map(|f| [f.largest, 0.0]).collect(),
        };
        let pair = |c: usize, d: usize, m: f64| {
            let ([c0, cd], [d0, dd]) = (largest[c], largest[d]);
            // The zero map on both sides, and the fitted maps.
            let z0 = m - self.reach - c0 - d0;
            let z1 = cd + dd;
            // Enough on its own (most patch pairs, those farther apart than the motion): the fits are not
            // needed, and the slack reported only has to say "valid, with half the margin left" when it is.
            if z0 >= enough && step(z0, z1) >= upper {
                return (z0, upper);
            }
            let (c0, d0) = (&f0[c], &f0[d]);
            let delta0 = if c == d { 0.0 } else { self.delta(c, d, c0, d0) };
            let s0 = (1.0 - c0.norm) * m - delta0 - c0.residual - d0.residual - self.reach;
            let slack = z0.max(s0);
            let Some(fd) = &fd else { return (slack, alpha_max) };
            // Slopes along the step (the fits of `dx`).
            let (cs, ds) = (&fd[c], &fd[d]);
            let deltad = if c == d { 0.0 } else { self.delta(c, d, cs, ds) };
            let s1 = cs.norm * m + deltad + cs.residual + ds.residual;
            // `σ = 1 − ‖S‖` must stay non-negative along the step too.
            let fitted = step(s0, s1).min(step(1.0 - c0.norm, cs.norm));
            (slack, step(z0, z1).max(fitted))
        };
        let (near_slack, near_cap) = self
            .near
            .par_iter()
            .zip(&self.near_m)
            .map(|(&[c, d], &m)| pair(c as usize, d as usize, m))
            .reduce(|| (f64::INFINITY, f64::INFINITY), |a, b| (a.0.min(b.0), a.1.min(b.1)));
        let slack = far.min(near_slack);
        let cap = alpha_max.min(step(far, 2.0 * ud)).min(near_cap);
        Bound { slack, cap: if slack >= 0.0 { cap.max(0.0) } else { 0.0 } }
    }
}

/// The largest `α ≥ 0` with `s0 − α s1 ≥ 0` (`−∞` when `s0 < 0`, `+∞` when `s1 ≤ 0`).
fn step(s0: f64, s1: f64) -> f64 {
    if !(s0 >= 0.0) {
        f64::NEG_INFINITY
    } else if s1 > 0.0 {
        s0 / s1
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::geometry::{point_triangle_distance, segment_segment_distance};
    use super::*;

    /// A flat `n × n` grid of unit size in the `xy` plane: positions, triangles, edges.
    pub(in crate::contact) fn sheet(n: u32) -> (Vec<f64>, Vec<[u32; 3]>, Vec<[u32; 2]>) {
        let id = |i: u32, j: u32| i * (n + 1) + j;
        let mut x = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                x.extend([j as f64 / n as f64, i as f64 / n as f64, 0.0]);
            }
        }
        let mut faces = Vec::new();
        for i in 0..n {
            for j in 0..n {
                faces.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
            }
        }
        let mut edges: Vec<[u32; 2]> = faces
            .iter()
            .flat_map(|f| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]])
            .map(|[a, b]| [a.min(b), a.max(b)])
            .collect();
        edges.sort_unstable();
        edges.dedup();
        (x, faces, edges)
    }

    /// The smallest distance at pose `x` over the non-incident vertex–triangle and edge–edge pairs that were at
    /// least `limit` apart at `x_ref` (the pairs a candidate list built at `x_ref` leaves out).
    pub(in crate::contact) fn closest_missing(
        x_ref: &[f64],
        x: &[f64],
        faces: &[[u32; 3]],
        edges: &[[u32; 2]],
        limit: f64,
    ) -> f64 {
        let mut closest = f64::INFINITY;
        let n = x.len() as u32 / 3;
        for v in 0..n {
            for f in faces.iter().filter(|f| !f.contains(&v)) {
                let d = |x: &[f64]| point_triangle_distance(pos(x, v), pos(x, f[0]), pos(x, f[1]), pos(x, f[2]));
                if d(x_ref) >= limit {
                    closest = closest.min(d(x));
                }
            }
        }
        for (k, a) in edges.iter().enumerate() {
            for b in edges[k + 1..].iter().filter(|b| !b.iter().any(|v| a.contains(v))) {
                let d = |x: &[f64]| segment_segment_distance(pos(x, a[0]), pos(x, a[1]), pos(x, b[0]), pos(x, b[1]));
                if d(x_ref) >= limit {
                    closest = closest.min(d(x));
                }
            }
        }
        closest
    }

    const N: u32 = 10;
    const REACH: f64 = 0.01;
    const LIMIT: f64 = 0.04;

    fn patches(x: &[f64], faces: &[[u32; 3]], edges: &[[u32; 2]]) -> Patches {
        let edge = 1.0 / N as f64;
        Patches::new(faces, edges, x, 3.0 * edge, 6.0 * edge, LIMIT, REACH)
    }

    #[test]
    fn an_affine_motion_keeps_the_list_valid_far_beyond_the_plain_rule() {
        let (x, faces, edges) = sheet(N);
        let p = patches(&x, &faces, &edges);
        assert!(p.bound(&x, &x, None, 1.0).slack >= LIMIT - REACH - 1e-12, "a fresh list has its whole margin");
        // Grow by 10 %, turn by 5° and shift: vertices move up to 0.24, sixteen times the plain rule's room.
        let (c, s) = (5f64.to_radians().cos(), 5f64.to_radians().sin());
        let moved: Vec<f64> = x
            .chunks_exact(3)
            .flat_map(|p| {
                let (px, py) = (1.1 * p[0], 1.1 * p[1]);
                [c * px - s * py + 0.1, s * px + c * py, 0.05]
            })
            .collect();
        let dx: Vec<f64> = moved.iter().zip(&x).map(|(a, b)| a - b).collect();
        let b = p.bound(&x, &x, Some(&dx), 1.0);
        assert_eq!(b.cap, 1.0, "the whole motion is allowed");
        assert!(p.bound(&x, &moved, None, 1.0).slack >= 0.0);
        assert!(closest_missing(&x, &moved, &faces, &edges, LIMIT) >= REACH);
    }

    #[test]
    fn a_turned_patch_keeps_its_distances_in_the_bound() {
        // The sheet turned by 40° about its centre (in its plane): every distance is kept, vertices move up to
        // 0.48. Each patch's fit is about `R − I`, whose Frobenius norm is 0.97 (a bound with it keeps 3 % of a
        // distance and fails); its symmetric part's is 0.33.
        let (x, faces, edges) = sheet(N);
        let p = Patches::new(&faces, &edges, &x, 3.0 / N as f64, 2.0, LIMIT, REACH);
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        let turned: Vec<f64> = x
            .chunks_exact(3)
            .flat_map(|q| {
                let (px, py) = (q[0] - 0.5, q[1] - 0.5);
                [0.5 + c * px - s * py, 0.5 + s * px + c * py, q[2]]
            })
            .collect();
        let u: Vec<f64> = turned.iter().zip(&x).map(|(a, b)| a - b).collect();
        for f in p.fits(&u) {
            let whole =
                (f.a.x_axis.length_squared() + f.a.y_axis.length_squared() + f.a.z_axis.length_squared()).sqrt();
            assert!(whole > 0.9 && f.norm < 0.35, "fitted map's norm {whole}, its symmetric part's {}", f.norm);
        }
        let slack = p.bound(&x, &turned, None, 1.0).slack;
        assert!(slack > 0.0, "the turn keeps the list valid: slack {slack}");
        assert!(closest_missing(&x, &turned, &faces, &edges, LIMIT) >= LIMIT - 1e-12);
    }

    #[test]
    fn folding_onto_itself_is_stopped_before_missing_pairs_come_within_reach() {
        let (x, faces, edges) = sheet(N);
        let p = patches(&x, &faces, &edges);
        // Fold the half x > 0.5 flat over the other half, a little above it, and shake every vertex a little.
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let target: Vec<f64> = x
            .chunks_exact(3)
            .flat_map(|p| {
                let (fx, fz) = if p[0] > 0.5 { (1.0 - p[0], 0.003) } else { (p[0], 0.0) };
                [fx + 0.002 * rnd(), p[1] + 0.002 * rnd(), fz + 0.002 * rnd()]
            })
            .collect();
        let dx: Vec<f64> = target.iter().zip(&x).map(|(a, b)| a - b).collect();
        let b = p.bound(&x, &x, Some(&dx), 1.0);
        assert!(b.cap > 0.0 && b.cap < 1.0, "the fold is allowed part of the way: {}", b.cap);
        for k in 0..=8 {
            let alpha = b.cap * k as f64 / 8.0;
            let at: Vec<f64> = x.iter().zip(&dx).map(|(a, d)| a + alpha * d).collect();
            assert!(p.bound(&x, &at, None, 1.0).slack >= -1e-12, "valid at α = {alpha}");
            let closest = closest_missing(&x, &at, &faces, &edges, LIMIT);
            assert!(closest >= REACH, "a missing pair came within {closest} at α = {alpha}");
        }
        // The bound is never below the plain rule (every vertex within half the margin).
        let longest = dx.chunks_exact(3).map(|d| pos(d, 0).length()).fold(0.0, f64::max);
        assert!(b.cap >= 0.5 * (LIMIT - REACH) / longest - 1e-12);
    }
}
