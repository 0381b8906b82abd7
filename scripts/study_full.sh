#!/usr/bin/env bash
# The whole chapter 1 study (57 environments x 99 base placements, 5643 runs), resumable across
# sessions. The grid runs as 8 interleaved shards (every 8th run of the canonical order), so what
# is done at any time is an even sample of every environment. Each shard has its folder,
# docs/results/chapter1/full/shardI/: a finished run is a row of its runs.partial.csv at once
# (commit it before a session ends), a finished shard leaves runs.csv, tables.md and figures.
# The whole grid's tables: palletwin study merge docs/results/chapter1/full/shard*/runs*.csv --out docs/results/chapter1/full
#
#   bash scripts/study_full.sh            # resume with the study binary built from this checkout
#
# Results must come from one planner: `revision` in the output folder names the commit the
# rows were planned with, and the script refuses to go on if the planner's inputs (plan/,
# robots/, world/ sources and URDFs) differ from it here. Start a new folder for a new planner.
# times.log gets a line when the study starts and a heartbeat a minute, so the wall time of a
# study cut off by a session's end can still be summed.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/chapter1/full
threads=${THREADS:-2}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/palletwin/target}"
mkdir -p "$out"
head=$(git rev-parse HEAD)
if [[ -f $out/revision ]]; then
    rev=$(cat "$out/revision")
    if ! git diff --quiet "$rev" HEAD -- plan/src robots/src robots/urdf world/src \
        || ! git diff --quiet HEAD -- plan/src robots/src robots/urdf world/src; then
        echo "$out was planned at $rev; the planner differs here (git diff $rev -- plan/src robots world/src)." >&2
        echo "Check out $rev to resume it, or write a new study to another folder." >&2
        exit 2
    fi
else
    git diff --quiet HEAD -- plan/src robots/src robots/urdf world/src \
        || { echo "commit the planner's changes first: $out/revision must name them" >&2; exit 2; }
    echo "$head" > "$out/revision"
fi
# The binary the tests build: a plain `cargo build` resolves other dependency features and
# would compile the Rerun SDK a second time.
cargo test --workspace --locked --no-run
bin="$CARGO_TARGET_DIR/debug/palletwin"
echo "start $(date -u +%FT%TZ) $(git rev-parse --short HEAD) threads $threads" >> "$out/times.log"
( while sleep 60; do echo "alive $(date -u +%FT%TZ) rows $(cat "$out"/shard*/runs*.csv 2>/dev/null | grep -vc '^robot,')" >> "$out/times.log"; done ) &
beat=$!
trap 'kill $beat 2>/dev/null' EXIT
for shard in 1 5 3 7 2 6 4 8; do
    "$bin" study depal --threads "$threads" --shard "$shard/8" --out "$out/shard$shard"
done
echo "end $(date -u +%FT%TZ)" >> "$out/times.log"
