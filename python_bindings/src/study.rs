//! `StudyCore`: the study runner of `gfsclik bench` (the `gfsclik-study` crate), for
//! `python -m gfsclik.bench`. Rust parses and checks the study file, plans the runs and their
//! keys, runs plugin entries, evaluates every solution, keeps the record file and writes the
//! leaderboard; Python runs only the SB3 and Python ask/tell entries and hands their output
//! back as JSON ([`gfsclik_study::RunOutput`]).

use crate::convert::json_to_py;
use crate::errors::{study_error, ConfigError, StudyError};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_study::lock::StudyLock;
use gfsclik_study::progress::{DecileLines, Progress, Silent};
use gfsclik_study::report::{self as board_report, git_provenance};
use gfsclik_study::{
    self as study, leaderboard, EntryKind, Evaluator, PlannedRun, RecordFile, Study,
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

    fn planned(&self, run_key: &str) -> PyResult<(PlannedRun, &study::Entry, ScenarioId)> {
        let run = self
            .study
            .plan()
            .into_iter()
            .find(|p| p.run_key == run_key)
            .ok_or_else(|| {
                StudyError::new_err(format!("run key {run_key:?} is not a run of this study"))
            })?;
        let entry = self
            .study
            .entry(&run.optimizer)
            .ok_or_else(|| StudyError::new_err("plan names no entry (a bug)"))?;
        let scenario: ScenarioId = run
            .scenario
            .parse()
            .map_err(|e: gfsclik_env::EnvError| StudyError::new_err(e.to_string()))?;
        Ok((run, entry, scenario))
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

    /// Monte Carlo trajectories per evaluation.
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
    /// `hyperparameters`; a Python entry's `config`).
    fn entries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for e in &self.study.entries {
            let spec = serde_json::to_value(&e.spec).map_err(|e| err(e.into()))?;
            let v = json!({
                "id": e.id,
                "kind": e.kind().name(),
                "description": e.describe(),
                "table": e.table,
                "effective_config": e.effective_config,
                "spec": spec,
            });
            list.append(json_to_py(py, &v)?)?;
        }
        Ok(list)
    }

    /// Every planned run: `run_key`, `optimizer`, `kind`, `scenario`, `seed` and `done`
    /// (recorded in the output directory's `runs.jsonl`).
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let file = RecordFile::open(&self.study.out).map_err(err)?;
        let list = PyList::empty(py);
        for p in self.study.plan() {
            let v = json!({
                "run_key": p.run_key,
                "optimizer": p.optimizer,
                "kind": p.kind.name(),
                "scenario": p.scenario,
                "seed": p.seed,
                "done": file.get(&p.run_key).is_some(),
            });
            list.append(json_to_py(py, &v)?)?;
        }
        Ok(list)
    }

    /// Records in `runs.jsonl` that belong to no run of this study.
    fn foreign_records(&self) -> PyResult<usize> {
        let file = RecordFile::open(&self.study.out).map_err(err)?;
        Ok(study::foreign_records(&self.study, &file))
    }

    /// Runs plugin run `run_key` (the interpreter is released) and records it. Returns the
    /// record as JSON text.
    #[pyo3(signature = (run_key, progress=false))]
    fn run_plugin(&self, py: Python<'_>, run_key: &str, progress: bool) -> PyResult<String> {
        let (run, entry, scenario) = self.planned(run_key)?;
        if run.kind != EntryKind::Plugin {
            return Err(StudyError::new_err(format!(
                "run {run_key} is of a {} entry, not a plugin",
                run.kind.name()
            )));
        }
        let study = &self.study;
        py.detach(|| {
            self.writing(|| {
                let mut file = RecordFile::open(&study.out)?;
                let evaluator = Evaluator::new(study);
                let stop = AtomicBool::new(false);
                let sink = progress_sink(progress);
                let record = study
                    .run_plugin(&evaluator, entry, &scenario, run.seed, sink.as_ref(), &stop)?
                    .ok_or(gfsclik_study::StudyError::Interrupted)?;
                let text = serde_json::to_string(&record)?;
                file.append(record)?;
                Ok(text)
            })
        })
        .map_err(err)
    }

    /// Evaluates a Python runner's output (JSON of `RunOutput`, see docs/STUDIES.md) for run
    /// `run_key` and records it. Returns the record as JSON text.
    #[pyo3(signature = (run_key, output_json, progress=false))]
    fn finish_run(
        &self,
        py: Python<'_>,
        run_key: &str,
        output_json: &str,
        progress: bool,
    ) -> PyResult<String> {
        let (run, entry, scenario) = self.planned(run_key)?;
        let output: study::RunOutput = serde_json::from_str(output_json).map_err(|e| {
            StudyError::new_err(format!("the output of run {run_key} is invalid: {e}"))
        })?;
        let study = &self.study;
        py.detach(|| {
            self.writing(|| {
                let mut file = RecordFile::open(&study.out)?;
                let evaluator = Evaluator::new(study);
                let sink = progress_sink(progress);
                let record = study.finish_run(
                    &evaluator,
                    entry,
                    &scenario,
                    run.seed,
                    output,
                    sink.as_ref(),
                )?;
                let text = serde_json::to_string(&record)?;
                file.append(record)?;
                Ok(text)
            })
        })
        .map_err(err)
    }

    /// Builds the leaderboard from the records, writes `leaderboard.json`, `LEADERBOARD.md` and
    /// `convergence.svg` atomically, and returns the board as JSON text.
    fn report(&self, py: Python<'_>) -> PyResult<String> {
        let study = &self.study;
        py.detach(|| {
            self.writing(|| {
                let file = RecordFile::open(&study.out)?;
                let evaluator = Evaluator::new(study);
                let board = leaderboard::build(study, &file, &evaluator, git_provenance(study))?;
                board_report::write(study, &board)?;
                Ok(serde_json::to_string(&board)?)
            })
        })
        .map_err(err)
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

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StudyCore>()?;
    m.add_function(wrap_pyfunction!(check_entry, m)?)?;
    m.add_function(wrap_pyfunction!(rank_sum, m)?)?;
    Ok(())
}
