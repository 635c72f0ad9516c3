#!/usr/bin/env bash
# The leaderboard check of a pull request, also run by hand (CONTRIBUTING.md):
#   bash scripts/board_pr.sh [--study FILE] [--jobs N] BASE
# Finds the entries of the study file (default studies/leaderboard.toml) that are new or changed
# against the git revision BASE (their run keys, as the study crate parses the file at BASE and
# now; or their optimizer's code changed), runs only those into a scratch copy of the study's
# output directory (recorded runs resume), writes their board rows as Markdown to
# $GITHUB_STEP_SUMMARY when set (stdout otherwise), and fails unless the committed board is
# current (`--check`). The logic is scripts/board_pr.py; run it from the repository's checkout.
# Python: $PYTHON, else the checkout's .venv/bin/python, else python3 (with gfsclik installed).
set -euo pipefail
root="$(git rev-parse --show-toplevel)"
py="${PYTHON:-}"
if [ -z "$py" ]; then
  if [ -x "$root/.venv/bin/python" ]; then py="$root/.venv/bin/python"; else py=python3; fi
fi
exec "$py" "$(dirname "$0")/board_pr.py" "$@"
