//! Fusion of the two joint-space estimates (eq. 7) as a function and inside a filter step, and
//! the step's outputs (eq. 31–33) against moments computed here from the ensemble.

mod common;

use common::{
    demos, dof_value, family_layout, filter, layout, model_of, moments, replay, space, Demo,
    Settings,
};
use rand_core::{RngCore, SeedableRng};
use tandem_core::{fuse, fuse_dof, Estimate, Fusion, Output, Pcg32, Role};

/// Rounding allowance of one fusion, relative: fl(σ²σ*²)/fl(σ² + σ*²) can exceed the smaller
/// variance by at most (1 + ε)² (the sum never rounds below the larger input), and the fused
/// mean is a convex combination computed with three roundings.
const FUSION_ROUNDING: f64 = 4.0 * f64::EPSILON;

/// A value spread over many magnitudes: ±10^[−6, 6) for means, 10^[−12, 6) for variances.
fn draw(rng: &mut Pcg32, lo: f64, hi: f64, signed: bool) -> f64 {
    let u = f64::from(rng.next_u32()) / 4_294_967_296.0;
    let v = 10f64.powf(lo + (hi - lo) * u);
    if signed && rng.next_u32() & 1 == 1 {
        -v
    } else {
        v
    }
}

#[test]
fn fusion_is_commutative_and_never_less_certain_than_either_input() {
    let mut rng = Pcg32::seed_from_u64(2023);
    let mut cases: Vec<(f64, f64, f64, f64)> = (0..20_000)
        .map(|_| {
            (
                draw(&mut rng, -6.0, 6.0, true),
                draw(&mut rng, -12.0, 6.0, false),
                draw(&mut rng, -6.0, 6.0, true),
                draw(&mut rng, -12.0, 6.0, false),
            )
        })
        .collect();
    // Equal variances, a certain side, both certain, one side infinitely uncertain.
    cases.extend([
        (1.0, 0.5, 3.0, 0.5),
        (1.0, 0.0, 3.0, 0.5),
        (1.0, 0.0, 3.0, 0.0),
        (-2.0, f64::INFINITY, 3.0, 0.25),
        (1e6, 1e-12, -1e6, 1e6),
    ]);
    for &(m, v, ms, vs) in &cases {
        let (a, b) = (fuse_dof(m, v, ms, vs), fuse_dof(ms, vs, m, v));
        assert_eq!(
            (a.0.to_bits(), a.1.to_bits()),
            (b.0.to_bits(), b.1.to_bits()),
            "not commutative for {m}, {v}, {ms}, {vs}"
        );
        let smaller = v.min(vs);
        assert!(
            a.1 <= smaller * (1.0 + FUSION_ROUNDING),
            "variance {} above {smaller}",
            a.1
        );
        let (lo, hi) = (m.min(ms), m.max(ms));
        let slack = FUSION_ROUNDING * m.abs().max(ms.abs());
        assert!(
            lo - slack <= a.0 && a.0 <= hi + slack,
            "mean {} outside [{lo}, {hi}]",
            a.0
        );
    }
    // Two infinitely uncertain estimates are the one case that is not symmetric: the first
    // branch hands back the second argument. Neither mean means anything then.
    assert_eq!(fuse_dof(1.0, f64::INFINITY, 3.0, f64::INFINITY).0, 3.0);

    let joint = Estimate::from_parts(&[0.1, -2.0, 5.0], &[0.3, 1e-4, 2.0]);
    let mapped = Estimate::from_parts(&[0.4, -1.0, 5.5], &[0.1, 1e-2, 2.0]);
    let (jm, mj) = (fuse(&joint, &mapped), fuse(&mapped, &joint));
    assert_eq!(jm, mj);
    assert_eq!(jm.len(), 3);
    // The shorter estimate sets the length.
    assert_eq!(fuse(&joint, &Estimate::from_parts(&[1.0], &[1.0])).len(), 1);
}

/// The step's task, joint and mapped estimates against the ensemble moments computed here in
/// another order (two passes, plain sums): relative, rounding of sums over 25 members.
const OUTPUT_TOLERANCE: f64 = 1e-9;
/// Full fusion's variances against the smaller of the inputs' and its single-joint case
/// against per-dof fusion: relative. Full fusion takes its covariances from a second
/// accumulation (outer products) and solves with a Cholesky factor, so it differs from the
/// per-dof variances in the last digits.
const FULL_TOLERANCE: f64 = 1e-9;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1e-300)
}

/// Checks one output against the ensemble it was computed from.
fn check_outputs(f: &common::VecFilter<f64>, out: &Output<f64>) {
    let (task, joint, mapped) = member_outputs(f);
    if f.params().fusion == Fusion::Full {
        check_product(&joint, &mapped, out);
    }
    for (rows, est) in [
        (task, &out.task),
        (joint, &out.joint),
        (mapped, &out.mapped),
    ] {
        let (mean, cov) = moments(&rows);
        let k = mean.len();
        assert_eq!(est.len(), k);
        for i in 0..k {
            assert!(close(est.mean()[i], mean[i], OUTPUT_TOLERANCE));
            assert!(close(est.var()[i], cov[i * k + i], OUTPUT_TOLERANCE));
        }
    }
}

/// The product of the two joint-space Gaussians (eq. 7 with full covariances), from their
/// moments computed here over the members in two passes, against the step's fused output.
fn check_product(joint: &[Vec<f64>], mapped: &[Vec<f64>], out: &Output<f64>) {
    use nalgebra::{Matrix2, Vector2};
    let ((mu, c), (mu_s, c_s)) = (moments(joint), moments(mapped));
    assert_eq!(mu.len(), 2, "a two-joint layout");
    let (sigma, sigma_s) = (Matrix2::from_row_slice(&c), Matrix2::from_row_slice(&c_s));
    let inv = (sigma + sigma_s).try_inverse().expect("Σ + Σ* invertible");
    let mean = sigma_s * inv * Vector2::from_column_slice(&mu)
        + sigma * inv * Vector2::from_column_slice(&mu_s);
    let cov = sigma * inv * sigma_s;
    for i in 0..2 {
        assert!(
            close(out.fused.mean()[i], mean[i], FULL_TOLERANCE),
            "dof {i}: {} against {}",
            out.fused.mean()[i],
            mean[i]
        );
        assert!(
            close(out.fused.var()[i], cov[(i, i)], FULL_TOLERANCE),
            "dof {i}: variance {} against {}",
            out.fused.var()[i],
            cov[(i, i)]
        );
    }
}

/// Every member's task, joint and LMO-mapped values, computed here from its state.
#[allow(clippy::type_complexity)]
fn member_outputs(f: &common::VecFilter<f64>) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let lay = f.layout();
    let (t, j) = (lay.task().unwrap(), lay.joint().unwrap());
    let (dt, dj) = (
        usize::from(lay.spaces[t].dofs),
        usize::from(lay.spaces[j].dofs),
    );
    let mut task = Vec::new();
    let mut joint = Vec::new();
    let mut mapped = Vec::new();
    for x in f.members() {
        let xt: Vec<f64> = (0..dt).map(|d| dof_value(lay, x, t, d)).collect();
        let l = lay.lmo_term(x, 0).unwrap();
        // eq. 33: ξ^J* = L ξ^T
        mapped.push(
            (0..dj)
                .map(|i| (0..dt).map(|c| l[(i, c)] * xt[c]).sum())
                .collect::<Vec<f64>>(),
        );
        joint.push(
            (0..dj)
                .map(|d| dof_value(lay, x, j, d))
                .collect::<Vec<f64>>(),
        );
        task.push(xt);
    }
    (task, joint, mapped)
}

#[test]
fn the_fused_output_of_a_step_is_the_fusion_of_its_two_joint_estimates() {
    let train_demos = demos(25, (150, 250));
    let mut settings = Settings::quiet(2, 0.0);
    settings.noise = [1e-4, 2e-5, 1e-4];
    settings.velocity = (0.001, 0.02);
    let ys = replay(
        Demo {
            len: 180,
            variation: 0.1,
        },
        31,
    );
    // The family's layout, and one whose task and joint spaces have bases of their own
    // (other counts and widths): the outputs must take each space's values at its own basis.
    let distinct = layout(
        &[
            space(Role::Observed, 2, 9, 0.01),
            space(Role::Task, 1, 5, 0.03),
            space(Role::Joint, 2, 11, 0.015),
        ],
        2,
    );
    let cases = [Fusion::Diagonal, Fusion::Full].map(|f| (f, family_layout(2)));
    for (fusion, lay) in cases.into_iter().chain([(Fusion::Diagonal, distinct)]) {
        settings.fusion = fusion;
        let (params, ensemble) = model_of(&lay, &train_demos, &settings);
        let mut f = filter(params, ensemble);
        for (k, y) in ys.iter().enumerate() {
            let out = f.step(Some(y)).unwrap();
            if k % 10 == 0 {
                check_outputs(&f, &out);
            }
            let per_dof = fuse(&out.joint, &out.mapped);
            assert_eq!(out.fused.len(), 2);
            match fusion {
                Fusion::Diagonal => assert_eq!(out.fused, per_dof),
                Fusion::Full => {
                    for i in 0..2 {
                        let smaller = out.joint.var()[i].min(out.mapped.var()[i]);
                        assert!(out.fused.var()[i] <= smaller * (1.0 + FULL_TOLERANCE));
                        assert!(out.fused.mean()[i].is_finite());
                    }
                }
            }
        }
    }

    // With one joint the product of Gaussians is the per-dof fusion.
    let one_joint = layout(
        &[
            space(Role::Observed, 2, 9, 0.01),
            space(Role::Task, 1, 7, 0.02),
            space(Role::Joint, 1, 7, 0.02),
        ],
        2,
    );
    settings.fusion = Fusion::Full;
    let (params, ensemble) = model_of(&one_joint, &train_demos, &settings);
    let mut f = filter(params, ensemble);
    for y in &ys[..60] {
        let out = f.step(Some(y)).unwrap();
        let per_dof = fuse(&out.joint, &out.mapped);
        assert!(close(
            out.fused.mean()[0],
            per_dof.mean()[0],
            FULL_TOLERANCE
        ));
        assert!(close(out.fused.var()[0], per_dof.var()[0], FULL_TOLERANCE));
    }
}
