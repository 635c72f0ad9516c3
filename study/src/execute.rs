//! Running a study's runs: a plugin entry through the same driver as `gfsclik train`, and the
//! evaluation every solution gets (training and testing scenario, the Monte Carlo set against
//! plain CLIK) — the one place that turns a run's output into a [`RunRecord`], whichever runner
//! produced it.

use crate::comparison::{over_monte_carlo, wins};
use crate::error::{bail, Result, ResultExt};
use crate::objective::Objective;
use crate::optimizers;
use crate::progress::Progress;
use crate::record::{EpisodeMetrics, Evaluation, RunRecord, Solution, Timing, RECORD_SCHEMA};
use crate::spec::{plugin_reference, Entry, Study};
use crate::text::num;
use crate::train::{execute, source_text, TrainSpec};
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_optimizer::StopReason;
use serde::Deserialize;
use serde_json::{json, Value};
use std::sync::atomic::AtomicBool;
use std::sync::OnceLock;
use std::time::Instant;

/// Evaluates solutions under one study's settings; plain CLIK's Monte Carlo results are
/// computed once and shared.
#[derive(Debug)]
pub struct Evaluator<'a> {
    study: &'a Study,
    clik_mc: OnceLock<Vec<EpisodeMetrics>>,
}

impl<'a> Evaluator<'a> {
    /// An evaluator for `study`.
    pub fn new(study: &'a Study) -> Self {
        Self {
            study,
            clik_mc: OnceLock::new(),
        }
    }

    fn objective(&self, id: &ScenarioId) -> Result<Objective> {
        Objective::new(&self.study.config, id)
    }

    /// Plain CLIK (hand-tuned gains) on one scenario.
    pub fn clik(&self, id: &ScenarioId) -> Result<EpisodeMetrics> {
        Ok(EpisodeMetrics::from(&self.objective(id)?.run_clik(false)))
    }

    /// Plain CLIK on every Monte Carlo trajectory of the study.
    pub fn clik_monte_carlo(&self, progress: &dyn Progress) -> Result<&[EpisodeMetrics]> {
        if let Some(v) = self.clik_mc.get() {
            return Ok(v);
        }
        let v = self.monte_carlo(progress, "plain CLIK", |o| o.run_clik(false))?;
        Ok(self.clik_mc.get_or_init(|| v))
    }

    fn monte_carlo(
        &self,
        progress: &dyn Progress,
        label: &str,
        run: impl Fn(&Objective) -> EpisodeResult + Sync,
    ) -> Result<Vec<EpisodeMetrics>> {
        over_monte_carlo(
            &self.study.config,
            self.study.monte_carlo,
            &format!("monte carlo ({label})"),
            progress,
            |o| EpisodeMetrics::from(&run(o)),
        )
    }

    /// A genome's evaluation: J on `scenario` (its training scenario), the testing scenario
    /// and the Monte Carlo comparison.
    pub fn evaluate_genome(
        &self,
        scenario: &ScenarioId,
        genome: &Genome,
        progress: &dyn Progress,
    ) -> Result<Evaluation> {
        let train = EpisodeMetrics::from(&self.objective(scenario)?.run_genome(genome, false));
        let test = EpisodeMetrics::from(
            &self
                .objective(&self.study.test_scenario)?
                .run_genome(genome, false),
        );
        let mc = if self.study.monte_carlo > 0 {
            Some(self.monte_carlo(progress, "solution", |o| o.run_genome(genome, false))?)
        } else {
            None
        };
        self.evaluation(train, test, mc, progress)
    }

    /// The evaluation of a solution whose episodes were run elsewhere (an RL policy in
    /// Python): `mc` must hold one result per Monte Carlo trajectory, in index order.
    pub fn evaluation(
        &self,
        train: EpisodeMetrics,
        test: EpisodeMetrics,
        mc: Option<Vec<EpisodeMetrics>>,
        progress: &dyn Progress,
    ) -> Result<Evaluation> {
        train.check("the training episode")?;
        test.check("the testing episode")?;
        let monte_carlo = match (self.study.monte_carlo, mc) {
            (0, None) => None,
            (0, Some(v)) if v.is_empty() => None,
            (count, Some(v)) if v.len() == count => {
                for (i, m) in v.iter().enumerate() {
                    m.check(&format!("Monte Carlo trajectory {i}"))?;
                }
                let clik = self.clik_monte_carlo(progress)?;
                Some(wins(&v, clik, self.study.config.monte_carlo.seed)?)
            }
            (count, v) => bail!(
                "{} Monte Carlo results given: expected {count} (the study's `monte_carlo`)",
                v.map_or(0, |v| v.len())
            ),
        };
        Ok(Evaluation {
            train,
            test,
            monte_carlo,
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
    /// For policies: `{"train": m, "test": m, "monte_carlo": [m, ...]}` with `m` an
    /// [`EpisodeMetrics`]; absent for genomes (evaluated here).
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
    /// Training scenario.
    pub train: EpisodeMetrics,
    /// Testing scenario.
    pub test: EpisodeMetrics,
    /// Every Monte Carlo trajectory, in index order.
    #[serde(default)]
    pub monte_carlo: Vec<EpisodeMetrics>,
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
    /// Turns a runner's output for run (`entry`, `scenario`, `seed`) into its record: the
    /// solution is evaluated (a genome here; a policy from the episodes the runner ran).
    pub fn finish_run(
        &self,
        evaluator: &Evaluator<'_>,
        entry: &Entry,
        scenario: &ScenarioId,
        seed: u64,
        output: RunOutput,
        progress: &dyn Progress,
    ) -> Result<RunRecord> {
        let run = format!("run {} on {scenario} with seed {seed}", entry.id);
        if output.stop_reason == StopReason::Interrupted {
            bail!(
                "{run}: stop reason \"interrupted\": expected \"budget_exhausted\" or \"optimizer_finished\" (interrupted runs are not recorded)"
            );
        }
        if !(output.wall_s.is_finite() && output.wall_s >= 0.0) {
            bail!(
                "{run}: `wall_s` = {}: expected a finite number >= 0",
                output.wall_s
            );
        }
        let start = Instant::now();
        let evaluation = match (&output.solution, output.evaluation) {
            (Solution::Genome { genome_raw }, None) => {
                let genome = Genome::from_raw(genome_raw)
                    .with_context(|| format!("{run}: the solution is not a valid genome"))?;
                evaluator.evaluate_genome(scenario, &genome, progress)?
            }
            (Solution::Policy { .. }, Some(p)) => {
                let mc = (self.monte_carlo > 0).then_some(p.monte_carlo);
                evaluator
                    .evaluation(p.train, p.test, mc, progress)
                    .with_context(|| format!("{run}: invalid policy evaluation"))?
            }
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
            run_key: self.run_key(entry, scenario, seed),
            optimizer: entry.id.clone(),
            kind: entry.kind().name().to_string(),
            entry: Value::Object(entry.table.clone()),
            optimizer_config: entry.effective_config.clone(),
            scenario: scenario.to_string(),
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
    /// best genome. `Ok(None)` when `stop` was raised: interrupted runs are not recorded.
    pub fn run_plugin(
        &self,
        evaluator: &Evaluator<'_>,
        entry: &Entry,
        scenario: &ScenarioId,
        seed: u64,
        progress: &dyn Progress,
        stop: &AtomicBool,
    ) -> Result<Option<RunRecord>> {
        let plugin_name = match &entry.spec {
            crate::spec::EntrySpec::Plugin { plugin, .. } => plugin.as_str(),
            _ => bail!(
                "optimizer `{}` is a {} entry: `gfsclik bench` runs plugin entries only (use `python -m gfsclik.bench`)",
                entry.id,
                entry.kind().name()
            ),
        };
        // Warnings about the search path were reported when the study was loaded.
        let (mut registry, _warnings) = optimizers::registry(&[])?;
        let plugin = registry.resolve(&plugin_reference(
            plugin_name,
            &crate::files::parent_dir(&self.path),
        ))?;
        let spec = TrainSpec {
            cfg: &self.config,
            target: crate::train::TrainTarget::Scenario(scenario),
            plugin,
            optimizer_config: entry.effective_config.clone(),
            seed,
            budget: self.budget,
        };
        progress.begin(&format!("train {}", plugin.name()), self.budget);
        let run = execute(&spec, stop, |record, _| {
            progress.advance(
                record.evaluations,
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
            "{} evaluations, best J {} ({})",
            run.outcome.evaluations,
            num(run.outcome.best_fitness),
            crate::train::stop_text(run.outcome.stop_reason)
        ));
        if run.outcome.stop_reason == StopReason::Interrupted {
            return Ok(None);
        }
        let output = RunOutput {
            episodes: run.outcome.evaluations,
            stop_reason: run.outcome.stop_reason,
            curve: run.outcome.curve.clone(),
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
        self.finish_run(evaluator, entry, scenario, seed, output, progress)
            .map(Some)
    }
}
