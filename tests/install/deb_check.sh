#!/usr/bin/env bash
# Builds the Debian package with CPack, inspects it (contents, dependencies)
# and unpacks it into a scratch root, whose rbcflow must run and find its
# scripts there.   deb_check.sh BUILD_DIR WORK_DIR VERSION
set -euo pipefail
build="$1" work="$2" version="$3"
fail() { echo "deb_check: FAILED: $*" >&2; exit 1; }
rm -rf "$work" && mkdir -p "$work"
(cd "$work" && cpack --config "$build/CPackConfig.cmake" -B "$work" >"$work/cpack.log" 2>&1) ||
  { cat "$work/cpack.log"; fail "cpack"; }
deb="$(ls "$work"/rbcflow_*.deb)"
echo "package: $(basename "$deb"), $(du -h "$deb" | cut -f1)"
[ "$(dpkg-deb -f "$deb" Package)" = rbcflow ] || fail "package name"
[ "$(dpkg-deb -f "$deb" Version)" = "$version" ] || fail "version $(dpkg-deb -f "$deb" Version), expected $version"
depends="$(dpkg-deb -f "$deb" Depends)"
echo "Depends: $depends"
for dep in libhdf5-openmpi python3-matplotlib libgomp1 libtomlplusplus; do
  [[ "$depends" == *"$dep"* ]] || fail "Depends has no $dep"
done
if [ -n "${RBC_DEB_EXPECT_IB:-}" ]; then [[ "$depends" == *libdeal.ii* ]] || fail "Depends has no libdeal.ii"; fi
dpkg-deb -c "$deb" | awk '{print $6}' >"$work/contents.txt"
for f in ./usr/bin/rbcflow ./usr/libexec/rbcflow/bench_stress ./usr/share/rbcflow/tools/plot_run.py \
         ./usr/share/rbcflow/cases/stenosis_45um.toml ./usr/include/rbc/membrane/membrane.hpp \
         ./usr/include/rbc/version.hpp ./usr/lib/librbc_membrane.a ./usr/lib/cmake/rbcflow/rbcflowConfig.cmake \
         ./usr/lib/cmake/rbcflow/rbcflowConfigVersion.cmake ./usr/share/doc/rbcflow/README.md; do
  grep -qxF "$f" "$work/contents.txt" || fail "the package holds no $f"
done
grep -qxF ./usr/lib/python3/dist-packages/rbcflow/__init__.py "$work/contents.txt" || fail "the package holds no Python package"
if [ -n "${RBC_DEB_EXPECT_PYTHON_CORE:-}" ]; then
  grep -q '^./usr/lib/python3/dist-packages/rbcflow/_core\..*so$' "$work/contents.txt" || fail "the package holds no rbcflow._core"
fi
echo "contents: $(wc -l <"$work/contents.txt") entries, the program, benchmarks, scripts, cases, headers, libraries, CMake package, Python package, docs"
dpkg -x "$deb" "$work/root"
out="$("$work/root/usr/bin/rbcflow" --version)"
echo "unpacked rbcflow --version: $out"
[[ "$out" == "rbcflow $version (commit "*")" ]] || fail "--version printed '$out'"
"$work/root/usr/bin/rbcflow" bench | grep -q "of this installed rbcflow" || fail "the unpacked rbcflow does not find its scripts"
if [ -n "${RBC_DEB_EXPECT_IB:-}" ]; then
  # The IB reference is a module the unpacked rbcflow finds relative to itself (rbc/ib/module.hpp).
  grep -qxF ./usr/lib/rbcflow/rbcflow_ib.so "$work/contents.txt" || fail "the package holds no IB module"
  "$work/root/usr/bin/rbcflow" run "$work/root/usr/share/rbcflow/cases/compare_ci.toml" --method ib --out "$work/ib_run" \
    --no-plots --quiet --set "time.end=0.005 ms" --set 'output.shape_times=["0 ms"]' \
    --set "output.profile_time=0.005 ms" || fail "the unpacked rbcflow's IB run"
  [ -f "$work/ib_run/summary.json" ] || fail "the unpacked rbcflow's IB run wrote no summary"
  echo "unpacked rbcflow: an IB run through its module"
fi
echo "deb_check: OK"
