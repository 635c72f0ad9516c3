//! `gfsclik simulate`: one episode, its metrics, and optionally its trace and figure.

use crate::cli::SimulateArgs;
use crate::files;
use crate::plot::{self, PlotFormat, PlotInput};
use crate::report::{num, Table};
use crate::trace;
use anyhow::{bail, Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::control::{ConstantScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, EpisodeResult, PreparedScenario};
use gfsclik_env::genome::Genome;
use gfsclik_env::{ENV_VERSION, FITNESS_VERSION};
use serde_json::{json, Value};
use std::path::Path;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &SimulateArgs) -> Result<String> {
    // Everything that can be checked without simulating is checked first, so that a bad
    // argument fails fast and nothing is written.
    let rule = args.controller.rule();
    if let (Some(g), false) = (&args.genome, rule.takes_genome()) {
        bail!(
            "--genome `{}` {}",
            g.display(),
            rule.genome(Some(Genome::neutral()))
                .err()
                .unwrap_or_default()
        );
    }
    let plot_format = match &args.plot {
        Some(p) => {
            let format = PlotFormat::from_path(p)?;
            files::check_output_path(p, "plot")?;
            Some(format)
        }
        None => None,
    };
    if let Some(t) = &args.trace {
        files::check_output_path(t, "trace")?;
        // Also guarantees the trace and the plot (.svg/.png) are different files.
        if files::extension(t).as_deref() != Some("csv") {
            bail!(
                "trace file `{}` must end in .csv: the trace is written as CSV",
                t.display()
            );
        }
    }
    let cfg = files::load_config(args.config.as_deref())?;
    let given = args.genome.as_deref().map(files::load_genome).transpose()?;
    let genome = rule
        .genome(given)
        .map_err(|why| anyhow::anyhow!("--genome {why}"))?;
    let genome_label = match (genome.is_some(), &args.genome) {
        (false, _) => None,
        (true, None) => Some("neutral".to_string()),
        (true, Some(p)) => Some(p.display().to_string()),
    };
    // The error names the scenario and the accepted range.
    let scenario = args.scenario.build(&cfg)?;
    let prepared = PreparedScenario::new(&cfg, &scenario)
        .with_context(|| format!("cannot prepare scenario `{}`", args.scenario))?;

    let record = args.trace.is_some() || args.plot.is_some();
    let mut result = match genome {
        Some(g) => episode::run(
            &prepared,
            &mut FuzzyScheduler::new(g, cfg.scheduler.gain_scale),
            record,
        ),
        None => episode::run(&prepared, &mut ConstantScheduler, record),
    };
    let rows = result.trace.take().unwrap_or_default();

    // Render every output in memory, then write them all atomically.
    let csv = args.trace.as_ref().map(|_| trace::to_csv(&rows));
    let figure = match (&args.plot, plot_format) {
        (Some(_), Some(format)) => Some(plot::render(
            format,
            &PlotInput {
                scenario: prepared.scenario(),
                arm: prepared.plant(),
                rows: &rows,
                result: &result,
                genome: genome_label.as_deref(),
                position_error_limit_m: cfg.fitness.position_error_limit_m,
            },
        )?),
        _ => None,
    };
    let mut outputs: Vec<(&Path, &[u8])> = Vec::new();
    if let (Some(path), Some(text)) = (&args.trace, &csv) {
        outputs.push((path, text.as_bytes()));
    }
    if let (Some(path), Some(bytes)) = (&args.plot, &figure) {
        outputs.push((path, bytes));
    }
    files::write_all_atomic(&outputs)?;

    if args.json {
        let value = json_report(args, &cfg, &result, genome_label.as_deref(), rows.len())?;
        let mut text = serde_json::to_string_pretty(&value)?;
        text.push('\n');
        Ok(text)
    } else {
        Ok(table_report(args, &cfg, &result, rows.len()))
    }
}

/// The `--json` object: every field of [`EpisodeResult`] plus the run's identity.
fn json_report(
    args: &SimulateArgs,
    cfg: &Config,
    result: &EpisodeResult,
    genome: Option<&str>,
    trace_rows: usize,
) -> Result<Value> {
    let mut value = serde_json::to_value(result).context("cannot serialize the result")?;
    let Some(obj) = value.as_object_mut() else {
        bail!("the episode result did not serialize to a JSON object");
    };
    let path = |p: &Option<std::path::PathBuf>| p.as_ref().map(|p| p.display().to_string());
    obj.insert("controller".into(), json!(args.controller.name()));
    obj.insert("genome".into(), json!(genome));
    obj.insert("dt_s".into(), json!(cfg.simulation.dt_s));
    obj.insert("env_version".into(), json!(ENV_VERSION));
    obj.insert("fitness_version".into(), json!(FITNESS_VERSION));
    obj.insert("trace_file".into(), json!(path(&args.trace)));
    obj.insert(
        "trace_rows".into(),
        json!(args.trace.as_ref().map(|_| trace_rows)),
    );
    obj.insert("plot_file".into(), json!(path(&args.plot)));
    Ok(value)
}

/// The human-readable table.
fn table_report(args: &SimulateArgs, cfg: &Config, r: &EpisodeResult, trace_rows: usize) -> String {
    let f = &cfg.fitness;
    let mut t = Table::default();
    t.row("scenario", &r.scenario);
    let source = args.genome.as_ref().map(|p| p.display().to_string());
    let controller = args.controller.rule().describe(source.as_deref());
    t.row("controller", &controller);
    t.row(
        "steps",
        &format!(
            "{} × {} s = {} s",
            r.steps,
            cfg.simulation.dt_s,
            num(r.duration_s)
        ),
    );
    t.row("effort ∫τᵀτ dt", &format!("{} N²·m²·s", num(r.effort)));
    t.row("RMSE", &format!("{} m", num(r.rmse)));
    t.row(
        "max position error",
        &format!(
            "{} m (limit {} m)",
            num(r.max_position_error),
            f.position_error_limit_m
        ),
    );
    t.row(
        "max velocity error",
        &format!(
            "{} m/s (limit {} m/s)",
            num(r.max_velocity_error),
            f.velocity_error_limit_mps
        ),
    );
    let joint = match &r.joint_limit {
        None => "within limits".to_string(),
        Some(v) => format!(
            "VIOLATED: joint {} at t = {} s (angle {} rad, limits [{}, {}] rad)",
            v.joint,
            num(v.time_s),
            num(v.angle_rad),
            num(v.limits_rad[0]),
            num(v.limits_rad[1])
        ),
    };
    t.row("joint limits", &joint);
    let exceeded = |time: Option<f64>| match (time, &r.divergence) {
        (Some(s), _) => format!("EXCEEDED at t = {} s", num(s)),
        (None, Some(_)) => {
            "not exceeded before the divergence (which counts as exceeded)".to_string()
        }
        (None, None) => "within limit".to_string(),
    };
    t.row("position limit", &exceeded(r.position_violation_time_s));
    t.row("velocity limit", &exceeded(r.velocity_violation_time_s));
    let divergence = match &r.divergence {
        None => "none".to_string(),
        Some(d) => format!("DIVERGED at t = {} s: {}", num(d.time_s), d.reason),
    };
    t.row("divergence", &divergence);
    t.row(
        "penalties",
        &format!(
            "Δ_JL = {}, Δ_P = {}, Δ_V = {}, Δ_div = {}",
            num(r.penalties.joint_limit),
            num(r.penalties.position),
            num(r.penalties.velocity),
            num(r.penalties.divergence)
        ),
    );
    t.row("fitness J", &num(r.fitness));
    if let Some(p) = &args.trace {
        let plural = if trace_rows == 1 { "" } else { "s" };
        t.row(
            "trace",
            &format!("{} ({trace_rows} row{plural})", p.display()),
        );
    }
    if let Some(p) = &args.plot {
        t.row("plot", &p.display().to_string());
    }
    t.render()
}
