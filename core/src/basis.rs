//! Gaussian basis functions over the phase (eq. 1).

use crate::{Error, Real};
use serde::{Deserialize, Serialize};

/// Most basis functions one space may have.
pub const MAX_BASIS: usize = 64;

/// A space's basis: `count` Gaussians φ_b(δ) = exp(−(δ − c_b)² / (2h)) with centres c_b evenly
/// spaced on `[start, end]` and width (variance) h = `width`.
///
/// The paper puts the centres on [0, 1] (`start` 0, `end` 1); intprim uses [0, 1.01]. With
/// `normalized`, each value is divided by the sum over the basis (φ_b / Σφ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Basis<T> {
    /// Number of basis functions B, 1 ..= [`MAX_BASIS`].
    pub count: u16,
    /// The Gaussians' variance h in phase units squared (the paper's "scale"), > 0.
    pub width: T,
    /// Centre of the first function.
    pub start: T,
    /// Centre of the last function.
    pub end: T,
    /// Divide by the sum over the basis.
    pub normalized: bool,
}

impl<T: Real> Basis<T> {
    /// `count` unnormalised Gaussians of variance `width` with centres on [0, 1].
    pub fn new(count: u16, width: T) -> Self {
        Self {
            count,
            width,
            start: T::ZERO,
            end: T::ONE,
            normalized: false,
        }
    }

    /// The same basis in another scalar (width and centres rounded to it).
    pub fn cast<U: Real>(&self) -> Basis<U> {
        let c = |v: T| U::from_f64(v.to_f64());
        Basis {
            count: self.count,
            width: c(self.width),
            start: c(self.start),
            end: c(self.end),
            normalized: self.normalized,
        }
    }

    /// Checks the count and the width.
    ///
    /// # Errors
    /// [`Error::Layout`] for a count of 0 or above [`MAX_BASIS`], a width that is not finite and
    /// positive, non-finite centres, or constants of the evaluation that are not finite in `T`:
    /// 1/h, the centre spacing Δc, Δc²/h (a width of 1e-40 or centres ±3e38 in f32).
    pub fn validate(&self) -> Result<(), Error> {
        let count_ok = self.count >= 1 && usize::from(self.count) <= MAX_BASIS;
        let width_ok = self.width.is_finite() && self.width > T::ZERO;
        let prepared = self.prepare();
        let constants_ok = [prepared.step, prepared.inv_h, prepared.half_step_sq]
            .iter()
            .all(|v| v.is_finite());
        let centres_ok = self.start.is_finite() && self.end.is_finite();
        if count_ok && width_ok && centres_ok && constants_ok {
            Ok(())
        } else {
            Err(Error::Layout)
        }
    }

    /// Centre c_b; a single function sits at `start`.
    #[inline]
    pub fn centre(&self, b: usize) -> T {
        if self.count <= 1 {
            return self.start;
        }
        let step = (self.end - self.start) / T::from_usize(usize::from(self.count) - 1);
        self.start + step * T::from_usize(b)
    }

    /// Writes φ_b(phase) for b in 0..count into `out` (which should hold `count` values; extra
    /// entries are left alone, missing ones skipped).
    ///
    /// With evenly spaced centres, neighbouring values differ by a ratio that itself changes by
    /// a constant factor: φ_{b+1} = φ_b·r_b, r_{b+1} = r_b·q with q = exp(−Δc²/h). Starting at
    /// the centre nearest the phase and walking outwards needs two `exp` calls per evaluation
    /// ([`Real::exp_basis`]: the value there and the first ratio upwards; the first ratio
    /// downwards is q over it) instead of one per function (13 for the observed space of
    /// `ur5`), and stays exact to a few ulp per step: every factor is ≤ 1, so nothing
    /// overflows, and a value that underflows to 0 is followed only by smaller ones.
    #[inline]
    pub fn eval(&self, phase: T, out: &mut [T]) {
        self.prepare().eval(phase, out);
    }

    /// The constants of [`Basis::eval`] computed once: what a filter keeps per space so that
    /// a step spends one division and two `exp` calls per evaluation.
    pub fn prepare(&self) -> Prepared<T> {
        let count = usize::from(self.count);
        let step = if count > 1 {
            (self.end - self.start) / T::from_usize(count - 1)
        } else {
            T::ZERO
        };
        let inv_h = T::ONE / self.width;
        Prepared {
            basis: *self,
            step,
            inv_h,
            q: (-step * step * inv_h).exp_basis(),
            half_step_sq: T::HALF * step * step * inv_h,
        }
    }

    /// [`Basis::eval`] by one `exp` per function: the reference the recurrence is tested
    /// against.
    pub fn eval_direct(&self, phase: T, out: &mut [T]) {
        let scale = -T::HALF / self.width;
        let mut sum = T::ZERO;
        for (b, o) in out.iter_mut().take(usize::from(self.count)).enumerate() {
            let u = phase - self.centre(b);
            *o = (scale * u * u).exp();
            sum += *o;
        }
        if self.normalized {
            normalise(out, sum, usize::from(self.count));
        }
    }

    /// Writes φ_b(phase) into `out` and dφ_b/dδ into `deriv`.
    pub fn eval_with_derivative(&self, phase: T, out: &mut [T], deriv: &mut [T]) {
        let count = usize::from(self.count);
        let inv_width = T::ONE / self.width;
        let (mut sum, mut dsum) = (T::ZERO, T::ZERO);
        for (b, (o, d)) in out.iter_mut().zip(deriv.iter_mut()).take(count).enumerate() {
            let u = phase - self.centre(b);
            *o = (-T::HALF * inv_width * u * u).exp();
            *d = -*o * u * inv_width;
            sum += *o;
            dsum += *d;
        }
        if self.normalized && sum > T::ZERO {
            // d(φ/Σφ) = (dφ − φ dΣφ/Σφ) / Σφ; the values scaled exactly as `eval` scales them.
            let inv = T::ONE / sum;
            for (o, d) in out.iter_mut().zip(deriv.iter_mut()).take(count) {
                *d = (*d - *o * dsum * inv) * inv;
                *o *= inv;
            }
        } else if self.normalized {
            out.iter_mut()
                .chain(deriv.iter_mut())
                .for_each(|v| *v = T::ZERO);
        }
    }
}

/// A basis with the constants of its recurrence (see [`Basis::eval`]) computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prepared<T> {
    basis: Basis<T>,
    step: T,
    inv_h: T,
    q: T,
    half_step_sq: T,
}

impl<T: Real> Prepared<T> {
    /// The basis.
    pub fn basis(&self) -> &Basis<T> {
        &self.basis
    }

    /// The centre nearest `phase` among the first `count` (≥ 1), and the phase's offset u from
    /// it. The walk from there is exact while |u| ≤ Δc ([`Prepared::walkable`]).
    #[inline]
    fn nearest(&self, phase: T, count: usize) -> (usize, T) {
        let (start, step) = (self.basis.start, self.step);
        let k = if step > T::ZERO {
            ((phase - start) / step).round_index(count.saturating_sub(1).min(MAX_BASIS) as u16)
        } else {
            0
        };
        (k, phase - (start + step * T::from_usize(k)))
    }

    /// Whether the walk from the nearest centre serves offset `u` (else one `exp` per function).
    #[inline]
    fn walkable(&self, u: T) -> bool {
        u.abs() <= self.step
    }

    /// The walk's starts at offset `u`: the value at the nearest centre and the first ratios
    /// upwards and downwards.
    #[inline]
    fn starts(&self, u: T) -> (T, T, T) {
        let inv_h = self.inv_h;
        let peak = (-T::HALF * u * u * inv_h).exp_basis();
        // (u − Δc/2)·Δc/h: ≤ 0 up to rounding while the nearest centre is the phase's own, up to
        // Δc²/(2h) past the last centre (u up to Δc), where only q / up is used. exp_basis is
        // exact to an ulp up to 88 and gives e^88 beyond, where Δc²/h > 176 makes q 0 anyway.
        let up = (u * self.step * inv_h - self.half_step_sq).exp_basis();
        let down = if up > T::ZERO { self.q / up } else { T::ZERO };
        (peak, up, down)
    }

    /// As [`Basis::eval`], bit for bit.
    #[inline]
    pub fn eval(&self, phase: T, out: &mut [T]) {
        let b = &self.basis;
        let count = usize::from(b.count).min(out.len());
        let (nearest, u) = self.nearest(phase, count);
        if count < 4 || count < usize::from(b.count) || !self.walkable(u) {
            b.eval_direct(phase, out);
            return;
        }
        let (head, tail) = out.split_at_mut(nearest);
        let Some((peak, above)) = tail.split_first_mut() else {
            return;
        };
        let (first, up, down) = self.starts(u);
        *peak = first;
        let q = self.q;
        let mut value = *peak;
        let mut ratio = up;
        for o in above.iter_mut().take(count - nearest - 1) {
            value *= ratio;
            ratio *= q;
            *o = value;
        }
        let mut value = *peak;
        let mut ratio = down;
        for o in head.iter_mut().rev() {
            value *= ratio;
            ratio *= q;
            *o = value;
        }
        if b.normalized {
            let sum = out.iter().take(count).fold(T::ZERO, |acc, &v| acc + v);
            normalise(out, sum, count);
        }
    }
}

impl<T: Real> Prepared<T> {
    /// As [`Prepared::eval`] at `L` phases at once, bit for bit: `out[b][l]` is basis function
    /// `b` at `phases[l]`. The same operations per phase, but with the phases side by side, so
    /// that the `exp` calls and the recurrences (a chain of dependent multiplies per phase) run
    /// across the phases in vector registers, and the values are stored basis function by
    /// basis function, one vector for all the phases (storing each phase's walk into its own
    /// row had cost more than the walks).
    #[inline]
    pub fn eval_lanes<const L: usize>(&self, phases: &[T; L], out: &mut [[T; L]; MAX_BASIS]) {
        let b = &self.basis;
        let count = usize::from(b.count);
        if !(4..=MAX_BASIS).contains(&count) {
            for (l, &phase) in phases.iter().enumerate() {
                let mut one = [T::ZERO; MAX_BASIS];
                self.eval(phase, &mut one);
                set_lane(out, l, &one, count);
            }
            return;
        }
        let q = self.q;
        let mut nearest = [0usize; L];
        let mut u = [T::ZERO; L];
        for ((&phase, k), u) in phases.iter().zip(&mut nearest).zip(&mut u) {
            (*k, *u) = self.nearest(phase, count);
        }
        let (mut peak, mut up, mut down) = ([T::ZERO; L], [T::ZERO; L], [T::ZERO; L]);
        for l in 0..L {
            (peak[l], up[l], down[l]) = self.starts(u[l]);
        }
        let lowest = nearest.iter().fold(count - 1, |acc, &k| acc.min(k));
        let highest = nearest.iter().fold(0, |acc, &k| acc.max(k));
        let (rows, _) = out.split_at_mut(count.min(MAX_BASIS));
        if highest <= lowest + 1 {
            // Every phase nearest centre k or k + 1 (the members' phases are close): each step
            // of the walks is one row for all the phases. The phases at k + 1 (`ahead`) are a
            // step behind the others upwards and a step ahead downwards, so a row takes either
            // the walk's value or the one after it.
            let k = lowest;
            let ahead = nearest.map(|n| n > k);
            let (below, from_k) = rows.split_at_mut(k.min(rows.len()));
            // k < count, so `from_k` holds row k: the `if` never skips (and never skips the
            // normalisation and direct fallbacks below).
            if let Some((row_k, above)) = from_k.split_first_mut() {
                let (mut value, mut ratio) = (peak, up);
                for row in above.iter_mut() {
                    *row = walk_step(&mut value, &mut ratio, q, &ahead, false);
                }
                let (mut value, mut ratio) = (peak, down);
                *row_k = walk_step(&mut value, &mut ratio, q, &ahead, true);
                for row in below.iter_mut().rev() {
                    *row = walk_step(&mut value, &mut ratio, q, &ahead, true);
                }
            }
        } else {
            for (l, &k) in nearest.iter().enumerate() {
                if let Some(o) = rows.get_mut(k) {
                    o[l] = peak[l];
                }
            }
            // Step s of the walk upwards is centre k + 1 + s of each phase's nearest k,
            // downwards k − 1 − s, as far as the phase furthest from that end needs.
            let (mut value, mut ratio) = (peak, up);
            for s in 0..count - 1 - lowest {
                for l in 0..L {
                    value[l] *= ratio[l];
                    ratio[l] *= q;
                }
                for (l, &k) in nearest.iter().enumerate() {
                    if let Some(o) = rows.get_mut(k + 1 + s) {
                        o[l] = value[l];
                    }
                }
            }
            let (mut value, mut ratio) = (peak, down);
            for s in 0..highest {
                for l in 0..L {
                    value[l] *= ratio[l];
                    ratio[l] *= q;
                }
                for (l, &k) in nearest.iter().enumerate() {
                    if let Some(o) = k.checked_sub(1 + s).and_then(|at| rows.get_mut(at)) {
                        o[l] = value[l];
                    }
                }
            }
        }
        if b.normalized {
            // Each phase's sum in order over the functions, the phases side by side.
            let mut sum = [T::ZERO; L];
            for o in out.iter().take(count) {
                for (s, &v) in sum.iter_mut().zip(o) {
                    *s += v;
                }
            }
            let inv = sum.map(|s| if s > T::ZERO { T::ONE / s } else { T::ZERO });
            for o in out.iter_mut().take(count) {
                for (v, &i) in o.iter_mut().zip(&inv) {
                    *v *= i;
                }
            }
        }
        for (l, (&phase, &u)) in phases.iter().zip(&u).enumerate() {
            if !self.walkable(u) {
                let mut one = [T::ZERO; MAX_BASIS];
                b.eval_direct(phase, &mut one);
                set_lane(out, l, &one, count);
            }
        }
    }
}

/// Writes one phase's `count` values into lane `l` of [`Prepared::eval_lanes`]' rows.
#[inline]
fn set_lane<T: Real, const L: usize>(
    out: &mut [[T; L]; MAX_BASIS],
    l: usize,
    values: &[T; MAX_BASIS],
    count: usize,
) {
    for (o, &v) in out.iter_mut().zip(values).take(count) {
        if let Some(o) = o.get_mut(l) {
            *o = v;
        }
    }
}

/// One step of [`Prepared::eval_lanes`]' walk for every phase: value ← value·ratio,
/// ratio ← ratio·q. The row is the value after the step, or before it for the phases marked
/// in `ahead` (`after_for_ahead` false) or the other way round.
#[inline(always)]
fn walk_step<T: Real, const L: usize>(
    value: &mut [T; L],
    ratio: &mut [T; L],
    q: T,
    ahead: &[bool; L],
    after_for_ahead: bool,
) -> [T; L] {
    let before = *value;
    for l in 0..L {
        value[l] *= ratio[l];
        ratio[l] *= q;
    }
    let mut row = *value;
    for l in 0..L {
        if ahead[l] != after_for_ahead {
            row[l] = before[l];
        }
    }
    row
}

#[inline]
fn normalise<T: Real>(out: &mut [T], sum: T, count: usize) {
    // Far outside every centre all values underflow; a zero basis row is the honest answer.
    let inv = if sum > T::ZERO { T::ONE / sum } else { T::ZERO };
    out.iter_mut().take(count).for_each(|o| *o *= inv);
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAX_ERROR: f64 = 1e-12;

    #[test]
    fn values_match_the_closed_form() {
        let basis = Basis::new(5, 0.04);
        let mut phi = [0.0; 5];
        basis.eval(0.3, &mut phi);
        for (b, &v) in phi.iter().enumerate() {
            let c = b as f64 / 4.0;
            let expect = (-(0.3 - c) * (0.3 - c) / (2.0 * 0.04)).exp();
            assert!((v - expect).abs() < MAX_ERROR, "b {b}: {v} vs {expect}");
        }
    }

    #[test]
    fn derivative_matches_finite_differences() {
        for normalized in [false, true] {
            let basis = Basis {
                normalized,
                ..Basis::new(7, 0.01)
            };
            let (mut phi, mut dphi) = ([0.0; 7], [0.0; 7]);
            let (mut lo, mut hi) = ([0.0; 7], [0.0; 7]);
            let (x, h) = (0.42, 1e-6);
            basis.eval_with_derivative(x, &mut phi, &mut dphi);
            basis.eval(x - h, &mut lo);
            basis.eval(x + h, &mut hi);
            for b in 0..7 {
                let fd = (hi[b] - lo[b]) / (2.0 * h);
                assert!((fd - dphi[b]).abs() < 1e-6, "b {b}: {fd} vs {}", dphi[b]);
            }
            let mut plain = [0.0; 7];
            basis.eval_direct(x, &mut plain);
            assert_eq!(plain, phi);
        }
    }

    /// The recurrence against one `exp` per function, relative to the largest value: a few
    /// ulp per step of the walk (at most 63 steps).
    const RECURRENCE_ERROR_F64: f64 = 1e-13;
    const RECURRENCE_ERROR_F32: f32 = 2e-5;

    #[test]
    fn recurrence_matches_direct_evaluation() {
        for (count, width) in [(4u16, 0.1), (9, 0.04), (13, 0.01), (8, 0.1), (64, 0.001)] {
            for normalized in [false, true] {
                let basis = Basis {
                    normalized,
                    ..Basis::new(count, width)
                };
                let basis32 = Basis {
                    count,
                    width: width as f32,
                    start: 0.0,
                    end: 1.0,
                    normalized,
                };
                for k in 0..=200 {
                    let x = f64::from(k) / 200.0;
                    let (mut a, mut b) = ([0.0; 64], [0.0; 64]);
                    basis.eval(x, &mut a);
                    basis.eval_direct(x, &mut b);
                    let top = b.iter().copied().fold(0.0, f64::max);
                    for i in 0..usize::from(count) {
                        assert!(
                            (a[i] - b[i]).abs() <= RECURRENCE_ERROR_F64 * top,
                            "{count} {width} {x} {i}: {} vs {}",
                            a[i],
                            b[i]
                        );
                    }
                    let (mut a, mut b) = ([0.0f32; 64], [0.0f32; 64]);
                    basis32.eval(x as f32, &mut a);
                    basis32.eval_direct(x as f32, &mut b);
                    let top = b.iter().copied().fold(0.0, f32::max);
                    for i in 0..usize::from(count) {
                        assert!(
                            (a[i] - b[i]).abs() <= RECURRENCE_ERROR_F32 * top,
                            "f32 {count} {width} {x} {i}"
                        );
                    }
                }
            }
        }
        // Centres past [0, 1] (intprim's linspace(0, 1.01, 8)) and a phase outside them.
        let basis = Basis {
            end: 1.01,
            ..Basis::new(8, 0.1)
        };
        for x in [-0.5, 0.0, 0.3, 1.0, 1.7] {
            let (mut a, mut b) = ([0.0; 8], [0.0; 8]);
            basis.eval(x, &mut a);
            basis.eval_direct(x, &mut b);
            for i in 0..8 {
                assert!((a[i] - b[i]).abs() <= 1e-13, "{x}");
            }
        }
    }

    #[test]
    fn normalised_values_sum_to_one() {
        let basis = Basis {
            normalized: true,
            ..Basis::new(9, 0.01)
        };
        let mut phi = [0.0; 9];
        basis.eval(0.77, &mut phi);
        assert!((phi.iter().sum::<f64>() - 1.0).abs() < MAX_ERROR);
    }

    #[test]
    fn bad_counts_and_widths_are_rejected() {
        assert!(Basis::new(0, 0.1).validate().is_err());
        assert!(Basis::new(3, -0.1).validate().is_err());
        assert!(Basis::new(3, f64::NAN).validate().is_err());
        assert!(Basis::new(65, 0.1).validate().is_err());
        assert!(Basis::new(3, 0.1).validate().is_ok());
    }

    #[test]
    fn a_basis_whose_constants_overflow_is_rejected() {
        // Finite and positive, yet 1/h = inf (values NaN or 0), or a centre spacing of inf
        // (NaN centres): a model that boots and never updates. Both had passed.
        assert!(Basis::new(3, 1e-40f32).validate().is_err());
        let wide = Basis {
            start: -3e38f32,
            end: 3e38,
            ..Basis::new(3, 0.1)
        };
        assert!(wide.validate().is_err());
        // Δc²/h beyond the scalar: the recurrence's factor q would be 0 · inf.
        let far = Basis {
            start: 0.0f32,
            end: 1e20,
            ..Basis::new(3, 0.1)
        };
        assert!(far.validate().is_err());
        let one = Basis {
            start: 0.5f32,
            end: 0.5,
            ..Basis::new(1, 1e-30)
        };
        assert!(one.validate().is_ok());
    }

    #[test]
    fn lanes_give_the_bits_of_one_phase_at_a_time() {
        let bases = [
            Basis::new(13, 0.01f32),
            Basis::new(9, 0.04),
            Basis {
                normalized: true,
                end: 1.01,
                ..Basis::new(8, 0.1)
            },
            Basis::new(3, 0.05),
            Basis::new(64, 0.0001),
        ];
        for basis in bases {
            let prepared = basis.prepare();
            // Centres, midpoints, the ends and past them, and the rounding-edge cases.
            let mut phases = std::vec::Vec::new();
            for k in 0..=200 {
                phases.push(k as f32 / 200.0);
            }
            phases.extend([-0.3, 1.4, f32::EPSILON, 1.0 - f32::EPSILON, 0.5 / 12.0]);
            // Groups of phases near each other (their nearest centres the same or one apart)
            // and far apart (a group's nearest centres anywhere).
            let near = phases.chunks(5).map(<[f32]>::to_vec);
            let far = (0..40).map(|g| {
                (0..5)
                    .map(|l| ((g * 37 + l * 61) % 97) as f32 / 96.0 * 1.2 - 0.1)
                    .collect::<std::vec::Vec<f32>>()
            });
            for chunk in near.chain(far) {
                let mut lanes = [0.0f32; 5];
                for (l, &p) in lanes.iter_mut().zip(&chunk) {
                    *l = p;
                }
                let mut out = [[f32::NAN; 5]; MAX_BASIS];
                prepared.eval_lanes(&lanes, &mut out);
                for (l, &p) in lanes.iter().enumerate() {
                    let mut one = [f32::NAN; MAX_BASIS];
                    prepared.eval(p, &mut one);
                    let count = usize::from(basis.count);
                    for b in 0..count {
                        assert_eq!(
                            out[b][l].to_bits(),
                            one[b].to_bits(),
                            "{basis:?} at {p}, b {b}"
                        );
                    }
                }
            }
        }
    }
}
