//! tandem-host: training, the model file, datasets, evaluation and the `tandem` command line.

pub mod baselines;
pub mod board;
pub mod cli;
pub mod config;
pub mod datasets;
pub mod demo;
pub mod dtw;
pub mod error;
pub mod eval;
pub mod firmware;
pub mod infer;
pub mod io;
pub mod kinematics;
pub mod metrics;
pub mod model;
pub mod report;
pub mod train;

pub use config::Config;
pub use demo::Demo;
pub use error::{Error, Result};
pub use model::{HostFilter, Model, ModelFile};
pub use train::train;
