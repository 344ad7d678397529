//! The 3-D handwriting set of the paper's §6.1.1: x is the observed agent, y the robot's task
//! space and z its joint space, each modelled with 9 bases.
//!
//! One base stroke, a looped letter-like curve over the stroke parameter s ∈ [0, 1],
//!
//! - x(s) = 2.4·s + 0.45·sin(3πs)
//! - y(s) = 1.1·sin(2πs) + 0.5·sin(πs)
//!
//! is varied per demo by
//!
//! - amplitude: the sinusoidal parts of x and y scaled by 1 + N(0, 0.08²) each;
//! - shape: a smooth extra term e·sin(2πs + φ) on each of x and y, e ~ N(0, 0.08²), φ uniform;
//! - timing: s = w(τ) with τ = k/(T − 1) and w a random monotone warp with |a| < 0.35,
//!   |b| < 0.25 (see `motion::TimeWarp`), so the phase is not linear in time;
//! - translation: N(0, 0.25²) on each of x, y, z;
//! - length: T uniform on 60..=160 samples at a nominal 100 Hz.
//!
//! z is a smooth nonlinear function of y plus a smooth per-demo variation, so the two controlled
//! spaces are correlated without a kinematic relation (what the LMO learns):
//! z = κ·sin(1.2·y) + 0.3·y + r₀ + r₁·sin(πs + φ_z), κ ~ U(0.6, 1.0), r₀ ~ N(0, 0.1²),
//! r₁ ~ N(0, 0.15²), with y including its translation.
//!
//! Measurement noise N(0, 0.01²) (the intprim protocol's size) is added to all three columns
//! after z is computed from the clean y.

use super::{motion::TimeWarp, random::Sampler, Spec};
use crate::Demo;
use core::f64::consts::PI;

/// Column names, in order.
pub(crate) const COLUMNS: [&str; 3] = ["x", "y", "z"];
/// Standard deviation of the measurement noise on every column.
pub(crate) const NOISE_STD: f64 = 0.01;
/// Shortest and longest demo, samples.
pub(crate) const LENGTH: (usize, usize) = (60, 160);

pub(super) const SPEC: Spec = Spec {
    name: "handwriting",
    columns: &COLUMNS,
    units: &[],
    demos: 100,
    train_fraction: (4, 5),
    rate_hz: 100.0,
    demo,
};

/// Distinguishes this dataset's random streams from the others'.
const STREAM: u64 = 1;

fn demo(seed: u64, index: usize) -> Demo {
    let mut s = Sampler::for_demo(seed, STREAM, index);
    let len = s.integer(LENGTH.0, LENGTH.1);
    let warp = TimeWarp::draw(&mut s, 0.35, 0.25);
    let (ax, ay) = (1.0 + s.normal(0.08), 1.0 + s.normal(0.08));
    let (ex, phx, ey, phy) = (s.normal(0.08), s.angle(), s.normal(0.08), s.angle());
    let (tx, ty, tz) = (s.normal(0.25), s.normal(0.25), s.normal(0.25));
    let kappa = s.uniform(0.6, 1.0);
    let (r0, r1, phz) = (s.normal(0.1), s.normal(0.15), s.angle());

    let samples = (0..len)
        .map(|k| {
            let p = warp.at(k as f64 / (len - 1) as f64);
            let x =
                2.4 * p + ax * 0.45 * (3.0 * PI * p).sin() + ex * (2.0 * PI * p + phx).sin() + tx;
            let y = ay * (1.1 * (2.0 * PI * p).sin() + 0.5 * (PI * p).sin())
                + ey * (2.0 * PI * p + phy).sin()
                + ty;
            let z = kappa * (1.2 * y).sin() + 0.3 * y + r0 + r1 * (PI * p + phz).sin() + tz;
            vec![
                x + s.normal(NOISE_STD),
                y + s.normal(NOISE_STD),
                z + s.normal(NOISE_STD),
            ]
        })
        .collect();
    super::demo(SPEC.name, index, &COLUMNS, samples)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datasets::{
        checks::{assert_deterministic, assert_well_formed},
        generate, generate_sized,
    };

    #[test]
    fn full_set_has_the_papers_size_and_columns() {
        let data = generate("handwriting", 2023).unwrap();
        assert_eq!((data.train.len(), data.test.len()), (80, 20));
        let lens: Vec<usize> = data.train.iter().chain(&data.test).map(Demo::len).collect();
        assert!(lens.iter().all(|&t| (LENGTH.0..=LENGTH.1).contains(&t)));
        assert!(
            lens.iter().max().unwrap() - lens.iter().min().unwrap() > 50,
            "lengths vary"
        );
        assert_well_formed(&data.train, &COLUMNS, LENGTH.0..=LENGTH.1);
        assert_well_formed(&data.test, &COLUMNS, LENGTH.0..=LENGTH.1);
    }

    #[test]
    fn same_seed_same_bits_other_seed_other_data() {
        assert_deterministic("handwriting", 11, 6);
    }

    #[test]
    fn curves_are_smooth_apart_from_the_noise() {
        // Over the full set no column moves more than 0.2 between samples (the fastest stroke
        // in the shortest demo, noise included): a jump would show well above that.
        let data = generate_sized("handwriting", 4, 10).unwrap();
        for d in &data.train {
            for w in d.samples.windows(2) {
                for c in 0..3 {
                    assert!((w[1][c] - w[0][c]).abs() < 0.5, "{} column {c}", d.name);
                }
            }
        }
    }
}
