#!/usr/bin/env bash
# Development build without installing: compiles gfsclik._core in release mode and copies it
# into python/gfsclik/, so `PYTHONPATH=python_bindings/python python ...` imports this tree.
# (CI and users install with `pip install ./python_bindings` instead.)
set -euo pipefail
cd "$(dirname "$0")/../.."
target="${CARGO_TARGET_DIR:-target}"
PYO3_BUILD_EXTENSION_MODULE=1 cargo build --release --locked -p gfsclik-python
# Copy beside the target, then rename over it: a running interpreter that has the old module
# mapped keeps its (unlinked) file instead of seeing it rewritten under it.
cp "$target/release/lib_core.so" python_bindings/python/gfsclik/.new_core.abi3.so
mv -f python_bindings/python/gfsclik/.new_core.abi3.so python_bindings/python/gfsclik/_core.abi3.so
echo "built python_bindings/python/gfsclik/_core.abi3.so"
