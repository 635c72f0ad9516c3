#!/usr/bin/env python3
"""gfsclik.evaluate_batch against the Rust CLI doing the same work.

The work: a batch of N genomes drawn uniformly from the raw genome space (what the CLI's random
search draws), each scored by one full GFS-CLIK episode on the training scenario. The CLI side
is ``gfsclik train --optimizer random --budget N`` (one batch of N; its log's ``elapsed_s``
covers ask + the parallel evaluation + tell, the scenario being prepared before); the Python side
is one ``gfsclik.evaluate_batch`` call (which also prepares the scenario). Runs alternate so that
load from other processes hits both alike; medians are reported.

    python python_bindings/scripts/bench_evaluate_batch.py --cli target/release/gfsclik [--n 20] [--reps 15]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import gfsclik


def random_raw(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    specs = gfsclik.Genome.gene_specs()
    out = np.empty((n, len(specs)))
    for i, s in enumerate(specs):
        if s["kind"] == "real":
            out[:, i] = rng.uniform(s["lo"], s["hi"], n)
        else:
            out[:, i] = rng.integers(s["lo"], s["hi"] + 1, n)
    return out


def cli_once(cli: str, n: int, seed: int, tmp: str) -> tuple[float, float]:
    out_dir = os.path.join(tmp, f"run{seed}")
    start = time.perf_counter()
    proc = subprocess.run(
        [cli, "train", "--optimizer", "random", "--budget", str(n), "--seed", str(seed),
         "--no-progress", "--out", out_dir],
        capture_output=True, text=True,
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(proc.stderr)
    with open(os.path.join(out_dir, "log.jsonl"), encoding="utf-8") as f:
        lines = [json.loads(line) for line in f if line.strip()]
    return lines[-1]["elapsed_s"], wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--cli", required=True, help="the release gfsclik binary")
    parser.add_argument("--n", type=int, default=20, help="genomes per batch")
    parser.add_argument("--reps", type=int, default=15, help="alternating repetitions")
    args = parser.parse_args()
    py_times, cli_eval, cli_wall = [], [], []
    gfsclik.evaluate_batch(random_raw(args.n, 0))  # warm up (page in the module, start rayon)
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.reps):
            e, w = cli_once(args.cli, args.n, rep + 1, tmp)
            cli_eval.append(e)
            cli_wall.append(w)
            batch = random_raw(args.n, rep + 1)
            start = time.perf_counter()
            j = gfsclik.evaluate_batch(batch, "train")
            py_times.append(time.perf_counter() - start)
            assert np.isfinite(j).all()
    py, ce, cw = (statistics.median(v) for v in (py_times, cli_eval, cli_wall))
    threads = os.environ.get("RAYON_NUM_THREADS", f"default ({os.cpu_count()} cores)")
    print(f"{args.n} genomes x 1 train episode, {args.reps} alternating reps, rayon threads {threads}")
    print(f"  gfsclik.evaluate_batch          median {py * 1e3:8.1f} ms  (min {min(py_times) * 1e3:.1f})")
    print(f"  CLI train random (elapsed_s)    median {ce * 1e3:8.1f} ms  (min {min(cli_eval) * 1e3:.1f})")
    print(f"  CLI train random (process wall) median {cw * 1e3:8.1f} ms  (min {min(cli_wall) * 1e3:.1f})")
    print(f"  evaluate_batch / CLI elapsed_s = {py / ce:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
