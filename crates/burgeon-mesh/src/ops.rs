//! Local topology operations: edge split, edge flip and edge collapse.
//!
//! Each operation first checks that it is legal and returns [`MeshError::OperationRefused`] without touching
//! anything when it is not; when it succeeds the mesh is again a valid manifold (checked in the tests by
//! [`Mesh::validate`] after every single operation), face orientation is preserved, ids of untouched elements
//! are unchanged, new elements get fresh ids appended at the end, and every attribute column is updated by its
//! declared transfer rule ([`VertexTransfer`](crate::VertexTransfer), [`EdgeTransfer`], [`FaceTransfer`]).
//!
//! Notation in the comments: `h` is half-edge `2e` going `a → b`, `t = twin(h)`; the face of `h` is
//! `(a, b, c)` and that of `t` is `(b, a, d)`.

use glam::DVec3;

use crate::attributes::{Blend, EdgeTransfer, FaceTransfer, blend_vertex};
use crate::error::MeshError;
use crate::geometry::{cevian_length, flip_diagonal_from_lengths};
use crate::ids::{EdgeId, NONE, VertexId};
use crate::mesh::Mesh;

fn refuse(msg: String) -> MeshError {
    MeshError::OperationRefused(msg)
}

impl Mesh {
    fn check_live_edge(&self, e: EdgeId, op: &str) -> Result<(), MeshError> {
        if self.is_edge_live(e) { Ok(()) } else { Err(refuse(format!("{op}: edge {e} is not a live edge"))) }
    }

    fn pos(&self, v: u32) -> DVec3 {
        self.positions[v as usize]
    }

    fn nxt(&self, h: u32) -> u32 {
        self.he_next[h as usize]
    }

    /// Splits edge `e = (a, b)` at its chord midpoint `m = (x_a + x_b) / 2`, connecting `m` to the opposite
    /// vertex of each of its one or two faces. Boundary edges are allowed (one new face instead of two).
    ///
    /// Ids: `e` becomes `(a, m)`; the new edge `(m, b)` and the new edges `(m, c)`, `(m, d)` get fresh ids; the
    /// face `(a, b, c)` keeps its id as `(a, m, c)` and `(m, b, c)` is new (likewise on the other side).
    /// Transfers: vertex columns blend `a, b` with weights `½, ½`; edge and face columns as documented on
    /// [`EdgeTransfer`] and [`FaceTransfer`]. Returns the new vertex. Refused only for a dead edge.
    pub fn split_edge(&mut self, e: EdgeId) -> Result<VertexId, MeshError> {
        self.check_live_edge(e, "split")?;
        let h = 2 * e.raw();
        let t = h ^ 1;
        let (hu, tu) = (h as usize, t as usize);
        let a = self.he_origin[hu];
        let b = self.he_origin[tu];
        let fh = self.he_face[hu];
        let ft = self.he_face[tu];
        // (next, prev, opposite vertex) of each side, captured before rewiring.
        let side_h = (fh != NONE).then(|| {
            let hn = self.nxt(h);
            let hp = self.nxt(hn);
            (hn, hp, self.he_origin[hp as usize])
        });
        let side_t = (ft != NONE).then(|| {
            let tn = self.nxt(t);
            let tp = self.nxt(tn);
            (tn, tp, self.he_origin[tp as usize])
        });

        let m = self.alloc_vertex((self.pos(a) + self.pos(b)) * 0.5);
        let e2 = self.alloc_edge(m, b);
        let h2 = 2 * e2;
        let t2 = h2 + 1;
        self.he_origin[tu] = m;
        let mut new_ec = None;
        let mut new_ed = None;
        let mut new_fh = None;
        let mut new_ft = None;
        if let Some((hn, hp, c)) = side_h {
            // (a, b, c) → (a, m, c) [h, x, hp] + (m, b, c) [h2, hn, y]
            let ec = self.alloc_edge(m, c);
            let (x, y) = (2 * ec, 2 * ec + 1);
            let f1 = self.alloc_face();
            self.he_next[hu] = x;
            self.he_next[x as usize] = hp;
            self.he_next[hp as usize] = h;
            self.he_face[x as usize] = fh;
            self.f_he[fh as usize] = h;
            self.he_next[h2 as usize] = hn;
            self.he_next[hn as usize] = y;
            self.he_next[y as usize] = h2;
            for k in [h2, hn, y] {
                self.he_face[k as usize] = f1;
            }
            self.f_he[f1 as usize] = h2;
            new_ec = Some(ec);
            new_fh = Some(f1);
        }
        if let Some((tn, tp, d)) = side_t {
            // (b, a, d) → (m, a, d) [t, tn, q] + (b, m, d) [t2, p, tp]
            let ed = self.alloc_edge(m, d);
            let (p, q) = (2 * ed, 2 * ed + 1);
            let g1 = self.alloc_face();
            self.he_next[tn as usize] = q;
            self.he_next[q as usize] = t;
            self.he_face[q as usize] = ft;
            self.f_he[ft as usize] = t;
            self.he_next[t2 as usize] = p;
            self.he_next[p as usize] = tp;
            self.he_next[tp as usize] = t2;
            for k in [t2, p, tp] {
                self.he_face[k as usize] = g1;
            }
            self.f_he[g1 as usize] = t2;
            new_ed = Some(ed);
            new_ft = Some(g1);
        }
        // Out-half-edges: m's must be the boundary one if m is on the boundary; b may have pointed at t.
        self.v_he[m as usize] = if fh == NONE {
            h2
        } else if ft == NONE {
            t
        } else {
            h2
        };
        if self.v_he[b as usize] == t {
            self.v_he[b as usize] = t2;
        }

        // ---- transfers
        let (au, bu, mu) = (a as usize, b as usize, m as usize);
        for col in &mut self.vertex_cols {
            let v = blend_vertex(col.transfer, col.value(au), col.value(bu), Blend::Half);
            col.set(mu, &v);
        }
        let eu = e.index();
        for col in &mut self.edge_cols {
            match col.transfer {
                EdgeTransfer::Metric => {
                    let l_ab = col.value(eu).to_vec();
                    let median = |col: &crate::attributes::Column<EdgeTransfer>, e1: u32, e2: u32| {
                        let (l1, l2) = (col.value(e1 as usize), col.value(e2 as usize));
                        (0..col.dim).map(|k| cevian_length(l_ab[k], l1[k], l2[k], 0.5)).collect::<Vec<f64>>()
                    };
                    if let (Some((hn, hp, _)), Some(ec)) = (side_h, new_ec) {
                        // triangle (a, b, c): L_ac = edge(hp), L_bc = edge(hn)
                        let v = median(col, hp >> 1, hn >> 1);
                        col.set(ec as usize, &v);
                    }
                    if let (Some((tn, tp, _)), Some(ed)) = (side_t, new_ed) {
                        // triangle (b, a, d): L_ad = edge(tn), L_bd = edge(tp)
                        let v = median(col, tn >> 1, tp >> 1);
                        col.set(ed as usize, &v);
                    }
                    let half: Vec<f64> = l_ab.iter().map(|l| l * 0.5).collect();
                    col.set(eu, &half);
                    col.set(e2 as usize, &half);
                }
                EdgeTransfer::Copy => {
                    for n in [Some(e2), new_ec, new_ed].into_iter().flatten() {
                        col.copy(eu, n as usize);
                    }
                }
            }
        }
        for col in &mut self.face_cols {
            for (parent, child) in [(fh, new_fh), (ft, new_ft)] {
                let Some(child) = child else { continue };
                match col.transfer {
                    FaceTransfer::Copy => col.copy(parent as usize, child as usize),
                    FaceTransfer::Extensive => {
                        let half: Vec<f64> = col.value(parent as usize).iter().map(|x| x * 0.5).collect();
                        col.set(parent as usize, &half);
                        col.set(child as usize, &half);
                    }
                }
            }
        }
        Ok(VertexId(m))
    }

    /// Flips interior edge `e = (a, b)` of faces `(a, b, c)`, `(b, a, d)` so that it joins `c` and `d`; the
    /// faces become `(d, b, c)` and `(c, a, d)` (same ids, same orientation). Returns `e`, which keeps its id.
    ///
    /// Refused for boundary edges, when `c == d`, when the edge `(c, d)` already exists, or when `a` or `b` is an
    /// interior vertex of valence 3 (it would drop below 3). No geometric test is made: a caller wanting only
    /// convex flips (e.g. Delaunay remeshing) checks that itself.
    /// Transfers: vertex columns untouched; [`EdgeTransfer::Metric`] by the two-layout rule, `Copy` keeps the
    /// value; [`FaceTransfer::Copy`] keeps each face's value, `Extensive` gives both faces the average.
    pub fn flip_edge(&mut self, e: EdgeId) -> Result<EdgeId, MeshError> {
        self.check_live_edge(e, "flip")?;
        let h = 2 * e.raw();
        let t = h ^ 1;
        let a = self.he_origin[h as usize];
        let b = self.he_origin[t as usize];
        let fh = self.he_face[h as usize];
        let ft = self.he_face[t as usize];
        if fh == NONE || ft == NONE {
            return Err(refuse(format!("flip: edge {e} ({a}, {b}) is a boundary edge")));
        }
        let hn = self.nxt(h);
        let hp = self.nxt(hn);
        let tn = self.nxt(t);
        let tp = self.nxt(tn);
        let c = self.he_origin[hp as usize];
        let d = self.he_origin[tp as usize];
        if c == d {
            return Err(refuse(format!("flip: edge {e} ({a}, {b}) has the same opposite vertex {c} on both sides")));
        }
        for v in [a, b] {
            if !self.is_boundary_vertex(VertexId(v)) && self.valence(VertexId(v)) <= 3 {
                return Err(refuse(format!(
                    "flip: edge {e} ({a}, {b}) would leave interior vertex {v} with valence < 3"
                )));
            }
        }

        if let Some(x) = self.find_edge(VertexId(c), VertexId(d)) {
            return Err(refuse(format!(
                "flip: edge {e} ({a}, {b}) would become ({c}, {d}), which already exists as edge {x}"
            )));
        }
        // ---- metric values, computed before rewiring
        let (pa, pb, pc, pd) = (self.pos(a), self.pos(b), self.pos(c), self.pos(d));
        let cur_cd = pc.distance(pd);
        let cur_diag = flip_diagonal_from_lengths(
            pa.distance(pb),
            pb.distance(pc),
            pc.distance(pa),
            pa.distance(pd),
            pd.distance(pb),
        );
        let (e_bc, e_ca, e_ad, e_db) = (hn >> 1, hp >> 1, tn >> 1, tp >> 1);
        let eu = e.index();
        for col in &mut self.edge_cols {
            if col.transfer != EdgeTransfer::Metric {
                continue;
            }
            let v: Vec<f64> = (0..col.dim)
                .map(|k| {
                    let l = |e: u32| col.value(e as usize)[k];
                    let rest = flip_diagonal_from_lengths(col.value(eu)[k], l(e_bc), l(e_ca), l(e_ad), l(e_db));
                    match (rest, cur_diag) {
                        (Some(r), Some(cd)) if cd > 0.0 && cd.is_finite() => cur_cd * r / cd,
                        (Some(r), _) => r,
                        // Degenerate rest layout: fall back to the current length (no strain).
                        (None, _) => cur_cd,
                    }
                })
                .collect();
            col.set(eu, &v);
        }

        // ---- rewire: (d, b, c) = [tp, hn, h] and (c, a, d) = [hp, tn, t]
        self.he_origin[h as usize] = c;
        self.he_origin[t as usize] = d;
        self.he_next[tp as usize] = hn;
        self.he_next[hn as usize] = h;
        self.he_next[h as usize] = tp;
        self.he_face[tp as usize] = fh;
        self.f_he[fh as usize] = h;
        self.he_next[hp as usize] = tn;
        self.he_next[tn as usize] = t;
        self.he_next[t as usize] = hp;
        self.he_face[hp as usize] = ft;
        self.f_he[ft as usize] = t;
        if self.v_he[a as usize] == h {
            self.v_he[a as usize] = tn;
        }
        if self.v_he[b as usize] == t {
            self.v_he[b as usize] = hn;
        }

        for col in &mut self.face_cols {
            if col.transfer == FaceTransfer::Extensive {
                let avg: Vec<f64> =
                    col.value(fh as usize).iter().zip(col.value(ft as usize)).map(|(x, y)| (x + y) * 0.5).collect();
                col.set(fh as usize, &avg);
                col.set(ft as usize, &avg);
            }
        }
        Ok(e)
    }

    /// Collapses edge `e = (a, b)` into a single vertex, removing `e`, its one or two faces and one edge of
    /// each of those faces. Returns the surviving vertex (it keeps the id of the kept endpoint; `a` =
    /// `edge_vertices(e)[0]` when the survivor sits at the midpoint).
    ///
    /// Placement (keeps the boundary in place): if exactly one endpoint is on the boundary the survivor stays
    /// at that endpoint's position; otherwise it moves to the midpoint. Both endpoints on the boundary is allowed
    /// only for a boundary edge whose loop keeps at least 3 vertices.
    ///
    /// Refused (mesh untouched) when: `e` is dead; fewer than 4 faces would remain; the two opposite vertices
    /// coincide; the link condition fails (`a` and `b` share a neighbour other than the opposite vertices, or
    /// `a, b, c, d` bound a tetrahedron); an opposite vertex would be left on a dangling edge; the boundary
    /// rule above fails; or any other face around `a` or `b` would flip or degenerate (`new normal · old normal
    /// <= 0`).
    ///
    /// Transfers: vertex columns blend `(kept, other)` with weights `1, 0` (endpoint) or `½, ½` (midpoint);
    /// edges `(c, a)`, `(c, b)` merge into the one incident to the kept id (`Copy` keeps its value, `Metric`
    /// follows the layout rule of [`EdgeTransfer::Metric`]); `Extensive` face values of the removed faces go to
    /// their surviving neighbours.
    pub fn collapse_edge(&mut self, e: EdgeId) -> Result<VertexId, MeshError> {
        self.check_live_edge(e, "collapse")?;
        let h = 2 * e.raw();
        let a = self.he_origin[h as usize];
        let b = self.he_origin[(h ^ 1) as usize];
        let ba = self.is_boundary_vertex(VertexId(a));
        let bb = self.is_boundary_vertex(VertexId(b));
        let eb = self.is_boundary_edge(e);
        // (kept, removed, parameter of the survivor along kept → removed)
        let (k, r, tpar) = match (ba, bb) {
            (true, false) => (a, b, 0.0),
            (false, true) => (b, a, 0.0),
            (false, false) => (a, b, 0.5),
            (true, true) => {
                if eb {
                    (a, b, 0.5)
                } else {
                    return Err(refuse(format!(
                        "collapse: edge {e} ({a}, {b}) is interior but both endpoints are on the boundary"
                    )));
                }
            }
        };
        let p = if tpar == 0.0 { self.pos(k) } else { (self.pos(a) + self.pos(b)) * 0.5 };
        let hk = if a == k { h } else { h ^ 1 };
        let hr = hk ^ 1;
        let fk = self.he_face[hk as usize];
        let fr = self.he_face[hr as usize];
        // side k: face (k, r, c) = [hk, hn: r→c, hp: c→k]; side r: face (r, k, d) = [hr, tn: k→d, tp: d→r]
        let side_k = (fk != NONE).then(|| {
            let hn = self.nxt(hk);
            let hp = self.nxt(hn);
            (hn, hp, self.he_origin[hp as usize])
        });
        let side_r = (fr != NONE).then(|| {
            let tn = self.nxt(hr);
            let tp = self.nxt(tn);
            (tn, tp, self.he_origin[tp as usize])
        });
        let c = side_k.map(|s| s.2);
        let d = side_r.map(|s| s.2);

        // ---- legality
        // A surviving half-edge leaving k after the collapse: twin(hp) = k → c, or tn = k → d.
        let start_k = match (side_k, side_r) {
            (Some((_, hp, _)), _) => hp ^ 1,
            (None, Some((tn, _, _))) => tn,
            (None, None) => {
                return Err(refuse(format!("collapse: edge {e} ({a}, {b}) has no face (the mesh is invalid)")));
            }
        };
        let removed_faces = usize::from(fk != NONE) + usize::from(fr != NONE);
        if self.n_faces - removed_faces < 4 {
            return Err(refuse(format!("collapse: edge {e} ({a}, {b}) would leave fewer than 4 faces")));
        }
        if let (Some(c), Some(d)) = (c, d)
            && c == d
        {
            return Err(refuse(format!(
                "collapse: edge {e} ({a}, {b}) has the same opposite vertex {c} on both sides"
            )));
        }
        let nk: Vec<u32> = self.out_halfedges(k).map(|x| self.he_origin[(x ^ 1) as usize]).collect();
        for x in self.out_halfedges(r) {
            let x = self.he_origin[(x ^ 1) as usize];
            if x != k && Some(x) != c && Some(x) != d && nk.contains(&x) {
                return Err(refuse(format!(
                    "collapse: edge {e} ({a}, {b}) fails the link condition: both endpoints neighbour vertex {x}"
                )));
            }
        }
        if let (Some(c), Some(d)) = (c, d)
            && let Some(ecd) = self.find_edge(VertexId(c), VertexId(d))
        {
            let opp = self.edge_opposite_vertices(ecd);
            if opp.contains(&Some(VertexId(k))) && opp.contains(&Some(VertexId(r))) {
                return Err(refuse(format!(
                    "collapse: edge {e} ({a}, {b}) is an edge of a tetrahedron ({a}, {b}, {c}, {d})"
                )));
            }
        }
        for (side, x) in [(side_k, c), (side_r, d)] {
            if let (Some((n1, n2, _)), Some(x)) = (side, x)
                && self.he_face[(n1 ^ 1) as usize] == NONE
                && self.he_face[(n2 ^ 1) as usize] == NONE
            {
                return Err(refuse(format!("collapse: edge {e} ({a}, {b}) would leave vertex {x} on a dangling edge")));
            }
        }
        if eb {
            let start = if fk == NONE { hk } else { hr };
            let mut len = 1usize;
            let mut cur = self.v_he[self.he_origin[(start ^ 1) as usize] as usize];
            while cur != start && len <= self.n_vertices {
                len += 1;
                cur = self.v_he[self.he_origin[(cur ^ 1) as usize] as usize];
            }
            if len < 4 {
                return Err(refuse(format!(
                    "collapse: edge {e} ({a}, {b}) would leave its boundary loop with fewer than 3 vertices"
                )));
            }
        }
        for v in [k, r] {
            for f in self.vertex_faces(VertexId(v)) {
                if f.raw() == fk || f.raw() == fr {
                    continue;
                }
                let vs = self.face_vertices(f).map(|w| w.raw());
                let old = vs.map(|w| self.pos(w));
                let new = vs.map(|w| if w == k || w == r { p } else { self.pos(w) });
                let n_old = (old[1] - old[0]).cross(old[2] - old[0]);
                let n_new = (new[1] - new[0]).cross(new[2] - new[0]);
                if n_new.dot(n_old) <= 0.0 || n_new.dot(n_old).is_nan() {
                    return Err(refuse(format!("collapse: edge {e} ({a}, {b}) would flip or degenerate face {f}")));
                }
            }
        }

        // ---- transfers computed before rewiring
        let (pk, pr) = (self.pos(k), self.pos(r));
        let blend = if tpar == 0.0 { Blend::First } else { Blend::Half };
        let vertex_vals: Vec<Vec<f64>> = self
            .vertex_cols
            .iter()
            .map(|col| blend_vertex(col.transfer, col.value(k as usize), col.value(r as usize), blend))
            .collect();
        // For each opposite vertex: (kept merged edge, removed merged edge, the three current lengths).
        let mut merges: Vec<(u32, u32, f64, f64, f64, DVec3)> = Vec::new();
        if let Some((hn, hp, c)) = side_k {
            let pc = self.pos(c);
            merges.push((hp >> 1, hn >> 1, pc.distance(pk), pc.distance(pr), pc.distance(p), pc));
        }
        if let Some((tn, tp, d)) = side_r {
            let pd = self.pos(d);
            merges.push((tn >> 1, tp >> 1, pd.distance(pk), pd.distance(pr), pd.distance(p), pd));
        }
        let removed_edges: Vec<u32> = merges.iter().map(|m| m.1).collect();
        let kept_merged: Vec<u32> = merges.iter().map(|m| m.0).collect();
        // Other edges whose endpoint moves: (edge, ratio |x − p| / |x − x_old|).
        let mut rescale: Vec<(u32, f64)> = Vec::new();
        let moving: &[(u32, DVec3)] = if tpar == 0.0 { &[(r, pr)] } else { &[(r, pr), (k, pk)] };
        for &(v, pv) in moving {
            for x in self.out_halfedges(v) {
                let ex = x >> 1;
                if ex == e.raw() || removed_edges.contains(&ex) || kept_merged.contains(&ex) {
                    continue;
                }
                let px = self.pos(self.he_origin[(x ^ 1) as usize]);
                let old = px.distance(pv);
                let ratio = if old > 0.0 { px.distance(p) / old } else { 1.0 };
                rescale.push((ex, ratio));
            }
        }
        let cur_kr = pk.distance(pr);
        let eu = e.index();
        let mut edge_writes: Vec<(usize, u32, Vec<f64>)> = Vec::new();
        for (ci, col) in self.edge_cols.iter().enumerate() {
            if col.transfer != EdgeTransfer::Metric {
                continue;
            }
            for &(kept, removed, cur_kc, cur_rc, cur_cp, _) in &merges {
                let v = (0..col.dim)
                    .map(|i| {
                        let l_kr = col.value(eu)[i];
                        let l_kc = col.value(kept as usize)[i];
                        let l_rc = col.value(removed as usize)[i];
                        let m_l = cevian_length(l_kr, l_kc, l_rc, tpar);
                        let m_c = cevian_length(cur_kr, cur_kc, cur_rc, tpar);
                        if m_c > 0.0 && m_c.is_finite() { cur_cp * m_l / m_c } else { m_l }
                    })
                    .collect();
                edge_writes.push((ci, kept, v));
            }
            for &(ex, ratio) in &rescale {
                let v = col.value(ex as usize).iter().map(|l| l * ratio).collect();
                edge_writes.push((ci, ex, v));
            }
        }
        // Extensive face values of removed faces → (column, receiving face, value).
        let mut face_adds: Vec<(usize, u32, Vec<f64>)> = Vec::new();
        for (ci, col) in self.face_cols.iter().enumerate() {
            if col.transfer != FaceTransfer::Extensive {
                continue;
            }
            for (f, side) in [(fk, side_k), (fr, side_r)] {
                let Some((n1, n2, _)) = side else { continue };
                let nbrs: Vec<u32> =
                    [n1 ^ 1, n2 ^ 1].iter().map(|&x| self.he_face[x as usize]).filter(|&g| g != NONE).collect();
                let share = 1.0 / nbrs.len().max(1) as f64;
                for g in nbrs {
                    let v = col.value(f as usize).iter().map(|x| x * share).collect();
                    face_adds.push((ci, g, v));
                }
            }
        }

        // ---- rewire
        let r_outs: Vec<u32> = self.out_halfedges(r).collect();
        let mut dying_outs = vec![hr];
        if let Some((hn, hp, c)) = side_k {
            // Edge (r, c) merges into (c, k): slot hp takes over the outer half-edge B = twin(hn).
            let bo = hn ^ 1;
            let fb = self.he_face[bo as usize];
            self.he_face[hp as usize] = fb;
            self.he_next[hp as usize] = self.he_next[bo as usize];
            if fb != NONE {
                let prev = self.nxt(self.nxt(bo));
                self.he_next[prev as usize] = hp;
                if self.f_he[fb as usize] == bo {
                    self.f_he[fb as usize] = hp;
                }
            }
            if self.v_he[c as usize] == bo {
                self.v_he[c as usize] = hp;
            }
            dying_outs.push(hn);
            self.kill_edge(hn >> 1);
            self.kill_face(fk);
        }
        if let Some((tn, tp, d)) = side_r {
            // Edge (d, r) merges into (k, d): slot tn takes over the outer half-edge D = twin(tp).
            let dout = tp ^ 1;
            let fd = self.he_face[dout as usize];
            self.he_face[tn as usize] = fd;
            self.he_next[tn as usize] = self.he_next[dout as usize];
            if fd != NONE {
                let prev = self.nxt(self.nxt(dout));
                self.he_next[prev as usize] = tn;
                if self.f_he[fd as usize] == dout {
                    self.f_he[fd as usize] = tn;
                }
            }
            if self.v_he[d as usize] == tp {
                self.v_he[d as usize] = tn ^ 1;
            }
            dying_outs.push(dout);
            self.kill_edge(tp >> 1);
            self.kill_face(fr);
        }
        for x in r_outs {
            if !dying_outs.contains(&x) {
                self.he_origin[x as usize] = k;
            }
        }
        self.kill_edge(e.raw());
        self.kill_vertex(r);
        self.positions[k as usize] = p;
        self.repair_vertex_halfedge(k, start_k);
        if let Some((_, hp, c)) = side_k {
            self.repair_vertex_halfedge(c, hp);
        }
        if let Some((tn, _, d)) = side_r {
            self.repair_vertex_halfedge(d, tn ^ 1);
        }

        // ---- apply transfers
        for (col, v) in self.vertex_cols.iter_mut().zip(vertex_vals) {
            col.set(k as usize, &v);
        }
        for (ci, ex, v) in edge_writes {
            self.edge_cols[ci].set(ex as usize, &v);
        }
        for (ci, g, v) in face_adds {
            let col = &mut self.face_cols[ci];
            let sum: Vec<f64> = col.value(g as usize).iter().zip(&v).map(|(x, y)| x + y).collect();
            col.set(g as usize, &sum);
        }
        Ok(VertexId(k))
    }

    /// Points `v`'s stored half-edge at its boundary out-half-edge if it has one, otherwise at `start`
    /// (which must be a live half-edge leaving `v`). Walks the fan counter-clockwise: `h ← twin(prev(h))`.
    pub(crate) fn repair_vertex_halfedge(&mut self, v: u32, start: u32) {
        let mut h = start;
        let mut guard = 0usize;
        loop {
            if self.he_face[h as usize] == NONE {
                self.v_he[v as usize] = h;
                return;
            }
            let prev = self.nxt(self.nxt(h));
            h = prev ^ 1;
            guard += 1;
            if h == start || guard > self.he_origin.len() {
                self.v_he[v as usize] = start;
                return;
            }
        }
    }
}
