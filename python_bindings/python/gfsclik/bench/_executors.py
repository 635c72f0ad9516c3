"""Where a study's runs execute. The loop itself — which runs are pending, checking and
appending each record, failure lines, the line per finished run, stopping on Ctrl-C — is the
study crate's (``StudyCore.run``, the same ``Study::run_pending`` as ``gfsclik bench``); an
executor here only decides *where* each run executes:

- :func:`serial`: one after the other, in this process;
- :func:`pool` (``--jobs N``): ``sb3``/``python`` runs in N worker processes, plugin runs
  started from this process meanwhile;
- :func:`ray` (``--backend ray``): every run a Ray task on a cluster; a worker that dies is
  retried by Ray (``max_retries`` times).

Whichever the executor, a run of a plugin library (a ``plugin`` entry whose plugin is a library
file: :func:`isolated_entry`) executes in a process of its own (:func:`isolated`), as in
``gfsclik bench``: the library's abort, segfault or endless loop ends that process only, and a
run still going at the per-run time limit (``--run-timeout``) is ended; either is a failed run.
A bundled optimizer's runs (``ga``, ``cmaes``, ``random``: this package's own code) stay where
the executor puts them.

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
import multiprocessing
import os
import signal
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Tuple

from gfsclik._core import (
    MAX_THREADS,
    ConfigError,
    StudyCore,
    StudyError,
    process_failure,
    time_limit_failure,
)

from . import _runners
from ._progress import describe, say

__all__ = [
    "RayOptions",
    "StudyRunsFailed",
    "execute",
    "isolated",
    "isolated_entry",
    "pool",
    "ray",
    "serial",
]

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


def isolated_entry(entry: Mapping[str, Any]) -> bool:
    """Whether the runs of ``entry`` (an element of ``StudyCore.entries()``) execute in a
    process of their own: those of a ``plugin`` entry whose plugin is a library file, which
    has a ``plugin_identity`` (the rule of ``gfsclik bench``). A bundled optimizer has none."""
    return entry.get("plugin_identity") is not None


def isolated(
    study: Tuple[str, str],
    entry: Mapping[str, Any],
    run: Mapping[str, Any],
    settings: Mapping[str, Any],
    run_timeout_s: int,
    progress: bool,
) -> Ended:
    """One run of a plugin library in a process of its own (multiprocessing ``spawn``), which
    executes it as a worker does (:func:`run_remote`'s :func:`execute`, on a core made from
    ``study``, the study file's absolute path and text) and sends back how it ended. So the
    library's abort, segfault or endless loop ends that process only: a child killed by a
    signal, ending without an outcome, or still running after ``run_timeout_s`` seconds (then
    killed) is a ``"failed"`` tuple in the words of ``gfsclik bench``
    (``_core.process_failure``, ``_core.time_limit_failure``). Ctrl-C here kills the child and
    propagates (the run is not recorded); so does a ``ConfigError`` the child raised.
    """
    ctx = multiprocessing.get_context("spawn")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(
        target=_isolated_child,
        args=(send, os.getpid(), *study, dict(entry), dict(run), dict(settings), progress),
        name=f"gfsclik-run {describe(run)}",
        daemon=True,
    )
    began = time.perf_counter()
    outcome: Optional[Tuple[str, Any]] = None
    unreadable: Optional[BaseException] = None
    try:
        child.start()
        send.close()
        # The pipe is ready when the child has sent its outcome, or has ended (closing it).
        if receive.poll(run_timeout_s):
            try:
                outcome = receive.recv()
            except EOFError:
                pass
            except Exception as e:  # noqa: BLE001 - a torn message fails the run only
                unreadable = e
            child.join(max(0.0, began + run_timeout_s - time.perf_counter()))
        timed_out = child.exitcode is None
    finally:
        send.close()
        if child.pid is not None:
            if child.exitcode is None:
                child.kill()
            child.join()
        receive.close()
    seconds = time.perf_counter() - began
    if timed_out:
        return (run["run_key"], "failed", time_limit_failure(run_timeout_s), {}, seconds)
    code = child.exitcode
    if outcome is not None and code == 0:
        how, payload = outcome
        if how == "config_error":
            raise ConfigError(payload)
        key, how, message, files, _ = payload
        return (key, how, message, files, seconds)
    killed_by = -code if code is not None and code < 0 else None
    why = process_failure(killed_by, None if killed_by is not None else code)
    if unreadable is not None:
        why = f"{why}: it sent an unreadable outcome ({_first_line(unreadable)})"
    return (run["run_key"], "failed", why, {}, seconds)


def _isolated_child(
    send: Any,
    parent: int,
    study_path: str,
    study_text: str,
    entry: Dict[str, Any],
    run: Dict[str, Any],
    settings: Dict[str, Any],
    progress: bool,
) -> None:
    """The process of an :func:`isolated` run: executes it and sends ``("ended", tuple)`` or
    ``("config_error", message)`` to its parent."""
    # Ctrl-C is the study's: its process ends this one, and the run is not recorded.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A study process that is killed takes this one along (a hanging plugin would keep it).
    threading.Thread(target=_end_with_parent, args=(parent,), daemon=True).start()
    try:
        ended = execute(_core_of(study_path, study_text), entry, run, settings, progress)
    except ConfigError as e:
        send.send(("config_error", str(e)))
    else:
        send.send(("ended", ended))
    send.close()


def _end_with_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _start_here(
    core: StudyCore,
    study: Tuple[str, str],
    entry: Mapping[str, Any],
    run: Mapping[str, Any],
    settings: Mapping[str, Any],
    run_timeout_s: int,
    progress: bool,
) -> Ended:
    """A run started from this process: a plugin library's in a process of its own
    (:func:`isolated`), any other here (:func:`execute`)."""
    if isolated_entry(entry):
        return isolated(study, entry, run, settings, run_timeout_s, progress)
    return execute(core, entry, run, settings, progress)


def serial(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    progress: bool,
    run_timeout_s: int,
) -> Executor:
    """Every run from this process, one after the other (a plugin library's each in a process
    of its own)."""

    def executor(runs: List[Dict[str, Any]]) -> Iterator[Ended]:
        study = _study_text(core)
        for i, p in enumerate(runs):
            say(progress, f"[{i + 1}/{len(runs)}] {describe(p)}")
            entry = entries[p["optimizer"]]
            yield _start_here(core, study, entry, p, settings, run_timeout_s, progress)

    return executor


#: StudyCore of each study text, per worker process (workers are reused across runs).
_WORKER_CORES: Dict[Tuple[str, str], StudyCore] = {}


def _core_of(study_path: str, study_text: str) -> StudyCore:
    key = (study_path, study_text)
    core = _WORKER_CORES.get(key)
    if core is None:
        core = _WORKER_CORES[key] = StudyCore.from_text(study_path, study_text)
    return core


def run_remote(
    study_path: str,
    study_text: str,
    entry: Mapping[str, Any],
    run: Mapping[str, Any],
    settings: Mapping[str, Any],
    run_timeout_s: int,
) -> Ended:
    """:func:`execute` on a worker (a ``--jobs`` process or a Ray task), which needs only the
    installed package: the study comes as its file's text. A plugin library's run executes in
    a process of its own there too (:func:`isolated`, under ``run_timeout_s``)."""
    if isolated_entry(entry):
        return isolated((study_path, study_text), entry, run, settings, run_timeout_s, False)
    return execute(_core_of(study_path, study_text), entry, run, settings, False)


def _study_text(core: StudyCore) -> Tuple[str, str]:
    # Absolute: a worker's working directory is not the driver's (a plugin library named by a
    # relative path is found at the same absolute path on every node).
    return os.path.abspath(core.path), Path(core.path).read_text(encoding="utf-8")


def pool(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    jobs: int,
    run_timeout_s: int,
) -> Executor:
    """``sb3``/``python`` runs in ``jobs`` worker processes (SB3 agents use one thread each),
    plugin runs started from this process while they train (a bundled optimizer's here, a
    plugin library's each in a process of its own)."""

    def executor(runs: List[Dict[str, Any]]) -> Iterator[Ended]:
        import concurrent.futures as cf

        study = _study_text(core)
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as workers:
            futures = {
                workers.submit(
                    run_remote, *study, entries[p["optimizer"]], p, settings, run_timeout_s
                ): p
                for p in runs
                if p["kind"] != "plugin"
            }
            remaining = dict(futures)
            try:
                for p in runs:
                    if p["kind"] == "plugin":
                        entry = entries[p["optimizer"]]
                        yield _start_here(core, study, entry, p, settings, run_timeout_s, False)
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
    run_timeout_s: int,
) -> Executor:
    """Every run one Ray task (``num_cpus`` of its entry, Rust's thread pool sized to match); a
    plugin library's run executes in a process of its own on its worker (:func:`run_remote`),
    so its time limit counts from its start there, not from its submission. A run's time is
    seen from here: since its submission."""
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
                ).remote(
                    study_path, study_text, entries[p["optimizer"]], p, settings, run_timeout_s
                )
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
