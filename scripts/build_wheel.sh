#!/usr/bin/env bash
# Builds a self-contained binary wheel for Linux: `pip install glc_slam-*.whl` into any venv on
# a glibc of this machine's version or newer, without a compiler, apt or root.
#
#   bash scripts/build_wheel.sh                    # -> dist/glc_slam-<v>-cp3XX-...-manylinux_2_36_x86_64.whl
#   GLC_WITH_CUDA=OFF bash scripts/build_wheel.sh  # CPU only (what tests/packaging builds)
#
# Needs what `bash scripts/install.sh` installs (the Debian -dev packages, .venv); reaches PyPI
# for the build tools (scikit-build-core, pybind11, auditwheel, patchelf). With nvcc on the
# PATH the kernels are built for sm_80, sm_86, sm_89 and sm_90 plus compute_90 PTX (newer cards
# JIT it), the CUDA runtime linked statically (CMake's default for CUDA), so the wheel needs no
# CUDA toolkit and imports on a machine without a GPU or driver. The extension links no
# libtorch (the bindings take raw pointers and a stream): one wheel serves every torch version
# the package allows. `auditwheel repair` then copies the shared libraries the extension needs
# (glog, gflags, SuiteSparse/CHOLMOD, BLAS/LAPACK, gfortran, ...) into glc_slam.libs/ inside the
# wheel, points the extension at them, strips symbols and tags the wheel for this glibc.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
python=${PYTHON:-.venv/bin/python}
python="$(cd "$(dirname "$python")" && pwd)/$(basename "$python")"  # absolute, link kept
out=${WHEEL_DIR:-dist}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$python" -m pip install -q auditwheel patchelf
cuda_arch=${CMAKE_CUDA_ARCHITECTURES:-"80-real;86-real;89-real;90"}
GLC_WITH_CUDA=${GLC_WITH_CUDA:-AUTO} "$python" -m pip wheel -q --no-deps -w "$work/raw" \
  -Cbuild-dir="$work/build" \
  -Ccmake.define.CMAKE_CUDA_ARCHITECTURES="$cuda_arch" \
  -Ccmake.define.CMAKE_CUDA_RUNTIME_LIBRARY=Static .
glibc=$(ldd --version | head -1 | grep -oE '[0-9]+\.[0-9]+$')
plat="manylinux_${glibc/./_}_$(uname -m)"
mkdir -p "$out"
PATH="$(dirname "$python"):$PATH" "$python" -m auditwheel repair --strip --plat "$plat" \
  -w "$out" "$work"/raw/glc_slam-*.whl
"$python" -m auditwheel show "$out"/glc_slam-*"$plat".whl
ls -l "$out"/glc_slam-*"$plat".whl
