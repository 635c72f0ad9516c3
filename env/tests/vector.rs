//! The vector environments: both autoreset modes, equality with single envs stepped alone,
//! independence from the thread count and from the warm spin, and refused actions.
#![allow(clippy::unwrap_used)]

use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use gfsclik_env::gym::vector::{
    check_num_envs, Autoreset, GenomeVectorEnv, Outcome, ScheduleVectorEnv, SubEnvInfo, VectorEnv,
    MAX_ENVS, WARM_SPIN,
};
use gfsclik_env::gym::{
    GenomeEnv, RewardTransform, ScenarioSource, ScheduleEnv, ScheduleEnvConfig, ScheduleInfo,
    SCHEDULE_OBS_DIM,
};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::EnvError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TRAIN: ScenarioSource = ScenarioSource::Fixed(ScenarioId::Train);
const TEST: ScenarioSource = ScenarioSource::Fixed(ScenarioId::Test);
const RANDOM: ScenarioSource = ScenarioSource::RandomMonteCarlo;

/// Raw multipliers, 6 decisions of 1 s per training episode.
fn coarse() -> ScheduleEnvConfig {
    ScheduleEnvConfig {
        decision_interval_steps: 1000,
        end_on_violation: true,
        normalize_actions: false,
        reward: RewardTransform::NegJ,
    }
}

/// Normalized actions, 60 decisions of 0.1 s per training episode.
fn fine() -> ScheduleEnvConfig {
    ScheduleEnvConfig {
        decision_interval_steps: 100,
        end_on_violation: true,
        normalize_actions: true,
        reward: RewardTransform::NegJ,
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Everything a schedule step reports, as bits (so equal means bit-identical).
fn schedule_digest(env: &ScheduleVectorEnv, outcomes: &[Outcome<ScheduleInfo>]) -> Vec<u64> {
    let mut d: Vec<u64> = env.observations().flat_map(bits).collect();
    for o in outcomes {
        d.extend([
            o.reward.to_bits(),
            u64::from(o.terminated),
            u64::from(o.truncated),
        ]);
        if let Some(i) = &o.info {
            d.extend(bits(&[
                i.effort,
                i.penalty,
                i.time_s,
                i.gains.kp_scale,
                i.gains.kd_scale,
            ]));
        }
        if let Some(r) = o.episode_result() {
            d.extend(bits(&[r.fitness, r.effort, r.rmse, r.duration_s]));
            d.push(r.steps as u64);
        }
        if let Some(f) = &o.final_observation {
            d.extend(bits(f));
        }
    }
    d
}

/// Random normalized schedule actions, one row per sub-env.
fn random_actions(rng: &mut ChaCha8Rng, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|_| [rng.gen_range(-1.0..=1.0), rng.gen_range(-1.0..=1.0)])
        .collect()
}

/// `steps` steps of `n` randomly scheduled sub-envs on random scenarios, with autoresets,
/// pausing `idle` after every `idle_every` steps; the digest of every step.
fn schedule_run(
    n: usize,
    steps: usize,
    mode: Autoreset,
    idle: Option<(usize, std::time::Duration)>,
) -> Vec<u64> {
    let cfg = Config::default();
    let mut env = VectorEnv::schedule(&cfg, &vec![RANDOM; n], &fine(), mode).unwrap();
    let seeds: Vec<Option<u64>> = (0..n as u64).map(|i| Some(100 + i)).collect();
    env.reset(&seeds, None).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut digest: Vec<u64> = env.observations().flat_map(bits).collect();
    let mut ended = 0;
    for k in 0..steps {
        if let Some((every, pause)) = idle {
            if k % every == every - 1 {
                std::thread::sleep(pause);
            }
        }
        let out = env.step(&random_actions(&mut rng, n)).unwrap();
        ended += out.iter().filter(|o| o.terminated).count();
        digest.extend(schedule_digest(&env, &out));
    }
    assert!(
        ended >= n,
        "only {ended} episodes ended: autoresets not exercised"
    );
    digest
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn next_step_resets_after_the_end_ignoring_the_action() {
    let cfg = Config::default();
    let mut env =
        VectorEnv::schedule(&cfg, &[TRAIN, TEST], &coarse(), Autoreset::NextStep).unwrap();
    let mut single = ScheduleEnv::new(cfg.clone(), TRAIN, coarse()).unwrap();
    assert_eq!(env.autoreset(), Autoreset::NextStep);
    env.reset(&[Some(0), Some(1)], None).unwrap();
    let first = single.reset(Some(0)).unwrap();
    assert_eq!(bits(env.observation(0).unwrap()), bits(&first));
    let mut steps = 0;
    loop {
        let out = env.step(&[[1.0, 1.0], [1.0, 1.0]]).unwrap();
        let (alone_obs, alone) = single.step(&[1.0, 1.0]).unwrap();
        steps += 1;
        assert_eq!(out[0].reward.to_bits(), alone.reward.to_bits());
        assert_eq!(bits(env.observation(0).unwrap()), bits(&alone_obs));
        assert!(out[0].final_observation.is_none());
        if out[0].terminated {
            let result = out[0].episode_result().unwrap();
            assert_eq!(Some(result), alone.info.result.as_deref());
            break;
        }
        assert!(out[0].episode_result().is_none());
    }
    assert_eq!(steps, 6);
    // The step after the end resets the sub-env: the action (NaN here) is ignored, reward 0,
    // flags false, no info, and the observation is the next episode's first.
    let out = env.step(&[[f64::NAN, f64::NAN], [1.0, 1.0]]).unwrap();
    assert_eq!(out[0].reward.to_bits(), 0.0f64.to_bits());
    assert!(!out[0].terminated && !out[0].truncated);
    assert!(out[0].info.is_none() && out[0].final_observation.is_none());
    assert_eq!(
        bits(env.observation(0).unwrap()),
        bits(&single.reset(None).unwrap())
    );
    // Then it steps again.
    let out = env.step(&[[1.0, 1.0], [1.0, 1.0]]).unwrap();
    let (_, alone) = single.step(&[1.0, 1.0]).unwrap();
    assert_eq!(out[0].reward.to_bits(), alone.reward.to_bits());
    assert!(out[0].info.is_some());
}

#[test]
fn same_step_resets_at_once_and_returns_the_terminal_observation() {
    let cfg = Config::default();
    let mut env =
        VectorEnv::schedule(&cfg, &[RANDOM, TRAIN], &coarse(), Autoreset::SameStep).unwrap();
    let mut single = ScheduleEnv::new(cfg.clone(), RANDOM, coarse()).unwrap();
    assert_eq!(env.autoreset().name(), "same_step");
    env.reset(&[Some(3), None], None).unwrap();
    single.reset(Some(3)).unwrap();
    let first_scenario = env.scenario_names()[0].clone().unwrap();
    let mut ends = 0;
    for step in 0..8 {
        let out = env.step(&[[1.0, 1.0], [1.0, 1.0]]).unwrap();
        let (alone_obs, alone) = single.step(&[1.0, 1.0]).unwrap();
        assert_eq!(
            out[0].reward.to_bits(),
            alone.reward.to_bits(),
            "step {step}"
        );
        assert_eq!(out[0].terminated, alone.terminated);
        if alone.terminated {
            ends += 1;
            // The terminal observation comes separately; the row holds the next episode's
            // first observation, from the continued stream.
            let terminal = out[0].final_observation.as_ref().unwrap();
            assert_eq!(bits(terminal), bits(&alone_obs));
            assert_eq!(out[0].episode_result(), alone.info.result.as_deref());
            assert_eq!(
                bits(env.observation(0).unwrap()),
                bits(&single.reset(None).unwrap())
            );
            assert_ne!(env.scenario_names()[0].as_ref(), Some(&first_scenario));
        } else {
            assert!(out[0].final_observation.is_none());
            assert_eq!(bits(env.observation(0).unwrap()), bits(&alone_obs));
        }
    }
    assert!(ends >= 1, "no episode ended");
}

#[test]
fn a_schedule_vector_equals_single_envs_stepped_alone() {
    let cfg = Config::default();
    let sources = [
        TRAIN,
        TEST,
        ScenarioSource::Fixed(ScenarioId::MonteCarlo(3)),
        RANDOM,
    ];
    let mut env = VectorEnv::schedule(&cfg, &sources, &fine(), Autoreset::NextStep).unwrap();
    let mut singles: Vec<ScheduleEnv> = sources
        .iter()
        .map(|&s| ScheduleEnv::new(cfg.clone(), s, fine()).unwrap())
        .collect();
    let seeds = [Some(11), Some(12), Some(13), Some(14)];
    env.reset(&seeds, None).unwrap();
    let mut ended = vec![false; sources.len()];
    for (single, seed) in singles.iter_mut().zip(seeds) {
        single.reset(seed).unwrap();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut autoresets = 0;
    for _ in 0..150 {
        let actions = random_actions(&mut rng, sources.len());
        let out = env.step(&actions).unwrap();
        for (i, single) in singles.iter_mut().enumerate() {
            if ended[i] {
                // gymnasium's NEXT_STEP, by hand.
                let obs = single.reset(None).unwrap();
                assert_eq!(bits(env.observation(i).unwrap()), bits(&obs));
                assert!(out[i].info.is_none());
                ended[i] = false;
                autoresets += 1;
                continue;
            }
            let (alone_obs, alone) = single.step(&actions[i]).unwrap();
            assert_eq!(bits(env.observation(i).unwrap()), bits(&alone_obs));
            assert_eq!(out[i].reward.to_bits(), alone.reward.to_bits());
            assert_eq!(out[i].terminated, alone.terminated);
            let info = out[i].info.as_ref().unwrap();
            assert_eq!(
                bits(&[
                    info.effort,
                    info.penalty,
                    info.time_s,
                    info.gains.kp_scale,
                    info.gains.kd_scale,
                ]),
                bits(&[
                    alone.info.effort,
                    alone.info.penalty,
                    alone.info.time_s,
                    alone.info.gains.kp_scale,
                    alone.info.gains.kd_scale
                ])
            );
            assert_eq!(info.episode_result(), alone.info.result.as_deref());
            ended[i] = alone.terminated;
        }
    }
    assert!(autoresets >= sources.len(), "{autoresets} autoresets");
    let names = env.scenario_names();
    for (name, single) in names.iter().zip(&singles) {
        assert_eq!(name.as_deref(), single.scenario().map(|s| s.name.as_str()));
    }
}

#[test]
fn a_genome_vector_equals_single_envs_stepped_alone() {
    let cfg = Config::default();
    let sources = [TRAIN, RANDOM, RANDOM];
    let reward = RewardTransform::NegLogJ;
    let mut env = GenomeVectorEnv::genome(&cfg, &sources, reward, Autoreset::NextStep).unwrap();
    let mut singles: Vec<GenomeEnv> = sources
        .iter()
        .map(|&s| GenomeEnv::new(cfg.clone(), s, reward).unwrap())
        .collect();
    env.reset(&[Some(5), Some(6), Some(7)], None).unwrap();
    for (single, seed) in singles.iter_mut().zip([5, 6, 7]) {
        single.reset(Some(seed)).unwrap();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for step in 0..4 {
        let actions: Vec<Vec<f64>> = (0..3)
            .map(|_| {
                (0..GenomeEnv::ACTION_DIM)
                    .map(|_| rng.gen_range(-1.0..=1.0))
                    .collect()
            })
            .collect();
        let out = env.step(&actions).unwrap();
        for (i, single) in singles.iter_mut().enumerate() {
            if step % 2 == 1 {
                // Every episode lasts one step: odd steps are autoresets.
                assert_eq!(
                    bits(env.observation(i).unwrap()),
                    bits(&single.reset(None).unwrap())
                );
                assert!(out[i].info.is_none() && !out[i].terminated);
                continue;
            }
            let (alone_obs, alone) = single.step(&actions[i]).unwrap();
            assert_eq!(bits(env.observation(i).unwrap()), bits(&alone_obs));
            assert_eq!(out[i].reward.to_bits(), alone.reward.to_bits());
            assert!(out[i].terminated);
            assert_eq!(out[i].episode_result(), Some(&alone.info));
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    // 37 sub-envs: several chunks on 2 and 4 threads (a chunk has at least 8).
    let runs: Vec<Vec<u64>> = [1, 2, 4]
        .iter()
        .map(|&t| pool(t).install(|| schedule_run(37, 150, Autoreset::NextStep, None)))
        .collect();
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0], runs[2]);
    let same_step: Vec<Vec<u64>> = [1, 4]
        .iter()
        .map(|&t| pool(t).install(|| schedule_run(37, 100, Autoreset::SameStep, None)))
        .collect();
    assert_eq!(same_step[0], same_step[1]);

    let genome = |threads: usize| {
        pool(threads).install(|| {
            let cfg = Config::default();
            let mut env = GenomeVectorEnv::genome(
                &cfg,
                &[RANDOM; 6],
                RewardTransform::NegJ,
                Autoreset::SameStep,
            )
            .unwrap();
            let seeds: Vec<Option<u64>> = (0..6).map(Some).collect();
            env.reset(&seeds, None).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut d = Vec::new();
            for _ in 0..2 {
                let actions: Vec<Vec<f64>> = (0..6)
                    .map(|_| (0..62).map(|_| rng.gen_range(-1.0..=1.0)).collect())
                    .collect();
                for o in env.step(&actions).unwrap() {
                    d.push(o.reward.to_bits());
                    d.extend(bits(o.final_observation.as_ref().unwrap()));
                }
                d.extend(env.observations().flat_map(bits));
            }
            d
        })
    };
    assert_eq!(genome(1), genome(2));
    assert_eq!(genome(1), genome(4));
}

#[test]
fn the_warm_spin_changes_nothing_after_idling() {
    // Pauses longer than the spin, so the workers have gone to sleep between some steps and
    // are still spinning between others: the results are those of a fresh env run straight.
    let pause = WARM_SPIN * 6;
    let straight = pool(1).install(|| schedule_run(20, 60, Autoreset::NextStep, None));
    for threads in [2, 4] {
        let pool = pool(threads);
        let idle = pool.install(|| schedule_run(20, 60, Autoreset::NextStep, Some((7, pause))));
        assert_eq!(idle, straight, "{threads} threads");
        // The same pool again, warm from the run before.
        let again = pool.install(|| schedule_run(20, 60, Autoreset::NextStep, None));
        assert_eq!(again, straight, "{threads} threads, warm pool");
    }
}

#[test]
fn a_bad_action_names_its_sub_env_and_moves_none() {
    let cfg = Config::default();
    let make = || {
        let mut env = VectorEnv::schedule(&cfg, &[TRAIN; 4], &fine(), Autoreset::NextStep).unwrap();
        env.reset(&[Some(0); 4], None).unwrap();
        env
    };
    let mut env = make();
    let good = [[0.0, 0.0]; 4];
    for (index, bad, needle) in [
        (2, vec![0.0, f64::NAN], "kd multiplier = NaN"),
        (1, vec![1.5, 0.0], "kp multiplier = 1.5"),
        (3, vec![0.0, -2.0], "kd multiplier = -2"),
        (0, vec![0.0, 0.0, 0.0], "3 values"),
        (1, vec![0.0], "1 values"),
    ] {
        let mut actions: Vec<Vec<f64>> = good.iter().map(|a| a.to_vec()).collect();
        actions[index] = bad;
        let err = env.step(&actions).unwrap_err();
        match &err {
            EnvError::SubEnvAction { index: i, source } => {
                assert_eq!(*i, index);
                assert!(
                    matches!(**source, EnvError::InvalidAction { .. }),
                    "{source:?}"
                );
            }
            other => panic!("unexpected {other:?}"),
        }
        let text = err.to_string();
        assert!(text.starts_with(&format!("sub-env {index}: ")), "{text}");
        assert!(text.contains(needle), "{text}");
    }
    let err = env.step(&good[..3]).unwrap_err();
    assert!(matches!(err, EnvError::InvalidAction { .. }), "{err:?}");
    assert!(err.to_string().contains("3 action rows"), "{err}");
    // Nothing moved: the env steps as a fresh one.
    let mut fresh = make();
    let a = env.step(&good).unwrap();
    let b = fresh.step(&good).unwrap();
    assert_eq!(schedule_digest(&env, &a), schedule_digest(&fresh, &b));

    // A genome out of range is refused the same way.
    let mut genome = GenomeVectorEnv::genome(
        &cfg,
        &[TRAIN; 3],
        RewardTransform::NegJ,
        Autoreset::NextStep,
    )
    .unwrap();
    genome.reset(&[None; 3], None).unwrap();
    let mut actions: Vec<Vec<f64>> = vec![Genome::neutral().to_normalized().to_vec(); 3];
    actions[1][7] = 1.5;
    let err = genome.step(&actions).unwrap_err();
    assert!(
        matches!(err, EnvError::SubEnvAction { index: 1, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("1.5"), "{err}");
    actions[1].pop();
    let err = genome.step(&actions).unwrap_err().to_string();
    assert!(err.starts_with("sub-env 1: genome has 61 genes"), "{err}");
}

#[test]
fn stepping_before_reset_is_refused() {
    let cfg = Config::default();
    let mut env = VectorEnv::schedule(&cfg, &[TRAIN; 3], &coarse(), Autoreset::NextStep).unwrap();
    let err = env.step(&[[1.0, 1.0]; 3]).unwrap_err();
    assert_eq!(err, EnvError::SubEnvNotReset { index: 0 });
    assert_eq!(
        err.to_string(),
        "sub-env 0 was never reset: call reset before step"
    );
    // A partial reset leaves the others fresh.
    env.reset(&[None; 3], Some(&[true, false, true])).unwrap();
    assert_eq!(
        env.step(&[[1.0, 1.0]; 3]).unwrap_err(),
        EnvError::SubEnvNotReset { index: 1 }
    );
    assert_eq!(env.observation(1).unwrap(), &[0.0; SCHEDULE_OBS_DIM]);
    assert!(env.observation(3).is_none());
    assert!(env.scenario_names()[1].is_none());
    env.reset(&[None; 3], Some(&[false, true, false])).unwrap();
    assert_eq!(env.step(&[[1.0, 1.0]; 3]).unwrap().len(), 3);
    // Seeds and masks of the wrong length name themselves.
    let err = env.reset(&[None; 2], None).unwrap_err().to_string();
    assert!(err.contains("`seeds`"), "{err}");
    let err = env
        .reset(&[None; 3], Some(&[true]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("`reset_mask`"), "{err}");
}

#[test]
fn the_number_of_envs_is_checked_before_anything_is_built() {
    assert_eq!(check_num_envs(1usize).unwrap(), 1);
    assert_eq!(check_num_envs(MAX_ENVS).unwrap(), MAX_ENVS);
    for text in [
        check_num_envs(0usize).unwrap_err().to_string(),
        check_num_envs(-3i64).unwrap_err().to_string(),
        check_num_envs(u64::MAX).unwrap_err().to_string(),
    ] {
        assert!(
            text.starts_with("invalid parameter `num_envs` = "),
            "{text}"
        );
        assert!(
            text.ends_with(&format!("expected an integer in 1..={MAX_ENVS}")),
            "{text}"
        );
    }
    // Past the cap, whatever the size: the memory it would take, compactly.
    for (n, estimate) in [
        (
            1i128 << 64,
            "18446744073709551616 (about 4.98e15 GiB at ~290 KB per sub-env)",
        ),
        (
            1i128 << 31,
            "2147483648 (about 580000 GiB at ~290 KB per sub-env)",
        ),
        (
            1_000_000,
            "1000000 (about 270.1 GiB at ~290 KB per sub-env)",
        ),
        (i128::MAX, "(about 4.60e34 GiB at ~290 KB per sub-env)"),
    ] {
        let text = check_num_envs(n).unwrap_err().to_string();
        assert!(
            text.contains(estimate) && text.ends_with("expected an integer in 1..=4096"),
            "{text}"
        );
    }
    let mut built = 0;
    let too_many = vec![RANDOM; MAX_ENVS + 1];
    let err = VectorEnv::new(&too_many, Autoreset::NextStep, |s| {
        built += 1;
        ScheduleEnv::new(Config::default(), s, coarse())
    })
    .err()
    .unwrap();
    assert!(
        err.to_string().contains(&(MAX_ENVS + 1).to_string()),
        "{err}"
    );
    let none: Result<ScheduleVectorEnv, _> = VectorEnv::new(&[], Autoreset::NextStep, |s| {
        built += 1;
        ScheduleEnv::new(Config::default(), s, coarse())
    });
    assert!(none.is_err());
    assert_eq!(built, 0);
}

#[test]
fn autoreset_modes_parse_by_name() {
    for mode in [Autoreset::NextStep, Autoreset::SameStep] {
        assert_eq!(mode.name().parse::<Autoreset>().unwrap(), mode);
    }
    assert_eq!(
        "never".parse::<Autoreset>().unwrap_err().to_string(),
        "invalid parameter `autoreset` = \"never\": expected \"next_step\" or \"same_step\""
    );
}

#[test]
fn action_bounds_follow_the_sub_env() {
    let cfg = Config::default();
    let raw = VectorEnv::schedule(&cfg, &[TRAIN], &coarse(), Autoreset::NextStep).unwrap();
    let norm = VectorEnv::schedule(&cfg, &[TRAIN], &fine(), Autoreset::NextStep).unwrap();
    let genome =
        GenomeVectorEnv::genome(&cfg, &[TRAIN], RewardTransform::NegJ, Autoreset::NextStep)
            .unwrap();
    let single = ScheduleEnv::new(cfg.clone(), TRAIN, coarse()).unwrap();
    assert_eq!(raw.action_bounds(), single.action_range());
    assert_eq!(norm.action_bounds(), (-1.0, 1.0));
    assert_eq!(genome.action_bounds(), (-1.0, 1.0));
    assert_eq!(genome.num_envs(), 1);
    assert_eq!(genome.envs().len(), 1);
}
