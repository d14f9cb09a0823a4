#!/usr/bin/env bash
# Opens an HTML report (default: the demo's compliance report, made first if
# missing) in headless Chromium, saves it as a PNG and fails on any console error
# or a page without rendered charts.
#   bash tools/report-png.sh [REPORT.html] [OUT.png]
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/env.sh

report="${1:-twinvault-demo/compliance/report.html}"
png="${2:-${report%.html}.png}"

if [ ! -f "$report" ] && [ -z "${1:-}" ]; then
  cargo run --quiet -p twinvault-api --bin twinvault -- demo --out twinvault-demo >/dev/null
fi
[ -f "$report" ] || { echo "report-png: $report: no such file" >&2; exit 1; }

# Debian's chromium, installed once.
if ! command -v chromium >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi

profile="$(mktemp -d)"
log="$(mktemp)"
trap 'rm -rf "$profile" "$log"' EXIT
chromium --headless --no-sandbox --disable-gpu --disable-background-networking \
  --disable-component-update --disable-sync --no-first-run \
  --user-data-dir="$profile" --enable-logging=stderr --v=0 \
  --window-size=1280,2600 --screenshot="$(realpath -m "$png")" \
  "file://$(realpath "$report")" 2>"$log" >/dev/null || {
  cat "$log" >&2
  echo "report-png: chromium failed on $report" >&2
  exit 1
}

# Console messages reach stderr as `CONSOLE(...)` lines; page errors as "Uncaught".
if grep -E 'CONSOLE|Uncaught|:ERROR:CONSOLE' "$log" >&2; then
  echo "report-png: console errors in $report" >&2
  exit 1
fi
[ -s "$png" ] || { echo "report-png: no screenshot written" >&2; exit 1; }
charts=$(grep -o '<svg' "$report" | wc -l)
polylines=$(grep -o '<polyline' "$report" | wc -l)
if [ "$charts" -lt 4 ] || [ "$polylines" -lt 4 ]; then
  echo "report-png: $report has $charts charts with $polylines lines; expected at least 4 of each" >&2
  exit 1
fi
echo "report-png: $png ($(stat -c %s "$png") bytes, $charts charts, no console errors)"
