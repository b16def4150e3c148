//! Material constants of the growing shell (§3.2).
//!
//! The user sets three physical numbers, Young's modulus `E`, Poisson ratio `ν` and thickness `h`; everything the
//! energies need follows from them:
//!
//! * Lamé constants of the membrane (plane stress, integrated over the thickness):
//!   `λ = E h ν / (1 − ν²)`, `μ = E h / (2 (1 + ν))`; 2-D Young's modulus `Y = E h`.
//! * Bending stiffness `k_b = 2 D` with plate stiffness `D = E h³ / (12 (1 − ν²))`, so that the paper's
//!   `Σ_v Ā_v (κ_v − κ̄_v)²` (with `κ = (κ1 + κ2)/2`) matches Kirchhoff's `(D/2)∫(2H)² dA` in cylindrical bending.
//!
//! The ratio `k_b / Y = h² / (6 (1 − ν²))` is set by `h` alone: the bending length `√(k_b/Y)` (and so the fold
//! wavelength) scales with the thickness, which is the one number a user turns to make folds finer or coarser.

use serde::{Deserialize, Serialize};

/// Elastic constants of the shell. Public fields; see [`Material::default`] for the defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// Young's modulus `E` of the bulk material (any consistent unit; default 1000).
    pub young: f64,
    /// Poisson ratio `ν`, in `[0, 0.5)` (default 0.3).
    pub poisson: f64,
    /// Shell thickness `h`, in scene length units (default 0.01). Sets the bending/membrane ratio.
    pub thickness: f64,
    /// Extra multiplier on the bending stiffness `k_b` (default 1). Leave at 1 for the physical plate.
    pub bending_scale: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self { young: 1000.0, poisson: 0.3, thickness: 0.01, bending_scale: 1.0 }
    }
}

/// Stiffness constants derived from a [`Material`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stiffness {
    /// First Lamé constant of the membrane, `λ = E h ν / (1 − ν²)`.
    pub lambda: f64,
    /// Shear modulus of the membrane, `μ = E h / (2 (1 + ν))`.
    pub mu: f64,
    /// Bending stiffness `k_b = 2 D = E h³ / (6 (1 − ν²))` (times `bending_scale`).
    pub k_bend: f64,
}

impl Material {
    /// Checks the constants; the message names the offending field.
    pub fn check(&self) -> Result<(), String> {
        if !(self.young.is_finite() && self.young > 0.0) {
            return Err(format!("young must be a positive number, got {}", self.young));
        }
        if !(self.poisson.is_finite() && (0.0..0.5).contains(&self.poisson)) {
            return Err(format!("poisson must be in [0, 0.5), got {}", self.poisson));
        }
        if !(self.thickness.is_finite() && self.thickness > 0.0) {
            return Err(format!("thickness must be a positive number, got {}", self.thickness));
        }
        if !(self.bending_scale.is_finite() && self.bending_scale >= 0.0) {
            return Err(format!("bending_scale must be ≥ 0, got {}", self.bending_scale));
        }
        Ok(())
    }

    /// The derived stiffness constants (formulas in the module docs).
    pub fn stiffness(&self) -> Stiffness {
        let (e, nu, h) = (self.young, self.poisson, self.thickness);
        Stiffness {
            lambda: e * h * nu / (1.0 - nu * nu),
            mu: e * h / (2.0 * (1.0 + nu)),
            k_bend: self.bending_scale * e * h * h * h / (6.0 * (1.0 - nu * nu)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bending_to_membrane_ratio_is_set_by_thickness() {
        let m = Material { young: 7.0, poisson: 0.25, thickness: 0.1, bending_scale: 1.0 };
        let s = m.stiffness();
        let y = m.young * m.thickness;
        let ratio = s.k_bend / y;
        let expected = m.thickness * m.thickness / (6.0 * (1.0 - 0.25 * 0.25));
        assert!((ratio - expected).abs() < 1e-15);
        // λ + 2μ = Y / (1 − ν²) (plane-stress P-wave modulus).
        assert!((s.lambda + 2.0 * s.mu - y / (1.0 - 0.0625)).abs() < 1e-12);
    }

    #[test]
    fn check_names_the_field() {
        let m = Material { thickness: -1.0, ..Material::default() };
        assert!(m.check().unwrap_err().contains("thickness"));
    }
}
