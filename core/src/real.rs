//! The scalar type the filter runs in: `f32` on the board, `f32` or `f64` on the host.

use core::{
    fmt::Debug,
    ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign},
};
use serde::{de::DeserializeOwned, Serialize};

/// A floating-point scalar. Implemented for `f32` and `f64` only.
///
/// Every transcendental goes through `libm` so that the host and the board compute the same bits
/// (STYLE.md §6): `f32::exp` from `std` may use another backend.
pub trait Real:
    Copy
    + Default
    + Debug
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + nalgebra::Scalar
    + Serialize
    + DeserializeOwned
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 0.5.
    const HALF: Self;
    /// Largest magnitude the filter lets a state entry reach: an update that could pass it is
    /// refused as [`crate::Error::Overflow`]. Far below `MAX` because the output pass squares
    /// products of two state-derived values (ξ^J* = L ξ^T) and sums them over the ensemble:
    /// (64·LIMIT)²·16·LIMIT²·E must stay finite. 1e6 (f32) is far beyond any weight in metres
    /// or radians.
    const LIMIT: Self;
    /// Machine epsilon: the gap between 1 and the next larger value.
    const EPSILON: Self;
    /// Whether `v` is finite and below [`Real::LIMIT`] in magnitude: what a state entry must
    /// be (NaN is not).
    fn within_limit(v: Self) -> bool {
        v.abs() < Self::LIMIT
    }
    /// The scalar tag written in a model file: 4 for `f32`, 8 for `f64`.
    const TAG: u8;
    /// Size in bytes.
    const BYTES: usize;
    /// Conversion from `f64`, rounding to nearest.
    fn from_f64(x: f64) -> Self;
    /// Conversion to `f64` (exact).
    fn to_f64(self) -> f64;
    /// `e^self` through libm.
    fn exp(self) -> Self;
    /// Natural logarithm through libm.
    fn ln(self) -> Self;
    /// Square root (IEEE-754 correctly rounded on every target).
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The nearest whole number as an index: negative values and NaN give 0, values past
    /// `usize::MAX` saturate.
    fn round_index(self) -> usize;
    /// A uniform sample in the open interval (0, 1) from the RNG's next word(s).
    fn uniform<R: rand_core::RngCore + ?Sized>(rng: &mut R) -> Self;
    /// Little-endian decoding from exactly [`Real::BYTES`] bytes; `None` for another length.
    fn from_le(bytes: &[u8]) -> Option<Self>;
    /// Little-endian encoding into exactly [`Real::BYTES`] bytes; `false` for another length.
    fn write_le(self, out: &mut [u8]) -> bool;

    /// The larger of two values (the first if either is NaN).
    #[inline]
    fn max_of(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
    /// The smaller of two values (the first if either is NaN).
    #[inline]
    fn min_of(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }
    /// `self` clamped to `[lo, hi]`.
    #[inline]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.max_of(lo).min_of(hi)
    }
    /// Conversion from a count (exact below 2^24 for f32, 2^53 for f64). Native on both: on
    /// the board a round trip through f64 would be two soft-float calls.
    fn from_usize(n: usize) -> Self;
    /// The coefficients of the normal quantile in this type, converted at compile time (the
    /// board has no f64 unit: converting them at every draw cost 6 % of a step).
    fn normal_table() -> &'static crate::gaussian::NormalTable<Self>;
    /// The largest |v| over `values` (0 for none), NaN if any value is NaN. Compared as the
    /// bits with the sign cleared, which order like |v| and put NaN above ∞: an integer compare
    /// per value instead of a float compare, a status read and a branch on the board.
    fn abs_max(values: &[Self]) -> Self;
}

/// [`Real::abs_max`] for a float type `$t` whose bits are `$u`: four independent lanes on the
/// board (they and the loads fit the registers, where eight spilled), sixteen on the host (its
/// widest vectors). The maximum of integers is the same in any order.
macro_rules! abs_max {
    ($t:ty, $u:ty) => {
        #[cfg(not(target_arch = "arm"))]
        fn abs_max(values: &[$t]) -> $t {
            const MAGNITUDE: $u = <$u>::MAX >> 1;
            let mut lanes: [$u; 16] = [0; 16];
            let chunks = values.chunks_exact(16);
            let tail = chunks
                .remainder()
                .iter()
                .fold(0, |acc: $u, &v| acc.max(v.to_bits() & MAGNITUDE));
            for chunk in chunks {
                for (l, &v) in lanes.iter_mut().zip(chunk) {
                    *l = (*l).max(v.to_bits() & MAGNITUDE);
                }
            }
            <$t>::from_bits(lanes.iter().fold(tail, |acc, &l| acc.max(l)))
        }
        #[cfg(target_arch = "arm")]
        fn abs_max(values: &[$t]) -> $t {
            const MAGNITUDE: $u = <$u>::MAX >> 1;
            let m = |v: $t| v.to_bits() & MAGNITUDE;
            let (mut l0, mut l1, mut l2, mut l3) = (0, 0, 0, 0);
            let chunks = values.chunks_exact(4);
            let rest = chunks.remainder();
            for chunk in chunks {
                if let &[a, b, c, d] = chunk {
                    l0 = l0.max(m(a));
                    l1 = l1.max(m(b));
                    l2 = l2.max(m(c));
                    l3 = l3.max(m(d));
                }
            }
            let tail = rest.iter().fold(0, |acc: $u, &v| acc.max(m(v)));
            <$t>::from_bits(tail.max(l0).max(l1).max(l2).max(l3))
        }
    };
}

impl Real for f32 {
    abs_max!(f32, u32);
    #[inline]
    fn from_usize(n: usize) -> Self {
        n as f32
    }
    #[inline]
    fn normal_table() -> &'static crate::gaussian::NormalTable<Self> {
        &crate::gaussian::TABLE_F32
    }
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const LIMIT: Self = 1.0e6;
    const EPSILON: Self = f32::EPSILON;
    const TAG: u8 = 4;
    const BYTES: usize = 4;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::expf(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::logf(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn round_index(self) -> usize {
        // `as` saturates and maps NaN to 0.
        (self + 0.5) as usize
    }
    #[inline]
    fn uniform<R: rand_core::RngCore + ?Sized>(rng: &mut R) -> Self {
        // 23 random bits, offset by half a step: k + 0.5 is exact in f32 for k < 2^23, so the
        // value is never 0 and never rounds up to 1.
        ((rng.next_u32() >> 9) as f32 + 0.5) * (1.0 / 8_388_608.0)
    }
    #[inline]
    fn from_le(bytes: &[u8]) -> Option<Self> {
        bytes.try_into().ok().map(f32::from_le_bytes)
    }
    #[inline]
    fn write_le(self, out: &mut [u8]) -> bool {
        match <&mut [u8; 4]>::try_from(out) {
            Ok(o) => {
                *o = self.to_le_bytes();
                true
            }
            Err(_) => false,
        }
    }
}

impl Real for f64 {
    abs_max!(f64, u64);
    #[inline]
    fn from_usize(n: usize) -> Self {
        n as f64
    }
    #[inline]
    fn normal_table() -> &'static crate::gaussian::NormalTable<Self> {
        &crate::gaussian::TABLE_F64
    }
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const LIMIT: Self = 1.0e60;
    const EPSILON: Self = f64::EPSILON;
    const TAG: u8 = 8;
    const BYTES: usize = 8;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::log(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn round_index(self) -> usize {
        (self + 0.5) as usize
    }
    #[inline]
    fn uniform<R: rand_core::RngCore + ?Sized>(rng: &mut R) -> Self {
        ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0)
    }
    #[inline]
    fn from_le(bytes: &[u8]) -> Option<Self> {
        bytes.try_into().ok().map(f64::from_le_bytes)
    }
    #[inline]
    fn write_le(self, out: &mut [u8]) -> bool {
        match <&mut [u8; 8]>::try_from(out) {
            Ok(o) => {
                *o = self.to_le_bytes();
                true
            }
            Err(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abs_max_gives_the_bits_of_one_running_maximum_and_nan_for_any_nan() {
        let values: [f32; 41] = core::array::from_fn(|i| {
            let v = (i as f32 * 0.37 - 3.1) * if i % 3 == 0 { -1.0 } else { 1.0 };
            if i == 17 {
                f32::NEG_INFINITY
            } else {
                v
            }
        });
        for len in 0..=values.len() {
            let v = &values[..len];
            let one = v.iter().fold(0.0f32, |acc, x| acc.max_of(x.abs()));
            assert_eq!(f32::abs_max(v).to_bits(), one.to_bits(), "len {len}");
            let as_f64: std::vec::Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
            assert_eq!(f64::abs_max(&as_f64), f64::from(one), "len {len}");
            for at in 0..len {
                let mut w = v.to_vec();
                w[at] = -f32::NAN;
                assert!(f32::abs_max(&w).is_nan(), "NaN at {at} of {len}");
            }
        }
    }
}
