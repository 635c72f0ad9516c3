//! The leaderboard of a study: every entry's runs summarised over seeds (median and quartiles
//! of the solution's training J, its testing J, effort and RMSE, its Monte Carlo wins against
//! plain CLIK, the anytime curve, wall time, a rank-sum test against the reference entry), beside
//! plain CLIK (measured) and the paper's GFS (reported, not measured). Written as
//! `leaderboard.json`, `LEADERBOARD.md` and `convergence.svg` (and `.png`), together and
//! atomically.

use super::execute::Evaluator;
use super::record::{EpisodeMetrics, RecordFile, RunRecord};
use super::spec::{Entry, Study};
use super::stats::{rank_sum, RankSum, Summary};
use crate::commands::reproduce::{
    PAPER_MC_COUNT, PAPER_MC_EFFORT_LOWER, PAPER_MC_RMSE_BETTER, PAPER_TEST_CLIK, PAPER_TEST_GFS,
    PAPER_TRAIN_CLIK, PAPER_TRAIN_GFS,
};
use crate::files;
use crate::plot::{render_convergence, ConvergencePlotInput, PlotFormat};
use crate::report::num;
use anyhow::{bail, Context, Result};
use gfsclik_env::scenario::ScenarioId;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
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

/// The paper's reported GFS figures (Section 4; J equals the effort there, no penalties).
fn reported() -> Value {
    json!({
        "source": "reported in the paper (Section 4, Fig. 3-7), not measured",
        "training": {"effort": PAPER_TRAIN_GFS.effort, "rmse_m": PAPER_TRAIN_GFS.rmse_m, "joint_limit": PAPER_TRAIN_GFS.joint_limit},
        "testing": {"effort": PAPER_TEST_GFS.effort, "rmse_m": PAPER_TEST_GFS.rmse_m, "joint_limit": PAPER_TEST_GFS.joint_limit},
        "plain_clik": {
            "training": {"effort": PAPER_TRAIN_CLIK.effort, "rmse_m": PAPER_TRAIN_CLIK.rmse_m},
            "testing": {"effort": PAPER_TEST_CLIK.effort, "rmse_m": PAPER_TEST_CLIK.rmse_m, "joint_limit": PAPER_TEST_CLIK.joint_limit},
        },
        "monte_carlo": {"count": PAPER_MC_COUNT, "effort_lower": PAPER_MC_EFFORT_LOWER, "rmse_better": PAPER_MC_RMSE_BETTER},
    })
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
    let mc = |f: fn(&super::record::MonteCarloWins) -> usize| {
        move |r: &RunRecord| r.evaluation.monte_carlo.as_ref().map(|m| f(m) as f64)
    };
    Row {
        id: entry.id.clone(),
        kind: entry.kind.name().to_string(),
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

/// Git commit and dirtiness of the tree holding `dir` (None outside a repository). Changes
/// inside `out` (the study's own output) do not count as dirty.
fn git_state(dir: &Path, out: &Path) -> (Option<String>, Option<bool>) {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(commit) = git(&["rev-parse", "HEAD"]) else {
        return (None, None);
    };
    let out_abs = std::fs::canonicalize(out).ok();
    let top = git(&["rev-parse", "--show-toplevel"]).map(std::path::PathBuf::from);
    let dirty = git(&["status", "--porcelain"]).map(|s| {
        s.lines().any(|line| {
            let path = line.get(3..).unwrap_or("").trim_matches('"');
            match (&top, &out_abs) {
                (Some(top), Some(out)) => !top.join(path).starts_with(out),
                _ => true,
            }
        })
    });
    (Some(commit), dirty)
}

/// Builds the board from the records in the study's output directory.
pub fn build(study: &Study, file: &RecordFile, evaluator: &Evaluator<'_>) -> Result<Leaderboard> {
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
    let (commit, dirty) = git_state(&files::parent_dir(&study.path), &study.out);
    Ok(Leaderboard {
        schema: LEADERBOARD_SCHEMA.to_string(),
        study: study.name.clone(),
        description: study.description.clone(),
        config_hash: study.config_hash(),
        env_version: gfsclik_env::ENV_VERSION.to_string(),
        fitness_version: gfsclik_env::FITNESS_VERSION.to_string(),
        gfsclik_version: env!("CARGO_PKG_VERSION").to_string(),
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
        reported: reported(),
        rows,
    })
}

fn med(s: &Option<Summary>) -> String {
    s.map_or("–".into(), |s| num(s.median))
}

fn med_iqr(s: &Option<Summary>) -> String {
    s.map_or("–".into(), |s| {
        format!("{} [{} – {}]", num(s.median), num(s.q1), num(s.q3))
    })
}

fn wins(s: &Option<Summary>, count: usize) -> String {
    s.map_or("–".into(), |s| {
        format!("{}/{count} [{}–{}]", num(s.median), num(s.min), num(s.max))
    })
}

/// `LEADERBOARD.md`.
pub fn markdown(board: &Leaderboard, regenerate: &str) -> String {
    let mut md = String::new();
    let n_seeds = board.seeds.len();
    md.push_str(&format!("# Leaderboard: `{}`\n\n", board.study));
    if !board.description.is_empty() {
        md.push_str(&format!("{}\n\n", board.description));
    }
    md.push_str(&format!(
        "Every optimizer gets the same fitness (J of eq. 15), the same budget of **{} closed-loop episodes** per run and the same {n_seeds} seeds; each run's solution is then tested on `{}` and compared with plain CLIK on {} Monte Carlo trajectories. Medians over seeds, with the interquartile range in brackets; the rank-sum p-value tests the solution's training J against `{}`. Generated by `{regenerate}`; do not edit by hand.\n\n",
        board.budget,
        board.test_scenario,
        board.monte_carlo,
        board.reference.as_deref().unwrap_or("–"),
    ));
    md.push_str(&format!(
        "| provenance | |\n|---|---|\n| env version | {} |\n| fitness version | {} |\n| config hash | `{}` |\n| commit | {} |\n| gfsclik | {} |\n\n",
        board.env_version,
        board.fitness_version,
        board.config_hash,
        match (&board.commit, board.dirty) {
            (Some(c), Some(true)) => format!("`{c}` (with uncommitted changes)"),
            (Some(c), _) => format!("`{c}`"),
            (None, _) => "unknown".into(),
        },
        board.gfsclik_version
    ));
    for (scenario, clik_train) in &board.plain_clik.train {
        md.push_str(&format!("## Trained on `{scenario}`\n\n"));
        md.push_str("| rank | optimizer | runs | train J | test J | test effort | test RMSE (m) | MC effort lower | MC RMSE better | wall (s) | p vs reference |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
        let clik_test = &board.plain_clik.test;
        md.push_str(&format!(
            "| – | plain CLIK (hand-tuned gains, measured) | – | {} | {} | {} | {} | – | – | – | – |\n",
            num(clik_train.fitness),
            num(clik_test.fitness),
            num(clik_test.effort),
            num(clik_test.rmse)
        ));
        if scenario == "train" && board.test_scenario == "test" {
            md.push_str(&format!(
                "| – | *paper's GFS (GA), reported, not measured* | 1 | *{}* | *{}* | *{}* | *{}* | *{}/{}* | *{}/{}* | – | – |\n",
                num(PAPER_TRAIN_GFS.effort),
                num(PAPER_TEST_GFS.effort),
                num(PAPER_TEST_GFS.effort),
                num(PAPER_TEST_GFS.rmse_m),
                PAPER_MC_EFFORT_LOWER,
                PAPER_MC_COUNT,
                PAPER_MC_RMSE_BETTER,
                PAPER_MC_COUNT
            ));
        }
        let mut rows: Vec<&Row> = board
            .rows
            .iter()
            .filter(|r| &r.scenario == scenario)
            .collect();
        rows.sort_by(|a, b| {
            let key = |r: &Row| r.train_j.map_or(f64::INFINITY, |s| s.median);
            key(a).total_cmp(&key(b))
        });
        for (i, r) in rows.iter().enumerate() {
            let runs = if r.missing_seeds.is_empty() {
                r.runs.to_string()
            } else {
                format!("{}/{}", r.runs, r.runs + r.missing_seeds.len())
            };
            let p = match (
                &r.rank_sum,
                board.reference.as_deref() == Some(r.id.as_str()),
            ) {
                (_, true) => "reference".to_string(),
                (Some(t), _) => format!("{:.3}", t.p_value),
                (None, _) => "–".into(),
            };
            md.push_str(&format!(
                "| {} | **{}**: {} | {runs} | {} | {} | {} | {} | {} | {} | {} | {p} |\n",
                if r.runs > 0 {
                    (i + 1).to_string()
                } else {
                    "–".into()
                },
                r.id,
                r.description,
                med_iqr(&r.train_j),
                med_iqr(&r.test_j),
                med(&r.test_effort),
                med(&r.test_rmse),
                wins(&r.mc_effort_lower, board.monte_carlo),
                wins(&r.mc_rmse_better, board.monte_carlo),
                med(&r.wall_s),
            ));
        }
        md.push('\n');
    }
    md.push_str("![Median best J against episodes](convergence.svg)\n\n");
    md.push_str("Columns: *train J* is the J of each run's solution on the training scenario (for an RL agent on the per-step env, its final deterministic policy; for everything else the best genome found). *MC effort lower* and *MC RMSE better* count the Monte Carlo trajectories on which the solution beats plain CLIK, as median [min–max] over seeds. *wall* is the optimization's wall time on the machine that made the board (not comparable across machines). `leaderboard.json` has every number, the quartiles, the anytime curves and each seed's results; `runs.jsonl` has every run's record with its best genome.\n\n");
    let missing: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| !r.missing_seeds.is_empty())
        .collect();
    if !missing.is_empty() {
        md.push_str("**Incomplete:** ");
        let parts: Vec<String> = missing
            .iter()
            .map(|r| {
                format!(
                    "`{}` on `{}` lacks {} of {} seeds",
                    r.id,
                    r.scenario,
                    r.missing_seeds.len(),
                    n_seeds
                )
            })
            .collect();
        md.push_str(&parts.join("; "));
        md.push_str(" (a `plugin` entry runs with `gfsclik bench`; `sb3` and `python` entries with `python -m gfsclik.bench`).\n");
    }
    md
}

/// The convergence figure in `format`: the median anytime curve of every entry with runs.
pub fn convergence_figure(board: &Leaderboard, format: PlotFormat) -> Result<Option<Vec<u8>>> {
    let labels: Vec<String> = board
        .rows
        .iter()
        .map(|r| {
            if board.scenarios.len() > 1 {
                format!("{} ({})", r.id, r.scenario)
            } else {
                r.id.clone()
            }
        })
        .collect();
    let points: Vec<Vec<(u64, f64)>> = board
        .rows
        .iter()
        .map(|r| r.anytime.iter().map(|p| (p.episodes, p.median)).collect())
        .collect();
    let curves: Vec<(&str, &[(u64, f64)])> = labels
        .iter()
        .zip(&points)
        .filter(|(_, p)| !p.is_empty())
        .map(|(l, p)| (l.as_str(), p.as_slice()))
        .collect();
    if curves.is_empty() {
        return Ok(None);
    }
    let title = format!(
        "median best J so far over {} seeds, {} episodes per run",
        board.seeds.len(),
        board.budget
    );
    let baseline = board
        .plain_clik
        .train
        .first()
        .map(|(_, m)| ("plain CLIK", m.fitness));
    render_convergence(
        format,
        &ConvergencePlotInput {
            curves: &curves,
            baseline,
            title: Some(&title),
        },
    )
    .map(Some)
}

/// File names inside the output directory.
pub const JSON_NAME: &str = "leaderboard.json";
/// The Markdown board.
pub const MD_NAME: &str = "LEADERBOARD.md";
/// The figure.
pub const SVG_NAME: &str = "convergence.svg";
/// The figure as a bitmap.
pub const PNG_NAME: &str = "convergence.png";

/// Writes the three files into the study's output directory, atomically together.
pub fn write(study: &Study, board: &Leaderboard) -> Result<()> {
    let regenerate = format!("python -m gfsclik.bench --config {}", study.path.display());
    let mut json = serde_json::to_string_pretty(board)?;
    json.push('\n');
    let md = markdown(board, &regenerate);
    let svg = convergence_figure(board, PlotFormat::Svg)?;
    let png = convergence_figure(board, PlotFormat::Png)?;
    let json_path = study.out.join(JSON_NAME);
    let md_path = study.out.join(MD_NAME);
    let svg_path = study.out.join(SVG_NAME);
    let png_path = study.out.join(PNG_NAME);
    let mut list: Vec<(&Path, &[u8])> =
        vec![(&json_path, json.as_bytes()), (&md_path, md.as_bytes())];
    if let Some(svg) = &svg {
        list.push((&svg_path, svg));
    }
    if let Some(png) = &png {
        list.push((&png_path, png));
    }
    files::write_all_atomic(&list)
}

/// Reads the board in `dir`.
pub fn read(dir: &Path) -> Result<Leaderboard> {
    let path = dir.join(JSON_NAME);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read `{}`", path.display()))?;
    let board: Leaderboard = serde_json::from_str(&text)
        .with_context(|| format!("`{}` is not a leaderboard", path.display()))?;
    if board.schema != LEADERBOARD_SCHEMA {
        bail!(
            "`{}` has schema {:?}: expected {LEADERBOARD_SCHEMA:?}",
            path.display(),
            board.schema
        );
    }
    Ok(board)
}

/// Fails unless the board in the study's output directory was made by this code (env and
/// fitness versions) from this study file (config hash), with every planned run recorded.
pub fn check(study: &Study) -> Result<String> {
    let board = read(&study.out)?;
    let regenerate = format!("python -m gfsclik.bench --config {}", study.path.display());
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
        bail!(
            "the leaderboard in `{}` is stale:\n  {}\nregenerate it with `{regenerate}` and commit the result",
            study.out.display(),
            problems.join("\n  ")
        );
    }
    Ok(format!(
        "leaderboard `{}` is current: env version {}, fitness version {}, config hash {}\n",
        study.out.join(JSON_NAME).display(),
        board.env_version,
        board.fitness_version,
        board.config_hash
    ))
}
