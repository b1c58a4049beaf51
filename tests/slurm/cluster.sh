#!/usr/bin/env bash
# A single-node Slurm cluster for relnav's tests (tests/slurm.rs): munge, slurmctld and
# slurmd on this machine, configured under one state folder, nothing written to /etc.
#
#   tests/slurm/cluster.sh start DIR [CPUS]   writes DIR/slurm.conf, starts the daemons,
#                                             waits for the node to be idle; prints
#                                             `SLURM_CONF=DIR/slurm.conf` on success
#   tests/slurm/cluster.sh stop DIR           stops the daemons started from DIR
#
# Debian's slurm-wlm and munge must be installed (.ci/run installs them when missing).
# Job steps are tracked by process (proctrack/linuxproc): no cgroups needed.
set -euo pipefail

command=${1:?usage: cluster.sh start|stop DIR [CPUS]}
dir=${2:?usage: cluster.sh start|stop DIR [CPUS]}
cpus=${3:-$(nproc)}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"

stop() {
    # Jobs first, so that no job step outlives its slurmd.
    if [[ -f "$dir/slurmctld.pid" ]] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
        scancel --user="$(id -un)" 2>/dev/null || true
        for _ in $(seq 1 40); do
            [[ -z "$(squeue --noheader 2>/dev/null)" ]] && break
            sleep 0.5
        done
    fi
    for daemon in slurmd slurmctld munged; do
        if [[ -f "$dir/$daemon.pid" ]]; then
            kill "$(cat "$dir/$daemon.pid")" 2>/dev/null || true
            rm -f "$dir/$daemon.pid"
        fi
    done
}

fail() {
    echo "cluster.sh: $1" >&2
    for log in "$dir"/*.log; do
        [[ -f "$log" ]] && { echo "--- $log" >&2; tail -n 20 "$log" >&2; }
    done
    stop
    exit 1
}

start() {
    for program in munged slurmctld slurmd sinfo; do
        command -v "$program" >/dev/null || fail "$program is not installed (Debian: apt-get install slurm-wlm munge)"
    done
    stop
    local host user
    host=$(hostname -s)
    user=$(id -un)
    mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
    # munged refuses keys and sockets that others can read or write.
    chmod 700 "$dir/munge"
    if [[ ! -f "$dir/munge/munge.key" ]]; then
        dd if=/dev/urandom of="$dir/munge/munge.key" bs=1 count=1024 status=none
        chmod 400 "$dir/munge/munge.key"
    fi
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munged.pid" --log-file="$dir/munged.log" --seed-file="$dir/munge/munge.seed" \
        || fail "munged did not start"
    cat > "$conf" <<CONF
# Written by tests/slurm/cluster.sh: one node, $cpus CPUs, everything under $dir.
ClusterName=relnav-test
SlurmctldHost=$host
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldPort=${RELNAV_SLURMCTLD_PORT:-16817}
SlurmdPort=${RELNAV_SLURMD_PORT:-16818}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=15
MinJobAge=300
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    slurmctld -f "$conf" || fail "slurmctld did not start"
    slurmd -f "$conf" || fail "slurmd did not start"
    for _ in $(seq 1 60); do
        if sinfo --noheader --format=%T 2>/dev/null | grep -qx idle; then
            echo "SLURM_CONF=$conf"
            return 0
        fi
        sleep 0.5
    done
    fail "the node did not become idle within 30 s ($(sinfo --noheader --format=%T 2>&1 || true))"
}

case "$command" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: cluster.sh start|stop DIR [CPUS]" >&2; exit 2 ;;
esac
