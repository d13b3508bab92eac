#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the scheduler test and
# for trying the array-job path without a cluster.
#
#   scripts/slurm/cluster.sh start   install (Debian packages, if absent),
#                                    configure and start munged, slurmctld
#                                    and slurmd; wait until the node is idle
#   scripts/slurm/cluster.sh stop    stop them
#   scripts/slurm/cluster.sh env     print the SLURM_CONF line to source
#
# Everything lives under $SLEWGEAR_SLURM_DIR (default /tmp/slewgear-slurm):
# slurm.conf, state, logs. Commands find the cluster by SLURM_CONF, which
# `start` prints; nothing under /etc/slurm is written. Needs root (the
# daemons and apt-get).
set -euo pipefail
state="${SLEWGEAR_SLURM_DIR:-/tmp/slewgear-slurm}"
conf="$state/slurm.conf"

install() {
    local missing=()
    for cmd in munged slurmctld slurmd sbatch; do
        command -v "$cmd" >/dev/null || missing+=("$cmd")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "installing SLURM and munge from Debian's packages (missing: ${missing[*]})" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends munge slurmctld slurmd slurm-client >/dev/null
}

configure() {
    mkdir -p "$state"/{spool,ctld,log}
    local host cpus mem
    host="$(hostname -s)"
    cpus="$(nproc)"
    # Leave a little of the memory to the machine.
    mem="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
    cat >"$conf" <<CONF
ClusterName=slewgear
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/backfill
# Dependent jobs start within a second or two of their dependency (the
# defaults wait up to a minute between scheduling passes).
SchedulerParameters=sched_interval=1,bf_interval=1
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
}

start_munge() {
    if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
        return 0
    fi
    if [ ! -s /etc/munge/munge.key ]; then
        mungekey --create --keyfile=/etc/munge/munge.key
        chown munge:munge /etc/munge/munge.key 2>/dev/null || true
        chmod 400 /etc/munge/munge.key
    fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
    if id munge >/dev/null 2>&1; then
        runuser -u munge -- /usr/sbin/munged
    else
        /usr/sbin/munged --force
    fi
    for _ in $(seq 50); do
        munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return 0
        sleep 0.1
    done
    echo "munged did not start" >&2
    return 1
}

start() {
    install
    configure
    start_munge
    export SLURM_CONF="$conf"
    stop
    /usr/sbin/slurmctld -f "$conf"
    /usr/sbin/slurmd -f "$conf"
    for _ in $(seq 150); do
        if sinfo -h -o '%T' 2>/dev/null | grep -q '^idle'; then
            echo "export SLURM_CONF=$conf"
            return 0
        fi
        sleep 0.2
    done
    echo "the SLURM node did not come up; logs in $state/log" >&2
    sinfo >&2 || true
    tail -n 20 "$state"/log/*.log >&2 || true
    return 1
}

# Only this cluster's daemons, by their pid files: never another slurmd
# or slurmctld on the machine.
stop() {
    local pid f
    for f in "$state/slurmd.pid" "$state/slurmctld.pid"; do
        [ -s "$f" ] || continue
        pid="$(cat "$f")"
        if kill "$pid" 2>/dev/null; then
            for _ in $(seq 50); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.1
            done
        fi
        rm -f "$f"
    done
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    env) echo "export SLURM_CONF=$conf" ;;
    *) echo "usage: $0 start|stop|env" >&2; exit 2 ;;
esac
