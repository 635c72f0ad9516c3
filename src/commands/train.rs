//! `gfsclik train`: run one optimizer on the fitness of one scenario and write the best genome,
//! a per-generation JSONL log and a result JSON.
//!
//! Output directory layout (all files replaced atomically at the end of the run, so a crash
//! leaves the previous run's files intact and a Ctrl-C leaves a complete, valid partial run):
//!
//! | file | content |
//! |---|---|
//! | `log.jsonl` | one JSON object per generation (`log.jsonl.partial` while running) |
//! | `best_genome.json` | the best genome, labelled (readable by `simulate --genome`) |
//! | `result.json` | identity, configuration, best fitness and its episode, the anytime curve |

use crate::cli::TrainArgs;
use crate::objective::{genome_space, Objective};
use crate::optimizers;
use crate::progress::Progress;
use crate::report::{num, Table};
use crate::{files, Interrupted};
use anyhow::{bail, Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_optimizer::driver::{self, DriverError};
use gfsclik_optimizer::host::{Plugin, PluginSource};
use gfsclik_optimizer::{RunOutcome, StopReason};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Everything one training run needs besides files.
pub struct TrainSpec<'a> {
    /// Environment configuration.
    pub cfg: &'a Config,
    /// The scenario whose fitness is minimised.
    pub scenario: &'a ScenarioId,
    /// The optimizer.
    pub plugin: &'a Plugin,
    /// Its effective configuration (defaults with the user's values laid over).
    pub optimizer_config: Value,
    /// Run seed: the optimizer's only source of randomness.
    pub seed: u64,
    /// Maximum number of evaluations (closed-loop episodes).
    pub budget: u64,
    /// Show progress on stderr.
    pub progress: bool,
}

/// A finished (or interrupted) training run.
pub struct TrainRun {
    /// What the driver reports.
    pub outcome: RunOutcome,
    /// The best genome.
    pub genome: Genome,
    /// Its episode on the training scenario.
    pub best_episode: EpisodeResult,
    /// Plain CLIK on the same scenario, for reference.
    pub baseline: EpisodeResult,
    /// One JSON line per generation.
    pub log: Vec<String>,
    /// Wall time of the optimization (s).
    pub wall_s: f64,
}

/// Runs the optimizer; `on_line` receives every log line as it is produced.
pub fn execute(
    spec: &TrainSpec<'_>,
    stop: &AtomicBool,
    mut on_line: impl FnMut(&str) -> Result<()>,
) -> Result<TrainRun> {
    let objective = Objective::new(spec.cfg, spec.scenario)?;
    let space = genome_space()?;
    let config_text = spec.optimizer_config.to_string();
    let mut instance = spec
        .plugin
        .create(&space, spec.seed, &config_text)
        .with_context(|| format!("cannot start optimizer `{}`", spec.plugin.name()))?;
    let mut progress = Progress::new(
        &format!("train {}", spec.plugin.name()),
        spec.budget,
        spec.progress,
    );
    let mut log = Vec::new();
    let mut line_error: Option<anyhow::Error> = None;
    let start = Instant::now();
    let outcome = driver::run(
        &mut instance,
        spec.budget,
        |batch| objective.fitness_batch(batch),
        |record| {
            progress.update(
                record.evaluations,
                &format!(
                    "gen {} best J {}",
                    record.generation,
                    num(record.best_fitness)
                ),
            );
            let mut value = serde_json::to_value(record).unwrap_or(Value::Null);
            if let Some(obj) = value.as_object_mut() {
                obj.insert("elapsed_s".into(), json!(start.elapsed().as_secs_f64()));
            }
            let line = value.to_string();
            if line_error.is_none() {
                if let Err(e) = on_line(&line) {
                    line_error = Some(e);
                }
            }
            log.push(line);
        },
        stop,
    );
    let wall_s = start.elapsed().as_secs_f64();
    let outcome = match outcome {
        Ok(o) => o,
        Err(DriverError::Objective(e)) => return Err(e.context("evaluation failed")),
        Err(e) => {
            progress.finish("failed");
            return Err(anyhow::Error::new(e).context(format!(
                "optimizer `{}` failed; no result was written",
                spec.plugin.name()
            )));
        }
    };
    if let Some(e) = line_error {
        return Err(e);
    }
    progress.finish(&format!(
        "{} evaluations, best J {} ({})",
        outcome.evaluations,
        num(outcome.best_fitness),
        stop_text(outcome.stop_reason)
    ));
    let genome = Genome::from_raw(&outcome.best).context("the best candidate is not a genome")?;
    let best_episode = objective.run_genome(&genome, false);
    let baseline = objective.run_clik(false);
    Ok(TrainRun {
        outcome,
        genome,
        best_episode,
        baseline,
        log,
        wall_s,
    })
}

/// How a stop reason reads in a report.
pub fn stop_text(reason: StopReason) -> &'static str {
    match reason {
        StopReason::BudgetExhausted => "budget spent",
        StopReason::OptimizerFinished => "optimizer finished",
        StopReason::Interrupted => "interrupted",
    }
}

/// Where a plugin came from, for reports.
pub fn source_text(plugin: &Plugin) -> String {
    match plugin.source() {
        PluginSource::Bundled => "bundled".to_string(),
        PluginSource::File(p) => p.display().to_string(),
    }
}

/// The result document of a run.
pub fn result_json(spec: &TrainSpec<'_>, run: &TrainRun) -> Value {
    let threads = rayon::current_num_threads();
    json!({
        "gfsclik_version": env!("CARGO_PKG_VERSION"),
        "env_version": gfsclik_env::ENV_VERSION,
        "fitness_version": gfsclik_env::FITNESS_VERSION,
        "abi_version": gfsclik_optimizer::abi::ABI_VERSION,
        "optimizer": {
            "name": spec.plugin.name(),
            "description": spec.plugin.description(),
            "source": source_text(spec.plugin),
            "config": spec.optimizer_config,
        },
        "scenario": spec.scenario.to_string(),
        "seed": spec.seed,
        "budget": spec.budget,
        "evaluations": run.outcome.evaluations,
        "generations": run.outcome.generations,
        "stop_reason": run.outcome.stop_reason,
        "best_fitness": run.outcome.best_fitness,
        "best_genome_raw": run.outcome.best,
        "best_episode": run.best_episode,
        "plain_clik_episode": run.baseline,
        "curve": run.outcome.curve,
        "timing": {
            "wall_s": run.wall_s,
            "threads": threads,
            "evaluations_per_s": run.outcome.evaluations as f64 / run.wall_s.max(1e-9),
        },
    })
}

/// A short table of a run.
pub fn summary_table(spec: &TrainSpec<'_>, run: &TrainRun) -> Table {
    let mut t = Table::default();
    t.row(
        "optimizer",
        &format!("{} ({})", spec.plugin.name(), source_text(spec.plugin)),
    );
    t.row("scenario", &spec.scenario.to_string());
    t.row("seed", &spec.seed.to_string());
    t.row(
        "evaluations",
        &format!(
            "{} of budget {} in {} generations ({})",
            run.outcome.evaluations,
            spec.budget,
            run.outcome.generations,
            stop_text(run.outcome.stop_reason)
        ),
    );
    t.row(
        "best J",
        &format!(
            "{} (plain CLIK: {})",
            num(run.outcome.best_fitness),
            num(run.baseline.fitness)
        ),
    );
    t.row(
        "best effort",
        &format!(
            "{} N²·m²·s (plain CLIK: {})",
            num(run.best_episode.effort),
            num(run.baseline.effort)
        ),
    );
    t.row(
        "best RMSE",
        &format!(
            "{} m (plain CLIK: {} m)",
            num(run.best_episode.rmse),
            num(run.baseline.rmse)
        ),
    );
    t.row(
        "wall time",
        &format!(
            "{} s on {} threads",
            num(run.wall_s),
            rayon::current_num_threads()
        ),
    );
    t
}

/// The files of a run, written into `dir` together at the end.
pub fn write_outputs(dir: &Path, spec: &TrainSpec<'_>, run: &TrainRun) -> Result<()> {
    let mut log = run.log.join("\n");
    log.push('\n');
    let mut result = serde_json::to_string_pretty(&result_json(spec, run))?;
    result.push('\n');
    let genome = run.genome.to_json();
    let log_path = dir.join("log.jsonl");
    let genome_path = dir.join("best_genome.json");
    let result_path = dir.join("result.json");
    files::write_all_atomic(&[
        (&log_path, log.as_bytes()),
        (&genome_path, genome.as_bytes()),
        (&result_path, result.as_bytes()),
    ])
}

/// Creates the output directory if needed and checks it is a directory.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out `{}` exists and is not a directory", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory `{}`", dir.display()))
}

/// Installs the Ctrl-C handler: the first Ctrl-C raises `stop` (the run ends after the current
/// generation with a valid partial result), a second one exits at once.
pub fn install_ctrlc(stop: &'static AtomicBool) {
    let result = ctrlc::set_handler(move || {
        if stop.swap(true, std::sync::atomic::Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting without writing results");
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: finishing the current generation and writing a partial result (Ctrl-C again to abort)");
    });
    if let Err(e) = result {
        eprintln!("warning: cannot install the Ctrl-C handler: {e}");
    }
}

/// The stop flag shared with the Ctrl-C handler.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Runs the command and returns what goes to stdout.
pub fn run(args: &TrainArgs) -> Result<String> {
    if args.budget == 0 {
        bail!("--budget 0: expected at least 1 evaluation");
    }
    let cfg = files::load_config(args.config.as_deref())?;
    let mut registry = optimizers::registry(&args.plugin)?;
    let given = args
        .optimizer_config
        .as_deref()
        .map(optimizers::load_optimizer_config)
        .transpose()?;
    let plugin = registry.resolve(&args.optimizer)?;
    let optimizer_config =
        optimizers::effective_config(&plugin.default_config_json()?, given.as_ref())?;
    crate::set_threads(args.threads)?;
    prepare_out_dir(&args.out)?;
    let spec = TrainSpec {
        cfg: &cfg,
        scenario: &args.scenario,
        plugin,
        optimizer_config,
        seed: args.seed,
        budget: args.budget,
        progress: !args.no_progress,
    };
    let partial_path: PathBuf = args.out.join("log.jsonl.partial");
    let mut partial = std::fs::File::create(&partial_path)
        .with_context(|| format!("cannot create `{}`", partial_path.display()))?;
    install_ctrlc(&STOP);
    let run = execute(&spec, &STOP, |line| {
        writeln!(partial, "{line}")
            .and_then(|()| partial.flush())
            .with_context(|| format!("cannot write `{}`", partial_path.display()))
    });
    drop(partial);
    let run = match run {
        Ok(run) => run,
        Err(e) => {
            let _ = std::fs::remove_file(&partial_path);
            return Err(e);
        }
    };
    write_outputs(&args.out, &spec, &run)?;
    let _ = std::fs::remove_file(&partial_path);
    let text = if args.json {
        let mut s = serde_json::to_string_pretty(&result_json(&spec, &run))?;
        s.push('\n');
        s
    } else {
        let mut t = summary_table(&spec, &run);
        t.row("output", &args.out.display().to_string());
        t.render()
    };
    if run.outcome.stop_reason == StopReason::Interrupted {
        return Err(Interrupted { output: text }.into());
    }
    Ok(text)
}
