#!/usr/bin/env bash
# The 168-box high rack in palletwin and in MuJoCo (PyPI mujoco==4.2.0) on one core, side by
# side: builds palletwin (release), makes a venv with MuJoCo when it has none, and runs
# scripts/mujoco_side_by_side.py with the arguments given (--core N, --out DIR).
#
# Environment:
#   PALLETWIN_MUJOCO_VENV  venv holding mujoco (default ~/.cache/palletwin/mujoco-venv)
#   CARGO_TARGET_DIR       where palletwin is built (default ~/.cache/palletwin/target)
#   PYTHON                 interpreter for the venv (default python3, 3.10 or newer)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${PALLETWIN_MUJOCO_VENV:-$HOME/.cache/palletwin/mujoco-venv}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/palletwin/target}"
if ! "$venv/bin/python" -c "import mujoco" 2>/dev/null; then
    "${PYTHON:-python3}" -m venv "$venv"
    "$venv/bin/pip" install --quiet mujoco==4.2.0
fi
cargo build --release --locked --bin palletwin
exec "$venv/bin/python" scripts/mujoco_side_by_side.py --palletwin "$CARGO_TARGET_DIR/release/palletwin" "$@"
