#!/usr/bin/env bash
# The test command: set-up, formatting, lints (the S3 backend included, so it is
# compiled in CI), then every test of the workspace with the object_store backend
# through the shared backend suite. Slow benchmarks are not here: tools/bench.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
source tools/env.sh

start=$(date +%s)
cargo fmt --all --check
cargo clippy --workspace --all-targets --features twinvault-store/s3 -- -D warnings
cargo test --workspace --features twinvault-store/object-store
echo "tools/test.sh: all checks passed in $(( $(date +%s) - start )) s"
