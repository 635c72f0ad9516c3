#!/usr/bin/env bash
# The main job, from a fresh clone: build, then reproduce the paper (`gfsclik reproduce`):
# GA training with Table 2 on the training scenario, plain CLIK vs GFS-CLIK on the training and
# testing scenarios, and the 200-trajectory Monte Carlo study, printed beside the paper's
# figures. Results, the evolved controller (JSON + fuzzylite FLL) and figures go to
# out/reproduce/. Extra arguments go to `gfsclik reproduce` (e.g. --seed 7).
#
# Only the CLI package is built (`-p gfsclik`): the same release artifacts the test command
# builds and the Python package's build reuses (one target directory; docs/PERFORMANCE.md has
# the first-build time on a 2-core machine).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x target/release/gfsclik ]; then
  echo "== building the release CLI (the first build compiles every dependency: minutes; later ones are incremental)" >&2
fi
cargo build --release --locked -p gfsclik
exec target/release/gfsclik reproduce --out out/reproduce "$@"
