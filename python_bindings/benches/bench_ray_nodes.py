#!/usr/bin/env python3
"""Wall time of a study on a local Ray cluster of 1 node, then of 2 nodes (one CPU each), in
one run (the figures of docs/PERFORMANCE.md, "A study on Ray: 1 vs 2 nodes").

The cluster is the tests' (``python_bindings/tests/ray_cluster.py``: ``ray start`` on
127.0.0.1, token authentication, stopped by pid at the end). The study runs first on the head
alone, then again, into a fresh output directory, after a second node has joined; each time
``python -m gfsclik.bench --backend ray`` is timed as a whole process (Ray's connection and
the board included), and the two record sets are compared (they must be identical).

Run: ``PYTHONPATH=python_bindings/python .venv/bin/python python_bindings/benches/bench_ray_nodes.py
--config studies/ci.toml --out target/bench-ray`` (writes ``<out>/ray_nodes.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from ray_cluster import LocalCluster  # noqa: E402


def _timed(cluster: LocalCluster, config: str, out: Path) -> float:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    proc = cluster.bench("--config", config, "--out", str(out), "--no-progress", "--no-policies")
    stdout, stderr = proc.communicate()
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"the study failed on Ray:\n{stderr[-3000:]}")
    return wall


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="studies/ci.toml", help="the study file")
    p.add_argument("--out", default="target/bench-ray", help="where the outputs go")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from gfsclik.bench import compare_studies

    cluster = LocalCluster()
    try:
        cluster.start_head(num_cpus=1)
        one = _timed(cluster, args.config, out / "one-node")
        cluster.add_node("2", num_cpus=1)
        two = _timed(cluster, args.config, out / "two-nodes")
    finally:
        cluster.stop()
    same = compare_studies(args.config, out / "two-nodes", out / "one-node")
    runs = sum(1 for _ in (out / "one-node" / "runs.jsonl").open())
    result = {
        "config": args.config,
        "runs": runs,
        "one_node_s": round(one, 1),
        "two_nodes_s": round(two, 1),
        "speedup": round(one / two, 2),
        "identical": same.strip(),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "load_avg_1min_at_end": round(os.getloadavg()[0], 2)},
    }
    (out / "ray_nodes.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
