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
}

impl Penalties {
    /// Δ_JL + Δ_P + Δ_V.
    pub fn total(&self) -> f64 {
        self.joint_limit + self.position + self.velocity
    }
}

/// J from the effort and the violation flags. A diverged simulation counts as both a position
/// and a velocity violation, so J stays finite and ranks below every completed episode.
pub fn fitness(
    cfg: &FitnessConfig,
    effort: f64,
    joint_limit: bool,
    position: bool,
    velocity: bool,
) -> (f64, Penalties) {
    let p = Penalties {
        joint_limit: if joint_limit {
            cfg.joint_limit_penalty
        } else {
            0.0
        },
        position: if position { cfg.position_penalty } else { 0.0 },
        velocity: if velocity { cfg.velocity_penalty } else { 0.0 },
    };
    (effort + p.total(), p)
}
