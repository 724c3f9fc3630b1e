#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the Slurm tests of pericell:
#   .ci/slurm.sh up     install (if needed) munge + slurmctld + slurmd, write a
#                       localhost slurm.conf, start the daemons, wait until idle
#   .ci/slurm.sh down   cancel every job and stop the daemons by their PIDs
# No systemd is needed: the daemons run in daemon mode and are stopped by PID.
set -euo pipefail

conf=/etc/slurm/slurm.conf
pids=(/run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid)

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
        return
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null ||
        { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends \
            slurmctld slurmd slurm-client munge >/dev/null; }
}

write_conf() {
    local node
    node=$(slurmd -C | head -n 1 | sed 's/ UpTime=.*//')
    local host
    host=$(hostname -s)
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
    cat >"$conf" <<EOF
# Written by pericell's .ci/slurm.sh: one node on localhost, no slurmdbd, no cgroups.
ClusterName=pericell-ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MinJobAge=300
ReturnToService=2
${node} NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

# Whether the process of a pid file runs (a zombie does not count).
running() {
    local f=$1
    [ -f "$f" ] || return 1
    local pid
    pid=$(cat "$f" 2>/dev/null) || return 1
    [ -n "$pid" ] && [ -r "/proc/$pid/stat" ] || return 1
    [ "$(awk '{print $3}' "/proc/$pid/stat")" != Z ]
}

up() {
    install_packages
    write_conf
    install -d -o munge -g munge -m 0755 /run/munge
    running /run/munge/munged.pid || runuser -u munge -- /usr/sbin/munged
    running /run/slurmctld.pid || slurmctld -c
    running /run/slurmd.pid || slurmd
    local host
    host=$(hostname -s)
    for _ in $(seq 1 300); do
        state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
        if [ "$state" = idle ]; then
            echo "slurm: node $host idle"
            return
        fi
        sleep 0.1
    done
    echo "slurm: the node did not become idle (state: ${state:-none})" >&2
    tail -n 20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
    exit 1
}

down() {
    scancel --user="$(id -un)" 2>/dev/null || true
    for f in "${pids[@]}"; do
        if running "$f"; then
            local pid
            pid=$(cat "$f")
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 1 300); do
                running "$f" || break
                sleep 0.1
            done
            running "$f" && kill -9 "$pid" 2>/dev/null || true
        fi
    done
    echo "slurm: stopped"
}

case "${1:-}" in
    up) up ;;
    down) down ;;
    *) echo "usage: $0 up|down" >&2; exit 2 ;;
esac
