//! The native cores of the two single environments, `GenomeEnvCore` (one step = one closed-loop
//! episode) and `ScheduleEnvCore` (the agent is the gain scheduler). The gymnasium classes in
//! `gfsclik/envs/` wrap them; these classes do the work and the validation, so the Python
//! `step` is a single call.
//!
//! Semantics shared with the native vector env (which must match these step for step):
//! observations are fresh float32 arrays; rewards Python floats; `reset(seed)` reseeds the
//! core's ChaCha8 stream when a seed is given and continues it otherwise.

use crate::convert::{self, IntArg};
use crate::errors::{action_error, Error, Result};
use gfsclik_env::episode::{EpisodeResult, PreparedScenario};
use gfsclik_env::gym::{
    Bounds, GenomeEnv, RewardTransform, ScenarioSource, ScheduleEnv, ScheduleEnvConfig,
    ScheduleInfo, StepResult, GENOME_OBS_DIM, SCHEDULE_BELT_OBS_DIM,
};
use gfsclik_env::plant::PlantState;
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::EnvError;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};

/// The accepted scenario names, for error messages.
const SCENARIO_FORMS: &str =
    "`train`, `test`, `mc:<index>` (index below monte_carlo.count, default 200) or `random`";

/// Most points of the reference path handed to the renderer.
const RENDER_REFERENCE_POINTS: usize = 400;

/// Parses a scenario name: `train`, `test`, `mc:<i>` or `random` (a fresh seeded Monte Carlo
/// scenario per reset).
pub(crate) fn scenario_source(name: &str) -> Result<ScenarioSource> {
    if name == "random" {
        return Ok(ScenarioSource::RandomMonteCarlo);
    }
    name.parse::<ScenarioId>()
        .map(ScenarioSource::Fixed)
        .map_err(|_| {
            Error::Env(EnvError::UnknownScenario {
                name: name.to_string(),
                expected: SCENARIO_FORMS.into(),
            })
        })
}

/// The scenario source of an environment: `task` (with its `split`: a seeded instance of the
/// task's set per reset) or `scenario` (default `train`), not both.
pub(crate) fn env_source(
    scenario: Option<&str>,
    task: Option<&str>,
    split: &str,
) -> Result<ScenarioSource> {
    match (scenario, task) {
        (Some(scenario), Some(task)) => Err(crate::errors::config_error(
            "task",
            format!("{task:?} together with `scenario` = {scenario:?}"),
            "either a task (each reset draws an instance of its set) or a scenario, not both",
        )),
        (_, Some(task)) => Ok(ScenarioSource::Task(task.parse()?, split.parse()?)),
        (scenario, None) => {
            if split != "train" {
                return Err(crate::errors::config_error(
                    "split",
                    format!("{split:?} without a task"),
                    "a split only with `task`",
                ));
            }
            scenario_source(scenario.unwrap_or("train"))
        }
    }
}

/// The instance names of a task env's set (None for other sources).
fn instance_names(set: Option<&gfsclik_env::task::TaskSet>) -> Option<Vec<String>> {
    set.map(gfsclik_env::task::TaskSet::names)
}

/// Parses a reward transform name: `neg_j`, `neg_log_j` or `signed_log` (see
/// [`RewardTransform`]; the schedule envs refuse `neg_log_j`).
pub(crate) fn reward_transform(name: &str) -> Result<RewardTransform> {
    Ok(name.parse()?)
}

/// The longest observation of either env (a conveyor schedule env's), the size of the stack
/// buffer [`observation`] converts through.
const MAX_OBS_DIM: usize = if GENOME_OBS_DIM > SCHEDULE_BELT_OBS_DIM {
    GENOME_OBS_DIM
} else {
    SCHEDULE_BELT_OBS_DIM
};

/// A fresh float32 observation array of `obs`'s length (the core has clipped it to its
/// bounds); converted through a stack buffer, so no heap allocation besides the array's.
fn observation<'py>(py: Python<'py>, obs: &[f64]) -> Bound<'py, PyArray1<f32>> {
    let mut out = [0.0f32; MAX_OBS_DIM];
    if obs.len() > MAX_OBS_DIM {
        return PyArray1::from_iter(py, obs.iter().map(|&v| v as f32));
    }
    for (o, &v) in out.iter_mut().zip(obs) {
        *o = v as f32;
    }
    PyArray1::from_slice(py, &out[..obs.len()])
}

/// The bounds as float32 arrays (low, high), for the gymnasium Box.
fn bounds_arrays<'py>(
    py: Python<'py>,
    bounds: &Bounds,
) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
    (
        PyArray1::from_iter(py, bounds.0.iter().map(|&v| v as f32)),
        PyArray1::from_iter(py, bounds.1.iter().map(|&v| v as f32)),
    )
}

/// An (n, 2) float64 array of points.
fn points<'py>(py: Python<'py>, pts: &[[f64; 2]]) -> Result<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = pts.iter().flatten().copied().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([pts.len(), 2])?)
}

/// The arm's joints as points: base, elbow, wrist, end effector (m).
fn arm_points(prepared: &PreparedScenario, q: [f64; 3]) -> [[f64; 2]; 4] {
    let r = prepared
        .plant()
        .forward_kinematics(&PlantState::at_rest(q).q);
    [
        [0.0, 0.0],
        [r[0].x, r[0].y],
        [r[1].x, r[1].y],
        [r[2].x, r[2].y],
    ]
}

/// The reference path, subsampled to at most [`RENDER_REFERENCE_POINTS`] (always with its end).
fn reference_points(prepared: &PreparedScenario) -> Vec<[f64; 2]> {
    let n = prepared.steps();
    let stride = n.div_ceil(RENDER_REFERENCE_POINTS).max(1);
    let mut pts: Vec<[f64; 2]> = (0..=n)
        .step_by(stride)
        .map(|k| {
            let r = prepared.reference(k);
            [r.x.x, r.x.y]
        })
        .collect();
    if n % stride != 0 {
        let r = prepared.reference(n);
        pts.push([r.x.x, r.x.y]);
    }
    pts
}

/// The render data tuple `(arm (4, 2), path (n, 2), reference (m, 2), target (2,), reach, t, T,
/// belt (2, 2), object (1, 2))`: `belt` is the segment a conveyor's moving point covers over
/// [0, T] and `object` the object while the belt carries it at t; both have 0 rows otherwise.
type RenderData<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    f64,
    f64,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn render_data<'py>(
    py: Python<'py>,
    prepared: &PreparedScenario,
    q: [f64; 3],
    path: &[[f64; 2]],
    time_s: f64,
) -> Result<RenderData<'py>> {
    let k = ((time_s / prepared.dt_s()).round() as usize).min(prepared.steps());
    let target = prepared.reference(k).x;
    let trajectory = &prepared.scenario().trajectory;
    let belt: Vec<[f64; 2]> = trajectory
        .belt_segment()
        .map_or_else(Vec::new, |s| s.iter().map(|p| [p.x, p.y]).collect());
    let object: Vec<[f64; 2]> = trajectory
        .belt
        .as_ref()
        .filter(|b| b.carries_object_at(time_s))
        .map(|b| b.point_at(time_s))
        .map(|p| [p.x, p.y])
        .into_iter()
        .collect();
    Ok((
        points(py, &arm_points(prepared, q))?,
        points(py, path)?,
        points(py, &reference_points(prepared))?,
        PyArray1::from_slice(py, &[target.x, target.y]),
        prepared.plant().reach_m(),
        time_s,
        trajectory.duration_s,
        points(py, &belt)?,
        points(py, &object)?,
    ))
}

/// Native core of `GfsClik-v0`: one step is one whole closed-loop episode with the genetic
/// fuzzy system decoded from a normalized 62-gene action.
#[pyclass(module = "gfsclik._core", name = "GenomeEnvCore")]
pub struct PyGenomeEnvCore {
    env: GenomeEnv,
    scenario: Option<String>,
    task: Option<(String, String)>,
    reward: String,
    record_trace: bool,
    bounds: Bounds,
    /// End-effector path and final pose of the last step (when recording).
    last: Option<(Vec<[f64; 2]>, [f64; 3], f64)>,
}

#[pymethods]
impl PyGenomeEnvCore {
    /// GenomeEnvCore(config_json=None, scenario=None, reward="neg_j", record_trace=False,
    /// task=None, split="train"): `scenario` (default `train`) or `task` and `split`.
    #[new]
    #[pyo3(signature = (config_json=None, scenario=None, reward="neg_j", record_trace=false, task=None, split="train"))]
    fn new(
        py: Python<'_>,
        config_json: Option<&str>,
        scenario: Option<&str>,
        reward: &str,
        record_trace: bool,
        task: Option<&str>,
        split: &str,
    ) -> Result<Self> {
        let cfg = convert::config(config_json)?;
        let source = env_source(scenario, task, split)?;
        let transform = reward_transform(reward)?;
        let mut env =
            py.detach(|| GenomeEnv::with_sets(cfg, source, transform, crate::task::sets()))?;
        env.set_record_trace(record_trace);
        let bounds = env.observation_bounds().clone();
        Ok(Self {
            env,
            scenario: task
                .is_none()
                .then(|| scenario.unwrap_or("train").to_string()),
            task: task.map(|t| (t.to_string(), split.to_string())),
            reward: reward.to_string(),
            record_trace,
            bounds,
            last: None,
        })
    }

    /// Observation length (14).
    #[classattr]
    fn obs_dim() -> usize {
        GENOME_OBS_DIM
    }

    /// Action length (62).
    #[classattr]
    fn action_dim() -> usize {
        GenomeEnv::ACTION_DIM
    }

    /// The scenario name the environment was built with (None for a task env).
    #[getter]
    fn scenario(&self) -> Option<&str> {
        self.scenario.as_deref()
    }

    /// The task the environment draws its instances from (None for a scenario env).
    #[getter]
    fn task(&self) -> Option<&str> {
        self.task.as_ref().map(|t| t.0.as_str())
    }

    /// The split of the task (None for a scenario env).
    #[getter]
    fn split(&self) -> Option<&str> {
        self.task.as_ref().map(|t| t.1.as_str())
    }

    /// The instance names of a task env's set, in set order (None for a scenario env).
    #[getter]
    fn instances(&self) -> Option<Vec<String>> {
        instance_names(self.env.task_set())
    }

    /// The reward transform name.
    #[getter]
    fn reward(&self) -> &str {
        &self.reward
    }

    /// Bounds (low, high) of the observation entries, as float32 arrays; observations are
    /// clipped to them (they bind only for failed states).
    #[getter]
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        bounds_arrays(py, &self.bounds)
    }

    /// Whether steps record the trace (for rendering).
    #[getter]
    fn record_trace(&self) -> bool {
        self.record_trace
    }

    /// Name of the current episode's scenario (`train`, `mc:17`, `mc-seed:<seed>`), or None.
    #[getter]
    fn scenario_name(&self) -> Option<String> {
        self.env.scenario().map(|s| s.name.clone())
    }

    /// Starts an episode and returns its float32 observation. `seed` reseeds the stream of
    /// random scenarios; `scenario` overrides the scenario for this episode only.
    #[pyo3(signature = (seed=None, scenario=None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seed: Option<u64>,
        scenario: Option<&str>,
    ) -> Result<Bound<'py, PyArray1<f32>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        let source = scenario.map(scenario_source).transpose()?;
        let obs = py.detach(|| this.env.reset_from(seed, source))?;
        this.last = None;
        Ok(observation(py, &obs))
    }

    /// Runs the episode: returns (obs, reward, terminated=True, truncated=False, info).
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        const EXPECTED: &str = "a float32/float64 array of shape (62,) in [-1, 1]";
        let action = convert::float_vector(action, GenomeEnv::ACTION_DIM, "action", EXPECTED)?;
        let (obs, out) = py.detach(|| this.env.step(&action)).map_err(|e| match e {
            EnvError::InvalidGene { sigma, .. } => {
                action_error(format!("action[{}]: {e}", sigma - 1), EXPECTED)
            }
            EnvError::GenomeLength { got, .. } => {
                action_error(format!("action has {got} values"), EXPECTED)
            }
            e => Error::Env(e),
        })?;
        let mut result: EpisodeResult = out.info;
        if let Some(trace) = result.trace.take() {
            let path = trace.iter().map(|row| row.x).collect();
            let (q, t) = trace.last().map_or(([0.0; 3], 0.0), |row| (row.q, row.t));
            this.last = Some((path, q, t));
        }
        let info = convert::episode_info(py, &result)?;
        Ok((
            observation(py, &obs),
            out.reward,
            out.terminated,
            out.truncated,
            info,
        )
            .into_pyobject(py)?)
    }

    /// What the renderer draws: (arm joints (4, 2), end-effector path (n, 2), reference path
    /// (m, 2), current target (2,), reach, time, duration, belt (2, 2) or (0, 2), object on the
    /// belt (1, 2) or (0, 2)) in m and s. Before the step the arm is at the
    /// start pose and the path empty; after it, the whole path and the last pose. None before
    /// the first reset.
    fn render_data<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> Result<Option<RenderData<'py>>> {
        let guard = crate::errors::shared(slf)?;
        let this = &*guard;
        let Some(prepared) = this.env.prepared() else {
            return Ok(None);
        };
        let (path, q, t): (&[[f64; 2]], [f64; 3], f64) = match &this.last {
            Some((path, q, t)) => (path, *q, *t),
            None => (&[], prepared.scenario().q0_rad, 0.0),
        };
        render_data(py, prepared, q, path, t).map(Some)
    }
}

/// Native core of `GfsClikSchedule-v0`: the agent sets the K_p and K_d multipliers every
/// `decision_interval_steps` control steps.
#[pyclass(module = "gfsclik._core", name = "ScheduleEnvCore")]
pub struct PyScheduleEnvCore {
    env: ScheduleEnv,
    scenario: Option<String>,
    task: Option<(String, String)>,
    record_path: bool,
    /// Whether actions are normalized to [−1, 1] (m = (a + 1)·gain_scale/2) instead of raw
    /// multipliers in [0, gain_scale].
    bounds: Bounds,
    obs: Vec<f64>,
    /// The current episode's scenario name as a Python string, made once per reset and put in
    /// every step's info (`info["scenario"]`).
    scenario_py: Option<Py<PyString>>,
    /// The K_p and K_d multipliers of the last step (None before the first step of an
    /// episode), for the rendered frame's text.
    gains: Option<(f64, f64)>,
}

impl PyScheduleEnvCore {
    /// The per-step info dict: effort, penalty, time_s, kp, kd, scenario; on the terminal step
    /// also `fitness` (J) and `episode_result` (the episode's metrics, as `GenomeEnvCore`'s
    /// info; not `episode`, which gymnasium's RecordEpisodeStatistics and SB3's Monitor write).
    fn info<'py>(
        py: Python<'py>,
        out: &StepResult<ScheduleInfo>,
        scenario: Option<&Py<PyString>>,
    ) -> Result<Bound<'py, PyDict>> {
        let info = PyDict::new(py);
        let i = &out.info;
        if let Some(name) = scenario {
            info.set_item(intern!(py, "scenario"), name.bind(py))?;
        }
        info.set_item(intern!(py, "effort"), i.effort)?;
        info.set_item(intern!(py, "penalty"), i.penalty)?;
        info.set_item(intern!(py, "time_s"), i.time_s)?;
        info.set_item(intern!(py, "kp"), i.gains.kp_scale)?;
        info.set_item(intern!(py, "kd"), i.gains.kd_scale)?;
        if let Some(result) = &i.result {
            info.set_item(intern!(py, "fitness"), result.fitness)?;
            info.set_item(
                intern!(py, "episode_result"),
                convert::episode_info(py, result)?,
            )?;
        }
        Ok(info)
    }

    /// Reads the two multipliers: fast path for 1-D float32/float64 arrays of length 2, else
    /// the shared conversion (which names bad shapes and dtypes).
    fn action(action: &Bound<'_, PyAny>) -> Result<[f64; 2]> {
        if let Ok(a) = action.cast::<PyArray1<f32>>() {
            if let (2, Some(x), Some(y)) = (a.len(), a.get_owned([0]), a.get_owned([1])) {
                return Ok([f64::from(x), f64::from(y)]);
            }
        } else if let Ok(a) = action.cast::<PyArray1<f64>>() {
            if let (2, Some(x), Some(y)) = (a.len(), a.get_owned([0]), a.get_owned([1])) {
                return Ok([x, y]);
            }
        }
        let v = convert::float_vector(
            action,
            ScheduleEnv::ACTION_DIM,
            "action",
            "a float32/float64 array [kp multiplier, kd multiplier] of shape (2,)",
        )?;
        Ok([v[0], v[1]])
    }
}

#[pymethods]
impl PyScheduleEnvCore {
    /// ScheduleEnvCore(config_json=None, scenario=None, decision_interval_steps=1,
    /// end_on_violation=True, record_path=False, normalize_actions=True, reward="neg_j",
    /// task=None, split="train"): `scenario` (default `train`) or `task` and `split`.
    #[new]
    #[pyo3(
        signature = (config_json=None, scenario=None, decision_interval_steps=IntArg::of(1), end_on_violation=true, record_path=false, normalize_actions=true, reward="neg_j", task=None, split="train"),
        text_signature = "(config_json=None, scenario=None, decision_interval_steps=1, end_on_violation=True, record_path=False, normalize_actions=True, reward='neg_j', task=None, split='train')"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        config_json: Option<&str>,
        scenario: Option<&str>,
        decision_interval_steps: IntArg,
        end_on_violation: bool,
        record_path: bool,
        normalize_actions: bool,
        reward: &str,
        task: Option<&str>,
        split: &str,
    ) -> Result<Self> {
        let cfg = convert::config(config_json)?;
        let source = env_source(scenario, task, split)?;
        let interval = decision_interval_steps.config(
            py,
            "decision_interval",
            1,
            gfsclik_env::gym::MAX_DECISION_INTERVAL_STEPS,
        )?;
        let opts = ScheduleEnvConfig {
            decision_interval_steps: interval,
            end_on_violation,
            normalize_actions,
            reward: reward_transform(reward)?,
        };
        let mut env =
            py.detach(|| ScheduleEnv::with_sets(cfg, source, opts, crate::task::sets()))?;
        env.set_record_path(record_path);
        let bounds = env.observation_bounds().clone();
        Ok(Self {
            env,
            scenario: task
                .is_none()
                .then(|| scenario.unwrap_or("train").to_string()),
            task: task.map(|t| (t.to_string(), split.to_string())),
            record_path,
            bounds,
            obs: Vec::with_capacity(SCHEDULE_BELT_OBS_DIM),
            scenario_py: None,
            gains: None,
        })
    }

    /// Observation length: 17 on the `conveyor` task (the belt's 4 entries after the 13),
    /// else 13; fixed when the environment is built.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// The observation entries' names, in order (the core's layout, see
    /// `gfsclik_env::gym::ScheduleObservation`).
    #[getter]
    fn observation_names(&self) -> Vec<&'static str> {
        self.env.observation_layout().names().to_vec()
    }

    /// Action length (2).
    #[classattr]
    fn action_dim() -> usize {
        ScheduleEnv::ACTION_DIM
    }

    /// The accepted range (low, high) of each multiplier: (0, scheduler.gain_scale).
    #[getter]
    fn action_range(&self) -> (f64, f64) {
        self.env.action_range()
    }

    /// Whether actions are normalized: a ∈ [−1, 1] means the multiplier (a + 1)·gain_scale/2.
    #[getter]
    fn normalize_actions(&self) -> bool {
        self.env.options().normalize_actions
    }

    /// Bounds (low, high) of each action entry: (−1, 1) when normalized, else `action_range`.
    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        self.env.action_bounds()
    }

    /// Control steps per action.
    #[getter]
    fn decision_interval_steps(&self) -> usize {
        self.env.options().decision_interval_steps
    }

    /// Whether a limit violation ends the episode.
    #[getter]
    fn end_on_violation(&self) -> bool {
        self.env.options().end_on_violation
    }

    /// The reward transform name: `neg_j` (−(effort + penalty) per step) or `signed_log`.
    #[getter]
    fn reward(&self) -> &'static str {
        self.env.options().reward.name()
    }

    /// The scenario name the environment was built with (None for a task env).
    #[getter]
    fn scenario(&self) -> Option<&str> {
        self.scenario.as_deref()
    }

    /// The task the environment draws its instances from (None for a scenario env).
    #[getter]
    fn task(&self) -> Option<&str> {
        self.task.as_ref().map(|t| t.0.as_str())
    }

    /// The split of the task (None for a scenario env).
    #[getter]
    fn split(&self) -> Option<&str> {
        self.task.as_ref().map(|t| t.1.as_str())
    }

    /// The instance names of a task env's set, in set order (None for a scenario env).
    #[getter]
    fn instances(&self) -> Option<Vec<String>> {
        instance_names(self.env.task_set())
    }

    /// Decision steps of a full episode of the longest instance of a task env's set (None for
    /// a scenario env): what bounds the agent steps of an episode budget.
    #[getter]
    fn max_episode_decisions(&self) -> Option<usize> {
        let k = self.env.options().decision_interval_steps;
        self.env.task_set().and_then(|set| {
            set.instances
                .iter()
                .map(|i| i.prepared.steps().div_ceil(k))
                .max()
        })
    }

    /// Bounds (low, high) of the observation entries, as float32 arrays; observations are
    /// clipped to them (they bind only for failed states).
    #[getter]
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        bounds_arrays(py, &self.bounds)
    }

    /// Whether the end-effector path is recorded (for rendering).
    #[getter]
    fn record_path(&self) -> bool {
        self.record_path
    }

    /// Name of the current episode's scenario, or None before the first reset.
    #[getter]
    fn scenario_name(&self) -> Option<String> {
        self.env.scenario().map(|s| s.name.clone())
    }

    /// The (K_p, K_d) multipliers the last step applied, or None before an episode's first step.
    #[getter]
    fn gains(&self) -> Option<(f64, f64)> {
        self.gains
    }

    /// Decision steps of a full episode of the current scenario (None before the first reset).
    #[getter]
    fn episode_decisions(&self) -> Option<usize> {
        self.env.episode().map(|e| {
            e.prepared()
                .steps()
                .div_ceil(self.env.options().decision_interval_steps)
        })
    }

    /// Starts an episode and returns its float32 observation. `seed` reseeds the stream of
    /// random scenarios; `scenario` overrides the scenario for this episode only.
    #[pyo3(signature = (seed=None, scenario=None))]
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        seed: Option<u64>,
        scenario: Option<&str>,
    ) -> Result<Bound<'py, PyArray1<f32>>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        let source = scenario.map(scenario_source).transpose()?;
        let obs = this.env.reset_from(seed, source)?;
        this.scenario_py = this
            .env
            .scenario()
            .map(|s| PyString::new(py, &s.name).unbind());
        this.gains = None;
        Ok(observation(py, &obs))
    }

    /// Applies [kp, kd] multipliers for one decision interval: returns (obs, reward,
    /// terminated, truncated=False, info).
    fn step<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let mut guard = crate::errors::exclusive(slf)?;
        let this = &mut *guard;
        let action = Self::action(action)?;
        let out = if this.env.options().decision_interval_steps > 64 {
            let (env, obs) = (&mut this.env, &mut this.obs);
            py.detach(|| env.step_into(&action, obs))?
        } else {
            this.env.step_into(&action, &mut this.obs)?
        };
        this.gains = Some((out.info.gains.kp_scale, out.info.gains.kd_scale));
        let info = Self::info(py, &out, this.scenario_py.as_ref())?;
        Ok((
            observation(py, &this.obs),
            out.reward,
            out.terminated,
            false,
            info,
        )
            .into_pyobject(py)?)
    }

    /// What the renderer draws: (arm joints (4, 2), end-effector path so far (n, 2), reference
    /// path (m, 2), current target (2,), reach, time, duration, belt (2, 2) or (0, 2), object
    /// on the belt (1, 2) or (0, 2)) in m and s; None before the first reset.
    fn render_data<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> Result<Option<RenderData<'py>>> {
        let guard = crate::errors::shared(slf)?;
        let this = &*guard;
        let Some(episode) = this.env.episode() else {
            return Ok(None);
        };
        render_data(
            py,
            episode.prepared(),
            episode.state().q.into(),
            this.env.path(),
            episode.time_s(),
        )
        .map(Some)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGenomeEnvCore>()?;
    m.add_class::<PyScheduleEnvCore>()?;
    Ok(())
}
