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
