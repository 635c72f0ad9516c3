//! Reference trajectories: a natural cubic spline through waypoints from the pick point to the
//! place point, timed by the quintic (minimum-jerk) law s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T.
//!
//! The spline interpolates every waypoint (so a path can have real turns), with knots spaced by
//! chord length and zero second derivative at both ends; it is C² in the path parameter. The time
//! law starts and ends with zero velocity and acceleration, so position, velocity and
//! acceleration are continuous, at rest at both ends, and known in closed form:
//! ẋ = p′(s)ṡ, ẍ = p″(s)ṡ² + p′(s)s̈.
//!
//! A trajectory with a [`Belt`] (the conveyor family) is instead made of three segments in
//! time, each exact in closed form: a quintic Hermite segment from the first waypoint at rest to
//! the belt's moving point b(t) = b₀ + v·d·t, met at t_m with matched position, velocity
//! (v·d) and acceleration (0); a ride with the belt, x = b(t), for the dwell t_w; and a second
//! quintic Hermite segment from b(t_m + t_w) at the belt's velocity to the last waypoint at rest
//! at T. Position and velocity match at both joins by construction and the acceleration is 0
//! on both sides, so the reference is C², like the spline one.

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
    /// A conveyor belt the motion meets (then exactly two waypoints: where the motion starts
    /// and where it ends at rest). `None`: the spline through the waypoints.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belt: Option<Belt>,
}

/// Which end of a pick-and-place motion rides the conveyor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeltEnd {
    /// The object arrives on the belt and is picked where the arm meets it; the first waypoint
    /// is where the arm waits, the last the fixed place point.
    Pick,
    /// The object is picked at the first waypoint (fixed) and put on the belt where the arm
    /// meets it; the last waypoint is where the arm comes to rest after the release.
    Place,
}

impl BeltEnd {
    /// `pick` or `place`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Pick => "pick",
            Self::Place => "place",
        }
    }
}

/// Shortest segment of a conveyor trajectory (s): the approach before the meeting and the
/// departure after the dwell each last at least this.
pub const MIN_BELT_SEGMENT_S: f64 = 1e-3;
/// Fastest belt (m/s).
pub const MAX_BELT_SPEED_MPS: f64 = 2.0;

/// A straight conveyor belt: the moving point b(t) = b₀ + v·(cos ψ, sin ψ)·t.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Belt {
    /// Which end of the motion is on the belt.
    pub moving: BeltEnd,
    /// b₀, where the moving point is at t = 0 (m).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub start_m: [f64; 2],
    /// ψ, the direction the belt moves in (rad; 0 = +x).
    pub direction_rad: f64,
    /// v, the belt speed (m/s, in [0, 2]).
    pub speed_mps: f64,
    /// t_m, when the reference meets the moving point (s).
    pub meet_s: f64,
    /// t_w, how long the reference rides with the belt after meeting it (s, ≥ 0).
    pub dwell_s: f64,
    /// Mass of the object (kg): the plant carries it from the meeting on (`pick`) or until
    /// the end of the dwell (`place`); the controller's model never does. 0 by default.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub object_kg: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Belt {
    /// The belt velocity v·d (m/s).
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.direction_rad.cos(), self.direction_rad.sin()) * self.speed_mps
    }

    /// The moving point b(t) (m).
    pub fn point_at(&self, t_s: f64) -> Vector2<f64> {
        Vector2::from(self.start_m) + self.velocity() * t_s
    }

    /// When the object changes hands (s): the meeting for `pick`, the end of the dwell for
    /// `place`.
    pub fn handover_s(&self) -> f64 {
        match self.moving {
            BeltEnd::Pick => self.meet_s,
            BeltEnd::Place => self.meet_s + self.dwell_s,
        }
    }

    /// Whether the belt carries the object at time `t_s` (s): before the hand-over for `pick`
    /// (the object arrives on the belt), after it for `place` (the object leaves on it).
    pub fn carries_object_at(&self, t_s: f64) -> bool {
        match self.moving {
            BeltEnd::Pick => t_s < self.handover_s(),
            BeltEnd::Place => t_s > self.handover_s(),
        }
    }

    /// The payload the plant carries before and after [`handover_s`](Self::handover_s) (kg).
    pub fn payload_kg(&self) -> [f64; 2] {
        match self.moving {
            BeltEnd::Pick => [0.0, self.object_kg],
            BeltEnd::Place => [self.object_kg, 0.0],
        }
    }

    /// Checks the belt of a trajectory of duration `duration_s`; errors name the field under
    /// `prefix`.
    pub fn validate(&self, prefix: &str, duration_s: f64) -> Result<()> {
        for (i, c) in self.start_m.iter().enumerate() {
            crate::error::check_range(&format!("{prefix}.start_m[{i}]"), *c, -1e3, 1e3)?;
        }
        let tau = 2.0 * std::f64::consts::PI;
        crate::error::check_range(
            &format!("{prefix}.direction_rad"),
            self.direction_rad,
            -tau,
            tau,
        )?;
        crate::error::check_range(
            &format!("{prefix}.speed_mps"),
            self.speed_mps,
            0.0,
            MAX_BELT_SPEED_MPS,
        )?;
        crate::error::check_range(&format!("{prefix}.dwell_s"), self.dwell_s, 0.0, 1e4)?;
        let latest = duration_s - self.dwell_s - MIN_BELT_SEGMENT_S;
        if !(self.meet_s.is_finite() && self.meet_s >= MIN_BELT_SEGMENT_S && self.meet_s <= latest)
        {
            return Err(EnvError::InvalidParameter {
                name: format!("{prefix}.meet_s"),
                value: crate::error::fmt_num(self.meet_s),
                expected: format!(
                    "a meeting time in [{MIN_BELT_SEGMENT_S}, {}] s: after the start and, with \
                     the {} s dwell, before the end of the {} s motion",
                    crate::error::fmt_num(latest),
                    crate::error::fmt_num(self.dwell_s),
                    crate::error::fmt_num(duration_s)
                ),
            });
        }
        crate::error::check_range(&format!("{prefix}.object_kg"), self.object_kg, 0.0, 100.0)?;
        Ok(())
    }

    /// Checks that the ridden part of the belt, b(t) for t in [t_m, t_m + t_w], lies within
    /// `max_radius_m` of the base (a segment is farthest from the base at an end).
    pub fn validate_reach(&self, prefix: &str, max_radius_m: f64) -> Result<()> {
        for (what, t) in [
            ("meeting", self.meet_s),
            ("end of the dwell", self.meet_s + self.dwell_s),
        ] {
            let p = self.point_at(t);
            if p.norm().is_nan() || p.norm() > max_radius_m {
                return Err(EnvError::InvalidParameter {
                    name: prefix.to_string(),
                    value: format!(
                        "a belt at [{:.4}, {:.4}] m at the {what} (t = {} s), {:.4} m from the base",
                        p.x,
                        p.y,
                        crate::error::fmt_num(t),
                        p.norm()
                    ),
                    expected: format!("a ridden belt within {max_radius_m:.4} m of the base"),
                });
            }
        }
        Ok(())
    }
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
        if let Some(belt) = &self.belt {
            if self.waypoints_m.len() != 2 {
                return Err(EnvError::InvalidParameter {
                    name: format!("{prefix}.waypoints_m"),
                    value: format!("{} points", self.waypoints_m.len()),
                    expected: "exactly 2 waypoints with a belt (the start and the end at rest)"
                        .into(),
                });
            }
            belt.validate(&format!("{prefix}.belt"), self.duration_s)?;
        }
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

    /// The segment a belt's moving point covers over the episode [0, T] (m), from its point at
    /// 0 to its point at T; None without a belt.
    pub fn belt_segment(&self) -> Option<[Vector2<f64>; 2]> {
        self.belt
            .as_ref()
            .map(|b| [b.point_at(0.0), b.point_at(self.duration_s)])
    }

    /// Where the object is picked (m): [`start`](Self::start), or on a belt whose pick moves,
    /// the belt point at the meeting.
    pub fn pick_point(&self) -> Vector2<f64> {
        match &self.belt {
            Some(b) if b.moving == BeltEnd::Pick => b.point_at(b.handover_s()),
            _ => self.start(),
        }
    }

    /// Where the object is placed (m): [`end`](Self::end), or on a belt whose place moves, the
    /// belt point at the end of the dwell (the release).
    pub fn place_point(&self) -> Vector2<f64> {
        match &self.belt {
            Some(b) if b.moving == BeltEnd::Place => b.point_at(b.handover_s()),
            _ => self.end(),
        }
    }

    /// The path p(s) and its first two derivatives with respect to s ∈ [0, 1]. With a belt the
    /// path is parametrised by time, s = t/T.
    pub fn path(&self, s: f64) -> [Vector2<f64>; 3] {
        match &self.belt {
            None => Spline::new(&self.waypoints_m).eval(s),
            Some(belt) => {
                let big_t = self.duration_s;
                let r = BeltPlan::new(self, belt).sample(s.clamp(0.0, 1.0) * big_t);
                [r.x, r.v * big_t, r.a * (big_t * big_t)]
            }
        }
    }

    /// The reference at every control step t_k = k·dt, k = 0…steps (the spline is built once).
    pub fn sample_steps(&self, dt_s: f64, steps: usize) -> Vec<RefPoint> {
        if let Some(belt) = &self.belt {
            let plan = BeltPlan::new(self, belt);
            return (0..=steps).map(|k| plan.sample(k as f64 * dt_s)).collect();
        }
        let spline = Spline::new(&self.waypoints_m);
        (0..=steps)
            .map(|k| self.sample_with(&spline, k as f64 * dt_s))
            .collect()
    }

    /// Desired position, velocity and acceleration at time `t_s` (held at the place point after T).
    pub fn sample(&self, t_s: f64) -> RefPoint {
        if let Some(belt) = &self.belt {
            return BeltPlan::new(self, belt).sample(t_s);
        }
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
        let pts: Vec<Vector2<f64>> = match &self.belt {
            None => {
                let spline = Spline::new(&self.waypoints_m);
                (0..=512)
                    .map(|i| spline.eval(i as f64 / 512.0)[0])
                    .collect()
            }
            Some(belt) => {
                let plan = BeltPlan::new(self, belt);
                (0..=512)
                    .map(|i| plan.sample(i as f64 / 512.0 * self.duration_s).x)
                    .collect()
            }
        };
        pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }
}

/// A quintic Hermite segment on [t₀, t₀ + D]: the unique quintic x(t) with the given position,
/// velocity and acceleration at both ends. With τ = (t − t₀)/D and Δ = x₁ − x₀,
/// x = Σ cᵢ τⁱ where c₀ = x₀, c₁ = D v₀, c₂ = D² a₀/2,
/// c₃ = 10Δ − D(6v₀ + 4v₁) − D²(3a₀ − a₁)/2, c₄ = −15Δ + D(8v₀ + 7v₁) + D²(3a₀ − 2a₁)/2,
/// c₅ = 6Δ − 3D(v₀ + v₁) − D²(a₀ − a₁)/2; ẋ = (Σ i cᵢ τⁱ⁻¹)/D, ẍ = (Σ i(i−1) cᵢ τⁱ⁻²)/D².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuinticSegment {
    t0: f64,
    duration: f64,
    c: [Vector2<f64>; 6],
}

impl QuinticSegment {
    /// The segment from `from` at `t0_s` to `to` at `t0_s + duration_s` (`duration_s` > 0).
    pub fn new(t0_s: f64, duration_s: f64, from: RefPoint, to: RefPoint) -> Self {
        let d = duration_s;
        let d2 = d * d;
        let delta = to.x - from.x;
        let (v0, v1, a0, a1) = (from.v, to.v, from.a, to.a);
        Self {
            t0: t0_s,
            duration: d,
            c: [
                from.x,
                v0 * d,
                a0 * (d2 / 2.0),
                delta * 10.0 - (v0 * 6.0 + v1 * 4.0) * d - (a0 * 3.0 - a1) * (d2 / 2.0),
                delta * -15.0 + (v0 * 8.0 + v1 * 7.0) * d + (a0 * 3.0 - a1 * 2.0) * (d2 / 2.0),
                delta * 6.0 - (v0 + v1) * (3.0 * d) - (a0 - a1) * (d2 / 2.0),
            ],
        }
    }

    /// Position, velocity and acceleration at `t_s` (within the segment).
    pub fn sample(&self, t_s: f64) -> RefPoint {
        let d = self.duration;
        let tau = (t_s - self.t0) / d;
        let c = &self.c;
        let x = c[0] + (c[1] + (c[2] + (c[3] + (c[4] + c[5] * tau) * tau) * tau) * tau) * tau;
        let v = c[1]
            + (c[2] * 2.0 + (c[3] * 3.0 + (c[4] * 4.0 + c[5] * (5.0 * tau)) * tau) * tau) * tau;
        let a = c[2] * 2.0 + (c[3] * 6.0 + (c[4] * 12.0 + c[5] * (20.0 * tau)) * tau) * tau;
        RefPoint {
            x,
            v: v / d,
            a: a / (d * d),
        }
    }
}

/// The three segments of a conveyor trajectory (see the module docs).
#[derive(Debug, Clone)]
struct BeltPlan {
    meet_s: f64,
    leave_s: f64,
    end_s: f64,
    approach: QuinticSegment,
    departure: QuinticSegment,
    belt: Belt,
    start: Vector2<f64>,
    end: Vector2<f64>,
}

impl BeltPlan {
    /// The plan of a validated trajectory with a belt.
    fn new(t: &Trajectory, belt: &Belt) -> Self {
        let rest = |x: Vector2<f64>| RefPoint {
            x,
            v: Vector2::zeros(),
            a: Vector2::zeros(),
        };
        let on_belt = |s: f64| RefPoint {
            x: belt.point_at(s),
            v: belt.velocity(),
            a: Vector2::zeros(),
        };
        let (meet_s, leave_s, end_s) = (belt.meet_s, belt.meet_s + belt.dwell_s, t.duration_s);
        let (start, end) = (t.start(), t.end());
        Self {
            meet_s,
            leave_s,
            end_s,
            approach: QuinticSegment::new(0.0, meet_s, rest(start), on_belt(meet_s)),
            departure: QuinticSegment::new(leave_s, end_s - leave_s, on_belt(leave_s), rest(end)),
            belt: belt.clone(),
            start,
            end,
        }
    }

    fn sample(&self, t_s: f64) -> RefPoint {
        let rest = |x: Vector2<f64>| RefPoint {
            x,
            v: Vector2::zeros(),
            a: Vector2::zeros(),
        };
        if t_s <= 0.0 {
            rest(self.start)
        } else if t_s < self.meet_s {
            self.approach.sample(t_s)
        } else if t_s <= self.leave_s {
            RefPoint {
                x: self.belt.point_at(t_s),
                v: self.belt.velocity(),
                a: Vector2::zeros(),
            }
        } else if t_s < self.end_s {
            self.departure.sample(t_s)
        } else {
            rest(self.end)
        }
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
    // Exact comparisons are the point where they are made (ends, joins, the belt's points).
    #![allow(clippy::float_cmp, clippy::type_complexity)]
    use super::*;

    fn traj() -> Trajectory {
        Trajectory {
            waypoints_m: vec![[0.7, 0.2], [0.6, 0.5], [0.3, 0.4], [0.1, 0.6]],
            duration_s: 4.0,
            belt: None,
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
            belt: None,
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

    fn conveyor(moving: BeltEnd) -> Trajectory {
        Trajectory {
            waypoints_m: vec![[0.45, 0.35], [-0.3, 0.5]],
            duration_s: 5.0,
            belt: Some(Belt {
                moving,
                start_m: [0.7, 0.1],
                direction_rad: 2.3,
                speed_mps: 0.2,
                meet_s: 2.1,
                dwell_s: 0.4,
                object_kg: 0.0,
            }),
        }
    }

    #[test]
    fn the_conveyor_reference_meets_the_belt_with_matched_position_and_velocity() {
        for moving in [BeltEnd::Pick, BeltEnd::Place] {
            let t = conveyor(moving);
            t.validate("s").unwrap();
            let belt = t.belt.clone().unwrap();
            let plan = BeltPlan::new(&t, &belt);
            for ts in [belt.meet_s, belt.meet_s + belt.dwell_s] {
                // The Hermite segments' own end values (τ = 1), and the sampled reference.
                let seg = if ts == belt.meet_s {
                    plan.approach.sample(ts)
                } else {
                    plan.departure.sample(ts)
                };
                for r in [seg, t.sample(ts)] {
                    assert!((r.x - belt.point_at(ts)).norm() < 1e-9, "position at {ts}");
                    assert!((r.v - belt.velocity()).norm() < 1e-9, "velocity at {ts}");
                    assert!(r.a.norm() < 1e-9, "acceleration at {ts}");
                }
            }
            // Riding with the belt between the meeting and the end of the dwell.
            let mid = t.sample(belt.meet_s + 0.5 * belt.dwell_s);
            assert!((mid.x - belt.point_at(belt.meet_s + 0.5 * belt.dwell_s)).norm() < 1e-15);
            // At rest on the end points.
            for (ts, p) in [(0.0, t.start()), (5.0, t.end()), (7.0, t.end())] {
                let r = t.sample(ts);
                assert!((r.x - p).norm() < 1e-15 && r.v.norm() < 1e-15 && r.a.norm() < 1e-15);
            }
            // The object changes hands on the belt.
            let on_belt = belt.point_at(belt.handover_s());
            let (pick, place) = (t.pick_point(), t.place_point());
            match moving {
                BeltEnd::Pick => assert!(pick == on_belt && place == t.end()),
                BeltEnd::Place => assert!(pick == t.start() && place == on_belt),
            }
            let first = plan.approach.sample(0.0);
            assert!((first.x - t.start()).norm() < 1e-15 && first.v.norm() < 1e-15);
            let last = plan.departure.sample(5.0);
            assert!((last.x - t.end()).norm() < 1e-9 && last.v.norm() < 1e-9);
            assert!(last.a.norm() < 1e-9);
        }
    }

    #[test]
    fn the_conveyor_reference_matches_finite_differences_and_is_c2() {
        let t = conveyor(BeltEnd::Pick);
        let h = 1e-5;
        for i in 1..250 {
            let ts = i as f64 * 0.02 + 0.003;
            let (a, b, c) = (t.sample(ts - h), t.sample(ts), t.sample(ts + h));
            let v_fd = (c.x - a.x) / (2.0 * h);
            let a_fd = (c.x - 2.0 * b.x + a.x) / (h * h);
            assert!((v_fd - b.v).norm() < 1e-8, "velocity at {ts}");
            assert!((a_fd - b.a).norm() < 1e-4, "acceleration at {ts}");
            let (va, vc) = (t.sample(ts - h).v, t.sample(ts + h).v);
            assert!(
                ((vc - va) / (2.0 * h) - b.a).norm() < 1e-5,
                "acceleration at {ts}"
            );
        }
        // Position, velocity and acceleration are continuous across both joins.
        let belt = t.belt.clone().unwrap();
        for join in [0.0, belt.meet_s, belt.meet_s + belt.dwell_s, t.duration_s] {
            let (l, r) = (t.sample(join - 1e-9), t.sample(join + 1e-9));
            assert!((l.x - r.x).norm() < 1e-8 && (l.v - r.v).norm() < 1e-7);
            assert!((l.a - r.a).norm() < 1e-6, "acceleration jumps at {join}");
        }
        // `path` is the same curve in s = t/T.
        let [p, dp, ddp] = t.path(0.3);
        let r = t.sample(1.5);
        assert!((p - r.x).norm() < 1e-15);
        assert!((dp - r.v * 5.0).norm() < 1e-12 && (ddp - r.a * 25.0).norm() < 1e-12);
        assert!(t.length_m() > (t.end() - t.start()).norm());
    }

    #[test]
    fn a_still_belt_and_no_dwell_are_allowed() {
        let mut t = conveyor(BeltEnd::Place);
        let belt = t.belt.as_mut().unwrap();
        belt.speed_mps = 0.0;
        belt.dwell_s = 0.0;
        t.validate("s").unwrap();
        let r = t.sample(2.1);
        assert!((r.x - Vector2::new(0.7, 0.1)).norm() < 1e-15 && r.v.norm() == 0.0);
    }

    #[test]
    fn bad_belts_are_refused_with_the_value() {
        let cases: Vec<(fn(&mut Trajectory), &str, &str)> = vec![
            (
                |t| t.belt.as_mut().unwrap().speed_mps = -0.1,
                "s.belt.speed_mps",
                "-0.1",
            ),
            (
                |t| t.belt.as_mut().unwrap().meet_s = 6.0,
                "s.belt.meet_s",
                "= 6:",
            ),
            (
                // Meeting in time, but the dwell would run past the end.
                |t| t.belt.as_mut().unwrap().dwell_s = 3.0,
                "s.belt.meet_s",
                "2.1",
            ),
            (
                |t| t.belt.as_mut().unwrap().meet_s = 0.0,
                "s.belt.meet_s",
                "0",
            ),
            (
                |t| t.belt.as_mut().unwrap().direction_rad = f64::NAN,
                "s.belt.direction_rad",
                "NaN",
            ),
            (
                |t| t.belt.as_mut().unwrap().object_kg = -1.0,
                "s.belt.object_kg",
                "-1",
            ),
            (
                |t| t.waypoints_m.push([0.1, 0.1]),
                "s.waypoints_m",
                "3 points",
            ),
        ];
        for (edit, name, value) in cases {
            let mut t = conveyor(BeltEnd::Pick);
            edit(&mut t);
            let err = t.validate("s").unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(value), "{err}");
        }
        let t = conveyor(BeltEnd::Pick);
        let belt = t.belt.unwrap();
        let err = belt.validate_reach("s.belt", 0.3).unwrap_err().to_string();
        assert!(err.contains("s.belt") && err.contains("meeting"), "{err}");
        belt.validate_reach("s.belt", 1.0).unwrap();
    }

    #[test]
    fn a_belt_round_trips_and_plain_trajectories_serialize_as_before() {
        let t = conveyor(BeltEnd::Place);
        let json = serde_json::to_string(&t).unwrap();
        assert!(json.contains(r#""moving":"place""#), "{json}");
        assert_eq!(serde_json::from_str::<Trajectory>(&json).unwrap(), t);
        let plain = serde_json::to_string(&traj()).unwrap();
        assert!(!plain.contains("belt"), "{plain}");
    }
}
