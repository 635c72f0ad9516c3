"""Benchmark tasks from Python: ``gfsclik.tasks``, ``evaluate_task`` (and its per-instance
companion), ``task_evaluation``, the envs and vector envs with ``task=`` (both checkers,
seeding, pickling), a per-step policy on a held-out set, and the study runners on a task."""

from __future__ import annotations

import pickle
import warnings

import gymnasium
import numpy as np
import pytest

import gfsclik
from gfsclik import ConfigError, GenomeError, GfsClikEnv, GfsClikScheduleEnv, StudyError
from gfsclik.bench import policy_set_metrics

# torch and its lazily imported torch._dynamo (which its optimizers import on first use) are
# imported before any test runs: imported after the env checkers had run, torch._dynamo
# crashed the interpreter (a segfault inside its import) when this file ran alone. In the
# whole suite test_bench_runners imports them first anyway.
pytest.importorskip("stable_baselines3")
pytest.importorskip("torch._dynamo")

#: Small sets, so every test takes a second or two: paths 3 train / 4 + test held out.
SMALL = {
    "tasks": {
        "paths": {"train_count": 3, "heldout_count": 4},
        "paths-accurate": {"train_count": 2, "heldout_count": 2},
        "payload": {"train_count": 3, "heldout_count": 2},
        "conveyor": {"train_count": 2, "heldout_count": 2},
        "noisy": {"train_count": 2, "heldout_count": 2},
        "saturated": {"train_count": 2, "heldout_count": 2},
        "disturbed": {"train_count": 2, "heldout_count": 2},
    },
    "monte_carlo": {"count": 3},
}
METRIC_KEYS = {"fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded"}


def _genomes(n, seed=0):
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (n, 62))


def _listed(task):
    return next(t for t in gfsclik.tasks(SMALL) if t["task"] == task)


# --- tasks, evaluate_task, task_evaluation ---------------------------------------------------


def test_tasks_list_every_task_with_its_instance_names_and_counts():
    listed = gfsclik.tasks(SMALL)
    assert [t["task"] for t in listed] == [
        "paper", "paths", "paths-accurate", "payload", "conveyor", "noisy", "saturated",
        "disturbed",
    ]
    for t in listed:
        # Only the tasks with effects have a set drawn outside their training ranges.
        has_ood = t["task"] in ("noisy", "saturated", "disturbed")
        assert ("heldout_ood" in t) == has_ood
        if has_ood:
            assert t["heldout_ood"] == [f"{t['task']}/heldout-ood:{i}" for i in range(2)]
            assert t["heldout"] == [f"{t['task']}/heldout:{i}" for i in range(2)]
    paper, paths = listed[0], listed[1]
    assert paper["train"] == ["train"] and paper["heldout"] == ["test", "mc:0", "mc:1", "mc:2"]
    assert paths["train"] == [f"paths/train:{i}" for i in range(3)]
    assert paths["heldout"] == [f"paths/heldout:{i}" for i in range(5)]
    assert (paths["train_count"], paths["heldout_count"]) == (3, 5)
    for t in listed:
        assert t["description"] and len(t["definition_hash"]) == 16
    # The defaults: 16 training instances, 200 held out plus `test`.
    default = next(t for t in gfsclik.tasks() if t["task"] == "payload")
    assert (default["train_count"], default["heldout_count"]) == (16, 201)
    assert default["definition_hash"] != next(
        t for t in listed if t["task"] == "payload"
    )["definition_hash"]


def test_evaluate_task_is_the_mean_of_the_instances_simulated_one_by_one():
    X = _genomes(3)
    genomes = [gfsclik.Genome.from_normalized(x) for x in X]
    for task, split in [("paths", "train"), ("payload", "heldout"), ("paths-accurate", "train")]:
        j = gfsclik.evaluate_task(X, task, split, config=SMALL, normalized=True)
        assert j.shape == (3,) and j.dtype == np.float64
        names = _listed(task)[split]
        rows = gfsclik.evaluate_task_instances(X, task, split, config=SMALL, normalized=True)
        assert len(rows) == 3 and all(len(r) == len(names) for r in rows)
        for g, value, row in zip(genomes, j, rows):
            single = [
                gfsclik.simulate(n, "gfs", g, config=SMALL, trace=False).fitness for n in names
            ]
            assert [m["fitness"] for m in row] == single
            assert set(row[0]) == METRIC_KEYS
            assert value == sum(single) / len(single)
    # The paper task's training set is the training scenario.
    assert np.array_equal(
        gfsclik.evaluate_task(X, "paper", config=SMALL, normalized=True),
        gfsclik.evaluate_batch(X, "train", config=SMALL, normalized=True),
    )
    assert gfsclik.evaluate_task(np.zeros((0, 62)), "paths", config=SMALL).shape == (0,)


def test_bad_tasks_splits_configs_and_genomes_are_refused_with_the_value():
    X = _genomes(1)
    with pytest.raises(ConfigError, match="`path`.*paths-accurate"):
        gfsclik.evaluate_task(X, "path", normalized=True)
    with pytest.raises(ConfigError, match="`test`.*`heldout`"):
        gfsclik.evaluate_task(X, "paths", "test", normalized=True)
    with pytest.raises(ConfigError, match="invalid argument `task`: is a int"):
        gfsclik.evaluate_task(X, 3, normalized=True)
    with pytest.raises(ConfigError, match=r"tasks\.paths\.train_count.* 0"):
        gfsclik.evaluate_task(X, "paths", config={"tasks": {"paths": {"train_count": 0}}}, normalized=True)
    with pytest.raises(ConfigError, match=r"rmse_ratio.*-1"):
        gfsclik.tasks({"tasks": {"paths-accurate": {"rmse_ratio": -1.0}}})
    with pytest.raises(ConfigError, match=r"payload_kg"):
        gfsclik.task_evaluation(
            "payload", "train", [], config={"tasks": {"payload": {"payload_kg": [0.5, 0.1]}}}
        )
    with pytest.raises(GenomeError, match="shape"):
        gfsclik.evaluate_task(np.zeros((2, 61)), "paths", config=SMALL)


def test_task_evaluation_of_a_genomes_metrics_is_its_set_evaluation():
    X = np.zeros((1, 62))  # the neutral genome: plain CLIK up to rounding
    rows = gfsclik.evaluate_task_instances(X, "paths", "heldout", config=SMALL, normalized=True)
    e = gfsclik.task_evaluation("paths", "heldout", rows[0], config=SMALL)
    assert (e["task"], e["split"], e["count"]) == ("paths", "heldout", 5)
    assert e["mean_fitness"] == gfsclik.evaluate_task(
        X, "paths", "heldout", config=SMALL, normalized=True
    )[0]
    assert e["mean_fitness"] == pytest.approx(e["clik_mean_fitness"], rel=1e-9)
    assert e["median_effort_ratio"] == pytest.approx(1.0, rel=1e-9)
    assert e["median_rmse_ratio"] == pytest.approx(1.0, rel=1e-9)
    # Plain CLIK's own violations are not filtered out of the sets: the neutral genome matches them.
    assert e["violations"] == e["clik_violations"]
    assert set(e) == {
        "task", "split", "count", "mean_fitness", "clik_mean_fitness", "median_effort_ratio",
        "median_rmse_ratio", "effort_lower", "rmse_better", "fitness_better", "violations",
        "clik_violations",
    }
    # Extra keys (a whole episode_result) are fine; wrong counts and bad values are not.
    full = [dict(m, scenario="x", steps=6000) for m in rows[0]]
    assert gfsclik.task_evaluation("paths", "heldout", full, config=SMALL) == e
    with pytest.raises(StudyError, match=r"4 results on paths/heldout.*\(5\)"):
        gfsclik.task_evaluation("paths", "heldout", rows[0][:4], config=SMALL)
    bad = [dict(m) for m in rows[0]]
    bad[2]["rmse"] = float("nan")
    with pytest.raises(StudyError, match="paths/heldout:2"):
        gfsclik.task_evaluation("paths", "heldout", bad, config=SMALL)
    with pytest.raises(StudyError, match=r"per_instance_metrics\[0\] has no `effort`"):
        gfsclik.task_evaluation("paths", "heldout", [{"fitness": 1.0}] * 5, config=SMALL)


# --- the envs with task= --------------------------------------------------------------------


def _no_warnings(check, env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check(env)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize(
    "make",
    [
        lambda: GfsClikEnv(task="paths", config=SMALL),
        lambda: GfsClikEnv(task="payload", split="heldout", config=SMALL),
        lambda: GfsClikEnv(task="conveyor", split="heldout", config=SMALL),
        lambda: GfsClikEnv(task="noisy", config=SMALL),
        lambda: GfsClikEnv(task="saturated", split="heldout-ood", config=SMALL),
        lambda: GfsClikScheduleEnv(task="noisy", decision_interval=50, config=SMALL),
        lambda: GfsClikScheduleEnv(task="disturbed", split="heldout-ood", decision_interval=100,
                                   config=SMALL),
        lambda: gymnasium.make("GfsClikSchedule-v0", task="saturated", decision_interval=100,
                               config=SMALL).unwrapped,
        lambda: gymnasium.make("GfsClik-v0", task="paths", config=SMALL).unwrapped,
        lambda: GfsClikScheduleEnv(task="paths", decision_interval=50, config=SMALL),
        lambda: gymnasium.make(
            "GfsClikSchedule-v0", task="paths-accurate", split="heldout", decision_interval=100,
            config=SMALL,
        ).unwrapped,
    ],
)
def test_task_envs_pass_both_checkers_without_warnings(make):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    _no_warnings(check_env, make())
    _no_warnings(sb3_check_env, make())


def _names(env, seed, n):
    out = []
    for k in range(n):
        env.reset(seed=seed if k == 0 else None)
        out.append(env.unwrapped.scenario_name)
    return out


def test_each_reset_draws_a_seeded_instance_of_the_training_set():
    env = gymnasium.make("GfsClik-v0", task="paths", config=SMALL)
    instances = env.unwrapped.instances
    assert instances == _listed("paths")["train"]
    a = _names(env, 7, 30)
    assert a == _names(env, 7, 30) and a != _names(env, 8, 30)
    assert set(a) == set(instances)  # 30 uniform draws from 3 reach every instance
    # The observation describes the instance, as a fixed-scenario env's does; the step's
    # info names it, and its J is the instance's.
    obs, _ = env.reset(seed=7)
    fixed = GfsClikEnv(scenario=a[0], config=SMALL)
    assert np.array_equal(obs, fixed.reset(seed=0)[0])
    _, reward, _, _, info = env.step(np.zeros(62, np.float32))
    assert info["scenario"] == a[0]
    assert info["fitness"] == fixed.step(np.zeros(62, np.float32))[4]["fitness"] == -reward
    # The per-step env: the episode result names the instance.
    sched = gymnasium.make("GfsClikSchedule-v0", task="payload", decision_interval=1000,
                           config=SMALL)
    sched.reset(seed=1)
    while True:
        _, _, terminated, _, info = sched.step(np.zeros(2, np.float32))
        if terminated:
            break
    assert info["episode_result"]["scenario"] == sched.unwrapped.scenario_name
    assert info["episode_result"]["scenario"] in _listed("payload")["train"]
    assert sched.unwrapped.max_episode_decisions >= sched.unwrapped._core.episode_decisions


def test_conveyor_envs_reset_and_step_on_the_conveyor_sets():
    conveyor = _listed("conveyor")
    assert conveyor["train"] == ["conveyor/train:0", "conveyor/train:1"]
    # No paper `test` at the end of the conveyor's held-out set.
    assert conveyor["heldout"] == ["conveyor/heldout:0", "conveyor/heldout:1"]
    env = gymnasium.make("GfsClik-v0", task="conveyor", config=SMALL)
    obs, _ = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape
    assert env.unwrapped.scenario_name in conveyor["train"]
    _, reward, terminated, _, info = env.step(np.zeros(62, np.float32))
    assert terminated and np.isfinite(reward) and info["scenario"] in conveyor["train"]
    fixed = GfsClikEnv(scenario=info["scenario"], config=SMALL)
    fixed.reset(seed=0)
    assert info["fitness"] == fixed.step(np.zeros(62, np.float32))[4]["fitness"] == -reward
    sched = gymnasium.make("GfsClikSchedule-v0", task="conveyor", split="heldout",
                           decision_interval=500, config=SMALL)
    sched.reset(seed=1)
    while True:
        _, reward, terminated, _, info = sched.step(np.zeros(2, np.float32))
        assert np.isfinite(reward)
        if terminated:
            break
    assert info["episode_result"]["scenario"] in conveyor["heldout"]
    # The set fitness of a genome on the held-out conveyor set: the zero-shot protocol.
    X = _genomes(2)
    j = gfsclik.evaluate_task(X, "conveyor", "heldout", config=SMALL, normalized=True)
    for x, value in zip(X, j):
        g = gfsclik.Genome.from_normalized(x)
        single = [gfsclik.simulate(n, "gfs", g, config=SMALL, trace=False).fitness
                  for n in conveyor["heldout"]]
        assert value == pytest.approx(np.mean(single), rel=1e-12)


def test_task_and_scenario_are_exclusive_and_split_needs_a_task():
    with pytest.raises(ConfigError, match="`task`.*\"paths\".*`scenario`.*\"test\""):
        GfsClikEnv(scenario="test", task="paths", config=SMALL)
    with pytest.raises(ConfigError, match="`split`.*\"heldout\".*without a task"):
        GfsClikScheduleEnv(split="heldout")
    with pytest.raises(ConfigError, match="`nope`"):
        gymnasium.make("GfsClikSchedule-v0", task="nope")
    with pytest.raises(ConfigError, match="`test`"):
        GfsClikEnv(task="paths", split="test", config=SMALL)
    with pytest.raises(ConfigError, match="tasks.paths.heldout_count"):
        GfsClikEnv(task="paths", config={"tasks": {"paths": {"heldout_count": 0}}})
    with pytest.raises(ConfigError, match="task"):
        gfsclik.GfsClikVectorEnv(2, scenario="train", task="paths", config=SMALL)


def test_reset_options_pick_an_instance_and_task_envs_pickle():
    env = GfsClikScheduleEnv(task="paths", split="heldout", decision_interval=500, config=SMALL)
    env.reset(seed=0, options={"scenario": "paths/heldout:4"})
    assert env.scenario_name == "paths/heldout:4"
    env.reset(options={"scenario": "mc:1"})
    assert env.scenario_name == "mc:1"
    env.reset()
    assert env.scenario_name.startswith("paths/heldout:")
    genome = GfsClikEnv(task="payload", reward="signed_log", config=SMALL)
    for e in (env, genome):
        e.reset(seed=3)
        clone = pickle.loads(pickle.dumps(e))
        assert clone._kwargs == e._kwargs and clone._kwargs["task"] in ("paths", "payload")
        assert _names(clone, 3, 6) == _names(e, 3, 6)


def test_native_vector_envs_on_a_task_equal_sync_vector_envs_of_the_single_envs():
    for env_id, kwargs, action in [
        ("GfsClik-v0", {"task": "paths"}, np.zeros((3, 62), np.float32)),
        ("GfsClikSchedule-v0", {"task": "payload", "decision_interval": 1500},
         np.zeros((3, 2), np.float32)),
        ("GfsClik-v0", {"task": "disturbed"}, np.zeros((3, 62), np.float32)),
        ("GfsClikSchedule-v0", {"task": "noisy", "decision_interval": 1500},
         np.zeros((3, 2), np.float32)),
    ]:
        kwargs = dict(kwargs, config=SMALL)
        native = gymnasium.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point",
                                    **kwargs)
        sync = gymnasium.vector.SyncVectorEnv(
            [lambda env_id=env_id, kwargs=kwargs: gymnasium.make(
                env_id, disable_env_checker=True, **kwargs
            )] * 3
        )
        a, _ = native.reset(seed=5)
        b, _ = sync.reset(seed=5)
        assert np.array_equal(a, b)
        for _ in range(10):
            oa, ra, ta, _, ia = native.step(action)
            ob, rb, tb, _, ib = sync.step(action)
            assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(ta, tb)
        names = native.unwrapped.scenarios()
        assert all(n.startswith(kwargs["task"] + "/train:") for n in names)


# --- a per-step policy on the held-out set ---------------------------------------------------


def test_a_per_step_policy_is_evaluated_on_the_held_out_set_like_a_genome():
    names = _listed("paths")["heldout"]
    plain = policy_set_metrics(
        lambda obs: np.zeros(2, np.float32), names, task="paths", split="heldout",
        decision_interval=100, config=SMALL,
    )
    assert len(plain) == 5 and all(set(m) == METRIC_KEYS for m in plain)
    e = gfsclik.task_evaluation("paths", "heldout", plain, config=SMALL)
    # Unit multipliers are plain CLIK: the policy ties with the baseline on every instance.
    assert e["mean_fitness"] == pytest.approx(e["clik_mean_fitness"], rel=1e-9)
    assert e["median_effort_ratio"] == pytest.approx(1.0, rel=1e-9)

    # A policy that reads its observation: half the gains when the error is small. Its metrics
    # are those of a fresh rollout, instance by instance, and its evaluation follows them.
    def soft(obs):
        return np.full(2, -0.5 if obs[4] < 0.05 else 0.0, np.float32)

    soft_m = policy_set_metrics(soft, names, task="paths", split="heldout",
                                decision_interval=100, config=SMALL)
    env = GfsClikScheduleEnv(scenario=names[3], decision_interval=100, end_on_violation=False,
                             config=SMALL)
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, _, info = env.step(soft(obs))
        if terminated:
            break
    assert {k: info["episode_result"][k] for k in METRIC_KEYS} == soft_m[3]
    s = gfsclik.task_evaluation("paths", "heldout", soft_m, config=SMALL)
    assert s["effort_lower"] == sum(a["effort"] < b["effort"] for a, b in zip(soft_m, plain))
    assert s["mean_fitness"] == sum(m["fitness"] for m in soft_m) / len(soft_m)
    assert soft_m != plain and s["median_effort_ratio"] != 1.0


# --- the study runners on a task -------------------------------------------------------------


PYCMA = {
    "id": "pycma",
    "kind": "python",
    "factory": "gfsclik.bench.optimizers:PyCma",
    "config": {"sigma0": 0.3, "popsize": 4},
}
PPO_SCHEDULE = {
    "id": "ppo-schedule",
    "kind": "sb3",
    "algorithm": "PPO",
    "env": "GfsClikSchedule-v0",
    "decision_interval_ms": 500,
    "hyperparameters": {"n_steps": 32, "batch_size": 16, "n_epochs": 1},
}
PPO_GENOME = {
    "id": "ppo-genome",
    "kind": "sb3",
    "algorithm": "PPO",
    "env": "GfsClik-v0",
    "hyperparameters": {"n_steps": 8, "batch_size": 8, "n_epochs": 1},
}


def test_a_python_optimizer_trains_on_the_training_set_with_the_budget_in_episodes():
    pytest.importorskip("cma")
    from gfsclik.bench import run_python_optimizer

    o = run_python_optimizer(PYCMA, scenario="train", seed=0, budget=20, config=SMALL,
                             task="paths")
    # 3 episodes per evaluation: 6 evaluations (18 episodes) fit in 20.
    assert o.episodes == 18 and o.extra["evaluations"] == 6
    assert o.extra["episodes_per_evaluation"] == 3 and o.extra["task"] == "paths"
    assert all(e % 3 == 0 for e, _ in o.curve) and o.curve[-1][0] == 18
    raw = np.array(o.solution["genome_raw"])
    assert gfsclik.evaluate_task(raw[None, :], "paths", config=SMALL)[0] == o.curve[-1][1]
    again = run_python_optimizer(PYCMA, scenario="train", seed=0, budget=20, config=SMALL,
                                 task="paths")
    assert again.curve == o.curve and again.solution == o.solution
    with pytest.raises(ConfigError, match="budget = 2.*at least 3"):
        run_python_optimizer(PYCMA, scenario="train", seed=0, budget=2, config=SMALL,
                             task="paths")
    with pytest.raises(ConfigError, match="`task` = 'nope'"):
        run_python_optimizer(PYCMA, scenario="train", seed=0, budget=20, config=SMALL,
                             task="nope")


def test_an_sb3_policy_trains_on_a_task_and_is_evaluated_on_both_sets(tmp_path):
    pytest.importorskip("stable_baselines3")
    import stable_baselines3

    from gfsclik.bench import run_sb3

    o = run_sb3(PPO_SCHEDULE, scenario="train", seed=1, budget=4, config=SMALL, task="payload",
                policy_dir=tmp_path)
    assert o.episodes == 4 and o.extra["task"] == "payload"
    ev = o.evaluation
    assert set(ev) == {"train_set", "heldout"}
    assert len(ev["train_set"]) == 3 and len(ev["heldout"]) == 3
    assert all(set(m) == METRIC_KEYS for m in ev["train_set"] + ev["heldout"])
    assert o.extra["final_policy_fitness"] == pytest.approx(
        np.mean([m["fitness"] for m in ev["train_set"]]), rel=1e-12
    )
    model = stable_baselines3.PPO.load(o.solution["path"], device="cpu")
    assert o.solution["path"].endswith("ppo-schedule-payload-seed1.zip")
    again = policy_set_metrics(
        lambda obs: model.predict(obs, deterministic=True)[0], _listed("payload")["heldout"],
        task="payload", split="heldout", decision_interval=500, config=SMALL,
    )
    assert again == ev["heldout"]
    # The paper task: the training set is [scenario], the held-out set [test, mc:0, ...].
    p = run_sb3(PPO_SCHEDULE, scenario="train", seed=1, budget=2, config=SMALL,
                monte_carlo_count=2)
    assert len(p.evaluation["train_set"]) == 1 and len(p.evaluation["heldout"]) == 3
    assert p.extra["final_policy_fitness"] == p.evaluation["train_set"][0]["fitness"]


def test_an_sb3_genome_agent_on_a_task_returns_its_final_policy_genome():
    pytest.importorskip("stable_baselines3")
    from gfsclik.bench import run_sb3

    o = run_sb3(PPO_GENOME, scenario="train", seed=0, budget=10, config=SMALL, task="paths")
    assert o.episodes == 10 and o.evaluation is None
    assert o.solution["genome_raw"] == o.extra["final_policy_genome_raw"]
    raw = np.array(o.solution["genome_raw"])
    assert gfsclik.evaluate_task(raw[None, :], "paths", config=SMALL)[0] == o.extra[
        "final_policy_fitness"
    ]


# --- the tasks with plant and sensor effects -------------------------------------------------


def test_the_schedule_env_observes_the_measured_state_on_the_noisy_task():
    # A 14-bit encoder and no other noise: every observed angle is a whole count and every
    # observed speed a whole number of counts per control period (finite differences) — the
    # measurement, never the true state.
    bits = 14
    config = {
        "tasks": {
            "noisy": {
                "train_count": 2,
                "heldout_count": 2,
                "ranges": {
                    "q_noise_rad": [0.0, 0.0],
                    "encoder_bits": [bits, bits],
                    "viscous_nms": [0.0, 0.05],
                    "coulomb_nm": [0.0, 0.05],
                },
            }
        }
    }
    step = 2 * np.pi / 2**bits
    env = GfsClikScheduleEnv(task="noisy", decision_interval=7, config=config)
    obs, _ = env.reset(seed=2)
    assert env.observation_space.shape == (13,)
    speeds = []
    for _ in range(40):
        q = obs[6:9].astype(np.float64) / step
        assert np.allclose(q, np.round(q), atol=1e-3), q
        dq = obs[9:12].astype(np.float64) * 1e-3 / step
        assert np.allclose(dq, np.round(dq), atol=1e-3), dq
        speeds.append(obs[9:12].copy())
        obs, _, terminated, _, _ = env.step(np.zeros(2, np.float32))
        assert not terminated
    assert np.any(np.abs(np.array(speeds)) > 0)
    # The same instance without the encoder: the observation is the true state, off the grid.
    clean = dict(config["tasks"]["noisy"], ranges=dict(config["tasks"]["noisy"]["ranges"],
                                                       encoder_bits=[32, 32]))
    env = GfsClikScheduleEnv(task="noisy", decision_interval=7,
                             config={"tasks": {"noisy": clean}})
    obs, _ = env.reset(seed=2)
    for _ in range(5):
        obs, *_ = env.step(np.zeros(2, np.float32))
    q = obs[6:9].astype(np.float64) / step
    assert not np.allclose(q, np.round(q), atol=1e-3)


def test_effect_task_instances_simulate_and_evaluate_like_any_set():
    for task in ("noisy", "saturated", "disturbed"):
        listed = _listed(task)
        X = _genomes(1)
        for split in ("heldout", "heldout-ood"):
            names = listed[split.replace("-", "_")]
            j = gfsclik.evaluate_task(X, task, split, config=SMALL, normalized=True)[0]
            g = gfsclik.Genome.from_normalized(X[0])
            single = [gfsclik.simulate(n, "gfs", g, config=SMALL, trace=False).fitness
                      for n in names]
            assert j == pytest.approx(np.mean(single), rel=1e-12)
    with pytest.raises(ConfigError, match="heldout-ood"):
        gfsclik.evaluate_task(_genomes(1), "paths", "heldout-ood", config=SMALL,
                              normalized=True)
