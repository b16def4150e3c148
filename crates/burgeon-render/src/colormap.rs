//! Colour maps of a per-vertex scalar: palettes, the value range, and the legend switch.

use crate::error::RenderError;

/// A colour palette, defined by sRGB key colours at evenly spaced parameters `t ∈ [0, 1]` and interpolated
/// linearly in sRGB between them (on the GPU per pixel and in [`Palette::sample`] on the CPU alike).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum Palette {
    /// Viridis (perceptually uniform, luminance strictly increasing from dark purple to yellow): for quantities
    /// such as growth rate, area or stress magnitude. The default.
    #[default]
    Viridis,
    /// Moreland's cool-warm diverging palette (blue, light grey at `t = ½`, red): for signed quantities such
    /// as mean curvature. Its automatic range is symmetric about zero.
    CoolWarm,
}

/// Viridis at `t = i/9` (matplotlib's values, rounded to 8 bits).
const VIRIDIS: [[u8; 3]; 10] = [
    [68, 1, 84],
    [72, 40, 120],
    [62, 74, 137],
    [49, 104, 142],
    [38, 130, 142],
    [31, 158, 137],
    [53, 183, 121],
    [109, 205, 89],
    [180, 222, 44],
    [253, 231, 37],
];

/// Cool-warm at `t = i/8`.
const COOL_WARM: [[u8; 3]; 9] = [
    [59, 76, 192],
    [98, 130, 234],
    [141, 176, 254],
    [184, 208, 249],
    [221, 221, 221],
    [245, 196, 173],
    [244, 154, 123],
    [222, 96, 77],
    [180, 4, 38],
];

impl Palette {
    /// The largest number of key colours of any palette (the size of the GPU table).
    pub const MAX_KEYS: usize = 16;

    /// The sRGB key colours, evenly spaced over `t ∈ [0, 1]`.
    pub fn keys(self) -> &'static [[u8; 3]] {
        match self {
            Palette::Viridis => &VIRIDIS,
            Palette::CoolWarm => &COOL_WARM,
        }
    }

    /// Whether the palette is diverging (centred on a neutral middle).
    pub fn is_diverging(self) -> bool {
        matches!(self, Palette::CoolWarm)
    }

    /// The sRGB colour at `t` (clamped to `[0, 1]`; NaN gives `t = 0`), each channel in `[0, 1]`:
    /// `k_i + (k_{i+1} − k_i) · f` with `i + f = t · (n − 1)`.
    pub fn sample(self, t: f64) -> [f64; 3] {
        let keys = self.keys();
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let x = t * (keys.len() - 1) as f64;
        let i = (x.floor() as usize).min(keys.len() - 2);
        let f = x - i as f64;
        let (a, b) = (keys[i], keys[i + 1]);
        std::array::from_fn(|c| (f64::from(a[c]) + (f64::from(b[c]) - f64::from(a[c])) * f) / 255.0)
    }

    /// [`Palette::sample`] as 8-bit sRGB.
    pub fn sample_u8(self, t: f64) -> [u8; 3] {
        self.sample(t).map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8)
    }

    /// The palette's name as written in scenes and on the command line (`viridis`, `coolwarm`).
    pub fn name(self) -> &'static str {
        match self {
            Palette::Viridis => "viridis",
            Palette::CoolWarm => "coolwarm",
        }
    }

    /// The palette called `name` (`viridis`, `coolwarm`; also `diverging` for cool-warm), in any letter case.
    pub fn from_name(name: &str) -> Option<Palette> {
        match name.to_ascii_lowercase().as_str() {
            "viridis" => Some(Palette::Viridis),
            "coolwarm" | "cool-warm" | "diverging" => Some(Palette::CoolWarm),
            _ => None,
        }
    }
}

/// Colours the surface by the mesh's per-vertex scalar instead of the base colour.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorMap {
    /// The palette (default [`Palette::Viridis`]).
    pub palette: Palette,
    /// Values mapped to the palette's ends; `None` (the default) takes them from the data (see
    /// [`ColorMap::resolve_range`]). Values outside are clamped to the end colours.
    pub range: Option<(f64, f64)>,
    /// Draw a legend (colour bar with value labels) on the image (default true).
    pub legend: bool,
    /// The quantity's name written above the legend, e.g. `growth_rate` (default none).
    pub label: Option<String>,
}

impl Default for ColorMap {
    fn default() -> Self {
        Self { palette: Palette::Viridis, range: None, legend: true, label: None }
    }
}

impl ColorMap {
    /// The range to map: [`ColorMap::range`] if set, else from `data_range` (the finite minimum and maximum of
    /// the data): `(min, max)`, or `(−m, m)` with `m = max(|min|, |max|)` for a diverging palette. An empty
    /// range `(v, v)` is widened to `v ± max(|v|·10⁻⁶, 10⁻¹²)` so that the division stays finite; no data at
    /// all gives `(0, 1)`.
    ///
    /// # Errors
    /// [`RenderError::ColorMap`] for a set range that is not finite or whose minimum is not below its maximum.
    pub fn resolve_range(&self, data_range: Option<(f64, f64)>) -> Result<(f64, f64), RenderError> {
        if let Some((lo, hi)) = self.range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(RenderError::ColorMap(format!("range must be finite with min < max, got {lo}, {hi}")));
            }
            return Ok((lo, hi));
        }
        let Some((lo, hi)) = data_range else { return Ok((0.0, 1.0)) };
        let (lo, hi) = if self.palette.is_diverging() {
            let m = lo.abs().max(hi.abs());
            (-m, m)
        } else {
            (lo, hi)
        };
        if hi > lo {
            Ok((lo, hi))
        } else {
            let pad = (lo.abs() * 1e-6).max(1e-12);
            Ok((lo - pad, hi + pad))
        }
    }
}
