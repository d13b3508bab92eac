#!/usr/bin/env bash
# The merge of every shard into OUT (sweep.json, sweep.md, figures).
# Arguments: OUT SHARDS (from submit.sh). Exits as `slewgear merge`.
set -uo pipefail
out="$1" shards="$2"
dirs=()
for k in $(seq 1 "$shards"); do dirs+=("$out/shard-$k-of-$shards"); done
exec "$SLEWGEAR" merge "${dirs[@]}" --out "$out"
