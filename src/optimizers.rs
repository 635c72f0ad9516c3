//! The optimizer registry as the CLI shows it: the study crate's registry (bundled optimizers,
//! `GFSCLIK_PLUGIN_PATH`, `--plugin` files), with broken search-path files reported on stderr.

pub use gfsclik_study::optimizers::{bundled, effective_config, load_optimizer_config};

use anyhow::Result;
use gfsclik_optimizer::host::Plugin;
use gfsclik_optimizer::registry::Registry;
use std::path::PathBuf;

/// The full registry (for `gfsclik optimizers`); files on the search path that do not load are
/// warnings, not errors.
pub fn registry(plugins: &[PathBuf]) -> Result<Registry> {
    let (registry, warnings) = gfsclik_study::optimizers::registry(plugins)?;
    for warning in warnings {
        eprintln!("warning: {warning}");
    }
    Ok(registry)
}

/// The optimizer `name_or_path` names ([`gfsclik_study::optimizers::resolve`]: a bundled name
/// loads nothing); warnings of the search-path scan go to stderr.
pub fn resolve(name_or_path: &str, plugins: &[PathBuf]) -> Result<Plugin> {
    let (plugin, warnings) = gfsclik_study::optimizers::resolve(name_or_path, plugins)?;
    for warning in warnings {
        eprintln!("warning: {warning}");
    }
    Ok(plugin)
}
