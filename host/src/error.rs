//! The host crate's one error type. Every message says what was wrong and where.

use std::path::PathBuf;

/// Everything that can go wrong reading, training, writing or evaluating.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A path given for output cannot take it: a file where a folder is wanted, a folder
    /// where a file is, or a folder holding files this tool did not write.
    #[error("{path}: {message}")]
    Output {
        /// The path given.
        path: PathBuf,
        /// What it is and what it was wanted for.
        message: String,
    },
    /// A report figure could not be drawn.
    #[error("{path}: drawing the figure: {message}")]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// What the plotting library said.
        message: String,
    },
    /// A demo folder holds no demo files.
    #[error(
        "{path}: no demo files (*.csv or *.npy) found{}",
        subfolders_hint(subfolders)
    )]
    EmptyFolder {
        /// The folder.
        path: PathBuf,
        /// Its subfolders that hold demo files (they are not read).
        subfolders: Vec<String>,
    },
    /// Two files of a demo folder have one name, differing only in the extension, so they would
    /// be the same demo twice.
    #[error("{first} and {second}: two files for demo `{name}` (keep one)")]
    SameDemo {
        /// The demo's name, the file name without the extension.
        name: String,
        /// The first file, in file-name order.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// A CSV file is malformed.
    #[error("{path}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// What and where (row, column).
        message: String,
    },
    /// A column named in the config is not in a demo file.
    #[error("{path}: missing column `{column}` (the file has: {available})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column the config asks for.
        column: String,
        /// The columns the file has.
        available: String,
    },
    /// A cell is not a number, or not finite.
    #[error("{path}: {at}, column `{column}`: {message}")]
    Value {
        /// The file.
        path: PathBuf,
        /// Where in the file: `row L` of a CSV (its 1-based line, the header line 1), `sample K`
        /// (from 1) of a `.npy`, as [`crate::Demo::sample_at`] names them.
        at: String,
        /// Column name.
        column: String,
        /// What is wrong with the value.
        message: String,
    },
    /// A demo or an input file has no samples (no data rows).
    #[error("{path}: no samples (the file has no data rows)")]
    NoSamples {
        /// The file.
        path: PathBuf,
    },
    /// A test demo with one sample: it has no phase to score (0 at a demo's first sample, 1 at
    /// its last).
    #[error("{path}: 1 sample: a test demo needs at least 2 (its true phase runs from 0 at the first sample to 1 at the last)")]
    OneTestSample {
        /// The file (or generated demo's name).
        path: PathBuf,
    },
    /// A demo folder split by holding out every fifth demo has too few to hold one out.
    #[error("{path}: {}, but holding out every 5th for testing needs at least 5 (or give --test with a folder of test demos)", count(*found, "demo"))]
    TooFewToSplit {
        /// The folder.
        path: PathBuf,
        /// The demos it holds.
        found: usize,
    },
    /// There are no test demos to evaluate on or replay.
    #[error("no test demos")]
    NoTestDemos,
    /// A demo has too few samples for the basis.
    #[error("{demo}: {}, but space `{space}` has {basis} basis functions (a demo needs at least as many samples as the largest basis)", count(*samples, "sample"))]
    TooShort {
        /// The demo: its file, or the name of a generated demo ([`crate::Demo::origin`]).
        demo: String,
        /// Its samples.
        samples: usize,
        /// The space with the most basis functions.
        space: String,
        /// That space's basis count.
        basis: usize,
    },
    /// A `.npy` file is malformed or of an unsupported kind.
    #[error("{path}: {message}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The config is malformed or out of range.
    #[error("{path}: {message}")]
    Config {
        /// The config file (or `<built-in NAME>`).
        path: PathBuf,
        /// Which key and what is wrong.
        message: String,
    },
    /// A model file is invalid.
    #[error("{path}: {source}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What the decoder found.
        source: tandem_core::Error,
    },
    /// A model's metadata section is missing or malformed.
    #[error("{path}: model metadata: {message}")]
    Metadata {
        /// The model file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A demo's values, or the weights or LMO terms fitted to them, lie beyond what the model's
    /// scalar holds (`Real::LIMIT`): the model could not be loaded.
    #[error("{demo}: {message}")]
    Range {
        /// The demo: its file, or the name of a generated demo ([`crate::Demo::origin`]).
        demo: String,
        /// Which column and sample (its file line for a CSV), the value and the limit.
        message: String,
    },
    /// Training failed numerically.
    #[error("training: {0}")]
    Training(String),
    /// The filter reported an error during inference.
    #[error("{path}: {at}: {source}")]
    Step {
        /// The input file.
        path: PathBuf,
        /// Where the sample is: `row L` for its line in a CSV file, else `sample K` (from 1).
        at: String,
        /// What the filter said.
        source: tandem_core::Error,
    },
    /// Anything else the user asked for that cannot be done.
    #[error("{0}")]
    Usage(String),
}

/// Shorthand.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `n` and `noun`, the noun plural unless `n` is 1: `1 column`, `3 columns`.
pub(crate) fn count(n: usize, noun: &str) -> String {
    format!("{n} {}", plural(n, noun))
}

/// `noun` as [`count`] writes it after `n`: plural unless `n` is 1 (`79 more files`).
pub(crate) fn plural(n: usize, noun: &str) -> String {
    format!("{noun}{}", if n == 1 { "" } else { "s" })
}

/// `v` as the shortest text that reads back to it, as `{}` prints it (`0.01`, `120`), but in
/// exponent form where `{}` would run to many digits (`1e300`, `1e-300`, where `{:?}` uses it):
/// `{}` of an f64 never uses an exponent, and printed a rate of 1e300 in 301 digits.
pub(crate) fn compact<F: std::fmt::Display + std::fmt::Debug>(v: F) -> String {
    let debug = format!("{v:?}");
    if debug.contains('e') {
        debug
    } else {
        v.to_string()
    }
}

/// `v` to four significant digits in exponent form, without trailing zeros (`1e8`, `5.632e6`,
/// `-1.25e-3`), and 0 as `0`.
pub(crate) fn sci(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let text = format!("{v:.3e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) if mantissa.contains('.') => {
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{mantissa}e{exponent}")
        }
        _ => text,
    }
}

/// Attaches a path to an I/O error.
pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.into();
    move |source| Error::Io { path, source }
}

/// What [`Error::EmptyFolder`] says of the subfolders holding demos: none, or which to give.
fn subfolders_hint(subfolders: &[String]) -> String {
    match subfolders {
        [] => String::new(),
        [one] => format!("; its subfolder {one} holds some (subfolders are not read: give it)"),
        more => format!(
            "; its subfolders {} hold some (subfolders are not read: give one)",
            crate::io::listed(more)
        ),
    }
}

/// The one-line message the command line prints for `err`: its own text, then each cause's
/// that the text before it does not already end with (this crate's errors quote their source,
/// so printing the whole chain would say it twice).
pub fn report(err: &anyhow::Error) -> String {
    let mut chain = err.chain().map(ToString::to_string);
    let mut text = chain.next().unwrap_or_default();
    for cause in chain {
        if !text.ends_with(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sample_is_not_plural() {
        let short = |samples| Error::TooShort {
            demo: "d.csv".into(),
            samples,
            space: "x".into(),
            basis: 9,
        };
        assert!(
            short(1).to_string().starts_with("d.csv: 1 sample, but"),
            "{}",
            short(1)
        );
        assert!(short(3).to_string().starts_with("d.csv: 3 samples, but"));
        let split = Error::TooFewToSplit {
            path: "d".into(),
            found: 1,
        };
        assert!(split.to_string().starts_with("d: 1 demo, but"), "{split}");
    }

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(sci(1e8), "1e8");
        assert_eq!(sci(1e6), "1e6");
        assert_eq!(sci(5_631_738.96), "5.632e6");
        assert_eq!(sci(-0.00125), "-1.25e-3");
        assert_eq!(sci(0.0), "0");
        assert_eq!(sci(0.01), "1e-2");
    }

    #[test]
    fn a_model_error_is_reported_once() {
        let err = anyhow::Error::from(Error::Model {
            path: "m.tdm".into(),
            source: tandem_core::Error::Version { found: 5 },
        });
        assert_eq!(report(&err), "m.tdm: unsupported model format version 5");
        let err = err.context("loading the model");
        assert_eq!(
            report(&err),
            "loading the model: m.tdm: unsupported model format version 5"
        );
        let err = anyhow::Error::from(Error::Usage("no such config".into()));
        assert_eq!(report(&err), "no such config");
    }
}
