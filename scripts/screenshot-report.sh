#!/usr/bin/env bash
# Renders a report.html in headless Chromium and saves a screenshot, to look at the report as a
# reader's browser shows it. Usage: scripts/screenshot-report.sh REPORT.html OUT.png [WIDTHxHEIGHT]
# Needs Debian's chromium (apt-get install chromium).
set -euo pipefail
report=$(realpath "$1")
out=$(realpath -m "$2")
size=${3:-1366x2400}
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
# the background-networking flags keep Chromium from dialling out on a closed network
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --hide-scrollbars --user-data-dir="$profile" --window-size="${size/x/,}" \
  --screenshot="$out" "file://$report" 2>/dev/null
echo "$out"
