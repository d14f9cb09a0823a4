#!/usr/bin/env bash
# Installs what a fresh machine lacks to build and test twinvault. Idempotent:
# every step checks first and does nothing when its tool is already there.
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/env.sh

need() { command -v "$1" >/dev/null 2>&1; }

if ! need cargo; then
  echo "setup: cargo is missing; twinvault needs the Rust toolchain (rust-version in Cargo.toml)" >&2
  exit 1
fi
# rustfmt and clippy ship as rustup components; add them only when absent.
for component in rustfmt clippy; do
  if ! cargo "${component/rustfmt/fmt}" --version >/dev/null 2>&1; then
    rustup component add "$component"
  fi
done
# protoc comes vendored (protoc-bin-vendored) for the project's own protos, but
# LanceDB's own build scripts (six lance crates run prost-build) need a system one.
# Nothing else is needed: sled, zstd and the object store are pure crates.
command -v protoc || { apt-get update && apt-get install -y protobuf-compiler; }
# Mesa's lavapipe (a CPU Vulkan driver): the GPU path's checks run on it where no
# GPU is (tests/gpu.rs of compute).
ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1 ||
  { apt-get update && apt-get install -y mesa-vulkan-drivers; }
# DuckDB (PyPI) in a venv of its own, for the test that reads the Parquet exports
# back with SQL (api/tests/compliance_duckdb.rs); headless Chromium for the report
# screenshot is installed by tools/report-png.sh when it runs.
venv="${TWINVAULT_VENV:-$HOME/.cache/twinvault-venv}"
if ! "$venv/bin/python" -c 'import duckdb' >/dev/null 2>&1; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "duckdb==2.0.1"
fi
# ONNX Runtime's shared library (the official wheel) for the embedding retriever;
# `ort` loads it at run time from this venv, or from ORT_DYLIB_PATH.
if ! "$venv/bin/python" -c 'import onnxruntime, sys; sys.exit(onnxruntime.__version__ != "1.31.1")' >/dev/null 2>&1; then
  "$venv/bin/pip" install --quiet "onnxruntime==1.31.1"
fi
echo "setup: ok (target folder $CARGO_TARGET_DIR, duckdb and onnxruntime in $venv)"
