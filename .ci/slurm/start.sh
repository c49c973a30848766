#!/usr/bin/env bash
# Start a one-node Slurm cluster on this machine, for .ci/slurm/check.sh: Debian 12's slurm-wlm (Slurm 22.05) and
# munge, installed with apt-get if missing, the daemons started directly (no systemd), as root.
#
#   .ci/slurm/start.sh          install if needed, (re)start munged, slurmctld and slurmd, wait for the node to be idle
#   .ci/slurm/start.sh stop     stop the slurmctld and slurmd that this script started (by their pid files)
#
# Safe to run again: a cluster that is up with this script's slurm.conf is left as it is; one that is down, half
# up or configured otherwise is stopped and started again. The configuration is /etc/slurm/slurm.conf (one node,
# this host by its short name at 127.0.0.1, all its CPUs in one default partition, CPUs as the consumable resource
# so that several 1-CPU array tasks run at once; no accounting), the state and the logs are under $SLURM_CI_DIR
# (default /var/spool/wholearm-slurm). Exits non-zero, after printing the daemons' logs, if the node is not idle
# within 60 s.
set -euo pipefail

DIR=${SLURM_CI_DIR:-/var/spool/wholearm-slurm}
CONF=/etc/slurm/slurm.conf
CTLD_PID=/run/slurmctld.pid
SLURMD_PID=/run/slurmd.pid
WAIT=60

log() { printf 'start.sh: %s\n' "$*"; }

if [ "$(id -u)" -ne 0 ]; then
    log "must run as root" >&2
    exit 1
fi

# The pid in a pid file, if that process is alive and runs the given program.
alive() { # alive PIDFILE PROGRAM
    local pid
    [ -s "$1" ] || return 1
    pid=$(cat "$1")
    [ -d "/proc/$pid" ] && [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$2" ] \
        && [ "$(awk '{ print $3 }' "/proc/$pid/stat" 2>/dev/null)" != Z ]
}

stop_daemon() { # stop_daemon PIDFILE PROGRAM
    local pid i
    alive "$1" "$2" || return 0
    pid=$(cat "$1")
    kill "$pid" 2>/dev/null || true
    for i in $(seq 50); do
        [ -d "/proc/$pid" ] || return 0
        sleep 0.2
    done
    kill -9 "$pid" 2>/dev/null || true
}

if [ "${1:-}" = stop ]; then
    stop_daemon "$SLURMD_PID" slurmd
    stop_daemon "$CTLD_PID" slurmctld
    log "stopped"
    exit 0
fi

dump_logs() {
    local f
    for f in "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log" /var/log/munge/munged.log "$DIR/log/apt.log"; do
        [ -s "$f" ] || continue
        echo "----- $f (last 40 lines)" >&2
        tail -n 40 "$f" >&2
    done
}

# --- install ---------------------------------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null \
    || ! command -v munged >/dev/null; then
    mkdir -p "$DIR/log"
    export DEBIAN_FRONTEND=noninteractive
    # Keep the packages' maintainer scripts from starting the daemons (no init system to start them, and no
    # slurm.conf yet): the usual policy-rc.d, only for the install, only if the machine has none.
    policy=
    if [ ! -e /usr/sbin/policy-rc.d ]; then
        printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d
        chmod +x /usr/sbin/policy-rc.d
        policy=/usr/sbin/policy-rc.d
        trap 'rm -f "$policy"' EXIT
    fi
    apt_install() {
        apt-get install -y -q --no-install-recommends -o Dpkg::Options::=--force-confdef \
            -o Dpkg::Options::=--force-confold slurm-wlm munge >>"$DIR/log/apt.log" 2>&1
    }
    log "installing slurm-wlm and munge"
    if [ -z "$(apt-cache policy slurm-wlm 2>/dev/null | sed -n 's/^ *Candidate: *//p' | grep -v '(none)')" ] \
        || ! apt_install; then
        apt-get update -q >>"$DIR/log/apt.log" 2>&1 || { dump_logs; log "apt-get update failed" >&2; exit 1; }
        apt_install || { dump_logs; log "apt-get install failed" >&2; exit 1; }
    fi
    if [ -n "$policy" ]; then rm -f "$policy"; trap - EXIT; fi
fi
log "$(slurmctld -V)"

# --- munge -----------------------------------------------------------------------------------------------------
if [ ! -s /etc/munge/munge.key ]; then
    log "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    if command -v mungekey >/dev/null; then
        mungekey --create --keyfile=/etc/munge/munge.key --force
    else
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
fi
chown munge:munge /etc/munge /etc/munge/munge.key
chmod 0700 /etc/munge
chmod 0400 /etc/munge/munge.key
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    log "starting munged"
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown munge:munge /run/munge /var/lib/munge /var/log/munge
    chmod 0755 /run/munge
    # --force: start even over a socket left by a munged that died.
    runuser -u munge -- /usr/sbin/munged --force
    for i in $(seq 50); do
        munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break
        sleep 0.2
    done
    if ! munge -n | unmunge >/dev/null; then
        dump_logs
        log "munged does not answer" >&2
        exit 1
    fi
fi

# --- slurm.conf ------------------------------------------------------------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.95 }' /proc/meminfo)
mkdir -p "$DIR/ctld" "$DIR/d" "$DIR/log" /etc/slurm
new=$(mktemp)
cat >"$new" <<EOF
# Written by .ci/slurm/start.sh: a one-node Slurm 22.05 cluster for .ci/slurm/check.sh.
ClusterName=wholearm-ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
# Use the CPUs and memory of the node line below, not what slurmd detects (here 1 socket x 2 cores, not the
# line's 2 x 1): a node that differs from its line can otherwise be drained.
SlurmdParameters=config_overrides
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
MessageTimeout=10
InactiveLimit=0
KillWait=5
Waittime=0
# Without accounting, a finished job is known only while slurmctld keeps it: 10 minutes.
MinJobAge=600
StateSaveLocation=$DIR/ctld
SlurmdSpoolDir=$DIR/d
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No mail is sent; without this slurmctld logs "Configured MailProg is invalid" (Debian has no mail program).
MailProg=/bin/true
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${mem_mb} State=UNKNOWN
PartitionName=ci Nodes=${host} Default=YES MaxTime=INFINITE State=UP
EOF

node_state() { sinfo -h -N -n "$host" -o %T 2>/dev/null | head -n1; }
# Whether the slurmd started at or after the given time has registered with slurmctld (whose saved state may
# show the node idle before that).
registered() {
    local t
    t=$(scontrol show node "$host" 2>/dev/null | sed -n 's/.*SlurmdStartTime=\([^ ]*\).*/\1/p')
    t=$(date -d "$t" +%s 2>/dev/null) && [ "$t" -ge $(($1 - 1)) ]
}
up() {
    alive "$CTLD_PID" slurmctld && alive "$SLURMD_PID" slurmd && scontrol ping 2>/dev/null | grep -q UP \
        && [[ "$(node_state)" =~ ^(idle|mixed|allocated|completing)$ ]]
}

if cmp -s "$new" "$CONF" && up; then
    rm -f "$new"
    log "already up: node $host $(node_state)"
    exit 0
fi

stop_daemon "$SLURMD_PID" slurmd
stop_daemon "$CTLD_PID" slurmctld
mv "$new" "$CONF"
chmod 0644 "$CONF"

log "starting slurmctld and slurmd (node $host, $cpus CPUs, $mem_mb MB)"
# -i: start even if the saved state cannot be read (a state left by another Slurm or another configuration).
if ! slurmctld -i; then
    dump_logs
    log "slurmctld failed to start" >&2
    exit 1
fi
slurmd_started=$(date +%s)
if ! slurmd; then
    dump_logs
    log "slurmd failed to start" >&2
    exit 1
fi

resumed=
for i in $(seq $((WAIT * 2))); do
    state=$(node_state)
    case "$state" in
        idle | mixed | allocated | completing)
            if alive "$CTLD_PID" slurmctld && alive "$SLURMD_PID" slurmd && registered "$slurmd_started"; then
                log "up after $((i / 2)) s: node $host $state"
                exit 0
            fi
            ;;
        down* | drain* | drained* | fail*)
            # A node left down or drained by an earlier run (ReturnToService=2 returns only a node that was
            # set down for not answering): resume it once slurmd has registered.
            if [ -z "$resumed" ] && [ "$i" -ge 6 ]; then
                scontrol update NodeName="$host" State=RESUME >/dev/null 2>&1 || true
                resumed=1
            fi
            ;;
    esac
    if ! alive "$CTLD_PID" slurmctld || ! alive "$SLURMD_PID" slurmd; then
        [ "$i" -ge 4 ] && break # give the daemons 2 s to write their pid files
    fi
    sleep 0.5
done
dump_logs
sinfo -N -l >&2 || true
log "the node did not come up idle within $WAIT s (state: ${state:-unknown})" >&2
exit 1
