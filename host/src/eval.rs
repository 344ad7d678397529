//! `tandem eval`: every method on identical data and bases, the metrics of DESIGN.md §5, and
//! the traces the report draws.

use crate::{
    baselines::{kinematic_map, kinematic_map_pose},
    infer::{self, forecast, remaining_phases},
    train::{columns, train},
    Config, Demo, Error, HostFilter, Model, Result,
};
use serde::Serialize;
use std::{collections::BTreeMap, time::Instant};
use tandem_core::{Real, Role};

/// One method's figures; `None` where a metric does not apply.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Figures {
    /// Task-space MAE: mean over demos of the mean over samples of Σ_axes |x̂ − x|.
    pub task_mae: Option<f64>,
    /// Task-space RMSE: mean over demos of sqrt(mean over samples of ‖p̂ − p‖²).
    pub task_rmse: Option<f64>,
    /// Joint-space MAE, averaged over joints too.
    pub joint_mae: Option<f64>,
    /// Joint-space RMSE.
    pub joint_rmse: Option<f64>,
    /// Mean |δ̂ − k/(T−1)|.
    pub phase_mae: Option<f64>,
    /// The intprim forecast protocol (data/README.md) on the task space: after feeding sample
    /// t − 1, for t = 1 … T − 1, the remaining T − t samples forecast on T − t phases from δ̂
    /// to 1 against x[t..T]; per forecast sqrt(mean over its samples and dofs of the squared
    /// error) ([`crate::metrics::forecast_rmse`]), then the mean over t and over demos.
    pub forecast_rmse: Option<f64>,
    /// The same protocol's phase figure: |t/T − δ̂| after feeding sample t − 1, averaged alike.
    #[serde(default)]
    pub forecast_phase_mae: Option<f64>,
    /// Share of the test samples whose true phase k/(T−1) lies within the method's ±2σ phase
    /// band (0.95 for a calibrated Gaussian), averaged over the test demos; for the methods
    /// with a phase variance.
    #[serde(default)]
    pub phase_band_coverage: Option<f64>,
    /// Joint MAE of the LMO-mapped estimate alone (eq. 33, [`Trace::mapped`]), for the filter
    /// methods of a config with an LMO: the map's own accuracy, which the fused command hides
    /// where the fusion weighs it little (its variance large).
    #[serde(default)]
    pub mapped_joint_mae: Option<f64>,
    /// [`Figures::forecast_rmse`] pooled: the mean over every (t, demo) pair at once, so that a
    /// demo weighs by its length (the mean per demo weighs every demo alike). The protocol's
    /// text, "averaged over all t, all test demos", can be read either way.
    #[serde(default)]
    pub forecast_rmse_pooled: Option<f64>,
    /// [`Figures::forecast_phase_mae`] pooled alike.
    #[serde(default)]
    pub forecast_phase_mae_pooled: Option<f64>,
    /// Median time per step in microseconds.
    pub step_us: Option<f64>,
}

/// The time series of one method on one test demo, for the report.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Trace {
    /// Phase estimate per sample.
    pub phase: Vec<f64>,
    /// Phase standard deviation per sample.
    pub phase_sd: Vec<f64>,
    /// Task-space estimate per sample.
    pub task: Vec<Vec<f64>>,
    /// Joint-space estimate (the command) per sample.
    pub joint: Vec<Vec<f64>>,
    /// The LMO-mapped joint estimate ξ^J* = L ξ^T (eq. 33) per sample, for a filter with an
    /// LMO: what the fusion weighs against the filter's own joint estimate.
    pub mapped: Vec<Vec<f64>>,
}

/// Everything `tandem eval` computes.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// Dataset name.
    pub dataset: String,
    /// Per method.
    pub methods: BTreeMap<String, Figures>,
    /// Per method, the first test demo's traces.
    #[serde(skip)]
    pub traces: BTreeMap<String, Trace>,
    /// Per method, MAE of the command (joint space, else task space) over each tenth of the
    /// test demos' duration.
    #[serde(skip)]
    pub error_by_fraction: BTreeMap<String, Vec<f64>>,
    /// The first test demo.
    #[serde(skip)]
    pub first_test: Option<Demo>,
    /// The config evaluated.
    #[serde(skip)]
    pub config: Option<Config>,
    /// Methods that were not run, with the reason: `ip-task` / `ip-joint` when the config has
    /// no task / joint space, the kinematic map of a robot dataset when the model's spaces do
    /// not fit the arm.
    pub skipped: BTreeMap<String, String>,
    /// The same evaluation at other filter seeds (`tandem eval --filter-seeds K`): each figure's
    /// mean and range over them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filter_seeds: Option<SeedSpread>,
}

/// One figure over several filter seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Range {
    /// The mean over the seeds.
    pub mean: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
    /// The value at each seed, in [`SeedSpread::seeds`] order.
    pub values: Vec<f64>,
}

/// An evaluation's figures at several filter seeds (the config's `seed`, the filter's random
/// stream; the data stay the same).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SeedSpread {
    /// The filter seeds, the config's first (its figures are the evaluation's own).
    pub seeds: Vec<u64>,
    /// Per method and figure (the JSON names of [`Figures`], step times left out), for the
    /// figures a method has at every seed: mean and range. A method that draws no random
    /// numbers (the EKF, the IP, the mean trajectory) has the same value at every seed.
    pub methods: BTreeMap<String, BTreeMap<String, Range>>,
}

impl Range {
    /// The mean, smallest and largest of `values` (infinite bounds and a NaN mean for none).
    pub fn of(values: Vec<f64>) -> Self {
        let (min, max) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        Self {
            mean,
            min,
            max,
            values,
        }
    }
}

impl SeedSpread {
    /// The spread of `evals`, each with its filter seed, the config's first.
    pub fn of(evals: &[(u64, &Evaluation)]) -> Self {
        let mut methods: BTreeMap<String, BTreeMap<String, Range>> = BTreeMap::new();
        let Some((_, first)) = evals.first() else {
            return Self {
                seeds: Vec::new(),
                methods,
            };
        };
        for name in first.methods.keys() {
            let per_seed: Vec<BTreeMap<String, f64>> = evals
                .iter()
                .map(|(_, e)| e.methods.get(name).map(figure_values).unwrap_or_default())
                .collect();
            let mut figures = BTreeMap::new();
            for key in per_seed.first().map(|m| m.keys()).into_iter().flatten() {
                let values: Option<Vec<f64>> =
                    per_seed.iter().map(|m| m.get(key).copied()).collect();
                if let Some(values) = values {
                    figures.insert(key.clone(), Range::of(values));
                }
            }
            methods.insert(name.clone(), figures);
        }
        Self {
            seeds: evals.iter().map(|(seed, _)| *seed).collect(),
            methods,
        }
    }
}

/// A method's figures by their JSON names, those that are set, step times left out.
fn figure_values(f: &Figures) -> BTreeMap<String, f64> {
    let Ok(serde_json::Value::Object(map)) = serde_json::to_value(f) else {
        return BTreeMap::new();
    };
    map.into_iter()
        .filter(|(k, _)| !k.starts_with("step_"))
        .filter_map(|(k, v)| Some((k, v.as_f64()?)))
        .collect()
}

/// The truth and observations of a demo, by space role.
pub(crate) struct Streams {
    pub(crate) observed: Vec<Vec<f64>>,
    pub(crate) task: Option<Vec<Vec<f64>>>,
    pub(crate) joint: Option<Vec<Vec<f64>>>,
}

pub(crate) fn streams(demo: &Demo, config: &Config) -> Result<Streams> {
    let cols = columns(demo, config)?;
    let roles = config.roles();
    let t = demo.len();
    let rows = |role: Role| -> Option<Vec<Vec<f64>>> {
        let parts: Vec<&Vec<Vec<f64>>> = roles
            .iter()
            .zip(&cols.values)
            .filter(|(r, _)| **r == role)
            .map(|(_, v)| v)
            .collect();
        if parts.is_empty() {
            return None;
        }
        Some(
            (0..t)
                .map(|k| {
                    parts
                        .iter()
                        .flat_map(|space| space.iter().map(move |dof| dof[k]))
                        .collect()
                })
                .collect(),
        )
    };
    Ok(Streams {
        observed: rows(Role::Observed).unwrap_or_default(),
        task: rows(Role::Task),
        joint: rows(Role::Joint),
    })
}

/// Accumulates per-demo metric values and averages them.
#[derive(Default)]
struct Averages {
    task_mae: Vec<f64>,
    task_rmse: Vec<f64>,
    joint_mae: Vec<f64>,
    joint_rmse: Vec<f64>,
    phase_mae: Vec<f64>,
    forecast_rmse: Vec<f64>,
    forecast_phase_mae: Vec<f64>,
    mapped_joint_mae: Vec<f64>,
    phase_band_coverage: Vec<f64>,
    /// Every forecast's figures of every demo, for the pooled means.
    forecast_rmse_all: Vec<f64>,
    forecast_phase_all: Vec<f64>,
    step_us: Vec<f64>,
    by_fraction: Vec<Vec<f64>>,
}

impl Evaluation {
    /// An evaluation of `config` on `dataset` with no method run yet.
    fn new(config: &Config, dataset: &str, first_test: Option<Demo>) -> Self {
        Evaluation {
            dataset: dataset.to_string(),
            methods: BTreeMap::new(),
            traces: BTreeMap::new(),
            error_by_fraction: BTreeMap::new(),
            first_test,
            config: Some(config.clone()),
            skipped: BTreeMap::new(),
            filter_seeds: None,
        }
    }

    /// Stores a method's figures and its error against the fraction observed. A method whose
    /// traces carry no phase (the mean trajectory, the kinematic map) gets no phase error.
    fn record(&mut self, name: &str, avg: Averages) {
        let (figures, fraction) = avg.figures();
        self.methods.insert(name.to_owned(), figures);
        self.error_by_fraction.insert(name.to_owned(), fraction);
    }
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// Mean over samples of Σ_axes |x̂ − x| (per dof too when `per_dof`), and RMSE.
fn errors(est: &[Vec<f64>], truth: &[Vec<f64>], per_dof: bool) -> (f64, f64) {
    let t = est.len().min(truth.len()).max(1);
    let mut abs = 0.0;
    let mut sq = 0.0;
    for (e, x) in est.iter().zip(truth) {
        let a: f64 = e.iter().zip(x).map(|(p, q)| (p - q).abs()).sum();
        abs += if per_dof {
            a / x.len().max(1) as f64
        } else {
            a
        };
        sq += e.iter().zip(x).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
    }
    (abs / t as f64, (sq / t as f64).sqrt())
}

fn by_fraction(est: &[Vec<f64>], truth: &[Vec<f64>]) -> Vec<f64> {
    let t = est.len().min(truth.len());
    (0..10)
        .map(|b| {
            let (lo, hi) = (b * t / 10, ((b + 1) * t / 10).max(b * t / 10 + 1).min(t));
            errors(&est[lo..hi], &truth[lo..hi], true).0
        })
        .collect()
}

impl Averages {
    fn add_trace(&mut self, trace: &Trace, s: &Streams) {
        if let Some(truth) = &s.task {
            if !trace.task.is_empty() {
                let (m, r) = errors(&trace.task, truth, false);
                self.task_mae.push(m);
                self.task_rmse.push(r);
            }
        }
        if let Some(truth) = &s.joint {
            if !trace.joint.is_empty() {
                let (m, r) = errors(&trace.joint, truth, true);
                self.joint_mae.push(m);
                self.joint_rmse.push(r);
            }
            if !trace.mapped.is_empty() {
                self.mapped_joint_mae
                    .push(errors(&trace.mapped, truth, true).0);
            }
        }
        let command = if trace.joint.is_empty() {
            &trace.task
        } else {
            &trace.joint
        };
        let truth = if trace.joint.is_empty() {
            s.task.as_ref()
        } else {
            s.joint.as_ref()
        };
        if let Some(truth) = truth {
            if !command.is_empty() {
                self.by_fraction.push(by_fraction(command, truth));
            }
        }
        if !trace.phase.is_empty() {
            let t = trace.phase.len();
            let e: f64 = trace
                .phase
                .iter()
                .enumerate()
                .map(|(k, p)| (p - crate::train::phase_of(k, t)).abs())
                .sum();
            self.phase_mae.push(e / t as f64);
            // Only for a phase with a variance (the IP's is a point estimate).
            if trace.phase_sd.len() == t && trace.phase_sd.iter().any(|&v| v > 0.0) {
                let inside = (0..t)
                    .filter(|&k| {
                        (trace.phase[k] - crate::train::phase_of(k, t)).abs()
                            <= 2.0 * trace.phase_sd[k]
                    })
                    .count();
                self.phase_band_coverage.push(inside as f64 / t as f64);
            }
        }
    }

    fn figures(mut self) -> (Figures, Vec<f64>) {
        let fraction = (0..10)
            .map(|b| {
                mean(&self.by_fraction.iter().map(|v| v[b]).collect::<Vec<_>>()).unwrap_or(f64::NAN)
            })
            .collect();
        (
            Figures {
                task_mae: mean(&self.task_mae),
                task_rmse: mean(&self.task_rmse),
                joint_mae: mean(&self.joint_mae),
                joint_rmse: mean(&self.joint_rmse),
                phase_mae: mean(&self.phase_mae),
                forecast_rmse: mean(&self.forecast_rmse),
                forecast_phase_mae: mean(&self.forecast_phase_mae),
                mapped_joint_mae: mean(&self.mapped_joint_mae),
                phase_band_coverage: mean(&self.phase_band_coverage),
                forecast_rmse_pooled: mean(&self.forecast_rmse_all),
                forecast_phase_mae_pooled: mean(&self.forecast_phase_all),
                step_us: median(&mut self.step_us),
            },
            fraction,
        )
    }
}

/// `elapsed` over `steps` (at least 1) in µs, to the nanosecond: the nearest double to a
/// figure of three decimals, which JSON then shows as such (`4.757`, where µs from seconds had
/// given `4.757000000000001`).
pub(crate) fn micros(elapsed: std::time::Duration, steps: usize) -> f64 {
    (elapsed.as_nanos() as f64 / steps.max(1) as f64).round() / 1e3
}

/// Which joint estimate a filter method commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Command {
    Fused,
    Joint,
}

/// One demo's figures of the intprim forecast protocol ([`Figures::forecast_rmse`]): their
/// means over t, and every t's.
#[derive(Clone, Debug)]
struct ForecastFigures {
    rmse: f64,
    phase_mae: f64,
    every_rmse: Vec<f64>,
    every_phase: Vec<f64>,
}

/// Runs the EnKF of `model` over one demo; with `forecast`, also the intprim forecast
/// protocol on the task space: its RMSE and phase MAE over every t ([`Figures::forecast_rmse`]).
fn run_filter<T: Real>(
    model: &Model,
    s: &Streams,
    command: Command,
    with_forecast: Option<&[Vec<f64>]>,
) -> Result<(Trace, Vec<f64>, Option<ForecastFigures>)> {
    let mut filter: HostFilter<T> = model.filter()?;
    let task_space = filter.layout().task();
    let mut trace = Trace::default();
    let mut times = Vec::with_capacity(s.observed.len());
    let (mut forecast_err, mut forecast_phase) = (Vec::new(), Vec::new());
    let t_len = s.observed.len();
    for (k, row) in s.observed.iter().enumerate() {
        let start = Instant::now();
        let out = infer::step_row(&mut filter, row)
            .unwrap_or_else(|_| filter.estimate(tandem_core::Status::Missing, T::ZERO));
        times.push(micros(start.elapsed(), 1));
        trace.phase.push(out.phase.to_f64());
        trace.phase_sd.push(out.phase_var.to_f64().max(0.0).sqrt());
        trace
            .task
            .push(out.task.mean().iter().map(|v| v.to_f64()).collect());
        let joint = match command {
            Command::Fused => out.fused,
            Command::Joint => out.joint,
        };
        if !joint.is_empty() {
            trace
                .joint
                .push(joint.mean().iter().map(|v| v.to_f64()).collect());
        }
        if !out.mapped.is_empty() {
            trace
                .mapped
                .push(out.mapped.mean().iter().map(|v| v.to_f64()).collect());
        }
        // intprim protocol: after feeding sample k (= t − 1), the remaining T − t samples on
        // T − t phases from δ̂ to 1, index by index against x[t..T]; the phase against t/T.
        if let (Some(truth), Some(g)) = (with_forecast, task_space) {
            let remaining = t_len - k - 1;
            if let Some(rest) = truth
                .get(k + 1..)
                .filter(|r| remaining > 0 && !r.is_empty())
            {
                let phase = out.phase.to_f64();
                let f = forecast(&filter, g, &remaining_phases(phase, remaining));
                forecast_err.push(crate::metrics::forecast_rmse([(&f, rest)]));
                forecast_phase.push(((k + 1) as f64 / t_len as f64 - phase).abs());
            }
        }
    }
    let figures = mean(&forecast_err)
        .zip(mean(&forecast_phase))
        .map(|(rmse, phase_mae)| ForecastFigures {
            rmse,
            phase_mae,
            every_rmse: forecast_err,
            every_phase: forecast_phase,
        });
    Ok((trace, times, figures))
}

/// Checks that every demo has a sample: a test demo without one would give no figure at all.
///
/// # Errors
/// [`Error::NoSamples`] for the first that has none, naming its file ([`Demo::origin`]).
pub fn require_samples(demos: &[Demo]) -> Result<()> {
    match demos.iter().find(|d| d.is_empty()) {
        Some(d) => Err(Error::NoSamples {
            path: d.origin().into(),
        }),
        None => Ok(()),
    }
}

/// The built-in methods that need nothing but the filter.
pub const FILTER_METHODS: [&str; 2] = ["fusion", "enkf"];

/// Evaluates the filter methods (and, for configs with an LMO, the LMO-order sweep) on a
/// train/test split.
///
/// # Errors
/// Training or reading errors.
pub fn evaluate(
    config: &Config,
    dataset: &str,
    train_demos: &[Demo],
    test_demos: &[Demo],
    forecast_protocol: bool,
    progress: &dyn Fn(&str),
) -> Result<Evaluation> {
    if test_demos.is_empty() {
        return Err(Error::NoTestDemos);
    }
    require_samples(test_demos)?;
    if let Some(d) = test_demos.iter().find(|d| d.len() == 1) {
        return Err(Error::OneTestSample {
            path: d.origin().into(),
        });
    }
    for demo in test_demos {
        crate::train::check_test_values(demo, config)?;
    }
    let streams: Vec<Streams> = test_demos
        .iter()
        .map(|d| streams(d, config))
        .collect::<Result<_>>()?;
    let mut eval = Evaluation::new(config, dataset, test_demos.first().cloned());
    let model = train(train_demos, config)?;
    let has_lmo = config.lmo.is_some();
    let mut runs: Vec<(String, Model, Command)> = Vec::new();
    if has_lmo {
        runs.push(("fusion".into(), model.clone(), Command::Fused));
    } else {
        // Said, as for the other methods a config cannot run.
        let lacks = ["task", "joint"]
            .into_iter()
            .find(|word| !config.spaces.iter().any(|s| s.role == *word));
        let why = match lacks {
            Some(word) => format!(
                "the config has no {word} space (role = \"{word}\"): the fusion maps the task \
                 estimate into the joint space through the LMO"
            ),
            None => "the config has no [lmo] table: the fusion maps the task estimate into the \
                     joint space through the LMO"
                .to_string(),
        };
        eval.skipped.insert("fusion".into(), why);
    }
    runs.push(("enkf".into(), model.clone(), Command::Joint));
    if let Some(lmo) = &config.lmo {
        for order in 1..=tandem_core::MAX_ORDER {
            if order == lmo.order {
                continue;
            }
            let mut c = config.clone();
            if let Some(l) = c.lmo.as_mut() {
                l.order = order;
            }
            runs.push((
                format!("fusion-o{order}"),
                train(train_demos, &c)?,
                Command::Fused,
            ));
        }
    }
    // The EnKF's trace of every test demo: the kinematic baseline maps its task estimates.
    let mut enkf_traces = Vec::with_capacity(streams.len());
    for (name, model, command) in &runs {
        progress(name);
        let mut avg = Averages::default();
        for (i, s) in streams.iter().enumerate() {
            let truth = if forecast_protocol {
                s.task.as_deref()
            } else {
                None
            };
            let (trace, times, fc) = if config.scalar == "f64" {
                run_filter::<f64>(model, s, *command, truth)?
            } else {
                run_filter::<f32>(model, s, *command, truth)?
            };
            avg.add_trace(&trace, s);
            avg.step_us.extend(times);
            if let Some(fc) = fc {
                avg.forecast_rmse.push(fc.rmse);
                avg.forecast_phase_mae.push(fc.phase_mae);
                avg.forecast_rmse_all.extend(fc.every_rmse);
                avg.forecast_phase_all.extend(fc.every_phase);
            }
            if name == "enkf" {
                enkf_traces.push(trace.clone());
            }
            if i == 0 {
                eval.traces.insert(name.clone(), trace);
            }
        }
        eval.record(name, avg);
    }
    run_baselines(config, &model, &streams, &enkf_traces, &mut eval)?;
    // The training-mean trajectory: what a robot does with no observation at all.
    let mut avg = Averages::default();
    for (i, (s, demo)) in streams.iter().zip(test_demos).enumerate() {
        let trace = mean_trajectory(&model, demo.len());
        avg.add_trace(&trace, s);
        if i == 0 {
            eval.traces.insert("mean".into(), trace);
        }
    }
    eval.record("mean", avg);
    Ok(eval)
}

/// Stride of the IP baseline's conditioning (its phase is still updated every sample): the
/// conditioning costs O(t·B²) at sample t; at stride 4 the MAE rises about 1 % (measured by
/// the baseline's author on 801-sample demos).
pub const IP_STRIDE: usize = 4;

/// `ekf`, `ip-task`, `ip-joint` and, for the robots with a Jacobian, `kinematic`.
fn run_baselines(
    config: &Config,
    model: &Model,
    streams: &[Streams],
    enkf_traces: &[Trace],
    eval: &mut Evaluation,
) -> Result<()> {
    use crate::baselines::{Ekf, Ip};
    let layout = &model.params.layout;
    // EKF (BIP): same state, models and fusion as the EnKF.
    let mut avg = Averages::default();
    for (i, s) in streams.iter().enumerate() {
        let mut ekf = Ekf::new(model)?;
        let mut trace = Trace::default();
        for row in &s.observed {
            let present = row.iter().any(|v| !v.is_nan());
            let start = Instant::now();
            let out = ekf.step(present.then_some(row.as_slice()));
            avg.step_us.push(micros(start.elapsed(), 1));
            trace.phase.push(out.phase);
            trace.phase_sd.push(out.phase_var.max(0.0).sqrt());
            trace.task.push(out.task.0.clone());
            let command = if layout.lmo_order > 0 {
                out.fused.0
            } else {
                out.joint.0
            };
            if !command.is_empty() {
                trace.joint.push(command);
            }
        }
        avg.add_trace(&trace, s);
        if i == 0 {
            eval.traces.insert("ekf".into(), trace);
        }
    }
    eval.record("ekf", avg);

    // IP, single space: O+T and O+J; a config without that space, or an IP that cannot be
    // built from the model, is recorded in `skipped` with the reason.
    for (name, role) in [("ip-task", Role::Task), ("ip-joint", Role::Joint)] {
        let word = crate::config::role_key(role);
        let ip = if layout.spaces.iter().any(|s| s.role == role) {
            Ip::new(model, role).map_err(|e| e.to_string())
        } else {
            Err(format!(
                "the config has no {word} space (role = \"{word}\") for the IP to infer from \
                 the observed spaces"
            ))
        };
        let ip = match ip {
            Ok(ip) => ip,
            Err(why) => {
                eval.skipped.insert(name.into(), why);
                continue;
            }
        };
        let mut avg = Averages::default();
        for (i, s) in streams.iter().enumerate() {
            let start = Instant::now();
            let outs = ip.run(&s.observed, IP_STRIDE);
            let per_step = micros(start.elapsed(), outs.len());
            avg.step_us
                .extend(std::iter::repeat_n(per_step, outs.len()));
            let mut trace = Trace::default();
            for o in &outs {
                trace.phase.push(o.phase);
                trace.phase_sd.push(0.0);
                if role == Role::Task {
                    trace.task.push(o.mean.clone());
                } else {
                    trace.joint.push(o.mean.clone());
                }
            }
            avg.add_trace(&trace, s);
            if i == 0 {
                eval.traces.insert(name.into(), trace);
            }
        }
        eval.record(name, avg);
    }

    run_kinematic(config, streams, enkf_traces, eval)
}

/// The arm of a built-in robot dataset and its columns: the flange pose (position, then the
/// rotation vector where the dataset has one) and the joints, in the arm's order.
struct Robot {
    arm: crate::kinematics::Arm,
    pose: &'static [&'static str],
    joints: &'static [&'static str],
}

/// The robot of built-in dataset `name`, if it is one.
fn robot(name: &str) -> Option<Robot> {
    use crate::{datasets, kinematics};
    match name {
        "ur5" => Some(Robot {
            arm: kinematics::ur5(),
            pose: &datasets::ur5::COLUMNS[3..6],
            joints: &datasets::ur5::COLUMNS[6..12],
        }),
        "iiwa" => Some(Robot {
            arm: kinematics::iiwa7(),
            pose: &datasets::iiwa::COLUMNS[3..9],
            joints: &datasets::iiwa::COLUMNS[9..16],
        }),
        _ => None,
    }
}

/// How the kinematic baseline reads a model: for each Jacobian row it uses (the flange position,
/// or the whole pose), the index of that value among the task space's columns, and for each of
/// the arm's joints its index among the joint space's.
#[derive(Debug, PartialEq)]
struct KinematicPlan {
    task: Vec<usize>,
    joints: Vec<usize>,
}

/// The index in `columns` of each of `wanted`, when `columns` holds just those names in some
/// order.
fn permutation(columns: &[String], wanted: &[&str]) -> Option<Vec<usize>> {
    if columns.len() != wanted.len() {
        return None;
    }
    wanted
        .iter()
        .map(|w| columns.iter().position(|c| c == w))
        .collect()
}

/// The plan for `robot` on `config`'s spaces, matched by column name (the built-in dataset's
/// names, in any order), or why the map cannot run.
fn kinematic_plan(config: &Config, robot: &Robot) -> std::result::Result<KinematicPlan, String> {
    let columns = |role: &str| {
        config
            .spaces
            .iter()
            .find(|s| s.role == role)
            .map(|s| s.columns.as_slice())
    };
    let list = |names: &[&str]| names.join(", ");
    let arm = robot.arm.name;
    let position = &robot.pose[..3];
    let pose_needed = if robot.pose.len() > 3 {
        format!("{} (or all of {})", list(position), list(robot.pose))
    } else {
        list(position)
    };
    let task = match columns("task") {
        None => return Err(format!("the config has no task space; the {arm} map needs {pose_needed}")),
        Some(c) => permutation(c, position)
            .or_else(|| permutation(c, robot.pose))
            .ok_or_else(|| {
                format!(
                    "the task space's columns are {}; the {arm} map needs {pose_needed}, in any order",
                    c.join(", ")
                )
            })?,
    };
    let joints = match columns("joint") {
        None => {
            return Err(format!(
                "the config has no joint space; the {arm} map needs its {} joints {}",
                robot.joints.len(),
                list(robot.joints)
            ))
        }
        Some(c) => permutation(c, robot.joints).ok_or_else(|| {
            format!(
                "the joint space's columns are {}; the {arm} map needs its {} joints {}, in any order",
                c.join(", "),
                robot.joints.len(),
                list(robot.joints)
            )
        })?,
    };
    Ok(KinematicPlan { task, joints })
}

/// The kinematic mapping (eq. 3–4) of the EnKF's task estimate (`enkf_traces`, one per test
/// demo, as `evaluate` ran them) through the robot's Jacobian, for the robot datasets. Values
/// are handed to the arm in its own joint and pose order, found by column name; a model whose
/// spaces do not fit the arm is recorded in [`Evaluation::skipped`].
fn run_kinematic(
    config: &Config,
    streams: &[Streams],
    enkf_traces: &[Trace],
    eval: &mut Evaluation,
) -> Result<()> {
    const NAME: &str = "kinematic";
    let Some(robot) = config.dataset.as_deref().and_then(robot) else {
        return Ok(());
    };
    let plan = match kinematic_plan(config, &robot) {
        Ok(plan) => plan,
        Err(why) => {
            eval.skipped.insert(NAME.into(), why);
            return Ok(());
        }
    };
    let rows = plan.task.len();
    let pick = |v: &[f64], at: &[usize]| at.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let mut avg = Averages::default();
    for (i, (s, trace)) in streams.iter().zip(enkf_traces).enumerate() {
        let q0 = trace
            .joint
            .first()
            .map(|q| pick(q, &plan.joints))
            .unwrap_or_default();
        let task: Vec<Vec<f64>> = trace.task.iter().map(|x| pick(x, &plan.task)).collect();
        let vars = vec![vec![0.0; rows]; task.len()];
        let start = Instant::now();
        let jacobian = |q: &[f64]| robot.arm.jacobian(q);
        // A whole pose (position, rotation vector) steps by the rotation between orientations.
        let mapped = if rows == 6 {
            kinematic_map_pose(&q0, &task, &vars, jacobian)
        } else {
            kinematic_map(&q0, &task, &vars, jacobian, rows)
        };
        let per_step = micros(start.elapsed(), mapped.len());
        avg.step_us
            .extend(std::iter::repeat_n(per_step, mapped.len()));
        // Back from the arm's joint order to the config's.
        let joint = mapped
            .into_iter()
            .map(|(q, _)| {
                let mut out = vec![0.0; q.len()];
                for (&at, v) in plan.joints.iter().zip(q) {
                    out[at] = v;
                }
                out
            })
            .collect();
        let kin = Trace {
            phase: Vec::new(),
            phase_sd: Vec::new(),
            task: trace.task.clone(),
            joint,
            mapped: Vec::new(),
        };
        avg.add_trace(&kin, s);
        if i == 0 {
            eval.traces.insert(NAME.into(), kin);
        }
    }
    eval.record(NAME, avg);
    Ok(())
}

/// The first test demo's truth in the command space (joint when `joint`, else task).
pub fn first_truth(eval: &Evaluation, joint: bool) -> Option<Vec<f64>> {
    let demo = eval.first_test.as_ref()?;
    let config = eval.config.as_ref()?;
    let s = streams(demo, config).ok()?;
    let rows = if joint { s.joint? } else { s.task? };
    Some(
        rows.iter()
            .map(|r| r.first().copied().unwrap_or(f64::NAN))
            .collect(),
    )
}

/// The mean of the training demos' fitted trajectories, time-normalised to `t` samples.
pub fn mean_trajectory(model: &Model, t: usize) -> Trace {
    let layout = &model.params.layout;
    let space_traj = |g: usize| -> Vec<Vec<f64>> {
        let Some(space) = layout.spaces.get(g) else {
            return Vec::new();
        };
        let b = usize::from(space.basis.count);
        let mut phi = vec![0.0; b];
        (0..t)
            .map(|k| {
                space.basis.eval(crate::train::phase_of(k, t), &mut phi);
                (0..usize::from(space.dofs))
                    .map(|d| {
                        phi.iter()
                            .zip(layout.dof_weights(&model.state_mean, g, d))
                            .map(|(a, w)| a * w)
                            .sum()
                    })
                    .collect()
            })
            .collect()
    };
    Trace {
        phase: Vec::new(),
        phase_sd: Vec::new(),
        task: layout.task().map(space_traj).unwrap_or_default(),
        joint: layout.joint().map(space_traj).unwrap_or_default(),
        mapped: Vec::new(),
    }
}

/// The accuracy table in the paper's Table 3 layout.
pub fn table(eval: &Evaluation) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4}"));
    let _ = writeln!(s, "dataset: {}", eval.dataset);
    let _ = writeln!(
        s,
        "{:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>9}",
        "method",
        "task MAE",
        "task RMSE",
        "joint MAE",
        "joint RMSE",
        "phase MAE",
        "fcst RMSE",
        "fcst phase",
        "step µs"
    );
    for (name, m) in &eval.methods {
        let _ = writeln!(
            s,
            "{:<12} {:>9} {:>9} {:>9} {:>10} {:>9} {:>10} {:>10} {:>9}",
            name,
            f(m.task_mae),
            f(m.task_rmse),
            f(m.joint_mae),
            f(m.joint_rmse),
            f(m.phase_mae),
            f(m.forecast_rmse),
            f(m.forecast_phase_mae),
            m.step_us.map_or("—".into(), |v| format!("{v:.2}"))
        );
    }
    for (name, why) in &eval.skipped {
        let _ = writeln!(s, "{name:<12} not run: {why}");
    }
    // The forecast figures' two readings of "averaged over all t, all test demos".
    let pooled: Vec<String> = eval
        .methods
        .iter()
        .filter_map(|(name, m)| {
            Some(format!(
                "{name} {} / {}",
                f(Some(m.forecast_rmse_pooled?)),
                f(Some(m.forecast_phase_mae_pooled?))
            ))
        })
        .collect();
    if !pooled.is_empty() {
        let _ = writeln!(
            s,
            "(fcst RMSE and fcst phase are the mean over t per demo, then over the demos; pooled \
             over every t of every demo, a long demo weighing more: {})",
            pooled.join(", ")
        );
    }
    // The paper's definitions, which can put the task MAE above its RMSE.
    let _ = writeln!(
        s,
        "(task MAE sums the axes' absolute errors, eq. 35; joint MAE averages the joints'; RMSE \
         is of the whole error vector)"
    );
    if let Some(spread) = &eval.filter_seeds {
        s.push_str(&spread_table(spread));
    }
    s
}

/// The table of [`SeedSpread`]: each method's MAEs as the mean over the filter seeds and, in
/// brackets, the smallest and largest; one value where every seed gave the same.
pub fn spread_table(spread: &SeedSpread) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let consecutive = spread
        .seeds
        .windows(2)
        .all(|w| w[1] == w[0].wrapping_add(1));
    let seeds = match spread.seeds.as_slice() {
        [] => return s,
        [first, .., last] if consecutive => format!("{first} to {last}"),
        many => many
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    };
    let _ = writeln!(
        s,
        "\nover {} filter seeds ({seeds}; the data the same): mean [smallest, largest]",
        spread.seeds.len()
    );
    // The forecast protocol's figures where it ran (`--forecast`).
    let forecast = spread
        .methods
        .values()
        .any(|f| f.contains_key("forecast_rmse"));
    let mut figures = vec![
        ("task MAE", "task_mae"),
        ("joint MAE", "joint_mae"),
        ("phase MAE", "phase_mae"),
        ("band cover", "phase_band_coverage"),
    ];
    if forecast {
        figures.extend([
            ("fcst RMSE", "forecast_rmse"),
            ("fcst phase", "forecast_phase_mae"),
        ]);
    }
    let mut rows = vec![std::iter::once("method".to_string())
        .chain(figures.iter().map(|(title, _)| title.to_string()))
        .collect::<Vec<_>>()];
    for (name, by_key) in &spread.methods {
        let cells = figures.iter().map(|(_, key)| {
            by_key.get(*key).map_or("—".to_string(), |r| {
                if r.min == r.max {
                    format!("{:.4} (every seed)", r.mean)
                } else {
                    format!("{:.4} [{:.4}, {:.4}]", r.mean, r.min, r.max)
                }
            })
        });
        rows.push(std::iter::once(name.clone()).chain(cells).collect());
    }
    // Each column as wide as its widest cell: the method names left, the figures right.
    let width = |c: usize| {
        rows.iter()
            .map(|r| r.get(c).map_or(0, |v| v.chars().count()))
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..=figures.len()).map(width).collect();
    for row in &rows {
        let mut line = String::new();
        for (c, (cell, &w)) in row.iter().zip(&widths).enumerate() {
            if c == 0 {
                let _ = write!(line, "{cell:<w$}");
            } else {
                let _ = write!(line, "  {cell:>w$}");
            }
        }
        let _ = writeln!(s, "{}", line.trim_end());
    }
    let _ = writeln!(
        s,
        "(a difference between methods within these ranges is no ranking; `band cover` is the \
         share of samples whose true phase lies in the ±2σ band, 0.95 if calibrated)"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_times_are_whole_nanoseconds_in_microseconds() {
        use std::time::Duration;
        assert_eq!(micros(Duration::from_nanos(4757), 1).to_string(), "4.757");
        assert_eq!(micros(Duration::from_nanos(6480), 1).to_string(), "6.48");
        assert_eq!(micros(Duration::from_nanos(10_000), 3).to_string(), "3.333");
        assert_eq!(micros(Duration::from_nanos(10_000), 0).to_string(), "10");
    }
    use std::path::Path;

    /// The plan for built-in config `name` with `from` replaced by `to` (which must be in it),
    /// and with no LMO.
    fn plan(name: &str, from: &str, to: &str) -> std::result::Result<KinematicPlan, String> {
        let text = match name {
            "ur5" => include_str!("../../configs/ur5.toml"),
            _ => include_str!("../../configs/iiwa.toml"),
        };
        assert!(text.contains(from), "{from}");
        let text = text.replace(from, to).replace("[lmo]\norder = 2\n", "");
        let config = Config::parse(&text, Path::new("test.toml")).expect("config");
        kinematic_plan(&config, &robot(name).expect("a robot"))
    }

    const UR5_JOINTS: &str = r#"["q1", "q2", "q3", "q4", "q5", "q6"]"#;
    const IIWA_TASK: &str =
        r#"["racket_x", "racket_y", "racket_z", "racket_rx", "racket_ry", "racket_rz"]"#;

    /// The error of evaluating `handwriting` with its first test demo changed by `damage`, and
    /// the test demos.
    fn evaluate_damaged(damage: impl Fn(&mut Demo)) -> (String, Vec<Demo>) {
        let data = crate::datasets::generate_sized("handwriting", 1, 10).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let mut test = data.test.clone();
        damage(&mut test[0]);
        let err = evaluate(&config, "handwriting", &data.train, &test, false, &|_| {})
            .unwrap_err()
            .to_string();
        (err, test)
    }

    #[test]
    fn a_test_value_the_model_scalar_cannot_hold_is_an_error_not_a_missing_sample() {
        // 1e39 reads as a number but is infinite in an f32 model: the filter refuses the sample
        // as not finite, which the evaluation took for a missing one without a word.
        let (err, test) = evaluate_damaged(|d| d.samples[3][0] = 1e39);
        assert_eq!(
            err,
            format!(
                "{}: column `x`, sample 4: 1e39 is beyond the f32 model's range ±1e6; check the \
                 units, or for a glitch",
                test[0].origin()
            )
        );
    }

    #[test]
    fn a_test_demo_of_one_sample_is_an_error_not_a_perfect_phase() {
        // One sample has no phase (0 at a demo's first sample, 1 at its last): it had scored a
        // phase error of 0, pulling the table's mean down by a third of three test demos, while
        // the forecast columns left it out.
        let (err, test) = evaluate_damaged(|d| {
            d.samples.truncate(1);
            d.lines.truncate(1);
        });
        assert_eq!(
            err,
            format!(
                "{}: 1 sample: a test demo needs at least 2 (its true phase runs from 0 at the \
                 first sample to 1 at the last)",
                test[0].origin()
            )
        );
    }

    #[test]
    fn the_kinematic_plan_finds_the_arms_columns_by_name() {
        let same = plan("ur5", UR5_JOINTS, UR5_JOINTS).unwrap();
        assert_eq!(same.task, [0, 1, 2]);
        assert_eq!(same.joints, [0, 1, 2, 3, 4, 5]);
        let shuffled = plan("ur5", UR5_JOINTS, r#"["q2", "q1", "q6", "q5", "q4", "q3"]"#);
        assert_eq!(shuffled.unwrap().joints, [1, 0, 5, 4, 3, 2]);
        let iiwa = plan("iiwa", IIWA_TASK, IIWA_TASK).unwrap();
        assert_eq!(iiwa.task, [0, 1, 2, 3, 4, 5]);
        assert_eq!(iiwa.joints, [0, 1, 2, 3, 4, 5, 6]);
        // The iiwa's flange position alone uses the Jacobian's three linear rows.
        let position = plan("iiwa", IIWA_TASK, r#"["racket_z", "racket_x", "racket_y"]"#);
        assert_eq!(position.unwrap().task, [1, 2, 0]);
    }

    #[test]
    fn the_kinematic_plan_says_why_a_space_does_not_fit_the_arm() {
        assert_eq!(
            plan("ur5", UR5_JOINTS, r#"["j1", "j2", "j3", "j4", "j5", "j6"]"#).unwrap_err(),
            "the joint space's columns are j1, j2, j3, j4, j5, j6; the UR5 map needs its 6 \
             joints q1, q2, q3, q4, q5, q6, in any order"
        );
        assert_eq!(
            plan(
                "iiwa",
                IIWA_TASK,
                r#"["racket_x", "racket_y", "racket_z", "racket_rx"]"#
            )
            .unwrap_err(),
            "the task space's columns are racket_x, racket_y, racket_z, racket_rx; the LBR iiwa \
             7 R800 map needs racket_x, racket_y, racket_z (or all of racket_x, racket_y, \
             racket_z, racket_rx, racket_ry, racket_rz), in any order"
        );
        let no_joints = plan("iiwa", r#"role = "joint""#, r#"role = "other""#).unwrap_err();
        assert!(
            no_joints.starts_with(
                "the config has no joint space; the LBR iiwa 7 R800 map needs its 7 joints q1,"
            ),
            "{no_joints}"
        );
        assert!(robot("handwriting").is_none());
    }
}
