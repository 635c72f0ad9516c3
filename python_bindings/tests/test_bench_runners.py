"""The Python runners of the study runner (gfsclik.bench._runners) and run() over any ask/tell
object: exact episode budgets, curves, determinism, solutions, policy evaluation, bad entries."""

from __future__ import annotations

import itertools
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

from gfsclik.bench import _common, _runners  # noqa: E402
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


def _scoring_points(budget):
    """Where an agent's current policy is scored: every budget/10 episodes, and at the end."""
    return sorted({-(-i * budget // 10) for i in range(1, 11)})


@pytest.mark.parametrize("name", list(CASES))
def test_the_budget_is_spent_exactly_and_the_curve_is_well_formed(runs, name):
    entry, budget = CASES[name]
    o = runs[name]["a"]
    assert o.episodes == budget
    assert o.stop_reason == "budget_exhausted"
    assert o.curve[-1][0] == o.episodes
    episodes = [e for e, _ in o.curve]
    values = [j for _, j in o.curve]
    assert episodes == sorted(set(episodes))
    assert all(a >= b for a, b in zip(values, values[1:]))
    assert all(math.isfinite(j) and j > 0 for j in values)
    if entry["kind"] == "python":
        # The driver's curve, as for a plugin: a point after every batch (popsize 8; the
        # budget cuts the last one).
        assert episodes == [min(8 * k, budget) for k in range(1, -(-budget // 8) + 1)]
    else:
        # The current deterministic policy scored on the training set ([train]: one episode,
        # not counted in the budget) every budget/10 episodes and at the end; best so far.
        scores = o.extra["curve_scores"]
        assert [e for e, _ in scores] == episodes
        assert values == list(itertools.accumulate((j for _, j in scores), min))
        assert scores[-1][1] == o.extra["final_policy_fitness"]
        assert o.extra["curve_scoring_episodes"] == len(scores) - 1
        if entry.get("n_envs", 1 if entry["env"] == "GfsClik-v0" else 8) == 1:
            assert episodes == _scoring_points(budget)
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
    # An optimizer's solution is the curve's best candidate; an agent's (on the paper task)
    # is its best episode, whose J the curve of its deterministic policy need not reach.
    o = runs[name]["a"]
    assert o.solution["kind"] == "genome" and o.evaluation is None
    raw = np.array(o.solution["genome_raw"])
    assert raw.shape == (62,)
    lower, upper, integer = gfsclik.genome_space()
    assert np.all(raw >= lower) and np.all(raw <= upper)
    assert np.all(raw[integer] == np.round(raw[integer]))
    j = gfsclik.evaluate_batch(raw[None, :], "train")[0]
    if name == "pycma":
        assert j == o.curve[-1][1] == min(v for _, v in o.curve)
    else:
        assert j == o.extra["best_training_fitness"]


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
    assert "ppo-genome" in captured.err and "best episode J" in captured.err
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


@pytest.mark.parametrize("name", ["ppo-genome", "td3-schedule"])
def test_scoring_the_curve_changes_nothing_the_agent_learns(runs, name, monkeypatch):
    # Scored once (at the end) instead of ten times: the same training, solution and
    # evaluation; only the curve and its scoring count differ.
    from gfsclik.bench import _sb3

    entry, budget = CASES[name]
    monkeypatch.setattr(_sb3, "CURVE_POINTS", 1)
    once = _run(entry, 3, budget)
    ten = runs[name]["a"]
    solution = dict(ten.solution)
    if "path" in solution:
        solution["path"] = None  # saved in the fixture's run only
    assert once.solution == solution
    assert once.evaluation == ten.evaluation and once.episodes == ten.episodes
    assert once.extra["env_steps"] == ten.extra["env_steps"]
    assert once.extra["final_policy_fitness"] == ten.extra["final_policy_fitness"]
    assert once.curve == [(budget, once.extra["final_policy_fitness"])]
    assert once.extra["curve_scoring_episodes"] == 0
    assert ten.extra["curve_scoring_episodes"] == len(_scoring_points(budget)) - 1


PLANNED = """
name = "planned"
seeds = 1
budget = 6
monte_carlo = 2
tasks = ["paper", "paths"]

[config.tasks.paths]
train_count = 2
heldout_count = 2

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"

[[optimizers]]
id = "pycma"
kind = "python"
factory = "gfsclik.bench.optimizers:PyCma"
config = { popsize = 2 }

[[optimizers]]
id = "ppo-schedule"
kind = "sb3"
algorithm = "PPO"
env = "GfsClikSchedule-v0"
decision_interval_ms = 500
n_envs = 1
hyperparameters = { n_steps = 16, batch_size = 16, n_epochs = 1 }
"""


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    from gfsclik._core import StudyCore

    out = tmp_path_factory.mktemp("planned")
    core = StudyCore.from_text(str(out / "study.toml"), PLANNED, str(out))
    entries = {e["id"]: e for e in core.entries()}
    settings = {
        "budget": core.budget,
        "config": json.loads(core.config_json),
        "test_scenario": core.test_scenario,
        "monte_carlo_count": core.monte_carlo,
        "policy_dir": None,
    }
    return entries, core.plan(), settings


def test_train_runs_a_planned_run_as_the_direct_call_does(planned):
    entries, plan, settings = planned
    cfg = settings["config"]
    for run in plan:
        if run["kind"] == "plugin":
            continue
        o = _runners.train(entries[run["optimizer"]], run, settings, False)
        assert o.episodes <= settings["budget"]
        spec = entries[run["optimizer"]]["spec"]
        if run["kind"] == "python":
            direct = run_python_optimizer(spec, scenario="train", seed=run["seed"],
                                          budget=settings["budget"], config=cfg,
                                          task=run["task"])
        else:
            direct = run_sb3(spec, scenario="train", seed=run["seed"], budget=settings["budget"],
                             config=cfg, monte_carlo_count=settings["monte_carlo_count"],
                             task=run["task"])
            ev = o.evaluation
            assert len(ev["train_set"]) == len(run["train_instances"])
            assert len(ev["heldout"]) == len(run["heldout_instances"])
        assert _comparable(o) == _comparable(direct)


def test_train_takes_the_sets_from_the_plan_and_refuses_plugin_runs(planned):
    entries, plan, settings = planned
    run = next(p for p in plan if p["optimizer"] == "ppo-schedule" and p["task"] == "paper")
    # A plan whose held-out set is one scenario: the policy is evaluated on that one only.
    o = _runners.train(entries["ppo-schedule"], {**run, "heldout_instances": ["mc:1"]},
                       settings, False)
    full = _runners.train(entries["ppo-schedule"], run, settings, False)
    assert run["heldout_instances"] == ["test", "mc:0", "mc:1"]
    assert o.evaluation["heldout"] == full.evaluation["heldout"][2:]
    # The python entry on `paths`: one evaluation costs the plan's training-set size.
    run = next(p for p in plan if p["optimizer"] == "pycma" and p["task"] == "paths")
    o = _runners.train(entries["pycma"], run, settings, False)
    assert o.extra["episodes_per_evaluation"] == len(run["train_instances"]) == 2
    assert [e for e, _ in o.curve] == [4, 6]  # batches of 2 evaluations (4 episodes), the last cut
    ga = next(p for p in plan if p["kind"] == "plugin")
    with pytest.raises(gfsclik.StudyError, match="has kind 'plugin': expected 'sb3' or 'python'"):
        _runners.train(entries["ga"], ga, settings, False)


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
    checked = _common.check_entry
    monkeypatch.setattr(
        _common, "check_entry", lambda text: {**checked(text), "algorithm": "DQN"}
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
