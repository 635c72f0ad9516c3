//! `gfsclik reproduce`: the paper's whole protocol in one command.
//!
//! 1. GA training with Table 2 on the training scenario (the same code path as `train`);
//! 2. plain CLIK vs GFS-CLIK on the training and testing scenarios (Fig. 3–6), and the evolved
//!    controller itself (Fig. 2: membership functions; its rule tables and control surfaces);
//! 3. the Monte Carlo study (Fig. 7): effort lower in N/200, RMSE better in M/200.
//!
//! Every number is printed beside the paper's and saved in `reproduce.json`.

use crate::cli::ReproduceArgs;
use crate::commands::evaluate::{joint_text, monte_carlo_table};
use crate::commands::train::{self, TrainSpec, STOP};
use crate::optimizers;
use crate::plot::{self, PlotFormat};
use crate::progress::Bars;
use crate::report::num;
use crate::{files, Interrupted};
use anyhow::{Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::episode::{EpisodeResult, PreparedScenario};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_optimizer::StopReason;
use gfsclik_study::comparison::{self, Comparison, MonteCarloRun, MonteCarloSummary};
use gfsclik_study::paper::{
    self, PaperRow, PAPER_MC_COUNT, PAPER_MC_EFFORT_LOWER, PAPER_MC_RMSE_BETTER, PAPER_TEST_CLIK,
    PAPER_TEST_GFS, PAPER_TRAIN_CLIK, PAPER_TRAIN_GFS,
};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs the command and returns what goes to stdout.
pub fn run(args: &ReproduceArgs) -> Result<String> {
    let started = Instant::now();
    let cfg = files::load_config(args.config.as_deref())?;
    let plugin = &optimizers::resolve("ga", &[])?;
    let given = args
        .optimizer_config
        .as_deref()
        .map(optimizers::load_optimizer_config)
        .transpose()?;
    let table2 = given.is_none();
    let optimizer_config =
        optimizers::effective_config(&plugin.default_config_json()?, given.as_ref())?;
    let budget = ga_evaluations(&optimizer_config);
    train::prepare_out_dir(&args.out)?;
    let train_dir = args.out.join("train");
    train::prepare_out_dir(&train_dir)?;

    // 1. GA training.
    let spec = TrainSpec {
        cfg: &cfg,
        target: gfsclik_study::train::TrainTarget::Scenario(&ScenarioId::Train),
        plugin,
        optimizer_config,
        seed: args.seed,
        // Exactly what the GA spends: its generations end the run, at the budget (so the
        // driver reports the budget as spent, as `gfsclik train --budget 1802` does).
        budget,
    };
    train::install_ctrlc(&STOP, train::TRAIN_INTERRUPT);
    // The run keeps the optimizer alive until every file is written (`TrainRun::optimizer`).
    let run = train::execute(&spec, !args.no_progress, &STOP, |_| Ok(()))?;
    let interrupted = run.outcome.stop_reason == StopReason::Interrupted;
    let genome = &run.genome;

    // 2. Training and testing, both controllers, with traces for the figures.
    let want_traces = !args.no_plots;
    let training = comparison::compare(&cfg, genome, &ScenarioId::Train, want_traces)?;
    let testing = comparison::compare(&cfg, genome, &ScenarioId::Test, want_traces)?;

    // 3. Monte Carlo.
    let mc = comparison::monte_carlo(&cfg, genome, &Bars::new(!args.no_progress))?;

    // Outputs: the training run's files, controller export, figures and reproduce.json, all
    // staged first and replaced together, reproduce.json last (`files::replace_set_atomic`).
    let mut outputs: Vec<(PathBuf, Vec<u8>)> = train::output_files(&train_dir, &spec, &run)?;
    outputs.extend([
        (
            args.out.join("gfs_controller.json"),
            genome.to_json().into_bytes(),
        ),
        (
            args.out.join("gfs_controller.fll"),
            gfsclik_env::fll::to_fll(genome, &cfg.scheduler, "gfsclik_gfs").into_bytes(),
        ),
    ]);
    if !args.no_plots {
        let label = if table2 {
            "GA (Table 2)"
        } else {
            "GA (custom configuration)"
        };
        outputs.extend(figures(
            &cfg, &args.out, &training, &testing, &mc, &run, label, args.seed,
        )?);
    }
    let report = json!({
        "gfsclik_version": env!("CARGO_PKG_VERSION"),
        "env_version": gfsclik_env::ENV_VERSION,
        "fitness_version": gfsclik_env::FITNESS_VERSION,
        "seed": args.seed,
        "table2": table2,
        "ga": train::result_json(&spec, &run)?,
        "training": strip(&training),
        "testing": strip(&testing),
        "monte_carlo": mc,
        "paper": paper::reproduce_json(),
        "wall_s": started.elapsed().as_secs_f64(),
        "files": outputs.iter().map(|(p, _)| p.display().to_string()).collect::<Vec<_>>(),
    });
    let mut report_text = serde_json::to_string_pretty(&report)?;
    report_text.push('\n');
    outputs.push((
        args.out.join("reproduce.json"),
        report_text.clone().into_bytes(),
    ));
    let refs: Vec<(&Path, &[u8])> = outputs
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    // The figures of an earlier run that this one does not write (under `--no-plots`) go
    // with its reproduce.json: the folder holds one run's set only.
    let earlier: Vec<PathBuf> = FIGURES
        .iter()
        .map(|name| args.out.join(name))
        .filter(|p| !outputs.iter().any(|(o, _)| o == p))
        .collect();
    let stale: Vec<&Path> = earlier.iter().map(PathBuf::as_path).collect();
    files::replace_set_atomic(&refs, &stale)?;

    let text = if args.json {
        report_text
    } else {
        tables(
            &spec, &run, table2, &training, &testing, &mc, &args.out, started,
        )
    };
    if interrupted {
        return Err(Interrupted { output: text }.into());
    }
    Ok(text)
}

/// The figures `reproduce` writes (unless `--no-plots`), by file name.
const FIGURES: [&str; 6] = [
    "fig2_membership.png",
    "fig2_rules_surfaces.png",
    "fig3_4_training.png",
    "fig5_6_testing.png",
    "fig7_monte_carlo.png",
    "convergence.png",
];

/// The evaluations a GA run with this configuration spends: the initial population, then the
/// non-elite children of every further generation (elites keep their known fitness).
fn ga_evaluations(config: &Value) -> u64 {
    let get = |k: &str| config.get(k).and_then(Value::as_f64);
    let pop = get("population_size").unwrap_or(20.0);
    let gens = get("generations").unwrap_or(100.0);
    let elite_fraction = get("elite_fraction").unwrap_or(0.1);
    let elites = (elite_fraction * pop).round();
    let total = pop + (gens - 1.0).max(0.0) * (pop - elites).max(1.0);
    if total.is_finite() && total >= 1.0 {
        total as u64
    } else {
        // An invalid configuration is reported by the GA itself when it is created.
        1
    }
}

/// A comparison without its traces (which go to the figures, not the JSON).
fn strip(c: &Comparison) -> Value {
    let mut c = c.clone();
    c.clik.trace = None;
    c.gfs.trace = None;
    serde_json::to_value(&c).unwrap_or(Value::Null)
}

fn scenario_table(title: &str, c: &Comparison, paper: [&PaperRow; 2]) -> String {
    let mut out = format!(
        "{title}\n{:<10} {:>10} {:>10}   {:>8} {:>8}   {:>10} {}\n",
        "controller", "RMSE paper", "ours", "effort p.", "ours", "joint lim.", "paper → ours"
    );
    for ((name, r), p) in [("CLIK", &c.clik), ("GFS-CLIK", &c.gfs)]
        .into_iter()
        .zip(paper)
    {
        out.push_str(&format!(
            "{:<10} {:>10} {:>10}   {:>8} {:>8}   {:>10} → {}\n",
            name,
            format!("{:.4}", p.rmse_m),
            format!("{:.4}", r.rmse),
            format!("{:.2}", p.effort),
            format!("{:.2}", r.effort),
            p.joint_limit,
            joint_text(r)
        ));
    }
    let change = |ours: [&EpisodeResult; 2], p: [&PaperRow; 2]| {
        format!(
            "GFS vs CLIK effort: paper {:+.1} %, ours {:+.1} %; RMSE: paper {:+.1} %, ours {:+.1} %\n",
            100.0 * (p[1].effort / p[0].effort - 1.0),
            100.0 * (ours[1].effort / ours[0].effort - 1.0),
            100.0 * (p[1].rmse_m / p[0].rmse_m - 1.0),
            100.0 * (ours[1].rmse / ours[0].rmse - 1.0),
        )
    };
    out.push_str(&change([&c.clik, &c.gfs], paper));
    out
}

#[allow(clippy::too_many_arguments)]
fn tables(
    spec: &TrainSpec<'_>,
    run: &train::TrainRun,
    table2: bool,
    training: &Comparison,
    testing: &Comparison,
    mc: &MonteCarloSummary,
    out_dir: &Path,
    started: Instant,
) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "GA training ({}), seed {}: {} evaluations in {} generations ({}), best J {} (plain CLIK {}), {} s\n\n",
        if table2 { "Table 2" } else { "custom configuration, NOT Table 2" },
        spec.seed,
        run.outcome.evaluations,
        run.outcome.generations,
        match run.outcome.stop_reason {
            StopReason::Interrupted => "interrupted",
            _ => "every generation",
        },
        num(run.outcome.best_fitness),
        num(run.baseline.fitness),
        num(run.wall_s),
    ));
    out.push_str(&scenario_table(
        "Training scenario (Fig. 3-4)",
        training,
        [&PAPER_TRAIN_CLIK, &PAPER_TRAIN_GFS],
    ));
    out.push('\n');
    out.push_str(&scenario_table(
        "Testing scenario (Fig. 5-6)",
        testing,
        [&PAPER_TEST_CLIK, &PAPER_TEST_GFS],
    ));
    out.push('\n');
    out.push_str(&format!(
        "Monte Carlo (Fig. 7)                paper        ours\n\
         GFS effort lower than CLIK          {pe}/{pn}      {oe}/{on}\n\
         GFS RMSE lower than CLIK            {pr}/{pn}      {or}/{on}\n\n",
        pe = PAPER_MC_EFFORT_LOWER,
        pr = PAPER_MC_RMSE_BETTER,
        pn = PAPER_MC_COUNT,
        oe = mc.effort_lower,
        or = mc.rmse_better,
        on = mc.count,
    ));
    out.push_str(&monte_carlo_table(mc));
    out.push_str(&format!(
        "\nOutputs in {} (reproduce.json, train/, gfs_controller.json/.fll, figures); total {} s\n",
        out_dir.display(),
        num(started.elapsed().as_secs_f64())
    ));
    out
}

/// Fig. 2 (membership functions; rules and surfaces), Fig. 3-6 (one comparison figure per
/// scenario), Fig. 7 and the GA convergence.
#[allow(clippy::too_many_arguments)]
fn figures(
    cfg: &Config,
    out_dir: &Path,
    training: &Comparison,
    testing: &Comparison,
    mc: &MonteCarloSummary,
    run: &train::TrainRun,
    ga_label: &str,
    seed: u64,
) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let format = PlotFormat::Png;
    let mut figs = Vec::new();
    // The operating points of the GFS episodes, from their traces.
    let mut visits = Vec::new();
    for (label, c, id) in [
        ("training episode", training, ScenarioId::Train),
        ("testing episode", testing, ScenarioId::Test),
    ] {
        let scenario = id.build(cfg)?;
        let prepared = PreparedScenario::new(cfg, &scenario)?;
        let rows = c.gfs.trace.as_deref().unwrap_or_default();
        visits.push((label, prepared.fis_inputs_of_trace(rows)));
    }
    let sets: Vec<plot::OperatingPoints<'_>> = visits
        .iter()
        .map(|(label, points)| plot::OperatingPoints { label, points })
        .collect();
    let name = format!("the genome evolved by the {ga_label}, seed {seed}");
    let controller = plot::ControllerPlotInput {
        genome: &run.genome,
        gain_scale: cfg.scheduler.gain_scale,
        name: &name,
        visits: &sets,
    };
    figs.push((
        out_dir.join("fig2_membership.png"),
        plot::render_membership(format, &controller).context("cannot draw fig2_membership.png")?,
    ));
    figs.push((
        out_dir.join("fig2_rules_surfaces.png"),
        plot::render_rules_surfaces(format, &controller)
            .context("cannot draw fig2_rules_surfaces.png")?,
    ));
    for (name, c, id) in [
        ("fig3_4_training.png", training, ScenarioId::Train),
        ("fig5_6_testing.png", testing, ScenarioId::Test),
    ] {
        let scenario = id.build(cfg)?;
        let empty = Vec::new();
        let bytes = plot::render_comparison(
            format,
            &plot::ComparisonPlotInput {
                scenario: &scenario,
                arm: &cfg.arm,
                clik_rows: c.clik.trace.as_ref().unwrap_or(&empty),
                gfs_rows: c.gfs.trace.as_ref().unwrap_or(&empty),
                clik: &c.clik,
                gfs: &c.gfs,
                position_error_limit_m: cfg.fitness.position_error_limit_m,
            },
        )
        .with_context(|| format!("cannot draw {name}"))?;
        figs.push((out_dir.join(name), bytes));
    }
    // The reference paths only: the geometric path of each trajectory, sampled at 101 points.
    let mut paths = Vec::with_capacity(mc.count);
    for i in 0..mc.count {
        let scenario = ScenarioId::MonteCarlo(i).build(cfg)?;
        let path: Vec<[f64; 2]> = (0..=100)
            .map(|k| {
                let p = scenario.trajectory.path(f64::from(k) / 100.0)[0];
                [p.x, p.y]
            })
            .collect();
        paths.push(path);
    }
    let pick = |f: &dyn Fn(&MonteCarloRun) -> f64| mc.runs.iter().map(f).collect::<Vec<_>>();
    let bytes = plot::render_monte_carlo(
        format,
        &plot::MonteCarloPlotInput {
            paths: &paths,
            reach_m: cfg.arm.reach_m(),
            clik_effort: &pick(&|r| r.clik.effort),
            gfs_effort: &pick(&|r| r.gfs.effort),
            clik_rmse: &pick(&|r| r.clik.rmse),
            gfs_rmse: &pick(&|r| r.gfs.rmse),
        },
    )
    .context("cannot draw fig7_monte_carlo.png")?;
    figs.push((out_dir.join("fig7_monte_carlo.png"), bytes));
    let bytes = plot::render_convergence(
        format,
        &plot::ConvergencePlotInput {
            curves: &[(ga_label, &run.outcome.curve)],
            baseline: Some(("plain CLIK", run.baseline.fitness)),
            title: None,
        },
    )
    .context("cannot draw convergence.png")?;
    figs.push((out_dir.join("convergence.png"), bytes));
    Ok(figs)
}
