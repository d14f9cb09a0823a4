#!/usr/bin/env bash
# Benchmarks, kept out of the test run: `tools/bench.sh store [--quick]` prints
# JSON with every figure and the baseline it was compared with.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh >&2
source tools/env.sh
what="${1:-store}"; shift || true
cargo build --quiet --profile demo -p twinvault-api --bin twinvault
"$CARGO_TARGET_DIR/demo/twinvault" --json bench "$what" "$@"
