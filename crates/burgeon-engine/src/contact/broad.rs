//! Broad phase: which axis-aligned boxes of one set overlap boxes of another, through a uniform grid.
//!
//! Boxes of the second set are binned by their centre into cells of side `cell`; a query box, widened by the
//! largest half-size of the binned boxes, visits the cells it covers, and each binned box found there is tested
//! exactly. Pairs come out in a fixed order (query index, then cell order, then binned index), independent of
//! hashing and thread count, so contact sums are deterministic.

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

impl Aabb {
    /// The smallest box holding `points`, widened by `pad` on every side.
    pub fn around(points: &[[f64; 3]], pad: f64) -> Self {
        let mut b = Aabb { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };
        for p in points {
            for a in 0..3 {
                b.min[a] = b.min[a].min(p[a]);
                b.max[a] = b.max[a].max(p[a]);
            }
        }
        for a in 0..3 {
            b.min[a] -= pad;
            b.max[a] += pad;
        }
        b
    }

    /// Whether the two boxes overlap (touching counts).
    pub fn overlaps(&self, o: &Aabb) -> bool {
        (0..3).all(|a| self.min[a] <= o.max[a] && o.min[a] <= self.max[a])
    }

    fn centre(&self) -> [f64; 3] {
        [0.5 * (self.min[0] + self.max[0]), 0.5 * (self.min[1] + self.max[1]), 0.5 * (self.min[2] + self.max[2])]
    }
}

/// Calls `found(i, j)` for every pair with `queries[i]` overlapping `binned[j]`, in a deterministic order. `cell`
/// is the smallest grid spacing to use (the spacing is at least twice the binned boxes' mean extent); non-finite
/// boxes are skipped.
pub fn overlapping_pairs(queries: &[Aabb], binned: &[Aabb], cell: f64, mut found: impl FnMut(usize, usize)) {
    if queries.is_empty() || binned.is_empty() || !(cell > 0.0 && cell.is_finite()) {
        return;
    }
    let finite = |b: &Aabb| b.min.iter().chain(&b.max).all(|v| v.is_finite());
    // Spacing: twice the binned boxes' mean extent (or `cell`); `reach` covers the largest one.
    let (mut sum, mut count) = (0.0, 0usize);
    let mut reach = [0.0f64; 3];
    for b in binned.iter().filter(|b| finite(b)) {
        for a in 0..3 {
            let e = b.max[a] - b.min[a];
            sum += e;
            reach[a] = reach[a].max(0.5 * e);
        }
        count += 3;
    }
    let cell = if count > 0 { cell.max(2.0 * sum / count as f64) } else { cell };
    let inv = 1.0 / cell;
    let key = |p: [f64; 3]| -> [i64; 3] { p.map(|v| (v * inv).floor() as i64) };
    // Binned boxes sorted by cell; a cell's boxes are found by binary search (no hashing: fast and ordered).
    let mut entries: Vec<([i64; 3], u32)> = Vec::with_capacity(binned.len());
    for (j, b) in binned.iter().enumerate() {
        if finite(b) {
            entries.push((key(b.centre()), j as u32));
        }
    }
    entries.sort_unstable();
    for (i, q) in queries.iter().enumerate() {
        if !finite(q) {
            continue;
        }
        // A binned box overlapping `q` has its centre within `reach` of it.
        let lo = key([q.min[0] - reach[0], q.min[1] - reach[1], q.min[2] - reach[2]]);
        let hi = key([q.max[0] + reach[0], q.max[1] + reach[1], q.max[2] + reach[2]]);
        let span = (0..3).map(|a| (hi[a] - lo[a] + 1) as f64).product::<f64>();
        if span > 4.0 * entries.len() as f64 + 64.0 {
            // A huge query would visit too many cells: test every binned box.
            for &(_, j) in &entries {
                if q.overlaps(&binned[j as usize]) {
                    found(i, j as usize);
                }
            }
            continue;
        }
        for cx in lo[0]..=hi[0] {
            for cy in lo[1]..=hi[1] {
                // The cells (cx, cy, lo_z..=hi_z) are contiguous in the sorted order.
                let from = entries.partition_point(|e| e.0 < [cx, cy, lo[2]]);
                for &(k, j) in &entries[from..] {
                    if k[0] != cx || k[1] != cy || k[2] > hi[2] {
                        break;
                    }
                    if q.overlaps(&binned[j as usize]) {
                        found(i, j as usize);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut boxes = |n: usize, size: f64| -> Vec<Aabb> {
            (0..n)
                .map(|_| {
                    let c = [rnd() * 4.0, rnd() * 4.0, rnd() * 4.0];
                    let h = [rnd() * size, rnd() * size, rnd() * size];
                    Aabb { min: [c[0] - h[0], c[1] - h[1], c[2] - h[2]], max: [c[0] + h[0], c[1] + h[1], c[2] + h[2]] }
                })
                .collect()
        };
        let q = boxes(300, 0.2);
        let b = boxes(400, 0.3);
        let mut grid = Vec::new();
        overlapping_pairs(&q, &b, 0.25, |i, j| grid.push((i, j)));
        let mut brute = Vec::new();
        for (i, qi) in q.iter().enumerate() {
            for (j, bj) in b.iter().enumerate() {
                if qi.overlaps(bj) {
                    brute.push((i, j));
                }
            }
        }
        grid.sort_unstable();
        assert!(!brute.is_empty());
        assert_eq!(grid, brute);
    }
}
