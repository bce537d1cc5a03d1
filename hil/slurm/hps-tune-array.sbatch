#!/usr/bin/env bash
# One shard of an hps-tune plan per task of a Slurm job array (docs/tuning.md).
#
#   sbatch --array=0-3 hil/slurm/hps-tune-array.sbatch PLAN OUTDIR
#
# Task K of an array 0-(N-1) runs `hps-tune run PLAN --shard K/N --out
# OUTDIR/shard-K` (the candidates with index % N == K) and writes
# OUTDIR/shard-K/shard.json. The array must be 0-(N-1) without gaps (a
# throttle such as 0-15%4 is fine); the --array below is the default, the one
# on the sbatch command line wins. To rerun failed tasks of an N-task array,
# give N: HPS_TUNE_SHARDS=16 sbatch --array=3,7 ... Merge when every task has
# succeeded:
#
#   sbatch --dependency=afterok:JOBID hil/slurm/hps-tune-merge.sbatch OUTDIR
#
# or both at once: hil/slurm/submit.sh PLAN OUTDIR N. hps-tune is taken from
# $HPS_TUNE (default: hps-tune on the PATH); every node must see PLAN, the
# files it names and OUTDIR at the same paths (a shared file system).
#SBATCH --job-name=hps-tune
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --output=hps-tune-%A_%a.out
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: sbatch --array=0-(N-1) $0 PLAN OUTDIR" >&2
    exit 2
fi
plan=$1 out=$2
: "${SLURM_ARRAY_TASK_ID:?not a job array task: submit with sbatch --array=0-(N-1)}"
if [ -n "${HPS_TUNE_SHARDS:-}" ]; then
    # Rerunning some tasks of an N-shard plan: N given, the array any subset.
    count=$HPS_TUNE_SHARDS
else
    min=${SLURM_ARRAY_TASK_MIN:-0} max=${SLURM_ARRAY_TASK_MAX:?} count=${SLURM_ARRAY_TASK_COUNT:?}
    if [ "$min" -ne 0 ] || [ "$count" -ne $((max + 1)) ]; then
        echo "hps-tune-array: the array must be 0-(N-1) without gaps (got min $min, max $max, $count tasks); to rerun some tasks set HPS_TUNE_SHARDS=N" >&2
        exit 2
    fi
fi
tune=${HPS_TUNE:-hps-tune}
echo "hps-tune-array: task $SLURM_ARRAY_TASK_ID/$count of job ${SLURM_ARRAY_JOB_ID:-?} on $(hostname -s)"
exec "$tune" run "$plan" --shard "$SLURM_ARRAY_TASK_ID/$count" \
    --out "$out/shard-$SLURM_ARRAY_TASK_ID" --jobs "${SLURM_CPUS_PER_TASK:-1}"
