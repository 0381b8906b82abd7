#!/usr/bin/env bash
# The whole chapter 1 study (57 environments x 99 base placements, 5643 runs), resumable across
# sessions. The grid runs as 8 interleaved shards (every 8th run of the canonical order), so what
# is done at any time is an even sample of every environment. Each shard has its folder,
# $STUDY_OUT/shardI/: a finished run is a row of its runs.partial.csv at once (commit it before
# a session ends), a finished shard leaves runs.csv, tables.md and figures.
# The whole grid's tables: palletwin study merge $STUDY_OUT/shard*/runs*.csv --out $STUDY_OUT
#
#   bash scripts/study_full.sh                         # resume docs/results/chapter1/full
#   STUDY_OUT=docs/results/chapter1/vc bash scripts/study_full.sh --mounts VC,VRC
#                                                      # a new study: its own folder, any filter
#
# Results must come from one planner. `revision` in the output folder names the commit the
# rows are planned with (HEAD when the folder is new, which must then have no uncommitted
# planner changes). The study binary is always built from that commit: from this checkout when
# the planner's inputs (plan/, robots/, world/ sources and URDFs) are the same as there, else
# from a temporary git worktree of it. So the main branch can move on while a grid finishes.
# The binary is kept as $CARGO_TARGET_DIR/study/palletwin-<revision> (built once, reused on
# resume), so a later cargo build (CI) cannot swap the planner under a running study.
# times.log gets a line when the study starts and a heartbeat a minute, so the wall time of a
# study cut off by a session's end can still be summed.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${STUDY_OUT:-docs/results/chapter1/full}
threads=${THREADS:-2}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/palletwin/target}"
planner=(plan/src robots/src robots/urdf world/src)
mkdir -p "$out"
if [[ ! -f $out/revision ]]; then
    git diff --quiet HEAD -- "${planner[@]}" \
        || { echo "commit the planner's changes first: $out/revision must name them" >&2; exit 2; }
    git rev-parse HEAD > "$out/revision"
fi
rev=$(cat "$out/revision")
git cat-file -e "$rev^{commit}" 2>/dev/null \
    || { echo "$out/revision names $rev, which is not a commit here" >&2; exit 2; }
mkdir -p "$CARGO_TARGET_DIR/study"
bin="$CARGO_TARGET_DIR/study/palletwin-${rev:0:12}"
if [[ ! -x $bin ]]; then
    src=.
    worktree=""
    # Against the working tree: committed and uncommitted differences alike.
    if ! git diff --quiet "$rev" -- "${planner[@]}"; then
        worktree=$(mktemp -d "${TMPDIR:-/tmp}/palletwin-study.XXXXXX")
        echo "the planner here differs from $rev: building the study binary from a worktree of it in $worktree" >&2
        git worktree add --quiet --detach "$worktree" "$rev"
        src=$worktree
    fi
    # The binary the tests build: a plain `cargo build` resolves other dependency features and
    # would compile the Rerun SDK a second time.
    (cd "$src" && cargo test --workspace --locked --no-run)
    cp "$CARGO_TARGET_DIR/debug/palletwin" "$bin.tmp" && mv "$bin.tmp" "$bin"
    if [[ -n $worktree ]]; then
        git worktree remove --force "$worktree"
    fi
fi
echo "start $(date -u +%FT%TZ) $(git rev-parse --short HEAD) planner ${rev:0:7} threads $threads $*" >> "$out/times.log"
( while sleep 60; do echo "alive $(date -u +%FT%TZ) rows $(cat "$out"/shard*/runs*.csv 2>/dev/null | grep -vc '^robot,')" >> "$out/times.log"; done ) &
beat=$!
trap 'kill $beat 2>/dev/null' EXIT
for shard in 1 5 3 7 2 6 4 8; do
    # A finished shard leaves runs.csv and no journal: the binary would plan it again.
    if [[ -f $out/shard$shard/runs.csv && ! -f $out/shard$shard/runs.partial.csv ]]; then
        continue
    fi
    "$bin" study depal --threads "$threads" --shard "$shard/8" --out "$out/shard$shard" "$@"
done
echo "end $(date -u +%FT%TZ)" >> "$out/times.log"
