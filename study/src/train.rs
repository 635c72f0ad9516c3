//! One training run: an optimizer plugin on the fitness of one scenario, through the optimizer
//! API's driver (budget, truncation, stop reasons), then the best genome's episode and plain
//! CLIK's on the same scenario. `gfsclik train`, `gfsclik reproduce` and every plugin run of a
//! study go through [`execute`]; writing files, progress bars and Ctrl-C are the caller's.

use crate::error::{bail, Result, ResultExt, StudyError};
use crate::objective::{genome_space, Objective};
use crate::task::SetEvaluation;
use gfsclik_env::config::Config;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::TaskSet;
use gfsclik_optimizer::driver::{self, DriverError};
use gfsclik_optimizer::host::{Instance, Plugin, PluginSource};
use gfsclik_optimizer::{GenerationRecord, RunOutcome, StopReason};
use serde_json::{json, Value};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// What a training run minimises.
#[derive(Debug, Clone, Copy)]
pub enum TrainTarget<'a> {
    /// J on one scenario (one episode per evaluation).
    Scenario(&'a ScenarioId),
    /// The set fitness of a task's training set (N episodes per evaluation).
    Set(&'a TaskSet),
}

impl TrainTarget<'_> {
    /// Closed-loop episodes one evaluation costs (1 on a scenario, N on an N-instance set).
    pub fn episodes_per_evaluation(&self) -> usize {
        match self {
            Self::Scenario(_) => 1,
            Self::Set(set) => set.len(),
        }
    }
}

impl std::fmt::Display for TrainTarget<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Scenario(id) => write!(f, "{id}"),
            Self::Set(set) => write!(f, "task {} ({} instances)", set.task, set.len()),
        }
    }
}

/// Everything one training run needs besides files.
pub struct TrainSpec<'a> {
    /// Environment configuration.
    pub cfg: &'a Config,
    /// What is minimised.
    pub target: TrainTarget<'a>,
    /// The optimizer.
    pub plugin: &'a Plugin,
    /// Its effective configuration (defaults with the user's values laid over).
    pub optimizer_config: Value,
    /// Run seed: the optimizer's only source of randomness.
    pub seed: u64,
    /// Maximum number of closed-loop episodes (an evaluation on an N-instance set costs N).
    pub budget: u64,
}

impl TrainSpec<'_> {
    /// The objective of the target.
    pub fn objective(&self) -> Result<Objective> {
        match self.target {
            TrainTarget::Scenario(id) => Objective::new(self.cfg, id),
            TrainTarget::Set(set) => Ok(Objective::for_set(self.cfg, set)),
        }
    }
}

/// A finished (or interrupted) training run.
pub struct TrainRun {
    /// What the driver reports, in evaluations (its curve too).
    pub outcome: RunOutcome,
    /// Closed-loop episodes per evaluation (1 on a scenario, N on an N-instance set).
    pub episodes_per_evaluation: u64,
    /// The best genome.
    pub genome: Genome,
    /// Its episode on the training scenario (on a set: its first instance).
    pub best_episode: EpisodeResult,
    /// Plain CLIK on the same scenario, for reference.
    pub baseline: EpisodeResult,
    /// On a set: the best genome against plain CLIK on every instance.
    pub set_evaluation: Option<SetEvaluation>,
    /// One JSON line per generation.
    pub log: Vec<String>,
    /// Wall time of the optimization (s).
    pub wall_s: f64,
    /// The optimizer, kept alive until the run is dropped: a caller writes the run's result
    /// first, so that a plugin that crashes in `destroy` loses nothing.
    pub optimizer: Instance,
}

/// Runs the optimizer. After every generation `on_generation` receives the driver's record and
/// its log line (the record with `elapsed_s`); an error from it ends the run with that error
/// once the driver returns.
pub fn execute(
    spec: &TrainSpec<'_>,
    stop: &AtomicBool,
    mut on_generation: impl FnMut(&GenerationRecord, &str) -> Result<()>,
) -> Result<TrainRun> {
    let objective = spec.objective()?;
    let per_eval = objective.episodes_per_evaluation() as u64;
    let evaluations = spec.budget / per_eval;
    if evaluations == 0 {
        return Err(StudyError::value(
            "budget",
            spec.budget,
            format!(
                "at least {per_eval} closed-loop episodes: one evaluation on {} costs {per_eval}",
                spec.target
            ),
        ));
    }
    let space = genome_space()?;
    let config_text = spec.optimizer_config.to_string();
    let mut instance = spec
        .plugin
        .create(&space, spec.seed, &config_text)
        .with_context(|| format!("cannot start optimizer `{}`", spec.plugin.name()))?;
    let mut log = Vec::new();
    let mut line_error: Option<StudyError> = None;
    let start = Instant::now();
    let outcome = driver::run(
        &mut instance,
        evaluations,
        |batch| objective.fitness_batch(batch),
        |record| {
            let mut value = serde_json::to_value(record).unwrap_or(Value::Null);
            if let Some(obj) = value.as_object_mut() {
                if let TrainTarget::Set(_) = spec.target {
                    obj.insert("episodes".into(), json!(record.evaluations * per_eval));
                }
                obj.insert("elapsed_s".into(), json!(start.elapsed().as_secs_f64()));
            }
            let line = value.to_string();
            if line_error.is_none() {
                if let Err(e) = on_generation(record, &line) {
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
        // The caller says what becomes of the run (`train` writes no result, a study records
        // the run as failed); the plugin's own message already names it.
        Err(DriverError::Optimizer(e)) => return Err(StudyError::from(e)),
        Err(e) => bail!("optimizer `{}` failed: {e}", spec.plugin.name()),
    };
    if let Some(e) = line_error {
        return Err(e);
    }
    let genome = Genome::from_raw(&outcome.best).context("the best candidate is not a genome")?;
    let best_episode = objective.run_genome(&genome, false);
    let baseline = objective.run_clik(false);
    let set_evaluation = match spec.target {
        TrainTarget::Scenario(_) => None,
        TrainTarget::Set(set) => Some(crate::task::evaluate_genome(set, &genome)?.1),
    };
    Ok(TrainRun {
        outcome,
        episodes_per_evaluation: per_eval,
        genome,
        best_episode,
        baseline,
        set_evaluation,
        log,
        wall_s,
        optimizer: instance,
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

/// The result document of a run (`result.json` of `gfsclik train`).
pub fn result_json(spec: &TrainSpec<'_>, run: &TrainRun) -> Result<Value> {
    let threads = rayon::current_num_threads();
    let mut doc = json!({
        "gfsclik_version": crate::GFSCLIK_VERSION,
        "env_version": gfsclik_env::ENV_VERSION,
        "fitness_version": gfsclik_env::FITNESS_VERSION,
        "abi_version": gfsclik_optimizer::abi::ABI_VERSION,
        "optimizer": {
            "name": spec.plugin.name(),
            "description": spec.plugin.description(),
            "source": source_text(spec.plugin),
            "config": spec.optimizer_config,
        },
        "scenario": match spec.target {
            TrainTarget::Scenario(id) => Value::from(id.to_string()),
            TrainTarget::Set(_) => Value::Null,
        },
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
    });
    if let (TrainTarget::Set(set), Some(obj)) = (spec.target, doc.as_object_mut()) {
        // On a set the curve is in evaluations (each `episodes_per_evaluation` episodes), and
        // the best episode and plain CLIK's are those of the first instance.
        obj.insert("task".into(), json!(set.task));
        obj.insert(
            "task_hash".into(),
            json!(crate::task::definition_hash(spec.cfg, set.task)?),
        );
        obj.insert(
            "episodes_per_evaluation".into(),
            json!(run.episodes_per_evaluation),
        );
        obj.insert(
            "episodes".into(),
            json!(run.outcome.evaluations * run.episodes_per_evaluation),
        );
        obj.insert("train_set".into(), json!(run.set_evaluation));
    }
    Ok(doc)
}
