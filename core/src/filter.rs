//! The ensemble Kalman filter over phase, phase velocity, LMO and basis weights
//! (Algorithm 1; eq. 22–33).

use crate::{
    basis::{Prepared, MAX_BASIS},
    fusion,
    layout::{Role, MAX_DOFS, MAX_SPACES, PHASE, PHASE_VELOCITY},
    linalg::{cholesky_in_place, forward_substitute, Square},
    lmo, Buffers, Error, Estimate, Layout, Output, Params, Parts, Pcg32, Real, Status,
};
use heapless::Vec;
use rand_core::{RngCore, SeedableRng};

/// An observed space, cached from the layout: its index, its weights, and where its dofs
/// start in a sample.
#[derive(Clone, Copy, Debug)]
struct ObservedSpace {
    space: usize,
    weights: SpaceWeights,
    first: usize,
}

/// A running filter: the model's parameters, its storage and its random stream.
///
/// `B` owns or borrows the ensemble (see [`Buffers`]); `R` is any `rand_core` generator,
/// [`Pcg32`] by default, seeded from the model.
#[derive(Debug)]
pub struct Filter<T: Real, B: Buffers<T>, R: RngCore = Pcg32> {
    params: Params<T>,
    observed: Vec<ObservedSpace, MAX_SPACES>,
    bases: Vec<Prepared<T>, MAX_SPACES>,
    buffers: B,
    rng: R,
    n: usize,
    e: usize,
    m: usize,
    /// Where the weights start in a member (2 + the LMO's entries).
    weights_start: usize,
    /// An upper bound on |w| over every member's weights. Only the update changes weights, and
    /// it raises this by its own bound, so the overflow check scans only the 2 + LMO leading
    /// entries of each member; when the bound alone would refuse an update the weights are
    /// scanned exactly and the bound tightened, so every decision is the exact maximum's.
    weights_bound: T,
}

impl<T: Real, B: Buffers<T>, R: RngCore + SeedableRng> Filter<T, B, R> {
    /// A filter over an ensemble already in `buffers`, its RNG seeded from `params.seed`.
    ///
    /// # Errors
    /// Whatever [`Params::validate`] reports; [`Error::Dimension`] when a buffer's length does
    /// not match N, E and M; [`Error::Parameter`] when the ensemble holds a value that is not
    /// finite or not below [`Real::LIMIT`] in magnitude.
    pub fn new(params: Params<T>, buffers: B) -> Result<Self, Error> {
        let rng = R::seed_from_u64(params.seed);
        Self::with_rng(params, buffers, rng)
    }
}

impl<T: Real, B: Buffers<T>, R: RngCore> Filter<T, B, R> {
    /// A filter over an ensemble already in `buffers`, drawing from `rng`.
    ///
    /// # Errors
    /// As [`Filter::new`].
    pub fn with_rng(params: Params<T>, mut buffers: B, rng: R) -> Result<Self, Error> {
        params.validate()?;
        let layout = &params.layout;
        let (n, e, m) = (
            layout.state_len(),
            usize::from(params.members),
            layout.observed_len(),
        );
        check_parts(&buffers.parts(), n, e, m)?;
        if let Some((bn, be, bm)) = buffers.dims() {
            Error::check_dim(b'N', bn, n)?;
            Error::check_dim(b'E', be, e)?;
            Error::check_dim(b'M', bm, m)?;
        }
        // Beyond `LIMIT` every update would be refused as an overflow: say so at load instead.
        if !buffers.ensemble().iter().all(|&v| T::within_limit(v)) {
            return Err(Error::Parameter);
        }
        let mut observed = Vec::new();
        let mut first = 0;
        for (g, space) in layout.spaces.iter().enumerate() {
            if space.role != Role::Observed {
                continue;
            }
            let weights = SpaceWeights::of(layout, g).ok_or(Error::Layout)?;
            observed
                .push(ObservedSpace {
                    space: g,
                    weights,
                    first,
                })
                .map_err(|_| Error::Layout)?;
            first += weights.dofs;
        }
        let mut bases = Vec::new();
        for space in &layout.spaces {
            // Both vectors hold MAX_SPACES: this push cannot fail (and `collect` would keep a
            // panic path for the overflow it cannot see is impossible).
            let _ = bases.push(space.basis.prepare());
        }
        let weights_start = layout.weights_offset(0).min(n);
        let weights_bound = members_abs_max(buffers.ensemble(), n, weights_start..n);
        Ok(Self {
            bases,
            params,
            observed,
            buffers,
            rng,
            n,
            e,
            m,
            weights_start,
            weights_bound,
        })
    }

    /// The model's parameters.
    pub fn params(&self) -> &Params<T> {
        &self.params
    }

    /// The state layout.
    pub fn layout(&self) -> &Layout<T> {
        &self.params.layout
    }

    /// The ensemble, member after member (E·N values).
    pub fn ensemble(&self) -> &[T] {
        self.buffers.ensemble()
    }

    /// Each member's state.
    pub fn members(&self) -> impl Iterator<Item = &[T]> {
        self.buffers.ensemble().chunks_exact(self.n.max(1))
    }

    /// The storage, handed back.
    pub fn into_buffers(self) -> B {
        self.buffers
    }

    /// State length N.
    pub fn state_len(&self) -> usize {
        self.n
    }

    /// Observed dofs M.
    pub fn observed_len(&self) -> usize {
        self.m
    }

    /// Ensemble size E.
    pub fn members_len(&self) -> usize {
        self.e
    }

    /// One control tick: predict, then update on `sample` (all M observed dofs, in layout
    /// order) or predict only when it is `None`, then the outputs.
    ///
    /// # Errors
    /// [`Error::SampleLength`] or [`Error::NonFinite`] with the state untouched;
    /// [`Error::NotPositiveDefinite`], [`Error::Collapsed`] or [`Error::Overflow`] with the
    /// predict applied and the update skipped ([`Filter::estimate`] still gives the outputs).
    pub fn step(&mut self, sample: Option<&[T]>) -> Result<Output<T>, Error> {
        match sample {
            Some(values) => self.step_masked(values, full_mask(self.m)),
            None => {
                self.predict();
                Ok(self.estimate(Status::Missing, T::ZERO))
            }
        }
    }

    /// As [`Filter::step`] for a sample in which only the dofs with `present[d]` were measured.
    ///
    /// # Errors
    /// As [`Filter::step`]; [`Error::SampleLength`] also when `present` has another length.
    pub fn step_partial(&mut self, values: &[T], present: &[bool]) -> Result<Output<T>, Error> {
        if present.len() != self.m {
            return Err(sample_length(self.m, present.len()));
        }
        let mask = present
            .iter()
            .enumerate()
            .fold(0u32, |acc, (d, &p)| acc | (u32::from(p) << d));
        self.step_masked(values, mask)
    }

    fn step_masked(&mut self, values: &[T], mask: u32) -> Result<Output<T>, Error> {
        if values.len() != self.m {
            return Err(sample_length(self.m, values.len()));
        }
        for (d, v) in values.iter().enumerate() {
            if mask & (1 << d) != 0 && !v.is_finite() {
                return Err(Error::NonFinite { dof: d as u8 });
            }
        }
        self.predict();
        if mask == 0 {
            return Ok(self.estimate(Status::Missing, T::ZERO));
        }
        let (status, nis) = self.update_masked(values, mask)?;
        Ok(self.estimate(status, nis))
    }

    /// The predict step (eq. 22) on every member: δ ← clamp(δ + δ̇), δ̇ ← δ̇ + noise (clamped to
    /// the model's range), the LMO Taylor step over the phase advance (eq. 15), w unchanged.
    pub fn predict(&mut self) {
        let Parts { ensemble, .. } = self.buffers.parts();
        let noise = self.params.noise;
        let (vmin, vmax) = (
            self.params.phase_velocity_min,
            self.params.phase_velocity_max,
        );
        let layout = &self.params.layout;
        let (term, order) = (layout.lmo_term_len(), usize::from(layout.lmo_order));
        let per_member = usize::from(noise.phase > T::ZERO)
            + usize::from(noise.phase_velocity > T::ZERO)
            + if order > 0 && noise.lmo > T::ZERO {
                layout.lmo_len()
            } else {
                0
            };
        let mut draws = Draws::<T>::new(per_member * self.e);
        // Where the LMO sits in a member: the layout's lookup, once rather than per member.
        let lmo = PHASE_VELOCITY + 1..PHASE_VELOCITY + 1 + layout.lmo_len();
        for x in ensemble.chunks_exact_mut(self.n.max(1)) {
            let (phase, velocity) = match x {
                [p, v, ..] => (*p, *v),
                _ => continue,
            };
            let mut next = phase + velocity;
            if noise.phase > T::ZERO {
                next += noise.phase * draws.draw(&mut self.rng);
            }
            let next = next.clamp_to(T::ZERO, T::ONE);
            set(x, PHASE, next);
            let mut v = velocity;
            if noise.phase_velocity > T::ZERO {
                v += noise.phase_velocity * draws.draw(&mut self.rng);
            }
            set(x, PHASE_VELOCITY, v.clamp_to(vmin, vmax));
            if order > 0 {
                let terms = x.get_mut(lmo.clone()).unwrap_or(&mut []);
                lmo::taylor_step(terms, term, order, next - phase);
                if noise.lmo > T::ZERO {
                    for l in terms.iter_mut() {
                        *l += noise.lmo * draws.draw(&mut self.rng);
                    }
                }
            }
        }
    }

    /// The update step (eq. 23–29) on a full sample, without a predict first.
    ///
    /// # Errors
    /// As [`Filter::step`].
    pub fn update(&mut self, values: &[T]) -> Result<(Status, T), Error> {
        if values.len() != self.m {
            return Err(sample_length(self.m, values.len()));
        }
        if let Some(d) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { dof: d as u8 });
        }
        self.update_masked(values, full_mask(self.m))
    }

    /// Stochastic EnKF update with perturbed observations; returns the status and the
    /// normalised innovation squared of the sample.
    fn update_masked(&mut self, values: &[T], mask: u32) -> Result<(Status, T), Error> {
        // Validated at construction (N ≥ 3, E ≥ 2, 1 ≤ M ≤ MAX_DOFS); the bounds restated here
        // let the compiler drop every index check below.
        // `clamp` would keep an assert (a panic path) in the image.
        #[allow(clippy::manual_clamp)]
        let (n, e, m) = (self.n.max(1), self.e.max(2), self.m.max(1).min(MAX_DOFS));
        let Parts {
            ensemble,
            innovations,
            gain,
        } = self.buffers.parts();
        let present = |d: usize| mask & (1 << d) != 0;

        // h(x) for every member: the observed spaces' trajectories at the member's phase.
        #[cfg(not(target_arch = "arm"))]
        predictions_lanes(&self.observed, &self.bases, ensemble, innovations, n, m);
        #[cfg(target_arch = "arm")]
        {
            let (mut phi, mut values) = ([[T::ZERO; 1]; MAX_BASIS], [T::ZERO; MAX_DOFS]);
            for (x, h) in ensemble
                .chunks_exact(n)
                .zip(innovations.chunks_exact_mut(m))
            {
                for os in &self.observed {
                    if let Some(basis) = self.bases.get(os.space) {
                        basis.eval(phase_of(x), phi.as_flattened_mut());
                    }
                    os.weights.dots(x, &phi, 0, &mut values);
                    let dofs = h.iter_mut().skip(os.first).take(os.weights.dofs);
                    for (hd, &v) in dofs.zip(&values) {
                        *hd = v;
                    }
                }
            }
        }

        // Mean prediction, deviations HA in place, and S = HA HAᵀ/(E−1) + R (eq. 25). Each sum
        // runs over the members in order in a register of its own: entry by entry over the
        // members, not member by member into every entry in memory (the same sums).
        let inv_e = T::ONE / T::from_usize(e);
        let inv_e1 = T::ONE / T::from_usize(e - 1);
        let mut mean = [T::ZERO; MAX_DOFS];
        let mut s: Square<T> = [[T::ZERO; MAX_DOFS]; MAX_DOFS];
        #[cfg(not(target_arch = "arm"))]
        let done = match m {
            1 => innovation_sums::<T, 1>(innovations, mask, inv_e, &mut mean, &mut s),
            2 => innovation_sums::<T, 2>(innovations, mask, inv_e, &mut mean, &mut s),
            3 => innovation_sums::<T, 3>(innovations, mask, inv_e, &mut mean, &mut s),
            _ => false,
        };
        #[cfg(target_arch = "arm")]
        let done = false;
        if !done {
            innovation_sums_any(innovations, m, mask, inv_e, &mut mean, &mut s);
        }
        // S = HA HAᵀ/(E−1) + R; a missing dof's row and column become the identity's, so its
        // gain column is zero.
        // Collapse: on every present dof the members' predictions differ by no more than the
        // rounding of their mean (identical members do not give exactly zero deviations).
        let mut collapsed = true;
        let r = &self.params.measurement_variance;
        let rounding = T::from_usize(4) * T::EPSILON;
        for (i, row) in s.iter_mut().enumerate().take(m) {
            if let (Some(diag), Some(&mu)) = (row.get(i), mean.get(i)) {
                let floor = rounding * mu;
                collapsed &= !present(i) || *diag <= floor * floor * T::from_usize(e);
            }
            for (j, v) in row.iter_mut().enumerate().take(m) {
                *v = if !present(i) || !present(j) {
                    if i == j {
                        T::ONE
                    } else {
                        T::ZERO
                    }
                } else if i == j {
                    *v * inv_e1 + r.get(i).copied().unwrap_or(T::ONE)
                } else {
                    *v * inv_e1
                };
            }
        }
        if collapsed {
            return Err(Error::Collapsed);
        }
        if !cholesky_in_place(&mut s, m) {
            return Err(Error::NotPositiveDefinite);
        }

        // Innovation test: ν̄ᵀ S⁻¹ ν̄ = ‖L⁻¹ ν̄‖².
        let mut z = [T::ZERO; MAX_DOFS];
        for (d, (zd, (&y, &mu))) in z.iter_mut().zip(values.iter().zip(&mean)).enumerate() {
            *zd = if present(d) { y - mu } else { T::ZERO };
        }
        forward_substitute(&s, &mut z, m);
        let nis = z.iter().take(m).fold(T::ZERO, |acc, &v| acc + v * v);
        // Beyond the scalar (a finite sample far enough off): the largest value, not an inf or
        // a NaN whose sign the host and the board would give differently.
        let nis = if nis.is_finite() { nis } else { T::MAX };
        if self.params.gate.is_some_and(|gate| !(nis <= gate)) {
            return Ok((Status::Outlier, nis));
        }

        // Cross-covariance Cᵀ = HA Xᵀ/(E−1). Σ_j HA_j = 0 only up to rounding and X is far
        // from centred (δ near 0.5 with a spread of 0.005, say), so X is taken relative to the
        // first member: uncentred, the leftover Σ_j HA_j · x̄ put relative errors of 1e-3 into
        // an f32 gain.
        // The overflow check's largest |x| of the members' leading entries, taken by the host's
        // M = 3 pass as it reads them (else a pass of its own below).
        let mut head = None;
        let start = self.weights_start;
        let wrote =
            m == 3 && cross_covariance3(gain, ensemble, innovations, n, inv_e1, (start, &mut head));
        if !wrote {
            gain.fill(T::ZERO);
            let (first, _) = ensemble.split_at_checked(n).unwrap_or((&[], &[]));
            for (x, h) in ensemble.chunks_exact(n).zip(innovations.chunks_exact(m)) {
                for (row, &a) in gain.chunks_exact_mut(n).zip(h) {
                    if a != T::ZERO {
                        let a = a * inv_e1;
                        for ((r, &xi), &ci) in row.iter_mut().zip(x).zip(first) {
                            *r += a * (xi - ci);
                        }
                    }
                }
            }
        }
        // Kᵀ = S⁻¹ Cᵀ by forward then backward substitution on whole rows (eq. 26).
        for i in 0..m {
            let Some((done, rest)) = gain.split_at_mut_checked(i * n) else {
                break;
            };
            let Some(row_i) = rest.get_mut(..n) else {
                break;
            };
            for (&l_ik, row_k) in s[i].iter().zip(done.chunks_exact(n)) {
                axpy(row_i, -l_ik, row_k);
            }
            scale(row_i, T::ONE / s[i][i]);
        }
        for i in (0..m).rev() {
            let Some((head, tail)) = gain.split_at_mut_checked((i + 1) * n) else {
                break;
            };
            let Some(row_i) = head.get_mut(i * n..) else {
                break;
            };
            for (row_s, row_k) in s.iter().skip(i + 1).zip(tail.chunks_exact(n)) {
                axpy(row_i, -row_s[i], row_k);
            }
            scale(row_i, T::ONE / s[i][i]);
        }

        // Perturbed innovations ν_j = y + ε_j − h(x_j), ε_j ~ N(0, R) (eq. 27–28).
        let mut sd = [T::ZERO; MAX_DOFS];
        for (sdd, &r) in sd.iter_mut().zip(&self.params.measurement_variance).take(m) {
            *sdd = r.sqrt();
        }
        let mut draws = Draws::<T>::new(e * (mask & full_mask(m)).count_ones() as usize);
        // With every dof present the draws run along the buffer: the host takes them a batch
        // at a time, the members whose entries it covers first; `largest` is the largest |ν|.
        #[cfg(not(target_arch = "arm"))]
        let (done, mut largest) = if mask == full_mask(m) {
            perturb_batches(
                innovations,
                values,
                &mean,
                &sd,
                m,
                &mut draws,
                &mut self.rng,
            )
        } else {
            (0, T::ZERO)
        };
        #[cfg(target_arch = "arm")]
        let (done, mut largest) = (0, T::ZERO);
        let rest = innovations.get_mut(done..).unwrap_or_default();
        for h in rest.chunks_exact_mut(m) {
            let dofs = h.iter_mut().zip(values).zip(mean.iter().zip(&sd));
            for (d, ((v, &y), (&mu, &sdd))) in dofs.enumerate() {
                if present(d) {
                    *v = perturbed(y, sdd * draws.draw(&mut self.rng), *v, mu);
                    largest = largest.max_of(v.abs());
                }
            }
        }
        // Relaxation to the prior perturbations: each member's ν moved toward their mean, so
        // that X + K ν moves the members' deviations 1 − α of the way (`Params::relaxation`).
        // `largest` then the largest of the new |ν| (NaN if one is not a number, which the
        // check below refuses as an overflow): a convex combination of the ν, but rounded.
        if let Some(alpha) = self.params.relaxation {
            largest = relax(innovations, m, inv_e, alpha);
        }
        let gain_max = T::abs_max(gain);
        let bound = gain_max * largest * T::from_usize(m);
        let head = head.unwrap_or_else(|| members_head_max(ensemble, n, start));
        let fits = |weights: T| gain_max.is_finite() && bound + head.max_of(weights) < T::LIMIT;
        if !fits(self.weights_bound) {
            // The running bound may be loose: decide on the exact maximum.
            self.weights_bound = members_abs_max(ensemble, n, start..n);
            if !fits(self.weights_bound) {
                return Err(Error::Overflow);
            }
        }
        // Each weight moves by at most `bound` (up to rounding, which the factor covers).
        self.weights_bound =
            (self.weights_bound + bound) * (T::ONE + T::from_usize(16) * T::EPSILON);

        // X ← X + K ν (eq. 29), then δ and δ̇ back into the ranges the predict keeps them in:
        // a motion carried on past the demonstrations' end would otherwise pull δ above 1.
        let (vmin, vmax) = (
            self.params.phase_velocity_min,
            self.params.phase_velocity_max,
        );
        if !(m == 3 && add_gain3(ensemble, gain, innovations, n)) {
            for (x, nu) in ensemble
                .chunks_exact_mut(n)
                .zip(innovations.chunks_exact(m))
            {
                for (row, &v) in gain.chunks_exact(n).zip(nu) {
                    if v != T::ZERO {
                        axpy(x, v, row);
                    }
                }
            }
        }
        for x in ensemble.chunks_exact_mut(n) {
            if let [phase, velocity, ..] = x {
                *phase = phase.clamp_to(T::ZERO, T::ONE);
                *velocity = velocity.clamp_to(vmin, vmax);
            }
        }
        let status = if mask == full_mask(m) {
            Status::Accepted
        } else {
            Status::Partial
        };
        Ok((status, nis))
    }

    /// The outputs at every member's phase (eq. 31–33) and their fusion (eq. 7), with the
    /// given status and innovation figure.
    pub fn estimate(&self, status: Status, nis: T) -> Output<T> {
        let layout = &self.params.layout;
        let (ensemble, n) = (self.buffers.ensemble(), self.n.max(1));
        let task = layout.task();
        let joint = layout.joint();
        let dt = task
            .and_then(|g| layout.spaces.get(g))
            .map_or(0, |s| usize::from(s.dofs));
        let dj = joint
            .and_then(|g| layout.spaces.get(g))
            .map_or(0, |s| usize::from(s.dofs));
        let mapped_len = if layout.lmo_order > 0 { dj } else { 0 };
        let full = self.params.fusion == crate::Fusion::Full && mapped_len > 0;

        let mut phase = Moments::new(1);
        let mut velocity = Moments::new(1);
        let mut task_m = Moments::new(dt);
        let mut joint_m = Moments::new(dj);
        let mut mapped_m = Moments::new(mapped_len);
        let mut xm = [T::ZERO; MAX_DOFS];
        let (dt, mapped_len) = (dt.min(MAX_DOFS), mapped_len.min(MAX_DOFS));
        let (tw, jw) = (
            task.and_then(|g| SpaceWeights::of(layout, g)),
            joint.and_then(|g| SpaceWeights::of(layout, g)),
        );
        // One member's outputs from its task and joint values.
        let add = |x: &[T], xt: &[T; MAX_DOFS], xj: &[T; MAX_DOFS]| {
            phase.add_one(phase_of(x));
            velocity.add_one(x.get(PHASE_VELOCITY).copied().unwrap_or(T::ZERO));
            if tw.is_some() {
                task_m.add(xt);
            }
            if jw.is_some() {
                joint_m.add(xj);
            }
            if mapped_len > 0 {
                map_task(x, xt, dt, &mut xm, mapped_len);
                mapped_m.add(&xm);
            }
        };
        let (tb, jb) = (
            task.and_then(|g| self.bases.get(g)),
            joint.and_then(|g| self.bases.get(g)),
        );
        with_values(ensemble, n, (tb, tw), (jb, jw), add);
        let task = task_m.estimate();
        let joint = joint_m.estimate();
        let mapped = mapped_m.estimate();
        let fused = if mapped_len == 0 {
            joint
        } else if full {
            self.fuse_full(&joint, &mapped)
        } else {
            fusion::fuse(&joint, &mapped)
        };
        let p = phase.estimate();
        Output {
            status,
            nis,
            phase: p.mean().first().copied().unwrap_or(T::ZERO),
            phase_var: p.var().first().copied().unwrap_or(T::ZERO),
            phase_velocity: velocity
                .estimate()
                .mean()
                .first()
                .copied()
                .unwrap_or(T::ZERO),
            task,
            joint,
            mapped,
            fused,
        }
    }
}

impl<T: Real, B: Buffers<T>, R: RngCore> Filter<T, B, R> {
    /// The full-covariance fusion: a second pass over the members for the two joint-space
    /// covariances. Kept out of line so that its two 16×16 matrices are on the stack only when
    /// a model asks for it (on the board the diagonal path then needs a few hundred bytes).
    #[inline(never)]
    fn fuse_full(&self, joint: &Estimate<T>, mapped: &Estimate<T>) -> Estimate<T> {
        let layout = &self.params.layout;
        let (Some(tg), Some(jg)) = (layout.task(), layout.joint()) else {
            return fusion::fuse(joint, mapped);
        };
        let dt = layout.spaces.get(tg).map_or(0, |s| usize::from(s.dofs));
        let dj = joint.len().min(mapped.len());
        let mut cov: Square<T> = [[T::ZERO; MAX_DOFS]; MAX_DOFS];
        let mut cov_star: Square<T> = [[T::ZERO; MAX_DOFS]; MAX_DOFS];
        let mut xm = [T::ZERO; MAX_DOFS];
        let (dt, dj) = (dt.min(MAX_DOFS), dj.min(MAX_DOFS));
        let (mu, mu_star) = (joint.mean, mapped.mean);
        // The two spaces looked up once, not per member (as the estimate does).
        let (tb, tw) = (self.bases.get(tg), SpaceWeights::of(layout, tg));
        let (jb, jw) = (self.bases.get(jg), SpaceWeights::of(layout, jg));
        let (ensemble, n) = (self.buffers.ensemble(), self.n.max(1));
        with_values(ensemble, n, (tb, tw), (jb, jw), |x, xt, xj| {
            map_task(x, xt, dt, &mut xm, dj);
            add_deviations(&mut cov, xj, &mu, &mut cov_star, &xm, &mu_star, dj);
        });
        let inv = T::ONE / T::from_usize(self.e.saturating_sub(1).max(1));
        for i in 0..dj {
            for j in 0..=i {
                cov[i][j] *= inv;
                cov_star[i][j] *= inv;
                (cov[j][i], cov_star[j][i]) = (cov[i][j], cov_star[i][j]);
            }
        }
        fusion::fuse_full(joint, &cov, mapped, &cov_star)
            .unwrap_or_else(|| fusion::fuse(joint, mapped))
    }
}

/// Calls `member(x, ξ_t, ξ_j)` for every member `x` (N = `n` values each) of `ensemble`, with
/// the task and joint spaces' values at its phase (each space a basis and where its weights
/// sit; zeros for a space that is not there). The host evaluates the bases `MEMBER_LANES` (16
/// or 8) members at a time ([`Prepared::eval_lanes`]) and then each space's values for the
/// whole group ([`SpaceWeights::dots_lanes`]), the board one member at a time: the same sums.
#[cfg_attr(not(debug_assertions), inline(always))]
fn with_values<T: Real>(
    ensemble: &[T],
    n: usize,
    task: (Option<&Prepared<T>>, Option<SpaceWeights>),
    joint: (Option<&Prepared<T>>, Option<SpaceWeights>),
    mut member: impl FnMut(&[T], &[T; MAX_DOFS], &[T; MAX_DOFS]),
) {
    let ((tb, tw), (jb, jw)) = (task, joint);
    #[cfg(target_arch = "arm")]
    {
        let (mut phi_t, mut phi_j): (Rows<T>, Rows<T>) =
            ([[T::ZERO; 1]; MAX_BASIS], [[T::ZERO; 1]; MAX_BASIS]);
        let (mut xt, mut xj) = ([T::ZERO; MAX_DOFS], [T::ZERO; MAX_DOFS]);
        for x in ensemble.chunks_exact(n) {
            let delta = phase_of(x);
            if let Some(basis) = tb {
                basis.eval(delta, phi_t.as_flattened_mut());
            }
            if let Some(basis) = jb {
                basis.eval(delta, phi_j.as_flattened_mut());
            }
            if let Some(w) = tw {
                w.dots(x, &phi_t, 0, &mut xt);
            }
            if let Some(w) = jw {
                w.dots(x, &phi_j, 0, &mut xj);
            }
            member(x, &xt, &xj);
        }
    }
    #[cfg(not(target_arch = "arm"))]
    {
        // One set of rows for both spaces' basis values, each space's taken before the next
        // space's go in (4 KiB less of stack at sixteen f32 members than a set per space).
        let mut phi: Rows<T> = [[T::ZERO; MEMBER_LANES]; MAX_BASIS];
        let mut xt = [[T::ZERO; MAX_DOFS]; MEMBER_LANES];
        let mut xj = [[T::ZERO; MAX_DOFS]; MEMBER_LANES];
        for chunk in ensemble.chunks(n * MEMBER_LANES) {
            let phases = lane_phases(chunk, n);
            for ((basis, weights), values) in
                [(tb, tw), (jb, jw)].into_iter().zip([&mut xt, &mut xj])
            {
                let Some(w) = weights else {
                    continue;
                };
                match basis {
                    Some(basis) => basis.eval_lanes(&phases, &mut phi),
                    None => phi = [[T::ZERO; MEMBER_LANES]; MAX_BASIS],
                }
                w.dots_lanes(chunk, n, &phi, values);
            }
            for ((x, t), j) in chunk.chunks_exact(n).zip(&xt).zip(&xj) {
                member(x, t, j);
            }
        }
    }
}

/// One member's term of the two covariance sums: (xj − μ)(xj − μ)ᵀ into `cov` and
/// (xm − μ*)(xm − μ*)ᵀ into `cov_star`, over the first `dj` dofs. The board sums the lower
/// triangles (the caller mirrors them); the host whole rows of 8 (or 16) entries, one vector
/// each, the entries past `dj` adding 0. Either way (i, j) and (j, i) are the same products
/// summed in the same order.
#[cfg_attr(not(debug_assertions), inline(always))]
fn add_deviations<T: Real>(
    cov: &mut Square<T>,
    xj: &[T; MAX_DOFS],
    mu: &[T; MAX_DOFS],
    cov_star: &mut Square<T>,
    xm: &[T; MAX_DOFS],
    mu_star: &[T; MAX_DOFS],
    dj: usize,
) {
    let (mut u, mut v) = ([T::ZERO; MAX_DOFS], [T::ZERO; MAX_DOFS]);
    for i in 0..dj.min(MAX_DOFS) {
        u[i] = xj[i] - mu[i];
        v[i] = xm[i] - mu_star[i];
    }
    #[cfg(target_arch = "arm")]
    for i in 0..dj.min(MAX_DOFS) {
        for j in 0..=i {
            cov[i][j] += u[i] * u[j];
            cov_star[i][j] += v[i] * v[j];
        }
    }
    #[cfg(not(target_arch = "arm"))]
    {
        let rows = cov.iter_mut().zip(cov_star.iter_mut());
        let factors = rows.zip(u.iter().zip(&v)).take(dj);
        // A loop of its own per width, as in `Moments::add`.
        if dj <= MAX_DOFS / 2 {
            for ((c, s), (&a, &b)) in factors {
                let sums = c.iter_mut().zip(s.iter_mut());
                for ((c, s), (&uj, &vj)) in sums.zip(u.iter().zip(&v)).take(MAX_DOFS / 2) {
                    *c += a * uj;
                    *s += b * vj;
                }
            }
        } else {
            for ((c, s), (&a, &b)) in factors {
                let sums = c.iter_mut().zip(s.iter_mut());
                for ((c, s), (&uj, &vj)) in sums.zip(u.iter().zip(&v)) {
                    *c += a * uj;
                    *s += b * vj;
                }
            }
        }
    }
}

/// eq. 33: ξ^J* = L ξ^T with the member's current L (the first LMO term, `len`×`dt`,
/// column-major). Inlined in the host's optimised builds.
#[cfg_attr(not(any(target_arch = "arm", debug_assertions)), inline(always))]
fn map_task<T: Real>(x: &[T], xt: &[T; MAX_DOFS], dt: usize, out: &mut [T; MAX_DOFS], len: usize) {
    // The host takes each column as a whole block of MAX_DOFS entries (one vector; the entries
    // past `len` belong to the next column or the weights and are dropped) whenever the member
    // holds them: each output's sum is the same, column by column in order.
    #[cfg(not(target_arch = "arm"))]
    if len <= MAX_DOFS && dt > 0 && x.len() >= PHASE_VELOCITY + 1 + (dt - 1) * len + MAX_DOFS {
        let mut sums = [T::ZERO; MAX_DOFS];
        for (c, &v) in xt.iter().enumerate().take(dt) {
            let column: [T; MAX_DOFS] = block(x, PHASE_VELOCITY + 1 + c * len);
            for (s, &lij) in sums.iter_mut().zip(&column) {
                *s += lij * v;
            }
        }
        // All 16: the entries past `len` are scratch that no caller reads (a fixed-size copy,
        // not a call to memcpy per member).
        *out = sums;
        return;
    }
    let l = x
        .get(PHASE_VELOCITY + 1..PHASE_VELOCITY + 1 + len * dt)
        .unwrap_or(&[]);
    let out = &mut out[..len.min(MAX_DOFS)];
    out.iter_mut().for_each(|o| *o = T::ZERO);
    for (column, &v) in l.chunks_exact(len.max(1)).zip(xt) {
        for (o, &lij) in out.iter_mut().zip(column) {
            *o += lij * v;
        }
    }
}

/// One pass's basis values: function after function, the members of a lane group side by
/// side ([`Prepared::eval_lanes`]); on the board one member at a time.
#[cfg(not(target_arch = "arm"))]
type Rows<T> = [[T; MEMBER_LANES]; MAX_BASIS];

/// See the host's `Rows`.
#[cfg(target_arch = "arm")]
type Rows<T> = [[T; 1]; MAX_BASIS];

/// Members side by side in the host's basis evaluations ([`Prepared::eval_lanes`]): each step of
/// the walks stores one row for all of them, and each evaluation's fixed part (the nearest
/// centre, two `exp`s and a division per member, chains of dependent operations) is shared by
/// the group. Sixteen on a CPU with AVX-512: 0.93× the ur5 and 0.90× the iiwa step time of
/// eight (session 15, AMD EPYC), for 2 KiB more of stack per space's rows (MAX_BASIS functions
/// × 16 f32: 4 KiB; the estimate and the predictions hold one each, the estimate's shared by
/// its two spaces; the group's values, 16 per member and space, add 1 KiB per space at sixteen
/// f32 members). Eight elsewhere: one AVX2
/// vector of f32 (4 → 8 took 3 % of the ur5 step's instructions); an AVX2-only build
/// (x86-64-v3) ran 1.00× (ur5) and 0.97× (iiwa) at sixteen, not worth the stack of a target
/// that may be small.
#[cfg(all(not(target_arch = "arm"), target_feature = "avx512f"))]
const MEMBER_LANES: usize = 16;

/// See the AVX-512 `MEMBER_LANES`.
#[cfg(all(not(target_arch = "arm"), not(target_feature = "avx512f")))]
const MEMBER_LANES: usize = 8;

/// The phases of the members (N = `n` values each) in `chunk`, 0 for the lanes past its end.
#[cfg(not(target_arch = "arm"))]
#[inline]
fn lane_phases<T: Real>(chunk: &[T], n: usize) -> [T; MEMBER_LANES] {
    let mut phases = [T::ZERO; MEMBER_LANES];
    for (p, x) in phases.iter_mut().zip(chunk.chunks_exact(n)) {
        *p = phase_of(x);
    }
    phases
}

/// h(x) for every member into `h` (M values each), `MEMBER_LANES` members' basis values at a
/// time: the same values as one member at a time.
#[cfg(not(target_arch = "arm"))]
fn predictions_lanes<T: Real>(
    observed: &[ObservedSpace],
    bases: &[Prepared<T>],
    ensemble: &[T],
    h: &mut [T],
    n: usize,
    m: usize,
) {
    let mut phi: Rows<T> = [[T::ZERO; MEMBER_LANES]; MAX_BASIS];
    let mut values = [[T::ZERO; MAX_DOFS]; MEMBER_LANES];
    for (chunk, hs) in ensemble
        .chunks(n * MEMBER_LANES)
        .zip(h.chunks_mut(m * MEMBER_LANES))
    {
        let phases = lane_phases(chunk, n);
        // Each observed space's dofs at once.
        for os in observed {
            if let Some(basis) = bases.get(os.space) {
                basis.eval_lanes(&phases, &mut phi);
            }
            os.weights.dots_lanes(chunk, n, &phi, &mut values);
            for (hm, v) in hs.chunks_exact_mut(m).zip(&values) {
                let dofs = hm.iter_mut().skip(os.first).take(os.weights.dofs);
                for (hd, &v) in dofs.zip(v) {
                    *hd = v;
                }
            }
        }
    }
}

/// The filter's normal draws: 16 at a time on the host ([`crate::Normals`]), whose quantiles
/// then run in vectors; one at a time on the board, where a batch would only add stores. The
/// same values and generator state either way.
#[cfg(not(target_arch = "arm"))]
type Draws<T> = crate::Normals<T, 16>;

/// See the host's `Draws`.
#[cfg(target_arch = "arm")]
struct Draws<T>(core::marker::PhantomData<T>);

#[cfg(target_arch = "arm")]
impl<T: Real> Draws<T> {
    #[inline(always)]
    fn new(_total: usize) -> Self {
        Self(core::marker::PhantomData)
    }

    #[inline(always)]
    fn draw<R: RngCore + ?Sized>(&mut self, rng: &mut R) -> T {
        crate::gaussian::standard_normal(rng)
    }
}

/// A member's phase (0 for a state too short to hold one, which validation rules out).
#[inline]
fn phase_of<T: Real>(x: &[T]) -> T {
    x.first().copied().unwrap_or(T::ZERO)
}

#[inline]
fn set<T: Real>(x: &mut [T], at: usize, value: T) {
    if let Some(v) = x.get_mut(at) {
        *v = value;
    }
}

/// Where a space's weights sit in a member, and their shape: looked up once per pass over the
/// members (the layout walk it takes had cost more per member than the space's dots).
#[derive(Clone, Copy, Debug)]
struct SpaceWeights {
    start: usize,
    basis: usize,
    dofs: usize,
}

impl SpaceWeights {
    fn of<T: Real>(layout: &Layout<T>, g: usize) -> Option<Self> {
        let space = layout.spaces.get(g)?;
        Some(Self {
            start: layout.weights_offset(g),
            basis: usize::from(space.basis.count).max(1),
            dofs: usize::from(space.dofs),
        })
    }

    /// The space's value in every dof at the member's phase: `out[d]` = φ·w_d of member `x`,
    /// φ the basis values of lane `l`. Inlined in the host's optimised builds (not in debug
    /// builds, whose frames would keep a copy of every arm's sums).
    #[cfg_attr(any(target_arch = "arm", debug_assertions), inline)]
    #[cfg_attr(not(any(target_arch = "arm", debug_assertions)), inline(always))]
    fn dots<T: Real, const L: usize>(
        &self,
        x: &[T],
        phi: &[[T; L]; MAX_BASIS],
        l: usize,
        out: &mut [T; MAX_DOFS],
    ) {
        let weights = x
            .get(self.start..self.start + self.basis * self.dofs)
            .unwrap_or(&[]);
        // Every dof's sum side by side, function after function, in registers (each sum the
        // same, in order; one function's D weights are one vector on the host, see
        // `padded_dots`). Written out per dof count: the board's size-optimised build would
        // not unroll a loop over them.
        macro_rules! by_dofs {
            ($($d:literal: [$($i:literal)*])*) => {
                match self.dofs {
                    $($d if weights.len() == $d * self.basis => {
                        #[cfg(not(target_arch = "arm"))]
                        {
                            padded_dots::<T, $d, { padded_width($d) }, L>(weights, phi, l, out);
                        }
                        #[cfg(target_arch = "arm")]
                        {
                            let mut sums = [T::ZERO; $d];
                            for (p, w) in phi.iter().zip(weights.chunks_exact($d)) {
                                let Ok::<&[T; $d], _>(w) = w.try_into() else {
                                    break;
                                };
                                let f = p[l % L];
                                $(sums[$i] += f * w[$i];)*
                            }
                            out[..$d].copy_from_slice(&sums);
                        }
                        return;
                    })*
                    _ => {}
                }
            };
        }
        by_dofs!(
            1: [0]
            2: [0 1]
            3: [0 1 2]
            4: [0 1 2 3]
            5: [0 1 2 3 4]
            6: [0 1 2 3 4 5]
            7: [0 1 2 3 4 5 6]
            8: [0 1 2 3 4 5 6 7]
            9: [0 1 2 3 4 5 6 7 8]
            10: [0 1 2 3 4 5 6 7 8 9]
            11: [0 1 2 3 4 5 6 7 8 9 10]
            12: [0 1 2 3 4 5 6 7 8 9 10 11]
            13: [0 1 2 3 4 5 6 7 8 9 10 11 12]
            14: [0 1 2 3 4 5 6 7 8 9 10 11 12 13]
            15: [0 1 2 3 4 5 6 7 8 9 10 11 12 13 14]
            16: [0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15]
        );
        strided_dots(weights, self.dofs, phi, l, out);
    }
}

#[cfg(not(target_arch = "arm"))]
impl SpaceWeights {
    /// [`SpaceWeights::dots`] for every member of `chunk` (N = `n` values each, at most `L`):
    /// `out[l]` from lane `l` of `phi`. The dof count is matched once for the group rather than
    /// once per member, so that the members' sums run in one loop of their own (the same sums).
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn dots_lanes<T: Real, const L: usize>(
        &self,
        chunk: &[T],
        n: usize,
        phi: &[[T; L]; MAX_BASIS],
        out: &mut [[T; MAX_DOFS]; L],
    ) {
        // Each arm one call (an unoptimised build keeps every arm's locals in the frame: 16
        // loops' worth had taken the host's stack test past its bound).
        let (start, len) = (self.start, self.basis * self.dofs);
        macro_rules! by_dofs {
            ($($d:literal)*) => {
                match self.dofs {
                    $($d => group_dots::<T, $d, { padded_width($d) }, L>(
                        chunk, n, start..start + len, phi, out,
                    ),)*
                    _ => {
                        for (l, (x, o)) in chunk.chunks_exact(n).zip(out.iter_mut()).enumerate() {
                            self.dots(x, phi, l, o);
                        }
                    }
                }
            };
        }
        by_dofs!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    }
}

/// [`SpaceWeights::dots_lanes`] for a space of `D` dofs whose weights are at `weights` in each
/// member: [`padded_dots`] member by member.
#[cfg(not(target_arch = "arm"))]
#[cfg_attr(not(debug_assertions), inline(always))]
fn group_dots<T: Real, const D: usize, const W: usize, const L: usize>(
    chunk: &[T],
    n: usize,
    weights: core::ops::Range<usize>,
    phi: &[[T; L]; MAX_BASIS],
    out: &mut [[T; MAX_DOFS]; L],
) {
    // One member's sums, then copied whole (`out[l]` written in place had been vectorised
    // apart: 1.3× the instructions of the predictions).
    let mut v = [T::ZERO; MAX_DOFS];
    for (l, (x, o)) in chunk.chunks_exact(n).zip(out.iter_mut()).enumerate() {
        match x.get(weights.clone()) {
            Some(w) => {
                padded_dots::<T, D, W, L>(w, phi, l, &mut v);
                *o = v;
            }
            None => strided_dots(&[], D, phi, l, o),
        }
    }
}

/// The lanes of [`padded_dots`]' sums for a space of `dofs` dofs: one AVX2 vector of f32 (half
/// of `MAX_DOFS`) when that holds them, else `MAX_DOFS`. Shared by the one-member and the group
/// dots, so that both take the same width.
#[cfg(not(target_arch = "arm"))]
const fn padded_width(dofs: usize) -> usize {
    if dofs <= MAX_DOFS / 2 {
        MAX_DOFS / 2
    } else {
        MAX_DOFS
    }
}

/// The host's [`SpaceWeights::dots`] for a space of `D` dofs: the sums side by side in one
/// vector of `W` (8 or 16) lanes, each function's `D` weights padded with zeros, and all `W`
/// stored at once. The moments and the task map load `out` a whole vector at a time; stored in
/// pieces of 4, 2 and 1 (as `D` sums are), each such load had waited for the pieces to reach
/// memory (ur5 0.95×, iiwa 0.98× the step time). Each sum is the same, in the same order.
#[cfg(not(target_arch = "arm"))]
#[cfg_attr(not(debug_assertions), inline(always))]
fn padded_dots<T: Real, const D: usize, const W: usize, const L: usize>(
    weights: &[T],
    phi: &[[T; L]; MAX_BASIS],
    l: usize,
    out: &mut [T; MAX_DOFS],
) {
    let mut sums = [T::ZERO; W];
    for (p, w) in phi.iter().zip(weights.chunks_exact(D)) {
        let mut padded = [T::ZERO; W];
        if let (Some(head), Some(w)) = (padded.get_mut(..D), w.get(..D)) {
            head.copy_from_slice(w);
        }
        let f = p[l % L];
        for (s, &w) in sums.iter_mut().zip(&padded) {
            *s += f * w;
        }
    }
    if let Some(head) = out.get_mut(..W) {
        head.copy_from_slice(&sums);
    }
}

/// Every dof's φ·w_d from a space's `weights` (function after function, `dofs` values each),
/// one dof after another.
#[inline]
fn strided_dots<T: Real, const L: usize>(
    weights: &[T],
    dofs: usize,
    phi: &[[T; L]; MAX_BASIS],
    l: usize,
    out: &mut [T; MAX_DOFS],
) {
    let functions = weights.chunks_exact(dofs.max(1));
    for (d, o) in out.iter_mut().enumerate().take(dofs) {
        *o = phi
            .iter()
            .zip(functions.clone())
            .fold(T::ZERO, |acc, (p, w)| {
                acc + p[l % L] * w.get(d).copied().unwrap_or(T::ZERO)
            });
    }
}

/// Running mean and variance over the ensemble, shifted by the first member for stability.
struct Moments<T> {
    len: usize,
    count: usize,
    shift: [T; MAX_DOFS],
    sum: [T; MAX_DOFS],
    sum_sq: [T; MAX_DOFS],
}

impl<T: Real> Moments<T> {
    fn new(len: usize) -> Self {
        let z = [T::ZERO; MAX_DOFS];
        Self {
            len: len.min(MAX_DOFS),
            count: 0,
            shift: z,
            sum: z,
            sum_sq: z,
        }
    }

    /// Adds a member's values, the first `len` entries of `v`. The host runs the first 8 entries
    /// or all 16 (one or two vectors of f32, the entries past `len` computed and never read);
    /// the board only the `len` it needs.
    #[cfg_attr(target_arch = "arm", inline)]
    #[cfg_attr(not(target_arch = "arm"), inline(always))]
    fn add(&mut self, v: &[T; MAX_DOFS]) {
        if self.count == 0 {
            self.shift = *v;
        }
        self.count += 1;
        #[cfg(not(target_arch = "arm"))]
        if self.len <= MAX_DOFS / 2 {
            // Half the entries (one AVX2 vector of f32) when that covers `len`. A loop of its
            // own: one loop over a count of 8 or 16 chosen at run time was not vectorised alike
            // (ur5 88.0k → 102.4k instructions a step).
            let sums = self.sum.iter_mut().zip(&mut self.sum_sq);
            for ((s, q), (&x, &c)) in sums.zip(v.iter().zip(&self.shift)).take(MAX_DOFS / 2) {
                let u = x - c;
                *s += u;
                *q += u * u;
            }
            return;
        }
        #[cfg(not(target_arch = "arm"))]
        let len = MAX_DOFS;
        #[cfg(target_arch = "arm")]
        let len = self.len;
        let sums = self.sum.iter_mut().zip(&mut self.sum_sq);
        for ((s, q), (&x, &c)) in sums.zip(v.iter().zip(&self.shift)).take(len) {
            let u = x - c;
            *s += u;
            *q += u * u;
        }
    }

    /// As [`Moments::add`] for a single value.
    #[inline]
    fn add_one(&mut self, x: T) {
        if self.count == 0 {
            self.shift[0] = x;
        }
        self.count += 1;
        let u = x - self.shift[0];
        self.sum[0] += u;
        self.sum_sq[0] += u * u;
    }

    fn estimate(&self) -> Estimate<T> {
        let mut est = Estimate::empty(self.len);
        if self.count == 0 {
            return est;
        }
        let n = T::from_usize(self.count);
        let n1 = T::from_usize(self.count.saturating_sub(1).max(1));
        for i in 0..self.len.min(MAX_DOFS) {
            let mean = self.sum[i] / n;
            est.mean[i] = self.shift[i] + mean;
            est.var[i] = ((self.sum_sq[i] - self.sum[i] * mean) / n1).max_of(T::ZERO);
        }
        est
    }
}

/// The mean prediction h̄ (`mean`), the deviations HA in place of the predictions (0 for a
/// dof not in `mask`) and the sums of S's products Σ HA_i HA_j (`s`, mirrored), for `m`
/// observed dofs: each sum over the members in order in a register of its own, one pass per
/// sum (as the board runs it).
fn innovation_sums_any<T: Real>(
    innovations: &mut [T],
    m: usize,
    mask: u32,
    inv_e: T,
    mean: &mut [T; MAX_DOFS],
    s: &mut Square<T>,
) {
    // `clamp` would keep an assert (a panic path) in the image.
    #[allow(clippy::manual_clamp)]
    let m = m.max(1).min(MAX_DOFS);
    let present = |d: usize| mask & (1 << d) != 0;
    for (d, mu) in mean.iter_mut().enumerate().take(m) {
        let sum = innovations.iter().skip(d).step_by(m);
        *mu = sum.fold(T::ZERO, |acc, &v| acc + v) * inv_e;
    }
    for h in innovations.chunks_exact_mut(m) {
        for (d, (v, &mu)) in h.iter_mut().zip(mean.iter()).enumerate() {
            *v = if present(d) { *v - mu } else { T::ZERO };
        }
    }
    // The lower triangle, mirrored: HA_i·HA_j and HA_j·HA_i are the same product.
    for i in 0..m {
        for j in 0..=i {
            let products = innovations
                .chunks_exact(m)
                .map(|h| match (h.get(i), h.get(j)) {
                    (Some(&di), Some(&dj)) => di * dj,
                    _ => T::ZERO,
                });
            let sum = products.fold(T::ZERO, |acc, p| acc + p);
            s[i][j] = sum;
            s[j][i] = sum;
        }
    }
}

/// As [`innovation_sums_any`], the same sums bit for bit, for `M` observed dofs: one pass over
/// the members for all `M` means and one for the deviations and all M(M+1)/2 products, rather
/// than a pass per sum, whose one chain of dependent additions the CPU waits on (ur5: 0.985×
/// the step time, `bench/ab.sh --together`). `false` (nothing written) when the buffer does
/// not hold whole members of `M` values.
#[cfg(not(target_arch = "arm"))]
#[cfg_attr(not(debug_assertions), inline(always))]
fn innovation_sums<T: Real, const M: usize>(
    innovations: &mut [T],
    mask: u32,
    inv_e: T,
    mean: &mut [T; MAX_DOFS],
    s: &mut Square<T>,
) -> bool {
    if M == 0 || M > MAX_DOFS || innovations.len() % M != 0 {
        return false;
    }
    let mut sums = [T::ZERO; M];
    for h in innovations.chunks_exact(M) {
        for (s, &v) in sums.iter_mut().zip(h) {
            *s += v;
        }
    }
    let mut mu = [T::ZERO; M];
    for (d, (mu, &sum)) in mu.iter_mut().zip(&sums).enumerate() {
        *mu = sum * inv_e;
        mean[d] = *mu;
    }
    let present: [bool; M] = core::array::from_fn(|d| mask & (1 << d) != 0);
    let mut products = [[T::ZERO; M]; M];
    for h in innovations.chunks_exact_mut(M) {
        let mut ha = [T::ZERO; M];
        for (d, (v, a)) in h.iter_mut().zip(ha.iter_mut()).enumerate() {
            *v = if present[d] { *v - mu[d] } else { T::ZERO };
            *a = *v;
        }
        for i in 0..M {
            for j in 0..=i {
                products[i][j] += ha[i] * ha[j];
            }
        }
    }
    for i in 0..M {
        for j in 0..=i {
            s[i][j] = products[i][j];
            s[j][i] = products[i][j];
        }
    }
    true
}

/// The three rows of an M×N buffer when M = 3.
#[inline]
fn three_rows<T>(buf: &[T], n: usize) -> Option<[&[T]; 3]> {
    let (r0, rest) = buf.split_at_checked(n)?;
    let (r1, r2) = rest.split_at_checked(n)?;
    (r2.len() == n).then_some([r0, r1, r2])
}

/// As [`three_rows`], mutable.
#[inline]
fn three_rows_mut<T>(buf: &mut [T], n: usize) -> Option<[&mut [T]; 3]> {
    let (r0, rest) = buf.split_at_mut_checked(n)?;
    let (r1, r2) = rest.split_at_mut_checked(n)?;
    (r2.len() == n).then_some([r0, r1, r2])
}

/// Lanes of the blocked X += K ν pass: eight state entries, their 24 gains in registers (the
/// board's VFP has 32).
const LANES: usize = 8;

/// `LANES` consecutive entries of `x` from `at` (zeros when fewer are left).
#[inline(always)]
fn lanes<T: Real>(x: &[T], at: usize) -> [T; LANES] {
    match x.get(at..) {
        Some(&[a, b, c, d, e, f, g, h, ..]) => [a, b, c, d, e, f, g, h],
        _ => [T::ZERO; LANES],
    }
}

/// x + a·g, entry by entry.
#[inline(always)]
fn madd<T: Real>(x: [T; LANES], a: T, g: [T; LANES]) -> [T; LANES] {
    let [x0, x1, x2, x3, x4, x5, x6, x7] = x;
    [
        x0 + a * g[0],
        x1 + a * g[1],
        x2 + a * g[2],
        x3 + a * g[3],
        x4 + a * g[4],
        x5 + a * g[5],
        x6 + a * g[6],
        x7 + a * g[7],
    ]
}

/// Writes `v` into `x` from `at` (nothing when fewer than `LANES` entries are left).
#[inline(always)]
fn put<T: Real>(x: &mut [T], at: usize, v: [T; LANES]) {
    if let Some([a, b, c, d, e, f, g, h, ..]) = x.get_mut(at..) {
        (*a, *b, *c, *d) = (v[0], v[1], v[2], v[3]);
        (*e, *f, *g, *h) = (v[4], v[5], v[6], v[7]);
    }
}

/// Cᵀ = HA (X − x_1)ᵀ/(E−1) for three observed dofs (ur5, iiwa) into the three rows of
/// `gain`; `false` (nothing written) when N < 4 or the buffers do not fit.
///
/// Four state entries at a time (twelve sums: eight entries would spill the board's registers),
/// the members inner: the running sums stay in registers, each the sum over the members in
/// order of HA·(x − x_1), scaled by 1/(E−1) once at the end (the general path scales each
/// member's HA instead: the two round differently). The last block overlaps the one before
/// when 4 does not divide N: it recomputes the same sums.
///
/// `head` = (start, largest): the host's wide blocks (N ≥ `WIDE`) also put into `largest` the
/// largest |x| of the blocks holding the first `start` entries of every member (while the
/// entries are at hand: 0.965× the iiwa step time of [`members_head_max`]'s pass of its own);
/// `largest` is left as it is otherwise. Like that pass's it may take in some weights (the
/// blocks' entries past `start`), which decides as the exact maximum does: see there.
fn cross_covariance3<T: Real>(
    gain: &mut [T],
    ensemble: &[T],
    ha: &[T],
    n: usize,
    inv_e1: T,
    head: (usize, &mut Option<T>),
) -> bool {
    let (Some(first), Some([r0, r1, r2])) = (ensemble.get(..n), three_rows_mut(gain, n)) else {
        return false;
    };
    if n < 4 {
        return false;
    }
    #[cfg(not(target_arch = "arm"))]
    if n >= WIDE {
        let (start, largest) = head;
        let rows = [r0, r1, r2];
        *largest = Some(cross_covariance3_wide::<T, WIDE>(
            rows, ensemble, ha, first, n, inv_e1, start,
        ));
        return true;
    }
    #[cfg(target_arch = "arm")]
    let _ = head;
    let quad = |x: &[T], at: usize| match x.get(at..) {
        Some(&[a, b, c, d, ..]) => [a, b, c, d],
        _ => [T::ZERO; 4],
    };
    let put = |x: &mut [T], at: usize, v: [T; 4]| {
        if let Some([a, b, c, d, ..]) = x.get_mut(at..) {
            (*a, *b, *c, *d) = (v[0], v[1], v[2], v[3]);
        }
    };
    let mut i = 0;
    while i < n {
        let at = i.min(n - 4);
        let f = quad(first, at);
        let (mut c0, mut c1, mut c2) = ([T::ZERO; 4], [T::ZERO; 4], [T::ZERO; 4]);
        for (x, h) in ensemble.chunks_exact(n).zip(ha.chunks_exact(3)) {
            let &[h0, h1, h2] = h else {
                continue;
            };
            let q = quad(x, at);
            let d = [q[0] - f[0], q[1] - f[1], q[2] - f[2], q[3] - f[3]];
            let madd = |c: [T; 4], a: T| {
                [
                    c[0] + a * d[0],
                    c[1] + a * d[1],
                    c[2] + a * d[2],
                    c[3] + a * d[3],
                ]
            };
            c0 = madd(c0, h0);
            c1 = madd(c1, h1);
            c2 = madd(c2, h2);
        }
        // 1/(E−1) once per sum, not once per member and block.
        let scaled = |c: [T; 4]| [c[0] * inv_e1, c[1] * inv_e1, c[2] * inv_e1, c[3] * inv_e1];
        put(r0, at, scaled(c0));
        put(r1, at, scaled(c1));
        put(r2, at, scaled(c2));
        i += 4;
    }
    true
}

/// X ← X + K ν (eq. 29) for three observed dofs, `LANES` entries of K at a time in registers
/// and the members inner; each entry gets its three terms in dof order, as one member alone
/// would. `false` (nothing changed) when N < `LANES` or the buffers do not fit.
fn add_gain3<T: Real>(ensemble: &mut [T], gain: &[T], nu: &[T], n: usize) -> bool {
    let Some([k0, k1, k2]) = three_rows(gain, n) else {
        return false;
    };
    if n < LANES {
        return false;
    }
    #[cfg(not(target_arch = "arm"))]
    if n >= WIDE {
        add_gain3_wide::<T, WIDE>(ensemble, [k0, k1, k2], nu, n);
        return true;
    }
    let blocks = n / LANES * LANES;
    let mut at = 0;
    while at < blocks {
        let (g0, g1, g2) = (lanes(k0, at), lanes(k1, at), lanes(k2, at));
        for (x, v) in ensemble.chunks_exact_mut(n).zip(nu.chunks_exact(3)) {
            let &[v0, v1, v2] = v else {
                continue;
            };
            let y = madd(madd(madd(lanes(x, at), v0, g0), v1, g1), v2, g2);
            put(x, at, y);
        }
        at += LANES;
    }
    let tails = (
        k0.get(blocks..).unwrap_or(&[]),
        k1.get(blocks..).unwrap_or(&[]),
        k2.get(blocks..).unwrap_or(&[]),
    );
    for (x, v) in ensemble.chunks_exact_mut(n).zip(nu.chunks_exact(3)) {
        let (&[v0, v1, v2], Some(x)) = (v, x.get_mut(blocks..)) else {
            continue;
        };
        let gains = tails.0.iter().zip(tails.1).zip(tails.2);
        for (xi, ((&g0, &g1), &g2)) in x.iter_mut().zip(gains) {
            *xi = *xi + v0 * g0 + v1 * g1 + v2 * g2;
        }
    }
    true
}

/// ν_j ← α ν̄ + (1 − α) ν_j for the perturbed innovations (`m` per member), ν̄ their mean per
/// dof, Σ_j (ν_j / E) over the members in order ([`crate::Params::relaxation`]); returns the
/// largest |ν| afterwards ([`Real::abs_max`]: NaN if one is NaN). Each term is scaled before
/// it is added: no sum or difference of finite ν overflows to ∞ (a sum of E of them, or
/// ν_j − ν̄, could, and ∞ − ∞ had filled the ensemble with NaN). A dof missing from the
/// sample has ν = 0 in every member, and keeps it.
#[inline(never)]
fn relax<T: Real>(innovations: &mut [T], m: usize, inv_e: T, alpha: T) -> T {
    let m = m.max(1);
    let mut mean = [T::ZERO; MAX_DOFS];
    for h in innovations.chunks_exact(m) {
        for (s, &v) in mean.iter_mut().zip(h) {
            *s += v * inv_e;
        }
    }
    for s in &mut mean {
        *s *= alpha;
    }
    let keep = T::ONE - alpha;
    for h in innovations.chunks_exact_mut(m) {
        for (v, &mu) in h.iter_mut().zip(&mean) {
            *v = mu + keep * *v;
        }
    }
    T::abs_max(innovations)
}

/// State entries per block of the host's passes over the ensemble: wide enough for 256- and
/// 512-bit registers, which the board's 4- and 8-entry blocks leave idle. Every entry's
/// arithmetic is the same whatever the block, so the host and the board agree bit for bit.
/// The board keeps its own written-out blocks: the generic passes below at W = 4 and 8 took
/// its replay from 297k to 517k instructions per tick (`opt-level = "s"` keeps their loops
/// over the block).
#[cfg(not(target_arch = "arm"))]
const WIDE: usize = 16;

/// `W` consecutive entries of `x` from `at` (zeros when fewer are left).
#[cfg(not(target_arch = "arm"))]
#[inline(always)]
fn block<T: Real, const W: usize>(x: &[T], at: usize) -> [T; W] {
    x.get(at..at + W)
        .and_then(|s| s.try_into().ok())
        .unwrap_or([T::ZERO; W])
}

/// Writes `v` into `x` from `at` (nothing when fewer than `W` entries are left).
#[cfg(not(target_arch = "arm"))]
#[inline(always)]
fn put_block<T: Real, const W: usize>(x: &mut [T], at: usize, v: [T; W]) {
    if let Some(s) = x.get_mut(at..at + W) {
        s.copy_from_slice(&v);
    }
}

/// [`cross_covariance3`] in blocks of `W` entries (N ≥ `W`): the same sums in the same order.
#[cfg(not(target_arch = "arm"))]
fn cross_covariance3_wide<T: Real, const W: usize>(
    rows: [&mut [T]; 3],
    ensemble: &[T],
    ha: &[T],
    first: &[T],
    n: usize,
    inv_e1: T,
    head: usize,
) -> T {
    let [r0, r1, r2] = rows;
    let mut largest = [T::ZERO; W];
    let mut i = 0;
    while i < n {
        let at = i.min(n - W);
        let f: [T; W] = block(first, at);
        let c = if at < head {
            block_sums::<T, W, true>(ensemble, ha, &f, n, at, &mut largest)
        } else {
            block_sums::<T, W, false>(ensemble, ha, &f, n, at, &mut largest)
        };
        for (row, c) in [&mut *r0, &mut *r1, &mut *r2].into_iter().zip(c) {
            put_block(row, at, c.map(|v| v * inv_e1));
        }
        i += W;
    }
    largest.iter().fold(T::ZERO, |acc, &l| acc.max_of(l))
}

/// One block of `cross_covariance3_wide`: the three rows' sums over the members at entries
/// `at..at + W`; with `HEAD`, also the largest |x| of those entries into `largest`.
#[cfg(not(target_arch = "arm"))]
#[inline(always)]
fn block_sums<T: Real, const W: usize, const HEAD: bool>(
    ensemble: &[T],
    ha: &[T],
    f: &[T; W],
    n: usize,
    at: usize,
    largest: &mut [T; W],
) -> [[T; W]; 3] {
    let mut c = [[T::ZERO; W]; 3];
    for (x, h) in ensemble.chunks_exact(n).zip(ha.chunks_exact(3)) {
        let &[h0, h1, h2] = h else {
            continue;
        };
        let q: [T; W] = block(x, at);
        for l in 0..W {
            let d = q[l] - f[l];
            c[0][l] += h0 * d;
            c[1][l] += h1 * d;
            c[2][l] += h2 * d;
        }
        if HEAD {
            for (m, &v) in largest.iter_mut().zip(&q) {
                *m = m.max_of(v.abs());
            }
        }
    }
    c
}

/// [`add_gain3`] in blocks of `W` entries (N ≥ `W`), the entries past the last whole block one
/// by one: the same three terms per entry in the same order.
#[cfg(not(target_arch = "arm"))]
fn add_gain3_wide<'a, T: Real, const W: usize>(
    ensemble: &mut [T],
    k: [&'a [T]; 3],
    nu: &[T],
    n: usize,
) {
    let full = n / W * W;
    let mut at = 0;
    while at < full {
        let g: [[T; W]; 3] = k.map(|row| block(row, at));
        for (x, v) in ensemble.chunks_exact_mut(n).zip(nu.chunks_exact(3)) {
            let &[v0, v1, v2] = v else {
                continue;
            };
            let mut y: [T; W] = block(x, at);
            for l in 0..W {
                y[l] = y[l] + v0 * g[0][l] + v1 * g[1][l] + v2 * g[2][l];
            }
            put_block(x, at, y);
        }
        at += W;
    }
    if full < n {
        for (x, v) in ensemble.chunks_exact_mut(n).zip(nu.chunks_exact(3)) {
            let (&[v0, v1, v2], Some(x)) = (v, x.get_mut(full..)) else {
                continue;
            };
            let tail = |row: &'a [T]| row.get(full..).unwrap_or(&[]);
            let gains = tail(k[0]).iter().zip(tail(k[1])).zip(tail(k[2]));
            for (xi, ((&g0, &g1), &g2)) in x.iter_mut().zip(gains) {
                *xi = *xi + v0 * g0 + v1 * g1 + v2 * g2;
            }
        }
    }
}

/// ν = y + ε − (HA + μ), the perturbed innovation (eq. 27–28) from a member's deviation HA:
/// the one expression every path takes, so that they round alike.
#[inline(always)]
fn perturbed<T: Real>(y: T, eps: T, ha: T, mu: T) -> T {
    y + eps - (ha + mu)
}

/// The perturbed innovations (eq. 27–28) of every dof present, `BATCH` entries of the buffer
/// at a time with one batch of draws, as long as whole batches are left: each entry the same
/// arithmetic on the same draw as one at a time, then the rest of the member the last batch
/// ended in. Returns how many entries it did (whole members) and the largest |ν| among them.
#[cfg(not(target_arch = "arm"))]
fn perturb_batches<T: Real, R: RngCore>(
    innovations: &mut [T],
    values: &[T],
    mean: &[T; MAX_DOFS],
    sd: &[T; MAX_DOFS],
    m: usize,
    draws: &mut Draws<T>,
    rng: &mut R,
) -> (usize, T) {
    const BATCH: usize = 16;
    let m = m.clamp(1, MAX_DOFS);
    // Each dof's y, μ and σ repeated along BATCH + m entries: a batch that starts at dof s
    // reads them from entry s.
    let mut pattern = [[T::ZERO; MAX_DOFS + BATCH]; 3];
    for i in 0..m + BATCH {
        let d = i % m;
        pattern[0][i] = values.get(d).copied().unwrap_or(T::ZERO);
        pattern[1][i] = mean[d];
        pattern[2][i] = sd[d];
    }
    let mut largest = [T::ZERO; BATCH];
    let (mut done, mut at) = (0, 0);
    for chunk in innovations.chunks_exact_mut(BATCH) {
        let Some(z) = draws.batch(rng) else {
            break;
        };
        let (Some(y), Some(mu), Some(sdd)) = (
            pattern[0].get(at..at + BATCH),
            pattern[1].get(at..at + BATCH),
            pattern[2].get(at..at + BATCH),
        ) else {
            break;
        };
        for l in 0..BATCH {
            chunk[l] = perturbed(y[l], sdd[l] * z[l], chunk[l], mu[l]);
            largest[l] = largest[l].max_of(chunk[l].abs());
        }
        done += BATCH;
        at = (at + BATCH) % m;
    }
    // The rest of a member the batches ended inside, one draw at a time: the caller goes on
    // from a member's start.
    let mut largest = largest.iter().fold(T::ZERO, |acc, &v| acc.max_of(v));
    for (i, v) in innovations
        .iter_mut()
        .enumerate()
        .take(done.div_ceil(m) * m)
        .skip(done)
    {
        let d = i % m;
        *v = perturbed(pattern[0][d], sd[d] * draws.draw(rng), *v, mean[d]);
        largest = largest.max_of(v.abs());
    }
    (done.div_ceil(m) * m, largest)
}

/// The largest |x| over the first `start` entries of every member (the phase, its velocity and
/// the LMO), for the overflow check, which takes it only as `head.max_of(w)` with `w` at least
/// every weight's |x|, where the host's M = 3 cross-covariance has not taken it in passing
/// ([`cross_covariance3`]). The host scans each member's first ⌈start/16⌉·16 entries instead, in
/// whole vectors into one set of lanes for all the members: the weights it takes in past
/// `start` are at most `w`, so every decision is the exact maximum's (per member, a call,
/// a tail and a horizontal maximum had cost more than the scan).
fn members_head_max<T: Real>(ensemble: &[T], n: usize, start: usize) -> T {
    #[cfg(not(target_arch = "arm"))]
    {
        const W: usize = 16;
        let span = start.div_ceil(W) * W;
        if span <= n {
            let mut lanes = [T::ZERO; W];
            for x in ensemble.chunks_exact(n.max(1)) {
                for chunk in x.get(..span).unwrap_or_default().chunks_exact(W) {
                    for (l, &v) in lanes.iter_mut().zip(chunk) {
                        *l = l.max_of(v.abs());
                    }
                }
            }
            return lanes.iter().fold(T::ZERO, |acc, &l| acc.max_of(l));
        }
    }
    members_abs_max(ensemble, n, 0..start)
}

/// The largest |x| over the entries `range` of every member (N = `n` values) of `ensemble`.
fn members_abs_max<T: Real>(ensemble: &[T], n: usize, range: core::ops::Range<usize>) -> T {
    ensemble.chunks_exact(n.max(1)).fold(T::ZERO, |acc, x| {
        acc.max_of(T::abs_max(x.get(range.clone()).unwrap_or(&[])))
    })
}

/// y ← y + a·x
#[inline]
pub(crate) fn axpy<T: Real>(y: &mut [T], a: T, x: &[T]) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

#[inline]
fn scale<T: Real>(y: &mut [T], a: T) {
    y.iter_mut().for_each(|v| *v *= a);
}

#[inline]
fn full_mask(m: usize) -> u32 {
    if m >= 32 {
        u32::MAX
    } else {
        (1u32 << m) - 1
    }
}

fn sample_length(expected: usize, found: usize) -> Error {
    Error::SampleLength {
        expected: expected as u16,
        found: found.min(usize::from(u16::MAX)) as u16,
    }
}

fn check_parts<T>(parts: &Parts<'_, T>, n: usize, e: usize, m: usize) -> Result<(), Error> {
    Error::check_dim(b'E', parts.ensemble.len(), e * n)?;
    Error::check_dim(b'S', parts.innovations.len(), e * m)?;
    Error::check_dim(b'S', parts.gain.len(), m * n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible spread of values around `centre`.
    fn values(len: usize, seed: u64, centre: f32) -> std::vec::Vec<f32> {
        let mut rng = Pcg32::seed_from_u64(seed);
        (0..len)
            .map(|_| centre + f32::uniform(&mut rng) - 0.5)
            .collect()
    }

    /// The batched perturbation gives each entry the value of the one-at-a-time formula with
    /// its own draw, for every dof count and on either side of the batch width, and leaves the
    /// rest of the draws to the single ones.
    #[test]
    fn batched_perturbations_equal_the_one_at_a_time_formula() {
        for m in [1, 2, 3, 5, 7, 16] {
            for e in [2, 5, 17, 45] {
                let len = e * m;
                let h = values(len, (m * 100 + e) as u64, 0.0);
                let y = values(m, 7, 0.3);
                let mut mean = [0.0f32; MAX_DOFS];
                let mut sd = [0.0f32; MAX_DOFS];
                for d in 0..m {
                    (mean[d], sd[d]) = (0.01 * d as f32, 0.1 + 0.01 * d as f32);
                }
                let mut rng = Pcg32::seed_from_u64(3);
                let mut draws = Draws::<f32>::new(len);
                let mut got = h.clone();
                let (done, largest) =
                    perturb_batches(&mut got, &y, &mean, &sd, m, &mut draws, &mut rng);
                // Whole batches, then the rest of the member the last one ended in.
                assert_eq!(done, (len / 16 * 16).div_ceil(m) * m, "m {m}, e {e}");
                let mut reference = Pcg32::seed_from_u64(3);
                let mut one = Draws::<f32>::new(len);
                let mut max = 0.0f32;
                for i in 0..done {
                    let d = i % m;
                    let eps = sd[d] * one.draw(&mut reference);
                    let v = y[d] + eps - (h[i] + mean[d]);
                    assert_eq!(got[i].to_bits(), v.to_bits(), "m {m}, e {e}, entry {i}");
                    max = max.max_of(v.abs());
                }
                assert_eq!(largest.to_bits(), max.to_bits());
                assert_eq!(got[done..], h[done..], "entries past the batches untouched");
                for _ in done..len {
                    let a = draws.draw(&mut rng);
                    assert_eq!(a.to_bits(), one.draw(&mut reference).to_bits());
                }
            }
        }
    }

    /// The host's head maxima (a pass of its own, and the M = 3 cross-covariance's), which also
    /// take in some weights, decide as the exact one: with the weights' maximum (or anything
    /// above it) each gives the same value, whether the head or a weight holds the largest |x|.
    #[test]
    fn the_head_maximum_decides_as_the_exact_one() {
        let e = 5;
        for (n, start) in [
            (3, 2),
            (40, 38),
            (158, 38),
            (242, 86),
            (31, 4),
            (17, 16),
            (16, 16),
        ] {
            for (seed, scale) in [(1, 1.0f32), (2, 1e6), (3, 1e-6)] {
                let mut ensemble = values(e * n, seed + n as u64, 0.0);
                // The head's entries scaled, so that either part may hold the maximum.
                for x in ensemble.chunks_exact_mut(n) {
                    x[..start].iter_mut().for_each(|v| *v *= scale);
                }
                let exact = members_abs_max(&ensemble, n, 0..start);
                let weights = members_abs_max(&ensemble, n, start..n);
                // The pass of its own, and the M = 3 cross-covariance's (from N = WIDE).
                let mut heads = std::vec![members_head_max(&ensemble, n, start)];
                let (mut gain, ha) = (std::vec![0.0; 3 * n], values(e * 3, seed, 0.0));
                let mut head = None;
                let wrote =
                    cross_covariance3(&mut gain, &ensemble, &ha, n, 0.25, (start, &mut head));
                assert_eq!(wrote, n >= 4, "n {n}");
                assert_eq!(head.is_some(), n >= WIDE, "n {n}");
                heads.extend(head);
                for head in heads {
                    assert!(head >= exact, "n {n}, start {start}");
                    for w in [weights, weights * 2.0] {
                        let (a, b) = (head.max_of(w), exact.max_of(w));
                        assert_eq!(a.to_bits(), b.to_bits(), "n {n}, start {start}");
                    }
                }
            }
        }
    }

    /// A space's dots give each dof the sum over the functions in order, whatever the dof count
    /// (the host's padded vectors of 8 or 16 lanes), for every lane of the basis rows; a lane
    /// group's dots ([`SpaceWeights::dots_lanes`]) each member's own.
    #[test]
    fn the_dots_equal_the_per_dof_sums_for_every_dof_count() {
        let basis = 9;
        let phi: Rows<f32> =
            core::array::from_fn(|f| core::array::from_fn(|l| 0.1 + (f * 7 + l) as f32 / 37.0));
        for dofs in 1..=MAX_DOFS {
            let start = 2;
            let x = values(start + basis * dofs + 3, dofs as u64, 0.0);
            let weights = SpaceWeights { start, basis, dofs };
            for l in [0, MEMBER_LANES - 1] {
                let mut out = [f32::NAN; MAX_DOFS];
                weights.dots(&x, &phi, l, &mut out);
                for (d, &o) in out.iter().enumerate().take(dofs) {
                    let sum =
                        (0..basis).fold(0.0f32, |acc, f| acc + phi[f][l] * x[start + f * dofs + d]);
                    assert_eq!(o.to_bits(), sum.to_bits(), "{dofs} dofs, dof {d}, lane {l}");
                }
            }
            // A whole group at once: each member's sums as one member's alone, in its lane,
            // for a full group and for a last group of fewer members.
            let n = start + basis * dofs + 3;
            for members in [MEMBER_LANES, 3] {
                let chunk = values(n * members, 100 + dofs as u64, 0.0);
                let mut out = [[f32::NAN; MAX_DOFS]; MEMBER_LANES];
                weights.dots_lanes(&chunk, n, &phi, &mut out);
                for (l, x) in chunk.chunks_exact(n).enumerate() {
                    let mut one = [f32::NAN; MAX_DOFS];
                    weights.dots(x, &phi, l, &mut one);
                    for d in 0..dofs {
                        assert_eq!(
                            out[l][d].to_bits(),
                            one[d].to_bits(),
                            "{dofs} dofs, lane {l}"
                        );
                    }
                }
            }
        }
    }

    /// Both M = 3 passes give, at every N and on either side of the block widths, the bits of
    /// the plain per-entry sums they are written to reproduce.
    #[test]
    fn the_blocked_passes_equal_the_per_entry_sums() {
        let e = 7;
        for n in [4, 5, 8, 9, 15, 16, 17, 31, 32, 158] {
            let ensemble = values(e * n, n as u64, 0.5);
            let ha = values(e * 3, 100 + n as u64, 0.0);
            let inv_e1 = 1.0 / (e - 1) as f32;

            let mut gain = std::vec![0.0; 3 * n];
            let mut head = None;
            assert!(cross_covariance3(
                &mut gain,
                &ensemble,
                &ha,
                n,
                inv_e1,
                (2, &mut head)
            ));
            for k in 0..3 {
                for i in 0..n {
                    let sum = (0..e).fold(0.0f32, |acc, j| {
                        acc + ha[j * 3 + k] * (ensemble[j * n + i] - ensemble[i])
                    });
                    assert_eq!(gain[k * n + i].to_bits(), (sum * inv_e1).to_bits());
                }
            }

            let mut updated = ensemble.clone();
            let nu = values(e * 3, 200 + n as u64, 0.0);
            if add_gain3(&mut updated, &gain, &nu, n) {
                for j in 0..e {
                    for i in 0..n {
                        let v = &nu[j * 3..j * 3 + 3];
                        let x = ensemble[j * n + i]
                            + v[0] * gain[i]
                            + v[1] * gain[n + i]
                            + v[2] * gain[2 * n + i];
                        assert_eq!(updated[j * n + i].to_bits(), x.to_bits());
                    }
                }
            } else {
                assert!(n < LANES);
            }
        }
    }

    /// The one-pass innovation sums give the general loops' means, deviations and S sums, bit
    /// for bit, for every dof count they cover, with dofs missing or not.
    #[test]
    fn the_one_pass_innovation_sums_equal_the_general_ones() {
        fn check<const M: usize>() {
            for e in [2, 7, 45] {
                for mask in 1..(1u32 << M) {
                    let h = values(e * M, (M * 1000 + e) as u64 + u64::from(mask), 0.3);
                    let inv_e = 1.0 / e as f32;
                    let (mut a, mut b) = (h.clone(), h);
                    let (mut mean_a, mut mean_b) = ([0.0f32; MAX_DOFS], [0.0f32; MAX_DOFS]);
                    let zero = [[0.0f32; MAX_DOFS]; MAX_DOFS];
                    let (mut s_a, mut s_b) = (zero, zero);
                    innovation_sums_any(&mut a, M, mask, inv_e, &mut mean_a, &mut s_a);
                    assert!(innovation_sums::<f32, M>(
                        &mut b,
                        mask,
                        inv_e,
                        &mut mean_b,
                        &mut s_b
                    ));
                    let bits =
                        |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<std::vec::Vec<_>>();
                    assert_eq!(
                        bits(&a),
                        bits(&b),
                        "deviations, M = {M}, E = {e}, mask {mask:b}"
                    );
                    assert_eq!(bits(&mean_a), bits(&mean_b), "means, M = {M}, E = {e}");
                    assert_eq!(
                        bits(s_a.as_flattened()),
                        bits(s_b.as_flattened()),
                        "S, M = {M}"
                    );
                }
            }
            let mut short = std::vec![0.0f32; M + 1];
            let (mut mean, mut s) = ([0.0f32; MAX_DOFS], [[0.0f32; MAX_DOFS]; MAX_DOFS]);
            assert_eq!(
                innovation_sums::<f32, M>(&mut short, 1, 1.0, &mut mean, &mut s),
                M == 1
            );
        }
        check::<1>();
        check::<2>();
        check::<3>();
    }
}
