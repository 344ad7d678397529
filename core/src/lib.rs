//! # tandem-core
//!
//! The inference engine of tandem: an ensemble Kalman filter over a phase variable, its
//! velocity, a linear mapping operator (LMO) from task to joint space and the basis weights of
//! every space, with the precision-weighted fusion of the two joint-space estimates. It
//! implements *Probabilistic Dual-Space Fusion for Real-Time Human-Robot Interaction* (Li et
//! al., Biomimetics 2023); equation numbers in comments are the paper's, with the corrections
//! of the project's DESIGN.md.
//!
//! `#![no_std]`, no allocation, no panics on data: everything that depends on a sample or a
//! model file is a [`Result`].
//!
//! ## Sizes
//!
//! | name | meaning |
//! |---|---|
//! | `N` | state length of one member: 2 + o·m·n + Σ D_g·B_g |
//! | `E` | ensemble size (members), at least 2 |
//! | `M` | observed dofs per sample, at most [`MAX_DOFS`] |
//!
//! They are const parameters of [`Storage`], the fixed storage a board puts in a `static`;
//! a host may use vectors instead (any `(ensemble, innovations, gain)` triple of slices is a
//! [`Buffers`]). The [`Layout`] in the model says where each part of the state sits and is
//! checked against N and M when a filter is built or a model decoded.
//!
//! ## A step
//!
//! ```
//! use tandem_core::{Basis, Filter, Layout, Noise, Params, Role, Space, Fusion, Pcg32};
//!
//! // One observed dof and one joint, 4 basis functions each.
//! let mut spaces = heapless::Vec::new();
//! spaces.push(Space { role: Role::Observed, dofs: 1, basis: Basis::new(4, 0.05) }).unwrap();
//! spaces.push(Space { role: Role::Joint, dofs: 1, basis: Basis::new(4, 0.05) }).unwrap();
//! let layout = Layout { spaces, lmo_order: 0 };
//! let n = layout.state_len(); // 2 + 4 + 4
//! let e = 8;
//! let mut ensemble = vec![0.0f64; e * n];
//! for (j, x) in ensemble.chunks_exact_mut(n).enumerate() {
//!     x[1] = 0.01; // phase velocity: 100 samples
//!     for (k, w) in x[2..].iter_mut().enumerate() {
//!         *w = (j + k) as f64 * 0.1;
//!     }
//! }
//! let params = Params {
//!     layout,
//!     members: e as u16,
//!     measurement_variance: heapless::Vec::from_slice(&[1e-4]).unwrap(),
//!     noise: Noise { phase: 0.0, phase_velocity: 1e-4, lmo: 0.0 },
//!     phase_velocity_min: 0.0,
//!     phase_velocity_max: 0.1,
//!     gate: None,
//!     fusion: Fusion::Diagonal,
//!     seed: 1,
//!     rate_millihertz: Some(100_000), // demos at 100 Hz
//!     relaxation: None,
//! };
//! let buffers = (ensemble, vec![0.0; e], vec![0.0; n]);
//! let mut filter: Filter<f64, _, Pcg32> = Filter::new(params, buffers).unwrap();
//! let out = filter.step(Some(&[0.3])).unwrap();
//! assert_eq!(out.fused.len(), 1);
//! assert!(out.phase > 0.0);
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
// No unwrap, expect or panic! on the embedded path. Bounds checks are allowed in the source
// where a loop bound is restated against the array size, and verified absent from the board
// image instead: `board/size.sh --deny-panics` in .ci/run fails if any panic path is linked.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(test)]
extern crate std;

mod basis;
mod crc32;
mod error;
mod filter;
mod fusion;
mod gaussian;
mod layout;
mod linalg;
mod lmo;
pub mod model;
mod output;
mod params;
mod real;
mod rng;
mod storage;

pub use basis::{Basis, Prepared, MAX_BASIS};
pub use crc32::crc32;
pub use error::Error;
pub use filter::Filter;
pub use fusion::{fuse, fuse_dof};
pub use gaussian::{normal_quantile, normal_quantiles, standard_normal, NormalTable, Normals};
pub use layout::{Layout, Role, Space, MAX_DOFS, MAX_ORDER, MAX_SPACES, PHASE, PHASE_VELOCITY};
pub use lmo::taylor_step;
pub use output::{Estimate, Output, Status};
pub use params::{Fusion, Noise, Params};
pub use real::Real;
pub use rng::Pcg32;
pub use storage::{Buffers, Parts, Storage};

// The crates whose types are part of this API ([`Layout::spaces`] is a `heapless::Vec`,
// [`Layout::lmo_term`] gives a `nalgebra` view, the filter takes a `rand_core::RngCore`): the
// versions tandem-core is built with, for a caller that does not depend on them itself.
pub use heapless;
pub use nalgebra;
pub use rand_core;
