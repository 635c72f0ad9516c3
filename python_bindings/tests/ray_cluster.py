"""A local multi-node Ray cluster on 127.0.0.1 for the Ray backend's tests and its scaling
benchmark (``python_bindings/benches/bench_ray_nodes.py``): ``ray start --head`` plus more
``ray start --address`` nodes, each with its own CPU count, its own token (token
authentication), a short temp dir, and stopped by pid — every process of this cluster found by a
marker in its environment or by its use of the cluster's temp dir — never by ``ray stop``, which
would stop every Ray instance of the machine.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

MARKER = "GFSCLIK_RAY_TEST"
NODE = "GFSCLIK_RAY_TEST_NODE"


class RayStartError(RuntimeError):
    """``ray start`` failed or hung: the message has the command and Ray's last lines."""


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



class LocalCluster:
    """A Ray cluster of nodes started on this machine (``start_head``, then ``add_node``);
    ``stop()`` ends every process of it (also after a failed start)."""

    def __init__(self, ray_exe: Optional[Path] = None) -> None:
        self.ray_exe = ray_exe or Path(sys.executable).parent / "ray"
        # Short: Ray's socket paths must fit in 107 bytes.
        self.temp_dir = str(Path("/tmp") / f"gfsclik-ray-{secrets.token_hex(4)}")
        self.marker = secrets.token_hex(8)
        self.env = dict(os.environ)
        self.env.update(
            {
                MARKER: self.marker,
                # Token authentication (Ray >= 2.52; the default since 2.61), this cluster's
                # own token, never written to ~/.ray.
                "RAY_AUTH_TOKEN": secrets.token_hex(32),
                "RAY_USAGE_STATS_ENABLED": "0",
            }
        )
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.nodes: List[str] = []

    def _start(self, args: List[str], node: str, timeout: float) -> None:
        cmd = [str(self.ray_exe), "start", *args, "--node-ip-address", "127.0.0.1",
               "--disable-usage-stats"]
        try:
            r = subprocess.run(
                cmd, env={**self.env, NODE: node}, capture_output=True, text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired:
            raise RayStartError(f"`{' '.join(cmd)}` took over {timeout:g} s") from None
        if r.returncode != 0:
            tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-8:])
            raise RayStartError(f"`{' '.join(cmd)}` failed:\n{tail}")
        self.nodes.append(node)

    def start_head(self, num_cpus: int = 1, timeout: float = 180) -> None:
        """The head node (its processes' environment has ``GFSCLIK_RAY_TEST_NODE=head``)."""
        self._start(["--head", "--port", str(self.port), "--temp-dir", self.temp_dir,
                     "--include-dashboard=false", "--num-cpus", str(num_cpus)], "head", timeout)

    def add_node(self, name: str, num_cpus: int = 1, timeout: float = 180) -> None:
        """Another node joining the head (``GFSCLIK_RAY_TEST_NODE=<name>``)."""
        self._start(["--address", self.address, "--num-cpus", str(num_cpus)], name, timeout)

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

    def task_processes(self, node: Optional[str], name: str) -> List[int]:
        """Worker processes of ``node`` (any node when None) running a study run whose task
        name contains ``name`` (the Ray backend names its tasks
        ``gfsclik-run <entry> seed <seed>``)."""
        pids = []
        for pid in _cluster_pids(self.marker, self.temp_dir):
            cmd = _cmdline(pid)
            if cmd.startswith("ray::gfsclik-run") and name in cmd and (
                node is None or _environ(pid).get(NODE) == node
            ):
                pids.append(pid)
        return pids

    def stop(self) -> None:
        """Ends every process of the cluster (SIGTERM, then SIGKILL) and removes its temp dir."""
        _stop(self.marker, self.temp_dir)
        shutil.rmtree(self.temp_dir, ignore_errors=True)
