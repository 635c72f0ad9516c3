//! Scenarios: start pose, reference trajectory and plant mismatch. The paper's training and
//! testing scenarios, and a seeded Monte Carlo generator of reachable pick-and-place motions.

use crate::arm::ArmParams;
use crate::config::Config;
use crate::effects::Effects;
use crate::error::{check_range, fmt_num, EnvError, Result};
use crate::task::{Split, TaskName};
use crate::trajectory::{Belt, BeltEnd, Trajectory};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// Differences between the real plant and the controller's model (none by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantMismatch {
    /// Payload at the end effector that the controller does not know about (kg).
    pub payload_kg: f64,
    /// Factor on each true link mass relative to the model (1 = exact).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub mass_scale: [f64; 3],
}

impl Default for PlantMismatch {
    fn default() -> Self {
        Self {
            payload_kg: 0.0,
            mass_scale: [1.0; 3],
        }
    }
}

impl PlantMismatch {
    /// The plant's parameters given the controller's model.
    pub fn apply(&self, model: &ArmParams) -> ArmParams {
        let mut p = model.clone();
        for (m, s) in p.masses_kg.iter_mut().zip(self.mass_scale) {
            *m *= s;
        }
        p.with_payload(self.payload_kg)
    }

    /// Checks the fields; errors name them under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.payload_kg"), self.payload_kg, 0.0, 100.0)?;
        for (i, s) in self.mass_scale.iter().enumerate() {
            check_range(&format!("{prefix}.mass_scale[{i}]"), *s, 1e-3, 1e3)?;
        }
        Ok(())
    }

    /// This mismatch followed by `other`: payloads add, mass factors multiply.
    pub fn then(&self, other: &PlantMismatch) -> PlantMismatch {
        PlantMismatch {
            payload_kg: self.payload_kg + other.payload_kg,
            mass_scale: [0, 1, 2].map(|i| self.mass_scale[i] * other.mass_scale[i]),
        }
    }
}

/// One closed-loop task: where the arm starts, what it must track, and the plant it drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Identifier, e.g. `train`, `test`, `mc:17`.
    pub name: String,
    /// Start pose q(0) (rad); the arm starts at rest.
    pub q0_rad: [f64; 3],
    /// Reference trajectory of the end effector.
    pub trajectory: Trajectory,
    /// Plant mismatch.
    #[serde(default)]
    pub plant: PlantMismatch,
    /// A relative accuracy limit (the `paths-accurate` task): Δ_P also applies when the
    /// episode's RMSE exceeds this (m). `None` (the paper's scenarios): absolute limits only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rmse_limit_m: Option<f64>,
    /// Plant and sensor effects ([`crate::effects`]; the tasks `noisy`, `saturated` and
    /// `disturbed` draw them), left out while all off.
    #[serde(default, skip_serializing_if = "Effects::is_off")]
    pub effects: Effects,
}

impl Scenario {
    /// Checks the scenario; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        for (i, q) in self.q0_rad.iter().enumerate() {
            if !q.is_finite() {
                return Err(EnvError::InvalidParameter {
                    name: format!("scenario.q0_rad[{i}]"),
                    value: format!("{q}"),
                    expected: "a finite angle in rad".into(),
                });
            }
        }
        self.trajectory.validate("scenario.trajectory")?;
        self.plant.validate("scenario.plant")?;
        self.effects.validate("scenario.effects")?;
        if let Some(limit) = self.rmse_limit_m {
            check_range("scenario.rmse_limit_m", limit, 0.0, 1e3)?;
        }
        Ok(())
    }

    /// Checks what depends on the arm: a belt's ridden part lies within 95 % of the arm's reach
    /// (a stretched arm is singular). Scenarios without a belt are not checked here.
    pub fn validate_for(&self, arm: &ArmParams) -> Result<()> {
        if let Some(belt) = &self.trajectory.belt {
            belt.validate_reach("scenario.trajectory.belt", 0.95 * arm.reach_m())?;
        }
        Ok(())
    }

    /// End-effector position of the start pose (m).
    pub fn start_end_effector(&self, arm: &ArmParams) -> Vector2<f64> {
        arm.forward_kinematics(&Vector3::from(self.q0_rad))[2]
    }
}

/// Names a scenario: `train`, `test`, `mc:<index>` or an instance of a benchmark task's set,
/// `<task>/<split>:<index>` (e.g. `paths/heldout:17`; [`crate::task`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScenarioId {
    /// The paper's training scenario.
    Train,
    /// The paper's testing scenario.
    Test,
    /// Monte Carlo trajectory number `index` (0-based).
    MonteCarlo(usize),
    /// Instance `index` of a generated task set.
    Instance {
        /// The task (not `paper`, whose instances are `train`, `test` and `mc:<index>`).
        task: TaskName,
        /// Its set.
        split: Split,
        /// 0-based index in the set.
        index: usize,
    },
}

const SCENARIO_FORMS: &str = "`train`, `test`, `mc:<index>` with index in 0..count (default 200), or `<task>/<split>:<index>` (e.g. `paths/heldout:17`; see `gfsclik tasks`)";

impl FromStr for ScenarioId {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self> {
        let unknown = || EnvError::UnknownScenario {
            name: s.to_string(),
            expected: SCENARIO_FORMS.into(),
        };
        match s {
            "train" => Ok(Self::Train),
            "test" => Ok(Self::Test),
            _ => {
                let index = |idx: &str| -> Result<usize> {
                    if idx.is_empty() || !idx.bytes().all(|b| b.is_ascii_digit()) {
                        return Err(unknown());
                    }
                    idx.parse::<usize>().map_err(|_| unknown())
                };
                if let Some(idx) = s.strip_prefix("mc:") {
                    return index(idx).map(Self::MonteCarlo);
                }
                let (set, idx) = s.split_once(':').ok_or_else(unknown)?;
                let (task, split) = set.split_once('/').ok_or_else(unknown)?;
                let task: TaskName = task.parse().map_err(|_| unknown())?;
                let split: Split = split.parse().map_err(|_| unknown())?;
                if task == TaskName::Paper {
                    return Err(EnvError::UnknownScenario {
                        name: s.to_string(),
                        expected:
                            "the `paper` task's instances are `train`, `test` and `mc:<index>`"
                                .into(),
                    });
                }
                Ok(Self::Instance {
                    task,
                    split,
                    index: index(idx)?,
                })
            }
        }
    }
}

impl fmt::Display for ScenarioId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Train => write!(f, "train"),
            Self::Test => write!(f, "test"),
            Self::MonteCarlo(i) => write!(f, "mc:{i}"),
            Self::Instance { task, split, index } => write!(f, "{task}/{split}:{index}"),
        }
    }
}

impl ScenarioId {
    /// Builds the scenario under `cfg` (Monte Carlo indices must be below
    /// `monte_carlo.count`, instance indices within their set: [`crate::task::instance`]).
    pub fn build(&self, cfg: &Config) -> Result<Scenario> {
        match self {
            Self::Train => Ok(training()),
            Self::Test => Ok(testing()),
            Self::MonteCarlo(i) => monte_carlo(&cfg.arm, &cfg.monte_carlo, *i),
            Self::Instance { task, split, index } => {
                crate::task::instance(cfg, *task, *split, *index)
            }
        }
    }
}

/// The paper's training scenario: start pose [0.1311, −0.5174, 1.5273]ᵀ and a near-linear path
/// with slight curvature. The path and its timing are ours (the paper does not publish them),
/// calibrated so that plain CLIK lands near the paper's baseline: docs/REPRODUCTION.md.
pub fn training() -> Scenario {
    Scenario {
        name: "train".into(),
        q0_rad: [0.1311, -0.5174, 1.5273],
        trajectory: Trajectory {
            waypoints_m: vec![[0.665, 0.242], [0.461, 0.333], [0.27, 0.45]],
            duration_s: 6.0,
            belt: None,
        },
        plant: PlantMismatch::default(),
        rmse_limit_m: None,
        effects: Effects::default(),
    }
}

/// The paper's testing scenario: start pose [0.4951, 0.36862, 0.7772]ᵀ and a path with sharper
/// turns (a wave through five waypoints). Path and timing are ours, calibrated against the
/// paper's plain-CLIK baseline.
pub fn testing() -> Scenario {
    Scenario {
        name: "test".into(),
        q0_rad: [0.4951, 0.36862, 0.7772],
        trajectory: Trajectory {
            waypoints_m: vec![
                [0.584, 0.535],
                [0.44, 0.65],
                [0.17, 0.48],
                [-0.12, 0.67],
                [-0.47, 0.4],
                [-0.78, 0.31],
            ],
            duration_s: 6.5,
            belt: None,
        },
        plant: PlantMismatch::default(),
        rmse_limit_m: None,
        effects: Effects::default(),
    }
}

/// The Monte Carlo generator: every trajectory is drawn from its own stream of a ChaCha8 RNG
/// seeded with `seed`, so `mc:i` does not depend on how many others were drawn, nor in what order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonteCarloConfig {
    /// Number of trajectories (paper: 200).
    pub count: usize,
    /// Seed of the generator.
    pub seed: u64,
    /// Pick and place points are drawn at a distance from the base in this range (m).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub radius_m: [f64; 2],
    /// Pick and place points are drawn at a polar angle in this range (rad; 0 = +x axis).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub angle_rad: [f64; 2],
    /// Every point of the path must stay within this distance range from the base (m).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub path_radius_m: [f64; 2],
    /// Minimum pick-to-place distance (m).
    pub min_chord_m: f64,
    /// The two inner waypoints deviate sideways by up to this fraction of the chord.
    pub curvature: f64,
    /// Distance between the start pose's end effector and the pick point, range (m).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub start_offset_m: [f64; 2],
    /// Duration range (s).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub duration_s: [f64; 2],
    /// The start pose keeps at least this margin from every joint limit (rad).
    pub joint_margin_rad: f64,
}

impl Default for MonteCarloConfig {
    fn default() -> Self {
        Self {
            count: 200,
            seed: 2024,
            radius_m: [0.3, 0.8],
            angle_rad: [0.3, PI - 0.3],
            path_radius_m: [0.15, 0.85],
            min_chord_m: 0.2,
            curvature: 0.2,
            start_offset_m: [0.02, 0.12],
            duration_s: [4.0, 6.0],
            joint_margin_rad: 0.2,
        }
    }
}

/// Checks a `[min, max]` range: finite, ordered, within `[lo, hi]`; the error names it.
pub(crate) fn check_interval(name: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<()> {
    if v[0].is_finite() && v[1].is_finite() && lo <= v[0] && v[0] <= v[1] && v[1] <= hi {
        Ok(())
    } else {
        Err(EnvError::InvalidParameter {
            name: name.into(),
            value: format!("[{}, {}]", fmt_num(v[0]), fmt_num(v[1])),
            expected: format!("[min, max] with {lo} ≤ min ≤ max ≤ {hi}"),
        })
    }
}

impl MonteCarloConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        crate::limits::check_count(
            "monte_carlo.count",
            self.count,
            1,
            crate::limits::MAX_MONTE_CARLO,
        )?;
        check_interval("monte_carlo.radius_m", self.radius_m, 0.0, 10.0)?;
        check_interval("monte_carlo.angle_rad", self.angle_rad, -PI, PI)?;
        check_interval("monte_carlo.path_radius_m", self.path_radius_m, 0.0, 10.0)?;
        check_range("monte_carlo.min_chord_m", self.min_chord_m, 0.0, 10.0)?;
        check_range("monte_carlo.curvature", self.curvature, 0.0, 2.0)?;
        check_interval("monte_carlo.start_offset_m", self.start_offset_m, 0.0, 1.0)?;
        check_interval("monte_carlo.duration_s", self.duration_s, 0.1, 100.0)?;
        check_range(
            "monte_carlo.joint_margin_rad",
            self.joint_margin_rad,
            0.0,
            1.0,
        )?;
        // TOML integers are i64: a larger seed could be read from JSON but not written back.
        if self.seed > i64::MAX as u64 {
            return Err(EnvError::InvalidParameter {
                name: "monte_carlo.seed".into(),
                value: self.seed.to_string(),
                expected: format!("an integer in 0..={}", i64::MAX),
            });
        }
        Ok(())
    }

    /// Checks that the sampled points can be reached by `arm`: the outer radii must stay below
    /// 95 % of its reach (a stretched arm is singular).
    pub fn validate_for(&self, arm: &ArmParams) -> Result<()> {
        let limit = 0.95 * arm.reach_m();
        for (name, v) in [
            ("radius_m", self.radius_m),
            ("path_radius_m", self.path_radius_m),
        ] {
            if v[1] > limit {
                return Err(EnvError::InvalidParameter {
                    name: format!("monte_carlo.{name}"),
                    value: format!("{v:?}"),
                    expected: format!(
                        "an outer radius ≤ {limit:.4} m, 95 % of the arm's reach {:.4} m",
                        arm.reach_m()
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Wraps an angle to (−π, π].
fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// Inverse kinematics for end-effector position `p` with absolute end-link angle `phi` and the
/// elbow on side `elbow` (±1); `None` when unreachable.
pub fn inverse_kinematics(
    arm: &ArmParams,
    p: Vector2<f64>,
    phi: f64,
    elbow: f64,
) -> Option<[f64; 3]> {
    let [l1, l2, l3] = arm.link_lengths_m;
    let w = p - Vector2::new(phi.cos(), phi.sin()) * l3;
    let c2 = (w.norm_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0..=1.0).contains(&c2) {
        return None;
    }
    let t2 = elbow.signum() * c2.acos();
    let t1 = w.y.atan2(w.x) - (l2 * t2.sin()).atan2(l1 + l2 * t2.cos());
    let (t1, t2) = (wrap(t1), wrap(t2));
    Some([t1, t2, wrap(phi - t1 - t2)])
}

fn within_margin(arm: &ArmParams, q: &[f64; 3], margin: f64) -> bool {
    (0..3).all(|i| {
        let [lo, hi] = arm.joint_limits_rad[i];
        q[i] >= lo + margin && q[i] <= hi - margin
    })
}

/// Monte Carlo scenario number `index` (0-based, below `cfg.count`): a spline through four waypoints
/// between
/// random pick and place points in the reachable workspace, whose every point stays within
/// `path_radius_m` of the base, and a start pose at rest near the pick point, within the joint
/// limits by `joint_margin_rad`.
pub fn monte_carlo(arm: &ArmParams, cfg: &MonteCarloConfig, index: usize) -> Result<Scenario> {
    if index >= cfg.count {
        return Err(EnvError::UnknownScenario {
            name: format!("mc:{index}"),
            expected: format!("a Monte Carlo index in 0..{}", cfg.count),
        });
    }
    cfg.validate()?;
    cfg.validate_for(arm)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(index as u64);
    draw(
        arm,
        cfg,
        &mut rng,
        format!("mc:{index}"),
        MONTE_CARLO_DRAWS,
        &mut 0,
    )
}

/// Most candidates [`monte_carlo`] draws for one scenario before it gives up.
pub const MONTE_CARLO_DRAWS: usize = 10_000;

/// Draws one scenario of the Monte Carlo family from `rng` (the generator of [`monte_carlo`],
/// whose settings `cfg` must already be valid for `arm`); the task sets of [`crate::task`] draw
/// theirs from their own streams with it. A candidate is refused only on geometric grounds no
/// controller changes (a chord shorter than `min_chord_m`, a path leaving `path_radius_m`, no
/// start pose `joint_margin_rad` inside the joint limits); at most `cap` candidates are drawn,
/// each counted in `drawn`.
pub(crate) fn draw(
    arm: &ArmParams,
    cfg: &MonteCarloConfig,
    rng: &mut ChaCha8Rng,
    name: String,
    cap: usize,
    drawn: &mut usize,
) -> Result<Scenario> {
    let point = |rng: &mut ChaCha8Rng| polar_point(rng, cfg.radius_m, cfg.angle_rad);
    for _attempt in 0..cap {
        *drawn += 1;
        let pick = point(rng);
        let place = point(rng);
        let chord = place - pick;
        if chord.norm() < cfg.min_chord_m {
            continue;
        }
        let normal = Vector2::new(-chord.y, chord.x);
        let c1 = pick + chord / 3.0 + normal * rng.gen_range(-cfg.curvature..=cfg.curvature);
        let c2 =
            pick + chord * (2.0 / 3.0) + normal * rng.gen_range(-cfg.curvature..=cfg.curvature);
        let trajectory = Trajectory {
            waypoints_m: vec![
                [pick.x, pick.y],
                [c1.x, c1.y],
                [c2.x, c2.y],
                [place.x, place.y],
            ],
            duration_s: rng.gen_range(cfg.duration_s[0]..=cfg.duration_s[1]),
            belt: None,
        };
        let reachable = (0..=64).all(|k| {
            let r = trajectory.path(k as f64 / 64.0)[0].norm();
            r >= cfg.path_radius_m[0] && r <= cfg.path_radius_m[1]
        });
        if !reachable {
            continue;
        }
        if let Some(q0) = start_pose(arm, cfg, rng, pick) {
            return Ok(Scenario {
                name,
                q0_rad: q0,
                trajectory,
                plant: PlantMismatch::default(),
                rmse_limit_m: None,
                effects: Effects::default(),
            });
        }
    }
    Err(EnvError::InvalidParameter {
        name: "monte_carlo".into(),
        value: format!("{cfg:?}"),
        expected: format!(
            "settings under which reachable trajectories exist (none found in {cap} draws for `{name}`)"
        ),
    })
}

/// A start pose at rest near `point` (the Monte Carlo family's): its end effector at a distance
/// drawn in `start_offset_m` from `point` in a random direction and, among 64 random end-link
/// angles and elbow sides, the pose closest to the centres of the joint ranges (the secondary
/// task's measure, eq. 14), as an operator would start the arm: far from its limits. `None`
/// when no draw keeps `joint_margin_rad` from every limit.
fn start_pose(
    arm: &ArmParams,
    cfg: &MonteCarloConfig,
    rng: &mut ChaCha8Rng,
    point: Vector2<f64>,
) -> Option<[f64; 3]> {
    let offset_len = rng.gen_range(cfg.start_offset_m[0]..=cfg.start_offset_m[1]);
    let offset_dir = rng.gen_range(-PI..PI);
    let start = point + Vector2::new(offset_dir.cos(), offset_dir.sin()) * offset_len;
    let centres = arm.joint_centres();
    let ranges = arm.joint_ranges();
    let cost = |q: &[f64; 3]| -> f64 {
        (0..3)
            .map(|i| ((q[i] - centres[i]) / ranges[i]).powi(2))
            .sum()
    };
    let mut best: Option<[f64; 3]> = None;
    for _ in 0..64 {
        let phi = rng.gen_range(-PI..PI);
        let elbow = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        if let Some(q0) = inverse_kinematics(arm, start, phi, elbow) {
            if within_margin(arm, &q0, cfg.joint_margin_rad)
                && best.is_none_or(|b| cost(&q0) < cost(&b))
            {
                best = Some(q0);
            }
        }
    }
    best
}

/// A point at a distance drawn in `radius_m` from the base and a polar angle drawn in
/// `angle_rad` (the Monte Carlo family's pick and place points).
fn polar_point(rng: &mut ChaCha8Rng, radius_m: [f64; 2], angle_rad: [f64; 2]) -> Vector2<f64> {
    let r = rng.gen_range(radius_m[0]..=radius_m[1]);
    let a = rng.gen_range(angle_rad[0]..=angle_rad[1]);
    Vector2::new(r * f64::cos(a), r * f64::sin(a))
}

/// Draws one conveyor scenario from `rng` (the `conveyor` task's family; `cfg` and `belt` must
/// be valid for `arm`). The end that moves is `place` with probability `belt.place_fraction`;
/// the meeting point is drawn in `belt.meet_radius_m` × `belt.meet_angle_rad`, the belt's
/// direction uniformly, its speed, the meeting time, the dwell, the duration and the object's
/// mass uniformly in their ranges, and the belt's position at t = 0 follows,
/// b₀ = b(t_m) − v·d·t_m. The two fixed points (where the arm waits and where it places, or
/// where it picks and where it comes to rest) are Monte Carlo pick and place points at least
/// `min_chord_m` from the belt points they join; the whole reference must stay within
/// `path_radius_m` of the base, and the start pose is the Monte Carlo one, near the first
/// point. Candidates are refused on geometric grounds only, as [`draw`]'s, at most `cap`, each
/// counted in `drawn`.
pub(crate) fn draw_conveyor(
    arm: &ArmParams,
    cfg: &MonteCarloConfig,
    belt: &crate::task::ConveyorTask,
    rng: &mut ChaCha8Rng,
    name: String,
    cap: usize,
    drawn: &mut usize,
) -> Result<Scenario> {
    let range = |rng: &mut ChaCha8Rng, r: [f64; 2]| rng.gen_range(r[0]..=r[1]);
    for _attempt in 0..cap {
        *drawn += 1;
        let moving = if rng.gen_bool(belt.place_fraction) {
            BeltEnd::Place
        } else {
            BeltEnd::Pick
        };
        let meet = polar_point(rng, belt.meet_radius_m, belt.meet_angle_rad);
        let direction_rad = rng.gen_range(-PI..PI);
        let speed_mps = range(rng, belt.speed_mps);
        let meet_s = range(rng, belt.meet_s);
        let dwell_s = range(rng, belt.dwell_s);
        let duration_s = range(rng, belt.duration_s);
        let object_kg = range(rng, belt.object_kg);
        let first = polar_point(rng, cfg.radius_m, cfg.angle_rad);
        let last = polar_point(rng, cfg.radius_m, cfg.angle_rad);
        let velocity = Vector2::new(direction_rad.cos(), direction_rad.sin()) * speed_mps;
        let leave = meet + velocity * dwell_s;
        if (first - meet).norm() < cfg.min_chord_m || (last - leave).norm() < cfg.min_chord_m {
            continue;
        }
        let b0 = meet - velocity * meet_s;
        let trajectory = Trajectory {
            waypoints_m: vec![[first.x, first.y], [last.x, last.y]],
            duration_s,
            belt: Some(Belt {
                moving,
                start_m: [b0.x, b0.y],
                direction_rad,
                speed_mps,
                meet_s,
                dwell_s,
                object_kg,
            }),
        };
        let reachable = (0..=128).all(|k| {
            let r = trajectory.sample(duration_s * k as f64 / 128.0).x.norm();
            r >= cfg.path_radius_m[0] && r <= cfg.path_radius_m[1]
        });
        if !reachable {
            continue;
        }
        if let Some(q0) = start_pose(arm, cfg, rng, first) {
            let scenario = Scenario {
                name,
                q0_rad: q0,
                trajectory,
                plant: PlantMismatch::default(),
                rmse_limit_m: None,
                effects: Effects::default(),
            };
            scenario.validate()?;
            return Ok(scenario);
        }
    }
    let pair = |r: [f64; 2]| format!("[{}, {}]", fmt_num(r[0]), fmt_num(r[1]));
    Err(EnvError::InvalidParameter {
        name: "tasks.conveyor".into(),
        value: format!(
            "speed_mps = {}, meet_radius_m = {}, meet_angle_rad = {}, meet_s = {}, dwell_s = {}, duration_s = {}",
            pair(belt.speed_mps),
            pair(belt.meet_radius_m),
            pair(belt.meet_angle_rad),
            pair(belt.meet_s),
            pair(belt.dwell_s),
            pair(belt.duration_s)
        ),
        expected: format!(
            "settings under which a conveyor motion stays within `monte_carlo.path_radius_m` = {} of the base (none in {cap} draws, `tasks.max_attempts`): a faster belt, a longer ride or a longer motion carries the reference further out (lower `speed_mps`, `dwell_s` or `duration_s`)",
            pair(cfg.path_radius_m)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_ids_parse_and_print() {
        for s in [
            "train",
            "test",
            "mc:0",
            "mc:199",
            "paths/train:3",
            "payload/heldout:200",
        ] {
            assert_eq!(s.parse::<ScenarioId>().unwrap().to_string(), s);
        }
        for bad in [
            "",
            "training",
            "mc:",
            "mc:-1",
            "mc:+5",
            "mc: 5",
            "mc:x",
            "MC:1",
            "paths:1",
            "paths/test:1",
            "path/train:1",
            "paths/train:",
            "paths/train:-1",
        ] {
            let err = bad.parse::<ScenarioId>().unwrap_err().to_string();
            assert!(
                err.contains(&format!("`{bad}`")) && err.contains("mc:<index>"),
                "{err}"
            );
        }
    }

    #[test]
    fn monte_carlo_refuses_radii_the_arm_cannot_reach() {
        let arm = ArmParams {
            link_lengths_m: [0.2; 3],
            ..ArmParams::default()
        };
        let err = monte_carlo(&arm, &MonteCarloConfig::default(), 0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("monte_carlo.radius_m") && err.contains("0.5700"),
            "{err}"
        );
        let cfg = MonteCarloConfig {
            radius_m: [0.2, 0.5],
            path_radius_m: [0.1, 0.55],
            ..MonteCarloConfig::default()
        };
        let s = monte_carlo(&arm, &cfg, 0).unwrap();
        for k in 0..=100 {
            assert!(s.trajectory.path(k as f64 / 100.0)[0].norm() <= 0.55);
        }
    }

    #[test]
    fn monte_carlo_index_out_of_range_is_an_error() {
        let cfg = MonteCarloConfig::default();
        let err = monte_carlo(&ArmParams::default(), &cfg, 200)
            .unwrap_err()
            .to_string();
        assert!(err.contains("mc:200") && err.contains("0..200"), "{err}");
    }

    #[test]
    fn monte_carlo_is_deterministic_and_reachable() {
        let arm = ArmParams::default();
        let cfg = MonteCarloConfig::default();
        for i in 0..cfg.count {
            let a = monte_carlo(&arm, &cfg, i).unwrap();
            let b = monte_carlo(&arm, &cfg, i).unwrap();
            assert_eq!(a, b);
            assert!(within_margin(&arm, &a.q0_rad, cfg.joint_margin_rad));
            for k in 0..=200 {
                let r = a.trajectory.path(k as f64 / 200.0)[0].norm();
                assert!((0.15..=0.85).contains(&r), "mc:{i} leaves the workspace");
            }
            let d = (a.start_end_effector(&arm) - a.trajectory.start()).norm();
            assert!(d <= cfg.start_offset_m[1] + 1e-9);
        }
        let other = MonteCarloConfig {
            seed: 7,
            ..cfg.clone()
        };
        assert_ne!(
            monte_carlo(&arm, &cfg, 3).unwrap(),
            monte_carlo(&arm, &other, 3).unwrap()
        );
    }

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics() {
        let arm = ArmParams::default();
        let p = Vector2::new(0.4, 0.5);
        for phi in [-2.0, -0.5, 0.3, 1.2, 2.8] {
            for elbow in [-1.0, 1.0] {
                if let Some(q) = inverse_kinematics(&arm, p, phi, elbow) {
                    let x = arm.forward_kinematics(&Vector3::from(q))[2];
                    assert!((x - p).norm() < 1e-12);
                }
            }
        }
    }
}
