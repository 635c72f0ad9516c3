//! # gfsclik-optimizer
//!
//! The optimizer side of gfsclik, knowing nothing of robots:
//!
//! - [`space`]: [`SearchSpace`] of bounded real and bounded integer variables;
//! - [`optimizer`]: the [`Optimizer`] ask/tell trait an optimizer implements;
//! - `abi`: the versioned C vtable every optimizer is driven through, bundled or loaded;
//! - `export`: [`export_optimizer!`], which builds that vtable for an [`Optimizer`];
//! - `host`: loading plugin libraries with libloading, and [`Instance`], a running optimizer;
//! - `registry`: the bundled optimizers plus plugins from `--plugin PATH` and the search path;
//! - `driver`: the ask → evaluate → tell loop with a budget, observers and a stop flag (`run`;
//!   `drive` for callers whose code can fail or be interrupted, such as the Python bindings).

pub mod abi;
pub mod driver;
pub mod error;
pub mod export;
pub mod host;
pub mod limits;
pub mod optimizer;
pub mod registry;
pub mod space;

pub use abi::{OptimizerVTable, ABI_VERSION};
pub use driver::{AskTell, GenerationRecord, RunOutcome, StopReason};
pub use error::OptimizerError;
pub use host::{Instance, Plugin, PluginSource};
pub use limits::MAX_BATCH;
pub use optimizer::{parse_config, CreateError, Optimizer};
pub use registry::{Registry, PLUGIN_PATH_ENV};
pub use space::{SearchSpace, Variable};
