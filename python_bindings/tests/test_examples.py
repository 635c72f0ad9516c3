"""The examples run end to end (tiny budgets) and print what they promise."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def _run(*args: str) -> str:
    out = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_pycma_example_prints_the_best_j_beside_plain_clik():
    pytest.importorskip("cma")
    text = _run(str(EXAMPLES / "pycma_gfs.py"), "--evals", "40", "--popsize", "10")
    assert "plain CLIK" in text and "J" in text


def test_sb3_ppo_example_runs_on_both_envs():
    pytest.importorskip("stable_baselines3")
    text = _run(str(EXAMPLES / "sb3_ppo.py"), "--timesteps", "128")
    assert "GfsClik-v0" in text and "GfsClikSchedule-v0" in text
    assert "plain CLIK" in text
