#!/usr/bin/env bash
# Runs every test: lint (ruff, clang-format), the C++ tests (ctest), the Python tests
# (pytest) and the wheel's packaging test (tests/packaging). Needs `bash scripts/install.sh
# --tests` first. Fails on any failure and when no test ran.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

# Lint first (seconds): ruff's checks and formatting on Python, clang-format on C++/CUDA.
.venv/bin/ruff check --quiet python tests bench
.venv/bin/ruff format --check --quiet python tests bench
find csrc tests \( -name '*.h' -o -name '*.cc' -o -name '*.cu' -o -name '*.cuh' \) -print0 |
  xargs -0 .venv/bin/clang-format --dry-run --Werror
ctest --test-dir build/py --output-on-failure --no-tests=error -j 2
.venv/bin/python -m pytest "$@"
# The binary wheel, built and installed into a fresh venv (a few minutes); not when pytest
# was given a selection.
if [ $# -eq 0 ]; then bash tests/packaging/test_wheel.sh; fi
