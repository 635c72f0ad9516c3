"""The Rust optimizers from Python: gfsclik.Optimizer (ask/tell), gfsclik.run, plugins."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

import gfsclik
from gfsclik import OptimizerError, PluginError

import c_plugins

REPO = pathlib.Path(__file__).resolve().parents[2]
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


def sphere(x: np.ndarray) -> float:
    return float(np.sum((x - 0.3) ** 2))


def rosenbrock(x: np.ndarray) -> float:
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


# --- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def hill_climb() -> pathlib.Path:
    """The example plugin `hill_climb` built as a cdylib (once per session; a no-op when fresh)."""
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.fail("cargo is needed to build the example plugin hill_climb")
    env = dict(os.environ, CARGO_TARGET_DIR=str(TARGET))
    out = subprocess.run(
        [cargo, "build", "--release", "--locked", "--quiet", "-p", "gfsclik-optimizer",
         "--example", "hill_climb"],
        cwd=REPO, env=env, capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    path = TARGET / "release" / "examples" / "libhill_climb.so"
    assert path.is_file(), path
    return path


# --- discovery and the genome space -----------------------------------------------------------


def test_available_optimizers_lists_the_bundled_ones(monkeypatch):
    monkeypatch.delenv("GFSCLIK_PLUGIN_PATH", raising=False)
    found = gfsclik.available_optimizers()
    assert [d["name"] for d in found] == ["ga", "cmaes", "random"]
    for d in found:
        assert d["source"] == "bundled" and d["path"] is None
        assert d["abi_version"] == gfsclik.OPTIMIZER_ABI_VERSION
        assert d["description"]
        assert isinstance(d["default_config"], dict)
    assert found[0]["default_config"]["population_size"] == 20


def test_genome_space_is_the_raw_genome():
    lower, upper, integer = gfsclik.genome_space()
    assert lower.shape == upper.shape == integer.shape == (gfsclik.GENOME_LEN,)
    assert lower.dtype == np.float64 and integer.dtype == np.bool_
    assert integer.sum() == 50 and not integer[:12].any()
    assert np.all(lower < upper) or np.all(lower[integer] <= upper[integer])
    assert np.all(lower[integer] == 1) and np.all(upper[integer] == 5)
    opt = gfsclik.Optimizer("ga", space="genome", seed=0)
    assert opt.dimension == 62
    np.testing.assert_array_equal(opt.integer, integer)
    X = opt.ask()
    assert X.shape == (20, 62) and X.dtype == np.float64
    assert np.all(X >= lower) and np.all(X <= upper)
    assert np.all(X[:, integer] == np.round(X[:, integer]))


def test_properties():
    opt = gfsclik.Optimizer("cmaes", [(-1, 1), (0, 2)], seed=7, config={"sigma0": 0.2})
    assert opt.name == "cmaes" and opt.source == "bundled" and opt.path is None
    assert opt.abi_version == gfsclik.OPTIMIZER_ABI_VERSION
    assert opt.dimension == 2 and opt.seed == 7
    assert opt.config["sigma0"] == 0.2
    assert opt.default_config["sigma0"] != 0.2
    assert set(opt.config) == set(opt.default_config)
    np.testing.assert_array_equal(opt.lower, [-1, 0])
    np.testing.assert_array_equal(opt.upper, [1, 2])
    assert not opt.finished and opt.pending is None
    assert "cmaes" in repr(opt)


# --- optimizing Python objectives -------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_cmaes_minimises_sphere_and_rosenbrock(seed):
    r = gfsclik.run(gfsclik.Optimizer("cmaes", [(-5, 5)] * 5, seed=seed), sphere, 3000,
                    progress=False)
    assert r.best_fitness < 1e-10, r
    np.testing.assert_allclose(r.best_x, 0.3, atol=1e-4)
    r = gfsclik.run(gfsclik.Optimizer("cmaes", [(-5, 5)] * 4, seed=seed), rosenbrock, 6000,
                    progress=False)
    assert r.best_fitness < 1e-8, r
    np.testing.assert_allclose(r.best_x, 1.0, atol=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ga_minimises_sphere(seed):
    cfg = {"mutation": "gaussian", "mutation_shrink": 1.0}
    r = gfsclik.run(gfsclik.Optimizer("ga", [(-5, 5)] * 5, seed=seed, config=cfg), sphere, 2000,
                    progress=False)
    assert r.stop_reason == "optimizer_finished" and r.evaluations == 1802
    assert r.best_fitness < 0.01, r
    # The paper's GA (uniform mutation) beats random search at the same budget, on every seed.
    ga = gfsclik.run(gfsclik.Optimizer("ga", [(-5, 5)] * 5, seed=seed), sphere, 1802,
                     progress=False)
    rnd = gfsclik.run(gfsclik.Optimizer("random", [(-5, 5)] * 5, seed=seed), sphere, 1802,
                      progress=False)
    assert ga.best_fitness < rnd.best_fitness


def test_batch_objective_equals_per_candidate_objective():
    a = gfsclik.run(gfsclik.Optimizer("ga", [(-5, 5)] * 3, seed=4), sphere, 300, progress=False)
    b = gfsclik.run(
        gfsclik.Optimizer("ga", [(-5, 5)] * 3, seed=4),
        lambda X: np.sum((X - 0.3) ** 2, axis=1), 300, batch=True, progress=False,
    )
    assert a.best_fitness == b.best_fitness and a.curve == b.curve
    np.testing.assert_array_equal(a.best_x, b.best_x)


def test_integer_variables_get_integral_candidates():
    opt = gfsclik.Optimizer("cmaes", [(-10, 10), (-3, 3), (0.0, 1.0)], seed=1,
                            integer=[True, True, False])
    r = gfsclik.run(opt, lambda x: (x[0] - 4) ** 2 + (x[1] + 2) ** 2 + (x[2] - 0.5) ** 2, 2000,
                    progress=False)
    assert r.best_x[0] == 4.0 and r.best_x[1] == -2.0
    assert abs(r.best_x[2] - 0.5) < 1e-3


# --- determinism ------------------------------------------------------------------------------


def ask_sequence(name: str, seed: int, batches: int = 6) -> list:
    opt = gfsclik.Optimizer(name, [(-2, 2)] * 4 + [(1, 5)], integer=[False] * 4 + [True],
                            seed=seed)
    seq = []
    for _ in range(batches):
        X = opt.ask()
        seq.append(X)
        opt.tell(np.array([rosenbrock(x[:4]) + x[4] for x in X]))
    return seq


@pytest.mark.parametrize("name", ["ga", "cmaes", "random"])
def test_same_seed_gives_bit_identical_asks(name):
    a, b = ask_sequence(name, 11), ask_sequence(name, 11)
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()
    c = ask_sequence(name, 12)
    assert any(x.tobytes() != z.tobytes() for x, z in zip(a, c))


def test_an_optimizer_moves_between_threads():
    import gc
    import threading

    opt = gfsclik.Optimizer("ga", [(-1, 1)], seed=0)
    same = gfsclik.Optimizer("ga", [(-1, 1)], seed=0)
    out = {}

    def use():
        X = opt.ask()
        opt.tell(X[:, 0] ** 2)
        out["second"] = opt.ask()

    t = threading.Thread(target=use)
    t.start()
    t.join()
    X = same.ask()
    same.tell(X[:, 0] ** 2)
    assert out["second"].tobytes() == same.ask().tobytes()

    # The last reference dropped on another thread: no unraisable error (warnings are errors).
    holder = [gfsclik.Optimizer("cmaes", [(-1, 1)] * 2, seed=1)]
    t = threading.Thread(target=holder.clear)
    t.start()
    t.join()
    gc.collect()


def test_ask_returns_fresh_arrays():
    opt = gfsclik.Optimizer("random", [(0, 1)] * 2, seed=0)
    X = opt.ask()
    X[:] = 99.0  # the caller owns it
    opt.tell(np.zeros(len(X)))
    assert np.all(opt.ask() <= 1.0)


# --- the real fitness, against the CLI --------------------------------------------------------


@pytest.mark.parametrize("name", ["ga", "cmaes", "random"])
def test_first_batch_equals_the_cli_train_candidates(cli, tmp_path, name):
    """The first batch does not depend on fitness: the CLI's best genome after exactly one
    batch must be one of the candidates Python asks for with the same optimizer and seed (same
    registry, genome space, effective configuration and seed handling)."""
    seed = 17
    opt = gfsclik.Optimizer(name, space="genome", seed=seed)
    X = opt.ask()
    out = subprocess.run(
        [str(cli), "train", "--optimizer", name, "--budget", str(len(X)), "--seed", str(seed),
         "--out", str(tmp_path / "run"), "--json", "--no-progress"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["evaluations"] == len(X) and doc["generations"] == 1
    assert doc["optimizer"]["config"] == opt.config
    best = np.array(doc["best_genome_raw"])
    assert any(row.tobytes() == best.tobytes() for row in X)
    other = gfsclik.Optimizer(name, space="genome", seed=seed + 1).ask()
    assert not any(row.tobytes() == best.tobytes() for row in other)


@pytest.mark.parametrize("seed,budget", [(3, 60), (5, 80)])
def test_python_ga_on_the_real_fitness_equals_cli_train(cli, tmp_path, seed, budget):
    out = subprocess.run(
        [str(cli), "train", "--optimizer", "ga", "--budget", str(budget), "--seed", str(seed),
         "--out", str(tmp_path / "run"), "--json", "--no-progress"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    opt = gfsclik.Optimizer("ga", space="genome", seed=seed)
    result = gfsclik.run(
        opt, lambda X: gfsclik.evaluate_batch(X, "train"), budget, batch=True, progress=False
    )
    assert result.evaluations == doc["evaluations"] == budget
    assert result.generations == doc["generations"]
    assert result.stop_reason == doc["stop_reason"]
    assert result.best_fitness == doc["best_fitness"]
    assert [list(p) for p in result.curve] == doc["curve"]
    assert result.best_x.tolist() == doc["best_genome_raw"]


# --- plugins ----------------------------------------------------------------------------------


def test_example_plugin_loads_by_path_and_optimizes(hill_climb):
    opt = gfsclik.Optimizer(str(hill_climb), [(-5, 5)] * 3, seed=2,
                            config={"lambda": 16, "step": 0.05})
    assert opt.name == "hill_climb" and opt.source == "plugin"
    assert opt.path == str(hill_climb)
    assert opt.config == {"lambda": 16, "step": 0.05}
    r = gfsclik.run(opt, sphere, 3000, progress=False)
    assert r.best_fitness < 0.02, r  # fixed σ = 0.5: no finer than that
    assert r.curve[0][1] > 10 * r.best_fitness
    assert r.evaluations == 3000 and r.stop_reason == "budget_exhausted"
    # A path object always means a file.
    again = gfsclik.Optimizer(pathlib.Path(hill_climb), [(-5, 5)] * 3, seed=2,
                              config={"lambda": 16, "step": 0.05})
    assert again.ask().tobytes() == gfsclik.Optimizer(
        str(hill_climb), [(-5, 5)] * 3, seed=2, config={"lambda": 16, "step": 0.05}
    ).ask().tobytes()


def test_example_plugin_by_name_on_the_search_path(hill_climb, tmp_path, monkeypatch):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    shutil.copy(hill_climb, plugins / "libhill_climb.so")
    with pytest.raises(PluginError, match="unknown optimizer `hill_climb`"):
        gfsclik.Optimizer("hill_climb", [(-1, 1)], seed=0)
    monkeypatch.setenv("GFSCLIK_PLUGIN_PATH", str(plugins))
    names = [d["name"] for d in gfsclik.available_optimizers()]
    assert names == ["ga", "cmaes", "random", "hill_climb"]
    opt = gfsclik.Optimizer("hill_climb", [(-1, 1)], seed=0)
    assert opt.path == str(plugins / "libhill_climb.so")
    # ... or by plugin_paths (a file or a directory), without the environment variable.
    monkeypatch.delenv("GFSCLIK_PLUGIN_PATH")
    assert gfsclik.Optimizer("hill_climb", [(-1, 1)], plugin_paths=[plugins]).name == "hill_climb"
    found = gfsclik.available_optimizers([hill_climb])
    assert found[-1]["name"] == "hill_climb" and found[-1]["path"] == str(hill_climb)


def test_broken_library_on_the_search_path_is_a_warning(hill_climb, tmp_path, monkeypatch):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    shutil.copy(hill_climb, plugins / "libhill_climb.so")
    (plugins / "libjunk.so").write_text("not a library")
    monkeypatch.setenv("GFSCLIK_PLUGIN_PATH", str(plugins))
    with pytest.warns(RuntimeWarning, match="libjunk.so"):
        names = [d["name"] for d in gfsclik.available_optimizers()]
    assert "hill_climb" in names
    # A bundled name does not scan the search path.
    gfsclik.Optimizer("ga", [(-1, 1)])


def test_example_plugin_refuses_a_bad_config_naming_the_field(hill_climb):
    with pytest.raises(OptimizerError, match="`step` = 2.5 is out of range") as e:
        gfsclik.Optimizer(str(hill_climb), [(-1, 1)], config={"step": 2.5})
    assert not isinstance(e.value, PluginError)


def test_non_library_and_missing_files_are_plugin_errors(tmp_path):
    junk = tmp_path / "libjunk.so"
    junk.write_text("this is not a shared library")
    with pytest.raises(PluginError, match="not a loadable shared library") as e:
        gfsclik.Optimizer(str(junk), [(-1, 1)])
    assert str(junk) in str(e.value)
    missing = tmp_path / "libmissing.so"
    with pytest.raises(PluginError, match="does not exist") as e:
        gfsclik.Optimizer(str(missing), [(-1, 1)])
    assert str(missing) in str(e.value)
    with pytest.raises(PluginError, match=r"unknown optimizer `nope`: expected one of `ga`"):
        gfsclik.Optimizer("nope", [(-1, 1)])
    with pytest.raises(PluginError, match="does not exist"):
        gfsclik.available_optimizers([missing])


def test_wrong_abi_and_entryless_libraries_are_plugin_errors(tmp_path):
    bad = c_plugins.build("bad_version", tmp_path)
    with pytest.raises(PluginError, match="ABI version mismatch: the plugin has ABI version 999") as e:
        gfsclik.Optimizer(str(bad), [(-1, 1)])
    assert str(bad) in str(e.value)
    no_entry = c_plugins.build("no_entry", tmp_path)
    with pytest.raises(PluginError, match="lacks the entry symbol") as e:
        gfsclik.Optimizer(str(no_entry), [(-1, 1)])
    assert str(no_entry) in str(e.value)


def test_c_plugin_runs(tmp_path):
    lib = c_plugins.build("random_c", tmp_path)
    opt = gfsclik.Optimizer(str(lib), [(-1, 1)] * 2, seed=3)
    assert opt.name == "random_c"
    r = gfsclik.run(opt, sphere, 500, progress=False)
    # It draws 10 batches of `batch` (default 4) candidates, then finishes.
    assert r.evaluations == 40 and r.stop_reason == "optimizer_finished"
    assert r.best_fitness < sphere(np.array([1.0, 1.0]))


# --- configuration errors ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "name,config,match",
    [
        ("ga", {"population_size": 1}, "population_size = 1 is invalid"),
        ("ga", {"bogus": 1}, "unknown field `bogus`"),
        ("ga", {"mutation_rate": "high"}, "mutation_rate"),
        ("ga", {"mutation": "flip"}, "flip"),
        ("cmaes", {"sigma0": -1}, "`sigma0` = -1 is out of range"),
        ("ga", {"mutation_rate": float("nan")}, "`config.mutation_rate` = nan: expected a finite"),
        ("ga", 42, "expected None, a dict"),
    ],
)
def test_bad_configs_name_the_field(name, config, match):
    with pytest.raises(OptimizerError, match=match) as e:
        gfsclik.Optimizer(name, [(-1, 1)], config=config)
    assert not isinstance(e.value, PluginError)


def test_config_files(tmp_path):
    toml = tmp_path / "ga.toml"
    toml.write_text("population_size = 10\ngenerations = 3\n")
    opt = gfsclik.Optimizer("ga", [(-1, 1)], config=toml)
    assert opt.config["population_size"] == 10 and len(opt.ask()) == 10
    js = tmp_path / "ga.json"
    js.write_text(json.dumps({"population_size": 6}))
    assert gfsclik.Optimizer("ga", [(-1, 1)], config=str(js)).config["population_size"] == 6
    bad = tmp_path / "bad.toml"
    bad.write_text("population_size = 0\n")
    with pytest.raises(OptimizerError, match="population_size = 0"):
        gfsclik.Optimizer("ga", [(-1, 1)], config=bad)
    with pytest.raises(
        OptimizerError, match=r"cannot read optimizer config `.*missing\.toml`: No such file"
    ):
        gfsclik.Optimizer("ga", [(-1, 1)], config=tmp_path / "missing.toml")
    arr = tmp_path / "list.json"
    arr.write_text("[1, 2]")
    with pytest.raises(OptimizerError, match="table/object"):
        gfsclik.Optimizer("ga", [(-1, 1)], config=arr)


# --- bad spaces and seeds ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"bounds": [1, 2, 3]}, r"bounds have shape \(3,\): expected \(n, 2\)"),
        ({"bounds": np.zeros((0, 2))}, r"shape \(0, 2\)"),
        ({"bounds": [(0, 1), (2, 1)]}, r"variable 1: real bounds \[2, 1\] invalid"),
        ({"bounds": [(0, float("nan"))]}, r"variable 0: real bounds \[0, NaN\] invalid"),
        ({"bounds": [(0, 1), (0.5, 3)], "integer": [False, True]},
         "variable 1 is an integer variable but its lower bound is 0.5"),
        ({"bounds": [(0, 1)], "integer": [True, False]}, r"integer mask has shape \(2,\)"),
        ({"bounds": [(0, 1)], "integer": [1]}, "integer mask has dtype int64"),
        ({"bounds": [("a", "b")]}, "bounds has dtype <U1"),
        ({}, "give exactly one of bounds"),
        ({"bounds": [(0, 1)], "space": "genome"}, "give exactly one of bounds"),
        ({"space": "phenome"}, "space = 'phenome' is unknown"),
        ({"space": "genome", "integer": [True]}, "integer cannot be combined"),
        ({"bounds": [(0, 1)], "seed": -1}, r"`seed` = -1: expected an integer in 0\.\.=18446744073709551615$"),
        ({"bounds": [(0, 1)], "seed": 2**64}, r"`seed` = 18446744073709551616: expected"),
        ({"bounds": [(0, 1)], "seed": 1.5}, r"`seed` = 1\.5 \(a float\): expected an integer"),
        ({"bounds": [(0, 1)], "seed": True}, r"`seed` = True \(a bool\): expected an integer"),
    ],
)
def test_bad_spaces_and_seeds(kwargs, match):
    with pytest.raises(OptimizerError, match=match):
        gfsclik.Optimizer("ga", **kwargs)


def test_space_tuple_and_numpy_seed():
    opt = gfsclik.Optimizer("random", space=(np.zeros(3), np.ones(3), [True, False, False]),
                            seed=np.uint64(2**64 - 1))
    assert opt.seed == 2**64 - 1 and opt.integer.tolist() == [True, False, False]
    X = opt.ask()
    assert set(np.unique(X[:, 0])) <= {0.0, 1.0}


# --- protocol misuse --------------------------------------------------------------------------


def test_protocol_misuse_is_an_optimizer_error():
    opt = gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0)
    with pytest.raises(OptimizerError, match="tell called without a pending ask"):
        opt.tell([1.0])
    X = opt.ask()
    assert opt.pending == len(X) == 20
    with pytest.raises(OptimizerError, match="ask called again before tell"):
        opt.ask()
    with pytest.raises(OptimizerError, match="got 3 fitness values, expected 20"):
        opt.tell([1.0, 2.0, 3.0])
    f = np.ones(20)
    f[7] = np.nan
    with pytest.raises(OptimizerError, match="fitness 7 = NaN is not finite"):
        opt.tell(f)
    f[7] = -np.inf
    with pytest.raises(OptimizerError, match="fitness 7 = -inf is not finite"):
        opt.tell(f)
    with pytest.raises(OptimizerError, match=r"fitness has shape \(20, 1\)"):
        opt.tell(np.ones((20, 1)))
    with pytest.raises(OptimizerError, match="fitness has dtype complex128"):
        opt.tell(np.ones(20, dtype=complex))
    with pytest.raises(OptimizerError, match="fitness has dtype"):
        opt.tell(["a"] * 20)
    # The batch stays pending after refused tells; integer fitness is fine.
    assert opt.pending == 20
    opt.tell(np.arange(20))
    assert opt.pending is None
    assert opt.status()["generation"] == 1


def test_finished_optimizer_returns_empty_batches():
    opt = gfsclik.Optimizer("ga", [(-1, 1)] * 3, seed=0,
                            config={"population_size": 4, "generations": 2})
    shapes = []
    while True:
        X = opt.ask()
        shapes.append(X.shape)
        if len(X) == 0:
            break
        opt.tell(np.zeros(len(X)))
    assert shapes[-1] == (0, 3) and opt.finished
    assert opt.ask().shape == (0, 3)


# --- run(): budget, stop reasons, objective errors, interrupts, progress ----------------------


class Counting:
    def __init__(self, f=sphere):
        self.calls = 0
        self.f = f

    def __call__(self, x):
        self.calls += 1
        return self.f(x)


@pytest.mark.parametrize("budget", [1, 19, 20, 21, 38, 60, 1801, 1802, 5000])
def test_run_spends_exactly_the_budget_like_the_driver(budget):
    obj = Counting()
    opt = gfsclik.Optimizer("ga", [(-5, 5)] * 4, seed=1)
    r = gfsclik.run(opt, obj, budget, progress=False)
    expected = min(budget, 1802)  # the default GA finishes after 20 + 99 * 18 evaluations
    assert r.evaluations == obj.calls == expected
    assert r.curve[-1][0] == expected
    # Batches of 20 then 18, the last one cut by the budget, as the Rust driver does.
    ends = [20 + 18 * k for k in range(100)]
    expected_curve = []
    for e in ends:
        expected_curve.append(min(e, budget))
        if e >= budget:
            break
    assert [e for e, _ in r.curve] == expected_curve
    assert r.generations == len(r.curve)
    assert all(a >= b for (_, a), (_, b) in zip(r.curve, r.curve[1:]))
    assert r.best_fitness == r.curve[-1][1] == sphere(r.best_x)
    assert r.stop_reason == ("optimizer_finished" if budget > 1802 else "budget_exhausted")
    cut = budget < 1802 and budget not in ends
    # A batch cut by the budget is not told: the optimizer is left pending.
    assert opt.pending == (None if not cut else (20 if budget < 20 else 18))


def test_run_matches_a_manual_ask_tell_loop():
    r = gfsclik.run(gfsclik.Optimizer("cmaes", [(-3, 3)] * 3, seed=9), sphere, 500,
                    progress=False)
    opt = gfsclik.Optimizer("cmaes", [(-3, 3)] * 3, seed=9)
    best, spent, curve = np.inf, 0, []
    while spent < 500:
        X = opt.ask()
        X = X[: 500 - spent]
        f = np.array([sphere(x) for x in X])
        best = min(best, f.min())
        spent += len(X)
        curve.append((spent, best))
        if spent < 500:
            opt.tell(f)
    assert r.curve == curve and r.best_fitness == best


def test_run_continues_an_optimizer_and_rejects_bad_budgets():
    records = []
    gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)], seed=0), sphere, 56, progress=False,
                callback=records.append)
    opt = gfsclik.Optimizer("ga", [(-1, 1)], seed=0)
    assert gfsclik.run(opt, sphere, 38, progress=False).generations == 2
    more = gfsclik.run(opt, sphere, 18, progress=False)  # generation 3 of the same GA
    assert more.curve == [(18, records[2]["batch_best"])]
    for budget, match in [(0, r"`budget` = 0: expected an integer in 1\.\.=100000000"),
                          (-3, "`budget` = -3"), (2.5, r"`budget` = 2\.5 \(a float\)"),
                          (True, r"`budget` = True \(a bool\)"),
                          (2**64, "`budget` = 18446744073709551616: expected")]:
        with pytest.raises(OptimizerError, match=match):
            gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), sphere, budget, progress=False)
    with pytest.raises(OptimizerError, match="expected a gfsclik.Optimizer"):
        gfsclik.run("ga", sphere, 10)  # type: ignore[arg-type]
    with pytest.raises(OptimizerError, match="expected a callable"):
        gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), 3, 10)  # type: ignore[arg-type]


def test_run_on_a_finished_optimizer_evaluates_nothing():
    opt = gfsclik.Optimizer("ga", [(-1, 1)], config={"population_size": 2, "generations": 1,
                                                      "tournament_size": 2})
    r = gfsclik.run(opt, sphere, 100, progress=False)
    assert r.stop_reason == "optimizer_finished" and r.evaluations == 2
    with pytest.raises(OptimizerError, match="evaluated no candidate"):
        gfsclik.run(opt, sphere, 100, progress=False)


@pytest.mark.parametrize("bad,shown", [(np.nan, "NaN"), (np.inf, "inf"), (-np.inf, "-inf")])
def test_non_finite_objective_values_name_the_candidate(bad, shown):
    calls = Counting(lambda x: bad if calls.calls == 25 else sphere(x))
    with pytest.raises(OptimizerError,
                       match=f"returned {shown} for candidate 4 of batch 2 \\(evaluation 25\\)"):
        gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), calls, 100, progress=False)
    batch = lambda X: np.where(np.arange(len(X)) == 3, bad, 0.0)  # noqa: E731
    with pytest.raises(OptimizerError, match=f"returned {shown} for candidate 3 of batch 1"):
        gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), batch, 100, batch=True, progress=False)


def test_bad_objective_return_values():
    opt = lambda: gfsclik.Optimizer("ga", [(-1, 1)] * 2)  # noqa: E731
    with pytest.raises(OptimizerError, match="returned a list for candidate 0 of batch 1"):
        gfsclik.run(opt(), lambda x: [1.0], 10, progress=False)
    with pytest.raises(OptimizerError, match="returned a bool"):
        gfsclik.run(opt(), lambda x: True, 10, progress=False)
    with pytest.raises(OptimizerError, match=r"returned 19 values of shape \(19,\) for a batch of 20"):
        gfsclik.run(opt(), lambda X: np.zeros(len(X) - 1), 100, batch=True, progress=False)
    with pytest.raises(OptimizerError, match="dtype"):
        gfsclik.run(opt(), lambda X: ["x"] * len(X), 100, batch=True, progress=False)
    # numpy scalars and 0-d arrays are numbers
    r = gfsclik.run(opt(), lambda x: np.float32(np.sum(x**2)), 40, progress=False)
    assert r.evaluations == 40


def test_objective_exceptions_propagate_unchanged():
    def boom(x):
        raise ValueError("objective exploded")

    with pytest.raises(ValueError, match="objective exploded"):
        gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), boom, 10, progress=False)


def test_keyboard_interrupt_returns_the_partial_result():
    state = {"n": 0}

    def objective(x):
        state["n"] += 1
        if state["n"] == 50:  # inside the third batch (20 + 18 + ...)
            raise KeyboardInterrupt
        return sphere(x)

    opt = gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0)
    r = gfsclik.run(opt, objective, 1000, progress=False)
    assert r.stop_reason == "interrupted"
    assert r.evaluations == 38 and r.generations == 2 and len(r.curve) == 2
    assert opt.pending == 18  # the interrupted batch was not told

    def first(x):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), first, 100, progress=False)


def test_callback_sees_every_batch_and_can_stop():
    records = []
    r = gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0), sphere, 100,
                    callback=records.append, progress=False)
    assert [rec["generation"] for rec in records] == [1, 2, 3, 4, 5, 6]
    assert [rec["evaluations"] for rec in records] == [20, 38, 56, 74, 92, 100]
    assert [rec["batch_size"] for rec in records] == [20, 18, 18, 18, 18, 8]
    assert records[-1]["best_fitness"] == r.best_fitness
    assert records[0]["improved"] and records[0]["status"]["generation"] == 1
    assert all(rec["batch_best"] <= rec["batch_mean"] * (1 + 1e-12) for rec in records)
    stopped = gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0), sphere, 100,
                          callback=lambda rec: rec["generation"] == 2, progress=False)
    assert stopped.stop_reason == "interrupted" and stopped.evaluations == 38
    assert stopped.curve == r.curve[:2]


def test_progress_false_is_silent(capfd):
    gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), sphere, 100, progress=False)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_progress_auto_is_silent_when_stderr_is_not_a_terminal(capfd):
    gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), sphere, 100)
    assert capfd.readouterr() == ("", "")


def test_progress_true_shows_a_bar(capfd):
    pytest.importorskip("tqdm")
    gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), sphere, 100, progress=True)
    out, err = capfd.readouterr()
    assert out == ""
    assert "ga" in err and "100/100" in err and "best" in err


def test_progress_without_tqdm_falls_back_to_lines(capfd, monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # makes `import tqdm.auto` fail
    gfsclik.run(gfsclik.Optimizer("ga", [(-1, 1)]), sphere, 100, progress=True)
    out, err = capfd.readouterr()
    assert out == ""
    assert "ga: 100/100 evaluations, gen 6 best" in err


def test_run_result_to_dict_is_json():
    r = gfsclik.run(gfsclik.Optimizer("random", [(-1, 1)] * 2, seed=5), sphere, 30,
                    progress=False)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["optimizer"] == "random" and d["seed"] == 5 and d["evaluations"] == 30
    assert d["best_fitness"] == r.best_fitness and len(d["best_x"]) == 2


def test_run_result_repr_is_one_short_line():
    r = gfsclik.run(gfsclik.Optimizer("random", [(-1, 1)] * 62, seed=5), sphere, 400,
                    progress=False)
    text = repr(r)
    assert "\n" not in text and len(text) < 300, text
    assert "optimizer='random'" in text and "evaluations=400" in text
    assert f"curve=<{len(r.curve)} points>" in text and "best_x=<62 values>" in text


# --- run() is the Rust driver: foreign optimizers, exceptions, threads -----------------------


class Oops(Exception):
    """An exception type of the user's own, to see it come out of the driver unchanged."""


class Delegating:
    """A Python ask/tell optimizer delegating to a native one (so the driver sees a foreign
    object whose candidates are the Rust optimizer's)."""

    def __init__(self, inner, fail=None):
        self.inner, self.fail, self.batches = inner, fail or {}, 0

    def ask(self):
        self.batches += 1
        if self.fail.get("ask") == self.batches:
            raise self.fail["error"]
        return self.inner.ask()

    def tell(self, fitness):
        if self.fail.get("tell") == self.batches:
            raise self.fail["error"]
        self.inner.tell(fitness)


@pytest.mark.parametrize("budget", [1, 19, 21, 57, 100])
def test_a_python_optimizer_is_truncated_by_the_driver_like_a_rust_one(budget):
    native = gfsclik.Optimizer("ga", [(-5, 5)] * 3, seed=7)
    python = Delegating(gfsclik.Optimizer("ga", [(-5, 5)] * 3, seed=7))
    a = gfsclik.run(native, sphere, budget, progress=False)
    b = gfsclik.run(python, sphere, budget, progress=False)
    assert b.optimizer == "Delegating" and a.optimizer == "ga"
    assert (a.evaluations, a.generations, a.stop_reason) == (b.evaluations, b.generations,
                                                              b.stop_reason)
    assert a.evaluations == budget and a.curve == b.curve
    assert a.best_x.tobytes() == b.best_x.tobytes() and a.best_fitness == b.best_fitness
    # The batch the budget cuts is evaluated in part and told to neither.
    assert native.pending == python.inner.pending
    assert native.pending == (None if budget in (20, 38, 56, 74, 92) else
                              (20 if budget < 20 else 18))


@pytest.mark.parametrize("where,native", [("ask", False), ("tell", False), ("objective", False),
                                          ("callback", False), ("objective", True),
                                          ("callback", True)])
def test_an_exception_in_python_code_propagates_as_it_was_raised(where, native):
    error = Oops(f"raised in {where}")
    inner = gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0)
    opt = inner if native else Delegating(inner, fail={where: 2, "error": error})
    calls = Counting(lambda x: _raise(error) if where == "objective" and calls.calls == 25
                     else sphere(x))

    def callback(record):
        if where == "callback" and record["generation"] == 2:
            raise error

    with pytest.raises(Oops, match=f"^raised in {where}$") as excinfo:
        gfsclik.run(opt, calls, 100, progress=False, callback=callback)
    assert excinfo.value is error  # the very exception object, not a copy or a wrapper
    assert calls.calls == {"ask": 20, "tell": 38, "objective": 25, "callback": 38}[where]


def _raise(error):
    raise error


def test_keyboard_interrupt_in_a_python_ask_tell_or_callback_returns_the_partial_result():
    def run(fail=None, callback=None, budget=1000):
        opt = Delegating(gfsclik.Optimizer("ga", [(-1, 1)] * 2, seed=0), fail=fail)
        return opt, gfsclik.run(opt, sphere, budget, progress=False, callback=callback)

    # In ask: the batches before it.
    opt, r = run({"ask": 3, "error": KeyboardInterrupt()})
    assert (r.stop_reason, r.generations, r.evaluations) == ("interrupted", 2, 38)
    # In tell: the batch was evaluated, so it counts (it is just not told).
    opt, r = run({"tell": 2, "error": KeyboardInterrupt()})
    assert (r.stop_reason, r.generations, r.evaluations) == ("interrupted", 2, 38)
    assert opt.inner.pending == 18 and len(r.curve) == 2
    # In the callback of the batch the budget cuts: interrupted, not budget_exhausted (a
    # callback returning True there leaves the budget's reason).
    def interrupt(record):
        if record["generation"] == 3:
            raise KeyboardInterrupt

    _, r = run(callback=interrupt, budget=50)
    assert (r.stop_reason, r.generations, r.evaluations) == ("interrupted", 3, 50)
    _, r = run(callback=lambda record: record["generation"] == 3, budget=50)
    assert (r.stop_reason, r.generations, r.evaluations) == ("budget_exhausted", 3, 50)
    # Before anything was evaluated: the KeyboardInterrupt itself.
    with pytest.raises(KeyboardInterrupt):
        run({"ask": 1, "error": KeyboardInterrupt()})


def test_the_driver_reports_each_python_status_and_its_own_records():
    class WithStatus(Delegating):
        def status(self):
            return {"batches": self.batches, "shape": (1, 2)}  # a tuple stays a tuple

    seen = []
    r = gfsclik.run(WithStatus(gfsclik.Optimizer("random", [(-1, 1)] * 2, seed=3)), sphere, 45,
                    progress=False, callback=seen.append)
    assert [rec["status"] for rec in seen] == [{"batches": k, "shape": (1, 2)} for k in (1, 2, 3)]
    # The native path: the records the observer saw, with the optimizer's own status, are
    # returned with the outcome.
    observed = []
    out = gfsclik._core.drive(gfsclik.Optimizer("random", [(-1, 1)] * 2, seed=3)._core,
                              lambda X, g, e: np.array([sphere(x) for x in X]), 45,
                              observed.append)
    assert out["records"] == observed and out["curve"] == r.curve
    # The cut third batch (5 of 20) is not told, so the optimizer's count has not moved.
    assert [(rec["generation"], rec["batch_size"], rec["status"]["evaluations"])
            for rec in observed] == [(1, 20, 20), (2, 20, 40), (3, 5, 40)]
    assert out["best"].tobytes() == r.best_x.tobytes() and out["stop_reason"] == r.stop_reason


def test_run_is_deterministic_across_thread_counts():
    code = (
        "import json, numpy as np, gfsclik\n"
        "from gfsclik.bench.optimizers import PyCma\n"
        "obj = lambda X: gfsclik.evaluate_batch(X, 'train')\n"
        "out = []\n"
        "for opt in (gfsclik.Optimizer('ga', space='genome', seed=3,\n"
        "                              config={'population_size': 8}),\n"
        "            PyCma(*gfsclik.genome_space(), 3, {'popsize': 6})):\n"
        "    r = gfsclik.run(opt, obj, 21, batch=True, progress=False)\n"
        "    out.append([r.best_x.tobytes().hex(), r.best_fitness.hex(), r.curve])\n"
        "print(json.dumps(out))\n"
    )

    def runs_on(threads):
        child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               env={**os.environ, "RAYON_NUM_THREADS": threads})
        assert child.returncode == 0, child.stderr
        return json.loads(child.stdout)

    one = runs_on("1")
    assert one == runs_on("2")
    assert [len(run[2]) for run in one] == [3, 4]  # 8 + 8 + 5 and 6 + 6 + 6 + 3
