//! [`GenomeEnv`]: one step is one whole closed-loop episode, its action a normalized genome.

use super::observation::clip_observation;
use super::source::ScenarioPicker;
use super::{
    genome_observation_bounds, scenario_observation, Bounds, RewardTransform, ScenarioSource,
    SharedSets, StepResult, GENOME_OBS_DIM,
};
use crate::config::Config;
use crate::episode::{EpisodeResult, PreparedScenario};
use crate::error::{EnvError, Result};
use crate::genome::Genome;
use crate::scenario::Scenario;
use crate::task::TaskSet;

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

    /// An environment over `cfg` taking scenarios from `source`, with a cache of its own that
    /// keeps the set of the last task a per-reset override asked for.
    pub fn new(cfg: Config, source: ScenarioSource, reward: RewardTransform) -> Result<Self> {
        Self::with_sets(cfg, source, reward, &SharedSets::with_capacity(1))
    }

    /// As [`new`](Self::new), taking the set of a [`ScenarioSource::Task`] from the cache
    /// `shared` (built there when it is not kept) and keeping there the sets of per-reset
    /// overrides.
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

    /// Runs the episode with the GFS decoded from the normalized genome `action`; returns the
    /// observation and the step's result (terminated, reward from J, the episode's result).
    pub fn step(&mut self, action: &[f64]) -> Result<(Vec<f64>, StepResult<EpisodeResult>)> {
        let mut observation = Vec::with_capacity(GENOME_OBS_DIM);
        let out = self.step_into(action, &mut observation)?;
        Ok((observation, out))
    }

    /// [`step`](Self::step) writing the observation into `observation` (cleared first).
    pub fn step_into(
        &mut self,
        action: &[f64],
        observation: &mut Vec<f64>,
    ) -> Result<StepResult<EpisodeResult>> {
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
        observation.clear();
        observation.extend_from_slice(&scenario_observation(prepared));
        clip_observation(observation, &self.bounds);
        Ok(StepResult {
            reward: self.reward.apply(result.fitness),
            terminated: true,
            truncated: false,
            info: result,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::scenario::ScenarioId;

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
        let (_, out) = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.info.trace.unwrap().len(), out.info.steps);
        assert!(env.prepared().is_some());
        assert!(matches!(env.step(&[0.0; 62]), Err(EnvError::NeedsReset(_))));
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
        let (_, out) = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.reward.to_bits(), (-out.info.fitness.ln_1p()).to_bits());
    }
}
