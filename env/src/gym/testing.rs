//! Helpers of the gym modules' unit tests.

use super::ScheduleEnvConfig;
use crate::config::Config;

/// The default config with small `paths` and `payload` sets (5 training instances, 3 held
/// out) and 3 Monte Carlo scenarios.
pub(crate) fn small_tasks() -> Config {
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

/// The bit patterns of `v`, for exact comparisons.
pub(crate) fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A config with small task sets (conveyor: 6 training instances, 2 held out).
pub(crate) fn small_conveyor() -> Config {
    let mut cfg = small_tasks();
    cfg.tasks.conveyor.sizes = crate::task::SetSizes {
        train_count: 6,
        heldout_count: 2,
    };
    cfg
}

/// The default schedule-env options with `decision_interval_steps`.
pub(crate) fn interval(decision_interval_steps: usize) -> ScheduleEnvConfig {
    ScheduleEnvConfig {
        decision_interval_steps,
        ..Default::default()
    }
}
