//! The scalar type the filter runs in: `f32` on the board, `f32` or `f64` on the host.

use core::{
    fmt::Debug,
    ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign},
};
use serde::{de::DeserializeOwned, Serialize};

/// A floating-point scalar. Implemented for `f32` and `f64` only.
///
/// Every transcendental goes through `libm` so that the host and the board compute the same bits
/// (STYLE.md §6): `f32::exp` from `std` may use another backend. The one exception,
/// [`Real::exp_basis`] for `f32`, is our own code in plain `+ − ×`, which gives the same bits
/// everywhere as well.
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
    /// The largest finite value.
    const MAX: Self;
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
    /// `e^self` for the basis functions' recurrence ([`crate::Prepared`]), which calls it twice
    /// per evaluation. `f64`: libm's `exp`. `f32`: our own, branch-free and in plain `+ − ×`
    /// (so the host and the board compute the same bits, as with libm), cheaper than libm's
    /// `expf` on both: at most 1 ulp from the correctly rounded value and monotone on
    /// [−87.33, 88]; below, a subnormal within 1 ulp down to −87.68, then 0; above 88, e^88
    /// (never ∞).
    fn exp_basis(self) -> Self;
    /// Natural logarithm through libm.
    fn ln(self) -> Self;
    /// Square root (IEEE-754 correctly rounded on every target).
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The nearest whole number as an index up to `last`: negative values and NaN give 0,
    /// values past `last` give `last`. (Through a saturating `i32`, which runs in vector lanes:
    /// a `usize` conversion does not on x86.)
    fn round_index(self, last: u16) -> usize;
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
/// board (they and the loads fit the registers, where eight spilled), one maximum on the host
/// that its vectoriser splits into vectors. The maximum of integers is the same in any order.
macro_rules! abs_max {
    ($t:ty, $u:ty) => {
        #[cfg(not(target_arch = "arm"))]
        fn abs_max(values: &[$t]) -> $t {
            const MAGNITUDE: $u = <$u>::MAX >> 1;
            // One integer maximum over the values, which the loop vectoriser takes whole
            // vectors at a time. Sixteen lanes of it written out (one block of 16 values a
            // round) it had taken as sixteen maxima, each a gather per round: 2.6 % of the ur5
            // step for the gain's 474 values.
            <$t>::from_bits(
                values
                    .iter()
                    .fold(0, |acc: $u, &v| acc.max(v.to_bits() & MAGNITUDE)),
            )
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
    const MAX: Self = f32::MAX;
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
    fn exp_basis(self) -> Self {
        exp_f32(self)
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
    fn round_index(self, last: u16) -> usize {
        // `as` saturates and maps NaN to 0; a negative sum truncates to a value ≤ 0.
        ((self + 0.5) as i32).max(0).min(i32::from(last)) as usize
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
    const MAX: Self = f64::MAX;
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
    fn exp_basis(self) -> Self {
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
    fn round_index(self, last: u16) -> usize {
        ((self + 0.5) as i32).max(0).min(i32::from(last)) as usize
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

/// [`Real::exp_basis`] for `f32`: with k the integer nearest x·log₂e, e^x = 2^k·e^r where
/// r = x − k·ln 2, |r| ≤ ln 2/2 (a hair more where x·log₂e rounds across a half).
#[inline]
fn exp_f32(x: f32) -> f32 {
    // Adding 1.5·2^23 rounds t to an integer (to nearest) held in the low mantissa bits:
    // bits(t + SHIFT) = bits(SHIFT) + k for |t| < 2^22. No float-to-int conversion, whose
    // saturation costs compares on x86-64.
    const SHIFT: f32 = 12_582_912.0;
    // ln 2 to 16 bits after the point (15 significant: k·LN2_HI is exact for |k| < 2^9), and
    // the rest (Cody–Waite).
    const LN2_HI: f32 = 45_426.0 / 65_536.0;
    const LN2_LO: f32 = (core::f64::consts::LN_2 - 45_426.0 / 65_536.0) as f32;
    // Minimax for e^r on |r| ≤ 0.3466 with 1 + r fixed, fitted to the error in ulps (twice
    // the weight for r < 0, where the result's ulp is half as large): 0.04 ulp before
    // rounding. Degree 5 cannot do better than 1.05 ulp, 2.3 after rounding.
    const P2: f32 = 0.499_999_9;
    const P3: f32 = 0.166_665_2;
    const P4: f32 = 0.041_669_086;
    const P5: f32 = 0.008_368_853;
    const P6: f32 = 0.001_378_039_4;
    let shifted = x * core::f32::consts::LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    // x − k·LN2_HI is exact (Sterbenz: the two are within a factor 2 of each other, or k = 0).
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Estrin's scheme: its longest chain is 4 multiply-adds and an add, not Horner's 6
    // multiply-adds (the latency that bounds the basis on the host), and on the board it is 9
    // instructions, not 12 (Horner copies each constant into the register a
    // multiply-accumulate overwrites). Adding the 1 last keeps the rounding error under 1 ulp.
    let r2 = r * r;
    let p = 1.0 + (r + r2 * ((P2 + r * P3) + r2 * ((P4 + r * P5) + r2 * P6)));
    // 2^k from k + 127 in the exponent field: the shift by 23 also drops bits(SHIFT)'s own
    // exponent and high mantissa bits, leaving (k + 127) mod 2^9, which is k + 127 for
    // x ∈ [−88, 88]; from −87.68 down k = −127 and 2^k is +0.
    let two_k = f32::from_bits(shifted.to_bits().wrapping_add(127) << 23);
    let y = p * two_k;
    // Outside [−88, 88] k leaves the exponent field (and past |t| ≥ 2^22 the shift fails):
    // 0 below, e^88 above. Selected last, off the dependency chain a clamp of x would join.
    let y = if x < -88.0 { 0.0 } else { y };
    if x > 88.0 {
        1.651_636_3e38
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest distance in ulps of [`Real::exp_basis`] (f32) from the correctly rounded e^x
    /// (libm's f64 `exp` rounded), subnormal results included: what an exhaustive sweep of
    /// [−87.68, 88] measured (`exp_basis_is_within_an_ulp_everywhere`).
    const EXP_BASIS_MAX_ULPS: u32 = 1;

    /// Asserts `exp_f32(x)` within [`EXP_BASIS_MAX_ULPS`] of e^x, and returns it.
    fn checked_exp(x: f32) -> f32 {
        let got = exp_f32(x);
        let want = libm::exp(f64::from(x)) as f32;
        let ulps = got.to_bits().abs_diff(want.to_bits());
        assert!(
            ulps <= EXP_BASIS_MAX_ULPS,
            "exp({x:e}) = {got:e}, not {want:e}: {ulps} ulps"
        );
        got
    }

    #[test]
    fn exp_basis_is_within_an_ulp_and_falls_with_the_argument() {
        // Every 2^−12 (exact in f32) over [−87, 0]: falling from step to step.
        let mut last = checked_exp(0.0);
        for i in 1..=87 * 4096 {
            let y = checked_exp(-(i as f32) / 4096.0);
            assert!(
                y < last,
                "exp(-{i}/4096) = {y:e} not below the previous {last:e}"
            );
            last = y;
        }
        // Around every switch of k, (k + ½)·ln 2: the next floats along, falling (rising past 0)
        // where the reduction changes sides.
        for k in -126i32..=126 {
            let mid = ((f64::from(k) + 0.5) * core::f64::consts::LN_2) as f32;
            let mut last = checked_exp(f32::from_bits(mid.to_bits() - 8));
            for d in -7..=8 {
                let y = checked_exp(f32::from_bits(mid.to_bits().wrapping_add_signed(d)));
                let wrong_way = if mid < 0.0 { y > last } else { y < last };
                assert!(!wrong_way, "k {k}, {d}: {y:e} after {last:e}");
                last = y;
            }
        }
        // The smallest arguments, both signs, the positive side, and subnormal results.
        for x in [
            1e-30, -1e-30, -0.0, 1e-7, -1e-7, 0.5, 1.0, 10.0, 44.0, 87.0, 88.0,
        ] {
            checked_exp(x);
        }
        for x in [-87.34, -87.4, -87.5, -87.6, -87.683] {
            assert!(checked_exp(x) > 0.0, "{x}");
        }
        // Below −87.68 (e^x < 0.71·2^−126) 0, never garbage; above 88 e^88, never ∞.
        for x in [-87.684, -88.5, -100.0, f32::MIN, f32::NEG_INFINITY] {
            assert_eq!(exp_f32(x).to_bits(), 0, "{x}");
        }
        for x in [88.5, 1e30, f32::MAX, f32::INFINITY] {
            assert_eq!(exp_f32(x), exp_f32(88.0), "{x}");
        }
    }

    /// Every f32 in [−87.68, 88], ~2.2·10⁹ arguments, in order: within
    /// [`EXP_BASIS_MAX_ULPS`] and monotone. About a minute in a release build (`cargo test
    /// --release -p tandem-core -- --ignored`).
    #[test]
    #[ignore]
    fn exp_basis_is_within_an_ulp_everywhere() {
        // From −0 down, then from +0 up: e^x falls, then rises.
        let down = (0x8000_0000..=(-87.683_12f32).to_bits()).map(|b| (b, true));
        let up = (0..=88.0f32.to_bits()).map(|b| (b, false));
        let mut last = f32::NAN;
        for (bits, falling) in down.chain(up) {
            let y = checked_exp(f32::from_bits(bits));
            let wrong_way = if falling { y > last } else { y < last };
            assert!(
                !wrong_way,
                "{:e}: {y:e} after {last:e}",
                f32::from_bits(bits)
            );
            last = y;
        }
    }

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
