#!/bin/bash
# Merge the shard reports of a sweep run by examples/slurm/sweep-array.sh, once the whole array has succeeded:
#
#   sbatch --dependency=afterok:<array job id> --kill-on-invalid-dep=yes examples/slurm/merge.sh
#
# Merges every $OUT/sweep-*.json (OUT default results/shards, as for the array) into $MERGED.json and .md (default
# results/sweep) with the already-built $WHOLEARM (default target/release/wholearm). `wholearm merge` refuses
# (exit 1) a shard missing, given twice or interrupted; it exits 3 if a run's verdict is unexpected.
#SBATCH --job-name=wholearm-merge
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail

WHOLEARM=${WHOLEARM:-target/release/wholearm}
OUT=${OUT:-results/shards}
if [ ! -x "$WHOLEARM" ]; then
    echo "merge.sh: no wholearm binary at $WHOLEARM: build it first (cargo build --release) or set WHOLEARM" >&2
    exit 1
fi
shopt -s nullglob
reports=("$OUT"/sweep-*.json)
if [ "${#reports[@]}" -eq 0 ]; then
    echo "merge.sh: no shard reports $OUT/sweep-*.json" >&2
    exit 1
fi

exec "$WHOLEARM" merge "${reports[@]}" --out "${MERGED:-results/sweep}"
