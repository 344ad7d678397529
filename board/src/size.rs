//! The board image's sizes: its filter storage `Storage<f32, N, E, M>`, the joints it commands
//! and its loop's rate. The one place to change them for another model (`tandem inspect MODEL`
//! says what to set): the image (`src/main.rs`) and `firmware-sim`'s `make_assets` example,
//! which replays a model through the same loop to write the `expected.f32` the emulated run is
//! compared with, both read this file.

/// State length N (the `ur5` size, DESIGN.md §8).
pub const N: usize = 158;
/// Ensemble size E.
pub const E: usize = 45;
/// Observed dofs M: the values of one recorded sample.
pub const M: usize = 3;
/// Joints the image commands: the model's joint-space dofs.
pub const JOINTS: usize = 6;
/// Rate of the recording and of the loop, Hz: the model's demos' rate (within 1 %).
pub const RATE_HZ: u32 = 120;
