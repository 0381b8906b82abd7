#!/bin/bash
# The merge after a `depal-array.sbatch` array: every shard's runs.csv into $STUDY_OUT/merged
# (runs.csv, tables.md, the figures). Submit with --dependency=afterok:<array job id>, so it
# runs once every task has finished (scripts/slurm_submit.sh does). `study merge` refuses
# shards planned by different revisions or options, and a run found in two shards.
#SBATCH --job-name=palletwin-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:10:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
: "${STUDY_OUT:?set STUDY_OUT to the study folder}"
: "${SHARDS:?set SHARDS to the number of array tasks}"
palletwin=${PALLETWIN:-palletwin}
files=()
for i in $(seq 1 "$SHARDS"); do
    files+=("$STUDY_OUT/shard-$i-of-$SHARDS/runs.csv")
done
exec "$palletwin" study merge "${files[@]}" --out "$STUDY_OUT/merged"
