#!/usr/bin/env bash
# Renders a report.html to a PNG in headless Chromium (Debian's package,
# installed here when absent): scripts/render_report.sh REPORT.html OUT.png
set -euo pipefail
html=$(realpath "$1")
out=$(realpath -m "$2")
if ! command -v chromium >/dev/null 2>&1; then
  # Renders started side by side (the tests run concurrently) install once:
  # the first holds the lock, the others wait and find Chromium there.
  # apt's own lock timeout covers any other apt-get on the machine.
  # The lock is this script itself: readable by everyone, never created.
  exec 9<"$0"
  flock 9
  if ! command -v chromium >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt=(apt-get -o DPkg::Lock::Timeout=600 -y --no-install-recommends)
    ("${apt[@]}" install chromium >/dev/null 2>&1) ||
      (apt-get -o DPkg::Lock::Timeout=600 update >/dev/null && "${apt[@]}" install chromium >/dev/null)
  fi
  exec 9>&-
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
