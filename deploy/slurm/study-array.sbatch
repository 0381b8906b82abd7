#!/bin/bash
# One shard of a study per array task, in its own folder $STUDY_OUT/shard-I-of-N. Submit as an
# array of N tasks numbered from 0 (scripts/slurm_submit.sh does), with:
#   STUDY       depal (chapter 1, the default), tamp (chapter 2), estimation or cycle (chapter 4)
#   STUDY_OUT   the study's folder
#   SHARDS      N, the number of array tasks
#   STUDY_ARGS  the study's own flags (a selection, budgets)
#   PALLETWIN   the binary (default: palletwin on PATH)
#
#   STUDY_OUT=$PWD/ch1 SHARDS=8 STUDY_ARGS="--mounts HC" sbatch --array=0-7 deploy/slurm/study-array.sbatch
#
# A task killed or cut by its time limit resumes from its journal when its index is submitted
# again (`sbatch --array=3 ...` with the same SHARDS): depal, tamp and estimation do not redo
# finished runs, and refuse a folder whose runs another revision or other options planned;
# cycle runs its configurations again (one episode each). docs/slurm.md sizes the resources.
#SBATCH --job-name=palletwin-study
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=01:30:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
: "${STUDY_OUT:?set STUDY_OUT to the study folder}"
: "${SHARDS:?set SHARDS to the number of array tasks}"
study=${STUDY:-depal}
palletwin=${PALLETWIN:-palletwin}
index=$((SLURM_ARRAY_TASK_ID + 1))
dir="$STUDY_OUT/shard-$index-of-$SHARDS"
threads=${SLURM_CPUS_PER_TASK:-1}
# shellcheck disable=SC2086 # STUDY_ARGS is a list of flags
case $study in
    depal | tamp)
        exec "$palletwin" study "$study" ${STUDY_ARGS:-} --shard "$index/$SHARDS" \
            --threads "$threads" --out "$dir" ;;
    estimation | cycle)
        exec "$palletwin" study "$study" ${STUDY_ARGS:-} --shard "$index/$SHARDS" --export "$dir" ;;
    *)
        echo "study-array.sbatch: STUDY=$study is not depal, tamp, estimation or cycle" >&2
        exit 2 ;;
esac
