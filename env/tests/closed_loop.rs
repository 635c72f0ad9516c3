//! Closed-loop behaviour: CLIK convergence, the null-space task, fitness edge cases, determinism
//! and the gym-style environments.
#![allow(clippy::unwrap_used)]

use gfsclik_env::config::Config;
use gfsclik_env::control::{ConstantScheduler, ExternalScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, EpisodeResult, PreparedScenario};
use gfsclik_env::genome::Genome;
use gfsclik_env::gym::{
    GenomeEnv, RewardTransform, ScenarioSource, ScheduleEnv, ScheduleEnvConfig, GENOME_OBS_DIM,
    SCHEDULE_OBS_DIM,
};
use gfsclik_env::scenario::{self, ScenarioId};
use gfsclik_env::EnvError;

fn prepared(cfg: &Config, id: ScenarioId) -> PreparedScenario {
    let s = id.build(cfg).unwrap();
    PreparedScenario::new(cfg, &s).unwrap()
}

fn error_norms(r: &EpisodeResult) -> Vec<f64> {
    r.trace
        .as_ref()
        .unwrap()
        .iter()
        .map(|row| ((row.xd[0] - row.x[0]).powi(2) + (row.xd[1] - row.x[1]).powi(2)).sqrt())
        .collect()
}

#[test]
fn end_effector_error_converges_from_a_perturbed_start() {
    let cfg = Config::default();
    for id in [
        ScenarioId::Train,
        ScenarioId::Test,
        ScenarioId::MonteCarlo(5),
    ] {
        let r = episode::run(&prepared(&cfg, id), &mut ConstantScheduler, true);
        let e = error_norms(&r);
        assert!(e[0] > 0.02, "{id}: the start must be off the path");
        // K_p⁰ = 100, K_d⁰ = 10: ω = 10 rad/s, ζ = 0.5, so the transient decays like exp(−5t);
        // what remains is the error of holding the torque over each 1 ms step (≈1e-5 m).
        let at_2s = e[2000];
        assert!(
            at_2s < 1e-3 * e[0],
            "{id}: error {at_2s:e} after 2 s from {}",
            e[0]
        );
        let tail = e[e.len() - 1000..].iter().cloned().fold(0.0, f64::max);
        assert!(tail < 5e-5, "{id}: tail error {tail:e}");
    }
}

/// Largest end-effector and joint differences between runs without and with a strong
/// null-space task, at time step `dt_s`.
fn null_space_differences(id: ScenarioId, dt_s: f64) -> (f64, f64) {
    let mut no_null = Config::default();
    no_null.simulation.dt_s = dt_s;
    no_null.controller.k_phi = 0.0;
    let mut strong = no_null.clone();
    strong.controller.k_phi = 5.0;
    let a = episode::run(&prepared(&no_null, id), &mut ConstantScheduler, true);
    let b = episode::run(&prepared(&strong, id), &mut ConstantScheduler, true);
    let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
    let mut max_dx: f64 = 0.0;
    let mut max_dq: f64 = 0.0;
    for (ra, rb) in ta.iter().zip(&tb) {
        max_dx = max_dx.max((ra.x[0] - rb.x[0]).abs().max((ra.x[1] - rb.x[1]).abs()));
        for j in 0..3 {
            max_dq = max_dq.max((ra.q[j] - rb.q[j]).abs());
        }
    }
    (max_dx, max_dq)
}

#[test]
fn null_space_task_changes_the_joints_but_not_the_end_effector_path() {
    for id in [ScenarioId::Train, ScenarioId::Test] {
        let (dx, dq) = null_space_differences(id, 1e-3);
        assert!(
            dq > 0.05,
            "{id}: null-space task barely moved the joints ({dq})"
        );
        assert!(dx < 1e-5, "{id}: end-effector paths differ by {dx:e} m");
        // What difference there is comes from holding the torque over a step: it shrinks with
        // the step, since the commanded task-space acceleration is the same in both runs.
        let (dx_fine, _) = null_space_differences(id, 2.5e-4);
        assert!(
            dx_fine < dx / 3.0,
            "{id}: {dx_fine:e} at 0.25 ms vs {dx:e} at 1 ms"
        );
    }
}

#[test]
fn fuzzy_scheduler_with_the_neutral_genome_equals_plain_clik() {
    let cfg = Config::default();
    let p = prepared(&cfg, ScenarioId::Test);
    let clik = episode::run(&p, &mut ConstantScheduler, false);
    let mut gfs = FuzzyScheduler::new(Genome::neutral(), cfg.scheduler.gain_scale);
    let fuzzy = episode::run(&p, &mut gfs, false);
    assert!((clik.effort - fuzzy.effort).abs() < 1e-9 * clik.effort);
    assert!((clik.rmse - fuzzy.rmse).abs() < 1e-9 * clik.rmse);
}

#[test]
fn fis_inputs_of_a_trace_are_what_the_scheduler_saw() {
    // A non-neutral genome, so that the recorded gains depend on the inputs.
    let x: Vec<f64> = (0..gfsclik_env::genome::GENOME_LEN)
        .map(|i| (0.37 * (i as f64 + 1.0)).sin() * 0.6)
        .collect();
    let genome = Genome::from_normalized(&x).unwrap();
    let cfg = Config::default();
    let p = prepared(&cfg, ScenarioId::Test);
    let mut gfs = FuzzyScheduler::new(genome.clone(), cfg.scheduler.gain_scale);
    let r = episode::run(&p, &mut gfs, true);
    let rows = r.trace.unwrap();
    let points = p.fis_inputs_of_trace(&rows);
    assert_eq!(points.len(), rows.len());
    for (row, [e, edot]) in rows.iter().zip(&points) {
        assert!((0.0..=1.0).contains(e) && (-1.0..=1.0).contains(edot));
        let [u1, u2] = genome.fis_outputs(*e, *edot);
        assert_eq!(
            (cfg.scheduler.gain_scale * u1).to_bits(),
            row.kp.to_bits(),
            "t = {}",
            row.t
        );
        assert_eq!((cfg.scheduler.gain_scale * u2).to_bits(), row.kd.to_bits());
    }
    // The testing path starts 19.9 cm away: e starts near 1 and the error closes (ė < 0).
    assert!(points[0][0] > 0.9, "{:?}", points[0]);
    assert!(points.iter().any(|p| p[1] < -0.1));
}

#[test]
fn a_diverging_simulation_is_a_finite_penalised_fitness() {
    let mut cfg = Config::default();
    cfg.controller.kp0 = 1e6; // far beyond what a 1 ms loop can stabilise
    cfg.controller.kd0 = 1e4;
    let r = episode::run(
        &prepared(&cfg, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    assert!(r.divergence.is_some(), "{r:?}");
    assert!(r.fitness.is_finite() && r.effort.is_finite());
    assert!(r.penalties.divergence > 0.0 && r.steps < 6000);
    // It ranks below a completed episode that violates every limit: stopping early must not
    // save effort.
    let mut strict = Config::default();
    strict.fitness.position_error_limit_m = 0.01;
    strict.fitness.velocity_error_limit_mps = 0.01;
    strict.arm.joint_limits_rad[2] = [0.0, 1.6];
    let bad = episode::run(
        &prepared(&strict, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    assert!(bad.divergence.is_none() && bad.joint_limit_violated);
    assert!(bad.penalties.position > 0.0 && bad.penalties.velocity > 0.0);
    assert!(r.fitness > bad.fitness, "{} vs {}", r.fitness, bad.fitness);
    // Diverging at the first step still ranks below.
    let mut instant = cfg.clone();
    instant.fitness.divergence_joint_speed_radps = 1e-9;
    let first = episode::run(
        &prepared(&instant, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    assert!(first.steps <= 1 && first.fitness > bad.fitness);
}

#[test]
fn episodes_cover_the_whole_trajectory_and_refuse_absurd_step_counts() {
    let mut cfg = Config::default();
    cfg.simulation.dt_s = 0.07;
    let mut s = scenario::training();
    s.trajectory.duration_s = 0.1;
    let p = PreparedScenario::new(&cfg, &s).unwrap();
    assert_eq!(p.steps(), 2, "0.1 s at 0.07 s needs two steps");
    cfg.simulation.dt_s = 1e-6;
    s.trajectory.duration_s = 100.0;
    let err = PreparedScenario::new(&cfg, &s).unwrap_err().to_string();
    assert!(
        err.contains("simulation.dt_s") && err.contains("10000000"),
        "{err}"
    );
}

#[test]
fn joint_limit_violations_are_reported_with_joint_and_time() {
    let mut cfg = Config::default();
    cfg.arm.joint_limits_rad[2] = [0.0, 1.6]; // the training start has θ3 = 1.5273
    let r = episode::run(
        &prepared(&cfg, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    let v = r
        .joint_limit
        .expect("θ3 exceeds 1.6 rad on the training path");
    assert_eq!(v.joint, 3);
    assert!(v.angle_rad > 1.6 && v.time_s > 0.0);
    assert!(r.joint_limit_violated);
    assert!((r.fitness - r.effort - cfg.fitness.joint_limit_penalty).abs() < 1.0);
}

#[test]
fn tracking_limits_apply_their_penalties() {
    let mut cfg = Config::default();
    cfg.fitness.position_error_limit_m = 0.01; // below the 5.6 cm start error
    let r = episode::run(
        &prepared(&cfg, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    assert_eq!(r.position_violation_time_s, Some(0.0));
    assert!(r.penalties.position > 0.0 && r.penalties.velocity == 0.0);
}

#[test]
fn same_scenario_gives_bit_identical_results_across_threads() {
    let cfg = Config::default();
    let reference: Vec<EpisodeResult> = (0..4)
        .map(|i| {
            let mut gfs = FuzzyScheduler::new(Genome::neutral(), 2.0);
            episode::run(&prepared(&cfg, ScenarioId::MonteCarlo(i)), &mut gfs, true)
        })
        .collect();
    let threaded: Vec<EpisodeResult> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                let cfg = cfg.clone();
                s.spawn(move || {
                    let mut gfs = FuzzyScheduler::new(Genome::neutral(), 2.0);
                    episode::run(&prepared(&cfg, ScenarioId::MonteCarlo(i)), &mut gfs, true)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (a, b) in reference.iter().zip(&threaded) {
        assert_eq!(a.fitness.to_bits(), b.fitness.to_bits());
        assert_eq!(a.rmse.to_bits(), b.rmse.to_bits());
        let bits = |r: &EpisodeResult| -> Vec<u64> {
            r.trace
                .as_ref()
                .unwrap()
                .iter()
                .flat_map(|row| row.values())
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(a), bits(b));
    }
}

#[test]
fn monte_carlo_set_is_reproducible_from_its_seed() {
    let cfg = Config::default();
    let a: Vec<_> = (0..200)
        .map(|i| scenario::monte_carlo(&cfg.arm, &cfg.monte_carlo, i).unwrap())
        .collect();
    // Drawn in reverse order, they are the same.
    let b: Vec<_> = (0..200)
        .rev()
        .map(|i| scenario::monte_carlo(&cfg.arm, &cfg.monte_carlo, i).unwrap())
        .collect();
    assert!(a.iter().eq(b.iter().rev()));
    let names: std::collections::HashSet<_> =
        a.iter().map(|s| format!("{:?}", s.trajectory)).collect();
    assert_eq!(names.len(), 200, "trajectories must differ");
}

#[test]
fn genome_env_runs_one_episode_per_step() {
    let cfg = Config::default();
    let mut env = GenomeEnv::new(
        cfg.clone(),
        ScenarioSource::Fixed(ScenarioId::Train),
        RewardTransform::NegJ,
    )
    .unwrap();
    assert!(matches!(env.step(&[0.0; 62]), Err(EnvError::NeedsReset(_))));
    let obs = env.reset(Some(1)).unwrap();
    assert_eq!(obs.len(), GENOME_OBS_DIM);
    assert_eq!(&obs[..3], &[0.1311, -0.5174, 1.5273]);
    let neutral = Genome::neutral().to_normalized();
    let (_, out) = env.step(&neutral).unwrap();
    assert!(out.terminated && !out.truncated);
    let clik = episode::run(
        &prepared(&cfg, ScenarioId::Train),
        &mut ConstantScheduler,
        false,
    );
    assert!((out.reward + clik.fitness).abs() < 1e-9 * clik.fitness);
    assert!(matches!(env.step(&neutral), Err(EnvError::NeedsReset(_))));

    env.reset(None).unwrap();
    let err = env.step(&[0.0; 61]).unwrap_err();
    assert!(
        matches!(
            err,
            EnvError::GenomeLength {
                got: 61,
                expected: 62
            }
        ),
        "{err}"
    );
    let mut bad = neutral;
    bad[4] = f64::NAN;
    let err = env.step(&bad).unwrap_err().to_string();
    assert!(err.contains("σ5") && err.contains("NaN"), "{err}");
    bad[4] = 1.5;
    let err = env.step(&bad).unwrap_err().to_string();
    assert!(err.contains("σ5") && err.contains("1.5"), "{err}");
    // A rejected action leaves the episode open.
    assert!(env.step(&neutral).is_ok());
}

#[test]
fn genome_env_random_scenarios_follow_the_seed() {
    let cfg = Config::default();
    let mut a = GenomeEnv::new(
        cfg.clone(),
        ScenarioSource::RandomMonteCarlo,
        RewardTransform::NegLogJ,
    )
    .unwrap();
    let mut b = GenomeEnv::new(
        cfg,
        ScenarioSource::RandomMonteCarlo,
        RewardTransform::NegLogJ,
    )
    .unwrap();
    let oa: Vec<_> = (0..3)
        .map(|i| a.reset(if i == 0 { Some(9) } else { None }).unwrap())
        .collect();
    let ob: Vec<_> = (0..3)
        .map(|i| b.reset(if i == 0 { Some(9) } else { None }).unwrap())
        .collect();
    assert_eq!(oa, ob);
    assert_ne!(oa[0], oa[1]);
    let (_, out) = a.step(&Genome::neutral().to_normalized()).unwrap();
    assert!((out.reward + out.info.fitness.ln()).abs() < 1e-12);
}

#[test]
fn schedule_env_return_is_minus_j() {
    let cfg = Config::default();
    let p = prepared(&cfg, ScenarioId::Test);
    let clik = episode::run(&p, &mut ConstantScheduler, false);
    for interval in [1, 7, 50] {
        let opts = ScheduleEnvConfig {
            decision_interval_steps: interval,
            end_on_violation: false,
            normalize_actions: false,
            reward: RewardTransform::NegJ,
        };
        let mut env =
            ScheduleEnv::new(cfg.clone(), ScenarioSource::Fixed(ScenarioId::Test), opts).unwrap();
        let obs = env.reset(Some(0)).unwrap();
        assert_eq!(obs.len(), SCHEDULE_OBS_DIM);
        let mut ret = 0.0;
        let mut steps = 0;
        loop {
            let (_, out) = env.step(&[1.0, 1.0]).unwrap();
            ret += out.reward;
            steps += 1;
            if out.terminated {
                let result = out.info.result.unwrap();
                assert!((result.fitness - clik.fitness).abs() < 1e-9 * clik.fitness);
                break;
            }
        }
        assert_eq!(steps, p.steps().div_ceil(interval));
        assert!(
            (ret + clik.fitness).abs() < 1e-9 * clik.fitness,
            "interval {interval}: {ret} vs {}",
            clik.fitness
        );
    }
}

#[test]
fn schedule_env_ends_at_a_violation_with_its_penalty() {
    let mut cfg = Config::default();
    cfg.fitness.position_error_limit_m = 0.1; // the test start error is 0.188 m
    let mut env = ScheduleEnv::new(
        cfg.clone(),
        ScenarioSource::Fixed(ScenarioId::Test),
        ScheduleEnvConfig::default(),
    )
    .unwrap();
    env.reset(None).unwrap();
    let (_, out) = env.step(&[1.0, 1.0]).unwrap();
    assert!(out.terminated);
    assert!((out.info.penalty - cfg.fitness.position_penalty).abs() < 1.0);
    assert!(matches!(
        env.step(&[1.0, 1.0]),
        Err(EnvError::NeedsReset(_))
    ));
}

#[test]
fn schedule_env_pays_a_violation_present_at_the_start() {
    let mut cfg = Config::default();
    cfg.arm.joint_limits_rad[2] = [-3.0, 1.5]; // the training start has θ3 = 1.5273
    let mut env = ScheduleEnv::new(
        cfg.clone(),
        ScenarioSource::Fixed(ScenarioId::Train),
        ScheduleEnvConfig::default(),
    )
    .unwrap();
    env.reset(None).unwrap();
    let (_, out) = env.step(&[1.0, 1.0]).unwrap();
    assert!(out.terminated, "end_on_violation ends at once");
    assert!((out.info.penalty - cfg.fitness.joint_limit_penalty).abs() < 1.0);
    let result = out.info.result.unwrap();
    assert!((out.reward + result.fitness).abs() < 1e-6 * result.fitness);
}

#[test]
fn schedule_env_refuses_bad_actions() {
    let cfg = Config::default();
    let mut env = ScheduleEnv::new(
        cfg,
        ScenarioSource::Fixed(ScenarioId::Train),
        ScheduleEnvConfig::default(),
    )
    .unwrap();
    env.reset(None).unwrap();
    for bad in [
        vec![1.0],
        vec![1.0, 1.0, 1.0],
        vec![f64::NAN, 1.0],
        vec![1.0, -0.1],
        vec![2.5, 1.0],
    ] {
        let err = env.step(&bad).unwrap_err();
        assert!(
            matches!(err, EnvError::InvalidAction { .. }),
            "{bad:?}: {err}"
        );
    }
    let msg = env.step(&[1.0, 2.5]).unwrap_err().to_string();
    assert!(
        msg.contains("kd multiplier = 2.5") && msg.contains("[0, 2]"),
        "{msg}"
    );
    assert!(env.step(&[0.5, 1.5]).is_ok());
    let mut ext = ExternalScheduler::new(2.0);
    assert!(ext.set(f64::INFINITY, 1.0).is_err());
}

#[test]
fn unknown_scenarios_are_errors_naming_the_value() {
    let cfg = Config::default();
    let err = GenomeEnv::new(
        cfg.clone(),
        ScenarioSource::Fixed(ScenarioId::MonteCarlo(500)),
        RewardTransform::NegJ,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("mc:500") && err.contains("0..200"), "{err}");
    let mut bad = cfg;
    bad.controller.kp0 = -1.0;
    let err = GenomeEnv::new(
        bad,
        ScenarioSource::Fixed(ScenarioId::Train),
        RewardTransform::NegJ,
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        err.contains("controller.kp0") && err.contains("-1"),
        "{err}"
    );
}

#[test]
fn an_unmodelled_payload_degrades_tracking() {
    let cfg = Config::default();
    let mut heavy = cfg.clone();
    heavy.plant.payload_kg = 0.2;
    let exact = episode::run(
        &prepared(&cfg, ScenarioId::Train),
        &mut ConstantScheduler,
        true,
    );
    let loaded = episode::run(
        &prepared(&heavy, ScenarioId::Train),
        &mut ConstantScheduler,
        true,
    );
    let tail = |r: &EpisodeResult| error_norms(r)[3000..].iter().cloned().fold(0.0, f64::max);
    // Without mismatch the error has converged; with an unknown payload it stays (≈ g·Δm/K_p).
    assert!(
        tail(&exact) < 5e-5 && tail(&loaded) > 1e-3,
        "{} {}",
        tail(&exact),
        tail(&loaded)
    );
    let mut bad = cfg;
    bad.plant.mass_scale[1] = -1.0;
    let err = PreparedScenario::new(&bad, &scenario::training())
        .unwrap_err()
        .to_string();
    assert!(err.contains("plant.mass_scale[1]"), "{err}");
}

#[test]
fn shared_types_can_cross_threads() {
    // The optimizer host evaluates populations in parallel over one prepared scenario.
    fn send_sync<T: Send + Sync>() {}
    send_sync::<PreparedScenario>();
    send_sync::<Genome>();
    send_sync::<Config>();
    send_sync::<EpisodeResult>();
    fn send<T: Send>() {}
    send::<episode::Episode>();
    send::<GenomeEnv>();
    send::<ScheduleEnv>();
}

#[test]
fn episode_result_can_be_read_twice_and_keeps_the_trace() {
    let cfg = Config::default();
    let p = prepared(&cfg, ScenarioId::Train);
    let mut ep = episode::Episode::new(&p, true);
    while !ep.is_done() {
        ep.step(&mut ConstantScheduler);
    }
    let first = ep.result();
    let second = ep.result();
    assert_eq!(first.trace.as_ref().map(Vec::len), Some(first.steps));
    assert_eq!(first, second);
    // The consuming form gives the same result, trace included, and agrees with `run`.
    assert_eq!(ep.into_result(), first);
    assert_eq!(episode::run(&p, &mut ConstantScheduler, true), first);
}
