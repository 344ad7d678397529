//! Training: a pure function from demonstrations and a config to a [`Model`].

use crate::{error::sci, Config, Demo, Error, Model, ModelFile, Result};
use nalgebra::{DMatrix, DVector};
use rand_core::SeedableRng;
use std::path::Path;
use tandem_core::{standard_normal, Basis, Layout, Noise, Params, Pcg32, Real, Role, Space};

/// A demo's columns pulled out per space: `values[g][d][k]` is dof d of space g at sample k.
pub(crate) struct Columns {
    pub(crate) values: Vec<Vec<Vec<f64>>>,
}

/// The columns a config names, per space, from one demo.
///
/// # Errors
/// [`Error::MissingColumn`] naming the demo and the column.
pub(crate) fn columns(demo: &Demo, config: &Config) -> Result<Columns> {
    let values = config
        .spaces
        .iter()
        .map(|s| {
            s.columns
                .iter()
                .map(|c| {
                    demo.column(c).ok_or_else(|| Error::MissingColumn {
                        path: demo.origin().into(),
                        column: c.clone(),
                        available: crate::io::listed(&demo.columns),
                    })
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Columns { values })
}

/// The layout a config describes.
pub fn layout(config: &Config) -> Layout<f64> {
    let mut spaces = heapless::Vec::new();
    for (s, role) in config.spaces.iter().zip(config.roles()) {
        let [start, end] = s.centres();
        let basis = Basis {
            count: s.basis as u16,
            width: s.width,
            start,
            end,
            normalized: s.normalized,
        };
        // The config was validated against MAX_SPACES, so this push cannot fail.
        let _ = spaces.push(Space {
            role,
            dofs: s.columns.len() as u16,
            basis,
        });
    }
    Layout {
        spaces,
        lmo_order: config.lmo.as_ref().map_or(0, |l| l.order),
    }
}

/// The T×B basis matrix of a space at the phases k/(T−1).
pub fn basis_matrix(basis: &Basis<f64>, samples: usize) -> DMatrix<f64> {
    let b = usize::from(basis.count);
    let mut phi = DMatrix::zeros(samples, b);
    let mut row = vec![0.0; b];
    for k in 0..samples {
        basis.eval(phase_of(k, samples), &mut row);
        for (j, v) in row.iter().enumerate() {
            phi[(k, j)] = *v;
        }
    }
    phi
}

/// Phase of sample k of a demo of T samples: k/(T−1).
pub fn phase_of(k: usize, samples: usize) -> f64 {
    if samples <= 1 {
        0.0
    } else {
        k as f64 / (samples - 1) as f64
    }
}

/// Ridge least squares: argmin ‖A x − b‖² + λ·(tr(AᵀA)/cols)·‖x‖² for every column of `b`
/// (the ridge scaled by the mean diagonal so that λ does not depend on units).
fn ridge_solve(a: &DMatrix<f64>, b: &DMatrix<f64>, lambda: f64) -> Result<DMatrix<f64>> {
    let mut gram = a.transpose() * a;
    let cols = gram.ncols().max(1);
    let scale = (gram.trace() / cols as f64).max(f64::MIN_POSITIVE);
    for i in 0..gram.ncols() {
        gram[(i, i)] += lambda * scale + 1e-12 * scale;
    }
    let rhs = a.transpose() * b;
    let chol = gram.cholesky().ok_or_else(|| {
        Error::Training("basis Gram matrix is not positive definite (raise `ridge`)".into())
    })?;
    Ok(chol.solve(&rhs))
}

/// The per-demo LMO fit (eq. 8–10): the coefficients of the order-(o−1) polynomial L(δ) that
/// best maps task to joint values over the whole demo, min Σ_t ‖ξ^J_t − L(δ_t) ξ^T_t‖², as
/// Taylor terms at δ = 0: [L, L', L'', …] with respect to the phase.
///
/// DESIGN.md takes L_t = ξ^J_t ξ^Tᵀ_t/‖ξ^T_t‖² per sample and its finite differences. Those
/// differences amplify noise by (T−1)^k for the k-th derivative (800-sample demos: 6·10⁵ for
/// L''), and only the values at δ = 0 enter the state. The filter propagates ℓ by exact Taylor
/// steps, so a member's L(δ) *is* this polynomial; fitting it to the whole demo is the
/// least-squares answer to what the state can represent.
fn fit_lmo(task: &[Vec<f64>], joint: &[Vec<f64>], order: usize, lambda: f64) -> Result<Vec<f64>> {
    let n = task.len();
    let m = joint.len();
    let samples = task.first().map_or(0, Vec::len);
    let mut a = DMatrix::zeros(samples, order * n);
    for t in 0..samples {
        let delta = phase_of(t, samples);
        let mut power = 1.0;
        for k in 0..order {
            for c in 0..n {
                a[(t, k * n + c)] = power * task[c][t];
            }
            power *= delta / (k + 1) as f64;
        }
    }
    let b = DMatrix::from_fn(samples, m, |t, i| joint[i][t]);
    let coeffs = ridge_solve(&a, &b, lambda)?;
    // Term k is an m×n matrix, column-major: entry (i, c) at k·m·n + c·m + i.
    let mut terms = vec![0.0; order * m * n];
    for k in 0..order {
        for c in 0..n {
            for i in 0..m {
                terms[k * m * n + c * m + i] = coeffs[(k * n + c, i)];
            }
        }
    }
    Ok(terms)
}

/// The magnitudes a model file in the config's scalar holds: what core's decoder and
/// `Filter::new` accept ([`Real::LIMIT`], ±1e6 for f32), checked before encoding so that the
/// error can name the demo and the column instead of the file failing to load.
struct Range {
    scalar: &'static str,
}

impl Range {
    fn of(config: &Config) -> Self {
        let scalar = if config.scalar == "f64" { "f64" } else { "f32" };
        Self { scalar }
    }

    /// Whether `v`, rounded to the scalar, is a value the loader takes.
    fn holds(&self, v: f64) -> bool {
        if self.scalar == "f64" {
            f64::within_limit(v)
        } else {
            f32::within_limit(f32::from_f64(v))
        }
    }

    /// `v` rounded to the scalar (exactly, back in f64).
    fn round(&self, v: f64) -> f64 {
        if self.scalar == "f64" {
            v
        } else {
            f32::from_f64(v).to_f64()
        }
    }

    /// Whether `v`, rounded to the scalar, is finite: what a model value that is not state
    /// needs.
    fn finite(&self, v: f64) -> bool {
        self.round(v).is_finite()
    }

    /// Whether `v` (not zero) rounds to 0 in the scalar.
    fn zero(&self, v: f64) -> bool {
        self.round(v) == 0.0
    }

    fn describe_finite(&self) -> String {
        let largest = if self.scalar == "f64" {
            f64::MAX
        } else {
            f64::from(f32::MAX)
        };
        format!("what an {} model holds (±{})", self.scalar, sci(largest))
    }

    fn describe(&self) -> String {
        let limit = if self.scalar == "f64" {
            f64::LIMIT
        } else {
            f32::LIMIT.to_f64()
        };
        format!("the {} model's range ±{}", self.scalar, sci(limit))
    }
}

/// The largest |v| and its index (the first of equal ones); (0, 0) for none.
fn largest_abs(values: impl IntoIterator<Item = f64>) -> (f64, usize) {
    values
        .into_iter()
        .enumerate()
        .fold(
            (0.0, 0),
            |best, (k, v)| {
                if v.abs() > best.0 {
                    (v.abs(), k)
                } else {
                    best
                }
            },
        )
}

/// A demo value the model cannot hold: its weights could not either. With `missing_ok`, NaN
/// (an empty cell: a missing value) is not a value.
fn check_values(
    demo: &Demo,
    config: &Config,
    cols: &Columns,
    range: &Range,
    missing_ok: bool,
) -> Result<()> {
    for (space, values) in config.spaces.iter().zip(&cols.values) {
        for (column, v) in space.columns.iter().zip(values) {
            let bad = |x: f64| !(range.holds(x) || (missing_ok && x.is_nan()));
            if let Some(k) = v.iter().position(|&x| bad(x)) {
                return Err(Error::Range {
                    demo: demo.origin(),
                    message: format!(
                        "column `{column}`, {}: {} is beyond {}; check the units, or for a glitch",
                        demo.sample_at(k),
                        sci(v[k]),
                        range.describe()
                    ),
                });
            }
        }
    }
    Ok(())
}

/// A test demo value beyond the model scalar's range (±1e6 for f32), as for a training demo: a
/// glitch or a unit the model was not trained in, which the f64 baselines carry into their
/// figures (and which the f32 filter refuses past 3.4e38). Stricter than `tandem infer`, which
/// streams any value the scalar holds. Empty cells are missing values.
///
/// # Errors
/// [`Error::MissingColumn`]; [`Error::Range`] naming the demo, the column and the sample.
pub(crate) fn check_test_values(demo: &Demo, config: &Config) -> Result<()> {
    let cols = columns(demo, config)?;
    check_values(demo, config, &cols, &Range::of(config), true)
}

/// The noise and gate values the model file would hold, or an error naming the config key
/// that set a value the model cannot take (the encoder's own refusal names none). The LMO noise
/// is added to the state every sample, so it must lie within the state's range
/// (`noise.lmo = 1e30` trained, then every update overflowed); the others are not state (a
/// variance in the observed units², a gate on the NIS, a phase sd the predict clamps) and need
/// only be finite in the model's scalar.
fn check_noise(config: &Config, params: &Params<f64>, range: &Range) -> Result<()> {
    let refuse = |text: String| Err(Error::Training(format!("config `{}`: {text}", config.name)));
    if !range.holds(config.noise.lmo) {
        return refuse(format!(
            "noise.lmo = {} is beyond {} (it is added to the state every sample)",
            sci(config.noise.lmo),
            range.describe()
        ));
    }
    let finite = |key: &str, v: f64| {
        if range.finite(v) {
            Ok(())
        } else {
            refuse(format!(
                "{key} = {} is beyond {}",
                sci(v),
                range.describe_finite()
            ))
        }
    };
    finite("noise.phase", config.noise.phase)?;
    finite("filter.gate", config.filter.gate)?;
    // The bounds are the config's factors times the demos' own phase velocities.
    for (key, factor, bound, which) in [
        (
            "filter.phase_velocity_min",
            config.filter.phase_velocity_min,
            params.phase_velocity_min,
            "smallest",
        ),
        (
            "filter.phase_velocity_max",
            config.filter.phase_velocity_max,
            params.phase_velocity_max,
            "largest",
        ),
    ] {
        let problem = if !range.finite(bound) {
            format!("beyond {}", range.describe_finite())
        } else if bound > 0.0 && range.zero(bound) {
            format!("which is 0 in an {} model", range.scalar)
        } else {
            continue;
        };
        return refuse(format!(
            "{key} = {} gives a {which} phase velocity of {} per sample, {problem}",
            sci(factor),
            sci(bound)
        ));
    }
    let sd = params.noise.phase_velocity;
    if !range.finite(sd) {
        return refuse(format!(
            "noise.phase_velocity = {} gives a phase velocity sd of {} per sample, beyond {}",
            sci(config.noise.phase_velocity),
            sci(sd),
            range.describe_finite()
        ));
    }
    for (column, &r) in config
        .observed_columns()
        .iter()
        .zip(&params.measurement_variance)
    {
        // A variance must stay positive in the scalar too (1e-50 is 0 in f32).
        if range.zero(r) {
            let key = if config.noise.measurement.is_some() {
                "noise.measurement"
            } else {
                "noise.measurement_floor"
            };
            return refuse(format!(
                "{key} gives `{column}` a measurement variance of {}, which is 0 in an {} model; \
                 a variance must be positive",
                sci(r),
                range.scalar
            ));
        }
        if range.finite(r) {
            continue;
        }
        return refuse(match &config.noise.measurement {
            Some(_) => format!(
                "noise.measurement = {} for `{column}` is beyond {}",
                sci(r),
                range.describe_finite()
            ),
            None if r <= config.noise.measurement_floor => format!(
                "noise.measurement_floor = {} gives `{column}` a measurement variance of {}, \
                 beyond {}",
                sci(config.noise.measurement_floor),
                sci(r),
                range.describe_finite()
            ),
            None => format!(
                "noise.measurement_scale = {} gives `{column}` a measurement variance of {} \
                 (the scale times the fit's mean squared residual), beyond {}",
                sci(config.noise.measurement_scale),
                sci(r),
                range.describe_finite()
            ),
        });
    }
    Ok(())
}

/// Encodes `model` and decodes the bytes with the loader `inspect` and `infer` use, so that a
/// model training hands back always loads (the checks above name the cause when they can).
fn check_loadable(model: &Model) -> Result<()> {
    let bytes = model.file_bytes()?;
    match ModelFile::from_bytes(bytes, Path::new(&model.config.name)) {
        Ok(_) => Ok(()),
        Err(Error::Model { source, .. }) => Err(Error::Training(format!(
            "the trained model would not load: {source}"
        ))),
        Err(other) => Err(other),
    }
}

/// Trains a model (Algorithm 1, step 1 and the fits of §3 of DESIGN.md).
///
/// # Errors
/// [`Error::Usage`] for no demos; [`Error::Training`] for one; [`Error::MissingColumn`];
/// [`Error::TooShort`] for a demo with fewer samples than the largest basis; [`Error::Range`]
/// for a demo value, or a weight or LMO term fitted to a demo, beyond what the model's scalar
/// holds; [`Error::Training`] when a fit is singular or the model would not load for another
/// reason.
pub fn train(demos: &[Demo], config: &Config) -> Result<Model> {
    // What parsing checks, again for a config built or changed in code.
    config.check()?;
    if demos.is_empty() {
        return Err(Error::Usage("no training demos".into()));
    }
    let layout = layout(config);
    layout
        .validate()
        .map_err(|e| Error::Training(format!("layout: {e}")))?;
    // Before the fits, which can take minutes: names the model file has no room for.
    crate::model::Metadata::encoded(config)?;
    let (largest, largest_space) = config
        .spaces
        .iter()
        .map(|s| (s.basis, s.name.clone()))
        .max_by_key(|(b, _)| *b)
        .unwrap_or((1, String::new()));
    let n = layout.state_len();
    let range = Range::of(config);
    let mut states = Vec::with_capacity(demos.len());
    let mut residuals = vec![Vec::new(); config.spaces.len()];
    let mut lengths = Vec::with_capacity(demos.len());
    let mut phi_cache: Vec<Option<(usize, DMatrix<f64>)>> = vec![None; config.spaces.len()];
    for demo in demos {
        let t = demo.len();
        // A file of a header alone: said as infer and eval say it.
        if let (0, Some(path)) = (t, &demo.path) {
            return Err(Error::NoSamples { path: path.clone() });
        }
        if t < largest.max(2) {
            return Err(Error::TooShort {
                demo: demo.origin(),
                samples: t,
                space: largest_space,
                basis: largest,
            });
        }
        let cols = columns(demo, config)?;
        check_values(demo, config, &cols, &range, false)?;
        let mut x = vec![0.0; n];
        x[tandem_core::PHASE_VELOCITY] = 1.0 / (t - 1) as f64;
        for (g, space) in layout.spaces.iter().enumerate() {
            let phi = match &phi_cache[g] {
                Some((len, phi)) if *len == t => phi.clone(),
                _ => {
                    let phi = basis_matrix(&space.basis, t);
                    phi_cache[g] = Some((t, phi.clone()));
                    phi
                }
            };
            let y = DMatrix::from_fn(t, usize::from(space.dofs), |k, d| cols.values[g][d][k]);
            let w = ridge_solve(&phi, &y, config.ridge)?;
            let fitted = &phi * &w;
            let b = usize::from(space.basis.count);
            let offset = layout.weights_offset(g);
            let mut res = Vec::with_capacity(usize::from(space.dofs));
            let dofs = usize::from(space.dofs);
            for d in 0..dofs {
                let (weight, _) = largest_abs(w.column(d).iter().copied());
                if !range.holds(weight) {
                    let (value, k) = largest_abs(y.column(d).iter().copied());
                    return Err(Error::Range {
                        demo: demo.origin(),
                        message: format!(
                            "column `{}` (space `{}`): basis weights up to {}, beyond {}, from \
                             values up to {} ({}); check the units and for glitches, or raise \
                             `ridge` if the basis is badly conditioned",
                            config.spaces[g].columns[d],
                            config.spaces[g].name,
                            sci(weight),
                            range.describe(),
                            sci(value),
                            demo.sample_at(k)
                        ),
                    });
                }
                // Function after function within the space (see `Layout`).
                for j in 0..b {
                    x[offset + j * dofs + d] = w[(j, d)];
                }
                let mse = (0..t)
                    .map(|k| (fitted[(k, d)] - y[(k, d)]).powi(2))
                    .sum::<f64>()
                    / t as f64;
                res.push(mse);
            }
            residuals[g].push(res);
        }
        if let (Some(lmo), Some(tg), Some(jg)) = (&config.lmo, layout.task(), layout.joint()) {
            let terms = fit_lmo(
                &cols.values[tg],
                &cols.values[jg],
                usize::from(lmo.order),
                lmo.ridge,
            )?;
            let (term, at) = largest_abs(terms.iter().copied());
            if !range.holds(term) {
                // Term k is an m×n matrix, column-major (as `fit_lmo` writes it).
                let (m, term_len) = (cols.values[jg].len(), layout.lmo_term_len());
                let (order, c, i) = (at / term_len, at % term_len / m, at % m);
                return Err(Error::Range {
                    demo: demo.origin(),
                    message: format!(
                        "the LMO term {order} from `{}` to `{}` reaches {}, beyond {}; check the \
                         units of those columns and for glitches, or raise `lmo.ridge`",
                        config.spaces[tg].columns[c],
                        config.spaces[jg].columns[i],
                        sci(term),
                        range.describe()
                    ),
                });
            }
            layout.lmo_mut(&mut x).copy_from_slice(&terms);
        }
        states.push(x);
        lengths.push(t);
    }

    // Mean squared fit residual per dof, averaged over demos (eq. 30).
    let residual: Vec<Vec<f64>> = residuals
        .iter()
        .map(|per_demo| {
            let dofs = per_demo.first().map_or(0, Vec::len);
            (0..dofs)
                .map(|d| per_demo.iter().map(|r| r[d]).sum::<f64>() / per_demo.len() as f64)
                .collect()
        })
        .collect();
    let floor = config.noise.measurement_floor;
    let r: Vec<f64> = match &config.noise.measurement {
        Some(r) => r.clone(),
        None => layout
            .spaces
            .iter()
            .zip(&residual)
            .filter(|(s, _)| s.role == Role::Observed)
            .flat_map(|(_, r)| {
                r.iter()
                    .map(|v| (v * config.noise.measurement_scale).max(floor))
            })
            .collect(),
    };

    // After each demo's own checks, which name a file and row.
    if let [only] = demos {
        return Err(Error::Training(format!(
            "1 demo ({}): the filter's ensemble is made of the demos and members drawn from \
             their spread, which one demo does not have; train on at least 2",
            only.origin()
        )));
    }
    if let [first, rest @ ..] = states.as_slice() {
        if rest.iter().all(|x| x == first) {
            return Err(Error::Training(format!(
                "{} demos ({}, {}{}) give the same fitted state: copies of one demo? The \
                 filter's ensemble is made of the demos and members drawn from their spread, \
                 which copies do not have; train on at least 2 that differ",
                demos.len(),
                demos[0].origin(),
                demos[1].origin(),
                if demos.len() > 2 { ", …" } else { "" }
            )));
        }
    }
    let (mean, cov) = mean_and_covariance(&states);
    let e = config.ensemble.unwrap_or(demos.len()).max(2);
    let mut ensemble = initial_ensemble(&states, &mean, &cov, e, config.seed)?;
    start_one_step_early(&mut ensemble, &layout);
    if let Some(at) = ensemble.iter().position(|&v| !range.holds(v)) {
        return Err(Error::Training(format!(
            "ensemble member {} of {e} holds {}, beyond {}: members past the {} demos' own are \
             drawn from their spread, so set `ensemble` to at most {} or check the demos' units",
            at / n.max(1) + 1,
            sci(ensemble[at]),
            range.describe(),
            demos.len(),
            demos.len()
        )));
    }

    let velocities: Vec<f64> = lengths.iter().map(|&t| 1.0 / (t - 1) as f64).collect();
    let v_mean = velocities.iter().sum::<f64>() / velocities.len() as f64;
    let t_mean = lengths.iter().sum::<usize>() as f64 / lengths.len() as f64;
    let v_lo = velocities.iter().copied().fold(f64::INFINITY, f64::min);
    let v_hi = velocities.iter().copied().fold(0.0, f64::max);
    let params = Params {
        layout,
        members: e as u16,
        measurement_variance: heapless::Vec::from_slice(&r)
            .map_err(|_| Error::Training("too many observed dofs".into()))?,
        noise: Noise {
            phase: config.noise.phase,
            phase_velocity: config.noise.phase_velocity * v_mean / t_mean.sqrt(),
            lmo: config.noise.lmo,
        },
        phase_velocity_min: v_lo * config.filter.phase_velocity_min,
        phase_velocity_max: v_hi * config.filter.phase_velocity_max,
        gate: (config.filter.gate > 0.0).then_some(config.filter.gate),
        fusion: config.fusion(),
        seed: config.seed,
        // Within the config's bounds (1 Hz ..= 1 MHz), so within u32 in millihertz.
        rate_millihertz: Some((config.rate_hz * 1000.0).round() as u32),
        relaxation: (config.filter.relaxation > 0.0).then_some(config.filter.relaxation),
    };
    check_noise(config, &params, &range)?;
    params
        .validate()
        .map_err(|e| Error::Training(format!("parameters: {e}")))?;
    let model = Model {
        config: config.clone(),
        params,
        ensemble,
        demo_states: states,
        state_mean: mean,
        state_cov: cov,
        residual,
        demo_lengths: lengths,
    };
    check_loadable(&model)?;
    Ok(model)
}

/// Warnings on what training cannot fix in the demos: a space of four columns whose every row
/// is a unit quaternion (norm within 1 % of 1), with the sign of its largest component not the
/// same in every demo. q and −q are one rotation, but the ensemble averages the demos' values,
/// so the mean there, and the forecast, are no rotation at all.
pub fn quaternion_warnings(demos: &[Demo], config: &Config) -> Vec<String> {
    // Each demo's columns by space and dof, as training read them (by name in every demo).
    let Ok(cols) = demos
        .iter()
        .map(|d| columns(d, config))
        .collect::<Result<Vec<_>>>()
    else {
        return Vec::new();
    };
    let mut warnings = Vec::new();
    for (g, space) in config.spaces.iter().enumerate() {
        // The space's four columns of every demo, q[demo][component][sample].
        let q: Vec<&[Vec<f64>]> = cols.iter().map(|c| c.values[g].as_slice()).collect();
        if space.columns.len() != 4 || q.iter().any(|d| d.len() != 4) {
            continue;
        }
        let unit = q.iter().all(|d| {
            (0..d[0].len()).all(|k| {
                let norm = d.iter().map(|c| c[k] * c[k]).sum::<f64>().sqrt();
                !norm.is_finite() || (norm - 1.0).abs() <= 0.01
            })
        }) && demos.iter().any(|d| !d.is_empty());
        if !unit {
            continue;
        }
        // The component largest on average over every demo's rows, and each demo's sign of it.
        let mean_abs = |c: usize| -> f64 {
            let values: Vec<f64> = q
                .iter()
                .flat_map(|d| d[c].iter().copied())
                .filter(|v| v.is_finite())
                .collect();
            values.iter().map(|v| v.abs()).sum::<f64>() / values.len().max(1) as f64
        };
        let c = (0..4)
            .max_by(|&a, &b| mean_abs(a).total_cmp(&mean_abs(b)))
            .unwrap_or(0);
        let sums: Vec<f64> = q
            .iter()
            .map(|d| d[c].iter().filter(|v| v.is_finite()).sum())
            .collect();
        let side = |positive: bool| -> Vec<String> {
            demos
                .iter()
                .zip(&sums)
                .filter(|&(_, &sum)| if positive { sum > 0.0 } else { sum < 0.0 })
                .map(|(d, _)| d.origin())
                .collect()
        };
        let (above, below) = (side(true), side(false));
        if above.is_empty() || below.is_empty() {
            continue;
        }
        // The fewer side by name, a few of them.
        let (fewer, named) = if above.len() <= below.len() {
            (&above, "above")
        } else {
            (&below, "below")
        };
        let shown: Vec<String> = fewer.iter().take(3).cloned().collect();
        let more = fewer.len().saturating_sub(3);
        let column = &space.columns[c];
        warnings.push(format!(
            "space `{}` ({}): its rows are unit quaternions whose sign differs between demos ({} \
             of {} have {column} > 0, {} below 0: {}{} {named}): q and −q are one rotation, \
             but the model averages the demos' values, so its mean and forecast there are no \
             rotation; put every demo in one hemisphere (negate the rows whose {column} is \
             below 0, say) before training",
            space.name,
            space.columns.join(", "),
            above.len(),
            demos.len(),
            below.len(),
            shown.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            },
        ));
    }
    warnings
}

/// Puts every member one step before its demo's first sample: δ = −δ̇ and ℓ stepped back by
/// δ̇ (exact: ℓ holds a polynomial's Taylor terms). The filter predicts before it updates, so
/// the first sample (phase 0) then meets the members at δ = 0; starting them at δ = 0 put it at
/// δ = δ̇ instead, a lead of one sample that the members (all at the same phase) could only
/// explain by moving their weights.
fn start_one_step_early(ensemble: &mut [f64], layout: &Layout<f64>) {
    let n = layout.state_len();
    let (term, order) = (layout.lmo_term_len(), usize::from(layout.lmo_order));
    for x in ensemble.chunks_exact_mut(n.max(1)) {
        let velocity = x[tandem_core::PHASE_VELOCITY];
        x[tandem_core::PHASE] -= velocity;
        if order > 0 {
            tandem_core::taylor_step(layout.lmo_mut(x), term, order, -velocity);
        }
    }
}

fn mean_and_covariance(states: &[Vec<f64>]) -> (Vec<f64>, DMatrix<f64>) {
    let n = states.first().map_or(0, Vec::len);
    let d = states.len().max(1) as f64;
    let mean: Vec<f64> = (0..n)
        .map(|i| states.iter().map(|x| x[i]).sum::<f64>() / d)
        .collect();
    let mut cov = DMatrix::zeros(n, n);
    for x in states {
        let u = DVector::from_iterator(n, x.iter().zip(&mean).map(|(a, b)| a - b));
        cov += &u * u.transpose();
    }
    cov /= (states.len().saturating_sub(1)).max(1) as f64;
    (mean, cov)
}

/// Algorithm 1, step 1: one member per demo; with more demos than E, E of them evenly spaced
/// over the (sorted) demo list; with fewer, the rest drawn from N(μ, Σ) of the demos' states
/// with the config's seed (phase 0, phase velocity kept positive; `start_one_step_early` then
/// moves them one predict back).
fn initial_ensemble(
    states: &[Vec<f64>],
    mean: &[f64],
    cov: &DMatrix<f64>,
    e: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    let d = states.len();
    let n = mean.len();
    let mut ensemble = Vec::with_capacity(e * n);
    if e <= d {
        for j in 0..e {
            ensemble.extend_from_slice(&states[j * d / e]);
        }
        return Ok(ensemble);
    }
    for x in states {
        ensemble.extend_from_slice(x);
    }
    let scale = (cov.trace() / n.max(1) as f64).max(1e-300);
    let mut jittered = cov.clone();
    for i in 0..n {
        jittered[(i, i)] += 1e-9 * scale;
    }
    let l = jittered
        .cholesky()
        .ok_or_else(|| {
            Error::Training("demo state covariance is not positive semi-definite".into())
        })?
        .l();
    let mut rng = Pcg32::seed_from_u64(seed ^ 0x005e_ed0f_e45e_4b1e);
    let v_min = states
        .iter()
        .map(|x| x[tandem_core::PHASE_VELOCITY])
        .fold(f64::INFINITY, f64::min);
    for _ in d..e {
        let z = DVector::from_fn(n, |_, _| standard_normal::<f64, _>(&mut rng));
        let x = &l * z;
        let mut member: Vec<f64> = x.iter().zip(mean).map(|(a, b)| a + b).collect();
        member[tandem_core::PHASE] = 0.0;
        member[tandem_core::PHASE_VELOCITY] = member[tandem_core::PHASE_VELOCITY].max(0.5 * v_min);
        ensemble.extend_from_slice(&member);
    }
    Ok(ensemble)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit quaternions whose sign differs between demos (the handover data's baton: 36 of 95
    /// demos at q3 ≈ +1, 59 at −1) average to no rotation at all: a warning names the space,
    /// the component and the counts (the forecast had shown q3 at −0.25, then −1.86, without a
    /// word).
    #[test]
    fn unit_quaternions_of_both_signs_across_demos_get_a_warning() {
        let config = Config::built_in("handover").unwrap();
        let columns: Vec<String> = config.all_columns();
        let demo = |i: usize, sign: f64| {
            let samples = (0..20)
                .map(|k| {
                    let a = 0.01 * k as f64;
                    columns
                        .iter()
                        .map(|c| match c.as_str() {
                            "baton_q0" => sign * a.sin(),
                            "baton_q3" => sign * a.cos(),
                            c if c.ends_with("_q1") || c.ends_with("_q2") => 0.0,
                            c if c.ends_with("_q0") => 1.0,
                            _ => 0.1 * k as f64,
                        })
                        .collect()
                })
                .collect();
            Demo::new(format!("d{i}"), columns.clone(), samples)
        };
        let same: Vec<Demo> = (0..4).map(|i| demo(i, -1.0)).collect();
        assert_eq!(quaternion_warnings(&same, &config), Vec::<String>::new());
        let mixed: Vec<Demo> = (0..5)
            .map(|i| demo(i, if i < 2 { 1.0 } else { -1.0 }))
            .collect();
        let warnings = quaternion_warnings(&mixed, &config);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].starts_with(
                "space `baton-orientation` (baton_q0, baton_q1, baton_q2, baton_q3): its rows are \
                 unit quaternions whose sign differs between demos (2 of 5 have baton_q3 > 0, 3 \
                 below 0: d0, d1 above)"
            ),
            "{}",
            warnings[0]
        );
        // The taker's hand is not a quaternion (3 columns): nothing said of it.
        assert!(!warnings[0].contains("taker"));
    }

    #[test]
    fn one_demo_is_refused_since_the_ensemble_needs_their_spread() {
        // One demo gave E = 2 members a rounding apart: variances near 0 and collapsed
        // updates, with exit 0.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let Err(err) = train(&data.train[..1], &config) else {
            panic!("one demo trained");
        };
        let text = err.to_string();
        assert!(
            text.contains("1 demo") && text.contains("at least 2"),
            "{text}"
        );
        assert!(text.contains(&data.train[0].origin()), "{text}");
        train(&data.train[..2], &config).unwrap();
    }

    #[test]
    fn copies_of_one_demo_are_refused_as_one_demo_is() {
        // Three copies of one file trained without a word (members a rounding apart); `tandem
        // infer` then blamed the input's units for the collapsed updates.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let mut copies = vec![data.train[0].clone(); 3];
        for (i, d) in copies.iter_mut().enumerate() {
            d.name = format!("copy{i}");
        }
        let Err(err) = train(&copies, &config) else {
            panic!("copies trained");
        };
        let text = err.to_string();
        assert!(
            text.contains("3 demos") && text.contains("copy0") && text.contains("copy1"),
            "{text}"
        );
        assert!(text.contains("the same"), "{text}");
        // One that differs is enough.
        copies[2] = data.train[1].clone();
        train(&copies, &config).unwrap();
    }

    #[test]
    fn a_gate_or_phase_velocity_bound_the_scalar_cannot_take_names_its_key() {
        // They had given `training: encode: model parameter out of range`, naming no key.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        type Set = fn(&mut Config);
        let cases: [(Set, &str); 3] = [
            (
                |c| c.filter.gate = 1e-46,
                "filter.gate = 1e-46 passes 8e-22 % of the samples that fit the model",
            ),
            (
                |c| c.filter.phase_velocity_max = 1e300,
                "filter.phase_velocity_max = 1e300 gives a largest phase velocity of",
            ),
            (
                |c| c.filter.phase_velocity_min = 1e-60,
                "filter.phase_velocity_min = 1e-60 gives a smallest phase velocity of",
            ),
        ];
        for (set, needle) in cases {
            let mut config = Config::built_in("handwriting").unwrap();
            set(&mut config);
            let Err(err) = train(&data.train, &config) else {
                panic!("trained: {needle}");
            };
            let text = err.to_string();
            assert!(text.contains(needle), "`{needle}` not in: {text}");
        }
    }

    #[test]
    fn a_config_changed_in_code_is_checked_as_a_parsed_one() {
        // Three centres had been taken as [0, 1] without a word, where the parser refuses them.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let mut config = Config::built_in("handwriting").unwrap();
        config.spaces[1].centres = Some(vec![0.0, 0.5, 1.0]);
        let Err(err) = train(&data.train, &config) else {
            panic!("three centres trained");
        };
        let text = err.to_string();
        assert!(
            text.starts_with("<config handwriting>: ") && text.contains("centres has 3 values"),
            "{text}"
        );
    }

    #[test]
    fn noise_that_is_not_state_may_be_large() {
        // A measurement variance in µm² (2 mm sd) or a wide gate: not state, so not bound by
        // the state's ±1e6, only by what the scalar holds. They had been refused.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        type Set = fn(&mut Config);
        let cases: [Set; 3] = [
            |c| c.noise.measurement = Some(vec![4e6]),
            |c| c.noise.measurement_scale = 1e12,
            |c| c.filter.gate = 1e9,
        ];
        for set in cases {
            let mut config = Config::built_in("handwriting").unwrap();
            set(&mut config);
            train(&data.train, &config).unwrap();
        }
    }

    #[test]
    fn noise_beyond_the_range_names_its_key() {
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        type Set = fn(&mut Config);
        let cases: [(Set, &str); 8] = [
            (
                |c| c.noise.measurement = Some(vec![1e-50]),
                "noise.measurement gives `x` a measurement variance of 1e-50, which is 0 in an \
                 f32 model; a variance must be positive",
            ),
            (
                |c| c.noise.lmo = 1e30,
                "noise.lmo = 1e30 is beyond the f32 model's range ±1e6 (it is added to the \
                 state every sample)",
            ),
            (
                |c| c.noise.phase = 1e300,
                "noise.phase = 1e300 is beyond what an f32 model holds (±3.403e38)",
            ),
            (
                |c| c.noise.phase_velocity = 1e300,
                "noise.phase_velocity = 1e300 gives a phase velocity sd of ",
            ),
            (
                |c| c.noise.measurement_scale = 1e300,
                "noise.measurement_scale = 1e300 gives `x` a measurement variance of ",
            ),
            (
                |c| c.noise.measurement_floor = 1e300,
                "noise.measurement_floor = 1e300 gives `x` a measurement variance of 1e300, \
                 beyond what an f32 model holds (±3.403e38)",
            ),
            (
                |c| c.noise.measurement = Some(vec![1e300]),
                "noise.measurement = 1e300 for `x` is beyond what an f32 model holds (±3.403e38)",
            ),
            (
                |c| c.filter.gate = 1e300,
                "filter.gate = 1e300 is beyond what an f32 model holds (±3.403e38)",
            ),
        ];
        for (set, message) in cases {
            let mut config = Config::built_in("handwriting").unwrap();
            set(&mut config);
            let err = train(&data.train, &config).unwrap_err().to_string();
            assert!(err.contains(message), "{message}: {err}");
        }
    }

    #[test]
    fn a_model_the_loader_refuses_is_an_error() {
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let mut model = train(&data.train, &config).unwrap();
        check_loadable(&model).unwrap();
        // A weight past ±1e6 that no earlier check saw (here put in by hand).
        let last = model.ensemble.len() - 1;
        model.ensemble[last] = 2e6;
        let err = check_loadable(&model).unwrap_err().to_string();
        assert_eq!(
            err,
            "training: the trained model would not load: model parameter out of range"
        );
    }
}
