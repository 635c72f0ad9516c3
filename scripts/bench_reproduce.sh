#!/usr/bin/env bash
# Benchmark of the main job: wall time of `gfsclik reproduce` (GA with Table 2, 1802 training
# episodes, then 2 × 2 + 2 × 200 evaluation episodes and the figures), with 1 thread and with
# every core, repeated, in one run so that the ratio is meaningful on a noisy shared machine.
# Usage: bash scripts/bench_reproduce.sh [REPEATS]   (default 3)
# GFSCLIK_QUICK=1 makes it a smoke run (one repeat, a GA of 2 generations, no figures) whose
# times are not the benchmark's: the documentation test runs it so.
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-3}
cargo build --release --locked --quiet
bin=target/release/gfsclik
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
extra=()
if [ "${GFSCLIK_QUICK:-}" = 1 ]; then
  echo "GFSCLIK_QUICK=1: smoke run (1 repeat, GA of 2 generations, no figures), not a measurement"
  repeats=1
  echo '{"generations": 2}' >"$out/ga.json"
  extra=(--optimizer-config "$out/ga.json" --no-plots)
fi
cores=$(nproc)
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
declare -A med
for threads in 1 "$cores"; do
  times=()
  for ((i = 1; i <= repeats; i++)); do
    start=$(date +%s.%N)
    RAYON_NUM_THREADS=$threads "$bin" reproduce --out "$out/r" --no-progress "${extra[@]}" > /dev/null
    end=$(date +%s.%N)
    times+=("$(awk -v a="$start" -v b="$end" 'BEGIN {print b - a}')")
  done
  med[$threads]=$(printf '%s\n' "${times[@]}" | median)
  printf 'threads %-2s  runs: %s  median %.2f s\n' "$threads" "${times[*]}" "${med[$threads]}"
done
printf 'speed-up %s threads vs 1: %.2f×\n' "$cores" "$(awk -v a="${med[1]}" -v b="${med[$cores]}" 'BEGIN {print a / b}')"
printf 'machine: %s, %s cores\n' "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)" "$cores"
