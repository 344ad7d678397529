//! End to end: train → export → decode → replay → accuracy, determinism, bad input.

use std::path::{Path, PathBuf};
use tandem_host::{
    cli, datasets, firmware,
    io::{read_folder, Cells},
    train, Config, Error, ModelFile,
};

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
}

/// Euclidean error of the baton position over the second half of a demo.
fn second_half_error(pred: &[Vec<f64>], truth: &[Vec<f64>]) -> f64 {
    let h = truth.len() / 2;
    let n = truth.len() - h;
    (h..truth.len())
        .map(|k| {
            pred[k]
                .iter()
                .zip(&truth[k])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .sum::<f64>()
        / n as f64
}

#[test]
fn handover_train_then_infer_beats_the_training_mean() {
    let dir = tempfile::tempdir().unwrap();
    let all = shared_data().join("handover/train");
    // Hold out every fifth demo: train on the rest through the CLI path.
    let train_dir = dir.path().join("train");
    std::fs::create_dir(&train_dir).unwrap();
    let mut held_out = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(&all)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    for (i, f) in files.iter().enumerate() {
        if i % 5 == 4 {
            held_out.push(f.clone());
        } else {
            std::fs::copy(f, train_dir.join(f.file_name().unwrap())).unwrap();
        }
    }
    let config = Config::built_in("handover").unwrap();
    let model_path = dir.path().join("handover.tdm");
    let summary = cli::train(&config, &train_dir, &model_path).unwrap();
    assert!(summary.contains("N = 132"), "{summary}");

    let demos = read_folder(&train_dir, &config.npy_columns, &config.all_columns()).unwrap();
    let model = train(&demos, &config).unwrap();
    let mean = tandem_host::eval::mean_trajectory(&model, 801).task;

    let (mut filter_err, mut mean_err) = (0.0, 0.0);
    for path in held_out.iter().take(3) {
        let out = dir.path().join("pred.csv");
        let mut sink = Vec::new();
        cli::infer(
            &model_path,
            path,
            &cli::InferOutputs {
                out: Some(&out),
                ..Default::default()
            },
            &mut sink,
        )
        .unwrap();
        // The prediction CSV has a text `status` column: pick the three columns by hand.
        let text = std::fs::read_to_string(&out).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let idx: Vec<usize> = ["task_baton_x", "task_baton_y", "task_baton_z"]
            .iter()
            .map(|c| header.iter().position(|h| h == c).unwrap())
            .collect();
        let est: Vec<Vec<f64>> = lines
            .map(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                idx.iter().map(|&i| cells[i].parse().unwrap()).collect()
            })
            .collect();
        let demo = tandem_host::io::read_csv(path, Cells::Required).unwrap();
        let truth: Vec<Vec<f64>> = demo
            .samples
            .iter()
            .map(|r| {
                ["baton_x", "baton_y", "baton_z"]
                    .iter()
                    .map(|c| r[demo.column_index(c).unwrap()])
                    .collect()
            })
            .collect();
        filter_err += second_half_error(&est, &truth);
        mean_err += second_half_error(&mean, &truth);
    }
    // Measured: about 0.02 m against 0.05 m; the filter must at least beat the mean clearly.
    assert!(
        filter_err < 0.8 * mean_err,
        "filter {filter_err} vs mean {mean_err}"
    );
}

#[test]
fn model_file_round_trips_bit_for_bit_and_detects_damage() {
    let data = datasets::generate_sized("ur5", 7, 12).unwrap();
    let config = Config::built_in("ur5").unwrap();
    let model = train(&data.train, &config).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.tdm");
    model.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes, model.to_bytes::<f32>().unwrap());
    let file = ModelFile::read(&path).unwrap();
    assert_eq!(file.bytes, bytes);
    for at in [0, 40, bytes.len() / 2, bytes.len() - 1] {
        let mut bad = bytes.clone();
        bad[at] ^= 0x10;
        match ModelFile::from_bytes(bad, &path) {
            Err(Error::Model {
                source: tandem_core::Error::Checksum,
                ..
            }) => {}
            other => panic!("byte {at}: {other:?}"),
        }
    }
    // Training twice gives the same file: everything is seeded.
    assert_eq!(
        train(&data.train, &config)
            .unwrap()
            .to_bytes::<f32>()
            .unwrap(),
        bytes
    );
}

/// The LMO map's own accuracy is scored next to the fused command's: on ur5 it is far worse
/// than the command (the fusion weighs it little), which the LMO-order figure had hidden by
/// plotting only the fused command (flat over the orders).
#[test]
fn eval_scores_the_lmo_map_alone_next_to_the_fused_command() {
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 12).unwrap();
    let config = Config::built_in("ur5").unwrap();
    let eval =
        tandem_host::eval::evaluate(&config, "t", &data.train, &data.test, false, &|_| {}).unwrap();
    let fusion = &eval.methods["fusion"];
    let (command, mapped) = (fusion.joint_mae.unwrap(), fusion.mapped_joint_mae.unwrap());
    assert!(mapped > 3.0 * command, "map {mapped} vs command {command}");
    // Methods without an LMO map have none.
    assert_eq!(eval.methods["ekf"].mapped_joint_mae, None);
    assert_eq!(eval.methods["mean"].mapped_joint_mae, None);
}

#[test]
fn firmware_replay_tracks_the_joints_and_matches_the_host_bit_for_bit() {
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 20).unwrap();
    let config = Config::built_in("ur5").unwrap();
    let model = train(&data.train, &config).unwrap();
    let bytes = model.to_bytes::<f32>().unwrap();
    let a = firmware::replay(&bytes, &config, &data.test[0]).unwrap();
    let b = firmware::replay(&bytes, &config, &data.test[0]).unwrap();
    assert_eq!(a.fault, 0);
    assert_eq!(a.sent as usize, data.test[0].len());
    assert!(a.bit_identical(), "firmware and host filter differ");
    assert_eq!(
        a.commands.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.commands.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // Stated bound: mean absolute joint error under 0.05 rad (measured about 0.015 on the
    // 60-demo set).
    assert!(a.joint_mae() < 0.05, "joint MAE {}", a.joint_mae());

    // The f64 host filter agrees with the f32 firmware within 0.01 rad on average.
    let mut host64 = model.filter::<f64>().unwrap();
    let s = tandem_host::infer::observed_rows(
        &data.test[0],
        &config.observed_columns(),
        Path::new("t"),
    )
    .unwrap();
    let out = tandem_host::infer::run(&mut host64, &s, Path::new("t")).unwrap();
    let f64_cmds: Vec<f64> = out.iter().flat_map(|o| o.fused.mean().to_vec()).collect();
    let diff = f64_cmds
        .iter()
        .zip(&a.commands)
        .map(|(x, y)| (x - f64::from(*y)).abs())
        .sum::<f64>()
        / f64_cmds.len() as f64;
    assert!(diff < 0.01, "f32 firmware vs f64 host: {diff}");
}

#[test]
fn demo_runs_at_reduced_size_and_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let text = cli::demo(dir.path(), 12).unwrap();
    assert!(
        text.contains("fusion") && text.contains("bit-identical"),
        "{text}"
    );
    // The dataset as `tandem eval --config ur5` names it (it had said only "ur5 (generated)").
    assert!(
        text.starts_with("dataset: ur5 (generated, seed 2023)\n"),
        "{text}"
    );
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for figure in [
        "observed.svg",
        "task.svg",
        "trajectory.svg",
        "phase.svg",
        "error-by-fraction.svg",
        "lmo-order.svg",
        "time.svg",
    ] {
        assert!(
            report.contains(&format!("]({figure})")),
            "{figure} not linked"
        );
        let svg = std::fs::read_to_string(dir.path().join(figure)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>"),
            "{figure}"
        );
    }
}

#[test]
fn bad_inputs_give_clear_errors_and_leave_no_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.tdm");
    let config = Config::built_in("handwriting").unwrap();
    // Empty folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert!(matches!(
        cli::train(&config, &empty, &out),
        Err(Error::EmptyFolder { .. })
    ));
    // A missing column.
    let demos = dir.path().join("demos");
    std::fs::create_dir(&demos).unwrap();
    let rows: String = (0..40).map(|k| format!("{k},{}\n", k * 2)).collect();
    std::fs::write(demos.join("a.csv"), format!("x,y\n{rows}")).unwrap();
    let err = cli::train(&config, &demos, &out).unwrap_err().to_string();
    assert!(
        err.contains("missing column `z`") && err.contains('a'),
        "{err}"
    );
    // Too short for the basis.
    std::fs::write(demos.join("a.csv"), "x,y,z\n1,2,3\n2,3,4\n").unwrap();
    assert!(matches!(
        cli::train(&config, &demos, &out),
        Err(Error::TooShort { .. })
    ));
    // A non-finite value names row and column.
    std::fs::write(
        demos.join("a.csv"),
        format!("x,y,z\n{}1,nan,2\n", "0,0,0\n".repeat(20)),
    )
    .unwrap();
    let err = cli::train(&config, &demos, &out).unwrap_err().to_string();
    assert!(err.contains("row 22") && err.contains("`y`"), "{err}");
    assert!(!out.exists(), "a failed run left a model file");
    // A truncated model file.
    std::fs::write(&out, [b'T', b'N', b'D', b'M', 1, 0]).unwrap();
    assert!(matches!(
        ModelFile::read(&out),
        Err(Error::Model {
            source: tandem_core::Error::Truncated,
            ..
        })
    ));
}

#[test]
fn the_first_sample_meets_every_member_at_phase_zero() {
    // The filter predicts before it updates: a freshly trained member must reach δ = 0, the
    // phase of a demo's first sample, after that first predict, not δ = δ̇.
    let data = datasets::generate_sized("ur5", 5, 6).unwrap();
    let mut config = Config::built_in("ur5").unwrap();
    config.noise.phase = 0.0;
    let model = train(&data.train, &config).unwrap();
    let mut filter = model.filter::<f64>().unwrap();
    filter.predict();
    for x in filter.members() {
        assert_eq!(x[tandem_core::PHASE], 0.0);
        assert!(x[tandem_core::PHASE_VELOCITY] > 0.0);
    }
}

#[test]
fn intprim_handwriting_heldout_against_intprims_enkf_figures() {
    // The intprim library's EnKF on this split, by the protocol of shared/data/README.md:
    // forecast RMSE of x 0.0872, phase MAE |t/T − δ̂| 0.0072. tandem by the same protocol:
    // 0.0767 and 0.0082 (seed 2023). The forecast grid had been shifted one sample later than
    // the protocol's, and the phase scored as k/(T−1): 0.0120 and 0.0010, which were not like
    // for like; then the one-sample forecast after sample T − 2 had sat at phase 1, where
    // intprim's np.linspace(δ̂, 1, 1) puts it at δ̂: 0.0736.
    let root = shared_data().join("intprim-handwriting/heldout");
    let config = Config::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/intprim-handwriting.toml"
    )))
    .unwrap();
    let eval = cli::eval(
        &config,
        Some(&root.join("train")),
        Some(&root.join("test")),
        true,
        config.seed,
        1,
    )
    .unwrap();
    let enkf = &eval.methods["enkf"];
    let (rmse, phase) = (
        enkf.forecast_rmse.unwrap(),
        enkf.forecast_phase_mae.unwrap(),
    );
    assert!((0.0761..0.0773).contains(&rmse), "forecast RMSE {rmse}");
    assert!(rmse <= 0.0872, "forecast RMSE {rmse}");
    // Behind intprim's 0.0072 on this figure.
    assert!(
        (0.0078..0.0086).contains(&phase),
        "forecast phase MAE {phase}"
    );
    // Pooled over every (t, demo) pair, the other reading of "averaged over all t, all test
    // demos": 0.0624 / 0.0067, ahead of intprim's EnKF on both (the per-demo means weigh the
    // short demos, whose errors are 2-3x larger, as much as the long ones).
    let (pooled_rmse, pooled_phase) = (
        enkf.forecast_rmse_pooled.unwrap(),
        enkf.forecast_phase_mae_pooled.unwrap(),
    );
    assert!(
        (0.0615..0.0633).contains(&pooled_rmse),
        "pooled forecast RMSE {pooled_rmse}"
    );
    assert!(
        (0.0063..0.0071).contains(&pooled_phase),
        "pooled forecast phase MAE {pooled_phase}"
    );
    assert!(pooled_phase < 0.0072 && pooled_rmse < rmse);
}

#[test]
fn bench_reports_the_models_sizes_and_the_ekf_on_the_same_model() {
    let config = Config::built_in("handwriting").expect("config");
    let data = datasets::generate("handwriting", datasets::DEFAULT_SEED).expect("data");
    let model = train(&data.train, &config).expect("train");
    let f = cli::bench(None, Some(&config), 30, Some(30)).expect("bench");
    assert_eq!((f.n, f.e, f.m), (model.n(), model.e(), model.m()));
    assert_eq!(f.scalar, "f32");
    assert!(f.step_us > 0.0 && f.step_us <= f.step_us_p90);
    let (ekf, ratio) = (f.ekf_step_us.expect("ekf"), f.ekf_ratio.expect("ratio"));
    assert!(ekf > 0.0 && (ratio - ekf / f.step_us).abs() < 1e-12);
    let paired = f.ekf_ratio_paired.expect("paired ratio");
    assert!(paired.is_finite() && paired > 0.0, "{paired}");

    // A model file has no training covariance: --ekf is refused, and plain timing works.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("hw.tdm");
    model.save(&path).expect("save");
    let err = cli::bench(Some(&path), None, 10, Some(10)).expect_err("--ekf with a model");
    assert!(
        matches!(err, Error::Usage(ref m) if m.contains("--config")),
        "{err}"
    );
    let f = cli::bench(Some(&path), None, 10, None).expect("bench a file");
    assert!(f.ekf_step_us.is_none() && f.step_us > 0.0);
}
