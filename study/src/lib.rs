//! `gfsclik-study`: everything the CLI and the Python bindings share above the optimizers
//! layer. The objective (a genome → J), the one comparison of a solution against plain CLIK,
//! training runs of optimizer plugins, and comparison studies: optimizers × seeds × training
//! scenarios at one budget of closed-loop episodes, every run recorded (`runs.jsonl`,
//! resumable), every solution evaluated the same way, and a leaderboard made from the records.
//! `gfsclik bench` runs the plugin entries; `python -m gfsclik.bench` runs every entry through
//! this same crate (docs/STUDIES.md).
//!
//! Data flow of a study: study file → [`spec::Study`] → plan of runs (each with a stable key)
//! → a runner produces a [`execute::RunOutput`] → [`spec::Study::finish_run`] evaluates it into
//! a [`record::RunRecord`] → [`record::RecordFile`] → [`leaderboard::build`].
//!
//! No clap, no terminal, no Ctrl-C: progress reaches the caller through [`progress::Progress`],
//! errors are [`StudyError`]. Rendering (Markdown, figures, git provenance) is behind the
//! feature `report`.

pub mod comparison;
pub mod controller;
pub mod error;
pub mod execute;
pub mod files;
pub mod headroom;
pub mod leaderboard;
pub mod limits;
pub mod lock;
pub mod objective;
pub mod optimizers;
pub mod paper;
pub mod progress;
pub mod record;
#[cfg(feature = "report")]
pub mod report;
pub mod run;
pub mod spec;
pub mod stats;
pub mod task;
pub mod text;
pub mod train;

pub use error::{Result, ResultExt, StudyError};
pub use execute::{Evaluator, RunOutput};
pub use leaderboard::Leaderboard;
pub use record::{FailedRun, RecordFile, RunRecord};
pub use run::{Executor, Finished, InProcess, LoopReport, RunEnd, RunFile, Runner};
pub use spec::{Entry, EntryKind, EntrySpec, PlannedRun, Study};

use std::path::Path;

/// The version of gfsclik recorded in every record, board and result.
pub const GFSCLIK_VERSION: &str = env!("CARGO_PKG_VERSION");

macro_rules! differs {
    ($($arg:tt)*) => {
        return Err(StudyError::Differs { message: format!($($arg)*) })
    };
}

/// Records of planned runs only, by key, without wall-clock figures.
fn comparable_records(study: &Study, file: &RecordFile) -> Result<Vec<RunRecord>> {
    Ok(study
        .plan()?
        .iter()
        .filter_map(|p| file.get(&p.run_key).map(RunRecord::without_timing))
        .collect())
}

/// Fails unless the study's records and board equal those in `other` (wall times and commit
/// aside), naming the first run or field that differs: the determinism check.
pub fn compare_outputs(study: &Study, other: &Path) -> Result<String> {
    // An absent directory or record file is not "0 records": say what is missing.
    for dir in [study.out.as_path(), other] {
        if !dir.join(RecordFile::NAME).is_file() {
            return Err(StudyError::invalid(format!(
                "cannot compare with `{}`: it has no `{}` (expected the output directory of a \
                 run of this study)",
                dir.display(),
                RecordFile::NAME
            )));
        }
    }
    let mine = RecordFile::open(&study.out)?;
    let theirs = RecordFile::open(other)?;
    let (a, b) = (
        comparable_records(study, &mine)?,
        comparable_records(study, &theirs)?,
    );
    if a.len() != b.len() {
        differs!(
            "`{}` has {} records of this study, `{}` has {}",
            study.out.display(),
            a.len(),
            other.display(),
            b.len()
        );
    }
    for (x, y) in a.iter().zip(&b) {
        if x != y {
            let xv = serde_json::to_value(x)?;
            let yv = serde_json::to_value(y)?;
            let field = xv
                .as_object()
                .and_then(|o| o.iter().find(|(k, v)| yv.get(k.as_str()) != Some(*v)))
                .map_or("?".to_string(), |(k, _)| k.clone());
            differs!(
                "run {} on {} with seed {} differs between `{}` and `{}` (first differing field: `{field}`)",
                x.optimizer,
                x.scenario,
                x.seed,
                study.out.display(),
                other.display()
            );
        }
    }
    let board_a = leaderboard::read(&study.out)?.without_timing();
    let board_b = leaderboard::read(other)?.without_timing();
    if board_a != board_b {
        differs!(
            "the leaderboards in `{}` and `{}` differ",
            study.out.display(),
            other.display()
        );
    }
    Ok(format!(
        "identical: {} records and the leaderboard of `{}` equal those of `{}` (wall times aside)\n",
        a.len(),
        study.out.display(),
        other.display()
    ))
}

/// Records in the file that belong to no run of the study (an older version of the study
/// file, or another study): kept in the file, left off the board.
pub fn foreign_records(study: &Study, file: &RecordFile) -> Result<usize> {
    let keys: std::collections::HashSet<String> =
        study.plan()?.into_iter().map(|p| p.run_key).collect();
    Ok(file
        .records()
        .iter()
        .filter(|r| !keys.contains(&r.run_key))
        .count())
}

/// Checks every record of a planned run against the plan: what its run key stands for (entry,
/// kind, task and its hash, training target, seed, budget, the entry table and its effective
/// configuration, env and fitness versions) must be what the study gives for that key. A
/// record that disagrees (hand-edited, or a key collision) is an error naming its line. Records
/// of no planned run are left to [`foreign_records`].
pub fn check_records(study: &Study, file: &RecordFile) -> Result<()> {
    for p in study.plan()? {
        let Some(record) = file.get(&p.run_key) else {
            continue;
        };
        let entry = study
            .entry(&p.optimizer)
            .ok_or_else(|| StudyError::invalid("the plan names no entry (a bug)"))?;
        study
            .check_record(&p, entry, record)
            .with_context(|| format!("{} disagrees with the study", file.location(&p.run_key)))?;
    }
    Ok(())
}

impl Study {
    /// The study's record file (`<out>/runs.jsonl`), read whole and checked: every line a valid
    /// record, one per run key ([`RecordFile::open`]), every record of a planned run as the plan
    /// gives it ([`check_records`]). What `gfsclik bench` (running, resuming, `--report-only`)
    /// and `python -m gfsclik.bench` open.
    pub fn open_records(&self) -> Result<RecordFile> {
        let file = RecordFile::open(&self.out)?;
        check_records(self, &file)?;
        Ok(file)
    }

    /// Fails unless the output directory has a record file: what a report of the records
    /// alone (`gfsclik bench --report-only`, `python -m gfsclik.bench --report-only`) checks
    /// first, before it creates or writes anything, since without records it would write an
    /// empty board. A record file without records (every run failed or none finished yet) is
    /// reported as it is.
    pub fn require_records(&self) -> Result<()> {
        let path = self.out.join(RecordFile::NAME);
        if path.symlink_metadata().is_err() {
            return Err(StudyError::invalid(format!(
                "`{}` is missing: --report-only rebuilds the board from the study's records, and there are none (a study not run yet, or another output directory?); run the study first (the same command without --report-only); nothing was written",
                path.display()
            )));
        }
        Ok(())
    }

    /// Checks that `record` is the record of planned run `run` (of `entry`): the fields its run
    /// key stands for, as the study gives them (see [`check_records`]).
    pub fn check_record(&self, run: &PlannedRun, entry: &Entry, record: &RunRecord) -> Result<()> {
        use serde_json::{json, Value};
        // As JSON values, so that a string reads quoted and a number bare in the message.
        let expected: [(&str, Value, Value); 12] = [
            ("run_key", json!(run.run_key), json!(record.run_key)),
            ("optimizer", json!(run.optimizer), json!(record.optimizer)),
            ("kind", json!(run.kind.name()), json!(record.kind)),
            ("task", json!(run.task), json!(record.task)),
            (
                "task_hash",
                json!(self.task_hash(run.task)?),
                json!(record.task_hash),
            ),
            ("scenario", json!(run.scenario), json!(record.scenario)),
            ("seed", json!(run.seed), json!(record.seed)),
            ("budget", json!(self.budget), json!(record.budget)),
            (
                "env_version",
                json!(gfsclik_env::ENV_VERSION),
                json!(record.env_version),
            ),
            (
                "fitness_version",
                json!(gfsclik_env::FITNESS_VERSION),
                json!(record.fitness_version),
            ),
            (
                "entry",
                Value::Object(entry.table.clone()),
                record.entry.clone(),
            ),
            (
                "optimizer_config",
                entry.effective_config.clone(),
                record.optimizer_config.clone(),
            ),
        ];
        for (field, want, got) in expected {
            if want != got {
                return Err(StudyError::invalid(format!(
                    "the record of run {} has `{field}` = {got}: expected {want}",
                    record.run_key
                )));
            }
        }
        Ok(())
    }
}
