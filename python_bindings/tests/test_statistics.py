"""The board's statistics recomputed independently from a small study's records: each run's
per-instance score against plain CLIK, the IQM, the stratified-bootstrap intervals (per entry and
over all tasks, stratified by task) and the probability of improvement with rliable, Kendall's
τ of the split-half stability with scipy (docs/STUDIES.md, *The statistics*)."""

import itertools
import json
import math
from typing import Dict, List, Optional

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics
from scipy import stats

from gfsclik.bench import run_study

STUDY = """
name = "stats"
out = "results"
seeds = 6
budget = 8
tasks = ["paths", "payload"]
reference = "ga"

[config]
tasks.paths = { train_count = 2, heldout_count = 15 }
tasks.payload = { train_count = 2, heldout_count = 15 }

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"
config = { population_size = 4 }

[[optimizers]]
id = "random"
kind = "plugin"
plugin = "random"
"""


@pytest.fixture(scope="module")
def board(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("stats")
    path = tmp / "study.toml"
    path.write_text(STUDY)
    run_study(path, progress=False)
    out = tmp / "results"
    records = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    b = json.loads((out / "leaderboard.json").read_text())
    b["_records"] = records
    return b


# rliable 1.2 hands arch its `random_state`, which arch 7 deprecates (the intervals are the same).
_RLIABLE_SEEDING = pytest.mark.filterwarnings("ignore:random_state is deprecated:FutureWarning")


def _score(sol: dict, clik: dict) -> dict:
    """A run's held-out score, written from the formulas of docs/STUDIES.md."""
    n = len(sol["effort"])
    sv = [c != "." for c in sol["limits"]]
    cv = [c != "." for c in clik["limits"]]
    clean = [i for i in range(n) if not sv[i] and not cv[i]]
    wins = sum(
        1
        for i in range(n)
        if (not sv[i] and cv[i]) or (i in clean and sol["effort"][i] < clik["effort"][i])
    )

    def geo(key: str) -> Optional[float]:
        if not clean:
            return None
        return math.exp(np.mean([math.log(sol[key][i] / clik[key][i]) for i in clean]))

    return {
        "violation_rate": sum(sv) / n,
        "violation_diff": sum(sv) / n - sum(cv) / n,
        "clean_count": len(clean),
        "clean_effort_ratio": geo("effort"),
        "clean_rmse_ratio": geo("rmse"),
        "win_rate": wins / n,
    }


def _rows(board: dict) -> Dict[str, dict]:
    return {f"{r['id']}@{r['scenario']}": r for r in board["rows"]}


def _efforts(row: dict) -> np.ndarray:
    return np.array(
        [s["score"]["clean_effort_ratio"] for s in row["seeds"] if s["score"]["clean_effort_ratio"] is not None]
    )


def test_each_run_is_scored_from_its_per_instance_results(board: dict) -> None:
    cliks = {b["scenario"]: b for b in board["plain_clik"]}
    seen = 0
    for rec in board["_records"]:
        clik = cliks[rec["scenario"]]
        assert rec["task_hash"] == clik["task_hash"]
        inst = rec["evaluation"]["instances"]["heldout"]
        assert len(inst["effort"]) == rec["evaluation"]["heldout"]["count"] == len(clik["heldout_instances"]["limits"])
        assert sum(c != "." for c in inst["limits"]) == rec["evaluation"]["heldout"]["violations"]
        want = _score(inst, clik["heldout_instances"])
        row = _rows(board)[f"{rec['optimizer']}@{rec['scenario']}"]
        got = next(s["score"] for s in row["seeds"] if s["seed"] == rec["seed"])
        for key, value in want.items():
            if value is None:
                assert got[key] is None, key
            else:
                assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
        seen += 1
    assert seen == 2 * 2 * 6


@_RLIABLE_SEEDING
def test_iqm_intervals_and_improvement_match_rliable(board: dict) -> None:
    rows = _rows(board)
    for row in board["rows"]:
        e = _efforts(row)
        assert len(e) >= 4, row["id"]
        # The IQM is rliable's, to rounding.
        assert row["clean_effort"]["value"] == pytest.approx(metrics.aggregate_iqm(e[:, None]), rel=1e-12)
        # The percentile interval of the bootstrap over runs: rliable's with many resamples,
        # within the Monte Carlo error of the board's 2000 (a few percent of the width).
        _, ci = rly.get_interval_estimates(
            {"x": e[:, None]},
            lambda s: np.array([metrics.aggregate_iqm(s)]),
            reps=20000,
            random_state=np.random.RandomState(0),
        )
        lo, hi = ci["x"][0][0], ci["x"][1][0]
        width = max(hi - lo, 1e-12)
        assert abs(row["clean_effort"]["lo"] - lo) <= 0.1 * width + 1e-12, (row["id"], row["clean_effort"], lo, hi)
        assert abs(row["clean_effort"]["hi"] - hi) <= 0.1 * width + 1e-12, (row["id"], row["clean_effort"], lo, hi)
        # Probability of improvement (lower is better): rliable's on the negated scores.
        clik = metrics.probability_of_improvement(-e[:, None], -np.ones((1, 1)))
        assert row["improvement_over_clik"]["value"] == pytest.approx(clik, rel=1e-12)
        if row["id"] != board["reference"]:
            ref = _efforts(rows[f"{board['reference']}@{row['scenario']}"])
            p = metrics.probability_of_improvement(-e[:, None], -ref[:, None])
            got = row["improvement_over_reference"]
            assert got["value"] == pytest.approx(p, rel=1e-12)
            assert got["lo"] <= got["value"] <= got["hi"]
        else:
            assert row["improvement_over_reference"] is None


@_RLIABLE_SEEDING
def test_the_all_task_aggregate_is_rliables_stratified_bootstrap(board: dict) -> None:
    for agg in board["aggregate"]:
        mine = [r for r in board["rows"] if r["id"] == agg["id"]]
        cols = [_efforts(r) for r in mine]
        n = min(len(c) for c in cols)
        assert all(len(c) == n for c in cols), "every run has a clean instance here"
        matrix = np.stack(cols, axis=1)  # runs × tasks
        assert agg["clean_effort"]["value"] == pytest.approx(metrics.aggregate_iqm(matrix), rel=1e-12)
        _, ci = rly.get_interval_estimates(
            {"x": matrix},
            lambda s: np.array([metrics.aggregate_iqm(s)]),
            reps=20000,
            random_state=np.random.RandomState(1),
        )
        lo, hi = ci["x"][0][0], ci["x"][1][0]
        width = max(hi - lo, 1e-12)
        assert abs(agg["clean_effort"]["lo"] - lo) <= 0.1 * width + 1e-12, (agg, lo, hi)
        assert abs(agg["clean_effort"]["hi"] - hi) <= 0.1 * width + 1e-12, (agg, lo, hi)


def test_the_split_half_tau_is_scipys(board: dict) -> None:
    rows = _rows(board)
    for ranking in board["rankings"]:
        ids = [p["id"] for p in ranking["placed"]]
        assert "plain CLIK" in ids
        ranked = [i for i in ids if i != "plain CLIK"]
        order = ["plain CLIK"] + [r["id"] for r in board["rows"] if r["id"] in ranked and r["scenario"] == ranking["scenario"]]
        n = len(board["seeds"])
        taus: List[float] = []
        def keys(half: List[int], order: List[str] = order, target: str = ranking["scenario"]) -> List[tuple]:
            out = []
            for entry in order:
                if entry == "plain CLIK":
                    out.append((0.0, 1.0))
                    continue
                seeds = [rows[f"{entry}@{target}"]["seeds"][k]["score"] for k in half]
                e = [s["clean_effort_ratio"] for s in seeds if s["clean_effort_ratio"] is not None]
                out.append((float(np.mean([s["violation_diff"] for s in seeds])), float(stats.trim_mean(e, 0.25))))
            return out

        for first in itertools.combinations(range(n), n // 2):
            if n % 2 == 0 and 0 not in first:
                continue
            a = keys(list(first))
            b = keys([k for k in range(n) if k not in first])
            rank = lambda ks: stats.rankdata([sorted(ks).index(k) + 0.5 * (sorted(ks).count(k) - 1) for k in ks])  # noqa: E731
            t = stats.kendalltau(rank(a), rank(b)).statistic
            if not math.isnan(t):
                taus.append(t)
        st = ranking["stability"]
        assert st["splits"] == math.comb(n, n // 2) // (2 if n % 2 == 0 else 1)
        assert st["tau"] == pytest.approx(float(np.mean(taus)), rel=1e-9, abs=1e-12)
        # Shared ranks are ranges within the entries ranked, listed by range.
        for p in ranking["placed"]:
            assert 1 <= p["best"] <= p["worst"] <= len(ids)
        ranges = [(p["best"], p["worst"]) for p in ranking["placed"]]
        assert ranges == sorted(ranges)
