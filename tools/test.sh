#!/usr/bin/env bash
# The test command: set-up, formatting, lints (the S3 backend and the GPU path
# included, so they are compiled in CI), then every test of the workspace with
# the object_store backend through the shared backend suite, and the GPU path's
# checks (on lavapipe where there is no GPU). Slow benchmarks are not here: tools/bench.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
source tools/env.sh

start=$(date +%s)
cargo fmt --all --check
cargo clippy --workspace --all-targets --features twinvault-store/s3,twinvault-compute/gpu,twinvault-api/gpu -- -D warnings
cargo test --workspace --features twinvault-store/object-store
# The GPU path against the CPU one, on lavapipe where there is no GPU; the same
# features as above plus the GPU path, so only wgpu and compute rebuild.
cargo test --workspace --features twinvault-store/object-store,twinvault-compute/gpu --test gpu
echo "tools/test.sh: all checks passed in $(( $(date +%s) - start )) s"
