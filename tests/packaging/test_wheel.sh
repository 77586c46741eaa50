#!/usr/bin/env bash
# The self-contained wheel (scripts/build_wheel.sh), end to end: built CPU-only (a CUDA build
# of four architectures takes too long for CI; the script is the same), installed into a fresh
# venv with nothing of the checkout on the path, every shared library it needs either bundled
# in the wheel or one the manylinux policy lets a wheel assume, `glc_slam._core` imported with
# LD_LIBRARY_PATH empty and a clean PATH and environment, and a short `glc-slam run` from it.
# Fails on the first thing that does not hold.
#
#   bash tests/packaging/test_wheel.sh        # after bash scripts/install.sh --tests
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

GLC_WITH_CUDA=OFF WHEEL_DIR="$work/dist" bash scripts/build_wheel.sh > "$work/build.log" 2>&1 ||
  { tail -30 "$work/build.log"; echo "FAIL: the wheel did not build"; exit 1; }
wheel=$(ls "$work"/dist/glc_slam-*manylinux_*.whl)
echo "wheel: $(basename "$wheel"), $(du -k "$wheel" | cut -f1) KiB"
python3 - "$wheel" <<'PY'
import sys
import zipfile

bundled = [n for n in zipfile.ZipFile(sys.argv[1]).namelist() if n.startswith("glc_slam.libs/")]
assert bundled, "no bundled libraries in the wheel"
print("bundled in the wheel:", len(bundled), "libraries")
PY

python3 -m venv "$work/venv"
# torch as the package asks (the CPU build this machine's index has); then the wheel alone.
"$work/venv/bin/pip" install -q "torch==2.13.0"
"$work/venv/bin/pip" install -q "$wheel"

core=$(find "$work/venv" -name "_core*.so" -path "*glc_slam*")
# What a manylinux wheel may take from the system (the policy's libraries; libstdc++ and
# libgcc_s are part of it): anything else must resolve into the wheel's glc_slam.libs.
allowed='^(linux-vdso|ld-linux|libc|libm|libdl|librt|libpthread|libstdc\+\+|libgcc_s)\.so'
bad=0
while read -r name _ path _; do
  [[ "$name" =~ $allowed ]] && continue
  case "$path" in
    "$work"/venv/*glc_slam.libs/*) ;;
    *) echo "FAIL: $name resolves to $path, outside the wheel"; bad=1 ;;
  esac
done < <(env -i LD_LIBRARY_PATH= ldd "$core" | grep '=>')
[ $bad -eq 0 ]

cd "$work"  # away from the checkout: nothing of it on sys.path
clean=(env -i "PATH=/usr/bin:/bin" "HOME=$work" "LD_LIBRARY_PATH=")
"${clean[@]}" "$work/venv/bin/python" - <<'PY'
import glc_slam
import glc_slam._core  # noqa: F401

info = glc_slam.build_info()
assert "/venv/" in glc_slam.__file__, glc_slam.__file__
assert info["installed_as"] == "wheel" and info["bundled_libraries"], info
assert not glc_slam.has_cuda()
print("imported", glc_slam.__version__, "bundled:", ", ".join(info["bundled_libraries"]))
PY
"${clean[@]}" "$work/venv/bin/glc-slam" run --out "$work/run" -q data.max_frames=12 \
  outputs.mesh_voxel_size=0 outputs.renders=0
grep -q '"frames": 12' "$work/run/metrics.json" || { echo "FAIL: the run did not finish"; exit 1; }
echo "packaging test passed"
