//! `gfsclik evaluate`: a genome against plain CLIK on single scenarios and the Monte Carlo set,
//! or on a task's training and held-out sets (`--task`).

use crate::cli::{EvalTarget, EvaluateArgs};
use crate::files;
use crate::plot::{self, PlotFormat, TaskPlotInput};
use crate::progress::Bars;
use crate::report::num;
use anyhow::{Context, Result};
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::task::{Split, TaskName, TaskSet};
use gfsclik_study::comparison::{self, Comparison, MonteCarloSummary};
use gfsclik_study::record::EpisodeMetrics;
use gfsclik_study::task::{self, definition_hash, SetEvaluation};
use serde_json::json;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &EvaluateArgs) -> Result<String> {
    if let Some(task) = args.task {
        return run_task(args, task);
    }
    let cfg = files::load_config(args.config.as_deref())?;
    let genome = files::load_genome(&args.genome)?;
    let targets = if args.scenario.is_empty() {
        vec![
            EvalTarget::One(gfsclik_env::scenario::ScenarioId::Train),
            EvalTarget::One(gfsclik_env::scenario::ScenarioId::Test),
            EvalTarget::MonteCarlo,
        ]
    } else {
        args.scenario.clone()
    };
    let mut singles = Vec::new();
    let mut mc = None;
    for t in &targets {
        match t {
            EvalTarget::One(id) => singles.push(comparison::compare(&cfg, &genome, id, false)?),
            EvalTarget::MonteCarlo => {
                let bars = Bars::new(!args.no_progress);
                mc = Some(comparison::monte_carlo(&cfg, &genome, &bars)?);
            }
        }
    }
    if args.json {
        let mut s = serde_json::to_string_pretty(&json!({
            "genome": args.genome.display().to_string(),
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "scenarios": singles,
            "monte_carlo": mc,
        }))?;
        s.push('\n');
        return Ok(s);
    }
    let mut out = String::new();
    if !singles.is_empty() {
        out.push_str(&comparison_table(&singles));
    }
    if let Some(mc) = &mc {
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&monte_carlo_table(mc));
    }
    Ok(out)
}

/// `evaluate --task`: the genome and plain CLIK on the task's training and held-out sets.
fn run_task(args: &EvaluateArgs, task: TaskName) -> Result<String> {
    // Everything that can be checked without simulating is checked first.
    let plot_format = match &args.plot {
        Some(p) => {
            let format = PlotFormat::from_path(p)?;
            files::check_output_path(p, "plot")?;
            Some(format)
        }
        None => None,
    };
    let cfg = files::load_config(args.config.as_deref())?;
    let genome = files::load_genome(&args.genome)?;
    let hash = definition_hash(&cfg, task)?;
    let mut sets = Vec::new();
    // Four steps: build each set (one plain-CLIK episode per candidate), then run the genome
    // on each of its instances.
    let mut bar = crate::progress::Progress::new(&format!("evaluate {task}"), 4, !args.no_progress);
    for (i, split) in [Split::Train, Split::Heldout].into_iter().enumerate() {
        bar.update(2 * i as u64, &format!("building the {split} set"));
        let set = TaskSet::build(&cfg, task, split)
            .with_context(|| format!("cannot build the {split} set of task `{task}`"))?;
        bar.update(
            2 * i as u64 + 1,
            &format!("the genome on {} {split} instances", set.instances.len()),
        );
        let (runs, eval) = task::evaluate_genome(&set, &genome)?;
        sets.push((set, runs, eval));
    }
    bar.finish("done");
    let (held, held_runs, held_eval) = &sets[1];
    if let (Some(path), Some(format)) = (&args.plot, plot_format) {
        let clik: Vec<EpisodeMetrics> = held.instances.iter().map(|i| i.clik.into()).collect();
        let genome_name = args.genome.file_name().map_or_else(
            || args.genome.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let ratios = |f: fn(&EpisodeMetrics) -> f64| -> Vec<f64> {
            held_runs
                .iter()
                .zip(&clik)
                .map(|(g, c)| task::ratio(f(g), f(c)))
                .collect()
        };
        let bytes = plot::render_task(
            format,
            &TaskPlotInput {
                task: task.as_str(),
                split: held.split.as_str(),
                solution: &format!("genome {genome_name}"),
                effort_ratio: &ratios(|m| m.effort),
                rmse_ratio: &ratios(|m| m.rmse),
                violated: &held_runs.iter().map(task::violated).collect::<Vec<_>>(),
                median_effort_ratio: held_eval.median_effort_ratio,
                median_rmse_ratio: held_eval.median_rmse_ratio,
            },
        )?;
        files::write_all_atomic(&[(path.as_path(), bytes.as_slice())])?;
    }
    if args.json {
        let set_json = |(set, runs, eval): &(TaskSet, Vec<EpisodeMetrics>, SetEvaluation)| {
            let instances: Vec<serde_json::Value> = set
                .instances
                .iter()
                .zip(runs)
                .map(|(inst, gfs)| {
                    json!({
                        "name": inst.prepared.scenario().name,
                        "gfs": gfs,
                        "clik": EpisodeMetrics::from(inst.clik),
                    })
                })
                .collect();
            let mut v = json!(eval);
            if let Some(obj) = v.as_object_mut() {
                obj.insert("instances".into(), json!(instances));
            }
            v
        };
        let mut s = serde_json::to_string_pretty(&json!({
            "genome": args.genome.display().to_string(),
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "task": task,
            "task_hash": hash,
            "train": set_json(&sets[0]),
            "heldout": set_json(&sets[1]),
        }))?;
        s.push('\n');
        return Ok(s);
    }
    let evals: Vec<&SetEvaluation> = sets.iter().map(|(_, _, e)| e).collect();
    let mut out = format!(
        "Task {task} (definition {hash}): genome {} (gfs) against plain CLIK (clik)\n",
        args.genome.display()
    );
    out.push_str(&set_table(&evals));
    if let Some(p) = &args.plot {
        out.push_str(&format!("\nplot: {}\n", p.display()));
    }
    Ok(out)
}

/// The genome against plain CLIK on each set, one column per set.
pub fn set_table(evals: &[&SetEvaluation]) -> String {
    let mut rows: Vec<(String, Vec<String>)> = vec![(
        "set".into(),
        evals.iter().map(|e| e.split.to_string()).collect(),
    )];
    let mut row = |label: &str, f: &dyn Fn(&SetEvaluation) -> String| {
        rows.push((label.to_string(), evals.iter().map(|e| f(e)).collect()));
    };
    row("instances", &|e| e.count.to_string());
    row("mean J, gfs", &|e| num(e.mean_fitness));
    row("mean J, clik", &|e| num(e.clik_mean_fitness));
    row("median effort ratio gfs/clik", &|e| {
        num(e.median_effort_ratio)
    });
    row("median RMSE ratio gfs/clik", &|e| num(e.median_rmse_ratio));
    row("gfs effort lower", &|e| {
        format!("{}/{}", e.effort_lower, e.count)
    });
    row("gfs RMSE lower", &|e| {
        format!("{}/{}", e.rmse_better, e.count)
    });
    row("gfs J lower", &|e| {
        format!("{}/{}", e.fitness_better, e.count)
    });
    row("violations, gfs", &|e| {
        format!("{}/{}", e.violations, e.count)
    });
    row("violations, clik", &|e| {
        format!("{}/{}", e.clik_violations, e.count)
    });
    let label_w = rows
        .iter()
        .map(|(l, _)| l.chars().count())
        .max()
        .unwrap_or(0);
    let col_w = rows
        .iter()
        .flat_map(|(_, c)| c.iter().map(|s| s.chars().count()))
        .max()
        .unwrap_or(0);
    let mut out = String::new();
    for (label, cells) in &rows {
        out.push_str(label);
        out.push_str(&" ".repeat(label_w - label.chars().count()));
        for c in cells {
            out.push_str(&" ".repeat(col_w - c.chars().count() + 3));
            out.push_str(c);
        }
        out.push('\n');
    }
    out
}

/// How a joint-limit outcome reads in a table.
pub fn joint_text(r: &EpisodeResult) -> String {
    match &r.joint_limit {
        None => "none".to_string(),
        Some(v) => {
            let side = if v.angle_rad > v.limits_rad[1] {
                format!("> {}", num(v.limits_rad[1]))
            } else {
                format!("< {}", num(v.limits_rad[0]))
            };
            format!("θ{} {side} at {} s", v.joint, num(v.time_s))
        }
    }
}

/// Plain CLIK vs GFS on each scenario, one row per scenario and controller.
pub fn comparison_table(rows: &[Comparison]) -> String {
    let mut out = format!(
        "{:<10} {:<10} {:>12} {:>10} {:>14}  {}\n",
        "scenario", "controller", "effort", "RMSE (m)", "J", "joint-limit violation"
    );
    for c in rows {
        for (name, r) in [("clik", &c.clik), ("gfs", &c.gfs)] {
            out.push_str(&format!(
                "{:<10} {:<10} {:>12} {:>10} {:>14}  {}\n",
                c.scenario,
                name,
                num(r.effort),
                num(r.rmse),
                num(r.fitness),
                joint_text(r)
            ));
        }
    }
    out
}

/// The Monte Carlo counts.
pub fn monte_carlo_table(mc: &MonteCarloSummary) -> String {
    format!(
        "Monte Carlo: {n} trajectories (seed {seed})\n\
         GFS effort lower than plain CLIK   {el}/{n}\n\
         GFS RMSE lower than plain CLIK     {rb}/{n}\n\
         GFS fitness J lower                {fb}/{n}\n\
         joint-limit violations             clik {cj}/{n}, gfs {gj}/{n}\n\
         tracking-limit violations          clik {ct}/{n}, gfs {gt}/{n}\n\
         median effort                      clik {cme}, gfs {gme}\n\
         median RMSE (m)                    clik {cmr}, gfs {gmr}\n",
        n = mc.count,
        seed = mc.seed,
        el = mc.effort_lower,
        rb = mc.rmse_better,
        fb = mc.fitness_better,
        cj = mc.clik_joint_limit_violations,
        gj = mc.gfs_joint_limit_violations,
        ct = mc.clik_tracking_violations,
        gt = mc.gfs_tracking_violations,
        cme = num(mc.clik_median_effort),
        gme = num(mc.gfs_median_effort),
        cmr = num(mc.clik_median_rmse),
        gmr = num(mc.gfs_median_rmse),
    )
}
