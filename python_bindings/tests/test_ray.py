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
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional

import pytest

from gfsclik import StudyError
from gfsclik.bench import compare_studies, run_study
from gfsclik._core import StudyCore

REPO = Path(__file__).resolve().parents[2]
MARKER = "GFSCLIK_RAY_TEST"
NODE = "GFSCLIK_RAY_TEST_NODE"

#: The entries of studies/ci.toml the cluster study keeps: one of each way a run is made (a
#: plugin, a Python ask/tell optimizer, an SB3 agent whose solution is a genome, one whose
#: solution is a policy file, on the vector env).
KEPT = ("ga", "pycma", "ppo-genome", "ppo-schedule")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _environ(pid: int) -> Dict[str, str]:
    try:
        raw = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return {}
    out = {}
    for item in raw.split(b"\0"):
        key, sep, value = item.partition(b"=")
        if sep:
            out[key.decode(errors="replace")] = value.decode(errors="replace")
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(
            errors="replace"
        ).strip()
    except OSError:
        return ""


def _uses(pid: int, temp_dir: str) -> bool:
    """Whether the process names or holds open a file of the cluster's temp dir (Ray's agents
    blank their environment, so the marker alone does not find them)."""
    if temp_dir in _cmdline(pid):
        return True
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    for fd in fds:
        try:
            if os.readlink(fd).startswith(temp_dir):
                return True
        except OSError:
            pass
    return False


def _cluster_pids(marker: str, temp_dir: str) -> List[int]:
    """Every process of this cluster (its daemons, agents and workers): those carrying its
    marker in their environment or using its temp dir."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            pid = int(d.name)
            if _environ(pid).get(MARKER) == marker or _uses(pid, temp_dir):
                pids.append(pid)
    return pids


def _stop(marker: str, temp_dir: str) -> None:
    for sig, wait in ((signal.SIGTERM, 15.0), (signal.SIGKILL, 5.0)):
        for pid in _cluster_pids(marker, temp_dir):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and _cluster_pids(marker, temp_dir):
            time.sleep(0.2)


class Cluster:
    """A running two-node cluster: its address and the environment its clients need."""

    def __init__(self, address: str, env: Dict[str, str], marker: str, temp_dir: str) -> None:
        self.address = address
        self.env = env
        self.marker = marker
        self.temp_dir = temp_dir

    def bench(self, *args: str) -> "subprocess.Popen[str]":
        """``python -m gfsclik.bench ARGS --backend ray --ray-address <this cluster>``."""
        return subprocess.Popen(
            [sys.executable, "-m", "gfsclik.bench", *args, "--backend", "ray",
             "--ray-address", self.address],
            env=self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def task_processes(self, node: str, name: str) -> List[int]:
        """Worker processes of ``node`` running a task whose name contains ``name``."""
        pids = []
        for pid in _cluster_pids(self.marker, self.temp_dir):
            cmd = _cmdline(pid)
            if cmd.startswith("ray::gfsclik-run") and name in cmd and (
                _environ(pid).get(NODE) == node
            ):
                pids.append(pid)
        return pids


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    pytest.importorskip("ray", reason="the Ray backend's tests need `ray` (gfsclik[ray])")
    ray_exe = Path(sys.executable).parent / "ray"
    if not ray_exe.exists():
        pytest.skip(f"no `ray` executable beside {sys.executable}")
    tmp = tmp_path_factory.mktemp("ray")
    # Short: Ray's socket paths must fit in 107 bytes.
    temp_dir = Path("/tmp") / f"gfsclik-ray-{secrets.token_hex(4)}"
    marker = secrets.token_hex(8)
    env = dict(os.environ)
    env.update(
        {
            MARKER: marker,
            # Token authentication (Ray >= 2.52; the default since 2.61), this cluster's own
            # token, never written to ~/.ray.
            "RAY_AUTH_TOKEN": secrets.token_hex(32),
            "RAY_USAGE_STATS_ENABLED": "0",
        }
    )
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--disable-usage-stats"]
    starts = [
        ([str(ray_exe), "start", "--head", "--port", str(port), "--temp-dir", str(temp_dir),
          "--include-dashboard=false", *common], "head"),
        ([str(ray_exe), "start", "--address", address, *common], "2"),
    ]
    try:
        for cmd, node in starts:
            try:
                r = subprocess.run(
                    cmd, env={**env, NODE: node}, capture_output=True, text=True, timeout=180
                )
            except subprocess.TimeoutExpired:
                pytest.skip(f"Ray cannot start here: `{' '.join(cmd)}` took over 180 s")
            if r.returncode != 0:
                tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-8:])
                pytest.skip(f"Ray cannot start here: `{' '.join(cmd)}` failed:\n{tail}")
        yield Cluster(address, env, marker, str(temp_dir))
    finally:
        _stop(marker, str(temp_dir))
        shutil.rmtree(temp_dir, ignore_errors=True)
        shutil.rmtree(tmp, ignore_errors=True)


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
    cluster: Cluster, serial: Dict[str, Path], tmp_path: Path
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
    cluster: Cluster, serial: Dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "ray-killed"
    proc = cluster.bench("--config", str(serial["study"]), "--out", str(out))
    killed = None
    deadline = time.monotonic() + 600
    # The per-step PPO runs last seconds: kill the second node's worker while it trains one.
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        pids = cluster.task_processes("2", "ppo-schedule")
        if pids:
            time.sleep(0.5)  # well inside the run
            if cluster.task_processes("2", "ppo-schedule") == pids:
                os.kill(pids[0], signal.SIGKILL)
                killed = pids[0]
        time.sleep(0.1)
    rc, stdout, stderr = _wait(proc)
    assert killed is not None, "no ppo-schedule run on the second node was seen to kill"
    assert rc == 0, stderr[-3000:]
    keys = _keys(out)
    plan = StudyCore(str(serial["study"]), str(out)).plan()
    assert len(keys) == len(set(keys)) == len(plan)
    assert set(keys) == {p["run_key"] for p in plan}
    assert "identical" in compare_studies(serial["study"], out, serial["out"])


def test_a_failing_run_is_reported_and_the_study_goes_on(
    cluster: Cluster, tmp_path: Path
) -> None:
    # pycma refuses popsize = 1 when its run starts (on the worker): both of its runs fail,
    # the GA's are recorded, the board is written, the exit status is 1.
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
    assert "2 run(s) failed" in stderr and "bad on train seed 1" in stderr, stderr[-3000:]
    assert "popsize" in stderr
    records = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert sorted((r["optimizer"], r["seed"]) for r in records) == [("ga", 1), ("ga", 2)]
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
