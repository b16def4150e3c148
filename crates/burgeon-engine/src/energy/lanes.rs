//! One kernel, one face or four: the scalar type the face kernels of [`EnergyModel::evaluate`] are written in.
//!
//! The membrane and bending face kernels are generic over [`Real`], implemented by `f64` (one face) and by
//! [`F4`] (four faces side by side, one per lane). `F4`'s operations are plain loops over its four lanes; run
//! inside [`pulp`]'s dispatch, which compiles them for the instruction set found at run time (AVX2 on x86-64 where
//! the CPU has it), the compiler turns each loop into one vector instruction.
//!
//! **The same bits as one face at a time.** Every lane does exactly the IEEE operations of the scalar kernel, in
//! the same order (Rust never fuses a multiply and an add on its own, so no FMA appears either). Branches are
//! written as [`Real::select`] of both sides, each computed as the scalar branch computes it. The callers add the
//! lanes' results into their sums in face order. So [`EnergyModel::evaluate`] gives the same bits whether a face
//! ran in a lane or alone, on any CPU (pinned by `lanes_give_the_bits_of_one_face_at_a_time`).
//!
//! [`EnergyModel::evaluate`]: super::EnergyModel::evaluate

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A number the face kernels compute with: `f64`, or [`F4`] for four faces at once.
pub(crate) trait Real:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// The result of a comparison, one flag per lane.
    type Mask: Copy;
    /// `v` in every lane.
    fn splat(v: f64) -> Self;
    /// Square root, lane by lane (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// `self < o`, lane by lane (false where either is NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// Lane-wise `a || b`.
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise `a && b`.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Whether every lane of `m` is set.
    fn all(m: Self::Mask) -> bool;
    /// `a` where `m` is set, else `b`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }

    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }

    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a || b
    }

    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a && b
    }

    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }

    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
}

/// Four `f64` lanes, one face each.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct F4(pub(crate) [f64; 4]);

/// Number of lanes of [`F4`].
pub(crate) const LANES: usize = 4;

impl F4 {
    /// The lanes `f(0), …, f(3)`.
    #[inline(always)]
    pub(crate) fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(std::array::from_fn(f))
    }

    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self([f(self.0[0], o.0[0]), f(self.0[1], o.0[1]), f(self.0[2], o.0[2]), f(self.0[3], o.0[3])])
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                self.map2(o, |a, b| a $op b)
            }
        }
        impl $atr for F4 {
            #[inline(always)]
            fn $af(&mut self, o: F4) {
                *self = self.map2(o, |a, b| a $op b);
            }
        }
    };
}

lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);
lane_op!(Div, div, DivAssign, div_assign, /);

use std::ops::{DivAssign, MulAssign};

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        Self(self.0.map(|a| -a))
    }
}

impl Real for F4 {
    type Mask = [bool; LANES];

    #[inline(always)]
    fn splat(v: f64) -> Self {
        Self([v; LANES])
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(self.0.map(f64::sqrt))
    }

    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        std::array::from_fn(|l| self.0[l] < o.0[l])
    }

    #[inline(always)]
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        std::array::from_fn(|l| a[l] | b[l])
    }

    #[inline(always)]
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask {
        std::array::from_fn(|l| a[l] & b[l])
    }

    #[inline(always)]
    fn all(m: Self::Mask) -> bool {
        m[0] & m[1] & m[2] & m[3]
    }

    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|l| if m[l] { a.0[l] } else { b.0[l] }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lane_computes_what_one_f64_computes() {
        let a = F4([1.5, -2.0, 0.0, f64::NAN]);
        let b = F4([0.25, 3.0, -0.0, 1.0]);
        // The same bits, except that a NaN's sign and payload are left unspecified by Rust (a NaN folded at compile
        // time need not match one computed at run time): any NaN matches any NaN.
        let same = |v: F4, l: usize, w: f64| {
            let u = v.0[l];
            assert!(u.to_bits() == w.to_bits() || (u.is_nan() && w.is_nan()), "lane {l}: {u} against {w}");
        };
        for (l, (&x, &y)) in a.0.iter().zip(&b.0).enumerate() {
            same(a + b, l, x + y);
            same(a - b, l, x - y);
            same(a * b, l, x * y);
            same(a / b, l, x / y);
            same(-a, l, -x);
            same(Real::sqrt(b), l, y.sqrt());
            assert_eq!(F4::lt(a, b)[l], x < y);
            same(F4::select(F4::lt(a, b), a, b), l, f64::select(x < y, x, y));
        }
        assert!(F4::all([true; 4]) && !F4::all([true, true, false, true]));
        assert_eq!(F4::or([true, false, false, true], [false, false, true, true]), [true, false, true, true]);
        assert_eq!(F4::and([true, false, false, true], [false, false, true, true]), [false, false, false, true]);
    }
}
