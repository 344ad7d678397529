//! The EKF of Bayesian Interaction Primitives (Campbell & Ben Amor 2017) on tandem's state
//! x = [δ, δ̇, ℓ, w] and models: one Gaussian N(x̂, P) with a full N×N covariance in place of
//! the ensemble, the predict of eq. 22 linearised about the mean, and the analytic Jacobian of
//! h(x) = φ_O(δ)ᵀ w_O.
//!
//! A step costs O(N²·M) (the Joseph update) plus O(N·o·m·n) for the predict's covariance.

use super::{dot, observed_dofs, space_dofs, DofWeights};
use crate::{Error, Model, Result};
use nalgebra::{DMatrix, DVector};
use tandem_core::{fuse_dof, taylor_step, Layout, PHASE, PHASE_VELOCITY};

/// Diagonal added to the demos' state covariance, relative to its mean diagonal: the phase row
/// of that covariance is exactly zero (every demo starts at δ = 0).
pub const EKF_JITTER: f64 = 1e-9;

/// One step's estimates, each as (mean per dof, variance per dof); empty for a space the model
/// does not have.
#[derive(Clone, Debug, PartialEq)]
pub struct EkfOutput {
    /// Phase δ̂.
    pub phase: f64,
    /// Its variance.
    pub phase_var: f64,
    /// Task-space target ξ^T = φ_T(δ)ᵀ w_T (eq. 31).
    pub task: (Vec<f64>, Vec<f64>),
    /// Joint-space estimate ξ^J = φ_J(δ)ᵀ w_J (eq. 32).
    pub joint: (Vec<f64>, Vec<f64>),
    /// ξ^J* = L ξ^T through the LMO (eq. 33); empty without an LMO.
    pub mapped: (Vec<f64>, Vec<f64>),
    /// Per joint, ξ^J fused with ξ^J* by [`fuse_dof`] (eq. 7); ξ^J itself without an LMO.
    pub fused: (Vec<f64>, Vec<f64>),
}

/// A sparse row vector: (state index, value); an index may repeat (the values add).
type Row = Vec<(usize, f64)>;

/// Where the LMO terms sit and their shape.
#[derive(Clone, Copy, Debug)]
struct Lmo {
    start: usize,
    /// Joint dofs m.
    m: usize,
    /// Task dofs n.
    n: usize,
    order: usize,
}

/// An extended Kalman filter over a model's state.
#[derive(Clone, Debug)]
pub struct Ekf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    r: Vec<f64>,
    /// Process variances on δ, δ̇ and every LMO entry.
    q: [f64; 3],
    velocity_range: (f64, f64),
    gate: Option<f64>,
    observed: Vec<DofWeights>,
    task: Vec<DofWeights>,
    joint: Vec<DofWeights>,
    lmo: Option<Lmo>,
}

impl Ekf {
    /// The filter at the start of a demo: mean = the demos' mean state (phase 0), covariance =
    /// their covariance plus [`EKF_JITTER`] times its mean diagonal.
    ///
    /// # Errors
    /// As [`Ekf::with_prior`].
    pub fn new(model: &Model) -> Result<Self> {
        let n = model.state_cov.nrows();
        let mut cov = model.state_cov.clone();
        let jitter = EKF_JITTER * (cov.trace() / n.max(1) as f64).max(f64::MIN_POSITIVE);
        for i in 0..n {
            cov[(i, i)] += jitter;
        }
        let mut mean = model.state_mean.clone();
        if let Some(phase) = mean.get_mut(PHASE) {
            *phase = 0.0;
        }
        Self::with_prior(model, &mean, cov)
    }

    /// The filter of `model` from the prior N(`mean`, `cov`).
    ///
    /// # Errors
    /// [`Error::Training`] when `mean` or `cov` does not have the layout's N, or R not one
    /// variance per observed dof.
    pub fn with_prior(model: &Model, mean: &[f64], cov: DMatrix<f64>) -> Result<Self> {
        let params = &model.params;
        let layout = &params.layout;
        let n = layout.state_len();
        if mean.len() != n || cov.shape() != (n, n) {
            return Err(Error::Training(format!(
                "EKF: prior of {} entries with a {:?} covariance, the layout has N = {n}",
                mean.len(),
                cov.shape()
            )));
        }
        let observed = observed_dofs(layout);
        if params.measurement_variance.len() != observed.len() {
            return Err(Error::Training(format!(
                "EKF: {} measurement variances for {} observed dofs",
                params.measurement_variance.len(),
                observed.len()
            )));
        }
        let dofs_of = |g: Option<usize>| g.map_or_else(Vec::new, |g| space_dofs(layout, g));
        let lmo = layout.lmo_shape().map(|(m, n, order)| Lmo {
            start: lmo_start(layout),
            m,
            n,
            order,
        });
        let noise = params.noise;
        Ok(Self {
            x: DVector::from_column_slice(mean),
            p: cov,
            r: params.measurement_variance.to_vec(),
            q: [
                noise.phase * noise.phase,
                noise.phase_velocity * noise.phase_velocity,
                noise.lmo * noise.lmo,
            ],
            velocity_range: (params.phase_velocity_min, params.phase_velocity_max),
            gate: params.gate,
            observed,
            task: dofs_of(layout.task()),
            joint: dofs_of(layout.joint()),
            lmo,
        })
    }

    /// The state mean x̂.
    pub fn mean(&self) -> &DVector<f64> {
        &self.x
    }

    /// The state covariance P.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// One control tick, as the EnKF's: predict, then update on `sample` (the M observed dofs
    /// in layout order; non-finite cells are missing), or predict only for `None`; then the
    /// outputs.
    ///
    /// # Panics
    /// When `sample` does not hold M values.
    pub fn step(&mut self, sample: Option<&[f64]>) -> EkfOutput {
        self.predict();
        if let Some(values) = sample {
            self.update(values);
        }
        self.estimate()
    }

    /// The predict (eq. 22) on the mean, x̂ ← g(x̂): δ ← clamp(δ + δ̇, 0, 1), δ̇ clamped to the
    /// model's range, the LMO Taylor step over the phase advance (eq. 15); and P ← G P Gᵀ + Q
    /// with G = ∂g/∂x at the old mean. The clamp of δ̇ projects the mean only; G is that of the
    /// unclamped velocity.
    pub fn predict(&mut self) {
        let mut x = self.x.clone();
        let rows = self.transition(&mut x);
        self.x = x;
        // G differs from I in a few rows only: P Gᵀ by columns, then G (P Gᵀ) by rows, in place.
        propagate(&mut self.p, &rows);
        self.p[(PHASE, PHASE)] += self.q[0];
        self.p[(PHASE_VELOCITY, PHASE_VELOCITY)] += self.q[1];
        if let Some(l) = self.lmo {
            for i in l.start..l.start + l.order * l.m * l.n {
                self.p[(i, i)] += self.q[2];
            }
        }
    }

    /// The measurement update on the present (finite) cells of `sample`, without a predict.
    /// Nothing changes when no cell is present, S is not positive definite, or the normalised
    /// innovation squared νᵀS⁻¹ν exceeds the model's gate (as the EnKF treats an outlier).
    ///
    /// # Panics
    /// When `sample` does not hold M values.
    pub fn update(&mut self, sample: &[f64]) {
        assert_eq!(sample.len(), self.observed.len(), "EKF sample length");
        let rows: Vec<(f64, f64, Row)> = self
            .observed
            .iter()
            .enumerate()
            .filter(|(d, _)| sample[*d].is_finite())
            .map(|(d, dof)| {
                let (h, row) = dof_row(&self.x, dof);
                (sample[d] - h, self.r[d], row)
            })
            .collect();
        if rows.is_empty() {
            return;
        }
        let (n, k) = (self.x.len(), rows.len());
        // Uᵀ = P Hᵀ (H sparse), S = H P Hᵀ + R.
        let mut ut = DMatrix::zeros(n, k);
        for (i, (_, _, row)) in rows.iter().enumerate() {
            for &(c, v) in row {
                ut.column_mut(i).axpy(v, &self.p.column(c), 1.0);
            }
        }
        let s = DMatrix::from_fn(k, k, |i, j| {
            let hph: f64 = rows[j].2.iter().map(|&(c, v)| v * ut[(c, i)]).sum();
            hph + if i == j { rows[i].1 } else { 0.0 }
        });
        let Some(chol) = s.cholesky() else {
            return;
        };
        let nu = DVector::from_iterator(k, rows.iter().map(|r| r.0));
        if let Some(gate) = self.gate {
            let nis = chol
                .l()
                .solve_lower_triangular(&nu)
                .map(|z| z.norm_squared());
            if !nis.is_some_and(|v| v <= gate) {
                return;
            }
        }
        // K = P Hᵀ S⁻¹.
        let gain = chol.solve(&ut.transpose()).transpose();
        self.x.gemv(1.0, &gain, &nu, 1.0);
        // Joseph form, P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ: it holds for any gain and keeps P
        // symmetric positive semi-definite, where P − KHP loses both to rounding over hundreds
        // of updates of nearly degenerate weights. Evaluated in place in O(N²M), without the
        // N×N matrix I − KH: A = P − K U, then A + (K R − A Hᵀ) Kᵀ.
        let kt = gain.transpose();
        self.p.gemm(-1.0, &gain, &ut.transpose(), 1.0);
        let mut c = DMatrix::zeros(n, k);
        for (i, (_, r, row)) in rows.iter().enumerate() {
            let mut col = c.column_mut(i);
            col.axpy(*r, &gain.column(i), 0.0);
            for &(s, v) in row {
                col.axpy(-v, &self.p.column(s), 1.0);
            }
        }
        self.p.gemm(1.0, &c, &kt, 1.0);
        symmetrise(&mut self.p);
    }

    /// The outputs at the current mean, variances by the linearisation J P Jᵀ.
    pub fn estimate(&self) -> EkfOutput {
        let task: Vec<(f64, Row)> = self.task.iter().map(|d| dof_row(&self.x, d)).collect();
        let joint: Vec<(f64, Row)> = self.joint.iter().map(|d| dof_row(&self.x, d)).collect();
        let mapped = self.mapped_rows(&task);
        let moments = |rows: &[(f64, Row)]| -> (Vec<f64>, Vec<f64>) {
            rows.iter().map(|(v, row)| (*v, quad(&self.p, row))).unzip()
        };
        let (task, joint, mapped) = (moments(&task), moments(&joint), moments(&mapped));
        let fused = if mapped.0.is_empty() {
            joint.clone()
        } else {
            (0..joint.0.len().min(mapped.0.len()))
                .map(|i| fuse_dof(joint.0[i], joint.1[i], mapped.0[i], mapped.1[i]))
                .unzip()
        };
        EkfOutput {
            phase: self.x[PHASE],
            phase_var: self.p[(PHASE, PHASE)],
            task,
            joint,
            mapped,
            fused,
        }
    }

    /// Advances `x` by the predict's mean map g and returns the rows of G = ∂g/∂x (at the
    /// `x` given) that differ from the identity's.
    fn transition(&self, x: &mut DVector<f64>) -> Vec<(usize, Row)> {
        let (phase, velocity) = (x[PHASE], x[PHASE_VELOCITY]);
        let raw = phase + velocity;
        let next = raw.clamp(0.0, 1.0);
        // ∂δ'/∂δ = ∂δ'/∂δ̇ = 1 inside [0, 1], 0 where the clamp holds δ'.
        let slope = if raw > 0.0 && raw < 1.0 { 1.0 } else { 0.0 };
        x[PHASE] = next;
        x[PHASE_VELOCITY] = velocity.clamp(self.velocity_range.0, self.velocity_range.1);
        let mut rows = vec![(PHASE, vec![(PHASE, slope), (PHASE_VELOCITY, slope)])];
        let Some(l) = self.lmo else {
            return rows;
        };
        // eq. 15: term k ← Σ_i term (k+i) Δ^i/i!, Δ = δ' − δ.
        let (term, delta) = (l.m * l.n, next - phase);
        let terms = &mut x.as_mut_slice()[l.start..l.start + l.order * term];
        taylor_step(terms, term, l.order, delta);
        for k in 0..l.order {
            for e in 0..term {
                let mut row = Vec::with_capacity(l.order - k + 2);
                let mut coeff = 1.0;
                for i in 0..l.order - k {
                    row.push((l.start + (k + i) * term + e, coeff));
                    coeff *= delta / (i + 1) as f64;
                }
                // ∂(term k)/∂Δ is the stepped term k+1; ∂Δ/∂δ = slope − 1, ∂Δ/∂δ̇ = slope.
                if k + 1 < l.order {
                    let d = terms[(k + 1) * term + e];
                    row.push((PHASE, d * (slope - 1.0)));
                    row.push((PHASE_VELOCITY, d * slope));
                }
                rows.push((l.start + k * term + e, row));
            }
        }
        rows
    }

    /// ξ^J*_i = Σ_c L_ic ξ^T_c and its gradient, from the task values and gradients.
    fn mapped_rows(&self, task: &[(f64, Row)]) -> Vec<(f64, Row)> {
        let Some(l) = self.lmo else {
            return Vec::new();
        };
        if self.joint.is_empty() || task.len() != l.n {
            return Vec::new();
        }
        (0..l.m)
            .map(|i| {
                let mut value = 0.0;
                let mut row = Row::new();
                for (c, (xi, grad)) in task.iter().enumerate() {
                    // L is column-major: L_ic at c·m + i (core's layout).
                    let at = l.start + c * l.m + i;
                    let lic = self.x[at];
                    value += lic * xi;
                    row.push((at, *xi));
                    row.extend(grad.iter().map(|&(s, v)| (s, lic * v)));
                }
                (value, row)
            })
            .collect()
    }
}

/// Index of the first LMO entry: the LMO terms end where the weights begin.
fn lmo_start(layout: &Layout<f64>) -> usize {
    layout.weights_offset(0) - layout.lmo_len()
}

/// A dof's value φ(δ)ᵀ w at the state's phase and its gradient: ∂/∂δ = dφ/dδᵀ w, ∂/∂w = φ.
fn dof_row(x: &DVector<f64>, dof: &DofWeights) -> (f64, Row) {
    let b = dof.len();
    let (mut phi, mut dphi) = (vec![0.0; b], vec![0.0; b]);
    dof.basis
        .eval_with_derivative(x[PHASE], &mut phi, &mut dphi);
    let w: Vec<f64> = (0..b).map(|j| x[dof.at(j)]).collect();
    let mut row = Vec::with_capacity(b + 1);
    row.push((PHASE, dot(&dphi, &w)));
    row.extend(phi.iter().enumerate().map(|(j, &v)| (dof.at(j), v)));
    (dot(&phi, &w), row)
}

/// J P Jᵀ for a sparse row J.
fn quad(p: &DMatrix<f64>, row: &Row) -> f64 {
    row.iter()
        .map(|&(a, va)| va * row.iter().map(|&(b, vb)| vb * p[(a, b)]).sum::<f64>())
        .sum()
}

/// P ← G P Gᵀ for G = I with `rows` replaced (row r of G is Σ_s v·e_sᵀ over its entries).
/// Each new column (then row) is built from the old ones before any is written back.
fn propagate(p: &mut DMatrix<f64>, rows: &[(usize, Row)]) {
    let n = p.nrows();
    let columns: Vec<DVector<f64>> = rows
        .iter()
        .map(|(_, row)| {
            let mut col = DVector::zeros(n);
            for &(s, v) in row {
                col.axpy(v, &p.column(s), 1.0);
            }
            col
        })
        .collect();
    for ((r, _), col) in rows.iter().zip(&columns) {
        p.set_column(*r, col);
    }
    let new_rows: Vec<Vec<f64>> = rows
        .iter()
        .map(|(_, row)| {
            let mut out = vec![0.0; n];
            for &(s, v) in row {
                for (j, o) in out.iter_mut().enumerate() {
                    *o += v * p[(s, j)];
                }
            }
            out
        })
        .collect();
    for ((r, _), row) in rows.iter().zip(&new_rows) {
        for (j, &v) in row.iter().enumerate() {
            p[(*r, j)] = v;
        }
    }
}

/// P ← (P + Pᵀ)/2 in place.
fn symmetrise(p: &mut DMatrix<f64>) {
    for j in 0..p.ncols() {
        for i in j + 1..p.nrows() {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fixture;

    const MAX_ERROR: f64 = 1e-9;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
    }

    /// With the phase and its velocity known exactly (zero variance, no process noise), h is
    /// linear in w and the EKF must be the Kalman filter on the weights.
    #[test]
    fn equals_the_exact_kalman_filter_when_the_phase_is_known() {
        let mut model = fixture::model(0, 10, true);
        model.params.noise.phase_velocity = 0.0;
        let n = model.n();
        let mut cov = model.state_cov.clone();
        for i in 0..n {
            for j in [PHASE, PHASE_VELOCITY] {
                cov[(i, j)] = 0.0;
                cov[(j, i)] = 0.0;
            }
            cov[(i, i)] += 1e-6;
        }
        cov[(PHASE, PHASE)] = 0.0;
        cov[(PHASE_VELOCITY, PHASE_VELOCITY)] = 0.0;
        let mut ekf = Ekf::with_prior(&model, &model.state_mean, cov.clone()).unwrap();

        // The KF over w alone (indices 2..N), H_t with φ_O(δ_t) in each observed dof's block.
        let w0 = 2;
        let mut w = DVector::from_column_slice(&model.state_mean[w0..]);
        let mut p = cov.view((w0, w0), (n - w0, n - w0)).into_owned();
        let velocity = model.state_mean[PHASE_VELOCITY];
        let observed = observed_dofs(&model.params.layout);
        let r = model.params.measurement_variance.to_vec();
        let mut rng = fixture::Lcg(3);
        let obs = fixture::observed(&fixture::demo(&mut rng, 60, 0.01));
        let mut phase = 0.0;
        for (t, row) in obs.iter().take(40).enumerate() {
            let mut row = row.clone();
            if t == 7 {
                row[1] = f64::NAN;
            }
            let out = ekf.step(Some(&row));
            phase = f64::min(phase + velocity, 1.0);
            let present: Vec<usize> = (0..2).filter(|&d| row[d].is_finite()).collect();
            let mut h = DMatrix::zeros(present.len(), n - w0);
            for (i, &d) in present.iter().enumerate() {
                let dof = observed[d];
                let mut phi = vec![0.0; dof.len()];
                dof.basis.eval(phase, &mut phi);
                for (j, v) in phi.iter().enumerate() {
                    h[(i, dof.at(j) - w0)] = *v;
                }
            }
            let y = DVector::from_iterator(present.len(), present.iter().map(|&d| row[d]));
            let rm = DMatrix::from_diagonal(&DVector::from_iterator(
                present.len(),
                present.iter().map(|&d| r[d]),
            ));
            let s = &h * &p * h.transpose() + rm;
            let k = &p * h.transpose() * s.try_inverse().unwrap();
            w += &k * (y - &h * &w);
            p = &p - &k * &h * &p;

            assert!(close(out.phase, phase, 1e-12), "t {t}");
            for i in 0..n - w0 {
                assert!(close(ekf.x[w0 + i], w[i], MAX_ERROR), "t {t} w {i}");
                for j in 0..n - w0 {
                    let (a, b) = (ekf.p[(w0 + i, w0 + j)], p[(i, j)]);
                    assert!(close(a, b, MAX_ERROR), "t {t} P {i},{j}: {a} vs {b}");
                }
            }
            // The joint output is φ_Jᵀ w with variance φ_Jᵀ P φ_J.
            let dof = ekf.joint[0];
            let mut phi = vec![0.0; dof.len()];
            dof.basis.eval(phase, &mut phi);
            let o = |j: usize| dof.at(j) - w0;
            let mean: f64 = (0..dof.len()).map(|j| phi[j] * w[o(j)]).sum();
            let var: f64 = (0..dof.len())
                .flat_map(|a| (0..dof.len()).map(move |b| (a, b)))
                .map(|(a, b)| phi[a] * phi[b] * p[(o(a), o(b))])
                .sum();
            assert!(close(out.joint.0[0], mean, MAX_ERROR));
            assert!(close(out.joint.1[0], var, MAX_ERROR));
            assert_eq!(out.fused, out.joint);
        }
    }

    fn dense(rows: &[(f64, Row)], n: usize) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(rows.len(), n);
        for (i, (_, row)) in rows.iter().enumerate() {
            for &(c, v) in row {
                j[(i, c)] += v;
            }
        }
        j
    }

    /// The analytic Jacobians (G of the predict, H and the outputs' J) against central
    /// differences, on a model with an order-3 LMO.
    #[test]
    fn jacobians_match_finite_differences() {
        let model = fixture::model(3, 10, false);
        let mut ekf = Ekf::new(&model).unwrap();
        let n = model.n();
        ekf.x[PHASE] = 0.4;
        ekf.x[PHASE_VELOCITY] = 0.02;
        let h = 1e-6;
        let x0 = ekf.x.clone();
        let mut g = DMatrix::identity(n, n);
        for (r, row) in ekf.transition(&mut x0.clone()) {
            g.row_mut(r).fill(0.0);
            for (c, v) in row {
                g[(r, c)] += v;
            }
        }
        let outputs = |ekf: &Ekf, x: &DVector<f64>| -> Vec<(f64, Row)> {
            let task: Vec<_> = ekf.task.iter().map(|d| dof_row(x, d)).collect();
            let mut probe = ekf.clone();
            probe.x = x.clone();
            let mapped = probe.mapped_rows(&task);
            let mut all: Vec<_> = ekf.observed.iter().map(|d| dof_row(x, d)).collect();
            all.extend(task);
            all.extend(ekf.joint.iter().map(|d| dof_row(x, d)));
            all.extend(mapped);
            all
        };
        let jac = dense(&outputs(&ekf, &x0), n);
        for c in 0..n {
            let (mut hi, mut lo) = (x0.clone(), x0.clone());
            hi[c] += h;
            lo[c] -= h;
            let (out_hi, out_lo) = (outputs(&ekf, &hi), outputs(&ekf, &lo));
            for (i, (a, b)) in out_hi.iter().zip(&out_lo).enumerate() {
                let fd = (a.0 - b.0) / (2.0 * h);
                assert!(
                    (fd - jac[(i, c)]).abs() < 1e-6,
                    "output {i}, column {c}: {fd}"
                );
            }
            ekf.transition(&mut hi);
            ekf.transition(&mut lo);
            for r in 0..n {
                let fd = (hi[r] - lo[r]) / (2.0 * h);
                assert!(
                    (fd - g[(r, c)]).abs() < 1e-6,
                    "G {r},{c}: {fd} vs {}",
                    g[(r, c)]
                );
            }
        }
    }

    #[test]
    fn tracks_a_new_demo_with_a_valid_covariance() {
        let model = fixture::model(2, 12, false);
        let mut ekf = Ekf::new(&model).unwrap();
        let mut rng = fixture::Lcg(5);
        let demo = fixture::demo(&mut rng, 72, 0.01);
        let obs = fixture::observed(&demo);
        let mut last = ekf.estimate();
        for row in &obs {
            last = ekf.step(Some(row));
        }
        assert!((last.phase - 1.0).abs() < 0.05, "phase {}", last.phase);
        let truth = &demo.samples[71];
        for (d, (m, v)) in last.fused.0.iter().zip(&last.fused.1).enumerate() {
            assert!(
                (m - truth[4 + d]).abs() < 0.1,
                "joint {d}: {m} vs {}",
                truth[4 + d]
            );
            assert!(*v > 0.0 && v.is_finite());
        }
        assert_eq!(last.mapped.0.len(), 3);
        let p = ekf.covariance();
        assert_eq!(p, &p.transpose());
        let smallest = p.clone().symmetric_eigenvalues().min();
        assert!(smallest > -1e-12 * p.trace(), "λ_min {smallest}");
        // A missing sample is predict only.
        let before = ekf.mean()[PHASE];
        let out = ekf.step(None);
        assert!(out.phase >= before);
    }
}
