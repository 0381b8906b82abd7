#!/bin/bash
# One shard of the chapter 1 study per array task: `palletwin study depal` on the task's share
# of the selection, in its own folder $STUDY_OUT/shard-I-of-N. Submit as an array of N tasks
# numbered from 0, with the study's flags in STUDY_ARGS (scripts/slurm_submit.sh does both):
#
#   sbatch --array=0-7 --export=ALL,STUDY_OUT=$PWD/ch1,SHARDS=8,STUDY_ARGS="--mounts HC" \
#       deploy/slurm/depal-array.sbatch
#
# A task killed or cut by its time limit resumes from its journal when its index is submitted
# again (`sbatch --array=3 ...` with the same SHARDS): finished runs are not redone, and
# `study depal` refuses a folder whose runs another revision or other options planned.
#
# Resources, measured (docs/slurm.md): a run takes 0.05-40 s on one core (the whole 5643-run
# grid 2.8 h on two), memory stays under 1 GB a thread. The time limit here fits a 1/8 shard of
# the whole grid on two cores with a factor 2 to spare; scripts/slurm_submit.sh sets it from N.
#SBATCH --job-name=palletwin-depal
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=01:30:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
: "${STUDY_OUT:?set STUDY_OUT to the study folder}"
: "${SHARDS:?set SHARDS to the number of array tasks}"
palletwin=${PALLETWIN:-palletwin}
index=$((SLURM_ARRAY_TASK_ID + 1))
# shellcheck disable=SC2086 # STUDY_ARGS is a list of flags
exec "$palletwin" study depal ${STUDY_ARGS:-} --shard "$index/$SHARDS" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$STUDY_OUT/shard-$index-of-$SHARDS"
