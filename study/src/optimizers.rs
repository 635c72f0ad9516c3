//! The optimizer registry: the bundled GA, CMA-ES and random search (linked statically, driven
//! through the same C vtable as any plugin), the plugins found on `GFSCLIK_PLUGIN_PATH`, and
//! the files given explicitly.

use crate::error::{bail, Result, ResultExt, StudyError};
use gfsclik_optimizer::host::{Plugin, PluginSource};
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

/// The full registry, for listing (`gfsclik optimizers`, Python's `available_optimizers`):
/// bundled optimizers, every library on the search path, then every entry of `plugins` (a
/// directory is scanned like a search-path directory; a file must load). Broken files on the
/// search path (or in a `plugins` directory) are not fatal: they are returned beside the
/// registry, for the caller to report as warnings.
pub fn registry(plugins: &[PathBuf]) -> Result<(Registry, Vec<OptimizerError>)> {
    build(plugins, true)
}

/// The optimizer `name_or_path` names, found as every front end finds it (`gfsclik train`,
/// `bench`, the study loader and Python's `Optimizer`): a bundled name is taken without
/// loading anything (the search path is not scanned, so a broken library on it cannot affect
/// a bundled optimizer); otherwise the `plugins` entries and the libraries of
/// `GFSCLIK_PLUGIN_PATH` are loaded and the name looked up, else `name_or_path` is loaded as a
/// library path ([`Registry::resolve`]). The warnings of the scan are returned beside it.
///
/// # Errors
/// An unknown name (listing the registered ones), or a library that does not load.
pub fn resolve(name_or_path: &str, plugins: &[PathBuf]) -> Result<(Plugin, Vec<OptimizerError>)> {
    let is_bundled = bundled()
        .iter()
        .any(|vtable| Plugin::bundled(vtable).is_ok_and(|plugin| plugin.name() == name_or_path));
    let (mut registry, warnings) = build(plugins, !is_bundled)?;
    let plugin = registry.resolve(name_or_path)?.clone();
    Ok((plugin, warnings))
}

/// The identity of a plugin loaded from a library file, as a run key holds it: its name, ABI
/// version and the FNV-1a hash of the file's bytes (`{"name", "abi_version", "file_hash"}`).
/// `None` for a bundled optimizer, whose code is the binary's (its version is in the record).
///
/// # Errors
/// The file cannot be read.
pub fn plugin_identity(plugin: &Plugin) -> Result<Option<serde_json::Value>> {
    let PluginSource::File(path) = plugin.source() else {
        return Ok(None);
    };
    let bytes = std::fs::read(path).map_err(|e| StudyError::io("read", path, e))?;
    Ok(Some(serde_json::json!({
        "name": plugin.name(),
        "abi_version": plugin.abi_version(),
        "file_hash": crate::spec::fnv1a64(&bytes),
    })))
}

/// Bundled, then (if `scan`) the search path, then every `plugins` entry.
fn build(plugins: &[PathBuf], scan: bool) -> Result<(Registry, Vec<OptimizerError>)> {
    let mut registry =
        Registry::new(&bundled()).context("cannot register the bundled optimizers")?;
    let mut warnings = if scan {
        registry.scan_search_path()
    } else {
        Vec::new()
    };
    for path in plugins {
        if path.is_dir() {
            warnings.extend(registry.scan_dirs(path.as_os_str()));
        } else {
            registry.load_file(path)?;
        }
    }
    Ok((registry, warnings))
}

/// Reads an optimizer configuration file (`.toml` or `.json`, at most
/// [`crate::files::MAX_DOCUMENT_BYTES`]) into a JSON object, by
/// [`crate::files::read_document`].
pub fn load_optimizer_config(path: &Path) -> Result<serde_json::Value> {
    // Finite numbers only: a TOML `nan` or `inf` is refused here, naming the file and key.
    let crate::files::FiniteValue(value) = crate::files::read_document(path, "optimizer config")?;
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
