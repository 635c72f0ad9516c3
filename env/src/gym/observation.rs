//! The observations of the two envs: the [`GenomeEnv`](super::GenomeEnv)'s scenario
//! description and the [`ScheduleEnv`](super::ScheduleEnv)'s per-step layout
//! ([`ScheduleObservation`]), their bounds, and the clipping into them.

use super::ScenarioSource;
use crate::config::Config;
use crate::episode::{Episode, PreparedScenario};
use crate::scenario::ScenarioId;
use crate::task::TaskName;

/// Length of the [`GenomeEnv`] observation.
pub const GENOME_OBS_DIM: usize = 14;

/// Describes a scenario as 14 numbers: the start pose q(0) (3, rad), the reference position at
/// t = 0, T/4, T/2, 3T/4, T (10, m) and the duration T (1, s).
pub fn scenario_observation(prepared: &PreparedScenario) -> Vec<f64> {
    let s = prepared.scenario();
    let mut obs = Vec::with_capacity(GENOME_OBS_DIM);
    obs.extend_from_slice(&s.q0_rad);
    let n = prepared.steps();
    for i in 0..5 {
        let r = prepared.reference(n * i / 4);
        obs.extend_from_slice(&[r.x.x, r.x.y]);
    }
    obs.push(s.trajectory.duration_s);
    obs
}

/// Bounds of every observation entry, (low, high), as long as the observation.
pub type Bounds = (Vec<f64>, Vec<f64>);

/// Angles are reported within ±4π rad (a joint that far out has long left its limits).
const ANGLE_BOUND_RAD: f64 = 4.0 * std::f64::consts::PI;

/// Bounds of the [`GenomeEnv`] observation: start angles ±4π rad, reference positions within
/// ±1.5 × the arm's reach (m), duration in [0, the longest episode] (s). They hold for every
/// scenario the environments build.
pub fn genome_observation_bounds(cfg: &Config) -> Bounds {
    let (mut lo, mut hi) = (vec![0.0; GENOME_OBS_DIM], vec![0.0; GENOME_OBS_DIM]);
    let pos = 1.5 * cfg.arm.reach_m();
    for i in 0..GENOME_OBS_DIM {
        let b = match i {
            0..=2 => ANGLE_BOUND_RAD,
            3..=12 => pos,
            _ => 0.0,
        };
        (lo[i], hi[i]) = (-b, b);
    }
    hi[13] = crate::episode::MAX_STEPS as f64 * cfg.simulation.dt_s;
    (lo, hi)
}

/// Bounds of the first [`SCHEDULE_OBS_DIM`] entries of the [`ScheduleEnv`] observation (all
/// of it but the belt's), entry by entry: e/e_norm within ±2.5 L/e_norm
/// (|x_d| ≤ 1.5 L, |r₃| ≤ L, L the reach); ė/ė_norm within ±4 L·ω_div/ė_norm (ω_div the
/// divergence joint speed); FIS inputs [0, 1] and [−1, 1]; angles ±4π rad; joint speeds
/// ±ω_div rad/s; t/T in [0, 1]. Only a state that already failed (a joint beyond 4π, or
/// faster than ω_div on the last step of a diverged episode) can exceed them, and is clipped.
/// [`ScheduleObservation::bounds`] adds the belt's.
pub fn schedule_observation_bounds(
    cfg: &Config,
) -> ([f64; SCHEDULE_OBS_DIM], [f64; SCHEDULE_OBS_DIM]) {
    let reach = cfg.arm.reach_m();
    let speed = cfg.fitness.divergence_joint_speed_radps;
    let e = 2.5 * reach / cfg.scheduler.e_norm_m;
    let edot = 4.0 * reach * speed / cfg.scheduler.edot_norm_mps;
    let hi = [
        e,
        e,
        edot,
        edot,
        1.0,
        1.0,
        ANGLE_BOUND_RAD,
        ANGLE_BOUND_RAD,
        ANGLE_BOUND_RAD,
        speed,
        speed,
        speed,
        1.0,
    ];
    let mut lo = hi.map(|v| -v);
    lo[4] = 0.0;
    lo[12] = 0.0;
    (lo, hi)
}

/// Clips `obs` into `bounds` entry by entry; a non-finite entry (possible only after a
/// divergence) reads 0.
pub(super) fn clip_observation(obs: &mut [f64], bounds: &(impl AsRef<[f64]>, impl AsRef<[f64]>)) {
    for ((v, &lo), &hi) in obs.iter_mut().zip(bounds.0.as_ref()).zip(bounds.1.as_ref()) {
        *v = if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
    }
}
/// `conveyor`): [`ScheduleObservation::Base`].
pub const SCHEDULE_OBS_DIM: usize = 13;

/// Length of the [`ScheduleEnv`] observation on the `conveyor` task:
/// [`ScheduleObservation::Belt`], the [`SCHEDULE_OBS_DIM`] entries and 4 of the belt.
pub const SCHEDULE_BELT_OBS_DIM: usize = SCHEDULE_OBS_DIM + 4;

/// The bound on each belt velocity component (m/s): the fastest belt a scenario may have.
pub const BELT_VELOCITY_BOUND_MPS: f64 = crate::trajectory::MAX_BELT_SPEED_MPS;

/// The layout of a [`ScheduleEnv`] observation, fixed when the env is built from its
/// [`ScenarioSource`] ([`for_source`](Self::for_source)); the one definition of its entries'
/// names and bounds (the Python package reads them from here).
///
/// | Num | Entry                                              | Low          | High        |
/// |-----|----------------------------------------------------|--------------|-------------|
/// | 0–1 | e/e_norm, the controller's task-space error (x, y) | −2.5 L/e_norm| 2.5 L/e_norm|
/// | 2–3 | ė/ė_norm, its rate (x, y)                          | −4 L ω_div/ė_norm | 4 L ω_div/ė_norm |
/// | 4   | FIS input e (clamped)                              | 0            | 1           |
/// | 5   | FIS input ė (clamped)                              | −1           | 1           |
/// | 6–8 | q, measured joint angles (rad)                     | −4π          | 4π          |
/// | 9–11| q̇, measured joint speeds (rad/s)                   | −ω_div       | ω_div       |
/// | 12  | t/T, time fraction                                 | 0            | 1           |
/// | 13–14 | belt velocity v·d (x, y; m/s), `Belt` only       | −2           | 2           |
/// | 15  | (t − t_h)/T, signed time to the hand-over, `Belt` only | −1       | 1           |
/// | 16  | 1 while the arm holds the object, else 0, `Belt` only | 0         | 1           |
///
/// Entries 0–11 are what the controller measures ([`Episode::measured_state`]): with the sensor
/// effects of the `noisy` task (noise, encoder quantization, finite-difference speeds) they
/// are the noisy values, never the true state; without them, the true state. The layout is
/// the same either way.
///
/// t_h is [`Belt::handover_s`](crate::trajectory::Belt::handover_s), T the trajectory's
/// duration; entry 16 follows the plant's own rule
/// ([`PreparedScenario::holds_object_at`]), also for a massless object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleObservation {
    /// The [`SCHEDULE_OBS_DIM`] entries 0–12 (every source but the `conveyor` task's).
    Base,
    /// The [`SCHEDULE_BELT_OBS_DIM`] entries 0–16 (the `conveyor` task, its sets or one of
    /// its instances).
    Belt,
}

impl ScheduleObservation {
    /// Every layout.
    pub const ALL: [Self; 2] = [Self::Base, Self::Belt];

    /// The entries' names, in order (the longest layout's; a layout has the first
    /// [`dim`](Self::dim)).
    const NAMES: [&'static str; SCHEDULE_BELT_OBS_DIM] = [
        "e_x",
        "e_y",
        "edot_x",
        "edot_y",
        "fis_e",
        "fis_edot",
        "q1",
        "q2",
        "q3",
        "dq1",
        "dq2",
        "dq3",
        "t_frac",
        "belt_vx",
        "belt_vy",
        "t_handover_frac",
        "holds_object",
    ];

    /// The layout of a [`ScheduleEnv`] taking its scenarios from `source`: [`Self::Belt`]
    /// when they have a belt (the `conveyor` task or one of its instances), else
    /// [`Self::Base`].
    pub fn for_source(source: ScenarioSource) -> Self {
        match source {
            ScenarioSource::Task(TaskName::Conveyor, _)
            | ScenarioSource::Fixed(ScenarioId::Instance {
                task: TaskName::Conveyor,
                ..
            }) => Self::Belt,
            _ => Self::Base,
        }
    }

    /// Number of entries.
    pub fn dim(self) -> usize {
        match self {
            Self::Base => SCHEDULE_OBS_DIM,
            Self::Belt => SCHEDULE_BELT_OBS_DIM,
        }
    }

    /// A stable id of the layout (`schedule-13`, `schedule-belt-17`), for run keys.
    pub fn id(self) -> &'static str {
        match self {
            Self::Base => "schedule-13",
            Self::Belt => "schedule-belt-17",
        }
    }

    /// The entries' names, in order.
    pub fn names(self) -> &'static [&'static str] {
        &Self::NAMES[..self.dim()]
    }

    /// Bounds (low, high) of every entry under `cfg` (see the table above and
    /// [`schedule_observation_bounds`]).
    pub fn bounds(self, cfg: &Config) -> Bounds {
        let (lo, hi) = schedule_observation_bounds(cfg);
        let (mut lo, mut hi) = (lo.to_vec(), hi.to_vec());
        if self == Self::Belt {
            let v = BELT_VELOCITY_BOUND_MPS;
            lo.extend_from_slice(&[-v, -v, -1.0, 0.0]);
            hi.extend_from_slice(&[v, v, 1.0, 1.0]);
        }
        (lo, hi)
    }

    /// Appends the observation of `episode` to `out`, unclipped (no allocation when `out` has
    /// room): normalised error e/e_norm (2), its rate ė/ė_norm (2), the two FIS inputs (2),
    /// q (3, rad), q̇ (3, rad/s), the time fraction t/T (1) and, in [`Self::Belt`], the belt
    /// velocity (2, m/s), (t − t_h)/T (1) and whether the arm holds the object (1; all four 0
    /// on a scenario without a belt, which [`ScheduleEnv`] never gives this layout).
    pub fn write(self, episode: &Episode, out: &mut Vec<f64>) {
        let prepared = episode.prepared();
        let cfg = prepared.scheduler_config();
        let (e, edot) = episode.tracking_error();
        let (e_in, edot_in) = cfg.fis_inputs(&e, &edot);
        // What a real controller could know: the measurement, never the true state (the same
        // values without sensor effects).
        let s = episode.measured_state();
        out.extend_from_slice(&[e.x / cfg.e_norm_m, e.y / cfg.e_norm_m]);
        out.extend_from_slice(&[edot.x / cfg.edot_norm_mps, edot.y / cfg.edot_norm_mps]);
        out.extend_from_slice(&[e_in, edot_in]);
        out.extend(s.q.iter().chain(s.dq.iter()));
        out.push(episode.step_index() as f64 / prepared.steps() as f64);
        if self == Self::Belt {
            let trajectory = &prepared.scenario().trajectory;
            let held = prepared.holds_object_at(episode.step_index());
            match (&trajectory.belt, held) {
                (Some(belt), Some(held)) => {
                    let v = belt.velocity();
                    let to_handover =
                        (episode.time_s() - belt.handover_s()) / trajectory.duration_s;
                    out.extend_from_slice(&[v.x, v.y, to_handover, f64::from(u8::from(held))]);
                }
                _ => out.extend_from_slice(&[0.0; 4]),
            }
        }
    }

    /// The observation of `episode`, unclipped (see [`write`](Self::write)).
    pub fn observe(self, episode: &Episode) -> Vec<f64> {
        let mut obs = Vec::with_capacity(self.dim());
        self.write(episode, &mut obs);
        obs
    }
}
#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::control::ExternalScheduler;
    use crate::gym::testing::{bits, interval, small_conveyor, small_tasks};
    use crate::gym::ScheduleEnv;
    use crate::scenario::Scenario;
    use crate::task::{Split, TaskSet};

    /// The 13 entries exactly as the schedule env wrote them before the belt's were added.
    fn pre_belt_observation(episode: &Episode) -> Vec<f64> {
        let cfg = episode.prepared().scheduler_config();
        let (e, edot) = episode.tracking_error();
        let (e_in, edot_in) = cfg.fis_inputs(&e, &edot);
        let s = episode.state();
        let mut out = vec![e.x / cfg.e_norm_m, e.y / cfg.e_norm_m];
        out.extend_from_slice(&[edot.x / cfg.edot_norm_mps, edot.y / cfg.edot_norm_mps]);
        out.extend_from_slice(&[e_in, edot_in]);
        out.extend(s.q.iter().chain(s.dq.iter()));
        out.push(episode.step_index() as f64 / episode.prepared().steps() as f64);
        out
    }

    #[test]
    fn static_sources_keep_the_13_entry_observation_bit_for_bit() {
        let cfg = small_tasks();
        let old_bounds = schedule_observation_bounds(&cfg);
        for source in [
            ScenarioSource::Fixed(ScenarioId::Train),
            ScenarioSource::RandomMonteCarlo,
            ScenarioSource::Task(TaskName::Paths, Split::Train),
            ScenarioSource::Task(TaskName::Payload, Split::Heldout),
            ScenarioSource::Task(TaskName::Paper, Split::Heldout),
        ] {
            let mut env = ScheduleEnv::new(cfg.clone(), source, interval(250)).unwrap();
            assert_eq!(env.observation_layout(), ScheduleObservation::Base);
            assert_eq!(env.obs_dim(), SCHEDULE_OBS_DIM);
            assert_eq!(env.observation_bounds().0, old_bounds.0.to_vec());
            assert_eq!(env.observation_bounds().1, old_bounds.1.to_vec());
            let mut obs = env.reset(Some(2)).unwrap();
            let mut buf = Vec::new();
            for k in 0..8 {
                let mut want = pre_belt_observation(env.episode().unwrap());
                clip_observation(&mut want, &old_bounds);
                assert_eq!(bits(&obs), bits(&want), "{source:?}, step {k}");
                let action = [0.5 + 0.2 * k as f64, 1.0];
                if env.step_into(&action, &mut buf).unwrap().terminated {
                    break;
                }
                obs.clone_from(&buf);
            }
        }
        assert_eq!(ScheduleObservation::Base.names().len(), SCHEDULE_OBS_DIM);
        assert_eq!(ScheduleObservation::Base.names()[12], "t_frac");
    }

    /// Checks the belt entries of `obs` (taken after `k` control steps of an episode on
    /// `prepared`).
    #[allow(clippy::float_cmp)] // the entries are computed by the same expressions
    fn check_belt_entries(prepared: &PreparedScenario, k: usize, obs: &[f64]) {
        let belt = prepared.scenario().trajectory.belt.as_ref().unwrap();
        let v = belt.velocity();
        assert_eq!(obs.len(), SCHEDULE_BELT_OBS_DIM);
        assert_eq!([obs[13], obs[14]], [v.x, v.y]);
        let t = k as f64 * prepared.dt_s();
        let duration = prepared.scenario().trajectory.duration_s;
        assert_eq!(obs[15], (t - belt.handover_s()) / duration, "step {k}");
        let held = prepared.holds_object_at(k).unwrap();
        assert_eq!(obs[16], if held { 1.0 } else { 0.0 }, "step {k}");
    }

    /// `scenario` with the belt's moving end `moving` and object mass `kg`, prepared.
    fn variant(
        cfg: &Config,
        scenario: &Scenario,
        moving: crate::trajectory::BeltEnd,
        kg: f64,
    ) -> PreparedScenario {
        let mut s = scenario.clone();
        let belt = s.trajectory.belt.as_mut().unwrap();
        belt.moving = moving;
        belt.object_kg = kg;
        PreparedScenario::new(cfg, &s).unwrap()
    }

    #[test]
    fn the_held_flag_toggles_where_the_plant_takes_or_drops_the_object() {
        use crate::trajectory::BeltEnd;
        let cfg = small_conveyor();
        let set = TaskSet::build(&cfg, TaskName::Conveyor, Split::Train).unwrap();
        let scenario = set.instances[0].prepared.scenario().clone();
        for moving in [BeltEnd::Pick, BeltEnd::Place] {
            for kg in [0.25, 0.0] {
                let p = variant(&cfg, &scenario, moving, kg);
                let belt = p.scenario().trajectory.belt.clone().unwrap();
                let h = (belt.handover_s() / p.dt_s()).round() as usize;
                // With a mass, the flag flips at the step the plant changes.
                if kg > 0.0 {
                    assert_eq!(p.handover_step(), Some(h));
                    let loaded = cfg.arm.with_payload(kg);
                    for k in [0, h - 1, h, h + 1, p.steps()] {
                        assert_eq!(
                            p.holds_object_at(k).unwrap(),
                            *p.plant_at(k) == loaded,
                            "{moving:?} step {k}"
                        );
                    }
                } else {
                    assert_eq!(p.handover_step(), None);
                }
                // Before the hand-over the arm holds it only when placing; after, only when
                // it picked it.
                let picks = moving == BeltEnd::Pick;
                let mut episode = Episode::new(&p, false);
                let mut scheduler = ExternalScheduler::new(cfg.scheduler.gain_scale);
                let mut flips = Vec::new();
                let mut last = None;
                while !episode.is_done() {
                    let k = episode.step_index();
                    let obs = ScheduleObservation::Belt.observe(&episode);
                    check_belt_entries(&p, k, &obs);
                    let held = obs[16] > 0.5;
                    assert_eq!(held, if k < h { !picks } else { picks }, "step {k}");
                    if last.is_some_and(|l| l != held) {
                        flips.push(k);
                    }
                    last = Some(held);
                    episode.step(&mut scheduler);
                }
                assert_eq!(flips, [h], "{moving:?}, {kg} kg");
            }
        }
    }

    #[test]
    fn conveyor_envs_observe_the_belt_within_their_bounds() {
        let cfg = small_conveyor();
        let mut env = ScheduleEnv::new(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Conveyor, Split::Train),
            interval(1),
        )
        .unwrap();
        assert_eq!(env.observation_layout(), ScheduleObservation::Belt);
        assert_eq!(env.obs_dim(), SCHEDULE_BELT_OBS_DIM);
        let (lo, hi) = env.observation_bounds().clone();
        let (base_lo, base_hi) = schedule_observation_bounds(&cfg);
        assert_eq!(lo[..13], base_lo);
        assert_eq!(hi[..13], base_hi);
        assert_eq!(lo[13..], [-2.0, -2.0, -1.0, 0.0]);
        assert_eq!(hi[13..], [2.0, 2.0, 1.0, 1.0]);
        assert_eq!(
            ScheduleObservation::Belt.names().len(),
            SCHEDULE_BELT_OBS_DIM
        );
        // Two whole episodes at every control step: every entry of the unclipped observation
        // within the bounds, the belt's as their definition.
        let mut buf = Vec::with_capacity(SCHEDULE_BELT_OBS_DIM);
        for seed in [0, 1] {
            let obs = env.reset(Some(seed)).unwrap();
            let prepared = env.episode().unwrap().prepared().clone();
            check_belt_entries(&prepared, 0, &obs);
            let mut steps = 0;
            loop {
                let out = env.step_into(&[1.0, 1.0], &mut buf).unwrap();
                let episode = env.episode().unwrap();
                let raw = env.observation(episode);
                for (i, v) in raw.iter().enumerate() {
                    assert!((lo[i]..=hi[i]).contains(v), "entry {i} = {v}");
                }
                assert_eq!(bits(&raw), bits(&buf));
                check_belt_entries(&prepared, episode.step_index(), &buf);
                steps += 1;
                if out.terminated {
                    break;
                }
            }
            assert_eq!(steps, prepared.steps(), "a whole episode");
        }
        // One instance as the env's source: the same layout.
        let one = ScenarioSource::Fixed("conveyor/heldout:1".parse().unwrap());
        let single = ScheduleEnv::new(cfg, one, interval(10)).unwrap();
        assert_eq!(single.obs_dim(), SCHEDULE_BELT_OBS_DIM);
    }
}
