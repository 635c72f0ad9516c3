//! Running a study's runs: a plugin entry through the same driver as `gfsclik train`, and the
//! evaluation every solution gets (training and testing scenario, the Monte Carlo set against
//! plain CLIK) — the one place that turns a run's output into a [`RunRecord`], whichever runner
//! produced it.

use super::record::{EpisodeMetrics, Evaluation, MonteCarloWins, RunRecord, Timing, RECORD_SCHEMA};
use super::spec::{plugin_reference, Entry, EntryKind, Study};
use crate::commands::train::{execute, TrainSpec};
use crate::objective::Objective;
use crate::optimizers;
use crate::progress::Progress;
use anyhow::{bail, Context, Result};
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_optimizer::StopReason;
use rayon::prelude::*;
use serde::Deserialize;
use serde_json::{json, Value};
use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

/// Evaluates solutions under one study's settings; plain CLIK's Monte Carlo results are
/// computed once and shared.
#[derive(Debug)]
pub struct Evaluator<'a> {
    study: &'a Study,
    clik_mc: OnceLock<Vec<EpisodeMetrics>>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    super::stats::quantile_sorted(&v, 0.5)
}

/// Counts a solution's Monte Carlo wins over plain CLIK (strictly better, trajectory by
/// trajectory; `gfs` and `clik` in index order).
pub fn wins(gfs: &[EpisodeMetrics], clik: &[EpisodeMetrics], seed: u64) -> MonteCarloWins {
    let n = |f: &dyn Fn(&EpisodeMetrics, &EpisodeMetrics) -> bool| {
        gfs.iter().zip(clik).filter(|(g, c)| f(g, c)).count()
    };
    MonteCarloWins {
        count: gfs.len(),
        seed,
        effort_lower: n(&|g, c| g.effort < c.effort),
        rmse_better: n(&|g, c| g.rmse < c.rmse),
        fitness_better: n(&|g, c| g.fitness < c.fitness),
        joint_limit_violations: gfs.iter().filter(|g| g.joint_limit_violated).count(),
        tracking_violations: gfs.iter().filter(|g| g.tracking_limit_exceeded).count(),
        median_effort: median(gfs.iter().map(|g| g.effort).collect()),
        median_rmse: median(gfs.iter().map(|g| g.rmse).collect()),
    }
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
    pub fn clik_monte_carlo(&self, progress: bool) -> Result<&[EpisodeMetrics]> {
        if let Some(v) = self.clik_mc.get() {
            return Ok(v);
        }
        let v = self.monte_carlo(progress, "plain CLIK", |o| o.run_clik(false))?;
        Ok(self.clik_mc.get_or_init(|| v))
    }

    fn monte_carlo(
        &self,
        progress: bool,
        label: &str,
        run: impl Fn(&Objective) -> gfsclik_env::episode::EpisodeResult + Sync,
    ) -> Result<Vec<EpisodeMetrics>> {
        let count = self.study.monte_carlo;
        let bar = Mutex::new((
            Progress::new(&format!("monte carlo ({label})"), count as u64, progress),
            0u64,
        ));
        let out = (0..count)
            .into_par_iter()
            .map(|i| {
                let m = EpisodeMetrics::from(&run(&self.objective(&ScenarioId::MonteCarlo(i))?));
                if let Ok(mut g) = bar.lock() {
                    g.1 += 1;
                    let done = g.1;
                    g.0.update(done, "trajectories");
                }
                Ok(m)
            })
            .collect::<Result<Vec<_>>>()?;
        if let Ok(mut g) = bar.lock() {
            g.0.finish(&format!("{count} trajectories"));
        }
        Ok(out)
    }

    /// A genome's evaluation: J on `scenario` (its training scenario), the testing scenario
    /// and the Monte Carlo comparison.
    pub fn evaluate_genome(
        &self,
        scenario: &ScenarioId,
        genome: &Genome,
        progress: bool,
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
        progress: bool,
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
                Some(wins(&v, clik, self.study.config.monte_carlo.seed))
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
    pub stop_reason: String,
    /// (episodes, best training J so far) points.
    pub curve: Vec<(u64, f64)>,
    /// `{"kind": "genome", "genome_raw": [...]}` or `{"kind": "policy", ...}`.
    pub solution: Value,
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
        progress: bool,
    ) -> Result<RunRecord> {
        let run = format!("run {} on {scenario} with seed {seed}", entry.id);
        if !matches!(
            output.stop_reason.as_str(),
            "budget_exhausted" | "optimizer_finished"
        ) {
            bail!(
                "{run}: stop reason {:?}: expected \"budget_exhausted\" or \"optimizer_finished\" (interrupted runs are not recorded)",
                output.stop_reason
            );
        }
        if !(output.wall_s.is_finite() && output.wall_s >= 0.0) {
            bail!(
                "{run}: `wall_s` = {}: expected a finite number >= 0",
                output.wall_s
            );
        }
        let start = Instant::now();
        let evaluation = match (
            output.solution.get("kind").and_then(Value::as_str),
            output.evaluation,
        ) {
            (Some("genome"), None) => {
                let raw: Vec<f64> = output
                    .solution
                    .get("genome_raw")
                    .cloned()
                    .map(serde_json::from_value)
                    .transpose()
                    .with_context(|| {
                        format!("{run}: `solution.genome_raw` is not a list of numbers")
                    })?
                    .with_context(|| format!("{run}: the genome solution has no `genome_raw`"))?;
                let genome = Genome::from_raw(&raw)
                    .with_context(|| format!("{run}: the solution is not a valid genome"))?;
                evaluator.evaluate_genome(scenario, &genome, progress)?
            }
            (Some("policy"), Some(p)) => {
                let mc = (self.monte_carlo > 0).then_some(p.monte_carlo);
                evaluator
                    .evaluation(p.train, p.test, mc, progress)
                    .with_context(|| format!("{run}: invalid policy evaluation"))?
            }
            (Some("genome"), Some(_)) => {
                bail!(
                    "{run}: a genome solution is evaluated by the study: expected no `evaluation`"
                )
            }
            (Some("policy"), None) => {
                bail!("{run}: a policy solution needs its `evaluation` episodes")
            }
            (kind, _) => {
                bail!("{run}: `solution.kind` = {kind:?}: expected \"genome\" or \"policy\"")
            }
        };
        let record = RunRecord {
            schema: RECORD_SCHEMA.to_string(),
            study: self.name.clone(),
            run_key: self.run_key(entry, scenario, seed),
            optimizer: entry.id.clone(),
            kind: entry.kind.name().to_string(),
            entry: Value::Object(entry.table.clone()),
            optimizer_config: entry.effective_config.clone(),
            scenario: scenario.to_string(),
            seed,
            budget: self.budget,
            episodes: output.episodes,
            stop_reason: output.stop_reason,
            gfsclik_version: env!("CARGO_PKG_VERSION").to_string(),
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
        progress: bool,
        stop: &AtomicBool,
    ) -> Result<Option<RunRecord>> {
        if entry.kind != EntryKind::Plugin {
            bail!(
                "optimizer `{}` is a {} entry: `gfsclik bench` runs plugin entries only (use `python -m gfsclik.bench`)",
                entry.id,
                entry.kind.name()
            );
        }
        let plugin_name = entry
            .table
            .get("plugin")
            .and_then(Value::as_str)
            .unwrap_or(&entry.id);
        let mut registry = optimizers::registry(&[])?;
        let plugin = registry.resolve(&plugin_reference(
            plugin_name,
            &crate::files::parent_dir(&self.path),
        ))?;
        let spec = TrainSpec {
            cfg: &self.config,
            scenario,
            plugin,
            optimizer_config: entry.effective_config.clone(),
            seed,
            budget: self.budget,
            progress,
        };
        let run = execute(&spec, stop, |_| Ok(()))?;
        let stop_reason = match run.outcome.stop_reason {
            StopReason::BudgetExhausted => "budget_exhausted",
            StopReason::OptimizerFinished => "optimizer_finished",
            StopReason::Interrupted => return Ok(None),
        };
        let output = RunOutput {
            episodes: run.outcome.evaluations,
            stop_reason: stop_reason.to_string(),
            curve: run.outcome.curve.clone(),
            solution: json!({"kind": "genome", "genome_raw": run.outcome.best}),
            evaluation: None,
            extra: json!({
                "generations": run.outcome.generations,
                "plugin": crate::commands::train::source_text(plugin),
            }),
            wall_s: run.wall_s,
            threads: rayon::current_num_threads(),
            setup_s: None,
        };
        self.finish_run(evaluator, entry, scenario, seed, output, progress)
            .map(Some)
    }
}
