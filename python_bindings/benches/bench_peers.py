#!/usr/bin/env python3
"""Wall time of one training run of each Nevergrad / Optuna peer of the board at the board's
budget (docs/PERFORMANCE.md, "The peers' cost"): the leaderboard's proposed entries, seed 1, on
``train``, through the study's Python runner (``run_python_optimizer``); training only (the
evaluation of the solution is the same for every optimizer).

Run: ``PYTHONPATH=python_bindings/python .venv/bin/python python_bindings/benches/bench_peers.py
2000 ngopt de optuna-cmaes optuna-tpe`` (one JSON line per peer).
"""

from __future__ import annotations

import json
import sys

from gfsclik.bench._runners import run_python_optimizer

PEERS = {
    "ngopt": {"factory": "gfsclik.bench.optimizers:Nevergrad",
              "config": {"optimizer": "NGOpt", "batch": 20}},
    "de": {"factory": "gfsclik.bench.optimizers:Nevergrad",
           "config": {"optimizer": "TwoPointsDE", "batch": 20}},
    "optuna-cmaes": {"factory": "gfsclik.bench.optimizers:Optuna",
                     "config": {"sampler": "CmaEsSampler", "popsize": 20}},
    "optuna-tpe": {"factory": "gfsclik.bench.optimizers:Optuna",
                   "config": {"sampler": "TPESampler"}},
}


def main(argv: list) -> int:
    if len(argv) < 2 or any(name not in PEERS for name in argv[1:]):
        sys.stderr.write(f"usage: bench_peers.py BUDGET [{' | '.join(PEERS)}]...\n")
        return 2
    budget = int(argv[0])
    for name in argv[1:]:
        o = run_python_optimizer(
            {"id": name, "kind": "python", **PEERS[name]}, scenario="train", seed=1,
            budget=budget,
        )
        print(json.dumps({"id": name, "budget": budget, "episodes": o.episodes,
                          "wall_s": round(o.wall_s, 1), "best_j": o.curve[-1][1],
                          "status": o.extra.get("status")}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
