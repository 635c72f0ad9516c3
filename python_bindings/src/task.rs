//! Benchmark tasks from Python: `tasks` (every task's sets and instance names),
//! `evaluate_task` (the set fitness of many genomes, like `evaluate_batch`),
//! `evaluate_task_instances` (their per-instance metrics) and `task_evaluation` (a solution
//! whose episodes were run in Python, e.g. a per-step policy, against plain CLIK on a set: the
//! study crate's `task::evaluate_set`, the evaluation every genome gets).
//!
//! A set costs one plain-CLIK episode per instance (more with rejections) to build, so up to
//! [`MAX_CACHED_SETS`] sets are kept (keyed by the whole config; the least recently used dropped
//! first) in the module's one cache, [`sets`], which the envs share: an optimizer calling
//! `evaluate_task` every generation builds its training set once.

use crate::convert;
use crate::errors::{Error, GfsClikError, Result};
use crate::model::{batch_genomes, load_config, NameArg};
use gfsclik_env::config::Config;
use gfsclik_env::control::FuzzyScheduler;
use gfsclik_env::episode;
use gfsclik_env::genome::Genome;
use gfsclik_env::gym::{SharedSets, MAX_SHARED_SETS};
use gfsclik_env::task::{self, Split, TaskName, TaskSet};
use gfsclik_study::record::EpisodeMetrics;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use std::sync::{Arc, OnceLock};

/// Most task sets kept between calls: the core's [`MAX_SHARED_SETS`] (a held-out set of 201
/// instances holds ~40 MB of prepared references).
pub const MAX_CACHED_SETS: usize = MAX_SHARED_SETS;

/// The module's one cache of task sets, shared by these functions and the envs
/// (`GenomeEnvCore`, `ScheduleEnvCore`): the core's [`SharedSets`].
pub(crate) fn sets() -> &'static SharedSets {
    static SETS: OnceLock<SharedSets> = OnceLock::new();
    SETS.get_or_init(|| SharedSets::with_capacity(MAX_CACHED_SETS))
}

/// Split `split` of `task` under `cfg`, built without the interpreter, or the cached one.
pub(crate) fn task_set(
    py: Python<'_>,
    cfg: &Config,
    task: TaskName,
    split: Split,
) -> Result<Arc<TaskSet>> {
    // Interruptible: a large set takes a minute to build.
    let set = crate::signals::interruptible(py, |stop| {
        match sets().get_or_build_until(cfg, task, split, stop) {
            Err(gfsclik_env::EnvError::Stopped) => None,
            other => Some(other),
        }
    })?;
    Ok(set?)
}

/// Parses the `task` and `split` arguments (errors name the value and the accepted forms).
pub(crate) fn task_and_split(task: &NameArg, split: &NameArg) -> Result<(TaskName, Split)> {
    let forms = "`paper`, `paths`, `paths-accurate`, `payload`, `conveyor`, `noisy`, `saturated` or `disturbed`";
    let task: TaskName = task.get("task", forms)?.parse()?;
    let split: Split = split
        .get("split", "`train`, `heldout` or `heldout-ood`")?
        .parse()?;
    Ok((task, split))
}

/// The arguments of `evaluate_task` and `evaluate_task_instances`: the genomes, the config and
/// the set.
fn batch_on_set(
    py: Python<'_>,
    genomes: &Bound<'_, PyAny>,
    task: &NameArg,
    split: &NameArg,
    config: Option<&Bound<'_, PyAny>>,
    normalized: bool,
) -> Result<(Vec<Genome>, Config, Arc<TaskSet>)> {
    let (task, split) = task_and_split(task, split)?;
    let genomes = batch_genomes(genomes, normalized)?;
    let cfg = load_config(config)?;
    let set = task_set(py, &cfg, task, split)?;
    Ok((genomes, cfg, set))
}

fn metrics_dict<'py>(py: Python<'py>, m: &EpisodeMetrics) -> Result<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fitness", m.fitness)?;
    d.set_item("effort", m.effort)?;
    d.set_item("rmse", m.rmse)?;
    d.set_item("joint_limit_violated", m.joint_limit_violated)?;
    d.set_item("tracking_limit_exceeded", m.tracking_limit_exceeded)?;
    Ok(d)
}

/// Every benchmark task under a configuration: a list of dicts ``{"task", "description",
/// "train_count", "heldout_count", "train", "heldout", "definition_hash"}``, where ``train``
/// and ``heldout`` are the instance names in set order (each a scenario name that
/// :func:`simulate`, ``reset(options={"scenario": ...})`` and the CLI accept) and
/// ``definition_hash`` the hash of the task's definition kept in study records; the tasks with
/// plant and sensor effects (``noisy``, ``saturated``, ``disturbed``) also have
/// ``"heldout_ood_count"`` and ``"heldout_ood"``, their set drawn outside the training ranges.
/// Nothing is built (the names do not need the instances).
///
/// Args:
///     config: ``None``, a dict of config sections, or a ``.toml``/``.json`` path (its
///         ``[tasks]`` section sets the sizes, seeds and ranges).
#[pyfunction]
#[pyo3(signature = (config=None), text_signature = "(config=None)")]
fn tasks<'py>(py: Python<'py>, config: Option<&Bound<'py, PyAny>>) -> Result<Bound<'py, PyList>> {
    let cfg = load_config(config)?;
    let out = PyList::empty(py);
    for t in TaskName::ALL {
        let d = PyDict::new(py);
        d.set_item("task", t.as_str())?;
        d.set_item("description", t.description())?;
        let ood = t
            .has_ood()
            .then_some((Split::HeldoutOod, "heldout_ood", "heldout_ood_count"));
        for (split, key, count_key) in [
            Some((Split::Train, "train", "train_count")),
            Some((Split::Heldout, "heldout", "heldout_count")),
            ood,
        ]
        .into_iter()
        .flatten()
        {
            let names: Vec<String> = task::ids(&cfg, t, split)
                .iter()
                .map(ToString::to_string)
                .collect();
            d.set_item(count_key, names.len())?;
            d.set_item(key, names)?;
        }
        d.set_item(
            "definition_hash",
            gfsclik_study::task::definition_hash(&cfg, t)?,
        )?;
        out.append(d)?;
    }
    Ok(out)
}

/// The set fitness of every genome on a task's set, in order: a float64 array of shape
/// ``(n,)``; genome k's value is the mean over the set's N instances of its episode's J (eq. 15),
/// so one genome costs N closed-loop episodes.
///
/// Batched like :func:`evaluate_batch`: every (genome, instance) episode runs in parallel on
/// rayon's pool with the interpreter released; the means are summed in instance order, so the
/// values do not depend on the thread count, and equal the mean of
/// ``simulate(name, "gfs", g).fitness`` over the instance names of :func:`tasks`. The set is
/// built on first use and kept (up to 8 sets, the least recently used dropped first).
///
/// Args:
///     genomes: an ``(n, 62)`` real array or a sequence of :class:`Genome` objects (or of
///         62-value vectors), as :func:`evaluate_batch`.
///     task: ``"paper"``, ``"paths"``, ``"paths-accurate"``, ``"payload"`` or
///         ``"conveyor"``.
///     split: ``"train"`` (what an optimizer trains on) or ``"heldout"`` (what its solution is
///         scored on).
///     config: ``None``, a dict of config sections, or a ``.toml``/``.json`` path.
///     normalized: read numeric rows as points of ``[-1, 1]^62``.
///
/// Raises:
///     GenomeError: a bad array or genome (naming its row). ConfigError: an unknown task or
///         split, or a bad config (e.g. ``tasks.paths.train_count = 0``), naming the value.
#[pyfunction]
#[pyo3(
    signature = (genomes, task, split=NameArg::of("train"), config=None, normalized=false),
    text_signature = "(genomes, task, split='train', config=None, normalized=False)"
)]
fn evaluate_task<'py>(
    py: Python<'py>,
    genomes: &Bound<'py, PyAny>,
    task: NameArg,
    split: NameArg,
    config: Option<&Bound<'py, PyAny>>,
    normalized: bool,
) -> Result<Bound<'py, PyArray1<f64>>> {
    let (genomes, _, set) = batch_on_set(py, genomes, &task, &split, config, normalized)?;
    let fitness = crate::signals::interruptible(py, |stop| set.fitness_of_until(&genomes, stop))?;
    Ok(fitness.into_pyarray(py))
}

/// The per-instance metrics of every genome on a task's set: a list (one per genome) of lists
/// (one per instance, in set order) of dicts ``{"fitness", "effort", "rmse",
/// "joint_limit_violated", "tracking_limit_exceeded"}`` (the metrics studies record). The mean
/// of a genome's ``fitness`` values is its :func:`evaluate_task` value, bit for bit, and a
/// genome's list is what :func:`task_evaluation` takes. Arguments and errors as
/// :func:`evaluate_task`.
#[pyfunction]
#[pyo3(
    signature = (genomes, task, split=NameArg::of("train"), config=None, normalized=false),
    text_signature = "(genomes, task, split='train', config=None, normalized=False)"
)]
fn evaluate_task_instances<'py>(
    py: Python<'py>,
    genomes: &Bound<'py, PyAny>,
    task: NameArg,
    split: NameArg,
    config: Option<&Bound<'py, PyAny>>,
    normalized: bool,
) -> Result<Bound<'py, PyList>> {
    let (genomes, cfg, set) = batch_on_set(py, genomes, &task, &split, config, normalized)?;
    let n = set.len();
    let results = genomes.len().saturating_mul(n);
    let most = gfsclik_study::limits::MAX_INSTANCE_RESULTS;
    if results > most {
        return Err(Error::Py(crate::errors::GenomeError::new_err(format!(
            "invalid argument `genomes`: {} genomes × {n} instances = {results} results; \
             expected at most {most} per call (docs/LIMITS.md): split the batch",
            genomes.len()
        ))));
    }
    let gain_scale = cfg.scheduler.gain_scale;
    let runs: Vec<EpisodeMetrics> = crate::signals::interruptible(py, |stop| {
        (0..results)
            .into_par_iter()
            .map(|k| {
                if stop.load(std::sync::atomic::Ordering::Relaxed) {
                    return None;
                }
                let mut s = FuzzyScheduler::new(genomes[k / n].clone(), gain_scale);
                let result = episode::run(&set.instances[k % n].prepared, &mut s, false);
                Some(EpisodeMetrics::from(&result))
            })
            .collect::<Option<Vec<_>>>()
    })?;
    let out = PyList::empty(py);
    for genome_runs in runs.chunks(n) {
        let row = PyList::empty(py);
        for m in genome_runs {
            row.append(metrics_dict(py, m)?)?;
        }
        out.append(row)?;
    }
    Ok(out)
}

/// A solution against plain CLIK on a task's set, from its per-instance metrics (one dict
/// ``{"fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded"}`` per
/// instance, in set order: an episode's ``episode_result`` info, or a row of
/// :func:`evaluate_task_instances`): the dict of the study crate's ``SetEvaluation`` — ``task``,
/// ``split``, ``count``, ``mean_fitness``, ``clik_mean_fitness``, ``median_effort_ratio``,
/// ``median_rmse_ratio``, ``effort_lower``, ``rmse_better``, ``fitness_better``,
/// ``violations``, ``clik_violations`` — exactly what a genome's evaluation on the set gives
/// (``gfsclik evaluate --task``, the studies). Extra keys of a dict are ignored.
///
/// Raises:
///     ConfigError: an unknown task or split, a bad config. StudyError: not one result per
///         instance, a missing key, or a non-finite or negative number (naming the instance).
#[pyfunction]
#[pyo3(
    signature = (task, split, per_instance_metrics, config=None),
    text_signature = "(task, split, per_instance_metrics, config=None)"
)]
fn task_evaluation<'py>(
    py: Python<'py>,
    task: NameArg,
    split: NameArg,
    per_instance_metrics: &Bound<'py, PyAny>,
    config: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let (task, split) = task_and_split(&task, &split)?;
    let items = per_instance_metrics.try_iter().map_err(|_| {
        crate::errors::config_error(
            "per_instance_metrics",
            "a non-iterable",
            "a list of one metrics dict per instance",
        )
    })?;
    let mut metrics = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item?;
        let field = |key: &str| -> Result<Bound<'py, PyAny>> {
            item.get_item(key).map_err(|_| {
                Error::Study(gfsclik_study::StudyError::invalid(format!(
                    "per_instance_metrics[{i}] has no `{key}`: expected a dict with fitness, \
                     effort, rmse, joint_limit_violated and tracking_limit_exceeded"
                )))
            })
        };
        let num = |key: &str| -> Result<f64> {
            field(key)?.extract::<f64>().map_err(|_| {
                Error::Study(gfsclik_study::StudyError::invalid(format!(
                    "per_instance_metrics[{i}][{key:?}] is not a number"
                )))
            })
        };
        let flag = |key: &str| -> Result<bool> {
            field(key)?.extract::<bool>().map_err(|_| {
                Error::Study(gfsclik_study::StudyError::invalid(format!(
                    "per_instance_metrics[{i}][{key:?}] is not a bool"
                )))
            })
        };
        metrics.push(EpisodeMetrics {
            fitness: num("fitness")?,
            effort: num("effort")?,
            rmse: num("rmse")?,
            joint_limit_violated: flag("joint_limit_violated")?,
            tracking_limit_exceeded: flag("tracking_limit_exceeded")?,
        });
    }
    let cfg = load_config(config)?;
    let set = task_set(py, &cfg, task, split)?;
    let evaluation = gfsclik_study::task::evaluate_set(&set, &metrics)?;
    let value = serde_json::to_value(&evaluation).map_err(|e| {
        Error::Py(GfsClikError::new_err(format!(
            "cannot serialize an evaluation (a bug): {e}"
        )))
    })?;
    Ok(convert::json_to_py(py, &value)?)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_task, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_task_instances, m)?)?;
    m.add_function(wrap_pyfunction!(task_evaluation, m)?)?;
    m.add("MAX_CACHED_TASK_SETS", MAX_CACHED_SETS)?;
    m.add(
        "MAX_INSTANCE_RESULTS",
        gfsclik_study::limits::MAX_INSTANCE_RESULTS,
    )?;
    Ok(())
}
