#!/usr/bin/env bash
# System check of sweep sharding on a real (one-node) Slurm cluster, with the README's job scripts
# examples/slurm/sweep-array.sh and examples/slurm/merge.sh:
#
#   .ci/slurm/check.sh BIN [CPUS_PER_TASK]      as root, from anywhere (it runs from the repository root)
#
# BIN is an already-built wholearm (this never builds); CPUS_PER_TASK (default 1) is each array task's
# --cpus-per-task. It first runs .ci/slurm/start.sh itself (installs slurm-wlm and munge if missing, starts the
# daemons or leaves a running cluster as it is) and leaves the cluster running at the end, so a re-run is quick.
# The sweep is the fixture .ci/slurm/fixture/ (one reach family of 16, all expected to pass), split in 4 shards:
#   (a) the whole sweep in one process;
#   (b) a job array of the 4 shards, then merge.sh with afterok: the merge must complete and its report equal (a)'s
#       on every field that does not depend on timing or paths;
#   (c) the array again; one shard task is cancelled with scancel once its first run has started: it must write
#       its report marked interrupted and exit 130, the afterok merge must never start, a merge by hand must refuse
#       the interrupted shard; then that shard alone is submitted again, merged, and compared with (a) again.
# Prints PASS or FAIL per step, exits non-zero on the first failure. Every wait is bounded: all of it, the
# install included, within 5 minutes. Work files (about 200 MB: reports, runs, job outputs) are in a new
# /tmp/wholearm-slurm-check.*, removed after a pass unless KEEP_WORK=1, kept after a failure (the path is printed).
set -uo pipefail

BUDGET=290 # seconds for the whole check, start.sh included
SHARDS_N=4
FIXTURE=.ci/slurm/fixture
FIXTURE_NAME=slurm-reach-family # the family's `name`: shard K's first run is instance K-1, in runs/$FIXTURE_NAME/0000-0099/

if [ "$#" -lt 1 ] || [ "$#" -gt 2 ]; then
    echo "usage: $0 BIN [CPUS_PER_TASK]" >&2
    exit 2
fi
BIN=$(realpath -e "$1") || { echo "check.sh: no binary $1" >&2; exit 2; }
[ -x "$BIN" ] || { echo "check.sh: $BIN is not executable" >&2; exit 2; }
CPT=${2:-1}
cd "$(dirname "$0")/../.."
unset SHARDS OUT MERGED WHOLEARM SBATCH_EXPORT

T0=$SECONDS
deadline=$((T0 + BUDGET))
WORK=$(mktemp -d /tmp/wholearm-slurm-check.XXXXXX)
mkdir -p "$WORK/logs"
# Every job this check submits is listed in $WORK/jobs and cancelled at exit if still queued or running.

pass() { printf 'PASS %s (%d s)\n' "$1" $((SECONDS - T0)); }
fail() {
    printf 'FAIL %s (%d s)\n' "$1" $((SECONDS - T0))
    shift
    local f
    for f in "$@"; do
        [ -e "$f" ] || continue
        echo "----- $f"
        tail -n 30 "$f"
    done
    echo "----- squeue"
    squeue 2>&1 | head -n 20
    echo "----- slurmctld.log (last 20 lines)"
    tail -n 20 "${SLURM_CI_DIR:-/var/spool/wholearm-slurm}/log/slurmctld.log" 2>/dev/null
    echo "work files: $WORK"
    exit 1
}
cleanup() {
    local j
    [ -e "$WORK/jobs" ] || return 0
    while read -r j; do scancel "$j" 2>/dev/null; done <"$WORK/jobs"
}
trap cleanup EXIT

# One line per job (an array: per task, and one for its still-pending tasks): "<JobId> <ArrayTaskId> <state> <exit>".
job_lines() {
    scontrol -o show job "$1" 2>/dev/null | sed -E \
        's/^JobId=([0-9]+) .*ArrayTaskId=([^ ]+) .*JobState=([A-Z_]+) .*ExitCode=([0-9:]+).*/\1 \2 \3 \4/; t; s/^JobId=([0-9]+) .*JobState=([A-Z_]+) .*ExitCode=([0-9:]+).*/\1 - \2 \3/'
}
terminal='^(COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE)$'
# Wait until every task of the job (an id, or ARRAYID_K) has ended; fails at the deadline.
wait_done() {
    local lines state all
    while [ "$SECONDS" -lt "$deadline" ]; do
        lines=$(job_lines "$1")
        if [ -n "$lines" ]; then
            all=1
            while read -r _ _ state _; do
                [[ "$state" =~ $terminal ]] || all=
            done <<<"$lines"
            [ -n "$all" ] && return 0
        fi
        sleep 0.5
    done
    echo "check.sh: job $1 has not ended within the check's budget:" >&2
    job_lines "$1" >&2
    return 1
}
# "state exit" of one job or array task.
job_state() { job_lines "$1" | awk '{ print $3, $4; exit }'; }

submit() { # submit ENV... -- SBATCH-ARGS...: the job id; remembered for the cleanup
    local envs=() id
    while [ "$1" != -- ]; do envs+=("$1"); shift; done
    shift
    id=$(env "${envs[@]}" sbatch --parsable "$@") || return 1
    id=${id%%;*}
    echo "$id" >>"$WORK/jobs" # a file, not a variable: submit runs in $(...) subshells
    echo "$id"
}

# The README's recipe into DIR: the array of job scripts for the shards ARRAY ("1-N", or one index K, given N as
# SHARDS), then the merge with afterok. Prints "<array id> <merge id>".
submit_sweep() {
    local a m
    a=$(submit SHARDS=$SHARDS_N WHOLEARM="$BIN" OUT="$1/shards" -- --array="$2" --cpus-per-task="$CPT" \
        --output="$WORK/logs/%x-%A_%a.out" examples/slurm/sweep-array.sh "$FIXTURE") || return 1
    m=$(submit WHOLEARM="$BIN" OUT="$1/shards" MERGED="$1/sweep" -- --dependency=afterok:"$a" \
        --kill-on-invalid-dep=yes --output="$WORK/logs/%x-%j.out" examples/slurm/merge.sh) || return 1
    echo "$a $m"
}

# Two sweep reports agree on every run's verdict and measurement, timings and paths aside: `wholearm compare --same`.
same() {
    "$BIN" compare "$1" "$2" --same >"$WORK/logs/compare.out" 2>&1 || { cat "$WORK/logs/compare.out"; return 1; }
    grep -E 'runs in both' "$WORK/logs/compare.out" | sed 's/^/  /'
}

# --- the cluster -----------------------------------------------------------------------------------------------
echo "== start.sh"
t=$SECONDS
if ! timeout $((deadline - SECONDS)) .ci/slurm/start.sh; then
    fail "start.sh: no Slurm cluster"
fi
pass "cluster up in $((SECONDS - t)) s: $(sinfo -h -N -o '%N %T %c CPUs')"

# --- (a) one process -------------------------------------------------------------------------------------------
echo "== (a) single-process sweep of $FIXTURE"
t=$SECONDS
timeout $((deadline - SECONDS)) "$BIN" sweep "$FIXTURE" --out "$WORK/single/sweep" >"$WORK/logs/single.out" 2>&1
rc=$?
if [ "$rc" -ne 0 ] || [ ! -s "$WORK/single/sweep.json" ]; then
    fail "(a) single-process sweep exited $rc" "$WORK/logs/single.out"
fi
pass "(a) single-process sweep: $(grep -E '^[0-9]+ runs' "$WORK/logs/single.out") [$((SECONDS - t)) s]"

# --- (b) array + merge -----------------------------------------------------------------------------------------
echo "== (b) job array of $SHARDS_N shards (--cpus-per-task=$CPT), then merge.sh with afterok"
t=$SECONDS
B=$WORK/array
read -r aid mid < <(submit_sweep "$B" 1-$SHARDS_N) || fail "(b) sbatch of the array and the merge"
echo "array job $aid, merge job $mid"
wait_done "$aid" || fail "(b) array job $aid did not end" "$WORK"/logs/wholearm-sweep-"$aid"_*.out
job_lines "$aid" | sort -k2n | sed 's/^/  task: /'
bad=$(job_lines "$aid" | awk '$3 != "COMPLETED" || $4 != "0:0"')
[ -z "$bad" ] || fail "(b) array tasks not COMPLETED 0:0: $bad" "$WORK"/logs/wholearm-sweep-"$aid"_*.out
wait_done "$mid" || fail "(b) merge job $mid did not end" "$WORK/logs/wholearm-merge-$mid.out"
read -r st ex < <(job_state "$mid")
[ "$st" = COMPLETED ] && [ "$ex" = 0:0 ] || fail "(b) merge job $mid: $st $ex" "$WORK/logs/wholearm-merge-$mid.out"
same "$WORK/single/sweep.json" "$B/sweep.json" || fail "(b) merged report differs from (a)'s"
pass "(b) array $aid (4 tasks COMPLETED 0:0) + merge $mid COMPLETED: merged report equals the single-process one [$((SECONDS - t)) s]"

# --- (c) cancel one shard, run it again ------------------------------------------------------------------------
echo "== (c) cancel one shard task with scancel, check it, run it again"
t=$SECONDS
C=$WORK/cancel
read -r cid cmid < <(submit_sweep "$C" 1-$SHARDS_N) || fail "(c) sbatch of the array and the merge"
echo "array job $cid, merge job $cmid"
# The first task seen running whose shard has started its first run (shard K's first job is K-1).
K=
while [ -z "$K" ] && [ "$SECONDS" -lt "$deadline" ]; do
    for k in $(seq $SHARDS_N); do
        read -r st _ < <(job_state "${cid}_$k")
        if [ "$st" = RUNNING ] && [ -e "$C/shards/runs/${FIXTURE_NAME}/0000-0099/$((k - 1))/log.mcap" ]; then
            K=$k
            break
        fi
    done
    [ -n "$K" ] || sleep 0.1
done
[ -n "$K" ] || fail "(c) no shard task of $cid started a run in time"
scancel "${cid}_$K" || fail "(c) scancel ${cid}_$K"
echo "cancelled ${cid}_$K $((SECONDS - t)) s after submission"
wait_done "${cid}_$K" || fail "(c) cancelled task ${cid}_$K did not end" "$WORK/logs/wholearm-sweep-${cid}_$K.out"
read -r st ex < <(job_state "${cid}_$K")
echo "  scontrol: ${cid}_$K JobState=$st ExitCode=$ex"
log_k="$WORK/logs/wholearm-sweep-${cid}_$K.out"
report_k="$C/shards/sweep-$K.json"
[ -s "$report_k" ] || fail "(c) the cancelled shard wrote no report $report_k" "$log_k"
python3 - "$report_k" <<'EOF' || fail "(c) the cancelled shard's report is not marked interrupted" "$log_k"
import json, sys
d = json.load(open(sys.argv[1]))
print(f"  report: interrupted {d['interrupted']}, runs {[(r['scenario'], r['verdict']) for r in d['runs']]}, "
      f"not run {d['not_run']}")
sys.exit(0 if d["interrupted"] is True else 1)
EOF
[ "$st" = CANCELLED ] && [ "$ex" = 130:0 ] \
    || fail "(c) cancelled task: JobState=$st ExitCode=$ex, expected CANCELLED 130:0 (wholearm's exit on SIGTERM)" "$log_k"
pass "(c1) scancel ${cid}_$K: CANCELLED, ExitCode 130:0, report marked interrupted"

wait_done "$cid" || fail "(c) array job $cid did not end" "$WORK"/logs/wholearm-sweep-"$cid"_*.out
bad=$(job_lines "$cid" | awk -v k="$K" '$2 != k && ($3 != "COMPLETED" || $4 != "0:0")')
[ -z "$bad" ] || fail "(c) other array tasks not COMPLETED 0:0: $bad" "$WORK"/logs/wholearm-sweep-"$cid"_*.out
wait_done "$cmid" || fail "(c) the afterok merge $cmid is still queued after the cancel"
read -r st ex < <(job_state "$cmid")
[ "$st" = CANCELLED ] && [ ! -e "$WORK/logs/wholearm-merge-$cmid.out" ] && [ ! -e "$C/sweep.json" ] \
    || fail "(c) the afterok merge $cmid: $st $ex, expected CANCELLED without running" "$WORK/logs/wholearm-merge-$cmid.out"
"$BIN" merge "$C"/shards/sweep-*.json --out "$C/refused" >"$WORK/logs/refused.out" 2>&1
rc=$?
[ "$rc" -ne 0 ] && grep -q interrupted "$WORK/logs/refused.out" && [ ! -e "$C/refused.json" ] \
    || fail "(c) merge of the shards with an interrupted one exited $rc" "$WORK/logs/refused.out"
pass "(c2) afterok merge $cmid never ran ($st); merge by hand refused, exit $rc: $(tail -n1 "$WORK/logs/refused.out")"

read -r rid rmid < <(submit_sweep "$C" "$K") || fail "(c) sbatch of shard $K again and the merge"
echo "shard $K again: array job $rid, merge job $rmid"
wait_done "$rid" || fail "(c) shard $K again: job $rid did not end" "$WORK/logs/wholearm-sweep-${rid}_$K.out"
read -r st ex < <(job_state "${rid}_$K")
[ "$st" = COMPLETED ] && [ "$ex" = 0:0 ] || fail "(c) shard $K again: $st $ex" "$WORK/logs/wholearm-sweep-${rid}_$K.out"
wait_done "$rmid" || fail "(c) merge job $rmid did not end" "$WORK/logs/wholearm-merge-$rmid.out"
read -r st ex < <(job_state "$rmid")
[ "$st" = COMPLETED ] && [ "$ex" = 0:0 ] || fail "(c) merge job $rmid: $st $ex" "$WORK/logs/wholearm-merge-$rmid.out"
same "$WORK/single/sweep.json" "$C/sweep.json" || fail "(c) merged report differs from (a)'s"
pass "(c3) shard $K again (${rid}_$K COMPLETED) + merge $rmid COMPLETED: merged report equals the single-process one [$((SECONDS - t)) s]"

if [ -n "${KEEP_WORK:-}" ]; then
    echo "PASS slurm check: all steps in $((SECONDS - T0)) s (work files: $WORK)"
else
    rm -rf "$WORK"
    echo "PASS slurm check: all steps in $((SECONDS - T0)) s"
fi
