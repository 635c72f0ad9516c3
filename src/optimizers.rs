//! The optimizer registry of the CLI: the bundled GA, CMA-ES and random search (linked
//! statically, driven through the same C vtable as any plugin), the plugins found on
//! `GFSCLIK_PLUGIN_PATH`, and the files given with `--plugin`.

use anyhow::{Context, Result};
use gfsclik_optimizer::registry::Registry;
use std::path::PathBuf;

/// The vtables of the optimizers bundled into the binary.
pub fn bundled() -> [&'static gfsclik_optimizer::abi::OptimizerVTable; 3] {
    [
        gfsclik_ga::optimizer_vtable(),
        gfsclik_cmaes::optimizer_vtable(),
        gfsclik_random::optimizer_vtable(),
    ]
}

/// The registry: bundled optimizers, the search path (broken files there are reported on
/// stderr as warnings, not fatal), then every `--plugin` file (fatal if it does not load).
pub fn registry(plugins: &[PathBuf]) -> Result<Registry> {
    let mut registry =
        Registry::new(&bundled()).context("cannot register the bundled optimizers")?;
    for warning in registry.scan_search_path() {
        eprintln!("warning: {warning}");
    }
    for path in plugins {
        registry.load_file(path)?;
    }
    Ok(registry)
}

/// Reads an optimizer configuration file (`.toml` or `.json`) into a JSON object.
pub fn load_optimizer_config(path: &std::path::Path) -> Result<serde_json::Value> {
    let shown = path.display();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read optimizer config `{shown}`"))?;
    let value: serde_json::Value = match crate::files::extension(path).as_deref() {
        Some("toml") => {
            let v: toml::Value = toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("invalid optimizer config `{shown}`: {e}"))?;
            serde_json::to_value(v)?
        }
        Some("json") => serde_json::from_str(&text)
            .map_err(|e| anyhow::anyhow!("invalid optimizer config `{shown}`: {e}"))?,
        _ => anyhow::bail!(
            "optimizer config `{shown}` has an unsupported extension: expected `.toml` or `.json`"
        ),
    };
    if !value.is_object() {
        anyhow::bail!("optimizer config `{shown}` must be a table/object of hyperparameters");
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
