"""Where a study's runs execute. The loop itself — which runs are pending, checking and
appending each record, failure lines, the line per finished run, stopping on Ctrl-C — is the
study crate's (``StudyCore.run``, the same ``Study::run_pending`` as ``gfsclik bench``); an
executor here only decides *where* each run executes:

- :func:`serial`: one after the other, in this process;
- :func:`pool` (``--jobs N``): ``sb3``/``python`` runs in N worker processes, plugin runs in
  this process meanwhile;
- :func:`ray` (``--backend ray``): every run a Ray task on a cluster; a worker that dies is
  retried by Ray (``max_retries`` times).

Wherever it executes, a run is :func:`execute`: ``StudyCore.execute_run`` trains it with its
entry's runner (plugin entries in Rust, the others by :func:`gfsclik.bench._runners.train`) and
evaluates the solution, recording nothing; a saved policy is made in a scratch directory and
handed back as bytes, which the loop writes under the output directory. The records of a study
therefore do not depend on its executor.

An executor is a callable ``executor(runs)`` returning an iterator of the tuples
``StudyCore.run`` reads (one per run as it ends). A run that raises is a failed run (recorded
as such, retried on resume); a ``ConfigError`` (a bad entry: every run of it would fail the
same way) or ``KeyboardInterrupt`` stops the study.

Ray is optional (``pip install 'gfsclik[ray]'``) and imported only by :func:`ray`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Tuple

from gfsclik._core import MAX_THREADS, ConfigError, StudyCore, StudyError

from . import _runners
from ._progress import describe, say

__all__ = ["RayOptions", "StudyRunsFailed", "execute", "pool", "ray", "serial"]

#: What an executor yields per run: ``(run_key, "done", record_json, files, seconds)`` or
#: ``(run_key, "failed", message, {}, seconds)``.
Ended = Tuple[str, str, str, Dict[str, bytes], float]
Executor = Callable[[List[Dict[str, Any]]], Iterator[Ended]]


class StudyRunsFailed(StudyError):  # type: ignore[misc,valid-type]
    """Some runs failed; every other run is recorded and the board was written. ``failed``
    lists ``(run, message)`` with ``run`` a planned run (``run_key``, ``optimizer``,
    ``scenario``, ``seed``)."""

    def __init__(
        self, board: Dict[str, Any], failed: List[Tuple[Dict[str, Any], str]], message: str
    ) -> None:
        super().__init__(message)
        self.board = board
        self.failed = failed


@dataclass
class RayOptions:
    """How the Ray backend reaches its cluster.

    Attributes:
        address: ``None`` starts a local Ray instance for the study (all the machine's CPUs);
            ``"auto"`` or ``"HOST:PORT"`` joins a running cluster (``ray start``).
        max_retries: times Ray re-runs a task whose worker process or node died (an error
            raised by the run itself is not retried: it would fail again).
        runtime_env: the job's Ray runtime environment (e.g. ``{"pip": ["gfsclik-….whl"]}`` or
            ``{"working_dir": "."}``), for a cluster whose nodes lack the package.
    """

    address: Optional[str] = None
    max_retries: int = 2
    runtime_env: Optional[Dict[str, Any]] = None


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    # A RayTaskError's text is a traceback: its last line is the run's own error.
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1].strip() if lines else type(e).__name__


def _output_json(output: _runners.RunOutput, out: str) -> str:
    """The output as JSON, with a saved policy's path relative to ``out`` (so the records stay
    valid when the output directory is moved or merged)."""
    d = output.to_dict()
    path = d["solution"].get("path")
    if path:
        d["solution"]["path"] = os.path.relpath(path, out)
    return json.dumps(d, allow_nan=False)


def execute(
    core: StudyCore,
    entry: Mapping[str, Any],
    run: Mapping[str, Any],
    settings: Mapping[str, Any],
    progress: bool,
) -> Ended:
    """One run, wherever it executes: trained and evaluated, recorded by no one yet.

    ``settings`` are the runners' (``budget``, ``config``, ``test_scenario``,
    ``monte_carlo_count``) and ``save_policies``. An error of the run makes a ``"failed"``
    tuple; ``ConfigError`` and ``KeyboardInterrupt`` propagate (they stop the study).
    """
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="gfsclik-run-") as tmp:
        local = dict(settings)
        save = bool(local.pop("save_policies"))
        # A scratch "output directory": the record's relative policy path is where the loop
        # writes the bytes.
        local["policy_dir"] = Path(tmp) / "policies" if save else None

        def train(e: Mapping[str, Any], r: Mapping[str, Any]) -> str:
            output = _runners.train(e, r, local, progress)
            if output.stop_reason == "interrupted":
                raise KeyboardInterrupt
            return _output_json(output, tmp)

        try:
            record = core.execute_run(run["run_key"], train, progress)
        except (KeyboardInterrupt, ConfigError):
            raise
        except Exception as e:  # noqa: BLE001 - a run's own error fails that run only
            return (run["run_key"], "failed", _first_line(e), {}, time.perf_counter() - started)
        files = {
            os.path.relpath(f, tmp): f.read_bytes() for f in Path(tmp).rglob("*") if f.is_file()
        }
    return (run["run_key"], "done", record, files, time.perf_counter() - started)


def serial(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    progress: bool,
) -> Executor:
    """Every run in this process, one after the other."""

    def executor(runs: List[Dict[str, Any]]) -> Iterator[Ended]:
        for i, p in enumerate(runs):
            say(progress, f"[{i + 1}/{len(runs)}] {describe(p)}")
            yield execute(core, entries[p["optimizer"]], p, settings, progress)

    return executor


#: StudyCore of each study text, per worker process (workers are reused across runs).
_WORKER_CORES: Dict[Tuple[str, str], StudyCore] = {}


def run_remote(
    study_path: str,
    study_text: str,
    entry: Mapping[str, Any],
    run: Mapping[str, Any],
    settings: Mapping[str, Any],
) -> Ended:
    """:func:`execute` on a worker (a ``--jobs`` process or a Ray task), which needs only the
    installed package: the study comes as its file's text."""
    key = (study_path, study_text)
    core = _WORKER_CORES.get(key)
    if core is None:
        core = _WORKER_CORES[key] = StudyCore.from_text(study_path, study_text)
    return execute(core, entry, run, settings, False)


def _study_text(core: StudyCore) -> Tuple[str, str]:
    # Absolute: a worker's working directory is not the driver's (a plugin library named by a
    # relative path is found at the same absolute path on every node).
    return os.path.abspath(core.path), Path(core.path).read_text(encoding="utf-8")


def pool(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    jobs: int,
) -> Executor:
    """``sb3``/``python`` runs in ``jobs`` worker processes (SB3 agents use one thread each),
    plugin runs in this process while they train."""

    def executor(runs: List[Dict[str, Any]]) -> Iterator[Ended]:
        import concurrent.futures as cf
        import multiprocessing

        study_path, study_text = _study_text(core)
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as workers:
            futures = {
                workers.submit(
                    run_remote, study_path, study_text, entries[p["optimizer"]], p, settings
                ): p
                for p in runs
                if p["kind"] != "plugin"
            }
            remaining = dict(futures)
            try:
                for p in runs:
                    if p["kind"] == "plugin":
                        yield execute(core, entries[p["optimizer"]], p, settings, False)
                        # The workers' runs finished meanwhile are recorded now, not after
                        # every plugin run: an interrupt loses none of them.
                        for fut in [f for f in remaining if f.done()]:
                            yield _worker_end(fut, remaining.pop(fut))
                for fut in cf.as_completed(remaining):
                    yield _worker_end(fut, remaining[fut])
            finally:
                for fut in futures:
                    fut.cancel()

    return executor


def _worker_end(fut: Any, planned: Mapping[str, Any]) -> Ended:
    """How a worker's run ended: its result, or a failed run when the worker raised (e.g. a
    worker process that died); an interrupt or a ``ConfigError`` stops the study."""
    try:
        return fut.result()  # type: ignore[no-any-return]
    except (KeyboardInterrupt, ConfigError):
        raise
    except Exception as e:  # noqa: BLE001
        return (planned["run_key"], "failed", _first_line(e), {}, 0.0)


def _import_ray() -> Any:
    try:
        import ray as ray_module
    except ImportError as e:
        raise StudyError(
            f"--backend ray needs the `ray` package, which cannot be imported ({e}): install "
            "it with `pip install 'gfsclik[ray]'` (or `pip install ray`), or run the study "
            "without --backend ray"
        ) from None
    return ray_module


def ray(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    options: RayOptions,
    progress: bool,
) -> Executor:
    """Every run one Ray task (``num_cpus`` of its entry, Rust's thread pool sized to match).
    A run's time is seen from here: since its submission."""
    ray_module = _import_ray()
    retries = options.max_retries
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise StudyError(f"ray max_retries = {retries!r}: expected an integer >= 0")

    def executor(runs: List[Dict[str, Any]]) -> Iterator[Ended]:
        study_path, study_text = _study_text(core)
        started_here = not ray_module.is_initialized()
        if started_here:
            ray_module.init(
                address=options.address,
                runtime_env=options.runtime_env,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        pending: Dict[Any, Dict[str, Any]] = {}
        try:
            remote = ray_module.remote(run_remote)
            for p in runs:
                n = int(entries[p["optimizer"]].get("num_cpus", 1))
                ref = remote.options(
                    num_cpus=n,
                    max_retries=retries,
                    retry_exceptions=False,
                    name=f"gfsclik-run {p['optimizer']} seed {p['seed']}",
                    # The thread bound of every entry point (num_cpus may ask for more CPUs).
                    runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(min(n, MAX_THREADS))}},
                ).remote(study_path, study_text, entries[p["optimizer"]], p, settings)
                pending[ref] = p
            submitted = time.perf_counter()
            cpus = ray_module.cluster_resources().get("CPU", 0)
            say(progress, f"ray: {len(runs)} runs submitted to a cluster of {cpus:g} CPUs")
            while pending:
                ready, _ = ray_module.wait(list(pending), num_returns=1)
                for ref in ready:
                    p = pending.pop(ref)
                    try:
                        key, how, payload, files, _ = ray_module.get(ref)
                    except ConfigError as e:
                        # Ray's error is also a ConfigError; its text is the worker's traceback.
                        message = _first_line(e)
                        if message.startswith("gfsclik.ConfigError: "):
                            message = message[len("gfsclik.ConfigError: "):]
                        raise ConfigError(message) from None
                    except ray_module.exceptions.RayError as e:
                        yield (p["run_key"], "failed", _first_line(e), {}, 0.0)
                        continue
                    yield (key, how, payload, files, time.perf_counter() - submitted)
        finally:
            for ref in pending:
                try:
                    ray_module.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - best effort while stopping
                    pass
            if started_here:
                ray_module.shutdown()

    return executor
