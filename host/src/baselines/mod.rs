//! The methods tandem's EnKF is compared with (DESIGN.md §4): Interaction Primitives with DTW
//! phase ([`Ip`]), the EKF of Bayesian Interaction Primitives ([`Ekf`]), and the kinematic
//! mapping of task-space estimates through a robot's Jacobian ([`kinematic_map`]). All run in
//! f64 on a trained [`Model`](crate::Model), on the same bases and demo statistics as the
//! EnKF.

mod ekf;
mod ip;
mod kinematic;

pub use ekf::{Ekf, EkfOutput, EKF_JITTER};
pub use ip::{Ip, IpOutput, Posterior, IP_RIDGE};
pub use kinematic::{kinematic_map, kinematic_map_pose, pseudo_inverse, PINV_RTOL};

use tandem_core::{Basis, Layout, Role};

/// Where one dof's weights sit in a vector of weights, and the basis they multiply: weight j
/// at `offset + j·stride` (a space's weights are stored function after function).
#[derive(Clone, Copy, Debug)]
struct DofWeights {
    basis: Basis<f64>,
    offset: usize,
    stride: usize,
}

impl DofWeights {
    fn len(&self) -> usize {
        usize::from(self.basis.count)
    }

    /// The index of weight `j`.
    fn at(&self, j: usize) -> usize {
        self.offset + j * self.stride
    }
}

/// The dofs of space `g` with their weights' offsets in the full state.
fn space_dofs(layout: &Layout<f64>, g: usize) -> Vec<DofWeights> {
    let Some(space) = layout.spaces.get(g) else {
        return Vec::new();
    };
    let dofs = usize::from(space.dofs);
    (0..dofs)
        .map(|d| DofWeights {
            basis: space.basis,
            offset: layout.weights_offset(g) + d,
            stride: dofs,
        })
        .collect()
}

/// Every observed dof, in layout order (the order of a sample's values).
fn observed_dofs(layout: &Layout<f64>) -> Vec<DofWeights> {
    (0..layout.spaces.len())
        .filter(|&g| layout.spaces[g].role == Role::Observed)
        .flat_map(|g| space_dofs(layout, g))
        .collect()
}

/// φ(δ)ᵀ w.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
pub(crate) mod fixture {
    //! A small trained model shared by the baselines' tests: O (2 dofs), T (2), J (3), LMO.

    use crate::{train, Config, Demo, Model};
    use std::path::Path;

    /// Deterministic numbers in [0, 1).
    pub(crate) struct Lcg(pub(crate) u64);

    impl Lcg {
        pub(crate) fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    pub(crate) fn config(lmo_order: u8) -> Config {
        let lmo = if lmo_order > 0 {
            format!("[lmo]\norder = {lmo_order}\n")
        } else {
            String::new()
        };
        let text = format!(
            r#"
name = "fixture"
rate_hz = 100
[[space]]
name = "o"
role = "observed"
columns = ["o1", "o2"]
basis = 7
width = 0.02
[[space]]
name = "t"
role = "task"
columns = ["t1", "t2"]
basis = 6
width = 0.02
[[space]]
name = "j"
role = "joint"
columns = ["j1", "j2", "j3"]
basis = 5
width = 0.04
{lmo}"#
        );
        Config::parse(&text, Path::new("fixture.toml")).expect("fixture config")
    }

    /// Demo `i`: lengths and amplitudes vary; every column is a smooth function of the phase
    /// s ∈ [0, 1] and of two per-demo parameters, plus `noise` of uniform noise.
    pub(crate) fn demo(rng: &mut Lcg, len: usize, noise: f64) -> Demo {
        let (a, b) = (0.8 + 0.4 * rng.next(), -0.2 + 0.4 * rng.next());
        let columns = ["o1", "o2", "t1", "t2", "j1", "j2", "j3"]
            .map(String::from)
            .to_vec();
        let pi = std::f64::consts::PI;
        let samples = (0..len)
            .map(|k| {
                let s = k as f64 / (len - 1) as f64;
                let (t1, t2) = (a * s + b, 0.5 + a * (pi * s).sin());
                let clean = [
                    a * (pi * s).sin() + s,
                    b + (0.5 * pi * s).cos(),
                    t1,
                    t2,
                    0.7 * t1 - 0.2 * t2,
                    0.3 * t1 + 0.9 * t2 + 0.1 * s,
                    -0.5 * t2 + b,
                ];
                clean
                    .iter()
                    .map(|v| v + noise * (rng.next() - 0.5))
                    .collect()
            })
            .collect();
        Demo::new(format!("fixture a={a:.3}"), columns, samples)
    }

    /// A model trained on `count` demos of 50 ..= 70 samples.
    pub(crate) fn model(lmo_order: u8, count: usize, equal_lengths: bool) -> Model {
        let mut rng = Lcg(7);
        let demos: Vec<Demo> = (0..count)
            .map(|_| {
                let len = if equal_lengths {
                    60
                } else {
                    50 + (rng.next() * 21.0) as usize
                };
                demo(&mut rng, len, 0.01)
            })
            .collect();
        train(&demos, &config(lmo_order)).expect("fixture trains")
    }

    /// The observed columns (o1, o2) of a demo, one row per sample.
    pub(crate) fn observed(demo: &Demo) -> Vec<Vec<f64>> {
        demo.samples.iter().map(|r| r[..2].to_vec()).collect()
    }
}
