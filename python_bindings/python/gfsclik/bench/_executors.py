"""Where a study's runs execute, beside the in-process loop and ``--jobs N`` worker processes
of :mod:`gfsclik.bench._study`: the **Ray backend** (``--backend ray``), one Ray task per run.

The unit of work is one planned run (its key) → one record. A task trains the run and evaluates
its solution (the same Rust code as the serial runner: ``StudyCore.plugin_run_record`` or
``StudyCore.evaluate_run``) and returns the record as JSON, with the files it made (a per-step
agent's policy ``.zip``) as bytes; the driver alone writes them, ``runs.jsonl`` through
``StudyCore.record_run`` (checked against the plan and the versions, appended atomically) as
each task finishes, so the resume logic is the serial runner's. A worker that dies is retried by
Ray (``max_retries`` times); a run still failing then — or raising an error — is reported and
the study goes on; the board is written and :class:`StudyRunsFailed` names the failed runs.

Ray is optional (``pip install 'gfsclik[ray]'``) and imported only here, only with
``--backend ray``.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

from gfsclik._core import MAX_THREADS, StudyCore, StudyError

from ._progress import RunLog, describe, say

__all__ = ["RayOptions", "StudyRunsFailed", "run_on_ray"]


class StudyRunsFailed(StudyError):  # type: ignore[misc,valid-type]
    """Some runs failed on the cluster (after Ray's retries); every other run is recorded and
    the board was written. ``failed`` lists ``(run, message)`` with ``run`` a planned run
    (``run_key``, ``optimizer``, ``scenario``, ``seed``...)."""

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


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as e:
        raise StudyError(
            f"--backend ray needs the `ray` package, which cannot be imported ({e}): install "
            "it with `pip install 'gfsclik[ray]'` (or `pip install ray`), or run the study "
            "without --backend ray"
        ) from None
    return ray


#: StudyCore of each study text, per worker process (workers are reused across tasks).
_WORKER_CORES: Dict[Tuple[str, str], StudyCore] = {}


def _worker_core(study_path: str, study_text: str) -> StudyCore:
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
) -> Dict[str, Any]:
    """One run, on a worker: trains it and evaluates its solution; records nothing.

    Returns ``{"record": <record JSON>, "files": {<path relative to the output directory>:
    bytes}}`` (the files: a per-step agent's policy when ``settings["save_policies"]``). The
    study comes as its file's text (the worker needs only the installed package, not the
    study file).
    """
    from ._study import _output_json, _run_python

    core = _worker_core(study_path, study_text)
    if run["kind"] == "plugin":
        return {"record": core.plugin_run_record(run["run_key"]), "files": {}}
    with tempfile.TemporaryDirectory(prefix="gfsclik-run-") as tmp:
        local = dict(settings)
        save = bool(local.pop("save_policies"))
        # Written under a scratch "output directory", so the record's relative policy path is
        # the one the driver writes the bytes to.
        local["policy_dir"] = Path(tmp) / "policies" if save else None
        output = _run_python(dict(entry), dict(run), local, False)
        if output.stop_reason == "interrupted":
            raise StudyError(f"run {run['run_key']} was interrupted on its worker")
        record = core.evaluate_run(run["run_key"], _output_json(output, tmp))
        files = {
            os.path.relpath(f, tmp): f.read_bytes() for f in Path(tmp).rglob("*") if f.is_file()
        }
    return {"record": record, "files": files}


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    # A RayTaskError's text is a traceback: its last line is the run's own error.
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1].strip() if lines else type(e).__name__


def run_on_ray(
    core: StudyCore,
    entries: Mapping[str, Mapping[str, Any]],
    todo: List[Dict[str, Any]],
    settings: Mapping[str, Any],
    options: RayOptions,
    progress: bool,
    log: Optional[RunLog] = None,
) -> List[Tuple[Dict[str, Any], str]]:
    """Runs every planned run of ``todo`` as one Ray task (``num_cpus`` of its entry, Rust's
    thread pool sized to match), recording each in this process as it finishes (a line per run
    on ``log``). Returns the failed runs with their messages. KeyboardInterrupt cancels the
    pending tasks and propagates (the finished runs are recorded)."""
    log = log if log is not None else RunLog(len(todo), progress)
    ray = _import_ray()
    if isinstance(options.max_retries, bool) or not isinstance(options.max_retries, int) or (
        options.max_retries < 0
    ):
        raise StudyError(
            f"ray max_retries = {options.max_retries!r}: expected an integer >= 0"
        )
    study_text = Path(core.path).read_text(encoding="utf-8")
    # Absolute: a worker's working directory is not the driver's (a plugin library named by a
    # relative path is found at the same absolute path on every node).
    study_path = os.path.abspath(core.path)
    task_settings = {k: v for k, v in settings.items() if k != "policy_dir"}
    task_settings["save_policies"] = settings.get("policy_dir") is not None
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=options.address,
            runtime_env=options.runtime_env,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    failures: List[Tuple[Dict[str, Any], str]] = []
    pending: Dict[Any, Dict[str, Any]] = {}
    try:
        remote = ray.remote(run_remote)
        for p in todo:
            n = int(entries[p["optimizer"]].get("num_cpus", 1))
            ref = remote.options(
                num_cpus=n,
                max_retries=options.max_retries,
                retry_exceptions=False,
                name=f"gfsclik-run {p['optimizer']} seed {p['seed']}",
                # The thread bound of every entry point (num_cpus may ask for more CPUs).
                runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(min(n, MAX_THREADS))}},
            ).remote(study_path, study_text, entries[p["optimizer"]], p, task_settings)
            pending[ref] = p
        total, finished = len(todo), 0
        submitted = {id(p): time.perf_counter() for p in todo}
        if progress or log.enabled:
            cpus = ray.cluster_resources().get("CPU", 0)
            say(True, f"ray: {total} runs submitted to a cluster of {cpus:g} CPUs")
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                p = pending.pop(ref)
                finished += 1
                try:
                    result = ray.get(ref)
                    for rel, data in result["files"].items():
                        _write_atomically(Path(core.out) / rel, data)
                    core.record_run(result["record"])
                except (ray.exceptions.RayError, StudyError) as e:
                    message = _first_line(e)
                    failures.append((p, message))
                    say(True, f"[{finished}/{total}] FAILED: {describe(p)}: {message}")
                    log.finished += 1
                    continue
                # On a cluster a run's own time is not seen here: since submission.
                log.done(p, time.perf_counter() - submitted[id(p)])
    except BaseException:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - best effort while stopping
                pass
        raise
    finally:
        if started_here:
            ray.shutdown()
    return failures
