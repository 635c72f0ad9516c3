#!/usr/bin/env bash
# Runs every test of the project: the Rust workspace (unit, integration, CLI end-to-end and doc
# tests). The Python package's tests join here when python_bindings/ lands.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --locked
