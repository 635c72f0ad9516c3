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
