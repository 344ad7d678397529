//! Training never writes a model the loader refuses: demo values, fitted weights and LMO terms
//! beyond the model scalar's range (`Real::LIMIT`, ±1e6 for f32) are errors naming the demo,
//! the column and the sample, and the previous model file stays as it was.

use std::path::{Path, PathBuf};
use tandem_host::{cli, io::read_folder, Config, Error, ModelFile};

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
}

/// `text` with the cell of `column` on 1-based line `line` replaced by `value`.
fn with_cell(text: &str, line: usize, column: &str, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let c = lines[0].split(',').position(|h| h == column).unwrap();
    let mut cells: Vec<&str> = lines[line - 1].split(',').collect();
    cells[c] = value;
    lines[line - 1] = cells.join(",");
    lines.join("\n") + "\n"
}

#[test]
fn a_glitch_beyond_the_range_is_refused_and_the_old_model_stays() {
    let source = shared_data().join("handover/train");
    let dir = tempfile::tempdir().unwrap();
    let (good, bad) = (dir.path().join("good"), dir.path().join("bad"));
    for folder in [&good, &bad] {
        std::fs::create_dir(folder).unwrap();
        for i in 1..=4 {
            let name = format!("demo_00{i}.csv");
            std::fs::copy(source.join(&name), folder.join(&name)).unwrap();
        }
    }
    let text = std::fs::read_to_string(source.join("demo_005.csv")).unwrap();
    std::fs::write(good.join("demo_005.csv"), &text).unwrap();
    std::fs::write(
        bad.join("demo_005.csv"),
        with_cell(&text, 11, "baton_y", "100000000"),
    )
    .unwrap();

    let config = Config::built_in("handover").unwrap();
    let out = dir.path().join("model.tdm");
    cli::train(&config, &good, &out).unwrap();
    let before = std::fs::read(&out).unwrap();

    let err = cli::train(&config, &bad, &out).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: column `baton_y`, row 11: 1e8 is beyond the f32 model's range ±1e6; check the \
             units, or for a glitch",
            bad.join("demo_005.csv").display()
        )
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the old model changed"
    );
    ModelFile::read(&out).unwrap();
}

#[test]
fn weights_beyond_the_range_from_values_within_it_are_refused() {
    // intprim's basis by plain least squares: cond(ΦᵀΦ) ≈ 4e10, weights ±1e4 for data ±1. Data
    // in millimetres (±1e3, well within ±1e6) then needs weights beyond the f32 range.
    let mut config = Config::built_in("intprim-handwriting").unwrap();
    config.scalar = "f32".into();
    let mut demos = read_folder(
        &shared_data().join("intprim-handwriting/heldout/train"),
        &config.npy_columns,
        &config.all_columns(),
    )
    .unwrap();
    tandem_host::train(&demos, &config).unwrap();
    let x = demos[0].column_index("x").unwrap();
    for row in &mut demos[3].samples {
        row[x] *= 1000.0;
    }
    let Err(err) = tandem_host::train(&demos, &config) else {
        panic!("trained a model with weights beyond ±1e6");
    };
    assert!(matches!(err, Error::Range { .. }), "{err:?}");
    let err = err.to_string();
    for part in [
        "demo_003.csv: column `x` (space `x`): basis weights up to ",
        "beyond the f32 model's range ±1e6, from values up to ",
        "check the units and for glitches, or raise `ridge`",
    ] {
        assert!(err.contains(part), "{part}: {err}");
    }
}

#[test]
fn lmo_terms_beyond_the_range_are_refused() {
    // One demo's end-effector in the wrong unit (megametres): task values near 1e-6 make the
    // LMO L = q ξᵀ/‖ξ‖² about 1e6, while every value and every weight stays within range.
    let data = tandem_host::datasets::generate_sized("ur5", 7, 8).unwrap();
    let config = Config::built_in("ur5").unwrap();
    let mut demos = data.train;
    tandem_host::train(&demos, &config).unwrap();
    for column in ["ee_x", "ee_y", "ee_z"] {
        let c = demos[2].column_index(column).unwrap();
        for row in &mut demos[2].samples {
            row[c] *= 1e-6;
        }
    }
    let name = demos[2].name.clone();
    let Err(err) = tandem_host::train(&demos, &config) else {
        panic!("trained a model with LMO terms beyond ±1e6");
    };
    let err = err.to_string();
    assert!(
        err.starts_with(&format!("{name}: the LMO term "))
            && err.contains("beyond the f32 model's range ±1e6")
            && err.contains("raise `lmo.ridge`"),
        "{err}"
    );
}
