//! Inputs for the `read_inputs` fuzz target (fuzz/fuzz_targets/read_inputs.rs) kept in
//! fuzz/regressions/read_inputs/, replayed through the same readers: each must give `Ok` or
//! `Err`, never a panic.

use std::{
    panic::{catch_unwind, AssertUnwindSafe},
    path::{Path, PathBuf},
};
use tandem_host::{
    io::{npy_bytes, read_csv, read_npy, Cells},
    Config,
};

fn regressions() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/regressions/read_inputs")
}

fn message(e: Box<dyn std::any::Any + Send>) -> String {
    e.downcast_ref::<String>()
        .cloned()
        .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

/// The readers the fuzz target calls, on the file at `path`: the first that panicked, with
/// its message.
fn first_panic(path: &Path) -> Option<String> {
    let columns: Vec<String> = ["x", "y", "z"].map(String::from).to_vec();
    let bytes = std::fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let caught = |name: &str, call: &dyn Fn()| {
        catch_unwind(AssertUnwindSafe(call))
            .err()
            .map(|e| format!("{name} panicked: {}", message(e)))
    };
    caught("read_csv(MayBeEmpty)", &|| {
        drop(read_csv(path, Cells::MayBeEmpty))
    })
    .or_else(|| {
        caught("read_csv(Required)", &|| {
            drop(read_csv(path, Cells::Required))
        })
    })
    .or_else(|| caught("read_npy", &|| drop(read_npy(path, &columns))))
    .or_else(|| {
        caught("Config::parse", &|| {
            drop(Config::parse(&text, Path::new("fuzz.toml")))
        })
    })
}

#[test]
fn every_saved_input_is_an_error_not_a_panic() {
    let mut failures = Vec::new();
    for entry in std::fs::read_dir(regressions()).unwrap() {
        let path = entry.unwrap().path();
        if let Some(message) = first_panic(&path) {
            failures.push(format!("{}: {message}", path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// fuzz/regressions/read_inputs/npy_shape_overflow.npy: a `.npy` header whose shape is
/// (2^61 + 1, 3) over 24 data bytes. `read_npy` computes `rows * cols * width` unchecked
/// (host/src/io.rs, the data-length check): with overflow checks (debug, tests, fuzzing) that
/// panics; without them (release) it wraps to exactly 24, the check passes, and
/// `vec![vec![0.0; cols]; rows]` panics with "capacity overflow".
#[test]
fn npy_shape_whose_size_overflows_is_an_error() {
    let bytes = npy_bytes((1 << 61) + 1, 3, &[1.0, 2.0, 3.0]);
    let saved = std::fs::read(regressions().join("npy_shape_overflow.npy")).unwrap();
    assert_eq!(bytes, saved, "the saved regression input");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("overflow.npy");
    std::fs::write(&path, &bytes).unwrap();
    let columns: Vec<String> = ["x", "y", "z"].map(String::from).to_vec();
    let result = catch_unwind(|| read_npy(&path, &columns).map(|d| d.samples.len()));
    match result {
        Ok(Err(_)) => {}
        Ok(Ok(rows)) => panic!("read a .npy of {rows} rows from 24 data bytes"),
        Err(e) => panic!("read_npy panicked: {}", message(e)),
    }
}
