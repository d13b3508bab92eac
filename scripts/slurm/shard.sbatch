#!/usr/bin/env bash
# One array task: shard $SLURM_ARRAY_TASK_ID of the sweep. Arguments:
# PROBLEM OUT SHARDS CPUS --vary … (from submit.sh). Requeued or rerun, it
# continues where it stopped (--resume keeps finished points).
set -uo pipefail
problem="$1" out="$2" shards="$3" cpus="$4"
shift 4
start=()
# Without a base result (its design failed) each shard designs the base
# itself, fails the same way, and its points start from their own problems.
[ -f "$out/base/result.json" ] && start=(--start "$out/base/result.json")
# (${start[@]+…}: an empty array under `set -u` on bash before 4.4)
"$SLEWGEAR" sweep "$problem" "$@" --shard "$SLURM_ARRAY_TASK_ID/$shards" --out "$out" \
    ${start[@]+"${start[@]}"} --resume --threads "$cpus" --quiet
rc=$?
# 4: a point did not converge or verify — written, and the merge says so.
[ "$rc" -eq 4 ] && exit 0
exit "$rc"
