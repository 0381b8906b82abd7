#!/usr/bin/env bash
# The studies on a real Slurm (issue 26), run by .ci/run on a fresh machine:
# 1. install Slurm and munge from Debian's packages where missing, write a one-node slurm.conf
#    (this machine as controller and compute node, process tracking without cgroups, which a
#    container does not give), start munged, slurmctld and slurmd;
# 2. submit a chapter 1 subset as a 4-task array plus its merge (scripts/slurm_submit.sh, the
#    command docs/slurm.md gives), wait for both, and check the merged runs.csv equals a local
#    run of the same subset, the wall-clock columns aside;
# 3. run the subset as one task, cancel it once its journal holds a finished run, submit it
#    again, and check it resumes (no finished run redone) and ends with every run once;
# 4. run two Table 4.3 cycles (`study cycle`) as a 2-task array plus its merge through the same
#    job files, against a local run;
# 5. stop what it started.
#
#   bash scripts/slurm_check.sh          # PALLETWIN: the binary (default target/release/palletwin)
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
palletwin=${PALLETWIN:-${CARGO_TARGET_DIR:-target}/release/palletwin}
palletwin=$(realpath "$palletwin")
[[ -x $palletwin ]] || { echo "slurm_check: no binary at $palletwin; cargo build --release first" >&2; exit 2; }
export PALLETWIN=$palletwin

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 \
        || { apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; }
fi

work=$(mktemp -d /tmp/palletwin-slurm.XXXXXX)
started_munged=0
cleanup() {
    for d in slurmd slurmctld; do
        [[ -f $work/$d.pid ]] && kill "$(cat "$work/$d.pid")" 2>/dev/null || true
    done
    if [[ $started_munged == 1 && -f /run/munge/munged.pid ]]; then
        kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true
    fi
    sleep 1
    rm -rf "$work"
}
trap cleanup EXIT

host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p "$work/state" "$work/spool"
cat > "$work/slurm.conf" <<EOF
ClusterName=palletwin-ci
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf

if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    [[ -f /etc/munge/munge.key ]] || mungekey --create --keyfile=/etc/munge/munge.key
    chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    munged --force 2>/dev/null
    started_munged=1
    sleep 1
fi
slurmctld
slurmd
for _ in $(seq 60); do
    sinfo -h -o %t 2>/dev/null | grep -q idle && break
    sleep 0.5
done
sinfo -h -o %t | grep -q idle || { echo "slurm_check: the node never came up"; tail -20 "$work"/slurm*.log; exit 1; }

# Wait for jobs $@ to leave the queue (at most $limit s); fail if one did not complete.
wait_jobs() {
    local limit=$1
    shift
    for _ in $(seq $((limit * 2))); do
        [[ -z $(squeue -h -j "$(IFS=,; echo "$*")" 2>/dev/null) ]] && break
        sleep 0.5
    done
    if [[ -n $(squeue -h -j "$(IFS=,; echo "$*")" 2>/dev/null) ]]; then
        echo "slurm_check: jobs $* still queued after $limit s"; squeue; exit 1
    fi
}

# A chapter 1 subset: 8 runs (UR10, HC, two policies, low pallet, two h, two d), 10 boxes each.
subset=(--robots ur10 --mounts HC --policies cp-fixed,cp-centered --pallets low --h 0.1,0.4
    --d 0.8,0.9 --max-boxes 10)
"$palletwin" study depal "${subset[@]}" --threads "$cpus" --out "$work/local" > "$work/local.log" 2>&1

# 2. The 4-task array and its merge, as docs/slurm.md submits them.
line=$(CPUS_PER_TASK=1 TIME_LIMIT_MIN=20 bash scripts/slurm_submit.sh "$work/array" 4 "${subset[@]}")
echo "slurm_check: $line"
[[ $line =~ ^array\ ([0-9]+):.*merge\ ([0-9]+)\  ]] || { echo "slurm_check: no job ids in \`$line\`"; exit 1; }
array=${BASH_REMATCH[1]}
merge=${BASH_REMATCH[2]}
wait_jobs 300 "$array" "$merge"
[[ -f $work/array/merged/runs.csv ]] || { echo "slurm_check: no merged runs.csv"; cat "$work"/array/slurm-*.out; exit 1; }

# The runs, wall-clock columns (planning and wall times) aside, in the merge's order.
runs() {
    python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
keep = [k for k in rows[0] if not (k.startswith("planning_time") or k == "wall_time_s")]
for r in rows:
    print(",".join(r[k] for k in keep))
PY
}
if ! diff <(runs "$work/local/runs.csv") <(runs "$work/array/merged/runs.csv") > "$work/diff"; then
    echo "slurm_check: the merged array differs from the local run:"; cat "$work/diff"; exit 1
fi
echo "slurm_check: 4-task array + merge = local run ($(($(wc -l < "$work/local/runs.csv") - 1)) runs)"

# 3. One task cancelled once its journal holds a finished run, then submitted again.
export STUDY=depal STUDY_OUT=$work/kill SHARDS=1 STUDY_ARGS="${subset[*]}"
mkdir -p "$STUDY_OUT"
job=$(sbatch --parsable --array=0 --cpus-per-task=1 --time=20 --chdir="$STUDY_OUT" deploy/slurm/study-array.sbatch)
journal=$STUDY_OUT/shard-1-of-1/runs.partial-max10.csv
for _ in $(seq 600); do
    [[ -f $journal && $(wc -l < "$journal") -ge 2 ]] && break
    sleep 0.1
done
scancel "$job"
wait_jobs 60 "$job"
done_before=$(($(wc -l < "$journal") - 1))
[[ ! -f $STUDY_OUT/shard-1-of-1/runs.csv && $done_before -ge 1 && $done_before -lt 8 ]] \
    || { echo "slurm_check: the task was not cut mid-study ($done_before runs journaled)"; exit 1; }
job=$(sbatch --parsable --array=0 --cpus-per-task=1 --time=20 --chdir="$STUDY_OUT" deploy/slurm/study-array.sbatch)
wait_jobs 300 "$job"
grep -q "resuming from .*: $done_before of 8 runs already done" "$STUDY_OUT"/slurm-*_0.out \
    || { echo "slurm_check: the resubmitted task did not resume"; cat "$STUDY_OUT"/slurm-*.out; exit 1; }
if ! diff <(runs "$work/local/runs.csv") <(runs "$STUDY_OUT/shard-1-of-1/runs.csv") > "$work/diff"; then
    echo "slurm_check: the resumed task differs from the local run:"; cat "$work/diff"; exit 1
fi
echo "slurm_check: a task cancelled after $done_before of 8 runs resumed and finished with each run once"

# 4. Another study through the same job files: two Table 4.3 cycles as a 2-task array and its
# merge, against a local run (the columns of simulated time and placements; cycle and
# detection times hold wall-clock planning).
"$palletwin" study cycle --configs m2,m3 --out "$work/cycle-local.md" > /dev/null 2>&1
line=$(CPUS_PER_TASK=1 TIME_LIMIT_MIN=20 bash scripts/slurm_submit.sh cycle "$work/cycle" 2 --configs m2,m3)
[[ $line =~ ^array\ ([0-9]+):.*merge\ ([0-9]+)\  ]] || { echo "slurm_check: no job ids in \`$line\`"; exit 1; }
wait_jobs 300 "${BASH_REMATCH[1]}" "${BASH_REMATCH[2]}"
cycles() { awk -F'|' '/^\| M/ {print $2 $3 $6 $7 $8}' "$1"; }
[[ -f $work/cycle/merged/table43.md ]] || { echo "slurm_check: no merged Table 4.3"; cat "$work"/cycle/slurm-*.out; exit 1; }
if ! diff <(cycles "$work/cycle-local.md") <(cycles "$work/cycle/merged/table43.md") > "$work/diff" \
    || [[ $(cycles "$work/cycle-local.md" | wc -l) != 2 ]]; then
    echo "slurm_check: the merged cycles differ from the local run:"; cat "$work/diff"; exit 1
fi
echo "slurm_check: study cycle as a 2-task array + merge = local run (2 configurations)"
echo "slurm_check: OK"
