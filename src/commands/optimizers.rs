//! `gfsclik optimizers`: what `train --optimizer` accepts.

use crate::cli::OptimizersArgs;
use crate::commands::train::source_text;
use crate::optimizers;
use anyhow::Result;
use serde_json::{json, Value};

/// Runs the command and returns what goes to stdout.
pub fn run(args: &OptimizersArgs) -> Result<String> {
    let registry = optimizers::registry(&args.plugin)?;
    if args.json {
        let list = registry
            .plugins()
            .iter()
            .map(|p| {
                let config = p
                    .default_config_json()
                    .ok()
                    .and_then(|c| serde_json::from_str::<Value>(&c).ok())
                    .unwrap_or(Value::Null);
                json!({
                    "name": p.name(),
                    "description": p.description(),
                    "source": source_text(p),
                    "abi_version": p.abi_version(),
                    "default_config": config,
                })
            })
            .collect::<Vec<_>>();
        let mut s = serde_json::to_string_pretty(&json!({
            "host_abi_version": gfsclik_optimizer::abi::ABI_VERSION,
            "search_path_env": gfsclik_optimizer::registry::PLUGIN_PATH_ENV,
            "optimizers": list,
        }))?;
        s.push('\n');
        return Ok(s);
    }
    let rows: Vec<[String; 4]> = registry
        .plugins()
        .iter()
        .map(|p| {
            [
                p.name().to_string(),
                p.abi_version().to_string(),
                source_text(p),
                p.description().to_string(),
            ]
        })
        .collect();
    let header = ["name", "abi", "source", "description"];
    let widths: Vec<usize> = (0..3)
        .map(|i| {
            rows.iter()
                .map(|r| r[i].chars().count())
                .chain([header[i].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let line = |cells: [&str; 4]| {
        format!(
            "{:w0$}  {:w1$}  {:w2$}  {}\n",
            cells[0],
            cells[1],
            cells[2],
            cells[3],
            w0 = widths[0],
            w1 = widths[1],
            w2 = widths[2]
        )
    };
    out.push_str(&line(header));
    for r in &rows {
        out.push_str(&line([&r[0], &r[1], &r[2], &r[3]]));
    }
    out.push_str(&format!(
        "\nhost ABI version {}; plugins are searched in {} (':'-separated directories)\n",
        gfsclik_optimizer::abi::ABI_VERSION,
        gfsclik_optimizer::registry::PLUGIN_PATH_ENV
    ));
    Ok(out)
}
