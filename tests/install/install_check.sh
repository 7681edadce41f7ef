#!/usr/bin/env bash
# Installs the build to a prefix, moves the prefix elsewhere (so nothing can be
# found through a source, build or install path), and checks that the moved
# install works: rbcflow --version, rbcflow bench, a run that draws its plots,
# no source or build path in the program's read-only data, and a consumer
# project that find_package()s rbcflow and runs against it.
#   install_check.sh BUILD_DIR SOURCE_DIR WORK_DIR VERSION
set -euo pipefail
build="$1" src="$2" work="$3" version="$4"
fail() { echo "install_check: FAILED: $*" >&2; exit 1; }
rm -rf "$work" && mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" >"$work/install.log"
mv "$work/prefix" "$work/moved"
p="$work/moved"
echo "installed $(find "$p" -type f | wc -l) files, $(du -sh "$p" | cut -f1); moved to $p"

out="$("$p/bin/rbcflow" --version)"
echo "rbcflow --version: $out"
[[ "$out" == "rbcflow $version (commit "*")" ]] || fail "--version printed '$out', expected rbcflow $version (commit ...)"

"$p/bin/rbcflow" bench >"$work/bench.txt"
grep -q "of this installed rbcflow" "$work/bench.txt" || fail "rbcflow bench does not see its install: $(cat "$work/bench.txt")"
if grep -q "not available here" "$work/bench.txt"; then fail "a benchmark is not installed: $(cat "$work/bench.txt")"; fi
echo "rbcflow bench: $(grep -c '^  [a-z]' "$work/bench.txt") benchmarks, all installed"

"$p/bin/rbcflow" run "$p/share/rbcflow/cases/poiseuille.toml" --set "time.end=0.005 ms" --out "$work/run" --quiet
for f in summary.json case.used.toml timeseries.csv timeseries.png profile.png fields.xdmf; do
  [ -s "$work/run/$f" ] || fail "the installed run wrote no $f"
done
grep -q "\"rbcflow_version\": \"$version\"" "$work/run/summary.json" || fail "summary.json carries no rbcflow_version"
head -1 "$work/run/case.used.toml" | grep -q "rbcflow $version" || fail "case.used.toml's header names no version"
echo "installed run: plots drawn ($(cd "$work/run" && ls ./*.png | tr '\n' ' '))"

# The Python package, from the moved install: it finds the moved rbcflow and reads a cell run
# (the issue's one-liner).
[ -d "$p/lib/python3/dist-packages/rbcflow" ] || fail "the Python package is not installed under lib/python3/dist-packages"
"$p/bin/rbcflow" run "$p/share/rbcflow/cases/compare_ci.toml" --set "time.end=0.004 ms" \
  --set "time.sample_interval=0.001 ms" --set 'output.shape_times=["0.002 ms"]' --set "output.profile_time=0.004 ms" \
  --out "$work/runs/A" --quiet --no-plots
(cd "$work" && PYTHONPATH="$p/lib/python3/dist-packages" /usr/bin/python3 -c \
  "import rbcflow; r = rbcflow.load('runs/A'); print(r.timeseries['di'].max())") >"$work/python.txt" ||
  fail "the installed Python package does not load a run"
echo "python3 -c \"import rbcflow; r = rbcflow.load('runs/A'); print(r.timeseries['di'].max())\": $(cat "$work/python.txt")"
PYTHONPATH="$p/lib/python3/dist-packages" /usr/bin/python3 -c "import rbcflow, sys; assert rbcflow.executable() == sys.argv[1], rbcflow.executable(); print('python: rbcflow', rbcflow.version(), 'runs', rbcflow.executable())" "$p/bin/rbcflow" ||
  fail "the installed Python package does not find the installed rbcflow"

objcopy -O binary --only-section=.rodata "$p/bin/rbcflow" "$work/rodata.bin"
for d in "$src" "$build"; do
  if grep -qF "$d" "$work/rodata.bin"; then fail "the installed rbcflow's data holds the path $d"; fi
done
echo "no source or build path in the installed rbcflow's read-only data"

cmake -S "$src/tests/install/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$p" >"$work/consumer.log" ||
  { cat "$work/consumer.log"; fail "the consumer project does not configure against the install"; }
grep "consumer: rbcflow" "$work/consumer.log"
cmake --build "$work/consumer" >>"$work/consumer.log" 2>&1 || { cat "$work/consumer.log"; fail "the consumer does not build"; }
"$work/consumer/rbcflow_consumer" "$p/share/rbcflow/cases/stenosis_45um.toml" \
  "$p/share/rbcflow/cases/stenosis_45um_plasma.toml"
echo "install_check: OK"
