//! The leaderboard of a study: every entry's runs summarised over seeds (median and quartiles
//! of the solution's training J, its testing J, effort and RMSE, its Monte Carlo wins against
//! plain CLIK, the anytime curve, wall time, a rank-sum test against the reference entry), beside
//! plain CLIK (measured) and the paper's GFS (reported, not measured): the data of the board.
//! Its Markdown, its figure and writing the files together are in `report` (feature `report`).

use crate::error::{Result, StudyError};
use crate::execute::Evaluator;
use crate::record::{EpisodeMetrics, MonteCarloWins, RecordFile, RunRecord};
use crate::spec::{Entry, Study};
use crate::stats::{rank_sum, RankSum, Summary};
use gfsclik_env::scenario::ScenarioId;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

/// The `schema` of `leaderboard.json`.
pub const LEADERBOARD_SCHEMA: &str = "gfsclik.leaderboard/1";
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
    /// The solution's training J.
    pub train_j: f64,
    /// Its testing J.
    pub test_j: f64,
    /// Monte Carlo trajectories with lower effort than plain CLIK.
    pub mc_effort_lower: Option<usize>,
    /// … with lower RMSE.
    pub mc_rmse_better: Option<usize>,
}

/// One entry on one training scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Entry id.
    pub id: String,
    /// Entry kind.
    pub kind: String,
    /// What it is.
    pub description: String,
    /// Training scenario.
    pub scenario: String,
    /// Finished runs.
    pub runs: usize,
    /// Seeds without a record yet.
    pub missing_seeds: Vec<u64>,
    /// J of each run's solution on the training scenario.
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
    /// Rank-sum test of `train_j` against the reference entry's.
    pub rank_sum: Option<RankSum>,
    /// Median anytime curve.
    pub anytime: Vec<AnytimePoint>,
    /// Per seed.
    pub seeds: Vec<SeedResult>,
}

/// Plain CLIK on the study's scenarios (measured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// On each training scenario: (scenario, metrics).
    pub train: Vec<(String, EpisodeMetrics)>,
    /// On the testing scenario.
    pub test: EpisodeMetrics,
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
    /// Training scenarios.
    pub scenarios: Vec<String>,
    /// Testing scenario.
    pub test_scenario: String,
    /// Monte Carlo trajectories per evaluation.
    pub monte_carlo: usize,
    /// Rank-sum reference entry.
    pub reference: Option<String>,
    /// Plain CLIK (measured).
    pub plain_clik: Baseline,
    /// The paper's figures (reported, not measured).
    pub reported: Value,
    /// One row per entry and training scenario, in study order.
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

fn row(study: &Study, entry: &Entry, scenario: &ScenarioId, file: &RecordFile) -> Row {
    let mut records = Vec::new();
    let mut missing = Vec::new();
    for &seed in &study.seeds {
        match file.get(&study.run_key(entry, scenario, seed)) {
            Some(r) => records.push(r),
            None => missing.push(seed),
        }
    }
    let mc = |f: fn(&MonteCarloWins) -> usize| {
        move |r: &RunRecord| r.evaluation.monte_carlo.as_ref().map(|m| f(m) as f64)
    };
    Row {
        id: entry.id.clone(),
        kind: entry.kind().name().to_string(),
        description: entry.describe(),
        scenario: scenario.to_string(),
        runs: records.len(),
        missing_seeds: missing,
        train_j: summary(&records, |r| Some(r.evaluation.train.fitness)),
        best_seen_j: summary(&records, |r| Some(r.best_seen())),
        test_j: summary(&records, |r| Some(r.evaluation.test.fitness)),
        test_effort: summary(&records, |r| Some(r.evaluation.test.effort)),
        test_rmse: summary(&records, |r| Some(r.evaluation.test.rmse)),
        mc_effort_lower: summary(&records, mc(|m| m.effort_lower)),
        mc_rmse_better: summary(&records, mc(|m| m.rmse_better)),
        episodes: summary(&records, |r| Some(r.episodes as f64)),
        wall_s: summary(&records, |r| Some(r.timing.wall_s)),
        rank_sum: None,
        anytime: anytime(&records, study.budget),
        seeds: records
            .iter()
            .map(|r| SeedResult {
                seed: r.seed,
                train_j: r.evaluation.train.fitness,
                test_j: r.evaluation.test.fitness,
                mc_effort_lower: r.evaluation.monte_carlo.map(|m| m.effort_lower),
                mc_rmse_better: r.evaluation.monte_carlo.map(|m| m.rmse_better),
            })
            .collect(),
    }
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

/// Builds the board from the records in the study's output directory.
pub fn build(
    study: &Study,
    file: &RecordFile,
    evaluator: &Evaluator<'_>,
    provenance: Provenance,
) -> Result<Leaderboard> {
    let mut rows = Vec::new();
    for entry in &study.entries {
        for scenario in &study.scenarios {
            rows.push(row(study, entry, scenario, file));
        }
    }
    if let Some(reference) = &study.reference {
        for scenario in &study.scenarios {
            let name = scenario.to_string();
            let reference_j: Vec<f64> = rows
                .iter()
                .find(|r| &r.id == reference && r.scenario == name)
                .map(|r| r.seeds.iter().map(|s| s.train_j).collect())
                .unwrap_or_default();
            for r in rows
                .iter_mut()
                .filter(|r| &r.id != reference && r.scenario == name)
            {
                let x: Vec<f64> = r.seeds.iter().map(|s| s.train_j).collect();
                r.rank_sum = rank_sum(&x, &reference_j);
            }
        }
    }
    let train = study
        .scenarios
        .iter()
        .map(|s| Ok((s.to_string(), evaluator.clik(s)?)))
        .collect::<Result<Vec<_>>>()?;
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
        scenarios: study.scenarios.iter().map(ToString::to_string).collect(),
        test_scenario: study.test_scenario.to_string(),
        monte_carlo: study.monte_carlo,
        reference: study.reference.clone(),
        plain_clik: Baseline {
            train,
            test: evaluator.clik(&study.test_scenario)?,
        },
        reported: crate::paper::leaderboard_json(),
        rows,
    })
}

/// File names inside the output directory.
pub const JSON_NAME: &str = "leaderboard.json";
/// The Markdown board.
pub const MD_NAME: &str = "LEADERBOARD.md";
/// The figure.
pub const SVG_NAME: &str = "convergence.svg";
/// The figure as a bitmap.
pub const PNG_NAME: &str = "convergence.png";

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
/// fitness versions) from this study file (config hash), with every planned run recorded.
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
    if !problems.is_empty() {
        return Err(StudyError::Stale {
            out: study.out.clone(),
            problems,
            regenerate: regenerate_command(study),
        });
    }
    Ok(format!(
        "leaderboard `{}` is current: env version {}, fitness version {}, config hash {}\n",
        study.out.join(JSON_NAME).display(),
        board.env_version,
        board.fitness_version,
        board.config_hash
    ))
}
