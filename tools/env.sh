# Sourced by the project's scripts: one shared target folder for every build, so
# a second run (or CI on the same machine) reuses the first one's work.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/twinvault-target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
mkdir -p "$CARGO_TARGET_DIR"
# CI builds once from clean: incremental artefacts would only cost disk and time.
if [ -n "${CI:-}" ]; then export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"; fi
# Mesa (lavapipe, the GPU path's checks) wants a private runtime folder and warns without one.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  export XDG_RUNTIME_DIR="${TMPDIR:-/tmp}/twinvault-runtime-$(id -u)"
  mkdir -p -m 0700 "$XDG_RUNTIME_DIR"
fi
