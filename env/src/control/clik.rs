//! Closed-loop inverse kinematics with joint-limit avoidance in the null space, and computed torque.
//!
//! Primary task (eq. 12): q̈_P = Jₑ⁺ [ẍ_d + K_d(ẋ_d − v₃) + K_p(x_d − r₃) − J̇ₑ q̇].
//! Secondary task (eq. 13, read dimensionally as in DESIGN.md):
//! q̈_S = S(Φ̇_N + K_N e_N) − (Jₑ⁺J̇ₑJₑ⁺ + J̇ₑ⁺)Jₑ(Φ_N − q̇), e_N = S(Φ_N − q̇), S = I − Jₑ⁺Jₑ.
//! Jₑ q̈_S = 0 exactly (because Jₑ Jₑ⁺ = I gives J̇ₑJₑ⁺ + JₑJ̇ₑ⁺ = 0), so the secondary task never
//! disturbs the end-effector path.
//! Φ_N = −k_φ ∂φ/∂q with φ = +(1/3) Σ ((qᵢ − q̄ᵢ)/(max qᵢ − min qᵢ))², which moves the joints toward
//! the centres of their ranges. Eq. 14 prints φ with a leading minus sign, which with Φ_N = −∂φ/∂q
//! pushes the joints *away* from the centres; see docs/REPRODUCTION.md.
//! The applied torque is τ = M(q)q̈ + C(q, q̇)q̇ + G(q) from the controller's own model.

use crate::arm::{ArmParams, Dynamics, Kinematics, Pose};
use crate::error::{check_range, Result};
use crate::trajectory::RefPoint;
use nalgebra::{Matrix2, Matrix3x2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Hand-tuned CLIK gains (the paper's K_p⁰, K_d⁰, K_N and the secondary-task gain).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClikConfig {
    /// K_p⁰: proportional gain on the task-space position error, in 1/s² (multiplies x_d − r₃).
    pub kp0: f64,
    /// K_d⁰: derivative gain on the task-space velocity error, in 1/s (multiplies ẋ_d − v₃).
    pub kd0: f64,
    /// K_N: gain on the null-space velocity error e_N, in 1/s.
    pub k_n: f64,
    /// k_φ: scale of the joint-limit-avoidance velocity Φ_N = −k_φ ∂φ/∂q, in rad/s.
    pub k_phi: f64,
}

impl Default for ClikConfig {
    fn default() -> Self {
        // Calibrated against the paper's plain-CLIK baseline: docs/REPRODUCTION.md.
        Self {
            kp0: 100.0,
            kd0: 10.0,
            k_n: 10.0,
            k_phi: 1.0,
        }
    }
}

impl ClikConfig {
    /// Checks every gain; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        check_range("controller.kp0", self.kp0, 0.0, 1e6)?;
        check_range("controller.kd0", self.kd0, 0.0, 1e4)?;
        check_range("controller.k_n", self.k_n, 0.0, 1e4)?;
        check_range("controller.k_phi", self.k_phi, 0.0, 1e4)?;
        Ok(())
    }
}

/// What the controller sees at one control step, before the gains are chosen.
#[derive(Debug, Clone, Copy)]
pub struct ClikObservation {
    /// Task-space position error x_d − r₃ (m).
    pub e: Vector2<f64>,
    /// Task-space velocity error ẋ_d − v₃ (m/s).
    pub edot: Vector2<f64>,
    /// End-effector kinematics from the controller's model.
    pub kin: Kinematics,
    /// Dynamics from the controller's model.
    pub dynamics: Dynamics,
}

/// The CLIK controller over the controller's model of the arm.
#[derive(Debug, Clone)]
pub struct Clik {
    model: ArmParams,
    cfg: ClikConfig,
    centres: Vector3<f64>,
    /// (2/3)/range², the Hessian diagonal of φ.
    phi_hessian: Vector3<f64>,
}

impl Clik {
    /// A controller using `model` as its model of the arm.
    pub fn new(model: ArmParams, cfg: ClikConfig) -> Self {
        let centres = Vector3::from(model.joint_centres());
        let ranges = model.joint_ranges();
        let phi_hessian = Vector3::from(ranges.map(|r| 2.0 / (3.0 * r * r)));
        Self {
            model,
            cfg,
            centres,
            phi_hessian,
        }
    }

    /// The gains in use.
    pub fn config(&self) -> &ClikConfig {
        &self.cfg
    }

    /// Evaluates errors, kinematics and dynamics at the measured state.
    #[inline]
    pub fn observe(
        &self,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        reference: &RefPoint,
    ) -> ClikObservation {
        let pose = Pose::new(&self.model, q);
        let kin = Kinematics::new(&pose, dq);
        let dynamics = Dynamics::new(&self.model, &pose, dq);
        ClikObservation {
            e: reference.x - kin.x,
            edot: reference.v - kin.v,
            kin,
            dynamics,
        }
    }

    /// Desired joint accelerations q̈ = q̈_P + q̈_S with K_p = kp_scale·K_p⁰, K_d = kd_scale·K_d⁰.
    /// Returns `None` at a kinematic singularity (det JₑJₑᵀ ≈ 0).
    #[inline]
    pub fn joint_acceleration(
        &self,
        obs: &ClikObservation,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        reference: &RefPoint,
        kp_scale: f64,
        kd_scale: f64,
    ) -> Option<Vector3<f64>> {
        let jac = &obs.kin.jac;
        let jac_dot = &obs.kin.jac_dot;
        let a = jac * jac.transpose();
        let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
        // Also refuses a NaN determinant.
        if det.partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let a_inv = Matrix2::new(a[(1, 1)], -a[(0, 1)], -a[(1, 0)], a[(0, 0)]) / det;
        let pinv: Matrix3x2<f64> = jac.transpose() * a_inv;
        // Primary task, eq. 12.
        let task_acc =
            reference.a + obs.edot * (kd_scale * self.cfg.kd0) + obs.e * (kp_scale * self.cfg.kp0)
                - obs.kin.jac_dot_qdot;
        let ddq_p = pinv * task_acc;
        // Secondary task, eq. 13, as matrix–vector products only (S x = x − Jₑ⁺(Jₑx);
        // J̇ₑ⁺ w = J̇ₑᵀA⁻¹w − Jₑ⁺ȦA⁻¹w with Ȧ = J̇ₑJₑᵀ + JₑJ̇ₑᵀ): no 3×3 matrix is formed.
        let null = |x: Vector3<f64>| x - pinv * (jac * x);
        let phi_n = -(q - self.centres).component_mul(&self.phi_hessian) * self.cfg.k_phi;
        let phi_n_dot = -dq.component_mul(&self.phi_hessian) * self.cfg.k_phi;
        let vel_err = phi_n - dq;
        let e_n = null(vel_err);
        let w = jac * vel_err;
        let y = a_inv * w;
        let a_dot_y = jac_dot * (jac.transpose() * y) + jac * (jac_dot.transpose() * y);
        let pinv_dot_w = jac_dot.transpose() * y - pinv * a_dot_y;
        let ddq_s =
            null(phi_n_dot + e_n * self.cfg.k_n) - pinv * (jac_dot * (pinv * w)) - pinv_dot_w;
        Some(ddq_p + ddq_s)
    }

    /// Computed torque τ = M q̈ + C q̇ + G for the desired joint accelerations.
    #[inline]
    pub fn torque(&self, obs: &ClikObservation, ddq: &Vector3<f64>) -> Vector3<f64> {
        obs.dynamics.inverse(ddq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Eq. 12 + 13 written literally with the 3×3 and 3×2 matrices, as the reference.
    fn literal(
        clik: &Clik,
        obs: &ClikObservation,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        r: &RefPoint,
    ) -> Vector3<f64> {
        let (jac, jac_dot) = (obs.kin.jac, obs.kin.jac_dot);
        let a_inv = (jac * jac.transpose()).try_inverse().unwrap();
        let pinv = jac.transpose() * a_inv;
        let a_dot = jac_dot * jac.transpose() + jac * jac_dot.transpose();
        let pinv_dot = jac_dot.transpose() * a_inv - pinv * a_dot * a_inv;
        let cfg = clik.config();
        let ddq_p = pinv * (r.a + obs.edot * cfg.kd0 + obs.e * cfg.kp0 - jac_dot * dq);
        let s = Matrix3::identity() - pinv * jac;
        let phi_n = -(q - clik.centres).component_mul(&clik.phi_hessian) * cfg.k_phi;
        let phi_n_dot = -dq.component_mul(&clik.phi_hessian) * cfg.k_phi;
        let e_n = s * (phi_n - dq);
        let ddq_s = s * (phi_n_dot + e_n * cfg.k_n)
            - (pinv * jac_dot * pinv + pinv_dot) * jac * (phi_n - dq);
        ddq_p + ddq_s
    }

    #[test]
    fn vector_form_equals_the_literal_matrix_form_of_eq_12_and_13() {
        let clik = Clik::new(
            ArmParams::default(),
            ClikConfig {
                k_phi: 3.0,
                ..ClikConfig::default()
            },
        );
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..500 {
            let q = Vector3::from_fn(|_, _| rng.gen_range(-2.5..2.5));
            let dq = Vector3::from_fn(|_, _| rng.gen_range(-2.0..2.0));
            let r = RefPoint {
                x: Vector2::from_fn(|_, _| rng.gen_range(-0.5..0.5)),
                v: Vector2::from_fn(|_, _| rng.gen_range(-0.5..0.5)),
                a: Vector2::from_fn(|_, _| rng.gen_range(-2.0..2.0)),
            };
            let obs = clik.observe(&q, &dq, &r);
            let Some(fast) = clik.joint_acceleration(&obs, &q, &dq, &r, 1.0, 1.0) else {
                continue;
            };
            let reference = literal(&clik, &obs, &q, &dq, &r);
            assert!(
                (fast - reference).amax() < 1e-9 * (1.0 + reference.amax()),
                "{fast} vs {reference}"
            );
            // And the secondary task leaves the task-space acceleration alone: Jₑ q̈ = ẍ_cmd − J̇ₑq̇.
            let task = obs.kin.jac * fast + obs.kin.jac_dot_qdot;
            let cmd = r.a + obs.edot * 10.0 + obs.e * 100.0;
            assert!((task - cmd).amax() < 1e-8 * (1.0 + cmd.amax()));
        }
    }
}
