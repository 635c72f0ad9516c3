//! The Python face of the native vector environments: `GenomeVectorCore` and
//! `ScheduleVectorCore` wrap a [`gfsclik_env::gym::vector::VectorEnv`] (which owns the
//! sub-envs, the autoreset modes, the action checks and the parallel stepping, and documents
//! their semantics) and only convert numpy ↔ Rust, map its errors onto the Python exceptions
//! and release the interpreter while it works.
//!
//! `step` returns `(obs, rewards, terminated, truncated, info, finished)`: float32 `(N, d)`
//! observations, float64 rewards, bool flags, `info` a gymnasium vector-info dict of the
//! per-step keys (each with its `_key` mask; absent when no sub-env has it) and `finished` a
//! list of `(index, episode_info, final_obs)` for the sub-envs whose episode ended in this step
//! (`final_obs` is the terminal observation in `same_step` mode, else `None`). The Python
//! classes in `gfsclik/vector.py` and `gfsclik/sb3.py` rely on this layout.

use crate::convert::{self, IntArg};
use crate::errors::{config_error, Error, Result};
use gfsclik_env::config::Config;
use gfsclik_env::gym::vector::{check_num_envs, Autoreset, Outcome, SubEnv, VectorEnv};
use gfsclik_env::gym::{GenomeEnv, ScenarioSource, ScheduleEnv, ScheduleEnvConfig, GENOME_OBS_DIM};
use gfsclik_env::EnvError;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// The observations of every sub-env as a fresh float32 `(N, d)` array.
fn obs_array<'py, E: SubEnv>(
    py: Python<'py>,
    env: &VectorEnv<E>,
) -> Result<Bound<'py, PyArray2<f32>>> {
    let dim = env.obs_dim();
    let arr = PyArray2::<f32>::zeros(py, [env.num_envs(), dim], false);
    {
        let mut view = arr.readwrite();
        let out = view
            .as_slice_mut()
            .map_err(|e| Error::Py(crate::errors::GfsClikError::new_err(e.to_string())))?;
        for (row, obs) in out.chunks_exact_mut(dim.max(1)).zip(env.observations()) {
            for (o, &v) in row.iter_mut().zip(obs) {
                *o = v as f32;
            }
        }
    }
    Ok(arr)
}

/// Resets the sub-envs (`mask` as in `reset`), without the interpreter; returns the
/// observations of all of them.
fn reset<'py, E: SubEnv>(
    py: Python<'py>,
    env: &mut VectorEnv<E>,
    seeds: Option<&Bound<'py, PyAny>>,
    mask: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyArray2<f32>>> {
    let n = env.num_envs();
    let seeds = read_seeds(seeds, n)?;
    let mask = mask.map(|m| read_mask(m, n)).transpose()?;
    py.detach(|| env.reset(&seeds, mask.as_deref()))?;
    obs_array(py, env)
}

/// Reads the `(N, a)` actions and steps every sub-env without the interpreter.
fn step<E: SubEnv>(
    py: Python<'_>,
    env: &mut VectorEnv<E>,
    actions: &Bound<'_, PyAny>,
) -> Result<Vec<Outcome<E::Info>>> {
    let (n, a) = (env.num_envs(), E::ACTION_DIM);
    let (low, high) = env.action_bounds();
    let expected =
        format!("a float32 (or float64) array of shape ({n}, {a}) with values in [{low}, {high}]");
    let flat = read_matrix(actions, n, a, &expected)?;
    let rows: Vec<&[f64]> = flat.chunks_exact(a).collect();
    Ok(py.detach(|| env.step(&rows))?)
}

/// The common part of the step tuple: observations, rewards, flags and `finished`.
#[allow(clippy::type_complexity)]
fn assemble<'py, E: SubEnv>(
    py: Python<'py>,
    env: &VectorEnv<E>,
    outcomes: &[Outcome<E::Info>],
) -> Result<(
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyList>,
)> {
    let n = outcomes.len();
    let mut rewards = Vec::with_capacity(n);
    let mut terminated = Vec::with_capacity(n);
    let mut truncated = Vec::with_capacity(n);
    let finished = PyList::empty(py);
    for (i, o) in outcomes.iter().enumerate() {
        rewards.push(o.reward);
        terminated.push(o.terminated);
        truncated.push(o.truncated);
        if let Some(result) = o.episode_result() {
            let info = convert::episode_info(py, result)?;
            let final_obs = match &o.final_observation {
                Some(v) => {
                    let v: Vec<f32> = v.iter().map(|&x| x as f32).collect();
                    PyArray1::from_vec(py, v).into_any()
                }
                None => py.None().into_bound(py),
            };
            finished.append(PyTuple::new(
                py,
                [
                    pyo3::types::PyInt::new(py, i).into_any(),
                    info.into_any(),
                    final_obs,
                ],
            )?)?;
        }
    }
    Ok((
        obs_array(py, env)?,
        PyArray1::from_slice(py, &rewards),
        PyArray1::from_slice(py, &terminated),
        PyArray1::from_slice(py, &truncated),
        finished,
    ))
}

/// Reads `(n, a)` actions: a float32/float64 numpy array or a nested sequence of numbers.
fn read_matrix(obj: &Bound<'_, PyAny>, n: usize, a: usize, expected: &str) -> Result<Vec<f64>> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.shape() != [n, a] {
            return Err(crate::errors::action_error(
                format!("actions have shape {:?}", arr.shape()),
                expected,
            ));
        }
        if let Ok(x) = obj.extract::<PyReadonlyArray2<'_, f32>>() {
            return Ok(x.as_array().iter().map(|&v| f64::from(v)).collect());
        }
        if let Ok(x) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
            return Ok(x.as_array().iter().copied().collect());
        }
        return Err(crate::errors::action_error(
            format!("actions have dtype {}", arr.dtype()),
            expected,
        ));
    }
    let rows: Vec<Vec<f64>> = obj.extract().map_err(|_| {
        crate::errors::action_error(
            format!(
                "actions are a {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |n| n.to_string())
            ),
            expected,
        )
    })?;
    if rows.len() != n || rows.iter().any(|r| r.len() != a) {
        let lens: Vec<usize> = rows.iter().map(Vec::len).collect();
        return Err(crate::errors::action_error(
            format!("actions have {} rows of lengths {lens:?}", rows.len()),
            expected,
        ));
    }
    Ok(rows.concat())
}

/// Reads the per-sub-env seeds: `None` (no seeds) or a sequence of `n` items, each `None` or an
/// integer in 0..2⁶⁴.
fn read_seeds(seeds: Option<&Bound<'_, PyAny>>, n: usize) -> Result<Vec<Option<u64>>> {
    let Some(seeds) = seeds.filter(|s| !s.is_none()) else {
        return Ok(vec![None; n]);
    };
    let items: Vec<Bound<'_, PyAny>> = seeds.extract().map_err(|_| {
        config_error(
            "seeds",
            repr(seeds),
            &format!("None or a list of {n} seeds"),
        )
    })?;
    if items.len() != n {
        return Err(config_error(
            "seeds",
            format!("a list of {} seeds", items.len()),
            &format!("one seed per sub-env ({n})"),
        ));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if s.is_none() {
                return Ok(None);
            }
            if s.is_instance_of::<pyo3::types::PyBool>() {
                return Err(config_error(
                    &format!("seeds[{i}]"),
                    repr(s),
                    "None or an integer in 0..2^64",
                ));
            }
            s.extract::<u64>().map(Some).map_err(|_| {
                config_error(
                    &format!("seeds[{i}]"),
                    repr(s),
                    "None or an integer in 0..2^64",
                )
            })
        })
        .collect()
}

fn read_mask(mask: &Bound<'_, PyAny>, n: usize) -> Result<Vec<bool>> {
    let m: Vec<bool> = mask.extract().map_err(|_| {
        config_error(
            "reset_mask",
            repr(mask),
            &format!("a sequence of {n} bools"),
        )
    })?;
    if m.len() != n {
        return Err(config_error(
            "reset_mask",
            format!("{} values", m.len()),
            &format!("{n} bools"),
        ));
    }
    Ok(m)
}

fn repr(obj: &Bound<'_, PyAny>) -> String {
    obj.repr()
        .map_or_else(|_| "?".to_string(), |r| r.to_string())
}

/// One scenario source per sub-env: the task's (`task` and `split`) for all, or from
/// `scenario` (default `train`), not both.
fn sources(
    py: Python<'_>,
    cfg: &Config,
    scenario: Option<&Bound<'_, PyAny>>,
    task: Option<&str>,
    split: &str,
    n: usize,
) -> Result<Vec<ScenarioSource>> {
    if task.is_some() || split != "train" {
        let scenario = match scenario {
            Some(s) if !s.is_none() => Some(s.extract::<String>().unwrap_or_else(|_| repr(s))),
            _ => None,
        };
        let source = crate::envs::env_source(scenario.as_deref(), task, split)?;
        return Ok(vec![source; n]);
    }
    let default = pyo3::types::PyString::new(py, "train").into_any();
    let scenario = match scenario {
        Some(s) if !s.is_none() => s,
        _ => &default,
    };
    read_sources(cfg, scenario, n)
}

/// One scenario source per sub-env: `scenario` is one name for all, or a list of `n` names;
/// each is `train`, `test`, `mc:<index>` or `random` (a fresh seeded Monte Carlo scenario per
/// reset).
fn read_sources(
    cfg: &Config,
    scenario: &Bound<'_, PyAny>,
    n: usize,
) -> Result<Vec<ScenarioSource>> {
    let names: Vec<String> = if let Ok(name) = scenario.extract::<String>() {
        vec![name; n]
    } else {
        let names: Vec<String> = scenario.extract().map_err(|_| {
            config_error(
                "scenario",
                repr(scenario),
                "a scenario name (`train`, `test`, `mc:<index>`, `random`) or a list of one per sub-env",
            )
        })?;
        if names.len() != n {
            return Err(config_error(
                "scenario",
                format!("a list of {} names", names.len()),
                &format!("one name per sub-env ({n})"),
            ));
        }
        names
    };
    names
        .iter()
        .map(|name| {
            if name == "random" {
                return Ok(ScenarioSource::RandomMonteCarlo);
            }
            let (id, _) = convert::scenario(cfg, name).map_err(|e| match e {
                Error::Env(EnvError::UnknownScenario { name, expected }) => {
                    Error::Env(EnvError::UnknownScenario {
                        name,
                        expected: format!("{expected}, or `random`"),
                    })
                }
                e => e,
            })?;
            Ok(ScenarioSource::Fixed(id))
        })
        .collect()
}

/// The `num_envs` argument: the core's count check (its message estimates the memory of a
/// count past the cap), after the package's one integer rule for anything that is not an
/// integer or does not fit 128 bits.
fn num_envs_arg(py: Python<'_>, num_envs: &IntArg) -> Result<usize> {
    match num_envs.raw() {
        Ok(n) => Ok(check_num_envs(n)?),
        Err(_) => num_envs.config(py, "num_envs", 1, gfsclik_env::gym::vector::MAX_ENVS),
    }
}

fn vector_f64<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// N `GfsClik-v0` cores (one step = one closed-loop episode) stepped in parallel.
#[pyclass(module = "gfsclik._core", name = "GenomeVectorCore")]
pub struct PyGenomeVectorCore {
    env: VectorEnv<GenomeEnv>,
}

#[pymethods]
impl PyGenomeVectorCore {
    /// `num_envs` sub-envs; `scenario` one name or one per sub-env (`train`, `test`,
    /// `mc:<index>`, `random`; default `train`) or `task` and `split` (every sub-env draws
    /// instances of the task's set, built once); `reward` `"neg_j"`, `"neg_log_j"` or
    /// `"signed_log"`; `config` JSON text; `autoreset` `"next_step"` or `"same_step"`.
    #[new]
    #[pyo3(signature = (num_envs, scenario = None, reward = "neg_j", config = None, autoreset = "next_step", task = None, split = "train"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: IntArg,
        scenario: Option<&Bound<'_, PyAny>>,
        reward: &str,
        config: Option<&str>,
        autoreset: &str,
        task: Option<&str>,
        split: &str,
    ) -> Result<Self> {
        let n = num_envs_arg(py, &num_envs)?;
        let cfg = convert::config(config)?;
        let mode: Autoreset = autoreset.parse()?;
        let reward = crate::envs::reward_transform(reward)?;
        let sources = sources(py, &cfg, scenario, task, split, n)?;
        let env = py.detach(|| VectorEnv::genome(&cfg, &sources, reward, mode))?;
        Ok(Self { env })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    /// Observation length (14).
    #[getter]
    fn observation_dim(&self) -> usize {
        GENOME_OBS_DIM
    }

    /// Action length (62).
    #[getter]
    fn action_dim(&self) -> usize {
        GenomeEnv::ACTION_DIM
    }

    /// Bounds of every action component, `(-1.0, 1.0)`.
    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        self.env.action_bounds()
    }

    /// `"next_step"` or `"same_step"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        self.env.autoreset().name()
    }

    /// Resets the sub-envs (those with `mask[i]` true, default all); `seeds[i]` reseeds sub-env
    /// `i` (`None` continues its stream). Returns the observations of all sub-envs.
    #[pyo3(signature = (seeds = None, mask = None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        reset(py, &mut this.env, seeds, mask)
    }

    /// Steps every sub-env: `(obs, rewards, terminated, truncated, info, finished)`.
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        let outcomes = step(py, &mut this.env, actions)?;
        let (obs, rew, term, trunc, finished) = assemble(py, &this.env, &outcomes)?;
        let info = PyDict::new(py);
        Ok(PyTuple::new(
            py,
            [
                obs.into_any(),
                rew.into_any(),
                term.into_any(),
                trunc.into_any(),
                info.into_any(),
                finished.into_any(),
            ],
        )?)
    }

    /// The scenario name of each sub-env's current episode (`None` before its first reset).
    fn scenarios(&self) -> Vec<Option<String>> {
        self.env.scenario_names()
    }
}

/// N `GfsClikSchedule-v0` cores (the agent schedules the gains) stepped in parallel.
#[pyclass(module = "gfsclik._core", name = "ScheduleVectorCore")]
pub struct PyScheduleVectorCore {
    env: VectorEnv<ScheduleEnv>,
}

#[pymethods]
impl PyScheduleVectorCore {
    /// `num_envs` sub-envs; `scenario` one name or one per sub-env (`train`, `test`,
    /// `mc:<index>`, `random`); `decision_interval` control steps per action; `end_on_violation`
    /// ends an episode at its first limit violation; `config` JSON text; `autoreset`
    /// `"next_step"` or `"same_step"`; `normalize_actions` actions in [−1, 1]; `reward`
    /// `"neg_j"` or `"signed_log"`; `task` and `split` instead of `scenario`: every sub-env
    /// draws instances of the task's set (built once).
    #[new]
    #[pyo3(
        signature = (num_envs, scenario = None, decision_interval = IntArg::of(1), end_on_violation = true, config = None, autoreset = "next_step", normalize_actions = true, reward = "neg_j", task = None, split = "train"),
        text_signature = "(num_envs, scenario=None, decision_interval=1, end_on_violation=True, config=None, autoreset='next_step', normalize_actions=True, reward='neg_j', task=None, split='train')"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: IntArg,
        scenario: Option<&Bound<'_, PyAny>>,
        decision_interval: IntArg,
        end_on_violation: bool,
        config: Option<&str>,
        autoreset: &str,
        normalize_actions: bool,
        reward: &str,
        task: Option<&str>,
        split: &str,
    ) -> Result<Self> {
        let n = num_envs_arg(py, &num_envs)?;
        let cfg = convert::config(config)?;
        let mode: Autoreset = autoreset.parse()?;
        let decision_interval_steps = decision_interval.config(
            py,
            "decision_interval",
            1,
            gfsclik_env::gym::MAX_DECISION_INTERVAL_STEPS,
        )?;
        let opts = ScheduleEnvConfig {
            decision_interval_steps,
            end_on_violation,
            normalize_actions,
            reward: crate::envs::reward_transform(reward)?,
        };
        let sources = sources(py, &cfg, scenario, task, split, n)?;
        let env = py.detach(|| VectorEnv::schedule(&cfg, &sources, &opts, mode))?;
        Ok(Self { env })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.env.num_envs()
    }

    /// Observation length: 17 when the sub-envs are on the `conveyor` task, else 13.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Bounds (low, high) of one sub-env's observation entries, as float32 arrays (those of
    /// `ScheduleEnvCore.observation_bounds`; every sub-env has the same).
    #[getter]
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (low, high) = self
            .env
            .envs()
            .next()
            .map(|e| e.observation_bounds().clone())
            .unwrap_or_default();
        (
            PyArray1::from_iter(py, low.iter().map(|&v| v as f32)),
            PyArray1::from_iter(py, high.iter().map(|&v| v as f32)),
        )
    }

    /// Action length (2: K_p and K_d multipliers).
    #[getter]
    fn action_dim(&self) -> usize {
        ScheduleEnv::ACTION_DIM
    }

    /// Bounds of each action entry: `(-1.0, 1.0)` when actions are normalized, else the raw
    /// multiplier range `(0.0, gain_scale)`.
    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        self.env.action_bounds()
    }

    /// `"next_step"` or `"same_step"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        self.env.autoreset().name()
    }

    /// Resets the sub-envs (those with `mask[i]` true, default all); `seeds[i]` reseeds sub-env
    /// `i` (`None` continues its stream). Returns the observations of all sub-envs.
    #[pyo3(signature = (seeds = None, mask = None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        reset(py, &mut this.env, seeds, mask)
    }

    /// Steps every sub-env: `(obs, rewards, terminated, truncated, info, finished)`; `info` has
    /// the per-step `effort`, `penalty`, `time_s`, `kp`, `kd` of the sub-envs that stepped.
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        let outcomes = step(py, &mut this.env, actions)?;
        let (obs, rew, term, trunc, finished) = assemble(py, &this.env, &outcomes)?;
        let info = PyDict::new(py);
        if outcomes.iter().any(|o| o.info.is_some()) {
            let n = outcomes.len();
            let mut cols: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::with_capacity(n));
            let mut mask = Vec::with_capacity(n);
            for o in &outcomes {
                let (v, present) = match &o.info {
                    Some(i) => (
                        [
                            i.effort,
                            i.penalty,
                            i.time_s,
                            i.gains.kp_scale,
                            i.gains.kd_scale,
                        ],
                        true,
                    ),
                    None => ([0.0; 5], false),
                };
                for (col, x) in cols.iter_mut().zip(v) {
                    col.push(x);
                }
                mask.push(present);
            }
            // The five keys are present in the same sub-envs: one mask array serves them all.
            let mask = PyArray1::from_slice(py, &mask);
            for ((key, mask_key), col) in SCHEDULE_INFO_KEYS
                .iter()
                .zip(SCHEDULE_INFO_MASK_KEYS)
                .zip(cols)
            {
                info.set_item(key, vector_f64(py, &col))?;
                info.set_item(mask_key, &mask)?;
            }
        }
        Ok(PyTuple::new(
            py,
            [
                obs.into_any(),
                rew.into_any(),
                term.into_any(),
                trunc.into_any(),
                info.into_any(),
                finished.into_any(),
            ],
        )?)
    }

    /// The scenario name of each sub-env's current episode (`None` before its first reset).
    fn scenarios(&self) -> Vec<Option<String>> {
        self.env.scenario_names()
    }
}

/// The per-step info keys of the schedule env, in order.
const SCHEDULE_INFO_KEYS: [&str; 5] = ["effort", "penalty", "time_s", "kp", "kd"];
/// Their gymnasium vector-info masks.
const SCHEDULE_INFO_MASK_KEYS: [&str; 5] = ["_effort", "_penalty", "_time_s", "_kp", "_kd"];

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGenomeVectorCore>()?;
    m.add_class::<PyScheduleVectorCore>()?;
    Ok(())
}
