#!/usr/bin/env bash
# rbcflow quick start: installs what is missing (Debian packages), builds, then
#   tools/quickstart.sh run    runs the main job on the default case
#   tools/quickstart.sh test   runs the test suite
#   tools/quickstart.sh paraview [RUN_DIR]   installs ParaView; renders a run's snapshots
#   tools/quickstart.sh package   builds the .deb and installs it on this machine (apt-get)
# Idempotent: with everything installed and built it only re-checks and runs.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${RBC_BUILD_DIR:-$here/build}"
jobs="$(nproc 2>/dev/null || echo 2)"

# ---- 1. packages -------------------------------------------------------------
packages=(cmake ninja-build g++ pkg-config dpkg-dev file
          libeigen3-dev libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
          libhdf5-openmpi-dev libopenmpi-dev openmpi-bin
          libgtest-dev libgmock-dev libbenchmark-dev
          python3 python3-matplotlib python3-numpy python3-scipy python3-h5py python3-pytest python3-dev pybind11-dev
          libdeal.ii-dev libopenblas0-serial)
# libopenblas0-serial: the optimised BLAS (serial, so MPI ranks do not also spawn
# threads) that MUMPS factorises the IB system with; with Debian's reference BLAS
# eight cells' IB factorisations took 1.6x as long (docs/BENCHMARKS.md §15b).
# Installs those of the named Debian packages that are missing.
ensure_packages() {
  local missing=() p sudo_cmd=""
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ "${#missing[@]}" -gt 0 ] || return 0
  echo "quickstart: installing ${missing[*]}"
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
}
ensure_packages "${packages[@]}"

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
  sanitize)
    # The membrane, case and SPH tests under AddressSanitizer + UBSan (GCC).
    asan="${build}-asan"
    [ -f "$asan/CMakeCache.txt" ] || cmake -S "$here" -B "$asan" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DRBC_SANITIZE=ON -DRBC_WITH_IB=OFF -DRBC_BUILD_BENCHMARKS=OFF
    cmake --build "$asan" -j "$jobs" --target test_membrane test_cases test_driver test_sph test_sph_cell test_resources
    export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    "$asan/tests/test_membrane"
    "$asan/tests/test_cases"
    "$asan/tests/test_driver"
    "$asan/tests/test_sph"
    "$asan/tests/test_resources"
    # The long passage through the stenosis is left to the optimised build.
    "$asan/tests/test_sph_cell" --gtest_filter=-*IntoTheStenosis*
    ;;
  fuzz)
    # The case reader, then the checkpoint reader, under libFuzzer (clang), for ${2:-60} seconds
    # each, from their committed corpora (tests/fuzz/README.md).
    # The seed is fixed (RBC_FUZZ_SEED, default 1) so that a CI failure can be replayed;
    # exploratory fuzzing: RBC_FUZZ_SEED=0 (libFuzzer picks one) and a longer time.
    ensure_packages clang libclang-rt-14-dev
    fz="${build}-fuzz"
    [ -f "$fz/CMakeCache.txt" ] || CC=clang CXX=clang++ cmake -S "$here" -B "$fz" -G Ninja \
      -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRBC_FUZZ=ON
    cmake --build "$fz" -j "$jobs" --target fuzz_case_reader fuzz_checkpoint_reader
    work="$(mktemp -d)"
    cp "$here"/tests/fuzz/corpus/* "$work"/
    "$fz/tests/fuzz/fuzz_case_reader" -seed="${RBC_FUZZ_SEED:-1}" -max_total_time="${2:-60}" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=64 "$work"
    # The checkpoint reader (a damaged checkpoint.h5 handed to --resume), as long, from its own corpus.
    work="$(mktemp -d)"
    cp "$here"/tests/fuzz/corpus_checkpoint/* "$work"/
    RBC_FUZZ_STATS=1 "$fz/tests/fuzz/fuzz_checkpoint_reader" -seed="${RBC_FUZZ_SEED:-1}" -max_total_time="${2:-60}" -timeout=10 -rss_limit_mb=2048 -max_len=20000 "$work"
    ;;
  format)
    # The committed .clang-format applied to every tracked C++ file (checked, not changed).
    ensure_packages clang-format
    cd "$here"
    git ls-files '*.cpp' '*.hpp' | xargs clang-format --dry-run --Werror
    echo "clang-format: every tracked C++ file is formatted"
    ;;
  paraview)
    # ParaView for the pictures (tools/paraview/render_run.py) and its CTest check;
    # with a run folder, one picture per field snapshot into RUN_DIR/frames.
    ensure_packages paraview python3-paraview xvfb xauth
    if [ -n "${2:-}" ]; then
      xvfb-run -a -s "-screen 0 1280x1024x24" pvbatch "$here/tools/paraview/render_run.py" "${@:2}"
    fi
    ;;
  package)
    # The Debian package (CPack), installed on this machine with apt-get (its
    # dependencies resolved by apt), then the installed rbcflow's version and, with
    # the IB reference built, a short IB run through its installed module.
    pkg="$build/package"
    rm -rf "$pkg" && mkdir -p "$pkg"
    (cd "$pkg" && cpack --config "$build/CPackConfig.cmake" -B "$pkg" >cpack.log 2>&1) || { cat "$pkg/cpack.log"; exit 1; }
    deb="$(ls "$pkg"/rbcflow_*.deb)"
    sudo_cmd=""
    [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "$deb"
    echo "installed $(basename "$deb"): $(command -v rbcflow): $(rbcflow --version)"
    # The IB reference's module, where the installed rbcflow looks for it: a short IB run.
    if module="$(dpkg -L rbcflow | grep '/rbcflow_ib.so$')"; then
      rbcflow run /usr/share/rbcflow/cases/compare_ci.toml --method ib --out "$pkg/ib_run" --no-plots --quiet \
        --set "time.end=0.005 ms" --set 'output.shape_times=["0 ms"]' --set "output.profile_time=0.005 ms"
      echo "installed rbcflow: an IB run through $module"
    fi
    /usr/bin/python3 -c "import rbcflow; print('python3: import rbcflow', rbcflow.version(), 'from', rbcflow.__file__)"
    ;;
  *)
    echo "usage: tools/quickstart.sh [run [OUTDIR] | test | sanitize | fuzz [SECONDS] | format | paraview [RUN_DIR [options]] | package]" >&2
    exit 2
    ;;
esac
