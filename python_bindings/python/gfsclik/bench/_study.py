"""Runs a whole study: the plan, the resume logic, the record file, the evaluation and the
leaderboard come from the Rust study runner (``gfsclik bench``, through
:class:`gfsclik._core.StudyCore`); this module only dispatches each run to its runner — plugin
runs back into Rust, ``sb3`` and ``python`` entries to :mod:`gfsclik.bench._runners` — and
hands their output back to Rust to be evaluated and recorded.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence

from gfsclik._core import StudyCore, StudyError

from ._progress import RunLog, say
from ._runners import RunOutput, run_python_optimizer, run_sb3

if TYPE_CHECKING:
    from ._executors import RayOptions

PathLike = "os.PathLike[str] | str"


class StudyInterrupted(Exception):
    """Ctrl-C during a study: the finished runs are recorded and the board was written."""

    def __init__(self, board: Dict[str, Any], message: str) -> None:
        super().__init__(message)
        self.board = board


def _output_json(output: RunOutput, out: str) -> str:
    """The output as JSON, with a saved policy's path relative to the output directory (so the
    records stay valid when the directory is moved or merged)."""
    d = output.to_dict()
    path = d["solution"].get("path")
    if path:
        try:
            d["solution"]["path"] = os.path.relpath(path, out)
        except ValueError:  # pragma: no cover - another drive on Windows
            pass
    return json.dumps(d, allow_nan=False)


def _training_scenario(p: Dict[str, Any]) -> str:
    """The scenario a run trains on: the `paper` task's own; a generated task trains on its
    training set, named by ``task`` (the runners' ``scenario`` is then unused)."""
    return str(p["scenario"]) if p["task"] == "paper" else "train"


def _run_python(
    entry: Dict[str, Any], p: Dict[str, Any], settings: Dict[str, Any], progress: bool
) -> RunOutput:
    """Trains one ``sb3`` or ``python`` run (in this process or a worker)."""
    if p["kind"] == "sb3":
        return run_sb3(
            entry["spec"],
            scenario=_training_scenario(p),
            task=p["task"],
            seed=p["seed"],
            progress=progress,
            **settings,
        )
    if p["kind"] == "python":
        return run_python_optimizer(
            entry["spec"],
            scenario=_training_scenario(p),
            task=p["task"],
            seed=p["seed"],
            budget=settings["budget"],
            config=settings["config"],
            progress=progress,
        )
    raise StudyError(  # pragma: no cover - the Rust side knows only these kinds
        f"entry {p['optimizer']!r} has unknown kind {p['kind']!r}"
    )


def _run_parallel(
    core: StudyCore,
    entries: Dict[str, Dict[str, Any]],
    todo: List[Dict[str, Any]],
    settings: Dict[str, Any],
    jobs: int,
    log: RunLog,
) -> bool:
    """Trains the Python runs in ``jobs`` worker processes while this process runs the plugin
    runs; records every run here, as it finishes (a line per run on ``log``). Returns whether
    it was interrupted."""
    import concurrent.futures as cf
    import multiprocessing

    python_runs = [p for p in todo if p["kind"] != "plugin"]
    plugin_runs = [p for p in todo if p["kind"] == "plugin"]
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futures = {
            pool.submit(_run_python, entries[p["optimizer"]], p, settings, False): p
            for p in python_runs
        }
        try:
            for p in plugin_runs:
                started = time.perf_counter()
                core.run_plugin(p["run_key"], False)
                log.done(p, time.perf_counter() - started)
            for fut in cf.as_completed(futures):
                p = futures[fut]
                output = fut.result()
                if output.stop_reason == "interrupted":
                    raise KeyboardInterrupt
                core.finish_run(p["run_key"], _output_json(output, core.out), False)
                log.done(p, float(output.wall_s))
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return False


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
    ray: "Optional[RayOptions]" = None,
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
        jobs: runs of ``sb3``/``python`` entries trained at once, each in its own process (SB3
            agents use one thread each; plugin runs and every evaluation stay in this process,
            which alone writes the records). Results do not depend on it.
        backend: ``"local"`` (this process and ``jobs`` workers) or ``"ray"``: every run is a
            Ray task on the cluster of ``ray`` (:class:`RayOptions`; default: a local Ray
            instance), this process alone writing the records; results do not depend on it.
        ray: the Ray backend's cluster address, retries and runtime environment.

    Returns:
        The leaderboard (the content of ``leaderboard.json``).

    Raises:
        StudyError: a bad study file, a corrupt record file, a failed run.
        ConfigError: a bad ``sb3`` or ``python`` entry (found when its first run starts).
        StudyInterrupted: Ctrl-C; finished runs are kept and the board is written.
        StudyRunsFailed: (Ray backend) runs that failed after Ray's retries; the others are
            recorded and the board is written.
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
    core = StudyCore(os.fspath(config), None if out is None else os.fspath(out))
    # One writer per output directory (`<out>/.lock`): a second bench on it is refused.
    core.acquire_lock()
    try:
        return _run_locked(
            core, only, report_only, progress, run_lines, save_policies, jobs, backend, ray
        )
    finally:
        core.release_lock()


def _run_locked(
    core: StudyCore,
    only: Sequence[str],
    report_only: bool,
    progress: bool,
    run_lines: bool,
    save_policies: bool,
    jobs: int,
    backend: str,
    ray: "Optional[RayOptions]",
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
    env_config = json.loads(core.config_json)
    plan: List[Dict[str, Any]] = core.plan()
    todo = [p for p in plan if not p["done"] and (not only or p["optimizer"] in only)]
    done = sum(1 for p in plan if p["done"])
    if done and not report_only:
        say(progress or run_lines, f"resuming: {done} of {len(plan)} runs already recorded")
    policy_dir = Path(core.out) / "policies" if save_policies else None
    settings = {
        "budget": core.budget,
        "config": env_config,
        "test_scenario": core.test_scenario,
        "monte_carlo_count": core.monte_carlo,
        "policy_dir": policy_dir,
    }
    interrupted = False
    failed: List[Any] = []
    if not report_only:
        completed = core.complete_records(list(only), progress)
        if completed:
            say(
                progress or run_lines,
                f"completed {completed} record(s) with their zero-shot evaluation",
            )
        log = RunLog(len(todo), run_lines)
        try:
            if backend == "ray":
                from ._executors import RayOptions, run_on_ray

                failed = run_on_ray(
                    core, entries, todo, settings, ray or RayOptions(), progress, log
                )
            elif jobs <= 1:
                for i, p in enumerate(todo):
                    say(progress, f"[{i + 1}/{len(todo)}] {p['optimizer']} on {p['scenario']} "
                        f"seed {p['seed']}")
                    started = time.perf_counter()
                    if p["kind"] == "plugin":
                        core.run_plugin(p["run_key"], progress)
                    else:
                        output = _run_python(entries[p["optimizer"]], p, settings, progress)
                        if output.stop_reason == "interrupted":
                            interrupted = True
                            break
                        core.finish_run(
                            p["run_key"], _output_json(output, core.out), progress
                        )
                    log.done(p, time.perf_counter() - started)
            else:
                interrupted = _run_parallel(core, entries, todo, settings, jobs, log)
        except KeyboardInterrupt:
            interrupted = True
    board: Dict[str, Any] = json.loads(core.report())
    if interrupted:
        raise StudyInterrupted(
            board,
            f"interrupted: finished runs are recorded in {core.out}/runs.jsonl and the board "
            "was written; run the same command again to resume",
        )
    if failed:
        from ._executors import StudyRunsFailed

        names = "; ".join(
            f"{p['optimizer']} on {p['scenario']} seed {p['seed']}: {m}" for p, m in failed
        )
        raise StudyRunsFailed(
            board,
            failed,
            f"{len(failed)} run(s) failed (the others are recorded in {core.out}/runs.jsonl and "
            f"the board was written; run the same command again to retry them): {names}",
        )
    return board


def check_study(config: "os.PathLike[str] | str", out: "Optional[os.PathLike[str] | str]" = None) -> str:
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
