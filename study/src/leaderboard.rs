//! The leaderboard of a study: one section per task, every entry's runs summarised over seeds
//! (median and quartiles of the solution's held-out mean J — what the board ranks on —, its
//! training J, its held-out effort and RMSE ratios to plain CLIK, its wins and violations there,
//! its testing J, the `paper` task's Monte Carlo wins, the anytime curve, wall time, a rank-sum
//! test of held-out J against the reference entry), beside plain CLIK (measured) and the paper's
//! GFS (reported, not measured): the data of the board.
//! Its Markdown, its figure and writing the files together are in `report` (feature `report`).

use crate::error::{Result, StudyError};
use crate::execute::Evaluator;
use crate::record::{EpisodeMetrics, MonteCarloWins, RecordFile, RunRecord};
use crate::spec::{Entry, RunTarget, Study};
use crate::stats::{rank_sum, RankSum, Summary};
use crate::task::SetEvaluation;
use gfsclik_env::task::TaskName;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

/// The `schema` of `leaderboard.json`.
pub const LEADERBOARD_SCHEMA: &str = "gfsclik.leaderboard/2";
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
    /// Candidates drawn to generate the held-out set (rejection: plain CLIK keeps every limit
    /// on a generated instance).
    pub heldout_attempts: usize,
    /// Mean J on the training set.
    pub train_j: f64,
    /// Mean J on the held-out set.
    pub heldout_j: f64,
    /// Held-out instances on which plain CLIK incurs a penalty (0 on generated sets).
    pub heldout_violations: usize,
    /// On the testing path (None on a task without it: `conveyor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test: Option<EpisodeMetrics>,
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

fn row(study: &Study, entry: &Entry, target: &RunTarget, file: &RecordFile) -> Result<Row> {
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
        anytime: anytime(&records, study.budget),
        seeds: records
            .iter()
            .map(|r| {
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
    })
}

/// Builds the board from the records in the study's output directory.
pub fn build(
    study: &Study,
    file: &RecordFile,
    evaluator: &Evaluator<'_>,
    provenance: Provenance,
) -> Result<Leaderboard> {
    let targets = study.targets();
    let rows = rows(study, file)?;
    let plain_clik = targets
        .iter()
        .map(|target| baseline(study, evaluator, target))
        .collect::<Result<Vec<_>>>()?;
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
    })
}

/// The board's rows (one per entry and run target, in study order, with their rank-sum tests)
/// from the records: the part of the board the records determine.
fn rows(study: &Study, file: &RecordFile) -> Result<Vec<Row>> {
    let targets = study.targets();
    let mut rows = Vec::new();
    for entry in &study.entries {
        for target in &targets {
            rows.push(row(study, entry, target, file)?);
        }
    }
    if let Some(reference) = &study.reference {
        for target in &targets {
            let name = target.to_string();
            let reference_j: Vec<f64> = rows
                .iter()
                .find(|r| &r.id == reference && r.scenario == name)
                .map(|r| r.seeds.iter().map(|s| s.heldout_j).collect())
                .unwrap_or_default();
            for r in rows
                .iter_mut()
                .filter(|r| &r.id != reference && r.scenario == name)
            {
                let x: Vec<f64> = r.seeds.iter().map(|s| s.heldout_j).collect();
                r.rank_sum = rank_sum(&x, &reference_j);
            }
        }
    }
    Ok(rows)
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
    let board: Leaderboard = serde_json::from_str(&text).map_err(|e| {
        StudyError::from(e).context(format!("`{}` is not a leaderboard", path.display()))
    })?;
    if board.schema != LEADERBOARD_SCHEMA {
        return Err(StudyError::invalid(format!(
            "`{}` has schema {:?}: expected {LEADERBOARD_SCHEMA:?}",
            path.display(),
            board.schema
        )));
    }
    Ok(board)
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
            let given = serde_json::to_value(rows(study, &file)?)?;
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
