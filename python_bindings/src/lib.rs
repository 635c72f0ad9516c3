//! `gfsclik._core`: the private native module of the Python package `gfsclik`.
//!
//! Thin by design: it converts between Python and the core crates, maps errors onto the
//! exception tree rooted at `gfsclik.GfsClikError`, and releases the interpreter around long
//! Rust work. All physics, control, fitness and optimization live in the core crates.
//!
//! Developer map: `errors.rs` the exception tree and the local wrapper error; `convert.rs`
//! configs, scenarios and arrays; `model.rs` `Arm`, `Genome`, `simulate`, `evaluate_batch`;
//! `envs.rs` the two single environments; `vector.rs` the native vector environments (numpy
//! around the core's `gym::vector::VectorEnv`);
//! `optimizer.rs` the optimizer plugins; `study.rs` the study runner shared with `gfsclik bench`;
//! `task.rs` benchmark tasks (`tasks`, `evaluate_task`, `task_evaluation`); `signals.rs` long
//! native work that Ctrl-C stops (`interruptible`).

mod convert;
mod envs;
mod errors;
mod model;
mod optimizer;
mod signals;
mod study;
mod task;
mod vector;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The CLI's thread rule, once, before anything can start rayon's pool: `import gfsclik`
    // with `RAYON_NUM_THREADS=300` fails with the CLI's message instead of spawning threads.
    gfsclik_study::limits::init_threads(None)
        .map_err(|e| errors::ConfigError::new_err(e.chain()))?;
    m.add("MAX_THREADS", gfsclik_study::limits::MAX_THREADS)?;
    m.add("MAX_BUDGET", gfsclik_study::limits::MAX_BUDGET)?;
    m.add(
        "DEFAULT_RUN_TIMEOUT_S",
        gfsclik_study::limits::DEFAULT_RUN_TIMEOUT_S,
    )?;
    m.add(
        "MAX_RUN_TIMEOUT_S",
        gfsclik_study::limits::MAX_RUN_TIMEOUT_S,
    )?;
    m.add_function(wrap_pyfunction!(convert::check_integer, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ENV_VERSION", gfsclik_env::ENV_VERSION)?;
    m.add("FITNESS_VERSION", gfsclik_env::FITNESS_VERSION)?;
    m.add("GENOME_LEN", gfsclik_env::genome::GENOME_LEN)?;
    m.add("OPTIMIZER_ABI_VERSION", gfsclik_optimizer::abi::ABI_VERSION)?;
    errors::register(m)?;
    model::register(m)?;
    envs::register(m)?;
    vector::register(m)?;
    optimizer::register(m)?;
    study::register(m)?;
    task::register(m)?;
    Ok(())
}
