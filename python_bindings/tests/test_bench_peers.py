"""The peers of the board beside pycma: Nevergrad (NGOpt, TwoPointsDE) and Optuna (TPE,
CMA-ES) as ask/tell optimizers of ``kind = "python"`` entries, and the SB3 entries on the
native vector env (``n_envs``)."""

from __future__ import annotations

import numpy as np
import pytest

import gfsclik
from gfsclik import ConfigError

pytest.importorskip("nevergrad")
pytest.importorskip("optuna")

from gfsclik.bench._runners import RunOutput, run_python_optimizer, run_sb3  # noqa: E402
from gfsclik.bench.optimizers import Nevergrad, Optuna  # noqa: E402

PEERS = {
    "ngopt": {"factory": "gfsclik.bench.optimizers:Nevergrad",
              "config": {"optimizer": "NGOpt", "batch": 8}},
    "de": {"factory": "gfsclik.bench.optimizers:Nevergrad",
           "config": {"optimizer": "TwoPointsDE", "batch": 8}},
    "optuna-tpe": {"factory": "gfsclik.bench.optimizers:Optuna",
                   "config": {"sampler": "TPESampler", "n_startup_trials": 5}},
    "optuna-cmaes": {"factory": "gfsclik.bench.optimizers:Optuna",
                     "config": {"sampler": "CmaEsSampler", "popsize": 8}},
}
#: Not a multiple of the batches: the last one is cut.
BUDGET = 29


def _entry(name):
    return {"id": name, "kind": "python", **PEERS[name]}


def _run(name, seed):
    return run_python_optimizer(_entry(name), scenario="train", seed=seed, budget=BUDGET)


def _comparable(o: RunOutput):
    d = o.to_dict()
    d.pop("wall_s")
    d.pop("setup_s")
    return d


@pytest.fixture(scope="module")
def runs():
    return {name: {"a": _run(name, 3), "b": _run(name, 3), "c": _run(name, 4)} for name in PEERS}


@pytest.mark.parametrize("name", list(PEERS))
def test_peers_spend_the_budget_deterministically_from_the_seed(runs, name):
    a, b, c = runs[name]["a"], runs[name]["b"], runs[name]["c"]
    assert a.episodes == BUDGET and a.stop_reason == "budget_exhausted"
    assert _comparable(a) == _comparable(b)
    assert a.solution != c.solution
    # The solution re-evaluates to the curve's best J: the genome is what was scored.
    best = np.asarray(a.solution["genome_raw"])
    assert gfsclik.evaluate_batch(best[None, :], "train")[0] == a.curve[-1][1]
    # The rule genes of the solution are consequents 1..5 (the decoder's bins).
    _, _, integer = gfsclik.genome_space()
    rules = best[integer]
    assert np.all(rules == np.round(rules)) and rules.min() >= 1 and rules.max() <= 5


@pytest.mark.parametrize("name", list(PEERS))
def test_peers_record_their_library_version(runs, name):
    status = runs[name]["a"].extra["status"]
    if name in ("ngopt", "de"):
        import nevergrad

        assert status["nevergrad_version"] == nevergrad.__version__
        assert status["optimizer"] == PEERS[name]["config"]["optimizer"]
        assert status["budget"] == BUDGET  # the runner passes the budget to NGOpt
    else:
        import optuna

        assert status["optuna_version"] == optuna.__version__
        assert status["sampler"] == PEERS[name]["config"]["sampler"]


def test_the_first_batches_are_told_and_the_searches_differ():
    lower, upper, integer = gfsclik.genome_space()
    ng = Nevergrad(lower, upper, integer, 1, {"optimizer": "TwoPointsDE", "batch": 4}, budget=8)
    x = ng.ask()
    assert x.shape == (4, 62) and np.all(x >= lower) and np.all(x <= upper)
    assert np.array_equal(ng.ask(), x)  # asked again before a tell: the same batch
    ng.tell(np.arange(4.0) + 1)
    assert not np.array_equal(ng.ask(), x)
    with pytest.raises(ConfigError, match="shape"):
        ng.tell([1.0])
    op = Optuna(lower, upper, integer, 1, {"sampler": "CmaEsSampler", "popsize": 4})
    z = op.ask()
    assert z.shape == (4, 62)
    op.tell(np.ones(4))
    assert op.status()["trials"] == 4
    with pytest.raises(ConfigError, match="without a pending ask"):
        Optuna(lower, upper, integer, 1, {}).tell([1.0])


@pytest.mark.parametrize(
    "cls, config, match",
    [
        (Nevergrad, {"optimizer": "NoSuchOpt"}, r"`optimizer` = 'NoSuchOpt'"),
        (Nevergrad, {"batch": 0}, r"`batch` = 0"),
        (Nevergrad, {"popsize": 3}, r"unknown Nevergrad config key\(s\) \['popsize'\]"),
        (Optuna, {"sampler": "RandomSampler"}, r"`sampler` = 'RandomSampler'"),
        (Optuna, {"sampler": "TPESampler", "popsize": 4}, r"unknown Optuna TPESampler"),
        (Optuna, {"sampler": "CmaEsSampler", "popsize": 1}, r"`popsize` = 1"),
        (Optuna, {"n_startup_trials": -1}, r"`n_startup_trials` = -1"),
    ],
)
def test_bad_peer_configs_are_config_errors(cls, config, match):
    lower, upper, integer = gfsclik.genome_space()
    with pytest.raises(ConfigError, match=match):
        cls(lower, upper, integer, 0, config)
    with pytest.raises(ConfigError, match="seed"):
        cls(lower, upper, integer, -1, {})


# --- SB3 on the native vector env ----------------------------------------------------------

PPO_SCHEDULE = {
    "id": "ppo-schedule",
    "kind": "sb3",
    "algorithm": "PPO",
    "env": "GfsClikSchedule-v0",
    "decision_interval_ms": 200,
    # batch_size divides n_steps x n_envs for n_envs = 1, 2, 3 and 8.
    "hyperparameters": {"n_steps": 24, "batch_size": 24, "n_epochs": 2},
}


def _sb3(entry, seed=3, budget=7):
    return run_sb3(entry, scenario="train", seed=seed, budget=budget, monte_carlo_count=1)


@pytest.mark.parametrize("n_envs", [None, 3])
def test_sb3_on_the_vector_env_stops_at_the_budget_across_envs_deterministically(n_envs):
    entry = dict(PPO_SCHEDULE) if n_envs is None else {**PPO_SCHEDULE, "n_envs": n_envs}
    a, b = _sb3(entry), _sb3(entry)
    assert a.episodes == 7 and a.stop_reason == "budget_exhausted"
    assert a.extra["n_envs"] == (8 if n_envs is None else n_envs)  # 8: the default
    assert _comparable(a) == _comparable(b)
    assert a.curve[-1][0] == 7


def test_the_number_of_envs_is_part_of_the_run():
    one = _sb3({**PPO_SCHEDULE, "n_envs": 1})
    two = _sb3({**PPO_SCHEDULE, "n_envs": 2})
    assert one.extra["n_envs"] == 1 and two.extra["n_envs"] == 2
    assert _comparable(one) != _comparable(two)


def test_a_genome_env_agent_on_the_vector_env_keeps_the_best_episodes_action():
    entry = {"id": "sac-genome", "kind": "sb3", "algorithm": "SAC", "env": "GfsClik-v0",
             "n_envs": 4, "hyperparameters": {"learning_starts": 4, "batch_size": 8}}
    o = _sb3(entry, budget=18)
    assert o.episodes == 18 and o.extra["env_steps"] >= 18
    genome = np.asarray(o.solution["genome_raw"])
    assert gfsclik.evaluate_batch(genome[None, :], "train")[0] == o.extra["best_training_fitness"]


def test_episodic_training_on_several_envs_is_a_config_error():
    entry = {"id": "td3", "kind": "sb3", "algorithm": "TD3", "env": "GfsClikSchedule-v0",
             "decision_interval_ms": 200, "n_envs": 2,
             "hyperparameters": {"train_freq": [1, "episode"]}}
    with pytest.raises(ConfigError, match=r"`train_freq` = \[1, 'episode'\].*`n_envs` = 2"):
        _sb3(entry)
