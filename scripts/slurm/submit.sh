#!/usr/bin/env bash
# A sweep as SLURM jobs: the base problem's design, then one array task per
# shard (each starting its points from the base optimum), then the merge as
# a job that depends on the array. The merged sweep is the same bytes as
# `slewgear sweep` without --shard.
#
#   scripts/slurm/submit.sh PROBLEM OUT SHARDS --vary FIELD=LO:HI:N [--vary …] [--wait]
#
# PROBLEM and OUT must be on a file system every node sees. The slewgear
# binary is $SLEWGEAR (default: `slewgear` on PATH). Extra sbatch options
# (account, partition, time) go in $SBATCH_OPTS, e.g.
#   SBATCH_OPTS="--partition=short --time=02:00:00" scripts/slurm/submit.sh …
# Each array task uses $SLEWGEAR_TASK_CPUS cores (default 1). Prints the
# three job ids; with --wait, waits for the merge and exits with its code
# (0: every point converged and verified, 4: some did not, 2: refused).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -lt 4 ]; then
    sed -n '2,16p' "$0" >&2
    exit 2
fi
problem="$(realpath "$1")"
out="$(realpath -m "$2")"
shards="$3"
shift 3
vary=()
wait=""
while [ $# -gt 0 ]; do
    case "$1" in
        --vary) vary+=(--vary "$2"); shift 2 ;;
        --vary=*) vary+=(--vary "${1#--vary=}"); shift ;;
        --wait) wait=1; shift ;;
        *) echo "unknown argument: $1" >&2; exit 2 ;;
    esac
done
case "$shards" in
    ''|*[!0-9]*|0) echo "SHARDS must be a positive whole number, got '$shards'" >&2; exit 2 ;;
esac
[ ${#vary[@]} -gt 0 ] || { echo "give at least one --vary FIELD=LO:HI:N" >&2; exit 2; }
bin="${SLEWGEAR:-slewgear}"
bin="$(command -v "$bin")" || { echo "slewgear not found (set SLEWGEAR)" >&2; exit 2; }
cpus="${SLEWGEAR_TASK_CPUS:-1}"
mkdir -p "$out/slurm"
# shellcheck disable=SC2086 # SBATCH_OPTS is a list of options
common=(--parsable --export=ALL,SLEWGEAR="$bin" ${SBATCH_OPTS:-})
base=$(sbatch "${common[@]}" --job-name=slewgear-base --cpus-per-task="$cpus" \
    -o "$out/slurm/base-%j.out" "$here/base.sbatch" "$problem" "$out" "$cpus")
array=$(sbatch "${common[@]}" --job-name=slewgear-shard --cpus-per-task="$cpus" \
    --array="1-$shards" --dependency="afterany:$base" \
    -o "$out/slurm/shard-%A_%a.out" "$here/shard.sbatch" "$problem" "$out" "$shards" "$cpus" "${vary[@]}")
merge=$(sbatch "${common[@]}" --job-name=slewgear-merge --cpus-per-task=1 \
    --dependency="afterany:$array" \
    -o "$out/slurm/merge-%j.out" "$here/merge.sbatch" "$out" "$shards")
echo "base job $base, shard array $array (1-$shards), merge job $merge"
[ -n "$wait" ] || exit 0
# Poll (sbatch --wait backs off to half a minute between looks).
while :; do
    info="$(scontrol show job "$merge" 2>/dev/null || true)"
    case "$info" in
        *JobState=COMPLETED*|*JobState=FAILED*|*JobState=CANCELLED*|*JobState=TIMEOUT*|*JobState=NODE_FAIL*|*JobState=OUT_OF_MEMORY*) break ;;
        "") echo "merge job $merge is gone from the controller" >&2; exit 1 ;;
    esac
    sleep 0.5
done
# Only a merge that ran to its end has an exit code worth passing on; a
# cancelled, timed-out or lost one reports 0:0 or 0:15 and is a failure.
case "$info" in
    *JobState=COMPLETED*|*JobState=FAILED*)
        code="$(sed -n 's/.* ExitCode=\([0-9]*\):.*/\1/p' <<<"$info" | head -n 1)"
        exit "${code:-1}" ;;
    *)
        state="$(grep -o 'JobState=[A-Z_]*' <<<"$info" | head -n 1)"
        echo "merge job $merge did not run to its end ($state)" >&2
        exit 1 ;;
esac
