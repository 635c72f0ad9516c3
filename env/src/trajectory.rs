//! Reference trajectories: a Bézier path from the pick point to the place point, timed by the
//! quintic (minimum-jerk) law s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T.
//!
//! The path is a polynomial spline in the path parameter; the time law starts and ends with zero
//! velocity and acceleration, so position, velocity and acceleration are smooth (C∞ inside,
//! at rest at both ends) and known in closed form: ẋ = p′(s)ṡ, ẍ = p″(s)ṡ² + p′(s)s̈.

use crate::error::{EnvError, Result};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Desired end-effector position, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPoint {
    /// x_d (m).
    pub x: Vector2<f64>,
    /// ẋ_d (m/s).
    pub v: Vector2<f64>,
    /// ẍ_d (m/s²).
    pub a: Vector2<f64>,
}

/// A timed Bézier trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Bézier control points in m; the first is the pick point, the last the place point.
    pub control_points_m: Vec<[f64; 2]>,
    /// Duration T of the motion in s.
    pub duration_s: f64,
}

impl Trajectory {
    /// Checks the trajectory: at least two finite control points and a positive duration.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.control_points_m.len() < 2 || self.control_points_m.len() > 16 {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.control_points_m"),
                value: format!("{} points", self.control_points_m.len()),
                expected: "2 to 16 control points".into(),
            });
        }
        if let Some(p) = self
            .control_points_m
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.control_points_m"),
                value: format!("{p:?}"),
                expected: "finite coordinates in m".into(),
            });
        }
        crate::error::check_range(&format!("{prefix}.duration_s"), self.duration_s, 1e-3, 1e4)?;
        Ok(())
    }

    /// Pick point (m).
    pub fn start(&self) -> Vector2<f64> {
        Vector2::from(self.control_points_m[0])
    }

    /// Place point (m).
    pub fn end(&self) -> Vector2<f64> {
        Vector2::from(self.control_points_m[self.control_points_m.len() - 1])
    }

    /// The path p(s) and its first two derivatives with respect to s ∈ [0, 1].
    pub fn path(&self, s: f64) -> [Vector2<f64>; 3] {
        let p: Vec<Vector2<f64>> = self
            .control_points_m
            .iter()
            .map(|c| Vector2::from(*c))
            .collect();
        let n = p.len() - 1;
        let d1: Vec<Vector2<f64>> = p.windows(2).map(|w| (w[1] - w[0]) * n as f64).collect();
        let d2: Vec<Vector2<f64>> = if n >= 2 {
            d1.windows(2)
                .map(|w| (w[1] - w[0]) * (n - 1) as f64)
                .collect()
        } else {
            vec![Vector2::zeros()]
        };
        [
            de_casteljau(&p, s),
            de_casteljau(&d1, s),
            de_casteljau(&d2, s),
        ]
    }

    /// Desired position, velocity and acceleration at time `t_s` (held at the place point after T).
    pub fn sample(&self, t_s: f64) -> RefPoint {
        let big_t = self.duration_s;
        let tau = (t_s / big_t).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        let (ds, dds) = if t_s > big_t || t_s < 0.0 {
            (0.0, 0.0)
        } else {
            (
                30.0 * t2 * (1.0 - tau) * (1.0 - tau) / big_t,
                60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (big_t * big_t),
            )
        };
        let [p, dp, ddp] = self.path(s);
        RefPoint {
            x: p,
            v: dp * ds,
            a: ddp * (ds * ds) + dp * dds,
        }
    }

    /// Arc length of the path (m), by 512-point polyline.
    pub fn length_m(&self) -> f64 {
        let pts: Vec<Vector2<f64>> = (0..=512).map(|i| self.path(i as f64 / 512.0)[0]).collect();
        pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }
}

fn de_casteljau(points: &[Vector2<f64>], s: f64) -> Vector2<f64> {
    let mut work: Vec<Vector2<f64>> = points.to_vec();
    let n = work.len();
    for level in 1..n {
        for i in 0..n - level {
            work[i] = work[i] * (1.0 - s) + work[i + 1] * s;
        }
    }
    work[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> Trajectory {
        Trajectory {
            control_points_m: vec![[0.7, 0.2], [0.6, 0.5], [0.3, 0.4], [0.1, 0.6]],
            duration_s: 4.0,
        }
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences() {
        let t = traj();
        let h = 1e-5;
        for i in 1..40 {
            let ts = i as f64 * 0.1;
            let (a, b, c) = (t.sample(ts - h), t.sample(ts), t.sample(ts + h));
            let v_fd = (c.x - a.x) / (2.0 * h);
            let a_fd = (c.x - 2.0 * b.x + a.x) / (h * h);
            assert!((v_fd - b.v).norm() < 1e-8, "velocity at {ts}");
            assert!((a_fd - b.a).norm() < 1e-4, "acceleration at {ts}");
        }
    }

    #[test]
    fn starts_and_ends_at_rest_on_the_end_points() {
        let t = traj();
        for (ts, p) in [(0.0, t.start()), (4.0, t.end())] {
            let r = t.sample(ts);
            assert!((r.x - p).norm() < 1e-15);
            assert!(r.v.norm() < 1e-15 && r.a.norm() < 1e-12);
        }
    }

    #[test]
    fn bad_trajectories_are_rejected() {
        let mut t = traj();
        t.duration_s = f64::NAN;
        assert!(t
            .validate("s")
            .unwrap_err()
            .to_string()
            .contains("s.duration_s"));
        let mut t = traj();
        t.control_points_m = vec![[0.0, 0.0]];
        assert!(t.validate("s").is_err());
    }
}
