//! The model's parameters besides the ensemble: what training hands to the filter.

use crate::{layout::MAX_DOFS, Error, Layout, Real};
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// How the two joint-space estimates are combined (eq. 7).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Fusion {
    /// Per joint, each mean weighted by the other's variance (the paper's form).
    #[default]
    Diagonal,
    /// The product of the two full-covariance Gaussians over all joints.
    Full,
}

/// Process noise, as standard deviations per sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Noise<T> {
    /// On the phase δ.
    pub phase: T,
    /// On the phase velocity δ̇ (phase per sample, per sample).
    pub phase_velocity: T,
    /// On every LMO entry.
    pub lmo: T,
}

/// Everything the filter needs besides the ensemble itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params<T> {
    /// Where everything sits in a member's state.
    pub layout: Layout<T>,
    /// Ensemble size E, at least 2.
    pub members: u16,
    /// Measurement noise R: one variance per observed dof (eq. 30).
    pub measurement_variance: Vec<T, MAX_DOFS>,
    /// Process noise Q.
    pub noise: Noise<T>,
    /// Lowest phase velocity a member may take (phase per sample), ≥ 0.
    pub phase_velocity_min: T,
    /// Highest phase velocity a member may take, ≥ the lowest.
    pub phase_velocity_max: T,
    /// Innovation gate: a sample whose normalised innovation squared exceeds this is rejected
    /// as an outlier (predict only). `None` accepts every finite sample.
    pub gate: Option<T>,
    /// Fusion of the two joint-space estimates.
    pub fusion: Fusion,
    /// Seed of the filter's random stream.
    pub seed: u64,
    /// The rate of the training demos, in millihertz (120 Hz is 120 000), when known. The
    /// phase velocity is per sample, so the filter must be stepped at this rate: the firmware
    /// refuses a model trained at another rate than its loop's. `None` for a file that does
    /// not say (format versions 1 and 2). Written after the body's other fields (FORMAT.md).
    #[serde(skip)]
    pub rate_millihertz: Option<u32>,
    /// Relaxation to the prior perturbations α (Zhang, Snyder and Sun 2004), 0 < α ≤ 1: each
    /// update moves the members' deviations from their mean only 1 − α of the way the EnKF
    /// update would, against the spread an ensemble of few members loses in its updates. It
    /// only slows the update's narrowing (α = 1 stops it), so unlike a multiplicative inflation
    /// it does not widen the ensemble where the samples do not pull it in. Done on the
    /// perturbed innovations: ν_j ← α ν̄ + (1 − α) ν_j, then X ← X + K ν as without; 1 − α
    /// must not round to 1. `None` leaves the update as it is. Written after the rate, format
    /// version 4 (FORMAT.md); a file of version 1 to 3 has none.
    #[serde(skip)]
    pub relaxation: Option<T>,
}

impl<T: Real> Params<T> {
    /// The same parameters in another scalar, every value rounded to it.
    pub fn cast<U: Real>(&self) -> Params<U> {
        let c = |v: T| U::from_f64(v.to_f64());
        let mut measurement_variance = Vec::new();
        for &r in &self.measurement_variance {
            // As many entries as `self` holds: the push cannot fail.
            let _ = measurement_variance.push(c(r));
        }
        Params {
            layout: self.layout.cast(),
            members: self.members,
            measurement_variance,
            noise: Noise {
                phase: c(self.noise.phase),
                phase_velocity: c(self.noise.phase_velocity),
                lmo: c(self.noise.lmo),
            },
            phase_velocity_min: c(self.phase_velocity_min),
            phase_velocity_max: c(self.phase_velocity_max),
            gate: self.gate.map(c),
            fusion: self.fusion,
            seed: self.seed,
            rate_millihertz: self.rate_millihertz,
            // A relaxation that does nothing in `U` (1 − α rounds to 1, α = 0 among them) is
            // none: it is not a valid one.
            relaxation: self.relaxation.map(c).filter(|&a| U::ONE - a != U::ONE),
        }
    }

    /// Checks the layout and every parameter.
    ///
    /// # Errors
    /// [`Error::Layout`] for an invalid layout; [`Error::Dimension`] when R does not have one
    /// entry per observed dof; [`Error::Parameter`] for fewer than 2 members, a variance that is
    /// not finite and positive, a negative or non-finite noise, a bad phase-velocity range, a
    /// gate that is not positive, a rate of 0 Hz, or a relaxation that is not in (0, 1] or so
    /// small that 1 − α rounds to 1 (it would do nothing).
    pub fn validate(&self) -> Result<(), Error> {
        self.layout.validate()?;
        let m = self.layout.observed_len();
        if self.measurement_variance.len() != m {
            return Err(Error::Dimension {
                what: b'M',
                expected: m as u32,
                found: self.measurement_variance.len() as u32,
            });
        }
        let positive = |v: T| v.is_finite() && v > T::ZERO;
        let non_negative = |v: T| v.is_finite() && v >= T::ZERO;
        let ok = self.members >= 2
            && self.measurement_variance.iter().all(|&r| positive(r))
            && non_negative(self.noise.phase)
            && non_negative(self.noise.phase_velocity)
            && non_negative(self.noise.lmo)
            && non_negative(self.phase_velocity_min)
            && self.phase_velocity_max.is_finite()
            && self.phase_velocity_max >= self.phase_velocity_min
            && self.gate.is_none_or(positive)
            && self.rate_millihertz != Some(0)
            && self
                .relaxation
                .is_none_or(|a| a > T::ZERO && a <= T::ONE && T::ONE - a != T::ONE);
        if ok {
            Ok(())
        } else {
            Err(Error::Parameter)
        }
    }
}
