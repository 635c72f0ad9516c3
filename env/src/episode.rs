//! The closed-loop episode: scenario → per-step CLIK + scheduler + RK4 plant → [`EpisodeResult`].
//!
//! Per control step k (t_k = k·dt): the controller observes the plant state, the scheduler picks
//! the gain multipliers from the FIS inputs, CLIK gives the computed torque, which is held over
//! [t_k, t_k + dt] while RK4 advances the plant. Effort accumulates τᵀτ·dt (exact for the held
//! torque); errors and limits are checked at every t_k and at the final state.
//!
//! With a scenario's [`Effects`] (all off by default, and then nothing below happens): the
//! controller observes the sensor's measurement instead of the state; its command goes through
//! the delay line and the drives' saturation, and the applied torque is what the effort counts
//! and RK4 integrates, with friction and pushes added in the plant; the errors, the RMSE and the
//! limits are always those of the true state.

use crate::arm::ArmParams;
use crate::config::Config;
use crate::control::{Clik, GainScheduler, Gains, ScheduleInput, SchedulerConfig};
use crate::effects::{Effects, Sensor};
use crate::error::Result;
use crate::fitness::{fitness, FitnessConfig, Penalties, Violations};
use crate::plant::{effect_forces, rk4_step_forced, rk4_step_from, PlantState};
use crate::scenario::Scenario;
use crate::trajectory::RefPoint;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// Most control steps an episode may have (10⁷: about 0.5 GB of reference, plus the trace).
pub const MAX_STEPS: usize = 10_000_000;

/// A scenario made ready to simulate many times: reference sampled at every control step,
/// plant parameters resolved, controller built.
/// Cheap to clone: the data is shared.
#[derive(Debug, Clone)]
pub struct PreparedScenario(Arc<Prepared>);

#[derive(Debug)]
struct Prepared {
    scenario: Scenario,
    reference: Vec<RefPoint>,
    plant: ArmParams,
    clik: Clik,
    scheduler_cfg: SchedulerConfig,
    fitness_cfg: FitnessConfig,
    dt_s: f64,
    /// Whether the plant's parameters equal the controller's model (no mismatch).
    plant_is_model: bool,
    /// A conveyor object changing hands: the plant from a control step on.
    handover: Option<Handover>,
    /// The scenario's plant and sensor effects (all off for every scenario but the `noisy`,
    /// `saturated` and `disturbed` tasks' instances).
    effects: Effects,
    /// The torque the drives hold before the first delayed command arrives: the controller
    /// model's gravity torque at the start pose, G(q₀).
    hold_torque: Vector3<f64>,
}

/// The control step at which the conveyor object changes hands: the one nearest
/// [`Belt::handover_s`](crate::trajectory::Belt::handover_s).
fn handover_step(belt: &crate::trajectory::Belt, dt_s: f64) -> usize {
    (belt.handover_s() / dt_s).round() as usize
}

/// The plant from control step `step` on (a conveyor object picked up or put down).
#[derive(Debug)]
struct Handover {
    step: usize,
    plant: ArmParams,
    plant_is_model: bool,
}

impl PreparedScenario {
    /// Validates `cfg` and `scenario` and samples the reference.
    pub fn new(cfg: &Config, scenario: &Scenario) -> Result<Self> {
        cfg.validate()?;
        scenario.validate()?;
        scenario.validate_for(&cfg.arm)?;
        let dt_s = cfg.simulation.dt_s;
        // Enough steps to reach the end of the trajectory (the reference holds the place point
        // after it); the tolerance keeps T/dt = 6000.000000001 at 6000 steps.
        let steps_f = (scenario.trajectory.duration_s / dt_s - 1e-9)
            .ceil()
            .max(1.0);
        if steps_f > MAX_STEPS as f64 {
            return Err(crate::error::EnvError::InvalidParameter {
                name: "simulation.dt_s".into(),
                value: format!(
                    "{dt_s} (with a {} s trajectory: {steps_f:e} steps)",
                    scenario.trajectory.duration_s
                ),
                expected: format!("at most {MAX_STEPS} control steps per episode"),
            });
        }
        let steps = steps_f as usize;
        let reference = scenario.trajectory.sample_steps(dt_s, steps);
        let mut plant = scenario.plant.then(&cfg.plant).apply(&cfg.arm);
        // A conveyor object (mass > 0) changes the plant at the control step nearest the
        // hand-over; the controller's model never carries it.
        let mut handover = None;
        if let Some(belt) = scenario
            .trajectory
            .belt
            .as_ref()
            .filter(|b| b.object_kg > 0.0)
        {
            let [before, after] = belt.payload_kg();
            let after = plant.with_payload(after);
            plant = plant.with_payload(before);
            handover = Some(Handover {
                step: handover_step(belt, dt_s),
                plant_is_model: after == cfg.arm,
                plant: after,
            });
        }
        Ok(Self(Arc::new(Prepared {
            scenario: scenario.clone(),
            reference,
            plant_is_model: plant == cfg.arm,
            plant,
            handover,
            effects: scenario.effects.clone(),
            hold_torque: cfg.arm.gravity(&Vector3::from(scenario.q0_rad)),
            clik: Clik::new(cfg.arm.clone(), cfg.controller.clone()),
            scheduler_cfg: cfg.scheduler.clone(),
            fitness_cfg: cfg.fitness.clone(),
            dt_s,
        })))
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.0.scenario
    }

    /// Number of control steps in an episode.
    pub fn steps(&self) -> usize {
        self.0.reference.len() - 1
    }

    /// Control period (s).
    pub fn dt_s(&self) -> f64 {
        self.0.dt_s
    }

    /// The reference at control step k (k ≤ steps).
    pub fn reference(&self, k: usize) -> &RefPoint {
        &self.0.reference[k]
    }

    /// The scheduler settings (input normalisation, gain scale).
    pub fn scheduler_config(&self) -> &SchedulerConfig {
        &self.0.scheduler_cfg
    }

    /// The FIS inputs `[e, ė]` a scheduler is given at control step `k` in the state `(q, dq)`:
    /// the controller's observation against the reference at step `k`, normalised by
    /// [`SchedulerConfig::fis_inputs`], exactly as [`Episode::step`] computes them (`k` is
    /// limited to [`steps`](Self::steps)).
    pub fn fis_inputs_at(&self, k: usize, q: &[f64; 3], dq: &[f64; 3]) -> [f64; 2] {
        let p = &*self.0;
        let reference = &p.reference[k.min(self.steps())];
        let obs = p.clik.observe(
            &nalgebra::Vector3::from(*q),
            &nalgebra::Vector3::from(*dq),
            reference,
        );
        let (e, edot) = p.scheduler_cfg.fis_inputs(&obs.e, &obs.edot);
        [e, edot]
    }

    /// The operating points `[e, ė]` of the FIS along a trace of this scenario: row `i` of an
    /// episode's trace is control step `i`, so this is what the scheduler saw at every step
    /// (see [`fis_inputs_at`](Self::fis_inputs_at)); with sensor effects the trace holds the
    /// true state, so these are the noise-free operating points.
    pub fn fis_inputs_of_trace(&self, rows: &[TraceRow]) -> Vec<[f64; 2]> {
        rows.iter()
            .enumerate()
            .map(|(k, row)| self.fis_inputs_at(k, &row.q, &row.dq))
            .collect()
    }

    /// The scenario's plant and sensor effects.
    pub fn effects(&self) -> &Effects {
        &self.0.effects
    }

    /// The fitness settings.
    pub fn fitness_config(&self) -> &FitnessConfig {
        &self.0.fitness_cfg
    }

    /// The plant's true parameters (at the start: a conveyor object changes them at
    /// [`handover_step`](Self::handover_step)).
    pub fn plant(&self) -> &ArmParams {
        &self.0.plant
    }

    /// The plant that integrates control step `k` (the start's until a conveyor object changes
    /// hands, the one carrying the new payload from then on).
    pub fn plant_at(&self, k: usize) -> &ArmParams {
        self.plant_phase(k).0
    }

    /// The control step from which the plant carries (`pick`) or no longer carries (`place`)
    /// a conveyor object, when the scenario has one with a mass.
    pub fn handover_step(&self) -> Option<usize> {
        self.0.handover.as_ref().map(|h| h.step)
    }

    /// Whether the plant holds the conveyor object during control step `k` (the scenario's
    /// belt, with or without a mass: a massless object is held by the same rule); `None`
    /// without a belt. The rule is the plant's own: the arm holds it from the hand-over step
    /// on for `pick` and until it for `place`, the step at which a massive object changes
    /// the plant ([`plant_at`](Self::plant_at)).
    pub fn holds_object_at(&self, k: usize) -> Option<bool> {
        let belt = self.0.scenario.trajectory.belt.as_ref()?;
        let after = k >= handover_step(belt, self.0.dt_s);
        Some(match belt.moving {
            crate::trajectory::BeltEnd::Pick => after,
            crate::trajectory::BeltEnd::Place => !after,
        })
    }

    fn plant_phase(&self, k: usize) -> (&ArmParams, bool) {
        let p = &*self.0;
        match &p.handover {
            Some(h) if k >= h.step => (&h.plant, h.plant_is_model),
            _ => (&p.plant, p.plant_is_model),
        }
    }
}

/// The first time a joint left its limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimitViolation {
    /// Joint number, 1-based (θ1, θ2, θ3).
    pub joint: usize,
    /// Time of the first violation (s).
    pub time_s: f64,
    /// Angle at that time (rad).
    pub angle_rad: f64,
    /// The joint's limits (rad).
    pub limits_rad: [f64; 2],
}

/// One row of the trace: the state at t, the torque applied over [t, t + dt], the reference,
/// the end effector and the effective gain multipliers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: [f64; 3],
    /// Joint velocities (rad/s).
    pub dq: [f64; 3],
    /// Applied torque (N·m).
    pub tau: [f64; 3],
    /// Desired end-effector position (m).
    pub xd: [f64; 2],
    /// Actual end-effector position (m).
    pub x: [f64; 2],
    /// K_p / K_p⁰ applied.
    pub kp: f64,
    /// K_d / K_d⁰ applied.
    pub kd: f64,
}

/// Header of the trace CSV, one name per [`TraceRow`] column.
pub const TRACE_HEADER: &str = "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3,xd,yd,x,y,kp,kd";

impl TraceRow {
    /// The row as the 16 values of [`TRACE_HEADER`].
    pub fn values(&self) -> [f64; 16] {
        let [q1, q2, q3] = self.q;
        let [d1, d2, d3] = self.dq;
        let [t1, t2, t3] = self.tau;
        [
            self.t, q1, q2, q3, d1, d2, d3, t1, t2, t3, self.xd[0], self.xd[1], self.x[0],
            self.x[1], self.kp, self.kd,
        ]
    }
}

/// Everything an episode measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Scenario identifier.
    pub scenario: String,
    /// Control effort ∫ τᵀτ dt (N²·m²·s).
    pub effort: f64,
    /// Root-mean-square end-effector position error ‖x_d − r₃‖ over the control steps
    /// t₀ … t_{N−1}, the states at which the torques were computed (m). The maxima and the limit
    /// checks also include the final state t_N.
    pub rmse: f64,
    /// Largest ‖x_d − r₃‖ (m).
    pub max_position_error: f64,
    /// Largest ‖ẋ_d − v₃‖ (m/s).
    pub max_velocity_error: f64,
    /// Whether any joint left its limits.
    pub joint_limit_violated: bool,
    /// The first joint-limit violation, if any.
    pub joint_limit: Option<JointLimitViolation>,
    /// First time the position error exceeded its limit (s).
    pub position_violation_time_s: Option<f64>,
    /// First time the velocity error exceeded its limit (s).
    pub velocity_violation_time_s: Option<f64>,
    /// Whether the RMSE exceeded the scenario's relative accuracy limit
    /// ([`crate::scenario::Scenario::rmse_limit_m`]), which incurs Δ_P.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub rmse_limit_exceeded: bool,
    /// Time and cause of a divergence (non-finite state or torque, singularity, runaway speed).
    pub divergence: Option<Divergence>,
    /// Penalties incurred.
    pub penalties: Penalties,
    /// J of eq. 15 (always finite).
    pub fitness: f64,
    /// Control steps simulated.
    pub steps: usize,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Control steps at which the drives clamped a joint's torque to its limit
    /// ([`Effects::torque_limit_nm`]; 0, and not serialized, without saturation).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub saturated_steps: usize,
    /// Per-step trace, when requested.
    #[serde(skip)]
    pub trace: Option<Vec<TraceRow>>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The one metrics record of an episode: what studies, comparisons and the Python runners keep
/// of it. [`EpisodeSummary::tracking_limit_exceeded`] is derived here and nowhere else.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// J of eq. 15.
    pub fitness: f64,
    /// Control effort ∫ τᵀτ dt (N²·m²·s).
    pub effort: f64,
    /// Tracking RMSE (m).
    pub rmse: f64,
    /// Largest ‖x_d − r₃‖ (m).
    pub max_position_error: f64,
    /// Largest ‖ẋ_d − v₃‖ (m/s).
    pub max_velocity_error: f64,
    /// Whether any joint left its limits.
    pub joint_limit_violated: bool,
    /// Whether the position or the velocity error exceeded its limit, the RMSE its relative
    /// limit, or the run diverged.
    pub tracking_limit_exceeded: bool,
}

impl EpisodeResult {
    /// The episode's metrics record.
    pub fn summary(&self) -> EpisodeSummary {
        EpisodeSummary {
            fitness: self.fitness,
            effort: self.effort,
            rmse: self.rmse,
            max_position_error: self.max_position_error,
            max_velocity_error: self.max_velocity_error,
            joint_limit_violated: self.joint_limit_violated,
            tracking_limit_exceeded: self.position_violation_time_s.is_some()
                || self.velocity_violation_time_s.is_some()
                || self.rmse_limit_exceeded
                || self.divergence.is_some(),
        }
    }
}

/// Why and when a simulation was stopped as diverged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// Time (s).
    pub time_s: f64,
    /// Cause.
    pub reason: String,
}

/// What one control step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// τᵀτ·dt of this step.
    pub effort: f64,
    /// Gains applied.
    pub gains: Gains,
    /// Whether the episode is over (trajectory finished or diverged).
    pub done: bool,
    /// Penalties first incurred at this step (each penalty is incurred at most once).
    pub new_penalty: f64,
}

/// What an episode has measured so far.
#[derive(Debug, Clone, Default)]
struct Tally {
    effort: f64,
    sq_err_sum: f64,
    samples: usize,
    max_e: f64,
    max_edot: f64,
    joint_limit: Option<JointLimitViolation>,
    pos_time: Option<f64>,
    vel_time: Option<f64>,
    divergence: Option<Divergence>,
    /// The scenario's relative accuracy limit was exceeded (known at the end of the episode).
    rmse_limit_exceeded: bool,
    /// Control steps with a clamped torque.
    saturated_steps: usize,
}

impl Tally {
    fn diverged(&self) -> bool {
        self.divergence.is_some()
    }

    /// J and the penalties for the effort and violations so far.
    fn fitness(&self, cfg: &FitnessConfig) -> (f64, Penalties) {
        fitness(cfg, self.effort, self.violations())
    }

    fn violations(&self) -> Violations {
        Violations {
            joint_limit: self.joint_limit.is_some(),
            position: self.pos_time.is_some() || self.rmse_limit_exceeded,
            velocity: self.vel_time.is_some(),
            diverged: self.diverged(),
        }
    }

    /// Penalties incurred between two sets of violations (0 when nothing changed, which is
    /// nearly every step, so the penalty sums are skipped).
    fn new_penalty(cfg: &FitnessConfig, before: Violations, after: Violations) -> f64 {
        if before == after {
            return 0.0;
        }
        fitness(cfg, 0.0, after).1.total() - fitness(cfg, 0.0, before).1.total()
    }

    fn rmse(&self) -> f64 {
        if self.samples > 0 {
            (self.sq_err_sum / self.samples as f64).sqrt()
        } else {
            0.0
        }
    }

    fn diverge(&mut self, t: f64, reason: &str) {
        if self.divergence.is_none() {
            self.divergence = Some(Divergence {
                time_s: t,
                reason: reason.to_string(),
            });
        }
    }

    /// Joint-limit and divergence checks on a plant state at time t.
    fn check_state(&mut self, p: &Prepared, state: &PlantState, t: f64) {
        if !state.is_finite() {
            self.diverge(t, "non-finite plant state");
            return;
        }
        let limit = p.fitness_cfg.divergence_joint_speed_radps;
        if state.dq.amax() > limit {
            self.diverge(t, &format!("joint speed above {limit} rad/s"));
        }
        if self.joint_limit.is_none() {
            let q: [f64; 3] = state.q.into();
            if let Some(j) = p.plant.joint_outside_limits(&q) {
                self.joint_limit = Some(JointLimitViolation {
                    joint: j + 1,
                    time_s: t,
                    angle_rad: q[j],
                    limits_rad: p.plant.joint_limits_rad[j],
                });
            }
        }
    }

    /// Tracking-limit checks (a NaN error counts as exceeding the limit).
    fn check_errors(&mut self, cfg: &FitnessConfig, t: f64, e: f64, edot: f64) {
        self.max_e = self.max_e.max(e);
        self.max_edot = self.max_edot.max(edot);
        let exceeds = |v: f64, limit: f64| v.is_nan() || v > limit;
        if self.pos_time.is_none() && exceeds(e, cfg.position_error_limit_m) {
            self.pos_time = Some(t);
        }
        if self.vel_time.is_none() && exceeds(edot, cfg.velocity_error_limit_mps) {
            self.vel_time = Some(t);
        }
    }
}

/// A running episode. Drive it with [`Episode::step`] or run it whole with [`run`].
#[derive(Debug, Clone)]
pub struct Episode {
    prepared: PreparedScenario,
    state: PlantState,
    /// What the controller measures of `state` at this control step (= `state` without sensor
    /// effects).
    measured: PlantState,
    sensor: Option<Sensor>,
    /// Commands on their way to the drives (the delay line, `delay_steps` long).
    delay: VecDeque<Vector3<f64>>,
    k: usize,
    tally: Tally,
    trace: Option<Vec<TraceRow>>,
}

impl Episode {
    /// A new episode at the scenario's start pose, at rest.
    pub fn new(prepared: &PreparedScenario, record_trace: bool) -> Self {
        let state = PlantState::at_rest(prepared.0.scenario.q0_rad);
        let mut tally = Tally::default();
        tally.check_state(&prepared.0, &state, 0.0);
        let p = &*prepared.0;
        let mut sensor = Sensor::new(&p.effects, p.dt_s);
        let measured = measure(sensor.as_mut(), &state);
        let delay = std::iter::repeat_n(p.hold_torque, p.effects.delay_steps).collect();
        Self {
            prepared: prepared.clone(),
            state,
            measured,
            sensor,
            delay,
            k: 0,
            tally,
            trace: record_trace.then(|| Vec::with_capacity(prepared.steps())),
        }
    }

    /// The plant state now (the true state: what the metrics use).
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// What the controller measures now: the state it computes this step's torque from (the
    /// true state unless the scenario has sensor effects, [`crate::effects`]).
    pub fn measured_state(&self) -> &PlantState {
        &self.measured
    }

    /// Control steps done.
    pub fn step_index(&self) -> usize {
        self.k
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.prepared.0.dt_s
    }

    /// Whether the episode is over (trajectory finished or simulation diverged).
    pub fn is_done(&self) -> bool {
        self.k >= self.prepared.steps() || self.tally.diverged()
    }

    /// The prepared scenario this episode runs.
    pub fn prepared(&self) -> &PreparedScenario {
        &self.prepared
    }

    /// The current task-space error x_d − r₃ and its rate, as the controller sees them: from its
    /// model at the [measured state](Self::measured_state).
    pub fn tracking_error(&self) -> (nalgebra::Vector2<f64>, nalgebra::Vector2<f64>) {
        let r = self.prepared.reference(self.k.min(self.prepared.steps()));
        let obs = self
            .prepared
            .0
            .clik
            .observe(&self.measured.q, &self.measured.dq, r);
        (obs.e, obs.edot)
    }

    /// Effort accumulated so far.
    pub fn effort(&self) -> f64 {
        self.tally.effort
    }

    /// One control step with the gains chosen by `scheduler`.
    pub fn step<S: GainScheduler + ?Sized>(&mut self, scheduler: &mut S) -> StepOutcome {
        let p = &*self.prepared.0;
        if self.k >= p.reference.len() - 1 || self.tally.diverged() {
            return StepOutcome {
                effort: 0.0,
                gains: Gains::UNIT,
                done: true,
                new_penalty: 0.0,
            };
        }
        let tally = &mut self.tally;
        // The first step also pays for violations present at the start pose.
        let before = if self.k == 0 {
            Violations::default()
        } else {
            tally.violations()
        };
        let dt = p.dt_s;
        let t = self.k as f64 * dt;
        let reference = &p.reference[self.k];
        let (q, dq) = (self.state.q, self.state.dq);
        let sensed = self.sensor.is_some();
        // The controller computes from the measurement; the metrics use the true state.
        let obs = if sensed {
            p.clik
                .observe(&self.measured.q, &self.measured.dq, reference)
        } else {
            p.clik.observe(&q, &dq, reference)
        };
        let truth = sensed.then(|| p.clik.observe(&q, &dq, reference));
        let true_obs = truth.as_ref().unwrap_or(&obs);
        let (e_norm, edot_norm) = (true_obs.e.norm(), true_obs.edot.norm());
        let true_x = true_obs.kin.x;
        tally.sq_err_sum += e_norm * e_norm;
        tally.samples += 1;
        tally.check_errors(&p.fitness_cfg, t, e_norm, edot_norm);
        let (e_in, edot_in) = p.scheduler_cfg.fis_inputs(&obs.e, &obs.edot);
        let gains = scheduler.gains(&ScheduleInput {
            t_s: t,
            e: e_in,
            edot: edot_in,
        });
        let (qc, dqc) = (self.measured.q, self.measured.dq);
        let ddq =
            p.clik
                .joint_acceleration(&obs, &qc, &dqc, reference, gains.kp_scale, gains.kd_scale);
        let tau = ddq
            .map(|ddq| p.clik.torque(&obs, &ddq))
            .filter(|tau| tau.iter().all(|v| v.is_finite()));
        let Some(tau) = tau else {
            tally.diverge(t, "singular Jacobian or non-finite torque");
            let new_penalty = Tally::new_penalty(&p.fitness_cfg, before, tally.violations());
            return StepOutcome {
                effort: 0.0,
                gains,
                done: true,
                new_penalty,
            };
        };
        // The command goes down the delay line, the drives clamp what arrives.
        let tau = if p.effects.delay_steps > 0 {
            self.delay.push_back(tau);
            self.delay.pop_front().unwrap_or(tau)
        } else {
            tau
        };
        let (tau, clamped) = p.effects.saturate(tau);
        tally.saturated_steps += usize::from(clamped);
        let step_effort = tau.norm_squared() * dt;
        tally.effort += step_effort;
        if let Some(trace) = self.trace.as_mut() {
            trace.push(TraceRow {
                t,
                q: q.into(),
                dq: dq.into(),
                tau: tau.into(),
                xd: reference.x.into(),
                x: true_x.into(),
                kp: gains.kp_scale,
                kd: gains.kd_scale,
            });
        }
        // Without model mismatch the controller's dynamics at this state are the plant's, and
        // give RK4's first stage for free.
        let (plant, plant_is_model) = self.prepared.plant_phase(self.k);
        if p.effects.has_plant_forces() {
            let extra = effect_forces(plant, &p.effects, t);
            self.state = rk4_step_forced(plant, &self.state, &tau, dt, extra);
        } else {
            let k1 = (plant_is_model && !sensed).then(|| obs.dynamics.forward(&tau));
            self.state = rk4_step_from(plant, &self.state, &tau, dt, k1);
        }
        self.measured = measure(self.sensor.as_mut(), &self.state);
        self.k += 1;
        let t_next = self.k as f64 * dt;
        tally.check_state(p, &self.state, t_next);
        if self.k + 1 == p.reference.len() && !tally.diverged() {
            // The final state is checked against the final reference too.
            let last = p
                .clik
                .observe(&self.state.q, &self.state.dq, &p.reference[self.k]);
            tally.check_errors(&p.fitness_cfg, t_next, last.e.norm(), last.edot.norm());
            if let Some(limit) = p.scenario.rmse_limit_m {
                // NaN compares false: a NaN RMSE can only come with a divergence, which is
                // already penalized.
                tally.rmse_limit_exceeded = tally.rmse() > limit;
            }
        }
        let new_penalty = Tally::new_penalty(&p.fitness_cfg, before, tally.violations());
        let done = self.k + 1 >= p.reference.len() || tally.diverged();
        StepOutcome {
            effort: step_effort,
            gains,
            done,
            new_penalty,
        }
    }

    /// The result of the episode so far (complete once [`Episode::is_done`]), with a copy of
    /// the trace when recording: the episode keeps its own, so every call gives the same result.
    pub fn result(&self) -> EpisodeResult {
        self.result_with(self.trace.clone())
    }

    /// The result, moving the trace out instead of copying it (the episode is used up, so no
    /// later call can find the trace gone).
    pub fn into_result(mut self) -> EpisodeResult {
        let trace = self.trace.take();
        self.result_with(trace)
    }

    fn result_with(&self, trace: Option<Vec<TraceRow>>) -> EpisodeResult {
        let t = &self.tally;
        let (j, penalties) = t.fitness(&self.prepared.0.fitness_cfg);
        EpisodeResult {
            scenario: self.prepared.0.scenario.name.clone(),
            effort: t.effort,
            rmse: t.rmse(),
            max_position_error: t.max_e,
            max_velocity_error: t.max_edot,
            joint_limit_violated: t.joint_limit.is_some(),
            joint_limit: t.joint_limit,
            position_violation_time_s: t.pos_time,
            velocity_violation_time_s: t.vel_time,
            rmse_limit_exceeded: t.rmse_limit_exceeded,
            divergence: t.divergence.clone(),
            saturated_steps: t.saturated_steps,
            penalties,
            fitness: j,
            steps: self.k,
            duration_s: self.time_s(),
            trace,
        }
    }
}

/// The measurement of `state` by `sensor` (the state itself without one).
fn measure(sensor: Option<&mut Sensor>, state: &PlantState) -> PlantState {
    match sensor {
        None => *state,
        Some(s) => {
            let (q, dq) = s.measure(&state.q, &state.dq);
            PlantState { q, dq }
        }
    }
}

/// Runs a whole episode.
pub fn run<S: GainScheduler + ?Sized>(
    prepared: &PreparedScenario,
    scheduler: &mut S,
    record_trace: bool,
) -> EpisodeResult {
    let mut ep = Episode::new(prepared, record_trace);
    while !ep.is_done() {
        ep.step(scheduler);
    }
    ep.into_result()
}
