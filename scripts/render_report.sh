#!/usr/bin/env bash
# Renders a report.html to a PNG in headless Chromium (Debian's package,
# installed here when absent): scripts/render_report.sh REPORT.html OUT.png
set -euo pipefail
html=$(realpath "$1")
out=$(realpath -m "$2")
if ! command -v chromium >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  (apt-get install -y --no-install-recommends chromium >/dev/null 2>&1) ||
    (apt-get update >/dev/null && apt-get install -y --no-install-recommends chromium >/dev/null)
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
# The flags keep Chromium off the network (this machine has none) and out
# of first-run work; the window is tall enough for the whole report.
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --hide-scrollbars --user-data-dir="$profile" --window-size=1200,16000 \
  --screenshot="$out" "file://$html" >/dev/null 2>&1
test -s "$out"
echo "$out"
