#!/usr/bin/env bash
# Install casadi-am with every extra into ./.venv, then lint, type-check and test.
# A pytest run that collects no test exits 5, and `set -e` turns that into a failure.
# The tests run on one pytest-xdist worker per core; tests that share a built folder stay on
# one worker (their xdist_group, --dist loadgroup).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[all]'
.venv/bin/ruff check casadi_am tests codegen
.venv/bin/ruff format --check casadi_am tests codegen
.venv/bin/mypy
.venv/bin/python -m pytest -n auto --dist loadgroup "$@"
