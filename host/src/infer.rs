//! Streaming a demo through a filter exactly as the board would, and forecasting the rest.

use crate::{error::sci, Demo, Error, HostFilter, Result};
use std::{io::Write, path::Path};
use tandem_core::{Output, Real, Role, Status};

/// The observed columns of `demo`, by name, as one row per sample (NaN where a cell is empty).
///
/// # Errors
/// [`Error::MissingColumn`].
pub fn observed_rows(demo: &Demo, columns: &[String], path: &Path) -> Result<Vec<Vec<f64>>> {
    let idx = columns
        .iter()
        .map(|c| {
            demo.column_index(c).ok_or_else(|| Error::MissingColumn {
                path: path.to_path_buf(),
                column: c.clone(),
                available: crate::io::listed(&demo.columns),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(demo
        .samples
        .iter()
        .map(|row| idx.iter().map(|&i| row[i]).collect())
        .collect())
}

/// One step on a row: full, partial (NaN cells missing) or missing (all NaN).
///
/// # Errors
/// The filter's error.
pub fn step_row<T: Real>(
    filter: &mut HostFilter<T>,
    row: &[f64],
) -> std::result::Result<Output<T>, tandem_core::Error> {
    let values: Vec<T> = row
        .iter()
        .map(|&v| if v.is_nan() { T::ZERO } else { T::from_f64(v) })
        .collect();
    let present: Vec<bool> = row.iter().map(|v| !v.is_nan()).collect();
    if present.iter().all(|&p| p) {
        filter.step(Some(&values))
    } else if present.iter().all(|&p| !p) {
        filter.step(None)
    } else {
        filter.step_partial(&values, &present)
    }
}

/// What became of one sample in `tandem infer`: the filter's own status, or why it refused the
/// update (the predict step stands and the outputs are its estimate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampleStatus {
    /// The step succeeded: accepted, partial, missing (no sample) or outlier (gated).
    Filter(Status),
    /// The update was refused: `Collapsed`, `NotPositiveDefinite` or `Overflow`.
    Refused(tandem_core::Error),
}

impl SampleStatus {
    /// The word in the `status` column: `accepted`, `partial`, `missing`, `outlier`;
    /// `collapsed` (every member predicts the same observation), `rejected` (the innovation
    /// covariance S is not positive definite), `overflow` (the update would overflow the state).
    pub fn label(&self) -> String {
        match self {
            Self::Filter(status) => format!("{status:?}").to_lowercase(),
            Self::Refused(tandem_core::Error::Collapsed) => "collapsed".into(),
            Self::Refused(tandem_core::Error::Overflow) => "overflow".into(),
            Self::Refused(_) => "rejected".into(),
        }
    }

    /// Whether the sample went through the innovation test, so that its NIS is a measurement:
    /// accepted, partial or outlier.
    pub fn tested(&self) -> bool {
        matches!(
            self,
            Self::Filter(Status::Accepted | Status::Partial | Status::Outlier)
        )
    }
}

/// One sample's outputs and what became of it.
#[derive(Clone, Copy, Debug)]
pub struct Step<T> {
    /// The filter's outputs after the sample (the predict-only estimate when refused, whose
    /// own status says `Missing`).
    pub output: Output<T>,
    /// What became of the sample.
    pub status: SampleStatus,
}

impl<T: Real> Step<T> {
    /// The `nis` cell: the normalised innovation squared of a sample that went through the
    /// innovation test (accepted, partial, outlier), empty when there was none (missing, or a
    /// refused update: collapsed, rejected, overflow), whose 0 would read as a perfect fit.
    pub fn nis_cell(&self) -> String {
        if self.status.tested() {
            fmt(self.output.nis)
        } else {
            String::new()
        }
    }
}

/// Streams every row through the filter. A step that fails numerically (S not positive
/// definite, collapse, overflow) still yields the predict-only estimate, with status
/// `Missing`; [`run_steps`] says which.
///
/// # Errors
/// As [`run_steps`].
pub fn run<T: Real>(
    filter: &mut HostFilter<T>,
    rows: &[Vec<f64>],
    path: &Path,
) -> Result<Vec<Output<T>>> {
    Ok(run_steps(filter, rows, path)?
        .into_iter()
        .map(|s| s.output)
        .collect())
}

/// Streams every row through the filter, as the firmware does: a step that fails numerically
/// yields the predict-only estimate, with the reason in its [`SampleStatus`].
///
/// # Errors
/// [`Error::Step`] for a sample the filter rejects as malformed (wrong length, not finite),
/// named `sample K` (from 1) of `path`; [`Error::Range`] for a number the model's scalar cannot
/// hold (1e39 in an f32 model).
pub fn run_steps<T: Real>(
    filter: &mut HostFilter<T>,
    rows: &[Vec<f64>],
    path: &Path,
) -> Result<Vec<Step<T>>> {
    rows.iter()
        .enumerate()
        .map(|(k, row)| step_sample(filter, row, path, &[], || format!("sample {}", k + 1)))
        .collect()
}

/// One sample through the filter, as the firmware takes it: a step that fails numerically
/// (S not positive definite, collapse, overflow) yields the predict-only estimate, with the
/// reason in its [`SampleStatus`].
///
/// # Errors
/// [`Error::Step`] for a sample the filter rejects as malformed (wrong length, not finite),
/// naming `path` and the sample's place `at()` (`row L` of a CSV file: [`Demo::sample_at`]);
/// [`Error::Range`] for a number the model's scalar cannot hold (1e39 in an f32 model), naming
/// its column from `columns` (the observed columns in order; by its dof when not there).
pub fn step_sample<T: Real>(
    filter: &mut HostFilter<T>,
    row: &[f64],
    path: &Path,
    columns: &[String],
    at: impl FnOnce() -> String,
) -> Result<Step<T>> {
    match step_row(filter, row) {
        Ok(output) => Ok(Step {
            output,
            status: SampleStatus::Filter(output.status),
        }),
        // A number in the file that is infinite in the model's scalar: say so, not "not finite".
        Err(tandem_core::Error::NonFinite { dof })
            if row.get(usize::from(dof)).is_some_and(|v| v.is_finite()) =>
        {
            let (scalar, largest) = if T::BYTES == 4 {
                ("f32", f64::from(f32::MAX))
            } else {
                ("f64", f64::MAX)
            };
            let value = sci(row[usize::from(dof)]);
            let what = match columns.get(usize::from(dof)) {
                Some(column) => format!("{}, column `{column}`: {value} is", at()),
                None => format!("{}: observed dof {dof} is {value},", at()),
            };
            Err(Error::Range {
                demo: path.display().to_string(),
                message: format!(
                    "{what} beyond what an {scalar} model takes (±{}); check the units, or for \
                     a glitch",
                    sci(largest)
                ),
            })
        }
        Err(
            source @ (tandem_core::Error::SampleLength { .. }
            | tandem_core::Error::NonFinite { .. }),
        ) => Err(Error::Step {
            path: path.to_path_buf(),
            at: at(),
            source,
        }),
        Err(e) => Ok(Step {
            output: filter.estimate(Status::Missing, T::ZERO),
            status: SampleStatus::Refused(e),
        }),
    }
}

/// How far beyond its dofs M the median normalised innovation squared may go before the input
/// looks wrong: a χ² with M dofs has mean M, and exceeds 1000·M with no plausible probability.
pub const IMPLAUSIBLE_NIS_PER_DOF: f64 = 1000.0;

/// The median over the updated samples (accepted, partial, outlier) of NIS per observed value
/// present, when it is above [`IMPLAUSIBLE_NIS_PER_DOF`]: the sign of an input in other units
/// or other columns than the training demos'.
pub fn implausible_nis<T: Real>(steps: &[Step<T>], rows: &[Vec<f64>]) -> Option<f64> {
    let mut per_dof: Vec<f64> = steps
        .iter()
        .zip(rows)
        .filter(|(s, _)| s.status.tested())
        .map(|(s, row)| nis_per_value(s, row))
        .collect();
    per_dof.sort_by(f64::total_cmp);
    let median = *per_dof.get(per_dof.len() / 2)?;
    (median > IMPLAUSIBLE_NIS_PER_DOF).then_some(median)
}

/// The samples the filter updated on (accepted or partial) whose NIS per observed value present
/// is above [`IMPLAUSIBLE_NIS_PER_DOF`], as (index, NIS): a glitch the update took in full,
/// which no median shows. (An update on a sample far enough off can leave the phase stuck for
/// the rest of the run: a 1e3 m spike in one row of a handover demo did.)
pub fn implausible_samples<T: Real>(steps: &[Step<T>], rows: &[Vec<f64>]) -> Vec<(usize, f64)> {
    steps
        .iter()
        .zip(rows)
        .enumerate()
        .filter(|(_, (s, _))| {
            matches!(
                s.status,
                SampleStatus::Filter(Status::Accepted | Status::Partial)
            )
        })
        .filter(|(_, (s, row))| nis_per_value(s, row) > IMPLAUSIBLE_NIS_PER_DOF)
        .map(|(k, (s, _))| (k, s.output.nis.to_f64()))
        .collect()
}

/// A step's NIS over the observed values its sample has (not NaN, at least one counted).
fn nis_per_value<T: Real>(step: &Step<T>, row: &[f64]) -> f64 {
    let present = row.iter().filter(|v| !v.is_nan()).count().max(1);
    step.output.nis.to_f64() / present as f64
}

/// The ensemble-mean trajectory of space `g` at the given phases: φ(p)ᵀ w̄.
pub fn forecast<T: Real>(filter: &HostFilter<T>, g: usize, phases: &[f64]) -> Vec<Vec<f64>> {
    let layout = filter.layout();
    let Some(space) = layout.spaces.get(g) else {
        return Vec::new();
    };
    let b = usize::from(space.basis.count);
    let dofs = usize::from(space.dofs);
    let e = filter.members_len() as f64;
    let mut mean_w = vec![0.0; dofs * b];
    for x in filter.members() {
        for d in 0..dofs {
            for (acc, w) in mean_w[d * b..(d + 1) * b]
                .iter_mut()
                .zip(layout.dof_weights(x, g, d))
            {
                *acc += w.to_f64() / e;
            }
        }
    }
    let basis = tandem_core::Basis {
        count: space.basis.count,
        width: space.basis.width.to_f64(),
        start: space.basis.start.to_f64(),
        end: space.basis.end.to_f64(),
        normalized: space.basis.normalized,
    };
    let mut phi = vec![0.0; b];
    phases
        .iter()
        .map(|&p| {
            basis.eval(p, &mut phi);
            (0..dofs)
                .map(|d| {
                    phi.iter()
                        .zip(&mean_w[d * b..(d + 1) * b])
                        .map(|(a, w)| a * w)
                        .sum()
                })
                .collect()
        })
        .collect()
}

/// `count` phases evenly from `from` to 1, as numpy's `linspace(from, 1, count)` (intprim's
/// forecast grid): a single phase is `from` itself.
pub fn remaining_phases(from: f64, count: usize) -> Vec<f64> {
    match count {
        0 => Vec::new(),
        1 => vec![from],
        _ => (0..count)
            .map(|i| from + (1.0 - from) * i as f64 / (count - 1) as f64)
            .collect(),
    }
}

/// Writes the outputs as CSV: one row per sample. The header comes from `shape`, any output of
/// the filter (its estimate before the first sample will do), so that it names every column
/// the rows hold whatever the input; a column without a name in `task_columns` or
/// `joint_columns` is numbered, and a name with a comma or a quote is quoted
/// ([`crate::io::csv_header`]).
///
/// # Errors
/// Any error of `w`.
pub fn write_outputs<T: Real, W: Write>(
    mut w: W,
    shape: &Output<T>,
    steps: &[Step<T>],
    task_columns: &[String],
    joint_columns: &[String],
) -> std::io::Result<()> {
    let mut header = vec![
        "sample".to_string(),
        "status".into(),
        "nis".into(),
        "phase".into(),
        "phase_var".into(),
        "phase_velocity".into(),
    ];
    let groups: [(&str, &[String]); 4] = [
        ("task", task_columns),
        ("joint", joint_columns),
        ("mapped", joint_columns),
        ("fused", joint_columns),
    ];
    let estimates = |o: &Output<T>| [o.task, o.joint, o.mapped, o.fused];
    for ((prefix, cols), est) in groups.iter().zip(estimates(shape)) {
        for d in 0..est.len() {
            let c = cols.get(d).cloned().unwrap_or_else(|| d.to_string());
            header.push(format!("{prefix}_{c}"));
            header.push(format!("{prefix}_{c}_var"));
        }
    }
    writeln!(w, "{}", crate::io::csv_header(&header))?;
    for (k, step) in steps.iter().enumerate() {
        let o = &step.output;
        let mut row = vec![
            k.to_string(),
            step.status.label(),
            step.nis_cell(),
            fmt(o.phase),
            fmt(o.phase_var),
            fmt(o.phase_velocity),
        ];
        for est in estimates(o) {
            for (m, v) in est.mean().iter().zip(est.var()) {
                row.push(fmt(*m));
                row.push(fmt(*v));
            }
        }
        writeln!(w, "{}", row.join(","))?;
    }
    Ok(())
}

fn fmt<T: Real>(v: T) -> String {
    format!("{}", v.to_f64())
}

/// The index of the first space with `role`.
pub fn space_of<T: Real>(filter: &HostFilter<T>, role: Role) -> Option<usize> {
    filter.layout().spaces.iter().position(|s| s.role == role)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{datasets, train, Config};

    #[test]
    fn remaining_phases_are_numpys_linspace_to_one() {
        // intprim forecasts on np.linspace(δ̂, 1, count): one sample is at δ̂ itself.
        assert_eq!(remaining_phases(0.25, 0), Vec::<f64>::new());
        assert_eq!(remaining_phases(0.25, 1), vec![0.25]);
        assert_eq!(remaining_phases(0.25, 2), vec![0.25, 1.0]);
        assert_eq!(remaining_phases(0.5, 3), vec![0.5, 0.75, 1.0]);
    }

    #[test]
    fn the_header_names_every_column_of_the_model_even_without_samples() {
        let config = Config::built_in("ur5").unwrap();
        let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 6).unwrap();
        let filter = train::train(&data.train, &config)
            .unwrap()
            .filter::<f32>()
            .unwrap();
        let shape = filter.estimate(Status::Missing, 0.0);
        let mut text = Vec::new();
        write_outputs(&mut text, &shape, &[], &["a".into()], &[]).unwrap();
        let header = String::from_utf8(text).unwrap();
        // 6 leading columns, then mean and variance of 3 task dofs and 3 × 6 joint dofs.
        assert_eq!(header.trim_end().split(',').count(), 6 + 2 * (3 + 3 * 6));
        assert!(header.starts_with(
            "sample,status,nis,phase,phase_var,phase_velocity,task_a,task_a_var,task_1,"
        ));
        assert!(
            header.trim_end().ends_with("fused_5,fused_5_var"),
            "{header}"
        );
    }

    #[test]
    fn a_malformed_sample_is_named_where_it_is() {
        let config = Config::built_in("ur5").unwrap();
        let data = datasets::generate_sized("ur5", datasets::DEFAULT_SEED, 6).unwrap();
        let model = train::train(&data.train, &config).unwrap();
        let mut rows =
            observed_rows(&data.test[0], &config.observed_columns(), Path::new("t")).unwrap();
        // Beyond f32: not finite once the filter's scalar holds it.
        rows[2][1] = 1e39;
        let err = run_steps(&mut model.filter::<f32>().unwrap(), &rows, Path::new("t"));
        let err = err.unwrap_err().to_string();
        assert!(err.starts_with("t: sample 3: "), "{err}");
        let mut filter = model.filter::<f32>().unwrap();
        let observed = config.observed_columns();
        for row in &rows[..2] {
            let step = step_sample(
                &mut filter,
                row,
                Path::new("d.csv"),
                &observed,
                || unreachable!(),
            );
            assert!(step.is_ok());
        }
        // Named by its column, as a value the reader refuses is (it had said `observed dof 1`).
        let err = step_sample(&mut filter, &rows[2], Path::new("d.csv"), &observed, || {
            "row 9".into()
        });
        let err = err.unwrap_err().to_string();
        assert_eq!(
            err,
            "d.csv: row 9, column `obj_y`: 1e39 is beyond what an f32 model takes \
             (±3.403e38); check the units, or for a glitch"
        );
    }

    #[test]
    fn a_glitch_in_one_sample_is_found_though_the_median_is_plausible() {
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = crate::Config::built_in("handwriting").unwrap();
        let model = crate::train(&data.train, &config).unwrap();
        let demo = &data.test[0];
        let observed = config.observed_columns();
        let mut rows = observed_rows(demo, &observed, Path::new("d.csv")).unwrap();
        let clean = run_steps(
            &mut model.filter::<f32>().unwrap(),
            &rows,
            Path::new("d.csv"),
        );
        assert_eq!(implausible_samples(&clean.unwrap(), &rows), vec![]);
        rows[20][0] += 1e3;
        let steps = run_steps(
            &mut model.filter::<f32>().unwrap(),
            &rows,
            Path::new("d.csv"),
        );
        let steps = steps.unwrap();
        assert_eq!(implausible_nis(&steps, &rows), None);
        let found = implausible_samples(&steps, &rows);
        assert_eq!(found.first().map(|&(k, _)| k), Some(20), "{found:?}");
        assert!(found[0].1 > 1e3, "{found:?}");
    }

    #[test]
    fn a_refused_update_is_labelled_by_its_reason() {
        let label = |e| SampleStatus::Refused(e).label();
        assert_eq!(label(tandem_core::Error::Collapsed), "collapsed");
        assert_eq!(label(tandem_core::Error::NotPositiveDefinite), "rejected");
        assert_eq!(label(tandem_core::Error::Overflow), "overflow");
        assert_eq!(SampleStatus::Filter(Status::Outlier).label(), "outlier");
    }
}
