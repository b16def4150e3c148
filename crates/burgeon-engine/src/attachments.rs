//! Attachments as a scene or the API states them (§2): which vertices, held how, how hard, moving how.
//!
//! The energy side (projectors, springs, the projected gradient and Hessian) is [`crate::energy::attach`]. Here
//! an [`AttachmentSpec`] selects vertices at the start (the boundary, a region of the input shape, or a list of
//! input vertex indices) and gives the hold (point, line, plane), the stiffness (absent: hard) and an optional
//! keyframed translation of the targets. The [`crate::Simulation`] records the selection and each vertex's target
//! in vertex columns, so both follow remeshing (a vertex created between two held vertices is held, with the
//! interpolated target).

use serde::{Deserialize, Serialize};

use crate::growth::Region;

/// Which vertices an attachment holds (chosen on the start shape).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Selection {
    /// Every boundary vertex.
    Boundary,
    /// The vertices whose material point lies in a region (weight > 0).
    Region {
        /// The region.
        region: Region,
    },
    /// The vertices painted by brush strokes (§4.3's brushes used to pick what to hold): a vertex is held where
    /// some stroke's coverage `strength · falloff(d / radius)` is at least ½. The strokes' `values` are ignored.
    Painted {
        /// The strokes, on the start shape.
        strokes: Vec<crate::paint::Stroke>,
    },
    /// Input vertex indices.
    Vertices {
        /// Indices into the input mesh's vertices.
        indices: Vec<u32>,
    },
}

/// How a held vertex is held: the dimension of the constraint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Hold {
    /// All three coordinates (3-D).
    #[default]
    Point,
    /// To the line through the target along `direction` (2-D: the vertex slides along it).
    Line {
        /// Line direction (normalised on use).
        direction: [f64; 3],
    },
    /// To the plane through the target with `normal` (1-D: the vertex slides in it).
    Plane {
        /// Plane normal (normalised on use).
        normal: [f64; 3],
    },
}

impl Hold {
    /// The projector `C` onto the held directions ([`crate::energy::attach`]).
    pub fn projector(&self) -> [f64; 6] {
        use crate::energy::attach::Held;
        let unit = |d: &[f64; 3]| {
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            [d[0] / l, d[1] / l, d[2] / l]
        };
        match self {
            Hold::Point => Held::POINT,
            Hold::Line { direction } => Held::line(unit(direction)),
            Hold::Plane { normal } => Held::plane(unit(normal)),
        }
    }
}

/// An attachment (conventions in the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttachmentSpec {
    /// Which vertices.
    pub select: Selection,
    /// How (default: a point hold).
    #[serde(default)]
    pub hold: Hold,
    /// Spring stiffness (force per unit length); absent: hard, exact.
    #[serde(default)]
    pub stiffness: Option<f64>,
    /// Keyframed translation of the targets, `[t, dx, dy, dz]` points with increasing `t` (piecewise linear,
    /// constant beyond the ends); absent: fixed targets.
    #[serde(default)]
    pub motion: Option<Vec<[f64; 4]>>,
}

impl AttachmentSpec {
    /// Checks the values; errors are `(key, message)` relative to the attachment's table.
    pub fn check(&self, vertex_count: Option<usize>) -> Result<(), (String, String)> {
        let e = |k: &str, m: String| Err((k.to_string(), m));
        if let Some(k) = self.stiffness
            && !(k.is_finite() && k > 0.0)
        {
            return e("stiffness", format!("must be a positive number, got {k}"));
        }
        let bad = |d: &[f64; 3]| d.iter().any(|v| !v.is_finite()) || d.iter().all(|v| *v == 0.0);
        match &self.hold {
            Hold::Line { direction } if bad(direction) => {
                return e("hold.direction", "must be a non-zero vector".into());
            }
            Hold::Plane { normal } if bad(normal) => return e("hold.normal", "must be a non-zero vector".into()),
            _ => {}
        }
        if let Selection::Painted { strokes } = &self.select {
            if strokes.is_empty() {
                return e("select.strokes", "list at least one stroke".into());
            }
            for (i, st) in strokes.iter().enumerate() {
                st.check().or_else(|m| e(&format!("select.strokes[{i}]"), m))?;
            }
        }
        if let Selection::Vertices { indices } = &self.select {
            if indices.is_empty() {
                return e("select.indices", "list at least one vertex".into());
            }
            if let (Some(n), Some(&m)) = (vertex_count, indices.iter().max())
                && m as usize >= n
            {
                return e("select.indices", format!("vertex {m} does not exist (the mesh has {n})"));
            }
        }
        if let Some(m) = &self.motion {
            if m.is_empty() || m.iter().flatten().any(|v| !v.is_finite()) {
                return e("motion", "give finite [t, dx, dy, dz] points".into());
            }
            if m.windows(2).any(|w| !(w[1][0] > w[0][0])) {
                return e("motion", "keyframe times must increase".into());
            }
        }
        Ok(())
    }

    /// Translation of the targets at time `t`.
    pub fn offset(&self, t: f64) -> [f64; 3] {
        let Some(m) = &self.motion else { return [0.0; 3] };
        let first = m[0];
        let last = m[m.len() - 1];
        let at = |p: [f64; 4]| [p[1], p[2], p[3]];
        if t <= first[0] {
            return at(first);
        }
        if t >= last[0] {
            return at(last);
        }
        for w in m.windows(2) {
            if t <= w[1][0] {
                let u = (t - w[0][0]) / (w[1][0] - w[0][0]);
                return [0, 1, 2].map(|k| w[0][k + 1] + u * (w[1][k + 1] - w[0][k + 1]));
            }
        }
        at(last)
    }
}
