//! Builders shared by the integration tests: layouts, parameters, a synthetic demo family and
//! the ensemble trained from it (ridge fit, LMO by finite differences, DESIGN.md §3), and bit
//! comparisons of outputs.

// Each test binary uses its own part of this module.
#![allow(dead_code)]

use rand_core::{RngCore, SeedableRng};
use std::{
    collections::HashMap,
    sync::{Mutex, OnceLock},
};
use tandem_core::{
    Basis, Estimate, Filter, Fusion, Layout, Noise, Output, Params, Pcg32, Real, Role, Space,
    Status,
};

/// Host buffers: ensemble E·N, innovations E·M, gain M·N.
pub type Vecs<T> = (Vec<T>, Vec<T>, Vec<T>);
/// A filter over host buffers.
pub type VecFilter<T, R = Pcg32> = Filter<T, Vecs<T>, R>;

/// One space of `dofs` dofs with `count` Gaussians of variance `width` on [0, 1].
pub fn space<T: Real>(role: Role, dofs: u16, count: u16, width: f64) -> Space<T> {
    Space {
        role,
        dofs,
        basis: Basis::new(count, T::from_f64(width)),
    }
}

/// A layout of these spaces, in order.
pub fn layout<T: Real>(spaces: &[Space<T>], lmo_order: u8) -> Layout<T> {
    Layout {
        spaces: heapless::Vec::from_slice(spaces).expect("at most MAX_SPACES spaces"),
        lmo_order,
    }
}

/// Filter settings in f64, converted to the filter's scalar by [`Settings::params`].
#[derive(Clone, Debug)]
pub struct Settings {
    /// Measurement variance per observed dof.
    pub r: Vec<f64>,
    /// Process noise standard deviations: phase, phase velocity, LMO entries.
    pub noise: [f64; 3],
    /// Phase-velocity range.
    pub velocity: (f64, f64),
    pub gate: Option<f64>,
    pub fusion: Fusion,
    pub seed: u64,
}

impl Settings {
    /// Noise-free settings with R = `r` on every one of `m` observed dofs.
    pub fn quiet(m: usize, r: f64) -> Self {
        Self {
            r: vec![r; m],
            noise: [0.0; 3],
            velocity: (0.0, 1.0),
            gate: None,
            fusion: Fusion::Diagonal,
            seed: 1,
        }
    }

    pub fn params<T: Real>(&self, layout: Layout<T>, members: usize) -> Params<T> {
        let c = T::from_f64;
        Params {
            layout,
            members: u16::try_from(members).expect("members fit u16"),
            measurement_variance: self.r.iter().map(|&r| c(r)).collect(),
            noise: Noise {
                phase: c(self.noise[0]),
                phase_velocity: c(self.noise[1]),
                lmo: c(self.noise[2]),
            },
            phase_velocity_min: c(self.velocity.0),
            phase_velocity_max: c(self.velocity.1),
            gate: self.gate.map(c),
            fusion: self.fusion,
            seed: self.seed,
            rate_millihertz: Some(120_000),
            relaxation: None,
        }
    }
}

/// Zeroed scratch around an ensemble.
pub fn buffers<T: Real>(params: &Params<T>, ensemble: Vec<T>) -> Vecs<T> {
    let n = params.layout.state_len();
    let m = params.layout.observed_len();
    let e = usize::from(params.members);
    assert_eq!(ensemble.len(), e * n, "ensemble is E·N values");
    (ensemble, vec![T::ZERO; e * m], vec![T::ZERO; m * n])
}

/// A filter seeded from the parameters.
pub fn filter<T: Real>(params: Params<T>, ensemble: Vec<T>) -> VecFilter<T> {
    let b = buffers(&params, ensemble);
    Filter::new(params, b).expect("valid test model")
}

/// A filter drawing from `rng`.
pub fn filter_with<T: Real, R: RngCore>(
    params: Params<T>,
    ensemble: Vec<T>,
    rng: R,
) -> VecFilter<T, R> {
    let b = buffers(&params, ensemble);
    Filter::with_rng(params, b, rng).expect("valid test model")
}

/// A Pcg32 whose 64-bit words carry its 32-bit word in the high half. `Real::uniform` takes
/// the top 23 bits of a `u32` for f32 and the top 53 of a `u64` for f64, so with this
/// generator both scalars draw the same uniforms (to f32's resolution) and an f32 and an f64
/// filter see the same noise: what remains between them is rounding.
#[derive(Clone, Debug)]
pub struct SharedDraws(pub Pcg32);

impl SharedDraws {
    pub fn seed(seed: u64) -> Self {
        Self(Pcg32::seed_from_u64(seed))
    }
}

impl RngCore for SharedDraws {
    fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }
    fn next_u64(&mut self) -> u64 {
        u64::from(self.0.next_u32()) << 32
    }
    fn fill_bytes(&mut self, dst: &mut [u8]) {
        self.0.fill_bytes(dst);
    }
}

/// One demonstration of the synthetic family: `len` samples, sample k at δ = k/(len−1), and a
/// per-demo `variation` in [−1, 1] that shifts amplitudes and offsets.
///
/// Five channels, in layout order: two observed (a loop through sin/cos, so the phase can be
/// told from the values), one task dof bounded away from 0 (the minimum-norm LMO divides by
/// ‖ξ^T‖²) and two joints that depend on it.
#[derive(Clone, Copy, Debug)]
pub struct Demo {
    pub len: usize,
    pub variation: f64,
}

pub const CHANNELS: usize = 5;
const TAU: f64 = core::f64::consts::TAU;

impl Demo {
    pub fn phase(&self, k: usize) -> f64 {
        k as f64 / (self.len - 1) as f64
    }

    /// Value of channel `c` at phase `d`.
    pub fn channel(&self, c: usize, d: f64) -> f64 {
        let a = self.variation;
        let task = 1.5 + 0.5 * (TAU * d + 0.3).sin() + 0.05 * a;
        match c {
            0 => (TAU * d).sin() + 0.1 * a,
            1 => (1.0 + 0.1 * a) * (TAU * d).cos() + 0.5 * d,
            2 => task,
            3 => (0.8 + 0.05 * a) * task + 0.2 * d,
            4 => -0.5 * task + 0.3 * (TAU * d).cos(),
            _ => panic!("the family has {CHANNELS} channels"),
        }
    }

    /// The observed values of sample `k` (channels 0 and 1) plus Gaussian noise of standard
    /// deviation `sd` drawn from `rng`.
    pub fn observed(&self, k: usize, sd: f64, rng: &mut Pcg32) -> [f64; 2] {
        let d = self.phase(k);
        let mut noise = || sd * tandem_core::standard_normal::<f64, _>(rng);
        [self.channel(0, d) + noise(), self.channel(1, d) + noise()]
    }
}

/// The family's usual layout: O 2×9, T 1×7, J 2×7 and an LMO of `lmo_order` (N = 41 + 2·o).
pub fn family_layout<T: Real>(lmo_order: u8) -> Layout<T> {
    layout(
        &[
            space(Role::Observed, 2, 9, 0.01),
            space(Role::Task, 1, 7, 0.02),
            space(Role::Joint, 2, 7, 0.02),
        ],
        lmo_order,
    )
}

/// `count` training demos of lengths evenly spread over `lengths` and variations over [−1, 1].
pub fn demos(count: usize, lengths: (usize, usize)) -> Vec<Demo> {
    (0..count)
        .map(|i| {
            let t = i as f64 / (count - 1) as f64;
            Demo {
                len: lengths.0 + ((lengths.1 - lengths.0) as f64 * t).round() as usize,
                // A fixed permutation of the variations so that length and shape are not
                // correlated across members.
                variation: 2.0 * ((i * 7) % count) as f64 / (count - 1) as f64 - 1.0,
            }
        })
        .collect()
}

/// φ_b(δ) for every b, by the closed form of eq. 1 with std's `exp` (fast in debug builds,
/// unlike libm; a last-bit difference from the filter's basis is immaterial to a fit).
fn basis_row(basis: &Basis<f64>, d: f64, out: &mut [f64]) {
    let count = usize::from(basis.count);
    let step = if count > 1 {
        (basis.end - basis.start) / (count - 1) as f64
    } else {
        0.0
    };
    for (b, o) in out.iter_mut().enumerate() {
        let u = d - (basis.start + step * b as f64);
        *o = (-u * u / (2.0 * basis.width)).exp();
    }
    if basis.normalized {
        let sum: f64 = out.iter().sum();
        out.iter_mut().for_each(|o| *o /= sum);
    }
}

/// Ridge weights w = (ΦᵀΦ + λI)⁻¹ Φᵀ y of `dofs` dofs sampled at δ_k = k/(len−1), dof after
/// dof; `value(d, δ)` is dof d's value.
pub fn ridge_fit(
    basis: &Basis<f64>,
    len: usize,
    dofs: usize,
    value: impl Fn(usize, f64) -> f64,
) -> Vec<f64> {
    const LAMBDA: f64 = 1e-8;
    let b = usize::from(basis.count);
    let mut ata = vec![0.0; b * b];
    let mut aty = vec![0.0; b * dofs];
    let mut phi = vec![0.0; b];
    for k in 0..len {
        let d = k as f64 / (len - 1) as f64;
        basis_row(basis, d, &mut phi);
        for dof in 0..dofs {
            let y = value(dof, d);
            for i in 0..b {
                aty[dof * b + i] += phi[i] * y;
            }
        }
        for i in 0..b {
            for j in 0..b {
                ata[i * b + j] += phi[i] * phi[j];
            }
        }
    }
    for i in 0..b {
        ata[i * b + i] += LAMBDA;
    }
    for rhs in aty.chunks_exact_mut(b) {
        solve_spd(&mut ata.clone(), rhs, b);
    }
    aty
}

/// Solves A x = b in place for a symmetric positive definite row-major A (Cholesky).
pub fn solve_spd(a: &mut [f64], b: &mut [f64], n: usize) {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        assert!(d > 0.0, "matrix is positive definite");
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
}

/// The minimum-norm LMO of a demo at phase `d`: L = ξ^J ξ^Tᵀ / ‖ξ^T‖², column-major m×n.
fn lmo_at(layout: &Layout<f64>, demo: &Demo, d: f64) -> Vec<f64> {
    let (m, n, _) = layout.lmo_shape().expect("layout has an LMO");
    let first =
        |g: usize| -> usize { layout.spaces[..g].iter().map(|s| usize::from(s.dofs)).sum() };
    let (t0, j0) = (
        first(layout.task().unwrap()),
        first(layout.joint().unwrap()),
    );
    let xt: Vec<f64> = (0..n).map(|c| demo.channel(t0 + c, d)).collect();
    let norm: f64 = xt.iter().map(|v| v * v).sum();
    let mut l = vec![0.0; m * n];
    for c in 0..n {
        for i in 0..m {
            l[i + c * m] = demo.channel(j0 + i, d) * xt[c] / norm;
        }
    }
    l
}

/// One member per demo (Algorithm 1, step 1): δ = 0, δ̇ = 1/(T−1), the LMO and its phase
/// derivatives by forward differences at the start, the ridge weights of every dof. Channels
/// are assigned to the layout's dofs in order. Memoised: several tests train the same model.
pub fn train(layout: &Layout<f64>, demos: &[Demo]) -> Vec<f64> {
    static CACHE: OnceLock<Mutex<HashMap<String, Vec<f64>>>> = OnceLock::new();
    let key = format!("{layout:?}{demos:?}");
    let cache = CACHE.get_or_init(Default::default);
    if let Some(hit) = cache.lock().unwrap().get(&key) {
        return hit.clone();
    }
    let ensemble = train_uncached(layout, demos);
    cache.lock().unwrap().insert(key, ensemble.clone());
    ensemble
}

fn train_uncached(layout: &Layout<f64>, demos: &[Demo]) -> Vec<f64> {
    let n = layout.state_len();
    let mut ensemble = vec![0.0; demos.len() * n];
    for (x, demo) in ensemble.chunks_exact_mut(n).zip(demos) {
        let step = 1.0 / (demo.len - 1) as f64;
        x[tandem_core::PHASE_VELOCITY] = step;
        if let Some((_, _, order)) = layout.lmo_shape() {
            // k-th forward difference of L over the first k+1 samples, per unit phase.
            let samples: Vec<Vec<f64>> = (0..order)
                .map(|k| lmo_at(layout, demo, demo.phase(k)))
                .collect();
            let term = layout.lmo_term_len();
            let lmo = layout.lmo_mut(x);
            for k in 0..order {
                for e in 0..term {
                    let mut diff = 0.0;
                    let mut binom = 1.0;
                    for i in 0..=k {
                        let sign = if (k - i) % 2 == 0 { 1.0 } else { -1.0 };
                        diff += sign * binom * samples[i][e];
                        binom = binom * (k - i) as f64 / (i + 1) as f64;
                    }
                    lmo[k * term + e] = diff / step.powi(k as i32);
                }
            }
        }
        let mut channel = 0;
        for (g, s) in layout.spaces.iter().enumerate() {
            let dofs = usize::from(s.dofs);
            let w = ridge_fit(&s.basis, demo.len, dofs, |d, p| {
                demo.channel(channel + d, p)
            });
            // `ridge_fit` gives the weights dof after dof.
            let count = usize::from(s.basis.count);
            for (i, &v) in w.iter().enumerate() {
                x[layout.weight_index(g, i / count, i % count).unwrap()] = v;
            }
            channel += dofs;
        }
    }
    ensemble
}

/// Measurement variance per observed dof by eq. 30: the mean over the demos of the mean squared
/// residual of each member's basis fit to its own demo.
pub fn fit_variance(layout: &Layout<f64>, demos: &[Demo], ensemble: &[f64]) -> Vec<f64> {
    let n = layout.state_len();
    let mut r = Vec::new();
    let mut channel = 0;
    for (g, s) in layout.spaces.iter().enumerate() {
        let dofs = usize::from(s.dofs);
        if s.role == Role::Observed {
            let mut phi = vec![0.0; usize::from(s.basis.count)];
            for d in 0..dofs {
                let mut mean = 0.0;
                for (x, demo) in ensemble.chunks_exact(n).zip(demos) {
                    let w = layout.dof_weights(x, g, d);
                    let mut sq = 0.0;
                    for k in 0..demo.len {
                        let p = demo.phase(k);
                        basis_row(&s.basis, p, &mut phi);
                        let fit: f64 = phi.iter().zip(w.clone()).map(|(a, b)| a * b).sum();
                        sq += (fit - demo.channel(channel + d, p)).powi(2);
                    }
                    mean += sq / demo.len as f64 / demos.len() as f64;
                }
                r.push(mean);
            }
        }
        channel += dofs;
    }
    r
}

/// Observation noise of every replayed demo (the observed channels have amplitude about 1).
pub const NOISE_SD: f64 = 0.01;

/// A model of `layout` trained on `demos`, with R = the fit residual of eq. 30 plus the
/// replay's observation noise [`NOISE_SD`]² (the rest from `settings`).
pub fn model_of(
    layout: &Layout<f64>,
    demos: &[Demo],
    settings: &Settings,
) -> (Params<f64>, Vec<f64>) {
    let ensemble = train(layout, demos);
    let mut settings = settings.clone();
    settings.r = fit_variance(layout, demos, &ensemble)
        .iter()
        .map(|r| r + NOISE_SD * NOISE_SD)
        .collect();
    (settings.params(layout.clone(), demos.len()), ensemble)
}

/// The observed samples of a demo with noise of [`NOISE_SD`] from a Pcg32 on `seed`.
pub fn replay(demo: Demo, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Pcg32::seed_from_u64(seed);
    (0..demo.len)
        .map(|k| demo.observed(k, NOISE_SD, &mut rng))
        .collect()
}

/// An f64 ensemble in another scalar.
pub fn cast<T: Real>(values: &[f64]) -> Vec<T> {
    values.iter().map(|&v| T::from_f64(v)).collect()
}

/// The bits of every value, for exact comparisons (`==` on floats conflates ±0 and fails NaN).
pub fn bits<T: Real>(values: &[T]) -> Vec<u64> {
    values.iter().map(|v| v.to_f64().to_bits()).collect()
}

fn estimate_bits<T: Real>(e: &Estimate<T>) -> Vec<u64> {
    let mut b = bits(e.mean());
    b.extend(bits(e.var()));
    b
}

/// Every number of an output as bits, with its status.
pub fn output_bits<T: Real>(o: &Output<T>) -> (Status, Vec<u64>) {
    let mut b = bits(&[o.nis, o.phase, o.phase_var, o.phase_velocity]);
    for e in [&o.task, &o.joint, &o.mapped, &o.fused] {
        b.extend(estimate_bits(e));
    }
    (o.status, b)
}

/// φ(δ)ᵀw of dof `d` of space `g` of a member.
pub fn dof_value<T: Real>(layout: &Layout<T>, x: &[T], g: usize, d: usize) -> f64 {
    let basis = layout.spaces[g].basis;
    let mut phi = vec![T::ZERO; usize::from(basis.count)];
    basis.eval(x[tandem_core::PHASE], &mut phi);
    phi.iter()
        .zip(layout.dof_weights(x, g, d))
        .map(|(p, w)| p.to_f64() * w.to_f64())
        .sum()
}

/// Ensemble mean and sample covariance (divided by E−1) of per-member vectors, row-major.
pub fn moments(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let k = rows[0].len();
    let e = rows.len() as f64;
    let mut mean = vec![0.0; k];
    for r in rows {
        for (m, v) in mean.iter_mut().zip(r) {
            *m += v / e;
        }
    }
    let mut cov = vec![0.0; k * k];
    for r in rows {
        for i in 0..k {
            for j in 0..k {
                cov[i * k + j] += (r[i] - mean[i]) * (r[j] - mean[j]) / (e - 1.0);
            }
        }
    }
    (mean, cov)
}
