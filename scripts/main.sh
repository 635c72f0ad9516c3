#!/usr/bin/env bash
# The main job, from a fresh clone: build, then reproduce the paper (`gfsclik reproduce`):
# GA training with Table 2 on the training scenario, plain CLIK vs GFS-CLIK on the training and
# testing scenarios, and the 200-trajectory Monte Carlo study, printed beside the paper's
# figures. Results, the evolved controller (JSON + fuzzylite FLL) and figures go to
# out/reproduce/. Extra arguments go to `gfsclik reproduce` (e.g. --seed 7).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
exec target/release/gfsclik reproduce --out out/reproduce "$@"
