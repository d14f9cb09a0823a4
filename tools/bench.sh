#!/usr/bin/env bash
# Benchmarks, kept out of the test run: `tools/bench.sh store [--quick]` prints
# JSON with every figure and the baseline it was compared with (`tools/bench.sh
# gpu` times the field's GPU path against the CPU one).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh >&2
source tools/env.sh
what="${1:-store}"; shift || true
# The GPU path is a feature of its own (wgpu): only its benchmark builds with it.
features=()
if [ "$what" = gpu ]; then features=(--features twinvault-api/gpu); fi
cargo build --quiet --profile demo -p twinvault-api --bin twinvault "${features[@]}"
"$CARGO_TARGET_DIR/demo/twinvault" --json bench "$what" "$@"
