//! The 3-DOF planar arm: parameters, kinematics and dynamics (paper §2.2, eq. 1–9).
//!
//! Links are massless rods with a point mass at each far end (the third at the end effector),
//! in a vertical plane with gravity along −y (DESIGN.md: the paper's `g = [0, 0, g]` cannot act on a
//! planar arm; its efforts only make sense with gravity in the plane).
//!
//! Every quantity is evaluated in closed form from the three absolute link angles
//! `θ1`, `θ1+θ2`, `θ1+θ2+θ3`; each angle's sine and cosine pair is computed once per evaluation
//! ([`Pose`]) and shared by the kinematics and the dynamics.

mod dynamics;
mod kinematics;
pub mod trig;

pub use dynamics::{
    coriolis_matrix, mass_matrix_partials as dynamics_partials, solve_spd3, Dynamics,
};
pub use kinematics::{Kinematics, Pose};

use crate::error::{check_range, fmt_num, EnvError, Result};
use crate::limits;
use serde::{Deserialize, Serialize};

/// Checks a joint-space vector handed to the model functions from outside (`name` is `q`, `dq`,
/// `ddq` or `tau`): every component finite and within ±[`limits::ARM_INPUT_MAX`], so that no
/// square overflows and every output is finite. The error names the component (`dq[0]`).
pub fn check_joint_vector(name: &str, v: [f64; 3]) -> Result<[f64; 3]> {
    let max = limits::ARM_INPUT_MAX;
    for (i, &x) in v.iter().enumerate() {
        check_range(&format!("{name}[{i}]"), x, -max, max)?;
    }
    Ok(v)
}

/// Physical parameters of the arm. Defaults are the paper's (§4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmParams {
    /// Link lengths l1, l2, l3 in m (paper: 0.3 each).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub link_lengths_m: [f64; 3],
    /// Point masses at the far end of each link in kg (paper: 0.25 each). The third sits at the
    /// end effector; a payload adds to it.
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub masses_kg: [f64; 3],
    /// Gravitational acceleration in m/s², acting along −y (9.81).
    pub gravity_mps2: f64,
    /// Joint limits `[min, max]` in rad (paper: [0, π], [−π, π], [−π, π]).
    #[serde(deserialize_with = "crate::limits::strict_matrix")]
    pub joint_limits_rad: [[f64; 2]; 3],
}

impl Default for ArmParams {
    fn default() -> Self {
        use std::f64::consts::PI;
        Self {
            link_lengths_m: [0.3; 3],
            masses_kg: [0.25; 3],
            gravity_mps2: 9.81,
            joint_limits_rad: [[0.0, PI], [-PI, PI], [-PI, PI]],
        }
    }
}

impl ArmParams {
    /// Checks every parameter; the error names the offending one.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for i in 0..3 {
            let (lo_l, hi_l) = limits::LINK_LENGTH_M;
            check_range(
                &format!("{prefix}.link_lengths_m[{i}]"),
                self.link_lengths_m[i],
                lo_l,
                hi_l,
            )?;
            let (lo_m, hi_m) = limits::MASS_KG;
            check_range(
                &format!("{prefix}.masses_kg[{i}]"),
                self.masses_kg[i],
                lo_m,
                hi_m,
            )?;
            let [lo, hi] = self.joint_limits_rad[i];
            let (min, max) = limits::JOINT_LIMIT_RAD;
            let width = limits::MIN_JOINT_RANGE_RAD;
            if !(lo.is_finite() && hi.is_finite() && min <= lo && hi <= max && hi - lo >= width) {
                return Err(EnvError::InvalidParameter {
                    name: format!("{prefix}.joint_limits_rad[{i}]"),
                    value: format!("[{}, {}]", fmt_num(lo), fmt_num(hi)),
                    expected: format!(
                        "[min, max] with {} ≤ min, max ≤ {} and max − min ≥ {width}",
                        fmt_num(min),
                        fmt_num(max)
                    ),
                });
            }
        }
        check_range(
            &format!("{prefix}.gravity_mps2"),
            self.gravity_mps2,
            0.0,
            1e3,
        )?;
        Ok(())
    }

    /// Total reach l1 + l2 + l3 in m.
    pub fn reach_m(&self) -> f64 {
        self.link_lengths_m.iter().sum()
    }

    /// The same arm carrying a payload of `payload_kg` at the end effector.
    pub fn with_payload(&self, payload_kg: f64) -> Self {
        let mut p = self.clone();
        p.masses_kg[2] += payload_kg;
        p
    }

    /// Index of the first joint outside its limits, if any.
    pub fn joint_outside_limits(&self, q: &[f64; 3]) -> Option<usize> {
        (0..3).find(|&i| {
            let [lo, hi] = self.joint_limits_rad[i];
            !(q[i] >= lo && q[i] <= hi)
        })
    }

    /// Centre of each joint's range (q̄ in eq. 14).
    pub fn joint_centres(&self) -> [f64; 3] {
        self.joint_limits_rad.map(|[lo, hi]| 0.5 * (lo + hi))
    }

    /// Width of each joint's range (max(q) − min(q) in eq. 14).
    pub fn joint_ranges(&self) -> [f64; 3] {
        self.joint_limits_rad.map(|[lo, hi]| hi - lo)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn inputs_within_the_bound_give_finite_outputs_on_every_accepted_arm() {
        let max = limits::ARM_INPUT_MAX;
        let (l_lo, l_hi) = limits::LINK_LENGTH_M;
        let (m_lo, m_hi) = limits::MASS_KG;
        let arms = [
            (l_lo, m_lo),
            (l_lo, m_hi),
            (l_hi, m_lo),
            (l_hi, m_hi + m_hi),
        ]
        .map(|(l, m)| ArmParams {
            link_lengths_m: [l, l_hi, l],
            masses_kg: [m, m_lo, m],
            gravity_mps2: 1e3,
            ..ArmParams::default()
        });
        let values = [-max, -1.0, 0.0, 0.7, 1e6, max];
        for arm in &arms {
            for &a in &values {
                for &b in &values {
                    let q = Vector3::new(a, 0.3 * b, 0.0);
                    let dq = Vector3::new(b, a, -b);
                    let tau = Vector3::new(max, a, -max);
                    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
                    let m = arm.mass_matrix(&q);
                    let c = arm.coriolis_matrix(&q, &dq);
                    let ddq = arm.forward_dynamics(&q, &dq, &tau);
                    let pose = Pose::new(arm, &q);
                    let inv = Dynamics::new(arm, &pose, &dq).inverse(&Vector3::new(max, -max, a));
                    let (t, u) = arm.energy(&q, &dq);
                    assert!(
                        finite(m.as_slice())
                            && finite(c.as_slice())
                            && finite(ddq.as_slice())
                            && finite(inv.as_slice())
                            && finite(arm.gravity(&q).as_slice())
                            && finite(arm.jacobian(&q).as_slice())
                            && t.is_finite()
                            && u.is_finite(),
                        "{arm:?} q {q:?} dq {dq:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_component_past_the_bound_is_refused_by_name() {
        let at_bound = check_joint_vector("dq", [0.0, 1e12, -1e12]).unwrap();
        assert_eq!(at_bound[1].to_bits(), 1e12_f64.to_bits());
        let e = check_joint_vector("dq", [0.0, 1e160, 0.0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`dq[1]`") && e.contains("1e160") && e.contains("1e12"),
            "{e}"
        );
        assert!(check_joint_vector("q", [f64::NAN, 0.0, 0.0]).is_err());
        // Just past the bound, where the old code still ran: now refused.
        assert!(check_joint_vector("tau", [0.0, 0.0, 1.000_001e12]).is_err());
        // What the bound prevents: past it, squares overflow.
        let arm = ArmParams::default();
        let dq = Vector3::new(0.0, 1e160, 0.0);
        assert!(!arm.energy(&Vector3::zeros(), &dq).0.is_finite());
    }
}
