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
//!
//! One concept per module, each re-exported here (`gfsclik_env::gym::X`):
//!
//! - `source`: [`ScenarioSource`], [`SharedSets`] (the one cache of built task sets);
//! - `reward`: [`RewardTransform`], [`signed_log`];
//! - `observation`: both envs' observations, [`ScheduleObservation`], their bounds;
//! - `step`: [`StepResult`], what a step returns besides its observation;
//! - `genome_env`: [`GenomeEnv`];
//! - `schedule_env`: [`ScheduleEnv`], [`ScheduleEnvConfig`], [`ScheduleInfo`];
//! - [`vector`]: N envs of either kind stepped in parallel.

mod genome_env;
mod observation;
mod reward;
mod schedule_env;
mod source;
mod step;
#[cfg(test)]
mod testing;
pub mod vector;

pub use genome_env::GenomeEnv;
pub use observation::{
    genome_observation_bounds, scenario_observation, schedule_observation_bounds, Bounds,
    ScheduleObservation, BELT_VELOCITY_BOUND_MPS, GENOME_OBS_DIM, SCHEDULE_BELT_OBS_DIM,
    SCHEDULE_OBS_DIM,
};
pub use reward::{signed_log, RewardTransform};
pub use schedule_env::{ScheduleEnv, ScheduleEnvConfig, ScheduleInfo, MAX_DECISION_INTERVAL_STEPS};
pub use source::{ScenarioSource, SharedSets, MAX_SHARED_SETS};
pub use step::StepResult;
