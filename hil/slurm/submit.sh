#!/usr/bin/env bash
# Submit an hps-tune plan as an N-task Slurm job array and its merge as a job
# that runs when every task has succeeded; prints both job ids.
#
#   hil/slurm/submit.sh PLAN OUTDIR N [extra sbatch options...]
#
# The result lands in OUTDIR/merged; each task's log in OUTDIR/logs.
set -euo pipefail
if [ $# -lt 3 ]; then
    echo "usage: $0 PLAN OUTDIR N [sbatch options...]" >&2
    exit 2
fi
plan=$1 out=$2 n=$3
shift 3
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mkdir -p "$out/logs"
array=$(sbatch --parsable --array="0-$((n - 1))" --output="$out/logs/shard-%A_%a.out" "$@" \
    "$here/hps-tune-array.sbatch" "$plan" "$out")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --output="$out/logs/merge-%j.out" "$@" \
    "$here/hps-tune-merge.sbatch" "$out")
echo "array job $array ($n tasks), merge job ${merge%%;*} after it"
