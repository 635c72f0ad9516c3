#!/usr/bin/env bash
# Runs every test of the project: the Rust workspace (unit, integration, CLI end-to-end and doc
# tests), then the Python package's pytest suite (env checkers, determinism, SB3, references
# against MuJoCo / scikit-fuzzy / pyfuzzylite, stubs, and every sh/bash/python block of the
# documentation, test_docs.py) in .venv/, which scripts/python_env.sh creates or updates first.
# Skipped tests are listed with their reasons. Extra arguments go to pytest (e.g. `-k vector`).
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== Rust tests"
cargo test --workspace --exclude gfsclik-python --locked
echo "== release CLI (the Python tests compare against it)"
cargo build --release --locked -p gfsclik
echo "== Python environment"
bash scripts/python_env.sh
echo "== Python tests"
# -rs: a skipped test says why (e.g. the Ray cluster tests when Ray cannot start here).
.venv/bin/python -m pytest -q -rs python_bindings/tests "$@"
