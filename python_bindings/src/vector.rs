//! The native vector environments: `GenomeVectorCore` and `ScheduleVectorCore` own N Rust
//! sub-environments (the cores of `gfsclik_env::gym`) and step them all in parallel with rayon
//! while the interpreter is released.
//!
//! Semantics (the Python classes in `gfsclik/vector.py` and `gfsclik/sb3.py` rely on them):
//!
//! - Every sub-env is independent (its own ChaCha stream, its own episode), so the results do
//!   not depend on the number of threads or on how rayon splits the work.
//! - Autoreset `next_step` (gymnasium 1.x `NEXT_STEP`): after a sub-env's episode ends, the next
//!   `step` resets it (without a seed, so its stream continues) instead of stepping it, ignores
//!   its action and returns its reset observation, reward 0 and `terminated = truncated = False`.
//!   Autoreset `same_step` (for SB3): a sub-env whose episode ends is reset in the same step; its
//!   row holds the reset observation and the terminal observation comes back separately.
//! - Actions are checked completely (shape, dtype, finiteness, range) before any sub-env moves,
//!   so a bad action raises `ActionError` naming the sub-env and leaves every sub-env as it was.
//! - `step` returns `(obs, rewards, terminated, truncated, info, finished)`: float32 `(N, d)`
//!   observations, float64 rewards, bool flags, `info` a gymnasium vector-info dict of the
//!   per-step keys (each with its `_key` mask; absent when no sub-env has it) and `finished` a
//!   list of `(index, episode_info, final_obs)` for the sub-envs whose episode ended in this step
//!   (`final_obs` is the terminal observation in `same_step` mode, else `None`).

use crate::convert;
use crate::errors::{config_error, ActionError, Error, ResetNeeded, Result};
use gfsclik_env::config::Config;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::decode_normalized;
use gfsclik_env::gym::{
    GenomeEnv, RewardTransform, ScenarioSource, ScheduleEnv, ScheduleEnvConfig, GENOME_OBS_DIM,
    SCHEDULE_OBS_DIM,
};
use gfsclik_env::EnvError;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long the pool's workers stay awake (spinning) after a step of cheap control steps, so
/// the next step finds them running: on a virtual machine, waking a parked thread costs tens
/// of microseconds, more than a whole 64-env step. Bounded, so an idle env burns at most this.
const WARM_SPIN: Duration = Duration::from_micros(500);

/// Keeps one pool worker busy until `epoch` moves on (the next step has queued its chunks) or
/// [`WARM_SPIN`] has passed.
fn stay_warm(epoch: &AtomicU64, seen: u64) {
    let start = Instant::now();
    while epoch.load(Ordering::Acquire) == seen && start.elapsed() < WARM_SPIN {
        std::hint::spin_loop();
    }
}

/// Most sub-envs one vector env may own.
const MAX_ENVS: usize = 1 << 20;

type CoreResult<T> = gfsclik_env::Result<T>;

/// When a finished sub-env is reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Autoreset {
    NextStep,
    SameStep,
}

impl Autoreset {
    fn parse(name: &str) -> Result<Self> {
        match name {
            "next_step" => Ok(Self::NextStep),
            "same_step" => Ok(Self::SameStep),
            _ => Err(config_error(
                "autoreset",
                format!("{name:?}"),
                "\"next_step\" or \"same_step\"",
            )),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::NextStep => "next_step",
            Self::SameStep => "same_step",
        }
    }
}

/// What the vector core needs of a sub-env.
trait SubEnv: Send {
    /// Per-step information of the core env.
    type Info: Send;
    /// Observation length.
    const OBS_DIM: usize;
    /// Action length.
    const ACTION_DIM: usize;
    /// Work units per rayon task: a schedule step is ~0.5 µs, a genome step a whole episode.
    const MIN_TASK: usize;
    fn reset(&mut self, seed: Option<u64>) -> CoreResult<Vec<f64>>;
    /// Steps, writing the observation into `obs` (reused: no allocation per step); returns
    /// (reward, terminated, truncated, info).
    fn step_into(
        &mut self,
        action: &[f64],
        obs: &mut Vec<f64>,
    ) -> CoreResult<(f64, bool, bool, Self::Info)>;
    /// Checks an action exactly as `step` would, without stepping.
    fn check_action(&self, action: &[f64]) -> CoreResult<()>;
    /// The episode's result, when the step ended it.
    fn result(info: &Self::Info) -> Option<&EpisodeResult>;
    fn scenario_name(&self) -> Option<String>;
}

impl SubEnv for GenomeEnv {
    type Info = Box<EpisodeResult>;
    const OBS_DIM: usize = GENOME_OBS_DIM;
    const ACTION_DIM: usize = GenomeEnv::ACTION_DIM;
    const MIN_TASK: usize = 1;
    fn reset(&mut self, seed: Option<u64>) -> CoreResult<Vec<f64>> {
        GenomeEnv::reset(self, seed)
    }
    fn step_into(
        &mut self,
        action: &[f64],
        obs: &mut Vec<f64>,
    ) -> CoreResult<(f64, bool, bool, Box<EpisodeResult>)> {
        let r = GenomeEnv::step(self, action)?;
        obs.clear();
        obs.extend_from_slice(&r.observation);
        Ok((r.reward, r.terminated, r.truncated, Box::new(r.info)))
    }
    fn check_action(&self, action: &[f64]) -> CoreResult<()> {
        decode_normalized(action).map(|_| ())
    }
    fn result(info: &Box<EpisodeResult>) -> Option<&EpisodeResult> {
        Some(info)
    }
    fn scenario_name(&self) -> Option<String> {
        self.scenario().map(|s| s.name.clone())
    }
}

/// A schedule step's info, compact (the episode result boxed): the outcomes cross from the
/// stepping threads to the calling thread every step, so they should span few cache lines.
struct StepInfo {
    /// [`SCHEDULE_INFO_KEYS`] in order.
    values: [f64; 5],
    /// The episode's result, on its last step.
    result: Option<Box<EpisodeResult>>,
}

impl SubEnv for ScheduleEnv {
    type Info = StepInfo;
    const OBS_DIM: usize = SCHEDULE_OBS_DIM;
    const ACTION_DIM: usize = ScheduleEnv::ACTION_DIM;
    const MIN_TASK: usize = 8;
    fn reset(&mut self, seed: Option<u64>) -> CoreResult<Vec<f64>> {
        ScheduleEnv::reset(self, seed)
    }
    fn step_into(
        &mut self,
        action: &[f64],
        obs: &mut Vec<f64>,
    ) -> CoreResult<(f64, bool, bool, StepInfo)> {
        let c = ScheduleEnv::step_into(self, action, obs)?;
        let i = c.info;
        let info = StepInfo {
            values: [
                i.effort,
                i.penalty,
                i.time_s,
                i.gains.kp_scale,
                i.gains.kd_scale,
            ],
            result: i.result.map(Box::new),
        };
        Ok((c.reward, c.terminated, false, info))
    }
    fn check_action(&self, action: &[f64]) -> CoreResult<()> {
        // The core's own check (and normalized mapping), without stepping.
        self.multipliers(action).map(|_| ())
    }
    fn result(info: &StepInfo) -> Option<&EpisodeResult> {
        info.result.as_deref()
    }
    fn scenario_name(&self) -> Option<String> {
        self.scenario().map(|s| s.name.clone())
    }
}

/// Where a sub-env is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Never reset.
    Fresh,
    /// In an episode.
    Running,
    /// Its episode ended in the last step (`next_step` mode): the next step resets it.
    Ended,
}

/// A sub-env and its observation buffer: touched only by the thread that steps it (the
/// states live in [`VecCore::states`], written by the calling thread alone, so no cache line
/// is written by two cores during a step).
///
/// Aligned to a cache line, and the observation buffer is the one allocated (in slot order, by
/// the calling thread) when the core was built and is only ever overwritten, so neighbouring
/// sub-envs stepped by different threads never share a line (false sharing made a worker's
/// chunk ~1.6x slower than the caller's).
#[repr(align(64))]
struct Slot<E> {
    env: E,
    obs: Vec<f64>,
}

impl<E> Slot<E> {
    /// Overwrites the observation buffer in place (no reallocation: see above).
    fn set_obs(&mut self, obs: &[f64]) {
        self.obs.clear();
        self.obs.extend_from_slice(obs);
    }
}

/// What one sub-env's step produced (its observation is left in the slot).
struct Outcome<I> {
    reward: f64,
    terminated: bool,
    truncated: bool,
    /// `None` on an autoreset step.
    info: Option<I>,
    /// The terminal observation, in `same_step` mode when the episode ended.
    final_obs: Option<Vec<f64>>,
    /// The sub-env's state after the step.
    next: State,
}

fn step_slot<E: SubEnv>(
    slot: &mut Slot<E>,
    state: State,
    action: &[f64],
    mode: Autoreset,
) -> CoreResult<Outcome<E::Info>> {
    if state == State::Ended {
        let obs = slot.env.reset(None)?;
        slot.set_obs(&obs);
        return Ok(Outcome {
            reward: 0.0,
            terminated: false,
            truncated: false,
            info: None,
            final_obs: None,
            next: State::Running,
        });
    }
    let (reward, terminated, truncated, info) = slot.env.step_into(action, &mut slot.obs)?;
    let mut final_obs = None;
    let mut next = State::Running;
    if terminated || truncated {
        match mode {
            Autoreset::NextStep => next = State::Ended,
            Autoreset::SameStep => {
                final_obs = Some(slot.obs.clone());
                let obs = slot.env.reset(None)?;
                slot.set_obs(&obs);
            }
        }
    }
    Ok(Outcome {
        reward,
        terminated,
        truncated,
        info: Some(info),
        final_obs,
        next,
    })
}

/// Re-raises `err` (a core error of sub-env `index`) as the same exception class with the
/// sub-env named in its message.
fn sub_env_error(py: Python<'_>, index: usize, err: Error) -> Error {
    let err: PyErr = err.into();
    let message = format!("sub-env {index}: {}", err.value(py));
    match err.get_type(py).call1((message,)) {
        Ok(value) => Error::Py(PyErr::from_value(value)),
        Err(_) => Error::Py(err),
    }
}

/// N sub-envs of one kind, and the logic shared by both vector cores.
struct VecCore<E: SubEnv> {
    slots: Vec<Slot<E>>,
    /// Episode state of each sub-env (written only by the calling thread).
    states: Vec<State>,
    /// A spare env built like the others, used only to check actions before a step, so the
    /// check does not read the cache lines the stepping threads write.
    checker: E,
    mode: Autoreset,
    action_low: f64,
    action_high: f64,
    /// Bumped at every chunked step; releases the workers kept warm by [`stay_warm`].
    epoch: Arc<AtomicU64>,
}

impl<E: SubEnv> VecCore<E> {
    fn new(envs: Vec<E>, checker: E, mode: Autoreset, action_low: f64, action_high: f64) -> Self {
        Self {
            states: vec![State::Fresh; envs.len()],
            slots: envs
                .into_iter()
                .map(|env| Slot {
                    env,
                    obs: vec![0.0; E::OBS_DIM],
                })
                .collect(),
            checker,
            mode,
            action_low,
            action_high,
            epoch: Arc::new(AtomicU64::new(0)),
        }
    }

    fn n(&self) -> usize {
        self.slots.len()
    }

    fn obs_array<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArray2<f32>>> {
        let mut flat = Vec::with_capacity(self.n() * E::OBS_DIM);
        for slot in &self.slots {
            flat.extend(slot.obs.iter().map(|&v| v as f32));
        }
        let arr = PyArray2::<f32>::zeros(py, [self.n(), E::OBS_DIM], false);
        arr.readwrite()
            .as_slice_mut()
            .map_err(|e| Error::Py(crate::errors::GfsClikError::new_err(e.to_string())))?
            .copy_from_slice(&flat);
        Ok(arr)
    }

    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        let n = self.n();
        let seeds = read_seeds(seeds, n)?;
        let mask = match mask {
            None => vec![true; n],
            Some(m) => read_mask(m, n)?,
        };
        let results: Vec<CoreResult<()>> = py.detach(|| {
            self.slots
                .par_iter_mut()
                .zip(seeds.par_iter())
                .zip(mask.par_iter())
                .map(|((slot, &seed), &reset)| {
                    if reset {
                        let obs = slot.env.reset(seed)?;
                        slot.set_obs(&obs);
                    }
                    Ok(())
                })
                .collect()
        });
        for (i, r) in results.into_iter().enumerate() {
            if let Err(e) = r {
                // The others were reset: record that before reporting this one.
                for (j, state) in self.states.iter_mut().enumerate() {
                    if mask[j] && j != i {
                        *state = State::Running;
                    }
                }
                return Err(sub_env_error(py, i, e.into()));
            }
        }
        for (state, &reset) in self.states.iter_mut().zip(&mask) {
            if reset {
                *state = State::Running;
            }
        }
        self.obs_array(py)
    }

    /// Reads and checks the actions of the sub-envs that will step (those being autoreset in
    /// `next_step` mode ignore theirs).
    fn read_actions(&self, actions: &Bound<'_, PyAny>) -> Result<Vec<f64>> {
        let (n, a) = (self.n(), E::ACTION_DIM);
        let expected = format!(
            "a float32 (or float64) array of shape ({n}, {a}) with values in [{}, {}]",
            self.action_low, self.action_high
        );
        let flat = read_matrix(actions, n, a, &expected)?;
        for (i, (state, row)) in self.states.iter().zip(flat.chunks_exact(a)).enumerate() {
            match state {
                State::Fresh => {
                    return Err(Error::Py(ResetNeeded::new_err(format!(
                        "sub-env {i} was never reset: call reset before step"
                    ))))
                }
                State::Ended => {}
                State::Running => {
                    if let Err(e) = self.checker.check_action(row) {
                        return Err(Error::Py(ActionError::new_err(format!("sub-env {i}: {e}"))));
                    }
                }
            }
        }
        Ok(flat)
    }

    /// Steps every sub-env in parallel without the interpreter; returns the outcomes in order.
    ///
    /// Whole episodes (genome env) go to rayon's work stealing one sub-env at a time. Cheap
    /// control steps are cut into one contiguous chunk per thread, and the calling thread runs
    /// the first chunk itself while the pool runs the others: one wake-up per step instead of
    /// a fork-join per sub-env, and no pool round trip at all with one thread.
    fn step_all(&mut self, py: Python<'_>, flat: &[f64]) -> Result<Vec<Outcome<E::Info>>> {
        let mode = self.mode;
        let a = E::ACTION_DIM;
        let slots = &mut self.slots;
        let states = &self.states;
        let epoch = &self.epoch;
        let results: Vec<CoreResult<Outcome<E::Info>>> = py.detach(|| {
            let run = |slots: &mut [Slot<E>],
                       states: &[State],
                       actions: &[f64]|
             -> Vec<CoreResult<Outcome<E::Info>>> {
                slots
                    .iter_mut()
                    .zip(states)
                    .zip(actions.chunks_exact(a))
                    .map(|((slot, &state), action)| step_slot(slot, state, action, mode))
                    .collect()
            };
            if E::MIN_TASK <= 1 {
                return slots
                    .par_iter_mut()
                    .zip(states.par_iter())
                    .zip(flat.par_chunks_exact(a))
                    .map(|((slot, &state), action)| step_slot(slot, state, action, mode))
                    .collect();
            }
            let threads = rayon::current_num_threads().max(1);
            let chunk = slots.len().div_ceil(threads).max(E::MIN_TASK);
            let mut outs: Vec<Vec<CoreResult<Outcome<E::Info>>>> = Vec::new();
            outs.resize_with(slots.len().div_ceil(chunk), Vec::new);
            let spawned = outs.len().saturating_sub(1);
            let remaining = AtomicUsize::new(spawned);
            let remaining = &remaining;
            rayon::in_place_scope(|scope| {
                let mut pieces = slots
                    .chunks_mut(chunk)
                    .zip(states.chunks(chunk))
                    .zip(flat.chunks(chunk * a))
                    .zip(outs.iter_mut());
                let first = pieces.next();
                for (((s, st), act), out) in pieces {
                    scope.spawn(move |_| {
                        *out = run(s, st, act);
                        remaining.fetch_sub(1, Ordering::AcqRel);
                    });
                }
                // The chunks are queued: let the warm workers go and take them.
                epoch.fetch_add(1, Ordering::AcqRel);
                if let Some((((s, st), act), out)) = first {
                    *out = run(s, st, act);
                }
                // Spin (briefly) for the other chunks rather than letting the scope park this
                // thread: being woken again costs more than a chunk on a virtual machine.
                let start = Instant::now();
                while remaining.load(Ordering::Acquire) > 0 && start.elapsed() < WARM_SPIN {
                    std::hint::spin_loop();
                }
            });
            if spawned > 0 {
                let seen = epoch.load(Ordering::Acquire);
                for _ in 0..spawned {
                    let epoch = Arc::clone(epoch);
                    rayon::spawn(move || stay_warm(&epoch, seen));
                }
            }
            outs.into_iter().flatten().collect()
        });
        let mut outcomes = Vec::with_capacity(results.len());
        let mut first_error = None;
        for (i, r) in results.into_iter().enumerate() {
            match r {
                Ok(o) => {
                    self.states[i] = o.next;
                    outcomes.push(o);
                }
                Err(e) => {
                    first_error.get_or_insert((i, e));
                }
            }
        }
        match first_error {
            Some((i, e)) => Err(sub_env_error(py, i, e.into())),
            None => Ok(outcomes),
        }
    }

    /// The common part of the step tuple: observations, rewards, flags and `finished`.
    #[allow(clippy::type_complexity)]
    fn assemble<'py>(
        &self,
        py: Python<'py>,
        outcomes: &[Outcome<E::Info>],
    ) -> Result<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyList>,
    )> {
        let n = self.n();
        let mut rewards = Vec::with_capacity(n);
        let mut terminated = Vec::with_capacity(n);
        let mut truncated = Vec::with_capacity(n);
        let finished = PyList::empty(py);
        for (i, o) in outcomes.iter().enumerate() {
            rewards.push(o.reward);
            terminated.push(o.terminated);
            truncated.push(o.truncated);
            if let Some(result) = o.info.as_ref().and_then(E::result) {
                let info = convert::episode_info(py, result)?;
                let final_obs = match &o.final_obs {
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
            self.obs_array(py)?,
            PyArray1::from_slice(py, &rewards),
            PyArray1::from_slice(py, &terminated),
            PyArray1::from_slice(py, &truncated),
            finished,
        ))
    }

    fn scenarios(&self) -> Vec<Option<String>> {
        self.slots.iter().map(|s| s.env.scenario_name()).collect()
    }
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

fn read_num_envs(num_envs: i64) -> Result<usize> {
    usize::try_from(num_envs)
        .ok()
        .filter(|n| (1..=MAX_ENVS).contains(n))
        .ok_or_else(|| {
            config_error(
                "num_envs",
                num_envs,
                &format!("an integer in 1..={MAX_ENVS}"),
            )
        })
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

fn vector_f64<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// N `GfsClik-v0` cores (one step = one closed-loop episode) stepped in parallel.
#[pyclass(module = "gfsclik._core", name = "GenomeVectorCore")]
pub struct PyGenomeVectorCore {
    core: VecCore<GenomeEnv>,
}

#[pymethods]
impl PyGenomeVectorCore {
    /// `num_envs` sub-envs; `scenario` one name or one per sub-env (`train`, `test`,
    /// `mc:<index>`, `random`); `reward` `"neg_j"` or `"neg_log_j"`; `config` JSON text;
    /// `autoreset` `"next_step"` or `"same_step"`.
    #[new]
    #[pyo3(signature = (num_envs, scenario = None, reward = "neg_j", config = None, autoreset = "next_step"))]
    fn new(
        py: Python<'_>,
        num_envs: i64,
        scenario: Option<&Bound<'_, PyAny>>,
        reward: &str,
        config: Option<&str>,
        autoreset: &str,
    ) -> Result<Self> {
        let n = read_num_envs(num_envs)?;
        let cfg = convert::config(config)?;
        let mode = Autoreset::parse(autoreset)?;
        let reward = match reward {
            "neg_j" => RewardTransform::NegJ,
            "neg_log_j" => RewardTransform::NegLogJ,
            _ => {
                return Err(config_error(
                    "reward",
                    format!("{reward:?}"),
                    "\"neg_j\" or \"neg_log_j\"",
                ))
            }
        };
        let default = pyo3::types::PyString::new(py, "train").into_any();
        let sources = read_sources(&cfg, scenario.unwrap_or(&default), n)?;
        let envs = sources
            .into_iter()
            .map(|s| GenomeEnv::new(cfg.clone(), s, reward))
            .collect::<CoreResult<Vec<_>>>()?;
        let checker = GenomeEnv::new(cfg, ScenarioSource::RandomMonteCarlo, reward)?;
        Ok(Self {
            core: VecCore::new(envs, checker, mode, -1.0, 1.0),
        })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.core.n()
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
        (self.core.action_low, self.core.action_high)
    }

    /// `"next_step"` or `"same_step"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        self.core.mode.name()
    }

    /// Resets the sub-envs (those with `mask[i]` true, default all); `seeds[i]` reseeds sub-env
    /// `i` (`None` continues its stream). Returns the observations of all sub-envs.
    #[pyo3(signature = (seeds = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        self.core.reset(py, seeds, mask)
    }

    /// Steps every sub-env: `(obs, rewards, terminated, truncated, info, finished)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let flat = self.core.read_actions(actions)?;
        let outcomes = self.core.step_all(py, &flat)?;
        let (obs, rew, term, trunc, finished) = self.core.assemble(py, &outcomes)?;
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
        self.core.scenarios()
    }
}

/// N `GfsClikSchedule-v0` cores (the agent schedules the gains) stepped in parallel.
#[pyclass(module = "gfsclik._core", name = "ScheduleVectorCore")]
pub struct PyScheduleVectorCore {
    core: VecCore<ScheduleEnv>,
}

#[pymethods]
impl PyScheduleVectorCore {
    /// `num_envs` sub-envs; `scenario` one name or one per sub-env (`train`, `test`,
    /// `mc:<index>`, `random`); `decision_interval` control steps per action; `end_on_violation`
    /// ends an episode at its first limit violation; `config` JSON text; `autoreset`
    /// `"next_step"` or `"same_step"`.
    #[new]
    #[pyo3(signature = (num_envs, scenario = None, decision_interval = 1, end_on_violation = true, config = None, autoreset = "next_step", normalize_actions = true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: i64,
        scenario: Option<&Bound<'_, PyAny>>,
        decision_interval: i64,
        end_on_violation: bool,
        config: Option<&str>,
        autoreset: &str,
        normalize_actions: bool,
    ) -> Result<Self> {
        let n = read_num_envs(num_envs)?;
        let cfg = convert::config(config)?;
        let mode = Autoreset::parse(autoreset)?;
        let decision_interval_steps = usize::try_from(decision_interval)
            .ok()
            .filter(|&k| k >= 1)
            .ok_or_else(|| {
                config_error(
                    "decision_interval",
                    decision_interval,
                    "an integer in 1..=1000000",
                )
            })?;
        let opts = ScheduleEnvConfig {
            decision_interval_steps,
            end_on_violation,
            normalize_actions,
        };
        let default = pyo3::types::PyString::new(py, "train").into_any();
        let sources = read_sources(&cfg, scenario.unwrap_or(&default), n)?;
        let envs = sources
            .into_iter()
            .map(|s| ScheduleEnv::new(cfg.clone(), s, opts.clone()))
            .collect::<CoreResult<Vec<_>>>()?;
        let checker = ScheduleEnv::new(cfg, ScenarioSource::RandomMonteCarlo, opts)?;
        let (lo, hi) = checker.action_bounds();
        Ok(Self {
            core: VecCore::new(envs, checker, mode, lo, hi),
        })
    }

    /// Number of sub-envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.core.n()
    }

    /// Observation length (13).
    #[getter]
    fn observation_dim(&self) -> usize {
        SCHEDULE_OBS_DIM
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
        (self.core.action_low, self.core.action_high)
    }

    /// `"next_step"` or `"same_step"`.
    #[getter]
    fn autoreset(&self) -> &'static str {
        self.core.mode.name()
    }

    /// Resets the sub-envs (those with `mask[i]` true, default all); `seeds[i]` reseeds sub-env
    /// `i` (`None` continues its stream). Returns the observations of all sub-envs.
    #[pyo3(signature = (seeds = None, mask = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<&Bound<'py, PyAny>>,
        mask: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        self.core.reset(py, seeds, mask)
    }

    /// Steps every sub-env: `(obs, rewards, terminated, truncated, info, finished)`; `info` has
    /// the per-step `effort`, `penalty`, `time_s`, `kp`, `kd` of the sub-envs that stepped.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyTuple>> {
        let flat = self.core.read_actions(actions)?;
        let outcomes = self.core.step_all(py, &flat)?;
        let (obs, rew, term, trunc, finished) = self.core.assemble(py, &outcomes)?;
        let info = PyDict::new(py);
        if outcomes.iter().any(|o| o.info.is_some()) {
            let n = outcomes.len();
            let mut cols: [Vec<f64>; 5] = std::array::from_fn(|_| Vec::with_capacity(n));
            let mut mask = Vec::with_capacity(n);
            for o in &outcomes {
                let (v, present) = match &o.info {
                    Some(i) => (i.values, true),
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
        self.core.scenarios()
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
