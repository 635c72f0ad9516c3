"""The Python runners of the study runner (gfsclik.bench._runners) and run() over any ask/tell
object: exact episode budgets, curves, determinism, solutions, policy evaluation, bad entries."""

from __future__ import annotations

import json
import math
import os
import pathlib
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import gfsclik
from gfsclik import ConfigError, OptimizerError

pytest.importorskip("stable_baselines3")
pytest.importorskip("cma")

from gfsclik.bench import _runners  # noqa: E402
from gfsclik.bench._runners import RunOutput, run_python_optimizer, run_sb3  # noqa: E402
from gfsclik.bench.optimizers import PyCma  # noqa: E402

PYTHON_SRC = pathlib.Path(gfsclik.__file__).resolve().parents[1]

# Small, fast entries: every run below takes a second or two.
PPO_GENOME = {
    "id": "ppo-genome",
    "kind": "sb3",
    "algorithm": "PPO",
    "env": "GfsClik-v0",
    "hyperparameters": {"n_steps": 16, "batch_size": 16, "n_epochs": 2},
}
SAC_GENOME = {
    "id": "sac-genome",
    "kind": "sb3",
    "algorithm": "SAC",
    "env": "GfsClik-v0",
    "reward": "neg_j",
    "hyperparameters": {
        "learning_starts": 8,
        "batch_size": 8,
        "buffer_size": 1000,
        "policy_kwargs": {"net_arch": [32, 32], "activation_fn": "ReLU"},
    },
}
PPO_SCHEDULE = {
    "id": "ppo-schedule",
    "kind": "sb3",
    "algorithm": "PPO",
    "env": "GfsClikSchedule-v0",
    "decision_interval_ms": 200,
    "hyperparameters": {"n_steps": 64, "batch_size": 32, "n_epochs": 2},
}
TD3_SCHEDULE = {
    "id": "td3-schedule",
    "kind": "sb3",
    "algorithm": "TD3",
    "env": "GfsClikSchedule-v0",
    "decision_interval_ms": 200,
    "reward": "raw",
    # One env: SB3 trains every episode only on one env (the default is 8 sub-envs).
    "n_envs": 1,
    "hyperparameters": {
        "learning_starts": 40,
        "train_freq": [1, "episode"],
        "gradient_steps": 4,
        "batch_size": 16,
        "buffer_size": 2000,
        "action_noise": {"type": "normal", "sigma": 0.1},
        "policy_kwargs": {"net_arch": [32, 32]},
    },
}
PYCMA = {
    "id": "pycma",
    "kind": "python",
    "factory": "gfsclik.bench.optimizers:PyCma",
    "config": {"sigma0": 0.3, "popsize": 8},
}

# Budgets that the batch sizes (n_steps 16 / popsize 8) do not divide.
GENOME_BUDGET = 37
SCHEDULE_BUDGET = 5
MC = 2


def _run(entry, seed, budget, policy_dir=None):
    if entry["kind"] == "python":
        return run_python_optimizer(
            entry, scenario="train", seed=seed, budget=budget, config=None, progress=False
        )
    return run_sb3(
        entry,
        scenario="train",
        seed=seed,
        budget=budget,
        config=None,
        test_scenario="test",
        monte_carlo_count=MC,
        progress=False,
        policy_dir=policy_dir,
    )


CASES = {
    "ppo-genome": (PPO_GENOME, GENOME_BUDGET),
    "sac-genome": (SAC_GENOME, GENOME_BUDGET),
    "ppo-schedule": (PPO_SCHEDULE, SCHEDULE_BUDGET),
    "td3-schedule": (TD3_SCHEDULE, SCHEDULE_BUDGET),
    "pycma": (PYCMA, GENOME_BUDGET),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each case run with seed 3 twice and seed 4 once (cached for the module)."""
    out = {}
    policy_dir = tmp_path_factory.mktemp("policies")
    for name, (entry, budget) in CASES.items():
        out[name] = {
            "a": _run(entry, 3, budget, policy_dir),
            "b": _run(entry, 3, budget, policy_dir),
            "c": _run(entry, 4, budget, None),
            "policy_dir": policy_dir,
        }
    return out


def _comparable(o: RunOutput):
    d = o.to_dict()
    d.pop("wall_s")
    d.pop("setup_s")
    return d


@pytest.mark.parametrize("name", list(CASES))
def test_the_budget_is_spent_exactly_and_the_curve_is_well_formed(runs, name):
    _, budget = CASES[name]
    o = runs[name]["a"]
    assert o.episodes == budget
    assert o.stop_reason == "budget_exhausted"
    assert o.curve[0][0] == 1
    assert o.curve[-1][0] == o.episodes
    episodes = [e for e, _ in o.curve]
    values = [j for _, j in o.curve]
    assert episodes == sorted(set(episodes))
    assert all(a >= b for a, b in zip(values, values[1:]))
    # A point at every improvement (strictly lower), plus the final point.
    assert all(a > b for a, b in zip(values[:-2], values[1:-1]))
    assert all(math.isfinite(j) and j > 0 for j in values)
    assert o.wall_s > 0
    json.dumps(o.to_dict())  # JSON-able


@pytest.mark.parametrize("name", list(CASES))
def test_the_same_seed_gives_the_same_run_and_another_seed_differs(runs, name):
    a, b, c = runs[name]["a"], runs[name]["b"], runs[name]["c"]
    assert _comparable(a) == _comparable(b)
    assert a.curve != c.curve
    assert a.solution != c.solution or a.evaluation != c.evaluation


@pytest.mark.parametrize("name", ["ppo-genome", "sac-genome", "pycma"])
def test_a_genome_solution_re_evaluates_to_the_best_j(runs, name):
    o = runs[name]["a"]
    assert o.solution["kind"] == "genome" and o.evaluation is None
    raw = np.array(o.solution["genome_raw"])
    assert raw.shape == (62,)
    lower, upper, integer = gfsclik.genome_space()
    assert np.all(raw >= lower) and np.all(raw <= upper)
    assert np.all(raw[integer] == np.round(raw[integer]))
    j = gfsclik.evaluate_batch(raw[None, :], "train")[0]
    assert j == o.curve[-1][1] == min(v for _, v in o.curve)


@pytest.mark.parametrize("name", ["ppo-genome", "sac-genome"])
def test_the_final_deterministic_policy_is_recorded_for_genome_env_runs(runs, name):
    o = runs[name]["a"]
    final = np.array(o.extra["final_policy_genome_raw"])
    assert gfsclik.evaluate_batch(final[None, :], "train")[0] == o.extra["final_policy_fitness"]
    assert o.extra["env_steps"] == o.episodes
    assert o.extra["sb3_version"]


@pytest.mark.parametrize("name", ["ppo-schedule", "td3-schedule"])
def test_the_policy_is_saved_loadable_and_its_evaluation_matches_a_fresh_rollout(runs, name):
    import stable_baselines3

    entry, _ = CASES[name]
    o = runs[name]["a"]
    sol = o.solution
    assert sol["kind"] == "policy" and sol["algorithm"] == entry["algorithm"]
    assert sol["env"] == "GfsClikSchedule-v0" and sol["decision_interval_steps"] == 200
    path = pathlib.Path(sol["path"])
    assert path.name == f"{entry['id']}-train-seed3.zip" and path.is_file()
    assert sorted(p.name for p in path.parent.iterdir() if p.name.startswith(".")) == []
    assert runs[name]["c"].solution["path"] is None
    ev = o.evaluation
    # The paper task's sets: [scenario] and [test_scenario, mc:0, ..., mc:MC-1].
    assert set(ev) == {"train_set", "heldout"}
    assert len(ev["train_set"]) == 1 and len(ev["heldout"]) == 1 + MC
    for m in [*ev["train_set"], *ev["heldout"]]:
        assert set(m) == {
            "fitness", "effort", "rmse", "joint_limit_violated", "tracking_limit_exceeded"
        }
    assert o.extra["final_policy_fitness"] == ev["train_set"][0]["fitness"]
    model = getattr(stable_baselines3, entry["algorithm"]).load(str(path), device="cpu")
    env = gymnasium.make(
        "GfsClikSchedule-v0", decision_interval=200, end_on_violation=False, scenario="train"
    )
    for scenario, expected in [("train", ev["train_set"][0]), ("test", ev["heldout"][0]),
                               ("mc:1", ev["heldout"][2])]:
        obs, _ = env.reset(options={"scenario": scenario})
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        r = info["episode_result"]
        assert r["fitness"] == expected["fitness"]
        assert r["effort"] == expected["effort"] and r["rmse"] == expected["rmse"]
        assert r["joint_limit_violated"] == expected["joint_limit_violated"]


def test_pycma_starts_from_the_neutral_genome_and_cuts_the_last_batch():
    o = run_python_optimizer(PYCMA, scenario="train", seed=0, budget=12, progress=False)
    assert o.episodes == 12 and o.extra["generations"] == 2  # 8 + 4 (cut, not told)
    assert o.extra["status"]["iterations"] == 1
    opt = PyCma(*gfsclik.genome_space(), 0, {})
    assert opt.popsize == 20 and opt.sigma0 == 0.3
    X = opt.ask()
    assert X.shape == (20, 62)
    # Same seed, same population; the mean is the neutral genome.
    assert np.array_equal(X, PyCma(*gfsclik.genome_space(), 0, {}).ask())
    assert not np.array_equal(X, PyCma(*gfsclik.genome_space(), 1, {}).ask())
    opt.tell(gfsclik.evaluate_batch(X, "train"))
    assert opt.ask().shape == (20, 62)
    neutral = gfsclik.Genome.neutral().to_normalized()
    assert np.allclose(np.asarray(opt._es.x0), neutral)


def test_sb3_runs_are_identical_across_processes(runs):
    code = (
        "import json, sys\n"
        "from gfsclik.bench._runners import run_sb3\n"
        "entry = json.loads(sys.argv[1])\n"
        "o = run_sb3(entry, scenario='train', seed=3, budget=int(sys.argv[2]), config=None,\n"
        "            test_scenario='test', monte_carlo_count=int(sys.argv[3]), progress=False,\n"
        "            policy_dir=None)\n"
        "d = o.to_dict(); d.pop('wall_s'); d.pop('setup_s')\n"
        "print(json.dumps(d))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, json.dumps(PPO_SCHEDULE), str(SCHEDULE_BUDGET), str(MC)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(PYTHON_SRC)},
    )
    assert out.returncode == 0, out.stderr
    other = json.loads(out.stdout)
    here = _comparable(runs["ppo-schedule"]["a"])
    here["solution"]["path"] = None
    assert other == json.loads(json.dumps(here))


def test_torch_threads_are_restored_and_progress_goes_to_stderr(capsys):
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        o = run_sb3(PPO_GENOME, scenario="train", seed=0, budget=5, config=None,
                    test_scenario="test", monte_carlo_count=0, progress=True, policy_dir=None)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(old)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "ppo-genome" in captured.err and "best J" in captured.err
    assert o.episodes == 5


def test_a_config_is_passed_to_every_env():
    cfg = {"simulation": {"dt_s": 0.002}}
    with pytest.raises(ConfigError, match="decision_interval_ms.* = 3.0 .*dt = 2 ms"):
        run_sb3({**PPO_SCHEDULE, "decision_interval_ms": 3}, scenario="train", seed=0,
                budget=1, config=cfg, test_scenario="test", monte_carlo_count=0,
                progress=False, policy_dir=None)
    o = run_sb3({**PPO_SCHEDULE, "decision_interval_ms": 400}, scenario="train", seed=0,
                budget=2, config=cfg, test_scenario="test", monte_carlo_count=0,
                progress=False, policy_dir=None)
    assert o.solution["decision_interval_steps"] == 200
    o = run_python_optimizer(PYCMA, scenario="train", seed=0, budget=3, config=cfg,
                             progress=False)
    raw = np.array(o.solution["genome_raw"])
    assert gfsclik.evaluate_batch(raw[None, :], "train", config=cfg)[0] == o.curve[-1][1]


# --- bad entries ------------------------------------------------------------------------------


def _sb3(entry, **kw):
    args = dict(scenario="train", seed=0, budget=2, config=None, test_scenario="test",
                monte_carlo_count=0, progress=False, policy_dir=None)
    args.update(kw)
    return run_sb3(entry, **args)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"algorithm": "ppo"}, r'`algorithm` = "ppo" in optimizer `ppo-schedule`: expected one '
                               r"of PPO, "),
        ({"algorithm": "DQN"}, '`algorithm` = "DQN" in optimizer `ppo-schedule`: expected one of'),
        ({"env": "CartPole-v1"}, r'`env` = "CartPole-v1" in optimizer `ppo-schedule`: expected '
                                 r"one of"),
        ({"reward": "neg_log_j"}, r'`reward` = "neg_log_j" in optimizer `ppo-schedule`: expected '
                                  r"one of signed_log, raw for env GfsClikSchedule-v0"),
        ({"decision_interval_ms": None}, "trains on GfsClikSchedule-v0 but has no "
                                         "`decision_interval_ms`"),
        ({"decision_interval_ms": 0}, "`decision_interval_ms` = 0 in optimizer `ppo-schedule`: "
                                      "expected a positive number"),
        ({"decision_interval_ms": "50"}, '`decision_interval_ms` = "50": expected a positive '
                                         'number'),
        ({"decision_interval_ms": 2.5}, r"`decision_interval_ms` = 2.5 is not a whole number "
                                        r"of control steps of dt = 1 ms"),
        ({"hyperparameters": {"n_step": 64}}, r"hyperparameter `n_step` = 64 is unknown for "
                                              r"stable_baselines3.PPO: expected one of \["),
        ({"hyperparameters": {"seed": 1}}, "hyperparameter `seed` = 1 is set by the runner"),
        ({"hyperparameters": {"n_steps": "many"}}, "invalid `policy` = 'MlpPolicy' or "
                                                   "hyperparameters"),
        ({"hyperparameters": {"policy_kwargs": {"activation_fn": "Relu"}}},
         r"`policy_kwargs.activation_fn` = 'Relu' is unknown"),
        ({"hyperparameters": 3}, "`hyperparameters` = 3: expected a table"),
        ({"policy": "NoSuchPolicy"}, "invalid `policy` = 'NoSuchPolicy'"),
        ({"hyperparameter": {}}, r"unknown key `hyperparameter`, expected one of `id`, .* in "
                                 r"optimizer `ppo-schedule`"),
    ],
)
def test_bad_sb3_entries_raise_config_errors_naming_the_key(change, match):
    entry = {**PPO_SCHEDULE, **change}
    entry = {k: v for k, v in entry.items() if v is not None}
    with pytest.raises(ConfigError, match=match):
        _sb3(entry)


def test_bad_genome_env_entries_and_arguments():
    with pytest.raises(ConfigError, match="`decision_interval_ms` = 50 in optimizer `ppo-genome`: "
                                          "only GfsClikSchedule-v0 has decisions"):
        _sb3({**PPO_GENOME, "decision_interval_ms": 50})
    with pytest.raises(ConfigError, match=r'`reward` = "signed_log" in optimizer `ppo-genome`: '
                                          r"expected one of neg_log_j, neg_j for env GfsClik-v0"):
        _sb3({**PPO_GENOME, "reward": "signed_log"})
    with pytest.raises(ConfigError, match="hyperparameter `action_noise`.* is unknown for "
                                          "stable_baselines3.PPO"):
        _sb3({**PPO_GENOME, "hyperparameters": {"action_noise": 0.1}})
    with pytest.raises(ConfigError, match="hyperparameter `action_noise` = 'big'"):
        _sb3({**SAC_GENOME, "hyperparameters": {"action_noise": "big"}})
    with pytest.raises(ConfigError, match="invalid argument `budget` = 0: expected an integer in 1"):
        _sb3(PPO_GENOME, budget=0)
    with pytest.raises(ConfigError, match="invalid argument `seed` = -1: expected an integer in 0"):
        _sb3(PPO_GENOME, seed=-1)
    with pytest.raises(ConfigError, match="has no `id`"):
        _sb3({k: v for k, v in PPO_GENOME.items() if k != "id"})


def test_an_algorithm_that_cannot_handle_the_action_space_is_a_config_error(monkeypatch):
    # Every algorithm offered handles Box actions (the study crate accepts no other); DQN
    # (Discrete only) stands in for one that cannot, past the entry check.
    checked = _runners.check_entry
    monkeypatch.setattr(
        _runners, "check_entry", lambda text: {**checked(text), "algorithm": "DQN"}
    )
    with pytest.raises(ConfigError, match="`algorithm` = 'DQN' cannot handle the action space"):
        _sb3({**PPO_GENOME, "hyperparameters": {}})


def not_an_optimizer(lower, upper, integer, seed, config):
    return [lower, upper]


@pytest.mark.parametrize(
    "change, match",
    [
        ({"config": {"sigma": 0.3}}, r"unknown PyCma config key\(s\) \['sigma'\]"),
        ({"config": {"popsize": 1}}, r"`popsize` = 1: expected an integer in 2\.\.="),
        ({"config": {"sigma0": -1.0}}, "`sigma0` = -1.0"),
        ({"config": [1]}, r"`config` = \[1\]: expected a table"),
        ({"factory": "gfsclik.bench.optimizers.PyCma"}, "expected \"module:attribute\""),
        ({"factory": "no_such_module_xyz:Opt"}, "cannot import module 'no_such_module_xyz'"),
        ({"factory": "gfsclik.bench.optimizers:Nope"}, "has no attribute 'Nope'"),
        ({"factory": "gfsclik:GENOME_LEN"}, "is a int: expected a callable factory"),
        ({"factory": "test_bench_runners:not_an_optimizer"},
         "returned a list: expected an object with ask"),
        ({"factory": "builtins:dict"}, r"cannot be called as factory\(lower, upper"),
        ({"kind": "sb3"}, "key `kind` = 'sb3': expected 'python'"),
    ],
)
def test_bad_python_entries_raise_config_errors(change, match):
    with pytest.raises(ConfigError, match=match):
        run_python_optimizer({**PYCMA, **change}, scenario="train", seed=0, budget=4,
                             progress=False)


# --- run() over any ask/tell object -----------------------------------------------------------


class RandomSearch:
    """A minimal Python ask/tell optimizer: batches of 7, finishes after `batches` of them."""

    def __init__(self, dim=3, batches=100, seed=0):
        self.rng = np.random.default_rng(seed)
        self.dim, self.left, self.told = dim, batches, []

    def ask(self):
        if self.left == 0:
            return np.empty((0, self.dim))
        self.left -= 1
        return self.rng.uniform(-1, 1, (7, self.dim))

    def tell(self, fitness):
        self.told.append(np.asarray(fitness).copy())


def sphere(x):
    return float(np.sum(x * x))


@pytest.mark.parametrize("budget", [1, 7, 20, 21])
def test_run_drives_any_ask_tell_object_with_the_driver_budget_semantics(budget):
    opt = RandomSearch()
    r = gfsclik.run(opt, sphere, budget, progress=False)
    assert r.evaluations == budget and r.optimizer == "RandomSearch" and r.seed == 0
    assert [e for e, _ in r.curve] == [min(7 * k, budget) for k in range(1, -(-budget // 7) + 1)]
    # The batch the budget cuts is not told.
    assert len(opt.told) == budget // 7
    assert r.stop_reason == "budget_exhausted" and r.best_fitness == sphere(r.best_x)


def test_run_over_an_ask_tell_object_finishes_names_and_checks_batches():
    opt = RandomSearch(batches=2)
    opt.name = "mine"  # type: ignore[attr-defined]
    records = []
    r = gfsclik.run(opt, lambda X: (X ** 2).sum(axis=1), 100, batch=True, progress=False,
                    callback=records.append)
    assert r.stop_reason == "optimizer_finished" and r.evaluations == 14
    assert r.optimizer == "mine" and records[0]["status"] == {}

    class Bad(RandomSearch):
        def __init__(self, batch):
            super().__init__()
            self.batch = batch

        def ask(self):
            return self.batch

    for batch, match in [(np.zeros(3), r"asked a batch of shape \(3,\)"),
                         (np.full((2, 3), np.nan), "non-finite"),
                         ([["a"]], "dtype")]:
        with pytest.raises(OptimizerError, match=match):
            gfsclik.run(Bad(batch), sphere, 10, progress=False)
    with pytest.raises(OptimizerError, match="expected a gfsclik.Optimizer"):
        gfsclik.run(object(), sphere, 10)  # type: ignore[arg-type]
    assert isinstance(RandomSearch(), gfsclik.optimize.AskTellOptimizer)
