"""The study runner from Python: `python -m gfsclik.bench` and `gfsclik.bench.run_study` run
every kind of entry into one record file, resume, agree with `gfsclik bench` on plugin runs,
stop cleanly on Ctrl-C, and check their leaderboard; the rank-sum test matches scipy."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time
from typing import Any, List

import numpy as np
import pytest
import scipy.stats

import gfsclik
from gfsclik._core import StudyCore, rank_sum
from gfsclik.bench import (
    StudyInterrupted,
    StudyRunsFailed,
    _executors,
    check_study,
    compare_studies,
    run_study,
)

import c_plugins

STUDY = """
name = "pytiny"
out = "results"
seeds = 2
budget = {budget}
monte_carlo = 3

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"
config = {{ population_size = 6 }}

[[optimizers]]
id = "pycma"
kind = "python"
factory = "gfsclik.bench.optimizers:PyCma"
config = {{ popsize = 6 }}

[[optimizers]]
id = "local"
kind = "python"
factory = "test_bench:LocalSearch"
config = {{ step = 0.2 }}

[[optimizers]]
id = "ppo-genome"
kind = "sb3"
algorithm = "PPO"
env = "GfsClik-v0"
hyperparameters = {{ n_steps = 8, batch_size = 8, n_epochs = 1 }}

[[optimizers]]
id = "ppo-schedule"
kind = "sb3"
algorithm = "PPO"
env = "GfsClikSchedule-v0"
decision_interval_ms = 500
hyperparameters = {{ n_steps = 32, batch_size = 16, n_epochs = 1 }}
"""


class LocalSearch:
    """The worked example of docs/STUDIES.md: a (1+4) local search over the raw genome, as a
    Python ask/tell optimizer."""

    def __init__(self, lower: Any, upper: Any, integer: Any, seed: int, config: dict) -> None:
        unknown = set(config) - {"step"}
        if unknown:
            raise gfsclik.ConfigError(f"unknown LocalSearch settings: {sorted(unknown)}")
        self.lower, self.upper, self.integer = lower, upper, integer
        self.step = float(config.get("step", 0.1))
        self.rng = np.random.default_rng(seed)
        self.best = gfsclik.Genome.neutral().to_vector()
        self.best_j = np.inf
        self.batch = None

    def ask(self) -> Any:
        span = self.upper - self.lower
        x = self.best + self.step * span * self.rng.standard_normal((4, self.best.size))
        x = np.clip(x, self.lower, self.upper)
        x[:, self.integer] = np.round(x[:, self.integer])
        self.batch = x
        return x

    def tell(self, fitness: Any) -> None:
        i = int(np.argmin(fitness))
        if fitness[i] < self.best_j:
            self.best_j, self.best = float(fitness[i]), self.batch[i].copy()


class Interrupting(LocalSearch):
    """Raises KeyboardInterrupt at its third batch, as a Ctrl-C would."""

    def ask(self) -> Any:
        self.asked = getattr(self, "asked", 0) + 1
        if self.asked == 3:
            raise KeyboardInterrupt
        return super().ask()


class Failing(LocalSearch):
    """Raises an error of its own at its second batch (a run's failure, not a bad entry)."""

    def ask(self) -> Any:
        self.asked = getattr(self, "asked", 0) + 1
        if self.asked == 2:
            raise RuntimeError("the optimizer broke at batch 2")
        return super().ask()


def _study(tmp_path: pathlib.Path, budget: int = 12, extra: str = "") -> pathlib.Path:
    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(budget=budget) + extra)
    return path


def _records(out: pathlib.Path) -> List[dict]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


@pytest.fixture(autouse=True)
def _importable_tests(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(pathlib.Path(__file__).parent))


def test_every_kind_runs_into_one_board_and_resumes(tmp_path: pathlib.Path) -> None:
    path = _study(tmp_path)
    board = run_study(path, progress=False)
    out = tmp_path / "results"
    recs = _records(out)
    assert len(recs) == 10
    assert {r["optimizer"] for r in recs} == {"ga", "pycma", "local", "ppo-genome", "ppo-schedule"}
    for r in recs:
        assert r["episodes"] <= 12 and r["budget"] == 12
        assert r["env_version"] == gfsclik.ENV_VERSION
        assert r["fitness_version"] == gfsclik.FITNESS_VERSION
        assert r["evaluation"]["monte_carlo"]["count"] == 3
        if r["optimizer"] == "ppo-schedule":
            assert r["solution"]["kind"] == "policy"
            assert r["solution"]["path"].startswith("policies/")
            assert (out / r["solution"]["path"]).exists()
        else:
            raw = np.array(r["solution"]["genome_raw"])
            # The recorded training J is that genome's J, exactly.
            j = gfsclik.evaluate_batch(raw[None, :], "train")[0]
            assert j == r["evaluation"]["train"]["fitness"]
            if r["kind"] == "sb3":
                # An agent's genome is its best episode's; its curve scores its policy.
                assert j == r["extra"]["best_training_fitness"]
            else:
                assert j == r["curve"][-1][1]
    assert [row["runs"] for row in board["rows"]] == [2] * 5
    assert board["config_hash"] == StudyCore(str(path)).config_hash
    assert "LEADERBOARD.md" in {p.name for p in out.iterdir()}
    # Resuming runs nothing and leaves the records byte for byte.
    before = (out / "runs.jsonl").read_bytes()
    run_study(path, progress=False)
    assert (out / "runs.jsonl").read_bytes() == before
    assert "is current" in check_study(path)


def test_python_runs_are_deterministic_and_equal_the_cli_on_plugins(
    tmp_path: pathlib.Path, cli: pathlib.Path
) -> None:
    path = _study(tmp_path)
    only = ["ga", "local", "ppo-genome"]
    run_study(path, out=tmp_path / "a", only=only, progress=False)
    run_study(path, out=tmp_path / "b", only=only, progress=False)
    assert "identical: 6 records" in compare_studies(path, tmp_path / "b", tmp_path / "a")
    # `gfsclik bench` (Rust) makes the same plugin records as the Python runner.
    subprocess.run(
        [str(cli), "bench", "--config", str(path), "--out", str(tmp_path / "c"),
         "--only", "ga", "--no-progress"],
        check=True, capture_output=True,
    )
    run_study(path, out=tmp_path / "d", only=["ga"], progress=False)
    assert "identical: 2 records" in compare_studies(path, tmp_path / "c", tmp_path / "d")


def test_killed_ten_times_at_seeded_random_points_a_study_resumes_to_the_same_records(
    tmp_path: pathlib.Path,
) -> None:
    # `python -m gfsclik.bench --jobs 2` (plugin runs here, the others in worker processes)
    # killed with SIGKILL, with its workers (its process group), at ten points drawn from a
    # fixed seed over the time an uninterrupted run took to the records still missing, each on
    # the folder the last one left; then
    # a resume: every line whole after every kill, and the records those of the uninterrupted
    # run (timing aside).
    import os
    import signal
    import time

    path = _study(tmp_path, budget=48)
    args = [sys.executable, "-m", "gfsclik.bench", "--config", str(path), "--no-progress",
            "--jobs", "2", "--only", "ga", "--only", "local"]
    here = str(pathlib.Path(__file__).parent)  # `local`'s factory is this module's
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))}

    def strip(out: pathlib.Path) -> dict:
        recs = _records(out) if (out / "runs.jsonl").exists() else []
        return {r["run_key"]: {k: v for k, v in r.items() if k != "timing"} for r in recs}

    # The uninterrupted run, and when its last record appeared (the board is drawn after).
    start = time.perf_counter()
    whole = subprocess.Popen([*args, "--out", "whole"], cwd=tmp_path, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = None
    while len(strip(tmp_path / "whole")) < 4 and time.perf_counter() - start < 300:
        if first is None and strip(tmp_path / "whole"):
            first = time.perf_counter() - start
        time.sleep(0.005)
    length = time.perf_counter() - start
    first = length if first is None else first
    _, err = whole.communicate()
    assert whole.returncode == 0, err
    expected = strip(tmp_path / "whole")
    assert len(expected) == 4
    rng = np.random.default_rng(2026)
    kept = []
    for u in rng.uniform(0.0, 1.0, size=10):
        child = subprocess.Popen([*args, "--out", "killed"], cwd=tmp_path, env=env,
                                 start_new_session=True, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        # Up to the time the runs still missing took (start-up included).
        left = 4 - len(strip(tmp_path / "killed"))
        time.sleep(u * (first + (length - first) * left / 4))
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
        now = strip(tmp_path / "killed")
        assert all(expected[k] == r for k, r in now.items())
        kept.append(len(now))
    resumed = subprocess.run([*args, "--out", "killed"], cwd=tmp_path, env=env,
                             capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert strip(tmp_path / "killed") == expected, kept
    print(f"uninterrupted: {first:.1f} s to the first record, {length:.1f} s to the last; "
          f"records kept after each kill: {kept}")


def test_zero_shot_completes_the_records_of_every_genome_runner(tmp_path: pathlib.Path) -> None:
    # A study made without `zero_shot`, then given it: the Python runner completes the records
    # of every genome run (plugin, python and sb3 genome-env entries) in place and trains
    # nothing; a policy gets no zero-shot score; the result equals a fresh run's.
    tiny = "\n[config.tasks.conveyor]\ntrain_count = 2\nheldout_count = 2\n"
    path = _study(tmp_path, extra=tiny)
    only = ["ga", "local", "ppo-genome", "ppo-schedule"]
    run_study(path, only=only, progress=False)
    out = tmp_path / "results"
    before = _records(out)
    assert all("zero_shot" not in r["evaluation"] for r in before)
    text = path.read_text().replace("monte_carlo = 3", 'monte_carlo = 3\nzero_shot = "conveyor"')
    path.write_text(text)
    run_study(path, only=only, progress=False)
    after = _records(out)
    assert [r["run_key"] for r in after] == [r["run_key"] for r in before]
    for r in after:
        z = r["evaluation"].get("zero_shot")
        if r["solution"]["kind"] == "policy":
            assert z is None
        else:
            assert z["task"] == "conveyor" and z["split"] == "heldout" and z["count"] == 2
    fresh = tmp_path / "fresh"
    run_study(path, out=fresh, only=["ga", "local"], progress=False)
    strip = lambda r: {k: v for k, v in r.items() if k != "timing"}  # noqa: E731
    by_key = {r["run_key"]: strip(r) for r in after}
    for r in _records(fresh):
        assert strip(r) == by_key[r["run_key"]]


def test_ctrl_c_keeps_finished_runs_and_resumes(tmp_path: pathlib.Path) -> None:
    extra = '\n[[optimizers]]\nid = "flaky"\nkind = "python"\nfactory = "test_bench:Interrupting"\n'
    path = _study(tmp_path, extra=extra)
    with pytest.raises(StudyInterrupted) as info:
        run_study(path, only=["ga", "flaky"], progress=False)
    out = tmp_path / "results"
    assert {r["optimizer"] for r in _records(out)} == {"ga"}
    assert info.value.board["rows"][0]["runs"] == 2
    assert "resume" in str(info.value)
    (tmp_path / "results" / "LEADERBOARD.md").read_text()  # the board was written


# A `paths` held-out set of 10 000 instances: ~20 000 episodes to build and score it, tens of
# seconds (what a Ctrl-C must not wait for).
LONG_EVALUATION = """
name = "long"
out = "results"
seeds = 1
budget = 4
tasks = ["paths"]

[config]
tasks.paths = { train_count = 2, heldout_count = 10000 }

[[optimizers]]
id = "local"
kind = "python"
factory = "test_bench:LocalSearch"
"""


def _ctrl_c_after(seconds: float) -> threading.Timer:
    return threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))


@pytest.mark.parametrize("call", ["execute_run", "report"])
def test_ctrl_c_stops_a_long_study_core_call_within_about_an_episode(
    tmp_path: pathlib.Path, call: str
) -> None:
    path = tmp_path / "long.toml"
    path.write_text(LONG_EVALUATION)
    core = StudyCore(str(path))
    (run,) = core.plan()
    timer = _ctrl_c_after(0.5)
    output = {
        "episodes": 1, "stop_reason": "budget_exhausted", "curve": [[1, 1.0]], "wall_s": 0.0,
        "solution": {"kind": "genome", "genome_raw": gfsclik.Genome.neutral().to_vector().tolist()},
    }

    def train(entry: Any, planned: Any) -> str:
        # Trained at once: the Ctrl-C comes while Rust builds the sets and scores the genome.
        timer.start()
        return json.dumps(output)

    started = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            if call == "execute_run":
                core.execute_run(run["run_key"], train)
            else:
                timer.start()
                core.report()
        waited = time.perf_counter() - started - 0.5
    finally:
        timer.cancel()
    assert waited < 5.0, f"{call} took {waited:.1f} s to see Ctrl-C"
    # Nothing was written: no board, no record.
    assert not (tmp_path / "results" / "leaderboard.json").exists()
    assert not (tmp_path / "results" / "runs.jsonl").exists()


def test_ctrl_c_in_the_log_of_the_study_loop_stops_it_before_the_next_run(
    tmp_path: pathlib.Path,
) -> None:
    path = _study(tmp_path)
    core = StudyCore(str(path))
    entries = {e["id"]: e for e in core.entries()}
    settings = {
        "budget": core.budget, "config": json.loads(core.config_json), "save_policies": False,
        "test_scenario": core.test_scenario, "monte_carlo_count": core.monte_carlo,
    }
    started: List[str] = []

    def executor(runs: List[dict]) -> Any:
        for p in runs:
            started.append(p["run_key"])
            yield _executors.execute(core, entries[p["optimizer"]], p, settings, False)

    def log(line: str) -> None:
        raise KeyboardInterrupt  # a Ctrl-C while the line of the first finished run is shown

    result = core.run(executor, ["ga"], log)
    # The first run is recorded whole; the second never starts.
    assert result == {"ran": 1, "interrupted": True, "failed": []}
    assert len(started) == 1 and len(_records(tmp_path / "results")) == 1


def test_a_changed_study_makes_the_board_stale(tmp_path: pathlib.Path) -> None:
    path = _study(tmp_path)
    run_study(path, only=["ga"], progress=False)
    with pytest.raises(gfsclik.StudyError, match="incomplete rows"):
        check_study(path)
    path.write_text(path.read_text().replace("budget = 12", "budget = 13"))
    with pytest.raises(gfsclik.StudyError, match="config hash"):
        check_study(path)


def test_report_only_without_records_is_an_error_that_writes_nothing(
    tmp_path: pathlib.Path,
) -> None:
    path = _study(tmp_path)
    out = tmp_path / "results"
    missing = r"results/runs.jsonl` is missing: .* run the study first \(the same command without --report-only\)"
    with pytest.raises(gfsclik.StudyError, match=missing):
        run_study(path, report_only=True, progress=False)
    assert not out.exists()  # not even the output directory or its lock
    # A board without records beside it is left as it was; the command line says the same.
    out.mkdir()
    (out / "leaderboard.json").write_text("an older board")
    res = subprocess.run(
        [sys.executable, "-m", "gfsclik.bench", "--config", str(path), "--report-only"],
        capture_output=True, text=True,
    )
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert "runs.jsonl` is missing" in res.stderr and res.stdout == "", res
    assert sorted(p.name for p in out.iterdir()) == ["leaderboard.json"]
    assert (out / "leaderboard.json").read_text() == "an older board"


def test_the_command_line(tmp_path: pathlib.Path) -> None:
    run = lambda *a: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "gfsclik.bench", *a], capture_output=True, text=True, cwd=tmp_path
    )
    help_ = run("--help")
    assert help_.returncode == 0
    for needle in ["[[optimizers]]", "closed-loop episodes", "runs.jsonl", "decision_interval_ms",
                   "factory", "resumes"]:
        assert needle in help_.stdout, needle
    # The schema in the help is the study crate's one example, line for line (argparse's raw
    # formatter keeps it), so it names every key the parser accepts (a Rust test checks that).
    for line in gfsclik._core.STUDY_FILE_EXAMPLE.splitlines():
        assert f"  {line}" in help_.stdout, line
    path = _study(tmp_path)
    done = run("--config", str(path), "--only", "ga", "--no-progress")
    assert done.returncode == 0, done.stderr
    assert "plain CLIK" in done.stdout and "ga" in done.stdout
    assert "done:" not in done.stderr
    # stderr is a pipe here, as when a study's output goes to a log: no bars, but a line per
    # finished run with the count and an ETA.
    logged = run("--config", str(path), "--only", "ga", "--out", "logged")
    assert logged.returncode == 0, logged.stderr
    lines = [line for line in logged.stderr.splitlines() if "] done: ga on " in line]
    assert len(lines) == 2 and lines[0].startswith("[1/2] done: ga on ") and "ETA" in lines[0]
    assert lines[1].startswith("[2/2]") and lines[1].endswith("ETA 0 ms)"), lines
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.format(budget=0))
    res = run("--config", str(bad))
    assert res.returncode == 1
    assert "budget" in res.stderr and "Traceback" not in res.stderr
    res = run("--config", str(path), "--only", "nope")
    assert res.returncode == 1 and "nope" in res.stderr


def test_bad_python_entries_fail_with_a_clear_error(tmp_path: pathlib.Path) -> None:
    extra = '\n[[optimizers]]\nid = "ghost"\nkind = "python"\nfactory = "no_such_module:Thing"\n'
    path = _study(tmp_path, extra=extra)
    with pytest.raises(gfsclik.ConfigError, match="no_such_module"):
        run_study(path, only=["ghost"], progress=False)
    extra = '\n[[optimizers]]\nid = "bad"\nkind = "python"\nfactory = "test_bench:LocalSearch"\nconfig = { stpe = 1 }\n'
    path = _study(tmp_path, extra=extra)
    with pytest.raises(gfsclik.ConfigError, match="stpe"):
        run_study(path, only=["bad"], progress=False)


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_run_is_recorded_and_the_study_goes_on(tmp_path: pathlib.Path, jobs: int) -> None:
    # The same loop as `gfsclik bench`: the failing runs become failure lines (retried on
    # resume), the others are recorded, the board is written, and StudyRunsFailed names them.
    extra = '\n[[optimizers]]\nid = "broken"\nkind = "python"\nfactory = "test_bench:Failing"\n'
    path = _study(tmp_path, extra=extra)
    out = tmp_path / "out"
    with pytest.raises(StudyRunsFailed, match=r"2 run\(s\) failed") as e:
        run_study(path, out=out, only=["ga", "broken"], progress=False, jobs=jobs)
    assert "the optimizer broke at batch 2" in str(e.value)
    assert sorted(f[0]["optimizer"] for f in e.value.failed) == ["broken", "broken"]
    lines = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    failures = [x for x in lines if x["schema"].startswith("gfsclik.study.failed/")]
    records = [x for x in lines if not x["schema"].startswith("gfsclik.study.failed/")]
    assert sorted(r["optimizer"] for r in records) == ["ga", "ga"]
    assert sorted(f["optimizer"] for f in failures) == ["broken", "broken"]
    assert "the optimizer broke at batch 2" in failures[0]["error"]
    assert (out / "leaderboard.json").is_file()
    plan = StudyCore(str(path), str(out)).plan()
    pending = [p["optimizer"] for p in plan if not p["done"] and p["optimizer"] in ("ga", "broken")]
    assert pending == ["broken", "broken"]


ISOLATION = """
name = "isolation"
out = "results"
seeds = 1
budget = 20
monte_carlo = 2

[[optimizers]]
id = "ga"
config = { population_size = 10 }

[[optimizers]]
id = "hang"
plugin = "lib/libhang_c.so"

[[optimizers]]
id = "good"
plugin = "lib/libgood_c.so"

[[optimizers]]
id = "abort"
plugin = "lib/libabort_c.so"

[[optimizers]]
id = "local"
kind = "python"
factory = "test_bench:LocalSearch"
"""


def _isolation_study(tmp_path: pathlib.Path) -> pathlib.Path:
    """ISOLATION with its three C plugin libraries: a good one, one whose first `ask` never
    returns, one whose first `ask` aborts."""
    lib = tmp_path / "lib"
    lib.mkdir()
    for stem, define in [("good_c", None), ("hang_c", "-DHANG_IN_ASK"),
                         ("abort_c", "-DABORT_IN_ASK")]:
        defines = [f'-DPLUGIN_NAME="{stem}"'] + ([define] if define else [])
        c_plugins.build("random_c", lib, stem=stem, defines=defines)
    path = tmp_path / "study.toml"
    path.write_text(ISOLATION)
    return path


def _bench(tmp_path: pathlib.Path, *args: str, **popen: Any) -> Any:
    """`python -m gfsclik.bench ARGS` in tmp_path, with this directory importable (`local`'s
    factory is this module's): a running process when `popen` is given, else its result."""
    import os

    here = str(pathlib.Path(__file__).parent)
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")]))}
    cmd = [sys.executable, "-m", "gfsclik.bench", *args]
    if popen:
        return subprocess.Popen(cmd, cwd=tmp_path, env=env, text=True, **popen)
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)


def test_a_plugin_library_that_aborts_or_hangs_costs_only_its_run(tmp_path: pathlib.Path) -> None:
    # As in `gfsclik bench`: each run of a plugin library executes in a process of its own, so
    # an abort kills that process only and a hang is ended at the per-run time limit; both are
    # failure lines in the CLI's words, the other runs are recorded (the same records whatever
    # --jobs), the board is written, the exit status is non-zero.
    import time

    path = _isolation_study(tmp_path)
    strip = lambda r: {k: v for k, v in r.items() if k != "timing"}  # noqa: E731
    outs = {}
    for jobs in ("1", "2"):
        started = time.perf_counter()
        res = _bench(tmp_path, "--config", str(path), "--no-progress", "--jobs", jobs,
                     "--run-timeout", "5", "--out", f"jobs{jobs}")
        took = time.perf_counter() - started
        assert res.returncode == 1, res.stderr
        assert took < 120, took
        assert "2 run(s) failed" in res.stderr and "Traceback" not in res.stderr, res.stderr
        out = tmp_path / f"jobs{jobs}"
        lines = _records(out)
        records = [strip(x) for x in lines if not x["schema"].startswith("gfsclik.study.failed/")]
        failures = {x["optimizer"]: x for x in lines if x["schema"] == "gfsclik.study.failed/1"}
        assert sorted(r["optimizer"] for r in records) == ["ga", "good", "local"]
        assert sorted(failures) == ["abort", "hang"]
        assert failures["hang"]["error"] == (
            "the run exceeded the per-run time limit of 5 s (--run-timeout; docs/LIMITS.md): "
            "its process was ended"
        )
        assert failures["abort"]["error"] == "the run's process was killed by signal 6 (SIGABRT)"
        assert all(f["seed"] == 1 and f["task"] == "paper" for f in failures.values())
        board = json.loads((out / "leaderboard.json").read_text())
        rows = {r["id"]: r for r in board["rows"]}
        assert rows["good"]["runs"] == 1 and "failed" not in rows["good"]
        assert rows["abort"]["runs"] == 0 and rows["abort"]["failed"][0]["seed"] == 1
        assert "**Failed runs** (2" in (out / "LEADERBOARD.md").read_text()
        outs[jobs] = sorted(records, key=lambda r: r["run_key"])
    assert outs["1"] == outs["2"]


def test_ctrl_c_during_an_isolated_run_ends_it_unrecorded(tmp_path: pathlib.Path) -> None:
    # SIGINT to the study process alone (not its group) while a plugin library's run hangs in
    # its own process: the study stops promptly (status 130, the board written), that process
    # is killed, the hanging run is not recorded, and no process of the study is left. A study
    # process killed outright (SIGKILL) takes the run's process along too.
    import os
    import signal
    import time

    path = _isolation_study(tmp_path)

    def kill(group: int) -> None:
        try:
            os.killpg(group, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def hanging(out: str) -> "subprocess.Popen[str]":
        """The study of `ga` then `hang`, once `ga` is recorded and `hang` is in its `ask`."""
        child = _bench(tmp_path, "--config", str(path), "--no-progress", "--only", "ga",
                       "--only", "hang", "--out", out, start_new_session=True,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            deadline = time.perf_counter() + 120
            while not ((tmp_path / out / "runs.jsonl").exists() and _records(tmp_path / out)):
                assert time.perf_counter() < deadline and child.poll() is None
                time.sleep(0.05)
            time.sleep(3)
            assert child.poll() is None
        except BaseException:
            kill(child.pid)
            raise
        return child

    def gone(group: int) -> None:
        deadline = time.perf_counter() + 10
        while True:
            try:
                os.killpg(group, 0)
            except ProcessLookupError:
                return
            assert time.perf_counter() < deadline, "a process of the study is left"
            time.sleep(0.1)

    child = hanging("out")
    try:
        stopped = time.perf_counter()
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=30)
        assert time.perf_counter() - stopped < 10
        assert child.returncode == 130, err
        assert "interrupted" in err and "Traceback" not in err, err
        assert [r["optimizer"] for r in _records(tmp_path / "out")] == ["ga"]
        assert (tmp_path / "out" / "leaderboard.json").is_file()
        gone(child.pid)
    finally:
        kill(child.pid)
    child = hanging("killed")
    try:
        child.kill()
        child.communicate(timeout=30)
        gone(child.pid)
    finally:
        kill(child.pid)


def test_a_bad_run_timeout_is_named_with_its_range(tmp_path: pathlib.Path) -> None:
    path = _study(tmp_path)
    for bad, shown in [("0", "= 0"), ("abc", "= 'abc'"), ("2592001", "= 2592001"),
                       ("-5", "= -5")]:
        res = _bench(tmp_path, "--config", str(path), "--run-timeout", bad)
        assert res.returncode == 2, res.stderr
        assert f"`--run-timeout` {shown}" in res.stderr, res.stderr
        assert "expected an integer in 1..=2592000" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "results").exists()  # refused before anything ran
    with pytest.raises(gfsclik.StudyError, match=r"`run_timeout` = 0: expected an integer in 1\.\.="):
        run_study(path, run_timeout=0, progress=False)
    # The bounds are the CLI's (`gfsclik_study::limits`), shown in the help.
    assert (gfsclik._core.DEFAULT_RUN_TIMEOUT_S, gfsclik._core.MAX_RUN_TIMEOUT_S) == (
        4 * 3600, 30 * 24 * 3600)
    assert "default 14400" in _bench(tmp_path, "--help").stdout


@pytest.mark.parametrize("seed", range(6))
def test_rank_sum_matches_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=int(rng.integers(2, 12)))
    y = rng.normal(0.5, size=int(rng.integers(2, 12)))
    ours = rank_sum(list(x), list(y))
    assert ours["method"] == "exact"
    ref = scipy.stats.mannwhitneyu(x, y, alternative="two-sided", method="exact")
    assert ours["u"] == pytest.approx(ref.statistic, abs=1e-12)
    assert ours["p_value"] == pytest.approx(ref.pvalue, rel=1e-12)
    # With ties: the normal approximation with tie and continuity corrections.
    xt, yt = np.round(x, 0), np.round(y, 0)
    ours = rank_sum(list(xt), list(yt))
    assert ours["method"] == "asymptotic"
    ref = scipy.stats.mannwhitneyu(xt, yt, alternative="two-sided", method="asymptotic")
    assert ours["u"] == pytest.approx(ref.statistic, abs=1e-12)
    assert ours["p_value"] == pytest.approx(ref.pvalue, rel=1e-6, abs=1e-12)


def test_rank_sum_rejects_bad_samples() -> None:
    with pytest.raises(gfsclik.StudyError, match="non-empty"):
        rank_sum([], [1.0])
    with pytest.raises(gfsclik.StudyError, match="finite"):
        rank_sum([float("nan")], [1.0])


def test_parallel_jobs_give_the_same_records(tmp_path: pathlib.Path) -> None:
    path = _study(tmp_path)
    only = ["ga", "pycma", "ppo-genome"]
    run_study(path, out=tmp_path / "serial", only=only, progress=False)
    run_study(path, out=tmp_path / "jobs", only=only, progress=False, jobs=2)
    assert "identical: 6 records" in compare_studies(path, tmp_path / "jobs", tmp_path / "serial")
    with pytest.raises(gfsclik.StudyError, match="jobs"):
        run_study(path, out=tmp_path / "x", jobs=0)


def test_entries_are_typed_and_defaults_filled(tmp_path: pathlib.Path) -> None:
    specs = {e["id"]: e["spec"] for e in StudyCore(str(_study(tmp_path))).entries()}
    assert specs["ga"] == {"kind": "plugin", "id": "ga", "plugin": "ga",
                           "config": {"population_size": 6}}
    assert specs["pycma"]["factory"] == "gfsclik.bench.optimizers:PyCma"
    genome = specs["ppo-genome"]
    assert (genome["reward"], genome["policy"]) == ("neg_log_j", "MlpPolicy")
    assert "decision_interval_ms" not in genome
    schedule = specs["ppo-schedule"]
    assert (schedule["reward"], schedule["decision_interval_ms"]) == ("signed_log", 500.0)
    assert schedule["hyperparameters"] == {"n_steps": 32, "batch_size": 16, "n_epochs": 1}
