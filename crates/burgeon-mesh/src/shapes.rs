//! Built-in starting shapes for growth experiments.
//!
//! Every generator validates its parameters (finite positive sizes, resolutions within range) and returns
//! [`MeshError::Invalid`] naming the bad parameter otherwise. All results are consistently oriented with
//! counter-clockwise faces whose normals point outward (closed or tubular shapes) or towards +Y (flat shapes
//! in the XZ plane), and are built through [`Mesh::from_triangles`], so they pass all of its checks.

use std::collections::HashMap;

use glam::DVec3;

use crate::error::MeshError;
use crate::mesh::Mesh;

/// Upper bound on the vertex count of a generated shape (keeps indices far from `u32` overflow and memory
/// use sane).
pub const MAX_SHAPE_VERTICES: u64 = 1 << 24;

/// Largest accepted `subdivisions` for [`icosphere`] (`10·4^10 + 2 ≈ 10.5 M` vertices).
pub const MAX_ICOSPHERE_SUBDIVISIONS: u32 = 10;

fn check_size(name: &str, value: f64) -> Result<(), MeshError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MeshError::Invalid(format!("{name} must be finite and > 0, got {value}")))
    }
}

fn check_min(name: &str, value: u32, min: u32) -> Result<(), MeshError> {
    if value >= min { Ok(()) } else { Err(MeshError::Invalid(format!("{name} must be at least {min}, got {value}"))) }
}

fn check_vertex_budget(what: &str, count: u64) -> Result<(), MeshError> {
    if count <= MAX_SHAPE_VERTICES {
        Ok(())
    } else {
        Err(MeshError::Invalid(format!(
            "{what} would have {count} vertices, more than the limit of {MAX_SHAPE_VERTICES}"
        )))
    }
}

/// Orders triangle `t` so that its normal has a positive component along `dir`.
fn oriented(positions: &[DVec3], t: [u32; 3], dir: DVec3) -> [u32; 3] {
    let [a, b, c] = t.map(|i| positions[i as usize]);
    if (b - a).cross(c - a).dot(dir) < 0.0 { [t[0], t[2], t[1]] } else { t }
}

/// Icosphere of the given radius: a regular icosahedron whose faces are split into 4 `subdivisions` times,
/// every new vertex being projected onto the sphere.
///
/// Counts: `10·4^s + 2` vertices, `20·4^s` faces, `30·4^s` edges; Euler characteristic 2. Faces are
/// counter-clockwise seen from outside (outward normals). Edge lengths vary by less than ~20 % for `s ≥ 1`.
pub fn icosphere(radius: f64, subdivisions: u32) -> Result<Mesh, MeshError> {
    check_size("icosphere radius", radius)?;
    if subdivisions > MAX_ICOSPHERE_SUBDIVISIONS {
        return Err(MeshError::Invalid(format!(
            "icosphere subdivisions must be at most {MAX_ICOSPHERE_SUBDIVISIONS}, got {subdivisions}"
        )));
    }
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut pos: Vec<DVec3> = [
        (-1.0, phi, 0.0),
        (1.0, phi, 0.0),
        (-1.0, -phi, 0.0),
        (1.0, -phi, 0.0),
        (0.0, -1.0, phi),
        (0.0, 1.0, phi),
        (0.0, -1.0, -phi),
        (0.0, 1.0, -phi),
        (phi, 0.0, -1.0),
        (phi, 0.0, 1.0),
        (-phi, 0.0, -1.0),
        (-phi, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut tris: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    tris = tris
        .into_iter()
        .map(|t| {
            let centroid = t.iter().map(|&i| pos[i as usize]).sum::<DVec3>();
            oriented(&pos, t, centroid)
        })
        .collect();
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(tris.len() * 3 / 2);
        let mut midpoint = |a: u32, b: u32, pos: &mut Vec<DVec3>| -> u32 {
            let key = if a < b { (a, b) } else { (b, a) };
            *mid.entry(key).or_insert_with(|| {
                let p = (pos[a as usize] + pos[b as usize]).normalize();
                pos.push(p);
                (pos.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let ab = midpoint(a, b, &mut pos);
            let bc = midpoint(b, c, &mut pos);
            let ca = midpoint(c, a, &mut pos);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        tris = next;
    }
    for p in &mut pos {
        *p *= radius;
    }
    Mesh::from_triangles(pos, &tris)
}

/// Flat disk of the given radius in the XZ plane at `y = 0`, normals +Y, made of concentric rings: a centre
/// vertex and rings `k = 1..=rings` of `6k` vertices evenly spaced on the circle of radius `radius·k/rings`.
/// Consecutive rings are stitched by always closing the next triangle with the shorter diagonal, which gives
/// near-equilateral triangles (the first ring is a regular hexagon of equilateral triangles). The boundary is the outer ring.
///
/// Counts: `1 + 3 n (n + 1)` vertices, `6 n²` faces; Euler characteristic 1. `rings ≥ 1`.
pub fn disk(radius: f64, rings: u32) -> Result<Mesh, MeshError> {
    check_size("disk radius", radius)?;
    check_min("disk rings", rings, 1)?;
    let n = u64::from(rings);
    check_vertex_budget("disk", 1 + 3 * n * (n + 1))?;
    let mut pos = vec![DVec3::ZERO];
    let mut ring_start = vec![0u32];
    for k in 1..=rings {
        ring_start.push(pos.len() as u32);
        let count = 6 * k;
        let r = radius * f64::from(k) / f64::from(rings);
        for j in 0..count {
            let theta = std::f64::consts::TAU * f64::from(j) / f64::from(count);
            pos.push(DVec3::new(r * theta.cos(), 0.0, -r * theta.sin()));
        }
    }
    let mut tris = Vec::with_capacity(6 * (rings as usize).pow(2));
    for k in 1..=rings {
        let outer = ring_start[k as usize];
        let m_out = 6 * k;
        if k == 1 {
            for j in 0..m_out {
                tris.push(oriented(&pos, [0, outer + j, outer + (j + 1) % m_out], DVec3::Y));
            }
            continue;
        }
        let inner = ring_start[k as usize - 1];
        let m_in = 6 * (k - 1);
        // Walk both rings together, each step closing a triangle with the shorter of the two candidate
        // diagonals (the classic shortest-diagonal strip stitching).
        let (mut i, mut j) = (0u32, 0u32);
        while i < m_in || j < m_out {
            let advance_outer = if i >= m_in {
                true
            } else if j >= m_out {
                false
            } else {
                let d_outer = pos[(inner + i % m_in) as usize].distance(pos[(outer + (j + 1) % m_out) as usize]);
                let d_inner = pos[(inner + (i + 1) % m_in) as usize].distance(pos[(outer + j % m_out) as usize]);
                d_outer <= d_inner
            };
            let a = inner + i % m_in;
            let b = outer + j % m_out;
            if advance_outer {
                let c = outer + (j + 1) % m_out;
                tris.push(oriented(&pos, [a, b, c], DVec3::Y));
                j += 1;
            } else {
                let c = inner + (i + 1) % m_in;
                tris.push(oriented(&pos, [a, b, c], DVec3::Y));
                i += 1;
            }
        }
    }
    Mesh::from_triangles(pos, &tris)
}

/// Rectangular sheet of `width × depth` in the XZ plane at `y = 0`, centred at the origin, normals +Y, made of
/// an `nx × nz` grid of cells, each cut into two triangles. The diagonals **alternate** in a checkerboard
/// pattern (cell `(i, j)` uses the diagonal from `(i, j)` to `(i+1, j+1)` when `i + j` is even, and from
/// `(i+1, j)` to `(i, j+1)` otherwise), which avoids a preferred shear direction.
///
/// Vertex `(i, j)` (`i` along X, `j` along Z) has index `j (nx + 1) + i` and position
/// `(−width/2 + i·width/nx, 0, −depth/2 + j·depth/nz)`. Counts: `(nx+1)(nz+1)` vertices, `2 nx nz` faces;
/// Euler characteristic 1.
pub fn sheet(width: f64, depth: f64, nx: u32, nz: u32) -> Result<Mesh, MeshError> {
    check_size("sheet width", width)?;
    check_size("sheet depth", depth)?;
    check_min("sheet nx", nx, 1)?;
    check_min("sheet nz", nz, 1)?;
    check_vertex_budget("sheet", (u64::from(nx) + 1) * (u64::from(nz) + 1))?;
    let mut pos = Vec::with_capacity(((nx + 1) * (nz + 1)) as usize);
    for j in 0..=nz {
        for i in 0..=nx {
            pos.push(DVec3::new(
                -width / 2.0 + width * f64::from(i) / f64::from(nx),
                0.0,
                -depth / 2.0 + depth * f64::from(j) / f64::from(nz),
            ));
        }
    }
    let id = |i: u32, j: u32| j * (nx + 1) + i;
    let mut tris = Vec::with_capacity(2 * (nx * nz) as usize);
    for j in 0..nz {
        for i in 0..nx {
            let (v00, v10, v01, v11) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            let pair =
                if (i + j) % 2 == 0 { [[v00, v10, v11], [v00, v11, v01]] } else { [[v00, v10, v01], [v10, v11, v01]] };
            for t in pair {
                tris.push(oriented(&pos, t, DVec3::Y));
            }
        }
    }
    Mesh::from_triangles(pos, &tris)
}

/// Equilateral triangle of side `side` in the XZ plane at `y = 0`, centroid at the origin, normals +Y, one
/// corner on the −Z axis, uniformly subdivided into `subdivisions²` equilateral triangles.
///
/// Counts: `(s + 1)(s + 2) / 2` vertices, `s²` faces; Euler characteristic 1. `subdivisions ≥ 1`.
pub fn triangle(side: f64, subdivisions: u32) -> Result<Mesh, MeshError> {
    check_size("triangle side", side)?;
    check_min("triangle subdivisions", subdivisions, 1)?;
    let s = subdivisions;
    check_vertex_budget("triangle", (u64::from(s) + 1) * (u64::from(s) + 2) / 2)?;
    let circum = side / 3f64.sqrt();
    let corner = |deg: f64| {
        let t = deg.to_radians();
        DVec3::new(circum * t.cos(), 0.0, -circum * t.sin())
    };
    let (p0, p1, p2) = (corner(270.0), corner(30.0), corner(150.0));
    // Row j (0..=s) has s - j + 1 vertices; vertex (i, j) = p0 + i/s (p1 - p0) + j/s (p2 - p0).
    let mut row_start = Vec::with_capacity(s as usize + 1);
    let mut pos = Vec::new();
    for j in 0..=s {
        row_start.push(pos.len() as u32);
        for i in 0..=(s - j) {
            let (u, w) = (f64::from(i) / f64::from(s), f64::from(j) / f64::from(s));
            pos.push(p0 + u * (p1 - p0) + w * (p2 - p0));
        }
    }
    let id = |i: u32, j: u32| row_start[j as usize] + i;
    let mut tris = Vec::with_capacity((s * s) as usize);
    for j in 0..s {
        for i in 0..(s - j) {
            tris.push(oriented(&pos, [id(i, j), id(i + 1, j), id(i, j + 1)], DVec3::Y));
            if i + j + 1 < s {
                tris.push(oriented(&pos, [id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)], DVec3::Y));
            }
        }
    }
    Mesh::from_triangles(pos, &tris)
}

/// Open tube of the given radius along +Y from `y = 0` to `y = height`, outward normals, with `along + 1`
/// rings of `around` vertices. Odd rings are rotated by half a step (staggered), so that each band is a strip
/// of isosceles triangles; choosing `height / along ≈ (√3 / 2) · 2π·radius / around` makes them near
/// equilateral.
///
/// Vertex `i` of ring `j` has index `j·around + i` and angle `2π (i + ½ (j mod 2)) / around`.
/// Counts: `around (along + 1)` vertices, `2 around along` faces; Euler characteristic 0; two boundary loops.
/// `around ≥ 3`, `along ≥ 1`.
pub fn cylinder(radius: f64, height: f64, around: u32, along: u32) -> Result<Mesh, MeshError> {
    check_size("cylinder radius", radius)?;
    check_size("cylinder height", height)?;
    check_min("cylinder around", around, 3)?;
    check_min("cylinder along", along, 1)?;
    check_vertex_budget("cylinder", u64::from(around) * (u64::from(along) + 1))?;
    let mut pos = Vec::with_capacity((around * (along + 1)) as usize);
    for j in 0..=along {
        let offset = if j % 2 == 1 { 0.5 } else { 0.0 };
        let y = height * f64::from(j) / f64::from(along);
        for i in 0..around {
            let theta = std::f64::consts::TAU * (f64::from(i) + offset) / f64::from(around);
            pos.push(DVec3::new(radius * theta.cos(), y, radius * theta.sin()));
        }
    }
    let id = |i: u32, j: u32| j * around + (i % around);
    let mut tris = Vec::with_capacity((2 * around * along) as usize);
    for j in 0..along {
        for i in 0..around {
            let (b0, b1) = (id(i, j), id(i + 1, j));
            let pair = if j % 2 == 0 {
                // top ring is rotated +½: top i lies between bottom i and i+1
                let (t0, t1) = (id(i, j + 1), id(i + 1, j + 1));
                [[b0, b1, t0], [t0, b1, t1]]
            } else {
                // top ring is rotated −½ relative to this one: top i+1 lies between bottom i and i+1
                let (t0, t1) = (id(i, j + 1), id(i + 1, j + 1));
                [[b0, b1, t1], [t0, b0, t1]]
            };
            for t in pair {
                let c = t.iter().map(|&v| pos[v as usize]).sum::<DVec3>();
                tris.push(oriented(&pos, t, DVec3::new(c.x, 0.0, c.z)));
            }
        }
    }
    Mesh::from_triangles(pos, &tris)
}
