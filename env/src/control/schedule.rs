//! Gain schedulers: what sets K_p = kp_scale·K_p⁰ and K_d = kd_scale·K_d⁰ at each control step.
//!
//! - [`ConstantScheduler`]: plain CLIK (multipliers 1, 1).
//! - [`FuzzyScheduler`]: the GFS of the paper: two Mamdani FIS fed with the normalised task-space
//!   error and its rate; K_p = 2·u₁·K_p⁰, K_d = 2·u₂·K_d⁰.
//! - [`ExternalScheduler`]: multipliers supplied by the caller before each step (the RL path).

use crate::error::{check_range, EnvError, Result};
use crate::genome::Genome;
use serde::{Deserialize, Serialize};

/// Multipliers applied to the hand-tuned gains K_p⁰ and K_d⁰.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// K_p / K_p⁰.
    pub kp_scale: f64,
    /// K_d / K_d⁰.
    pub kd_scale: f64,
}

impl Gains {
    /// The hand-tuned gains unchanged.
    pub const UNIT: Gains = Gains {
        kp_scale: 1.0,
        kd_scale: 1.0,
    };
}

/// What a scheduler sees at one control step.
#[derive(Debug, Clone, Copy)]
pub struct ScheduleInput {
    /// Time since the start of the episode (s).
    pub t_s: f64,
    /// FIS input e = ‖x_d − r₃‖ / e_norm, clamped to [0, 1].
    pub e: f64,
    /// FIS input ė = (d/dt)‖x_d − r₃‖ / ė_norm, clamped to [−1, 1].
    pub edot: f64,
}

/// How tracking errors are normalised into FIS inputs, and the output scaling factor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SchedulerConfig {
    /// e_norm (m): the task-space error mapped to FIS input e = 1 (default 0.2 m, about the
    /// largest start error of the paper's scenarios).
    pub e_norm_m: f64,
    /// ė_norm (m/s): the error rate mapped to FIS input ė = ±1 (default 1 m/s, about the
    /// largest error rate plain CLIK shows on them).
    pub edot_norm_mps: f64,
    /// Scaling factor from FIS output u ∈ [0, 1] to gain multiplier (paper: 2).
    pub gain_scale: f64,
}

impl Default for SchedulerConfig {
    fn default() -> Self {
        Self {
            e_norm_m: 0.2,
            edot_norm_mps: 1.0,
            gain_scale: 2.0,
        }
    }
}

impl SchedulerConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        let (lo, hi) = crate::limits::NORM_RANGE;
        check_range("scheduler.e_norm_m", self.e_norm_m, lo, hi)?;
        check_range("scheduler.edot_norm_mps", self.edot_norm_mps, lo, hi)?;
        check_range("scheduler.gain_scale", self.gain_scale, 0.0, 100.0)?;
        Ok(())
    }

    /// FIS inputs (e, ė) from the task-space error vector and its rate.
    ///
    /// (d/dt)‖e‖ = eᵀė/‖e‖; at ‖e‖ = 0 its right derivative ‖ė‖ is used.
    #[inline]
    pub fn fis_inputs(
        &self,
        e: &nalgebra::Vector2<f64>,
        edot: &nalgebra::Vector2<f64>,
    ) -> (f64, f64) {
        let norm = e.norm();
        let rate = if norm > 1e-12 {
            e.dot(edot) / norm
        } else {
            edot.norm()
        };
        (
            (norm / self.e_norm_m).clamp(0.0, 1.0),
            (rate / self.edot_norm_mps).clamp(-1.0, 1.0),
        )
    }
}

/// Sets the PD gain multipliers at each control step.
pub trait GainScheduler {
    /// The multipliers for this step.
    fn gains(&mut self, input: &ScheduleInput) -> Gains;
}

/// Plain CLIK: the hand-tuned gains at every step.
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantScheduler;

impl GainScheduler for ConstantScheduler {
    #[inline]
    fn gains(&mut self, _input: &ScheduleInput) -> Gains {
        Gains::UNIT
    }
}

/// The genetic fuzzy system: FIS1 schedules K_p, FIS2 schedules K_d.
#[derive(Debug, Clone)]
pub struct FuzzyScheduler {
    genome: Genome,
    gain_scale: f64,
}

impl FuzzyScheduler {
    /// A scheduler from a genome, with output scaling factor `gain_scale` (paper: 2).
    pub fn new(genome: Genome, gain_scale: f64) -> Self {
        Self { genome, gain_scale }
    }

    /// The genome in use.
    pub fn genome(&self) -> &Genome {
        &self.genome
    }
}

impl GainScheduler for FuzzyScheduler {
    #[inline]
    fn gains(&mut self, input: &ScheduleInput) -> Gains {
        let [u1, u2] = self.genome.fis_outputs(input.e, input.edot);
        Gains {
            kp_scale: self.gain_scale * u1,
            kd_scale: self.gain_scale * u2,
        }
    }
}

/// Multipliers supplied by the caller: set them with [`ExternalScheduler::set`] before each step.
#[derive(Debug, Clone, Copy)]
pub struct ExternalScheduler {
    current: Gains,
    max: f64,
}

impl ExternalScheduler {
    /// Starts at the hand-tuned gains; multipliers are accepted in [0, `max`].
    pub fn new(max: f64) -> Self {
        Self {
            current: Gains::UNIT,
            max,
        }
    }

    /// The accepted range of each multiplier.
    pub fn range(&self) -> (f64, f64) {
        (0.0, self.max)
    }

    /// Sets the multipliers for the next step(s). Non-finite or out-of-range values are refused
    /// with an error naming them; nothing is clamped.
    pub fn set(&mut self, kp_scale: f64, kd_scale: f64) -> Result<()> {
        self.check(kp_scale, kd_scale)?;
        self.current = Gains { kp_scale, kd_scale };
        Ok(())
    }

    /// Checks multipliers as [`set`](Self::set) does, without applying them.
    pub fn check(&self, kp_scale: f64, kd_scale: f64) -> Result<()> {
        for (name, v) in [("kp multiplier", kp_scale), ("kd multiplier", kd_scale)] {
            if !(v.is_finite() && (0.0..=self.max).contains(&v)) {
                return Err(EnvError::InvalidAction {
                    problem: format!("{name} = {v}"),
                    expected: format!("a finite number in [0, {}]", self.max),
                });
            }
        }
        Ok(())
    }
}

impl GainScheduler for ExternalScheduler {
    #[inline]
    fn gains(&mut self, _input: &ScheduleInput) -> Gains {
        self.current
    }
}
