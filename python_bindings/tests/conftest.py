"""Shared fixtures of the Python test suite."""

from __future__ import annotations

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo_root() -> pathlib.Path:
    """The repository root (where the workspace Cargo.toml is)."""
    return REPO


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The release build of the `gfsclik` CLI (built by scripts/test.sh before pytest runs)."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "gfsclik"
    if not exe.exists():
        pytest.fail(f"{exe} not built: run `cargo build --release` (scripts/test.sh does)")
    return exe


def pytest_terminal_summary(terminalreporter) -> None:  # type: ignore[no-untyped-def]
    """After a run of test_docs.py: its blocks per file, run and skipped, with the skip reasons."""
    import sys

    docblocks = sys.modules.get("docblocks")
    if docblocks is not None and docblocks.RESULTS:
        terminalreporter.write_sep("-", "documentation blocks (test_docs.py)")
        terminalreporter.write(docblocks.summary(docblocks.RESULTS))
