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
echo "== installing gfsclik from python_bindings/ (pip install: maturin's release build of the native module, in target/release beside the CLI's, whose artifacts it reuses: scripts/check_features.sh)"
# maturin comes from the venv (installed above), so no isolated build environment is needed.
# pip -v shows the build; cargo's lines are echoed as they come, the whole log is kept.
mkdir -p target
log=target/pip-install-gfsclik.log
if ! "${pip[@]}" install -v --no-build-isolation --no-deps --force-reinstall ./python_bindings 2>&1 \
    | tee "$log" | awk '/(Compiling|Finished|Fresh) |Successfully installed/ {print "   " $0; fflush()}'; then
  echo "pip install of ./python_bindings failed; the end of its log ($log):" >&2
  tail -n 60 "$log" >&2
  exit 1
fi
"$venv/bin/python" -c "import gfsclik; print('gfsclik', gfsclik.__version__, 'installed in $venv')"
