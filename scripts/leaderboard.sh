#!/usr/bin/env bash
# Regenerates the committed benchmark leaderboard (leaderboard/LEADERBOARD.md, leaderboard.json,
# its figures and runs.jsonl) from studies/leaderboard.toml: every optimizer — the Rust GA,
# CMA-ES and random search, pycma, Nevergrad, Optuna's CMA-ES and stable-baselines3 agents on
# both environments — on the four benchmark tasks, 5 seeds × 2000 closed-loop episodes. Sets up .venv/ first (as the test command does). Resumable: a
# killed run continues where it stopped. Extra arguments go to `python -m gfsclik.bench`
# (e.g. --jobs 2 to run two runs at once, --only ga). Its wall time: docs/PERFORMANCE.md, Studies.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p gfsclik
bash scripts/python_env.sh
exec .venv/bin/python -m gfsclik.bench --config studies/leaderboard.toml "$@"
