//! Output paths are checked before the work that fills them, and a folder written again holds
//! no files of the run before that the new output does not account for.

use std::{
    path::Path,
    process::{Command, Output},
};

fn tandem_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run tandem")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn assert_fails(out: &Output, code: i32, needles: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in stderr: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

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
            "handwriting-000.csv",
            "not ur5 demos",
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
