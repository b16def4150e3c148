//! Expansion textures (§4.3): a 2D image (PNG) projected onto the surface through a temporary `(u, v)`
//! parameterisation, its channels mapped to painted parameters.
//!
//! "Growth parameters are defined […] by a 2D texture (a temporary (u,v) parameterization – e.g., a projection –
//! is then defined on the targeted area)" (§4.3; the cabbage leaf of figure 2(f)). The caller chooses the points
//! that are projected; the engine passes material coordinates (the input shape), so the texture stays on the same
//! matter however the surface grows.
//!
//! ## Conventions
//! * **Image space.** `u` runs along the image width, left to right; `v` runs along the height **from the bottom
//!   row** (`v = 0` is the bottom edge of the image, `v = 1` the top: the OpenGL / Blender convention). Pixel
//!   `(i, j)` (column `i`, row `j` counted from the *top* as stored in the file) has its centre at
//!   `u = (i + ½)/W`, `v = 1 − (j + ½)/H`.
//! * **Sampling** ([`Texture::sample`]) is bilinear between pixel centres; `u` wraps (repeat: a cylinder's seam
//!   is continuous), `v` clamps to the edge rows.
//! * **Values.** Channels are the stored values scaled to `[0, 1]` (8- or 16-bit), without colour-space
//!   conversion; `luma = 0.2126 R + 0.7152 G + 0.0722 B` (Rec. 709 weights on the stored values).
//! * **Mapping** ([`ChannelMap`]): a channel value `c ∈ [0, 1]` gives `min + (max − min) c` for `t0`, `pace` and
//!   `rigidity`; for `D1` and `D2` it interpolates in log space, `ln D = ln min + (ln max − ln min) c`
//!   (geometrically, as growth composes). (Brushes blend rigidity in log space; a texture maps it linearly, so a
//!   grey ramp gives a linear stiffness ramp.)

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::energy::{cross, dot, scale, sub};
use crate::paint::PaintLayer;

const TAU: f64 = std::f64::consts::TAU;

/// A temporary `(u, v)` parameterisation of the targeted area (§4.3: "e.g., a projection").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Projection {
    /// Parallel projection: `u = (x − o)·a_u / |a_u|²`, `v = (x − o)·a_v / |a_v|²`, so `o + a_u` lands on the
    /// image's right edge and `o + a_v` on its top edge (`u_axis` spans the image width, `v_axis` its height).
    Planar {
        /// Point mapped to `uv = (0, 0)`, the bottom-left corner of the image.
        origin: [f64; 3],
        /// Spans the image width (non-zero).
        u_axis: [f64; 3],
        /// Spans the image height (non-zero, not parallel to `u_axis`).
        v_axis: [f64; 3],
    },
    /// Around an axis: `u = φ / 2π ∈ [0, 1)` with `φ` the angle around `â = axis/|axis|` measured from
    /// `reference` (projected perpendicular to `â`) and turning right-handedly about `â`; `v = (x − o)·â / height`.
    /// Seen from outside with `â` up, `u` increases to the right (the image is not mirrored).
    Cylindrical {
        /// A point on the axis, at `v = 0`.
        origin: [f64; 3],
        /// Axis direction (non-zero).
        axis: [f64; 3],
        /// Direction of `u = 0` (not parallel to `axis`).
        reference: [f64; 3],
        /// Height spanned by the image (> 0).
        height: f64,
    },
    /// Longitude / latitude around `origin`: `u = longitude / 2π ∈ [0, 1)` (the angle around `axis` from
    /// `reference`, as for `Cylindrical`) and `v = 1 − colatitude / π`, colatitude measured from `axis`, so the
    /// pole at `+axis` is the image's top row and an equirectangular image appears upright. The origin itself
    /// maps to `(0, 1)`.
    Spherical {
        /// Centre.
        origin: [f64; 3],
        /// Polar axis, toward the image's top (non-zero).
        axis: [f64; 3],
        /// Direction of longitude 0 (not parallel to `axis`).
        reference: [f64; 3],
    },
}

fn finite3(name: &str, a: [f64; 3]) -> Result<(), String> {
    if a.iter().all(|c| c.is_finite()) { Ok(()) } else { Err(format!("{name} is not finite")) }
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Unit axis and the orthonormal pair `(e1, e2)` perpendicular to it, `e1` along `reference`.
fn axis_frame(axis: [f64; 3], reference: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let a = scale(axis, 1.0 / norm(axis));
    let r = sub(reference, scale(a, dot(reference, a)));
    let e1 = scale(r, 1.0 / norm(r));
    (a, e1, cross(a, e1))
}

/// Angle of `(x, y)` over 2π, in `[0, 1)`.
fn turn(y: f64, x: f64) -> f64 {
    let mut u = y.atan2(x) / TAU;
    if u < 0.0 {
        u += 1.0;
    }
    if u >= 1.0 { 0.0 } else { u }
}

fn check_axis_reference(axis: [f64; 3], reference: [f64; 3]) -> Result<(), String> {
    finite3("axis", axis)?;
    finite3("reference", reference)?;
    let la = norm(axis);
    if !(la > 0.0) {
        return Err("axis must be non-zero".into());
    }
    let lr = norm(reference);
    let perp = norm(cross(axis, reference)) / la;
    if !(lr > 0.0) || !(perp > 1e-9 * lr) {
        return Err("reference must be non-zero and not parallel to axis".into());
    }
    Ok(())
}

impl Projection {
    /// `(u, v)` of point `p` (formulas on the variants).
    pub fn uv(&self, p: [f64; 3]) -> [f64; 2] {
        match self {
            Projection::Planar { origin, u_axis, v_axis } => {
                let d = sub(p, *origin);
                [dot(d, *u_axis) / dot(*u_axis, *u_axis), dot(d, *v_axis) / dot(*v_axis, *v_axis)]
            }
            Projection::Cylindrical { origin, axis, reference, height } => {
                let (a, e1, e2) = axis_frame(*axis, *reference);
                let d = sub(p, *origin);
                [turn(dot(d, e2), dot(d, e1)), dot(d, a) / height]
            }
            Projection::Spherical { origin, axis, reference } => {
                let (a, e1, e2) = axis_frame(*axis, *reference);
                let d = sub(p, *origin);
                let r = norm(d);
                let colatitude = if r > 0.0 { (dot(d, a) / r).clamp(-1.0, 1.0).acos() } else { 0.0 };
                [turn(dot(d, e2), dot(d, e1)), 1.0 - colatitude / std::f64::consts::PI]
            }
        }
    }

    /// Checks the parameters; the message names the field and says what is wrong.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Projection::Planar { origin, u_axis, v_axis } => {
                finite3("origin", *origin)?;
                finite3("u_axis", *u_axis)?;
                finite3("v_axis", *v_axis)?;
                let (lu, lv) = (norm(*u_axis), norm(*v_axis));
                if !(lu > 0.0) {
                    return Err("u_axis must be non-zero".into());
                }
                if !(lv > 0.0) {
                    return Err("v_axis must be non-zero".into());
                }
                if !(norm(cross(*u_axis, *v_axis)) > 1e-9 * lu * lv) {
                    return Err("u_axis and v_axis must not be parallel".into());
                }
                Ok(())
            }
            Projection::Cylindrical { origin, axis, reference, height } => {
                finite3("origin", *origin)?;
                check_axis_reference(*axis, *reference)?;
                if !(*height > 0.0 && height.is_finite()) {
                    return Err(format!("height must be > 0, got {height}"));
                }
                Ok(())
            }
            Projection::Spherical { origin, axis, reference } => {
                finite3("origin", *origin)?;
                check_axis_reference(*axis, *reference)
            }
        }
    }
}

/// An image channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// Red.
    R,
    /// Green.
    G,
    /// Blue.
    B,
    /// Alpha (1 for images without alpha).
    A,
    /// `0.2126 R + 0.7152 G + 0.0722 B`.
    Luma,
}

impl Channel {
    /// The channel's value in an RGBA sample.
    pub fn of(self, rgba: [f64; 4]) -> f64 {
        match self {
            Channel::R => rgba[0],
            Channel::G => rgba[1],
            Channel::B => rgba[2],
            Channel::A => rgba[3],
            Channel::Luma => 0.2126 * rgba[0] + 0.7152 * rgba[1] + 0.0722 * rgba[2],
        }
    }
}

/// A painted parameter that a texture channel can drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    /// `D1` (written as `ln D1`).
    D1,
    /// `D2` (written as `ln D2`).
    D2,
    /// Time offset `t0`.
    T0,
    /// Time pace.
    Pace,
    /// Stiffness multiplier.
    Rigidity,
}

/// Maps an image channel to a parameter: `value = min + (max − min)·c` for `c ∈ [0, 1]`; for `D1`, `D2` in log
/// space, `ln D = ln min + (ln max − ln min)·c`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    /// Source channel.
    pub channel: Channel,
    /// Parameter written.
    pub target: Target,
    /// Value at `c = 0`.
    pub min: f64,
    /// Value at `c = 1`.
    pub max: f64,
}

impl ChannelMap {
    /// Checks the range: finite; `> 0` for `D1`, `D2` and rigidity; `≥ 0` for pace.
    pub fn check(&self) -> Result<(), String> {
        if !self.min.is_finite() || !self.max.is_finite() {
            return Err(format!("min and max must be finite, got {} and {}", self.min, self.max));
        }
        let name = match self.target {
            Target::D1 => "d1",
            Target::D2 => "d2",
            Target::T0 => "t0",
            Target::Pace => "pace",
            Target::Rigidity => "rigidity",
        };
        match self.target {
            Target::D1 | Target::D2 | Target::Rigidity if !(self.min > 0.0 && self.max > 0.0) => {
                Err(format!("{name} range must be > 0, got min {} and max {}", self.min, self.max))
            }
            Target::Pace if !(self.min >= 0.0 && self.max >= 0.0) => {
                Err(format!("pace range must be >= 0, got min {} and max {}", self.min, self.max))
            }
            _ => Ok(()),
        }
    }

    /// The mapped value for channel value `c` (clamped to `[0, 1]`): `ln D` for `D1`/`D2`, the value itself
    /// otherwise.
    pub fn value(&self, c: f64) -> f64 {
        let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
        match self.target {
            Target::D1 | Target::D2 => {
                let (a, b) = (self.min.ln(), self.max.ln());
                a + (b - a) * c
            }
            _ => self.min + (self.max - self.min) * c,
        }
    }
}

/// Why a texture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The bytes are not a decodable PNG image.
    #[error("{} is not a PNG image: {source}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        source: image::ImageError,
    },
    /// Raw pixel data of the wrong size.
    #[error("invalid texture data: {0}")]
    Data(String),
}

/// An RGBA image with `f64` channels in `[0, 1]`, rows stored top to bottom as in the file (conventions in the
/// module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    /// `width × height` RGBA values, row-major, row 0 = the image's top row.
    pixels: Vec<[f64; 4]>,
}

impl Texture {
    /// Loads a PNG file (8- or 16-bit, any colour type; grey is spread to R, G, B and a missing alpha is 1).
    ///
    /// # Errors
    /// [`TextureError::Read`] if the file cannot be read, [`TextureError::Decode`] if it is not a PNG image;
    /// both messages name the file.
    pub fn load(path: &Path) -> Result<Texture, TextureError> {
        let bytes = std::fs::read(path).map_err(|source| TextureError::Read { path: path.to_owned(), source })?;
        let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .map_err(|source| TextureError::Decode { path: path.to_owned(), source })?;
        let (width, height) = (img.width(), img.height());
        let sixteen = matches!(
            img,
            image::DynamicImage::ImageLuma16(_)
                | image::DynamicImage::ImageLumaA16(_)
                | image::DynamicImage::ImageRgb16(_)
                | image::DynamicImage::ImageRgba16(_)
        );
        let pixels = if sixteen {
            img.to_rgba16().pixels().map(|p| p.0.map(|c| f64::from(c) / 65535.0)).collect()
        } else {
            img.to_rgba8().pixels().map(|p| p.0.map(|c| f64::from(c) / 255.0)).collect()
        };
        Self::from_pixels(width, height, pixels)
    }

    /// A texture from 8-bit RGBA bytes (`4 × width × height`, rows top to bottom).
    ///
    /// # Errors
    /// [`TextureError::Data`] if a dimension is zero or the length is not `4 × width × height`.
    pub fn from_rgba8(width: u32, height: u32, data: Vec<u8>) -> Result<Texture, TextureError> {
        let expected = 4 * u64::from(width) * u64::from(height);
        if data.len() as u64 != expected {
            return Err(TextureError::Data(format!(
                "{} RGBA8 bytes for a {width} × {height} image, expected {expected}",
                data.len()
            )));
        }
        let pixels = data.chunks_exact(4).map(|p| [p[0], p[1], p[2], p[3]].map(|c| f64::from(c) / 255.0)).collect();
        Self::from_pixels(width, height, pixels)
    }

    fn from_pixels(width: u32, height: u32, pixels: Vec<[f64; 4]>) -> Result<Texture, TextureError> {
        if width == 0 || height == 0 {
            return Err(TextureError::Data(format!("image must not be empty, got {width} × {height}")));
        }
        Ok(Texture { width, height, pixels })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// RGBA of pixel `(i, j)`: column `i`, row `j` from the top as stored in the file. `None` out of range.
    pub fn pixel(&self, i: u32, j: u32) -> Option<[f64; 4]> {
        (i < self.width && j < self.height).then(|| self.pixels[j as usize * self.width as usize + i as usize])
    }

    /// Bilinear sample at `uv` (module docs: `v = 0` is the bottom row; `u` repeats, `v` clamps). A non-finite
    /// coordinate is read as 0.
    pub fn sample(&self, uv: [f64; 2]) -> [f64; 4] {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let u = if uv[0].is_finite() { uv[0] } else { 0.0 };
        let v = if uv[1].is_finite() { uv[1] } else { 0.0 };
        // Continuous pixel coordinates: column x from the left, row y from the bottom, centres at integers.
        let x = u * w as f64 - 0.5;
        let y = (v * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let i0 = (x0 as i64).rem_euclid(w);
        let i1 = (i0 + 1) % w;
        let b0 = y0 as i64;
        let b1 = (b0 + 1).min(h - 1);
        // Row from the bottom b is stored row h − 1 − b.
        let at = |i: i64, b: i64| self.pixels[((h - 1 - b) * w + i) as usize];
        let (p00, p10, p01, p11) = (at(i0, b0), at(i1, b0), at(i0, b1), at(i1, b1));
        let mut out = [0.0; 4];
        for c in 0..4 {
            let bottom = p00[c] + fx * (p10[c] - p00[c]);
            let top = p01[c] + fx * (p11[c] - p01[c]);
            out[c] = bottom + fy * (top - bottom);
        }
        out
    }
}

/// Projects `tex` onto the vertices through `proj` and writes the mapped channels into `layer` (each map sets
/// its target, overwriting the old value; `D` targets are written as logs). Only vertices with `mask[v]` are
/// written when a mask is given (vertices past its end count as unselected). Returns the vertices written,
/// sorted (none when `maps` is empty).
///
/// `positions` are whatever points the caller parameterises (the engine passes material coordinates). Call
/// [`Projection::check`] and [`ChannelMap::check`] first.
///
/// # Panics
/// If `positions` is shorter than the layer.
pub fn apply_texture(
    layer: &mut PaintLayer,
    positions: &[[f64; 3]],
    mask: Option<&[bool]>,
    tex: &Texture,
    proj: &Projection,
    maps: &[ChannelMap],
) -> Vec<usize> {
    let n = layer.len();
    assert!(positions.len() >= n, "apply_texture: {} positions for {n} vertices", positions.len());
    if maps.is_empty() {
        return Vec::new();
    }
    let mut written = Vec::new();
    for v in 0..n {
        if let Some(m) = mask
            && !m.get(v).copied().unwrap_or(false)
        {
            continue;
        }
        let rgba = tex.sample(proj.uv(positions[v]));
        for map in maps {
            let x = map.value(map.channel.of(rgba));
            match map.target {
                Target::D1 => layer.log_d1[v] = x,
                Target::D2 => layer.log_d2[v] = x,
                Target::T0 => layer.t0[v] = x,
                Target::Pace => layer.pace[v] = x,
                Target::Rigidity => layer.rigidity[v] = x,
            }
        }
        written.push(v);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_hits_pixel_centres_wraps_u_and_clamps_v() -> Result<(), TextureError> {
        // 2 × 2: top row red, green; bottom row blue, white.
        let data = vec![255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255];
        let t = Texture::from_rgba8(2, 2, data)?;
        assert_eq!(t.sample([0.25, 0.75]), [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(t.sample([0.75, 0.75]), [0.0, 1.0, 0.0, 1.0]);
        assert_eq!(t.sample([0.25, 0.25]), [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(t.sample([1.25, -3.0]), [0.0, 0.0, 1.0, 1.0]);
        // Halfway between the two top pixels, across the seam too.
        assert_eq!(t.sample([0.5, 1.0]), [0.5, 0.5, 0.0, 1.0]);
        assert_eq!(t.sample([0.0, 1.0]), [0.5, 0.5, 0.0, 1.0]);
        assert!(Texture::from_rgba8(2, 2, vec![0; 15]).is_err());
        assert!(Texture::from_rgba8(0, 2, vec![]).is_err());
        Ok(())
    }

    #[test]
    fn channel_maps_are_linear_or_logarithmic() {
        let m = ChannelMap { channel: Channel::R, target: Target::D1, min: 1.0, max: 4.0 };
        assert!((m.value(0.5) - 2f64.ln()).abs() < 1e-15);
        let m = ChannelMap { channel: Channel::R, target: Target::T0, min: 1.0, max: 3.0 };
        assert_eq!(m.value(0.25), 1.5);
        assert!(ChannelMap { channel: Channel::G, target: Target::D2, min: 0.0, max: 2.0 }.check().is_err());
        assert!(ChannelMap { channel: Channel::G, target: Target::Pace, min: -1.0, max: 2.0 }.check().is_err());
        assert!(ChannelMap { channel: Channel::G, target: Target::T0, min: -1.0, max: 2.0 }.check().is_ok());
        assert!((Channel::Luma.of([1.0, 1.0, 1.0, 0.0]) - 1.0).abs() < 1e-15);
    }
}
