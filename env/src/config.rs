//! Every tunable of the core in one serde document (TOML or JSON in the CLI).

use crate::arm::ArmParams;
use crate::control::{ClikConfig, SchedulerConfig};
use crate::error::{check_range, Result};
use crate::fitness::FitnessConfig;
use crate::scenario::{MonteCarloConfig, PlantMismatch};
use crate::task::TasksConfig;
use serde::{Deserialize, Serialize};

/// Simulation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationConfig {
    /// Control period and RK4 step, in s (default 0.001: 1 kHz).
    pub dt_s: f64,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self { dt_s: 1e-3 }
    }
}

/// The whole configuration. Every field has the documented default, so a config file only
/// needs the values it changes; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The nominal arm: the controller's model, and the plant unless a scenario adds a mismatch.
    pub arm: ArmParams,
    /// Hand-tuned CLIK gains.
    pub controller: ClikConfig,
    /// FIS input normalisation and output scaling.
    pub scheduler: SchedulerConfig,
    /// Fitness limits and penalties.
    pub fitness: FitnessConfig,
    /// Time step.
    pub simulation: SimulationConfig,
    /// The Monte Carlo scenario generator.
    pub monte_carlo: MonteCarloConfig,
    /// Plant mismatch applied to every scenario on top of its own (payloads add, mass factors
    /// multiply): e.g. `payload_kg = 0.1` makes the arm carry an object its model ignores.
    pub plant: PlantMismatch,
    /// The benchmark tasks' parameters ([`crate::task`]).
    pub tasks: TasksConfig,
}

impl Config {
    /// Checks every section; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        self.arm.validate("arm")?;
        self.controller.validate()?;
        self.scheduler.validate()?;
        self.fitness.validate()?;
        check_range("simulation.dt_s", self.simulation.dt_s, 1e-6, 0.1)?;
        self.monte_carlo.validate()?;
        self.monte_carlo.validate_for(&self.arm)?;
        self.plant.validate("plant")?;
        self.tasks.validate()?;
        self.tasks.validate_for(&self.arm)?;
        self.tasks.conveyor.validate_with(&self.monte_carlo)?;
        Ok(())
    }
}
