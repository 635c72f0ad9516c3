//! The optimizer registry: the bundled GA, CMA-ES and random search (linked statically, driven
//! through the same C vtable as any plugin), the plugins found on `GFSCLIK_PLUGIN_PATH`, and
//! the files given explicitly.

use crate::error::{bail, Result, ResultExt};
use gfsclik_optimizer::registry::Registry;
use gfsclik_optimizer::OptimizerError;
use std::path::{Path, PathBuf};

/// The vtables of the optimizers bundled into the binary.
pub fn bundled() -> [&'static gfsclik_optimizer::abi::OptimizerVTable; 3] {
    [
        gfsclik_ga::optimizer_vtable(),
        gfsclik_cmaes::optimizer_vtable(),
        gfsclik_random::optimizer_vtable(),
    ]
}

/// The registry: bundled optimizers, the search path, then every file in `plugins` (an error
/// if one does not load). Broken files on the search path are not fatal: they are returned
/// beside the registry, for the caller to report as warnings.
pub fn registry(plugins: &[PathBuf]) -> Result<(Registry, Vec<OptimizerError>)> {
    let mut registry =
        Registry::new(&bundled()).context("cannot register the bundled optimizers")?;
    let warnings = registry.scan_search_path();
    for path in plugins {
        registry.load_file(path)?;
    }
    Ok((registry, warnings))
}

/// Reads an optimizer configuration file (`.toml` or `.json`, at most
/// [`crate::files::MAX_DOCUMENT_BYTES`]) into a JSON object, by
/// [`crate::files::read_document`].
pub fn load_optimizer_config(path: &Path) -> Result<serde_json::Value> {
    let value: serde_json::Value = crate::files::read_document(path, "optimizer config")?;
    if !value.is_object() {
        bail!(
            "optimizer config `{}` must be a table/object of hyperparameters",
            path.display()
        );
    }
    Ok(value)
}

/// The effective configuration: the optimizer's defaults with `given` laid over them (one level
/// deep; the optimizer itself rejects unknown keys).
pub fn effective_config(
    defaults_json: &str,
    given: Option<&serde_json::Value>,
) -> Result<serde_json::Value> {
    let mut config: serde_json::Value = if defaults_json.trim().is_empty() {
        serde_json::json!({})
    } else {
        serde_json::from_str(defaults_json)
            .context("the optimizer's default configuration is not valid JSON")?
    };
    if let (Some(obj), Some(serde_json::Value::Object(over))) = (config.as_object_mut(), given) {
        for (k, v) in over {
            obj.insert(k.clone(), v.clone());
        }
    }
    Ok(config)
}
