//! Where each part of a member's state sits: x = [δ, δ̇, ℓ, w] (DESIGN.md §2).

use crate::{basis::MAX_BASIS, Basis, Error, Real};
use heapless::Vec;
use nalgebra::{DMatrixView, Dyn};
use serde::{Deserialize, Serialize};

/// Most spaces one model may have.
pub const MAX_SPACES: usize = 8;
/// Most degrees of freedom in one space, and most observed dofs M in all.
pub const MAX_DOFS: usize = 16;
/// Highest order o of the linear mapping operator's Taylor expansion.
pub const MAX_ORDER: u8 = 5;
/// Index of the phase δ in the state.
pub const PHASE: usize = 0;
/// Index of the phase velocity δ̇ (phase per sample) in the state.
pub const PHASE_VELOCITY: usize = 1;
/// Index where the LMO terms start.
const LMO_START: usize = 2;

/// What a space stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Role {
    /// Measured every sample: the human hand, held object or ball (`O`).
    Observed,
    /// The robot's task space, the LMO's source (`T`).
    Task,
    /// The robot's joint space, the LMO's target and the fused command (`J`).
    Joint,
    /// Carried in the state and forecast, not measured and not commanded.
    Other,
}

/// One group of dofs sharing a basis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Space<T> {
    /// What the space stands for.
    pub role: Role,
    /// Degrees of freedom D_g, 1 ..= [`MAX_DOFS`].
    pub dofs: u16,
    /// The basis every dof of the space uses.
    pub basis: Basis<T>,
}

impl<T: Real> Space<T> {
    /// Number of weights D_g·B_g.
    #[inline]
    pub fn weights(&self) -> usize {
        usize::from(self.dofs) * usize::from(self.basis.count)
    }
}

/// The state layout of a model: its spaces and the LMO order.
///
/// The weights of space g follow the LMO terms, space after space; within a space, basis
/// function after basis function, each function's D_g weights (one per dof) contiguous: weight
/// (d, k) of space g is at [`Layout::weight_index`]`(g, d, k)` = start + k·D_g + d. (The
/// filter's sums over the functions then take every dof of a space in one vector.) The LMO
/// terms ℓ = [vec L, vec L', …] map the task space (n = D_T) to the joint space (m = D_J); each
/// term is an m×n matrix stored column-major (nalgebra's order), derivatives taken with respect
/// to the phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layout<T> {
    /// The spaces, in state order.
    pub spaces: Vec<Space<T>, MAX_SPACES>,
    /// Taylor order o of the LMO (number of terms), 0 for no LMO, at most [`MAX_ORDER`].
    pub lmo_order: u8,
}

impl<T: Real> Layout<T> {
    /// The same layout in another scalar (basis widths and centres rounded to it).
    pub fn cast<U: Real>(&self) -> Layout<U> {
        let mut spaces = Vec::new();
        for s in &self.spaces {
            // As many spaces as `self` holds: the push cannot fail.
            let _ = spaces.push(Space {
                role: s.role,
                dofs: s.dofs,
                basis: s.basis.cast(),
            });
        }
        Layout {
            spaces,
            lmo_order: self.lmo_order,
        }
    }

    /// Checks every count, width and role.
    ///
    /// # Errors
    /// [`Error::Layout`] when a space has no dofs or too many, a basis is invalid, there is no
    /// observed space, more than one task or joint space, more than [`MAX_DOFS`] observed dofs,
    /// or an LMO of order above [`MAX_ORDER`] or without both a task and a joint space.
    pub fn validate(&self) -> Result<(), Error> {
        for space in &self.spaces {
            space.basis.validate()?;
            if space.dofs == 0 || usize::from(space.dofs) > MAX_DOFS {
                return Err(Error::Layout);
            }
        }
        let count = |role| self.spaces.iter().filter(|s| s.role == role).count();
        let observed = self.observed_len();
        if count(Role::Observed) == 0 || observed == 0 || observed > MAX_DOFS {
            return Err(Error::Layout);
        }
        if count(Role::Task) > 1 || count(Role::Joint) > 1 {
            return Err(Error::Layout);
        }
        let lmo_ok = self.lmo_order == 0
            || (self.lmo_order <= MAX_ORDER && self.task().is_some() && self.joint().is_some());
        if !lmo_ok {
            return Err(Error::Layout);
        }
        Ok(())
    }

    /// Index of the task space.
    pub fn task(&self) -> Option<usize> {
        self.spaces.iter().position(|s| s.role == Role::Task)
    }

    /// Index of the joint space.
    pub fn joint(&self) -> Option<usize> {
        self.spaces.iter().position(|s| s.role == Role::Joint)
    }

    /// Observed dofs M: the dofs of every observed space, in space order.
    pub fn observed_len(&self) -> usize {
        self.spaces
            .iter()
            .filter(|s| s.role == Role::Observed)
            .map(|s| usize::from(s.dofs))
            .sum()
    }

    /// The LMO's shape (m = D_J, n = D_T, o), if the model has one.
    pub fn lmo_shape(&self) -> Option<(usize, usize, usize)> {
        if self.lmo_order == 0 {
            return None;
        }
        let m = self.spaces.get(self.joint()?)?.dofs;
        let n = self.spaces.get(self.task()?)?.dofs;
        Some((usize::from(m), usize::from(n), usize::from(self.lmo_order)))
    }

    /// Entries of one LMO term (m·n), 0 without an LMO.
    pub fn lmo_term_len(&self) -> usize {
        self.lmo_shape().map_or(0, |(m, n, _)| m * n)
    }

    /// Entries of the whole LMO part of the state (o·m·n).
    pub fn lmo_len(&self) -> usize {
        self.lmo_shape().map_or(0, |(m, n, o)| m * n * o)
    }

    /// Offset of the first weight of space `g` (the state length for `g` = number of spaces).
    pub fn weights_offset(&self, g: usize) -> usize {
        LMO_START
            + self.lmo_len()
            + self
                .spaces
                .iter()
                .take(g)
                .map(Space::weights)
                .sum::<usize>()
    }

    /// State length N = 2 + o·m·n + Σ D_g·B_g.
    pub fn state_len(&self) -> usize {
        self.weights_offset(self.spaces.len())
    }

    /// Where weight `k` (basis function k) of dof `d` of space `g` sits in a member's state;
    /// `None` when out of range.
    pub fn weight_index(&self, g: usize, d: usize, k: usize) -> Option<usize> {
        let space = self.spaces.get(g)?;
        let (dofs, b) = (usize::from(space.dofs), usize::from(space.basis.count));
        (d < dofs && k < b).then(|| self.weights_offset(g) + k * dofs + d)
    }

    /// The B_g weights of dof `d` of space `g` inside a member's state, function after
    /// function (every D_g-th value of the space's weights); empty when out of range.
    pub fn dof_weights<'x>(
        &self,
        x: &'x [T],
        g: usize,
        d: usize,
    ) -> core::iter::StepBy<core::iter::Skip<core::slice::Iter<'x, T>>> {
        let (start, dofs, b) = self.spaces.get(g).map_or((0, 1, 0), |s| {
            (
                self.weights_offset(g),
                usize::from(s.dofs),
                usize::from(s.basis.count),
            )
        });
        let all = if d < dofs {
            x.get(start..start + dofs * b).unwrap_or(&[])
        } else {
            &[]
        };
        all.iter().skip(d).step_by(dofs.max(1))
    }

    /// LMO term `k` (L for 0, L' for 1, …) of a member's state as an m×n matrix view.
    pub fn lmo_term<'x>(&self, x: &'x [T], k: usize) -> Option<DMatrixView<'x, T>> {
        let (m, n, o) = self.lmo_shape()?;
        if k >= o {
            return None;
        }
        let start = LMO_START + k * m * n;
        let slice = x.get(start..start + m * n)?;
        Some(DMatrixView::from_slice_generic(slice, Dyn(m), Dyn(n)))
    }

    /// The whole LMO part of a member's state, mutable (terms in order, each column-major).
    pub fn lmo_mut<'x>(&self, x: &'x mut [T]) -> &'x mut [T] {
        let len = self.lmo_len();
        x.get_mut(LMO_START..LMO_START + len).unwrap_or(&mut [])
    }

    /// Largest basis count of any space (for scratch sizing).
    pub fn max_basis(&self) -> usize {
        self.spaces
            .iter()
            .map(|s| usize::from(s.basis.count))
            .max()
            .unwrap_or(0)
            .min(MAX_BASIS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn ur5() -> Layout<f64> {
        let mut spaces = Vec::new();
        for (role, dofs, count, width) in [
            (Role::Observed, 3, 13, 0.01),
            (Role::Task, 3, 9, 0.01),
            (Role::Joint, 6, 9, 0.04),
        ] {
            let _ = spaces.push(Space {
                role,
                dofs,
                basis: Basis::new(count, width),
            });
        }
        Layout {
            spaces,
            lmo_order: 2,
        }
    }

    #[test]
    fn ur5_sizes_match_design() {
        let l = ur5();
        l.validate().unwrap();
        assert_eq!(l.state_len(), 158);
        assert_eq!(l.observed_len(), 3);
        assert_eq!(l.lmo_shape(), Some((6, 3, 2)));
        assert_eq!(l.weights_offset(0), 2 + 36);
        assert_eq!(l.weights_offset(1), 2 + 36 + 39);
    }

    #[test]
    fn named_views_point_at_the_right_entries() {
        let l = ur5();
        let x: std::vec::Vec<f64> = (0..158).map(f64::from).collect();
        // Space 1 (3 dofs × 9 functions) starts at 2 + 36 + 39; dof 2 is every third value.
        let start = 2 + 36 + 39;
        let expected: std::vec::Vec<f64> = (0..9).map(|k| x[start + 3 * k + 2]).collect();
        assert_eq!(
            l.dof_weights(&x, 1, 2)
                .copied()
                .collect::<std::vec::Vec<_>>(),
            expected
        );
        assert_eq!(l.weight_index(1, 2, 4), Some(start + 14));
        assert_eq!(l.weight_index(1, 3, 0), None);
        assert_eq!(l.weight_index(1, 0, 9), None);
        let lp = l.lmo_term(&x, 1).unwrap();
        assert_eq!((lp.nrows(), lp.ncols()), (6, 3));
        assert_eq!(lp[(1, 0)], x[2 + 18 + 1]);
        assert_eq!(lp[(0, 1)], x[2 + 18 + 6]);
        assert!(l.lmo_term(&x, 2).is_none());
        assert_eq!(l.dof_weights(&x, 1, 3).count(), 0);
    }

    #[test]
    fn invalid_layouts_are_rejected() {
        let mut l = ur5();
        l.lmo_order = 6;
        assert_eq!(l.validate(), Err(Error::Layout));
        let mut l = ur5();
        l.spaces[0].role = Role::Task;
        assert_eq!(l.validate(), Err(Error::Layout));
        let mut l = ur5();
        l.spaces[2].role = Role::Other;
        assert_eq!(l.validate(), Err(Error::Layout));
        let mut l = ur5();
        l.spaces[2].role = Role::Other;
        l.lmo_order = 0;
        assert!(l.validate().is_ok());
    }
}
