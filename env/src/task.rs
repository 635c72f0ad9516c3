//! Benchmark tasks: a training set of scenario instances, a held-out set, and the fitness over a
//! set — the mean over its instances of each episode's J (eq. 15), so one evaluation of a genome
//! on an N-instance set costs N closed-loop episodes.
//!
//! | task             | training set                       | held-out set                      |
//! |------------------|------------------------------------|-----------------------------------|
//! | `paper`          | `train`                            | `test` + `mc:0` … `mc:{count−1}`   |
//! | `paths`          | N trajectories (default 16)        | 200 other trajectories + `test`   |
//! | `paths-accurate` | as `paths`, Δ_P also when RMSE > rmse_ratio × plain CLIK's RMSE    ||
//! | `payload`        | as `paths`, each with an unknown payload and link-mass errors      ||
//! | `conveyor`       | N conveyor motions (default 16)    | 200 others (no `test`: it is static) |
//! | `noisy`          | N paths with sensor noise, encoder quantization, friction | 200 others; `heldout-ood`: 200 outside the ranges |
//! | `saturated`      | N paths with torque limits, payload, mass errors | 200 others; `heldout-ood`: 200 outside the ranges |
//! | `disturbed`      | N paths with an impulse, a step force and a control delay | 200 others; `heldout-ood`: 200 outside the ranges |
//!
//! The last three draw per instance the effects of [`crate::effects`] from stated ranges
//! ([`NoisyRanges`], [`SaturatedRanges`], [`DisturbedRanges`]); their held-out sets have no
//! `test` (its path carries no drawn effects), and each has a third set, `heldout-ood`
//! (`<task>/heldout-ood:<i>`), of the same size, drawn from the `ood` ranges outside the
//! training ranges: `heldout` measures interpolation, `heldout-ood` extrapolation. Their
//! instances are drawn by the same rule as every generated set (below).
//!
//! A `conveyor` instance meets a point moving on a straight belt with matched position and
//! velocity ([`crate::trajectory::Belt`]): the object is picked from the belt and placed at a
//! fixed point, or (the mirror case) picked at a fixed point and put on the belt; the plant
//! carries the object's mass between pick and place, the controller's model never does
//! ([`ConveyorTask`], [`crate::scenario`]'s conveyor generator).
//!
//! The generated sets (every task but `paper`) draw their trajectories from the Monte Carlo
//! family ([`crate::scenario::MonteCarloConfig`]) with their own ChaCha8 streams: instance i of
//! set c is stream `c·2³² + i` of a generator seeded with [`TasksConfig::seed`], and every
//! (task, split) has its own c ≥ 1, so no two sets share a stream, and the Monte Carlo
//! trajectories (seed `monte_carlo.seed`, streams below 2³²) are never drawn again. An instance
//! does not depend on how many others are drawn, nor in what order, nor on the thread count.
//!
//! No generated set depends on a controller: a candidate is refused only on geometric grounds
//! that no gain schedule can change — its path leaves the workspace annulus
//! (`monte_carlo.path_radius_m`), its chord is shorter than `min_chord_m`, or no start pose keeps
//! `joint_margin_rad` from every joint limit — and the next candidate of the same stream is
//! drawn, up to [`TasksConfig::max_attempts`] per instance ([`GENERATION_RULE`]).
//! [`TaskSet::attempts`] counts the candidates, so the refusal rate is measured (`gfsclik
//! tasks`), not assumed. Plain CLIK's own violations on the instances count like any
//! controller's. (Until [`GENERATION_RULE`] `geometric/1`, `paths`, `paths-accurate`, `payload`
//! and `conveyor` also refused an instance on which plain CLIK broke a limit: the sets then
//! favoured the baseline, and changed with its gains.)

use crate::config::Config;
use crate::control::{ConstantScheduler, FuzzyScheduler};
use crate::effects::{Effects, Push};
use crate::episode::{self, EpisodeResult, EpisodeSummary, PreparedScenario};
use crate::error::{check_range, fmt_gib, fmt_num, EnvError, Result};
use crate::genome::Genome;
use crate::limits::check_count;
use crate::scenario::{self, PlantMismatch, Scenario, ScenarioId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};

/// Most instances a generated set may have (each costs one plain-CLIK episode to generate and
/// one episode per evaluation; 10⁴ keeps a set's prepared references under ~2 GB).
pub const MAX_SET_INSTANCES: usize = 10_000;
/// Most candidates drawn per instance before the generator gives up.
pub const MAX_ATTEMPTS: usize = 10_000;
/// Most bytes the sampled references of one set's instances may take (4 GiB), estimated from
/// the control step, the longest episode the settings allow and the instance count before the
/// set is built ([`check_set_bytes`]): every instance keeps its reference, one
/// [`RefPoint`](crate::trajectory::RefPoint) (48 bytes) per control step, for as long as the
/// set lives. `simulation.dt_s = 1e-5` with 100 s trajectories made one instance ≈ 480 MB and
/// the held-out set of `paths` ≈ 96 GB: an abort on allocation instead of an error.
pub const MAX_SET_BYTES: u64 = 4 << 30;

/// The benchmark tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TaskName {
    /// The paper's protocol: train on `train`; held-out = `test` and the Monte Carlo trajectories.
    Paper,
    /// Generated trajectories: a training set and a disjoint held-out set.
    Paths,
    /// As [`TaskName::Paths`], with a relative accuracy limit per instance.
    PathsAccurate,
    /// As [`TaskName::Paths`], with a payload and link-mass errors the controller does not know.
    Payload,
    /// Conveyor pick-and-place: the pick (or the place) point rides a belt.
    Conveyor,
    /// As [`TaskName::Paths`], with sensor noise, encoder quantization and friction.
    Noisy,
    /// As [`TaskName::Paths`], with torque limits, an unknown payload and link-mass errors.
    Saturated,
    /// As [`TaskName::Paths`], with pushes on the end effector and a control delay.
    Disturbed,
}

impl TaskName {
    /// Every task, in the order they are listed.
    pub const ALL: [TaskName; 8] = [
        TaskName::Paper,
        TaskName::Paths,
        TaskName::PathsAccurate,
        TaskName::Payload,
        TaskName::Conveyor,
        TaskName::Noisy,
        TaskName::Saturated,
        TaskName::Disturbed,
    ];

    /// Whether the task has a `heldout-ood` set (drawn outside its training ranges): the tasks
    /// with plant and sensor effects.
    pub fn has_ood(self) -> bool {
        matches!(self, Self::Noisy | Self::Saturated | Self::Disturbed)
    }

    /// The splits of the task: `train`, `heldout` and, for [`has_ood`](Self::has_ood),
    /// `heldout-ood`.
    pub fn splits(self) -> &'static [Split] {
        if self.has_ood() {
            &[Split::Train, Split::Heldout, Split::HeldoutOod]
        } else {
            &[Split::Train, Split::Heldout]
        }
    }

    /// The task's name as written in configs and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Paths => "paths",
            Self::PathsAccurate => "paths-accurate",
            Self::Payload => "payload",
            Self::Conveyor => "conveyor",
            Self::Noisy => "noisy",
            Self::Saturated => "saturated",
            Self::Disturbed => "disturbed",
        }
    }

    /// One line on what the task measures.
    pub fn description(self) -> &'static str {
        match self {
            Self::Paper => "the paper's protocol: train on `train`, held out: `test` and the Monte Carlo trajectories",
            Self::Paths => "generated trajectories: train on N of them, held out: 200 others and `test`",
            Self::PathsAccurate => "as `paths`, but Δ_P also applies when an episode's RMSE exceeds rmse_ratio × plain CLIK's on the same instance",
            Self::Payload => "as `paths`, each instance with an unknown payload and link-mass errors in the plant (the controller keeps the nominal model)",
            Self::Conveyor => "conveyor pick-and-place: the reference meets a point moving on a belt with matched velocity (picked from the belt, or the mirror case, placed on it); the plant carries the object between pick and place, the model does not",
            Self::Noisy => "as `paths`, with Gaussian noise on the measured angles, encoder quantization (speeds by finite differences) and viscous and Coulomb friction in the plant; held out also outside the training ranges (`heldout-ood`)",
            Self::Saturated => "as `paths`, with per-joint torque limits at the drives, an unknown payload and link-mass errors; held out also outside the training ranges (`heldout-ood`)",
            Self::Disturbed => "as `paths`, with an impulse and a step force on the end effector and a control delay of a few steps; held out also outside the training ranges (`heldout-ood`)",
        }
    }

    /// The stream code of a generated set (distinct for every task and split, ≥ 1; the
    /// `heldout-ood` sets' are 100 + the task's number).
    fn stream_code(self, split: Split) -> u64 {
        let base = match self {
            Self::Paper => 0,
            Self::Paths => 1,
            Self::PathsAccurate => 2,
            Self::Payload => 3,
            Self::Conveyor => 4,
            Self::Noisy => 5,
            Self::Saturated => 6,
            Self::Disturbed => 7,
        };
        match split {
            Split::HeldoutOod => 100 + base,
            _ => 2 * base + u64::from(split == Split::Heldout) - 1,
        }
    }
}

const TASK_FORMS: &str = "`paper`, `paths`, `paths-accurate`, `payload`, `conveyor`, `noisy`, `saturated` or `disturbed`";

impl FromStr for TaskName {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.as_str() == s)
            .ok_or_else(|| EnvError::InvalidParameter {
                name: "task".into(),
                value: format!("`{s}`"),
                expected: TASK_FORMS.into(),
            })
    }
}

impl fmt::Display for TaskName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for TaskName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for TaskName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The two sets of a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// What an optimizer trains on.
    Train,
    /// What its solution is scored on.
    Heldout,
    /// A second held-out set drawn outside the training ranges (extrapolation; the tasks with
    /// effects only: [`TaskName::has_ood`]).
    #[serde(rename = "heldout-ood")]
    HeldoutOod,
}

impl Split {
    /// `train` or `heldout`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Heldout => "heldout",
            Self::HeldoutOod => "heldout-ood",
        }
    }
}

impl FromStr for Split {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "train" => Ok(Self::Train),
            "heldout" => Ok(Self::Heldout),
            "heldout-ood" => Ok(Self::HeldoutOod),
            _ => Err(EnvError::InvalidParameter {
                name: "split".into(),
                value: format!("`{s}`"),
                expected: "`train`, `heldout` or `heldout-ood`".into(),
            }),
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sizes of a generated task's two sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SetSizes {
    /// Instances in the training set (default 16).
    pub train_count: usize,
    /// Generated instances in the held-out set (default 200; the paper's `test` is added).
    pub heldout_count: usize,
}

impl Default for SetSizes {
    fn default() -> Self {
        Self {
            train_count: 16,
            heldout_count: 200,
        }
    }
}

impl SetSizes {
    fn validate(&self, prefix: &str) -> Result<()> {
        for (key, n) in [
            ("train_count", self.train_count),
            ("heldout_count", self.heldout_count),
        ] {
            check_count(&format!("tasks.{prefix}.{key}"), n, 1, MAX_SET_INSTANCES)?;
        }
        Ok(())
    }
}

/// The `paths` task.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathsTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
}

/// The `paths-accurate` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccurateTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// Δ_P applies when an episode's RMSE exceeds this × plain CLIK's RMSE on the instance
    /// (default 1.0: at least as accurate as plain CLIK).
    pub rmse_ratio: f64,
}

impl Default for AccurateTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            rmse_ratio: 1.0,
        }
    }
}

/// The `payload` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PayloadTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// Range of the unknown end-effector payload, drawn uniformly per instance (kg; default
    /// [0, 0.5]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub payload_kg: [f64; 2],
    /// Each true link mass is the model's × a factor drawn uniformly in [1 − e, 1 + e]
    /// (default e = 0.1: ±10 %).
    pub mass_error: f64,
}

impl Default for PayloadTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            payload_kg: [0.0, 0.5],
            mass_error: 0.1,
        }
    }
}

/// Shortest approach before the meeting and shortest departure after the dwell that the
/// `conveyor` task's ranges must allow (s).
pub const MIN_CONVEYOR_SEGMENT_S: f64 = 0.5;

/// The `conveyor` task: every instance meets a point moving on a straight belt (see
/// [`crate::trajectory::Belt`]). Every range is drawn uniformly per instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConveyorTask {
    /// Set sizes (the held-out set has no `test`: it is a static path).
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// Belt speed v (m/s; default [0.05, 0.25]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub speed_mps: [f64; 2],
    /// Distance of the meeting point from the base (m; default [0.35, 0.75]); the outer radius
    /// must stay within 95 % of the arm's reach.
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub meet_radius_m: [f64; 2],
    /// Polar angle of the meeting point (rad; default [0.3, π − 0.3]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub meet_angle_rad: [f64; 2],
    /// Meeting time t_m (s; default [1.5, 2.5]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub meet_s: [f64; 2],
    /// Time riding with the belt after the meeting (s; default [0.2, 0.5]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub dwell_s: [f64; 2],
    /// Duration T of the motion (s; default [4.5, 6]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub duration_s: [f64; 2],
    /// Probability that an instance is the mirror case, a moving place point (default 0.5).
    pub place_fraction: f64,
    /// Mass of the object the plant carries between pick and place (kg; default [0, 0.3]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub object_kg: [f64; 2],
}

impl Default for ConveyorTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            speed_mps: [0.05, 0.25],
            meet_radius_m: [0.35, 0.75],
            meet_angle_rad: [0.3, std::f64::consts::PI - 0.3],
            meet_s: [1.5, 2.5],
            dwell_s: [0.2, 0.5],
            duration_s: [4.5, 6.0],
            place_fraction: 0.5,
            object_kg: [0.0, 0.3],
        }
    }
}

impl ConveyorTask {
    /// Whether every field has its default (then the config serializes without the section,
    /// so the configs, run keys and task hashes of the other tasks are those of before the
    /// task existed).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        use crate::scenario::check_interval;
        use crate::trajectory::MAX_BELT_SPEED_MPS;
        self.sizes.validate("conveyor")?;
        let pi = std::f64::consts::PI;
        check_interval(
            "tasks.conveyor.speed_mps",
            self.speed_mps,
            0.0,
            MAX_BELT_SPEED_MPS,
        )?;
        check_interval(
            "tasks.conveyor.meet_radius_m",
            self.meet_radius_m,
            0.0,
            10.0,
        )?;
        check_interval(
            "tasks.conveyor.meet_angle_rad",
            self.meet_angle_rad,
            -pi,
            pi,
        )?;
        check_interval(
            "tasks.conveyor.meet_s",
            self.meet_s,
            MIN_CONVEYOR_SEGMENT_S,
            100.0,
        )?;
        check_interval("tasks.conveyor.dwell_s", self.dwell_s, 0.0, 100.0)?;
        check_interval("tasks.conveyor.duration_s", self.duration_s, 0.1, 1000.0)?;
        let latest = self.duration_s[0] - self.dwell_s[1] - MIN_CONVEYOR_SEGMENT_S;
        if self.meet_s[1] > latest {
            return Err(EnvError::InvalidParameter {
                name: "tasks.conveyor.meet_s".into(),
                value: format!("[{}, {}]", fmt_num(self.meet_s[0]), fmt_num(self.meet_s[1])),
                expected: format!(
                    "meeting times that end by {} s: the shortest duration ({} s) less the \
                     longest dwell ({} s) and a {MIN_CONVEYOR_SEGMENT_S} s departure",
                    fmt_num(latest),
                    fmt_num(self.duration_s[0]),
                    fmt_num(self.dwell_s[1])
                ),
            });
        }
        check_range(
            "tasks.conveyor.place_fraction",
            self.place_fraction,
            0.0,
            1.0,
        )?;
        check_interval("tasks.conveyor.object_kg", self.object_kg, 0.0, 100.0)?;
        Ok(())
    }

    /// Checks the meeting points against the Monte Carlo family the fixed points come from:
    /// a whole reference stays within `monte_carlo.path_radius_m` of the base, so the meeting
    /// radii must lie in that range too (a radius of 0 could never be drawn).
    pub fn validate_with(&self, mc: &crate::scenario::MonteCarloConfig) -> Result<()> {
        let [lo, hi] = mc.path_radius_m;
        if self.meet_radius_m[0] < lo || self.meet_radius_m[1] > hi {
            return Err(EnvError::InvalidParameter {
                name: "tasks.conveyor.meet_radius_m".into(),
                value: format!(
                    "[{}, {}]",
                    fmt_num(self.meet_radius_m[0]),
                    fmt_num(self.meet_radius_m[1])
                ),
                expected: format!(
                    "radii within `monte_carlo.path_radius_m` = [{}, {}] (every reference stays in that ring around the base)",
                    fmt_num(lo),
                    fmt_num(hi)
                ),
            });
        }
        Ok(())
    }

    /// Checks that the meeting points can be reached by `arm`: the outer radius must stay
    /// below 95 % of its reach (a stretched arm is singular).
    pub fn validate_for(&self, arm: &crate::arm::ArmParams) -> Result<()> {
        let limit = 0.95 * arm.reach_m();
        if self.meet_radius_m[1] > limit {
            return Err(EnvError::InvalidParameter {
                name: "tasks.conveyor.meet_radius_m".into(),
                value: format!(
                    "[{}, {}]",
                    fmt_num(self.meet_radius_m[0]),
                    fmt_num(self.meet_radius_m[1])
                ),
                expected: format!(
                    "an outer radius ≤ {limit:.4} m, 95 % of the arm's reach {:.4} m",
                    arm.reach_m()
                ),
            });
        }
        Ok(())
    }
}

/// A range `[min, max]` of integers (inclusive), drawn uniformly.
fn check_int_interval(name: &str, v: [u32; 2], lo: u32, hi: u32) -> Result<()> {
    if lo <= v[0] && v[0] <= v[1] && v[1] <= hi {
        Ok(())
    } else {
        Err(EnvError::InvalidParameter {
            name: name.into(),
            value: format!("[{}, {}]", v[0], v[1]),
            expected: format!("[min, max] with {lo} ≤ min ≤ max ≤ {hi}"),
        })
    }
}

fn draw_in(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    rng.gen_range(r[0]..=r[1])
}

/// The ranges the `noisy` task draws per instance (every value uniformly and independently,
/// per joint where it is per joint; every value absolute, i.e. additive to a noise-free,
/// frictionless arm).
///
/// Physical references: the sensor is a joint-side absolute encoder of 2^bits counts/rev with
/// velocity by finite differences (17–20 bits: the RLS/Renishaw AksIM-2 family of robot-joint
/// encoders; 14 bits: a magnetic encoder such as the ams AS5047P); the noise on q is of the
/// order of one count of such an encoder (4.8·10⁻⁵ rad at 17 bits). Friction is that of small
/// geared servos of the arm's size (the Dynamixel X class of the ROBOTIS OpenManipulator-X, whose
/// links and masses are close to this arm's): Coulomb and viscous terms of a few hundredths of
/// N·m and N·m·s/rad, about 1 % of the 4.1 N·m stall torque of an XM430-W350.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoisyRanges {
    /// σ of the Gaussian noise on each measured angle (rad).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub q_noise_rad: [f64; 2],
    /// Encoder resolution in bits per revolution (an integer, drawn uniformly).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub encoder_bits: [u32; 2],
    /// Viscous friction per joint (N·m·s/rad).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub viscous_nms: [f64; 2],
    /// Coulomb friction per joint (N·m; smooth, tanh with v_s = 0.01 rad/s).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub coulomb_nm: [f64; 2],
}

impl NoisyRanges {
    fn validate(&self, prefix: &str) -> Result<()> {
        use crate::effects as fx;
        use crate::scenario::check_interval;
        check_interval(
            &format!("{prefix}.q_noise_rad"),
            self.q_noise_rad,
            0.0,
            fx::MAX_Q_NOISE_RAD,
        )?;
        check_int_interval(
            &format!("{prefix}.encoder_bits"),
            self.encoder_bits,
            fx::ENCODER_BITS.0,
            fx::ENCODER_BITS.1,
        )?;
        check_interval(
            &format!("{prefix}.viscous_nms"),
            self.viscous_nms,
            0.0,
            fx::MAX_FRICTION,
        )?;
        check_interval(
            &format!("{prefix}.coulomb_nm"),
            self.coulomb_nm,
            0.0,
            fx::MAX_FRICTION,
        )
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> Effects {
        let q_noise_rad = draw_in(rng, self.q_noise_rad);
        let encoder_bits = Some(rng.gen_range(self.encoder_bits[0]..=self.encoder_bits[1]));
        let viscous_nms = [0; 3].map(|_| draw_in(rng, self.viscous_nms));
        let coulomb_nm = [0; 3].map(|_| draw_in(rng, self.coulomb_nm));
        Effects {
            q_noise_rad,
            encoder_bits,
            viscous_nms,
            coulomb_nm,
            noise_seed: rng.gen_range(0..=i64::MAX as u64),
            ..Effects::default()
        }
    }
}

/// The `noisy` task: generated paths (the `paths` family) with sensor noise, encoder
/// quantization (speeds by finite differences) and friction in the plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoisyTask {
    /// Set sizes (`heldout_count` is also the size of `heldout-ood`).
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// The ranges of the training and held-out sets.
    pub ranges: NoisyRanges,
    /// The ranges of the `heldout-ood` set (outside `ranges`: more noise, coarser encoders,
    /// more friction).
    pub ood: NoisyRanges,
}

impl Default for NoisyTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            ranges: NoisyRanges {
                q_noise_rad: [0.0, 5e-5],
                encoder_bits: [16, 20],
                viscous_nms: [0.0, 0.05],
                coulomb_nm: [0.0, 0.05],
            },
            ood: NoisyRanges {
                q_noise_rad: [7.5e-5, 1.5e-4],
                encoder_bits: [13, 14],
                viscous_nms: [0.075, 0.15],
                coulomb_nm: [0.075, 0.15],
            },
        }
    }
}

/// The ranges the `saturated` task draws per instance. The payload is additive (kg at the end
/// effector, as `payload`), the link-mass errors and the torque limits multiplicative: each true
/// link mass is the model's × a factor in [1 − e, 1 + e], and each joint's limit is τ_max,i =
/// s_i · G_i, s_i drawn in `limit_factor`, where G_i is the largest static gravity torque
/// joint i meets with the true plant (its drawn masses and payload), the arm stretched
/// horizontally: G_i = g Σ_{j ≥ i} m_j · (distance from joint i to mass j). At the default
/// arm G = (4.41, 2.21, 0.74) N·m without payload, so τ_max,1 ranges over 6.6–26 N·m, the class
/// of the Dynamixel XM430-W350 (4.1 N·m stall) to XM540-W270 (10.6 N·m stall) servos of
/// arms of this size; sizing an actuator at 1.5–3× its worst static load is the usual margin,
/// and the `heldout-ood` factors (1.1–1.4) are an under-sized arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SaturatedRanges {
    /// τ_max,i / G_i, drawn per joint.
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub limit_factor: [f64; 2],
    /// Unknown payload (kg).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub payload_kg: [f64; 2],
    /// Link-mass error e (each factor in [1 − e, 1 + e]).
    pub mass_error: f64,
}

impl SaturatedRanges {
    fn validate(&self, prefix: &str) -> Result<()> {
        use crate::scenario::check_interval;
        check_interval(
            &format!("{prefix}.limit_factor"),
            self.limit_factor,
            0.1,
            100.0,
        )?;
        check_interval(&format!("{prefix}.payload_kg"), self.payload_kg, 0.0, 100.0)?;
        check_range(&format!("{prefix}.mass_error"), self.mass_error, 0.0, 0.9)?;
        Ok(())
    }

    fn draw(&self, arm: &crate::arm::ArmParams, rng: &mut ChaCha8Rng) -> (PlantMismatch, Effects) {
        let e = self.mass_error;
        let plant = PlantMismatch {
            payload_kg: draw_in(rng, self.payload_kg),
            mass_scale: [0; 3].map(|_| rng.gen_range(1.0 - e..=1.0 + e)),
        };
        let g = static_gravity_torques(&plant.apply(arm));
        let limits = g.map(|gi| gi * draw_in(rng, self.limit_factor));
        let effects = Effects {
            torque_limit_nm: Some(limits),
            ..Effects::default()
        };
        (plant, effects)
    }
}

/// The largest static gravity torque of each joint of `arm`, stretched horizontally (N·m).
pub fn static_gravity_torques(arm: &crate::arm::ArmParams) -> [f64; 3] {
    let l = arm.link_lengths_m;
    let m = arm.masses_kg;
    [0, 1, 2].map(|i| {
        (i..3)
            .map(|j| m[j] * l[i..=j].iter().sum::<f64>())
            .sum::<f64>()
            * arm.gravity_mps2
    })
}

/// The `saturated` task: generated paths with per-joint torque limits, an unknown payload and
/// link-mass errors ([`SaturatedRanges`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SaturatedTask {
    /// Set sizes (`heldout_count` is also the size of `heldout-ood`).
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// The ranges of the training and held-out sets.
    pub ranges: SaturatedRanges,
    /// The ranges of the `heldout-ood` set (tighter limits, heavier payloads).
    pub ood: SaturatedRanges,
}

impl Default for SaturatedTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            ranges: SaturatedRanges {
                limit_factor: [1.5, 3.0],
                payload_kg: [0.0, 0.5],
                mass_error: 0.1,
            },
            ood: SaturatedRanges {
                limit_factor: [1.1, 1.4],
                payload_kg: [0.5, 0.75],
                mass_error: 0.15,
            },
        }
    }
}

/// The ranges the `disturbed` task draws per instance: one impulse and one step on the end
/// effector, each at a start time uniform in [0.5 s, T − 0.5 s] and a direction uniform in the
/// plane, with sizes (N) and the impulse's duration (s) uniform in their ranges (the step lasts
/// to the end of the episode), and a control delay of an integer number of control steps.
///
/// Physical references: the impulses (2–10 N over 20–100 ms) are a light touch or a bump —
/// far below the ISO/TS 15066 quasi-static contact limits for a hand (140 N) —, the steps
/// (0.5–2 N, up to the weight of a 0.2 kg object) an unmodelled constant load such as a
/// cable's drag or a contact; 1–3 ms of delay at a 1 kHz loop is the bus cycle plus the
/// computation of a servo network (one to three 1 kHz cycles of EtherCAT or Dynamixel
/// Protocol 2.0 round trips).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbedRanges {
    /// Size of the impulse (N).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub impulse_n: [f64; 2],
    /// Duration of the impulse (s).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub impulse_s: [f64; 2],
    /// Size of the step (N).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub step_n: [f64; 2],
    /// Control delay (control steps, an integer, drawn uniformly).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub delay_steps: [u32; 2],
}

impl DisturbedRanges {
    fn validate(&self, prefix: &str) -> Result<()> {
        use crate::effects as fx;
        use crate::scenario::check_interval;
        check_interval(
            &format!("{prefix}.impulse_n"),
            self.impulse_n,
            0.0,
            fx::MAX_PUSH_N,
        )?;
        check_interval(&format!("{prefix}.impulse_s"), self.impulse_s, 0.0, 10.0)?;
        check_interval(
            &format!("{prefix}.step_n"),
            self.step_n,
            0.0,
            fx::MAX_PUSH_N,
        )?;
        check_int_interval(
            &format!("{prefix}.delay_steps"),
            self.delay_steps,
            0,
            fx::MAX_DELAY_STEPS as u32,
        )
    }

    fn draw(&self, duration_s: f64, rng: &mut ChaCha8Rng) -> Effects {
        let mut push = |size: [f64; 2], length: Option<[f64; 2]>| {
            let start_s = rng.gen_range(0.5..=(duration_s - 0.5).max(0.5));
            let dir = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            let f = draw_in(rng, size);
            let duration_s = match length {
                Some(r) => draw_in(rng, r),
                None => duration_s - start_s,
            };
            Push {
                start_s,
                duration_s,
                force_n: [f * dir.cos(), f * dir.sin()],
            }
        };
        let impulse = push(self.impulse_n, Some(self.impulse_s));
        let step = push(self.step_n, None);
        Effects {
            pushes: vec![impulse, step],
            delay_steps: rng.gen_range(self.delay_steps[0]..=self.delay_steps[1]) as usize,
            ..Effects::default()
        }
    }
}

/// The `disturbed` task: generated paths with pushes on the end effector and a control delay
/// ([`DisturbedRanges`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbedTask {
    /// Set sizes (`heldout_count` is also the size of `heldout-ood`).
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// The ranges of the training and held-out sets.
    pub ranges: DisturbedRanges,
    /// The ranges of the `heldout-ood` set (stronger pushes, longer delays).
    pub ood: DisturbedRanges,
}

impl Default for DisturbedTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            ranges: DisturbedRanges {
                impulse_n: [2.0, 10.0],
                impulse_s: [0.02, 0.1],
                step_n: [0.5, 2.0],
                delay_steps: [1, 3],
            },
            ood: DisturbedRanges {
                impulse_n: [10.0, 20.0],
                impulse_s: [0.02, 0.1],
                step_n: [2.0, 4.0],
                delay_steps: [4, 6],
            },
        }
    }
}

macro_rules! effect_task_common {
    ($t:ty, $name:literal) => {
        impl $t {
            /// Whether every field has its default (then the config serializes without the
            /// section, so the other tasks' configs, run keys and hashes stay as they were).
            pub fn is_default(&self) -> bool {
                *self == Self::default()
            }

            /// Checks every field; the error names the offending one.
            pub fn validate(&self) -> Result<()> {
                self.sizes.validate($name)?;
                self.ranges.validate(concat!("tasks.", $name, ".ranges"))?;
                self.ood.validate(concat!("tasks.", $name, ".ood"))
            }
        }
    };
}
effect_task_common!(NoisyTask, "noisy");
effect_task_common!(SaturatedTask, "saturated");
effect_task_common!(DisturbedTask, "disturbed");

/// Every task's parameters (the `[tasks]` section of a config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TasksConfig {
    /// Seed of the generated sets' streams (default 2025).
    pub seed: u64,
    /// Candidates drawn per instance before the generator gives up (default 100).
    pub max_attempts: usize,
    /// The `paths` task.
    pub paths: PathsTask,
    /// The `paths-accurate` task.
    #[serde(rename = "paths-accurate")]
    pub paths_accurate: AccurateTask,
    /// The `payload` task.
    pub payload: PayloadTask,
    /// The `conveyor` task (left out of the serialized config while it has its defaults).
    #[serde(skip_serializing_if = "ConveyorTask::is_default")]
    pub conveyor: ConveyorTask,
    /// The `noisy` task (left out of the serialized config while it has its defaults).
    #[serde(skip_serializing_if = "NoisyTask::is_default")]
    pub noisy: NoisyTask,
    /// The `saturated` task (left out of the serialized config while it has its defaults).
    #[serde(skip_serializing_if = "SaturatedTask::is_default")]
    pub saturated: SaturatedTask,
    /// The `disturbed` task (left out of the serialized config while it has its defaults).
    #[serde(skip_serializing_if = "DisturbedTask::is_default")]
    pub disturbed: DisturbedTask,
}

impl Default for TasksConfig {
    fn default() -> Self {
        Self {
            seed: 2025,
            max_attempts: 100,
            paths: PathsTask::default(),
            paths_accurate: AccurateTask::default(),
            payload: PayloadTask::default(),
            conveyor: ConveyorTask::default(),
            noisy: NoisyTask::default(),
            saturated: SaturatedTask::default(),
            disturbed: DisturbedTask::default(),
        }
    }
}

impl TasksConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        if self.seed > i64::MAX as u64 {
            return Err(EnvError::InvalidParameter {
                name: "tasks.seed".into(),
                value: self.seed.to_string(),
                expected: format!("an integer in 0..={}", i64::MAX),
            });
        }
        check_count("tasks.max_attempts", self.max_attempts, 1, MAX_ATTEMPTS)?;
        self.paths.sizes.validate("paths")?;
        self.paths_accurate.sizes.validate("paths-accurate")?;
        let r = self.paths_accurate.rmse_ratio;
        if !(r.is_finite() && r > 0.0 && r <= 100.0) {
            return Err(EnvError::InvalidParameter {
                name: "tasks.paths-accurate.rmse_ratio".into(),
                value: fmt_num(r),
                expected: "a finite ratio in (0, 100]".into(),
            });
        }
        self.payload.sizes.validate("payload")?;
        let [lo, hi] = self.payload.payload_kg;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 100.0) {
            return Err(EnvError::InvalidParameter {
                name: "tasks.payload.payload_kg".into(),
                value: format!("[{}, {}]", fmt_num(lo), fmt_num(hi)),
                expected: "[min, max] in kg with 0 ≤ min ≤ max ≤ 100".into(),
            });
        }
        check_range(
            "tasks.payload.mass_error",
            self.payload.mass_error,
            0.0,
            0.9,
        )?;
        self.conveyor.validate()?;
        self.noisy.validate()?;
        self.saturated.validate()?;
        self.disturbed.validate()?;
        Ok(())
    }

    /// Checks what depends on the arm (the conveyor's meeting points within its reach).
    pub fn validate_for(&self, arm: &crate::arm::ArmParams) -> Result<()> {
        self.conveyor.validate_for(arm)
    }

    /// The set sizes of a generated task (`None` for `paper`, whose sets are fixed).
    pub fn sizes(&self, task: TaskName) -> Option<SetSizes> {
        match task {
            TaskName::Paper => None,
            TaskName::Paths => Some(self.paths.sizes),
            TaskName::PathsAccurate => Some(self.paths_accurate.sizes),
            TaskName::Payload => Some(self.payload.sizes),
            TaskName::Conveyor => Some(self.conveyor.sizes),
            TaskName::Noisy => Some(self.noisy.sizes),
            TaskName::Saturated => Some(self.saturated.sizes),
            TaskName::Disturbed => Some(self.disturbed.sizes),
        }
    }
}

/// What defines a task's instances under a config: hashing its JSON identifies the task in
/// records (a change of any field here changes the instances or their fitness).
#[derive(Debug, Clone, Serialize)]
pub struct TaskDefinition {
    /// The task.
    pub task: TaskName,
    /// Instances of (train, held-out).
    pub counts: [usize; 2],
    /// The config sections the instances and their fitness depend on.
    pub config: Config,
    /// The `conveyor` task's settings, written out even when they are the defaults (which the
    /// config leaves out), so that its hash changes with them. `None` for the other tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conveyor: Option<ConveyorTask>,
    /// The `noisy` task's settings, as `conveyor`'s. `None` for the other tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noisy: Option<NoisyTask>,
    /// The `saturated` task's settings, as `conveyor`'s. `None` for the other tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saturated: Option<SaturatedTask>,
    /// The `disturbed` task's settings, as `conveyor`'s. `None` for the other tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbed: Option<DisturbedTask>,
    /// The generation rule of `paths`, `paths-accurate`, `payload` and `conveyor`
    /// ([`GENERATION_RULE`]; `None` for the other tasks, whose rule never changed), so that
    /// their hashes changed when plain CLIK's result stopped filtering their instances.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rule: Option<&'static str>,
}

/// The generation rule of the sets of `paths`, `paths-accurate`, `payload` and `conveyor`, part
/// of their [`TaskDefinition`]: a candidate is refused on geometric grounds only (a path leaving
/// the workspace annulus, a chord too short, no start pose inside the joint limits by
/// `joint_margin_rad`), never on a controller's result. (Until this rule, an instance was also
/// refused when plain CLIK broke a limit on it.)
pub const GENERATION_RULE: &str = "geometric/1";

/// The number of instances of a task's split under `cfg` (0 for a `heldout-ood` split of a
/// task without one).
pub fn instance_count(cfg: &Config, task: TaskName, split: Split) -> usize {
    match (task, cfg.tasks.sizes(task), split) {
        (_, _, Split::HeldoutOod) if !task.has_ood() => 0,
        (TaskName::Paper, _, Split::Train) => 1,
        (TaskName::Paper, _, Split::Heldout) => 1 + cfg.monte_carlo.count,
        (_, Some(s), Split::HeldoutOod) => s.heldout_count,
        (t, Some(s), Split::Heldout) if t == TaskName::Conveyor || t.has_ood() => s.heldout_count,
        (_, Some(s), Split::Train) => s.train_count,
        (_, Some(s), Split::Heldout) => s.heldout_count + 1,
        (_, None, _) => unreachable!("every generated task has set sizes"),
    }
}

/// Where the paper's testing path is in `task`'s held-out set: first for `paper`, last for the
/// generated static tasks (appended under the task's rules), nowhere for `conveyor` (its
/// instances all move; the paper's path is static).
pub fn test_index(cfg: &Config, task: TaskName) -> Option<usize> {
    match task {
        TaskName::Paper => Some(0),
        TaskName::Conveyor => None,
        t if t.has_ood() => None,
        _ => instance_count(cfg, task, Split::Heldout).checked_sub(1),
    }
}

/// The scenario ids of split `split` of `task` under `cfg`, in set order (what
/// [`TaskSet::build`] builds; their names are the instances' names, without building them).
pub fn ids(cfg: &Config, task: TaskName, split: Split) -> Vec<ScenarioId> {
    match (task, split) {
        (TaskName::Paper, Split::Train) => vec![ScenarioId::Train],
        (TaskName::Paper, Split::Heldout) => std::iter::once(ScenarioId::Test)
            .chain((0..cfg.monte_carlo.count).map(ScenarioId::MonteCarlo))
            .collect(),
        (TaskName::Paper, Split::HeldoutOod) => Vec::new(),
        _ => (0..instance_count(cfg, task, split))
            .map(|index| ScenarioId::Instance { task, split, index })
            .collect(),
    }
}

/// The definition of `task` under `cfg` (for hashing into records).
pub fn definition(cfg: &Config, task: TaskName) -> TaskDefinition {
    TaskDefinition {
        task,
        counts: [
            instance_count(cfg, task, Split::Train),
            instance_count(cfg, task, Split::Heldout),
        ],
        config: cfg.clone(),
        conveyor: (task == TaskName::Conveyor).then(|| cfg.tasks.conveyor.clone()),
        noisy: (task == TaskName::Noisy).then(|| cfg.tasks.noisy.clone()),
        saturated: (task == TaskName::Saturated).then(|| cfg.tasks.saturated.clone()),
        disturbed: (task == TaskName::Disturbed).then(|| cfg.tasks.disturbed.clone()),
        rule: matches!(
            task,
            TaskName::Paths | TaskName::PathsAccurate | TaskName::Payload | TaskName::Conveyor
        )
        .then_some(GENERATION_RULE),
    }
}

/// One instance of a set: the prepared scenario and what plain CLIK does on it.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The scenario, prepared under the set's config.
    pub prepared: PreparedScenario,
    /// Plain CLIK's episode on it (the baseline of every ratio and win count).
    pub clik: EpisodeSummary,
}

/// Checks that the `conveyor` task's settings admit a motion at all, by drawing the first
/// candidate of its first training instance (what building the set does first): settings under
/// which no drawn motion stays reachable (a fast belt, a long ride or motion) are refused here,
/// naming them, rather than when the set is built. Cheap when the settings are good (the first
/// draws succeed); `tasks.max_attempts` draws when they are not.
pub fn check_conveyor(cfg: &Config) -> Result<()> {
    cfg.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.tasks.seed);
    rng.set_stream(TaskName::Conveyor.stream_code(Split::Train) << 32);
    scenario::draw_conveyor(
        &cfg.arm,
        &cfg.monte_carlo,
        &cfg.tasks.conveyor,
        &mut rng,
        "conveyor/train:0".into(),
        cfg.tasks.max_attempts,
        &mut 0,
    )
    .map(|_| ())
}

/// The longest episode (s) scenario `id` can have under `cfg`: the fixed scenarios' own
/// durations, the upper end of the drawn duration for a drawn one.
fn longest_duration_s(cfg: &Config, id: &ScenarioId) -> f64 {
    let test = scenario::testing().trajectory.duration_s;
    match id {
        ScenarioId::Train => scenario::training().trajectory.duration_s,
        ScenarioId::Test => test,
        ScenarioId::MonteCarlo(_) => cfg.monte_carlo.duration_s[1],
        ScenarioId::Instance {
            task: TaskName::Conveyor,
            ..
        } => cfg.tasks.conveyor.duration_s[1],
        // The last held-out instance of a static task is the paper's testing path.
        ScenarioId::Instance { .. } => cfg.monte_carlo.duration_s[1].max(test),
    }
}

/// An upper bound of the bytes the references of the instances `ids` take under `cfg`: per
/// instance, (⌈longest duration / dt⌉ + 1) reference points of 48 bytes.
pub fn estimated_set_bytes(cfg: &Config, ids: &[ScenarioId]) -> f64 {
    let dt = cfg.simulation.dt_s;
    let point = std::mem::size_of::<crate::trajectory::RefPoint>() as f64;
    ids.iter()
        .map(|id| ((longest_duration_s(cfg, id) / dt).ceil() + 1.0) * point)
        .sum()
}

/// Refuses a set whose references would take more than [`MAX_SET_BYTES`], with the estimate,
/// before anything is allocated: the product of accepted bounds (`simulation.dt_s`, the
/// durations, the set size) is bounded too.
pub fn check_set_bytes(
    cfg: &Config,
    task: TaskName,
    split: Split,
    ids: &[ScenarioId],
) -> Result<()> {
    let bytes = estimated_set_bytes(cfg, ids);
    if bytes <= MAX_SET_BYTES as f64 {
        return Ok(());
    }
    let longest = ids
        .iter()
        .map(|id| longest_duration_s(cfg, id))
        .fold(0.0, f64::max);
    Err(EnvError::InvalidParameter {
        name: "simulation.dt_s".into(),
        value: format!(
            "{} with episodes of up to {} s: the {} instances of the {task}/{split} set would take about {} of references",
            fmt_num(cfg.simulation.dt_s),
            fmt_num(longest),
            ids.len(),
            fmt_gib(bytes)
        ),
        expected: format!(
            "a set within {} (task::MAX_SET_BYTES, docs/LIMITS.md): a larger `simulation.dt_s`, shorter durations or fewer instances",
            fmt_gib(MAX_SET_BYTES as f64)
        ),
    })
}

/// A set of instances, built under one config.
#[derive(Debug, Clone)]
pub struct TaskSet {
    /// The task.
    pub task: TaskName,
    /// Which of its sets.
    pub split: Split,
    /// The instances, in order.
    pub instances: Vec<Instance>,
    /// Candidates drawn to generate the set (= instances when none was rejected; the fixed
    /// scenarios of `paper` and `test` count once).
    pub attempts: usize,
    gain_scale: f64,
}

impl TaskSet {
    /// Builds split `split` of `task` under `cfg` (in parallel; the result does not depend on
    /// the thread count).
    pub fn build(cfg: &Config, task: TaskName, split: Split) -> Result<Self> {
        Self::build_until(cfg, task, split, &AtomicBool::new(false))
    }

    /// [`Self::build`] that can be stopped: every instance first looks at `stop`, so
    /// [`EnvError::Stopped`] is returned within about one episode per worker thread after it is
    /// raised. Unstopped, the set is [`Self::build`]'s.
    pub fn build_until(
        cfg: &Config,
        task: TaskName,
        split: Split,
        stop: &AtomicBool,
    ) -> Result<Self> {
        cfg.validate()?;
        if split == Split::HeldoutOod && !task.has_ood() {
            return Err(EnvError::InvalidParameter {
                name: "split".into(),
                value: format!("`{task}/{split}`"),
                expected: "`train` or `heldout` (only `noisy`, `saturated` and `disturbed` have `heldout-ood`)".into(),
            });
        }
        Self::from_ids_until(cfg, task, split, &ids(cfg, task, split), stop)
    }

    /// A set of the scenarios `ids` (in order), as `split` of `task`: how a study lays out the
    /// `paper` task with its own training and testing scenarios and Monte Carlo count.
    pub fn from_ids(
        cfg: &Config,
        task: TaskName,
        split: Split,
        ids: &[ScenarioId],
    ) -> Result<Self> {
        Self::from_ids_until(cfg, task, split, ids, &AtomicBool::new(false))
    }

    /// [`Self::from_ids`] that can be stopped, as [`Self::build_until`].
    pub fn from_ids_until(
        cfg: &Config,
        task: TaskName,
        split: Split,
        ids: &[ScenarioId],
        stop: &AtomicBool,
    ) -> Result<Self> {
        cfg.validate()?;
        check_set_bytes(cfg, task, split, ids)?;
        let built = ids
            .par_iter()
            .map(|id| match id {
                _ if stop.load(Ordering::Relaxed) => Err(EnvError::Stopped),
                ScenarioId::Instance { task, split, index } => generate(cfg, *task, *split, *index),
                _ => Ok((baseline(cfg, &id.build(cfg)?)?, 1)),
            })
            .collect::<Result<Vec<_>>>()?;
        let attempts = built.iter().map(|(_, a)| a).sum();
        Ok(Self {
            task,
            split,
            instances: built.into_iter().map(|(i, _)| i).collect(),
            attempts,
            gain_scale: cfg.scheduler.gain_scale,
        })
    }

    /// The instances' names (each a [`ScenarioId`] that builds the instance again).
    pub fn names(&self) -> Vec<String> {
        self.instances
            .iter()
            .map(|i| i.prepared.scenario().name.clone())
            .collect()
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.instances.len()
    }

    /// Whether the set is empty (never, for a built set).
    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    /// Every instance's episode under the fuzzy schedule of `genome`, in order, in parallel.
    pub fn run_genome(&self, genome: &Genome, record_trace: bool) -> Vec<EpisodeResult> {
        self.run_genome_until(genome, record_trace, &AtomicBool::new(false))
            .unwrap_or_default()
    }

    /// [`Self::run_genome`] that can be stopped: every episode first looks at `stop`, so `None`
    /// is returned within about one episode per worker thread after it is raised. Unstopped,
    /// the episodes are [`Self::run_genome`]'s.
    pub fn run_genome_until(
        &self,
        genome: &Genome,
        record_trace: bool,
        stop: &AtomicBool,
    ) -> Option<Vec<EpisodeResult>> {
        self.instances
            .par_iter()
            .map(|inst| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let mut s = FuzzyScheduler::new(genome.clone(), self.gain_scale);
                Some(episode::run(&inst.prepared, &mut s, record_trace))
            })
            .collect()
    }

    /// The set fitness of every genome, in order ([`set_fitness`] over the instances).
    pub fn fitness_of(&self, genomes: &[Genome]) -> Vec<f64> {
        set_fitness(
            self.len(),
            |i| &self.instances[i].prepared,
            genomes,
            self.gain_scale,
        )
    }

    /// [`Self::fitness_of`], or `None` soon after `stop` is raised ([`set_fitness_until`]).
    pub fn fitness_of_until(&self, genomes: &[Genome], stop: &AtomicBool) -> Option<Vec<f64>> {
        set_fitness_until(
            self.len(),
            |i| &self.instances[i].prepared,
            genomes,
            self.gain_scale,
            stop,
        )
    }

    /// Plain CLIK's set fitness.
    pub fn clik_fitness(&self) -> f64 {
        mean(
            &self
                .instances
                .iter()
                .map(|i| i.clik.fitness)
                .collect::<Vec<_>>(),
        )
    }
}

/// The set fitness of every genome on the `n` instances `prepared(0)` … `prepared(n − 1)`, in
/// genome order: the mean over the instances of each episode's J. Every (genome, instance)
/// episode runs in parallel; the sums are taken in instance order, so the values do not depend
/// on the thread count. (`n` ≥ 1; a one-instance set is the fitness of one scenario.)
pub fn set_fitness<'a>(
    n: usize,
    prepared: impl Fn(usize) -> &'a PreparedScenario + Sync,
    genomes: &[Genome],
    gain_scale: f64,
) -> Vec<f64> {
    // Never stopped, so always `Some`.
    set_fitness_until(n, prepared, genomes, gain_scale, &AtomicBool::new(false)).unwrap_or_default()
}

/// Most episodes [`set_fitness_until`] keeps the J of at once: the genomes are taken in groups
/// of about this many episodes (at least one genome), so a large batch on a large set never
/// holds more than 512 KiB of intermediate values. The values do not depend on it.
pub const EPISODES_PER_GROUP: usize = 65_536;

/// [`set_fitness`] that can be stopped: every episode first looks at `stop`, so `None` is
/// returned within about one episode per worker thread after it is raised (how the Python
/// bindings answer Ctrl-C during a long batch). Unstopped, the values are [`set_fitness`]'s, bit
/// for bit, whatever the thread count.
pub fn set_fitness_until<'a>(
    n: usize,
    prepared: impl Fn(usize) -> &'a PreparedScenario + Sync,
    genomes: &[Genome],
    gain_scale: f64,
    stop: &AtomicBool,
) -> Option<Vec<f64>> {
    if n == 0 {
        return Some(Vec::new());
    }
    let group = (EPISODES_PER_GROUP / n).max(1);
    let mut out = Vec::with_capacity(genomes.len());
    for chunk in genomes.chunks(group) {
        let js: Vec<f64> = (0..chunk.len() * n)
            .into_par_iter()
            .map(|k| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let mut s = FuzzyScheduler::new(chunk[k / n].clone(), gain_scale);
                Some(episode::run(prepared(k % n), &mut s, false).fitness)
            })
            .collect::<Option<Vec<f64>>>()?;
        out.extend(js.chunks(n).map(mean));
    }
    Some(out)
}

/// The set fitness: the mean of the per-instance J, summed in order.
pub fn mean(js: &[f64]) -> f64 {
    js.iter().sum::<f64>() / js.len() as f64
}

fn baseline(cfg: &Config, scenario: &Scenario) -> Result<Instance> {
    let prepared = PreparedScenario::new(cfg, scenario)?;
    let clik = episode::run(&prepared, &mut ConstantScheduler, false).summary();
    Ok(Instance { prepared, clik })
}

/// The scenario of instance `index` of split `split` of a generated task (named
/// `<task>/<split>:<index>`); the last instance of a held-out set (index = `heldout_count`) is
/// the paper's testing scenario, under the task's rules (except for `conveyor`, whose held-out
/// set has `heldout_count` conveyor motions only).
pub fn instance(cfg: &Config, task: TaskName, split: Split, index: usize) -> Result<Scenario> {
    Ok(generate(cfg, task, split, index)?
        .0
        .prepared
        .scenario()
        .clone())
}

/// Instance `index` of a generated set, with the number of candidates drawn for it.
fn generate(cfg: &Config, task: TaskName, split: Split, index: usize) -> Result<(Instance, usize)> {
    let name = format!("{task}/{split}:{index}");
    let count = instance_count(cfg, task, split);
    if task == TaskName::Paper || index >= count {
        return Err(EnvError::UnknownScenario {
            name,
            expected: match task {
                TaskName::Paper => {
                    "the `paper` task's instances are `train`, `test` and `mc:<index>`".into()
                }
                _ if split == Split::HeldoutOod && !task.has_ood() => format!(
                    "a split `train` or `heldout`: only `noisy`, `saturated` and `disturbed` \
                     have `heldout-ood` (the `{task}` task has no ranges to leave)"
                ),
                _ => format!("an index in 0..{count} (`gfsclik tasks` lists the sets)"),
            },
        });
    }
    cfg.tasks.validate()?;
    let rules = |mut scenario: Scenario| -> Result<Instance> {
        if task == TaskName::PathsAccurate {
            let clik = baseline(cfg, &scenario)?.clik;
            scenario.rmse_limit_m = Some(cfg.tasks.paths_accurate.rmse_ratio * clik.rmse);
        }
        baseline(cfg, &scenario)
    };
    if task.has_ood() {
        return effect_instance(cfg, task, split, index, name);
    }
    if split == Split::Heldout && index == count - 1 && task != TaskName::Conveyor {
        let mut test = scenario::testing();
        test.name = name;
        return Ok((rules(test)?, 1));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.tasks.seed);
    rng.set_stream((task.stream_code(split) << 32) | index as u64);
    let cap = cfg.tasks.max_attempts;
    let mut drawn = 0;
    let mut scenario = if task == TaskName::Conveyor {
        let belt = &cfg.tasks.conveyor;
        scenario::draw_conveyor(
            &cfg.arm,
            &cfg.monte_carlo,
            belt,
            &mut rng,
            name,
            cap,
            &mut drawn,
        )?
    } else {
        scenario::draw(&cfg.arm, &cfg.monte_carlo, &mut rng, name, cap, &mut drawn)?
    };
    if task == TaskName::Payload {
        let p = &cfg.tasks.payload;
        let e = p.mass_error;
        scenario.plant = PlantMismatch {
            payload_kg: rng.gen_range(p.payload_kg[0]..=p.payload_kg[1]),
            mass_scale: [0; 3].map(|_| rng.gen_range(1.0 - e..=1.0 + e)),
        };
    }
    Ok((rules(scenario)?, drawn))
}

/// Instance `index` of a task with effects ([`TaskName::has_ood`]): a path of the `paths`
/// family drawn from the instance's stream, then its effects from the same stream, from the
/// task's `ranges` (`train`, `heldout`) or `ood` (`heldout-ood`). The path's candidates are
/// refused on geometric grounds only ([`GENERATION_RULE`], counted in the attempts), and plain
/// CLIK's violations on it are counted, not filtered away.
fn effect_instance(
    cfg: &Config,
    task: TaskName,
    split: Split,
    index: usize,
    name: String,
) -> Result<(Instance, usize)> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.tasks.seed);
    rng.set_stream((task.stream_code(split) << 32) | index as u64);
    let mut drawn = 0;
    let cap = cfg.tasks.max_attempts;
    let mut scenario = scenario::draw(&cfg.arm, &cfg.monte_carlo, &mut rng, name, cap, &mut drawn)?;
    let ood = split == Split::HeldoutOod;
    let t = &cfg.tasks;
    match task {
        TaskName::Noisy => {
            let r = if ood { &t.noisy.ood } else { &t.noisy.ranges };
            scenario.effects = r.draw(&mut rng);
        }
        TaskName::Saturated => {
            let r = if ood {
                &t.saturated.ood
            } else {
                &t.saturated.ranges
            };
            (scenario.plant, scenario.effects) = r.draw(&cfg.arm, &mut rng);
        }
        TaskName::Disturbed => {
            let r = if ood {
                &t.disturbed.ood
            } else {
                &t.disturbed.ranges
            };
            scenario.effects = r.draw(scenario.trajectory.duration_s, &mut rng);
        }
        _ => unreachable!("only the tasks with effects"),
    }
    scenario.validate()?;
    Ok((baseline(cfg, &scenario)?, drawn))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp, clippy::type_complexity)]
    use super::*;

    fn small() -> Config {
        let mut cfg = Config::default();
        cfg.tasks.paths.sizes = SetSizes {
            train_count: 4,
            heldout_count: 5,
        };
        cfg.tasks.paths_accurate.sizes = cfg.tasks.paths.sizes;
        cfg.tasks.payload.sizes = cfg.tasks.paths.sizes;
        cfg.monte_carlo.count = 3;
        cfg
    }

    fn waypoints(set: &TaskSet) -> Vec<Vec<[f64; 2]>> {
        set.instances
            .iter()
            .map(|i| i.prepared.scenario().trajectory.waypoints_m.clone())
            .collect()
    }

    #[test]
    fn names_parse_print_and_refuse() {
        for t in TaskName::ALL {
            assert_eq!(t.as_str().parse::<TaskName>().unwrap(), t);
        }
        let err = "path".parse::<TaskName>().unwrap_err().to_string();
        assert!(
            err.contains("`path`") && err.contains("paths-accurate"),
            "{err}"
        );
        assert!("test".parse::<Split>().is_err());
    }

    #[test]
    fn sets_are_seeded_disjoint_and_independent_of_the_controller() {
        let cfg = small();
        // Other gains for plain CLIK: the same instances (the paths, start poses and plants),
        // since no candidate is refused on a controller's result.
        let mut other_gains = cfg.clone();
        other_gains.controller.kp0 = 50.0;
        let mut seen: Vec<Vec<[f64; 2]>> = Vec::new();
        for task in [TaskName::Paths, TaskName::PathsAccurate, TaskName::Payload] {
            for split in [Split::Train, Split::Heldout] {
                let a = TaskSet::build(&cfg, task, split).unwrap();
                let b = TaskSet::build(&cfg, task, split).unwrap();
                assert_eq!(waypoints(&a), waypoints(&b), "{task}/{split} is not seeded");
                assert_eq!(a.len(), instance_count(&cfg, task, split));
                assert!(a.attempts >= a.len());
                let c = TaskSet::build(&other_gains, task, split).unwrap();
                assert_eq!(c.attempts, a.attempts, "{task}/{split}");
                for (x, y) in a.instances.iter().zip(&c.instances) {
                    let (x, y) = (x.prepared.scenario(), y.prepared.scenario());
                    assert_eq!(
                        (&x.trajectory, x.q0_rad, &x.plant),
                        (&y.trajectory, y.q0_rad, &y.plant),
                        "{task}/{split}: the gains changed an instance"
                    );
                }
                for inst in &a.instances {
                    if !inst
                        .prepared
                        .scenario()
                        .name
                        .ends_with(&format!(":{}", a.len() - 1))
                        || split == Split::Train
                    {
                        seen.push(inst.prepared.scenario().trajectory.waypoints_m.clone());
                    }
                }
            }
        }
        let paper = TaskSet::build(&cfg, TaskName::Paper, Split::Heldout).unwrap();
        seen.extend(waypoints(&paper));
        let n = seen.len();
        seen.sort_by(|x, y| x.partial_cmp(y).unwrap());
        seen.dedup();
        assert_eq!(seen.len(), n, "two sets share an instance");
        let other = Config {
            tasks: TasksConfig {
                seed: 7,
                ..cfg.tasks.clone()
            },
            ..cfg.clone()
        };
        assert_ne!(
            waypoints(&TaskSet::build(&cfg, TaskName::Paths, Split::Train).unwrap()),
            waypoints(&TaskSet::build(&other, TaskName::Paths, Split::Train).unwrap())
        );
    }

    #[test]
    fn instance_names_build_the_instances_again() {
        let cfg = small();
        for task in [TaskName::PathsAccurate, TaskName::Payload] {
            let set = TaskSet::build(&cfg, task, Split::Heldout).unwrap();
            for inst in &set.instances {
                let s = inst.prepared.scenario();
                let id: ScenarioId = s.name.parse().unwrap();
                assert_eq!(&id.build(&cfg).unwrap(), s);
            }
            // The last held-out instance is the paper's testing path under the task's rules.
            let last = set.instances.last().unwrap().prepared.scenario();
            assert_eq!(last.trajectory, scenario::testing().trajectory);
            assert_eq!(last.rmse_limit_m.is_some(), task == TaskName::PathsAccurate);
        }
        let err = "paths/train:4".parse::<ScenarioId>().unwrap().build(&cfg);
        assert!(err.unwrap_err().to_string().contains("0..4"));
    }

    #[test]
    fn paper_sets_are_the_papers_scenarios() {
        let cfg = small();
        let train = TaskSet::build(&cfg, TaskName::Paper, Split::Train).unwrap();
        assert_eq!(train.len(), 1);
        assert_eq!(train.instances[0].prepared.scenario().name, "train");
        let held = TaskSet::build(&cfg, TaskName::Paper, Split::Heldout).unwrap();
        let names: Vec<_> = held
            .instances
            .iter()
            .map(|i| i.prepared.scenario().name.clone())
            .collect();
        assert_eq!(names, ["test", "mc:0", "mc:1", "mc:2"]);
    }

    #[test]
    fn set_fitness_is_the_mean_of_single_episodes_for_any_thread_count() {
        let cfg = small();
        let set = TaskSet::build(&cfg, TaskName::Payload, Split::Train).unwrap();
        let genomes: Vec<Genome> = (0..3)
            .map(|k| {
                let x: Vec<f64> = (0..crate::genome::GENOME_LEN)
                    .map(|i| ((i * 7 + k * 13) % 11) as f64 / 5.0 - 1.0)
                    .collect();
                Genome::from_raw(&crate::genome::decode_normalized(&x).unwrap()).unwrap()
            })
            .collect();
        let by_threads: Vec<Vec<f64>> = [1, 2, 4]
            .iter()
            .map(|&n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(|| set.fitness_of(&genomes))
            })
            .collect();
        assert!(by_threads.iter().all(|v| v == &by_threads[0]));
        // Stoppable: the same values unstopped; nothing once stopped.
        let never = AtomicBool::new(false);
        assert_eq!(
            set.fitness_of_until(&genomes, &never).unwrap(),
            by_threads[0]
        );
        assert_eq!(set.fitness_of_until(&genomes, &AtomicBool::new(true)), None);
        assert_eq!(
            set.run_genome_until(&genomes[0], false, &never),
            Some(set.run_genome(&genomes[0], false))
        );
        assert!(set
            .run_genome_until(&genomes[0], false, &AtomicBool::new(true))
            .is_none());
        let stopped = TaskSet::build_until(
            &cfg,
            TaskName::Payload,
            Split::Train,
            &AtomicBool::new(true),
        );
        assert_eq!(stopped.err(), Some(EnvError::Stopped));
        for (g, j) in genomes.iter().zip(&by_threads[0]) {
            let single: Vec<f64> = set
                .instances
                .iter()
                .map(|inst| {
                    let mut s = FuzzyScheduler::new(g.clone(), cfg.scheduler.gain_scale);
                    episode::run(&inst.prepared, &mut s, false).fitness
                })
                .collect();
            assert_eq!(j.to_bits(), mean(&single).to_bits());
            assert_eq!(
                set.run_genome(g, false)
                    .iter()
                    .map(|r| r.fitness)
                    .collect::<Vec<_>>(),
                single
            );
        }
        let neutral = set.fitness_of(&[Genome::neutral()])[0];
        assert!((neutral - set.clik_fitness()).abs() <= 1e-9 * neutral);
    }

    #[test]
    fn relative_rmse_limit_fires_only_above_the_limit() {
        let cfg = Config::default();
        let mut scenario = scenario::training();
        let clik = baseline(&cfg, &scenario).unwrap().clik;
        // Low gains track worse than plain CLIK: over a limit at plain CLIK's RMSE, under a
        // limit far above it.
        for (limit, fires) in [(clik.rmse, true), (clik.rmse * 100.0, false)] {
            scenario.rmse_limit_m = Some(limit);
            let prepared = PreparedScenario::new(&cfg, &scenario).unwrap();
            let mut s = crate::control::ExternalScheduler::new(2.0);
            s.set(0.25, 1.0).unwrap();
            let r = episode::run(&prepared, &mut s, false);
            assert_eq!(
                r.rmse_limit_exceeded, fires,
                "limit {limit}, rmse {}",
                r.rmse
            );
            assert_eq!(r.penalties.position > 0.0, fires);
            assert_eq!(r.summary().tracking_limit_exceeded, fires);
            // Plain CLIK on its own limit is not penalized (the limit is inclusive).
            let c = episode::run(&prepared, &mut ConstantScheduler, false);
            assert!(!c.rmse_limit_exceeded && c.penalties.total() == 0.0);
        }
    }

    #[test]
    fn payload_mismatch_is_in_the_plant_only() {
        let cfg = small();
        let set = TaskSet::build(&cfg, TaskName::Payload, Split::Train).unwrap();
        for inst in &set.instances {
            let s = inst.prepared.scenario();
            let plant = inst.prepared.plant();
            assert!(s.plant.payload_kg >= 0.0 && s.plant.payload_kg <= 0.5);
            assert!(s.plant.mass_scale.iter().all(|m| (0.9..=1.1).contains(m)));
            assert_ne!(plant.masses_kg, cfg.arm.masses_kg, "the plant is the model");
        }
        // The controller keeps the nominal model: with the same reference, the torques of the
        // first step are those of the nominal scenario, the motion that follows is not.
        let inst = &set.instances[0];
        let mut nominal = inst.prepared.scenario().clone();
        nominal.plant = PlantMismatch::default();
        let nominal = PreparedScenario::new(&cfg, &nominal).unwrap();
        let a = episode::run(&inst.prepared, &mut ConstantScheduler, true);
        let b = episode::run(&nominal, &mut ConstantScheduler, true);
        let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
        assert_eq!(ta[0].tau, tb[0].tau);
        assert_ne!(ta[1].q, tb[1].q);
    }

    #[test]
    fn bad_task_settings_are_refused_with_the_value() {
        let cases: Vec<(Box<dyn Fn(&mut TasksConfig)>, &str, &str)> = vec![
            (
                Box::new(|t| t.paths.sizes.train_count = 0),
                "tasks.paths.train_count",
                "0",
            ),
            (
                Box::new(|t| t.payload.sizes.heldout_count = MAX_SET_INSTANCES + 1),
                "tasks.payload.heldout_count",
                "10001",
            ),
            (
                Box::new(|t| t.payload.payload_kg = [0.5, 0.1]),
                "payload_kg",
                "[0.5, 0.1]",
            ),
            (
                Box::new(|t| t.payload.payload_kg = [-0.1, 0.1]),
                "payload_kg",
                "-0.1",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = 0.0),
                "rmse_ratio",
                "0",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = -1.0),
                "rmse_ratio",
                "-1",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = f64::NAN),
                "rmse_ratio",
                "NaN",
            ),
            (
                Box::new(|t| t.payload.mass_error = 1.5),
                "mass_error",
                "1.5",
            ),
            (Box::new(|t| t.max_attempts = 0), "max_attempts", "0"),
        ];
        for (edit, name, value) in cases {
            let mut cfg = Config::default();
            edit(&mut cfg.tasks);
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(value), "{err}");
        }
    }

    #[test]
    fn the_payload_range_takes_exactly_two_values() {
        for bad in ["[0.1]", "[0.0, 0.1, 0.2]"] {
            let text = format!(r#"{{"payload": {{"payload_kg": {bad}}}}}"#);
            let err = serde_json::from_str::<TasksConfig>(&text)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("invalid length") && err.contains("expected an array of length 2"),
                "{bad}: {err}"
            );
        }
        let ok: TasksConfig =
            serde_json::from_str(r#"{"payload": {"payload_kg": [0.1, 0.2]}}"#).unwrap();
        assert_eq!(ok.payload.payload_kg, [0.1, 0.2]);
    }

    fn conveyor_cfg() -> Config {
        let mut cfg = small();
        cfg.tasks.conveyor.sizes = SetSizes {
            train_count: 4,
            heldout_count: 5,
        };
        cfg
    }

    fn belt_of(inst: &Instance) -> crate::trajectory::Belt {
        inst.prepared.scenario().trajectory.belt.clone().unwrap()
    }

    #[test]
    fn conveyor_sets_are_seeded_and_disjoint() {
        use crate::trajectory::BeltEnd;
        let cfg = conveyor_cfg();
        let mut seen: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut moving = Vec::new();
        for split in [Split::Train, Split::Heldout] {
            let a = TaskSet::build(&cfg, TaskName::Conveyor, split).unwrap();
            let b = TaskSet::build(&cfg, TaskName::Conveyor, split).unwrap();
            assert_eq!(a.len(), [4, 5][usize::from(split == Split::Heldout)]);
            assert_eq!(a.len(), instance_count(&cfg, TaskName::Conveyor, split));
            for (x, y) in a.instances.iter().zip(&b.instances) {
                assert_eq!(x.prepared.scenario(), y.prepared.scenario(), "not seeded");
                assert_eq!(x.clik, y.clik);
                let belt = belt_of(x);
                let t = &cfg.tasks.conveyor;
                assert!((t.speed_mps[0]..=t.speed_mps[1]).contains(&belt.speed_mps));
                assert!((t.meet_s[0]..=t.meet_s[1]).contains(&belt.meet_s));
                assert!((t.object_kg[0]..=t.object_kg[1]).contains(&belt.object_kg));
                let r = belt.point_at(belt.meet_s).norm();
                assert!((t.meet_radius_m[0] - 1e-12..=t.meet_radius_m[1] + 1e-12).contains(&r));
                moving.push(belt.moving);
                seen.push(x.prepared.scenario().trajectory.waypoints_m.clone());
            }
        }
        // Both ends of the conveyor occur (place_fraction 0.5 over 9 draws).
        assert!(moving.contains(&BeltEnd::Pick) && moving.contains(&BeltEnd::Place));
        for task in [TaskName::Paths, TaskName::Payload] {
            for split in [Split::Train, Split::Heldout] {
                let set = TaskSet::build(&cfg, task, split).unwrap();
                // (Every held-out set but the conveyor's ends with the paper's `test`.)
                let n = set.len() - usize::from(split == Split::Heldout);
                for inst in &set.instances[..n] {
                    let w = &inst.prepared.scenario().trajectory.waypoints_m;
                    seen.push(vec![w[0], w[w.len() - 1]]);
                }
            }
        }
        let n = seen.len();
        seen.sort_by(|x, y| x.partial_cmp(y).unwrap());
        seen.dedup();
        assert_eq!(seen.len(), n, "two sets share an instance");
        let other = Config {
            tasks: TasksConfig {
                seed: 7,
                ..cfg.tasks.clone()
            },
            ..cfg.clone()
        };
        let first = |c: &Config| instance(c, TaskName::Conveyor, Split::Train, 0).unwrap();
        assert_ne!(first(&cfg), first(&other));
        // An instance does not depend on the set's size.
        let mut bigger = cfg.clone();
        bigger.tasks.conveyor.sizes.train_count = 9;
        assert_eq!(first(&cfg), first(&bigger));
    }

    #[test]
    fn conveyor_instance_names_build_the_instances_again() {
        let cfg = conveyor_cfg();
        let set = TaskSet::build(&cfg, TaskName::Conveyor, Split::Heldout).unwrap();
        for (i, inst) in set.instances.iter().enumerate() {
            let s = inst.prepared.scenario();
            assert_eq!(s.name, format!("conveyor/heldout:{i}"));
            let id: ScenarioId = s.name.parse().unwrap();
            assert_eq!(&id.build(&cfg).unwrap(), s);
        }
        // No `test` at the end of the held-out set: index heldout_count is out of range.
        let err = "conveyor/heldout:5"
            .parse::<ScenarioId>()
            .unwrap()
            .build(&cfg);
        assert!(err.unwrap_err().to_string().contains("0..5"));
    }

    #[test]
    fn the_conveyor_object_is_in_the_plant_only_from_the_hand_over() {
        use crate::trajectory::BeltEnd;
        let cfg = conveyor_cfg();
        let set = TaskSet::build(&cfg, TaskName::Conveyor, Split::Train).unwrap();
        let mut checked = [false; 2];
        for inst in &set.instances {
            let belt = belt_of(inst);
            if belt.object_kg == 0.0 {
                continue;
            }
            let p = &inst.prepared;
            let k = p.handover_step().unwrap();
            assert_eq!(
                k,
                (belt.handover_s() / cfg.simulation.dt_s).round() as usize
            );
            let carried = cfg.arm.with_payload(belt.object_kg);
            let (before, after) = match belt.moving {
                BeltEnd::Pick => (&cfg.arm, &carried),
                BeltEnd::Place => (&carried, &cfg.arm),
            };
            assert_eq!(p.plant_at(0), before);
            assert_eq!(p.plant_at(k - 1), before);
            assert_eq!(p.plant_at(k), after);
            assert_eq!(p.plant_at(p.steps()), after);
            // The controller keeps the nominal model: against the same scenario without the
            // object, the torques are identical until the plant changes, then the motions part.
            let mut light = p.scenario().clone();
            light.trajectory.belt.as_mut().unwrap().object_kg = 0.0;
            let light = PreparedScenario::new(&cfg, &light).unwrap();
            assert_eq!(light.handover_step(), None);
            let a = episode::run(p, &mut ConstantScheduler, true).trace.unwrap();
            let b = episode::run(&light, &mut ConstantScheduler, true)
                .trace
                .unwrap();
            match belt.moving {
                BeltEnd::Pick => {
                    // Same plant until the pick: bit-identical states and torques.
                    assert_eq!(a[..=k], b[..=k]);
                    assert_ne!(a[k + 1].q, b[k + 1].q);
                }
                BeltEnd::Place => {
                    // The same controller on a heavier plant: the first torque is the same.
                    assert_eq!(a[0].tau, b[0].tau);
                    assert_ne!(a[1].q, b[1].q);
                }
            }
            checked[usize::from(belt.moving == BeltEnd::Place)] = true;
        }
        assert!(
            checked[0] && checked[1],
            "both cases carry an object in this set"
        );
    }

    #[test]
    fn bad_conveyor_settings_are_refused_with_the_value() {
        let cases: Vec<(Box<dyn Fn(&mut Config)>, &str, &str)> = vec![
            (
                Box::new(|c| c.tasks.conveyor.speed_mps = [-0.1, 0.2]),
                "tasks.conveyor.speed_mps",
                "[-0.1, 0.2]",
            ),
            (
                Box::new(|c| c.tasks.conveyor.speed_mps = [0.1, 5.0]),
                "tasks.conveyor.speed_mps",
                "5",
            ),
            (
                // Beyond the arm's reach (0.95 × 0.9 m).
                Box::new(|c| c.tasks.conveyor.meet_radius_m = [0.3, 0.9]),
                "tasks.conveyor.meet_radius_m",
                "[0.3, 0.9]",
            ),
            (
                // Meetings after the end of the motion.
                Box::new(|c| c.tasks.conveyor.meet_s = [2.0, 5.0]),
                "tasks.conveyor.meet_s",
                "[2, 5]",
            ),
            (
                Box::new(|c| c.tasks.conveyor.dwell_s = [0.2, 3.0]),
                "tasks.conveyor.meet_s",
                "3",
            ),
            (
                Box::new(|c| c.tasks.conveyor.place_fraction = 1.5),
                "tasks.conveyor.place_fraction",
                "1.5",
            ),
            (
                Box::new(|c| c.tasks.conveyor.object_kg = [0.3, 0.1]),
                "tasks.conveyor.object_kg",
                "[0.3, 0.1]",
            ),
            (
                Box::new(|c| c.tasks.conveyor.sizes.train_count = 0),
                "tasks.conveyor.train_count",
                "0",
            ),
        ];
        for (edit, name, value) in cases {
            let mut cfg = Config::default();
            edit(&mut cfg);
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(value), "{err}");
        }
        for bad in ["[0.1]", "[0.1, 0.2, 0.3]"] {
            let text = format!(r#"{{"conveyor": {{"speed_mps": {bad}}}}}"#);
            let err = serde_json::from_str::<TasksConfig>(&text).unwrap_err();
            assert!(err.to_string().contains("expected an array of length 2"));
        }
        // A scenario whose belt is out of the arm's reach is refused when prepared.
        let cfg = conveyor_cfg();
        let mut s = instance(&cfg, TaskName::Conveyor, Split::Train, 0).unwrap();
        s.trajectory.belt.as_mut().unwrap().start_m = [5.0, 5.0];
        let err = PreparedScenario::new(&cfg, &s).unwrap_err().to_string();
        assert!(
            err.contains("scenario.trajectory.belt") && err.contains("from the base"),
            "{err}"
        );
    }

    #[test]
    fn the_default_conveyor_section_leaves_the_config_as_it_was() {
        // The configs (and so the run keys and task hashes) of the other tasks do not change
        // with the conveyor task: its section is written only when it is not the default.
        let cfg = Config::default();
        let json = serde_json::to_string(&cfg).unwrap();
        assert!(!json.contains("conveyor"), "{json}");
        let back: Config = serde_json::from_str(&json).unwrap();
        assert_eq!(back, cfg);
        let d = serde_json::to_string(&definition(&cfg, TaskName::Paths)).unwrap();
        assert!(!d.contains("conveyor"));
        let d = serde_json::to_string(&definition(&cfg, TaskName::Conveyor)).unwrap();
        assert!(d.contains("speed_mps"), "{d}");
        let mut changed = cfg.clone();
        changed.tasks.conveyor.speed_mps = [0.1, 0.2];
        let json = serde_json::to_string(&changed).unwrap();
        assert!(json.contains("speed_mps"));
        assert_eq!(serde_json::from_str::<Config>(&json).unwrap(), changed);
    }
}
