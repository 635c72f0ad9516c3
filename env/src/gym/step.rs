//! What a step of either env returns besides its observation.

/// A step's reward, end flags and information: what `step_into` of
/// [`GenomeEnv`](super::GenomeEnv) and [`ScheduleEnv`](super::ScheduleEnv) returns (their
/// `step` returns it with the observation), and what a [`vector`](super::vector) sub-env's
/// step yields.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult<I> {
    /// Reward of the step.
    pub reward: f64,
    /// Whether the episode reached a terminal state.
    pub terminated: bool,
    /// Whether it was cut short (never, in these environments: time is part of the task).
    pub truncated: bool,
    /// Step information.
    pub info: I,
}
