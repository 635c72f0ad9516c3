#!/usr/bin/env bash
# Sets up the project's Python environment `.venv/` (idempotent): creates the venv, installs the
# test dependencies of python_bindings/requirements-test.txt (gymnasium, stable-baselines3 +
# torch, pytest, mypy, pyfuzzylite, scikit-fuzzy, mujoco, cma, ...) when they changed, and
# (re)installs the `gfsclik` package from python_bindings/ with `pip install` (a release build
# of the native module by maturin). Set PYTHON to choose the interpreter (default python3).
set -euo pipefail
cd "$(dirname "$0")/.."
python="${PYTHON:-python3}"
venv=.venv
if [ ! -x "$venv/bin/python" ]; then
  echo "== creating $venv with $("$python" --version)"
  "$python" -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check)
reqs=python_bindings/requirements-test.txt
stamp="$venv/.requirements-test.sha256"
want="$(sha256sum "$reqs" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "== installing the Python test dependencies ($reqs; torch alone is ~5 GB)"
  "${pip[@]}" install -q --upgrade pip
  "${pip[@]}" install -q -r "$reqs"
  echo "$want" >"$stamp"
fi
echo "== installing gfsclik from python_bindings/ (pip install, release build)"
# maturin comes from the venv (installed above), so no isolated build environment is needed.
"${pip[@]}" install -q --no-build-isolation --no-deps --force-reinstall ./python_bindings
"$venv/bin/python" -c "import gfsclik; print('gfsclik', gfsclik.__version__, 'installed in $venv')"
