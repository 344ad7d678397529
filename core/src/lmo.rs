//! The linear mapping operator's transition (eq. 15): a Taylor step over the phase advance.

use crate::Real;

/// Advances the LMO terms ℓ = [L, L', L'', …] (each `term` entries, `order` terms) by a phase
/// step `delta`: L^(k) ← Σ_i L^(k+i) Δ^i / i!. Updating the lowest term first is safe in
/// place: term k reads only terms ≥ k, which are still the old values.
pub fn taylor_step<T: Real>(terms: &mut [T], term: usize, order: usize, delta: T) {
    if term == 0 || order < 2 {
        return;
    }
    if order == 2 {
        // L ← L + Δ·L' alone (the loop below does the same, with its set-up per call).
        if let Some((l, rest)) = terms.split_at_mut_checked(term) {
            if let Some(l1) = rest.get(..term) {
                add_scaled(l, delta, l1);
            }
        }
        return;
    }
    for k in 0..order - 1 {
        let Some((head, tail)) = terms.split_at_mut_checked((k + 1) * term) else {
            return;
        };
        let Some(target) = head.get_mut(k * term..) else {
            return;
        };
        // Δ^i / i! as the running product Δ/1 · Δ/2 · …, whose first factor is Δ itself (1·Δ/1
        // is Δ exactly).
        let mut coeff = delta;
        for (i, higher) in tail.chunks_exact(term).take(order - k - 1).enumerate() {
            if i > 0 {
                coeff = coeff * delta / T::from_usize(i + 1);
            }
            add_scaled(target, coeff, higher);
        }
    }
}

/// t ← t + c·h, entry by entry: the filter's `axpy`.
#[cfg(not(target_arch = "arm"))]
#[inline]
fn add_scaled<T: Real>(target: &mut [T], c: T, higher: &[T]) {
    crate::filter::axpy(target, c, higher);
}

/// t ← t + c·h, entry by entry, four entries a pass (each entry's own sum is unchanged): the
/// board's `opt-level = "s"` would pay the loop's overhead on every one.
#[cfg(target_arch = "arm")]
#[inline]
fn add_scaled<T: Real>(target: &mut [T], c: T, higher: &[T]) {
    let mut targets = target.chunks_exact_mut(4);
    let mut highers = higher.chunks_exact(4);
    for (t, h) in (&mut targets).zip(&mut highers) {
        if let ([t0, t1, t2, t3], &[h0, h1, h2, h3]) = (t, h) {
            *t0 += c * h0;
            *t1 += c * h1;
            *t2 += c * h2;
            *t3 += c * h3;
        }
    }
    for (t, &h) in targets.into_remainder().iter_mut().zip(highers.remainder()) {
        *t += c * h;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A polynomial of degree o−1 is reproduced exactly (to rounding) by an order-o Taylor
    /// step of any size.
    #[test]
    fn polynomial_is_reproduced_up_to_its_order() {
        // L(δ) = 1 + 2δ − 3δ² + 0.5δ³ + 4δ⁴, one entry.
        let c = [1.0, 2.0, -3.0, 0.5, 4.0];
        let value = |k: usize, x: f64| -> f64 {
            // k-th derivative at x
            (k..5)
                .map(|p| {
                    let falling: f64 = (0..k).map(|j| (p - j) as f64).product();
                    c[p] * falling * x.powi((p - k) as i32)
                })
                .sum()
        };
        for order in 1..=5 {
            // Truncate the polynomial to degree order−1 so it is exact for this order.
            let poly = |k: usize, x: f64| -> f64 {
                (k..order)
                    .map(|p| {
                        let falling: f64 = (0..k).map(|j| (p - j) as f64).product();
                        c[p] * falling * x.powi((p - k) as i32)
                    })
                    .sum()
            };
            let mut terms: std::vec::Vec<f64> = (0..order).map(|k| poly(k, 0.1)).collect();
            let mut x = 0.1;
            for _ in 0..30 {
                taylor_step(&mut terms, 1, order, 0.03);
                x += 0.03;
            }
            for k in 0..order {
                assert!(
                    (terms[k] - poly(k, x)).abs() < 1e-9,
                    "order {order} term {k}"
                );
            }
            let _ = value;
        }
    }

    #[test]
    fn order_one_is_constant() {
        let mut terms = [2.0, 3.0];
        taylor_step(&mut terms, 2, 1, 0.5);
        assert_eq!(terms, [2.0, 3.0]);
    }
}
