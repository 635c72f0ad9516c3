#!/usr/bin/env python3
"""Performance of the Python package, measured in one run (figures for docs/PERFORMANCE.md).

(a) ``gymnasium.make("GfsClikSchedule-v0").step()`` in µs per call, against gymnasium's
    pure-Python ``Pendulum-v1`` (target ≤ 3 µs);
(b) the native vector env: env-steps/s of ``GfsClikSchedule-v0`` with 64 sub-envs (decision
    interval 1) on this machine's cores, against ``SyncVectorEnv`` of 64 ``Pendulum-v1``
    (target ≥ 1,000,000 env-steps/s with 64 envs on 2 cores);
(c) ``gfsclik.evaluate_batch`` of 20 genomes on ``train`` against the Rust CLI doing the same
    work (``gfsclik train --optimizer random --budget 20``: 20 random genomes, one training
    episode each), as a ratio of wall times (target within 10 %).

Every figure is the best of several repeats (the least disturbed by other load). Parts whose
package pieces are missing are skipped with a message.

Run: ``PYTHONPATH=python_bindings/python python python_bindings/benches/bench_python.py
--out bench.json`` (``--quick`` for a fast smoke run).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[2]


def best_of(repeats: int, fn: Callable[[], float]) -> float:
    """The smallest of ``repeats`` measurements."""
    return min(fn() for _ in range(repeats))


def single_step_us(make: Callable[[], Any], action: np.ndarray, steps: int, repeats: int) -> float:
    """µs per ``env.step`` call (resets when an episode ends are included, amortized)."""
    env = make()
    env.reset(seed=0)

    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        return (time.perf_counter() - t0) / steps * 1e6

    run()  # warm-up
    out = best_of(repeats, run)
    env.close()
    return out


def vector_steps_per_s(make: Callable[[], Any], action: np.ndarray, steps: int, repeats: int) -> float:
    """Env-steps per second of a vector env stepped with the same batched action."""
    env = make()
    env.reset(seed=0)
    n = env.num_envs

    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        return (time.perf_counter() - t0) / steps

    run()
    per_step = best_of(repeats, run)
    env.close()
    return n / per_step


def part_a(args: argparse.Namespace, results: Dict[str, Any]) -> None:
    import gymnasium

    import gfsclik  # noqa: F401  (registers the envs)

    steps = 3000 if args.quick else 30000
    pend = single_step_us(
        lambda: gymnasium.make("Pendulum-v1"), np.zeros(1, np.float32), steps, args.repeats
    )
    results["a_pendulum_step_us"] = pend
    try:
        __import__("gfsclik.envs.schedule_env")
    except ImportError as e:
        print(f"(a) skipped GfsClikSchedule-v0: gfsclik.envs not importable ({e})")
        results["a_schedule_step_us"] = None
        return
    ours = single_step_us(
        lambda: gymnasium.make("GfsClikSchedule-v0"), np.zeros(2, np.float32), steps, args.repeats
    )
    results["a_schedule_step_us"] = ours


def part_b(args: argparse.Namespace, results: Dict[str, Any]) -> None:
    import gymnasium

    import gfsclik  # noqa: F401

    n = args.num_envs
    steps = 500 if args.quick else 5000
    ours = vector_steps_per_s(
        lambda: gymnasium.make_vec(
            "GfsClikSchedule-v0", num_envs=n, vectorization_mode="vector_entry_point"
        ),
        np.zeros((n, 2), np.float32),
        steps,
        args.repeats,
    )
    results["b_native_vector_env_steps_per_s"] = ours
    pend = vector_steps_per_s(
        lambda: gymnasium.make_vec("Pendulum-v1", num_envs=n, vectorization_mode="sync"),
        np.zeros((n, 1), np.float32),
        max(20, steps // 20),
        args.repeats,
    )
    results["b_pendulum_sync_env_steps_per_s"] = pend


def find_cli(explicit: Optional[str]) -> Optional[pathlib.Path]:
    """The release `gfsclik` CLI: --cli, $CARGO_TARGET_DIR/release, or the repo's target/."""
    candidates = []
    if explicit:
        candidates.append(pathlib.Path(explicit))
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "gfsclik")
    candidates.append(REPO / "target" / "release" / "gfsclik")
    found = shutil.which("gfsclik")
    if found:
        candidates.append(pathlib.Path(found))
    return next((c for c in candidates if c.is_file()), None)


def part_c(args: argparse.Namespace, results: Dict[str, Any]) -> None:
    import gfsclik

    if not hasattr(gfsclik, "evaluate_batch"):
        print("(c) skipped: gfsclik.evaluate_batch not in this tree yet")
        return
    cli = find_cli(args.cli)
    if cli is None:
        print("(c) skipped: no release `gfsclik` CLI (cargo build --release, or pass --cli)")
        return
    repeats = max(3, args.repeats)
    rng = np.random.default_rng(1)
    genomes = rng.uniform(-1.0, 1.0, (20, 62))

    def py_run() -> float:
        t0 = time.perf_counter()
        fitness = gfsclik.evaluate_batch(genomes, "train", normalized=True)
        dt = time.perf_counter() - t0
        assert fitness.shape == (20,)
        return dt

    py_run()
    py_s = best_of(repeats, py_run)
    out_dir = tempfile.mkdtemp(prefix="gfsclik-bench-")
    cmd = [
        str(cli), "train", "--optimizer", "random", "--budget", "20", "--scenario", "train",
        "--seed", "1", "--out", out_dir, "--no-progress", "--json",
    ]

    inner_times: List[float] = []

    def cli_run() -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        # The CLI's own measure of the same work (the batch of 20 episodes, without process
        # start-up and file writing): `elapsed_s` of its last log line.
        log = pathlib.Path(out_dir) / "log.jsonl"
        lines = log.read_text().splitlines() if log.is_file() else []
        if lines and json.loads(lines[-1]).get("elapsed_s") is not None:
            inner_times.append(float(json.loads(lines[-1])["elapsed_s"]))
        return wall

    cli_run()
    inner_times.clear()
    cli_s = best_of(repeats, cli_run)
    inner = min(inner_times) if inner_times else None
    shutil.rmtree(out_dir, ignore_errors=True)
    results["c_evaluate_batch_s"] = py_s
    results["c_cli_wall_s"] = cli_s
    results["c_cli_reported_elapsed_s"] = inner
    results["c_ratio_python_over_cli"] = py_s / inner if inner else None
    results["c_ratio_python_over_cli_wall"] = py_s / cli_s
    results["c_cli_command"] = " ".join(cmd[:-3] + ["<tmp>", "--no-progress", "--json"])


def rayon_threads() -> Optional[int]:
    env = os.environ.get("RAYON_NUM_THREADS")
    return int(env) if env and env.isdigit() else os.cpu_count()


def table(results: Dict[str, Any]) -> str:
    def fmt(v: Any, spec: str) -> str:
        return "skipped" if v is None else format(v, spec)

    def unit(v: Any, u: str) -> str:
        return "" if v is None else u

    rows: List[List[str]] = [
        ["(a) GfsClikSchedule-v0 step (gym.make)", fmt(results.get("a_schedule_step_us"), ".2f") + unit(results.get("a_schedule_step_us"), " µs"), "≤ 3 µs"],
        ["(a) Pendulum-v1 step (gym.make)", fmt(results.get("a_pendulum_step_us"), ".2f") + " µs", ""],
        [
            f"(b) native vector env, {results['num_envs']} envs",
            fmt(results.get("b_native_vector_env_steps_per_s"), ",.0f") + " steps/s",
            "≥ 1,000,000",
        ],
        [
            f"(b) SyncVectorEnv Pendulum-v1, {results['num_envs']} envs",
            fmt(results.get("b_pendulum_sync_env_steps_per_s"), ",.0f") + " steps/s",
            "",
        ],
        ["(c) evaluate_batch(20 genomes, train)", fmt(results.get("c_evaluate_batch_s"), ".4f") + unit(results.get("c_evaluate_batch_s"), " s"), ""],
        ["(c) CLI train --optimizer random --budget 20 (its elapsed_s)", fmt(results.get("c_cli_reported_elapsed_s"), ".4f") + unit(results.get("c_cli_reported_elapsed_s"), " s"), ""],
        ["(c) same, whole process wall time", fmt(results.get("c_cli_wall_s"), ".4f") + unit(results.get("c_cli_wall_s"), " s"), ""],
        ["(c) ratio Python / CLI (same work)", fmt(results.get("c_ratio_python_over_cli"), ".3f"), "≤ 1.10"],
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'measure'.ljust(width)}  {'value':>24}  target", "-" * (width + 36)]
    lines += [f"{r[0].ljust(width)}  {r[1]:>24}  {r[2]}" for r in rows]
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=pathlib.Path, help="write the results as JSON here")
    parser.add_argument(
        "--quick", action="store_true",
        help="fewer steps and repeats (smoke run; also with GFSCLIK_QUICK=1 in the environment)",
    )
    parser.add_argument("--repeats", type=int, default=None, help="repeats per figure (best kept)")
    parser.add_argument("--num-envs", type=int, default=64, help="sub-envs of part (b) (default 64)")
    parser.add_argument("--cli", help="path of the release `gfsclik` binary for part (c)")
    parser.add_argument(
        "--parts", default="abc", help="which parts to run, e.g. `b` or `ac` (default abc)"
    )
    args = parser.parse_args(argv)
    if os.environ.get("GFSCLIK_QUICK") == "1":  # the docs test's smoke-run switch
        args.quick = True
    if args.repeats is None:
        args.repeats = 2 if args.quick else 5
    if args.repeats < 1 or args.num_envs < 1:
        parser.error("--repeats and --num-envs must be at least 1")
    results: Dict[str, Any] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "rayon_threads": rayon_threads(),
        "load_average_before": os.getloadavg(),
        "num_envs": args.num_envs,
        "quick": args.quick,
    }
    try:
        import gfsclik

        results["gfsclik_version"] = gfsclik.__version__
    except ImportError as e:
        print(f"cannot import gfsclik: {e}", file=sys.stderr)
        return 1
    for part, fn in (("a", part_a), ("b", part_b), ("c", part_c)):
        if part in args.parts:
            fn(args, results)
    results["load_average_after"] = os.getloadavg()
    print(table(results))
    print(f"(load average before/after: {results['load_average_before']} / {results['load_average_after']})")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
