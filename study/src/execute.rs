//! Running a study's runs: a plugin entry through the same driver as `gfsclik train`, and the
//! evaluation every solution gets (training and testing scenario, the Monte Carlo set against
//! plain CLIK) — the one place that turns a run's output into a [`RunRecord`], whichever runner
//! produced it.

use crate::comparison::wins;
use crate::error::{bail, Result, ResultExt, StudyError};
use crate::objective::Objective;
use crate::optimizers;
use crate::progress::Progress;
use crate::record::{
    EpisodeMetrics, Evaluation, InstanceResults, RecordFile, RunInstances, RunRecord, Solution,
    Timing, RECORD_SCHEMA,
};
use crate::spec::{plugin_reference, Entry, RunTarget, Study};
use crate::task::{evaluate_set, SetEvaluation};
use crate::text::num;
use crate::train::{execute, source_text, TrainSpec};
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::{Split, TaskSet};
use gfsclik_env::EnvError;
use gfsclik_optimizer::StopReason;
use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Evaluates solutions under one study's settings: each target's training and held-out sets
/// (with plain CLIK's episodes on them) are built once and shared.
#[derive(Debug)]
pub struct Evaluator<'a> {
    study: &'a Study,
    sets: Mutex<HashMap<(RunTarget, Split), Arc<TaskSet>>>,
    /// Looked at before every episode of a set's build and of a solution's evaluation.
    stop: &'a AtomicBool,
}

/// The stop flag of an evaluator that is never stopped.
static NEVER: AtomicBool = AtomicBool::new(false);

impl<'a> Evaluator<'a> {
    /// An evaluator for `study`.
    pub fn new(study: &'a Study) -> Self {
        Self::until(study, &NEVER)
    }

    /// An evaluator for `study` that `stop` stops: once it is raised, every set build and
    /// evaluation fails with [`StudyError::Interrupted`] within about one
    /// episode per worker thread (what the Python bindings give their calls at Ctrl-C).
    /// Unstopped, its results are [`Self::new`]'s.
    pub fn until(study: &'a Study, stop: &'a AtomicBool) -> Self {
        Self {
            study,
            sets: Mutex::new(HashMap::new()),
            stop,
        }
    }

    /// Plain CLIK (hand-tuned gains) on one scenario.
    pub fn clik(&self, id: &ScenarioId) -> Result<EpisodeMetrics> {
        Ok(EpisodeMetrics::from(
            &Objective::new(&self.study.config, id)?.run_clik(false),
        ))
    }

    /// A target's training and held-out sets ([`Study::instance_ids`]).
    pub fn sets(&self, target: &RunTarget) -> Result<[Arc<TaskSet>; 2]> {
        let ids = self.study.instance_ids(target);
        let mut out = Vec::with_capacity(2);
        for (split, ids) in [Split::Train, Split::Heldout].into_iter().zip(ids) {
            let key = (*target, split);
            let cached = self.lock().get(&key).cloned();
            let set = match cached {
                Some(set) => set,
                None => {
                    // Built outside the lock: two threads may both build it, identically.
                    let set = TaskSet::from_ids_until(
                        &self.study.config,
                        target.task,
                        split,
                        &ids,
                        self.stop,
                    )
                    .map_err(|e| match e {
                        EnvError::Stopped => StudyError::Interrupted,
                        e => StudyError::from(e)
                            .context(format!("cannot build the {split} set of {target}")),
                    })?;
                    let set = Arc::new(set);
                    self.lock().entry(key).or_insert(set).clone()
                }
            };
            out.push(set);
        }
        let heldout = out.pop();
        match (out.pop(), heldout) {
            (Some(train), Some(heldout)) => Ok([train, heldout]),
            _ => bail!("the sets of {target} could not be built (a bug)"),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(RunTarget, Split), Arc<TaskSet>>> {
        // An insert cannot be left half-done by a panic elsewhere.
        self.sets.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A genome's evaluation on the target's training and held-out sets.
    pub fn evaluate_genome(
        &self,
        target: &RunTarget,
        genome: &Genome,
        progress: &dyn Progress,
    ) -> Result<Evaluation> {
        let [train, heldout] = self.sets(target)?;
        let run = |set: &TaskSet| -> Result<Vec<EpisodeMetrics>> {
            Ok(set
                .run_genome_until(genome, false, self.stop)
                .ok_or(StudyError::Interrupted)?
                .iter()
                .map(EpisodeMetrics::from)
                .collect())
        };
        progress.begin("held-out set (solution)", heldout.len() as u64);
        let (train_runs, heldout_runs) = (run(&train)?, run(&heldout)?);
        progress.finish(&format!("{} instances", heldout.len()));
        let mut evaluation = self.evaluation(target, train_runs, heldout_runs)?;
        if let Some((eval, instances)) = self.zero_shot(target, genome, progress)? {
            evaluation.zero_shot = Some(eval);
            evaluation.instances.zero_shot = Some(instances);
        }
        Ok(evaluation)
    }

    /// The study's `zero_shot` task's held-out set, when a solution trained on `target` is
    /// scored on it (a study with `zero_shot`, a target of another task).
    pub fn zero_shot_set(&self, target: &RunTarget) -> Result<Option<Arc<TaskSet>>> {
        match self.study.zero_shot {
            Some(task) if task != target.task => {
                let [_, heldout] = self.sets(&RunTarget {
                    task,
                    scenario: None,
                })?;
                Ok(Some(heldout))
            }
            _ => Ok(None),
        }
    }

    /// A genome trained on `target`, without retraining, on the held-out set of the study's
    /// `zero_shot` task against plain CLIK, with its results instance by instance (None when
    /// [`Self::zero_shot_set`] is).
    pub fn zero_shot(
        &self,
        target: &RunTarget,
        genome: &Genome,
        progress: &dyn Progress,
    ) -> Result<Option<(SetEvaluation, InstanceResults)>> {
        let Some(set) = self.zero_shot_set(target)? else {
            return Ok(None);
        };
        progress.begin(&format!("zero-shot to {}", set.task), set.len() as u64);
        let (runs, evaluation) = crate::task::evaluate_genome_until(&set, genome, self.stop)?;
        progress.finish(&format!("{} instances", set.len()));
        Ok(Some((evaluation, InstanceResults::of(&runs))))
    }

    /// The evaluation of a solution from its episodes on every instance of the target's
    /// training and held-out sets, in set order (run here for a genome; by the runner for an
    /// RL policy in Python).
    pub fn evaluation(
        &self,
        target: &RunTarget,
        train: Vec<EpisodeMetrics>,
        heldout: Vec<EpisodeMetrics>,
    ) -> Result<Evaluation> {
        let [train_set, heldout_set] = self.sets(target)?;
        let train_eval = evaluate_set(&train_set, &train).context("on the training set")?;
        let heldout_eval = evaluate_set(&heldout_set, &heldout).context("on the held-out set")?;
        let paper = target.scenario.is_some();
        if heldout.is_empty() {
            bail!("the held-out set of {target} is empty");
        }
        let test = match gfsclik_env::task::test_index(&self.study.config, target.task) {
            Some(i) => match heldout.get(i) {
                Some(&m) => Some(m),
                None => bail!("the held-out set of {target} has no testing path at index {i}"),
            },
            None => None,
        };
        let monte_carlo = if paper && self.study.monte_carlo > 0 {
            let clik: Vec<EpisodeMetrics> = heldout_set.instances[1..]
                .iter()
                .map(|i| i.clik.into())
                .collect();
            Some(wins(
                &heldout[1..],
                &clik,
                self.study.config.monte_carlo.seed,
            )?)
        } else {
            None
        };
        Ok(Evaluation {
            train: paper.then(|| train[0]),
            test,
            monte_carlo,
            train_set: train_eval,
            heldout: heldout_eval,
            zero_shot: None,
            instances: RunInstances {
                train_set: InstanceResults::of(&train),
                heldout: InstanceResults::of(&heldout),
                zero_shot: None,
            },
        })
    }
}

/// What a runner produced for one run, before evaluation (the Python runner sends this as
/// JSON; see `docs/STUDIES.md`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunOutput {
    /// Episodes spent.
    pub episodes: u64,
    /// `budget_exhausted`, `optimizer_finished` (an interrupted run is not recorded).
    pub stop_reason: StopReason,
    /// (episodes, best training J so far) points.
    pub curve: Vec<(u64, f64)>,
    /// The genome (evaluated here) or the policy (evaluated by the runner).
    pub solution: Solution,
    /// For policies: `{"train_set": [m, ...], "heldout": [m, ...]}` with `m` an
    /// [`EpisodeMetrics`] per instance of the run's sets, in set order (the planned run's
    /// `train_instances` and `heldout_instances`); absent for genomes (evaluated here).
    #[serde(default)]
    pub evaluation: Option<PolicyEvaluation>,
    /// Runner-specific details.
    #[serde(default)]
    pub extra: Value,
    /// Wall time of the optimization (s).
    pub wall_s: f64,
    /// Worker threads the runner used.
    #[serde(default)]
    pub threads: usize,
    /// Wall time of building the optimizer or agent (s), if the runner measured it apart.
    #[serde(default)]
    pub setup_s: Option<f64>,
}

/// A policy's episodes, run by the Python runner.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyEvaluation {
    /// One per training instance, in set order.
    pub train_set: Vec<EpisodeMetrics>,
    /// One per held-out instance, in set order.
    pub heldout: Vec<EpisodeMetrics>,
}

/// Keeps the improving points of an anytime curve and its last point.
pub fn thin_curve(points: &[(u64, f64)]) -> Vec<(u64, f64)> {
    let mut out: Vec<(u64, f64)> = Vec::new();
    for &(e, j) in points {
        if out.last().is_none_or(|&(_, best)| j < best) {
            out.push((e, j));
        }
    }
    if let (Some(&last), Some(kept)) = (points.last(), out.last()) {
        if kept.0 != last.0 {
            out.push((last.0, kept.1));
        }
    }
    out
}

impl Study {
    /// Completes the records of the runs `selected` (by entry id) picks with the evaluation
    /// the study asks for and they lack — the `zero_shot` evaluation of a genome solution, in
    /// a record made before the study had `zero_shot` (or for another task): the stored genome
    /// is scored, the record replaced in place (the file rewritten once, atomically). The result
    /// equals what a fresh run records. Returns how many records were completed.
    pub fn complete_records(
        &self,
        evaluator: &Evaluator<'_>,
        file: &mut RecordFile,
        selected: &dyn Fn(&str) -> bool,
        progress: &dyn Progress,
    ) -> Result<usize> {
        let mut updated = Vec::new();
        for p in self.plan()? {
            if !selected(&p.optimizer) {
                continue;
            }
            let Some(record) = file.get(&p.run_key) else {
                continue;
            };
            let Solution::Genome { genome_raw } = &record.solution else {
                continue;
            };
            let Some(set) = evaluator.zero_shot_set(&p.target)? else {
                continue;
            };
            if record.zero_shot_on(Some(set.task)).is_some() {
                continue;
            }
            let genome = Genome::from_raw(genome_raw).with_context(|| {
                format!("the record of run {} holds no valid genome", p.run_key)
            })?;
            let start = Instant::now();
            let mut record = record.clone();
            let zero_shot = evaluator.zero_shot(&p.target, &genome, progress)?;
            let (eval, instances) = zero_shot.unzip();
            record.evaluation.zero_shot = eval;
            record.evaluation.instances.zero_shot = instances;
            record.timing.evaluation_s += start.elapsed().as_secs_f64();
            updated.push(record);
        }
        let n = updated.len();
        file.replace(updated)?;
        Ok(n)
    }

    /// Turns a runner's output for run (`entry`, `target`, `seed`) into its record: the
    /// solution is evaluated (a genome here; a policy from the episodes the runner ran).
    pub fn finish_run(
        &self,
        evaluator: &Evaluator<'_>,
        entry: &Entry,
        target: &RunTarget,
        seed: u64,
        output: RunOutput,
        progress: &dyn Progress,
    ) -> Result<RunRecord> {
        let run = format!("run {} on {target} with seed {seed}", entry.id);
        if output.stop_reason == StopReason::Interrupted {
            bail!(
                "{run}: stop reason \"interrupted\": expected \"budget_exhausted\" or \"optimizer_finished\" (interrupted runs are not recorded)"
            );
        }
        if !(output.wall_s.is_finite() && output.wall_s >= 0.0) {
            bail!(
                "{run}: `wall_s` = {}: expected a finite number >= 0",
                gfsclik_env::error::fmt_num(output.wall_s)
            );
        }
        let start = Instant::now();
        let evaluation = match (&output.solution, output.evaluation) {
            (Solution::Genome { genome_raw }, None) => {
                let genome = Genome::from_raw(genome_raw)
                    .with_context(|| format!("{run}: the solution is not a valid genome"))?;
                evaluator.evaluate_genome(target, &genome, progress)?
            }
            (Solution::Policy { .. }, Some(p)) => evaluator
                .evaluation(target, p.train_set, p.heldout)
                .with_context(|| format!("{run}: invalid policy evaluation"))?,
            (Solution::Genome { .. }, Some(_)) => {
                bail!(
                    "{run}: a genome solution is evaluated by the study: expected no `evaluation`"
                )
            }
            (Solution::Policy { .. }, None) => {
                bail!("{run}: a policy solution needs its `evaluation` episodes")
            }
        };
        let record = RunRecord {
            schema: RECORD_SCHEMA.to_string(),
            study: self.name.clone(),
            run_key: self.run_key(entry, target, seed)?,
            optimizer: entry.id.clone(),
            kind: entry.kind().name().to_string(),
            entry: Value::Object(entry.table.clone()),
            optimizer_config: entry.effective_config.clone(),
            task: target.task,
            task_hash: self.task_hash(target.task)?,
            scenario: target.to_string(),
            seed,
            budget: self.budget,
            episodes: output.episodes,
            stop_reason: output.stop_reason,
            gfsclik_version: crate::GFSCLIK_VERSION.to_string(),
            env_version: gfsclik_env::ENV_VERSION.to_string(),
            fitness_version: gfsclik_env::FITNESS_VERSION.to_string(),
            curve: thin_curve(&output.curve),
            solution: output.solution,
            evaluation,
            extra: output.extra,
            timing: Timing {
                wall_s: output.wall_s,
                evaluation_s: start.elapsed().as_secs_f64(),
                threads: output.threads,
                setup_s: output.setup_s,
            },
        };
        record
            .check()
            .with_context(|| format!("{run}: invalid result"))?;
        Ok(record)
    }

    /// Runs a plugin entry (the `gfsclik train` driver, budget and fitness) and evaluates its
    /// best genome ([`Study::train_plugin`], then [`Study::finish_run`]). `Ok(None)` when
    /// `stop` was raised: interrupted runs are not recorded.
    pub fn run_plugin(
        &self,
        evaluator: &Evaluator<'_>,
        entry: &Entry,
        target: &RunTarget,
        seed: u64,
        progress: &dyn Progress,
        stop: &AtomicBool,
    ) -> Result<Option<RunRecord>> {
        let Some(output) = self.train_plugin(evaluator, entry, target, seed, progress, stop)?
        else {
            return Ok(None);
        };
        self.finish_run(evaluator, entry, target, seed, output, progress)
            .map(Some)
    }

    /// Trains a plugin entry on its target's training set (the `gfsclik train` driver, budget
    /// and fitness): the plugin runner of the study loop. `Ok(None)` when `stop` was raised.
    pub fn train_plugin(
        &self,
        evaluator: &Evaluator<'_>,
        entry: &Entry,
        target: &RunTarget,
        seed: u64,
        progress: &dyn Progress,
        stop: &AtomicBool,
    ) -> Result<Option<RunOutput>> {
        let plugin_name = match &entry.spec {
            crate::spec::EntrySpec::Plugin { plugin, .. } => plugin.as_str(),
            _ => bail!(
                "optimizer `{}` is a {} entry: `gfsclik bench` runs plugin entries only (use `python -m gfsclik.bench`)",
                entry.id,
                entry.kind().name()
            ),
        };
        // Warnings about the search path were reported when the study was loaded.
        let (plugin, _warnings) = optimizers::resolve(
            &plugin_reference(plugin_name, &crate::files::parent_dir(&self.path)),
            &[],
        )?;
        let plugin = &plugin;
        let [train_set, _] = evaluator.sets(target)?;
        let spec = TrainSpec {
            cfg: &self.config,
            target: crate::train::TrainTarget::Set(&train_set),
            plugin,
            optimizer_config: entry.effective_config.clone(),
            seed,
            budget: self.budget,
        };
        progress.begin(&format!("train {}", plugin.name()), self.budget);
        let per_eval = train_set.len() as u64;
        let run = execute(&spec, stop, |record, _| {
            progress.advance(
                record.evaluations * per_eval,
                &format!(
                    "gen {} best J {}",
                    record.generation,
                    num(record.best_fitness)
                ),
            );
            Ok(())
        });
        let run = match run {
            Ok(run) => run,
            Err(e) => {
                progress.finish("failed");
                return Err(e);
            }
        };
        progress.finish(&format!(
            "{} episodes, best J {} ({})",
            run.outcome.evaluations * per_eval,
            num(run.outcome.best_fitness),
            crate::train::stop_text(run.outcome.stop_reason)
        ));
        if run.outcome.stop_reason == StopReason::Interrupted {
            return Ok(None);
        }
        let output = RunOutput {
            episodes: run.outcome.evaluations * per_eval,
            stop_reason: run.outcome.stop_reason,
            curve: run
                .outcome
                .curve
                .iter()
                .map(|&(e, j)| (e * per_eval, j))
                .collect(),
            solution: Solution::Genome {
                genome_raw: run.outcome.best.clone(),
            },
            evaluation: None,
            extra: json!({
                "generations": run.outcome.generations,
                "plugin": source_text(plugin),
            }),
            wall_s: run.wall_s,
            threads: rayon::current_num_threads(),
            setup_s: None,
        };
        Ok(Some(output))
    }
}
