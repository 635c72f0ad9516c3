#!/usr/bin/env python3
"""Tune the genetic fuzzy system with pycma's CMA-ES over gfsclik.evaluate_batch.

CMA-ES searches the normalized genome space [-1, 1]^62 (the gym action space, decoded by the
core's shared decoder: reals affinely, rule genes by five equal bins) with box bounds, starting
from the neutral genome (which gives plain CLIK's gains). Each generation's candidates are
scored in one call to ``gfsclik.evaluate_batch`` on the training scenario: J of eq. 15, the
episodes run in parallel in Rust with the interpreter released.

    python python_bindings/examples/pycma_gfs.py                  # ~3000 evaluations
    python python_bindings/examples/pycma_gfs.py --evals 600 --popsize 12 --seed 3 --out best.json

Prints the best J found beside plain CLIK's J on the same scenario, and both on the testing
scenario; ``--out`` writes the best genome as JSON (``gfsclik simulate --controller gfs
--genome best.json`` replays it).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

try:
    import cma
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit("this example needs pycma: pip install cma")

import gfsclik


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument(
        "--evals", type=int, default=3000,
        help="evaluation budget (episodes), rounded up to whole generations",
    )
    parser.add_argument("--seed", type=int, default=1, help="CMA-ES seed (positive)")
    parser.add_argument("--popsize", type=int, default=20, help="candidates per generation")
    parser.add_argument("--sigma", type=float, default=0.3, help="initial step size in [-1, 1] units")
    parser.add_argument("--scenario", default="train", help="scenario to minimise J on")
    parser.add_argument("--out", help="write the best genome here (JSON)")
    args = parser.parse_args(argv)
    if args.evals < 1 or args.popsize < 2 or args.seed < 1 or not args.sigma > 0:
        parser.error("need --evals >= 1, --popsize >= 2, --seed >= 1 and --sigma > 0")

    clik = gfsclik.simulate(args.scenario, "clik", trace=False)
    x0 = gfsclik.Genome.neutral().to_normalized()
    es = cma.CMAEvolutionStrategy(
        x0,
        args.sigma,
        {
            "bounds": [-1.0, 1.0],
            "popsize": args.popsize,
            "seed": args.seed,
            "maxfevals": args.evals,
            "verbose": -9,
        },
    )
    best_j, best_x = np.inf, x0
    evals, generation = 0, 0
    start = time.perf_counter()
    while not es.stop():
        candidates = es.ask()
        # The boundary handling keeps candidates in the box; clip away rounding at the edges
        # (the decoder refuses anything outside [-1, 1] rather than clamping it).
        x = np.clip(np.asarray(candidates, dtype=np.float64), -1.0, 1.0)
        j = gfsclik.evaluate_batch(x, args.scenario, normalized=True)
        # CMA-ES only ranks the values; log10 keeps its numeric diagnostics sane when a
        # candidate pays a 1e15 penalty. The ranking is by J either way.
        es.tell(candidates, list(np.log10(j)))
        evals += len(j)
        generation += 1
        i = int(np.argmin(j))
        if j[i] < best_j:
            best_j, best_x = float(j[i]), x[i].copy()
        if generation % 10 == 0:
            print(f"generation {generation:4d}  evaluations {evals:5d}  best J {best_j:.6g}", flush=True)
    elapsed = time.perf_counter() - start

    best = gfsclik.Genome.from_normalized(best_x)
    test_clik = gfsclik.simulate("test", "clik", trace=False)
    test_gfs = gfsclik.simulate("test", "gfs", genome=best, trace=False)
    print(f"\nCMA-ES (pycma {cma.__version__}), seed {args.seed}, popsize {args.popsize}: "
          f"{evals} evaluations in {elapsed:.1f} s")
    print(f"{'scenario':<10} {'controller':<12} {'J':>14} {'effort':>12} {'RMSE (m)':>10}")
    replay = gfsclik.simulate(args.scenario, "gfs", genome=best, trace=False)
    for scenario, name, r in (
        (args.scenario, "plain CLIK", clik),
        (args.scenario, "GFS (best)", replay),
        ("test", "plain CLIK", test_clik),
        ("test", "GFS (best)", test_gfs),
    ):
        print(f"{scenario:<10} {name:<12} {r.fitness:>14.6g} {r.effort:>12.6g} {r.rmse:>10.4g}")
    assert replay.fitness == best_j  # evaluate_batch and simulate agree exactly
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(best.to_json())
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
