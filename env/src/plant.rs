//! The simulated plant: the arm's true dynamics integrated with classical RK4 under a torque held
//! constant over the control period (zero-order hold).

use crate::arm::{ArmParams, Dynamics, Pose};
use nalgebra::Vector3;

/// Joint state of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Joint angles q (rad).
    pub q: Vector3<f64>,
    /// Joint velocities q̇ (rad/s).
    pub dq: Vector3<f64>,
}

impl PlantState {
    /// A state at rest at `q`.
    pub fn at_rest(q: [f64; 3]) -> Self {
        Self {
            q: Vector3::from(q),
            dq: Vector3::zeros(),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.dq.iter()).all(|v| v.is_finite())
    }
}

#[inline]
fn derivative(
    params: &ArmParams,
    q: &Vector3<f64>,
    dq: &Vector3<f64>,
    tau: &Vector3<f64>,
) -> Vector3<f64> {
    Dynamics::new(params, &Pose::new(params, q), dq).forward(tau)
}

/// One classical 4th-order Runge–Kutta step of length `dt_s` with constant torque `tau`.
#[inline]
pub fn rk4_step(params: &ArmParams, s: &PlantState, tau: &Vector3<f64>, dt_s: f64) -> PlantState {
    rk4_step_from(params, s, tau, dt_s, None)
}

/// [`rk4_step`] with the first stage's accelerations q̈(s, τ) supplied when already known.
#[inline]
pub fn rk4_step_from(
    params: &ArmParams,
    s: &PlantState,
    tau: &Vector3<f64>,
    dt_s: f64,
    k1: Option<Vector3<f64>>,
) -> PlantState {
    let h = dt_s;
    let k1q = s.dq;
    let k1v = k1.unwrap_or_else(|| derivative(params, &s.q, &s.dq, tau));
    let q2 = s.q + k1q * (0.5 * h);
    let v2 = s.dq + k1v * (0.5 * h);
    let k2v = derivative(params, &q2, &v2, tau);
    let q3 = s.q + v2 * (0.5 * h);
    let v3 = s.dq + k2v * (0.5 * h);
    let k3v = derivative(params, &q3, &v3, tau);
    let q4 = s.q + v3 * h;
    let v4 = s.dq + k3v * h;
    let k4v = derivative(params, &q4, &v4, tau);
    PlantState {
        q: s.q + (k1q + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
        dq: s.dq + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
    }
}

/// [`rk4_step`] with a state-dependent generalized force added to the torque at every stage:
/// q̈ = M⁻¹(τ + f(q, q̇) − C q̇ − G) (friction and external forces of
/// [`crate::effects::Effects`]; the torque is held over the step, `extra` is evaluated at each
/// stage's state).
pub fn rk4_step_forced(
    params: &ArmParams,
    s: &PlantState,
    tau: &Vector3<f64>,
    dt_s: f64,
    extra: impl Fn(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
) -> PlantState {
    let h = dt_s;
    let f = |q: &Vector3<f64>, dq: &Vector3<f64>| derivative(params, q, dq, &(tau + extra(q, dq)));
    let k1q = s.dq;
    let k1v = f(&s.q, &s.dq);
    let q2 = s.q + k1q * (0.5 * h);
    let v2 = s.dq + k1v * (0.5 * h);
    let k2v = f(&q2, &v2);
    let q3 = s.q + v2 * (0.5 * h);
    let v3 = s.dq + k2v * (0.5 * h);
    let k3v = f(&q3, &v3);
    let q4 = s.q + v3 * h;
    let v4 = s.dq + k3v * h;
    let k4v = f(&q4, &v4);
    PlantState {
        q: s.q + (k1q + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
        dq: s.dq + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
    }
}

/// The generalized force the plant adds to the applied torque under `effects` over a control
/// step starting at `t_s`: −τ_f(q̇) (friction) + Jᵀ(q)F (the pushes acting at `t_s`, held over
/// the step), on the plant's own kinematics.
pub fn effect_forces<'a>(
    params: &'a ArmParams,
    effects: &'a crate::effects::Effects,
    t_s: f64,
) -> impl Fn(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64> + 'a {
    let force = effects.push_force(t_s);
    let pushed = force != nalgebra::Vector2::zeros();
    move |q, dq| {
        let mut f = -effects.friction_torque(dq);
        if pushed {
            f += crate::effects::joint_torque_of_force(&params.jacobian(q), &force);
        }
        f
    }
}
