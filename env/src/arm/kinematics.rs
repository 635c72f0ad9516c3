//! Forward kinematics (eq. 1–2), the end-effector Jacobian Jₑ (eq. 10) and its time derivative.

use super::ArmParams;
use nalgebra::{Matrix2x3, Vector2, Vector3};

/// The arm's geometry at one configuration: positions of the three point masses and the unit
/// vector of every link, from one sine/cosine pair per absolute link angle.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    /// `unit[l]` = (cos, sin) of the absolute angle of link l (θ1, θ1+θ2, θ1+θ2+θ3).
    pub unit: [Vector2<f64>; 3],
    /// `link[l]` = l_l · unit[l], the link vector in m.
    pub link: [Vector2<f64>; 3],
    /// Positions r1, r2, r3 of the point masses in the base frame, in m (r3 = end effector).
    pub r: [Vector2<f64>; 3],
}

impl Pose {
    /// Evaluates the pose of `q` (rad).
    #[inline]
    pub fn new(params: &ArmParams, q: &Vector3<f64>) -> Self {
        let th = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        let mut unit = [Vector2::zeros(); 3];
        let mut link = [Vector2::zeros(); 3];
        let mut r = [Vector2::zeros(); 3];
        let mut acc = Vector2::zeros();
        for l in 0..3 {
            let (s, c) = super::trig::sin_cos(th[l]);
            unit[l] = Vector2::new(c, s);
            link[l] = unit[l] * params.link_lengths_m[l];
            acc += link[l];
            r[l] = acc;
        }
        Self { unit, link, r }
    }

    /// `d(i, j)` = r_i − r_{j−1} (0-based: point i relative to joint j), the lever arm of joint j
    /// on point i; zero when j > i.
    #[inline]
    pub fn lever(&self, i: usize, j: usize) -> Vector2<f64> {
        if j > i {
            Vector2::zeros()
        } else if j == 0 {
            self.r[i]
        } else {
            self.r[i] - self.r[j - 1]
        }
    }

    /// End-effector position r3 in m.
    #[inline]
    pub fn end_effector(&self) -> Vector2<f64> {
        self.r[2]
    }

    /// Jacobian J_i (2×3) of point i: column j = ẑ × (r_i − r_{j−1}) for j ≤ i, else 0.
    #[inline]
    pub fn point_jacobian(&self, i: usize) -> Matrix2x3<f64> {
        let mut jac = Matrix2x3::zeros();
        for j in 0..=i {
            let d = self.lever(i, j);
            jac[(0, j)] = -d.y;
            jac[(1, j)] = d.x;
        }
        jac
    }
}

/// End-effector kinematics at (q, q̇): position, velocity, Jₑ, J̇ₑ and J̇ₑq̇.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// End-effector position r3 (m).
    pub x: Vector2<f64>,
    /// End-effector velocity v3 = Jₑ q̇ (m/s).
    pub v: Vector2<f64>,
    /// End-effector Jacobian Jₑ (2×3, m/rad).
    pub jac: Matrix2x3<f64>,
    /// Its time derivative J̇ₑ.
    pub jac_dot: Matrix2x3<f64>,
    /// J̇ₑ q̇ (m/s²): the end-effector acceleration at q̈ = 0.
    pub jac_dot_qdot: Vector2<f64>,
}

impl Kinematics {
    /// Evaluates the end-effector kinematics from a pose and the joint velocities.
    ///
    /// With ω_l = θ̇1 + … + θ̇l the absolute angular rate of link l,
    /// Jₑ[:, j] = Σ_{l ≥ j} ẑ × link_l and J̇ₑ[:, j] = −Σ_{l ≥ j} ω_l link_l.
    #[inline]
    pub fn new(pose: &Pose, dq: &Vector3<f64>) -> Self {
        let omega = [dq[0], dq[0] + dq[1], dq[0] + dq[1] + dq[2]];
        let mut jac = Matrix2x3::zeros();
        let mut jac_dot = Matrix2x3::zeros();
        let mut sum = Vector2::zeros();
        let mut sum_w = Vector2::zeros();
        for j in (0..3).rev() {
            sum += pose.link[j];
            sum_w += pose.link[j] * omega[j];
            jac[(0, j)] = -sum.y;
            jac[(1, j)] = sum.x;
            jac_dot[(0, j)] = -sum_w.x;
            jac_dot[(1, j)] = -sum_w.y;
        }
        let v = jac * dq;
        let jac_dot_qdot = jac_dot * dq;
        Self {
            x: pose.end_effector(),
            v,
            jac,
            jac_dot,
            jac_dot_qdot,
        }
    }
}
