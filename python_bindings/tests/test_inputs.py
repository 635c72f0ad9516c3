"""Bounds that hold at every entry point of the package: the thread bound on import, batch caps
and Ctrl-C during long native calls, and Python arguments that only ever raise the package's
own exceptions (docs/LIMITS.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import gfsclik
from gfsclik import (
    ConfigError,
    GenomeError,
    GfsClikError,
    GfsClikScheduleEnv,
    GfsClikScheduleVectorEnv,
    GfsClikVectorEnv,
    OptimizerError,
    _core,
)

SMALL = {"tasks": {"paths": {"train_count": 3, "heldout_count": 2}}}


# --- the thread bound -------------------------------------------------------------------------


@pytest.mark.parametrize("value", ["300", "100000", "many"])
def test_import_refuses_a_thread_count_past_the_bound_with_the_cli_message(value):
    env = dict(os.environ, RAYON_NUM_THREADS=value)
    started = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", "import gfsclik"], capture_output=True, text=True, env=env,
        timeout=120,
    )
    assert out.returncode != 0
    # The message of every CLI command (tests/cli_tasks.rs), as the package's ConfigError.
    message = f"`RAYON_NUM_THREADS` = {value}: expected an integer in 1..=256"
    assert f"gfsclik.ConfigError: {message}" in out.stderr, out.stderr
    assert time.perf_counter() - started < 60, "threads were spawned before the check"


def test_the_thread_bound_is_the_study_crates():
    assert _core.MAX_THREADS == 256
    env = dict(os.environ, RAYON_NUM_THREADS="3")
    code = "import gfsclik; print(gfsclik.evaluate_batch([gfsclik.Genome()]).size)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "1", out.stderr


# --- Ctrl-C during long native calls, and batch caps --------------------------------------------


class _Interrupted(Exception):
    pass


def _raise_interrupted(signum, frame):  # type: ignore[no-untyped-def]
    raise _Interrupted


# A batch that runs for tens of seconds (hundreds in a debug build): 20 000 episodes of the
# training scenario, or 7 000 × 3 on the small paths set.
LONG_CALLS = {
    "evaluate_batch": lambda: gfsclik.evaluate_batch(np.zeros((20_000, 62)), normalized=True),
    "evaluate_task": lambda: gfsclik.evaluate_task(
        np.zeros((7_000, 62)), "paths", config=SMALL, normalized=True
    ),
    "evaluate_task_instances": lambda: gfsclik.evaluate_task_instances(
        np.zeros((7_000, 62)), "paths", config=SMALL, normalized=True
    ),
    # Building a 10 000-instance set: ~30 000 plain-CLIK episodes.
    "a task set's build": lambda: gfsclik.evaluate_task(
        [gfsclik.Genome()], "paths", "heldout", config={"tasks": {"paths": {"heldout_count": 10_000}}}
    ),
}


@pytest.mark.parametrize("name", sorted(LONG_CALLS))
def test_ctrl_c_stops_a_long_batch_within_about_an_episode(name):
    x = np.random.default_rng(5).uniform(-1, 1, (3, 62))
    before = gfsclik.evaluate_task(x, "paths", config=SMALL, normalized=True)  # builds the set
    previous = signal.signal(signal.SIGINT, _raise_interrupted)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    try:
        started = time.perf_counter()
        timer.start()
        with pytest.raises(_Interrupted):
            LONG_CALLS[name]()
        waited = time.perf_counter() - started - 0.5
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # One episode is a few ms; the whole batch takes tens of seconds.
    assert waited < 5.0, f"{name} took {waited:.1f} s to see Ctrl-C"
    # Nothing is left behind: the next call gives the same values, bit for bit.
    after = gfsclik.evaluate_task(x, "paths", config=SMALL, normalized=True)
    assert after.tobytes() == before.tobytes()


def test_ctrl_c_is_a_keyboard_interrupt_by_default():
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            LONG_CALLS["evaluate_batch"]()
    finally:
        timer.cancel()


class _Claims:
    """A sequence that claims a huge length and must not be iterated."""

    def __len__(self) -> int:
        return 10**12

    def __iter__(self):  # type: ignore[no-untyped-def]
        raise AssertionError("iterated before the size was checked")


def test_batches_past_the_cap_are_refused_by_size_before_conversion():
    cap = _core.MAX_EVALUATION_BATCH
    assert cap == 65_536
    for call in (
        lambda g: gfsclik.evaluate_batch(g),
        lambda g: gfsclik.evaluate_task(g, "paths", config=SMALL),
        lambda g: gfsclik.evaluate_task_instances(g, "paths", config=SMALL),
    ):
        with pytest.raises(GenomeError, match=r"`genomes` = 1000000000000 genomes: expected at "
                                              r"most 65536 genomes per call"):
            call(_Claims())
        with pytest.raises(GenomeError, match="`genomes` = 65537 genomes"):
            call(np.zeros((cap + 1, 62)))
        # An iterator has no length: it is read only up to the cap.
        endless = (gfsclik.Genome() for _ in range(10**12))
        with pytest.raises(GenomeError, match="`genomes` = 65537 genomes"):
            call(endless)


def test_per_instance_results_are_capped_by_their_product():
    big = {"tasks": {"paths": {"train_count": 17}}}
    assert _core.MAX_INSTANCE_RESULTS == 2**20
    with pytest.raises(GenomeError, match=r"65536 genomes × 17 instances = 1114112 results; "
                                          r"expected at most 1048576"):
        gfsclik.evaluate_task_instances(np.zeros((65_536, 62)), "paths", config=big,
                                        normalized=True)


# --- Python arguments raise the package's own exceptions ------------------------------------


def _deep(levels: int) -> dict:
    d: dict = {}
    cur = d
    for _ in range(levels):
        cur["a"] = {}
        cur = cur["a"]
    return d


TOO_BIG = str(2**64)


@pytest.mark.parametrize(
    "call,error,match",
    [
        (lambda: GfsClikScheduleEnv(decision_interval=2**64), ConfigError,
         f"`decision_interval` = {TOO_BIG}: expected an integer in 1..=1000000"),
        (lambda: GfsClikScheduleEnv(decision_interval=2.0), ConfigError,
         r"`decision_interval` = 2.0 \(a float\): expected an integer in 1..=1000000"),
        (lambda: GfsClikScheduleEnv(decision_interval=True), ConfigError,
         r"`decision_interval` = True \(a bool\)"),
        (lambda: GfsClikScheduleVectorEnv(2, decision_interval=2**64), ConfigError,
         f"`decision_interval` = {TOO_BIG}: expected"),
        (lambda: GfsClikVectorEnv(num_envs=2**64), ConfigError,
         rf"`num_envs` = {TOO_BIG} \(about 4.98e15 GiB at ~290 KB per sub-env\): expected an "
         r"integer in 1\.\.=4096"),
        (lambda: GfsClikVectorEnv(num_envs=2**200), ConfigError,
         f"`num_envs` = {2**200}: expected an integer in 1..=4096"),
        (lambda: GfsClikVectorEnv(num_envs=2.0), ConfigError,
         r"`num_envs` = 2.0 \(a float\): expected an integer in 1..=4096"),
        (lambda: GfsClikScheduleVectorEnv(num_envs="2"), ConfigError,
         r"`num_envs` = '2' \(a str\)"),
        (lambda: gfsclik.run(gfsclik.Optimizer("random", [(0, 1)]), lambda x: 0.0, 2**64),
         OptimizerError, f"`budget` = {TOO_BIG}: expected an integer in 1..=100000000"),
        (lambda: _core.drive(gfsclik.Optimizer("random", [(0, 1)])._core, lambda *a: 0, 2**64),
         OptimizerError, f"`budget` = {TOO_BIG}: expected"),
        (lambda: gfsclik.Optimizer("random", [(0, 1)], seed=2**64), OptimizerError,
         f"`seed` = {TOO_BIG}: expected an integer in 0..=18446744073709551615"),
        (lambda: gfsclik.Genome().to_fll(resolution=2**40), ConfigError,
         f"`resolution` = {2**40}: expected an integer in 1..=4294967295"),
        (lambda: gfsclik.simulate("train", config={"monte_carlo": {"seed": 2**70}}), ConfigError,
         f"`config.monte_carlo.seed` = {2**70}: expected an integer in "
         "-9223372036854775808..=18446744073709551615"),
        (lambda: gfsclik.simulate("train", config={"monte_carlo": {"seed": 2**63}}), ConfigError,
         "monte_carlo.seed"),
        (lambda: gfsclik.simulate("train", config=_deep(100_000)), ConfigError,
         "config is nested deeper than 32 levels"),
        (lambda: gfsclik.Arm(config={"arm": {"gravity_mps2": float("nan")}}), ConfigError,
         r"`config.arm.gravity_mps2` = nan: expected a finite number"),
        (lambda: gfsclik.Arm(config={"arm": {1: 2}}), ConfigError,
         r"`config.arm` has a key 1 \(a int\): expected str keys"),
        (lambda: gfsclik.Arm(config={"arm": {"masses_kg": object()}}), ConfigError,
         r"`config.arm.masses_kg` is a object: expected plain TOML/JSON data"),
        (lambda: gfsclik.Optimizer("ga", [(0, 1)], config=_deep(100_000)), OptimizerError,
         "config is nested deeper than 32 levels"),
        (lambda: gfsclik.Optimizer("ga", [(0, 1)], config={"population_size": 2**70}),
         OptimizerError, f"`config.population_size` = {2**70}: expected an integer"),
    ],
)
def test_bad_arguments_raise_the_packages_exceptions_naming_them(call, error, match):
    with pytest.raises(error, match=match) as raised:
        call()
    assert isinstance(raised.value, GfsClikError)
    assert not isinstance(raised.value, (TypeError, OverflowError, RecursionError))


def test_integers_in_range_and_numpy_integers_are_accepted():
    env = GfsClikScheduleEnv(decision_interval=np.int64(50))
    assert env.decision_interval == 50
    env.close()
    vec = GfsClikVectorEnv(num_envs=np.uint8(2))
    assert vec.num_envs == 2
    vec.close()
    arm = gfsclik.Arm(config={"arm": {"masses_kg": [np.float32(0.5), 0.25, np.int64(1)]},
                              "monte_carlo": {"seed": np.uint64(2**63 - 1)}})
    assert arm.params["masses_kg"] == [0.5, 0.25, 1.0]
    assert _core.check_integer("k", np.int16(-3), -5, 5) == -3
    with pytest.raises(OptimizerError, match=r"invalid argument `k` = 6: expected an integer "
                                             r"in -5..=5"):
        _core.check_integer("k", 6, -5, 5, OptimizerError)
