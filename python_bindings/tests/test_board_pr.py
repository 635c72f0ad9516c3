"""scripts/board_pr.sh, the pull-request check of the board, on a throwaway git repository with a
tiny study: a branch that adds one entry runs that entry alone and prints its rows; a branch whose
study file changed only in text runs nothing and says so; the committed board's `--check`
decides the exit status; the rows go to $GITHUB_STEP_SUMMARY when it is set."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
from typing import Dict, Optional

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "board_pr.sh"

STUDY = """\
name = "tiny"
out = "../board"
seeds = 1
budget = 20
tasks = ["paper"]
monte_carlo = 2

[[optimizers]]
id = "ga"
kind = "plugin"
plugin = "ga"
"""

NEW_ENTRY = """
[[optimizers]]
id = "random"
kind = "plugin"
plugin = "random"
"""


def _env(summary: Optional[pathlib.Path] = None) -> Dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("GIT_", "GITHUB_")) and k != "PYTHONPATH"}
    env.update(PYTHON=sys.executable, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@example.invalid",
               GIT_COMMITTER_NAME="t", GIT_COMMITTER_EMAIL="t@example.invalid")
    if summary is not None:
        env["GITHUB_STEP_SUMMARY"] = str(summary)
    return env


def _git(repo: pathlib.Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=repo, env=_env(), check=True, capture_output=True,
                          text=True).stdout.strip()


def _bench(repo: pathlib.Path) -> None:
    subprocess.run([sys.executable, "-m", "gfsclik.bench", "--config", "studies/tiny.toml",
                    "--no-progress"], cwd=repo, env=_env(), check=True, capture_output=True)


def _script(repo: pathlib.Path, base: str, summary: Optional[pathlib.Path] = None
            ) -> subprocess.CompletedProcess:  # type: ignore[type-arg]
    return subprocess.run(["bash", str(SCRIPT), "--study", "studies/tiny.toml", base], cwd=repo,
                          env=_env(summary), capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """A repository whose main branch has the tiny study and its current board, committed."""
    root = tmp_path_factory.mktemp("board-pr") / "repo"
    (root / "studies").mkdir(parents=True)
    (root / "studies" / "tiny.toml").write_text(STUDY, encoding="utf-8")
    (root / ".gitignore").write_text(".lock\npolicies/\n", encoding="utf-8")
    _git(root, "init", "-q", "-b", "main")
    _bench(root)
    _git(root, "add", "-A")
    _git(root, "commit", "-q", "-m", "a tiny study and its board")
    return root


def test_unchanged_entries_run_nothing(repo: pathlib.Path) -> None:
    """A branch that only reorders text of the study file (a comment) plans the same runs."""
    _git(repo, "checkout", "-q", "-B", "comment", "main")
    study = repo / "studies" / "tiny.toml"
    study.write_text("# the tiny study of the test\n" + STUDY, encoding="utf-8")
    _git(repo, "commit", "-q", "-am", "a comment")
    proc = _script(repo, "main")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "no new or changed entries in studies/tiny.toml against main: nothing to run" in proc.stdout
    assert "running:" not in proc.stdout
    assert "the committed board is current" in proc.stdout


def test_a_new_entry_runs_alone_and_its_rows_are_printed(repo: pathlib.Path,
                                                         tmp_path: pathlib.Path) -> None:
    _git(repo, "checkout", "-q", "-B", "new-entry", "main")
    study = repo / "studies" / "tiny.toml"
    study.write_text(STUDY + NEW_ENTRY, encoding="utf-8")
    _git(repo, "commit", "-q", "-am", "a new entry, its records not committed")
    records = (repo / "board" / "runs.jsonl").read_bytes()

    proc = _script(repo, "main")
    out = proc.stdout
    assert "new or changed entries in studies/tiny.toml against main: random\n" in out, out
    assert "runs done now: random: 1\n" in out, out  # the GA's run is recorded: not run again
    assert "| `random` | new entry | 1 | 1 | 0 |" in out
    rows = out[out.index("### Their rows"):]
    assert "### Task `paper`" in rows and "| **random**: plugin `random` | 1 |" in rows, rows
    assert "**ga**" not in rows, rows
    # the board committed on this branch lacks the new entry: the check fails, naming it stale
    assert proc.returncode == 1, out + proc.stderr
    assert "the committed board is NOT current" in out and "is stale" in out
    assert (repo / "board" / "runs.jsonl").read_bytes() == records  # ran in a scratch copy

    # the contributor regenerates the board and commits it: nothing left to run, the check passes
    _bench(repo)
    _git(repo, "add", "-A")
    _git(repo, "commit", "-q", "-m", "the board with the new entry")
    summary = tmp_path / "summary.md"
    proc = _script(repo, "main", summary)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "runs done now: none" in proc.stdout
    assert "summary written to $GITHUB_STEP_SUMMARY" in proc.stdout
    text = summary.read_text(encoding="utf-8")
    assert "| `random` | new entry | 1 | 0 | 1 |" in text
    assert "| **random**: plugin `random` | 1 |" in text and "**ga**" not in text
    assert "the committed board is current" in text


def test_a_changed_entry_counts_and_a_bad_base_is_refused(repo: pathlib.Path) -> None:
    """A changed configuration is a changed entry (new run keys); BASE must be a commit."""
    _git(repo, "checkout", "-q", "-B", "changed", "main")
    study = repo / "studies" / "tiny.toml"
    study.write_text(STUDY + 'config = { population_size = 10 }\n', encoding="utf-8")
    proc = _script(repo, "main")  # uncommitted: the working tree's study file is what counts
    assert "new or changed entries in studies/tiny.toml against main: ga\n" in proc.stdout
    assert "| `ga` | changed: 1 of its 1 runs have new run keys | 1 | 1 | 0 |" in proc.stdout
    assert proc.returncode == 1  # the committed board was made from the old entry
    _git(repo, "checkout", "-q", "--", "studies/tiny.toml")
    bad = _script(repo, "no-such-revision")
    assert bad.returncode == 2 and "is not a commit of this repository" in bad.stderr


FACTORY = """\
import numpy as np


class Walk:
    def __init__(self, lower, upper, integer, seed, config):
        self.lower, self.upper, self.integer = lower, upper, integer
        self.rng = np.random.default_rng(seed)

    def ask(self):
        x = self.lower + (self.upper - self.lower) * self.rng.random((4, self.lower.size)) * SCALE
        x[:, self.integer] = np.round(x[:, self.integer])
        return x

    def tell(self, fitness):
        pass


SCALE = 1.0
"""

PYTHON_ENTRY = """
[[optimizers]]
id = "walk"
kind = "python"
factory = "my_walk:Walk"
"""


def test_an_entry_whose_code_changed_is_run_again_and_compared(
    tmp_path: pathlib.Path,
) -> None:
    """Its run keys stay, so the script re-runs it in the scratch copy: a change that leaves the
    results (a comment) passes; one that changes them fails, naming the entry."""
    root = tmp_path / "repo"
    (root / "studies").mkdir(parents=True)
    (root / "studies" / "tiny.toml").write_text(STUDY + PYTHON_ENTRY, encoding="utf-8")
    (root / "my_walk.py").write_text(FACTORY, encoding="utf-8")
    (root / ".gitignore").write_text(".lock\npolicies/\n__pycache__/\n", encoding="utf-8")
    _git(root, "init", "-q", "-b", "main")
    _bench(root)
    _git(root, "add", "-A")
    _git(root, "commit", "-q", "-m", "a study with a Python entry")

    (root / "my_walk.py").write_text("# a comment\n" + FACTORY, encoding="utf-8")
    proc = _script(root, "main")
    assert "against main: walk\n" in proc.stdout, proc.stdout + proc.stderr
    assert "| `walk` | its optimizer's code changed (my_walk.py) | 1 | 1 | 0 |" in proc.stdout
    assert proc.returncode == 0, proc.stdout + proc.stderr  # same results: the board stands

    (root / "my_walk.py").write_text(FACTORY.replace("SCALE = 1.0", "SCALE = 0.5"))
    proc = _script(root, "main")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert ("walk: 1 committed record(s) differ from a fresh run of the changed code"
            in proc.stderr), proc.stderr
