//! Reference trajectories: a natural cubic spline through waypoints from the pick point to the
//! place point, timed by the quintic (minimum-jerk) law s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T.
//!
//! The spline interpolates every waypoint (so a path can have real turns), with knots spaced by
//! chord length and zero second derivative at both ends; it is C² in the path parameter. The time
//! law starts and ends with zero velocity and acceleration, so position, velocity and
//! acceleration are continuous, at rest at both ends, and known in closed form:
//! ẋ = p′(s)ṡ, ẍ = p″(s)ṡ² + p′(s)s̈.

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

/// A timed spline trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Waypoints in m, passed through in order; the first is the pick point, the last the place
    /// point. Consecutive waypoints must differ.
    pub waypoints_m: Vec<[f64; 2]>,
    /// Duration T of the motion in s.
    pub duration_s: f64,
}

impl Trajectory {
    /// Checks the trajectory: 2 to 16 finite, distinct consecutive
    /// waypoints and a positive duration.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.waypoints_m.len() < 2 || self.waypoints_m.len() > 16 {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.waypoints_m"),
                value: format!("{} points", self.waypoints_m.len()),
                expected: "2 to 16 waypoints".into(),
            });
        }
        if let Some(p) = self
            .waypoints_m
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.waypoints_m"),
                value: format!("{p:?}"),
                expected: "finite coordinates in m".into(),
            });
        }
        if let Some(i) = (1..self.waypoints_m.len()).find(|&i| {
            let (a, b) = (self.waypoints_m[i - 1], self.waypoints_m[i]);
            (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9
        }) {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.waypoints_m[{i}]"),
                value: format!("{:?}", self.waypoints_m[i]),
                expected: "a waypoint different from the one before it".into(),
            });
        }
        crate::error::check_range(&format!("{prefix}.duration_s"), self.duration_s, 1e-3, 1e4)?;
        Ok(())
    }

    /// Pick point (m).
    pub fn start(&self) -> Vector2<f64> {
        Vector2::from(self.waypoints_m[0])
    }

    /// Place point (m).
    pub fn end(&self) -> Vector2<f64> {
        Vector2::from(self.waypoints_m[self.waypoints_m.len() - 1])
    }

    /// The path p(s) and its first two derivatives with respect to s ∈ [0, 1].
    pub fn path(&self, s: f64) -> [Vector2<f64>; 3] {
        Spline::new(&self.waypoints_m).eval(s)
    }

    /// The reference at every control step t_k = k·dt, k = 0…steps (the spline is built once).
    pub fn sample_steps(&self, dt_s: f64, steps: usize) -> Vec<RefPoint> {
        let spline = Spline::new(&self.waypoints_m);
        (0..=steps)
            .map(|k| self.sample_with(&spline, k as f64 * dt_s))
            .collect()
    }

    /// Desired position, velocity and acceleration at time `t_s` (held at the place point after T).
    pub fn sample(&self, t_s: f64) -> RefPoint {
        self.sample_with(&Spline::new(&self.waypoints_m), t_s)
    }

    fn sample_with(&self, spline: &Spline, t_s: f64) -> RefPoint {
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
        let [p, dp, ddp] = spline.eval(s);
        RefPoint {
            x: p,
            v: dp * ds,
            a: ddp * (ds * ds) + dp * dds,
        }
    }

    /// Arc length of the path (m), by 512-point polyline.
    pub fn length_m(&self) -> f64 {
        let spline = Spline::new(&self.waypoints_m);
        let pts: Vec<Vector2<f64>> = (0..=512)
            .map(|i| spline.eval(i as f64 / 512.0)[0])
            .collect();
        pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }
}

/// The natural cubic spline through the waypoints, parametrised by normalised chord length.
#[derive(Debug, Clone)]
pub struct Spline {
    u: Vec<f64>,
    p: Vec<Vector2<f64>>,
    m: Vec<Vector2<f64>>,
}

impl Spline {
    /// Builds the spline (the waypoints must be validated: ≥ 2, consecutive ones distinct).
    pub fn new(waypoints: &[[f64; 2]]) -> Self {
        let p: Vec<Vector2<f64>> = waypoints.iter().map(|c| Vector2::from(*c)).collect();
        let n = p.len() - 1;
        let mut u = vec![0.0; n + 1];
        for i in 1..=n {
            u[i] = u[i - 1] + (p[i] - p[i - 1]).norm();
        }
        let total = u[n];
        u.iter_mut().for_each(|v| *v /= total);
        let m = natural_spline_second_derivatives(&u, &p);
        Self { u, p, m }
    }

    /// p(s), p′(s), p″(s) for s ∈ [0, 1] (clamped).
    pub fn eval(&self, s: f64) -> [Vector2<f64>; 3] {
        let (u, p, m) = (&self.u, &self.p, &self.m);
        let n = p.len() - 1;
        let s = s.clamp(0.0, 1.0);
        let i = (0..n).find(|&i| s <= u[i + 1]).unwrap_or(n - 1);
        let h = u[i + 1] - u[i];
        let a = (u[i + 1] - s) / h;
        let b = (s - u[i]) / h;
        let pos = p[i] * a
            + p[i + 1] * b
            + (m[i] * (a * a * a - a) + m[i + 1] * (b * b * b - b)) * (h * h / 6.0);
        let vel = (p[i + 1] - p[i]) / h - m[i] * ((3.0 * a * a - 1.0) * h / 6.0)
            + m[i + 1] * ((3.0 * b * b - 1.0) * h / 6.0);
        let acc = m[i] * a + m[i + 1] * b;
        [pos, vel, acc]
    }
}

/// Second derivatives of the natural cubic spline through `p` at knots `u` (zero at both ends),
/// by the tridiagonal (Thomas) solve.
fn natural_spline_second_derivatives(u: &[f64], p: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let n = p.len() - 1;
    let mut m = vec![Vector2::zeros(); n + 1];
    if n < 2 {
        return m;
    }
    // Rows 1..n−1: h₀ M₀ + 2(h₀+h₁) M₁ + h₁ M₂ = 6((P₂−P₁)/h₁ − (P₁−P₀)/h₀), with M₀ = Mₙ = 0.
    let mut diag = vec![0.0; n];
    let mut rhs = vec![Vector2::zeros(); n];
    let mut upper = vec![0.0; n];
    for i in 1..n {
        let (h0, h1) = (u[i] - u[i - 1], u[i + 1] - u[i]);
        diag[i] = 2.0 * (h0 + h1);
        upper[i] = h1;
        rhs[i] = ((p[i + 1] - p[i]) / h1 - (p[i] - p[i - 1]) / h0) * 6.0;
        if i > 1 {
            let w = h0 / diag[i - 1];
            diag[i] -= w * upper[i - 1];
            rhs[i] = rhs[i] - rhs[i - 1] * w;
        }
    }
    m[n - 1] = rhs[n - 1] / diag[n - 1];
    for i in (1..n - 1).rev() {
        m[i] = (rhs[i] - m[i + 1] * upper[i]) / diag[i];
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> Trajectory {
        Trajectory {
            waypoints_m: vec![[0.7, 0.2], [0.6, 0.5], [0.3, 0.4], [0.1, 0.6]],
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
    fn the_spline_passes_through_every_waypoint_with_continuous_acceleration() {
        let t = traj();
        let pts: Vec<Vector2<f64>> = t.waypoints_m.iter().map(|p| Vector2::from(*p)).collect();
        // Waypoints are hit at their chord-length knots.
        let mut u = 0.0;
        let total: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        for i in 0..pts.len() {
            if i > 0 {
                u += (pts[i] - pts[i - 1]).norm() / total;
            }
            assert!((t.path(u)[0] - pts[i]).norm() < 1e-12, "waypoint {i}");
            let [_, d_left, a_left] = t.path(u - 1e-9);
            let [_, d_right, a_right] = t.path(u + 1e-9);
            assert!((d_left - d_right).norm() < 1e-6 && (a_left - a_right).norm() < 1e-5);
        }
        // Natural end conditions.
        assert!(t.path(0.0)[2].norm() < 1e-12 && t.path(1.0)[2].norm() < 1e-12);
    }

    #[test]
    fn two_waypoints_give_a_straight_line() {
        let t = Trajectory {
            waypoints_m: vec![[0.0, 0.5], [0.4, 0.1]],
            duration_s: 2.0,
        };
        let [p, _, a] = t.path(0.25);
        assert!((p - Vector2::new(0.1, 0.4)).norm() < 1e-15 && a.norm() < 1e-15);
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
        t.waypoints_m = vec![[0.0, 0.0]];
        assert!(t.validate("s").is_err());
        let mut t = traj();
        t.waypoints_m[2] = t.waypoints_m[1];
        let err = t.validate("s").unwrap_err().to_string();
        assert!(err.contains("s.waypoints_m[2]"), "{err}");
    }
}
