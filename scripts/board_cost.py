#!/usr/bin/env python3
"""Where a board's time goes: a per-entry cost table from its records (``runs.jsonl``).

For every entry and task it gives the median over runs of the optimization's wall time
(``timing.wall_s``), the evaluation of the solution (``timing.evaluation_s``), the building of
the optimizer or agent (``timing.setup_s``), the episodes spent, and an estimate of the part of
the wall time our env spends simulating those episodes: episodes × the cost of one episode of
the task's training set, measured here on one thread (``gfsclik.evaluate_task`` /
``evaluate_batch`` of the neutral genome), divided by the run's worker threads
(``timing.threads``; an entry that evaluates one candidate at a time uses one of them, so for
it the estimate is low). The rest of the wall time is the entry's own code and library (the
ask/tell loop, Optuna's TPE, torch, the Python per-step loop of the schedule env).

Run on the machine that made the board, with nothing else running:

    .venv/bin/python scripts/board_cost.py leaderboard/runs.jsonl

It prints a Markdown table (for docs/PERFORMANCE.md) and the board's totals.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Dict, List, Tuple

os.environ["RAYON_NUM_THREADS"] = "1"  # before the import: the env's thread pool is built once

import gfsclik  # noqa: E402

#: The cap on the records read (the study crate's MAX_RECORDS_BYTES is the real bound).
MAX_BYTES = 256 * 1024 * 1024


def episode_cost(task: str, scenario: str, repeats: int) -> float:
    """Seconds of one episode of ``task``'s training set on one thread (best of ``repeats``)."""
    neutral = gfsclik.Genome.neutral().to_vector()
    genomes = [neutral] * 4
    best = float("inf")
    for i in range(repeats + 1):  # the first builds the task's sets: not counted
        start = time.perf_counter()
        if task == "paper":
            gfsclik.evaluate_batch(genomes, scenario)
            n = len(genomes)
        else:
            n = sum(len(per) for per in gfsclik.evaluate_task_instances(genomes, task, "train"))
        if i > 0:
            best = min(best, (time.perf_counter() - start) / n)
    return best


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("records", type=Path, help="a board's runs.jsonl")
    ap.add_argument("--repeats", type=int, default=3, help="timings per task (best kept)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1, got {args.repeats}")
    size = args.records.stat().st_size
    if size > MAX_BYTES:
        ap.error(f"{args.records} is {size} bytes, above the {MAX_BYTES} this script reads")
    groups: Dict[Tuple[str, str], List[Dict[str, Any]]] = defaultdict(list)
    order: List[str] = []
    tasks: List[str] = []
    scenario = "train"
    for line in args.records.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if "run_key" not in r or "timing" not in r:
            continue  # a failed-run line
        if r["optimizer"] not in order:
            order.append(r["optimizer"])
        groups[(r["optimizer"], r["task"])].append(r)
        if r["task"] not in tasks:
            tasks.append(r["task"])
        if r["task"] == "paper":
            scenario = r["scenario"]
    cost = {t: episode_cost(t, scenario, args.repeats) for t in tasks}
    print("| entry | task | runs | wall s/run | env (est.) | rest: entry's own | evaluation s/run | setup s/run |")
    print("|---|---|---|---|---|---|---|---|")
    total_wall = total_eval = 0.0
    per_entry: Dict[str, float] = defaultdict(float)
    for entry in order:
        for t in tasks:
            rs = groups.get((entry, t), [])
            if not rs:
                continue
            wall = statistics.median(r["timing"]["wall_s"] for r in rs)
            ev = statistics.median(r["timing"]["evaluation_s"] for r in rs)
            setups = [r["timing"].get("setup_s") for r in rs if r["timing"].get("setup_s") is not None]
            episodes = statistics.median(r["episodes"] for r in rs)
            threads = statistics.median(r["timing"]["threads"] for r in rs)
            env = min(wall, episodes * cost[t] / max(threads, 1))
            share = env / wall if wall > 0 else 0.0
            setup = f"{statistics.median(setups):.1f}" if setups else "–"
            print(
                f"| {entry} | {t} | {len(rs)} | {wall:.1f} | {env:.1f} s ({100 * share:.0f} %) "
                f"| {wall - env:.1f} s ({100 * (1 - share):.0f} %) | {ev:.1f} | {setup} |"
            )
            s = sum(r["timing"]["wall_s"] + r["timing"]["evaluation_s"] for r in rs)
            per_entry[entry] += s
            total_wall += sum(r["timing"]["wall_s"] for r in rs)
            total_eval += sum(r["timing"]["evaluation_s"] for r in rs)
    print()
    print("Episode cost on one thread (s): " + ", ".join(f"{t} {cost[t] * 1e3:.2f} ms" for t in tasks))
    print(
        f"Run time of the records: {(total_wall + total_eval) / 60:.1f} min "
        f"(optimization {total_wall / 60:.1f}, evaluation {total_eval / 60:.1f})"
    )
    print("Per entry (min): " + ", ".join(f"{e} {per_entry[e] / 60:.1f}" for e in order))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
