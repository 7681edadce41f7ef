#!/usr/bin/env bash
# rbcflow quick start: installs what is missing (Debian packages), builds, then
#   tools/quickstart.sh run    runs the main job on the default case
#   tools/quickstart.sh test   runs the test suite
# Idempotent: with everything installed and built it only re-checks and runs.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${RBC_BUILD_DIR:-$here/build}"
jobs="$(nproc 2>/dev/null || echo 2)"

# ---- 1. packages -------------------------------------------------------------
packages=(cmake ninja-build g++ pkg-config
          libeigen3-dev libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
          libhdf5-openmpi-dev libopenmpi-dev openmpi-bin
          libgtest-dev libgmock-dev libbenchmark-dev
          python3 python3-matplotlib python3-numpy python3-h5py)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "quickstart: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Open MPI refuses to run as root unless told; CI runs as root.
if [ "$(id -u)" -eq 0 ]; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi

# ---- 2. build ----------------------------------------------------------------
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build" -j "$jobs"

# ---- 3. the job ----------------------------------------------------------------
rbcflow="$build/apps/rbcflow/rbcflow"
case "${1:-run}" in
  run)
    out="${2:-$here/runs/default}"
    "$rbcflow" check "$here/cases/stenosis_45um.toml"
    "$rbcflow" membrane-rest "$here/cases/stenosis_45um.toml" --out "$out/rest_shape"
    "$rbcflow" run "$here/cases/stenosis_45um.toml" --method sph --out "$out/stenosis_45um_sph"
    ;;
  test)
    ctest --test-dir "$build" --output-on-failure -j "$jobs" --timeout 1200
    ;;
  *)
    echo "usage: tools/quickstart.sh [run [OUTDIR] | test]" >&2
    exit 2
    ;;
esac
