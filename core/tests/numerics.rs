//! Numerical corner cases of issue 8: a collapsed ensemble, a nearly singular innovation
//! covariance, and dofs that never move. Each is detected or absorbed; none puts a NaN or an
//! infinity into the state or the outputs.

mod common;

use common::{filter, layout, space, Settings};
use tandem_core::{Error, Real, Role, Status};

/// Observed space of 2 dofs × 4 Gaussians, task space of 1 dof × 3: N = 2 + 8 + 3 = 13.
fn small_layout<T: Real>() -> tandem_core::Layout<T> {
    layout(
        &[
            space(Role::Observed, 2, 4, 0.05),
            space(Role::Task, 1, 3, 0.05),
        ],
        0,
    )
}

const N: usize = 13;

/// Member `j` of `e`: phase 0.1, velocity 0.01, observed weights of dof 0 spread by `spread·j`
/// and dof 1 equal to `twin · dof 0` (`twin` = 1: two perfectly correlated observations).
fn member(j: usize, spread: f64, twin: f64) -> [f64; N] {
    let mut x = [0.0; N];
    x[0] = 0.1;
    x[1] = 0.01;
    for b in 0..4 {
        let w = 0.2 * b as f64 + spread * j as f64;
        x[2 + b] = w;
        x[6 + b] = twin * w;
    }
    for b in 0..3 {
        x[10 + b] = 0.5 + spread * (j * b) as f64;
    }
    x
}

fn ensemble<T: Real>(e: usize, spread: f64, twin: f64) -> Vec<T> {
    (0..e)
        .flat_map(|j| member(j, spread, twin))
        .map(T::from_f64)
        .collect()
}

fn all_finite<T: Real>(values: impl IntoIterator<Item = T>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

fn output_finite<T: Real>(out: &tandem_core::Output<T>) -> bool {
    out.phase.is_finite()
        && out.phase_velocity.is_finite()
        && all_finite(out.fused.mean().iter().copied())
        && all_finite(out.fused.var().iter().copied())
}

#[test]
fn a_collapsed_ensemble_is_reported_and_the_filter_keeps_predicting() {
    let e = 5;
    let params = Settings::quiet(2, 1e-4).params::<f64>(small_layout(), e);
    let mut f = filter(params, ensemble(e, 0.0, 1.0));
    for k in 0..20 {
        let before = f.members().next().unwrap()[0];
        // Every member predicts the same observation: nothing to learn from any sample.
        assert_eq!(
            f.step(Some(&[0.3, -0.2])),
            Err(Error::Collapsed),
            "step {k}"
        );
        // The predict was applied: the phase moved on by the velocity.
        let after = f.members().next().unwrap()[0];
        assert!((after - before - 0.01).abs() < 1e-12);
        let out = f.estimate(Status::Missing, 0.0);
        assert!(output_finite(&out));
        assert!(out.fused.var().iter().all(|&v| v == 0.0));
    }
}

/// Two observations that every member predicts identically, so S = HA HAᵀ/(E−1) + R is
/// rank one plus a tiny R, and samples that disagree between the two dofs: the update must
/// either be refused with an error or stay finite.
fn nearly_singular<T: Real>(r: f64) -> (usize, usize) {
    let e = 8;
    let params = Settings::quiet(2, r).params::<T>(small_layout(), e);
    let mut f = filter(params, ensemble::<T>(e, 0.05, 1.0));
    let (mut taken, mut refused) = (0, 0);
    for k in 0..60 {
        let y = [T::from_f64(0.3 + 0.01 * k as f64), T::from_f64(-0.5)];
        match f.step(Some(&y)) {
            Ok(out) => {
                taken += 1;
                assert!(output_finite(&out), "step {k}: {out:?}");
            }
            Err(Error::NotPositiveDefinite | Error::Overflow | Error::Collapsed) => {
                refused += 1;
                assert!(output_finite(&f.estimate(Status::Missing, T::ZERO)));
            }
            Err(other) => panic!("step {k}: unexpected {other:?}"),
        }
        assert!(
            f.ensemble().iter().all(|&v| v.abs() < T::LIMIT),
            "step {k}: state left the bounds"
        );
    }
    (taken, refused)
}

#[test]
fn a_nearly_singular_innovation_covariance_never_gives_a_non_finite_state() {
    for r in [1e-30, 1e-12, 1e-6] {
        let (taken, refused) = nearly_singular::<f32>(r);
        assert_eq!(taken + refused, 60, "f32, R = {r}");
        let (taken, refused) = nearly_singular::<f64>(r);
        assert_eq!(taken + refused, 60, "f64, R = {r}");
    }
}

#[test]
fn the_overflow_check_decides_on_the_exact_state_not_a_running_bound() {
    // Samples of ±1e5 alternate, so the updates move the weights back and forth by thousands:
    // the sum of the updates' bounds passes f32's LIMIT (1e6) after about 60 steps while the
    // weights stay below 1e4. Each update must be taken, as the exact maximum allows (with the
    // running bound alone, step 57 was refused).
    let e = 8;
    let params = Settings::quiet(2, 1e-2).params::<f32>(small_layout(), e);
    let mut f = filter(params, ensemble::<f32>(e, 0.3, 0.5));
    for k in 0..400 {
        let v = if k % 2 == 0 { 1e5 } else { -1e5 };
        let out = f.step(Some(&[v, -v]));
        assert!(
            matches!(out, Ok(ref o) if o.status == Status::Accepted),
            "step {k}: {out:?}"
        );
        assert!(f.ensemble().iter().all(|v| v.abs() < 1e6));
    }
}
