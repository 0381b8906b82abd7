#!/usr/bin/env bash
# Fit the convex hulls of every cobot's vendor collision meshes (scripts/fit_hulls.py)
# into robots/hulls/, in a venv with numpy and scipy from PyPI.
#   bash scripts/fit_hulls.sh [REFERENCE_DIR]   (default: ../shared/robots/reference)
set -euo pipefail
cd "$(dirname "$0")/.."
REF="${1:-../shared/robots/reference}"
VENV="${HOME}/.cache/palletwin/hull-venv"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q numpy==2.4.6 scipy==1.17.1
fi
for robot in ur10 ur10e crx10ia crx10ia_l h2515 hc20dt; do
  "$VENV/bin/python" scripts/fit_hulls.py "$robot" "$REF"
done
