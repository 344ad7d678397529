//! Inputs the `step_samples` fuzz target (fuzz/fuzz_targets/step_samples.rs) found, minimised
//! and kept in fuzz/regressions/step_samples/, replayed here as plain call sequences.
//!
//! All three were found on 903d4bf/b094bde (before 45325ef), with `Real::LIMIT` = 1e30 for
//! f32 bounding only the *increment* of an update: one accepted update on a huge but finite
//! sample moved the phase (and the LMO terms) of the board's ur5 model to ~1e19–1e26; the
//! next predict clamps the phase back into [0, 1], so the phase advance handed to the LMO
//! Taylor step is that huge value, and L ← L + L'·Δδ overflowed to ±inf (state entry 2, the
//! first LMO entry). From then on the ensemble, and every output, was non-finite.

use tandem_core::{Error, Filter, Output, Pcg32};

static MODEL: &[u8] = include_bytes!("../../board/assets/model.tdm");

type Vecs = (Vec<f32>, Vec<f32>, Vec<f32>);

fn ur5() -> Filter<f32, Vecs, Pcg32> {
    let (n, e, m) = (158, 45, 3);
    Filter::from_model(
        MODEL,
        (vec![0.0; n * e], vec![0.0; e * m], vec![0.0; m * n]),
    )
    .expect("board/assets/model.tdm decodes")
}

/// What the fuzz target asserts after every call.
fn check(k: usize, filter: &Filter<f32, Vecs, Pcg32>, result: Result<Output<f32>, Error>) {
    if let Ok(out) = result {
        for v in [out.phase, out.phase_var, out.phase_velocity]
            .iter()
            .chain(out.fused.mean())
            .chain(out.fused.var())
        {
            assert!(v.is_finite(), "call {k}: non-finite output {v} in {out:?}");
        }
    }
    if let Some(i) = filter.ensemble().iter().position(|v| !v.is_finite()) {
        panic!(
            "call {k}: ensemble value {i} is {} ({result:?})",
            filter.ensemble()[i]
        );
    }
}

/// `None` is `step(None)`.
fn replay(samples: &[Option<[f32; 3]>]) {
    let mut filter = ur5();
    for (k, sample) in samples.iter().enumerate() {
        let result = filter.step(sample.as_ref().map(|s| &s[..]));
        check(k, &filter, result);
    }
}

/// fuzz/regressions/step_samples/ur5_1e21_then_predict
#[test]
fn huge_observation_then_predict_keeps_state_finite() {
    replay(&[Some([1e21, -0.0, -0.0]), None]);
}

/// fuzz/regressions/step_samples/ur5_neg1e28_then_predict
#[test]
fn huge_negative_observation_then_predict_keeps_state_finite() {
    replay(&[Some([0.0, 0.0, -1e28]), None]);
}

/// fuzz/regressions/step_samples/ur5_neg1e23_then_update
#[test]
fn huge_observation_then_update_keeps_state_finite() {
    replay(&[
        Some([-f32::MIN_POSITIVE, -1e23, -2.0]),
        Some([0.0, 0.0, 0.0]),
    ]);
}
