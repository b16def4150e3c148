//! Influence kernels `w(x)` of the growing tools (§4.1 radius of influence, §4.2 `w(x)`, §4.3 brushes).
//!
//! A kernel maps the normalised distance `s = d / r` (distance over radius) to a weight in `[0, 1]`, with
//! `w(0) = 1` and `w(s) = 0` for `s ≥ 1`. The weight modulates growth in log space (`𝒟_P = 𝒟^w`, see
//! [`crate::growth`]), so `w = 0` means no growth.

use serde::{Deserialize, Serialize};

/// Shape of an influence kernel (conventions in the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// `w(s) = 1` for `s < 1`: a hard-edged disk.
    Constant,
    /// `w(s) = 1 − 3s² + 2s³`: smooth (zero slope) at the centre and at the rim. The default.
    #[default]
    Smoothstep,
    /// A truncated Gaussian shifted to vanish at the rim, `w(s) = (e^{−s²/2σ²} − e^{−1/2σ²}) / (1 − e^{−1/2σ²})`
    /// with `σ = 0.4`: peaked, with a long soft tail.
    Gaussian,
}

const SIGMA: f64 = 0.4;

impl Kernel {
    /// `w(s)` at normalised distance `s = d / r` (`s ≥ 0`); 0 for `s ≥ 1` and for NaN.
    #[inline]
    pub fn weight(self, s: f64) -> f64 {
        if !(s < 1.0) {
            return 0.0;
        }
        let s = s.max(0.0);
        match self {
            Kernel::Constant => 1.0,
            Kernel::Smoothstep => 1.0 - s * s * (3.0 - 2.0 * s),
            Kernel::Gaussian => {
                let tail = (-0.5 / (SIGMA * SIGMA)).exp();
                ((-0.5 * s * s / (SIGMA * SIGMA)).exp() - tail) / (1.0 - tail)
            }
        }
    }

    /// `∫₀¹ w(s) ds`, so that `∫₀^r w(x/r) dx = r · integral()` (the effective radius of §4.2's normalisation).
    pub fn integral(self) -> f64 {
        match self {
            Kernel::Constant => 1.0,
            Kernel::Smoothstep => 0.5,
            Kernel::Gaussian => {
                // Composite Simpson on 2000 intervals: exact to ~1e-14 for this smooth integrand.
                let n = 2000;
                let h = 1.0 / n as f64;
                let mut sum = self.weight(0.0) + self.weight(1.0 - 1e-300);
                for i in 1..n {
                    sum += if i % 2 == 1 { 4.0 } else { 2.0 } * self.weight(i as f64 * h);
                }
                sum * h / 3.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_are_one_at_the_centre_and_zero_outside() {
        for k in [Kernel::Constant, Kernel::Smoothstep, Kernel::Gaussian] {
            assert_eq!(k.weight(0.0), 1.0);
            assert_eq!(k.weight(1.0), 0.0);
            assert_eq!(k.weight(2.0), 0.0);
            assert_eq!(k.weight(f64::NAN), 0.0);
            let mut last = 1.0;
            for i in 0..100 {
                let w = k.weight(i as f64 / 100.0);
                assert!(w <= last + 1e-15 && (0.0..=1.0).contains(&w), "{k:?} not monotone at {i}");
                last = w;
            }
        }
    }

    #[test]
    fn kernel_integrals_match_a_fine_riemann_sum() {
        for k in [Kernel::Constant, Kernel::Smoothstep, Kernel::Gaussian] {
            let n = 200_000;
            let riemann: f64 = (0..n).map(|i| k.weight((i as f64 + 0.5) / n as f64)).sum::<f64>() / n as f64;
            assert!((riemann - k.integral()).abs() < 1e-8, "{k:?}: {riemann} vs {}", k.integral());
        }
    }
}
