//! Vector environments: N independent sub-environments ([`GenomeEnv`] or [`ScheduleEnv`])
//! stepped together, in parallel on the current rayon pool.
//!
//! Semantics (the Python vector envs and the SB3 adapter are thin conversions of these):
//!
//! - Every sub-env is independent (its own ChaCha stream, its own episode), so the results do
//!   not depend on the number of threads or on how rayon splits the work.
//! - [`Autoreset::NextStep`] (gymnasium 1.x `NEXT_STEP`): after a sub-env's episode ends, the
//!   next [`VectorEnv::step`] resets it (without a seed, so its stream continues) instead of
//!   stepping it, ignores its action and reports reward 0, `terminated = truncated = false` and
//!   no info. [`Autoreset::SameStep`] (for SB3): a sub-env whose episode ends is reset in the
//!   same step; its observation is then the reset one and the terminal observation comes back
//!   separately, in [`Outcome::final_observation`].
//! - Actions are checked completely before any sub-env moves, so a bad action is an error
//!   naming the sub-env ([`EnvError::SubEnvAction`]) and leaves every sub-env as it was.
//!
//! Bounds: at most [`MAX_ENVS`] sub-envs ([`check_num_envs`] refuses more before anything is
//! allocated); after a parallel step of cheap control steps the pool's workers spin for at most
//! [`WARM_SPIN`] waiting for the next step.

use super::{
    GenomeEnv, RewardTransform, ScenarioSource, ScheduleEnv, ScheduleEnvConfig, ScheduleInfo,
    SharedSets, StepResult, GENOME_OBS_DIM,
};
use crate::config::Config;
use crate::episode::EpisodeResult;
use crate::error::{fmt_gib, EnvError, Result};
use rayon::prelude::*;
use std::fmt::Display;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Most sub-envs one vector env may own (4096): with [`SUB_ENV_BYTES`] each, about 1.2 GB, within
/// a 24 GiB machine with room to spare, and 2000× its 2 cores. A larger count (`100000` killed
/// the interpreter) is refused before anything is allocated, with the memory it would need.
pub const MAX_ENVS: usize = 4096;

/// About how much memory one sub-env takes under the default configuration (~290 KB: the
/// prepared scenario's sampled reference and the env's state), for the refusal message.
pub const SUB_ENV_BYTES: usize = 290_000;

/// How long the pool's workers stay awake (spinning) after a step of cheap control steps, so
/// the next step finds them running: on a virtual machine, waking a parked thread costs tens
/// of microseconds, more than a whole 64-env step. Bounded, so an idle env burns at most this
/// per worker; it changes when work runs, never what it computes.
pub const WARM_SPIN: Duration = Duration::from_micros(500);

/// Checks a requested number of sub-envs against 1..=[`MAX_ENVS`], before anything is built. A
/// count past the cap, whatever its size (`2**64` from Python too), is refused with the memory
/// it would take at [`SUB_ENV_BYTES`] each.
pub fn check_num_envs<T>(requested: T) -> Result<usize>
where
    T: TryInto<i128> + Display + Copy,
{
    let n: Option<i128> = requested.try_into().ok();
    n.filter(|n| (1..=MAX_ENVS as i128).contains(n))
        .and_then(|n| usize::try_from(n).ok())
        .ok_or_else(|| EnvError::InvalidParameter {
            name: "num_envs".into(),
            value: match n {
                Some(n) if n > MAX_ENVS as i128 => format!(
                    "{requested} (about {} at ~{} KB per sub-env)",
                    fmt_gib(n as f64 * SUB_ENV_BYTES as f64),
                    SUB_ENV_BYTES / 1000
                ),
                _ => requested.to_string(),
            },
            expected: format!("an integer in 1..={MAX_ENVS}"),
        })
}

/// Keeps one pool worker busy until `epoch` moves on from `seen` (the next step has queued its
/// chunks) or [`WARM_SPIN`] has passed.
fn stay_warm(epoch: &AtomicU64, seen: u64) {
    let start = Instant::now();
    while epoch.load(Ordering::Acquire) == seen && start.elapsed() < WARM_SPIN {
        std::hint::spin_loop();
    }
}

/// When a sub-env whose episode ended is reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Autoreset {
    /// At the next step, which ignores its action (gymnasium 1.x `NEXT_STEP`; `"next_step"`).
    #[default]
    NextStep,
    /// In the step that ended it; the terminal observation is returned separately (SB3's
    /// convention; `"same_step"`).
    SameStep,
}

impl Autoreset {
    /// The mode's name, `"next_step"` or `"same_step"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::NextStep => "next_step",
            Self::SameStep => "same_step",
        }
    }
}

impl FromStr for Autoreset {
    type Err = EnvError;

    fn from_str(name: &str) -> Result<Self> {
        match name {
            "next_step" => Ok(Self::NextStep),
            "same_step" => Ok(Self::SameStep),
            _ => Err(EnvError::InvalidParameter {
                name: "autoreset".into(),
                value: format!("{name:?}"),
                expected: "\"next_step\" or \"same_step\"".into(),
            }),
        }
    }
}

/// Per-step information of a sub-env, as far as the vector env needs it.
pub trait SubEnvInfo: Send {
    /// The episode's result, when the step ended the episode.
    fn episode_result(&self) -> Option<&EpisodeResult>;
}

impl SubEnvInfo for EpisodeResult {
    #[inline]
    fn episode_result(&self) -> Option<&EpisodeResult> {
        Some(self)
    }
}

impl SubEnvInfo for ScheduleInfo {
    #[inline]
    fn episode_result(&self) -> Option<&EpisodeResult> {
        self.result.as_deref()
    }
}

/// What a vector env needs of a sub-env: implemented by [`GenomeEnv`] and [`ScheduleEnv`].
///
/// The implementations here are marked `#[inline]`: they are thin adapters called once per
/// sub-env step from code monomorphized in other crates (the Python bindings), where a call
/// per step would cost ~1 % of a 0.5 µs control step.
pub trait SubEnv: Send {
    /// Per-step information returned with each step.
    type Info: SubEnvInfo;
    /// Observation length (fixed when the env is built: a [`ScheduleEnv`]'s depends on its
    /// source, see [`super::ScheduleObservation`]).
    fn obs_dim(&self) -> usize;
    /// Action length.
    const ACTION_DIM: usize;
    /// Sub-envs per rayon task: a schedule step is ~0.5 µs, so many go to one task (cut into
    /// one chunk per thread); a genome step is a whole episode, so 1 (work stealing per env).
    const MIN_TASK: usize;
    /// Starts an episode (`seed` reseeds the env's stream); returns the observation.
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>>;
    /// Steps, writing the observation into `obs` (reused: no allocation per step).
    fn step_into(&mut self, action: &[f64], obs: &mut Vec<f64>) -> Result<StepResult<Self::Info>>;
    /// Checks an action exactly as `step_into` would, without stepping.
    fn check_action(&self, action: &[f64]) -> Result<()>;
    /// Bounds (low, high) of every action entry.
    fn action_bounds(&self) -> (f64, f64);
    /// The scenario name of the current episode (`None` before the first reset).
    fn scenario_name(&self) -> Option<String>;
}

impl SubEnv for GenomeEnv {
    type Info = EpisodeResult;
    const ACTION_DIM: usize = GenomeEnv::ACTION_DIM;
    const MIN_TASK: usize = 1;

    #[inline]
    fn obs_dim(&self) -> usize {
        GENOME_OBS_DIM
    }

    #[inline]
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        GenomeEnv::reset(self, seed)
    }

    #[inline]
    fn step_into(
        &mut self,
        action: &[f64],
        obs: &mut Vec<f64>,
    ) -> Result<StepResult<EpisodeResult>> {
        GenomeEnv::step_into(self, action, obs)
    }

    #[inline]
    fn check_action(&self, action: &[f64]) -> Result<()> {
        crate::genome::decode_normalized(action).map(|_| ())
    }

    #[inline]
    fn action_bounds(&self) -> (f64, f64) {
        (-1.0, 1.0)
    }

    fn scenario_name(&self) -> Option<String> {
        self.scenario().map(|s| s.name.clone())
    }
}

impl SubEnv for ScheduleEnv {
    type Info = ScheduleInfo;
    const ACTION_DIM: usize = ScheduleEnv::ACTION_DIM;
    const MIN_TASK: usize = 8;

    #[inline]
    fn obs_dim(&self) -> usize {
        ScheduleEnv::obs_dim(self)
    }

    #[inline]
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        ScheduleEnv::reset(self, seed)
    }

    #[inline]
    fn step_into(
        &mut self,
        action: &[f64],
        obs: &mut Vec<f64>,
    ) -> Result<StepResult<ScheduleInfo>> {
        ScheduleEnv::step_into(self, action, obs)
    }

    #[inline]
    fn check_action(&self, action: &[f64]) -> Result<()> {
        // The core's own check (and normalized mapping), without stepping.
        self.multipliers(action).map(|_| ())
    }

    #[inline]
    fn action_bounds(&self) -> (f64, f64) {
        ScheduleEnv::action_bounds(self)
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
/// states live in [`VectorEnv::states`], written by the calling thread alone, so no cache line
/// is written by two cores during a step).
///
/// Aligned to a cache line, and the observation buffer is the one allocated (in slot order, by
/// the calling thread) when the env was built and is only ever overwritten, so neighbouring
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

/// What one sub-env's step produced; its observation is [`VectorEnv::observation`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome<I> {
    /// Reward of the step (0 on an autoreset step).
    pub reward: f64,
    /// Whether the episode reached a terminal state in this step.
    pub terminated: bool,
    /// Whether it was cut short in this step.
    pub truncated: bool,
    /// The step's information; `None` on an autoreset step (`next_step` mode).
    pub info: Option<I>,
    /// The terminal observation, in `same_step` mode when the episode ended (the sub-env's
    /// observation is then the reset one).
    pub final_observation: Option<Vec<f64>>,
    /// The sub-env's state after the step (carried here so the stepping threads hand back
    /// one value per sub-env).
    next: State,
}

impl<I: SubEnvInfo> Outcome<I> {
    /// The episode's result, when this step ended the sub-env's episode.
    pub fn episode_result(&self) -> Option<&EpisodeResult> {
        self.info.as_ref().and_then(SubEnvInfo::episode_result)
    }
}

/// Steps (or, after an ended episode in `next_step` mode, resets) one sub-env.
fn step_slot<E: SubEnv>(
    slot: &mut Slot<E>,
    state: State,
    action: &[f64],
    mode: Autoreset,
) -> Result<Outcome<E::Info>> {
    if state == State::Ended {
        let obs = slot.env.reset(None)?;
        slot.set_obs(&obs);
        return Ok(Outcome {
            reward: 0.0,
            terminated: false,
            truncated: false,
            info: None,
            final_observation: None,
            next: State::Running,
        });
    }
    let StepResult {
        reward,
        terminated,
        truncated,
        info,
    } = slot.env.step_into(action, &mut slot.obs)?;
    let mut final_observation = None;
    let mut next = State::Running;
    if terminated || truncated {
        match mode {
            Autoreset::NextStep => next = State::Ended,
            Autoreset::SameStep => {
                final_observation = Some(slot.obs.clone());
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
        final_observation,
        next,
    })
}

/// N sub-envs of one kind, stepped together.
pub struct VectorEnv<E: SubEnv> {
    slots: Vec<Slot<E>>,
    /// Episode state of each sub-env (written only by the calling thread).
    states: Vec<State>,
    /// A spare env built like the others, used only to check actions before a step, so the
    /// check does not read the cache lines the stepping threads write.
    checker: E,
    mode: Autoreset,
    /// Bumped at every chunked step; releases the workers kept warm by [`stay_warm`].
    epoch: Arc<AtomicU64>,
    /// Observation length, the same for every sub-env.
    obs_dim: usize,
}

/// N [`GenomeEnv`]s (one step = one closed-loop episode per sub-env).
pub type GenomeVectorEnv = VectorEnv<GenomeEnv>;
/// N [`ScheduleEnv`]s (the agent schedules the gains of N arms).
pub type ScheduleVectorEnv = VectorEnv<ScheduleEnv>;

impl VectorEnv<GenomeEnv> {
    /// One [`GenomeEnv`] over `cfg` per entry of `sources`; the set of each task source is
    /// built once and shared by the sub-envs on it.
    pub fn genome(
        cfg: &Config,
        sources: &[ScenarioSource],
        reward: RewardTransform,
        mode: Autoreset,
    ) -> Result<Self> {
        check_num_envs(sources.len())?;
        let shared = SharedSets::for_sources(cfg, sources)?;
        Self::new(sources, mode, |source| {
            GenomeEnv::with_sets(cfg.clone(), source, reward, &shared)
        })
    }
}

impl VectorEnv<ScheduleEnv> {
    /// One [`ScheduleEnv`] over `cfg` with options `opts` per entry of `sources`; the set of
    /// each task source is built once and shared by the sub-envs on it.
    pub fn schedule(
        cfg: &Config,
        sources: &[ScenarioSource],
        opts: &ScheduleEnvConfig,
        mode: Autoreset,
    ) -> Result<Self> {
        check_num_envs(sources.len())?;
        let shared = SharedSets::for_sources(cfg, sources)?;
        Self::new(sources, mode, |source| {
            ScheduleEnv::with_sets(cfg.clone(), source, opts.clone(), &shared)
        })
    }
}

impl<E: SubEnv> VectorEnv<E> {
    /// One sub-env per entry of `sources`, built by `make`; `make` also builds the spare
    /// env that checks actions (with [`ScenarioSource::RandomMonteCarlo`]). Fails when
    /// `sources` has no entry or more than [`MAX_ENVS`], when `make` fails, or when the
    /// sub-envs' observations differ in length (conveyor and other sources mixed in a
    /// schedule vector env).
    pub fn new(
        sources: &[ScenarioSource],
        mode: Autoreset,
        mut make: impl FnMut(ScenarioSource) -> Result<E>,
    ) -> Result<Self> {
        let n = check_num_envs(sources.len())?;
        let mut slots: Vec<Slot<E>> = Vec::with_capacity(n);
        let mut obs_dim = None;
        for (i, &source) in sources.iter().enumerate() {
            let env = make(source)?;
            let dim = env.obs_dim();
            match obs_dim {
                None => obs_dim = Some(dim),
                Some(first) if first != dim => {
                    return Err(EnvError::InvalidParameter {
                        name: format!("scenario of sub-env {i}"),
                        value: format!(
                            "{} (a {dim}-entry observation)",
                            super::source::describe_source(source)
                        ),
                        expected: format!(
                            "a source with the {first}-entry observation of sub-env 0: every \
                             sub-env on the conveyor task, or none"
                        ),
                    });
                }
                Some(_) => {}
            }
            slots.push(Slot {
                env,
                obs: vec![0.0; dim],
            });
        }
        Ok(Self {
            obs_dim: obs_dim.unwrap_or(0),
            slots,
            states: vec![State::Fresh; n],
            checker: make(ScenarioSource::RandomMonteCarlo)?,
            mode,
            epoch: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Number of sub-envs.
    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> Autoreset {
        self.mode
    }

    /// Bounds (low, high) of every action entry.
    pub fn action_bounds(&self) -> (f64, f64) {
        self.checker.action_bounds()
    }

    /// The current observation of sub-env `index` (zeros before its first reset); `None` when
    /// there is no such sub-env.
    pub fn observation(&self, index: usize) -> Option<&[f64]> {
        self.slots.get(index).map(|s| s.obs.as_slice())
    }

    /// Observation length of every sub-env ([`SubEnv::obs_dim`]).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The current observations of every sub-env, in order, each [`obs_dim`](Self::obs_dim)
    /// long.
    pub fn observations(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        self.slots.iter().map(|s| s.obs.as_slice())
    }

    /// The sub-envs themselves, in order (read-only: they move only through the vector env).
    pub fn envs(&self) -> impl ExactSizeIterator<Item = &E> + '_ {
        self.slots.iter().map(|s| &s.env)
    }

    /// The scenario name of each sub-env's current episode (`None` before its first reset).
    pub fn scenario_names(&self) -> Vec<Option<String>> {
        self.slots.iter().map(|s| s.env.scenario_name()).collect()
    }

    /// Resets the sub-envs with `mask[i]` true (all when `mask` is `None`), in parallel;
    /// `seeds[i]` reseeds sub-env `i` (`None` continues its stream). `seeds` (and `mask`) must
    /// have one entry per sub-env. A sub-env that fails is reported ([`EnvError::SubEnv`], the
    /// first in index order); the others are reset all the same.
    pub fn reset(&mut self, seeds: &[Option<u64>], mask: Option<&[bool]>) -> Result<()> {
        let n = self.num_envs();
        if seeds.len() != n {
            return Err(EnvError::InvalidParameter {
                name: "seeds".into(),
                value: format!("{} seeds", seeds.len()),
                expected: format!("one seed (or None) per sub-env ({n})"),
            });
        }
        let all = vec![true; n];
        let mask = match mask {
            None => all.as_slice(),
            Some(m) if m.len() == n => m,
            Some(m) => {
                return Err(EnvError::InvalidParameter {
                    name: "reset_mask".into(),
                    value: format!("{} values", m.len()),
                    expected: format!("{n} bools"),
                })
            }
        };
        let results: Vec<Result<()>> = self
            .slots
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
            .collect();
        let failed = results
            .into_iter()
            .enumerate()
            .find_map(|(i, r)| r.err().map(|e| (i, e)));
        for (index, (state, &reset)) in self.states.iter_mut().zip(mask).enumerate() {
            // The sub-env reported keeps its state; the others were reset.
            if reset && failed.as_ref().is_none_or(|(i, _)| *i != index) {
                *state = State::Running;
            }
        }
        match failed {
            Some((index, e)) => Err(EnvError::SubEnv {
                index,
                source: Box::new(e),
            }),
            None => Ok(()),
        }
    }

    /// Checks the actions of the sub-envs that will step (those being autoreset in
    /// `next_step` mode ignore theirs), before any moves.
    fn check_actions<A: AsRef<[f64]>>(&self, actions: &[A]) -> Result<()> {
        let n = self.num_envs();
        if actions.len() != n {
            return Err(EnvError::InvalidAction {
                problem: format!("{} action rows", actions.len()),
                expected: format!("one action of {} values per sub-env ({n})", E::ACTION_DIM),
            });
        }
        for (index, (state, action)) in self.states.iter().zip(actions).enumerate() {
            match state {
                State::Fresh => return Err(EnvError::SubEnvNotReset { index }),
                State::Ended => {}
                State::Running => {
                    self.checker.check_action(action.as_ref()).map_err(|e| {
                        EnvError::SubEnvAction {
                            index,
                            source: Box::new(e),
                        }
                    })?;
                }
            }
        }
        Ok(())
    }

    /// Steps every sub-env with its row of `actions` (one per sub-env, each
    /// [`SubEnv::ACTION_DIM`] long), in parallel on the current rayon pool; returns the
    /// outcomes in sub-env order, the observations are then [`observations`](Self::observations).
    ///
    /// Errors: a wrong number of rows ([`EnvError::InvalidAction`]); a sub-env never reset
    /// ([`EnvError::SubEnvNotReset`]) or a refused action ([`EnvError::SubEnvAction`]), the
    /// first in index order, before any sub-env moves; a sub-env that failed while stepping
    /// ([`EnvError::SubEnv`], the first in index order; the others have stepped).
    ///
    /// Whole episodes (genome env) go to rayon's work stealing one sub-env at a time. Cheap
    /// control steps are cut into one contiguous chunk per thread, and the calling thread runs
    /// the first chunk itself while the pool runs the others: one wake-up per step instead of
    /// a fork-join per sub-env, and no pool round trip at all with one thread.
    pub fn step<A: AsRef<[f64]> + Sync>(&mut self, actions: &[A]) -> Result<Vec<Outcome<E::Info>>> {
        self.check_actions(actions)?;
        let mode = self.mode;
        let slots = &mut self.slots;
        let states = &self.states;
        let epoch = &self.epoch;
        let run = |slots: &mut [Slot<E>], states: &[State], actions: &[A]| {
            slots
                .iter_mut()
                .zip(states)
                .zip(actions)
                .map(|((slot, &state), action)| step_slot(slot, state, action.as_ref(), mode))
                .collect::<Vec<_>>()
        };
        let results: Vec<Result<Outcome<E::Info>>> = if E::MIN_TASK <= 1 {
            slots
                .par_iter_mut()
                .zip(states.par_iter())
                .zip(actions.par_iter())
                .map(|((slot, &state), action)| step_slot(slot, state, action.as_ref(), mode))
                .collect()
        } else {
            let threads = rayon::current_num_threads().max(1);
            let chunk = slots.len().div_ceil(threads).max(E::MIN_TASK);
            let mut outs: Vec<Vec<_>> = Vec::new();
            outs.resize_with(slots.len().div_ceil(chunk), Vec::new);
            let spawned = outs.len().saturating_sub(1);
            let remaining = AtomicUsize::new(spawned);
            let remaining = &remaining;
            rayon::in_place_scope(|scope| {
                let mut pieces = slots
                    .chunks_mut(chunk)
                    .zip(states.chunks(chunk))
                    .zip(actions.chunks(chunk))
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
        };
        let mut outcomes = Vec::with_capacity(results.len());
        let mut first_error = None;
        for (index, r) in results.into_iter().enumerate() {
            match r {
                Ok(outcome) => {
                    self.states[index] = outcome.next;
                    outcomes.push(outcome);
                }
                Err(e) => {
                    first_error.get_or_insert((index, e));
                }
            }
        }
        match first_error {
            Some((index, e)) => Err(EnvError::SubEnv {
                index,
                source: Box::new(e),
            }),
            None => Ok(outcomes),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_warm_spin_ends_by_itself_and_at_once_when_released() {
        let epoch = AtomicU64::new(3);
        let start = Instant::now();
        stay_warm(&epoch, 3);
        let spun = start.elapsed();
        assert!(spun >= WARM_SPIN, "{spun:?}");
        assert!(spun < WARM_SPIN + Duration::from_secs(1), "{spun:?}");
        // Already released (the next step has begun): no spin at all.
        let start = Instant::now();
        stay_warm(&epoch, 2);
        assert!(start.elapsed() < WARM_SPIN, "{:?}", start.elapsed());
    }

    #[test]
    fn task_sub_envs_share_one_set_and_do_not_depend_on_the_thread_count() {
        use crate::task::{Split, TaskName};
        let mut cfg = Config::default();
        cfg.tasks.paths.sizes.train_count = 6;
        let task = ScenarioSource::Task(TaskName::Paths, Split::Train);
        let sources = [task, ScenarioSource::RandomMonteCarlo, task, task];
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let opts = ScheduleEnvConfig {
                    decision_interval_steps: 1500,
                    ..Default::default()
                };
                let mut env =
                    VectorEnv::schedule(&cfg, &sources, &opts, Autoreset::SameStep).unwrap();
                let sets: Vec<_> = env.envs().filter_map(|e| e.task_set()).collect();
                assert_eq!(sets.len(), 3);
                assert!(
                    sets.iter().all(|s| std::ptr::eq(*s, sets[0])),
                    "built twice"
                );
                env.reset(&[Some(1), Some(2), Some(3), Some(4)], None)
                    .unwrap();
                let mut names = vec![env.scenario_names()];
                let mut js = Vec::new();
                for _ in 0..12 {
                    for o in env.step(&[[1.0, 1.0]; 4]).unwrap() {
                        if let Some(r) = o.episode_result() {
                            js.push((r.scenario.clone(), r.fitness.to_bits()));
                        }
                    }
                    names.push(env.scenario_names());
                }
                (names, js)
            })
        };
        let (names, js) = run(1);
        assert_eq!(run(3), (names.clone(), js.clone()));
        assert!(!js.is_empty());
        for row in &names {
            for i in [0, 2, 3] {
                assert!(
                    row[i].as_deref().unwrap().starts_with("paths/train:"),
                    "{row:?}"
                );
            }
        }
    }

    #[test]
    fn a_step_releases_the_workers_of_the_step_before() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            let cfg = Config::default();
            let opts = ScheduleEnvConfig {
                decision_interval_steps: 10,
                ..Default::default()
            };
            let sources = [ScenarioSource::RandomMonteCarlo; 16];
            let mut env = VectorEnv::schedule(&cfg, &sources, &opts, Autoreset::NextStep).unwrap();
            env.reset(&[None; 16], None).unwrap();
            let before = env.epoch.load(Ordering::Acquire);
            for _ in 0..5 {
                env.step(&[[1.0, 1.0]; 16]).unwrap();
            }
            // Every chunked step moves the epoch on once, which frees the spinning workers.
            assert_eq!(env.epoch.load(Ordering::Acquire), before + 5);
        });
    }

    #[test]
    fn conveyor_vector_envs_have_17_entries_and_do_not_depend_on_the_thread_count() {
        use crate::gym::testing::{bits, interval, small_conveyor};
        use crate::gym::SCHEDULE_BELT_OBS_DIM;
        use crate::scenario::ScenarioId;
        use crate::task::{Split, TaskName};
        let cfg = small_conveyor();
        let conveyor = ScenarioSource::Task(TaskName::Conveyor, Split::Train);
        let run = |threads: usize| -> Vec<u64> {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut env =
                    VectorEnv::schedule(&cfg, &[conveyor; 11], &interval(200), Autoreset::SameStep)
                        .unwrap();
                assert_eq!(env.obs_dim(), SCHEDULE_BELT_OBS_DIM);
                let seeds: Vec<Option<u64>> = (0..11).map(Some).collect();
                env.reset(&seeds, None).unwrap();
                let mut digest = Vec::new();
                for k in 0..60 {
                    let actions: Vec<[f64; 2]> = (0..11)
                        .map(|i| [0.5 + 0.1 * ((i + k) % 10) as f64, 1.0])
                        .collect();
                    for o in env.step(&actions).unwrap() {
                        digest.push(o.reward.to_bits());
                        if let Some(f) = &o.final_observation {
                            assert_eq!(f.len(), SCHEDULE_BELT_OBS_DIM);
                            digest.extend(bits(f));
                        }
                    }
                    for obs in env.observations() {
                        assert_eq!(obs.len(), SCHEDULE_BELT_OBS_DIM);
                        digest.extend(bits(obs));
                    }
                }
                digest
            })
        };
        assert_eq!(run(1), run(2));
        // Conveyor and static sub-envs together would observe different lengths: refused.
        let mixed = [conveyor, ScenarioSource::Fixed(ScenarioId::Train)];
        let err = VectorEnv::schedule(&cfg, &mixed, &interval(200), Autoreset::SameStep)
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("sub-env 1") && err.contains("\"train\" (a 13-entry observation)"),
            "{err}"
        );
    }
}
