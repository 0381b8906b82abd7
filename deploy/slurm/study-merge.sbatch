#!/bin/bash
# The merge after a `study-array.sbatch` array, into $STUDY_OUT/merged: every shard's rows, the
# tables and the figures, as one run of the whole study writes them. Submit with
# --dependency=afterok:<array job id> so it runs once every task has finished
# (scripts/slurm_submit.sh does), with the array's STUDY, STUDY_OUT and SHARDS. The merge
# refuses shards planned by different revisions or options, and a run found in two shards.
#SBATCH --job-name=palletwin-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:10:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
: "${STUDY_OUT:?set STUDY_OUT to the study folder}"
: "${SHARDS:?set SHARDS to the number of array tasks}"
study=${STUDY:-depal}
palletwin=${PALLETWIN:-palletwin}
shard_file() {
    for i in $(seq 1 "$SHARDS"); do
        echo "$STUDY_OUT/shard-$i-of-$SHARDS/$1"
    done
}
mkdir -p "$STUDY_OUT/merged"
case $study in
    depal)
        mapfile -t files < <(shard_file runs.csv)
        exec "$palletwin" study merge "${files[@]}" --out "$STUDY_OUT/merged" ;;
    tamp)
        exec "$palletwin" study tamp --from "$(shard_file runs.csv | paste -sd,)" \
            --out "$STUDY_OUT/merged" ;;
    estimation)
        exec "$palletwin" study estimation --from "$(shard_file trials.jsonl | paste -sd,)" \
            --out "$STUDY_OUT/merged/tables.md" ;;
    cycle)
        exec "$palletwin" study cycle --from "$(shard_file cycles.jsonl | paste -sd,)" \
            --out "$STUDY_OUT/merged/table43.md" ;;
    *)
        echo "study-merge.sbatch: STUDY=$study is not depal, tamp, estimation or cycle" >&2
        exit 2 ;;
esac
