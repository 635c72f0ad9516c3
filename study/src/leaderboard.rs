//! The leaderboard of a study: one section per task, every entry's runs summarised over seeds
//! (median and quartiles of the solution's held-out mean J — what the board ranks on —, its
//! training J, its held-out effort and RMSE ratios to plain CLIK, its wins and violations there,
//! its testing J, the `paper` task's Monte Carlo wins, the anytime curve, wall time, a rank-sum
//! test of held-out J against the reference entry), beside plain CLIK (measured) and the paper's
//! GFS (reported, not measured): the data of the board.
//! Its Markdown, its figure and writing the files together are in `report` (feature `report`).

use crate::error::{Result, StudyError};
use crate::execute::Evaluator;
use crate::record::{EpisodeMetrics, InstanceResults, MonteCarloWins, RecordFile, RunRecord};
use crate::spec::{Entry, RunTarget, Study};
use crate::stats::{
    half_splits, improvement_estimate, iqm, iqm_estimate, kendall_tau, mean, mean_estimate,
    rank_sum, stratified_bootstrap, Estimate, RankSum, Summary, BOOTSTRAP_REPS, BOOTSTRAP_SEED,
};
use crate::task::SetEvaluation;
use gfsclik_env::task::TaskName;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

/// The `schema` of `leaderboard.json`.
pub const LEADERBOARD_SCHEMA: &str = "gfsclik.leaderboard/3";
/// Points of the median anytime curve.
const CURVE_POINTS: u64 = 50;

/// Median and quartiles of the anytime curves at one budget.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnytimePoint {
    /// Episodes spent.
    pub episodes: u64,
    /// Median over runs of the best J found within `episodes`.
    pub median: f64,
    /// First quartile.
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
}

/// One seed's headline numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedResult {
    /// Seed.
    pub seed: u64,
    /// The solution's training J (mean over the training set).
    pub train_j: f64,
    /// Its held-out mean J.
    pub heldout_j: f64,
    /// Its median held-out effort ratio to plain CLIK.
    pub heldout_effort_ratio: f64,
    /// Its median held-out RMSE ratio to plain CLIK.
    pub heldout_rmse_ratio: f64,
    /// Held-out instances on which it incurred a penalty.
    pub heldout_violations: usize,
    /// Its testing J (None on a task without the testing path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test_j: Option<f64>,
    /// Monte Carlo trajectories with lower effort than plain CLIK.
    pub mc_effort_lower: Option<usize>,
    /// … with lower RMSE.
    pub mc_rmse_better: Option<usize>,
    /// Zero-shot: its mean J on the study's `zero_shot` held-out set (None for a policy, on
    /// that task itself, or in a study without `zero_shot`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_j: Option<f64>,
    /// … the instances on which it incurred a penalty there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_violations: Option<usize>,
    /// Its held-out instances scored against plain CLIK's ([`RunScore`]).
    pub score: RunScore,
}

/// One run's held-out results against plain CLIK's, instance by instance (docs/STUDIES.md, *The
/// statistics*): feasibility and performance apart.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunScore {
    /// Share of the instances on which the solution broke a limit.
    pub violation_rate: f64,
    /// `violation_rate` − plain CLIK's on the same instances (< 0: fewer violations).
    pub violation_diff: f64,
    /// Instances on which neither the solution nor plain CLIK broke a limit.
    pub clean_count: usize,
    /// Geometric mean over the clean instances of effort / plain CLIK's effort (None without a
    /// clean instance).
    pub clean_effort_ratio: Option<f64>,
    /// … of RMSE / plain CLIK's RMSE.
    pub clean_rmse_ratio: Option<f64>,
    /// Share of the instances won against plain CLIK: the solution keeps every limit and plain
    /// CLIK does not, or both keep them and its effort is lower.
    pub win_rate: f64,
    /// Share lost: the mirror of a win.
    pub loss_rate: f64,
}

impl RunScore {
    /// `solution` against `clik` on the same instances, in the same order.
    ///
    /// # Errors
    /// When the two do not hold the same number of instances (≥ 1).
    pub fn of(solution: &InstanceResults, clik: &InstanceResults) -> Result<Self> {
        let n = solution.len();
        if n == 0 || clik.len() != n {
            return Err(StudyError::invalid(format!(
                "{n} instance results against plain CLIK's {}: expected the same set (≥ 1 instance)",
                clik.len()
            )));
        }
        let (mut wins, mut losses) = (0usize, 0usize);
        let (mut log_effort, mut log_rmse, mut clean) = (0.0, 0.0, 0usize);
        let ln_ratio = |a: f64, b: f64| crate::task::ratio(a, b).max(f64::MIN_POSITIVE).ln();
        for i in 0..n {
            let (sv, cv) = (solution.violated(i), clik.violated(i));
            let (se, ce) = (solution.effort[i], clik.effort[i]);
            match (sv, cv) {
                (false, true) => wins += 1,
                (true, false) => losses += 1,
                (false, false) => {
                    clean += 1;
                    log_effort += ln_ratio(se, ce);
                    log_rmse += ln_ratio(solution.rmse[i], clik.rmse[i]);
                    if se < ce {
                        wins += 1;
                    } else if se > ce {
                        losses += 1;
                    }
                }
                (true, true) => {}
            }
        }
        let rate = |k: usize| k as f64 / n as f64;
        let geo = |sum: f64| (clean > 0).then(|| (sum / clean as f64).exp());
        Ok(Self {
            violation_rate: rate(solution.violations()),
            violation_diff: rate(solution.violations()) - rate(clik.violations()),
            clean_count: clean,
            clean_effort_ratio: geo(log_effort),
            clean_rmse_ratio: geo(log_rmse),
            win_rate: rate(wins),
            loss_rate: rate(losses),
        })
    }
}

/// An entry's place in a task's ranking ([`Ranking`]): a shared rank `best`–`worst` when
/// intervals overlap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placed {
    /// Entry id (`plain CLIK` for the baseline's row).
    pub id: String,
    /// 1 + the entries strictly better than it.
    pub best: usize,
    /// The entries ranked − the entries strictly worse than it.
    pub worst: usize,
    /// Whether plain CLIK is strictly better than it.
    pub worse_than_clik: bool,
    /// Whether it is strictly better than plain CLIK.
    pub better_than_clik: bool,
    /// Its violation-rate difference to plain CLIK (mean over runs, 95 % interval).
    pub violation_diff: Estimate,
    /// Its clean effort ratio (IQM over runs, 95 % interval).
    pub clean_effort: Estimate,
}

/// The stability of a task's ranking over seed halves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stability {
    /// Splits of the seeds into two halves, each unordered split once
    /// ([`crate::stats::half_splits`]).
    pub splits: usize,
    /// Mean over the splits of Kendall's τ-b between the two halves' orderings (by point
    /// estimate) of the ranked entries and plain CLIK.
    pub tau: f64,
    /// Strict orderings of the ranking (pairs A ≻ B).
    pub strict: usize,
    /// Mean over the splits of the strict orderings that hold in both halves' point orderings.
    pub strict_held: f64,
}

/// One task's ranking (one run target), listed by rank range, then point estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ranking {
    /// The target (as in [`Row::scenario`]).
    pub scenario: String,
    /// Ranked entries with every run finished, and plain CLIK.
    pub placed: Vec<Placed>,
    /// Its stability over seed halves (None with fewer than 2 seeds).
    pub stability: Option<Stability>,
}

/// One entry over all tasks ([`Leaderboard::aggregate`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// Entry id.
    pub id: String,
    /// Tasks (run targets) it counts.
    pub targets: usize,
    /// IQM over task × run of the clean effort ratio to plain CLIK (plain CLIK = 1), with the
    /// 95 % interval of a bootstrap stratified by task.
    pub clean_effort: Estimate,
    /// Its violation-rate difference to plain CLIK, mean over task × run (bootstrap stratified
    /// by task).
    pub violation_diff: Estimate,
}

/// A seed for the bootstrap of one statistic of one row, from its names: the same row keeps its
/// intervals when entries are added or reordered.
fn bootstrap_seed(parts: &[&str]) -> u64 {
    let h = crate::spec::fnv1a64(parts.join("\u{1f}").as_bytes());
    u64::from_str_radix(&h, 16).unwrap_or(0) ^ BOOTSTRAP_SEED
}

/// A seed of a row whose run failed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FailedSeed {
    /// Seed.
    pub seed: u64,
    /// Why the run failed.
    pub error: String,
}

/// One entry on one run target (a task; the `paper` task once per training scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Entry id.
    pub id: String,
    /// Entry kind.
    pub kind: String,
    /// What it is.
    pub description: String,
    /// The task.
    pub task: TaskName,
    /// What it trained on: the `paper` task's training scenario, or `<task>/train`.
    pub scenario: String,
    /// Finished runs.
    pub runs: usize,
    /// Seeds without a record yet.
    pub missing_seeds: Vec<u64>,
    /// The missing seeds whose last attempt failed, with the error (`runs.jsonl`'s failure
    /// lines; absent when none failed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<FailedSeed>,
    /// Each run's solution's mean J on the held-out set (the rank).
    pub heldout_j: Option<Summary>,
    /// Median over the held-out instances of its effort / plain CLIK's.
    pub heldout_effort_ratio: Option<Summary>,
    /// Median over the held-out instances of its RMSE / plain CLIK's.
    pub heldout_rmse_ratio: Option<Summary>,
    /// Held-out instances where its effort is lower than plain CLIK's.
    pub heldout_effort_lower: Option<Summary>,
    /// … where its RMSE is lower.
    pub heldout_rmse_better: Option<Summary>,
    /// Held-out instances on which it incurred a penalty.
    pub heldout_violations: Option<Summary>,
    /// Instances of the held-out set.
    pub heldout_count: usize,
    /// Mean J of each run's solution on the training set (J on the training scenario for
    /// `paper`).
    pub train_j: Option<Summary>,
    /// Best training J seen during each run (the anytime curve's end; equals `train_j` for
    /// genome optimizers, and is a stochastic episode for RL agents on the per-step env).
    pub best_seen_j: Option<Summary>,
    /// The solution's J on the testing scenario.
    pub test_j: Option<Summary>,
    /// Its effort there.
    pub test_effort: Option<Summary>,
    /// Its RMSE there (m).
    pub test_rmse: Option<Summary>,
    /// Monte Carlo trajectories (of `monte_carlo`) where its effort is lower than plain CLIK's.
    pub mc_effort_lower: Option<Summary>,
    /// … where its RMSE is lower.
    pub mc_rmse_better: Option<Summary>,
    /// Episodes spent.
    pub episodes: Option<Summary>,
    /// Wall time of the optimization (s): not reproducible, excluded from comparisons.
    pub wall_s: Option<Summary>,
    /// Zero-shot transfer ([`Leaderboard::zero_shot`]): each run's solution's mean J on the
    /// `zero_shot` task's held-out set (None unless every run has one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_j: Option<Summary>,
    /// … its median effort ratio to plain CLIK there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_effort_ratio: Option<Summary>,
    /// … its median RMSE ratio there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_rmse_ratio: Option<Summary>,
    /// … the instances on which it incurred a penalty there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot_violations: Option<Summary>,
    /// Rank-sum test of `heldout_j` against the reference entry's.
    pub rank_sum: Option<RankSum>,
    /// Violation rate on the held-out set: mean over runs, 95 % bootstrap interval.
    pub violation_rate: Option<Estimate>,
    /// Its difference to plain CLIK's on the same instances: mean over runs, 95 % interval.
    pub violation_diff: Option<Estimate>,
    /// Clean effort ratio ([`RunScore::clean_effort_ratio`]): IQM over runs, 95 % interval.
    pub clean_effort: Option<Estimate>,
    /// Clean RMSE ratio: IQM over runs, 95 % interval.
    pub clean_rmse: Option<Estimate>,
    /// Instance win rate against plain CLIK: mean over runs, 95 % interval.
    pub win_rate: Option<Estimate>,
    /// Probability that a run's clean effort ratio is below plain CLIK's (1), with its
    /// interval.
    pub improvement_over_clik: Option<Estimate>,
    /// Probability that a run's clean effort ratio is below a run's of the reference entry.
    pub improvement_over_reference: Option<Estimate>,
    /// Median anytime curve.
    pub anytime: Vec<AnytimePoint>,
    /// Per seed.
    pub seeds: Vec<SeedResult>,
}

/// Plain CLIK on one run target's sets (measured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// The task.
    pub task: TaskName,
    /// The target (as in [`Row::scenario`]).
    pub scenario: String,
    /// Instances of the training set.
    pub train_count: usize,
    /// Instances of the held-out set.
    pub heldout_count: usize,
    /// Candidates drawn to generate the held-out set (refusals on geometric grounds only,
    /// [`gfsclik_env::task::GENERATION_RULE`]).
    pub heldout_attempts: usize,
    /// Mean J on the training set.
    pub train_j: f64,
    /// Mean J on the held-out set.
    pub heldout_j: f64,
    /// Held-out instances on which plain CLIK incurs a penalty.
    pub heldout_violations: usize,
    /// On the testing path (None on a task without it: `conveyor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test: Option<EpisodeMetrics>,
    /// The hash of the task's definition ([`crate::task::definition_hash`]): the records of
    /// the same hash were scored on these instances.
    pub task_hash: String,
    /// Plain CLIK instance by instance on the training set (in set order): once per task
    /// definition, the other side of every per-instance comparison of the board.
    pub train_instances: InstanceResults,
    /// … on the held-out set.
    pub heldout_instances: InstanceResults,
}

/// The whole board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Leaderboard {
    /// [`LEADERBOARD_SCHEMA`].
    pub schema: String,
    /// Study name.
    pub study: String,
    /// Study description.
    pub description: String,
    /// Hash of everything that determines the results ([`Study::config_hash`]).
    pub config_hash: String,
    /// Environment version of the code that made it.
    pub env_version: String,
    /// Fitness version.
    pub fitness_version: String,
    /// gfsclik version.
    pub gfsclik_version: String,
    /// Git commit of the working tree (None outside a repository).
    pub commit: Option<String>,
    /// Whether the tree had uncommitted changes outside the output directory.
    pub dirty: Option<bool>,
    /// Episodes per run.
    pub budget: u64,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Benchmark tasks.
    pub tasks: Vec<TaskName>,
    /// The `paper` task's training scenarios.
    pub scenarios: Vec<String>,
    /// The `paper` task's testing scenario.
    pub test_scenario: String,
    /// Monte Carlo trajectories per evaluation.
    pub monte_carlo: usize,
    /// Rank-sum reference entry.
    pub reference: Option<String>,
    /// Plain CLIK on every run target (measured), in study order.
    pub plain_clik: Vec<Baseline>,
    /// The study's `zero_shot` task: plain CLIK on its held-out set, on which every genome of
    /// the other tasks is also scored without retraining (None in a study without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot: Option<Baseline>,
    /// The paper's figures (reported, not measured).
    pub reported: Value,
    /// One row per entry and run target, in study order.
    pub rows: Vec<Row>,
    /// One ranking per run target, in study order ([`RANKING_RULE`]).
    pub rankings: Vec<Ranking>,
    /// Every entry over all run targets, in study order (entries with every run finished).
    pub aggregate: Vec<Aggregate>,
}

impl Leaderboard {
    /// The board without what legitimately differs between two identical studies (wall
    /// times, commit), for the determinism check.
    pub fn without_timing(&self) -> Self {
        let mut b = self.clone();
        b.commit = None;
        b.dirty = None;
        for r in &mut b.rows {
            r.wall_s = None;
        }
        b
    }
}

/// The best J within `episodes` of a run's curve (None before its first point).
fn best_within(curve: &[(u64, f64)], episodes: u64) -> Option<f64> {
    curve
        .iter()
        .take_while(|p| p.0 <= episodes)
        .last()
        .map(|p| p.1)
}

fn anytime(records: &[&RunRecord], budget: u64) -> Vec<AnytimePoint> {
    let step = (budget / CURVE_POINTS).max(1);
    let mut grid: Vec<u64> = (1..=CURVE_POINTS)
        .map(|k| k * step)
        .filter(|&e| e <= budget)
        .collect();
    if grid.last() != Some(&budget) {
        grid.push(budget);
    }
    grid.into_iter()
        .filter_map(|e| {
            let v: Vec<f64> = records
                .iter()
                .filter_map(|r| best_within(&r.curve, e))
                .collect();
            // Only once every run has a value, so the median is over the same runs throughout.
            (v.len() == records.len())
                .then(|| Summary::of(&v))
                .flatten()
                .map(|s| AnytimePoint {
                    episodes: e,
                    median: s.median,
                    q1: s.q1,
                    q3: s.q3,
                })
        })
        .collect()
}

fn summary(records: &[&RunRecord], f: impl Fn(&RunRecord) -> Option<f64>) -> Option<Summary> {
    let v: Vec<f64> = records.iter().filter_map(|r| f(r)).collect();
    if v.len() == records.len() {
        Summary::of(&v)
    } else {
        None
    }
}

fn row(
    study: &Study,
    entry: &Entry,
    target: &RunTarget,
    file: &RecordFile,
    clik: &InstanceResults,
) -> Result<Row> {
    let mut records = Vec::new();
    let mut missing = Vec::new();
    let mut failed = Vec::new();
    for &seed in &study.seeds {
        let key = study.run_key(entry, target, seed)?;
        match file.get(&key) {
            Some(r) => records.push(r),
            None => {
                missing.push(seed);
                if let Some(f) = file.failure(&key) {
                    failed.push(FailedSeed {
                        seed,
                        error: f.error.clone(),
                    });
                }
            }
        }
    }
    let mc = |f: fn(&MonteCarloWins) -> usize| {
        move |r: &RunRecord| r.evaluation.monte_carlo.as_ref().map(|m| f(m) as f64)
    };
    let held = |f: fn(&SetEvaluation) -> f64| move |r: &RunRecord| Some(f(&r.evaluation.heldout));
    // Only the study's own `zero_shot` task counts (a record may hold another from before).
    let zero =
        |f: fn(&SetEvaluation) -> f64| move |r: &RunRecord| r.zero_shot_on(study.zero_shot).map(f);
    let [_, heldout_ids] = study.instance_ids(target);
    let scores = records
        .iter()
        .map(|r| {
            RunScore::of(&r.evaluation.instances.heldout, clik).map_err(|e| {
                e.context(format!(
                    "the held-out results of run {} ({} on {target} with seed {}) do not match plain CLIK's set",
                    r.run_key, r.optimizer, r.seed
                ))
            })
        })
        .collect::<Result<Vec<RunScore>>>()?;
    let name = target.to_string();
    let seed = |what: &str| bootstrap_seed(&[&entry.id, &name, what]);
    let column = |f: fn(&RunScore) -> f64| scores.iter().map(f).collect::<Vec<f64>>();
    let clean = |f: fn(&RunScore) -> Option<f64>| scores.iter().filter_map(f).collect::<Vec<f64>>();
    let clean_effort = clean(|s| s.clean_effort_ratio);
    Ok(Row {
        id: entry.id.clone(),
        kind: entry.kind().name().to_string(),
        description: entry.describe(),
        task: target.task,
        scenario: target.to_string(),
        runs: records.len(),
        missing_seeds: missing,
        failed,
        heldout_j: summary(&records, held(|e| e.mean_fitness)),
        heldout_effort_ratio: summary(&records, held(|e| e.median_effort_ratio)),
        heldout_rmse_ratio: summary(&records, held(|e| e.median_rmse_ratio)),
        heldout_effort_lower: summary(&records, held(|e| e.effort_lower as f64)),
        heldout_rmse_better: summary(&records, held(|e| e.rmse_better as f64)),
        heldout_violations: summary(&records, held(|e| e.violations as f64)),
        heldout_count: heldout_ids.len(),
        train_j: summary(&records, |r| Some(r.evaluation.train_set.mean_fitness)),
        best_seen_j: summary(&records, |r| Some(r.best_seen())),
        test_j: summary(&records, |r| r.evaluation.test.map(|t| t.fitness)),
        test_effort: summary(&records, |r| r.evaluation.test.map(|t| t.effort)),
        test_rmse: summary(&records, |r| r.evaluation.test.map(|t| t.rmse)),
        mc_effort_lower: summary(&records, mc(|m| m.effort_lower)),
        mc_rmse_better: summary(&records, mc(|m| m.rmse_better)),
        zero_shot_j: summary(&records, zero(|e| e.mean_fitness)),
        zero_shot_effort_ratio: summary(&records, zero(|e| e.median_effort_ratio)),
        zero_shot_rmse_ratio: summary(&records, zero(|e| e.median_rmse_ratio)),
        zero_shot_violations: summary(&records, zero(|e| e.violations as f64)),
        episodes: summary(&records, |r| Some(r.episodes as f64)),
        wall_s: summary(&records, |r| Some(r.timing.wall_s)),
        rank_sum: None,
        violation_rate: mean_estimate(&column(|s| s.violation_rate), seed("violation_rate")),
        violation_diff: mean_estimate(&column(|s| s.violation_diff), seed("violation_diff")),
        clean_effort: iqm_estimate(&clean_effort, seed("clean_effort")),
        clean_rmse: iqm_estimate(&clean(|s| s.clean_rmse_ratio), seed("clean_rmse")),
        win_rate: mean_estimate(&column(|s| s.win_rate), seed("win_rate")),
        improvement_over_clik: improvement_estimate(&clean_effort, &[1.0], seed("over_clik")),
        improvement_over_reference: None,
        anytime: anytime(&records, study.budget),
        seeds: records
            .iter()
            .zip(&scores)
            .map(|(r, &score)| {
                let h = &r.evaluation.heldout;
                SeedResult {
                    seed: r.seed,
                    train_j: r.evaluation.train_set.mean_fitness,
                    heldout_j: h.mean_fitness,
                    heldout_effort_ratio: h.median_effort_ratio,
                    heldout_rmse_ratio: h.median_rmse_ratio,
                    heldout_violations: h.violations,
                    test_j: r.evaluation.test.map(|t| t.fitness),
                    mc_effort_lower: r.evaluation.monte_carlo.map(|m| m.effort_lower),
                    mc_rmse_better: r.evaluation.monte_carlo.map(|m| m.rmse_better),
                    zero_shot_j: r.zero_shot_on(study.zero_shot).map(|z| z.mean_fitness),
                    zero_shot_violations: r.zero_shot_on(study.zero_shot).map(|z| z.violations),
                    score,
                }
            })
            .collect(),
    })
}

/// Where the code that made a board came from: the git commit of the tree and whether it had
/// uncommitted changes outside the study's output (both None outside a repository). Found by
/// `report::git_provenance` (feature `report`), or given by the caller.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Provenance {
    /// Git commit.
    pub commit: Option<String>,
    /// Uncommitted changes outside the output directory.
    pub dirty: Option<bool>,
}

/// Plain CLIK on one run target's sets.
fn baseline(study: &Study, evaluator: &Evaluator<'_>, target: &RunTarget) -> Result<Baseline> {
    let [train, heldout] = evaluator.sets(target)?;
    if heldout.instances.is_empty() {
        return Err(StudyError::invalid(format!(
            "the held-out set of {target} is empty"
        )));
    }
    let test = gfsclik_env::task::test_index(&study.config, target.task)
        .and_then(|i| heldout.instances.get(i));
    Ok(Baseline {
        task: target.task,
        scenario: target.to_string(),
        train_count: train.len(),
        heldout_count: heldout.len(),
        heldout_attempts: heldout.attempts,
        train_j: train.clik_fitness(),
        heldout_j: heldout.clik_fitness(),
        heldout_violations: heldout
            .instances
            .iter()
            .filter(|i| i.clik.joint_limit_violated || i.clik.tracking_limit_exceeded)
            .count(),
        test: test.map(|t| t.clik.into()),
        task_hash: study.task_hash(target.task)?,
        train_instances: clik_instances(&train),
        heldout_instances: clik_instances(&heldout),
    })
}

/// Plain CLIK's results instance by instance on `set`.
pub fn clik_instances(set: &gfsclik_env::task::TaskSet) -> InstanceResults {
    let runs: Vec<EpisodeMetrics> = set.instances.iter().map(|i| i.clik.into()).collect();
    InstanceResults::of(&runs)
}

/// Builds the board from the records in the study's output directory.
pub fn build(
    study: &Study,
    file: &RecordFile,
    evaluator: &Evaluator<'_>,
    provenance: Provenance,
) -> Result<Leaderboard> {
    let targets = study.targets();
    let plain_clik = targets
        .iter()
        .map(|target| baseline(study, evaluator, target))
        .collect::<Result<Vec<_>>>()?;
    let rows = rows(study, file, &plain_clik)?;
    let rankings = rankings(study, &rows);
    let aggregate = aggregate(study, &rows);
    let zero_shot = study
        .zero_shot
        .map(|task| {
            baseline(
                study,
                evaluator,
                &RunTarget {
                    task,
                    scenario: None,
                },
            )
        })
        .transpose()?;
    let Provenance { commit, dirty } = provenance;
    Ok(Leaderboard {
        schema: LEADERBOARD_SCHEMA.to_string(),
        study: study.name.clone(),
        description: study.description.clone(),
        config_hash: study.config_hash(),
        env_version: gfsclik_env::ENV_VERSION.to_string(),
        fitness_version: gfsclik_env::FITNESS_VERSION.to_string(),
        gfsclik_version: crate::GFSCLIK_VERSION.to_string(),
        commit,
        dirty,
        budget: study.budget,
        seeds: study.seeds.clone(),
        tasks: study.tasks.clone(),
        scenarios: study.scenarios.iter().map(ToString::to_string).collect(),
        test_scenario: study.test_scenario.to_string(),
        monte_carlo: study.monte_carlo,
        reference: study.reference.clone(),
        plain_clik,
        zero_shot,
        reported: crate::paper::leaderboard_json(),
        rows,
        rankings,
        aggregate,
    })
}

/// The board's rows (one per entry and run target, in study order, with their rank-sum tests
/// and probabilities of improvement over the reference entry) from the records and plain CLIK's
/// per-instance results (`baselines`, one per target, in study order): the part of the board
/// the records determine.
fn rows(study: &Study, file: &RecordFile, baselines: &[Baseline]) -> Result<Vec<Row>> {
    let targets = study.targets();
    let mut rows = Vec::new();
    for entry in &study.entries {
        for target in &targets {
            let name = target.to_string();
            let Some(clik) = baselines.iter().find(|b| b.scenario == name) else {
                return Err(StudyError::invalid(format!(
                    "the board has no plain CLIK results on {name}"
                )));
            };
            rows.push(row(study, entry, target, file, &clik.heldout_instances)?);
        }
    }
    if let Some(reference) = &study.reference {
        for target in &targets {
            let name = target.to_string();
            let reference_row = rows
                .iter()
                .find(|r| &r.id == reference && r.scenario == name);
            let reference_j: Vec<f64> = reference_row
                .map(|r| r.seeds.iter().map(|s| s.heldout_j).collect())
                .unwrap_or_default();
            let reference_effort: Vec<f64> = reference_row.map(clean_efforts).unwrap_or_default();
            for r in rows
                .iter_mut()
                .filter(|r| &r.id != reference && r.scenario == name)
            {
                let x: Vec<f64> = r.seeds.iter().map(|s| s.heldout_j).collect();
                r.rank_sum = rank_sum(&x, &reference_j);
                r.improvement_over_reference = improvement_estimate(
                    &clean_efforts(r),
                    &reference_effort,
                    bootstrap_seed(&[&r.id, &name, "over_reference"]),
                );
            }
        }
    }
    Ok(rows)
}

/// The clean effort ratios of a row's runs (those with a clean instance).
fn clean_efforts(row: &Row) -> Vec<f64> {
    row.seeds
        .iter()
        .filter_map(|s| s.score.clean_effort_ratio)
        .collect()
}

/// The ranking rule of the board, stated at its top.
pub const RANKING_RULE: &str = "Feasibility first, then performance. An entry A is strictly better than B when A's 95 % interval of the violation-rate difference to plain CLIK lies wholly below B's; or, when those two intervals overlap, when A's 95 % interval of the clean effort ratio (IQM over runs) lies wholly below B's. An entry's rank is 1 + the number of entries strictly better than it; when intervals overlap it shares a range of ranks, down to the number of entries ranked − the number strictly worse (\"2–4\"). Plain CLIK is ranked as an entry (violation difference 0, clean effort ratio 1, both exact); entries strictly worse than it are marked ✗. Rows are listed by rank range (its best rank, then its worst), then by point estimate (violation difference, then clean effort ratio).";

/// What a ranking compares of one entry: (violation difference, clean effort ratio).
type Key = (Estimate, Estimate);

/// Whether `a` is strictly better than `b` under [`RANKING_RULE`].
fn better(a: &Key, b: &Key) -> bool {
    if a.0.hi < b.0.lo {
        return true;
    }
    a.0.overlaps(&b.0) && a.1.hi < b.1.lo
}

/// The point order of [`RANKING_RULE`]: violation difference, then clean effort ratio.
fn point_order(a: (f64, f64), b: (f64, f64)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
}

/// Each entry's rank range (best, worst) under [`RANKING_RULE`].
fn rank_ranges(keys: &[Key]) -> Vec<(usize, usize)> {
    let n = keys.len();
    (0..n)
        .map(|i| {
            let above = (0..n).filter(|&j| better(&keys[j], &keys[i])).count();
            let below = (0..n).filter(|&j| better(&keys[i], &keys[j])).count();
            (1 + above, n - below)
        })
        .collect()
}

/// Mid-ranks of `keys` under [`point_order`] (equal keys share their mean rank).
fn point_ranks(keys: &[(f64, f64)]) -> Vec<f64> {
    keys.iter()
        .map(|&k| {
            let below = keys.iter().filter(|&&o| point_order(o, k).is_lt()).count();
            let equal = keys.iter().filter(|&&o| point_order(o, k).is_eq()).count();
            below as f64 + (equal as f64 + 1.0) / 2.0
        })
        .collect()
}

/// Each run target's ranking, of the entries with every run finished and plain CLIK.
fn rankings(study: &Study, rows: &[Row]) -> Vec<Ranking> {
    study
        .targets()
        .iter()
        .map(|target| {
            let name = target.to_string();
            let mut ids = vec!["plain CLIK".to_string()];
            let mut keys: Vec<Key> = vec![(Estimate::exact(0.0), Estimate::exact(1.0))];
            // Per entry, each seed's (violation difference, clean effort ratio), in seed order.
            let mut per_seed: Vec<Vec<(f64, Option<f64>)>> = vec![Vec::new()];
            for r in rows.iter().filter(|r| r.scenario == name) {
                if !r.missing_seeds.is_empty() {
                    continue;
                }
                let (Some(v), Some(e)) = (r.violation_diff, r.clean_effort) else {
                    continue;
                };
                ids.push(r.id.clone());
                keys.push((v, e));
                per_seed.push(
                    r.seeds
                        .iter()
                        .map(|s| (s.score.violation_diff, s.score.clean_effort_ratio))
                        .collect(),
                );
            }
            let mut placed: Vec<Placed> = rank_ranges(&keys)
                .into_iter()
                .enumerate()
                .map(|(i, (best, worst))| Placed {
                    id: ids[i].clone(),
                    best,
                    worst,
                    worse_than_clik: i > 0 && better(&keys[0], &keys[i]),
                    better_than_clik: i > 0 && better(&keys[i], &keys[0]),
                    violation_diff: keys[i].0,
                    clean_effort: keys[i].1,
                })
                .collect();
            let stability = stability(&keys, &per_seed, study.seeds.len());
            placed.sort_by(|a, b| {
                (a.best, a.worst).cmp(&(b.best, b.worst)).then_with(|| {
                    point_order(
                        (a.violation_diff.value, a.clean_effort.value),
                        (b.violation_diff.value, b.clean_effort.value),
                    )
                })
            });
            Ranking {
                scenario: name,
                placed,
                stability,
            }
        })
        .collect()
}

/// The split-half stability of a ranking: for every split of the seeds into halves, each
/// half's point order of the entries (plain CLIK first, constant), Kendall's τ-b between the
/// two, and the strict orderings of the full ranking that both halves keep.
fn stability(
    keys: &[Key],
    per_seed: &[Vec<(f64, Option<f64>)>],
    seeds: usize,
) -> Option<Stability> {
    let splits = half_splits(seeds);
    if splits.is_empty() || keys.len() < 2 {
        return None;
    }
    let n = keys.len();
    let strict: Vec<(usize, usize)> = (0..n)
        .flat_map(|a| (0..n).map(move |b| (a, b)))
        .filter(|&(a, b)| a != b && better(&keys[a], &keys[b]))
        .collect();
    let half_keys = |half: &dyn Fn(usize) -> bool| -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                if i == 0 {
                    return (0.0, 1.0);
                }
                let seeds: Vec<&(f64, Option<f64>)> = per_seed[i]
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| half(*k))
                    .map(|(_, s)| s)
                    .collect();
                let v: Vec<f64> = seeds.iter().map(|s| s.0).collect();
                let e: Vec<f64> = seeds.iter().filter_map(|s| s.1).collect();
                (
                    mean(&v).unwrap_or(f64::INFINITY),
                    iqm(&e).unwrap_or(f64::INFINITY),
                )
            })
            .collect()
    };
    let (mut tau_sum, mut taus, mut held_sum) = (0.0, 0usize, 0usize);
    for split in &splits {
        let a = half_keys(&|k| split.contains(&k));
        let b = half_keys(&|k| !split.contains(&k));
        if let Some(t) = kendall_tau(&point_ranks(&a), &point_ranks(&b)) {
            tau_sum += t;
            taus += 1;
        }
        held_sum += strict
            .iter()
            .filter(|&&(x, y)| point_order(a[x], a[y]).is_lt() && point_order(b[x], b[y]).is_lt())
            .count();
    }
    Some(Stability {
        splits: splits.len(),
        tau: if taus > 0 {
            tau_sum / taus as f64
        } else {
            f64::NAN
        },
        strict: strict.len(),
        strict_held: held_sum as f64 / splits.len() as f64,
    })
}

/// Every entry over all run targets: the IQM over task × run of its clean effort ratio, and the
/// mean of its violation-rate difference, each with the interval of a bootstrap stratified by
/// task (entries with every run of every target finished).
fn aggregate(study: &Study, rows: &[Row]) -> Vec<Aggregate> {
    study
        .entries
        .iter()
        .filter_map(|entry| {
            let mine: Vec<&Row> = rows.iter().filter(|r| r.id == entry.id).collect();
            if mine.is_empty() || mine.iter().any(|r| !r.missing_seeds.is_empty()) {
                return None;
            }
            let effort: Vec<Vec<f64>> = mine.iter().map(|r| clean_efforts(r)).collect();
            let viol: Vec<Vec<f64>> = mine
                .iter()
                .map(|r| r.seeds.iter().map(|s| s.score.violation_diff).collect())
                .collect();
            let pooled =
                |f: fn(&[f64]) -> Option<f64>| move |strata: &[Vec<f64>]| f(&strata.concat());
            // Targets without a clean instance in any run count no effort stratum.
            let e_slices: Vec<&[f64]> = effort
                .iter()
                .filter(|s| !s.is_empty())
                .map(Vec::as_slice)
                .collect();
            let v_slices: Vec<&[f64]> = viol.iter().map(Vec::as_slice).collect();
            Some(Aggregate {
                id: entry.id.clone(),
                targets: mine.len(),
                clean_effort: stratified_bootstrap(
                    &e_slices,
                    pooled(iqm),
                    BOOTSTRAP_REPS,
                    bootstrap_seed(&[&entry.id, "all", "clean_effort"]),
                )?,
                violation_diff: stratified_bootstrap(
                    &v_slices,
                    pooled(mean),
                    BOOTSTRAP_REPS,
                    bootstrap_seed(&[&entry.id, "all", "violation_diff"]),
                )?,
            })
        })
        .collect()
}

/// File names inside the output directory.
pub const JSON_NAME: &str = "leaderboard.json";
/// The Markdown board.
pub const MD_NAME: &str = "LEADERBOARD.md";

/// The command that regenerates a study's board (it runs every kind of entry).
pub fn regenerate_command(study: &Study) -> String {
    format!("python -m gfsclik.bench --config {}", study.path.display())
}

/// Reads the board in `dir`.
pub fn read(dir: &Path) -> Result<Leaderboard> {
    let path = dir.join(JSON_NAME);
    let text = crate::files::read_capped(&path, "leaderboard", crate::files::MAX_RECORDS_BYTES)?;
    let not_a_board = |e: serde_json::Error| {
        StudyError::from(e).context(format!("`{}` is not a leaderboard", path.display()))
    };
    // The schema first, so that a board of another layout is named by its schema.
    let value: Value = serde_json::from_str(&text).map_err(not_a_board)?;
    let schema = value.get("schema").and_then(Value::as_str).unwrap_or("");
    if schema != LEADERBOARD_SCHEMA {
        return Err(StudyError::invalid(format!(
            "`{}` has schema {schema:?}: expected {LEADERBOARD_SCHEMA:?} (a board of another gfsclik version: regenerate it)",
            path.display(),
        )));
    }
    serde_json::from_value(value).map_err(not_a_board)
}

/// Fails unless the board in the study's output directory was made by this code (env and
/// fitness versions) from this study file (config hash) and from the records beside it: the
/// records are the source of truth, so `runs.jsonl` must exist, every line of it must be a
/// valid record, one per run key, each as the plan gives it (an error naming the line,
/// [`Study::open_records`]), every planned run must have its record, and the board's rows must
/// be those the records give.
pub fn check(study: &Study) -> Result<String> {
    let board = read(&study.out)?;
    let mut problems = Vec::new();
    let mut cmp = |what: &str, recorded: &str, now: &str| {
        if recorded != now {
            problems.push(format!(
                "{what}: the board records {recorded:?}, the code and study give {now:?}"
            ));
        }
    };
    cmp("env version", &board.env_version, gfsclik_env::ENV_VERSION);
    cmp(
        "fitness version",
        &board.fitness_version,
        gfsclik_env::FITNESS_VERSION,
    );
    cmp("config hash", &board.config_hash, &study.config_hash());
    let incomplete: Vec<String> = board
        .rows
        .iter()
        .filter(|r| !r.missing_seeds.is_empty())
        .map(|r| format!("{} ({} seeds missing)", r.id, r.missing_seeds.len()))
        .collect();
    if !incomplete.is_empty() {
        problems.push(format!("incomplete rows: {}", incomplete.join(", ")));
    }
    let records_path = study.out.join(RecordFile::NAME);
    let mut foreign = 0;
    if records_path.symlink_metadata().is_err() {
        problems.push(format!(
            "`{}` is missing: the board cannot be checked against its records",
            records_path.display()
        ));
    } else {
        let file = study.open_records().map_err(|e| {
            e.context(format!(
                "cannot check the leaderboard in `{}` against its records",
                study.out.display()
            ))
        })?;
        let plan = study.plan()?;
        let missing: Vec<&crate::PlannedRun> = plan
            .iter()
            .filter(|p| file.get(&p.run_key).is_none())
            .collect();
        if let Some(first) = missing.first() {
            problems.push(format!(
                "{} of the {} planned runs have no record in `{}` (the first: {} on {} with seed {})",
                missing.len(),
                plan.len(),
                records_path.display(),
                first.optimizer,
                first.scenario,
                first.seed
            ));
        } else {
            for b in &board.plain_clik {
                let now = study.task_hash(b.task)?;
                if b.task_hash != now {
                    problems.push(format!(
                        "plain CLIK's results on {} are of task hash {}: the study gives {now}",
                        b.scenario, b.task_hash
                    ));
                }
            }
            let given = serde_json::to_value(rows(study, &file, &board.plain_clik)?)?;
            let shown = serde_json::to_value(&board.rows)?;
            if given != shown {
                let differing = match (given.as_array(), shown.as_array()) {
                    (Some(a), Some(b)) if a.len() == b.len() => a
                        .iter()
                        .zip(b)
                        .find(|(x, y)| x != y)
                        .map_or_else(String::new, |(x, _)| {
                            format!(" (the first: `{}` on `{}`)", x["id"], x["scenario"])
                        }),
                    _ => format!(
                        " ({} rows for {})",
                        shown.as_array().map_or(0, Vec::len),
                        given.as_array().map_or(0, Vec::len)
                    ),
                };
                problems.push(format!(
                    "the board's rows are not those its records give{differing}: re-render it with `gfsclik bench --config {} --report-only`",
                    study.path.display()
                ));
            }
        }
        foreign = crate::foreign_records(study, &file)?;
    }
    if !problems.is_empty() {
        return Err(StudyError::Stale {
            out: study.out.clone(),
            problems,
            regenerate: regenerate_command(study),
        });
    }
    let mut text = format!(
        "leaderboard `{}` is current: env version {}, fitness version {}, config hash {}; every planned run's record checked in `{}`\n",
        study.out.join(JSON_NAME).display(),
        board.env_version,
        board.fitness_version,
        board.config_hash,
        records_path.display()
    );
    if foreign > 0 {
        text.push_str(&format!(
            "note: {foreign} record(s) in `{}` belong to no run of this study (an older study file?): kept, not on the board\n",
            records_path.display()
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp)]
    use super::*;

    fn results(effort: &[f64], limits: &str) -> InstanceResults {
        InstanceResults {
            effort: effort.to_vec(),
            rmse: effort.iter().map(|e| e / 100.0).collect(),
            limits: limits.into(),
        }
    }

    #[test]
    fn a_run_is_scored_for_feasibility_and_performance_apart() {
        let clik = results(&[10.0, 10.0, 10.0, 10.0, 10.0], "..j.t");
        // Instance 0: lower effort (a win); 1: it breaks a limit plain CLIK keeps (a loss);
        // 2: it keeps the limit plain CLIK breaks (a win); 3: higher effort (a loss); 4: both
        // break one (neither).
        let sol = results(&[8.0, 5.0, 12.0, 12.5, 1.0], ".j..b");
        let s = RunScore::of(&sol, &clik).unwrap();
        assert_eq!(s.violation_rate, 0.4);
        assert!((s.violation_diff - 0.0).abs() < 1e-15);
        assert_eq!(s.clean_count, 2);
        let geo = (0.8f64 * 1.25).sqrt();
        assert!((s.clean_effort_ratio.unwrap() - geo).abs() < 1e-15);
        assert!((s.clean_rmse_ratio.unwrap() - geo).abs() < 1e-12);
        assert_eq!((s.win_rate, s.loss_rate), (0.4, 0.4));
        // No clean instance: no performance ratio, the feasibility still scored.
        let s = RunScore::of(&results(&[1.0], "j"), &results(&[2.0], ".")).unwrap();
        assert_eq!((s.clean_effort_ratio, s.violation_diff), (None, 1.0));
        let e = RunScore::of(&results(&[1.0], "."), &clik).unwrap_err();
        assert!(e
            .to_string()
            .contains("1 instance results against plain CLIK's 5"));
    }

    #[test]
    fn overlapping_intervals_share_ranks_and_feasibility_comes_first() {
        let e = |value: f64, lo: f64, hi: f64| Estimate { value, lo, hi };
        let keys: Vec<Key> = vec![
            // plain CLIK
            (Estimate::exact(0.0), Estimate::exact(1.0)),
            // fewer violations, whatever its effort: strictly better than every other
            (e(-0.2, -0.3, -0.1), e(1.2, 1.1, 1.3)),
            // same feasibility as plain CLIK, effort wholly below 1: better than plain CLIK
            (e(0.0, -0.05, 0.05), e(0.9, 0.85, 0.95)),
            // overlaps the previous on both: shares its ranks; overlaps plain CLIK's effort
            (e(0.01, -0.04, 0.06), e(0.96, 0.9, 1.01)),
            // more violations: strictly worse than all but none
            (e(0.3, 0.2, 0.4), e(0.5, 0.4, 0.6)),
        ];
        assert!(better(&keys[1], &keys[2]) && better(&keys[2], &keys[0]));
        assert!(!better(&keys[3], &keys[2]) && !better(&keys[2], &keys[3]));
        assert!(better(&keys[0], &keys[4]) && !better(&keys[4], &keys[1]));
        assert_eq!(
            rank_ranges(&keys),
            vec![(3, 4), (1, 1), (2, 3), (2, 4), (5, 5)]
        );
        // Point ranks: violation difference first, equal keys share their mid-rank.
        let pts = [(0.0, 1.0), (0.0, 0.9), (-0.1, 2.0), (0.0, 1.0)];
        assert_eq!(point_ranks(&pts), vec![3.5, 2.0, 1.0, 3.5]);
    }
}
