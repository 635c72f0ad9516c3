//! The plant and sensor effects ([`gfsclik_env::effects`]) pinned by identities: friction only
//! dissipates, saturation is never exceeded, the noise has its configured moments, the delay
//! shifts the torque sequence exactly, effects off leave every episode bit for bit as before,
//! and the same seed gives the same episode.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use gfsclik_env::config::Config;
use gfsclik_env::control::{Clik, ConstantScheduler};
use gfsclik_env::effects::{Effects, Push};
use gfsclik_env::episode::{self, Episode, EpisodeResult, PreparedScenario};
use gfsclik_env::plant::{effect_forces, rk4_step, rk4_step_forced, PlantState};
use gfsclik_env::scenario::{self, Scenario, ScenarioId};
use gfsclik_env::task::{self, Split, TaskName, TaskSet};
use nalgebra::Vector3;

fn with_effects(mut s: Scenario, effects: Effects) -> Scenario {
    s.effects = effects;
    s
}

fn run(cfg: &Config, s: &Scenario, trace: bool) -> EpisodeResult {
    let p = PreparedScenario::new(cfg, s).unwrap();
    episode::run(&p, &mut ConstantScheduler, trace)
}

fn energy(cfg: &Config, s: &PlantState) -> f64 {
    let (t, u) = cfg.arm.energy(&s.q, &s.dq);
    t + u
}

#[test]
fn friction_only_dissipates_energy_with_zero_torque() {
    let cfg = Config::default();
    let effects = Effects {
        viscous_nms: [0.05, 0.03, 0.02],
        coulomb_nm: [0.04, 0.03, 0.01],
        ..Effects::default()
    };
    let zero = Vector3::zeros();
    let dt = 1e-3;
    // The arm falls from a raised pose under gravity alone.
    let start = PlantState {
        q: Vector3::new(1.2, -0.4, 0.9),
        dq: Vector3::new(0.5, -1.0, 2.0),
    };
    let (mut free, mut damped) = (start, start);
    let e0 = energy(&cfg, &start);
    let mut free_drift: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * dt;
        let before = energy(&cfg, &damped);
        damped = rk4_step_forced(
            &cfg.arm,
            &damped,
            &zero,
            dt,
            effect_forces(&cfg.arm, &effects, t),
        );
        let after = energy(&cfg, &damped);
        // Friction takes energy out at every step (RK4's own error at 1 ms is ~1e-12 J).
        assert!(after <= before + 1e-10, "step {k}: {before} → {after}");
        free = rk4_step(&cfg.arm, &free, &zero, dt);
        free_drift = free_drift.max((energy(&cfg, &free) - e0).abs());
    }
    // (RK4 on the frictionless arm drifts by microjoules over the 3 s of a chaotic fall.)
    assert!(free_drift < 1e-5, "frictionless RK4 drift {free_drift}");
    let lost = e0 - energy(&cfg, &damped);
    assert!(lost > 1e-2, "friction dissipated only {lost} J");
    // Without friction and pushes the forced step is the plain one, bit for bit.
    let none = Effects::default();
    let a = rk4_step_forced(
        &cfg.arm,
        &start,
        &zero,
        dt,
        effect_forces(&cfg.arm, &none, 0.0),
    );
    let b = rk4_step(&cfg.arm, &start, &zero, dt);
    assert_eq!(a, b);
}

#[test]
fn saturation_is_never_exceeded_and_the_effort_counts_the_applied_torque() {
    let cfg = Config::default();
    let limits = [1.5, 1.0, 0.4];
    let s = with_effects(
        scenario::testing(),
        Effects {
            torque_limit_nm: Some(limits),
            ..Effects::default()
        },
    );
    let r = run(&cfg, &s, true);
    let trace = r.trace.as_ref().unwrap();
    for row in trace {
        for (tau, limit) in row.tau.iter().zip(limits) {
            assert!(tau.abs() <= limit, "{row:?}");
        }
    }
    assert!(r.saturated_steps > 0 && r.saturated_steps <= r.steps);
    let at_limit = trace
        .iter()
        .filter(|row| (0..3).any(|i| row.tau[i].abs() == limits[i]))
        .count();
    assert_eq!(at_limit, r.saturated_steps);
    let effort: f64 = trace
        .iter()
        .map(|row| row.tau.iter().map(|t| t * t).sum::<f64>() * cfg.simulation.dt_s)
        .sum();
    assert!((effort - r.effort).abs() <= 1e-12 * r.effort);
    // The count is serialized only when there is one.
    let json = serde_json::to_string(&r).unwrap();
    assert!(json.contains("\"saturated_steps\""));
    let clean = run(&cfg, &scenario::testing(), false);
    assert_eq!(clean.saturated_steps, 0);
    assert!(!serde_json::to_string(&clean).unwrap().contains("saturated"));
}

#[test]
fn measurement_noise_has_the_configured_moments() {
    let cfg = Config::default();
    let sigma = 2e-4;
    let s = with_effects(
        scenario::training(),
        Effects {
            q_noise_rad: sigma,
            noise_seed: 11,
            ..Effects::default()
        },
    );
    let p = PreparedScenario::new(&cfg, &s).unwrap();
    let mut ep = Episode::new(&p, false);
    let mut d = Vec::new();
    let mut dv = Vec::new();
    while !ep.is_done() {
        let (m, t) = (ep.measured_state(), ep.state());
        d.extend((0..3).map(|i| m.q[i] - t.q[i]));
        // Without an encoder the speed is measured exactly (no q̇ noise configured).
        dv.extend((0..3).map(|i| m.dq[i] - t.dq[i]));
        ep.step(&mut ConstantScheduler);
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    // 5σ bounds of the sample mean (σ/√n) and of the sample variance (σ²√(2/n)).
    assert!(mean.abs() < 5.0 * sigma / n.sqrt(), "mean {mean:e}");
    assert!(
        (var - sigma * sigma).abs() < 5.0 * sigma * sigma * (2.0 / n).sqrt(),
        "variance {var:e} against {:e}",
        sigma * sigma
    );
    assert!(dv.iter().all(|v| *v == 0.0));
    // The RMSE is that of the true pose: the noise costs effort, it is not a tracking error.
    let r = episode::run(&p, &mut ConstantScheduler, true);
    let rows = r.trace.unwrap();
    let x_true = cfg.arm.forward_kinematics(&Vector3::from(rows[100].q))[2];
    assert_eq!([x_true.x, x_true.y], rows[100].x);
}

#[test]
fn speed_noise_has_the_configured_moments() {
    let cfg = Config::default();
    let sigma = 0.05;
    let s = with_effects(
        scenario::training(),
        Effects {
            dq_noise_radps: sigma,
            noise_seed: 5,
            ..Effects::default()
        },
    );
    let p = PreparedScenario::new(&cfg, &s).unwrap();
    let mut ep = Episode::new(&p, false);
    let mut d = Vec::new();
    while !ep.is_done() {
        let (m, t) = (ep.measured_state(), ep.state());
        assert_eq!(m.q, t.q);
        d.extend((0..3).map(|i| m.dq[i] - t.dq[i]));
        ep.step(&mut ConstantScheduler);
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    assert!(mean.abs() < 5.0 * sigma / n.sqrt(), "mean {mean:e}");
    assert!((var - sigma * sigma).abs() < 5.0 * sigma * sigma * (2.0 / n).sqrt());
}

#[test]
fn an_encoder_quantizes_and_differentiates() {
    let cfg = Config::default();
    let bits = 14;
    let s = with_effects(
        scenario::training(),
        Effects {
            encoder_bits: Some(bits),
            ..Effects::default()
        },
    );
    let step = 2.0 * std::f64::consts::PI / f64::from(1u32 << bits);
    let dt = cfg.simulation.dt_s;
    let p = PreparedScenario::new(&cfg, &s).unwrap();
    let mut ep = Episode::new(&p, false);
    let mut previous: Option<Vector3<f64>> = None;
    while !ep.is_done() {
        let (m, t) = (*ep.measured_state(), *ep.state());
        for i in 0..3 {
            let counts = m.q[i] / step;
            assert!((counts - counts.round()).abs() < 1e-6, "not on a count");
            assert!((m.q[i] - t.q[i]).abs() <= 0.5 * step + 1e-15);
        }
        let expected = previous.map_or(Vector3::zeros(), |q| (m.q - q) / dt);
        assert_eq!(m.dq, expected);
        previous = Some(m.q);
        ep.step(&mut ConstantScheduler);
    }
}

#[test]
fn the_delay_shifts_the_torque_sequence_exactly() {
    let cfg = Config::default();
    let clik = Clik::new(cfg.arm.clone(), cfg.controller.clone());
    for d in [1usize, 3, 7] {
        let s = with_effects(
            scenario::training(),
            Effects {
                delay_steps: d,
                ..Effects::default()
            },
        );
        let p = PreparedScenario::new(&cfg, &s).unwrap();
        let r = episode::run(&p, &mut ConstantScheduler, true);
        let rows = r.trace.unwrap();
        let hold = cfg.arm.gravity(&Vector3::from(s.q0_rad));
        for row in &rows[..d] {
            assert_eq!(
                row.tau,
                <[f64; 3]>::from(hold),
                "held torque before the first command"
            );
        }
        for k in 0..rows.len() - d {
            // The command computed at step k from that step's state is applied at k + d.
            let (q, dq) = (Vector3::from(rows[k].q), Vector3::from(rows[k].dq));
            let obs = clik.observe(&q, &dq, p.reference(k));
            let ddq = clik
                .joint_acceleration(&obs, &q, &dq, p.reference(k), 1.0, 1.0)
                .unwrap();
            let tau = clik.torque(&obs, &ddq);
            assert_eq!(rows[k + d].tau, <[f64; 3]>::from(tau), "d = {d}, k = {k}");
        }
    }
}

#[test]
fn a_push_moves_the_plant_by_its_joint_torques() {
    let cfg = Config::default();
    let push = Push {
        start_s: 1.0,
        duration_s: 0.05,
        force_n: [0.0, -5.0],
    };
    let s = with_effects(
        scenario::training(),
        Effects {
            pushes: vec![push],
            ..Effects::default()
        },
    );
    let a = run(&cfg, &s, true).trace.unwrap();
    let b = run(&cfg, &scenario::training(), true).trace.unwrap();
    // Identical until the push starts (step 1000), apart from then on.
    assert_eq!(a[..=1000], b[..=1000]);
    assert_ne!(a[1001].q, b[1001].q);
    // The push is downward: the end effector falls below the unpushed one.
    assert!(a[1050].x[1] < b[1050].x[1]);
}

/// Bits of the metrics of an episode (the numbers a record keeps).
fn bits(r: &EpisodeResult) -> [u64; 6] {
    [
        r.effort,
        r.rmse,
        r.fitness,
        r.max_position_error,
        r.max_velocity_error,
        r.duration_s,
    ]
    .map(f64::to_bits)
}

#[test]
fn effects_off_leave_the_papers_episodes_bit_for_bit() {
    // Recorded with the code before the effects existed (commit d1bde3c): plain CLIK on the
    // paper's training and testing scenarios, the first Monte Carlo path and one instance of
    // each earlier generated task.
    // The serialized result (serde_json writes every float in its shortest round-trip form,
    // so equal text is equal bits).
    let cfg = Config::default();
    let expected: [(&str, &str); 8] = [
        (
            "train",
            r#"{"scenario":"train","effort":73.10298266602332,"rmse":0.007202961740722143,"max_position_error":0.055723427102088635,"max_velocity_error":0.30567111249555284,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":73.10298266602332,"steps":6000,"duration_s":6.0}"#,
        ),
        (
            "test",
            r#"{"scenario":"test","effort":67.69562295078886,"rmse":0.024698391545115543,"max_position_error":0.19888341275942642,"max_velocity_error":1.0909129684390224,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":67.69562295078886,"steps":6500,"duration_s":6.5}"#,
        ),
        (
            "mc:0",
            r#"{"scenario":"mc:0","effort":26.963267345336348,"rmse":0.008059292050054036,"max_position_error":0.051363708747770895,"max_velocity_error":0.28154469800351184,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":26.963267345336348,"steps":4072,"duration_s":4.072}"#,
        ),
        (
            "mc:7",
            r#"{"scenario":"mc:7","effort":13.139164426580098,"rmse":0.015246730444758707,"max_position_error":0.10484877297921935,"max_velocity_error":0.5745646959682668,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":13.139164426580098,"steps":4741,"duration_s":4.741}"#,
        ),
        (
            "paths/heldout:3",
            r#"{"scenario":"paths/heldout:3","effort":10.821486571262481,"rmse":0.012417660412492516,"max_position_error":0.08718416352916163,"max_velocity_error":0.4779807447408271,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":10.821486571262481,"steps":4942,"duration_s":4.942}"#,
        ),
        (
            "paths-accurate/train:1",
            r#"{"scenario":"paths-accurate/train:1","effort":19.415930591631547,"rmse":0.01336283023384128,"max_position_error":0.09796173281539508,"max_velocity_error":0.5373855449272352,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":19.415930591631547,"steps":5388,"duration_s":5.388}"#,
        ),
        (
            "payload/train:0",
            r#"{"scenario":"payload/train:0","effort":65.88549071555693,"rmse":0.07878995630045671,"max_position_error":0.09035481762132394,"max_velocity_error":0.2056065796602622,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":65.88549071555693,"steps":4720,"duration_s":4.72}"#,
        ),
        (
            "conveyor/train:0",
            r#"{"scenario":"conveyor/train:0","effort":22.089746433496273,"rmse":0.04018250582952863,"max_position_error":0.06233342241741086,"max_velocity_error":0.32750880266762683,"joint_limit_violated":false,"joint_limit":null,"position_violation_time_s":null,"velocity_violation_time_s":null,"divergence":null,"penalties":{"joint_limit":0.0,"position":0.0,"velocity":0.0,"divergence":0.0},"fitness":22.089746433496273,"steps":4655,"duration_s":4.655}"#,
        ),
    ];
    for (id, want) in expected {
        let s = id.parse::<ScenarioId>().unwrap().build(&cfg).unwrap();
        assert!(s.effects.is_off());
        let r = run(&cfg, &s, false);
        assert_eq!(serde_json::to_string(&r).unwrap(), want, "{id}");
        let back: EpisodeResult = serde_json::from_str(want).unwrap();
        assert_eq!(bits(&r), bits(&back));
    }
    // A scenario serializes without the section while its effects are off.
    let json = serde_json::to_string(&scenario::training()).unwrap();
    assert!(!json.contains("effects"), "{json}");
    let json = serde_json::to_string(&Config::default()).unwrap();
    for t in ["noisy", "saturated", "disturbed"] {
        assert!(!json.contains(t), "{json}");
    }
}

#[test]
fn the_same_seed_gives_the_same_noisy_episode() {
    let cfg = Config::default();
    let s = task::instance(&cfg, TaskName::Noisy, Split::Train, 0).unwrap();
    assert!(s.effects.has_sensor() && s.effects.has_plant_forces());
    let a = run(&cfg, &s, true);
    let b = run(&cfg, &s, true);
    assert_eq!(a, b);
    let mut other = s.clone();
    other.effects.noise_seed += 1;
    assert_ne!(run(&cfg, &other, false).effort, a.effort);
    // An instance's name builds it again, effects and all.
    let id: ScenarioId = s.name.parse().unwrap();
    assert_eq!(id.build(&cfg).unwrap(), s);
}

#[test]
fn effect_sets_do_not_depend_on_the_thread_count() {
    let mut cfg = Config::default();
    cfg.tasks.noisy.sizes.train_count = 4;
    cfg.tasks.disturbed.sizes.train_count = 4;
    cfg.tasks.saturated.sizes.train_count = 4;
    let genome = gfsclik_env::genome::Genome::neutral();
    for t in [TaskName::Noisy, TaskName::Saturated, TaskName::Disturbed] {
        let by_threads: Vec<Vec<f64>> = [1, 3]
            .iter()
            .map(|&n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(|| {
                        let set = TaskSet::build(&cfg, t, Split::Train).unwrap();
                        let mut v = set.fitness_of(std::slice::from_ref(&genome));
                        v.extend(set.instances.iter().map(|i| i.clik.effort));
                        v
                    })
            })
            .collect();
        assert_eq!(by_threads[0], by_threads[1], "{t}");
    }
}
