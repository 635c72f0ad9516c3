#!/usr/bin/env python3
"""Reference evaluation counts of pycma on the problems of gfsclik-cmaes's quality test.

Problem (identical to tests/quality.rs): box [-5, 5]^10, searched in the normalized space
y in [0, 1]^10 with x = 10 y - 5; start at the centre (y0 = 0.5, i.e. x0 = 0), sigma0 = 0.3 of
the range (3 in x units); target f < 1e-8.

- sphere:     f(x) = sum((x_i - 1)^2)           (shifted so the start is not the optimum)
- rosenbrock: f(x) = sum(100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2)

Each configuration runs 20 seeds without restarts; a run succeeds when the best f drops below
1e-8 within 100 000 evaluations. Evaluations are counted in whole generations, as our test
counts them. Usage:

    python3 -m venv /tmp/pycma-venv && /tmp/pycma-venv/bin/pip install cma numpy
    /tmp/pycma-venv/bin/python optimizers/cmaes/scripts/pycma_reference.py
"""

import statistics
import warnings

import cma
import numpy as np

N = 10
SEEDS = range(1, 21)
TARGET = 1e-8
MAX_EVALS = 100_000


def to_x(y):
    return 10.0 * np.asarray(y) - 5.0


def sphere(y):
    x = to_x(y)
    return float(np.sum((x - 1.0) ** 2))


def rosenbrock(y):
    x = to_x(y)
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


VARIANTS = {
    # pycma as shipped: active CMA (negative weights), BoundTransform on [0, 1].
    "pycma default (active, bounds [0,1])": {"bounds": [0, 1]},
    # Closest to ours: positive weights only, same bounds.
    "pycma CMA_active=False (bounds [0,1])": {"bounds": [0, 1], "CMA_active": False},
    # No bounds at all (the box is far from both optima).
    "pycma CMA_active=False, unbounded": {"CMA_active": False},
}


def run(fun, opts, seed):
    o = {
        "seed": seed,
        "ftarget": TARGET,
        "maxfevals": MAX_EVALS,
        "verbose": -9,
        # Only the target and the budget should stop a run.
        "tolfun": 0,
        "tolfunhist": 0,
        "tolx": 0,
        "tolflatfitness": 10**9,
    }
    o.update(opts)
    es = cma.CMAEvolutionStrategy(N * [0.5], 0.3, o)
    while not es.stop():
        xs = es.ask()
        es.tell(xs, [fun(x) for x in xs])
        if es.result.fbest < TARGET:
            return es.countevals, True
    return es.countevals, es.result.fbest < TARGET


def main():
    warnings.simplefilter("ignore")
    print(f"pycma {cma.__version__}, n = {N}, seeds {SEEDS.start}..{SEEDS.stop - 1}, target {TARGET:g}")
    for name, fun in (("sphere", sphere), ("rosenbrock", rosenbrock)):
        for variant, opts in VARIANTS.items():
            results = [run(fun, opts, s) for s in SEEDS]
            ok = [e for e, success in results if success]
            med = statistics.median(ok) if ok else float("nan")
            print(
                f"{name:<10} {variant:<40} success {len(ok):>2}/{len(results)}  "
                f"median evals {med:>7.0f}  min {min(ok) if ok else 0:>6}  max {max(ok) if ok else 0:>6}"
            )


if __name__ == "__main__":
    main()
