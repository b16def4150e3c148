//! Broad phase: which axis-aligned boxes of one set overlap boxes of another, through a uniform grid.
//!
//! Boxes of the second set are binned by their centre into cells about as large as the boxes of either set (at
//! least `cell`); a query box, widened by the largest half-size of the binned boxes, visits the cells it covers,
//! and each binned box found there is tested exactly. Pairs come out in a fixed order (query index, then cell
//! order, then binned index), independent of hashing and thread count, so contact sums are deterministic.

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
    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        // Non-short-circuiting: six comparisons without branches.
        (self.min[0] <= o.max[0])
            & (o.min[0] <= self.max[0])
            & (self.min[1] <= o.max[1])
            & (o.min[1] <= self.max[1])
            & (self.min[2] <= o.max[2])
            & (o.min[2] <= self.max[2])
    }

    fn centre(&self) -> [f64; 3] {
        [0.5 * (self.min[0] + self.max[0]), 0.5 * (self.min[1] + self.max[1]), 0.5 * (self.min[2] + self.max[2])]
    }
}

/// A binned box in the grid's sorted order: its index and (inline, for a cache-friendly scan) itself.
#[derive(Clone, Copy)]
struct Entry {
    b: Aabb,
    j: u32,
}

/// How a query finds the entries of a run of cells `(cx, cy, z0..=z1)` (contiguous in the sorted order).
enum Lookup {
    /// `start[c]` is the first entry of cell `c` of the keys' bounding range (`origin`, `size`; `z` fastest, so
    /// the cell order is the sort order), and `start[cells]` the entry count: a run is found in O(1).
    Dense { start: Vec<u32>, origin: [i64; 3], size: [i64; 3] },
    /// `start[c]` is the first entry of column `c = (x, y)` of the keys' bounding range, and `z[k]` entry `k`'s
    /// height: a run is found by bisection inside its column (a small surface in a large box, whose 3-D table
    /// would be large).
    Columns { start: Vec<u32>, z: Vec<i64>, origin: [i64; 2], size: [i64; 2] },
    /// The entries' keys, in order, searched by bisection (when even the column table would be much larger than
    /// the entries: a few boxes spread over a large volume).
    Sparse { keys: Vec<[i64; 3]> },
}

/// Boxes binned by their centre in a uniform grid, sorted by cell (no hashing: fast and ordered). Boxes much
/// larger than a cell are kept aside and tested against every query, so they do not widen every query.
struct Grid {
    entries: Vec<Entry>,
    big: Vec<(u32, Aabb)>,
    /// Where each binned box lies in `entries` (`u32::MAX` when it is not there), with the dense lookup only.
    slot: Vec<u32>,
    reach: [f64; 3],
    inv: f64,
    lookup: Lookup,
    /// The build's scratch storage, kept for [`Grid::into_buffers`].
    spare: Buffers,
}

/// `⌊t⌋` as an integer (saturating), without a call to libm's `floor`.
#[inline]
fn cell_of(t: f64) -> i64 {
    let i = t as i64;
    if (i as f64) > t { i - 1 } else { i }
}

fn finite(b: &Aabb) -> bool {
    b.min.iter().chain(&b.max).all(|v| v.is_finite())
}

/// Whether a box is longer than `side` along some axis (kept aside from the grid's cells).
fn is_big(b: &Aabb, side: f64) -> bool {
    (0..3).any(|a| b.max[a] - b.min[a] > side)
}

/// The mean side of the finite boxes (0 when there are none).
fn mean_extent(boxes: &[Aabb]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for b in boxes.iter().filter(|b| finite(b)) {
        for a in 0..3 {
            sum += b.max[a] - b.min[a];
        }
        count += 3;
    }
    if count > 0 { sum / count as f64 } else { 0.0 }
}

/// Storage a grid is built in, kept between broad phases of the same size (a candidate list's rebuilds), so that
/// a rebuild reuses memory instead of paging in megabytes of fresh zeroed pages (which cost a rebuild of 10k
/// vertices about a fifth of its time, more with two threads).
#[derive(Clone, Default)]
pub struct Buffers {
    entries: Vec<Entry>,
    start: Vec<u32>,
    keys: Vec<[i64; 3]>,
    kept: Vec<u32>,
    cell: Vec<u32>,
    slot: Vec<u32>,
}

impl std::fmt::Debug for Buffers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Buffers({} entries)", self.entries.capacity())
    }
}

impl Grid {
    /// `None` when there is nothing to bin or `cell` is unusable (`buffers` is then dropped). The spacing is the
    /// binned boxes' mean extent, at least `cell`.
    fn new(binned: &[Aabb], cell: f64, buffers: Buffers) -> Option<Self> {
        if binned.is_empty() || !(cell > 0.0 && cell.is_finite()) {
            return None;
        }
        let spacing = cell.max(mean_extent(binned));
        let inv = 1.0 / spacing;
        let Buffers { mut entries, mut start, mut keys, mut kept, mut cell, mut slot } = buffers;
        keys.clear();
        kept.clear();
        let mut big = Vec::new();
        let mut reach = [0.0f64; 3];
        for (j, b) in binned.iter().enumerate() {
            if !finite(b) {
                continue;
            }
            if is_big(b, 4.0 * spacing) {
                big.push((j as u32, *b));
                continue;
            }
            for a in 0..3 {
                reach[a] = reach[a].max(0.5 * (b.max[a] - b.min[a]));
            }
            keys.push(b.centre().map(|v| cell_of(v * inv)));
            kept.push(j as u32);
        }
        let lookup = match Self::dense(binned, &keys, &kept, &mut entries, &mut start, &mut cell) {
            Some(lookup) => lookup,
            None => {
                let mut keyed: Vec<([i64; 3], u32)> = keys.iter().copied().zip(kept.iter().copied()).collect();
                keyed.sort_unstable();
                entries.clear();
                entries.extend(keyed.iter().map(|&(_, j)| Entry { b: binned[j as usize], j }));
                let keys: Vec<[i64; 3]> = keyed.iter().map(|(k, _)| *k).collect();
                Self::columns(&keys).unwrap_or(Lookup::Sparse { keys })
            }
        };
        slot.clear();
        if let Lookup::Dense { .. } = lookup {
            slot.resize(binned.len(), u32::MAX);
            for (p, e) in entries.iter().enumerate() {
                slot[e.j as usize] = p as u32;
            }
        }
        let spare = Buffers { keys, kept, cell, ..Buffers::default() };
        Some(Self { entries, big, slot, reach, inv, lookup, spare })
    }

    /// The storage back, for the next grid.
    fn into_buffers(self) -> Buffers {
        let Grid { entries, lookup, slot, spare, .. } = self;
        let start = match lookup {
            Lookup::Dense { start, .. } => start,
            _ => Vec::new(),
        };
        Buffers { entries, start, slot, ..spare }
    }

    /// The column table of sorted keys, when it is small (`None` otherwise).
    fn columns(keys: &[[i64; 3]]) -> Option<Lookup> {
        let first = keys.first()?;
        let (mut lo, mut hi) = ([first[0], first[1]], [first[0], first[1]]);
        for k in keys {
            for a in 0..2 {
                lo[a] = lo[a].min(k[a]);
                hi[a] = hi[a].max(k[a]);
            }
        }
        let size = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
        let columns = size[0] as f64 * size[1] as f64;
        if columns > 16.0 * keys.len() as f64 + 4096.0 || keys.len() >= u32::MAX as usize {
            return None;
        }
        let mut start = vec![0u32; columns as usize + 1];
        for k in keys {
            start[((k[0] - lo[0]) * size[1] + (k[1] - lo[1])) as usize + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        Some(Lookup::Columns { start, z: keys.iter().map(|k| k[2]).collect(), origin: lo, size })
    }

    /// The boxes `kept` (in index order, with their cell `keys`) placed in cell order in `entries` by a counting
    /// sort, with the dense cell table in `start`; `None` when that table would be large (over 64 cells a box: a
    /// surface fills a thin slab of its bounding grid, so it rarely is, even crumpled; the table is reused from
    /// rebuild to rebuild, and a lookup in it is far cheaper than the columns' bisections) or the indices do not
    /// fit in `u32`.
    fn dense(
        binned: &[Aabb],
        keys: &[[i64; 3]],
        kept: &[u32],
        entries: &mut Vec<Entry>,
        start: &mut Vec<u32>,
        cell: &mut Vec<u32>,
    ) -> Option<Lookup> {
        let first = *keys.first()?;
        let (mut lo, mut hi) = (first, first);
        for k in keys {
            for a in 0..3 {
                lo[a] = lo[a].min(k[a]);
                hi[a] = hi[a].max(k[a]);
            }
        }
        let size = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
        let cells = size.iter().map(|&n| n as f64).product::<f64>();
        if cells > 64.0 * keys.len() as f64 + 4096.0 || keys.len() >= u32::MAX as usize {
            return None;
        }
        let index = |k: &[i64; 3]| (((k[0] - lo[0]) * size[1] + (k[1] - lo[1])) * size[2] + (k[2] - lo[2])) as u32;
        cell.clear();
        cell.extend(keys.iter().map(index));
        // Count per cell, then prefix sums: `start[c]` = the entries in cells before `c`.
        start.clear();
        start.resize(cells as usize + 1, 0);
        for &c in cell.iter() {
            start[c as usize + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        // Scattered in index order, so each cell's entries stay in index order. `start[c]` advances past each
        // entry placed in cell `c`, ending at the next cell's start; shifting the table by one cell restores it.
        entries.clear();
        entries.resize(keys.len(), Entry { b: Aabb { min: [0.0; 3], max: [0.0; 3] }, j: 0 });
        for (&j, &c) in kept.iter().zip(cell.iter()) {
            let slot = &mut start[c as usize];
            entries[*slot as usize] = Entry { b: binned[j as usize], j };
            *slot += 1;
        }
        let last = start.len() - 2;
        start.copy_within(0..last, 1);
        start[0] = 0;
        Some(Lookup::Dense { start: std::mem::take(start), origin: lo, size })
    }

    fn key(&self, p: [f64; 3]) -> [i64; 3] {
        p.map(|v| cell_of(v * self.inv))
    }

    /// The entries of the cells `(cx, cy, z0..=z1)`.
    fn run(&self, cx: i64, cy: i64, z0: i64, z1: i64) -> &[Entry] {
        match &self.lookup {
            Lookup::Dense { start, origin, size } => {
                let (x, y) = (cx - origin[0], cy - origin[1]);
                let (z0, z1) = ((z0 - origin[2]).max(0), (z1 - origin[2]).min(size[2] - 1));
                if x < 0 || y < 0 || x >= size[0] || y >= size[1] || z0 > z1 {
                    return &[];
                }
                let base = (x * size[1] + y) * size[2];
                &self.entries[start[(base + z0) as usize] as usize..start[(base + z1 + 1) as usize] as usize]
            }
            Lookup::Columns { start, z, origin, size } => {
                let (x, y) = (cx - origin[0], cy - origin[1]);
                if x < 0 || y < 0 || x >= size[0] || y >= size[1] {
                    return &[];
                }
                let c = (x * size[1] + y) as usize;
                let (a, b) = (start[c] as usize, start[c + 1] as usize);
                let column = &z[a..b];
                let from = a + column.partition_point(|&h| h < z0);
                let to = a + column.partition_point(|&h| h <= z1);
                &self.entries[from..to]
            }
            Lookup::Sparse { keys } => {
                let from = keys.partition_point(|k| *k < [cx, cy, z0]);
                let to = from + keys[from..].partition_point(|k| *k <= [cx, cy, z1]);
                &self.entries[from..to]
            }
        }
    }

    /// Calls `found(j)` for every binned box `j ≥ from` overlapping `q`: the grid's in cell order, then binned
    /// order, then the big ones in index order.
    fn query(&self, q: &Aabb, from: usize, mut found: impl FnMut(usize)) {
        if !finite(q) {
            return;
        }
        let mut test = |e: &Aabb, j: u32| {
            if (j as usize >= from) & q.overlaps(e) {
                found(j as usize);
            }
        };
        let r = self.reach;
        // A binned box overlapping `q` has its centre within `reach` of it.
        let lo = self.key([q.min[0] - r[0], q.min[1] - r[1], q.min[2] - r[2]]);
        let hi = self.key([q.max[0] + r[0], q.max[1] + r[1], q.max[2] + r[2]]);
        let span = (0..3).map(|a| (hi[a] - lo[a] + 1) as f64).product::<f64>();
        if span > 4.0 * self.entries.len() as f64 + 64.0 {
            // A huge query would visit too many cells: test every binned box.
            for e in &self.entries {
                test(&e.b, e.j);
            }
        } else if let Lookup::Dense { start, origin, size } = &self.lookup {
            // The common case, with the table's bounds applied once rather than per run.
            let clamp = |a: usize| ((lo[a] - origin[a]).max(0), (hi[a] - origin[a]).min(size[a] - 1));
            let ((x0, x1), (y0, y1), (z0, z1)) = (clamp(0), clamp(1), clamp(2));
            if z0 <= z1 {
                for x in x0..=x1 {
                    for y in y0..=y1 {
                        let base = ((x * size[1] + y) * size[2]) as usize;
                        let run = start[base + z0 as usize] as usize..start[base + z1 as usize + 1] as usize;
                        for e in &self.entries[run] {
                            test(&e.b, e.j);
                        }
                    }
                }
            }
        } else {
            for cx in lo[0]..=hi[0] {
                for cy in lo[1]..=hi[1] {
                    for e in self.run(cx, cy, lo[2], hi[2]) {
                        test(&e.b, e.j);
                    }
                }
            }
        }
        for (j, b) in &self.big {
            test(b, *j);
        }
    }

    /// Calls `found(j)` for binned boxes `j ≠ i` overlapping box `i` of the binned set itself (`q`), so that over
    /// all `i` each overlapping pair is found exactly once: by the box that comes first in the grid's sorted
    /// order when both are in it (the later one's cells only, about half the window that [`Grid::query`] with
    /// `j > i` visits, testing the index), by the smaller index when either is kept aside.
    fn self_query(&self, q: &Aabb, i: usize, mut found: impl FnMut(usize)) {
        let (Lookup::Dense { start, origin, size }, Some(&p)) = (&self.lookup, self.slot.get(i)) else {
            return self.query(q, i + 1, found);
        };
        if p == u32::MAX {
            return self.query(q, i + 1, found);
        }
        let mut test = |e: &Entry| {
            if q.overlaps(&e.b) {
                found(e.j as usize);
            }
        };
        let after = p as usize + 1;
        let r = self.reach;
        let lo = self.key([q.min[0] - r[0], q.min[1] - r[1], q.min[2] - r[2]]);
        let hi = self.key([q.max[0] + r[0], q.max[1] + r[1], q.max[2] + r[2]]);
        let span = (0..3).map(|a| (hi[a] - lo[a] + 1) as f64).product::<f64>();
        if span > 4.0 * self.entries.len() as f64 + 64.0 {
            self.entries[after..].iter().for_each(&mut test);
        } else {
            let clamp = |a: usize| ((lo[a] - origin[a]).max(0), (hi[a] - origin[a]).min(size[a] - 1));
            let ((x0, x1), (y0, y1), (z0, z1)) = (clamp(0), clamp(1), clamp(2));
            // Columns of a smaller `x` than the box's own lie wholly before it.
            let own_x = self.key(q.centre())[0] - origin[0];
            if z0 <= z1 {
                for x in x0.max(own_x)..=x1 {
                    for y in y0..=y1 {
                        let base = ((x * size[1] + y) * size[2]) as usize;
                        let (from, to) = (start[base + z0 as usize] as usize, start[base + z1 as usize + 1] as usize);
                        if to > after {
                            self.entries[from.max(after)..to].iter().for_each(&mut test);
                        }
                    }
                }
            }
        }
        for (j, b) in &self.big {
            if *j as usize > i && q.overlaps(b) {
                found(*j as usize);
            }
        }
    }
}

/// Calls `found(i, j)` for every pair with `queries[i]` overlapping `binned[j]`, in a deterministic order. `cell`
/// is the smallest grid spacing to use: the spacing is the larger of the binned boxes' and the queries' mean
/// extents, at least `cell` (cells much smaller than the queries only make each query visit more of them: with
/// vertices binned for triangles' queries on the 10k crumpling disk as its folds meet, a list rebuild took
/// 20.8 ms against 17.4 ms, with the larger dense table); non-finite boxes are skipped.
pub fn overlapping_pairs(queries: &[Aabb], binned: &[Aabb], cell: f64, mut found: impl FnMut(usize, usize)) {
    let Some(grid) = Grid::new(binned, cell.max(mean_extent(queries)), Buffers::default()) else { return };
    for (i, q) in queries.iter().enumerate() {
        grid.query(q, 0, |j| found(i, j));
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
    overlapping_pairs_par_in(&mut Buffers::default(), queries, binned, cell, keep)
}

/// [`overlapping_pairs_par`] with the grid built in `buffers` (and left there for the next call).
pub fn overlapping_pairs_par_in(
    buffers: &mut Buffers,
    queries: &[Aabb],
    binned: &[Aabb],
    cell: f64,
    keep: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<[u32; 2]> {
    let cell = cell.max(mean_extent(queries));
    let Some(grid) = Grid::new(binned, cell, std::mem::take(buffers)) else { return Vec::new() };
    let out = pairs_par(&grid, queries, false, keep);
    *buffers = grid.into_buffers();
    out
}

/// The overlapping pairs `(i, j)`, `i < j`, of one set of boxes for which `keep(i, j)` holds: the
/// [`overlapping_pairs_par`] of `boxes` with itself, each unordered pair tested once, sorted.
pub fn self_overlapping_pairs_par(
    boxes: &[Aabb],
    cell: f64,
    keep: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<[u32; 2]> {
    self_overlapping_pairs_par_in(&mut Buffers::default(), boxes, cell, keep)
}

/// [`self_overlapping_pairs_par`] with the grid built in `buffers` (and left there for the next call).
pub fn self_overlapping_pairs_par_in(
    buffers: &mut Buffers,
    boxes: &[Aabb],
    cell: f64,
    keep: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<[u32; 2]> {
    let Some(grid) = Grid::new(boxes, cell, std::mem::take(buffers)) else { return Vec::new() };
    let out = pairs_par(&grid, boxes, true, keep);
    *buffers = grid.into_buffers();
    out
}

/// The kept pairs of `queries` against `grid` over fixed chunks of queries in parallel, concatenated in query
/// order; with `upper` (`queries` are the binned boxes themselves), each unordered pair once as `(i, j)`, `i < j`,
/// sorted ([`Grid::self_query`]).
fn pairs_par(grid: &Grid, queries: &[Aabb], upper: bool, keep: impl Fn(usize, usize) -> bool + Sync) -> Vec<[u32; 2]> {
    use rayon::prelude::*;
    const CHUNK: usize = 1024;
    let parts: Vec<Vec<[u32; 2]>> = queries
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut out = Vec::new();
            for (k, q) in chunk.iter().enumerate() {
                let i = c * CHUNK + k;
                if upper {
                    grid.self_query(q, i, |j| {
                        let (a, b) = (i.min(j), i.max(j));
                        if keep(a, b) {
                            out.push([a as u32, b as u32]);
                        }
                    });
                } else {
                    grid.query(q, 0, |j| {
                        if keep(i, j) {
                            out.push([i as u32, j as u32]);
                        }
                    });
                }
            }
            out
        })
        .collect();
    let mut pairs = parts.concat();
    if upper {
        // Each pair was found from either side: sorted, the order is that of the indices alone.
        pairs.par_sort_unstable();
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_boxes(seed: &mut u64, n: usize, size: f64) -> Vec<Aabb> {
        let mut rnd = || {
            *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (*seed >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let c = [rnd() * 4.0, rnd() * 4.0, rnd() * 4.0];
                let h = [rnd() * size, rnd() * size, rnd() * size];
                Aabb { min: [c[0] - h[0], c[1] - h[1], c[2] - h[2]], max: [c[0] + h[0], c[1] + h[1], c[2] + h[2]] }
            })
            .collect()
    }

    /// `boxes` with every second one moved by `by`.
    fn move_odd(boxes: Vec<Aabb>, by: [f64; 3]) -> Vec<Aabb> {
        boxes
            .into_iter()
            .enumerate()
            .map(|(k, mut b)| {
                if k % 2 == 1 {
                    for a in 0..3 {
                        b.min[a] += by[a];
                        b.max[a] += by[a];
                    }
                }
                b
            })
            .collect()
    }

    fn brute(q: &[Aabb], b: &[Aabb], upper: bool) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (i, qi) in q.iter().enumerate() {
            for (j, bj) in b.iter().enumerate() {
                if (!upper || j > i) && qi.overlaps(bj) {
                    out.push((i, j));
                }
            }
        }
        out
    }

    fn pairs(p: Vec<[u32; 2]>) -> Vec<(usize, usize)> {
        p.iter().map(|p| (p[0] as usize, p[1] as usize)).collect()
    }

    /// The grid's pairs against the brute-force ones, for the cross query (sequential and parallel) and the self
    /// query.
    fn check(q: &[Aabb], b: &[Aabb], cell: f64) {
        let mut grid = Vec::new();
        overlapping_pairs(q, b, cell, |i, j| grid.push((i, j)));
        let par = pairs(overlapping_pairs_par(q, b, cell, |_, _| true));
        assert_eq!(par, grid, "the parallel query keeps the sequential order");
        grid.sort_unstable();
        let expected = brute(q, b, false);
        assert!(!expected.is_empty());
        assert_eq!(grid, expected);
        let mut upper = pairs(self_overlapping_pairs_par(b, cell, |_, _| true));
        upper.sort_unstable();
        let expected = brute(b, b, true);
        assert!(!expected.is_empty());
        assert_eq!(upper, expected, "the self query finds each overlapping pair once, lower index first");
    }

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        let mut seed = 12345u64;
        let q = random_boxes(&mut seed, 300, 0.2);
        let b = random_boxes(&mut seed, 400, 0.3);
        assert!(matches!(Grid::new(&b, 0.25, Buffers::default()).expect("grid").lookup, Lookup::Dense { .. }));
        check(&q, &b, 0.25);
        // A few long boxes (kept aside from the grid) among the others.
        let mut long = b.clone();
        for k in 0..5 {
            long[7 * k].max[k % 3] += 3.0;
        }
        check(&q, &long, 0.25);
        // Many small boxes and a few almost long enough to be kept aside: their windows are so large that the
        // self query scans the entries after them instead.
        let mut mixed: Vec<Aabb> = random_boxes(&mut seed, 60, 0.2)
            .into_iter()
            .map(|b| Aabb { min: b.min.map(|v| 0.25 * v), max: b.max.map(|v| 0.25 * v) })
            .collect();
        for b in mixed.iter_mut().step_by(10) {
            b.max = [b.min[0] + 0.22, b.min[1] + 0.22, b.min[2] + 0.22];
        }
        let grid = Grid::new(&mixed, 0.01, Buffers::default()).expect("grid");
        assert!(matches!(grid.lookup, Lookup::Dense { .. }) && grid.big.is_empty());
        let (r, n) = (grid.reach[0], grid.entries.len() as f64);
        let window = ((0.22 + 2.0 * r) * grid.inv + 1.0).powi(3);
        assert!(window > 4.0 * n + 64.0, "the large boxes' windows must be over the scan threshold: {window}");
        check(&mixed[..30], &mixed, 0.01);
    }

    #[test]
    fn grids_built_in_used_buffers_find_the_same_pairs() {
        // One set of buffers through grids of different sizes, spreads (dense, then sparse, then dense again) and
        // kinds of query: every answer is the one of fresh buffers.
        let mut seed = 4242u64;
        let mut buffers = Buffers::default();
        for (n, size, far) in [(400, 0.3, 0.0), (900, 0.1, 0.0), (300, 0.3, 1e4), (100, 0.5, 0.0), (700, 0.2, 0.0)] {
            let q = move_odd(random_boxes(&mut seed, n / 2, size), [far; 3]);
            let b = move_odd(random_boxes(&mut seed, n, size), [far; 3]);
            let fresh = overlapping_pairs_par(&q, &b, 0.25, |i, j| (i + j) % 3 != 0);
            assert!(!fresh.is_empty());
            assert_eq!(overlapping_pairs_par_in(&mut buffers, &q, &b, 0.25, |i, j| (i + j) % 3 != 0), fresh);
            let fresh = self_overlapping_pairs_par(&b, 0.25, |_, _| true);
            assert!(!fresh.is_empty());
            assert_eq!(self_overlapping_pairs_par_in(&mut buffers, &b, 0.25, |_, _| true), fresh);
        }
    }

    #[test]
    fn sparse_and_column_grids_find_exactly_the_brute_force_pairs() {
        // Two clusters far apart: the dense cell table would be huge, so runs are found by bisection.
        let mut seed = 777u64;
        let q = move_odd(random_boxes(&mut seed, 300, 0.2), [1e4; 3]);
        let b = move_odd(random_boxes(&mut seed, 400, 0.3), [1e4; 3]);
        let grid = Grid::new(&b, 0.25, Buffers::default()).expect("grid");
        assert!(matches!(grid.lookup, Lookup::Sparse { .. }));
        check(&q, &b, 0.25);
        // Apart in height only: few columns, each searched by bisection.
        let q = move_odd(random_boxes(&mut seed, 300, 0.2), [0.0, 0.0, 1e3]);
        let b = move_odd(random_boxes(&mut seed, 400, 0.3), [0.0, 0.0, 1e3]);
        let grid = Grid::new(&b, 0.25, Buffers::default()).expect("grid");
        assert!(matches!(grid.lookup, Lookup::Columns { .. }));
        check(&q, &b, 0.25);
    }
}
