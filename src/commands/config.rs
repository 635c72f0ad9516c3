//! `gfsclik config`: the full configuration, ready to copy and edit.

use crate::cli::ConfigArgs;
use crate::files;
use anyhow::{Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::{ENV_VERSION, FITNESS_VERSION};

/// Runs the command and returns what goes to stdout.
///
/// Every key is printed, the `[tasks.conveyor]` section too: the configuration's own
/// serialization leaves that section out while it has its defaults (so the config hash and
/// run keys of studies written before the task existed stay), so it is added here, for
/// printing only.
pub fn run(args: &ConfigArgs) -> Result<String> {
    let cfg = files::load_config(args.config.as_deref())?;
    if args.json {
        let mut value = serde_json::to_value(&cfg).context("cannot serialize the configuration")?;
        if let Some(tasks) = value.get_mut("tasks").and_then(|t| t.as_object_mut()) {
            if !tasks.contains_key("conveyor") {
                tasks.insert(
                    "conveyor".into(),
                    serde_json::to_value(&cfg.tasks.conveyor)
                        .context("cannot serialize the conveyor task")?,
                );
            }
        }
        let mut text =
            serde_json::to_string_pretty(&value).context("cannot serialize the configuration")?;
        text.push('\n');
        return Ok(text);
    }
    let body = full_toml(&cfg)?;
    let source = match &args.config {
        Some(p) => format!("`{}` merged over the defaults", p.display()),
        None => "the defaults".to_string(),
    };
    Ok(format!(
        "# gfsclik configuration: {source} (env version {ENV_VERSION}, fitness version \
         {FITNESS_VERSION}).\n\
         # Every key is optional: a config file only needs the values it changes. Unknown keys\n\
         # are errors. Units are in the key names (_m, _s, _kg, _rad, _mps, ...).\n\
         # Use it with: gfsclik simulate --config FILE.toml ...\n\n{body}"
    ))
}

/// The configuration as TOML with every section, `[tasks.conveyor]` included (placed after the
/// other `[tasks.*]` sections).
fn full_toml(cfg: &Config) -> Result<String> {
    let body = toml::to_string(cfg).context("cannot serialize the configuration as TOML")?;
    if body.contains("[tasks.conveyor]") {
        return Ok(body);
    }
    let conveyor = toml::to_string(&cfg.tasks.conveyor)
        .context("cannot serialize the conveyor task as TOML")?;
    let section = format!("[tasks.conveyor]\n{conveyor}\n");
    let lines: Vec<&str> = body.lines().collect();
    let is_header = |l: &&str| l.starts_with('[');
    let last_tasks = lines
        .iter()
        .rposition(|l| l.starts_with("[tasks"))
        .unwrap_or(lines.len());
    let insert_at = lines
        .iter()
        .enumerate()
        .skip(last_tasks + 1)
        .find(|(_, l)| is_header(l) && !l.starts_with("[tasks"))
        .map_or(lines.len(), |(i, _)| i);
    let mut out = String::new();
    for (i, line) in lines.iter().enumerate() {
        if i == insert_at {
            out.push_str(&section);
        }
        out.push_str(line);
        out.push('\n');
    }
    if insert_at >= lines.len() {
        if !out.ends_with("\n\n") {
            out.push('\n');
        }
        out.push_str(&section);
    }
    Ok(out)
}
