#!/usr/bin/env bash
# One query of the planning benchmark cell planned by palletwin's RRT-Connect and by OMPL's
# RRTConnect (PyPI ompl==2.0.1, a NumPy validity checker over the same spheres and boxes), side
# by side on one core: builds plan's ompl_query example (release), makes a venv with OMPL when
# it has none, and runs scripts/ompl_side_by_side.py with the arguments given (--runs N,
# --json FILE).
#
# Environment:
#   PALLETWIN_OMPL_VENV  venv holding ompl and numpy (default ~/.cache/palletwin/ompl-venv)
#   CARGO_TARGET_DIR     where palletwin is built (default ~/.cache/palletwin/target)
#   PYTHON               interpreter for the venv (default python3; ompl 2.0.1 has wheels for
#                        CPython 3.9-3.13 on x86-64 Linux)
#   CORE                 the core both run on (default 1)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${PALLETWIN_OMPL_VENV:-$HOME/.cache/palletwin/ompl-venv}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/palletwin/target}"
if ! "$venv/bin/python" -c "import ompl, numpy" 2>/dev/null; then
    "${PYTHON:-python3}" -m venv "$venv"
    "$venv/bin/pip" install --quiet ompl==2.0.1 numpy==2.4.6
fi
cargo build --release --locked -p palletwin-plan --example ompl_query
query="$(mktemp --suffix=.json)"
trap 'rm -f "$query"' EXIT
exec taskset -c "${CORE:-1}" "$venv/bin/python" scripts/ompl_side_by_side.py \
    --example "$CARGO_TARGET_DIR/release/examples/ompl_query" --query "$query" "$@"
