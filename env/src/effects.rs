//! Plant and sensor effects of a real arm, each off by default (every field at its default
//! leaves an episode bit for bit what it was before the effects existed):
//!
//! - **sensor**: Gaussian noise on the measured q and q̇, drawn per control step; encoder
//!   quantization of q to 2^bits counts per revolution, with q̇ then estimated by backward finite
//!   differences of the measured q over one control period (no tachometer). The controller, the
//!   scheduler and the per-step env's observation see the measurement; the plant, the metrics
//!   (RMSE, maxima, limits) and the trace use the true state. The reference encoder is a 17-bit
//!   absolute joint encoder (131 072 counts/rev, 4.8·10⁻⁵ rad per count: e.g. the RLS AksIM-2
//!   family of robot-joint encoders, 17–20 bits); a 14-bit magnetic encoder (ams AS5047P,
//!   16 384 counts/rev) is the coarse end.
//! - **actuator**: per-joint torque saturation |τᵢ| ≤ τ_max,i at the drive; the applied (clamped)
//!   torque is what the plant integrates and what the effort ∫τᵀτ dt counts;
//!   [`EpisodeResult::saturated_steps`](crate::episode::EpisodeResult::saturated_steps) counts the
//!   control steps at which any joint was clamped.
//! - **friction**, in the plant only (the controller's model keeps none): viscous b·q̇ and a
//!   smooth Coulomb term F_c·tanh(q̇/v_s) with velocity scale v_s (`coulomb_speed_radps`,
//!   default 0.01 rad/s). The tanh model has no stiction: a joint at rest under a torque below F_c
//!   creeps at a speed below v_s instead of sticking; it only ever dissipates energy
//!   (q̇ᵀτ_f ≥ 0 for the friction torque τ_f it subtracts).
//! - **pushes**: external forces on the end effector, each a constant planar force F over
//!   [start, start + duration) (an impulse when short, a step when it lasts to the end),
//!   mapped to joint torques by Jᵀ(q)F on the plant's true pose at every RK4 stage; a push acts
//!   on control step k when its t_k lies in that interval (held over the step, as the torque).
//! - **delay**: the torque computed at control step k is applied at step k + d
//!   (`delay_steps` = d); before the first command arrives, the drives hold the gravity torque
//!   of the controller's model at the start pose, G(q₀) (the arm starts at rest, held).
//!
//! Order within a control step: measure (sensor) → controller → delay line → saturation → plant
//! (with friction and pushes). The noise is drawn from a ChaCha8 generator seeded with
//! `noise_seed`, which a task draws from the instance's own stream: an episode's noise does not
//! depend on other episodes, their order or the thread count, and the same scenario always sees
//! the same noise.

use crate::error::{check_range, EnvError, Result};
use nalgebra::{Matrix2x3, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Largest measurement-noise standard deviation on q (rad).
pub const MAX_Q_NOISE_RAD: f64 = 0.1;
/// Largest measurement-noise standard deviation on q̇ (rad/s).
pub const MAX_DQ_NOISE_RADPS: f64 = 10.0;
/// Encoder resolutions allowed (bits per revolution).
pub const ENCODER_BITS: (u32, u32) = (8, 32);
/// Largest torque limit (N·m).
pub const MAX_TORQUE_LIMIT_NM: f64 = 1e4;
/// Largest viscous coefficient (N·m·s/rad) and Coulomb level (N·m).
pub const MAX_FRICTION: f64 = 100.0;
/// Range of the Coulomb term's velocity scale v_s (rad/s).
pub const COULOMB_SPEED_RADPS: (f64, f64) = (1e-6, 10.0);
/// Most pushes per scenario.
pub const MAX_PUSHES: usize = 100;
/// Largest push force component (N).
pub const MAX_PUSH_N: f64 = 1e3;
/// Longest control delay (control steps).
pub const MAX_DELAY_STEPS: usize = 1000;

/// One external force on the end effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// When it starts (s).
    pub start_s: f64,
    /// How long it lasts (s).
    pub duration_s: f64,
    /// The force (x, y) in N.
    pub force_n: [f64; 2],
}

impl Push {
    /// Whether the push acts at time `t`.
    pub fn acts_at(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// The plant and sensor effects of a scenario (all off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Effects {
    /// Standard deviation of the Gaussian noise on each measured joint angle (rad; 0 = none).
    pub q_noise_rad: f64,
    /// Standard deviation of the Gaussian noise on each measured joint speed (rad/s; 0 = none).
    pub dq_noise_radps: f64,
    /// Encoder resolution, bits per revolution (2^bits counts): the measured q is rounded to a
    /// count (after the noise) and q̇ is its backward finite difference over one control period
    /// (then `dq_noise_radps` adds to that). `None`: q is not quantized and q̇ is measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_bits: Option<u32>,
    /// Per-joint torque limits τ_max (N·m). `None`: no saturation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit_nm: Option<[f64; 3]>,
    /// Viscous friction per joint (N·m·s/rad).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub viscous_nms: [f64; 3],
    /// Coulomb friction level per joint (N·m).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub coulomb_nm: [f64; 3],
    /// Velocity scale v_s of the smooth Coulomb term F_c·tanh(q̇/v_s) (rad/s; default 0.01).
    pub coulomb_speed_radps: f64,
    /// External forces on the end effector.
    pub pushes: Vec<Push>,
    /// Control delay in control steps.
    pub delay_steps: usize,
    /// Seed of the measurement noise (a task draws it from the instance's stream).
    pub noise_seed: u64,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            q_noise_rad: 0.0,
            dq_noise_radps: 0.0,
            encoder_bits: None,
            torque_limit_nm: None,
            viscous_nms: [0.0; 3],
            coulomb_nm: [0.0; 3],
            coulomb_speed_radps: 0.01,
            pushes: Vec::new(),
            delay_steps: 0,
            noise_seed: 0,
        }
    }
}

impl Effects {
    /// Whether every field has its default (the scenario then serializes without the section).
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// Whether the controller sees anything but the true state.
    pub fn has_sensor(&self) -> bool {
        self.q_noise_rad > 0.0 || self.dq_noise_radps > 0.0 || self.encoder_bits.is_some()
    }

    /// Whether the plant feels any force besides the applied torque.
    pub fn has_plant_forces(&self) -> bool {
        self.viscous_nms
            .iter()
            .chain(&self.coulomb_nm)
            .any(|&v| v > 0.0)
            || !self.pushes.is_empty()
    }

    /// Checks every field; the error names it under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(
            &format!("{prefix}.q_noise_rad"),
            self.q_noise_rad,
            0.0,
            MAX_Q_NOISE_RAD,
        )?;
        check_range(
            &format!("{prefix}.dq_noise_radps"),
            self.dq_noise_radps,
            0.0,
            MAX_DQ_NOISE_RADPS,
        )?;
        if let Some(bits) = self.encoder_bits {
            crate::limits::check_count(
                &format!("{prefix}.encoder_bits"),
                bits,
                ENCODER_BITS.0 as usize,
                ENCODER_BITS.1 as usize,
            )?;
        }
        if let Some(limits) = self.torque_limit_nm {
            for (i, t) in limits.iter().enumerate() {
                check_range(
                    &format!("{prefix}.torque_limit_nm[{i}]"),
                    *t,
                    1e-6,
                    MAX_TORQUE_LIMIT_NM,
                )?;
            }
        }
        for i in 0..3 {
            check_range(
                &format!("{prefix}.viscous_nms[{i}]"),
                self.viscous_nms[i],
                0.0,
                MAX_FRICTION,
            )?;
            check_range(
                &format!("{prefix}.coulomb_nm[{i}]"),
                self.coulomb_nm[i],
                0.0,
                MAX_FRICTION,
            )?;
        }
        check_range(
            &format!("{prefix}.coulomb_speed_radps"),
            self.coulomb_speed_radps,
            COULOMB_SPEED_RADPS.0,
            COULOMB_SPEED_RADPS.1,
        )?;
        crate::limits::check_count(
            &format!("{prefix}.pushes (count)"),
            self.pushes.len(),
            0,
            MAX_PUSHES,
        )?;
        for (k, p) in self.pushes.iter().enumerate() {
            let at = format!("{prefix}.pushes[{k}]");
            check_range(&format!("{at}.start_s"), p.start_s, 0.0, 1e4)?;
            check_range(&format!("{at}.duration_s"), p.duration_s, 0.0, 1e4)?;
            for (i, f) in p.force_n.iter().enumerate() {
                check_range(&format!("{at}.force_n[{i}]"), *f, -MAX_PUSH_N, MAX_PUSH_N)?;
            }
        }
        crate::limits::check_count(
            &format!("{prefix}.delay_steps"),
            self.delay_steps,
            0,
            MAX_DELAY_STEPS,
        )?;
        if self.noise_seed > i64::MAX as u64 {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.noise_seed"),
                value: self.noise_seed.to_string(),
                expected: format!("an integer in 0..={}", i64::MAX),
            });
        }
        Ok(())
    }

    /// The friction torque τ_f(q̇) = b∘q̇ + F_c∘tanh(q̇/v_s) the plant subtracts (N·m).
    pub fn friction_torque(&self, dq: &Vector3<f64>) -> Vector3<f64> {
        let vs = self.coulomb_speed_radps;
        Vector3::from(
            [0, 1, 2]
                .map(|i| self.viscous_nms[i] * dq[i] + self.coulomb_nm[i] * (dq[i] / vs).tanh()),
        )
    }

    /// The end-effector force of the pushes acting at time `t` (N; they add).
    pub fn push_force(&self, t: f64) -> Vector2<f64> {
        self.pushes
            .iter()
            .filter(|p| p.acts_at(t))
            .fold(Vector2::zeros(), |f, p| f + Vector2::from(p.force_n))
    }

    /// The torque the drives apply for the command `tau` (clamped to the limits), and whether
    /// any joint was clamped.
    pub fn saturate(&self, tau: Vector3<f64>) -> (Vector3<f64>, bool) {
        match self.torque_limit_nm {
            None => (tau, false),
            Some(limit) => {
                let mut clamped = false;
                let applied = Vector3::from([0, 1, 2].map(|i| {
                    clamped |= tau[i].abs() > limit[i];
                    tau[i].clamp(-limit[i], limit[i])
                }));
                (applied, clamped)
            }
        }
    }

    /// One joint count of the encoder (rad), if quantized.
    pub fn encoder_step_rad(&self) -> Option<f64> {
        self.encoder_bits
            .map(|b| 2.0 * std::f64::consts::PI / 2f64.powi(b as i32))
    }
}

/// The generalized force Jᵀ(q)F of an end-effector force `force` (N·m).
pub fn joint_torque_of_force(jacobian: &Matrix2x3<f64>, force: &Vector2<f64>) -> Vector3<f64> {
    jacobian.transpose() * force
}

/// A standard normal draw (Box–Muller on two uniform draws of `rng`; one value per call, so
/// the sequence of draws is fixed by the seed alone).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // u1 in (0, 1]: ln(u1) is finite.
    let u1 = 1.0 - rng.gen::<f64>();
    let u2 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// The sensor of an episode: what the controller measures of the true state.
#[derive(Debug, Clone)]
pub struct Sensor {
    rng: ChaCha8Rng,
    q_noise: f64,
    dq_noise: f64,
    step: Option<f64>,
    dt_s: f64,
    /// The previous measured angles (for the finite differences).
    previous_q: Option<Vector3<f64>>,
}

impl Sensor {
    /// The sensor of `effects` at control period `dt_s` (`None` when it measures exactly).
    pub fn new(effects: &Effects, dt_s: f64) -> Option<Self> {
        use rand::SeedableRng;
        effects.has_sensor().then(|| Self {
            rng: ChaCha8Rng::seed_from_u64(effects.noise_seed),
            q_noise: effects.q_noise_rad,
            dq_noise: effects.dq_noise_radps,
            step: effects.encoder_step_rad(),
            dt_s,
            previous_q: None,
        })
    }

    /// The measurement (q, q̇) of the true state (q, q̇) at the next control step. With an
    /// encoder, the first measurement's speed is 0 (the arm starts at rest; no earlier count).
    pub fn measure(&mut self, q: &Vector3<f64>, dq: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let mut qm = *q;
        if self.q_noise > 0.0 {
            for v in qm.iter_mut() {
                *v += self.q_noise * standard_normal(&mut self.rng);
            }
        }
        let mut dqm = match self.step {
            Some(step) => {
                qm = qm.map(|v| (v / step).round() * step);
                let prev = self.previous_q.unwrap_or(qm);
                (qm - prev) / self.dt_s
            }
            None => *dq,
        };
        if self.dq_noise > 0.0 {
            for v in dqm.iter_mut() {
                *v += self.dq_noise * standard_normal(&mut self.rng);
            }
        }
        self.previous_q = Some(qm);
        (qm, dqm)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp, clippy::type_complexity)]
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn defaults_are_off_and_validate() {
        let e = Effects::default();
        assert!(e.is_off() && !e.has_sensor() && !e.has_plant_forces());
        e.validate("scenario.effects").unwrap();
        assert!(!serde_json::to_string(&e).unwrap().contains("encoder"));
    }

    #[test]
    fn bad_effects_are_refused_with_the_key() {
        let cases: Vec<(Box<dyn Fn(&mut Effects)>, &str, &str)> = vec![
            (
                Box::new(|e| e.q_noise_rad = -1e-3),
                "x.q_noise_rad",
                "-0.001",
            ),
            (
                Box::new(|e| e.dq_noise_radps = f64::NAN),
                "x.dq_noise_radps",
                "NaN",
            ),
            (
                Box::new(|e| e.encoder_bits = Some(40)),
                "x.encoder_bits",
                "40",
            ),
            (
                Box::new(|e| e.torque_limit_nm = Some([1.0, 0.0, 1.0])),
                "x.torque_limit_nm[1]",
                "0",
            ),
            (
                Box::new(|e| e.viscous_nms[2] = 1e3),
                "x.viscous_nms[2]",
                "1000",
            ),
            (
                Box::new(|e| e.coulomb_nm[0] = -1.0),
                "x.coulomb_nm[0]",
                "-1",
            ),
            (
                Box::new(|e| e.coulomb_speed_radps = 0.0),
                "x.coulomb_speed_radps",
                "0",
            ),
            (Box::new(|e| e.delay_steps = 5000), "x.delay_steps", "5000"),
            (
                Box::new(|e| {
                    e.pushes.push(Push {
                        start_s: 1.0,
                        duration_s: 0.1,
                        force_n: [2e3, 0.0],
                    })
                }),
                "x.pushes[0].force_n[0]",
                "2000",
            ),
        ];
        for (edit, name, value) in cases {
            let mut e = Effects::default();
            edit(&mut e);
            let err = e.validate("x").unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(value), "{err}");
        }
    }

    #[test]
    fn saturation_clamps_each_joint_and_reports_it() {
        let e = Effects {
            torque_limit_nm: Some([1.0, 2.0, 3.0]),
            ..Effects::default()
        };
        let (a, c) = e.saturate(Vector3::new(0.5, -1.5, 2.9));
        assert_eq!((a, c), (Vector3::new(0.5, -1.5, 2.9), false));
        let (a, c) = e.saturate(Vector3::new(-4.0, 2.5, 3.0));
        assert_eq!((a, c), (Vector3::new(-1.0, 2.0, 3.0), true));
    }

    #[test]
    fn friction_opposes_motion() {
        let e = Effects {
            viscous_nms: [0.1, 0.2, 0.3],
            coulomb_nm: [0.05, 0.05, 0.05],
            ..Effects::default()
        };
        for dq in [[1.0, -2.0, 0.001], [-0.3, 0.0, 5.0]] {
            let dq = Vector3::from(dq);
            let f = e.friction_torque(&dq);
            assert!(dq.dot(&f) >= 0.0);
            for i in 0..3 {
                assert!(f[i] * dq[i] >= 0.0);
            }
        }
        assert_eq!(e.friction_torque(&Vector3::zeros()), Vector3::zeros());
    }

    #[test]
    fn normal_draws_have_unit_moments() {
        // n = 200 000 draws: the sample mean has σ 1/√n ≈ 0.0022 and the sample variance σ
        // √(2/n) ≈ 0.0032; 5σ bounds.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let nf = n as f64;
        assert!(mean.abs() < 5.0 / nf.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / nf).sqrt(), "var {var}");
    }
}
