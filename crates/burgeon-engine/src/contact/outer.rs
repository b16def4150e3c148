//! The outer candidate list: a wider Verlet list that the working list is rebuilt from, without a broad phase.
//!
//! A rebuild of the working list (limit `L = ξ + ŝ + m`, module docs of [`super`]) by the grid tests every pair of
//! primitives whose boxes overlap, and on a smooth surface nearly all of them are pairs that are near only
//! because they are near *on the surface*: on the 10k crumpling disk, an empty list cost 1.4 million box tests and
//! 357,000 exact distances. Those pairs keep their distances while the surface around them moves affinely, so the
//! outer list keeps them: it holds every non-incident pair closer than `L₂ = L' + m` at its own reference pose
//! `x_o`, with its distance there, and a patch decomposition of `x_o` (module [`super::patches`], limit `L₂`,
//! reach `L'`). It serves working lists of limit up to `L' = L + m / 4` (the margin follows the growing mean
//! edge).
//!
//! # Filling the working list at `x`
//! For each pair of nearby patches, the patch bound at `x` says whether every pair of their primitives missing
//! from the outer list is still at least `L'` apart (slack ≥ 0). For those patch pairs the working list takes the
//! outer list's pairs that are closer than `L` at `x`: a pair whose distance at `x_o` and the patch pair's motion
//! keep it beyond `L` is out at once, the others by their exact distance. For the other patch pairs (folds moving
//! against each other) it tests every pair of the two patches' primitives, skipping at once the patch pairs whose
//! current boxes are `L` apart. Patches farther apart than the horizon are covered by the largest motion. So the
//! working list is exactly the set of pairs closer than `L` at `x`, as a direct search finds it (it is sorted, so
//! it is the same list). When the full tests would cost more than [`BUDGET_PER_EDGE`] per mesh edge, or the largest
//! motion leaves the horizon uncovered, the outer list is rebuilt at `x` instead (by the grid, at `L₂`).
//!
//! The working list's own patches take the outer list's partition, and its patch pairs while the surface has moved
//! too little since `x_o` for a pair to have come within the working list's horizon from beyond the outer list's.

use glam::DVec3;
use rayon::prelude::*;

use super::patches::Patches;
use super::{Near, ee_pair, pt_pair};

/// Candidate pairs: `(vertex, face)` or `(edge, edge)`.
type Pairs = Vec<[u32; 2]>;

/// Items grouped by patch: `items[start[c]..start[c + 1]]` are patch `c`'s, in index order.
#[derive(Clone, Debug, Default)]
struct Groups {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Groups {
    /// Items `0..n` grouped by `group(i)` (below `groups`), by a counting sort.
    fn new(groups: usize, n: usize, group: impl Fn(usize) -> u32) -> Self {
        let mut start = vec![0u32; groups + 1];
        for i in 0..n {
            start[group(i) as usize + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut next = start.clone();
        let mut items = vec![0u32; n];
        for i in 0..n {
            let slot = &mut next[group(i) as usize];
            items[*slot as usize] = i as u32;
            *slot += 1;
        }
        Self { start, items }
    }

    fn of(&self, c: u32) -> &[u32] {
        &self.items[self.start[c as usize] as usize..self.start[c as usize + 1] as usize]
    }
}

/// The outer list and what filling the working list from it needs (plain data, rebuilt with it).
#[derive(Clone, Debug, Default)]
pub(super) struct Outer {
    x_ref: Vec<f64>,
    faces_len: usize,
    /// The largest limit `L'` of the working lists it can fill (its patches' reach).
    target: f64,
    patches: Patches,
    /// Vertex–triangle pairs `(vertex, face)` and edge–edge pairs `(a, b)`, `a < b`, with the index of their
    /// patch pair in `patches.near()` (`u32::MAX` when there is none: then the far rule covers the pair's patches)
    /// and their distance at `x_ref`.
    pt: Vec<[u32; 2]>,
    pt_at: Vec<(u32, f64)>,
    ee: Vec<[u32; 2]>,
    ee_at: Vec<(u32, f64)>,
    /// The vertices, faces and edges each patch owns.
    verts: Groups,
    faces: Groups,
    edges: Groups,
}

/// The full tests a fill may spend, per mesh edge, before a rebuild of the outer list is cheaper (a test that
/// the bounding spheres settle costs a few nanoseconds; a fill of the 10k disk about 4 ms, a rebuild of its outer
/// list about 50 ms).
const BUDGET_PER_EDGE: usize = 30;

impl Outer {
    /// Whether the outer list can fill a working list of limit `limit` for this mesh.
    pub fn covers(&self, x: &[f64], faces: &[[u32; 3]], limit: f64) -> bool {
        self.patches.is_built() && self.x_ref.len() == x.len() && self.faces_len == faces.len() && limit <= self.target
    }

    /// The limits of an outer list for working lists of limit `limit` and margin `margin`: the largest working
    /// limit it serves, `L + m / 4` (the margin follows the growing surface's mean edge, so the next growth step's
    /// list is a little wider), and `L₂`, a margin beyond that.
    pub fn limits_for(limit: f64, margin: f64) -> (f64, f64) {
        let target = limit + 0.25 * margin;
        (target, target + margin)
    }

    /// The outer list of pose `x`, from the pairs closer than `L₂` found there, with its patches (cut at `x` with
    /// limit `L₂` and reach `target`).
    pub fn new(
        faces: &[[u32; 3]],
        x: &[f64],
        (pt, ee): (Vec<[u32; 2]>, Vec<[u32; 2]>),
        edges: &[[u32; 2]],
        patches: Patches,
        target: f64,
    ) -> Self {
        let part = patches.partition().clone();
        let at = |a: u32, b: u32| patches.near_index(part.patch_of(a), part.patch_of(b)).unwrap_or(u32::MAX);
        let pt_at = pt
            .par_iter()
            .map(|&[v, f]| (at(v, faces[f as usize][0]), pt_pair(x, faces, v, f).delta.length()))
            .collect();
        let ee_at = ee
            .par_iter()
            .map(|&[a, b]| (at(edges[a as usize][0], edges[b as usize][0]), ee_pair(x, edges, a, b).delta.length()))
            .collect();
        let count = part.count();
        let verts = Groups::new(count, x.len() / 3, |v| part.patch_of(v as u32));
        let owned_faces = Groups::new(count, faces.len(), |f| part.patch_of(faces[f][0]));
        let owned_edges = Groups::new(count, edges.len(), |e| part.patch_of(edges[e][0]));
        Self {
            x_ref: x.to_vec(),
            faces_len: faces.len(),
            target,
            patches,
            pt,
            pt_at,
            ee,
            ee_at,
            verts,
            faces: owned_faces,
            edges: owned_edges,
        }
    }

    /// The patches of the working list at `x` (its reference pose, horizon `horizon`, limit `limit`, reach `reach`):
    /// of the outer list's partition, and with its patch pairs when those are sure to include every pair closer
    /// than `horizon` at `x`: the outer list's horizon less `2√3` times the largest motion `U` since its pose (each
    /// box side moves at most `U` along each axis, so the gap vector's components shrink by at most `2U`).
    pub fn patches_at(&self, x: &[f64], horizon: f64, limit: f64, reach: f64) -> Patches {
        let moved = x
            .par_chunks_exact(3)
            .zip(self.x_ref.par_chunks_exact(3))
            .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
            .reduce(|| 0.0, f64::max)
            .sqrt();
        let near = (self.patches.horizon() - 2.0 * 3f64.sqrt() * moved >= horizon).then(|| self.patches.near());
        Patches::on(self.patches.partition().clone(), x, horizon, limit, reach, near)
    }

    /// The pairs closer than `near.limit` at `x` (`near` holds `x`'s data), sorted, or `None` when the outer list
    /// should be rebuilt at `x` first (see the module docs).
    pub fn fill(&self, faces: &[[u32; 3]], edges: &[[u32; 2]], x: &[f64], near: &Near) -> Option<(Pairs, Pairs)> {
        let limit = near.limit;
        let motion = self.patches.motions(&self.x_ref, x)?;
        let boxes = self.patches.boxes_at(x);
        let apart = |c: u32, d: u32| {
            let ((lc, hc), (ld, hd)) = (boxes[c as usize], boxes[d as usize]);
            (lc - hd).max(ld - hc).max(DVec3::ZERO).length_squared() >= limit * limit
        };
        let pairs = self.patches.near();
        let (v, f, e) = (&self.verts, &self.faces, &self.edges);
        let mut cost = 0usize;
        let mut full = Vec::new();
        for (k, (&[c, d], m)) in pairs.iter().zip(&motion).enumerate() {
            if m.slack >= 0.0 || apart(c, d) {
                continue;
            }
            let size = |p: u32| (v.of(p).len(), f.of(p).len(), e.of(p).len());
            let ((vc, fc, ec), (vd, fd, ed)) = (size(c), size(d));
            cost += if c == d { vc * fc + ec * ec / 2 } else { vc * fd + vd * fc + ec * ed };
            full.push(k as u32);
        }
        if cost > BUDGET_PER_EDGE * edges.len() {
            return None;
        }
        // A pair of a patch pair that is still valid: out at once when the motion cannot have brought it within
        // the limit, else by its exact distance. The patch pairs tested in full give theirs below.
        let maybe = |k: u32, d: f64| match motion.get(k as usize) {
            None => true,
            Some(m) => m.slack >= 0.0 && m.lower(d) < limit,
        };
        let kept = |pairs: &[[u32; 2]], at: &[(u32, f64)], near_now: &(dyn Fn(u32, u32) -> bool + Sync)| -> Pairs {
            pairs
                .par_iter()
                .zip(at)
                .filter(|&(&[a, b], &(k, d))| maybe(k, d) && near_now(a, b))
                .map(|(p, _)| *p)
                .collect()
        };
        let mut pt = kept(&self.pt, &self.pt_at, &|v, f| near.pt(x, faces, v, f));
        let mut ee = kept(&self.ee, &self.ee_at, &|a, b| near.ee(x, edges, a, b));
        let (more_pt, more_ee): (Vec<Pairs>, Vec<Pairs>) =
            full.par_iter().map(|&k| self.every_pair(faces, edges, x, near, pairs[k as usize])).unzip();
        pt.extend(more_pt.into_iter().flatten());
        ee.extend(more_ee.into_iter().flatten());
        pt.par_sort_unstable();
        ee.par_sort_unstable();
        Some((pt, ee))
    }

    /// Every non-incident pair of primitives owned by patches `c` and `d` (each pair once) that is closer than
    /// `near.limit` at `x`.
    fn every_pair(
        &self,
        faces: &[[u32; 3]],
        edges: &[[u32; 2]],
        x: &[f64],
        near: &Near,
        [c, d]: [u32; 2],
    ) -> (Pairs, Pairs) {
        let (mut pt, mut ee) = (Vec::new(), Vec::new());
        let mut vertex_face = |p: u32, q: u32| {
            for &v in self.verts.of(p) {
                for &f in self.faces.of(q) {
                    if !faces[f as usize].contains(&v) && near.pt(x, faces, v, f) {
                        pt.push([v, f]);
                    }
                }
            }
        };
        vertex_face(c, d);
        if c != d {
            vertex_face(d, c);
        }
        let disjoint = |a: u32, b: u32| {
            let (ea, eb) = (edges[a as usize], edges[b as usize]);
            ea[0] != eb[0] && ea[0] != eb[1] && ea[1] != eb[0] && ea[1] != eb[1]
        };
        let (ec, ed) = (self.edges.of(c), self.edges.of(d));
        for (i, &a) in ec.iter().enumerate() {
            let others = if c == d { &ec[i + 1..] } else { ed };
            for &b in others {
                let (a, b) = (a.min(b), a.max(b));
                if disjoint(a, b) && near.ee(x, edges, a, b) {
                    ee.push([a, b]);
                }
            }
        }
        (pt, ee)
    }
}

#[cfg(test)]
mod tests {
    use super::super::patches::tests::{closest_missing, sheet};
    use super::super::{Cache, Rebuild, Scratch, candidates, refresh};

    const N: u32 = 16;
    const REACH: f64 = 0.01;
    const MARGIN: f64 = 0.02;

    /// The sheet folded about the line `x = 0.5` by `angle` (the half `x > 0.5` turns over the other), with a
    /// ripple of amplitude `ripple` across it (motion that no patch's affine map follows).
    fn folded(x: &[f64], angle: f64, ripple: f64) -> Vec<f64> {
        let (c, s) = (angle.cos(), angle.sin());
        x.chunks_exact(3)
            .flat_map(|p| {
                let z = ripple * (9.0 * p[0]).sin() * (7.0 * p[1]).cos();
                let r = p[0] - 0.5;
                if r > 0.0 { [0.5 + c * r - s * z, p[1], s * r + c * z] } else { [p[0], p[1], z] }
            })
            .collect()
    }

    /// Rebuilds the cache's list at `x` and asserts it is the set of pairs a grid search finds there (`at` names
    /// the pose in the message); returns that set.
    #[allow(clippy::too_many_arguments)]
    fn rebuilt_as_the_grid_finds(
        cache: &mut Cache,
        grid: &mut Scratch,
        faces: &[[u32; 3]],
        edges: &[[u32; 2]],
        x: &[f64],
        reach: f64,
        margin: f64,
        at: &str,
    ) -> (Vec<[u32; 2]>, Vec<[u32; 2]>) {
        refresh(cache, faces, edges, x, reach, margin, true, Rebuild::Asked);
        let edge = super::super::mean_edge_length(edges, x);
        let (mut pt, ee) = candidates(grid, faces, edges, x, edge, reach + margin);
        pt.sort_unstable();
        assert_eq!(cache.pt, pt, "vertex–triangle pairs at {at}");
        assert_eq!(cache.ee, ee, "edge–edge pairs at {at}");
        (pt, ee)
    }

    #[test]
    fn a_list_filled_from_the_outer_list_is_what_the_grid_finds() {
        let (x0, faces, edges) = sheet(N);
        let mut cache = Cache { outer_from: Some(0), ..Cache::default() };
        let mut grid = Scratch::default();
        let steps = 48;
        let mut closest = 0;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let x = folded(&x0, 0.97 * std::f64::consts::PI * t, 0.01 * t);
            let (pt, ee) = rebuilt_as_the_grid_finds(
                &mut cache,
                &mut grid,
                &faces,
                &edges,
                &x,
                REACH,
                MARGIN,
                &format!("step {k}"),
            );
            closest = closest.max(pt.len() + ee.len());
        }
        assert!(closest > 100, "the fold brings the halves within the limit: {closest} pairs at most");
        assert_eq!(cache.rebuilds(), steps + 1);
        let filled = cache.rebuilds() - cache.outer_rebuilds;
        assert!(filled > steps / 2 && cache.outer_rebuilds > 1, "{filled} filled, {} searched", cache.outer_rebuilds);
    }

    #[test]
    fn pairs_that_a_local_dent_brings_close_are_found_by_testing_its_patches_in_full() {
        // The sheet folded to 0.9 π, then a dent pushes part of the upper half towards the lower one: pairs
        // that were beyond `L₂` come within the limit while the rest of the surface keeps still.
        let (x0, faces, edges) = sheet(32);
        let base = folded(&x0, 0.9 * std::f64::consts::PI, 0.0);
        // The upper half's normal towards the lower half; reach and margin scaled to the finer sheet.
        let normal = [-(0.9 * std::f64::consts::PI).sin(), 0.0, (0.9 * std::f64::consts::PI).cos()];
        let (reach, margin) = (0.5 * REACH, 0.5 * MARGIN);
        let (mut cache, mut grid) = (Cache { outer_from: Some(0), ..Cache::default() }, Scratch::default());
        let mut found_new = false;
        for k in 0..=10 {
            let depth = 0.003 * k as f64;
            let x: Vec<f64> = base
                .chunks_exact(3)
                .zip(x0.chunks_exact(3))
                .flat_map(|(p, q)| {
                    let d2 = ((q[0] - 0.62).powi(2) + (q[1] - 0.5).powi(2)) / 0.06f64.powi(2);
                    let push = if q[0] > 0.5 && d2 < 1.0 { depth * (1.0 - d2).powi(2) } else { 0.0 };
                    [p[0] + push * normal[0], p[1], p[2] + push * normal[2]]
                })
                .collect();
            let (pt, ee) = rebuilt_as_the_grid_finds(
                &mut cache,
                &mut grid,
                &faces,
                &edges,
                &x,
                reach,
                margin,
                &format!("depth {depth}"),
            );
            if cache.outer_rebuilds == 1 {
                found_new |=
                    pt.iter().any(|p| !cache.outer.pt.contains(p)) || ee.iter().any(|p| !cache.outer.ee.contains(p));
            }
        }
        assert!(found_new, "the dent brought pairs missing from the outer list within the limit before it was rebuilt");
    }

    #[test]
    fn a_filled_lists_patch_bound_keeps_the_missing_pairs_beyond_the_reach() {
        // The list's patches reuse the outer list's partition and patch pairs: their bound must still hold.
        let (x0, faces, edges) = sheet(10);
        let (reach, margin) = (0.01, 0.03);
        let mut cache = Cache { outer_from: Some(0), ..Cache::default() };
        let x1 = folded(&x0, 0.3, 0.0);
        refresh(&mut cache, &faces, &edges, &x1, reach, margin, true, Rebuild::Asked);
        let x2 = folded(&x0, 0.4, 0.002);
        refresh(&mut cache, &faces, &edges, &x2, reach, margin, true, Rebuild::Asked);
        assert_eq!(cache.outer_rebuilds, 1, "the second list is filled");
        for k in 1..=24 {
            let x = folded(&x0, 0.4 + 0.02 * k as f64, 0.002 + 0.0002 * k as f64);
            let slack = cache.patches.bound(&cache.x_ref, &x, None, 0.0).slack;
            if slack < 0.0 {
                assert!(k > 1, "a small further fold keeps the list valid");
                return;
            }
            let closest = closest_missing(&cache.x_ref, &x, &faces, &edges, reach + margin);
            assert!(closest >= reach, "a missing pair at {closest} with slack {slack} (fold step {k})");
        }
        panic!("the fold never used up the list's room");
    }
}
