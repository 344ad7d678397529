//! What one step hands back to the control loop.

use crate::{layout::MAX_DOFS, Real};

/// What happened to the sample of this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Status {
    /// Every observed dof was used in the update.
    Accepted,
    /// Some observed dofs were missing; the present ones were used.
    Partial,
    /// No sample: predict only.
    Missing,
    /// The normalised innovation squared exceeded the gate: predict only.
    Outlier,
}

/// Mean and variance per dof of one space's estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate<T> {
    pub(crate) len: usize,
    pub(crate) mean: [T; MAX_DOFS],
    pub(crate) var: [T; MAX_DOFS],
}

impl<T: Real> Estimate<T> {
    /// An estimate of `len` dofs, all zero.
    pub fn empty(len: usize) -> Self {
        Self {
            len: len.min(MAX_DOFS),
            mean: [T::ZERO; MAX_DOFS],
            var: [T::ZERO; MAX_DOFS],
        }
    }

    /// An estimate from means and variances (at most [`MAX_DOFS`] of each are kept).
    pub fn from_parts(mean: &[T], var: &[T]) -> Self {
        let mut e = Self::empty(mean.len().min(var.len()));
        for (dst, src) in e.mean.iter_mut().zip(mean) {
            *dst = *src;
        }
        for (dst, src) in e.var.iter_mut().zip(var) {
            *dst = *src;
        }
        e
    }

    /// Number of dofs.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the space is absent from the model.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Mean per dof.
    pub fn mean(&self) -> &[T] {
        self.mean.get(..self.len).unwrap_or(&[])
    }

    /// Variance per dof.
    pub fn var(&self) -> &[T] {
        self.var.get(..self.len).unwrap_or(&[])
    }
}

/// The outputs of one step (eq. 31–34).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<T> {
    /// What happened to the sample.
    pub status: Status,
    /// Normalised innovation squared ν̄ᵀ S⁻¹ ν̄ of the sample (0 when there was none), always
    /// finite: the scalar's largest value when it overflows (a finite sample far enough off).
    pub nis: T,
    /// Ensemble mean of the phase δ.
    pub phase: T,
    /// Ensemble variance of the phase.
    pub phase_var: T,
    /// Ensemble mean of the phase velocity (phase per sample).
    pub phase_velocity: T,
    /// Task-space target ξ^T (eq. 31); empty without a task space.
    pub task: Estimate<T>,
    /// Joint-space estimate ξ^J from the joint weights (eq. 32).
    pub joint: Estimate<T>,
    /// Joint-space estimate ξ^J* = L ξ^T through the LMO (eq. 33); empty without an LMO.
    pub mapped: Estimate<T>,
    /// The fused joint command (eq. 7); the joint estimate itself without an LMO.
    pub fused: Estimate<T>,
}
