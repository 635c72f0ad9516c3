#!/usr/bin/env bash
# The main job, from a fresh clone: build, then simulate the paper's training and testing
# scenarios under plain CLIK and print our figures beside the paper's (Table: §4 of the paper).
# Figures and traces go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin=target/release/gfsclik
mkdir -p out
printf '%-8s %-12s %14s %14s %14s %14s %8s\n' scenario controller "effort (ours)" "effort (paper)" "RMSE m (ours)" "RMSE m (paper)" "JL viol."
for spec in "train 73.01 0.0072" "test 67.69 0.0247"; do
  set -- $spec
  json=$("$bin" simulate --scenario "$1" --controller clik --json \
    --trace "out/$1_clik.csv" --plot "out/$1_clik.png")
  python3 - "$1" "$2" "$3" "$json" <<'PY'
import json, sys
name, effort, rmse, doc = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), json.loads(sys.argv[4])
print(f"{name:<8} {'clik':<12} {doc['effort']:14.2f} {effort:14.2f} {doc['rmse']:14.4f} {rmse:14.4f} {str(doc['joint_limit_violated']):>8}")
PY
done
echo
echo "The paper's plain CLIK violates the θ1 limit in testing; see docs/REPRODUCTION.md for why ours does not."
echo "Plots and traces: out/train_clik.png, out/test_clik.png, out/*.csv"
