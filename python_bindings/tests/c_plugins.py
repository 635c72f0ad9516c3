"""The C test plugins of ``optimizers/api/tests/c_plugin/`` compiled with ``cc`` into shared
libraries (the Rust tests' ``build_c``, for the Python tests): a test without a C compiler is
skipped, saying so."""

from __future__ import annotations

import pathlib
import shutil
import subprocess
from typing import Optional, Sequence

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SOURCES = REPO / "optimizers" / "api" / "tests" / "c_plugin"
INCLUDE = REPO / "optimizers" / "api" / "include"


def build(
    source: str,
    out_dir: pathlib.Path,
    stem: Optional[str] = None,
    defines: Sequence[str] = (),
) -> pathlib.Path:
    """Compiles ``<source>.c`` (with extra ``cc`` arguments ``defines``, e.g.
    ``-DHANG_IN_ASK``) into ``<out_dir>/lib<stem>.so`` (``stem`` defaults to ``source``)."""
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler `cc` on PATH")
    lib = out_dir / f"lib{stem or source}.so"
    out = subprocess.run(
        [cc, "-std=c11", "-shared", "-fPIC", "-O1", "-I", str(INCLUDE), *defines, "-o",
         str(lib), str(SOURCES / f"{source}.c"), "-lm"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    return lib
