#!/usr/bin/env bash
# Fails when the CLI (`-p gfsclik`), the Python module (`-p gfsclik-python`, what maturin builds)
# and the workspace resolve different features for a shared dependency: each would then compile
# its own release copy of it and of everything above it (see workspace-hack/Cargo.toml, where
# the union of the features is asked for). Reads `cargo tree` only; builds nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
features() {
  cargo tree --locked "$@" -e normal -f '{p} {f}' --prefix none | sed 's/ (\*)$//' \
    | awk '{print $1 "@" $2, ($3 == "" ? "-" : $3)}' | sort -u
}
cli="$(features -p gfsclik)"
status=0
for sel in "-p gfsclik-python" "--workspace"; do
  # shellcheck disable=SC2086
  other="$(features $sel)"
  diff="$(join <(echo "$cli") <(echo "$other") | awk '$2 != $3 {print "  " $1 ": CLI " $2 " / '"$sel"' " $3}')"
  if [ -n "$diff" ]; then
    echo "features differ between -p gfsclik and $sel (add the union to workspace-hack/Cargo.toml):"
    echo "$diff"
    status=1
  fi
done
[ "$status" = 0 ] && echo "one feature set: -p gfsclik, -p gfsclik-python and --workspace share every dependency build"
exit "$status"
