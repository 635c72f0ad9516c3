//! The record of one finished run (one JSON line of `runs.jsonl`), and the record file: read
//! whole, checked line by line, and only ever replaced atomically (a killed study leaves either
//! the old file or the old file plus one complete line, never a torn one).

use crate::error::{bail, Result, ResultExt, StudyError};
use crate::files;
use crate::task::SetEvaluation;
use gfsclik_env::episode::{EpisodeResult, EpisodeSummary};
use gfsclik_env::error::fmt_num;
use gfsclik_env::task::{Split, TaskName};
use gfsclik_optimizer::StopReason;
use serde::{Deserialize, Serialize, Serializer};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The `schema` of every record.
pub const RECORD_SCHEMA: &str = "gfsclik.study.run/3";

/// The `schema` of a failed run's line in `runs.jsonl` ([`FailedRun`]).
pub const FAILURE_SCHEMA: &str = "gfsclik.study.failed/1";

/// A planned run that failed: its plugin reported an error, returned an invalid candidate,
/// crashed, or exceeded the per-run time limit (docs/LIMITS.md). One line of `runs.jsonl`
/// beside the records; not a result: the run has no record, the board shows it as failed, and
/// a resumed study runs it again (its line is then replaced by the run's record, or by its new
/// failure).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailedRun {
    /// [`FAILURE_SCHEMA`].
    pub schema: String,
    /// Study name.
    pub study: String,
    /// The planned run's key.
    pub run_key: String,
    /// Entry id.
    pub optimizer: String,
    /// The benchmark task.
    pub task: TaskName,
    /// What it trained on: the `paper` task's training scenario, or `<task>/train`.
    pub scenario: String,
    /// Run seed.
    pub seed: u64,
    /// Why it failed.
    pub error: String,
    /// Version of the software that ran it.
    pub gfsclik_version: String,
}

impl FailedRun {
    /// The failure of planned run `run` of study `study` with the message `error`.
    pub fn new(study: &str, run: &crate::spec::PlannedRun, error: String) -> Self {
        Self {
            schema: FAILURE_SCHEMA.to_string(),
            study: study.to_string(),
            run_key: run.run_key.clone(),
            optimizer: run.optimizer.clone(),
            task: run.task,
            scenario: run.scenario.clone(),
            seed: run.seed,
            error,
            gfsclik_version: crate::GFSCLIK_VERSION.to_string(),
        }
    }

    /// Checks the line's invariants.
    pub fn check(&self) -> Result<()> {
        if self.schema != FAILURE_SCHEMA {
            bail!(
                "`schema` = {:?}: expected {FAILURE_SCHEMA:?} (written by another gfsclik version?)",
                self.schema
            );
        }
        if self.error.trim().is_empty() {
            bail!("`error` is empty: expected why the run failed");
        }
        Ok(())
    }
}

/// One episode's numbers, as the study keeps them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeMetrics {
    /// Fitness J (eq. 15).
    pub fitness: f64,
    /// Effort ∫τᵀτ dt.
    pub effort: f64,
    /// Tracking RMSE (m).
    pub rmse: f64,
    /// Whether a joint left its limits.
    pub joint_limit_violated: bool,
    /// Whether a tracking limit was exceeded or the run diverged.
    pub tracking_limit_exceeded: bool,
}

impl EpisodeMetrics {
    /// Checks that the numbers are finite and non-negative.
    pub fn check(&self, what: &str) -> Result<()> {
        for (name, v) in [
            ("fitness", self.fitness),
            ("effort", self.effort),
            ("rmse", self.rmse),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(
                    StudyError::value(name, fmt_num(v), "a finite number >= 0").context(what)
                );
            }
        }
        Ok(())
    }
}

impl From<EpisodeSummary> for EpisodeMetrics {
    fn from(m: EpisodeSummary) -> Self {
        Self {
            fitness: m.fitness,
            effort: m.effort,
            rmse: m.rmse,
            joint_limit_violated: m.joint_limit_violated,
            tracking_limit_exceeded: m.tracking_limit_exceeded,
        }
    }
}

impl From<&EpisodeResult> for EpisodeMetrics {
    fn from(r: &EpisodeResult) -> Self {
        r.summary().into()
    }
}

/// A controller's results instance by instance on one set, in the set's order, as columns: what
/// every statistic of the board is computed from (docs/STUDIES.md), so that a new statistic
/// needs no run again. Plain CLIK's, once per task definition, are in the board data
/// ([`crate::leaderboard::Baseline`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstanceResults {
    /// Effort ∫τᵀτ dt per instance.
    pub effort: Vec<f64>,
    /// Tracking RMSE (m) per instance.
    pub rmse: Vec<f64>,
    /// The limit broken per instance, one character each: `.` none, `j` a joint limit, `t` a
    /// tracking limit (the tracking-error limit, the relative RMSE limit of `paths-accurate`, or
    /// a divergence), `b` both.
    pub limits: String,
}

impl InstanceResults {
    /// The columns of `runs`, in order.
    pub fn of(runs: &[EpisodeMetrics]) -> Self {
        Self {
            effort: runs.iter().map(|m| m.effort).collect(),
            rmse: runs.iter().map(|m| m.rmse).collect(),
            limits: runs
                .iter()
                .map(
                    |m| match (m.joint_limit_violated, m.tracking_limit_exceeded) {
                        (false, false) => '.',
                        (true, false) => 'j',
                        (false, true) => 't',
                        (true, true) => 'b',
                    },
                )
                .collect(),
        }
    }

    /// Instances.
    pub fn len(&self) -> usize {
        self.effort.len()
    }

    /// Whether there is no instance.
    pub fn is_empty(&self) -> bool {
        self.effort.is_empty()
    }

    /// Whether instance `i` broke a limit (any penalty of eq. 15).
    pub fn violated(&self, i: usize) -> bool {
        self.limits.as_bytes().get(i).is_some_and(|&c| c != b'.')
    }

    /// Instances that broke a limit.
    pub fn violations(&self) -> usize {
        self.limits.bytes().filter(|&c| c != b'.').count()
    }

    /// Checks that the columns hold `count` instances each, the numbers finite and
    /// non-negative, the limits among `.jtb`; `what` names the columns in the error.
    pub fn check(&self, what: &str, count: usize) -> Result<()> {
        for (name, n) in [
            ("effort", self.effort.len()),
            ("rmse", self.rmse.len()),
            ("limits", self.limits.chars().count()),
        ] {
            if n != count {
                bail!("`{what}.{name}` has {n} entries: expected one per instance of the set ({count})");
            }
        }
        for (name, column) in [("effort", &self.effort), ("rmse", &self.rmse)] {
            if let Some((i, v)) = column
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
            {
                bail!(
                    "`{what}.{name}[{i}]` = {}: expected a finite number >= 0",
                    fmt_num(*v)
                );
            }
        }
        if let Some((i, c)) = self
            .limits
            .chars()
            .enumerate()
            .find(|(_, c)| !matches!(c, '.' | 'j' | 't' | 'b'))
        {
            bail!("`{what}.limits` has {c:?} at instance {i}: expected `.`, `j`, `t` or `b`");
        }
        Ok(())
    }
}

/// A run's solution instance by instance on each set it was scored on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunInstances {
    /// On the training set.
    pub train_set: InstanceResults,
    /// On the held-out set.
    pub heldout: InstanceResults,
    /// On the zero-shot set (present exactly when `evaluation.zero_shot` is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot: Option<InstanceResults>,
}

/// What a run produced: `{"kind": "genome", "genome_raw": [...]}` or `{"kind": "policy",
/// "algorithm": …, "env": …, "decision_interval_steps": …, "path": …}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Solution {
    /// A raw genome (evaluated by the study).
    Genome {
        /// The 62 raw genes.
        genome_raw: Vec<f64>,
    },
    /// An RL policy (evaluated by the runner that trained it).
    Policy {
        /// The SB3 algorithm.
        algorithm: String,
        /// The environment it acts in.
        env: String,
        /// Control steps between its decisions.
        decision_interval_steps: u64,
        /// The saved policy, relative to the output directory (None when not saved).
        path: Option<String>,
    },
}

/// Serializes through a JSON value, whose maps are sorted, so that a record's bytes keep the
/// sorted key order they had when the solution was an untyped JSON object.
fn sorted<S: Serializer>(
    solution: &Solution,
    serializer: S,
) -> std::result::Result<S::Ok, S::Error> {
    serde_json::to_value(solution)
        .map_err(serde::ser::Error::custom)?
        .serialize(serializer)
}

/// A solution against plain CLIK on the Monte Carlo set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloWins {
    /// Trajectories compared.
    pub count: usize,
    /// Generator seed of the set.
    pub seed: u64,
    /// Trajectories on which the solution's effort is strictly lower than plain CLIK's.
    pub effort_lower: usize,
    /// Trajectories on which its RMSE is strictly lower.
    pub rmse_better: usize,
    /// Trajectories on which its J is strictly lower.
    pub fitness_better: usize,
    /// Trajectories on which a joint left its limits under the solution.
    pub joint_limit_violations: usize,
    /// Trajectories with a tracking violation or divergence under the solution.
    pub tracking_violations: usize,
    /// Median effort of the solution.
    pub median_effort: f64,
    /// Median RMSE of the solution (m).
    pub median_rmse: f64,
}

/// How a run's solution did: on its task's training set (re-evaluated) and held-out set
/// against plain CLIK; for the `paper` task also J on the training scenario, and the Monte
/// Carlo comparison (None when the study has `monte_carlo = 0`); for every task the paper's
/// testing path (the `paper` task's first held-out instance, the others' last).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// The `paper` task's training scenario (None for the other tasks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train: Option<EpisodeMetrics>,
    /// The paper's testing path (None on a task whose held-out set lacks it: `conveyor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub test: Option<EpisodeMetrics>,
    /// The `paper` task's Monte Carlo comparison against plain CLIK.
    pub monte_carlo: Option<MonteCarloWins>,
    /// The training set against plain CLIK.
    pub train_set: SetEvaluation,
    /// The held-out set against plain CLIK: what the leaderboard ranks on.
    pub heldout: SetEvaluation,
    /// Zero-shot transfer: the solution, not trained for it, on the held-out set of the
    /// study's `zero_shot` task against plain CLIK (genome solutions of the other tasks; None
    /// for a policy, on the `zero_shot` task itself and in a study without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zero_shot: Option<SetEvaluation>,
    /// The solution's results instance by instance on those sets (record schema 3).
    pub instances: RunInstances,
}

/// Wall-clock figures: the only part of a record that differs between identical runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Wall time of the optimization (s).
    pub wall_s: f64,
    /// Wall time of the evaluation of its solution (s).
    pub evaluation_s: f64,
    /// Worker threads (rayon for Rust runs; torch/rayon for Python runs, see the runner).
    pub threads: usize,
    /// Wall time of building the optimizer or agent (s), when measured apart.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setup_s: Option<f64>,
}

/// One finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// [`RECORD_SCHEMA`].
    pub schema: String,
    /// Study name.
    pub study: String,
    /// The planned run's key.
    pub run_key: String,
    /// Entry id.
    pub optimizer: String,
    /// Entry kind (`plugin`, `sb3`, `python`).
    pub kind: String,
    /// The entry table as in the study.
    pub entry: Value,
    /// The effective configuration of the optimizer.
    pub optimizer_config: Value,
    /// The benchmark task.
    pub task: TaskName,
    /// The hash of the task's definition ([`crate::task::definition_hash`]).
    pub task_hash: String,
    /// What it trained on: the `paper` task's training scenario, or `<task>/train`.
    pub scenario: String,
    /// Run seed.
    pub seed: u64,
    /// Budget (closed-loop episodes).
    pub budget: u64,
    /// Episodes spent (≤ budget).
    pub episodes: u64,
    /// Why the run ended (`budget_exhausted`, `optimizer_finished`).
    pub stop_reason: StopReason,
    /// Version of the software that made it.
    pub gfsclik_version: String,
    /// Environment version.
    pub env_version: String,
    /// Fitness version.
    pub fitness_version: String,
    /// The anytime curve: (episodes spent, best training J so far), at every improvement and
    /// at the end.
    pub curve: Vec<(u64, f64)>,
    /// What the run produced.
    #[serde(serialize_with = "sorted")]
    pub solution: Solution,
    /// The solution's evaluation.
    pub evaluation: Evaluation,
    /// Runner-specific details (e.g. env steps of an RL agent).
    #[serde(default)]
    pub extra: Value,
    /// Wall-clock figures.
    pub timing: Timing,
}

impl RunRecord {
    /// Checks the record's invariants (the same checks for every runner).
    pub fn check(&self) -> Result<()> {
        if self.schema != RECORD_SCHEMA {
            bail!(
                "`schema` = {:?}: expected {RECORD_SCHEMA:?} (written by another gfsclik version?)",
                self.schema
            );
        }
        if self.episodes == 0 || self.episodes > self.budget {
            bail!(
                "`episodes` = {} with `budget` = {}: expected 1..=budget",
                self.episodes,
                self.budget
            );
        }
        if self.curve.is_empty() {
            bail!("`curve` is empty: expected at least the final point");
        }
        let mut last = (0u64, f64::INFINITY);
        for &(e, j) in &self.curve {
            if !(j.is_finite() && j >= 0.0) {
                bail!(
                    "`curve` has J = {} at {e} episodes: expected a finite number >= 0",
                    fmt_num(j)
                );
            }
            if e < last.0 || e > self.episodes || j > last.1 {
                bail!(
                    "`curve` point ({e}, {}) after ({}, {}): expected episodes increasing up to {} and J not increasing",
                    fmt_num(j),
                    last.0,
                    fmt_num(last.1),
                    self.episodes
                );
            }
            last = (e, j);
        }
        if last.0 != self.episodes {
            bail!(
                "`curve` ends at {} episodes: expected it to end at `episodes` = {}",
                last.0,
                self.episodes
            );
        }
        if self.stop_reason == StopReason::Interrupted {
            bail!("`stop_reason` = \"interrupted\": interrupted runs are not recorded");
        }
        if let Solution::Genome { genome_raw } = &self.solution {
            if genome_raw.len() != gfsclik_env::genome::GENOME_LEN {
                bail!(
                    "`solution.genome_raw` must hold {} numbers",
                    gfsclik_env::genome::GENOME_LEN
                );
            }
        }
        if let Some(train) = &self.evaluation.train {
            train.check("`evaluation.train`")?;
        }
        if let Some(test) = &self.evaluation.test {
            test.check("`evaluation.test`")?;
        }
        for (name, e) in [
            ("train_set", &self.evaluation.train_set),
            ("heldout", &self.evaluation.heldout),
        ] {
            if e.task != self.task {
                bail!(
                    "`evaluation.{name}.task` = `{}`: expected the run's task `{}`",
                    e.task,
                    self.task
                );
            }
            if !(e.mean_fitness.is_finite() && e.mean_fitness >= 0.0) {
                bail!(
                    "`evaluation.{name}.mean_fitness` = {}: expected a finite number >= 0",
                    fmt_num(e.mean_fitness)
                );
            }
        }
        let inst = &self.evaluation.instances;
        for (name, e, i) in [
            (
                "train_set",
                &self.evaluation.train_set,
                Some(&inst.train_set),
            ),
            ("heldout", &self.evaluation.heldout, Some(&inst.heldout)),
            (
                "zero_shot",
                self.evaluation
                    .zero_shot
                    .as_ref()
                    .unwrap_or(&self.evaluation.heldout),
                inst.zero_shot.as_ref(),
            ),
        ] {
            let Some(i) = i else { continue };
            let what = format!("evaluation.instances.{name}");
            i.check(&what, e.count)?;
            if i.violations() != e.violations {
                bail!(
                    "`{what}.limits` has {} instances with a broken limit: expected `evaluation.{name}.violations` = {}",
                    i.violations(),
                    e.violations
                );
            }
        }
        if self.evaluation.zero_shot.is_some() != inst.zero_shot.is_some() {
            bail!("`evaluation.instances.zero_shot` must be present exactly when `evaluation.zero_shot` is");
        }
        if let Some(z) = &self.evaluation.zero_shot {
            if z.task == self.task || z.split != Split::Heldout {
                bail!(
                    "`evaluation.zero_shot` is on `{}/{}`: expected the held-out set of a task other than the run's `{}`",
                    z.task,
                    z.split,
                    self.task
                );
            }
            if !(z.mean_fitness.is_finite() && z.mean_fitness >= 0.0) {
                bail!(
                    "`evaluation.zero_shot.mean_fitness` = {}: expected a finite number >= 0",
                    fmt_num(z.mean_fitness)
                );
            }
        }
        Ok(())
    }

    /// The run's zero-shot evaluation on `task`'s held-out set, if it holds one for that task
    /// (a record made under another `zero_shot` setting holds none, or another task's).
    pub fn zero_shot_on(&self, task: Option<TaskName>) -> Option<&SetEvaluation> {
        self.evaluation
            .zero_shot
            .as_ref()
            .filter(|z| task == Some(z.task))
    }

    /// Best training J of the run's anytime curve.
    pub fn best_seen(&self) -> f64 {
        self.curve.last().map_or(f64::NAN, |p| p.1)
    }

    /// The record without its wall-clock figures, for comparing two runs of a study.
    pub fn without_timing(&self) -> Self {
        let mut r = self.clone();
        r.timing = Timing {
            wall_s: 0.0,
            evaluation_s: 0.0,
            threads: 0,
            setup_s: None,
        };
        r
    }
}

/// The record file of a study's output directory.
#[derive(Debug)]
pub struct RecordFile {
    path: PathBuf,
    records: Vec<RunRecord>,
    /// The 1-based line of each record in the file (as read, or as last written).
    lines: Vec<usize>,
    /// The most bytes the file may hold ([`files::MAX_RECORDS_BYTES`]).
    limit: u64,
    failures: Vec<FailedRun>,
}

impl RecordFile {
    /// The file name inside the output directory.
    pub const NAME: &'static str = "runs.jsonl";

    /// Opens `dir/runs.jsonl` (an absent file is an empty study). A line that is not a valid
    /// record, a truncated line and a second record of a run key already in the file are
    /// errors naming the line (and the first record's line): the file is then left alone,
    /// never rewritten. A symlink is followed (reading and writing go to its target); a
    /// symlink whose target is missing is an error naming it.
    pub fn open(dir: &Path) -> Result<Self> {
        let path = dir.join(Self::NAME);
        let (records, lines, failures) = if path.exists() {
            let text = files::read_capped(&path, "run records", files::MAX_RECORDS_BYTES)?;
            parse_lines(&text, &path)?
        } else if path.symlink_metadata().is_ok() {
            bail!(
                "`{}` is a symlink to a missing file: expected the study's record file or no file",
                path.display()
            );
        } else {
            (Vec::new(), Vec::new(), Vec::new())
        };
        Ok(Self {
            path,
            records,
            lines,
            limit: files::MAX_RECORDS_BYTES,
            failures,
        })
    }

    /// The path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every record, in file order.
    pub fn records(&self) -> &[RunRecord] {
        &self.records
    }

    /// The record of run `key`, if finished.
    pub fn get(&self, key: &str) -> Option<&RunRecord> {
        self.records.iter().find(|r| r.run_key == key)
    }

    /// Where the record of run `key` is, for a message: `` `<path>` line <n>`` when it was read
    /// from the file, else `` `<path>` ``.
    pub fn location(&self, key: &str) -> String {
        let line = self
            .records
            .iter()
            .position(|r| r.run_key == key)
            .and_then(|i| self.lines.get(i).copied());
        match line {
            Some(n) => format!("`{}` line {n}", self.path.display()),
            None => format!("`{}`", self.path.display()),
        }
    }

    /// Every failed run without a record, in file order.
    pub fn failures(&self) -> &[FailedRun] {
        &self.failures
    }

    /// The failure of run `key`, if its last attempt failed (and it has no record).
    pub fn failure(&self, key: &str) -> Option<&FailedRun> {
        self.failures.iter().find(|f| f.run_key == key)
    }

    /// Adds a record (replacing any earlier record or failure of the same run key) and
    /// rewrites the file atomically. The directory must exist.
    pub fn append(&mut self, record: RunRecord) -> Result<()> {
        record
            .check()
            .with_context(|| format!("invalid record of run {}", record.run_key))?;
        let mut records = self.records.clone();
        records.retain(|r| r.run_key != record.run_key);
        records.push(record);
        let key = records[records.len() - 1].run_key.clone();
        let failures = self
            .failures
            .iter()
            .filter(|f| f.run_key != key)
            .cloned()
            .collect();
        self.write(records, failures)
    }

    /// Records that run `failure.run_key` failed (replacing an earlier failure of it) and
    /// rewrites the file atomically; a run that has a record cannot fail (an error).
    pub fn append_failure(&mut self, failure: FailedRun) -> Result<()> {
        failure
            .check()
            .with_context(|| format!("invalid failure of run {}", failure.run_key))?;
        if self.get(&failure.run_key).is_some() {
            bail!(
                "run {} already has a record in `{}`: a finished run is not marked failed",
                failure.run_key,
                self.path.display()
            );
        }
        let mut failures = self.failures.clone();
        failures.retain(|f| f.run_key != failure.run_key);
        failures.push(failure);
        self.write(self.records.clone(), failures)
    }

    /// Replaces records in place (each the record of the same run key, which must be in the
    /// file; the file's order is kept) and rewrites the file once, atomically: how records are
    /// completed with an evaluation they lack ([`crate::Study::complete_records`]).
    pub fn replace(&mut self, updated: Vec<RunRecord>) -> Result<()> {
        if updated.is_empty() {
            return Ok(());
        }
        let mut records = self.records.clone();
        for record in updated {
            record
                .check()
                .with_context(|| format!("invalid record of run {}", record.run_key))?;
            let Some(slot) = records.iter_mut().find(|r| r.run_key == record.run_key) else {
                bail!(
                    "run {} has no record in `{}` to replace",
                    record.run_key,
                    self.path.display()
                );
            };
            *slot = record;
        }
        self.write(records, self.failures.clone())
    }

    /// Rewrites the file with `records`, then the failures (so a file without failures is what
    /// it always was), atomically, after checking that it stays within the cap every reader
    /// applies ([`files::MAX_RECORDS_BYTES`]): a file the next `bench`, `--report-only` or
    /// resume would refuse is never written. Through a symlink, the link's target is replaced
    /// and the link kept ([`files::write_all_atomic`]).
    fn write(&mut self, records: Vec<RunRecord>, failures: Vec<FailedRun>) -> Result<()> {
        let mut text = String::new();
        for r in &records {
            text.push_str(&serde_json::to_string(r)?);
            text.push('\n');
        }
        for f in &failures {
            text.push_str(&serde_json::to_string(f)?);
            text.push('\n');
        }
        let bytes = text.len() as u64;
        if bytes > self.limit {
            bail!(
                "cannot write `{}`: its {} records would take {bytes} bytes, above the cap of {} bytes on a record file (docs/LIMITS.md); the file was left unchanged (start a new output directory with `--out`, or split the study)",
                self.path.display(),
                records.len() + failures.len(),
                self.limit
            );
        }
        files::write_all_atomic(&[(&self.path, text.as_bytes())])?;
        // The lines of the new file: every record on its own line, in order.
        self.lines = (1..=records.len()).collect();
        self.records = records;
        self.failures = failures;
        Ok(())
    }
}

/// Just the `schema` of a line, to tell a failure line from a record.
#[derive(Deserialize)]
struct SchemaOf {
    schema: String,
}

/// The records (with their 1-based lines) and the failed runs of a record file's text.
type Parsed = (Vec<RunRecord>, Vec<usize>, Vec<FailedRun>);

fn parse_lines(text: &str, path: &Path) -> Result<Parsed> {
    let mut records = Vec::new();
    let mut lines = Vec::new();
    let mut failures: Vec<FailedRun> = Vec::new();
    let mut first_line: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let at = || format!("`{}` line {}", path.display(), i + 1);
        let record: RunRecord = match serde_json::from_str(line) {
            Ok(record) => record,
            // Only a line that is not a record is looked at again, as a failed run.
            Err(e) => {
                let schema = serde_json::from_str::<SchemaOf>(line).map(|s| s.schema);
                if let Ok(old) = schema.as_ref() {
                    if old.starts_with("gfsclik.study.run/") && old != RECORD_SCHEMA {
                        bail!(
                            "{} is a record of schema {old:?}: expected {RECORD_SCHEMA:?}, which keeps every instance's results (written by an older gfsclik: run the study again into a new output directory, or regenerate it; the file was left unchanged)",
                            at()
                        );
                    }
                }
                let is_failure = schema.is_ok_and(|s| s == FAILURE_SCHEMA);
                if !is_failure {
                    return Err(StudyError::from(e).context(format!(
                        "{} is not a run record (truncated or not written by gfsclik? the file was left unchanged)",
                        at()
                    )));
                }
                let failure: FailedRun = serde_json::from_str(line).with_context(|| {
                    format!("{} is not a failed run (the file was left unchanged)", at())
                })?;
                failure.check().with_context(|| {
                    format!(
                        "{} is not a valid failed run (the file was left unchanged)",
                        at()
                    )
                })?;
                failures.retain(|f| f.run_key != failure.run_key);
                failures.push(failure);
                continue;
            }
        };
        record.check().with_context(|| {
            format!(
                "{} is not a valid run record (the file was left unchanged)",
                at()
            )
        })?;
        if let Some(first) = first_line.get(&record.run_key) {
            bail!(
                "{} holds a second record of run {} (first on line {first}): expected one record per run key (two output directories merged? keep one of the two lines; the file was left unchanged)",
                at(),
                record.run_key
            );
        }
        first_line.insert(record.run_key.clone(), i + 1);
        records.push(record);
        lines.push(i + 1);
    }
    // A failure followed by a record of the same run (a retry that succeeded, written by
    // another tool) counts as the record.
    failures.retain(|f| !records.iter().any(|r| r.run_key == f.run_key));
    Ok((records, lines, failures))
}

#[cfg(test)]
impl RecordFile {
    /// The file with a smaller cap, for testing the cap without writing 256 MiB.
    pub(crate) fn with_limit(mut self, limit: u64) -> Self {
        self.limit = limit;
        self
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A record of the committed board, brought to this schema when it predates it (per-instance
    /// results made up to match its counts), so the tests hold before and after the board is
    /// regenerated.
    fn committed_record() -> RunRecord {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../leaderboard/runs.jsonl");
        let text = std::fs::read_to_string(path).unwrap();
        let mut v: Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
        if v["schema"] != RECORD_SCHEMA {
            v["schema"] = RECORD_SCHEMA.into();
            let made_up = |e: &Value| {
                let (n, k) = (
                    e["count"].as_u64().unwrap(),
                    e["violations"].as_u64().unwrap(),
                );
                let limits: String = (0..n).map(|i| if i < k { 'j' } else { '.' }).collect();
                serde_json::json!({"effort": vec![1.0; n as usize], "rmse": vec![0.01; n as usize], "limits": limits})
            };
            let ev = &v["evaluation"];
            let mut inst = serde_json::json!({
                "train_set": made_up(&ev["train_set"]),
                "heldout": made_up(&ev["heldout"]),
            });
            if ev.get("zero_shot").is_some() {
                inst["zero_shot"] = made_up(&ev["zero_shot"]);
            }
            v["evaluation"]["instances"] = inst;
        }
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn per_instance_results_are_checked_against_the_set_and_older_schemas_named() {
        let record = committed_record();
        record.check().unwrap();
        let n = record.evaluation.heldout.count;
        // A column of the wrong length, a bad number, an unknown limit, a count that disagrees.
        let mut short = record.clone();
        short.evaluation.instances.heldout.effort.pop();
        let e = short.check().unwrap_err().to_string();
        assert!(
            e.contains("`evaluation.instances.heldout.effort` has")
                && e.contains(&format!("({n})")),
            "{e}"
        );
        let mut nan = record.clone();
        nan.evaluation.instances.heldout.rmse[3] = f64::NAN;
        let e = nan.check().unwrap_err().to_string();
        assert!(e.contains("rmse[3]` = NaN"), "{e}");
        let mut odd = record.clone();
        odd.evaluation
            .instances
            .heldout
            .limits
            .replace_range(0..1, "x");
        let e = odd.check().unwrap_err().to_string();
        assert!(e.contains("'x' at instance 0"), "{e}");
        let mut miscount = record.clone();
        let flipped = if miscount
            .evaluation
            .instances
            .heldout
            .limits
            .starts_with('.')
        {
            "t"
        } else {
            "."
        };
        miscount
            .evaluation
            .instances
            .heldout
            .limits
            .replace_range(0..1, flipped);
        let e = miscount.check().unwrap_err().to_string();
        assert!(
            e.contains("expected `evaluation.heldout.violations`"),
            "{e}"
        );
        // The columns of episodes.
        let m = |joint, tracking| EpisodeMetrics {
            fitness: 1.0,
            effort: 2.0,
            rmse: 0.5,
            joint_limit_violated: joint,
            tracking_limit_exceeded: tracking,
        };
        let c = InstanceResults::of(&[
            m(false, false),
            m(true, false),
            m(false, true),
            m(true, true),
        ]);
        assert_eq!(c.limits, ".jtb");
        assert_eq!((c.len(), c.violations()), (4, 3));
        assert!(!c.violated(0) && c.violated(3) && !c.violated(4));
        // A record of the schema before per-instance results is refused by its schema.
        let dir = tempfile::tempdir().unwrap();
        let mut old = serde_json::to_value(&record).unwrap();
        old["schema"] = "gfsclik.study.run/2".into();
        old["evaluation"]
            .as_object_mut()
            .unwrap()
            .remove("instances");
        std::fs::write(dir.path().join(RecordFile::NAME), format!("{old}\n")).unwrap();
        let e = RecordFile::open(dir.path()).unwrap_err().chain();
        assert!(
            e.contains("line 1 is a record of schema \"gfsclik.study.run/2\"")
                && e.contains(RECORD_SCHEMA),
            "{e}"
        );
    }

    #[test]
    fn check_messages_print_huge_and_tiny_numbers_compactly() {
        let record = committed_record();
        let metrics = |effort| EpisodeMetrics {
            fitness: 1.0,
            effort,
            rmse: 0.5,
            joint_limit_violated: false,
            tracking_limit_exceeded: false,
        };
        // Each edit puts `v` in a checked field; the message must show it as `{v}` reads in
        // the compact format (`-1e300`, not 301 digits; `-1e-300`, not 300 zeros).
        type Edit = Box<dyn Fn(&mut RunRecord, f64)>;
        let edits: Vec<(Edit, &str)> = vec![
            (
                Box::new(|r: &mut RunRecord, v: f64| r.evaluation.instances.heldout.rmse[3] = v),
                "`evaluation.instances.heldout.rmse[3]` = {v}: expected",
            ),
            (
                Box::new(|r: &mut RunRecord, v: f64| r.curve[0].1 = v),
                "`curve` has J = {v} at",
            ),
            (
                Box::new(|r: &mut RunRecord, v: f64| r.evaluation.heldout.mean_fitness = v),
                "`evaluation.heldout.mean_fitness` = {v}: expected",
            ),
            (
                Box::new(|r: &mut RunRecord, v: f64| r.evaluation.train_set.mean_fitness = v),
                "`evaluation.train_set.mean_fitness` = {v}: expected",
            ),
            (
                Box::new(move |r: &mut RunRecord, v: f64| r.evaluation.test = Some(metrics(v))),
                "`effort` = {v}: expected",
            ),
            // A J above the one before it: both points are named.
            (
                Box::new(|r: &mut RunRecord, v: f64| {
                    r.curve = vec![(1, -v), (r.episodes, -2.0 * v)]
                }),
                "`curve` point (EPISODES, -2{v}) after (1, -{v}): expected",
            ),
        ];
        for (edit, expected) in &edits {
            for (v, shown) in [(-1e300, "-1e300"), (-1e-300, "-1e-300")] {
                let mut bad = record.clone();
                edit(&mut bad, v);
                let e = bad.check().unwrap_err().chain();
                let want = expected
                    .replace("-2{v}", &shown.replacen("-1", "2", 1))
                    .replace("-{v}", &shown.replacen('-', "", 1))
                    .replace("{v}", shown)
                    .replace("EPISODES", &record.episodes.to_string());
                assert!(e.contains(&want), "expected {want:?} in: {e}");
                assert!(!e.contains("0000000000") && e.len() < 300, "{e}");
            }
        }
    }

    #[test]
    fn an_append_past_the_size_cap_is_refused_with_the_estimate_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let record = committed_record();
        let line = serde_json::to_string(&record).unwrap().len() as u64 + 1;
        let mut file = RecordFile::open(dir.path()).unwrap().with_limit(2 * line);
        file.append(record.clone()).unwrap();
        let mut second = record.clone();
        second.run_key = "0000000000000002".into();
        file.append(second.clone()).unwrap();
        let before = std::fs::read(file.path()).unwrap();
        assert_eq!(before.len() as u64, 2 * line);
        // The third would make the file one the next reader refuses: it is not written.
        let mut third = record;
        third.run_key = "0000000000000003".into();
        let e = file.append(third).unwrap_err().chain();
        assert!(
            e.contains(&format!("3 records would take {} bytes", 3 * line))
                && e.contains(&format!("above the cap of {} bytes", 2 * line)),
            "{e}"
        );
        assert_eq!(std::fs::read(file.path()).unwrap(), before);
        assert_eq!(file.records().len(), 2);
        // A rewrite in place is held to the cap too.
        let mut bigger = second;
        bigger.extra = serde_json::json!({"note": "x".repeat(100)});
        assert!(file.replace(vec![bigger]).is_err());
        assert_eq!(std::fs::read(file.path()).unwrap(), before);
        // The cap every reader applies is the one the writer applies.
        assert_eq!(
            RecordFile::open(dir.path()).unwrap().limit,
            files::MAX_RECORDS_BYTES
        );
    }

    #[test]
    fn records_written_are_located_by_their_line() {
        let dir = tempfile::tempdir().unwrap();
        let record = committed_record();
        let mut file = RecordFile::open(dir.path()).unwrap();
        let mut second = record.clone();
        second.run_key = "0000000000000002".into();
        file.append(record).unwrap();
        file.append(second).unwrap();
        let reread = RecordFile::open(dir.path()).unwrap();
        for f in [&file, &reread] {
            assert!(f.location("0000000000000002").ends_with("line 2"));
        }
    }
}
