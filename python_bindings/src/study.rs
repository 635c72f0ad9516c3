//! `StudyCore`: the study runner of `gfsclik bench` (the `gfsclik-study` crate), for
//! `python -m gfsclik.bench`. Rust parses and checks the study file, plans the runs and their
//! keys, runs plugin entries, evaluates every solution, keeps the record file and writes the
//! leaderboard; Python runs only the SB3 and Python ask/tell entries and hands their output
//! back as JSON ([`gfsclik_study::RunOutput`]).

use crate::convert::json_to_py;
use crate::errors::{study_error, ConfigError, StudyError};
use gfsclik_study::lock::StudyLock;
use gfsclik_study::progress::{DecileLines, Progress, Silent};
use gfsclik_study::report::{self as board_report, git_provenance};
use gfsclik_study::{
    self as study, leaderboard, EntryKind, Evaluator, PlannedRun, RunRecord, Study,
};
use pyo3::prelude::*;
use pyo3::types::PyList;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

fn err(e: gfsclik_study::StudyError) -> PyErr {
    study_error(&e)
}

/// Plain progress lines on stderr, or nothing.
fn progress_sink(progress: bool) -> Box<dyn Progress> {
    if progress {
        Box::new(DecileLines::default())
    } else {
        Box::new(Silent)
    }
}

/// Runs `work(stop)` with the interpreter released, Ctrl-C raising `stop`
/// ([`crate::signals::interruptible`]): a study error raises `StudyError`, a stop
/// `KeyboardInterrupt` (or what the signal handler raises).
fn stoppable<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> Result<T, gfsclik_study::StudyError> + Send,
) -> PyResult<T> {
    crate::signals::interruptible(py, |stop| match work(stop) {
        Err(e) if e.is_interrupted() => None,
        other => Some(other),
    })?
    .map_err(err)
}

fn create_out(study: &Study) -> Result<(), gfsclik_study::StudyError> {
    std::fs::create_dir_all(&study.out)
        .map_err(|e| gfsclik_study::StudyError::io("create output directory", &study.out, e))
}

/// A parsed, checked study file and its output directory.
///
/// Every call that writes to the output directory (`run_plugin`, `finish_run`, `report`) holds
/// its single-writer lock (`<out>/.lock`) for the call, or for as long as `acquire_lock` ...
/// `release_lock` holds it (what `python -m gfsclik.bench` does for a whole study): a second
/// writer, in this process or another, is refused with `StudyError`.
#[pyclass(module = "gfsclik._core", name = "StudyCore", frozen)]
pub struct StudyCore {
    study: Study,
    lock: std::sync::Mutex<Option<StudyLock>>,
}

impl StudyCore {
    /// Runs `f` holding the output directory's lock: the one this core holds, or one taken
    /// for the call.
    fn writing<T>(
        &self,
        f: impl FnOnce() -> Result<T, gfsclik_study::StudyError>,
    ) -> Result<T, gfsclik_study::StudyError> {
        create_out(&self.study)?;
        let held = self
            .lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let _temporary = match *held {
            Some(_) => None,
            None => Some(StudyLock::acquire(&self.study.out)?),
        };
        f()
    }

    fn planned(&self, run_key: &str) -> PyResult<(PlannedRun, &study::Entry)> {
        let run = self
            .study
            .plan()
            .map_err(err)?
            .into_iter()
            .find(|p| p.run_key == run_key)
            .ok_or_else(|| {
                StudyError::new_err(format!("run key {run_key:?} is not a run of this study"))
            })?;
        let entry = self
            .study
            .entry(&run.optimizer)
            .ok_or_else(|| StudyError::new_err("plan names no entry (a bug)"))?;
        Ok((run, entry))
    }
}

/// An entry as `StudyCore.entries()` lists it (and a Python runner receives it).
fn entry_json(e: &study::Entry) -> Result<Value, gfsclik_study::StudyError> {
    Ok(json!({
        "id": e.id,
        "kind": e.kind().name(),
        "description": e.describe(),
        "table": e.table,
        "effective_config": e.effective_config,
        "spec": serde_json::to_value(&e.spec)?,
        "num_cpus": e.num_cpus,
        "plugin_identity": e.plugin_identity,
    }))
}

/// A planned run as `StudyCore.plan()` lists it (and a Python runner or executor receives it).
fn run_json(p: &PlannedRun, done: bool) -> Value {
    json!({
        "run_key": p.run_key,
        "optimizer": p.optimizer,
        "kind": p.kind.name(),
        "task": p.task,
        "scenario": p.scenario,
        "seed": p.seed,
        "train_instances": p.train_instances,
        "heldout_instances": p.heldout_instances,
        "done": done,
    })
}

/// The runner of `sb3` and `python` entries: a Python callable `train(entry, run)` (an element
/// of `entries()` and one of `plan()`) returning the run's output as JSON text
/// (`RunOutput`). What it raises is kept, and re-raised as is by the call that ran it.
struct PyRunner<'a> {
    train: &'a Py<PyAny>,
    raised: &'a std::sync::Mutex<Option<PyErr>>,
}

impl study::Runner for PyRunner<'_> {
    fn train(
        &self,
        entry: &study::Entry,
        run: &PlannedRun,
    ) -> gfsclik_study::Result<Option<study::RunOutput>> {
        let text = Python::attach(|py| -> PyResult<String> {
            let e = json_to_py(py, &entry_json(entry).map_err(err)?)?;
            let r = json_to_py(py, &run_json(run, false))?;
            self.train.call1(py, (e, r))?.extract::<String>(py)
        });
        match text {
            Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
                gfsclik_study::StudyError::invalid(format!(
                    "the output of run {} is invalid: {e}",
                    run.run_key
                ))
            }),
            Err(e) => {
                let message = Python::attach(|py| e.value(py).to_string());
                *self
                    .raised
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(e);
                Err(gfsclik_study::StudyError::invalid(format!(
                    "the runner of run {} raised: {message}",
                    run.run_key
                )))
            }
        }
    }
}

/// `repr(value)`, cut to 120 characters (a record's JSON is long), for a message.
fn short_repr(value: &Bound<'_, PyAny>) -> String {
    let text = value.repr().map_or_else(
        |_| "an object without a repr".to_string(),
        |r| r.to_string(),
    );
    match text.char_indices().nth(120) {
        Some((i, _)) => format!("{}…", &text[..i]),
        None => text,
    }
}

/// An executor written in Python: `executor(runs)` with `runs` the pending runs (as `plan()`
/// lists them) returns an iterator of `(run_key, "done", record_json, files, seconds)` or
/// `(run_key, "failed", message, {}, seconds)` tuples, one per run as it ends (`files`: paths
/// relative to the output directory → bytes). `KeyboardInterrupt` from it stops the loop as an
/// interrupt; any other exception is kept and re-raised once the loop has stopped. Between
/// runs the loop looks for signals, and for a `KeyboardInterrupt` the log raised
/// (`interrupted`), before it asks for the next run.
struct PyExecutor<'py, 'a> {
    py: Python<'py>,
    factory: Bound<'py, PyAny>,
    iter: Option<Bound<'py, pyo3::types::PyIterator>>,
    raised: Option<PyErr>,
    interrupted: &'a std::cell::Cell<bool>,
}

/// How [`study::Executor::next`] reports an interrupt: the loop stops, nothing more recorded.
fn interrupt() -> study::Finished {
    study::Finished {
        run_key: String::new(),
        end: study::RunEnd::Interrupted,
        seconds: 0.0,
    }
}

impl PyExecutor<'_, '_> {
    fn keep(&mut self, e: PyErr) -> gfsclik_study::StudyError {
        let message = e.value(self.py).to_string();
        self.raised = Some(e);
        gfsclik_study::StudyError::invalid(format!("the study's executor raised: {message}"))
    }

    fn finished(
        &self,
        item: &Bound<'_, PyAny>,
    ) -> PyResult<Result<study::Finished, gfsclik_study::StudyError>> {
        type Item<'a> = (String, String, String, Bound<'a, pyo3::types::PyDict>, f64);
        let Ok((run_key, how, payload, files, seconds)) = item.extract::<Item<'_>>() else {
            return Ok(Err(gfsclik_study::StudyError::invalid(format!(
                "the study's executor yielded {}: expected a tuple (run_key, \"done\" or \"failed\", the record's JSON or the error, {{path: bytes}}, seconds)",
                short_repr(item)
            ))));
        };
        let end = match how.as_str() {
            "done" => {
                let record: RunRecord = match serde_json::from_str(&payload) {
                    Ok(r) => r,
                    Err(e) => {
                        return Ok(Err(gfsclik_study::StudyError::invalid(format!(
                            "the record of run {run_key} is invalid: {e}"
                        ))))
                    }
                };
                let mut made = Vec::new();
                for (path, bytes) in files.iter() {
                    let (Ok(path), Ok(bytes)) = (
                        path.extract::<String>(),
                        bytes.cast::<pyo3::types::PyBytes>(),
                    ) else {
                        return Ok(Err(gfsclik_study::StudyError::invalid(format!(
                            "the executor's files of run {run_key} hold {}: {}: expected a path (str) and its bytes",
                            short_repr(&path),
                            short_repr(&bytes)
                        ))));
                    };
                    made.push(study::RunFile {
                        path: PathBuf::from(path),
                        bytes: bytes.as_bytes().to_vec(),
                    });
                }
                study::RunEnd::Done {
                    record: Box::new(record),
                    files: made,
                }
            }
            "failed" => study::RunEnd::Failed(payload),
            other => {
                return Ok(Err(gfsclik_study::StudyError::invalid(format!(
                "the executor said run {run_key} ended {other:?}: expected \"done\" or \"failed\""
            ))))
            }
        };
        Ok(Ok(study::Finished {
            run_key,
            end,
            seconds,
        }))
    }
}

impl study::Executor for PyExecutor<'_, '_> {
    fn start(&mut self, runs: &[PlannedRun]) -> gfsclik_study::Result<()> {
        let list = PyList::empty(self.py);
        let made = (|| -> PyResult<Bound<'_, pyo3::types::PyIterator>> {
            for p in runs {
                list.append(json_to_py(self.py, &run_json(p, false))?)?;
            }
            self.factory.call1((list,))?.try_iter()
        })();
        match made {
            Ok(iter) => {
                self.iter = Some(iter);
                Ok(())
            }
            Err(e) => Err(self.keep(e)),
        }
    }

    fn next(&mut self) -> gfsclik_study::Result<Option<study::Finished>> {
        // A Ctrl-C that came while the loop recorded the last run stops it here, before the
        // executor starts another.
        if let Err(e) = self.py.check_signals() {
            if !e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(self.py) {
                return Err(self.keep(e));
            }
            self.interrupted.set(true);
        }
        if self.interrupted.get() {
            return Ok(Some(interrupt()));
        }
        let Some(iter) = self.iter.as_mut() else {
            return Ok(None);
        };
        let item = match iter.next() {
            None => return Ok(None),
            Some(item) => item,
        };
        let item = match item {
            Ok(item) => item,
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(self.py) => {
                return Ok(Some(interrupt()))
            }
            Err(e) => return Err(self.keep(e)),
        };
        match self.finished(&item) {
            Ok(Ok(f)) => Ok(Some(f)),
            Ok(Err(e)) => Err(e),
            Err(e) => Err(self.keep(e)),
        }
    }
}

#[pymethods]
impl StudyCore {
    /// Loads the study file at `path`; `out` overrides its output directory.
    #[new]
    #[pyo3(signature = (path, out=None))]
    fn new(path: PathBuf, out: Option<PathBuf>) -> PyResult<Self> {
        let mut study = Study::load(&path).map_err(err)?;
        if let Some(out) = out {
            study.out = out;
        }
        Ok(Self {
            study,
            lock: std::sync::Mutex::new(None),
        })
    }

    /// The study whose file text is `text` (TOML), as if read from `path` (which anchors its
    /// relative paths and need not exist): how a cluster worker that lacks the study file
    /// gets the same study as the driver.
    #[staticmethod]
    #[pyo3(signature = (path, text, out=None))]
    fn from_text(path: PathBuf, text: &str, out: Option<PathBuf>) -> PyResult<Self> {
        let mut study = Study::from_toml(&path, text).map_err(err)?;
        if let Some(out) = out {
            study.out = out;
        }
        Ok(Self {
            study,
            lock: std::sync::Mutex::new(None),
        })
    }

    /// The study's name.
    #[getter]
    fn name(&self) -> &str {
        &self.study.name
    }

    /// The study file.
    #[getter]
    fn path(&self) -> String {
        self.study.path.display().to_string()
    }

    /// The output directory.
    #[getter]
    fn out(&self) -> String {
        self.study.out.display().to_string()
    }

    /// Closed-loop episodes per run.
    #[getter]
    fn budget(&self) -> u64 {
        self.study.budget
    }

    /// The benchmark tasks.
    #[getter]
    fn tasks(&self) -> Vec<String> {
        self.study.tasks.iter().map(ToString::to_string).collect()
    }

    /// Monte Carlo trajectories in the `paper` task's held-out set.
    #[getter]
    fn monte_carlo(&self) -> usize {
        self.study.monte_carlo
    }

    /// The testing scenario.
    #[getter]
    fn test_scenario(&self) -> String {
        self.study.test_scenario.to_string()
    }

    /// The hash recorded on the leaderboard.
    #[getter]
    fn config_hash(&self) -> String {
        self.study.config_hash()
    }

    /// The environment configuration as JSON (what the envs' `config` accepts).
    #[getter]
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.study.config).map_err(|e| err(e.into()))
    }

    /// Every entry: `id`, `kind`, `description`, `table` (as written, with `kind` filled in),
    /// `effective_config`, and `spec`: the entry typed and checked by the study crate, every
    /// default filled in (a plugin's `plugin`; an SB3 entry's `reward`, `policy`,
    /// `hyperparameters`, `n_envs`; a Python entry's `config`), and `num_cpus` (CPUs one run
    /// asks a cluster for), and `plugin_identity`: for a plugin loaded from a library file its
    /// name, ABI version and content hash (such a run executes in a process of its own), `None`
    /// for a bundled optimizer and the other kinds.
    fn entries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for e in &self.study.entries {
            list.append(json_to_py(py, &entry_json(e).map_err(err)?)?)?;
        }
        Ok(list)
    }

    /// Every planned run: `run_key`, `optimizer`, `kind`, `task`, `scenario` (what it trains
    /// on: the `paper` task's training scenario, or `<task>/train`), `seed`,
    /// `train_instances` and `heldout_instances` (the scenario names of its two sets, in the
    /// order a policy's per-instance evaluation must follow) and `done` (recorded in the
    /// output directory's `runs.jsonl`).
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let file = self.study.open_records().map_err(err)?;
        let list = PyList::empty(py);
        for p in self.study.plan().map_err(err)? {
            let done = file.get(&p.run_key).is_some();
            list.append(json_to_py(py, &run_json(&p, done))?)?;
        }
        Ok(list)
    }

    /// Fails (StudyError) unless the output directory has a `runs.jsonl` (the study crate's
    /// `Study::require_records`): what a report of the records alone (`run_study(...,
    /// report_only=True)`, `--report-only`) checks before it creates or writes anything.
    fn require_records(&self) -> PyResult<()> {
        self.study.require_records().map_err(err)
    }

    /// Records in `runs.jsonl` that belong to no run of this study.
    fn foreign_records(&self) -> PyResult<usize> {
        let file = self.study.open_records().map_err(err)?;
        study::foreign_records(&self.study, &file).map_err(err)
    }

    /// Executes planned run `run_key` and records nothing: its entry's runner trains it (a
    /// plugin entry in Rust; an `sb3` or `python` entry by `train(entry, run)`, which returns
    /// the run's output as JSON text), then its solution is evaluated. Every part in Rust runs
    /// with the interpreter released and sees Ctrl-C within about an episode
    /// (`KeyboardInterrupt`, nothing returned). Returns the record as JSON text: the unit
    /// every executor of `python -m gfsclik.bench` runs, here or on a worker. What `train`
    /// raises is raised as is.
    #[pyo3(signature = (run_key, train=None, progress=false))]
    fn execute_run(
        &self,
        py: Python<'_>,
        run_key: &str,
        train: Option<Py<PyAny>>,
        progress: bool,
    ) -> PyResult<String> {
        let (run, entry) = self.planned(run_key)?;
        let study = &self.study;
        let output = if entry.kind() == EntryKind::Plugin {
            None
        } else {
            let Some(train) = train else {
                return Err(StudyError::new_err(format!(
                    "run {run_key} is of a {} entry: expected its runner `train`",
                    run.kind.name()
                )));
            };
            // Python trains on this thread, where Ctrl-C raises in its code.
            let raised = std::sync::Mutex::new(None);
            let runner = PyRunner {
                train: &train,
                raised: &raised,
            };
            let sink = progress_sink(progress);
            let never = AtomicBool::new(false);
            let trained = study.train_run(
                &Evaluator::new(study),
                &run,
                Some(&runner),
                sink.as_ref(),
                &never,
            );
            if let Some(e) = raised
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .take()
            {
                return Err(e);
            }
            Some(
                trained
                    .map_err(err)?
                    .ok_or_else(|| err(gfsclik_study::StudyError::Interrupted))?,
            )
        };
        // The Rust part (a plugin's training, every evaluation), stopped by Ctrl-C.
        let record = stoppable(py, |stop| {
            let evaluator = Evaluator::until(study, stop);
            let sink = progress_sink(progress);
            match output {
                None => study
                    .execute_run(&evaluator, &run, None, sink.as_ref(), stop)?
                    .ok_or(gfsclik_study::StudyError::Interrupted),
                Some(output) => study.finish_planned_run(&evaluator, &run, output, sink.as_ref()),
            }
        })?;
        serde_json::to_string(&record).map_err(|e| err(e.into()))
    }

    /// **The study loop** (`Study::run_pending`, the one `gfsclik bench` runs): the pending runs
    /// of the entries `only` (every entry when empty) go to `executor` (see below), and each
    /// record it hands back is checked and appended to `runs.jsonl` here, the one writer; a
    /// failed run becomes a failure line; `log(line)` gets a line per finished run.
    ///
    /// `executor(runs)`, with `runs` the pending runs as `plan()` lists them, returns an
    /// iterator of `(run_key, "done", record_json, files, seconds)` or `(run_key, "failed",
    /// message, {}, seconds)`, one per run as it ends (`files`: paths relative to the output
    /// directory → bytes, written atomically before the record). `KeyboardInterrupt` stops
    /// the loop; any other exception is raised once it has stopped. Ctrl-C stops it too,
    /// wherever it comes: in the executor or the log, or while a run is recorded (the loop
    /// looks for signals before it asks for the next run); a run is recorded whole or not at
    /// all, and `interrupted` says so.
    ///
    /// Returns `{"ran": n, "interrupted": bool, "failed": [{"run_key", "optimizer",
    /// "scenario", "seed", "error"}, ...]}`. The board is not written (`report()`).
    #[pyo3(signature = (executor, only=Vec::new(), log=None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        executor: Bound<'py, PyAny>,
        only: Vec<String>,
        log: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let interrupted = std::cell::Cell::new(false);
        let mut ex = PyExecutor {
            py,
            factory: executor,
            iter: None,
            raised: None,
            interrupted: &interrupted,
        };
        let mut log_error: Option<PyErr> = None;
        let result = self.writing(|| {
            let mut file = self.study.open_records()?;
            let selected = |id: &str| only.is_empty() || only.iter().any(|o| o == id);
            let todo = self.study.pending(&file, &selected)?;
            let mut line = |text: &str| {
                if let Some(log) = &log {
                    match log.call1((text,)) {
                        // Ctrl-C while the log ran: the loop stops before the next run.
                        Err(e) if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) => {
                            interrupted.set(true);
                        }
                        Err(e) => {
                            log_error.get_or_insert(e);
                        }
                        Ok(_) => {}
                    }
                }
            };
            self.study.run_pending(&mut file, &todo, &mut ex, &mut line)
        });
        if let Some(e) = ex.raised.take().or(log_error) {
            return Err(e);
        }
        let report = result.map_err(err)?;
        let failed: Vec<Value> = report
            .failed
            .iter()
            .map(|f| {
                json!({
                    "run_key": f.run_key,
                    "optimizer": f.optimizer,
                    "scenario": f.scenario,
                    "seed": f.seed,
                    "error": f.error,
                })
            })
            .collect();
        json_to_py(
            py,
            &json!({"ran": report.ran, "interrupted": report.interrupted, "failed": failed}),
        )
    }

    /// Completes the records of the entries `only` (every entry when empty) with the
    /// evaluation the study asks for and they lack (the `zero_shot` evaluation of a genome made
    /// before the study had `zero_shot`; `Study::complete_records`), in place and atomically.
    /// Returns how many records were completed. Ctrl-C stops it within about an episode
    /// (`KeyboardInterrupt`); the file is rewritten atomically, so it is whole: as it was, or
    /// completed.
    #[pyo3(signature = (only=Vec::new(), progress=false))]
    fn complete_records(
        &self,
        py: Python<'_>,
        only: Vec<String>,
        progress: bool,
    ) -> PyResult<usize> {
        stoppable(py, |stop| {
            self.writing(|| {
                let evaluator = Evaluator::until(&self.study, stop);
                let mut file = self.study.open_records()?;
                let selected = |id: &str| only.is_empty() || only.iter().any(|o| o == id);
                let sink = progress_sink(progress);
                self.study
                    .complete_records(&evaluator, &mut file, &selected, sink.as_ref())
            })
        })
    }

    /// Builds the leaderboard from the records, writes `leaderboard.json`, `LEADERBOARD.md` and
    /// the figures atomically, and returns the board as JSON text. Ctrl-C stops it within
    /// about an episode (`KeyboardInterrupt`); the files are written together and atomically,
    /// so they are as they were, or the new board.
    fn report(&self, py: Python<'_>) -> PyResult<String> {
        let study = &self.study;
        stoppable(py, |stop| {
            self.writing(|| {
                let file = study.open_records()?;
                let evaluator = Evaluator::until(study, stop);
                let board = leaderboard::build(study, &file, &evaluator, git_provenance(study))?;
                board_report::write(study, &board)?;
                Ok(serde_json::to_string(&board)?)
            })
        })
    }

    /// Takes the output directory's single-writer lock (creating the directory) and keeps it
    /// until `release_lock` or until this object is freed; a no-op when it is already held.
    /// Raises StudyError when another writer holds it.
    fn acquire_lock(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| {
            create_out(&self.study)?;
            let mut held = self
                .lock
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if held.is_none() {
                *held = Some(StudyLock::acquire(&self.study.out)?);
            }
            Ok(())
        })
        .map_err(err)
    }

    /// Releases the lock taken by `acquire_lock` (a no-op when it is not held).
    fn release_lock(&self) {
        let mut held = self
            .lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        *held = None;
    }

    /// Fails (StudyError) unless the board in the output directory is current.
    fn check(&self) -> PyResult<String> {
        leaderboard::check(&self.study).map_err(err)
    }

    /// Fails (StudyError) unless records and board equal those in `other` (wall times aside).
    fn compare(&self, other: PathBuf) -> PyResult<String> {
        study::compare_outputs(&self.study, &other).map_err(err)
    }

    /// The study's whole identity (what the config hash covers), as JSON text.
    fn identity(&self) -> String {
        let v: Value = self.study.identity();
        v.to_string()
    }
}

/// The leaderboard's two-sided rank-sum test of `x` against `y`: `{"u", "p_value", "method"}`
/// (exact without ties, else the normal approximation with tie and continuity corrections).
#[pyfunction]
fn rank_sum<'py>(py: Python<'py>, x: Vec<f64>, y: Vec<f64>) -> PyResult<Bound<'py, PyAny>> {
    if x.iter().chain(&y).any(|v| !v.is_finite()) {
        return Err(StudyError::new_err("rank_sum: the samples must be finite"));
    }
    let t = gfsclik_study::stats::rank_sum(&x, &y)
        .ok_or_else(|| StudyError::new_err("rank_sum: both samples must be non-empty"))?;
    let v = json!({"u": t.u, "p_value": t.p_value, "method": t.method});
    json_to_py(py, &v)
}

/// One `[[optimizers]]` entry (as JSON) parsed and checked by the study crate exactly as a
/// study file's entry is, plugins resolved against `dir` (default: the working directory):
/// the typed entry with its defaults filled in (`StudyCore.entries()`'s `spec`). A bad entry
/// raises `ConfigError`.
#[pyfunction]
#[pyo3(signature = (entry_json, dir = None))]
fn check_entry<'py>(
    py: Python<'py>,
    entry_json: &str,
    dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let value: Value = serde_json::from_str(entry_json)
        .map_err(|e| ConfigError::new_err(format!("an optimizer entry is not JSON: {e}")))?;
    let dir = dir.unwrap_or_else(|| PathBuf::from("."));
    let (entry, _) =
        study::Entry::parse(&value, &dir).map_err(|e| ConfigError::new_err(e.chain()))?;
    let spec = serde_json::to_value(&entry.spec).map_err(|e| err(e.into()))?;
    json_to_py(py, &spec)
}

/// A number as every report, board and progress message of the project writes it (the study
/// crate's `text::num`: about 6 significant digits, `6.50001e15` for large ones), so that the
/// Python runner's text board reads like `gfsclik bench`'s.
#[pyfunction]
fn format_number(value: f64) -> String {
    gfsclik_study::text::num(value)
}

/// The short text board `gfsclik bench` prints, from a board's JSON (`StudyCore.report()`):
/// the one rendering of it, so both runners print the same text.
#[pyfunction]
fn board_text(board_json: &str) -> PyResult<String> {
    let board: leaderboard::Leaderboard = serde_json::from_str(board_json)
        .map_err(|e| StudyError::new_err(format!("not a leaderboard: {e}")))?;
    Ok(board_report::board_text(&board))
}

/// The line a study prints when one of its `total` runs finishes: `[done/total] done: what (run
/// 12 s; elapsed 3 min 05 s, ETA 41 min)` (the study crate's `progress::run_done_line`, as
/// `gfsclik bench` prints it).
#[pyfunction]
fn run_done_line(done: usize, total: usize, what: &str, run_s: f64, elapsed_s: f64) -> String {
    gfsclik_study::progress::run_done_line(done, total, what, run_s, elapsed_s)
}

/// The failure recorded for a run executed in a process of its own (a plugin library's) that
/// was still running at the per-run time limit of `limit_s` seconds and was ended
/// (`study::run::time_limit_failure`, the words of `gfsclik bench`).
#[pyfunction]
fn time_limit_failure(limit_s: u64) -> String {
    study::run::time_limit_failure(limit_s)
}

/// The failure recorded for a run executed in a process of its own whose process ended without
/// an outcome: killed by `signal`, or exited with status `code` (`study::run::process_failure`,
/// the words of `gfsclik bench`).
#[pyfunction]
#[pyo3(signature = (signal=None, code=None))]
fn process_failure(signal: Option<i32>, code: Option<i32>) -> String {
    study::run::process_failure(signal, code)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StudyCore>()?;
    m.add_function(wrap_pyfunction!(board_text, m)?)?;
    m.add_function(wrap_pyfunction!(check_entry, m)?)?;
    m.add_function(wrap_pyfunction!(rank_sum, m)?)?;
    m.add_function(wrap_pyfunction!(format_number, m)?)?;
    m.add_function(wrap_pyfunction!(run_done_line, m)?)?;
    m.add_function(wrap_pyfunction!(time_limit_failure, m)?)?;
    m.add_function(wrap_pyfunction!(process_failure, m)?)?;
    m.add(
        "STUDY_FILE_EXAMPLE",
        gfsclik_study::spec::STUDY_FILE_EXAMPLE,
    )?;
    Ok(())
}
