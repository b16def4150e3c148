//! Attachments (§2 "attachments"): vertices held to a point, a line or a plane, exactly (hard) or by a spring
//! (soft).
//!
//! A held vertex `v` has a target `t_v` and the symmetric projector `C_v` onto its *held* directions: `I` for a
//! point (three held dimensions), `I − d dᵀ` for a line of direction `d` (two), `n nᵀ` for a plane of normal `n`
//! (one). With `δ = x_v − t_v`:
//! * **soft**, stiffness `k`: energy `½ k δᵀ C δ`, gradient `k C δ`, Hessian `k C`;
//! * **hard**: no energy; the pose starts on the constraint (`C δ = 0`, see [`Held::project`]) and the gradient
//!   is projected, `g_v ← (I − C) g_v`, and the Hessian `H ← P H P + C` with `P = I − C` (block-wise), so every
//!   minimiser's steps stay in the free directions and the held coordinates never move (they are not even
//!   rounded: the step's held components are exactly zero).

/// One held vertex (conventions in the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Held {
    /// Vertex index.
    pub vertex: u32,
    /// `C` as `[xx, xy, xz, yy, yz, zz]`.
    pub c: [f64; 6],
    /// Target `t_v`.
    pub target: [f64; 3],
    /// Spring stiffness `k` (force per length), or `None` for a hard constraint.
    pub stiffness: Option<f64>,
}

/// `C u` for `C` stored as `[xx, xy, xz, yy, yz, zz]`.
#[inline]
pub fn apply_c(c: &[f64; 6], u: [f64; 3]) -> [f64; 3] {
    [
        c[0] * u[0] + c[1] * u[1] + c[2] * u[2],
        c[1] * u[0] + c[3] * u[1] + c[4] * u[2],
        c[2] * u[0] + c[4] * u[1] + c[5] * u[2],
    ]
}

/// `C[a][b]`.
#[inline]
pub fn c_entry(c: &[f64; 6], a: usize, b: usize) -> f64 {
    const IDX: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
    c[IDX[a][b]]
}

impl Held {
    /// The projector of a point hold (all three coordinates).
    pub const POINT: [f64; 6] = [1.0, 0.0, 0.0, 1.0, 0.0, 1.0];

    /// The projector of a line hold along unit direction `d`: `I − d dᵀ`.
    pub fn line(d: [f64; 3]) -> [f64; 6] {
        [1.0 - d[0] * d[0], -d[0] * d[1], -d[0] * d[2], 1.0 - d[1] * d[1], -d[1] * d[2], 1.0 - d[2] * d[2]]
    }

    /// The projector of a plane hold with unit normal `n`: `n nᵀ`.
    pub fn plane(n: [f64; 3]) -> [f64; 6] {
        [n[0] * n[0], n[0] * n[1], n[0] * n[2], n[1] * n[1], n[1] * n[2], n[2] * n[2]]
    }

    /// Moves `p` onto the constraint: `p − C (p − t)`.
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.target[0], p[1] - self.target[1], p[2] - self.target[2]];
        let cd = apply_c(&self.c, d);
        [p[0] - cd[0], p[1] - cd[1], p[2] - cd[2]]
    }
}

/// Adds the soft attachments' energy (returned) and gradient, then projects the gradient of the hard ones.
/// Soft terms come first so a vertex both soft- and hard-held keeps only its free components.
pub fn energy(held: &[Held], x: &[f64], mut grad: Option<&mut [f64]>) -> f64 {
    let mut e = 0.0;
    for h in held {
        let Some(k) = h.stiffness else { continue };
        let i = 3 * h.vertex as usize;
        let d = [x[i] - h.target[0], x[i + 1] - h.target[1], x[i + 2] - h.target[2]];
        let cd = apply_c(&h.c, d);
        e += 0.5 * k * (d[0] * cd[0] + d[1] * cd[1] + d[2] * cd[2]);
        if let Some(g) = grad.as_deref_mut() {
            for a in 0..3 {
                g[i + a] += k * cd[a];
            }
        }
    }
    if let Some(g) = grad {
        for h in held.iter().filter(|h| h.stiffness.is_none()) {
            let i = 3 * h.vertex as usize;
            let cg = apply_c(&h.c, [g[i], g[i + 1], g[i + 2]]);
            for a in 0..3 {
                g[i + a] -= cg[a];
            }
        }
    }
    e
}
