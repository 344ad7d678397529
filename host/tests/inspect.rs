//! `tandem inspect` on small trained models: the settings the file keeps (rate, process noise,
//! seed, fusion in the config's spelling), the training-only keys it does not keep, a space
//! table aligned to its longest name, and whether the shipped board image takes the model.

use std::path::Path;
use tandem_host::{board, cli, datasets, train, Config, Model};

/// `configs/ur5.toml` with each `(from, to)` replaced, trained on 6 generated ur5 demos and
/// saved in `dir`; `tandem inspect`'s text of the file.
fn inspect_ur5(dir: &Path, edits: &[(&str, &str)]) -> String {
    inspect_ur5_with(dir, edits, |_| {})
}

/// As [`inspect_ur5`], with `change` made to the trained model before it is saved (a value a
/// config file may no longer give, as in a model file written before; training checks its
/// config as parsing does).
fn inspect_ur5_with(dir: &Path, edits: &[(&str, &str)], change: fn(&mut Model)) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut text = std::fs::read_to_string(root.join("configs/ur5.toml")).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "`{from}` not in ur5.toml");
        text = text.replacen(from, to, 1);
    }
    let config = Config::parse(&text, Path::new("ur5-edited.toml")).unwrap();
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 6).unwrap();
    let path = dir.join("m.tdm");
    let mut model = train::train(&data.train, &config).unwrap();
    change(&mut model);
    model.save(&path).unwrap();
    cli::inspect(&path).unwrap()
}

/// The line of `text` that starts with `key`.
fn line<'a>(text: &'a str, key: &str) -> &'a str {
    text.lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` line in:\n{text}"))
}

#[test]
fn inspect_shows_the_stored_settings_and_that_the_ur5_model_fits_the_shipped_board() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(dir.path(), &[]);
    assert_eq!(line(&text, "rate"), "rate         120 Hz");
    let process = line(&text, "process sd");
    for part in ["phase 0", "phase velocity ", "lmo 0", "per sample"] {
        assert!(process.contains(part), "`{part}` not in {process}");
    }
    assert_eq!(line(&text, "seed"), "seed         2023");
    assert_eq!(line(&text, "fusion"), "fusion       diagonal");
    let kept = line(&text, "not kept");
    for key in [
        "ridge",
        "lmo.ridge",
        "measurement_scale",
        "measurement_floor",
    ] {
        assert!(kept.contains(key), "`{key}` not in {kept}");
    }
    let verdict = line(&text, "board image");
    assert!(
        verdict.contains("the shipped image takes this model as is"),
        "{text}"
    );
    assert!(verdict.contains("Storage<f32, 158, 45, 3>"), "{verdict}");
}

#[test]
fn inspect_prints_a_huge_gate_or_rate_in_exponent_form_not_in_300_digits() {
    let dir = tempfile::tempdir().unwrap();
    // An f64 model holds a gate of 1e300; a model file written before rate_hz was bounded (in
    // format version 2, whose body does not say the rate) may hold a rate of 1e300 in its
    // metadata. Each printed all its digits.
    let text = inspect_ur5_with(
        dir.path(),
        &[
            ("scalar = \"f32\"", "scalar = \"f64\""),
            ("[lmo]", "[filter]\ngate = 1e300\n\n[lmo]"),
        ],
        |m| {
            m.config.rate_hz = 1e300;
            m.params.rate_millihertz = None;
        },
    );
    assert_eq!(line(&text, "gate"), "gate         1e300");
    // A model without a gate is said to take glitches in full.
    let plain = inspect_ur5(dir.path(), &[]);
    assert!(
        line(&plain, "gate").starts_with("gate         off (every finite sample is taken in full"),
        "{plain}"
    );
    assert_eq!(line(&text, "rate"), "rate         1e300 Hz");
    assert!(
        text.contains(
            "- trained at 1e300 Hz: the image's loop steps the filter at 120 Hz, and its \
             RATE_HZ (board/src/size.rs) is a whole number of Hz"
        ),
        "{text}"
    );
    assert!(text.lines().all(|l| l.len() < 300), "{text}");
    // Small values, too: a gate of 1e-300 is not 300 zeros (a config may no longer give one:
    // it would reject every sample).
    let text = inspect_ur5_with(
        dir.path(),
        &[("scalar = \"f32\"", "scalar = \"f64\"")],
        |m| {
            m.config.filter.gate = 1e-300;
            m.params.gate = Some(1e-300);
        },
    );
    assert_eq!(line(&text, "gate"), "gate         1e-300");
    // A rate the board's whole-Hz RATE_HZ cannot be set to is not offered as one.
    let text = inspect_ur5(dir.path(), &[("rate_hz = 120", "rate_hz = 29.97")]);
    assert!(text.contains("- trained at 29.97 Hz: "), "{text}");
    assert!(!text.contains("RATE_HZ = 29.97"), "{text}");
    // The nearest whole Hz is within the firmware's 1 %: offered.
    assert!(
        text.contains("rebuild board/ with RATE_HZ = 30 in board/src/size.rs"),
        "{text}"
    );
}

#[test]
fn inspect_says_what_the_full_fusion_costs_on_the_board() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(
        dir.path(),
        &[("[lmo]", "[filter]\nfusion = \"full\"\n\n[lmo]")],
    );
    let verdict = line(&text, "board image");
    assert!(
        verdict.contains("the shipped image takes this model as is"),
        "{verdict}"
    );
    assert!(
        verdict.contains(
            "but with fusion = \"full\" a step takes about 432,244 instructions there (3.3 ms at \
             168 MHz and 1.3 cycles an instruction), over the 300,000 budget the image is held \
             to (diagonal: 259,096), and 11 KiB of stack"
        ),
        "{verdict}"
    );
}

#[test]
fn inspect_shows_the_relaxation() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(dir.path(), &[]);
    assert_eq!(line(&text, "relaxation"), "relaxation   off");
    let text = inspect_ur5(
        dir.path(),
        &[("[lmo]", "[filter]\nrelaxation = 0.5\n\n[lmo]")],
    );
    assert_eq!(
        line(&text, "relaxation"),
        "relaxation   0.5 (each update keeps this share of the members' deviations from their \
         mean as they were before it, the rest as the EnKF's update makes them)"
    );
    // It costs the board next to nothing: the image takes the model as it does without.
    assert!(
        line(&text, "board image").contains("the shipped image takes this model as is"),
        "{text}"
    );
}

#[test]
fn inspect_says_what_to_change_for_a_model_the_board_image_cannot_take() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(
        dir.path(),
        &[
            ("scalar = \"f32\"", "scalar = \"f64\""),
            ("ensemble = 45", "ensemble = 10"),
            ("rate_hz = 120", "rate_hz = 60"),
            ("name = \"object\"", "name = \"baton-orientation-long\""),
            ("[lmo]", "[filter]\nfusion = \"full\"\n\n[lmo]"),
        ],
    );
    assert_eq!(line(&text, "fusion"), "fusion       full");
    let verdict = text
        .split_once("board image")
        .map(|(_, rest)| rest)
        .unwrap_or_else(|| panic!("no verdict in:\n{text}"));
    for part in [
        "the shipped image cannot take this model",
        "f64: the board runs f32 models only",
        "scalar = \"f32\"",
        "E = 10",
        "Storage<f32, 158, 10, 3>",
        // 14 KiB with the diagonal fusion's stack; the full fusion's is 5 KiB deeper.
        "of RAM, about 20 KiB with the rest of the image, of the board's 128 KiB",
        // (128 KiB − 20,048 B) / (6 joints · 4 B): what is left for the replay's record.
        "then has room for about 4626 samples of its recording",
        "fusion = \"full\": a step takes about 432,244 instructions there",
        "fusion = \"diagonal\" fits the budget",
        "60 Hz",
        "RATE_HZ",
    ] {
        assert!(verdict.contains(part), "`{part}` not in:\n{text}");
    }
    assert!(!text.contains("Storage<f64"), "{text}");
    // Every space row has its role, dofs and columns in the same character column.
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("space")).collect();
    assert_eq!(rows.len(), 3, "{text}");
    for word in ["dofs", "["] {
        let at: Vec<usize> = rows
            .iter()
            .map(|r| r[..r.find(word).unwrap()].chars().count())
            .collect();
        assert!(
            at.windows(2).all(|w| w[0] == w[1]),
            "`{word}` at {at:?}:\n{text}"
        );
    }
}

/// A model too big for the board's RAM: the largest ensemble that fits is named (it had said
/// only "train fewer members").
#[test]
fn inspect_names_the_largest_ensemble_the_board_has_room_for() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(dir.path(), &[("ensemble = 45", "ensemble = 200")]);
    let verdict = text.split_once("board image").unwrap().1;
    // E = 190: 4·(190·158 + 190·3 + 3·158) + 6,476 = 130,732 B of 131,072; E = 191 is over.
    assert!(
        verdict.contains("more than the board's 128 KiB: train fewer members (`ensemble`: at most 190 fit at this N, leaving the replay image room for about 14 recorded samples)"),
        "{text}"
    );
}

#[test]
fn inspect_says_a_model_without_a_joint_space_cannot_drive_the_board() {
    let dir = tempfile::tempdir().unwrap();
    let text = inspect_ur5(
        dir.path(),
        &[
            (
                "[[space]]\nname = \"joints\"\nrole = \"joint\"",
                "[[space]]\nname = \"joints\"\nrole = \"other\"",
            ),
            ("[lmo]\norder = 2", ""),
        ],
    );
    let verdict = text.split_once("board image").unwrap().1;
    assert!(verdict.contains("no joint space"), "{text}");
}

/// A model file without names (written by tandem-core alone) lists its spaces counted from 1,
/// as the config's errors count them (it had said `space 0`).
#[test]
fn inspect_counts_unnamed_spaces_from_one() {
    let dir = tempfile::tempdir().unwrap();
    let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 6).unwrap();
    let model = train::train(&data.train, &Config::built_in("ur5").unwrap()).unwrap();
    let params: tandem_core::Params<f32> = model.params.cast();
    let ensemble: Vec<f32> = model.ensemble.iter().map(|&v| v as f32).collect();
    let mut bytes = vec![0u8; tandem_core::model::encoded_len(&params).unwrap()];
    let len = tandem_core::model::encode(&params, &ensemble, &mut bytes).unwrap();
    bytes.truncate(len);
    let path = dir.path().join("bare.tdm");
    std::fs::write(&path, bytes).unwrap();
    let text = cli::inspect(&path).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("space")).collect();
    assert_eq!(rows.len(), 3, "{text}");
    for (k, row) in rows.iter().enumerate() {
        assert!(
            row.split_whitespace().nth(2) == Some(&(k + 1).to_string()),
            "{row}\n{text}"
        );
    }
}

/// The board's sizes as `inspect` knows them are those `board/` is built with.
#[test]
fn the_board_sizes_inspect_checks_against_are_the_board_images() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let main = std::fs::read_to_string(root.join("board/src/size.rs")).unwrap();
    for (name, value) in [
        ("N", board::N),
        ("E", board::E),
        ("M", board::M),
        ("JOINTS", board::JOINTS),
        ("RATE_HZ", board::RATE_HZ as usize),
    ] {
        let decl = main
            .lines()
            .find(|l| l.starts_with(&format!("pub const {name}: ")))
            .unwrap_or_else(|| panic!("no `const {name}` in board/src/size.rs"));
        assert!(
            decl.ends_with(&format!(" = {value};")),
            "{decl}, inspect has {value}"
        );
    }
    let image = std::fs::read_to_string(root.join("board/src/main.rs")).unwrap();
    assert!(image.contains("Storage<f32, N, E, M>"));
    assert!(image.contains("use size::{E, JOINTS, M, N, RATE_HZ};"));
    // make_assets replays through the image's sizes, not copies of them.
    let assets =
        std::fs::read_to_string(root.join("firmware-sim/examples/make_assets.rs")).unwrap();
    assert!(assets.contains("#[path = \"../../board/src/size.rs\"]"));
    let memory = std::fs::read_to_string(root.join("board/memory.x")).unwrap();
    assert!(
        memory.contains(&format!("LENGTH = {}K", board::RAM_BYTES / 1024)),
        "{memory}"
    );
}

/// The firmware boots a model within 1 % of its loop's rate: so does inspect's verdict (it had
/// asked to rebuild the image with RATE_HZ = 121 for a 121 Hz model the 120 Hz image runs).
#[test]
fn inspect_takes_a_rate_within_the_firmwares_one_percent() {
    let dir = tempfile::tempdir().unwrap();
    for rate in ["119", "120.5", "121"] {
        let text = inspect_ur5(
            dir.path(),
            &[("rate_hz = 120", &format!("rate_hz = {rate}"))],
        );
        let verdict = line(&text, "board image");
        assert!(
            verdict.contains("the shipped image takes this model as is"),
            "{rate}: {text}"
        );
    }
    let text = inspect_ur5(dir.path(), &[("rate_hz = 120", "rate_hz = 118")]);
    assert!(
        text.contains("- trained at 118 Hz: the image's loop steps the filter at 120 Hz; rebuild"),
        "{text}"
    );
}
