#!/usr/bin/env bash
# Installs glc_slam on a fresh Debian 12 / Python 3.11 machine (as root, or with sudo):
# Debian packages for the C++ core, a virtual environment in .venv, torch and the package.
#
#   bash scripts/install.sh            # the package
#   bash scripts/install.sh --tests    # the package, its C++ tests (build/py) and pytest
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

with_tests=0
[ "${1:-}" = "--tests" ] && with_tests=1

apt_packages=(build-essential cmake ninja-build python3-venv python3-dev
              libeigen3-dev libceres-dev libsuitesparse-dev libgtest-dev)
# pyrealsense2 (the tests' RealSense playback) loads libusb-1.0.
if [ $with_tests -eq 1 ]; then apt_packages+=(libusb-1.0-0); fi
missing=()
for pkg in "${apt_packages[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}"
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
# torch 2.13.0 (CPU build) is what pip finds locally on these machines; keep an existing one.
.venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/pip install -q "torch==2.13.0"

if [ $with_tests -eq 1 ]; then
  # A persistent build folder with the GoogleTest targets, so that ctest can run them.
  GLC_BUILD_TESTS=ON .venv/bin/pip install -q -Cbuild-dir=build/py ".[test]"
else
  .venv/bin/pip install -q .
fi
echo "glc_slam installed in $(pwd)/.venv"
