#!/usr/bin/env bash
# Install casadi-am into ./.venv and run the main job, `casadi-am demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e .
.venv/bin/casadi-am demo "$@"
