"""The leaderboard check of a pull request (run by scripts/board_pr.sh; see CONTRIBUTING.md).

Works out which entries of a study file are new or changed against a git revision BASE, runs
only those into a scratch copy of the study's output directory (the committed records are copied
there first, so recorded runs resume), writes their board rows as Markdown, and fails unless the
committed board is current (`python -m gfsclik.bench --check`).

An entry is *new or changed* when one of its planned runs has a run key that BASE's version of
the study file does not plan: the keys hash everything that determines a run's result (the
entry's table, the effective configuration, budget, seeds, tasks, the env and fitness versions),
so this compares the studies as parsed by the study crate, not their text (a comment or a
reordering changes nothing). An entry whose optimizer's code changed since BASE (a bundled
plugin's crate `optimizers/<name>/`, a plugin library file in the repository, or a Python
factory's module file) keeps its run keys, so it is re-run from scratch in the scratch copy and
its fresh records are compared with the committed ones.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
from typing import Dict, List, Optional, Set, Tuple

try:
    from gfsclik._core import GfsClikError, StudyCore
except ImportError as e:  # the script runs the study crate through the installed package
    sys.exit(f"error: {sys.executable} cannot import gfsclik ({e}): run `bash scripts/python_env.sh` "
             "or set PYTHON to an interpreter that has it")

BUNDLED = {"ga": "optimizers/ga/", "cmaes": "optimizers/cmaes/", "random": "optimizers/random/"}

#: The fields of a record that a re-run must reproduce (timing and provenance aside).
RESULT_FIELDS = ("curve", "solution", "evaluation", "episodes", "stop_reason")


def _git(root: pathlib.Path, *args: str) -> subprocess.CompletedProcess:  # type: ignore[type-arg]
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True)


def _keys(core: StudyCore) -> Dict[str, Set[str]]:
    out: Dict[str, Set[str]] = {}
    for p in core.plan():
        out.setdefault(p["optimizer"], set()).add(p["run_key"])
    return out


def _code_paths(entry: dict, study_dir: pathlib.Path, root: pathlib.Path) -> List[str]:  # type: ignore[type-arg]
    """Repository paths (files, or directories ending in `/`) holding an entry's optimizer."""
    spec = entry["spec"]
    paths: List[str] = []
    if entry["kind"] == "plugin":
        plugin = spec.get("plugin") or entry["id"]
        if plugin in BUNDLED:
            paths.append(BUNDLED[plugin])
        elif "/" in plugin or plugin.endswith((".so", ".dylib", ".dll")):
            lib = (study_dir / plugin).resolve()
            if lib.is_relative_to(root):
                paths.append(lib.relative_to(root).as_posix())
    elif entry["kind"] == "python":
        module = str(spec.get("factory", "")).partition(":")[0].replace(".", "/")
        bases = ["", "python_bindings/python/"]
        if study_dir.is_relative_to(root) and study_dir != root:
            bases.append(study_dir.relative_to(root).as_posix() + "/")
        if module:
            paths += [f"{base}{module}{suffix}" for base in bases for suffix in (".py", "/__init__.py")]
    return paths


def _touched(paths: List[str], changed: Set[str]) -> List[str]:
    return sorted(
        f for f in changed for p in paths if (f.startswith(p) if p.endswith("/") else f == p)
    )


def _records(path: pathlib.Path) -> List[dict]:  # type: ignore[type-arg]
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def board_rows(markdown: str, ids: List[str]) -> str:
    """The rows of `ids` in a LEADERBOARD.md, under their section headings and table headers
    (the board's own rendering, cut down; nothing is re-rendered here)."""
    out: List[str] = []
    heading: Optional[str] = None
    header: List[str] = []
    emitted_heading = emitted_header = False
    prev_table = False
    lines = markdown.splitlines()
    for i, line in enumerate(lines):
        table = line.startswith("|")
        if line.startswith("## "):  # a board section: nested under this summary's headings
            heading, emitted_heading = "#" + line, False
        elif table and not prev_table:
            header = [line, lines[i + 1]] if i + 1 < len(lines) else [line]
            emitted_header = False
        elif table and any(
            cell.strip().startswith(f"**{i_}**") for cell in line.split("|")[1:3] for i_ in ids
        ):
            if not emitted_heading and heading:
                out += ["", heading, ""]
                emitted_heading = True
            if not emitted_header:
                out += header
                emitted_header = True
            out.append(line)
        if not table and prev_table:
            emitted_header = False
        prev_table = table
    return "\n".join(out).strip("\n")


def _base_keys(
    root: pathlib.Path, base: str, study: pathlib.Path, rel: str
) -> Dict[str, Set[str]]:
    """The run keys of each entry of the study file as it was at ``base`` (none if it did not
    exist or does not load)."""
    base_text = _git(root, "show", f"{base}:{rel}")
    if base_text.returncode != 0:
        print(f"note: {rel} does not exist at {base}: every entry is new")
        return {}
    try:
        return _keys(StudyCore.from_text(str(study), base_text.stdout))
    except GfsClikError as e:
        print(f"note: {rel} at {base} does not load ({e}): every entry counts as changed")
        return {}


def _reasons(
    entries: Dict[str, dict],  # type: ignore[type-arg]
    head_keys: Dict[str, Set[str]],
    base_keys: Dict[str, Set[str]],
    study: pathlib.Path,
    root: pathlib.Path,
    changed_files: Set[str],
) -> Tuple[Dict[str, str], Dict[str, List[str]]]:
    """Why each new or changed entry runs, and the entries whose code alone changed (their
    records are dropped and run again) with the changed files."""
    reasons: Dict[str, str] = {}
    rerun: Dict[str, List[str]] = {}
    for id_, keys in head_keys.items():
        if id_ not in base_keys:
            reasons[id_] = "new entry"
        elif keys - base_keys[id_]:
            reasons[id_] = f"changed: {len(keys - base_keys[id_])} of its {len(keys)} runs have new run keys"
        else:
            touched = _touched(_code_paths(entries[id_], study.parent, root), changed_files)
            if touched:
                reasons[id_] = "its optimizer's code changed (" + ", ".join(touched[:3]) + ")"
                rerun[id_] = touched
    return reasons, rerun


def _drop_rerun_records(
    scratch: pathlib.Path, committed: Dict[str, dict], rerun: Dict[str, List[str]],  # type: ignore[type-arg]
    head_keys: Dict[str, Set[str]],
) -> None:
    """Drops the records of the entries in ``rerun`` (their keys did not change) so they run
    again."""
    keep = [r for r in committed.values()
            if not (r["optimizer"] in rerun and r["run_key"] in head_keys[r["optimizer"]])]
    (scratch / "runs.jsonl").write_text(
        "".join(json.dumps(r) + "\n" for r in keep), encoding="utf-8")


def _differing_records(
    after: List[dict], committed: Dict[str, dict], rerun: Dict[str, List[str]],  # type: ignore[type-arg]
) -> List[str]:
    """An error line per rerun entry whose fresh records differ from the committed ones."""
    lines = []
    for i in rerun:
        fresh = {r["run_key"]: r for r in after if r["optimizer"] == i}
        differ = sorted(
            k for k, r in fresh.items()
            if k in committed and any(r.get(f) != committed[k].get(f) for f in RESULT_FIELDS)
        )
        if differ:
            lines.append(f"`{i}`: {len(differ)} committed record(s) differ from a fresh run of "
                         "the changed code: delete its records, run it again and commit them")
    return lines


def _run_entries(
    root: pathlib.Path,
    study: pathlib.Path,
    out_dir: pathlib.Path,
    jobs: int,
    ids: List[str],
    reasons: Dict[str, str],
    rerun: Dict[str, List[str]],
    head_keys: Dict[str, Set[str]],
) -> Tuple[Optional[int], int, List[str]]:
    """Runs the entries ``ids`` alone into a scratch copy of the output directory. Returns the
    exit status when the study run failed (else None), the check's status and the summary's
    lines."""
    summary: List[str] = []
    status = 0
    with tempfile.TemporaryDirectory(prefix="board-pr-") as tmp:
        scratch = pathlib.Path(tmp) / "out"
        if out_dir.is_dir():
            shutil.copytree(out_dir, scratch, ignore=shutil.ignore_patterns(".lock", "policies"))
        else:
            scratch.mkdir()
        committed = {r["run_key"]: r for r in _records(scratch / "runs.jsonl")}
        if rerun:
            _drop_rerun_records(scratch, committed, rerun, head_keys)
        before = {r["run_key"] for r in _records(scratch / "runs.jsonl")}
        cmd = [sys.executable, "-m", "gfsclik.bench", "--config", str(study), "--out",
               str(scratch), "--no-progress", "--no-policies", "--jobs", str(jobs)]
        for i in ids:
            cmd += ["--only", i]
        print("running: python", " ".join(cmd[1:]), flush=True)
        run = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
        sys.stderr.write(run.stderr)
        after = _records(scratch / "runs.jsonl")
        done: Dict[str, int] = {}
        for r in after:
            if r["run_key"] not in before:
                done[r["optimizer"]] = done.get(r["optimizer"], 0) + 1
        summary += ["| entry | why | runs | run now | recorded before |", "|---|---|---|---|---|"]
        for i in ids:
            n = len(head_keys[i])
            summary.append(
                f"| `{i}` | {reasons[i]} | {n} | {done.get(i, 0)} | {n - done.get(i, 0)} |")
        ran = ", ".join(f"{k}: {v}" for k, v in sorted(done.items())) or "none"
        print(f"runs done now: {ran}")
        if run.returncode != 0:
            print(run.stdout)
            print(f"error: the study run failed (exit status {run.returncode})", file=sys.stderr)
            return run.returncode, status, summary
        for line in _differing_records(after, committed, rerun):
            status = 1
            print("error: " + line.replace("`", ""), file=sys.stderr)
            summary += ["", "**" + line + "**"]
        rows = board_rows((scratch / "LEADERBOARD.md").read_text(encoding="utf-8"), ids)
        summary += ["", "### Their rows (from a board of the committed records and these runs)",
                    rows or "(no rows)"]
    return None, status, summary


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/board_pr.sh", description=__doc__.split("\n\n")[0])
    ap.add_argument("base", metavar="BASE", help="the git revision to compare with (a PR's base)")
    ap.add_argument("--study", default="studies/leaderboard.toml", metavar="FILE",
                    help="the study file (default studies/leaderboard.toml)")
    ap.add_argument("--jobs", type=int, default=1, metavar="N",
                    help="passed to python -m gfsclik.bench")
    args = ap.parse_args(argv)

    root = pathlib.Path(_git(pathlib.Path.cwd(), "rev-parse", "--show-toplevel").stdout.strip())
    if not root.is_dir() or not str(root):
        print("error: not in a git repository", file=sys.stderr)
        return 2
    study = (pathlib.Path.cwd() / args.study).resolve()
    rel = study.relative_to(root).as_posix()
    if _git(root, "rev-parse", "--verify", "--quiet", f"{args.base}^{{commit}}").returncode != 0:
        print(f"error: BASE {args.base!r} is not a commit of this repository", file=sys.stderr)
        return 2
    try:
        head = StudyCore(str(study))
    except GfsClikError as e:
        print(f"error: {rel}: {e}", file=sys.stderr)
        return 1
    entries = {e["id"]: e for e in head.entries()}
    head_keys = _keys(head)

    base_keys = _base_keys(root, args.base, study, rel)
    diff = _git(root, "diff", "--name-only", args.base, "--")
    reasons, rerun = _reasons(entries, head_keys, base_keys, study, root, set(diff.stdout.split()))
    ids = [i for i in entries if i in reasons]

    summary: List[str] = [f"## Board check of `{rel}` against `{args.base}`", ""]
    status = 0
    if not ids:
        message = f"no new or changed entries in {rel} against {args.base}: nothing to run"
        print(message)
        summary.append(message + ".")
    else:
        print(f"new or changed entries in {rel} against {args.base}: {', '.join(ids)}")
        failed, status, lines = _run_entries(
            root, study, pathlib.Path(head.out), args.jobs, ids, reasons, rerun, head_keys
        )
        if failed is not None:
            return failed
        summary += lines
    check = subprocess.run(
        [sys.executable, "-m", "gfsclik.bench", "--config", str(study), "--check"],
        cwd=root, capture_output=True, text=True,
    )
    verdict = ("the committed board is current" if check.returncode == 0 else
               "the committed board is NOT current: regenerate it and commit the output directory")
    summary += ["", f"`--check`: {verdict}.", "", "```", (check.stdout + check.stderr).strip(), "```"]
    if check.returncode != 0:
        status = 1
    text = "\n".join(summary) + "\n"
    target = os.environ.get("GITHUB_STEP_SUMMARY")
    if target:
        with open(target, "a", encoding="utf-8") as f:
            f.write(text)
        print(f"summary written to $GITHUB_STEP_SUMMARY ({target})")
    else:
        sys.stdout.write(text)
    print(verdict)
    return status


if __name__ == "__main__":
    sys.exit(main())
