//! **The study loop**: the one place that runs a study's pending runs, whichever front end
//! started it (`gfsclik bench`, `python -m gfsclik.bench` serial, with `--jobs N` or on Ray).
//!
//! Three roles, after argmin's executor that owns the loop while a solver only steps:
//!
//! - a [`Runner`] trains one run of an entry kind from its plan and returns a [`RunOutput`]:
//!   the plugin runner is [`Study::train_plugin`]; the `sb3` and `python` runners are Python's
//!   (`gfsclik.bench._runners.train`, reached through the bindings). A runner builds no set,
//!   writes no record and computes no metric;
//! - [`Study::execute_run`] is one run from plan to record: the entry's runner trains it,
//!   [`Study::finish_run`] evaluates its solution. It records nothing, so it can execute
//!   anywhere (this process, a child process, a worker process, a Ray task);
//! - an [`Executor`] decides only *where* each run executes and hands back how it ended
//!   ([`Finished`]); [`Study::run_pending`], the loop, checks and appends each record (the
//!   process that calls it is the single writer of `runs.jsonl`), records failures, stops on
//!   an interrupt, and reports a line per finished run.
//!
//! The records of a study therefore do not depend on the executor: each is what
//! [`Study::execute_run`] makes of its planned run.

use crate::error::{bail, Result, ResultExt, StudyError};
use crate::execute::{Evaluator, RunOutput};
use crate::progress::{run_done_line, Progress};
use crate::record::{FailedRun, RecordFile, RunRecord};
use crate::spec::{Entry, EntryKind, PlannedRun, Study};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Trains one run of an entry kind (`sb3`, `python`) from its plan: the seed, the budget and
/// the training set are the plan's; it returns what it produced. `Ok(None)` when it was
/// interrupted (interrupted runs are not recorded).
pub trait Runner {
    /// Trains planned run `run` of `entry`.
    fn train(&self, entry: &Entry, run: &PlannedRun) -> Result<Option<RunOutput>>;
}

/// A file a run made (a per-step agent's saved policy), to be written under the output
/// directory by the recording process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFile {
    /// Path relative to the output directory (`policies/….zip`): normal components only.
    pub path: PathBuf,
    /// Its content.
    pub bytes: Vec<u8>,
}

/// How one run ended, wherever it executed.
#[derive(Debug)]
pub enum RunEnd {
    /// Its record, and the files it made.
    Done {
        /// The record ([`Study::execute_run`]'s).
        record: Box<RunRecord>,
        /// Files to write under the output directory before the record is appended.
        files: Vec<RunFile>,
    },
    /// It failed (its runner or evaluation raised, its process crashed or timed out): why.
    Failed(String),
    /// It was interrupted (Ctrl-C): not recorded, and the loop stops.
    Interrupted,
}

impl RunEnd {
    /// How a run executed here ended, from [`Study::execute_run`]'s result: its record (no
    /// files), an interrupt (`Ok(None)`, or an evaluation stopped by its evaluator's flag:
    /// [`StudyError::is_interrupted`]), or its error as a failure.
    pub fn of(result: Result<Option<RunRecord>>) -> Self {
        match result {
            Ok(Some(record)) => Self::Done {
                record: Box::new(record),
                files: Vec::new(),
            },
            Ok(None) => Self::Interrupted,
            Err(e) if e.is_interrupted() => Self::Interrupted,
            Err(e) => Self::Failed(e.chain()),
        }
    }
}

/// The failure of a run executed in a process of its own (a plugin library's run in `gfsclik
/// bench` and `python -m gfsclik.bench`) that was still running at the per-run time limit of
/// `limit_s` seconds (`--run-timeout`, [`crate::limits::DEFAULT_RUN_TIMEOUT_S`]) and was ended:
/// the words both front ends record.
pub fn time_limit_failure(limit_s: u64) -> String {
    time_limit(limit_s, "its process was ended")
}

/// The failure of a run executed in the host (a bundled optimizer's in `gfsclik bench`) that
/// reached the per-run time limit of `limit_s` seconds and was stopped before its next batch.
pub fn time_limit_stop(limit_s: u64) -> String {
    time_limit(limit_s, "it was stopped before its next batch")
}

fn time_limit(limit_s: u64, ended: &str) -> String {
    format!(
        "the run exceeded the per-run time limit of {limit_s} s (--run-timeout; docs/LIMITS.md): {ended}"
    )
}

/// The failure of a run executed in a process of its own whose process ended without an
/// outcome: killed by `signal`, or exited with status `code` (either may be unknown): the words
/// both front ends record (`the run's process was killed by signal 6 (SIGABRT)`).
pub fn process_failure(signal: Option<i32>, code: Option<i32>) -> String {
    match (signal, code) {
        (Some(signal), _) => format!("the run's process was killed by {}", signal_name(signal)),
        (None, Some(code)) => {
            format!("the run's process exited with status {code} without an outcome")
        }
        (None, None) => "the run's process ended without an outcome".to_string(),
    }
}

/// The name of a signal that ends a crashed process: `signal 6 (SIGABRT)`.
pub fn signal_name(signal: i32) -> String {
    let name = match signal {
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        15 => "SIGTERM",
        _ => return format!("signal {signal}"),
    };
    format!("signal {signal} ({name})")
}

/// One run that ended.
#[derive(Debug)]
pub struct Finished {
    /// The planned run's key.
    pub run_key: String,
    /// How it ended.
    pub end: RunEnd,
    /// How long it took (s), as the executor saw it.
    pub seconds: f64,
}

/// Where a study's runs execute. [`Executor::start`] is given every pending run once; then
/// [`Executor::next`] blocks until one of them ends and returns it, or `None` when none is
/// left. An error from either aborts the study (the runs recorded so far stay).
pub trait Executor {
    /// Starts executing `runs` (all at once, or one at a time as `next` is called).
    fn start(&mut self, runs: &[PlannedRun]) -> Result<()>;
    /// The next run that ends.
    fn next(&mut self) -> Result<Option<Finished>>;
}

/// What [`Study::run_pending`] did.
#[derive(Debug, Default)]
pub struct LoopReport {
    /// Runs recorded now.
    pub ran: usize,
    /// Runs that failed (each also a line of `runs.jsonl`, retried on resume).
    pub failed: Vec<FailedRun>,
    /// Whether Ctrl-C stopped the loop.
    pub interrupted: bool,
}

/// Executes runs one after the other in this process: the plugin runner for plugin entries,
/// `foreign` for the others (none: they fail, naming the front end that runs them).
pub struct InProcess<'a> {
    study: &'a Study,
    evaluator: &'a Evaluator<'a>,
    foreign: Option<&'a dyn Runner>,
    progress: &'a dyn Progress,
    stop: &'a AtomicBool,
    queue: std::collections::VecDeque<PlannedRun>,
}

impl<'a> InProcess<'a> {
    /// An in-process executor of `study`'s runs.
    pub fn new(
        study: &'a Study,
        evaluator: &'a Evaluator<'a>,
        foreign: Option<&'a dyn Runner>,
        progress: &'a dyn Progress,
        stop: &'a AtomicBool,
    ) -> Self {
        Self {
            study,
            evaluator,
            foreign,
            progress,
            stop,
            queue: Default::default(),
        }
    }
}

impl Executor for InProcess<'_> {
    fn start(&mut self, runs: &[PlannedRun]) -> Result<()> {
        self.queue = runs.iter().cloned().collect();
        Ok(())
    }

    fn next(&mut self) -> Result<Option<Finished>> {
        let Some(run) = self.queue.pop_front() else {
            return Ok(None);
        };
        let started = Instant::now();
        let end = RunEnd::of(self.study.execute_run(
            self.evaluator,
            &run,
            self.foreign,
            self.progress,
            self.stop,
        ));
        Ok(Some(Finished {
            run_key: run.run_key,
            end,
            seconds: started.elapsed().as_secs_f64(),
        }))
    }
}

/// Checks that `path` (of a file a run made) is relative with normal components only, so that
/// it stays inside the output directory.
fn check_run_file(run_key: &str, path: &Path) -> Result<()> {
    let normal = path.components().all(|c| matches!(c, Component::Normal(_)));
    if !normal || path.as_os_str().is_empty() {
        bail!(
            "run {run_key} made a file at `{}`: expected a path relative to the output directory, without `..`",
            path.display()
        );
    }
    Ok(())
}

impl Study {
    /// One run from plan to record: `run`'s entry trained by its runner ([`Study::train_run`]),
    /// its solution evaluated by [`Study::finish_run`]. Records nothing. `Ok(None)` when
    /// interrupted (`stop`, during training); an evaluation stopped by the evaluator's flag is
    /// [`StudyError::Interrupted`].
    pub fn execute_run(
        &self,
        evaluator: &Evaluator<'_>,
        run: &PlannedRun,
        foreign: Option<&dyn Runner>,
        progress: &dyn Progress,
        stop: &AtomicBool,
    ) -> Result<Option<RunRecord>> {
        let Some(output) = self.train_run(evaluator, run, foreign, progress, stop)? else {
            return Ok(None);
        };
        self.finish_planned_run(evaluator, run, output, progress)
            .map(Some)
    }

    /// The first half of [`Study::execute_run`]: `run`'s entry trained by its runner (plugin
    /// entries by [`Study::train_plugin`], the others by `foreign`). `Ok(None)` when
    /// interrupted. Apart from the second half so that a front end can train on one thread
    /// (the Python runners, on the interpreter's) and evaluate on another.
    pub fn train_run(
        &self,
        evaluator: &Evaluator<'_>,
        run: &PlannedRun,
        foreign: Option<&dyn Runner>,
        progress: &dyn Progress,
        stop: &AtomicBool,
    ) -> Result<Option<RunOutput>> {
        let entry = self
            .entry(&run.optimizer)
            .ok_or_else(|| StudyError::invalid("the plan names no entry (a bug)"))?;
        Ok(match (entry.kind(), foreign) {
            (EntryKind::Plugin, _) => {
                self.train_plugin(evaluator, entry, &run.target, run.seed, progress, stop)?
            }
            (_, Some(runner)) => runner.train(entry, run)?,
            (kind, None) => bail!(
                "optimizer `{}` is a {} entry: `gfsclik bench` runs plugin entries only (use `python -m gfsclik.bench`)",
                entry.id,
                kind.name()
            ),
        })
    }

    /// The second half of [`Study::execute_run`]: the output of `run`'s runner evaluated into
    /// its record ([`Study::finish_run`]).
    pub fn finish_planned_run(
        &self,
        evaluator: &Evaluator<'_>,
        run: &PlannedRun,
        output: RunOutput,
        progress: &dyn Progress,
    ) -> Result<RunRecord> {
        let entry = self
            .entry(&run.optimizer)
            .ok_or_else(|| StudyError::invalid("the plan names no entry (a bug)"))?;
        self.finish_run(evaluator, entry, &run.target, run.seed, output, progress)
    }

    /// Checks a record that an executor hands back (made in this process or elsewhere,
    /// possibly by another machine) before it is appended: it must be planned run `run`'s
    /// ([`Study::check_record`]), of this study and this gfsclik, and valid.
    pub fn check_returned_record(&self, run: &PlannedRun, record: &RunRecord) -> Result<()> {
        let entry = self
            .entry(&run.optimizer)
            .ok_or_else(|| StudyError::invalid("the plan names no entry (a bug)"))?;
        self.check_record(run, entry, record)?;
        let expected = [
            ("study", self.name.as_str(), record.study.as_str()),
            (
                "gfsclik_version",
                crate::GFSCLIK_VERSION,
                record.gfsclik_version.as_str(),
            ),
        ];
        for (field, want, got) in expected {
            if want != got {
                bail!(
                    "the record of run {} has `{field}` = {got:?}: expected {want:?} (was it made by another version of gfsclik or of the study file?)",
                    record.run_key
                );
            }
        }
        record.check()
    }

    /// The runs of the plan still to do: not recorded in `file`, of an entry `selected` picks.
    pub fn pending(
        &self,
        file: &RecordFile,
        selected: &dyn Fn(&str) -> bool,
    ) -> Result<Vec<PlannedRun>> {
        Ok(self
            .plan()?
            .into_iter()
            .filter(|p| selected(&p.optimizer) && file.get(&p.run_key).is_none())
            .collect())
    }

    /// Writes the files a run made under the output directory, together and atomically.
    fn write_run_files(&self, run: &PlannedRun, files: &[RunFile]) -> Result<()> {
        for f in files {
            check_run_file(&run.run_key, &f.path)?;
        }
        let paths: Vec<PathBuf> = files.iter().map(|f| self.out.join(&f.path)).collect();
        for dir in paths.iter().filter_map(|p| p.parent()) {
            std::fs::create_dir_all(dir).map_err(|e| StudyError::io("create directory", dir, e))?;
        }
        let writes: Vec<(&Path, &[u8])> = paths
            .iter()
            .zip(files)
            .map(|(p, f)| (p.as_path(), f.bytes.as_slice()))
            .collect();
        crate::files::write_all_atomic(&writes)
    }

    /// **The loop.** Executes `todo` through `executor` and records each run as it ends, in
    /// `file` (the caller holds the output directory's lock): a record is checked
    /// ([`Study::check_returned_record`]), its files written atomically under the output
    /// directory, then it is appended; a failure becomes a [`FailedRun`] line; an interrupt
    /// stops the loop. `line` receives a line per finished run (count, time, ETA) and per
    /// failure. The board is the caller's to write.
    pub fn run_pending(
        &self,
        file: &mut RecordFile,
        todo: &[PlannedRun],
        executor: &mut dyn Executor,
        line: &mut dyn FnMut(&str),
    ) -> Result<LoopReport> {
        let by_key: HashMap<&str, &PlannedRun> =
            todo.iter().map(|p| (p.run_key.as_str(), p)).collect();
        let mut report = LoopReport::default();
        let started = Instant::now();
        executor.start(todo)?;
        let mut ended = 0usize;
        while let Some(finished) = executor.next()? {
            let Finished {
                run_key,
                end,
                seconds,
            } = finished;
            if let RunEnd::Interrupted = end {
                report.interrupted = true;
                break;
            }
            let Some(run) = by_key.get(run_key.as_str()).copied() else {
                bail!(
                    "the executor returned run {run_key}, which is not a pending run of this study (a bug)"
                );
            };
            let what = format!("{} on {} seed {}", run.optimizer, run.scenario, run.seed);
            ended += 1;
            match end {
                RunEnd::Done { record, files } => {
                    self.check_returned_record(run, &record)
                        .with_context(|| format!("the record of {what} was refused"))?;
                    self.write_run_files(run, &files)?;
                    file.append(*record)?;
                    report.ran += 1;
                    line(&run_done_line(
                        ended,
                        todo.len(),
                        &what,
                        seconds,
                        started.elapsed().as_secs_f64(),
                    ));
                }
                RunEnd::Failed(error) => {
                    line(&format!(
                        "[{ended}/{}] run failed: {what}: {error}",
                        todo.len()
                    ));
                    let failure = FailedRun::new(&self.name, run, error);
                    file.append_failure(failure.clone())?;
                    report.failed.push(failure);
                }
                RunEnd::Interrupted => {
                    report.interrupted = true;
                    break;
                }
            }
        }
        Ok(report)
    }
}
