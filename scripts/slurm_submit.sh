#!/usr/bin/env bash
# Submit a study to Slurm: an array of N tasks, one shard each in OUT/shard-I-of-N
# (deploy/slurm/study-array.sbatch), and a merge into OUT/merged that waits for every task
# (deploy/slurm/study-merge.sbatch, --dependency=afterok).
#
#   scripts/slurm_submit.sh [STUDY] OUT N [the study's flags ...]
#   scripts/slurm_submit.sh $SCRATCH/ch1 16                       # chapter 1, the whole grid
#   scripts/slurm_submit.sh depal $SCRATCH/hc 4 --mounts HC --pallets low
#   scripts/slurm_submit.sh tamp $SCRATCH/ch2 8 --runs 50 --time-limit 600
#   scripts/slurm_submit.sh estimation $SCRATCH/ch4 4 --trials 10
#
# STUDY is depal (the default), tamp, estimation or cycle. PALLETWIN names the binary
# (default: palletwin on PATH, else target/release/palletwin), CPUS_PER_TASK the cores of a
# task (2), TIME_LIMIT_MIN its time limit. The default limits come from the studies' measured
# times on the 2-core VM (docs/slurm.md), twice over the tasks' cores, plus 10 min: depal
# 29 578 s of one core (the summed wall_time_s of docs/results/chapter1/full/runs.csv),
# estimation 908 s (960 trials, 7 min 34 s on 2 cores), cycle 10 min; tamp needs its own
# (a run may take its whole --time-limit): give TIME_LIMIT_MIN. Prints the two job ids.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
study=depal
case ${1:-} in
    depal | tamp | estimation | cycle) study=$1; shift ;;
esac
if [[ $# -lt 2 ]]; then
    sed -n '2,18p' "$0" >&2
    exit 2
fi
out=$(realpath -m "$1")
n=$2
shift 2
[[ $n =~ ^[1-9][0-9]*$ ]] || { echo "slurm_submit: N must be a positive number, not \`$n\`" >&2; exit 2; }
cpus=${CPUS_PER_TASK:-2}
palletwin=${PALLETWIN:-$(command -v palletwin || echo "$repo/target/release/palletwin")}
[[ -x $palletwin ]] || { echo "slurm_submit: no palletwin binary at $palletwin (cargo build --release, or set PALLETWIN)" >&2; exit 2; }
case $study in
    depal) total_s=29578 ;;
    estimation) total_s=908 ;;
    cycle) total_s=0 ;;
    tamp)
        [[ -n ${TIME_LIMIT_MIN:-} ]] || { echo "slurm_submit: tamp runs may each take their --time-limit; set TIME_LIMIT_MIN (docs/slurm.md)" >&2; exit 2; } ;;
esac
limit=${TIME_LIMIT_MIN:-$(( (2 * total_s / (n * cpus) + 59) / 60 + 10 ))}
mkdir -p "$out"
# The job files read these; sbatch passes the environment on (--export=ALL, its default).
export STUDY=$study STUDY_OUT=$out SHARDS=$n STUDY_ARGS="$*" PALLETWIN=$palletwin
array=$(sbatch --parsable --array=0-$((n - 1)) --cpus-per-task="$cpus" --time="$limit" \
    --job-name="palletwin-$study" --chdir="$out" "$repo/deploy/slurm/study-array.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes --chdir="$out" \
    "$repo/deploy/slurm/study-merge.sbatch")
merge=${merge%%;*}
echo "array $array: $study, $n tasks of $cpus cores, $limit min each; merge $merge into $out/merged"
