#!/usr/bin/env bash
# Runs every test: the C++ tests (ctest) and the Python tests (pytest). Needs
# `bash scripts/install.sh --tests` first. Fails on any failure and when no test ran.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

ctest --test-dir build/py --output-on-failure --no-tests=error -j 2
.venv/bin/python -m pytest "$@"
