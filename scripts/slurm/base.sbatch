#!/usr/bin/env bash
# The sweep's base problem, designed once; every shard starts its points
# from its optimum. Arguments: PROBLEM OUT CPUS (from submit.sh).
set -uo pipefail
"$SLEWGEAR" design "$1" --out "$2/base" --resume --force --threads "$3" --quiet
rc=$?
# 4: the base did not converge everywhere — its optimum is still a start.
[ "$rc" -eq 4 ] && exit 0
exit "$rc"
