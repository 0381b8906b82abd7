#!/usr/bin/env bash
# Submit the chapter 1 study to Slurm: an array of N tasks, one `study depal` shard each in
# OUT/shard-I-of-N, and a merge into OUT/merged that waits for every task (afterok).
#
#   scripts/slurm_submit.sh OUT N [study depal flags ...]
#   scripts/slurm_submit.sh $SCRATCH/ch1 16                  # the whole grid, 16 tasks
#   scripts/slurm_submit.sh $SCRATCH/hc 4 --mounts HC --pallets low
#
# PALLETWIN names the binary (default: palletwin on PATH, else target/release/palletwin),
# CPUS_PER_TASK the cores of a task (2), TIME_LIMIT_MIN its time limit. The default limit is
# twice the measured run time of the whole grid (29 578 s of one core, the summed wall_time_s
# of docs/results/chapter1/full/runs.csv) shared over the tasks' cores, plus 10 min: enough
# for any subset. Prints the two job ids.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
if [[ $# -lt 2 ]]; then
    sed -n '2,13p' "$0" >&2
    exit 2
fi
out=$(realpath -m "$1")
n=$2
shift 2
[[ $n =~ ^[1-9][0-9]*$ ]] || { echo "slurm_submit: N must be a positive number, not \`$n\`" >&2; exit 2; }
cpus=${CPUS_PER_TASK:-2}
palletwin=${PALLETWIN:-$(command -v palletwin || echo "$repo/target/release/palletwin")}
[[ -x $palletwin ]] || { echo "slurm_submit: no palletwin binary at $palletwin (cargo build --release, or set PALLETWIN)" >&2; exit 2; }
total_s=29578
limit=${TIME_LIMIT_MIN:-$(( (2 * total_s / (n * cpus) + 59) / 60 + 10 ))}
mkdir -p "$out"
# The job files read these; sbatch passes the environment on (--export=ALL, its default).
export STUDY_OUT=$out SHARDS=$n STUDY_ARGS="$*" PALLETWIN=$palletwin
array=$(sbatch --parsable --array=0-$((n - 1)) --cpus-per-task="$cpus" --time="$limit" \
    --chdir="$out" "$repo/deploy/slurm/depal-array.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes --chdir="$out" \
    "$repo/deploy/slurm/depal-merge.sbatch")
merge=${merge%%;*}
echo "array $array: $n tasks of $cpus cores, $limit min each; merge $merge into $out/merged"
