#!/bin/bash
# One shard of a sweep as a Slurm job array task: task K of an array 1-N runs `wholearm sweep ... --shard K/N`.
#
#   sbatch --array=1-N --cpus-per-task=C examples/slurm/sweep-array.sh [SCENARIO PATH...]     (default: scenarios)
#   then: sbatch --dependency=afterok:<array job id> examples/slurm/merge.sh
#
# Submit from the repository root (the job runs in the submit directory). It runs an already-built binary and never
# builds: $WHOLEARM (default target/release/wholearm; build it first with `cargo build --release`). Each shard
# writes $OUT/sweep-K.json and .md (OUT default results/shards), its runs in $OUT/runs/, with as many worker
# threads as the task has CPUs. Use a fresh OUT for each sweep: merge.sh merges every $OUT/sweep-*.json.
#
# N is the array's task count. To run one shard again (one that failed, or was cancelled or hit its time limit:
# the merge refuses its interrupted report), submit only that index and give N:
#   SHARDS=N sbatch --array=K --cpus-per-task=C examples/slurm/sweep-array.sh [SCENARIO PATH...]
#
# `exec` makes wholearm the job's process: the SIGTERM of scancel or of the time limit reaches it, it stops its
# runs at the next tick, writes the report marked interrupted and exits 130 (so afterok does not start the merge).
#SBATCH --job-name=wholearm-sweep
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

WHOLEARM=${WHOLEARM:-target/release/wholearm}
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    echo "sweep-array.sh: not a job array task: submit it with sbatch --array=1-N" >&2
    exit 2
fi
SHARDS=${SHARDS:-${SLURM_ARRAY_TASK_COUNT}}
if [ "$SLURM_ARRAY_TASK_ID" -lt 1 ] || [ "$SLURM_ARRAY_TASK_ID" -gt "$SHARDS" ]; then
    echo "sweep-array.sh: array task $SLURM_ARRAY_TASK_ID is not one of the shards 1-$SHARDS: submit with" \
        "--array=1-N (a single index K with SHARDS=N)" >&2
    exit 2
fi
if [ ! -x "$WHOLEARM" ]; then
    echo "sweep-array.sh: no wholearm binary at $WHOLEARM: build it first (cargo build --release) or set WHOLEARM" >&2
    exit 1
fi
[ "$#" -gt 0 ] || set -- scenarios

exec "$WHOLEARM" sweep "$@" --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out "${OUT:-results/shards}/sweep-${SLURM_ARRAY_TASK_ID}"
