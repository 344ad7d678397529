//! Reading demonstrations: CSV files with a header row, or `.npy` arrays; writing a CSV header;
//! atomic writes.

use crate::{
    error::{count, io},
    Demo, Error, Result,
};
use std::{
    io::Write,
    path::{Path, PathBuf},
};

/// How to treat empty cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cells {
    /// Every cell must hold a finite number (training).
    Required,
    /// An empty cell, or a NaN in a `.npy`, is a missing value, stored as NaN (inference: a
    /// partial sample).
    MayBeEmpty,
}

/// The names of a `.npy` array's columns, and where they come from, which the error for an
/// array of another column count says.
#[derive(Clone, Copy, Debug)]
pub enum NpyColumns<'a> {
    /// A config's `npy_columns`.
    Config(&'a [String]),
    /// The `npy_columns` the model in file `model` was trained with.
    Model {
        /// The model file.
        model: &'a Path,
        /// Its `npy_columns`.
        names: &'a [String],
    },
    /// The observed columns of the model in file `model`, which keeps no `npy_columns`.
    Observed {
        /// The model file.
        model: &'a Path,
        /// Its observed columns, in state order.
        names: &'a [String],
    },
}

impl NpyColumns<'_> {
    /// The column names.
    pub fn names(&self) -> &[String] {
        match self {
            Self::Config(names) | Self::Model { names, .. } | Self::Observed { names, .. } => names,
        }
    }

    /// What an array of `found` columns is told when that is not as many as the names.
    fn mismatch(&self, found: usize) -> String {
        let names = self.names();
        let (n, list) = (names.len(), listed(names));
        let found = count(found, "column");
        match self {
            Self::Config(_) if n == 0 => format!(
                "{found}, and a .npy array names none: set the config's npy_columns to their \
                 names, in array column order (npy_columns = [\"x\", \"y\", …], before the \
                 first [[space]])"
            ),
            Self::Config(_) => format!("{found}, but the config's npy_columns names {n}"),
            Self::Model { model, .. } => format!(
                "{found}, but model {} was trained on arrays of {} ({list})",
                model.display(),
                count(n, "column")
            ),
            Self::Observed { model, .. } => format!(
                "{found}, but model {} keeps no npy_columns (trained on CSV demos, or before \
                 models kept them), so an array must hold just its {} ({list}): retrain with \
                 the config's npy_columns, or give a CSV",
                model.display(),
                count(n, "observed column")
            ),
        }
    }
}

/// At most this many names in a message that lists a header's columns…
const LISTED_NAMES: usize = 20;
/// …and about this many characters of them.
const LISTED_CHARS: usize = 300;
/// A name or a cell in a message is cut to this many characters.
const SHOWN_CHARS: usize = 80;

/// `text` (a column name, a cell) for an error message: control characters escaped as
/// [`char::escape_default`] does (`\u{0}`, `\n`), so that a terminal is sent none, and cut to
/// about 80 characters, ending `…`.
pub fn shown(text: &str) -> String {
    let (mut out, mut chars) = (String::new(), 0);
    for c in text.chars() {
        if chars >= SHOWN_CHARS {
            out.push('…');
            break;
        }
        if c.is_control() {
            let escaped = c.escape_default();
            chars += escaped.len();
            out.extend(escaped);
        } else {
            chars += 1;
            out.push(c);
        }
    }
    out
}

/// `names` (a header's columns) for an error message: the first of them, each [`shown`],
/// joined by `, ` — at most 20, and about 300 characters — then `… and K more`.
pub fn listed<S: AsRef<str>>(names: &[S]) -> String {
    let (mut out, mut chars) = (String::new(), 0);
    for (i, name) in names.iter().enumerate() {
        let name = shown(name.as_ref());
        let len = name.chars().count();
        if i == LISTED_NAMES || (i > 0 && chars + 2 + len > LISTED_CHARS) {
            return format!("{out} … and {} more", names.len() - i);
        }
        if i > 0 {
            out.push_str(", ");
            chars += 2;
        }
        out.push_str(&name);
        chars += len;
    }
    out
}

/// Reads every `*.csv` and `*.npy` file of a folder, sorted by file name, keeping only the
/// columns `wanted` (as [`read_demo`]; `.npy` columns are named by `npy_columns`).
///
/// Extensions match in any case (`demo_001.CSV`); hidden files, whose names start with `.`
/// (macOS's `._demo_001.csv`, editors' lock files), are not demos and are skipped.
///
/// # Errors
/// [`Error::EmptyFolder`] when there are none; [`Error::SameDemo`] for two files of one name
/// (`demo_003.csv` and `demo_003.npy`); otherwise as [`read_demo`].
pub fn read_folder(dir: &Path, npy_columns: &[String], wanted: &[String]) -> Result<Vec<Demo>> {
    let paths = demo_files(dir)?;
    if paths.is_empty() {
        let mut subfolders: Vec<String> = std::fs::read_dir(dir)
            .map(|entries| {
                entries
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_dir() && demo_files(p).is_ok_and(|f| !f.is_empty()))
                    .map(|p| p.display().to_string())
                    .collect()
            })
            .unwrap_or_default();
        subfolders.sort();
        return Err(Error::EmptyFolder {
            path: dir.to_path_buf(),
            subfolders,
        });
    }
    let mut stems = std::collections::HashMap::new();
    for p in &paths {
        check_regular(p)?;
        if let Some(first) = stems.insert(demo_name(p), p) {
            return Err(Error::SameDemo {
                name: demo_name(p),
                first: first.clone(),
                second: p.clone(),
            });
        }
    }
    paths
        .iter()
        .map(|p| read_demo(p, NpyColumns::Config(npy_columns), Cells::Required, wanted))
        .collect()
}

/// Refuses a demo of a folder that is not a regular file (a FIFO would block the read until
/// something writes to it; training had hung there) or a symlink to nothing, saying which.
fn check_regular(path: &Path) -> Result<()> {
    let refuse = |what: String| {
        Err(Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(what),
        })
    };
    let meta = match std::fs::metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let target =
                std::fs::read_link(path).map_or_else(|_| "?".into(), |t| t.display().to_string());
            return refuse(format!(
                "a symlink to {target}, which does not exist: a demo folder's demos are files"
            ));
        }
        Err(e) => return Err(io(path)(e)),
    };
    if meta.is_file() {
        return Ok(());
    }
    use std::os::unix::fs::FileTypeExt;
    let kind = meta.file_type();
    let what = if kind.is_dir() {
        "a folder"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "a device"
    };
    refuse(format!(
        "{what}, not a file: a demo folder's demos are files (move it out of the folder)"
    ))
}

/// The files of `dir` that [`read_folder`] reads as demos (`*.csv`, `*.npy` in any case, not
/// hidden), sorted by name.
///
/// # Errors
/// [`Error::Io`] when the folder cannot be read.
pub fn demo_files(dir: &Path) -> Result<Vec<PathBuf>> {
    if dir.is_file() {
        return Err(Error::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::other(
                "a file, not a folder: --demos, --train and --test take a folder of demo files \
                 (*.csv, *.npy); tandem infer --input takes one demo",
            ),
        });
    }
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| is_demo_file(p))
        .collect();
    paths.sort();
    Ok(paths)
}

/// Whether `a` and `b` are one existing regular file, however each is spelled (`./x.csv`, a
/// symbolic link, `/dev/stdout` redirected to it): the same canonical path. A hard link is
/// another name for the file, which [`write_atomic`]'s rename over it leaves as it was; a path
/// that is not there, or not a regular file (a terminal, a pipe), is the same as nothing.
pub fn same_file(a: &Path, b: &Path) -> bool {
    let regular = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.is_file());
    if !(regular(a) && regular(b)) {
        return false;
    }
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Whether [`read_folder`] takes `path` for a demo: a `.csv` or `.npy` file, in any case, whose
/// name does not start with `.` (hidden files such as macOS's `._demo_001.csv`).
pub(crate) fn is_demo_file(path: &Path) -> bool {
    let hidden = path
        .file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with('.'));
    !hidden && (has_extension(path, "csv") || has_extension(path, "npy"))
}

/// Whether `path` ends in `.ext`, in any case.
fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case(ext))
}

/// Reads one demo file (`.npy` by extension, in any case, its columns named by `npy`; CSV
/// otherwise), keeping only the columns `wanted`, in the file's order. With
/// [`Cells::MayBeEmpty`] an empty CSV cell or a NaN in a `.npy` is a missing value (NaN). The
/// cells of other columns are not read (a log's timestamps or notes may be text), but every row
/// must still have as many cells as the header.
///
/// # Errors
/// [`Error::Io`], [`Error::Csv`] (ragged rows, no header, a column named twice),
/// [`Error::Value`] (a cell that is not a finite number, naming row and column),
/// [`Error::Npy`], or [`Error::MissingColumn`] naming the file when it lacks a wanted column.
pub fn read_demo(path: &Path, npy: NpyColumns, cells: Cells, wanted: &[String]) -> Result<Demo> {
    if has_extension(path, "npy") {
        self::npy(path, npy, Some(wanted), cells)
    } else {
        csv(path, cells, Some(wanted))
    }
}

fn demo_name(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// The indices of the columns to read: those `wanted`, or every named one.
///
/// # Errors
/// [`Error::MissingColumn`] for a wanted column not among `columns`.
fn kept(path: &Path, columns: &[String], wanted: Option<&[String]>) -> Result<Vec<usize>> {
    let Some(wanted) = wanted else {
        return Ok((0..columns.len())
            .filter(|&i| !columns[i].is_empty())
            .collect());
    };
    if let Some(absent) = wanted.iter().find(|w| !columns.contains(w)) {
        let named: Vec<&String> = columns.iter().filter(|c| !c.is_empty()).collect();
        let mut available = listed(&named);
        // A comment line above the header: read as the header.
        if columns.first().is_some_and(|c| c.starts_with('#')) {
            available = format!(
                "{available}; its first line starts with `#`: tandem reads the first line as the \
                 header, so remove the comment lines above it"
            );
        }
        // One column whose name holds another separator: the file is not comma-separated.
        if let [only] = columns {
            let other = if only.contains(';') {
                Some("`;`")
            } else {
                only.contains('\t').then_some("tabs")
            };
            if let Some(other) = other {
                available = format!(
                    "`{}`, one column: is it separated by {other}? tandem reads commas",
                    shown(only)
                );
            }
        }
        return Err(Error::MissingColumn {
            path: path.to_path_buf(),
            column: absent.clone(),
            available,
        });
    }
    Ok((0..columns.len())
        .filter(|&i| wanted.contains(&columns[i]))
        .collect())
}

/// Reads a CSV demo, every named column: a header row of column names, then one row of numbers
/// per sample. Blank lines are skipped; the rows errors name are file lines (the header is line
/// 1). A column without a name (as a trailing comma on every line makes) is not read.
///
/// # Errors
/// As [`read_demo`].
pub fn read_csv(path: &Path, cells: Cells) -> Result<Demo> {
    csv(path, cells, None)
}

fn csv(path: &Path, cells: Cells, wanted: Option<&[String]>) -> Result<Demo> {
    let file = std::fs::File::open(path).map_err(io(path))?;
    csv_from(path, file, cells, wanted)
}

/// [`csv`] reading file `path` from `file`. The header is read and checked before the rows: a
/// file without a wanted column is refused having read its first lines, not the whole file.
fn csv_from(
    path: &Path,
    file: impl std::io::Read,
    cells: Cells,
    wanted: Option<&[String]>,
) -> Result<Demo> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(Kept::new(file));
    let csv_err = |message: String| Error::Csv {
        path: path.to_path_buf(),
        message,
    };
    let header = reader.headers().cloned();
    if reader
        .get_ref()
        .bytes()
        .starts_with(&tandem_core::model::MAGIC)
    {
        return Err(csv_err(
            "is a tandem model file (it starts with the model format's magic bytes), not a demo"
                .into(),
        ));
    }
    if let Some(encoding) = utf16(reader.get_ref().bytes()) {
        return Err(csv_err(format!(
            "the file is {encoding} text; tandem reads CSV in UTF-8 (or ASCII): save it as UTF-8"
        )));
    }
    if let Some(kind) = compressed(reader.get_ref().bytes()) {
        return Err(csv_err(format!(
            "the file is {kind}, not CSV text: decompress it first"
        )));
    }
    if let Some(e) = reader.get_ref().error.take() {
        return Err(io(path)(e));
    }
    let columns: Vec<String> = header
        .map_err(|e| match e.kind() {
            csv::ErrorKind::Utf8 { err, .. } => csv_err(format!(
                "header: not UTF-8 text (field {}): tandem reads CSV in UTF-8 (or ASCII); is it \
                 a binary file?",
                err.field() + 1
            )),
            _ => csv_err(format!("header: {e}")),
        })?
        .iter()
        .map(|c| c.trim().to_string())
        .collect();
    if columns.is_empty() || columns.iter().all(String::is_empty) {
        return Err(csv_err("no header row".into()));
    }
    // A second column of one name would go unread (a lookup finds the first): say so instead.
    let mut first = std::collections::HashMap::with_capacity(columns.len());
    for (j, name) in columns.iter().enumerate().filter(|(_, c)| !c.is_empty()) {
        if let Some(i) = first.insert(name.as_str(), j) {
            return Err(csv_err(format!(
                "header: column `{}` is named twice (columns {} and {})",
                shown(name),
                i + 1,
                j + 1
            )));
        }
    }
    let keep = kept(path, &columns, wanted)?;
    let (mut samples, mut lines) = (Vec::new(), Vec::new());
    let mut record = csv::StringRecord::new();
    loop {
        let before = reader.position().clone();
        let read = reader.read_record(&mut record);
        if let Some(e) = reader.get_ref().error.take() {
            return Err(io(path)(e));
        }
        let bytes = reader.get_ref().bytes();
        match read {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                let line = start_line(bytes, e.position().unwrap_or(&before));
                return Err(csv_err(format!("row {line}: {e}")));
            }
        }
        let line = start_line(bytes, record.position().unwrap_or(&before));
        if record.len() != columns.len() {
            // A quote never closed takes the rest of the file, line breaks and all, into one
            // field.
            let unclosed = record.iter().any(|f| f.contains('\n'));
            return Err(csv_err(format!(
                "row {line}: {}, the header has {}{}",
                count(record.len(), "field"),
                count(columns.len(), "column"),
                if unclosed {
                    " (an unclosed `\"` in this row runs on to the end of the file?)"
                } else {
                    ""
                }
            )));
        }
        let row = keep
            .iter()
            .map(|&c| parse_cell(&record[c], cells, path, line, &columns[c]))
            .collect::<Result<Vec<f64>>>()?;
        samples.push(row);
        lines.push(line);
    }
    Ok(Demo {
        name: demo_name(path),
        path: Some(path.to_path_buf()),
        columns: keep.iter().map(|&c| columns[c].clone()).collect(),
        samples,
        lines,
    })
}

/// A file being read, with the bytes read so far kept (the rows' line numbers are counted in
/// them) and a read error kept for its own message (the csv reader would report it as a CSV
/// error).
struct Kept<R> {
    inner: R,
    seen: Vec<u8>,
    error: std::cell::Cell<Option<std::io::Error>>,
}

impl<R> Kept<R> {
    fn new(inner: R) -> Self {
        Self {
            inner,
            seen: Vec::new(),
            error: std::cell::Cell::new(None),
        }
    }

    fn bytes(&self) -> &[u8] {
        &self.seen
    }
}

impl<R: std::io::Read> std::io::Read for Kept<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        match self.inner.read(buf) {
            Ok(n) => {
                self.seen.extend_from_slice(&buf[..n]);
                Ok(n)
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Err(e),
            Err(e) => {
                // The reader sees the end of the file; the caller the error.
                self.error.set(Some(e));
                Ok(0)
            }
        }
    }
}

/// What compressed file `start` (its first bytes) begins, by the format's magic bytes; `None`
/// for anything else.
fn compressed(start: &[u8]) -> Option<&'static str> {
    // bzip2's "BZh" could begin a header ("BZheight,…"): with its block size digit and block
    // magic only.
    if let [b'B', b'Z', b'h', b'1'..=b'9', rest @ ..] = start {
        if rest.starts_with(b"1AY&SY") {
            return Some("bzip2-compressed");
        }
    }
    [
        (&b"\x1f\x8b"[..], "gzip-compressed"),
        (b"PK\x03\x04", "a zip archive"),
        (b"\xfd7zXZ\x00", "xz-compressed"),
        (b"\x28\xb5\x2f\xfd", "zstd-compressed"),
    ]
    .into_iter()
    .find(|(magic, _)| start.starts_with(magic))
    .map(|(_, kind)| kind)
}

/// The encoding of a UTF-16 file from its first bytes (a byte-order mark, or ASCII text with a
/// zero byte after or before every character), `None` for anything else.
pub(crate) fn utf16(start: &[u8]) -> Option<&'static str> {
    match start {
        [0xFF, 0xFE, ..] => return Some("UTF-16 (little-endian)"),
        [0xFE, 0xFF, ..] => return Some("UTF-16 (big-endian)"),
        _ => {}
    }
    let pairs: Vec<&[u8]> = start.chunks_exact(2).take(8).collect();
    if pairs.len() < 2 {
        return None;
    }
    let ascii = |b: u8| b.is_ascii_graphic() || b" \t\r\n".contains(&b);
    if pairs.iter().all(|p| p[1] == 0 && ascii(p[0])) {
        Some("UTF-16 (little-endian)")
    } else if pairs.iter().all(|p| p[0] == 0 && ascii(p[1])) {
        Some("UTF-16 (big-endian)")
    } else {
        None
    }
}

/// The file line (1-based, the header is line 1) on which the record read from `at` starts.
///
/// A row number is the line an editor shows: the csv reader skips blank lines but puts a
/// record's position before them, so they are counted here; a record spanning lines (a quoted
/// line break) is named by its first.
fn start_line(bytes: &[u8], at: &csv::Position) -> usize {
    let from = usize::try_from(at.byte()).map_or(bytes.len(), |b| b.min(bytes.len()));
    let blank = bytes[from..]
        .iter()
        .take_while(|&&b| b == b'\n' || b == b'\r')
        .filter(|&&b| b == b'\n')
        .count();
    usize::try_from(at.line())
        .unwrap_or(usize::MAX)
        .saturating_add(blank)
}

fn parse_cell(cell: &str, cells: Cells, path: &Path, row: usize, column: &str) -> Result<f64> {
    let value_err = |message: String| Error::Value {
        path: path.to_path_buf(),
        at: format!("row {row}"),
        column: shown(column),
        message,
    };
    let cell = cell.trim();
    if cell.is_empty() {
        return match cells {
            Cells::MayBeEmpty => Ok(f64::NAN),
            Cells::Required => Err(value_err("empty cell".into())),
        };
    }
    let v: f64 = cell
        .parse()
        .map_err(|_| value_err(format!("`{}` is not a number", shown(cell))))?;
    if !v.is_finite() {
        return Err(value_err(format!("`{}` is not finite", shown(cell))));
    }
    Ok(v)
}

/// Reads a 2-D `.npy` array of `<f8` or `<f4` (C or Fortran order), every column; its columns
/// are named by `columns`, a config's `npy_columns` ([`read_demo`] takes names from elsewhere).
///
/// # Errors
/// [`Error::Npy`] for a bad magic, header, dtype, shape or column count; [`Error::Value`] for a
/// non-finite value, naming its `sample K` (from 1).
pub fn read_npy(path: &Path, columns: &[String]) -> Result<Demo> {
    npy(path, NpyColumns::Config(columns), None, Cells::Required)
}

/// A `.npy`'s columns `wanted` (all when `None`); with [`Cells::MayBeEmpty`] a NaN is a
/// missing value, as an empty CSV cell is.
fn npy(path: &Path, names: NpyColumns, wanted: Option<&[String]>, cells: Cells) -> Result<Demo> {
    let columns = names.names();
    let bytes = std::fs::read(path).map_err(io(path))?;
    let npy_err = |message: &str| Error::Npy {
        path: path.to_path_buf(),
        message: message.into(),
    };
    if bytes.starts_with(&tandem_core::model::MAGIC) {
        return Err(npy_err(
            "is a tandem model file (it starts with the model format's magic bytes), not a demo",
        ));
    }
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(npy_err("not a .npy file (bad magic)"));
    }
    let (header_len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(npy_err("unsupported .npy version")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| npy_err("truncated header"))?;
    // Keys quoted as numpy writes them ('descr'), or in double quotes, which it reads too.
    let field = |key: &str| -> Option<&str> {
        let at = header
            .find(&format!("'{key}'"))
            .or_else(|| header.find(&format!("\"{key}\"")))?
            + key.len()
            + 2;
        let rest = header[at..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest)
    };
    let descr = field("descr").ok_or_else(|| npy_err("header has no 'descr'"))?;
    let dtype = descr
        .strip_prefix(['\'', '"'])
        .and_then(|d| d.split(['\'', '"']).next())
        .unwrap_or(descr);
    // `=` is the writing machine's order: little-endian on the machines tandem runs on.
    let native = cfg!(target_endian = "little");
    let width = match dtype {
        "<f8" => 8,
        "<f4" => 4,
        "=f8" if native => 8,
        "=f4" if native => 4,
        _ => {
            let what = match dtype {
                ">f8" | ">f4" => " (big-endian)",
                _ => "",
            };
            return Err(npy_err(&format!(
                "dtype `{}`{what}: tandem reads little-endian float64 or float32 ('<f8', '<f4'); \
                 convert it with numpy's arr.astype('<f8')",
                shown(dtype)
            )));
        }
    };
    let fortran = field("fortran_order").is_some_and(|v| v.starts_with("True"));
    let shape_text = field("shape").ok_or_else(|| npy_err("header has no 'shape'"))?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| npy_err("malformed shape"))?;
    let dims: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| npy_err("malformed shape")))
        .collect::<Result<_>>()?;
    let [rows, cols] = dims[..] else {
        let hint = match dims[..] {
            [k] => format!(": {k} values in a row; one column of samples is shape ({k}, 1)"),
            _ => String::new(),
        };
        return Err(npy_err(&format!(
            "array must be 2-D (samples × columns), found {}{hint}",
            count(dims.len(), "dimension")
        )));
    };
    if cols == 0 {
        // Any number of empty rows fits in no data bytes; they would still be allocated.
        return Err(npy_err(&format!(
            "shape ({rows}, 0): the array has no columns"
        )));
    }
    if cols != columns.len() {
        let mut message = names.mismatch(cols);
        if rows == columns.len() && rows >= 2 && cols > rows {
            message.push_str(&format!(
                " (the array is ({rows}, {cols}): transposed? Its rows must be the samples)"
            ));
        }
        return Err(npy_err(&message));
    }
    let data = &bytes[start + header_len..];
    let needed = rows
        .checked_mul(cols)
        .and_then(|n| n.checked_mul(width))
        .ok_or_else(|| npy_err(&format!("shape ({rows}, {cols}) is too large")))?;
    if data.len() != needed {
        return Err(npy_err(&format!(
            "{} data bytes, shape needs {needed}",
            data.len()
        )));
    }
    let value = |i: usize| -> f64 {
        let b = &data[i * width..(i + 1) * width];
        if width == 8 {
            f64::from_le_bytes(b.try_into().unwrap_or([0; 8]))
        } else {
            f64::from(f32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
        }
    };
    let keep = kept(path, columns, wanted)?;
    let mut samples = vec![vec![0.0; keep.len()]; rows];
    for (r, row) in samples.iter_mut().enumerate() {
        for (&c, v) in keep.iter().zip(row.iter_mut()) {
            *v = value(if fortran { c * rows + r } else { r * cols + c });
            let missing = v.is_nan() && cells == Cells::MayBeEmpty;
            if !(v.is_finite() || missing) {
                return Err(Error::Value {
                    path: path.to_path_buf(),
                    at: format!("sample {}", r + 1),
                    column: columns[c].clone(),
                    message: format!("{v} is not finite"),
                });
            }
        }
    }
    Ok(Demo {
        name: demo_name(path),
        path: Some(path.to_path_buf()),
        columns: keep.iter().map(|&c| columns[c].clone()).collect(),
        samples,
        lines: Vec::new(),
    })
}

/// `names` as a CSV header line, without its line break: fields joined by commas, a field
/// holding a comma, a double quote, CR or LF in double quotes with its quotes doubled (RFC
/// 4180), so that a column name read from a quoted header (`"hand x, m"`) is written back as
/// one field.
pub fn csv_header<S: AsRef<str>>(names: &[S]) -> String {
    let fields: Vec<std::borrow::Cow<str>> = names
        .iter()
        .map(|name| {
            let name = name.as_ref();
            if name.contains([',', '"', '\r', '\n']) {
                format!("\"{}\"", name.replace('"', "\"\"")).into()
            } else {
                name.into()
            }
        })
        .collect();
    fields.join(",")
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, flushed, then renamed over
/// it. A failure at any point leaves the previous file intact and no temporary file behind.
///
/// A symbolic link stays a link: the file it points to is the one replaced (or made). A path
/// that is not a regular file — `/dev/null`, a FIFO, a terminal, or an open descriptor such as
/// `/dev/stdout` — has nothing to replace and is written straight through (appended to, so that
/// a shell's `>>` holds).
///
/// # Errors
/// [`Error::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let target = match destination(path).map_err(io(path))? {
        Destination::Through => {
            let written = std::fs::OpenOptions::new()
                .append(true)
                .open(path)
                .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()));
            return written.map_err(io(path));
        }
        Destination::Replace(target) => target,
    };
    let dir = parent_or_dot(&target);
    let tmp = temp_path(dir, &target);
    let result = (|| {
        // A file of that name left by a run that died, or a link planted there: removed (a
        // link, not what it leads to), then the name made anew.
        let mut f = match create_new(&tmp) {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                std::fs::remove_file(&tmp)?;
                create_new(&tmp)?
            }
            made => made?,
        };
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io(path))
}

/// The temporary file [`write_atomic`] writes in `dir` before renaming it over `target`.
fn temp_path(dir: &Path, target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

/// Checks, before the work that fills it, that [`write_atomic`] can write `path`, a file for
/// `what` (`the model`): not a folder, in a folder that exists and takes a new file (the
/// temporary file it would write there is made and removed). A path written straight through
/// (`/dev/null`, a FIFO: see [`write_atomic`]) is not opened.
///
/// # Errors
/// [`Error::Output`]: `PATH: is a folder, not a file for WHAT`, `PATH: folder DIR does not
/// exist`, `PATH: DIR is a file, not a folder`, `PATH: folder DIR is not writable: …`.
pub fn check_out_file(path: &Path, what: &str) -> Result<()> {
    // `nod/` names a folder, which splitting the path would drop: the work would run and the
    // rename then fail.
    let names_folder = path
        .as_os_str()
        .to_string_lossy()
        .ends_with(std::path::is_separator);
    if path.is_dir() || names_folder {
        let how = if names_folder { "names" } else { "is" };
        return Err(Error::Output {
            path: path.to_path_buf(),
            message: format!("{how} a folder, not a file for {what}"),
        });
    }
    let target = match destination(path).map_err(io(path))? {
        Destination::Through => return Ok(()),
        Destination::Replace(target) => target,
    };
    let dir = parent_or_dot(&target);
    if dir.is_dir() {
        return writable(path, dir, &temp_path(dir, &target));
    }
    // Not a folder: the nearest ancestor that is there says why.
    match nearest_there(dir) {
        there if !there.is_dir() => Err(Error::Output {
            path: path.to_path_buf(),
            message: format!("{} is a file, not a folder", there.display()),
        }),
        _ => Err(Error::Output {
            path: path.to_path_buf(),
            message: format!("folder {} does not exist", dir.display()),
        }),
    }
}

/// The folder `path` is in: its parent, or `.` for a bare file name.
fn parent_or_dot(path: &Path) -> &Path {
    path.parent().map_or(Path::new("."), or_dot)
}

/// `dir`, or the nearest of its ancestors that is there (`.` when none is).
fn nearest_there(dir: &Path) -> &Path {
    dir.ancestors()
        .map(or_dot)
        .find(|a| a.exists())
        .unwrap_or(Path::new("."))
}

/// `.` for the empty path (what `Path::parent` gives for a bare name), else `path`.
fn or_dot(path: &Path) -> &Path {
    if path.as_os_str().is_empty() {
        Path::new(".")
    } else {
        path
    }
}

/// Checks, before the work that fills it, that `dir` can be made (as `create_dir_all` does)
/// and take files for `what` (`the report`): a folder, or not there yet under a folder that
/// takes a new one; a folder is tried by making and removing a file in it.
///
/// # Errors
/// [`Error::Output`]: `DIR: is a file, not a folder for WHAT`, `DIR: A is a file, not a
/// folder` for an ancestor A, `DIR: folder A is not writable: …`.
pub fn check_out_folder(dir: &Path, what: &str) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::Output {
            path: dir.to_path_buf(),
            message: format!("is a file, not a folder for {what}"),
        });
    }
    let there = nearest_there(dir);
    let probe = there.join(format!(".tandem-check.{}.tmp", std::process::id()));
    writable(dir, there, &probe)
}

/// Whether folder `dir` takes the new file `probe` (made and removed); the error names `path`,
/// the output given.
fn writable(path: &Path, dir: &Path, probe: &Path) -> Result<()> {
    let output = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => {
            return Err(output(format!("{} is a file, not a folder", dir.display())))
        }
        Ok(_) => {}
        Err(e) => return Err(output(format!("folder {}: {e}", dir.display()))),
    }
    // A new file only: never through a link of that name to a file elsewhere. A name taken
    // already tells nothing; the write itself will.
    match create_new(probe) {
        Ok(f) => {
            drop(f);
            let _ = std::fs::remove_file(probe);
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(e) => Err(output(format!(
            "folder {} is not writable: {e}",
            dir.display()
        ))),
    }
}

/// Makes `path` as a new file, failing if anything is there (a link included).
fn create_new(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
}

/// How [`write_atomic`] reaches a path.
enum Destination {
    /// Write to the path as it is: not a regular file.
    Through,
    /// Replace this regular file (or make it): the path with its symbolic links followed.
    Replace(PathBuf),
}

/// Follows `path`'s symbolic links, one at a time so that a link to a file not there yet still
/// leads somewhere, to the file a write should replace.
fn destination(path: &Path) -> std::io::Result<Destination> {
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Ok(Destination::Through);
    }
    // As many links as Linux follows (ELOOP beyond).
    const MAX_LINKS: usize = 40;
    let mut at = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let is_link = std::fs::symlink_metadata(&at).is_ok_and(|m| m.file_type().is_symlink());
        if !is_link {
            return Ok(Destination::Replace(at));
        }
        let dir = parent_or_dot(&at);
        // /proc/self/fd/1 (where /dev/stdout leads) names an open descriptor, not a place for
        // a new file: replacing the file behind it would undo a shell's `>>`.
        if std::fs::canonicalize(dir).is_ok_and(|d| d.starts_with("/proc")) {
            return Ok(Destination::Through);
        }
        at = dir.join(std::fs::read_link(&at)?);
    }
    Err(std::io::Error::other(format!(
        "more than {MAX_LINKS} symbolic links"
    )))
}

/// The bytes of a `.npy` file (format version 1.0) holding a `rows` × `cols` array of `<f8`
/// (little-endian f64) in C order: `values` row after row, as [`read_npy`] reads it and
/// `numpy.load` does.
///
/// The values are written as given: a count other than `rows × cols` makes a file the reader
/// refuses (`… data bytes, shape needs …`), which tests of malformed files use.
pub fn npy_bytes(rows: usize, cols: usize, values: &[f64]) -> Vec<u8> {
    let mut header =
        format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // The format pads the header with spaces and a newline so the data start 64-byte aligned.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    // A shape of two usizes keeps the header far below u16::MAX.
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn a_csv_header_quotes_the_names_that_need_it_and_reads_back_as_them() {
        let names = [
            "x",
            "hand x, m",
            "tool \"y\"",
            "two\nlines",
            "cr\r",
            "",
            "plain_1",
        ];
        let header = csv_header(&names);
        assert_eq!(
            header,
            "x,\"hand x, m\",\"tool \"\"y\"\"\",\"two\nlines\",\"cr\r\",,plain_1"
        );
        let text = format!("{header}\n");
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let read: Vec<&str> = reader.headers().unwrap().iter().collect();
        assert_eq!(read, names);
    }

    #[test]
    fn csv_errors_name_file_row_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "a.csv", "x,y\n1,2\n3,abc\n");
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(
            e.contains("a.csv") && e.contains("row 3") && e.contains("`y`") && e.contains("abc"),
            "{e}"
        );
        let p = file(dir.path(), "b.csv", "x,y\n1,2\n3\n");
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(
            e.contains("b.csv") && e.contains("row 3: 1 field, the header has 2 columns"),
            "{e}"
        );
        let p = file(dir.path(), "c.csv", "x,y\n1,inf\n");
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("not finite"), "{e}");
        let p = file(dir.path(), "d.csv", "x,y\n1,\n");
        assert!(read_csv(&p, Cells::Required).is_err());
        assert!(read_csv(&p, Cells::MayBeEmpty).unwrap().samples[0][1].is_nan());
    }

    #[test]
    fn another_separator_or_an_unclosed_quote_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let xy = names(&["x", "y"]);
        let read = |name: &str, text: &str| {
            let p = file(dir.path(), name, text);
            read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &xy)
                .unwrap_err()
                .to_string()
        };
        // Semicolons or tabs: one column named `x;y`, which had only said the file has it.
        let e = read("semi.csv", "x;y\n1;2\n");
        assert!(e.contains("missing column `x`"), "{e}");
        assert!(e.contains("separated by `;`"), "{e}");
        let e = read("tab.csv", "x\ty\n1\t2\n");
        assert!(e.contains("separated by tabs"), "{e}");
        // A quote never closed takes the rest of the file as one field.
        let e = read("quote.csv", "x,y\n1,2\n\"3,4\n5,6\n");
        assert!(
            e.contains("row 3: 1 field, the header has 2 columns"),
            "{e}"
        );
        assert!(e.contains("unclosed `\"`"), "{e}");
    }

    #[test]
    fn csv_rows_are_file_lines_blank_lines_included() {
        let dir = tempfile::tempdir().unwrap();
        let err = |name: &str, text: &str| {
            let p = file(dir.path(), name, text);
            read_csv(&p, Cells::Required).unwrap_err().to_string()
        };
        let e = err("a.csv", "x,y\n1,2\n\n\n3,abc\n");
        assert!(e.contains("row 5,") && e.contains("abc"), "{e}");
        let e = err("b.csv", "x,y\n\n1,2\n3\n");
        assert!(e.contains("row 4: 1 field,"), "{e}");
        let e = err("c.csv", "x,y\r\n1,2\r\n\r\n3,abc\r\n");
        assert!(e.contains("row 4,"), "{e}");
        // A quoted cell spanning two lines: the row is the line its record starts on.
        let e = err("d.csv", "x,y\n\"1\n\",2\n3,abc\n");
        assert!(e.contains("row 4,"), "{e}");
        let e = err("e.csv", "\nx,y\n1,abc\n");
        assert!(e.contains("row 3,"), "{e}");
    }

    /// Rows of `x,y` without end, failing past `limit` bytes.
    struct Endless {
        header: &'static [u8],
        given: usize,
        limit: usize,
    }

    impl std::io::Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.given > self.limit {
                return Err(std::io::Error::other("read past the limit"));
            }
            let text = self.header.iter().chain(b"1,2\n".iter().cycle());
            let n = buf.len().min(4096);
            for (b, &t) in buf.iter_mut().zip(text.skip(self.given)).take(n) {
                *b = t;
            }
            self.given += n;
            Ok(n)
        }
    }

    #[test]
    fn a_csv_without_a_wanted_column_is_refused_from_its_header() {
        let path = Path::new("big.csv");
        let rows = Endless {
            header: b"x,y\n",
            given: 0,
            limit: 1 << 20,
        };
        let wanted = names(&["x", "z"]);
        let e = csv_from(path, rows, Cells::Required, Some(&wanted)).unwrap_err();
        assert!(
            matches!(&e, Error::MissingColumn { column, .. } if column == "z"),
            "{e}"
        );
        // A read that fails after the header is an I/O error naming the file, not a CSV one.
        let rows = Endless {
            header: b"x,y\n",
            given: 0,
            limit: 1 << 16,
        };
        let wanted = names(&["x"]);
        let e = csv_from(path, rows, Cells::Required, Some(&wanted)).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
        assert!(e.to_string().contains("big.csv"), "{e}");
    }

    #[test]
    fn a_model_file_among_the_demos_is_named_as_one() {
        // `tandem train --out demos/x.csv` had put one there; the next training then failed on
        // it with the csv crate's invalid-UTF-8 message.
        let dir = tempfile::tempdir().unwrap();
        let mut model = tandem_core::model::MAGIC.to_vec();
        model.extend([0x03, 0x00, 0x04, 0x00, 0xff, 0x9c, 0x00, 0x00]);
        for name in ["x.csv", "x.npy"] {
            let p = dir.path().join(name);
            std::fs::write(&p, &model).unwrap();
            let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &names(&["x"]))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(name)
                    && e.contains("is a tandem model file")
                    && e.contains("not a demo"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_demo_that_is_not_a_file_is_named_not_read() {
        // A FIFO had hung the training until killed; a dangling symlink said only "No such
        // file or directory".
        let dir = tempfile::tempdir().unwrap();
        let good = file(dir.path(), "a.csv", "x\n1\n2\n");
        let cols = names(&["x"]);
        let fifo = dir.path().join("fifo.csv");
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        let e = read_folder(dir.path(), &[], &cols).unwrap_err().to_string();
        assert!(
            e.contains(
                "fifo.csv: a FIFO (named pipe), not a file: a demo folder's demos are files"
            ),
            "{e}"
        );
        std::fs::remove_file(&fifo).unwrap();
        std::os::unix::fs::symlink("gone.csv", dir.path().join("link.csv")).unwrap();
        let e = read_folder(dir.path(), &[], &cols).unwrap_err().to_string();
        assert!(
            e.contains("link.csv: a symlink to gone.csv, which does not exist"),
            "{e}"
        );
        std::fs::remove_file(dir.path().join("link.csv")).unwrap();
        std::fs::create_dir(dir.path().join("sub.csv")).unwrap();
        let e = read_folder(dir.path(), &[], &cols).unwrap_err().to_string();
        assert!(e.contains("sub.csv: a folder, not a file"), "{e}");
        std::fs::remove_dir(dir.path().join("sub.csv")).unwrap();
        // A symlink to a demo is read as the demo.
        std::os::unix::fs::symlink(&good, dir.path().join("b.csv")).unwrap();
        assert_eq!(read_folder(dir.path(), &[], &cols).unwrap().len(), 2);
    }

    #[test]
    fn a_comment_line_above_the_header_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "c.csv", "# recorded 2023\nx,y\n1,2\n");
        let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &names(&["x"]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("missing column `x`") && e.contains("its first line starts with `#`"),
            "{e}"
        );
    }

    /// A compressed or binary file given as a CSV is named as such (it had been `header: CSV
    /// parse error: record 0 (line 1, field: 0, byte: 0): invalid utf-8: …`).
    #[test]
    fn a_compressed_or_binary_csv_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes, says) in [
            (
                "d.csv.gz",
                &b"\x1f\x8b\x08\x00\x00\x00"[..],
                "gzip-compressed",
            ),
            ("d.zip", b"PK\x03\x04\x14\x00", "a zip archive"),
            ("d.csv.xz", b"\xfd7zXZ\x00\x00", "xz-compressed"),
            ("d.csv.bz2", b"BZh91AY&SY\x00", "bzip2-compressed"),
            ("d.csv.zst", b"\x28\xb5\x2f\xfd\x00", "zstd-compressed"),
        ] {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
            assert!(e.contains(says) && e.contains("decompress it first"), "{e}");
        }
        // A header that only starts like bzip2's magic is a header.
        let p = dir.path().join("bz.csv");
        std::fs::write(&p, "BZheight,y\n1,2\n").unwrap();
        assert_eq!(
            read_csv(&p, Cells::Required).unwrap().columns[0],
            "BZheight"
        );
        let p = dir.path().join("binary.csv");
        std::fs::write(&p, b"x,\xff\xfe\x00\x01,y\n1,2,3\n").unwrap();
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(
            e.contains("header: not UTF-8 text (field 2)")
                && e.contains("tandem reads CSV in UTF-8 (or ASCII)"),
            "{e}"
        );
    }

    /// A file where a folder of demos is wanted is named as such (it had been `Not a directory
    /// (os error 20)`).
    #[test]
    fn a_file_given_for_a_demo_folder_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("demo_001.csv");
        std::fs::write(&p, "x,y\n1,2\n").unwrap();
        let e = read_folder(&p, &[], &[]).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: a file, not a folder", p.display())),
            "{e}"
        );
        assert!(e.contains("a folder of demo files"), "{e}");
    }

    #[test]
    fn a_utf16_csv_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        let text = "x,y\n1,2\n";
        let le: Vec<u8> = text.encode_utf16().flat_map(u16::to_le_bytes).collect();
        let be: Vec<u8> = text.encode_utf16().flat_map(u16::to_be_bytes).collect();
        let cases = [
            ([&[0xFF, 0xFE][..], &le].concat(), "UTF-16 (little-endian)"),
            ([&[0xFE, 0xFF][..], &be].concat(), "UTF-16 (big-endian)"),
            (le, "UTF-16 (little-endian)"),
            (be, "UTF-16 (big-endian)"),
        ];
        for (i, (bytes, encoding)) in cases.into_iter().enumerate() {
            let p = dir.path().join(format!("{i}.csv"));
            std::fs::write(&p, bytes).unwrap();
            let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
            assert!(e.contains(&format!("{i}.csv")), "{e}");
            assert!(
                e.contains(encoding) && e.contains("save it as UTF-8"),
                "{e}"
            );
        }
        // A UTF-8 file, byte-order mark or not, is read.
        for (name, bytes) in [
            ("bom.csv", &b"\xEF\xBB\xBFx,y\n1,2\n"[..]),
            ("plain.csv", b"x,y\n1,2\n"),
        ] {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            let demo = read_csv(&p, Cells::Required).unwrap();
            assert_eq!(demo.columns, names(&["x", "y"]));
        }
    }

    #[test]
    fn a_column_named_twice_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "a.csv", "x,y, x\n1,2,999\n");
        for cells in [Cells::Required, Cells::MayBeEmpty] {
            let e = read_csv(&p, cells).unwrap_err().to_string();
            assert!(
                e.contains("a.csv") && e.contains("`x`") && e.contains("columns 1 and 3"),
                "{e}"
            );
        }
    }

    fn names(names: &[&str]) -> Vec<String> {
        names.iter().map(|&n| n.to_string()).collect()
    }

    #[test]
    fn columns_not_wanted_are_not_read() {
        let dir = tempfile::tempdir().unwrap();
        let xy = names(&["y", "x"]);
        let p = file(dir.path(), "a.csv", "t,x,notes,y\n12:00,1,ok,2\n,3,,4\n");
        for cells in [Cells::Required, Cells::MayBeEmpty] {
            let d = read_demo(&p, NpyColumns::Config(&[]), cells, &xy).unwrap();
            assert_eq!(d.columns, names(&["x", "y"]));
            assert_eq!(d.samples, vec![vec![1.0, 2.0], vec![3.0, 4.0]]);
        }
        // The wanted cells are still checked, and the rows still counted.
        let p = file(dir.path(), "b.csv", "x,notes,y\n1,ok,2\n3,ok,abc\n");
        let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &xy).unwrap_err();
        assert!(e.to_string().contains("row 3, column `y`"), "{e}");
        let p = file(dir.path(), "c.csv", "x,notes,y\n1,ok,2\n3,4\n");
        let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &xy).unwrap_err();
        assert!(e.to_string().contains("row 3: 2 fields"), "{e}");
        // A wanted column the file lacks is named with the file.
        let p = file(dir.path(), "d.csv", "x,notes\n1,ok\n");
        let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &xy).unwrap_err();
        assert!(
            matches!(&e, Error::MissingColumn { path, column, .. } if path == &p && column == "y"),
            "{e}"
        );
        // As a folder: b.csv's `abc` is in a column not wanted; c.csv is still ragged.
        let e = read_folder(dir.path(), &[], &names(&["x"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.csv: row 3: 2 fields"), "{e}");
    }

    /// Asserts `e` is short and holds no control character (a terminal would act on it).
    fn short_and_printable(e: &str) {
        assert!(
            e.chars().count() < 600,
            "{} chars: {e:.2000}",
            e.chars().count()
        );
        assert!(!e.chars().any(char::is_control), "{e:?}");
    }

    #[test]
    fn a_missing_column_error_lists_a_large_header_short() {
        let dir = tempfile::tempdir().unwrap();
        let x = names(&["x"]);
        let err = |name: &str, text: &str| {
            let p = file(dir.path(), name, text);
            read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &x)
                .unwrap_err()
                .to_string()
        };
        let header: Vec<String> = (0..1000).map(|i| format!("c{i}")).collect();
        let e = err("wide.csv", &format!("{}\n", header.join(",")));
        short_and_printable(&e);
        assert!(
            e.contains("missing column `x` (the file has: c0, c1, c2,"),
            "{e}"
        );
        assert!(e.contains("c19 … and 980 more)"), "{e}");
        // Long names: cut to a few hundred characters, however few the names.
        let long: Vec<String> = (0..5).map(|i| format!("{i}{}", "n".repeat(200))).collect();
        let e = err("long.csv", &format!("{}\n", long.join(",")));
        short_and_printable(&e);
        assert!(e.contains("more)"), "{e}");
        // A file with no line break, as a binary file may be: one huge column.
        let e = err("one.csv", &"a".repeat(100_000));
        short_and_printable(&e);
        let e = err("semi.csv", &"a;".repeat(50_000));
        short_and_printable(&e);
        assert!(e.contains("separated by `;`"), "{e}");
    }

    #[test]
    fn names_and_cells_in_errors_have_control_characters_escaped() {
        let dir = tempfile::tempdir().unwrap();
        let x = names(&["x"]);
        let p = file(dir.path(), "nul.csv", "a\0b,c\u{1b}[31m,y\n1,2,3\n");
        let e = read_demo(&p, NpyColumns::Config(&[]), Cells::Required, &x)
            .unwrap_err()
            .to_string();
        short_and_printable(&e);
        assert!(e.contains(r"a\u{0}b, c\u{1b}[31m, y"), "{e}");
        let err = |name: &str, text: &str| {
            let p = file(dir.path(), name, text);
            read_csv(&p, Cells::Required).unwrap_err().to_string()
        };
        let e = err("twice.csv", "\0\u{7},y,\0\u{7}\n");
        short_and_printable(&e);
        assert!(e.contains(r"column `\u{0}\u{7}` is named twice"), "{e}");
        let e = err("twice-long.csv", &format!("{0},{0}\n", "n".repeat(100_000)));
        short_and_printable(&e);
        let e = err("cell.csv", "x\u{7},y\n\u{1b}[2J,1\n");
        short_and_printable(&e);
        assert!(
            e.contains(r"column `x\u{7}`") && e.contains(r"`\u{1b}[2J`"),
            "{e}"
        );
        let e = err(
            "long-cell.csv",
            &format!("x\n{}\n", "9".repeat(10_000) + "z"),
        );
        short_and_printable(&e);
    }

    #[test]
    fn a_wide_header_is_checked_for_a_name_twice() {
        let dir = tempfile::tempdir().unwrap();
        let mut header: Vec<String> = (0..50_000).map(|i| format!("c{i}")).collect();
        header.push("c7".into());
        let p = file(dir.path(), "wide.csv", &format!("{}\n", header.join(",")));
        // The check is a map now, not each name against every other (26 s in a debug build
        // at this width); its message is the same. Not timed here: speed is not a test.
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(
            e.contains("column `c7` is named twice (columns 8 and 50001)"),
            "{e}"
        );
    }

    #[test]
    fn a_trailing_comma_on_every_line_is_an_unnamed_column_not_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(dir.path(), "a.csv", "x,y,\n1,2,\n3,4,\n");
        let all = read_csv(&p, Cells::Required).unwrap();
        assert_eq!(all.columns, names(&["x", "y"]));
        assert_eq!(all.samples, vec![vec![1.0, 2.0], vec![3.0, 4.0]]);
        let d = read_demo(
            &p,
            NpyColumns::Config(&[]),
            Cells::Required,
            &names(&["x", "y"]),
        )
        .unwrap();
        assert_eq!(d, all);
        // On the data rows only, it is a ragged row.
        let p = file(dir.path(), "b.csv", "x,y\n1,2,\n");
        let e = read_csv(&p, Cells::Required).unwrap_err().to_string();
        assert!(e.contains("row 2: 3 fields, the header has 2"), "{e}");
    }

    #[test]
    fn a_nan_in_an_npy_is_a_missing_value_where_a_csv_may_have_empty_cells() {
        // NaN is how an array marks a dropout; infer had refused it, so that a .npy could hold
        // no missing value at all. Infinity is still an error, and training takes no NaN.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let cols = names(&["a", "b"]);
        std::fs::write(&p, npy_bytes(2, 2, &[1.0, f64::NAN, 3.0, 4.0])).unwrap();
        let read = |cells| read_demo(&p, NpyColumns::Config(&cols), cells, &cols);
        let d = read(Cells::MayBeEmpty).unwrap();
        assert!(d.samples[0][1].is_nan());
        assert_eq!(d.samples[1], vec![3.0, 4.0]);
        let e = read(Cells::Required).unwrap_err().to_string();
        assert!(e.contains("sample 1, column `b`: NaN is not finite"), "{e}");
        std::fs::write(&p, npy_bytes(2, 2, &[1.0, f64::INFINITY, 3.0, 4.0])).unwrap();
        let e = read(Cells::MayBeEmpty).unwrap_err().to_string();
        assert!(e.contains("sample 1, column `b`: inf is not finite"), "{e}");
    }

    #[test]
    fn npy_columns_not_wanted_are_not_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        std::fs::write(&p, npy_bytes(2, 2, &[1.0, f64::NAN, 3.0, f64::NAN])).unwrap();
        let cols = names(&["a", "b"]);
        let e = read_npy(&p, &cols).unwrap_err().to_string();
        // A sample of a .npy is named as infer's range errors name it, not as a CSV's line.
        assert!(e.contains("a.npy: sample 1, column `b`"), "{e}");
        let read = |wanted: &[&str]| {
            read_demo(
                &p,
                NpyColumns::Config(&cols),
                Cells::Required,
                &names(wanted),
            )
        };
        let d = read(&["a"]).unwrap();
        assert_eq!(d.columns, names(&["a"]));
        assert_eq!(d.samples, vec![vec![1.0], vec![3.0]]);
        let e = read(&["c"]).unwrap_err();
        assert!(matches!(e, Error::MissingColumn { .. }), "{e}");
    }

    #[test]
    fn folder_extensions_match_in_any_case_and_hidden_files_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        file(dir.path(), "a.CSV", "x,y\n1,2\n");
        let cols = names(&["x", "y"]);
        std::fs::write(dir.path().join("b.Npy"), npy_bytes(1, 2, &[3.0, 4.0])).unwrap();
        // A macOS resource fork and another hidden file: not demos, and not CSV either.
        file(dir.path(), "._a.CSV", "\u{0}\u{5}");
        file(dir.path(), ".c.csv", "not,a\ndemo\n");
        file(dir.path(), "notes.txt", "x\n");
        let demos = read_folder(dir.path(), &cols, &cols).unwrap();
        let got: Vec<(&str, &[Vec<f64>])> = demos
            .iter()
            .map(|d| (d.name.as_str(), d.samples.as_slice()))
            .collect();
        assert_eq!(
            got,
            [("a", &[vec![1.0, 2.0]][..]), ("b", &[vec![3.0, 4.0]][..])]
        );
        let d = read_demo(
            &dir.path().join("b.Npy"),
            NpyColumns::Config(&cols),
            Cells::Required,
            &cols,
        )
        .unwrap();
        assert_eq!(d.samples, vec![vec![3.0, 4.0]]);
    }

    #[test]
    fn two_files_of_one_demo_are_an_error_naming_both() {
        let dir = tempfile::tempdir().unwrap();
        file(dir.path(), "demo_003.csv", "x,y\n1,2\n");
        file(dir.path(), "demo_004.csv", "x,y\n1,2\n");
        let cols = names(&["x", "y"]);
        std::fs::write(
            dir.path().join("demo_003.npy"),
            npy_bytes(1, 2, &[3.0, 4.0]),
        )
        .unwrap();
        let e = read_folder(dir.path(), &cols, &cols)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("demo_003.csv") && e.contains("demo_003.npy") && e.contains("`demo_003`"),
            "{e}"
        );
    }

    #[test]
    fn empty_folder_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            read_folder(dir.path(), &[], &[]),
            Err(Error::EmptyFolder { .. })
        ));
        // Demos in subfolders only: it names them (it had said only "no demo files").
        std::fs::create_dir(dir.path().join("train")).unwrap();
        std::fs::create_dir(dir.path().join("notes")).unwrap();
        file(&dir.path().join("train"), "a.csv", "x\n1\n");
        let e = read_folder(dir.path(), &[], &[]).unwrap_err().to_string();
        let train = dir.path().join("train");
        assert!(
            e.ends_with(&format!(
                "no demo files (*.csv or *.npy) found; its subfolder {} holds some (subfolders \
                 are not read: give it)",
                train.display()
            )),
            "{e}"
        );
    }

    #[test]
    fn npy_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = npy_bytes(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let p = dir.path().join("a.npy");
        std::fs::write(&p, &bytes).unwrap();
        let cols: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let d = read_npy(&p, &cols).unwrap();
        assert_eq!(d.samples, vec![vec![1.0, 2.0, 3.0], vec![4.0, 5.0, 6.0]]);
        assert!(read_npy(&p, &cols[..2])
            .unwrap_err()
            .to_string()
            .contains("3 columns"));
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(read_npy(&p, &cols)
            .unwrap_err()
            .to_string()
            .contains("data bytes"));
    }

    #[test]
    fn npy_refusals_name_what_the_file_holds() {
        // They had said `dtype must be '<f8' or '<f4'`, `found 1 dimensions`, or only the
        // column count for a transposed array; a header in double quotes had no 'descr'.
        let dir = tempfile::tempdir().unwrap();
        let cols = names(&["a", "b", "c"]);
        let good = npy_bytes(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // The header edited (to text of the same length), the data as they are.
        let edited = |from: &str, to: &str| {
            let end = 10 + usize::from(u16::from_le_bytes([good[8], good[9]]));
            let header = std::str::from_utf8(&good[10..end]).unwrap();
            let header = header.replacen(from, to, 1);
            assert_eq!(header.len(), end - 10, "{header}");
            [&good[..10], header.as_bytes(), &good[end..]].concat()
        };
        let refusal = |bytes: Vec<u8>| {
            let p = dir.path().join("a.npy");
            std::fs::write(&p, bytes).unwrap();
            read_npy(&p, &cols).map(|d| d.samples)
        };
        let err = |bytes| refusal(bytes).unwrap_err().to_string();
        let e = err(edited("'<f8'", "'>f8'"));
        assert!(
            e.contains("dtype `>f8` (big-endian): tandem reads little-endian"),
            "{e}"
        );
        let e = err(edited("'<f8'", "'<i8'"));
        assert!(
            e.contains("dtype `<i8`: ") && e.contains("astype('<f8')"),
            "{e}"
        );
        let e = err(edited("(2, 3)", "(6,)  "));
        assert!(
            e.contains(
                "found 1 dimension: 6 values in a row; one column of samples is shape (6, 1)"
            ),
            "{e}"
        );
        let e = err(npy_bytes(3, 8, &[0.5; 24]));
        assert!(
            e.contains("transposed? Its rows must be the samples"),
            "{e}"
        );
        // Native order, on this little-endian machine.
        assert_eq!(refusal(edited("'<f8'", "'=f8'")).unwrap().len(), 2);
        // Double-quoted keys and values, as numpy also reads.
        let quoted = edited(
            "{'descr': '<f8', 'fortran_order': False, 'shape'",
            "{\"descr\": \"<f8\", \"fortran_order\": False, \"shape\"",
        );
        assert_eq!(
            refusal(quoted).unwrap(),
            vec![vec![1.0, 2.0, 3.0], vec![4.0, 5.0, 6.0]]
        );
    }

    #[test]
    fn an_npy_column_count_error_says_where_the_names_came_from() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        std::fs::write(&p, npy_bytes(1, 3, &[1.0, 2.0, 3.0])).unwrap();
        let (two, model) = (names(&["x", "y"]), Path::new("m.tdm"));
        let err = |npy: NpyColumns| {
            read_demo(&p, npy, Cells::Required, &two[..1])
                .unwrap_err()
                .to_string()
        };
        let a = p.display();
        assert_eq!(
            err(NpyColumns::Config(&two)),
            format!("{a}: 3 columns, but the config's npy_columns names 2")
        );
        // A config without npy_columns is told to set them (it had said "names 0").
        assert_eq!(
            err(NpyColumns::Config(&[])),
            format!(
                "{a}: 3 columns, and a .npy array names none: set the config's npy_columns to \
                 their names, in array column order (npy_columns = [\"x\", \"y\", …], before \
                 the first [[space]])"
            )
        );
        assert_eq!(
            err(NpyColumns::Model { model, names: &two }),
            format!("{a}: 3 columns, but model m.tdm was trained on arrays of 2 columns (x, y)")
        );
        assert_eq!(
            err(NpyColumns::Observed {
                model,
                names: &two[..1]
            }),
            format!(
                "{a}: 3 columns, but model m.tdm keeps no npy_columns (trained on CSV demos, or \
                 before models kept them), so an array must hold just its 1 observed column \
                 (x): retrain with the config's npy_columns, or give a CSV"
            )
        );
    }

    #[test]
    fn npy_without_columns_is_an_error_not_an_allocation() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        std::fs::write(&p, npy_bytes(1 << 60, 0, &[])).unwrap();
        let e = std::panic::catch_unwind(|| read_npy(&p, &[]).map(|d| d.len()));
        let e = e.expect("read_npy panicked").unwrap_err().to_string();
        assert!(e.contains("a.npy") && e.contains("no columns"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn atomic_write_through_a_symlink_keeps_the_link() {
        use std::os::unix::fs::symlink;
        let dir = tempfile::tempdir().unwrap();
        let (target, link) = (dir.path().join("target.csv"), dir.path().join("link.csv"));
        std::fs::write(&target, "original").unwrap();
        symlink("target.csv", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_link(&link).unwrap(), Path::new("target.csv"));
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A link to a file not there yet makes the file.
        let (made, dangling) = (dir.path().join("made.csv"), dir.path().join("dangling.csv"));
        symlink(&made, &dangling).unwrap();
        write_atomic(&dangling, b"made").unwrap();
        assert!(std::fs::symlink_metadata(&dangling)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&made).unwrap(), b"made");
        let mut left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        left.sort();
        assert_eq!(left, ["dangling.csv", "link.csv", "made.csv", "target.csv"]);
    }

    /// Makes a FIFO at `path` with `mkfifo`; false (the test skipped, said on stderr) where
    /// there is none.
    #[cfg(unix)]
    pub(crate) fn made_fifo(path: &Path) -> bool {
        let made = std::process::Command::new("mkfifo").arg(path).status();
        let ok = made.is_ok_and(|s| s.success());
        if !ok {
            eprintln!("no mkfifo here: test skipped");
        }
        ok
    }

    #[cfg(unix)]
    #[test]
    fn a_write_to_a_fifo_goes_down_the_fifo() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.csv");
        if !made_fifo(&fifo) {
            return;
        }
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"down the pipe").unwrap();
        let kind = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        // Checked before joining: had the FIFO been replaced, the reader would wait forever.
        assert!(kind.is_fifo(), "the FIFO was replaced by {kind:?}");
        assert_eq!(reader.join().unwrap(), b"down the pipe");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn a_write_to_dev_null_is_taken_and_leaves_it_a_device() {
        use std::os::unix::fs::FileTypeExt;
        write_atomic(Path::new("/dev/null"), b"gone").unwrap();
        let kind = std::fs::symlink_metadata("/dev/null").unwrap().file_type();
        assert!(kind.is_char_device(), "{kind:?}");
    }

    /// `--out /dev/stdout >> log.csv`: /dev/stdout leads to /proc/self/fd/1, then to the file.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_write_to_an_open_descriptor_appends_to_its_file() {
        use std::os::fd::AsRawFd;
        let dir = tempfile::tempdir().unwrap();
        let log = file(dir.path(), "log.csv", "before\n");
        let open = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
        let fd = PathBuf::from(format!("/proc/self/fd/{}", open.as_raw_fd()));
        write_atomic(&fd, b"after\n").unwrap();
        assert_eq!(std::fs::read_to_string(&log).unwrap(), "before\nafter\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    #[cfg(unix)]
    fn same_file_is_the_file_not_its_spelling() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let a = file(d, "a.csv", "x\n1\n");
        let b = file(d, "b.csv", "x\n1\n");
        std::os::unix::fs::symlink("a.csv", d.join("link.csv")).unwrap();
        std::fs::hard_link(&a, d.join("hard.csv")).unwrap();
        for same in ["a.csv", "./a.csv", "link.csv"] {
            assert!(same_file(&a, &d.join(same)), "{same}");
        }
        // A hard link is another name, which write_atomic's rename over it leaves as it was;
        // what is not a regular file (a terminal on stdin and stdout) is never refused.
        assert!(!same_file(&a, &d.join("hard.csv")));
        assert!(!same_file(Path::new("/dev/null"), Path::new("/dev/null")));
        assert!(!same_file(&a, &b));
        // A path not there is no file, not even the same one.
        assert!(!same_file(&d.join("none.csv"), &d.join("none.csv")));
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.tdm");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1);
        // A write into a missing folder fails and creates nothing.
        assert!(write_atomic(&dir.path().join("no/such/m.tdm"), b"x").is_err());
    }
}
