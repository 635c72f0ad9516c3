//! Gym-style environments over the episode loop, in the two modes the Python package wraps.
//!
//! - [`GenomeEnv`]: one step is one whole closed-loop episode; the action is a normalized genome
//!   in [−1, 1]⁶² (decoded by [`crate::genome::decode_normalized`]), the reward −J (or −ln J).
//! - [`ScheduleEnv`]: the agent is the gain scheduler; every `decision_interval_steps` control
//!   steps it sets the K_p and K_d multipliers in [0, gain_scale]; the reward is −Σ τᵀτ·dt and a
//!   penalty when a limit is first violated, so the return of an episode run to its end is −J
//!   (or, with [`RewardTransform::SignedLog`], the signed log of each step's reward).
//!
//! Both follow Gymnasium's conventions: `reset(seed)` reseeds when given a seed; `step` after the
//! episode ended is an error until the next `reset`; randomness comes only from the seeded
//! ChaCha8 stream of the environment.
//!
//! [`vector`] steps N of either kind together, in parallel, with gymnasium's and SB3's
//! autoreset conventions.

use crate::config::Config;
use crate::control::{ExternalScheduler, Gains};
use crate::episode::{Episode, EpisodeResult, PreparedScenario};
use crate::error::{fmt_num, EnvError, Result};
use crate::genome::Genome;
use crate::scenario::{monte_carlo, MonteCarloConfig, Scenario, ScenarioId};
use crate::task::{Split, TaskName, TaskSet};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

pub mod vector;

/// Where each reset takes its scenario from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioSource {
    /// Always the same scenario.
    Fixed(ScenarioId),
    /// A fresh Monte Carlo scenario per reset, drawn with a generator seed taken from the
    /// environment's RNG (so not one of the 200 evaluation trajectories, except by chance).
    RandomMonteCarlo,
    /// An instance of a benchmark task's set per reset, its index drawn uniformly from the
    /// environment's RNG (the set is built once, when the environment is: [`TaskSet::build`]).
    Task(TaskName, Split),
}

/// Task sets built once and shared by several environments (the sub-envs of a vector env), so
/// N environments on one task cost one set, not N.
#[derive(Debug, Clone, Default)]
pub struct SharedSets {
    sets: Vec<Arc<TaskSet>>,
}

impl SharedSets {
    /// No set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds, once each, the set of every [`ScenarioSource::Task`] among `sources`, under
    /// `cfg`.
    pub fn for_sources(cfg: &Config, sources: &[ScenarioSource]) -> Result<Self> {
        let mut shared = Self::new();
        for source in sources {
            if let ScenarioSource::Task(task, split) = *source {
                if shared.get(task, split).is_none() {
                    shared
                        .sets
                        .push(Arc::new(TaskSet::build(cfg, task, split)?));
                }
            }
        }
        Ok(shared)
    }

    /// The set of `task`'s split `split`, if built.
    pub fn get(&self, task: TaskName, split: Split) -> Option<Arc<TaskSet>> {
        self.sets
            .iter()
            .find(|s| s.task == task && s.split == split)
            .cloned()
    }
}

/// The position of the scenario `id` in `set` (the instance's own prepared scenario is then
/// reused instead of being generated again).
fn position_in(set: &TaskSet, id: ScenarioId) -> Option<usize> {
    match id {
        ScenarioId::Instance { task, split, index } => {
            (task == set.task && split == set.split && index < set.len()).then_some(index)
        }
        _ if set.task == TaskName::Paper => {
            let name = id.to_string();
            set.instances
                .iter()
                .position(|i| i.prepared.scenario().name == name)
        }
        _ => None,
    }
}

/// How an environment's reward is made from its untransformed reward r: r = −J in
/// [`GenomeEnv`] (one step is one episode of fitness J), r = −(effort + penalty) of each
/// decision interval in [`ScheduleEnv`] (so the undiscounted return of a whole episode is −J).
/// The transforms only reshape what an agent learns from; rankings are always by J.
///
/// | name         | reward                 | in [`GenomeEnv`]  | in [`ScheduleEnv`]            |
/// |--------------|------------------------|-------------------|-------------------------------|
/// | `neg_j`      | r (default)            | −J                | −(effort + penalty)           |
/// | `neg_log_j`  | −ln max(J, 1)          | −ln max(J, 1)     | refused (needs a whole J)     |
/// | `signed_log` | sign(r)·ln(1 + \|r\|)  | −ln(1 + J)        | −ln(1 + effort + penalty)     |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardTransform {
    /// reward = r: −J, or per decision −(effort + penalty) (default).
    #[default]
    NegJ,
    /// reward = −ln J, which compresses the 10¹⁰–10¹⁵ penalties (J ≥ 1 is floored at 1).
    /// Defined on a whole episode's J, so [`GenomeEnv`] only.
    NegLogJ,
    /// reward = [`signed_log`]\(r) = sign(r)·ln(1 + |r|): the 10¹⁰–10¹⁶ penalties become
    /// ~23–37 while small rewards stay nearly as they are, so they do not wreck value learning.
    SignedLog,
}

/// sign(r)·ln(1 + |r|), the [`RewardTransform::SignedLog`] reward (ln(1 + x) computed as
/// `ln_1p`, exact for small |r|; the sign of a zero is kept).
pub fn signed_log(r: f64) -> f64 {
    r.abs().ln_1p().copysign(r)
}

impl RewardTransform {
    /// Every transform, in the order of the table above.
    pub const ALL: [Self; 3] = [Self::NegJ, Self::NegLogJ, Self::SignedLog];

    /// The transform's name (`neg_j`, `neg_log_j`, `signed_log`), as in the table above and
    /// in serialized configs.
    pub fn name(self) -> &'static str {
        match self {
            Self::NegJ => "neg_j",
            Self::NegLogJ => "neg_log_j",
            Self::SignedLog => "signed_log",
        }
    }

    /// The reward of an episode of fitness J (the [`GenomeEnv`] reward).
    pub fn apply(&self, j: f64) -> f64 {
        match self {
            Self::NegJ => -j,
            Self::NegLogJ => -j.max(1.0).ln(),
            Self::SignedLog => signed_log(-j),
        }
    }

    /// Whether the transform applies to a [`ScheduleEnv`] step's reward (not only to a whole
    /// episode's J).
    pub fn is_per_step(&self) -> bool {
        !matches!(self, Self::NegLogJ)
    }
}

impl std::str::FromStr for RewardTransform {
    type Err = EnvError;

    fn from_str(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| EnvError::InvalidParameter {
                name: "reward".into(),
                value: format!("{name:?}"),
                expected: "\"neg_j\" (reward −J), \"neg_log_j\" (reward −ln max(J, 1)) or \
                           \"signed_log\" (reward sign(r)·ln(1 + |r|) of r = −J)"
                    .into(),
            })
    }
}

/// What `step` returns.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult<I> {
    /// Observation after the step.
    pub observation: Vec<f64>,
    /// Reward of the step.
    pub reward: f64,
    /// Whether the episode reached a terminal state.
    pub terminated: bool,
    /// Whether it was cut short (never, in these environments: time is part of the task).
    pub truncated: bool,
    /// Step information.
    pub info: I,
}

struct ScenarioPicker {
    cfg: Config,
    source: ScenarioSource,
    rng: ChaCha8Rng,
    fixed: Option<PreparedScenario>,
    /// The set of a [`ScenarioSource::Task`] source.
    set: Option<Arc<TaskSet>>,
    /// The last fixed scenario asked for by a per-reset override, kept to skip re-preparing it.
    override_cache: Option<(ScenarioId, PreparedScenario)>,
    /// The last task set asked for by a per-reset override (not the env's own).
    override_set: Option<Arc<TaskSet>>,
}

impl ScenarioPicker {
    fn new(cfg: Config, source: ScenarioSource, shared: &SharedSets) -> Result<Self> {
        cfg.validate()?;
        let (fixed, set) = match source {
            ScenarioSource::Fixed(id) => {
                let scenario = id.build(&cfg)?;
                (Some(PreparedScenario::new(&cfg, &scenario)?), None)
            }
            ScenarioSource::RandomMonteCarlo => (None, None),
            ScenarioSource::Task(task, split) => match shared.get(task, split) {
                Some(set) => (None, Some(set)),
                None => (None, Some(Arc::new(TaskSet::build(&cfg, task, split)?))),
            },
        };
        Ok(Self {
            cfg,
            source,
            rng: ChaCha8Rng::seed_from_u64(0),
            fixed,
            set,
            override_cache: None,
            override_set: None,
        })
    }

    /// The set of `task`'s split `split`: the env's own, or built (and kept) for an override.
    fn task_set(&mut self, task: TaskName, split: Split) -> Result<Arc<TaskSet>> {
        for set in [&self.set, &self.override_set].into_iter().flatten() {
            if set.task == task && set.split == split {
                return Ok(Arc::clone(set));
            }
        }
        let set = Arc::new(TaskSet::build(&self.cfg, task, split)?);
        self.override_set = Some(Arc::clone(&set));
        Ok(set)
    }

    /// The next episode's scenario: from `source` when given (this reset only), else from the
    /// environment's own source. The seed, when given, reseeds the stream first; only random
    /// Monte Carlo scenarios and task instances draw from it. A fixed scenario that is an
    /// instance of the env's own set is that instance (not generated again).
    fn next(
        &mut self,
        seed: Option<u64>,
        source: Option<ScenarioSource>,
    ) -> Result<PreparedScenario> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let source = source.unwrap_or(self.source);
        match (source, &self.fixed) {
            (ScenarioSource::Fixed(_), Some(p)) if self.source == source => Ok(p.clone()),
            (ScenarioSource::Fixed(id), _) => {
                if let Some(set) = &self.set {
                    if let Some(i) = position_in(set, id) {
                        return Ok(set.instances[i].prepared.clone());
                    }
                }
                if let Some((cached, p)) = &self.override_cache {
                    if *cached == id {
                        return Ok(p.clone());
                    }
                }
                let scenario = id.build(&self.cfg)?;
                let p = PreparedScenario::new(&self.cfg, &scenario)?;
                self.override_cache = Some((id, p.clone()));
                Ok(p)
            }
            (ScenarioSource::RandomMonteCarlo, _) => {
                let mc = MonteCarloConfig {
                    // 63 bits: seeds stay writable as TOML integers.
                    seed: self.rng.next_u64() >> 1,
                    ..self.cfg.monte_carlo.clone()
                };
                let scenario = monte_carlo(&self.cfg.arm, &mc, 0)?;
                let scenario = Scenario {
                    name: format!("mc-seed:{}", mc.seed),
                    ..scenario
                };
                PreparedScenario::new(&self.cfg, &scenario)
            }
            (ScenarioSource::Task(task, split), _) => {
                let set = self.task_set(task, split)?;
                // Drawn as a u64, so the index does not depend on the platform's usize.
                let index = self.rng.gen_range(0..set.len() as u64) as usize;
                Ok(set.instances[index].prepared.clone())
            }
        }
    }
}

/// Length of the [`GenomeEnv`] observation.
pub const GENOME_OBS_DIM: usize = 14;

/// Describes a scenario as 14 numbers: the start pose q(0) (3, rad), the reference position at
/// t = 0, T/4, T/2, 3T/4, T (10, m) and the duration T (1, s).
pub fn scenario_observation(prepared: &PreparedScenario) -> Vec<f64> {
    let s = prepared.scenario();
    let mut obs = Vec::with_capacity(GENOME_OBS_DIM);
    obs.extend_from_slice(&s.q0_rad);
    let n = prepared.steps();
    for i in 0..5 {
        let r = prepared.reference(n * i / 4);
        obs.extend_from_slice(&[r.x.x, r.x.y]);
    }
    obs.push(s.trajectory.duration_s);
    obs
}

/// Bounds of every observation entry, (low, high), as long as the observation.
pub type Bounds = (Vec<f64>, Vec<f64>);

/// Angles are reported within ±4π rad (a joint that far out has long left its limits).
const ANGLE_BOUND_RAD: f64 = 4.0 * std::f64::consts::PI;

/// Bounds of the [`GenomeEnv`] observation: start angles ±4π rad, reference positions within
/// ±1.5 × the arm's reach (m), duration in [0, the longest episode] (s). They hold for every
/// scenario the environments build.
pub fn genome_observation_bounds(cfg: &Config) -> Bounds {
    let (mut lo, mut hi) = (vec![0.0; GENOME_OBS_DIM], vec![0.0; GENOME_OBS_DIM]);
    let pos = 1.5 * cfg.arm.reach_m();
    for i in 0..GENOME_OBS_DIM {
        let b = match i {
            0..=2 => ANGLE_BOUND_RAD,
            3..=12 => pos,
            _ => 0.0,
        };
        (lo[i], hi[i]) = (-b, b);
    }
    hi[13] = crate::episode::MAX_STEPS as f64 * cfg.simulation.dt_s;
    (lo, hi)
}

/// Bounds of the first [`SCHEDULE_OBS_DIM`] entries of the [`ScheduleEnv`] observation (all
/// of it but the belt's), entry by entry: e/e_norm within ±2.5 L/e_norm
/// (|x_d| ≤ 1.5 L, |r₃| ≤ L, L the reach); ė/ė_norm within ±4 L·ω_div/ė_norm (ω_div the
/// divergence joint speed); FIS inputs [0, 1] and [−1, 1]; angles ±4π rad; joint speeds
/// ±ω_div rad/s; t/T in [0, 1]. Only a state that already failed (a joint beyond 4π, or
/// faster than ω_div on the last step of a diverged episode) can exceed them, and is clipped.
/// [`ScheduleObservation::bounds`] adds the belt's.
pub fn schedule_observation_bounds(
    cfg: &Config,
) -> ([f64; SCHEDULE_OBS_DIM], [f64; SCHEDULE_OBS_DIM]) {
    let reach = cfg.arm.reach_m();
    let speed = cfg.fitness.divergence_joint_speed_radps;
    let e = 2.5 * reach / cfg.scheduler.e_norm_m;
    let edot = 4.0 * reach * speed / cfg.scheduler.edot_norm_mps;
    let hi = [
        e,
        e,
        edot,
        edot,
        1.0,
        1.0,
        ANGLE_BOUND_RAD,
        ANGLE_BOUND_RAD,
        ANGLE_BOUND_RAD,
        speed,
        speed,
        speed,
        1.0,
    ];
    let mut lo = hi.map(|v| -v);
    lo[4] = 0.0;
    lo[12] = 0.0;
    (lo, hi)
}

/// Clips `obs` into `bounds` entry by entry; a non-finite entry (possible only after a
/// divergence) reads 0.
fn clip_observation(obs: &mut [f64], bounds: &(impl AsRef<[f64]>, impl AsRef<[f64]>)) {
    for ((v, &lo), &hi) in obs.iter_mut().zip(bounds.0.as_ref()).zip(bounds.1.as_ref()) {
        *v = if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
    }
}

/// One step = one closed-loop episode with the GFS built from the action.
pub struct GenomeEnv {
    picker: ScenarioPicker,
    reward: RewardTransform,
    /// The scenario of the current (or just finished) episode.
    current: Option<PreparedScenario>,
    /// Whether the current episode still awaits its one step.
    open: bool,
    record_trace: bool,
    bounds: Bounds,
}

impl GenomeEnv {
    /// Action dimension (62).
    pub const ACTION_DIM: usize = crate::genome::GENOME_LEN;

    /// An environment over `cfg` taking scenarios from `source`.
    pub fn new(cfg: Config, source: ScenarioSource, reward: RewardTransform) -> Result<Self> {
        Self::with_sets(cfg, source, reward, &SharedSets::new())
    }

    /// As [`new`](Self::new), taking the set of a [`ScenarioSource::Task`] from `shared` when it
    /// is there (built under the same config) instead of building it.
    pub fn with_sets(
        cfg: Config,
        source: ScenarioSource,
        reward: RewardTransform,
        shared: &SharedSets,
    ) -> Result<Self> {
        let bounds = genome_observation_bounds(&cfg);
        Ok(Self {
            bounds,
            picker: ScenarioPicker::new(cfg, source, shared)?,
            reward,
            current: None,
            open: false,
            record_trace: false,
        })
    }

    /// Bounds (low, high) of the observation entries ([`genome_observation_bounds`]);
    /// observations are clipped to them (they hold for every scenario the env builds).
    pub fn observation_bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// Whether `step` records the per-step trace into its result (for rendering the path).
    pub fn set_record_trace(&mut self, record: bool) {
        self.record_trace = record;
    }

    /// Starts an episode; returns the scenario observation.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        self.reset_from(seed, None)
    }

    /// Starts an episode on a scenario from `source` (this episode only; `None` = the
    /// environment's own source); returns the scenario observation.
    pub fn reset_from(
        &mut self,
        seed: Option<u64>,
        source: Option<ScenarioSource>,
    ) -> Result<Vec<f64>> {
        let prepared = self.picker.next(seed, source)?;
        let mut obs = scenario_observation(&prepared);
        clip_observation(&mut obs, &self.bounds);
        self.current = Some(prepared);
        self.open = true;
        Ok(obs)
    }

    /// The scenario of the current episode (still available after its step).
    pub fn scenario(&self) -> Option<&Scenario> {
        self.current.as_ref().map(|p| p.scenario())
    }

    /// The set a [`ScenarioSource::Task`] environment draws its instances from.
    pub fn task_set(&self) -> Option<&TaskSet> {
        self.picker.set.as_deref()
    }

    /// The prepared scenario of the current episode (still available after its step).
    pub fn prepared(&self) -> Option<&PreparedScenario> {
        self.current.as_ref()
    }

    /// Runs the episode with the GFS decoded from the normalized genome `action`.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult<EpisodeResult>> {
        let prepared = match (&self.current, self.open) {
            (Some(p), true) => p,
            _ => {
                return Err(EnvError::NeedsReset(
                    "GenomeEnv episodes last one step".into(),
                ))
            }
        };
        // A rejected action leaves the episode open.
        let genome = Genome::from_normalized(action)?;
        let mut scheduler =
            crate::control::FuzzyScheduler::new(genome, prepared.scheduler_config().gain_scale);
        let result = crate::episode::run(prepared, &mut scheduler, self.record_trace);
        self.open = false;
        let mut observation = scenario_observation(prepared);
        clip_observation(&mut observation, &self.bounds);
        Ok(StepResult {
            observation,
            reward: self.reward.apply(result.fitness),
            terminated: true,
            truncated: false,
            info: result,
        })
    }
}

/// Most control steps between two decisions of the per-step env's agent
/// ([`ScheduleEnvConfig::decision_interval_steps`]; a study's `decision_interval_ms` is checked
/// against it under the study's control step).
pub const MAX_DECISION_INTERVAL_STEPS: usize = 1_000_000;

/// Options of the per-step environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleEnvConfig {
    /// Control steps per agent decision (1 = every 1 ms step; 50 = every 50 ms).
    pub decision_interval_steps: usize,
    /// End the episode at the first limit violation (with its penalty as reward). When false
    /// the episode always runs to the end and each penalty is paid once, so the return is −J.
    pub end_on_violation: bool,
    /// Actions in [−1, 1], mapped to the multipliers m = (a + 1)·gain_scale/2 (a = 0 is plain
    /// CLIK), instead of raw multipliers in [0, gain_scale]. Default false here (the core's
    /// natural unit); the Python environments default to true, the space RL libraries and
    /// gymnasium's checker expect.
    pub normalize_actions: bool,
    /// The reward of each step, from r = −(effort + penalty): [`RewardTransform::NegJ`]
    /// (r itself, default) or [`RewardTransform::SignedLog`].
    pub reward: RewardTransform,
}

impl Default for ScheduleEnvConfig {
    fn default() -> Self {
        Self {
            decision_interval_steps: 1,
            end_on_violation: true,
            normalize_actions: false,
            reward: RewardTransform::NegJ,
        }
    }
}

/// Length of the [`ScheduleEnv`] observation on a scenario without a belt (every task but
/// `conveyor`): [`ScheduleObservation::Base`].
pub const SCHEDULE_OBS_DIM: usize = 13;

/// Length of the [`ScheduleEnv`] observation on the `conveyor` task:
/// [`ScheduleObservation::Belt`], the [`SCHEDULE_OBS_DIM`] entries and 4 of the belt.
pub const SCHEDULE_BELT_OBS_DIM: usize = SCHEDULE_OBS_DIM + 4;

/// The bound on each belt velocity component (m/s): the fastest belt a scenario may have.
pub const BELT_VELOCITY_BOUND_MPS: f64 = crate::trajectory::MAX_BELT_SPEED_MPS;

/// The layout of a [`ScheduleEnv`] observation, fixed when the env is built from its
/// [`ScenarioSource`] ([`for_source`](Self::for_source)); the one definition of its entries'
/// names and bounds (the Python package reads them from here).
///
/// | Num | Entry                                              | Low          | High        |
/// |-----|----------------------------------------------------|--------------|-------------|
/// | 0–1 | e/e_norm, the controller's task-space error (x, y) | −2.5 L/e_norm| 2.5 L/e_norm|
/// | 2–3 | ė/ė_norm, its rate (x, y)                          | −4 L ω_div/ė_norm | 4 L ω_div/ė_norm |
/// | 4   | FIS input e (clamped)                              | 0            | 1           |
/// | 5   | FIS input ė (clamped)                              | −1           | 1           |
/// | 6–8 | q, measured joint angles (rad)                     | −4π          | 4π          |
/// | 9–11| q̇, measured joint speeds (rad/s)                   | −ω_div       | ω_div       |
/// | 12  | t/T, time fraction                                 | 0            | 1           |
/// | 13–14 | belt velocity v·d (x, y; m/s), `Belt` only       | −2           | 2           |
/// | 15  | (t − t_h)/T, signed time to the hand-over, `Belt` only | −1       | 1           |
/// | 16  | 1 while the arm holds the object, else 0, `Belt` only | 0         | 1           |
///
/// Entries 0–11 are what the controller measures ([`Episode::measured_state`]): with the sensor
/// effects of the `noisy` task (noise, encoder quantization, finite-difference speeds) they
/// are the noisy values, never the true state; without them, the true state. The layout is
/// the same either way.
///
/// t_h is [`Belt::handover_s`](crate::trajectory::Belt::handover_s), T the trajectory's
/// duration; entry 16 follows the plant's own rule
/// ([`PreparedScenario::holds_object_at`]), also for a massless object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleObservation {
    /// The [`SCHEDULE_OBS_DIM`] entries 0–12 (every source but the `conveyor` task's).
    Base,
    /// The [`SCHEDULE_BELT_OBS_DIM`] entries 0–16 (the `conveyor` task, its sets or one of
    /// its instances).
    Belt,
}

impl ScheduleObservation {
    /// Every layout.
    pub const ALL: [Self; 2] = [Self::Base, Self::Belt];

    /// The entries' names, in order (the longest layout's; a layout has the first
    /// [`dim`](Self::dim)).
    const NAMES: [&'static str; SCHEDULE_BELT_OBS_DIM] = [
        "e_x",
        "e_y",
        "edot_x",
        "edot_y",
        "fis_e",
        "fis_edot",
        "q1",
        "q2",
        "q3",
        "dq1",
        "dq2",
        "dq3",
        "t_frac",
        "belt_vx",
        "belt_vy",
        "t_handover_frac",
        "holds_object",
    ];

    /// The layout of a [`ScheduleEnv`] taking its scenarios from `source`: [`Self::Belt`]
    /// when they have a belt (the `conveyor` task or one of its instances), else
    /// [`Self::Base`].
    pub fn for_source(source: ScenarioSource) -> Self {
        match source {
            ScenarioSource::Task(TaskName::Conveyor, _)
            | ScenarioSource::Fixed(ScenarioId::Instance {
                task: TaskName::Conveyor,
                ..
            }) => Self::Belt,
            _ => Self::Base,
        }
    }

    /// Number of entries.
    pub fn dim(self) -> usize {
        match self {
            Self::Base => SCHEDULE_OBS_DIM,
            Self::Belt => SCHEDULE_BELT_OBS_DIM,
        }
    }

    /// A stable id of the layout (`schedule-13`, `schedule-belt-17`), for run keys.
    pub fn id(self) -> &'static str {
        match self {
            Self::Base => "schedule-13",
            Self::Belt => "schedule-belt-17",
        }
    }

    /// The entries' names, in order.
    pub fn names(self) -> &'static [&'static str] {
        &Self::NAMES[..self.dim()]
    }

    /// Bounds (low, high) of every entry under `cfg` (see the table above and
    /// [`schedule_observation_bounds`]).
    pub fn bounds(self, cfg: &Config) -> Bounds {
        let (lo, hi) = schedule_observation_bounds(cfg);
        let (mut lo, mut hi) = (lo.to_vec(), hi.to_vec());
        if self == Self::Belt {
            let v = BELT_VELOCITY_BOUND_MPS;
            lo.extend_from_slice(&[-v, -v, -1.0, 0.0]);
            hi.extend_from_slice(&[v, v, 1.0, 1.0]);
        }
        (lo, hi)
    }

    /// Appends the observation of `episode` to `out`, unclipped (no allocation when `out` has
    /// room): normalised error e/e_norm (2), its rate ė/ė_norm (2), the two FIS inputs (2),
    /// q (3, rad), q̇ (3, rad/s), the time fraction t/T (1) and, in [`Self::Belt`], the belt
    /// velocity (2, m/s), (t − t_h)/T (1) and whether the arm holds the object (1; all four 0
    /// on a scenario without a belt, which [`ScheduleEnv`] never gives this layout).
    pub fn write(self, episode: &Episode, out: &mut Vec<f64>) {
        let prepared = episode.prepared();
        let cfg = prepared.scheduler_config();
        let (e, edot) = episode.tracking_error();
        let (e_in, edot_in) = cfg.fis_inputs(&e, &edot);
        // What a real controller could know: the measurement, never the true state (the same
        // values without sensor effects).
        let s = episode.measured_state();
        out.extend_from_slice(&[e.x / cfg.e_norm_m, e.y / cfg.e_norm_m]);
        out.extend_from_slice(&[edot.x / cfg.edot_norm_mps, edot.y / cfg.edot_norm_mps]);
        out.extend_from_slice(&[e_in, edot_in]);
        out.extend(s.q.iter().chain(s.dq.iter()));
        out.push(episode.step_index() as f64 / prepared.steps() as f64);
        if self == Self::Belt {
            let trajectory = &prepared.scenario().trajectory;
            let held = prepared.holds_object_at(episode.step_index());
            match (&trajectory.belt, held) {
                (Some(belt), Some(held)) => {
                    let v = belt.velocity();
                    let to_handover =
                        (episode.time_s() - belt.handover_s()) / trajectory.duration_s;
                    out.extend_from_slice(&[v.x, v.y, to_handover, f64::from(u8::from(held))]);
                }
                _ => out.extend_from_slice(&[0.0; 4]),
            }
        }
    }

    /// The observation of `episode`, unclipped (see [`write`](Self::write)).
    pub fn observe(self, episode: &Episode) -> Vec<f64> {
        let mut obs = Vec::with_capacity(self.dim());
        self.write(episode, &mut obs);
        obs
    }
}

/// How a source is written in errors: a scenario id, `random` or `task <task>/<split>`.
fn describe_source(source: ScenarioSource) -> String {
    match source {
        ScenarioSource::Fixed(id) => format!("{:?}", id.to_string()),
        ScenarioSource::RandomMonteCarlo => "\"random\"".into(),
        ScenarioSource::Task(task, split) => format!("task {task}/{split}"),
    }
}

/// Per-step information of [`ScheduleEnv`].
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduleInfo {
    /// Σ τᵀτ·dt over this decision interval.
    pub effort: f64,
    /// Penalties first incurred in this interval.
    pub penalty: f64,
    /// Simulated time after the step (s).
    pub time_s: f64,
    /// Multipliers applied.
    pub gains: Gains,
    /// The episode's result, on the last step.
    pub result: Option<EpisodeResult>,
}

/// The agent schedules the gains at every decision step.
pub struct ScheduleEnv {
    picker: ScenarioPicker,
    opts: ScheduleEnvConfig,
    /// The current (or just finished) episode.
    episode: Option<Episode>,
    /// Whether the current episode has ended (kept for rendering until the next reset).
    ended: bool,
    scheduler: ExternalScheduler,
    /// The plant's end-effector positions at every control step so far, when recording.
    path: Option<Vec<[f64; 2]>>,
    /// The observation layout, fixed by the env's own source.
    layout: ScheduleObservation,
    bounds: Bounds,
}

impl ScheduleEnv {
    /// Action dimension: [K_p multiplier, K_d multiplier].
    pub const ACTION_DIM: usize = 2;

    /// An environment over `cfg` taking scenarios from `source`.
    pub fn new(cfg: Config, source: ScenarioSource, opts: ScheduleEnvConfig) -> Result<Self> {
        Self::with_sets(cfg, source, opts, &SharedSets::new())
    }

    /// As [`new`](Self::new), taking the set of a [`ScenarioSource::Task`] from `shared` when it
    /// is there (built under the same config) instead of building it.
    pub fn with_sets(
        cfg: Config,
        source: ScenarioSource,
        opts: ScheduleEnvConfig,
        shared: &SharedSets,
    ) -> Result<Self> {
        if !(1..=MAX_DECISION_INTERVAL_STEPS).contains(&opts.decision_interval_steps) {
            return Err(EnvError::InvalidParameter {
                name: "decision_interval_steps".into(),
                value: opts.decision_interval_steps.to_string(),
                expected: format!("an integer in 1..={MAX_DECISION_INTERVAL_STEPS}"),
            });
        }
        if !opts.reward.is_per_step() {
            return Err(EnvError::InvalidParameter {
                name: "reward".into(),
                value: format!("{:?}", opts.reward.name()),
                expected: "\"neg_j\" (reward −(effort + penalty) per step, return −J) or \
                           \"signed_log\" (its sign(r)·ln(1 + |r|))"
                    .into(),
            });
        }
        let max = cfg.scheduler.gain_scale;
        let layout = ScheduleObservation::for_source(source);
        let bounds = layout.bounds(&cfg);
        Ok(Self {
            layout,
            bounds,
            picker: ScenarioPicker::new(cfg, source, shared)?,
            opts,
            episode: None,
            ended: false,
            scheduler: ExternalScheduler::new(max),
            path: None,
        })
    }

    /// The accepted range of each multiplier.
    pub fn action_range(&self) -> (f64, f64) {
        self.scheduler.range()
    }

    /// Bounds (low, high) of each action entry: (−1, 1) when actions are normalized, else
    /// [`action_range`](Self::action_range).
    pub fn action_bounds(&self) -> (f64, f64) {
        if self.opts.normalize_actions {
            (-1.0, 1.0)
        } else {
            self.action_range()
        }
    }

    /// The [K_p, K_d] multipliers an action means, after checking it fits the action space
    /// (length 2, finite, within [`action_bounds`](Self::action_bounds)); nothing is clamped.
    pub fn multipliers(&self, action: &[f64]) -> Result<[f64; 2]> {
        if action.len() != Self::ACTION_DIM {
            return Err(EnvError::InvalidAction {
                problem: format!("{} values", action.len()),
                expected: "2 values [kp multiplier, kd multiplier]".into(),
            });
        }
        let mut m = [action[0], action[1]];
        if self.opts.normalize_actions {
            let scale = 0.5 * self.action_range().1;
            for (name, a) in ["kp", "kd"].iter().zip(m.iter_mut()) {
                if !(a.is_finite() && (-1.0..=1.0).contains(a)) {
                    return Err(EnvError::InvalidAction {
                        problem: format!("normalized {name} multiplier = {}", fmt_num(*a)),
                        expected: "a finite number in [-1, 1] (multiplier (a + 1)·gain_scale/2)"
                            .into(),
                    });
                }
                *a = (*a + 1.0) * scale;
            }
        }
        self.scheduler.check(m[0], m[1])?;
        Ok(m)
    }

    /// Bounds (low, high) of the observation entries ([`ScheduleObservation::bounds`]);
    /// `reset` and `step` clip observations to them (they bind only in failed states).
    pub fn observation_bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The observation layout, fixed by the env's source when it was built.
    pub fn observation_layout(&self) -> ScheduleObservation {
        self.layout
    }

    /// Observation length: [`SCHEDULE_BELT_OBS_DIM`] on the `conveyor` task, else
    /// [`SCHEDULE_OBS_DIM`].
    pub fn obs_dim(&self) -> usize {
        self.layout.dim()
    }

    /// The options the environment was built with.
    pub fn options(&self) -> &ScheduleEnvConfig {
        &self.opts
    }

    /// Whether to record the end-effector path at every control step (for rendering), from the
    /// next reset on.
    pub fn set_record_path(&mut self, record: bool) {
        self.path = record.then(Vec::new);
    }

    /// The end-effector path recorded so far in this episode (empty when not recording).
    pub fn path(&self) -> &[[f64; 2]] {
        self.path.as_deref().unwrap_or(&[])
    }

    /// Starts an episode at the scenario's start pose; returns the first observation.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        self.reset_from(seed, None)
    }

    /// Starts an episode on a scenario from `source` (this episode only; `None` = the
    /// environment's own source); returns the first observation. A `source` whose
    /// observation layout is not the env's (a static scenario for a conveyor env, or the
    /// other way round) is refused: the observation's length is fixed when the env is built.
    pub fn reset_from(
        &mut self,
        seed: Option<u64>,
        source: Option<ScenarioSource>,
    ) -> Result<Vec<f64>> {
        if let Some(source) = source {
            let layout = ScheduleObservation::for_source(source);
            if layout != self.layout {
                return Err(EnvError::InvalidParameter {
                    name: "scenario".into(),
                    value: format!(
                        "{} (a {}-entry observation)",
                        describe_source(source),
                        layout.dim()
                    ),
                    expected: match self.layout {
                        ScheduleObservation::Belt => format!(
                            "a conveyor scenario (`conveyor/<split>:<index>`), as this env's \
                             conveyor task: its observation has {} entries, with the belt's",
                            self.layout.dim()
                        ),
                        ScheduleObservation::Base => format!(
                            "a scenario without a belt, as this env's own: its observation \
                             has {} entries (build a conveyor env, task `conveyor`, for the \
                             belt's)",
                            self.layout.dim()
                        ),
                    },
                });
            }
        }
        let prepared = self.picker.next(seed, source)?;
        let episode = Episode::new(&prepared, false);
        let mut obs = self.layout.observe(&episode);
        clip_observation(&mut obs, &self.bounds);
        if let Some(path) = self.path.as_mut() {
            path.clear();
            path.push(Self::end_effector(&episode));
        }
        self.episode = Some(episode);
        self.ended = false;
        Ok(obs)
    }

    /// The scenario of the current episode (still available after it ended).
    pub fn scenario(&self) -> Option<&Scenario> {
        self.episode.as_ref().map(|e| e.prepared().scenario())
    }

    /// The set a [`ScenarioSource::Task`] environment draws its instances from.
    pub fn task_set(&self) -> Option<&TaskSet> {
        self.picker.set.as_deref()
    }

    /// The current episode (still available after it ended, until the next reset).
    pub fn episode(&self) -> Option<&Episode> {
        self.episode.as_ref()
    }

    /// The plant's end-effector position now (m).
    fn end_effector(episode: &Episode) -> [f64; 2] {
        let r = episode
            .prepared()
            .plant()
            .forward_kinematics(&episode.state().q);
        [r[2].x, r[2].y]
    }

    /// The observation of `episode` in this env's layout, unclipped (`reset` and `step` clip
    /// it to [`ScheduleEnv::observation_bounds`]); see [`ScheduleObservation::write`].
    pub fn observation(&self, episode: &Episode) -> Vec<f64> {
        self.layout.observe(episode)
    }

    /// Appends the [observation](Self::observation) to `out` (no allocation when it has room).
    pub fn write_observation(&self, episode: &Episode, out: &mut Vec<f64>) {
        self.layout.write(episode, out);
    }

    /// Applies the multipliers for the next decision interval.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult<ScheduleInfo>> {
        let mut observation = Vec::with_capacity(self.obs_dim());
        let out = self.step_into(action, &mut observation)?;
        let StepCore {
            reward,
            terminated,
            info,
        } = out;
        Ok(StepResult {
            observation,
            reward,
            terminated,
            truncated: false,
            info,
        })
    }

    /// [`step`](Self::step) writing the observation into `observation` (cleared first), so a
    /// caller can reuse one buffer.
    pub fn step_into(&mut self, action: &[f64], observation: &mut Vec<f64>) -> Result<StepCore> {
        match (self.episode.is_some(), self.ended) {
            (true, false) => {}
            (true, true) => return Err(EnvError::NeedsReset("the episode has ended".into())),
            (false, _) => return Err(EnvError::NeedsReset("call reset before step".into())),
        }
        let [kp, kd] = self.multipliers(action)?;
        self.scheduler.set(kp, kd)?;
        let Some(episode) = self.episode.as_mut() else {
            return Err(EnvError::NeedsReset("call reset before step".into()));
        };
        let (mut effort, mut penalty) = (0.0, 0.0);
        let mut gains = Gains::UNIT;
        for _ in 0..self.opts.decision_interval_steps {
            let out = episode.step(&mut self.scheduler);
            effort += out.effort;
            penalty += out.new_penalty;
            gains = out.gains;
            if let Some(path) = self.path.as_mut() {
                path.push(Self::end_effector(episode));
            }
            if out.done || (self.opts.end_on_violation && penalty > 0.0) {
                break;
            }
        }
        let terminated = episode.is_done() || (self.opts.end_on_violation && penalty > 0.0);
        observation.clear();
        self.layout.write(episode, observation);
        clip_observation(observation, &self.bounds);
        let time_s = episode.time_s();
        let result = terminated.then(|| episode.result());
        self.ended = terminated;
        Ok(StepCore {
            reward: match self.opts.reward {
                RewardTransform::SignedLog => signed_log(-(effort + penalty)),
                // `new` refuses the transforms that need a whole episode.
                _ => -(effort + penalty),
            },
            terminated,
            info: ScheduleInfo {
                effort,
                penalty,
                time_s,
                gains,
                result,
            },
        })
    }
}

/// What [`ScheduleEnv::step_into`] returns besides the observation (never truncated).
#[derive(Debug, Clone, PartialEq)]
pub struct StepCore {
    /// Reward of the step: −(effort + penalty), transformed by [`ScheduleEnvConfig::reward`].
    pub reward: f64,
    /// Whether the episode ended (trajectory finished, diverged, or a violation with
    /// `end_on_violation`).
    pub terminated: bool,
    /// Step information.
    pub info: ScheduleInfo,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn reset_can_override_the_scenario_for_one_episode() {
        let cfg = Config::default();
        let mut env = GenomeEnv::new(
            cfg.clone(),
            ScenarioSource::Fixed(ScenarioId::Train),
            RewardTransform::NegJ,
        )
        .unwrap();
        env.reset_from(None, Some(ScenarioSource::Fixed(ScenarioId::Test)))
            .unwrap();
        assert_eq!(env.scenario().unwrap().name, "test");
        env.reset(None).unwrap();
        assert_eq!(env.scenario().unwrap().name, "train");
        // A random override draws from the seeded stream like a random env.
        let mut random =
            GenomeEnv::new(cfg, ScenarioSource::RandomMonteCarlo, RewardTransform::NegJ).unwrap();
        let a = random.reset(Some(5)).unwrap();
        let b = env
            .reset_from(Some(5), Some(ScenarioSource::RandomMonteCarlo))
            .unwrap();
        assert_eq!(a, b);
        assert!(env
            .reset_from(
                None,
                Some(ScenarioSource::Fixed(ScenarioId::MonteCarlo(999)))
            )
            .is_err());
    }

    fn small_tasks() -> Config {
        let mut cfg = Config::default();
        let sizes = crate::task::SetSizes {
            train_count: 5,
            heldout_count: 3,
        };
        cfg.tasks.paths.sizes = sizes;
        cfg.tasks.payload.sizes = sizes;
        cfg.monte_carlo.count = 3;
        cfg
    }

    /// The instance names of `n` resets (the first with `seed`).
    fn draws(env: &mut GenomeEnv, seed: u64, n: usize) -> Vec<String> {
        (0..n)
            .map(|k| {
                env.reset((k == 0).then_some(seed)).unwrap();
                env.scenario().unwrap().name.clone()
            })
            .collect()
    }

    #[test]
    fn task_envs_draw_seeded_instances_of_their_set() {
        let cfg = small_tasks();
        let source = ScenarioSource::Task(TaskName::Paths, Split::Train);
        let mut env = GenomeEnv::new(cfg.clone(), source, RewardTransform::NegJ).unwrap();
        let set = TaskSet::build(&cfg, TaskName::Paths, Split::Train).unwrap();
        assert_eq!(env.task_set().unwrap().names(), set.names());
        let a = draws(&mut env, 3, 40);
        // Same seed, same sequence; the draw is the uniform index of the env's ChaCha8 stream.
        assert_eq!(draws(&mut env, 3, 40), a);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let expected: Vec<String> = (0..40)
            .map(|_| format!("paths/train:{}", rng.gen_range(0..5u64)))
            .collect();
        assert_eq!(a, expected);
        assert_ne!(draws(&mut env, 4, 40), a);
        // Every instance drawn is the set's own (prepared alike), and 40 draws reach all five.
        let mut seen = std::collections::BTreeSet::new();
        for name in &a {
            env.reset_from(None, Some(ScenarioSource::Fixed(name.parse().unwrap())))
                .unwrap();
            let i: usize = name.rsplit(':').next().unwrap().parse().unwrap();
            assert_eq!(
                env.scenario().unwrap(),
                set.instances[i].prepared.scenario()
            );
            seen.insert(i);
        }
        assert_eq!(seen.len(), 5);
        // The observation describes the instance drawn.
        let obs = env.reset(Some(3)).unwrap();
        let first: usize = a[0].rsplit(':').next().unwrap().parse().unwrap();
        let mut want = scenario_observation(&set.instances[first].prepared);
        clip_observation(&mut want, env.observation_bounds());
        assert_eq!(obs, want);
        // A step runs the episode on that instance: J as the set's own episode.
        let out = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.info.scenario, a[0]);
        assert_eq!(
            out.info.fitness.to_bits(),
            set.run_genome(&Genome::neutral(), false)[first]
                .fitness
                .to_bits()
        );
    }

    #[test]
    fn task_envs_take_overrides_and_the_paper_task() {
        let cfg = small_tasks();
        let mut env = ScheduleEnv::new(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Paper, Split::Heldout),
            ScheduleEnvConfig::default(),
        )
        .unwrap();
        assert_eq!(
            env.task_set().unwrap().names(),
            ["test", "mc:0", "mc:1", "mc:2"]
        );
        for _ in 0..10 {
            env.reset(None).unwrap();
            let name = env.scenario().unwrap().name.clone();
            assert!(
                ["test", "mc:0", "mc:1", "mc:2"].contains(&name.as_str()),
                "{name}"
            );
        }
        // A task override for one episode, then the env's own set again.
        env.reset_from(
            Some(1),
            Some(ScenarioSource::Task(TaskName::Payload, Split::Heldout)),
        )
        .unwrap();
        assert!(env.scenario().unwrap().name.starts_with("payload/heldout:"));
        env.reset_from(None, Some(ScenarioSource::Fixed(ScenarioId::MonteCarlo(1))))
            .unwrap();
        assert_eq!(env.scenario().unwrap().name, "mc:1");
        env.reset(None).unwrap();
        assert!(!env.scenario().unwrap().name.starts_with("payload"));
        // Bad settings are refused when the env is built, naming the value.
        let mut bad = cfg;
        bad.tasks.paths.sizes.train_count = 0;
        let err = GenomeEnv::new(
            bad,
            ScenarioSource::Task(TaskName::Paths, Split::Train),
            RewardTransform::NegJ,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            err.contains("tasks.paths.train_count") && err.contains('0'),
            "{err}"
        );
    }

    #[test]
    fn genome_env_records_the_trace_and_keeps_the_scenario_after_its_step() {
        let mut env = GenomeEnv::new(
            Config::default(),
            ScenarioSource::Fixed(ScenarioId::Train),
            RewardTransform::NegJ,
        )
        .unwrap();
        env.set_record_trace(true);
        env.reset(Some(0)).unwrap();
        let out = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.info.trace.unwrap().len(), out.info.steps);
        assert!(env.prepared().is_some());
        assert!(matches!(env.step(&[0.0; 62]), Err(EnvError::NeedsReset(_))));
    }

    #[test]
    fn schedule_env_records_the_path_and_keeps_the_ended_episode() {
        let mut env = ScheduleEnv::new(
            Config::default(),
            ScenarioSource::Fixed(ScenarioId::Train),
            ScheduleEnvConfig {
                decision_interval_steps: 1000,
                end_on_violation: true,
                normalize_actions: false,
                reward: RewardTransform::NegJ,
            },
        )
        .unwrap();
        env.set_record_path(true);
        env.reset(Some(0)).unwrap();
        let mut buf = Vec::new();
        let mut steps = 0;
        while !env.step_into(&[1.0, 1.0], &mut buf).unwrap().terminated {
            steps += 1;
        }
        assert_eq!(steps + 1, 6);
        assert_eq!(buf.len(), SCHEDULE_OBS_DIM);
        assert_eq!(env.path().len(), 6001);
        assert!(env.episode().unwrap().is_done());
        assert!(matches!(
            env.step(&[1.0, 1.0]),
            Err(EnvError::NeedsReset(_))
        ));
        env.reset(None).unwrap();
        assert_eq!(env.path().len(), 1);
    }

    #[test]
    #[allow(clippy::float_cmp)] // the mapping is exact in binary floating point
    fn normalized_actions_map_exactly_and_refuse_out_of_range_values() {
        let make = |normalize_actions| {
            ScheduleEnv::new(
                Config::default(),
                ScenarioSource::Fixed(ScenarioId::Train),
                ScheduleEnvConfig {
                    decision_interval_steps: 100,
                    normalize_actions,
                    ..Default::default()
                },
            )
            .unwrap()
        };
        let (mut raw, mut norm) = (make(false), make(true));
        assert_eq!(norm.action_bounds(), (-1.0, 1.0));
        assert_eq!(raw.action_bounds(), raw.action_range());
        assert_eq!(norm.multipliers(&[0.0, -1.0]).unwrap(), [1.0, 0.0]);
        assert_eq!(norm.multipliers(&[1.0, 0.5]).unwrap(), [2.0, 1.5]);
        raw.reset(Some(0)).unwrap();
        norm.reset(Some(0)).unwrap();
        for _ in 0..5 {
            assert_eq!(
                raw.step(&[1.0, 1.0]).unwrap(),
                norm.step(&[0.0, 0.0]).unwrap()
            );
        }
        for bad in [1.5, -1.01, f64::NAN] {
            let err = norm.step(&[bad, 0.0]).unwrap_err().to_string();
            assert!(err.contains("normalized kp multiplier"), "{err}");
        }
        let err = raw.step(&[-0.5, 1.0]).unwrap_err().to_string();
        assert!(err.contains("kp multiplier = -0.5"), "{err}");
    }

    #[test]
    fn signed_log_is_the_formula_and_keeps_signs() {
        assert_eq!(signed_log(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(signed_log(-0.0).to_bits(), (-0.0f64).to_bits());
        for r in [-1e15f64, -2.5, -1e-12, 3.0] {
            let expected = r.abs().ln_1p() * r.signum();
            assert_eq!(signed_log(r).to_bits(), expected.to_bits(), "{r}");
        }
        assert!((signed_log(-1e15) + 34.538776394910684).abs() < 1e-12);
        let j = 21.5;
        assert_eq!(
            RewardTransform::SignedLog.apply(j).to_bits(),
            (-(1.0 + j).ln()).to_bits()
        );
    }

    #[test]
    fn reward_transforms_parse_by_name() {
        for t in RewardTransform::ALL {
            assert_eq!(t.name().parse::<RewardTransform>().unwrap(), t);
            let json = serde_json::to_string(&t).unwrap();
            assert_eq!(json, format!("{:?}", t.name()));
        }
        let err = "-J".parse::<RewardTransform>().unwrap_err().to_string();
        assert!(
            err.starts_with("invalid parameter `reward` = \"-J\": expected"),
            "{err}"
        );
        assert!(
            err.contains("signed_log") && err.contains("neg_log_j"),
            "{err}"
        );
    }

    #[test]
    fn schedule_env_signed_log_reward_is_the_signed_log_of_the_raw_reward() {
        let make = |reward| {
            let opts = ScheduleEnvConfig {
                decision_interval_steps: 500,
                end_on_violation: true,
                normalize_actions: false,
                reward,
            };
            let mut env =
                ScheduleEnv::new(Config::default(), ScenarioSource::RandomMonteCarlo, opts)
                    .unwrap();
            env.reset(Some(4)).unwrap();
            env
        };
        let (mut raw, mut log) = (
            make(RewardTransform::NegJ),
            make(RewardTransform::SignedLog),
        );
        let mut penalized = 0;
        // K_p = K_d = 0 from the fourth step on: the arm drifts into a joint limit (penalty 10¹⁰).
        for k in 0..100 {
            let action = [[1.0, 1.0], [1.5, 0.5], [0.5, 1.0]]
                .get(k)
                .copied()
                .unwrap_or([0.0, 0.0]);
            let a = raw.step(&action).unwrap();
            let b = log.step(&action).unwrap();
            assert_eq!(b.reward.to_bits(), signed_log(a.reward).to_bits());
            assert_eq!(a.observation, b.observation);
            assert_eq!(a.info, b.info);
            penalized += usize::from(a.info.penalty > 0.0);
            if a.terminated {
                break;
            }
        }
        assert_eq!(penalized, 1);
        let refused = ScheduleEnv::new(
            Config::default(),
            ScenarioSource::RandomMonteCarlo,
            ScheduleEnvConfig {
                reward: RewardTransform::NegLogJ,
                ..Default::default()
            },
        );
        let err = refused.err().unwrap().to_string();
        assert!(
            err.contains("`reward` = \"neg_log_j\"") && err.contains("signed_log"),
            "{err}"
        );
    }

    #[test]
    fn genome_env_signed_log_reward_is_minus_ln_1_plus_j() {
        let mut env = GenomeEnv::new(
            Config::default(),
            ScenarioSource::Fixed(ScenarioId::Train),
            RewardTransform::SignedLog,
        )
        .unwrap();
        env.reset(None).unwrap();
        let out = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.reward.to_bits(), (-out.info.fitness.ln_1p()).to_bits());
    }

    /// The 13 entries exactly as the schedule env wrote them before the belt's were added.
    fn pre_belt_observation(episode: &Episode) -> Vec<f64> {
        let cfg = episode.prepared().scheduler_config();
        let (e, edot) = episode.tracking_error();
        let (e_in, edot_in) = cfg.fis_inputs(&e, &edot);
        let s = episode.state();
        let mut out = vec![e.x / cfg.e_norm_m, e.y / cfg.e_norm_m];
        out.extend_from_slice(&[edot.x / cfg.edot_norm_mps, edot.y / cfg.edot_norm_mps]);
        out.extend_from_slice(&[e_in, edot_in]);
        out.extend(s.q.iter().chain(s.dq.iter()));
        out.push(episode.step_index() as f64 / episode.prepared().steps() as f64);
        out
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// A config with small task sets (conveyor: 6 training instances, 2 held out).
    fn small_conveyor() -> Config {
        let mut cfg = small_tasks();
        cfg.tasks.conveyor.sizes = crate::task::SetSizes {
            train_count: 6,
            heldout_count: 2,
        };
        cfg
    }

    fn interval(decision_interval_steps: usize) -> ScheduleEnvConfig {
        ScheduleEnvConfig {
            decision_interval_steps,
            ..Default::default()
        }
    }

    #[test]
    fn static_sources_keep_the_13_entry_observation_bit_for_bit() {
        let cfg = small_tasks();
        let old_bounds = schedule_observation_bounds(&cfg);
        for source in [
            ScenarioSource::Fixed(ScenarioId::Train),
            ScenarioSource::RandomMonteCarlo,
            ScenarioSource::Task(TaskName::Paths, Split::Train),
            ScenarioSource::Task(TaskName::Payload, Split::Heldout),
            ScenarioSource::Task(TaskName::Paper, Split::Heldout),
        ] {
            let mut env = ScheduleEnv::new(cfg.clone(), source, interval(250)).unwrap();
            assert_eq!(env.observation_layout(), ScheduleObservation::Base);
            assert_eq!(env.obs_dim(), SCHEDULE_OBS_DIM);
            assert_eq!(env.observation_bounds().0, old_bounds.0.to_vec());
            assert_eq!(env.observation_bounds().1, old_bounds.1.to_vec());
            let mut obs = env.reset(Some(2)).unwrap();
            let mut buf = Vec::new();
            for k in 0..8 {
                let mut want = pre_belt_observation(env.episode().unwrap());
                clip_observation(&mut want, &old_bounds);
                assert_eq!(bits(&obs), bits(&want), "{source:?}, step {k}");
                let action = [0.5 + 0.2 * k as f64, 1.0];
                if env.step_into(&action, &mut buf).unwrap().terminated {
                    break;
                }
                obs.clone_from(&buf);
            }
        }
        assert_eq!(ScheduleObservation::Base.names().len(), SCHEDULE_OBS_DIM);
        assert_eq!(ScheduleObservation::Base.names()[12], "t_frac");
    }

    /// Checks the belt entries of `obs` (taken after `k` control steps of an episode on
    /// `prepared`).
    #[allow(clippy::float_cmp)] // the entries are computed by the same expressions
    fn check_belt_entries(prepared: &PreparedScenario, k: usize, obs: &[f64]) {
        let belt = prepared.scenario().trajectory.belt.as_ref().unwrap();
        let v = belt.velocity();
        assert_eq!(obs.len(), SCHEDULE_BELT_OBS_DIM);
        assert_eq!([obs[13], obs[14]], [v.x, v.y]);
        let t = k as f64 * prepared.dt_s();
        let duration = prepared.scenario().trajectory.duration_s;
        assert_eq!(obs[15], (t - belt.handover_s()) / duration, "step {k}");
        let held = prepared.holds_object_at(k).unwrap();
        assert_eq!(obs[16], if held { 1.0 } else { 0.0 }, "step {k}");
    }

    /// `scenario` with the belt's moving end `moving` and object mass `kg`, prepared.
    fn variant(
        cfg: &Config,
        scenario: &Scenario,
        moving: crate::trajectory::BeltEnd,
        kg: f64,
    ) -> PreparedScenario {
        let mut s = scenario.clone();
        let belt = s.trajectory.belt.as_mut().unwrap();
        belt.moving = moving;
        belt.object_kg = kg;
        PreparedScenario::new(cfg, &s).unwrap()
    }

    #[test]
    fn the_held_flag_toggles_where_the_plant_takes_or_drops_the_object() {
        use crate::trajectory::BeltEnd;
        let cfg = small_conveyor();
        let set = TaskSet::build(&cfg, TaskName::Conveyor, Split::Train).unwrap();
        let scenario = set.instances[0].prepared.scenario().clone();
        for moving in [BeltEnd::Pick, BeltEnd::Place] {
            for kg in [0.25, 0.0] {
                let p = variant(&cfg, &scenario, moving, kg);
                let belt = p.scenario().trajectory.belt.clone().unwrap();
                let h = (belt.handover_s() / p.dt_s()).round() as usize;
                // With a mass, the flag flips at the step the plant changes.
                if kg > 0.0 {
                    assert_eq!(p.handover_step(), Some(h));
                    let loaded = cfg.arm.with_payload(kg);
                    for k in [0, h - 1, h, h + 1, p.steps()] {
                        assert_eq!(
                            p.holds_object_at(k).unwrap(),
                            *p.plant_at(k) == loaded,
                            "{moving:?} step {k}"
                        );
                    }
                } else {
                    assert_eq!(p.handover_step(), None);
                }
                // Before the hand-over the arm holds it only when placing; after, only when
                // it picked it.
                let picks = moving == BeltEnd::Pick;
                let mut episode = Episode::new(&p, false);
                let mut scheduler = ExternalScheduler::new(cfg.scheduler.gain_scale);
                let mut flips = Vec::new();
                let mut last = None;
                while !episode.is_done() {
                    let k = episode.step_index();
                    let obs = ScheduleObservation::Belt.observe(&episode);
                    check_belt_entries(&p, k, &obs);
                    let held = obs[16] > 0.5;
                    assert_eq!(held, if k < h { !picks } else { picks }, "step {k}");
                    if last.is_some_and(|l| l != held) {
                        flips.push(k);
                    }
                    last = Some(held);
                    episode.step(&mut scheduler);
                }
                assert_eq!(flips, [h], "{moving:?}, {kg} kg");
            }
        }
    }

    #[test]
    fn conveyor_envs_observe_the_belt_within_their_bounds() {
        let cfg = small_conveyor();
        let mut env = ScheduleEnv::new(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Conveyor, Split::Train),
            interval(1),
        )
        .unwrap();
        assert_eq!(env.observation_layout(), ScheduleObservation::Belt);
        assert_eq!(env.obs_dim(), SCHEDULE_BELT_OBS_DIM);
        let (lo, hi) = env.observation_bounds().clone();
        let (base_lo, base_hi) = schedule_observation_bounds(&cfg);
        assert_eq!(lo[..13], base_lo);
        assert_eq!(hi[..13], base_hi);
        assert_eq!(lo[13..], [-2.0, -2.0, -1.0, 0.0]);
        assert_eq!(hi[13..], [2.0, 2.0, 1.0, 1.0]);
        assert_eq!(
            ScheduleObservation::Belt.names().len(),
            SCHEDULE_BELT_OBS_DIM
        );
        // Two whole episodes at every control step: every entry of the unclipped observation
        // within the bounds, the belt's as their definition.
        let mut buf = Vec::with_capacity(SCHEDULE_BELT_OBS_DIM);
        for seed in [0, 1] {
            let obs = env.reset(Some(seed)).unwrap();
            let prepared = env.episode().unwrap().prepared().clone();
            check_belt_entries(&prepared, 0, &obs);
            let mut steps = 0;
            loop {
                let out = env.step_into(&[1.0, 1.0], &mut buf).unwrap();
                let episode = env.episode().unwrap();
                let raw = env.observation(episode);
                for (i, v) in raw.iter().enumerate() {
                    assert!((lo[i]..=hi[i]).contains(v), "entry {i} = {v}");
                }
                assert_eq!(bits(&raw), bits(&buf));
                check_belt_entries(&prepared, episode.step_index(), &buf);
                steps += 1;
                if out.terminated {
                    break;
                }
            }
            assert_eq!(steps, prepared.steps(), "a whole episode");
        }
        // One instance as the env's source: the same layout.
        let one = ScenarioSource::Fixed("conveyor/heldout:1".parse().unwrap());
        let single = ScheduleEnv::new(cfg, one, interval(10)).unwrap();
        assert_eq!(single.obs_dim(), SCHEDULE_BELT_OBS_DIM);
    }

    #[test]
    fn an_override_that_would_change_the_observation_length_is_refused() {
        let cfg = small_conveyor();
        let mut conveyor = ScheduleEnv::new(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Conveyor, Split::Train),
            interval(100),
        )
        .unwrap();
        let instance = ScenarioSource::Fixed("conveyor/heldout:0".parse().unwrap());
        assert_eq!(conveyor.reset_from(None, Some(instance)).unwrap().len(), 17);
        assert_eq!(
            conveyor.scenario().unwrap().name,
            "conveyor/heldout:0".to_string()
        );
        for bad in [
            ScenarioSource::Fixed(ScenarioId::Train),
            ScenarioSource::RandomMonteCarlo,
            ScenarioSource::Task(TaskName::Paths, Split::Train),
        ] {
            let err = conveyor
                .reset_from(None, Some(bad))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("`scenario`")
                    && err.contains("13-entry observation")
                    && err.contains("17 entries"),
                "{err}"
            );
        }
        // The episode before the refusal is still there.
        assert_eq!(
            conveyor.scenario().unwrap().name,
            "conveyor/heldout:0".to_string()
        );
        let mut paths =
            ScheduleEnv::new(cfg, ScenarioSource::Fixed(ScenarioId::Train), interval(100)).unwrap();
        let err = paths
            .reset_from(None, Some(instance))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("\"conveyor/heldout:0\" (a 17-entry observation)")
                && err.contains("13 entries"),
            "{err}"
        );
        let err = paths
            .reset_from(
                None,
                Some(ScenarioSource::Task(TaskName::Conveyor, Split::Heldout)),
            )
            .unwrap_err()
            .to_string();
        assert!(err.contains("task conveyor/heldout"), "{err}");
    }

    #[test]
    fn conveyor_vector_envs_have_17_entries_and_do_not_depend_on_the_thread_count() {
        use vector::{Autoreset, VectorEnv};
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
