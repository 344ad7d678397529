//! What each `tandem` command does, as functions the tests call too.

use crate::{
    config::{fusion_key, role_key},
    error::{count, sci},
    infer,
    io::{
        check_out_file, demo_files, read_demo, read_folder, same_file, write_atomic, Cells,
        NpyColumns,
    },
    model::{HostFilter, Metadata, ModelFile},
    Config, Demo, Error, Result,
};
use std::{
    fmt::Write as _,
    io::Write,
    path::{Path, PathBuf},
};
use tandem_core::{Real, Role};

/// Where `--config PATH` is read from, as [`Config::load`] decides: the file `PATH`, or the
/// built-in config of that name when there is nothing (or a folder) at `PATH`. `tandem train`
/// prints it: a file named `ur5` in the working folder is read in place of the built-in.
pub fn config_source(path: &Path) -> String {
    if std::fs::metadata(path).is_ok_and(|m| !m.is_dir()) {
        format!("file {}", path.display())
    } else {
        format!("built-in {}", path.display())
    }
}

/// `tandem train`: read, train, write atomically; returns the summary text. `out` is checked
/// first, as [`check_train_outputs`] does but for the config file, which is not known here.
///
/// # Errors
/// [`Error::Output`] for an `out` that is a demo of `demos_dir` or cannot be written; any
/// reading, training or writing error.
pub fn train(config: &Config, demos_dir: &Path, out: &Path) -> Result<String> {
    train_outputs(None, demos_dir, out)?;
    let demos = read_folder(demos_dir, &config.npy_columns, &config.all_columns())?;
    let bar = progress(demos.len() as u64, "fitting");
    let model = crate::train::train(&demos, config)?;
    bar.finish_and_clear();
    let bytes = model.save(out)?;
    for warning in crate::train::quaternion_warnings(&demos, config) {
        eprintln!("warning: {warning}");
    }
    let mut s = String::new();
    let _ = writeln!(s, "model      {} -> {}", config.name, out.display());
    let _ = writeln!(s, "demos      {} from {}", demos.len(), demos_dir.display());
    let lengths = &model.demo_lengths;
    let _ = writeln!(
        s,
        "samples    {} .. {} per demo",
        lengths.iter().min().unwrap_or(&0),
        lengths.iter().max().unwrap_or(&0)
    );
    let _ = writeln!(
        s,
        "sizes      N = {}, E = {}, M = {}, scalar {}",
        model.n(),
        model.e(),
        model.m(),
        config.scalar
    );
    // The names in a column as wide as the longest (`baton-orientation` had pushed its row's
    // figures out of line).
    let width = config
        .spaces
        .iter()
        .map(|sp| sp.name.chars().count())
        .max()
        .unwrap_or(0)
        .max(12);
    for (space, res) in config.spaces.iter().zip(&model.residual) {
        let rms: Vec<String> = res.iter().map(|r| format!("{:.3e}", r.sqrt())).collect();
        let _ = writeln!(
            s,
            "fit rms    {:<width$} {} ({})",
            space.name,
            rms.join(" "),
            space.role
        );
    }
    let _ = writeln!(s, "file       {bytes} bytes");
    Ok(s)
}

fn progress(len: u64, what: &'static str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if len >= 20 && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(len);
        bar.set_message(what);
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// Where `tandem infer` writes, besides its warnings.
#[derive(Clone, Copy, Debug, Default)]
pub struct InferOutputs<'a> {
    /// The outputs CSV (standard output without it).
    pub out: Option<&'a Path>,
    /// The sample (0-based) after which to forecast the rest of the trajectory.
    pub forecast: Option<usize>,
    /// The board image's recording of the input's observed values (`recording.f32`).
    pub recording: Option<&'a Path>,
}

/// `tandem infer`; returns the warnings for standard error (an input whose median NIS is
/// implausible for the model: [`infer::implausible_nis`]). Every output file (`out`, with
/// `forecast` its [`forecast_path`], and `recording`) is checked before the model is read, so
/// that one that cannot be written leaves the others unwritten too, and none may be the input
/// or the model.
///
/// # Errors
/// [`Error::Output`] for an output file that is `input` or `model` (`x.csv: --out is the input
/// demo; give another file`) or cannot be written ([`check_out_file`]); any reading or model
/// error; [`Error::Metadata`] when the model carries no column names.
pub fn infer(
    model: &Path,
    input: &Path,
    outputs: &InferOutputs<'_>,
    stdout: &mut dyn Write,
) -> Result<Vec<String>> {
    let (out, forecast_at) = (outputs.out, outputs.forecast);
    // What no output file may be.
    let inputs = [
        Input::new(input, "the input demo"),
        Input::new(model, "the model file"),
    ];
    if let Some(path) = outputs.recording {
        refuse_input(path, "--recording", "file", &inputs)?;
        check_out_file(path, "the recording")?;
        let others = [
            out.map(Path::to_path_buf),
            out.filter(|_| forecast_at.is_some()).map(forecast_path),
        ];
        if others
            .iter()
            .flatten()
            .any(|o| o == path || same_file(o, path))
        {
            return Err(Error::Output {
                path: path.to_path_buf(),
                message: "--recording is also --out (or its forecast file); give another file"
                    .into(),
            });
        }
    }
    if let Some(path) = out {
        refuse_input(path, "--out", "file", &inputs)?;
        check_out_file(path, "the outputs")?;
        if forecast_at.is_some() {
            if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
                return Err(Error::Usage(format!(
                    "--forecast writes its file beside --out, and {} is not a file; give a \
                     file, or print to standard output without --out",
                    path.display()
                )));
            }
            let forecast = forecast_path(path);
            let given = format!("the forecast file of --out {}", path.display());
            refuse_input(&forecast, &given, "--out", &inputs)?;
            check_out_file(&forecast, "the forecast")?;
        }
    }
    let file = ModelFile::read(model)?;
    if file.header.scalar == 8 {
        infer_in::<f64>(&file, model, input, outputs, stdout)
    } else {
        infer_in::<f32>(&file, model, input, outputs, stdout)
    }
}

fn infer_in<T: Real>(
    file: &ModelFile,
    model: &Path,
    input: &Path,
    outputs: &InferOutputs<'_>,
    stdout: &mut dyn Write,
) -> Result<Vec<String>> {
    let (out, forecast_at) = (outputs.out, outputs.forecast);
    let meta = file.metadata.as_ref().ok_or_else(|| Error::Metadata {
        path: model.to_path_buf(),
        message: "no column names in this model file".into(),
    })?;
    // The names fit the layout: `ModelFile::from_bytes` checked them.
    let mut filter: HostFilter<T> = file.filter(model)?;
    let layout = filter.layout().clone();
    let observed = meta.observed_columns(&layout);
    let demo = read_input(input, model, meta, &observed)?;
    let rows = infer::observed_rows(&demo, &observed, input)?;
    if rows.is_empty() {
        return Err(Error::NoSamples {
            path: input.to_path_buf(),
        });
    }
    if let Some(k) = forecast_at {
        if k >= rows.len() {
            return Err(Error::Usage(format!(
                "--forecast {k}: the input has {}, counted from 0: give 0 ..= {}",
                count(rows.len(), "sample"),
                rows.len() - 1
            )));
        }
    }
    let shape = filter.estimate(tandem_core::Status::Missing, T::ZERO);
    let mut steps = Vec::with_capacity(rows.len());
    let mut forecast_text = String::new();
    for (k, row) in rows.iter().enumerate() {
        steps.push(infer::step_sample(
            &mut filter,
            row,
            input,
            &observed,
            || demo.sample_at(k),
        )?);
        if forecast_at == Some(k) {
            forecast_text = forecast_csv(
                &filter,
                meta,
                steps.last().map_or(0.0, |s| s.output.phase.to_f64()),
                rows.len() - k - 1,
            );
        }
    }
    // A median NIS far off: other units or columns, or a glitch the filter never recovered
    // from. Only some samples far off: glitches the update took in full.
    let glitches = infer::implausible_samples(&steps, &rows);
    let from = |k: usize| demo.sample_at(k);
    let gate = match filter.params().gate {
        Some(g) => format!(
            "The model's `[filter] gate` of {} let it through: a lower one (e.g. 100) rejects \
             such samples",
            sci(g.to_f64())
        ),
        None => "Set `[filter] gate` (e.g. 100) to reject such samples".to_string(),
    };
    let mut warnings = match (
        infer::implausible_nis(&steps, &rows),
        glitches.split_first(),
    ) {
        (Some(median), first) => vec![format!(
            "{}: median NIS {median:.3e} per observed value, over {} times what the model's \
             noise allows{}: are the input's units or columns those of the training demos \
             ({})? (mm for m, degrees for radians, another marker) Or a glitch there that the \
             update took in full and the filter did not recover from. {gate}",
            input.display(),
            infer::IMPLAUSIBLE_NIS_PER_DOF,
            first.map_or(String::new(), |(&(k, _), _)| format!(
                ", from {} on",
                from(k)
            )),
            observed.join(", ")
        )],
        (None, Some((&(k, nis), rest))) => vec![format!(
            "{}: {}: NIS {} is over {} per observed value, far beyond what the model's noise \
             allows, and the update took it in full: a glitch?{} {gate}",
            input.display(),
            from(k),
            sci(nis),
            infer::IMPLAUSIBLE_NIS_PER_DOF,
            match rest.len() {
                0 => String::new(),
                n => format!(" ({} after it too)", count(n, "sample")),
            }
        )],
        (None, None) => Vec::new(),
    };
    if let Some(warning) = refused_warning(input, &steps, from, &observed) {
        // Refused on its own mean trajectory too: the model, not the input.
        let own = refusals_on_own_trajectory::<T>(file, model, rows.len())?;
        warnings.push(if own > 0 {
            let (head, _) = warning
                .split_once(": are the input's units")
                .unwrap_or((&warning, ""));
            format!(
                "{head}. The model refuses {own} of {} updates on its own mean trajectory too, \
                 so the cause is the model, not the input: an ill-conditioned fit (`ridge = 0`, \
                 or many wide basis functions) or demos alike in the observed columns; retrain \
                 with a `ridge` (e.g. 1e-6), fewer or narrower bases, or demos that differ",
                rows.len()
            )
        } else {
            warning
        });
    }
    warnings.extend(empty_columns_warning(input, &rows, &observed));
    warnings.extend(gated_warning(input, &steps, filter.params().gate));
    // Unless a warning above explains it (a glitch or other units can send the phase to its
    // end; with no observed value it runs open loop).
    if warnings.is_empty() {
        warnings.extend(early_end_warning(
            input,
            &steps,
            from,
            filter.params().phase_velocity_min.to_f64(),
        ));
    }
    let task_cols = meta.columns_of(&layout, Role::Task);
    let joint_cols = meta.columns_of(&layout, Role::Joint);
    let mut buf = Vec::new();
    infer::write_outputs(&mut buf, &shape, &steps, &task_cols, &joint_cols)
        .map_err(crate::error::io(input))?;
    if let Some(path) = outputs.recording {
        let bytes: Vec<u8> = rows
            .iter()
            .flatten()
            .flat_map(|&v| (v as f32).to_le_bytes())
            .collect();
        write_atomic(path, &bytes)?;
    }
    match out {
        Some(path) => {
            write_atomic(path, &buf)?;
            if forecast_at.is_some() {
                write_atomic(&forecast_path(path), forecast_text.as_bytes())?;
            }
        }
        None => {
            stdout
                .write_all(&buf)
                .map_err(crate::error::io("<stdout>"))?;
            stdout
                .write_all(forecast_text.as_bytes())
                .map_err(crate::error::io("<stdout>"))?;
        }
    }
    Ok(warnings)
}

/// `tandem infer`'s word on a gate that rejected most of the samples it tested: the filter
/// then runs mostly open loop, on its prior alone.
fn gated_warning<T: Real>(
    input: &Path,
    steps: &[infer::Step<T>],
    gate: Option<T>,
) -> Option<String> {
    let gate = gate?;
    let tested = steps.iter().filter(|s| s.status.tested()).count();
    let outliers = steps
        .iter()
        .filter(|s| {
            matches!(
                s.status,
                infer::SampleStatus::Filter(tandem_core::Status::Outlier)
            )
        })
        .count();
    (2 * outliers > tested).then(|| {
        format!(
            "{}: the gate rejected {outliers} of {} as outliers ({:.0} %), so the filter ran \
             mostly on its prior: the model's `[filter] gate` of {} is below the NIS the input's \
             samples reach (a sample's NIS is about its count of observed values when the model \
             fits); raise it (e.g. 100), or check the input's units and columns",
            input.display(),
            count(tested, "sample"),
            100.0 * outliers as f64 / tested as f64,
            sci(gate.to_f64())
        )
    })
}

/// `tandem infer`'s word on the samples whose update the filter refused (collapsed, rejected,
/// overflow), if any: how many of each and why, and from which sample on. They are predicted
/// over as missing ones, so the outputs still stand, but a run of them is a model that has
/// stopped listening.
fn refused_warning<T: Real>(
    input: &Path,
    steps: &[infer::Step<T>],
    at: impl Fn(usize) -> String,
    observed: &[String],
) -> Option<String> {
    use tandem_core::Error as Refusal;
    let refused = |s: &&infer::Step<T>| matches!(s.status, infer::SampleStatus::Refused(_));
    let first = steps.iter().position(|s| refused(&s))?;
    // Each refusal in the words of the `status` column (`SampleStatus::label`), and why.
    let why = [
        (
            Refusal::Collapsed,
            "every member predicted the same observation, so the ensemble has no spread left",
        ),
        (
            Refusal::NotPositiveDefinite,
            "the innovation covariance was not positive definite",
        ),
        (
            Refusal::Overflow,
            "the update would have taken the state beyond the model's range",
        ),
    ]
    .map(|(error, why)| {
        let label = infer::SampleStatus::Refused(error).label();
        let n = steps.iter().filter(|s| s.status.label() == label).count();
        (n > 0).then(|| format!("{n} {label}: {why}"))
    })
    .into_iter()
    .flatten()
    .collect::<Vec<_>>()
    .join("; ");
    Some(format!(
        "{}: the filter refused the update of {} of {} ({why}), from {} on, and predicted \
         over them as over missing ones: are the input's units or columns those of the \
         training demos ({})? (mm for m, degrees for radians, another marker)",
        input.display(),
        steps.iter().filter(refused).count(),
        count(steps.len(), "sample"),
        at(first),
        observed.join(", ")
    ))
}

/// The observed spaces' trajectory at the ensemble mean of `filter`'s model, over `t` samples
/// evenly spaced in phase: the observations a model fits best.
fn own_trajectory<T: Real>(filter: &HostFilter<T>, t: usize) -> Vec<Vec<f64>> {
    let phases: Vec<f64> = (0..t).map(|k| crate::train::phase_of(k, t)).collect();
    let mut rows = vec![Vec::new(); t];
    for (g, s) in filter.layout().spaces.iter().enumerate() {
        if s.role == Role::Observed {
            for (row, v) in rows.iter_mut().zip(infer::forecast(filter, g, &phases)) {
                row.extend(v);
            }
        }
    }
    rows
}

/// How many of `t` updates a fresh filter of `file` refuses on its model's own mean trajectory
/// ([`own_trajectory`]): more than none, and the refusals of an input are the model's doing.
fn refusals_on_own_trajectory<T: Real>(file: &ModelFile, model: &Path, t: usize) -> Result<usize> {
    let mut filter: HostFilter<T> = file.filter(model)?;
    let rows = own_trajectory(&filter, t);
    Ok(rows
        .iter()
        .filter(|row| {
            matches!(
                infer::step_row(&mut filter, row),
                Err(tandem_core::Error::Collapsed
                    | tandem_core::Error::NotPositiveDefinite
                    | tandem_core::Error::Overflow)
            )
        })
        .count())
}

/// `tandem infer`'s word on observed columns empty in every row (a sensor that never reported,
/// or the wrong file): with all of them, every output is the prior played open loop; with
/// some, every update used the others only. Either way the run exits 0 with outputs that look
/// like any other's.
fn empty_columns_warning(input: &Path, rows: &[Vec<f64>], observed: &[String]) -> Option<String> {
    let empty: Vec<&str> = observed
        .iter()
        .enumerate()
        .filter(|&(d, _)| rows.iter().all(|r| r.get(d).is_none_or(|v| v.is_nan())))
        .map(|(_, c)| c.as_str())
        .collect();
    if empty.is_empty() {
        return None;
    }
    let rows_text = count(rows.len(), "row");
    Some(if empty.len() == observed.len() {
        format!(
            "{}: no sample has an observed value ({} empty in all {rows_text}): every output is \
             the model's prior, played open loop, not a response to the input",
            input.display(),
            observed.join(", ")
        )
    } else {
        format!(
            "{}: observed {} {} empty in all {rows_text}: every update used only the others \
             ({})",
            input.display(),
            crate::error::plural(empty.len(), "column"),
            empty
                .iter()
                .map(|c| format!("`{c}`"))
                .collect::<Vec<_>>()
                .join(", ")
                + if empty.len() == 1 { " is" } else { " are" },
            observed
                .iter()
                .filter(|c| !empty.contains(&c.as_str()))
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// The phase past which an interaction counts as at its end, for [`early_end_warning`].
const END_PHASE: f64 = 0.995;
/// The share of an input's rows that may follow the phase's reaching its end unremarked.
const AFTER_END: f64 = 0.2;

/// `tandem infer`'s word on an input whose phase reached the end of the motion with more than
/// a fifth of its rows still to come: an input slower than the model's slowest phase velocity
/// (`vmin` per sample) is followed as far as that allows, and then sits at the end (a demo at a
/// tenth of the training pace had reached phase 1 at 40 % of its rows without a word).
fn early_end_warning<T: Real>(
    input: &Path,
    steps: &[infer::Step<T>],
    at: impl Fn(usize) -> String,
    vmin: f64,
) -> Option<String> {
    let end = steps
        .iter()
        .position(|s| s.output.phase.to_f64() >= END_PHASE)?;
    let after = steps.len() - 1 - end;
    if (after as f64) <= AFTER_END * steps.len() as f64 {
        return None;
    }
    let slowest = if vmin > 0.0 {
        format!(
            " (at its slowest phase velocity, {} per sample, a motion takes about {} samples)",
            sci(vmin),
            (1.0 / vmin).round()
        )
    } else {
        String::new()
    };
    Some(format!(
        "{}: the phase reached the end of the motion at {}, with {} of {} after it: the input \
         runs slower than the model follows{slowest}, or goes on past the motion's end. Another \
         sample rate? (`filter.phase_velocity_min` sets the slowest pace)",
        input.display(),
        at(end),
        count(after, "row"),
        steps.len()
    ))
}

/// Where `tandem infer --out OUT --forecast K` writes the forecast: OUT with its extension
/// replaced by `.forecast.csv` (`pred.csv` gives `pred.forecast.csv`).
pub fn forecast_path(out: &Path) -> PathBuf {
    out.with_extension("forecast.csv")
}

/// The observed columns of the input of `tandem infer`: a CSV's by its header (other columns
/// are not read); a `.npy`'s by the column names the model was trained with, or, for a model
/// that keeps none, as an array of its observed columns.
fn read_input(input: &Path, model: &Path, meta: &Metadata, observed: &[String]) -> Result<Demo> {
    let npy = if meta.npy_columns.is_empty() {
        NpyColumns::Observed {
            model,
            names: observed,
        }
    } else {
        NpyColumns::Model {
            model,
            names: &meta.npy_columns,
        }
    };
    read_demo(input, npy, Cells::MayBeEmpty, observed)
}

/// The forecast of every non-observed space from `phase` to 1 over `count` samples (one at
/// least; a single one at `phase`: [`infer::remaining_phases`]), as CSV.
fn forecast_csv<T: Real>(
    filter: &HostFilter<T>,
    meta: &Metadata,
    phase: f64,
    count: usize,
) -> String {
    let phases = infer::remaining_phases(phase, count.max(1));
    let layout = filter.layout();
    let mut columns = vec!["phase".to_string()];
    let mut series = Vec::new();
    for (g, (space, names)) in layout.spaces.iter().zip(&meta.spaces).enumerate() {
        if space.role == Role::Observed {
            continue;
        }
        columns.extend(names.columns.iter().map(|c| format!("forecast_{c}")));
        series.push(infer::forecast(filter, g, &phases));
    }
    let mut s = crate::io::csv_header(&columns) + "\n";
    for (i, p) in phases.iter().enumerate() {
        let mut row = vec![p.to_string()];
        for space in &series {
            row.extend(space[i].iter().map(f64::to_string));
        }
        s += &(row.join(",") + "\n");
    }
    s
}

/// `tandem inspect`: the dimensions, spaces and board memory of a model file.
///
/// # Errors
/// Any reading or model error.
pub fn inspect(model: &Path) -> Result<String> {
    let file = ModelFile::read(model)?;
    if file.header.scalar == 8 {
        inspect_in::<f64>(&file, model)
    } else {
        inspect_in::<f32>(&file, model)
    }
}

fn inspect_in<T: Real>(file: &ModelFile, model: &Path) -> Result<String> {
    let filter: HostFilter<T> = file.filter(model)?;
    let p = filter.params();
    let h = &file.header;
    let (n, e, m) = (h.n as usize, h.e as usize, h.m as usize);
    let meta = file.metadata.as_ref();
    let mut s = String::new();
    let name = meta.map_or("(unnamed)".to_string(), |m| m.name.clone());
    let _ = writeln!(s, "model        {name} ({})", model.display());
    let _ = writeln!(
        s,
        "format       version {}, scalar f{}, {} bytes",
        h.version,
        h.scalar * 8,
        file.bytes.len()
    );
    let _ = writeln!(s, "sizes        N = {n}, E = {e}, M = {m}");
    let rate = file.rate_hz;
    let _ = writeln!(
        s,
        "rate         {}",
        rate.map_or(
            "not stored (the file does not say it and has no metadata)".to_string(),
            |r| format!("{} Hz", crate::error::compact(r))
        )
    );
    if let Some(meta) = meta.filter(|m| !m.npy_columns.is_empty()) {
        let _ = writeln!(s, "npy columns  {}", meta.npy_columns.join(", "));
    }
    // The space table: each column as wide as its widest entry.
    let rows: Vec<[String; 4]> = p
        .layout
        .spaces
        .iter()
        .enumerate()
        .map(|(g, space)| {
            let names = meta.and_then(|m| m.spaces.get(g));
            [
                // Counted from 1, as the config's errors count spaces.
                names.map_or(format!("space {}", g + 1), |n| n.name.clone()),
                role_key(space.role).to_string(),
                format!(
                    "{} × {} basis (width {}, centres {}..{}{})",
                    count(usize::from(space.dofs), "dof"),
                    space.basis.count,
                    shortest(space.basis.width),
                    shortest(space.basis.start),
                    shortest(space.basis.end),
                    if space.basis.normalized {
                        ", normalised"
                    } else {
                        ""
                    }
                ),
                names.map_or(String::new(), |n| format!("[{}]", n.columns.join(", "))),
            ]
        })
        .collect();
    let width = |i: usize| rows.iter().map(|r| r[i].chars().count()).max().unwrap_or(0);
    let (w0, w1, w2) = (width(0), width(1), width(2));
    for [label, role, shape, cols] in &rows {
        let line = format!("space        {label:<w0$}  {role:<w1$}  {shape:<w2$}  {cols}");
        let _ = writeln!(s, "{}", line.trim_end());
    }
    match p.layout.lmo_shape() {
        Some((rows, cols, o)) => {
            let _ = writeln!(
                s,
                "lmo          {rows}×{cols}, order {o} ({} state entries)",
                p.layout.lmo_len()
            );
        }
        None => {
            let _ = writeln!(s, "lmo          none");
        }
    }
    let r: Vec<String> = p
        .measurement_variance
        .iter()
        .map(|v| sci(v.to_f64()))
        .collect();
    let _ = writeln!(
        s,
        "noise        R = [{}] (measurement variance per observed dof)",
        r.join(", ")
    );
    let _ = writeln!(
        s,
        "process sd   phase {}, phase velocity {}, lmo {} (per sample)",
        sci(p.noise.phase.to_f64()),
        sci(p.noise.phase_velocity.to_f64()),
        sci(p.noise.lmo.to_f64())
    );
    let _ = writeln!(
        s,
        "phase vel    {} ..= {} per sample",
        sci(p.phase_velocity_min.to_f64()),
        sci(p.phase_velocity_max.to_f64())
    );
    // Off, every finite sample is taken in full: one tracker glitch moves the command (a frame
    // 1000 m off had sent a ur5 joint to 37.6 rad).
    let _ = writeln!(
        s,
        "gate         {}",
        p.gate.map_or(
            "off (every finite sample is taken in full, a tracker glitch too: for a robot, train \
             with `[filter] gate`, e.g. 100)"
                .into(),
            shortest
        )
    );
    let _ = writeln!(s, "fusion       {}", fusion_key(p.fusion));
    let _ = writeln!(
        s,
        "relaxation   {}",
        p.relaxation.map_or("off".into(), |a| format!(
            "{a} (each update keeps this share of the members' deviations from their mean as \
             they were before it, the rest as the EnKF's update makes them)",
            a = shortest(a)
        ))
    );
    let _ = writeln!(s, "seed         {}", p.seed);
    let _ = writeln!(
        s,
        "not kept     ridge, lmo.ridge, measurement_scale, measurement_floor, dataset: training \
         only (what they made is in the ensemble and R)"
    );
    let needs = crate::board::Needs {
        scalar_bytes: T::BYTES,
        n,
        e,
        m,
        joints: p
            .layout
            .joint()
            .and_then(|g| p.layout.spaces.get(g))
            .map(|s| usize::from(s.dofs)),
        rate_hz: rate,
        full_fusion: p.fusion == tandem_core::Fusion::Full,
    };
    match crate::board::verdict(&needs) {
        Ok(line) => {
            let _ = writeln!(s, "board image  {line}");
        }
        Err((line, changes)) => {
            let _ = writeln!(s, "board image  {line}");
            for change in changes {
                let _ = writeln!(s, "             - {change}");
            }
        }
    }
    let _ = writeln!(
        s,
        "board flash  {} bytes for the model file",
        file.bytes.len()
    );
    Ok(s)
}

/// `v` as the shortest text that reads back to it in its own scalar (`0.01` for an f32 `0.01`,
/// not the f64 `0.009999999776482582` it widens to), in exponent form when large or small
/// (`1e300`, not its 301 digits: [`crate::error::compact`]).
fn shortest<T: Real>(v: T) -> String {
    if T::BYTES == 4 {
        crate::error::compact(v.to_f64() as f32)
    } else {
        crate::error::compact(v.to_f64())
    }
}

/// `tandem eval`: the split from folders (or a generated built-in dataset, `seed` its
/// generator's), evaluated at the config's filter seed; with `filter_seeds` ≥ 2 the same
/// evaluation again at the `filter_seeds − 1` filter seeds after the config's (its seed plus
/// 1, 2, …; the data the same), for [`crate::eval::Evaluation::filter_seeds`]. The figures are
/// those at the config's seed.
///
/// # Errors
/// Reading, training or usage errors.
pub fn eval(
    config: &Config,
    train_dir: Option<&Path>,
    test_dir: Option<&Path>,
    forecast: bool,
    seed: u64,
    filter_seeds: u32,
) -> Result<crate::eval::Evaluation> {
    let (name, train, test) = eval_data(config, train_dir, test_dir, seed)?;
    let runs = u64::from(filter_seeds.max(1));
    let bar = progress(8 * runs, "methods");
    let progress_fn = |m: &str| {
        bar.set_message(m.to_string());
        bar.inc(1);
    };
    let result = (|| {
        let mut eval = crate::eval::evaluate(config, &name, &train, &test, forecast, &progress_fn)?;
        if runs > 1 {
            let mut others = Vec::new();
            for i in 1..runs {
                let mut c = config.clone();
                c.seed = config.seed.wrapping_add(i);
                let e = crate::eval::evaluate(&c, &name, &train, &test, forecast, &progress_fn)?;
                others.push((c.seed, e));
            }
            let mut all = vec![(config.seed, &eval)];
            all.extend(others.iter().map(|(s, e)| (*s, e)));
            let spread = crate::eval::SeedSpread::of(&all);
            eval.filter_seeds = Some(spread);
        }
        Ok(eval)
    })();
    bar.finish_and_clear();
    result
}

/// The train and test demos of `tandem eval` and the dataset's name.
fn eval_data(
    config: &Config,
    train_dir: Option<&Path>,
    test_dir: Option<&Path>,
    seed: u64,
) -> Result<(String, Vec<crate::Demo>, Vec<crate::Demo>)> {
    let columns = config.all_columns();
    let read = |dir: &Path| read_folder(dir, &config.npy_columns, &columns);
    let (name, train, test) = match (train_dir, test_dir) {
        (Some(tr), Some(te)) => {
            // One folder for both: in-sample scores, which had been printed as any others.
            if let (Ok(a), Ok(b)) = (std::fs::canonicalize(tr), std::fs::canonicalize(te)) {
                if a == b {
                    return Err(Error::Usage(format!(
                        "--train {} and --test {} are one folder: the scores would be those of \
                         the training demos, not of held-out ones; give another --test, or \
                         --train alone (every 5th demo is then held out)",
                        tr.display(),
                        te.display()
                    )));
                }
            }
            let test = read(te)?;
            crate::eval::require_samples(&test)?;
            (
                format!("{}, tested on {}", tr.display(), te.display()),
                read(tr)?,
                test,
            )
        }
        (Some(tr), None) => {
            let all = read(tr)?;
            if all.len() < 5 {
                return Err(Error::TooFewToSplit {
                    path: tr.to_path_buf(),
                    found: all.len(),
                });
            }
            crate::eval::require_samples(&all)?;
            let (test, train): (Vec<_>, Vec<_>) =
                all.into_iter().enumerate().partition(|(i, _)| i % 5 == 4);
            let strip =
                |v: Vec<(usize, crate::Demo)>| v.into_iter().map(|(_, d)| d).collect::<Vec<_>>();
            (
                format!("{} (every 5th held out)", tr.display()),
                strip(train),
                strip(test),
            )
        }
        (None, Some(_)) => return Err(Error::Usage("--test needs --train".into())),
        (None, None) => {
            let name = config.dataset.as_deref().ok_or_else(|| {
                Error::Usage(format!(
                    "config `{}` names no built-in dataset: give --train (and --test)",
                    config.name
                ))
            })?;
            let data =
                crate::datasets::generate(name, seed).map_err(|e| Error::Usage(e.to_string()))?;
            (
                format!("{name} (generated, seed {seed})"),
                data.train,
                data.test,
            )
        }
    };
    Ok((name, train, test))
}

/// A file a command reads, and what it is to the command (`the input demo`): an output path
/// must not be it ([`refuse_input`]).
struct Input {
    path: PathBuf,
    is: String,
}

impl Input {
    fn new(path: &Path, is: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            is: is.into(),
        }
    }

    /// The config file `path` names, if it is one: [`Config::load`] reads a file before it
    /// looks for a built-in config of that name.
    fn config(path: &Path) -> Option<Self> {
        path.is_file().then(|| Self::new(path, "the config file"))
    }

    /// The demos of folder `dir`, given with `flag`: the files [`read_folder`] reads. None when
    /// the folder cannot be listed, which reading it reports.
    fn demos(dir: &Path, flag: &str) -> Vec<Self> {
        let is = format!("a demo in the {flag} folder {}", dir.display());
        demo_files(dir)
            .unwrap_or_default()
            .into_iter()
            .map(|path| Self {
                path,
                is: is.clone(),
            })
            .collect()
    }
}

/// Refuses output `path`, given as `given` (`--out`, `the forecast file of --out a.csv`), when
/// it is one of the command's `inputs`, by identity ([`same_file`]: `./x.csv`, a link), not
/// spelling; `remedy` says what to give instead (`file`, `--out`). A path not there yet is
/// none of them.
///
/// # Errors
/// [`Error::Output`]: `x.csv: --out is the input demo; give another file`.
fn refuse_input(path: &Path, given: &str, remedy: &str, inputs: &[Input]) -> Result<()> {
    match inputs.iter().find(|input| same_file(path, &input.path)) {
        Some(input) => Err(Error::Output {
            path: path.to_path_buf(),
            message: format!("{given} is {}; give another {remedy}", input.is),
        }),
        None => Ok(()),
    }
}

/// Checks `tandem eval`'s output paths before the evaluation, so that an unusable one is found
/// in a moment, not after the whole run: `--json` must be a file (or not there yet) in a folder
/// that exists and takes files ([`check_out_file`]), `--report` a folder that takes files (or
/// not there yet: [`crate::report::check_dir`]), and neither `--json` nor a file the report
/// writes may be the config file or a demo of `--train` or `--test`.
///
/// # Errors
/// [`Error::Output`] naming the path and what is wrong with it.
pub fn check_eval_outputs(
    config: &Path,
    train: Option<&Path>,
    test: Option<&Path>,
    json: Option<&Path>,
    report: Option<&Path>,
) -> Result<()> {
    let mut inputs: Vec<Input> = Input::config(config).into_iter().collect();
    for (dir, flag) in [(train, "--train"), (test, "--test")] {
        inputs.extend(dir.map_or_else(Vec::new, |dir| Input::demos(dir, flag)));
    }
    if let Some(path) = json {
        refuse_input(path, "--json", "file", &inputs)?;
        // In the report's folder, not there yet: the report creates it (checked below) and
        // the JSON is written after the report.
        let in_new_report =
            report.is_some_and(|dir| !dir.exists() && path.parent().is_some_and(|p| p == dir));
        if !in_new_report {
            check_out_file(path, "the JSON figures")?;
        }
    }
    if let Some(dir) = report {
        let given = format!("the report file of --report {}", dir.display());
        for name in crate::report::FILES {
            refuse_input(&dir.join(name), &given, "--report", &inputs)?;
        }
        crate::report::check_dir(dir)?;
        if let Some(path) = json {
            refuse_report_file(path, dir)?;
        }
    }
    Ok(())
}

/// `--json` naming a file the report writes (or removes as stale) in `dir`: the report would
/// overwrite or delete it. Neither need exist yet; a `--json` whose folder is not `dir` passes.
fn refuse_report_file(json: &Path, dir: &Path) -> Result<()> {
    let Some(name) = json.file_name().and_then(|n| n.to_str()) else {
        return Ok(());
    };
    let parent = match json.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let same_folder = match (std::fs::canonicalize(parent), std::fs::canonicalize(dir)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same_folder && crate::report::FILES.contains(&name) {
        return Err(Error::Output {
            path: json.to_path_buf(),
            message: format!(
                "--json is the report's {name} (--report {}); give another file",
                dir.display()
            ),
        });
    }
    Ok(())
}

/// Checks `tandem train`'s `--out` before training, as [`check_eval_outputs`] does eval's: a
/// file (or not there yet) in a folder that exists and takes files, and not the config file
/// or a demo of the `--demos` folder.
///
/// # Errors
/// [`Error::Output`] naming the path and what is wrong with it.
pub fn check_train_outputs(config: &Path, demos: &Path, out: &Path) -> Result<()> {
    train_outputs(Some(config), demos, out)
}

/// [`check_train_outputs`], the config file when it is known.
fn train_outputs(config: Option<&Path>, demos: &Path, out: &Path) -> Result<()> {
    let mut inputs: Vec<Input> = config.and_then(Input::config).into_iter().collect();
    inputs.extend(Input::demos(demos, "--demos"));
    refuse_input(out, "--out", "file", &inputs)?;
    // A model named like a demo is read as one by the next training on its folder.
    if crate::io::is_demo_file(out) {
        return Err(Error::Output {
            path: out.to_path_buf(),
            message: "--out names a demo file (*.csv, *.npy), not a model file: a demo folder \
                      holding it would fail to train; name the model *.tdm"
                .into(),
        });
    }
    check_out_file(out, "the model")
}

/// Checks `tandem bench`'s `--json` before the benchmark, as [`check_eval_outputs`] does: not
/// the model or config file either.
///
/// # Errors
/// [`Error::Output`] naming the path and what is wrong with it.
pub fn check_bench_outputs(
    model: Option<&Path>,
    config: Option<&Path>,
    json: Option<&Path>,
) -> Result<()> {
    let Some(path) = json else {
        return Ok(());
    };
    let mut inputs: Vec<Input> = config.and_then(Input::config).into_iter().collect();
    inputs.extend(model.map(|m| Input::new(m, "the model file")));
    refuse_input(path, "--json", "file", &inputs)?;
    check_out_file(path, "the JSON figures")
}

/// `tandem dataset`: generate a built-in dataset and write it as CSV into `dir`; returns the
/// line to print. `dir`'s train and test folders may hold this dataset's demos from an earlier
/// run (rewritten) and files that are not demos (kept), but no other demo files
/// ([`crate::datasets::check_out`]); that is checked before generating.
///
/// # Errors
/// [`Error::Usage`] for an unknown dataset, [`Error::Output`] for a folder that cannot take
/// it, [`Error::Io`].
pub fn dataset(name: &str, dir: &Path, seed: u64) -> Result<String> {
    crate::datasets::check_out(name, dir)?;
    let data = crate::datasets::generate(name, seed).map_err(|e| Error::Usage(e.to_string()))?;
    crate::datasets::write_csv(&data, dir)?;
    Ok(format!(
        "{}: {} train + {} test demos in {}",
        name,
        data.train.len(),
        data.test.len(),
        dir.display()
    ))
}

/// How many demos `tandem demo` generates: three quarters train and the rest are held out, and
/// training needs two demos to spread an ensemble (one collapses it); beyond 1000 the run
/// takes hours.
pub const DEMO_SIZES: std::ops::RangeInclusive<u64> = 3..=1000;

/// `tandem demo`: generate the UR5 dataset, evaluate, replay a held-out demo through the
/// firmware loop, print the table, write the report.
///
/// # Errors
/// [`Error::Usage`] for a `demos` outside [`DEMO_SIZES`]; [`Error::Output`] for a `dir` that
/// cannot take the report ([`crate::report::check_dir`]), before any work; any step's error.
pub fn demo(dir: &Path, demos: usize) -> Result<String> {
    if !DEMO_SIZES.contains(&(demos as u64)) {
        return Err(Error::Usage(format!(
            "--demos {demos}: need {} to {}",
            DEMO_SIZES.start(),
            DEMO_SIZES.end()
        )));
    }
    crate::report::check_dir(dir)?;
    let config = Config::built_in("ur5")?;
    let data = crate::datasets::generate_sized("ur5", crate::datasets::DEFAULT_SEED, demos)
        .map_err(|e| Error::Usage(e.to_string()))?;
    // Named as `tandem eval --config ur5` names it, the generator's seed included.
    let dataset = format!("ur5 (generated, seed {})", crate::datasets::DEFAULT_SEED);
    let eval = crate::eval::evaluate(&config, &dataset, &data.train, &data.test, false, &|_| {})?;
    let mut s = crate::eval::table(&eval);
    let replay = crate::firmware::replay_report(&config, &data.train, &data.test)?;
    s.push_str(&replay);
    let path = crate::report::write(&eval, dir, &replay)?;
    let _ = writeln!(s, "report: {}", path.display());
    Ok(s)
}

/// What `tandem bench` measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchFigures {
    /// State length N.
    pub n: usize,
    /// Ensemble size E.
    pub e: usize,
    /// Observed dofs M.
    pub m: usize,
    /// Scalar type.
    pub scalar: String,
    /// Median time of one step (predict + update + fused command), µs.
    pub step_us: f64,
    /// 90th percentile, µs.
    pub step_us_p90: f64,
    /// Steps timed.
    pub steps: usize,
    /// The sample period at the model's rate, µs, and the share of it one step takes.
    pub budget_share: f64,
    /// With `--ekf`: the median step of the project's EKF (f64) on the same model and
    /// observations, µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_step_us: Option<f64>,
    /// `ekf_step_us / step_us`: the two medians were taken one after the other, so a drift of
    /// the machine's speed between them moves it (5.1× to 10.9× at `iiwa` on one machine in one
    /// session).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_ratio: Option<f64>,
    /// With `--ekf`: the EKF's time over the EnKF's, paired: the median over
    /// [`PAIRED_ROUNDS`] rounds of the ratio of the two medians, each round timing one pass of
    /// both over the same observations in turn (which goes first alternates; a pass is the
    /// 400 observations, or the first `steps` when fewer). The steadier figure where the
    /// machine's speed drifts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ekf_ratio_paired: Option<f64>,
}

/// Rounds of `tandem bench --ekf`'s paired ratio ([`BenchFigures::ekf_ratio_paired`]).
pub const PAIRED_ROUNDS: usize = 21;

/// How much faster the EnKF step is at `ratio` = EKF time / EnKF time: `7.1x faster`, or
/// `2.2x slower` below 1 (a ratio of 0.45 had read "0.5x faster").
pub fn speedup(ratio: f64) -> String {
    if ratio >= 1.0 || !(ratio > 0.0) {
        format!("{ratio:.1}x faster")
    } else {
        format!("{:.1}x slower", 1.0 / ratio)
    }
}

/// The most steps `tandem bench` times: their times are kept (8 bytes a step) for the median,
/// and 10 million steps of the `iiwa` size take minutes.
pub const MAX_BENCH_STEPS: u64 = 10_000_000;

/// `tandem bench`: times the step of a model file (or of a config's model trained on its
/// built-in dataset) on observations drawn from the model's own mean trajectory; with
/// `ekf_steps` (a config only: the EKF needs the training covariance, which a model file does
/// not keep), also the project's EKF on the same model and observations.
///
/// # Errors
/// Reading, training or usage errors; [`Error::Usage`] for `steps` (or `ekf_steps`) of 0 or
/// above [`MAX_BENCH_STEPS`].
pub fn bench(
    model: Option<&Path>,
    config: Option<&Config>,
    steps: usize,
    ekf_steps: Option<usize>,
) -> Result<BenchFigures> {
    for n in std::iter::once(steps).chain(ekf_steps) {
        if n == 0 || n as u64 > MAX_BENCH_STEPS {
            return Err(Error::Usage(format!(
                "--steps {n}: need 1 to {MAX_BENCH_STEPS}"
            )));
        }
    }
    if ekf_steps.is_some() && model.is_some() {
        return Err(Error::Usage(
            "--ekf needs --config: a model file does not keep the training covariance the EKF starts from".into(),
        ));
    }
    let mut trained = None;
    let (bytes, rate) = match (model, config) {
        (Some(path), _) => {
            let file = ModelFile::read(path)?;
            let rate = file.rate_hz.unwrap_or(120.0);
            (file.bytes, rate)
        }
        (None, Some(config)) => {
            let name = config.dataset.as_deref().ok_or_else(|| {
                Error::Usage("the config names no built-in dataset: give --model".into())
            })?;
            let data = crate::datasets::generate(name, crate::datasets::DEFAULT_SEED)
                .map_err(|e| Error::Usage(e.to_string()))?;
            let model = crate::train::train(&data.train, config)?;
            let bytes = model.file_bytes()?;
            trained = Some(model);
            (bytes, config.rate_hz)
        }
        (None, None) => return Err(Error::Usage("give --model or --config".into())),
    };
    let file = ModelFile::from_bytes(bytes, Path::new("<bench>"))?;
    let ekf = trained.as_ref().zip(ekf_steps);
    if file.header.scalar == 8 {
        bench_in::<f64>(&file, steps, rate, ekf)
    } else {
        bench_in::<f32>(&file, steps, rate, ekf)
    }
}

/// The filter's figures; with `ekf` (a model and a step count), also the EKF of that model
/// on the same observations (in f64, exactly), alone and paired with the filter.
fn bench_in<T: Real>(
    file: &ModelFile,
    steps: usize,
    rate: f64,
    ekf: Option<(&crate::Model, usize)>,
) -> Result<BenchFigures> {
    let path = Path::new("<bench>");
    let mut filter: HostFilter<T> = file.filter(path)?;
    // Observations: the ensemble-mean trajectory of the observed spaces over 400 samples.
    let rows: Vec<Vec<T>> = own_trajectory(&filter, 400)
        .into_iter()
        .map(|r| r.into_iter().map(T::from_f64).collect())
        .collect();
    let times = time_steps(
        steps,
        &rows,
        &mut filter,
        |filter| {
            *filter = file.filter(path)?;
            Ok(())
        },
        |filter, row| {
            std::hint::black_box(&filter.step(Some(row)));
        },
    )?;
    let step_us = percentile(&times, 50);
    let (mut ekf_step_us, mut ekf_ratio_paired) = (None, None);
    if let Some((model, ekf_steps)) = ekf {
        let wide: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| r.iter().map(|v| v.to_f64()).collect())
            .collect();
        let ekf_restart = |e: &mut crate::baselines::Ekf| {
            *e = crate::baselines::Ekf::new(model)?;
            Ok(())
        };
        let ekf_step = |e: &mut crate::baselines::Ekf, row: &Vec<f64>| {
            std::hint::black_box(e.step(Some(row)));
        };
        let mut e = crate::baselines::Ekf::new(model)?;
        let times = time_steps(ekf_steps, &wide, &mut e, ekf_restart, ekf_step)?;
        ekf_step_us = Some(percentile(&times, 50));
        // Paired: one pass of each over the rows from a fresh start (untimed), in turn, the
        // first alternating; the median of the rounds' ratios.
        // A pass is the rows, or `steps` of them when that is fewer: the rounds then take
        // about as long as the unpaired timing, not 21 passes of 400 steps whatever `steps`
        // asks for (E = 8000 at `--steps 2` had taken 50 s).
        let pass_len = steps.clamp(1, rows.len());
        let enkf_pass = || -> Result<f64> {
            let mut f: HostFilter<T> = file.filter(path)?;
            let t = time_steps(
                pass_len,
                &rows,
                &mut f,
                |_| Ok(()),
                |f, row| {
                    std::hint::black_box(&f.step(Some(row)));
                },
            )?;
            Ok(percentile(&t, 50))
        };
        let ekf_pass = || -> Result<f64> {
            let mut e = crate::baselines::Ekf::new(model)?;
            let t = time_steps(pass_len, &wide, &mut e, |_| Ok(()), ekf_step)?;
            Ok(percentile(&t, 50))
        };
        let mut ratios = Vec::with_capacity(PAIRED_ROUNDS);
        for round in 0..PAIRED_ROUNDS {
            let (enkf_us, ekf_us) = if round % 2 == 0 {
                let enkf_us = enkf_pass()?;
                (enkf_us, ekf_pass()?)
            } else {
                let ekf_us = ekf_pass()?;
                (enkf_pass()?, ekf_us)
            };
            ratios.push(ekf_us / enkf_us);
        }
        ratios.sort_by(f64::total_cmp);
        ekf_ratio_paired = Some(percentile(&ratios, 50));
    }
    let h = &file.header;
    let figures = BenchFigures {
        n: h.n as usize,
        e: h.e as usize,
        m: h.m as usize,
        scalar: format!("f{}", T::BYTES * 8),
        step_us,
        step_us_p90: percentile(&times, 90),
        steps,
        budget_share: step_us / (1e6 / rate),
        ekf_step_us,
        ekf_ratio: ekf_step_us.map(|us| us / step_us),
        ekf_ratio_paired,
    };
    Ok(figures)
}

/// Times `steps` calls of `step` on `rows` in turn, restarting the filter (untimed) after the
/// last row as the firmware does for a new interaction; the times in µs, sorted.
fn time_steps<F, R>(
    steps: usize,
    rows: &[R],
    filter: &mut F,
    mut restart: impl FnMut(&mut F) -> Result<()>,
    mut step: impl FnMut(&mut F, &R),
) -> Result<Vec<f64>> {
    let mut times = Vec::with_capacity(steps);
    let mut k = 0;
    for _ in 0..steps {
        if k == rows.len() {
            restart(filter)?;
            k = 0;
        }
        let Some(row) = rows.get(k) else {
            break;
        };
        let start = std::time::Instant::now();
        step(filter, row);
        times.push(crate::eval::micros(start.elapsed(), 1));
        k += 1;
    }
    times.sort_by(f64::total_cmp);
    Ok(times)
}

/// The `pct` percentile of sorted `times` (the upper middle for the median).
fn percentile(times: &[f64], pct: usize) -> f64 {
    times
        .get(times.len() * pct / 100)
        .copied()
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_source_is_the_file_when_there_is_one() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(config_source(Path::new("ur5")), "built-in ur5");
        let file = dir.path().join("ur5");
        std::fs::write(&file, "").unwrap();
        assert_eq!(config_source(&file), format!("file {}", file.display()));
        // A folder of that name does not hide the built-in (as `Config::load`).
        assert_eq!(
            config_source(dir.path()),
            format!("built-in {}", dir.path().display())
        );
    }

    #[test]
    fn an_observed_column_empty_in_every_row_is_named() {
        let cols = ["a", "b", "c"].map(String::from);
        let input = Path::new("in.csv");
        let rows = |f: fn(usize) -> [f64; 3]| (0..4).map(|k| f(k).to_vec()).collect::<Vec<_>>();
        let full = rows(|k| [k as f64, 1.0, 2.0]);
        assert_eq!(empty_columns_warning(input, &full, &cols), None);
        // Missing in some rows only: not this warning's.
        let some = rows(|k| [if k == 0 { f64::NAN } else { 1.0 }, 1.0, 2.0]);
        assert_eq!(empty_columns_warning(input, &some, &cols), None);
        let one = rows(|_| [1.0, f64::NAN, 2.0]);
        assert_eq!(
            empty_columns_warning(input, &one, &cols).unwrap(),
            "in.csv: observed column `b` is empty in all 4 rows: every update used only the \
             others (a, c)"
        );
        let two = rows(|_| [f64::NAN, f64::NAN, 2.0]);
        assert!(empty_columns_warning(input, &two, &cols)
            .unwrap()
            .contains("observed columns `a`, `b` are empty in all 4 rows"));
        let all = rows(|_| [f64::NAN; 3]);
        assert!(empty_columns_warning(input, &all, &cols)
            .unwrap()
            .starts_with("in.csv: no sample has an observed value (a, b, c empty in all 4 rows)"));
    }
}
