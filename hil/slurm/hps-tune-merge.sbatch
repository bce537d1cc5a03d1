#!/usr/bin/env bash
# Merge the shards hps-tune-array.sbatch wrote under OUTDIR into OUTDIR/merged
# (result.json, candidates.csv, pareto.svg). Submit it to run after the array:
#
#   sbatch --dependency=afterok:JOBID hil/slurm/hps-tune-merge.sbatch OUTDIR
#
# hps-tune merge refuses shards of different plans and a set that misses or
# repeats a shard or a candidate. hps-tune is $HPS_TUNE (default: on the PATH).
#SBATCH --job-name=hps-tune-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=hps-tune-merge-%j.out
set -euo pipefail
if [ $# -ne 1 ]; then
    echo "usage: sbatch --dependency=afterok:JOBID $0 OUTDIR" >&2
    exit 2
fi
out=$1
shopt -s nullglob
shards=("$out"/shard-*/shard.json)
if [ ${#shards[@]} -eq 0 ]; then
    echo "hps-tune-merge: no $out/shard-*/shard.json" >&2
    exit 1
fi
exec "${HPS_TUNE:-hps-tune}" merge --out "$out/merged" "${shards[@]}"
