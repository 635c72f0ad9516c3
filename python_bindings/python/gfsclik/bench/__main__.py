"""``python -m gfsclik.bench``: run a comparison study and write its leaderboard."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, List, Optional

from gfsclik import _core
from gfsclik._core import (
    DEFAULT_RUN_TIMEOUT_S,
    MAX_RUN_TIMEOUT_S,
    GfsClikError,
    StudyError,
    check_integer,
)

from ._executors import StudyRunsFailed
from ._study import StudyInterrupted, check_study, compare_studies, run_study

DESCRIPTION = """\
Run a comparison study and write its leaderboard. A study is optimizers x seeds x benchmark
tasks at one budget counted in closed-loop episodes: one GA or CMA-ES evaluation of one
instance, one RL step on GfsClik-v0 (one step is one episode), or one whole episode of
GfsClikSchedule-v0 each cost one unit, so evolution and RL compare at equal cost (wall time is
reported too). Each run trains on its task's training set; its solution (best genome, or the RL
agent's final deterministic policy) is scored against plain CLIK on the task's held-out set
(on `paper`: the testing scenario and the Monte Carlo set), which the board ranks on.

This runs every entry: `plugin` entries (GA, CMA-ES, random search, plugin libraries; the same
code and results as `gfsclik bench`), `sb3` entries (stable-baselines3 agents) and `python`
entries (Python ask/tell optimizers such as pycma). As in `gfsclik bench`, each run of a plugin
library executes in a process of its own, under the per-run time limit (--run-timeout)."""

_OUTPUT = """\
output directory (the study's `out`, or --out):
  runs.jsonl        one JSON record per finished run (entry, effective config, seed, env and
                    fitness versions, anytime curve, best genome or policy, evaluation, wall
                    time); rewritten atomically after each run. A killed study resumes where it
                    stopped: finished runs (found by key) are not redone. A run that fails (an
                    error, a plugin library's crash, or the per-run time limit, --run-timeout)
                    is a failure line there: the other runs go on, the board shows it, the exit
                    status is 1, and the next run of the command retries it.
  leaderboard.json  every metric: median and quartiles over seeds, rank-sum test against the
                    reference entry, anytime curves, per-seed results
  LEADERBOARD.md    the board with provenance (env/fitness version, config hash, commit)
  convergence-<task>.svg / .png   median best training J against episodes, per task
  controllers/      the median run's controller sheet of each genome entry
  policies/         the RL agents trained on GfsClikSchedule-v0 (SB3 .zip)
"""

_EXAMPLES = """\
Every random draw comes from the run seed: the same study gives the same records and board
(wall times aside). docs/STUDIES.md has a worked example of adding an optimizer.

examples:
  python -m gfsclik.bench --config studies/leaderboard.toml
  python -m gfsclik.bench --config studies/ci.toml --out target/a --only pycma
  python -m gfsclik.bench --config studies/leaderboard.toml --check
  python -m gfsclik.bench --config studies/ci.toml --out target/b --compare target/a
  python -m gfsclik.bench --config studies/ci.toml --backend ray --ray-address auto
"""

#: The study file's schema is the Rust study crate's one annotated example (``gfsclik bench
#: --help`` and docs/STUDIES.md show the same text).
EPILOG = (
    _OUTPUT
    + "\nstudy file (TOML; every key, docs/STUDIES.md):\n"
    + "".join(f"  {line}\n" for line in _core.STUDY_FILE_EXAMPLE.splitlines())
    + "\n"
    + _EXAMPLES
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m gfsclik.bench",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", required=True, metavar="FILE", help="the study file (TOML)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: the study's `out`)")
    p.add_argument(
        "--only", action="append", default=[], metavar="ID",
        help="run only this entry (repeatable); the board still shows every entry",
    )
    p.add_argument(
        "--report-only", action="store_true",
        help="run nothing: rebuild the board from the records there are",
    )
    p.add_argument(
        "--check", action="store_true",
        help="run nothing: fail unless the board was made by this code (env and fitness "
        "versions) from this study file (config hash), with every run recorded",
    )
    p.add_argument(
        "--compare", metavar="DIR",
        help="after running, fail unless the records and board equal those in DIR (wall times "
        "and commit aside): the determinism check",
    )
    p.add_argument(
        "--jobs", type=int, default=1, metavar="N",
        help="train up to N sb3/python runs at once, each in its own process (default 1; "
        "results do not depend on it)",
    )
    p.add_argument(
        "--run-timeout", metavar="SECONDS",
        help="the per-run time limit of a plugin library's run, which executes in a process of "
        "its own: a run still going after this many seconds is ended and recorded as failed "
        f"(default {DEFAULT_RUN_TIMEOUT_S}, 4 h; at most {MAX_RUN_TIMEOUT_S}, 30 days; "
        "docs/LIMITS.md)",
    )
    p.add_argument(
        "--backend", choices=("local", "ray"), default="local",
        help="where the runs execute: `local` (this process, and --jobs workers) or `ray` (one "
        "Ray task per run on a Ray cluster; needs `pip install 'gfsclik[ray]'`). Results do "
        "not depend on it",
    )
    p.add_argument(
        "--ray-address", metavar="ADDR",
        help="with --backend ray: `auto` or HOST:PORT joins a running cluster (`ray start`); "
        "default: a local Ray instance started for the study",
    )
    p.add_argument(
        "--ray-retries", type=int, default=2, metavar="N",
        help="with --backend ray: times a run whose worker or node died is retried before it "
        "is reported failed (default 2)",
    )
    p.add_argument(
        "--ray-runtime-env", metavar="JSON",
        help="with --backend ray: the job's Ray runtime environment as JSON, e.g. "
        "'{\"pip\": [\"/shared/gfsclik-0.1.0-cp311-linux_x86_64.whl\"]}' when the nodes "
        "lack the package (docs/STUDIES.md)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    p.add_argument(
        "--no-policies", action="store_true",
        help="do not save the RL agents of GfsClikSchedule-v0 runs to <out>/policies/",
    )
    return p


def _board_text(board: dict) -> str:  # type: ignore[type-arg]
    """The short board `gfsclik bench` prints, rendered by the same Rust code."""
    return _core.board_text(json.dumps(board))


def _run_timeout(text: Optional[str]) -> Optional[int]:
    """``--run-timeout`` checked by the package's one integer rule (the range of ``gfsclik
    bench --run-timeout``); ``None`` when it is not given."""
    if text is None:
        return None
    value: Any = text
    try:
        value = int(text)
    except ValueError:
        pass  # named as given
    try:
        return check_integer("--run-timeout", value, 1, MAX_RUN_TIMEOUT_S, StudyError)
    except StudyError as e:
        _parser().error(str(e))


def main(argv: Optional[List[str]] = None) -> int:
    args = _parser().parse_args(argv)
    run_timeout = _run_timeout(args.run_timeout)
    try:
        if args.check:
            if args.only or args.report_only or args.compare:
                _parser().error("--check runs nothing: it takes only --config and --out")
            sys.stdout.write(check_study(args.config, args.out))
            return 0
        ray_options = None
        if args.backend == "ray":
            from ._executors import RayOptions

            runtime_env = None
            if args.ray_runtime_env is not None:
                try:
                    runtime_env = json.loads(args.ray_runtime_env)
                except ValueError as e:
                    _parser().error(f"--ray-runtime-env is not JSON: {e}")
                if not isinstance(runtime_env, dict):
                    _parser().error("--ray-runtime-env: expected a JSON object")
            ray_options = RayOptions(
                address=args.ray_address, max_retries=args.ray_retries, runtime_env=runtime_env
            )
        elif args.ray_address or args.ray_runtime_env or args.ray_retries != 2:
            _parser().error("--ray-address, --ray-retries and --ray-runtime-env need --backend ray")
        try:
            board = run_study(
                args.config,
                out=args.out,
                only=args.only,
                report_only=args.report_only,
                progress=False if args.no_progress else None,
                save_policies=not args.no_policies,
                jobs=args.jobs,
                backend=args.backend,
                ray=ray_options,
                run_timeout=run_timeout,
            )
        except StudyInterrupted as e:
            sys.stdout.write(_board_text(e.board))
            sys.stderr.write(f"{e}\n")
            return 130
        except StudyRunsFailed as e:
            sys.stdout.write(_board_text(e.board))
            sys.stderr.write(f"error: {e}\n")
            return 1
        sys.stdout.write(_board_text(board))
        out = args.out
        if out is None:
            from gfsclik._core import StudyCore

            out = StudyCore(args.config).out
        sys.stdout.write(f"\nleaderboard.json, LEADERBOARD.md and the figures in {out}\n")
        if args.compare:
            sys.stdout.write(compare_studies(args.config, out, args.compare))
        return 0
    except GfsClikError as e:
        sys.stderr.write(f"error: {e}\n")
        return 1


if __name__ == "__main__":
    sys.exit(main())
