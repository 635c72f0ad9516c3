//! The optimizer registry as the CLI shows it: the study crate's registry (bundled optimizers,
//! `GFSCLIK_PLUGIN_PATH`, `--plugin` files), with broken search-path files reported on stderr.

pub use gfsclik_study::optimizers::{bundled, effective_config, load_optimizer_config};

use anyhow::Result;
use gfsclik_optimizer::registry::Registry;
use std::path::PathBuf;

/// The registry; files on the search path that do not load are warnings, not errors.
pub fn registry(plugins: &[PathBuf]) -> Result<Registry> {
    let (registry, warnings) = gfsclik_study::optimizers::registry(plugins)?;
    for warning in warnings {
        eprintln!("warning: {warning}");
    }
    Ok(registry)
}
