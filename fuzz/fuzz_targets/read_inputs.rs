//! Any bytes as a CSV demo (`read_csv`, both cell modes), as a `.npy` demo (`read_npy` with
//! three column names, and `read_demo` of a `.npy` with missing values allowed, as `tandem
//! infer` reads it) and as config text (`Config::parse`): `Ok` or `Err`, never a panic.
//!
//! The readers take a path, so the bytes go to one scratch file per fuzzing process under
//! /tmp (rewritten for every input).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::{
    path::{Path, PathBuf},
    sync::OnceLock,
};
use tandem_host::{
    io::{read_csv, read_demo, read_npy, Cells, NpyColumns},
    Config, Demo,
};

fn scratch() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        std::env::temp_dir().join(format!(
            "tandem-fuzz-read_inputs-{}.bin",
            std::process::id()
        ))
    })
}

/// As [`scratch`], named `.npy` (`read_demo` goes by the extension).
fn scratch_npy() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| scratch().with_extension("npy"))
}

fn check_demo(demo: &Demo, what: &str, nan_allowed: bool) {
    assert!(!demo.columns.is_empty(), "{what}: no columns");
    for (k, row) in demo.samples.iter().enumerate() {
        assert_eq!(row.len(), demo.columns.len(), "{what}: row {k} length");
        for &v in row {
            assert!(
                v.is_finite() || (nan_allowed && v.is_nan()),
                "{what}: row {k} holds {v}"
            );
        }
    }
    for c in &demo.columns {
        let _ = demo.column(c);
    }
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    std::fs::write(path, data).expect("write the scratch file");

    let maybe = read_csv(path, Cells::MayBeEmpty);
    let required = read_csv(path, Cells::Required);
    if let Ok(d) = &maybe {
        check_demo(d, "csv MayBeEmpty", true);
    }
    if let Ok(d) = &required {
        check_demo(d, "csv Required", false);
        // Every file the strict mode accepts the lenient one accepts, with the same values.
        assert_eq!(
            maybe.as_ref().ok(),
            Some(d),
            "Required Ok but MayBeEmpty differs"
        );
    }

    let columns: Vec<String> = ["x", "y", "z"].map(String::from).to_vec();
    let strict = read_npy(path, &columns);
    if let Ok(d) = &strict {
        assert_eq!(d.columns, columns);
        check_demo(d, "npy", false);
    }
    let npy = scratch_npy();
    std::fs::write(npy, data).expect("write the scratch file");
    let lenient = read_demo(
        npy,
        NpyColumns::Config(&columns),
        Cells::MayBeEmpty,
        &columns,
    );
    if let Ok(d) = &lenient {
        assert_eq!(d.columns, columns);
        check_demo(d, "npy MayBeEmpty", true);
    }
    if let Ok(d) = &strict {
        // What the strict read takes the lenient one takes, with the same values.
        let same = lenient.as_ref().ok().map(|l| &l.samples);
        assert_eq!(
            same,
            Some(&d.samples),
            "npy Required Ok but MayBeEmpty differs"
        );
    }

    let text = String::from_utf8_lossy(data);
    if let Ok(config) = Config::parse(&text, Path::new("fuzz.toml")) {
        let roles = config.roles();
        assert_eq!(roles.len(), config.spaces.len());
        let _ = config.observed_columns();
        let _ = config.all_columns();
        let _ = config.fusion();
    }
});
