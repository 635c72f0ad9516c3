"""The Python runner's text board reads exactly like `gfsclik bench`'s (one renderer, the study
crate's `report::board_text`), and one number formatter (the study crate's `text::num`,
reached as `gfsclik._core.format_number`)."""

from __future__ import annotations

import pathlib
import subprocess
import sys

from gfsclik import _core

STUDY = """\
name = "fmt"
seeds = 2
budget = 20
monte_carlo = 2

[config]
fitness = { position_error_limit_m = 0.01 }   # every run pays the 10^15 penalty

[[optimizers]]
id = "random"
kind = "plugin"
"""


def test_format_number_is_the_rust_formatter() -> None:
    assert _core.format_number(6.50001e15) == "6.50001e15"  # Python's .6g: 6.50001e+15
    assert _core.format_number(73.012345678) == "73.0123"
    assert _core.format_number(0.0) == "0"


def test_python_and_cli_boards_print_the_same_text(tmp_path: pathlib.Path, cli: pathlib.Path) -> None:
    study = tmp_path / "fmt.toml"
    study.write_text(STUDY)
    run = subprocess.run(
        [str(cli), "bench", "--config", str(study), "--no-progress"],
        capture_output=True, text=True, check=True,
    )
    rust = subprocess.run(
        [str(cli), "bench", "--config", str(study), "--report-only", "--no-progress"],
        capture_output=True, text=True, check=True,
    ).stdout
    python = subprocess.run(
        [sys.executable, "-m", "gfsclik.bench", "--config", str(study), "--report-only",
         "--no-progress"],
        capture_output=True, text=True, check=True,
    ).stdout
    board = python.split("\n\n")[0]
    # Every run pays a penalty on every instance: no clean instance, so no ranking, and the
    # board says why.
    assert "not ranked: no instance that neither it nor plain CLIK violates" in board, board
    assert rust.startswith(board), f"--- rust\n{rust}\n--- python\n{python}\n{run.stdout}"
