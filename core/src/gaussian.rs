//! Standard normal samples over any [`rand_core::RngCore`], cheap on a Cortex-M4F.
//!
//! Inverse-CDF sampling with Acklam's rational approximation (relative error below 1.2e-9):
//! 95 % of draws take one uniform, ten multiplies and a divide and no transcendental; only the
//! tails (p < 0.02425 on either side) need a `ln` and a `sqrt`. Box–Muller would need `ln`,
//! `sqrt` and a `sin`/`cos` pair for every two draws. One uniform per draw also keeps the RNG
//! stream position a simple function of the number of draws.

use crate::Real;
use rand_core::RngCore;

const A: [f64; 6] = [
    -3.969_683_028_665_376e1,
    2.209_460_984_245_205e2,
    -2.759_285_104_469_687e2,
    1.383_577_518_672_69e2,
    -3.066_479_806_614_716e1,
    2.506_628_277_459_239,
];
const B: [f64; 5] = [
    -5.447_609_879_822_406e1,
    1.615_858_368_580_409e2,
    -1.556_989_798_598_866e2,
    6.680_131_188_771_972e1,
    -1.328_068_155_288_572e1,
];
const C: [f64; 6] = [
    -7.784_894_002_430_293e-3,
    -3.223_964_580_411_365e-1,
    -2.400_758_277_161_838,
    -2.549_732_539_343_734,
    4.374_664_141_464_968,
    2.938_163_982_698_783,
];
const D: [f64; 4] = [
    7.784_695_709_041_462e-3,
    3.224_671_290_700_398e-1,
    2.445_134_137_142_996,
    3.754_408_661_907_416,
];
const P_LOW: f64 = 0.024_25;

/// The quantile's coefficients in one scalar type.
#[derive(Debug)]
pub struct NormalTable<T> {
    a: [T; 6],
    b: [T; 5],
    c: [T; 6],
    d: [T; 4],
    low: T,
}

macro_rules! table {
    ($t:ty) => {
        NormalTable {
            a: [
                A[0] as $t, A[1] as $t, A[2] as $t, A[3] as $t, A[4] as $t, A[5] as $t,
            ],
            b: [B[0] as $t, B[1] as $t, B[2] as $t, B[3] as $t, B[4] as $t],
            c: [
                C[0] as $t, C[1] as $t, C[2] as $t, C[3] as $t, C[4] as $t, C[5] as $t,
            ],
            d: [D[0] as $t, D[1] as $t, D[2] as $t, D[3] as $t],
            low: P_LOW as $t,
        }
    };
}

/// f32 coefficients, rounded to nearest at compile time as `Real::from_f64` rounds.
pub(crate) static TABLE_F32: NormalTable<f32> = table!(f32);
/// f64 coefficients.
pub(crate) static TABLE_F64: NormalTable<f64> = table!(f64);

/// c₀xⁿ⁻¹ + … + cₙ₋₁ by Horner's rule, written out: the board's `opt-level = "s"` keeps a
/// loop over the coefficients otherwise. The first step, 0·x + c₀, is c₀ for every finite x, so
/// these give the bits of the fold from zero.
#[inline]
fn horner6<T: Real>(c: &[T; 6], x: T) -> T {
    ((((c[0] * x + c[1]) * x + c[2]) * x + c[3]) * x + c[4]) * x + c[5]
}

#[inline]
fn horner5<T: Real>(c: &[T; 5], x: T) -> T {
    (((c[0] * x + c[1]) * x + c[2]) * x + c[3]) * x + c[4]
}

#[inline]
fn horner4<T: Real>(c: &[T; 4], x: T) -> T {
    ((c[0] * x + c[1]) * x + c[2]) * x + c[3]
}

/// The standard normal quantile of `p` in (0, 1).
#[inline]
pub fn normal_quantile<T: Real>(p: T) -> T {
    let t = T::normal_table();
    let low = t.low;
    if in_tails(t, p) {
        let tail = if p < low { p } else { T::ONE - p };
        let two = T::ONE + T::ONE;
        let q = (-two * tail.ln()).sqrt();
        let x = horner6(&t.c, q) / (horner4(&t.d, q) * q + T::ONE);
        if p < low {
            x
        } else {
            -x
        }
    } else {
        central(t, p)
    }
}

/// Whether `p` is in a tail (below `low` or above 1 − `low`), where the quantile takes a `ln`.
#[inline]
fn in_tails<T: Real>(t: &NormalTable<T>, p: T) -> bool {
    p < t.low || p > T::ONE - t.low
}

/// The quantile's central branch (p within [low, 1 − low]).
#[inline]
fn central<T: Real>(t: &NormalTable<T>, p: T) -> T {
    let q = p - T::HALF;
    let r = q * q;
    horner6(&t.a, r) * q / (horner5(&t.b, r) * r + T::ONE)
}

/// As [`normal_quantile`] at `L` probabilities, bit for bit: the central formula at every
/// lane side by side (vectors of Horner steps and divisions on the host), then the lanes in
/// the tails (5 % of draws) again one by one.
#[inline]
pub fn normal_quantiles<T: Real, const L: usize>(p: &[T; L]) -> [T; L] {
    let t = T::normal_table();
    let mut out = [T::ZERO; L];
    for (o, &p) in out.iter_mut().zip(p) {
        *o = central(t, p);
    }
    for (o, &p) in out.iter_mut().zip(p) {
        if in_tails(t, p) {
            *o = normal_quantile(p);
        }
    }
    out
}

/// A known number of standard normal draws, the same values in the same order as that many
/// [`standard_normal`] calls, made `L` at a time through [`normal_quantiles`]. Never draws
/// ahead of what was announced: the generator ends where the calls would have left it.
#[derive(Debug)]
pub struct Normals<T, const L: usize> {
    values: [T; L],
    next: usize,
    len: usize,
    left: usize,
}

impl<T: Real, const L: usize> Normals<T, L> {
    /// Ready for `total` draws.
    pub fn new(total: usize) -> Self {
        Self {
            values: [T::ZERO; L],
            next: 0,
            len: 0,
            left: total,
        }
    }

    /// The next draw (one at a time past the announced total).
    #[inline(always)]
    pub fn draw<R: RngCore + ?Sized>(&mut self, rng: &mut R) -> T {
        if self.next >= self.len {
            if self.left == 0 {
                return standard_normal(rng);
            }
            self.refill(rng);
        }
        let v = self.values.get(self.next).copied().unwrap_or(T::ZERO);
        self.next += 1;
        v
    }

    /// The next `L` draws at once, when at least `L` of the announced total are left and none
    /// of an earlier batch is pending: the values `L` calls of [`Normals::draw`] would give
    /// (`None`, drawing nothing, otherwise).
    #[inline]
    pub fn batch<R: RngCore + ?Sized>(&mut self, rng: &mut R) -> Option<[T; L]> {
        if self.next < self.len || self.left < L {
            return None;
        }
        self.refill(rng);
        self.next = self.len;
        Some(self.values)
    }

    /// The next `L` draws (fewer at the end of the total). Out of line: a call per `L` draws,
    /// and `draw` itself a load and a compare at its call sites.
    #[inline(never)]
    fn refill<R: RngCore + ?Sized>(&mut self, rng: &mut R) {
        let len = self.left.min(L);
        let mut p = [T::HALF; L];
        for p in p.iter_mut().take(len) {
            *p = T::uniform(rng);
        }
        self.values = normal_quantiles(&p);
        (self.next, self.len) = (0, len);
        self.left -= len;
    }
}

/// One draw from N(0, 1), consuming one uniform from `rng`.
#[inline]
pub fn standard_normal<T: Real, R: RngCore + ?Sized>(rng: &mut R) -> T {
    normal_quantile(T::uniform(rng))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pcg32;
    use rand_core::SeedableRng;

    /// Quantile error against known values of Φ⁻¹.
    const MAX_ERROR: f64 = 1e-8;

    #[test]
    fn quantile_matches_tabulated_values() {
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.841_344_746_068_542_9, 1.0),
            (0.001, -3.090_232_306_167_813),
            (1e-6, -4.753_424_308_822_899),
            (0.99, 2.326_347_874_040_841),
        ] {
            let got: f64 = normal_quantile(p);
            assert!(
                (got - z).abs() < MAX_ERROR * z.abs().max(1.0),
                "p {p}: {got} vs {z}"
            );
        }
    }

    #[test]
    fn moments_of_many_draws() {
        // 200,000 draws: mean within 5 standard errors (0.0022·5), variance within 2 %, and
        // fourth moment near 3 (a Gaussian's kurtosis).
        let mut rng = Pcg32::seed_from_u64(42);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z: f64 = standard_normal(&mut rng);
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
        }
        let n = f64::from(n);
        assert!((s1 / n).abs() < 0.011);
        assert!((s2 / n - 1.0).abs() < 0.02);
        assert!((s4 / n - 3.0).abs() < 0.1);
    }

    #[test]
    fn f32_draws_are_finite_for_extreme_words() {
        struct Fixed(u32);
        impl RngCore for Fixed {
            fn next_u32(&mut self) -> u32 {
                self.0
            }
            fn next_u64(&mut self) -> u64 {
                u64::from(self.0)
            }
            fn fill_bytes(&mut self, _: &mut [u8]) {}
        }
        for w in [0, u32::MAX] {
            let z: f32 = standard_normal(&mut Fixed(w));
            assert!(z.is_finite() && z.abs() < 7.0, "{z}");
        }
    }

    #[test]
    fn batched_draws_equal_one_at_a_time_and_leave_the_generator_alike() {
        use crate::Pcg32;
        use rand_core::SeedableRng;
        for total in [0usize, 1, 15, 16, 17, 100, 1000] {
            let (mut a, mut b) = (Pcg32::seed_from_u64(7), Pcg32::seed_from_u64(7));
            let mut batch = Normals::<f32, 16>::new(total);
            for i in 0..total {
                let one: f32 = standard_normal(&mut a);
                assert_eq!(
                    batch.draw(&mut b).to_bits(),
                    one.to_bits(),
                    "draw {i} of {total}"
                );
            }
            assert_eq!(a.next_u64(), b.next_u64(), "generator after {total}");
            // Past the total: still the same stream.
            let one: f32 = standard_normal(&mut a);
            assert_eq!(batch.draw(&mut b).to_bits(), one.to_bits());
        }
        // Whole batches, mixed with single draws, give the same stream, and none is taken
        // while single draws of a batch are pending or fewer than a batch are left.
        for total in [0usize, 15, 16, 40, 100] {
            let (mut a, mut b) = (Pcg32::seed_from_u64(9), Pcg32::seed_from_u64(9));
            let mut normals = Normals::<f32, 16>::new(total);
            let mut taken = 0;
            while taken < total {
                // A batch at the start of each 48 draws, single draws after it.
                let got = if taken % 48 == 0 {
                    normals.batch(&mut b)
                } else {
                    None
                };
                let values: std::vec::Vec<f32> = match got {
                    Some(z) => z.to_vec(),
                    None => std::vec![normals.draw(&mut b)],
                };
                assert!(
                    got.is_none() || total - taken >= 16,
                    "a batch past the total"
                );
                for v in values {
                    let one: f32 = standard_normal(&mut a);
                    assert_eq!(v.to_bits(), one.to_bits(), "draw {taken} of {total}");
                    taken += 1;
                }
                if taken % 48 == 1 {
                    // A single draw opened a batch: the next one must not skip its rest.
                    assert!(
                        normals.batch(&mut b).is_none(),
                        "a batch over pending draws"
                    );
                }
            }
            assert_eq!(a.next_u64(), b.next_u64(), "generator after {total}");
        }
        // The tails too: every lane's quantile is the scalar one's.
        let p: [f64; 8] = [1e-12, 0.01, 0.02425, 0.3, 0.5, 0.97575, 0.99, 1.0 - 1e-12];
        for (q, &p) in normal_quantiles(&p).iter().zip(&p) {
            assert_eq!(q.to_bits(), normal_quantile(p).to_bits(), "{p}");
        }
    }
}
