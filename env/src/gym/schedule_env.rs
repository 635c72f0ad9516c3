//! [`ScheduleEnv`]: the agent is the gain scheduler, setting the K_p and K_d multipliers every
//! decision interval.

use super::observation::clip_observation;
use super::reward::signed_log;
use super::source::{describe_source, ScenarioPicker};
use super::{Bounds, RewardTransform, ScenarioSource, ScheduleObservation, SharedSets, StepResult};
use crate::config::Config;
use crate::control::{ExternalScheduler, Gains};
use crate::episode::{Episode, EpisodeResult};
use crate::error::{fmt_num, EnvError, Result};
use crate::scenario::Scenario;
use crate::task::TaskSet;
use serde::{Deserialize, Serialize};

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

/// Per-step information of [`ScheduleEnv`], compact (the episode's result boxed): a vector
/// env's outcomes cross from the stepping threads to the calling thread every step, so they
/// should span few cache lines.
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
    pub result: Option<Box<EpisodeResult>>,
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

    /// An environment over `cfg` taking scenarios from `source`, with a cache of its own that
    /// keeps the set of the last task a per-reset override asked for.
    pub fn new(cfg: Config, source: ScenarioSource, opts: ScheduleEnvConfig) -> Result<Self> {
        Self::with_sets(cfg, source, opts, &SharedSets::with_capacity(1))
    }

    /// As [`new`](Self::new), taking the set of a [`ScenarioSource::Task`] from the cache
    /// `shared` (built there when it is not kept) and keeping there the sets of per-reset
    /// overrides.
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

    /// Applies the multipliers for the next decision interval; returns the observation and the
    /// step's result. Its reward is −(effort + penalty), transformed by
    /// [`ScheduleEnvConfig::reward`]; it is terminated when the trajectory finished, the arm
    /// diverged, or (with `end_on_violation`) a limit was violated; never truncated.
    pub fn step(&mut self, action: &[f64]) -> Result<(Vec<f64>, StepResult<ScheduleInfo>)> {
        let mut observation = Vec::with_capacity(self.obs_dim());
        let out = self.step_into(action, &mut observation)?;
        Ok((observation, out))
    }

    /// [`step`](Self::step) writing the observation into `observation` (cleared first), so a
    /// caller can reuse one buffer.
    pub fn step_into(
        &mut self,
        action: &[f64],
        observation: &mut Vec<f64>,
    ) -> Result<StepResult<ScheduleInfo>> {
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
        let result = terminated.then(|| Box::new(episode.result()));
        self.ended = terminated;
        Ok(StepResult {
            reward: match self.opts.reward {
                RewardTransform::SignedLog => signed_log(-(effort + penalty)),
                // `new` refuses the transforms that need a whole episode.
                _ => -(effort + penalty),
            },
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::gym::testing::{interval, small_conveyor};
    use crate::gym::SCHEDULE_OBS_DIM;
    use crate::scenario::ScenarioId;
    use crate::task::{Split, TaskName};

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
            let (obs_a, a) = raw.step(&action).unwrap();
            let (obs_b, b) = log.step(&action).unwrap();
            assert_eq!(b.reward.to_bits(), signed_log(a.reward).to_bits());
            assert_eq!(obs_a, obs_b);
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
}
