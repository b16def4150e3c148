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

/// A binned box in the grid's sorted order: its cell, its index and (inline, for a cache-friendly scan) itself.
struct Entry {
    key: [i64; 3],
    j: u32,
    b: Aabb,
}

/// Boxes binned by their centre in a uniform grid, sorted by cell (no hashing: fast and ordered). Boxes much
/// larger than a cell are kept aside and tested against every query, so they do not widen every query.
struct Grid {
    entries: Vec<Entry>,
    big: Vec<(u32, Aabb)>,
    reach: [f64; 3],
    inv: f64,
    /// Where each `(x, y)` column of cells starts and ends in `entries`, over the keys' `x, y` range (`origin`,
    /// `size[1]` columns per `x`); empty when that table would be much larger than the entries (binary search
    /// then).
    columns: Vec<[u32; 2]>,
    origin: [i64; 2],
    size: [i64; 2],
}

fn finite(b: &Aabb) -> bool {
    b.min.iter().chain(&b.max).all(|v| v.is_finite())
}

impl Grid {
    /// `None` when there is nothing to bin or `cell` is unusable. The spacing is the binned boxes' mean extent,
    /// at least `cell`.
    fn new(binned: &[Aabb], cell: f64) -> Option<Self> {
        if binned.is_empty() || !(cell > 0.0 && cell.is_finite()) {
            return None;
        }
        let (mut sum, mut count) = (0.0, 0usize);
        for b in binned.iter().filter(|b| finite(b)) {
            for a in 0..3 {
                sum += b.max[a] - b.min[a];
            }
            count += 3;
        }
        let spacing = if count > 0 { cell.max(sum / count as f64) } else { cell };
        let inv = 1.0 / spacing;
        let key = |p: [f64; 3]| -> [i64; 3] { p.map(|v| (v * inv).floor() as i64) };
        let mut entries = Vec::with_capacity(binned.len());
        let mut big = Vec::new();
        let mut reach = [0.0f64; 3];
        for (j, b) in binned.iter().enumerate() {
            if !finite(b) {
                continue;
            }
            if (0..3).any(|a| b.max[a] - b.min[a] > 4.0 * spacing) {
                big.push((j as u32, *b));
                continue;
            }
            for a in 0..3 {
                reach[a] = reach[a].max(0.5 * (b.max[a] - b.min[a]));
            }
            entries.push(Entry { key: key(b.centre()), j: j as u32, b: *b });
        }
        entries.sort_unstable_by_key(|e| (e.key, e.j));
        let mut grid = Self { entries, big, reach, inv, columns: Vec::new(), origin: [0; 2], size: [0; 2] };
        grid.index_columns();
        Some(grid)
    }

    fn key(&self, p: [f64; 3]) -> [i64; 3] {
        p.map(|v| (v * self.inv).floor() as i64)
    }

    /// Builds the dense column table when it is small (a surface's cells fill a 2-D slab of the grid).
    fn index_columns(&mut self) {
        let Some(first) = self.entries.first() else { return };
        let (mut lo, mut hi) = ([first.key[0], first.key[1]], [first.key[0], first.key[1]]);
        for e in &self.entries {
            for a in 0..2 {
                lo[a] = lo[a].min(e.key[a]);
                hi[a] = hi[a].max(e.key[a]);
            }
        }
        let size = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
        let cells = size[0] as f64 * size[1] as f64;
        if cells > 8.0 * self.entries.len() as f64 + 4096.0 || self.entries.len() >= u32::MAX as usize {
            return;
        }
        self.columns = vec![[0, 0]; (size[0] * size[1]) as usize];
        let mut start = 0;
        while start < self.entries.len() {
            let c = self.entries[start].key;
            let mut end = start + 1;
            while end < self.entries.len() && self.entries[end].key[0] == c[0] && self.entries[end].key[1] == c[1] {
                end += 1;
            }
            let slot = ((c[0] - lo[0]) * size[1] + (c[1] - lo[1])) as usize;
            self.columns[slot] = [start as u32, end as u32];
            start = end;
        }
        self.origin = lo;
        self.size = size;
    }

    /// The entries of column `(cx, cy)` from height `z` up.
    fn column(&self, cx: i64, cy: i64, z: i64) -> &[Entry] {
        if self.columns.is_empty() {
            let from = self.entries.partition_point(|e| e.key < [cx, cy, z]);
            return &self.entries[from..];
        }
        let (x, y) = (cx - self.origin[0], cy - self.origin[1]);
        if x < 0 || y < 0 || x >= self.size[0] || y >= self.size[1] {
            return &[];
        }
        let [a, b] = self.columns[(x * self.size[1] + y) as usize];
        let col = &self.entries[a as usize..b as usize];
        &col[col.partition_point(|e| e.key[2] < z)..]
    }

    /// Calls `found(j)` for every binned box overlapping `q`: the grid's in cell order, then binned order, then
    /// the big ones in index order.
    fn query(&self, q: &Aabb, mut found: impl FnMut(usize)) {
        if !finite(q) {
            return;
        }
        let r = self.reach;
        // A binned box overlapping `q` has its centre within `reach` of it.
        let lo = self.key([q.min[0] - r[0], q.min[1] - r[1], q.min[2] - r[2]]);
        let hi = self.key([q.max[0] + r[0], q.max[1] + r[1], q.max[2] + r[2]]);
        let span = (0..3).map(|a| (hi[a] - lo[a] + 1) as f64).product::<f64>();
        if span > 4.0 * self.entries.len() as f64 + 64.0 {
            // A huge query would visit too many cells: test every binned box.
            for e in &self.entries {
                if q.overlaps(&e.b) {
                    found(e.j as usize);
                }
            }
        } else {
            for cx in lo[0]..=hi[0] {
                for cy in lo[1]..=hi[1] {
                    // The cells (cx, cy, lo_z..=hi_z) are contiguous in the sorted order.
                    for e in self.column(cx, cy, lo[2]) {
                        if e.key[0] != cx || e.key[1] != cy || e.key[2] > hi[2] {
                            break;
                        }
                        if q.overlaps(&e.b) {
                            found(e.j as usize);
                        }
                    }
                }
            }
        }
        for (j, b) in &self.big {
            if q.overlaps(b) {
                found(*j as usize);
            }
        }
    }
}

/// Calls `found(i, j)` for every pair with `queries[i]` overlapping `binned[j]`, in a deterministic order. `cell`
/// is the smallest grid spacing to use (the spacing is the binned boxes' mean extent, at least `cell`);
/// non-finite boxes are skipped.
pub fn overlapping_pairs(queries: &[Aabb], binned: &[Aabb], cell: f64, mut found: impl FnMut(usize, usize)) {
    let Some(grid) = Grid::new(binned, cell) else { return };
    for (i, q) in queries.iter().enumerate() {
        grid.query(q, |j| found(i, j));
    }
}

/// The pairs `(i, j)` of [`overlapping_pairs`] for which `keep(i, j)` holds, found in parallel over chunks of
/// queries and returned in the same order as the sequential version (so whatever the thread count).
pub fn overlapping_pairs_par(
    queries: &[Aabb],
    binned: &[Aabb],
    cell: f64,
    keep: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<[u32; 2]> {
    use rayon::prelude::*;
    const CHUNK: usize = 1024;
    let Some(grid) = Grid::new(binned, cell) else { return Vec::new() };
    let parts: Vec<Vec<[u32; 2]>> = queries
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut out = Vec::new();
            for (k, q) in chunk.iter().enumerate() {
                let i = c * CHUNK + k;
                grid.query(q, |j| {
                    if keep(i, j) {
                        out.push([i as u32, j as u32]);
                    }
                });
            }
            out
        })
        .collect();
    parts.concat()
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
        let par: Vec<(usize, usize)> =
            overlapping_pairs_par(&q, &b, 0.25, |_, _| true).iter().map(|p| (p[0] as usize, p[1] as usize)).collect();
        assert_eq!(par, grid, "the parallel query keeps the sequential order");
        grid.sort_unstable();
        assert!(!brute.is_empty());
        assert_eq!(grid, brute);
    }
}
