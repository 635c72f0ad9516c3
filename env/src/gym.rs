//! Gym-style environments over the episode loop, in the two modes the Python package wraps.
//!
//! - [`GenomeEnv`]: one step is one whole closed-loop episode; the action is a normalized genome
//!   in [−1, 1]⁶² (decoded by [`crate::genome::decode_normalized`]), the reward −J (or −ln J).
//! - [`ScheduleEnv`]: the agent is the gain scheduler; every `decision_interval_steps` control
//!   steps it sets the K_p and K_d multipliers in [0, gain_scale]; the reward is −Σ τᵀτ·dt and a
//!   penalty when a limit is first violated, so the return of an episode run to its end is −J.
//!
//! Both follow Gymnasium's conventions: `reset(seed)` reseeds when given a seed; `step` after the
//! episode ended is an error until the next `reset`; randomness comes only from the seeded
//! ChaCha8 stream of the environment.

use crate::config::Config;
use crate::control::{ExternalScheduler, Gains};
use crate::episode::{Episode, EpisodeResult, PreparedScenario};
use crate::error::{EnvError, Result};
use crate::genome::Genome;
use crate::scenario::{monte_carlo, MonteCarloConfig, Scenario, ScenarioId};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Where each reset takes its scenario from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioSource {
    /// Always the same scenario.
    Fixed(ScenarioId),
    /// A fresh Monte Carlo scenario per reset, drawn with a generator seed taken from the
    /// environment's RNG (so not one of the 200 evaluation trajectories, except by chance).
    RandomMonteCarlo,
}

/// How the episode fitness J becomes a reward. Rankings are always by J.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardTransform {
    /// reward = −J (default).
    #[default]
    NegJ,
    /// reward = −ln J, which compresses the 10¹⁰–10¹⁵ penalties (J ≥ 1 is floored at 1).
    NegLogJ,
}

impl RewardTransform {
    /// Applies the transform to J.
    pub fn apply(&self, j: f64) -> f64 {
        match self {
            Self::NegJ => -j,
            Self::NegLogJ => -j.max(1.0).ln(),
        }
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
}

impl ScenarioPicker {
    fn new(cfg: Config, source: ScenarioSource) -> Result<Self> {
        cfg.validate()?;
        let fixed = match source {
            ScenarioSource::Fixed(id) => {
                let scenario = id.build(&cfg.arm, &cfg.monte_carlo)?;
                Some(PreparedScenario::new(&cfg, &scenario)?)
            }
            ScenarioSource::RandomMonteCarlo => None,
        };
        Ok(Self {
            cfg,
            source,
            rng: ChaCha8Rng::seed_from_u64(0),
            fixed,
        })
    }

    fn next(&mut self, seed: Option<u64>) -> Result<PreparedScenario> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        match (&self.fixed, self.source) {
            (Some(p), _) => Ok(p.clone()),
            _ => {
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

/// One step = one closed-loop episode with the GFS built from the action.
pub struct GenomeEnv {
    picker: ScenarioPicker,
    reward: RewardTransform,
    current: Option<PreparedScenario>,
}

impl GenomeEnv {
    /// Action dimension (62).
    pub const ACTION_DIM: usize = crate::genome::GENOME_LEN;

    /// An environment over `cfg` taking scenarios from `source`.
    pub fn new(cfg: Config, source: ScenarioSource, reward: RewardTransform) -> Result<Self> {
        Ok(Self {
            picker: ScenarioPicker::new(cfg, source)?,
            reward,
            current: None,
        })
    }

    /// Starts an episode; returns the scenario observation.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        let prepared = self.picker.next(seed)?;
        let obs = scenario_observation(&prepared);
        self.current = Some(prepared);
        Ok(obs)
    }

    /// The scenario of the current episode.
    pub fn scenario(&self) -> Option<&Scenario> {
        self.current.as_ref().map(|p| p.scenario())
    }

    /// Runs the episode with the GFS decoded from the normalized genome `action`.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult<EpisodeResult>> {
        let prepared = self
            .current
            .take()
            .ok_or_else(|| EnvError::NeedsReset("GenomeEnv episodes last one step".into()))?;
        let genome = match Genome::from_normalized(action) {
            Ok(g) => g,
            Err(e) => {
                self.current = Some(prepared);
                return Err(e);
            }
        };
        let mut scheduler =
            crate::control::FuzzyScheduler::new(genome, prepared.scheduler_config().gain_scale);
        let result = crate::episode::run(&prepared, &mut scheduler, false);
        Ok(StepResult {
            observation: scenario_observation(&prepared),
            reward: self.reward.apply(result.fitness),
            terminated: true,
            truncated: false,
            info: result,
        })
    }
}

/// Options of the per-step environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleEnvConfig {
    /// Control steps per agent decision (1 = every 1 ms step; 50 = every 50 ms).
    pub decision_interval_steps: usize,
    /// End the episode at the first limit violation (with its penalty as reward). When false
    /// the episode always runs to the end and each penalty is paid once, so the return is −J.
    pub end_on_violation: bool,
}

impl Default for ScheduleEnvConfig {
    fn default() -> Self {
        Self {
            decision_interval_steps: 1,
            end_on_violation: true,
        }
    }
}

/// Length of the [`ScheduleEnv`] observation.
pub const SCHEDULE_OBS_DIM: usize = 13;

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
    episode: Option<Episode>,
    scheduler: ExternalScheduler,
}

impl ScheduleEnv {
    /// Action dimension: [K_p multiplier, K_d multiplier].
    pub const ACTION_DIM: usize = 2;

    /// An environment over `cfg` taking scenarios from `source`.
    pub fn new(cfg: Config, source: ScenarioSource, opts: ScheduleEnvConfig) -> Result<Self> {
        if !(1..=1_000_000).contains(&opts.decision_interval_steps) {
            return Err(EnvError::InvalidParameter {
                name: "decision_interval_steps".into(),
                value: opts.decision_interval_steps.to_string(),
                expected: "an integer in 1..=1000000".into(),
            });
        }
        let max = cfg.scheduler.gain_scale;
        Ok(Self {
            picker: ScenarioPicker::new(cfg, source)?,
            opts,
            episode: None,
            scheduler: ExternalScheduler::new(max),
        })
    }

    /// The accepted range of each multiplier.
    pub fn action_range(&self) -> (f64, f64) {
        self.scheduler.range()
    }

    /// Starts an episode at the scenario's start pose; returns the first observation.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>> {
        let prepared = self.picker.next(seed)?;
        let episode = Episode::new(&prepared, false);
        let obs = Self::observation(&episode);
        self.episode = Some(episode);
        Ok(obs)
    }

    /// The scenario of the current episode.
    pub fn scenario(&self) -> Option<&Scenario> {
        self.episode.as_ref().map(|e| e.prepared().scenario())
    }

    /// The observation: normalised error e/e_norm (2), its rate ė/ė_norm (2), the two FIS inputs
    /// (2), q (3, rad), q̇ (3, rad/s) and the time fraction t/T (1).
    pub fn observation(episode: &Episode) -> Vec<f64> {
        let cfg = episode.prepared().scheduler_config();
        let (e, edot) = episode.tracking_error();
        let (e_in, edot_in) = cfg.fis_inputs(&e, &edot);
        let s = episode.state();
        let mut obs = Vec::with_capacity(SCHEDULE_OBS_DIM);
        obs.extend_from_slice(&[e.x / cfg.e_norm_m, e.y / cfg.e_norm_m]);
        obs.extend_from_slice(&[edot.x / cfg.edot_norm_mps, edot.y / cfg.edot_norm_mps]);
        obs.extend_from_slice(&[e_in, edot_in]);
        obs.extend(s.q.iter().chain(s.dq.iter()));
        obs.push(episode.step_index() as f64 / episode.prepared().steps() as f64);
        obs
    }

    /// Applies the multipliers for the next decision interval.
    pub fn step(&mut self, action: &[f64]) -> Result<StepResult<ScheduleInfo>> {
        let episode = self
            .episode
            .as_mut()
            .ok_or_else(|| EnvError::NeedsReset("call reset before step".into()))?;
        if episode.is_done() {
            return Err(EnvError::NeedsReset("the episode has ended".into()));
        }
        if action.len() != Self::ACTION_DIM {
            return Err(EnvError::InvalidAction {
                problem: format!("{} values", action.len()),
                expected: "2 values [kp multiplier, kd multiplier]".into(),
            });
        }
        self.scheduler.set(action[0], action[1])?;
        let (mut effort, mut penalty) = (0.0, 0.0);
        let mut gains = Gains::UNIT;
        for _ in 0..self.opts.decision_interval_steps {
            let out = episode.step(&mut self.scheduler);
            effort += out.effort;
            penalty += out.new_penalty;
            gains = out.gains;
            if out.done || (self.opts.end_on_violation && penalty > 0.0) {
                break;
            }
        }
        let terminated = episode.is_done() || (self.opts.end_on_violation && penalty > 0.0);
        let observation = Self::observation(episode);
        let time_s = episode.time_s();
        let result = terminated.then(|| episode.result());
        if terminated {
            self.episode = None;
        }
        Ok(StepResult {
            observation,
            reward: -(effort + penalty),
            terminated,
            truncated: false,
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
