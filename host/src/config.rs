//! The TOML config: spaces, LMO, ensemble, noise, seed. Every key is documented in
//! `host/CONFIG.md`; unknown keys are errors.

use crate::{error::compact, Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use tandem_core::{Fusion, Role, MAX_BASIS, MAX_DOFS, MAX_ORDER, MAX_SPACES};

/// A whole config file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Model name, written into the model file.
    pub name: String,
    /// A built-in dataset this config is for (`handwriting`, `ur5`, `iiwa`), if any.
    #[serde(default)]
    pub dataset: Option<String>,
    /// Sample rate of the demos in Hz.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Seed of every random draw (extra members, the filter's stream).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Ensemble size E; default: the number of training demos.
    #[serde(default)]
    pub ensemble: Option<usize>,
    /// Scalar type of the model file: `f32` (the board) or `f64`.
    #[serde(default = "default_scalar")]
    pub scalar: String,
    /// Column names of `.npy` demos, in array column order.
    #[serde(default)]
    pub npy_columns: Vec<String>,
    /// Ridge regularisation λ of the weight fit.
    #[serde(default = "default_ridge")]
    pub ridge: f64,
    /// The spaces, in state order.
    #[serde(rename = "space")]
    pub spaces: Vec<SpaceConfig>,
    /// The linear mapping operator from the task to the joint space.
    #[serde(default)]
    pub lmo: Option<LmoConfig>,
    /// Process and measurement noise.
    #[serde(default)]
    pub noise: NoiseConfig,
    /// Phase-velocity range and gating.
    #[serde(default)]
    pub filter: FilterConfig,
}

/// One space.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpaceConfig {
    /// Name, for reports.
    pub name: String,
    /// `observed`, `task`, `joint` or `other`.
    pub role: String,
    /// Demo columns, one per dof.
    pub columns: Vec<String>,
    /// Number of basis functions.
    pub basis: usize,
    /// Basis width (variance) h.
    pub width: f64,
    /// Normalise the basis (φ / Σφ).
    #[serde(default)]
    pub normalized: bool,
    /// Centres of the first and last basis function, `[first, last]`; default `[0, 1]`. A
    /// list, not a `[f64; 2]`, whose deserializer takes the first two values of a longer array
    /// without a word: [`Config::parse`] refuses any other length, naming the space.
    #[serde(default)]
    pub centres: Option<Vec<f64>>,
}

impl SpaceConfig {
    /// The centres of the first and last basis function (`[0, 1]` by default). A checked
    /// config (parsed, or [`Config::check`], which training runs) has two or none.
    pub fn centres(&self) -> [f64; 2] {
        match self.centres.as_deref() {
            Some(&[first, last]) => [first, last],
            _ => [0.0, 1.0],
        }
    }
}

/// The LMO.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LmoConfig {
    /// Number of Taylor terms o (1 ..= 5).
    pub order: u8,
    /// Ridge regularisation of the per-demo LMO fit.
    #[serde(default = "default_lmo_ridge")]
    pub ridge: f64,
}

/// Noise settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// Random walk of the phase velocity over one average demo, relative to the mean phase
    /// velocity: the per-sample standard deviation is `phase_velocity · δ̇̄ / √T̄`, so the same
    /// value suits short and long demos.
    #[serde(default = "default_phase_velocity_noise")]
    pub phase_velocity: f64,
    /// Standard deviation of the phase noise per sample.
    #[serde(default)]
    pub phase: f64,
    /// Standard deviation of the noise on every LMO entry per sample.
    #[serde(default)]
    pub lmo: f64,
    /// Measurement variance per observed dof; default: the mean squared fit residual (eq. 30).
    #[serde(default)]
    pub measurement: Option<Vec<f64>>,
    /// Factor on the fitted measurement variance (eq. 30). The fit residuals of neighbouring
    /// samples are strongly correlated and demos differ by more than their basis fit, so the
    /// bare eq. 30 value makes hundreds of sequential updates far too confident (measured on
    /// the handover training demos: the filter then does worse than the mean trajectory).
    #[serde(default = "default_measurement_scale")]
    pub measurement_scale: f64,
    /// Smallest measurement variance (keeps R positive for perfectly fitted demos).
    #[serde(default = "default_measurement_floor")]
    pub measurement_floor: f64,
}

/// Filter settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilterConfig {
    /// Lowest phase velocity, as a fraction of the slowest demo's.
    #[serde(default = "default_vmin")]
    pub phase_velocity_min: f64,
    /// Highest phase velocity, as a multiple of the fastest demo's.
    #[serde(default = "default_vmax")]
    pub phase_velocity_max: f64,
    /// Innovation gate on the normalised innovation squared; 0 turns gating off.
    #[serde(default)]
    pub gate: f64,
    /// `diagonal` (eq. 7 per joint) or `full` (product of Gaussians).
    #[serde(default = "default_fusion")]
    pub fusion: String,
    /// Relaxation to the prior perturbations α, 0 ..= 1; 0 turns it off.
    #[serde(default)]
    pub relaxation: f64,
}

fn default_rate() -> f64 {
    120.0
}
fn default_seed() -> u64 {
    2023
}
fn default_scalar() -> String {
    "f32".into()
}
fn default_ridge() -> f64 {
    1e-6
}
fn default_lmo_ridge() -> f64 {
    1e-6
}
fn default_phase_velocity_noise() -> f64 {
    0.2
}
fn default_measurement_scale() -> f64 {
    100.0
}
fn default_measurement_floor() -> f64 {
    1e-8
}
fn default_vmin() -> f64 {
    0.5
}
fn default_vmax() -> f64 {
    2.0
}
fn default_fusion() -> String {
    "diagonal".into()
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            phase_velocity: default_phase_velocity_noise(),
            phase: 0.0,
            lmo: 0.0,
            measurement: None,
            measurement_scale: default_measurement_scale(),
            measurement_floor: default_measurement_floor(),
        }
    }
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            phase_velocity_min: default_vmin(),
            phase_velocity_max: default_vmax(),
            gate: 0.0,
            fusion: default_fusion(),
            relaxation: 0.0,
        }
    }
}

/// The configs shipped with tandem, by name.
pub const BUILT_IN: [(&str, &str); 5] = [
    ("ur5", include_str!("../../configs/ur5.toml")),
    ("iiwa", include_str!("../../configs/iiwa.toml")),
    (
        "handwriting",
        include_str!("../../configs/handwriting.toml"),
    ),
    ("handover", include_str!("../../configs/handover.toml")),
    (
        "intprim-handwriting",
        include_str!("../../configs/intprim-handwriting.toml"),
    ),
];

impl Config {
    /// Reads a config file, or a built-in config when `path` names one (`ur5`, …) and is not
    /// there, or is a folder (a folder named like a built-in config does not hide it). Anything
    /// else that is there is read as a config file: a regular file, a symlink to one, a FIFO or
    /// a device (`--config <(cat x.toml)` gives `/dev/fd/63`, a pipe).
    ///
    /// # Errors
    /// [`Error::Io`]; [`Error::Config`] naming the key that is malformed or out of range, or
    /// listing the built-in names for a path that is not there, or is a folder, and names none
    /// of them.
    pub fn load(path: &Path) -> Result<Self> {
        // Not `is_file`, which is false for a pipe or a device.
        let folder = match std::fs::metadata(path) {
            Ok(meta) if !meta.is_dir() => {
                let bytes = std::fs::read(path).map_err(crate::error::io(path))?;
                let text = String::from_utf8(bytes).map_err(|e| {
                    let message = match crate::io::utf16(e.as_bytes()) {
                        Some(encoding) => format!(
                            "the file is {encoding} text; tandem reads configs in UTF-8 (or \
                             ASCII): save it as UTF-8"
                        ),
                        None => format!("not UTF-8 text: {}", e.utf8_error()),
                    };
                    Error::Config {
                        path: path.to_path_buf(),
                        message,
                    }
                })?;
                return Self::parse(&text, path);
            }
            Ok(_) => true,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
            Err(e) => return Err(crate::error::io(path)(e)),
        };
        if let Some((name, text)) = BUILT_IN.iter().find(|(n, _)| Path::new(n) == path) {
            return Self::parse(text, Path::new(&format!("<built-in {name}>")));
        }
        let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
        let what = if folder {
            "a folder, not a config file"
        } else {
            "no such file"
        };
        Err(Error::Config {
            path: path.to_path_buf(),
            message: format!("{what}, nor a built-in config ({})", names.join(", ")),
        })
    }

    /// A built-in config by name.
    ///
    /// # Errors
    /// [`Error::Usage`] for an unknown name.
    pub fn built_in(name: &str) -> Result<Self> {
        let (_, text) = BUILT_IN.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<_> = BUILT_IN.iter().map(|(n, _)| *n).collect();
            Error::Usage(format!(
                "no built-in config `{name}` (there are: {})",
                names.join(", ")
            ))
        })?;
        Self::parse(text, Path::new(&format!("<built-in {name}>")))
    }

    /// Parses and checks config text; `path` is only for messages.
    ///
    /// # Errors
    /// [`Error::Config`].
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let err = |message: String| Error::Config {
            path: PathBuf::from(path),
            message,
        };
        let config: Config = toml::from_str(text).map_err(|e| err(toml_message(text, &e)))?;
        config.validate().map_err(err)?;
        Ok(config)
    }

    /// The checks of [`Config::parse`], for a config built or changed in code; messages name it
    /// `<config NAME>`.
    ///
    /// # Errors
    /// [`Error::Config`].
    pub fn check(&self) -> Result<()> {
        self.validate().map_err(|message| Error::Config {
            path: PathBuf::from(format!("<config {}>", self.name)),
            message,
        })
    }

    fn validate(&self) -> std::result::Result<(), String> {
        if self.name.is_empty() {
            return Err(
                "name is empty: it names the model in tables, reports and `tandem inspect`".into(),
            );
        }
        printable("", &self.name)?;
        for (i, s) in self.spaces.iter().enumerate() {
            printable(&format!("space {}: ", i + 1), &s.name)?;
        }
        if self.spaces.is_empty() {
            return Err("at least one [[space]] is needed".into());
        }
        if self.spaces.len() > MAX_SPACES {
            return Err(format!(
                "{} spaces, at most {MAX_SPACES}",
                self.spaces.len()
            ));
        }
        if let Some(name) = &self.dataset {
            if !crate::datasets::NAMES.contains(&name.as_str()) {
                return Err(format!(
                    "dataset = \"{name}\": no such built-in dataset (there are: {})",
                    crate::datasets::NAMES.join(", ")
                ));
            }
        }
        check_npy_columns(&self.npy_columns)?;
        let [lo, hi] = RATE_RANGE;
        if !(lo..=hi).contains(&self.rate_hz) {
            return Err(format!(
                "rate_hz = {}: need {lo} ..= {hi} (Hz; the firmware loop's clock counts \
                 microseconds)",
                compact(self.rate_hz)
            ));
        }
        if let Some(e) = self.ensemble {
            if e < 2 {
                return Err(format!("ensemble = {e}: must be at least 2"));
            }
            if e > usize::from(u16::MAX) {
                return Err(format!(
                    "ensemble = {e}: must be at most {} (the model format's limit)",
                    u16::MAX
                ));
            }
        }
        if self.scalar != "f32" && self.scalar != "f64" {
            return Err(format!(
                "scalar = \"{}\": must be \"f32\" or \"f64\"",
                self.scalar
            ));
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(format!("ridge = {}: must be ≥ 0", compact(self.ridge)));
        }
        if self.ridge > MAX_RIDGE {
            return Err(format!("ridge = {}: {RIDGE_RANGE}", compact(self.ridge)));
        }
        for (i, s) in self.spaces.iter().enumerate() {
            let at = format!("space {} (`{}`)", i + 1, s.name);
            let role = parse_role(&s.role).map_err(|m| format!("{at}: {m}"))?;
            check_columns(&at, role, &s.columns)?;
            if s.basis == 0 || s.basis > MAX_BASIS {
                return Err(format!("{at}: basis = {}: need 1 ..= {MAX_BASIS}", s.basis));
            }
            check_basis(s).map_err(|m| format!("{at}: {m}"))?;
        }
        let names: Vec<(&str, &[String])> = self
            .spaces
            .iter()
            .map(|s| (s.name.as_str(), s.columns.as_slice()))
            .collect();
        check_across_spaces(&names)?;
        let roles: Vec<Role> = self
            .spaces
            .iter()
            .filter_map(|s| parse_role(&s.role).ok())
            .collect();
        let count = |r| roles.iter().filter(|&&x| x == r).count();
        if count(Role::Observed) == 0 {
            return Err("no space has role = \"observed\"".into());
        }
        for (r, name) in [(Role::Task, "task"), (Role::Joint, "joint")] {
            if count(r) > 1 {
                return Err(format!(
                    "{} spaces have role = \"{name}\"; at most one may",
                    count(r)
                ));
            }
        }
        let observed: usize = self
            .spaces
            .iter()
            .filter(|s| s.role == "observed")
            .map(|s| s.columns.len())
            .sum();
        if observed > MAX_DOFS {
            return Err(format!("{observed} observed dofs, at most {MAX_DOFS}"));
        }
        if let Some(lmo) = &self.lmo {
            if lmo.order == 0 || lmo.order > MAX_ORDER {
                return Err(format!("lmo.order = {}: need 1 ..= {MAX_ORDER}", lmo.order));
            }
            if count(Role::Task) != 1 || count(Role::Joint) != 1 {
                return Err(
                    "[lmo] needs one space with role = \"task\" and one with role = \"joint\""
                        .into(),
                );
            }
            if !(lmo.ridge.is_finite() && lmo.ridge >= 0.0) {
                return Err(format!("lmo.ridge = {}: must be ≥ 0", compact(lmo.ridge)));
            }
            if lmo.ridge > MAX_RIDGE {
                return Err(format!("lmo.ridge = {}: {RIDGE_RANGE}", compact(lmo.ridge)));
            }
        }
        let n = &self.noise;
        for (key, v) in [
            ("noise.phase_velocity", n.phase_velocity),
            ("noise.phase", n.phase),
            ("noise.lmo", n.lmo),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{key} = {}: must be ≥ 0", compact(v)));
            }
        }
        if !(n.measurement_scale.is_finite() && n.measurement_scale > 0.0) {
            return Err(format!(
                "noise.measurement_scale = {}: must be positive",
                compact(n.measurement_scale)
            ));
        }
        if !(n.measurement_floor.is_finite() && n.measurement_floor > 0.0) {
            return Err(format!(
                "noise.measurement_floor = {}: must be positive",
                compact(n.measurement_floor)
            ));
        }
        if let Some(r) = &n.measurement {
            if r.len() != observed {
                return Err(format!(
                    "noise.measurement: {} for {}",
                    crate::error::count(r.len(), "value"),
                    crate::error::count(observed, "observed dof")
                ));
            }
            if let Some(bad) = r.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(format!(
                    "noise.measurement: {} is not a positive variance",
                    compact(*bad)
                ));
            }
        }
        let f = &self.filter;
        if !(f.phase_velocity_min.is_finite()
            && f.phase_velocity_min >= 0.0
            && f.phase_velocity_min <= 1.0)
        {
            return Err(format!(
                "filter.phase_velocity_min = {}: need 0 ..= 1",
                compact(f.phase_velocity_min)
            ));
        }
        if !(f.phase_velocity_max.is_finite() && f.phase_velocity_max >= 1.0) {
            return Err(format!(
                "filter.phase_velocity_max = {}: need ≥ 1",
                compact(f.phase_velocity_max)
            ));
        }
        if !(f.gate.is_finite() && f.gate >= 0.0) {
            return Err(format!(
                "filter.gate = {}: must be ≥ 0 (0 turns gating off)",
                compact(f.gate)
            ));
        }
        let passed = chi_square_cdf(observed, f.gate);
        if f.gate > 0.0 && passed < MIN_GATE_PASSED {
            return Err(format!(
                "filter.gate = {} passes {} of the samples that fit the model, rejecting the \
                 rest as outliers (the NIS of {} is about χ² with {} of freedom); a usual \
                 gate passes 99.9 % of them, {:.2} here, or 0 for none",
                compact(f.gate),
                share(passed),
                crate::error::count(observed, "observed dof"),
                crate::error::count(observed, "degree"),
                chi_square_quantile(observed, 0.999),
            ));
        }
        if !(f.relaxation.is_finite() && (0.0..=1.0).contains(&f.relaxation)) {
            return Err(format!(
                "filter.relaxation = {}: need 0 ..= 1 (0 turns it off, 1 keeps the update \
                 from narrowing the ensemble at all)",
                compact(f.relaxation)
            ));
        }
        if f.relaxation > 0.0 && f.relaxation < MIN_RELAXATION {
            return Err(format!(
                "filter.relaxation = {}: too small to do anything (below {MIN_RELAXATION:e}, \
                 1 − α rounds to 1 in an f32 model); 0 turns it off",
                compact(f.relaxation)
            ));
        }
        parse_fusion(&f.fusion)?;
        Ok(())
    }

    /// The spaces' roles, in order.
    pub fn roles(&self) -> Vec<Role> {
        self.spaces
            .iter()
            .map(|s| parse_role(&s.role).unwrap_or(Role::Other))
            .collect()
    }

    /// The observed columns, in state order.
    pub fn observed_columns(&self) -> Vec<String> {
        self.spaces
            .iter()
            .filter(|s| s.role == "observed")
            .flat_map(|s| s.columns.clone())
            .collect()
    }

    /// Every column the config names, in state order.
    pub fn all_columns(&self) -> Vec<String> {
        self.spaces.iter().flat_map(|s| s.columns.clone()).collect()
    }

    /// The fusion mode.
    pub fn fusion(&self) -> Fusion {
        parse_fusion(&self.filter.fusion).unwrap_or_default()
    }
}

/// Characters of a config line a TOML error shows at most: either side of the error's column.
const TOML_CONTEXT: usize = 40;

/// The TOML parser's message for `e` in `text`: as it words it (the line, a caret under the
/// column, what is wrong), but with a line longer than 2 × [`TOML_CONTEXT`] characters cut to
/// those around the column (a 1.9 MB line had been printed twice, in full).
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    // A top-level key written below a table's header is read as one of the table's keys.
    let hint = TOP_LEVEL_KEYS
        .iter()
        .find(|k| e.message().starts_with(&format!("unknown field `{k}`")))
        .map_or(String::new(), |k| {
            format!(
                "\n`{k}` is a key of the file's top level: the keys after a `[table]` line \
                 belong to that table, so write it above the first one"
            )
        });
    format!("{}{hint}", toml_text(text, e).trim_end())
}

/// The config's own keys (those outside any `[table]`).
const TOP_LEVEL_KEYS: [&str; 8] = [
    "name",
    "dataset",
    "rate_hz",
    "seed",
    "ensemble",
    "scalar",
    "npy_columns",
    "ridge",
];

/// The parser's message with a long line cut, for [`toml_message`].
fn toml_text(text: &str, e: &toml::de::Error) -> String {
    let full = e.to_string();
    let Some(span) = e.span() else {
        return full;
    };
    let at = span.start.min(text.len());
    let at = (0..=at)
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[at..].find('\n').map_or(text.len(), |i| at + i);
    let line = text[line_start..line_end].trim_end_matches('\r');
    if line.chars().count() <= 2 * TOML_CONTEXT {
        return full;
    }
    let column = text[line_start..at].chars().count();
    let from = column.saturating_sub(TOML_CONTEXT);
    let shown: String = line.chars().skip(from).take(2 * TOML_CONTEXT).collect();
    let number = text[..line_start].matches('\n').count() + 1;
    let (head, tail) = (
        if from > 0 { "…" } else { "" },
        if from + 2 * TOML_CONTEXT < line.chars().count() {
            "…"
        } else {
            ""
        },
    );
    let shown = crate::io::shown(&shown);
    format!(
        "TOML parse error at line {number}, column {}\n  |\n{number} | {head}{shown}{tail}\n  | \
         {}^\n{}",
        column + 1,
        " ".repeat(head.chars().count() + column - from),
        e.message().trim_end()
    )
}

/// Refuses a model or space `name` with a control character: names are printed to terminals
/// as they are (column names may hold any character: the CSV writers quote them). `at` says
/// where (`space 3: `), ending in a space, or is empty.
pub(crate) fn printable(at: &str, name: &str) -> std::result::Result<(), String> {
    if name.chars().any(char::is_control) {
        return Err(format!(
            "{at}name `{}` holds a control character: names are printed to terminals",
            name.escape_debug()
        ));
    }
    Ok(())
}

/// Refuses `npy_columns` naming a column twice.
pub(crate) fn check_npy_columns(names: &[String]) -> std::result::Result<(), String> {
    if let Some((i, j)) = first_repeat(names) {
        return Err(format!(
            "npy_columns: `{}` is named twice (columns {} and {})",
            names[j],
            i + 1,
            j + 1
        ));
    }
    Ok(())
}

/// Checks one space's `columns` (a space of `role`, named `at` in messages): 1 to
/// [`MAX_DOFS`] of them, each once, none empty or with spaces around it, and no `C` beside
/// `C_var` in a task or joint space.
pub(crate) fn check_columns(
    at: &str,
    role: Role,
    columns: &[String],
) -> std::result::Result<(), String> {
    // `tandem infer` writes `PREFIX_C` and `PREFIX_C_var` for each column C of the task and
    // joint spaces: C and `C_var` would give one header name twice.
    let prefix = match role {
        Role::Task => Some("task"),
        Role::Joint => Some("joint"),
        _ => None,
    };
    if let Some(prefix) = prefix {
        if let Some(c) = columns
            .iter()
            .find(|c| columns.contains(&format!("{c}_var")))
        {
            return Err(format!(
                "{at}: columns `{c}` and `{c}_var` would share infer's column \
                 `{prefix}_{c}_var` (the variance of `{c}`); rename one"
            ));
        }
    }
    if columns.is_empty() || columns.len() > MAX_DOFS {
        return Err(format!(
            "{at}: columns: {} given, need 1 ..= {MAX_DOFS}",
            columns.len()
        ));
    }
    // CSV headers are read trimmed: such a name would never match one.
    for (i, c) in columns.iter().enumerate() {
        if c.is_empty() {
            return Err(format!(
                "{at}: column {} is named `` (empty): no CSV header names it",
                i + 1
            ));
        }
        if c.trim() != c {
            return Err(format!(
                "{at}: column `{}` has spaces around it: CSV headers are read trimmed, so no \
                 header would match it; write `{}`",
                c.escape_debug(),
                c.trim().escape_debug()
            ));
        }
    }
    if let Some((i, j)) = first_repeat(columns) {
        return Err(format!(
            "{at}: column `{}` is named twice (columns {} and {})",
            columns[j],
            i + 1,
            j + 1
        ));
    }
    Ok(())
}

/// Checks the spaces' names and columns together: a column feeds one dof, and a space name
/// names one space. A column named twice had made `tandem infer` write a header with two
/// columns of one name, which tandem itself refuses to read.
pub(crate) fn check_across_spaces(spaces: &[(&str, &[String])]) -> std::result::Result<(), String> {
    let places: Vec<(usize, usize, &String)> = spaces
        .iter()
        .enumerate()
        .flat_map(|(g, s)| s.1.iter().enumerate().map(move |(d, c)| (g, d, c)))
        .collect();
    let names: Vec<&String> = places.iter().map(|p| p.2).collect();
    if let Some((i, j)) = first_repeat(&names) {
        let ((f, e, _), (g, d, name)) = (places[i], places[j]);
        let space = |g: usize| format!("space {} (`{}`)", g + 1, spaces[g].0);
        return Err(format!(
            "column `{name}` is named twice: {} column {} and {} column {}",
            space(f),
            e + 1,
            space(g),
            d + 1
        ));
    }
    let names: Vec<&str> = spaces.iter().map(|s| s.0).collect();
    if let Some((i, j)) = first_repeat(&names) {
        return Err(format!(
            "spaces {} and {} are both named `{}`",
            i + 1,
            j + 1,
            names[j]
        ));
    }
    Ok(())
}

/// The smallest relaxation a config may give besides 0: below it, 1 − α is 1 in f32 (from
/// about 6e-8) or nearly, and the relaxation would do nothing.
const MIN_RELAXATION: f64 = 1e-6;

/// A gate must pass at least this share of the samples that fit the model (whose NIS is about
/// χ² with M degrees of freedom): below it the filter rejects nearly every sample and the
/// outputs follow the predict alone (`gate = 1e-40` was taken, and never updated).
const MIN_GATE_PASSED: f64 = 0.01;

/// A share as a percentage for a message: `0.8 %`, `1e-17 %`.
fn share(p: f64) -> String {
    let percent = p * 100.0;
    if percent >= 0.1 {
        format!("{percent:.1} %")
    } else if percent > 0.0 {
        format!("{percent:.0e} %")
    } else {
        "none".into()
    }
}

/// P(χ²_k ≤ x): the regularised lower incomplete gamma function P(k/2, x/2), by its power
/// series (enough for the gates a config gives: it converges for any x, in a few hundred terms
/// at x = 1000).
fn chi_square_cdf(k: usize, x: f64) -> f64 {
    if !(x > 0.0) || k == 0 {
        return 0.0;
    }
    let (a, x) = (k as f64 / 2.0, (x / 2.0).min(1e4));
    // x^a e^−x / Γ(a + 1) · Σ_n x^n / ((a + 1)…(a + n)), in logs for the first factor.
    let (mut term, mut sum) = (1.0, 1.0);
    for n in 1..100_000 {
        term *= x / (a + n as f64);
        sum += term;
        if term < sum * 1e-16 {
            break;
        }
    }
    (a * x.ln() - x - ln_gamma(a + 1.0) + sum.ln())
        .exp()
        .min(1.0)
}

/// ln Γ(z) for z = k/2 + 1, k ≥ 1: exact from Γ(1) = 1, Γ(3/2) = √π / 2 and Γ(z + 1) = z Γ(z).
fn ln_gamma(z: f64) -> f64 {
    let (mut at, mut value) = if (z - z.round()).abs() < 0.25 {
        (1.0, 0.0)
    } else {
        (1.5, (std::f64::consts::PI.sqrt() / 2.0).ln())
    };
    while at + 0.5 < z {
        value += at.ln();
        at += 1.0;
    }
    value
}

/// The x with P(χ²_k ≤ x) = p, by bisection.
fn chi_square_quantile(k: usize, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0 * k as f64 + 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(k, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Sample rates in Hz a config may give: the firmware loop runs at a whole number of Hz from 1
/// (`firmware-sim`'s `Config::rate_hz`, a `u32` whose 0 is taken as 1), on a clock that counts
/// microseconds, so above 1 MHz its ticks have no time between them. (`rate_hz = 1e300` was
/// taken, and `tandem inspect` printed its 301 digits.)
const RATE_RANGE: [f64; 2] = [1.0, 1e6];

/// Largest relative ridge (`ridge`, `lmo.ridge`): λ times the mean diagonal of the Gram matrix
/// is added to its diagonal, so at 1 the penalty weighs as much as the demos and the fit is
/// poor already (the `ur5` demos' fit rms 40 times that at 1e-6); `ridge = 1e300` trained
/// weights of 0, a fit rms as large as the data, with exit 0.
const MAX_RIDGE: f64 = 1.0;
/// What the error for a ridge above [`MAX_RIDGE`] says.
const RIDGE_RANGE: &str = "need 0 ..= 1 (it is relative to the mean diagonal of the fit's Gram \
                           matrix: at 1 the penalty already weighs as much as the demos)";

/// The first value of `items` that an earlier one repeats: (the earlier's index, its index).
fn first_repeat<V: PartialEq>(items: &[V]) -> Option<(usize, usize)> {
    (0..items.len()).find_map(|j| {
        items[..j]
            .iter()
            .position(|v| *v == items[j])
            .map(|i| (i, j))
    })
}

/// Widest basis variance: beyond it the Gaussians differ by under 0.5 % over the phase range,
/// one flat function however many there are.
const MAX_WIDTH: f64 = 100.0;
/// Centres may sit this far outside the phase range [0, 1].
const CENTRE_RANGE: [f64; 2] = [-1.0, 2.0];
/// An unnormalised basis must reach this fraction of its peak at every phase: below it the
/// fit has nothing to fit with there (width 1e-30 left the data's whole size as residual).
const COVERAGE: f64 = 0.01;
/// A normalised basis needs only that its sum stays a normal f32 at every phase (it is the
/// divisor): e^−80 ≈ 1.8e-35 (the smallest normal f32 is 1.2e-38).
const NORMALISED_EXPONENT: f64 = 80.0;

/// Checks a space's basis: a finite width, centres in order and near the phase range, and a
/// width wide enough that some function reaches every phase in [0, 1].
fn check_basis(s: &SpaceConfig) -> std::result::Result<(), String> {
    let width = s.width;
    if !width.is_finite() {
        return Err(format!("width = {width:?}: must be finite"));
    }
    if width <= 0.0 {
        return Err(format!("width = {width:?}: must be positive"));
    }
    if width > MAX_WIDTH {
        return Err(format!(
            "width = {width:?}: at most {MAX_WIDTH} (wider Gaussians are one flat function over \
             the phase range [0, 1])"
        ));
    }
    if let Some(given) = s.centres.as_ref().filter(|c| c.len() != 2) {
        return Err(format!(
            "centres has {}; give [first, last] (the centres are spaced evenly between them)",
            crate::error::count(given.len(), "value")
        ));
    }
    let [start, end] = s.centres();
    let [lo, hi] = CENTRE_RANGE;
    if ![start, end].iter().all(|c| (lo..=hi).contains(c)) {
        return Err(format!(
            "centres = [{start:?}, {end:?}]: each must lie in [{lo}, {hi}] (the phase runs over \
             [0, 1])"
        ));
    }
    if s.basis > 1 && start >= end {
        return Err(format!(
            "centres = [{start:?}, {end:?}]: the first must be below the last"
        ));
    }
    // The phase in [0, 1] farthest from every centre: an end of the range or a midpoint
    // between neighbouring centres.
    let centre = |b: usize| start + (end - start) * b as f64 / (s.basis.max(2) - 1) as f64;
    let centres: Vec<f64> = (0..s.basis).map(centre).collect();
    let gap = |phase: f64| {
        centres
            .iter()
            .map(|c| (phase - c).abs())
            .fold(f64::INFINITY, f64::min)
    };
    let midpoints = centres.windows(2).map(|w| 0.5 * (w[0] + w[1]));
    let (phase, distance) = std::iter::once(0.0)
        .chain(midpoints.filter(|p| (0.0..=1.0).contains(p)))
        .chain(std::iter::once(1.0))
        .map(|p| (p, gap(p)))
        // The first of equal gaps (up to rounding), so the message names the lowest such phase.
        .fold(
            (0.0, 0.0),
            |best, x| if x.1 > best.1 + 1e-12 { x } else { best },
        );
    let (exponent, floor) = if s.normalized {
        (
            NORMALISED_EXPONENT,
            format!(
                "{:.1e} of its peak: in f32 their sum, the normalised basis' divisor, is 0 there",
                (-NORMALISED_EXPONENT).exp()
            ),
        )
    } else {
        (
            -COVERAGE.ln(),
            format!("{} % of its peak", COVERAGE * 100.0),
        )
    };
    // exp(−d²/(2h)) ≥ e^−exponent  ⇔  h ≥ d²/(2·exponent).
    let needed = distance * distance / (2.0 * exponent);
    if width < needed {
        return Err(format!(
            "width = {width:?} is too narrow for {} with centres on [{start}, {end}]: at phase \
             {phase:.3} every function is below {floor} (need width ≥ {needed:.2e})",
            crate::error::count(s.basis, "basis function")
        ));
    }
    Ok(())
}

/// Every role, in the order the error for an unknown one lists them.
const ROLES: [Role; 4] = [Role::Observed, Role::Task, Role::Joint, Role::Other];

/// Every fusion mode, likewise.
const FUSIONS: [Fusion; 2] = [Fusion::Diagonal, Fusion::Full];

/// `role` as a config spells it (`space.role`): the one place the spellings are written, and a
/// `match`, so that a new role does not build without one.
pub(crate) fn role_key(role: Role) -> &'static str {
    match role {
        Role::Observed => "observed",
        Role::Task => "task",
        Role::Joint => "joint",
        Role::Other => "other",
    }
}

/// `fusion` as a config spells it (`filter.fusion`), as [`role_key`].
pub(crate) fn fusion_key(fusion: Fusion) -> &'static str {
    match fusion {
        Fusion::Diagonal => "diagonal",
        Fusion::Full => "full",
    }
}

/// The value of `all` whose spelling `spell` gives is `s`, or an error for `key` listing the
/// spellings.
fn parse_key<V: Copy>(
    all: &[V],
    spell: fn(V) -> &'static str,
    key: &str,
    s: &str,
) -> std::result::Result<V, String> {
    if let Some(&v) = all.iter().find(|&&v| spell(v) == s) {
        return Ok(v);
    }
    let names: Vec<String> = all.iter().map(|&v| format!("\"{}\"", spell(v))).collect();
    let list = match names.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    };
    Err(format!("{key} = \"{s}\": must be {list}"))
}

fn parse_role(s: &str) -> std::result::Result<Role, String> {
    parse_key(&ROLES, role_key, "role", s)
}

fn parse_fusion(s: &str) -> std::result::Result<Fusion, String> {
    parse_key(&FUSIONS, fusion_key, "filter.fusion", s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_config_parses() {
        for (name, _) in BUILT_IN {
            Config::built_in(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    fn with(replace: &str, by: &str) -> Result<Config> {
        let (_, text) = BUILT_IN[0];
        assert!(text.contains(replace), "{replace}");
        Config::parse(&text.replacen(replace, by, 1), Path::new("test.toml"))
    }

    #[test]
    fn every_role_and_fusion_mode_reads_back_from_its_key() {
        // A new variant fails to build here until it is in ROLES / FUSIONS.
        let listed = |r: Role| match r {
            Role::Observed | Role::Task | Role::Joint | Role::Other => ROLES.contains(&r),
        };
        for role in ROLES {
            assert!(listed(role));
            assert_eq!(parse_role(role_key(role)), Ok(role));
        }
        let listed = |f: Fusion| match f {
            Fusion::Diagonal | Fusion::Full => FUSIONS.contains(&f),
        };
        for fusion in FUSIONS {
            assert!(listed(fusion));
            assert_eq!(parse_fusion(fusion_key(fusion)), Ok(fusion));
        }
    }

    /// An ensemble past the format's limit says that limit alone, and one measurement variance
    /// for one dof is singular (it had said "at least 2 (and at most 65535)" and "1 values for
    /// 3 observed dofs").
    #[test]
    fn range_and_count_messages_say_what_is_wrong_in_good_english() {
        let e = with("ensemble = 45", "ensemble = 70000")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ensemble = 70000: must be at most 65535"), "{e}");
        let e = with("ensemble = 45", "ensemble = 1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ensemble = 1: must be at least 2"), "{e}");
        assert!(!e.contains("65535"), "{e}");
        let e = with("[lmo]", "[noise]\nmeasurement = [1e-4]\n\n[lmo]")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("noise.measurement: 1 value for 3 observed dofs"),
            "{e}"
        );
    }

    #[test]
    fn bad_values_name_their_key() {
        let cases = [
            ("width = 0.01", "width = -0.01", "width = -0.01"),
            ("order = 2", "order = 0", "lmo.order = 0"),
            ("order = 2", "order = 6", "lmo.order = 6"),
            ("ensemble = 45", "ensemble = 1", "ensemble = 1"),
            (
                "name = \"ur5\"",
                "name = \"ur5\"\ncolour = 3",
                "unknown field `colour`",
            ),
            (
                "role = \"observed\"",
                "role = \"watched\"",
                "role = \"watched\": must be \"observed\", \"task\", \"joint\" or \"other\"",
            ),
            (
                "[lmo]",
                "[filter]\nfusion = \"both\"\n\n[lmo]",
                "filter.fusion = \"both\": must be \"diagonal\" or \"full\"",
            ),
        ];
        for (from, to, message) in cases {
            let err = with(from, to).unwrap_err().to_string();
            assert!(
                err.contains(message) && err.contains("test.toml"),
                "{to}: {err}"
            );
        }
    }

    #[test]
    fn widths_and_centres_that_give_no_usable_basis_name_space_and_key() {
        let at = "test.toml: space 1 (`object`): ";
        let cases = [
            ("width = inf", "width = inf: must be finite"),
            ("width = nan", "width = NaN: must be finite"),
            (
                "width = 1e300",
                "width = 1e300: at most 100 (wider Gaussians are one flat function over the \
                 phase range [0, 1])",
            ),
            (
                "width = 1e-300",
                "width = 1e-300 is too narrow for 13 basis functions with centres on [0, 1]: \
                 at phase 0.042 every function is below 1 % of its peak (need width ≥ 1.88e-4)",
            ),
            (
                "width = 1e-30\nnormalized = true",
                "width = 1e-30 is too narrow for 13 basis functions with centres on [0, 1]: \
                 at phase 0.042 every function is below 1.8e-35 of its peak: in f32 their sum, the \
                 normalised basis' divisor, is 0 there (need width ≥ 1.09e-5)",
            ),
            (
                "width = 0.01\ncentres = [0.5, 0.5]",
                "centres = [0.5, 0.5]: the first must be below the last",
            ),
            (
                "width = 0.01\ncentres = [1.0, 0.0]",
                "centres = [1.0, 0.0]: the first must be below the last",
            ),
            (
                "width = 0.01\ncentres = [0.0, 1e300]",
                "centres = [0.0, 1e300]: each must lie in [-1, 2] (the phase runs over [0, 1])",
            ),
        ];
        for (to, message) in cases {
            let err = with("width = 0.01", to).unwrap_err().to_string();
            assert_eq!(err, format!("{at}{message}"), "{to}");
        }
        // Narrow but covering: the normalised basis is a staircase, still a basis.
        with("width = 0.01", "width = 1e-4\nnormalized = true").unwrap();
        with("width = 0.01", "width = 2e-4").unwrap();
        with("width = 0.01", "width = 100").unwrap();
        with("width = 0.01", "width = 0.1\ncentres = [0.0, 1.01]").unwrap();
    }

    #[test]
    fn centres_are_first_and_last_and_any_other_count_is_refused_not_cut_to_two() {
        // intprim's full linspace in space 2 (`x`) of the intprim config: the deserializer of
        // a `[f64; 2]` took its first two values (centres 0 .. 0.1443, an accuracy 100 times
        // worse) without a word.
        let (_, text) = BUILT_IN[4];
        let at = text.rfind("centres = [0.0, 1.01]").unwrap();
        let with_centres = |centres: &str| {
            let text = format!("{}centres = {centres}{}", &text[..at], &text[at + 21..]);
            Config::parse(&text, Path::new("test.toml"))
        };
        let linspace = "[0.0, 0.1443, 0.2886, 0.4329, 0.5771, 0.7214, 0.8657, 1.0]";
        let cases = [
            (linspace, "centres has 8 values"),
            ("[0.0, 0.5, 1.0]", "centres has 3 values"),
            ("[0.5]", "centres has 1 value"),
            ("[]", "centres has 0 values"),
        ];
        for (centres, message) in cases {
            let err = with_centres(centres).unwrap_err().to_string();
            assert_eq!(
                err,
                format!(
                    "test.toml: space 2 (`x`): {message}; give [first, last] (the centres are \
                     spaced evenly between them)"
                ),
                "{centres}"
            );
        }
        let config = with_centres("[0.0, 1.0]").unwrap();
        assert_eq!(config.spaces[1].centres(), [0.0, 1.0]);
        assert_eq!(config.spaces[0].centres(), [0.0, 1.01]);
        assert_eq!(
            Config::built_in("ur5").unwrap().spaces[0].centres(),
            [0.0, 1.0]
        );
    }

    #[test]
    fn a_column_or_a_space_named_twice_is_refused_naming_both_places() {
        // Accepted, infer then wrote a header naming `task_ee_x` twice, a file tandem itself
        // refuses to read.
        let cases = [
            (
                "columns = [\"ee_x\", \"ee_y\", \"ee_z\"]",
                "columns = [\"ee_x\", \"ee_y\", \"ee_x\"]",
                "space 2 (`end-effector`): column `ee_x` is named twice (columns 1 and 3)",
            ),
            (
                "columns = [\"ee_x\", \"ee_y\", \"ee_z\"]",
                "columns = [\"ee_x\", \"obj_y\", \"ee_z\"]",
                "column `obj_y` is named twice: space 1 (`object`) column 2 and space 2 \
                 (`end-effector`) column 2",
            ),
            (
                "name = \"joints\"",
                "name = \"object\"",
                "spaces 1 and 3 are both named `object`",
            ),
            (
                "ensemble = 45",
                "ensemble = 45\nnpy_columns = [\"t\", \"obj_x\", \"t\"]",
                "npy_columns: `t` is named twice (columns 1 and 3)",
            ),
            // Twice in infer's header by its derived names: `task_ee_x_var` is ee_x's variance.
            (
                "columns = [\"ee_x\", \"ee_y\", \"ee_z\"]",
                "columns = [\"ee_x\", \"ee_x_var\", \"ee_z\"]",
                "space 2 (`end-effector`): columns `ee_x` and `ee_x_var` would share infer's \
                 column `task_ee_x_var` (the variance of `ee_x`); rename one",
            ),
        ];
        for (from, to, message) in cases {
            let err = with(from, to).unwrap_err().to_string();
            assert_eq!(err, format!("test.toml: {message}"), "{to}");
        }
    }

    #[test]
    fn a_column_name_no_csv_header_can_match_is_refused() {
        // CSV headers are read trimmed: " ee_x" never matched (`missing column ` ee_x``), and
        // "" matched the unnamed column of a trailing comma, then failed on its empty cells.
        let cases = [
            ("\" ee_x\"", "column ` ee_x` has spaces around it"),
            ("\"ee_x\\t\"", "column `ee_x\\t` has spaces around it"),
            ("\"\"", "column 1 is named `` (empty)"),
        ];
        for (name, message) in cases {
            let to = format!("columns = [{name}, \"ee_y\", \"ee_z\"]");
            let err = with("columns = [\"ee_x\", \"ee_y\", \"ee_z\"]", &to)
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("test.toml: space 2 (`end-effector`): ") && err.contains(message),
                "`{message}` not in: {err}"
            );
        }
    }

    #[test]
    fn a_model_or_space_name_that_is_empty_or_holds_a_control_character_is_refused() {
        // Taken: `tandem train` printed `model  -> r.tdm`, and `tandem inspect` wrote the
        // control characters to the terminal as they were.
        let cases = [
            ("name = \"ur5\"", "name = \"\"", "name is empty"),
            (
                "name = \"ur5\"",
                "name = \"ur\\u001b[2J5\"",
                "name `ur\\u{1b}[2J5` holds a control character",
            ),
            (
                "name = \"joints\"",
                "name = \"joi\\nnts\"",
                "space 3: name `joi\\nnts` holds a control character",
            ),
        ];
        for (from, to, message) in cases {
            let err = with(from, to).unwrap_err().to_string();
            assert!(err.contains(message), "`{message}` not in: {err}");
        }
    }

    #[test]
    fn rate_hz_is_a_rate_the_firmware_loop_can_run() {
        // 1e300 was taken, and `tandem inspect` printed a 301-digit rate.
        let need = ": need 1 ..= 1000000 (Hz; the firmware loop's clock counts microseconds)";
        for rate in [
            "1e300",
            "1e7",
            "1000000.5",
            "0.5",
            "0",
            "-120",
            "nan",
            "inf",
            "-inf",
        ] {
            let err = with("rate_hz = 120", &format!("rate_hz = {rate}"))
                .unwrap_err()
                .to_string();
            let shown = compact(rate.parse::<f64>().unwrap());
            assert_eq!(err, format!("test.toml: rate_hz = {shown}{need}"), "{rate}");
        }
        for rate in ["1", "29.97", "120", "1e6"] {
            with("rate_hz = 120", &format!("rate_hz = {rate}")).unwrap();
        }
    }

    #[test]
    fn a_value_out_of_range_is_printed_short_in_its_error() {
        // `{}` of an f64 never takes an exponent: -1e300 was printed in 301 digits.
        let cases = [
            (
                "seed = 2023",
                "ridge = -1e300",
                "ridge = -1e300: must be ≥ 0",
            ),
            (
                "order = 2",
                "order = 2\nridge = -1e300",
                "lmo.ridge = -1e300: must be ≥ 0",
            ),
            (
                "[lmo]",
                "[noise]\nphase = -1e300\n\n[lmo]",
                "noise.phase = -1e300: must be ≥ 0",
            ),
            (
                "[lmo]",
                "[noise]\nmeasurement_scale = -1e300\n\n[lmo]",
                "noise.measurement_scale = -1e300: must be positive",
            ),
            (
                "[lmo]",
                "[noise]\nmeasurement = [1.0, 1.0, -1e300]\n\n[lmo]",
                "noise.measurement: -1e300 is not a positive variance",
            ),
            (
                "[lmo]",
                "[filter]\nphase_velocity_max = -1e300\n\n[lmo]",
                "filter.phase_velocity_max = -1e300: need ≥ 1",
            ),
            (
                "[lmo]",
                "[filter]\ngate = -1e300\n\n[lmo]",
                "filter.gate = -1e300: must be ≥ 0 (0 turns gating off)",
            ),
            (
                "[lmo]",
                "[filter]\nrelaxation = 1.5\n\n[lmo]",
                "filter.relaxation = 1.5: need 0 ..= 1 (0 turns it off, 1 keeps the update \
                 from narrowing the ensemble at all)",
            ),
            (
                "[lmo]",
                "[filter]\nrelaxation = 1e-9\n\n[lmo]",
                "filter.relaxation = 1e-9: too small to do anything (below 1e-6, 1 − α rounds to \
                 1 in an f32 model); 0 turns it off",
            ),
            (
                "[lmo]",
                "[filter]\nrelaxation = nan\n\n[lmo]",
                "filter.relaxation = NaN: need 0 ..= 1 (0 turns it off, 1 keeps the update \
                 from narrowing the ensemble at all)",
            ),
        ];
        for (from, to, message) in cases {
            let err = with(from, to).unwrap_err().to_string();
            assert_eq!(err, format!("test.toml: {message}"), "{to}");
        }
    }

    #[test]
    fn a_gate_that_rejects_nearly_every_sample_that_fits_is_refused() {
        // gate = 1e-40 (a subnormal f32) was taken: every sample an outlier, the filter never
        // updated, without a word. BUILT_IN[0] has 3 observed dofs.
        for gate in ["1e-40", "1e-6", "0.1"] {
            let err = with("[lmo]", &format!("[filter]\ngate = {gate}\n\n[lmo]"))
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with(&format!("test.toml: filter.gate = {gate} passes ")),
                "{err}"
            );
            assert!(
                err.contains("3 observed dofs") && err.contains("16.27"),
                "{err}"
            );
        }
        for gate in ["0", "0.2", "16", "1e300"] {
            with("[lmo]", &format!("[filter]\ngate = {gate}\n\n[lmo]")).unwrap();
        }
    }

    #[test]
    fn the_chi_square_distribution_function_gives_known_points() {
        // Tabulated points: P(χ²_k ≤ x).
        for (k, x, p) in [
            (1, 3.841, 0.95),
            (3, 7.815, 0.95),
            (3, 0.1148, 0.01),
            (6, 16.81, 0.99),
            (16, 39.25, 0.999),
            (2, 1.0, 1.0 - (-0.5f64).exp()),
        ] {
            let got = chi_square_cdf(k, x);
            assert!((got - p).abs() < 2e-4, "k {k}, x {x}: {got} against {p}");
        }
        assert_eq!(chi_square_cdf(3, 0.0), 0.0);
        assert!((chi_square_quantile(3, 0.999) - 16.266).abs() < 1e-3);
    }

    #[test]
    fn a_toml_error_on_a_long_line_shows_the_part_around_it() {
        // A 1.9 MB line had been printed twice, in full.
        let names: Vec<String> = (0..3000).map(|i| format!("\"c{i}\"")).collect();
        let text = format!(
            "name = \"x\"\nnpy_columns = [{}, \"a\" b]\n",
            names.join(",")
        );
        let err = Config::parse(&text, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.len() < 400, "{} bytes: {err}", err.len());
        assert!(
            err.starts_with("t.toml: TOML parse error at line 2, column "),
            "{err}"
        );
        assert!(err.contains("\"a\" b]") && err.contains("…"), "{err}");
        let caret = err
            .lines()
            .find(|l| l.trim_start().starts_with("| ") && l.contains('^'));
        let source = err.lines().find(|l| l.starts_with("2 | ")).unwrap();
        let caret = caret.unwrap();
        // The caret sits under the `b` (the error's column).
        let under = source
            .chars()
            .nth(caret.find('^').unwrap() - "  | ".len() + "2 | ".len());
        assert_eq!(under, Some('b'), "{err}");
        // A short line keeps the parser's own message.
        let err = with("[lmo]", "[lmo]\ncolour = 1").unwrap_err().to_string();
        assert!(err.contains("unknown field `colour`"), "{err}");
    }

    #[test]
    fn a_top_level_key_below_a_table_is_said_to_be_one() {
        // `seed = 5` after `[lmo]` had said only "unknown field `seed`, expected `order` or
        // `ridge`".
        let err = with("[lmo]", "[lmo]\nseed = 5").unwrap_err().to_string();
        assert!(err.contains("unknown field `seed`"), "{err}");
        assert!(
            err.ends_with(
                "`seed` is a key of the file's top level: the keys after a `[table]` line belong \
                 to that table, so write it above the first one"
            ),
            "{err}"
        );
        let err = with("[lmo]", "[lmo]\ncolour = 1").unwrap_err().to_string();
        assert!(!err.contains("top level"), "{err}");
    }

    #[test]
    fn a_ridge_that_outweighs_the_demos_is_refused() {
        // ridge = 1e300 trained weights of 0: a fit rms as large as the data, exit 0.
        let why = "need 0 ..= 1 (it is relative to the mean diagonal of the fit's Gram matrix: \
                   at 1 the penalty already weighs as much as the demos)";
        let err = with("seed = 2023", "ridge = 1e300")
            .unwrap_err()
            .to_string();
        assert_eq!(err, format!("test.toml: ridge = 1e300: {why}"));
        let err = with("order = 2", "order = 2\nridge = 10")
            .unwrap_err()
            .to_string();
        assert_eq!(err, format!("test.toml: lmo.ridge = 10: {why}"));
        for ridge in ["0", "1e-6", "1"] {
            with("seed = 2023", &format!("ridge = {ridge}")).unwrap();
            with("order = 2", &format!("order = 2\nridge = {ridge}")).unwrap();
        }
    }

    #[test]
    fn an_unknown_dataset_is_refused_with_the_known_ones() {
        let err = with("dataset = \"ur5\"", "dataset = \"ur6\"")
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "test.toml: dataset = \"ur6\": no such built-in dataset (there are: handwriting, ur5, iiwa)"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_config_path_that_is_there_is_read_whatever_kind_of_file_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("real.toml");
        std::fs::write(&file, BUILT_IN[0].1).unwrap();
        let link = dir.path().join("link.toml");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        Config::load(&link).unwrap_or_else(|e| panic!("symlink: {e}"));
        // /dev/null reads as an empty config file does, not as "no such file".
        let empty = dir.path().join("empty.toml");
        std::fs::write(&empty, "").unwrap();
        let empty = Config::load(&empty).unwrap_err().to_string();
        let null = Config::load(Path::new("/dev/null"))
            .unwrap_err()
            .to_string();
        assert!(null.starts_with("/dev/null: "), "{null}");
        assert_eq!(
            null.split_once(": ").unwrap().1,
            empty.split_once(": ").unwrap().1
        );
        // A folder, and a path that is not there.
        let e = Config::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("a folder, not a config file"), "{e}");
        let e = Config::load(&dir.path().join("none.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no such file, nor a built-in config (ur5, "),
            "{e}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_utf16_config_is_named_as_such() {
        // It had said `stream did not contain valid UTF-8`.
        let dir = tempfile::tempdir().unwrap();
        let (_, text) = BUILT_IN[0];
        let le: Vec<u8> = [0xFF, 0xFE]
            .into_iter()
            .chain(text.encode_utf16().flat_map(u16::to_le_bytes))
            .collect();
        let p = dir.path().join("u.toml");
        std::fs::write(&p, le).unwrap();
        let err = Config::load(&p).unwrap_err().to_string();
        assert!(
            err.contains("u.toml: the file is UTF-16 (little-endian) text")
                && err.contains("save it as UTF-8"),
            "{err}"
        );
        std::fs::write(&p, b"name = \"\xff\"\n").unwrap();
        let err = Config::load(&p).unwrap_err().to_string();
        assert!(err.contains("u.toml: not UTF-8 text: "), "{err}");
    }

    #[test]
    fn a_config_from_a_fifo_is_read() {
        // As `--config <(cat x.toml)` gives: /dev/fd/63, a pipe.
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.toml");
        if !crate::io::tests::made_fifo(&fifo) {
            return;
        }
        let writer = {
            let fifo = fifo.clone();
            // Blocks until the FIFO is opened to read; left so (not joined) if it never is.
            std::thread::spawn(move || std::fs::write(fifo, BUILT_IN[0].1).unwrap())
        };
        let config = Config::load(&fifo);
        assert!(config.is_ok(), "{}", config.unwrap_err());
        writer.join().unwrap();
    }
}
