//! Synthetic datasets after the paper's experiments, generated from a seed so that tests and
//! examples need no files (DESIGN.md §6).
//!
//! | name | experiment | demos (train / test) | rate | columns |
//! |---|---|---|---|---|
//! | `handwriting` | §6.1.1, x observed, y task, z joint | 100 (80 / 20) | 100 Hz (nominal) | `x,y,z` |
//! | `ur5` | §6.1.2, UR5 follows a held object past a box | 60 (45 / 15) | 120 Hz | `obj_*`, `ee_*`, `q1..q6` |
//! | `iiwa` | §6.4, iiwa7 hits a thrown ball | 140 (120 / 20) | 120 Hz | `ball_*`, `racket_*`, `q1..q7` |
//!
//! Each module documents its parameter ranges and noise. Demo `i` of a dataset depends only on
//! the seed and `i` (its own random stream), so the same seed gives the same bits, and a reduced
//! set from [`generate_sized`] holds the full set's first demos. In either, the first demos go to
//! `train` and the rest to `test`.

// The generators' constants (columns, noise sizes, the UR5's box and `clearance`) are visible
// to the rest of the crate for evaluation code.
pub(crate) mod handwriting;
pub(crate) mod iiwa;
mod motion;
mod random;
pub(crate) mod ur5;

use crate::{Demo, Error, Result};
use std::{
    fs,
    io::{self, BufWriter, Write},
    path::Path,
};

/// A generated dataset: demos split into training and test sets, all sampled at `rate_hz`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// One of [`NAMES`].
    pub name: &'static str,
    /// Demos to train on.
    pub train: Vec<Demo>,
    /// Held-out demos.
    pub test: Vec<Demo>,
    /// Sample rate of every demo, Hz.
    pub rate_hz: f64,
}

/// The datasets [`generate`] knows.
pub const NAMES: [&str; 3] = ["handwriting", "ur5", "iiwa"];

/// The seed the command line and the reference results use.
pub const DEFAULT_SEED: u64 = 2023;

/// A dataset name that is not one of [`NAMES`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown dataset `{name}`: expected one of {}", .known.join(", "))]
pub struct UnknownDataset {
    /// The name asked for.
    pub name: String,
    /// The names that exist.
    pub known: &'static [&'static str],
}

/// What a generator module tells the dispatcher.
struct Spec {
    name: &'static str,
    /// The demos' columns, in order.
    columns: &'static [&'static str],
    /// Each column's unit, or none where the data have no physical unit.
    units: &'static [&'static str],
    /// Demos in the full set.
    demos: usize,
    /// Share of the demos that go to training, as numerator / denominator.
    train_fraction: (usize, usize),
    rate_hz: f64,
    /// Demo `index` under `seed`.
    demo: fn(u64, usize) -> Demo,
}

/// The unit of built-in dataset `dataset`'s column `column` (`m`, `rad`), where the dataset
/// states one.
pub(crate) fn unit(dataset: &str, column: &str) -> Option<&'static str> {
    let spec = spec(dataset).ok()?;
    let at = spec.columns.iter().position(|&c| c == column)?;
    spec.units.get(at).copied()
}

fn spec(name: &str) -> Result<&'static Spec, UnknownDataset> {
    [&handwriting::SPEC, &ur5::SPEC, &iiwa::SPEC]
        .into_iter()
        .find(|s| s.name == name)
        .ok_or_else(|| UnknownDataset {
            name: name.to_owned(),
            known: &NAMES,
        })
}

/// The full dataset `name` under `seed`, with the paper's demo count and split.
///
/// # Errors
/// [`UnknownDataset`] if `name` is not one of [`NAMES`].
///
/// # Panics
/// Only if a generator draws 1000 infeasible demos in a row. With the documented ranges about
/// one UR5 path in 20 is redrawn, so this signals a bug in a generator's constants.
pub fn generate(name: &str, seed: u64) -> Result<Dataset, UnknownDataset> {
    let s = spec(name)?;
    Ok(assemble(s, seed, s.demos))
}

/// The first `demos` demos of dataset `name` under `seed`, split in the full set's proportion
/// (rounded, keeping at least one demo on each side when `demos ≥ 2`).
///
/// # Errors
/// [`UnknownDataset`] if `name` is not one of [`NAMES`].
///
/// # Panics
/// As [`generate`].
pub fn generate_sized(name: &str, seed: u64, demos: usize) -> Result<Dataset, UnknownDataset> {
    Ok(assemble(spec(name)?, seed, demos))
}

fn assemble(s: &Spec, seed: u64, demos: usize) -> Dataset {
    let (num, den) = s.train_fraction;
    let mut train = (demos * num + den / 2) / den;
    if demos >= 2 {
        train = train.clamp(1, demos - 1);
    }
    let mut all: Vec<Demo> = (0..demos).map(|i| (s.demo)(seed, i)).collect();
    let test = all.split_off(train);
    Dataset {
        name: s.name,
        train: all,
        test,
        rate_hz: s.rate_hz,
    }
}

/// Whether the file `name` is one [`write_csv`] writes for dataset `dataset`: `<dataset>-NNN.csv`.
fn is_own_demo(dataset: &str, name: &str) -> bool {
    name.strip_prefix(dataset)
        .and_then(|n| n.strip_prefix('-'))
        .and_then(|n| n.strip_suffix(".csv"))
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// Checks that `dir` can take dataset `name`: it is a folder that takes new files or not there
/// yet under one ([`crate::io::check_out_folder`]), and its `train` and `test` folders hold no
/// demo files (`*.csv`, `*.npy` in any case, not hidden: what `tandem train` reads, by the
/// same test) but this dataset's own, so that another dataset's demos (or the user's) would
/// not be mixed in. Other files are no concern.
///
/// # Errors
/// [`Error::Usage`] for an unknown dataset; [`Error::Output`] naming the folder and a file
/// that is in the way; [`Error::Io`] if a folder cannot be read.
pub fn check_out(name: &str, dir: &Path) -> Result<()> {
    spec(name).map_err(|e| Error::Usage(e.to_string()))?;
    crate::io::check_out_folder(dir, "the dataset")?;
    for split in ["train", "test"] {
        let folder = dir.join(split);
        if !folder.exists() {
            continue;
        }
        crate::io::check_out_folder(&folder, "the dataset")?;
        let mut foreign: Vec<String> = Vec::new();
        for entry in fs::read_dir(&folder).map_err(crate::error::io(&folder))? {
            let entry = entry.map_err(crate::error::io(&folder))?;
            let file = entry.file_name().to_string_lossy().into_owned();
            // Found here, not after the train demos are written.
            if is_own_demo(name, &file) && entry.path().is_dir() {
                return Err(Error::Output {
                    path: entry.path(),
                    message: format!(
                        "is a folder where {name} writes a demo file; move it, or give another \
                         --out"
                    ),
                });
            }
            if crate::io::is_demo_file(&entry.path()) && !is_own_demo(name, &file) {
                foreign.push(file);
            }
        }
        foreign.sort();
        if let Some(first) = foreign.first() {
            let what = match foreign.len() - 1 {
                0 => format!("{first}, not a {name} demo"),
                n => format!(
                    "{first} and {n} more {}, not {name} demos",
                    crate::error::plural(n, "file")
                ),
            };
            return Err(Error::Output {
                path: folder,
                message: format!(
                    "holds {what}: `tandem train` would read them with it; give an empty \
                     folder or one this command wrote for {name}"
                ),
            });
        }
    }
    Ok(())
}

/// Writes every demo as `dir/train/<demo name>.csv` or `dir/test/<demo name>.csv`: a header row
/// of column names, then one row per sample with each value printed so that it parses back to
/// the same bits. This dataset's demo files of an earlier run that this one does not write are
/// removed; other files are kept.
///
/// # Errors
/// What [`check_out`] finds; an I/O error creating the folders or writing a file.
pub fn write_csv(dataset: &Dataset, dir: &Path) -> Result<()> {
    check_out(dataset.name, dir)?;
    for (split, demos) in [("train", &dataset.train), ("test", &dataset.test)] {
        let folder = dir.join(split);
        fs::create_dir_all(&folder).map_err(crate::error::io(&folder))?;
        let mut written = Vec::with_capacity(demos.len());
        for demo in demos {
            let file = format!("{}.csv", demo.name);
            let path = folder.join(&file);
            write_demo(demo, &path).map_err(crate::error::io(&path))?;
            written.push(file);
        }
        for entry in fs::read_dir(&folder).map_err(crate::error::io(&folder))? {
            let entry = entry.map_err(crate::error::io(&folder))?;
            let file = entry.file_name().to_string_lossy().into_owned();
            if is_own_demo(dataset.name, &file) && !written.contains(&file) {
                let path = entry.path();
                fs::remove_file(&path).map_err(crate::error::io(&path))?;
            }
        }
    }
    Ok(())
}

fn write_demo(demo: &Demo, path: &Path) -> io::Result<()> {
    let mut out = BufWriter::new(fs::File::create(path)?);
    writeln!(out, "{}", crate::io::csv_header(&demo.columns))?;
    for row in &demo.samples {
        let mut first = true;
        for v in row {
            if !first {
                out.write_all(b",")?;
            }
            first = false;
            // `{}` of an f64 is the shortest text that parses back to the same value.
            write!(out, "{v}")?;
        }
        out.write_all(b"\n")?;
    }
    out.flush()
}

/// A demo from its generator's parts.
fn demo(dataset: &str, index: usize, columns: &[&str], samples: Vec<Vec<f64>>) -> Demo {
    Demo::new(
        format!("{dataset}-{index:03}"),
        columns.iter().map(|c| (*c).to_owned()).collect(),
        samples,
    )
}

/// Checks the generators' tests share.
#[cfg(test)]
pub(crate) mod checks {
    use super::{generate_sized, Demo};
    use std::ops::RangeInclusive;

    /// Every value's bits, demo after demo.
    pub fn bits(demos: &[Demo]) -> Vec<u64> {
        demos
            .iter()
            .flat_map(|d| d.samples.iter().flatten().map(|v| v.to_bits()))
            .collect()
    }

    /// Each demo has `columns`, a length in `lengths`, and finite rows as long as `columns`.
    pub fn assert_well_formed(demos: &[Demo], columns: &[&str], lengths: RangeInclusive<usize>) {
        for d in demos {
            assert_eq!(d.columns, columns);
            assert!(
                lengths.contains(&d.len()),
                "{} has {} samples",
                d.name,
                d.len()
            );
            assert!(d
                .samples
                .iter()
                .all(|r| r.len() == columns.len() && r.iter().all(|v| v.is_finite())));
        }
    }

    /// The same seed gives the same bits; another seed other data.
    pub fn assert_deterministic(name: &str, seed: u64, count: usize) {
        let a = generate_sized(name, seed, count).unwrap();
        let b = generate_sized(name, seed, count).unwrap();
        let c = generate_sized(name, seed + 1, count).unwrap();
        assert_eq!(bits(&a.train), bits(&b.train));
        assert_eq!(bits(&a.test), bits(&b.test));
        assert_ne!(a.train, c.train);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_are_the_columns_own() {
        for name in NAMES {
            let spec = spec(name).unwrap();
            assert!(
                spec.units.is_empty() || spec.units.len() == spec.columns.len(),
                "{name}"
            );
        }
        assert_eq!(unit("ur5", "obj_x"), Some("m"));
        assert_eq!(unit("ur5", "q6"), Some("rad"));
        assert_eq!(unit("iiwa", "racket_rz"), Some("rad"));
        assert_eq!(unit("iiwa", "racket_z"), Some("m"));
        assert_eq!(unit("handwriting", "x"), None);
        // A column the dataset does not have has no unit (a name starting with q was taken
        // for an angle).
        assert_eq!(unit("ur5", "quality"), None);
        assert_eq!(unit("tennis", "q1"), None);
    }

    #[test]
    fn unknown_names_are_reported_with_the_known_ones() {
        let err = generate("ur10", 1).unwrap_err();
        assert_eq!(err.name, "ur10");
        let text = err.to_string();
        assert!(
            text.contains("ur10") && NAMES.iter().all(|n| text.contains(n)),
            "{text}"
        );
    }

    #[test]
    fn reduced_sets_keep_the_split_and_are_prefixes() {
        let small = generate_sized("handwriting", 9, 10).unwrap();
        assert_eq!((small.train.len(), small.test.len()), (8, 2));
        let big = generate_sized("handwriting", 9, 20).unwrap();
        assert_eq!(small.train[..], big.train[..8]);
        let tiny = generate_sized("handwriting", 9, 2).unwrap();
        assert_eq!((tiny.train.len(), tiny.test.len()), (1, 1));
        assert!(generate_sized("handwriting", 9, 0)
            .unwrap()
            .train
            .is_empty());
    }

    #[test]
    fn csv_round_trips_every_bit() {
        let data = generate_sized("handwriting", 3, 3).unwrap();
        let dir = tempfile::tempdir().unwrap();
        write_csv(&data, dir.path()).unwrap();
        for (split, demos) in [("train", &data.train), ("test", &data.test)] {
            for d in demos {
                let text =
                    fs::read_to_string(dir.path().join(split).join(format!("{}.csv", d.name)))
                        .unwrap();
                let mut lines = text.lines();
                assert_eq!(lines.next().unwrap(), d.columns.join(","));
                let rows: Vec<Vec<f64>> = lines
                    .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
                    .collect();
                assert_eq!(rows, d.samples);
            }
        }
    }
}
