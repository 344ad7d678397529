//! The filter against exact answers and its contracts: the linear-Gaussian limit, phase
//! tracking on a synthetic family, non-finite samples, determinism, f32 against f64, partial
//! samples, the LMO transition and the innovation gate.

mod common;

use common::{
    bits, demos, dof_value, family_layout, filter, filter_with, layout, model_of, moments,
    output_bits, replay, space, train, Demo, Settings, SharedDraws, NOISE_SD,
};
use rand_core::SeedableRng;
use tandem_core::{standard_normal, Error, Pcg32, Role, Status, PHASE, PHASE_VELOCITY};

// ---------------------------------------------------------------------------------------------
// 1. Linear-Gaussian limit

/// Posterior mean error of the EnKF at E = 2000, in posterior standard deviations of each
/// weight, RMS over the 5 weights, averaged over seeds. The prior sample mean alone is off by
/// 1/√E ≈ 0.022 prior sds, which is more posterior sds where the data sharpened the posterior,
/// and the perturbed observations add their own sampling error: about 2/√E ≈ 0.045 is what to
/// expect (measured 0.037), so 0.07 leaves room without hiding a wrong gain.
const LG_MEAN_TOLERANCE: f64 = 0.07;
/// Posterior covariance error at E = 2000, as ‖Ĉ − P‖_F / ‖P‖_F averaged over seeds. A sample
/// covariance of E draws has a relative error of about √(2/E) ≈ 0.032 per entry (measured
/// 0.029); twice that.
const LG_COV_TOLERANCE: f64 = 0.06;
/// Going from E = 50 to E = 2000 should cut both errors by about √40 ≈ 6; demand a factor 3.
const LG_SHRINK_FACTOR: f64 = 3.0;

/// Prior mean of the weights: 3 observed, then 2 task.
const MU0: [f64; 5] = [0.5, -0.3, 0.8, 1.0, -0.5];
/// Prior standard deviations; the prior correlation is 0.6^|i−j| (positive definite), so the
/// unobserved task weights learn from the observed ones through the cross-covariance.
const SD0: [f64; 5] = [1.0, 0.8, 1.2, 0.7, 0.9];
const RHO: f64 = 0.6;
const LG_R: f64 = 0.04;
const LG_VELOCITY: f64 = 0.15;
const LG_STEPS: usize = 5;
const LG_TRUTH: [f64; 5] = [0.9, -0.6, 0.2, 1.3, -0.1];

fn prior_cov() -> Vec<f64> {
    let mut p = vec![0.0; 25];
    for i in 0..5 {
        for j in 0..5 {
            p[i * 5 + j] = SD0[i] * SD0[j] * RHO.powi((i as i32 - j as i32).abs());
        }
    }
    p
}

/// Lower Cholesky factor of a row-major 5×5 matrix.
fn cholesky5(a: &[f64]) -> Vec<f64> {
    let mut l = vec![0.0; 25];
    for j in 0..5 {
        let d = a[j * 5 + j] - (0..j).map(|k| l[j * 5 + k] * l[j * 5 + k]).sum::<f64>();
        l[j * 5 + j] = d.sqrt();
        for i in j + 1..5 {
            let s = a[i * 5 + j] - (0..j).map(|k| l[i * 5 + k] * l[j * 5 + k]).sum::<f64>();
            l[i * 5 + j] = s / l[j * 5 + j];
        }
    }
    l
}

/// Runs the EnKF with `e` members drawn from N(μ0, P0) and the exact Kalman filter on the same
/// observations; returns (mean error, covariance error) as the tolerances above define them.
fn linear_gaussian_errors(e: usize, seed: u64) -> (f64, f64) {
    let lay = layout::<f64>(
        &[
            space(Role::Observed, 1, 3, 0.05),
            space(Role::Task, 1, 2, 0.05),
        ],
        0,
    );
    let n = lay.state_len();
    assert_eq!(n, 7);
    let p0 = prior_cov();
    let l0 = cholesky5(&p0);
    let mut rng = Pcg32::seed_from_u64(seed);
    let mut ensemble = vec![0.0; e * n];
    for x in ensemble.chunks_exact_mut(n) {
        let z: Vec<f64> = (0..5).map(|_| standard_normal(&mut rng)).collect();
        x[PHASE_VELOCITY] = LG_VELOCITY;
        for i in 0..5 {
            x[2 + i] = MU0[i] + (0..=i).map(|k| l0[i * 5 + k] * z[k]).sum::<f64>();
        }
    }
    let mut settings = Settings::quiet(1, LG_R);
    settings.seed = seed ^ 0x5eed;
    let mut f = filter(settings.params(lay.clone(), e), ensemble);

    let (mut mu, mut p) = (MU0.to_vec(), p0);
    let basis = lay.spaces[0].basis;
    for _ in 0..LG_STEPS {
        // Zero process noise: every member's phase moves by the same δ̇, so h(x) = φ(δ)ᵀ w_O
        // is the same linear map for all of them.
        f.predict();
        let phase = f.members().next().unwrap()[PHASE];
        let mut h = [0.0; 5];
        basis.eval(phase, &mut h[..3]);
        let noise = LG_R.sqrt() * standard_normal::<f64, _>(&mut rng);
        let y = (0..5).map(|i| h[i] * LG_TRUTH[i]).sum::<f64>() + noise;
        let (status, _) = f.update(&[y]).unwrap();
        assert_eq!(status, Status::Accepted);

        // The exact update: K = P hᵀ / (h P hᵀ + R), μ += K (y − hμ), P −= K (P h)ᵀ.
        let ph: Vec<f64> = (0..5)
            .map(|i| (0..5).map(|j| p[i * 5 + j] * h[j]).sum())
            .collect();
        let s = (0..5).map(|i| h[i] * ph[i]).sum::<f64>() + LG_R;
        let innovation = y - (0..5).map(|i| h[i] * mu[i]).sum::<f64>();
        for i in 0..5 {
            mu[i] += ph[i] / s * innovation;
            for j in 0..5 {
                p[i * 5 + j] -= ph[i] * ph[j] / s;
            }
        }
    }

    let rows: Vec<Vec<f64>> = f.members().map(|x| x[2..].to_vec()).collect();
    let (mean, cov) = moments(&rows);
    let mean_err = ((0..5)
        .map(|i| (mean[i] - mu[i]).powi(2) / p[i * 5 + i])
        .sum::<f64>()
        / 5.0)
        .sqrt();
    let frob = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let diff: Vec<f64> = cov.iter().zip(&p).map(|(a, b)| a - b).collect();
    (mean_err, frob(&diff) / frob(&p))
}

#[test]
fn linear_gaussian_update_approaches_the_exact_kalman_posterior() {
    const SEEDS: [u64; 4] = [11, 12, 13, 14];
    let average = |e: usize| {
        let (mut m, mut c) = (0.0, 0.0);
        for seed in SEEDS {
            let (dm, dc) = linear_gaussian_errors(e, seed);
            m += dm / SEEDS.len() as f64;
            c += dc / SEEDS.len() as f64;
        }
        (m, c)
    };
    let (mean_big, cov_big) = average(2000);
    let (mean_small, cov_small) = average(50);
    assert!(
        mean_big < LG_MEAN_TOLERANCE,
        "E = 2000: mean off by {mean_big} sd"
    );
    assert!(
        cov_big < LG_COV_TOLERANCE,
        "E = 2000: covariance off by {cov_big}"
    );
    assert!(
        mean_small > LG_SHRINK_FACTOR * mean_big,
        "mean error {mean_small} (E = 50) vs {mean_big} (E = 2000)"
    );
    assert!(
        cov_small > LG_SHRINK_FACTOR * cov_big,
        "covariance error {cov_small} (E = 50) vs {cov_big} (E = 2000)"
    );
}

// ---------------------------------------------------------------------------------------------
// 2. Phase tracking

/// Final phase-velocity estimate against the truth 1/179, relative. Over 11 filter seeds and
/// 3 demo shapes the error stayed within 2.3 %; the estimate wanders by about ±5 % during the
/// replay because the process noise keeps the members' velocities apart.
const VELOCITY_TOLERANCE: f64 = 0.05;
/// Final phase against 1. The filter predicts before it updates, so it may end a fraction of
/// a step past the truth (clamped to 1) or short of it; measured within 0.0021.
const FINAL_PHASE_TOLERANCE: f64 = 0.01;
/// Largest phase error over the replay; measured within 0.0071 (1.3 samples of phase).
const PHASE_TOLERANCE: f64 = 0.02;
/// Mean NIS over the replay: with R from eq. 30 plus the observation noise it should be near
/// M = 2 (χ² with 2 degrees of freedom; its mean over 180 samples has an sd of 0.15). Measured
/// 2.0..2.4; an R without the fit residual gave 5.
const NIS_MEAN_RANGE: (f64, f64) = (1.0, 4.0);

/// Members from 25 demos of 150..250 samples (δ̇ from 1/149 to 1/249), LMO order `order`, and
/// R = the fit residual of eq. 30 plus the replay's observation noise.
fn family_model(order: u8, settings: &Settings) -> (tandem_core::Params<f64>, Vec<f64>) {
    model_of(&family_layout(order), &demos(25, (150, 250)), settings)
}

/// Process noise on the phase velocity only, for demos of about 200 samples.
fn tracking_settings() -> Settings {
    let mut s = Settings::quiet(2, NOISE_SD * NOISE_SD);
    s.noise = [0.0, 2e-5, 0.0];
    s.velocity = (0.001, 0.02);
    s.seed = 5;
    s
}

#[test]
fn phase_and_its_velocity_track_a_demo_of_unseen_length() {
    let (params, ensemble) = family_model(2, &tracking_settings());
    let mut f = filter(params, ensemble);
    let test = Demo {
        len: 180,
        variation: 0.3,
    };
    let (mut worst, mut nis): (f64, f64) = (0.0, 0.0);
    let mut last = None;
    for (k, y) in replay(test, 99).iter().enumerate() {
        let out = f.step(Some(y)).unwrap();
        assert_eq!(out.status, Status::Accepted);
        worst = worst.max((out.phase - test.phase(k)).abs());
        nis += out.nis / test.len as f64;
        last = Some(out);
    }
    let out = last.unwrap();
    assert!(
        NIS_MEAN_RANGE.0 < nis && nis < NIS_MEAN_RANGE.1,
        "mean NIS {nis}"
    );
    let truth = 1.0 / 179.0;
    assert!(
        (out.phase_velocity / truth - 1.0).abs() < VELOCITY_TOLERANCE,
        "phase velocity {} vs {truth}",
        out.phase_velocity
    );
    assert!(
        (out.phase - 1.0).abs() < FINAL_PHASE_TOLERANCE,
        "final phase {}",
        out.phase
    );
    assert!(worst < PHASE_TOLERANCE, "phase error up to {worst}");
}

// ---------------------------------------------------------------------------------------------
// 3. Non-finite samples

/// Process noise on δ, δ̇ and the LMO, so that every predict draws from the stream.
fn noisy_settings() -> Settings {
    let mut s = tracking_settings();
    s.noise = [1e-4, 2e-5, 1e-4];
    s
}

#[test]
fn non_finite_sample_leaves_the_state_and_the_random_stream_untouched() {
    let (params, ensemble) = family_model(2, &noisy_settings());
    let mut a = filter(params.clone(), ensemble.clone());
    let mut b = filter(params, ensemble);
    let ys = replay(
        Demo {
            len: 180,
            variation: 0.3,
        },
        7,
    );
    for y in &ys[..20] {
        a.step(Some(y)).unwrap();
        b.step(Some(y)).unwrap();
    }
    let before = bits(a.ensemble());
    for (bad, dof) in [(f64::NAN, 0), (f64::INFINITY, 1), (f64::NEG_INFINITY, 0)] {
        let mut y = ys[20];
        y[dof] = bad;
        let expected = Error::NonFinite { dof: dof as u8 };
        assert_eq!(a.step(Some(&y)).unwrap_err(), expected);
        assert_eq!(a.step_partial(&y, &[true, true]).unwrap_err(), expected);
        assert_eq!(a.update(&y).unwrap_err(), expected);
        assert_eq!(bits(a.ensemble()), before, "{bad} changed the ensemble");
    }
    // The first offending dof is the one reported.
    assert_eq!(
        a.step(Some(&[f64::NAN, f64::INFINITY])).unwrap_err(),
        Error::NonFinite { dof: 0 }
    );
    assert_eq!(bits(a.ensemble()), before);
    // No draw was taken: from here on `a` is `b`, bit for bit.
    for y in &ys[20..40] {
        let (oa, ob) = (a.step(Some(y)).unwrap(), b.step(Some(y)).unwrap());
        assert_eq!(output_bits(&oa), output_bits(&ob));
        assert_eq!(bits(a.ensemble()), bits(b.ensemble()));
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Determinism

/// One step as bits: the output (with its status), then the ensemble.
type StepBits = ((Status, Vec<u64>), Vec<u64>);

/// Every output and ensemble of a 200-step replay (with missing and partial samples mixed in),
/// as bits.
fn run_bits(seed: u64) -> Vec<StepBits> {
    let mut settings = noisy_settings();
    settings.seed = seed;
    let (params, ensemble) = family_model(2, &settings);
    let mut f = filter(params, ensemble);
    let test = Demo {
        len: 200,
        variation: -0.4,
    };
    replay(test, 3)
        .iter()
        .enumerate()
        .map(|(k, y)| {
            let out = match k % 17 {
                5 => f.step(None),
                11 => f.step_partial(y, &[false, true]),
                _ => f.step(Some(y)),
            }
            .unwrap();
            (output_bits(&out), bits(f.ensemble()))
        })
        .collect()
}

#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    let (a, b, c) = (run_bits(21), run_bits(21), run_bits(22));
    assert_eq!(a.len(), 200);
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x == y, "step {k} differs under the same seed");
    }
    // The first step already draws the process noise and the perturbations.
    assert_ne!(a[0].1, c[0].1);
    assert_ne!(a[199], c[199]);
}

// ---------------------------------------------------------------------------------------------
// 5. f32 against f64

/// Largest difference of any fused joint mean between an f32 and an f64 filter on the same
/// model over 500 samples, drawing the same uniforms ([`SharedDraws`]), so that only rounding
/// separates them. The two observed channels are nearly collinear across members near δ = 0,
/// so S is ill-conditioned there and f32 rounding in the gain is amplified. Measured 1.6e-5 on
/// joint values of about 1; 2.2e-3 while the cross-covariance was taken on the uncentred
/// ensemble.
const F32_SHARED_TOLERANCE: f64 = 1e-4;
/// The same with each filter's own Pcg32 stream: f32 takes one 32-bit word per draw and f64
/// two, so their noise differs and they agree only as two runs of one Monte Carlo estimator do.
/// Measured 0.073 (typically 0.005): with 25 members the run-to-run spread of the fused mean is
/// larger than the ensemble's own standard deviation of it.
const F32_OWN_STREAM_TOLERANCE: f64 = 0.15;
/// One update of an f32 and an f64 filter from the same (f32-representable) state: the largest
/// difference of the increments X⁺ − X relative to the largest increment. Measured 8.8e-6 (the
/// ill-conditioned S again); 8.3e-5 with the uncentred cross-covariance.
const F32_UPDATE_TOLERANCE: f64 = 4e-5;

/// The family trained on 25 demos of 400..600 samples.
fn family_model_long() -> (tandem_core::Params<f64>, Vec<f64>) {
    let mut settings = noisy_settings();
    settings.noise = [0.0, 1e-5, 1e-4];
    settings.velocity = (0.0005, 0.01);
    model_of(&family_layout(2), &demos(25, (400, 600)), &settings)
}

fn scalar_run<T: tandem_core::Real, R: rand_core::RngCore>(rng: R) -> Vec<Vec<f64>> {
    let (params, ensemble) = family_model_long();
    let mut f = filter_with(params.cast::<T>(), common::cast::<T>(&ensemble), rng);
    let test = Demo {
        len: 500,
        variation: 0.5,
    };
    replay(test, 8)
        .iter()
        .map(|y| {
            let y: Vec<T> = common::cast(y);
            let out = f.step(Some(&y)).unwrap();
            out.fused.mean().iter().map(|v| v.to_f64()).collect()
        })
        .collect()
}

fn largest_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn f32_and_f64_agree_over_a_long_replay() {
    let single = scalar_run::<f32, _>(SharedDraws::seed(4));
    let double = scalar_run::<f64, _>(SharedDraws::seed(4));
    assert_eq!((single.len(), single[0].len()), (500, 2));
    let shared = largest_difference(&single, &double);
    assert!(shared < F32_SHARED_TOLERANCE, "f32 vs f64: {shared}");

    let single = scalar_run::<f32, _>(Pcg32::seed_from_u64(4));
    let double = scalar_run::<f64, _>(Pcg32::seed_from_u64(4));
    let own = largest_difference(&single, &double);
    assert!(
        own < F32_OWN_STREAM_TOLERANCE,
        "f32 vs f64, own streams: {own}"
    );
}

/// The increments of one update from the same state, in another scalar.
fn one_update<T: tandem_core::Real>(params: &tandem_core::Params<f64>, x: &[f64]) -> Vec<f64> {
    let mut f = filter_with(
        params.cast::<T>(),
        common::cast::<T>(x),
        SharedDraws::seed(9),
    );
    f.update(&common::cast::<T>(&[0.05, 1.01])).unwrap();
    f.ensemble()
        .iter()
        .zip(x)
        .map(|(a, b)| a.to_f64() - b)
        .collect()
}

#[test]
fn f32_update_matches_the_f64_update_from_the_same_state() {
    let (params, ensemble) = family_model_long();
    // Round the state to f32 so both filters start from the same numbers, and spread the
    // phases so that the phase rows of the gain are not zero.
    let mut x: Vec<f64> = ensemble.iter().map(|&v| f64::from(v as f32)).collect();
    for (j, m) in x.chunks_exact_mut(params.layout.state_len()).enumerate() {
        m[PHASE] = f64::from((0.01 + 0.0004 * j as f64) as f32);
    }
    let (single, double) = (
        one_update::<f32>(&params, &x),
        one_update::<f64>(&params, &x),
    );
    let scale = double.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    let err = single
        .iter()
        .zip(&double)
        .fold(0.0, |m: f64, (a, b)| m.max((a - b).abs()));
    assert!(
        err < F32_UPDATE_TOLERANCE * scale,
        "f32 increments off by {err} of {scale}"
    );
}

// ---------------------------------------------------------------------------------------------
// 6. Partial samples

/// Two observed spaces of one dof each, then T and J: the same state as [`family_layout`] but
/// with each observed channel in its own space, so that either can be turned into `Other`.
fn split_layout(first: Role, second: Role) -> tandem_core::Layout<f64> {
    layout(
        &[
            space(first, 1, 9, 0.01),
            space(second, 1, 9, 0.01),
            space(Role::Task, 1, 7, 0.02),
            space(Role::Joint, 2, 7, 0.02),
        ],
        2,
    )
}

#[test]
fn a_missing_dof_has_no_effect_and_a_fully_missing_sample_is_predict_only() {
    let train_demos = demos(25, (150, 250));
    let both = split_layout(Role::Observed, Role::Observed);
    let ensemble = train(&both, &train_demos);
    let settings = noisy_settings();
    let mut single = settings.clone();
    single.r.truncate(1);
    let ys = replay(
        Demo {
            len: 180,
            variation: 0.6,
        },
        6,
    );
    for missing in [1, 0] {
        let present = [missing != 0, missing != 1];
        // The same state with only the present dof observed.
        let only = if missing == 1 {
            split_layout(Role::Observed, Role::Other)
        } else {
            split_layout(Role::Other, Role::Observed)
        };
        assert_eq!(train(&only, &train_demos), ensemble);
        let mut a = filter(settings.params(both.clone(), 25), ensemble.clone());
        let mut garbage = filter(settings.params(both.clone(), 25), ensemble.clone());
        let mut reference = filter(single.params(only, 25), ensemble.clone());
        for y in &ys[..60] {
            let kept = y[1 - missing];
            let (mut big, mut nan) = (*y, *y);
            big[missing] = 1e9;
            nan[missing] = f64::NAN;
            let oa = a.step_partial(&big, &present).unwrap();
            let og = garbage.step_partial(&nan, &present).unwrap();
            let or = reference.step(Some(&[kept])).unwrap();
            assert_eq!((oa.status, og.status), (Status::Partial, Status::Partial));
            assert_eq!(or.status, Status::Accepted);
            assert_eq!(output_bits(&oa), output_bits(&og));
            assert_eq!(output_bits(&oa).1, output_bits(&or).1);
            assert_eq!(bits(a.ensemble()), bits(garbage.ensemble()));
            assert_eq!(bits(a.ensemble()), bits(reference.ensemble()));
        }
    }

    // Nothing present is a predict-only step, whatever the values.
    let mut a = filter(settings.params(both.clone(), 25), ensemble.clone());
    let mut b = filter(settings.params(both, 25), ensemble);
    for (k, y) in ys[..40].iter().enumerate() {
        let (oa, ob) = if k % 3 == 2 {
            (
                a.step_partial(&[f64::NAN, 1e9], &[false, false]).unwrap(),
                b.step(None).unwrap(),
            )
        } else {
            (a.step(Some(y)).unwrap(), b.step(Some(y)).unwrap())
        };
        if k % 3 == 2 {
            assert_eq!(oa.status, Status::Missing);
        }
        assert_eq!(output_bits(&oa), output_bits(&ob));
        assert_eq!(bits(a.ensemble()), bits(b.ensemble()));
    }

    let short = Error::SampleLength {
        expected: 2,
        found: 1,
    };
    assert_eq!(a.step_partial(&[0.1], &[true]).unwrap_err(), short);
    assert_eq!(a.step_partial(&[0.1, 0.2], &[true]).unwrap_err(), short);
    assert_eq!(a.step(Some(&[0.1])).unwrap_err(), short);
}

// ---------------------------------------------------------------------------------------------
// 9. LMO transition

/// The LMO after predict against L + L'Δ (+ L''Δ²/2 for order 3), relative. Both sides do the
/// same one or two multiply-adds per entry, so only the last bits may differ.
const LMO_TOLERANCE: f64 = 1e-14;

#[test]
fn predict_moves_each_members_lmo_by_its_own_phase_advance() {
    let close = |a: f64, b: f64| (a - b).abs() <= LMO_TOLERANCE * b.abs().max(1e-300);
    for order in [2u8, 3] {
        let mut settings = noisy_settings();
        settings.noise = [1e-3, 1e-4, 0.0];
        let (params, mut ensemble) = family_model(order, &settings);
        let lay = params.layout.clone();
        let n = lay.state_len();
        let term = lay.lmo_term_len();
        let weights = lay.weights_offset(0);
        // Member 0 starts just short of the end, so its first advance is cut by the clamp.
        ensemble[PHASE] = 0.998;
        ensemble[PHASE_VELOCITY] = 0.006;
        let mut f = filter(params, ensemble);
        let ys = replay(
            Demo {
                len: 180,
                variation: 0.0,
            },
            2,
        );
        let mut clamped = false;
        for y in &ys[..30] {
            let before: Vec<Vec<f64>> = f.members().map(<[f64]>::to_vec).collect();
            f.predict();
            for (x0, x1) in before.iter().zip(f.members()) {
                let step = x1[PHASE] - x0[PHASE];
                clamped |= x1[PHASE] == 1.0 && step < x0[PHASE_VELOCITY] - 1e-3;
                let l = |x: &[f64], k: usize| -> Vec<f64> {
                    lay.lmo_term(x, k).unwrap().iter().copied().collect()
                };
                let (l0, l1) = (l(x0, 0), l(x0, 1));
                for e in 0..term {
                    let (mut expect0, mut expect1) = (l0[e] + step * l1[e], l1[e]);
                    if order == 3 {
                        let l2 = l(x0, 2)[e];
                        expect0 += step * step / 2.0 * l2;
                        expect1 += step * l2;
                        assert_eq!(l(x1, 2)[e].to_bits(), l2.to_bits());
                    }
                    assert!(close(l(x1, 0)[e], expect0), "order {order}: L");
                    assert!(close(l(x1, 1)[e], expect1), "order {order}: L'");
                }
                assert_eq!(bits(&x1[weights..n]), bits(&x0[weights..n]), "w moved");
            }
            f.update(y).unwrap();
        }
        assert!(clamped, "the clamped advance was exercised");
    }
}

// ---------------------------------------------------------------------------------------------
// 10. Status and gating

/// The innovation gate on ν̄ᵀS⁻¹ν̄ (M = 2). In-family samples stay inside it: they reach NIS ≈ 29
/// at the first sample, where the members predict a step ahead of the demo, and ≈ 25 at the
/// last, where their phases pile up at 1; elsewhere they stay below 12.
const GATE: f64 = 50.0;
/// The filter's NIS against the same quantity computed here from its predicted ensemble; the
/// two sum in different orders, so they agree to rounding of a well-conditioned 2×2 solve.
const NIS_TOLERANCE: f64 = 1e-9;

/// ν̄ᵀ S⁻¹ ν̄ for a sample `y` against the ensemble's predicted observations (observed space 0
/// with two dofs), S = cov(h) + R.
fn nis_by_hand(f: &common::VecFilter<f64>, y: [f64; 2]) -> (f64, [f64; 2], [f64; 3]) {
    let lay = f.layout();
    let r = &f.params().measurement_variance;
    let rows: Vec<Vec<f64>> = f
        .members()
        .map(|x| vec![dof_value(lay, x, 0, 0), dof_value(lay, x, 0, 1)])
        .collect();
    let (mean, cov) = moments(&rows);
    let (a, b, d) = (cov[0] + r[0], cov[1], cov[3] + r[1]);
    let z = [y[0] - mean[0], y[1] - mean[1]];
    let nis = (d * z[0] * z[0] - 2.0 * b * z[0] * z[1] + a * z[1] * z[1]) / (a * d - b * b);
    (nis, [mean[0], mean[1]], [a, b, d])
}

#[test]
fn a_sample_whose_nis_overflows_is_an_outlier_with_the_largest_nis_not_inf_or_nan() {
    // A finite sample so far off that ν̄ᵀS⁻¹ν̄ overflows: the NIS had come out inf, or NaN with
    // a sign that differs between the host and the board.
    let mut settings = noisy_settings();
    settings.gate = Some(GATE);
    let (params, ensemble) = family_model(2, &settings);
    for far in [[1e300, 0.0], [f64::MAX, -f64::MAX], [f64::MAX, f64::MAX]] {
        let mut a = filter(params.clone(), ensemble.clone());
        let mut b = filter(params.clone(), ensemble.clone());
        let oa = a.step(Some(&far)).unwrap();
        let ob = b.step(None).unwrap();
        assert_eq!(oa.status, Status::Outlier, "{far:?}");
        assert_eq!(oa.nis, f64::MAX, "{far:?}");
        assert_eq!(bits(a.ensemble()), bits(b.ensemble()));
        assert_eq!(output_bits(&oa).1[1..], output_bits(&ob).1[1..]);
    }
}

#[test]
fn an_observation_far_outside_the_ensemble_is_gated_as_an_outlier() {
    let mut settings = noisy_settings();
    settings.gate = Some(GATE);
    let (params, ensemble) = family_model(2, &settings);
    let mut a = filter(params.clone(), ensemble.clone());
    let mut b = filter(params.clone(), ensemble.clone());
    let ys = replay(
        Demo {
            len: 180,
            variation: -0.2,
        },
        12,
    );
    for y in &ys[..30] {
        a.predict();
        let (expected, _, _) = nis_by_hand(&a, *y);
        let (status, nis) = a.update(y).unwrap();
        assert_eq!(status, Status::Accepted);
        assert!(
            (nis - expected).abs() < NIS_TOLERANCE * expected,
            "{nis} vs {expected}"
        );
        b.step(Some(y)).unwrap();
    }
    assert_eq!(bits(a.ensemble()), bits(b.ensemble()));

    // `b` predicts only; `a` sees a sample 100 sd of S away on dof 0.
    let ob = b.step(None).unwrap();
    assert_eq!((ob.status, ob.nis), (Status::Missing, 0.0));
    let (_, mean, s) = nis_by_hand(&b, [0.0; 2]);
    let far = [mean[0] + 100.0 * s[0].sqrt(), mean[1]];
    let (expected, _, _) = nis_by_hand(&b, far);
    assert!(expected > 1e4);
    let oa = a.step(Some(&far)).unwrap();
    assert_eq!(oa.status, Status::Outlier);
    assert!((oa.nis - expected).abs() < NIS_TOLERANCE * expected);
    assert_eq!(bits(a.ensemble()), bits(b.ensemble()));
    assert_eq!(output_bits(&oa).1[1..], output_bits(&ob).1[1..]);
    // The rejected update drew nothing: the two stay identical.
    for y in &ys[31..50] {
        let (oa, ob) = (a.step(Some(y)).unwrap(), b.step(Some(y)).unwrap());
        assert_eq!(output_bits(&oa), output_bits(&ob));
    }

    // Without a gate the same sample is taken, and reported with the same NIS.
    let mut open = params;
    open.gate = None;
    let mut c = filter(open, ensemble);
    for y in &ys[..30] {
        c.step(Some(y)).unwrap();
    }
    let oc = c.step(Some(&far)).unwrap();
    assert_eq!(oc.status, Status::Accepted);
    assert_eq!(oc.nis.to_bits(), oa.nis.to_bits());
}

// ---------------------------------------------------------------------------------------------
// Phase running past the end of the demonstrations

#[test]
fn phase_and_velocity_stay_in_range_when_the_motion_runs_past_the_demonstrations() {
    let settings = tracking_settings();
    let (params, ensemble) = family_model(2, &settings);
    let (vmin, vmax) = (params.phase_velocity_min, params.phase_velocity_max);
    let mut f = filter(params, ensemble);
    let ys = replay(
        Demo {
            len: 150,
            variation: 0.3,
        },
        7,
    );
    let (last, before) = (ys[ys.len() - 1], ys[ys.len() - 2]);
    // The demo, then its last motion carried on well past the end.
    let extra = (1..=60).map(|k| {
        let k = k as f64;
        [
            last[0] + k * (last[0] - before[0]),
            last[1] + k * (last[1] - before[1]),
        ]
    });
    for y in ys.iter().copied().chain(extra) {
        f.predict();
        f.update(&y).unwrap();
        for x in f.members() {
            assert!(
                (0.0..=1.0).contains(&x[PHASE]),
                "a member's phase is {}",
                x[PHASE]
            );
            assert!(
                (vmin..=vmax).contains(&x[PHASE_VELOCITY]),
                "a member's phase velocity is {} outside [{vmin}, {vmax}]",
                x[PHASE_VELOCITY]
            );
        }
        let out = f.estimate(Status::Accepted, 0.0);
        assert!(out.phase <= 1.0 && out.phase.is_finite());
    }
}

// ---------------------------------------------------------------------------------------------
// 9. Relaxation to the prior perturbations

/// One update from `x` with `relaxation`, the filter's seed fixed: the members afterwards.
fn updated(params: &tandem_core::Params<f64>, x: &[f64], relaxation: Option<f64>) -> Vec<f64> {
    let params = tandem_core::Params {
        relaxation,
        ..params.clone()
    };
    let mut f = filter_with(params, x.to_vec(), SharedDraws::seed(9));
    f.update(&[0.05, 1.01]).unwrap();
    f.ensemble().to_vec()
}

/// Each entry's mean over the members (`n` values each).
fn entry_means(x: &[f64], n: usize) -> Vec<f64> {
    let e = (x.len() / n) as f64;
    (0..n)
        .map(|i| x.iter().skip(i).step_by(n).sum::<f64>() / e)
        .collect()
}

#[test]
fn relaxation_blends_the_deviations_before_and_after_the_update() {
    let (params, mut x) = family_model_long();
    let n = params.layout.state_len();
    // Spread phases, so that the phase moves the members apart in the update too.
    for (j, m) in x.chunks_exact_mut(n).enumerate() {
        m[PHASE] = 0.3 + 0.002 * j as f64;
    }
    let plain = updated(&params, &x, None);
    let (before, after) = (entry_means(&x, n), entry_means(&plain, n));
    for alpha in [0.4, 1.0] {
        let relaxed = updated(&params, &x, Some(alpha));
        let mean = entry_means(&relaxed, n);
        let mut moved = 0.0f64;
        // The phase and its velocity are put back into their ranges after the update: the
        // rest, the LMO and the weights.
        for i in 2..n {
            assert!(
                (mean[i] - after[i]).abs() <= 1e-12 * (1.0 + after[i].abs()),
                "α {alpha}, entry {i}: mean {} against {}",
                mean[i],
                after[i]
            );
            for j in 0..plain.len() / n {
                let (prior, post) = (x[j * n + i] - before[i], plain[j * n + i] - after[i]);
                let want = alpha * prior + (1.0 - alpha) * post;
                let got = relaxed[j * n + i] - mean[i];
                assert!(
                    (got - want).abs() <= 1e-10 * (1.0 + prior.abs() + post.abs()),
                    "α {alpha}, member {j}, entry {i}: {got}, want {want}"
                );
                moved = moved.max((post - prior).abs());
            }
        }
        // Not vacuous: the update moved the deviations.
        assert!(moved > 1e-4, "moved {moved}");
    }
}

/// The reason for a relaxation rather than a multiplicative inflation (which session 16 had
/// first, and which made the weights' spread grow as λ^t where the samples do not pull it in:
/// a hand held still after a `ur5` demo had the command drift 0.46 rad, then every update
/// refused as an overflow): it only slows the narrowing. Held still for 3000 samples, every
/// update is taken, no weight's spread passes where it started (a perturbed-observation update
/// may widen an entry by its sampling noise; 1.005³⁰⁰⁰ would be 3·10⁶), and the weights stay
/// far wider than without it.
#[test]
fn a_relaxed_filter_holding_still_narrows_more_slowly_and_keeps_updating() {
    let (params, x) = family_model_long();
    let n = params.layout.state_len();
    let start = params.layout.weights_offset(0);
    // Each weight's sum of squared deviations, and the median of their ratios to the first.
    let spread = |x: &[f64]| -> Vec<f64> {
        let mean = entry_means(x, n);
        (start..n)
            .map(|i| {
                x.iter()
                    .skip(i)
                    .step_by(n)
                    .map(|v| (v - mean[i]).powi(2))
                    .sum::<f64>()
            })
            .collect()
    };
    let median_ratio = |relaxation: Option<f64>| -> f64 {
        let params = tandem_core::Params {
            relaxation,
            ..params.clone()
        };
        let mut f = filter(params, x.clone());
        let first = spread(f.ensemble());
        let mut widest = 0.0f64;
        for k in 0..3000 {
            f.predict();
            let (status, _) = f.update(&[0.05, 1.01]).unwrap();
            assert_eq!(status, Status::Accepted, "{relaxation:?}, sample {k}");
            for (&a, &b) in spread(f.ensemble()).iter().zip(&first) {
                widest = widest.max(a / b);
            }
        }
        // Sums of squares: 1.21 is a standard deviation 1.1 times the first.
        assert!(
            widest < 1.21,
            "{relaxation:?}: a weight's spread grew {widest} times"
        );
        let mut ratios: Vec<f64> = spread(f.ensemble())
            .iter()
            .zip(&first)
            .map(|(a, b)| a / b)
            .collect();
        ratios.sort_by(f64::total_cmp);
        ratios[ratios.len() / 2]
    };
    let (plain, relaxed) = (median_ratio(None), median_ratio(Some(0.9)));
    // Measured: 1.4e-5 and 5.6e-4 of the first.
    assert!(
        relaxed > 10.0 * plain,
        "median spread {relaxed} relaxed against {plain} without"
    );
}

/// A finite sample far off with a huge measurement variance (a model file may carry any finite
/// R): with a relaxation the update stays finite as without. Its sums had overflowed to ∞ and
/// ∞ − ∞ filled every member with NaN, the step `Accepted`.
#[test]
fn a_relaxation_keeps_an_update_on_huge_innovations_finite() {
    let (params, x) = family_model_long();
    for relaxation in [None, Some(0.5f32), Some(1.0)] {
        let mut p = params.cast::<f32>();
        p.measurement_variance = p.measurement_variance.iter().map(|_| 1e31f32).collect();
        p.relaxation = relaxation;
        let mut f = filter(p, x.iter().map(|&v| v as f32).collect());
        f.predict();
        let result = f.update(&[3e37, 3e37]);
        assert!(
            matches!(result, Ok((Status::Accepted, _)) | Err(Error::Overflow)),
            "{relaxation:?}: {result:?}"
        );
        let bad = f.ensemble().iter().filter(|v| !v.is_finite()).count();
        assert_eq!(
            bad, 0,
            "{relaxation:?}: {bad} entries not finite after {result:?}"
        );
    }
}
