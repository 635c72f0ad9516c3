"""The package itself: version, exception tree, registration, stubs."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import gymnasium
import pytest

import gfsclik


def test_version_matches_the_crate():
    cargo = (pathlib.Path(__file__).resolve().parents[2] / "Cargo.toml").read_text()
    assert f'version = "{gfsclik.__version__}"' in cargo
    assert gfsclik.ENV_VERSION and gfsclik.FITNESS_VERSION
    assert gfsclik.GENOME_LEN == 62


def test_exceptions_are_rooted_at_gfsclikerror():
    for exc in (
        gfsclik.ConfigError,
        gfsclik.GenomeError,
        gfsclik.ActionError,
        gfsclik.ResetNeeded,
        gfsclik.OptimizerError,
        gfsclik.PluginError,
    ):
        assert issubclass(exc, gfsclik.GfsClikError)
    assert issubclass(gfsclik.PluginError, gfsclik.OptimizerError)
    assert issubclass(gfsclik.GfsClikError, Exception)


def test_envs_are_registered_on_import():
    assert "GfsClik-v0" in gymnasium.registry
    assert "GfsClikSchedule-v0" in gymnasium.registry
    gfsclik.register_envs()  # idempotent, no warning (warnings are errors here)


@pytest.mark.parametrize("env_id", ["GfsClik-v0", "GfsClikSchedule-v0"])
def test_make_with_module_prefix_in_a_fresh_interpreter(env_id):
    code = (
        "import sys, gymnasium\n"
        "assert 'gfsclik' not in sys.modules\n"
        f"env = gymnasium.make('gfsclik:{env_id}')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().startswith("(")


def test_config_errors_name_the_problem(tmp_path):
    from gfsclik._config import config_json

    assert config_json(None) is None
    assert '"dt_s"' in config_json({"simulation": {"dt_s": 0.001}})
    # The file is read by the CLI's Rust reader; its messages name the file and the problem.
    with pytest.raises(gfsclik.ConfigError, match=r"cannot read config file `.*missing\.toml`"):
        config_json(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("this is = = not toml")
    with pytest.raises(
        gfsclik.ConfigError, match=r"invalid config file `.*bad\.toml`: TOML parse error"
    ):
        config_json(bad)
    with pytest.raises(gfsclik.ConfigError, match="expected None, a dict"):
        config_json(42)  # type: ignore[arg-type]


def test_stubs_match_the_built_module():
    mypy = pytest.importorskip("mypy")
    del mypy
    out = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "gfsclik._core", "--ignore-missing-stub"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_package_type_checks(repo_root):
    pytest.importorskip("mypy")
    # The sources in the tree (what `pip install` installs); mypy refuses paths inside
    # site-packages.
    src = repo_root / "python_bindings" / "python" / "gfsclik"
    out = subprocess.run(
        [sys.executable, "-m", "mypy", str(src), "--ignore-missing-imports", "--no-incremental"],
        capture_output=True,
        text=True,
        cwd=repo_root,
    )
    assert out.returncode == 0, out.stdout + out.stderr
