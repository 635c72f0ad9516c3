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
pub mod spec;
pub mod stats;
pub mod task;
pub mod text;
pub mod train;

pub use error::{Result, ResultExt, StudyError};
pub use execute::{Evaluator, RunOutput};
pub use leaderboard::Leaderboard;
pub use record::{RecordFile, RunRecord};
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
