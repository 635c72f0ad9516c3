"""The Ray backend of ``python -m gfsclik.bench``, for real: a local two-node Ray cluster (a head
and a second node, one CPU each, on 127.0.0.1) started and stopped by this module, the reduced
CI study on it compared with a serial run, a worker killed mid-run, a failing run.

If Ray cannot start here, the cluster tests skip with Ray's own message. The cluster's
processes are found by a marker in their environment and stopped by pid in the teardown, even
when a test fails (never ``ray stop``, which would stop every Ray instance of the machine).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional

import pytest

from gfsclik import StudyError
from gfsclik._core import StudyCore
from gfsclik.bench import compare_studies, run_study

sys.path.insert(0, str(Path(__file__).resolve().parent))
import c_plugins  # noqa: E402
from ray_cluster import LocalCluster, RayStartError  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

#: The entries of studies/ci.toml the cluster study keeps: one of each way a run is made (a
#: plugin, a Python ask/tell optimizer, an SB3 agent whose solution is a genome, one whose
#: solution is a policy file, on the vector env).
KEPT = ("ga", "pycma", "ppo-genome", "ppo-schedule")


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    """A head and a second node, one CPU each, stopped at the end even if a test fails."""
    pytest.importorskip("ray", reason="the Ray backend's tests need `ray` (gfsclik[ray])")
    c = LocalCluster()
    if not c.ray_exe.exists():
        pytest.skip(f"no `ray` executable beside {sys.executable}")
    try:
        try:
            c.start_head(num_cpus=1)
            c.add_node("2", num_cpus=1)
        except RayStartError as e:
            pytest.skip(f"Ray cannot start here: {e}")
        yield c
    finally:
        c.stop()


def _write_study(path: Path, entries: Optional[List[Dict[str, Any]]] = None) -> Path:
    """studies/ci.toml reduced: the entries of KEPT, 30 episodes, 2 seeds, 5 Monte Carlo
    trajectories; the per-step PPO on 2 sub-envs with a rollout of 32 decisions per env."""
    ci = tomllib.loads((REPO / "studies" / "ci.toml").read_text())
    if entries is None:
        entries = [e for e in ci["optimizers"] if e["id"] in KEPT]
        assert [e["id"] for e in entries] == list(KEPT)
        for e in entries:
            if e["id"] == "ppo-schedule":
                e["n_envs"] = 2
                e["hyperparameters"] = {"n_steps": 32, "batch_size": 64}
    lines = ['name = "ci-ray"', "seeds = 2", "budget = 30", "monte_carlo = 5", 'reference = "ga"']
    for e in entries:
        lines.append("\n[[optimizers]]")
        for k, v in e.items():
            lines.append(f"{k} = {_toml(v)}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(v: Any) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(v)


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> Dict[str, Path]:
    """The cluster study and its serial run (this process)."""
    d = tmp_path_factory.mktemp("serial")
    study = _write_study(d / "ci-ray.toml")
    run_study(study, out=d / "serial", progress=False)
    return {"study": study, "out": d / "serial"}


def _keys(out: Path) -> List[str]:
    return [json.loads(line)["run_key"] for line in (out / "runs.jsonl").read_text().splitlines()]


def _wait(proc: "subprocess.Popen[str]", timeout: float = 900) -> "tuple[int, str, str]":
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"the study on Ray did not finish in {timeout} s:\n{stderr[-3000:]}")
    return proc.returncode, stdout, stderr


def test_the_cluster_study_equals_the_serial_run(
    cluster: LocalCluster, serial: Dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "ray"
    rc, stdout, stderr = _wait(cluster.bench("--config", str(serial["study"]), "--out", str(out)))
    assert rc == 0, stderr[-3000:]
    plan = StudyCore(str(serial["study"]), str(out)).plan()
    assert sorted(_keys(out)) == sorted(p["run_key"] for p in plan)
    assert "identical" in compare_studies(serial["study"], out, serial["out"])
    # The policies were made on the workers and written by the driver, where the records say.
    for line in (out / "runs.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["solution"]["kind"] == "policy":
            assert (out / r["solution"]["path"]).is_file()


def test_a_worker_killed_mid_run_is_retried_and_every_run_recorded_once(
    cluster: LocalCluster, serial: Dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "ray-killed"
    proc = cluster.bench("--config", str(serial["study"]), "--out", str(out))
    killed = None
    deadline = time.monotonic() + 600
    # The per-step PPO runs last seconds: kill the worker that trains one, on whichever node
    # Ray placed it (the scheduler may put both seeds' runs on the same node).
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        pids = cluster.task_processes(None, "ppo-schedule")
        if pids:
            time.sleep(0.5)  # well inside the run
            if cluster.task_processes(None, "ppo-schedule") == pids:
                os.kill(pids[0], signal.SIGKILL)
                killed = pids[0]
        time.sleep(0.1)
    rc, stdout, stderr = _wait(proc)
    assert killed is not None, "no ppo-schedule run was seen to kill"
    assert rc == 0, stderr[-3000:]
    keys = _keys(out)
    plan = StudyCore(str(serial["study"]), str(out)).plan()
    assert len(keys) == len(set(keys)) == len(plan)
    assert set(keys) == {p["run_key"] for p in plan}
    assert "identical" in compare_studies(serial["study"], out, serial["out"])


def test_a_bad_entry_found_on_a_worker_stops_the_study_as_it_does_serially(
    cluster: LocalCluster, tmp_path: Path
) -> None:
    # pycma refuses popsize = 1 when its run starts (on the worker): a ConfigError, which every
    # run of the entry would hit, stops the study as in a serial run (a run's own error is a
    # failed run instead: test_bench.py), naming the key; no run of the bad entry is recorded.
    study = _write_study(
        tmp_path / "failing.toml",
        [
            {"id": "ga", "kind": "plugin", "plugin": "ga"},
            {"id": "bad", "kind": "python", "factory": "gfsclik.bench.optimizers:PyCma",
             "config": {"popsize": 1}},
        ],
    )
    out = tmp_path / "failing"
    rc, stdout, stderr = _wait(
        cluster.bench("--config", str(study), "--out", str(out), "--ray-retries", "0")
    )
    assert rc == 1, stderr[-3000:]
    assert "`popsize` = 1" in stderr, stderr[-3000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    lines = (out / "runs.jsonl").read_text().splitlines() if (out / "runs.jsonl").exists() else []
    assert all(json.loads(line)["optimizer"] == "ga" for line in lines)


def test_a_plugin_library_that_aborts_or_hangs_costs_only_its_run_on_ray(
    cluster: LocalCluster, tmp_path: Path
) -> None:
    # As serially (test_bench.py): on its worker a plugin library's run executes in a process
    # of its own, under --run-timeout counted from its start there. The abort and the hang are
    # failed runs in the CLI's words at once (not dead workers that Ray retries), the others are
    # recorded as a serial run records them, the board is written, the exit status is 1.
    lib = tmp_path / "lib"
    lib.mkdir()
    entries: List[Dict[str, Any]] = [{"id": "ga", "kind": "plugin", "plugin": "ga"}]
    for stem, define in [("good_c", None), ("hang_c", "-DHANG_IN_ASK"),
                         ("abort_c", "-DABORT_IN_ASK")]:
        defines = [f'-DPLUGIN_NAME="{stem}"'] + ([define] if define else [])
        built = c_plugins.build("random_c", lib, stem=stem, defines=defines)
        entries.append({"id": stem[:-2], "kind": "plugin", "plugin": str(built)})
    study = _write_study(tmp_path / "isolation.toml", entries)
    out = tmp_path / "ray-isolation"
    rc, stdout, stderr = _wait(
        cluster.bench("--config", str(study), "--out", str(out), "--run-timeout", "5")
    )
    assert rc == 1, stderr[-3000:]
    assert "4 run(s) failed" in stderr and "Traceback" not in stderr, stderr[-3000:]
    lines = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    failed = [x for x in lines if x["schema"] == "gfsclik.study.failed/1"]
    assert sorted((f["optimizer"], f["error"]) for f in failed) == [
        ("abort", "the run's process was killed by signal 6 (SIGABRT)")] * 2 + [
        ("hang", "the run exceeded the per-run time limit of 5 s (--run-timeout; "
                 "docs/LIMITS.md): its process was ended")] * 2
    run_study(study, out=tmp_path / "serial", only=["ga", "good"], progress=False)
    strip = lambda r: {k: v for k, v in r.items() if k != "timing"}  # noqa: E731
    records = sorted((strip(x) for x in lines if x not in failed), key=lambda r: r["run_key"])
    serial_records = sorted(
        (strip(json.loads(line)) for line in (tmp_path / "serial" / "runs.jsonl").read_text()
         .splitlines()), key=lambda r: r["run_key"])
    assert sorted(r["optimizer"] for r in records) == ["ga", "ga", "good", "good"]
    assert records == serial_records
    assert (out / "leaderboard.json").is_file()


def test_without_ray_the_backend_says_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    study = _write_study(tmp_path / "s.toml", [{"id": "ga", "kind": "plugin", "plugin": "ga"}])
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(StudyError, match=r"pip install 'gfsclik\[ray\]'"):
        run_study(study, out=tmp_path / "o", progress=False, backend="ray")
    assert not (tmp_path / "o" / "runs.jsonl").exists()


def test_backend_arguments_are_checked(tmp_path: Path) -> None:
    study = _write_study(tmp_path / "s.toml", [{"id": "ga", "kind": "plugin", "plugin": "ga"}])
    with pytest.raises(StudyError, match=r"backend = 'spark'"):
        run_study(study, out=tmp_path / "o", backend="spark")
    with pytest.raises(StudyError, match=r"jobs = 2 with backend \"ray\""):
        run_study(study, out=tmp_path / "o", backend="ray", jobs=2)


def test_records_made_elsewhere_are_checked_before_the_loop_appends_them(tmp_path: Path) -> None:
    study = _write_study(tmp_path / "s.toml", [{"id": "ga", "kind": "plugin", "plugin": "ga"}])
    core = StudyCore(str(study), str(tmp_path / "o"))
    plan = core.plan()
    # A worker's record: made from the study file's text alone, nothing written.
    worker = StudyCore.from_text("/nowhere/s.toml", study.read_text())
    text = worker.execute_run(plan[0]["run_key"])
    assert not (tmp_path / "o" / "runs.jsonl").exists()
    record = json.loads(text)

    def handing_back(payload: str) -> Any:
        """An executor that hands back `payload` as the first run's record."""
        def executor(runs: List[Dict[str, Any]]) -> Iterator[Any]:
            yield (plan[0]["run_key"], "done", payload, {}, 0.0)
        return executor

    for field, value, match in [
        ("gfsclik_version", "0.0.0-other", r"`gfsclik_version` = \"0.0.0-other\""),
        ("env_version", "other", r"`env_version` = \"other\""),
        ("seed", 99, r"`seed` = 99: expected 1"),
        ("study", "another", r"`study` = \"another\""),
    ]:
        with pytest.raises(StudyError, match=match):
            core.run(handing_back(json.dumps({**record, field: value})))
    assert not (tmp_path / "o" / "runs.jsonl").exists()

    def unknown(runs: List[Dict[str, Any]]) -> Iterator[Any]:
        yield ("0123456789abcdef", "done", text, {}, 0.0)

    with pytest.raises(StudyError, match="not a pending run of this study"):
        core.run(unknown)
    for path in ["../escape.zip", "/abs.zip"]:
        def escaping(runs: List[Dict[str, Any]], path: str = path) -> Iterator[Any]:
            yield (plan[0]["run_key"], "done", text, {path: b"x"}, 0.0)
        with pytest.raises(StudyError, match="expected a path relative to the output directory"):
            core.run(escaping)
    assert not (tmp_path / "o" / "runs.jsonl").exists()
    # What an executor yields that is not a run's end is named, and nothing is written.
    key = plan[0]["run_key"]
    for item, match in [
        ("not a tuple", r"yielded 'not a tuple': expected a tuple \(run_key, \"done\" or"),
        ((key, "done"), r"yielded \('[0-9a-f]{16}', 'done'\): expected a tuple"),
        ((key, "finished", text, {}, 0.0), r'ended "finished": expected "done" or "failed"'),
        ((key, "done", text, {"a.zip": "text"}, 0.0),
         r"files of run [0-9a-f]{16} hold 'a.zip': 'text': expected a path \(str\) and its bytes"),
    ]:
        def yielding(runs: List[Dict[str, Any]], item: Any = item) -> Iterator[Any]:
            yield item
        with pytest.raises(StudyError, match=match):
            core.run(yielding)
    assert not (tmp_path / "o" / "runs.jsonl").exists()
    assert core.run(handing_back(text))["ran"] == 1
    assert [p["done"] for p in core.plan()] == [True, False]
    # The worker's record equals the one the serial runner makes (the resumed study adds the
    # second run).
    run_study(study, out=tmp_path / "o", progress=False)
    run_study(study, out=tmp_path / "serial", progress=False)
    assert "identical: 2 records" in compare_studies(study, tmp_path / "o", tmp_path / "serial")
