#!/usr/bin/env bash
# Regenerates the committed benchmark leaderboard (leaderboard/LEADERBOARD.md, leaderboard.json,
# its figures and runs.jsonl) from studies/leaderboard.toml: every optimizer — the Rust GA,
# CMA-ES and random search, pycma, Nevergrad, Optuna's TPE and CMA-ES samplers and
# stable-baselines3 agents on both environments — on the five benchmark tasks, 10 seeds × 2000
# closed-loop episodes. Sets up .venv/ first (as the test command does). Resumable: a killed run
# continues where it stopped. Then copies the board's findings block (the few generated lines at
# the top of LEADERBOARD.md) into README.md, where a test checks it against leaderboard.json.
# Extra arguments go to `python -m gfsclik.bench` (e.g. --jobs 2 to run two runs at once,
# --only ga, --report-only to re-render the board from its records). Its wall time:
# docs/PERFORMANCE.md, Studies.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p gfsclik
bash scripts/python_env.sh
.venv/bin/python -m gfsclik.bench --config studies/leaderboard.toml "$@"
.venv/bin/python - <<'PY'
import pathlib, re
begin = "<!-- findings: generated from leaderboard.json with the board; do not edit -->"
end = "<!-- end of findings -->"
board = pathlib.Path("leaderboard/LEADERBOARD.md").read_text(encoding="utf-8")
i = board.index(begin)
block = board[i : board.index(end, i) + len(end)]
readme = pathlib.Path("README.md")
text = readme.read_text(encoding="utf-8")
i = text.index(begin)
text = text[:i] + block + text[text.index(end, i) + len(end):]
tmp = readme.with_suffix(".md.tmp")
tmp.write_text(text, encoding="utf-8")
tmp.replace(readme)
print("README.md: findings block updated from leaderboard/LEADERBOARD.md")
PY
