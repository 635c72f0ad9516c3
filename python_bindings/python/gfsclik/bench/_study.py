"""Runs a whole study through the study crate's loop (``StudyCore.run``, the same
``Study::run_pending`` as ``gfsclik bench``): the plan, the resume logic, the record file, the
evaluation and the leaderboard are Rust's; this module picks the executor
(:mod:`gfsclik.bench._executors`: serial, ``--jobs N`` worker processes, Ray) and turns the
loop's report into the board or an exception.
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any, Dict, Optional, Sequence

from gfsclik._core import (
    DEFAULT_RUN_TIMEOUT_S,
    MAX_RUN_TIMEOUT_S,
    StudyCore,
    StudyError,
    check_integer,
)

from . import _executors
from ._executors import RayOptions, StudyRunsFailed
from ._progress import say


class StudyInterrupted(Exception):
    """Ctrl-C during a study: the finished runs are recorded and the board was written."""

    def __init__(self, board: Dict[str, Any], message: str) -> None:
        super().__init__(message)
        self.board = board


def run_study(
    config: "os.PathLike[str] | str",
    *,
    out: "Optional[os.PathLike[str] | str]" = None,
    only: Sequence[str] = (),
    report_only: bool = False,
    progress: Optional[bool] = None,
    save_policies: bool = True,
    jobs: int = 1,
    backend: str = "local",
    ray: Optional[RayOptions] = None,
    run_timeout: Optional[int] = None,
) -> Dict[str, Any]:
    """Runs every unfinished run of the study file ``config`` and writes its leaderboard.

    Args:
        config: the study file (TOML; see ``gfsclik bench --help`` and docs/STUDIES.md).
        out: output directory (default: the study's ``out``).
        only: run only these entry ids (the board still shows every entry).
        report_only: run nothing; rebuild the board from the records.
        progress: progress bars on stderr (default: if stderr is a terminal). Unless it is
            False, a line per finished run (count, time, ETA) goes to stderr too, so a study
            whose stderr is a log still shows how far it is.
        save_policies: save each RL agent on the per-step env to ``<out>/policies/``.
        jobs: runs of ``sb3``/``python`` entries trained and evaluated at once, each in its own
            process (SB3 agents use one thread each; plugin runs are started from this
            process, which alone writes the records). Results do not depend on it.
        backend: ``"local"`` (this process and ``jobs`` workers) or ``"ray"``: every run is a
            Ray task on the cluster of ``ray`` (:class:`RayOptions`; default: a local Ray
            instance), this process alone writing the records; results do not depend on it.
        ray: the Ray backend's cluster address, retries and runtime environment.
        run_timeout: the per-run time limit in seconds of a plugin library's run (default
            ``DEFAULT_RUN_TIMEOUT_S``, 4 h; 1..=``MAX_RUN_TIMEOUT_S``; docs/LIMITS.md), as
            ``gfsclik bench --run-timeout``. Every such run executes in a process of its own
            (on Ray, on its worker); a crash of that process, or a run still going at the limit
            (its process is then killed), is a failed run. A bundled optimizer's runs execute
            where the executor puts them.

    Returns:
        The leaderboard (the content of ``leaderboard.json``).

    Raises:
        StudyError: a bad study file, a corrupt record file; with ``report_only``, no record
            file (nothing is written).
        ConfigError: a bad ``sb3`` or ``python`` entry (found when its first run starts).
        StudyInterrupted: Ctrl-C; finished runs are kept and the board is written.
        StudyRunsFailed: runs that failed (their runner or evaluation raised, a plugin
            library's process crashed or exceeded ``run_timeout``, or, on Ray, their worker
            kept dying after Ray's retries); each is a failure line of
            ``runs.jsonl``, retried on resume; the others are recorded and the board is
            written.
    """
    run_lines = progress is not False
    if progress is None:
        progress = sys.stderr.isatty()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise StudyError(f"jobs = {jobs!r}: expected an integer >= 1")
    if backend not in ("local", "ray"):
        raise StudyError(f"backend = {backend!r}: expected \"local\" or \"ray\"")
    if backend == "ray" and jobs != 1:
        raise StudyError(
            f"jobs = {jobs} with backend \"ray\": expected 1 (Ray schedules the runs on the "
            "cluster's CPUs)"
        )
    if ray is not None and backend != "ray":
        raise StudyError(f"Ray options {ray!r} given with backend {backend!r}: expected \"ray\"")
    run_timeout_s = DEFAULT_RUN_TIMEOUT_S
    if run_timeout is not None:
        run_timeout_s = check_integer("run_timeout", run_timeout, 1, MAX_RUN_TIMEOUT_S, StudyError)
    core = StudyCore(os.fspath(config), None if out is None else os.fspath(out))
    if report_only:
        # Nothing to report from: an error, before the output directory is made or written.
        core.require_records()
    # One writer per output directory (`<out>/.lock`): a second bench on it is refused.
    core.acquire_lock()
    try:
        return _run_locked(
            core, only, report_only, progress, run_lines, save_policies, jobs, backend, ray,
            run_timeout_s,
        )
    finally:
        core.release_lock()


def _executor(
    core: StudyCore,
    entries: Dict[str, Dict[str, Any]],
    settings: Dict[str, Any],
    progress: bool,
    jobs: int,
    backend: str,
    ray: Optional[RayOptions],
    run_timeout_s: int,
) -> _executors.Executor:
    if backend == "ray":
        options = ray or RayOptions()
        return _executors.ray(core, entries, settings, options, progress, run_timeout_s)
    if jobs > 1:
        return _executors.pool(core, entries, settings, jobs, run_timeout_s)
    return _executors.serial(core, entries, settings, progress, run_timeout_s)


def _run_locked(
    core: StudyCore,
    only: Sequence[str],
    report_only: bool,
    progress: bool,
    run_lines: bool,
    save_policies: bool,
    jobs: int,
    backend: str,
    ray: Optional[RayOptions],
    run_timeout_s: int,
) -> Dict[str, Any]:
    """The body of :func:`run_study`, holding the output directory's lock."""
    entries = {e["id"]: e for e in core.entries()}
    for o in only:
        if o not in entries:
            raise StudyError(
                f"only = {o!r}: no such entry; expected one of {', '.join(entries)}"
            )
    foreign = core.foreign_records()
    if foreign:
        say(True, f"note: {foreign} record(s) in {core.out}/runs.jsonl belong to no run of this "
            "study (an older study file?): kept, but left off the board")
    plan = core.plan()
    done = sum(1 for p in plan if p["done"])
    if done and not report_only:
        say(progress or run_lines, f"resuming: {done} of {len(plan)} runs already recorded")
    settings = {
        "budget": core.budget,
        "config": json.loads(core.config_json),
        "test_scenario": core.test_scenario,
        "monte_carlo_count": core.monte_carlo,
        "save_policies": save_policies,
    }
    result: Dict[str, Any] = {"ran": 0, "interrupted": False, "failed": []}
    if not report_only:
        try:
            completed = core.complete_records(list(only), progress)
            if completed:
                say(
                    progress or run_lines,
                    f"completed {completed} record(s) with their zero-shot evaluation",
                )
            executor = _executor(
                core, entries, settings, progress, jobs, backend, ray, run_timeout_s
            )
            result = core.run(executor, list(only), lambda line: say(run_lines, line))
        except KeyboardInterrupt:
            result["interrupted"] = True
    board: Dict[str, Any] = json.loads(core.report())
    if result["interrupted"]:
        raise StudyInterrupted(
            board,
            f"interrupted: finished runs are recorded in {core.out}/runs.jsonl and the board "
            "was written; run the same command again to resume",
        )
    if result["failed"]:
        failed = [(f, str(f["error"])) for f in result["failed"]]
        names = "; ".join(
            f"{f['optimizer']} on {f['scenario']} seed {f['seed']}: {m}" for f, m in failed
        )
        raise StudyRunsFailed(
            board,
            failed,
            f"{len(failed)} run(s) failed (the others are recorded in {core.out}/runs.jsonl and "
            f"the board was written; run the same command again to retry them): {names}",
        )
    return board


def check_study(
    config: "os.PathLike[str] | str", out: "Optional[os.PathLike[str] | str]" = None
) -> str:
    """Fails with StudyError unless the board in the output directory is current."""
    core = StudyCore(os.fspath(config), None if out is None else os.fspath(out))
    return str(core.check())


def compare_studies(
    config: "os.PathLike[str] | str",
    out: "os.PathLike[str] | str",
    other: "os.PathLike[str] | str",
) -> str:
    """Fails with StudyError unless the records and board in ``out`` equal those in ``other``."""
    core = StudyCore(os.fspath(config), os.fspath(out))
    return str(core.compare(os.fspath(other)))
