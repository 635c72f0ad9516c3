//! The fitness of eq. 15: J = ∫ τᵀτ dt + Δ_JL + Δ_P + Δ_V.

use crate::error::{check_range, Result};
use serde::{Deserialize, Serialize};

/// Tracking limits and the penalty constants of Table 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitnessConfig {
    /// Position tracking limit: Δ_P applies when ‖x_d − r₃‖ exceeds it at any step (m, default 0.25).
    pub position_error_limit_m: f64,
    /// Velocity tracking limit: Δ_V applies when ‖ẋ_d − v₃‖ exceeds it at any step (m/s, default 2).
    pub velocity_error_limit_mps: f64,
    /// Δ_JL, added once when any joint leaves its limits (Table 2: 10¹⁰).
    pub joint_limit_penalty: f64,
    /// Δ_P (Table 2: 10¹⁵).
    pub position_penalty: f64,
    /// Δ_V (Table 2: 10¹⁵).
    pub velocity_penalty: f64,
    /// A joint speed above this (rad/s) counts as a diverging simulation (default 100).
    pub divergence_joint_speed_radps: f64,
    /// Δ_div, added (with Δ_JL, Δ_P and Δ_V) when the simulation diverges and is stopped
    /// (default 10¹⁶). It keeps a diverged episode, whose effort stops accumulating early, below
    /// every completed one (whose J is at most Δ_JL + Δ_P + Δ_V + its effort).
    pub divergence_penalty: f64,
}

impl Default for FitnessConfig {
    fn default() -> Self {
        Self {
            position_error_limit_m: 0.25,
            velocity_error_limit_mps: 2.0,
            joint_limit_penalty: 1e10,
            position_penalty: 1e15,
            velocity_penalty: 1e15,
            divergence_joint_speed_radps: 100.0,
            divergence_penalty: 1e16,
        }
    }
}

impl FitnessConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        check_range(
            "fitness.position_error_limit_m",
            self.position_error_limit_m,
            1e-9,
            1e3,
        )?;
        check_range(
            "fitness.velocity_error_limit_mps",
            self.velocity_error_limit_mps,
            1e-9,
            1e3,
        )?;
        check_range(
            "fitness.joint_limit_penalty",
            self.joint_limit_penalty,
            0.0,
            1e30,
        )?;
        check_range("fitness.position_penalty", self.position_penalty, 0.0, 1e30)?;
        check_range("fitness.velocity_penalty", self.velocity_penalty, 0.0, 1e30)?;
        check_range(
            "fitness.divergence_joint_speed_radps",
            self.divergence_joint_speed_radps,
            1e-9,
            1e9,
        )?;
        check_range(
            "fitness.divergence_penalty",
            self.divergence_penalty,
            0.0,
            1e30,
        )?;
        Ok(())
    }
}

/// Which penalties an episode incurred.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Penalties {
    /// Δ_JL applied (0 or the constant).
    pub joint_limit: f64,
    /// Δ_P applied.
    pub position: f64,
    /// Δ_V applied.
    pub velocity: f64,
    /// Δ_div applied.
    pub divergence: f64,
}

impl Penalties {
    /// Δ_JL + Δ_P + Δ_V + Δ_div.
    pub fn total(&self) -> f64 {
        self.joint_limit + self.position + self.velocity + self.divergence
    }
}

/// Which limits an episode violated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Violations {
    /// A joint left its limits.
    pub joint_limit: bool,
    /// The position error exceeded its limit.
    pub position: bool,
    /// The velocity error exceeded its limit.
    pub velocity: bool,
    /// The simulation diverged and was stopped.
    pub diverged: bool,
}

/// J from the effort and the violations. A diverged simulation incurs every penalty, Δ_div
/// included, so J stays finite and ranks below every completed episode.
pub fn fitness(cfg: &FitnessConfig, effort: f64, v: Violations) -> (f64, Penalties) {
    let pick = |flag: bool, penalty: f64| if flag || v.diverged { penalty } else { 0.0 };
    let p = Penalties {
        joint_limit: pick(v.joint_limit, cfg.joint_limit_penalty),
        position: pick(v.position, cfg.position_penalty),
        velocity: pick(v.velocity, cfg.velocity_penalty),
        divergence: pick(false, cfg.divergence_penalty),
    };
    (effort + p.total(), p)
}
