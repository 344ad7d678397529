//! `tandem eval`: every method on identical data and bases, the metrics of DESIGN.md §5, and
//! the traces the report draws.

use crate::{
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
    /// The intprim forecast protocol (data/README.md) on the task space.
    pub forecast_rmse: Option<f64>,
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
    step_us: Vec<f64>,
    by_fraction: Vec<Vec<f64>>,
}

impl Evaluation {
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
                step_us: median(&mut self.step_us),
            },
            fraction,
        )
    }
}

/// Which joint estimate a filter method commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Command {
    Fused,
    Joint,
}

/// Runs the EnKF of `model` over one demo; with `forecast`, also the intprim forecast
/// protocol on the task space (its RMSE over every t).
fn run_filter<T: Real>(
    model: &Model,
    s: &Streams,
    command: Command,
    with_forecast: Option<&[Vec<f64>]>,
) -> Result<(Trace, Vec<f64>, Option<f64>)> {
    let mut filter: HostFilter<T> = model.filter()?;
    let task_space = filter.layout().task();
    let mut trace = Trace::default();
    let mut times = Vec::with_capacity(s.observed.len());
    let mut forecast_err = Vec::new();
    let t_len = s.observed.len();
    for (k, row) in s.observed.iter().enumerate() {
        let start = Instant::now();
        let out = infer::step_row(&mut filter, row)
            .unwrap_or_else(|_| filter.estimate(tandem_core::Status::Missing, T::ZERO));
        times.push(start.elapsed().as_secs_f64() * 1e6);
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
        // intprim protocol: after feeding sample k (= t−1), forecast the remaining T−t samples.
        if let (Some(truth), Some(g)) = (with_forecast, task_space) {
            let remaining = t_len - k - 1;
            if remaining > 0 {
                let phases = remaining_phases(out.phase.to_f64(), remaining + 1);
                let f = forecast(&filter, g, &phases[1..]);
                let sq: f64 = f
                    .iter()
                    .zip(&truth[k + 1..])
                    .map(|(p, x)| p.iter().zip(x).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
                    .sum();
                forecast_err.push((sq / remaining as f64).sqrt());
            }
        }
    }
    Ok((trace, times, mean(&forecast_err)))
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
    let streams: Vec<Streams> = test_demos
        .iter()
        .map(|d| streams(d, config))
        .collect::<Result<_>>()?;
    let mut eval = Evaluation {
        dataset: dataset.to_string(),
        methods: BTreeMap::new(),
        traces: BTreeMap::new(),
        error_by_fraction: BTreeMap::new(),
        first_test: test_demos.first().cloned(),
        config: Some(config.clone()),
    };
    let model = train(train_demos, config)?;
    let has_lmo = config.lmo.is_some();
    let mut runs: Vec<(String, Model, Command)> = Vec::new();
    if has_lmo {
        runs.push(("fusion".into(), model.clone(), Command::Fused));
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
                avg.forecast_rmse.push(fc);
            }
            if i == 0 {
                eval.traces.insert(name.clone(), trace);
            }
        }
        eval.record(name, avg);
    }
    run_baselines(config, &model, &streams, &mut eval)?;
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
    eval: &mut Evaluation,
) -> Result<()> {
    use crate::baselines::{kinematic_map, Ekf, Ip};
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
            avg.step_us.push(start.elapsed().as_secs_f64() * 1e6);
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

    // IP, single space: O+T and O+J.
    for (name, role) in [("ip-task", Role::Task), ("ip-joint", Role::Joint)] {
        let Ok(ip) = Ip::new(model, role) else {
            continue;
        };
        let mut avg = Averages::default();
        for (i, s) in streams.iter().enumerate() {
            let start = Instant::now();
            let outs = ip.run(&s.observed, IP_STRIDE);
            let per_step = start.elapsed().as_secs_f64() * 1e6 / outs.len().max(1) as f64;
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

    // Kinematic mapping (eq. 3–4) of the EnKF's task estimate through the robot's Jacobian.
    let arm = match config.dataset.as_deref() {
        Some("ur5") => Some((crate::kinematics::ur5(), 3)),
        Some("iiwa") => Some((crate::kinematics::iiwa7(), 6)),
        _ => None,
    };
    if let (Some((arm, rows)), Some(_)) = (arm, layout.joint()) {
        let mut avg = Averages::default();
        for (i, s) in streams.iter().enumerate() {
            let (trace, _, _) = if config.scalar == "f64" {
                run_filter::<f64>(model, s, Command::Joint, None)?
            } else {
                run_filter::<f32>(model, s, Command::Joint, None)?
            };
            let q0 = trace.joint.first().cloned().unwrap_or_default();
            let vars = vec![vec![0.0; rows]; trace.task.len()];
            let start = Instant::now();
            let mapped = kinematic_map(&q0, &trace.task, &vars, |q| arm.jacobian(q), rows);
            let per_step = start.elapsed().as_secs_f64() * 1e6 / mapped.len().max(1) as f64;
            avg.step_us
                .extend(std::iter::repeat_n(per_step, mapped.len()));
            let kin = Trace {
                phase: Vec::new(),
                phase_sd: Vec::new(),
                task: trace.task.clone(),
                joint: mapped.into_iter().map(|(q, _)| q).collect(),
            };
            avg.add_trace(&kin, s);
            if i == 0 {
                eval.traces.insert("kinematic".into(), kin);
            }
        }
        eval.record("kinematic", avg);
    }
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
        "{:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>9}",
        "method",
        "task MAE",
        "task RMSE",
        "joint MAE",
        "joint RMSE",
        "phase MAE",
        "fcst RMSE",
        "step µs"
    );
    for (name, m) in &eval.methods {
        let _ = writeln!(
            s,
            "{:<12} {:>9} {:>9} {:>9} {:>10} {:>9} {:>10} {:>9}",
            name,
            f(m.task_mae),
            f(m.task_rmse),
            f(m.joint_mae),
            f(m.joint_rmse),
            f(m.phase_mae),
            f(m.forecast_rmse),
            m.step_us.map_or("—".into(), |v| format!("{v:.2}"))
        );
    }
    s
}
