//! `gfsclik config`: the full configuration, ready to copy and edit.

use crate::cli::ConfigArgs;
use crate::files;
use anyhow::{Context, Result};
use gfsclik_env::{ENV_VERSION, FITNESS_VERSION};

/// Runs the command and returns what goes to stdout.
pub fn run(args: &ConfigArgs) -> Result<String> {
    let cfg = files::load_config(args.config.as_deref())?;
    if args.json {
        let mut text =
            serde_json::to_string_pretty(&cfg).context("cannot serialize the configuration")?;
        text.push('\n');
        return Ok(text);
    }
    let body = toml::to_string(&cfg).context("cannot serialize the configuration as TOML")?;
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
