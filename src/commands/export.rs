//! `gfsclik export`: a genome as a fuzzylite FLL document and/or labelled JSON, optionally with
//! the FIS outputs on a grid of inputs (to check the FLL against fuzzylite) and its controller
//! sheet (`--plot`).

use crate::cli::ExportArgs;
use crate::files;
use crate::plot::PlotFormat;
use anyhow::{bail, Context, Result};
use gfsclik_env::fll::{self, FllOptions};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_study::report::controllers;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Format name of the samples file.
const SAMPLES_FORMAT: &str = "gfsclik-fis-samples";

/// Runs the command and returns what goes to stdout.
pub fn run(args: &ExportArgs) -> Result<String> {
    // Every output path is checked before any work, so that a bad one fails fast and nothing
    // is written.
    if let Some(p) = &args.fll {
        check_output(p, "FLL", "fll")?;
    }
    if let Some(p) = &args.json {
        check_output(p, "genome JSON", "json")?;
    }
    let plot_format = match &args.plot {
        Some(p) => {
            files::check_output_path(p, "plot")?;
            Some(PlotFormat::from_path(p)?)
        }
        None => None,
    };
    let samples = match args.samples {
        Some(n) => {
            let path = match &args.samples_out {
                Some(p) => p.clone(),
                None => default_samples_path(args),
            };
            check_output(&path, "samples", "json")?;
            // Checked by clap (2..=2000), so the cast is exact.
            Some((n as usize, path))
        }
        None => None,
    };
    let mut outputs: Vec<(&Path, &str)> = Vec::new();
    if let Some(p) = &args.fll {
        outputs.push((p, "--fll"));
    }
    if let Some(p) = &args.json {
        outputs.push((p, "--json"));
    }
    if let Some((_, p)) = &samples {
        outputs.push((p, "--samples-out"));
    }
    if let Some(p) = &args.plot {
        outputs.push((p, "--plot"));
    }
    check_distinct(&args.genome, &outputs)?;

    let cfg = files::load_config(args.config.as_deref())?;
    let genome = files::load_genome(&args.genome)?;

    let name = match &args.name {
        Some(n) => n.clone(),
        None => args
            .genome
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let options = FllOptions {
        resolution: args.resolution,
        base_gains: Some([cfg.controller.kp0, cfg.controller.kd0]),
    };

    // Render everything in memory, then write all files atomically.
    let mut files_out: Vec<(&Path, Vec<u8>)> = Vec::new();
    let mut report = String::new();
    if let Some(p) = &args.fll {
        let text = fll::to_fll_with(&genome, &cfg.scheduler, &name, &options);
        files_out.push((p, text.into_bytes()));
        let _ = writeln!(
            report,
            "wrote FLL `{}`: 2 inputs (e, edot), 2 outputs (kp_scale, kd_scale), 50 rules, \
             Centroid {}",
            p.display(),
            args.resolution
        );
    }
    if let Some(p) = &args.json {
        let mut text = genome.to_json();
        text.push('\n');
        files_out.push((p, text.into_bytes()));
        let _ = writeln!(report, "wrote genome JSON `{}`", p.display());
    }
    if let Some((n, p)) = &samples {
        let text = samples_json(&fll::sample_grid(&genome, *n), *n, &args.genome);
        files_out.push((p, text.into_bytes()));
        let _ = writeln!(
            report,
            "wrote samples `{}`: FIS outputs on a {n}x{n} grid of (e, edot)",
            p.display()
        );
    }
    if let (Some(p), Some(format)) = (&args.plot, plot_format) {
        let scenarios = controllers::default_scenarios();
        let scenarios: Vec<(&str, &ScenarioId)> =
            scenarios.iter().map(|(l, id)| (l.as_str(), id)).collect();
        let title = format!("genome `{}`", args.genome.display());
        let bytes = controllers::render_sheet(format, &cfg, &genome, &title, &scenarios)
            .with_context(|| format!("cannot draw `{}`", p.display()))?;
        files_out.push((p, bytes));
        let _ = writeln!(
            report,
            "wrote controller sheet `{}`: membership functions, rule tables and control \
             surfaces, with the operating points of the training and testing episodes",
            p.display()
        );
    }
    let refs: Vec<(&Path, &[u8])> = files_out.iter().map(|(p, b)| (*p, b.as_slice())).collect();
    files::write_all_atomic(&refs)?;
    Ok(report)
}

/// `path` must end in `.ext` and be writable (see [`files::check_output_path`]).
fn check_output(path: &Path, what: &str, ext: &str) -> Result<()> {
    files::check_output_path(path, what)?;
    if files::extension(path).as_deref() != Some(ext) {
        bail!(
            "{what} file `{}` must end in .{ext}: it is written as {}",
            path.display(),
            if ext == "fll" {
                "fuzzylite FLL"
            } else {
                "JSON"
            }
        );
    }
    Ok(())
}

/// The samples file beside the first output: `x.fll` → `x.samples.json`.
fn default_samples_path(args: &ExportArgs) -> PathBuf {
    let base = args.fll.as_ref().or(args.json.as_ref());
    match base {
        Some(p) => p.with_extension("samples.json"),
        None => PathBuf::from("samples.json"),
    }
}

/// No two outputs may be the same file, and none may be the genome being read.
fn check_distinct(genome: &Path, outputs: &[(&Path, &str)]) -> Result<()> {
    let key = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let genome_key = key(genome);
    for (i, (p, flag)) in outputs.iter().enumerate() {
        if key(p) == genome_key {
            bail!(
                "{flag} `{}` is the genome file being read: choose another output file",
                p.display()
            );
        }
        for (q, other) in &outputs[..i] {
            if key(p) == key(q) {
                bail!(
                    "{other} and {flag} are the same file `{}`: choose different output files",
                    p.display()
                );
            }
        }
    }
    Ok(())
}

/// The samples document: one `[e, edot, u1, u2]` row per line, numbers in shortest round-trip
/// form.
fn samples_json(rows: &[[f64; 4]], n: usize, genome: &Path) -> String {
    let mut out = String::with_capacity(64 * rows.len() + 256);
    let genome = serde_json::to_string(&genome.display().to_string()).unwrap_or_default();
    let _ = write!(
        out,
        "{{\n  \"format\": \"{SAMPLES_FORMAT}\",\n  \"version\": 1,\n  \"genome\": {genome},\n  \
         \"n\": {n},\n  \"columns\": [\"e\", \"edot\", \"u1\", \"u2\"],\n  \"rows\": [\n"
    );
    for (i, row) in rows.iter().enumerate() {
        let sep = if i + 1 == rows.len() { "" } else { "," };
        let cells = serde_json::to_string(row).unwrap_or_default();
        let _ = writeln!(out, "    {cells}{sep}");
    }
    out.push_str("  ]\n}\n");
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn samples_json_parses_back_exactly() {
        let rows = [[0.0, -1.0, 0.1 + 0.2, 0.5], [1.0, 1.0, 1e-7, 0.75]];
        let text = samples_json(&rows, 2, Path::new("dir/g \"x\".json"));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["format"], SAMPLES_FORMAT);
        assert_eq!(v["genome"], "dir/g \"x\".json");
        let back: Vec<[f64; 4]> = serde_json::from_value(v["rows"].clone()).unwrap();
        for (a, b) in back.iter().zip(&rows) {
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
        }
    }
}
