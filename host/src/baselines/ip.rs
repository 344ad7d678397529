//! Interaction Primitives (Amor et al. 2014) with the phase from DTW: Gaussian conditioning of
//! the demos' weight distribution on the observed prefix, one target space at a time (the
//! paper's "task only" O+T and "joint only" O+J rows of Table 3).
//!
//! # Cost
//!
//! With W_O observed and W_X target weights (P = W_O + W_X), M observed dofs of B_O basis
//! functions and a mean demo of T̄ samples, sample t costs O(T̄·M) for the DTW row plus
//! D_X·W_X²/2 for the output variances; a conditioning at sample t costs
//! (t+1)·(B_O² + M·B_O) for ΦᵀR⁻¹Φ and ΦᵀR⁻¹y, P² to form Λ and P³/3 for its Cholesky factor.
//! Every phase of the prefix moves with δ̂, so nothing carries over between conditionings, and
//! conditioning every sample of a T-sample demo is O(T²·B_O² + T·P³). Measured in release on
//! the `ur5` sizes (M = 3, B_O = 13, P = 66 for O+T and 93 for O+J) with 801-sample demos: a
//! conditioning at the last sample takes 0.4–0.5 ms, the DTW 10 µs per sample, a whole demo
//! 0.13–0.19 s at stride 1 and 0.04 s at stride 4. Debug builds are about 100× slower.

use super::{dot, space_dofs, DofWeights};
use crate::{dtw::OpenEndDtw, train::phase_of, Error, Model, Result};
use nalgebra::{DMatrix, DVector};
use tandem_core::{Basis, Role};

/// Ridge on the weight covariance, relative to its mean diagonal: Σ_w + λ·(tr Σ_w / P)·I. With
/// fewer demos than weights (45 demos, 66 or 93 weights on `ur5`) Σ_w is singular and the
/// information form needs Σ_w⁻¹; 1e-6 barely moves the directions the demos span and pins the
/// others to the mean, within √1e-6 = 0.1 % of a typical weight's spread.
pub const IP_RIDGE: f64 = 1e-6;

/// One step's estimate of the target space.
#[derive(Clone, Debug, PartialEq)]
pub struct IpOutput {
    /// Phase δ̂ of the last observed sample by open-end DTW against the mean demo.
    pub phase: f64,
    /// Mean per target dof at δ̂.
    pub mean: Vec<f64>,
    /// Variance per target dof at δ̂.
    pub var: Vec<f64>,
}

/// The weights of one space inside the conditioned vector [w_O, w_X].
#[derive(Clone, Debug)]
struct Group {
    basis: Basis<f64>,
    /// Local offset of each dof's weights.
    starts: Vec<usize>,
    /// Each dof's index in a sample (observed groups only).
    columns: Vec<usize>,
}

/// The target weights after conditioning: their mean and a triangular factor of the inverse of
/// their covariance, from which [`Posterior::eval`] gives any phase's mean and variance.
#[derive(Clone, Debug)]
pub struct Posterior {
    target: Group,
    mean: DVector<f64>,
    /// L_XX, the target block of the lower Cholesky factor of Λ = LLᵀ over [w_O, w_X]; the
    /// target covariance is (L_XX L_XXᵀ)⁻¹.
    factor: DMatrix<f64>,
}

impl Posterior {
    /// Mean and variance per target dof at `phase`.
    pub fn eval(&self, phase: f64) -> (Vec<f64>, Vec<f64>) {
        let b = usize::from(self.target.basis.count);
        let mut phi = vec![0.0; b];
        self.target.basis.eval(phase, &mut phi);
        let w = self.mean.len();
        self.target
            .starts
            .iter()
            .map(|&s| {
                let mean = dot(&phi, &self.mean.as_slice()[s..s + b]);
                // vᵀ (L Lᵀ)⁻¹ v = ‖L⁻¹ v‖², v holding φ in this dof's block.
                let mut v = DVector::zeros(w);
                v.rows_mut(s, b).copy_from_slice(&phi);
                let var = self
                    .factor
                    .solve_lower_triangular(&v)
                    .map_or(f64::NAN, |z| z.norm_squared());
                (mean, var)
            })
            .unzip()
    }
}

/// Interaction Primitives over the observed space(s) and one target space of a model.
#[derive(Clone, Debug)]
pub struct Ip {
    observed: Vec<Group>,
    target: Group,
    observed_len: usize,
    r: Vec<f64>,
    /// Σ_w⁻¹ of the ridged prior over [w_O, w_X].
    precision: DMatrix<f64>,
    /// Σ_w⁻¹ μ_w.
    information: DVector<f64>,
    /// The mean demo's observed trajectory on T̄ samples.
    reference: Vec<Vec<f64>>,
    prior: Posterior,
}

impl Ip {
    /// The IP of `model` restricted to its observed spaces and the space with role `target`
    /// (`Role::Task` for O+T, `Role::Joint` for O+J).
    ///
    /// # Errors
    /// [`Error::Usage`] when the model has no space with that role, or `target` is
    /// `Role::Observed`; [`Error::Training`] when the model's statistics do not match its layout
    /// or the ridged weight covariance is not positive definite.
    pub fn new(model: &Model, target: Role) -> Result<Self> {
        let layout = &model.params.layout;
        if target == Role::Observed {
            return Err(Error::Usage(
                "IP: the target is the space to infer, not the observed one".into(),
            ));
        }
        let tg = layout
            .spaces
            .iter()
            .position(|s| s.role == target)
            .ok_or_else(|| Error::Usage(format!("IP: the model has no {target:?} space")))?;
        let n = layout.state_len();
        if model.state_mean.len() != n || model.state_cov.shape() != (n, n) {
            return Err(Error::Training(format!(
                "IP: state statistics of {} entries with a {:?} covariance; the layout has N = {n}",
                model.state_mean.len(),
                model.state_cov.shape()
            )));
        }

        // The state indices of [w_O, w_X], and the groups over them.
        let mut index = Vec::new();
        let mut observed = Vec::new();
        let mut column = 0;
        for (g, space) in layout.spaces.iter().enumerate() {
            if space.role == Role::Observed {
                let dofs = usize::from(space.dofs);
                let mut o = group(space.basis, &space_dofs(layout, g), &mut index);
                o.columns = (column..column + dofs).collect();
                observed.push(o);
                column += dofs;
            }
        }
        let target = group(layout.spaces[tg].basis, &space_dofs(layout, tg), &mut index);

        let (mean, cov) = prior(model, &index);
        let chol = cov.cholesky().ok_or_else(|| {
            Error::Training("IP: the ridged weight covariance is not positive definite".into())
        })?;
        let precision = chol.inverse();
        let information = &precision * &mean;

        let samples = mean_length(&model.demo_lengths);
        let reference = (0..samples)
            .map(|k| mean_observed(&observed, &mean, phase_of(k, samples)))
            .collect();
        let mut ip = Self {
            observed_len: column,
            r: model.params.measurement_variance.to_vec(),
            observed,
            prior: Posterior {
                target: target.clone(),
                mean: DVector::zeros(0),
                factor: DMatrix::zeros(0, 0),
            },
            target,
            precision,
            information,
            reference,
        };
        ip.prior = ip.posterior(&[], 0.0).ok_or_else(|| {
            Error::Training("IP: the prior precision is not positive definite".into())
        })?;
        Ok(ip)
    }

    /// The mean demo's observed trajectory that the DTW matches against (T̄ samples).
    pub fn reference(&self) -> &[Vec<f64>] {
        &self.reference
    }

    /// The target weights conditioned on `prefix` (samples 0 ..= t of the observed dofs, NaN
    /// for a missing cell), sample k taken at phase `phase`·k/t. `None` when the posterior
    /// precision Λ is not positive definite (a non-finite `phase`).
    ///
    /// Information form: Λ = Σ_w⁻¹ + ΦᵀR⁻¹Φ, μ* = Λ⁻¹(Σ_w⁻¹μ_w + ΦᵀR⁻¹y), exact Gaussian
    /// conditioning without the (t+1)·M-square innovation matrix of the covariance form.
    pub fn posterior(&self, prefix: &[Vec<f64>], phase: f64) -> Option<Posterior> {
        let mut lambda = self.precision.clone();
        let mut eta = self.information.clone();
        let last = prefix.len().saturating_sub(1);
        for group in &self.observed {
            let b = usize::from(group.basis.count);
            let dofs = group.starts.len();
            // Gram matrices: rows where the whole space was measured, plus per dof the rows
            // where only some of it was (empty unless cells are missing).
            let mut full = DMatrix::zeros(b, b);
            let mut partial = vec![DMatrix::<f64>::zeros(0, 0); dofs];
            let mut rhs = vec![DVector::<f64>::zeros(b); dofs];
            let mut phi = DVector::zeros(b);
            for (k, row) in prefix.iter().enumerate() {
                group
                    .basis
                    .eval(phase * phase_of(k, last + 1), phi.as_mut_slice());
                let value = |d: usize| row.get(group.columns[d]).copied().unwrap_or(f64::NAN);
                let complete = (0..dofs).all(|d| value(d).is_finite());
                for d in 0..dofs {
                    let y = value(d);
                    if !y.is_finite() {
                        continue;
                    }
                    rhs[d].axpy(y, &phi, 1.0);
                    if !complete {
                        if partial[d].is_empty() {
                            partial[d] = DMatrix::zeros(b, b);
                        }
                        partial[d].ger(1.0, &phi, &phi, 1.0);
                    }
                }
                if complete {
                    full.ger(1.0, &phi, &phi, 1.0);
                }
            }
            for d in 0..dofs {
                let (s, inv_r) = (group.starts[d], 1.0 / self.r[group.columns[d]]);
                let mut block = lambda.view_mut((s, s), (b, b));
                block += &full * inv_r;
                if !partial[d].is_empty() {
                    block += &partial[d] * inv_r;
                }
                eta.rows_mut(s, b).axpy(inv_r, &rhs[d], 1.0);
            }
        }
        let chol = lambda.cholesky()?;
        let mean = chol.solve(&eta);
        let w = self.target_len();
        let at = mean.len() - w;
        let factor = chol.l().view((at, at), (w, w)).into_owned();
        Some(Posterior {
            target: Group {
                starts: self.target.starts.iter().map(|s| s - at).collect(),
                ..self.target.clone()
            },
            mean: mean.rows(at, w).into_owned(),
            factor,
        })
    }

    /// Runs over a demo's observed rows (M values each, layout order, NaN = missing): the DTW
    /// phase at every sample, the conditioning every `stride` samples (0 counts as 1), starting
    /// at sample 0. In between the posterior is held and evaluated at the current phase.
    pub fn run(&self, observed: &[Vec<f64>], stride: usize) -> Vec<IpOutput> {
        let stride = stride.max(1);
        let mut matcher = OpenEndDtw::new(self.reference.clone());
        let mut held = self.prior.clone();
        observed
            .iter()
            .enumerate()
            .map(|(t, row)| {
                let phase = matcher.push(row);
                if t % stride == 0 {
                    if let Some(p) = self.posterior(&observed[..=t], phase) {
                        held = p;
                    }
                }
                let (mean, var) = held.eval(phase);
                IpOutput { phase, mean, var }
            })
            .collect()
    }

    /// Observed dofs M.
    pub fn observed_len(&self) -> usize {
        self.observed_len
    }

    fn target_len(&self) -> usize {
        self.target.starts.len() * usize::from(self.target.basis.count)
    }
}

/// μ_w and Σ_w + ridge over the state entries `index` (the demos' statistics, [`IP_RIDGE`]).
fn prior(model: &Model, index: &[usize]) -> (DVector<f64>, DMatrix<f64>) {
    let p = index.len();
    let mean = DVector::from_fn(p, |i, _| model.state_mean[index[i]]);
    let mut cov = DMatrix::from_fn(p, p, |i, j| model.state_cov[(index[i], index[j])]);
    let ridge = IP_RIDGE * (cov.trace() / p.max(1) as f64).max(f64::MIN_POSITIVE);
    for i in 0..p {
        cov[(i, i)] += ridge;
    }
    (mean, cov)
}

/// A group over `dofs`, appending their state indices to `index`.
fn group(basis: Basis<f64>, dofs: &[DofWeights], index: &mut Vec<usize>) -> Group {
    let starts = dofs
        .iter()
        .map(|d| {
            let start = index.len();
            index.extend((0..d.len()).map(|j| d.at(j)));
            start
        })
        .collect();
    Group {
        basis,
        starts,
        columns: Vec::new(),
    }
}

/// The observed dofs' values φ(δ)ᵀ μ at `phase`, in sample order.
fn mean_observed(groups: &[Group], mean: &DVector<f64>, phase: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for g in groups {
        let b = usize::from(g.basis.count);
        let mut phi = vec![0.0; b];
        g.basis.eval(phase, &mut phi);
        out.extend(
            g.starts
                .iter()
                .map(|&s| dot(&phi, &mean.as_slice()[s..s + b])),
        );
    }
    out
}

/// T̄: the mean training length, rounded, at least 2.
fn mean_length(lengths: &[usize]) -> usize {
    let sum: usize = lengths.iter().sum();
    let mean = sum as f64 / lengths.len().max(1) as f64;
    (mean.round() as usize).max(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fixture;

    /// Exact conditioning in covariance form on the same ridged prior:
    /// μ* = μ + ΣΦᵀ(ΦΣΦᵀ + R)⁻¹(y − Φμ), Σ* = Σ − ΣΦᵀ(ΦΣΦᵀ + R)⁻¹ΦΣ.
    #[test]
    fn information_form_equals_the_covariance_form() {
        let model = fixture::model(2, 10, false);
        let ip = Ip::new(&model, Role::Joint).unwrap();
        let mut rng = fixture::Lcg(99);
        let demo = fixture::demo(&mut rng, 64, 0.01);
        let mut prefix = fixture::observed(&demo)[..12].to_vec();
        prefix[5][1] = f64::NAN; // one missing cell
        let phase = 0.2;
        let post = ip.posterior(&prefix, phase).unwrap();

        let l = &model.params.layout;
        // The observed and target spaces' weights, dof after dof (the order `Ip` keeps them in).
        let dof_major = |g: usize| {
            let s = l.spaces[g];
            (0..usize::from(s.dofs)).flat_map(move |d| {
                (0..usize::from(s.basis.count)).map(move |k| l.weight_index(g, d, k).unwrap())
            })
        };
        let index: Vec<usize> = dof_major(0).chain(dof_major(2)).collect();
        let (mean, cov) = prior(&model, &index);
        let p = mean.len();
        // Σ_w⁻¹ of the information form carries the ridged prior's condition number (2e7
        // here, P/IP_RIDGE at most): the two forms agree to about that many ulps.
        let eig = cov.clone().symmetric_eigenvalues();
        let tol = 1e-15 * eig.max() / eig.min();
        assert!(tol < 1e-7, "condition number {}", tol * 1e15);
        let rows: Vec<(usize, usize)> = (0..prefix.len())
            .flat_map(|k| (0..2).map(move |d| (k, d)))
            .filter(|&(k, d)| prefix[k][d].is_finite())
            .collect();
        let group = &ip.observed[0];
        let b = usize::from(group.basis.count);
        let mut phi_mat = DMatrix::zeros(rows.len(), p);
        let mut phi = vec![0.0; b];
        for (i, &(k, d)) in rows.iter().enumerate() {
            group.basis.eval(phase * k as f64 / 11.0, &mut phi);
            for j in 0..b {
                phi_mat[(i, group.starts[d] + j)] = phi[j];
            }
        }
        let y = DVector::from_iterator(rows.len(), rows.iter().map(|&(k, d)| prefix[k][d]));
        let r = DMatrix::from_diagonal(&DVector::from_iterator(
            rows.len(),
            rows.iter().map(|&(_, d)| ip.r[d]),
        ));
        let s = &phi_mat * &cov * phi_mat.transpose() + r;
        let gain = &cov * phi_mat.transpose() * s.try_inverse().unwrap();
        let mu = &mean + &gain * (y - &phi_mat * &mean);
        let sigma = &cov - &gain * &phi_mat * &cov;

        let at = p - post.mean.len();
        for i in 0..post.mean.len() {
            let e = (post.mean[i] - mu[at + i]).abs();
            assert!(e < tol * mu[at + i].abs().max(1.0), "weight {i}: {e}");
        }
        // Per-dof variance at a phase against φᵀ Σ*_XX φ.
        let tb = usize::from(ip.target.basis.count);
        let mut phi_t = vec![0.0; tb];
        ip.target.basis.eval(0.37, &mut phi_t);
        let (means, vars) = post.eval(0.37);
        for (d, &start) in post.target.starts.iter().enumerate() {
            let (mut m, mut v) = (0.0, 0.0);
            for a in 0..tb {
                m += phi_t[a] * mu[at + start + a];
                for c in 0..tb {
                    v += phi_t[a] * phi_t[c] * sigma[(at + start + a, at + start + c)];
                }
            }
            assert!(
                (means[d] - m).abs() < tol * m.abs().max(1.0),
                "dof {d}: {} vs {m}",
                means[d]
            );
            assert!((vars[d] - v).abs() < tol * v, "dof {d}: {} vs {v}", vars[d]);
        }
    }

    #[test]
    fn follows_a_new_demo_and_the_stride_only_holds() {
        let model = fixture::model(2, 40, false);
        let ip = Ip::new(&model, Role::Task).unwrap();
        assert_eq!(ip.observed_len(), 2);
        assert_eq!(ip.reference().len(), mean_length(&model.demo_lengths));
        let mut rng = fixture::Lcg(5);
        let demo = fixture::demo(&mut rng, 72, 0.01);
        let obs = fixture::observed(&demo);
        let every = ip.run(&obs, 1);
        let strided = ip.run(&obs, 4);
        assert_eq!(every.len(), 72);
        for (t, (a, b)) in every.iter().zip(&strided).enumerate() {
            assert_eq!(a.phase, b.phase);
            if t % 4 == 0 {
                assert_eq!(a, b, "t {t}");
            }
        }
        let phases: Vec<f64> = every.iter().map(|o| o.phase).collect();
        assert_eq!(phases[71], 1.0);
        assert!(crate::metrics::phase_mae(&phases) < 0.05);
        assert!(every.iter().all(|o| o.var.iter().all(|v| *v > 0.0)));

        // At the last sample δ̂ = 1, so the prefix's phases are the true ones: the posterior
        // trajectory is close to the demo's own basis fit, far closer than the prior.
        let basis = model.params.layout.spaces[1].basis;
        let phi = crate::train::basis_matrix(&basis, 72);
        let y = DMatrix::from_fn(72, 2, |k, d| demo.samples[k][2 + d]);
        let own = (phi.transpose() * &phi)
            .cholesky()
            .unwrap()
            .solve(&(phi.transpose() * y));
        let last = ip.posterior(&obs, 1.0).unwrap();
        let (mut err_ip, mut err_prior) = (0.0, 0.0);
        for k in 0..72 {
            let s = phase_of(k, 72);
            let (m, _) = last.eval(s);
            let (p, _) = ip.prior.eval(s);
            for d in 0..2 {
                let fit: f64 = (0..6).map(|j| phi[(k, j)] * own[(j, d)]).sum();
                err_ip += (m[d] - fit).abs() / 144.0;
                err_prior += (p[d] - fit).abs() / 144.0;
            }
        }
        assert!(err_ip < 0.2 * err_prior, "{err_ip} vs {err_prior}");
    }

    #[test]
    fn observed_target_is_refused() {
        let model = fixture::model(0, 6, false);
        assert!(matches!(
            Ip::new(&model, Role::Observed),
            Err(Error::Usage(_))
        ));
        assert!(matches!(Ip::new(&model, Role::Other), Err(Error::Usage(_))));
        assert!(Ip::new(&model, Role::Joint).is_ok());
    }
}
