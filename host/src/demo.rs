//! A demonstration: one recording, one row per sample at a fixed rate, named columns.

use std::path::PathBuf;

/// One demonstration. `samples[k][c]` is column `c` at sample `k`.
#[derive(Clone, Debug, PartialEq)]
pub struct Demo {
    /// Its name in tables and reports: the file name without the extension, or generator and
    /// index.
    pub name: String,
    /// The file it was read from; `None` for a generated demo.
    pub path: Option<PathBuf>,
    /// Column names, in order.
    pub columns: Vec<String>,
    /// Rows of values, each as long as `columns`.
    pub samples: Vec<Vec<f64>>,
    /// For a demo read from a CSV file, the file line of each sample (the header is line 1 and
    /// blank lines count, as in the reader's errors); empty otherwise.
    pub lines: Vec<usize>,
}

impl Demo {
    /// A demo not read from a file (generated): no path, no file lines.
    pub fn new(name: String, columns: Vec<String>, samples: Vec<Vec<f64>>) -> Self {
        Self {
            name,
            path: None,
            columns,
            samples,
            lines: Vec::new(),
        }
    }

    /// Number of samples T.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether the demo has no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Index of a column by name.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// A whole column by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column_index(name)?;
        self.samples.iter().map(|row| row.get(c).copied()).collect()
    }

    /// The demo as errors name it: its file, or the name of a generated demo.
    pub fn origin(&self) -> String {
        self.path
            .as_ref()
            .map_or_else(|| self.name.clone(), |p| p.display().to_string())
    }

    /// Where sample `k` (from 0) is, as the readers' errors say it: `row L` for the file line of
    /// a CSV sample; otherwise `sample K`, counted from 1 as the `.npy` reader counts rows.
    pub fn sample_at(&self, k: usize) -> String {
        match self.lines.get(k) {
            Some(line) => format!("row {line}"),
            None => format!("sample {}", k + 1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_is_named_by_its_file_line_when_it_has_one() {
        let mut demo = Demo::new("d".into(), vec!["x".into()], vec![vec![1.0], vec![2.0]]);
        assert_eq!(
            (demo.origin(), demo.sample_at(1)),
            ("d".into(), "sample 2".into())
        );
        demo.path = Some("demos/d.csv".into());
        demo.lines = vec![2, 5];
        assert_eq!(
            (demo.origin(), demo.sample_at(1)),
            ("demos/d.csv".into(), "row 5".into())
        );
    }
}
