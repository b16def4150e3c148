//! Shape measurements on a simulation's current mesh, shared by the tool tests (`tools.rs`) and the gallery of
//! the paper's Figure 2 (`gallery.rs`).

use burgeon_engine::Simulation;

/// Current vertex positions.
pub fn positions(sim: &Simulation) -> Vec<[f64; 3]> {
    sim.mesh().positions()[..sim.mesh().vertex_count()].iter().map(|p| p.to_array()).collect()
}

/// Material coordinates (where each vertex was on the start shape).
pub fn material(sim: &Simulation) -> Vec<[f64; 3]> {
    let n = sim.mesh().vertex_count();
    let m = sim.mesh().vertex_attr(sim.mesh().vertex_attr_by_name("material").expect("material column"));
    (0..n).map(|v| [m[3 * v], m[3 * v + 1], m[3 * v + 2]]).collect()
}

/// Euclidean norm.
pub fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Distance between two points.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
}

/// Height of the bulge above the unit sphere and its base radius: the largest arc length from the pole, on the
/// unit sphere, of the directions of the vertices displaced outward by more than 5 % of the height.
pub fn bulge(p: &[[f64; 3]]) -> (f64, f64) {
    let height = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max) - 1.0;
    let base = p
        .iter()
        .filter(|q| q[1] > 0.0)
        .filter(|q| norm(**q) - 1.0 > 0.05 * height)
        .map(|q| (q[1] / norm(*q)).clamp(-1.0, 1.0).acos())
        .fold(0.0, f64::max);
    (height, base)
}

/// Vertex adjacency of the simulation's current mesh.
pub fn neighbours(sim: &Simulation) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); sim.mesh().vertex_count()];
    for &[a, b] in &sim.model().topology.edges {
        adj[a as usize].push(b as usize);
        adj[b as usize].push(a as usize);
    }
    adj
}

/// Vertices within `rings` edges of `v`.
pub fn ring(adj: &[Vec<usize>], v: usize, rings: usize) -> Vec<usize> {
    let mut seen = vec![v];
    let mut front = vec![v];
    for _ in 0..rings {
        let mut next = Vec::new();
        for &u in &front {
            for &w in &adj[u] {
                if !seen.contains(&w) {
                    seen.push(w);
                    next.push(w);
                }
            }
        }
        front = next;
    }
    seen
}

/// Extent of the points along two horizontal axes.
pub fn extents(p: &[[f64; 3]]) -> (f64, f64) {
    let (mut x0, mut x1, mut z0, mut z1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for q in p {
        x0 = x0.min(q[0]);
        x1 = x1.max(q[0]);
        z0 = z0.min(q[2]);
        z1 = z1.max(q[2]);
    }
    (x1 - x0, z1 - z0)
}

/// Tips: vertices farther from the sphere's centre than every other vertex of their 2-ring (local maxima of the
/// height over the unit sphere), standing at least `min_height` above it.
pub fn tips(sim: &Simulation, min_height: f64) -> Vec<[f64; 3]> {
    let p = positions(sim);
    let h: Vec<f64> = p.iter().map(|q| norm(*q) - 1.0).collect();
    let adj = neighbours(sim);
    (0..p.len())
        .filter(|&v| h[v] > min_height && ring(&adj, v, 2).iter().all(|&u| u == v || h[u] < h[v]))
        .map(|v| p[v])
        .collect()
}

/// Shortest distances along the mesh's edges from the `sources` (Dijkstra on the current positions).
pub fn edge_distances(sim: &Simulation, sources: &[usize]) -> Vec<f64> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let p = positions(sim);
    let adj = neighbours(sim);
    let mut d = vec![f64::INFINITY; p.len()];
    // Distances are non-negative, so their IEEE bit patterns order like the values.
    let mut heap = BinaryHeap::new();
    for &s in sources {
        d[s] = 0.0;
        heap.push(Reverse((0u64, s)));
    }
    while let Some(Reverse((bits, v))) = heap.pop() {
        if f64::from_bits(bits) > d[v] {
            continue;
        }
        for &u in &adj[v] {
            let du = d[v] + dist(p[v], p[u]);
            if du < d[u] {
                d[u] = du;
                heap.push(Reverse((du.to_bits(), u)));
            }
        }
    }
    d
}

/// Branch tips of a plant grown on the unit sphere, robust to branches that droop and to tips that end in
/// several corners (a leaf's): the local maxima (over the 2-ring) of the distance along the surface from the
/// sphere's lower half (`y < 0`, which does not grow), reaching at least `min_reach` farther than the sphere's
/// top does (π/2 from the equator), merged greedily, farthest first, when within `merge` of a kept tip. Returns
/// `(position, reach beyond π/2)` of each kept tip.
pub fn branch_tips(sim: &Simulation, min_reach: f64, merge: f64) -> Vec<([f64; 3], f64)> {
    let p = positions(sim);
    let sources: Vec<usize> = (0..p.len()).filter(|&v| p[v][1] < 0.0).collect();
    let g = edge_distances(sim, &sources);
    let adj = neighbours(sim);
    let mut maxima: Vec<usize> = (0..p.len())
        .filter(|&v| g[v] - std::f64::consts::FRAC_PI_2 > min_reach)
        .filter(|&v| ring(&adj, v, 2).iter().all(|&u| u == v || g[u] < g[v]))
        .collect();
    maxima.sort_by(|&a, &b| g[b].total_cmp(&g[a]));
    let mut kept: Vec<([f64; 3], f64)> = Vec::new();
    for v in maxima {
        if kept.iter().all(|(q, _)| dist(*q, p[v]) >= merge) {
            kept.push((p[v], g[v] - std::f64::consts::FRAC_PI_2));
        }
    }
    kept
}

/// The points of a horizontal slab `|y − y_0| < half`, as `(x, z)`, with their centroid and their (unnormalised)
/// covariance `Σ (dx², dx dz, dz²)`: a cross-section of a grown branch or blade.
pub struct Slab {
    pub points: Vec<[f64; 2]>,
    pub centre: [f64; 2],
    pub cov: [f64; 3],
}

impl Slab {
    pub fn at(p: &[[f64; 3]], y: f64, half: f64) -> Self {
        let points: Vec<[f64; 2]> = p.iter().filter(|q| (q[1] - y).abs() < half).map(|q| [q[0], q[2]]).collect();
        let m = points.len() as f64;
        let centre = [0, 1].map(|i| points.iter().map(|q| q[i]).sum::<f64>() / m);
        let mut cov = [0.0; 3];
        for q in &points {
            let (dx, dz) = (q[0] - centre[0], q[1] - centre[1]);
            cov[0] += dx * dx;
            cov[1] += dx * dz;
            cov[2] += dz * dz;
        }
        Self { points, centre, cov }
    }

    /// The principal (long) axis of the covariance, as an angle from +x toward +z (clockwise about +y).
    pub fn long_axis(&self) -> f64 {
        let [cxx, cxz, czz] = self.cov;
        0.5 * (2.0 * cxz).atan2(cxx - czz)
    }

    /// `√(λ_max / λ_min)` of the covariance: 1 for a round section.
    pub fn axis_ratio(&self) -> f64 {
        let [cxx, cxz, czz] = self.cov;
        let disc = (0.25 * (cxx - czz) * (cxx - czz) + cxz * cxz).sqrt();
        ((0.5 * (cxx + czz) + disc) / (0.5 * (cxx + czz) - disc).max(1e-30)).sqrt()
    }

    /// The section's extents (max − min) along its long axis and across it, the larger first.
    pub fn extents(&self) -> (f64, f64) {
        let a = self.long_axis();
        let extent = |d: [f64; 2]| {
            let t = self.points.iter().map(|q| (q[0] - self.centre[0]) * d[0] + (q[1] - self.centre[1]) * d[1]);
            t.clone().fold(f64::MIN, f64::max) - t.fold(f64::MAX, f64::min)
        };
        let (u, w) = (extent([a.cos(), a.sin()]), extent([-a.sin(), a.cos()]));
        (u.max(w), u.min(w))
    }
}

/// Rotation of the long axis of a grown branch's cross-sections from its base to its tip: the branch above the
/// sphere (`y > 1.1`, the junction excluded) and below the active zone at the tip (`r_zone`) is cut into
/// `slices` slabs across y; each slab's long axis is the principal axis of its vertices' (x, z) covariance.
/// Slabs that are nearly round (axis ratio < 1.1, where the axis means nothing) are skipped; the angles are
/// unwrapped with period π. Returns the cumulative rotation of largest magnitude in degrees, signed as a spot's
/// `twist_deg` (positive: counterclockwise about +y seen from above, going up), and the number of slabs used.
pub fn cross_section_rotation(p: &[[f64; 3]], slices: usize, r_zone: f64) -> (f64, usize) {
    let top = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
    let (lo, hi) = (1.1, top - r_zone);
    let half = 0.5 * (hi - lo) / slices as f64;
    let mut angles = Vec::new();
    for k in 1..slices {
        let y = lo + (2 * k + 1) as f64 * half;
        let s = Slab::at(p, y, half);
        let (angle, ratio) = (s.long_axis(), s.axis_ratio());
        println!(
            "  slab y = {y:.2}: {} vertices, long axis {:.0}°, axis ratio {ratio:.2}",
            s.points.len(),
            angle.to_degrees()
        );
        if ratio >= 1.1 {
            angles.push(angle);
        }
    }
    let mut total: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for w in angles.windows(2) {
        let mut d = w[1] - w[0];
        while d > std::f64::consts::FRAC_PI_2 {
            d -= std::f64::consts::PI;
        }
        while d < -std::f64::consts::FRAC_PI_2 {
            d += std::f64::consts::PI;
        }
        total += d;
        if total.abs() > peak.abs() {
            peak = total;
        }
    }
    (-peak.to_degrees(), angles.len())
}

/// Number of local maxima of a periodic sampled signal `(angle, value)` (sorted by angle inside), after a circular
/// moving average over `smooth` samples on each side; maxima must rise `prominence` above the lowest value on both
/// sides before the next higher point (counted with hysteresis: a maximum counts once the signal has fallen by
/// `prominence` after it).
pub fn periodic_maxima(mut samples: Vec<(f64, f64)>, smooth: usize, prominence: f64) -> usize {
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = samples.len();
    if n < 3 {
        return 0;
    }
    let s: Vec<f64> = (0..n)
        .map(|i| {
            let k = 2 * smooth + 1;
            (0..k).map(|j| samples[(i + n + j - smooth) % n].1).sum::<f64>() / k as f64
        })
        .collect();
    // Start at the global minimum, walk once around with hysteresis.
    let start = (0..n).min_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
    let (mut count, mut rising, mut extreme) = (0, true, s[start]);
    for k in 1..=n {
        let v = s[(start + k) % n];
        if rising {
            if v > extreme {
                extreme = v;
            } else if v < extreme - prominence {
                count += 1;
                rising = false;
                extreme = v;
            }
        } else if v < extreme {
            extreme = v;
        } else if v > extreme + prominence {
            rising = true;
            extreme = v;
        }
    }
    count
}
