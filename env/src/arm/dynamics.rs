//! Rigid-body dynamics M(q)q̈ + C(q, q̇)q̇ + G(q) = τ (eq. 6–9) in closed form.
//!
//! For point masses the entries reduce to dot and cross products of lever arms
//! `d(i, j) = r_i − r_{j−1}` (see [`Pose::lever`]):
//! - M_jk = Σ_{i ≥ max(j,k)} m_i d(i,j)·d(i,k)                                  (eq. 6)
//! - (C q̇)_j = Σ_{i ≥ j} m_i d(i,j) × a_i, with a_i = −Σ_{l ≤ i} ω_l² link_l the centripetal
//!   acceleration of point i (= Σ J_iᵀ m_i J̇_i q̇, the same vector as eq. 8–9 give)
//! - G_j = Σ_{i ≥ j} m_i g d(i,j)ₓ                                              (G = ∂U/∂q)
//! - ∂M_jk/∂q_γ = Σ_i m_i [d(i, max(j,γ)) × d(i,k) + d(i, max(k,γ)) × d(i,j)], from which the
//!   Christoffel symbols of eq. 9 give the matrix C (used where the matrix itself is needed).

use super::{ArmParams, Pose};
use nalgebra::{Matrix3, Vector2, Vector3};

/// 2-D cross product a × b = aₓb_y − a_y bₓ (the z component).
#[inline]
fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// M(q), the Coriolis/centrifugal vector C(q, q̇)q̇ and G(q) at one state.
#[derive(Debug, Clone, Copy)]
pub struct Dynamics {
    /// Inertia matrix M(q) (kg·m²), symmetric positive definite.
    pub mass: Matrix3<f64>,
    /// C(q, q̇) q̇ (N·m).
    pub coriolis: Vector3<f64>,
    /// G(q) (N·m).
    pub gravity: Vector3<f64>,
}

impl Dynamics {
    /// Evaluates M, C q̇ and G at (q, q̇) from the pose of q.
    ///
    /// Written out for three links (the sums above, unrolled): this runs five times per
    /// control step.
    #[inline]
    pub fn new(params: &ArmParams, pose: &Pose, dq: &Vector3<f64>) -> Self {
        let [m1, m2, m3] = params.masses_kg;
        let g = params.gravity_mps2;
        let [l1, l2, l3] = pose.link;
        // Lever arms d(i, j) = r_i − r_{j−1}.
        let (d00, d10, d20) = (l1, l1 + l2, pose.r[2]);
        let (d11, d21, d22) = (l2, l2 + l3, l3);
        let m00 = m1 * d00.dot(&d00) + m2 * d10.dot(&d10) + m3 * d20.dot(&d20);
        let m01 = m2 * d10.dot(&d11) + m3 * d20.dot(&d21);
        let m02 = m3 * d20.dot(&d22);
        let m11 = m2 * d11.dot(&d11) + m3 * d21.dot(&d21);
        let m12 = m3 * d21.dot(&d22);
        let m22 = m3 * d22.dot(&d22);
        #[rustfmt::skip]
        let mass = Matrix3::new(
            m00, m01, m02,
            m01, m11, m12,
            m02, m12, m22,
        );
        // Centripetal accelerations of the three points, ω_l the absolute link rates.
        let w1 = dq[0];
        let w2 = w1 + dq[1];
        let w3 = w2 + dq[2];
        let a1 = l1 * (-w1 * w1);
        let a2 = a1 - l2 * (w2 * w2);
        let a3 = a2 - l3 * (w3 * w3);
        let coriolis = Vector3::new(
            m1 * cross(&d00, &a1) + m2 * cross(&d10, &a2) + m3 * cross(&d20, &a3),
            m2 * cross(&d11, &a2) + m3 * cross(&d21, &a3),
            m3 * cross(&d22, &a3),
        );
        let gravity = Vector3::new(
            g * (m1 * d00.x + m2 * d10.x + m3 * d20.x),
            g * (m2 * d11.x + m3 * d21.x),
            g * m3 * d22.x,
        );
        Self {
            mass,
            coriolis,
            gravity,
        }
    }

    /// Joint accelerations q̈ = M⁻¹(τ − C q̇ − G).
    #[inline]
    pub fn forward(&self, tau: &Vector3<f64>) -> Vector3<f64> {
        solve_spd3(&self.mass, &(tau - self.coriolis - self.gravity))
    }

    /// Computed torque τ = M q̈ + C q̇ + G.
    #[inline]
    pub fn inverse(&self, ddq: &Vector3<f64>) -> Vector3<f64> {
        self.mass * ddq + self.coriolis + self.gravity
    }
}

/// ∂M/∂q_γ for γ = 0, 1, 2 (each symmetric).
pub fn mass_matrix_partials(params: &ArmParams, pose: &Pose) -> [Matrix3<f64>; 3] {
    let m = &params.masses_kg;
    let mut out = [Matrix3::zeros(); 3];
    for (gamma, dm) in out.iter_mut().enumerate() {
        for j in 0..3 {
            for k in 0..3 {
                let mut s = 0.0;
                for (i, mi) in m.iter().enumerate().skip(j.max(k)) {
                    let a = pose.lever(i, j.max(gamma));
                    let b = pose.lever(i, k.max(gamma));
                    s += mi * (cross(&a, &pose.lever(i, k)) + cross(&b, &pose.lever(i, j)));
                }
                dm[(j, k)] = s;
            }
        }
    }
    out
}

/// The Coriolis matrix C(q, q̇) from the Christoffel symbols (eq. 8–9); Ṁ − 2C is skew-symmetric.
pub fn coriolis_matrix(params: &ArmParams, pose: &Pose, dq: &Vector3<f64>) -> Matrix3<f64> {
    let dm = mass_matrix_partials(params, pose);
    let mut c = Matrix3::zeros();
    for a in 0..3 {
        for b in 0..3 {
            let mut s = 0.0;
            for g in 0..3 {
                s += 0.5 * (dm[g][(a, b)] + dm[b][(a, g)] - dm[a][(b, g)]) * dq[g];
            }
            c[(a, b)] = s;
        }
    }
    c
}

/// Solves M x = b for a 3×3 symmetric positive definite M by an unrolled LDLᵀ factorisation
/// (no square roots). A non-positive pivot (never for a physical arm) yields non-finite or
/// meaningless values, which the episode loop turns into a divergence violation.
#[inline]
pub fn solve_spd3(m: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let d0 = m[(0, 0)];
    let inv0 = 1.0 / d0;
    let l10 = m[(1, 0)] * inv0;
    let l20 = m[(2, 0)] * inv0;
    let d1 = m[(1, 1)] - l10 * m[(1, 0)];
    let inv1 = 1.0 / d1;
    let l21 = (m[(2, 1)] - l20 * m[(1, 0)]) * inv1;
    let d2 = m[(2, 2)] - l20 * m[(2, 0)] - l21 * l21 * d1;
    let inv2 = 1.0 / d2;
    // L y = b, D z = y, Lᵀ x = z.
    let y0 = b[0];
    let y1 = b[1] - l10 * y0;
    let y2 = b[2] - l20 * y0 - l21 * y1;
    let x2 = y2 * inv2;
    let x1 = y1 * inv1 - l21 * x2;
    let x0 = y0 * inv0 - l10 * x1 - l20 * x2;
    Vector3::new(x0, x1, x2)
}

impl ArmParams {
    /// Positions r1, r2, r3 of the three point masses at q (m).
    pub fn forward_kinematics(&self, q: &Vector3<f64>) -> [Vector2<f64>; 3] {
        Pose::new(self, q).r
    }

    /// End-effector Jacobian Jₑ(q) (2×3).
    pub fn jacobian(&self, q: &Vector3<f64>) -> nalgebra::Matrix2x3<f64> {
        Pose::new(self, q).point_jacobian(2)
    }

    /// Inertia matrix M(q).
    pub fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        Dynamics::new(self, &Pose::new(self, q), &Vector3::zeros()).mass
    }

    /// Coriolis matrix C(q, q̇) from the Christoffel symbols.
    pub fn coriolis_matrix(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> Matrix3<f64> {
        coriolis_matrix(self, &Pose::new(self, q), dq)
    }

    /// Gravity vector G(q).
    pub fn gravity(&self, q: &Vector3<f64>) -> Vector3<f64> {
        Dynamics::new(self, &Pose::new(self, q), &Vector3::zeros()).gravity
    }

    /// Forward dynamics q̈ = M⁻¹(τ − C q̇ − G).
    pub fn forward_dynamics(
        &self,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        tau: &Vector3<f64>,
    ) -> Vector3<f64> {
        Dynamics::new(self, &Pose::new(self, q), dq).forward(tau)
    }

    /// Kinetic and potential energy (T, U) in J, with U = Σ mᵢ g yᵢ.
    pub fn energy(&self, q: &Vector3<f64>, dq: &Vector3<f64>) -> (f64, f64) {
        let pose = Pose::new(self, q);
        let mass = Dynamics::new(self, &pose, dq).mass;
        let t = 0.5 * dq.dot(&(mass * dq));
        let u = (0..3)
            .map(|i| self.masses_kg[i] * self.gravity_mps2 * pose.r[i].y)
            .sum();
        (t, u)
    }
}
