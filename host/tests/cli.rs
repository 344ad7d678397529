//! The `tandem` binary as a user runs it: exit codes (0 success, 1 data or I/O, 2 usage), the
//! messages of bad flags and bad input, and the files it writes.

use std::{
    path::Path,
    process::{Command, Output},
};

/// Runs `tandem` with `args` in `dir`.
fn tandem_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run tandem")
}

fn tandem(args: &[&str]) -> Output {
    tandem_in(Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts that `out` exited with `code` and that its stderr holds every one of `needles`.
fn assert_fails(out: &Output, code: i32, needles: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in stderr: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn numeric_flags_out_of_range_are_usage_errors_not_panics() {
    for steps in ["0", "100000000000", "18446744073709551615"] {
        let out = tandem(&["bench", "--model", "m.tdm", "--steps", steps]);
        assert_fails(&out, 2, &["--steps", "1..=10000000"]);
    }
    for demos in ["0", "2", "1001", "18446744073709551615"] {
        let out = tandem(&["demo", "--demos", demos, "--out", "unused"]);
        assert_fails(&out, 2, &["--demos", "3..=1000"]);
    }
    let help = stdout(&tandem(&["bench", "--help"]));
    assert!(help.contains("at most 10000000"), "{help}");
    let help = stdout(&tandem(&["demo", "--help"]));
    assert!(help.contains("3 to 1000"), "{help}");
}

#[test]
fn bench_takes_a_model_or_a_config_not_both() {
    let out = tandem(&["bench", "--model", "m.tdm", "--config", "ur5"]);
    assert_fails(&out, 2, &["--model", "--config", "cannot be used with"]);
}

#[test]
fn bench_says_slower_when_the_enkf_step_is_slower() {
    // A ratio of 0.45 had read "the EnKF step is 0.5x faster".
    assert_eq!(tandem_host::cli::speedup(0.45), "2.2x slower");
    assert_eq!(tandem_host::cli::speedup(7.14), "7.1x faster");
    assert_eq!(tandem_host::cli::speedup(1.0), "1.0x faster");
    // One step is "1 step", and the paired line is there at so few steps.
    let out = tandem(&["bench", "--config", "handwriting", "--steps", "1", "--ekf"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains(" over 1 step; "), "{text}");
    assert!(text.contains("paired: the EnKF step is "), "{text}");
}

/// A config observing `x` with task space `y`, five basis functions each.
const XY_CONFIG: &str = r#"name = "xy"
rate_hz = 120

[[space]]
name = "hand"
role = "observed"
columns = ["x"]
basis = 5
width = 0.02

[[space]]
name = "tool"
role = "task"
columns = ["y"]
basis = 5
width = 0.02
"#;

/// Writes `xy.toml` and `demos/d{i}.csv` for each of `demos` (rows of `x,y`) into `dir` and
/// trains `model.tdm` there.
fn train_xy(dir: &Path, demos: &[Vec<(f64, f64)>]) {
    let out = train_xy_written(dir, demos, write_xy);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

/// As [`train_xy`], with each demo written by `write`; the run of `tandem train`.
fn train_xy_written(
    dir: &Path,
    demos: &[Vec<(f64, f64)>],
    write: fn(&Path, &[(f64, f64)]),
) -> Output {
    std::fs::write(dir.join("xy.toml"), XY_CONFIG).unwrap();
    let folder = dir.join("demos");
    std::fs::create_dir_all(&folder).unwrap();
    for (i, rows) in demos.iter().enumerate() {
        write(&folder.join(format!("d{i}.csv")), rows);
    }
    tandem_in(
        dir,
        &[
            "train",
            "--config",
            "xy.toml",
            "--demos",
            "demos",
            "--out",
            "model.tdm",
        ],
    )
}

/// Runs `tandem infer` on `model.tdm` in `dir` with `input` and `more` arguments.
fn infer_xy(dir: &Path, input: &str, more: &[&str]) -> Output {
    let mut args = vec!["infer", "--model", "model.tdm", "--input", input];
    args.extend_from_slice(more);
    tandem_in(dir, &args)
}

/// Writes `demos/d{i}.csv` for each of `demos` (rows of `x,y`) into `dir`.
fn write_demos(dir: &Path, demos: &[Vec<(f64, f64)>]) {
    let folder = dir.join("demos");
    std::fs::create_dir_all(&folder).unwrap();
    for (i, rows) in demos.iter().enumerate() {
        write_xy(&folder.join(format!("d{i}.csv")), rows);
    }
}

fn write_xy(path: &Path, rows: &[(f64, f64)]) {
    let mut text = String::from("x,y\n");
    for (x, y) in rows {
        text += &format!("{x},{y}\n");
    }
    std::fs::write(path, text).unwrap();
}

/// Demos of a reach: x from 0 to 1 scaled by `1 + i/10`, y following it.
fn reaches(count: usize, len: usize) -> Vec<Vec<(f64, f64)>> {
    (0..count)
        .map(|i| {
            let s = 1.0 + i as f64 / 10.0;
            (0..len)
                .map(|k| {
                    let p = k as f64 / (len - 1) as f64;
                    (s * p, s * (1.0 - p * p))
                })
                .collect()
        })
        .collect()
}

/// The status column of `tandem infer`'s CSV output, counted.
fn status_counts(csv: &str) -> std::collections::BTreeMap<String, usize> {
    let mut counts = std::collections::BTreeMap::new();
    for line in csv.lines().skip(1) {
        let status = line.split(',').nth(1).unwrap_or_default().to_string();
        *counts.entry(status).or_insert(0) += 1;
    }
    counts
}

#[test]
fn infer_warns_of_an_observed_column_empty_in_every_row() {
    // Exit 0 and every row `missing`, without a word: the outputs were the prior, open loop.
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    let text: String = std::iter::once("x,y\n".to_string())
        .chain((0..30).map(|k| format!(",{}\n", k as f64 / 30.0)))
        .collect();
    std::fs::write(dir.path().join("empty.csv"), text).unwrap();
    let out = infer_xy(dir.path(), "empty.csv", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let counts = status_counts(&stdout(&out));
    assert_eq!(counts.get("missing"), Some(&30), "{counts:?}");
    let err = stderr(&out);
    assert!(
        err.contains("empty.csv: no sample has an observed value (x empty in all 30 rows)")
            && err.contains("the model's prior, played open loop"),
        "{err}"
    );
    // An input with its values: no such word.
    write_xy(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let out = infer_xy(dir.path(), "in.csv", &[]);
    assert!(!stderr(&out).contains("observed value"), "{}", stderr(&out));
}

#[test]
fn infer_warns_when_the_phase_ends_with_much_of_the_input_to_come() {
    // A demo at a tenth of the training pace had reached phase 1 at 40 % of its rows, and sat
    // there, without a word.
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    let slow: Vec<(f64, f64)> = reaches(1, 30)[0]
        .iter()
        .flat_map(|&r| std::iter::repeat_n(r, 10))
        .collect();
    write_xy(&dir.path().join("slow.csv"), &slow);
    let out = infer_xy(dir.path(), "slow.csv", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("slow.csv: the phase reached the end of the motion at row ")
            && err.contains("of 300 after it: the input runs slower than the model follows"),
        "{err}"
    );
    // At the training pace: no such word.
    write_xy(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let out = infer_xy(dir.path(), "in.csv", &[]);
    assert!(!stderr(&out).contains("phase reached"), "{}", stderr(&out));
}

#[test]
fn infer_reads_standard_input_for_an_input_of_dash() {
    // `--input -` had been a file named `-`: `-: No such file or directory`.
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    write_xy(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let from_file = infer_xy(dir.path(), "in.csv", &[]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["infer", "--model", "model.tdm", "--input", "-"])
        .current_dir(dir.path())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let text = std::fs::read(dir.path().join("in.csv")).unwrap();
    std::io::Write::write_all(&mut child.stdin.take().unwrap(), &text).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(stdout(&out), stdout(&from_file));
}

#[test]
fn infer_names_a_refused_update_instead_of_calling_the_sample_missing() {
    let dir = tempfile::tempdir().unwrap();
    // Demos constant and identical in the observed dof (the task dof tells them apart, as
    // copies of one demo are refused): every member predicts the same observation, so each
    // update is refused as a collapsed ensemble although every sample is present.
    let demos: Vec<Vec<(f64, f64)>> = (0..4)
        .map(|i| vec![(0.5, 0.2 + 0.1 * i as f64); 40])
        .collect();
    train_xy(dir.path(), &demos);
    let input = dir.path().join("in.csv");
    write_xy(&input, &reaches(1, 40)[0]);
    let out = infer_xy(dir.path(), "in.csv", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let counts = status_counts(&stdout(&out));
    assert_eq!(counts.get("missing"), None, "{counts:?}");
    assert!(
        counts.get("collapsed").copied().unwrap_or(0) > 0,
        "{counts:?}"
    );
    assert_eq!(counts.values().sum::<usize>(), 40);
    // The model refuses its own mean trajectory too: it is blamed, not the input's units (an
    // ill-conditioned model had been met with "are the input's units … those of the training
    // demos?").
    let err = stderr(&out);
    assert!(
        err.contains("on its own mean trajectory too, so the cause is the model, not the input")
            && !err.contains("units"),
        "{err}"
    );
    let help = stdout(&tandem(&["infer", "--help"]));
    for status in [
        "accepted",
        "partial",
        "missing",
        "outlier",
        "collapsed",
        "rejected",
        "overflow",
    ] {
        assert!(help.contains(status), "`{status}` not in help: {help}");
    }
}

#[test]
fn infer_header_comes_from_the_model_and_an_input_without_samples_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    write_xy(&dir.path().join("one.csv"), &reaches(1, 30)[0][..1]);
    let out = infer_xy(dir.path(), "one.csv", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "sample,status,nis,phase,phase_var,phase_velocity,task_y,task_y_var"
    );
    assert_eq!(lines[1].split(',').count(), lines[0].split(',').count());

    write_xy(&dir.path().join("header_only.csv"), &[]);
    let out = infer_xy(dir.path(), "header_only.csv", &["--out", "pred.csv"]);
    assert_fails(&out, 1, &["header_only.csv: no samples"]);
    assert!(stdout(&out).is_empty());
    assert!(!dir.path().join("pred.csv").exists());
}

/// Writes each of `demos` as `dir/NAME/d{i}.csv`.
fn write_folder(dir: &Path, name: &str, demos: &[Vec<(f64, f64)>]) {
    let folder = dir.join(name);
    std::fs::create_dir_all(&folder).unwrap();
    for (i, rows) in demos.iter().enumerate() {
        write_xy(&folder.join(format!("d{i}.csv")), rows);
    }
}

#[test]
fn eval_refuses_a_test_demo_without_samples_and_a_split_of_too_few_demos() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "train", &reaches(5, 30));
    write_folder(dir.path(), "test", &[reaches(1, 30)[0].clone(), Vec::new()]);
    let out = tandem_in(
        dir.path(),
        &[
            "eval", "--config", "xy.toml", "--train", "train", "--test", "test",
        ],
    );
    assert_fails(&out, 1, &["d1", "no samples"]);
    assert!(stdout(&out).is_empty());

    write_folder(dir.path(), "four", &reaches(4, 30));
    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "xy.toml", "--train", "four"],
    );
    assert_fails(&out, 1, &["four: 4 demos", "at least 5", "--test"]);
}

#[test]
fn eval_refuses_a_json_file_that_is_one_of_the_reports_files() {
    // --json r/report.md --report r: the report had overwritten the JSON without a word (and
    // r/lmo-order.svg was deleted as a stale figure after the JSON was written there).
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "train", &reaches(5, 30));
    write_folder(dir.path(), "test", &reaches(1, 30));
    std::fs::create_dir(dir.path().join("r")).unwrap();
    let eval = |json: &str, report: &str| {
        tandem_in(
            dir.path(),
            &[
                "eval", "--config", "xy.toml", "--train", "train", "--test", "test", "--json",
                json, "--report", report,
            ],
        )
    };
    for name in ["report.md", "lmo-order.svg", "./task.svg"] {
        let out = eval(&format!("r/{name}"), "r");
        let file = name.trim_start_matches("./");
        assert_fails(
            &out,
            1,
            &[&format!(
                "--json is the report's {file} (--report r); give another file"
            )],
        );
        assert!(stdout(&out).is_empty());
        assert!(!dir.path().join("r").join(file).exists());
    }
    // Another name in the report's folder is fine, also in one that is not there yet (the
    // report creates it).
    for report in ["r", "new"] {
        let out = eval(&format!("{report}/figures.json"), report);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        assert!(dir.path().join(report).join("figures.json").exists());
        assert!(dir.path().join(report).join("report.md").exists());
    }
}

#[test]
fn a_folder_where_the_report_or_dataset_writes_a_file_is_refused_before_the_work() {
    // rep/phase.svg a folder: the whole evaluation ran, then two figures were written and the
    // third failed ("Is a directory"); D/test/handwriting-000.csv a folder: every train demo
    // was written and no test set.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(d, "train", &reaches(5, 30));
    write_folder(d, "test", &reaches(1, 30));
    for name in ["phase.svg", "report.md"] {
        let rep = d.join(format!("rep-{name}"));
        std::fs::create_dir_all(rep.join(name)).unwrap();
        let flag = format!("rep-{name}");
        let out = tandem_in(
            d,
            &[
                "eval", "--config", "xy.toml", "--train", "train", "--test", "test", "--report",
                &flag,
            ],
        );
        assert_fails(&out, 1, &[&format!("{flag}/{name}: is a folder")]);
        assert!(stdout(&out).is_empty(), "the evaluation ran");
        assert_eq!(std::fs::read_dir(&rep).unwrap().count(), 1, "files written");
    }
    std::fs::create_dir_all(d.join("D/test/handwriting-000.csv")).unwrap();
    let out = tandem_in(d, &["dataset", "handwriting", "--out", "D"]);
    assert_fails(&out, 1, &["handwriting-000.csv: is a folder"]);
    assert!(!d.join("D/train").exists(), "train demos written");
}

#[test]
fn eval_refuses_a_seed_with_demo_folders() {
    // --seed with --train had no effect, without a word.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "train", &reaches(5, 30));
    let out = tandem_in(
        dir.path(),
        &[
            "eval", "--config", "xy.toml", "--train", "train", "--seed", "5",
        ],
    );
    assert_fails(&out, 2, &["--seed", "cannot be used with", "--train"]);
    // The default seed is no conflict.
    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "xy.toml", "--train", "train"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

#[test]
fn eval_gives_each_methods_spread_over_filter_seeds() {
    // A figure at one filter seed had been all eval printed: the README's seed sweeps were
    // made by hand on copies of a config.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("xy.toml"), format!("seed = 7\n{XY_CONFIG}")).unwrap();
    write_folder(d, "train", &reaches(5, 30));
    write_folder(d, "test", &reaches(2, 30));
    let args = [
        "eval", "--config", "xy.toml", "--train", "train", "--test", "test",
    ];
    let once = tandem_in(d, &[&args[..], &["--json", "one.json"]].concat());
    assert_eq!(once.status.code(), Some(0), "{}", stderr(&once));
    let out = tandem_in(
        d,
        &[&args[..], &["--filter-seeds", "3", "--json", "three.json"]].concat(),
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    // The main table is the config's seed's (but for its step times), the spread follows it.
    // The step column is right-aligned: a time with one digit more takes one space of its
    // padding, so the padding goes with the time (on session 17's slower machine one run gave
    // a method a step time one digit wider than the other run did).
    let without_times = |t: &str| -> Vec<String> {
        t.lines()
            .take_while(|l| !l.starts_with("(task MAE"))
            .map(|l| {
                l.rsplit_once(' ')
                    .map_or(l, |(head, _)| head)
                    .trim_end()
                    .to_string()
            })
            .collect()
    };
    assert_eq!(
        without_times("ip-task   0.0603    98.61"),
        without_times("ip-task   0.0603   101.20")
    );
    assert_eq!(without_times(&text), without_times(&stdout(&once)));
    assert!(
        text.contains("over 3 filter seeds (7 to 9; the data the same)"),
        "{text}"
    );
    assert!(text.contains("no ranking"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("three.json")).unwrap()).unwrap();
    let one: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("one.json")).unwrap()).unwrap();
    assert!(one.get("filter_seeds").is_none());
    let spread = &json["filter_seeds"];
    assert_eq!(spread["seeds"], serde_json::json!([7, 8, 9]));
    let enkf = &spread["methods"]["enkf"]["task_mae"];
    let values: Vec<f64> = enkf["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(values.len(), 3);
    // The first seed's value is the main table's; the seeds' draws differ.
    assert_eq!(
        values[0],
        json["methods"]["enkf"]["task_mae"].as_f64().unwrap()
    );
    assert!(values.iter().any(|&v| v != values[0]), "{values:?}");
    let (min, max, mean) = (
        enkf["min"].as_f64().unwrap(),
        enkf["max"].as_f64().unwrap(),
        enkf["mean"].as_f64().unwrap(),
    );
    assert!(min <= mean && mean <= max);
    assert_eq!(min, values.iter().copied().fold(f64::INFINITY, f64::min));
    assert!(spread["methods"]["enkf"].get("step_us").is_none());
    // The IP draws no random numbers: one value at every seed.
    let ip = &spread["methods"]["ip-task"]["task_mae"];
    assert_eq!(ip["min"], ip["max"]);
    assert!(text.contains("(every seed)"), "{text}");

    for bad in ["1", "0", "1001", "x"] {
        let out = tandem_in(d, &[&args[..], &["--filter-seeds", bad]].concat());
        assert_fails(&out, 2, &["--filter-seeds"]);
    }
}

#[test]
fn eval_refuses_a_test_demo_of_one_sample() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "train", &reaches(5, 30));
    write_folder(
        dir.path(),
        "test",
        &[reaches(1, 30)[0].clone(), vec![(0.1, 0.9)]],
    );
    let out = tandem_in(
        dir.path(),
        &[
            "eval", "--config", "xy.toml", "--train", "train", "--test", "test",
        ],
    );
    assert_fails(&out, 1, &["d1.csv: 1 sample: a test demo needs at least 2"]);
}

#[test]
fn eval_refuses_one_folder_as_both_train_and_test() {
    // In-sample scores had been printed as any others, the heading naming only --train.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "train", &reaches(5, 30));
    let out = tandem_in(
        dir.path(),
        &[
            "eval", "--config", "xy.toml", "--train", "train", "--test", "./train/",
        ],
    );
    assert_fails(
        &out,
        2,
        &[
            "--train train and --test ./train/ are one folder: the scores would be those of the \
           training demos",
        ],
    );
}

#[test]
fn infer_warns_once_when_the_input_is_far_from_the_model_as_in_other_units() {
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 40));
    let metres = reaches(1, 40).remove(0);
    let millimetres: Vec<(f64, f64)> = metres.iter().map(|(x, y)| (x * 1e3, y * 1e3)).collect();
    write_xy(&dir.path().join("m.csv"), &metres);
    write_xy(&dir.path().join("mm.csv"), &millimetres);
    let out = infer_xy(dir.path(), "m.csv", &[]);
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(stderr(&out), "");
    let out = infer_xy(dir.path(), "mm.csv", &[]);
    assert_eq!(out.status.code(), Some(0));
    let err = stderr(&out);
    assert_eq!(err.matches("warning:").count(), 1, "{err}");
    for needle in ["mm.csv", "median NIS", "units", "columns"] {
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
}

#[test]
fn infer_warns_of_a_glitch_in_one_sample_naming_its_row() {
    // One spike the update takes in full: the median NIS shows nothing, and the run went on
    // without a word (a 1e3 m spike in a handover demo left the phase stuck near 0).
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 40));
    let mut glitch = reaches(1, 40).remove(0);
    glitch[20].0 += 1e3;
    write_xy(&dir.path().join("g.csv"), &glitch);
    let out = infer_xy(dir.path(), "g.csv", &[]);
    assert_eq!(out.status.code(), Some(0));
    let err = stderr(&out);
    assert_eq!(err.matches("warning:").count(), 1, "{err}");
    for needle in ["g.csv", "row 22", "NIS", "glitch", "gate"] {
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
}

#[test]
fn names_in_the_report_are_text_not_markdown() {
    // A task column `y<1>|z` went into report.md's headings as it is: `<1>` read as an HTML
    // tag, and `|` or `]` broke the image link.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let name = "y<1>|z]";
    let config = XY_CONFIG.replace("columns = [\"y\"]", &format!("columns = [{name:?}]"));
    std::fs::write(d.join("odd.toml"), config).unwrap();
    std::fs::create_dir_all(d.join("demos")).unwrap();
    for (i, rows) in reaches(6, 30).iter().enumerate() {
        let mut text = format!("x,\"{name}\"\n");
        for (x, y) in rows {
            text += &format!("{x},{y}\n");
        }
        std::fs::write(d.join(format!("demos/d{i}.csv")), text).unwrap();
    }
    let out = tandem_in(
        d,
        &[
            "eval", "--config", "odd.toml", "--train", "demos", "--report", "rep",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let md = std::fs::read_to_string(d.join("rep/report.md")).unwrap();
    assert!(md.contains("y\\<1\\>\\|z\\]"), "{md}");
    for line in md
        .lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("!["))
    {
        assert!(!line.contains("<1>"), "{line}");
    }
}

/// Writes a `<f8` C-order `.npy` array of `rows`.
fn write_npy(path: &Path, rows: &[Vec<f64>]) {
    let cols = rows.first().map_or(0, Vec::len);
    let values: Vec<f64> = rows.concat();
    std::fs::write(path, tandem_host::io::npy_bytes(rows.len(), cols, &values)).unwrap();
}

#[test]
fn infer_reads_npy_demos_by_the_column_names_the_model_was_trained_with() {
    let dir = tempfile::tempdir().unwrap();
    let config = format!("npy_columns = [\"t\", \"y\", \"x\"]\n{XY_CONFIG}");
    std::fs::write(
        dir.path().join("npy.toml"),
        config.replace("\"xy\"", "\"npy\""),
    )
    .unwrap();
    std::fs::create_dir_all(dir.path().join("npy")).unwrap();
    for (i, demo) in reaches(5, 30).iter().enumerate() {
        let rows: Vec<Vec<f64>> = demo
            .iter()
            .enumerate()
            .map(|(k, (x, y))| vec![k as f64, *y, *x])
            .collect();
        write_npy(&dir.path().join(format!("npy/d{i}.npy")), &rows);
    }
    let out = tandem_in(
        dir.path(),
        &[
            "train", "--config", "npy.toml", "--demos", "npy", "--out", "npy.tdm",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let out = tandem_in(
        dir.path(),
        &["infer", "--model", "npy.tdm", "--input", "npy/d1.npy"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(stdout(&out).lines().count(), 31);
    // A NaN is a dropout of the observed x (column 3), as an empty CSV cell is.
    let mut rows: Vec<Vec<f64>> = reaches(1, 30)[0]
        .iter()
        .enumerate()
        .map(|(k, (x, y))| vec![k as f64, *y, *x])
        .collect();
    rows[4][2] = f64::NAN;
    write_npy(&dir.path().join("gap.npy"), &rows);
    let out = tandem_in(
        dir.path(),
        &["infer", "--model", "npy.tdm", "--input", "gap.npy"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let counts = status_counts(&stdout(&out));
    assert_eq!(counts.get("missing"), Some(&1), "{counts:?}");
    let out = tandem_in(dir.path(), &["inspect", "npy.tdm"]);
    assert!(
        stdout(&out).contains("npy columns  t, y, x"),
        "{}",
        stdout(&out)
    );

    write_npy(&dir.path().join("two.npy"), &[vec![0.0, 1.0]]);
    let out = tandem_in(
        dir.path(),
        &["infer", "--model", "npy.tdm", "--input", "two.npy"],
    );
    assert_fails(
        &out,
        1,
        &["two.npy: 2 columns, but model npy.tdm was trained on arrays of 3 columns (t, y, x)"],
    );

    // A model trained on CSV demos keeps no npy column names: the error says so.
    train_xy(dir.path(), &reaches(5, 30));
    let out = infer_xy(dir.path(), "npy/d1.npy", &[]);
    assert_fails(
        &out,
        1,
        &[
            "d1.npy: 3 columns",
            "model.tdm",
            "no npy_columns",
            "1 observed column (x)",
        ],
    );
    assert!(
        !stderr(&out).contains("the config's npy_columns names"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_folder_named_like_a_built_in_config_does_not_hide_it_and_unknown_names_list_them() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("ur5")).unwrap();
    std::fs::create_dir_all(dir.path().join("empty")).unwrap();
    let train = |config: &str| {
        tandem_in(
            dir.path(),
            &[
                "train", "--config", config, "--demos", "empty", "--out", "x.tdm",
            ],
        )
    };
    // The config loads (the built-in `ur5`); what fails is the empty demo folder.
    assert_fails(&train("ur5"), 1, &["empty: no demo files"]);
    let out = train("HANDOVER");
    assert_fails(
        &out,
        1,
        &[
            "HANDOVER",
            "ur5, iiwa, handwriting, handover, intprim-handwriting",
        ],
    );
    let out = train("empty");
    assert_fails(&out, 1, &["empty: a folder, not a config file", "built-in"]);
}

#[test]
fn the_forecast_file_is_named_as_the_help_says() {
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    write_xy(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let out = infer_xy(
        dir.path(),
        "in.csv",
        &["--out", "fc.csv", "--forecast", "10"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let forecast = std::fs::read_to_string(dir.path().join("fc.forecast.csv")).unwrap();
    assert_eq!(forecast.lines().next(), Some("phase,forecast_y"));
    assert_eq!(forecast.lines().count(), 1 + 19);
    let help = stdout(&tandem(&["infer", "--help"]));
    assert!(help.contains("pred.csv gives pred.forecast.csv"), "{help}");
    // The sample index counts from 0 (`--forecast 30` had said only that there are 30).
    let out = infer_xy(dir.path(), "in.csv", &["--forecast", "30"]);
    assert_fails(
        &out,
        2,
        &["--forecast 30: the input has 30 samples, counted from 0: give 0 ..= 29"],
    );
}

#[test]
fn training_on_a_demo_of_a_header_alone_says_it_has_no_samples() {
    // It had said `0 samples, but space `hand` has 5 basis functions`.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_folder(dir.path(), "demos", &reaches(3, 30));
    std::fs::write(dir.path().join("demos/empty.csv"), "x,y\n").unwrap();
    let out = tandem_in(
        dir.path(),
        &[
            "train", "--config", "xy.toml", "--demos", "demos", "--out", "m.tdm",
        ],
    );
    assert_fails(
        &out,
        1,
        &["empty.csv: no samples (the file has no data rows)"],
    );
}

#[test]
fn inspect_names_the_file_once_and_prints_f32_scalars_as_f32() {
    let dir = tempfile::tempdir().unwrap();
    let out = tandem_in(dir.path(), &["inspect", "nothing.tdm"]);
    assert_fails(&out, 1, &["nothing.tdm: No such file"]);
    assert_eq!(
        stderr(&out).matches("nothing.tdm").count(),
        1,
        "{}",
        stderr(&out)
    );
    train_xy(dir.path(), &reaches(5, 30));
    let out = tandem_in(dir.path(), &["inspect", "model.tdm"]);
    let text = stdout(&out);
    assert!(text.contains("(width 0.02, centres 0..1)"), "{text}");
}

#[test]
fn a_closed_stdout_pipe_ends_the_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    // Far more output than a pipe holds, so that writing meets the closed pipe.
    write_xy(&dir.path().join("long.csv"), &reaches(1, 20_000)[0]);
    // Also through `--out /dev/stdout` (it had said `error: /dev/stdout: Broken pipe`).
    for more in [&[][..], &["--out", "/dev/stdout"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(["infer", "--model", "model.tdm", "--input", "long.csv"])
            .args(more)
            .current_dir(dir.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(stderr(&out), "", "{more:?}");
        assert_eq!(out.status.code(), Some(0), "{more:?}");
    }
}

/// Runs `tandem` with `args` in `dir`, its standard output a pipe closed before it writes.
fn tandem_closed_stdout(dir: &Path, args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

/// A reader that stops reading (`tandem eval … | head -3`) drops only the rest of the text: the
/// `--json` and `--report` files still to come are written (they had been skipped, with exit
/// status 0).
#[test]
fn a_closed_stdout_pipe_still_gets_the_files_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = tandem_closed_stdout(
        dir.path(),
        &[
            "eval",
            "--config",
            "handwriting",
            "--json",
            "e.json",
            "--report",
            "r",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(stderr(&out), "");
    assert!(dir.path().join("e.json").is_file());
    assert!(dir.path().join("r/report.md").is_file());
    let out = tandem_closed_stdout(
        dir.path(),
        &[
            "bench",
            "--config",
            "handwriting",
            "--steps",
            "20",
            "--json",
            "b.json",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let figures: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("b.json")).unwrap()).unwrap();
    assert_eq!(figures["n"], 31);
}

/// Standard output that cannot be written (a full disk) is named as such; `train` says that
/// the model was written all the same (it had said only `No space left on device`).
#[test]
fn a_failed_write_to_stdout_names_stdout() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // not Linux
    };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), XY_CONFIG).unwrap();
    write_demos(dir.path(), &reaches(5, 30));
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "train", "--config", "xy.toml", "--demos", "demos", "--out", "m.tdm",
        ])
        .current_dir(dir.path())
        .stdout(full.try_clone().unwrap())
        .output()
        .unwrap();
    assert_fails(
        &out,
        1,
        &[
            "error: <stdout>: No space left on device",
            "the model was written to m.tdm",
        ],
    );
    assert!(dir.path().join("m.tdm").is_file());
    for args in [
        &["inspect", "m.tdm"][..],
        &["infer", "--model", "m.tdm", "--input", "demos/d0.csv"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(args)
            .current_dir(dir.path())
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        assert_fails(&out, 1, &["error: <stdout>: No space left on device"]);
        assert!(
            !stderr(&out).contains("<stdout>: <stdout>"),
            "{}",
            stderr(&out)
        );
    }
}

/// `tandem infer --recording R.f32` writes the input's observed values as the board image's
/// recording: M little-endian f32 a sample in the model's observed column order, read by name
/// (board/README.md had a Python one-liner whose column list a user could get wrong, and
/// make_assets cannot tell: it had replayed 6 values a sample into an M = 3 model as twice the
/// samples).
#[test]
fn infer_writes_the_board_recording_in_the_models_column_order() {
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 30));
    // Columns in another order, an extra one, and an empty observed cell.
    std::fs::write(
        dir.path().join("in.csv"),
        "y,notes,x\n0.5,a,0.25\n0.75,b,\n1.0,c,-2.5\n",
    )
    .unwrap();
    let out = infer_xy(
        dir.path(),
        "in.csv",
        &["--recording", "rec.f32", "--out", "o.csv"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let bytes = std::fs::read(dir.path().join("rec.f32")).unwrap();
    let values: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(values.len(), 3);
    assert_eq!((values[0], values[2]), (0.25, -2.5));
    assert!(values[1].is_nan());
    // Not over the input or the model.
    for (over, is) in [
        ("in.csv", "the input demo"),
        ("model.tdm", "the model file"),
    ] {
        let out = infer_xy(dir.path(), "in.csv", &["--recording", over]);
        assert_fails(
            &out,
            1,
            &[&format!("{over}: --recording is {is}; give another file")],
        );
    }
    assert!(std::fs::read(dir.path().join("model.tdm"))
        .unwrap()
        .starts_with(b"TNDM"));
    let out = infer_xy(
        dir.path(),
        "in.csv",
        &["--recording", "o.csv", "--out", "o.csv"],
    );
    assert_fails(
        &out,
        1,
        &["o.csv: --recording is also --out (or its forecast file); give another file"],
    );
}

/// `tandem train`'s fit rms rows keep their figures in one column whatever the spaces' names
/// (a name past 12 characters had pushed its row out of line).
#[test]
fn train_aligns_the_fit_rms_rows_to_the_longest_space_name() {
    let dir = tempfile::tempdir().unwrap();
    write_demos(dir.path(), &reaches(5, 30));
    let config = XY_CONFIG.replace("name = \"tool\"", "name = \"tool-orientation\"");
    std::fs::write(dir.path().join("long.toml"), config).unwrap();
    let out = tandem_in(
        dir.path(),
        &[
            "train",
            "--config",
            "long.toml",
            "--demos",
            "demos",
            "--out",
            "m.tdm",
        ],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let at: Vec<usize> = text
        .lines()
        .filter(|l| l.starts_with("fit rms"))
        .map(|l| l.find(char::is_numeric).unwrap())
        .collect();
    assert_eq!(at.len(), 2, "{text}");
    assert_eq!(at[0], at[1], "{text}");
}

/// A gate that rejects most samples gets a warning: the filter then runs mostly open loop
/// (it had said nothing with 60 % of a demo gated).
#[test]
fn infer_warns_when_the_gate_rejects_most_samples() {
    let dir = tempfile::tempdir().unwrap();
    write_demos(dir.path(), &reaches(5, 60));
    for (gate, warned) in [("0.01", true), ("100", false)] {
        let config = format!("{XY_CONFIG}\n[filter]\ngate = {gate}\n");
        std::fs::write(dir.path().join("gated.toml"), config).unwrap();
        let out = tandem_in(
            dir.path(),
            &[
                "train",
                "--config",
                "gated.toml",
                "--demos",
                "demos",
                "--out",
                "g.tdm",
            ],
        );
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let out = tandem_in(
            dir.path(),
            &["infer", "--model", "g.tdm", "--input", "demos/d2.csv"],
        );
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let outliers = stdout(&out).matches(",outlier,").count();
        let err = stderr(&out);
        if warned {
            assert!(outliers > 30, "{outliers} outliers");
            assert!(
                err.contains(&format!(
                    "warning: demos/d2.csv: the gate rejected {outliers} of 60 samples as outliers"
                )) && err.contains("`[filter] gate` of 1e-2"),
                "{err}"
            );
        } else {
            assert_eq!(outliers, 0);
            assert!(!err.contains("gate rejected"), "{err}");
        }
    }
}

#[test]
fn bench_ensemble_trains_the_config_at_that_size() {
    let dir = tempfile::tempdir().expect("temp dir");
    let json = dir.path().join("bench.json");
    let out = tandem(&[
        "bench",
        "--config",
        "handwriting",
        "--ensemble",
        "100",
        "--steps",
        "50",
        "--json",
        json.to_str().expect("utf-8 path"),
    ]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    assert!(stdout(&out).contains("E = 100,"), "{}", stdout(&out));
    let figures: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("json written")).expect("json");
    assert_eq!(figures["e"], 100);
    for bad in [
        &["bench", "--model", "m.tdm", "--ensemble", "100"][..],
        &["bench", "--ensemble", "100"],
        &["bench", "--config", "ur5", "--ensemble", "1"],
    ] {
        assert_fails(&tandem(bad), 2, &["--ensemble"]);
    }
}

/// Writes `rows` as a log would: a text `timestamp` first and a text `notes` column between
/// `x` and `y`.
fn write_logged_xy(path: &Path, rows: &[(f64, f64)]) {
    let mut text = String::from("timestamp,x,notes,y\n");
    for (k, (x, y)) in rows.iter().enumerate() {
        text += &format!("12:00:{:06.3},{x},take {k}: ok,{y}\n", k as f64 / 120.0);
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn train_and_infer_read_only_the_configs_columns_so_text_in_others_is_no_error() {
    let plain = tempfile::tempdir().unwrap();
    train_xy(plain.path(), &reaches(5, 30));
    write_xy(&plain.path().join("in.csv"), &reaches(1, 30)[0]);
    let expected = infer_xy(plain.path(), "in.csv", &[]);
    assert_eq!(expected.status.code(), Some(0), "{}", stderr(&expected));

    let dir = tempfile::tempdir().unwrap();
    let out = train_xy_written(dir.path(), &reaches(5, 30), write_logged_xy);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    // It says which config it read: the file, not a built-in of that name.
    assert!(
        stdout(&out).lines().nth(1) == Some("config     file xy.toml"),
        "{}",
        stdout(&out)
    );
    assert_eq!(
        std::fs::read(dir.path().join("model.tdm")).unwrap(),
        std::fs::read(plain.path().join("model.tdm")).unwrap(),
        "the model differs from one trained without the text columns"
    );
    write_logged_xy(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let out = infer_xy(dir.path(), "in.csv", &[]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(stdout(&out), stdout(&expected));

    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "xy.toml", "--train", "demos"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

/// The header and the rows of CSV `text`, read as RFC 4180 has it.
fn read_csv(text: &str) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader.records().map(Result::unwrap).collect();
    (header, rows)
}

#[test]
fn column_names_with_a_comma_or_a_quote_come_back_from_infer_as_named() {
    // A name in a quoted CSV header may hold a comma or a quote; infer wrote its header
    // unquoted, with more fields than its rows.
    let y = "tool \"y\", m";
    let config = XY_CONFIG
        .replace(r#"["x"]"#, r#"["hand x, m"]"#)
        .replace(r#"["y"]"#, r#"["tool \"y\", m"]"#);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("xy.toml"), config).unwrap();
    let write = |path: &Path, rows: &[(f64, f64)]| {
        let mut text = String::from("\"hand x, m\",\"tool \"\"y\"\", m\"\n");
        for (a, b) in rows {
            text += &format!("{a},{b}\n");
        }
        std::fs::write(path, text).unwrap();
    };
    std::fs::create_dir_all(dir.path().join("demos")).unwrap();
    for (i, rows) in reaches(5, 30).iter().enumerate() {
        write(&dir.path().join(format!("demos/d{i}.csv")), rows);
    }
    write(&dir.path().join("in.csv"), &reaches(1, 30)[0]);
    let args = [
        "train",
        "--config",
        "xy.toml",
        "--demos",
        "demos",
        "--out",
        "model.tdm",
    ];
    let out = tandem_in(dir.path(), &args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let out = infer_xy(
        dir.path(),
        "in.csv",
        &["--out", "pred.csv", "--forecast", "10"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));

    let (header, rows) = read_csv(&std::fs::read_to_string(dir.path().join("pred.csv")).unwrap());
    let mut expected: Vec<String> = ["sample", "status", "nis", "phase", "phase_var"]
        .into_iter()
        .chain(["phase_velocity"])
        .map(String::from)
        .collect();
    expected.extend([format!("task_{y}"), format!("task_{y}_var")]);
    assert_eq!(header, expected);
    assert_eq!(rows.len(), 30);
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let forecast = std::fs::read_to_string(dir.path().join("pred.forecast.csv")).unwrap();
    let (header, rows) = read_csv(&forecast);
    assert_eq!(header, ["phase".to_string(), format!("forecast_{y}")]);
    assert!(rows.iter().all(|r| r.len() == 2));
    // And tandem's own reader finds the columns by the names it wrote.
    let wanted = &expected[6..];
    let demo = tandem_host::io::read_demo(
        &dir.path().join("pred.csv"),
        tandem_host::io::NpyColumns::Config(&[]),
        tandem_host::io::Cells::MayBeEmpty,
        wanted,
    )
    .unwrap();
    assert_eq!(demo.columns, wanted);
    assert_eq!(demo.samples.len(), 30);
}

/// Writes `rows` as `x,y` with two blank lines after the third sample: sample k ≥ 3 is on
/// line k + 4.
fn write_xy_with_blank_lines(path: &Path, rows: &[(f64, f64)]) {
    let mut text = String::from("x,y\n");
    for (k, (x, y)) in rows.iter().enumerate() {
        text += &format!("{x},{y}\n");
        if k == 2 {
            text += "\n\n";
        }
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn errors_about_a_demo_name_its_file_and_the_line_of_the_sample() {
    let dir = tempfile::tempdir().unwrap();
    let mut demos = reaches(5, 30);
    demos[2].truncate(3);
    let out = train_xy_written(dir.path(), &demos, write_xy);
    assert_fails(
        &out,
        1,
        &["demos/d2.csv: 3 samples, but space `tool` has 5"],
    );

    // Sample 9 of d1 (from 0) is on line 13; a glitch there is named by that line.
    let mut demos = reaches(5, 30);
    demos[1][9].1 = 1e8;
    let out = train_xy_written(dir.path(), &demos, write_xy_with_blank_lines);
    assert_fails(
        &out,
        1,
        &["demos/d1.csv: column `y`, row 13: 1e8 is beyond the f32 model's range ±1e6"],
    );

    // 1e39 is finite in the CSV but not as the f32 model's scalar: the filter refuses it.
    train_xy(dir.path(), &reaches(5, 30));
    let mut input = reaches(1, 30).remove(0);
    input[4].0 = 1e39;
    write_xy_with_blank_lines(&dir.path().join("in.csv"), &input);
    let out = infer_xy(dir.path(), "in.csv", &[]);
    assert_fails(&out, 1, &["in.csv: row 8, column `x`: 1e39 is beyond"]);
}

#[test]
fn bench_ekf_needs_a_config_and_is_refused_with_a_model_by_the_parser() {
    let out = tandem(&["bench", "--model", "m.tdm", "--ekf"]);
    assert_fails(&out, 2, &["--ekf", "cannot be used with", "--model"]);
    let out = tandem(&["bench", "--ekf"]);
    assert_fails(&out, 2, &["required", "--config"]);
}

// Output paths are checked before the work that fills them, and a folder written again holds
// no files of the run before that the new output does not account for.

#[test]
fn unusable_eval_outputs_are_refused_before_the_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("afile"), "x").unwrap();
    std::fs::create_dir(dir.path().join("somefolder")).unwrap();
    let start = std::time::Instant::now();
    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "ur5", "--report", "afile"],
    );
    assert_fails(&out, 1, &["afile: is a file, not a folder for the report"]);
    // Nothing was evaluated: no table.
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "ur5", "--json", "somefolder"],
    );
    assert_fails(
        &out,
        1,
        &["somefolder: is a folder, not a file for the JSON figures"],
    );
    assert!(out.stdout.is_empty());
    let out = tandem_in(
        dir.path(),
        &["eval", "--config", "ur5", "--json", "no/such/f.json"],
    );
    assert_fails(&out, 1, &["no/such/f.json: folder no/such does not exist"]);
    assert!(out.stdout.is_empty());
    // A debug-build evaluation takes far longer than these checks.
    assert!(start.elapsed().as_secs() < 20, "{:?}", start.elapsed());
    assert_eq!(
        std::fs::read_to_string(dir.path().join("afile")).unwrap(),
        "x"
    );
}

#[test]
fn a_dataset_is_not_written_over_another_datasets_demos() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = tandem_in(d, &["dataset", "handwriting", "--out", "D"]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::write(d.join("D/train/notes.txt"), "mine").unwrap();
    // The same dataset again: rewritten in place, the user's note kept.
    let out = tandem_in(d, &["dataset", "handwriting", "--out", "D", "--seed", "7"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(d.join("D/train/notes.txt")).unwrap(),
        "mine"
    );
    // Another dataset's demos would be mixed in: refused, nothing written.
    let out = tandem_in(d, &["dataset", "ur5", "--out", "D"]);
    assert_fails(
        &out,
        1,
        &[
            "D/train",
            "handwriting-000.csv and 79 more files, not ur5 demos",
            "empty folder",
        ],
    );
    assert!(!d.join("D/train/ur5-000.csv").exists());
    // A demo file of the user's is refused too.
    std::fs::create_dir_all(d.join("E/test")).unwrap();
    std::fs::write(d.join("E/test/mine.csv"), "x\n1\n").unwrap();
    let out = tandem_in(d, &["dataset", "handwriting", "--out", "E"]);
    assert_fails(&out, 1, &["E/test", "mine.csv", "not a handwriting demo"]);
    // A file where the folder should be.
    std::fs::write(d.join("F"), "x").unwrap();
    let out = tandem_in(d, &["dataset", "handwriting", "--out", "F"]);
    assert_fails(&out, 1, &["F: is a file, not a folder for the dataset"]);
}

/// A folder in `dir` that takes no new file: `ro`, made read-only; for root, whom permissions
/// do not stop, `/sys`, in which no one makes files. `None` where neither holds.
#[cfg(unix)]
fn read_only_folder(dir: &Path) -> Option<std::path::PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.join("ro");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let probe = ro.join("probe");
    if std::fs::write(&probe, "x").is_err() {
        return Some(ro);
    }
    std::fs::remove_file(&probe).unwrap();
    let sys = Path::new("/sys");
    (sys.is_dir() && std::fs::write(sys.join(".tandem-probe"), "x").is_err())
        .then(|| sys.to_path_buf())
}

#[test]
#[cfg(unix)]
fn unusable_output_folders_are_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    train_xy(d, &reaches(5, 30));
    std::fs::write(d.join("afile"), "x").unwrap();
    let start = std::time::Instant::now();
    let train = |out: &str| {
        tandem_in(
            d,
            &[
                "train", "--config", "xy.toml", "--demos", "demos", "--out", out,
            ],
        )
    };
    let out = train("nod/m.tdm");
    assert_fails(&out, 1, &["nod/m.tdm: folder nod does not exist"]);
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    let out = train("afile/m.tdm");
    assert_fails(&out, 1, &["afile/m.tdm: afile is a file, not a folder"]);
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    // Deeper under a file, or a path that names a folder (its trailing `/`), alike: they had
    // said `folder afile/sub: Not a directory` and, after the work, `nod2/: Not a directory`.
    let out = train("afile/sub/m.tdm");
    assert_fails(&out, 1, &["afile/sub/m.tdm: afile is a file, not a folder"]);
    let out = train("nod2/");
    assert_fails(
        &out,
        1,
        &["nod2/: names a folder, not a file for the model"],
    );
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    assert!(!d.join("nod2").exists());
    let out = tandem_in(
        d,
        &[
            "bench",
            "--config",
            "handwriting",
            "--steps",
            "50",
            "--json",
            "nodir/b.json",
        ],
    );
    assert_fails(&out, 1, &["nodir/b.json: folder nodir does not exist"]);
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    // Both wrong: the config is named first (the output's error had hidden it).
    let out = tandem_in(
        d,
        &["eval", "--config", "nosuch.toml", "--json", "nod/x.json"],
    );
    assert_fails(&out, 1, &["nosuch.toml: no such file"]);
    let out = tandem_in(d, &["eval", "--config", "ur5", "--report", "afile/report"]);
    assert_fails(&out, 1, &["afile/report: afile is a file, not a folder"]);
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));

    let Some(ro) = read_only_folder(d) else {
        eprintln!("no read-only folder here: its cases are not run");
        return;
    };
    let ro = ro.display().to_string();
    let not_writable = format!("folder {ro} is not writable");
    for (flag, path) in [
        ("--json", format!("{ro}/e.json")),
        ("--report", format!("{ro}/report")),
        ("--report", ro.clone()),
    ] {
        let out = tandem_in(d, &["eval", "--config", "ur5", flag, &path]);
        assert_fails(&out, 1, &[&format!("{path}: {not_writable}")]);
        assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    }
    let path = format!("{ro}/m.tdm");
    assert_fails(&train(&path), 1, &[&format!("{path}: {not_writable}")]);
    let path = format!("{ro}/report");
    let out = tandem_in(d, &["demo", "--demos", "3", "--out", &path]);
    assert_fails(&out, 1, &[&format!("{path}: {not_writable}")]);
    assert!(stdout(&out).is_empty(), "{}", stdout(&out));
    let path = format!("{ro}/data");
    let out = tandem_in(d, &["dataset", "handwriting", "--out", &path]);
    assert_fails(&out, 1, &[&format!("{path}: {not_writable}")]);
    // A debug-build evaluation or training takes far longer than these checks.
    assert!(start.elapsed().as_secs() < 20, "{:?}", start.elapsed());
}

#[test]
fn infer_writes_nothing_when_one_of_its_outputs_cannot_be_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    train_xy(d, &reaches(5, 30));
    write_xy(&d.join("in.csv"), &reaches(1, 30)[0]);
    std::fs::create_dir_all(d.join("f/p.forecast.csv")).unwrap();
    let out = infer_xy(d, "in.csv", &["--out", "f/p.csv", "--forecast", "3"]);
    assert_fails(
        &out,
        1,
        &["f/p.forecast.csv: is a folder, not a file for the forecast"],
    );
    assert!(!d.join("f/p.csv").exists(), "f/p.csv was written");
    let out = infer_xy(d, "in.csv", &["--out", "f"]);
    assert_fails(&out, 1, &["f: is a folder, not a file for the outputs"]);
    let out = infer_xy(d, "in.csv", &["--out", "nod/p.csv"]);
    assert_fails(&out, 1, &["nod/p.csv: folder nod does not exist"]);
    // The forecast goes beside --out, so --out must be a file: `/dev/null.forecast.csv` had
    // been made in /dev.
    let out = infer_xy(d, "in.csv", &["--out", "/dev/null", "--forecast", "3"]);
    assert_fails(
        &out,
        2,
        &["--forecast writes its file beside --out, and /dev/null is not a file"],
    );
    assert!(!Path::new("/dev/null.forecast.csv").exists());
}

/// Asserts that `out` was refused as `needle` says, printing nothing, and that the files of
/// `kept` in `dir` still hold what `before` read from them.
fn assert_refused(out: &Output, needle: &str, dir: &Path, before: &[(&str, Vec<u8>)]) {
    assert_fails(out, 1, &[needle]);
    assert!(stdout(out).is_empty(), "{}", stdout(out));
    for (name, bytes) in before {
        assert_eq!(
            &std::fs::read(dir.join(name)).unwrap(),
            bytes,
            "{name} was written over ({needle})"
        );
    }
}

#[test]
#[cfg(unix)]
fn an_output_hard_linked_to_the_input_is_written_and_the_input_kept() {
    // The rename over the output's name leaves the input's own name as it was (hard-link
    // caches, `cp -al` trees), so this is not refused.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    train_xy(d, &reaches(5, 30));
    write_xy(&d.join("in.csv"), &reaches(1, 30)[0]);
    std::fs::hard_link(d.join("in.csv"), d.join("hard.csv")).unwrap();
    let before = std::fs::read(d.join("in.csv")).unwrap();
    let out = infer_xy(d, "in.csv", &["--out", "hard.csv"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(std::fs::read(d.join("in.csv")).unwrap(), before);
    assert_ne!(std::fs::read(d.join("hard.csv")).unwrap(), before);
}

#[test]
#[cfg(unix)]
fn an_output_that_is_one_of_the_commands_inputs_is_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    train_xy(d, &reaches(5, 30));
    write_xy(&d.join("in.csv"), &reaches(1, 30)[0]);
    write_xy(&d.join("a.forecast.csv"), &reaches(1, 30)[0]);
    std::os::unix::fs::symlink("in.csv", d.join("link.csv")).unwrap();
    std::fs::copy(d.join("xy.toml"), d.join("report.md")).unwrap();
    let files = [
        "in.csv",
        "a.forecast.csv",
        "model.tdm",
        "xy.toml",
        "demos/d0.csv",
        "demos/d1.csv",
        "report.md",
    ];
    let before: Vec<(&str, Vec<u8>)> = files
        .iter()
        .map(|&f| (f, std::fs::read(d.join(f)).unwrap()))
        .collect();
    let refused = |args: &[&str], needle: &str| {
        assert_refused(&tandem_in(d, args), needle, d, &before);
    };

    // infer: the input demo (by any spelling or link), the model, and the forecast file.
    for (input, out) in [
        ("in.csv", "in.csv"),
        ("./in.csv", "in.csv"),
        ("in.csv", "link.csv"),
    ] {
        let args = [
            "infer",
            "--model",
            "model.tdm",
            "--input",
            input,
            "--out",
            out,
        ];
        refused(
            &args,
            &format!("{out}: --out is the input demo; give another file"),
        );
    }
    refused(
        &[
            "infer",
            "--model",
            "model.tdm",
            "--input",
            "in.csv",
            "--out",
            "model.tdm",
        ],
        "model.tdm: --out is the model file; give another file",
    );
    refused(
        &[
            "infer",
            "--model",
            "model.tdm",
            "--input",
            "a.forecast.csv",
            "--out",
            "a.csv",
            "--forecast",
            "3",
        ],
        "a.forecast.csv: the forecast file of --out a.csv is the input demo; give another --out",
    );
    assert!(!d.join("a.csv").exists(), "a.csv was written");

    // train: the config, and a demo in the --demos folder.
    let train = |out: &str| {
        [
            "train", "--config", "xy.toml", "--demos", "demos", "--out", out,
        ]
        .map(String::from)
    };
    let args = train("xy.toml");
    refused(
        &args.each_ref().map(String::as_str),
        "xy.toml: --out is the config file; give another file",
    );
    for out in ["demos/d1.csv", "./demos/../demos/d1.csv"] {
        let args = train(out);
        refused(
            &args.each_ref().map(String::as_str),
            &format!("{out}: --out is a demo in the --demos folder demos; give another file"),
        );
    }
    // A model named like a demo (it had been written, and the next training on its folder
    // failed on it with an invalid-UTF-8 message).
    for out in ["demos/new.csv", "m.NPY"] {
        let args = train(out);
        refused(
            &args.each_ref().map(String::as_str),
            &format!("{out}: --out names a demo file (*.csv, *.npy), not a model file"),
        );
        assert!(!d.join(out).exists(), "{out} was written");
    }

    // eval: the config, a demo of --train or --test, and the report's files.
    let eval = ["eval", "--config", "xy.toml", "--train", "demos"];
    refused(
        &[&eval[..], &["--json", "xy.toml"]].concat(),
        "xy.toml: --json is the config file; give another file",
    );
    refused(
        &[&eval[..], &["--json", "demos/d0.csv"]].concat(),
        "demos/d0.csv: --json is a demo in the --train folder demos; give another file",
    );
    refused(
        &[&eval[..], &["--test", "demos", "--json", "./demos/d1.csv"]].concat(),
        "./demos/d1.csv: --json is a demo in the --train folder demos; give another file",
    );
    refused(
        &[
            "eval",
            "--config",
            "report.md",
            "--train",
            "demos",
            "--report",
            ".",
        ],
        "report.md: the report file of --report . is the config file; give another --report",
    );

    // bench: the model and the config.
    refused(
        &["bench", "--model", "model.tdm", "--json", "model.tdm"],
        "model.tdm: --json is the model file; give another file",
    );
    refused(
        &["bench", "--config", "xy.toml", "--json", "xy.toml"],
        "xy.toml: --json is the config file; give another file",
    );
}

#[test]
fn the_library_train_refuses_a_demo_as_its_output_as_the_command_does() {
    // `cli::train` is what the command runs after its own checks; a library caller that skips
    // `check_train_outputs` must not have a demo replaced by the model either.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    train_xy(d, &reaches(5, 30));
    let demo = d.join("demos/d1.csv");
    let before = std::fs::read(&demo).unwrap();
    let config = tandem_host::Config::load(&d.join("xy.toml")).unwrap();
    let e = tandem_host::cli::train(&config, &d.join("demos"), &demo)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--out is a demo in the --demos folder"), "{e}");
    assert_eq!(
        std::fs::read(&demo).unwrap(),
        before,
        "the demo was replaced"
    );
    let e = tandem_host::cli::train(&config, &d.join("demos"), &d.join("no/m.tdm"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/m.tdm"), "{e}");
}

#[test]
fn infer_warns_when_updates_are_refused_naming_the_reason_and_the_first_row() {
    // Input in µm against a model in m: the filter refused most updates (its ensemble
    // collapsed), with exit 0 and not a word on stderr.
    let dir = tempfile::tempdir().unwrap();
    train_xy(dir.path(), &reaches(5, 40));
    let micrometres: Vec<(f64, f64)> = reaches(1, 40)[0]
        .iter()
        .map(|(x, y)| (x * 1e6, y * 1e6))
        .collect();
    write_xy(&dir.path().join("um.csv"), &micrometres);
    let out = infer_xy(dir.path(), "um.csv", &[]);
    assert_eq!(out.status.code(), Some(0));
    let counts = status_counts(&stdout(&out));
    let refused: usize = ["collapsed", "rejected", "overflow"]
        .iter()
        .filter_map(|s| counts.get(*s))
        .sum();
    assert!(refused > 0, "{counts:?}");
    let err = stderr(&out);
    for needle in [
        "um.csv",
        &format!("refused the update of {refused} of 40 samples"),
        "collapsed",
        "from row",
        "units",
    ] {
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
}
