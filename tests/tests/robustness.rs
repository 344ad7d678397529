//! Innovation gating against tracker jumps, and a filter that stays finite on wild input.

use std::path::Path;
use tandem_core::Status;
use tandem_host::{datasets, infer, train, Config};

/// Runs the f32 host filter of `config` over rows; returns fused commands and statuses.
fn replay(
    config: &Config,
    train_set: &[tandem_host::Demo],
    rows: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<Status>) {
    let model = train(train_set, config).unwrap();
    let mut filter = model.filter::<f32>().unwrap();
    let out = infer::run(&mut filter, rows, Path::new("t")).unwrap();
    (
        out.iter()
            .map(|o| o.fused.mean().iter().map(|&v| f64::from(v)).collect())
            .collect(),
        out.iter().map(|o| o.status).collect(),
    )
}

/// The largest absolute difference between two runs of commands.
fn largest_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn gated_filter_rides_out_tracker_jumps() {
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 20).unwrap();
    let mut config = Config::built_in("ur5").unwrap();
    config.filter.gate = 30.0;
    let demo = &data.test[0];
    let clean = infer::observed_rows(demo, &config.observed_columns(), Path::new("t")).unwrap();
    // Real skeleton tracking jumps by more than 10 cm between samples: inject 15 cm jumps,
    // each lasting 3 samples, every 40 samples.
    let mut jumpy = clean.clone();
    // The same replay with those samples simply missing: a rejected outlier is a predict-only
    // step that draws no perturbations, so a perfect gate gives exactly this replay.
    let mut dropped = clean.clone();
    let mut injected = 0;
    for start in (20..jumpy.len()).step_by(40) {
        for k in start..(start + 3).min(jumpy.len()) {
            jumpy[k][0] += 0.15;
            jumpy[k][2] -= 0.05;
            dropped[k] = vec![f64::NAN; 3];
            injected += 1;
        }
    }
    let (reference, _) = replay(&config, &data.train, &dropped);
    let (commands, status) = replay(&config, &data.train, &jumpy);
    let outliers = status.iter().filter(|s| **s == Status::Outlier).count();
    assert!(
        outliers >= injected * 9 / 10,
        "{outliers} outliers of {injected} jumps"
    );
    let deviation = largest_difference(&commands, &reference);
    // Stated bound: within 1e-6 rad of the replay without the jumped samples (measured: 0).
    assert!(deviation < 1e-6, "largest deviation {deviation} rad");

    // Without the gate the same jumps pull the command much further.
    config.filter.gate = 0.0;
    let (ungated, _) = replay(&config, &data.train, &jumpy);
    let (reference, _) = replay(&config, &data.train, &dropped);
    let ungated_dev = largest_difference(&ungated, &reference);
    assert!(
        ungated_dev > 0.01,
        "the jumps should move an ungated filter: {ungated_dev}"
    );
}

#[test]
fn observations_far_outside_the_demos_never_give_nan() {
    let data = datasets::generate_sized("ur5", 3, 12).unwrap();
    let config = Config::built_in("ur5").unwrap();
    let rows: Vec<Vec<f64>> = (0..300)
        .map(|k| {
            let s = [1e3, -1e6, 1e-30, 3e7][k % 4];
            vec![s, -s, s * 0.5]
        })
        .collect();
    let (commands, _) = replay(&config, &data.train, &rows);
    assert!(commands.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn demos_constant_in_a_dof_train_and_replay_finitely() {
    let mut data = datasets::generate_sized("ur5", 4, 12).unwrap();
    let config = Config::built_in("ur5").unwrap();
    // One observed column and one task column never move, in every demo and in the test.
    let observed = config.observed_columns();
    let demo = &data.train[0];
    let still = [
        demo.column_index(&observed[2]).unwrap(),
        demo.column_index(&config.spaces[1].columns[0]).unwrap(),
    ];
    for demo in data.train.iter_mut().chain(data.test.iter_mut()) {
        for row in &mut demo.samples {
            for &c in &still {
                row[c] = 0.25;
            }
        }
    }
    let rows = infer::observed_rows(&data.test[0], &observed, Path::new("t")).unwrap();
    let (commands, statuses) = replay(&config, &data.train, &rows);
    assert!(commands.iter().flatten().all(|v| v.is_finite()));
    let accepted = statuses.iter().filter(|&&s| s == Status::Accepted).count();
    assert!(
        accepted > rows.len() / 2,
        "{accepted} of {} accepted",
        rows.len()
    );
}
