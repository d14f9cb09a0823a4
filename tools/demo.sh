#!/usr/bin/env bash
# The main job on the embedded default: one folder, no service. Builds with the
# `demo` profile (the project's code optimised) and runs `twinvault demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
source tools/env.sh
cargo run --quiet --profile demo -p twinvault-api --bin twinvault -- demo --out "${1:-./twinvault-demo}"
