#!/usr/bin/env python3
"""Zero-shot to the conveyor, instance by instance: a board's genome runs of the static tasks
scored on the ``zero_shot`` task's held-out set, beside the runs trained on that task itself.

The board's records already hold the scores (``evaluation.zero_shot`` and, one character per
instance, ``evaluation.instances.zero_shot.limits``; the study file's ``zero_shot`` key); this
reads them and plain CLIK's limits on the same instances (``leaderboard.json``,
``zero_shot.heldout_instances``), pools the runs of every genome entry by training task and
prints, per task, the median of the runs' median effort and RMSE ratios to plain CLIK, their
violations of the set, and the instances that change hands: those plain CLIK leaves a limit
on that a run keeps (*avoided*), and those plain CLIK keeps that a run leaves (*added*). Runs
trained on the zero-shot task itself are scored on the same held-out set by the board; they
are pooled the same way (genome entries) or listed per entry (per-step policies).

    python3 scripts/zero_shot.py leaderboard/leaderboard.json leaderboard/runs.jsonl

Standard library only; prints a Markdown table (for docs/REPRODUCTION.md).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, Dict, List, Tuple

#: The cap on each file read (the study crate's MAX_RECORDS_BYTES is the records' real bound).
MAX_BYTES = 256 * 1024 * 1024


def read(path: Path) -> str:
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise SystemExit(f"error: {path} is {size} bytes, above the {MAX_BYTES} this script reads")
    return path.read_text(encoding="utf-8")


def row(label: str, runs: List[Tuple[float, float, str]], plain: str) -> str:
    """One table row over ``runs`` (effort ratio, RMSE ratio, limits per instance)."""
    viol = [sum(c != "." for c in lim) for _, _, lim in runs]
    base = sum(c != "." for c in plain)
    kept = [sum(a != "." and b == "." for a, b in zip(plain, lim)) for _, _, lim in runs]
    left = [sum(a == "." and b != "." for a, b in zip(plain, lim)) for _, _, lim in runs]
    fewer = sum(v < base for v in viol)
    same = sum(v == base for v in viol)
    return (
        f"| {label} | {len(runs)} | {statistics.median(e for e, _, _ in runs):.3f} "
        f"| {statistics.median(r for _, r, _ in runs):.3f} "
        f"| {statistics.median(viol):g} [{min(viol)}–{max(viol)}] "
        f"| {fewer} / {same} / {len(runs) - fewer - same} "
        f"| {sum(kept)} (≤ {max(kept)} a run) | {sum(left)} (≤ {max(left)} a run) |"
    )


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("board", type=Path, help="the board's leaderboard.json")
    ap.add_argument("records", type=Path, help="the board's runs.jsonl")
    args = ap.parse_args(argv)
    board = json.loads(read(args.board))
    target = board.get("zero_shot")
    if not target:
        raise SystemExit(f"error: {args.board} has no zero_shot task (the study file's `zero_shot` key)")
    plain = target["heldout_instances"]["limits"]
    name = target["task"]
    pooled: Dict[str, List[Tuple[float, float, str]]] = defaultdict(list)
    order: List[str] = []
    for line in read(args.records).splitlines():
        r: Dict[str, Any] = json.loads(line)
        if "run_key" not in r or "evaluation" not in r:
            continue  # a failed-run line
        ev = r["evaluation"]
        if r["task"] == name:
            label = "genome entries" if r["solution"]["kind"] == "genome" else r["optimizer"]
            key, score, lim = f"`{name}` itself: {label}", ev["heldout"], ev["instances"]["heldout"]
        elif "zero_shot" in ev:
            key, score, lim = f"`{r['task']}`", ev["zero_shot"], ev["instances"]["zero_shot"]
        else:
            continue  # a per-step policy of a static task: no zero-shot score
        if len(lim["limits"]) != len(plain):
            raise SystemExit(
                f"error: run {r['run_key']} has {len(lim['limits'])} instances on `{name}`, "
                f"plain CLIK {len(plain)}: the records and the board are of different studies"
            )
        if key not in order:
            order.append(key)
        pooled[key].append((score["median_effort_ratio"], score["median_rmse_ratio"], lim["limits"]))
    base = sum(c != "." for c in plain)
    print(f"Held-out set of `{name}`: {len(plain)} instances; plain CLIK leaves a limit on {base}.\n")
    print("| trained on | runs | effort ratio | RMSE ratio | violations | runs with fewer / "
          "as many / more than plain CLIK | avoided | added |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| – (plain CLIK, fixed gains) | – | 1 | 1 | {base} | – | – | – |")
    for key in sorted(order, key=lambda k: (k.startswith(f"`{name}` itself"), order.index(k))):
        print(row(key, pooled[key], plain))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
